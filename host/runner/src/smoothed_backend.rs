//! The backend of `egi tune --smoothed`: each candidate is run forward and smoothed
//! (`smooth::smooth`, the fixed-interval smoother of `docs/smoother.md`) on the CPU, rayon
//! across candidates, and scored by its smoothed solution against truth
//! (`smooth_score::smoothed_metrics`): for users who tune a post-processing config rather
//! than the real-time one.

use egi_kernels::metrics::CandidateMetrics;
use egi_kernels::FilterParams;
use egi_tuner::backend::{Backend, BackendError, EvalOptions, Scoring};
use rayon::prelude::*;

use crate::replay::{Replay, ReplayBackend};
use crate::run::{PreparedDrive, RunOptions};
use crate::smooth::{smooth, SmoothOptions};
use crate::smooth_score::smoothed_metrics;

pub struct SmoothedCpuBackend {
    pub drives: Vec<PreparedDrive>,
    pub run: RunOptions,
}

impl SmoothedCpuBackend {
    pub fn new(drives: Vec<PreparedDrive>, run: RunOptions) -> Self {
        SmoothedCpuBackend { drives, run }
    }

    fn drive(&self, drive: usize) -> Result<&PreparedDrive, BackendError> {
        self.drives.get(drive).ok_or(BackendError::NoSuchDrive { drive, count: self.drives.len() })
    }

    /// Smoothed metrics of each candidate on one drive, in parallel.
    pub fn evaluate_on(
        &self,
        drive: usize,
        candidates: &[FilterParams],
        opts: &EvalOptions,
    ) -> Result<Vec<CandidateMetrics>, BackendError> {
        let d = self.drive(drive)?;
        let run = self.run.for_batch(d, opts);
        candidates
            .par_iter()
            .enumerate()
            .map(|(i, p)| {
                smoothed_metrics(d, p, &run).map_err(|e| BackendError::BadCandidate { index: i, msg: e.to_string() })
            })
            .collect()
    }
}

impl Backend for SmoothedCpuBackend {
    fn describe(&self) -> String {
        format!(
            "cpu smoother (forward-backward, the Rust reference f64, rayon across candidates, {} threads)",
            rayon::current_num_threads()
        )
    }
    fn drive_count(&self) -> usize {
        self.drives.len()
    }
    fn evaluate(
        &mut self,
        drive: usize,
        candidates: &[FilterParams],
        opts: &EvalOptions,
    ) -> Result<Vec<CandidateMetrics>, BackendError> {
        self.evaluate_on(drive, candidates, opts)
    }
    fn scoring(&self) -> Scoring {
        Scoring::Smoothed
    }
}

impl ReplayBackend for SmoothedCpuBackend {
    /// The smoothed trajectories (σ and errors against truth; the smoother keeps no NIS or IMU
    /// errors), each with its smoothed metrics.
    fn replays(
        &mut self,
        drive: usize,
        jobs: &[(String, FilterParams)],
        every_n: usize,
    ) -> Result<Vec<Replay>, BackendError> {
        let d = self.drive(drive)?;
        let opts = SmoothOptions { every_n: every_n.max(1), ..SmoothOptions::default() };
        jobs.par_iter()
            .enumerate()
            .map(|(i, (label, p))| {
                let bad = |e: crate::smooth::SmoothError| BackendError::BadCandidate { index: i, msg: e.to_string() };
                let s = smooth(d, p, &opts).map_err(bad)?;
                let [_, mut r] = s.replays(d, p, 1);
                r.label = label.clone();
                r.metrics = smoothed_metrics(d, p, &self.run).map_err(bad)?;
                Ok(r)
            })
            .collect()
    }
    fn replay_source(&self) -> String {
        "CPU smoother (the smoothed solution, re-run per candidate)".into()
    }
    fn as_backend(&mut self) -> &mut dyn Backend {
        self
    }
}
