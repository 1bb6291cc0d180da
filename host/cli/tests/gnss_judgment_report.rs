//! `egi run` says what the GNSS judgment decided: accepted, down-weighted (of which on the
//! way back) and excluded, adding up to the fixes of the drive; with the judgment off in the
//! config it says so and names the key.

use std::path::{Path, PathBuf};
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("egi-judgment-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn egi(args: &[&str]) -> (String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_egi")).args(args).output().expect("run egi");
    let (stdout, stderr) =
        (String::from_utf8_lossy(&out.stdout).to_string(), String::from_utf8_lossy(&out.stderr).to_string());
    assert_eq!(out.status.code(), Some(0), "egi {args:?}:\n{stdout}\n{stderr}");
    (stdout, stderr)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A 4-minute urban drive (multipath, wrong fixes and outliers) after a 60 s static start.
fn urban_drive(dir: &Path) -> PathBuf {
    let text = "name = \"judged\"\ndescription = \"a short urban drive\"\nseed = 5\nimu = \"imu1000-spec\"\ngnss_env = \"urban\"\nlever_arm_body_m = [0.0, 0.0, -1.0]\n\n[start]\nlat_deg = 30.0\nlon_deg = 114.0\nh_m = 20.0\nheading_deg = 30.0\nt0_s = 300000.0\n\n[[segment]]\nkind = \"static\"\nduration_s = 60.0\nenv = \"open-sky\"\n\n[[segment]]\nkind = \"accelerate\"\nto_speed_m_s = 10.0\naccel_m_s2 = 1.0\nenv = \"urban\"\n\n[[segment]]\nkind = \"cruise\"\ndistance_m = 1800.0\n";
    let p = dir.join("scenario.toml");
    std::fs::write(&p, text).unwrap();
    let mcap = dir.join("d.mcap");
    egi(&["simulate", "--scenario", s(&p), "--out", s(&mcap)]);
    mcap
}

/// The counts of the judgment line: (accepted, down-weighted, way back, excluded, on a fault
/// track, fixes).
fn judgment_counts(stdout: &str) -> (u64, u64, u64, u64, u64, u64) {
    let line = stdout
        .lines()
        .find(|l| l.starts_with("GNSS judgment"))
        .unwrap_or_else(|| panic!("no judgment line:\n{stdout}"));
    let nums: Vec<u64> =
        line.split(|c: char| !c.is_ascii_digit()).filter(|w| !w.is_empty()).map(|w| w.parse().unwrap()).collect();
    // "… ≤ 30, excluded > 400): A accepted, D down-weighted (W on the way back), X excluded (F on
    // a fault track: …), of N fixes"
    let n = nums.len();
    assert!(n >= 6, "{line}");
    (nums[n - 6], nums[n - 5], nums[n - 4], nums[n - 3], nums[n - 2], nums[n - 1])
}

#[test]
fn egi_run_says_what_the_gnss_judgment_decided_for_every_fix() {
    let dir = scratch("on");
    let mcap = urban_drive(&dir);
    let drive = egi_datasets::mcap_drive::read_drive_mcap(&mcap).unwrap();
    let (out, _) = egi(&["run", s(&mcap)]);
    let (accepted, down, way_back, excluded, fault_track, fixes) = judgment_counts(&out);
    assert_eq!(accepted + down + excluded, fixes, "{out}");
    assert!(way_back <= down && fault_track <= excluded, "{out}");
    // every fix after the filter's start is judged (the first ones fall into the alignment)
    assert!(
        fixes as usize <= drive.gnss.len() && fixes as usize + 70 >= drive.gnss.len(),
        "{fixes} of {}",
        drive.gnss.len()
    );
    assert!(down + excluded > 0, "an urban drive has fixes the judgment does not take at full weight:\n{out}");

    // off: said, with the key that turns it on
    let cfg = dir.join("off.toml");
    let mut file = egi_config::FilterConfigFile::from_params(&egi_kernels::FilterParams::default(), None);
    file.updates.gnss_robust_k0_chi2 = 0.0;
    file.write(&cfg).unwrap();
    let (out, _) = egi(&["run", s(&mcap), "--config", s(&cfg)]);
    assert!(out.contains("the judgment is off: updates.gnss_robust_k0_chi2 = 0"), "{out}");
}
