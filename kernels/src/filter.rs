//! The streaming reference filter (f64): `push_imu`, `push_gnss`, no look-ahead. This is the
//! real-time filter that tuned configs are exported to; batch runs are a loop over it.
//!
//! A [`Filter`] is one [`FilterCore`] (the instance's state and event logic, shared with the
//! batched kernel: `filter_core.rs`) plus its covariance, the scalar mechanization and
//! covariance propagation, and what only the scalar filter records: the smoother's trace and a
//! diagnostic covariance hook.

use nalgebra::{Matrix3, SMatrix, Vector3};

use crate::ekf::{self, Cov, SparseF, StateVec};
use crate::filter_core::{
    initial_covariance, Coast, CovStore, Measurement, UpdateResult, GAP_Q_HEADING, GAP_Q_VEL_NED,
};
pub use crate::filter_core::{FilterCore, FilterStats, ImuErrors, ImuStatus, GATE_STORM_LEN};
use crate::mech::Increment;
use crate::params::{FilterParams, InitialState};
use crate::state::*;
use crate::types::{GnssFix, ImuSample};

/// One instance of the loosely coupled EKF (the paper's 21 states and the fixes' error): its [`FilterCore`] (read through
/// `Deref`: time, nominal state, IMU errors, counters, divergence) and its covariance.
#[derive(Clone, Debug)]
pub struct Filter {
    core: FilterCore,
    p: Cov,
    f_sparse: SparseF,
    /// Diagnostics only (None in every production path): called with the covariance after
    /// each propagation (`CovPoint::Propagated`) and each successful update
    /// (`CovPoint::Updated`), e.g. to round it to f32 or perturb it and measure the filter's
    /// sensitivity (host test `cpu_covariance_sensitivity_256x10min`).
    #[doc(hidden)]
    pub cov_hook: Option<fn(&mut Cov, CovPoint)>,
    /// The forward pass's events for a smoother (None unless [`Filter::set_trace`] asked).
    trace: Option<Trace>,
}

impl std::ops::Deref for Filter {
    type Target = FilterCore;
    fn deref(&self) -> &FilterCore {
        &self.core
    }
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
    /// The Gauss-Markov transition of one block (`CovStore::scale_block`): Φ = I but φ on the
    /// block's 3 states, then the discrete process noise `var_add` on its diagonal; `t_s` is
    /// the time of the fix it carries the block to.
    ScaleBlock { t_s: f64, blk: usize, phi: f64, var_add: [f64; 3] },
}

/// P ← Φ P Φᵀ + diag(var_add) on the block at `blk`, Φ = I but φ on the block's 3 states:
/// its rows and columns × φ, then its diagonal + `var_add` (the scalar filter's
/// `CovStore::scale_block`; the smoother's and the error budget's replay of it).
pub fn scale_block(p: &mut Cov, blk: usize, phi: f64, var_add: [f64; 3]) {
    for i in blk..blk + 3 {
        for j in 0..N_STATES {
            p[(i, j)] *= phi;
            p[(j, i)] *= phi;
        }
    }
    for (k, v) in var_add.iter().enumerate() {
        p[(blk + k, blk + k)] += v;
    }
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

/// The scalar filter's covariance as an update reaches it, with the smoother's trace and the
/// diagnostic hook beside it.
struct ScalarCov<'a> {
    p: &'a mut Cov,
    trace: &'a mut Option<Trace>,
    hook: Option<fn(&mut Cov, CovPoint)>,
}

impl CovStore for ScalarCov<'_> {
    fn update<const M: usize>(&mut self, t_s: f64, m: &Measurement<M>, dx: &mut StateVec) -> UpdateResult {
        let Measurement { h, z, r, gate } = m;
        let p_prior = self.trace.as_ref().map(|_| *self.p);
        let o = ekf::joseph_update(self.p, dx, h, z, r, *gate)?;
        if let (Some(tr), Some(p0)) = (self.trace.as_mut(), &p_prior) {
            if o.accepted {
                // the R the update used: scaled where the gate inflated or down-weighted it
                let r_used = r * o.r_scale;
                let (s_inv, k) = ekf::update_terms(p0, h, &r_used);
                let mut u = UpdateTrace {
                    t_s,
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
        if let Some(hk) = self.hook {
            hk(self.p, CovPoint::Updated);
        }
        Ok(o)
    }
    fn scale_block(&mut self, t_s: f64, blk: usize, phi: f64, var_add: [f64; 3]) {
        scale_block(self.p, blk, phi, var_add);
        if let Some(tr) = self.trace.as_mut() {
            tr.push(TraceEvent::ScaleBlock { t_s, blk, phi, var_add });
        }
    }
    fn var(&self, i: usize) -> f64 {
        self.p[(i, i)]
    }
}

impl Filter {
    /// Start at the given initial state (KF-GINS style), valid at `init.nav.t_s`.
    pub fn new(params: FilterParams, init: &InitialState) -> Self {
        Filter {
            p: initial_covariance(&params, init),
            core: FilterCore::new(params, init),
            f_sparse: SparseF::default(),
            cov_hook: None,
            trace: None,
        }
    }

    /// Say what one increment of the drive's source covers ([`FilterCore::set_increment_span`]).
    pub fn set_increment_span(&mut self, span: crate::types::ImuIncrementSpan) {
        self.core.set_increment_span(span);
    }

    /// The instance's state and event logic (also reachable through `Deref`).
    pub fn core(&self) -> &FilterCore {
        &self.core
    }
    pub fn covariance(&self) -> &Cov {
        &self.p
    }
    /// Standard deviation of every error state.
    pub fn std_dev(&self) -> [f64; N_STATES] {
        std::array::from_fn(|i| self.p[(i, i)].max(0.0).sqrt())
    }

    /// The core and the covariance as its updates reach it, borrowed apart.
    fn split(&mut self) -> (&mut FilterCore, ScalarCov<'_>) {
        (&mut self.core, ScalarCov { p: &mut self.p, trace: &mut self.trace, hook: self.cov_hook })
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

    /// Queue a GNSS fix; it is applied when the IMU stream reaches its time.
    pub fn push_gnss(&mut self, fix: &GnssFix) {
        let (core, mut cov) = self.split();
        core.push_gnss(&mut cov, fix);
    }

    /// Process one IMU increment (stamped time).
    pub fn push_imu(&mut self, s: &ImuSample) -> ImuStatus {
        let mut span = match self.core.begin_imu(s) {
            Ok(span) => span,
            Err(status) => return status,
        };
        // across a recording gap: coast, applying the fixes inside it at their times
        while let Some(c) = self.core.next_coast(&mut span) {
            match c {
                Coast::Step(hold) => self.propagate(&hold, true),
                Coast::Fix(fix) => {
                    let (core, mut cov) = self.split();
                    core.gnss_update(&mut cov, &fix);
                }
            }
        }
        while let Some((part, fix)) = self.core.next_gnss_split(&mut span) {
            if let Some(part) = part {
                self.propagate(&part, false);
            }
            let (core, mut cov) = self.split();
            core.gnss_update(&mut cov, &fix);
        }
        if let Some(rest) = FilterCore::rest_of(&span) {
            self.propagate(&rest, false);
        }
        let (core, mut cov) = self.split();
        core.end_imu(&mut cov, &span)
    }

    /// Mechanize a (part of an) increment and propagate the covariance; `coast`: a hold step
    /// across a recording gap, with the vehicle's unknown motion added to Q.
    fn propagate(&mut self, raw: &Increment, coast: bool) {
        let dt = raw.dt_s;
        let inc = self.core.corrected(raw);
        let core = &mut self.core;
        core.mech.step(&mut core.nav, &inc);
        core.t_s += dt;
        let f_b = inc.dvel_m_s / dt;
        let w_b = inc.dtheta_rad / dt;
        ekf::system_matrix(&core.nav, &f_b, &w_b, &core.params.imu_noise, &mut self.f_sparse);
        let mut q = ekf::process_noise(&core.nav, &core.params.imu_noise);
        if coast {
            for i in 0..3 {
                q.vel[(i, i)] += GAP_Q_VEL_NED[i];
            }
            q.att[(2, 2)] += GAP_Q_HEADING;
        }
        ekf::propagate_covariance(&mut self.p, &self.f_sparse, &q, dt);
        if let Some(tr) = &mut self.trace {
            // into a slot that held a propagation, only F's entries are copied
            let src = &self.f_sparse;
            if let Some(TraceEvent::Propagate { t_s, dt_s, f, q: qs }) = tr.next_slot() {
                let n = src.len;
                (*t_s, *dt_s, *qs, f.len) = (core.t_s, dt, q, n);
                f.row[..n].copy_from_slice(&src.row[..n]);
                f.col[..n].copy_from_slice(&src.col[..n]);
                f.val[..n].copy_from_slice(&src.val[..n]);
                tr.len += 1;
            } else {
                tr.push(TraceEvent::Propagate { t_s: core.t_s, dt_s: dt, f: src.clone(), q });
            }
        }
        if let Some(h) = self.cov_hook {
            h(&mut self.p, CovPoint::Propagated);
        }
        let p = &self.p;
        self.core.check_propagation(|i| p[(i, i)]);
    }

    /// ZUPT now (fine alignment).
    pub fn update_zupt(&mut self, std_m_s: f64) {
        let (core, mut cov) = self.split();
        core.update_zupt(&mut cov, std_m_s);
    }

    /// ECERU now (fine alignment) with the mean bias-corrected gyro output of a static window.
    pub fn update_eceru(&mut self, mean_gyro_in_body_rad_s: &Vector3<f64>, std_rad_s: f64) {
        let (core, mut cov) = self.split();
        core.update_eceru(&mut cov, mean_gyro_in_body_rad_s, std_rad_s);
    }
}
