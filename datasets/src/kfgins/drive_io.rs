//! Whole drives in KF-GINS files: reading the inputs a configuration names, and writing a
//! drive as the KF-GINS text triplet (IMU, GNSS, truth) plus a ready `kf-gins.yaml`.

use std::path::{Path, PathBuf};

use egi_kernels::{GnssFix, ImuNoise, ImuSample, InitialState};

use super::config::{KfGinsConfig, KfGinsPaths};
use super::error::KfGinsError;
use super::gnss::{read_gnss_posvel, write_gnss, GnssPosVel};
use super::imu::{read_imu_columns, write_imu};
use super::nav::write_nav;
use super::text::{ReadMode, ReadReport};
use crate::drive::{Drive, DriveMeta};

/// The input files of a configuration, read.
#[derive(Clone, Debug)]
pub struct KfGinsInputs {
    pub paths: KfGinsPaths,
    /// All IMU records of the file (not trimmed to `starttime`/`endtime`: the runner decides).
    pub imu: ReadReport<ImuSample>,
    pub gnss: ReadReport<GnssPosVel>,
}

impl KfGinsInputs {
    /// The GNSS position fixes.
    pub fn gnss_fixes(&self) -> Vec<GnssFix> {
        self.gnss.records.iter().map(|r| r.fix).collect()
    }

    /// A drive with these IMU samples and GNSS fixes (no truth; metadata names the files).
    pub fn to_drive(&self, cfg: &KfGinsConfig) -> Drive {
        Drive {
            imu: self.imu.records.clone(),
            gnss: self.gnss_fixes(),
            meta: DriveMeta {
                scenario: self.paths.imu.display().to_string(),
                imu_rate_hz: cfg.imudatarate,
                notes: vec![
                    format!("KF-GINS IMU file {}", self.paths.imu.display()),
                    format!("KF-GINS GNSS file {}", self.paths.gnss.display()),
                ],
                // KF-GINS input files count seconds of a week they do not name
                time_base: Some(crate::TimeBase::UNKNOWN_WEEK),
                // KF-GINS IMU files hold the sensor's own increments
                imu_increment_span: egi_kernels::ImuIncrementSpan::SampleInterval,
                ..DriveMeta::default()
            },
            ..Drive::default()
        }
    }
}

impl KfGinsConfig {
    /// Read the IMU file (`imudatalen` columns) and the GNSS file, paths resolved against the
    /// current working directory as KF-GINS does.
    pub fn read_inputs(&self, mode: ReadMode) -> Result<KfGinsInputs, KfGinsError> {
        let paths = self.resolved_paths()?;
        self.read_inputs_at(paths, mode)
    }

    /// As [`KfGinsConfig::read_inputs`], with paths resolved by the caller.
    pub fn read_inputs_at(&self, paths: KfGinsPaths, mode: ReadMode) -> Result<KfGinsInputs, KfGinsError> {
        let imu = read_imu_columns(&paths.imu, self.imudatalen, mode)?;
        let gnss = read_gnss_posvel(&paths.gnss, mode)?;
        Ok(KfGinsInputs { paths, imu, gnss })
    }
}

/// The files [`write_drive`] wrote.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct KfGinsDriveFiles {
    pub imu: PathBuf,
    pub gnss: PathBuf,
    /// `None` when the drive has no truth.
    pub truth: Option<PathBuf>,
    pub yaml: PathBuf,
}

/// File names used by [`write_drive`].
pub const DRIVE_IMU_FILE: &str = "imu.txt";
pub const DRIVE_GNSS_FILE: &str = "gnss.txt";
pub const DRIVE_TRUTH_FILE: &str = "truth.nav";
pub const DRIVE_YAML_FILE: &str = "kf-gins.yaml";

/// Write a drive as KF-GINS files into `dir` (created if needed): `imu.txt` (7 columns),
/// `gnss.txt` (7 columns), `truth.nav` (when the drive has truth) and `kf-gins.yaml`, whose
/// paths are absolute (KF-GINS resolves relative paths against its working directory) and
/// whose output folder is `dir/kf-gins-out`. The IMU rate is the drive's
/// `meta.imu_rate_hz`; processing runs from `init.nav.t_s` to `end_time_s` (`None`: to the
/// end).
pub fn write_drive(
    dir: impl AsRef<Path>,
    drive: &Drive,
    init: &InitialState,
    noise: &ImuNoise,
    lever_arm_body_m: [f64; 3],
    end_time_s: Option<f64>,
) -> Result<KfGinsDriveFiles, KfGinsError> {
    let dir = dir.as_ref();
    std::fs::create_dir_all(dir).map_err(|e| KfGinsError::io(dir, e))?;
    let dir = std::fs::canonicalize(dir).map_err(|e| KfGinsError::io(dir, e))?;
    let imu = dir.join(DRIVE_IMU_FILE);
    let gnss = dir.join(DRIVE_GNSS_FILE);
    let yaml = dir.join(DRIVE_YAML_FILE);
    write_imu(&imu, &drive.imu)?;
    write_gnss(&gnss, &drive.gnss)?;
    let truth = if drive.truth.is_empty() {
        None
    } else {
        let p = dir.join(DRIVE_TRUTH_FILE);
        write_nav(&p, &drive.truth)?;
        Some(p)
    };
    let text = |p: &Path| {
        p.to_str().map(str::to_string).ok_or_else(|| KfGinsError::ConfigValue {
            path: yaml.clone(),
            field: "imupath".into(),
            message: format!("{} is not valid UTF-8", p.display()),
        })
    };
    let cfg = KfGinsConfig::from_si(
        &text(&imu)?,
        &text(&gnss)?,
        &text(&dir.join("kf-gins-out"))?,
        drive.meta.imu_rate_hz,
        init.nav.t_s,
        end_time_s,
        init,
        noise,
        lever_arm_body_m,
    )?;
    cfg.write_to_path(&yaml)?;
    Ok(KfGinsDriveFiles { imu, gnss, truth, yaml })
}
