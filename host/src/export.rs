//! Writing a drive as a KF-GINS triplet (IMU text, GNSS text, truth `.nav`) plus a ready
//! `kf-gins.yaml`, so that any drive can be run through `egi run --kf-gins` or KF-GINS itself.

use std::path::{Path, PathBuf};

use egi_datasets::kfgins::{self, KfGinsConfig, KfGinsError};
use egi_datasets::Drive;
use egi_kernels::{ImuNoise, InitialState};

use crate::truth::TruthCursor;

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error(transparent)]
    KfGins(#[from] KfGinsError),
    #[error("{}: {source}", .path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("the drive has no truth at the requested start time {0:.3} s")]
    NoTruthAtStart(f64),
}

/// Files written by [`write_kf_gins_triplet`].
#[derive(Clone, Debug)]
pub struct TripletPaths {
    pub imu: PathBuf,
    pub gnss: PathBuf,
    pub truth: PathBuf,
    pub yaml: PathBuf,
}

/// Write `imu.txt`, `gnss.txt`, `truth.nav` and `kf-gins.yaml` into `dir`. The YAML starts at
/// `start_offset_s` after the first truth epoch, from the truth state there (with KF-GINS's
/// demo initial σ), with `noise` (the simulator's oracle noise when known) and the drive's
/// lever arm. Its paths are absolute, so it runs from any working directory.
pub fn write_kf_gins_triplet(
    drive: &Drive,
    dir: &Path,
    noise: &ImuNoise,
    start_offset_s: f64,
) -> Result<TripletPaths, ExportError> {
    let io = |e| ExportError::Io { path: dir.to_path_buf(), source: e };
    std::fs::create_dir_all(dir).map_err(io)?;
    let abs = dir.canonicalize().map_err(io)?;
    let p = TripletPaths {
        imu: abs.join("imu.txt"),
        gnss: abs.join("gnss.txt"),
        truth: abs.join("truth.nav"),
        yaml: abs.join("kf-gins.yaml"),
    };
    kfgins::write_imu(&p.imu, &drive.imu)?;
    kfgins::write_gnss(&p.gnss, &drive.gnss)?;
    kfgins::write_nav(&p.truth, &drive.truth)?;
    let t0 = drive.truth.first().map(|s| s.t_s).unwrap_or(0.0) + start_offset_s;
    let start = TruthCursor::new(&drive.truth, 1.0).at(t0).ok_or(ExportError::NoTruthAtStart(t0))?;
    let init = InitialState::with_kf_gins_demo_std(start);
    // KF-GINS has one correlation time: use the gyro-bias one for all four groups
    let mut n = *noise;
    n.corr_time_s = [noise.corr_time_s[0]; 4];
    let rate = drive.meta.imu_rate_hz.max(1.0);
    let out = abs.join("out");
    let cfg = KfGinsConfig::from_si(
        &p.imu.display().to_string(),
        &p.gnss.display().to_string(),
        &out.display().to_string(),
        rate,
        t0,
        None,
        &init,
        &n,
        drive.meta.lever_arm_body_m.unwrap_or([0.0; 3]),
    )?;
    cfg.write_to_path(&p.yaml)?;
    Ok(p)
}

/// What `export_to_kf_gins` wrote.
#[derive(Clone, Debug)]
pub struct KfGinsExport {
    pub yaml: PathBuf,
    pub shifted_imu: Option<PathBuf>,
    /// Settings KF-GINS cannot express (written as comments).
    pub not_expressible: Vec<String>,
}

/// `egi export BEST.toml --to kf-gins --base KF-GINS.yaml OUT.yaml`: the base YAML's paths and
/// initial state with the tuned noise and lever arm. What KF-GINS cannot express (the IMU time
/// offset, NHC, ZUPT, ZIHR, per-solution-type GNSS scales, the gate) is written as comments;
/// with `shifted_imu`, a copy of the base's IMU file with every time shifted by −τ is written
/// and the YAML points at it.
pub fn export_to_kf_gins(
    params: &egi_kernels::FilterParams,
    base_yaml: &Path,
    out_yaml: &Path,
    shifted_imu: Option<&Path>,
) -> Result<KfGinsExport, ExportError> {
    let mut cfg = KfGinsConfig::from_path(base_yaml)?;
    let n = &params.imu_noise;
    let m = |a: [f64; 3], k: f64| a.map(|x| x / k);
    use egi_kernels::params::DEG;
    use egi_kernels::params::{HOUR_S, MGAL, PPM};
    cfg.imunoise.arw = m(n.arw_rad_sqrt_s, DEG / 60.0);
    cfg.imunoise.vrw = m(n.vrw_m_s_sqrt_s, 1.0 / 60.0);
    cfg.imunoise.gbstd = m(n.gyro_bias_std_rad_s, DEG / HOUR_S);
    cfg.imunoise.abstd = m(n.accel_bias_std_m_s2, MGAL);
    cfg.imunoise.gsstd = m(n.gyro_scale_std, PPM);
    cfg.imunoise.asstd = m(n.accel_scale_std, PPM);
    cfg.imunoise.corrtime = n.corr_time_s[0] / HOUR_S;
    cfg.antlever = params.lever_arm_body_m;
    let u = &params.updates;
    let tau_ms = params.imu_time_offset_s * 1e3;
    let mut lost = Vec::new();
    if n.corr_time_s.iter().any(|t| *t != n.corr_time_s[0]) {
        lost.push(format!(
            "correlation times differ per group ({:?} h); KF-GINS has one: the gyro-bias one is used",
            n.corr_time_s.map(|t| t / HOUR_S)
        ));
    }
    if tau_ms != 0.0 {
        lost.push(match shifted_imu {
            Some(p) => format!("IMU time offset τ = {tau_ms:.4} ms: applied by shifting the IMU file ({})", p.display()),
            None => format!("IMU time offset τ = {tau_ms:.4} ms: not applied (KF-GINS has no time offset; export with a shifted IMU copy)"),
        });
    }
    if u.gnss_std_scale.iter().any(|s| *s != 1.0) {
        lost.push(format!("GNSS σ scale per solution type {:?} (fixed, float, dgnss, single): KF-GINS uses the file's σ as they are; multiply the σ columns to apply", u.gnss_std_scale));
    }
    if u.nhc_enabled {
        lost.push(format!("NHC σ {} m/s at {} Hz", u.nhc_std_m_s, u.nhc_rate_hz));
    }
    if u.zupt_enabled {
        lost.push(format!("ZUPT σ {} m/s", u.zupt_std_m_s));
    }
    if u.zihr_enabled {
        lost.push(format!("ZIHR σ {}°", u.zihr_std_rad.to_degrees()));
    }
    if u.gnss_gate_chi2 > 0.0 {
        lost.push(format!("χ² gate {} ({})", u.gnss_gate_chi2, if u.gnss_gate_inflate { "inflate" } else { "reject" }));
    }
    let shifted = if let (Some(p), true) = (shifted_imu, tau_ms != 0.0) {
        let src = cfg.resolved_paths()?.imu;
        let mut imu = kfgins::read_imu(&src, kfgins::ReadMode::Strict)?.records;
        for s in &mut imu {
            s.t_s -= params.imu_time_offset_s;
        }
        kfgins::write_imu(p, &imu)?;
        cfg.imupath = p.display().to_string();
        Some(p.to_path_buf())
    } else {
        None
    };
    let mut text = cfg.to_yaml_string();
    text.push_str("\n# Tuned by egi-workbench. Settings KF-GINS cannot express:\n");
    if lost.is_empty() {
        text.push_str("#   none\n");
    }
    for l in &lost {
        text.push_str(&format!("#   {l}\n"));
    }
    std::fs::write(out_yaml, text).map_err(|e| ExportError::Io { path: out_yaml.to_path_buf(), source: e })?;
    Ok(KfGinsExport { yaml: out_yaml.to_path_buf(), shifted_imu: shifted, not_expressible: lost })
}
