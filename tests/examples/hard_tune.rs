//! Experiment (issue 7): tune from the KF-GINS demo YAML on a drive unlike it, validate on
//! another seed, and compare with the oracle (the simulator's true noise, GNSS scale and delay).
//! (objective: `HARD_OBJECTIVE`, default rmse2d)
//! `cargo run --release -p egi-tests --example hard_tune -- SCENARIO OUT_DIR [CANDIDATES] [--no-tune]`
use egi_datasets::sim::{simulate, Scenario, SimSpec};
use egi_drive_io::load;
use egi_host::export::write_kf_gins_triplet;
use egi_host::tune::{tune, BackendChoice, TuneConfig};
use egi_runner::run::{run_instance, PreparedDrive, RunOptions};
use std::path::PathBuf;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let scenario = args.get(1).cloned().unwrap_or_else(|| "kf-gins-track-hard".into());
    let out = PathBuf::from(args.get(2).cloned().unwrap_or_else(|| "/tmp/exp/hard".into()));
    let candidates: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(64);
    let no_tune = args.iter().any(|a| a == "--no-tune");
    let sc = Scenario::load(&scenario).unwrap();
    let gnss_scale = sc.gnss_white_scale.unwrap_or(1.0);
    let mut loaded = Vec::new();
    for seed in [1u64, 2] {
        let mut spec = SimSpec::preset(&scenario);
        spec.seed = Some(seed);
        let t = std::time::Instant::now();
        let d = simulate(&spec).unwrap();
        let dir = out.join(format!("seed{seed}"));
        let p = write_kf_gins_triplet(&d, &dir, &egi_kernels::ImuNoise::kf_gins_demo(), 1.0).unwrap();
        let ld = load::load_drive(&p.yaml, Some(&p.truth)).unwrap();
        eprintln!("seed {seed}: simulated and exported in {:.1} s", t.elapsed().as_secs_f64());
        loaded.push((d, ld));
    }
    let opts = RunOptions::default();
    for (i, (d, ld)) in loaded.iter().enumerate() {
        let pd = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).unwrap();
        let mut oracle = ld.base;
        oracle.imu_noise = d.meta.true_imu_noise.unwrap();
        oracle.imu_time_offset_s = d.meta.true_imu_delay_s.unwrap();
        let mut oracle_r = oracle;
        oracle_r.updates.gnss_std_scale = [gnss_scale; egi_kernels::types::SolutionType::COUNT];
        let r = |p: &egi_kernels::FilterParams| run_instance(&pd, p, &opts, &mut |_| {}).pos_2d_m.rmse();
        let (yaml, o_imu, o_all) = (r(&ld.base), r(&oracle), r(&oracle_r));
        println!("seed {}: 2D RMSE YAML {yaml:.4} m, oracle IMU noise + tau {o_imu:.4} m ({:+.1} %), + GNSS scale {gnss_scale} {o_all:.4} m ({:+.1} %)", i + 1, 100.0 * (o_imu / yaml - 1.0), 100.0 * (o_all / yaml - 1.0));
    }
    if no_tune {
        return;
    }
    let (_, train) = loaded.remove(0);
    let (_, val) = loaded.remove(0);
    let cfg = TuneConfig {
        train: vec![train],
        validation: vec![val],
        space: None,
        strategy: egi_tuner::StrategyKind::Sobol,
        candidates,
        objective: std::env::var("HARD_OBJECTIVE").unwrap_or_else(|_| "rmse2d".into()).parse().unwrap(),
        backend: BackendChoice::Cpu,
        gpu: Default::default(),
        seed: 1,
        out_dir: out.join("tune"),
        progress: true,
        tau_steps_ms: egi_tuner::TauRefine::default().steps_ms,
        resume: false,
        outage: None,
        smoothed: false,
        outage_phases: 0,
        pick_rule: Default::default(),
        time_blocks: None,
        holdout_drives: None,
    };
    let _ = std::fs::remove_dir_all(out.join("tune"));
    let o = tune(cfg).unwrap();
    println!("{}", o.report.summary());
    println!(
        "train: YAML {:.4} -> tuned {:.4} m ({:+.1} %); validation: YAML {:?} -> tuned {:?}",
        o.report.base_score,
        o.report.best.score,
        100.0 * (o.report.best.score / o.report.base_score - 1.0),
        o.report.base_validation_score,
        o.report.best.validation_score
    );
}
