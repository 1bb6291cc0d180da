//! KF-GINS YAML configuration (`kf-gins.yaml`): reading, conversion to our SI types, writing.
//!
//! Field names and units are KF-GINS's: degrees, deg/h, mGal, ppm, deg/√h, m/s/√h, hours.
//! Relative paths are relative to the working directory of the process, as in KF-GINS (not to
//! the YAML's folder).
//!
//! The writer writes every field in the type KF-GINS's loader reads it as (from the documented
//! template): `imudatalen` and `imudatarate` integers, `starttime`/`endtime` and the
//! `imunoise.corrtime` floats, every vector a list of three floats, paths quoted strings. Our
//! reader is more lenient: it reads `imudatarate: 200` and `imudatarate: 200.0` alike.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use egi_kernels::params::{DEG, HOUR_S, MGAL, PPM};
use egi_kernels::{FilterParams, ImuNoise, InitialState, NavState};
use serde::Deserialize;

use super::error::KfGinsError;
use super::output::{IMU_ERR_FILE, NAV_RESULT_FILE, STD_FILE};

/// The `imunoise` block, KF-GINS units.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct KfGinsImuNoise {
    /// Angular random walk, deg/√h.
    pub arw: [f64; 3],
    /// Velocity random walk, m/s/√h.
    pub vrw: [f64; 3],
    /// Gyro bias σ, deg/h.
    pub gbstd: [f64; 3],
    /// Accelerometer bias σ, mGal.
    pub abstd: [f64; 3],
    /// Gyro scale factor σ, ppm.
    pub gsstd: [f64; 3],
    /// Accelerometer scale factor σ, ppm.
    pub asstd: [f64; 3],
    /// Gauss-Markov correlation time of all four groups, hours.
    pub corrtime: f64,
}

/// A KF-GINS configuration, field by field, in KF-GINS units.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct KfGinsConfig {
    pub imupath: String,
    pub gnsspath: String,
    pub outputpath: String,
    /// Columns of the IMU file (only the first 7 are used).
    pub imudatalen: usize,
    /// IMU sample rate, Hz. Read from an integer or a float; KF-GINS reads an integer, so the
    /// writer writes it as one and refuses a rate that is not a whole number of Hz.
    pub imudatarate: f64,
    /// Start of processing, GPS seconds of week.
    pub starttime: f64,
    /// End of processing, GPS seconds of week; negative (KF-GINS: -1) = to the end of the IMU file.
    pub endtime: f64,
    /// Latitude deg, longitude deg, height m.
    pub initpos: [f64; 3],
    /// Velocity north, east, down, m/s.
    pub initvel: [f64; 3],
    /// Roll, pitch, yaw, deg.
    pub initatt: [f64; 3],
    /// deg/h.
    pub initgyrbias: [f64; 3],
    /// mGal.
    pub initaccbias: [f64; 3],
    /// ppm.
    pub initgyrscale: [f64; 3],
    /// ppm.
    pub initaccscale: [f64; 3],
    /// m, north/east/down.
    pub initposstd: [f64; 3],
    /// m/s, north/east/down.
    pub initvelstd: [f64; 3],
    /// deg, roll/pitch/yaw.
    pub initattstd: [f64; 3],
    /// deg/h; absent = `imunoise.gbstd`.
    #[serde(default)]
    pub initbgstd: Option<[f64; 3]>,
    /// mGal; absent = `imunoise.abstd`.
    #[serde(default)]
    pub initbastd: Option<[f64; 3]>,
    /// ppm; absent = `imunoise.gsstd`.
    #[serde(default)]
    pub initsgstd: Option<[f64; 3]>,
    /// ppm; absent = `imunoise.asstd`.
    #[serde(default)]
    pub initsastd: Option<[f64; 3]>,
    pub imunoise: KfGinsImuNoise,
    /// GNSS antenna lever arm, body frame forward-right-down, m.
    pub antlever: [f64; 3],
    /// Keys of the YAML that KF-GINS does not know (top level and in `imunoise`, the latter as
    /// `imunoise.KEY`): they are ignored, and listed here so a caller can warn about typos.
    #[serde(skip)]
    pub unknown_fields: Vec<String>,
}

/// The files a configuration refers to, resolved against a base folder.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct KfGinsPaths {
    pub imu: PathBuf,
    pub gnss: PathBuf,
    pub output_dir: PathBuf,
    pub nav_result: PathBuf,
    pub imu_err: PathBuf,
    pub std: PathBuf,
}

const TOP_FIELDS: [&str; 23] = [
    "imupath",
    "gnsspath",
    "outputpath",
    "imudatalen",
    "imudatarate",
    "starttime",
    "endtime",
    "initpos",
    "initvel",
    "initatt",
    "initgyrbias",
    "initaccbias",
    "initgyrscale",
    "initaccscale",
    "initposstd",
    "initvelstd",
    "initattstd",
    "initbgstd",
    "initbastd",
    "initsgstd",
    "initsastd",
    "imunoise",
    "antlever",
];
const NOISE_FIELDS: [&str; 7] = ["arw", "vrw", "gbstd", "abstd", "gsstd", "asstd", "corrtime"];

fn unknown_keys(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let Ok(serde_yaml::Value::Mapping(map)) = serde_yaml::from_str::<serde_yaml::Value>(text) else {
        return out;
    };
    let top: BTreeSet<&str> = TOP_FIELDS.into_iter().collect();
    for (k, v) in &map {
        let key = k.as_str().map(str::to_string).unwrap_or_else(|| format!("{k:?}"));
        if !top.contains(key.as_str()) {
            out.push(key.clone());
        }
        if key == "imunoise" {
            if let serde_yaml::Value::Mapping(noise) = v {
                for nk in noise.keys() {
                    let nkey = nk.as_str().map(str::to_string).unwrap_or_else(|| format!("{nk:?}"));
                    if !NOISE_FIELDS.contains(&nkey.as_str()) {
                        out.push(format!("imunoise.{nkey}"));
                    }
                }
            }
        }
    }
    out
}

impl KfGinsConfig {
    /// Read and check a KF-GINS YAML file. A missing or mistyped field is an error that names
    /// the field, the file, and (from serde_yaml) the line and column; numbers must be finite,
    /// σ and noise values non-negative, `imudatalen` 7 to 16, `imudatarate` and `corrtime`
    /// positive. See [`KfGinsConfig::validate_for_run`] for the checks a run adds.
    pub fn from_path(path: impl AsRef<Path>) -> Result<Self, KfGinsError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| KfGinsError::io(path, e))?;
        Self::from_yaml_str(&text, path)
    }

    /// As [`KfGinsConfig::from_path`], from text; `path` is used in messages only.
    pub fn from_yaml_str(text: &str, path: impl AsRef<Path>) -> Result<Self, KfGinsError> {
        let path = path.as_ref();
        let mut cfg: KfGinsConfig = serde_yaml::from_str(text)
            .map_err(|e| KfGinsError::Yaml { path: path.to_path_buf(), message: e.to_string() })?;
        cfg.unknown_fields = unknown_keys(text);
        for f in &cfg.unknown_fields {
            tracing::warn!("{}: unknown field `{f}` ignored (as KF-GINS does)", path.display());
        }
        cfg.check_values(path)?;
        Ok(cfg)
    }

    fn check_values(&self, path: &Path) -> Result<(), KfGinsError> {
        let bad = |field: &str, message: String| KfGinsError::ConfigValue {
            path: path.to_path_buf(),
            field: field.to_string(),
            message,
        };
        let finite = |field: &str, v: &[f64]| -> Result<(), KfGinsError> {
            match v.iter().find(|x| !x.is_finite()) {
                Some(x) => Err(bad(field, format!("{x} is not a finite number"))),
                None => Ok(()),
            }
        };
        let non_negative = |field: &str, v: &[f64]| -> Result<(), KfGinsError> {
            finite(field, v)?;
            match v.iter().find(|x| **x < 0.0) {
                Some(x) => Err(bad(field, format!("{x} is negative; a σ must be >= 0"))),
                None => Ok(()),
            }
        };
        if !(7..=16).contains(&self.imudatalen) {
            return Err(bad("imudatalen", format!("{}: must be between 7 and 16", self.imudatalen)));
        }
        finite("imudatarate", &[self.imudatarate])?;
        if self.imudatarate <= 0.0 {
            return Err(bad("imudatarate", format!("{} Hz: must be positive", self.imudatarate)));
        }
        finite("starttime", &[self.starttime])?;
        finite("endtime", &[self.endtime])?;
        finite("initpos", &self.initpos)?;
        if !(-90.0..=90.0).contains(&self.initpos[0]) {
            return Err(bad("initpos", format!("latitude {} deg outside -90..90", self.initpos[0])));
        }
        for (field, v) in [
            ("initvel", &self.initvel),
            ("initatt", &self.initatt),
            ("initgyrbias", &self.initgyrbias),
            ("initaccbias", &self.initaccbias),
            ("initgyrscale", &self.initgyrscale),
            ("initaccscale", &self.initaccscale),
            ("antlever", &self.antlever),
        ] {
            finite(field, v)?;
        }
        for (field, v) in [
            ("initposstd", Some(&self.initposstd)),
            ("initvelstd", Some(&self.initvelstd)),
            ("initattstd", Some(&self.initattstd)),
            ("initbgstd", self.initbgstd.as_ref()),
            ("initbastd", self.initbastd.as_ref()),
            ("initsgstd", self.initsgstd.as_ref()),
            ("initsastd", self.initsastd.as_ref()),
            ("imunoise.arw", Some(&self.imunoise.arw)),
            ("imunoise.vrw", Some(&self.imunoise.vrw)),
            ("imunoise.gbstd", Some(&self.imunoise.gbstd)),
            ("imunoise.abstd", Some(&self.imunoise.abstd)),
            ("imunoise.gsstd", Some(&self.imunoise.gsstd)),
            ("imunoise.asstd", Some(&self.imunoise.asstd)),
        ] {
            if let Some(v) = v {
                non_negative(field, v)?;
            }
        }
        finite("imunoise.corrtime", &[self.imunoise.corrtime])?;
        if self.imunoise.corrtime <= 0.0 {
            return Err(bad("imunoise.corrtime", format!("{} h: must be positive", self.imunoise.corrtime)));
        }
        Ok(())
    }

    /// The checks a run needs beyond parsing (the generic template fails them): non-empty
    /// paths, and `endtime` negative (to the end) or after `starttime`. `path` is the YAML's
    /// path, for messages.
    pub fn validate_for_run(&self, path: impl AsRef<Path>) -> Result<(), KfGinsError> {
        let path = path.as_ref();
        let bad = |field: &str, message: &str| KfGinsError::ConfigValue {
            path: path.to_path_buf(),
            field: field.to_string(),
            message: message.to_string(),
        };
        for (field, v) in [("imupath", &self.imupath), ("gnsspath", &self.gnsspath), ("outputpath", &self.outputpath)] {
            if v.trim().is_empty() {
                return Err(bad(field, "is empty"));
            }
        }
        if self.endtime >= 0.0 && self.endtime <= self.starttime {
            return Err(bad(
                "endtime",
                &format!(
                    "{} s is not after starttime {} s (use -1 for the end of the IMU file)",
                    self.endtime, self.starttime
                ),
            ));
        }
        Ok(())
    }

    /// Paths resolved against the current working directory (KF-GINS's behaviour).
    pub fn resolved_paths(&self) -> Result<KfGinsPaths, KfGinsError> {
        let cwd = std::env::current_dir().map_err(|e| KfGinsError::io(".", e))?;
        Ok(self.resolved_paths_from(&cwd))
    }

    /// Paths resolved against `base` (absolute paths in the YAML are kept as they are).
    pub fn resolved_paths_from(&self, base: &Path) -> KfGinsPaths {
        let output_dir = base.join(&self.outputpath);
        KfGinsPaths {
            imu: base.join(&self.imupath),
            gnss: base.join(&self.gnsspath),
            nav_result: output_dir.join(NAV_RESULT_FILE),
            imu_err: output_dir.join(IMU_ERR_FILE),
            std: output_dir.join(STD_FILE),
            output_dir,
        }
    }

    /// This configuration with `imupath`, `gnsspath` and `outputpath` made absolute: each is
    /// resolved against `base` exactly as [`KfGinsConfig::resolved_paths_from`] resolves it
    /// (an absolute path is kept), then made absolute (against the working directory, if `base`
    /// itself is relative) with `.` components dropped; `..` and symbolic links are kept as
    /// written. Fails for an empty path (nothing to resolve) or a result that is not UTF-8;
    /// `yaml` is the configuration's file, for messages. KF-GINS resolves relative paths
    /// against the folder it is started from: a YAML with absolute paths runs from anywhere.
    pub fn with_absolute_paths_from(&self, base: &Path, yaml: impl AsRef<Path>) -> Result<Self, KfGinsError> {
        let yaml = yaml.as_ref();
        let mut cfg = self.clone();
        for (field, value) in
            [("imupath", &mut cfg.imupath), ("gnsspath", &mut cfg.gnsspath), ("outputpath", &mut cfg.outputpath)]
        {
            let bad = |message: String| KfGinsError::ConfigValue {
                path: yaml.to_path_buf(),
                field: field.to_string(),
                message,
            };
            if value.trim().is_empty() {
                return Err(bad("is empty; there is no path to make absolute".into()));
            }
            let joined = base.join(value.as_str());
            let abs = std::path::absolute(&joined).map_err(|e| KfGinsError::io(&joined, e))?;
            *value = abs.to_str().ok_or_else(|| bad(format!("{} is not valid UTF-8", abs.display())))?.to_string();
        }
        Ok(cfg)
    }

    /// [`KfGinsConfig::with_absolute_paths_from`] the current working directory: the paths as
    /// [`KfGinsConfig::resolved_paths`] (and `egi run --kf-gins`, and KF-GINS started here)
    /// resolve them.
    pub fn with_absolute_paths(&self, yaml: impl AsRef<Path>) -> Result<Self, KfGinsError> {
        let cwd = std::env::current_dir().map_err(|e| KfGinsError::io(".", e))?;
        self.with_absolute_paths_from(&cwd, yaml)
    }

    /// `imudatarate` as the integer KF-GINS reads; an error naming the field (and `path`) when
    /// the rate is not a positive whole number of Hz that fits a 32-bit integer.
    pub fn imudatarate_whole_hz(&self, path: impl AsRef<Path>) -> Result<i32, KfGinsError> {
        let r = self.imudatarate;
        if r.is_finite() && r > 0.0 && r.fract() == 0.0 && r <= i32::MAX as f64 {
            Ok(r as i32)
        } else {
            Err(KfGinsError::ConfigValue {
                path: path.as_ref().to_path_buf(),
                field: "imudatarate".into(),
                message: format!(
                    "{r} Hz is not a positive whole number of Hz; KF-GINS reads the IMU rate as an integer"
                ),
            })
        }
    }

    /// Start of processing, s.
    pub fn start_time_s(&self) -> f64 {
        self.starttime
    }

    /// End of processing, s; `None` = to the end of the IMU file (`endtime` negative).
    pub fn end_time_s(&self) -> Option<f64> {
        (self.endtime >= 0.0).then_some(self.endtime)
    }

    /// The IMU sample interval, s.
    pub fn imu_dt_s(&self) -> f64 {
        1.0 / self.imudatarate
    }

    /// The initial state in SI units (time = `starttime`).
    pub fn initial_state(&self) -> InitialState {
        let m = |a: [f64; 3], k: f64| a.map(|x| x * k);
        InitialState {
            nav: NavState {
                t_s: self.starttime,
                lat_rad: self.initpos[0].to_radians(),
                lon_rad: self.initpos[1].to_radians(),
                h_m: self.initpos[2],
                vel_ned_m_s: self.initvel,
                rpy_rad: self.initatt.map(f64::to_radians),
            },
            pos_std_ned_m: self.initposstd,
            vel_std_ned_m_s: self.initvelstd,
            att_std_rad: self.initattstd.map(f64::to_radians),
            gyro_bias_rad_s: m(self.initgyrbias, DEG / HOUR_S),
            accel_bias_m_s2: m(self.initaccbias, MGAL),
            gyro_scale: m(self.initgyrscale, PPM),
            accel_scale: m(self.initaccscale, PPM),
            gyro_bias_std_rad_s: self.initbgstd.map(|a| m(a, DEG / HOUR_S)),
            accel_bias_std_m_s2: self.initbastd.map(|a| m(a, MGAL)),
            gyro_scale_std: self.initsgstd.map(|a| m(a, PPM)),
            accel_scale_std: self.initsastd.map(|a| m(a, PPM)),
        }
    }

    /// The IMU noise model in SI units.
    pub fn imu_noise(&self) -> ImuNoise {
        let n = &self.imunoise;
        ImuNoise::from_kf_gins_units(n.arw, n.vrw, n.gbstd, n.abstd, n.gsstd, n.asstd, n.corrtime)
    }

    /// GNSS antenna lever arm, body frame, m.
    pub fn lever_arm_body_m(&self) -> [f64; 3] {
        self.antlever
    }

    /// Filter parameters for a KF-GINS run: this noise model and lever arm, every other
    /// setting at its default (GNSS position updates only, as KF-GINS).
    pub fn filter_params(&self) -> FilterParams {
        FilterParams { imu_noise: self.imu_noise(), lever_arm_body_m: self.antlever, ..FilterParams::default() }
    }

    /// Build a configuration from our SI types (for writing a ready `kf-gins.yaml` next to a
    /// simulated drive). `end_time_s: None` writes `endtime: -1`. Fails when the four
    /// correlation times of `noise` differ (KF-GINS has only one).
    #[allow(clippy::too_many_arguments)]
    pub fn from_si(
        imupath: &str,
        gnsspath: &str,
        outputpath: &str,
        imu_rate_hz: f64,
        start_time_s: f64,
        end_time_s: Option<f64>,
        init: &InitialState,
        noise: &ImuNoise,
        lever_arm_body_m: [f64; 3],
    ) -> Result<Self, KfGinsError> {
        let c = noise.corr_time_s;
        if c.iter().any(|t| *t <= 0.0) {
            return Err(KfGinsError::ConfigValue {
                path: PathBuf::from("kf-gins.yaml"),
                field: "imunoise.corrtime".into(),
                message: format!(
                    "KF-GINS models every bias as Gauss-Markov; the noise model has a random-walk bias (correlation times {c:?} s, < 0 = random walk)"
                ),
            });
        }
        if c.iter().any(|t| *t != c[0]) {
            return Err(KfGinsError::ConfigValue {
                path: PathBuf::from("kf-gins.yaml"),
                field: "imunoise.corrtime".into(),
                message: format!("KF-GINS has one correlation time; the noise model has {c:?} s"),
            });
        }
        let m = |a: [f64; 3], k: f64| a.map(|x| x / k);
        Ok(KfGinsConfig {
            imupath: imupath.to_string(),
            gnsspath: gnsspath.to_string(),
            outputpath: outputpath.to_string(),
            imudatalen: 7,
            imudatarate: imu_rate_hz,
            starttime: start_time_s,
            endtime: end_time_s.unwrap_or(-1.0),
            initpos: [init.nav.lat_rad.to_degrees(), init.nav.lon_rad.to_degrees(), init.nav.h_m],
            initvel: init.nav.vel_ned_m_s,
            initatt: init.nav.rpy_rad.map(f64::to_degrees),
            initgyrbias: m(init.gyro_bias_rad_s, DEG / HOUR_S),
            initaccbias: m(init.accel_bias_m_s2, MGAL),
            initgyrscale: m(init.gyro_scale, PPM),
            initaccscale: m(init.accel_scale, PPM),
            initposstd: init.pos_std_ned_m,
            initvelstd: init.vel_std_ned_m_s,
            initattstd: init.att_std_rad.map(f64::to_degrees),
            initbgstd: init.gyro_bias_std_rad_s.map(|a| m(a, DEG / HOUR_S)),
            initbastd: init.accel_bias_std_m_s2.map(|a| m(a, MGAL)),
            initsgstd: init.gyro_scale_std.map(|a| m(a, PPM)),
            initsastd: init.accel_scale_std.map(|a| m(a, PPM)),
            imunoise: KfGinsImuNoise {
                arw: m(noise.arw_rad_sqrt_s, DEG / 60.0),
                vrw: m(noise.vrw_m_s_sqrt_s, 1.0 / 60.0),
                gbstd: m(noise.gyro_bias_std_rad_s, DEG / HOUR_S),
                abstd: m(noise.accel_bias_std_m_s2, MGAL),
                gsstd: m(noise.gyro_scale_std, PPM),
                asstd: m(noise.accel_scale_std, PPM),
                corrtime: c[0] / HOUR_S,
            },
            antlever: lever_arm_body_m,
            unknown_fields: Vec::new(),
        })
    }

    /// The configuration as KF-GINS YAML, with units in comments, each field in the type
    /// KF-GINS's loader reads: `imudatalen` and `imudatarate` integers, the other numbers
    /// floats in shortest exact decimal form (so parsing the text gives the same configuration),
    /// paths quoted strings. Fails when `imudatarate` is not a whole number of Hz (see
    /// [`KfGinsConfig::imudatarate_whole_hz`]); the error names `kf-gins.yaml` as the file (see
    /// [`KfGinsConfig::to_yaml_string_for`]).
    pub fn to_yaml_string(&self) -> Result<String, KfGinsError> {
        self.to_yaml_string_for("kf-gins.yaml")
    }

    /// As [`KfGinsConfig::to_yaml_string`]; `path` is used in error messages only.
    pub fn to_yaml_string_for(&self, path: impl AsRef<Path>) -> Result<String, KfGinsError> {
        let rate_hz = self.imudatarate_whole_hz(path)?;
        let mut s = String::new();
        let arr = |a: &[f64; 3]| format!("[ {}, {}, {} ]", num(a[0]), num(a[1]), num(a[2]));
        s.push_str("# KF-GINS configuration file (written by egi-workbench)\n\n");
        let _ = writeln!(s, "imupath: {}", quote(&self.imupath));
        let _ = writeln!(s, "gnsspath: {}", quote(&self.gnsspath));
        let _ = writeln!(s, "outputpath: {}\n", quote(&self.outputpath));
        let _ = writeln!(s, "# IMU data columns, only the first seven are used");
        let _ = writeln!(s, "imudatalen: {}", self.imudatalen);
        let _ = writeln!(s, "# IMU data rate [Hz]");
        let _ = writeln!(s, "imudatarate: {rate_hz}\n");
        let _ = writeln!(s, "# processing interval [s]; endtime -1 = to the end of the IMU file");
        let _ = writeln!(s, "starttime: {}", num(self.starttime));
        let _ = writeln!(s, "endtime: {}\n", num(self.endtime));
        let _ = writeln!(s, "initpos: {}    # [deg, deg, m]", arr(&self.initpos));
        let _ = writeln!(s, "initvel: {}    # [m/s, m/s, m/s] north, east, down", arr(&self.initvel));
        let _ = writeln!(s, "initatt: {}    # [deg] roll, pitch, yaw (ZYX)\n", arr(&self.initatt));
        let _ = writeln!(s, "initgyrbias: {}    # [deg/h]", arr(&self.initgyrbias));
        let _ = writeln!(s, "initaccbias: {}    # [mGal]", arr(&self.initaccbias));
        let _ = writeln!(s, "initgyrscale: {}    # [ppm]", arr(&self.initgyrscale));
        let _ = writeln!(s, "initaccscale: {}    # [ppm]\n", arr(&self.initaccscale));
        let _ = writeln!(s, "initposstd: {}    # [m] north, east, down", arr(&self.initposstd));
        let _ = writeln!(s, "initvelstd: {}    # [m/s]", arr(&self.initvelstd));
        let _ = writeln!(s, "initattstd: {}    # [deg]\n", arr(&self.initattstd));
        let opt = |s: &mut String, name: &str, v: &Option<[f64; 3]>, unit: &str| {
            let _ = match v {
                Some(a) => writeln!(s, "{name}: {}    # [{unit}]", arr(a)),
                None => writeln!(s, "# {name}: not set, defaults to the imunoise value [{unit}]"),
            };
        };
        opt(&mut s, "initbgstd", &self.initbgstd, "deg/h");
        opt(&mut s, "initbastd", &self.initbastd, "mGal");
        opt(&mut s, "initsgstd", &self.initsgstd, "ppm");
        opt(&mut s, "initsastd", &self.initsastd, "ppm");
        let n = &self.imunoise;
        s.push_str("\nimunoise:\n");
        let _ = writeln!(s, "  arw: {}    # [deg/sqrt(h)]", arr(&n.arw));
        let _ = writeln!(s, "  vrw: {}    # [m/s/sqrt(h)]", arr(&n.vrw));
        let _ = writeln!(s, "  gbstd: {}    # [deg/h]", arr(&n.gbstd));
        let _ = writeln!(s, "  abstd: {}    # [mGal]", arr(&n.abstd));
        let _ = writeln!(s, "  gsstd: {}    # [ppm]", arr(&n.gsstd));
        let _ = writeln!(s, "  asstd: {}    # [ppm]", arr(&n.asstd));
        let _ = writeln!(s, "  corrtime: {}    # [h]\n", num(n.corrtime));
        let _ = writeln!(s, "# antenna lever arm, forward, right, down in the IMU frame [m]");
        let _ = writeln!(s, "antlever: {}", arr(&self.antlever));
        Ok(s)
    }

    /// Write [`KfGinsConfig::to_yaml_string`] to `path` (nothing is written when it fails).
    pub fn write_to_path(&self, path: impl AsRef<Path>) -> Result<(), KfGinsError> {
        let path = path.as_ref();
        let text = self.to_yaml_string_for(path)?;
        std::fs::write(path, text).map_err(|e| KfGinsError::io(path, e))
    }
}

/// A YAML number: Rust's shortest round-trip form, always with a decimal point or exponent
/// so yaml-cpp and serde_yaml read it as a float (ints are fine for f64 fields too).
fn num(v: f64) -> String {
    let mut b = ryu::Buffer::new();
    let s = b.format(v);
    if s.contains('e') {
        // ryu writes e.g. "1e-7"; YAML 1.1 floats need a dot: "1.0e-7".
        if let Some((mant, exp)) = s.split_once('e') {
            let mant = if mant.contains('.') { mant.to_string() } else { format!("{mant}.0") };
            let exp = if exp.starts_with('-') { exp.to_string() } else { format!("+{exp}") };
            return format!("{mant}e{exp}");
        }
    }
    s.to_string()
}

/// A double-quoted YAML string.
fn quote(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            c if c.is_control() => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}
