//! The real recordings of ../shared/datasets/real-drives/ go through `egi inspect`, `run`,
//! `tune`, `convert` and `sync --reference gnss` from their manifests alone, as a user would
//! run them; a SPAN log whose IMU rate is unknown says why it gives no drive.

use std::path::PathBuf;
use std::process::{Command, Output};

fn manifest(name: &str) -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/manifests/").to_string() + name
}

fn egi(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_egi")).args(args).output().expect("run egi")
}

fn ok(args: &[&str]) -> (String, String) {
    let out = egi(args);
    let (so, se) =
        (String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned());
    assert!(out.status.success(), "egi {args:?} failed:\n{se}\n{so}");
    (so, se)
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("egi-cli-recorded-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn walk_manifest_inspects_runs_tunes_converts_and_syncs() {
    let m = manifest("rtklibexplorer-walk.toml");
    let (so, _) = ok(&["inspect", &m]);
    assert!(so.contains("GNSS: 536 fixes"), "{so}");
    assert!(so.contains("cut line"), "inspect does not say what it skipped:\n{so}");
    // rates integrated over the grid: nothing is missing at a dropped row
    assert!(so.contains("IMU increments: over the interval since the previous stamp"), "{so}");

    let (so, _) = ok(&["run", &m, "--outage-period-s", "30", "--outage-length-s", "15", "--outage-start-s", "35"]);
    assert!(so.contains("updates on: GNSS position, ZUPT"), "{so}");
    assert!(so.contains("level + GNSS-course alignment"), "{so}");
    assert!(so.contains("per-outage maximum horizontal drift RMS"), "{so}");

    let out = scratch("walk-tune");
    let (so, _) = ok(&[
        "tune",
        &m,
        "--objective",
        "outage",
        // 6 s every 12 s from 35 s: 2 phases of 9 windows each on the walk's ~145 s (15 s
        // every 30 s from 90 s gave 2 and 1, too few to judge by, and is refused)
        "--outage-period-s",
        "12",
        "--outage-length-s",
        "6",
        "--outage-start-s",
        "35",
        "--candidates",
        "8",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(so.contains("updates on in the base:"), "{so}");
    assert!(so.contains("searched over"), "the recorded drive's τ range is not said:\n{so}");
    assert!(so.contains("outage windows per phase, train drive 0:"), "{so}");
    assert!(so.contains("score (held-out outage phases"), "{so}");
    assert!(out.join("best.toml").exists());
    // the tuned config runs the same drive
    let best = out.join("best.toml");
    ok(&["run", &m, "--config", best.to_str().unwrap()]);
    // a base config switches an update on, and the output says so
    let text = std::fs::read_to_string(&best).unwrap().replace("nhc_enabled = false", "nhc_enabled = true");
    let base = out.join("base-with-nhc.toml");
    std::fs::write(&base, text).unwrap();
    let out2 = scratch("walk-tune-base");
    let (so, _) = ok(&[
        "tune",
        &m,
        "--base",
        base.to_str().unwrap(),
        "--candidates",
        "4",
        "--objective",
        "nll",
        "--backend",
        "cpu",
        "--out",
        out2.to_str().unwrap(),
    ]);
    assert!(so.contains("updates on in the base: GNSS position, ZUPT") && so.contains("NHC"), "{so}");
    assert!(so.contains("nhc_std_m_s"), "NHC σ is not searched with NHC on:\n{so}");

    let mcap = out.join("walk.mcap");
    let (so, _) = ok(&["convert", &m, "--out", mcap.to_str().unwrap()]);
    assert!(so.contains("536 GNSS fixes"), "{so}");
    let (so, _) = ok(&["inspect", mcap.to_str().unwrap()]);
    assert!(so.contains("GNSS: 536 fixes"), "{so}");

    // a walker's course does not follow the phone's heading: the GNSS sync says so instead of
    // printing a delay at the edge of its window
    let o = egi(&["sync", &m, "--reference", "gnss"]);
    let text = String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() || text.contains("edge of the search window"), "{text}");
}

#[test]
fn husky_bag_runs_from_its_manifest_and_without_one() {
    let (so, _) = ok(&["run", &manifest("husky-ros1.toml"), "--outage-period-s", "40", "--outage-length-s", "15"]);
    assert!(so.contains("NHC"), "{so}");
    let bag = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/datasets/real-drives/husky-ros/test1.bag");
    let (so, se) = ok(&["inspect", bag]);
    assert!(so.contains("GNSS: 989 fixes"), "{so}");
    assert!((so.clone() + &se).contains("defaults (no manifest)"), "the bag's defaults are not said:\n{so}\n{se}");
}

#[test]
fn span_log_without_an_imu_rate_says_why_it_gives_no_drive() {
    let log = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/datasets/novatel/span_driver_propak6/propak6-span-fix.stream.bin"
    );
    let o = egi(&["run", log]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("--imu-rate-hz") && e.contains("INSPVAX") && e.contains("BESTGNSSPOS"), "{e}");
}
