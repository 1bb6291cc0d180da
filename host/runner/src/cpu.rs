//! The CPU backend: rayon across instances of the Rust reference filter (f64), stepped either
//! one instance per thread (`Kernel::Scalar`) or `L` instances at once with the covariance
//! propagation vectorised across them (`Kernel::Batched`, the default: `cpu_batched.rs`).

use egi_kernels::metrics::CandidateMetrics;
use egi_kernels::FilterParams;
use egi_tuner::backend::{Backend, BackendError, EvalOptions};
use rayon::prelude::*;

use crate::run::{run_instance, PreparedDrive, RunOptions};

/// Which CPU kernel steps the instances.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Kernel {
    /// `run::run_instance`, one instance per rayon task: the reference.
    Scalar,
    /// `cpu_batched`: batches of `cpu_batched::lanes()` instances (SIMD across instances).
    #[default]
    Batched,
}

impl Kernel {
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Scalar => "scalar",
            Kernel::Batched => "batched",
        }
    }
}

pub struct CpuBackend {
    pub drives: Vec<PreparedDrive>,
    pub run: RunOptions,
    pub kernel: Kernel,
}

impl CpuBackend {
    pub fn new(drives: Vec<PreparedDrive>, run: RunOptions) -> Self {
        CpuBackend { drives, run, kernel: Kernel::default() }
    }
    pub fn with_kernel(mut self, kernel: Kernel) -> Self {
        self.kernel = kernel;
        self
    }

    /// Evaluate candidates on one drive, in parallel.
    pub fn evaluate_on(&self, drive: usize, candidates: &[FilterParams], opts: &EvalOptions) -> Vec<CandidateMetrics> {
        let d = &self.drives[drive];
        let run = self.run.for_batch(d, opts);
        match self.kernel {
            Kernel::Scalar => candidates.par_iter().map(|p| run_instance(d, p, &run, &mut |_| {})).collect(),
            Kernel::Batched => crate::cpu_batched::evaluate(d, candidates, &run),
        }
    }
}

impl Backend for CpuBackend {
    fn describe(&self) -> String {
        match self.kernel {
            Kernel::Scalar => {
                format!("cpu (Rust reference f64, rayon across instances, {} threads)", rayon::current_num_threads())
            }
            Kernel::Batched => format!(
                "cpu (Rust reference f64, batched kernel: {} instances per SIMD batch{}, rayon across batches, {} threads)",
                crate::cpu_batched::lanes(),
                if egi_kernels::batch::avx2_fma() { ", AVX2+FMA" } else { "" },
                rayon::current_num_threads()
            ),
        }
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
        Ok(match self.kernel {
            Kernel::Scalar => jobs.par_iter().map(|(label, p)| crate::replay::replay(d, p, label, every_n)).collect(),
            Kernel::Batched => crate::cpu_batched::replays(d, jobs, every_n),
        })
    }
    fn replay_source(&self) -> String {
        match self.kernel {
            Kernel::Scalar => "CPU reference (re-run per candidate)".into(),
            Kernel::Batched => "CPU batched kernel (re-run, the candidates side by side)".into(),
        }
    }
    fn as_backend(&mut self) -> &mut dyn Backend {
        self
    }
}
