//! Round trip: the forward mechanization of error-free simulated increments returns the truth.

use egi_datasets::sim::{simulate, SimSpec};
use egi_datasets::Drive;
use egi_kernels::earth;
use egi_kernels::mech::{Increment, Mechanizer, NavNominal};
use egi_kernels::rot::wrap_pi;
use egi_kernels::NavState;
use nalgebra::Vector3;

/// Max position (m) and attitude (rad) error of the forward mechanization over the drive,
/// and the errors at the end.
/// Mechanize the drive's increments forward from `nav` (the state at the truth's first epoch),
/// calling `each(k, nav, truth)` after the k-th increment with the truth at its end.
fn mechanize_along(d: &Drive, mut nav: NavNominal, mut each: impl FnMut(usize, &NavNominal, &NavState)) {
    let mut m = Mechanizer::new();
    let mut prev_t = d.truth[0].t_s;
    for (k, s) in d.imu.iter().enumerate() {
        let inc = Increment {
            dtheta_rad: Vector3::from(s.dtheta_rad),
            dvel_m_s: Vector3::from(s.dvel_m_s),
            dt_s: s.t_s - prev_t,
        };
        prev_t = s.t_s;
        m.step(&mut nav, &inc);
        let tr = &d.truth[k + 1];
        assert_eq!(tr.t_s, s.t_s);
        each(k, &nav, tr);
    }
}

fn forward_errors(d: &Drive) -> (f64, f64, f64, f64, f64) {
    let (mut max_p, mut max_a, mut max_v) = (0.0f64, 0.0f64, 0.0f64);
    let (mut end_p, mut end_a) = (0.0, 0.0);
    mechanize_along(d, NavNominal::from_nav_state(&d.truth[0]), |_, nav, tr| {
        let dp = earth::ned_offset_m(tr.lat_rad, tr.lon_rad, tr.h_m, nav.lat_rad, nav.lon_rad, nav.h_m).norm();
        let dv = (nav.vel_ned_m_s - Vector3::from(tr.vel_ned_m_s)).norm();
        let rpy = egi_kernels::rot::euler_from_quat(&nav.ned_from_body);
        let da = (0..3).map(|i| wrap_pi(rpy[i] - tr.rpy_rad[i]).abs()).fold(0.0, f64::max);
        max_p = max_p.max(dp);
        max_a = max_a.max(da);
        max_v = max_v.max(dv);
        end_p = dp;
        end_a = da;
    });
    (max_p, max_a, max_v, end_p, end_a)
}

fn error_free(scenario: &str, duration_s: Option<f64>) -> Drive {
    let mut spec = SimSpec::preset(scenario);
    spec.error_free_imu = true;
    spec.reference_imu = Some(String::new());
    spec.duration_override_s = duration_s;
    simulate(&spec).expect("simulate")
}

#[test]
fn static_hour_round_trips_within_1_mm_and_0001_deg() {
    let d = error_free("static", Some(3600.0));
    assert_eq!(d.imu.len(), 720_000);
    let (p, a, v, ep, ea) = forward_errors(&d);
    eprintln!("static 1 h: max pos {p:.3e} m, max att {:.3e} deg, max vel {v:.3e} m/s, end pos {ep:.3e} m, end att {:.3e} deg", a.to_degrees(), ea.to_degrees());
    assert!(p < 1e-3, "position error {p} m");
    assert!(a.to_degrees() < 1e-3, "attitude error {} deg", a.to_degrees());
}

fn report(name: &str, d: &Drive, e: (f64, f64, f64, f64, f64)) {
    let (p, a, v, ep, ea) = e;
    eprintln!(
        "{name} ({:.0} s): max pos {p:.3e} m, max att {:.3e} deg, max vel {v:.3e} m/s, end pos {ep:.3e} m, end att {:.3e} deg",
        d.truth.last().unwrap().t_s - d.truth[0].t_s,
        a.to_degrees(),
        ea.to_degrees()
    );
}

/// The highway drive (39 min, 54 km, gentle curves): within 1 mm and 0.001°.
#[test]
fn open_sky_drive_round_trips_within_1_mm_and_0001_deg() {
    let d = error_free("open-sky", None);
    let e = forward_errors(&d);
    report("open-sky", &d, e);
    assert!(e.0 < 1e-3, "position error {} m", e.0);
    assert!(e.1.to_degrees() < 1e-3, "attitude error {} deg", e.1.to_degrees());
}

/// The real 57-minute track (urban roads, 21 stops, sharp turns): within 1 mm and 0.001° after
/// the hour. This needs the third-order rotation term (1/6)Δθ×(Δθ×Δv) of the velocity update:
/// without it the residual was 2.2 cm (mostly vertical, amplified by the vertical channel's
/// instability, time constant √(R/2g) ≈ 570 s).
#[test]
fn kf_gins_track_hour_round_trips_within_1_mm_and_0001_deg() {
    let d = error_free("kf-gins-track", None);
    let e = forward_errors(&d);
    report("kf-gins-track", &d, e);
    assert!(e.0 < 1e-3, "position error {} m", e.0);
    assert!(e.1.to_degrees() < 1e-3, "attitude error {} deg", e.1.to_degrees());
}

/// The moving-drive residual does not depend on the simulator's quadrature, and stays far below
/// the 1 mm budget at 200 Hz and at 400 Hz.
#[test]
fn moving_residual_is_independent_of_quadrature_and_rate() {
    let run = |rate: f64, panels: usize| {
        let mut spec = SimSpec::preset("default");
        spec.error_free_imu = true;
        spec.reference_imu = Some(String::new());
        spec.imu_rate_hz = Some(rate);
        spec.quadrature_panels = panels;
        let d = simulate(&spec).unwrap();
        let e = forward_errors(&d);
        report(&format!("default at {rate} Hz, {panels} panels"), &d, e);
        e.0
    };
    let (p200, p200_fine, p400) = (run(200.0, 1), run(200.0, 4), run(400.0, 1));
    assert!(p200 < 1e-4 && p400 < 1e-4, "{p200} {p400}");
    assert!((p200_fine / p200 - 1.0).abs() < 0.02, "quadrature matters: {p200} vs {p200_fine}");
}

/// A mounted IMU (vehicle_from_body = 0.5°, −1°, 2°): the increments are the IMU's, the round
/// trip still holds, and the velocity is along the vehicle's axis, not the IMU's.
#[test]
fn mounted_imu_round_trips_and_nhc_holds_in_the_vehicle_frame() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/default.toml")).unwrap();
    let text = text.replace("roll_gain = -0.08", "roll_gain = -0.08\nmount_rpy_deg = [0.5, -1.0, 2.0]");
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR"));
    let path = dir.join(format!("mounted-{}.toml", std::process::id()));
    std::fs::write(&path, text).unwrap();
    let mut spec = SimSpec::preset(path.to_str().unwrap());
    spec.error_free_imu = true;
    spec.reference_imu = Some(String::new());
    let d = simulate(&spec).unwrap();
    let mount = d.meta.true_vehicle_from_body_rpy_rad.unwrap();
    assert!((mount[2] - 2f64.to_radians()).abs() < 1e-15);
    let e = forward_errors(&d);
    report("default, mounted IMU", &d, e);
    assert!(e.0 < 1e-3 && e.1.to_degrees() < 1e-3, "{e:?}");
    let c_vb = egi_kernels::rot::dcm_from_euler(&mount);
    let (mut worst_vehicle, mut mean_body) = (0.0f64, 0.0);
    let mut n = 0;
    for s in &d.truth {
        let v_n = Vector3::from(s.vel_ned_m_s);
        let speed = v_n.norm();
        if speed < 5.0 {
            continue;
        }
        let v_b = egi_kernels::rot::dcm_from_euler(&s.rpy_rad).transpose() * v_n;
        let v_v = c_vb * v_b;
        worst_vehicle = worst_vehicle.max(v_v.y.abs() / speed);
        mean_body += v_b.y / speed;
        n += 1;
    }
    mean_body /= n as f64;
    eprintln!("lateral/forward speed: vehicle frame max {worst_vehicle:.2e}, IMU frame mean {mean_body:.4}");
    assert!(worst_vehicle < 0.01, "{worst_vehicle}");
    assert!((mean_body + 2f64.to_radians().sin()).abs() < 0.005, "{mean_body}");
}

/// The vehicle's x axis stays along its velocity however far it drives from the origin: the
/// heading and climb splines live in the local curvilinear frame, whose east and north metres
/// are scaled against the true NED's (by 0.3 % after 50 km on `open-sky`), and are mapped
/// into the true frame. Unmapped, the truth's lateral velocity grew to 0.04 m/s (1.5 mrad of
/// heading off the course) at the far end: a violated NHC that no filter could explain.
#[test]
fn vehicle_velocity_stays_along_its_axis_far_from_the_origin() {
    let mut spec = SimSpec::preset("open-sky");
    spec.imu_rate_hz = Some(10.0);
    spec.error_free_imu = true;
    spec.reference_imu = Some(String::new());
    let d = simulate(&spec).unwrap();
    let (mut worst_lat, mut worst_vert, mut sum_lat, mut n) = (0.0f64, 0.0f64, 0.0, 0usize);
    for s in &d.truth {
        let v_n = Vector3::from(s.vel_ned_m_s);
        let speed = v_n.norm();
        if speed < 5.0 {
            continue;
        }
        let v_b = egi_kernels::rot::dcm_from_euler(&s.rpy_rad).transpose() * v_n;
        worst_lat = worst_lat.max(v_b.y.abs() / speed);
        worst_vert = worst_vert.max(v_b.z.abs() / speed);
        sum_lat += v_b.y / speed;
        n += 1;
    }
    let mean_lat = sum_lat / n as f64;
    eprintln!(
        "open-sky: lateral/forward max {worst_lat:.2e}, mean {mean_lat:.2e}; vertical/forward max {worst_vert:.2e}"
    );
    assert!(worst_lat < 1e-4 && mean_lat.abs() < 1e-6, "{worst_lat} {mean_lat}");
    assert!(worst_vert < 1e-4, "{worst_vert}");
}

/// A perfect IMU on the vibrating car (`car` vibration, ideal stamps) mechanised from the truth
/// plus the vibration's own state at the start (its angle and velocity, `SimOutput::
/// vibration_path`) stays within centimetres of the truth over the whole tunnel drive (689 s,
/// 13.8 km): the vibration is bounded motion of one rigid body, not a drift. Before, the
/// accelerometers were turned by an angle the gyros did not sum to: the road's speed scaling
/// left a tilt of ≈ 5 µrad from the pull-away (a 5 µg accelerometer bias; 9-10 m over this
/// drive), and the gyros' increments were the angle's differences instead of the body's
/// rotation (their coning a tilt random walk: 1.9-2.7 m).
#[test]
fn vibrating_perfect_imu_stays_with_the_truth() {
    let mut spec = SimSpec::preset("tunnel");
    spec.imu_preset = Some("perfect".into());
    spec.timing = Some(egi_datasets::presets::TimingModel::ideal());
    spec.reference_imu = Some(String::new());
    spec.vibration = Some("car".into());
    let out = egi_datasets::sim::simulate_full(&spec).unwrap();
    let d = &out.drive;
    let path = out.vibration_path.as_ref().expect("the drive has vibration");
    assert_eq!(path.angle_rad.len(), d.truth.len());
    let mut nav = NavNominal::from_nav_state(&d.truth[0]);
    nav.vel_ned_m_s += nav.ned_from_body * Vector3::from(path.velocity_m_s[0]);
    nav.ned_from_body *= egi_kernels::rot::quat_from_rotvec(&Vector3::from(path.angle_rad[0]));
    let (mut max_h, mut max_v, mut max_angle) = (0.0f64, 0.0f64, 0.0f64);
    mechanize_along(d, nav, |k, nav, tr| {
        let dp = earth::ned_offset_m(tr.lat_rad, tr.lon_rad, tr.h_m, nav.lat_rad, nav.lon_rad, nav.h_m);
        max_h = max_h.max(dp.xy().norm());
        max_v = max_v.max(dp.z.abs());
        max_angle = max_angle.max(Vector3::from(path.angle_rad[k + 1]).norm());
    });
    eprintln!(
        "tunnel with the car's vibration, perfect IMU: max horizontal {max_h:.4} m, vertical {max_v:.4} m (largest vibration angle {:.4}°)",
        max_angle.to_degrees()
    );
    assert!(max_angle.to_degrees() > 0.01, "the vibration is there: {}°", max_angle.to_degrees());
    assert!(max_h < 0.3 && max_v < 0.3, "{max_h} m, {max_v} m");
}
