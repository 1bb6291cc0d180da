//! The truth trajectory from the real KF-GINS GNSS track, and smoothness of the truth.

use egi_datasets::sim::path::{parse_kf_gins_gnss_text, trajectory_from_track, FitOptions};
use egi_datasets::sim::Trajectory;

const TRACK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/datasets/kf-gins/GNSS-RTK.txt");

fn track() -> egi_datasets::sim::path::TrackFit {
    let text = std::fs::read_to_string(TRACK).expect("the shared KF-GINS track");
    let fixes = parse_kf_gins_gnss_text(&text, TRACK).unwrap();
    assert_eq!(fixes.len(), 3413);
    let opts = FitOptions { knot_step_s: 1.0, pos_lambda: 0.05, angle_lambda: 1.0, roll_gain: -0.08 };
    trajectory_from_track(&fixes, &opts).unwrap()
}

/// Largest jump of ω_ib^b and f^b across t (±1 µs), rad/s and m/s².
fn jumps(tr: &Trajectory, t: f64) -> (f64, f64) {
    let (w0, f0) = tr.eval(t - 1e-6).imu_rates();
    let (w1, f1) = tr.eval(t + 1e-6).imu_rates();
    ((w1 - w0).norm(), (f1 - f0).norm())
}

#[test]
fn kf_gins_track_has_its_stops_distance_and_a_close_fit() {
    let tf = track();
    let t0 = tf.trajectory.t_start_s;
    eprintln!(
        "track: {} stops, first static {:.0} s, distance {:.0} m, residual RMS {:.3} m, max {:.3} m",
        tf.stops_s.len(),
        tf.stops_s[0][1] - tf.stops_s[0][0],
        tf.distance_m,
        tf.rms_residual_h_m,
        tf.max_residual_h_m
    );
    // README: 21 stops of 5 s or more (the first is the 111 s static start), about 28 km
    assert_eq!(tf.stops_s.len(), 21);
    assert!(tf.stops_s[0][0] == t0 && (tf.stops_s[0][1] - t0 - 111.0).abs() <= 2.0, "{:?}", tf.stops_s[0]);
    assert!((tf.distance_m - 28_000.0).abs() < 1500.0, "{}", tf.distance_m);
    assert!(tf.rms_residual_h_m < 0.10 && tf.max_residual_h_m < 0.6);
    // exactly static inside the stops
    for s in &tf.trajectory.stops {
        let a = tf.trajectory.eval(s.t_start_s + s.blend_in_s + 0.01);
        let b = tf.trajectory.eval(s.t_end_s - s.blend_out_s - 0.01);
        assert_eq!(a.vel_ned_m_s, nalgebra::Vector3::zeros());
        assert_eq!(a.rpy_rad, b.rpy_rad);
        assert_eq!((a.lat_rad, a.lon_rad, a.h_m), (b.lat_rad, b.lon_rad, b.h_m));
        assert_eq!(a.omega_nb_body_rad_s, nalgebra::Vector3::zeros());
    }
}

#[test]
fn angular_rate_and_specific_force_are_continuous() {
    let tf = track();
    let tr = &tf.trajectory;
    let mut worst = (0.0f64, 0.0f64);
    // across every stop edge and blend edge, and every knot of the whole drive
    let mut ts: Vec<f64> =
        tr.stops.iter().flat_map(|s| [s.t_start_s + s.blend_in_s, s.t_end_s - s.blend_out_s, s.t_end_s]).collect();
    ts.extend((1..3400).map(|k| tr.t_start_s + k as f64));
    let mut at = 0.0;
    for t in ts.into_iter().filter(|&t| t > tr.t_start_s && t < tr.t_end_s) {
        let (w, f) = jumps(tr, t);
        if f > worst.1 {
            at = t - tr.t_start_s;
        }
        worst = (worst.0.max(w), worst.1.max(f));
    }
    eprintln!("(largest f jump at {at:.3} s into the drive)");
    eprintln!("largest jump across 2 µs: ω {:.2e} rad/s, f {:.2e} m/s²", worst.0, worst.1);
    // a discontinuity would show as a jump independent of the 2 µs window; continuous signals
    // change by at most (rate of change) × 2 µs
    assert!(worst.0 < 1e-5 && worst.1 < 1e-4, "{worst:?}");
    // and the maximum rates are those of a car
    let (mut wmax, mut amax) = (0.0f64, 0.0f64);
    let mut t = tr.t_start_s;
    while t < tr.t_end_s {
        let k = tr.eval(t);
        wmax = wmax.max(k.omega_nb_body_rad_s.norm());
        amax = amax.max(k.accel_ned_m_s2.norm());
        t += 0.05;
    }
    eprintln!("max body rate {:.1} deg/s, max acceleration {:.2} m/s²", wmax.to_degrees(), amax);
    assert!(wmax.to_degrees() < 60.0 && amax < 6.0, "{wmax} {amax}");
}

#[test]
fn bad_track_text_names_file_and_line() {
    let e = parse_kf_gins_gnss_text("1 2 3 4 5 6 7\n1 2 x 4 5 6 7\n", "g.txt").unwrap_err();
    assert!(e.to_string().starts_with("g.txt:2:"), "{e}");
    let e = parse_kf_gins_gnss_text("1 2 3\n", "g.txt").unwrap_err();
    assert!(e.to_string().contains("g.txt:1"), "{e}");
}
