//! Benchmark (issues 6, 7): a real 4096-candidate sweep on a built-in drive (default: the
//! 57-minute `kf-gins-track`); prints wall time and candidates per second of backend time.
//! `cargo run --release -p egi-tests --example sweep_4096 -- [cpu|software|gpu] [N] [SCENARIO]`
use egi_drive_io::load;
use egi_host::tune::{tune, BackendChoice};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let backend: BackendChoice = args.get(1).map(String::as_str).unwrap_or("cpu").parse().unwrap();
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(4096);
    let dir = std::env::temp_dir().join(format!("egi-sweep4096-{}", std::process::id()));
    let scenario = args.get(3).map(String::as_str).unwrap_or("kf-gins-track");
    let t = std::time::Instant::now();
    let drive = load::scenario_drive(scenario, None).unwrap();
    println!("{}: {} IMU samples, simulated in {:.1} s", drive.name, drive.drive.imu.len(), t.elapsed().as_secs_f64());
    let mut cfg = egi_tests::cpu_sobol_sweep(drive, "rmse2d=1,heading=10", n, 1, dir.clone());
    cfg.progress = true;
    cfg.backend = backend;
    let t = std::time::Instant::now();
    let o = tune(cfg).unwrap();
    println!("{}", o.report.summary());
    println!(
        "wall {:.1} s for {} distinct candidates ({} evaluated): {:.2} candidate-drives/s of backend time",
        t.elapsed().as_secs_f64(),
        o.report.candidates,
        o.report.evaluated_now,
        o.report.candidates_per_s
    );
    let _ = std::fs::remove_dir_all(&dir);
}
