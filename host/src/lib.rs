//! egi-host: the pipelines the CLI calls — the tune pipeline (`tune`: drives prepared once,
//! backend chosen, sweep, replays of the best), the CPU backend (`cpu`: rayon across instances,
//! the scalar reference or the batched SIMD kernel `cpu_batched`), throughput figures (`bench`)
//! and KF-GINS export of tuned configs (`export`), the smoothed-solution CPU backend of
//! `egi tune --smoothed` (`smoothed_backend`). The tuner sees only its `Backend` trait.
//!
//! Its parts live in their own crates, which the CLI and the tests use directly: drive loading
//! and manifests (`egi-drive-io`), the CPU reference runner, replays, evaluation, outage
//! scoring, the smoother and the KF-GINS drop-in (`egi-runner`), the wgpu batch and its backend
//! (`egi-gpu`), calibration and time-sync tools (`egi-calib`). egi-host re-exports none of them.

pub mod bench;
pub mod cpu;
pub mod cpu_batched;
pub mod export;
pub mod smoothed_backend;
pub mod tune;

// Private aliases: the CPU backends (`cpu`, `cpu_batched`, `smoothed_backend`) name the
// runner's and the drive crate's modules by these `crate::` paths.
use egi_drive_io::truth;
#[cfg(test)]
use egi_gpu as gpu;
use egi_runner::{replay, run, smooth, smooth_score};
