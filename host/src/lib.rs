//! egi-host: the pipelines the CLI calls — the tune pipeline (`tune`: drives prepared once,
//! backend chosen, sweep, replays of the best), throughput figures (`bench`) and KF-GINS export
//! of tuned configs (`export`). The tuner sees only its `Backend` trait.
//!
//! Its parts live in their own crates, which the CLI and the tests use directly: drive loading
//! and manifests (`egi-drive-io`), the CPU reference runner, the run cursor, the CPU backends
//! (scalar and batched SIMD kernel, and the smoothed-solution backend of `egi tune --smoothed`),
//! replays, evaluation, outage scoring, the smoother and the KF-GINS drop-in (`egi-runner`), the
//! wgpu batch and its backend (`egi-gpu`), calibration and time-sync tools (`egi-calib`).
//! egi-host re-exports none of them.

pub mod bench;
pub mod export;
pub mod tune;
