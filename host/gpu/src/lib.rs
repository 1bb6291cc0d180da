//! GPU batch evaluation: the WGSL kernels of `egi_kernels` (`kernels/src/wgsl/`) run for
//! thousands of filter instances at once through wgpu, on a hardware GPU or on Mesa lavapipe.
//!
//! * [`options`]: [`GpuOptions`], every choice of the backends, filled at the edge (the CLI).
//! * [`context`]: adapter choice (hardware vs software, with the reason), device, read-back.
//! * [`mech`]: mechanization-only runner (checks `mech.wgsl` against `Mechanizer::step`).
//! * [`batch`]: [`GpuBatch`], the whole filter for N parameter sets on one drive (the
//!   tuner's `Backend` over it is `crate::gpu_backend::GpuBackend`).
//! * [`math`]: runs the f64 math library on many inputs (checks it against Rust's libm).

pub mod batch;
pub mod context;
pub mod gpu_backend;
pub mod math;
pub mod mech;
pub mod options;

#[cfg(test)]
mod precision_diag;
#[cfg(test)]
mod tests;

pub use batch::{DispatchPlan, GpuBatch, Layout, LayoutPreference, TrajRequest};
pub use context::{AdapterKind, AdapterPreference, GpuContext, Precision, PrecisionPreference};
pub use options::GpuOptions;

/// Errors of the GPU runners. Every error of a running batch names the batch.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error("no {wanted} found (Vulkan adapters seen: {seen}){hint}")]
    NoAdapter { wanted: String, seen: String, hint: &'static str },
    #[error("could not open a device on adapter {adapter}: {message}")]
    RequestDevice { adapter: String, message: String },
    #[error("WGSL module {module} failed to compile: {message}")]
    Shader { module: String, message: String },
    #[error("GPU device lost during batch {batch}: {reason}")]
    DeviceLost { batch: String, reason: String },
    #[error("GPU validation error in batch {batch}: {message}")]
    Validation { batch: String, message: String },
    #[error("reading results of batch {batch} back failed: {message}")]
    Map { batch: String, message: String },
    #[error("invalid input for batch {batch}: {message}")]
    Input { batch: String, message: String },
}
