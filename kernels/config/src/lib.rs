//! egi-config: the project's filter configuration file (`best.toml`, written by the tuner,
//! read by `egi run --config` and converted by `egi export`), with the unit conversions
//! between its user units and `FilterParams`' SI values ([`units`]). Schema version 1:
//!
//! ```toml
//! schema_version = 1
//! imu_time_offset_ms = 7.3
//! lever_arm_body_m = [0.1, 0.0, -0.8]
//! vehicle_from_body_rpy_deg = [0.0, 0.0, 0.0]
//!
//! [provenance]            # optional; written by the tuner
//! software = "egi-tuner 0.1.0"
//! objective = "rmse2d"
//! score = 0.231
//! ...
//! [[provenance.drives]]
//! role = "train"
//! name = "open-sky"
//! sha256 = "…"
//!
//! [imu_noise]             # per axis x, y, z (a single number means all three)
//! arw_deg_sqrt_h = [0.003, 0.003, 0.003]
//! ...
//! [updates]
//! [static_detect]
//! ```
//!
//! Every field is required (a missing one is an error naming it, not a silent default), and
//! `FilterParams → file → FilterParams` is exact (bit for bit) for values that came from user
//! units, as every tuner candidate does.
//!
//! Errors ([`ConfigError`]) name the file with line and column (syntax, unknown or missing
//! field) or the field (bad value).

use std::path::Path;

use egi_kernels::params::{DEG, HOUR_S, MGAL, PPM};
use egi_kernels::{FilterParams, ImuNoise, SolutionType, StaticDetect, UpdateParams};
use serde::{Deserialize, Serialize};

pub mod error;
mod scoring;
pub mod units;

pub use error::ConfigError;
pub use scoring::Scoring;

use crate::error::toml_error;
use crate::units::{from_si, to_si};

pub const SCHEMA_VERSION: u32 = 1;

/// A value per axis; a single number in the file means the same on all three.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Axes {
    Each([f64; 3]),
    All(f64),
}

impl Axes {
    pub fn get(self) -> [f64; 3] {
        match self {
            Axes::Each(a) => a,
            Axes::All(v) => [v; 3],
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilterConfigFile {
    pub schema_version: u32,
    /// IMU time offset τ, ms (positive: the samples are stamped τ late).
    pub imu_time_offset_ms: f64,
    /// GNSS antenna in the body frame (forward-right-down), m.
    pub lever_arm_body_m: [f64; 3],
    /// Vehicle-from-body mounting angles, deg.
    pub vehicle_from_body_rpy_deg: [f64; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<Provenance>,
    pub imu_noise: ImuNoiseFile,
    pub updates: UpdatesFile,
    pub static_detect: StaticDetectFile,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// Software that wrote the file (name and version).
    pub software: String,
    /// Seconds since the Unix epoch.
    pub created_unix_s: u64,
    pub objective: String,
    /// Objective value on the train drives (mean over drives).
    pub score: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub validation_score: Option<f64>,
    /// The base config's score on the train drives, for comparison.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base_score: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base_validation_score: Option<f64>,
    /// The standard error of `score` from the spread over the scored windows (the outage
    /// objectives), same unit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub score_se: Option<f64>,
    /// The objective on the held-out outage phases of the train drives (`score` is on the
    /// fitting phases), and the base config's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub holdout_score: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base_holdout_score: Option<f64>,
    /// How this config was picked among the candidates (the rule, in words).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub selection: Option<String>,
    pub strategy: String,
    pub seed: u64,
    /// Candidates evaluated in the whole sweep.
    pub candidates: u64,
    /// Leaderboard id of this config.
    pub candidate_id: u64,
    pub backend: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference_backend: Option<String>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub drives: Vec<DriveProvenance>,
    /// Which solution `score` and `base_score` are of (`forward` when absent).
    #[serde(default)]
    pub scored_on: Scoring,
    /// On a recorded drive with τ tuned: the tuner's IMU time offset beside the GNSS-referenced
    /// estimate (`egi sync --reference gnss`) of the first train drive.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub imu_time_offset_check: Option<TauCheckFile>,
}

/// The tuner's τ and the GNSS-referenced one, with their one-σ uncertainties, ms.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TauCheckFile {
    pub tuner_ms: f64,
    pub tuner_std_ms: f64,
    pub gnss_sync_ms: f64,
    pub gnss_sync_std_ms: f64,
    /// |tuner − sync| within 2 combined σ.
    pub agree: bool,
    /// Which of the two `imu_time_offset_ms` holds: "tuner".
    pub held: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveProvenance {
    /// "train" or "validation".
    pub role: String,
    pub name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sha256: Option<String>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuNoiseFile {
    pub arw_deg_sqrt_h: Axes,
    pub vrw_m_s_sqrt_h: Axes,
    pub gyro_bias_std_deg_h: Axes,
    pub accel_bias_std_mgal: Axes,
    pub gyro_scale_std_ppm: Axes,
    pub accel_scale_std_ppm: Axes,
    /// For a Gauss-Markov bias its correlation time; for a random-walk bias
    /// (`gyro_bias_model = "random-walk"`) the time T of its density q = 2σ²/T, i.e. K = σ·√(2/T).
    pub gyro_bias_corr_time_h: f64,
    pub accel_bias_corr_time_h: f64,
    pub gyro_scale_corr_time_h: f64,
    pub accel_scale_corr_time_h: f64,
    /// "gauss-markov" (the default, and what files without the key mean) or "random-walk".
    #[serde(default, skip_serializing_if = "BiasModelFile::is_gauss_markov")]
    pub gyro_bias_model: BiasModelFile,
    #[serde(default, skip_serializing_if = "BiasModelFile::is_gauss_markov")]
    pub accel_bias_model: BiasModelFile,
}

/// How a bias evolves: a first-order Gauss-Markov process (decays with its correlation time,
/// variance levels off at σ²) or a random walk (no decay, variance grows by q·dt without
/// bound; `ImuNoise::corr_time_s` < 0 in `FilterParams`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BiasModelFile {
    #[default]
    GaussMarkov,
    RandomWalk,
}

impl BiasModelFile {
    pub fn is_gauss_markov(&self) -> bool {
        *self == BiasModelFile::GaussMarkov
    }
    fn of(corr_time_s: f64) -> Self {
        if corr_time_s < 0.0 {
            BiasModelFile::RandomWalk
        } else {
            BiasModelFile::GaussMarkov
        }
    }
    /// The signed `corr_time_s` of FilterParams for a positive time `t_s`.
    fn signed(self, t_s: f64) -> f64 {
        match self {
            BiasModelFile::GaussMarkov => t_s,
            BiasModelFile::RandomWalk => -t_s,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UpdatesFile {
    pub gnss_std_scale_rtk_fixed: f64,
    pub gnss_std_scale_rtk_float: f64,
    pub gnss_std_scale_dgnss: f64,
    pub gnss_std_scale_single: f64,
    pub gnss_std_floor_m: f64,
    /// 0 = gate off.
    pub gnss_gate_chi2: f64,
    pub gnss_gate_inflate: bool,
    /// The GNSS judgment (IGG-III on each fix's NIS): full weight up to this χ² value (0 =
    /// off), down-weighted up to `gnss_robust_k1_chi2`, excluded beyond it; the way back after
    /// `gnss_robust_way_back_n` consecutive exclusions (0 = never). A χ² gate
    /// (`gnss_gate_chi2` > 0) takes its place. Absent in files written before it existed: the
    /// defaults.
    #[serde(default = "egi_kernels::params::default_gnss_robust_k0_chi2")]
    pub gnss_robust_k0_chi2: f64,
    #[serde(default = "egi_kernels::params::default_gnss_robust_k1_chi2")]
    pub gnss_robust_k1_chi2: f64,
    #[serde(default = "egi_kernels::params::default_gnss_robust_way_back_n")]
    pub gnss_robust_way_back_n: u32,
    /// The way back's pull bounded also where the filter's own variance dominates S.
    #[serde(default)]
    pub gnss_robust_way_back_bounded: bool,
    /// The judgment's fault track (a wrong RTK fix: a step in the fixes that the INS did not
    /// make): the step's χ² (2 DoF, 0 = off), the drift from the track's start that ends it
    /// (m) and its longest duration (s). Absent in files written before it existed: the
    /// defaults.
    #[serde(default = "egi_kernels::params::default_gnss_fault_step_chi2")]
    pub gnss_fault_step_chi2: f64,
    #[serde(default = "egi_kernels::params::default_gnss_fault_drift_m")]
    pub gnss_fault_drift_m: f64,
    #[serde(default = "egi_kernels::params::default_gnss_fault_max_s")]
    pub gnss_fault_max_s: f64,
    /// The fixes' own noise (variance scale and lag-1 correlation per solution type), learned
    /// over this many fixes; 0 = off (R as the receiver reports it, times the scales above).
    #[serde(default = "egi_kernels::params::default_gnss_std_learn_fixes")]
    pub gnss_std_learn_fixes: f64,
    /// The fixes' own slowly varying error as a Gauss-Markov state: σ as a multiple of the
    /// fix's horizontal σ, and τ (s); 0 = off.
    #[serde(default = "egi_kernels::params::default_gnss_multipath_std_scale")]
    pub gnss_multipath_std_scale: f64,
    #[serde(default = "egi_kernels::params::default_gnss_multipath_tau_s")]
    pub gnss_multipath_tau_s: f64,
    pub nhc_enabled: bool,
    pub nhc_std_m_s: f64,
    pub nhc_rate_hz: f64,
    pub nhc_min_speed_m_s: f64,
    pub zupt_enabled: bool,
    pub zupt_std_m_s: f64,
    pub zihr_enabled: bool,
    pub zihr_std_deg: f64,
    pub static_update_interval_s: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StaticDetectFile {
    pub window_s: f64,
    pub accel_std_max_m_s2: f64,
    pub gyro_mean_max_deg_s: f64,
    pub gnss_speed_max_m_s: f64,
    /// The filter's own speed beyond 3σ above which no stop is declared, m/s (0 = off;
    /// absent in files written before it existed: the default).
    #[serde(default = "egi_kernels::params::default_filter_speed_max_m_s")]
    pub filter_speed_max_m_s: f64,
    /// The window's mean horizontal specific force above which no stop is declared, m/s² (0 =
    /// off; absent in files written before it existed: the default).
    #[serde(default = "egi_kernels::params::default_accel_horizontal_max_m_s2")]
    pub accel_horizontal_max_m_s2: f64,
}

fn ax_from(a: [f64; 3], k: f64) -> Axes {
    Axes::Each(a.map(|v| from_si(v, k)))
}
fn ax_to(a: Axes, k: f64) -> [f64; 3] {
    a.get().map(|v| to_si(v, k))
}

const GYRO_BIAS_K: f64 = DEG / HOUR_S;
const ARW_K: f64 = DEG / 60.0;
const VRW_K: f64 = 1.0 / 60.0;
const MS_K: f64 = 1e-3;

impl FilterConfigFile {
    /// The file form of `p` (values in user units), with optional provenance.
    pub fn from_params(p: &FilterParams, provenance: Option<Provenance>) -> Self {
        let n = &p.imu_noise;
        let u = &p.updates;
        let s = &p.static_detect;
        let gs = |t: SolutionType| u.gnss_std_scale[t.index()];
        FilterConfigFile {
            schema_version: SCHEMA_VERSION,
            imu_time_offset_ms: from_si(p.imu_time_offset_s, MS_K),
            lever_arm_body_m: p.lever_arm_body_m,
            vehicle_from_body_rpy_deg: p.vehicle_from_body_rpy_rad.map(|v| from_si(v, DEG)),
            provenance,
            imu_noise: ImuNoiseFile {
                arw_deg_sqrt_h: ax_from(n.arw_rad_sqrt_s, ARW_K),
                vrw_m_s_sqrt_h: ax_from(n.vrw_m_s_sqrt_s, VRW_K),
                gyro_bias_std_deg_h: ax_from(n.gyro_bias_std_rad_s, GYRO_BIAS_K),
                accel_bias_std_mgal: ax_from(n.accel_bias_std_m_s2, MGAL),
                gyro_scale_std_ppm: ax_from(n.gyro_scale_std, PPM),
                accel_scale_std_ppm: ax_from(n.accel_scale_std, PPM),
                gyro_bias_corr_time_h: from_si(n.corr_time_s[0].abs(), HOUR_S),
                accel_bias_corr_time_h: from_si(n.corr_time_s[1].abs(), HOUR_S),
                gyro_scale_corr_time_h: from_si(n.corr_time_s[2], HOUR_S),
                accel_scale_corr_time_h: from_si(n.corr_time_s[3], HOUR_S),
                gyro_bias_model: BiasModelFile::of(n.corr_time_s[0]),
                accel_bias_model: BiasModelFile::of(n.corr_time_s[1]),
            },
            updates: UpdatesFile {
                gnss_std_scale_rtk_fixed: gs(SolutionType::RtkFixed),
                gnss_std_scale_rtk_float: gs(SolutionType::RtkFloat),
                gnss_std_scale_dgnss: gs(SolutionType::Dgnss),
                gnss_std_scale_single: gs(SolutionType::Single),
                gnss_std_floor_m: u.gnss_std_floor_m,
                gnss_gate_chi2: u.gnss_gate_chi2,
                gnss_gate_inflate: u.gnss_gate_inflate,
                gnss_robust_k0_chi2: u.gnss_robust_k0_chi2,
                gnss_robust_k1_chi2: u.gnss_robust_k1_chi2,
                gnss_robust_way_back_n: u.gnss_robust_way_back_n,
                gnss_robust_way_back_bounded: u.gnss_robust_way_back_bounded,
                gnss_fault_step_chi2: u.gnss_fault_step_chi2,
                gnss_fault_drift_m: u.gnss_fault_drift_m,
                gnss_fault_max_s: u.gnss_fault_max_s,
                gnss_std_learn_fixes: u.gnss_std_learn_fixes,
                gnss_multipath_std_scale: u.gnss_multipath_std_scale,
                gnss_multipath_tau_s: u.gnss_multipath_tau_s,
                nhc_enabled: u.nhc_enabled,
                nhc_std_m_s: u.nhc_std_m_s,
                nhc_rate_hz: u.nhc_rate_hz,
                nhc_min_speed_m_s: u.nhc_min_speed_m_s,
                zupt_enabled: u.zupt_enabled,
                zupt_std_m_s: u.zupt_std_m_s,
                zihr_enabled: u.zihr_enabled,
                zihr_std_deg: from_si(u.zihr_std_rad, DEG),
                static_update_interval_s: u.static_update_interval_s,
            },
            static_detect: StaticDetectFile {
                window_s: s.window_s,
                accel_std_max_m_s2: s.accel_std_max_m_s2,
                gyro_mean_max_deg_s: from_si(s.gyro_mean_max_rad_s, DEG),
                gnss_speed_max_m_s: s.gnss_speed_max_m_s,
                filter_speed_max_m_s: s.filter_speed_max_m_s,
                accel_horizontal_max_m_s2: s.accel_horizontal_max_m_s2,
            },
        }
    }

    /// The `FilterParams` of this file (checked first: errors name the field).
    pub fn to_params(&self) -> Result<FilterParams, ConfigError> {
        self.validate("filter config")?;
        let n = &self.imu_noise;
        let u = &self.updates;
        let s = &self.static_detect;
        let mut gnss_std_scale = [0.0; SolutionType::COUNT];
        gnss_std_scale[SolutionType::RtkFixed.index()] = u.gnss_std_scale_rtk_fixed;
        gnss_std_scale[SolutionType::RtkFloat.index()] = u.gnss_std_scale_rtk_float;
        gnss_std_scale[SolutionType::Dgnss.index()] = u.gnss_std_scale_dgnss;
        gnss_std_scale[SolutionType::Single.index()] = u.gnss_std_scale_single;
        Ok(FilterParams {
            imu_noise: ImuNoise {
                arw_rad_sqrt_s: ax_to(n.arw_deg_sqrt_h, ARW_K),
                vrw_m_s_sqrt_s: ax_to(n.vrw_m_s_sqrt_h, VRW_K),
                gyro_bias_std_rad_s: ax_to(n.gyro_bias_std_deg_h, GYRO_BIAS_K),
                accel_bias_std_m_s2: ax_to(n.accel_bias_std_mgal, MGAL),
                gyro_scale_std: ax_to(n.gyro_scale_std_ppm, PPM),
                accel_scale_std: ax_to(n.accel_scale_std_ppm, PPM),
                corr_time_s: [
                    n.gyro_bias_model.signed(to_si(n.gyro_bias_corr_time_h, HOUR_S)),
                    n.accel_bias_model.signed(to_si(n.accel_bias_corr_time_h, HOUR_S)),
                    to_si(n.gyro_scale_corr_time_h, HOUR_S),
                    to_si(n.accel_scale_corr_time_h, HOUR_S),
                ],
            },
            updates: UpdateParams {
                gnss_std_scale,
                gnss_std_floor_m: u.gnss_std_floor_m,
                gnss_gate_chi2: u.gnss_gate_chi2,
                gnss_gate_inflate: u.gnss_gate_inflate,
                gnss_robust_k0_chi2: u.gnss_robust_k0_chi2,
                gnss_robust_k1_chi2: u.gnss_robust_k1_chi2,
                gnss_robust_way_back_n: u.gnss_robust_way_back_n,
                gnss_robust_way_back_bounded: u.gnss_robust_way_back_bounded,
                gnss_fault_step_chi2: u.gnss_fault_step_chi2,
                gnss_fault_drift_m: u.gnss_fault_drift_m,
                gnss_fault_max_s: u.gnss_fault_max_s,
                gnss_std_learn_fixes: u.gnss_std_learn_fixes,
                gnss_multipath_std_scale: u.gnss_multipath_std_scale,
                gnss_multipath_tau_s: u.gnss_multipath_tau_s,
                nhc_enabled: u.nhc_enabled,
                nhc_std_m_s: u.nhc_std_m_s,
                nhc_rate_hz: u.nhc_rate_hz,
                nhc_min_speed_m_s: u.nhc_min_speed_m_s,
                zupt_enabled: u.zupt_enabled,
                zupt_std_m_s: u.zupt_std_m_s,
                zihr_enabled: u.zihr_enabled,
                zihr_std_rad: to_si(u.zihr_std_deg, DEG),
                static_update_interval_s: u.static_update_interval_s,
            },
            static_detect: StaticDetect {
                window_s: s.window_s,
                accel_std_max_m_s2: s.accel_std_max_m_s2,
                gyro_mean_max_rad_s: to_si(s.gyro_mean_max_deg_s, DEG),
                gnss_speed_max_m_s: s.gnss_speed_max_m_s,
                filter_speed_max_m_s: s.filter_speed_max_m_s,
                accel_horizontal_max_m_s2: s.accel_horizontal_max_m_s2,
            },
            lever_arm_body_m: self.lever_arm_body_m,
            vehicle_from_body_rpy_rad: self.vehicle_from_body_rpy_deg.map(|v| to_si(v, DEG)),
            imu_time_offset_s: to_si(self.imu_time_offset_ms, MS_K),
        })
    }

    /// Checks every value; the error names `origin` and the field (`imu_noise.arw_deg_sqrt_h`).
    pub fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        let err = |field: &str, msg: String| ConfigError::Field { origin: origin.into(), field: field.into(), msg };
        if self.schema_version != SCHEMA_VERSION {
            return Err(err(
                "schema_version",
                format!("this software reads schema {SCHEMA_VERSION}, the file has {}", self.schema_version),
            ));
        }
        let finite = |field: &str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(err(field, format!("{v} is not finite")))
            }
        };
        let nonneg = |field: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(err(field, format!("must be a finite value ≥ 0, got {v}")))
            }
        };
        let pos = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(err(field, format!("must be a finite value > 0, got {v}")))
            }
        };
        finite("imu_time_offset_ms", self.imu_time_offset_ms)?;
        for v in self.lever_arm_body_m {
            finite("lever_arm_body_m", v)?;
        }
        for v in self.vehicle_from_body_rpy_deg {
            finite("vehicle_from_body_rpy_deg", v)?;
        }
        let n = &self.imu_noise;
        for (f, a) in [
            ("imu_noise.arw_deg_sqrt_h", n.arw_deg_sqrt_h),
            ("imu_noise.vrw_m_s_sqrt_h", n.vrw_m_s_sqrt_h),
            ("imu_noise.gyro_bias_std_deg_h", n.gyro_bias_std_deg_h),
            ("imu_noise.accel_bias_std_mgal", n.accel_bias_std_mgal),
            ("imu_noise.gyro_scale_std_ppm", n.gyro_scale_std_ppm),
            ("imu_noise.accel_scale_std_ppm", n.accel_scale_std_ppm),
        ] {
            for v in a.get() {
                nonneg(f, v)?;
            }
        }
        pos("imu_noise.gyro_bias_corr_time_h", n.gyro_bias_corr_time_h)?;
        pos("imu_noise.accel_bias_corr_time_h", n.accel_bias_corr_time_h)?;
        pos("imu_noise.gyro_scale_corr_time_h", n.gyro_scale_corr_time_h)?;
        pos("imu_noise.accel_scale_corr_time_h", n.accel_scale_corr_time_h)?;
        let u = &self.updates;
        pos("updates.gnss_std_scale_rtk_fixed", u.gnss_std_scale_rtk_fixed)?;
        pos("updates.gnss_std_scale_rtk_float", u.gnss_std_scale_rtk_float)?;
        pos("updates.gnss_std_scale_dgnss", u.gnss_std_scale_dgnss)?;
        pos("updates.gnss_std_scale_single", u.gnss_std_scale_single)?;
        nonneg("updates.gnss_std_floor_m", u.gnss_std_floor_m)?;
        nonneg("updates.gnss_gate_chi2", u.gnss_gate_chi2)?;
        nonneg("updates.gnss_robust_k0_chi2", u.gnss_robust_k0_chi2)?;
        if u.gnss_robust_k0_chi2 > 0.0
            && !(u.gnss_robust_k1_chi2.is_finite() && u.gnss_robust_k1_chi2 > u.gnss_robust_k0_chi2)
        {
            return Err(err(
                "updates.gnss_robust_k1_chi2",
                format!(
                    "must be a finite value above updates.gnss_robust_k0_chi2 ({}), got {}",
                    u.gnss_robust_k0_chi2, u.gnss_robust_k1_chi2
                ),
            ));
        }
        nonneg("updates.gnss_fault_step_chi2", u.gnss_fault_step_chi2)?;
        nonneg("updates.gnss_std_learn_fixes", u.gnss_std_learn_fixes)?;
        if u.gnss_std_learn_fixes > 0.0 && u.gnss_std_learn_fixes < 1.0 {
            return Err(err(
                "updates.gnss_std_learn_fixes",
                format!("must be 0 (off) or at least 1 fix, got {}", u.gnss_std_learn_fixes),
            ));
        }
        nonneg("updates.gnss_multipath_std_scale", u.gnss_multipath_std_scale)?;
        nonneg("updates.gnss_multipath_tau_s", u.gnss_multipath_tau_s)?;
        if u.gnss_fault_step_chi2 > 0.0 {
            pos("updates.gnss_fault_drift_m", u.gnss_fault_drift_m)?;
            pos("updates.gnss_fault_max_s", u.gnss_fault_max_s)?;
        }
        pos("updates.nhc_std_m_s", u.nhc_std_m_s)?;
        pos("updates.nhc_rate_hz", u.nhc_rate_hz)?;
        nonneg("updates.nhc_min_speed_m_s", u.nhc_min_speed_m_s)?;
        pos("updates.zupt_std_m_s", u.zupt_std_m_s)?;
        pos("updates.zihr_std_deg", u.zihr_std_deg)?;
        pos("updates.static_update_interval_s", u.static_update_interval_s)?;
        let s = &self.static_detect;
        pos("static_detect.window_s", s.window_s)?;
        nonneg("static_detect.accel_std_max_m_s2", s.accel_std_max_m_s2)?;
        nonneg("static_detect.gyro_mean_max_deg_s", s.gyro_mean_max_deg_s)?;
        nonneg("static_detect.gnss_speed_max_m_s", s.gnss_speed_max_m_s)?;
        nonneg("static_detect.filter_speed_max_m_s", s.filter_speed_max_m_s)?;
        nonneg("static_detect.accel_horizontal_max_m_s2", s.accel_horizontal_max_m_s2)?;
        Ok(())
    }

    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        Self::from_toml_str_named(text, "<filter config>")
    }

    /// Parse and validate; errors name `origin` with the line (syntax, unknown or missing
    /// field) or the field (bad value).
    pub fn from_toml_str_named(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let f: FilterConfigFile = toml::from_str(text).map_err(|e| toml_error(origin, text, &e))?;
        f.validate(origin)?;
        Ok(f)
    }

    pub fn from_path(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::io(path, e))?;
        Self::from_toml_str_named(&text, &path.display().to_string())
    }

    pub fn to_toml_string(&self) -> Result<String, ConfigError> {
        toml::to_string(self).map_err(|e| ConfigError::Encode {
            path: "<filter config>".into(),
            what: "filter config".into(),
            msg: e.to_string(),
        })
    }

    pub fn write(&self, path: &Path) -> Result<(), ConfigError> {
        let mut text = toml::to_string(self).map_err(|e| ConfigError::Encode {
            path: path.into(),
            what: "filter config".into(),
            msg: e.to_string(),
        })?;
        if let Some(p) = &self.provenance {
            text.insert_str(0, &score_comment(p));
        }
        std::fs::write(path, text).map_err(|e| ConfigError::io(path, e))
    }
}

/// The comment a tuned config opens with: which solution its provenance's scores are of.
fn score_comment(p: &Provenance) -> String {
    match p.scored_on {
        Scoring::Forward => format!(
            "# Tuned by {}: provenance.score ({}) is of the forward (real-time) filter's solution.\n",
            p.software, p.objective
        ),
        Scoring::Smoothed => format!(
            "# Tuned by {} with --smoothed: provenance.score ({}) is of the smoothed solution\n\
             # (forward-backward, post-processing: `egi smooth --config`), not of the real-time filter's.\n",
            p.software, p.objective
        ),
    }
}
