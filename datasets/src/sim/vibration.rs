//! Vehicle vibration on the simulated IMU, and the statistics that measure vibration in a
//! recorded one (docs/simulator.md, "Vehicle vibration").
//!
//! Each axis of the specific force and of the angular rate carries two zero-mean processes: the
//! engine's (at the idle frequency, always on: the engine runs at the stops too) and the road's
//! (at the driving frequency, scaled by the speed). Each is a second-order resonance driven by
//! white noise, y'' + 2ζω y' + ω² y = w, whose *band-pass* output 2ζω·y' is the vibration rate:
//! its integral 2ζω·y (the vibration's angle, or velocity) is bounded and stationary. The
//! processes are discretised exactly (Φ = e^{A·dt}, Q = P − Φ P Φᵀ with P the stationary
//! covariance) and scaled so that the rate the IMU reports (increment / dt) has exactly the
//! configured σ at the IMU's sample interval.
//!
//! The angle and the velocity are one rigid motion of the IMU's body against the vehicle's
//! ([`add_vibration`]): the gyros and the accelerometers measure the same body, so the vibration
//! adds no velocity or attitude random walk to a strapdown solution, only bounded motion around
//! the truth (the drift test is `datasets/tests/sim_mechanization.rs`).

use nalgebra::{Matrix2, Vector2, Vector3};
use rand::Rng;
use rand_chacha::ChaCha20Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use egi_kernels::rot::{quat_from_rotvec, Quat};
use egi_kernels::ImuSample;

/// One vehicle's vibration (a preset: `presets::vibration_preset`). Axes forward-right-down of
/// the IMU; σ are of the rate the IMU reports per sample (increment / interval).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VibrationModel {
    /// Engine vibration, standing with the engine running (and carried on while driving).
    pub idle_accel_std_m_s2: [f64; 3],
    pub idle_gyro_std_rad_s: [f64; 3],
    /// The engine's resonance frequency (firing frequency at idle), Hz.
    pub idle_freq_hz: f64,
    /// Road vibration at `drive_ref_speed_m_s` and above; below it the σ fall as √(v / ref)
    /// to 0 at standstill (a road profile of ISO 8608's shape excites a white input whose
    /// level grows with the speed).
    pub drive_accel_std_m_s2: [f64; 3],
    pub drive_gyro_std_rad_s: [f64; 3],
    /// The road vibration's dominant frequency in the specific force (wheel hop) and in the
    /// angular rate (the body's pitch and roll on its suspension), Hz.
    pub drive_accel_freq_hz: f64,
    pub drive_gyro_freq_hz: f64,
    pub drive_ref_speed_m_s: f64,
    /// Damping ratio ζ of both resonances (bandwidth ≈ 2ζ·f).
    pub damping: f64,
}

impl VibrationModel {
    /// A clear error naming the field when a number is out of range.
    pub fn validate(&self) -> Result<(), String> {
        let pos = |name: &str, v: f64, hi: f64| {
            if v.is_finite() && v > 0.0 && v <= hi {
                Ok(())
            } else {
                Err(format!("vibration.{name} = {v} out of range (0, {hi}]"))
            }
        };
        let nonneg = |name: &str, v: [f64; 3], hi: f64| {
            if v.iter().all(|x| x.is_finite() && (0.0..=hi).contains(x)) {
                Ok(())
            } else {
                Err(format!("vibration.{name} = {v:?} out of range [0, {hi}]"))
            }
        };
        nonneg("idle_accel_std_m_s2", self.idle_accel_std_m_s2, 50.0)?;
        nonneg("idle_gyro_std_rad_s", self.idle_gyro_std_rad_s, 1.0)?;
        nonneg("drive_accel_std_m_s2", self.drive_accel_std_m_s2, 50.0)?;
        nonneg("drive_gyro_std_rad_s", self.drive_gyro_std_rad_s, 1.0)?;
        pos("idle_freq_hz", self.idle_freq_hz, 1000.0)?;
        pos("drive_accel_freq_hz", self.drive_accel_freq_hz, 1000.0)?;
        pos("drive_gyro_freq_hz", self.drive_gyro_freq_hz, 1000.0)?;
        pos("drive_ref_speed_m_s", self.drive_ref_speed_m_s, 100.0)?;
        pos("damping", self.damping, 1.0)?;
        Ok(())
    }
}

/// One unit resonance per axis, sampled at a fixed interval: the reported rate has σ = 1.
struct Resonance {
    phi: Matrix2<f64>,
    /// Cholesky factor of the discrete noise covariance.
    chol: Matrix2<f64>,
    /// increment = gain · (y_k − y_{k−1}); gain/dt makes the rate's σ one.
    gain: f64,
    state: [Vector2<f64>; 3],
}

fn n01(rng: &mut ChaCha20Rng) -> f64 {
    rng.sample::<f64, _>(StandardNormal)
}

fn chol2(q: &Matrix2<f64>) -> Matrix2<f64> {
    let l00 = q[(0, 0)].max(0.0).sqrt();
    let l10 = if l00 > 0.0 { q[(1, 0)] / l00 } else { 0.0 };
    let l11 = (q[(1, 1)] - l10 * l10).max(0.0).sqrt();
    Matrix2::new(l00, 0.0, l10, l11)
}

impl Resonance {
    fn new(freq_hz: f64, damping: f64, dt_s: f64, rng: &mut ChaCha20Rng) -> Resonance {
        let w = 2.0 * std::f64::consts::PI * freq_hz;
        let a = Matrix2::new(0.0, 1.0, -w * w, -2.0 * damping * w);
        let phi = (a * dt_s).exp();
        // stationary covariance of (y, y') under unit white noise
        let p = Matrix2::new(1.0 / (4.0 * damping * w.powi(3)), 0.0, 0.0, 1.0 / (4.0 * damping * w));
        let q = p - phi * p * phi.transpose();
        let chol = chol2(&(0.5 * (q + q.transpose())));
        // var(y_k − y_{k−1}) = 2 (P_00 − (Φ P)_00)
        let var_dy = 2.0 * (p[(0, 0)] - (phi * p)[(0, 0)]);
        let gain = dt_s / var_dy.max(1e-300).sqrt();
        let pc = chol2(&p);
        let state = [0, 1, 2].map(|_| pc * Vector2::new(n01(rng), n01(rng)));
        Resonance { phi, chol, gain, state }
    }

    /// The integral of the unit-σ rate (for a gyro, the angle; for an accelerometer, the
    /// velocity): `gain · y`, whose difference over a sample is the increment.
    fn integral(&self) -> Vector3<f64> {
        Vector3::new(self.state[0][0], self.state[1][0], self.state[2][0]) * self.gain
    }

    /// Advance each axis by one sample interval.
    fn advance(&mut self, rng: &mut ChaCha20Rng) {
        for x in self.state.iter_mut() {
            *x = self.phi * *x + self.chol * Vector2::new(n01(rng), n01(rng));
        }
    }
}

/// The rotation vector of a unit quaternion (exact for small angles, where `angle()`'s acos
/// is not).
fn rotvec_of(q: &Quat) -> Vector3<f64> {
    let q = if q.w < 0.0 { -q.into_inner() } else { q.into_inner() };
    let n = q.imag().norm();
    if n < 1e-300 {
        return 2.0 * q.imag() / q.w;
    }
    q.imag() * (2.0 * n.atan2(q.w) / n)
}

/// The vibration's own motion of the IMU's body against the vehicle's, in the body's axes
/// (forward-right-down), at t0 and at the end of each sample: its angle θ (ned_from_imu =
/// ned_from_vehicle_body · R(θ)) and its velocity. The added increments are what a body moving
/// so measures; the truth stays the vehicle's.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VibrationPath {
    pub angle_rad: Vec<[f64; 3]>,
    pub velocity_m_s: Vec<[f64; 3]>,
}

/// Add the vibration to exact increments (sample k spans [t_{k−1}, t_k]; `speed_m_s[k]` is the
/// true horizontal speed at its end). Deterministic for a given `rng` stream.
///
/// The vibration's angle θ_k and velocity u_k (each the engine's process plus the road's
/// scaled by the speed) are one rigid motion of the IMU's body against the vehicle's: the gyros
/// measure that body's rotation over the interval, R(θ_{k−1})⁻¹ · exp(Δθ_k) · R(θ_k), and the
/// accelerometers the specific force in its axes, R(θ)⁻¹·Δv_k (trapezoidal over the interval),
/// plus the body's own acceleration in its turning axes, u_k − u_{k−1} + Δθ_vib × ū. A
/// strapdown mechanization of the result therefore stays within the bounded θ and u of the
/// truth (docs/simulator.md, "Vehicle vibration").
pub fn add_vibration(
    model: &VibrationModel,
    samples: &mut [ImuSample],
    t0_s: f64,
    speed_m_s: &[f64],
    rng: &mut ChaCha20Rng,
) -> VibrationPath {
    if samples.is_empty() {
        return VibrationPath::default();
    }
    let dt = (samples[samples.len() - 1].t_s - t0_s) / samples.len() as f64;
    let mut engine_a = Resonance::new(model.idle_freq_hz, model.damping, dt, rng);
    let mut engine_g = Resonance::new(model.idle_freq_hz, model.damping, dt, rng);
    let mut road_a = Resonance::new(model.drive_accel_freq_hz, model.damping, dt, rng);
    let mut road_g = Resonance::new(model.drive_gyro_freq_hz, model.damping, dt, rng);
    let v3 = Vector3::from;
    let (ia, ig) = (v3(model.idle_accel_std_m_s2), v3(model.idle_gyro_std_rad_s));
    let (da, dg) = (v3(model.drive_accel_std_m_s2), v3(model.drive_gyro_std_rad_s));
    let road_at =
        |k: usize| (speed_m_s.get(k).copied().unwrap_or(0.0) / model.drive_ref_speed_m_s).clamp(0.0, 1.0).sqrt();
    // (θ, u) with the road's processes scaled by `road`
    let motion = |road: f64, engine_a: &Resonance, engine_g: &Resonance, road_a: &Resonance, road_g: &Resonance| {
        (
            engine_g.integral().component_mul(&ig) + road * road_g.integral().component_mul(&dg),
            engine_a.integral().component_mul(&ia) + road * road_a.integral().component_mul(&da),
        )
    };
    let (theta0, mut vel_prev) = motion(road_at(0), &engine_a, &engine_g, &road_a, &road_g);
    let mut rot_prev = quat_from_rotvec(&theta0);
    let mut path = VibrationPath { angle_rad: vec![theta0.into()], velocity_m_s: vec![vel_prev.into()] };
    for (k, s) in samples.iter_mut().enumerate() {
        // the draws in the order they always had: engine and road of the specific force, then
        // of the angular rate
        engine_a.advance(rng);
        road_a.advance(rng);
        engine_g.advance(rng);
        road_g.advance(rng);
        let (theta, vel) = motion(road_at(k), &engine_a, &engine_g, &road_a, &road_g);
        let rot = quat_from_rotvec(&theta);
        shake(s, (&rot_prev, &vel_prev), (&rot, &vel));
        path.angle_rad.push(theta.into());
        path.velocity_m_s.push(vel.into());
        (vel_prev, rot_prev) = (vel, rot);
    }
    path
}

/// One exact increment `s` as the vibrating body senses it, its vibration angle (as a rotation)
/// and velocity going from `from` to `to` over the interval: the gyros measure the body's
/// rotation R(θ_{k−1})⁻¹ · exp(Δθ_k) · R(θ_k), the accelerometers the specific force in its axes
/// (trapezoidal) plus the body's own acceleration in its turning axes, u_k − u_{k−1} +
/// Δθ_vib × ū ([`add_vibration`]).
fn shake(s: &mut ImuSample, from: (&Quat, &Vector3<f64>), to: (&Quat, &Vector3<f64>)) {
    let ((rot_prev, vel_prev), (rot, vel)) = (from, to);
    let v3 = Vector3::from;
    let turn = rot_prev.inverse() * quat_from_rotvec(&v3(s.dtheta_rad)) * rot;
    let f_dt = v3(s.dvel_m_s);
    s.dtheta_rad = rotvec_of(&turn).into();
    // the body's own velocity u is in its turning axes: it also senses ω × u
    let spin = rotvec_of(&(rot_prev.inverse() * rot));
    let own = (vel - vel_prev) + spin.cross(&(0.5 * (vel + vel_prev)));
    s.dvel_m_s = (0.5 * (rot_prev.inverse() * f_dt + rot.inverse() * f_dt) + own).into();
}

/// The same vibration on a second IMU of the same body (the reference IMU of the time-sync
/// check rides where the main one does): its exact increments `samples` (sample k spans
/// [t_{k−1}, t_k], t_k = `t0_s` + k·(its interval)) turned by the main IMU's `path` (points at
/// `path_t0_s` + j·`path_dt_s`), read between its points by Catmull-Rom interpolation, with
/// [`add_vibration`]'s rigid-body formulas. Without it the two IMUs would disagree by the
/// whole vibration, which the sync check takes for timing (7.3 ms read as 1.9-13 ms).
pub fn apply_path(path: &VibrationPath, path_t0_s: f64, path_dt_s: f64, samples: &mut [ImuSample], t0_s: f64) {
    let n = path.angle_rad.len();
    if samples.is_empty() || n < 2 || path_dt_s <= 0.0 {
        return;
    }
    let v3 = Vector3::from;
    let at = |series: &[[f64; 3]], t: f64| -> Vector3<f64> {
        let x = ((t - path_t0_s) / path_dt_s).clamp(0.0, (n - 1) as f64);
        let j = (x.floor() as usize).min(n - 2);
        let u = x - j as f64;
        let p = |i: isize| v3(series[(i.clamp(0, n as isize - 1)) as usize]);
        let (p0, p1, p2, p3) = (p(j as isize - 1), p(j as isize), p(j as isize + 1), p(j as isize + 2));
        // Catmull-Rom through p1 (u = 0) and p2 (u = 1)
        0.5 * ((2.0 * p1)
            + (p2 - p0) * u
            + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * (u * u)
            + (3.0 * p1 - p0 - 3.0 * p2 + p3) * (u * u * u))
    };
    let dt = (samples[samples.len() - 1].t_s - t0_s) / samples.len() as f64;
    let (mut rot_prev, mut vel_prev) = (quat_from_rotvec(&at(&path.angle_rad, t0_s)), at(&path.velocity_m_s, t0_s));
    for (k, s) in samples.iter_mut().enumerate() {
        let t = t0_s + (k + 1) as f64 * dt;
        let (rot, vel) = (quat_from_rotvec(&at(&path.angle_rad, t)), at(&path.velocity_m_s, t));
        shake(s, (&rot_prev, &vel_prev), (&rot, &vel));
        (rot_prev, vel_prev) = (rot, vel);
    }
}

/// What a stretch of IMU rates shows beyond the motion itself: per axis, the σ of the residual
/// after a centred moving average of `highpass_s` is removed (the motion below ≈ 1/`highpass_s`
/// Hz), and the frequency of the residual's largest spectral density (Welch, Hann windows of
/// `segment` samples, half overlap).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct VibrationStats {
    pub residual_std: [f64; 3],
    pub peak_hz: [f64; 3],
    /// The band (Hz) around the peak holding half of the residual's power above 1/`highpass_s`.
    pub half_power_band_hz: [[f64; 2]; 3],
}

/// The rates (increment / nominal interval) of a run of increments, and that interval.
pub fn rates_of(samples: &[ImuSample], t0_s: f64) -> (Vec<[f64; 3]>, Vec<[f64; 3]>, f64) {
    let dt = if samples.is_empty() { 0.0 } else { (samples[samples.len() - 1].t_s - t0_s) / samples.len() as f64 };
    let f = samples.iter().map(|s| s.dvel_m_s.map(|x| x / dt)).collect();
    let w = samples.iter().map(|s| s.dtheta_rad.map(|x| x / dt)).collect();
    (f, w, dt)
}

/// Residual of one series after a centred moving average over `half` samples each side.
fn detrend(x: &[f64], half: usize) -> Vec<f64> {
    let n = x.len();
    let mut prefix = vec![0.0; n + 1];
    for i in 0..n {
        prefix[i + 1] = prefix[i] + x[i];
    }
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(half), (i + half + 1).min(n));
            x[i] - (prefix[b] - prefix[a]) / (b - a) as f64
        })
        .collect()
}

/// Welch power spectral density of `x` (one-sided, bins 0..=segment/2, spacing rate/segment).
pub fn welch_psd(x: &[f64], rate_hz: f64, segment: usize) -> Vec<f64> {
    let m = segment.max(8);
    let bins = m / 2 + 1;
    let mut psd = vec![0.0; bins];
    if x.len() < m {
        return psd;
    }
    let hann: Vec<f64> = (0..m).map(|i| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / m as f64).cos()).collect();
    let norm: f64 = hann.iter().map(|w| w * w).sum::<f64>() * rate_hz;
    // a direct DFT: a few hundred bins over a few thousand samples is instant
    let (cos, sin): (Vec<f64>, Vec<f64>) = (0..m)
        .map(|j| {
            let a = 2.0 * std::f64::consts::PI * j as f64 / m as f64;
            (a.cos(), a.sin())
        })
        .unzip();
    let mut count = 0usize;
    let mut start = 0;
    while start + m <= x.len() {
        let seg = &x[start..start + m];
        let mean = seg.iter().sum::<f64>() / m as f64;
        let w: Vec<f64> = seg.iter().zip(&hann).map(|(v, h)| (v - mean) * h).collect();
        for (k, p) in psd.iter_mut().enumerate() {
            let (mut re, mut im) = (0.0, 0.0);
            for (i, v) in w.iter().enumerate() {
                let j = (i * k) % m;
                re += v * cos[j];
                im -= v * sin[j];
            }
            let one_sided = if k == 0 || 2 * k == m { 1.0 } else { 2.0 };
            *p += one_sided * (re * re + im * im) / norm;
        }
        count += 1;
        start += m / 2;
    }
    psd.iter_mut().for_each(|p| *p /= count.max(1) as f64);
    psd
}

/// σ and peak frequency of the part of a series above `lo_hz`, from its Welch PSD (`segment`
/// samples per window): the vibration band without the body's motion on its suspension.
pub fn band_above(x: &[f64], rate_hz: f64, segment: usize, lo_hz: f64) -> (f64, f64) {
    let psd = welch_psd(x, rate_hz, segment);
    let df = rate_hz / segment as f64;
    let lo = ((lo_hz / df).ceil() as usize).min(psd.len() - 1);
    let power: f64 = psd[lo..].iter().sum::<f64>() * df;
    let peak = (lo..psd.len()).max_by(|a, b| psd[*a].total_cmp(&psd[*b])).unwrap_or(lo);
    (power.sqrt(), peak as f64 * df)
}

/// Measure [`VibrationStats`] of per-axis rate series sampled at `rate_hz`.
pub fn measure(series: &[[f64; 3]], rate_hz: f64, highpass_s: f64, segment: usize) -> VibrationStats {
    let half = ((highpass_s * rate_hz / 2.0).round() as usize).max(1);
    let df = rate_hz / segment as f64;
    let lo_bin = ((1.0 / highpass_s) / df).ceil() as usize;
    let mut st = VibrationStats { residual_std: [0.0; 3], peak_hz: [0.0; 3], half_power_band_hz: [[0.0; 2]; 3] };
    for axis in 0..3 {
        let x: Vec<f64> = series.iter().map(|s| s[axis]).collect();
        let r = detrend(&x, half);
        let n = r.len().max(1) as f64;
        let mean = r.iter().sum::<f64>() / n;
        st.residual_std[axis] = (r.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
        let psd = welch_psd(&r, rate_hz, segment);
        let lo = lo_bin.min(psd.len().saturating_sub(1));
        let peak = (lo..psd.len()).max_by(|a, b| psd[*a].total_cmp(&psd[*b])).unwrap_or(lo);
        st.peak_hz[axis] = peak as f64 * df;
        // grow the band around the peak, the larger neighbour first, to half the power
        let total: f64 = psd[lo..].iter().sum();
        let (mut a, mut b, mut acc) = (peak, peak, psd[peak]);
        while acc < 0.5 * total && (a > lo || b + 1 < psd.len()) {
            let left = if a > lo { psd[a - 1] } else { -1.0 };
            let right = if b + 1 < psd.len() { psd[b + 1] } else { -1.0 };
            if left >= right {
                a -= 1;
                acc += left;
            } else {
                b += 1;
                acc += right;
            }
        }
        st.half_power_band_hz[axis] = [a as f64 * df, b as f64 * df];
    }
    st
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;

    use super::*;
    use crate::presets::VIBRATION_CAR;

    /// `seconds` of zero increments at `rate_hz`, vibrated at a constant `speed`.
    fn vibrated(model: &VibrationModel, rate_hz: f64, seconds: f64, speed: f64, seed: u64) -> Vec<ImuSample> {
        let n = (seconds * rate_hz) as usize;
        let mut s: Vec<ImuSample> =
            (1..=n).map(|k| ImuSample { t_s: k as f64 / rate_hz, dtheta_rad: [0.0; 3], dvel_m_s: [0.0; 3] }).collect();
        add_vibration(model, &mut s, 0.0, &vec![speed; n], &mut ChaCha20Rng::seed_from_u64(seed));
        s
    }

    fn std_of(x: &[[f64; 3]], axis: usize) -> f64 {
        let n = x.len() as f64;
        let m = x.iter().map(|v| v[axis]).sum::<f64>() / n;
        (x.iter().map(|v| (v[axis] - m).powi(2)).sum::<f64>() / n).sqrt()
    }

    fn peak_hz(x: &[[f64; 3]], axis: usize, rate_hz: f64) -> f64 {
        let series: Vec<f64> = x.iter().map(|v| v[axis]).collect();
        let psd = welch_psd(&series, rate_hz, 512);
        let k = (1..psd.len()).max_by(|a, b| psd[*a].total_cmp(&psd[*b])).unwrap();
        k as f64 * rate_hz / 512.0
    }

    #[test]
    fn idle_vibration_has_the_configured_sigma_and_the_engine_frequency() {
        let m = VIBRATION_CAR;
        let s = vibrated(&m, 200.0, 300.0, 0.0, 7);
        let (f, w, _) = rates_of(&s, 0.0);
        for axis in 0..3 {
            let (sa, sg) = (std_of(&f, axis), std_of(&w, axis));
            assert!((sa / m.idle_accel_std_m_s2[axis] - 1.0).abs() < 0.05, "accel {axis}: {sa}");
            assert!((sg / m.idle_gyro_std_rad_s[axis] - 1.0).abs() < 0.05, "gyro {axis}: {sg}");
            for (name, x) in [("accel", &f), ("gyro", &w)] {
                let p = peak_hz(x, axis, 200.0);
                assert!((p / m.idle_freq_hz - 1.0).abs() < 0.1, "{name} {axis}: peak {p} Hz");
            }
        }
    }

    #[test]
    fn driving_vibration_adds_the_road_band_on_top_of_the_engine() {
        let m = VibrationModel { idle_accel_std_m_s2: [0.0; 3], idle_gyro_std_rad_s: [0.0; 3], ..VIBRATION_CAR };
        // at twice the reference speed the road's σ is the configured one
        let s = vibrated(&m, 200.0, 300.0, 2.0 * m.drive_ref_speed_m_s, 8);
        let (f, w, _) = rates_of(&s, 0.0);
        for axis in 0..3 {
            let (sa, sg) = (std_of(&f, axis), std_of(&w, axis));
            assert!((sa / m.drive_accel_std_m_s2[axis] - 1.0).abs() < 0.05, "accel {axis}: {sa}");
            assert!((sg / m.drive_gyro_std_rad_s[axis] - 1.0).abs() < 0.05, "gyro {axis}: {sg}");
            let (pa, pg) = (peak_hz(&f, axis, 200.0), peak_hz(&w, axis, 200.0));
            assert!((pa / m.drive_accel_freq_hz - 1.0).abs() < 0.1, "accel {axis}: peak {pa} Hz");
            assert!((pg / m.drive_gyro_freq_hz - 1.0).abs() < 0.25, "gyro {axis}: peak {pg} Hz");
        }
        // a quarter of the reference speed: half the σ
        let s = vibrated(&m, 200.0, 300.0, 0.25 * m.drive_ref_speed_m_s, 9);
        let (f, _, _) = rates_of(&s, 0.0);
        let sa = std_of(&f, 2);
        assert!((sa / (0.5 * m.drive_accel_std_m_s2[2]) - 1.0).abs() < 0.05, "{sa}");
    }

    /// A level IMU standing on a non-rotating earth (gravity only) while the road's vibration
    /// ramps up with the speed: composing the gyros' increments gives the vibration's rotation
    /// R(θ) again, and the accelerometers' increments rotated by that composed attitude give
    /// gravity plus the vibration's own bounded velocity change — one rigid body. Before, the
    /// accelerometers were turned by an angle the gyros did not sum to (the road's speed
    /// scaling and the coning of the two parts): a tilt of a few µrad, a horizontal drift of
    /// g·tilt.
    #[test]
    fn gyros_and_accelerometers_see_one_body_while_the_road_vibration_ramps_up() {
        let m = VIBRATION_CAR;
        let (rate, g) = (200.0, 9.8);
        let n = (60.0 * rate) as usize;
        let dt = 1.0 / rate;
        let mut s: Vec<ImuSample> = (1..=n)
            .map(|k| ImuSample { t_s: k as f64 * dt, dtheta_rad: [0.0; 3], dvel_m_s: [0.0, 0.0, -g * dt] })
            .collect();
        // 0 → twice the reference speed over the first 10 s, then steady
        let speed: Vec<f64> = (1..=n).map(|k| (k as f64 * dt / 10.0).min(1.0) * 2.0 * m.drive_ref_speed_m_s).collect();
        let path = add_vibration(&m, &mut s, 0.0, &speed, &mut ChaCha20Rng::seed_from_u64(12));
        assert_eq!(path.angle_rad.len(), n + 1);
        let rot = |k: usize| quat_from_rotvec(&Vector3::from(path.angle_rad[k]));
        let u = |k: usize| Vector3::from(path.velocity_m_s[k]);
        let mut att = rot(0);
        let mut vel = att * u(0);
        let (mut worst_att, mut worst_vel) = (0.0f64, 0.0f64);
        for (k, x) in s.iter().enumerate() {
            let (dth, dv) = (Vector3::from(x.dtheta_rad), Vector3::from(x.dvel_m_s));
            // first-order rotation compensation, gravity added back (a non-rotating frame)
            vel += att * (dv + 0.5 * dth.cross(&dv)) + Vector3::new(0.0, 0.0, g * dt);
            att *= quat_from_rotvec(&dth);
            worst_att = worst_att.max(rotvec_of(&(rot(k + 1).inverse() * att)).norm());
            worst_vel = worst_vel.max((vel - att * u(k + 1)).xy().norm());
        }
        let theta_max = path.angle_rad.iter().map(|a| Vector3::from(*a).norm()).fold(0.0, f64::max);
        eprintln!("largest angle {theta_max:.2e} rad; composed attitude off by {worst_att:.2e} rad, velocity by {worst_vel:.2e} m/s");
        assert!(theta_max > 1e-4, "the road's angle is there: {theta_max} rad");
        assert!(worst_att < 1e-10, "composed gyros vs the vibration's rotation: {worst_att} rad");
        // g·(1 µrad)·60 s would be 6e-4 m/s
        assert!(worst_vel < 1e-6, "horizontal velocity off the body's own: {worst_vel} m/s");
    }

    #[test]
    fn vibration_adds_no_velocity_or_attitude_drift_and_is_deterministic() {
        let m = VIBRATION_CAR;
        let s = vibrated(&m, 200.0, 600.0, 20.0, 10);
        let (mut dv, mut dth) = (Vector3::zeros(), Vector3::zeros());
        for x in &s {
            dv += Vector3::from(x.dvel_m_s);
            dth += Vector3::from(x.dtheta_rad);
        }
        // a white rate noise of the same σ would have walked σ·√(T·dt) ≈ 0.8 m/s and 1.3°
        assert!(dv.norm() < 0.05, "Σ Δv = {dv:?} m/s after 600 s");
        assert!(dth.norm() < 0.3f64.to_radians(), "Σ Δθ = {dth:?} rad after 600 s");
        assert_eq!(s, vibrated(&m, 200.0, 600.0, 20.0, 10));
        assert_ne!(s, vibrated(&m, 200.0, 600.0, 20.0, 11));
    }
}
