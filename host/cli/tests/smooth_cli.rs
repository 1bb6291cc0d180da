//! `egi smooth` over each kind of drive: the built-in one, a simulated MCAP drive, a drive
//! manifest of a real recording; the KF-GINS-layout outputs, the accuracy tables with truth
//! and the rerun recording with both passes.

use std::path::PathBuf;
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("egi-cli-smooth-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn egi(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_egi")).args(args).env_remove("EGI_RERUN").output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!stderr.contains("panicked"), "egi panicked: {stderr}");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).to_string(), stderr)
}

fn ok(args: &[&str]) -> String {
    let (code, out, err) = egi(args);
    assert_eq!(code, 0, "egi {args:?}:\n{out}\n{err}");
    out
}

#[test]
fn smooth_writes_kf_gins_outputs_tables_and_a_recording_of_both_passes() {
    let dir = scratch("default");
    let (nav, std, rrd) = (dir.join("s.nav"), dir.join("s_std.txt"), dir.join("s.rrd"));
    let out = ok(&[
        "smooth",
        "default",
        "--every-n",
        "20",
        "--nav-out",
        nav.to_str().unwrap(),
        "--std-out",
        std.to_str().unwrap(),
        "--rerun",
        rrd.to_str().unwrap(),
    ]);
    assert!(out.contains("Forward filter against truth") && out.contains("Smoothed against truth"), "{out}");
    assert!(out.contains("wrote rerun recording"), "{out}");
    let epochs = std::fs::read_to_string(&nav).unwrap().lines().count();
    // 456 s less the alignment: the default drive's shaking (vibrating) static start is aligned
    // to its end (59 s), not to a settled heading (about 31 s without vibration)
    assert!(epochs > 3900, "{epochs} epochs at 10 Hz");
    assert_eq!(std::fs::read_to_string(&std).unwrap().lines().count(), epochs);
    let list = ok(&["view", "--list", rrd.to_str().unwrap()]);
    for e in [
        "world/reference",
        "world/passes/forward",
        "top/passes/smoothed",
        "map/passes/smoothed",
        "errors/position/north/forward/error",
        "errors/position/north/smoothed/plus_3sigma",
        "errors/attitude/yaw/smoothed/minus_3sigma",
        "map/gnss/rtk_fixed",
        "summary",
    ] {
        assert!(list.contains(e), "{e} missing from\n{list}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn smooth_takes_an_mcap_drive_and_a_manifest() {
    let dir = scratch("kinds");
    let mcap = dir.join("tunnel.mcap");
    ok(&["simulate", "--scenario", "tunnel", "--seed", "2", "--out", mcap.to_str().unwrap()]);
    let rrd = dir.join("t.rrd");
    let out = ok(&["smooth", mcap.to_str().unwrap(), "--every-n", "20", "--rerun", rrd.to_str().unwrap()]);
    assert!(out.contains("Smoothed against truth"), "{out}");
    let list = ok(&["view", "--list", rrd.to_str().unwrap()]);
    assert!(list.contains("world/gnss_outages") && list.contains("gnss_outage"), "the tunnel is not drawn:\n{list}");
    // a real recording from its manifest: no truth, so no tables; its GNSS gaps are the outages
    let m = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/manifests/rtklibexplorer-walk.toml");
    let (nav, rrd) = (dir.join("walk.nav"), dir.join("walk.rrd"));
    let out = ok(&["smooth", m, "--nav-out", nav.to_str().unwrap(), "--rerun", rrd.to_str().unwrap()]);
    assert!(!out.contains("against truth") && out.contains("wrote"), "{out}");
    let text = std::fs::read_to_string(&nav).unwrap();
    assert!(text.lines().count() > 1000);
    // its RTKLIB times are GPS time: the week of the recording (2025-08-28, a Thursday) and
    // the seconds of that week, KF-GINS's first two columns
    for l in text.lines() {
        let mut f = l.split_whitespace();
        let (week, sow) = (f.next().unwrap(), f.next().unwrap().parse::<f64>().unwrap());
        assert!(week == "2381" && (4.0 * 86_400.0..5.0 * 86_400.0).contains(&sow), "{l}");
    }
    let list = ok(&["view", "--list", rrd.to_str().unwrap()]);
    assert!(list.contains("world/passes/smoothed") && !list.contains("errors/"), "{list}");
    let _ = std::fs::remove_dir_all(&dir);
}
