//! Experiment (issue 7): the no-truth workflow of the paper — IMU noise from an Allan analysis
//! of a separate static recording, then the GNSS σ scales and the IMU delay from the GNSS NLL on
//! the default drive (no truth used anywhere).
//! `cargo run --release -p egi-tests --example allan_then_nll -- [OBJECTIVE] [STATIC_HOURS] [SEED]`
use egi_calib::allan::{analyse, AllanOptions};
use egi_datasets::sim::{simulate, SimSpec};
use egi_drive_io::load;
use egi_host::tune::tune;
use egi_tuner::space::{ParamId, ParamSpec, Scale, SearchSpace};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let objective = args.get(1).cloned().unwrap_or_else(|| "nll".into());
    let hours: f64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(2.0);
    let seed: u64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(3);
    let mut spec = SimSpec::preset("static");
    spec.duration_override_s = Some(hours * 3600.0);
    let stat = simulate(&spec).unwrap();
    let rep = analyse(&stat.imu, &AllanOptions::default()).unwrap();
    println!("{}", rep.to_table());
    let mut ld = load::default_drive(None).unwrap();
    let allan = rep.to_config(&ld.base).to_params().unwrap();
    ld.base.imu_noise = allan.imu_noise;
    let g = ld.base.updates.gnss_std_scale[0];
    let space = SearchSpace::new(vec![
        ParamSpec::free(ParamId::GnssStdScale, g * 0.3, g * 10.0, Scale::Log),
        ParamSpec::free(ParamId::ImuTimeOffsetMs, -20.0, 20.0, Scale::Linear),
    ])
    .unwrap();
    let dir = std::env::temp_dir().join(format!("egi-allan-nll-{}", std::process::id()));
    let mut cfg = egi_tests::cpu_sobol_sweep(ld, &objective, 16, seed, dir.clone());
    cfg.space = Some(space);
    let o = tune(cfg).unwrap();
    println!("{}", o.report.summary());
    println!("true delay {:?} ms", o.true_delay_ms);
    let _ = std::fs::remove_dir_all(&dir);
}
