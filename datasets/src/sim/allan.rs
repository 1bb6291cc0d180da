//! Overlapping Allan deviation (IEEE Std 952-1997, Annex C) of a rate signal given as
//! increments over a constant period, and the read-offs used to check sensor models:
//! white-noise density (ARW/VRW) and bias instability.

use crate::presets::FLICKER_FLOOR_FACTOR;

/// One point of an Allan-deviation curve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AllanPoint {
    pub tau_s: f64,
    /// Allan deviation, in the unit of the rate (rad/s, m/s²).
    pub adev: f64,
    /// Number of terms in the overlapping sum (N − 2m).
    pub n_terms: usize,
}

/// Cluster sizes m, about `per_decade` per decade from 1 to N/3.
pub fn log_spaced_clusters(n: usize, per_decade: usize) -> Vec<usize> {
    let mut out = Vec::new();
    let max_m = n / 3;
    let mut x = 1.0f64;
    let f = 10f64.powf(1.0 / per_decade as f64);
    while (x as usize) <= max_m {
        let m = x as usize;
        if out.last() != Some(&m) {
            out.push(m);
        }
        x *= f;
    }
    out
}

/// Overlapping Allan deviation of increments `inc` (rate × tau0 each) for cluster sizes `ms`:
/// σ²(τ) = Σ_k (θ_{k+2m} − 2θ_{k+m} + θ_k)² / (2 τ² (N − 2m)), θ the running sum, τ = m·tau0.
pub fn overlapping_adev(inc: &[f64], tau0_s: f64, ms: &[usize]) -> Vec<AllanPoint> {
    let n = inc.len();
    // running sum with the mean rate removed (it cancels in the second difference anyway,
    // and keeping θ small keeps the differences exact)
    let mean = inc.iter().sum::<f64>() / n.max(1) as f64;
    let mut theta = Vec::with_capacity(n + 1);
    let mut s = 0.0;
    theta.push(0.0);
    for x in inc {
        s += x - mean;
        theta.push(s);
    }
    ms.iter()
        .filter(|&&m| m >= 1 && 2 * m < n)
        .map(|&m| {
            let terms = n + 1 - 2 * m;
            let mut acc = 0.0;
            for k in 0..terms {
                let d = theta[k + 2 * m] - 2.0 * theta[k + m] + theta[k];
                acc += d * d;
            }
            let tau = m as f64 * tau0_s;
            AllanPoint { tau_s: tau, adev: (acc / (2.0 * tau * tau * terms as f64)).sqrt(), n_terms: terms }
        })
        .collect()
}

/// White-noise density (ARW in rad/√s, VRW in m/s/√s) from the −½ slope: mean of σ(τ)·√τ over
/// the points with τ in [tau_lo, tau_hi].
pub fn white_density(curve: &[AllanPoint], tau_lo_s: f64, tau_hi_s: f64) -> Option<f64> {
    let v: Vec<f64> =
        curve.iter().filter(|p| p.tau_s >= tau_lo_s && p.tau_s <= tau_hi_s).map(|p| p.adev * p.tau_s.sqrt()).collect();
    if v.is_empty() {
        None
    } else {
        Some(v.iter().sum::<f64>() / v.len() as f64)
    }
}

/// Bias-instability coefficient B: the floor of the curve after removing the white-noise part
/// of density `white` (σ_B² = σ² − N²/τ), divided by 0.664, and the τ where it was read.
/// Only points with at least `min_terms` terms and where the white part is at most half of the
/// measured variance count (below that the difference is estimation noise).
pub fn bias_instability(curve: &[AllanPoint], white: f64, min_terms: usize) -> Option<(f64, f64)> {
    curve
        .iter()
        .filter(|p| p.n_terms >= min_terms && white * white / p.tau_s <= 0.5 * p.adev * p.adev)
        .map(|p| ((p.adev * p.adev - white * white / p.tau_s).max(0.0).sqrt(), p.tau_s))
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(s, tau)| (s / FLICKER_FLOOR_FACTOR, tau))
}

/// Allan variance of a first-order Gauss-Markov rate process of unit variance and correlation
/// time T at averaging time τ: (2T/τ)·[1 − (T/2τ)(3 − 4e^{−τ/T} + e^{−2τ/T})].
pub fn gauss_markov_avar_unit(tau_s: f64, corr_time_s: f64) -> f64 {
    let x = tau_s / corr_time_s;
    if x < 1e-2 {
        2.0 * x / 3.0 - 0.5 * x * x
    } else {
        (2.0 / x) * (1.0 - (3.0 - 4.0 * (-x).exp() + (-2.0 * x).exp()) / (2.0 * x))
    }
}

/// A white-noise + first-order Gauss-Markov model fitted to an Allan curve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WhiteGmFit {
    /// White-noise density (ARW/VRW).
    pub white: f64,
    /// Gauss-Markov σ and correlation time.
    pub gm_std: f64,
    pub gm_corr_time_s: f64,
    /// The bias-instability coefficient this corresponds to: Allan peak 0.6174·σ read as the
    /// flicker floor 0.664·B.
    pub bias_instability: f64,
    /// The correlation times whose best fit costs at most `CORR_TIME_BAND` × the best one's:
    /// how well the curve pins T down (an interval reaching an end of the grid is no
    /// measurement of T at that end).
    pub corr_time_lo_s: f64,
    pub corr_time_hi_s: f64,
    /// The ends of the grid of T searched.
    pub grid_lo_s: f64,
    pub grid_hi_s: f64,
}

/// Relative cost band of [`WhiteGmFit::corr_time_lo_s`]..`hi`: the overlapping Allan points
/// are strongly correlated, so the band is wide rather than a χ² quantile.
pub const CORR_TIME_BAND: f64 = 1.5;

/// Fit σ²(τ) = N²/τ + σ_gm²·g(τ; T) to the points with τ ≥ `tau_min_s` and at least
/// `min_terms` terms: for each T on a log grid, weighted linear least squares for (N², σ_gm²)
/// with relative-error weights (clusters per point / σ⁴); the best T wins. Unlike reading the
/// maximum of the curve, this is not biased upward by the scatter of the points.
pub fn fit_white_gauss_markov(curve: &[AllanPoint], tau_min_s: f64, min_terms: usize) -> Option<WhiteGmFit> {
    let pts: Vec<&AllanPoint> = curve.iter().filter(|p| p.tau_s >= tau_min_s && p.n_terms >= min_terms).collect();
    if pts.len() < 4 {
        return None;
    }
    let tau_max = pts.iter().map(|p| p.tau_s).fold(0.0, f64::max);
    let mut best: Option<(f64, WhiteGmFit)> = None;
    let mut profile: Vec<(f64, f64)> = Vec::new();
    let steps = 300;
    let grid_hi_s = tau_max * 10.0;
    for k in 0..=steps {
        let t = tau_min_s * (grid_hi_s / tau_min_s).powf(k as f64 / steps as f64);
        // normal equations of min Σ w (y − a x1 − b x2)², y = σ², x1 = 1/τ, x2 = g
        let (mut s11, mut s12, mut s22, mut r1, mut r2) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for p in &pts {
            let y = p.adev * p.adev;
            let w = (p.n_terms as f64 / p.tau_s) / (y * y);
            let (x1, x2) = (1.0 / p.tau_s, gauss_markov_avar_unit(p.tau_s, t));
            s11 += w * x1 * x1;
            s12 += w * x1 * x2;
            s22 += w * x2 * x2;
            r1 += w * x1 * y;
            r2 += w * x2 * y;
        }
        let det = s11 * s22 - s12 * s12;
        if det.abs() < 1e-300 {
            continue;
        }
        let a = (r1 * s22 - r2 * s12) / det;
        let b = (s11 * r2 - s12 * r1) / det;
        if a <= 0.0 || b <= 0.0 {
            continue;
        }
        let mut cost = 0.0;
        for p in &pts {
            let y = p.adev * p.adev;
            let w = (p.n_terms as f64 / p.tau_s) / (y * y);
            let e = y - a / p.tau_s - b * gauss_markov_avar_unit(p.tau_s, t);
            cost += w * e * e;
        }
        let fit = WhiteGmFit {
            white: a.sqrt(),
            gm_std: b.sqrt(),
            gm_corr_time_s: t,
            bias_instability: b.sqrt() * crate::presets::GM_ALLAN_PEAK_FACTOR / FLICKER_FLOOR_FACTOR,
            corr_time_lo_s: t,
            corr_time_hi_s: t,
            grid_lo_s: tau_min_s,
            grid_hi_s,
        };
        profile.push((t, cost));
        if best.map(|(c, _)| cost < c).unwrap_or(true) {
            best = Some((cost, fit));
        }
    }
    best.map(|(c, mut f)| {
        // the contiguous run of T around the best one within the band (a T whose (N², σ²) fit
        // is not physical counts as outside)
        let i = profile.iter().position(|(t, _)| *t == f.gm_corr_time_s).unwrap_or(0);
        let within = |k: usize| profile[k].1 <= CORR_TIME_BAND * c;
        let (mut lo, mut hi) = (i, i);
        while lo > 0 && within(lo - 1) && profile[lo - 1].0 * 1.2 > profile[lo].0 {
            lo -= 1;
        }
        while hi + 1 < profile.len() && within(hi + 1) && profile[hi + 1].0 < profile[hi].0 * 1.2 {
            hi += 1;
        }
        f.corr_time_lo_s = profile[lo].0;
        f.corr_time_hi_s = profile[hi].0;
        f
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::{GM_ALLAN_PEAK_FACTOR, GM_ALLAN_PEAK_TAU_FACTOR};
    use rand::{Rng, SeedableRng};
    use rand_distr::StandardNormal;

    #[test]
    fn white_noise_has_slope_minus_half_with_the_right_density() {
        let mut rng = rand_chacha::ChaCha20Rng::seed_from_u64(1);
        let (dt, n_density) = (0.01f64, 2.0e-3);
        let inc: Vec<f64> =
            (0..400_000).map(|_| n_density * dt.sqrt() * rng.sample::<f64, _>(StandardNormal)).collect();
        let c = overlapping_adev(&inc, dt, &log_spaced_clusters(inc.len(), 5));
        let n = white_density(&c, 0.05, 5.0).unwrap();
        assert!((n / n_density - 1.0).abs() < 0.03, "{n}");
    }

    #[test]
    fn gauss_markov_allan_peak_is_0618_sigma_at_189_tau() {
        let mut rng = rand_chacha::ChaCha20Rng::seed_from_u64(2);
        let (dt, tau_c, sigma) = (1.0f64, 20.0f64, 1.0f64);
        let phi = (-dt / tau_c).exp();
        let q = sigma * (1.0f64 - phi * phi).sqrt();
        let mut b = sigma * rng.sample::<f64, _>(StandardNormal);
        let inc: Vec<f64> = (0..1_000_000)
            .map(|_| {
                b = phi * b + q * rng.sample::<f64, _>(StandardNormal);
                b * dt
            })
            .collect();
        let ms: Vec<usize> = (10..120).collect();
        let c = overlapping_adev(&inc, dt, &ms);
        let peak = c.iter().max_by(|a, b| a.adev.total_cmp(&b.adev)).unwrap();
        assert!((peak.adev / GM_ALLAN_PEAK_FACTOR - 1.0).abs() < 0.03, "peak {}", peak.adev);
        let tau_ratio = peak.tau_s / tau_c;
        assert!((tau_ratio / GM_ALLAN_PEAK_TAU_FACTOR - 1.0).abs() < 0.15, "at {tau_ratio} τc");
        // the closed form agrees with the simulation
        let model = gauss_markov_avar_unit(peak.tau_s, tau_c).sqrt() * sigma;
        assert!((peak.adev / model - 1.0).abs() < 0.03, "{} vs {model}", peak.adev);
        let mut best = (0.0, 0.0);
        for k in 1..2000 {
            let x = k as f64 * 0.002;
            let v = gauss_markov_avar_unit(x, 1.0).sqrt();
            if v > best.0 {
                best = (v, x);
            }
        }
        assert!(
            (best.0 - GM_ALLAN_PEAK_FACTOR).abs() < 2e-4 && (best.1 - GM_ALLAN_PEAK_TAU_FACTOR).abs() < 0.01,
            "{best:?}"
        );
    }
}
