//! `GpuBatch`: N parameter sets evaluated on one drive at once, mirroring
//! `egi_runner::run::run_instance` (the run cursor driving the filter core) step for step, in
//! one of two layouts (`Layout`): one filter instance per GPU invocation (`filter.wgsl` composed
//! in f64, or with the `F32` flag in f32/df64, as the context's precision says), or one
//! workgroup per instance with the covariance in workgroup memory and its work split over the
//! group's threads (`filter.wgsl` with the `WG` flag, f64 only).
//!
//! Both precisions share everything on the host: the f64 mirrors are built as before and, for
//! F32, converted by their one `ToF32` conversion each on upload (and back on read-back).
//!
//! * The pipeline is compiled once; drives are uploaded once (`add_drive`) and shared by all
//!   instances; per-instance buffers are reused across batches while they are large enough.
//! * Dispatches are chunked in samples and instances so that each stays well below lavapipe's
//!   65,535 loop iterations per invocation and runs for about a second or less.
//! * A diverged instance stops on its own (its `done` flag); the others never read its data.

use bytemuck::Pod;
use bytemuck::Zeroable;
use egi_kernels::gpu_layout::{
    cov_from_f32, cov_to_f32, gnss_flags, packed_index, GpuFilterDispatch, GpuFilterState, GpuFilterStateF32, GpuGnss,
    GpuImu, GpuImuF32, GpuNav, GpuNavF32, GpuParams, GpuTrajPoint, GpuTrajPointF32, GpuTruth, GpuTruthF32, PackedCov,
    PackedCovF32, ToF32, ToGpu, BLOCK_SPREAD_LEN, NONE_U32, N_BLOCK_PAIRS, STATS_GNSS_DOWNWEIGHTED,
    STATS_GNSS_FAULT_TRACK, STATS_GNSS_WAY_BACK,
};
use egi_kernels::mech::NavNominal;
use egi_kernels::metrics::{
    BlockRun, BlockSpread, CandidateMetrics, Divergence, DivergenceReason, ErrorSums, InnovationStats, OutageSpread,
    TruthErrors,
};
use egi_kernels::outage::OutagePlan;
use egi_kernels::state::*;
use egi_kernels::{FilterParams, ImuIncrementSpan, InitialState};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use super::{AdapterKind, GpuContext, GpuError, GpuOptions, Precision};
use egi_runner::run::{PreparedDrive, RunOptions};

/// Dispatch sizing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DispatchPlan {
    /// IMU samples per dispatch (each costs a few dozen loop iterations per invocation, an
    /// update ~100; lavapipe silently stops loops after 65,535 per invocation per dispatch).
    pub max_samples_per_dispatch: u32,
    /// Instance-steps per dispatch (instances × samples), to keep each dispatch ≲ 1 s.
    pub max_instance_steps_per_dispatch: u64,
    /// Dispatches recorded per submission (at most the value at `GpuBatch::new`).
    pub dispatches_per_submit: usize,
    /// Invocations (instances) per workgroup of the invocation-per-instance layout; fixed at
    /// `GpuBatch::new` (`GpuOptions::workgroup_size`).
    pub workgroup_size: u32,
    /// Threads per instance (= per workgroup) of the workgroup-per-instance layout (at least
    /// `N_BLOCK_PAIRS` = 36, one per block pair of the upper block triangle of P's 8 × 8
    /// blocks; default 36: with 21 states, 28 threads were measured ~10 % faster than 32 on
    /// lavapipe, the fewest lanes redoing the scalar work); fixed at `GpuBatch::new`
    /// (`GpuOptions::threads_per_instance`).
    pub threads_per_instance: u32,
}

impl DispatchPlan {
    pub fn for_adapter(kind: AdapterKind) -> Self {
        match kind {
            // lavapipe: ~10-20 k filter-steps/s on 2 cores
            AdapterKind::Software => DispatchPlan {
                max_samples_per_dispatch: 64,
                max_instance_steps_per_dispatch: 8_192,
                dispatches_per_submit: 8,
                workgroup_size: 64,
                threads_per_instance: N_BLOCK_PAIRS as u32,
            },
            AdapterKind::Hardware => DispatchPlan {
                max_samples_per_dispatch: 64,
                max_instance_steps_per_dispatch: 1 << 22,
                dispatches_per_submit: 16,
                workgroup_size: 64,
                threads_per_instance: N_BLOCK_PAIRS as u32,
            },
        }
    }
}

/// How filter instances map onto the GPU.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// One invocation per instance, P in private memory (`filter.wgsl`, f64 or with the `F32` flag).
    InvocationPerInstance,
    /// One workgroup per instance, P and scratch in workgroup memory, the covariance work
    /// split over the group's threads (`filter_wg.wgsl`; f64 only).
    WorkgroupPerInstance,
}

impl Layout {
    pub fn name(self) -> &'static str {
        match self {
            Layout::InvocationPerInstance => "invocation-per-instance",
            Layout::WorkgroupPerInstance => "workgroup-per-instance",
        }
    }
}

/// Which layout to use (`GpuOptions::layout`; the CLI reads `EGI_GPU_LAYOUT`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum LayoutPreference {
    /// The faster layout for the adapter and precision (`Layout::auto_for`).
    #[default]
    Auto,
    Invocation,
    Workgroup,
}

impl std::str::FromStr for LayoutPreference {
    type Err = String;
    /// auto | invocation | workgroup.
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Self::Auto),
            "invocation" => Ok(Self::Invocation),
            "workgroup" => Ok(Self::Workgroup),
            _ => Err(format!("unknown layout {s:?} (auto, invocation, workgroup)")),
        }
    }
}

impl From<Layout> for LayoutPreference {
    fn from(l: Layout) -> Self {
        match l {
            Layout::InvocationPerInstance => Self::Invocation,
            Layout::WorkgroupPerInstance => Self::Workgroup,
        }
    }
}

impl Layout {
    /// The layout `auto` picks, and why (see docs/gpu.md, "Layouts", for the measurements).
    pub fn auto_for(kind: AdapterKind, precision: Precision) -> (Layout, &'static str) {
        match (precision, kind) {
            (Precision::F32, _) => (Layout::InvocationPerInstance, "the workgroup layout exists for f64 only"),
            (Precision::F64, AdapterKind::Software) => (Layout::InvocationPerInstance, AUTO_SOFTWARE_REASON),
            (Precision::F64, AdapterKind::Hardware) => (Layout::WorkgroupPerInstance, AUTO_HARDWARE_REASON),
        }
    }
}

/// Measured (BENCHMARKS.md, one run of `bench_gpu` on the 2-core box): the invocation layout
/// ran 17-21× faster at N ≥ 64 on lavapipe, where a workgroup is run by one CPU thread over
/// 8-lane SIMD, so 28-32 threads that all redo the scalar work cost 4 SIMD passes per instance
/// instead of 1/8 of one, and splitting the covariance over them buys no parallelism.
const AUTO_SOFTWARE_REASON: &str = "the invocation layout measured 17-21x faster on lavapipe at N >= 64";
/// Not measured (no GPU machine was available): on a GPU the 36 threads of the group are one
/// SIMT warp and 4 lanes of a second, so the redundant scalar work costs little more than one
/// thread's, the covariance work is spread over 36 lanes, and P lives in on-chip workgroup
/// memory (12.3 KB per instance) instead of 12 KiB of private memory per invocation that
/// spills to local memory; N = 4096 instances fill an H100 as 4096 groups instead of 128 warps.
const AUTO_HARDWARE_REASON: &str =
    "hardware GPU: P in workgroup memory and 36 lanes per instance (not measured: no GPU was available)";

struct DriveBuffers {
    drive: PreparedDrive,
    imu: wgpu::Buffer,
    truth: wgpu::Buffer,
    gnss: wgpu::Buffer,
    gnss_plan: Option<OutagePlan>,
    /// First fix after the initial time (run_instance skips the earlier ones).
    gnss_first: u32,
    /// Static-detector window capacity for this drive (entries).
    min_dt_s: f64,
    /// Time unit of the f32 kernel's exact times (`gpu_layout::time_unit_for`), s.
    time_unit_s: f64,
}

/// The bytes of `items` for the kernel of `prec` (F32: each converted by its `ToF32`).
fn bytes_for<T: Pod + ToF32>(items: &[T], prec: Precision, time_unit_s: f64) -> Vec<u8> {
    match prec {
        Precision::F64 => bytemuck::cast_slice(items).to_vec(),
        Precision::F32 => {
            let v: Vec<T::F32> = items.iter().map(|x| x.to_f32(time_unit_s)).collect();
            bytemuck::cast_slice(&v).to_vec()
        }
    }
}

/// Per-instance and per-record sizes of the kernel of `prec`, bytes.
struct Sizes {
    params: usize,
    nav: usize,
    cov: usize,
    state: usize,
    /// one static-detector window entry
    win_entry: usize,
    imu: usize,
    truth: usize,
    traj_point: usize,
}

fn sizes(prec: Precision) -> Sizes {
    use std::mem::size_of;
    match prec {
        Precision::F64 => Sizes {
            params: size_of::<GpuParams>(),
            nav: size_of::<GpuNav>(),
            cov: size_of::<PackedCov>(),
            state: size_of::<GpuFilterState>(),
            win_entry: 5 * 8,
            imu: size_of::<GpuImu>(),
            truth: size_of::<GpuTruth>(),
            traj_point: size_of::<GpuTrajPoint>(),
        },
        Precision::F32 => Sizes {
            params: size_of::<egi_kernels::gpu_layout::GpuParamsF32>(),
            nav: size_of::<GpuNavF32>(),
            cov: size_of::<PackedCovF32>(),
            state: size_of::<GpuFilterStateF32>(),
            win_entry: 6 * 4,
            imu: size_of::<GpuImuF32>(),
            truth: size_of::<GpuTruthF32>(),
            traj_point: size_of::<GpuTrajPointF32>(),
        },
    }
}

struct InstanceBuffers {
    capacity: usize,
    win_cap: u32,
    params: wgpu::Buffer,
    nav: wgpu::Buffer,
    cov: wgpu::Buffer,
    state: wgpu::Buffer,
    win: wgpu::Buffer,
    /// Trajectory points of the instances that asked (a minimal buffer when none did).
    traj: wgpu::Buffer,
    traj_bytes: u64,
}

/// The GPU batch runner.
pub struct GpuBatch {
    pub ctx: GpuContext,
    pub plan: DispatchPlan,
    /// Precision of the kernel (the context's).
    pub precision: Precision,
    /// Layout of the kernel, and why it was chosen.
    pub layout: Layout,
    layout_reason: String,
    pipeline: wgpu::ComputePipeline,
    bind_layout: wgpu::BindGroupLayout,
    uniforms: Vec<wgpu::Buffer>,
    drives: Vec<DriveBuffers>,
    inst: Option<InstanceBuffers>,
    batches_run: u64,
}

/// Which instances of a batch record their trajectory, and how often.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrajRequest {
    /// Candidate indices (each at most once).
    pub instances: Vec<usize>,
    /// A point every `every_n`-th used IMU step (as `replay::replay`).
    pub every_n: usize,
}

/// Host-side GNSS table: flags and the speed `Filter::push_gnss` would compute, for the push
/// order of `run_instance` (fixes after the initial time, withheld ones never pushed).
#[allow(clippy::needless_range_loop)]
fn gnss_table(d: &PreparedDrive, plan: Option<&OutagePlan>) -> (Vec<GpuGnss>, u32) {
    let mut out: Vec<GpuGnss> = d.gnss.iter().map(|f| f.to_gpu()).collect();
    let first = d.gnss.iter().position(|f| f.t_s > d.init.nav.t_s).unwrap_or(d.gnss.len());
    let mut last: Option<usize> = None;
    for g in first..d.gnss.len() {
        let fix = &d.gnss[g];
        if let Some(p) = plan {
            if let Some(k) = p.window_index(fix.t_s - d.t_first_s) {
                out[g].flags |= gnss_flags::WITHHELD;
                let next_same = d.gnss.get(g + 1).is_some_and(|n| p.window_index(n.t_s - d.t_first_s) == Some(k));
                if !next_same {
                    out[g].flags |= gnss_flags::OUTAGE_TARGET;
                }
                continue;
            }
        }
        // speed as Filter::push_gnss: from the previous pushed fix; unchanged without one
        let speed = match last {
            Some(l) => {
                // the CPU core's rule, one function; None as −1 (no evidence)
                egi_kernels::filter_core::gnss_speed_evidence_m_s(&d.gnss[l], fix).unwrap_or(-1.0)
            }
            None => -1.0,
        };
        out[g].speed_m_s = speed;
        last = Some(g);
    }
    (out, first as u32)
}

/// Initial per-instance state (filter::Filter::new + the start of run_instance).
#[allow(clippy::needless_range_loop)]
fn initial_instance(init: &InitialState, p: &FilterParams, gnss_first: u32) -> (GpuNav, PackedCov, GpuFilterState) {
    let nav = NavNominal::from_nav_state(&init.nav).to_gpu();
    let n = &p.imu_noise;
    // (the fixes' Gauss-Markov error MP starts at 0: FilterCore's initial_covariance)
    let mut cov = PackedCov::zeroed();
    let mut set = |blk: usize, s: [f64; 3]| {
        for i in 0..3 {
            cov.as_flattened_mut()[packed_index(blk + i, blk + i)] = s[i] * s[i];
        }
    };
    set(POS, init.pos_std_ned_m);
    set(VEL, init.vel_std_ned_m_s);
    set(ATT, init.att_std_rad);
    set(BG, init.gyro_bias_std_rad_s.unwrap_or(n.gyro_bias_std_rad_s));
    set(BA, init.accel_bias_std_m_s2.unwrap_or(n.accel_bias_std_m_s2));
    set(SG, init.gyro_scale_std.unwrap_or(n.gyro_scale_std));
    set(SA, init.accel_scale_std.unwrap_or(n.accel_scale_std));
    let mut st = GpuFilterState::zeroed();
    for i in 0..3 {
        st.imu_err[i] = init.gyro_bias_rad_s[i];
        st.imu_err[3 + i] = init.accel_bias_m_s2[i];
        st.imu_err[6 + i] = init.gyro_scale[i];
        st.imu_err[9 + i] = init.accel_scale[i];
    }
    st.t_s = init.nav.t_s;
    // −∞ in the CPU filter; t − (−1e300) compares the same way
    st.last_static_update_s = -1e300;
    st.last_nhc_s = -1e300;
    st.zihr_heading_rad = init.nav.rpy_rad[2];
    st.gnss_next = gnss_first;
    st.pend_lo = gnss_first;
    st.last_fix = NONE_U32;
    st.outage_target = NONE_U32;
    (nav, cov, st)
}

fn sums(e: &[f64]) -> ErrorSums {
    ErrorSums { count: e[0] as u64, sum: e[1], sum_sq: e[2], max_abs: e[3] }
}

fn istats(s: &[f64], dim: u32) -> InnovationStats {
    let count = s[0] as u64;
    let rejected = s[3] as u64;
    InnovationStats {
        count,
        nis_sum: s[1],
        nll_sum: s[2],
        dim: if count + rejected > 0 { dim } else { 0 },
        rejected,
        downweighted: 0,
        way_back: 0,
        fault_track: 0,
    }
}

/// The GNSS statistics with the judgment's counts (`STATS_GNSS_*`).
fn gnss_istats(stats: &[f64]) -> InnovationStats {
    InnovationStats {
        downweighted: stats[STATS_GNSS_DOWNWEIGHTED] as u64,
        way_back: stats[STATS_GNSS_WAY_BACK] as u64,
        fault_track: stats[STATS_GNSS_FAULT_TRACK] as u64,
        ..istats(&stats[0..4], 3)
    }
}

/// CandidateMetrics of one instance from its final GPU state (run_instance's epilogue).
fn metrics_of(nav: &GpuNav, st: &GpuFilterState) -> CandidateMetrics {
    let q = UnitQuaternion::new_unchecked(Quaternion::new(
        nav.q_ned_from_body[0],
        nav.q_ned_from_body[1],
        nav.q_ned_from_body[2],
        nav.q_ned_from_body[3],
    ));
    let nom = NavNominal {
        lat_rad: nav.lat_rad,
        lon_rad: nav.lon_rad,
        h_m: nav.h_m,
        vel_ned_m_s: Vector3::from(nav.vel_ned_m_s),
        ned_from_body: q,
    };
    let diverged = DivergenceReason::from_code(st.div_reason).map(|reason| Divergence {
        step: st.div_step as u64,
        t_s: st.div_t_s,
        reason,
    });
    let g = egi_kernels::gpu_layout::ERRS_AT_GNSS;
    let ho = egi_kernels::gpu_layout::ERRS_HELD_OUT;
    let truth = |b: usize| TruthErrors {
        pos_2d_m: sums(&st.errs[b]),
        pos_3d_m: sums(&st.errs[b + 1]),
        vel_2d_m_s: sums(&st.errs[b + 2]),
        vel_3d_m_s: sums(&st.errs[b + 3]),
        roll_rad: sums(&st.errs[b + 4]),
        pitch_rad: sums(&st.errs[b + 5]),
        heading_rad: sums(&st.errs[b + 6]),
    };
    // the time blocks' spread, with the block still open at the end closed (`BlockRun::close`,
    // as the run cursor's epilogue does)
    let mut block_spread = [0, 1].map(|p| {
        let v = &st.blk_spread[p * BLOCK_SPREAD_LEN..(p + 1) * BLOCK_SPREAD_LEN];
        BlockSpread {
            blocks: v[0] as u64,
            sum_n2: v[1],
            sum_s2: std::array::from_fn(|j| v[2 + j]),
            sum_sn: std::array::from_fn(|j| v[9 + j]),
        }
    });
    BlockRun { index: st.blk_k, n: st.blk_n, s: st.blk_s }.close(&mut block_spread);
    CandidateMetrics {
        // the kernel coasts across recording gaps as the CPU core does, without counting them
        gaps: Default::default(),
        pos_2d_m: sums(&st.errs[0]),
        pos_3d_m: sums(&st.errs[1]),
        vel_2d_m_s: sums(&st.errs[2]),
        vel_3d_m_s: sums(&st.errs[3]),
        roll_rad: sums(&st.errs[4]),
        pitch_rad: sums(&st.errs[5]),
        heading_rad: sums(&st.errs[6]),
        outage_drift_2d_m: sums(&st.errs[7]),
        outage_max_2d_m: sums(&st.errs[egi_kernels::gpu_layout::ERRS_OUTAGE_MAX]),
        outage_spread: OutageSpread {
            count: st.outage_spread[0] as u64,
            max_pow4: st.outage_spread[1],
            end_pow4: st.outage_spread[2],
        },
        at_gnss: truth(g),
        held_out: truth(ho),
        block_spread,
        gnss: gnss_istats(&st.stats),
        zupt: istats(&st.stats[4..8], 3),
        nhc: istats(&st.stats[8..12], 2),
        zihr: istats(&st.stats[12..16], 1),
        steps: st.step as u64,
        diverged,
        final_nav: Some(nom.to_nav_state(st.t_s)),
    }
}

/// The shape of one batch: instances, the IMU sample range, table sizes, and the
/// trajectory recording (`n_rec` instances, `traj_cap` points each, one every `every_n`).
struct BatchShape {
    n: usize,
    start: u32,
    end: u32,
    n_gnss: u32,
    n_truth: u32,
    win_cap: u32,
    every_n: usize,
    n_rec: usize,
    traj_cap: usize,
    /// `GpuFilterDispatch::imu_fill_dropped` of the drive.
    imu_fill_dropped: u32,
}

/// Each candidate's trajectory slot (`NONE_U32`: not recorded) from the request; asking for
/// a candidate twice or for one that does not exist is an error.
fn trajectory_slots(traj: &TrajRequest, n: usize, batch: &str) -> Result<Vec<u32>, GpuError> {
    let mut slot_of = vec![NONE_U32; n];
    for (slot, &k) in traj.instances.iter().enumerate() {
        match slot_of.get_mut(k) {
            Some(s) if *s == NONE_U32 => *s = slot as u32,
            Some(_) => {
                return Err(GpuError::Input {
                    batch: batch.into(),
                    message: format!("trajectory of candidate {k} asked for twice"),
                })
            }
            None => {
                return Err(GpuError::Input {
                    batch: batch.into(),
                    message: format!("trajectory of candidate {k}: only {n} candidates"),
                })
            }
        }
    }
    Ok(slot_of)
}

impl GpuBatch {
    /// Compile the filter pipeline on `ctx` in the layout `opts.layout` asks for, with the
    /// dispatch plan of the context's adapter and the options' workgroup size / threads per
    /// instance (compiled into the pipeline; the precision is the context's). The workgroup
    /// layout exists for f64 only: asking for it on an f32 context is an error (auto never
    /// does). The first f64 JIT can take tens of seconds on lavapipe; Mesa caches it.
    pub fn new(ctx: GpuContext, opts: &GpuOptions) -> Result<Self, GpuError> {
        let plan = opts.plan_for(ctx.kind);
        let pref = opts.layout;
        let precision = ctx.precision;
        let (layout, layout_reason) = match pref {
            LayoutPreference::Auto => {
                let (l, why) = Layout::auto_for(ctx.kind, precision);
                (l, format!("auto: {why}"))
            }
            LayoutPreference::Invocation => (Layout::InvocationPerInstance, "asked for".to_string()),
            LayoutPreference::Workgroup => (Layout::WorkgroupPerInstance, "asked for".to_string()),
        };
        let src = match (layout, precision) {
            (Layout::InvocationPerInstance, Precision::F64) => egi_kernels::gpu_layout::shader::filter_module(),
            (Layout::InvocationPerInstance, Precision::F32) => egi_kernels::gpu_layout::shader::filter_module_f32(),
            (Layout::WorkgroupPerInstance, Precision::F64) => egi_kernels::gpu_layout::shader::filter_module_wg(),
            (Layout::WorkgroupPerInstance, Precision::F32) => {
                return Err(GpuError::Input { batch: "pipeline".into(), message: "the workgroup-per-instance layout exists for f64 only (filter.wgsl with WG); use the invocation layout for f32".into() })
            }
        };
        // the workgroup size is the kernels' pipeline-overridable constant WG_SIZE
        let wg_size = match layout {
            Layout::InvocationPerInstance => plan.workgroup_size,
            Layout::WorkgroupPerInstance => {
                let t = plan.threads_per_instance;
                let max = ctx.limits.max_compute_invocations_per_workgroup.min(ctx.limits.max_compute_workgroup_size_x);
                let min = N_BLOCK_PAIRS as u32;
                if t < min || t > max {
                    return Err(GpuError::Input {
                        batch: "pipeline".into(),
                        message: format!("{t} threads per instance: the workgroup layout needs {min} to {max}"),
                    });
                }
                t
            }
        };
        let label = match (layout, precision) {
            (Layout::InvocationPerInstance, Precision::F64) => "filter",
            (Layout::InvocationPerInstance, Precision::F32) => "filter_f32",
            (Layout::WorkgroupPerInstance, _) => "filter_wg",
        };
        let constants = [(egi_kernels::gpu_layout::shader::WG_SIZE_OVERRIDE, wg_size as f64)];
        let mut p = ctx.compute_pipelines_with(label, &src, &["filter_run"], &constants)?;
        let pipeline = p.remove(0);
        let bind_layout = pipeline.get_bind_group_layout(0);
        let zero = bytes_for(&[GpuFilterDispatch::zeroed()], precision, 0.0);
        let uniforms = (0..plan.dispatches_per_submit).map(|_| ctx.uniform("filter_dispatch", &zero)).collect();
        Ok(GpuBatch {
            ctx,
            plan,
            precision,
            layout,
            layout_reason,
            pipeline,
            bind_layout,
            uniforms,
            drives: vec![],
            inst: None,
            batches_run: 0,
        })
    }

    /// Precision, layout, adapter, device type and why they were chosen.
    pub fn describe(&self) -> String {
        format!(
            "gpu {} on {} ({:?}, {:?}; {}; layout {} ({}))",
            self.precision.name(),
            self.ctx.info.name,
            self.ctx.info.device_type,
            self.ctx.kind,
            self.ctx.reason,
            self.layout.name(),
            self.layout_reason
        )
    }

    /// Upload a drive once; returns its index.
    pub fn add_drive(&mut self, drive: PreparedDrive) -> Result<usize, GpuError> {
        let label = format!("drive {}", self.drives.len());
        if drive.imu.len() >= u32::MAX as usize || drive.gnss.len() >= u32::MAX as usize {
            return Err(GpuError::Input { batch: label, message: "drive too long for u32 indices".into() });
        }
        let imu: Vec<GpuImu> = drive.imu.iter().map(|s| s.to_gpu()).collect();
        let truth: Vec<GpuTruth> = drive.truth.iter().map(|s| s.to_gpu()).collect();
        let max = self.ctx.limits.max_storage_buffer_binding_size as usize;
        let sz = sizes(self.precision);
        for (what, bytes) in [("IMU", imu.len() * sz.imu), ("truth", truth.len() * sz.truth)] {
            if bytes > max {
                return Err(GpuError::Input {
                    batch: label,
                    message: format!(
                        "{what} data ({bytes} bytes) exceeds the adapter's storage binding limit ({max} bytes)"
                    ),
                });
            }
        }
        let (gnss, gnss_first) = gnss_table(&drive, None);
        let mut min_dt = f64::INFINITY;
        for w in drive.imu.windows(2) {
            let d = w[1].t_s - w[0].t_s;
            if d > 0.0 && d < min_dt {
                min_dt = d;
            }
        }
        let max_t = drive
            .imu
            .iter()
            .map(|s| s.t_s.abs())
            .chain(drive.gnss.iter().map(|f| f.t_s.abs()))
            .chain(drive.truth.iter().map(|s| s.t_s.abs()))
            .fold(0.0f64, f64::max);
        let t0 = egi_kernels::gpu_layout::time_unit_for(max_t + 1.0);
        let p = self.precision;
        let b = DriveBuffers {
            imu: self.ctx.storage_init("imu", &bytes_for(&imu, p, t0), false),
            truth: self.ctx.storage_init("truth", &bytes_for(&truth, p, t0), false),
            gnss: self.ctx.storage_init("gnss", &bytes_for(&gnss, p, t0), false),
            gnss_plan: None,
            gnss_first,
            min_dt_s: min_dt,
            time_unit_s: t0,
            drive,
        };
        self.drives.push(b);
        Ok(self.drives.len() - 1)
    }

    pub fn drive(&self, i: usize) -> Option<&PreparedDrive> {
        self.drives.get(i).map(|d| &d.drive)
    }

    pub fn drive_count(&self) -> usize {
        self.drives.len()
    }

    fn ensure_instances(&mut self, n: usize, win_cap: u32, traj_bytes: u64) {
        let traj_bytes = traj_bytes.max(512); // ≥ one point of either precision
        if let Some(b) = &mut self.inst {
            if b.capacity >= n && b.win_cap == win_cap {
                if b.traj_bytes < traj_bytes {
                    b.traj = self.ctx.storage_empty("traj", traj_bytes);
                    b.traj_bytes = traj_bytes;
                }
                return;
            }
        }
        let cap = n.max(1);
        let c = &self.ctx;
        let sz = sizes(self.precision);
        self.inst = Some(InstanceBuffers {
            capacity: cap,
            win_cap,
            params: c.storage_empty("params", (cap * sz.params) as u64),
            nav: c.storage_empty("nav", (cap * sz.nav) as u64),
            cov: c.storage_empty("cov", (cap * sz.cov) as u64),
            state: c.storage_empty("state", (cap * sz.state) as u64),
            win: c.storage_empty("win", (cap * win_cap as usize * sz.win_entry) as u64),
            traj: c.storage_empty("traj", traj_bytes),
            traj_bytes,
        });
    }

    /// Evaluate `candidates` on drive `drive` with the run options of the CPU backend.
    pub fn evaluate(
        &mut self,
        drive: usize,
        candidates: &[FilterParams],
        run: &RunOptions,
    ) -> Result<Vec<CandidateMetrics>, GpuError> {
        self.evaluate_recording(drive, candidates, run, &TrajRequest::default()).map(|(m, _)| m)
    }

    /// Trajectory points one instance records on drive `drive` at `every_n` (the slot size).
    pub fn traj_capacity(&self, drive: usize, run: &RunOptions, every_n: usize) -> Option<usize> {
        let d = self.drives.get(drive)?;
        let start = d.drive.start_index;
        let end = match run.max_steps {
            Some(m) => (start + m + 1).min(d.drive.imu.len()),
            None => d.drive.imu.len(),
        };
        Some(end.saturating_sub(start) / every_n.max(1) + 1)
    }

    /// How many instances' trajectories at `every_n` fit in one storage binding of this
    /// adapter (0: not even one; use a larger `every_n`).
    pub fn max_recorded_instances(&self, drive: usize, run: &RunOptions, every_n: usize) -> usize {
        let Some(cap) = self.traj_capacity(drive, run, every_n) else { return 0 };
        let per = (cap * sizes(self.precision).traj_point) as u64;
        let max = self.ctx.limits.max_storage_buffer_binding_size.min(self.ctx.limits.max_buffer_size);
        (max / per.max(1)) as usize
    }

    /// [`Self::evaluate`], and the trajectories of the instances `traj` names, computed by
    /// the kernel in the same pass (in the order of `traj.instances`; each ends where its
    /// instance stopped). The other instances' results are bit-identical to a batch that
    /// records nothing (test).
    pub fn evaluate_recording(
        &mut self,
        drive: usize,
        candidates: &[FilterParams],
        run: &RunOptions,
        traj: &TrajRequest,
    ) -> Result<(Vec<CandidateMetrics>, Vec<Vec<GpuTrajPoint>>), GpuError> {
        self.batches_run += 1;
        let batch = format!("#{} ({} candidates on drive {drive})", self.batches_run, candidates.len());
        if drive >= self.drives.len() {
            return Err(GpuError::Input {
                batch,
                message: format!("no drive {drive} ({} uploaded)", self.drives.len()),
            });
        }
        if candidates.is_empty() {
            return Ok((vec![], vec![]));
        }
        let slot_of = trajectory_slots(traj, candidates.len(), &batch)?;
        let shape = self.upload_batch(drive, candidates, &slot_of, run, traj, &batch)?;
        let jobs = self.dispatch_jobs(&shape, run);
        self.submit_jobs(drive, &jobs, &batch)?;
        self.read_results(&shape, &batch)
    }

    /// Upload the batch: the drive's GNSS table for the run's outage plan, each candidate's
    /// parameters and initial state, and instance buffers (a cleared trajectory buffer when
    /// trajectories are recorded) large enough for it. Returns the batch's shape.
    fn upload_batch(
        &mut self,
        drive: usize,
        candidates: &[FilterParams],
        slot_of: &[u32],
        run: &RunOptions,
        traj: &TrajRequest,
        batch: &str,
    ) -> Result<BatchShape, GpuError> {
        let d = &mut self.drives[drive];
        // GNSS flags depend on the outage plan: re-upload when it changes
        if d.gnss_plan != run.outage {
            let (g, first) = gnss_table(&d.drive, run.outage.as_ref());
            d.gnss = self.ctx.storage_init("gnss", &bytes_for(&g, self.precision, d.time_unit_s), false);
            d.gnss_first = first;
            d.gnss_plan = run.outage;
        }
        let max_window = candidates.iter().map(|p| p.static_detect.window_s).fold(0.0f64, f64::max);
        let win_cap = if max_window.is_finite() && d.min_dt_s.is_finite() {
            ((max_window / d.min_dt_s).ceil() as u64 + 8).min(1 << 16) as u32
        } else {
            8
        };
        let n = candidates.len();
        let mut navs = Vec::with_capacity(n);
        let mut covs = Vec::with_capacity(n);
        let mut states = Vec::with_capacity(n);
        let params: Vec<GpuParams> = candidates.iter().map(|p| p.to_gpu()).collect();
        // each candidate's initial state (its own alignment: PreparedDrive::init_for), on the
        // CPU threads
        let inits: Vec<InitialState> = {
            use rayon::prelude::*;
            candidates.par_iter().map(|p| d.drive.init_for(p)).collect()
        };
        for ((p, slot), init) in candidates.iter().zip(slot_of).zip(&inits) {
            let (a, b, mut c) = initial_instance(init, p, d.gnss_first);
            c.traj_slot = *slot;
            navs.push(a);
            covs.push(b);
            states.push(c);
        }
        let start = d.drive.start_index as u32;
        let end = match run.max_steps {
            Some(m) => (d.drive.start_index + m + 1).min(d.drive.imu.len()),
            None => d.drive.imu.len(),
        } as u32;
        let n_gnss = d.drive.gnss.len() as u32;
        let n_truth = d.drive.truth.len() as u32;
        let every_n = traj.every_n.max(1);
        let n_rec = traj.instances.len();
        let traj_cap = if n_rec == 0 { 0 } else { (end.saturating_sub(start) as usize) / every_n + 1 };
        let traj_bytes = (n_rec * traj_cap * sizes(self.precision).traj_point) as u64;
        let max_binding = self.ctx.limits.max_storage_buffer_binding_size.min(self.ctx.limits.max_buffer_size);
        if traj_bytes > max_binding || traj_cap > u32::MAX as usize / n_rec.max(1) {
            return Err(GpuError::Input {
                batch: batch.into(),
                message: format!("{n_rec} trajectories of {traj_cap} points ({traj_bytes} bytes) exceed the adapter's storage binding limit ({max_binding} bytes): record fewer instances per batch or a point every more steps"),
            });
        }
        self.ensure_instances(n, win_cap, traj_bytes);
        let t0 = self.drives[drive].time_unit_s;
        let ib = self.inst.as_ref().expect("instance buffers");
        let q = &self.ctx.queue;
        let prec = self.precision;
        q.write_buffer(&ib.params, 0, &bytes_for(&params, prec, t0));
        q.write_buffer(&ib.nav, 0, &bytes_for(&navs, prec, t0));
        match prec {
            Precision::F64 => q.write_buffer(&ib.cov, 0, bytemuck::cast_slice(&covs)),
            Precision::F32 => {
                let c: Vec<PackedCovF32> = covs.iter().map(cov_to_f32).collect();
                q.write_buffer(&ib.cov, 0, bytemuck::cast_slice(&c));
            }
        }
        q.write_buffer(&ib.state, 0, &bytes_for(&states, prec, t0));
        if n_rec > 0 {
            let mut enc =
                self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("traj clear") });
            enc.clear_buffer(&ib.traj, 0, Some(traj_bytes));
            q.submit([enc.finish()]);
        }
        let imu_fill_dropped =
            u32::from(self.drives[drive].drive.imu_increment_span == ImuIncrementSpan::SampleInterval);
        Ok(BatchShape { n, start, end, n_gnss, n_truth, win_cap, every_n, n_rec, traj_cap, imu_fill_dropped })
    }

    /// The batch cut into dispatches: samples in chunks of the plan's samples per dispatch,
    /// and within each, instances in chunks that keep a dispatch within the plan's
    /// instance-steps (and, one workgroup per instance, within the workgroup-count limit).
    fn dispatch_jobs(&self, s: &BatchShape, run: &RunOptions) -> Vec<GpuFilterDispatch> {
        let samples_per = self.plan.max_samples_per_dispatch.max(1);
        let inst_per = match self.layout {
            Layout::InvocationPerInstance => (self.plan.max_instance_steps_per_dispatch / samples_per as u64)
                .max(self.plan.workgroup_size as u64) as usize,
            // one workgroup each: also within the dispatch's workgroup-count limit
            Layout::WorkgroupPerInstance => ((self.plan.max_instance_steps_per_dispatch / samples_per as u64).max(1)
                as usize)
                .min(self.ctx.limits.max_compute_workgroups_per_dimension as usize),
        }
        .min(s.n);
        let mut jobs = vec![];
        let mut s0 = s.start;
        while s0 < s.end {
            let ns = samples_per.min(s.end - s0);
            let mut i0 = 0usize;
            while i0 < s.n {
                let ni = inst_per.min(s.n - i0);
                jobs.push(GpuFilterDispatch {
                    error_bound_m: run.error_bound_m,
                    truth_max_gap_s: 1.0,
                    truth_block_start_s: run.truth_blocks.map_or(0.0, |b| b.start_s),
                    truth_block_length_s: run.truth_blocks.map_or(0.0, |b| b.length_s),
                    first_sample: s0,
                    n_samples: ns,
                    first_instance: i0 as u32,
                    n_instances: ni as u32,
                    n_gnss: s.n_gnss,
                    n_truth: s.n_truth,
                    win_cap: s.win_cap,
                    eval_every_n: run.eval_every_n as u32,
                    traj_every_n: if s.n_rec == 0 { 0 } else { s.every_n as u32 },
                    traj_cap: s.traj_cap as u32,
                    imu_fill_dropped: s.imu_fill_dropped,
                    _pad3: 0,
                });
                i0 += ni;
            }
            s0 += ns;
        }
        jobs
    }

    /// One bind group per uniform buffer, over drive `drive`'s buffers and the instances'.
    fn bind_groups(&self, drive: usize) -> Vec<wgpu::BindGroup> {
        let d = &self.drives[drive];
        let ib = self.inst.as_ref().expect("instance buffers");
        self.uniforms
            .iter()
            .map(|u| {
                self.ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("filter"),
                    layout: &self.bind_layout,
                    entries: &[
                        wgpu::BindGroupEntry { binding: 0, resource: u.as_entire_binding() },
                        wgpu::BindGroupEntry { binding: 1, resource: ib.params.as_entire_binding() },
                        wgpu::BindGroupEntry { binding: 2, resource: d.imu.as_entire_binding() },
                        wgpu::BindGroupEntry { binding: 3, resource: d.gnss.as_entire_binding() },
                        wgpu::BindGroupEntry { binding: 4, resource: d.truth.as_entire_binding() },
                        wgpu::BindGroupEntry { binding: 5, resource: ib.nav.as_entire_binding() },
                        wgpu::BindGroupEntry { binding: 6, resource: ib.cov.as_entire_binding() },
                        wgpu::BindGroupEntry { binding: 7, resource: ib.state.as_entire_binding() },
                        wgpu::BindGroupEntry { binding: 8, resource: ib.win.as_entire_binding() },
                        wgpu::BindGroupEntry { binding: 9, resource: ib.traj.as_entire_binding() },
                    ],
                })
            })
            .collect()
    }

    /// Record and submit the dispatches, the plan's number per submission, waiting every
    /// eighth submission (a short queue, and device loss noticed early).
    fn submit_jobs(&self, drive: usize, jobs: &[GpuFilterDispatch], batch: &str) -> Result<(), GpuError> {
        let bind_groups = self.bind_groups(drive);
        let q = &self.ctx.queue;
        let t0 = self.drives[drive].time_unit_s;
        // (the uniform buffers are made once, for the plan's value at construction)
        let per_submit = self.plan.dispatches_per_submit.clamp(1, self.uniforms.len());
        for (g, group) in jobs.chunks(per_submit).enumerate() {
            for (k, job) in group.iter().enumerate() {
                q.write_buffer(&self.uniforms[k], 0, &bytes_for(std::slice::from_ref(job), self.precision, t0));
            }
            let mut enc =
                self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("filter") });
            for (k, job) in group.iter().enumerate() {
                let mut pass = enc
                    .begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("filter"), timestamp_writes: None });
                pass.set_pipeline(&self.pipeline);
                pass.set_bind_group(0, &bind_groups[k], &[]);
                let groups = match self.layout {
                    Layout::InvocationPerInstance => job.n_instances.div_ceil(self.plan.workgroup_size),
                    Layout::WorkgroupPerInstance => job.n_instances,
                };
                pass.dispatch_workgroups(groups, 1, 1);
            }
            q.submit([enc.finish()]);
            // keep the queue short and notice device loss early
            if g % 8 == 7 {
                self.ctx.wait(batch)?;
            }
        }
        Ok(())
    }

    /// Read the instances' final states back as metrics, and the recorded trajectories.
    fn read_results(
        &self,
        s: &BatchShape,
        batch: &str,
    ) -> Result<(Vec<CandidateMetrics>, Vec<Vec<GpuTrajPoint>>), GpuError> {
        let (n, n_rec, traj_cap) = (s.n, s.n_rec, s.traj_cap);
        let ib = self.inst.as_ref().expect("instance buffers");
        let (states, navs): (Vec<GpuFilterState>, Vec<GpuNav>) = match self.precision {
            Precision::F64 => (self.ctx.read_pod(batch, &ib.state, n)?, self.ctx.read_pod(batch, &ib.nav, n)?),
            Precision::F32 => {
                let s: Vec<GpuFilterStateF32> = self.ctx.read_pod(batch, &ib.state, n)?;
                let v: Vec<GpuNavF32> = self.ctx.read_pod(batch, &ib.nav, n)?;
                (s.iter().map(|x| x.to_f64()).collect(), v.iter().map(|x| x.to_f64()).collect())
            }
        };
        let mut trajectories = Vec::with_capacity(n_rec);
        if n_rec > 0 {
            let all: Vec<GpuTrajPoint> = match self.precision {
                Precision::F64 => self.ctx.read_pod(batch, &ib.traj, n_rec * traj_cap)?,
                Precision::F32 => {
                    let v: Vec<GpuTrajPointF32> = self.ctx.read_pod(batch, &ib.traj, n_rec * traj_cap)?;
                    v.iter().map(|p| p.to_f64()).collect()
                }
            };
            for slot in 0..n_rec {
                // the kernel writes points 0, 1, … in order and marks each; the buffer was
                // cleared, so the first unmarked one is where the instance stopped
                let pts = &all[slot * traj_cap..(slot + 1) * traj_cap];
                let written = pts.iter().position(|p| p.valid != 1.0).unwrap_or(traj_cap);
                trajectories.push(pts[..written].to_vec());
            }
        }
        Ok((navs.iter().zip(&states).map(|(a, b)| metrics_of(a, b)).collect(), trajectories))
    }

    /// The filter state (f64 mirror; f32: converted back) of every instance of the last batch
    /// (for tests).
    pub fn read_states(&self, n: usize) -> Result<Vec<GpuFilterState>, GpuError> {
        let ib = self
            .inst
            .as_ref()
            .ok_or_else(|| GpuError::Input { batch: "state read".into(), message: "no batch has run".into() })?;
        match self.precision {
            Precision::F64 => self.ctx.read_pod("state read", &ib.state, n),
            Precision::F32 => {
                let s: Vec<GpuFilterStateF32> = self.ctx.read_pod("state read", &ib.state, n)?;
                Ok(s.iter().map(|x| x.to_f64()).collect())
            }
        }
    }

    /// The packed (unscaled, f64) covariance of every instance of the last batch (for tests).
    pub fn read_covariances(&self, n: usize) -> Result<Vec<PackedCov>, GpuError> {
        let ib = self
            .inst
            .as_ref()
            .ok_or_else(|| GpuError::Input { batch: "covariance read".into(), message: "no batch has run".into() })?;
        match self.precision {
            Precision::F64 => self.ctx.read_pod("covariance read", &ib.cov, n),
            Precision::F32 => {
                let c: Vec<PackedCovF32> = self.ctx.read_pod("covariance read", &ib.cov, n)?;
                Ok(c.iter().map(cov_from_f32).collect())
            }
        }
    }
}
