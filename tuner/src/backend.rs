//! The interface through which the tuner scores candidates. The tuner knows nothing about
//! GPUs or drive files: the host implements [`Backend`] (CPU reference, wgpu batch, …), uploads
//! its drives once, and the tuner asks it to run batches of candidates on one drive at a time.

use egi_kernels::metrics::CandidateMetrics;
use egi_kernels::FilterParams;
use serde::{Deserialize, Serialize};

/// The outage windows live with the filter (`egi_kernels::outage`); re-exported here for the
/// backends that name them through the tuner.
pub use egi_kernels::outage::OutagePlan;

/// Which solution a backend scores; defined with the config file's provenance, which records it.
pub use egi_config::Scoring;

/// Scores candidates on drives that the backend holds.
pub trait Backend {
    /// Human-readable name and why it was chosen (e.g. "cpu (rayon, 2 threads)").
    fn describe(&self) -> String;
    /// Number of drives the backend holds (uploaded once by the host).
    fn drive_count(&self) -> usize;
    /// Evaluate candidates on drive `drive`; one `CandidateMetrics` per candidate, same order.
    fn evaluate(
        &mut self,
        drive: usize,
        candidates: &[FilterParams],
        opts: &EvalOptions,
    ) -> Result<Vec<CandidateMetrics>, BackendError>;
    /// Which solution of a candidate its metrics (so its score) describe. Every backend that
    /// runs the filter alone scores the forward (real-time) one, the default.
    fn scoring(&self) -> Scoring {
        Scoring::Forward
    }
}

/// Options that apply to every candidate of one `evaluate` call.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalOptions {
    /// Artificial GNSS outages; `None` = every fix is used.
    #[serde(default)]
    pub outage: Option<OutagePlan>,
    /// Truth objectives: cut each drive's truth span into this many equal time blocks and split
    /// the truth errors by block, even blocks fitted and odd ones held out
    /// (`CandidateMetrics::held_out`, `egi_kernels::metrics::TruthBlocks::over`); 0 = no split.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub time_blocks: u32,
}

fn is_zero(n: &u32) -> bool {
    *n == 0
}

/// Why a backend could not evaluate a batch (a diverged candidate is *not* an error: it is
/// reported in its `CandidateMetrics::diverged`).
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    #[error("drive index {drive} out of range (the backend holds {count} drives)")]
    NoSuchDrive { drive: usize, count: usize },
    #[error("candidate {index} cannot be run: {msg}")]
    BadCandidate { index: usize, msg: String },
    #[error("unsupported option: {0}")]
    Unsupported(String),
    #[error("device error: {0}")]
    Device(String),
    #[error("backend returned {got} results for {expected} candidates")]
    CountMismatch { expected: usize, got: usize },
    #[error("{0}")]
    Other(String),
}
