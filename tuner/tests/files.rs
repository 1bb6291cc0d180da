//! Search-space files: parsing, errors that name the parameter and line, and exact round trips
//! to `FilterParams` (the filter config file's tests are egi-config's).
#![allow(clippy::field_reassign_with_default)]

use egi_kernels::params::{DEG, MGAL};
use egi_kernels::FilterParams;
use egi_tuner::{ParamId, Range, Scale, SearchSpace, TunerError};

const SPACE: &str = r#"
# noise
[arw_deg_sqrt_h]
min = 0.01
max = 1.0
scale = "log"

[imu_time_offset_ms]
min = -20
max = 20
levels = 41

[lever_arm_z_m]
value = -0.8
"#;

#[test]
fn a_space_file_parses_in_canonical_order_with_units() {
    let s = SearchSpace::from_toml_str(SPACE).unwrap();
    assert_eq!(s.names(), vec!["arw_deg_sqrt_h", "imu_time_offset_ms", "lever_arm_z_m"]);
    assert_eq!(s.dims(), 2);
    assert_eq!(s.params()[0].range, Range::Free { min: 0.01, max: 1.0, scale: Scale::Log });
    assert_eq!(s.params()[1].levels, Some(41));
    // Log scale: the middle of the cube is the geometric mean.
    let v = s.decode(&[0.5, 0.5]);
    assert!((v[0] - 0.1).abs() < 1e-12 && v[1].abs() < 1e-12 && v[2] == -0.8);
    let p = s.apply(&FilterParams::default(), &[0.1, 7.3, -0.8]);
    assert_eq!(p.imu_noise.arw_rad_sqrt_s, [0.1 * (DEG / 60.0); 3]);
    assert_eq!(p.imu_time_offset_s, 7.3 * 1e-3);
    assert_eq!(p.lever_arm_body_m[2], -0.8);
    assert_eq!(s.read(&p), vec![0.1, 7.3, -0.8]);
    // The file written back parses to the same space.
    assert_eq!(SearchSpace::from_toml_str(&s.to_toml_string()).unwrap(), s);
}

#[test]
fn apply_and_read_are_inverse_for_every_parameter() {
    let specs: Vec<_> = ParamId::ALL
        .iter()
        .filter(|&&id| id != ParamId::GnssStdScale) // overlaps the per-type scales
        .map(|&id| egi_tuner::ParamSpec::free(id, 0.5, 3.0, Scale::Log))
        .collect();
    let s = SearchSpace::new(specs).unwrap();
    let u: Vec<f64> = (0..s.dims()).map(|i| (i as f64 * 0.37 + 0.05) % 1.0).collect();
    let vals = s.decode(&u);
    let p = s.apply(&FilterParams::default(), &vals);
    assert_eq!(s.read(&p), vals);
    let u2 = s.encode(&vals);
    for (a, b) in u.iter().zip(&u2) {
        assert!((a - b).abs() < 1e-12);
    }
    assert_eq!(p.imu_noise.accel_bias_std_m_s2, [vals[3] * MGAL; 3]);
    assert_eq!(p.imu_noise.corr_time_s[1], vals[5] * 3600.0);
}

fn file_err(text: &str) -> (usize, String) {
    match SearchSpace::from_toml_str_named(text, "space.toml") {
        Err(TunerError::File { file, line, msg, .. }) => {
            assert_eq!(file, "space.toml");
            (line, msg)
        }
        other => panic!("expected a file error, got {other:?}"),
    }
}

#[test]
fn bad_space_files_name_the_parameter_and_the_line() {
    let (line, msg) = file_err("[arw_deg_sqrt_h]\nmin = 0.1\nmax = 1\n\n[arw_dg_sqrt_h]\nmin = 1\nmax = 2\n");
    assert_eq!(line, 5);
    assert!(msg.contains("arw_dg_sqrt_h") && msg.contains("unknown parameter"), "{msg}");

    let (line, msg) = file_err("[vrw_m_s_sqrt_h]\nmin = 0.5\nmax = 0.1\n");
    assert!((1..=3).contains(&line), "line {line}");
    assert!(msg.contains("vrw_m_s_sqrt_h") && msg.contains("must be < max"), "{msg}");

    let (line, msg) = file_err("[gnss_std_scale]\nmin = 0.5\nmxa = 2\n");
    assert_eq!(line, 3);
    assert!(msg.contains("mxa"), "{msg}");

    let (_, msg) = file_err("[gyro_bias_std_deg_h]\nmin = 0\nmax = 2\nscale = \"log\"\n");
    assert!(msg.contains("gyro_bias_std_deg_h") && msg.contains("log"), "{msg}");

    let (_, msg) = file_err("[zupt_std_m_s]\nmin = -1\nmax = 2\n");
    assert!(msg.contains("zupt_std_m_s") && msg.contains("≥ 0"), "{msg}");

    let (_, msg) = file_err("[nhc_std_m_s]\nvalue = 0.1\nmin = 0.0\n");
    assert!(msg.contains("nhc_std_m_s") && msg.contains("not both"), "{msg}");

    let (line, msg) = file_err("[imu_time_offset_ms]\nmin = -20\nmax = 20\nscale = \"cubic\"\n");
    assert_eq!(line, 4);
    assert!(msg.contains("cubic"), "{msg}");

    let (line, _) = file_err("[imu_time_offset_ms\nmin = 1\n");
    assert_eq!(line, 1);

    let (_, msg) = file_err("# nothing\n");
    assert!(msg.contains("no parameter"));

    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("space.toml");
    std::fs::write(&p, "[lever_arm_x_m]\nmin = 1\n").unwrap();
    let e = SearchSpace::from_path(&p).unwrap_err().to_string();
    assert!(e.contains("space.toml:1") && e.contains("`max` is missing"), "{e}");
    let e = SearchSpace::from_path(&dir.path().join("missing.toml")).unwrap_err().to_string();
    assert!(e.contains("missing.toml"), "{e}");
}

#[test]
fn the_default_space_brackets_the_base_and_searches_tau_over_20_ms() {
    let base = FilterParams::default();
    let s = SearchSpace::default_for(&base);
    assert_eq!(
        s.names(),
        vec![
            "arw_deg_sqrt_h",
            "vrw_m_s_sqrt_h",
            "gyro_bias_std_deg_h",
            "accel_bias_std_mgal",
            "gnss_std_scale",
            "imu_time_offset_ms"
        ]
    );
    assert_eq!(
        s.get(ParamId::ImuTimeOffsetMs).unwrap().range,
        Range::Free { min: -20.0, max: 20.0, scale: Scale::Linear }
    );
    let u = s.encode(&s.read(&base));
    assert!(u.iter().all(|u| *u > 0.05 && *u < 0.95), "{u:?}");
    assert!(s.warnings(&base).is_empty(), "{:?}", s.warnings(&base));
    // A base with different noise moves the ranges with it.
    let mut other = base;
    other.imu_noise.arw_rad_sqrt_s = [0.3 * DEG / 60.0; 3];
    let Range::Free { min, max, .. } = SearchSpace::default_for(&other).params()[0].range else { panic!() };
    assert!((min - 0.03).abs() < 1e-12 && (max - 3.0).abs() < 1e-12);
}
