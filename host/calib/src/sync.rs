//! Time-synchronisation check (paper §2.2, eq. 1, Figure 4): the normalised cross-correlation
//! of a correctly stamped reference IMU with the IMU under test, versus lag.
//!
//! Both IMUs' increments become rates at the middle of their intervals, are interpolated
//! linearly to one common grid (default 1 kHz) over their overlap, and have their means
//! removed. For each usable axis (angular rate and specific force, six signals) and each lag
//! `k·h` in ±`max_lag_ms`
//!
//! ρ(k) = Σ_i r(t_i)·e(t_i + k·h) / √(Σ r² · Σ e²)
//!
//! (eq. 1 with the normalisation that makes ρ(0) = 1 for identical signals). The stamps of the
//! IMU under test are late by d when e(t) = r(t − d), so the peak lies at lag +d. The peak is
//! refined below one grid step by the vertex of the parabola through the three values around
//! the maximum. The delay reported is the peak of the mean curve over the usable axes; its
//! uncertainty is the standard error of the per-axis peaks (their spread over √n).

use egi_datasets::Drive;
use egi_kernels::ImuSample;
use serde::{Deserialize, Serialize};

use super::{rates_of, AXIS_NAMES};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SyncOptions {
    /// Common grid rate, Hz.
    pub grid_hz: f64,
    /// Lags searched: ±max_lag_ms.
    pub max_lag_ms: f64,
    /// Shortest overlap accepted, s.
    pub min_overlap_s: f64,
    /// An axis counts only if its reference signal varies at least this much (std after the
    /// mean is removed): rad/s for gyros, m/s² for accelerometers. Below, it is noise and
    /// bias drift, whose correlation means nothing.
    pub min_gyro_std_rad_s: f64,
    pub min_accel_std_m_s2: f64,
    /// An axis counts only if its correlation peak reaches this.
    pub min_peak_corr: f64,
    /// Which signals to correlate.
    pub signals: Signals,
    /// High-pass before correlating: subtract a centred moving average of this width, s
    /// (0 = only the mean is removed). Slow motion (long turns) gives a broad correlation peak
    /// whose top slow sensor drifts can move by milliseconds; the transitions (starts, stops,
    /// turn entries) carry the timing.
    pub highpass_s: f64,
}

impl Default for SyncOptions {
    fn default() -> Self {
        SyncOptions {
            grid_hz: 1000.0,
            max_lag_ms: 50.0,
            min_overlap_s: 20.0,
            min_gyro_std_rad_s: 0.05f64.to_radians(),
            min_accel_std_m_s2: 0.05,
            min_peak_corr: 0.5,
            signals: Signals::Auto,
            highpass_s: 0.0,
        }
    }
}

/// Signals entering the estimate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Signals {
    /// The angular rates with enough motion; the specific forces only if no gyro axis moves.
    /// (On simulated drives the specific forces read the delay less precisely: their slow
    /// content, long accelerations, makes a broad peak that sensor drifts shift.)
    Auto,
    Gyro,
    Accel,
    Both,
}

/// The result of one axis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AxisSync {
    pub axis: String,
    /// Std of the reference signal over the overlap (rad/s or m/s²).
    pub signal_std: f64,
    /// Whether the axis entered the combined estimate (enough motion, high enough peak).
    pub used: bool,
    pub peak_corr: f64,
    pub delay_ms: f64,
    /// Formal one-σ of this axis's delay, ms: √((1 − ρ²) / (ρ² · N · β²)), N the samples of the
    /// slower IMU in the overlap, β² = −ρ''/ρ the peak's curvature (white-noise theory; slow
    /// drifts make the real error larger).
    pub delay_std_ms: f64,
    /// The axis correlates negatively (mounted the other way round in one IMU); its curve is
    /// reported flipped.
    pub inverted: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SyncResult {
    /// Estimated delay of the IMU's stamps (positive: stamped late), ms.
    pub delay_ms: f64,
    /// One-σ uncertainty, ms: the formal σ of the inverse-variance mean of the used axes,
    /// scaled up by the axes' scatter about it (√χ²/(n−1)) when that exceeds 1.
    pub delay_std_ms: f64,
    /// Peak of the combined curve (mean of the used axes' curves, the Figure 4 curve).
    pub peak_corr: f64,
    pub axes: Vec<AxisSync>,
    /// Lags of the curves, ms.
    pub lags_ms: Vec<f64>,
    /// Mean normalised correlation over the used axes, per lag.
    pub corr: Vec<f64>,
    /// Per-axis curves (all six, in `AXIS_NAMES` order; empty for axes not computed).
    pub axis_corr: Vec<Vec<f64>>,
    /// Overlap used, s (start, end of the reference grid).
    pub overlap_s: [f64; 2],
    pub grid_hz: f64,
    pub imu_rate_hz: f64,
    pub reference_rate_hz: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum SyncError {
    #[error("the drive has no reference IMU to compare with")]
    NoReference,
    #[error("the {which} IMU has {n} usable samples (need at least 10)")]
    TooFewSamples { which: &'static str, n: usize },
    #[error("the reference IMU ({ref_span}) and the IMU ({imu_span}) do not overlap in time")]
    NoOverlap { ref_span: String, imu_span: String },
    #[error("the reference IMU and the IMU overlap for {overlap_s:.2} s, less than the {need_s:.1} s needed (after ±{max_lag_ms} ms of lag margin)")]
    ShortOverlap { overlap_s: f64, need_s: f64, max_lag_ms: f64 },
    #[error("no axis has enough motion for a cross-correlation (largest reference signal std: gyro {gyro_deg_s:.4} °/s, accel {accel_m_s2:.4} m/s²; need {need_gyro_deg_s:.3} °/s or {need_accel_m_s2:.3} m/s²): record while the vehicle turns, brakes and accelerates")]
    NoMotion { gyro_deg_s: f64, accel_m_s2: f64, need_gyro_deg_s: f64, need_accel_m_s2: f64 },
    #[error("no axis reaches a correlation peak of {need:.2} (best {best:.3}): the two IMUs do not see the same motion (different vehicle? wrong axes?)")]
    NoCorrelation { best: f64, need: f64 },
    #[error("the correlation peak lies at the edge of the search window ({lag_ms:+.1} ms of ±{max_lag_ms} ms): the delay is larger than the window; widen --max-lag-ms")]
    PeakAtEdge { lag_ms: f64, max_lag_ms: f64 },
    #[error("invalid option: {0}")]
    BadOption(String),
}

fn span(t: &[f64]) -> String {
    match (t.first(), t.last()) {
        (Some(a), Some(b)) => format!("{a:.3}..{b:.3} s"),
        _ => "empty".into(),
    }
}

/// Linear interpolation of `v[.][axis]` at the increasing times `grid`, with a moving cursor.
/// Grid points outside [t0, tn] must not occur (callers restrict the grid to the overlap).
fn interp_axis(t: &[f64], v: &[[f64; 6]], axis: usize, grid: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(grid.len());
    let mut j = 0usize;
    for &g in grid {
        while j + 2 < t.len() && t[j + 1] < g {
            j += 1;
        }
        let (t0, t1) = (t[j], t[j + 1]);
        let w = ((g - t0) / (t1 - t0)).clamp(0.0, 1.0);
        out.push(v[j][axis] + w * (v[j + 1][axis] - v[j][axis]));
    }
    out
}

/// Subtract the centred moving average over `w` samples (odd; truncated at the ends).
fn highpass(x: &mut [f64], w: usize) {
    if w < 3 || x.len() < 2 {
        return;
    }
    let h = w / 2;
    let mut cum = Vec::with_capacity(x.len() + 1);
    cum.push(0.0);
    let mut acc = 0.0;
    for v in x.iter() {
        acc += *v;
        cum.push(acc);
    }
    for i in 0..x.len() {
        let (a, b) = (i.saturating_sub(h), (i + h + 1).min(x.len()));
        x[i] -= (cum[b] - cum[a]) / (b - a) as f64;
    }
}

/// Vertex offset (in steps, within ±0.5 for a proper maximum) of the parabola through
/// (−1, a), (0, b), (1, c).
fn parabolic_offset(a: f64, b: f64, c: f64) -> f64 {
    let den = a - 2.0 * b + c;
    if den >= 0.0 {
        0.0
    } else {
        (0.5 * (a - c) / den).clamp(-0.5, 0.5)
    }
}

/// Peak of a curve: (index, refined lag in steps relative to index 0 of the lags, value).
fn peak(curve: &[f64]) -> (usize, f64, f64) {
    let (i, &v) = curve.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).expect("non-empty curve");
    let off = if i > 0 && i + 1 < curve.len() { parabolic_offset(curve[i - 1], curve[i], curve[i + 1]) } else { 0.0 };
    (i, i as f64 + off, v)
}

/// Cross-correlate the IMU under test `imu` against the correctly stamped `reference`.
pub fn estimate_delay(reference: &[ImuSample], imu: &[ImuSample], opts: &SyncOptions) -> Result<SyncResult, SyncError> {
    if !(opts.grid_hz > 0.0 && opts.grid_hz.is_finite()) {
        return Err(SyncError::BadOption(format!("grid_hz must be positive, got {}", opts.grid_hz)));
    }
    if !(opts.max_lag_ms > 0.0 && opts.max_lag_ms.is_finite()) {
        return Err(SyncError::BadOption(format!("max_lag_ms must be positive, got {}", opts.max_lag_ms)));
    }
    if !(opts.highpass_s >= 0.0 && opts.highpass_s.is_finite()) {
        return Err(SyncError::BadOption(format!("highpass_s must be ≥ 0, got {}", opts.highpass_s)));
    }
    let (tr, vr, dtr) = rates_of(reference);
    let (te, ve, dte) = rates_of(imu);
    if tr.len() < 10 {
        return Err(SyncError::TooFewSamples { which: "reference", n: tr.len() });
    }
    if te.len() < 10 {
        return Err(SyncError::TooFewSamples { which: "tested", n: te.len() });
    }
    let h = 1.0 / opts.grid_hz;
    let k_max = (opts.max_lag_ms * 1e-3 / h).round().max(1.0) as i64;
    let lag_s = k_max as f64 * h;
    let (a, b) = (tr[0].max(te[0]), tr[tr.len() - 1].min(te[te.len() - 1]));
    if b <= a {
        return Err(SyncError::NoOverlap { ref_span: span(&tr), imu_span: span(&te) });
    }
    // reference grid inside the overlap shrunk by the lag margin, so that every shifted
    // look-up of the tested IMU stays inside its data
    let (g0, g1) = (a + lag_s, b - lag_s);
    let overlap = g1 - g0;
    if overlap < opts.min_overlap_s {
        return Err(SyncError::ShortOverlap {
            overlap_s: overlap.max(0.0),
            need_s: opts.min_overlap_s,
            max_lag_ms: opts.max_lag_ms,
        });
    }
    let n = (overlap / h).floor() as usize + 1;
    let grid_r: Vec<f64> = (0..n).map(|i| g0 + i as f64 * h).collect();
    let grid_e: Vec<f64> = (0..n + 2 * k_max as usize).map(|i| g0 - lag_s + i as f64 * h).collect();

    let lags_ms: Vec<f64> = (-k_max..=k_max).map(|k| k as f64 * h * 1e3).collect();
    let mut axes = Vec::new();
    let mut axis_corr = vec![Vec::new(); 6];
    let (mut best_gyro_std, mut best_accel_std, mut best_peak) = (0.0f64, 0.0f64, f64::NEG_INFINITY);
    for ax in 0..6 {
        let is_gyro = ax < 3;
        if (is_gyro && opts.signals == Signals::Accel) || (!is_gyro && opts.signals == Signals::Gyro) {
            continue;
        }
        let mut r = interp_axis(&tr, &vr, ax, &grid_r);
        let mut e = interp_axis(&te, &ve, ax, &grid_e);
        let raw_mean = r.iter().sum::<f64>() / r.len() as f64;
        let std = (r.iter().map(|x| (x - raw_mean).powi(2)).sum::<f64>() / r.len() as f64).sqrt();
        let w = (opts.highpass_s * opts.grid_hz).round() as usize | 1;
        if opts.highpass_s > 0.0 {
            highpass(&mut r, w);
            highpass(&mut e, w);
        }
        let mr = r.iter().sum::<f64>() / r.len() as f64;
        r.iter_mut().for_each(|x| *x -= mr);
        let me = e.iter().sum::<f64>() / e.len() as f64;
        e.iter_mut().for_each(|x| *x -= me);
        let srr: f64 = r.iter().map(|x| x * x).sum();
        let need = if is_gyro { opts.min_gyro_std_rad_s } else { opts.min_accel_std_m_s2 };
        if is_gyro {
            best_gyro_std = best_gyro_std.max(std);
        } else {
            best_accel_std = best_accel_std.max(std);
        }
        if std < need {
            axes.push(AxisSync {
                axis: AXIS_NAMES[ax].into(),
                signal_std: std,
                used: false,
                peak_corr: f64::NAN,
                delay_ms: f64::NAN,
                delay_std_ms: f64::NAN,
                inverted: false,
            });
            continue;
        }
        // ρ(k): the tested window for lag k starts at grid_e index k_max + k
        let mut curve = Vec::with_capacity(lags_ms.len());
        for k in -k_max..=k_max {
            let off = (k_max + k) as usize;
            let w = &e[off..off + n];
            let (mut sre, mut see) = (0.0, 0.0);
            for (x, y) in r.iter().zip(w) {
                sre += x * y;
                see += y * y;
            }
            curve.push(if see > 0.0 { sre / (srr * see).sqrt() } else { 0.0 });
        }
        // an axis mounted the other way round correlates negatively: read it flipped
        let extreme = curve.iter().copied().fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
        let inverted = extreme < 0.0;
        if inverted {
            curve.iter_mut().for_each(|x| *x = -*x);
        }
        let (i, pos, val) = peak(&curve);
        best_peak = best_peak.max(val);
        let delay_ms = (pos - k_max as f64) * h * 1e3;
        let at_edge = i == 0 || i + 1 == curve.len();
        let delay_std_ms = if at_edge {
            f64::NAN
        } else {
            let beta2 = -(curve[i - 1] - 2.0 * curve[i] + curve[i + 1]) / (h * h) / val;
            let n_ind = overlap * (1.0 / dtr).min(1.0 / dte);
            let r2 = val * val;
            ((1.0 - r2).max(1e-12) / (r2 * n_ind * beta2.max(1e-300))).sqrt() * 1e3
        };
        axes.push(AxisSync {
            axis: AXIS_NAMES[ax].into(),
            signal_std: std,
            used: val >= opts.min_peak_corr && !at_edge && delay_std_ms.is_finite(),
            peak_corr: val,
            delay_ms,
            delay_std_ms,
            inverted,
        });
        axis_corr[ax] = curve;
    }
    if opts.signals == Signals::Auto && axes.iter().any(|a| a.used && a.axis.starts_with("gyro")) {
        for a in axes.iter_mut().filter(|a| a.axis.starts_with("accel")) {
            a.used = false;
        }
    }
    let used: Vec<usize> = (0..6).filter(|&ax| axes.iter().any(|a| a.axis == AXIS_NAMES[ax] && a.used)).collect();
    if used.is_empty() {
        if best_peak == f64::NEG_INFINITY {
            return Err(SyncError::NoMotion {
                gyro_deg_s: best_gyro_std.to_degrees(),
                accel_m_s2: best_accel_std,
                need_gyro_deg_s: opts.min_gyro_std_rad_s.to_degrees(),
                need_accel_m_s2: opts.min_accel_std_m_s2,
            });
        }
        if let Some(a) = axes.iter().find(|a| a.peak_corr >= opts.min_peak_corr && a.delay_std_ms.is_nan()) {
            return Err(SyncError::PeakAtEdge { lag_ms: a.delay_ms, max_lag_ms: opts.max_lag_ms });
        }
        return Err(SyncError::NoCorrelation { best: best_peak, need: opts.min_peak_corr });
    }
    let mut corr = vec![0.0; lags_ms.len()];
    for &ax in &used {
        for (c, x) in corr.iter_mut().zip(&axis_corr[ax]) {
            *c += x / used.len() as f64;
        }
    }
    let (i, _, val) = peak(&corr);
    if i == 0 || i + 1 == corr.len() {
        return Err(SyncError::PeakAtEdge { lag_ms: lags_ms[i], max_lag_ms: opts.max_lag_ms });
    }
    // inverse-variance mean of the used axes; uncertainty: the formal σ, or the scatter of
    // the axes about the mean when that is larger
    let ua: Vec<&AxisSync> = axes.iter().filter(|a| a.used).collect();
    let wsum: f64 = ua.iter().map(|a| 1.0 / (a.delay_std_ms * a.delay_std_ms)).sum();
    let delay_ms = ua.iter().map(|a| a.delay_ms / (a.delay_std_ms * a.delay_std_ms)).sum::<f64>() / wsum;
    let formal = (1.0 / wsum).sqrt();
    let delay_std_ms = if ua.len() >= 2 {
        let chi2 =
            ua.iter().map(|a| ((a.delay_ms - delay_ms) / a.delay_std_ms).powi(2)).sum::<f64>() / (ua.len() - 1) as f64;
        formal * chi2.sqrt().max(1.0)
    } else {
        formal
    };
    Ok(SyncResult {
        delay_ms,
        delay_std_ms,
        peak_corr: val,
        axes,
        lags_ms,
        corr,
        axis_corr,
        overlap_s: [g0, g1],
        grid_hz: opts.grid_hz,
        imu_rate_hz: 1.0 / dte,
        reference_rate_hz: 1.0 / dtr,
    })
}

/// The check on a drive that carries a reference IMU.
pub fn estimate_delay_drive(drive: &Drive, opts: &SyncOptions) -> Result<SyncResult, SyncError> {
    let r = drive.reference_imu.as_ref().ok_or(SyncError::NoReference)?;
    estimate_delay(&r.samples, &drive.imu, opts)
}

impl SyncResult {
    /// Correlation versus lag as CSV: lag_ms, combined, then the six axes (empty where not computed).
    pub fn to_csv(&self) -> String {
        let mut s = String::from("lag_ms,combined");
        for a in AXIS_NAMES {
            s.push(',');
            s.push_str(a);
        }
        s.push('\n');
        for (k, lag) in self.lags_ms.iter().enumerate() {
            s.push_str(&format!("{lag:.4},{:.9}", self.corr[k]));
            for c in &self.axis_corr {
                s.push(',');
                if let Some(v) = c.get(k) {
                    s.push_str(&format!("{v:.9}"));
                }
            }
            s.push('\n');
        }
        s
    }

    /// The correlation-versus-lag plot (Figure 4) as SVG: the combined curve and the used axes.
    pub fn to_svg(&self) -> String {
        let mut series: Vec<(&str, Vec<(f64, f64)>)> =
            vec![("combined", self.lags_ms.iter().copied().zip(self.corr.iter().copied()).collect())];
        for (k, a) in AXIS_NAMES.iter().enumerate() {
            if self.axes.iter().any(|x| x.axis == *a && x.used) {
                series.push((a, self.lags_ms.iter().copied().zip(self.axis_corr[k].iter().copied()).collect()));
            }
        }
        super::svg_plot(
            &format!("eq. 1 cross-correlation: delay {:+.3} ± {:.3} ms", self.delay_ms, self.delay_std_ms),
            &series,
            false,
            false,
            "lag (ms)",
            "normalised cross-correlation",
        )
    }

    /// A human-readable summary.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "IMU delay (eq. 1 cross-correlation): {:+.3} ± {:.3} ms  (peak ρ = {:.5})\n",
            self.delay_ms, self.delay_std_ms, self.peak_corr
        );
        s.push_str(&format!(
            "overlap {:.3}..{:.3} s ({:.1} s), IMU {:.1} Hz, reference {:.1} Hz, grid {:.0} Hz\n",
            self.overlap_s[0],
            self.overlap_s[1],
            self.overlap_s[1] - self.overlap_s[0],
            self.imu_rate_hz,
            self.reference_rate_hz,
            self.grid_hz
        ));
        s.push_str(&format!(
            "{:<9}{:>14}{:>10}{:>12}{:>10}  used\n",
            "axis", "signal std", "peak ρ", "delay ms", "σ ms"
        ));
        for a in &self.axes {
            let (unit, k) = if a.axis.starts_with("gyro") { ("°/s", 1f64.to_degrees()) } else { ("m/s²", 1.0) };
            s.push_str(&format!(
                "{:<9}{:>9.4} {:<4}{:>10.5}{:>12.3}{:>10.4}  {}\n",
                a.axis,
                a.signal_std * k,
                unit,
                a.peak_corr,
                a.delay_ms,
                a.delay_std_ms,
                match (a.used, a.inverted) {
                    (true, false) => "yes",
                    (true, true) => "yes (axis inverted)",
                    (false, true) => "no (axis inverted)",
                    (false, false) => "no",
                }
            ));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use egi_datasets::sim::{simulate, SimSpec};

    /// The default drive without the car's vibration: the simulated reference IMU carries none
    /// (docs/simulator.md), so with it the two IMUs disagree by more than their delay.
    fn drive(delay_s: f64, dur_s: f64) -> Drive {
        let mut spec = SimSpec::preset("default");
        spec.vibration = Some("none".into());
        spec.imu_delay_s = Some(delay_s);
        spec.duration_override_s = Some(dur_s);
        simulate(&spec).expect("simulate")
    }

    #[test]
    fn parabola_vertex() {
        // y = −(x − 0.3)²
        let f = |x: f64| -(x - 0.3f64).powi(2);
        assert!((parabolic_offset(f(-1.0), f(0.0), f(1.0)) - 0.3).abs() < 1e-12);
    }

    #[test]
    fn recovers_known_delay_and_zero() {
        // the first 200 s of the default drive: 60 s static, acceleration, cruise, a 90° turn
        for delay_ms in [3.2, 0.0] {
            let d = drive(delay_ms * 1e-3, 200.0);
            assert_eq!(d.meta.true_imu_delay_s, Some(delay_ms * 1e-3));
            let r = estimate_delay_drive(&d, &SyncOptions::default()).unwrap();
            eprintln!("true {delay_ms} ms:\n{}", r.to_text());
            assert!((r.delay_ms - delay_ms).abs() < 0.2, "true {delay_ms} ms, estimated {} ms", r.delay_ms);
            assert!(r.delay_std_ms.is_finite() && r.delay_std_ms < 0.2, "σ {}", r.delay_std_ms);
            assert!(r.axes.iter().filter(|a| a.used).count() >= 2);
            // the uncertainty is not absurdly optimistic: the error is within 5σ + 0.02 ms
            assert!((r.delay_ms - delay_ms).abs() < 5.0 * r.delay_std_ms + 0.02, "{} ± {}", r.delay_ms, r.delay_std_ms);
            // the accelerometers alone also read it
            let a =
                estimate_delay_drive(&d, &SyncOptions { signals: Signals::Accel, ..SyncOptions::default() }).unwrap();
            assert!((a.delay_ms - delay_ms).abs() < 0.2, "accel only: {} ms", a.delay_ms);
            // the curve is the paper's Figure 4: maximum near the delay, lower at the window edges
            let edge = r.corr[0].max(r.corr[r.corr.len() - 1]);
            assert!(r.peak_corr > edge);
            let svg = r.to_svg();
            assert!(
                svg.starts_with("<svg")
                    && svg.matches("<polyline").count() == 1 + r.axes.iter().filter(|a| a.used).count()
            );
            assert_eq!(r.to_csv().lines().count(), r.lags_ms.len() + 1);
        }
    }

    #[test]
    fn bad_inputs_are_errors() {
        let d = drive(0.0032, 120.0);
        let refimu = d.reference_imu.clone().unwrap().samples;
        // not overlapping: the reference an hour later
        let late: Vec<ImuSample> = refimu.iter().map(|s| ImuSample { t_s: s.t_s + 3600.0, ..*s }).collect();
        let e = estimate_delay(&late, &d.imu, &SyncOptions::default()).unwrap_err();
        assert!(matches!(e, SyncError::NoOverlap { .. }), "{e}");
        // too short an overlap: 5 s of reference
        let t0 = refimu[0].t_s;
        let short: Vec<ImuSample> = refimu.iter().filter(|s| s.t_s < t0 + 5.0).copied().collect();
        let e = estimate_delay(&short, &d.imu, &SyncOptions::default()).unwrap_err();
        assert!(matches!(e, SyncError::ShortOverlap { .. }), "{e}");
        // no motion: the first 55 s are static
        let stat_ref: Vec<ImuSample> = refimu.iter().filter(|s| s.t_s < t0 + 55.0).copied().collect();
        let e = estimate_delay(&stat_ref, &d.imu, &SyncOptions::default()).unwrap_err();
        assert!(matches!(e, SyncError::NoMotion { .. }), "{e}");
        // no reference at all
        let mut d2 = d.clone();
        d2.reference_imu = None;
        assert!(matches!(estimate_delay_drive(&d2, &SyncOptions::default()), Err(SyncError::NoReference)));
        // empty
        assert!(matches!(estimate_delay(&[], &d.imu, &SyncOptions::default()), Err(SyncError::TooFewSamples { .. })));
    }

    #[test]
    fn jitter_drops_and_duplicates_do_not_move_the_peak() {
        let mut spec = SimSpec::preset("default");
        spec.duration_override_s = Some(200.0);
        let mut tm = egi_datasets::presets::TimingModel::egi1000(0.0032);
        tm.jitter_std_s = 200e-6;
        tm.p_drop = 0.01;
        tm.p_duplicate = 0.01;
        spec.timing = Some(tm);
        let d = simulate(&spec).unwrap();
        let info = d.meta.sim.as_ref().unwrap();
        assert!(info.dropped_imu_samples > 100 && info.duplicated_imu_samples > 100);
        let r = estimate_delay_drive(&d, &SyncOptions::default()).unwrap();
        eprintln!("{} dropped, {} duplicated:\n{}", info.dropped_imu_samples, info.duplicated_imu_samples, r.to_text());
        assert!((r.delay_ms - 3.2).abs() < 0.2, "{}", r.to_text());
    }

    #[test]
    fn an_inverted_axis_is_read_flipped() {
        let mut d = drive(0.0032, 200.0);
        let r = d.reference_imu.as_mut().unwrap();
        for s in &mut r.samples {
            s.dtheta_rad[2] = -s.dtheta_rad[2];
        }
        let r = estimate_delay_drive(&d, &SyncOptions::default()).unwrap();
        let z = r.axes.iter().find(|a| a.axis == "gyro-z").unwrap();
        assert!(z.inverted && z.used && !r.axes[0].inverted, "{}", r.to_text());
        assert!((r.delay_ms - 3.2).abs() < 0.2, "{}", r.delay_ms);
    }

    #[test]
    fn delay_beyond_the_window_is_reported() {
        let d = drive(0.030, 200.0);
        let opts = SyncOptions { max_lag_ms: 10.0, ..SyncOptions::default() };
        let e = estimate_delay_drive(&d, &opts).unwrap_err();
        assert!(matches!(e, SyncError::PeakAtEdge { .. }), "{e}");
    }
}
