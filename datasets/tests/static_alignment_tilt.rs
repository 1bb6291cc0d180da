//! The static alignment's roll and pitch on a simulated IMU1000 (issue 26): at rest the tilt is
//! what the accelerometers level to, so its error is what the IMU's drawn errors (axis
//! misalignment, bias, scale) put into the mean specific force, ≈ 15 µrad, whatever the
//! filter's accelerometer-bias prior. With the data-sheet prior (1 mg) the fine alignment
//! used to move along the unobservable tilt/horizontal-bias direction by 50-190 µrad (seed 2:
//! roll −114 µrad where the IMU explains −17 µrad) and hand the wrong pair to the run.

use egi_datasets::presets::imu_preset;
use egi_datasets::sim::{simulate, SimSpec};
use egi_kernels::align::{static_alignment, FineAlignConfig};
use egi_kernels::earth::normal_gravity_m_s2;
use egi_kernels::rot::dcm_from_euler;
use egi_kernels::FilterParams;
use nalgebra::{Matrix3, Vector3};

/// Roll and pitch that levelling the drawn IMU errors' specific force gives, minus the truth.
fn levelling_error_rad(drive: &egi_datasets::Drive) -> [f64; 2] {
    let t = drive.truth[0];
    let e = &drive.meta.sim.as_ref().unwrap().imu_errors;
    let g = normal_gravity_m_s2(t.lat_rad, t.h_m);
    let f_true = dcm_from_euler(&t.rpy_rad).transpose() * Vector3::new(0.0, 0.0, -g);
    let m = Matrix3::from_fn(|i, j| e.accel_misalignment[i][j]);
    let s = Matrix3::from_diagonal(&Vector3::from(e.accel_scale_initial));
    let f = (Matrix3::identity() + s + m) * f_true + Vector3::from(e.accel_bias_initial_m_s2);
    let roll = (-f.y).atan2(-f.z);
    let pitch = f.x.atan2(f.y.hypot(f.z));
    [roll - t.rpy_rad[0], pitch - t.rpy_rad[1]]
}

#[test]
fn static_alignment_tilt_is_the_levelling_of_the_imu_errors_under_a_data_sheet_bias_prior() {
    let sheet = imu_preset("imu1000-spec").unwrap().oracle_noise();
    let params = FilterParams { imu_noise: sheet, ..FilterParams::default() };
    for seed in 1..=4u64 {
        let mut spec = SimSpec::preset("tunnel");
        spec.seed = Some(seed);
        spec.duration_override_s = Some(60.0); // the tunnel drive starts with 90 s at rest
        spec.reference_imu = Some(String::new());
        // a quiet IMU: with the car's idle vibration the data-sheet thresholds end the fine
        // alignment after its first window (roll 0.4-0.6° off); the runner raises them to the
        // start's own vibration first (`egi_drive_io::static_learn::alignment_thresholds`)
        spec.vibration = Some("none".into());
        let d = simulate(&spec).unwrap();
        let fix = d.gnss[0];
        let r =
            static_alignment(&d.imu, fix.lat_rad, fix.lon_rad, fix.h_m, &params, &FineAlignConfig::default()).unwrap();
        let t = d.truth[0];
        let err = [r.initial.nav.rpy_rad[0] - t.rpy_rad[0], r.initial.nav.rpy_rad[1] - t.rpy_rad[1]];
        let lvl = levelling_error_rad(&d);
        for k in 0..2 {
            // white noise over the ≈ 30 s static window levels to ≈ 1 µrad; 10 µrad is the bound
            assert!(
                (err[k] - lvl[k]).abs() < 10e-6,
                "seed {seed}: {} error {:.1} µrad, the IMU's errors level to {:.1} µrad",
                ["roll", "pitch"][k],
                err[k] * 1e6,
                lvl[k] * 1e6
            );
        }
        // the horizontal accelerometer bias handed over is zero (its prior mean), not the
        // tilt's counterpart
        let c = dcm_from_euler(&r.initial.nav.rpy_rad);
        let b_n = c * Vector3::from(r.initial.accel_bias_m_s2);
        assert!(b_n.x.hypot(b_n.y) < 1e-9, "seed {seed}: horizontal bias {:.3e} m/s²", b_n.x.hypot(b_n.y));
    }
}
