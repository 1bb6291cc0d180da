//! `egi eval --report DIR` writes a Markdown report with the tables, the accuracy
//! class and an error-vs-time plot.

use std::process::Command;

#[test]
fn eval_report_has_tables_class_and_plot() {
    let d = std::env::temp_dir().join(format!("egi-cli-{}-eval-report", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    // a truth and a result 3 cm north of it
    let line = |t: f64, lat: f64| format!("0 {t:.3} {lat:.10} 114.4718632047 20.899 1.0 0.0 0.0 0.5 -1.0 10.0\n");
    let dlat = 0.03 / 110_800.0; // ≈ 3 cm of latitude in degrees
    let truth: String = (0..100).map(|k| line(1000.0 + k as f64, 30.4447873701)).collect();
    let nav: String = (0..100).map(|k| line(1000.0 + k as f64, 30.4447873701 + dlat)).collect();
    std::fs::write(d.join("truth.nav"), truth).unwrap();
    std::fs::write(d.join("result.nav"), nav).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_egi"))
        .args(["eval", "--nav"])
        .arg(d.join("result.nav"))
        .arg("--truth")
        .arg(d.join("truth.nav"))
        .arg("--report")
        .arg(d.join("rep"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("active control"), "{stdout}");
    let md = std::fs::read_to_string(d.join("rep/report.md")).unwrap();
    assert!(md.contains("RMSE") && md.contains("active control"), "{md}");
    let svg = std::fs::read_to_string(d.join("rep/error-vs-time.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("polyline"), "no curve in the plot");
    let _ = std::fs::remove_dir_all(&d);
}
