//! One filter instance's state and event logic, written once: what the scalar
//! [`Filter`](crate::filter::Filter) and each lane of the batched kernel
//! [`BatchFilter`](crate::batch::BatchFilter) share. The scalar filter is a [`FilterCore`]
//! plus its covariance; a batch is `L` cores plus the lane covariance.
//!
//! What lives here: the nominal navigation state and the estimated IMU errors, the time
//! bookkeeping of pushed samples (before start, duplicate, backward; the coast across a
//! recording gap; dropped samples filled in where the source's increments cover one sample
//! interval each, [`FilterCore::dropped_fill`]), the GNSS queue and the
//! split of an increment at each GNSS epoch, the GNSS update with its gate and gate storm, the
//! static detector, ZUPT/ZIHR/NHC, the feedback of each update, the divergence flags and the
//! counters. What does not: the mechanization and covariance propagation (the scalar filter
//! runs them on one instance, the batch on `L` lanes in SIMD) and where the covariance is
//! stored. An update reaches the covariance through [`CovStore`], implemented by the scalar
//! filter's own `Cov` (with its smoother trace and diagnostic hook) and by a batch lane.
//!
//! Time: sample i is used at `t_stamped(i) − τ` (τ = `FilterParams::imu_time_offset_s`). A GNSS
//! epoch that falls inside an increment splits it: propagate the part, update, propagate the rest.

use std::collections::VecDeque;

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::ekf::{Cov, Gate, StateVec, UpdateError, UpdateOutcome};
use crate::mech::{Increment, Mechanizer, NavNominal};
use crate::metrics::{Divergence, DivergenceReason, GapStats, InnovationStats};
use crate::params::{FilterParams, InitialState};
use crate::rot::{dcm_from_euler, euler_from_quat, quat_from_rotvec};
use crate::state::*;
use crate::types::{GnssFix, ImuIncrementSpan, ImuSample};
use crate::updates;
use crate::{earth, NavState};

/// Consecutive rejected GNSS fixes that flag a gate storm.
pub const GATE_STORM_LEN: u32 = 30;
/// Two fixes are consecutive (for the fault track's step test, which compares what the fixes
/// moved with what the INS moved, and for the learned correlation) when at most this far
/// apart, s.
pub const FIX_PAIR_MAX_GAP_S: f64 = 3.0;
/// The GNSS speed of the last fix pair vouches for a stop or against it only this long after
/// the newer fix, s: in an outage the last pair before it (at speed, entering a tunnel) would
/// otherwise veto every stop inside it, and the IMU and the filter's speed decide alone.
pub const GNSS_SPEED_MAX_AGE_S: f64 = 3.0;
/// The fixes' own noise is learned from a fix only where the filter's horizontal variance is
/// below this share of the fix's horizontal R: there the innovation is the fix's error, not
/// the filter's (an RTK fixed fix, whose cm-level R the filter's own error matches, teaches
/// nothing; nor does the first fix after an outage).
pub const LEARN_P_OVER_R: f64 = 0.1;
/// Bounds of the learned variance scale per solution type.
pub const LEARN_VAR_SCALE_MIN: f64 = 0.1;
pub const LEARN_VAR_SCALE_MAX: f64 = 100.0;
/// Largest lag-1 correlation of a solution type's errors the learned inflation takes.
pub const LEARN_RHO_MAX: f64 = 0.95;
/// One fix's NIS counts within [LEARN_NIS_MIN, LEARN_NIS_CAP] towards the learned scale.
pub const LEARN_NIS_MIN: f64 = 1e-6;
pub const LEARN_NIS_CAP: f64 = 400.0;
/// E[ln(χ²₃ / 3)] = ψ(3/2) + ln(2/3): the learned ln scale is unbiased at the reported σ.
pub const E_LN_CHI2_3_OVER_3: f64 = -0.368_975_134_1;

/// An IMU increment whose stamp interval is longer than this many nominal sample intervals
/// (the running mean of the intervals) spans a recording gap: the readers' own criterion
/// (`egi inspect`: "gaps longer than 10 sample intervals"). Its data is one sample interval's
/// worth, at the interval's end; the time before it has no IMU data at all.
pub const GAP_MIN_INTERVALS: f64 = 10.0;
/// Across a gap the filter coasts (module docs) in steps of at most this length, s.
pub const GAP_COAST_STEP_S: f64 = 0.1;
/// Process noise of the vehicle's unknown motion while coasting across a gap: velocity random
/// walk, horizontal and vertical (m/s/√s), and heading random walk (rad/√s). Over a 35 s gap
/// they grow the velocity σ by 3.0 / 0.6 m/s and the heading σ by 6°: a car that drove on
/// through the gap, braked or turned, stays inside the filter's covariance, so the first fixes
/// after it are taken, not gated out.
pub const GAP_VEL_RW_H_M_S_SQRT_S: f64 = 0.5;
pub const GAP_VEL_RW_V_M_S_SQRT_S: f64 = 0.1;
pub const GAP_HEADING_RW_RAD_SQRT_S: f64 = 1.0 * crate::params::DEG;

/// The process noise added to Q's velocity (north, east, down; (m/s)²/s) and heading ((rad)²/s)
/// diagonal while coasting.
pub const GAP_Q_VEL_NED: [f64; 3] = [
    GAP_VEL_RW_H_M_S_SQRT_S * GAP_VEL_RW_H_M_S_SQRT_S,
    GAP_VEL_RW_H_M_S_SQRT_S * GAP_VEL_RW_H_M_S_SQRT_S,
    GAP_VEL_RW_V_M_S_SQRT_S * GAP_VEL_RW_V_M_S_SQRT_S,
];
pub const GAP_Q_HEADING: f64 = GAP_HEADING_RW_RAD_SQRT_S * GAP_HEADING_RW_RAD_SQRT_S;

/// What two consecutive fixes say about the speed, for the static detector: the speed between
/// them less three times its σ from their reported σ (m/s; ≤ 0 when they are consistent with
/// standing still), None when they are not consecutive (more than 1.5 s apart). A pair of RTK
/// fixes (σ 2 cm) vetoes a stop above 0.1 m/s + 0.09 m/s; a pair of multipath-hit fixes (σ 1 m)
/// that walk 1 m/s does not, and the IMU and the filter's own speed decide.
pub fn gnss_speed_evidence_m_s(prev: &GnssFix, fix: &GnssFix) -> Option<f64> {
    let dt = fix.t_s - prev.t_s;
    if !(dt > 0.0 && dt < 1.5) {
        return None;
    }
    let d = earth::ned_offset_m(prev.lat_rad, prev.lon_rad, prev.h_m, fix.lat_rad, fix.lon_rad, fix.h_m);
    let var: f64 = (0..3).map(|i| prev.std_ned_m[i] * prev.std_ned_m[i] + fix.std_ned_m[i] * fix.std_ned_m[i]).sum();
    let excess = (d.norm() - 3.0 * var.sqrt()) / dt;
    Some(if excess.is_finite() { excess } else { d.norm() / dt })
}

/// Estimated IMU errors (whole values; the error state is reset after each feedback).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ImuErrors {
    pub gyro_bias_rad_s: Vector3<f64>,
    pub accel_bias_m_s2: Vector3<f64>,
    pub gyro_scale: Vector3<f64>,
    pub accel_scale: Vector3<f64>,
}

/// What happened to one pushed IMU sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImuStatus {
    Used,
    /// Before the filter's start time.
    BeforeStart,
    /// Same stamp as the previous sample (a duplicated MCU sample): skipped.
    Duplicate,
    /// Stamp earlier than the previous sample: skipped.
    Backward,
    /// The instance has diverged; nothing is processed any more.
    Diverged,
}

/// Counters and innovation statistics of one filter instance.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FilterStats {
    pub gnss: InnovationStats,
    pub zupt: InnovationStats,
    pub nhc: InnovationStats,
    pub zihr: InnovationStats,
    pub eceru: InnovationStats,
    pub imu_used: u64,
    pub imu_duplicate: u64,
    pub imu_backward: u64,
    pub gnss_late: u64,
    pub static_epochs: u64,
    /// Recording gaps the filter coasted across, and the dropped samples it filled in.
    pub gaps: GapStats,
}

/// Static (zero-velocity) detector over a sliding IMU window and the GNSS speed. Rates are
/// |increment| / nominal interval (a running mean of the intervals), so that time-stamp
/// jitter does not read as motion.
#[derive(Clone, Debug, Default)]
pub(crate) struct StaticDetector {
    win: VecDeque<(f64, f64, f64, [f64; 2])>, // (dt, |f|, |ω|, f north/east in NED)
    sum_fh: [f64; 2],
    sum_dt: f64,
    sum_f: f64,
    sum_f2: f64,
    sum_w: f64,
}

impl StaticDetector {
    pub(crate) fn push(&mut self, dt: f64, f: f64, w: f64, f_ne: [f64; 2], window_s: f64) {
        self.win.push_back((dt, f, w, f_ne));
        self.sum_fh[0] += f_ne[0];
        self.sum_fh[1] += f_ne[1];
        self.sum_dt += dt;
        self.sum_f += f;
        self.sum_f2 += f * f;
        self.sum_w += w;
        while self.sum_dt > window_s && self.win.len() > 1 {
            let (d, a, b, h) = self.win.pop_front().unwrap_or_default();
            self.sum_fh[0] -= h[0];
            self.sum_fh[1] -= h[1];
            self.sum_dt -= d;
            self.sum_f -= a;
            self.sum_f2 -= a * a;
            self.sum_w -= b;
        }
    }
    pub(crate) fn is_static(&self, p: &crate::params::StaticDetect) -> bool {
        let n = self.win.len() as f64;
        if n < 2.0 || self.sum_dt < 0.9 * p.window_s {
            return false;
        }
        let mean_f = self.sum_f / n;
        let var_f = (self.sum_f2 / n - mean_f * mean_f).max(0.0);
        let level = p.accel_horizontal_max_m_s2 <= 0.0
            || (self.sum_fh[0] / n).hypot(self.sum_fh[1] / n) < p.accel_horizontal_max_m_s2;
        var_f.sqrt() < p.accel_std_max_m_s2 && self.sum_w / n < p.gyro_mean_max_rad_s && level
    }
}

/// One measurement z = H δx + v, v ~ N(0, diag(r)), with the judgment of its NIS.
#[derive(Clone, Copy, Debug)]
pub struct Measurement<const M: usize> {
    pub h: SMatrix<f64, M, N_STATES>,
    pub z: SVector<f64, M>,
    pub r: SVector<f64, M>,
    pub gate: Gate,
}

/// Where one instance's covariance lives, as an update reaches it: the scalar filter's `Cov`,
/// or one lane of a batch. `update` runs `ekf::joseph_update` on it at filter time `t_s`,
/// leaving the error-state estimate in `dx`.
/// What an update gives: its outcome (NIS, NLL, accepted), or why it failed.
pub type UpdateResult = Result<UpdateOutcome, UpdateError>;

pub trait CovStore {
    fn update<const M: usize>(&mut self, t_s: f64, m: &Measurement<M>, dx: &mut StateVec) -> UpdateResult;
    /// The exact discrete transition of a block of first-order Gauss-Markov states (the
    /// fixes' error, `MP`) at filter time `t_s`: every entry of the 3 rows and 3 columns of the
    /// block at `blk` × `phi` (the block's own entries × φ²), then its diagonal + `var_add`.
    fn scale_block(&mut self, t_s: f64, blk: usize, phi: f64, var_add: [f64; 3]);
    /// The variance P(i, i).
    fn var(&self, i: usize) -> f64;
}

/// One pushed IMU sample the filter uses: its end time (after τ), the whole increment and the
/// part of it still to propagate (after the filter's time, and after each GNSS split). After a
/// recording gap, the filter first coasts until `coast_until_s` (the start of the increment's
/// one sample interval).
#[derive(Clone, Copy, Debug, Default)]
pub struct SampleSpan {
    pub t_end_s: f64,
    pub full: Increment,
    pub remaining: Increment,
    pub coasting: bool,
    pub coast_until_s: f64,
    /// The vehicle stood at the gap's start: the coast holds it where it stands.
    pub hold_still: bool,
    /// How many nominal sample intervals the stamp interval holds: `round(dt / nominal)`, 1
    /// unless samples were dropped (and while coasting). The running mean of the sample
    /// interval takes `dt / intervals`, so that drops do not move it.
    pub intervals: f64,
    /// How many of them `full`'s data covers: all of them for a stamp-interval source; for a
    /// one-sample-interval source 1, or all of them where the dropped samples were filled in
    /// ([`FilterCore::dropped_fill`]). The static detector's rates divide by that time.
    pub samples: f64,
}

/// One step of a coast across a recording gap ([`FilterCore::next_coast`]).
#[derive(Clone, Copy, Debug)]
pub enum Coast {
    /// Propagate this (raw) hold increment with the coast's extra process noise.
    Step(Increment),
    /// Apply this GNSS fix (its epoch is the filter's time).
    Fix(GnssFix),
}

/// The state and event logic of one instance of the loosely coupled EKF, without
/// its covariance (module docs).
#[derive(Clone, Debug)]
pub struct FilterCore {
    pub params: FilterParams,
    pub(crate) nav: NavNominal,
    pub(crate) mech: Mechanizer,
    pub(crate) imu: ImuErrors,
    pub(crate) t_s: f64,
    prev_t_end_s: Option<f64>,
    pending_gnss: VecDeque<GnssFix>,
    detector: StaticDetector,
    gnss_speed_m_s: Option<f64>,
    last_fix: Option<GnssFix>,
    static_since_s: Option<f64>,
    last_static_update_s: f64,
    zihr_heading_rad: f64,
    last_nhc_s: f64,
    rejected_run: u32,
    /// The last fix judged, for the fault track's step test.
    prev_fix: Option<PrevFix>,
    /// The fault track in force.
    fault: Option<FaultTrack>,
    /// Where the last coast across a recording gap ended (no fault track begins within
    /// `FIX_PAIR_MAX_GAP_S` of it).
    coast_end_s: Option<f64>,
    /// The fixes' own noise, learned per solution type.
    learned: GnssNoiseLearned,
    /// The estimate m̂ of the fixes' Gauss-Markov error (NED, m; down always 0) and the time
    /// and solution type of the fix it was last carried to (`gnss_multipath_std_scale`).
    multipath_m: Vector3<f64>,
    multipath_at: Option<(f64, usize)>,
    mean_dt_s: f64,
    /// What one increment of the drive's source covers (dropped samples are filled in where it
    /// is one sample interval).
    increment_span: ImuIncrementSpan,
    vehicle_from_body: Matrix3<f64>,
    lever_arm: Vector3<f64>,
    pub stats: FilterStats,
    /// The judgment of the last GNSS fix applied (for the rerun NIS plot's marks).
    pub last_gnss: Option<GnssJudgment>,
    step: u64,
    diverged: Option<Divergence>,
}

/// The last GNSS fix the judgment saw: its horizontal residual after its update (its
/// innovation where it was not applied), its horizontal R, the filter's horizontal variance
/// after it, and whether it agreed with the filter (NIS ≤ k0²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PrevFix {
    pub t_s: f64,
    pub resid_m: [f64; 2],
    pub r_m2: [f64; 2],
    pub p_post_m2: [f64; 2],
    pub agreed: bool,
}

/// A fault track: fixes that stepped away from the filter together (a wrong RTK fix), with
/// the horizontal innovation of the track when it began (or last stepped) and when it began.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct FaultTrack {
    pub innov_m: [f64; 2],
    pub since_s: f64,
}

/// The fixes' own noise, learned from their innovations per solution type (index:
/// `SolutionType`) where the filter's own error is small beside them ([`LEARN_P_OVER_R`]): a
/// scale on the reported variance (its log, an exponential average over
/// `gnss_std_learn_fixes` fixes of ln(NIS/3), bias-corrected) and the lag-1 correlation of
/// consecutive fixes' errors (averages of ½|u|² and ½ u_k·u_{k−1}, u the horizontal innovation
/// in units of the learned σ). A fix is applied with R × scale × (1 + ρ)/(1 − ρ): the
/// information of n fixes whose errors follow an AR(1) process is that of n(1 − ρ)/(1 + ρ)
/// independent ones, so a float or single-point run whose multipath lasts tens of seconds
/// does not pull the filter as if each fix were new.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GnssNoiseLearned {
    pub ln_var_scale: [f64; crate::types::SolutionType::COUNT],
    pub c0: [f64; crate::types::SolutionType::COUNT],
    pub c1: [f64; crate::types::SolutionType::COUNT],
    /// The last fix learned from: its time, solution index and u (for the lag-1 product).
    pub prev: Option<(f64, usize, [f64; 2])>,
}

impl GnssNoiseLearned {
    /// The learned scale on the reported variance of solution type `i`.
    pub fn var_scale(&self, i: usize) -> f64 {
        self.ln_var_scale[i].exp()
    }
    /// The learned lag-1 correlation of solution type `i`'s errors, in [0, LEARN_RHO_MAX].
    pub fn rho(&self, i: usize) -> f64 {
        if self.c0[i] > 0.0 {
            (self.c1[i] / self.c0[i]).clamp(0.0, LEARN_RHO_MAX)
        } else {
            0.0
        }
    }
    /// The factor on the variance for an update: (1 + ρ)/(1 − ρ).
    pub fn inflation(&self, i: usize) -> f64 {
        let rho = self.rho(i);
        (1.0 + rho) / (1.0 - rho)
    }

    /// Learn from a fix of solution type `i` at `t_s` with innovation `z` and the learned
    /// level's R `r_level` (over `n` fixes).
    fn learn(&mut self, i: usize, t_s: f64, z: &Vector3<f64>, r_level: &Vector3<f64>, n: f64) {
        let nis = (0..3).map(|k| z[k] * z[k] / r_level[k]).sum::<f64>();
        let x = (nis.clamp(LEARN_NIS_MIN, LEARN_NIS_CAP) / 3.0).ln() - E_LN_CHI2_3_OVER_3;
        self.ln_var_scale[i] = (self.ln_var_scale[i] + x / n).clamp(LEARN_VAR_SCALE_MIN.ln(), LEARN_VAR_SCALE_MAX.ln());
        let u = [z[0] / r_level[0].sqrt(), z[1] / r_level[1].sqrt()];
        self.c0[i] += (0.5 * (u[0] * u[0] + u[1] * u[1]) - self.c0[i]) / n;
        if let Some((tp, ip, up)) = self.prev {
            if ip == i && t_s - tp <= FIX_PAIR_MAX_GAP_S {
                self.c1[i] += (0.5 * (u[0] * up[0] + u[1] * up[1]) - self.c1[i]) / n;
            }
        }
        self.prev = Some((t_s, i, u));
    }
}

/// What the GNSS judgment made of one fix.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GnssVerdict {
    /// Applied at full weight.
    Accepted,
    /// Applied with R inflated by the judgment (or by an inflating χ² gate).
    DownWeighted,
    /// Applied Huber-style on the judgment's way back after a run of exclusions.
    WayBack,
    /// Not applied (excluded by the judgment, or rejected by the χ² gate).
    Excluded,
    /// Not applied: on the judgment's fault track (a step in the fixes that the INS did not
    /// make; counted among the excluded too).
    FaultTrack,
}

/// One GNSS fix's NIS (against the INS prediction with the filter's covariance, with the
/// fix's own R) and the judgment's verdict, at filter time `t_s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GnssJudgment {
    pub t_s: f64,
    pub nis: f64,
    pub verdict: GnssVerdict,
}

fn vec3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::from(a)
}

/// The initial covariance of an instance started at `init` (KF-GINS style: the initial state's
/// σ, the IMU error σ from the noise model where the initial state gives none).
pub fn initial_covariance(params: &FilterParams, init: &InitialState) -> Cov {
    let mut p = Cov::zeros();
    let n = &params.imu_noise;
    let set = |p: &mut Cov, blk: usize, s: [f64; 3]| {
        for i in 0..3 {
            p[(blk + i, blk + i)] = s[i] * s[i];
        }
    };
    set(&mut p, POS, init.pos_std_ned_m);
    set(&mut p, VEL, init.vel_std_ned_m_s);
    set(&mut p, ATT, init.att_std_rad);
    set(&mut p, BG, init.gyro_bias_std_rad_s.unwrap_or(n.gyro_bias_std_rad_s));
    set(&mut p, BA, init.accel_bias_std_m_s2.unwrap_or(n.accel_bias_std_m_s2));
    set(&mut p, SG, init.gyro_scale_std.unwrap_or(n.gyro_scale_std));
    set(&mut p, SA, init.accel_scale_std.unwrap_or(n.accel_scale_std));
    p
}

impl FilterCore {
    /// Start at the given initial state (KF-GINS style), valid at `init.nav.t_s`.
    pub fn new(params: FilterParams, init: &InitialState) -> Self {
        let imu = ImuErrors {
            gyro_bias_rad_s: vec3(init.gyro_bias_rad_s),
            accel_bias_m_s2: vec3(init.accel_bias_m_s2),
            gyro_scale: vec3(init.gyro_scale),
            accel_scale: vec3(init.accel_scale),
        };
        FilterCore {
            vehicle_from_body: dcm_from_euler(&params.vehicle_from_body_rpy_rad).transpose(),
            lever_arm: vec3(params.lever_arm_body_m),
            params,
            nav: NavNominal::from_nav_state(&init.nav),
            mech: Mechanizer::new(),
            imu,
            t_s: init.nav.t_s,
            prev_t_end_s: None,
            pending_gnss: VecDeque::new(),
            detector: StaticDetector::default(),
            gnss_speed_m_s: None,
            last_fix: None,
            static_since_s: None,
            last_static_update_s: f64::NEG_INFINITY,
            zihr_heading_rad: init.nav.rpy_rad[2],
            last_nhc_s: f64::NEG_INFINITY,
            rejected_run: 0,
            prev_fix: None,
            fault: None,
            coast_end_s: None,
            learned: GnssNoiseLearned::default(),
            multipath_m: Vector3::zeros(),
            multipath_at: None,
            mean_dt_s: 0.0,
            increment_span: ImuIncrementSpan::default(),
            stats: FilterStats::default(),
            last_gnss: None,
            step: 0,
            diverged: None,
        }
    }

    /// The fixes' own noise as learned so far (`gnss_std_learn_fixes`).
    pub fn gnss_noise_learned(&self) -> &GnssNoiseLearned {
        &self.learned
    }

    pub fn time_s(&self) -> f64 {
        self.t_s
    }
    pub fn nominal(&self) -> &NavNominal {
        &self.nav
    }
    pub fn nav_state(&self) -> NavState {
        self.nav.to_nav_state(self.t_s)
    }
    pub fn imu_errors(&self) -> &ImuErrors {
        &self.imu
    }
    pub fn diverged(&self) -> Option<Divergence> {
        self.diverged
    }
    /// Say what one increment of the drive's source covers ([`ImuIncrementSpan`]; the
    /// default, [`ImuIncrementSpan::StampInterval`], fills nothing in).
    pub fn set_increment_span(&mut self, span: ImuIncrementSpan) {
        self.increment_span = span;
    }
    pub fn increment_span(&self) -> ImuIncrementSpan {
        self.increment_span
    }
    pub fn steps(&self) -> u64 {
        self.step
    }
    pub fn is_static(&self) -> bool {
        self.static_since_s.is_some()
    }

    pub(crate) fn flag(&mut self, reason: DivergenceReason) {
        if self.diverged.is_none() {
            self.diverged = Some(Divergence { step: self.step, t_s: self.t_s, reason });
        }
    }

    /// Queue a GNSS fix; it is applied when the IMU stream reaches its time. A late fix (at or
    /// before the filter's time) is applied now: no look-back in a real-time filter; counted.
    pub(crate) fn push_gnss(&mut self, cov: &mut impl CovStore, fix: &GnssFix) {
        if let Some(prev) = self.last_fix {
            self.gnss_speed_m_s = gnss_speed_evidence_m_s(&prev, fix);
        }
        self.last_fix = Some(*fix);
        if fix.t_s <= self.t_s {
            self.stats.gnss_late += 1;
            self.gnss_update(cov, fix);
        } else {
            // keep the queue ordered by time
            let pos = self.pending_gnss.iter().position(|f| f.t_s > fix.t_s).unwrap_or(self.pending_gnss.len());
            self.pending_gnss.insert(pos, *fix);
        }
    }

    /// The first part of pushing one IMU sample (stamped time): its span when the filter uses
    /// it, else what happened to it (and the counters say so). A gap before the first used
    /// sample, or dropped samples, move the filter's time to the sample's start.
    pub(crate) fn begin_imu(&mut self, s: &ImuSample) -> Result<SampleSpan, ImuStatus> {
        if self.diverged.is_some() {
            return Err(ImuStatus::Diverged);
        }
        let t_end = s.t_s - self.params.imu_time_offset_s;
        let Some(t_begin) = self.prev_t_end_s else {
            self.prev_t_end_s = Some(t_end);
            return Err(ImuStatus::BeforeStart);
        };
        if t_end == t_begin {
            self.stats.imu_duplicate += 1;
            return Err(ImuStatus::Duplicate);
        }
        if t_end < t_begin {
            self.stats.imu_backward += 1;
            return Err(ImuStatus::Backward);
        }
        self.prev_t_end_s = Some(t_end);
        if t_end <= self.t_s {
            return Err(ImuStatus::BeforeStart);
        }
        let mut dt_full = t_end - t_begin;
        if t_begin > self.t_s {
            self.t_s = t_begin;
        }
        let nominal = self.mean_dt_s;
        let mut coast_until_s = self.t_s;
        let coasting = nominal > 0.0 && dt_full > GAP_MIN_INTERVALS * nominal && t_end - nominal > self.t_s;
        let hold_still = coasting && self.static_since_s.is_some();
        if coasting {
            // a recording gap: the increment is the sensor's output over one sample interval at
            // its end; the filter coasts across the time before it
            dt_full = nominal;
            coast_until_s = t_end - nominal;
            let gap_s = coast_until_s - self.t_s;
            let g = &mut self.stats.gaps;
            g.count += 1;
            g.total_s += gap_s;
            g.longest_s = g.longest_s.max(gap_s);
            if g.count == 1 {
                g.first_end_s = coast_until_s;
            }
            // the detector's window and the two-sample memory do not reach across the gap, nor
            // does a fault track
            self.coast_end_s = Some(coast_until_s);
            self.fault = None;
            self.detector = StaticDetector::default();
            self.static_since_s = None;
            self.mech = Mechanizer::new();
        }
        let mut full = Increment { dtheta_rad: vec3(s.dtheta_rad), dvel_m_s: vec3(s.dvel_m_s), dt_s: dt_full };
        // sample intervals in the stamp interval (more than one where samples were dropped;
        // floor(x + 0.5): the WGSL mirror's rounding, as WGSL's round() goes half to even)
        let intervals = if coasting || nominal <= 0.0 { 1.0 } else { (dt_full / nominal + 0.5).floor().max(1.0) };
        // and how many of them the increment's data covers
        let mut samples = match self.increment_span {
            ImuIncrementSpan::StampInterval => intervals,
            ImuIncrementSpan::SampleInterval => 1.0,
        };
        if !coasting && self.increment_span == ImuIncrementSpan::SampleInterval {
            if let Some(fill) = self.dropped_fill(&full, nominal, intervals - 1.0) {
                full.dtheta_rad += fill.dtheta_rad;
                full.dvel_m_s += fill.dvel_m_s;
                samples = intervals;
                self.stats.gaps.filled_samples += (intervals - 1.0) as u64;
            }
        }
        // the part of this increment after the filter's time (after the coast)
        let remaining = full.scaled((t_end - coast_until_s.max(self.t_s)) / dt_full);
        Ok(SampleSpan { t_end_s: t_end, full, remaining, coasting, coast_until_s, hold_still, intervals, samples })
    }

    /// The increment of the `missing` samples (`round(dt / nominal) − 1`: stamp jitter does not
    /// count) a source of one-sample-interval increments ([`ImuIncrementSpan::SampleInterval`])
    /// dropped before `cur` (raw, over the stamp interval `cur.dt_s`, its data over one
    /// `nominal_s` interval at the end): `missing` nominal intervals at the mean of the previous sample's raw rates (the mechanization's last
    /// corrected increment, the estimated IMU errors put back) and `cur`'s. None when no sample
    /// is missing or there is no previous sample (the first after a start or a gap). A
    /// vibrating IMU's dropped increment otherwise takes its interval's rotation with it, a
    /// tilt step the filter never sees; the mean of the two neighbours recovers most of it.
    pub(crate) fn dropped_fill(&self, cur: &Increment, nominal_s: f64, missing: f64) -> Option<Increment> {
        let p = self.mech.prev()?;
        if nominal_s <= 0.0 || missing < 1.0 || p.dt_s <= 0.0 {
            return None;
        }
        let e = &self.imu;
        let one = Vector3::repeat(1.0);
        let w_prev = (p.dtheta_rad / p.dt_s).component_mul(&(one + e.gyro_scale)) + e.gyro_bias_rad_s;
        let f_prev = (p.dvel_m_s / p.dt_s).component_mul(&(one + e.accel_scale)) + e.accel_bias_m_s2;
        let half_fill_s = 0.5 * missing * nominal_s;
        Some(Increment {
            dtheta_rad: (w_prev + cur.dtheta_rad / nominal_s) * half_fill_s,
            dvel_m_s: (f_prev + cur.dvel_m_s / nominal_s) * half_fill_s,
            dt_s: 2.0 * half_fill_s,
        })
    }

    /// The next step of a coast across a recording gap, while the span has one: hold
    /// increments (the vehicle keeps its velocity and attitude in the navigation frame) of at
    /// most [`GAP_COAST_STEP_S`], split at each GNSS epoch inside the gap, whose fixes are
    /// applied at their times. None when the coast is over (the two-sample memory is then
    /// cleared again, so the increment after the gap does not extrapolate from a hold step). A
    /// vehicle that stood at the gap's start is held where it stands: zero velocity at every
    /// hold step (the ZUPTs leave a few mm/s, and a fix inside the gap some more: 2-3 cm over a
    /// 25 s gap), fixes inside the gap still moving its position.
    pub(crate) fn next_coast(&mut self, span: &mut SampleSpan) -> Option<Coast> {
        if !span.coasting {
            return None;
        }
        let mut target = span.coast_until_s;
        if let Some(fix) = self.pending_gnss.front().copied() {
            if fix.t_s <= span.coast_until_s {
                if fix.t_s - self.t_s <= 1e-9 {
                    self.pending_gnss.pop_front();
                    return Some(Coast::Fix(fix));
                }
                target = fix.t_s;
            }
        }
        let dt = (target - self.t_s).min(GAP_COAST_STEP_S);
        if dt <= 1e-9 {
            span.coasting = false;
            self.mech = Mechanizer::new();
            return None;
        }
        if span.hold_still {
            self.nav.vel_ned_m_s = Vector3::zeros();
        }
        Some(Coast::Step(self.hold_increment(dt)))
    }

    /// The raw IMU increment over `dt_s` under which the mechanization keeps the nominal
    /// velocity and attitude in the navigation frame: specific force f_n = (2ω_ie + ω_en) × v − g,
    /// rate ω_ib = ω_ie + ω_en, in the body frame, with the estimated IMU errors put back
    /// (raw = corrected·(1 + s) + b·dt).
    pub(crate) fn hold_increment(&self, dt_s: f64) -> Increment {
        let n = &self.nav;
        let v = n.vel_ned_m_s;
        let w_ie = earth::earth_rate_ned_rad_s(n.lat_rad);
        let w_en = earth::transport_rate_ned_rad_s(n.lat_rad, n.h_m, &v);
        let g = Vector3::new(0.0, 0.0, earth::normal_gravity_m_s2(n.lat_rad, n.h_m));
        let body_from_ned = n.ned_from_body.inverse();
        let f_b = body_from_ned * ((2.0 * w_ie + w_en).cross(&v) - g);
        let w_b = body_from_ned * (w_ie + w_en);
        let e = &self.imu;
        Increment {
            dtheta_rad: (w_b * dt_s).component_mul(&(Vector3::repeat(1.0) + e.gyro_scale)) + e.gyro_bias_rad_s * dt_s,
            dvel_m_s: (f_b * dt_s).component_mul(&(Vector3::repeat(1.0) + e.accel_scale)) + e.accel_bias_m_s2 * dt_s,
            dt_s,
        }
    }

    /// The next GNSS epoch inside the span, taken off the queue: the part of the span to
    /// propagate before it (None when it is at the filter's time) and the fix, whose update
    /// follows that propagation ([`FilterCore::gnss_update`]). The span keeps the rest.
    pub(crate) fn next_gnss_split(&mut self, span: &mut SampleSpan) -> Option<(Option<Increment>, GnssFix)> {
        let fix = self.pending_gnss.front().copied()?;
        if fix.t_s > span.t_end_s {
            return None;
        }
        self.pending_gnss.pop_front();
        let part_dt = fix.t_s - self.t_s;
        let rem = &mut span.remaining;
        let mut part = None;
        if part_dt > 0.0 && rem.dt_s > 0.0 {
            part = Some(rem.scaled(part_dt / rem.dt_s));
            *rem = rem.scaled((rem.dt_s - part_dt) / rem.dt_s);
        }
        Some((part, fix))
    }

    /// The rest of the span to propagate after its GNSS epochs (None when nothing is left).
    pub(crate) fn rest_of(span: &SampleSpan) -> Option<Increment> {
        (span.remaining.dt_s > 1e-12).then_some(span.remaining)
    }

    /// The last part of pushing a used sample, after its propagations: the filter's time at the
    /// span's end, the counters, then the motion constraints.
    pub(crate) fn end_imu(&mut self, cov: &mut impl CovStore, span: &SampleSpan) -> ImuStatus {
        self.t_s = span.t_end_s;
        self.step += 1;
        self.stats.imu_used += 1;
        self.motion_constraints(cov, &span.full, span.intervals, span.samples);
        if self.diverged.is_some() {
            ImuStatus::Diverged
        } else {
            ImuStatus::Used
        }
    }

    /// The raw increment corrected by the estimated IMU errors: (raw − b·dt) / (1 + s).
    pub(crate) fn corrected(&self, raw: &Increment) -> Increment {
        let dt = raw.dt_s;
        let e = &self.imu;
        Increment {
            dtheta_rad: (raw.dtheta_rad - e.gyro_bias_rad_s * dt).component_div(&(Vector3::repeat(1.0) + e.gyro_scale)),
            dvel_m_s: (raw.dvel_m_s - e.accel_bias_m_s2 * dt).component_div(&(Vector3::repeat(1.0) + e.accel_scale)),
            dt_s: dt,
        }
    }

    /// After a propagation: flag a covariance diagonal (`diag(i)`) that is not finite or is
    /// negative, else a navigation state that is not finite.
    pub(crate) fn check_propagation(&mut self, diag: impl Fn(usize) -> f64) {
        for i in 0..N_STATES {
            let d = diag(i);
            if !d.is_finite() {
                self.flag(DivergenceReason::NonFinite);
                return;
            }
            if d < 0.0 {
                self.flag(DivergenceReason::NegativeVariance);
                return;
            }
        }
        self.check_nav_finite();
    }

    /// Flag a navigation state that is not finite.
    pub(crate) fn check_nav_finite(&mut self) {
        if !(self.nav.lat_rad.is_finite() && self.nav.h_m.is_finite() && self.nav.vel_ned_m_s.norm().is_finite()) {
            self.flag(DivergenceReason::NonFinite);
        }
    }

    /// Close the loop: subtract the estimated errors from the whole values.
    fn feedback(&mut self, dx: &StateVec) {
        let dr = dx.fixed_rows::<3>(POS).into_owned();
        let (lat, lon, h) = earth::geodetic_plus_ned(self.nav.lat_rad, self.nav.lon_rad, self.nav.h_m, &(-dr));
        self.nav.lat_rad = lat;
        self.nav.lon_rad = lon;
        self.nav.h_m = h;
        self.nav.vel_ned_m_s -= dx.fixed_rows::<3>(VEL);
        let phi = dx.fixed_rows::<3>(ATT).into_owned();
        self.nav.ned_from_body = quat_from_rotvec(&phi) * self.nav.ned_from_body;
        self.imu.gyro_bias_rad_s -= dx.fixed_rows::<3>(BG);
        self.imu.accel_bias_m_s2 -= dx.fixed_rows::<3>(BA);
        self.imu.gyro_scale -= dx.fixed_rows::<3>(SG);
        self.imu.accel_scale -= dx.fixed_rows::<3>(SA);
        self.multipath_m -= dx.fixed_rows::<3>(MP);
        self.multipath_m.z = 0.0;
    }

    /// The fixes' Gauss-Markov error carried to the fix at the filter's time, of solution type
    /// `ti` and horizontal σ `std_h_m` as weighted (reported, floored, scaled): σ =
    /// `gnss_multipath_std_scale` × that, φ = e^(−Δt/τ) since the last fix of the same type,
    /// 0 after another type or none (the block starts afresh). True where the model is on.
    fn multipath_to(&mut self, cov: &mut impl CovStore, ti: usize, std_h_m: [f64; 2]) -> bool {
        let u = &self.params.updates;
        let (c, tau_s) = (u.gnss_multipath_std_scale, u.gnss_multipath_tau_s);
        if !(c > 0.0 && tau_s > 0.0) {
            return false;
        }
        let phi = match self.multipath_at {
            Some((t_prev_s, t_prev)) if t_prev == ti => (-(self.t_s - t_prev_s).max(0.0) / tau_s).exp(),
            _ => 0.0,
        };
        let q = |s: f64| (c * s) * (c * s) * (1.0 - phi * phi);
        cov.scale_block(self.t_s, MP, phi, [q(std_h_m[0]), q(std_h_m[1]), 0.0]);
        self.multipath_m *= phi;
        self.multipath_at = Some((self.t_s, ti));
        true
    }

    /// The estimate of the fixes' Gauss-Markov error (NED, m; zero where the model is off).
    pub fn multipath_m(&self) -> Vector3<f64> {
        self.multipath_m
    }

    /// The CUPT measurement (eq. 9-11) of `fix` with σ `std`; where the fixes' Gauss-Markov
    /// error is modelled (`mp_on`), the fix measures position + that error: z + m̂ and H + I on
    /// its north and east states.
    fn cupt(&self, fix: &GnssFix, std: &Vector3<f64>, mp_on: bool) -> (updates::H3, SVector<f64, 3>, SVector<f64, 3>) {
        let (mut h, mut z, r) =
            updates::cupt_eq9_11(&self.nav, &self.lever_arm, fix.lat_rad, fix.lon_rad, fix.h_m, std);
        if mp_on {
            h[(0, MP)] = 1.0;
            h[(1, MP + 1)] = 1.0;
            z += self.multipath_m;
        }
        (h, z, r)
    }

    /// Apply one update and feed it back. Returns the outcome (None if it failed, flagged).
    fn apply<const M: usize>(
        &mut self,
        cov: &mut impl CovStore,
        h: &SMatrix<f64, M, N_STATES>,
        z: &SVector<f64, M>,
        r: &SVector<f64, M>,
        gate: Gate,
    ) -> Option<UpdateOutcome> {
        let mut dx = StateVec::zeros();
        let m = Measurement { h: *h, z: *z, r: *r, gate };
        match cov.update(self.t_s, &m, &mut dx) {
            Ok(o) => {
                if o.accepted {
                    self.feedback(&dx);
                }
                Some(o)
            }
            Err(UpdateError::NegativeVariance(_)) => {
                self.flag(DivergenceReason::NegativeVariance);
                None
            }
            Err(_) => {
                self.flag(DivergenceReason::NonFinite);
                None
            }
        }
    }

    /// The GNSS position update (eq. 9-11) with the receiver's σ floored and scaled per
    /// solution type and by the fixes' learned noise, judged by [`FilterCore::gnss_gate`] and
    /// the fault track ([`FilterCore::on_fault_track`]), and the gate storm.
    pub(crate) fn gnss_update(&mut self, cov: &mut impl CovStore, fix: &GnssFix) {
        if self.diverged.is_some() {
            return;
        }
        let u = self.params.updates;
        let ti = fix.solution.index();
        let (floor, scale) = (u.gnss_std_floor_m, u.gnss_std_scale[ti] * self.learned.var_scale(ti).sqrt());
        let std_level = Vector3::from(fix.std_ned_m.map(|s| s.max(floor) * scale));
        let r_level = std_level.component_mul(&std_level);
        let std = std_level * self.learned.inflation(ti).sqrt();
        let std_h_m = [0, 1].map(|i| fix.std_ned_m[i].max(floor) * u.gnss_std_scale[ti]);
        let mp_on = self.multipath_to(cov, ti, std_h_m);
        let (h, z, r) = self.cupt(fix, &std, mp_on);
        let p_h = [cov.var(POS), cov.var(POS + 1)];
        let learn = u.gnss_std_learn_fixes > 0.0 && p_h[0] + p_h[1] < LEARN_P_OVER_R * (r_level[0] + r_level[1]);
        let fault_on = u.gnss_judged() && u.gnss_fault_step_chi2 > 0.0;
        let (z_h, r_h) = ([z[0], z[1]], [r[0], r[1]]);
        // (the fault track may end the run of exclusions, so the gate comes after it)
        let on_track = fault_on && self.on_fault_track(p_h, z_h, r_h);
        let (mut gate, judged) = self.gnss_gate();
        let has_way_back = matches!(gate, Gate::Igg3 { .. }) && u.gnss_robust_way_back_n > 0;
        if on_track {
            gate = Gate::Closed;
        }
        let t_s = self.t_s;
        let Some(o) = self.apply(cov, &h, &z, &r, gate) else { return };
        record(&mut self.stats.gnss, &o, 3);
        let verdict = match (o.accepted, o.r_scale == 1.0) {
            (false, _) => GnssVerdict::Excluded,
            (true, true) => GnssVerdict::Accepted,
            (true, false) => GnssVerdict::DownWeighted,
        };
        self.last_gnss = Some(GnssJudgment { t_s, nis: o.nis, verdict });
        // the judgment itself would take this fix (without its way back)
        let taken = judged.r_scale(o.nis, 0.0).is_some();
        if on_track {
            self.stats.gnss.fault_track += 1;
            self.rejected_run += 1;
            self.last_gnss = Some(GnssJudgment { t_s, nis: o.nis, verdict: GnssVerdict::FaultTrack });
        } else if taken {
            // the run of exclusions ends with a fix the judgment itself takes
            self.rejected_run = 0;
        } else {
            self.rejected_run += 1;
            if o.accepted {
                self.stats.gnss.way_back += 1;
                self.last_gnss = Some(GnssJudgment { t_s, nis: o.nis, verdict: GnssVerdict::WayBack });
            } else if self.rejected_run >= GATE_STORM_LEN && !has_way_back {
                // (the judgment's way back takes a run of exclusions instead)
                self.flag(DivergenceReason::GateStorm);
            }
        }
        if learn && o.accepted {
            self.learned.learn(ti, t_s, &z, &r_level, u.gnss_std_learn_fixes);
        } else {
            self.learned.prev = None;
        }
        if fault_on {
            let resid_m = if o.accepted {
                let (_, z_post, _) = self.cupt(fix, &std, mp_on);
                [z_post[0], z_post[1]]
            } else {
                z_h
            };
            self.prev_fix = Some(PrevFix {
                t_s,
                resid_m,
                r_m2: r_h,
                p_post_m2: [cov.var(POS), cov.var(POS + 1)],
                agreed: o.accepted && !on_track && taken,
            });
        }
    }

    /// The fault track of the judgment, for a fix with horizontal innovation `z_h` and R `r_h`
    /// and the filter's horizontal variance `p_h` before its update. A fault begins where a
    /// fix steps from the previous one (which the judgment took) by more than
    /// `gnss_fault_step_chi2`: what the fixes moved against what the INS moved, χ² with 2 DoF
    /// over both fixes' R and the INS's variance growth between them, and by more than
    /// `gnss_fault_drift_m` (none within `FIX_PAIR_MAX_GAP_S` of a coast across a recording
    /// gap, where the INS does not know the motion). The INS does not jump,
    /// so the step is in the fixes (a wrong RTK ambiguity), and the fixes on its track (the
    /// innovation of its first fix) are excluded with no way back, where the Huber way back
    /// would pull the filter onto them within seconds. The fault ends at a fix nearer the
    /// filter than the track (judged as any other), at one `gnss_fault_drift_m` off the track
    /// (the fixes or the filter move: judged with the way back), or after `gnss_fault_max_s`.
    /// True: this fix is on the track.
    fn on_fault_track(&mut self, p_h: [f64; 2], z_h: [f64; 2], r_h: [f64; 2]) -> bool {
        let u = &self.params.updates;
        if let Some(f) = self.fault {
            let (dx, dy) = (z_h[0] - f.innov_m[0], z_h[1] - f.innov_m[1]);
            let to_track = (dx * dx + dy * dy).sqrt();
            let to_filter = (z_h[0] * z_h[0] + z_h[1] * z_h[1]).sqrt();
            if self.t_s - f.since_s > u.gnss_fault_max_s || to_track > u.gnss_fault_drift_m {
                self.fault = None;
                return false;
            }
            if to_filter < to_track {
                self.fault = None;
                self.rejected_run = 0;
                return false;
            }
            return true;
        }
        let Some(p) = self.prev_fix.filter(|p| p.agreed && self.t_s - p.t_s <= FIX_PAIR_MAX_GAP_S) else {
            return false;
        };
        // across a recording gap the INS coasts on the vehicle's unknown motion: no step told
        if self.coast_end_s.is_some_and(|t| self.t_s <= t + FIX_PAIR_MAX_GAP_S) {
            return false;
        }
        let d = [z_h[0] - p.resid_m[0], z_h[1] - p.resid_m[1]];
        let chi2 = (0..2).map(|i| d[i] * d[i] / (r_h[i] + p.r_m2[i] + (p_h[i] - p.p_post_m2[i]).max(0.0))).sum::<f64>();
        // a step smaller than the drift that ends a track is no track (a receiver whose σ is
        // optimistic trips the χ² alone with its white noise)
        let onset = chi2 > u.gnss_fault_step_chi2 && (d[0] * d[0] + d[1] * d[1]).sqrt() > u.gnss_fault_drift_m;
        if onset {
            self.fault = Some(FaultTrack { innov_m: z_h, since_s: self.t_s });
        }
        onset
    }

    /// The judgment of the next GNSS fix, and the same without the way back: the χ² gate
    /// where one is set (`gnss_gate_chi2` > 0), else the IGG-III judgment
    /// (`gnss_robust_k0_chi2` > 0; on its way back after `gnss_robust_way_back_n` consecutive
    /// exclusions), else none.
    pub(crate) fn gnss_gate(&self) -> (Gate, Gate) {
        let u = &self.params.updates;
        if u.gnss_judged() {
            let (k0_chi2, k1_chi2) = (u.gnss_robust_k0_chi2, u.gnss_robust_k1_chi2);
            let n = u.gnss_robust_way_back_n;
            let way_back = n > 0 && self.rejected_run >= n;
            let bounded = u.gnss_robust_way_back_bounded;
            (
                Gate::Igg3 { k0_chi2, k1_chi2, way_back, bounded },
                Gate::Igg3 { k0_chi2, k1_chi2, way_back: false, bounded },
            )
        } else {
            let g = Gate::Chi2 { chi2: u.gnss_gate_chi2, inflate: u.gnss_gate_inflate };
            (g, g)
        }
    }

    /// Static detection, ZUPT, ZIHR and NHC after an IMU step.
    fn motion_constraints(&mut self, cov: &mut impl CovStore, full: &Increment, intervals: f64, samples: f64) {
        let dt = full.dt_s;
        let sd = self.params.static_detect;
        let dt_one = dt / intervals;
        self.mean_dt_s = if self.mean_dt_s > 0.0 { self.mean_dt_s + 0.01 * (dt_one - self.mean_dt_s) } else { dt_one };
        let data_s = self.mean_dt_s * samples;
        // the raw specific force in NED by the filter's attitude, for the level test
        let f_n = self.nav.ned_from_body * full.dvel_m_s / data_s;
        let (f, w) = (full.dvel_m_s.norm() / data_s, full.dtheta_rad.norm() / data_s);
        self.detector.push(dt, f, w, [f_n.x, f_n.y], sd.window_s);
        let gnss_stale = self.last_fix.is_none_or(|f| self.t_s - f.t_s > GNSS_SPEED_MAX_AGE_S);
        let gnss_ok = gnss_stale || self.gnss_speed_m_s.is_none_or(|v| v < sd.gnss_speed_max_m_s);
        // the covariance read last: most steps of a drive are not static
        let is_static = gnss_ok && self.detector.is_static(&sd) && self.filter_speed_allows_static(cov);
        let u = self.params.updates;
        if is_static {
            self.stats.static_epochs += 1;
            if self.static_since_s.is_none() {
                self.static_since_s = Some(self.t_s);
                self.last_static_update_s = self.t_s;
                self.zihr_heading_rad = euler_from_quat(&self.nav.ned_from_body)[2];
            }
            let since = self.t_s - self.last_static_update_s;
            if since >= u.static_update_interval_s {
                if u.zupt_enabled {
                    self.update_zupt(cov, u.zupt_std_m_s);
                }
                if u.zihr_enabled {
                    let (h, z, r) = updates::zihr_eq13_14(&self.nav, self.zihr_heading_rad, since, u.zihr_std_rad);
                    if let Some(o) = self.apply(cov, &h, &z, &r, Gate::Open) {
                        record(&mut self.stats.zihr, &o, 1);
                    }
                    self.zihr_heading_rad = euler_from_quat(&self.nav.ned_from_body)[2];
                }
                self.last_static_update_s = self.t_s;
            }
        } else {
            self.static_since_s = None;
            if u.nhc_enabled
                && self.t_s - self.last_nhc_s >= 1.0 / u.nhc_rate_hz
                && self.nav.vel_ned_m_s.norm() > u.nhc_min_speed_m_s
            {
                let (h, z, r) = updates::nhc_eq12(&self.nav, &self.vehicle_from_body, u.nhc_std_m_s);
                if let Some(o) = self.apply(cov, &h, &z, &r, Gate::Open) {
                    record(&mut self.stats.nhc, &o, 2);
                }
                self.last_nhc_s = self.t_s;
            }
        }
    }

    /// The filter's own horizontal speed allows a stop: at most `filter_speed_max_m_s` beyond
    /// three times its σ. A steady drive whose IMU reads quiet (no vibration) and whose GNSS
    /// speed is missing (a skipped epoch) or wrong (multipath) is then never taken for a stop.
    fn filter_speed_allows_static(&self, cov: &impl CovStore) -> bool {
        let v = self.nav.vel_ned_m_s;
        let speed = (v.x * v.x + v.y * v.y).sqrt();
        let limit = self.params.static_detect.filter_speed_max_m_s;
        limit <= 0.0 || speed <= limit + 3.0 * (cov.var(VEL) + cov.var(VEL + 1)).sqrt()
    }

    /// ZUPT now (eq. 5-6; at a stop, and in fine alignment).
    pub(crate) fn update_zupt(&mut self, cov: &mut impl CovStore, std_m_s: f64) {
        let (h, z, r) = updates::zupt_eq5_6(&self.nav, std_m_s);
        if let Some(o) = self.apply(cov, &h, &z, &r, Gate::Open) {
            record(&mut self.stats.zupt, &o, 3);
        }
    }

    /// ECERU now (eq. 7-8; fine alignment) with the mean bias-corrected gyro output of a
    /// static window.
    pub(crate) fn update_eceru(
        &mut self,
        cov: &mut impl CovStore,
        mean_gyro_in_body_rad_s: &Vector3<f64>,
        std_rad_s: f64,
    ) {
        let w = (mean_gyro_in_body_rad_s - self.imu.gyro_bias_rad_s)
            .component_div(&(Vector3::repeat(1.0) + self.imu.gyro_scale));
        let (h, z, r) = updates::eceru_eq7_8(&self.nav, &w, std_rad_s);
        if let Some(o) = self.apply(cov, &h, &z, &r, Gate::Open) {
            record(&mut self.stats.eceru, &o, 1);
        }
    }
}

fn record(s: &mut InnovationStats, o: &UpdateOutcome, dim: u32) {
    s.dim = dim;
    if o.accepted {
        s.count += 1;
        if o.r_scale != 1.0 {
            s.downweighted += 1;
        }
        s.nis_sum += o.nis;
        s.nll_sum += o.nll;
    } else {
        s.rejected += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::DEG;

    fn core_at(vel_ned_m_s: [f64; 3], rpy_deg: [f64; 3]) -> FilterCore {
        let nav = NavState {
            t_s: 0.0,
            lat_rad: 23.0 * DEG,
            lon_rad: 120.2 * DEG,
            h_m: 40.0,
            vel_ned_m_s,
            rpy_rad: rpy_deg.map(|a| a * DEG),
        };
        let init = InitialState::new(nav, [1.0; 3], [0.1; 3], [0.01; 3]);
        let mut c = FilterCore::new(FilterParams::default(), &init);
        c.imu.gyro_bias_rad_s = Vector3::new(1e-6, -2e-6, 3e-6);
        c.imu.accel_bias_m_s2 = Vector3::new(1e-4, -2e-4, 3e-4);
        c.imu.gyro_scale = Vector3::new(1e-4, 2e-4, -1e-4);
        c.imu.accel_scale = Vector3::new(-1e-4, 2e-4, 1e-4);
        c
    }

    /// Hold increments, mechanized as the filter mechanizes an IMU's (corrected for the
    /// estimated IMU errors), keep the navigation-frame velocity and attitude: a standing
    /// vehicle stays where it stands across a 25 s coast, a moving one keeps its course.
    /// RTK fixes that move veto a stop; multipath-hit fixes that walk within their σ do not; a
    /// pair more than 1.5 s apart says nothing.
    #[test]
    fn gnss_speed_evidence_weighs_the_fixes_sigma() {
        let at = |t_s: f64, north_m: f64, std_m: f64| GnssFix {
            t_s,
            lat_rad: 0.5 + north_m / 6_378_137.0,
            lon_rad: 2.0,
            h_m: 10.0,
            std_ned_m: [std_m, std_m, 2.0 * std_m],
            solution: crate::SolutionType::RtkFixed,
        };
        let rtk = gnss_speed_evidence_m_s(&at(0.0, 0.0, 0.02), &at(1.0, 1.0, 0.02)).unwrap();
        assert!(rtk > 0.7 && rtk < 1.0, "{rtk}");
        let walk = gnss_speed_evidence_m_s(&at(0.0, 0.0, 1.0), &at(1.0, 1.0, 1.0)).unwrap();
        assert!(walk < 0.0, "{walk}");
        assert!(gnss_speed_evidence_m_s(&at(0.0, 0.0, 0.02), &at(2.0, 1.0, 0.02)).is_none());
    }

    #[test]
    fn hold_increments_keep_velocity_and_attitude() {
        for (v, rpy) in [([0.0, 0.0, 0.0], [1.0, -2.0, 30.0]), ([12.0, -9.0, 0.3], [0.5, 1.5, -37.0])] {
            let mut c = core_at(v, rpy);
            let start = c.nav;
            for _ in 0..250 {
                let hold = c.hold_increment(0.1);
                let inc = c.corrected(&hold);
                c.mech.step(&mut c.nav, &inc);
            }
            let dv = (c.nav.vel_ned_m_s - start.vel_ned_m_s).norm();
            let dq = c.nav.ned_from_body.angle_to(&start.ned_from_body);
            assert!(dv < 1e-5, "v {v:?}: velocity changed by {dv:e} m/s");
            assert!(dq < 1e-8, "v {v:?}: attitude changed by {dq:e} rad");
            let d =
                earth::ned_offset_m(start.lat_rad, start.lon_rad, start.h_m, c.nav.lat_rad, c.nav.lon_rad, c.nav.h_m);
            let expected = Vector3::from(v) * 25.0;
            assert!(
                (d - expected).norm() < 1e-3 + 1e-5 * expected.norm(),
                "v {v:?}: moved {d:?}, expected {expected:?}"
            );
        }
    }
}
