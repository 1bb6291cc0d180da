//! Outage objectives at several phases on a synthetic backend: the plan runs at the phases'
//! shifted starts, the fitting (even) and held-out (odd) phases both reach the leaderboard,
//! the summary and `best.toml`; the pick is `select::pick` over the leaderboard; too few
//! windows are refused with the flags that fix it; shards and merge, and a killed and resumed
//! sweep, equal the unsharded uninterrupted sweep bit for bit.

mod common;

use std::path::Path;

use common::Bowl;
use egi_kernels::outage::OutagePlan;
use egi_kernels::FilterParams;
use egi_tuner::output::Phase;
use egi_tuner::select::{self, PickRule, Scored};
use egi_tuner::shard::{merge_shards, run_shard, Shard};
use egi_tuner::sweep::{parsimony_coords, DriveInfo};
use egi_tuner::{
    resume_sweep, run_sweep, Leaderboard, LeaderboardEntry, ParamId, ParamSpec, Scale, SearchSpace, StrategySpec,
    SweepSpec, TauRefine, TunerError,
};

const PLAN: OutagePlan = OutagePlan { period_s: 60.0, length_s: 10.0, start_after_s: 90.0 };

fn space() -> SearchSpace {
    SearchSpace::new(vec![
        ParamSpec::free(ParamId::ArwDegSqrtH, 0.001, 0.1, Scale::Log),
        ParamSpec::free(ParamId::GnssStdScale, 0.5, 5.0, Scale::Log),
        ParamSpec::free(ParamId::ImuTimeOffsetMs, -20.0, 20.0, Scale::Linear),
    ])
    .unwrap()
}

fn spec(candidates: usize) -> SweepSpec {
    let mut s = SweepSpec::new(space(), FilterParams::default(), StrategySpec::Sobol { candidates });
    s.progress = false;
    s.batch_size = 16;
    s.objective = "outage".parse().unwrap();
    s.eval.outage = Some(PLAN);
    s.tau_refine = Some(TauRefine { steps_ms: vec![2.0, 0.5], half_width: 2 });
    s.drives = vec![DriveInfo { name: "drive".into(), file: Some("drive.mcap".into()), sha256: Some("cd".repeat(32)) }];
    s
}

fn bowl(windows: u64) -> Bowl {
    let mut b = Bowl::new(space(), vec![0.37, 0.61, 0.58]);
    b.outage_windows = Some(windows);
    b
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn best_toml(dir: &Path) -> String {
    read(&dir.join("best.toml")).lines().filter(|l| !l.starts_with("created_unix_s")).collect::<Vec<_>>().join("\n")
}

fn assert_same_results(a: &Path, b: &Path) {
    for f in ["leaderboard.csv", "leaderboard.json", "sensitivity.csv"] {
        assert_eq!(read(&a.join(f)), read(&b.join(f)), "{f} differs");
    }
    assert_eq!(best_toml(a), best_toml(b), "best.toml differs");
}

#[test]
fn the_outage_plan_runs_at_phases_that_cover_the_drive_with_fit_and_held_out_scores() {
    let sp = spec(32);
    assert_eq!(sp.phase_count(), 6, "⌈60 / 10⌉ phases by default");
    let dir = tempfile::tempdir().unwrap();
    let mut b = bowl(5);
    let r = run_sweep(&mut b, &sp, dir.path()).unwrap();
    // every batch runs the six phases in order, 10 s apart
    let starts: Vec<f64> = b.plans.iter().take(6).map(|p| p.unwrap().start_after_s).collect();
    assert_eq!(starts, vec![90.0, 100.0, 110.0, 120.0, 130.0, 140.0]);
    assert_eq!(b.plans.len() % 6, 0);
    assert!(b.plans.iter().all(|p| p.is_some_and(|p| p.period_s == 60.0 && p.length_s == 10.0)));
    // both scores and the noise reach the report, the leaderboard and best.toml
    assert!(r.best.holdout_score.is_some() && r.best.score_se.is_some() && r.base_holdout_score.is_some());
    assert_eq!(r.outage_windows, vec![vec![5; 6]]);
    let lb = Leaderboard::read_json(&dir.path().join("leaderboard.json")).unwrap();
    assert!(lb.entries.iter().filter(|e| e.score.is_some()).all(|e| e.holdout_score.is_some() && e.score_se.is_some()));
    // the leaderboard says whether its first two differ beyond noise
    let t = lb.top_two.as_ref().expect("the first two");
    assert_eq!((t.first_id, t.second_id), (lb.entries[0].id, lb.entries[1].id));
    let (a, b) = (&lb.entries[0], &lb.entries[1]);
    let noise = 2.0 * a.score_se.unwrap().hypot(b.score_se.unwrap());
    assert_eq!(t.beyond_noise, Some(b.score.unwrap() - a.score.unwrap() > noise));
    let csv = Leaderboard::read_csv(&dir.path().join("leaderboard.csv")).unwrap();
    assert_eq!(
        csv.iter().map(|e| e.holdout_score).collect::<Vec<_>>(),
        lb.entries.iter().map(|e| e.holdout_score).collect::<Vec<_>>()
    );
    let best = read(&dir.path().join("best.toml"));
    assert!(best.contains("holdout_score =") && best.contains("score_se =") && best.contains("selection ="), "{best}");
    let s = r.summary();
    assert!(s.contains("outage windows per phase, train drive 0: 5 5 5 5 5 5"), "{s}");
    assert!(s.contains("6 phases: 15 windows fitted (even phases), 15 held out (odd phases)"), "{s}");
    assert!(s.contains("score (held-out outage phases"), "{s}");
    assert!(s.contains("first two by score:") && s.contains("noise (2 standard errors"), "{s}");
    // the sensitivity table says what the windows constrain
    assert!(r.notes.iter().any(|n| n.contains("the data constrain")), "{:?}", r.notes);
    assert!(read(&dir.path().join("sensitivity.csv"))
        .starts_with("parameter,offset_norm,value,score,delta_score,reason,score_se,beyond_noise\n"));
}

/// The sweep's best is the pick rule applied to its leaderboard (the selectable phases), under
/// either rule: the parsimony rule's pick lies no further from the base than the lowest
/// fitting score's candidate, the held-out rule's pick holds out no worse than it; the
/// summary and best.toml name the rule.
#[test]
fn the_best_is_the_pick_rule_over_the_leaderboard() {
    for rule in PickRule::ALL {
        let mut sp = spec(64);
        sp.pick_rule = rule;
        let dir = tempfile::tempdir().unwrap();
        let r = run_sweep(&mut bowl(5), &sp, dir.path()).unwrap();
        let lb = Leaderboard::read_json(&dir.path().join("leaderboard.json")).unwrap();
        let sel: Vec<_> = lb
            .entries
            .iter()
            .filter(|e| {
                matches!(e.phase, Phase::Base | Phase::Search | Phase::Tau | Phase::Sensitivity) && e.score.is_some()
            })
            .collect();
        let origin = parsimony_coords(&sp.space, &sp.space.read(&sp.base));
        let dist = |e: &LeaderboardEntry| {
            let v: Vec<f64> = e.params.iter().map(|(_, v)| *v).collect();
            select::normalised_distance(&parsimony_coords(&sp.space, &v), &origin)
        };
        let scored: Vec<Scored> = sel
            .iter()
            .map(|e| Scored {
                id: e.id,
                fit: e.score.unwrap(),
                fit_se: e.score_se,
                holdout: e.holdout_score,
                holdout_se: egi_tuner::objective::combine_se(&e.per_drive, true),
                base_dist: Some(dist(e)),
            })
            .collect();
        let i = select::pick(&scored, rule).unwrap();
        assert_eq!(r.best.id, sel[i].id, "{rule}");
        assert_eq!(lb.best_id, Some(r.best.id));
        let lowest = sel.iter().min_by(|a, b| a.score.unwrap().total_cmp(&b.score.unwrap())).unwrap();
        match rule {
            PickRule::Parsimony => assert!(dist(sel[i]) <= dist(lowest)),
            PickRule::HoldoutInBand => assert!(r.best.holdout_score.unwrap() <= lowest.holdout_score.unwrap()),
            PickRule::FitInHoldoutBand => {
                let h0 = sel.iter().filter_map(|e| e.holdout_score).fold(f64::INFINITY, f64::min);
                assert!(r.best.holdout_score.unwrap() >= h0);
                assert!(r.best.score <= sel.iter().find(|e| e.holdout_score == Some(h0)).unwrap().score.unwrap());
            }
        }
        assert_eq!(r.selection, rule.describe());
        assert!(r.summary().contains(&format!("picked by {}", rule.describe())), "{}", r.summary());
        assert!(read(&dir.path().join("best.toml")).contains(&format!("selection = \"{}\"", rule.describe())));
    }
}

/// The parsimony distance counts every free parameter of the space but τ, each on [0, 1].
#[test]
fn the_parsimony_distance_leaves_out_the_time_offset() {
    let sp = space();
    let at = |arw: f64, scale: f64, tau: f64| parsimony_coords(&sp, &[arw, scale, tau]);
    assert_eq!(at(0.01, 0.5, -20.0), at(0.01, 0.5, 20.0));
    let (a, b) = (at(0.001, 0.5, 0.0), at(0.1, 5.0, 0.0));
    assert_eq!(a, vec![0.0, 0.0]);
    assert!((select::normalised_distance(&a, &b) - 2f64.sqrt()).abs() < 1e-12);
}

/// A sweep's state file written before the pick rule was recorded resumes under the rule it
/// was started with (the held-out one), whatever the spec's rule; a new spec defaults to it.
#[test]
fn a_state_file_without_a_pick_rule_keeps_the_old_rule() {
    assert_eq!(spec(16).pick_rule, PickRule::HoldoutInBand);
    let mut sp = spec(16);
    sp.pick_rule = PickRule::Parsimony;
    let mut v = serde_json::to_value(&sp).unwrap();
    assert_eq!(v["pick_rule"], "parsimony");
    let back: SweepSpec = serde_json::from_value(v.clone()).unwrap();
    assert_eq!(back.pick_rule, PickRule::Parsimony);
    v.as_object_mut().unwrap().remove("pick_rule");
    let old: SweepSpec = serde_json::from_value(v).unwrap();
    assert_eq!(old.pick_rule, PickRule::HoldoutInBand);
}

#[test]
fn too_few_windows_are_refused_with_the_reason_and_the_flags_that_fix_it() {
    // 6 phases of one window each: 3 fitted and 3 held out
    let dir = tempfile::tempdir().unwrap();
    let err = run_sweep(&mut bowl(1), &spec(16), dir.path()).unwrap_err();
    assert!(matches!(err, TunerError::Objective { .. }), "{err}");
    let msg = err.to_string();
    assert!(msg.contains("too few outage windows") && msg.contains("3 fitting and 3 held-out windows"), "{msg}");
    for flag in ["--outage-length-s", "--outage-period-s", "--outage-start-s", "--outage-phases"] {
        assert!(msg.contains(flag), "{flag} not named: {msg}");
    }
    // one phase: the windows of the plan alone
    let mut sp = spec(16);
    sp.outage_phases = 1;
    let dir = tempfile::tempdir().unwrap();
    let err = run_sweep(&mut bowl(5), &sp, dir.path()).unwrap_err().to_string();
    assert!(err.contains("5 fitting windows"), "{err}");
    // enough: 2 phases of 6
    sp.outage_phases = 2;
    let dir = tempfile::tempdir().unwrap();
    let r = run_sweep(&mut bowl(6), &sp, dir.path()).unwrap();
    assert_eq!(r.outage_windows, vec![vec![6, 6]]);
}

#[test]
fn sharded_outage_sweeps_merge_into_the_unsharded_sweep_bit_for_bit() {
    for rule in PickRule::ALL {
        let mut sp = spec(48);
        sp.pick_rule = rule;
        let whole = tempfile::tempdir().unwrap();
        run_sweep(&mut bowl(5), &sp, whole.path()).unwrap();
        for n in [1, 3] {
            let out = tempfile::tempdir().unwrap();
            for i in 0..n {
                run_shard(&mut bowl(5), &sp, Shard::new(i, n).unwrap(), serde_json::Value::Null, out.path()).unwrap();
            }
            merge_shards(&mut bowl(5), None, Some(&sp), out.path(), false).unwrap();
            assert_same_results(whole.path(), out.path());
        }
    }
}

#[test]
fn a_killed_outage_sweep_resumes_into_the_uninterrupted_one() {
    let sp = spec(48);
    let whole = tempfile::tempdir().unwrap();
    run_sweep(&mut bowl(5), &sp, whole.path()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut b = bowl(5);
    b.fail_at = Some(6 * 2 + 3); // inside the third batch's phases
    assert!(run_sweep(&mut b, &sp, dir.path()).is_err());
    let r = resume_sweep(&mut bowl(5), None, dir.path()).unwrap();
    assert!(r.replayed > 0);
    assert_same_results(whole.path(), dir.path());
}
