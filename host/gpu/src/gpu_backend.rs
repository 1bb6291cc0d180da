//! The tuner's `Backend` over the wgpu batch (`gpu::GpuBatch`): the same WGSL on a hardware
//! GPU or on Mesa's lavapipe. Device loss is an error naming the batch.

use egi_kernels::metrics::CandidateMetrics;
use egi_kernels::FilterParams;
use egi_tuner::backend::{Backend, BackendError, EvalOptions};

use crate::{AdapterKind, GpuBatch, GpuContext, GpuError, GpuOptions, Layout, Precision};
use egi_runner::run::{PreparedDrive, RunOptions};

pub struct GpuBackend {
    batch: GpuBatch,
    run: RunOptions,
    reason: String,
    software: bool,
}

impl GpuBackend {
    /// On the adapter, precision and layout of `opts`, with `drives` uploaded once.
    pub fn new(opts: &GpuOptions, drives: Vec<PreparedDrive>, run: RunOptions) -> Result<Self, GpuError> {
        let ctx = GpuContext::new(opts)?;
        let software = ctx.kind == AdapterKind::Software;
        let reason = ctx.reason.clone();
        let mut batch = GpuBatch::new(ctx, opts)?;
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
    /// The adapter: name, device type and driver (for a line above a table of short names).
    pub fn adapter(&self) -> String {
        let i = &self.batch.ctx.info;
        let driver =
            [i.driver.as_str(), i.driver_info.as_str()].iter().filter(|s| !s.is_empty()).cloned().collect::<Vec<_>>();
        if driver.is_empty() {
            format!("{} ({:?})", i.name, i.device_type)
        } else {
            format!("{} ({:?}, driver {})", i.name, i.device_type, driver.join(" "))
        }
    }
    /// A short name: adapter kind, precision, layout (e.g. `software f64 invocation`).
    pub fn short_name(&self) -> String {
        let layout = match self.batch.layout {
            Layout::InvocationPerInstance => "invocation",
            Layout::WorkgroupPerInstance => "workgroup",
        };
        format!("{} {} {layout}", if self.software { "software" } else { "gpu" }, self.batch.precision.name())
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
    fn evaluate(
        &mut self,
        drive: usize,
        candidates: &[FilterParams],
        opts: &EvalOptions,
    ) -> Result<Vec<CandidateMetrics>, BackendError> {
        let d = self.batch.drive(drive).ok_or(BackendError::NoSuchDrive { drive, count: self.batch.drive_count() })?;
        let run = self.run.for_batch(d, opts);
        self.batch.evaluate(drive, candidates, &run).map_err(|e| BackendError::Device(e.to_string()))
    }
}

impl egi_runner::replay::ReplayBackend for GpuBackend {
    /// The trajectories come from the kernel itself, recorded in one batch with the
    /// candidates (as many per batch as one storage binding holds).
    fn replays(
        &mut self,
        drive: usize,
        jobs: &[(String, FilterParams)],
        every_n: usize,
    ) -> Result<Vec<egi_runner::replay::Replay>, BackendError> {
        // the run options of `replay::replay` (the CPU backend's replays), whatever the sweep's
        let run = RunOptions::default();
        let per = self.batch.max_recorded_instances(drive, &run, every_n);
        if per == 0 && !jobs.is_empty() {
            return Err(BackendError::Device(format!(
                "one trajectory at every {every_n} steps exceeds the adapter's storage binding limit"
            )));
        }
        let mut out = Vec::with_capacity(jobs.len());
        for chunk in jobs.chunks(per.max(1)) {
            let params: Vec<FilterParams> = chunk.iter().map(|(_, p)| *p).collect();
            let req = crate::TrajRequest { instances: (0..params.len()).collect(), every_n };
            let (metrics, trajs) = self
                .batch
                .evaluate_recording(drive, &params, &run, &req)
                .map_err(|e| BackendError::Device(e.to_string()))?;
            let d =
                self.batch.drive(drive).ok_or(BackendError::NoSuchDrive { drive, count: self.batch.drive_count() })?;
            for (((label, p), m), pts) in chunk.iter().zip(metrics).zip(trajs) {
                out.push(egi_runner::replay::replay_from_gpu_points(d, p, label, m, &pts, every_n));
            }
        }
        Ok(out)
    }
    fn replay_source(&self) -> String {
        format!("trajectories recorded by the kernel ({})", self.batch.describe())
    }
    fn as_backend(&mut self) -> &mut dyn Backend {
        self
    }
}
