//! egi-kernels: the filter's math, in two forms side by side — the Rust reference (f64,
//! nalgebra) and the WGSL kernels of the same steps (`wgsl/`).
//!
//! This crate knows nothing about files, GPUs (it only ships WGSL text), tuning or the CLI.

pub mod align;
pub mod batch;
pub mod earth;
pub mod ekf;
pub mod filter;
pub mod filter_core;
pub mod gpu_layout;
pub mod lanes;
pub mod mech;
pub mod metrics;
pub mod outage;
pub mod params;
pub mod rot;
pub mod state;
pub mod types;
pub mod updates;

pub use params::{FilterParams, ImuNoise, InitialState, StaticDetect, UpdateParams};
pub use types::{GnssFix, ImuIncrementSpan, ImuSample, NavState, SolutionType};
