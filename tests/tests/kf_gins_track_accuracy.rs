//! The real 57-minute RTK track with a Leador-A15-grade IMU
//! simulated on it, written in KF-GINS formats and run through the KF-GINS drop-in with
//! KF-GINS's demo noise values: horizontal RMSE ≤ 1.0 cm and heading RMSE ≤ 0.006°.

use egi_datasets::kfgins::{self, ReadMode};
use egi_datasets::sim::{simulate, SimSpec};
use egi_host::export;
use egi_kernels::ImuNoise;
use egi_runner::{eval, kfgins_run};

#[test]
fn kf_gins_track_with_leador_a15_meets_the_accuracy_targets() {
    let mut spec = SimSpec::preset("kf-gins-track");
    spec.imu_preset = Some("leador-a15".into());
    spec.imu_delay_s = Some(0.0);
    let drive = simulate(&spec).expect("simulate kf-gins-track");
    let dir = egi_tests::scratch_dir("kf-gins-track");
    // the demo YAML's noise block, as the issue asks
    let p = export::write_kf_gins_triplet(&drive, &dir, &ImuNoise::kf_gins_demo(), 50.0).expect("write triplet");
    let s = kfgins_run::run_kf_gins(&p.yaml, None).expect("run --kf-gins");
    assert!(s.diverged.is_none(), "{:?}", s.diverged);
    assert!(s.gnss_updates > 3000, "only {} GNSS updates", s.gnss_updates);
    let nav = kfgins::read_nav(s.output_dir.join(kfgins::NAV_RESULT_FILE), ReadMode::Strict).unwrap().records;
    assert_eq!(nav.len(), s.epochs_written[0]);
    let truth = kfgins::read_nav(&p.truth, ReadMode::Strict).unwrap().records;
    let r = eval::evaluate(&nav, &truth).unwrap();
    eprintln!("{}", r.to_table());
    assert!(r.position_2d_m.rmse <= 0.010, "horizontal RMSE {:.4} m > 1.0 cm", r.position_2d_m.rmse);
    assert!(r.heading_deg.rmse <= 0.006, "heading RMSE {:.5}° > 0.006°", r.heading_deg.rmse);
    let _ = std::fs::remove_dir_all(&dir);
}
