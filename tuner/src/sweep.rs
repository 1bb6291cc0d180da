//! The sweep: base config, strategy search, τ refinement, validation, sensitivity and the
//! re-check on a reference backend, with every finished batch journalled so that a killed
//! sweep resumes exactly where it stopped.
//!
//! Files in the output directory:
//! - `sweep_state.json`: the spec, progress counters and the strategy's state (rewritten
//!   atomically after each batch);
//! - `journal.jsonl`: one JSON line per finished backend batch (candidates and per-drive
//!   scores), appended and synced before the next batch starts;
//! - the results: `leaderboard.csv`, `leaderboard.json`, `best.toml`, `sensitivity.csv`,
//!   `recheck.csv` (when a reference backend is given).
//!
//! Resume rebuilds the pipeline from the spec and *replays* the journal: every batch the
//! pipeline asks for is taken from the journal (and checked to be the same candidates) until
//! the journal is exhausted, then the backend takes over. All strategies are deterministic
//! for a given seed, so the resumed sweep is the uninterrupted one.

use std::collections::{BTreeMap, VecDeque};
use std::fs::{File, OpenOptions};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use egi_config::{DriveProvenance, FilterConfigFile, Provenance};
use egi_kernels::FilterParams;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::{Deserialize, Serialize};

use crate::backend::{Backend, BackendError, EvalOptions, Scoring};
use crate::error::{RecheckMismatch, TunerError};
use crate::objective::{combine_holdout, combine_se, DriveScore, Objective};
use crate::output::{
    write_recheck, write_sensitivity, Leaderboard, LeaderboardEntry, Phase, RecheckRow, SensitivityRow,
};
use crate::select::{self, PickRule, Scored, TopTwo};
use crate::space::{ParamId, Range, SearchSpace};
use crate::strategy::{self, StrategySpec};

pub const JOURNAL_FILE: &str = "journal.jsonl";
pub const STATE_FILE: &str = "sweep_state.json";
/// 2: the `outage` objective scores each window's maximum drift (1: its end drift, now
/// `outage-end`), at several phases (`SweepSpec::outage_phases`).
const STATE_VERSION: u32 = 2;
/// Most outage phases a sweep runs (each is one more run per candidate and drive).
pub const MAX_OUTAGE_PHASES: usize = 64;
/// A last sensitivity round that improves the score by less than this (relative) is a flat
/// direction, reported as a note; more is a warning that the search has not converged.
pub const SENSITIVITY_FLAT_REL: f64 = 1e-4;
/// Phases whose candidates can be the result.
const SELECTABLE: &[Phase] = &[Phase::Base, Phase::Search, Phase::Tau, Phase::Sensitivity];

/// A drive the backend holds, for provenance (index = the backend's drive index).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DriveInfo {
    pub name: String,
    pub file: Option<String>,
    /// SHA-256 of the drive file(s), hex, as the caller computed it.
    pub sha256: Option<String>,
}

/// 1-D refinement of the IMU time offset around the best candidate, other parameters fixed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TauRefine {
    /// Step per level, ms, coarse to fine.
    pub steps_ms: Vec<f64>,
    /// Candidates per side per level.
    pub half_width: usize,
}

impl Default for TauRefine {
    fn default() -> Self {
        TauRefine { steps_ms: vec![5.0, 1.0, 0.2, 0.05], half_width: 4 }
    }
}

/// Score against each free parameter around the optimum.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensitivitySpec {
    /// Step in normalised units.
    pub step: f64,
    /// Steps per side.
    pub steps: usize,
    /// When a probe beats the optimum, the optimum moves there and the probes are redone, at
    /// most this many rounds in all (1 = probe once, never move).
    #[serde(default = "default_rounds")]
    pub max_rounds: usize,
}

fn default_rounds() -> usize {
    3
}

impl Default for SensitivitySpec {
    fn default() -> Self {
        SensitivitySpec { step: 0.05, steps: 2, max_rounds: default_rounds() }
    }
}

/// Top-k re-run on the reference backend.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecheckSpec {
    pub top_k: usize,
    /// Largest accepted |batch − reference| / |reference|.
    pub budget_rel: f64,
}

impl Default for RecheckSpec {
    fn default() -> Self {
        RecheckSpec { top_k: 5, budget_rel: 0.01 }
    }
}

/// Everything a sweep needs besides the backends and the output directory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepSpec {
    pub space: SearchSpace,
    /// Starting point: defaults for every parameter the space does not list.
    pub base: FilterParams,
    pub strategy: StrategySpec,
    pub objective: Objective,
    pub seed: u64,
    /// Candidates per backend call.
    pub batch_size: usize,
    /// Backend drive indices the score is computed on (mean over drives).
    pub train_drives: Vec<usize>,
    /// Backend drive indices the best (and the base) are validated on.
    pub validation_drives: Vec<usize>,
    /// Provenance of the backend's drives (may be empty).
    pub drives: Vec<DriveInfo>,
    pub eval: EvalOptions,
    pub tau_refine: Option<TauRefine>,
    pub sensitivity: Option<SensitivitySpec>,
    pub recheck: RecheckSpec,
    /// Show a progress bar (only ever on a terminal).
    pub progress: bool,
    /// Software name and version for provenance (the caller may add its own).
    pub software: String,
    /// The search phase's points, given instead of the strategy's (values of every parameter
    /// of the space, in its order), evaluated in chunks of `batch_size`: the merge of CMA-ES
    /// islands (`shard::merge_shards`) replays the islands' points through it. None = the
    /// strategy proposes them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub given_search: Option<Vec<Vec<f64>>>,
    /// Which solution the scores describe; the backends must score it (checked when the sweep
    /// starts or resumes, so that a smoothed sweep never continues with forward scores).
    #[serde(default, skip_serializing_if = "Scoring::is_forward")]
    pub scoring: Scoring,
    /// Outage objectives: at how many phases the outage plan `eval.outage` is run (phase `j`
    /// of `K`: its windows `j·period/K` later; each phase is one more run per candidate and
    /// drive). Even phases are fitted (the score), odd ones held out (the held-out score), and
    /// the result is picked by [`select::pick`] under `pick_rule`. 0 = enough phases that
    /// every instant after the plan's start lies in some window (⌈period / length⌉); 1 = the
    /// plan alone, no held-out score.
    #[serde(default)]
    pub outage_phases: usize,
    /// With held-out phases: how the result is chosen within the fitting score's noise
    /// ([`select::pick`]); also the centre of the τ refinement and of the sensitivity probes.
    /// A state file without it was started under [`PickRule::legacy`] and resumes so.
    #[serde(default = "PickRule::legacy")]
    pub pick_rule: PickRule,
    /// Train drives held out whole: scored for every candidate, their scores make the held-out
    /// score and none of the fitting one (the other train drives', each scored whole too: no
    /// held-out phases or time blocks within drives). Empty = the held-out phases or time
    /// blocks within each drive.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub holdout_drives: Vec<usize>,
}

impl SweepSpec {
    /// A spec with defaults: rmse2d, seed 1, batch 256, train on drive 0, τ refinement and
    /// sensitivity on, re-check top 5 at 1 %.
    pub fn new(space: SearchSpace, base: FilterParams, strategy: StrategySpec) -> Self {
        SweepSpec {
            space,
            base,
            strategy,
            objective: Objective::default(),
            seed: 1,
            batch_size: 256,
            train_drives: vec![0],
            validation_drives: Vec::new(),
            drives: Vec::new(),
            eval: EvalOptions::default(),
            tau_refine: Some(TauRefine::default()),
            sensitivity: Some(SensitivitySpec::default()),
            recheck: RecheckSpec::default(),
            progress: true,
            software: format!("egi-tuner {}", env!("CARGO_PKG_VERSION")),
            given_search: None,
            scoring: Scoring::Forward,
            outage_phases: 0,
            pick_rule: PickRule::default(),
            holdout_drives: Vec::new(),
        }
    }

    /// How many phases the outage plan runs at (1 without an outage objective).
    pub fn phase_count(&self) -> usize {
        match (&self.eval.outage, self.objective.needs_outage()) {
            (Some(plan), true) if self.outage_phases == 0 => plan.phases_to_cover(),
            (Some(_), true) => self.outage_phases,
            _ => 1,
        }
    }

    /// Whether candidates have a held-out score (outage phases ≥ 2, or time blocks of a truth
    /// objective).
    pub fn has_holdout(&self) -> bool {
        !self.holdout_drives.is_empty() || self.phase_count() >= 2 || self.time_blocks_on()
    }

    /// Whether the truth errors are split into time blocks (`eval.time_blocks` ≥ 2 with an
    /// objective whose every term compares with truth).
    pub fn time_blocks_on(&self) -> bool {
        self.eval.time_blocks >= 2 && self.objective.all_truth() && self.holdout_drives.is_empty()
    }

    /// The evaluation options of each phase, in phase order.
    pub fn phase_options(&self) -> Vec<EvalOptions> {
        let k = self.phase_count();
        match (&self.eval.outage, k) {
            (Some(plan), k) if k >= 2 => {
                // (the other options, should there be any, as given)
                (0..k)
                    .map(|j| {
                        let mut o = self.eval.clone();
                        o.outage = Some(plan.phase(j, k));
                        o
                    })
                    .collect()
            }
            _ => vec![self.eval.clone()],
        }
    }

    /// Checks the spec against a backend holding `drive_count` drives.
    pub fn validate(&self, drive_count: usize) -> Result<(), TunerError> {
        let e = |m: String| TunerError::Spec(m);
        self.strategy.validate(&self.space).map_err(|m| e(format!("strategy: {m}")))?;
        self.objective.validate().map_err(|m| e(format!("objective: {m}")))?;
        if self.batch_size == 0 {
            return Err(e("batch_size must be ≥ 1".into()));
        }
        if self.train_drives.is_empty() {
            return Err(e("train_drives is empty".into()));
        }
        for (what, list) in [("train_drives", &self.train_drives), ("validation_drives", &self.validation_drives)] {
            for &d in list.iter() {
                if d >= drive_count {
                    return Err(e(format!("{what}: drive {d} out of range (the backend holds {drive_count})")));
                }
            }
            let mut s = list.clone();
            s.sort();
            s.dedup();
            if s.len() != list.len() {
                return Err(e(format!("{what} lists a drive twice")));
            }
        }
        if let Some(d) = self.holdout_drives.iter().find(|d| !self.train_drives.contains(d)) {
            return Err(e(format!("holdout_drives: drive {d} is not a train drive")));
        }
        if !self.holdout_drives.is_empty() && self.holdout_drives.len() >= self.train_drives.len() {
            return Err(e(format!(
                "holdout_drives holds out {} of the {} train drives: at least one must be fitted (egi tune --holdout-drives)",
                self.holdout_drives.len(),
                self.train_drives.len()
            )));
        }
        if let Some(d) = self.validation_drives.iter().find(|d| self.train_drives.contains(d)) {
            return Err(e(format!("drive {d} is both a train and a validation drive")));
        }
        if !self.drives.is_empty() && self.drives.len() != drive_count {
            return Err(e(format!("drives lists {} drives, the backend holds {drive_count}", self.drives.len())));
        }
        if let Some(o) = &self.eval.outage {
            o.validate().map_err(|m| e(format!("eval.{m}")))?;
        }
        if self.eval.time_blocks == 1 {
            return Err(e("eval.time_blocks = 1 splits nothing: give 0 (no held-out score) or at least 2 (egi tune --time-blocks)".into()));
        }
        if self.eval.time_blocks >= 2 && !self.objective.all_truth() {
            return Err(e(format!(
                "time blocks (eval.time_blocks = {}) split the truth errors; objective `{}` has a term without truth (an outage objective holds out phases: --outage-phases); give --time-blocks 0",
                self.eval.time_blocks, self.objective
            )));
        }
        if self.objective.needs_outage() && self.eval.outage.is_none() {
            return Err(e("objective `outage` needs eval.outage (an outage plan)".into()));
        }
        if self.phase_count() > MAX_OUTAGE_PHASES {
            return Err(e(format!(
                "{} outage phases (outage_phases {}; 0 = ⌈period / length⌉) are more than {MAX_OUTAGE_PHASES}: lengthen the windows (egi tune --outage-length-s) or give fewer phases (--outage-phases)",
                self.phase_count(),
                self.outage_phases
            )));
        }
        if let Some(t) = &self.tau_refine {
            if t.half_width == 0 || t.steps_ms.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
                return Err(e("tau_refine: steps_ms must be > 0 and half_width ≥ 1".into()));
            }
        }
        if let Some(s) = &self.sensitivity {
            if !(s.step > 0.0 && s.step <= 0.5) || s.steps == 0 || s.max_rounds == 0 {
                return Err(e("sensitivity: step must be in (0, 0.5], steps and max_rounds ≥ 1".into()));
            }
        }
        if !(self.recheck.budget_rel.is_finite() && self.recheck.budget_rel >= 0.0) {
            return Err(e("recheck.budget_rel must be ≥ 0".into()));
        }
        if let Some(p) = self.given_search.as_ref().and_then(|g| g.iter().find(|p| p.len() != self.space.len())) {
            return Err(e(format!("given_search: a point of {} values (the space has {})", p.len(), self.space.len())));
        }
        Ok(())
    }
}

/// The best candidate of a sweep.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BestCandidate {
    pub id: u64,
    pub phase: Phase,
    /// (parameter name with unit, value).
    pub values: Vec<(String, f64)>,
    pub params: FilterParams,
    pub score: f64,
    pub validation_score: Option<f64>,
    /// Standard error of `score` (outage objectives: from the spread over windows).
    pub score_se: Option<f64>,
    /// The score on the held-out outage phases (`score` is on the fitting ones).
    pub holdout_score: Option<f64>,
}

/// What a finished sweep returns (also summarised in the files).
#[derive(Clone, Debug, Serialize)]
pub struct SweepReport {
    pub best: BestCandidate,
    /// The base config's values of the space's parameters, same order as `best.values`.
    pub base_values: Vec<(String, f64)>,
    pub base_score: f64,
    pub base_validation_score: Option<f64>,
    pub base_holdout_score: Option<f64>,
    /// Outage objectives: the windows each phase scored on each train drive (the base
    /// config's run), `[drive][phase]`; even phases fit, odd ones are held out. Truth
    /// objectives split into time blocks: `[drive][fitted blocks, held-out blocks]`.
    pub outage_windows: Vec<Vec<u64>>,
    /// Truth objectives: the time blocks each drive's truth span was cut into (0 = none).
    pub time_blocks: u32,
    /// The train drives held out whole (`SweepSpec::holdout_drives`).
    pub holdout_drives: Vec<usize>,
    /// How the best was picked (`PickRule::describe` with held-out phases, else the lowest
    /// score).
    pub selection: String,
    /// The first two candidates by score and whether they differ beyond noise.
    pub top_two: Option<TopTwo>,
    /// The recovered IMU time offset, ms (when τ is searched).
    pub tau_ms: Option<f64>,
    pub objective: String,
    /// Which solution the scores are of.
    pub scored_on: Scoring,
    pub strategy: String,
    /// Distinct candidates in the leaderboard.
    pub candidates: u64,
    /// Candidate evaluations done by this call, and taken from the journal.
    pub evaluated_now: u64,
    pub replayed: u64,
    pub backend: String,
    pub reference_backend: Option<String>,
    pub recheck: Vec<RecheckRow>,
    pub sensitivity: Vec<SensitivityRow>,
    pub elapsed_s: f64,
    /// Candidate-drive evaluations per second of backend time in this call.
    pub candidates_per_s: f64,
    pub warnings: Vec<String>,
    /// Findings that are no warning, e.g. a flat direction the sensitivity probes still
    /// move along by less than [`SENSITIVITY_FLAT_REL`] of the score.
    pub notes: Vec<String>,
    pub out_dir: PathBuf,
}

/// Run a sweep into `out_dir` (created if needed; must not hold a sweep already).
pub fn run_sweep(backend: &mut dyn Backend, spec: &SweepSpec, out_dir: &Path) -> Result<SweepReport, TunerError> {
    run_sweep_checked(backend, None, spec, out_dir)
}

/// Run a sweep, re-checking the top candidates on `reference` (the CPU reference backend).
pub fn run_sweep_checked(
    backend: &mut dyn Backend,
    reference: Option<&mut dyn Backend>,
    spec: &SweepSpec,
    out_dir: &Path,
) -> Result<SweepReport, TunerError> {
    spec.validate(backend.drive_count())?;
    if let Some(r) = &reference {
        check_reference(spec, &**r)?;
    }
    std::fs::create_dir_all(out_dir).map_err(|e| TunerError::io(out_dir, e))?;
    let jpath = out_dir.join(JOURNAL_FILE);
    if std::fs::metadata(&jpath).is_ok_and(|m| m.len() > 0) {
        return Err(TunerError::Spec(format!(
            "{} already holds a sweep; resume it or choose another directory",
            out_dir.display()
        )));
    }
    let mut engine = Engine::open(backend, reference, spec.clone(), out_dir, VecDeque::new())?;
    engine.write_state(false)?;
    engine.run()
}

/// Continue a killed (or finished) sweep in `out_dir`: the spec comes from its state file,
/// finished batches from its journal; only what is missing is evaluated.
/// The spec a sweep directory was started with (from its state file).
pub fn read_sweep_spec(out_dir: &Path) -> Result<SweepSpec, TunerError> {
    let spath = out_dir.join(STATE_FILE);
    let text = std::fs::read_to_string(&spath).map_err(|e| TunerError::io(&spath, e))?;
    let state: StateFile = serde_json::from_str(&text).map_err(|e| TunerError::Journal {
        path: spath.clone(),
        line: e.line(),
        msg: e.to_string(),
    })?;
    Ok(state.spec)
}

pub fn resume_sweep(
    backend: &mut dyn Backend,
    reference: Option<&mut dyn Backend>,
    out_dir: &Path,
) -> Result<SweepReport, TunerError> {
    let spath = out_dir.join(STATE_FILE);
    let text = std::fs::read_to_string(&spath).map_err(|e| TunerError::io(&spath, e))?;
    let state: StateFile = serde_json::from_str(&text).map_err(|e| TunerError::Journal {
        path: spath.clone(),
        line: e.line(),
        msg: e.to_string(),
    })?;
    if state.version != STATE_VERSION {
        return Err(TunerError::Journal {
            path: spath,
            line: 1,
            msg: format!(
                "state version {} (this software writes {STATE_VERSION}; since version 2 the outage objective scores each window's maximum drift at several phases, so a journal of another version cannot be continued: start the sweep again in a new directory)",
                state.version
            ),
        });
    }
    let spec = state.spec;
    spec.validate(backend.drive_count())?;
    if let Some(r) = &reference {
        check_reference(&spec, &**r)?;
    }
    let replay = read_journal(&out_dir.join(JOURNAL_FILE))?;
    tracing::info!("resuming {}: {} finished batches in the journal", out_dir.display(), replay.len());
    let mut engine = Engine::open(backend, reference, spec, out_dir, replay)?;
    engine.run()
}

/// The coordinates the parsimony rule measures the distance from the base in: the space's
/// normalised coordinates ([`SearchSpace::encode`]) of every free parameter but the IMU time
/// offset τ. τ is a delay to be estimated (its own refinement stage fits it around the pick),
/// not a part of the noise model with a simpler value: measured with it, the sensitivity rounds
/// walked τ back towards the base's 0 ms on the walk and lost the delay the data ask for
/// (BENCHMARKS.md, "Issue 24").
pub fn parsimony_coords(space: &SearchSpace, values: &[f64]) -> Vec<f64> {
    let free = space.params().iter().filter(|p| p.is_free());
    free.zip(space.encode(values)).filter(|(p, _)| p.id != ParamId::ImuTimeOffsetMs).map(|(_, u)| u).collect()
}

fn check_reference(spec: &SweepSpec, r: &dyn Backend) -> Result<(), TunerError> {
    if let Some(&d) = spec.train_drives.iter().find(|&&d| d >= r.drive_count()) {
        return Err(TunerError::Spec(format!(
            "the reference backend holds {} drives; train drive {d} is not among them",
            r.drive_count()
        )));
    }
    Ok(())
}

/// The backend must score the solution the sweep's spec says its scores are of.
pub(crate) fn check_scoring(spec: &SweepSpec, b: &dyn Backend) -> Result<(), TunerError> {
    if b.scoring() != spec.scoring {
        return Err(TunerError::Spec(format!(
            "the sweep scores the {} solution, backend {} scores the {} one",
            spec.scoring.describe(),
            b.describe(),
            b.scoring().describe()
        )));
    }
    Ok(())
}

#[derive(Serialize, Deserialize)]
pub(crate) struct StateFile {
    pub(crate) version: u32,
    pub(crate) spec: SweepSpec,
    pub(crate) finished: bool,
    pub(crate) batches_done: u64,
    pub(crate) candidates_done: u64,
    pub(crate) phase: Phase,
    /// The strategy's state after the last search batch (informational: resume replays).
    pub(crate) strategy_state: serde_json::Value,
    pub(crate) backend: String,
}

pub(crate) const STATE_FILE_VERSION: u32 = STATE_VERSION;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct JournalCandidate {
    pub(crate) id: u64,
    pub(crate) base: bool,
    pub(crate) values: Vec<f64>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub(crate) struct BatchRecord {
    pub(crate) batch: u64,
    pub(crate) phase: Phase,
    pub(crate) reference: bool,
    pub(crate) drives: Vec<usize>,
    pub(crate) candidates: Vec<JournalCandidate>,
    /// [candidate][drive], same orders as `candidates` and `drives`.
    pub(crate) results: Vec<Vec<DriveScore>>,
}

/// Read the journal; a last line cut short by a kill is dropped (and truncated away).
pub(crate) fn read_journal(path: &Path) -> Result<VecDeque<(usize, BatchRecord)>, TunerError> {
    read_journal_with(path, true)
}

/// Read a journal; a last line cut short is dropped, and truncated away when `truncate` (the
/// merge reads other processes' journals and leaves them as they are).
pub(crate) fn read_journal_with(path: &Path, truncate: bool) -> Result<VecDeque<(usize, BatchRecord)>, TunerError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(VecDeque::new()),
        Err(e) => return Err(TunerError::io(path, e)),
    };
    let mut out = VecDeque::new();
    let mut good_len = 0usize;
    let mut offset = 0usize;
    let lines: Vec<&str> = text.split_inclusive('\n').collect();
    for (i, line) in lines.iter().enumerate() {
        offset += line.len();
        let complete = line.ends_with('\n');
        match serde_json::from_str::<BatchRecord>(line.trim_end()) {
            Ok(r) if complete => {
                out.push_back((i + 1, r));
                good_len = offset;
            }
            Ok(_) | Err(_) if i + 1 == lines.len() && !complete => {
                tracing::warn!("{}: dropping a batch cut short at line {}", path.display(), i + 1);
            }
            Ok(_) => unreachable!(),
            Err(e) => {
                return Err(TunerError::Journal { path: path.into(), line: i + 1, msg: e.to_string() });
            }
        }
    }
    if truncate && good_len < text.len() {
        let f = OpenOptions::new().write(true).open(path).map_err(|e| TunerError::io(path, e))?;
        f.set_len(good_len as u64).map_err(|e| TunerError::io(path, e))?;
    }
    Ok(out)
}

/// A distinct candidate and its scores.
#[derive(Clone, Debug)]
struct Row {
    id: u64,
    phase: Phase,
    base: bool,
    values: Vec<f64>,
    score: f64,
    reason: Option<String>,
    diverged: bool,
    per_drive: Vec<DriveScore>,
    validation: Option<(f64, Option<String>)>,
    /// Standard error of `score`, and the held-out phases' score (outage objectives).
    score_se: Option<f64>,
    holdout: Option<f64>,
}

struct Engine<'a, 'b> {
    spec: SweepSpec,
    primary: &'a mut dyn Backend,
    reference: Option<&'b mut dyn Backend>,
    dir: PathBuf,
    journal: File,
    replay: VecDeque<(usize, BatchRecord)>,
    next_batch: u64,
    next_id: u64,
    rows: BTreeMap<u64, Row>,
    pb: ProgressBar,
    evaluated_now: u64,
    replayed: u64,
    backend_s: f64,
    started: Instant,
    phase: Phase,
    strategy_state: serde_json::Value,
    warnings: Vec<String>,
    notes: Vec<String>,
    primary_name: String,
    reference_name: Option<String>,
}

impl<'a, 'b> Engine<'a, 'b> {
    fn open(
        primary: &'a mut dyn Backend,
        reference: Option<&'b mut dyn Backend>,
        spec: SweepSpec,
        dir: &Path,
        replay: VecDeque<(usize, BatchRecord)>,
    ) -> Result<Self, TunerError> {
        check_scoring(&spec, &*primary)?;
        if let Some(r) = &reference {
            check_scoring(&spec, &**r)?;
        }
        let jpath = dir.join(JOURNAL_FILE);
        let journal =
            OpenOptions::new().create(true).append(true).open(&jpath).map_err(|e| TunerError::io(&jpath, e))?;
        let pb = if spec.progress && std::io::stderr().is_terminal() {
            let pb = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
            if let Ok(style) = ProgressStyle::with_template(
                "{spinner} {msg:12} [{bar:30}] {pos}/{len} candidates  {per_sec}  ETA {eta}",
            ) {
                pb.set_style(style.progress_chars("=> "));
            }
            pb
        } else {
            ProgressBar::hidden()
        };
        // warnings go into the report (its summary prints them once); the log gets them at
        // debug level only, so that a caller printing the summary shows each line once
        let mut warnings = spec.space.warnings(&spec.base);
        warnings.extend(learned_noise_warning(&spec.space, &spec.base, &spec.objective));
        for w in &warnings {
            tracing::debug!("{w}");
        }
        let primary_name = primary.describe();
        let reference_name = reference.as_ref().map(|r| r.describe());
        Ok(Engine {
            spec,
            primary,
            reference,
            dir: dir.to_path_buf(),
            journal,
            replay,
            next_batch: 0,
            next_id: 0,
            rows: BTreeMap::new(),
            pb,
            evaluated_now: 0,
            replayed: 0,
            backend_s: 0.0,
            started: Instant::now(),
            phase: Phase::Base,
            strategy_state: serde_json::Value::Null,
            warnings,
            notes: Vec::new(),
            primary_name,
            reference_name,
        })
    }

    fn write_state(&self, finished: bool) -> Result<(), TunerError> {
        let st = StateFile {
            version: STATE_VERSION,
            spec: self.spec.clone(),
            finished,
            batches_done: self.next_batch,
            candidates_done: self.rows.len() as u64,
            phase: self.phase,
            strategy_state: self.strategy_state.clone(),
            backend: self.primary_name.clone(),
        };
        let path = self.dir.join(STATE_FILE);
        let tmp = self.dir.join(format!("{STATE_FILE}.tmp"));
        let text = serde_json::to_string_pretty(&st).map_err(|e| TunerError::Encode {
            path: path.clone(),
            what: "sweep state".into(),
            msg: e.to_string(),
        })?;
        std::fs::write(&tmp, text).map_err(|e| TunerError::io(&tmp, e))?;
        std::fs::rename(&tmp, &path).map_err(|e| TunerError::io(&path, e))
    }

    fn params_of(&self, c: &JournalCandidate) -> FilterParams {
        if c.base {
            self.spec.base
        } else {
            self.spec.space.apply(&self.spec.base, &c.values)
        }
    }

    fn new_candidate(&mut self, values: Vec<f64>) -> JournalCandidate {
        let id = self.next_id;
        self.next_id += 1;
        JournalCandidate { id, base: false, values }
    }

    /// Evaluate candidates on `drives` (chunked into backend batches, each one journalled).
    fn evaluate(
        &mut self,
        phase: Phase,
        reference: bool,
        drives: &[usize],
        cands: &[JournalCandidate],
    ) -> Result<Vec<Vec<DriveScore>>, TunerError> {
        self.phase = phase;
        self.pb.set_message(phase.name());
        let mut all = Vec::with_capacity(cands.len());
        for chunk in cands.chunks(self.spec.batch_size) {
            let batch = self.next_batch;
            let results = if let Some((line, rec)) = self.replay.pop_front() {
                let same = rec.batch == batch
                    && rec.phase == phase
                    && rec.reference == reference
                    && rec.drives == drives
                    && rec.candidates == chunk
                    && rec.results.len() == chunk.len()
                    && rec.results.iter().all(|r| r.len() == drives.len());
                if !same {
                    return Err(TunerError::Journal {
                        path: self.dir.join(JOURNAL_FILE),
                        line,
                        msg: format!(
                            "batch {} ({}) does not match what the sweep asks for now (batch {batch}, {}); \
                             the journal was written by a different spec or software version",
                            rec.batch,
                            rec.phase.name(),
                            phase.name()
                        ),
                    });
                }
                self.replayed += chunk.len() as u64;
                rec.results
            } else {
                let results = self.run_backend(reference, drives, chunk, batch)?;
                let rec = BatchRecord {
                    batch,
                    phase,
                    reference,
                    drives: drives.to_vec(),
                    candidates: chunk.to_vec(),
                    results,
                };
                self.append(&rec)?;
                self.evaluated_now += chunk.len() as u64;
                rec.results
            };
            self.next_batch += 1;
            if !reference && matches!(phase, Phase::Base | Phase::Search | Phase::Tau | Phase::Sensitivity) {
                for (c, r) in chunk.iter().zip(&results) {
                    let (score, reason) = Objective::combine(r, drives);
                    let diverged = r.iter().any(|d| d.diverged);
                    self.rows.insert(
                        c.id,
                        Row {
                            id: c.id,
                            phase,
                            base: c.base,
                            values: c.values.clone(),
                            score,
                            reason,
                            diverged,
                            per_drive: r.clone(),
                            validation: None,
                            score_se: combine_se(r, false),
                            holdout: combine_holdout(r),
                        },
                    );
                }
            }
            self.write_state(false)?;
            self.pb.inc(chunk.len() as u64);
            all.extend(results);
        }
        Ok(all)
    }

    fn run_backend(
        &mut self,
        reference: bool,
        drives: &[usize],
        chunk: &[JournalCandidate],
        batch: u64,
    ) -> Result<Vec<Vec<DriveScore>>, TunerError> {
        let params: Vec<FilterParams> = chunk.iter().map(|c| self.params_of(c)).collect();
        let t0 = Instant::now();
        let be: &mut dyn Backend = if reference {
            match self.reference.as_deref_mut() {
                Some(r) => r,
                None => return Err(TunerError::Spec("no reference backend".into())),
            }
        } else {
            &mut *self.primary
        };
        let out = score_on_drives(be, &self.spec, drives, &params, batch)?;
        if !reference {
            self.backend_s += t0.elapsed().as_secs_f64();
        }
        Ok(out)
    }

    fn append(&mut self, rec: &BatchRecord) -> Result<(), TunerError> {
        let path = self.dir.join(JOURNAL_FILE);
        let mut line = serde_json::to_string(rec).map_err(|e| TunerError::Encode {
            path: path.clone(),
            what: format!("batch {}", rec.batch),
            msg: e.to_string(),
        })?;
        line.push('\n');
        self.journal.write_all(line.as_bytes()).map_err(|e| TunerError::io(&path, e))?;
        self.journal.flush().map_err(|e| TunerError::io(&path, e))?;
        self.journal.sync_data().map_err(|e| TunerError::io(&path, e))
    }

    /// The pick among rows of the given phases: [`select::pick`] under the spec's
    /// `pick_rule` (with held-out outage phases: within the noise of the lowest score, the
    /// candidate closest to the base config or the best held-out score); else the lowest
    /// finite score, ties: lowest id.
    fn best_of(&self, phases: &[Phase]) -> Option<&Row> {
        let rows: Vec<&Row> = self.rows.values().filter(|r| phases.contains(&r.phase) && r.score.is_finite()).collect();
        let holdout = self.spec.has_holdout();
        let space = &self.spec.space;
        let origin = parsimony_coords(space, &space.read(&self.spec.base));
        let scored: Vec<Scored> = rows
            .iter()
            .map(|r| Scored {
                id: r.id,
                fit: r.score,
                fit_se: if holdout { r.score_se } else { None },
                holdout: if holdout { r.holdout } else { None },
                holdout_se: if holdout { crate::objective::combine_se(&r.per_drive, true) } else { None },
                base_dist: holdout.then(|| select::normalised_distance(&parsimony_coords(space, &r.values), &origin)),
            })
            .collect();
        select::pick(&scored, self.spec.pick_rule).map(|i| rows[i])
    }

    /// Outage objectives: refuse to judge candidates by fewer than [`select::MIN_WINDOWS`]
    /// windows in the fitting (or the held-out) phases of the train drives, as the base
    /// config's run (or, when it diverged, the candidate with the most windows so far) scored
    /// them.
    fn check_windows(&self) -> Result<(), TunerError> {
        if !self.spec.holdout_drives.is_empty() {
            return self.check_drive_windows();
        }
        if self.spec.time_blocks_on() {
            return self.check_blocks();
        }
        if !self.spec.objective.needs_outage() {
            return Ok(());
        }
        let k = self.spec.phase_count();
        let split = |r: &Row| -> (u64, u64, Vec<Vec<u64>>) {
            let w: Vec<Vec<u64>> = r.per_drive.iter().map(|d| d.windows.clone()).collect();
            let fit = w.iter().flat_map(|p| p.iter().step_by(2)).sum();
            let held = w.iter().flat_map(|p| p.iter().skip(1).step_by(2)).sum();
            (fit, held, w)
        };
        let Some(r) = self.rows.values().filter(|r| r.score.is_finite()).max_by_key(|r| {
            let (f, h, _) = split(r);
            (f + h, std::cmp::Reverse(r.id))
        }) else {
            return Ok(());
        };
        let (fit, held, per) = split(r);
        let few_fit = fit < select::MIN_WINDOWS;
        let few_held = k >= 2 && held < select::MIN_WINDOWS;
        if !(few_fit || few_held) {
            return Ok(());
        }
        let plan = self.spec.eval.outage.expect("an outage objective has a plan");
        let per_txt: Vec<String> = per.iter().enumerate().map(|(d, w)| format!("drive {d}: {w:?}")).collect();
        Err(TunerError::Objective {
            objective: self.spec.objective.to_string(),
            msg: format!(
                "too few outage windows to judge candidates by: {} (the fewest is {}); windows per phase {} ({} s without GNSS every {} s from {} s, {k} phase{}; even phases fit, odd ones are held out). \
                 Score more windows: shorter windows or a shorter period (egi tune --outage-length-s, --outage-period-s), an earlier start (--outage-start-s), \
                 a longer drive or more train drives; or more phases (--outage-phases)",
                match (few_fit, few_held) {
                    (true, true) => format!("{fit} fitting and {held} held-out windows"),
                    (true, false) => format!("{fit} fitting windows"),
                    _ => format!("{held} held-out windows"),
                },
                select::MIN_WINDOWS,
                per_txt.join(", "),
                plan.length_s,
                plan.period_s,
                plan.start_after_s,
                if k == 1 { "" } else { "s" }
            ),
        })
    }

    /// The scored row whose smaller side (fitted, held out) counts the most units under
    /// `count`, with its counts, when even that side holds fewer than [`select::MIN_WINDOWS`];
    /// None when it holds enough (or nothing is scored yet).
    fn too_few(&self, count: impl Fn(&Row) -> (u64, u64)) -> Option<(&Row, u64, u64)> {
        let r = self.rows.values().filter(|r| r.score.is_finite()).max_by_key(|r| {
            let (f, h) = count(r);
            (f.min(h), std::cmp::Reverse(r.id))
        })?;
        let (fit, held) = count(r);
        (fit < select::MIN_WINDOWS || held < select::MIN_WINDOWS).then_some((r, fit, held))
    }

    /// Held-out drives with an outage objective: refuse to judge candidates by fewer than
    /// [`select::MIN_WINDOWS`] windows on the fitted or on the held-out drives.
    fn check_drive_windows(&self) -> Result<(), TunerError> {
        if !self.spec.objective.needs_outage() {
            return Ok(());
        }
        let Some((_, fit, held)) = self.too_few(|r| {
            let side = |held: bool| {
                r.per_drive.iter().filter(|d| d.held_out_drive == held).map(|d| d.windows.iter().sum::<u64>()).sum()
            };
            (side(false), side(true))
        }) else {
            return Ok(());
        };
        Err(TunerError::Objective {
            objective: self.spec.objective.to_string(),
            msg: format!(
                "too few outage windows to judge candidates by: {fit} on the fitted drives and {held} on the held-out drives {:?} (the fewest is {} of each). \
                 Score more windows (egi tune --outage-length-s, --outage-period-s, --outage-start-s), hold out other drives (--holdout-drives) or give more drives",
                self.spec.holdout_drives,
                select::MIN_WINDOWS
            ),
        })
    }

    /// Truth objectives split into time blocks: refuse to judge candidates by fewer than
    /// [`select::MIN_WINDOWS`] fitted (or held-out) blocks with truth on the train drives, as
    /// the run with the most blocks so far scored them.
    fn check_blocks(&self) -> Result<(), TunerError> {
        let Some((r, fit, held)) = self.too_few(|r| {
            let fit = r.per_drive.iter().map(|d| d.windows.first().copied().unwrap_or(0)).sum();
            let held = r.per_drive.iter().map(|d| d.windows.get(1).copied().unwrap_or(0)).sum();
            (fit, held)
        }) else {
            return Ok(());
        };
        let per: Vec<String> = r
            .per_drive
            .iter()
            .enumerate()
            .map(|(d, s)| {
                format!(
                    "drive {d}: {} fitted, {} held out",
                    s.windows.first().unwrap_or(&0),
                    s.windows.get(1).unwrap_or(&0)
                )
            })
            .collect();
        Err(TunerError::Objective {
            objective: self.spec.objective.to_string(),
            msg: format!(
                "too few time blocks with truth to judge candidates by: {fit} fitted and {held} held-out blocks (the fewest is {} of each); {} ({} blocks per drive, even ones fitted, odd ones held out). \
                 Cut the drives into more blocks (egi tune --time-blocks, at least {}), or give more train drives or truth over more of the drive",
                select::MIN_WINDOWS,
                per.join(", "),
                self.spec.eval.time_blocks,
                2 * select::MIN_WINDOWS
            ),
        })
    }

    fn check_objective_defined(&self) -> Result<(), TunerError> {
        if self.rows.values().all(|r| !r.score.is_finite() && !r.diverged) {
            let reason = self.rows.values().find_map(|r| r.reason.clone()).unwrap_or_default();
            return Err(TunerError::Objective {
                objective: self.spec.objective.to_string(),
                msg: format!(
                    "undefined for every candidate so far ({reason}){}",
                    if self.spec.objective.needs_truth() {
                        "; it needs truth: give a truth trajectory or use nll, nis or outage"
                    } else {
                        ""
                    }
                ),
            });
        }
        Ok(())
    }

    /// The sweep, phase by phase; each phase's candidates are journalled as they run.
    fn run(&mut self) -> Result<SweepReport, TunerError> {
        let spec = self.spec.clone();
        let train = spec.train_drives.clone();
        // 1. The base config.
        let base_c = self.run_base(&train)?;
        self.check_windows()?;
        // 2. The strategy.
        self.run_strategy(&train, &base_c.values)?;
        // 3. τ refinement, coarse to fine, around the best so far.
        self.refine_tau(&train)?;
        // 4. Sensitivity around the optimum.
        let sensitivity = self.run_sensitivity()?;
        let Some(best) = self.best_of(SELECTABLE).cloned() else {
            self.write_leaderboard(None)?;
            let reason = self.rows.values().find_map(|r| r.reason.clone()).unwrap_or_default();
            return Err(TunerError::Objective {
                objective: spec.objective.to_string(),
                msg: format!("no candidate has a finite score (e.g. {reason}); see leaderboard.csv"),
            });
        };

        // 5. Validation of the best and the base.
        self.validate_best(&best, &base_c)?;
        // 6. Re-check the top k on the reference backend.
        let (recheck, mismatches) = self.recheck_top(&train)?;
        // 7. Results.
        self.finish(&best, &base_c, recheck, mismatches, sensitivity)
    }

    /// Phase 1: the base config; returns its candidate.
    fn run_base(&mut self, train: &[usize]) -> Result<JournalCandidate, TunerError> {
        let spec = self.spec.clone();
        let space = &spec.space;
        let base_vals = space.read(&spec.base);
        let base_c = JournalCandidate { id: self.next_id, base: true, values: base_vals.clone() };
        self.next_id += 1;
        self.evaluate(Phase::Base, false, train, std::slice::from_ref(&base_c))?;
        Ok(base_c)
    }

    /// Phase 2: the strategy's batches, started from the base's point `base_vals`.
    fn run_strategy(&mut self, train: &[usize], base_vals: &[f64]) -> Result<(), TunerError> {
        let spec = self.spec.clone();
        let space = &spec.space;
        let tau_levels = spec.tau_refine.as_ref().map_or(0, |t| t.steps_ms.len() * 2 * t.half_width);
        let sens = spec.sensitivity.as_ref().map_or(0, |s| space.dims() * 2 * s.steps);
        if let Some(points) = &spec.given_search {
            self.pb.set_length((1 + points.len() + tau_levels + sens + 2 + spec.recheck.top_k) as u64);
            for (k, chunk) in points.chunks(spec.batch_size).enumerate() {
                let cands: Vec<JournalCandidate> = chunk.iter().map(|v| self.new_candidate(v.clone())).collect();
                self.evaluate(Phase::Search, false, train, &cands)?;
                if k == 0 {
                    self.check_objective_defined()?;
                    self.check_windows()?;
                }
            }
            return Ok(());
        }
        let start: Vec<f64> = space.encode(base_vals);
        let mut strat = strategy::build(&spec.strategy, space, &start, spec.seed);
        self.pb.set_length((1 + strat.total_hint() + tau_levels + sens + 2 + spec.recheck.top_k) as u64);
        let mut first = true;
        while let Some(points) = strat.ask(spec.batch_size) {
            let cands: Vec<JournalCandidate> = points.iter().map(|u| self.new_candidate(space.decode(u))).collect();
            let results = self.evaluate(Phase::Search, false, train, &cands)?;
            let scores: Vec<f64> = results.iter().map(|r| Objective::combine(r, train).0).collect();
            strat.tell(&points, &scores);
            self.strategy_state = strat.snapshot();
            if first {
                self.check_objective_defined()?;
                self.check_windows()?;
                first = false;
            }
        }
        Ok(())
    }

    /// Phase 3: τ levels, coarse to fine, around the best so far, then the parabola's vertex.
    fn refine_tau(&mut self, train: &[usize]) -> Result<(), TunerError> {
        let spec = self.spec.clone();
        let space = &spec.space;
        let tau_idx = space.index_of(ParamId::ImuTimeOffsetMs).filter(|&i| space.params()[i].is_free());
        if let (Some(tr), Some(ti)) = (&spec.tau_refine, tau_idx) {
            let Range::Free { min, max, .. } = space.params()[ti].range else { unreachable!() };
            let mut last_level: Vec<(f64, f64)> = Vec::new();
            let mut last_center: Option<Row> = None;
            let mut last_step = 0.0;
            for &step in &tr.steps_ms {
                let Some(center) = self.best_of(&[Phase::Base, Phase::Search, Phase::Tau]).cloned() else {
                    break;
                };
                let c_tau = center.values[ti];
                let mut taus: Vec<f64> = Vec::new();
                let hw = tr.half_width as i64;
                for k in (-hw..=hw).filter(|&k| k != 0) {
                    let t = (c_tau + k as f64 * step).clamp(min, max);
                    if t != c_tau && !taus.contains(&t) {
                        taus.push(t);
                    }
                }
                let cands: Vec<JournalCandidate> = taus
                    .iter()
                    .map(|&t| {
                        let mut v = center.values.clone();
                        v[ti] = t;
                        self.new_candidate(v)
                    })
                    .collect();
                let res = self.evaluate(Phase::Tau, false, train, &cands)?;
                last_level = std::iter::once((c_tau, center.score))
                    .chain(taus.iter().zip(&res).map(|(&t, r)| (t, Objective::combine(r, train).0)))
                    .collect();
                last_center = Some(center);
                last_step = step;
            }
            // Sub-step: the vertex of the parabola through the finest level's best and its
            // two neighbours (one more candidate, when the curvature is positive).
            if let (Some(center), Some(&(tb, fb))) =
                (last_center, last_level.iter().filter(|p| p.1.is_finite()).min_by(|a, b| a.1.total_cmp(&b.1)))
            {
                let s = last_step;
                let near = |t: f64| last_level.iter().find(|p| (p.0 - t).abs() < s * 1e-6).map(|p| p.1);
                if let (Some(fm), Some(fp)) = (near(tb - s), near(tb + s)) {
                    let curv = fm - 2.0 * fb + fp;
                    if fm.is_finite() && fp.is_finite() && curv > 0.0 {
                        let tv = (tb + 0.5 * s * (fm - fp) / curv).clamp(min, max);
                        if tv != tb {
                            let mut v = center.values.clone();
                            v[ti] = tv;
                            let c = self.new_candidate(v);
                            self.evaluate(Phase::Tau, false, train, std::slice::from_ref(&c))?;
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// Phase 4: sensitivity around the optimum: ± steps along each free parameter, others
    /// fixed. A probe that beats the optimum moves it there and the probes are redone (up to
    /// `max_rounds` rounds in all), so the table describes the final optimum.
    fn run_sensitivity(&mut self) -> Result<Vec<SensitivityRow>, TunerError> {
        let spec = self.spec.clone();
        let mut sensitivity = Vec::new();
        if let Some(ss) = &spec.sensitivity {
            for round in 0..ss.max_rounds {
                let Some(center) = self.best_of(SELECTABLE).cloned() else {
                    break;
                };
                sensitivity = self.sensitivity_round(ss, &center)?;
                let improved = self.best_of(SELECTABLE).is_some_and(|b| b.id != center.id);
                if !improved {
                    break;
                }
                if round + 1 == ss.max_rounds {
                    let best = self.best_of(SELECTABLE).cloned().expect("improved");
                    let rel = (center.score - best.score) / center.score.abs().max(f64::MIN_POSITIVE);
                    let moving: Vec<&str> = spec
                        .space
                        .names()
                        .iter()
                        .zip(center.values.iter().zip(&best.values))
                        .filter(|(_, (a, b))| a != b)
                        .map(|(n, _)| *n)
                        .collect();
                    if rel <= 0.0 && spec.has_holdout() {
                        // the pick moved to a candidate whose fitting score is no lower but
                        // within the noise, for the rule's reason
                        self.notes.push(format!(
                            "after {} sensitivity rounds, the pick still moves along {} ({} within the fitting score's noise; the table is centred on the previous pick)",
                            ss.max_rounds,
                            moving.join(", "),
                            match spec.pick_rule {
                                PickRule::Parsimony => "closer to the base config",
                                PickRule::HoldoutInBand => "to a better held-out score",
                                PickRule::FitInHoldoutBand => "to a lower fitting score within the held-out noise",
                            }
                        ));
                    } else if rel < SENSITIVITY_FLAT_REL {
                        // a flat direction: the optimum is settled to well within the score's
                        // resolution, so this is a finding about the objective, not a warning
                        self.notes.push(format!(
                            "after {} sensitivity rounds, {} still moves the optimum, by {:.1e} of the score (a flat direction: the score hardly depends on it there)",
                            ss.max_rounds,
                            moving.join(", "),
                            rel
                        ));
                    } else {
                        let w = format!(
                            "a sensitivity probe still beats the optimum after {} rounds (along {}, by {:.1e} of the score): the search has not \
                             converged (the table is centred on the previous optimum)",
                            ss.max_rounds,
                            moving.join(", "),
                            rel
                        );
                        tracing::debug!("{w}");
                        self.warnings.push(w);
                    }
                }
            }
            write_sensitivity(&self.dir, &sensitivity)?;
            if let Some(n) = constrained_note(&sensitivity) {
                self.notes.push(n);
            }
        }
        Ok(sensitivity)
    }

    /// Phase 5: the best and the base on the validation drives.
    fn validate_best(&mut self, best: &Row, base_c: &JournalCandidate) -> Result<(), TunerError> {
        let spec = self.spec.clone();
        if !spec.validation_drives.is_empty() {
            let mut cands = vec![JournalCandidate { id: best.id, base: best.base, values: best.values.clone() }];
            if best.id != base_c.id {
                cands.push(base_c.clone());
            }
            let res = self.evaluate(Phase::Validation, false, &spec.validation_drives, &cands)?;
            for (c, r) in cands.iter().zip(res) {
                let v = Objective::combine(&r, &spec.validation_drives);
                if let Some(row) = self.rows.get_mut(&c.id) {
                    row.validation = Some(v);
                }
            }
        }
        Ok(())
    }

    /// Phase 6: the top k re-run on the reference backend; the table and the mismatches.
    fn recheck_top(&mut self, train: &[usize]) -> Result<(Vec<RecheckRow>, Vec<RecheckMismatch>), TunerError> {
        let spec = self.spec.clone();
        let mut recheck = Vec::new();
        let mut mismatches = Vec::new();
        if self.reference.is_some() && spec.recheck.top_k > 0 {
            let mut ranked: Vec<&Row> = self.rows.values().filter(|r| r.score.is_finite()).collect();
            ranked.sort_by(|a, b| a.score.total_cmp(&b.score).then(a.id.cmp(&b.id)));
            let top: Vec<(JournalCandidate, f64)> = ranked
                .iter()
                .take(spec.recheck.top_k)
                .map(|r| (JournalCandidate { id: r.id, base: r.base, values: r.values.clone() }, r.score))
                .collect();
            let cands: Vec<JournalCandidate> = top.iter().map(|t| t.0.clone()).collect();
            let res = self.evaluate(Phase::Recheck, true, train, &cands)?;
            for ((c, batch_score), r) in top.iter().zip(res) {
                let (ref_score, _) = Objective::combine(&r, train);
                let rel = rel_diff(*batch_score, ref_score);
                let ok = rel <= spec.recheck.budget_rel;
                recheck.push(RecheckRow {
                    id: c.id,
                    batch_score: *batch_score,
                    reference_score: ref_score,
                    rel_diff: rel,
                    within_budget: ok,
                });
                if !ok {
                    mismatches.push(RecheckMismatch {
                        id: c.id,
                        batch_score: *batch_score,
                        reference_score: ref_score,
                        rel_diff: rel,
                    });
                }
            }
            write_recheck(&self.dir, spec.recheck.budget_rel, &recheck)?;
        }
        Ok((recheck, mismatches))
    }

    /// Phase 7: the leaderboard, `best.toml` (unless the re-check failed), the state file and
    /// the report.
    fn finish(
        &mut self,
        best: &Row,
        base_c: &JournalCandidate,
        recheck: Vec<RecheckRow>,
        mismatches: Vec<RecheckMismatch>,
        sensitivity: Vec<SensitivityRow>,
    ) -> Result<SweepReport, TunerError> {
        let spec = self.spec.clone();
        let space = &spec.space;
        let train = spec.train_drives.clone();
        let (base_id, base_vals) = (base_c.id, &base_c.values);
        let tau_idx = space.index_of(ParamId::ImuTimeOffsetMs).filter(|&i| space.params()[i].is_free());
        if !self.replay.is_empty() {
            let w =
                format!("{} journal batches were not used (the journal is longer than the sweep)", self.replay.len());
            tracing::debug!("{w}");
            self.warnings.push(w);
        }
        self.pb.finish_and_clear();
        self.write_leaderboard(Some(best.id))?;
        let base_row = self.rows.get(&base_id).cloned();
        let base_score = base_row.as_ref().map_or(f64::INFINITY, |r| r.score);
        let base_validation_score = base_row.as_ref().and_then(|r| r.validation.as_ref()).map(|v| v.0);
        let best_validation = self.rows.get(&best.id).and_then(|r| r.validation.as_ref()).map(|v| v.0);
        let holdout = spec.has_holdout();
        let best_holdout = if holdout { best.holdout } else { None };
        let best_se = best.score_se;
        let base_holdout_score = if holdout { base_row.as_ref().and_then(|r| r.holdout) } else { None };
        let selection = if holdout {
            spec.pick_rule.describe().to_string()
        } else {
            "lowest score (no held-out phases or time blocks)".to_string()
        };
        if let Some(h) = best_holdout {
            if best.score > 0.0 && h > best.score * (1.0 + select::HOLDOUT_WARN_REL) {
                let w = format!(
                    "the pick's held-out score {h:.6} is {:.0} % worse than its fitting score {:.6} (more than {:.0} %): the tuned settings hold less well on the windows, blocks or drives they were not fitted to; score more of them (a longer drive, more train drives, more phases or time blocks) or search a smaller space",
                    (h / best.score - 1.0) * 100.0,
                    best.score,
                    select::HOLDOUT_WARN_REL * 100.0
                );
                tracing::debug!("{w}");
                self.warnings.push(w);
            }
        }
        let outage_windows: Vec<Vec<u64>> = if spec.objective.needs_outage() || spec.time_blocks_on() {
            base_row
                .as_ref()
                .filter(|r| r.score.is_finite())
                .or(self.rows.get(&best.id))
                .map(|r| r.per_drive.iter().map(|d| d.windows.clone()).collect())
                .unwrap_or_default()
        } else {
            Vec::new()
        };
        let top_two = self.top_two();
        let best_params = if best.base { spec.base } else { space.apply(&spec.base, &best.values) };
        let candidates = self.rows.len() as u64;
        if mismatches.is_empty() {
            let prov = Provenance {
                software: spec.software.clone(),
                created_unix_s: std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.as_secs()),
                objective: spec.objective.to_string(),
                score: best.score,
                validation_score: best_validation,
                base_score: base_score.is_finite().then_some(base_score),
                base_validation_score: base_validation_score.filter(|v| v.is_finite()),
                score_se: best_se,
                holdout_score: best_holdout,
                base_holdout_score,
                selection: Some(selection.clone()),
                strategy: spec.strategy.name().into(),
                seed: spec.seed,
                candidates,
                candidate_id: best.id,
                backend: self.primary_name.clone(),
                reference_backend: self.reference_name.clone(),
                drives: self.drive_provenance(),
                scored_on: spec.scoring,
                imu_time_offset_check: None,
            };
            FilterConfigFile::from_params(&best_params, Some(prov)).write(&self.dir.join("best.toml"))?;
        }
        self.write_state(true)?;
        if !mismatches.is_empty() {
            return Err(TunerError::RecheckMismatch { budget_rel: spec.recheck.budget_rel, mismatches });
        }
        let evals = self.evaluated_now as f64 * train.len() as f64;
        Ok(SweepReport {
            best: BestCandidate {
                id: best.id,
                phase: best.phase,
                values: space.names().iter().map(|n| n.to_string()).zip(best.values.iter().copied()).collect(),
                params: best_params,
                score: best.score,
                validation_score: best_validation,
                score_se: best_se,
                holdout_score: best_holdout,
            },
            base_values: space.names().iter().map(|n| n.to_string()).zip(base_vals.iter().copied()).collect(),
            base_score,
            base_validation_score,
            base_holdout_score,
            outage_windows,
            time_blocks: if spec.time_blocks_on() { spec.eval.time_blocks } else { 0 },
            holdout_drives: spec.holdout_drives.clone(),
            selection,
            top_two,
            tau_ms: tau_idx.map(|i| best.values[i]),
            objective: spec.objective.to_string(),
            scored_on: spec.scoring,
            strategy: spec.strategy.name().into(),
            candidates,
            evaluated_now: self.evaluated_now,
            replayed: self.replayed,
            backend: self.primary_name.clone(),
            reference_backend: self.reference_name.clone(),
            recheck,
            sensitivity,
            elapsed_s: self.started.elapsed().as_secs_f64(),
            candidates_per_s: if self.backend_s > 0.0 { evals / self.backend_s } else { 0.0 },
            warnings: self.warnings.clone(),
            notes: self.notes.clone(),
            out_dir: self.dir.clone(),
        })
    }

    /// One round of sensitivity probes around `best`; returns the table rows.
    fn sensitivity_round(&mut self, ss: &SensitivitySpec, best: &Row) -> Result<Vec<SensitivityRow>, TunerError> {
        let space = self.spec.space.clone();
        let train = self.spec.train_drives.clone();
        let u0 = space.encode(&best.values);
        let free = space.free_indices();
        let mut probes: Vec<(usize, f64, JournalCandidate)> = Vec::new();
        for (k, &pi) in free.iter().enumerate() {
            let mut seen = vec![u0[k]];
            for j in (-(ss.steps as i64)..=ss.steps as i64).filter(|&j| j != 0) {
                let u = (u0[k] + j as f64 * ss.step).clamp(0.0, 1.0);
                if seen.contains(&u) {
                    continue;
                }
                seen.push(u);
                let mut v = best.values.clone();
                v[pi] = space.params()[pi].decode(u);
                let c = self.new_candidate(v);
                probes.push((pi, u - u0[k], c));
            }
        }
        let cands: Vec<JournalCandidate> = probes.iter().map(|p| p.2.clone()).collect();
        let res = self.evaluate(Phase::Sensitivity, false, &train, &cands)?;
        let mut rows = Vec::new();
        for &pi in &free {
            let name = space.params()[pi].id.name().to_string();
            rows.push(SensitivityRow {
                parameter: name.clone(),
                offset_norm: 0.0,
                value: best.values[pi],
                score: best.score,
                delta_score: 0.0,
                reason: None,
                score_se: best.score_se,
                beyond_noise: None,
            });
            let mut side: Vec<SensitivityRow> = probes
                .iter()
                .zip(&res)
                .filter(|(p, _)| p.0 == pi)
                .map(|((_, off, c), r)| {
                    let (s, reason) = Objective::combine(r, &train);
                    let se = combine_se(r, false);
                    SensitivityRow {
                        parameter: name.clone(),
                        offset_norm: *off,
                        value: c.values[pi],
                        score: s,
                        delta_score: s - best.score,
                        reason,
                        score_se: se,
                        beyond_noise: if s.is_finite() {
                            select::differ_beyond_noise(s, se, best.score, best.score_se)
                        } else {
                            Some(true)
                        },
                    }
                })
                .collect();
            rows.append(&mut side);
        }
        let order = |r: &SensitivityRow| space.names().iter().position(|n| *n == r.parameter);
        rows.sort_by(|a, b| order(a).cmp(&order(b)).then(a.offset_norm.total_cmp(&b.offset_norm)));
        Ok(rows)
    }

    fn drive_provenance(&self) -> Vec<DriveProvenance> {
        let mut out = Vec::new();
        for (role, list) in [("train", &self.spec.train_drives), ("validation", &self.spec.validation_drives)] {
            for &d in list.iter() {
                let info = self
                    .spec
                    .drives
                    .get(d)
                    .cloned()
                    .unwrap_or_else(|| DriveInfo { name: format!("drive {d}"), ..Default::default() });
                out.push(DriveProvenance { role: role.into(), name: info.name, file: info.file, sha256: info.sha256 });
            }
        }
        out
    }

    fn leaderboard(&self, best_id: Option<u64>) -> Leaderboard {
        let names = self.spec.space.names();
        let mut entries: Vec<LeaderboardEntry> = self
            .rows
            .values()
            .map(|r| LeaderboardEntry {
                id: r.id,
                phase: r.phase,
                base: r.base,
                params: names.iter().map(|n| n.to_string()).zip(r.values.iter().copied()).collect(),
                score: r.score.is_finite().then_some(r.score),
                diverged: r.diverged,
                reason: r.reason.clone(),
                validation_score: r.validation.as_ref().map(|v| v.0).filter(|v| v.is_finite()),
                score_se: r.score_se,
                holdout_score: r.holdout,
                per_drive: r.per_drive.clone(),
            })
            .collect();
        entries.sort_by(|a, b| a.score_or_inf().total_cmp(&b.score_or_inf()).then(a.id.cmp(&b.id)));
        Leaderboard {
            objective: self.spec.objective.to_string(),
            strategy: self.spec.strategy.name().into(),
            seed: self.spec.seed,
            backend: self.primary_name.clone(),
            parameters: names.iter().map(|n| n.to_string()).collect(),
            best_id,
            scored_on: self.spec.scoring,
            top_two: self.top_two(),
            entries,
        }
    }

    /// The two lowest scores of the selectable candidates and whether they differ beyond
    /// their noise.
    fn top_two(&self) -> Option<TopTwo> {
        let mut ranked: Vec<&Row> =
            self.rows.values().filter(|r| SELECTABLE.contains(&r.phase) && r.score.is_finite()).collect();
        ranked.sort_by(|a, b| a.score.total_cmp(&b.score).then(a.id.cmp(&b.id)));
        let (a, b) = (ranked.first()?, ranked.get(1)?);
        let noise = match (a.score_se, b.score_se) {
            (Some(x), Some(y)) => Some(2.0 * x.hypot(y)),
            _ => None,
        };
        Some(TopTwo {
            first_id: a.id,
            second_id: b.id,
            first: a.score,
            second: b.score,
            noise,
            beyond_noise: select::differ_beyond_noise(a.score, a.score_se, b.score, b.score_se),
        })
    }

    fn write_leaderboard(&self, best_id: Option<u64>) -> Result<(), TunerError> {
        self.leaderboard(best_id).write(&self.dir)
    }
}

/// Which parameters the data constrain, from a sensitivity table with noise: a parameter is
/// constrained when a probe's score differs from the optimum's beyond noise
/// ([`select::differ_beyond_noise`]). None when the table has no noise estimate.
pub fn constrained_note(rows: &[SensitivityRow]) -> Option<String> {
    let mut names: Vec<&str> = Vec::new();
    for r in rows {
        if !names.contains(&r.parameter.as_str()) {
            names.push(&r.parameter);
        }
    }
    let mut yes = Vec::new();
    let mut no = Vec::new();
    for n in names {
        let probes: Vec<&SensitivityRow> = rows.iter().filter(|r| r.parameter == n && r.offset_norm != 0.0).collect();
        if probes.is_empty() || probes.iter().any(|r| r.beyond_noise.is_none()) {
            return None;
        }
        if probes.iter().any(|r| r.beyond_noise == Some(true)) {
            yes.push(n);
        } else {
            no.push(n);
        }
    }
    Some(format!(
        "sensitivity against the noise of the score (2 standard errors over the windows or time blocks): the data constrain {}; {} within noise across the probed steps (not constrained by these windows or blocks)",
        if yes.is_empty() { "none of the parameters".to_string() } else { yes.join(", ") },
        if no.is_empty() { "no parameter stays".to_string() } else { format!("{} stay", no.join(", ")) }
    ))
}

/// Score `params` on `drives` through `be`: each drive run at each phase of the spec's outage
/// plan ([`SweepSpec::phase_options`]), the phases' metrics scored together
/// ([`Objective::score_phases`]), a validation drive without time blocks (its whole truth
/// span); `[candidate][drive]`. The one place where metrics become
/// scores, for the sweep, its reference re-check and the shards alike.
pub(crate) fn score_on_drives(
    be: &mut dyn Backend,
    spec: &SweepSpec,
    drives: &[usize],
    params: &[FilterParams],
    batch: u64,
) -> Result<Vec<Vec<DriveScore>>, TunerError> {
    let phases = spec.phase_options();
    // validation drives are held out whole: their truth objectives score the whole truth span
    let whole: Vec<EvalOptions> = phases.iter().map(|o| EvalOptions { time_blocks: 0, ..o.clone() }).collect();
    let mut out: Vec<Vec<DriveScore>> = vec![Vec::with_capacity(drives.len()); params.len()];
    for &d in drives {
        let wrap = |source: BackendError, name: String| TunerError::Backend { backend: name, drive: d, batch, source };
        let mut per: Vec<Vec<egi_kernels::metrics::CandidateMetrics>> =
            vec![Vec::with_capacity(phases.len()); params.len()];
        let whole_drive = spec.validation_drives.contains(&d) || !spec.holdout_drives.is_empty();
        for opts in if whole_drive { &whole } else { &phases } {
            let metrics = be.evaluate(d, params, opts).map_err(|e| wrap(e, be.describe()))?;
            if metrics.len() != params.len() {
                let e = BackendError::CountMismatch { expected: params.len(), got: metrics.len() };
                return Err(wrap(e, be.describe()));
            }
            for (p, m) in per.iter_mut().zip(metrics) {
                p.push(m);
            }
        }
        for (o, ms) in out.iter_mut().zip(&per) {
            o.push(if spec.holdout_drives.is_empty() {
                spec.objective.score_phases(ms)
            } else {
                spec.objective.score_whole(ms, spec.holdout_drives.contains(&d))
            });
        }
    }
    Ok(out)
}

/// |a − b| / |b| with both-infinite = 0 and one-infinite = ∞.
fn rel_diff(batch: f64, reference: f64) -> f64 {
    match (batch.is_finite(), reference.is_finite()) {
        (false, false) => 0.0,
        (true, true) => (batch - reference).abs() / reference.abs().max(1e-12),
        _ => f64::INFINITY,
    }
}

impl SweepReport {
    /// A plain-text summary for the terminal: what ran, the best parameters against the base,
    /// scores (train, validation) and the re-check.
    pub fn summary(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let _ = writeln!(s, "backend: {}", self.backend);
        if let Some(r) = &self.reference_backend {
            let _ = writeln!(s, "reference backend: {r}");
        }
        let _ = writeln!(
            s,
            "strategy {}, objective {}: {} candidates ({} evaluated now, {} from the journal), {:.1} candidate-drives/s, {:.1} s",
            self.strategy, self.objective, self.candidates, self.evaluated_now, self.replayed,
            self.candidates_per_s, self.elapsed_s
        );
        let _ = writeln!(s, "{:<28} {:>14} {:>14}", "parameter", "base", "best");
        for ((name, b), (_, v)) in self.base_values.iter().zip(&self.best.values) {
            let _ = writeln!(s, "{name:<28} {b:>14.6} {v:>14.6}");
        }
        if let Some(t) = self.tau_ms {
            let _ = writeln!(s, "recovered IMU time offset: {t:.3} ms");
        }
        let gain = |best: f64, base: f64| {
            if base.is_finite() && base != 0.0 {
                // relative to |base|, so that a lower score reads as a negative change even for
                // objectives that can be negative (the NLL)
                format!(" ({:+.1} % vs base)", (best - base) / base.abs() * 100.0)
            } else {
                String::new()
            }
        };
        let of = self.scored_on.describe();
        let _ = writeln!(s, "scores are of the {of} solution");
        let _ = writeln!(
            s,
            "score (train, {of}): best {:.6}, base {:.6}{}",
            self.best.score,
            self.base_score,
            gain(self.best.score, self.base_score)
        );
        if let Some(se) = self.best.score_se {
            let _ = writeln!(s, "standard error of the best's score over its windows or time blocks: {se:.6}");
        }
        if let Some(h) = self.best.holdout_score {
            let _ = writeln!(
                s,
                "score (held-out {}, {of}): best {h:.6}, base {}{}",
                if !self.holdout_drives.is_empty() {
                    "drives"
                } else if self.time_blocks > 0 {
                    "time blocks"
                } else {
                    "outage phases"
                },
                self.base_holdout_score.map_or("-".into(), |b| format!("{b:.6}")),
                self.base_holdout_score.map_or(String::new(), |b| gain(h, b))
            );
        }
        if !self.holdout_drives.is_empty() {
            let _ = writeln!(
                s,
                "held-out drives (scored whole, not fitted): {:?}; the other train drives fitted whole; picked by {}",
                self.holdout_drives, self.selection
            );
        } else if self.time_blocks > 0 {
            let fit: u64 = self.outage_windows.iter().map(|w| w.first().copied().unwrap_or(0)).sum();
            let held: u64 = self.outage_windows.iter().map(|w| w.get(1).copied().unwrap_or(0)).sum();
            let _ = writeln!(
                s,
                "{} time blocks per drive (its truth span cut in equal parts): {fit} blocks fitted (even), {held} held out (odd); picked by {}",
                self.time_blocks, self.selection
            );
        } else if !self.outage_windows.is_empty() {
            let k = self.outage_windows.iter().map(|w| w.len()).max().unwrap_or(0);
            let fit: u64 = self.outage_windows.iter().flat_map(|w| w.iter().step_by(2)).sum();
            let held: u64 = self.outage_windows.iter().flat_map(|w| w.iter().skip(1).step_by(2)).sum();
            for (d, w) in self.outage_windows.iter().enumerate() {
                let per: Vec<String> = w.iter().map(|n| n.to_string()).collect();
                let _ = writeln!(s, "outage windows per phase, train drive {d}: {}", per.join(" "));
            }
            if k >= 2 {
                let _ = writeln!(
                    s,
                    "{k} phases: {fit} windows fitted (even phases), {held} held out (odd phases); picked by {}",
                    self.selection
                );
            } else {
                let _ = writeln!(s, "1 phase: {fit} windows, no held-out score");
            }
        }
        if let Some(t) = &self.top_two {
            if let (Some(b), Some(n)) = (t.beyond_noise, t.noise) {
                let _ = writeln!(
                    s,
                    "first two by score: candidate {} {:.6} and {} {:.6}, difference {:.6} {} noise (2 standard errors: {n:.6})",
                    t.first_id,
                    t.first,
                    t.second_id,
                    t.second,
                    t.second - t.first,
                    if b { "beyond" } else { "within" }
                );
            }
        }
        if let (Some(v), Some(b)) = (self.best.validation_score, self.base_validation_score) {
            let _ = writeln!(s, "score (validation, {of}): best {v:.6}, base {b:.6}{}", gain(v, b));
        } else if let Some(v) = self.best.validation_score {
            let _ = writeln!(s, "score (validation, {of}): best {v:.6}");
        }
        if !self.recheck.is_empty() {
            let worst = self.recheck.iter().map(|r| r.rel_diff).fold(0.0, f64::max);
            let _ = writeln!(
                s,
                "re-check of the top {} on the reference: worst disagreement {:.4} %",
                self.recheck.len(),
                worst * 100.0
            );
        }
        for w in &self.warnings {
            let _ = writeln!(s, "warning: {w}");
        }
        for n in &self.notes {
            let _ = writeln!(s, "note: {n}");
        }
        s
    }
}

/// The warning for a search of the GNSS σ scale by the fixes' innovations (`nll`, `nis`)
/// while the base config learns the fixes' noise online (`updates.gnss_std_learn_fixes`): the
/// learned scale takes the searched one's place, and it absorbs part of the IMU time offset's
/// signature (the default drive: τ 5.3 ms found, true 7.3 ms).
fn learned_noise_warning(
    space: &crate::space::SearchSpace,
    base: &egi_kernels::FilterParams,
    objective: &Objective,
) -> Option<String> {
    use crate::objective::Term;
    use crate::space::ParamId as P;
    let by_innovations = objective.terms.iter().any(|(t, _)| matches!(t, Term::Nll | Term::Nis));
    let scale_searched = space.params().iter().any(|p| {
        p.is_free()
            && matches!(
                p.id,
                P::GnssStdScale
                    | P::GnssStdScaleRtkFixed
                    | P::GnssStdScaleRtkFloat
                    | P::GnssStdScaleDgnss
                    | P::GnssStdScaleSingle
            )
    });
    (by_innovations && scale_searched && base.updates.gnss_std_learn_fixes > 0.0).then(|| {
        format!(
            "the GNSS σ scale is searched by the fixes' innovations while the base config learns the fixes' noise online (updates.gnss_std_learn_fixes = {}): the learned scale takes the searched one's place and hides part of the IMU time offset; set updates.gnss_std_learn_fixes = 0 in the base config for this search",
            base.updates.gnss_std_learn_fixes
        )
    })
}

#[cfg(test)]
mod learned_noise_warning_tests {
    use super::*;
    use crate::space::SearchSpace;

    /// A search of the GNSS σ scale by the fixes' innovations is told when the base learns the
    /// fixes' noise online, and only then (a truth objective, or a base that does not learn,
    /// gets no warning).
    #[test]
    fn an_innovation_search_of_the_sigma_scale_over_a_learning_base_is_told() {
        let mut base = FilterParams::default();
        let space = SearchSpace::default_for(&base);
        let nll: Objective = "nll".parse().unwrap();
        let truth: Objective = "rmse2d".parse().unwrap();
        assert!(learned_noise_warning(&space, &base, &nll).is_none(), "the default base does not learn");
        base.updates.gnss_std_learn_fixes = 30.0;
        let w = learned_noise_warning(&space, &base, &nll).expect("told");
        assert!(w.contains("updates.gnss_std_learn_fixes = 0"), "{w}");
        assert!(learned_noise_warning(&space, &base, &truth).is_none());
    }
}
