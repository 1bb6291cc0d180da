//! `egi run` says what it did with dropped IMU samples: a simulated drive (its increments cover
//! one sample interval each, which its MCAP file keeps) gets the ones it dropped filled in and
//! counted; a drive whose increments cover the stamp interval says why none were.

use std::path::{Path, PathBuf};
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("egi-dropped-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn egi(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_egi")).args(args).output().expect("run egi");
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert_eq!(out.status.code(), Some(0), "egi {args:?}:\n{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    stdout
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The number in `dropped IMU samples: N filled in`, or None when the line says none were.
fn filled(stdout: &str) -> Option<u64> {
    let line = stdout
        .lines()
        .find(|l| l.starts_with("dropped IMU samples:"))
        .unwrap_or_else(|| panic!("no dropped-samples line:\n{stdout}"));
    line.trim_start_matches("dropped IMU samples: ").split(' ').next().and_then(|w| w.parse().ok())
}

#[test]
fn egi_run_fills_in_and_counts_the_samples_a_drive_dropped() {
    let dir = scratch("sim");
    // a short drive whose timing chain drops one sample in 200 (and never duplicates one)
    let text = "name = \"dropping\"\ndescription = \"drops\"\nseed = 7\nimu = \"imu1000-allan\"\nvibration = \"car\"\ngnss_env = \"open-sky\"\nlever_arm_body_m = [0.0, 0.0, -1.0]\n\n[timing]\np_drop = 0.005\np_duplicate = 0.0\n\n[start]\nlat_deg = 30.0\nlon_deg = 114.0\nh_m = 20.0\nheading_deg = 30.0\nt0_s = 300000.0\n\n[[segment]]\nkind = \"static\"\nduration_s = 30.0\n\n[[segment]]\nkind = \"accelerate\"\nto_speed_m_s = 10.0\naccel_m_s2 = 1.0\n\n[[segment]]\nkind = \"cruise\"\ndistance_m = 600.0\n";
    let sc = dir.join("scenario.toml");
    std::fs::write(&sc, text).unwrap();
    let mcap = dir.join("d.mcap");
    egi(&["simulate", "--scenario", s(&sc), "--out", s(&mcap)]);
    let drive = egi_datasets::mcap_drive::read_drive_mcap(&mcap).unwrap();
    assert_eq!(drive.meta.imu_increment_span, egi_kernels::ImuIncrementSpan::SampleInterval, "kept by the MCAP file");
    let dropped = drive.meta.sim.as_ref().unwrap().dropped_imu_samples as u64;
    assert!(dropped > 50, "{dropped} samples dropped");
    let so = egi(&["inspect", s(&mcap)]);
    assert!(so.contains("IMU increments: one sample interval each"), "inspect says what the increments cover:\n{so}");
    let out = egi(&["run", s(&mcap)]);
    let n = filled(&out).unwrap_or_else(|| panic!("nothing filled in:\n{out}"));
    // every drop after the filter's start (the alignment takes the first part of the stand)
    assert!(n <= dropped && n * 4 >= dropped, "{n} filled in of {dropped} dropped:\n{out}");
}

#[test]
fn a_drive_of_rates_times_the_stamp_interval_fills_nothing_in_and_says_why() {
    let dir = scratch("rates");
    // the simulated drive, its increments declared to cover the stamp interval
    let mut spec = egi_datasets::sim::SimSpec::preset("open-sky");
    spec.duration_override_s = Some(150.0);
    let mut d = egi_datasets::sim::simulate(&spec).unwrap();
    d.meta.imu_increment_span = egi_kernels::ImuIncrementSpan::StampInterval;
    let mcap = dir.join("rates.mcap");
    egi_datasets::mcap_drive::write_drive_mcap(&d, &mcap).unwrap();
    let out = egi(&["run", s(&mcap)]);
    assert_eq!(filled(&out), None, "{out}");
    assert!(out.contains("a dropped sample leaves nothing out"), "{out}");
}
