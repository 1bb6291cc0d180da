//! On the KF-GINS track simulated with true sensor errors unlike the demo YAML's
//! (`kf-gins-track-hard`: 6× the YAML's IMU noise, GNSS errors 1.5× the reported σ, 3 ms IMU
//! delay), the config tuned from that YAML beats the YAML's own values by ≥ 20 % in 2D RMSE on a
//! validation drive simulated with another seed. CI runs the first 15 minutes of the track with
//! a small sweep; BENCHMARKS.md has the whole 57-minute drive (−36.4 % on validation).

use egi_datasets::sim::{simulate, SimSpec};
use egi_drive_io::load;
use egi_host::export::write_kf_gins_triplet;
use egi_host::tune::{tune, BackendChoice, TuneConfig};
use egi_kernels::{ImuNoise, SolutionType};
use egi_runner::run::{run_instance, PreparedDrive, RunOptions};

#[test]
fn tuning_from_the_kf_gins_yaml_beats_it_by_20_percent_on_a_validation_seed() {
    let dir = egi_tests::scratch_dir("issue7-hard");
    let mut drives = Vec::new();
    let mut truths = Vec::new();
    for seed in [1u64, 2] {
        let mut spec = SimSpec::preset("kf-gins-track-hard");
        spec.seed = Some(seed);
        spec.duration_override_s = Some(900.0);
        let d = simulate(&spec).unwrap();
        // the demo YAML's noise block, as a user of KF-GINS would start from
        let p = write_kf_gins_triplet(&d, &dir.join(format!("seed{seed}")), &ImuNoise::kf_gins_demo(), 1.0).unwrap();
        drives.push(load::load_drive(&p.yaml, Some(&p.truth)).unwrap());
        truths.push(d.meta);
    }
    // the oracle: the simulator's true IMU noise, GNSS σ scale and delay on the YAML's updates
    let val = &drives[1];
    let pd = PreparedDrive::new(&val.drive, &val.base, &val.init).unwrap();
    let rmse =
        |p: &egi_kernels::FilterParams| run_instance(&pd, p, &RunOptions::default(), &mut |_| {}).pos_2d_m.rmse();
    let mut oracle = val.base;
    oracle.imu_noise = truths[1].true_imu_noise.unwrap();
    oracle.imu_time_offset_s = truths[1].true_imu_delay_s.unwrap();
    oracle.updates.gnss_std_scale = [1.5; SolutionType::COUNT];
    let (yaml_val, oracle_val) = (rmse(&val.base), rmse(&oracle));
    eprintln!("validation 2D RMSE: YAML {yaml_val:.4} m, oracle {oracle_val:.4} m");
    assert!(oracle_val <= 0.8 * yaml_val, "the drive is not unlike the YAML: oracle {oracle_val} vs YAML {yaml_val}");

    let cfg = TuneConfig {
        train: vec![drives.remove(0)],
        validation: vec![drives.remove(0)],
        space: None,
        strategy: egi_tuner::StrategyKind::Sobol,
        candidates: 16,
        objective: "rmse2d".parse().unwrap(),
        backend: BackendChoice::Cpu,
        gpu: Default::default(),
        seed: 1,
        out_dir: dir.join("tune"),
        progress: false,
        tau_steps_ms: vec![2.0],
        resume: false,
        outage: None,
        smoothed: false,
        outage_phases: 0,
        pick_rule: Default::default(),
        time_blocks: None,
        holdout_drives: None,
    };
    let o = tune(cfg).unwrap();
    let (base_val, best_val) = (o.report.base_validation_score.unwrap(), o.report.best.validation_score.unwrap());
    eprintln!(
        "train {:.4} -> {:.4} m; validation {base_val:.4} -> {best_val:.4} m",
        o.report.base_score, o.report.best.score
    );
    assert!(
        (base_val - yaml_val).abs() <= 1e-12 * yaml_val,
        "the sweep's base is not the YAML: {base_val} vs {yaml_val}"
    );
    assert!(
        best_val <= 0.8 * base_val,
        "tuned {best_val} m vs YAML {base_val} m on the validation seed: less than 20 % better"
    );
    assert!(
        best_val >= 0.95 * oracle_val,
        "tuned {best_val} m beats the oracle {oracle_val} m by more than 5 %: suspicious"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
