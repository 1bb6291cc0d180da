//! Sharded sweeps: one sweep's candidates spread over N independent processes (the tasks of a
//! Slurm job array, the pods of a Kubernetes indexed job, or shells run by hand), each with its
//! own journal, and the merge that turns their journals into what an unsharded sweep writes.
//!
//! Layout of a sharded sweep's output directory `OUT`:
//! - `OUT/shards/sweep.json`: the sweep (spec, shard count, how the caller loads its drives),
//!   written by the first process to arrive (or by `egi tune --slurm` before submitting) and
//!   checked by every later one: a shard given a different spec, shard count or drive file
//!   (SHA-256) refuses to run;
//! - `OUT/shards/I/journal.jsonl`: shard I's finished batches (the sweep journal's format,
//!   candidates under their ids in the whole sweep), appended and synced batch by batch, so a
//!   killed or requeued shard resumes from it and loses no finished candidate;
//! - after the merge, `OUT/journal.jsonl`, `OUT/sweep_state.json` and the results of
//!   [`crate::sweep`] (leaderboard, `best.toml`, sensitivity), as an unsharded sweep writes them.
//!
//! Two ways of spreading a strategy ([`ShardMode`]):
//! - **partition** (grid, Sobol, LHS): their points depend on the seed and the space only, so
//!   every shard generates the whole list and evaluates the candidates whose id ≡ I (mod N)
//!   (id 0, the base config, falls to shard 0). The merge rebuilds the journal the unsharded
//!   sweep would have written, batch for batch, from the shards' results, and resumes it: τ
//!   refinement, sensitivity, validation and the re-check run in the merge, and the leaderboard
//!   equals the unsharded sweep's row for row and bit for bit;
//! - **islands** (CMA-ES): N independent searches, island I with the seed
//!   [`island_seed`]`(seed, I)` (island 0 keeps the sweep's seed) and ⌊budget / N⌋ (+1 for the
//!   first budget mod N islands) candidates, each a base + search sweep of its own in
//!   `OUT/shards/I/`; the merge evaluates nothing of the search again: it lists every island's
//!   points one island after the other ([`SweepSpec::given_search`]) and runs the follow-up
//!   stages around the best of all, and reports each island's best (`islands.csv`).

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::backend::Backend;
use crate::error::TunerError;
use crate::objective::{DriveScore, MetricSummary, Objective};
use crate::output::Phase;
use crate::strategy::{self, StrategySpec};
use crate::sweep::{
    self, read_journal_with, BatchRecord, JournalCandidate, StateFile, SweepReport, SweepSpec, JOURNAL_FILE,
    STATE_FILE, STATE_FILE_VERSION,
};

/// Folder of the shards under the sweep's output directory.
pub const SHARDS_DIR: &str = "shards";
/// The sharded sweep's record, under [`SHARDS_DIR`].
pub const SHARDED_FILE: &str = "sweep.json";
/// Each island's best, written by the merge of a CMA-ES sweep.
pub const ISLANDS_FILE: &str = "islands.csv";
const SHARDED_VERSION: u32 = 1;

/// Shard `index` of `count` (0-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    pub fn new(index: usize, count: usize) -> Result<Self, String> {
        if count == 0 {
            return Err("the shard count must be ≥ 1".into());
        }
        if index >= count {
            return Err(format!("shard index {index} is not below the shard count {count} (indices are 0-based)"));
        }
        Ok(Shard { index, count })
    }
}

impl std::str::FromStr for Shard {
    type Err = String;
    /// `I/N`, e.g. `2/4` (0-based index).
    fn from_str(s: &str) -> Result<Self, String> {
        let (i, n) = s.split_once('/').ok_or_else(|| format!("shard `{s}`: expected I/N, e.g. 0/4"))?;
        let p = |t: &str, what: &str| t.trim().parse::<usize>().map_err(|e| format!("shard `{s}`: {what}: {e}"));
        Shard::new(p(i, "index")?, p(n, "count")?)
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// How a strategy's candidates are spread over the shards.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ShardMode {
    /// The candidates of one list, id mod N (grid, Sobol, LHS).
    Partition,
    /// Independent searches with derived seeds (CMA-ES).
    Islands,
}

impl ShardMode {
    pub fn of(strategy: &StrategySpec) -> Self {
        match strategy {
            StrategySpec::Cmaes { .. } => ShardMode::Islands,
            _ => ShardMode::Partition,
        }
    }
}

/// The record in `OUT/shards/sweep.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ShardedSweep {
    pub version: u32,
    pub spec: SweepSpec,
    pub count: usize,
    pub mode: ShardMode,
    /// How the caller loads the drives again for the merge (opaque here: the CLI records its
    /// arguments and working directory).
    #[serde(default)]
    pub launcher: serde_json::Value,
}

/// Shard `index`'s folder.
pub fn shard_dir(out_dir: &Path, index: usize) -> PathBuf {
    out_dir.join(SHARDS_DIR).join(index.to_string())
}

fn sharded_path(out_dir: &Path) -> PathBuf {
    out_dir.join(SHARDS_DIR).join(SHARDED_FILE)
}

/// The sharded sweep recorded in `out_dir`.
pub fn read_sharded(out_dir: &Path) -> Result<ShardedSweep, TunerError> {
    let path = sharded_path(out_dir);
    let text = std::fs::read_to_string(&path).map_err(|e| TunerError::io(&path, e))?;
    let s: ShardedSweep = serde_json::from_str(&text).map_err(|e| TunerError::Journal {
        path: path.clone(),
        line: e.line(),
        msg: e.to_string(),
    })?;
    if s.version != SHARDED_VERSION {
        return Err(TunerError::Journal {
            path,
            line: 1,
            msg: format!("sharded sweep version {} (this software writes {SHARDED_VERSION})", s.version),
        });
    }
    Ok(s)
}

/// Record the sharded sweep in `out_dir/shards/sweep.json`, or check `spec` and `count`
/// against the record already there (another shard's, or `egi tune --slurm`'s). The first
/// writer wins atomically (a hard link that refuses to replace), so shards starting together
/// agree on one record.
pub fn register(
    spec: &SweepSpec,
    count: usize,
    launcher: serde_json::Value,
    out_dir: &Path,
) -> Result<ShardedSweep, TunerError> {
    if count == 0 {
        return Err(TunerError::Spec("the shard count must be ≥ 1".into()));
    }
    if spec.given_search.is_some() {
        return Err(TunerError::Spec("a sharded sweep cannot take given_search points".into()));
    }
    let path = sharded_path(out_dir);
    let dir = out_dir.join(SHARDS_DIR);
    std::fs::create_dir_all(&dir).map_err(|e| TunerError::io(&dir, e))?;
    if path.exists() {
        let rec = read_sharded(out_dir)?;
        check_same(&rec, spec, Some(count), &path)?;
        return Ok(rec);
    }
    let mut canonical = spec.clone();
    canonical.progress = false;
    let rec = ShardedSweep {
        version: SHARDED_VERSION,
        spec: canonical,
        count,
        mode: ShardMode::of(&spec.strategy),
        launcher,
    };
    let text = serde_json::to_string_pretty(&rec).map_err(|e| TunerError::Encode {
        path: path.clone(),
        what: "sharded sweep".into(),
        msg: e.to_string(),
    })?;
    let tmp = dir.join(format!("{SHARDED_FILE}.{}.tmp", std::process::id()));
    std::fs::write(&tmp, text).map_err(|e| TunerError::io(&tmp, e))?;
    let linked = std::fs::hard_link(&tmp, &path);
    let _ = std::fs::remove_file(&tmp);
    match linked {
        Ok(()) => Ok(rec),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            let rec = read_sharded(out_dir)?;
            check_same(&rec, spec, Some(count), &path)?;
            Ok(rec)
        }
        Err(e) => Err(TunerError::io(&path, e)),
    }
}

/// `spec` (and `count`) against a recorded sharded sweep: a drive file whose SHA-256 differs is
/// refused as [`TunerError::DriveMismatch`]; any other difference names the fields.
pub fn check_same(rec: &ShardedSweep, spec: &SweepSpec, count: Option<usize>, path: &Path) -> Result<(), TunerError> {
    if let Some(c) = count.filter(|&c| c != rec.count) {
        return Err(TunerError::Spec(format!(
            "the sweep recorded in {} has {} shards; this process was given {c}",
            path.display(),
            rec.count
        )));
    }
    if rec.spec.drives.len() != spec.drives.len() {
        return Err(TunerError::Spec(format!(
            "the sweep recorded in {} has {} drives; this process loaded {}",
            path.display(),
            rec.spec.drives.len(),
            spec.drives.len()
        )));
    }
    for (i, (a, b)) in rec.spec.drives.iter().zip(&spec.drives).enumerate() {
        if a.sha256 != b.sha256 {
            return Err(TunerError::DriveMismatch {
                drive: i,
                name: b.name.clone(),
                file: b.file.clone().unwrap_or_else(|| "(no file)".into()),
                got: b.sha256.clone().unwrap_or_else(|| "none".into()),
                recorded: a.sha256.clone().unwrap_or_else(|| "none".into()),
                path: path.to_path_buf(),
            });
        }
    }
    let norm = |s: &SweepSpec| {
        let mut s = s.clone();
        s.progress = false;
        // the same file may be named differently (another mount point): the hash decides
        for d in &mut s.drives {
            if d.sha256.is_some() {
                d.file = None;
                d.name.clear();
            }
        }
        serde_json::to_value(&s).unwrap_or_default()
    };
    let (va, vb) = (norm(&rec.spec), norm(spec));
    if va != vb {
        let mut fields: Vec<String> = Vec::new();
        if let (Some(a), Some(b)) = (va.as_object(), vb.as_object()) {
            let keys: BTreeSet<&String> = a.keys().chain(b.keys()).collect();
            fields = keys.into_iter().filter(|k| a.get(*k) != b.get(*k)).cloned().collect();
        }
        return Err(TunerError::Spec(format!(
            "this process's sweep differs from the one recorded in {} in: {}; give every shard (and the merge) the same arguments",
            path.display(),
            fields.join(", ")
        )));
    }
    Ok(())
}

/// Island `index`'s seed: the sweep's own for island 0 (so one island is the unsharded
/// search), a SplitMix64 scramble of (seed, index) for the others.
pub fn island_seed(seed: u64, index: usize) -> u64 {
    if index == 0 {
        return seed;
    }
    let mut z = seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Island `shard.index`'s share of a budget of `total` candidates.
pub fn island_budget(total: usize, shard: Shard) -> usize {
    total / shard.count + usize::from(shard.index < total % shard.count)
}

/// The sweep that island `shard.index` runs in its folder: the CMA-ES search with its seed
/// and budget, after the base; no τ refinement, sensitivity, validation or re-check (the merge
/// runs those around the best of all islands).
pub fn island_spec(spec: &SweepSpec, shard: Shard) -> Result<SweepSpec, TunerError> {
    let StrategySpec::Cmaes { candidates, population, sigma0 } = spec.strategy else {
        return Err(TunerError::Spec("islands are for CMA-ES".into()));
    };
    let budget = island_budget(candidates, shard);
    if budget < 2 {
        return Err(TunerError::Spec(format!(
            "cmaes over {} islands needs at least 2 candidates per island (the budget is {candidates})",
            shard.count
        )));
    }
    let mut s = spec.clone();
    s.seed = island_seed(spec.seed, shard.index);
    s.strategy = StrategySpec::Cmaes { candidates: budget, population, sigma0 };
    s.tau_refine = None;
    s.sensitivity = None;
    s.validation_drives = Vec::new();
    s.recheck.top_k = 0;
    s.progress = false;
    Ok(s)
}

/// The base and the search batches of a partitioned sweep, as the unsharded sweep forms them
/// (ids 0 = base, then the strategy's points in order, in `batch_size` chunks of its asks).
fn partition_batches(spec: &SweepSpec) -> (JournalCandidate, Vec<Vec<JournalCandidate>>) {
    let space = &spec.space;
    let base_vals = space.read(&spec.base);
    let base = JournalCandidate { id: 0, base: true, values: base_vals.clone() };
    let start = space.encode(&base_vals);
    let mut strat = strategy::build(&spec.strategy, space, &start, spec.seed);
    let mut next = 1u64;
    let mut batches = Vec::new();
    while let Some(points) = strat.ask(spec.batch_size) {
        let cands: Vec<JournalCandidate> = points
            .iter()
            .map(|u| {
                let c = JournalCandidate { id: next, base: false, values: space.decode(u) };
                next += 1;
                c
            })
            .collect();
        for chunk in cands.chunks(spec.batch_size) {
            batches.push(chunk.to_vec());
        }
        // grid, Sobol and LHS ignore the scores
        strat.tell(&points, &vec![0.0; points.len()]);
    }
    (base, batches)
}

/// What one shard did.
#[derive(Clone, Debug, Serialize)]
pub struct ShardReport {
    pub shard: Shard,
    pub mode: ShardMode,
    /// Candidates assigned to this shard (an island: its budget, plus its base).
    pub assigned: u64,
    /// Evaluated by this call, and found in the shard's journal from an earlier (killed) run.
    pub evaluated_now: u64,
    pub from_journal: u64,
    /// Seconds in the backend in this call, and in all.
    pub backend_s: f64,
    pub elapsed_s: f64,
    /// The shard's best (id in the whole sweep for a partition, in the island otherwise).
    pub best: Option<(u64, f64)>,
    pub dir: PathBuf,
}

impl ShardReport {
    pub fn summary(&self) -> String {
        let best = self.best.map_or("none finite".into(), |(id, s)| format!("candidate {id}, score {s:.6}"));
        format!(
            "shard {} ({}): {} candidates ({} evaluated now, {} from its journal), best {best}, {:.1} s in the backend, {:.1} s; journal in {}",
            self.shard,
            match self.mode {
                ShardMode::Partition => "partition",
                ShardMode::Islands => "CMA-ES island",
            },
            self.assigned,
            self.evaluated_now,
            self.from_journal,
            self.backend_s,
            self.elapsed_s,
            self.dir.display()
        )
    }
}

/// Run shard `shard` of the sweep `spec` into `out_dir/shards/I/`, resuming from that shard's
/// journal when it holds finished batches (a killed or requeued task). `launcher` is recorded
/// with the sweep when this is the first process to arrive.
pub fn run_shard(
    backend: &mut dyn Backend,
    spec: &SweepSpec,
    shard: Shard,
    launcher: serde_json::Value,
    out_dir: &Path,
) -> Result<ShardReport, TunerError> {
    run_shard_with(backend, spec, shard, launcher, out_dir, None)
}

/// [`run_shard`] with the shard's own batch size: a partition shard journals its candidates
/// in batches of `batch` (default: the sweep's `batch_size`), so that a kill loses at most one
/// such batch; the merge does not depend on it. CMA-ES islands evaluate a population per batch.
pub fn run_shard_with(
    backend: &mut dyn Backend,
    spec: &SweepSpec,
    shard: Shard,
    launcher: serde_json::Value,
    out_dir: &Path,
    batch: Option<usize>,
) -> Result<ShardReport, TunerError> {
    spec.validate(backend.drive_count())?;
    crate::sweep::check_scoring(spec, &*backend)?;
    let rec = register(spec, shard.count, launcher, out_dir)?;
    let dir = shard_dir(out_dir, shard.index);
    std::fs::create_dir_all(&dir).map_err(|e| TunerError::io(&dir, e))?;
    let started = Instant::now();
    match rec.mode {
        ShardMode::Islands => {
            let ispec = island_spec(&rec.spec, shard)?;
            let has_journal = std::fs::metadata(dir.join(JOURNAL_FILE)).is_ok_and(|m| m.len() > 0);
            let r = if has_journal && dir.join(STATE_FILE).exists() {
                sweep::resume_sweep(backend, None, &dir)?
            } else {
                let _ = std::fs::remove_file(dir.join(JOURNAL_FILE));
                sweep::run_sweep(backend, &ispec, &dir)?
            };
            let backend_s = if r.candidates_per_s > 0.0 { r.evaluated_now as f64 / r.candidates_per_s } else { 0.0 };
            Ok(ShardReport {
                shard,
                mode: rec.mode,
                assigned: r.candidates,
                evaluated_now: r.evaluated_now,
                from_journal: r.replayed,
                backend_s: backend_s / rec.spec.train_drives.len().max(1) as f64,
                elapsed_s: started.elapsed().as_secs_f64(),
                best: r.best.score.is_finite().then_some((r.best.id, r.best.score)),
                dir,
            })
        }
        ShardMode::Partition => {
            let batch = batch.unwrap_or(rec.spec.batch_size).max(1);
            run_partition(backend, &rec.spec, shard, &dir, started, batch)
        }
    }
}

fn run_partition(
    backend: &mut dyn Backend,
    spec: &SweepSpec,
    shard: Shard,
    dir: &Path,
    started: Instant,
    batch: usize,
) -> Result<ShardReport, TunerError> {
    let (base, batches) = partition_batches(spec);
    let mine = |c: &JournalCandidate| c.id % shard.count as u64 == shard.index as u64;
    let expected: BTreeMap<u64, &JournalCandidate> =
        std::iter::once(&base).chain(batches.iter().flatten()).map(|c| (c.id, c)).collect();
    let jpath = dir.join(JOURNAL_FILE);
    // the shard's own journal: a line cut short by the kill is truncated away
    let old = read_journal_with(&jpath, true)?;
    let train = spec.train_drives.clone();
    let mut done: BTreeMap<u64, f64> = BTreeMap::new();
    for (line, r) in &old {
        check_record(r, &expected, &train, &jpath, *line)?;
        for (c, res) in r.candidates.iter().zip(&r.results) {
            done.entry(c.id).or_insert_with(|| Objective::combine(res, &train).0);
        }
    }
    let from_journal = done.len() as u64;
    let mut journal =
        OpenOptions::new().create(true).append(true).open(&jpath).map_err(|e| TunerError::io(&jpath, e))?;
    let mut next_batch = old.len() as u64;
    let mut todo: Vec<(Phase, Vec<JournalCandidate>)> = Vec::new();
    if mine(&base) && !done.contains_key(&base.id) {
        todo.push((Phase::Base, vec![base.clone()]));
    }
    let search: Vec<JournalCandidate> =
        batches.iter().flatten().filter(|c| mine(c) && !done.contains_key(&c.id)).cloned().collect();
    for chunk in search.chunks(batch) {
        todo.push((Phase::Search, chunk.to_vec()));
    }
    let assigned = expected.values().filter(|c| mine(c)).count() as u64;
    let mut evaluated_now = 0u64;
    let mut backend_s = 0.0;
    for (phase, cands) in todo {
        let params: Vec<_> =
            cands.iter().map(|c| if c.base { spec.base } else { spec.space.apply(&spec.base, &c.values) }).collect();
        let t0 = Instant::now();
        let results = score_batch(backend, spec, &train, &params, next_batch)?;
        backend_s += t0.elapsed().as_secs_f64();
        for (c, r) in cands.iter().zip(&results) {
            done.insert(c.id, Objective::combine(r, &train).0);
        }
        evaluated_now += cands.len() as u64;
        let rec = BatchRecord {
            batch: next_batch,
            phase,
            reference: false,
            drives: train.clone(),
            candidates: cands,
            results,
        };
        append_line(&mut journal, &jpath, &rec)?;
        tracing::info!(
            "shard {shard}: batch {next_batch} done, {} of {assigned} candidates",
            done.keys().filter(|id| **id % shard.count as u64 == shard.index as u64).count()
        );
        next_batch += 1;
    }
    let best = done
        .iter()
        .filter(|(id, s)| **id % shard.count as u64 == shard.index as u64 && s.is_finite())
        .min_by(|a, b| a.1.total_cmp(b.1).then(a.0.cmp(b.0)))
        .map(|(id, s)| (*id, *s));
    Ok(ShardReport {
        shard,
        mode: ShardMode::Partition,
        assigned,
        evaluated_now,
        from_journal,
        backend_s,
        elapsed_s: started.elapsed().as_secs_f64(),
        best,
        dir: dir.to_path_buf(),
    })
}

/// A journal record of a partitioned shard must hold this sweep's candidates, bit for bit.
fn check_record(
    r: &BatchRecord,
    expected: &BTreeMap<u64, &JournalCandidate>,
    train: &[usize],
    path: &Path,
    line: usize,
) -> Result<(), TunerError> {
    let bad = |msg: String| TunerError::Journal { path: path.to_path_buf(), line, msg };
    if r.reference || r.drives != train || r.results.len() != r.candidates.len() {
        return Err(bad("not a batch of this sweep's train drives".into()));
    }
    if r.results.iter().any(|x| x.len() != train.len()) {
        return Err(bad("a candidate without a score per train drive".into()));
    }
    for c in &r.candidates {
        match expected.get(&c.id) {
            Some(e) if **e == *c => {}
            _ => {
                return Err(bad(format!(
                    "candidate {} is not this sweep's (another seed, space or strategy wrote this journal)",
                    c.id
                )))
            }
        }
    }
    Ok(())
}

fn score_batch(
    backend: &mut dyn Backend,
    spec: &SweepSpec,
    drives: &[usize],
    params: &[egi_kernels::FilterParams],
    batch: u64,
) -> Result<Vec<Vec<DriveScore>>, TunerError> {
    sweep::score_on_drives(backend, spec, drives, params, batch)
}

fn append_line(journal: &mut std::fs::File, path: &Path, rec: &BatchRecord) -> Result<(), TunerError> {
    let mut line = serde_json::to_string(rec).map_err(|e| TunerError::Encode {
        path: path.to_path_buf(),
        what: format!("batch {}", rec.batch),
        msg: e.to_string(),
    })?;
    line.push('\n');
    journal.write_all(line.as_bytes()).map_err(|e| TunerError::io(path, e))?;
    journal.flush().map_err(|e| TunerError::io(path, e))?;
    journal.sync_data().map_err(|e| TunerError::io(path, e))
}

/// Where one shard stands.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ShardStatus {
    pub index: usize,
    /// Candidates it should hold (an island: its budget plus the base).
    pub assigned: u64,
    /// Distinct candidates its journal holds.
    pub done: u64,
    /// Journal entries of a candidate already seen (a requeued task that wrote it again).
    pub duplicates: u64,
    /// Whether its journal exists.
    pub present: bool,
    /// Everything it should evaluate is in its journal.
    pub complete: bool,
}

impl ShardStatus {
    pub fn missing(&self) -> u64 {
        self.assigned.saturating_sub(self.done)
    }
}

/// A shard the merge cannot do without.
#[derive(Clone, Debug, PartialEq)]
pub struct MissingShard {
    pub index: usize,
    pub present: bool,
    pub missing: u64,
    pub assigned: u64,
}

pub(crate) fn describe_incomplete(out_dir: &Path, count: usize, missing: &[MissingShard]) -> String {
    let list: Vec<String> = missing
        .iter()
        .map(|m| {
            format!(
                "shard {} ({}{} of its {} candidates missing)",
                m.index,
                if m.present { "" } else { "no journal, " },
                m.missing,
                m.assigned
            )
        })
        .collect();
    format!(
        "{}: {} of {count} shards are incomplete: {}; run them (`egi tune … --shard I/{count}`, or let their array tasks finish), or merge what is there with --partial",
        out_dir.display(),
        missing.len(),
        list.join(", ")
    )
}

/// One island's part of a merged CMA-ES sweep.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IslandRow {
    pub island: usize,
    pub seed: u64,
    /// Search candidates it evaluated, and their ids in the merged sweep (first..=last).
    pub candidates: u64,
    pub first_id: u64,
    /// Its best search candidate (id in the merged sweep) and score (+∞ if none finite).
    pub best_id: Option<u64>,
    pub best_score: f64,
    pub complete: bool,
}

/// What the merge did, besides the sweep's own report.
#[derive(Clone, Debug, Serialize)]
pub struct MergeReport {
    pub sweep: SweepReport,
    pub mode: ShardMode,
    pub shards: Vec<ShardStatus>,
    /// Journal entries counted once although written more than once.
    pub duplicates: u64,
    /// Candidates no shard evaluated (only with `partial`; they score +∞ with a reason).
    pub missing: u64,
    pub islands: Vec<IslandRow>,
}

impl MergeReport {
    /// Lines for the terminal, before the sweep's own summary.
    pub fn summary(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let done: u64 = self.shards.iter().map(|x| x.done).sum();
        let _ = writeln!(
            s,
            "merged {} shards ({}): {done} candidates from their journals, {} duplicate journal entries counted once{}",
            self.shards.len(),
            match self.mode {
                ShardMode::Partition => "partition",
                ShardMode::Islands => "CMA-ES islands",
            },
            self.duplicates,
            if self.missing > 0 { format!(", {} candidates missing (--partial)", self.missing) } else { String::new() }
        );
        if !self.islands.is_empty() {
            for r in &self.islands {
                let _ = writeln!(
                    s,
                    "island {} (seed {}): {} candidates, best {}",
                    r.island,
                    r.seed,
                    r.candidates,
                    r.best_id.map_or("none finite".into(), |id| format!("{:.6} (candidate {id})", r.best_score))
                );
            }
            if let Some(sp) = island_spread(&self.islands) {
                let _ = writeln!(s, "{sp}");
            }
        }
        s
    }
}

/// The spread of the islands' best scores, in words.
fn island_spread(rows: &[IslandRow]) -> Option<String> {
    let mut b: Vec<f64> = rows.iter().map(|r| r.best_score).filter(|v| v.is_finite()).collect();
    if b.len() < 2 {
        return None;
    }
    b.sort_by(f64::total_cmp);
    let (lo, hi) = (b[0], b[b.len() - 1]);
    let med = if b.len() % 2 == 1 { b[b.len() / 2] } else { 0.5 * (b[b.len() / 2 - 1] + b[b.len() / 2]) };
    Some(format!(
        "islands' best scores: min {lo:.6}, median {med:.6}, max {hi:.6} (max − min = {:.2} % of the min)",
        (hi - lo) / lo.abs().max(f64::MIN_POSITIVE) * 100.0
    ))
}

struct Collected {
    statuses: Vec<ShardStatus>,
    duplicates: u64,
    /// Partition: id → per-drive results (the first entry of each id).
    results: BTreeMap<u64, Vec<DriveScore>>,
    /// Islands: per island, its base results and its search (candidate values, results).
    islands: Vec<Option<IslandData>>,
}

struct IslandData {
    base: Option<Vec<DriveScore>>,
    search: Vec<(Vec<f64>, Vec<DriveScore>)>,
    complete: bool,
    seed: u64,
}

fn collect(rec: &ShardedSweep, out_dir: &Path) -> Result<Collected, TunerError> {
    let spec = &rec.spec;
    let train = &spec.train_drives;
    let mut c = Collected { statuses: Vec::new(), duplicates: 0, results: BTreeMap::new(), islands: Vec::new() };
    match rec.mode {
        ShardMode::Partition => {
            let (base, batches) = partition_batches(spec);
            let expected: BTreeMap<u64, &JournalCandidate> =
                std::iter::once(&base).chain(batches.iter().flatten()).map(|c| (c.id, c)).collect();
            for i in 0..rec.count {
                let path = shard_dir(out_dir, i).join(JOURNAL_FILE);
                let assigned = expected.keys().filter(|id| **id % rec.count as u64 == i as u64).count() as u64;
                let present = path.exists();
                let mut seen = 0u64;
                let mut dups = 0u64;
                for (line, r) in read_journal_with(&path, false)? {
                    check_record(&r, &expected, train, &path, line)?;
                    for (cand, res) in r.candidates.into_iter().zip(r.results) {
                        match c.results.entry(cand.id) {
                            std::collections::btree_map::Entry::Occupied(first) => {
                                dups += 1;
                                if *first.get() != res {
                                    tracing::warn!(
                                        "{}:{line}: candidate {} was evaluated twice with different results; the first is kept",
                                        path.display(),
                                        cand.id
                                    );
                                }
                            }
                            std::collections::btree_map::Entry::Vacant(slot) => {
                                if cand.id % rec.count as u64 == i as u64 {
                                    seen += 1;
                                }
                                slot.insert(res);
                            }
                        }
                    }
                }
                c.duplicates += dups;
                c.statuses.push(ShardStatus {
                    index: i,
                    assigned,
                    done: seen,
                    duplicates: dups,
                    present,
                    complete: seen == assigned,
                });
            }
        }
        ShardMode::Islands => {
            for i in 0..rec.count {
                let shard = Shard { index: i, count: rec.count };
                let ispec = island_spec(spec, shard)?;
                let dir = shard_dir(out_dir, i);
                let path = dir.join(JOURNAL_FILE);
                let budget = island_budget(
                    match spec.strategy {
                        StrategySpec::Cmaes { candidates, .. } => candidates,
                        _ => 0,
                    },
                    shard,
                ) as u64;
                let present = path.exists();
                let finished = std::fs::read_to_string(dir.join(STATE_FILE))
                    .ok()
                    .and_then(|t| serde_json::from_str::<StateFile>(&t).ok())
                    .is_some_and(|s| s.finished);
                let mut data = IslandData { base: None, search: Vec::new(), complete: finished, seed: ispec.seed };
                for (line, r) in read_journal_with(&path, false)? {
                    if r.drives != *train || r.results.len() != r.candidates.len() {
                        return Err(TunerError::Journal {
                            path: path.clone(),
                            line,
                            msg: "not a batch of this sweep's train drives".into(),
                        });
                    }
                    match r.phase {
                        Phase::Base => data.base = r.results.into_iter().next(),
                        Phase::Search => data.search.extend(r.candidates.into_iter().map(|c| c.values).zip(r.results)),
                        _ => {}
                    }
                }
                let done = data.search.len() as u64 + u64::from(data.base.is_some());
                c.statuses.push(ShardStatus {
                    index: i,
                    assigned: if finished { done } else { budget + 1 },
                    done,
                    duplicates: 0,
                    present,
                    complete: finished,
                });
                c.islands.push(present.then_some(data));
            }
        }
    }
    Ok(c)
}

/// Where every shard of the sweep in `out_dir` stands (for a progress line or the merge).
pub fn shard_status(out_dir: &Path) -> Result<Vec<ShardStatus>, TunerError> {
    let rec = read_sharded(out_dir)?;
    Ok(collect(&rec, out_dir)?.statuses)
}

/// Merge the shards of the sweep in `out_dir` into what an unsharded sweep writes there
/// (`leaderboard.csv/json`, `best.toml`, `sensitivity.csv`, `recheck.csv`, `journal.jsonl`,
/// `sweep_state.json`), running τ refinement, sensitivity, validation and the re-check on
/// `backend` (and `reference`). `spec`, when given (the merge process's own, built from the
/// same arguments), is checked against the recorded one, drive hashes included.
///
/// An incomplete set of shards is an error naming each shard and how many candidates it lacks,
/// and nothing is written, unless `partial`: then the missing candidates score +∞ with the
/// reason "not evaluated". A merge that is killed resumes from `out_dir/journal.jsonl`.
pub fn merge_shards(
    backend: &mut dyn Backend,
    reference: Option<&mut dyn Backend>,
    spec: Option<&SweepSpec>,
    out_dir: &Path,
    partial: bool,
) -> Result<MergeReport, TunerError> {
    let rec = read_sharded(out_dir)?;
    if let Some(s) = spec {
        check_same(&rec, s, None, &sharded_path(out_dir))?;
    }
    let col = collect(&rec, out_dir)?;
    let incomplete: Vec<MissingShard> = col
        .statuses
        .iter()
        .filter(|s| !s.complete)
        .map(|s| MissingShard { index: s.index, present: s.present, missing: s.missing(), assigned: s.assigned })
        .collect();
    if !incomplete.is_empty() && !partial {
        return Err(TunerError::ShardsIncomplete {
            out_dir: out_dir.to_path_buf(),
            count: rec.count,
            missing: incomplete,
        });
    }
    let train = rec.spec.train_drives.clone();
    let placeholder = |why: String| -> Vec<DriveScore> {
        train
            .iter()
            .map(|_| DriveScore {
                score: None,
                reason: Some(why.clone()),
                diverged: false,
                summary: MetricSummary::default(),
                ..DriveScore::default()
            })
            .collect()
    };
    let mut merged = rec.spec.clone();
    let mut lines: Vec<BatchRecord> = Vec::new();
    let mut missing = 0u64;
    let mut islands = Vec::new();
    match rec.mode {
        ShardMode::Partition => {
            let (base, batches) = partition_batches(&rec.spec);
            let mut take = |c: &JournalCandidate| -> Vec<DriveScore> {
                col.results.get(&c.id).cloned().unwrap_or_else(|| {
                    missing += 1;
                    placeholder(format!(
                        "not evaluated: shard {} of {} did not finish it (merged with --partial)",
                        c.id % rec.count as u64,
                        rec.count
                    ))
                })
            };
            let base_res = take(&base);
            lines.push(BatchRecord {
                batch: 0,
                phase: Phase::Base,
                reference: false,
                drives: train.clone(),
                candidates: vec![base],
                results: vec![base_res],
            });
            for b in batches {
                let results = b.iter().map(&mut take).collect();
                lines.push(BatchRecord {
                    batch: lines.len() as u64,
                    phase: Phase::Search,
                    reference: false,
                    drives: train.clone(),
                    candidates: b,
                    results,
                });
            }
        }
        ShardMode::Islands => {
            let base_res = col.islands.iter().flatten().find_map(|d| d.base.clone()).unwrap_or_else(|| {
                missing += 1;
                placeholder("not evaluated: no island evaluated the base (merged with --partial)".into())
            });
            let base_vals = rec.spec.space.read(&rec.spec.base);
            lines.push(BatchRecord {
                batch: 0,
                phase: Phase::Base,
                reference: false,
                drives: train.clone(),
                candidates: vec![JournalCandidate { id: 0, base: true, values: base_vals }],
                results: vec![base_res],
            });
            let mut points: Vec<Vec<f64>> = Vec::new();
            let mut results: Vec<Vec<DriveScore>> = Vec::new();
            for (i, d) in col.islands.iter().enumerate() {
                let first_id = points.len() as u64 + 1;
                let (n, best, seed, complete) = match d {
                    Some(d) => {
                        let best = d
                            .search
                            .iter()
                            .enumerate()
                            .map(|(k, (_, r))| (first_id + k as u64, Objective::combine(r, &train).0))
                            .filter(|(_, s)| s.is_finite())
                            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
                        points.extend(d.search.iter().map(|(v, _)| v.clone()));
                        results.extend(d.search.iter().map(|(_, r)| r.clone()));
                        (d.search.len() as u64, best, d.seed, d.complete)
                    }
                    None => (0, None, island_seed(rec.spec.seed, i), false),
                };
                islands.push(IslandRow {
                    island: i,
                    seed,
                    candidates: n,
                    first_id,
                    best_id: best.map(|b| b.0),
                    best_score: best.map_or(f64::INFINITY, |b| b.1),
                    complete,
                });
            }
            if points.is_empty() {
                return Err(TunerError::Spec(format!("{}: no island has evaluated anything", out_dir.display())));
            }
            let mut id = 1u64;
            for (pc, rc) in points.chunks(rec.spec.batch_size).zip(results.chunks(rec.spec.batch_size)) {
                let cands = pc
                    .iter()
                    .map(|v| {
                        let c = JournalCandidate { id, base: false, values: v.clone() };
                        id += 1;
                        c
                    })
                    .collect();
                lines.push(BatchRecord {
                    batch: lines.len() as u64,
                    phase: Phase::Search,
                    reference: false,
                    drives: train.clone(),
                    candidates: cands,
                    results: rc.to_vec(),
                });
            }
            merged.given_search = Some(points);
        }
    }
    write_prefix(&merged, &lines, out_dir, rec.count)?;
    let report = sweep::resume_sweep(backend, reference, out_dir)?;
    if !islands.is_empty() {
        write_islands(out_dir, &islands)?;
    }
    Ok(MergeReport {
        sweep: report,
        mode: rec.mode,
        shards: col.statuses,
        duplicates: col.duplicates,
        missing,
        islands,
    })
}

/// `out_dir/journal.jsonl` and `sweep_state.json` as the unsharded sweep would have them after
/// its search phase. A journal that already starts with these lines (a merge killed during
/// its follow-up stages) is kept, so that the merge resumes; any other is replaced.
fn write_prefix(spec: &SweepSpec, lines: &[BatchRecord], out_dir: &Path, count: usize) -> Result<(), TunerError> {
    let jpath = out_dir.join(JOURNAL_FILE);
    let mut text = String::new();
    for r in lines {
        text.push_str(&serde_json::to_string(r).map_err(|e| TunerError::Encode {
            path: jpath.clone(),
            what: format!("batch {}", r.batch),
            msg: e.to_string(),
        })?);
        text.push('\n');
    }
    let spath = out_dir.join(STATE_FILE);
    let same_spec = std::fs::read_to_string(&spath)
        .ok()
        .and_then(|t| serde_json::from_str::<StateFile>(&t).ok())
        .is_some_and(|s| s.spec == *spec);
    let existing = std::fs::read_to_string(&jpath).unwrap_or_default();
    if same_spec && existing.starts_with(&text) {
        tracing::info!("{}: resuming an earlier merge", out_dir.display());
        return Ok(());
    }
    let tmp = out_dir.join(format!("{JOURNAL_FILE}.tmp"));
    let mut f = std::fs::File::create(&tmp).map_err(|e| TunerError::io(&tmp, e))?;
    f.write_all(text.as_bytes()).map_err(|e| TunerError::io(&tmp, e))?;
    f.sync_data().map_err(|e| TunerError::io(&tmp, e))?;
    std::fs::rename(&tmp, &jpath).map_err(|e| TunerError::io(&jpath, e))?;
    let st = StateFile {
        version: STATE_FILE_VERSION,
        spec: spec.clone(),
        finished: false,
        batches_done: lines.len() as u64,
        candidates_done: lines.iter().map(|l| l.candidates.len() as u64).sum(),
        phase: Phase::Search,
        strategy_state: serde_json::json!({ "merged_shards": count }),
        backend: String::new(),
    };
    let st_text = serde_json::to_string_pretty(&st).map_err(|e| TunerError::Encode {
        path: spath.clone(),
        what: "sweep state".into(),
        msg: e.to_string(),
    })?;
    let tmp = out_dir.join(format!("{STATE_FILE}.tmp"));
    std::fs::write(&tmp, st_text).map_err(|e| TunerError::io(&tmp, e))?;
    std::fs::rename(&tmp, &spath).map_err(|e| TunerError::io(&spath, e))
}

fn write_islands(out_dir: &Path, rows: &[IslandRow]) -> Result<(), TunerError> {
    let path = out_dir.join(ISLANDS_FILE);
    let mut s = String::from("island,seed,candidates,first_id,best_id,best_score,complete\n");
    for r in rows {
        s.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            r.island,
            r.seed,
            r.candidates,
            r.first_id,
            r.best_id.map_or(String::new(), |b| b.to_string()),
            if r.best_score.is_finite() { r.best_score.to_string() } else { "inf".into() },
            r.complete
        ));
    }
    std::fs::write(&path, s).map_err(|e| TunerError::io(&path, e))
}
