//! The streaming reference filter (f64): `push_imu`, `push_gnss`, no look-ahead. This is the
//! real-time filter that tuned configs are exported to; batch runs are a loop over it.
//!
//! Time: sample i is used at `t_stamped(i) − τ` (τ = `FilterParams::imu_time_offset_s`). A GNSS
//! epoch that falls inside an increment splits it: propagate the part, update, propagate the rest.

use std::collections::VecDeque;

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::ekf::{self, Cov, SparseF, StateVec, UpdateError, UpdateOutcome};
use crate::mech::{Increment, Mechanizer, NavNominal};
use crate::metrics::{Divergence, DivergenceReason, InnovationStats};
use crate::params::{FilterParams, InitialState};
use crate::rot::{dcm_from_euler, euler_from_quat, quat_from_rotvec};
use crate::state::*;
use crate::types::{GnssFix, ImuSample};
use crate::updates;
use crate::{earth, NavState};

/// Consecutive rejected GNSS fixes that flag a gate storm.
pub const GATE_STORM_LEN: u32 = 30;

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
}

/// Static (zero-velocity) detector over a sliding IMU window and the GNSS speed. Rates are
/// |increment| / nominal interval (a running mean of the intervals), so that time-stamp
/// jitter does not read as motion.
#[derive(Clone, Debug, Default)]
pub(crate) struct StaticDetector {
    win: VecDeque<(f64, f64, f64)>, // (dt, |f|, |ω|)
    sum_dt: f64,
    sum_f: f64,
    sum_f2: f64,
    sum_w: f64,
}

impl StaticDetector {
    pub(crate) fn push(&mut self, dt: f64, f: f64, w: f64, window_s: f64) {
        self.win.push_back((dt, f, w));
        self.sum_dt += dt;
        self.sum_f += f;
        self.sum_f2 += f * f;
        self.sum_w += w;
        while self.sum_dt > window_s && self.win.len() > 1 {
            let (d, a, b) = self.win.pop_front().unwrap_or_default();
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
        var_f.sqrt() < p.accel_std_max_m_s2 && self.sum_w / n < p.gyro_mean_max_rad_s
    }
}

/// One instance of the 21-state loosely coupled EKF.
#[derive(Clone, Debug)]
pub struct Filter {
    pub params: FilterParams,
    nav: NavNominal,
    mech: Mechanizer,
    imu: ImuErrors,
    p: Cov,
    t_s: f64,
    prev_t_end_s: Option<f64>,
    pending_gnss: VecDeque<GnssFix>,
    f_sparse: SparseF,
    detector: StaticDetector,
    gnss_speed_m_s: Option<f64>,
    last_fix: Option<GnssFix>,
    static_since_s: Option<f64>,
    last_static_update_s: f64,
    zihr_heading_rad: f64,
    last_nhc_s: f64,
    rejected_run: u32,
    mean_dt_s: f64,
    vehicle_from_body: Matrix3<f64>,
    lever_arm: Vector3<f64>,
    pub stats: FilterStats,
    step: u64,
    diverged: Option<Divergence>,
    /// Diagnostics only (None in every production path): called with the covariance after
    /// each propagation (`CovPoint::Propagated`) and each successful update
    /// (`CovPoint::Updated`), e.g. to round it to f32 or perturb it and measure the filter's
    /// sensitivity (host test `cpu_covariance_sensitivity_256x10min`).
    #[doc(hidden)]
    pub cov_hook: Option<fn(&mut Cov, CovPoint)>,
    /// The forward pass's events for a smoother (None unless [`Filter::set_trace`] asked).
    trace: Option<Trace>,
}

/// The record of [`TraceEvent`]s: the first `len` of `events` are this record's; the slots
/// after them are an earlier record's, kept to be overwritten in place (a propagation copies
/// only F's `len` entries into a slot that held one).
#[derive(Clone, Debug, Default)]
struct Trace {
    events: Vec<TraceEvent>,
    len: usize,
}

impl Trace {
    /// The next slot to write: an earlier event to overwrite, or None (push).
    fn next_slot(&mut self) -> Option<&mut TraceEvent> {
        self.events.get_mut(self.len)
    }
    fn push(&mut self, e: TraceEvent) {
        match self.events.get_mut(self.len) {
            Some(slot) => *slot = e,
            None => self.events.push(e),
        }
        self.len += 1;
    }
}

/// One event of the forward pass, recorded for a smoother ([`Filter::set_trace`]): the
/// propagations and the updates that changed the state, in the order the filter ran them
/// (GNSS-split sub-steps, constraint updates and late fixes included). Recording copies and
/// adds; it never changes the filter's own numbers.
#[derive(Clone, Debug)]
pub enum TraceEvent {
    /// P ← Φ (P + ½Q dt) Φᵀ + ½Q dt with Φ = I + F·dt; `t_s` is the time after it.
    Propagate { t_s: f64, dt_s: f64, f: SparseF, q: ekf::ProcessNoise },
    /// An update that was applied (accepted, or accepted with an inflated R).
    Update(UpdateTrace),
}

/// What an applied update was, in the terms of z = H δx + v: the first `m` rows of `h`, the
/// innovation ν (= z, the error state being 0 before every update), S⁻¹ = (H P⁻ Hᵀ + R)⁻¹
/// with the R it used (inflated by the gate where it was) and the gain K = P⁻ Hᵀ S⁻¹, both
/// recomputed from P⁻ beside the update (the update's own arithmetic is not touched).
#[derive(Clone, Debug)]
pub struct UpdateTrace {
    pub t_s: f64,
    pub m: usize,
    pub h: SMatrix<f64, 3, N_STATES>,
    pub nu: Vector3<f64>,
    /// Diagonal of the R used.
    pub r: Vector3<f64>,
    pub s_inv: Matrix3<f64>,
    pub k: SMatrix<f64, N_STATES, 3>,
}

/// Where [`Filter::cov_hook`] is called.
#[doc(hidden)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CovPoint {
    Propagated,
    Updated,
}

fn vec3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::from(a)
}

impl Filter {
    /// Start at the given initial state (KF-GINS style), valid at `init.nav.t_s`.
    pub fn new(params: FilterParams, init: &InitialState) -> Self {
        let nav = NavNominal::from_nav_state(&init.nav);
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
        let imu = ImuErrors {
            gyro_bias_rad_s: vec3(init.gyro_bias_rad_s),
            accel_bias_m_s2: vec3(init.accel_bias_m_s2),
            gyro_scale: vec3(init.gyro_scale),
            accel_scale: vec3(init.accel_scale),
        };
        let heading = init.nav.rpy_rad[2];
        Filter {
            vehicle_from_body: dcm_from_euler(&params.vehicle_from_body_rpy_rad).transpose(),
            lever_arm: vec3(params.lever_arm_body_m),
            params,
            nav,
            mech: Mechanizer::new(),
            imu,
            p,
            t_s: init.nav.t_s,
            prev_t_end_s: None,
            pending_gnss: VecDeque::new(),
            f_sparse: SparseF::default(),
            detector: StaticDetector::default(),
            gnss_speed_m_s: None,
            last_fix: None,
            static_since_s: None,
            last_static_update_s: f64::NEG_INFINITY,
            zihr_heading_rad: heading,
            last_nhc_s: f64::NEG_INFINITY,
            rejected_run: 0,
            mean_dt_s: 0.0,
            stats: FilterStats::default(),
            step: 0,
            diverged: None,
            cov_hook: None,
            trace: None,
        }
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
    pub fn covariance(&self) -> &Cov {
        &self.p
    }
    pub fn diverged(&self) -> Option<Divergence> {
        self.diverged
    }
    pub fn steps(&self) -> u64 {
        self.step
    }
    /// Standard deviation of every error state.
    pub fn std_dev(&self) -> [f64; N_STATES] {
        std::array::from_fn(|i| self.p[(i, i)].max(0.0).sqrt())
    }
    pub fn is_static(&self) -> bool {
        self.static_since_s.is_some()
    }

    /// Start (`true`, with an empty record) or stop (`false`, dropping it) recording the
    /// forward pass's [`TraceEvent`]s for a smoother.
    pub fn set_trace(&mut self, on: bool) {
        self.trace = if on { Some(Trace::default()) } else { None };
    }
    /// Start recording (with an empty record) into `buf`, e.g. the buffer a
    /// [`Filter::take_trace_buffer`] gave back: its events are overwritten in place, so that a
    /// smoother re-running segment after segment reuses one allocation and copies only what
    /// each event holds.
    pub fn set_trace_buffer(&mut self, buf: Vec<TraceEvent>) {
        self.trace = Some(Trace { events: buf, len: 0 });
    }
    /// Events recorded since tracing began or was last taken (0 when not tracing).
    pub fn trace_len(&self) -> usize {
        self.trace.as_ref().map_or(0, |t| t.len)
    }
    /// The events recorded since tracing began or was last taken.
    pub fn trace(&self) -> &[TraceEvent] {
        self.trace.as_ref().map_or(&[], |t| &t.events[..t.len])
    }
    /// Take the recorded events (tracing goes on with an empty record).
    pub fn take_trace(&mut self) -> Vec<TraceEvent> {
        match &mut self.trace {
            Some(t) => {
                let mut e = std::mem::take(&mut t.events);
                e.truncate(std::mem::take(&mut t.len));
                e
            }
            None => Vec::new(),
        }
    }
    /// Take the whole trace buffer for [`Filter::set_trace_buffer`]: its first
    /// [`Filter::trace_len`] events are the record, the rest are stale (tracing goes on with an
    /// empty record).
    pub fn take_trace_buffer(&mut self) -> Vec<TraceEvent> {
        match &mut self.trace {
            Some(t) => {
                t.len = 0;
                std::mem::take(&mut t.events)
            }
            None => Vec::new(),
        }
    }

    fn flag(&mut self, reason: DivergenceReason) {
        if self.diverged.is_none() {
            self.diverged = Some(Divergence { step: self.step, t_s: self.t_s, reason });
        }
    }

    /// Queue a GNSS fix; it is applied when the IMU stream reaches its time.
    pub fn push_gnss(&mut self, fix: &GnssFix) {
        if let Some(prev) = self.last_fix {
            let dt = fix.t_s - prev.t_s;
            if dt > 0.0 && dt < 1.5 {
                let d = earth::ned_offset_m(prev.lat_rad, prev.lon_rad, prev.h_m, fix.lat_rad, fix.lon_rad, fix.h_m);
                self.gnss_speed_m_s = Some(d.norm() / dt);
            } else {
                self.gnss_speed_m_s = None;
            }
        }
        self.last_fix = Some(*fix);
        if fix.t_s <= self.t_s {
            // Late: apply now (no look-back in a real-time filter); counted.
            self.stats.gnss_late += 1;
            self.gnss_update(fix);
        } else {
            // keep the queue ordered by time
            let pos = self.pending_gnss.iter().position(|f| f.t_s > fix.t_s).unwrap_or(self.pending_gnss.len());
            self.pending_gnss.insert(pos, *fix);
        }
    }

    /// Process one IMU increment (stamped time).
    pub fn push_imu(&mut self, s: &ImuSample) -> ImuStatus {
        if self.diverged.is_some() {
            return ImuStatus::Diverged;
        }
        let t_end = s.t_s - self.params.imu_time_offset_s;
        let Some(t_begin) = self.prev_t_end_s else {
            self.prev_t_end_s = Some(t_end);
            return ImuStatus::BeforeStart;
        };
        if t_end == t_begin {
            self.stats.imu_duplicate += 1;
            return ImuStatus::Duplicate;
        }
        if t_end < t_begin {
            self.stats.imu_backward += 1;
            return ImuStatus::Backward;
        }
        self.prev_t_end_s = Some(t_end);
        if t_end <= self.t_s {
            return ImuStatus::BeforeStart;
        }
        let dt_full = t_end - t_begin;
        if t_begin > self.t_s {
            self.t_s = t_begin; // a gap before the first used sample, or dropped samples
        }
        let full = Increment { dtheta_rad: vec3(s.dtheta_rad), dvel_m_s: vec3(s.dvel_m_s), dt_s: dt_full };
        // the part of this increment after the filter's time
        let mut remaining = full.scaled((t_end - self.t_s) / dt_full);
        while let Some(fix) = self.pending_gnss.front().copied() {
            if fix.t_s > t_end {
                break;
            }
            self.pending_gnss.pop_front();
            let part_dt = fix.t_s - self.t_s;
            if part_dt > 0.0 && remaining.dt_s > 0.0 {
                let part = remaining.scaled(part_dt / remaining.dt_s);
                self.propagate(&part);
                remaining = remaining.scaled((remaining.dt_s - part_dt) / remaining.dt_s);
            }
            self.gnss_update(&fix);
        }
        if remaining.dt_s > 1e-12 {
            self.propagate(&remaining);
        }
        self.t_s = t_end;
        self.step += 1;
        self.stats.imu_used += 1;
        self.motion_constraints(&full);
        if self.diverged.is_some() {
            return ImuStatus::Diverged;
        }
        ImuStatus::Used
    }

    /// Mechanize a (part of an) increment and propagate the covariance.
    fn propagate(&mut self, raw: &Increment) {
        let dt = raw.dt_s;
        let e = &self.imu;
        let inc = Increment {
            dtheta_rad: (raw.dtheta_rad - e.gyro_bias_rad_s * dt).component_div(&(Vector3::repeat(1.0) + e.gyro_scale)),
            dvel_m_s: (raw.dvel_m_s - e.accel_bias_m_s2 * dt).component_div(&(Vector3::repeat(1.0) + e.accel_scale)),
            dt_s: dt,
        };
        self.mech.step(&mut self.nav, &inc);
        self.t_s += dt;
        let f_b = inc.dvel_m_s / dt;
        let w_b = inc.dtheta_rad / dt;
        ekf::system_matrix(&self.nav, &f_b, &w_b, &self.params.imu_noise, &mut self.f_sparse);
        let q = ekf::process_noise(&self.nav, &self.params.imu_noise);
        ekf::propagate_covariance(&mut self.p, &self.f_sparse, &q, dt);
        if let Some(tr) = &mut self.trace {
            // into a slot that held a propagation, only F's entries are copied
            let src = &self.f_sparse;
            if let Some(TraceEvent::Propagate { t_s, dt_s, f, q: qs }) = tr.next_slot() {
                let n = src.len;
                (*t_s, *dt_s, *qs, f.len) = (self.t_s, dt, q, n);
                f.row[..n].copy_from_slice(&src.row[..n]);
                f.col[..n].copy_from_slice(&src.col[..n]);
                f.val[..n].copy_from_slice(&src.val[..n]);
                tr.len += 1;
            } else {
                tr.push(TraceEvent::Propagate { t_s: self.t_s, dt_s: dt, f: src.clone(), q });
            }
        }
        if let Some(h) = self.cov_hook {
            h(&mut self.p, CovPoint::Propagated);
        }
        for i in 0..N_STATES {
            let d = self.p[(i, i)];
            if !d.is_finite() {
                self.flag(DivergenceReason::NonFinite);
                return;
            }
            if d < 0.0 {
                self.flag(DivergenceReason::NegativeVariance);
                return;
            }
        }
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
    }

    /// Apply one update and feed it back. Returns the outcome (None if it failed).
    fn apply<const M: usize>(
        &mut self,
        h: &nalgebra::SMatrix<f64, M, N_STATES>,
        z: &SVector<f64, M>,
        r: &SVector<f64, M>,
        gate: f64,
        inflate: bool,
    ) -> Option<UpdateOutcome> {
        let mut dx = StateVec::zeros();
        let p_prior = self.trace.as_ref().map(|_| self.p);
        match ekf::joseph_update(&mut self.p, &mut dx, h, z, r, gate, inflate) {
            Ok(o) => {
                if let (Some(tr), Some(p0)) = (&mut self.trace, &p_prior) {
                    if o.accepted {
                        // the R the update used: inflated by NIS/gate where the gate inflated it
                        let r_used = if gate > 0.0 && o.nis > gate && inflate { r * (o.nis / gate) } else { *r };
                        let (s_inv, k) = ekf::update_terms(p0, h, &r_used);
                        let mut u = UpdateTrace {
                            t_s: self.t_s,
                            m: M,
                            h: SMatrix::zeros(),
                            nu: Vector3::zeros(),
                            r: Vector3::zeros(),
                            s_inv: Matrix3::zeros(),
                            k: SMatrix::zeros(),
                        };
                        u.h.fixed_view_mut::<M, N_STATES>(0, 0).copy_from(h);
                        u.nu.fixed_rows_mut::<M>(0).copy_from(z);
                        u.r.fixed_rows_mut::<M>(0).copy_from(&r_used);
                        u.s_inv.fixed_view_mut::<M, M>(0, 0).copy_from(&s_inv);
                        u.k.fixed_columns_mut::<M>(0).copy_from(&k);
                        tr.push(TraceEvent::Update(u));
                    }
                }
                if let Some(hk) = self.cov_hook {
                    hk(&mut self.p, CovPoint::Updated);
                }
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

    fn gnss_update(&mut self, fix: &GnssFix) {
        if self.diverged.is_some() {
            return;
        }
        let u = &self.params.updates;
        let scale = u.gnss_std_scale[fix.solution.index()];
        let floor = u.gnss_std_floor_m;
        let std = Vector3::from(fix.std_ned_m.map(|s| s.max(floor) * scale));
        let (gate, inflate) = (u.gnss_gate_chi2, u.gnss_gate_inflate);
        let (h, z, r) = updates::cupt_eq9_11(&self.nav, &self.lever_arm, fix.lat_rad, fix.lon_rad, fix.h_m, &std);
        if let Some(o) = self.apply(&h, &z, &r, gate, inflate) {
            record(&mut self.stats.gnss, &o, 3);
            if o.accepted {
                self.rejected_run = 0;
            } else {
                self.rejected_run += 1;
                if self.rejected_run >= GATE_STORM_LEN {
                    self.flag(DivergenceReason::GateStorm);
                }
            }
        }
    }

    /// Static detection, ZUPT, ZIHR and NHC after an IMU step.
    fn motion_constraints(&mut self, full: &Increment) {
        let dt = full.dt_s;
        let sd = self.params.static_detect;
        self.mean_dt_s = if self.mean_dt_s > 0.0 { self.mean_dt_s + 0.01 * (dt - self.mean_dt_s) } else { dt };
        let nominal = self.mean_dt_s;
        self.detector.push(dt, full.dvel_m_s.norm() / nominal, full.dtheta_rad.norm() / nominal, sd.window_s);
        let gnss_ok = self.gnss_speed_m_s.is_none_or(|v| v < sd.gnss_speed_max_m_s);
        let is_static = gnss_ok && self.detector.is_static(&sd);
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
                    let (h, z, r) = updates::zupt_eq5_6(&self.nav, u.zupt_std_m_s);
                    if let Some(o) = self.apply(&h, &z, &r, 0.0, false) {
                        record(&mut self.stats.zupt, &o, 3);
                    }
                }
                if u.zihr_enabled {
                    let (h, z, r) = updates::zihr_eq13_14(&self.nav, self.zihr_heading_rad, since, u.zihr_std_rad);
                    if let Some(o) = self.apply(&h, &z, &r, 0.0, false) {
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
                if let Some(o) = self.apply(&h, &z, &r, 0.0, false) {
                    record(&mut self.stats.nhc, &o, 2);
                }
                self.last_nhc_s = self.t_s;
            }
        }
    }

    /// ZUPT now (fine alignment).
    pub fn update_zupt(&mut self, std_m_s: f64) {
        let (h, z, r) = updates::zupt_eq5_6(&self.nav, std_m_s);
        if let Some(o) = self.apply(&h, &z, &r, 0.0, false) {
            record(&mut self.stats.zupt, &o, 3);
        }
    }

    /// ECERU now (fine alignment) with the mean bias-corrected gyro output of a static window.
    pub fn update_eceru(&mut self, mean_gyro_in_body_rad_s: &Vector3<f64>, std_rad_s: f64) {
        let w = (mean_gyro_in_body_rad_s - self.imu.gyro_bias_rad_s)
            .component_div(&(Vector3::repeat(1.0) + self.imu.gyro_scale));
        let (h, z, r) = updates::eceru_eq7_8(&self.nav, &w, std_rad_s);
        if let Some(o) = self.apply(&h, &z, &r, 0.0, false) {
            record(&mut self.stats.eceru, &o, 1);
        }
    }
}

fn record(s: &mut InnovationStats, o: &UpdateOutcome, dim: u32) {
    s.dim = dim;
    if o.accepted {
        s.count += 1;
        s.nis_sum += o.nis;
        s.nll_sum += o.nll;
    } else {
        s.rejected += 1;
    }
}
