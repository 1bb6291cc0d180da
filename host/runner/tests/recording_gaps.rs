//! Recording gaps in the IMU stream: the filter coasts across them (hold steps with the
//! vehicle's unknown motion in Q, the fixes inside the gap applied at their times) instead of
//! mechanizing the first increment after the gap over the whole gap.

use egi_drive_io::load::scenario_drive_spec;
use egi_kernels::earth::ned_offset_m;
use egi_kernels::filter::Filter;
use egi_kernels::NavState;
use egi_runner::run::{run_instance, PreparedDrive, RunOptions};

/// The default drive, prepared, with the IMU samples stamped inside (from, to) removed, and the
/// GNSS fixes from half a second before `from` to half a second after `to` too when `gnss_too` (a logger that
/// stopped recording altogether: no fix between the last sample before the gap and the first
/// one after it).
/// The default drive without the vehicle's vibration.
fn quiet_default_drive() -> egi_drive_io::load::LoadedDrive {
    let mut spec = egi_datasets::sim::SimSpec::preset("default");
    spec.vibration = Some("none".into());
    scenario_drive_spec(&spec).unwrap()
}

/// The IMU is the quiet one (no vehicle vibration): its alignment settles within the 60 s static
/// start, so a gap can fall in the standing time after it (a shaking start aligns to its end).
fn drive_with_gap(from_s: f64, to_s: f64, gnss_too: bool) -> (PreparedDrive, egi_kernels::FilterParams) {
    let d = quiet_default_drive();
    let mut p = PreparedDrive::new(&d.drive, &d.base, &d.init).unwrap();
    let before = p.imu.len();
    let start_t = p.imu[p.start_index].t_s;
    assert!(from_s > start_t, "the gap must come after the filter's start");
    p.imu.retain(|s| !(s.t_s > from_s && s.t_s < to_s));
    assert!(before - p.imu.len() > 1000, "{} samples cut", before - p.imu.len());
    if gnss_too {
        p.gnss.retain(|f| !(f.t_s > from_s - 0.5 && f.t_s < to_s + 0.5));
    }
    (p, d.base)
}

/// Every used step's navigation state and the filter's gap counters.
fn run_states(
    p: &PreparedDrive,
    params: &egi_kernels::FilterParams,
) -> (Vec<NavState>, egi_kernels::filter::FilterStats) {
    let mut navs = Vec::new();
    let mut stats = None;
    let m = run_instance(p, params, &RunOptions::default(), &mut |f: &Filter| {
        navs.push(f.nav_state());
        stats = Some(f.stats.clone());
    });
    assert!(m.diverged.is_none(), "{:?}", m.diverged);
    (navs, stats.unwrap())
}

fn truth_at(p: &PreparedDrive, t_s: f64) -> Option<NavState> {
    egi_drive_io::truth::TruthCursor::new(&p.truth, 1.0).at(t_s)
}

/// Horizontal error against truth (None outside the truth's span).
fn horizontal_error_m(p: &PreparedDrive, n: &NavState) -> Option<f64> {
    let tr = truth_at(p, n.t_s)?;
    let d = ned_offset_m(tr.lat_rad, tr.lon_rad, tr.h_m, n.lat_rad, n.lon_rad, n.h_m);
    Some(d.x.hypot(d.y))
}

/// A vehicle that stands on both sides of a 25 s gap (logger paused: no IMU, no GNSS) keeps
/// its position: the coast holds a zero velocity, and the first step after the gap is where
/// the last one before it was.
#[test]
fn a_vehicle_standing_on_both_sides_of_a_gap_keeps_its_position() {
    let (from, to) = (456_030.0, 456_055.0);
    let (p, base) = drive_with_gap(from, to, true);
    let (navs, st) = run_states(&p, &base);
    assert_eq!(st.gaps.count, 1);
    assert!((st.gaps.longest_s - 25.0).abs() < 0.05, "gap of {} s", st.gaps.longest_s);
    let k = navs.iter().position(|n| n.t_s > from).unwrap();
    let (a, b) = (&navs[k - 1], &navs[k]);
    assert!(b.t_s - a.t_s > 24.9, "{} → {}", a.t_s, b.t_s);
    let d = ned_offset_m(a.lat_rad, a.lon_rad, a.h_m, b.lat_rad, b.lon_rad, b.h_m);
    assert!(d.norm() < 0.005, "moved {:.3} m across the gap ({d:?})", d.norm());
    let v = nalgebra::Vector3::from(b.vel_ned_m_s).norm();
    assert!(v < 0.01, "speed {v:.4} m/s after the gap");
    // and it stays where the truth is until the drive moves off
    let worst = navs
        .iter()
        .filter(|n| n.t_s > to && n.t_s < 456_059.0)
        .filter_map(|n| horizontal_error_m(&p, n))
        .fold(0.0, f64::max);
    assert!(worst < 0.1, "horizontal error {worst:.3} m after the gap");
}

/// A 35 s gap while driving at 15-20 m/s: without IMU data the filter coasts at its last
/// velocity with an inflated covariance; it neither free-falls (the first increment after the
/// gap mechanized over 35 s gave −69 m of height and +98 m/s down on a real drive) nor diverges,
/// and the fixes after the gap bring it back to its gap-free accuracy. With the fixes inside
/// the gap kept (only the IMU logger stopped), they are applied during the coast at their
/// times and the error at the gap's end is that of a GNSS-only track.
#[test]
fn a_gap_while_driving_is_coasted_and_the_fixes_bring_the_filter_back() {
    let d = quiet_default_drive();
    let p0 = PreparedDrive::new(&d.drive, &d.base, &d.init).unwrap();
    let (ref_navs, ref_st) = run_states(&p0, &d.base);
    assert_eq!(ref_st.gaps.count, 0);
    let rmse = |p: &PreparedDrive, navs: &[NavState], after: f64| {
        let e: Vec<f64> = navs.iter().filter(|n| n.t_s > after).filter_map(|n| horizontal_error_m(p, n)).collect();
        (e.iter().map(|x| x * x).sum::<f64>() / e.len() as f64).sqrt()
    };
    let (from, to) = (456_150.0, 456_185.0);
    let settle = to + 20.0;
    let r0 = rmse(&p0, &ref_navs, settle);
    for gnss_too in [true, false] {
        let (p, base) = drive_with_gap(from, to, gnss_too);
        let (navs, st) = run_states(&p, &base);
        assert_eq!(st.gaps.count, 1, "gnss_too = {gnss_too}");
        assert!((st.gaps.longest_s - 35.0).abs() < 0.05);
        let k = navs.iter().position(|n| n.t_s > from).unwrap();
        let after = &navs[k];
        let tr = truth_at(&p, after.t_s).unwrap();
        let v_err = nalgebra::Vector3::from(after.vel_ned_m_s) - nalgebra::Vector3::from(tr.vel_ned_m_s);
        assert!(v_err.z.abs() < 1.0, "gnss_too = {gnss_too}: down velocity error {:.2} m/s after the gap", v_err.z);
        let dh = after.h_m - tr.h_m;
        assert!(dh.abs() < 10.0, "gnss_too = {gnss_too}: height error {dh:.2} m after the gap");
        let e_end = horizontal_error_m(&p, after).unwrap();
        if !gnss_too {
            assert!(e_end < 2.0, "fixes inside the gap: {e_end:.2} m at its end");
        }
        let r = rmse(&p, &navs, settle);
        assert!(
            r < 2.0 * r0 + 0.05,
            "gnss_too = {gnss_too}: RMSE {r:.3} m from 20 s after the gap (gap-free {r0:.3} m)"
        );
        eprintln!(
            "gnss_too = {gnss_too}: error {e_end:.2} m at the gap's end, RMSE {r:.3} m after (gap-free {r0:.3} m)"
        );
    }
}
