//! Loading drives for `egi run`, `egi tune` and `egi inspect`: the built-in default drive, MCAP
//! drives, KF-GINS YAMLs (with an optional `.nav` truth), and NovAtel logs. Each comes with the
//! base filter parameters a user would start from and how to initialise the filter.

use std::path::{Path, PathBuf};

use egi_datasets::kfgins::{self, ReadMode};
use egi_datasets::presets;
use egi_datasets::sim::{simulate, SimSpec};
use egi_datasets::Drive;
use egi_kernels::align::FineAlignConfig;
use egi_kernels::params::DEG;
use egi_kernels::FilterParams;
use sha2::{Digest, Sha256};

use crate::init::InitSpec;

#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("{}: {source}", .path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error(transparent)]
    KfGins(#[from] egi_datasets::kfgins::KfGinsError),
    #[error(transparent)]
    KfGinsLoad(#[from] crate::kfgins_load::KfGinsLoadError),
    #[error(transparent)]
    Mcap(#[from] egi_datasets::mcap_drive::McapDriveError),
    #[error(transparent)]
    Sim(#[from] egi_datasets::sim::SimError),
    #[error(transparent)]
    Novatel(#[from] egi_novatel::NovatelError),
    #[error("{}: {msg}", .path.display())]
    Unusable { path: PathBuf, msg: String },
    #[error(transparent)]
    Manifest(#[from] crate::manifest::ManifestError),
}

/// What a user may say about a drive file besides its path.
#[derive(Clone, Debug, Default)]
pub struct LoadOptions<'a> {
    /// Truth (a KF-GINS `.nav`) replacing the drive's own.
    pub truth: Option<&'a Path>,
    /// The IMU rate of a NovAtel log whose IMU messages do not state it (CORRIMUDATA).
    pub imu_rate_hz: Option<f64>,
}

/// A drive with what the tools need besides its data.
#[derive(Clone, Debug)]
pub struct LoadedDrive {
    pub name: String,
    pub file: Option<PathBuf>,
    pub sha256: Option<String>,
    pub drive: Drive,
    /// The configuration a user would start from (the spec sheet, the KF-GINS YAML…).
    pub base: FilterParams,
    pub init: InitSpec,
    /// What was skipped while reading, for the user.
    pub notes: Vec<String>,
}

fn sha256_file(path: &Path) -> Result<String, LoadError> {
    let bytes = std::fs::read(path).map_err(|source| LoadError::Io { path: path.to_path_buf(), source })?;
    Ok(Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect())
}

/// The filter configuration a user would write from a data sheet: the preset's stated noise,
/// GNSS σ as reported, ZUPT/ZIHR when static and NHC when moving (the paper's design), the
/// antenna lever arm as measured, no time offset.
pub fn spec_sheet_params(preset: &str, lever_arm_body_m: [f64; 3]) -> FilterParams {
    let noise =
        presets::imu_preset(preset).map(|p| p.oracle_noise()).unwrap_or_else(egi_kernels::ImuNoise::kf_gins_demo);
    let mut p = FilterParams { imu_noise: noise, lever_arm_body_m, ..FilterParams::default() };
    p.updates.zupt_enabled = true;
    p.updates.zihr_enabled = true;
    p.updates.nhc_enabled = true;
    p.updates.zupt_std_m_s = 0.005;
    p.updates.zihr_std_rad = 0.005 * DEG;
    p.updates.nhc_std_m_s = 0.05;
    p
}

/// The built-in default drive: a simulated IMU1000/OEM7720 drive with an IMU delay the user
/// does not know (7.3 ms). The base configuration is the IMU1000 data sheet (Table 2).
pub fn default_drive(seed: Option<u64>) -> Result<LoadedDrive, LoadError> {
    let mut ld = scenario_drive("default", seed)?;
    ld.name = "default (simulated IMU1000/OEM7720)".into();
    Ok(ld)
}

/// A built-in simulator scenario (`egi_datasets::sim::SCENARIOS`, e.g. `kf-gins-track`) as a
/// drive, configured from the data sheet of its IMU (as a simulated `.mcap` is).
pub fn scenario_drive(scenario: &str, seed: Option<u64>) -> Result<LoadedDrive, LoadError> {
    let mut spec = SimSpec::preset(scenario);
    spec.seed = seed;
    let drive = simulate(&spec)?;
    let lever = drive.meta.lever_arm_body_m.unwrap_or([0.0; 3]);
    let preset = drive.meta.imu_preset.clone().unwrap_or_else(|| "imu1000-spec".into());
    Ok(LoadedDrive {
        name: format!("{scenario} (simulated)"),
        file: None,
        sha256: None,
        base: spec_sheet_params(&spec_sheet_name(&preset), lever),
        init: InitSpec::Auto(FineAlignConfig::default()),
        notes: vec![],
        drive,
    })
}

/// Load a drive file by its kind: `.toml` (a drive manifest), `.mcap` (our drives, else a ROS 2
/// bag), `.bag` (a ROS 1 bag), `.yaml`/`.yml` (KF-GINS config; truth from `truth` when given),
/// anything else is tried as a NovAtel log.
pub fn load_drive(path: &Path, truth: Option<&Path>) -> Result<LoadedDrive, LoadError> {
    load_drive_with(path, &LoadOptions { truth, ..LoadOptions::default() })
}

/// A bag read with the manifest defaults (busiest Imu and NavSatFix topics, REP-103 axes).
fn bag_drive(path: &Path, format: &str) -> Result<LoadedDrive, LoadError> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let text =
        format!("[imu]\npath = {name:?}\nformat = \"{format}\"\n[gnss]\npath = {name:?}\nformat = \"{format}\"\n");
    let m = crate::manifest::parse_manifest_str(&text, path)?;
    let mut ld = crate::manifest::compose(&m, path)?;
    ld.notes.insert(
        0,
        format!("{format} read with the defaults (no manifest): IMU axes as REP-103 forward-left-up, no lever arm, consumer-MEMS noise; write a drive manifest to set them"),
    );
    ld.name = path.display().to_string();
    Ok(ld)
}

/// `load_drive` with the options a user may give.
pub fn load_drive_with(path: &Path, opts: &LoadOptions) -> Result<LoadedDrive, LoadError> {
    let truth = opts.truth;
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let mut notes = Vec::new();
    let mut ld = match ext.as_str() {
        "toml" => crate::manifest::load_manifest(path)?,
        "bag" => bag_drive(path, "ros1-bag")?,
        "mcap" if !egi_datasets::mcap_drive::has_egi_metadata(path)? => bag_drive(path, "ros2-bag")?,
        "mcap" => {
            let drive = egi_datasets::mcap_drive::read_drive_mcap(path)?;
            // a recording (converted from a manifest or a bag): nobody knows its delay, and its
            // IMU may not gyrocompass
            let recorded = drive.meta.true_imu_delay_s.is_none() && drive.meta.sim.is_none();
            let lever = drive.meta.lever_arm_body_m.unwrap_or([0.0; 3]);
            let preset = drive.meta.imu_preset.clone().unwrap_or_else(|| "imu1000-spec".into());
            let mut base = spec_sheet_params(&spec_sheet_name(&preset), lever);
            if presets::imu_preset(&preset).is_none() {
                base.imu_noise = egi_kernels::ImuNoise::kf_gins_demo();
            }
            LoadedDrive {
                name: path.display().to_string(),
                file: Some(path.into()),
                sha256: None,
                drive,
                base,
                init: if recorded { InitSpec::recorded() } else { InitSpec::Auto(FineAlignConfig::default()) },
                notes: vec![],
            }
        }
        "yaml" | "yml" => {
            let (cfg, drive, base) = crate::kfgins_load::load(path)?;
            LoadedDrive {
                name: path.display().to_string(),
                file: Some(path.into()),
                sha256: None,
                drive,
                base,
                init: InitSpec::Explicit(cfg.initial_state()),
                notes: vec![],
            }
        }
        _ => {
            let log = egi_novatel::read_file(path)?;
            let drive = crate::novatel_drive::drive_from_novatel(&log, path, opts.imu_rate_hz, &mut notes)?;
            let base = FilterParams::default();
            LoadedDrive {
                name: path.display().to_string(),
                file: Some(path.into()),
                sha256: None,
                drive,
                base,
                init: InitSpec::Auto(FineAlignConfig::default()),
                notes: vec![],
            }
        }
    };
    if let Some(t) = truth {
        let r = kfgins::read_nav(t, ReadMode::Strict)?;
        ld.drive.truth = r.records;
        notes.push(format!("truth from {}", t.display()));
    }
    ld.sha256 = Some(sha256_file(path)?);
    ld.notes.extend(notes);
    Ok(ld)
}

/// The data-sheet preset that goes with a simulated preset (an Allan-measured IMU1000 is still
/// configured from its data sheet by a user who has not tuned it).
fn spec_sheet_name(preset: &str) -> String {
    match preset {
        "imu1000-allan" => "imu1000-spec".into(),
        p => p.into(),
    }
}

/// Which updates a configuration runs, in words (for the output of run and tune).
pub fn updates_on(p: &FilterParams) -> String {
    let u = &p.updates;
    let mut on = vec!["GNSS position".to_string()];
    if u.zupt_enabled {
        on.push(format!("ZUPT (σ {} m/s)", u.zupt_std_m_s));
    }
    if u.zihr_enabled {
        on.push(format!("ZIHR (σ {:.4}°)", u.zihr_std_rad.to_degrees()));
    }
    if u.nhc_enabled {
        on.push(format!("NHC (σ {} m/s above {} m/s)", u.nhc_std_m_s, u.nhc_min_speed_m_s));
    }
    if u.gnss_gate_chi2 > 0.0 {
        on.push(format!("GNSS χ² gate {}", u.gnss_gate_chi2));
    }
    on.join(", ")
}
