//! egi-tuner: searches filter parameters (noise, constraints, IMU time offset, lever arm)
//! over recorded or simulated drives. It proposes candidates (`FilterParams`) and scores them
//! through the host's [`Backend`]; it knows nothing about GPUs or drive files.
//!
//! - [`space`]: the search space (TOML), mapping normalised points onto `FilterParams`;
//! - [`strategy`]: grid, Sobol, Latin hypercube, CMA-ES ([`cmaes`]);
//! - [`objective`]: scores from `CandidateMetrics`;
//! - [`sweep`]: `run_sweep` / `resume_sweep`, τ refinement, validation, sensitivity, re-check;
//! - [`config`]: the project's filter config file (`best.toml`), the egi-config crate
//!   re-exported;
//! - [`output`]: leaderboard and tables;
//! - [`select`]: the pick among candidates (fitting vs held-out outage phases) and the
//!   score's noise;
//! - [`shard`]: a sweep spread over N processes (job-array tasks) and the merge of their journals.
//!
//! ```
//! use egi_kernels::{metrics::CandidateMetrics, FilterParams};
//! use egi_tuner::*;
//!
//! /// A stand-in for the host's backends: 2D RMSE = |τ − 7.3 ms| + 0.2 m.
//! struct Toy;
//! impl Backend for Toy {
//!     fn describe(&self) -> String { "toy".into() }
//!     fn drive_count(&self) -> usize { 1 }
//!     fn evaluate(&mut self, _drive: usize, c: &[FilterParams], _: &EvalOptions)
//!         -> Result<Vec<CandidateMetrics>, BackendError> {
//!         Ok(c.iter().map(|p| {
//!             let mut m = CandidateMetrics::default();
//!             m.pos_2d_m.add(0.2 + (p.imu_time_offset_s * 1e3 - 7.3).abs());
//!             m
//!         }).collect())
//!     }
//! }
//!
//! let base = FilterParams::default();
//! let space = SearchSpace::from_toml_str("[imu_time_offset_ms]\nmin = -20\nmax = 20\n")?;
//! let mut spec = SweepSpec::new(space, base, StrategySpec::Sobol { candidates: 32 });
//! spec.progress = false;
//! let dir = tempfile::tempdir().unwrap();
//! let report = run_sweep(&mut Toy, &spec, dir.path())?;
//! assert!((report.tau_ms.unwrap() - 7.3).abs() <= 0.05);
//! let best = egi_config::FilterConfigFile::from_path(&dir.path().join("best.toml"))?.to_params()?;
//! assert_eq!(best, report.best.params);
//! # Ok::<(), TunerError>(())
//! ```

pub mod backend;
pub mod cmaes;
pub mod error;
pub mod objective;
pub mod output;
pub mod select;
pub mod shard;
pub mod space;
pub mod strategy;
pub mod sweep;

/// The filter config file lives in egi-config, below the I/O crates; re-exported under its old
/// module name.
pub use egi_config as config;

pub use backend::{Backend, BackendError, EvalOptions, OutagePlan, Scoring};
pub use egi_config::{DriveProvenance, FilterConfigFile, Provenance};
pub use error::TunerError;
pub use objective::{Objective, Term};
pub use output::{Leaderboard, LeaderboardEntry, Phase};
pub use space::{ParamId, ParamSpec, Range, Scale, SearchSpace};
pub use strategy::{StrategyKind, StrategySpec};
pub use sweep::{
    resume_sweep, run_sweep, run_sweep_checked, DriveInfo, RecheckSpec, SensitivitySpec, SweepReport, SweepSpec,
    TauRefine,
};
