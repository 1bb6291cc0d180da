//! Sharded sweeps (`egi_tuner::shard`) on a synthetic backend: shards run one after another
//! merge into the unsharded sweep's files bit for bit; a killed shard resumes from its own
//! journal; duplicate journal lines count once; an incomplete set is refused with the missing
//! shards named; a different drive file is refused; CMA-ES islands merge by best score.

mod common;

use std::path::Path;

use common::Bowl;
use egi_kernels::FilterParams;
use egi_tuner::shard::{self, merge_shards, run_shard, Shard};
use egi_tuner::sweep::DriveInfo;
use egi_tuner::{run_sweep, ParamId, ParamSpec, Scale, SearchSpace, StrategySpec, SweepSpec, TauRefine, TunerError};

fn space() -> SearchSpace {
    SearchSpace::new(vec![
        ParamSpec::free(ParamId::ArwDegSqrtH, 0.001, 0.1, Scale::Log),
        ParamSpec::free(ParamId::GnssStdScale, 0.5, 5.0, Scale::Log),
        ParamSpec::free(ParamId::ImuTimeOffsetMs, -20.0, 20.0, Scale::Linear),
        ParamSpec::fixed(ParamId::VrwMSSqrtH, 0.05),
    ])
    .unwrap()
}

fn spec(strategy: StrategySpec) -> SweepSpec {
    let mut s = SweepSpec::new(space(), FilterParams::default(), strategy);
    s.progress = false;
    s.batch_size = 16;
    s.tau_refine = Some(TauRefine { steps_ms: vec![2.0, 0.5], half_width: 3 });
    s.drives = vec![DriveInfo { name: "drive".into(), file: Some("drive.mcap".into()), sha256: Some("ab".repeat(32)) }];
    s
}

fn bowl() -> Bowl {
    Bowl::new(space(), vec![0.37, 0.61, 0.58])
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// best.toml without its creation time.
fn best_toml(dir: &Path) -> String {
    read(&dir.join("best.toml")).lines().filter(|l| !l.starts_with("created_unix_s")).collect::<Vec<_>>().join("\n")
}

fn assert_same_results(a: &Path, b: &Path) {
    for f in ["leaderboard.csv", "leaderboard.json", "sensitivity.csv"] {
        assert_eq!(read(&a.join(f)), read(&b.join(f)), "{f} differs");
    }
    assert_eq!(best_toml(a), best_toml(b), "best.toml differs");
}

fn unsharded(sp: &SweepSpec) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    run_sweep(&mut bowl(), sp, dir.path()).unwrap();
    dir
}

fn run_shards(sp: &SweepSpec, n: usize, out: &Path) {
    for i in 0..n {
        let r = run_shard(&mut bowl(), sp, Shard::new(i, n).unwrap(), serde_json::Value::Null, out).unwrap();
        assert_eq!(r.evaluated_now, r.assigned, "{}", r.summary());
    }
}

#[test]
fn shards_run_one_after_another_merge_into_the_unsharded_sweep_bit_for_bit() {
    for strategy in [
        StrategySpec::Sobol { candidates: 100 },
        StrategySpec::Grid { levels: 5 },
        StrategySpec::Lhs { candidates: 77 },
    ] {
        let sp = spec(strategy.clone());
        let whole = unsharded(&sp);
        for n in [1, 3, 4] {
            let out = tempfile::tempdir().unwrap();
            run_shards(&sp, n, out.path());
            let m = merge_shards(&mut bowl(), None, Some(&sp), out.path(), false).unwrap();
            assert_eq!(m.duplicates, 0);
            assert_eq!(m.missing, 0);
            assert_same_results(whole.path(), out.path());
            // the merge evaluated only the follow-up stages
            let searched = m.shards.iter().map(|s| s.done).sum::<u64>();
            assert_eq!(m.sweep.replayed, searched, "{strategy:?}, {n} shards");
        }
    }
}

#[test]
fn every_candidate_falls_to_exactly_one_shard_by_id_mod_n() {
    let sp = spec(StrategySpec::Sobol { candidates: 50 });
    let out = tempfile::tempdir().unwrap();
    run_shards(&sp, 4, out.path());
    let st = shard::shard_status(out.path()).unwrap();
    // ids 0 (the base) ..= 50, id mod 4
    assert_eq!(st.iter().map(|s| s.assigned).collect::<Vec<_>>(), vec![13, 13, 13, 12]);
    assert!(st.iter().all(|s| s.complete && s.duplicates == 0));
}

#[test]
fn a_killed_shard_resumes_from_its_journal_and_loses_nothing() {
    let sp = spec(StrategySpec::Sobol { candidates: 120 });
    let whole = unsharded(&sp);
    let out = tempfile::tempdir().unwrap();
    let n = 3;
    run_shards(&sp, n, out.path());
    // shard 1 again, killed at its third backend call: two batches in its journal, plus half a
    // line (a kill in the middle of a write)
    let d1 = shard::shard_dir(out.path(), 1);
    std::fs::remove_dir_all(&d1).unwrap();
    let mut be = bowl();
    be.fail_at = Some(2);
    let e = run_shard(&mut be, &sp, Shard::new(1, n).unwrap(), serde_json::Value::Null, out.path()).unwrap_err();
    assert!(matches!(e, TunerError::Backend { .. }), "{e}");
    let j = d1.join("journal.jsonl");
    let text = read(&j);
    assert_eq!(text.lines().count(), 2);
    let half = &text[..text.len() / 3];
    std::fs::write(&j, format!("{text}{half}")).unwrap();
    // the merge refuses the incomplete set
    assert!(matches!(
        merge_shards(&mut bowl(), None, Some(&sp), out.path(), false),
        Err(TunerError::ShardsIncomplete { .. })
    ));
    let r = run_shard(&mut bowl(), &sp, Shard::new(1, n).unwrap(), serde_json::Value::Null, out.path()).unwrap();
    assert_eq!(r.from_journal, 32, "{}", r.summary());
    assert_eq!(r.evaluated_now + r.from_journal, r.assigned);
    merge_shards(&mut bowl(), None, Some(&sp), out.path(), false).unwrap();
    assert_same_results(whole.path(), out.path());
}

#[test]
fn duplicate_journal_lines_count_once() {
    let sp = spec(StrategySpec::Grid { levels: 4 });
    let whole = unsharded(&sp);
    let out = tempfile::tempdir().unwrap();
    run_shards(&sp, 2, out.path());
    // a requeued task that wrote its first batch again
    let j = shard::shard_dir(out.path(), 0).join("journal.jsonl");
    let text = read(&j);
    let first = text.lines().next().unwrap().to_string();
    let second = text.lines().nth(1).unwrap().to_string();
    std::fs::write(&j, format!("{text}{first}\n{second}\n")).unwrap();
    let m = merge_shards(&mut bowl(), None, Some(&sp), out.path(), false).unwrap();
    let dup_lines: usize = [&first, &second]
        .iter()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["candidates"].as_array().unwrap().len())
        .sum();
    assert_eq!(m.duplicates as usize, dup_lines);
    assert_eq!(m.shards[0].done, m.shards[0].assigned);
    assert_same_results(whole.path(), out.path());
}

#[test]
fn a_merge_of_an_incomplete_set_names_the_missing_shards_and_writes_nothing() {
    let sp = spec(StrategySpec::Sobol { candidates: 99 });
    let out = tempfile::tempdir().unwrap();
    let n = 4;
    for i in [0, 1, 3] {
        run_shard(&mut bowl(), &sp, Shard::new(i, n).unwrap(), serde_json::Value::Null, out.path()).unwrap();
    }
    // shard 3 lost its last batch
    let j3 = shard::shard_dir(out.path(), 3).join("journal.jsonl");
    let text = read(&j3);
    let keep: Vec<&str> = text.lines().take(1).collect();
    std::fs::write(&j3, format!("{}\n", keep.join("\n"))).unwrap();
    let e = merge_shards(&mut bowl(), None, Some(&sp), out.path(), false).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("2 of 4 shards are incomplete"), "{msg}");
    assert!(msg.contains("shard 2 (no journal, 25 of its 25 candidates missing)"), "{msg}");
    assert!(msg.contains("shard 3 (9 of its 25 candidates missing)"), "{msg}");
    assert!(msg.contains("--partial"), "{msg}");
    assert!(!out.path().join("leaderboard.csv").exists());
    assert!(!out.path().join("journal.jsonl").exists());
    // --partial merges what is there; the missing candidates say why they have no score
    let m = merge_shards(&mut bowl(), None, Some(&sp), out.path(), true).unwrap();
    assert_eq!(m.missing, 34);
    let csv = read(&out.path().join("leaderboard.csv"));
    assert_eq!(csv.matches("not evaluated: shard 2 of 4").count(), 25);
    assert_eq!(csv.matches("not evaluated: shard 3 of 4").count(), 9);
    // the missing shards run later: a full merge replaces the partial one
    let whole = unsharded(&sp);
    std::fs::write(&j3, "").unwrap();
    for i in [2, 3] {
        run_shard(&mut bowl(), &sp, Shard::new(i, n).unwrap(), serde_json::Value::Null, out.path()).unwrap();
    }
    merge_shards(&mut bowl(), None, Some(&sp), out.path(), false).unwrap();
    assert_same_results(whole.path(), out.path());
}

#[test]
fn a_shard_with_a_different_drive_file_is_refused() {
    let sp = spec(StrategySpec::Sobol { candidates: 20 });
    let out = tempfile::tempdir().unwrap();
    run_shard(&mut bowl(), &sp, Shard::new(0, 2).unwrap(), serde_json::Value::Null, out.path()).unwrap();
    let mut other = sp.clone();
    other.drives[0].sha256 = Some("cd".repeat(32));
    let e = run_shard(&mut bowl(), &other, Shard::new(1, 2).unwrap(), serde_json::Value::Null, out.path()).unwrap_err();
    assert!(matches!(e, TunerError::DriveMismatch { drive: 0, .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains(&"cd".repeat(32)) && msg.contains(&"ab".repeat(32)) && msg.contains("a different file"),
        "{msg}"
    );
    assert!(!shard::shard_dir(out.path(), 1).join("journal.jsonl").exists());
    // the same file under another name is the same drive
    let mut moved = sp.clone();
    moved.drives[0].file = Some("/mnt/shared/drive.mcap".into());
    run_shard(&mut bowl(), &moved, Shard::new(1, 2).unwrap(), serde_json::Value::Null, out.path()).unwrap();
    // and the merge checks too
    let e = merge_shards(&mut bowl(), None, Some(&other), out.path(), false).unwrap_err();
    assert!(matches!(e, TunerError::DriveMismatch { .. }), "{e}");
    // other differences name the fields; another shard count is refused
    let mut seed = sp.clone();
    seed.seed = 9;
    let e = run_shard(&mut bowl(), &seed, Shard::new(1, 2).unwrap(), serde_json::Value::Null, out.path()).unwrap_err();
    assert!(e.to_string().contains("in: seed;"), "{e}");
    let e = run_shard(&mut bowl(), &sp, Shard::new(1, 3).unwrap(), serde_json::Value::Null, out.path()).unwrap_err();
    assert!(e.to_string().contains("has 2 shards"), "{e}");
}

#[test]
fn cmaes_islands_merge_by_best_score_and_one_island_is_the_unsharded_search() {
    let cma = StrategySpec::Cmaes { candidates: 96, population: Some(8), sigma0: 0.3 };
    let sp = spec(cma);
    // one island = the unsharded sweep
    let whole = unsharded(&sp);
    let one = tempfile::tempdir().unwrap();
    run_shards(&sp, 1, one.path());
    merge_shards(&mut bowl(), None, Some(&sp), one.path(), false).unwrap();
    assert_same_results(whole.path(), one.path());
    // four islands with derived seeds, 24 candidates each
    let out = tempfile::tempdir().unwrap();
    run_shards(&sp, 4, out.path());
    let m = merge_shards(&mut bowl(), None, Some(&sp), out.path(), false).unwrap();
    assert_eq!(m.islands.len(), 4);
    assert!(m.islands.iter().all(|r| r.candidates == 24 && r.complete && r.best_id.is_some()));
    let seeds: std::collections::BTreeSet<u64> = m.islands.iter().map(|r| r.seed).collect();
    assert_eq!(seeds.len(), 4);
    assert_eq!(m.islands[0].seed, sp.seed);
    let best_island = m.islands.iter().map(|r| r.best_score).fold(f64::INFINITY, f64::min);
    assert!(m.sweep.best.score <= best_island);
    assert!(m.summary().contains("islands' best scores: min"), "{}", m.summary());
    let csv = read(&out.path().join("islands.csv"));
    assert_eq!(csv.lines().count(), 5, "{csv}");
    // every island's candidates are in the leaderboard: base + 4 × 24 + follow-up stages
    assert!(m.sweep.candidates > 97);
}

#[test]
fn a_merge_killed_in_its_follow_up_stages_resumes() {
    let sp = spec(StrategySpec::Sobol { candidates: 64 });
    let whole = unsharded(&sp);
    let out = tempfile::tempdir().unwrap();
    run_shards(&sp, 2, out.path());
    let mut be = bowl();
    be.fail_at = Some(1);
    assert!(merge_shards(&mut be, None, Some(&sp), out.path(), false).is_err());
    let mut be = bowl();
    let m = merge_shards(&mut be, None, Some(&sp), out.path(), false).unwrap();
    assert!(m.sweep.replayed > 65, "the first τ level came from the merge's own journal");
    assert_same_results(whole.path(), out.path());
}
