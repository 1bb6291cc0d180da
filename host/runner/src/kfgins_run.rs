//! `egi run --kf-gins CONFIG.yaml`: do what KF-GINS does with that YAML — read its IMU and GNSS
//! files, start from its initial state over [starttime, endtime], and write
//! `KF_GINS_Navresult.nav`, `KF_GINS_IMU_ERR.txt` and `KF_GINS_STD.txt` into `outputpath`,
//! one line per IMU epoch. Output formatting runs on a second thread, fed in chunks.

use std::path::{Path, PathBuf};
use std::sync::mpsc;

use egi_datasets::kfgins::{KfGinsError, KfGinsOutputs};
use egi_kernels::state::N_STATES;
use egi_kernels::FilterParams;

use crate::run::{run_instance, InitSpec, PrepareError, PreparedDrive, RunOptions};

#[derive(Debug, thiserror::Error)]
pub enum KfGinsRunError {
    #[error(transparent)]
    KfGins(#[from] KfGinsError),
    #[error("{}: {error}", .path.display())]
    Prepare { path: PathBuf, error: PrepareError },
    #[error(transparent)]
    Load(#[from] egi_drive_io::kfgins_load::KfGinsLoadError),
    #[error("output writer thread failed: {0}")]
    Writer(String),
}

/// What a KF-GINS run did.
#[derive(Clone, Debug)]
pub struct KfGinsRunSummary {
    pub imu_samples: usize,
    pub gnss_fixes: usize,
    pub epochs_written: [usize; 3],
    pub gnss_updates: u64,
    pub gnss_rejected: u64,
    pub output_dir: PathBuf,
    pub diverged: Option<String>,
    pub skipped_imu: u64,
}

/// One output epoch, in SI units.
#[derive(Clone, Copy)]
struct Epoch {
    t_s: f64,
    pos: [f64; 3],
    vel: [f64; 3],
    rpy: [f64; 3],
    errs: [[f64; 3]; 4],
    std: [f64; N_STATES],
}

/// Run the KF-GINS drop-in. `params` overrides the YAML's noise when given (e.g. a tuned config).
pub fn run_kf_gins(
    config_path: &Path,
    params_override: Option<FilterParams>,
) -> Result<KfGinsRunSummary, KfGinsRunError> {
    let (cfg, drive, yaml_params) = egi_drive_io::kfgins_load::load(config_path)?;
    let params = params_override.unwrap_or(yaml_params);
    let prepared = PreparedDrive::new(&drive, &params, &InitSpec::Explicit(cfg.initial_state()))
        .map_err(|error| KfGinsRunError::Prepare { path: config_path.to_path_buf(), error })?;
    let paths = cfg.resolved_paths()?;
    // KF-GINS's input files name no week: week column 0, the seconds of week as read
    let outputs = KfGinsOutputs::create_in(&paths.output_dir, drive.time_base())?;

    const CHUNK: usize = 4096;
    let (tx, rx) = mpsc::sync_channel::<Vec<Epoch>>(8);
    let writer = std::thread::spawn(move || -> Result<[usize; 3], KfGinsError> {
        let mut out = outputs;
        for chunk in rx {
            for e in chunk {
                out.nav.write_epoch(e.t_s, e.pos, e.vel, e.rpy)?;
                out.imu_err.write_epoch(e.t_s, e.errs[0], e.errs[1], e.errs[2], e.errs[3])?;
                out.std.write_epoch_state_std(e.t_s, &e.std)?;
            }
        }
        out.finish()
    });
    let mut buf = Vec::with_capacity(CHUNK);
    let mut send_failed = false;
    let opts = RunOptions { eval_every_n: 0, ..RunOptions::default() };
    let mut skipped = 0;
    let metrics = run_instance(&prepared, &params, &opts, &mut |f| {
        let n = f.nominal();
        let rpy = egi_kernels::rot::euler_from_quat(&n.ned_from_body);
        let e = f.imu_errors();
        buf.push(Epoch {
            t_s: f.time_s(),
            pos: [n.lat_rad, n.lon_rad, n.h_m],
            vel: n.vel_ned_m_s.into(),
            rpy,
            errs: [e.gyro_bias_rad_s.into(), e.accel_bias_m_s2.into(), e.gyro_scale.into(), e.accel_scale.into()],
            std: f.std_dev(),
        });
        skipped = f.stats.imu_duplicate + f.stats.imu_backward;
        if buf.len() == CHUNK && !send_failed {
            send_failed = tx.send(std::mem::replace(&mut buf, Vec::with_capacity(CHUNK))).is_err();
        }
    });
    if !buf.is_empty() && !send_failed {
        let _ = tx.send(buf);
    }
    drop(tx);
    let written = writer.join().map_err(|_| KfGinsRunError::Writer("panicked".into()))??;
    Ok(KfGinsRunSummary {
        imu_samples: drive.imu.len(),
        gnss_fixes: drive.gnss.len(),
        epochs_written: written,
        gnss_updates: metrics.gnss.count,
        gnss_rejected: metrics.gnss.rejected,
        output_dir: paths.output_dir,
        diverged: metrics.diverged.map(|d| format!("{} at step {} (t = {:.3} s)", d.reason.name(), d.step, d.t_s)),
        skipped_imu: skipped,
    })
}
