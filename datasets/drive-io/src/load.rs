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
use crate::static_learn::ThresholdMode;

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
    #[error(transparent)]
    StaticThresholds(#[from] crate::static_learn::LearnError),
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
/// GNSS σ as reported (learned from the fixes where the IMU is navigation grade), ZUPT/ZIHR
/// when static and NHC when moving (the paper's design), the antenna lever arm as measured, no
/// time offset.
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
    if p.imu_noise.gyro_bias_std_rad_s.iter().all(|&b| b <= egi_kernels::params::NAV_GRADE_GYRO_BIAS_MAX_RAD_S) {
        // a navigation-grade INS tells the fixes' own noise from its own error
        p.updates.gnss_std_learn_fixes = egi_kernels::params::GNSS_STD_LEARN_FIXES_NAV_GRADE;
    }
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
    scenario_drive_spec(&spec)
}

/// A simulated drive from a full spec (e.g. with `vibration` switched off), configured as
/// [`scenario_drive`] does: the data sheet, thresholds learned where the drive starts static.
pub fn scenario_drive_spec(spec: &SimSpec) -> Result<LoadedDrive, LoadError> {
    let drive = simulate(spec)?;
    let lever = drive.meta.lever_arm_body_m.unwrap_or([0.0; 3]);
    let preset = drive.meta.imu_preset.clone().unwrap_or_else(|| "imu1000-spec".into());
    let mut base = spec_sheet_params(&spec_sheet_name(&preset), lever);
    crate::static_learn::apply_threshold_mode(&drive, &mut base.static_detect, ThresholdMode::Auto)?;
    Ok(LoadedDrive {
        name: format!("{} (simulated)", spec.scenario),
        file: None,
        sha256: None,
        base,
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
    // a manifest applies its own `static_detect.thresholds`; every other kind learns where the
    // drive starts static (`static_learn::ThresholdMode::Auto`)
    let learn = ext != "toml";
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
    if learn {
        crate::static_learn::apply_threshold_mode(&ld.drive, &mut ld.base.static_detect, ThresholdMode::Auto)?;
    }
    if let Some(t) = truth {
        let r = kfgins::read_nav_timed(t, ReadMode::Strict)?;
        let mut states = r.report.records;
        notes.push(format!("truth from {}", t.display()));
        // onto the drive's clock: a truth with a week gives a drive of unknown week its week
        let to = ld.drive.time_base();
        let to_t0 = ld.drive.imu.first().map(|s| s.t_s).or(ld.drive.gnss.first().map(|f| f.t_s));
        if let (Some(from_t0), Some(to_t0)) = (states.first().map(|s| s.t_s), to_t0) {
            let a = egi_datasets::timebase::align(r.time_base, from_t0, to, to_t0);
            if a.offset_s != 0.0 {
                for s in &mut states {
                    s.t_s += a.offset_s;
                }
            }
            notes.extend(a.note("the truth", "the drive", r.time_base, to));
            ld.drive.meta.time_base = Some(a.base);
        }
        ld.drive.truth = states;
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
    } else if u.gnss_judged() {
        on.push(format!(
            "GNSS judgment (IGG-III on the NIS: full weight ≤ {}, excluded > {}, {}way back after {})",
            u.gnss_robust_k0_chi2,
            u.gnss_robust_k1_chi2,
            if u.gnss_robust_way_back_bounded { "bounded " } else { "" },
            u.gnss_robust_way_back_n
        ));
        if u.gnss_fault_step_chi2 > 0.0 {
            on.push(format!(
                "its fault track (a step in the fixes beyond χ² {}: excluded until back, {} m of drift or {} s)",
                u.gnss_fault_step_chi2, u.gnss_fault_drift_m, u.gnss_fault_max_s
            ));
        }
    }
    if u.gnss_std_learn_fixes > 0.0 {
        on.push(format!(
            "the fixes' own noise learned per solution type over {} fixes (σ scale and lag-1 correlation)",
            u.gnss_std_learn_fixes
        ));
    }
    if u.gnss_multipath_std_scale > 0.0 && u.gnss_multipath_tau_s > 0.0 {
        on.push(format!(
            "the fixes' Gauss-Markov error as a state (σ {} × the fix's horizontal σ, τ {} s)",
            u.gnss_multipath_std_scale, u.gnss_multipath_tau_s
        ));
    }
    on.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use egi_datasets::TimeBase;

    /// A short simulated drive written as KF-GINS files (seconds of an unknown week) into a
    /// fresh folder; returns the folder, the YAML and the truth file.
    fn kf_gins_files(name: &str) -> (PathBuf, PathBuf, PathBuf) {
        let dir = std::env::temp_dir().join(format!("egi-drive-io-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut spec = SimSpec::preset("open-sky");
        spec.duration_override_s = Some(20.0);
        let d = simulate(&spec).unwrap();
        let init = egi_kernels::InitialState::with_kf_gins_demo_std(d.truth[0]);
        let f = kfgins::write_drive(&dir, &d, &init, &egi_kernels::ImuNoise::kf_gins_demo(), [0.0; 3], None).unwrap();
        (dir, f.yaml, f.truth.unwrap())
    }

    #[test]
    fn a_kf_gins_drive_takes_the_gps_week_of_its_truth() {
        let (dir, yaml, truth) = kf_gins_files("truth-week");
        let ld = load_drive(&yaml, None).unwrap();
        assert_eq!(ld.drive.time_base(), TimeBase::UNKNOWN_WEEK, "KF-GINS files name no week");
        // the same truth with the week in its first column
        let text = std::fs::read_to_string(&truth).unwrap();
        let with_week: String = text.lines().map(|l| format!("2017{}\n", l.strip_prefix('0').unwrap())).collect();
        let tw = dir.join("truth-2017.nav");
        std::fs::write(&tw, with_week).unwrap();
        let ld_w = load_drive(&yaml, Some(&tw)).unwrap();
        assert_eq!(ld_w.drive.time_base(), TimeBase::SecondsOfWeek { week: Some(2017) });
        assert!(ld_w.notes.iter().any(|n| n.contains("now counts seconds of GPS week 2017")), "{:?}", ld_w.notes);
        let plain = load_drive(&yaml, Some(&truth)).unwrap();
        assert_eq!(plain.drive.time_base(), TimeBase::UNKNOWN_WEEK);
        assert_eq!(ld_w.drive.truth, plain.drive.truth, "the truth on the drive's clock, unshifted");
        assert_eq!(ld_w.drive.imu, ld.drive.imu);
        // a truth in absolute GPS seconds (week 0, egi before it wrote weeks) lines up too: the
        // week is the truth's own
        let abs: Vec<egi_kernels::NavState> =
            plain.drive.truth.iter().map(|s| egi_kernels::NavState { t_s: s.t_s + 2017.0 * 604_800.0, ..*s }).collect();
        let ta = dir.join("truth-abs.nav");
        kfgins::write_nav(&ta, &abs).unwrap();
        let ld_a = load_drive(&yaml, Some(&ta)).unwrap();
        assert_eq!(ld_a.drive.time_base(), TimeBase::SecondsOfWeek { week: Some(2017) });
        for (a, b) in ld_a.drive.truth.iter().zip(&plain.drive.truth) {
            assert!((a.t_s - b.t_s).abs() < 1e-6, "{} vs {}", a.t_s, b.t_s);
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
