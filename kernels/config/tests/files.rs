//! The filter config file (`best.toml`): exact round trips to `FilterParams`, and errors that
//! name the field and line.
#![allow(clippy::field_reassign_with_default)]

use egi_config::{ConfigError, FilterConfigFile};
use egi_kernels::params::DEG;
use egi_kernels::{FilterParams, ImuNoise};

fn tuned_params() -> FilterParams {
    let mut p = FilterParams::default();
    p.imu_noise =
        ImuNoise::from_kf_gins_units([0.1, 0.12, 0.3], [0.3; 3], [5.0; 3], [100.0; 3], [1000.0; 3], [1200.0; 3], 1.0);
    p.updates.gnss_std_scale = [1.3, 2.1, 3.0, 4.7];
    p.updates.nhc_enabled = true;
    p.updates.zihr_std_rad = 0.05 * DEG;
    p.lever_arm_body_m = [0.12, -0.03, -0.81];
    p.vehicle_from_body_rpy_rad = [0.3 * DEG, -1.1 * DEG, 2.0 * DEG];
    p.imu_time_offset_s = 7.3 * 1e-3;
    p
}

#[test]
fn config_file_round_trips_filter_params_exactly() {
    for p in [FilterParams::default(), tuned_params()] {
        let f = FilterConfigFile::from_params(&p, None);
        let text = f.to_toml_string().unwrap();
        let back = FilterConfigFile::from_toml_str(&text).unwrap();
        assert_eq!(back, f);
        assert_eq!(back.to_params().unwrap(), p, "{text}");
    }
    let f = FilterConfigFile::from_params(&tuned_params(), None);
    assert_eq!(f.imu_time_offset_ms, 7.3);
    assert_eq!(f.imu_noise.arw_deg_sqrt_h.get(), [0.1, 0.12, 0.3]);
    assert_eq!(f.updates.gnss_std_scale_single, 4.7);
    // Arbitrary SI values (not from user units) come back within an ulp or two.
    let mut p = tuned_params();
    p.imu_noise.arw_rad_sqrt_s = [1.234567e-5, 3.3e-6, 7.77e-7];
    p.imu_noise.gyro_bias_std_rad_s = [2.2e-7; 3];
    let back = FilterConfigFile::from_toml_str(&FilterConfigFile::from_params(&p, None).to_toml_string().unwrap())
        .unwrap()
        .to_params()
        .unwrap();
    for (a, b) in back.imu_noise.arw_rad_sqrt_s.iter().zip(p.imu_noise.arw_rad_sqrt_s) {
        assert!(((a - b) / b).abs() < 1e-15);
    }
}

#[test]
fn config_file_errors_name_the_field() {
    let good = FilterConfigFile::from_params(&tuned_params(), None).to_toml_string().unwrap();
    // A scalar means the same on every axis.
    let scalar = good
        .replace(&good.lines().find(|l| l.starts_with("vrw_m_s_sqrt_h")).unwrap().to_string(), "vrw_m_s_sqrt_h = 0.5");
    let p = FilterConfigFile::from_toml_str(&scalar).unwrap().to_params().unwrap();
    assert_eq!(p.imu_noise.vrw_m_s_sqrt_s, [0.5 / 60.0; 3]);

    let missing: String = good.lines().filter(|l| !l.starts_with("zupt_std_m_s")).map(|l| format!("{l}\n")).collect();
    let e = FilterConfigFile::from_toml_str_named(&missing, "best.toml").unwrap_err().to_string();
    assert!(e.contains("best.toml") && e.contains("zupt_std_m_s"), "{e}");

    let unknown = good.replace("[updates]\n", "[updates]\nnhc_sd_m_s = 1.0\n");
    let e = FilterConfigFile::from_toml_str_named(&unknown, "best.toml").unwrap_err();
    let line = unknown.lines().position(|l| l.starts_with("nhc_sd_m_s")).unwrap() + 1;
    match e {
        ConfigError::File { line: l, msg, .. } => {
            assert_eq!(l, line);
            assert!(msg.contains("nhc_sd_m_s"), "{msg}");
        }
        e => panic!("{e}"),
    }

    let negative = good.replace(
        &good.lines().find(|l| l.starts_with("gyro_bias_std_deg_h")).unwrap().to_string(),
        "gyro_bias_std_deg_h = [1.0, -2.0, 1.0]",
    );
    let e = FilterConfigFile::from_toml_str_named(&negative, "best.toml").unwrap_err().to_string();
    assert!(e.contains("best.toml") && e.contains("imu_noise.gyro_bias_std_deg_h") && e.contains("-2"), "{e}");

    let version = good.replace("schema_version = 1", "schema_version = 2");
    let e = FilterConfigFile::from_toml_str(&version).unwrap_err().to_string();
    assert!(e.contains("schema_version"), "{e}");

    let typo = good.replace("nhc_enabled = true", "nhc_enabled = 1");
    let e = FilterConfigFile::from_toml_str_named(&typo, "best.toml").unwrap_err().to_string();
    let line = typo.lines().position(|l| l.starts_with("nhc_enabled")).unwrap() + 1;
    assert!(e.contains(&format!("best.toml:{line}")), "{e}");
}
