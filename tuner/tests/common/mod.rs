//! Synthetic backends: closed-form scores of the candidates' parameters, reported through
//! `CandidateMetrics` the way a filter backend would.
#![allow(dead_code, clippy::field_reassign_with_default)]

use egi_kernels::metrics::{CandidateMetrics, Divergence, DivergenceReason, ErrorSums};
use egi_kernels::FilterParams;
use egi_tuner::{Backend, BackendError, EvalOptions, SearchSpace};

pub fn sums(value: f64) -> ErrorSums {
    // One sample of size `value`: rmse() = value.
    let mut e = ErrorSums::default();
    e.add(value);
    e
}

/// Quadratic bowl in the normalised space of `space`: score = floor + Σ wᵢ (uᵢ − cᵢ)²,
/// plus `drive_offset · drive`. Candidates with u₀ above `diverge_above` diverge.
pub struct Bowl {
    pub space: SearchSpace,
    pub center: Vec<f64>,
    pub weights: Vec<f64>,
    pub floor: f64,
    pub drives: usize,
    pub drive_offset: f64,
    pub diverge_above: Option<f64>,
    /// Multiplies every score (a "reference" that disagrees).
    pub gain: f64,
    /// Report no truth (rmse undefined) but GNSS NLL = the score.
    pub no_truth: bool,
    /// Fail the `fail_at`-th call (0-based) to `evaluate`.
    pub fail_at: Option<usize>,
    pub calls: usize,
    pub evaluated: usize,
    /// With an outage plan in the options: this many windows per call, each with a drift
    /// around the score that depends on the plan's start (the phase), the window and the
    /// candidate; None = no outage metrics.
    pub outage_windows: Option<u64>,
    /// The outage plans of the calls, in order.
    pub plans: Vec<Option<egi_kernels::outage::OutagePlan>>,
}

impl Bowl {
    pub fn new(space: SearchSpace, center: Vec<f64>) -> Self {
        let d = center.len();
        Bowl {
            space,
            center,
            weights: vec![1.0; d],
            floor: 0.1,
            drives: 1,
            drive_offset: 0.0,
            diverge_above: None,
            gain: 1.0,
            no_truth: false,
            fail_at: None,
            calls: 0,
            evaluated: 0,
            outage_windows: None,
            plans: Vec::new(),
        }
    }

    pub fn score(&self, p: &FilterParams, drive: usize) -> f64 {
        let u = self.space.encode(&self.space.read(p));
        let mut s = self.floor + self.drive_offset * drive as f64;
        for ((u, c), w) in u.iter().zip(&self.center).zip(&self.weights) {
            s += w * (u - c).powi(2);
        }
        s * self.gain
    }
}

pub fn metrics_with_score(score: f64, no_truth: bool) -> CandidateMetrics {
    let mut m = CandidateMetrics::default();
    if no_truth {
        m.gnss.count = 1;
        m.gnss.nll_sum = score;
        m.gnss.nis_sum = 3.0;
        m.gnss.dim = 3;
    } else {
        m.pos_2d_m = sums(score);
        m.pos_3d_m = sums(score * 1.5);
        m.gnss.count = 10;
        m.gnss.dim = 3;
        m.gnss.nis_sum = 30.0;
        m.gnss.nll_sum = 10.0 * score;
    }
    m.steps = 100;
    m
}

impl Backend for Bowl {
    fn describe(&self) -> String {
        format!("bowl (synthetic, gain {})", self.gain)
    }
    fn drive_count(&self) -> usize {
        self.drives
    }
    fn evaluate(
        &mut self,
        drive: usize,
        candidates: &[FilterParams],
        opts: &EvalOptions,
    ) -> Result<Vec<CandidateMetrics>, BackendError> {
        self.plans.push(opts.outage);
        let call = self.calls;
        self.calls += 1;
        if self.fail_at == Some(call) {
            return Err(BackendError::Device(format!("synthetic failure at call {call}")));
        }
        if drive >= self.drives {
            return Err(BackendError::NoSuchDrive { drive, count: self.drives });
        }
        self.evaluated += candidates.len();
        Ok(candidates
            .iter()
            .map(|p| {
                let u = self.space.encode(&self.space.read(p));
                if self.diverge_above.is_some_and(|t| u[0] > t) {
                    let mut m = CandidateMetrics::default();
                    m.diverged = Some(Divergence { step: 42, t_s: 0.21, reason: DivergenceReason::NonFinite });
                    return m;
                }
                let score = self.score(p, drive);
                let mut m = metrics_with_score(score, self.no_truth);
                if let (Some(n), Some(plan)) = (self.outage_windows, opts.outage) {
                    for w in 0..n {
                        // a drift that the phase, the window and the candidate move by ±30 %
                        let x = score * (1.0 + 0.3 * (1.7 * plan.start_after_s + 3.1 * w as f64 + 23.0 * u[0]).sin());
                        m.outage_max_2d_m.add(x);
                        m.outage_drift_2d_m.add(0.8 * x);
                        m.outage_spread.add(x, 0.8 * x);
                    }
                }
                if opts.time_blocks >= 2 && !self.no_truth {
                    // the truth errors of `time_blocks` blocks of 1 s, 10 samples each, around
                    // the score, moved ±30 % by the block and the candidate
                    let blocks = egi_kernels::metrics::TruthBlocks { start_s: 0.0, length_s: 1.0 };
                    let mut run = egi_kernels::metrics::BlockRun::default();
                    m.pos_2d_m = Default::default();
                    m.pos_3d_m = Default::default();
                    for i in 0..10 * opts.time_blocks {
                        let t = i as f64 * 0.1 + 0.05;
                        let k = blocks.index(t);
                        let x = score * (1.0 + 0.3 * (2.3 * k as f64 + 23.0 * u[0]).sin());
                        m.add_decimated(&[x, 1.5 * x, 0.0, 0.0, 0.0, 0.0, 0.0], Some((k, &mut run)));
                    }
                    run.close(&mut m.block_spread);
                }
                m
            })
            .collect())
    }
}

/// Minimum at imu_time_offset_ms = `tau_ms` (in ms, not normalised), plus a bowl in the
/// other parameters.
pub struct TauBowl {
    pub space: SearchSpace,
    pub tau_ms: f64,
    pub others_center: Vec<f64>,
}

impl Backend for TauBowl {
    fn describe(&self) -> String {
        "tau bowl (synthetic)".into()
    }
    fn drive_count(&self) -> usize {
        1
    }
    fn evaluate(
        &mut self,
        _: usize,
        c: &[FilterParams],
        _: &EvalOptions,
    ) -> Result<Vec<CandidateMetrics>, BackendError> {
        Ok(c.iter()
            .map(|p| {
                let tau_ms = p.imu_time_offset_s * 1e3;
                let u = self.space.encode(&self.space.read(p));
                let ti = self
                    .space
                    .free_indices()
                    .iter()
                    .position(|&i| self.space.params()[i].id == egi_tuner::ParamId::ImuTimeOffsetMs)
                    .unwrap();
                let mut s = 0.2 + 0.01 * (tau_ms - self.tau_ms).powi(2);
                let mut k = 0;
                for (i, u) in u.iter().enumerate() {
                    if i != ti {
                        s += (u - self.others_center[k]).powi(2);
                        k += 1;
                    }
                }
                metrics_with_score(s, false)
            })
            .collect())
    }
}
