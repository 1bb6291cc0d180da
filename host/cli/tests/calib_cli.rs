//! `egi sync` on two KF-GINS IMU text files recovers a simulated
//! delay; bad input (non-overlapping reference, too short a static log) exits non-zero with a
//! message, never a panic.

use std::path::PathBuf;
use std::process::Command;

use egi_datasets::kfgins::write_imu;
use egi_datasets::sim::{simulate, SimSpec};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("egi-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn egi(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_egi")).args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!stderr.contains("panicked"), "egi panicked: {stderr}");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).to_string(), stderr)
}

#[test]
fn sync_on_text_files_and_bad_input() {
    let dir = scratch("issue4");
    let mut spec = SimSpec::preset("default");
    spec.imu_delay_s = Some(0.0032);
    spec.duration_override_s = Some(150.0);
    // the simulator shakes the IMU under test only, not the reference IMU: a one-sided vibration
    // moves the cross-correlation's peak (3.2 → 2.95 ms), so none here
    spec.vibration = Some("none".into());
    let d = simulate(&spec).unwrap();
    let (imu, rf, late) = (dir.join("imu.txt"), dir.join("ref.txt"), dir.join("late.txt"));
    write_imu(&imu, &d.imu).unwrap();
    let r = d.reference_imu.as_ref().unwrap();
    write_imu(&rf, &r.samples).unwrap();
    let shifted: Vec<_> = r.samples.iter().map(|s| egi_kernels::ImuSample { t_s: s.t_s + 1000.0, ..*s }).collect();
    write_imu(&late, &shifted).unwrap();
    let csv = dir.join("fig4.csv");
    let (rc, out, err) = egi(&[
        "sync",
        "--reference",
        rf.to_str().unwrap(),
        "--imu",
        imu.to_str().unwrap(),
        "--json",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(rc, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let delay = v["delay_ms"].as_f64().unwrap();
    assert!((delay - 3.2).abs() < 0.2, "{delay}");
    assert!(std::fs::read_to_string(&csv).unwrap().starts_with("lag_ms,combined"));

    let (rc, _, err) = egi(&["sync", "--reference", late.to_str().unwrap(), "--imu", imu.to_str().unwrap()]);
    assert_ne!(rc, 0);
    assert!(err.contains("do not overlap"), "{err}");

    let (rc, _, err) = egi(&["allan", "--simulate-static-s", "120"]);
    assert_ne!(rc, 0);
    assert!(err.contains("lasts 120.0 s"), "{err}");
}

/// `egi accuracy --scenario … --seeds LIST`: one result per seed, each with its outage's error
/// budget; a bad list or a seed flag without a scenario exits non-zero naming the flag.
#[test]
fn accuracy_seeds_give_one_result_per_seed_and_bad_flags_name_themselves() {
    let (rc, _, err) = egi(&["accuracy", "--scenario", "tunnel", "--seeds", "10-1"]);
    assert_ne!(rc, 0);
    assert!(err.contains("--seeds") && err.contains("runs backwards"), "{err}");
    let (rc, _, err) = egi(&["accuracy", "--scenario", "tunnel", "--seeds", "1,x"]);
    assert_ne!(rc, 0);
    assert!(err.contains("--seeds") && err.contains("`x` is not a seed"), "{err}");
    let (rc, _, err) = egi(&["accuracy", "--seeds", "1-2"]);
    assert_ne!(rc, 0);
    assert!(err.contains("--scenario"), "{err}");
    let (rc, _, err) = egi(&["accuracy", "--scenario", "tunnel", "--seed", "1", "--seeds", "1-2"]);
    assert_ne!(rc, 0);
    assert!(err.contains("--seed"), "{err}");
    let (rc, _, err) = egi(&["accuracy", "--scenario", "tunnel", "--duration-s", "0"]);
    assert_ne!(rc, 0);
    assert!(err.contains("--duration-s"), "{err}");

    // the tunnel cut 34 s into its outage
    let (rc, out, err) = egi(&["accuracy", "--scenario", "tunnel", "--seeds", "3,5", "--duration-s", "340", "--json"]);
    assert_eq!(rc, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let seeds = v["seeds"].as_array().unwrap();
    assert_eq!(seeds.iter().map(|s| s["seed"].as_u64().unwrap()).collect::<Vec<_>>(), vec![3, 5]);
    for s in seeds {
        assert_eq!(s["outages"].as_array().unwrap().len(), 1);
        let b = &s["budgets"][0];
        assert_eq!(b["parts"].as_array().unwrap().len(), 14);
        assert!(b["total_horizontal_var_m2"].as_f64().unwrap() > 0.0);
    }
    let (rc, out, err) = egi(&["accuracy", "--scenario", "tunnel", "--seeds", "3,5", "--duration-s", "340"]);
    assert_eq!(rc, 0, "{err}");
    assert!(out.contains("Per seed") && out.contains("within 1 m on") && out.contains("/2 seeds"), "{out}");
    assert!(out.contains("seed 3 outage 1: drift dominated by"), "{out}");
}

/// The heading and 2D RMSE of a command's table (`egi run`: the "RMSE" rows of its Position
/// and Attitude tables).
fn run_table_rmse(out: &str) -> (f64, f64) {
    let rmse_row = |table: &str| -> Vec<f64> {
        let rest = &out[out.find(table).unwrap_or_else(|| panic!("no {table} table in {out}"))..];
        let row = rest.lines().find(|l| l.starts_with("RMSE")).unwrap();
        row.split_whitespace().skip(1).map(|x| x.parse().unwrap()).collect()
    };
    (rmse_row("Attitude (degree)")[2], rmse_row("Position (m)")[0])
}

/// `egi run DRIVE --config X` and `egi accuracy --scenario S --seed N --config X` run one config
/// file alike on the same drive: the config's filter aligns with its own IMU noise in both
/// (and in `egi tune`), so the heading after the static start is the same. The config's noise
/// is not the data sheet's: aligned with the data sheet instead, its heading RMSE is several
/// times larger (0.034° against 0.010° for a tuned config, BENCHMARKS.md).
#[test]
fn egi_run_and_egi_accuracy_run_a_config_file_alike() {
    let dir = scratch("run-vs-accuracy");
    let mut spec = SimSpec::preset("default");
    spec.seed = Some(2);
    let d = simulate(&spec).unwrap();
    let mut p = egi_drive_io::load::spec_sheet_params("imu1000-spec", d.meta.lever_arm_body_m.unwrap());
    for a in &mut p.imu_noise.arw_rad_sqrt_s {
        *a *= 0.2;
    }
    for b in &mut p.imu_noise.gyro_bias_std_rad_s {
        *b *= 0.5;
    }
    p.imu_time_offset_s = 0.007;
    let (cfg, drive) = (dir.join("x.toml"), dir.join("s2.mcap"));
    egi_config::FilterConfigFile::from_params(&p, None).write(&cfg).unwrap();
    egi_datasets::mcap_drive::write_drive_mcap(&d, &drive).unwrap();
    let (rc, out, err) = egi(&["run", drive.to_str().unwrap(), "--config", cfg.to_str().unwrap()]);
    assert_eq!(rc, 0, "{err}");
    assert!(out.contains("aligns again with its own IMU noise"), "{out}");
    let (run_heading_deg, run_2d_m) = run_table_rmse(&out);
    let (rc, out, err) = egi(&[
        "accuracy",
        "--scenario",
        "default",
        "--seed",
        "2",
        "--config",
        cfg.to_str().unwrap(),
        "--no-budget",
        "--json",
    ]);
    assert_eq!(rc, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let e = &v["seeds"][0]["eval"];
    let (acc_heading_deg, acc_2d_m) =
        (e["heading_deg"]["rmse"].as_f64().unwrap(), e["position_2d_m"]["rmse"].as_f64().unwrap());
    // the table prints 4 (attitude) and 3 (position) decimals
    assert!(
        (run_heading_deg - acc_heading_deg).abs() <= 0.6e-4,
        "egi run {run_heading_deg}° vs egi accuracy {acc_heading_deg}°"
    );
    assert!((run_2d_m - acc_2d_m).abs() <= 0.6e-3, "egi run {run_2d_m} m vs egi accuracy {acc_2d_m} m");
    let _ = std::fs::remove_dir_all(&dir);
}
