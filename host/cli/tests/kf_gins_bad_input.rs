//! Bad input to `egi run --kf-gins` gives an error naming the file and the line (or
//! the YAML field), a non-zero exit code and no panic.

use std::path::{Path, PathBuf};
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("egi-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A small valid KF-GINS setup: 3 s of static IMU at 200 Hz and 3 GNSS fixes.
fn write_setup(dir: &Path, imu_lines: &[String]) -> PathBuf {
    std::fs::write(dir.join("imu.txt"), imu_lines.join("\n") + "\n").unwrap();
    let gnss: String =
        (0..3).map(|k| format!("{}.0 30.4447873701 114.4718632047 20.899 0.01 0.01 0.02\n", 456300 + k)).collect();
    std::fs::write(dir.join("gnss.txt"), gnss).unwrap();
    let yaml = format!(
        "imupath: \"{0}/imu.txt\"\ngnsspath: \"{0}/gnss.txt\"\noutputpath: \"{0}/out\"\nimudatalen: 7\nimudatarate: 200\nstarttime: 456300\nendtime: -1\n\
initpos: [30.4447873701, 114.4718632047, 20.899]\ninitvel: [0, 0, 0]\ninitatt: [0.85, -2.03, 185.7]\ninitgyrbias: [0, 0, 0]\ninitaccbias: [0, 0, 0]\ninitgyrscale: [0, 0, 0]\ninitaccscale: [0, 0, 0]\n\
initposstd: [0.005, 0.004, 0.008]\ninitvelstd: [0.003, 0.004, 0.004]\ninitattstd: [0.003, 0.003, 0.023]\n\
imunoise:\n  arw: [0.003, 0.003, 0.003]\n  vrw: [0.03, 0.03, 0.03]\n  gbstd: [0.027, 0.027, 0.027]\n  abstd: [15.0, 15.0, 15.0]\n  gsstd: [300.0, 300.0, 300.0]\n  asstd: [300.0, 300.0, 300.0]\n  corrtime: 4.0\n\
antlever: [0.136, -0.301, -0.184]\n",
        dir.display()
    );
    let p = dir.join("kf-gins.yaml");
    std::fs::write(&p, yaml).unwrap();
    p
}

fn imu_lines() -> Vec<String> {
    (0..600).map(|k| format!("{:.3} 0 0 0 0 0 -0.049", 456299.0 + k as f64 * 0.005)).collect()
}

fn run(yaml: &Path) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_egi")).arg("run").arg("--kf-gins").arg(yaml).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!stderr.contains("panicked"), "egi panicked: {stderr}");
    (out.status.code().unwrap_or(-1), stderr)
}

#[test]
fn a_valid_setup_runs() {
    let d = scratch("valid");
    let (code, err) = run(&write_setup(&d, &imu_lines()));
    assert_eq!(code, 0, "{err}");
    assert!(d.join("out/KF_GINS_Navresult.nav").exists());
}

#[test]
fn bad_imu_lines_name_the_file_and_line() {
    let cases: [(&str, Box<dyn Fn(&mut Vec<String>)>); 4] = [
        ("malformed", Box::new(|l: &mut Vec<String>| l[10] = "456299.050 0 0 zero 0 0 -0.049".into())),
        ("nan", Box::new(|l: &mut Vec<String>| l[10] = "456299.050 0 0 NaN 0 0 -0.049".into())),
        ("duplicate", Box::new(|l: &mut Vec<String>| l[10] = l[9].clone())),
        ("backwards", Box::new(|l: &mut Vec<String>| l[10] = "456299.000 0 0 0 0 0 -0.049".into())),
    ];
    for (name, corrupt) in cases {
        let d = scratch(name);
        let mut l = imu_lines();
        corrupt(&mut l);
        let (code, err) = run(&write_setup(&d, &l));
        assert_ne!(code, 0, "{name}: exit code 0");
        assert!(err.contains("imu.txt:11"), "{name}: error does not name imu.txt:11: {err}");
    }
}

#[test]
fn missing_file_and_bad_yaml_fields_are_named() {
    let d = scratch("yaml");
    let yaml = write_setup(&d, &imu_lines());
    std::fs::remove_file(d.join("gnss.txt")).unwrap();
    let (code, err) = run(&yaml);
    assert_ne!(code, 0);
    assert!(err.contains("gnss.txt"), "{err}");

    let d = scratch("yaml2");
    let yaml = write_setup(&d, &imu_lines());
    let text = std::fs::read_to_string(&yaml).unwrap();
    std::fs::write(&yaml, text.replace("initvel: [0, 0, 0]\n", "")).unwrap();
    let (code, err) = run(&yaml);
    assert_ne!(code, 0);
    assert!(err.contains("initvel"), "missing field not named: {err}");

    std::fs::write(&yaml, text.replace("imudatarate: 200", "imudatarate: fast")).unwrap();
    let (code, err) = run(&yaml);
    assert_ne!(code, 0);
    assert!(err.contains("imudatarate"), "mistyped field not named: {err}");
}
