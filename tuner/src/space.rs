//! The search space: which `FilterParams` a sweep varies, in which user units, over which
//! range and on which scale. Strategies work in the normalised cube [0,1]^d of the free
//! parameters (log-scaled where `scale = "log"`); this module maps points of that cube to user
//! values, and user values onto a base `FilterParams`.
//!
//! A search-space file is TOML with one table per parameter:
//!
//! ```toml
//! [arw_deg_sqrt_h]
//! min = 0.01
//! max = 1.0
//! scale = "log"      # or "linear" (the default)
//! levels = 5         # grid strategy only (optional)
//!
//! [lever_arm_x_m]
//! value = 0.12       # fixed
//! ```

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;
use std::str::FromStr;

use egi_config::units::{from_si, to_si};
use egi_kernels::params::{DEG, HOUR_S, MGAL, PPM};
use egi_kernels::{FilterParams, SolutionType};
use serde::{Deserialize, Serialize};

use crate::error::{line_col, toml_error, TunerError};

/// A tunable parameter. The name carries the user unit of its value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ParamId {
    ArwDegSqrtH,
    VrwMSSqrtH,
    GyroBiasStdDegH,
    AccelBiasStdMgal,
    GyroBiasCorrTimeH,
    AccelBiasCorrTimeH,
    GyroScaleStdPpm,
    AccelScaleStdPpm,
    /// Multiplier on the reported GNSS σ for every solution type at once.
    GnssStdScale,
    GnssStdScaleRtkFixed,
    GnssStdScaleRtkFloat,
    GnssStdScaleDgnss,
    GnssStdScaleSingle,
    NhcStdMS,
    ZuptStdMS,
    GnssGateChi2,
    ImuTimeOffsetMs,
    LeverArmXM,
    LeverArmYM,
    LeverArmZM,
    /// IMU mounting in the vehicle (`vehicle_from_body` pitch and yaw, deg): what NHC needs and
    /// a real installation rarely states to a tenth of a degree.
    MountPitchDeg,
    MountYawDeg,
    /// The static detector's limit on the filter's own speed beyond 3σ (m/s): how sure of a
    /// stop the filter must be before ZUPT/ZIHR.
    StaticFilterSpeedMaxMS,
    /// The GNSS judgment's full-weight bound on a fix's NIS (`gnss_robust_k0_chi2`; 0 turns
    /// the judgment off). Its exclusion bound k1 stays the base's, raised to 2 k0 where a
    /// candidate's k0 would reach it.
    GnssRobustK0Chi2,
    /// The judgment's fault track: the χ² (2 DoF) of a step in the fixes that starts one
    /// (`gnss_fault_step_chi2`; 0 turns it off) and the drift from its track that ends it (m).
    GnssFaultStepChi2,
    GnssFaultDriftM,
    /// Over how many fixes the fixes' own noise is learned (`gnss_std_learn_fixes`; 0 = off).
    GnssStdLearnFixes,
    /// The fixes' Gauss-Markov error: its σ as a multiple of the fix's horizontal σ
    /// (`gnss_multipath_std_scale`) and its correlation time (`gnss_multipath_tau_s`, s);
    /// either 0 turns the model off.
    GnssMultipathStdScale,
    GnssMultipathTauS,
}

/// What kind of bound a parameter's physics puts on it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Domain {
    /// σ, scale, χ² gate: ≥ 0.
    NonNegative,
    /// Correlation times and R multipliers: > 0.
    Positive,
    /// Offsets and lever arms: any finite value.
    Any,
}

impl ParamId {
    pub const ALL: [ParamId; 29] = [
        ParamId::ArwDegSqrtH,
        ParamId::VrwMSSqrtH,
        ParamId::GyroBiasStdDegH,
        ParamId::AccelBiasStdMgal,
        ParamId::GyroBiasCorrTimeH,
        ParamId::AccelBiasCorrTimeH,
        ParamId::GyroScaleStdPpm,
        ParamId::AccelScaleStdPpm,
        ParamId::GnssStdScale,
        ParamId::GnssStdScaleRtkFixed,
        ParamId::GnssStdScaleRtkFloat,
        ParamId::GnssStdScaleDgnss,
        ParamId::GnssStdScaleSingle,
        ParamId::NhcStdMS,
        ParamId::ZuptStdMS,
        ParamId::GnssGateChi2,
        ParamId::ImuTimeOffsetMs,
        ParamId::LeverArmXM,
        ParamId::LeverArmYM,
        ParamId::LeverArmZM,
        ParamId::MountPitchDeg,
        ParamId::MountYawDeg,
        ParamId::StaticFilterSpeedMaxMS,
        ParamId::GnssRobustK0Chi2,
        ParamId::GnssFaultStepChi2,
        ParamId::GnssFaultDriftM,
        ParamId::GnssStdLearnFixes,
        ParamId::GnssMultipathStdScale,
        ParamId::GnssMultipathTauS,
    ];

    /// The name used in files and leaderboard columns (unit included).
    pub fn name(self) -> &'static str {
        match self {
            ParamId::ArwDegSqrtH => "arw_deg_sqrt_h",
            ParamId::VrwMSSqrtH => "vrw_m_s_sqrt_h",
            ParamId::GyroBiasStdDegH => "gyro_bias_std_deg_h",
            ParamId::AccelBiasStdMgal => "accel_bias_std_mgal",
            ParamId::GyroBiasCorrTimeH => "gyro_bias_corr_time_h",
            ParamId::AccelBiasCorrTimeH => "accel_bias_corr_time_h",
            ParamId::GyroScaleStdPpm => "gyro_scale_std_ppm",
            ParamId::AccelScaleStdPpm => "accel_scale_std_ppm",
            ParamId::GnssStdScale => "gnss_std_scale",
            ParamId::GnssStdScaleRtkFixed => "gnss_std_scale_rtk_fixed",
            ParamId::GnssStdScaleRtkFloat => "gnss_std_scale_rtk_float",
            ParamId::GnssStdScaleDgnss => "gnss_std_scale_dgnss",
            ParamId::GnssStdScaleSingle => "gnss_std_scale_single",
            ParamId::NhcStdMS => "nhc_std_m_s",
            ParamId::ZuptStdMS => "zupt_std_m_s",
            ParamId::GnssGateChi2 => "gnss_gate_chi2",
            ParamId::ImuTimeOffsetMs => "imu_time_offset_ms",
            ParamId::LeverArmXM => "lever_arm_x_m",
            ParamId::LeverArmYM => "lever_arm_y_m",
            ParamId::LeverArmZM => "lever_arm_z_m",
            ParamId::MountPitchDeg => "mount_pitch_deg",
            ParamId::MountYawDeg => "mount_yaw_deg",
            ParamId::StaticFilterSpeedMaxMS => "static_filter_speed_max_m_s",
            ParamId::GnssRobustK0Chi2 => "gnss_robust_k0_chi2",
            ParamId::GnssFaultStepChi2 => "gnss_fault_step_chi2",
            ParamId::GnssFaultDriftM => "gnss_fault_drift_m",
            ParamId::GnssStdLearnFixes => "gnss_std_learn_fixes",
            ParamId::GnssMultipathStdScale => "gnss_multipath_std_scale",
            ParamId::GnssMultipathTauS => "gnss_multipath_tau_s",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().copied().find(|p| p.name() == name)
    }

    /// Factor k with SI value = user value · k.
    pub fn si_per_user(self) -> f64 {
        match self {
            ParamId::ArwDegSqrtH => DEG / 60.0,
            ParamId::VrwMSSqrtH => 1.0 / 60.0,
            ParamId::GyroBiasStdDegH => DEG / HOUR_S,
            ParamId::AccelBiasStdMgal => MGAL,
            ParamId::GyroBiasCorrTimeH | ParamId::AccelBiasCorrTimeH => HOUR_S,
            ParamId::GyroScaleStdPpm | ParamId::AccelScaleStdPpm => PPM,
            ParamId::ImuTimeOffsetMs => 1e-3,
            ParamId::MountPitchDeg | ParamId::MountYawDeg => DEG,
            _ => 1.0,
        }
    }

    fn domain(self) -> Domain {
        match self {
            ParamId::GyroBiasCorrTimeH
            | ParamId::AccelBiasCorrTimeH
            | ParamId::GnssStdScale
            | ParamId::GnssStdScaleRtkFixed
            | ParamId::GnssStdScaleRtkFloat
            | ParamId::GnssStdScaleDgnss
            | ParamId::GnssStdScaleSingle
            | ParamId::GnssFaultDriftM => Domain::Positive,
            ParamId::ImuTimeOffsetMs
            | ParamId::LeverArmXM
            | ParamId::LeverArmYM
            | ParamId::LeverArmZM
            | ParamId::MountPitchDeg
            | ParamId::MountYawDeg => Domain::Any,
            _ => Domain::NonNegative,
        }
    }

    /// Write the user value `v` into `p`. Per-axis parameters set all three axes; the
    /// all-type GNSS scale sets every solution type.
    pub fn set(self, p: &mut FilterParams, v: f64) {
        let si = to_si(v, self.si_per_user());
        let n = &mut p.imu_noise;
        let u = &mut p.updates;
        match self {
            ParamId::ArwDegSqrtH => n.arw_rad_sqrt_s = [si; 3],
            ParamId::VrwMSSqrtH => n.vrw_m_s_sqrt_s = [si; 3],
            ParamId::GyroBiasStdDegH => n.gyro_bias_std_rad_s = [si; 3],
            ParamId::AccelBiasStdMgal => n.accel_bias_std_m_s2 = [si; 3],
            // a random-walk bias (encoded τ < 0) stays one: the value sets |τ| (q = 2σ²/|τ|)
            ParamId::GyroBiasCorrTimeH => n.corr_time_s[0] = si.copysign(n.corr_time_s[0]),
            ParamId::AccelBiasCorrTimeH => n.corr_time_s[1] = si.copysign(n.corr_time_s[1]),
            ParamId::GyroScaleStdPpm => n.gyro_scale_std = [si; 3],
            ParamId::AccelScaleStdPpm => n.accel_scale_std = [si; 3],
            ParamId::GnssStdScale => u.gnss_std_scale = [si; SolutionType::COUNT],
            ParamId::GnssStdScaleRtkFixed => u.gnss_std_scale[SolutionType::RtkFixed.index()] = si,
            ParamId::GnssStdScaleRtkFloat => u.gnss_std_scale[SolutionType::RtkFloat.index()] = si,
            ParamId::GnssStdScaleDgnss => u.gnss_std_scale[SolutionType::Dgnss.index()] = si,
            ParamId::GnssStdScaleSingle => u.gnss_std_scale[SolutionType::Single.index()] = si,
            ParamId::NhcStdMS => u.nhc_std_m_s = si,
            ParamId::ZuptStdMS => u.zupt_std_m_s = si,
            ParamId::GnssGateChi2 => u.gnss_gate_chi2 = si,
            ParamId::ImuTimeOffsetMs => p.imu_time_offset_s = si,
            ParamId::LeverArmXM => p.lever_arm_body_m[0] = si,
            ParamId::LeverArmYM => p.lever_arm_body_m[1] = si,
            ParamId::LeverArmZM => p.lever_arm_body_m[2] = si,
            ParamId::MountPitchDeg => p.vehicle_from_body_rpy_rad[1] = si,
            ParamId::MountYawDeg => p.vehicle_from_body_rpy_rad[2] = si,
            ParamId::StaticFilterSpeedMaxMS => p.static_detect.filter_speed_max_m_s = si,
            ParamId::GnssRobustK0Chi2 => {
                u.gnss_robust_k0_chi2 = si;
                if si > 0.0 && u.gnss_robust_k1_chi2 <= si {
                    u.gnss_robust_k1_chi2 = 2.0 * si;
                }
            }
            ParamId::GnssFaultStepChi2 => u.gnss_fault_step_chi2 = si,
            ParamId::GnssFaultDriftM => u.gnss_fault_drift_m = si,
            ParamId::GnssStdLearnFixes => u.gnss_std_learn_fixes = si,
            ParamId::GnssMultipathStdScale => u.gnss_multipath_std_scale = si,
            ParamId::GnssMultipathTauS => u.gnss_multipath_tau_s = si,
        }
    }

    /// Read the user value from `p` (the inverse of `set`). Per-axis parameters read the x
    /// axis, the all-type GNSS scale reads RTK-fixed; `is_uniform` says whether that is exact.
    pub fn get(self, p: &FilterParams) -> f64 {
        let n = &p.imu_noise;
        let u = &p.updates;
        let si = match self {
            ParamId::ArwDegSqrtH => n.arw_rad_sqrt_s[0],
            ParamId::VrwMSSqrtH => n.vrw_m_s_sqrt_s[0],
            ParamId::GyroBiasStdDegH => n.gyro_bias_std_rad_s[0],
            ParamId::AccelBiasStdMgal => n.accel_bias_std_m_s2[0],
            ParamId::GyroBiasCorrTimeH => n.corr_time_s[0].abs(),
            ParamId::AccelBiasCorrTimeH => n.corr_time_s[1].abs(),
            ParamId::GyroScaleStdPpm => n.gyro_scale_std[0],
            ParamId::AccelScaleStdPpm => n.accel_scale_std[0],
            ParamId::GnssStdScale | ParamId::GnssStdScaleRtkFixed => u.gnss_std_scale[SolutionType::RtkFixed.index()],
            ParamId::GnssStdScaleRtkFloat => u.gnss_std_scale[SolutionType::RtkFloat.index()],
            ParamId::GnssStdScaleDgnss => u.gnss_std_scale[SolutionType::Dgnss.index()],
            ParamId::GnssStdScaleSingle => u.gnss_std_scale[SolutionType::Single.index()],
            ParamId::NhcStdMS => u.nhc_std_m_s,
            ParamId::ZuptStdMS => u.zupt_std_m_s,
            ParamId::GnssGateChi2 => u.gnss_gate_chi2,
            ParamId::ImuTimeOffsetMs => p.imu_time_offset_s,
            ParamId::LeverArmXM => p.lever_arm_body_m[0],
            ParamId::LeverArmYM => p.lever_arm_body_m[1],
            ParamId::LeverArmZM => p.lever_arm_body_m[2],
            ParamId::MountPitchDeg => p.vehicle_from_body_rpy_rad[1],
            ParamId::MountYawDeg => p.vehicle_from_body_rpy_rad[2],
            ParamId::StaticFilterSpeedMaxMS => p.static_detect.filter_speed_max_m_s,
            ParamId::GnssRobustK0Chi2 => p.updates.gnss_robust_k0_chi2,
            ParamId::GnssFaultStepChi2 => u.gnss_fault_step_chi2,
            ParamId::GnssFaultDriftM => u.gnss_fault_drift_m,
            ParamId::GnssStdLearnFixes => u.gnss_std_learn_fixes,
            ParamId::GnssMultipathStdScale => u.gnss_multipath_std_scale,
            ParamId::GnssMultipathTauS => u.gnss_multipath_tau_s,
        };
        from_si(si, self.si_per_user())
    }

    /// Whether every field this parameter sets holds the same value in `p` (so that
    /// `set(get(p))` leaves `p` unchanged).
    pub fn is_uniform(self, p: &FilterParams) -> bool {
        let all_eq = |a: &[f64]| a.iter().all(|&x| x == a[0]);
        let n = &p.imu_noise;
        match self {
            ParamId::ArwDegSqrtH => all_eq(&n.arw_rad_sqrt_s),
            ParamId::VrwMSSqrtH => all_eq(&n.vrw_m_s_sqrt_s),
            ParamId::GyroBiasStdDegH => all_eq(&n.gyro_bias_std_rad_s),
            ParamId::AccelBiasStdMgal => all_eq(&n.accel_bias_std_m_s2),
            ParamId::GyroScaleStdPpm => all_eq(&n.gyro_scale_std),
            ParamId::AccelScaleStdPpm => all_eq(&n.accel_scale_std),
            ParamId::GnssStdScale => all_eq(&p.updates.gnss_std_scale),
            _ => true,
        }
    }

    fn check_value(self, v: f64) -> Result<(), String> {
        if !v.is_finite() {
            return Err(format!("value {v} is not finite"));
        }
        match self.domain() {
            Domain::NonNegative if v < 0.0 => Err(format!("must be ≥ 0, got {v}")),
            Domain::Positive if v <= 0.0 => Err(format!("must be > 0, got {v}")),
            _ => Ok(()),
        }
    }
}

impl fmt::Display for ParamId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ParamId {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        ParamId::from_name(s).ok_or_else(|| {
            let names: Vec<&str> = ParamId::ALL.iter().map(|p| p.name()).collect();
            format!("unknown parameter `{s}` (known: {})", names.join(", "))
        })
    }
}

impl Serialize for ParamId {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for ParamId {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    #[default]
    Linear,
    Log,
}

/// The range of one parameter.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum Range {
    Fixed { value: f64 },
    Free { min: f64, max: f64, scale: Scale },
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParamSpec {
    pub id: ParamId,
    pub range: Range,
    /// Grid levels for this parameter (overrides the strategy's default).
    pub levels: Option<usize>,
}

impl ParamSpec {
    pub fn free(id: ParamId, min: f64, max: f64, scale: Scale) -> Self {
        ParamSpec { id, range: Range::Free { min, max, scale }, levels: None }
    }
    pub fn fixed(id: ParamId, value: f64) -> Self {
        ParamSpec { id, range: Range::Fixed { value }, levels: None }
    }
    pub fn is_free(&self) -> bool {
        matches!(self.range, Range::Free { .. })
    }

    /// User value at normalised coordinate `u` ∈ [0,1] (ignored for a fixed parameter).
    pub fn decode(&self, u: f64) -> f64 {
        match self.range {
            Range::Fixed { value } => value,
            Range::Free { min, max, scale } => {
                let u = u.clamp(0.0, 1.0);
                if u == 0.0 {
                    return min;
                }
                if u == 1.0 {
                    return max;
                }
                match scale {
                    Scale::Linear => min + u * (max - min),
                    Scale::Log => (min.ln() + u * (max.ln() - min.ln())).exp(),
                }
            }
        }
    }

    /// Normalised coordinate of user value `v` (not clamped: outside [0,1] when `v` is out of
    /// range; `None` for a fixed parameter, and for v ≤ 0 on a log scale).
    pub fn encode(&self, v: f64) -> Option<f64> {
        match self.range {
            Range::Fixed { .. } => None,
            Range::Free { min, max, scale } => match scale {
                Scale::Linear => Some((v - min) / (max - min)),
                Scale::Log if v > 0.0 => Some((v.ln() - min.ln()) / (max.ln() - min.ln())),
                Scale::Log => None,
            },
        }
    }

    fn validate(&self) -> Result<(), String> {
        match self.range {
            Range::Fixed { value } => self.id.check_value(value),
            Range::Free { min, max, scale } => {
                self.id.check_value(min).map_err(|e| format!("min: {e}"))?;
                self.id.check_value(max).map_err(|e| format!("max: {e}"))?;
                if min >= max {
                    return Err(format!("min ({min}) must be < max ({max}); use `value = x` to fix it"));
                }
                if scale == Scale::Log && min <= 0.0 {
                    return Err(format!("a log scale needs min > 0, got {min}"));
                }
                if let Some(l) = self.levels {
                    if l == 0 {
                        return Err("levels must be ≥ 1".into());
                    }
                }
                Ok(())
            }
        }
    }
}

/// The parameters a sweep varies or pins, in canonical (`ParamId::ALL`) order. Parameters not
/// listed keep the base `FilterParams`' values.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SearchSpace {
    params: Vec<ParamSpec>,
}

/// One table of a search-space file, before validation.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawParam {
    min: Option<f64>,
    max: Option<f64>,
    scale: Option<Scale>,
    value: Option<f64>,
    levels: Option<usize>,
}

const STRING_ORIGIN: &str = "<search space>";

impl SearchSpace {
    /// Build from specs in any order; errors name the parameter.
    pub fn new(mut params: Vec<ParamSpec>) -> Result<Self, TunerError> {
        params.sort_by_key(|p| p.id);
        for w in params.windows(2) {
            if w[0].id == w[1].id {
                return Err(field_err(w[0].id, "listed twice"));
            }
        }
        for p in &params {
            p.validate().map_err(|m| field_err(p.id, &m))?;
        }
        Ok(SearchSpace { params })
    }

    /// Parse a search-space file's text. Errors give `<search space>:line:column`.
    pub fn from_toml_str(text: &str) -> Result<Self, TunerError> {
        Self::from_toml_str_named(text, STRING_ORIGIN)
    }

    pub fn from_path(path: &Path) -> Result<Self, TunerError> {
        let text = std::fs::read_to_string(path).map_err(|e| TunerError::io(path, e))?;
        Self::from_toml_str_named(&text, &path.display().to_string())
    }

    /// Parse, naming `origin` (usually the file path) in errors.
    pub fn from_toml_str_named(text: &str, origin: &str) -> Result<Self, TunerError> {
        let raw: BTreeMap<toml::Spanned<String>, toml::Spanned<RawParam>> =
            toml::from_str(text).map_err(|e| toml_error(origin, text, &e))?;
        let at = |span: std::ops::Range<usize>, msg: String| {
            let (line, column) = line_col(text, span.start);
            TunerError::File { file: origin.to_string(), line, column, msg }
        };
        let mut params = Vec::new();
        let mut seen: BTreeMap<ParamId, ()> = BTreeMap::new();
        for (key, entry) in raw {
            let id: ParamId = key.get_ref().parse().map_err(|m| at(key.span(), m))?;
            let name = id.name();
            if seen.insert(id, ()).is_some() {
                return Err(at(key.span(), format!("`{name}` listed twice")));
            }
            let span = entry.span();
            let r = entry.into_inner();
            let range = match (r.value, r.min, r.max) {
                (Some(value), None, None) => {
                    if r.scale.is_some() || r.levels.is_some() {
                        return Err(at(span, format!("`{name}`: a fixed `value` takes no `scale` or `levels`")));
                    }
                    Range::Fixed { value }
                }
                (None, Some(min), Some(max)) => Range::Free { min, max, scale: r.scale.unwrap_or_default() },
                (Some(_), _, _) => {
                    return Err(at(span, format!("`{name}`: give either `value` or `min` and `max`, not both")))
                }
                (None, None, None) => return Err(at(span, format!("`{name}`: needs `min` and `max`, or `value`"))),
                (None, None, Some(_)) => return Err(at(span, format!("`{name}`: `min` is missing"))),
                (None, Some(_), None) => return Err(at(span, format!("`{name}`: `max` is missing"))),
            };
            let spec = ParamSpec { id, range, levels: r.levels };
            spec.validate().map_err(|m| at(span, format!("`{name}`: {m}")))?;
            params.push(spec);
        }
        if params.is_empty() {
            return Err(TunerError::File {
                file: origin.to_string(),
                line: 1,
                column: 1,
                msg: "the search space lists no parameter".into(),
            });
        }
        Self::new(params)
    }

    /// The space as a search-space file (parses back to an equal space).
    pub fn to_toml_string(&self) -> String {
        let mut s = String::new();
        for p in &self.params {
            s.push_str(&format!("[{}]\n", p.id.name()));
            match p.range {
                Range::Fixed { value } => s.push_str(&format!("value = {}\n", fmt_toml_f64(value))),
                Range::Free { min, max, scale } => {
                    s.push_str(&format!("min = {}\nmax = {}\n", fmt_toml_f64(min), fmt_toml_f64(max)));
                    let name = if scale == Scale::Log { "log" } else { "linear" };
                    s.push_str(&format!("scale = \"{name}\"\n"));
                }
            }
            if let Some(l) = p.levels {
                s.push_str(&format!("levels = {l}\n"));
            }
            s.push('\n');
        }
        s
    }

    /// The built-in space for the main job: ARW, VRW, gyro and accel bias σ (log, a decade
    /// either side of the base), one GNSS σ multiplier for all solution types (log, ×0.3 … ×10
    /// of the base) and the IMU time offset τ ∈ [−20, 20] ms; where the base models the
    /// fixes' Gauss-Markov error, its σ multiple and τ too (log, ÷3 … ×3 of the base: what
    /// suits a drive's receiver and surroundings is not known beforehand).
    pub fn default_for(base: &FilterParams) -> Self {
        let decade = |id: ParamId, fallback: f64| {
            let v = id.get(base);
            let v = if v.is_finite() && v > 0.0 { v } else { fallback };
            ParamSpec::free(id, v / 10.0, v * 10.0, Scale::Log)
        };
        let g = ParamId::GnssStdScale.get(base);
        let g = if g.is_finite() && g > 0.0 { g } else { 1.0 };
        let mut params = vec![
            decade(ParamId::ArwDegSqrtH, 0.003),
            decade(ParamId::VrwMSSqrtH, 0.03),
            decade(ParamId::GyroBiasStdDegH, 0.027),
            decade(ParamId::AccelBiasStdMgal, 15.0),
            ParamSpec::free(ParamId::GnssStdScale, g * 0.3, g * 10.0, Scale::Log),
            ParamSpec::free(ParamId::ImuTimeOffsetMs, -20.0, 20.0, Scale::Linear),
        ];
        let u = &base.updates;
        if u.gnss_multipath_std_scale > 0.0 && u.gnss_multipath_tau_s > 0.0 {
            for id in [ParamId::GnssMultipathStdScale, ParamId::GnssMultipathTauS] {
                let v = id.get(base);
                params.push(ParamSpec::free(id, v / 3.0, v * 3.0, Scale::Log));
            }
        }
        SearchSpace::new(params).expect("the built-in space is valid")
    }

    pub fn params(&self) -> &[ParamSpec] {
        &self.params
    }
    pub fn len(&self) -> usize {
        self.params.len()
    }
    pub fn is_empty(&self) -> bool {
        self.params.is_empty()
    }
    /// Indices (into `params()`) of the free parameters: the dimensions of the cube.
    pub fn free_indices(&self) -> Vec<usize> {
        (0..self.params.len()).filter(|&i| self.params[i].is_free()).collect()
    }
    pub fn dims(&self) -> usize {
        self.params.iter().filter(|p| p.is_free()).count()
    }
    pub fn index_of(&self, id: ParamId) -> Option<usize> {
        self.params.iter().position(|p| p.id == id)
    }
    pub fn get(&self, id: ParamId) -> Option<&ParamSpec> {
        self.params.iter().find(|p| p.id == id)
    }
    /// Column names, one per parameter, units in the names.
    pub fn names(&self) -> Vec<&'static str> {
        self.params.iter().map(|p| p.id.name()).collect()
    }

    /// User values of all parameters (fixed ones included) at normalised point `u` (one
    /// coordinate per free parameter).
    pub fn decode(&self, u: &[f64]) -> Vec<f64> {
        let mut k = 0;
        self.params
            .iter()
            .map(|p| {
                if p.is_free() {
                    k += 1;
                    p.decode(u[k - 1])
                } else {
                    p.decode(0.0)
                }
            })
            .collect()
    }

    /// Normalised point of user values (clamped to [0,1]; a non-positive value on a log
    /// scale maps to 0).
    pub fn encode(&self, values: &[f64]) -> Vec<f64> {
        self.params
            .iter()
            .zip(values)
            .filter(|(p, _)| p.is_free())
            .map(|(p, &v)| p.encode(v).unwrap_or(0.0).clamp(0.0, 1.0))
            .collect()
    }

    /// `base` with every parameter of the space set to `values` (user units, one per param).
    pub fn apply(&self, base: &FilterParams, values: &[f64]) -> FilterParams {
        assert_eq!(values.len(), self.params.len(), "one value per parameter of the space");
        let mut p = *base;
        for (spec, &v) in self.params.iter().zip(values) {
            spec.id.set(&mut p, v);
        }
        p
    }

    /// `base` at normalised point `u`.
    pub fn apply_normalised(&self, base: &FilterParams, u: &[f64]) -> FilterParams {
        self.apply(base, &self.decode(u))
    }

    /// The user values of the space's parameters in `p` (the inverse of `apply`).
    pub fn read(&self, p: &FilterParams) -> Vec<f64> {
        self.params.iter().map(|s| s.id.get(p)).collect()
    }

    /// Human-readable warnings about the space against a base: parameters whose update is
    /// switched off in the base (searching them changes nothing), base values outside the
    /// range, per-axis parameters whose base axes differ (the sweep makes them equal).
    pub fn warnings(&self, base: &FilterParams) -> Vec<String> {
        let mut w = Vec::new();
        for p in &self.params {
            let off = match p.id {
                ParamId::NhcStdMS => !base.updates.nhc_enabled,
                ParamId::ZuptStdMS => !base.updates.zupt_enabled,
                ParamId::StaticFilterSpeedMaxMS => !base.updates.zupt_enabled && !base.updates.zihr_enabled,
                // a χ² gate takes the judgment's place
                ParamId::GnssRobustK0Chi2 => base.updates.gnss_gate_chi2 > 0.0,
                // the fault track is part of the judgment
                ParamId::GnssFaultStepChi2 => !base.updates.gnss_judged(),
                ParamId::GnssFaultDriftM => !base.updates.gnss_judged() || base.updates.gnss_fault_step_chi2 <= 0.0,
                ParamId::MountPitchDeg | ParamId::MountYawDeg => !base.updates.nhc_enabled,
                // the model is on only where both are above 0
                ParamId::GnssMultipathStdScale => {
                    base.updates.gnss_multipath_tau_s <= 0.0 && self.get(ParamId::GnssMultipathTauS).is_none()
                }
                ParamId::GnssMultipathTauS => {
                    base.updates.gnss_multipath_std_scale <= 0.0 && self.get(ParamId::GnssMultipathStdScale).is_none()
                }
                _ => false,
            };
            if off && p.is_free() {
                w.push(format!("`{}` is searched but its update is disabled in the base config", p.id));
            }
            if !p.id.is_uniform(base) {
                w.push(format!("`{}`: the base's axes / solution types differ; the sweep sets them all equal", p.id));
            }
            if let Some(u) = p.encode(p.id.get(base)) {
                if !(0.0..=1.0).contains(&u) {
                    w.push(format!("`{}`: the base value {} lies outside the searched range", p.id, p.id.get(base)));
                }
            }
        }
        w
    }
}

fn field_err(id: ParamId, msg: &str) -> TunerError {
    TunerError::Field { origin: "search space".into(), field: id.name().into(), msg: msg.into() }
}

/// A float as TOML text that parses back to the same bits.
pub(crate) fn fmt_toml_f64(v: f64) -> String {
    if v.is_nan() {
        "nan".into()
    } else if v.is_infinite() {
        if v > 0.0 {
            "inf".into()
        } else {
            "-inf".into()
        }
    } else {
        let s = format!("{v:?}");
        if s.contains(['.', 'e', 'E']) {
            s
        } else {
            format!("{s}.0")
        }
    }
}
