//! Uniform quintic B-splines (C⁴) and their penalized least-squares fit (P-splines, Eilers &
//! Marx 1996: B-spline basis on equally spaced knots, a difference penalty on the coefficients).
//!
//! The basis is evaluated with the Cox–de Boor recursion on cardinal knots; derivatives use the
//! differenced coefficients on the lower-degree bases of the same recursion. The normal equations
//! are banded (half bandwidth = degree) and solved by a banded Cholesky factorisation.

use super::jet::Jet;

pub const DEGREE: usize = 5;

/// s(t) = Σ_j c_j B_j((t − t0)/h), B_j the cardinal quintic B-spline on [j, j + 6).
#[derive(Clone, Debug, PartialEq)]
pub struct UniformSpline {
    pub t0_s: f64,
    pub knot_step_s: f64,
    /// n_intervals + DEGREE coefficients.
    pub coef: Vec<f64>,
}

/// Cardinal B-spline values of degrees 0..=DEGREE on one knot interval at local parameter u.
/// `table[k][m]` is the degree-k basis function B_{i−k+m}, m = 0..=k.
#[inline]
fn basis_table(u: f64) -> [[f64; DEGREE + 1]; DEGREE + 1] {
    let mut t = [[0.0; DEGREE + 1]; DEGREE + 1];
    t[0][0] = 1.0;
    for k in 1..=DEGREE {
        let inv_k = 1.0 / k as f64;
        for m in 0..=k {
            let left = if m >= 1 { t[k - 1][m - 1] } else { 0.0 };
            let right = if m < k { t[k - 1][m] } else { 0.0 };
            t[k][m] = ((u + (k - m) as f64) * left + ((m + 1) as f64 - u) * right) * inv_k;
        }
    }
    t
}

impl UniformSpline {
    pub fn n_intervals(&self) -> usize {
        self.coef.len() - DEGREE
    }
    pub fn t_end_s(&self) -> f64 {
        self.t0_s + self.knot_step_s * self.n_intervals() as f64
    }

    #[inline]
    fn locate(&self, t: f64) -> (usize, f64) {
        let x = (t - self.t0_s) / self.knot_step_s;
        let n = self.n_intervals();
        let i = if x <= 0.0 { 0 } else { (x.floor() as usize).min(n - 1) };
        (i, x - i as f64)
    }

    /// Value and first three derivatives at t (extrapolates the end polynomials outside).
    #[inline]
    pub fn eval(&self, t: f64) -> Jet {
        let (i, u) = self.locate(t);
        let b = basis_table(u);
        self.eval_located(i, &b)
    }

    /// Knot interval and basis table at t, to evaluate several splines on the same knots.
    #[inline]
    pub fn locate_basis(&self, t: f64) -> (usize, [[f64; DEGREE + 1]; DEGREE + 1]) {
        let (i, u) = self.locate(t);
        (i, basis_table(u))
    }

    /// Evaluate with a basis table from `locate_basis` of a spline on the same knots.
    #[inline]
    pub fn eval_located(&self, i: usize, b: &[[f64; DEGREE + 1]; DEGREE + 1]) -> Jet {
        let c = &self.coef[i..i + DEGREE + 1];
        let mut v = 0.0;
        for m in 0..=5 {
            v += c[m] * b[5][m];
        }
        let mut d1 = 0.0;
        for m in 0..=4 {
            d1 += (c[m + 1] - c[m]) * b[4][m];
        }
        let mut d2 = 0.0;
        for m in 0..=3 {
            d2 += (c[m + 2] - 2.0 * c[m + 1] + c[m]) * b[3][m];
        }
        let mut d3 = 0.0;
        for m in 0..=2 {
            d3 += (c[m + 3] - 3.0 * c[m + 2] + 3.0 * c[m + 1] - c[m]) * b[2][m];
        }
        let ih = 1.0 / self.knot_step_s;
        Jet([v, d1 * ih, d2 * ih * ih, d3 * ih * ih * ih])
    }

    /// Penalized weighted least squares: minimise Σ w_k (y_k − s(t_k))² + λ Σ (Δ³c)².
    /// Knots every `knot_step_s` from `t0_s` to at least `t1_s`. Returns `None` when the normal
    /// equations are not positive definite (no data, λ = 0 with gaps).
    pub fn fit(t0_s: f64, t1_s: f64, knot_step_s: f64, t: &[f64], y: &[f64], w: &[f64], lambda: f64) -> Option<Self> {
        assert_eq!(t.len(), y.len());
        assert_eq!(t.len(), w.len());
        let n_int = (((t1_s - t0_s) / knot_step_s).ceil() as usize).max(1);
        let n = n_int + DEGREE;
        const BW: usize = DEGREE; // half bandwidth
                                  // lower band storage: a[r*(BW+1) + (r − c)] = A[r][c], c ≤ r
        let mut a = vec![0.0; n * (BW + 1)];
        let mut rhs = vec![0.0; n];
        let mut s = UniformSpline { t0_s, knot_step_s, coef: vec![0.0; n] };
        for k in 0..t.len() {
            if w[k] == 0.0 {
                continue;
            }
            let (i, u) = s.locate(t[k]);
            let b = basis_table(u)[DEGREE];
            for p in 0..=DEGREE {
                let r = i + p;
                rhs[r] += w[k] * y[k] * b[p];
                for q in 0..=p {
                    let c = i + q;
                    a[r * (BW + 1) + (r - c)] += w[k] * b[p] * b[q];
                }
            }
        }
        // third-difference penalty: rows d = [−1, 3, −3, 1] on c_r..c_{r+3}
        let d = [-1.0, 3.0, -3.0, 1.0];
        for r0 in 0..n.saturating_sub(3) {
            for p in 0..4 {
                for q in 0..=p {
                    let (rr, cc) = (r0 + p, r0 + q);
                    a[rr * (BW + 1) + (rr - cc)] += lambda * d[p] * d[q];
                }
            }
        }
        // banded Cholesky, in place: A = L Lᵀ
        for j in 0..n {
            let lo = j.saturating_sub(BW);
            for i in lo..=j {
                let mut sum = a[j * (BW + 1) + (j - i)];
                let klo = lo.max(i.saturating_sub(BW));
                for k in klo..i {
                    sum -= a[j * (BW + 1) + (j - k)] * a[i * (BW + 1) + (i - k)];
                }
                if i == j {
                    if sum <= 0.0 || !sum.is_finite() {
                        return None;
                    }
                    a[j * (BW + 1)] = sum.sqrt();
                } else {
                    a[j * (BW + 1) + (j - i)] = sum / a[i * (BW + 1)];
                }
            }
        }
        // forward: L z = rhs
        let mut z = rhs;
        for j in 0..n {
            let lo = j.saturating_sub(BW);
            let mut sum = z[j];
            for k in lo..j {
                sum -= a[j * (BW + 1) + (j - k)] * z[k];
            }
            z[j] = sum / a[j * (BW + 1)];
        }
        // backward: Lᵀ c = z
        for j in (0..n).rev() {
            let mut sum = z[j];
            for r in (j + 1)..(j + 1 + BW).min(n) {
                sum -= a[r * (BW + 1) + (r - j)] * z[r];
            }
            z[j] = sum / a[j * (BW + 1)];
        }
        s.coef = z;
        Some(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_is_a_partition_of_unity() {
        for &u in &[0.0, 0.3, 0.999] {
            let b = basis_table(u);
            for k in 0..=DEGREE {
                let s: f64 = b[k][..=k].iter().sum();
                assert!((s - 1.0).abs() < 1e-14, "degree {k}: {s}");
            }
        }
    }

    #[test]
    fn fit_reproduces_a_smooth_function_and_its_derivatives() {
        let f = |t: f64| (0.3 * t).sin() * 5.0 + 0.01 * t * t;
        let df = |t: f64| 1.5 * (0.3 * t).cos() + 0.02 * t;
        let d2f = |t: f64| -0.45 * (0.3 * t).sin() + 0.02;
        let d3f = |t: f64| -0.135 * (0.3 * t).cos();
        let ts: Vec<f64> = (0..=400).map(|k| k as f64 * 0.1).collect();
        let ys: Vec<f64> = ts.iter().map(|&t| f(t)).collect();
        let w = vec![1.0; ts.len()];
        let s = UniformSpline::fit(0.0, 40.0, 0.5, &ts, &ys, &w, 1e-9).unwrap();
        for k in 0..200 {
            let t = 2.0 + k as f64 * 0.18;
            let j = s.eval(t);
            assert!((j.0[0] - f(t)).abs() < 1e-7, "value at {t}");
            assert!((j.0[1] - df(t)).abs() < 1e-6, "d1 at {t}");
            assert!((j.0[2] - d2f(t)).abs() < 1e-5, "d2 at {t}");
            assert!((j.0[3] - d3f(t)).abs() < 1e-4, "d3 at {t}");
        }
    }
}
