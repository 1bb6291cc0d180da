//! A KF-GINS YAML with the files it names as a drive (the reading half of the KF-GINS
//! drop-in; `egi run --kf-gins` runs it in `host/runner`).

use std::path::{Path, PathBuf};

use egi_datasets::kfgins::{self, KfGinsConfig, KfGinsError, ReadMode};
use egi_datasets::Drive;
use egi_kernels::FilterParams;

#[derive(Debug, thiserror::Error)]
pub enum KfGinsLoadError {
    #[error(transparent)]
    KfGins(#[from] KfGinsError),
    #[error("{path}: no IMU sample between starttime {start_s} s and endtime {end_s} s")]
    EmptyInterval { path: PathBuf, start_s: f64, end_s: f64 },
}

/// Read a KF-GINS YAML and everything it names, without running.
pub fn load(config_path: &Path) -> Result<(KfGinsConfig, Drive, FilterParams), KfGinsLoadError> {
    let cfg = KfGinsConfig::from_path(config_path)?;
    cfg.validate_for_run(config_path)?;
    let paths = cfg.resolved_paths()?;
    let imu = kfgins::read_imu(&paths.imu, ReadMode::Strict)?.records;
    let gnss = kfgins::read_gnss(&paths.gnss, ReadMode::Strict)?.records;
    let (start, end) = (cfg.start_time_s(), cfg.end_time_s().unwrap_or(f64::INFINITY));
    // keep one sample before the start (it defines the first interval)
    let first = imu.partition_point(|s| s.t_s < start).saturating_sub(1);
    let last = imu.partition_point(|s| s.t_s <= end);
    if last <= first + 1 {
        return Err(KfGinsLoadError::EmptyInterval { path: config_path.to_path_buf(), start_s: start, end_s: end });
    }
    // KF-GINS input files count seconds of a week they do not name
    let meta = egi_datasets::DriveMeta {
        time_base: Some(egi_datasets::TimeBase::UNKNOWN_WEEK),
        // KF-GINS IMU files hold the sensor's own increments
        imu_increment_span: egi_kernels::ImuIncrementSpan::SampleInterval,
        ..egi_datasets::DriveMeta::default()
    };
    let drive = Drive { imu: imu[first..last].to_vec(), gnss, meta, ..Drive::default() };
    Ok((cfg.clone(), drive, cfg.filter_params()))
}
