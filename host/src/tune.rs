//! `egi tune`: build the backend, run the tuner's sweep over the drives, and report the best
//! parameters, the recovered IMU delay and the paper-style accuracy table of the best config
//! (re-run on the CPU reference) against the spec-sheet config.

use std::path::PathBuf;

use egi_drive_io::load::LoadedDrive;
use egi_kernels::FilterParams;
use egi_runner::eval::{self, EvalReport};
use egi_runner::replay::{replay, Replay, ReplayBackend};
use egi_runner::run::{run_with_trajectory, PrepareError, PreparedDrive, RunOptions};
use egi_tuner::backend::Scoring;
use egi_tuner::objective::Objective;
use egi_tuner::output::Leaderboard;
use egi_tuner::space::SearchSpace;
use egi_tuner::strategy::StrategyKind;
use egi_tuner::sweep::{self, DriveInfo, SensitivitySpec, SweepReport, SweepSpec, TauRefine};

use egi_runner::cpu::CpuBackend;
use egi_runner::smoothed_backend::SmoothedCpuBackend;

/// Which backend evaluates the candidates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BackendChoice {
    /// A hardware GPU, else lavapipe, else the CPU.
    Auto,
    Gpu,
    Software,
    Cpu,
}

impl std::str::FromStr for BackendChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Self::Auto),
            "gpu" => Ok(Self::Gpu),
            "software" | "lavapipe" => Ok(Self::Software),
            "cpu" => Ok(Self::Cpu),
            _ => Err(format!("unknown backend {s:?} (auto, gpu, software, cpu)")),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum TuneError {
    /// The cause in the message (not a chained source: the chain would say it again).
    #[error("drive {name}: {error}")]
    Prepare { name: String, error: PrepareError },
    #[error(transparent)]
    Tuner(#[from] egi_tuner::TunerError),
    #[error("{0}")]
    Config(String),
    #[error("backend: {0}")]
    Backend(String),
    #[error("drive {0} has no truth; use a no-truth objective (nll, nis, outage) or give --truth")]
    NoTruth(String),
}

/// A validated `egi tune` configuration.
pub struct TuneConfig {
    pub train: Vec<LoadedDrive>,
    pub validation: Vec<LoadedDrive>,
    /// None = the built-in default space around the base.
    pub space: Option<SearchSpace>,
    /// The strategy, made into its spec once the space's dimension is known.
    pub strategy: StrategyKind,
    pub candidates: usize,
    pub objective: Objective,
    pub backend: BackendChoice,
    /// Options of the wgpu backends (the adapter is the backend choice's).
    pub gpu: egi_gpu::GpuOptions,
    pub seed: u64,
    pub out_dir: PathBuf,
    pub progress: bool,
    /// τ refinement steps (ms); the default is `TauRefine::default().steps_ms`.
    pub tau_steps_ms: Vec<f64>,
    pub resume: bool,
    /// Artificial outages for the `outage` objective (None = [`DEFAULT_OUTAGE_PLAN`]).
    pub outage: Option<egi_kernels::outage::OutagePlan>,
    /// Score the candidates by their smoothed solution (`egi tune --smoothed`, the CPU
    /// smoother: `smoothed_backend`) instead of the forward (real-time) one.
    pub smoothed: bool,
    /// Outage objectives: phases of the outage plan (`SweepSpec::outage_phases`; 0 = enough
    /// to cover the drive, 1 = the plan alone without a held-out score).
    pub outage_phases: usize,
    /// With held-out phases: how the result is picked within the fitting score's noise
    /// (`SweepSpec::pick_rule`; default: the band's candidate closest to the base config).
    pub pick_rule: egi_tuner::select::PickRule,
    /// Truth objectives: cut each drive's truth span into this many time blocks, even ones
    /// fitted and odd ones held out (`EvalOptions::time_blocks`); None = [`DEFAULT_TIME_BLOCKS`]
    /// for an objective whose every term compares with truth, else none; 0 = no held-out score.
    pub time_blocks: Option<u32>,
    /// How many train drives to hold out whole (`SweepSpec::holdout_drives`, positions 1, 3,
    /// 5, … then 2, 4, … of the train list): None or 0 = none (off by default: not yet shown
    /// to tune better than time blocks within each drive, BENCHMARKS.md, "held-out drives").
    pub holdout_drives: Option<usize>,
}

/// The train positions of `k` held-out drives: 1, 3, 5, … then 2, 4, … (never the first).
pub fn holdout_positions(train: usize, k: usize) -> Vec<usize> {
    let order = (1..train).step_by(2).chain((2..train).step_by(2));
    let mut v: Vec<usize> = order.take(k).collect();
    v.sort();
    v
}

/// Time blocks of a truth objective when none are given: 6 fitted and 6 held out, the fewest
/// the tuner judges candidates by (`select::MIN_WINDOWS` of each).
pub const DEFAULT_TIME_BLOCKS: u32 = 12;

/// The `outage` objective's windows when none are given: 10 s without GNSS every 60 s, from
/// 90 s after the first IMU sample (past a static alignment of up to a minute).
pub const DEFAULT_OUTAGE_PLAN: egi_kernels::outage::OutagePlan =
    egi_kernels::outage::OutagePlan { period_s: 60.0, length_s: 10.0, start_after_s: 90.0 };

/// The outage plan of the `--outage-period-s`, `--outage-length-s`, `--outage-start-s` flags
/// (`egi run` and `egi tune`): None when none is given, else the default plan with the given
/// ones over it, validated (the message names the flag).
pub fn outage_plan_from_flags(
    period_s: Option<f64>,
    length_s: Option<f64>,
    start_s: Option<f64>,
) -> Result<Option<egi_kernels::outage::OutagePlan>, String> {
    if period_s.is_none() && length_s.is_none() && start_s.is_none() {
        return Ok(None);
    }
    let d = DEFAULT_OUTAGE_PLAN;
    let plan = egi_kernels::outage::OutagePlan {
        period_s: period_s.unwrap_or(d.period_s),
        length_s: length_s.unwrap_or(d.length_s),
        start_after_s: start_s.unwrap_or(d.start_after_s),
    };
    plan.validate().map_err(|e| {
        format!("--outage-period-s/--outage-length-s/--outage-start-s: need 0 < LENGTH < PERIOD and START ≥ 0 ({e})")
    })?;
    Ok(Some(plan))
}

/// What `egi tune` prints.
pub struct TuneOutcome {
    pub report: SweepReport,
    pub backend: String,
    pub backend_reason: String,
    pub best: FilterParams,
    pub base: FilterParams,
    pub best_accuracy: Option<EvalReport>,
    pub base_accuracy: Option<EvalReport>,
    pub true_delay_ms: Option<f64>,
    pub init_notes: Vec<String>,
    /// What the objective scores on each drive (the outage objective: how many windows).
    pub objective_notes: Vec<String>,
    /// The space that was searched (for mapping leaderboard rows back to parameters).
    pub space: SearchSpace,
    /// Every candidate, as written to `leaderboard.json`.
    pub leaderboard: Leaderboard,
    /// The first train drive as prepared for the candidates (for replays).
    pub train0: PreparedDrive,
    /// Recorded drive, τ tuned: the tuner's τ beside the GNSS-referenced estimate.
    pub tau_check: Option<TauCheck>,
    /// The backend that ran the sweep, kept for the top-k replay (drive 0 = `train0`).
    pub replayer: Box<dyn ReplayBackend>,
    /// Which solution the scores (and `best_accuracy`, `base_accuracy`) are of.
    pub scoring: Scoring,
}

impl TuneOutcome {
    /// The `k` best distinct candidates, each with a label, as filter parameters: the sweep's
    /// pick first (with held-out phases or time blocks the pick rule's, not necessarily the
    /// lowest score), then the leaderboard's order; diverged ones and the base config excluded.
    pub fn top_k(&self, k: usize) -> Vec<(String, FilterParams)> {
        let mut out: Vec<(String, FilterParams)> = Vec::new();
        let picked = self.leaderboard.entries.iter().filter(|e| e.id == self.report.best.id);
        for e in picked.chain(self.leaderboard.entries.iter().filter(|e| e.id != self.report.best.id)) {
            if out.len() >= k {
                break;
            }
            if e.base || e.diverged || !e.score.is_some_and(f64::is_finite) || e.params.len() != self.space.len() {
                continue;
            }
            let values: Vec<f64> = e.params.iter().map(|p| p.1).collect();
            let p = self.space.apply(&self.base, &values);
            if out.iter().any(|(_, q)| *q == p) {
                continue;
            }
            out.push((format!("best #{} (candidate {}, score {:.4})", out.len() + 1, e.id, e.score.unwrap()), p));
        }
        out
    }

    /// Replay the `k` best candidates and the base config over the first train drive, a
    /// sample every `every_n` used IMU steps (best first, base last), on the backend that ran
    /// the sweep: the CPU reference re-runs them, a wgpu backend records their trajectories
    /// in the kernel. Returns the replays and where they came from; should the GPU fail
    /// (device loss), the CPU reference replays them and the source says so.
    pub fn replay_best(&mut self, k: usize, every_n: usize) -> (Vec<Replay>, String) {
        use rayon::prelude::*;
        let mut jobs = self.top_k(k);
        jobs.push(("base config".to_string(), self.base));
        match self.replayer.replays(0, &jobs, every_n) {
            Ok(r) => (r, self.replayer.replay_source()),
            Err(e) => {
                tracing::warn!("replays on {} failed ({e}); replaying on the CPU reference", self.backend);
                let r = jobs.par_iter().map(|(label, p)| replay(&self.train0, p, label, every_n)).collect();
                (r, format!("CPU reference ({} failed: {e})", self.backend))
            }
        }
    }
}

/// Everything candidates share: prepared drives (the alignment span found with the base
/// config; each candidate aligns over it with its own IMU noise: `PreparedDrive::init_for`).
fn prepare(drives: &[LoadedDrive]) -> Result<Vec<PreparedDrive>, TuneError> {
    drives
        .iter()
        .map(|d| {
            PreparedDrive::new(&d.drive, &d.base, &d.init)
                .map_err(|error| TuneError::Prepare { name: d.name.clone(), error })
        })
        .collect()
}

/// A boxed backend with the reason it was chosen. The choice names the adapter (`gpu`:
/// hardware, `software`: lavapipe, `auto`: hardware, else the CPU); `gpu` gives the rest of
/// the wgpu options (precision, layout, workgroup sizes).
///
/// `Scoring::Smoothed` (`--smoothed`) takes the CPU smoother with `auto` and `cpu`; a wgpu
/// backend cannot smooth, and asking for one is an error that names the flag.
pub fn build_backend(
    choice: BackendChoice,
    gpu: &egi_gpu::GpuOptions,
    drives: Vec<PreparedDrive>,
    run: RunOptions,
    scoring: Scoring,
) -> Result<(Box<dyn ReplayBackend>, String), TuneError> {
    if scoring == Scoring::Smoothed {
        return match choice {
            BackendChoice::Cpu | BackendChoice::Auto => Ok((
                Box::new(SmoothedCpuBackend::new(drives, run)),
                format!(
                    "--smoothed: the smoother runs on the CPU only ({})",
                    if choice == BackendChoice::Cpu { "--backend cpu" } else { "auto" }
                ),
            )),
            BackendChoice::Gpu | BackendChoice::Software => Err(TuneError::Config(format!(
                "--smoothed scores the smoothed solution, which only the CPU backend computes; --backend {} cannot (use --backend cpu or auto, or drop --smoothed)",
                if choice == BackendChoice::Gpu { "gpu" } else { "software" }
            ))),
        };
    }
    let cpu = |why: String| -> (Box<dyn ReplayBackend>, String) {
        (Box::new(CpuBackend::new(drives.clone(), run.clone())), why)
    };
    let gpu = |pref| egi_gpu::gpu_backend::GpuBackend::new(&gpu.on(pref), drives.clone(), run.clone());
    match choice {
        BackendChoice::Cpu => Ok(cpu("--backend cpu".into())),
        BackendChoice::Gpu => gpu(egi_gpu::AdapterPreference::Hardware)
            .map(|b| {
                let why = b.reason();
                (Box::new(b) as Box<dyn ReplayBackend>, why)
            })
            .map_err(|e| TuneError::Backend(e.to_string())),
        BackendChoice::Software => gpu(egi_gpu::AdapterPreference::Software)
            .map(|b| {
                let why = b.reason();
                (Box::new(b) as Box<dyn ReplayBackend>, why)
            })
            .map_err(|e| TuneError::Backend(e.to_string())),
        BackendChoice::Auto => match gpu(egi_gpu::AdapterPreference::Hardware) {
            Ok(b) => {
                let why = format!("auto: hardware GPU found ({})", b.reason());
                Ok((Box::new(b), why))
            }
            // lavapipe runs the WGSL on the same CPU cores through LLVM, measured 25-50×
            // slower than the native CPU reference (BENCHMARKS.md): auto takes the faster one
            Err(e) => Ok(cpu(format!(
                "auto: no hardware GPU ({e}); Mesa's lavapipe would run the same WGSL on these CPU cores far slower than the native CPU reference, so auto takes the CPU (--backend software forces lavapipe)"
            ))),
        },
    }
}

/// The backend of `cfg`'s sweep ([`build_backend`]): every backend scores every objective
/// (the wgpu kernels measure each outage window's maximum drift as the CPU ones do).
fn tune_backend(
    cfg: &TuneConfig,
    drives: Vec<PreparedDrive>,
    run: RunOptions,
) -> Result<(Box<dyn ReplayBackend>, String), TuneError> {
    build_backend(cfg.backend, &cfg.gpu, drives, run, scoring_of(cfg))
}

/// The tuner's built-in space around `base`, with one GNSS σ scale per solution type that
/// the train drives hold when they hold more than one (trusting RTK-fixed and distrusting float
/// fixes is the most valuable thing a user can tune on mixed drives).
pub fn default_space(base: &FilterParams, train: &[LoadedDrive]) -> SearchSpace {
    use egi_kernels::SolutionType;
    use egi_tuner::{ParamId, ParamSpec, Scale};
    let space = SearchSpace::default_for(base);
    let mut present = [false; SolutionType::COUNT];
    for d in train {
        for f in &d.drive.gnss {
            present[f.solution.index()] = true;
        }
    }
    if present.iter().filter(|p| **p).count() < 2 {
        return space;
    }
    let mut params: Vec<ParamSpec> = space.params().iter().filter(|p| p.id != ParamId::GnssStdScale).cloned().collect();
    for (t, id) in [
        (SolutionType::RtkFixed, ParamId::GnssStdScaleRtkFixed),
        (SolutionType::RtkFloat, ParamId::GnssStdScaleRtkFloat),
        (SolutionType::Dgnss, ParamId::GnssStdScaleDgnss),
        (SolutionType::Single, ParamId::GnssStdScaleSingle),
    ] {
        if present[t.index()] {
            let g = base.updates.gnss_std_scale[t.index()];
            let g = if g.is_finite() && g > 0.0 { g } else { 1.0 };
            params.push(ParamSpec::free(id, g * 0.3, g * 10.0, Scale::Log));
        }
    }
    SearchSpace::new(params).unwrap_or(space)
}

/// The IMU-delay range of a recorded drive's default space: loggers with their own clock lag
/// by tens to hundreds of ms, so the range comes from the GNSS-referenced estimate
/// (`calib::gnss_sync`). A confident estimate (σ ≤ 15 ms, peak correlation ≥ 0.5) becomes the
/// base's τ, searched over ± max(4σ, 30 ms): the outage and RMSE objectives hardly feel τ, so a
/// wide range leaves it to chance. A weak one gives a range from 0 to it with 100 ms to spare
/// (the course rate carries the vehicle's own dynamics: sideslip, a walker turning before the
/// path); none gives ±250 ms. Returns the range, the base τ (ms) if any, and what was done.
pub fn recorded_tau_range_ms(d: &LoadedDrive) -> ([f64; 2], Option<f64>, String) {
    use egi_calib::gnss_sync::{estimate_delay_gnss, GnssSyncOptions};
    let opts = GnssSyncOptions { lever_arm_body_m: d.base.lever_arm_body_m, ..GnssSyncOptions::default() };
    match estimate_delay_gnss(&d.drive.imu, &d.drive.gnss, &opts) {
        Ok(r) if r.delay_std_ms <= 15.0 && r.peak_corr >= 0.5 => {
            let half = (4.0 * r.delay_std_ms).max(30.0);
            let (lo, hi) = (r.delay_ms - half, r.delay_ms + half);
            (
                [lo, hi],
                Some(r.delay_ms),
                format!(
                    "τ: base {:.1} ms from the GNSS course-rate estimate ({:.1} ± {:.1} ms, peak correlation {:.2}) of {}, searched over {lo:.0} .. {hi:.0} ms",
                    r.delay_ms, r.delay_ms, r.delay_std_ms, r.peak_corr, d.name
                ),
            )
        }
        Ok(r) => {
            let half = (4.0 * r.delay_std_ms).max(100.0);
            let (lo, hi) = ((r.delay_ms.min(0.0) - half).max(-1000.0), (r.delay_ms.max(0.0) + half).min(1000.0));
            (
                [lo, hi],
                None,
                format!(
                    "τ searched over {lo:.0} .. {hi:.0} ms: from 0 to the weak GNSS course-rate estimate {:.1} ± {:.1} ms (peak correlation {:.2}) of {}, with a margin",
                    r.delay_ms, r.delay_std_ms, r.peak_corr, d.name
                ),
            )
        }
        Err(e) => (
            [-250.0, 250.0],
            None,
            format!("τ searched over −250 .. 250 ms (a logger clock; no GNSS course-rate estimate on {}: {e})", d.name),
        ),
    }
}

/// The tuner's IMU time offset beside the GNSS-referenced estimate of the same drive
/// (`egi sync --reference gnss`, `calib::gnss_sync`), each with a one-σ uncertainty, ms.
#[derive(Clone, Debug, PartialEq)]
pub struct TauCheck {
    pub tuner_ms: f64,
    pub tuner_std_ms: f64,
    pub sync_ms: f64,
    pub sync_std_ms: f64,
    pub sync_peak_corr: f64,
    /// |tuner − sync| > 2·√(σ_tuner² + σ_sync²).
    pub disagree: bool,
}

impl TauCheck {
    pub fn new(tuner_ms: f64, tuner_std_ms: f64, sync_ms: f64, sync_std_ms: f64, sync_peak_corr: f64) -> Self {
        let combined = tuner_std_ms.hypot(sync_std_ms);
        let disagree = (tuner_ms - sync_ms).abs() > TAU_CHECK_SIGMAS * combined;
        TauCheck { tuner_ms, tuner_std_ms, sync_ms, sync_std_ms, sync_peak_corr, disagree }
    }

    /// One line: both values, whether they agree, and which one best.toml holds.
    pub fn text(&self) -> String {
        let both = format!(
            "the tuner's τ {:.1} ± {:.1} ms, `egi sync --reference gnss` {:.1} ± {:.1} ms (peak correlation {:.2})",
            self.tuner_ms, self.tuner_std_ms, self.sync_ms, self.sync_std_ms, self.sync_peak_corr
        );
        let d = self.tuner_ms - self.sync_ms;
        let combined = self.tuner_std_ms.hypot(self.sync_std_ms);
        if self.disagree {
            format!(
                "τ disagreement: {both} differ by {d:+.1} ms, more than {TAU_CHECK_SIGMAS:.0} × their combined σ {combined:.1} ms; best.toml holds the tuner's {:.1} ms",
                self.tuner_ms
            )
        } else {
            format!("τ check: {both} agree (difference {d:+.1} ms, combined σ {combined:.1} ms); best.toml holds the tuner's")
        }
    }

    pub fn to_file(&self) -> egi_tuner::config::TauCheckFile {
        egi_tuner::config::TauCheckFile {
            tuner_ms: self.tuner_ms,
            tuner_std_ms: self.tuner_std_ms,
            gnss_sync_ms: self.sync_ms,
            gnss_sync_std_ms: self.sync_std_ms,
            agree: !self.disagree,
            held: "tuner".into(),
        }
    }
}

/// How many combined σ the tuner's τ and the GNSS-referenced one may differ by (≈ 95 %).
pub const TAU_CHECK_SIGMAS: f64 = 2.0;

/// The uncertainty of the tuner's τ from its score's spread over τ: the candidates of the
/// leaderboard that differ from the best only in τ (the τ refinement's), and among them the
/// farthest τ whose score is within the score's noise of the best (its standard error where the
/// objective has one, else 0.1 % of the score: what the pick among candidates cannot tell
/// apart); never below the finest τ step tried. When the best is off the τ refinement's line
/// (a sensitivity probe moved it), the spread around the refinement's best. `None` without
/// such candidates.
pub fn tuner_tau_std_ms(lb: &Leaderboard, best_id: u64, score_se: Option<f64>) -> Option<f64> {
    let best = lb.entries.iter().find(|e| e.id == best_id)?;
    tau_spread_ms(lb, best, score_se).or_else(|| {
        // the best moved off the τ refinement's line (a sensitivity probe along another
        // parameter won): the spread along the refinement's own best
        let tau_best = lb
            .entries
            .iter()
            .filter(|e| e.phase == egi_tuner::Phase::Tau && e.score.is_some())
            .min_by(|a, b| a.score_or_inf().total_cmp(&b.score_or_inf()))?;
        tau_spread_ms(lb, tau_best, score_se)
    })
}

/// The spread of τ among the candidates that differ from `center` only in τ (see
/// [`tuner_tau_std_ms`]); `None` with fewer than two such τ.
fn tau_spread_ms(lb: &Leaderboard, center: &egi_tuner::LeaderboardEntry, score_se: Option<f64>) -> Option<f64> {
    let tau_name = egi_tuner::ParamId::ImuTimeOffsetMs.name();
    let best_score = center.score?;
    let ti = center.params.iter().position(|(n, _)| n == tau_name)?;
    let tau_b = center.params[ti].1;
    let same_but_tau = |e: &&egi_tuner::LeaderboardEntry| {
        e.params.len() == center.params.len()
            && e.params
                .iter()
                .enumerate()
                .all(|(i, (n, v))| i == ti || (*n == center.params[i].0 && *v == center.params[i].1))
    };
    let pts: Vec<(f64, f64)> =
        lb.entries.iter().filter(same_but_tau).filter_map(|e| e.score.map(|sc| (e.params[ti].1, sc))).collect();
    let mut taus: Vec<f64> = pts.iter().map(|p| p.0).collect();
    taus.sort_by(f64::total_cmp);
    taus.dedup();
    let finest = taus.windows(2).map(|w| w[1] - w[0]).filter(|d| *d > 0.0).fold(f64::INFINITY, f64::min);
    if !finest.is_finite() {
        return None;
    }
    let noise = score_se.filter(|v| v.is_finite() && *v > 0.0).unwrap_or(1e-3 * best_score.abs());
    let spread =
        pts.iter().filter(|(_, sc)| *sc <= best_score + noise).map(|(t, _)| (t - tau_b).abs()).fold(0.0, f64::max);
    Some(spread.max(finest))
}

/// The check on a recorded drive whose τ was tuned (`None` otherwise, or when the GNSS
/// estimate fails: it is then only a note).
pub fn tau_check(d: &LoadedDrive, report: &SweepReport, lb: &Leaderboard) -> Option<TauCheck> {
    use egi_calib::gnss_sync::{estimate_delay_gnss, GnssSyncOptions};
    let tuner_ms = report.tau_ms?;
    if !is_recorded(d) {
        return None;
    }
    let tuner_std_ms = tuner_tau_std_ms(lb, report.best.id, report.best.score_se)?;
    // `egi sync --reference gnss`'s default ±500 ms, then ±1000 ms (what its error about a
    // peak at the edge of the window suggests)
    let mut last_err = None;
    for max_lag_ms in [500.0, 1000.0] {
        let opts =
            GnssSyncOptions { lever_arm_body_m: d.base.lever_arm_body_m, max_lag_ms, ..GnssSyncOptions::default() };
        match estimate_delay_gnss(&d.drive.imu, &d.drive.gnss, &opts) {
            Ok(r) => return Some(TauCheck::new(tuner_ms, tuner_std_ms, r.delay_ms, r.delay_std_ms, r.peak_corr)),
            Err(e) => last_err = Some(e),
        }
    }
    if let Some(e) = last_err {
        tracing::info!("τ check: no GNSS-referenced estimate on {}: {e}", d.name);
    }
    None
}

/// What a recorded drive's default space adds when NHC is on: its σ (a decade each way) and
/// the IMU's mounting pitch and yaw in the vehicle (±3° around the base): a real installation
/// seldom states them well enough for a constraint of a few cm/s, and a degree of yaw
/// misalignment at 15 m/s violates it by 0.26 m/s.
pub fn recorded_constraint_params(base: &FilterParams) -> Vec<egi_tuner::ParamSpec> {
    use egi_tuner::{ParamId, ParamSpec, Scale};
    if !base.updates.nhc_enabled {
        return vec![];
    }
    let nhc = base.updates.nhc_std_m_s;
    let nhc = if nhc.is_finite() && nhc > 0.0 { nhc } else { 0.05 };
    let pitch = ParamId::MountPitchDeg.get(base);
    let yaw = ParamId::MountYawDeg.get(base);
    vec![
        ParamSpec::free(ParamId::NhcStdMS, nhc / 10.0, nhc * 10.0, Scale::Log),
        ParamSpec::free(ParamId::MountPitchDeg, pitch - 3.0, pitch + 3.0, Scale::Linear),
        ParamSpec::free(ParamId::MountYawDeg, yaw - 3.0, yaw + 3.0, Scale::Linear),
    ]
}

/// True for drives composed from recordings whose clock nobody disciplined (manifests, bags):
/// their alignment is chosen (`InitSpec::Choose`), and their delay may be large.
pub fn is_recorded(d: &LoadedDrive) -> bool {
    matches!(d.init, egi_runner::run::InitSpec::Choose { .. })
}

/// Drives prepared for the candidates (train then validation) after the truth check.
fn prepare_all(cfg: &TuneConfig) -> Result<Vec<PreparedDrive>, TuneError> {
    let needs_truth = cfg.objective.needs_truth();
    for d in cfg.train.iter().chain(&cfg.validation) {
        if needs_truth && d.drive.truth.is_empty() {
            if cfg.smoothed {
                return Err(TuneError::Config(format!(
                    "drive {} has no truth: --smoothed with objective {} scores the smoothed trajectory against truth; give --truth, or use the outage objective (the smoothed drift at withheld fixes, no truth needed)",
                    d.name, cfg.objective
                )));
            }
            return Err(TuneError::NoTruth(d.name.clone()));
        }
    }
    let owned: Vec<LoadedDrive> = cfg.train.iter().chain(&cfg.validation).cloned().collect();
    prepare(&owned)
}

/// The sweep `tune` runs for `cfg`, the space it searches and notes about how the space was
/// chosen. Needs no backend (`egi tune --slurm` builds it on a login node to record it).
pub fn sweep_spec(cfg: &TuneConfig) -> Result<(SweepSpec, SearchSpace, Vec<String>), TuneError> {
    let all: Vec<&LoadedDrive> = cfg.train.iter().chain(&cfg.validation).collect();
    let mut base = cfg.train[0].base;
    let mut space_notes = Vec::new();
    let space = match &cfg.space {
        Some(s) => s.clone(),
        None => {
            let mut space = default_space(&base, &cfg.train);
            if is_recorded(&cfg.train[0]) {
                let ([lo, hi], base_tau_ms, note) = recorded_tau_range_ms(&cfg.train[0]);
                space_notes.push(note);
                if let Some(t) = base_tau_ms {
                    base.imu_time_offset_s = t * 1e-3;
                }
                let mut params: Vec<egi_tuner::ParamSpec> = space
                    .params()
                    .iter()
                    .map(|p| match p.id {
                        egi_tuner::ParamId::ImuTimeOffsetMs => {
                            egi_tuner::ParamSpec::free(p.id, lo, hi, egi_tuner::Scale::Linear)
                        }
                        _ => *p,
                    })
                    .collect();
                params.extend(recorded_constraint_params(&base));
                space = SearchSpace::new(params).map_err(|e| TuneError::Config(e.to_string()))?;
            }
            space
        }
    };
    let strategy = cfg.strategy.spec(cfg.candidates, space.dims());
    let mut spec = SweepSpec::new(space.clone(), base, strategy);
    spec.objective = cfg.objective.clone();
    spec.scoring = scoring_of(cfg);
    if cfg.objective.needs_outage() {
        spec.eval.outage = Some(cfg.outage.unwrap_or(DEFAULT_OUTAGE_PLAN));
    }
    spec.outage_phases = cfg.outage_phases;
    spec.eval.time_blocks = cfg.time_blocks.unwrap_or(if cfg.objective.all_truth() { DEFAULT_TIME_BLOCKS } else { 0 });
    let k = cfg.holdout_drives.unwrap_or(0);
    if k >= cfg.train.len() && k > 0 {
        return Err(TuneError::Config(format!(
            "--holdout-drives {k}: {} train drives leave none to fit; hold out fewer (at most {})",
            cfg.train.len(),
            cfg.train.len().saturating_sub(1)
        )));
    }
    spec.holdout_drives = holdout_positions(cfg.train.len(), k);
    spec.pick_rule = cfg.pick_rule;
    spec.seed = cfg.seed;
    spec.batch_size = cfg.candidates.clamp(1, 4096);
    spec.train_drives = (0..cfg.train.len()).collect();
    spec.validation_drives = (cfg.train.len()..all.len()).collect();
    spec.drives = all
        .iter()
        .map(|d| DriveInfo {
            name: d.name.clone(),
            file: d.file.as_ref().map(|p| p.display().to_string()),
            sha256: d.sha256.clone(),
        })
        .collect();
    spec.tau_refine = Some(TauRefine { steps_ms: cfg.tau_steps_ms.clone(), ..TauRefine::default() });
    // 4 rounds: on the built-in drive rounds 1-3 move the accelerometer bias σ (the score
    // −2.6 %, −3.4 %, −0.9 %), round 4 moves VRW by 2.5e-6 of the score, a flat direction
    // that further rounds follow by ~1e-5 each (measured to 8 rounds); the sweep reports such
    // a last round as a note, not as a warning
    spec.sensitivity = Some(SensitivitySpec { max_rounds: 4, ..SensitivitySpec::default() });
    spec.progress = cfg.progress;
    spec.software = format!("egi {}", env!("CARGO_PKG_VERSION"));
    Ok((spec, space, space_notes))
}

fn scoring_of(cfg: &TuneConfig) -> Scoring {
    if cfg.smoothed {
        Scoring::Smoothed
    } else {
        Scoring::Forward
    }
}

/// Run the sweep.
pub fn tune(cfg: TuneConfig) -> Result<TuneOutcome, TuneError> {
    let prepared = prepare_all(&cfg)?;
    let run = RunOptions::default();
    let (mut backend, reason) = tune_backend(&cfg, prepared.clone(), run.clone())?;
    let (spec, space, space_notes) = sweep_spec(&cfg)?;
    let backend_name = backend.describe();
    let report = if cfg.resume {
        if backend_name.starts_with("cpu") {
            sweep::resume_sweep(backend.as_backend(), None, &cfg.out_dir)?
        } else {
            let mut cpu = CpuBackend::new(prepared.clone(), run.clone());
            sweep::resume_sweep(backend.as_backend(), Some(&mut cpu), &cfg.out_dir)?
        }
    } else if backend_name.starts_with("cpu") {
        sweep::run_sweep(backend.as_backend(), &spec, &cfg.out_dir)?
    } else {
        // a batch backend: the top candidates are re-run on the CPU reference
        let mut cpu = CpuBackend::new(prepared.clone(), run.clone());
        sweep::run_sweep_checked(backend.as_backend(), Some(&mut cpu), &spec, &cfg.out_dir)?
    };
    outcome(&cfg, report, prepared, backend, reason, spec.base, space, space_notes)
}

/// How many outage windows the outage objectives score on each drive, per phase (none for the
/// other objectives).
fn outage_notes(cfg: &TuneConfig, spec: &SweepSpec, prepared: &[PreparedDrive]) -> Vec<String> {
    if !cfg.objective.needs_outage() {
        return Vec::new();
    }
    let plan = cfg.outage.unwrap_or(DEFAULT_OUTAGE_PLAN);
    let k = spec.phase_count();
    let what = if cfg.objective.terms.iter().any(|(t, _)| *t == egi_tuner::Term::Outage) {
        "each window's maximum drift"
    } else {
        "the drift at each window's end"
    };
    prepared
        .iter()
        .zip(cfg.train.iter().chain(&cfg.validation))
        .map(|(p, d)| {
            let per: Vec<usize> = (0..k)
                .map(|j| {
                    p.scored_outage_plan(&plan.phase(j, k)).windows_with_fixes(p.gnss.iter().map(|f| f.t_s), p.t_first_s)
                })
                .collect();
            let per_txt: Vec<String> = per.iter().map(|n| n.to_string()).collect();
            let split = if k >= 2 {
                let fit: usize = per.iter().step_by(2).sum();
                let held: usize = per.iter().skip(1).step_by(2).sum();
                format!("; {fit} fitted (even phases), {held} held out (odd phases)")
            } else {
                String::new()
            };
            let settle_s = p.outage_settled_s();
            let settle = if settle_s > plan.start_after_s {
                format!(
                    "; windows beginning before {settle_s:.0} s, the filter's first {:.0} s of GNSS-aided navigation, not scored",
                    egi_runner::run::OUTAGE_SETTLE_S
                )
            } else {
                String::new()
            };
            format!(
                "outage objective on {}: windows per phase {} ({:.0} s without GNSS every {:.0} s from {:.0} s, {k} phase{} {:.1} s apart{split}{settle}; {what})",
                d.name,
                per_txt.join(" "),
                plan.length_s,
                plan.period_s,
                plan.start_after_s,
                if k == 1 { "" } else { "s" },
                plan.period_s / k as f64,
            )
        })
        .collect()
}

/// The outcome of a finished sweep in `cfg.out_dir`: accuracy tables of the best and the base
/// (CPU reference, first train drive), the leaderboard read back, the searched space.
fn outcome(
    cfg: &TuneConfig,
    report: SweepReport,
    prepared: Vec<PreparedDrive>,
    backend: Box<dyn ReplayBackend>,
    reason: String,
    base: FilterParams,
    space: SearchSpace,
    space_notes: Vec<String>,
) -> Result<TuneOutcome, TuneError> {
    let backend_name = backend.describe();
    let best = report.best.params;
    let scoring = scoring_of(cfg);
    // accuracy tables on the first train drive, on the CPU reference (of the solution scored)
    let d0 = &prepared[0];
    let navs = |p: &FilterParams| match scoring {
        Scoring::Forward => Some(run_with_trajectory(d0, p, &RunOptions::default(), 20).1),
        Scoring::Smoothed => egi_runner::smooth::smooth(
            d0,
            p,
            &egi_runner::smooth::SmoothOptions { every_n: 20, ..egi_runner::smooth::SmoothOptions::default() },
        )
        .ok()
        .map(|s| s.smoothed_navs()),
    };
    let (best_accuracy, base_accuracy) = if d0.truth.is_empty() {
        (None, None)
    } else {
        let acc = |p: &FilterParams| navs(p).and_then(|n| eval::evaluate(&n, &d0.truth).ok());
        (acc(&best), acc(&base))
    };
    let lb_path = cfg.out_dir.join("leaderboard.json");
    let leaderboard: Leaderboard = std::fs::read_to_string(&lb_path)
        .map_err(|e| TuneError::Config(format!("{}: {e}", lb_path.display())))
        .and_then(|t| serde_json::from_str(&t).map_err(|e| TuneError::Config(format!("{}: {e}", lb_path.display()))))?;
    let space = match cfg.resume {
        // a resumed sweep searched the space recorded in its directory
        true => sweep::read_sweep_spec(&cfg.out_dir).map(|s| s.space).unwrap_or(space),
        false => space,
    };
    let tau_check = tau_check(&cfg.train[0], &report, &leaderboard);
    if let Some(c) = &tau_check {
        if c.disagree {
            tracing::warn!("{}", c.text());
        }
        record_tau_check(&cfg.out_dir.join("best.toml"), c)?;
    }
    Ok(TuneOutcome {
        space,
        leaderboard,
        train0: prepared[0].clone(),
        tau_check,
        replayer: backend,
        backend: backend_name,
        backend_reason: reason,
        best,
        base,
        best_accuracy,
        base_accuracy,
        true_delay_ms: cfg.train[0].drive.meta.true_imu_delay_s.map(|s| s * 1e3),
        scoring,
        objective_notes: outage_notes(cfg, &sweep_spec(cfg).map(|s| s.0)?, &prepared),
        init_notes: prepared.iter().map(|p| p.init_note.clone()).chain(space_notes).collect(),
        report,
    })
}

/// Add the τ check to best.toml's provenance (when the sweep wrote one).
fn record_tau_check(path: &std::path::Path, c: &TauCheck) -> Result<(), TuneError> {
    if !path.exists() {
        return Ok(());
    }
    let mut f = egi_tuner::config::FilterConfigFile::from_path(path).map_err(|e| TuneError::Config(e.to_string()))?;
    if let Some(p) = &mut f.provenance {
        p.imu_time_offset_check = Some(c.to_file());
    }
    f.write(path).map_err(|e| TuneError::Config(e.to_string()))
}

/// `egi tune --shard I/N`: evaluate shard `shard` of the sweep `cfg` describes into
/// `cfg.out_dir/shards/I/` (resuming from that shard's journal after a kill or requeue);
/// `launcher` is what the caller records for the merge to load the drives again; `batch`, the
/// candidates per journalled batch of the shard (None: the sweep's batch size). Returns the
/// shard's report and why its backend was chosen.
pub fn tune_shard(
    cfg: TuneConfig,
    shard: egi_tuner::shard::Shard,
    launcher: serde_json::Value,
    batch: Option<usize>,
) -> Result<(egi_tuner::shard::ShardReport, String), TuneError> {
    let prepared = prepare_all(&cfg)?;
    let (mut backend, reason) = tune_backend(&cfg, prepared, RunOptions::default())?;
    let (spec, _, _) = sweep_spec(&cfg)?;
    let r = egi_tuner::shard::run_shard_with(backend.as_backend(), &spec, shard, launcher, &cfg.out_dir, batch)?;
    Ok((r, reason))
}

/// `egi tune --slurm N`: record the sharded sweep of `cfg` in `cfg.out_dir/shards/sweep.json`
/// before its array is submitted (or check it against the record there), without preparing a
/// drive or opening a backend.
pub fn register_sharded(
    cfg: &TuneConfig,
    count: usize,
    launcher: serde_json::Value,
) -> Result<egi_tuner::shard::ShardedSweep, TuneError> {
    let (spec, _, _) = sweep_spec(cfg)?;
    let n = cfg.train.len() + cfg.validation.len();
    spec.validate(n)?;
    Ok(egi_tuner::shard::register(&spec, count, launcher, &cfg.out_dir)?)
}

/// `egi tune merge OUT`: merge the shards in `cfg.out_dir` (with the drives `cfg` loads, checked
/// against the recorded sweep, SHA-256 included) and run the follow-up stages here, then report
/// as `tune` does. `partial` merges an incomplete set.
pub fn tune_merge(cfg: TuneConfig, partial: bool) -> Result<(TuneOutcome, egi_tuner::shard::MergeReport), TuneError> {
    let prepared = prepare_all(&cfg)?;
    let run = RunOptions::default();
    let (mut backend, reason) = tune_backend(&cfg, prepared.clone(), run.clone())?;
    let (spec, _, space_notes) = sweep_spec(&cfg)?;
    let merged = if backend.describe().starts_with("cpu") {
        egi_tuner::shard::merge_shards(backend.as_backend(), None, Some(&spec), &cfg.out_dir, partial)?
    } else {
        let mut cpu = CpuBackend::new(prepared.clone(), run);
        egi_tuner::shard::merge_shards(backend.as_backend(), Some(&mut cpu), Some(&spec), &cfg.out_dir, partial)?
    };
    // the space the merged sweep searched is the recorded one
    let space = sweep::read_sweep_spec(&cfg.out_dir).map(|s| s.space).unwrap_or(spec.space);
    let o = outcome(&cfg, merged.sweep.clone(), prepared, backend, reason, spec.base, space, space_notes)?;
    Ok((o, merged))
}

#[cfg(test)]
mod outage_flag_tests {
    use super::*;

    /// Held-out drives are every second train drive first, never the first one.
    #[test]
    fn held_out_drives_are_every_second_train_drive_first() {
        assert_eq!(holdout_positions(4, 2), vec![1, 3]);
        assert_eq!(holdout_positions(7, 3), vec![1, 3, 5]);
        assert_eq!(holdout_positions(5, 3), vec![1, 2, 3]);
        assert_eq!(holdout_positions(3, 0), Vec::<usize>::new());
    }

    /// The outage flags of `egi run` and `egi tune`: none given, no plan; each given one over
    /// the default plan; a bad combination refused with the flags named.
    #[test]
    fn outage_flags_fill_the_default_plan_and_are_checked() {
        assert_eq!(outage_plan_from_flags(None, None, None), Ok(None));
        let p = outage_plan_from_flags(None, None, Some(30.0)).unwrap().unwrap();
        assert_eq!((p.period_s, p.length_s, p.start_after_s), (60.0, 10.0, 30.0));
        let p = outage_plan_from_flags(Some(40.0), Some(15.0), None).unwrap().unwrap();
        assert_eq!((p.period_s, p.length_s, p.start_after_s), (40.0, 15.0, 90.0));
        let e = outage_plan_from_flags(Some(10.0), Some(15.0), None).unwrap_err();
        assert!(e.contains("--outage-length-s") && e.contains("length_s"), "{e}");
        let e = outage_plan_from_flags(None, None, Some(-1.0)).unwrap_err();
        assert!(e.contains("--outage-start-s") && e.contains("start_after_s"), "{e}");
    }
}
