//! Benchmark (issue 7): a real 4096-candidate sweep on the default drive; prints candidates per
//! second of backend time. `cargo run --release -p egi-tests --example sweep_4096 -- [cpu|software|gpu] [N]`
use egi_host::load;
use egi_host::tune::{tune, BackendChoice, TuneConfig};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let backend: BackendChoice = args.get(1).map(String::as_str).unwrap_or("cpu").parse().unwrap();
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(4096);
    let dir = std::env::temp_dir().join(format!("egi-sweep4096-{}", std::process::id()));
    let cfg = TuneConfig {
        train: vec![load::default_drive(None).unwrap()],
        validation: vec![],
        space: None,
        strategy: "sobol".into(),
        candidates: n,
        objective: "rmse2d=1,heading=10".parse().unwrap(),
        backend,
        seed: 1,
        out_dir: dir.clone(),
        progress: false,
        tau_steps_ms: vec![5.0, 1.0, 0.2, 0.05],
        resume: false,
        outage: None,
    };
    let t = std::time::Instant::now();
    let o = tune(cfg).unwrap();
    println!("{}", o.report.summary());
    println!("wall {:.1} s for {} distinct candidates ({} evaluated): {:.2} candidate-drives/s of backend time", t.elapsed().as_secs_f64(), o.report.candidates, o.report.evaluated_now, o.report.candidates_per_s);
    let _ = std::fs::remove_dir_all(&dir);
}
