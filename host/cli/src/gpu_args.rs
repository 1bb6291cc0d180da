//! The wgpu backends' flags, shared by `tune` and `bench`: the `EGI_GPU_*` environment
//! variables are read here, once, and a flag overrides its variable. The library gets the
//! result as `egi_gpu::GpuOptions` and never reads the environment itself.

use anyhow::{Context, Result};
use clap::Args;
use egi_gpu::{AdapterPreference, GpuOptions, LayoutPreference, PrecisionPreference};

#[derive(Args, Debug, Clone, Default)]
pub struct GpuArgs {
    /// wgpu adapter: auto | hardware | software [env: EGI_GPU_ADAPTER]. `tune` takes the
    /// adapter from --backend; `bench` measures only this one (auto: every adapter found).
    #[arg(long, value_name = "ADAPTER")]
    pub gpu_adapter: Option<AdapterPreference>,
    /// Kernel precision: auto | f64 | f32 [env: EGI_GPU_PRECISION].
    #[arg(long, value_name = "PRECISION")]
    pub gpu_precision: Option<PrecisionPreference>,
    /// Filter layout: auto | invocation | workgroup [env: EGI_GPU_LAYOUT].
    #[arg(long, value_name = "LAYOUT")]
    pub gpu_layout: Option<LayoutPreference>,
    /// Invocations per workgroup of the invocation layout (default 64) [env: EGI_GPU_WORKGROUP].
    #[arg(long, value_name = "N")]
    pub gpu_workgroup: Option<u32>,
    /// Threads per instance of the workgroup layout (default 36, one per block pair of the 24-state covariance; fewer are refused) [env: EGI_GPU_WG_THREADS].
    #[arg(long, value_name = "N")]
    pub gpu_wg_threads: Option<u32>,
}

impl GpuArgs {
    /// The environment's options with the flags given on top.
    pub fn options(&self) -> Result<GpuOptions> {
        let env = GpuOptions::from_vars(|k| std::env::var(k).ok())
            .map_err(anyhow::Error::msg)
            .context("reading the EGI_GPU_* environment variables")?;
        Ok(GpuOptions {
            adapter: self.gpu_adapter.unwrap_or(env.adapter),
            precision: self.gpu_precision.unwrap_or(env.precision),
            layout: self.gpu_layout.unwrap_or(env.layout),
            workgroup_size: self.gpu_workgroup.or(env.workgroup_size),
            threads_per_instance: self.gpu_wg_threads.or(env.threads_per_instance),
        })
    }
}
