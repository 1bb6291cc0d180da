//! The interface through which the tuner scores candidates. The tuner knows nothing about
//! GPUs or drive files: the host implements [`Backend`] (CPU reference, wgpu batch, …), uploads
//! its drives once, and the tuner asks it to run batches of candidates on one drive at a time.

use egi_kernels::metrics::CandidateMetrics;
use egi_kernels::FilterParams;
use serde::{Deserialize, Serialize};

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

/// Which solution of a candidate is scored: the forward (real-time) filter's, the one a tuned
/// config gives the real-time filter, or the forward-backward smoothed one (post-processing,
/// `egi smooth`), for users who tune a post-processing config.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scoring {
    #[default]
    Forward,
    Smoothed,
}

impl Scoring {
    /// How outputs name it: "forward (real-time)" or "smoothed".
    pub fn describe(self) -> &'static str {
        match self {
            Scoring::Forward => "forward (real-time)",
            Scoring::Smoothed => "smoothed",
        }
    }
    pub fn is_forward(&self) -> bool {
        *self == Scoring::Forward
    }
}

/// Options that apply to every candidate of one `evaluate` call.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvalOptions {
    /// Artificial GNSS outages; `None` = every fix is used.
    #[serde(default)]
    pub outage: Option<OutagePlan>,
}

/// Periodic artificial GNSS outages, for the no-truth `outage` objective.
///
/// Times are relative to the first IMU sample of the drive. Window `k` (k = 0, 1, …) covers
/// `[start_after_s + k·period_s, start_after_s + k·period_s + length_s)`; the GNSS fixes inside
/// it are withheld from the filter (INS only). At the *last withheld fix* of each window the
/// backend adds the horizontal distance between the filter's antenna position and that fix to
/// `CandidateMetrics::outage_drift_2d_m`. Windows that run past the end of the drive, or hold
/// no fix, add nothing.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutagePlan {
    pub period_s: f64,
    pub length_s: f64,
    pub start_after_s: f64,
}

impl OutagePlan {
    /// Index of the outage window that holds drive-relative time `t_rel_s`, if any.
    pub fn window_index(&self, t_rel_s: f64) -> Option<u64> {
        if t_rel_s.is_nan() || t_rel_s < self.start_after_s {
            return None;
        }
        let x = t_rel_s - self.start_after_s;
        let k = (x / self.period_s).floor();
        let into = x - k * self.period_s;
        (into < self.length_s).then_some(k as u64)
    }

    /// Checks that the plan describes real windows; the message names the bad field.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.period_s.is_finite() && self.period_s > 0.0) {
            return Err(format!("outage.period_s must be > 0, got {}", self.period_s));
        }
        if !(self.length_s.is_finite() && self.length_s > 0.0 && self.length_s < self.period_s) {
            return Err(format!(
                "outage.length_s must be > 0 and < period_s ({}), got {}",
                self.period_s, self.length_s
            ));
        }
        if !(self.start_after_s.is_finite() && self.start_after_s >= 0.0) {
            return Err(format!("outage.start_after_s must be ≥ 0, got {}", self.start_after_s));
        }
        Ok(())
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outage_windows() {
        let o = OutagePlan { period_s: 60.0, length_s: 10.0, start_after_s: 100.0 };
        assert_eq!(o.window_index(99.9), None);
        assert_eq!(o.window_index(100.0), Some(0));
        assert_eq!(o.window_index(109.99), Some(0));
        assert_eq!(o.window_index(110.0), None);
        assert_eq!(o.window_index(165.0), Some(1));
        assert_eq!(o.window_index(f64::NAN), None);
        assert!(o.validate().is_ok());
        let bad = OutagePlan { length_s: 60.0, ..o };
        assert!(bad.validate().unwrap_err().contains("length_s"));
    }
}
