//! The run cursor: one filter instance's run over a prepared drive, written once for both CPU
//! kernels (the scalar `Filter` in [`run::run_instance`](crate::run::run_instance) and each lane
//! of the batched kernel in [`cpu_batched`](crate::cpu_batched)).
//!
//! Per IMU sample the driver calls [`RunCursor::feed_gnss`] (the fixes due by the sample at the
//! instance's own τ, artificial outage windows withheld), pushes the sample into its filter, and
//! hands the status and the instance's [`FilterCore`] to [`RunCursor::after_imu`]: the outage
//! drift against the withheld fixes, the errors against truth (the IMU decimation and the GNSS
//! epochs), the error bound. [`RunCursor::finish`] gives the instance's metrics. The WGSL kernel
//! mirrors the same order (`kernels/src/wgsl/filter.wgsl`).

use egi_kernels::earth::ned_offset_m;
use egi_kernels::filter_core::{FilterCore, ImuStatus};
use egi_kernels::metrics::{BlockRun, CandidateMetrics, Divergence, DivergenceReason};
use egi_kernels::updates::antenna_position;
use egi_kernels::{FilterParams, GnssFix, ImuSample};
use nalgebra::Vector3;
use std::collections::VecDeque;

use crate::run::{add_truth_errors, truth_errors, PreparedDrive, RunOptions};
use egi_drive_io::truth::TruthCursor;

/// A filter instance as the cursor feeds it GNSS fixes: the scalar `Filter`, or one lane of a
/// batch.
pub trait GnssInput {
    fn push_gnss(&mut self, fix: &GnssFix);
    fn core(&self) -> &FilterCore;
}

impl GnssInput for egi_kernels::filter::Filter {
    fn push_gnss(&mut self, fix: &GnssFix) {
        egi_kernels::filter::Filter::push_gnss(self, fix)
    }
    fn core(&self) -> &FilterCore {
        egi_kernels::filter::Filter::core(self)
    }
}

/// Lane `l` of a batch, as the cursor feeds it.
pub struct BatchLane<'a, const L: usize>(pub &'a mut egi_kernels::batch::BatchFilter<L>, pub usize);

impl<const L: usize> GnssInput for BatchLane<'_, L> {
    fn push_gnss(&mut self, fix: &GnssFix) {
        self.0.push_gnss(self.1, fix)
    }
    fn core(&self) -> &FilterCore {
        self.0.lane(self.1)
    }
}

/// What the driver does after [`RunCursor::after_imu`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    /// The sample was not used (before start, duplicate, backward): go on.
    Skipped,
    /// A used step: hand the instance to the run's sink, go on.
    Used,
    /// The instance's run has ended (diverged, or past the error bound).
    Done,
}

/// One instance's run over a drive (module docs).
pub struct RunCursor<'a> {
    drive: &'a PreparedDrive,
    opts: &'a RunOptions,
    m: CandidateMetrics,
    truth: TruthCursor<'a>,
    /// The next GNSS fix to feed.
    g: usize,
    lever: Vector3<f64>,
    tau_s: f64,
    /// The last withheld fix of the open outage window, whose drift is measured.
    outage_target: Option<GnssFix>,
    /// The open window's withheld fixes that no used step has reached yet (oldest first), each
    /// compared with the antenna position for the window's maximum drift.
    pending: VecDeque<GnssFix>,
    /// The largest drift over the open window's fixes reached so far, m.
    window_max: f64,
    /// The antenna position at the previous used step (with an outage plan).
    prev_step: Option<(f64, (f64, f64, f64))>,
    /// The antenna position at the previous used step, kept while an outage window is open
    /// (from its first withheld fix to its last one's drift), for the interpolation to that
    /// fix's time.
    prev_ant: Option<(f64, (f64, f64, f64))>,
    in_outage: bool,
    used: usize,
    /// GNSS fixes applied (accepted or gated out) before this sample's push: the step that
    /// applies one is a GNSS epoch for `CandidateMetrics::at_gnss`.
    gnss_seen: u64,
    /// The time block being accumulated (with `RunOptions::truth_blocks`).
    block: BlockRun,
    done: bool,
}

impl<'a> RunCursor<'a> {
    pub fn new(drive: &'a PreparedDrive, params: &FilterParams, opts: &'a RunOptions) -> Self {
        // skip fixes before the start
        let mut g = 0;
        while g < drive.gnss.len() && drive.gnss[g].t_s <= drive.init.nav.t_s {
            g += 1;
        }
        RunCursor {
            drive,
            opts,
            m: CandidateMetrics::default(),
            truth: TruthCursor::new(&drive.truth, 1.0),
            g,
            lever: Vector3::from(params.lever_arm_body_m),
            tau_s: params.imu_time_offset_s,
            outage_target: None,
            pending: VecDeque::new(),
            window_max: 0.0,
            prev_step: None,
            prev_ant: None,
            in_outage: false,
            used: 0,
            gnss_seen: 0,
            block: BlockRun::default(),
            done: false,
        }
    }

    /// The IMU samples a run pushes: from the drive's start index to its end or
    /// `RunOptions::max_steps`.
    pub fn samples(drive: &'a PreparedDrive, opts: &RunOptions) -> &'a [ImuSample] {
        let end = match opts.max_steps {
            Some(n) => (drive.start_index + n + 1).min(drive.imu.len()),
            None => drive.imu.len(),
        };
        &drive.imu[drive.start_index..end]
    }

    /// Whether this instance's run has ended.
    pub fn is_done(&self) -> bool {
        self.done
    }
    /// End the run here (a batch's padding lanes, which run along but are never looked at).
    pub fn stop(&mut self) {
        self.done = true;
    }

    /// Push into `f` the GNSS fixes due by sample `s` (at or before its time minus τ) that no
    /// artificial outage window withholds.
    pub fn feed_gnss(&mut self, s: &ImuSample, f: &mut impl GnssInput) {
        let d = self.drive;
        let t_end = s.t_s - self.tau_s;
        while self.g < d.gnss.len() && d.gnss[self.g].t_s <= t_end {
            let fix = d.gnss[self.g];
            self.g += 1;
            if let Some(plan) = &self.opts.outage {
                if let Some(k) = plan.window_index(fix.t_s - d.t_first_s) {
                    let next_same =
                        d.gnss.get(self.g).is_some_and(|n| plan.window_index(n.t_s - d.t_first_s) == Some(k));
                    if !next_same {
                        self.outage_target = Some(fix);
                    }
                    if !self.in_outage {
                        self.in_outage = true;
                        self.prev_ant = None;
                        self.window_max = 0.0;
                        self.pending.clear();
                    }
                    self.pending.push_back(fix);
                    continue; // withheld
                }
            }
            f.push_gnss(&fix);
        }
        let st = &f.core().stats;
        self.gnss_seen = st.gnss.count + st.gnss.rejected;
    }

    /// After the sample's push (its `status`): the outage drift, the errors against truth once
    /// when the decimation or a GNSS epoch samples this step (each schedule adds its sums and
    /// checks the bound in this order, as the kernels do), the error bound.
    pub fn after_imu(&mut self, status: ImuStatus, f: &FilterCore) -> Step {
        if status != ImuStatus::Used {
            if f.diverged().is_some() {
                self.done = true;
                return Step::Done;
            }
            return Step::Skipped;
        }
        self.used += 1;
        let t = f.time_s();
        if self.opts.outage.is_some() {
            let ant = antenna_position(f.nominal(), &self.lever);
            if self.in_outage {
                // the antenna position interpolated to a fix's time, from the step `prev`
                let drift = |fix: &GnssFix, prev: Option<(f64, (f64, f64, f64))>, from_before: bool| {
                    let (la, lo, h) = match prev {
                        Some((tp, (a, b, c))) if t > tp && (!from_before || fix.t_s >= tp) => {
                            let w = ((fix.t_s - tp) / (t - tp)).clamp(0.0, 1.0);
                            (a + w * (ant.0 - a), b + w * (ant.1 - b), c + w * (ant.2 - c))
                        }
                        _ => ant,
                    };
                    let d = ned_offset_m(fix.lat_rad, fix.lon_rad, fix.h_m, la, lo, h);
                    d.x.hypot(d.y)
                };
                // the window's maximum over its fixes, each interpolated from the used step
                // before the one that reaches it (`outage::outage_report`'s definition)
                while let Some(fix) = self.pending.front().copied() {
                    if t < fix.t_s || self.outage_target.is_some_and(|g| g.t_s == fix.t_s) {
                        break;
                    }
                    self.pending.pop_front();
                    self.window_max = self.window_max.max(drift(&fix, self.prev_step, true));
                }
                match self.outage_target {
                    Some(target) if t >= target.t_s => {
                        // the end drift interpolates from a step inside the window (none for
                        // a window of one fix), as the WGSL kernels do
                        let end = drift(&target, self.prev_ant, false);
                        let max = self.window_max.max(drift(&target, self.prev_step, true));
                        self.m.outage_drift_2d_m.add(end);
                        self.m.outage_max_2d_m.add(max);
                        self.m.outage_spread.add(max, end);
                        self.outage_target = None;
                        self.pending.clear();
                        self.in_outage = false;
                    }
                    _ => self.prev_ant = Some((t, ant)),
                }
            }
            self.prev_step = Some((t, ant));
        }
        let every = self.opts.eval_every_n;
        let decimated = every > 0 && self.used.is_multiple_of(every);
        let epoch = f.stats.gnss.count + f.stats.gnss.rejected != self.gnss_seen;
        if decimated || epoch {
            if let Some(tr) = self.truth.at(t) {
                let e = truth_errors(&f.nav_state(), &tr);
                // NaN counts as past the bound
                let bound_hit = (e[1].is_nan() || e[1] > self.opts.error_bound_m) && f.diverged().is_none();
                let blocks = self.opts.truth_blocks.as_ref().map(|b| (b, &mut self.block));
                add_truth_errors(&mut self.m, t, &e, (decimated, epoch, bound_hit), blocks);
                if bound_hit {
                    self.m.diverged =
                        Some(Divergence { step: f.steps(), t_s: t, reason: DivergenceReason::ErrorBound });
                    self.done = true;
                    return Step::Done;
                }
            }
        }
        Step::Used
    }

    /// The instance's metrics at the end of its run.
    pub fn finish(mut self, f: &FilterCore) -> CandidateMetrics {
        self.block.close(&mut self.m.block_spread);
        let mut m = self.m;
        m.steps = f.steps();
        if m.diverged.is_none() {
            m.diverged = f.diverged();
        }
        m.gnss = f.stats.gnss;
        m.zupt = f.stats.zupt;
        m.nhc = f.stats.nhc;
        m.zihr = f.stats.zihr;
        m.gaps = f.stats.gaps;
        m.final_nav = Some(f.nav_state());
        m
    }
}
