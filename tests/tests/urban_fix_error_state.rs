//! The fixes' slowly varying error as a state, with the bounded way back, on the simulated
//! urban drive (navigation-grade IMU, data-sheet config otherwise): RMSE and max better on
//! every seed tried than the filter that takes the fixes' errors as white.

use egi_drive_io::load::scenario_drive_spec;
use egi_kernels::params::{URBAN_GNSS_MULTIPATH_STD_SCALE, URBAN_GNSS_MULTIPATH_TAU_S};
use egi_runner::run::{run_instance, PreparedDrive, RunOptions};

#[test]
fn modelling_the_fixes_slow_error_beats_white_fixes_on_every_urban_seed() {
    for seed in [2, 3, 23] {
        let mut spec = egi_datasets::sim::SimSpec::preset("urban");
        spec.seed = Some(seed);
        let ld = scenario_drive_spec(&spec).unwrap();
        let white = ld.base;
        assert_eq!(white.updates.gnss_multipath_std_scale, 0.0, "off in the data-sheet config");
        let mut modelled = white;
        modelled.updates.gnss_multipath_std_scale = URBAN_GNSS_MULTIPATH_STD_SCALE;
        modelled.updates.gnss_multipath_tau_s = URBAN_GNSS_MULTIPATH_TAU_S;
        modelled.updates.gnss_robust_way_back_bounded = true;
        let score = |p| {
            let prep = PreparedDrive::new(&ld.drive, p, &ld.init).unwrap();
            let m = run_instance(&prep, p, &RunOptions::default(), &mut |_| {});
            assert!(m.diverged.is_none(), "seed {seed}: {:?}", m.diverged);
            let e = m.pos_2d_m;
            ((e.sum_sq / e.count as f64).sqrt(), e.max_abs)
        };
        let ((rms_w, max_w), (rms_m, max_m)) = (score(&white), score(&modelled));
        eprintln!("seed {seed}: white {rms_w:.3}/{max_w:.2} m, modelled {rms_m:.3}/{max_m:.2} m (2D RMSE/max)");
        assert!(rms_m < 0.9 * rms_w, "seed {seed}: 2D RMSE {rms_m:.3} m modelled against {rms_w:.3} m white");
        assert!(max_m < max_w, "seed {seed}: max {max_m:.2} m modelled against {max_w:.2} m white");
    }
}
