//! The GNSS judgment (IGG-III on each fix's NIS, `ekf::Gate::Igg3`) in the filter: a lone
//! outlier is excluded and counted, disagreement is down-weighted, and a filter that is wrong
//! with a covariance that says otherwise finds its way back to the fixes instead of locking
//! itself out (which, with the way back off, ends in a gate storm). A wrong RTK fix (a step in
//! the fixes the INS did not make) is excluded on its fault track, and the fixes' own noise is
//! learned per solution type.

use egi_kernels::earth;
use egi_kernels::filter::Filter;
use egi_kernels::metrics::DivergenceReason;
use egi_kernels::params::{FilterParams, InitialState, DEG};
use egi_kernels::rot::dcm_from_euler;
use egi_kernels::{GnssFix, ImuSample, NavState, SolutionType};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha20Rng;
use rand_distr::StandardNormal;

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
    run_fixes(params, seconds, start_north_m, pos_std_m, |t| fix_at(t, north_of(t)), t_check_s)
}

/// [`run`] with the fix at each second given by `fix_of(t)`.
fn run_fixes(
    params: FilterParams,
    seconds: f64,
    start_north_m: f64,
    pos_std_m: f64,
    fix_of: impl Fn(f64) -> GnssFix,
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
            f.push_gnss(&fix_of(next_fix));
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

#[test]
fn a_wrong_rtk_fix_is_excluded_on_its_fault_track_where_the_way_back_would_join_it() {
    // 15 fixes 0.8 m north that still report 2 cm (a wrong ambiguity), between right ones
    let wrong = |t: f64| if (30.0..45.0).contains(&t) { 0.8 } else { 0.0 };
    let (f, worst) = run(judged(), 70.0, 0.0, 0.02, wrong, 29.5);
    let g = f.core().stats.gnss;
    assert!(judged().updates.gnss_fault_step_chi2 > 0.0, "the fault track is on by default");
    assert_eq!(g.fault_track, 15, "every wrong fix on the track: {g:?}");
    assert_eq!(g.way_back, 0, "{g:?}");
    assert!(worst < 0.02, "the wrong fixes moved the filter by {worst:.3} m");
    // without the fault track the way back takes them, Huber-style, and the filter follows
    let mut off = judged();
    off.updates.gnss_fault_step_chi2 = 0.0;
    let (f, worst) = run(off, 70.0, 0.0, 0.02, wrong, 29.5);
    assert!(f.core().stats.gnss.way_back > 0 && f.core().stats.gnss.fault_track == 0);
    assert!(worst > 0.3, "without the fault track the filter moves only {worst:.3} m");
}

#[test]
fn fixes_that_stay_on_a_fault_track_are_taken_after_its_longest_duration() {
    // the step is for good (the filter's fixes before it were the wrong ones): the filter
    // never locks itself onto its own state, it joins the fixes once the fault has lasted
    // gnss_fault_max_s
    let moved = |t: f64| if t >= 30.0 { 0.8 } else { 0.0 };
    let p = judged();
    let max_s = p.updates.gnss_fault_max_s;
    let (f, worst) = run(p, 30.0 + max_s + 40.0, 0.0, 0.02, moved, 30.0 + max_s + 30.0);
    let g = f.core().stats.gnss;
    assert!((max_s - 1.0..=max_s + 1.0).contains(&(g.fault_track as f64)), "{g:?}");
    assert!(f.core().diverged().is_none());
    assert!((worst - 0.8).abs() < 0.05, "the filter is {worst:.3} m from the truth, not on the fixes 0.8 m off");
}

/// A float fix `north_m` (and `east_m`) off the truth, σ `std_m` reported.
fn float_at(t_s: f64, north_m: f64, east_m: f64, std_m: f64) -> GnssFix {
    let (lat, lon, h) = earth::geodetic_plus_ned(LAT, LON, H, &Vector3::new(north_m, east_m, 0.0));
    GnssFix {
        t_s,
        lat_rad: lat,
        lon_rad: lon,
        h_m: h,
        std_ned_m: [std_m, std_m, 2.0 * std_m],
        solution: SolutionType::RtkFloat,
    }
}

#[test]
fn the_fixes_own_noise_is_learned_per_solution_type() {
    let mut p = judged();
    p.updates.zupt_enabled = true;
    assert_eq!(p.updates.gnss_std_learn_fixes, 0.0, "not learned by default");
    p.updates.gnss_std_learn_fixes = egi_kernels::params::GNSS_STD_LEARN_FIXES_NAV_GRADE;
    // white errors 3× the reported 0.1 m: the learned σ scale ≈ 3, no correlation
    let mut rng = ChaCha20Rng::seed_from_u64(5);
    let mut n01 = move || rng.sample::<f64, _>(StandardNormal);
    let errs: Vec<[f64; 2]> = (0..400).map(|_| [0.3 * n01(), 0.3 * n01()]).collect();
    let (f, _) = run_fixes(p, 399.0, 0.0, 0.05, |t| float_at(t, errs[t as usize][0], errs[t as usize][1], 0.1), 0.0);
    let l = f.core().gnss_noise_learned();
    let (i, fixed) = (SolutionType::RtkFloat.index(), SolutionType::RtkFixed.index());
    let scale = l.var_scale(i).sqrt();
    assert!((2.4..3.6).contains(&scale), "learned σ scale {scale:.2}, the errors are 3× the reported σ");
    assert!(l.rho(i) < 0.2, "white errors: ρ {:.2}", l.rho(i));
    assert_eq!(l.var_scale(fixed), 1.0, "no RTK fixed fix seen, nothing learned for it");
    // errors that follow an AR(1) process with ρ = 0.9 (multipath): a correlation learned, and
    // the filter, which then takes each fix as (1 + ρ)/(1 − ρ) less informative, follows them
    // less
    let mut ar = [0.0f64; 2];
    let mut rng = ChaCha20Rng::seed_from_u64(6);
    let mut n01 = move || rng.sample::<f64, _>(StandardNormal);
    let q = (1.0 - 0.81f64).sqrt() * 0.3;
    let errs: Vec<[f64; 2]> = (0..400)
        .map(|_| {
            ar = [0.9 * ar[0] + q * n01(), 0.9 * ar[1] + q * n01()];
            ar
        })
        .collect();
    let (f, worst) =
        run_fixes(p, 399.0, 0.0, 0.05, |t| float_at(t, errs[t as usize][0], errs[t as usize][1], 0.1), 100.0);
    let l = f.core().gnss_noise_learned();
    // (the innovation is the fix's error less the filter's, and a standing filter follows
    // correlated errors in part, so the lag-1 estimate is below the errors' own 0.9)
    assert!(l.rho(i) > 0.25, "AR(1) errors with ρ 0.9: learned ρ {:.2}", l.rho(i));
    let mut off = p;
    off.updates.gnss_std_learn_fixes = 0.0;
    let (_, worst_off) =
        run_fixes(off, 399.0, 0.0, 0.05, |t| float_at(t, errs[t as usize][0], errs[t as usize][1], 0.1), 100.0);
    assert!(worst < worst_off, "learned: worst {worst:.3} m, as reported: {worst_off:.3} m");
}

/// The fixes' slowly varying error as a Gauss-Markov state (`gnss_multipath_std_scale`,
/// `gnss_multipath_tau_s`): a standing filter (ZUPT holds it) under float fixes whose error
/// follows the state's own model (σ 0.3 m, τ 20 s, against a reported σ of 0.1 m) follows the
/// fixes less than the filter that takes them as white, its estimate of the fixes' error
/// follows that error, and its down component stays zero; with the model off the block is
/// exactly zero.
#[test]
fn the_fixes_gauss_markov_error_is_estimated_and_not_followed() {
    use egi_kernels::state::MP;
    let mut p = judged();
    p.updates.zupt_enabled = true;
    let tau_s: f64 = 20.0;
    let phi = (-1.0 / tau_s).exp();
    let q = (1.0 - phi * phi).sqrt() * 0.3;
    let mut rng = ChaCha20Rng::seed_from_u64(7);
    let mut n01 = move || rng.sample::<f64, _>(StandardNormal);
    let mut ar = [0.3 * n01(), 0.3 * n01()];
    let errs: Vec<[f64; 2]> = (0..400)
        .map(|_| {
            ar = [phi * ar[0] + q * n01(), phi * ar[1] + q * n01()];
            ar
        })
        .collect();
    let fix = |t: f64| float_at(t, errs[t as usize][0], errs[t as usize][1], 0.1);
    let (off, worst_off) = run_fixes(p, 399.0, 0.0, 0.05, fix, 100.0);
    let c = off.covariance();
    assert!((MP..MP + 3).all(|i| (0..24).all(|j| c[(i, j)] == 0.0 && c[(j, i)] == 0.0)), "off: the block is zero");
    assert_eq!(off.core().multipath_m(), Vector3::zeros());

    let mut on = p;
    on.updates.gnss_multipath_std_scale = 3.0;
    on.updates.gnss_multipath_tau_s = tau_s;
    let (f, worst_on) = run_fixes(on, 399.0, 0.0, 0.05, fix, 100.0);
    eprintln!("worst horizontal error after 100 s: {worst_on:.3} m modelled, {worst_off:.3} m white");
    assert!(f.core().diverged().is_none());
    assert!(worst_on < 0.8 * worst_off, "modelled {worst_on:.3} m against white {worst_off:.3} m");
    // the estimate of the last fix's error: its horizontal part nearer that error than zero is
    let m = f.core().multipath_m();
    let e = errs[398];
    let (miss, size) = ((m.x - e[0]).hypot(m.y - e[1]), e[0].hypot(e[1]));
    assert!(miss < 0.6 * size.max(0.1), "m̂ ({:.3}, {:.3}) for an error ({:.3}, {:.3})", m.x, m.y, e[0], e[1]);
    let c = f.covariance();
    assert_eq!((m.z, c[(MP + 2, MP + 2)]), (0.0, 0.0), "the down component stays zero");
    let mp_std = c[(MP, MP)].sqrt();
    assert!(mp_std > 0.01 && mp_std < 0.3, "σ of the error's estimate {mp_std:.3} m (prior 0.3 m)");
}
