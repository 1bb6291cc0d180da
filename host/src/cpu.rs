//! The CPU backend: rayon across instances of the Rust reference filter (f64).

use egi_kernels::metrics::CandidateMetrics;
use egi_kernels::FilterParams;
use egi_tuner::backend::{Backend, BackendError, EvalOptions};
use rayon::prelude::*;

use crate::run::{run_instance, PreparedDrive, RunOptions};

pub struct CpuBackend {
    pub drives: Vec<PreparedDrive>,
    pub run: RunOptions,
}

impl CpuBackend {
    pub fn new(drives: Vec<PreparedDrive>, run: RunOptions) -> Self {
        CpuBackend { drives, run }
    }

    /// Evaluate candidates on one drive, in parallel.
    pub fn evaluate_on(&self, drive: usize, candidates: &[FilterParams], opts: &EvalOptions) -> Vec<CandidateMetrics> {
        let d = &self.drives[drive];
        let mut run = self.run.clone();
        run.outage = opts.outage;
        candidates.par_iter().map(|p| run_instance(d, p, &run, &mut |_| {})).collect()
    }
}

impl Backend for CpuBackend {
    fn describe(&self) -> String {
        format!("cpu (Rust reference f64, rayon across instances, {} threads)", rayon::current_num_threads())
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
        if drive >= self.drives.len() {
            return Err(BackendError::NoSuchDrive { drive, count: self.drives.len() });
        }
        Ok(self.evaluate_on(drive, candidates, opts))
    }
}

impl crate::replay::ReplayBackend for CpuBackend {
    fn replays(
        &mut self,
        drive: usize,
        jobs: &[(String, FilterParams)],
        every_n: usize,
    ) -> Result<Vec<crate::replay::Replay>, BackendError> {
        let d = self.drives.get(drive).ok_or(BackendError::NoSuchDrive { drive, count: self.drives.len() })?;
        Ok(jobs.par_iter().map(|(label, p)| crate::replay::replay(d, p, label, every_n)).collect())
    }
    fn replay_source(&self) -> String {
        "CPU reference (re-run per candidate)".into()
    }
    fn as_backend(&mut self) -> &mut dyn Backend {
        self
    }
}
