//! egi-runner: the CPU reference filter run over drives — one instance over a prepared drive
//! (`run`: the alignment span once per drive, each instance's alignment with its own noise; `cursor`: the run of one instance, written once for both CPU
//! kernels — GNSS/IMU merge per instance time offset, truth metrics, artificial outages), replays for looking at (`replay`), evaluation against truth (`eval`, paper Tables
//! 4-6), outage scoring against withheld fixes (`outage`), the forward-backward smoother
//! (`smooth`), candidates scored by their smoothed solution (`smooth_score`) and the KF-GINS
//! drop-in (`kfgins_run`).
//!
//! Never knows: GPUs, how candidates are searched, the CLI, rerun.

pub mod cpu;
pub mod cpu_batched;
pub mod cursor;
pub mod eval;
pub mod kfgins_run;
pub mod outage;
pub mod replay;
pub mod run;
pub mod smooth;
pub mod smooth_score;
pub mod smoothed_backend;
pub mod synthetic;
