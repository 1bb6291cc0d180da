//! egi-host: the pipelines the CLI calls — the tune pipeline (`tune`: drives prepared once,
//! backend chosen, sweep, replays of the best), the CPU backend (`cpu`: rayon across instances,
//! the scalar reference or the batched SIMD kernel `cpu_batched`), throughput figures (`bench`)
//! and KF-GINS export of tuned configs (`export`), the smoothed-solution CPU backend of
//! `egi tune --smoothed` (`smoothed_backend`). The tuner sees only its `Backend` trait.
//!
//! Its parts live in their own crates, re-exported here under the module names the CLI and the
//! tests use: drive loading and manifests (`egi-drive-io`), the CPU reference runner, replays,
//! evaluation, outage scoring, the smoother and the KF-GINS drop-in (`egi-runner`), the wgpu
//! batch and its backend (`egi-gpu`), calibration and time-sync tools (`egi-calib`).

pub mod bench;
pub mod export;
pub mod tune;

pub use egi_calib as calib;
pub use egi_drive_io::{inspect, load, manifest, novatel_drive, truth};
pub use egi_gpu as gpu;
pub use egi_gpu::gpu_backend;
pub use egi_runner::{cpu, cpu_batched, eval, kfgins_run, outage, replay, run, smooth, smooth_score, smoothed_backend};
