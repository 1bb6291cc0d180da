//! Truth objectives with the drive's truth cut into time blocks, on a synthetic backend: the
//! fitted (even) and held-out (odd) blocks both reach the leaderboard, the summary and
//! `best.toml`, with a standard error from the spread over blocks; too few blocks, and blocks
//! with an objective that has no truth, are refused with the flag that fixes it; shards and
//! merge equal the unsharded sweep bit for bit.

mod common;

use std::path::Path;

use common::Bowl;
use egi_kernels::FilterParams;
use egi_tuner::shard::{merge_shards, run_shard, Shard};
use egi_tuner::{run_sweep, Leaderboard, ParamId, ParamSpec, Scale, SearchSpace, StrategySpec, SweepSpec, TunerError};

fn space() -> SearchSpace {
    SearchSpace::new(vec![
        ParamSpec::free(ParamId::ArwDegSqrtH, 0.001, 0.1, Scale::Log),
        ParamSpec::free(ParamId::GnssStdScale, 0.5, 5.0, Scale::Log),
    ])
    .unwrap()
}

fn spec(candidates: usize, blocks: u32) -> SweepSpec {
    let mut s = SweepSpec::new(space(), FilterParams::default(), StrategySpec::Sobol { candidates });
    s.progress = false;
    s.batch_size = 16;
    s.tau_refine = None;
    s.eval.time_blocks = blocks;
    s
}

fn bowl() -> Bowl {
    Bowl::new(space(), vec![0.37, 0.61])
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn a_truth_objective_fits_the_even_time_blocks_and_holds_out_the_odd_ones() {
    let sp = spec(32, 12);
    assert!(sp.has_holdout() && sp.time_blocks_on());
    let dir = tempfile::tempdir().unwrap();
    let mut b = bowl();
    let r = run_sweep(&mut b, &sp, dir.path()).unwrap();
    assert_eq!(r.outage_windows, vec![vec![6, 6]], "6 fitted and 6 held-out blocks");
    assert_eq!(r.time_blocks, 12);
    let (h, se) = (r.best.holdout_score.expect("a held-out score"), r.best.score_se.expect("a standard error"));
    assert!(h.is_finite() && h > 0.0 && se > 0.0 && se < r.best.score, "held out {h}, se {se}");
    // the fitting and the held-out scores are the RMS over their own blocks: they differ
    assert!((h - r.best.score).abs() > 1e-9, "held out {h} = fit {}", r.best.score);
    let lb = Leaderboard::read_json(&dir.path().join("leaderboard.json")).unwrap();
    assert!(lb.entries.iter().filter(|e| e.score.is_some()).all(|e| e.holdout_score.is_some() && e.score_se.is_some()));
    let best = read(&dir.path().join("best.toml"));
    assert!(
        best.contains("holdout_score =") && best.contains("score_se =") && best.contains("holdout-in-band"),
        "{best}"
    );
    let s = r.summary();
    assert!(s.contains("12 time blocks per drive") && s.contains("6 blocks fitted (even), 6 held out (odd)"), "{s}");
    assert!(s.contains("score (held-out time blocks"), "{s}");
    // without blocks: no held-out score, the lowest score over the whole drive
    let dir = tempfile::tempdir().unwrap();
    let r0 = run_sweep(&mut bowl(), &spec(32, 0), dir.path()).unwrap();
    assert!(r0.best.holdout_score.is_none() && r0.outage_windows.is_empty() && r0.time_blocks == 0);
}

#[test]
fn too_few_time_blocks_are_refused_with_the_flag_that_fixes_it() {
    let dir = tempfile::tempdir().unwrap();
    let err = run_sweep(&mut bowl(), &spec(16, 8), dir.path()).unwrap_err();
    assert!(matches!(err, TunerError::Objective { .. }), "{err}");
    let msg = err.to_string();
    assert!(msg.contains("too few time blocks") && msg.contains("4 fitted and 4 held-out blocks"), "{msg}");
    assert!(msg.contains("--time-blocks") && msg.contains("at least 12"), "{msg}");
    // one block splits nothing; blocks with an objective that has a term without truth
    let err = run_sweep(&mut bowl(), &spec(16, 1), dir.path()).unwrap_err().to_string();
    assert!(err.contains("time_blocks = 1") && err.contains("--time-blocks"), "{err}");
    let mut sp = spec(16, 12);
    sp.objective = "rmse2d=1,nis=1".parse().unwrap();
    let err = run_sweep(&mut bowl(), &sp, dir.path()).unwrap_err().to_string();
    assert!(err.contains("has a term without truth") && err.contains("--time-blocks 0"), "{err}");
}

#[test]
fn sharded_time_block_sweeps_merge_into_the_unsharded_sweep_bit_for_bit() {
    let sp = spec(48, 12);
    let whole = tempfile::tempdir().unwrap();
    run_sweep(&mut bowl(), &sp, whole.path()).unwrap();
    let out = tempfile::tempdir().unwrap();
    for i in 0..3 {
        run_shard(&mut bowl(), &sp, Shard::new(i, 3).unwrap(), serde_json::Value::Null, out.path()).unwrap();
    }
    merge_shards(&mut bowl(), None, Some(&sp), out.path(), false).unwrap();
    for f in ["leaderboard.csv", "leaderboard.json", "sensitivity.csv"] {
        assert_eq!(read(&whole.path().join(f)), read(&out.path().join(f)), "{f} differs");
    }
    let best = |d: &Path| {
        read(&d.join("best.toml")).lines().filter(|l| !l.starts_with("created_unix_s")).collect::<Vec<_>>().join("\n")
    };
    assert_eq!(best(whole.path()), best(out.path()), "best.toml differs");
}

/// With held-out drives the held-out score is the mean of those drives' whole scores and the
/// fitting score the mean of the others'; the summary says which drives; holding every train
/// drive out is refused; shards and merge equal the unsharded sweep.
#[test]
fn held_out_drives_make_the_held_out_score_and_none_of_the_fitting_one() {
    let mut sp = spec(32, 12);
    sp.train_drives = vec![0, 1, 2, 3];
    sp.holdout_drives = vec![1, 3];
    assert!(sp.has_holdout() && !sp.time_blocks_on(), "held-out drives replace the time blocks");
    let mut b = bowl();
    b.drives = 4;
    b.drive_offset = 0.1;
    let dir = tempfile::tempdir().unwrap();
    let r = run_sweep(&mut b, &sp, dir.path()).unwrap();
    assert_eq!(r.holdout_drives, vec![1, 3]);
    // the Bowl's score on drive d is its bowl + 0.1·d: fit = bowl + 0.1, held out = bowl + 0.2
    let h = r.best.holdout_score.expect("a held-out score");
    assert!((h - r.best.score - 0.1).abs() < 1e-12, "held out {h}, fit {}", r.best.score);
    assert!(r.base_holdout_score.is_some());
    let s = r.summary();
    assert!(
        s.contains("held-out drives (scored whole, not fitted): [1, 3]") && s.contains("score (held-out drives"),
        "{s}"
    );
    // every train drive held out leaves nothing to fit
    let mut all = sp.clone();
    all.holdout_drives = vec![0, 1, 2, 3];
    let mut b4 = bowl();
    b4.drives = 4;
    let err = run_sweep(&mut b4, &all, tempfile::tempdir().unwrap().path()).unwrap_err().to_string();
    assert!(err.contains("at least one must be fitted") && err.contains("--holdout-drives"), "{err}");
    // shards and merge
    let out = tempfile::tempdir().unwrap();
    let mk = || {
        let mut b = bowl();
        b.drives = 4;
        b.drive_offset = 0.1;
        b
    };
    for i in 0..2 {
        run_shard(&mut mk(), &sp, Shard::new(i, 2).unwrap(), serde_json::Value::Null, out.path()).unwrap();
    }
    merge_shards(&mut mk(), None, Some(&sp), out.path(), false).unwrap();
    for f in ["leaderboard.csv", "leaderboard.json", "sensitivity.csv"] {
        assert_eq!(read(&dir.path().join(f)), read(&out.path().join(f)), "{f} differs");
    }
}
