//! The GNSS judgment (IGG-III on each fix's NIS, `ekf::Gate::Igg3`) in the filter: a lone
//! outlier is excluded and counted, disagreement is down-weighted, and a filter that is wrong
//! with a covariance that says otherwise finds its way back to the fixes instead of locking
//! itself out (which, with the way back off, ends in a gate storm).

use egi_kernels::earth;
use egi_kernels::filter::Filter;
use egi_kernels::metrics::DivergenceReason;
use egi_kernels::params::{FilterParams, InitialState, DEG};
use egi_kernels::rot::dcm_from_euler;
use egi_kernels::{GnssFix, ImuSample, NavState, SolutionType};
use nalgebra::Vector3;

const LAT: f64 = 30.0 * DEG;
const LON: f64 = 114.0 * DEG;
const H: f64 = 20.0;
const RPY: [f64; 3] = [0.0, 0.0, 0.3];

/// A standing, error-free IMU at 200 Hz for `seconds`.
fn static_samples(seconds: f64) -> Vec<ImuSample> {
    let dt = 0.005;
    let ct = dcm_from_euler(&RPY).transpose();
    let g = earth::normal_gravity_m_s2(LAT, H);
    let dtheta = ct * earth::earth_rate_ned_rad_s(LAT) * dt;
    let dvel = ct * Vector3::new(0.0, 0.0, -g) * dt;
    (1..=(seconds / dt).round() as usize)
        .map(|k| ImuSample { t_s: k as f64 * dt, dtheta_rad: dtheta.into(), dvel_m_s: dvel.into() })
        .collect()
}

/// A fix at the true position (offset by `north_m`), σ 2 cm, at `t_s`.
fn fix_at(t_s: f64, north_m: f64) -> GnssFix {
    let (lat, lon, h) = earth::geodetic_plus_ned(LAT, LON, H, &Vector3::new(north_m, 0.0, 0.0));
    GnssFix { t_s, lat_rad: lat, lon_rad: lon, h_m: h, std_ned_m: [0.02, 0.02, 0.04], solution: SolutionType::RtkFixed }
}

/// Run a standing filter for `seconds` with one fix a second (`north_of(t)` off the truth);
/// the filter starts `start_north_m` north of the truth with position σ `pos_std_m`. Returns
/// the filter and the largest horizontal error after `t_check_s`.
fn run(
    params: FilterParams,
    seconds: f64,
    start_north_m: f64,
    pos_std_m: f64,
    north_of: impl Fn(f64) -> f64,
    t_check_s: f64,
) -> (Filter, f64) {
    let (lat, lon, h) = earth::geodetic_plus_ned(LAT, LON, H, &Vector3::new(start_north_m, 0.0, 0.0));
    let nav = NavState { t_s: 0.0, lat_rad: lat, lon_rad: lon, h_m: h, vel_ned_m_s: [0.0; 3], rpy_rad: RPY };
    let init = InitialState::new(nav, [pos_std_m; 3], [0.01; 3], [0.01 * DEG; 3]);
    let mut f = Filter::new(params, &init);
    let mut worst = 0.0f64;
    let mut next_fix = 1.0;
    for s in static_samples(seconds) {
        if s.t_s >= next_fix - 1e-9 {
            f.push_gnss(&fix_at(next_fix, north_of(next_fix)));
            next_fix += 1.0;
        }
        f.push_imu(&s);
        let n = f.core().nav_state();
        if n.t_s > t_check_s {
            let d = earth::ned_offset_m(LAT, LON, H, n.lat_rad, n.lon_rad, n.h_m);
            worst = worst.max(d.x.hypot(d.y));
        }
    }
    (f, worst)
}

fn judged() -> FilterParams {
    let p = FilterParams::default();
    assert!(p.updates.gnss_robust_k0_chi2 > 0.0, "the judgment is on by default");
    p
}

#[test]
fn a_lone_outlier_fix_is_excluded_and_counted() {
    let outlier = |t: f64| if (t - 40.0).abs() < 0.5 { 3.0 } else { 0.0 };
    let (f, worst) = run(judged(), 60.0, 0.0, 0.02, outlier, 39.5);
    let g = f.core().stats.gnss;
    assert_eq!(g.rejected, 1, "one fix excluded: {g:?}");
    assert!(worst < 0.02, "the outlier moved the filter by {worst:.3} m");
    // the same without the judgment: the outlier drags the filter (the test can fail)
    let mut off = judged();
    off.updates.gnss_robust_k0_chi2 = 0.0;
    let (f, worst) = run(off, 60.0, 0.0, 0.02, outlier, 39.5);
    assert_eq!(f.core().stats.gnss.rejected, 0);
    assert!(worst > 0.5, "without the judgment the outlier moves the filter {worst:.3} m");
}

#[test]
fn fixes_that_disagree_moderately_are_down_weighted_not_excluded() {
    // a 30 cm step against σ 2 cm, with the filter at 5 cm: NIS ≈ 30²/(2² + 5²) · … ≈ 31 to 370
    let step = |t: f64| if t >= 30.0 { 0.15 } else { 0.0 };
    let (f, _) = run(judged(), 60.0, 0.0, 0.02, step, 0.0);
    let g = f.core().stats.gnss;
    assert!(g.downweighted > 0, "{g:?}");
    assert!(f.core().diverged().is_none());
}

#[test]
fn an_overconfident_filter_finds_its_way_back_to_the_fixes() {
    // the filter starts 2 m north with a position σ of 5 cm, and ZUPTs keep its velocity (and so
    // its position σ) tight: every fix is far beyond the band
    let truth = |_t: f64| 0.0;
    let mut p = judged();
    p.updates.zupt_enabled = true;
    let (f, worst) = run(p, 120.0, 2.0, 0.05, truth, 100.0);
    let g = f.core().stats.gnss;
    assert!(g.way_back > 0, "{g:?}");
    assert!(f.core().diverged().is_none(), "{:?}", f.core().diverged());
    assert!(worst < 0.2, "still {worst:.3} m off after 100 s");
    // without the way back the judgment excludes every fix and the run ends in a gate storm
    let mut locked = p;
    locked.updates.gnss_robust_way_back_n = 0;
    let (f, _) = run(locked, 120.0, 2.0, 0.05, truth, 100.0);
    assert_eq!(f.core().diverged().map(|d| d.reason), Some(DivergenceReason::GateStorm));
}
