//! Allan-variance noise identification of a static log (paper §2.3, Table 2).
//!
//! For each of the six signals, the overlapping Allan deviation σ(τ) at log-spaced τ
//! (`egi_datasets::sim::allan::overlapping_adev`), then:
//! - white noise N (ARW, VRW): the τ^-½ line σ(τ) = N/√τ read at τ = 1 s, i.e. the mean of
//!   σ(τ)·√τ over the τ where white noise dominates (0.1-2 s, within the log);
//! - bias instability B: the flat part of the curve divided by 0.664. It is obtained from a
//!   white + first-order Gauss-Markov fit of the curve (σ² = N²/τ + σ_gm²·g(τ; T); its hump,
//!   0.6174·σ_gm, read as the flicker floor 0.664·B), and also read directly as the largest
//!   σ(τ) after removing the white part (biased high by the scatter of the points). B is
//!   *resolved* only when the fitted bias part rises clearly above the white part
//!   (variance ratio ≥ 3) at some τ of the log; otherwise the log is too short for it and the
//!   report gives an upper bound (the curve's minimum / 0.664) instead of a number;
//! - rate random walk K: where the end of the curve rises with slope ≥ +0.35, K = σ(τ)·√(3/τ).
//!
//! The filter's bias model is then decided per axis ([`BiasModelChoice`]): a first-order
//! Gauss-Markov process only where the curve resolves one — the bias part resolved, the
//! correlation times that fit about as well as the best one (cost within 1.5×) spanning at most
//! a factor of 4, reaching neither end of the fit's grid nor beyond a tenth of the record, the Allan hump (at 1.89·T) inside the reliable part of the curve and the curve after
//! it flat or falling (not still rising). Otherwise a random walk: of the measured K where the
//! end of the curve rises; else one that matches the bias part of the curve at the longest
//! reliable τ (resolved without a resolved correlation); else (bias not resolved) one whose
//! Allan deviation at the longest reliable τ is the most the curve allows there: the measured
//! variance plus one standard error of its estimate (NIST SP 1065 degrees of freedom), less the
//! white line's, and never more than the log's detection limit. A correlation time the log
//! cannot resolve is never written.

use egi_config::FilterConfigFile;
use egi_datasets::presets::{FLICKER_FLOOR_FACTOR, GM_ALLAN_PEAK_TAU_FACTOR, MICRO_G};
use egi_datasets::sim::allan::{
    bias_instability, fit_white_gauss_markov, log_spaced_clusters, overlapping_adev, white_density, AllanPoint,
    WhiteGmFit,
};
use egi_kernels::params::{ACCEL_BIAS, GYRO_BIAS, HOUR_S};
use egi_kernels::{FilterParams, ImuSample};
use serde::{Deserialize, Serialize};

use super::{rates_of, AXIS_NAMES};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AllanOptions {
    /// τ values per decade.
    pub per_decade: usize,
    /// Shortest log accepted, s.
    pub min_duration_s: f64,
    /// Variance ratio (bias part / white part) at which the bias instability counts as resolved.
    pub resolve_ratio: f64,
}

impl Default for AllanOptions {
    fn default() -> Self {
        AllanOptions { per_decade: 10, min_duration_s: 300.0, resolve_ratio: 3.0 }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum AllanError {
    #[error("the static log has {n} usable IMU samples (need at least 1000)")]
    TooFewSamples { n: usize },
    #[error("the static log lasts {duration_s:.1} s; an Allan analysis needs at least {need_s:.0} s (an hour or more to see bias instability)")]
    TooShort { duration_s: f64, need_s: f64 },
    #[error("the log is not static: the {axis} signal varies by {std:.4} {unit} (std), more than noise can (is the IMU moving?)")]
    NotStatic { axis: String, std: f64, unit: &'static str },
    #[error("{axis}: the curve has no points between 0.1 s and 2 s to read the white noise at τ = 1 s")]
    NoWhiteRange { axis: String },
    #[error("invalid option: {0}")]
    BadOption(String),
}

/// One axis.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AxisAllan {
    pub axis: String,
    /// (τ s, σ(τ) in rad/s or m/s², number of terms).
    pub curve: Vec<(f64, f64, usize)>,
    /// White-noise density, rad/√s or m/s/√s (σ at τ = 1 s).
    pub white: f64,
    /// Bias-instability coefficient B (rad/s or m/s²) from the fit; meaningful if `resolved`.
    pub bias_instability: f64,
    /// B read as the largest white-removed σ / 0.664 (biased high), and its τ.
    pub bias_instability_readoff: Option<(f64, f64)>,
    pub resolved: bool,
    /// Detection limit of B for this log: a bias instability whose floor reached
    /// √resolve_ratio × the white-noise line at the longest reliable τ (≥ 8 independent
    /// clusters) would have been resolved. When not resolved, B is below about this.
    pub bias_instability_upper: f64,
    /// Fitted Gauss-Markov σ and correlation time (the filter's bias model).
    pub gm_std: f64,
    pub gm_corr_time_s: f64,
    /// Rate random walk K (rad/s/√s or m/s²/√s), where visible.
    pub rate_random_walk: Option<f64>,
    /// The bias model this axis gets in the filter, and why.
    pub bias_model: BiasModelChoice,
    pub bias_model_reason: String,
}

/// The filter's model of one axis' bias, from its Allan curve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum BiasModelChoice {
    /// First-order Gauss-Markov: steady-state σ and correlation time.
    GaussMarkov { std: f64, corr_time_s: f64 },
    /// Random walk of density K (rad/s/√s or m/s²/√s), with the prior σ the log shows: the
    /// fitted bias level σ_gm where the bias is resolved, else the walk's Allan deviation
    /// K·√(τ/3) at the longest reliable τ.
    RandomWalk { density: f64, prior_std: f64 },
}

impl BiasModelChoice {
    pub fn is_gauss_markov(&self) -> bool {
        matches!(self, BiasModelChoice::GaussMarkov { .. })
    }
}

/// Widest spread hi/lo of the correlation times that fit about as well as the best
/// (`WhiteGmFit::corr_time_lo_s`..`hi`) for the correlation time to count as measured: T known
/// to a factor of 2 either way.
pub const MAX_CORR_TIME_SPREAD: f64 = 4.0;

/// The per-axis decision (see the module doc). `curve` the axis' points, `white` its density,
/// `fit` the white + Gauss-Markov fit over [`fit_lo_s`, 10·its longest τ], `tau_max_s` the
/// longest reliable τ, `rrw` the rate random walk of the rising tail.
#[allow(clippy::too_many_arguments)]
pub fn decide_bias_model(
    curve: &[AllanPoint],
    white: f64,
    fit: Option<&WhiteGmFit>,
    fit_lo_s: f64,
    resolved: bool,
    duration_s: f64,
    tau_max_s: f64,
    rrw: Option<f64>,
    detection_floor: f64,
) -> (BiasModelChoice, String) {
    // the prior σ: the bias level the fit sees where the bias is resolved, else the walk's own
    // Allan deviation at the longest reliable τ
    let seen = fit.filter(|_| resolved).map(|f| f.gm_std).filter(|s| s.is_finite() && *s > 0.0);
    let rw =
        |k: f64| BiasModelChoice::RandomWalk { density: k, prior_std: seen.unwrap_or(k * (tau_max_s / 3.0).sqrt()) };
    if let Some(k) = rrw {
        return (rw(k), "random walk: the curve still rises at the end of the log (rate random walk)".into());
    }
    let reliable: Vec<&AllanPoint> = curve.iter().filter(|p| p.tau_s >= fit_lo_s && p.tau_s <= tau_max_s).collect();
    // the bias part σ_B(τ) = √(σ² − N²/τ) at the longest reliable τ
    let bias_part_at_end =
        reliable.last().map(|p| (p.adev * p.adev - white * white / p.tau_s).max(0.0).sqrt()).unwrap_or(0.0);
    if !resolved {
        // What the log can say about a bias it does not resolve: at the longest reliable τ the
        // bias part of the Allan variance is at most the measured variance, raised by one
        // standard error of its estimate, less the white line's. The overlapping estimator's
        // equivalent degrees of freedom for a white-noise curve (NIST SP 1065, Table 5, large
        // N): edf ≈ 3N/(2m) − 2 with N/m = record/τ, relative standard error √(2/edf). The
        // detection limit (`detection_floor`: the bias that would have been resolved) bounds it
        // from above. A random walk of that bias part at τ_max: K²·τ/3 = σ_B².
        let k_limit = detection_floor * FLICKER_FLOOR_FACTOR * (3.0 / tau_max_s).sqrt();
        let Some(p) = reliable.last() else {
            return (rw(k_limit), "random walk at the log's detection limit: no reliable point of the curve".into());
        };
        let edf = (1.5 * duration_s / p.tau_s - 2.0).max(1.0);
        let rel_se = (2.0 / edf).sqrt();
        let bias_var = (p.adev * p.adev * (1.0 + rel_se) - white * white / p.tau_s).max(0.0);
        let k = (3.0 * bias_var / p.tau_s).sqrt().min(k_limit);
        return (
            rw(k),
            format!(
                "random walk bounded by the curve: the bias stays below the white-noise line up to τ = {tau_max_s:.0} s; \
                 its part is at most the variance there plus one standard error ({:.0} %, {edf:.0} degrees of freedom)",
                rel_se * 100.0
            ),
        );
    }
    let matched = |why: String| {
        let k = bias_part_at_end * (3.0 / tau_max_s).sqrt();
        (rw(k), format!("random walk matching the bias part of the curve at τ = {tau_max_s:.0} s: {why}"))
    };
    let Some(f) = fit else {
        return matched("no Gauss-Markov fit".into());
    };
    let t = f.gm_corr_time_s;
    let (t_lo, t_hi) = (f.corr_time_lo_s, f.corr_time_hi_s);
    if t_lo <= 1.2 * f.grid_lo_s || t_hi >= f.grid_hi_s / 1.2 {
        return matched(format!(
            "the fitted correlation time ({t:.0} s, fits as well from {t_lo:.0} to {t_hi:.0} s) reaches the edge of the fit range"
        ));
    }
    if t_hi > MAX_CORR_TIME_SPREAD * t_lo {
        return matched(format!(
            "the correlation time is not pinned down: the curve fits as well from {t_lo:.0} to {t_hi:.0} s (best {t:.0} s)"
        ));
    }
    if t_hi > duration_s / 10.0 {
        return matched(format!(
            "the fitted correlation time ({t:.0} s, fits as well up to {t_hi:.0} s) is not well inside the {duration_s:.0} s record"
        ));
    }
    let peak_tau = GM_ALLAN_PEAK_TAU_FACTOR * t;
    if peak_tau > tau_max_s {
        return matched(format!(
            "the Gauss-Markov hump ({peak_tau:.0} s for T = {t:.0} s) lies beyond the reliable part of the curve"
        ));
    }
    // after the hump the curve must flatten or fall
    let after: Vec<&&AllanPoint> = reliable.iter().filter(|p| p.tau_s >= peak_tau).collect();
    if let (Some(a), Some(b)) = (after.first(), after.last()) {
        if b.tau_s > a.tau_s * 1.5 {
            let slope = (b.adev / a.adev).ln() / (b.tau_s / a.tau_s).ln();
            if slope > 0.15 {
                return matched(format!(
                    "the curve keeps rising after the Gauss-Markov hump (slope {slope:+.2}), no correlation resolved"
                ));
            }
        }
    }
    (
        BiasModelChoice::GaussMarkov { std: f.gm_std, corr_time_s: t },
        format!(
            "Gauss-Markov: correlation time {t:.0} s resolved ({t_lo:.0}-{t_hi:.0} s; hump at {peak_tau:.0} s, then flat or falling)"
        ),
    )
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AllanReport {
    pub tau0_s: f64,
    pub duration_s: f64,
    pub samples: usize,
    pub axes: Vec<AxisAllan>,
}

const ARW_K: f64 = std::f64::consts::PI / 180.0 / 60.0; // 1 °/√h in rad/√s
const VRW_K: f64 = 1.0 / 60.0; // 1 m/s/√h in m/s/√s
const DEG_H: f64 = std::f64::consts::PI / 180.0 / HOUR_S; // 1 °/h in rad/s

/// Allan analysis of a static log.
pub fn analyse(samples: &[ImuSample], opts: &AllanOptions) -> Result<AllanReport, AllanError> {
    if opts.per_decade == 0 || opts.per_decade > 100 {
        return Err(AllanError::BadOption(format!("per_decade must be 1..100, got {}", opts.per_decade)));
    }
    let (t, v, tau0) = rates_of(samples);
    if t.len() < 1000 {
        return Err(AllanError::TooFewSamples { n: t.len() });
    }
    let duration_s = t[t.len() - 1] - t[0] + tau0;
    if duration_s < opts.min_duration_s {
        return Err(AllanError::TooShort { duration_s, need_s: opts.min_duration_s });
    }
    let ms = log_spaced_clusters(t.len(), opts.per_decade);
    let mut axes = Vec::new();
    for ax in 0..6 {
        let inc: Vec<f64> = v.iter().map(|r| r[ax] * tau0).collect();
        let mean = v.iter().map(|r| r[ax]).sum::<f64>() / v.len() as f64;
        let std = (v.iter().map(|r| (r[ax] - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
        // a moving IMU: rate std of 0.5 °/s or accel std of 0.5 m/s² is not sensor noise of
        // any IMU this tool is for
        let (lim, unit, k) =
            if ax < 3 { (0.5f64.to_radians(), "°/s", 1f64.to_degrees()) } else { (0.5, "m/s²", 1.0) };
        if std > lim {
            return Err(AllanError::NotStatic { axis: AXIS_NAMES[ax].into(), std: std * k, unit });
        }
        let c = overlapping_adev(&inc, tau0, &ms);
        let white = white_density(&c, 0.1f64.max(2.0 * tau0), 2.0)
            .ok_or_else(|| AllanError::NoWhiteRange { axis: AXIS_NAMES[ax].into() })?;
        let fit = fit_white_gauss_markov(&c, 0.1f64.max(2.0 * tau0), 0);
        let readoff = bias_instability(&c, white, t.len() * 3 / 4);
        // decisions only on points with at least 8 independent clusters (N/m ≥ 8)
        let n = t.len() as f64;
        let reliable: Vec<&AllanPoint> = c.iter().filter(|p| n * tau0 / p.tau_s >= 8.0).collect();
        let tau_max = reliable.last().map(|p| p.tau_s).unwrap_or(tau0);
        // detection limit: a bias instability whose floor reached √ratio × the white line at
        // the longest reliable τ would have been resolved
        let upper = opts.resolve_ratio.sqrt() * white / tau_max.sqrt() / FLICKER_FLOOR_FACTOR;
        // resolved: somewhere the measured variance is at least `resolve_ratio` times the
        // white-noise line's (the bias part shows above the scatter)
        let excess = reliable.iter().map(|p| p.adev * p.adev * p.tau_s / (white * white)).fold(0.0, f64::max);
        let (b, gm_std, gm_t) = match fit {
            Some(f) => {
                tracing::debug!(
                    "{}: fit N {:.4e} σgm {:.4e} T {:.1} s, max variance / white line {excess:.2}",
                    AXIS_NAMES[ax],
                    f.white,
                    f.gm_std,
                    f.gm_corr_time_s
                );
                (f.bias_instability, f.gm_std, f.gm_corr_time_s)
            }
            None => (f64::NAN, f64::NAN, f64::NAN),
        };
        let resolved = fit.is_some() && excess >= opts.resolve_ratio;
        let rrw = rate_random_walk(&c, tau0);
        let (bias_model, bias_model_reason) = decide_bias_model(
            &c,
            white,
            fit.as_ref(),
            0.1f64.max(2.0 * tau0),
            resolved,
            duration_s,
            tau_max,
            rrw,
            upper,
        );
        axes.push(AxisAllan {
            axis: AXIS_NAMES[ax].into(),
            curve: c.iter().map(|p| (p.tau_s, p.adev, p.n_terms)).collect(),
            white,
            bias_instability: b,
            bias_instability_readoff: readoff,
            resolved,
            bias_instability_upper: upper,
            gm_std,
            gm_corr_time_s: gm_t,
            rate_random_walk: rrw,
            bias_model,
            bias_model_reason,
        });
    }
    Ok(AllanReport { tau0_s: tau0, duration_s, samples: t.len(), axes })
}

/// K from the last points of the curve if they rise with a slope of at least +0.35 (RRW is +½).
fn rate_random_walk(c: &[AllanPoint], tau0: f64) -> Option<f64> {
    // at least 8 independent clusters: N/m = (n_terms + 2m)/m
    let pts: Vec<&AllanPoint> = c.iter().filter(|p| (p.n_terms as f64 / (p.tau_s / tau0) + 2.0) >= 8.0).collect();
    if pts.len() < 6 {
        return None;
    }
    let tail = &pts[pts.len() - 4..];
    let (a, b) = (tail[0], tail[tail.len() - 1]);
    let slope = (b.adev / a.adev).ln() / (b.tau_s / a.tau_s).ln();
    if slope >= 0.35 {
        let k = tail.iter().map(|p| p.adev * (3.0 / p.tau_s).sqrt()).sum::<f64>() / tail.len() as f64;
        Some(k)
    } else {
        None
    }
}

/// A sensor triad's summary (the paper quotes one number per sensor type): 3-axis means.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TriadSummary {
    pub white: f64,
    pub bias_instability: f64,
    /// All three axes resolved.
    pub resolved: bool,
    pub bias_instability_upper: f64,
    pub gm_std: f64,
    pub gm_corr_time_s: f64,
}

impl AllanReport {
    fn triad(&self, first: usize) -> TriadSummary {
        let a = &self.axes[first..first + 3];
        let mean = |f: &dyn Fn(&AxisAllan) -> f64| a.iter().map(f).sum::<f64>() / 3.0;
        TriadSummary {
            white: mean(&|x| x.white),
            bias_instability: mean(&|x| x.bias_instability),
            resolved: a.iter().all(|x| x.resolved),
            bias_instability_upper: a.iter().map(|x| x.bias_instability_upper).fold(0.0, f64::max),
            gm_std: mean(&|x| x.gm_std),
            gm_corr_time_s: mean(&|x| x.gm_corr_time_s),
        }
    }
    pub fn gyro(&self) -> TriadSummary {
        self.triad(0)
    }
    pub fn accel(&self) -> TriadSummary {
        self.triad(3)
    }

    /// The paper's Table 2 layout, per axis and the 3-axis mean.
    pub fn to_table(&self) -> String {
        let mut s = format!(
            "Allan variance: {:.1} s static log, {} samples, τ0 = {:.4} s\n",
            self.duration_s, self.samples, self.tau0_s
        );
        s.push_str(&format!("{:<30}{:>12}{:>12}{:>12}{:>12}\n", "Error model", "x", "y", "z", "mean"));
        let bi = |x: &AxisAllan, k: f64| {
            if x.resolved {
                format!("{:.5}", x.bias_instability / k)
            } else {
                format!("<{:.4}", x.bias_instability_upper / k)
            }
        };
        let tri_bi = |t: TriadSummary, k: f64| {
            if t.resolved {
                format!("{:.5}", t.bias_instability / k)
            } else {
                format!("<{:.4}", t.bias_instability_upper / k)
            }
        };
        let g = self.gyro();
        let a = self.accel();
        s.push_str("Gyroscope\n");
        s.push_str(&format!(
            "{:<30}{:>12}{:>12}{:>12}{:>12}\n",
            "  Bias instability (deg/h)",
            bi(&self.axes[0], DEG_H),
            bi(&self.axes[1], DEG_H),
            bi(&self.axes[2], DEG_H),
            tri_bi(g, DEG_H)
        ));
        s.push_str(&format!(
            "{:<30}{:>12.6}{:>12.6}{:>12.6}{:>12.6}\n",
            "  Angular random walk (deg/√h)",
            self.axes[0].white / ARW_K,
            self.axes[1].white / ARW_K,
            self.axes[2].white / ARW_K,
            g.white / ARW_K
        ));
        s.push_str("Accelerometers\n");
        s.push_str(&format!(
            "{:<30}{:>12}{:>12}{:>12}{:>12}\n",
            "  Bias instability (µg)",
            bi(&self.axes[3], MICRO_G),
            bi(&self.axes[4], MICRO_G),
            bi(&self.axes[5], MICRO_G),
            tri_bi(a, MICRO_G)
        ));
        s.push_str(&format!(
            "{:<30}{:>12.6}{:>12.6}{:>12.6}{:>12.6}\n",
            "  Velocity random walk (m/s/√h)",
            self.axes[3].white / VRW_K,
            self.axes[4].white / VRW_K,
            self.axes[5].white / VRW_K,
            a.white / VRW_K
        ));
        for x in &self.axes {
            if let Some(k) = x.rate_random_walk {
                let (kk, unit) = if x.axis.starts_with("gyro") {
                    (DEG_H / 60.0, "deg/h/√h")
                } else {
                    (MICRO_G / 60.0, "µg/√h")
                };
                s.push_str(&format!("  {} rate random walk: {:.5} {unit}\n", x.axis, k / kk));
            }
        }
        if !g.resolved || !a.resolved {
            s.push_str("'<' : bias instability not resolved (the curve does not rise clearly above the white-noise line within this log); the number is the log's detection limit. Record longer.\n");
        }
        s
    }

    /// Log-log Allan deviation plots as SVG: gyros (°/h) and accelerometers (µg), one each.
    pub fn to_svg(&self) -> (String, String) {
        let mk = |first: usize, k: f64, unit: &str| {
            let series: Vec<(&str, Vec<(f64, f64)>)> = self.axes[first..first + 3]
                .iter()
                .map(|a| (a.axis.as_str(), a.curve.iter().map(|p| (p.0, p.1 / k)).collect()))
                .collect();
            super::svg_plot(
                &format!("Allan deviation, {:.0} s static log", self.duration_s),
                &series,
                true,
                true,
                "τ (s)",
                &format!("σ(τ) ({unit})"),
            )
        };
        (mk(0, DEG_H, "deg/h"), mk(3, MICRO_G, "µg"))
    }

    /// Allan deviation curves as CSV (tau_s, then σ of the six axes in rad/s and m/s²).
    pub fn to_csv(&self) -> String {
        let mut s = String::from("tau_s");
        for a in &self.axes {
            s.push(',');
            s.push_str(&a.axis);
        }
        s.push('\n');
        for (i, p) in self.axes[0].curve.iter().enumerate() {
            s.push_str(&format!("{:.6}", p.0));
            for a in &self.axes {
                s.push_str(&format!(",{:.6e}", a.curve[i].1));
            }
            s.push('\n');
        }
        s
    }

    /// A filter configuration with this log's noise: ARW, VRW, bias σ and correlation times
    /// measured per axis; everything else (scale factors, updates, lever arm…) from `base`.
    /// Where the bias instability is not resolved, the base's bias σ and correlation time stay.
    pub fn to_config(&self, base: &FilterParams) -> FilterConfigFile {
        let mut p = *base;
        let n = &mut p.imu_noise;
        for i in 0..3 {
            n.arw_rad_sqrt_s[i] = self.axes[i].white;
            n.vrw_m_s_sqrt_s[i] = self.axes[i + 3].white;
        }
        let (std, tau) = self.triad_bias_model(0);
        n.gyro_bias_std_rad_s = std;
        n.corr_time_s[GYRO_BIAS] = tau;
        let (std, tau) = self.triad_bias_model(3);
        n.accel_bias_std_m_s2 = std;
        n.corr_time_s[ACCEL_BIAS] = tau;
        FilterConfigFile::from_params(&p, None)
    }

    /// The filter's bias σ per axis and the (signed) correlation time of a triad (one τ per
    /// triad in `ImuNoise`): Gauss-Markov when all three axes got one (their mean T), else a
    /// random walk for all three (τ < 0) with each axis' prior σ (a Gauss-Markov axis: its σ
    /// and q = 2σ²/T) and one |τ| = 2·Σσ²/ΣK², so that the triad's q adds up to ΣK² (each
    /// axis' q = 2σ_i²/|τ|).
    pub fn triad_bias_model(&self, first: usize) -> ([f64; 3], f64) {
        let a = &self.axes[first..first + 3];
        if a.iter().all(|x| x.bias_model.is_gauss_markov()) {
            let mut std = [0.0; 3];
            let mut t = 0.0;
            for (i, x) in a.iter().enumerate() {
                if let BiasModelChoice::GaussMarkov { std: s, corr_time_s } = x.bias_model {
                    std[i] = s;
                    t += corr_time_s / 3.0;
                }
            }
            return (std, t);
        }
        let (k, std): (Vec<f64>, Vec<f64>) = a
            .iter()
            .map(|x| match x.bias_model {
                BiasModelChoice::RandomWalk { density, prior_std } => (density, prior_std),
                BiasModelChoice::GaussMarkov { std, corr_time_s } => (std * (2.0 / corr_time_s).sqrt(), std),
            })
            .unzip();
        let t_abs = 2.0 * std.iter().map(|s| s * s).sum::<f64>() / k.iter().map(|k| k * k).sum::<f64>();
        ([std[0], std[1], std[2]], -t_abs)
    }

    /// One line per axis: the bias model it got and why.
    pub fn bias_model_text(&self) -> String {
        let mut s = String::from("Bias model per axis (the filter's, in --out):\n");
        for x in &self.axes {
            let gyro = x.axis.starts_with("gyro");
            let (k, unit, kk, kunit) = if gyro {
                (DEG_H, "deg/h", DEG_H / 60.0, "deg/h/√h")
            } else {
                (MICRO_G, "µg", MICRO_G / 60.0, "µg/√h")
            };
            let m = match x.bias_model {
                BiasModelChoice::GaussMarkov { std, corr_time_s } => {
                    format!("Gauss-Markov σ {:.5} {unit}, T {corr_time_s:.0} s", std / k)
                }
                BiasModelChoice::RandomWalk { density, prior_std } => {
                    format!("random walk K {:.5} {kunit}, prior σ {:.5} {unit}", density / kk, prior_std / k)
                }
            };
            s.push_str(&format!("  {:<8} {m} — {}\n", x.axis, x.bias_model_reason));
        }
        s
    }

    /// Just the `[imu_noise]` table of [`Self::to_config`], as TOML text.
    pub fn noise_block_toml(&self, base: &FilterParams) -> String {
        #[derive(Serialize)]
        struct Only<'a> {
            imu_noise: &'a egi_config::ImuNoiseFile,
        }
        let cfg = self.to_config(base);
        toml::to_string(&Only { imu_noise: &cfg.imu_noise }).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use egi_datasets::presets::imu_preset;
    use egi_datasets::sim::{simulate, SimSpec};

    fn static_log(dur_s: f64, rate_hz: Option<f64>) -> Vec<ImuSample> {
        let mut spec = SimSpec::preset("static");
        spec.duration_override_s = Some(dur_s);
        spec.imu_rate_hz = rate_hz;
        simulate(&spec).expect("simulate").imu
    }

    #[test]
    fn static_hour_recovers_arw_vrw_and_accel_bias_instability() {
        let imu = static_log(3600.0, None);
        let r = analyse(&imu, &AllanOptions::default()).unwrap();
        eprintln!("{}", r.to_table());
        for x in &r.axes {
            eprintln!(
                "{}: σgm {:.4e} T {:.1} s B {:.4e} resolved {}",
                x.axis, x.gm_std, x.gm_corr_time_s, x.bias_instability, x.resolved
            );
        }
        let p = imu_preset("imu1000-allan").unwrap();
        let (g, a) = (r.gyro(), r.accel());
        let rel = |x: f64, want: f64| (x / want - 1.0).abs();
        assert!(
            rel(g.white, p.gyro.white_density) < 0.10,
            "ARW {} vs {}",
            g.white / ARW_K,
            p.gyro.white_density / ARW_K
        );
        assert!(
            rel(a.white, p.accel.white_density) < 0.10,
            "VRW {} vs {}",
            a.white / VRW_K,
            p.accel.white_density / VRW_K
        );
        for x in &r.axes {
            let want = if x.axis.starts_with("gyro") { p.gyro.white_density } else { p.accel.white_density };
            assert!(rel(x.white, want) < 0.10, "{}: {} vs {want}", x.axis, x.white);
        }
        assert!(a.resolved);
        assert!(rel(a.bias_instability, 1.211 * MICRO_G) < 0.10, "accel B {} µg", a.bias_instability / MICRO_G);
        // the gyro's 0.0015 °/h is below its ARW line within an hour: not resolved, and the
        // bound must hold the truth
        assert!(!g.resolved, "gyro B claimed resolved from 1 h: {} deg/h", g.bias_instability / DEG_H);
        assert!(g.bias_instability_upper >= 0.0015 * DEG_H);
        // the noise block reads back as a filter configuration
        let base = egi_drive_io::load::spec_sheet_params("imu1000-spec", [0.0; 3]);
        let cfg = r.to_config(&base);
        let back = FilterConfigFile::from_toml_str(&cfg.to_toml_string().unwrap()).unwrap().to_params().unwrap();
        assert!(rel(back.imu_noise.arw_rad_sqrt_s[2], r.axes[2].white) < 1e-9);
        let (std, tau) = r.triad_bias_model(3);
        assert!(rel(back.imu_noise.accel_bias_std_m_s2[0], std[0]) < 1e-9);
        assert!(rel(back.imu_noise.corr_time_s[ACCEL_BIAS], tau) < 1e-9);
        // an hour does not pin the accelerometers' 100 s correlation time down on every axis
        // (the fit's T spreads by more than a factor 4 on one), nor resolve the gyro's bias:
        // both triads are random walks, none with a correlation time the log cannot give
        eprintln!("{}", r.bias_model_text());
        assert!(back.imu_noise.is_random_walk(GYRO_BIAS));
        // the gyro walk is the one the curve bounds, not the detection limit's: the simulated
        // bias (Gauss-Markov σ, T) has the short-time density K = σ·√(2/T) (0.0043 °/h/√h);
        // the detection limit's walk was 3× that and cost the tunnel 2 of 10 seeds beyond 1 m
        let k_true = p.gyro.bias_gm_std * (2.0 / p.gyro.bias_gm_tau_s).sqrt();
        for x in r.axes.iter().filter(|x| x.axis.starts_with("gyro")) {
            let BiasModelChoice::RandomWalk { density, .. } = x.bias_model else {
                panic!("{}: {:?}", x.axis, x.bias_model);
            };
            // the longest reliable τ (≥ 8 independent clusters), where the limit is taken
            let tau_max = x.curve.iter().map(|c| c.0).filter(|tau| r.duration_s / tau >= 8.0).fold(0.0, f64::max);
            let k_limit = x.bias_instability_upper * FLICKER_FLOOR_FACTOR * (3.0 / tau_max).sqrt();
            eprintln!("{}: K {:.2e}, detection limit {:.2e}, true {:.2e}", x.axis, density, k_limit, k_true);
            assert!(density <= 0.7 * k_limit, "{}: K {density:.3e} at the detection limit {k_limit:.3e}", x.axis);
            assert!(
                density > 0.5 * k_true && density < 2.5 * k_true,
                "{}: K {density:.3e} vs the simulated bias's {k_true:.3e}",
                x.axis
            );
        }
        assert!(r.noise_block_toml(&base).contains("arw_deg_sqrt_h"));
        let (sg, sa) = r.to_svg();
        assert_eq!(sg.matches("<polyline").count(), 3);
        assert_eq!(sa.matches("<polyline").count(), 3);
    }

    #[test]
    fn day_at_10_hz_resolves_gyro_bias_instability() {
        let imu = static_log(24.0 * 3600.0, Some(10.0));
        let r = analyse(&imu, &AllanOptions::default()).unwrap();
        eprintln!("{}\n{}", r.to_table(), r.bias_model_text());
        let g = r.gyro();
        assert!(g.resolved);
        assert!(
            (g.bias_instability / (0.0015 * DEG_H) - 1.0).abs() < 0.10,
            "gyro B {} deg/h",
            g.bias_instability / DEG_H
        );
        // a day pins the accelerometers' 100 s correlation time down: Gauss-Markov, T within 30 %
        let (std, tau) = r.triad_bias_model(3);
        assert!(tau > 0.0 && (tau / 100.0 - 1.0).abs() < 0.3, "accel T {tau} s");
        assert!(std.iter().all(|s| (s / (1.211 * MICRO_G * 1.0755) - 1.0).abs() < 0.3), "accel σ {std:?}");
    }

    /// A synthetic static log at 20 Hz: gyros white + a Gauss-Markov bias of correlation time
    /// `gm_tau_s`, accelerometers white + a random-walk bias of density `rw_k` (gravity on z).
    fn synthetic_log(dur_s: f64, gm_tau_s: f64, gm_std: f64, rw_k: f64, seed: u64) -> Vec<ImuSample> {
        use rand::{Rng, SeedableRng};
        use rand_distr::StandardNormal;
        let mut rng = rand_chacha::ChaCha20Rng::seed_from_u64(seed);
        let mut n = || rng.sample::<f64, _>(StandardNormal);
        let dt = 0.05;
        let (arw, vrw) = (1e-6, 1e-4);
        let phi = (-dt / gm_tau_s).exp();
        let q = gm_std * (1.0 - phi * phi).sqrt();
        let mut bg = [0.0; 3];
        let mut ba = [0.0; 3];
        (1..=(dur_s / dt) as usize)
            .map(|k| {
                let mut s = ImuSample { t_s: k as f64 * dt, dtheta_rad: [0.0; 3], dvel_m_s: [0.0; 3] };
                for i in 0..3 {
                    bg[i] = phi * bg[i] + q * n();
                    ba[i] += rw_k * dt.sqrt() * n();
                    s.dtheta_rad[i] = bg[i] * dt + arw * dt.sqrt() * n();
                    s.dvel_m_s[i] = ba[i] * dt + vrw * dt.sqrt() * n();
                }
                s.dvel_m_s[2] -= 9.8 * dt;
                s
            })
            .collect()
    }

    #[test]
    fn the_fit_picks_gauss_markov_where_the_curve_resolves_it_and_a_random_walk_where_not() {
        // 3000 s: T = 20 s is well inside; the accelerometers' random walk rises to the end
        let (gm_std, rw_k) = (2e-5, 2e-6);
        let imu = synthetic_log(3000.0, 20.0, gm_std, rw_k, 7);
        let r = analyse(&imu, &AllanOptions::default()).unwrap();
        eprintln!("{}", r.bias_model_text());
        for x in &r.axes[..3] {
            match x.bias_model {
                BiasModelChoice::GaussMarkov { std, corr_time_s } => {
                    assert!((corr_time_s / 20.0 - 1.0).abs() < 0.5, "{}: T {corr_time_s}", x.axis);
                    assert!((std / gm_std - 1.0).abs() < 0.3, "{}: σ {std}", x.axis);
                }
                m => panic!("{}: {m:?} ({})", x.axis, x.bias_model_reason),
            }
        }
        for x in &r.axes[3..] {
            match x.bias_model {
                BiasModelChoice::RandomWalk { density, .. } => {
                    assert!((density / rw_k - 1.0).abs() < 0.5, "{}: K {density} vs {rw_k}", x.axis)
                }
                m => panic!("{}: {m:?} ({})", x.axis, x.bias_model_reason),
            }
        }
        // into the filter config: the gyro triad Gauss-Markov, the accelerometer one a random walk
        let base = egi_drive_io::load::spec_sheet_params("imu1000-spec", [0.0; 3]);
        let p = r.to_config(&base).to_params().unwrap();
        assert!(!p.imu_noise.is_random_walk(GYRO_BIAS) && p.imu_noise.corr_time_s[GYRO_BIAS] > 10.0);
        assert!(p.imu_noise.is_random_walk(ACCEL_BIAS));
        // the triad's q adds up to the axes' K², each axis with its prior σ
        let (mut q_sum, mut k2_sum) = (0.0, 0.0);
        for i in 0..3 {
            q_sum +=
                egi_kernels::ekf::imu_error_q(p.imu_noise.accel_bias_std_m_s2[i], p.imu_noise.corr_time_s[ACCEL_BIAS]);
            let BiasModelChoice::RandomWalk { density, prior_std } = r.axes[3 + i].bias_model else { unreachable!() };
            k2_sum += density * density;
            assert!((p.imu_noise.accel_bias_std_m_s2[i] / prior_std - 1.0).abs() < 1e-9);
        }
        assert!((q_sum / k2_sum - 1.0).abs() < 1e-9);
        let text = r.to_config(&base).to_toml_string().unwrap();
        assert!(text.contains("accel_bias_model = \"random-walk\"") && !text.contains("gyro_bias_model"), "{text}");
        // a correlation time at the record's scale is not resolved: 3000 s with T = 2000 s
        let imu = synthetic_log(3000.0, 2000.0, gm_std, rw_k, 8);
        let r = analyse(&imu, &AllanOptions::default()).unwrap();
        eprintln!("{}", r.bias_model_text());
        assert!(r.axes[..3].iter().all(|x| !x.bias_model.is_gauss_markov()), "{}", r.bias_model_text());
    }

    #[test]
    fn short_or_moving_logs_are_errors() {
        let imu = static_log(60.0, None);
        assert!(matches!(analyse(&imu, &AllanOptions::default()), Err(AllanError::TooShort { .. })));
        assert!(matches!(analyse(&imu[..100], &AllanOptions::default()), Err(AllanError::TooFewSamples { .. })));
        let mut spec = SimSpec::preset("default");
        spec.duration_override_s = Some(400.0);
        let d = simulate(&spec).unwrap();
        let e = analyse(&d.imu, &AllanOptions::default()).unwrap_err();
        assert!(matches!(e, AllanError::NotStatic { .. }), "{e}");
    }
}
