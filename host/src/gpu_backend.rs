//! The tuner's `Backend` over the wgpu batch (`gpu::GpuBatch`): the same WGSL on a hardware
//! GPU or on Mesa's lavapipe. Device loss is an error naming the batch.

use egi_kernels::metrics::CandidateMetrics;
use egi_kernels::FilterParams;
use egi_tuner::backend::{Backend, BackendError, EvalOptions};

use crate::gpu::{AdapterKind, AdapterPreference, GpuBatch, GpuContext, GpuError, Layout, LayoutPreference, Precision, PrecisionPreference};
use crate::run::{PreparedDrive, RunOptions};

pub struct GpuBackend {
    batch: GpuBatch,
    run: RunOptions,
    reason: String,
    software: bool,
}

impl GpuBackend {
    /// On the adapter of `pref`, with the precision of `EGI_GPU_PRECISION` (default auto).
    pub fn new(pref: AdapterPreference, drives: Vec<PreparedDrive>, run: RunOptions) -> Result<Self, GpuError> {
        Self::with_precision(pref, PrecisionPreference::from_env(), drives, run)
    }

    /// With the layout of `EGI_GPU_LAYOUT` (default auto).
    pub fn with_precision(pref: AdapterPreference, prec: PrecisionPreference, drives: Vec<PreparedDrive>, run: RunOptions) -> Result<Self, GpuError> {
        Self::with_layout(pref, prec, LayoutPreference::from_env(), drives, run)
    }

    pub fn with_layout(pref: AdapterPreference, prec: PrecisionPreference, layout: LayoutPreference, drives: Vec<PreparedDrive>, run: RunOptions) -> Result<Self, GpuError> {
        let ctx = GpuContext::with_precision(pref, prec)?;
        let software = ctx.kind == AdapterKind::Software;
        let reason = ctx.reason.clone();
        let mut batch = GpuBatch::with_layout(ctx, layout)?;
        for d in drives {
            batch.add_drive(d)?;
        }
        Ok(GpuBackend { batch, run, reason, software })
    }
    pub fn reason(&self) -> String {
        self.reason.clone()
    }
    pub fn is_software(&self) -> bool {
        self.software
    }
    pub fn precision(&self) -> Precision {
        self.batch.precision
    }
    pub fn layout(&self) -> Layout {
        self.batch.layout
    }
}

impl Backend for GpuBackend {
    fn describe(&self) -> String {
        let kind = if self.software { "software" } else { "gpu" };
        format!("{kind}: {}", self.batch.describe())
    }
    fn drive_count(&self) -> usize {
        self.batch.drive_count()
    }
    fn evaluate(&mut self, drive: usize, candidates: &[FilterParams], opts: &EvalOptions) -> Result<Vec<CandidateMetrics>, BackendError> {
        let mut run = self.run.clone();
        run.outage = opts.outage;
        self.batch.evaluate(drive, candidates, &run).map_err(|e| BackendError::Device(e.to_string()))
    }
}
