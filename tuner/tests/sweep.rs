mod common;

use std::path::Path;

use common::{Bowl, TauBowl};
use egi_config::FilterConfigFile;
use egi_kernels::FilterParams;
use egi_tuner::{
    resume_sweep, run_sweep, run_sweep_checked, Leaderboard, Objective, ParamId, ParamSpec, Phase, Scale, SearchSpace,
    StrategySpec, SweepSpec, TauRefine, Term, TunerError,
};

fn space3() -> SearchSpace {
    SearchSpace::new(vec![
        ParamSpec::free(ParamId::ArwDegSqrtH, 0.001, 0.1, Scale::Log),
        ParamSpec::free(ParamId::GnssStdScale, 0.5, 5.0, Scale::Log),
        ParamSpec::free(ParamId::LeverArmXM, -1.0, 1.0, Scale::Linear),
        ParamSpec::fixed(ParamId::VrwMSSqrtH, 0.05),
    ])
    .unwrap()
}

fn spec(space: SearchSpace, strategy: StrategySpec) -> SweepSpec {
    let mut s = SweepSpec::new(space, FilterParams::default(), strategy);
    s.progress = false;
    s.batch_size = 32;
    s.tau_refine = None;
    s
}

fn dist(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
}

fn best_u(space: &SearchSpace, rep: &egi_tuner::SweepReport) -> Vec<f64> {
    let vals: Vec<f64> = rep.best.values.iter().map(|v| v.1).collect();
    space.encode(&vals)
}

#[test]
fn grid_finds_the_bowl_minimum_within_half_a_step() {
    let dir = tempfile::tempdir().unwrap();
    let center = vec![0.33, 0.68, 0.52];
    let mut be = Bowl::new(space3(), center.clone());
    let mut sp = spec(space3(), StrategySpec::Grid { levels: 11 });
    sp.sensitivity = None; // the grid alone
    let rep = run_sweep(&mut be, &sp, dir.path()).unwrap();
    let u = best_u(&sp.space, &rep);
    for (u, c) in u.iter().zip(&center) {
        assert!((u - c).abs() <= 0.05 + 1e-9, "best {u:?} vs centre {center:?}");
    }
    // 11³ grid points + the base, every one in the leaderboard.
    assert_eq!(rep.candidates as usize, 11 * 11 * 11 + 1);
    assert_eq!(rep.best.phase, Phase::Search);
    // The fixed parameter is applied.
    assert_eq!(rep.best.params.imu_noise.vrw_m_s_sqrt_s, [0.05 / 60.0; 3]);
}

#[test]
fn sobol_gets_close_to_the_minimum() {
    let dir = tempfile::tempdir().unwrap();
    let center = vec![0.71, 0.24, 0.43];
    let mut be = Bowl::new(space3(), center.clone());
    let sp = spec(space3(), StrategySpec::Sobol { candidates: 1024 });
    let rep = run_sweep(&mut be, &sp, dir.path()).unwrap();
    let d = dist(&best_u(&sp.space, &rep), &center);
    assert!(d < 0.08, "best is {d} from the centre");
}

#[test]
fn lhs_gets_close_to_the_minimum() {
    let dir = tempfile::tempdir().unwrap();
    let center = vec![0.15, 0.55, 0.9];
    let mut be = Bowl::new(space3(), center.clone());
    let sp = spec(space3(), StrategySpec::Lhs { candidates: 1024 });
    let rep = run_sweep(&mut be, &sp, dir.path()).unwrap();
    assert!(dist(&best_u(&sp.space, &rep), &center) < 0.12);
}

#[test]
fn cmaes_converges_on_an_anisotropic_bowl() {
    let dir = tempfile::tempdir().unwrap();
    let center = vec![0.21, 0.83, 0.64];
    let mut be = Bowl::new(space3(), center.clone());
    be.weights = vec![1.0, 30.0, 300.0];
    let mut sp = spec(space3(), StrategySpec::Cmaes { candidates: 1500, population: Some(12), sigma0: 0.3 });
    sp.sensitivity = None;
    let rep = run_sweep(&mut be, &sp, dir.path()).unwrap();
    let u = best_u(&sp.space, &rep);
    for (u, c) in u.iter().zip(&center) {
        assert!((u - c).abs() < 2e-3, "best {u:?} vs centre {center:?}");
    }
    assert!((rep.best.score - 0.1).abs() < 1e-4);
}

fn tau_space() -> SearchSpace {
    SearchSpace::new(vec![
        ParamSpec::free(ParamId::ArwDegSqrtH, 0.001, 0.1, Scale::Log),
        ParamSpec::free(ParamId::ImuTimeOffsetMs, -20.0, 20.0, Scale::Linear),
    ])
    .unwrap()
}

#[test]
fn tau_refinement_recovers_7_3_ms_within_0_05_ms() {
    for strategy in [StrategySpec::Sobol { candidates: 64 }, StrategySpec::Grid { levels: 5 }] {
        let dir = tempfile::tempdir().unwrap();
        let mut be = TauBowl { space: tau_space(), tau_ms: 7.3, others_center: vec![0.4] };
        let mut sp = spec(tau_space(), strategy.clone());
        sp.tau_refine = Some(TauRefine::default());
        let rep = run_sweep(&mut be, &sp, dir.path()).unwrap();
        let tau = rep.tau_ms.unwrap();
        assert!((tau - 7.3).abs() <= 0.05, "{strategy:?}: τ = {tau} ms");
        // On an exact parabola the sub-step vertex lands on the minimum.
        assert!((tau - 7.3).abs() < 1e-6, "{strategy:?}: τ = {tau} ms");
        assert!((rep.best.params.imu_time_offset_s - tau * 1e-3).abs() < 1e-15);
        let lb = Leaderboard::read_json(&dir.path().join("leaderboard.json")).unwrap();
        let n_tau = lb.entries.iter().filter(|e| e.phase == Phase::Tau).count();
        assert!((8..=32).contains(&n_tau), "{n_tau} τ candidates");
        // Without refinement the coarse search alone is further off (the refinement did work).
        if let StrategySpec::Grid { .. } = strategy {
            let dir2 = tempfile::tempdir().unwrap();
            sp.tau_refine = None;
            sp.sensitivity = None;
            let rep2 = run_sweep(&mut be, &sp, dir2.path()).unwrap();
            assert!((rep2.tau_ms.unwrap() - 7.3).abs() > 1.0);
        }
    }
}

/// Every candidate of a leaderboard with its score, for comparing sweeps.
type Row = (u64, Phase, Vec<(String, f64)>, Option<f64>, Option<f64>);

fn rows(dir: &Path) -> Vec<Row> {
    let lb = Leaderboard::read_json(&dir.join("leaderboard.json")).unwrap();
    let mut r: Vec<_> =
        lb.entries.into_iter().map(|e| (e.id, e.phase, e.params, e.score, e.validation_score)).collect();
    r.sort_by_key(|x| x.0);
    r
}

#[test]
fn a_sweep_killed_at_batch_k_resumes_to_the_uninterrupted_result() {
    for strategy in [
        StrategySpec::Cmaes { candidates: 200, population: Some(10), sigma0: 0.3 },
        StrategySpec::Sobol { candidates: 200 },
    ] {
        let center = vec![0.3, 0.6, 0.45];
        let mut sp = spec(space3(), strategy.clone());
        sp.batch_size = 16;
        sp.validation_drives = vec![1];
        // Uninterrupted.
        let full = tempfile::tempdir().unwrap();
        let mut be = Bowl::new(space3(), center.clone());
        be.drives = 2;
        let rep_full = run_sweep(&mut be, &sp, full.path()).unwrap();

        // Killed at the first, the 7th and the last backend call (validation), then resumed
        // with a fresh backend.
        for fail_at in [0, 6, be.calls - 1] {
            let part = tempfile::tempdir().unwrap();
            let mut failing = Bowl::new(space3(), center.clone());
            failing.drives = 2;
            failing.fail_at = Some(fail_at);
            let err = run_sweep(&mut failing, &sp, part.path()).unwrap_err();
            assert!(matches!(err, TunerError::Backend { .. }), "{err}");
            assert!(err.to_string().contains("synthetic failure"), "{err}");
            let done_before = failing.evaluated;
            // A kill in the middle of writing a batch leaves half a line: it must be dropped.
            {
                use std::io::Write;
                let mut f = std::fs::OpenOptions::new().append(true).open(part.path().join("journal.jsonl")).unwrap();
                f.write_all(b"{\"batch\": 99, \"phase\": \"sea").unwrap();
            }
            // Starting afresh in the same directory is refused.
            let mut fresh = Bowl::new(space3(), center.clone());
            fresh.drives = 2;
            assert!(matches!(run_sweep(&mut fresh, &sp, part.path()), Err(TunerError::Spec(_))));
            let rep = resume_sweep(&mut fresh, None, part.path()).unwrap();
            assert_eq!(rows(part.path()), rows(full.path()), "{strategy:?}, kill at {fail_at}");
            assert_eq!(rep.best.id, rep_full.best.id);
            assert_eq!(rep.best.params, rep_full.best.params);
            assert_eq!(rep.best.validation_score, rep_full.best.validation_score);
            let best_a = std::fs::read_to_string(part.path().join("best.toml")).unwrap();
            let best_b = std::fs::read_to_string(full.path().join("best.toml")).unwrap();
            let strip = |t: &str| t.lines().filter(|l| !l.starts_with("created_unix_s")).collect::<Vec<_>>().join("\n");
            assert_eq!(strip(&best_a), strip(&best_b));
            // Nothing finished was redone: the resumed run evaluated only what was missing.
            assert_eq!(rep.replayed as usize + rep.evaluated_now as usize, rep_full.evaluated_now as usize);
            assert_eq!(rep.replayed > 0, fail_at > 0);
            assert_eq!(fresh.evaluated + done_before, be.evaluated);
            if fail_at != 6 {
                continue;
            }
            // Resuming a finished sweep evaluates nothing and gives the same files.
            let mut idle = Bowl::new(space3(), center.clone());
            idle.drives = 2;
            let again = resume_sweep(&mut idle, None, part.path()).unwrap();
            assert_eq!(idle.evaluated, 0);
            assert_eq!(again.best.params, rep.best.params);
        }
    }
}

#[test]
fn diverged_candidates_score_infinity_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let mut be = Bowl::new(space3(), vec![0.5, 0.5, 0.5]);
    be.diverge_above = Some(0.8);
    let sp = spec(space3(), StrategySpec::Sobol { candidates: 128 });
    let rep = run_sweep(&mut be, &sp, dir.path()).unwrap();
    let lb = Leaderboard::read_json(&dir.path().join("leaderboard.json")).unwrap();
    let div: Vec<_> = lb.entries.iter().filter(|e| e.diverged).collect();
    assert!(div.len() > 10);
    for e in &div {
        assert_eq!(e.score, None);
        assert!(e.reason.as_deref().unwrap().contains("non-finite"), "{:?}", e.reason);
    }
    assert!(lb.entries.iter().filter(|e| !e.diverged).all(|e| e.score.is_some()));
    // Diverged rows sort last; the CSV says "inf" and "true" for them.
    assert!(lb.entries.last().unwrap().diverged);
    let csv = std::fs::read_to_string(dir.path().join("leaderboard.csv")).unwrap();
    assert!(csv.lines().any(|l| l.contains(",inf,true,drive 0: non-finite")));
    assert!(rep.best.score.is_finite());
}

#[test]
fn the_objective_without_truth_is_an_error_for_rmse_and_works_for_nll() {
    let dir = tempfile::tempdir().unwrap();
    let mut be = Bowl::new(space3(), vec![0.3, 0.3, 0.3]);
    be.no_truth = true;
    let sp = spec(space3(), StrategySpec::Sobol { candidates: 64 });
    let err = run_sweep(&mut be, &sp, dir.path()).unwrap_err();
    assert!(matches!(err, TunerError::Objective { .. }));
    assert!(err.to_string().contains("truth"), "{err}");
    let dir = tempfile::tempdir().unwrap();
    let mut sp = sp.clone();
    sp.objective = Objective::single(Term::Nll);
    sp.sensitivity = None;
    let rep = run_sweep(&mut be, &sp, dir.path()).unwrap();
    assert!(dist(&best_u(&sp.space, &rep), &[0.3, 0.3, 0.3]) < 0.2);
}

#[test]
fn the_outage_objective_needs_an_outage_plan() {
    let dir = tempfile::tempdir().unwrap();
    let mut be = Bowl::new(space3(), vec![0.3, 0.3, 0.3]);
    let mut sp = spec(space3(), StrategySpec::Sobol { candidates: 8 });
    sp.objective = "outage".parse().unwrap();
    let err = run_sweep(&mut be, &sp, dir.path()).unwrap_err();
    assert!(err.to_string().contains("outage"), "{err}");
    sp.eval.outage = Some(egi_tuner::OutagePlan { period_s: 60.0, length_s: 90.0, start_after_s: 0.0 });
    let err = run_sweep(&mut be, &sp, dir.path()).unwrap_err();
    assert!(err.to_string().contains("length_s"), "{err}");
}

#[test]
fn the_recheck_passes_on_an_agreeing_reference_and_fails_beyond_the_budget() {
    let center = vec![0.4, 0.4, 0.6];
    let mut sp = spec(space3(), StrategySpec::Sobol { candidates: 64 });
    sp.recheck.top_k = 4;
    let dir = tempfile::tempdir().unwrap();
    let mut be = Bowl::new(space3(), center.clone());
    let mut reference = Bowl::new(space3(), center.clone());
    reference.gain = 1.005; // 0.5 %: inside the 1 % budget
    let rep = run_sweep_checked(&mut be, Some(&mut reference), &sp, dir.path()).unwrap();
    assert_eq!(rep.recheck.len(), 4);
    assert!(rep.recheck.iter().all(|r| r.within_budget && (r.rel_diff - 0.005 / 1.005).abs() < 1e-9));
    assert_eq!(reference.evaluated, 4);
    assert!(dir.path().join("recheck.csv").exists());

    let dir = tempfile::tempdir().unwrap();
    let mut be = Bowl::new(space3(), center.clone());
    let mut reference = Bowl::new(space3(), center.clone());
    reference.gain = 1.03;
    let err = run_sweep_checked(&mut be, Some(&mut reference), &sp, dir.path()).unwrap_err();
    match &err {
        TunerError::RecheckMismatch { mismatches, budget_rel } => {
            assert_eq!(*budget_rel, 0.01);
            assert_eq!(mismatches.len(), 4);
        }
        e => panic!("expected a re-check error, got {e}"),
    }
    // A config that failed its re-check is not offered as the result.
    assert!(!dir.path().join("best.toml").exists());
    assert!(dir.path().join("leaderboard.csv").exists());
}

#[test]
fn validation_scores_the_best_and_the_base_on_held_out_drives() {
    let dir = tempfile::tempdir().unwrap();
    let center = vec![0.3, 0.6, 0.5];
    let mut be = Bowl::new(space3(), center.clone());
    be.drives = 3;
    be.drive_offset = 0.5;
    let mut sp = spec(space3(), StrategySpec::Sobol { candidates: 64 });
    sp.train_drives = vec![0, 2];
    sp.validation_drives = vec![1];
    let rep = run_sweep(&mut be, &sp, dir.path()).unwrap();
    // Train score = mean over drives 0 and 2 (offsets 0 and 1.0); validation = drive 1 (0.5).
    let probe = Bowl::new(space3(), center.clone());
    let s0 = probe.score(&rep.best.params, 0);
    assert!((rep.best.score - (s0 + 0.5)).abs() < 1e-12);
    assert!((rep.best.validation_score.unwrap() - (s0 + 0.5)).abs() < 1e-12);
    let base_v = rep.base_validation_score.unwrap();
    assert!(base_v > rep.best.validation_score.unwrap());
    // A drive in both lists is refused.
    sp.validation_drives = vec![2];
    assert!(matches!(run_sweep(&mut be, &sp, tempfile::tempdir().unwrap().path()), Err(TunerError::Spec(_))));
}

#[test]
fn sensitivity_shows_pinned_and_free_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let center = vec![0.5, 0.5, 0.5];
    let mut be = Bowl::new(space3(), center.clone());
    be.weights = vec![10.0, 1.0, 1e-4]; // lever arm x hardly matters
    let sp = spec(space3(), StrategySpec::Grid { levels: 5 });
    let rep = run_sweep(&mut be, &sp, dir.path()).unwrap();
    let by = |name: &str| -> Vec<f64> {
        rep.sensitivity.iter().filter(|r| r.parameter == name && r.offset_norm != 0.0).map(|r| r.delta_score).collect()
    };
    let arw = by("arw_deg_sqrt_h");
    let gnss = by("gnss_std_scale");
    let lever = by("lever_arm_x_m");
    assert_eq!(arw.len(), 4);
    assert!(arw.iter().all(|d| *d > 0.0));
    assert!(arw.iter().sum::<f64>() > 5.0 * gnss.iter().sum::<f64>());
    assert!(lever.iter().all(|d| *d > 0.0 && *d < 1e-5), "{lever:?}");
    let csv = std::fs::read_to_string(dir.path().join("sensitivity.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 3 * 5);
    assert!(csv.starts_with("parameter,offset_norm,value,score,delta_score"));
}

#[test]
fn leaderboard_and_best_toml_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let mut be = Bowl::new(space3(), vec![0.2, 0.7, 0.4]);
    let mut sp = spec(space3(), StrategySpec::Sobol { candidates: 100 });
    sp.drives = vec![egi_tuner::DriveInfo {
        name: "open-sky".into(),
        file: Some("drives/open-sky.mcap".into()),
        sha256: Some("ab12".repeat(16)),
    }];
    let rep = run_sweep(&mut be, &sp, dir.path()).unwrap();
    let csv = Leaderboard::read_csv(&dir.path().join("leaderboard.csv")).unwrap();
    let json = Leaderboard::read_json(&dir.path().join("leaderboard.json")).unwrap();
    assert_eq!(json.best_id, Some(rep.best.id));
    assert_eq!(csv.len(), json.entries.len());
    assert_eq!(csv.len() as u64, rep.candidates);
    for (c, j) in csv.iter().zip(&json.entries) {
        assert_eq!((c.id, c.phase, &c.params, c.score, c.diverged), (j.id, j.phase, &j.params, j.score, j.diverged));
    }
    let header = std::fs::read_to_string(dir.path().join("leaderboard.csv")).unwrap();
    assert!(header.starts_with(
        "id,phase,arw_deg_sqrt_h,vrw_m_s_sqrt_h,gnss_std_scale,lever_arm_x_m,score,diverged,reason,validation_score"
    ));
    assert_eq!(csv[0].id, rep.best.id);
    assert_eq!(csv[0].params, rep.best.values);

    let best = FilterConfigFile::from_path(&dir.path().join("best.toml")).unwrap();
    assert_eq!(best.to_params().unwrap(), rep.best.params);
    // Re-applying the leaderboard's values onto the base gives the same params, bit for bit.
    let vals: Vec<f64> = csv[0].params.iter().map(|p| p.1).collect();
    assert_eq!(sp.space.apply(&sp.base, &vals), rep.best.params);
    let prov = best.provenance.unwrap();
    assert_eq!(prov.score, rep.best.score);
    assert_eq!(prov.objective, "rmse2d");
    assert_eq!(prov.strategy, "sobol");
    assert_eq!(prov.candidate_id, rep.best.id);
    assert!(prov.software.starts_with("egi-tuner "));
    assert_eq!(prov.drives[0].sha256.as_deref(), Some("ab12".repeat(16).as_str()));
    assert_eq!(prov.drives[0].role, "train");
    assert!(prov.base_score.unwrap() > prov.score);
    let text = rep.summary();
    assert!(text.contains("bowl (synthetic") && text.contains("lever_arm_x_m"), "{text}");
    assert_eq!(rep.base_values.len(), rep.best.values.len());
}

#[test]
fn resume_refuses_a_journal_from_another_spec() {
    let dir = tempfile::tempdir().unwrap();
    let mut sp = spec(space3(), StrategySpec::Sobol { candidates: 64 });
    sp.batch_size = 8;
    let mut failing = Bowl::new(space3(), vec![0.5; 3]);
    failing.fail_at = Some(4);
    assert!(run_sweep(&mut failing, &sp, dir.path()).is_err());
    // Someone edits the seed in the state file: the journal no longer matches the sweep.
    let state = dir.path().join("sweep_state.json");
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&state).unwrap()).unwrap();
    v["spec"]["seed"] = serde_json::json!(2);
    std::fs::write(&state, serde_json::to_string(&v).unwrap()).unwrap();
    let mut be = Bowl::new(space3(), vec![0.5; 3]);
    let err = resume_sweep(&mut be, None, dir.path()).unwrap_err();
    match err {
        TunerError::Journal { line, msg, .. } => {
            assert_eq!(line, 2, "the base batch still matches; the first search batch does not");
            assert!(msg.contains("does not match"), "{msg}");
        }
        e => panic!("{e}"),
    }
    // No state file: the error names it.
    let empty = tempfile::tempdir().unwrap();
    let e = resume_sweep(&mut be, None, empty.path()).unwrap_err().to_string();
    assert!(e.contains("sweep_state.json"), "{e}");
}

#[test]
fn a_reference_that_fails_during_the_recheck_is_resumed_without_rerunning_the_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let center = vec![0.6, 0.2, 0.4];
    let mut sp = spec(space3(), StrategySpec::Sobol { candidates: 48 });
    sp.recheck.top_k = 3;
    let mut be = Bowl::new(space3(), center.clone());
    let mut reference = Bowl::new(space3(), center.clone());
    reference.fail_at = Some(0);
    let err = run_sweep_checked(&mut be, Some(&mut reference), &sp, dir.path()).unwrap_err();
    assert!(err.to_string().contains("bowl (synthetic, gain 1)"), "{err}");
    assert!(!dir.path().join("best.toml").exists());
    let mut be2 = Bowl::new(space3(), center.clone());
    let mut reference2 = Bowl::new(space3(), center.clone());
    let rep = resume_sweep(&mut be2, Some(&mut reference2), dir.path()).unwrap();
    assert_eq!(be2.evaluated, 0);
    assert_eq!(reference2.evaluated, 3);
    assert_eq!(rep.recheck.len(), 3);
    assert!(rep.recheck.iter().all(|r| r.rel_diff == 0.0));
    assert!(dir.path().join("best.toml").exists());
}

/// A backend that scores the smoothed solution (here: the bowl, declared smoothed).
struct SmoothedBowl(Bowl);

impl egi_tuner::Backend for SmoothedBowl {
    fn describe(&self) -> String {
        "smoothed bowl".into()
    }
    fn drive_count(&self) -> usize {
        self.0.drive_count()
    }
    fn evaluate(
        &mut self,
        drive: usize,
        candidates: &[FilterParams],
        opts: &egi_tuner::EvalOptions,
    ) -> Result<Vec<egi_kernels::metrics::CandidateMetrics>, egi_tuner::BackendError> {
        self.0.evaluate(drive, candidates, opts)
    }
    fn scoring(&self) -> egi_tuner::Scoring {
        egi_tuner::Scoring::Smoothed
    }
}

/// A sweep's spec says which solution its scores are of, and the backend must score that one
/// (both ways round); the summary, the leaderboard and best.toml name it.
#[test]
fn a_sweep_scores_only_the_solution_its_spec_names_and_its_outputs_say_which() {
    use egi_tuner::Backend as _;
    let center = vec![0.3, 0.6, 0.5];
    let mut sp = spec(space3(), StrategySpec::Sobol { candidates: 16 });
    sp.sensitivity = None;
    // a forward spec on a smoothed backend, a smoothed spec on a forward one
    let dir = tempfile::tempdir().unwrap();
    let err = run_sweep(&mut SmoothedBowl(Bowl::new(space3(), center.clone())), &sp, dir.path()).unwrap_err();
    assert!(err.to_string().contains("scores the forward (real-time) solution"), "{err}");
    sp.scoring = egi_tuner::Scoring::Smoothed;
    let dir = tempfile::tempdir().unwrap();
    let mut fw = Bowl::new(space3(), center.clone());
    assert_eq!(fw.scoring(), egi_tuner::Scoring::Forward);
    let err = run_sweep(&mut fw, &sp, dir.path()).unwrap_err();
    assert!(err.to_string().contains("scores the smoothed solution"), "{err}");
    // the smoothed one runs and says so
    let dir = tempfile::tempdir().unwrap();
    let rep = run_sweep(&mut SmoothedBowl(Bowl::new(space3(), center)), &sp, dir.path()).unwrap();
    assert!(rep.summary().contains("score (train, smoothed): best"), "{}", rep.summary());
    let lb = Leaderboard::read_json(&dir.path().join("leaderboard.json")).unwrap();
    assert_eq!(lb.scored_on, egi_tuner::Scoring::Smoothed);
    let csv = std::fs::read_to_string(dir.path().join("leaderboard.csv")).unwrap();
    assert!(csv.lines().next().unwrap().contains(",smoothed_score,"));
    assert_eq!(Leaderboard::read_csv(&dir.path().join("leaderboard.csv")).unwrap().len(), lb.entries.len());
    let best = FilterConfigFile::from_path(&dir.path().join("best.toml")).unwrap();
    assert_eq!(best.provenance.unwrap().scored_on, egi_tuner::Scoring::Smoothed);
    // and it resumes only on a smoothed backend
    let err = resume_sweep(&mut Bowl::new(space3(), vec![0.3, 0.6, 0.5]), None, dir.path()).unwrap_err();
    assert!(err.to_string().contains("smoothed"), "{err}");
}
