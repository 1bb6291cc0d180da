//! Dropped IMU samples (a few intervals, not a recording gap): what an increment covers is the
//! source's (`ImuIncrementSpan`). Where each increment is one sample interval of a vibrating
//! IMU, a dropped one takes its rotation with it and the filter fills it in
//! (`FilterCore::dropped_fill`); where each covers the interval since the previous stamp
//! (rates × Δt), nothing is missing and nothing may be added.

use egi_kernels::earth;
use egi_kernels::filter::Filter;
use egi_kernels::params::{FilterParams, InitialState, DEG};
use egi_kernels::rot::dcm_from_euler;
use egi_kernels::{ImuIncrementSpan, ImuSample, NavState};
use nalgebra::Vector3;

const LAT: f64 = 30.0 * DEG;
const H: f64 = 20.0;
const YAW: f64 = 0.3;
const DT: f64 = 0.005;
/// The vibration: roll of 2 mrad at 11 Hz (a car's road band), 0.14 rad/s peak rate.
const ROLL_AMP_RAD: f64 = 2e-3;
const ROLL_HZ: f64 = 11.0;

fn roll_at(t: f64) -> f64 {
    ROLL_AMP_RAD * (2.0 * std::f64::consts::PI * ROLL_HZ * t).sin()
}

/// A standing vehicle whose IMU rolls with the vibration, at 200 Hz for `seconds`: each
/// increment integrates its own 5 ms (20 sub-steps of the body rate and specific force).
fn vibrating_samples(seconds: f64) -> Vec<ImuSample> {
    let g = earth::normal_gravity_m_s2(LAT, H);
    let w_ie = earth::earth_rate_ned_rad_s(LAT);
    let body_from_ned = |t: f64| dcm_from_euler(&[roll_at(t), 0.0, YAW]).transpose();
    let rates = |t: f64| {
        let w = 2.0 * std::f64::consts::PI * ROLL_HZ;
        let roll_rate = ROLL_AMP_RAD * w * (w * t).cos();
        let c = body_from_ned(t);
        (Vector3::new(roll_rate, 0.0, 0.0) + c * w_ie, c * Vector3::new(0.0, 0.0, -g))
    };
    let sub = 20;
    (1..=(seconds / DT).round() as usize)
        .map(|k| {
            let t1 = k as f64 * DT;
            let (mut dth, mut dv) = (Vector3::zeros(), Vector3::zeros());
            for j in 0..sub {
                let h = DT / sub as f64;
                let ta = t1 - DT + j as f64 * h;
                let (wa, fa) = rates(ta);
                let (wb, fb) = rates(ta + h);
                dth += 0.5 * (wa + wb) * h;
                dv += 0.5 * (fa + fb) * h;
            }
            ImuSample { t_s: t1, dtheta_rad: dth.into(), dvel_m_s: dv.into() }
        })
        .collect()
}

/// The filter's roll (rad) and horizontal velocity (m/s) after pure inertial navigation over
/// `samples` (no updates), told that its increments cover `span`; and its filled samples.
fn navigate(samples: &[ImuSample], span: ImuIncrementSpan, params: FilterParams) -> (f64, [f64; 2], u64, u64) {
    let nav = NavState {
        t_s: 0.0,
        lat_rad: LAT,
        lon_rad: 114.0 * DEG,
        h_m: H,
        vel_ned_m_s: [0.0; 3],
        rpy_rad: [0.0, 0.0, YAW],
    };
    let init = InitialState::new(nav, [0.01; 3], [0.01; 3], [0.01 * DEG; 3]);
    let mut f = Filter::new(params, &init);
    f.set_increment_span(span);
    for s in samples {
        f.push_imu(s);
    }
    let n = f.core().nav_state();
    (
        n.rpy_rad[0],
        [n.vel_ned_m_s[0], n.vel_ned_m_s[1]],
        f.core().stats.gaps.filled_samples,
        f.core().stats.static_epochs,
    )
}

/// `samples` without the ones at `drop` (indices into `samples`).
fn without(samples: &[ImuSample], drop: &[usize]) -> Vec<ImuSample> {
    samples.iter().enumerate().filter(|(k, _)| !drop.contains(k)).map(|(_, s)| *s).collect()
}

/// The same, as a source of rates × stamp interval would give it: the increment after each
/// dropped sample covers the dropped interval too.
fn merged(samples: &[ImuSample], drop: &[usize]) -> Vec<ImuSample> {
    let mut out: Vec<ImuSample> = Vec::new();
    let mut carry = ([0.0; 3], [0.0; 3]);
    for (k, s) in samples.iter().enumerate() {
        if drop.contains(&k) {
            for i in 0..3 {
                carry.0[i] += s.dtheta_rad[i];
                carry.1[i] += s.dvel_m_s[i];
            }
            continue;
        }
        let mut s = *s;
        for i in 0..3 {
            s.dtheta_rad[i] += carry.0[i];
            s.dvel_m_s[i] += carry.1[i];
        }
        carry = ([0.0; 3], [0.0; 3]);
        out.push(s);
    }
    out
}

#[test]
fn a_dropped_increment_of_a_vibrating_imu_is_filled_in_not_lost() {
    let samples = vibrating_samples(20.0);
    let p = FilterParams::default();
    let (roll_ref, vel_ref, filled_ref, _) = navigate(&samples, ImuIncrementSpan::SampleInterval, p);
    assert_eq!(filled_ref, 0, "nothing to fill without a drop");
    // single drops at several phases of the vibration, and two in a row
    for drop in [vec![1003usize], vec![1510], vec![2018], vec![2401, 2402]] {
        let cut = without(&samples, &drop);
        let (roll_fill, vel_fill, filled, _) = navigate(&cut, ImuIncrementSpan::SampleInterval, p);
        let (roll_lost, vel_lost, filled_lost, _) = navigate(&cut, ImuIncrementSpan::StampInterval, p);
        assert_eq!(filled as usize, drop.len(), "drop {drop:?}: samples filled in");
        assert_eq!(filled_lost, 0, "a stamp-interval source gets nothing filled in");
        let lost_roll = (roll_lost - roll_ref).abs();
        let fill_roll = (roll_fill - roll_ref).abs();
        // the lost rotation is the vibration's over the dropped 5 ms: 0.1-0.7 mrad here
        assert!(lost_roll > 5e-5, "drop {drop:?}: the lost increment tilts the filter by {lost_roll:.2e} rad");
        assert!(
            fill_roll < 0.15 * lost_roll,
            "drop {drop:?}: filled in, the tilt is {fill_roll:.2e} rad against {lost_roll:.2e} rad lost"
        );
        let dv = |v: [f64; 2]| ((v[0] - vel_ref[0]).powi(2) + (v[1] - vel_ref[1]).powi(2)).sqrt();
        assert!(
            dv(vel_fill) < 0.2 * dv(vel_lost),
            "drop {drop:?}: velocity off by {:.2e} m/s filled in, {:.2e} m/s lost",
            dv(vel_fill),
            dv(vel_lost)
        );
    }
}

#[test]
fn increments_over_the_stamp_interval_are_not_filled_in_twice() {
    let samples = vibrating_samples(20.0);
    let p = FilterParams::default();
    let (roll_ref, _, _, _) = navigate(&samples, ImuIncrementSpan::SampleInterval, p);
    let drop = [1003usize, 2401, 2402];
    let rates_times_dt = merged(&samples, &drop);
    let (roll_stamp, _, filled, _) = navigate(&rates_times_dt, ImuIncrementSpan::StampInterval, p);
    let (roll_twice, _, _, _) = navigate(&rates_times_dt, ImuIncrementSpan::SampleInterval, p);
    assert_eq!(filled, 0);
    let (ok, twice) = ((roll_stamp - roll_ref).abs(), (roll_twice - roll_ref).abs());
    assert!(ok < 2e-5, "the stamp-interval increments already hold the dropped time: tilt {ok:.2e} rad");
    assert!(twice > 5.0 * ok.max(1e-6), "filling them in again would count it twice: {twice:.2e} against {ok:.2e} rad");
}

#[test]
fn a_filled_in_drop_does_not_break_a_stop() {
    // a standing, quiet IMU: the static detector's rates divide by the time the increment's
    // data covers, so a filled-in increment (two intervals' worth) reads as one g, not two
    let samples = vibrating_samples(12.0);
    // no vibration: earth rate and gravity only
    let quiet: Vec<ImuSample> = {
        let g = earth::normal_gravity_m_s2(LAT, H);
        let c = dcm_from_euler(&[0.0, 0.0, YAW]).transpose();
        let dth = c * earth::earth_rate_ned_rad_s(LAT) * DT;
        let dv = c * Vector3::new(0.0, 0.0, -g) * DT;
        samples.iter().map(|s| ImuSample { t_s: s.t_s, dtheta_rad: dth.into(), dvel_m_s: dv.into() }).collect()
    };
    let mut p = FilterParams::default();
    p.updates.zupt_enabled = true;
    let (_, _, _, static_ref) = navigate(&quiet, ImuIncrementSpan::SampleInterval, p);
    let drop = [1200usize, 1800, 1801];
    let (_, _, filled, static_drop) = navigate(&without(&quiet, &drop), ImuIncrementSpan::SampleInterval, p);
    assert_eq!(filled, 3);
    assert!(static_ref > 2000, "the quiet IMU stands: {static_ref} static epochs");
    assert_eq!(static_drop, static_ref - 3, "one step fewer for each dropped sample, the stop never broken");
}
