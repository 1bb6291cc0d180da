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

/// A car that pulls away straight at a steady 1.2 m/s² changes |f| by 0.07 m/s² and turns
/// nothing: under thresholds raised to an idling engine's vibration the norm and rate tests
/// take the first seconds of motion for rest, and the fine alignment, which does not look at
/// the GNSS, held the car at zero velocity (σ 1 mm/s) into the drive (urban seed 7 with the
/// fixes of the first moving seconds missing: 4.8 m/s of velocity error at the hand-over and
/// 609 m of position error later). The horizontal specific force, levelled by the alignment's
/// own attitude, is the acceleration itself.
#[test]
fn fine_alignment_ends_where_a_steady_straight_pull_away_begins_whatever_the_vibration_thresholds() {
    let sheet = imu_preset("imu1000-spec").unwrap().oracle_noise();
    let mut params = FilterParams { imu_noise: sheet, ..FilterParams::default() };
    // thresholds an idling engine's vibration raises (the runner's alignment_thresholds)
    params.static_detect.accel_std_max_m_s2 = 0.5;
    params.static_detect.gyro_mean_max_rad_s = 1.0f64.to_radians();
    // run to the end of the static period: no settling on the heading
    let cfg = FineAlignConfig { heading_std_threshold_rad: 0.0, ..FineAlignConfig::default() };
    for seed in [1u64, 7] {
        let mut spec = SimSpec::preset("urban"); // 90 s at rest, then 1.2 m/s² straight ahead
        spec.seed = Some(seed);
        spec.duration_override_s = Some(110.0);
        spec.reference_imu = Some(String::new());
        let d = simulate(&spec).unwrap();
        let t0 = d.truth[0].t_s;
        let moving_from_s = d.truth.iter().find(|n| n.vel_ned_m_s[0].hypot(n.vel_ned_m_s[1]) > 0.01).unwrap().t_s;
        assert!((moving_from_s - t0 - 90.0).abs() < 0.5, "the scenario starts moving at {:.1} s", moving_from_s - t0);
        let fix = d.gnss[0];
        let r = static_alignment(&d.imu, fix.lat_rad, fix.lon_rad, fix.h_m, &params, &cfg).unwrap();
        // a 1 s window: the first one that holds 0.2 s of the pull-away (0.24 m/s²) ends it
        let late_s = r.end_t_s - moving_from_s;
        assert!(late_s < 1.5, "seed {seed}: alignment ended {late_s:.2} s after the car pulled away");
        assert!(late_s > -5.0, "seed {seed}: alignment ended {:.2} s before the car moved", -late_s);
        let speed = r.initial.nav.vel_ned_m_s[0].hypot(r.initial.nav.vel_ned_m_s[1]);
        let true_speed = {
            let k = d.truth.partition_point(|n| n.t_s < r.initial.nav.t_s).min(d.truth.len() - 1);
            d.truth[k].vel_ned_m_s[0].hypot(d.truth[k].vel_ned_m_s[1])
        };
        assert!((speed - true_speed).abs() < 0.3, "seed {seed}: handed over {speed:.2} m/s at {true_speed:.2} m/s");
    }
}

/// The pull-away test is blind to the alignment's own attitude: a consumer IMU's fine
/// alignment moves its tilt by degrees while it estimates the accelerometer bias, and a test
/// that levelled each window by that attitude took the move for motion and ended the
/// alignment after its first window (ADIS16465 on the default drive, seed 1: 11 s of a 60 s
/// static start; 2.69 → 12.8 m 2D RMSE over the drive).
#[test]
fn fine_alignment_of_a_consumer_imu_runs_through_its_static_start() {
    let sheet = imu_preset("adis16465").unwrap().oracle_noise();
    let params = FilterParams { imu_noise: sheet, ..FilterParams::default() };
    let cfg = FineAlignConfig { heading_std_threshold_rad: 0.0, ..FineAlignConfig::default() };
    for seed in [1u64, 2] {
        let mut spec = SimSpec::preset("default"); // 60 s at rest
        spec.seed = Some(seed);
        spec.imu_preset = Some("adis16465".into());
        spec.duration_override_s = Some(50.0);
        spec.reference_imu = Some(String::new());
        spec.vibration = Some("none".into());
        let d = simulate(&spec).unwrap();
        let fix = d.gnss[0];
        let r = static_alignment(&d.imu, fix.lat_rad, fix.lon_rad, fix.h_m, &params, &cfg).unwrap();
        let static_s = r.end_t_s - d.imu[0].t_s;
        assert!(static_s > 45.0, "seed {seed}: alignment ended after {static_s:.1} s of a 50 s rest");
    }
}
