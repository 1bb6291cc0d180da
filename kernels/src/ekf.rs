//! The error model (the paper's 21 states and the fixes' Gauss-Markov error, `state`): the sparse system matrix F, covariance propagation with
//! Φ = I + F·dt and trapezoidal Q, and the Joseph-form measurement update.
//!
//! Conventions: δx = x̂ − x for every state; φ with ned_from_body_est = (I − φ×)·ned_from_body.
//! Error dynamics (Shin 2005 / Groves 2013 §14.2, written for this convention):
//!   δṙ = F_rr δr + δv
//!   δv̇ = F_vr δr + F_vv δv + (fⁿ×) φ − C δb_a − C diag(f^b) δs_a
//!   φ̇  = F_φr δr + F_φv δv − (ω_inⁿ×) φ + C δb_g + C diag(ω_ib^b) δs_g
//!   ḃ = −b/T + w (first-order Gauss-Markov), likewise for scale factors.
//!
//! Higher order: Φ = I + F·dt is first order per 5 ms step; the neglected ½F²dt² terms are
//! below 1e-9 of P per step at land-vehicle dynamics (and the covariance is re-linearised every
//! step), which the Schuler and numerical-linearisation tests confirm.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::earth;
use crate::mech::NavNominal;
use crate::params::ImuNoise;
use crate::rot::skew;
use crate::state::*;

pub type Cov = SMatrix<f64, N_STATES, N_STATES>;
pub type StateVec = SVector<f64, N_STATES>;

/// Capacity of the sparse F (the structural non-zeros are ≤ 130).
pub const F_CAP: usize = 160;

/// F as a list of non-zeros (row, col, value). The same layout is used by the WGSL kernel.
#[derive(Clone, Debug)]
pub struct SparseF {
    pub len: usize,
    pub row: [u8; F_CAP],
    pub col: [u8; F_CAP],
    pub val: [f64; F_CAP],
}

impl Default for SparseF {
    fn default() -> Self {
        SparseF { len: 0, row: [0; F_CAP], col: [0; F_CAP], val: [0.0; F_CAP] }
    }
}

impl SparseF {
    #[inline]
    fn push(&mut self, r: usize, c: usize, v: f64) {
        if v != 0.0 {
            self.row[self.len] = r as u8;
            self.col[self.len] = c as u8;
            self.val[self.len] = v;
            self.len += 1;
        }
    }
    #[inline]
    fn push3(&mut self, r0: usize, c0: usize, m: &Matrix3<f64>) {
        for i in 0..3 {
            for j in 0..3 {
                self.push(r0 + i, c0 + j, m[(i, j)]);
            }
        }
    }
    pub fn to_dense(&self) -> Cov {
        let mut f = Cov::zeros();
        for k in 0..self.len {
            f[(self.row[k] as usize, self.col[k] as usize)] += self.val[k];
        }
        f
    }
}

/// Build F at the current nominal state, with the corrected specific force and angular rate
/// in the body frame (m/s², rad/s).
pub fn system_matrix(
    nav: &NavNominal,
    accel_in_body_m_s2: &Vector3<f64>,
    gyro_in_body_rad_s: &Vector3<f64>,
    noise: &ImuNoise,
    f: &mut SparseF,
) {
    f.len = 0;
    let lat = nav.lat_rad;
    let h = nav.h_m;
    let (rm, rn) = earth::radii_m(lat);
    let (rmh, rnh) = (rm + h, rn + h);
    let v = nav.vel_ned_m_s;
    let (vn, ve, vd) = (v.x, v.y, v.z);
    let (sl, cl) = lat.sin_cos();
    let tl = sl / cl;
    let wie = earth::WGS84_WIE_RAD_S;
    let g = earth::normal_gravity_m_s2(lat, h);
    let c = *nav.ned_from_body.to_rotation_matrix().matrix();

    // δr
    let f_rr = Matrix3::new(
        -vd / rmh,
        0.0,
        vn / rmh, //
        ve * tl / rnh,
        -(vd + vn * tl) / rnh,
        ve / rnh, //
        0.0,
        0.0,
        0.0,
    );
    f.push3(POS, POS, &f_rr);
    f.push3(POS, VEL, &Matrix3::identity());

    // δv
    let f_vr = Matrix3::new(
        -2.0 * ve * wie * cl / rmh - ve * ve / (rnh * rmh * cl * cl),
        0.0,
        vn * vd / (rmh * rmh) - ve * ve * tl / (rnh * rnh),
        2.0 * wie * (vn * cl - vd * sl) / rmh + vn * ve / (rnh * rmh * cl * cl),
        0.0,
        (ve * vd + vn * ve * tl) / (rnh * rnh),
        2.0 * wie * ve * sl / rmh,
        0.0,
        -ve * ve / (rnh * rnh) - vn * vn / (rmh * rmh) + 2.0 * g / ((rm * rn).sqrt() + h),
    );
    let f_vv = Matrix3::new(
        vd / rmh,
        -2.0 * (wie * sl + ve * tl / rnh),
        vn / rmh,
        2.0 * wie * sl + ve * tl / rnh,
        (vd + vn * tl) / rnh,
        2.0 * wie * cl + ve / rnh,
        -2.0 * vn / rmh,
        -2.0 * (wie * cl + ve / rnh),
        0.0,
    );
    let f_n = c * accel_in_body_m_s2;
    f.push3(VEL, POS, &f_vr);
    f.push3(VEL, VEL, &f_vv);
    f.push3(VEL, ATT, &skew(&f_n));
    f.push3(VEL, BA, &(-c));
    f.push3(VEL, SA, &(-c * Matrix3::from_diagonal(accel_in_body_m_s2)));

    // φ
    let f_pr = Matrix3::new(
        -wie * sl / rmh,
        0.0,
        ve / (rnh * rnh),
        0.0,
        0.0,
        -vn / (rmh * rmh),
        -wie * cl / rmh - ve / (rmh * rnh * cl * cl),
        0.0,
        -ve * tl / (rnh * rnh),
    );
    let f_pv = Matrix3::new(0.0, 1.0 / rnh, 0.0, -1.0 / rmh, 0.0, 0.0, 0.0, -tl / rnh, 0.0);
    // earth rate + transport rate (earth::earth_rate_ned_rad_s + transport_rate_ned_rad_s, with
    // tan = sin/cos)
    let w_in = Vector3::new(wie * cl, 0.0, -wie * sl) + Vector3::new(ve / rnh, -vn / rmh, -ve * tl / rnh);
    f.push3(ATT, POS, &f_pr);
    f.push3(ATT, VEL, &f_pv);
    f.push3(ATT, ATT, &(-skew(&w_in)));
    f.push3(ATT, BG, &c);
    f.push3(ATT, SG, &(c * Matrix3::from_diagonal(gyro_in_body_rad_s)));

    // Gauss-Markov (or random walk: no decay term)
    for (blk, tau) in
        [(BG, noise.corr_time_s[0]), (BA, noise.corr_time_s[1]), (SG, noise.corr_time_s[2]), (SA, noise.corr_time_s[3])]
    {
        for i in 0..3 {
            f.push(blk + i, blk + i, imu_error_f(tau));
        }
    }
}

/// The F diagonal of an IMU-error state (bias or scale) of correlation time `corr_time_s`:
/// −1/τ for a first-order Gauss-Markov process (τ > 0), 0 for a random walk (τ < 0, see
/// [`imu_error_q`]). The one place this rule is written on the CPU (`filter.wgsl`'s
/// `imu_error_f` mirrors it).
#[inline(always)]
pub fn imu_error_f(corr_time_s: f64) -> f64 {
    if corr_time_s > 0.0 {
        -1.0 / corr_time_s
    } else {
        0.0
    }
}

/// The continuous process-noise density q of an IMU-error state of σ `std` and correlation
/// time `corr_time_s`: 2σ²/τ for a Gauss-Markov process (its steady-state variance σ²), and for
/// a random walk (encoded as τ < 0) the same 2σ²/|τ| without the decay: the τ → ∞ limit of a
/// Gauss-Markov process at a fixed q, whose variance grows by q·dt and never levels off. A
/// random walk of density K and prior σ is thus τ = −2σ²/K² (`ImuNoise::random_walk_corr_time_s`).
#[inline(always)]
pub fn imu_error_q(std: f64, corr_time_s: f64) -> f64 {
    2.0 * std * std / corr_time_s.abs()
}

/// Continuous process noise G·Qc·Gᵀ in its block form: the rotated white-noise blocks of δv
/// and φ, and the Gauss-Markov diagonal of the 12 IMU-error states.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProcessNoise {
    pub vel: Matrix3<f64>,
    pub att: Matrix3<f64>,
    /// Diagonal of states BG..SA+3 (index 0 = BG).
    pub imu_diag: [f64; 12],
}

impl ProcessNoise {
    pub fn to_dense(&self) -> Cov {
        let mut q = Cov::zeros();
        q.fixed_view_mut::<3, 3>(VEL, VEL).copy_from(&self.vel);
        q.fixed_view_mut::<3, 3>(ATT, ATT).copy_from(&self.att);
        for i in 0..12 {
            q[(BG + i, BG + i)] = self.imu_diag[i];
        }
        q
    }
}

pub fn process_noise(nav: &NavNominal, noise: &ImuNoise) -> ProcessNoise {
    let c = *nav.ned_from_body.to_rotation_matrix().matrix();
    let sq = |a: [f64; 3]| Matrix3::from_diagonal(&Vector3::new(a[0] * a[0], a[1] * a[1], a[2] * a[2]));
    let mut imu_diag = [0.0; 12];
    let gm = [
        (noise.gyro_bias_std_rad_s, noise.corr_time_s[0]),
        (noise.accel_bias_std_m_s2, noise.corr_time_s[1]),
        (noise.gyro_scale_std, noise.corr_time_s[2]),
        (noise.accel_scale_std, noise.corr_time_s[3]),
    ];
    for (g, (std, tau)) in gm.iter().enumerate() {
        for i in 0..3 {
            imu_diag[3 * g + i] = imu_error_q(std[i], *tau);
        }
    }
    ProcessNoise {
        vel: c * sq(noise.vrw_m_s_sqrt_s) * c.transpose(),
        att: c * sq(noise.arw_rad_sqrt_s) * c.transpose(),
        imu_diag,
    }
}

/// Add `k`·Q to a row-major covariance.
#[inline(always)]
fn add_q(a: &mut [[f64; N_STATES]; N_STATES], q: &ProcessNoise, k: f64) {
    for i in 0..3 {
        for j in 0..3 {
            a[VEL + i][VEL + j] += k * q.vel[(i, j)];
            a[ATT + i][ATT + j] += k * q.att[(i, j)];
        }
    }
    for i in 0..12 {
        a[BG + i][BG + i] += k * q.imu_diag[i];
    }
}

/// M ← Φ·A for a row-major A: m[i] = a[i] + dt Σ_k F[i][k] a[k] (rows, vectorisable).
#[inline(always)]
fn phi_times(a: &[[f64; N_STATES]; N_STATES], f: &SparseF, dt_s: f64, m: &mut [[f64; N_STATES]; N_STATES]) {
    *m = *a;
    for e in 0..f.len {
        let (i, k, v) = (f.row[e] as usize, f.col[e] as usize, f.val[e] * dt_s);
        let src = a[k];
        let dst = &mut m[i];
        for j in 0..N_STATES {
            dst[j] += v * src[j];
        }
    }
}

/// Like `phi_times` but only the upper triangle (j ≥ i) of the result, for a symmetric one.
#[inline(always)]
fn phi_times_upper(a: &[[f64; N_STATES]; N_STATES], f: &SparseF, dt_s: f64, m: &mut [[f64; N_STATES]; N_STATES]) {
    for i in 0..N_STATES {
        m[i][i..].copy_from_slice(&a[i][i..]);
    }
    for e in 0..f.len {
        let (i, k, v) = (f.row[e] as usize, f.col[e] as usize, f.val[e] * dt_s);
        let src = &a[k][i..];
        let dst = &mut m[i][i..];
        for (d, s) in dst.iter_mut().zip(src) {
            *d += v * s;
        }
    }
}

/// P ← Φ (P + ½·dt·Q) Φᵀ + ½·dt·Q, with Φ = I + F·dt — the trapezoidal
/// Qd = ½(Φ Q Φᵀ + Q)·dt folded into one propagation. With A symmetric, Φ A Φᵀ = Φ (Φ A)ᵀ:
/// two sparse row passes and one transpose, O(21·nnz(F)). P's column-major storage is read as
/// row-major rows, which is the same matrix because P is symmetric.
///
/// On x86-64 CPUs with AVX2 and FMA (detected at run time) the same code is compiled for those
/// instructions; results then differ from the SSE2 path in the last bits only (FMA rounding).
pub fn propagate_covariance(p: &mut Cov, f: &SparseF, q: &ProcessNoise, dt_s: f64) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports the features the function is compiled for.
            unsafe { propagate_avx2(p, f, q, dt_s) };
            return;
        }
    }
    propagate_generic(p, f, q, dt_s)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn propagate_avx2(p: &mut Cov, f: &SparseF, q: &ProcessNoise, dt_s: f64) {
    propagate_generic(p, f, q, dt_s)
}

#[inline(always)]
fn propagate_generic(p: &mut Cov, f: &SparseF, q: &ProcessNoise, dt_s: f64) {
    const N: usize = N_STATES;
    let rows: &mut [[f64; N]] = bytemuck::cast_slice_mut(p.as_mut_slice());
    let a: &mut [[f64; N]; N] = rows.try_into().expect("21 rows");
    add_q(a, q, 0.5 * dt_s);
    let mut m = [[0.0f64; N]; N];
    phi_times(a, f, dt_s, &mut m);
    // a ← mᵀ
    for i in 0..N {
        for j in 0..N {
            a[j][i] = m[i][j];
        }
    }
    // the result is symmetric: only its upper triangle is computed, then mirrored
    phi_times_upper(a, f, dt_s, &mut m);
    add_q(&mut m, q, 0.5 * dt_s);
    for i in 0..N {
        for j in i..N {
            let v = m[i][j];
            a[i][j] = v;
            a[j][i] = v;
        }
    }
}

/// Result of one measurement update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UpdateOutcome {
    /// Normalised innovation squared νᵀS⁻¹ν (with the R given, before any judgment).
    pub nis: f64,
    /// ½(ln det(2πS) + NIS).
    pub nll: f64,
    pub accepted: bool,
    /// The factor on R the update was applied with: 1 at full weight, above 1 where the
    /// gate inflated R or down-weighted the measurement (0 when not applied).
    pub r_scale: f64,
}

/// How an update's NIS is judged before it is applied ([`joseph_update`]); the one rule of
/// the CPU kernels, mirrored by `gate_r_scale` in `wgsl/filter.wgsl`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Gate {
    /// Always applied at full weight.
    Open,
    /// χ² gate: beyond `chi2` rejected, or with `inflate` applied with R × NIS/`chi2`.
    Chi2 { chi2: f64, inflate: bool },
    /// IGG-III robust weighting (Yang et al., 2002, on the Mahalanobis distance d = √NIS):
    /// full weight for d ≤ k0, weight w = (k0/d)·((k1 − d)/(k1 − k0))² (R / w) for
    /// k0 < d ≤ k1, excluded beyond k1 (and where w < [`IGG3_MIN_WEIGHT`]), with k0² =
    /// `k0_chi2` and k1² = `k1_chi2`. With `way_back` (a run of measurements that keeps
    /// disagreeing) every update beyond k0 is applied Huber-style, R × NIS/k0², so the filter
    /// cannot lock itself onto a wrong state by excluding everything that would correct it.
    /// That brings the NIS to k0² only where R dominates S; where the filter's own variance
    /// does (P grown over a run of exclusions beside a centimetre RTK fix) it takes nearly the
    /// whole innovation in one step. `bounded` makes the pull bounded everywhere:
    /// R × max(1, NIS·(1 + a)/k0² − a) with a = tr(HPHᵀ)/tr(R), which gives NIS k0² exactly
    /// where HPHᵀ ∝ R (a pull of about k0²·P/|ν| per fix: right where the fixes are wrong, too
    /// slow where an overconfident filter is; `UpdateParams::gnss_robust_way_back_bounded`).
    Igg3 { k0_chi2: f64, k1_chi2: f64, way_back: bool, bounded: bool },
    /// Never applied (its NIS still computed and recorded): a GNSS fix on the judgment's fault
    /// track.
    Closed,
}

impl Gate {
    /// The factor on R for an update of this NIS, None when it is not applied;
    /// `hph_over_r` = tr(HPHᵀ)/tr(R), the share of the filter's own variance in S (only the
    /// way back uses it).
    pub fn r_scale(&self, nis: f64, hph_over_r: f64) -> Option<f64> {
        match *self {
            Gate::Open => Some(1.0),
            Gate::Closed => None,
            Gate::Chi2 { chi2, inflate } => {
                if chi2 <= 0.0 || nis <= chi2 {
                    Some(1.0)
                } else if inflate {
                    Some(nis / chi2)
                } else {
                    None
                }
            }
            Gate::Igg3 { k0_chi2, k1_chi2, way_back, bounded } => {
                if nis <= k0_chi2 {
                    Some(1.0)
                } else if way_back {
                    let a = if bounded { hph_over_r } else { 0.0 };
                    Some((nis * (1.0 + a) / k0_chi2 - a).max(1.0))
                } else if nis <= k1_chi2 {
                    let (d, k0, k1) = (nis.sqrt(), k0_chi2.sqrt(), k1_chi2.sqrt());
                    let t = (k1 - d) / (k1 - k0);
                    let w = (k0 / d) * t * t;
                    (w >= IGG3_MIN_WEIGHT).then(|| 1.0 / w)
                } else {
                    None
                }
            }
        }
    }
}

/// Below this IGG-III weight a measurement is excluded (R × 1000 adds no information worth
/// the arithmetic, and keeps R finite in f32).
pub const IGG3_MIN_WEIGHT: f64 = 1e-3;

/// Why an update could not be applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum UpdateError {
    #[error("innovation covariance is not positive definite")]
    SingularInnovation,
    #[error("negative variance on state {0} after the update")]
    NegativeVariance(usize),
    #[error("non-finite value in the state or covariance")]
    NonFinite,
}

/// Joseph-form update with an m-dimensional measurement z = H δx + v, R = diag(r).
/// Writes the estimated error into `dx` (to be fed back by the caller). The gate judges the
/// NIS: not applied (`accepted` false), or applied with R scaled by [`Gate::r_scale`].
pub fn joseph_update<const M: usize>(
    p: &mut Cov,
    dx: &mut StateVec,
    h: &SMatrix<f64, M, N_STATES>,
    z: &SVector<f64, M>,
    r_diag: &SVector<f64, M>,
    gate: Gate,
) -> Result<UpdateOutcome, UpdateError> {
    let pht = *p * h.transpose();
    let mut r = SMatrix::<f64, M, M>::from_diagonal(r_diag);
    let hph = h * pht;
    let mut s = hph + r;
    let nu = z - h * *dx;
    let s_chol = s.cholesky().ok_or(UpdateError::SingularInnovation)?;
    let nis = nu.dot(&s_chol.solve(&nu));
    let ln_det = 2.0 * s_chol.l_dirty().diagonal().map(|x| x.ln()).sum();
    let nll = 0.5 * (ln_det + M as f64 * (2.0 * std::f64::consts::PI).ln() + nis);
    let hph_over_r = hph.trace() / r_diag.sum();
    let Some(r_scale) = gate.r_scale(nis, hph_over_r) else {
        return Ok(UpdateOutcome { nis, nll, accepted: false, r_scale: 0.0 });
    };
    let mut s_inv_chol = s_chol;
    if r_scale != 1.0 {
        r *= r_scale;
        s = hph + r;
        s_inv_chol = s.cholesky().ok_or(UpdateError::SingularInnovation)?;
    }
    let k = s_inv_chol.solve(&pht.transpose()).transpose(); // K = P Hᵀ S⁻¹
    *dx += k * nu;
    // Joseph form (I − KH) P (I − KH)ᵀ + K R Kᵀ, its two products taken with the rank-m
    // factors (B = P − K·(HP), B (I − KH)ᵀ = B − (B Hᵀ) Kᵀ): the same product, ≈ 4·m·21²
    // multiply-adds instead of 2·21³. HP = (P Hᵀ)ᵀ exactly, P being symmetric.
    let b = *p - k * pht.transpose();
    let mut pn = b - (b * h.transpose()) * k.transpose() + k * r * k.transpose();
    pn = 0.5 * (pn + pn.transpose());
    for i in 0..N_STATES {
        let d = pn[(i, i)];
        if !d.is_finite() {
            return Err(UpdateError::NonFinite);
        }
        if d < 0.0 {
            return Err(UpdateError::NegativeVariance(i));
        }
    }
    *p = pn;
    Ok(UpdateOutcome { nis, nll, accepted: true, r_scale })
}

/// S⁻¹ = (H P Hᵀ + R)⁻¹ and K = P Hᵀ S⁻¹ of an update about the prior `p` (for a smoother's
/// record of the forward pass; [`joseph_update`] keeps its own arithmetic). NaN where S is
/// not positive definite.
pub fn update_terms<const M: usize>(
    p: &Cov,
    h: &SMatrix<f64, M, N_STATES>,
    r_diag: &SVector<f64, M>,
) -> (SMatrix<f64, M, M>, SMatrix<f64, N_STATES, M>) {
    let pht = *p * h.transpose();
    let s = h * pht + SMatrix::<f64, M, M>::from_diagonal(r_diag);
    match s.cholesky() {
        Some(c) => {
            let s_inv = c.inverse();
            let s_inv = 0.5 * (s_inv + s_inv.transpose());
            (s_inv, pht * s_inv)
        }
        None => (SMatrix::repeat(f64::NAN), SMatrix::repeat(f64::NAN)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rot::quat_from_euler;

    /// IGG-III: full weight up to k0², a weight falling continuously from 1 towards 0 at k1²,
    /// excluded beyond (and where the weight is below IGG3_MIN_WEIGHT); on the way back every
    /// fix beyond k0² is taken with R × NIS/k0²; the χ² gate rejects or inflates as before.
    #[test]
    fn igg3_weighs_full_then_less_then_excludes() {
        let g = Gate::Igg3 { k0_chi2: 30.0, k1_chi2: 400.0, way_back: false, bounded: false };
        assert_eq!(g.r_scale(3.0, 0.0), Some(1.0));
        assert_eq!(g.r_scale(30.0, 0.0), Some(1.0));
        let just_above = g.r_scale(30.0 + 1e-6, 0.0).unwrap();
        assert!((just_above - 1.0).abs() < 1e-4, "{just_above}");
        let mut last = 1.0;
        for nis in [40.0, 80.0, 160.0, 300.0, 350.0] {
            let s = g.r_scale(nis, 0.0).unwrap();
            assert!(s > last, "NIS {nis}: R × {s} after R × {last}");
            last = s;
        }
        assert_eq!(g.r_scale(380.0, 0.0), None);
        assert_eq!(g.r_scale(1e4, 0.0), None);
        let back = Gate::Igg3 { k0_chi2: 30.0, k1_chi2: 400.0, way_back: true, bounded: false };
        let bounded = Gate::Igg3 { k0_chi2: 30.0, k1_chi2: 400.0, way_back: true, bounded: true };
        assert_eq!(back.r_scale(10.0, 0.0), Some(1.0));
        assert_eq!(back.r_scale(1e4, 0.0), Some(1e4 / 30.0));
        assert_eq!(Gate::Chi2 { chi2: 11.34, inflate: false }.r_scale(12.0, 0.0), None);
        assert_eq!(Gate::Chi2 { chi2: 11.34, inflate: true }.r_scale(22.68, 0.0), Some(2.0));
        assert_eq!(Gate::Chi2 { chi2: 0.0, inflate: false }.r_scale(1e9, 0.0), Some(1.0));
        assert_eq!(Gate::Open.r_scale(1e9, 0.0), Some(1.0));
        // the filter's own variance in S: the way back scales R further, never below 1
        assert_eq!(back.r_scale(60.0, 3.0), Some(2.0), "unbounded: R × NIS/k0²");
        assert_eq!(bounded.r_scale(60.0, 3.0), Some(60.0 * 4.0 / 30.0 - 3.0));
        let just_above = bounded.r_scale(30.0 * (1.0 + 1e-12), 100.0).unwrap();
        assert!((just_above - 1.0).abs() < 1e-6, "continuous at k0²: R × {just_above}");
        assert_eq!(g.r_scale(40.0, 100.0), g.r_scale(40.0, 0.0), "only the way back uses it");
    }

    /// The way back brings the fix's NIS to k0² also where the filter's own variance dominates
    /// S (P grown over a run of exclusions beside a centimetre RTK fix): its pull is bounded,
    /// where R × NIS/k0² alone would take nearly the whole innovation in one step.
    #[test]
    fn way_back_bounds_the_pull_where_p_dominates_s() {
        let mut p0 = Cov::zeros();
        for i in 0..N_STATES {
            p0[(i, i)] = 1e-4;
        }
        for i in 0..3 {
            p0[(POS + i, POS + i)] = 0.35 * 0.35;
        }
        let mut h = SMatrix::<f64, 3, N_STATES>::zeros();
        for i in 0..3 {
            h[(i, POS + i)] = 1.0;
        }
        let r = SVector::<f64, 3>::repeat(0.02 * 0.02);
        let z = SVector::<f64, 3>::new(3.0, -2.0, 0.5); // NIS ≈ 109
        let k0_chi2 = 11.34;
        let gate = Gate::Igg3 { k0_chi2, k1_chi2: 50.0, way_back: true, bounded: true };
        let (mut p, mut dx) = (p0, StateVec::zeros());
        let o = joseph_update(&mut p, &mut dx, &h, &z, &r, gate).unwrap();
        assert!(o.accepted && o.nis > 100.0, "{o:?}");
        // the NIS with the R it was applied with is k0² (HPHᵀ ∝ R here)
        let s_used = h * p0 * h.transpose() + SMatrix::<f64, 3, 3>::from_diagonal(&(r * o.r_scale));
        let nis_used = z.dot(&(s_used.try_inverse().unwrap() * z));
        assert!((nis_used - k0_chi2).abs() < 1e-9 * k0_chi2, "NIS {nis_used} with R × {}", o.r_scale);
        // a pull of √k0² σ of the filter's position at most, not the 3.6 m innovation
        let pull_m = dx.fixed_rows::<3>(POS).norm();
        assert!(pull_m < k0_chi2.sqrt() * 0.35 && pull_m < 0.4 * z.norm(), "pull {pull_m} m");
    }

    /// The sparse propagation equals the dense Φ (P + ½Q dt) Φᵀ + ½Q dt.
    #[test]
    fn sparse_propagation_equals_dense() {
        let nav = NavNominal {
            lat_rad: 0.53,
            lon_rad: 2.0,
            h_m: 30.0,
            vel_ned_m_s: Vector3::new(10.0, -4.0, 0.2),
            ned_from_body: quat_from_euler(&[0.05, -0.02, 1.2]),
        };
        let noise = ImuNoise::kf_gins_demo();
        let mut f = SparseF::default();
        system_matrix(&nav, &Vector3::new(0.5, 0.3, -9.8), &Vector3::new(0.01, -0.02, 0.1), &noise, &mut f);
        let mut p = Cov::identity() * 1e-4;
        for i in 0..N_STATES {
            for j in 0..N_STATES {
                if i != j {
                    p[(i, j)] = 1e-6 * ((i * 7 + j * 7) % 11) as f64;
                }
            }
        }
        let q = process_noise(&nav, &noise);
        let dt = 0.005;
        let phi = Cov::identity() + f.to_dense() * dt;
        let qd = q.to_dense() * (0.5 * dt);
        let dense = phi * (p + qd) * phi.transpose() + qd;
        let mut sparse = p;
        propagate_covariance(&mut sparse, &f, &q, dt);
        let err = (dense - sparse).abs().max();
        assert!(err < 1e-18, "max |dense − sparse| = {err:e}");
    }
}
