//! GPU mirrors of the filter's data: `#[repr(C)]` bytemuck `Pod` structs whose layout equals
//! the WGSL storage-buffer structs, and the WGSL sources of the kernels (`wgsl/`).
//!
//! Every struct here is declared once, through `gpu_struct!`, which emits both the Rust type
//! and its WGSL declaration (`T::wgsl_struct()`), so the two cannot drift. Fields are only
//! `f64`, `u32` and (nested) arrays of them; padding is explicit (`Pod` refuses implicit
//! padding) and sizes are multiples of 8 bytes. The WGSL layout rules for such structs are the
//! C rules, which the tests check field by field.
//!
//! The f32 mirrors (`GpuImuF32`, …) are declared in WGSL under the f64 mirrors' names
//! (`#[wgsl_name(GpuImu)]`, [`GpuImuF32::WGSL_NAME`]): a module holds the structs of one
//! precision only, so the one filter source names `GpuImu` etc. in both precisions.
//!
//! Domain types are converted to these mirrors in exactly one place each: the [`ToGpu`] impls.

use bytemuck::{Pod, Zeroable};

use crate::params::FilterParams;
use crate::state::*;
use crate::types::{GnssFix, ImuSample, NavState};

/// A Rust field type that has a WGSL spelling: (scalar type name, number of scalars).
pub trait WgslField {
    const SCALAR: &'static str;
    const COUNT: usize;
    fn wgsl_type() -> String {
        if Self::COUNT == 1 {
            Self::SCALAR.to_string()
        } else {
            format!("array<{}, {}>", Self::SCALAR, Self::COUNT)
        }
    }
}
impl WgslField for f64 {
    const SCALAR: &'static str = "f64";
    const COUNT: usize = 1;
}
impl WgslField for f32 {
    const SCALAR: &'static str = "f32";
    const COUNT: usize = 1;
}
impl WgslField for u32 {
    const SCALAR: &'static str = "u32";
    const COUNT: usize = 1;
}
/// Arrays (nested ones too) become one flat WGSL array of the scalar: `[[f64; 25]; 12]` is
/// `array<f64, 300>` (identical layout, stride 8).
impl<T: WgslField, const N: usize> WgslField for [T; N] {
    const SCALAR: &'static str = T::SCALAR;
    const COUNT: usize = T::COUNT * N;
}

macro_rules! gpu_struct {
    (@wgsl_name $name:ident) => { stringify!($name) };
    (@wgsl_name $name:ident $wgsl:ident) => { stringify!($wgsl) };
    (
        $(#[doc = $doc:literal])*
        $(#[wgsl_name($wgsl:ident)])?
        pub struct $name:ident {
            $( $(#[doc = $fdoc:literal])* pub $field:ident : $ty:ty ),* $(,)?
        }
    ) => {
        $(#[doc = $doc])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
        pub struct $name {
            $( $(#[doc = $fdoc])* pub $field: $ty ),*
        }
        impl $name {
            /// The struct's name in WGSL: the Rust name, or the one given by
            /// `#[wgsl_name(…)]` (the f32 mirrors are declared under the f64 mirrors' names).
            pub const WGSL_NAME: &'static str = gpu_struct!(@wgsl_name $name $($wgsl)?);
            /// (field name, byte offset, WGSL type) in declaration order.
            pub fn fields() -> Vec<(&'static str, usize, String)> {
                vec![$( (stringify!($field), core::mem::offset_of!($name, $field), <$ty as WgslField>::wgsl_type()) ),*]
            }
            /// The WGSL declaration of this struct.
            pub fn wgsl_struct() -> String {
                let mut s = format!("struct {} {{\n", Self::WGSL_NAME);
                for (f, _, t) in Self::fields() {
                    s.push_str(&format!("    {f}: {t},\n"));
                }
                s.push_str("}\n");
                s
            }
        }
    };
}

/// Inner length of the nested packed-covariance arrays ([`PackedCov`], [`PackedCovF32`]):
/// `N_COV_UNIQUE` = `PACKED_COV_ROW` × [`PACKED_COV_ROWS`] (300 = 25 × 12). The nesting is
/// only because `Pod` is implemented for arrays up to 32 elements; entry k of the packed
/// triangle is `[k / PACKED_COV_ROW][k % PACKED_COV_ROW]`.
pub const PACKED_COV_ROW: usize = 25;
/// Outer length of [`PackedCov`] (the f32 pair [`PackedCovF32`] has twice as many).
pub const PACKED_COV_ROWS: usize = N_COV_UNIQUE / PACKED_COV_ROW;
const _: () = assert!(PACKED_COV_ROW * PACKED_COV_ROWS == N_COV_UNIQUE && PACKED_COV_ROW <= 32);

/// The packed upper triangle of the 24×24 covariance (300 entries, row by row: (0,0), (0,1),
/// …, (0,23), (1,1), …; the paper's 21 states, then the fixes' Gauss-Markov error `MP`).
/// Nested only because `Pod` is implemented for arrays up to 32 elements; the WGSL view is
/// `array<f64, 300>`.
pub type PackedCov = [[f64; PACKED_COV_ROW]; PACKED_COV_ROWS];

/// The covariance's 3×3 blocks per row in the WGSL kernels (one per state block `POS` … `MP`).
pub const N_BLOCKS: usize = N_STATES / 3;
/// Block pairs (I, J), I ≤ J, of the upper block triangle: the threads per instance the
/// workgroup layout needs at least (one per pair).
pub const N_BLOCK_PAIRS: usize = N_BLOCKS * (N_BLOCKS + 1) / 2;
const _: () = assert!(3 * N_BLOCKS == N_STATES);

/// Index of (i, j), i ≤ j, in the packed upper triangle.
pub const fn packed_index(i: usize, j: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    i * N_STATES - i * (i + 1) / 2 + j
}

gpu_struct! {
    /// One IMU increment as the kernels read it (`ImuSample`), 64 bytes.
    pub struct GpuImu {
        /// Stamped end time, s.
        pub t_s: f64,
        pub dtheta_rad: [f64; 3],
        pub dvel_m_s: [f64; 3],
        pub _pad0: f64,
    }
}

/// Bits of `GpuGnss::flags` (set by the host for the whole batch).
pub mod gnss_flags {
    /// Inside an artificial outage window: withheld from the filter.
    pub const WITHHELD: u32 = 1;
    /// The last withheld fix of its window: the outage drift is measured against it.
    pub const OUTAGE_TARGET: u32 = 2;
}

gpu_struct! {
    /// One GNSS fix (`GnssFix`), 72 bytes. `solution` is `SolutionType::index()`.
    pub struct GpuGnss {
        pub t_s: f64,
        pub lat_rad: f64,
        pub lon_rad: f64,
        pub h_m: f64,
        pub std_ned_m: [f64; 3],
        /// Speed from the previous *pushed* fix (as `Filter::push_gnss` computes it), m/s;
        /// −1 = none. Filled in by the host, which knows the push order.
        pub speed_m_s: f64,
        pub solution: u32,
        /// `gnss_flags` bits.
        pub flags: u32,
    }
}

gpu_struct! {
    /// A truth record (`NavState`), 80 bytes.
    pub struct GpuTruth {
        pub t_s: f64,
        pub lat_rad: f64,
        pub lon_rad: f64,
        pub h_m: f64,
        pub vel_ned_m_s: [f64; 3],
        pub rpy_rad: [f64; 3],
    }
}

gpu_struct! {
    /// Whole-value navigation state and the mechanization's memory (`mech::NavNominal` and
    /// `mech::Mechanizer`), 168 bytes.
    pub struct GpuNav {
        pub lat_rad: f64,
        pub lon_rad: f64,
        pub h_m: f64,
        pub vel_ned_m_s: [f64; 3],
        /// ned_from_body quaternion, (w, x, y, z).
        pub q_ned_from_body: [f64; 4],
        pub prev_dtheta_rad: [f64; 3],
        pub prev_dvel_m_s: [f64; 3],
        pub prev_dt_s: f64,
        /// 1.0 when `prev_*` hold an increment.
        pub has_prev: f64,
        pub prev_dvel_ned_m_s: [f64; 3],
    }
}

/// Bits of `GpuParams::flags`.
pub mod param_flags {
    pub const GATE_INFLATE: u32 = 1;
    pub const NHC: u32 = 2;
    pub const ZUPT: u32 = 4;
    pub const ZIHR: u32 = 8;
    /// `UpdateParams::gnss_robust_way_back_bounded` (`ekf::Gate::Igg3`'s `bounded`).
    pub const WAY_BACK_BOUNDED: u32 = 16;
}

gpu_struct! {
    /// Per-instance filter parameters (`FilterParams`), flattened; 496 bytes.
    pub struct GpuParams {
        pub arw_rad_sqrt_s: [f64; 3],
        pub vrw_m_s_sqrt_s: [f64; 3],
        pub gyro_bias_std_rad_s: [f64; 3],
        pub accel_bias_std_m_s2: [f64; 3],
        pub gyro_scale_std: [f64; 3],
        pub accel_scale_std: [f64; 3],
        /// Gauss-Markov correlation times, s: gyro bias, accel bias, gyro scale, accel scale.
        pub corr_time_s: [f64; 4],
        /// R scale per solution type.
        pub gnss_std_scale: [f64; 4],
        pub gnss_std_floor_m: f64,
        /// χ² gate, 0 = off.
        pub gnss_gate_chi2: f64,
        /// The GNSS judgment (IGG-III band, NIS), k0² = 0: off.
        pub gnss_robust_k0_chi2: f64,
        pub gnss_robust_k1_chi2: f64,
        pub nhc_std_m_s: f64,
        /// 1 / nhc_rate_hz, s.
        pub nhc_interval_s: f64,
        pub nhc_min_speed_m_s: f64,
        pub zupt_std_m_s: f64,
        pub zihr_std_rad: f64,
        pub static_update_interval_s: f64,
        pub static_window_s: f64,
        pub static_accel_std_max_m_s2: f64,
        pub static_gyro_mean_max_rad_s: f64,
        pub static_gnss_speed_max_m_s: f64,
        /// `StaticDetect::filter_speed_max_m_s`, 0 = off.
        pub static_filter_speed_max_m_s: f64,
        /// `StaticDetect::accel_horizontal_max_m_s2`, 0 = off.
        pub static_accel_horizontal_max_m_s2: f64,
        pub lever_arm_body_m: [f64; 3],
        /// vehicle_from_body DCM, row-major (from `vehicle_from_body_rpy_rad`).
        pub vehicle_from_body: [f64; 9],
        /// τ, s: sample i is used at t_stamped(i) − τ.
        pub imu_time_offset_s: f64,
        /// `param_flags` bits.
        pub flags: u32,
        /// Consecutive exclusions before the judgment's way back, 0 = never.
        pub gnss_robust_way_back_n: u32,
        /// The judgment's fault track (`UpdateParams::gnss_fault_*`), step χ² 0 = off.
        pub gnss_fault_step_chi2: f64,
        pub gnss_fault_drift_m: f64,
        pub gnss_fault_max_s: f64,
        /// `UpdateParams::gnss_std_learn_fixes`, 0 = off.
        pub gnss_std_learn_fixes: f64,
        /// The fixes' Gauss-Markov error (`UpdateParams::gnss_multipath_std_scale`, `_tau_s`;
        /// on where both are > 0): its σ as a multiple of the fix's weighted horizontal σ, τ (s).
        pub gnss_multipath_std_scale: f64,
        pub gnss_multipath_tau_s: f64,
    }
}

/// Sentinel for "no index" in u32 fields.
pub const NONE_U32: u32 = u32::MAX;

/// Order of the innovation statistics in `GpuFilterState::stats` (4 values each: count,
/// Σ NIS, Σ NLL, rejected), followed by the GNSS judgment's two counts ([`STATS_GNSS_DOWNWEIGHTED`],
/// [`STATS_GNSS_WAY_BACK`]).
pub const STATS_ORDER: [&str; 4] = ["gnss", "zupt", "nhc", "zihr"];
/// Slot of the GNSS fixes applied down-weighted (`InnovationStats::downweighted`).
pub const STATS_GNSS_DOWNWEIGHTED: usize = 16;
/// Slot of the GNSS fixes taken on the judgment's way back (`InnovationStats::way_back`).
pub const STATS_GNSS_WAY_BACK: usize = 17;
/// Slot of the GNSS fixes excluded on the judgment's fault track (`InnovationStats::fault_track`).
pub const STATS_GNSS_FAULT_TRACK: usize = 18;
/// Length of `GpuFilterState::stats`.
pub const STATS_LEN: usize = 19;
/// Order of the error sums in `GpuFilterState::errs` (4 values each: count, Σe, Σe², max|e|):
/// the seven truth errors at the IMU decimation, the outage drift, then the seven truth errors
/// at the GNSS epochs (`CandidateMetrics::at_gnss`), from index `ERRS_AT_GNSS` on, the
/// seven truth errors of the held-out time blocks (`CandidateMetrics::held_out`), from
/// `ERRS_HELD_OUT` on, then each outage window's maximum drift (`ERRS_OUTAGE_MAX`).
pub const ERRS_ORDER: [&str; ERRS_LEN] = [
    "pos_2d_m",
    "pos_3d_m",
    "vel_2d_m_s",
    "vel_3d_m_s",
    "roll_rad",
    "pitch_rad",
    "heading_rad",
    "outage_drift_2d_m",
    "at_gnss.pos_2d_m",
    "at_gnss.pos_3d_m",
    "at_gnss.vel_2d_m_s",
    "at_gnss.vel_3d_m_s",
    "at_gnss.roll_rad",
    "at_gnss.pitch_rad",
    "at_gnss.heading_rad",
    "held_out.pos_2d_m",
    "held_out.pos_3d_m",
    "held_out.vel_2d_m_s",
    "held_out.vel_3d_m_s",
    "held_out.roll_rad",
    "held_out.pitch_rad",
    "held_out.heading_rad",
    "outage_max_2d_m",
];
/// First index of the GNSS-epoch truth errors in `ERRS_ORDER`.
pub const ERRS_AT_GNSS: usize = 8;
/// First index of the held-out time blocks' truth errors in `ERRS_ORDER`.
pub const ERRS_HELD_OUT: usize = 15;
/// Index of each outage window's maximum drift (`CandidateMetrics::outage_max_2d_m`) in
/// `ERRS_ORDER`.
pub const ERRS_OUTAGE_MAX: usize = 22;
/// Length of `ERRS_ORDER`.
pub const ERRS_LEN: usize = 23;
/// Values per parity in `GpuFilterState::blk_spread` (`metrics::BlockSpread`): blocks, Σn²,
/// Σs² of the seven truth errors, Σs·n of the seven.
pub const BLOCK_SPREAD_LEN: usize = 16;

gpu_struct! {
    /// Per-instance filter state besides the navigation state (`GpuNav`), the covariance
    /// (`PackedCov`) and the static detector's window: the private fields of
    /// `filter::Filter` and of the batch loop `host::run::run_instance`, plus the metric
    /// accumulators. 1912 bytes.
    pub struct GpuFilterState {
        /// Estimated IMU errors: gyro bias (rad/s), accel bias (m/s²), gyro scale, accel scale.
        pub imu_err: [f64; 12],
        pub t_s: f64,
        pub prev_t_end_s: f64,
        /// 1.0 once a first sample set `prev_t_end_s`.
        pub has_prev_t_end: f64,
        /// 1.0 while static.
        pub is_static: f64,
        pub static_since_s: f64,
        pub last_static_update_s: f64,
        pub zihr_heading_rad: f64,
        pub last_nhc_s: f64,
        pub win_sum_dt: f64,
        pub win_sum_f: f64,
        pub win_sum_f2: f64,
        pub win_sum_w: f64,
        /// Σ of the window's horizontal specific force in NED (north, east), m/s².
        pub win_sum_fh: [f64; 2],
        pub prev_ant_valid: f64,
        pub prev_ant_t_s: f64,
        pub prev_ant_lat_rad: f64,
        pub prev_ant_lon_rad: f64,
        pub prev_ant_h_m: f64,
        pub div_t_s: f64,
        /// Running mean of the IMU interval (the static detector's nominal dt), s; 0 = none yet.
        pub mean_dt_s: f64,
        /// Innovation statistics, `STATS_ORDER` × (count, Σ NIS, Σ NLL, rejected), then the
        /// GNSS judgment's counts (`STATS_GNSS_*`).
        pub stats: [f64; STATS_LEN],
        /// Error sums, `ERRS_ORDER` × (count, Σe, Σe², max|e|).
        pub errs: [[f64; 4]; ERRS_LEN],
        /// The time block being accumulated (`metrics::BlockRun`, with time blocks): its
        /// samples and the squared-error sums of the seven truth errors.
        pub blk_n: f64,
        pub blk_s: [f64; 7],
        /// `metrics::BlockSpread` of the fitted then of the held-out blocks,
        /// `BLOCK_SPREAD_LEN` values each.
        pub blk_spread: [f64; 2 * BLOCK_SPREAD_LEN],
        /// The open outage window's largest drift so far (the run cursor's `window_max`), m.
        pub outage_max_m: f64,
        /// `metrics::OutageSpread`: windows, Σ max⁴, Σ end⁴.
        pub outage_spread: [f64; 3],
        /// The previous used step's antenna position (the run cursor's `prev_step`): 1.0 once
        /// set, its time and position.
        pub prev_step_valid: f64,
        pub prev_step_t_s: f64,
        pub prev_step_lat_rad: f64,
        pub prev_step_lon_rad: f64,
        pub prev_step_h_m: f64,
        /// Next GNSS fix to push.
        pub gnss_next: u32,
        /// First pending (pushed, not yet applied) fix.
        pub pend_lo: u32,
        /// Last pushed fix (for the GNSS speed), `NONE_U32` = none.
        pub last_fix: u32,
        pub win_head: u32,
        pub win_len: u32,
        pub rejected_run: u32,
        pub step: u32,
        pub used: u32,
        /// Outage target fix, `NONE_U32` = none.
        pub outage_target: u32,
        pub truth_i: u32,
        /// 1 when the instance stopped (diverged).
        pub done: u32,
        /// `DivergenceReason` code, 0 = none.
        pub div_reason: u32,
        pub div_step: u32,
        /// Slot of this instance's trajectory in the trajectory buffer, `NONE_U32` = none.
        pub traj_slot: u32,
        /// Index of the time block being accumulated (`metrics::BlockRun::index`).
        pub blk_k: u32,
        /// The open outage window's next withheld fix whose drift is still to be measured
        /// (the run cursor's `pending` front).
        pub outage_pend: u32,
        /// The judgment's fault track (`filter_core::PrevFix`, `FaultTrack`): the last fix
        /// judged (1.0 once set; its time, horizontal residual after its update, R, the
        /// filter's horizontal variance after it, 1.0 when the judgment took it), and the
        /// fault in force (1.0 while; the track's innovation, its start).
        pub pf_valid: f64,
        pub pf_t_s: f64,
        pub pf_resid_m: [f64; 2],
        pub pf_r_m2: [f64; 2],
        pub pf_p_post_m2: [f64; 2],
        pub pf_agreed: f64,
        pub fault_active: f64,
        pub fault_innov_m: [f64; 2],
        pub fault_since_s: f64,
        /// `filter_core::GnssNoiseLearned`: ln variance scale, ½|u|² and ½u·u_prev averages
        /// per solution type; the last fix learned from (1.0 once set; its solution index,
        /// time and u).
        pub learn_ln_var_scale: [f64; 4],
        pub learn_c0: [f64; 4],
        pub learn_c1: [f64; 4],
        pub learn_prev_valid: f64,
        pub learn_prev_sol: f64,
        pub learn_prev_t_s: f64,
        pub learn_prev_u: [f64; 2],
        /// Where the last coast across a recording gap ended (1.0 once one did; its time).
        pub coasted: f64,
        pub coast_end_s: f64,
        /// The fixes' Gauss-Markov error (`state::MP`): the estimate m̂ (NED, m; down always
        /// 0), and the last Gauss-Markov step (1.0 once one was taken; its time and the
        /// fix's solution index).
        pub mp_m: [f64; 3],
        pub mp_prev_valid: f64,
        pub mp_prev_t_s: f64,
        pub mp_prev_sol: f64,
    }
}

gpu_struct! {
    /// Uniform block of one filter dispatch, 80 bytes.
    pub struct GpuFilterDispatch {
        /// Flag an instance when its 3D position error exceeds this, m.
        pub error_bound_m: f64,
        /// Largest truth gap bridged by interpolation, s.
        pub truth_max_gap_s: f64,
        /// Time blocks of the truth errors (`metrics::TruthBlocks`): the first block's start
        /// (s, the drive's time base) and the blocks' length (s); length 0 = no blocks.
        pub truth_block_start_s: f64,
        pub truth_block_length_s: f64,
        pub first_sample: u32,
        pub n_samples: u32,
        pub first_instance: u32,
        pub n_instances: u32,
        pub n_gnss: u32,
        pub n_truth: u32,
        /// Capacity of each instance's static-detector window (entries).
        pub win_cap: u32,
        /// Compare with truth every n-th used step (0 = never).
        pub eval_every_n: u32,
        /// Record a trajectory point every n-th used step of the instances that have a
        /// `traj_slot` (0 = never).
        pub traj_every_n: u32,
        /// Trajectory points per slot.
        pub traj_cap: u32,
        /// 1: the drive's increments cover one sample interval each
        /// (`ImuIncrementSpan::SampleInterval`): fill in dropped samples
        /// (`FilterCore::dropped_fill`); 0: nothing is filled in.
        pub imu_fill_dropped: u32,
        // scalars, not an array: uniform arrays need a 16-byte stride
        pub _pad3: u32,
    }
}

gpu_struct! {
    /// One recorded trajectory point of an instance that asked for its trajectory (the top-k
    /// replay), written by the kernel after the step's updates and truth check, at the same
    /// steps where the CPU replay (`host::replay`) samples: every `traj_every_n`-th used IMU
    /// step. 336 bytes.
    pub struct GpuTrajPoint {
        pub t_s: f64,
        pub lat_rad: f64,
        pub lon_rad: f64,
        pub h_m: f64,
        pub vel_ned_m_s: [f64; 3],
        /// ned_from_body (w, x, y, z).
        pub q_ned_from_body: [f64; 4],
        /// Estimated IMU errors, as `GpuFilterState::imu_err`.
        pub imu_err: [f64; 12],
        /// Variances of δr N/E/D (m²), δv N/E/D (m²/s²), φ N/E/D (rad²), then cov(φ_N, φ_E).
        pub cov_nav: [f64; 10],
        /// (accepted count, Σ NIS) of GNSS, ZUPT, NHC, ZIHR so far (`STATS_ORDER`).
        pub stats: [f64; 8],
        /// 1 where the kernel wrote the point (the host clears the buffer to 0 first).
        pub valid: f64,
    }
}

/// Conversion of a domain type to its GPU mirror — the one place where each is done.
pub trait ToGpu {
    type Gpu: Pod;
    fn to_gpu(&self) -> Self::Gpu;
}

impl ToGpu for ImuSample {
    type Gpu = GpuImu;
    fn to_gpu(&self) -> GpuImu {
        GpuImu { t_s: self.t_s, dtheta_rad: self.dtheta_rad, dvel_m_s: self.dvel_m_s, _pad0: 0.0 }
    }
}

impl ToGpu for GnssFix {
    type Gpu = GpuGnss;
    fn to_gpu(&self) -> GpuGnss {
        GpuGnss {
            t_s: self.t_s,
            lat_rad: self.lat_rad,
            lon_rad: self.lon_rad,
            h_m: self.h_m,
            std_ned_m: self.std_ned_m,
            speed_m_s: -1.0,
            solution: self.solution.index() as u32,
            flags: 0,
        }
    }
}

impl ToGpu for NavState {
    type Gpu = GpuTruth;
    fn to_gpu(&self) -> GpuTruth {
        GpuTruth {
            t_s: self.t_s,
            lat_rad: self.lat_rad,
            lon_rad: self.lon_rad,
            h_m: self.h_m,
            vel_ned_m_s: self.vel_ned_m_s,
            rpy_rad: self.rpy_rad,
        }
    }
}

impl ToGpu for crate::mech::NavNominal {
    type Gpu = GpuNav;
    /// A fresh mechanization (no previous increment).
    fn to_gpu(&self) -> GpuNav {
        let q = self.ned_from_body.into_inner();
        GpuNav {
            lat_rad: self.lat_rad,
            lon_rad: self.lon_rad,
            h_m: self.h_m,
            vel_ned_m_s: self.vel_ned_m_s.into(),
            q_ned_from_body: [q.w, q.i, q.j, q.k],
            prev_dtheta_rad: [0.0; 3],
            prev_dvel_m_s: [0.0; 3],
            prev_dt_s: 0.0,
            has_prev: 0.0,
            prev_dvel_ned_m_s: [0.0; 3],
        }
    }
}

impl ToGpu for FilterParams {
    type Gpu = GpuParams;
    fn to_gpu(&self) -> GpuParams {
        let n = &self.imu_noise;
        let u = &self.updates;
        let s = &self.static_detect;
        // Filter::new: vehicle_from_body = dcm_from_euler(rpy)ᵀ
        let c = crate::rot::dcm_from_euler(&self.vehicle_from_body_rpy_rad).transpose();
        let mut vfb = [0.0; 9];
        for r in 0..3 {
            for k in 0..3 {
                vfb[3 * r + k] = c[(r, k)];
            }
        }
        let mut flags = 0;
        if u.gnss_gate_inflate {
            flags |= param_flags::GATE_INFLATE;
        }
        if u.nhc_enabled {
            flags |= param_flags::NHC;
        }
        if u.zupt_enabled {
            flags |= param_flags::ZUPT;
        }
        if u.zihr_enabled {
            flags |= param_flags::ZIHR;
        }
        if u.gnss_robust_way_back_bounded {
            flags |= param_flags::WAY_BACK_BOUNDED;
        }
        GpuParams {
            arw_rad_sqrt_s: n.arw_rad_sqrt_s,
            vrw_m_s_sqrt_s: n.vrw_m_s_sqrt_s,
            gyro_bias_std_rad_s: n.gyro_bias_std_rad_s,
            accel_bias_std_m_s2: n.accel_bias_std_m_s2,
            gyro_scale_std: n.gyro_scale_std,
            accel_scale_std: n.accel_scale_std,
            corr_time_s: n.corr_time_s,
            gnss_std_scale: u.gnss_std_scale,
            gnss_std_floor_m: u.gnss_std_floor_m,
            gnss_gate_chi2: u.gnss_gate_chi2,
            gnss_robust_k0_chi2: u.gnss_robust_k0_chi2,
            gnss_robust_k1_chi2: u.gnss_robust_k1_chi2,
            nhc_std_m_s: u.nhc_std_m_s,
            nhc_interval_s: 1.0 / u.nhc_rate_hz,
            nhc_min_speed_m_s: u.nhc_min_speed_m_s,
            zupt_std_m_s: u.zupt_std_m_s,
            zihr_std_rad: u.zihr_std_rad,
            static_update_interval_s: u.static_update_interval_s,
            static_window_s: s.window_s,
            static_accel_std_max_m_s2: s.accel_std_max_m_s2,
            static_gyro_mean_max_rad_s: s.gyro_mean_max_rad_s,
            static_gnss_speed_max_m_s: s.gnss_speed_max_m_s,
            static_filter_speed_max_m_s: s.filter_speed_max_m_s,
            static_accel_horizontal_max_m_s2: s.accel_horizontal_max_m_s2,
            lever_arm_body_m: self.lever_arm_body_m,
            vehicle_from_body: vfb,
            imu_time_offset_s: self.imu_time_offset_s,
            flags,
            gnss_robust_way_back_n: u.gnss_robust_way_back_n,
            gnss_fault_step_chi2: u.gnss_fault_step_chi2,
            gnss_fault_drift_m: u.gnss_fault_drift_m,
            gnss_fault_max_s: u.gnss_fault_max_s,
            gnss_std_learn_fixes: u.gnss_std_learn_fixes,
            gnss_multipath_std_scale: u.gnss_multipath_std_scale,
            gnss_multipath_tau_s: u.gnss_multipath_tau_s,
        }
    }
}

// ------------------------------------------------------------------------------------------
// The f32 variant (adapters without SHADER_F64). Whole values that need more than 24 bits
// are double-floats ("df64": an unevaluated sum hi + lo of two f32, |lo| ≤ ½ ulp(hi), about
// 48 significant bits): geodetic positions,
// velocity, the attitude quaternion, the IMU increments, the static detector's window sums
// and the metric accumulators. The covariance and everything derived from it (gains,
// innovations, NIS) are plain f32, with the bias and scale-factor error states scaled by
// the power-of-two constants of [`f32_scale`].

/// A df64 pair (hi, lo) with hi = round-to-f32(x) and lo = round-to-f32(x − hi).
pub fn split_df(x: f64) -> [f32; 2] {
    let hi = x as f32;
    let lo = if hi.is_finite() { (x - hi as f64) as f32 } else { 0.0 };
    [hi, lo]
}

/// The f64 value of a df64 pair.
pub fn join_df(v: [f32; 2]) -> f64 {
    v[0] as f64 + v[1] as f64
}

fn split3(v: [f64; 3]) -> ([f32; 3], [f32; 3]) {
    let s = v.map(split_df);
    (s.map(|x| x[0]), s.map(|x| x[1]))
}

fn f32s<const N: usize>(v: [f64; N]) -> [f32; N] {
    v.map(|x| x as f32)
}

/// Scaling of the error states in the f32 covariance: state i is stored as δx_i / s_i. Powers
/// of two, so scaling itself is exact; it moves the bias and scale-factor variances (1e-14
/// rad²/s², 1e-8) up to O(1e-2 … 1e4), away from the bottom of f32's range where products
/// like P_bg·Φ² (1e-19) and Q terms (1e-20) would lose precision to denormals or flush.
pub mod f32_scale {
    /// Gyro bias unit: 2⁻²⁰ rad/s ≈ 9.5e-7 rad/s ≈ 0.197 °/h.
    pub const BG: f64 = 1.0 / 1048576.0;
    /// Accelerometer bias unit: 2⁻¹⁰ m/s² ≈ 1e-3 m/s² ≈ 100 µg.
    pub const BA: f64 = 1.0 / 1024.0;
    /// Gyro scale-factor unit: 2⁻²⁰ ≈ 0.95 ppm.
    pub const SG: f64 = 1.0 / 1048576.0;
    /// Accelerometer scale-factor unit: 2⁻²⁰ ≈ 0.95 ppm.
    pub const SA: f64 = 1.0 / 1048576.0;
    /// Scale of state `i` (position m, velocity m/s, attitude rad, the fixes' Gauss-Markov
    /// error `MP` m: 1).
    pub const fn of_state(i: usize) -> f64 {
        use crate::state as s;
        if i >= s::MP && i < s::MP + 3 {
            1.0
        } else if i >= s::SA && i < s::SA + 3 {
            SA
        } else if i >= s::SG && i < s::SG + 3 {
            SG
        } else if i >= s::BA && i < s::BA + 3 {
            BA
        } else if i >= s::BG && i < s::BG + 3 {
            BG
        } else {
            1.0
        }
    }
}

/// The scaled f32 covariance as a compensated pair: the packed upper triangle (same order as
/// [`PackedCov`]) of the hi parts (rows 0..12), then that of the lo parts (rows 12..24);
/// P_ij / (s_i s_j) = hi + lo with |lo| ≤ ½ ulp(hi) (`filter_f32.wgsl` adds every change of P
/// to the pair by two_sum).
pub type PackedCovF32 = [[f32; PACKED_COV_ROW]; 2 * PACKED_COV_ROWS];

/// The f32 covariance of an f64 one: P_ij / (s_i s_j) split into hi + lo.
pub fn cov_to_f32(p: &PackedCov) -> PackedCovF32 {
    let (w, n) = (PACKED_COV_ROW, PACKED_COV_ROWS);
    let mut out = [[0.0f32; PACKED_COV_ROW]; 2 * PACKED_COV_ROWS];
    for i in 0..N_STATES {
        for j in i..N_STATES {
            let k = packed_index(i, j);
            let v = p[k / w][k % w] / (f32_scale::of_state(i) * f32_scale::of_state(j));
            let hi = v as f32;
            out[k / w][k % w] = hi;
            out[n + k / w][k % w] = (v - hi as f64) as f32;
        }
    }
    out
}

/// The f64 (unscaled) covariance of an f32 one.
pub fn cov_from_f32(p: &PackedCovF32) -> PackedCov {
    let (w, n) = (PACKED_COV_ROW, PACKED_COV_ROWS);
    let mut out = [[0.0f64; PACKED_COV_ROW]; PACKED_COV_ROWS];
    for i in 0..N_STATES {
        for j in i..N_STATES {
            let k = packed_index(i, j);
            out[k / w][k % w] =
                (p[k / w][k % w] as f64 + p[n + k / w][k % w] as f64) * f32_scale::of_state(i) * f32_scale::of_state(j);
        }
    }
    out
}

/// Coarse part of a "never" time (the CPU's −∞; f64's −1e300 sentinel).
pub const F32_NEVER_S: f64 = -1.0e30;

/// Times of the f32 kernel are exact copies of the f64 stamps: t = c + f with c a multiple of
/// the drive's time unit u (a power of two chosen so that |c|/u < 2²³: c is exact in f32) and
/// f ∈ [0, u) a df64 pair (f has ≤ 30 significant bits on the f64 grid of t, so it is exact).
/// With that, time differences, the static detector's window sums and the comparisons of
/// times with intervals are exact as in the CPU filter, whose f64 times sit on a grid; a plain
/// df64 time (48 bits) would be off by about one f64 ulp and flip the CPU's exact ties
/// (a 200 Hz grid stamp against a 1 s window or a 20 Hz NHC interval).
pub fn time_unit_for(max_abs_t_s: f64) -> f64 {
    let m = max_abs_t_s.abs().max(1.0);
    let k = (m.log2().ceil() as i32 - 23).max(-8);
    2f64.powi(k)
}

/// (c, f_hi, f_lo) of `t` for time unit `unit`.
pub fn split_time(t: f64, unit: f64) -> [f32; 3] {
    if t <= -1.0e299 {
        return [F32_NEVER_S as f32, 0.0, 0.0];
    }
    let c = (t / unit).floor() * unit;
    let f = split_df(t - c);
    [c as f32, f[0], f[1]]
}

/// The f64 time of (c, f_hi, f_lo).
pub fn join_time(t: [f32; 3]) -> f64 {
    if t[0] as f64 <= F32_NEVER_S * 0.5 {
        -1e300
    } else {
        t[0] as f64 + (t[1] as f64 + t[2] as f64)
    }
}

/// The f64 grid (ulp) of a time `t`: the CPU rounds t − τ to it.
pub fn time_grid(t: f64) -> f32 {
    let e = ((t.abs().max(1e-300)).to_bits() >> 52) as i32 - 1023;
    2f64.powi(e - 52).max(f32::MIN_POSITIVE as f64) as f32
}

gpu_struct! {
    /// `GpuImu` for the f32 kernel, 64 bytes: the exact stamp, increments as df64.
    #[wgsl_name(GpuImu)]
    pub struct GpuImuF32 {
        /// Stamped end time, s (`split_time`).
        pub t_s: [f32; 3],
        /// f64 grid of the stamp (`time_grid`), s.
        pub t_grid_s: f32,
        pub dtheta_rad_hi: [f32; 3],
        pub dtheta_rad_lo: [f32; 3],
        pub dvel_m_s_hi: [f32; 3],
        pub dvel_m_s_lo: [f32; 3],
    }
}

gpu_struct! {
    /// `GpuGnss` for the f32 kernel, 60 bytes.
    #[wgsl_name(GpuGnss)]
    pub struct GpuGnssF32 {
        pub t_s: [f32; 3],
        pub lat_rad: [f32; 2],
        pub lon_rad: [f32; 2],
        pub h_m: [f32; 2],
        pub std_ned_m: [f32; 3],
        pub speed_m_s: f32,
        pub solution: u32,
        pub flags: u32,
    }
}

gpu_struct! {
    /// `GpuTruth` for the f32 kernel, 96 bytes.
    #[wgsl_name(GpuTruth)]
    pub struct GpuTruthF32 {
        pub t_s: [f32; 3],
        pub lat_rad: [f32; 2],
        pub lon_rad: [f32; 2],
        pub h_m: [f32; 2],
        pub vel_ned_m_s: [f32; 3],
        /// Roll, pitch, yaw as df64 directions: (cos hi, cos lo, sin hi, sin lo) each (the
        /// attitude errors are angles between directions, exact in df64).
        pub att_cos_sin: [f32; 12],
    }
}

gpu_struct! {
    /// `GpuNav` for the f32 kernel, 124 bytes: position, velocity and attitude as df64; the
    /// mechanization's memory (only used for second-order terms) in f32.
    #[wgsl_name(GpuNav)]
    pub struct GpuNavF32 {
        pub lat_rad: [f32; 2],
        pub lon_rad: [f32; 2],
        pub h_m: [f32; 2],
        pub vel_ned_m_s_hi: [f32; 3],
        pub vel_ned_m_s_lo: [f32; 3],
        /// ned_from_body (w, x, y, z), hi and lo parts.
        pub q_ned_from_body_hi: [f32; 4],
        pub q_ned_from_body_lo: [f32; 4],
        pub prev_dtheta_rad: [f32; 3],
        pub prev_dvel_m_s: [f32; 3],
        pub prev_dt_s: f32,
        pub has_prev: f32,
        pub prev_dvel_ned_m_s: [f32; 3],
    }
}

gpu_struct! {
    /// `GpuParams` for the f32 kernel, 280 bytes. The bias and scale-factor σ are in the
    /// units of [`f32_scale`]; the intervals that are compared with time differences, and τ,
    /// are df64.
    #[wgsl_name(GpuParams)]
    pub struct GpuParamsF32 {
        pub arw_rad_sqrt_s: [f32; 3],
        pub vrw_m_s_sqrt_s: [f32; 3],
        /// σ / f32_scale::BG.
        pub gyro_bias_std_scaled: [f32; 3],
        /// σ / f32_scale::BA.
        pub accel_bias_std_scaled: [f32; 3],
        /// σ / f32_scale::SG.
        pub gyro_scale_std_scaled: [f32; 3],
        /// σ / f32_scale::SA.
        pub accel_scale_std_scaled: [f32; 3],
        pub corr_time_s: [f32; 4],
        pub gnss_std_scale: [f32; 4],
        pub gnss_std_floor_m: f32,
        pub gnss_gate_chi2: f32,
        pub gnss_robust_k0_chi2: f32,
        pub gnss_robust_k1_chi2: f32,
        pub nhc_std_m_s: f32,
        pub nhc_interval_s: [f32; 2],
        pub nhc_min_speed_m_s: f32,
        pub zupt_std_m_s: f32,
        pub zihr_std_rad: f32,
        pub static_update_interval_s: [f32; 2],
        pub static_window_s: [f32; 2],
        /// 0.9 × static_window_s, rounded in f64 as the CPU filter does.
        pub static_window_min_s: [f32; 2],
        pub static_accel_std_max_m_s2: f32,
        pub static_gyro_mean_max_rad_s: f32,
        pub static_gnss_speed_max_m_s: f32,
        pub static_filter_speed_max_m_s: f32,
        pub static_accel_horizontal_max_m_s2: f32,
        pub lever_arm_body_m: [f32; 3],
        pub vehicle_from_body: [f32; 9],
        /// τ (`split_time`).
        pub imu_time_offset_s: [f32; 3],
        pub flags: u32,
        pub gnss_robust_way_back_n: u32,
        pub gnss_fault_step_chi2: f32,
        pub gnss_fault_drift_m: f32,
        pub gnss_fault_max_s: f32,
        pub gnss_std_learn_fixes: f32,
        pub gnss_multipath_std_scale: f32,
        pub gnss_multipath_tau_s: f32,
    }
}

gpu_struct! {
    /// `GpuFilterState` for the f32 kernel, 1768 bytes. Times exact (`split_time`), sums df64;
    /// `stats` and `errs` hold df64 pairs in the order of `GpuFilterState`'s arrays.
    #[wgsl_name(GpuFilterState)]
    pub struct GpuFilterStateF32 {
        pub imu_err: [f32; 12],
        pub t_s: [f32; 3],
        pub prev_t_end_s: [f32; 3],
        pub has_prev_t_end: f32,
        pub is_static: f32,
        pub static_since_s: [f32; 3],
        pub last_static_update_s: [f32; 3],
        /// ZIHR reference heading as a df64 direction (cos ψ hi, lo, sin ψ hi, lo): the
        /// innovation is the angle between it and the current heading direction, exact where
        /// a difference of two f32 headings would be off by 2e-7 rad.
        pub zihr_heading: [f32; 4],
        pub last_nhc_s: [f32; 3],
        pub win_sum_dt: [f32; 2],
        pub win_sum_f: [f32; 2],
        pub win_sum_f2: [f32; 2],
        pub win_sum_w: [f32; 2],
        /// df64 north then east.
        pub win_sum_fh: [f32; 4],
        pub prev_ant_valid: f32,
        pub prev_ant_t_s: [f32; 3],
        pub prev_ant_lat_rad: [f32; 2],
        pub prev_ant_lon_rad: [f32; 2],
        pub prev_ant_h_m: [f32; 2],
        pub div_t_s: [f32; 3],
        pub mean_dt_s: f32,
        pub stats: [f32; 2 * STATS_LEN],
        pub errs: [[f32; 8]; ERRS_LEN],
        pub blk_n: [f32; 2],
        pub blk_s: [f32; 14],
        pub blk_spread: [f32; 4 * BLOCK_SPREAD_LEN],
        pub outage_max_m: f32,
        /// df64 pairs of `GpuFilterState::outage_spread`.
        pub outage_spread: [f32; 6],
        pub prev_step_valid: f32,
        pub prev_step_t_s: [f32; 3],
        pub prev_step_lat_rad: [f32; 2],
        pub prev_step_lon_rad: [f32; 2],
        pub prev_step_h_m: [f32; 2],
        pub gnss_next: u32,
        pub pend_lo: u32,
        pub last_fix: u32,
        pub win_head: u32,
        pub win_len: u32,
        pub rejected_run: u32,
        pub step: u32,
        pub used: u32,
        pub outage_target: u32,
        pub truth_i: u32,
        pub done: u32,
        pub div_reason: u32,
        pub div_step: u32,
        pub traj_slot: u32,
        pub blk_k: u32,
        pub outage_pend: u32,
        pub pf_valid: f32,
        pub pf_t_s: [f32; 3],
        pub pf_resid_m: [f32; 2],
        pub pf_r_m2: [f32; 2],
        pub pf_p_post_m2: [f32; 2],
        pub pf_agreed: f32,
        pub fault_active: f32,
        pub fault_innov_m: [f32; 2],
        pub fault_since_s: [f32; 3],
        pub learn_ln_var_scale: [f32; 4],
        pub learn_c0: [f32; 4],
        pub learn_c1: [f32; 4],
        pub learn_prev_valid: f32,
        pub learn_prev_sol: f32,
        pub learn_prev_t_s: [f32; 3],
        pub learn_prev_u: [f32; 2],
        pub coasted: f32,
        pub coast_end_s: [f32; 3],
        pub mp_m: [f32; 3],
        pub mp_prev_valid: f32,
        pub mp_prev_t_s: [f32; 3],
        pub mp_prev_sol: f32,
    }
}

gpu_struct! {
    /// `GpuFilterDispatch` for the f32 kernel (uniform), 80 bytes.
    #[wgsl_name(GpuFilterDispatch)]
    pub struct GpuFilterDispatchF32 {
        pub error_bound_m: f32,
        pub truth_max_gap_s: f32,
        pub first_sample: u32,
        pub n_samples: u32,
        pub first_instance: u32,
        pub n_instances: u32,
        pub n_gnss: u32,
        pub n_truth: u32,
        pub win_cap: u32,
        pub eval_every_n: u32,
        /// 1.0: the df64 library's `df_one`, a value the shader compiler cannot fold.
        pub opaque_one: f32,
        /// The drive's time unit (`time_unit_for`), s.
        pub time_unit_s: f32,
        pub traj_every_n: u32,
        pub traj_cap: u32,
        pub imu_fill_dropped: u32,
        /// `GpuFilterDispatch::truth_block_start_s` as a time (`split_time`) and the length
        /// as df64 (scalars: uniform arrays need a 16-byte stride).
        pub truth_block_start_c: f32,
        pub truth_block_start_hi: f32,
        pub truth_block_start_lo: f32,
        pub truth_block_length_hi: f32,
        pub truth_block_length_lo: f32,
    }
}

gpu_struct! {
    /// `GpuTrajPoint` of the f32 kernel, 288 bytes: time exact (`split_time`), position,
    /// velocity and attitude df64, the covariance entries as the kernel's compensated pair.
    #[wgsl_name(GpuTrajPoint)]
    pub struct GpuTrajPointF32 {
        pub t_s: [f32; 3],
        pub lat_rad: [f32; 2],
        pub lon_rad: [f32; 2],
        pub h_m: [f32; 2],
        pub vel_ned_m_s_hi: [f32; 3],
        pub vel_ned_m_s_lo: [f32; 3],
        pub q_ned_from_body_hi: [f32; 4],
        pub q_ned_from_body_lo: [f32; 4],
        pub imu_err: [f32; 12],
        pub cov_nav_hi: [f32; 10],
        pub cov_nav_lo: [f32; 10],
        /// df64 pairs in the order of `GpuTrajPoint::stats`.
        pub stats: [f32; 16],
        pub valid: f32,
    }
}

impl GpuTrajPointF32 {
    /// Back to the f64 mirror (the one conversion; position, velocity, attitude and times
    /// as the f32 kernel's nav state converts, `GpuNavF32::to_f64`).
    pub fn to_f64(&self) -> GpuTrajPoint {
        let j3 = |h: [f32; 3], l: [f32; 3]| [0, 1, 2].map(|i| h[i] as f64 + l[i] as f64);
        GpuTrajPoint {
            t_s: join_time(self.t_s),
            lat_rad: join_df(self.lat_rad),
            lon_rad: join_df(self.lon_rad),
            h_m: join_df(self.h_m),
            vel_ned_m_s: j3(self.vel_ned_m_s_hi, self.vel_ned_m_s_lo),
            q_ned_from_body: [0, 1, 2, 3]
                .map(|i| self.q_ned_from_body_hi[i] as f64 + self.q_ned_from_body_lo[i] as f64),
            imu_err: self.imu_err.map(|x| x as f64),
            // position, velocity and attitude states are unscaled in the f32 kernel
            cov_nav: std::array::from_fn(|i| self.cov_nav_hi[i] as f64 + self.cov_nav_lo[i] as f64),
            stats: std::array::from_fn(|k| join_df([self.stats[2 * k], self.stats[2 * k + 1]])),
            valid: self.valid as f64,
        }
    }
}

/// Conversion of an f64 GPU mirror to its f32-kernel mirror — the one place where each is
/// done. `t0` is the drive's time unit (`time_unit_for`; times become `split_time(t, t0)`).
pub trait ToF32 {
    type F32: Pod;
    fn to_f32(&self, t0: f64) -> Self::F32;
}

impl ToF32 for GpuImu {
    type F32 = GpuImuF32;
    fn to_f32(&self, t0: f64) -> GpuImuF32 {
        let (th, tl) = split3(self.dtheta_rad);
        let (vh, vl) = split3(self.dvel_m_s);
        GpuImuF32 {
            t_s: split_time(self.t_s, t0),
            t_grid_s: time_grid(self.t_s),
            dtheta_rad_hi: th,
            dtheta_rad_lo: tl,
            dvel_m_s_hi: vh,
            dvel_m_s_lo: vl,
        }
    }
}

impl ToF32 for GpuGnss {
    type F32 = GpuGnssF32;
    fn to_f32(&self, t0: f64) -> GpuGnssF32 {
        GpuGnssF32 {
            t_s: split_time(self.t_s, t0),
            lat_rad: split_df(self.lat_rad),
            lon_rad: split_df(self.lon_rad),
            h_m: split_df(self.h_m),
            std_ned_m: f32s(self.std_ned_m),
            speed_m_s: self.speed_m_s as f32,
            solution: self.solution,
            flags: self.flags,
        }
    }
}

impl ToF32 for GpuTruth {
    type F32 = GpuTruthF32;
    fn to_f32(&self, t0: f64) -> GpuTruthF32 {
        let mut cs = [0.0f32; 12];
        for k in 0..3 {
            let (c, s) = (split_df(self.rpy_rad[k].cos()), split_df(self.rpy_rad[k].sin()));
            cs[4 * k..4 * k + 4].copy_from_slice(&[c[0], c[1], s[0], s[1]]);
        }
        GpuTruthF32 {
            t_s: split_time(self.t_s, t0),
            lat_rad: split_df(self.lat_rad),
            lon_rad: split_df(self.lon_rad),
            h_m: split_df(self.h_m),
            vel_ned_m_s: f32s(self.vel_ned_m_s),
            att_cos_sin: cs,
        }
    }
}

impl ToF32 for GpuNav {
    type F32 = GpuNavF32;
    fn to_f32(&self, _t0: f64) -> GpuNavF32 {
        let (vh, vl) = split3(self.vel_ned_m_s);
        let q = self.q_ned_from_body.map(split_df);
        GpuNavF32 {
            lat_rad: split_df(self.lat_rad),
            lon_rad: split_df(self.lon_rad),
            h_m: split_df(self.h_m),
            vel_ned_m_s_hi: vh,
            vel_ned_m_s_lo: vl,
            q_ned_from_body_hi: q.map(|x| x[0]),
            q_ned_from_body_lo: q.map(|x| x[1]),
            prev_dtheta_rad: f32s(self.prev_dtheta_rad),
            prev_dvel_m_s: f32s(self.prev_dvel_m_s),
            prev_dt_s: self.prev_dt_s as f32,
            has_prev: self.has_prev as f32,
            prev_dvel_ned_m_s: f32s(self.prev_dvel_ned_m_s),
        }
    }
}

impl GpuNavF32 {
    /// Back to the f64 mirror (for metrics and read-back).
    pub fn to_f64(&self) -> GpuNav {
        let j3 = |h: [f32; 3], l: [f32; 3]| [0, 1, 2].map(|i| h[i] as f64 + l[i] as f64);
        let q = [0, 1, 2, 3].map(|i| self.q_ned_from_body_hi[i] as f64 + self.q_ned_from_body_lo[i] as f64);
        GpuNav {
            lat_rad: join_df(self.lat_rad),
            lon_rad: join_df(self.lon_rad),
            h_m: join_df(self.h_m),
            vel_ned_m_s: j3(self.vel_ned_m_s_hi, self.vel_ned_m_s_lo),
            q_ned_from_body: q,
            prev_dtheta_rad: self.prev_dtheta_rad.map(|x| x as f64),
            prev_dvel_m_s: self.prev_dvel_m_s.map(|x| x as f64),
            prev_dt_s: self.prev_dt_s as f64,
            has_prev: self.has_prev as f64,
            prev_dvel_ned_m_s: self.prev_dvel_ned_m_s.map(|x| x as f64),
        }
    }
}

impl ToF32 for GpuParams {
    type F32 = GpuParamsF32;
    fn to_f32(&self, t0: f64) -> GpuParamsF32 {
        let sc = |v: [f64; 3], s: f64| v.map(|x| (x / s) as f32);
        GpuParamsF32 {
            arw_rad_sqrt_s: f32s(self.arw_rad_sqrt_s),
            vrw_m_s_sqrt_s: f32s(self.vrw_m_s_sqrt_s),
            gyro_bias_std_scaled: sc(self.gyro_bias_std_rad_s, f32_scale::BG),
            accel_bias_std_scaled: sc(self.accel_bias_std_m_s2, f32_scale::BA),
            gyro_scale_std_scaled: sc(self.gyro_scale_std, f32_scale::SG),
            accel_scale_std_scaled: sc(self.accel_scale_std, f32_scale::SA),
            corr_time_s: f32s(self.corr_time_s),
            gnss_std_scale: f32s(self.gnss_std_scale),
            gnss_std_floor_m: self.gnss_std_floor_m as f32,
            gnss_gate_chi2: self.gnss_gate_chi2 as f32,
            gnss_robust_k0_chi2: self.gnss_robust_k0_chi2 as f32,
            gnss_robust_k1_chi2: self.gnss_robust_k1_chi2 as f32,
            nhc_std_m_s: self.nhc_std_m_s as f32,
            nhc_interval_s: split_df(self.nhc_interval_s),
            nhc_min_speed_m_s: self.nhc_min_speed_m_s as f32,
            zupt_std_m_s: self.zupt_std_m_s as f32,
            zihr_std_rad: self.zihr_std_rad as f32,
            static_update_interval_s: split_df(self.static_update_interval_s),
            static_window_s: split_df(self.static_window_s),
            static_window_min_s: split_df(0.9 * self.static_window_s),
            static_accel_std_max_m_s2: self.static_accel_std_max_m_s2 as f32,
            static_gyro_mean_max_rad_s: self.static_gyro_mean_max_rad_s as f32,
            static_gnss_speed_max_m_s: self.static_gnss_speed_max_m_s as f32,
            static_filter_speed_max_m_s: self.static_filter_speed_max_m_s as f32,
            static_accel_horizontal_max_m_s2: self.static_accel_horizontal_max_m_s2 as f32,
            lever_arm_body_m: f32s(self.lever_arm_body_m),
            vehicle_from_body: f32s(self.vehicle_from_body),
            imu_time_offset_s: split_time(self.imu_time_offset_s, t0),
            flags: self.flags,
            gnss_robust_way_back_n: self.gnss_robust_way_back_n,
            gnss_fault_step_chi2: self.gnss_fault_step_chi2 as f32,
            gnss_fault_drift_m: self.gnss_fault_drift_m as f32,
            gnss_fault_max_s: self.gnss_fault_max_s as f32,
            gnss_std_learn_fixes: self.gnss_std_learn_fixes as f32,
            gnss_multipath_std_scale: self.gnss_multipath_std_scale as f32,
            gnss_multipath_tau_s: self.gnss_multipath_tau_s as f32,
        }
    }
}

impl ToF32 for GpuFilterState {
    type F32 = GpuFilterStateF32;
    fn to_f32(&self, t0: f64) -> GpuFilterStateF32 {
        let mut stats = [0.0f32; 2 * STATS_LEN];
        for (k, v) in self.stats.iter().enumerate() {
            let d = split_df(*v);
            stats[2 * k] = d[0];
            stats[2 * k + 1] = d[1];
        }
        let mut errs = [[0.0f32; 8]; ERRS_LEN];
        for (k, v) in self.errs.as_flattened().iter().enumerate() {
            let d = split_df(*v);
            errs[k / 4][2 * (k % 4)] = d[0];
            errs[k / 4][2 * (k % 4) + 1] = d[1];
        }
        fn pairs<const N: usize, const M: usize>(v: &[f64; N]) -> [f32; M] {
            let mut o = [0.0f32; M];
            for (k, x) in v.iter().enumerate() {
                let d = split_df(*x);
                o[2 * k] = d[0];
                o[2 * k + 1] = d[1];
            }
            o
        }
        let t = |x: f64| split_time(x, t0);
        GpuFilterStateF32 {
            imu_err: self.imu_err.map(|x| x as f32),
            t_s: t(self.t_s),
            prev_t_end_s: t(self.prev_t_end_s),
            has_prev_t_end: self.has_prev_t_end as f32,
            is_static: self.is_static as f32,
            static_since_s: t(self.static_since_s),
            last_static_update_s: t(self.last_static_update_s),
            zihr_heading: {
                let (c, s) = (split_df(self.zihr_heading_rad.cos()), split_df(self.zihr_heading_rad.sin()));
                [c[0], c[1], s[0], s[1]]
            },
            last_nhc_s: t(self.last_nhc_s),
            win_sum_dt: split_df(self.win_sum_dt),
            win_sum_f: split_df(self.win_sum_f),
            win_sum_f2: split_df(self.win_sum_f2),
            win_sum_w: split_df(self.win_sum_w),
            win_sum_fh: {
                let (n, e) = (split_df(self.win_sum_fh[0]), split_df(self.win_sum_fh[1]));
                [n[0], n[1], e[0], e[1]]
            },
            prev_ant_valid: self.prev_ant_valid as f32,
            prev_ant_t_s: t(self.prev_ant_t_s),
            prev_ant_lat_rad: split_df(self.prev_ant_lat_rad),
            prev_ant_lon_rad: split_df(self.prev_ant_lon_rad),
            prev_ant_h_m: split_df(self.prev_ant_h_m),
            div_t_s: t(self.div_t_s),
            mean_dt_s: self.mean_dt_s as f32,
            stats,
            errs,
            blk_n: split_df(self.blk_n),
            blk_s: pairs(&self.blk_s),
            blk_spread: pairs(&self.blk_spread),
            outage_max_m: self.outage_max_m as f32,
            outage_spread: pairs(&self.outage_spread),
            prev_step_valid: self.prev_step_valid as f32,
            prev_step_t_s: t(self.prev_step_t_s),
            prev_step_lat_rad: split_df(self.prev_step_lat_rad),
            prev_step_lon_rad: split_df(self.prev_step_lon_rad),
            prev_step_h_m: split_df(self.prev_step_h_m),
            gnss_next: self.gnss_next,
            pend_lo: self.pend_lo,
            last_fix: self.last_fix,
            win_head: self.win_head,
            win_len: self.win_len,
            rejected_run: self.rejected_run,
            step: self.step,
            used: self.used,
            outage_target: self.outage_target,
            truth_i: self.truth_i,
            done: self.done,
            div_reason: self.div_reason,
            div_step: self.div_step,
            traj_slot: self.traj_slot,
            blk_k: self.blk_k,
            outage_pend: self.outage_pend,
            pf_valid: self.pf_valid as f32,
            pf_t_s: t(self.pf_t_s),
            pf_resid_m: f32s(self.pf_resid_m),
            pf_r_m2: f32s(self.pf_r_m2),
            pf_p_post_m2: f32s(self.pf_p_post_m2),
            pf_agreed: self.pf_agreed as f32,
            fault_active: self.fault_active as f32,
            fault_innov_m: f32s(self.fault_innov_m),
            fault_since_s: t(self.fault_since_s),
            learn_ln_var_scale: f32s(self.learn_ln_var_scale),
            learn_c0: f32s(self.learn_c0),
            learn_c1: f32s(self.learn_c1),
            learn_prev_valid: self.learn_prev_valid as f32,
            learn_prev_sol: self.learn_prev_sol as f32,
            learn_prev_t_s: t(self.learn_prev_t_s),
            learn_prev_u: f32s(self.learn_prev_u),
            coasted: self.coasted as f32,
            coast_end_s: t(self.coast_end_s),
            mp_m: f32s(self.mp_m),
            mp_prev_valid: self.mp_prev_valid as f32,
            mp_prev_t_s: t(self.mp_prev_t_s),
            mp_prev_sol: self.mp_prev_sol as f32,
        }
    }
}

impl GpuFilterStateF32 {
    /// Back to the f64 mirror (absolute times).
    pub fn to_f64(&self) -> GpuFilterState {
        let mut stats = [0.0f64; STATS_LEN];
        for (k, v) in stats.iter_mut().enumerate() {
            *v = join_df([self.stats[2 * k], self.stats[2 * k + 1]]);
        }
        let mut errs = [[0.0f64; 4]; ERRS_LEN];
        let pairs = self.errs.as_flattened();
        for (k, v) in errs.as_flattened_mut().iter_mut().enumerate() {
            *v = join_df([pairs[2 * k], pairs[2 * k + 1]]);
        }
        fn joined<const N: usize, const M: usize>(p: &[f32; M]) -> [f64; N] {
            std::array::from_fn(|k| join_df([p[2 * k], p[2 * k + 1]]))
        }
        let t = |x: [f32; 3]| join_time(x);
        GpuFilterState {
            imu_err: self.imu_err.map(|x| x as f64),
            t_s: t(self.t_s),
            prev_t_end_s: t(self.prev_t_end_s),
            has_prev_t_end: self.has_prev_t_end as f64,
            is_static: self.is_static as f64,
            static_since_s: t(self.static_since_s),
            last_static_update_s: t(self.last_static_update_s),
            zihr_heading_rad: join_df([self.zihr_heading[2], self.zihr_heading[3]])
                .atan2(join_df([self.zihr_heading[0], self.zihr_heading[1]])),
            last_nhc_s: t(self.last_nhc_s),
            win_sum_dt: join_df(self.win_sum_dt),
            win_sum_f: join_df(self.win_sum_f),
            win_sum_f2: join_df(self.win_sum_f2),
            win_sum_w: join_df(self.win_sum_w),
            win_sum_fh: [
                join_df([self.win_sum_fh[0], self.win_sum_fh[1]]),
                join_df([self.win_sum_fh[2], self.win_sum_fh[3]]),
            ],
            prev_ant_valid: self.prev_ant_valid as f64,
            prev_ant_t_s: t(self.prev_ant_t_s),
            prev_ant_lat_rad: join_df(self.prev_ant_lat_rad),
            prev_ant_lon_rad: join_df(self.prev_ant_lon_rad),
            prev_ant_h_m: join_df(self.prev_ant_h_m),
            div_t_s: t(self.div_t_s),
            mean_dt_s: self.mean_dt_s as f64,
            stats,
            errs,
            blk_n: join_df(self.blk_n),
            blk_s: joined(&self.blk_s),
            blk_spread: joined(&self.blk_spread),
            outage_max_m: self.outage_max_m as f64,
            outage_spread: joined(&self.outage_spread),
            prev_step_valid: self.prev_step_valid as f64,
            prev_step_t_s: t(self.prev_step_t_s),
            prev_step_lat_rad: join_df(self.prev_step_lat_rad),
            prev_step_lon_rad: join_df(self.prev_step_lon_rad),
            prev_step_h_m: join_df(self.prev_step_h_m),
            gnss_next: self.gnss_next,
            pend_lo: self.pend_lo,
            last_fix: self.last_fix,
            win_head: self.win_head,
            win_len: self.win_len,
            rejected_run: self.rejected_run,
            step: self.step,
            used: self.used,
            outage_target: self.outage_target,
            truth_i: self.truth_i,
            done: self.done,
            div_reason: self.div_reason,
            div_step: self.div_step,
            traj_slot: self.traj_slot,
            blk_k: self.blk_k,
            outage_pend: self.outage_pend,
            pf_valid: self.pf_valid as f64,
            pf_t_s: t(self.pf_t_s),
            pf_resid_m: self.pf_resid_m.map(|x| x as f64),
            pf_r_m2: self.pf_r_m2.map(|x| x as f64),
            pf_p_post_m2: self.pf_p_post_m2.map(|x| x as f64),
            pf_agreed: self.pf_agreed as f64,
            fault_active: self.fault_active as f64,
            fault_innov_m: self.fault_innov_m.map(|x| x as f64),
            fault_since_s: t(self.fault_since_s),
            learn_ln_var_scale: self.learn_ln_var_scale.map(|x| x as f64),
            learn_c0: self.learn_c0.map(|x| x as f64),
            learn_c1: self.learn_c1.map(|x| x as f64),
            learn_prev_valid: self.learn_prev_valid as f64,
            learn_prev_sol: self.learn_prev_sol as f64,
            learn_prev_t_s: t(self.learn_prev_t_s),
            learn_prev_u: self.learn_prev_u.map(|x| x as f64),
            coasted: self.coasted as f64,
            coast_end_s: t(self.coast_end_s),
            mp_m: self.mp_m.map(|x| x as f64),
            mp_prev_valid: self.mp_prev_valid as f64,
            mp_prev_t_s: t(self.mp_prev_t_s),
            mp_prev_sol: self.mp_prev_sol as f64,
        }
    }
}

impl ToF32 for GpuFilterDispatch {
    type F32 = GpuFilterDispatchF32;
    fn to_f32(&self, t0: f64) -> GpuFilterDispatchF32 {
        GpuFilterDispatchF32 {
            error_bound_m: self.error_bound_m.min(f32::MAX as f64) as f32,
            truth_max_gap_s: self.truth_max_gap_s as f32,
            first_sample: self.first_sample,
            n_samples: self.n_samples,
            first_instance: self.first_instance,
            n_instances: self.n_instances,
            n_gnss: self.n_gnss,
            n_truth: self.n_truth,
            win_cap: self.win_cap,
            eval_every_n: self.eval_every_n,
            opaque_one: 1.0,
            time_unit_s: t0 as f32,
            traj_every_n: self.traj_every_n,
            traj_cap: self.traj_cap,
            imu_fill_dropped: self.imu_fill_dropped,
            truth_block_start_c: split_time(self.truth_block_start_s, t0)[0],
            truth_block_start_hi: split_time(self.truth_block_start_s, t0)[1],
            truth_block_start_lo: split_time(self.truth_block_start_s, t0)[2],
            truth_block_length_hi: split_df(self.truth_block_length_s)[0],
            truth_block_length_lo: split_df(self.truth_block_length_s)[1],
        }
    }
}

/// The WGSL module system (a small preprocessor: `#import`, `#ifdef`, `#define`, `#real`).
pub mod compose;

/// WGSL sources and the generated prelude; the filter kernels composed from one source.
pub mod shader;

#[cfg(test)]
mod tests {
    use super::*;
    use bytemuck::Zeroable;

    /// WGSL layout of a struct whose members are f64/u32 scalars or arrays of them: each
    /// member at the next multiple of its alignment (8 for f64, 4 for u32), size rounded up
    /// to the largest alignment.
    fn wgsl_layout(fields: &[(&'static str, usize, String)]) -> (Vec<usize>, usize) {
        let mut off = 0usize;
        let mut max_align = 4;
        let mut offs = vec![];
        for (_, _, ty) in fields {
            let (align, size) = if ty == "f64" {
                (8, 8)
            } else if ty == "u32" || ty == "f32" {
                (4, 4)
            } else if let Some(rest) = ty.strip_prefix("array<f32, ") {
                (4, 4 * rest.trim_end_matches('>').parse::<usize>().unwrap())
            } else if let Some(rest) = ty.strip_prefix("array<f64, ") {
                (8, 8 * rest.trim_end_matches('>').parse::<usize>().unwrap())
            } else if let Some(rest) = ty.strip_prefix("array<u32, ") {
                (4, 4 * rest.trim_end_matches('>').parse::<usize>().unwrap())
            } else {
                panic!("unexpected WGSL type {ty}")
            };
            off = off.div_ceil(align) * align;
            offs.push(off);
            off += size;
            max_align = max_align.max(align);
        }
        (offs, off.div_ceil(max_align) * max_align)
    }

    fn check_f32<T>(fields: Vec<(&'static str, usize, String)>, expected_size: usize) {
        let (offs, size) = wgsl_layout(&fields);
        for ((name, rust_off, ty), wgsl_off) in fields.iter().zip(&offs) {
            assert_eq!(
                *rust_off,
                *wgsl_off,
                "{}::{name} ({ty}): Rust offset {rust_off}, WGSL offset {wgsl_off}",
                std::any::type_name::<T>()
            );
        }
        assert_eq!(size, std::mem::size_of::<T>(), "{}: WGSL size {size}", std::any::type_name::<T>());
        assert_eq!(std::mem::size_of::<T>(), expected_size, "{}", std::any::type_name::<T>());
        assert!(
            fields.iter().all(|(_, _, t)| !t.contains("f64")),
            "{}: f64 in an f32 mirror",
            std::any::type_name::<T>()
        );
    }

    #[test]
    fn f32_mirror_sizes_and_offsets_match_wgsl_rules() {
        check_f32::<GpuImuF32>(GpuImuF32::fields(), 64);
        check_f32::<GpuGnssF32>(GpuGnssF32::fields(), 60);
        check_f32::<GpuTruthF32>(GpuTruthF32::fields(), 96);
        check_f32::<GpuNavF32>(GpuNavF32::fields(), 124);
        check_f32::<GpuParamsF32>(GpuParamsF32::fields(), 280);
        check_f32::<GpuFilterStateF32>(GpuFilterStateF32::fields(), 1768);
        check_f32::<GpuFilterDispatchF32>(GpuFilterDispatchF32::fields(), 80);
        check_f32::<GpuTrajPointF32>(GpuTrajPointF32::fields(), 288);
        assert_eq!(std::mem::offset_of!(GpuParamsF32, imu_time_offset_s), 236);
        assert_eq!(std::mem::offset_of!(GpuParamsF32, flags), 248);
        assert_eq!(std::mem::offset_of!(GpuGnssF32, solution), 52);
        assert_eq!(std::mem::offset_of!(GpuFilterStateF32, gnss_next), 1512);
        assert_eq!(std::mem::size_of::<PackedCovF32>(), 2 * 4 * N_COV_UNIQUE);
        // uniform blocks: size a multiple of 16
        assert_eq!(std::mem::size_of::<GpuFilterDispatchF32>() % 16, 0);
    }

    #[test]
    fn f32_mirrors_take_the_f64_mirrors_wgsl_names() {
        let pairs = [
            (GpuImu::WGSL_NAME, GpuImuF32::WGSL_NAME),
            (GpuGnss::WGSL_NAME, GpuGnssF32::WGSL_NAME),
            (GpuTruth::WGSL_NAME, GpuTruthF32::WGSL_NAME),
            (GpuNav::WGSL_NAME, GpuNavF32::WGSL_NAME),
            (GpuParams::WGSL_NAME, GpuParamsF32::WGSL_NAME),
            (GpuFilterState::WGSL_NAME, GpuFilterStateF32::WGSL_NAME),
            (GpuFilterDispatch::WGSL_NAME, GpuFilterDispatchF32::WGSL_NAME),
            (GpuTrajPoint::WGSL_NAME, GpuTrajPointF32::WGSL_NAME),
        ];
        for (f64_name, f32_name) in pairs {
            assert_eq!(f32_name, f64_name);
        }
        assert_eq!(GpuImu::WGSL_NAME, "GpuImu");
        assert!(GpuImuF32::wgsl_struct().starts_with("struct GpuImu {\n"));
    }

    #[test]
    fn df64_split_is_exact_and_conversions_round_trip() {
        for x in
            [0.0, 1.0, std::f64::consts::PI, 0.712_345_678_901_234_5, -1_234.567_890_123_456, 1e-10 + 3e-19, 600.005]
        {
            let d = split_df(x);
            assert_eq!(d[0], x as f32);
            assert!((join_df(d) - x).abs() <= x.abs() * 2f64.powi(-47), "{x}: {d:?}");
        }
        let mut st = GpuFilterState::zeroed();
        st.t_s = 1000.125;
        st.last_nhc_s = -1e300;
        st.errs[1][1] = 123.456_789_012_345;
        st.errs[14][2] = 9.876_543_210_987e-3;
        st.mp_m = [0.375, -0.25, 0.0];
        st.mp_prev_valid = 1.0;
        st.mp_prev_t_s = 1000.005;
        st.mp_prev_sol = 2.0;
        let unit = time_unit_for(2000.0);
        let back = st.to_f32(unit).to_f64();
        assert_eq!((back.mp_m, back.mp_prev_valid, back.mp_prev_t_s, back.mp_prev_sol), (st.mp_m, 1.0, 1000.005, 2.0));
        // times are exact: every f64 stamp of a drive round-trips bit for bit
        for t in [1000.005, 1001.0 + 1e-13, 3.5e5 + 0.123_456_789_012, 1_999.999_999_999_9] {
            let u = time_unit_for(t * 1.5);
            assert_eq!(join_time(split_time(t, u)).to_bits(), t.to_bits(), "{t}");
        }
        assert_eq!(back.t_s, 1000.125);
        assert_eq!(back.last_nhc_s, -1e300);
        assert!((back.errs[1][1] - st.errs[1][1]).abs() < 1e-10);
        assert!((back.errs[14][2] - st.errs[14][2]).abs() < 1e-15);
        let mut p = PackedCov::default();
        for (k, v) in p.iter_mut().flatten().enumerate() {
            *v = (k as f64 + 1.0) * 1e-12;
        }
        let q = cov_from_f32(&cov_to_f32(&p));
        for (a, b) in p.iter().flatten().zip(q.iter().flatten()) {
            // the hi + lo pair keeps ~48 bits
            assert!((a - b).abs() <= a.abs() * 2f64.powi(-46), "{a} vs {b}");
        }
    }

    fn check<T>(fields: Vec<(&'static str, usize, String)>, expected_size: usize) {
        let (offs, size) = wgsl_layout(&fields);
        for ((name, rust_off, ty), wgsl_off) in fields.iter().zip(&offs) {
            assert_eq!(
                *rust_off,
                *wgsl_off,
                "{}::{name} ({ty}): Rust offset {rust_off}, WGSL offset {wgsl_off}",
                std::any::type_name::<T>()
            );
        }
        assert_eq!(size, std::mem::size_of::<T>(), "{}: WGSL size {size}", std::any::type_name::<T>());
        assert_eq!(std::mem::size_of::<T>(), expected_size, "{}", std::any::type_name::<T>());
        assert_eq!(std::mem::size_of::<T>() % 8, 0);
    }

    #[test]
    fn mirror_sizes_and_offsets_match_wgsl_rules() {
        check::<GpuImu>(GpuImu::fields(), 64);
        check::<GpuGnss>(GpuGnss::fields(), 72);
        check::<GpuFilterState>(GpuFilterState::fields(), 1912);
        check::<GpuFilterDispatch>(GpuFilterDispatch::fields(), 80);
        check::<GpuTrajPoint>(GpuTrajPoint::fields(), 336);
        check::<GpuTruth>(GpuTruth::fields(), 80);
        check::<GpuNav>(GpuNav::fields(), 168);
        check::<GpuParams>(GpuParams::fields(), 496);
        assert_eq!(std::mem::offset_of!(GpuParams, imu_time_offset_s), 432);
        assert_eq!(std::mem::offset_of!(GpuParams, flags), 440);
        assert_eq!(std::mem::offset_of!(GpuGnss, solution), 64);
        assert_eq!(std::mem::offset_of!(GpuFilterState, gnss_next), 1544);
    }

    #[test]
    fn packed_index_covers_the_upper_triangle_once() {
        let mut seen = [false; N_COV_UNIQUE];
        let mut k = 0;
        for i in 0..N_STATES {
            for j in i..N_STATES {
                let p = packed_index(i, j);
                assert_eq!(p, k, "({i},{j})");
                assert_eq!(packed_index(j, i), p);
                assert!(!seen[p]);
                seen[p] = true;
                k += 1;
            }
        }
        assert!(seen.iter().all(|&s| s));
        assert_eq!(std::mem::size_of::<PackedCov>(), 8 * N_COV_UNIQUE);
    }

    #[test]
    fn prelude_carries_the_rust_state_layout() {
        // both precisions' preludes (the f32 kernel's as the f64 kernels')
        for p in [shader::prelude(), shader::prelude_f32()] {
            check_state_layout(&p);
        }
    }

    fn check_state_layout(p: &str) {
        let get = |name: &str| -> usize {
            let line = p
                .lines()
                .find(|l| l.starts_with(&format!("const {name}: u32 = ")))
                .unwrap_or_else(|| panic!("{name} missing"));
            line.rsplit(' ').next().unwrap().trim_end_matches("u;").parse().unwrap()
        };
        for (name, v) in [
            ("N_STATES", N_STATES),
            ("POS", POS),
            ("VEL", VEL),
            ("ATT", ATT),
            ("BG", BG),
            ("BA", BA),
            ("SG", SG),
            ("SA", SA),
            ("MP", MP),
            ("N_INS_STATES", N_INS_STATES),
            ("N_COV_UNIQUE", N_COV_UNIQUE),
            ("N_BLK", N_STATES / 3),
            ("N_BLK_SQ", (N_STATES / 3) * (N_STATES / 3)),
            ("BLK_DIAG", N_STATES / 3 + 1),
            ("N_BLK_PAIRS", 36),
            ("B_POS", 0),
            ("B_SA", 6),
            ("B_MP", 7),
        ] {
            assert_eq!(get(name), v, "{name}");
        }
    }

    #[test]
    fn f64_literals_round_trip() {
        for x in [0.0, 1.0, -2.5, 1e-300, 6.123233995736766e-17, std::f64::consts::PI, 7.292115e-5, 123456789.0] {
            let s = shader::f64_lit(x);
            let back: f64 = s.trim_end_matches("lf").parse().unwrap();
            assert_eq!(back.to_bits(), x.to_bits(), "{s}");
        }
        // the π/2 split is exact
        let p = shader::prelude();
        let val = |n: &str| -> f64 {
            let l = p.lines().find(|l| l.starts_with(&format!("const {n}: f64"))).unwrap();
            l.split(" = ").nth(1).unwrap().trim_end_matches("lf;").parse().unwrap()
        };
        let (a, b) = (val("MATH_PIO2_1"), val("MATH_PIO2_2"));
        assert_eq!(a + b, std::f64::consts::FRAC_PI_2);
        assert_eq!(a.to_bits() & ((1 << 20) - 1), 0);
    }

    #[test]
    #[allow(clippy::field_reassign_with_default)]
    fn params_conversion_keeps_every_field() {
        let mut p = FilterParams::default();
        p.imu_time_offset_s = 0.0123;
        p.updates.nhc_enabled = true;
        p.updates.zihr_enabled = true;
        p.updates.nhc_rate_hz = 4.0;
        p.lever_arm_body_m = [0.1, -0.2, 0.3];
        let g = p.to_gpu();
        assert_eq!(g.imu_time_offset_s, 0.0123);
        assert_eq!(g.flags, param_flags::NHC | param_flags::ZIHR);
        assert_eq!(g.nhc_interval_s, 0.25);
        assert_eq!(g.lever_arm_body_m, [0.1, -0.2, 0.3]);
        assert_eq!(g.corr_time_s, p.imu_noise.corr_time_s);
        assert_eq!(g.vehicle_from_body, [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        // the fixes' Gauss-Markov error: off by default, both parameters through, both precisions
        assert_eq!((g.gnss_multipath_std_scale, g.gnss_multipath_tau_s), (0.0, 0.0));
        p.updates.gnss_multipath_std_scale = 2.0;
        p.updates.gnss_multipath_tau_s = 20.0;
        let g = p.to_gpu();
        assert_eq!((g.gnss_multipath_std_scale, g.gnss_multipath_tau_s), (2.0, 20.0));
        let f = g.to_f32(time_unit_for(1000.0));
        assert_eq!((f.gnss_multipath_std_scale, f.gnss_multipath_tau_s), (2.0, 20.0));
        assert_eq!(f32_scale::of_state(MP), 1.0);
        p.updates.gnss_robust_way_back_bounded = true;
        assert_eq!(p.to_gpu().flags, param_flags::NHC | param_flags::ZIHR | param_flags::WAY_BACK_BOUNDED);
        assert_eq!(f32_scale::of_state(MP + 2), 1.0);
        assert_eq!(f32_scale::of_state(SA + 2), f32_scale::SA);
    }
}

#[cfg(test)]
mod wgsl_validation {
    use super::shader;

    fn validate(src: &str, caps: naga::valid::Capabilities) -> Result<(), String> {
        let module = naga::front::wgsl::parse_str(src).map_err(|e| e.emit_to_string(src))?;
        naga::valid::Validator::new(naga::valid::ValidationFlags::all(), caps)
            .validate(&module)
            .map_err(|e| e.emit_to_string(src))?;
        Ok(())
    }

    #[test]
    fn f32_modules_validate_without_f64() {
        // no FLOAT64 capability: the f32 variant must run on adapters without SHADER_F64
        let caps = naga::valid::Capabilities::empty();
        for (name, src) in [
            ("filter_f32", shader::filter_module_f32()),
            ("math_f32_test", shader::math_f32_test_module()),
            ("mech_f32", shader::mech_module_f32()),
        ] {
            if let Err(e) = validate(&src, caps) {
                panic!("{name}: {e}");
            }
        }
    }

    #[test]
    fn f64_modules_validate_with_f64() {
        let caps = naga::valid::Capabilities::FLOAT64;
        for (name, src) in [
            ("filter", shader::filter_module()),
            ("filter_wg", shader::filter_module_wg()),
            ("math_test", shader::math_test_module()),
            ("mech", shader::mech_module()),
        ] {
            if let Err(e) = validate(&src, caps) {
                panic!("{name}: {e}");
            }
        }
    }

    /// Each filter kernel is composed from filter.wgsl with its flags and nothing of another
    /// kernel's: no f64 in the f32 kernel (checked by validation above), no workgroup memory or
    /// barrier outside the workgroup layout, the override for the workgroup size in each.
    #[test]
    fn filter_kernels_compose_from_one_source() {
        use shader::FilterKernel as K;
        for k in K::ALL {
            // the code without its comments
            let t: String =
                k.filter_text().lines().map(|l| l.split("//").next().unwrap_or("")).collect::<Vec<_>>().join("\n");
            assert!(!t.lines().any(|l| l.trim_start().starts_with('#')), "{k:?}: a directive survived");
            assert_eq!(t.matches("fn filter_run(").count(), 1, "{k:?}");
            assert_eq!(t.matches("override WG_SIZE: u32").count(), 1, "{k:?}");
            assert!(t.contains("@compute @workgroup_size(WG_SIZE)"), "{k:?}");
            assert!(!t.contains("@workgroup_size(6") && !t.contains("@workgroup_size(2"), "{k:?}");
            let wg = k == K::F64Workgroup;
            assert_eq!(t.contains("var<workgroup>"), wg, "{k:?}");
            assert_eq!(t.contains("workgroupBarrier()"), wg, "{k:?}");
            assert_eq!(t.contains("cov_lo"), k == K::F32, "{k:?}");
            if k == K::F32 {
                // no f64 type and no f64 literal
                let mut words = t.split(|c: char| !(c.is_ascii_alphanumeric() || c == '.' || c == '_'));
                assert!(
                    !words.any(|w| w == "f64" || (w.starts_with(|c: char| c.is_ascii_digit()) && w.ends_with("lf")))
                );
            }
        }
        // the f64 layouts share every item outside the covariance phases and the entry point
        let a = wgsl_items(&K::F64.filter_text());
        let b = wgsl_items(&K::F64Workgroup.filter_text());
        let differ: Vec<&str> = a.iter().filter(|(n, t)| b.get(*n) != Some(t)).map(|(n, _)| n.as_str()).collect();
        // (add_half_q and symmetrize_cov exist in the invocation layout only; run_update takes
        // thread 0's decision on the fixes' Gauss-Markov step, whose scale_mp_block has barriers)
        let expected = [
            "fn add_half_q",
            "fn filter_run",
            "fn joseph",
            "fn load_cov",
            "fn propagate",
            "fn propagate_cov",
            "fn push_imu",
            "fn run_update",
            "fn scale_mp_block",
            "fn store_cov",
            "fn symmetrize_cov",
        ];
        assert_eq!(differ, expected);
        assert!(a.len() >= 45, "parsed only {} items", a.len());
    }

    /// The filter sources map no names between precisions (the f32 library and mirrors carry
    /// the f64 ones' names): their only text macros are the f32 views of the df64 attitude and
    /// velocity and the static window's stride, defined in both branches.
    #[test]
    fn filter_sources_rename_nothing() {
        let mut macros = vec![];
        for (name, src) in std::iter::once(("filter", shader::FILTER_WGSL)).chain(shader::MODULES.iter().copied()) {
            for l in src.lines() {
                let mut w = l.trim_start().strip_prefix("#define ").unwrap_or("").split_whitespace();
                if let (Some(n), Some(_)) = (w.next(), w.next()) {
                    macros.push(format!("{name}: {n}"));
                }
            }
        }
        let expected =
            ["NAV_DCM", "NAV_VEL", "WIN_STRIDE", "NAV_DCM", "NAV_VEL", "WIN_STRIDE"].map(|n| format!("filter: {n}"));
        assert_eq!(macros, expected);
    }

    /// Top-level `fn`/`struct`/`const` items of a WGSL text by name (an item runs from its
    /// first line to the next line that is exactly `}`, or to the end of its line for `const`).
    fn wgsl_items(src: &str) -> std::collections::BTreeMap<String, String> {
        let mut out = std::collections::BTreeMap::new();
        let lines: Vec<&str> = src.lines().collect();
        let mut k = 0;
        while k < lines.len() {
            let l = lines[k];
            let kw = ["fn ", "struct ", "const "].into_iter().find(|p| l.starts_with(p));
            if let Some(kw) = kw {
                let name: String = l[kw.len()..].chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
                let mut e = k;
                if kw != "const " {
                    while e < lines.len() && lines[e] != "}" {
                        e += 1;
                    }
                }
                out.insert(format!("{kw}{name}"), lines[k..=e.min(lines.len() - 1)].join("\n"));
                k = e + 1;
            } else {
                k += 1;
            }
        }
        out
    }
}
