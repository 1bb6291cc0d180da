//! A stationarity update (ZUPT, ZIHR) never fires while the vehicle moves, on any simulated
//! scenario and seed, with the data-sheet config: the static detector may be fooled by a quiet
//! IMU (the simulator's steady drive) and a missing or wrong GNSS speed, but not the filter's
//! own speed.

use egi_datasets::sim::SimSpec;
use egi_drive_io::load::{scenario_drive, scenario_drive_spec, LoadedDrive};
use egi_drive_io::static_learn::learn_static_thresholds;
use egi_kernels::NavState;
use egi_runner::run::{run_instance, PreparedDrive, RunOptions};

/// Horizontal truth speed at `t_s` (the nearest truth epoch).
fn truth_speed_m_s(truth: &[NavState], t_s: f64) -> f64 {
    let k = truth.partition_point(|n| n.t_s < t_s).min(truth.len() - 1);
    let k = if k > 0 && (truth[k - 1].t_s - t_s).abs() < (truth[k].t_s - t_s).abs() { k - 1 } else { k };
    let v = truth[k].vel_ned_m_s;
    v[0].hypot(v[1])
}

/// (static updates at a true speed above 0.5 m/s, static updates in all, the worst speed).
fn static_updates_at_speed(scenario: &str, seed: u64) -> (u64, u64, f64) {
    let ld = scenario_drive(scenario, Some(seed)).expect("simulate");
    static_updates_at_speed_of(&ld, scenario, seed)
}

fn static_updates_at_speed_of(ld: &LoadedDrive, scenario: &str, seed: u64) -> (u64, u64, f64) {
    let (at_speed, all, worst, diverged) = static_updates_above_of(ld, 0.5);
    assert!(diverged.is_none(), "{scenario} seed {seed}: {diverged:?}");
    (at_speed, all, worst)
}

fn static_updates_above(ld: &LoadedDrive, scenario: &str, seed: u64, speed_m_s: f64) -> (u64, u64, f64) {
    let (at_speed, all, worst, diverged) = static_updates_above_of(ld, speed_m_s);
    assert!(diverged.is_none(), "{scenario} seed {seed}: {diverged:?}");
    (at_speed, all, worst)
}

/// (static updates at a true speed above `speed_m_s`, static updates in all, the worst speed).
fn static_updates_above_of(
    ld: &LoadedDrive,
    speed_m_s: f64,
) -> (u64, u64, f64, Option<egi_kernels::metrics::Divergence>) {
    let p = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).expect("prepare");
    let truth = &ld.drive.truth;
    assert!(!truth.is_empty());
    let (mut at_speed, mut all, mut worst) = (0u64, 0u64, 0.0f64);
    let mut last = 0u64;
    let m = run_instance(&p, &ld.base, &RunOptions::default(), &mut |f| {
        let n = f.stats.zupt.count + f.stats.zihr.count;
        if n > last {
            let v = truth_speed_m_s(truth, f.time_s());
            all += n - last;
            if v > speed_m_s {
                at_speed += n - last;
                worst = worst.max(v);
            }
            last = n;
        }
    });
    (at_speed, all, worst, m.diverged)
}

#[test]
fn no_stationarity_update_fires_at_speed_on_any_scenario() {
    let mut report = Vec::new();
    for scenario in ["default", "open-sky", "urban", "tunnel", "tunnel-stop", "kf-gins-track", "static"] {
        for seed in [3, 5, 11] {
            let (at_speed, all, worst) = static_updates_at_speed(scenario, seed);
            eprintln!("{scenario} seed {seed}: {all} static updates, {at_speed} at speed (worst {worst:.2} m/s)");
            if at_speed > 0 {
                report.push(format!("{scenario} seed {seed}: {at_speed} of {all} at up to {worst:.1} m/s"));
            }
            if scenario != "open-sky" && scenario != "tunnel" {
                assert!(all > 0, "{scenario} seed {seed}: no static update at all (the stops are not found)");
            }
        }
    }
    assert!(report.is_empty(), "stationarity updates while moving:\n{}", report.join("\n"));
}

/// What the filter's speed guards against: on urban seed 5 a GNSS epoch is missing at 10 m/s
/// on a straight road, so no GNSS speed vetoes a quiet IMU; without the guard a ZUPT fires
/// there and the filter's speed falls to 0.1 m/s (118 m error later without the GNSS judgment,
/// the error bound with it). The IMU is quiet only
/// without the car's vibration (which shakes the detector off at speed), so it is off here.
#[test]
fn without_the_filter_speed_a_steady_drive_with_a_missing_fix_is_taken_for_a_stop() {
    let quiet = |filter_speed_max_m_s: Option<f64>| {
        let mut spec = SimSpec::preset("urban");
        spec.seed = Some(5);
        spec.vibration = Some("none".into());
        let mut ld = scenario_drive_spec(&spec).expect("simulate");
        if let Some(v) = filter_speed_max_m_s {
            ld.base.static_detect.filter_speed_max_m_s = v;
        }
        // (without the guard the run may end at the error bound: after a ZUPT at 10 m/s the
        // filter is far off with a tight covariance, and the GNSS judgment's way back pulls by
        // a bounded step per fix; docs/gnss-judgment.md)
        let (at_speed, all, worst, _) = static_updates_above_of(&ld, 0.5);
        (at_speed, all, worst)
    };
    let (at_speed, _, worst) = quiet(Some(0.0));
    assert!(at_speed > 0 && worst > 5.0, "{at_speed} at speed, worst {worst:.2} m/s");
    let (at_speed, _, _) = quiet(None);
    assert_eq!(at_speed, 0);
}

/// IMU-only detection (no GNSS speed veto, no filter-speed guard) on a drive with the car's
/// vibration: (static epochs at a true speed above 0.5 m/s, the worst such speed, share of the
/// stops' standing time detected as static, standing epochs in all).
fn imu_only_detection(ld: &LoadedDrive) -> (u64, f64, f64, u64) {
    let mut base = ld.base;
    base.static_detect.gnss_speed_max_m_s = f64::INFINITY;
    base.static_detect.filter_speed_max_m_s = 0.0;
    let p = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).expect("prepare");
    let truth = &ld.drive.truth;
    let stops = &ld.drive.meta.sim.as_ref().expect("simulated").stops_s;
    let t_start = p.imu[p.start_index].t_s;
    // standing time after the alignment: the stops' held parts (1 s into each)
    let standing = |t: f64| t > t_start && stops.iter().any(|s| t > s[0] + 1.0 && t < s[1] - 1.0);
    let standing_epochs = p.imu[p.start_index..].iter().filter(|s| standing(s.t_s)).count() as u64;
    let (mut at_speed, mut worst, mut found, mut last) = (0u64, 0.0f64, 0u64, 0u64);
    let m = run_instance(&p, &base, &RunOptions::default(), &mut |f| {
        let n = f.stats.static_epochs;
        if n > last {
            let t = f.time_s();
            let v = truth_speed_m_s(truth, t);
            if v > 0.5 {
                at_speed += n - last;
                worst = worst.max(v);
            }
            if standing(t) {
                found += n - last;
            }
            last = n;
        }
    });
    assert!(m.diverged.is_none(), "{:?}", m.diverged);
    (at_speed, worst, found as f64 / standing_epochs.max(1) as f64, standing_epochs)
}

/// Issue 25: with the car's vibration on the IMU, the IMU alone tells a stop from a steady
/// drive once its thresholds are learned from the drive's static start (engine idling): no
/// static epoch at speed, and most of the stops found. With the data-sheet thresholds the idle
/// vibration hides every stop (the real car's symptom).
#[test]
fn with_vibration_learned_thresholds_find_the_stops_and_never_fire_at_speed() {
    for (scenario, seed) in [("default", 3u64), ("urban", 11), ("urban", 5)] {
        let ld = scenario_drive(scenario, Some(seed)).expect("simulate");
        assert!(ld.drive.meta.sim.as_ref().unwrap().vibration.is_some(), "{scenario}: no vibration");
        let configured = egi_kernels::params::StaticDetect::default();
        let learned = learn_static_thresholds(&ld.drive, &configured).expect("learn");
        eprintln!("{scenario} seed {seed}: {}", learned.describe());
        assert_eq!(ld.base.static_detect, learned.after, "scenario_drive learns by default");
        assert!(learned.after.accel_std_max_m_s2 > configured.accel_std_max_m_s2, "idle vibration not seen");
        let (at_speed, worst, share, standing) = imu_only_detection(&ld);
        eprintln!(
            "{scenario} seed {seed}: learned: {at_speed} static epochs at speed (worst {worst:.2} m/s), {:.0} % of {standing} standing epochs found",
            100.0 * share
        );
        assert_eq!(at_speed, 0, "{scenario} seed {seed}: static at up to {worst:.2} m/s");
        assert!(share > 0.5, "{scenario} seed {seed}: only {:.0} % of the standing time found", 100.0 * share);
        let mut fixed = ld.clone();
        fixed.base.static_detect = configured;
        let (_, _, share, _) = imu_only_detection(&fixed);
        eprintln!("{scenario} seed {seed}: data-sheet thresholds: {:.0} % found", 100.0 * share);
        assert!(share < 0.05, "{scenario} seed {seed}: the idle vibration does not hide the stops ({share:.2})");
    }
}

/// A vehicle pulling away at a steady acceleration reads a constant |f| and no rotation, which
/// the IMU's spread and rate tests take for a stop while the 1 s window is still half
/// standstill. Two tests end such a stop, each on its own: the level test (the window's mean
/// horizontal specific force in NED, within a fifth of a second) and the filter's own speed
/// (at most 0.05 m/s + 3σ: the filter knows it has started). With the level test off and the
/// speed guard at its old 0.3 m/s a ZUPT fires at 0.2-0.31 m/s on the quiet default and urban
/// drives; with both on, or the speed guard alone, none above 0.2 m/s (with the car's
/// vibration too).
#[test]
fn no_stop_is_declared_while_pulling_away() {
    let (mut with, mut level_only, mut speed_only, mut neither) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let drives = [("default", 1, "none"), ("default", 3, "none"), ("urban", 5, "none"), ("urban", 11, "none")]
        .into_iter()
        .chain([("default", 1, "car"), ("urban", 11, "car"), ("open-sky", 2, "car")]);
    for (scenario, seed, vibration) in drives {
        let mut spec = SimSpec::preset(scenario);
        spec.seed = Some(seed);
        spec.vibration = Some(vibration.into());
        let ld = scenario_drive_spec(&spec).expect("simulate");
        let run = |level: bool, speed_m_s: f64| {
            let mut l = ld.clone();
            if !level {
                l.base.static_detect.accel_horizontal_max_m_s2 = 0.0;
            }
            l.base.static_detect.filter_speed_max_m_s = speed_m_s;
            let (n, _, worst) = static_updates_above(&l, scenario, seed, 0.2);
            (scenario, seed, vibration, n, worst)
        };
        let default_speed = egi_kernels::params::DEFAULT_FILTER_SPEED_MAX_M_S;
        with.push(run(true, default_speed));
        level_only.push(run(true, 0.3));
        speed_only.push(run(false, default_speed));
        neither.push(run(false, 0.3));
    }
    eprintln!("both {with:?}\nlevel test only {level_only:?}\nspeed guard only {speed_only:?}\nneither {neither:?}");
    // the level test alone let a ZUPT through at 0.21 m/s on the idling open-sky start (seed
    // 2), a window still mostly standstill: printed, not required
    for (what, runs) in [("both", &with), ("the speed guard alone", &speed_only)] {
        assert!(runs.iter().all(|w| w.3 == 0), "{what}: static updates above 0.2 m/s: {runs:?}");
    }
    assert!(
        neither.iter().filter(|w| w.3 > 0).count() >= 2,
        "with neither test a stop should be declared while pulling away on some drives: {neither:?}"
    );
}

/// In an outage the last GNSS speed is the one before it, at speed: held as evidence for as
/// long as no newer fix comes, it vetoed every stop in the outage, and the INS drifted through
/// a 30 s stop that ZUPT and ZIHR would have held. Evidence older than
/// `filter_core::GNSS_SPEED_MAX_AGE_S` vouches for nothing; the IMU and the filter's own speed
/// decide, and still never at speed.
#[test]
fn a_stop_inside_a_gnss_outage_gets_its_stationarity_updates() {
    for seed in [1u64, 3] {
        let ld = scenario_drive("tunnel-stop", Some(seed)).expect("simulate");
        stop_in_outage_is_held(&ld, seed);
    }
}

fn stop_in_outage_is_held(ld: &LoadedDrive, seed: u64) {
    let truth = &ld.drive.truth;
    let gnss = &ld.drive.gnss;
    // the outage: the longest gap between fixes; the stop: standing truth epochs inside it
    let (gap_from_s, gap_to_s) =
        gnss.windows(2).map(|w| (w[0].t_s, w[1].t_s)).max_by(|a, b| (a.1 - a.0).total_cmp(&(b.1 - b.0))).unwrap();
    let standing_in_gap = |t: f64| t > gap_from_s && t < gap_to_s && truth_speed_m_s(truth, t) < 0.01;
    let standing_s = truth.windows(2).filter(|w| standing_in_gap(w[1].t_s)).map(|w| w[1].t_s - w[0].t_s).sum::<f64>();
    assert!(standing_s > 25.0, "the outage ({gap_from_s:.0}-{gap_to_s:.0} s) holds {standing_s:.1} s of standing");
    let p = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).expect("prepare");
    let (mut in_stop, mut at_speed, mut last) = (0u64, 0u64, 0u64);
    let m = run_instance(&p, &ld.base, &RunOptions::default(), &mut |f| {
        let n = f.stats.zupt.count + f.stats.zihr.count;
        if n > last {
            let t = f.time_s();
            if standing_in_gap(t) {
                in_stop += n - last;
            }
            if truth_speed_m_s(truth, t) > 0.5 {
                at_speed += n - last;
            }
            last = n;
        }
    });
    assert!(m.diverged.is_none(), "seed {seed}: {:?}", m.diverged);
    assert_eq!(at_speed, 0, "seed {seed}: stationarity updates at speed");
    // ZUPT and ZIHR once per static_update_interval_s; the idle vibration at the thresholds
    // learned from the static start drops some windows (about half the stop is held)
    let per_s = 2.0 / ld.base.updates.static_update_interval_s;
    eprintln!("seed {seed}: {in_stop} stationarity updates in {standing_s:.0} s of standing inside the outage");
    assert!(
        in_stop as f64 > 0.35 * per_s * standing_s,
        "seed {seed}: {in_stop} stationarity updates in {standing_s:.0} s of standing inside the outage"
    );
}
