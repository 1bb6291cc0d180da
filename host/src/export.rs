//! Writing a drive as a KF-GINS triplet (IMU text, GNSS text, truth `.nav`) plus a ready
//! `kf-gins.yaml`, so that any drive can be run through `egi run --kf-gins` or KF-GINS itself.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use egi_datasets::kfgins::{self, KfGinsConfig, KfGinsError};
use egi_datasets::Drive;
use egi_drive_io::truth::TruthCursor;
use egi_kernels::{ImuNoise, InitialState, SolutionType};

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error(transparent)]
    KfGins(#[from] KfGinsError),
    #[error("{}: {source}", .path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("the drive has no truth at the requested start time {0:.3} s")]
    NoTruthAtStart(f64),
    /// A file the base YAML names does not exist where its path resolves to.
    #[error(
        "{}: `{field}` {written:?} resolves to {}, which is not a file (relative paths are resolved against the working directory, as `egi run --kf-gins` and KF-GINS resolve them: run from the folder they are relative to, or make them absolute)",
        .yaml.display(),
        .resolved.display()
    )]
    MissingInput { yaml: PathBuf, field: &'static str, written: String, resolved: PathBuf },
    /// A copy would overwrite the file it is made from.
    #[error("{}: the {what} copy would overwrite its source; give another path", .path.display())]
    CopyOverSource { what: &'static str, path: PathBuf },
    /// A tuned setting cannot be applied to a file copy.
    #[error("{0}")]
    Invalid(String),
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
    /// The GNSS copy with scaled σ (`--scaled-gnss`).
    pub scaled_gnss: Option<ScaledGnss>,
    /// Settings KF-GINS cannot express (written as comments).
    pub not_expressible: Vec<String>,
}

/// A copy of a KF-GINS GNSS file with the σ our filter would use: see [`write_scaled_gnss`].
#[derive(Clone, Debug, PartialEq)]
pub struct ScaledGnss {
    /// The copy (absolute).
    pub path: PathBuf,
    /// The file it was made from.
    pub source: PathBuf,
    /// Per solution type that occurs: the scale applied and the number of fixes. A KF-GINS
    /// GNSS file has no solution type and our reader takes every fix as RTK-fixed, so this is
    /// `[(RtkFixed, the RTK-fixed scale, all fixes)]`.
    pub scales: Vec<(SolutionType, f64, usize)>,
    /// The σ floor applied before the scale, m.
    pub floor_m: f64,
    /// Position σ values (of 3 per fix) that were below the floor and raised to it.
    pub floored: usize,
}

impl ScaledGnss {
    /// One line for the CLI and the YAML comment.
    pub fn describe(&self) -> String {
        let scales: Vec<String> =
            self.scales.iter().map(|(t, s, n)| format!("{} scale {s} ({n} fixes)", solution_name(*t))).collect();
        let all_fixed = self.scales.iter().all(|(t, _, _)| *t == SolutionType::RtkFixed);
        format!(
            "GNSS σ: {}, after the σ floor {} m ({} σ values raised to it), applied to the σ columns of {} (a copy of {}){}",
            scales.join(", "),
            self.floor_m,
            self.floored,
            self.path.display(),
            self.source.display(),
            if all_fixed {
                "; a KF-GINS GNSS file has no solution type and our reader takes every fix as RTK-fixed, so the RTK-fixed scale is the one used"
            } else {
                ""
            }
        )
    }
}

fn solution_name(t: SolutionType) -> &'static str {
    match t {
        SolutionType::RtkFixed => "RTK-fixed",
        SolutionType::RtkFloat => "RTK-float",
        SolutionType::Dgnss => "DGNSS",
        SolutionType::Single => "single",
    }
}

/// Write a copy of the KF-GINS GNSS file `src` to `dst` with every position σ replaced by
/// what our filter uses for it: `max(σ, floor_m) × scale[solution type]`, the solution type
/// being the one our reader assigns (RTK-fixed for every fix of a KF-GINS file). Only the
/// three σ columns change: the other columns (time, position, and the velocity and its σ of a
/// 13-column file) are copied as the very same text, so they read back bit for bit; each new σ
/// is written in shortest exact form (no exponent). Comment and blank lines are not copied. The source is
/// read strictly first (a bad line is an error).
pub fn write_scaled_gnss(
    src: &Path,
    dst: &Path,
    scale: &[f64; SolutionType::COUNT],
    floor_m: f64,
) -> Result<ScaledGnss, ExportError> {
    if let Some((i, s)) = scale.iter().enumerate().find(|(_, s)| !(s.is_finite() && **s > 0.0)) {
        return Err(ExportError::Invalid(format!(
            "GNSS σ scale {s} for {} is not a positive number",
            solution_name(SolutionType::ALL[i])
        )));
    }
    if !(floor_m.is_finite() && floor_m >= 0.0) {
        return Err(ExportError::Invalid(format!("GNSS σ floor {floor_m} m is not a number >= 0")));
    }
    let records = kfgins::read_gnss_posvel(src, kfgins::ReadMode::Strict)?.records;
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |e| ExportError::Io { path, source: e }
    };
    let text = std::fs::read_to_string(src).map_err(io(src))?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    let mut out = String::with_capacity(text.len() + text.len() / 8);
    let mut counts = [0usize; SolutionType::COUNT];
    let mut floored = 0;
    let mut k = 0;
    for line in text.lines() {
        let t = line.trim_start();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let rec = records
            .get(k)
            .ok_or_else(|| ExportError::Invalid(format!("{}: more data lines than records", src.display())))?;
        k += 1;
        let ti = rec.fix.solution.index();
        counts[ti] += 1;
        for (c, tok) in t.split_whitespace().enumerate() {
            if c > 0 {
                out.push(' ');
            }
            if (4..7).contains(&c) {
                let sigma = rec.fix.std_ned_m[c - 4];
                debug_assert_eq!(tok.parse::<f64>().ok().map(f64::to_bits), Some(sigma.to_bits()));
                if sigma < floor_m {
                    floored += 1;
                }
                // Rust's `{}` of an f64 is its shortest form that reads back exactly.
                let _ = write!(out, "{}", sigma.max(floor_m) * scale[ti]);
            } else {
                out.push_str(tok);
            }
        }
        out.push('\n');
    }
    if k != records.len() {
        return Err(ExportError::Invalid(format!("{}: {k} data lines for {} records", src.display(), records.len())));
    }
    std::fs::write(dst, out).map_err(io(dst))?;
    let scales = SolutionType::ALL
        .iter()
        .filter(|t| counts[t.index()] > 0)
        .map(|t| (*t, scale[t.index()], counts[t.index()]))
        .collect();
    Ok(ScaledGnss { path: dst.to_path_buf(), source: src.to_path_buf(), scales, floor_m, floored })
}

/// The absolute form of a path given on the command line (against the working directory).
fn absolute(p: &Path) -> Result<PathBuf, ExportError> {
    std::path::absolute(p).map_err(|e| ExportError::Io { path: p.to_path_buf(), source: e })
}

/// A file just written, as its canonical path (no `..`), for the YAML.
fn canonical(p: &Path) -> Result<PathBuf, ExportError> {
    p.canonicalize().map_err(|e| ExportError::Io { path: p.to_path_buf(), source: e })
}

/// Whether `a` and `b` are the same existing file.
fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

fn utf8(p: &Path, field: &str, yaml: &Path) -> Result<String, ExportError> {
    p.to_str().map(str::to_string).ok_or_else(|| {
        ExportError::KfGins(KfGinsError::ConfigValue {
            path: yaml.to_path_buf(),
            field: field.to_string(),
            message: format!("{} is not valid UTF-8", p.display()),
        })
    })
}

/// `egi export BEST.toml --to kf-gins --base KF-GINS.yaml OUT.yaml`: the base YAML's paths and
/// initial state with the tuned noise and lever arm, every field in the type KF-GINS's loader
/// reads (see [`KfGinsConfig::to_yaml_string`]). The paths are written absolute: relative ones
/// of the base are resolved against the working directory, as `egi run --kf-gins BASE` and
/// KF-GINS started here resolve them ([`KfGinsConfig::with_absolute_paths`]), and the IMU and
/// GNSS files must exist there. What KF-GINS cannot express (the IMU time offset, NHC, ZUPT,
/// ZIHR, per-solution-type GNSS scales and the σ floor, the gate) is written as comments; with
/// `shifted_imu`, a copy of the base's IMU file with every time shifted by −τ is written and
/// the YAML points at it; with `scaled_gnss`, a copy of the base's GNSS file with the σ our
/// filter uses ([`write_scaled_gnss`]), and the YAML points at it.
pub fn export_to_kf_gins(
    params: &egi_kernels::FilterParams,
    base_yaml: &Path,
    out_yaml: &Path,
    shifted_imu: Option<&Path>,
    scaled_gnss: Option<&Path>,
) -> Result<KfGinsExport, ExportError> {
    let mut cfg = KfGinsConfig::from_path(base_yaml)?.with_absolute_paths(base_yaml)?;
    {
        let base = KfGinsConfig::from_path(base_yaml)?;
        for (field, written, resolved) in
            [("imupath", &base.imupath, &cfg.imupath), ("gnsspath", &base.gnsspath, &cfg.gnsspath)]
        {
            if !Path::new(resolved).is_file() {
                return Err(ExportError::MissingInput {
                    yaml: base_yaml.to_path_buf(),
                    field,
                    written: written.clone(),
                    resolved: PathBuf::from(resolved),
                });
            }
        }
    }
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
    // Refuse a rate KF-GINS cannot read before writing any copy.
    cfg.imudatarate_whole_hz(base_yaml)?;
    let u = &params.updates;
    let tau_ms = params.imu_time_offset_s * 1e3;
    let shifted_imu = shifted_imu.map(absolute).transpose()?;
    let scaled_gnss = scaled_gnss.map(absolute).transpose()?;
    let mut lost = Vec::new();
    if n.corr_time_s.iter().any(|t| *t != n.corr_time_s[0]) {
        lost.push(format!(
            "correlation times differ per group ({:?} h); KF-GINS has one: the gyro-bias one is used",
            n.corr_time_s.map(|t| t / HOUR_S)
        ));
    }
    if tau_ms != 0.0 {
        lost.push(match &shifted_imu {
            Some(p) => format!("IMU time offset τ = {tau_ms:.4} ms: applied by shifting the IMU file ({})", p.display()),
            None => format!("IMU time offset τ = {tau_ms:.4} ms: not applied (KF-GINS has no time offset; export with a shifted IMU copy)"),
        });
    }
    let fixed_scale = u.gnss_std_scale[SolutionType::RtkFixed.index()];
    if scaled_gnss.is_none() && u.gnss_std_scale.iter().any(|s| *s != 1.0) {
        lost.push(format!("GNSS σ scale per solution type {:?} (fixed, float, dgnss, single), after a σ floor of {} m: not applied; KF-GINS uses the file's σ as they are, and our reader takes every fix of a KF-GINS GNSS file as RTK-fixed, so the RTK-fixed scale {fixed_scale} is the one that applies: multiply the σ columns by it (export with --scaled-gnss GNSS.txt)", u.gnss_std_scale, u.gnss_std_floor_m));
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
    if u.zupt_enabled || u.zihr_enabled {
        let sd = &params.static_detect;
        lost.push(format!(
            "static detection for ZUPT/ZIHR: window {} s, accel σ < {} m/s², mean rate < {}°/s, mean horizontal specific force < {} m/s², GNSS speed < {} m/s, the filter's own speed < {} m/s + 3σ",
            sd.window_s,
            sd.accel_std_max_m_s2,
            sd.gyro_mean_max_rad_s.to_degrees(),
            sd.accel_horizontal_max_m_s2,
            sd.gnss_speed_max_m_s,
            sd.filter_speed_max_m_s
        ));
    }
    if u.gnss_gate_chi2 > 0.0 {
        lost.push(format!("χ² gate {} ({})", u.gnss_gate_chi2, if u.gnss_gate_inflate { "inflate" } else { "reject" }));
    } else if u.gnss_judged() {
        lost.push(format!(
            "GNSS judgment: IGG-III on each fix's NIS, full weight up to {}, down-weighted up to {}, excluded beyond, the way back ({}) after {} consecutive exclusions",
            u.gnss_robust_k0_chi2,
            u.gnss_robust_k1_chi2,
            if u.gnss_robust_way_back_bounded {
                format!("R × max(1, NIS·(1 + a)/{k} − a), a = tr(HPHᵀ)/tr(R): the NIS brought to {k}", k = u.gnss_robust_k0_chi2)
            } else {
                format!("R × NIS/{}", u.gnss_robust_k0_chi2)
            },
            u.gnss_robust_way_back_n
        ));
        if u.gnss_fault_step_chi2 > 0.0 {
            lost.push(format!(
                "the judgment's fault track: a fix that steps from the previous one by more than χ² {} (2 DoF, against what the INS moved) is a wrong RTK fix, and the fixes on its track are excluded with no way back until one is nearer the filter, the track drifts {} m, or {} s have passed",
                u.gnss_fault_step_chi2, u.gnss_fault_drift_m, u.gnss_fault_max_s
            ));
        }
    }
    if u.gnss_std_learn_fixes > 0.0 {
        lost.push(format!(
            "the fixes' own noise learned per solution type over {} fixes where the filter's variance is below a tenth of the fix's: a scale on the reported variance and the lag-1 correlation ρ of consecutive fixes' errors, R × scale × (1 + ρ)/(1 − ρ)",
            u.gnss_std_learn_fixes
        ));
    }
    if u.gnss_multipath_std_scale > 0.0 && u.gnss_multipath_tau_s > 0.0 {
        lost.push(format!(
            "the fixes' own slowly varying error as a first-order Gauss-Markov state (north and east, after KF-GINS's 21): σ {} × the fix's horizontal σ as weighted, τ {} s, started afresh at each change of solution type; the fix measures position + that error",
            u.gnss_multipath_std_scale, u.gnss_multipath_tau_s
        ));
    }
    let shifted = if let (Some(p), true) = (&shifted_imu, tau_ms != 0.0) {
        let src = PathBuf::from(&cfg.imupath);
        if same_file(&src, p) {
            return Err(ExportError::CopyOverSource { what: "shifted IMU", path: p.clone() });
        }
        let mut imu = kfgins::read_imu_columns(&src, cfg.imudatalen, kfgins::ReadMode::Strict)?.records;
        for s in &mut imu {
            s.t_s -= params.imu_time_offset_s;
        }
        kfgins::write_imu(p, &imu)?;
        let p = canonical(p)?;
        cfg.imupath = utf8(&p, "imupath", out_yaml)?;
        // The copy has 7 columns.
        cfg.imudatalen = 7;
        Some(p)
    } else {
        None
    };
    let scaled = if let Some(p) = &scaled_gnss {
        let src = PathBuf::from(&cfg.gnsspath);
        if same_file(&src, p) {
            return Err(ExportError::CopyOverSource { what: "scaled GNSS", path: p.clone() });
        }
        let mut s = write_scaled_gnss(&src, p, &u.gnss_std_scale, u.gnss_std_floor_m)?;
        s.path = canonical(p)?;
        cfg.gnsspath = utf8(&s.path, "gnsspath", out_yaml)?;
        lost.push(s.describe());
        Some(s)
    } else {
        None
    };
    let mut text = cfg.to_yaml_string_for(out_yaml)?;
    text.push_str("\n# Tuned by egi-workbench. Settings KF-GINS cannot express:\n");
    if lost.is_empty() {
        text.push_str("#   none\n");
    }
    for l in &lost {
        text.push_str(&format!("#   {l}\n"));
    }
    std::fs::write(out_yaml, text).map_err(|e| ExportError::Io { path: out_yaml.to_path_buf(), source: e })?;
    Ok(KfGinsExport { yaml: out_yaml.to_path_buf(), shifted_imu: shifted, scaled_gnss: scaled, not_expressible: lost })
}

#[cfg(test)]
mod tests {
    use super::*;
    use egi_datasets::kfgins::ReadMode;
    use egi_kernels::{FilterParams, ImuSample};
    use std::sync::atomic::{AtomicUsize, Ordering};

    const SHARED: &str = "/work/shared/datasets/kf-gins";

    struct TempDir(PathBuf);
    impl TempDir {
        fn new(name: &str) -> Self {
            static N: AtomicUsize = AtomicUsize::new(0);
            let dir = std::env::temp_dir().join(format!(
                "egi-export-{}-{}-{name}",
                std::process::id(),
                N.fetch_add(1, Ordering::Relaxed)
            ));
            std::fs::create_dir_all(&dir).unwrap();
            TempDir(dir.canonicalize().unwrap())
        }
        fn path(&self, name: &str) -> PathBuf {
            self.0.join(name)
        }
    }
    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    /// `abs` written relative to the working directory (`../..` up to the root, then down).
    fn relative_to_cwd(abs: &Path) -> String {
        let cwd = std::env::current_dir().unwrap();
        let ups = cwd.components().count() - 1;
        let mut s = "../".repeat(ups);
        s.push_str(abs.strip_prefix("/").unwrap().to_str().unwrap());
        s
    }

    /// A base YAML (the demo's, with the given paths and rate) next to a small IMU file and
    /// a GNSS file: the first 300 epochs of the demo's, one σ set to 0 (below the floor), a
    /// comment line, and, when `posvel`, in the 13-column form.
    fn base(dir: &TempDir, posvel: bool, relative: bool, rate: &str) -> PathBuf {
        let imu: Vec<ImuSample> = (0..400)
            .map(|i| ImuSample {
                t_s: 456300.0 + i as f64 * 0.005,
                dtheta_rad: [1e-6 * i as f64, -2e-6, 3e-7],
                dvel_m_s: [1e-3, 2e-3, -0.049],
            })
            .collect();
        kfgins::write_imu(dir.path("imu.txt"), &imu).unwrap();
        let src = std::fs::read_to_string(Path::new(SHARED).join("GNSS-RTK.txt")).unwrap();
        let mut gnss = String::from("# a comment line\n");
        for (i, l) in
            src.lines().filter(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#')).take(300).enumerate()
        {
            let mut cols: Vec<String> = l.split_whitespace().map(str::to_string).collect();
            if i == 7 {
                cols[5] = "0".into();
            }
            if posvel {
                cols.extend(["1.25", "-0.5", "0.0625", "0.01", "0.02", "0.03"].map(String::from));
            }
            gnss.push_str(&cols.join("\t"));
            gnss.push_str("\r\n");
        }
        std::fs::write(dir.path("gnss.txt"), gnss).unwrap();
        std::fs::create_dir_all(dir.path("out")).unwrap();
        let p = |name: &str| {
            let a = dir.path(name);
            if relative {
                relative_to_cwd(&a)
            } else {
                a.display().to_string()
            }
        };
        let text = std::fs::read_to_string(Path::new(SHARED).join("kf-gins.yaml"))
            .unwrap()
            .replace("\"./dataset/Leador-A15.txt\"", &format!("\"{}\"", p("imu.txt")))
            .replace("\"./dataset/GNSS-RTK.txt\"", &format!("\"{}\"", p("gnss.txt")))
            .replace("outputpath: \"./dataset\"", &format!("outputpath: \"{}\"", p("out")))
            .replace("imudatarate: 200", &format!("imudatarate: {rate}"));
        let yaml = dir.path("base.yaml");
        std::fs::write(&yaml, text).unwrap();
        yaml
    }

    fn tuned() -> FilterParams {
        let mut p = FilterParams::default();
        p.updates.gnss_std_scale = [1.7, 2.5, 3.0, 5.0];
        p.updates.gnss_std_floor_m = 0.002;
        p.imu_time_offset_s = 0.0123;
        p
    }

    /// `a` names the file `b` (a relative base's paths keep their `..`).
    fn same(a: impl AsRef<Path>, b: PathBuf) -> bool {
        a.as_ref().canonicalize().unwrap() == b
    }

    /// The value text of a top-level `key:` line.
    fn value<'a>(text: &'a str, key: &str) -> &'a str {
        let prefix = format!("{key}:");
        let l = text.lines().find(|l| l.starts_with(&prefix)).unwrap_or_else(|| panic!("no {key} in\n{text}"));
        let v = l[prefix.len()..].trim();
        v.split_once(" #").map_or(v, |(v, _)| v.trim())
    }

    /// Exported paths are absolute and name existing files; the integer fields are integers
    /// (as KF-GINS reads them); the scaled GNSS copy's σ are the originals floored and × the
    /// RTK-fixed scale, everything else bit for bit.
    #[test]
    fn export_writes_kf_gins_types_absolute_paths_and_scaled_gnss() {
        for (posvel, relative) in [(false, false), (true, true)] {
            let dir = TempDir::new("export");
            let base_yaml = base(&dir, posvel, relative, "200.0");
            let out = dir.path("tuned.yaml");
            let params = tuned();
            let r = export_to_kf_gins(
                &params,
                &base_yaml,
                &out,
                Some(&dir.path("imu-shifted.txt")),
                Some(&dir.path("gnss-scaled.txt")),
            )
            .unwrap();
            let text = std::fs::read_to_string(&out).unwrap();
            // KF-GINS's loader types: integers where it reads integers.
            assert_eq!(value(&text, "imudatarate"), "200");
            assert_eq!(value(&text, "imudatalen"), "7");
            for key in ["imudatarate", "imudatalen"] {
                value(&text, key).parse::<i32>().unwrap_or_else(|e| panic!("{key}: {e}"));
            }
            for key in ["starttime", "endtime"] {
                value(&text, key).parse::<f64>().unwrap();
            }
            // Only keys of the template (its optional ones are commented out there).
            let key = |l: &str| l.split_once(':').map(|(k, _)| k.trim_start_matches('#').to_string());
            let template = std::fs::read_to_string(Path::new(SHARED).join("kf-gins-config-template.yaml")).unwrap();
            let known: Vec<String> = template.lines().filter(|l| !l.starts_with(' ')).filter_map(key).collect();
            for l in text.lines().filter(|l| !l.is_empty() && !l.starts_with([' ', '#'])) {
                assert!(known.contains(&key(l).unwrap()), "{l}: not a template key");
            }
            let cfg = KfGinsConfig::from_path(&out).unwrap();
            cfg.validate_for_run(&out).unwrap();
            assert_eq!(cfg.imudatarate, 200.0);
            // Absolute paths naming the copies, which exist; the output folder is absolute.
            // Written as quoted strings, as KF-GINS reads them.
            for (key, p) in [("imupath", &cfg.imupath), ("gnsspath", &cfg.gnsspath), ("outputpath", &cfg.outputpath)] {
                assert!(Path::new(p).is_absolute(), "{p}");
                assert_eq!(value(&text, key), format!("\"{p}\""));
            }
            assert_eq!(Path::new(&cfg.imupath), dir.path("imu-shifted.txt"));
            assert_eq!(Path::new(&cfg.gnsspath), dir.path("gnss-scaled.txt"));
            assert!(same(&cfg.outputpath, dir.path("out")), "{}", cfg.outputpath);
            assert!(Path::new(&cfg.imupath).is_file() && Path::new(&cfg.gnsspath).is_file());
            assert_eq!(r.shifted_imu.as_deref(), Some(dir.path("imu-shifted.txt").as_path()));
            // Resolving from anywhere gives the same files.
            let paths = cfg.resolved_paths_from(Path::new("/nowhere"));
            assert_eq!(paths.gnss, dir.path("gnss-scaled.txt"));

            // The scaled copy.
            let s = r.scaled_gnss.as_ref().unwrap();
            assert_eq!(s.path, dir.path("gnss-scaled.txt"));
            assert!(same(&s.source, dir.path("gnss.txt")));
            assert_eq!(s.scales, vec![(SolutionType::RtkFixed, 1.7, 300)]);
            assert_eq!(s.floored, 1);
            let orig = kfgins::read_gnss_posvel(dir.path("gnss.txt"), ReadMode::Strict).unwrap();
            let copy = kfgins::read_gnss_posvel(&s.path, ReadMode::Strict).unwrap();
            assert_eq!(copy.columns, orig.columns);
            assert_eq!(copy.columns, Some(if posvel { 13 } else { 7 }));
            assert_eq!(copy.records.len(), 300);
            for (a, b) in orig.records.iter().zip(&copy.records) {
                let bits = |f: &egi_kernels::GnssFix| [f.t_s, f.lat_rad, f.lon_rad, f.h_m].map(f64::to_bits);
                assert_eq!(bits(&a.fix), bits(&b.fix));
                assert_eq!(a.fix.solution, b.fix.solution);
                let want = a.fix.std_ned_m.map(|x| x.max(0.002) * 1.7);
                assert_eq!(b.fix.std_ned_m.map(f64::to_bits), want.map(f64::to_bits));
                assert_eq!(a.vel_ned_m_s, b.vel_ned_m_s);
                assert_eq!(a.vel_std_ned_m_s, b.vel_std_ned_m_s);
            }
            assert_eq!(copy.records[7].fix.std_ned_m[1], 0.002 * 1.7);
            // Said in the YAML comment and in the report.
            let note = r.not_expressible.iter().find(|l| l.starts_with("GNSS σ:")).unwrap();
            assert!(note.contains("RTK-fixed scale 1.7") && note.contains("floor 0.002"), "{note}");
            assert!(text.contains(&format!("#   {note}")), "{text}");
            assert!(!text.contains("--scaled-gnss"), "{text}");
        }
    }

    /// Without the copies: the original files, absolute; the σ scale and τ as comments.
    #[test]
    fn export_without_copies_points_at_the_base_files() {
        let dir = TempDir::new("plain");
        let base_yaml = base(&dir, false, true, "200");
        let out = dir.path("tuned.yaml");
        let r = export_to_kf_gins(&tuned(), &base_yaml, &out, None, None).unwrap();
        assert!(r.scaled_gnss.is_none() && r.shifted_imu.is_none());
        let cfg = KfGinsConfig::from_path(&out).unwrap();
        for (p, name) in [(&cfg.imupath, "imu.txt"), (&cfg.gnsspath, "gnss.txt"), (&cfg.outputpath, "out")] {
            assert!(Path::new(p).is_absolute() && same(p, dir.path(name)), "{p}");
        }
        let text = std::fs::read_to_string(&out).unwrap();
        assert_eq!(value(&text, "imudatarate"), "200");
        assert!(
            text.contains("RTK-fixed scale 1.7 is the one that applies") && text.contains("--scaled-gnss"),
            "{text}"
        );
        assert!(text.contains("τ = 12.3000 ms: not applied"), "{text}");
    }

    #[test]
    fn export_refusals() {
        let dir = TempDir::new("refuse");
        // A rate KF-GINS cannot read: refused naming the field; nothing written.
        let base_yaml = base(&dir, false, false, "199.5");
        let out = dir.path("tuned.yaml");
        let err =
            export_to_kf_gins(&tuned(), &base_yaml, &out, None, Some(&dir.path("g.txt"))).unwrap_err().to_string();
        assert!(err.contains("imudatarate") && err.contains("199.5"), "{err}");
        assert!(!out.exists() && !dir.path("g.txt").exists());
        // A copy over its source.
        let base_yaml = base(&dir, false, false, "200");
        let err = export_to_kf_gins(&tuned(), &base_yaml, &out, None, Some(&dir.path("gnss.txt"))).unwrap_err();
        assert!(matches!(err, ExportError::CopyOverSource { .. }), "{err}");
        // A base whose relative path does not resolve to a file from here.
        let text = std::fs::read_to_string(&base_yaml).unwrap();
        let moved = text.replace(&format!("\"{}\"", dir.path("gnss.txt").display()), "\"no/such/gnss.txt\"");
        std::fs::write(&base_yaml, moved).unwrap();
        let err = export_to_kf_gins(&tuned(), &base_yaml, &out, None, None).unwrap_err();
        assert!(matches!(err, ExportError::MissingInput { field: "gnsspath", .. }), "{err}");
        assert!(err.to_string().contains("working directory"), "{err}");
    }
}
