//! `egi tune --smoothed`: candidates scored by their smoothed solution on the CPU backend, on a
//! short simulated drive (120 s open-sky, two parameters, 8 candidates); the outputs say which
//! solution the scores are of; the wgpu backends refuse the flag.

use std::path::Path;
use std::process::{Command, Output};

fn egi(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_egi"))
        .current_dir(dir)
        .args(args)
        .env_remove("EGI_RERUN")
        .env_remove("EGI_GPU_ADAPTER")
        .output()
        .expect("run egi")
}

fn ok(o: &Output) -> String {
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(o.status.success(), "egi failed:\n{out}\n{}", String::from_utf8_lossy(&o.stderr));
    out
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

const SPACE: &str = "[arw_deg_sqrt_h]\nmin = 0.003\nmax = 0.3\nscale = \"log\"\n\
                     [gnss_std_scale]\nmin = 0.3\nmax = 10.0\nscale = \"log\"\n";

fn tune_args<'a>(out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut a = vec!["tune", "short.mcap", "--space", "space.toml", "--candidates", "8", "--out", out];
    a.extend_from_slice(extra);
    a
}

/// The base candidate's score from a leaderboard.json (the drive's own config, the same in
/// both sweeps).
fn base_score(lb: &serde_json::Value) -> f64 {
    lb["entries"].as_array().unwrap().iter().find(|e| e["base"] == true).unwrap()["score"].as_f64().unwrap()
}

/// `RMSE forward → smoothed: 2D position F → S m` of `egi smooth`.
fn smooth_rmse_2d(out: &str) -> (f64, f64) {
    let line = out.lines().find(|l| l.starts_with("RMSE forward → smoothed")).unwrap_or_else(|| panic!("{out}"));
    let nums: Vec<f64> = line
        .split(|c: char| !(c.is_ascii_digit() || c == '.'))
        .filter(|t| !t.is_empty() && *t != "." && *t != "2")
        .filter_map(|t| t.parse().ok())
        .collect();
    (nums[0], nums[1])
}

#[test]
fn smoothed_tuning_scores_the_smoothed_solution_and_says_so() {
    let d = tempfile::Builder::new().prefix("egi-tune-smoothed-").tempdir().unwrap();
    let dir = d.path();
    std::fs::write(dir.join("space.toml"), SPACE).unwrap();
    ok(&egi(dir, &["simulate", "--scenario", "open-sky", "--duration-s", "120", "--out", "short.mcap"]));

    let sm_out = ok(&egi(dir, &tune_args("sm", &["--smoothed", "--backend", "cpu"])));
    let fw_out = ok(&egi(dir, &tune_args("fw", &["--backend", "cpu"])));

    // the outputs say which solution the scores are of
    assert!(sm_out.contains("scores are of the smoothed solution"), "{sm_out}");
    assert!(sm_out.contains("score (train, smoothed): best"), "{sm_out}");
    assert!(sm_out.contains("backend: cpu smoother"), "{sm_out}");
    assert!(sm_out.contains("Accuracy of the tuned config's smoothed solution (CPU smoother"), "{sm_out}");
    assert!(fw_out.contains("score (train, forward (real-time)): best"), "{fw_out}");
    assert!(!fw_out.contains("smoothed"), "{fw_out}");
    let best = read(&dir.join("sm/best.toml"));
    assert!(best.starts_with("# Tuned by") && best.contains("with --smoothed"), "{best}");
    assert!(best.contains("scored_on = \"smoothed\""), "{best}");
    let fw_best = read(&dir.join("fw/best.toml"));
    assert!(fw_best.contains("of the forward (real-time) filter's solution"), "{fw_best}");
    assert!(read(&dir.join("sm/leaderboard.csv")).lines().next().unwrap().contains(",smoothed_score,"));
    assert!(read(&dir.join("fw/leaderboard.csv")).lines().next().unwrap().contains(",score,"));
    let sm_lb: serde_json::Value = serde_json::from_str(&read(&dir.join("sm/leaderboard.json"))).unwrap();
    let fw_lb: serde_json::Value = serde_json::from_str(&read(&dir.join("fw/leaderboard.json"))).unwrap();
    assert_eq!(sm_lb["scored_on"], "smoothed");
    assert_eq!(fw_lb["scored_on"], "forward");

    // the same candidate (the base config) scores differently, and its smoothed score is the
    // 2D RMSE `egi smooth` reports for the same drive and config at the same 10 Hz epochs
    let (sm_base, fw_base) = (base_score(&sm_lb), base_score(&fw_lb));
    assert!((sm_base - fw_base).abs() > 1e-3 * fw_base, "smoothed {sm_base} vs forward {fw_base}");
    let (f, s) = smooth_rmse_2d(&ok(&egi(dir, &["smooth", "short.mcap", "--every-n", "20"])));
    assert!((s - sm_base).abs() <= 0.0005 + 1e-9, "egi smooth {s} m vs the smoothed score {sm_base}");
    assert!((f - fw_base).abs() <= 0.0005 + 1e-9, "egi smooth forward {f} m vs the forward score {fw_base}");

    // and the tuned config, smoothed by `egi smooth --config`, gives its tuned score
    let best_id = sm_lb["best_id"].as_u64().unwrap();
    let best_score =
        sm_lb["entries"].as_array().unwrap().iter().find(|e| e["id"] == best_id).unwrap()["score"].as_f64().unwrap();
    let (_, s) =
        smooth_rmse_2d(&ok(&egi(dir, &["smooth", "short.mcap", "--config", "sm/best.toml", "--every-n", "20"])));
    assert!((s - best_score).abs() <= 0.0005 + 1e-9, "egi smooth --config {s} m vs the best score {best_score}");
    assert!(best_score < sm_base, "best {best_score} vs base {sm_base}");

    // a resumed smoothed sweep without --smoothed is refused (its journal holds smoothed scores)
    let o = egi(dir, &["tune", "short.mcap", "--resume", "sm", "--backend", "cpu"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("smoothed"), "{err}");
}

#[test]
fn smoothed_tuning_on_a_wgpu_backend_is_an_error_naming_the_flag() {
    let d = tempfile::Builder::new().prefix("egi-tune-smoothed-gpu-").tempdir().unwrap();
    let dir = d.path();
    std::fs::write(dir.join("space.toml"), SPACE).unwrap();
    ok(&egi(dir, &["simulate", "--scenario", "open-sky", "--duration-s", "30", "--out", "short.mcap"]));
    for backend in ["gpu", "software"] {
        let o = egi(dir, &tune_args("out", &["--smoothed", "--backend", backend]));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "--smoothed --backend {backend} succeeded");
        assert!(
            err.contains("--smoothed") && err.contains(&format!("--backend {backend}")) && err.contains("CPU"),
            "{err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// On a drive without truth the truth objectives cannot score a smoothed trajectory: the error
/// says so and names the objective that needs none.
#[test]
fn smoothed_tuning_without_truth_is_an_error_naming_the_no_truth_objective() {
    let d = tempfile::Builder::new().prefix("egi-tune-smoothed-notruth-").tempdir().unwrap();
    let m = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/manifests/rtklibexplorer-walk.toml");
    let o = egi(d.path(), &["tune", m, "--smoothed", "--candidates", "8", "--out", "out"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    assert!(err.contains("has no truth") && err.contains("--smoothed") && err.contains("outage"), "{err}");
    assert!(!d.path().join("out/journal.jsonl").exists());
}
