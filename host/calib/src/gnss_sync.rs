//! IMU delay against the GNSS, without a reference IMU: the paper's eq. 1 cross-correlation
//! with the GNSS as the reference. The GNSS course rate over each fix interval (the change of
//! the course of the two adjacent velocity estimates) is correlated with the gyro's yaw rate
//! averaged over the same interval shifted by the candidate delay τ; the yaw rate is the
//! angular rate about the local vertical (the body-frame "down" direction taken from the
//! low-passed specific force), so the mounting need not be known. Positive τ: the IMU samples
//! are stamped τ late (as `FilterParams::imu_time_offset_s`).
//!
//! The averages come from the running integral of the yaw rate (exact for any sample timing),
//! so each τ costs one pass over the fix intervals. The σ is the spread of the same estimate
//! over a block bootstrap (contiguous blocks of intervals resampled with replacement), which
//! carries the effect of slow errors that white-noise formulas miss.

use egi_kernels::earth;
use egi_kernels::rot::wrap_pi;
use egi_kernels::{GnssFix, ImuSample};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use serde::Serialize;

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GnssSyncOptions {
    /// Lags searched: ±max_lag_ms (loggers with their own clocks lag by hundreds of ms).
    pub max_lag_ms: f64,
    /// Step of the lag grid, ms (the peak is refined by a parabola through three points).
    pub step_ms: f64,
    /// Fix pairs slower than this give no course, m/s.
    pub min_speed_m_s: f64,
    /// Fix intervals longer than this are gaps, s.
    pub max_interval_s: f64,
    /// Shortest chord (and spacing of the chords compared), s.
    pub window_s: f64,
    /// Longest chord, s.
    pub max_window_s: f64,
    /// A chord's displacement must reach this many horizontal σ of its first fix.
    pub min_disp_sigmas: f64,
    /// The GNSS antenna in the body frame, m (its forward offset is corrected for).
    pub lever_arm_body_m: [f64; 3],
    /// Bootstrap resamples for σ.
    pub bootstrap: usize,
    /// Intervals per bootstrap block.
    pub block: usize,
}

impl Default for GnssSyncOptions {
    fn default() -> Self {
        GnssSyncOptions {
            max_lag_ms: 500.0,
            step_ms: 1.0,
            min_speed_m_s: 1.0,
            max_interval_s: 1.5,
            window_s: 1.0,
            max_window_s: 5.0,
            min_disp_sigmas: 5.0,
            lever_arm_body_m: [0.0; 3],
            bootstrap: 200,
            block: 20,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GnssSyncResult {
    /// Estimated IMU delay, ms (positive: stamped late).
    pub delay_ms: f64,
    /// One-σ, ms (block bootstrap).
    pub delay_std_ms: f64,
    /// Correlation at the peak.
    pub peak_corr: f64,
    /// Fix intervals that entered (moving, inside the IMU data at every lag).
    pub intervals: usize,
    /// Std of the GNSS course rate over them, deg/s: how much turning the estimate rests on.
    pub course_rate_std_deg_s: f64,
    pub lags_ms: Vec<f64>,
    pub corr: Vec<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum GnssSyncError {
    #[error("the drive has no IMU samples")]
    NoImu,
    #[error("only {0} GNSS fix intervals with a course (speed above {1} m/s) inside the IMU data: the estimate needs at least 30, and turns")]
    TooFew(usize, f64),
    #[error("the vehicle hardly turns (course-rate std {0:.3} °/s): the course rate carries no timing")]
    NoTurns(f64),
    #[error("invalid option: {0}")]
    Options(String),
    #[error("the correlation peaks at the edge of the search window ({0:+.0} ms): widen --max-lag-ms, or the course of this vehicle does not follow its heading (a walker turns the body before the path)")]
    PeakAtEdge(f64),
}

/// Running integral of the yaw rate: (t, ∫ω_D dt) at each sample's end.
fn yaw_integral(imu: &[ImuSample]) -> (Vec<f64>, Vec<f64>) {
    let mut t = Vec::with_capacity(imu.len());
    let mut h = Vec::with_capacity(imu.len());
    let mut acc = 0.0;
    // low-passed down direction in the body frame (first-order, ~2 s)
    let mut down: Option<Vector3<f64>> = None;
    let mut prev_t: Option<f64> = None;
    for s in imu {
        let dv = Vector3::from(s.dvel_m_s);
        let dth = Vector3::from(s.dtheta_rad);
        if let Some(p) = prev_t {
            let dt = s.t_s - p;
            if dt > 0.0 && dv.norm() > 0.0 {
                let d = -dv / dv.norm();
                let a = (dt / 2.0).min(1.0);
                down = Some(match down {
                    Some(x) => (x * (1.0 - a) + d * a).normalize(),
                    None => d,
                });
            }
        }
        prev_t = Some(s.t_s);
        if let Some(d) = down {
            acc += dth.dot(&d);
        }
        t.push(s.t_s);
        h.push(acc);
    }
    (t, h)
}

fn interp(t: &[f64], v: &[f64], x: f64) -> Option<f64> {
    if t.is_empty() || x < t[0] || x > t[t.len() - 1] {
        return None;
    }
    let i = t.partition_point(|&a| a < x);
    if i == 0 {
        return Some(v[0]);
    }
    let (t0, t1) = (t[i - 1], t[i]);
    let w = if t1 > t0 { (x - t0) / (t1 - t0) } else { 0.0 };
    Some(v[i - 1] + w * (v[i] - v[i - 1]))
}

/// The course-rate intervals: (start, end, course change / duration). A course is the
/// direction of a chord between two fixes at least `window_s` apart whose displacement is at
/// least `min_disp_sigmas` times the horizontal σ (and above `min_speed_m_s` on average); the
/// chord's direction is the heading at its mid time (exact for a constant turn rate), so the
/// change between two chords whose mid times are `window_s` apart is the heading change
/// between those mid times. Chords over gaps (an interval above `max_interval_s`) are skipped.
/// Long chords average out what the receiver's noise and a walker's sway put into the course
/// of adjacent fixes.
fn course_rates(gnss: &[GnssFix], o: &GnssSyncOptions) -> Vec<(f64, f64, f64)> {
    let n = gnss.len();
    let mut chords: Vec<(f64, f64, f64)> = Vec::new(); // (mid time, course, speed)
    let mut j = 0usize;
    let mut last_gap = 0usize; // index after the latest gap seen
    for k in 0..n {
        if k > 0 && gnss[k].t_s - gnss[k - 1].t_s > o.max_interval_s {
            last_gap = k;
        }
        let _ = last_gap;
        j = j.max(k + 1);
        while j < n && gnss[j].t_s - gnss[k].t_s < o.window_s {
            j += 1;
        }
        let mut jj = j;
        let sigma = gnss[k].std_ned_m[0].hypot(gnss[k].std_ned_m[1]);
        let sigma = if sigma.is_finite() { sigma } else { 1.0 };
        let mut found = None;
        while jj < n && gnss[jj].t_s - gnss[k].t_s <= o.max_window_s {
            let d = earth::ned_offset_exact_m(
                gnss[k].lat_rad,
                gnss[k].lon_rad,
                gnss[k].h_m,
                gnss[jj].lat_rad,
                gnss[jj].lon_rad,
                gnss[jj].h_m,
            );
            let dt = gnss[jj].t_s - gnss[k].t_s;
            let dh = d.x.hypot(d.y);
            if dh >= o.min_disp_sigmas * sigma && dh >= o.min_speed_m_s * dt {
                found = Some((jj, d));
                break;
            }
            jj += 1;
        }
        let Some((jj, d)) = found else { continue };
        if gnss[k + 1..=jj].windows(2).any(|w| w[1].t_s - w[0].t_s > o.max_interval_s)
            || gnss[k + 1].t_s - gnss[k].t_s > o.max_interval_s
        {
            continue;
        }
        let dt = gnss[jj].t_s - gnss[k].t_s;
        chords.push((0.5 * (gnss[k].t_s + gnss[jj].t_s), d.y.atan2(d.x), d.x.hypot(d.y) / dt));
    }
    // an antenna ahead of the IMU (lever arm x forward) swings out in a turn: its course leads
    // the heading by atan(ω·l_x / v), which reads as the IMU lagging by l_x / v
    let lx = o.lever_arm_body_m[0];
    if lx != 0.0 && chords.len() >= 3 {
        let rates: Vec<f64> = (0..chords.len())
            .map(|i| {
                let (a, b) = (i.saturating_sub(1), (i + 1).min(chords.len() - 1));
                let dt = chords[b].0 - chords[a].0;
                if dt > 0.0 && dt <= 2.0 * o.max_window_s {
                    wrap_pi(chords[b].1 - chords[a].1) / dt
                } else {
                    0.0
                }
            })
            .collect();
        for (c, r) in chords.iter_mut().zip(rates) {
            c.1 -= (r * lx).atan2(c.2);
        }
    }
    let mut out = Vec::new();
    let mut l = 0usize;
    for k in 0..chords.len() {
        l = l.max(k + 1);
        while l < chords.len() && chords[l].0 - chords[k].0 < o.window_s {
            l += 1;
        }
        if l >= chords.len() {
            break;
        }
        let (ta, tb) = (chords[k].0, chords[l].0);
        if tb - ta > 2.0 * o.max_window_s {
            continue;
        }
        out.push((ta, tb, wrap_pi(chords[l].1 - chords[k].1) / (tb - ta)));
    }
    out
}

fn pearson(x: &[f64], y: &[f64], idx: &[usize]) -> f64 {
    let n = idx.len() as f64;
    if n < 3.0 {
        return f64::NAN;
    }
    let (mut sx, mut sy) = (0.0, 0.0);
    for &i in idx {
        sx += x[i];
        sy += y[i];
    }
    let (mx, my) = (sx / n, sy / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for &i in idx {
        let (a, b) = (x[i] - mx, y[i] - my);
        sxy += a * b;
        sxx += a * a;
        syy += b * b;
    }
    if sxx <= 0.0 || syy <= 0.0 {
        return f64::NAN;
    }
    sxy / (sxx * syy).sqrt()
}

/// Peak of a sampled curve, refined by a parabola through its neighbours.
fn peak(lags: &[f64], c: &[f64]) -> (f64, f64) {
    let mut k = 0;
    for i in 0..c.len() {
        if c[i].is_finite() && (!c[k].is_finite() || c[i] > c[k]) {
            k = i;
        }
    }
    if k == 0 || k + 1 >= c.len() || !c[k - 1].is_finite() || !c[k + 1].is_finite() {
        return (lags[k], c[k]);
    }
    let (a, b, d) = (c[k - 1], c[k], c[k + 1]);
    let den = a - 2.0 * b + d;
    let off = if den < 0.0 { (0.5 * (a - d) / den).clamp(-0.5, 0.5) } else { 0.0 };
    let step = lags[k + 1] - lags[k];
    (lags[k] + off * step, b - 0.25 * (a - d) * off)
}

/// Estimate the IMU delay of a drive against its GNSS course.
pub fn estimate_delay_gnss(
    imu: &[ImuSample],
    gnss: &[GnssFix],
    o: &GnssSyncOptions,
) -> Result<GnssSyncResult, GnssSyncError> {
    if !(o.max_lag_ms > 0.0 && o.step_ms > 0.0 && o.max_lag_ms / o.step_ms <= 100_000.0) {
        return Err(GnssSyncError::Options(format!("max lag {} ms, step {} ms", o.max_lag_ms, o.step_ms)));
    }
    if imu.len() < 2 {
        return Err(GnssSyncError::NoImu);
    }
    let (t, h) = yaw_integral(imu);
    let lag_s = o.max_lag_ms * 1e-3;
    let all = course_rates(gnss, o);
    // keep intervals whose shifted window stays inside the IMU data at every lag
    let ivs: Vec<(f64, f64, f64)> =
        all.into_iter().filter(|(a, b, _)| a - lag_s >= t[0] && b + lag_s <= t[t.len() - 1]).collect();
    if ivs.len() < 30 {
        return Err(GnssSyncError::TooFew(ivs.len(), o.min_speed_m_s));
    }
    let g: Vec<f64> = ivs.iter().map(|x| x.2).collect();
    let mean = g.iter().sum::<f64>() / g.len() as f64;
    let std = (g.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / g.len() as f64).sqrt();
    if std.to_degrees() < 0.5 {
        return Err(GnssSyncError::NoTurns(std.to_degrees()));
    }
    let n_lags = (2.0 * o.max_lag_ms / o.step_ms).round() as usize + 1;
    let lags_ms: Vec<f64> = (0..n_lags).map(|k| -o.max_lag_ms + k as f64 * o.step_ms).collect();
    // IMU yaw rate over each interval at each lag (stamp = true time + τ)
    let yaw: Vec<Vec<f64>> = lags_ms
        .iter()
        .map(|lag| {
            let tau = lag * 1e-3;
            ivs.iter()
                .map(|(a, b, _)| match (interp(&t, &h, a + tau), interp(&t, &h, b + tau)) {
                    (Some(ha), Some(hb)) => (hb - ha) / (b - a),
                    _ => f64::NAN,
                })
                .collect()
        })
        .collect();
    let all_idx: Vec<usize> = (0..ivs.len()).collect();
    let curve = |idx: &[usize]| -> Vec<f64> { yaw.iter().map(|y| pearson(&g, y, idx)).collect() };
    let corr = curve(&all_idx);
    let (delay_ms, peak_corr) = peak(&lags_ms, &corr);
    if (delay_ms.abs() - o.max_lag_ms).abs() < 1.5 * o.step_ms {
        return Err(GnssSyncError::PeakAtEdge(delay_ms));
    }
    // block bootstrap
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let block = o.block.max(1).min(ivs.len());
    let n_blocks = ivs.len().div_ceil(block);
    let mut est = Vec::with_capacity(o.bootstrap);
    for _ in 0..o.bootstrap {
        let mut idx = Vec::with_capacity(ivs.len());
        for _ in 0..n_blocks {
            let s = rng.random_range(0..=ivs.len() - block);
            idx.extend(s..s + block);
        }
        let c = curve(&idx);
        est.push(peak(&lags_ms, &c).0);
    }
    let m = est.iter().sum::<f64>() / est.len().max(1) as f64;
    let sd = (est.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (est.len().max(2) - 1) as f64).sqrt();
    Ok(GnssSyncResult {
        delay_ms,
        delay_std_ms: sd,
        peak_corr,
        intervals: ivs.len(),
        course_rate_std_deg_s: std.to_degrees(),
        lags_ms,
        corr,
    })
}

impl GnssSyncResult {
    pub fn to_text(&self) -> String {
        format!(
            "IMU delay against the GNSS course rate: {:.1} ms ± {:.1} ms (1σ, block bootstrap)\npeak correlation {:.3} over {} fix intervals (course-rate std {:.2} °/s)\n",
            self.delay_ms, self.delay_std_ms, self.peak_corr, self.intervals, self.course_rate_std_deg_s
        )
    }
    pub fn to_csv(&self) -> String {
        let mut s = String::from("lag_ms,corr\n");
        for (l, c) in self.lags_ms.iter().zip(&self.corr) {
            s.push_str(&format!("{l},{c}\n"));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use egi_datasets::sim::{simulate, SimSpec};

    /// On a simulated car drive with a logger-sized IMU delay (120 ms) and turns (the KF-GINS
    /// demo track, 15 min), the GNSS course rate finds it within 30 ms and inside its own 3σ.
    #[test]
    fn gnss_course_rate_recovers_a_known_imu_delay() {
        let mut spec = SimSpec::preset("kf-gins-track");
        spec.imu_delay_s = Some(0.120);
        spec.duration_override_s = Some(900.0);
        let d = simulate(&spec).expect("simulate");
        let opts = GnssSyncOptions {
            lever_arm_body_m: d.meta.lever_arm_body_m.expect("a simulated lever arm"),
            ..GnssSyncOptions::default()
        };
        let r = estimate_delay_gnss(&d.imu, &d.gnss, &opts).expect("estimate");
        eprintln!("{}", r.to_text());
        assert!((r.delay_ms - 120.0).abs() < 30.0, "delay {} ms, true 120 ms", r.delay_ms);
        assert!((r.delay_ms - 120.0).abs() < 3.0 * r.delay_std_ms.max(1.0), "outside 3σ: {r:?}");
        assert!(r.peak_corr > 0.5);
    }

    /// A drive that never turns gives an error, not a number.
    #[test]
    fn straight_drive_is_an_error_not_a_delay() {
        let gnss: Vec<GnssFix> = (0..200)
            .map(|k| GnssFix {
                t_s: k as f64,
                lat_rad: 0.5 + k as f64 * 1e-6,
                lon_rad: 0.1,
                h_m: 0.0,
                std_ned_m: [0.01; 3],
                solution: egi_kernels::SolutionType::RtkFixed,
            })
            .collect();
        let imu: Vec<ImuSample> = (0..40_000)
            .map(|k| ImuSample { t_s: -5.0 + k as f64 * 0.005, dtheta_rad: [0.0; 3], dvel_m_s: [0.0, 0.0, -0.049] })
            .collect();
        let e = estimate_delay_gnss(&imu, &gnss, &GnssSyncOptions::default()).unwrap_err();
        assert!(matches!(e, GnssSyncError::NoTurns(_)), "{e}");
    }
}
