//! The YAML we write for KF-GINS, parsed with the field types KF-GINS's loader reads (not only
//! with our own, more lenient reader).
//!
//! `LoaderTypes` mirrors the documented template (`kf-gins-config-template.yaml`) key for key:
//! `imudatalen` and `imudatarate` integers ("IMU data columns", "IMU datarate [Hz]", written
//! `7` and `200` there), `starttime`/`endtime` floats (seconds; `-1` = to the end), every
//! vector a list of exactly three floats, `imunoise.corrtime` a float (`1.0` [hr]), the paths
//! strings; `initbgstd` .. `initsastd` optional (commented out in the template, "default to the
//! noise parameters"). Unknown keys are refused, so the writer cannot add keys KF-GINS does
//! not know. KF-GINS (f39bc2e7) refused `imudatarate: 200.0`; serde refuses a float for an
//! integer field the same way.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use egi_datasets::kfgins::{self, KfGinsConfig, KfGinsError, ReadMode};
use egi_kernels::ImuNoise;
use serde::Deserialize;

const SHARED: &str = "/work/shared/datasets/kf-gins";

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
struct LoaderNoise {
    arw: [f64; 3],
    vrw: [f64; 3],
    gbstd: [f64; 3],
    abstd: [f64; 3],
    gsstd: [f64; 3],
    asstd: [f64; 3],
    corrtime: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)]
struct LoaderTypes {
    imupath: String,
    gnsspath: String,
    outputpath: String,
    imudatalen: i32,
    imudatarate: i32,
    starttime: f64,
    endtime: f64,
    initpos: [f64; 3],
    initvel: [f64; 3],
    initatt: [f64; 3],
    initgyrbias: [f64; 3],
    initaccbias: [f64; 3],
    initgyrscale: [f64; 3],
    initaccscale: [f64; 3],
    initposstd: [f64; 3],
    initvelstd: [f64; 3],
    initattstd: [f64; 3],
    initbgstd: Option<[f64; 3]>,
    initbastd: Option<[f64; 3]>,
    initsgstd: Option<[f64; 3]>,
    initsastd: Option<[f64; 3]>,
    imunoise: LoaderNoise,
    antlever: [f64; 3],
}

fn loader_parse(text: &str) -> Result<LoaderTypes, String> {
    serde_yaml::from_str(text).map_err(|e| e.to_string())
}

struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        static N: AtomicUsize = AtomicUsize::new(0);
        let dir = std::env::temp_dir().join(format!(
            "egi-kfgins-types-{}-{}-{name}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn demo() -> KfGinsConfig {
    KfGinsConfig::from_path(Path::new(SHARED).join("kf-gins.yaml")).unwrap()
}

fn demo_text() -> String {
    std::fs::read_to_string(Path::new(SHARED).join("kf-gins.yaml")).unwrap()
}

/// The strict types accept KF-GINS's own files and refuse what KF-GINS refused.
#[test]
fn loader_types_accept_the_template_and_demo_and_refuse_a_float_rate() {
    for f in ["kf-gins.yaml", "kf-gins-config-template.yaml"] {
        let text = std::fs::read_to_string(Path::new(SHARED).join(f)).unwrap();
        let c = loader_parse(&text).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert_eq!((c.imudatalen, c.imudatarate), (7, 200), "{f}");
    }
    let float_rate = demo_text().replace("imudatarate: 200", "imudatarate: 200.0");
    let err = loader_parse(&float_rate).unwrap_err();
    assert!(err.contains("imudatarate"), "{err}");
    let float_len = demo_text().replace("imudatalen: 7", "imudatalen: 7.0");
    assert!(loader_parse(&float_len).unwrap_err().contains("imudatalen"));
    let unknown = demo_text() + "odonhc: true\n";
    assert!(loader_parse(&unknown).is_err());

    // Our own reader reads both forms of the rate.
    assert_eq!(KfGinsConfig::from_yaml_str(&demo_text(), "a.yaml").unwrap().imudatarate, 200.0);
    assert_eq!(KfGinsConfig::from_yaml_str(&float_rate, "b.yaml").unwrap().imudatarate, 200.0);
}

/// What `to_yaml_string` / `write_to_path` / `write_drive` write parses with KF-GINS's types,
/// with the same values our reader reads.
#[test]
fn written_yaml_has_kf_gins_loader_types() {
    let mut cfg = demo();
    cfg.initbgstd = Some([1.0, 2.0, 3.5]);
    cfg.imunoise.corrtime = 1.0; // a whole number: still written as a float
    cfg.starttime = 456300.0;
    cfg.endtime = 459000.0;
    let text = cfg.to_yaml_string().unwrap();
    assert!(text.lines().any(|l| l == "imudatarate: 200"), "{text}");
    let strict = loader_parse(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!((strict.imudatalen, strict.imudatarate), (7, 200));
    assert_eq!((strict.starttime, strict.endtime), (456300.0, 459000.0));
    assert_eq!(strict.initpos, cfg.initpos);
    assert_eq!(strict.initbgstd, cfg.initbgstd);
    assert_eq!(strict.initbastd, None);
    assert_eq!(strict.imunoise.corrtime, 1.0);
    assert_eq!(strict.imupath, cfg.imupath);
    assert_eq!(KfGinsConfig::from_yaml_str(&text, "w.yaml").unwrap(), cfg);
    // Floats stay floats (yaml-cpp reads `1.0` and `1` as double alike; we write the former).
    assert!(text.lines().any(|l| l.starts_with("starttime: 456300.0")), "{text}");
    assert!(text.lines().any(|l| l.starts_with("  corrtime: 1.0")), "{text}");

    // write_drive's YAML (absolute paths, rate from the drive).
    let dir = TempDir::new("drive");
    let gnss = kfgins::read_gnss(Path::new(SHARED).join("GNSS-RTK.txt"), ReadMode::Strict).unwrap().records;
    let mut drive = egi_datasets::Drive { gnss: gnss[..5].to_vec(), ..Default::default() };
    drive.imu = (0..10)
        .map(|i| egi_kernels::ImuSample {
            t_s: 456300.0 + i as f64 * 0.01,
            dtheta_rad: [0.0; 3],
            dvel_m_s: [0.0, 0.0, -0.098],
        })
        .collect();
    drive.meta.imu_rate_hz = 100.0;
    let init = cfg.initial_state();
    let files = kfgins::write_drive(&dir.0, &drive, &init, &ImuNoise::kf_gins_demo(), cfg.antlever, None).unwrap();
    let text = std::fs::read_to_string(&files.yaml).unwrap();
    let strict = loader_parse(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(strict.imudatarate, 100);
    assert_eq!(strict.endtime, -1.0);
    for p in [&strict.imupath, &strict.gnsspath, &strict.outputpath] {
        assert!(Path::new(p).is_absolute(), "{p}");
    }
    assert!(Path::new(&strict.imupath).is_file() && Path::new(&strict.gnsspath).is_file());
}

/// A rate that is not a whole number of Hz is refused, naming the field (and the file when
/// writing one), and nothing is written.
#[test]
fn fractional_rate_is_refused() {
    let mut cfg = demo();
    for bad in [199.5, 0.0, -200.0, f64::NAN, 1e12] {
        cfg.imudatarate = bad;
        let err = cfg.to_yaml_string().unwrap_err();
        assert!(matches!(err, KfGinsError::ConfigValue { ref field, .. } if field == "imudatarate"), "{bad}: {err}");
    }
    cfg.imudatarate = 199.5;
    let dir = TempDir::new("frac");
    let p = dir.0.join("k.yaml");
    let msg = cfg.write_to_path(&p).unwrap_err().to_string();
    assert!(msg.contains("k.yaml") && msg.contains("imudatarate") && msg.contains("199.5"), "{msg}");
    assert!(!p.exists());
    cfg.imudatarate = 125.0;
    assert_eq!(cfg.imudatarate_whole_hz("x").unwrap(), 125);
}

/// Relative paths become absolute the way `resolved_paths_from` resolves them; absolute ones
/// are kept; an empty path is refused.
#[test]
fn absolute_paths_resolve_like_the_reader() {
    let c = demo();
    let base = Path::new("/data/run");
    let abs = c.with_absolute_paths_from(base, "demo.yaml").unwrap();
    assert_eq!(abs.imupath, "/data/run/dataset/Leador-A15.txt");
    assert_eq!(abs.gnsspath, "/data/run/dataset/GNSS-RTK.txt");
    assert_eq!(abs.outputpath, "/data/run/dataset");
    let r = c.resolved_paths_from(base);
    // The same files as the reader's resolution (which keeps the `./`).
    assert_eq!(Path::new(&abs.imupath), r.imu.components().collect::<PathBuf>());
    assert_eq!(Path::new(&abs.gnsspath), r.gnss.components().collect::<PathBuf>());
    assert_eq!(abs.resolved_paths_from(Path::new("/else")).imu, Path::new(&abs.imupath));
    // Everything but the paths is unchanged; absolute paths are kept as they are.
    assert_eq!(
        KfGinsConfig {
            imupath: c.imupath.clone(),
            gnsspath: c.gnsspath.clone(),
            outputpath: c.outputpath.clone(),
            ..abs.clone()
        },
        c
    );
    assert_eq!(abs.with_absolute_paths_from(Path::new("/x"), "a.yaml").unwrap(), abs);
    // Against the working directory, as `resolved_paths` and KF-GINS.
    let cwd = std::env::current_dir().unwrap();
    assert_eq!(Path::new(&c.with_absolute_paths("demo.yaml").unwrap().gnsspath), cwd.join("dataset/GNSS-RTK.txt"));
    let mut empty = c.clone();
    empty.gnsspath.clear();
    let err = empty.with_absolute_paths_from(base, "t.yaml").unwrap_err();
    assert!(matches!(err, KfGinsError::ConfigValue { ref field, .. } if field == "gnsspath"), "{err}");
}
