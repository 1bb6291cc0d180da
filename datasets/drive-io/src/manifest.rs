//! Drive manifests: a TOML file that composes one drive from separate recordings (an IMU log,
//! a GNSS solution, an optional reference), with the facts no file states (units, mounting,
//! clock, lever arm, noise). Paths are relative to the manifest. The keys are documented in
//! `docs/drive-format.md` ("Drive manifest"); every error names the manifest key that fixes it.
//!
//! Composition, in this order: read the IMU rows in the sensor's own frame and time base; map
//! its time to GPS time (RTKLIB time tags for a logger clock, the leap-second table for UNIX
//! time); subtract `imu.time_offset_ms`; rotate into the body frame (`body_from_imu`); turn
//! rates into increments over each interval (trapezoid of the two rates) or take the
//! increments as they are; read the GNSS fixes and map their time the same way; check that
//! the two overlap; then the base filter parameters (noise preset or keys, updates, lever arm)
//! and the alignment (`InitSpec::Choose`).

use std::path::{Path, PathBuf};

use egi_datasets::recorded::{self, csv_gnss, csv_imu, csv_pose, gpstime, nmea, rtklib_pos, rtklib_tag};
use egi_datasets::timebase::align;
use egi_datasets::{Drive, DriveMeta, TimeBase};
use egi_kernels::align::{CourseAlignConfig, FineAlignConfig};
use egi_kernels::params::DEG;
use egi_kernels::{FilterParams, GnssFix, ImuIncrementSpan, ImuSample, NavState, SolutionType};
use nalgebra::{Matrix3, Vector3};
use serde::Deserialize;

use crate::init::InitSpec;
use crate::load::{LoadError, LoadedDrive};

/// Standard gravity for `accel_unit = "g"` (CGPM), m/s².
pub const STANDARD_GRAVITY_M_S2: f64 = 9.80665;

#[derive(Debug, thiserror::Error)]
pub enum ManifestError {
    #[error("{}: {msg} (manifest key `{key}`)", .manifest.display())]
    Key { manifest: PathBuf, key: String, msg: String },
    #[error("{}: {msg}", .manifest.display())]
    Toml { manifest: PathBuf, msg: String },
    #[error("{}: {error}", .manifest.display())]
    Io { manifest: PathBuf, error: std::io::Error },
    #[error(transparent)]
    Recorded(#[from] recorded::RecordedError),
    #[error(transparent)]
    Ros(#[from] egi_datasets::ros_bag::RosBagError),
    #[error(transparent)]
    KfGins(#[from] egi_datasets::kfgins::KfGinsError),
    #[error(transparent)]
    Novatel(#[from] egi_novatel::NovatelError),
}

/// A number as people write it in TOML: `100` or `100.0`.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(untagged)]
enum Number {
    Int(i64),
    Float(f64),
}

impl Number {
    fn get(self) -> f64 {
        match self {
            Number::Int(i) => i as f64,
            Number::Float(f) => f,
        }
    }
}

fn de_f64<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Number::deserialize(d).map(Number::get)
}

fn de_opt_f64<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    Option::<Number>::deserialize(d).map(|o| o.map(Number::get))
}

fn de_opt_vec3<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<[f64; 3]>, D::Error> {
    Option::<[Number; 3]>::deserialize(d).map(|o| o.map(|v| v.map(Number::get)))
}

/// A rotation given as its rows, or as three axis letters ([`matrix_from_axes`]).
#[derive(Deserialize)]
#[serde(untagged)]
enum Mat3OrAxes {
    Rows([[Number; 3]; 3]),
    Axes(String),
}

fn de_opt_mat3<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<[[f64; 3]; 3]>, D::Error> {
    match Option::<Mat3OrAxes>::deserialize(d)? {
        None => Ok(None),
        Some(Mat3OrAxes::Rows(m)) => Ok(Some(m.map(|r| r.map(Number::get)))),
        Some(Mat3OrAxes::Axes(a)) => {
            matrix_from_axes(&a).map(Some).map_err(|e| serde::de::Error::custom(format!("imu.body_from_imu = {e}")))
        }
    }
}

/// `body_from_imu` from three axis letters: what the sensor's x, y and z axes point to in the
/// vehicle, each one of `f`/`b` (forward, back), `r`/`l` (right, left), `d`/`u` (down, up), or
/// their navigation-frame names for a vehicle facing north, `n`/`s`, `e`/`w` (so `"ned"` is
/// `"frd"`, the identity, and `"enu"` is `"rfu"`). Column j of the matrix is the body-frame
/// (forward-right-down) direction of sensor axis j. A left-handed triple (e.g. `"fru"`) is
/// refused later, with the reason, as any reflection is.
pub fn matrix_from_axes(axes: &str) -> Result<[[f64; 3]; 3], String> {
    let bad = || {
        format!(
            "{axes:?}: expected a 3×3 matrix or three axis letters saying what the sensor's x, y, z point to \
             (f/b forward/back, r/l right/left, d/u down/up, or n/s, e/w for a vehicle facing north), e.g. \"flu\""
        )
    };
    let letters: Vec<char> = axes.trim().to_ascii_lowercase().chars().collect();
    if letters.len() != 3 {
        return Err(bad());
    }
    let mut m = [[0.0; 3]; 3];
    for (j, c) in letters.iter().enumerate() {
        let (row, sign) = match c {
            'f' | 'n' => (0, 1.0),
            'b' | 's' => (0, -1.0),
            'r' | 'e' => (1, 1.0),
            'l' | 'w' => (1, -1.0),
            'd' => (2, 1.0),
            'u' => (2, -1.0),
            _ => return Err(bad()),
        };
        if m[row].iter().any(|&v| v != 0.0) {
            return Err(format!("{axes:?}: two sensor axes point along the same vehicle axis"));
        }
        m[row][j] = sign;
    }
    Ok(m)
}

/// The manifest as written (see the module docs).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// A name for tables and recordings (default: the manifest's file name).
    #[serde(default)]
    pub name: Option<String>,
    pub imu: ImuSection,
    pub gnss: GnssSection,
    #[serde(default)]
    pub reference: Option<ReferenceSection>,
    /// `preset = "adis16465"` and/or any keys of best.toml's `[imu_noise]`, taken over the
    /// preset (`imu_noise.preset`, else `imu.preset`, else adis16465).
    #[serde(default)]
    pub imu_noise: Option<toml::Table>,
    /// Any keys of best.toml's `[updates]`; the rest keep the default (the paper's design).
    #[serde(default)]
    pub updates: Option<UpdatesOverride>,
    /// Any keys of best.toml's `[static_detect]`; the rest keep the default. Besides them,
    /// `thresholds = "fixed" | "learned" | "auto"`: thresholds learned from the drive's static
    /// start (`static_learn`); default auto, or fixed where the table writes a threshold.
    #[serde(default)]
    pub static_detect: Option<toml::Table>,
    #[serde(default)]
    pub alignment: Option<AlignmentSection>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuSection {
    pub path: PathBuf,
    /// csv | kf-gins | novatel | ros1-bag | ros2-bag
    pub format: String,
    #[serde(default)]
    pub columns: Option<Vec<String>>,
    #[serde(default)]
    pub accel_unit: Option<String>,
    #[serde(default)]
    pub gyro_unit: Option<String>,
    /// gps-sow | gps-week-sow | unix-s | clock-s | clock-ms
    #[serde(default)]
    pub time: Option<String>,
    #[serde(default)]
    pub time_tags: Option<PathBuf>,
    /// The factor that turns the `t` column into seconds (e.g. 0.1 for a column in 0.1 s).
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub time_scale: Option<f64>,
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub rate_hz: Option<f64>,
    /// Rows: v_body = M · v_imu; or three axis letters, what the sensor's x, y, z point to
    /// (`"flu"`, `"rfu"`, `"enu"`, …: [`matrix_from_axes`]).
    #[serde(default, deserialize_with = "de_opt_mat3")]
    pub body_from_imu: Option<[[f64; 3]; 3]>,
    /// The same as roll, pitch, yaw (deg) of `body_from_imu = dcm_from_euler(rpy)` (Groves'
    /// convention, as ned_from_body). Give one of the two.
    #[serde(default, deserialize_with = "de_opt_vec3")]
    pub body_from_imu_rpy_deg: Option<[f64; 3]>,
    #[serde(default, deserialize_with = "de_f64")]
    pub time_offset_ms: f64,
    #[serde(default)]
    pub topic: Option<String>,
    /// A sensor preset for the noise when `[imu_noise]` is absent.
    #[serde(default)]
    pub preset: Option<String>,
    /// What one increment covers, where the format's own reading is wrong for this logger:
    /// `sample-interval` (the sensor's own Δθ/Δv over one sample: a dropped sample is filled
    /// in) or `stamp-interval` (rates × the stamp interval: nothing is missing at a drop).
    /// Default: increment columns, KF-GINS and NovAtel RAWIMU files `sample-interval`, rates
    /// (CSV, bags) and NovAtel corrected IMU logs `stamp-interval`.
    #[serde(default)]
    pub increments: Option<String>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GnssSection {
    pub path: PathBuf,
    /// csv | rtklib-pos | novatel | nmea | kf-gins | ros1-bag | ros2-bag
    pub format: String,
    /// CSV: one name per column (`t`, `week`, `lat_deg`, `lon_deg`, `height_m`, `std_n_m`,
    /// `std_e_m`, `std_u_m`, `-`); default `imu.columns` when the IMU is the same file.
    #[serde(default)]
    pub columns: Option<Vec<String>>,
    /// CSV: the time base, as `imu.time` (default `imu.time` when the IMU is the same file).
    #[serde(default)]
    pub time: Option<String>,
    /// CSV: the factor that turns the `t` column into seconds (default `imu.time_scale` when
    /// the IMU is the same file, else 1).
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub time_scale: Option<f64>,
    /// CSV without σ columns: the fixes' 1σ north, east, up (m).
    #[serde(default, deserialize_with = "de_opt_vec3")]
    pub std_m: Option<[f64; 3]>,
    /// CSV: a sample-and-hold log that repeats the last fix on every row; a new fix is a row
    /// whose position changed.
    #[serde(default)]
    pub fix_on_change: bool,
    /// CSV: the solution type of every fix (rtk-fixed, rtk-float, dgnss, single; default single).
    #[serde(default)]
    pub solution: Option<String>,
    #[serde(default, deserialize_with = "de_opt_vec3")]
    pub lever_arm_body_m: Option<[f64; 3]>,
    #[serde(default)]
    pub topic: Option<String>,
    /// NMEA without RMC/ZDA: the UTC date of the first sentence, "YYYY-MM-DD".
    #[serde(default)]
    pub date: Option<String>,
    /// NMEA without GST: σ = HDOP × this, m.
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub uere_m: Option<f64>,
    /// GNSS solution types to leave out (e.g. ["single"]).
    #[serde(default)]
    pub exclude: Vec<String>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSection {
    pub path: PathBuf,
    /// kf-gins-nav | novatel | csv (an ECEF pose CSV: `recorded::csv_pose`) | rtklib-pos
    pub format: String,
    /// CSV: one name per column (`recorded::csv_pose`).
    #[serde(default)]
    pub columns: Option<Vec<String>>,
    /// CSV: gps-sow, gps-week-sow or unix-s (a logger clock cannot be lined up with GPS time).
    #[serde(default)]
    pub time: Option<String>,
    /// CSV: the factor that turns the `t` column into seconds (default 1).
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub time_scale: Option<f64>,
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UpdatesOverride {
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub gnss_std_scale_rtk_fixed: Option<f64>,
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub gnss_std_scale_rtk_float: Option<f64>,
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub gnss_std_scale_dgnss: Option<f64>,
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub gnss_std_scale_single: Option<f64>,
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub gnss_std_floor_m: Option<f64>,
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub gnss_gate_chi2: Option<f64>,
    pub gnss_gate_inflate: Option<bool>,
    /// The GNSS judgment's band (`FilterParams` `gnss_robust_*`; k0 = 0 turns it off).
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub gnss_robust_k0_chi2: Option<f64>,
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub gnss_robust_k1_chi2: Option<f64>,
    pub gnss_robust_way_back_n: Option<u32>,
    /// The way back's pull bounded also where the filter's own variance dominates S.
    pub gnss_robust_way_back_bounded: Option<bool>,
    /// The judgment's fault track (`FilterParams` `gnss_fault_*`; a step χ² of 0 turns it off).
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub gnss_fault_step_chi2: Option<f64>,
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub gnss_fault_drift_m: Option<f64>,
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub gnss_fault_max_s: Option<f64>,
    /// Over how many fixes the fixes' own noise is learned (0 = off: R as reported).
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub gnss_std_learn_fixes: Option<f64>,
    /// The fixes' Gauss-Markov error: σ as a multiple of the fix's horizontal σ, and τ (s);
    /// either 0 = off.
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub gnss_multipath_std_scale: Option<f64>,
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub gnss_multipath_tau_s: Option<f64>,
    pub nhc_enabled: Option<bool>,
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub nhc_std_m_s: Option<f64>,
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub nhc_rate_hz: Option<f64>,
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub nhc_min_speed_m_s: Option<f64>,
    pub zupt_enabled: Option<bool>,
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub zupt_std_m_s: Option<f64>,
    pub zihr_enabled: Option<bool>,
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub zihr_std_deg: Option<f64>,
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub static_update_interval_s: Option<f64>,
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AlignmentSection {
    /// auto (default) | static | gnss-course
    #[serde(default)]
    pub method: Option<String>,
    /// Speed above which the GNSS course gives heading, m/s (default 1).
    #[serde(default, deserialize_with = "de_opt_f64")]
    pub min_speed_m_s: Option<f64>,
}

impl UpdatesOverride {
    /// Apply onto `p`.
    pub fn apply(&self, p: &mut FilterParams) {
        let u = &mut p.updates;
        let set = |dst: &mut f64, v: Option<f64>| {
            if let Some(v) = v {
                *dst = v
            }
        };
        set(&mut u.gnss_std_scale[SolutionType::RtkFixed.index()], self.gnss_std_scale_rtk_fixed);
        set(&mut u.gnss_std_scale[SolutionType::RtkFloat.index()], self.gnss_std_scale_rtk_float);
        set(&mut u.gnss_std_scale[SolutionType::Dgnss.index()], self.gnss_std_scale_dgnss);
        set(&mut u.gnss_std_scale[SolutionType::Single.index()], self.gnss_std_scale_single);
        set(&mut u.gnss_std_floor_m, self.gnss_std_floor_m);
        set(&mut u.gnss_gate_chi2, self.gnss_gate_chi2);
        set(&mut u.gnss_robust_k0_chi2, self.gnss_robust_k0_chi2);
        set(&mut u.gnss_robust_k1_chi2, self.gnss_robust_k1_chi2);
        if let Some(n) = self.gnss_robust_way_back_n {
            u.gnss_robust_way_back_n = n;
        }
        if let Some(b) = self.gnss_robust_way_back_bounded {
            u.gnss_robust_way_back_bounded = b;
        }
        set(&mut u.gnss_fault_step_chi2, self.gnss_fault_step_chi2);
        set(&mut u.gnss_fault_drift_m, self.gnss_fault_drift_m);
        set(&mut u.gnss_fault_max_s, self.gnss_fault_max_s);
        set(&mut u.gnss_std_learn_fixes, self.gnss_std_learn_fixes);
        set(&mut u.gnss_multipath_std_scale, self.gnss_multipath_std_scale);
        set(&mut u.gnss_multipath_tau_s, self.gnss_multipath_tau_s);
        set(&mut u.nhc_std_m_s, self.nhc_std_m_s);
        set(&mut u.nhc_rate_hz, self.nhc_rate_hz);
        set(&mut u.nhc_min_speed_m_s, self.nhc_min_speed_m_s);
        set(&mut u.zupt_std_m_s, self.zupt_std_m_s);
        set(&mut u.zihr_std_rad, self.zihr_std_deg.map(|d| d * DEG));
        set(&mut u.static_update_interval_s, self.static_update_interval_s);
        if let Some(b) = self.gnss_gate_inflate {
            u.gnss_gate_inflate = b;
        }
        if let Some(b) = self.nhc_enabled {
            u.nhc_enabled = b;
        }
        if let Some(b) = self.zupt_enabled {
            u.zupt_enabled = b;
        }
        if let Some(b) = self.zihr_enabled {
            u.zihr_enabled = b;
        }
    }
}

/// The IMU formats a manifest names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImuFormat {
    Csv,
    KfGins,
    Novatel,
    Ros1Bag,
    Ros2Bag,
}

/// The GNSS formats a manifest names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GnssFormat {
    Csv,
    RtklibPos,
    Novatel,
    Nmea,
    KfGins,
    Ros1Bag,
    Ros2Bag,
}

impl ImuFormat {
    pub const NAMES: &'static str = "csv, kf-gins, novatel, ros1-bag, ros2-bag";
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "csv" => Self::Csv,
            "kf-gins" => Self::KfGins,
            "novatel" => Self::Novatel,
            "ros1-bag" => Self::Ros1Bag,
            "ros2-bag" => Self::Ros2Bag,
            _ => return None,
        })
    }
}

impl GnssFormat {
    pub const NAMES: &'static str = "csv, rtklib-pos, novatel, nmea, kf-gins, ros1-bag, ros2-bag";
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "csv" => Self::Csv,
            "rtklib-pos" => Self::RtklibPos,
            "novatel" => Self::Novatel,
            "nmea" => Self::Nmea,
            "kf-gins" => Self::KfGins,
            "ros1-bag" => Self::Ros1Bag,
            "ros2-bag" => Self::Ros2Bag,
            _ => return None,
        })
    }
}

/// How the IMU's logger clock maps to GPS time, for a GNSS CSV stamped by the same clock.
#[derive(Clone, Debug)]
enum ImuClock {
    /// The IMU is not stamped by a logger clock.
    NotAClock,
    /// The time tags' linear map over the IMU's clock span (first, last stamp, s).
    Tagged(rtklib_tag::TimeTag, f64, f64),
    /// A logger clock without time tags: absolute time unknown.
    Untagged,
}

/// The CSV time words that mean a logger clock.
fn is_clock_word(w: Option<&str>) -> bool {
    matches!(w.map(str::trim), Some("clock-s" | "clock-ms"))
}

/// `time_scale` checked against the time word: positive, and not on top of clock-ms.
fn time_scale(ctx: &Ctx, key: &str, time_word: &str, scale: Option<f64>) -> Result<f64, ManifestError> {
    match scale {
        None => Ok(1.0),
        Some(v) if !(v.is_finite() && v > 0.0) => {
            Err(ctx.key(key, format!("{v}: expected a positive factor (seconds per unit of the t column)")))
        }
        Some(_) if time_word.trim() == "clock-ms" => Err(ctx.key(
            key,
            "time = \"clock-ms\" already turns milliseconds into seconds: give time = \"clock-s\" with the factor, or leave time_scale out",
        )),
        Some(v) => Ok(v),
    }
}

/// One clock for the IMU, the GNSS and the reference, each read in its own (absolute GPS
/// seconds; seconds of an unknown week for KF-GINS files and `gps-sow` columns; seconds of the
/// week a KF-GINS `.nav` reference names in its first column), with its first time (`None`:
/// the source is empty): absolute GPS seconds when every source knows its week and one is
/// absolute; else seconds of week — of the week a source names (a KF-GINS `.nav` reference
/// with weeks), else of the absolute sources' week at their start (or the one beside it
/// nearer the seconds-of-week ones' start, as `egi_datasets::timebase::align` chooses), else of an unknown
/// week. Returns the drive's base and the shift of each source into it (whole weeks; a drive
/// across a week rollover keeps counting past 604 800 s, its order kept). Says what it did.
fn one_time_base(kinds: [TimeBase; 3], starts: [Option<f64>; 3], notes: &mut Vec<String>) -> (TimeBase, [f64; 3]) {
    const NAMES: [&str; 3] = ["IMU", "GNSS", "reference"];
    let present: Vec<(usize, TimeBase, f64)> = (0..3).filter_map(|k| starts[k].map(|t0| (k, kinds[k], t0))).collect();
    let is_abs = |b: TimeBase| b == TimeBase::GpsAbsolute;
    let mut target = if present.iter().all(|p| p.1.week_known()) && present.iter().any(|p| is_abs(p.1)) {
        TimeBase::GpsAbsolute
    } else {
        let named = present.iter().find_map(|p| match p.1 {
            TimeBase::SecondsOfWeek { week: Some(w) } => Some(w),
            _ => None,
        });
        TimeBase::SecondsOfWeek { week: named }
    };
    let mut chosen = None;
    if target == TimeBase::UNKNOWN_WEEK {
        let sow_t0 = present.iter().find(|p| !is_abs(p.1)).map(|p| p.2);
        if let (Some(abs), Some(sow_t0)) = (present.iter().find(|p| is_abs(p.1)), sow_t0) {
            let a = align(TimeBase::GpsAbsolute, abs.2, target, sow_t0);
            target = a.base;
            chosen = a.chosen_week.map(|_| NAMES[abs.0]);
        }
    }
    let mut offsets = [0.0; 3];
    for &(k, base, t0) in &present {
        offsets[k] = align(base, t0, target, t0).offset_s;
    }
    let differ = present.iter().any(|p| p.1 != target);
    if differ {
        let each: Vec<String> = present.iter().map(|p| format!("{} {}", NAMES[p.0], p.1.describe())).collect();
        let mut note = format!("times: {}; the drive counts {}", each.join(", "), target.describe());
        if let Some(whose) = chosen {
            note.push_str(&format!(" (the {whose}'s week at its start; the seconds of week taken to be in it)"));
        }
        let shifted: Vec<&str> = present.iter().filter(|p| offsets[p.0] != 0.0).map(|p| NAMES[p.0]).collect();
        if !shifted.is_empty() {
            note.push_str(&format!("; the {} taken into it", shifted.join(" and ")));
        }
        notes.push(note);
    }
    (target, offsets)
}

/// A manifest being composed: the file for errors and the folder for paths.
struct Ctx<'a> {
    manifest: &'a Path,
    dir: PathBuf,
    notes: Vec<String>,
}

impl Ctx<'_> {
    fn key(&self, key: &str, msg: impl Into<String>) -> ManifestError {
        ManifestError::Key { manifest: self.manifest.to_path_buf(), key: key.into(), msg: msg.into() }
    }
    fn path(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.dir.join(p)
        }
    }
    fn existing(&self, key: &str, p: &Path) -> Result<PathBuf, ManifestError> {
        let full = self.path(p);
        if !full.is_file() {
            return Err(self.key(key, format!("{} does not exist or is not a file", full.display())));
        }
        Ok(full)
    }
}

/// Parse a manifest file (syntax and unknown keys only).
pub fn parse_manifest(path: &Path) -> Result<Manifest, ManifestError> {
    let text = std::fs::read_to_string(path).map_err(|error| ManifestError::Io { manifest: path.into(), error })?;
    parse_manifest_str(&text, path)
}

/// Parse manifest text; `path` names it in errors.
pub fn parse_manifest_str(text: &str, path: &Path) -> Result<Manifest, ManifestError> {
    toml::from_str(text).map_err(|e| ManifestError::Toml { manifest: path.into(), msg: toml_message(&e, text) })
}

fn toml_message(e: &toml::de::Error, text: &str) -> String {
    match e.span() {
        Some(s) => {
            let line = text[..s.start.min(text.len())].matches('\n').count() + 1;
            format!("line {line}: {}", e.message())
        }
        None => e.message().to_string(),
    }
}

/// True when `path` looks like a drive manifest (a `.toml` whose text has an `[imu]` table).
pub fn is_manifest(path: &Path) -> bool {
    path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("toml"))
}

/// Read a manifest and everything it names into a drive.
pub fn load_manifest(path: &Path) -> Result<LoadedDrive, LoadError> {
    let m = parse_manifest(path)?;
    compose(&m, path).map_err(LoadError::from)
}

/// `body_from_imu` from either key (identity when neither; a bag's default is REP-103's
/// forward-left-up to forward-right-down).
fn body_from_imu(ctx: &Ctx, imu: &ImuSection, default: Matrix3<f64>) -> Result<Matrix3<f64>, ManifestError> {
    let m = match (imu.body_from_imu, imu.body_from_imu_rpy_deg) {
        (Some(_), Some(_)) => {
            return Err(ctx.key("imu.body_from_imu_rpy_deg", "give body_from_imu or body_from_imu_rpy_deg, not both"))
        }
        (Some(rows), None) => Matrix3::from_row_slice(&rows.concat()),
        (None, Some(rpy)) => egi_kernels::rot::dcm_from_euler(&rpy.map(|d| d * DEG)),
        (None, None) => default,
    };
    if m.iter().any(|v| !v.is_finite()) {
        return Err(ctx.key("imu.body_from_imu", "not finite"));
    }
    let orth = (m * m.transpose() - Matrix3::identity()).abs().max();
    if orth > 1e-3 {
        return Err(ctx.key(
            "imu.body_from_imu",
            format!("not a rotation: M·Mᵀ differs from I by {orth:.3} (rows must be orthonormal unit vectors)"),
        ));
    }
    if m.determinant() < 0.0 {
        return Err(ctx.key(
            "imu.body_from_imu",
            "a reflection (determinant −1), not a rotation: flip the sign of one row (body = forward-right-down)",
        ));
    }
    Ok(m)
}

/// One IMU reading in the sensor frame: rate or increment over the interval ending at `t`.
#[derive(Clone, Copy, Debug)]
struct SensorRow {
    t: f64,
    gyro: [f64; 3],
    accel: [f64; 3],
}

/// Rows (time-mapped, sorted, strictly increasing) into body-frame increments.
///
/// Increments (`increments`: the rows hold Δθ, Δv over the interval ending at each stamp) are
/// kept as they are. Rates are integrated onto a uniform grid of `grid_dt_s` (default the
/// median stamp interval): the rate is taken as linear between samples, and each grid
/// increment is the exact integral of that over its interval. Loggers stamp rates at uneven
/// times (the rtklibexplorer CSV's intervals run 4-8 ms): an increment over each uneven
/// interval would carry the jitter into every rate the filter derives from it (its static
/// detector divides by the nominal interval), while the grid keeps the signal and loses the
/// jitter. An interval longer than 10 median intervals is a gap: no grid increment spans it
/// (the grid restarts after it), and the gaps are counted in the notes.
fn increments_from_rows(
    rows: &[SensorRow],
    increments: bool,
    grid_dt_s: Option<f64>,
    m: &Matrix3<f64>,
    notes: &mut Vec<String>,
    what: &str,
) -> (Vec<ImuSample>, f64) {
    let mut dts: Vec<f64> = rows.windows(2).map(|w| w[1].t - w[0].t).collect();
    dts.sort_by(|a, b| a.total_cmp(b));
    let median = dts.get(dts.len() / 2).copied().unwrap_or(0.0);
    if let (Some(h), true) = (grid_dt_s, median > 0.0) {
        // a stamp column in other units (0.1 s read as s) reads as another rate: said, not upsampled quietly
        let off = median / h - 1.0;
        if off.abs() > 0.1 {
            notes.push(format!(
                "{what}: WARNING: the stamps' median interval {:.3} ms ({:.2} Hz) and imu.rate_hz = {:.2} Hz disagree by {:+.0} %: check the stamp column's unit (imu.time; a column in other units takes imu.time_scale, here {:.3} if imu.rate_hz is right) or imu.rate_hz",
                median * 1e3,
                1.0 / median,
                1.0 / h,
                off * 100.0,
                h / median
            ));
        }
    }
    let rot = |v: [f64; 3]| -> [f64; 3] { (m * Vector3::from(v)).into() };
    let is_gap = |dt: f64| median > 0.0 && dt > 10.0 * median;
    let mut out = Vec::with_capacity(rows.len());
    let mut gaps: Vec<(f64, f64)> = Vec::new();
    if increments {
        for w in rows.windows(2) {
            let dt = w[1].t - w[0].t;
            if is_gap(dt) {
                gaps.push((w[0].t, dt));
                continue;
            }
            out.push(ImuSample { t_s: w[1].t, dtheta_rad: rot(w[1].gyro), dvel_m_s: rot(w[1].accel) });
        }
    } else if median > 0.0 {
        let h = grid_dt_s.unwrap_or(median);
        // running integral at each row (trapezoid = exact for linear rates)
        let n = rows.len();
        let mut c = vec![[0.0f64; 6]; n];
        for i in 1..n {
            let dt = rows[i].t - rows[i - 1].t;
            for k in 0..6 {
                let (a, b) = if k < 3 {
                    (rows[i - 1].gyro[k], rows[i].gyro[k])
                } else {
                    (rows[i - 1].accel[k - 3], rows[i].accel[k - 3])
                };
                c[i][k] = c[i - 1][k] + if is_gap(dt) { 0.0 } else { 0.5 * (a + b) * dt };
            }
        }
        // the integral at time t inside segment i (rows i, i+1)
        let at = |i: usize, t: f64| -> [f64; 6] {
            let (r0, r1) = (&rows[i], &rows[(i + 1).min(n - 1)]);
            let dt = r1.t - r0.t;
            let x = t - r0.t;
            std::array::from_fn(|k| {
                let (a, b) = if k < 3 { (r0.gyro[k], r1.gyro[k]) } else { (r0.accel[k - 3], r1.accel[k - 3]) };
                let slope = if dt > 0.0 { (b - a) / dt } else { 0.0 };
                c[i][k] + a * x + 0.5 * slope * x * x
            })
        };
        let mut seg = 0usize; // rows[seg].t <= t < rows[seg+1].t
        let mut t_prev = rows[0].t;
        let mut c_prev = [0.0; 6];
        let mut k = 1u64;
        let t_start = rows[0].t;
        let mut grid0 = t_start;
        loop {
            let t = grid0 + k as f64 * h;
            if t > rows[n - 1].t {
                break;
            }
            // advance the segment, watching for a gap between t_prev and t
            let mut crossed_gap = None;
            while seg + 1 < n && rows[seg + 1].t < t {
                if is_gap(rows[seg + 1].t - rows[seg].t) {
                    crossed_gap = Some(seg);
                }
                seg += 1;
            }
            if seg + 1 < n && is_gap(rows[seg + 1].t - rows[seg].t) {
                crossed_gap = Some(seg);
            }
            if let Some(g) = crossed_gap {
                // restart the grid at the first row after the gap
                gaps.push((rows[g].t, rows[g + 1].t - rows[g].t));
                seg = g + 1;
                grid0 = rows[seg].t;
                t_prev = grid0;
                c_prev = c[seg];
                k = 1;
                continue;
            }
            let ci = at(seg, t);
            let d: [f64; 6] = std::array::from_fn(|j| ci[j] - c_prev[j]);
            out.push(ImuSample { t_s: t, dtheta_rad: rot([d[0], d[1], d[2]]), dvel_m_s: rot([d[3], d[4], d[5]]) });
            t_prev = t;
            c_prev = ci;
            k += 1;
        }
        let _ = t_prev;
        let jitter = dts.first().zip(dts.last()).map(|(a, b)| (b - a) * 1e3).unwrap_or(0.0);
        notes.push(format!(
            "{what}: {} rate samples integrated onto a uniform {:.3} ms grid ({} increments; stamp intervals spread over {jitter:.1} ms)",
            rows.len(),
            h * 1e3,
            out.len()
        ));
    }
    if !gaps.is_empty() {
        let (t, dt) = gaps[0];
        notes.push(format!(
            "{what}: {} gaps longer than 10 sample intervals ({:.1} ms median): no increment spans them (first at t = {t:.3} s, {dt:.3} s long)",
            gaps.len(),
            median * 1e3
        ));
    }
    let rate = match (increments, grid_dt_s) {
        (false, Some(h)) => 1.0 / h,
        _ if median > 0.0 => 1.0 / median,
        _ => 0.0,
    };
    (out, rate)
}

/// Compose the drive a manifest describes.
pub fn compose(m: &Manifest, manifest: &Path) -> Result<LoadedDrive, ManifestError> {
    let dir = manifest.parent().map(|p| p.to_path_buf()).unwrap_or_default();
    let mut ctx = Ctx { manifest, dir, notes: Vec::new() };
    let imu_format = ImuFormat::parse(&m.imu.format)
        .ok_or_else(|| ctx.key("imu.format", format!("{:?}: expected one of {}", m.imu.format, ImuFormat::NAMES)))?;
    let gnss_format = GnssFormat::parse(&m.gnss.format)
        .ok_or_else(|| ctx.key("gnss.format", format!("{:?}: expected one of {}", m.gnss.format, GnssFormat::NAMES)))?;
    if !m.imu.time_offset_ms.is_finite() || m.imu.time_offset_ms.abs() > 10_000.0 {
        return Err(
            ctx.key("imu.time_offset_ms", format!("{} ms: expected a finite delay within ±10 s", m.imu.time_offset_ms))
        );
    }
    if let Some(r) = m.imu.rate_hz {
        if !(r.is_finite() && r > 0.0 && r <= 10_000.0) {
            return Err(ctx.key("imu.rate_hz", format!("{r}: expected a rate in Hz, 0 < rate ≤ 10000")));
        }
    }
    let csv_only = [
        ("imu.columns", m.imu.columns.is_some()),
        ("imu.time", m.imu.time.is_some()),
        ("imu.time_scale", m.imu.time_scale.is_some()),
    ];
    if imu_format != ImuFormat::Csv {
        for (k, set) in csv_only {
            if set {
                return Err(ctx.key(k, format!("only for format = \"csv\" (this IMU is {})", m.imu.format)));
            }
        }
    }
    // ---- IMU
    let (imu, imu_kind, imu_rate, imu_clock, read_span) = read_imu(&mut ctx, m, imu_format)?;
    let imu_span = match m.imu.increments.as_deref() {
        None => read_span,
        Some(name) => ImuIncrementSpan::from_name(name).ok_or_else(|| {
            ctx.key(
                "imu.increments",
                format!("{name:?}: expected \"sample-interval\" (the sensor's own increments) or \"stamp-interval\" (rates × the stamp interval)"),
            )
        })?,
    };
    if imu_span != read_span {
        ctx.notes.push(format!(
            "IMU: increments taken as covering the {} (imu.increments; the {imu_format:?} reader's own reading is the {})",
            imu_span.name().replace('-', " "),
            read_span.name().replace('-', " ")
        ));
    }
    // ---- GNSS
    let (mut gnss, gnss_kind) = read_gnss(&mut ctx, m, gnss_format, &imu_clock)?;
    if !m.gnss.exclude.is_empty() {
        let mut excluded = Vec::new();
        for name in &m.gnss.exclude {
            let t = SolutionType::ALL.iter().find(|t| t.name() == name).ok_or_else(|| {
                ctx.key("gnss.exclude", format!("{name:?}: expected rtk-fixed, rtk-float, dgnss or single"))
            })?;
            excluded.push(*t);
        }
        let before = gnss.len();
        gnss.retain(|f| !excluded.contains(&f.solution));
        ctx.notes.push(format!(
            "GNSS: {} fixes of type {:?} left out (gnss.exclude)",
            before - gnss.len(),
            m.gnss.exclude
        ));
    }
    // ---- reference
    let (mut truth, truth_kind) = match &m.reference {
        Some(r) => read_reference(&mut ctx, r)?,
        None => (Vec::new(), TimeBase::GpsAbsolute),
    };
    // ---- one time base
    let mut imu = imu;
    if matches!(imu_clock, ImuClock::Untagged) {
        // only reachable with both on the clock (read_imu and read_gnss refuse a clock alone)
        if !truth.is_empty() {
            return Err(ctx.key(
                "reference.path",
                "the IMU and the GNSS are stamped by a logger clock without time tags, so a reference in GPS time cannot be lined up with them: give imu.time_tags, or leave the reference out",
            ));
        }
        ctx.notes.push(format!(
            "times: absolute time unknown (IMU and GNSS share a logger clock without time tags): the drive's times are the clock's seconds ({:.3} .. {:.3} s), taken as GPS seconds of an unknown week with clock 0 as its start",
            imu.first().map_or(0.0, |s| s.t_s),
            imu.last().map_or(0.0, |s| s.t_s)
        ));
    }
    let starts = [imu.first().map(|s| s.t_s), gnss.first().map(|f| f.t_s), truth.first().map(|n| n.t_s)];
    let (time_base, offsets) = one_time_base([imu_kind, gnss_kind, truth_kind], starts, &mut ctx.notes);
    if offsets != [0.0; 3] {
        imu.iter_mut().for_each(|s| s.t_s += offsets[0]);
        gnss.iter_mut().for_each(|f| f.t_s += offsets[1]);
        truth.iter_mut().for_each(|n| n.t_s += offsets[2]);
    }
    // the reading notes go into these errors: a failed load prints no notes of its own
    let read_notes = |ctx: &Ctx| {
        if ctx.notes.is_empty() {
            String::new()
        } else {
            format!("; what reading found: {}", ctx.notes.join("; "))
        }
    };
    if imu.len() < 2 {
        let msg = format!("{} IMU samples after reading: nothing to run{}", imu.len(), read_notes(&ctx));
        return Err(ctx.key("imu.path", msg));
    }
    if gnss.is_empty() {
        let msg = format!("no usable GNSS fix after reading{}", read_notes(&ctx));
        return Err(ctx.key("gnss.path", msg));
    }
    let (i0, i1) = (imu[0].t_s, imu[imu.len() - 1].t_s);
    let (g0, g1) = (gnss[0].t_s, gnss[gnss.len() - 1].t_s);
    let overlap = i1.min(g1) - i0.max(g0);
    if overlap <= 0.0 {
        return Err(ctx.key(
            "imu.time",
            format!(
                "the IMU ({i0:.3} .. {i1:.3} s) and the GNSS ({g0:.3} .. {g1:.3} s) do not overlap in GPS time: check imu.time, imu.time_tags and imu.time_offset_ms"
            ),
        ));
    }
    if overlap < 0.5 * (g1 - g0).min(i1 - i0) {
        ctx.notes.push(format!(
            "times: the IMU ({i0:.1} .. {i1:.1} s) and the GNSS ({g0:.1} .. {g1:.1} s) overlap for {overlap:.1} s only"
        ));
    } else if i1 - i0 > 0.0 && overlap < (i1 - i0) - 2.0 {
        // any part of the IMU span without GNSS (beyond a fix interval or two at the ends)
        ctx.notes.push(format!(
            "times: the GNSS ({g0:.1} .. {g1:.1} s) covers {:.0} % of the IMU span ({i0:.1} .. {i1:.1} s): {:.1} s of IMU data before the first fix, {:.1} s after the last",
            100.0 * overlap / (i1 - i0),
            (g0 - i0).max(0.0),
            (i1 - g1).max(0.0)
        ));
    }
    // ---- base parameters
    let mut base = crate::load::spec_sheet_params("adis16465", m.gnss.lever_arm_body_m.unwrap_or([0.0; 3]));
    if m.gnss.lever_arm_body_m.is_none() {
        ctx.notes.push("gnss.lever_arm_body_m not given: lever arm 0".into());
    }
    base.imu_noise = imu_noise(&mut ctx, m)?;
    if let Some(u) = &m.updates {
        u.apply(&mut base);
    }
    // auto, unless the manifest writes a threshold itself (then as written, unless it says)
    let writes_threshold = m
        .static_detect
        .as_ref()
        .is_some_and(|t| t.keys().any(|k| k.starts_with("accel_std_max") || k.starts_with("gyro_mean_max")));
    let mut thresholds = if writes_threshold {
        crate::static_learn::ThresholdMode::Fixed
    } else {
        crate::static_learn::ThresholdMode::Auto
    };
    if let Some(t) = &m.static_detect {
        let mut cfg = egi_config::FilterConfigFile::from_params(&base, None);
        let mut table =
            toml::Table::try_from(&cfg.static_detect).map_err(|e| ctx.key("static_detect", e.to_string()))?;
        for (k, v) in t {
            if k == "thresholds" {
                // not a filter parameter: where the thresholds come from (static_learn)
                let s = v.as_str().ok_or_else(|| {
                    ctx.key("static_detect.thresholds", "expected a string: \"fixed\", \"learned\" or \"auto\"")
                })?;
                thresholds = s.parse().map_err(|e: String| ctx.key("static_detect.thresholds", e))?;
                continue;
            }
            table.insert(k.clone(), v.clone());
        }
        cfg.static_detect = table.try_into().map_err(|e: toml::de::Error| {
            ctx.key("static_detect", format!("{} (the keys of best.toml's [static_detect])", e.message()))
        })?;
        base.static_detect = cfg.to_params().map_err(|e| ctx.key("static_detect", e.to_string()))?.static_detect;
    }
    let init = match &m.alignment {
        None => InitSpec::recorded(),
        Some(a) => {
            let mut course = CourseAlignConfig::default();
            if let Some(v) = a.min_speed_m_s {
                if !(v.is_finite() && v > 0.0) {
                    return Err(ctx.key("alignment.min_speed_m_s", format!("{v}: expected a positive speed")));
                }
                course.min_speed_m_s = v;
            }
            match a.method.as_deref().unwrap_or("auto") {
                "auto" => InitSpec::Choose { fine: FineAlignConfig::default(), course, allow_gyrocompass: true },
                "static" => InitSpec::StaticAlignment(FineAlignConfig::default()),
                "gnss-course" => {
                    InitSpec::Choose { fine: FineAlignConfig::default(), course, allow_gyrocompass: false }
                }
                other => {
                    return Err(ctx.key("alignment.method", format!("{other:?}: expected auto, static or gnss-course")))
                }
            }
        }
    };
    let name = m.name.clone().unwrap_or_else(|| manifest.display().to_string());
    let drive = Drive {
        imu,
        imu_true_t_s: None,
        gnss,
        truth,
        reference_imu: None,
        meta: DriveMeta {
            scenario: name.clone(),
            imu_rate_hz: imu_rate,
            lever_arm_body_m: m.gnss.lever_arm_body_m,
            // kept by `egi convert` (an MCAP drive stores the preset, not noise keys or updates)
            imu_preset: match &m.imu_noise {
                Some(t) => t.get("preset").and_then(|v| v.as_str()).map(str::to_string),
                None => Some(m.imu.preset.clone().unwrap_or_else(|| "adis16465".into())),
            },
            notes: vec![format!("composed by the manifest {}", manifest.display())],
            time_base: Some(time_base),
            imu_increment_span: imu_span,
            ..DriveMeta::default()
        },
    };
    crate::static_learn::apply_threshold_mode(&drive, &mut base.static_detect, thresholds)
        .map_err(|e| ctx.key("static_detect.thresholds", e.to_string()))?;
    Ok(LoadedDrive { name, file: Some(manifest.to_path_buf()), sha256: None, drive, base, init, notes: ctx.notes })
}

fn imu_noise(ctx: &mut Ctx, m: &Manifest) -> Result<egi_kernels::ImuNoise, ManifestError> {
    let from_preset = |ctx: &Ctx, key: &str, name: &str| {
        egi_datasets::presets::imu_preset(name).map(|p| p.oracle_noise()).ok_or_else(|| {
            ctx.key(key, format!("unknown preset {name:?}: expected imu1000-spec, imar-rqh, leador-a15, adis16465"))
        })
    };
    match &m.imu_noise {
        Some(t) => {
            // the preset (imu_noise.preset, else imu.preset, else adis16465), then the keys given
            let (key, name) = match t.get("preset") {
                Some(v) => {
                    ("imu_noise.preset", v.as_str().ok_or_else(|| ctx.key("imu_noise.preset", "expected a string"))?)
                }
                None => ("imu.preset", m.imu.preset.as_deref().unwrap_or("adis16465")),
            };
            let base = from_preset(ctx, key, name)?;
            let keys: Vec<&String> = t.keys().filter(|k| *k != "preset").collect();
            if keys.is_empty() {
                ctx.notes.push(format!("IMU noise: preset {name}"));
                return Ok(base);
            }
            let params = FilterParams { imu_noise: base, ..FilterParams::default() };
            let mut cfg = egi_config::FilterConfigFile::from_params(&params, None);
            let mut table = toml::Table::try_from(&cfg.imu_noise).map_err(|e| ctx.key("imu_noise", e.to_string()))?;
            for k in &keys {
                table.insert((*k).clone(), t[k.as_str()].clone());
            }
            cfg.imu_noise = table.try_into().map_err(|e: toml::de::Error| {
                ctx.key("imu_noise", format!("{} (the keys of best.toml's [imu_noise])", e.message()))
            })?;
            let p = cfg.to_params().map_err(|e| ctx.key("imu_noise", e.to_string()))?;
            let list: Vec<&str> = keys.iter().map(|k| k.as_str()).collect();
            ctx.notes.push(format!("IMU noise: preset {name} with {} from [imu_noise]", list.join(", ")));
            Ok(p.imu_noise)
        }
        None => {
            let name = m.imu.preset.as_deref().unwrap_or("adis16465");
            if m.imu.preset.is_none() {
                ctx.notes.push(
                    "IMU noise: neither [imu_noise] nor imu.preset given; the consumer-MEMS preset adis16465 is the base (the tuner searches around it)"
                        .into(),
                );
            }
            from_preset(ctx, "imu.preset", name)
        }
    }
}

fn report_notes(ctx: &mut Ctx, what: &str, r: &recorded::ReadReport) {
    for s in r.summary() {
        ctx.notes.push(format!("{what}: {s}"));
    }
}

/// True when the GNSS is a CSV in the same file as the IMU (its columns and time default to the
/// IMU's).
fn gnss_shares_imu_file(ctx: &Ctx, m: &Manifest) -> bool {
    if m.gnss.format != "csv" || m.imu.format != "csv" {
        return false;
    }
    let (a, b) = (ctx.path(&m.imu.path), ctx.path(&m.gnss.path));
    a == b || matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y)
}

/// The GNSS CSV's time word: `gnss.time`, else `imu.time` when it shares the IMU's file.
fn gnss_time_word<'a>(ctx: &Ctx, m: &'a Manifest) -> Option<&'a str> {
    m.gnss.time.as_deref().or_else(|| if gnss_shares_imu_file(ctx, m) { m.imu.time.as_deref() } else { None })
}

/// The samples, their clock, rate, logger clock, and what one increment covers.
type ImuRead = (Vec<ImuSample>, TimeBase, f64, ImuClock, ImuIncrementSpan);

fn read_imu(ctx: &mut Ctx, m: &Manifest, format: ImuFormat) -> Result<ImuRead, ManifestError> {
    let path = ctx.existing("imu.path", &m.imu.path)?;
    let offset_s = m.imu.time_offset_ms * 1e-3;
    match format {
        ImuFormat::Csv => {
            let columns = m.imu.columns.clone().ok_or_else(|| {
                ctx.key(
                    "imu.columns",
                    "a CSV needs its columns, e.g. [\"ax\", \"ay\", \"az\", \"gx\", \"gy\", \"gz\", \"t\"]",
                )
            })?;
            let accel_unit = csv_imu::AccelUnit::parse(m.imu.accel_unit.as_deref().ok_or_else(|| {
                ctx.key("imu.accel_unit", "a CSV needs its accelerometer unit: g, m/s^2 or m/s (increment)")
            })?)
            .map_err(|e| ctx.key("imu.accel_unit", e))?;
            let gyro_unit = csv_imu::GyroUnit::parse(m.imu.gyro_unit.as_deref().ok_or_else(|| {
                ctx.key("imu.gyro_unit", "a CSV needs its gyro unit: deg/s, rad/s, deg or rad (increment)")
            })?)
            .map_err(|e| ctx.key("imu.gyro_unit", e))?;
            let time_word = m.imu.time.as_deref().ok_or_else(|| {
                ctx.key("imu.time", "a CSV needs its time base: gps-sow, gps-week-sow, unix-s, clock-s or clock-ms")
            })?;
            let time = csv_imu::TimeColumns::parse(time_word).map_err(|e| ctx.key("imu.time", e))?;
            let scale = time_scale(ctx, "imu.time_scale", time_word, m.imu.time_scale)?;
            let is_clock = matches!(time, csv_imu::TimeColumns::ClockS | csv_imu::TimeColumns::ClockMs);
            let shared_clock = m.gnss.format == "csv" && is_clock_word(gnss_time_word(ctx, m));
            if is_clock && m.imu.time_tags.is_none() && !shared_clock {
                return Err(ctx.key(
                    "imu.time_tags",
                    format!("time = {time_word:?} is the logger's own clock: give the RTKLIB time-tag file that maps it to GPS time, or stamp the GNSS with the same clock ([gnss] format = \"csv\", time = \"clock-s\" or \"clock-ms\")"),
                ));
            }
            if !is_clock && m.imu.time_tags.is_some() {
                return Err(
                    ctx.key("imu.time_tags", format!("time tags map a logger clock, but imu.time = {time_word:?}"))
                );
            }
            let spec = csv_imu::CsvImuSpec { columns, accel_unit, gyro_unit, time, time_scale: scale };
            let (csv, report) = csv_imu::read_csv_imu(&path, &spec)?;
            report_notes(ctx, "IMU", &report);
            let rows: Vec<csv_imu::ImuRow> = csv.rows;
            if rows.len() < 2 {
                return Err(ctx.key("imu.path", format!("{}: {} usable rows", path.display(), rows.len())));
            }
            let (t_first, t_last) = (rows[0].t, rows[rows.len() - 1].t);
            let mut clock = ImuClock::NotAClock;
            let (map, kind): (Box<dyn Fn(f64) -> f64>, TimeBase) = match time {
                csv_imu::TimeColumns::ClockS | csv_imu::TimeColumns::ClockMs if m.imu.time_tags.is_none() => {
                    clock = ImuClock::Untagged;
                    (Box::new(|t| t), TimeBase::UNKNOWN_WEEK)
                }
                csv_imu::TimeColumns::ClockS | csv_imu::TimeColumns::ClockMs => {
                    let tag_path =
                        ctx.existing("imu.time_tags", m.imu.time_tags.as_deref().unwrap_or(Path::new("")))?;
                    let (tag, tag_report) = rtklib_tag::read_time_tag(&tag_path)?;
                    report_notes(ctx, "IMU time tags", &tag_report);
                    let span_clock = t_last - t_first;
                    let span_tag = tag.end_gps_s() - tag.start_gps_s;
                    ctx.notes.push(format!(
                        "IMU time: logger clock mapped linearly onto the time tags of {} (GPS {:.3} .. {:.3}; clock span {:.3} s, tag span {:.3} s: rate ratio {:.6})",
                        tag_path.display(),
                        tag.start_gps_s,
                        tag.end_gps_s(),
                        span_clock,
                        span_tag,
                        if span_clock > 0.0 { span_tag / span_clock } else { f64::NAN }
                    ));
                    if span_clock > 0.0 && ((span_tag / span_clock) - 1.0).abs() > 0.01 {
                        return Err(ctx.key(
                            "imu.time",
                            format!(
                                "the CSV's clock spans {span_clock:.3} s but the time tags {span_tag:.3} s: wrong clock unit (clock-s vs clock-ms) or the wrong tag file"
                            ),
                        ));
                    }
                    clock = ImuClock::Tagged(tag.clone(), t_first, t_last);
                    (Box::new(tag.map_linear(t_first, t_last)), TimeBase::GpsAbsolute)
                }
                csv_imu::TimeColumns::UnixS => (Box::new(gpstime::gps_from_unix_s), TimeBase::GpsAbsolute),
                csv_imu::TimeColumns::GpsWeekSow => (Box::new(|t| t), TimeBase::GpsAbsolute),
                csv_imu::TimeColumns::GpsSow => (Box::new(|t| t), TimeBase::UNKNOWN_WEEK),
            };
            let sensor: Vec<SensorRow> =
                rows.iter().map(|r| SensorRow { t: map(r.t) - offset_s, gyro: r.gyro, accel: r.accel }).collect();
            let mtx = body_from_imu(ctx, &m.imu, Matrix3::identity())?;
            let grid = m.imu.rate_hz.map(|r| 1.0 / r);
            let (imu, rate) = increments_from_rows(&sensor, csv.increments, grid, &mtx, &mut ctx.notes, "IMU");
            // increment columns are the sensor's own (one sample interval each); rates are
            // integrated over the grid's intervals
            let span = if csv.increments { ImuIncrementSpan::SampleInterval } else { ImuIncrementSpan::StampInterval };
            Ok((imu, kind, rate, clock, span))
        }
        ImuFormat::KfGins => {
            let r = egi_datasets::kfgins::read_imu(&path, egi_datasets::kfgins::ReadMode::Lenient)?;
            if !r.skipped.is_empty() {
                ctx.notes.push(format!(
                    "IMU: {} lines of {} skipped (first: line {})",
                    r.skipped.len(),
                    path.display(),
                    r.skipped[0].line
                ));
            }
            let mtx = body_from_imu(ctx, &m.imu, Matrix3::identity())?;
            let imu = increments_into_body(&r.records, &mtx, offset_s);
            let rate = m.imu.rate_hz.unwrap_or_else(|| median_rate(&imu));
            Ok((imu, TimeBase::UNKNOWN_WEEK, rate, ImuClock::NotAClock, ImuIncrementSpan::SampleInterval))
        }
        ImuFormat::Novatel => {
            let log = egi_novatel::read_file(&path)?;
            let mut notes = Vec::new();
            let d =
                crate::novatel_drive::drive_from_novatel(&log, &path, m.imu.rate_hz, &mut notes).map_err(
                    |e| match e {
                        LoadError::Unusable { msg, .. } => ctx.key("imu.rate_hz", msg),
                        other => ctx.key("imu.path", other.to_string()),
                    },
                )?;
            ctx.notes.extend(notes.into_iter().map(|n| format!("IMU: {n}")));
            if d.imu.is_empty() {
                return Err(ctx.key(
                    "imu.rate_hz",
                    format!("{}: no IMU samples (a CORRIMUDATA log needs imu.rate_hz)", path.display()),
                ));
            }
            let mtx = body_from_imu(ctx, &m.imu, Matrix3::identity())?;
            let imu = increments_into_body(&d.imu, &mtx, offset_s);
            Ok((imu, TimeBase::GpsAbsolute, d.meta.imu_rate_hz, ImuClock::NotAClock, d.meta.imu_increment_span))
        }
        ImuFormat::Ros1Bag | ImuFormat::Ros2Bag => {
            let bag = read_bag(ctx, &path, m, format == ImuFormat::Ros1Bag, "imu")?;
            let rows: Vec<SensorRow> = bag
                .imu
                .iter()
                .map(|r| SensorRow {
                    t: gpstime::gps_from_unix_s(r.t_s) - offset_s,
                    gyro: r.gyro_rad_s,
                    accel: r.accel_m_s2,
                })
                .collect();
            ctx.notes.push(format!(
                "IMU: {} messages of {} (ROS time taken as UNIX time, to GPS through the leap-second table)",
                rows.len(),
                bag.imu_topic.as_deref().unwrap_or("?")
            ));
            // REP-103: the message frame is forward-left-up
            let flu_to_frd = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
            let mtx = body_from_imu(ctx, &m.imu, flu_to_frd)?;
            let grid = m.imu.rate_hz.map(|r| 1.0 / r);
            let (imu, rate) = increments_from_rows(&rows, false, grid, &mtx, &mut ctx.notes, "IMU");
            Ok((imu, TimeBase::GpsAbsolute, rate, ImuClock::NotAClock, ImuIncrementSpan::StampInterval))
        }
    }
}

/// Increments already on their intervals (KF-GINS, NovAtel), rotated into the body frame, their
/// stamps moved earlier by the known delay.
fn increments_into_body(samples: &[ImuSample], m: &Matrix3<f64>, offset_s: f64) -> Vec<ImuSample> {
    samples
        .iter()
        .map(|s| ImuSample {
            t_s: s.t_s - offset_s,
            dtheta_rad: (m * Vector3::from(s.dtheta_rad)).into(),
            dvel_m_s: (m * Vector3::from(s.dvel_m_s)).into(),
        })
        .collect()
}

fn median_rate(imu: &[ImuSample]) -> f64 {
    let mut d: Vec<f64> = imu.windows(2).map(|w| w[1].t_s - w[0].t_s).filter(|d| *d > 0.0).collect();
    d.sort_by(|a, b| a.total_cmp(b));
    d.get(d.len() / 2).map(|m| 1.0 / m).unwrap_or(0.0)
}

fn read_bag(
    ctx: &mut Ctx,
    path: &Path,
    m: &Manifest,
    ros1: bool,
    section: &str,
) -> Result<egi_datasets::ros_bag::RosBagData, ManifestError> {
    use egi_datasets::ros_bag;
    let topics = ros_bag::RosTopics { imu: m.imu.topic.clone(), gnss: m.gnss.topic.clone() };
    let bag = if ros1 { ros_bag::read_ros1_bag(path, &topics)? } else { ros_bag::read_ros2_mcap_raw(path, &topics)? };
    for (offset, msg) in bag.report.problems.iter().take(20) {
        ctx.notes.push(match offset {
            Some(o) => format!("{section}: {} byte {o}: {msg}", path.display()),
            None => format!("{section}: {}: {msg}", path.display()),
        });
    }
    if bag.report.problems.len() > 20 {
        ctx.notes.push(format!("{section}: … and {} more problems", bag.report.problems.len() - 20));
    }
    Ok(bag)
}

fn read_gnss(
    ctx: &mut Ctx,
    m: &Manifest,
    format: GnssFormat,
    imu_clock: &ImuClock,
) -> Result<(Vec<GnssFix>, TimeBase), ManifestError> {
    let path = ctx.existing("gnss.path", &m.gnss.path)?;
    let csv_only = [
        ("gnss.columns", m.gnss.columns.is_some()),
        ("gnss.time", m.gnss.time.is_some()),
        ("gnss.time_scale", m.gnss.time_scale.is_some()),
        ("gnss.std_m", m.gnss.std_m.is_some()),
        ("gnss.fix_on_change", m.gnss.fix_on_change),
        ("gnss.solution", m.gnss.solution.is_some()),
    ];
    if format != GnssFormat::Csv {
        for (k, set) in csv_only {
            if set {
                return Err(ctx.key(k, format!("only for format = \"csv\" (this GNSS is {})", m.gnss.format)));
            }
        }
    }
    let only_nmea = [("gnss.date", m.gnss.date.is_some()), ("gnss.uere_m", m.gnss.uere_m.is_some())];
    if format != GnssFormat::Nmea {
        for (k, set) in only_nmea {
            if set {
                return Err(ctx.key(k, format!("only for format = \"nmea\" (this GNSS is {})", m.gnss.format)));
            }
        }
    }
    match format {
        GnssFormat::Csv => read_gnss_csv(ctx, m, &path, imu_clock),
        GnssFormat::RtklibPos => {
            let (pos, report) = rtklib_pos::read_rtklib_pos(&path)?;
            report_notes(ctx, "GNSS", &report);
            let recs = pos.records;
            let mut out = Vec::with_capacity(recs.len());
            let mut unknown_q = 0usize;
            for r in &recs {
                match rtklib_pos::solution_type(r.q) {
                    Some(solution) => out.push(GnssFix {
                        t_s: r.t_gps_s,
                        lat_rad: r.lat_rad,
                        lon_rad: r.lon_rad,
                        h_m: r.h_m,
                        std_ned_m: r.std_ned_m,
                        solution,
                    }),
                    None => unknown_q += 1,
                }
            }
            if unknown_q > 0 {
                ctx.notes
                    .push(format!("GNSS: {unknown_q} epochs with a quality flag that is not a position fix skipped"));
            }
            Ok((out, TimeBase::GpsAbsolute))
        }
        GnssFormat::Nmea => {
            let date = match &m.gnss.date {
                Some(d) => {
                    Some(parse_date(d).ok_or_else(|| ctx.key("gnss.date", format!("{d:?}: expected YYYY-MM-DD")))?)
                }
                None => None,
            };
            let uere = m.gnss.uere_m.unwrap_or(nmea::DEFAULT_UERE_M);
            if !(uere.is_finite() && uere > 0.0) {
                return Err(ctx.key("gnss.uere_m", format!("{uere}: expected a positive σ in m")));
            }
            let (nm, report) = nmea::read_nmea(&path, &nmea::NmeaOptions { date, uere_m: uere })?;
            let fixes = nm.fixes;
            report_notes(ctx, "GNSS", &report);
            let hdop = fixes.iter().filter(|f| f.sigma_source == nmea::SigmaSource::Hdop).count();
            if hdop > 0 {
                ctx.notes.push(format!("GNSS: {hdop} fixes without GST: σ = HDOP × {uere} m (gnss.uere_m)"));
            }
            Ok((
                fixes
                    .iter()
                    .map(|f| GnssFix {
                        t_s: f.t_gps_s,
                        lat_rad: f.lat_rad,
                        lon_rad: f.lon_rad,
                        h_m: f.h_m,
                        std_ned_m: f.std_ned_m,
                        solution: f.solution,
                    })
                    .collect(),
                TimeBase::GpsAbsolute,
            ))
        }
        GnssFormat::KfGins => {
            let r = egi_datasets::kfgins::read_gnss(&path, egi_datasets::kfgins::ReadMode::Lenient)?;
            if !r.skipped.is_empty() {
                ctx.notes.push(format!(
                    "GNSS: {} lines of {} skipped (first: line {})",
                    r.skipped.len(),
                    path.display(),
                    r.skipped[0].line
                ));
            }
            Ok((r.records, TimeBase::UNKNOWN_WEEK))
        }
        GnssFormat::Novatel => {
            let log = egi_novatel::read_file(&path)?;
            let c = log.gnss_fixes(egi_novatel::convert::GnssSource::Auto);
            for (reason, n) in c.skip_counts() {
                ctx.notes.push(format!("GNSS: skipped {n} position messages: {reason}"));
            }
            if c.items.is_empty() {
                let why: Vec<String> = c.skip_counts().into_iter().map(|(r, n)| format!("{n} × {r}")).collect();
                return Err(ctx.key(
                    "gnss.path",
                    format!(
                        "{}: no GNSS position fix (BESTGNSSPOS preferred, else BESTPOS){}",
                        path.display(),
                        if why.is_empty() { String::new() } else { format!(": {}", why.join("; ")) }
                    ),
                ));
            }
            Ok((c.items, TimeBase::GpsAbsolute))
        }
        GnssFormat::Ros1Bag | GnssFormat::Ros2Bag => {
            let bag = read_bag(ctx, &path, m, format == GnssFormat::Ros1Bag, "gnss")?;
            let (mut no_fix, mut no_cov) = (0usize, 0usize);
            let mut out = Vec::new();
            for f in &bag.fixes {
                if f.status < 0 {
                    no_fix += 1;
                    continue;
                }
                let cov = [f.cov_enu[0], f.cov_enu[4], f.cov_enu[8]];
                let std_ned_m = if f.cov_type == 0 || cov.iter().any(|c| !(c.is_finite() && *c > 0.0)) {
                    no_cov += 1;
                    [5.0, 5.0, 10.0]
                } else {
                    [cov[1].sqrt(), cov[0].sqrt(), cov[2].sqrt()]
                };
                let solution = match f.status {
                    2 if std_ned_m[0].hypot(std_ned_m[1]) < 0.05 => SolutionType::RtkFixed,
                    2 => SolutionType::RtkFloat,
                    1 => SolutionType::Dgnss,
                    _ => SolutionType::Single,
                };
                out.push(GnssFix {
                    t_s: gpstime::gps_from_unix_s(f.t_s),
                    lat_rad: f.lat_deg * DEG,
                    lon_rad: f.lon_deg * DEG,
                    h_m: f.alt_m,
                    std_ned_m,
                    solution,
                });
            }
            ctx.notes.push(format!(
                "GNSS: {} NavSatFix messages of {} (status 2 → RTK fixed below 5 cm σ else float, 1 → DGNSS, 0 → single; altitude taken as ellipsoidal)",
                out.len(),
                bag.fix_topic.as_deref().unwrap_or("?")
            ));
            if no_fix > 0 {
                ctx.notes.push(format!("GNSS: {no_fix} messages with status −1 (no fix) skipped"));
            }
            if no_cov > 0 {
                ctx.notes.push(format!("GNSS: {no_cov} fixes without a covariance: σ = 5 m horizontal, 10 m vertical"));
            }
            Ok((out, TimeBase::GpsAbsolute))
        }
    }
}

/// `[gnss] format = "csv"`: the columns, the time base (a logger clock goes through the IMU's
/// time tags, or stays a shared clock), σ from the file or `std_m`, `fix_on_change`.
fn read_gnss_csv(
    ctx: &mut Ctx,
    m: &Manifest,
    path: &Path,
    imu_clock: &ImuClock,
) -> Result<(Vec<GnssFix>, TimeBase), ManifestError> {
    let shares = gnss_shares_imu_file(ctx, m);
    let columns = match (&m.gnss.columns, shares) {
        (Some(c), _) => c.clone(),
        (None, true) => m.imu.columns.clone().unwrap_or_default(),
        (None, false) => {
            return Err(ctx.key(
                "gnss.columns",
                "a GNSS CSV needs its columns, e.g. [\"t\", \"lat_deg\", \"lon_deg\", \"height_m\"]",
            ))
        }
    };
    let time_word = gnss_time_word(ctx, m).ok_or_else(|| {
        ctx.key("gnss.time", "a GNSS CSV needs its time base: gps-sow, gps-week-sow, unix-s, clock-s or clock-ms")
    })?;
    let time = csv_imu::TimeColumns::parse(time_word).map_err(|e| ctx.key("gnss.time", e))?;
    let scale_given = m.gnss.time_scale.or(if shares && m.gnss.time.is_none() { m.imu.time_scale } else { None });
    let scale = time_scale(ctx, "gnss.time_scale", time_word, scale_given)?;
    let spec = csv_gnss::CsvGnssSpec { columns, time, time_scale: scale, fix_on_change: m.gnss.fix_on_change };
    let (csv, report) = csv_gnss::read_csv_gnss(path, &spec)?;
    report_notes(ctx, "GNSS", &report);
    if m.gnss.fix_on_change {
        ctx.notes.push(format!(
            "GNSS: {} fixes where the position changed; {} rows repeated the fix before them (gnss.fix_on_change)",
            csv.rows.len(),
            csv.repeated_rows
        ));
        let mut d: Vec<f64> = csv.rows.windows(2).map(|w| w[1].t - w[0].t).collect();
        d.sort_by(f64::total_cmp);
        if let (Some(median), Some(longest)) = (d.get(d.len() / 2), d.last()) {
            if *longest > 5.0 * median && *longest > 1.0 {
                ctx.notes.push(format!(
                    "GNSS: the longest time between changed fixes is {longest:.1} s (median {median:.2} s): a receiver that stands still can repeat its position, and those epochs are not fixes here"
                ));
            }
        }
    } else if csv.repeated_rows * 2 > csv.rows.len() {
        ctx.notes.push(format!(
            "GNSS: WARNING: {} of {} rows repeat the position of the row before: a sample-and-hold log? (set gnss.fix_on_change = true to keep only the rows where the fix changed)",
            csv.repeated_rows,
            csv.rows.len()
        ));
    }
    if csv.rows_without_fix > 0 {
        ctx.notes.push(format!("GNSS: {} rows without a position skipped", csv.rows_without_fix));
    }
    let has_std = csv.rows.first().is_some_and(|r| r.std_ned_m.is_some());
    let std_ned_m = match m.gnss.std_m {
        Some(_) if has_std => {
            return Err(ctx.key("gnss.std_m", "the file has σ columns (std_n_m, std_e_m, std_u_m): leave std_m out"))
        }
        Some([n, e, u]) => {
            if [n, e, u].iter().any(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(ctx.key("gnss.std_m", format!("[{n}, {e}, {u}]: expected three positive σ in m")));
            }
            ctx.notes.push(format!("GNSS: σ north/east/up = {n}/{e}/{u} m for every fix (gnss.std_m)"));
            [n, e, u]
        }
        None if has_std || csv.rows.is_empty() => [f64::NAN; 3],
        None => {
            return Err(ctx.key(
                "gnss.std_m",
                "the CSV has no σ columns (std_n_m, std_e_m, std_u_m): give the fixes' σ north, east, up in m, e.g. std_m = [0.02, 0.02, 0.05]",
            ))
        }
    };
    let solution = match &m.gnss.solution {
        Some(name) => *SolutionType::ALL.iter().find(|t| t.name() == name).ok_or_else(|| {
            ctx.key("gnss.solution", format!("{name:?}: expected rtk-fixed, rtk-float, dgnss or single"))
        })?,
        None => {
            ctx.notes.push("GNSS: the CSV gives no solution type: every fix taken as single (gnss.solution)".into());
            SolutionType::Single
        }
    };
    let (map, kind): (Box<dyn Fn(f64) -> f64>, TimeBase) = match (time, imu_clock) {
        (csv_imu::TimeColumns::ClockS | csv_imu::TimeColumns::ClockMs, ImuClock::Tagged(tag, t0, t1)) => {
            ctx.notes.push("GNSS time: the logger clock mapped to GPS time through the IMU's time tags (imu.time_tags)".into());
            (Box::new(tag.map_linear(*t0, *t1)), TimeBase::GpsAbsolute)
        }
        (csv_imu::TimeColumns::ClockS | csv_imu::TimeColumns::ClockMs, ImuClock::Untagged) => {
            (Box::new(|t| t), TimeBase::UNKNOWN_WEEK)
        }
        (csv_imu::TimeColumns::ClockS | csv_imu::TimeColumns::ClockMs, ImuClock::NotAClock) => {
            return Err(ctx.key(
                "gnss.time",
                format!("{time_word:?} is a logger clock, but the IMU is not stamped by one: a GNSS clock is only read on the IMU's clock (imu.time = \"clock-s\" or \"clock-ms\", with or without imu.time_tags)"),
            ))
        }
        (csv_imu::TimeColumns::UnixS, _) => (Box::new(gpstime::gps_from_unix_s), TimeBase::GpsAbsolute),
        (csv_imu::TimeColumns::GpsWeekSow, _) => (Box::new(|t| t), TimeBase::GpsAbsolute),
        (csv_imu::TimeColumns::GpsSow, _) => (Box::new(|t| t), TimeBase::UNKNOWN_WEEK),
    };
    let fixes = csv
        .rows
        .iter()
        .map(|r| GnssFix {
            t_s: map(r.t),
            lat_rad: r.lat_rad,
            lon_rad: r.lon_rad,
            h_m: r.h_m,
            std_ned_m: match r.std_ned_m {
                Some(s) => s,
                None => std_ned_m,
            },
            solution,
        })
        .collect();
    Ok((fixes, kind))
}

fn read_reference(ctx: &mut Ctx, r: &ReferenceSection) -> Result<(Vec<NavState>, TimeBase), ManifestError> {
    let path = ctx.existing("reference.path", &r.path)?;
    match r.format.as_str() {
        "kf-gins-nav" => {
            // seconds of the week in its first column, or of an unknown week where that is 0
            let rr = egi_datasets::kfgins::read_nav_timed(&path, egi_datasets::kfgins::ReadMode::Strict)?;
            Ok((rr.report.records, rr.time_base))
        }
        "novatel" => {
            let log = egi_novatel::read_file(&path)?;
            let c = log.nav_states(egi_novatel::convert::NavSource::Auto);
            for (reason, n) in c.skip_counts() {
                ctx.notes.push(format!("reference: skipped {n} INS messages: {reason}"));
            }
            if c.items.is_empty() {
                return Err(ctx.key("reference.path", format!("{}: no INSPVA/INSPVAS/INSPVAX solution", path.display())));
            }
            Ok((c.items, TimeBase::GpsAbsolute))
        }
        "csv" => {
            let columns = r.columns.clone().ok_or_else(|| {
                ctx.key("reference.columns", "a pose CSV needs its columns, e.g. [\"week\", \"t\", \"x_ecef_m\", …, \"qz\"]")
            })?;
            let time_word = r.time.as_deref().ok_or_else(|| {
                ctx.key("reference.time", "a pose CSV needs its time base: gps-sow, gps-week-sow or unix-s")
            })?;
            let time = csv_imu::TimeColumns::parse(time_word).map_err(|e| ctx.key("reference.time", e))?;
            let (map, base): (fn(f64) -> f64, TimeBase) = match time {
                csv_imu::TimeColumns::GpsWeekSow => (|t| t, TimeBase::GpsAbsolute),
                csv_imu::TimeColumns::GpsSow => (|t| t, TimeBase::UNKNOWN_WEEK),
                csv_imu::TimeColumns::UnixS => (gpstime::gps_from_unix_s, TimeBase::GpsAbsolute),
                csv_imu::TimeColumns::ClockS | csv_imu::TimeColumns::ClockMs => {
                    return Err(ctx.key(
                        "reference.time",
                        format!("{time_word:?} is a logger clock: a reference must be stamped in GPS time (gps-sow, gps-week-sow) or UNIX time (unix-s)"),
                    ))
                }
            };
            let scale = time_scale(ctx, "reference.time_scale", time_word, r.time_scale)?;
            let spec = csv_pose::CsvPoseSpec { columns, time, time_scale: scale };
            let (mut poses, report) = csv_pose::read_csv_pose(&path, &spec)?;
            report_notes(ctx, "reference", &report);
            poses.iter_mut().for_each(|n| n.t_s = map(n.t_s));
            Ok((poses, base))
        }
        "rtklib-pos" => Err(ctx.key(
            "reference.format",
            "an RTKLIB solution has no attitude: give it as the GNSS (the outage objective scores against withheld fixes), or a kf-gins-nav / novatel reference",
        )),
        other => Err(ctx.key("reference.format", format!("{other:?}: expected kf-gins-nav, novatel or csv"))),
    }
}

fn parse_date(s: &str) -> Option<(i32, u32, u32)> {
    let mut it = s.split('-');
    let y = it.next()?.parse().ok()?;
    let m = it.next()?.parse().ok()?;
    let d = it.next()?.parse().ok()?;
    (it.next().is_none() && (1..=12).contains(&m) && (1..=31).contains(&d)).then_some((y, m, d))
}

#[cfg(test)]
mod axis_tests {
    use super::matrix_from_axes;

    /// The axis letters give the matrix whose columns are the sensor axes in the body frame:
    /// `frd`/`ned` the identity, `flu` REP-103's forward-left-up, `rfu`/`enu` a quarter turn.
    #[test]
    fn axis_letters_give_the_rotation_whose_columns_are_the_sensor_axes() {
        let id = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert_eq!(matrix_from_axes("frd").unwrap(), id);
        assert_eq!(matrix_from_axes("NED").unwrap(), id);
        assert_eq!(matrix_from_axes("flu").unwrap(), [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]);
        let rfu = matrix_from_axes("rfu").unwrap();
        assert_eq!(rfu, [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]);
        assert_eq!(matrix_from_axes("enu").unwrap(), rfu);
        // a sensor x along the body's right: v_body = M·(1, 0, 0) is (0, 1, 0)
        assert_eq!([rfu[0][0], rfu[1][0], rfu[2][0]], [0.0, 1.0, 0.0]);
        assert!(matrix_from_axes("ffd").unwrap_err().contains("same vehicle axis"));
        assert!(matrix_from_axes("fxd").unwrap_err().contains("three axis letters"));
        assert!(matrix_from_axes("fr").unwrap_err().contains("three axis letters"));
    }
}

#[cfg(test)]
mod time_base_tests {
    use super::one_time_base;
    use egi_datasets::TimeBase;

    const W: f64 = 604_800.0;
    const ABS: TimeBase = TimeBase::GpsAbsolute;
    const SOW: TimeBase = TimeBase::UNKNOWN_WEEK;
    fn week(w: u32) -> TimeBase {
        TimeBase::SecondsOfWeek { week: Some(w) }
    }

    /// The drive's base and each source's shift into it, for IMU, GNSS and reference.
    #[test]
    fn sources_on_different_clocks_get_one_time_base() {
        let mut notes = Vec::new();
        // all absolute, or all of an unknown week: nothing to do, nothing said
        let t = 2017.0 * W + 456_300.0;
        assert_eq!(one_time_base([ABS, ABS, ABS], [Some(t), Some(t), None], &mut notes), (ABS, [0.0; 3]));
        assert_eq!(
            one_time_base([SOW, SOW, ABS], [Some(456_300.0), Some(456_300.0), None], &mut notes),
            (SOW, [0.0; 3])
        );
        assert!(notes.is_empty(), "{notes:?}");
        // KF-GINS files with a reference .nav that gives its week: the drive learns the week
        let (b, o) =
            one_time_base([SOW, SOW, week(2017)], [Some(456_300.0), Some(456_300.0), Some(456_300.0)], &mut notes);
        assert_eq!((b, o), (week(2017), [0.0; 3]));
        // absolute IMU and GNSS, a reference with weeks: all absolute
        let (b, o) = one_time_base([ABS, ABS, week(2017)], [Some(t), Some(t), Some(456_300.0)], &mut notes);
        assert_eq!((b, o), (ABS, [0.0, 0.0, 2017.0 * W]));
        // absolute GNSS, IMU of an unknown week: seconds of the GNSS's week, the GNSS shifted by
        // whole weeks (not wrapped epoch by epoch: a drive across a rollover keeps its order)
        let (b, o) = one_time_base([SOW, ABS, ABS], [Some(604_790.0), Some(2018.0 * W - 5.0), None], &mut notes);
        assert_eq!((b, o), (week(2017), [0.0, -2017.0 * W, 0.0]));
        assert!(notes.last().unwrap().contains("seconds of GPS week 2017 (the GNSS's week"), "{notes:?}");
        // a reference naming the week wins over the absolute sources' choice
        let (b, o) = one_time_base([SOW, ABS, week(2017)], [Some(456_300.0), Some(t), Some(456_300.0)], &mut notes);
        assert_eq!((b, o), (week(2017), [0.0, -2017.0 * W, 0.0]));
    }
}
