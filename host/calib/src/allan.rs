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

use egi_config::FilterConfigFile;
use egi_datasets::presets::{FLICKER_FLOOR_FACTOR, MICRO_G};
use egi_datasets::sim::allan::{
    bias_instability, fit_white_gauss_markov, log_spaced_clusters, overlapping_adev, white_density, AllanPoint,
};
use egi_kernels::params::HOUR_S;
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
            rate_random_walk: rate_random_walk(&c, tau0),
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
        let (g, a) = (self.gyro(), self.accel());
        if g.resolved {
            for i in 0..3 {
                n.gyro_bias_std_rad_s[i] = self.axes[i].gm_std;
            }
            n.corr_time_s[0] = g.gm_corr_time_s;
        }
        if a.resolved {
            for i in 0..3 {
                n.accel_bias_std_m_s2[i] = self.axes[i + 3].gm_std;
            }
            n.corr_time_s[1] = a.gm_corr_time_s;
        }
        FilterConfigFile::from_params(&p, None)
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
        assert!(rel(back.imu_noise.accel_bias_std_m_s2[0], r.axes[3].gm_std) < 1e-9);
        assert!(r.noise_block_toml(&base).contains("arw_deg_sqrt_h"));
        let (sg, sa) = r.to_svg();
        assert_eq!(sg.matches("<polyline").count(), 3);
        assert_eq!(sa.matches("<polyline").count(), 3);
    }

    #[test]
    fn day_at_10_hz_resolves_gyro_bias_instability() {
        let imu = static_log(24.0 * 3600.0, Some(10.0));
        let r = analyse(&imu, &AllanOptions::default()).unwrap();
        eprintln!("{}", r.to_table());
        let g = r.gyro();
        assert!(g.resolved);
        assert!(
            (g.bias_instability / (0.0015 * DEG_H) - 1.0).abs() < 0.10,
            "gyro B {} deg/h",
            g.bias_instability / DEG_H
        );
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
