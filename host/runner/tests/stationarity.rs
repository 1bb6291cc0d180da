//! A stationarity update (ZUPT, ZIHR) never fires while the vehicle moves, on any simulated
//! scenario and seed, with the data-sheet config: the static detector may be fooled by a quiet
//! IMU (the simulator's steady drive) and a missing or wrong GNSS speed, but not the filter's
//! own speed.

use egi_drive_io::load::scenario_drive;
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
    static_updates_at_speed_with(scenario, seed, None)
}

fn static_updates_at_speed_with(scenario: &str, seed: u64, filter_speed_max_m_s: Option<f64>) -> (u64, u64, f64) {
    static_updates_above(scenario, seed, 0.5, &|p| {
        if let Some(v) = filter_speed_max_m_s {
            p.static_detect.filter_speed_max_m_s = v;
        }
    })
}

/// (static updates at a true speed above `speed_m_s`, static updates in all, the worst speed)
/// with the data-sheet config changed by `change`.
fn static_updates_above(
    scenario: &str,
    seed: u64,
    speed_m_s: f64,
    change: &dyn Fn(&mut egi_kernels::FilterParams),
) -> (u64, u64, f64) {
    let mut ld = scenario_drive(scenario, Some(seed)).expect("simulate");
    change(&mut ld.base);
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
    assert!(m.diverged.is_none(), "{scenario} seed {seed}: {:?}", m.diverged);
    (at_speed, all, worst)
}

#[test]
fn no_stationarity_update_fires_at_speed_on_any_scenario() {
    let mut report = Vec::new();
    for scenario in ["default", "open-sky", "urban", "tunnel", "kf-gins-track", "static"] {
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
/// on a straight road, so no GNSS speed vetoes the quiet IMU; without the guard a ZUPT fires
/// there and the filter's speed falls to 0.1 m/s (118 m error later).
#[test]
fn without_the_filter_speed_a_steady_drive_with_a_missing_fix_is_taken_for_a_stop() {
    let (at_speed, _, worst) = static_updates_at_speed_with("urban", 5, Some(0.0));
    assert!(at_speed > 0 && worst > 5.0, "{at_speed} at speed, worst {worst:.2} m/s");
    let (at_speed, _, _) = static_updates_at_speed_with("urban", 5, None);
    assert_eq!(at_speed, 0);
}

/// A vehicle pulling away at a steady acceleration reads a constant |f| and no rotation, which
/// the IMU's spread and rate tests take for a stop while the 1 s window is still half
/// standstill: the level test (the window's mean horizontal specific force in NED) ends the
/// stop within a fifth of a second. Without it a ZUPT fires at 0.25-0.31 m/s on the default and
/// urban drives; with it, none above 0.2 m/s.
#[test]
fn no_stop_is_declared_while_pulling_away() {
    let (mut with, mut without) = (Vec::new(), Vec::new());
    for (scenario, seed) in [("default", 1), ("default", 3), ("urban", 5), ("urban", 11)] {
        let (n, _, worst) = static_updates_above(scenario, seed, 0.2, &|_| {});
        with.push((scenario, seed, n, worst));
        let (n, _, worst) =
            static_updates_above(scenario, seed, 0.2, &|p| p.static_detect.accel_horizontal_max_m_s2 = 0.0);
        without.push((scenario, seed, n, worst));
    }
    eprintln!("with the level test {with:?}\nwithout {without:?}");
    assert!(with.iter().all(|w| w.2 == 0), "static updates above 0.2 m/s: {with:?}");
    assert!(without.iter().any(|w| w.2 > 0), "without the level test none fires while pulling away: {without:?}");
}
