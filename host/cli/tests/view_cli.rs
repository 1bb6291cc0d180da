//! `--rerun` writes a recording that `egi view --list` decodes;
//! `egi view` without a viewer says how to get one; bad recordings are errors naming the file.

use std::path::PathBuf;
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("egi-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn egi_env(args: &[&str], env: &[(&str, &str)]) -> (i32, String, String) {
    let mut c = Command::new(env!("CARGO_BIN_EXE_egi"));
    c.args(args).env_remove("EGI_RERUN");
    for (k, v) in env {
        c.env(k, v);
    }
    let out = c.output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!stderr.contains("panicked"), "egi panicked: {stderr}");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).to_string(), stderr)
}

#[test]
fn sync_and_run_recordings_list_and_view_errors() {
    let dir = scratch("issue8");
    let rrd = dir.join("sync.rrd");
    let (code, out, err) = egi_env(&["sync", "--duration-s", "120", "--rerun", rrd.to_str().unwrap()], &[]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains("wrote rerun recording"), "{out}");
    let (code, out, err) = egi_env(&["view", "--list", rrd.to_str().unwrap()], &[]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("sync/correlation") && out.contains("sync/peak") && out.contains("blueprint messages"),
        "{out}"
    );

    // a run recording of the default drive
    let run_rrd = dir.join("run.rrd");
    let (code, out, err) = egi_env(&["run", "default", "--rerun", run_rrd.to_str().unwrap()], &[]);
    assert_eq!(code, 0, "{out}{err}");
    let (_, list, _) = egi_env(&["view", "--list", run_rrd.to_str().unwrap()], &[]);
    for e in [
        "world/reference",
        "top/candidates/best_1",
        "map/gnss/rtk_fixed",
        "errors/position/north/plus_3sigma",
        "nis/gnss/nis",
        "imu/gyro_bias/x/true",
    ] {
        assert!(list.contains(e), "{e} missing from\n{list}");
    }
    assert!(!list.contains("tuning/"), "a run has no landscape");

    // no viewer on the PATH: the error says how to get it
    let empty = dir.join("empty-path");
    std::fs::create_dir_all(&empty).unwrap();
    let (code, _, err) = egi_env(&["view", rrd.to_str().unwrap()], &[("PATH", empty.to_str().unwrap())]);
    assert_ne!(code, 0);
    assert!(err.contains("pip install rerun-sdk==0.36.3"), "{err}");
    // a missing file, a truncated file
    let (code, _, err) = egi_env(&["view", dir.join("nope.rrd").to_str().unwrap()], &[]);
    assert_ne!(code, 0);
    assert!(err.contains("nope.rrd"), "{err}");
    let bytes = std::fs::read(&run_rrd).unwrap();
    let cut = dir.join("cut.rrd");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let (code, _, err) = egi_env(&["view", "--list", cut.to_str().unwrap()], &[]);
    assert_ne!(code, 0);
    assert!(err.contains("cut.rrd") && err.contains("byte"), "{err}");
    // --rerun with --kf-gins is refused with a reason
    let (code, _, err) = egi_env(&["run", "--kf-gins", "x.yaml", "--rerun", "y.rrd"], &[]);
    assert_ne!(code, 0);
    assert!(err.contains("--rerun"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
