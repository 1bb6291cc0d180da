//! A compact CMA-ES (μ/μ_w, λ) with rank-one and rank-μ covariance updates and cumulative
//! step-size adaptation, written from the equations of N. Hansen, "The CMA Evolution
//! Strategy: A Tutorial" (arXiv:1604.00772), with the default strategy parameters of its
//! Table 1 (positive weights only). Ask/tell interface: a whole population per batch.
//!
//! The search runs in the box [0,1]^n. A sample outside the box is redrawn (up to
//! `MAX_RESAMPLE` times) and then clamped; the clamped point is what is evaluated and what
//! enters the update, so every evaluated point is feasible.

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::Serialize;

const MAX_RESAMPLE: usize = 20;

pub struct CmaEs {
    n: usize,
    lambda: usize,
    mu: usize,
    weights: Vec<f64>,
    mu_eff: f64,
    c_sigma: f64,
    d_sigma: f64,
    c_c: f64,
    c_1: f64,
    c_mu: f64,
    chi_n: f64,
    mean: DVector<f64>,
    sigma: f64,
    cov: DMatrix<f64>,
    /// B (eigenvectors) and D (sqrt of eigenvalues) of `cov`.
    b: DMatrix<f64>,
    d: DVector<f64>,
    p_sigma: DVector<f64>,
    p_c: DVector<f64>,
    generation: u64,
    rng: ChaCha8Rng,
}

/// What the state file records about a CMA-ES run (informational; resume replays).
#[derive(Serialize)]
pub struct CmaSnapshot {
    pub generation: u64,
    pub sigma: f64,
    pub mean: Vec<f64>,
    pub axis_ratio: f64,
}

impl CmaEs {
    /// `mean0` in [0,1]^n, `sigma0` in normalised units, `lambda` = None for 4 + ⌊3 ln n⌋.
    pub fn new(mean0: &[f64], sigma0: f64, lambda: Option<usize>, seed: u64) -> Self {
        let n = mean0.len();
        let nf = n as f64;
        let lambda = lambda.unwrap_or(4 + (3.0 * nf.ln()).floor() as usize).max(2);
        let mu = lambda / 2;
        let raw: Vec<f64> = (1..=mu).map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - (i as f64).ln()).collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let c_1 = 2.0 / ((nf + 1.3).powi(2) + mu_eff);
        let c_mu = (1.0 - c_1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((nf + 2.0).powi(2) + mu_eff));
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        CmaEs {
            n,
            lambda,
            mu,
            weights,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c_1,
            c_mu,
            chi_n,
            mean: DVector::from_column_slice(mean0),
            sigma: sigma0,
            cov: DMatrix::identity(n, n),
            b: DMatrix::identity(n, n),
            d: DVector::from_element(n, 1.0),
            p_sigma: DVector::zeros(n),
            p_c: DVector::zeros(n),
            generation: 0,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    pub fn lambda(&self) -> usize {
        self.lambda
    }
    pub fn sigma(&self) -> f64 {
        self.sigma
    }
    pub fn mean(&self) -> &[f64] {
        self.mean.as_slice()
    }

    /// Largest standard deviation along a principal axis, normalised units.
    pub fn max_std(&self) -> f64 {
        self.sigma * self.d.max()
    }

    /// Draw one population (λ points in [0,1]^n).
    pub fn ask(&mut self) -> Vec<Vec<f64>> {
        let bd = &self.b * DMatrix::from_diagonal(&self.d);
        (0..self.lambda)
            .map(|_| {
                let mut x = DVector::zeros(self.n);
                for attempt in 0..=MAX_RESAMPLE {
                    let z = DVector::from_fn(self.n, |_, _| self.rng.sample::<f64, _>(StandardNormal));
                    x = &self.mean + self.sigma * (&bd * z);
                    if x.iter().all(|v| (0.0..=1.0).contains(v)) || attempt == MAX_RESAMPLE {
                        break;
                    }
                }
                x.iter().map(|v| v.clamp(0.0, 1.0)).collect()
            })
            .collect()
    }

    /// Update from a population and its scores (lower is better; +∞ allowed).
    pub fn tell(&mut self, points: &[Vec<f64>], scores: &[f64]) {
        let mut order: Vec<usize> = (0..points.len()).collect();
        order.sort_by(|&a, &b| scores[a].total_cmp(&scores[b]).then(a.cmp(&b)));
        let mu = self.mu.min(points.len());
        let old_mean = self.mean.clone();
        let ys: Vec<DVector<f64>> =
            order[..mu].iter().map(|&i| (DVector::from_column_slice(&points[i]) - &old_mean) / self.sigma).collect();
        let wsum: f64 = self.weights[..mu].iter().sum();
        let mut y_w = DVector::zeros(self.n);
        for (y, w) in ys.iter().zip(&self.weights) {
            y_w += y * (w / wsum);
        }
        self.mean = &old_mean + self.sigma * &y_w;

        // C^{-1/2} = B D^{-1} Bᵀ
        let d_inv = self.d.map(|v| 1.0 / v);
        let c_inv_sqrt = &self.b * DMatrix::from_diagonal(&d_inv) * self.b.transpose();
        let cs = self.c_sigma;
        self.p_sigma = (1.0 - cs) * &self.p_sigma + (cs * (2.0 - cs) * self.mu_eff).sqrt() * (c_inv_sqrt * &y_w);
        let g = (self.generation + 1) as f64;
        let ps_norm = self.p_sigma.norm();
        let h_sigma =
            if ps_norm / (1.0 - (1.0 - cs).powf(2.0 * g)).sqrt() < (1.4 + 2.0 / (self.n as f64 + 1.0)) * self.chi_n {
                1.0
            } else {
                0.0
            };
        let cc = self.c_c;
        self.p_c = (1.0 - cc) * &self.p_c + h_sigma * (cc * (2.0 - cc) * self.mu_eff).sqrt() * &y_w;
        let delta_h = (1.0 - h_sigma) * cc * (2.0 - cc);
        let mut rank_mu = DMatrix::zeros(self.n, self.n);
        for (y, w) in ys.iter().zip(&self.weights) {
            rank_mu += (w / wsum) * (y * y.transpose());
        }
        self.cov = (1.0 + self.c_1 * delta_h - self.c_1 - self.c_mu) * &self.cov
            + self.c_1 * (&self.p_c * self.p_c.transpose())
            + self.c_mu * rank_mu;
        self.sigma *= ((cs / self.d_sigma) * (ps_norm / self.chi_n - 1.0)).exp();
        self.sigma = self.sigma.min(1.0);
        self.generation += 1;
        self.decompose();
    }

    fn decompose(&mut self) {
        // Enforce symmetry, then eigen-decompose; guard against round-off negatives.
        let c = (&self.cov + self.cov.transpose()) * 0.5;
        let eig = SymmetricEigen::new(c.clone());
        self.cov = c;
        self.b = eig.eigenvectors;
        self.d = eig.eigenvalues.map(|v| v.max(1e-20).sqrt());
    }

    pub fn snapshot(&self) -> CmaSnapshot {
        CmaSnapshot {
            generation: self.generation,
            sigma: self.sigma,
            mean: self.mean.iter().copied().collect(),
            axis_ratio: self.d.max() / self.d.min(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ellipsoid(x: &[f64], c: &[f64]) -> f64 {
        x.iter().zip(c).enumerate().map(|(i, (v, c))| 10f64.powi(i as i32) * (v - c).powi(2)).sum()
    }

    #[test]
    fn converges_on_an_ill_conditioned_ellipsoid() {
        let c = [0.3, 0.7, 0.55, 0.2];
        let mut es = CmaEs::new(&[0.5; 4], 0.3, None, 7);
        for _ in 0..400 {
            let pop = es.ask();
            let f: Vec<f64> = pop.iter().map(|x| ellipsoid(x, &c)).collect();
            es.tell(&pop, &f);
        }
        for (m, c) in es.mean().iter().zip(c) {
            assert!((m - c).abs() < 1e-4, "mean {:?}", es.mean());
        }
        assert!(es.sigma() < 1e-3);
    }

    #[test]
    fn same_seed_same_populations() {
        let mut a = CmaEs::new(&[0.5; 3], 0.3, Some(8), 11);
        let mut b = CmaEs::new(&[0.5; 3], 0.3, Some(8), 11);
        for _ in 0..5 {
            let pa = a.ask();
            let pb = b.ask();
            assert_eq!(pa, pb);
            let f: Vec<f64> = pa.iter().map(|x| x.iter().sum()).collect();
            a.tell(&pa, &f);
            b.tell(&pb, &f);
        }
        let mut c = CmaEs::new(&[0.5; 3], 0.3, Some(8), 12);
        assert_ne!(c.ask(), a.ask());
    }

    #[test]
    fn a_minimum_on_the_bound_is_reached() {
        let mut es = CmaEs::new(&[0.5; 2], 0.3, None, 3);
        for _ in 0..200 {
            let pop = es.ask();
            assert!(pop.iter().flatten().all(|v| (0.0..=1.0).contains(v)));
            let f: Vec<f64> = pop.iter().map(|x| (x[0] - 1.2).powi(2) + (x[1] - 0.4).powi(2)).collect();
            es.tell(&pop, &f);
        }
        assert!(es.mean()[0] > 0.99 && (es.mean()[1] - 0.4).abs() < 1e-3, "{:?}", es.mean());
    }
}
