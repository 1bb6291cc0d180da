//! Forward-backward smoothing of a recorded drive (post-processing): the Rauch–Tung–Striebel
//! smoother of the error-state EKF, in Bierman's adjoint (modified Bryson–Frazier)
//! form, run about the forward filter's nominal trajectory. Design and equations:
//! `docs/smoother.md`.
//!
//! Memory does not grow with the drive's length × the covariance: the forward pass keeps only
//! a clone of the filter every `segment_s` seconds (a checkpoint); the backward pass goes
//! through the segments newest first, re-running the forward filter from a segment's
//! checkpoint with its trace on ([`Filter::set_trace`]: per step the sparse F, dt, Q and per
//! applied update H, ν, R, S⁻¹, K) and the covariance at the output epochs, then runs the
//! adjoint recursion backwards over that one segment.

use egi_kernels::earth;
use egi_kernels::ekf::{Cov, SparseF, StateVec};
use egi_kernels::filter::{Filter, FilterStats, ImuStatus, TraceEvent, UpdateTrace};
use egi_kernels::mech::NavNominal;
use egi_kernels::metrics::DivergenceReason;
use egi_kernels::outage::OutagePlan;
use egi_kernels::rot::quat_from_rotvec;
use egi_kernels::state::{ATT, N_STATES, POS, STATE_NAMES, VEL};
use egi_kernels::{FilterParams, GnssFix, NavState};
use nalgebra::{Matrix3, SMatrix, Vector3};

use crate::replay::{errors_against, roll_pitch_var, Replay, ReplaySample};
use crate::run::PreparedDrive;
use egi_drive_io::truth::TruthCursor;
use egi_kernels::metrics::CandidateMetrics;

/// What to smooth and what to keep.
#[derive(Clone, Debug, PartialEq)]
pub struct SmoothOptions {
    /// Keep the trajectories after every n-th used IMU step (1 = every step, 20 = 10 Hz at
    /// 200 Hz), as `run::run_with_trajectory`.
    pub every_n: usize,
    /// Seconds of IMU data between two checkpoints of the forward filter: the backward pass
    /// holds one such segment's trace. `f64::INFINITY` keeps the whole drive's (one segment).
    /// The default, 5 s, keeps a segment's trace (≈ 1.8 MB at 200 Hz) in the CPU's caches
    /// between its recording and the backward pass over it.
    pub segment_s: f64,
    /// Stop after this many IMU samples past the start (None = the whole drive).
    pub max_steps: Option<usize>,
    /// Artificial GNSS outages: the fixes inside the windows are withheld from the forward
    /// filter, as `run::run_instance` withholds them (None = every fix is used).
    pub outage: Option<OutagePlan>,
    /// Also smooth the epochs the tuner's scores sample beside the decimation (every step that
    /// applied a GNSS fix; with `outage`, the steps on either side of each withheld fix, for
    /// each window's end and maximum drift) into [`Smoothed::scoring_epochs`].
    pub scoring_epochs: bool,
}

impl Default for SmoothOptions {
    fn default() -> Self {
        SmoothOptions { every_n: 1, segment_s: 5.0, max_steps: None, outage: None, scoring_epochs: false }
    }
}

/// Why an epoch of [`Smoothed::scoring_epochs`] is there (bits of [`ScoringEpoch::tags`]).
pub mod tag {
    /// An epoch of the decimation (`every_n`): also in `Smoothed::smoothed`.
    pub const DECIMATED: u8 = 1;
    /// The step applied a GNSS fix (accepted or gated out): `CandidateMetrics::at_gnss`.
    pub const GNSS_EPOCH: u8 = 2;
    /// The used step before the one that reaches a withheld fix's time.
    pub const BEFORE_WITHHELD: u8 = 4;
    /// The first used step at or past the time of an outage window's last withheld fix.
    pub const AT_WITHHELD: u8 = 8;
    /// The first used step at or past the time of a withheld fix before a window's last one
    /// (for the window's maximum drift).
    pub const AT_WITHHELD_MID: u8 = 16;
}

/// A smoothed epoch the tuner's scores sample ([`SmoothOptions::scoring_epochs`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScoringEpoch {
    /// [`tag`] bits.
    pub tags: u8,
    pub point: TrajPoint,
    /// With `tag::AT_WITHHELD` or `tag::AT_WITHHELD_MID`: the withheld fix this step reaches.
    pub withheld: Option<GnssFix>,
}

/// One epoch of a trajectory: the navigation state and the σ of all the error states (the
/// order of `egi_kernels::state`; position NED m, velocity NED m/s, attitude φ rad, …).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrajPoint {
    pub nav: NavState,
    pub std: [f64; N_STATES],
    /// Covariance of the attitude errors φ_N and φ_E, rad² (for roll and pitch σ).
    pub att_ne_cov_rad2: f64,
}

impl TrajPoint {
    pub fn pos_std_ned_m(&self) -> [f64; 3] {
        [self.std[POS], self.std[POS + 1], self.std[POS + 2]]
    }
    pub fn vel_std_ned_m_s(&self) -> [f64; 3] {
        [self.std[VEL], self.std[VEL + 1], self.std[VEL + 2]]
    }
    pub fn att_std_rad(&self) -> [f64; 3] {
        [self.std[ATT], self.std[ATT + 1], self.std[ATT + 2]]
    }
    /// σ of roll, pitch, yaw, rad: φ's north/east covariance rotated into the heading frame
    /// (as `replay::ReplaySample::rpy_std_rad`).
    pub fn rpy_std_rad(&self) -> [f64; 3] {
        let (rv, pv) =
            roll_pitch_var(self.nav.rpy_rad[2], self.std[ATT].powi(2), self.std[ATT + 1].powi(2), self.att_ne_cov_rad2);
        [rv.max(0.0).sqrt(), pv.max(0.0).sqrt(), self.std[ATT + 2]]
    }
}

/// How the smoothing went (sizes, for reports and the benchmark).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SmoothStats {
    pub imu_steps: u64,
    pub gnss_updates: u64,
    pub segments: usize,
    /// Most trace events one segment held.
    pub max_segment_events: usize,
    /// Events of the whole drive (propagations, GNSS-split sub-steps, applied updates).
    pub events: u64,
}

/// The forward filter's and the smoothed trajectory at the same epochs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Smoothed {
    pub forward: Vec<TrajPoint>,
    pub smoothed: Vec<TrajPoint>,
    pub stats: SmoothStats,
    /// The trajectories hold every `every_n`-th used IMU step.
    pub every_n: usize,
    /// With [`SmoothOptions::scoring_epochs`]: every epoch the scores sample, in time order.
    pub scoring_epochs: Vec<ScoringEpoch>,
    /// The forward filter's counters and innovation statistics at its end.
    pub forward_stats: FilterStats,
    /// The forward filter's last state.
    pub forward_final: Option<NavState>,
}

impl Smoothed {
    pub fn forward_navs(&self) -> Vec<NavState> {
        self.forward.iter().map(|p| p.nav).collect()
    }
    pub fn smoothed_navs(&self) -> Vec<NavState> {
        self.smoothed.iter().map(|p| p.nav).collect()
    }

    /// The two passes as replays for a viewer (`egi smooth --rerun`), forward first: every
    /// `stride`-th epoch with its σ and its errors against the drive's truth. The smoother
    /// keeps neither NIS nor IMU errors: those are empty and zero.
    pub fn replays(&self, drive: &PreparedDrive, params: &FilterParams, stride: usize) -> [Replay; 2] {
        let every_n = self.every_n * stride.max(1);
        let pass = |label: &str, points: &[TrajPoint]| {
            let mut truth = TruthCursor::new(&drive.truth, 1.0);
            let samples = points
                .iter()
                .step_by(stride.max(1))
                .map(|p| ReplaySample {
                    nav: p.nav,
                    pos_std_ned_m: p.pos_std_ned_m(),
                    vel_std_ned_m_s: p.vel_std_ned_m_s(),
                    rpy_std_rad: p.rpy_std_rad(),
                    gyro_bias_rad_s: [0.0; 3],
                    accel_bias_m_s2: [0.0; 3],
                    gyro_scale: [0.0; 3],
                    accel_scale: [0.0; 3],
                    errors: truth.at(p.nav.t_s).map(|t| errors_against(&p.nav, &t)),
                })
                .collect();
            Replay {
                label: label.to_string(),
                params: *params,
                metrics: CandidateMetrics::default(),
                samples,
                nis: vec![],
                every_n,
            }
        };
        [pass("forward filter", &self.forward), pass("smoothed", &self.smoothed)]
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SmoothError {
    #[error("the drive has no GNSS fix after the filter's start ({t0_s:.3} s): nothing to smooth with")]
    NoGnss { t0_s: f64 },
    #[error("the forward filter diverged ({}) at t = {t_s:.3} s (step {step}); smoothing needs a forward pass that holds", .reason.name())]
    ForwardDiverged { reason: DivergenceReason, t_s: f64, step: u64 },
    #[error("backward pass at t = {t_s:.3} s: {what}")]
    Backward { t_s: f64, what: String, reason: DivergenceReason },
    #[error("re-running the forward filter from its checkpoint gave another state at t = {t_s:.3} s")]
    Recompute { t_s: f64 },
}

/// Row length of [`Rows`]: N_STATES padded to a multiple of 4, so that a row operation is whole
/// 4-wide vector operations (the padding stays 0).
const ROW: usize = N_STATES.div_ceil(4) * 4;

/// The smoother's row-major N_STATES × N_STATES working matrix (rows padded to [`ROW`] with zeros).
type Rows = [[f64; ROW]; N_STATES];

const ZERO_ROWS: Rows = [[0.0; ROW]; N_STATES];

/// Where the forward filter and the drive stand: a checkpoint.
#[derive(Clone)]
struct Checkpoint {
    filter: Filter,
    /// Next IMU sample and next GNSS fix to push.
    imu: usize,
    gnss: usize,
    /// Used IMU steps so far (for the output decimation).
    used: usize,
    /// The last withheld fix of an outage window whose time no used step has reached yet.
    target: Option<GnssFix>,
    /// The window's withheld fixes before its last one that no used step has reached yet.
    mids: std::collections::VecDeque<GnssFix>,
}

/// What [`advance`] tells its sink about a used step.
struct Step {
    /// Used IMU steps so far, this one included.
    used: usize,
    /// The step applied a GNSS fix (accepted or gated out).
    gnss_epoch: bool,
    /// The step is the first at or past the time of this withheld fix.
    reached: Option<GnssFix>,
    /// The step is the first at or past the time of this withheld fix before a window's last
    /// one (only when `reached` is None: one withheld fix per step, the IMU being faster than
    /// the GNSS).
    reached_mid: Option<GnssFix>,
}

/// One output epoch inside a segment's re-run: the trace position after its step, the forward
/// filter's nominal state and covariance there.
struct Mark {
    pos: usize,
    tags: u8,
    t_s: f64,
    nav: NavNominal,
    p: Cov,
}

/// Run the forward filter over the drive and smooth it. See the module documentation.
pub fn smooth(drive: &PreparedDrive, params: &FilterParams, opts: &SmoothOptions) -> Result<Smoothed, SmoothError> {
    let t0 = drive.init.nav.t_s;
    let every_n = opts.every_n.max(1);
    let end = match opts.max_steps {
        Some(n) => (drive.start_index + n + 1).min(drive.imu.len()),
        None => drive.imu.len(),
    };
    let t_last = drive.imu.get(end.saturating_sub(1)).map_or(f64::NEG_INFINITY, |s| s.t_s);
    let g0 = drive.gnss.partition_point(|f| f.t_s <= t0);
    if !drive.gnss[g0..].iter().any(|f| f.t_s <= t_last - params.imu_time_offset_s) {
        return Err(SmoothError::NoGnss { t0_s: t0 });
    }
    // segment length in samples, from the mean IMU interval
    let span = &drive.imu[drive.start_index..end];
    let mean_dt = if span.len() > 1 { (t_last - span[0].t_s) / (span.len() - 1) as f64 } else { 0.005 };
    let seg_len = if opts.segment_s.is_finite() && mean_dt > 0.0 {
        ((opts.segment_s / mean_dt).round() as usize).max(1)
    } else {
        usize::MAX
    };

    let outage = opts.outage.as_ref();
    let scoring = opts.scoring_epochs;

    // --- forward pass: the forward trajectory, a checkpoint at each segment's start and the
    // plan of output epochs (used-step count, tags), in order
    let mut cur = Checkpoint {
        filter: drive.filter(*params),
        imu: drive.start_index,
        gnss: g0,
        used: 0,
        target: None,
        mids: std::collections::VecDeque::new(),
    };
    let mut checkpoints = Vec::new();
    let mut forward = Vec::with_capacity((end - drive.start_index) / every_n + 1);
    let mut plan: Vec<(usize, u8)> = Vec::new();
    let mut withheld: Vec<GnssFix> = Vec::new();
    while cur.imu < end {
        checkpoints.push(cur.clone());
        let stop = cur.imu.saturating_add(seg_len).min(end);
        advance(drive, &mut cur, stop, outage, &mut |f, st| {
            let mut tags = 0;
            if st.used.is_multiple_of(every_n) {
                tags |= tag::DECIMATED;
                let p = f.covariance();
                forward.push(TrajPoint { nav: f.nav_state(), std: f.std_dev(), att_ne_cov_rad2: p[(ATT, ATT + 1)] });
            }
            if scoring && st.gnss_epoch {
                tags |= tag::GNSS_EPOCH;
            }
            let reached = match (st.reached, st.reached_mid) {
                (Some(f), _) => Some((f, tag::AT_WITHHELD)),
                (None, Some(f)) => Some((f, tag::AT_WITHHELD_MID)),
                _ => None,
            };
            if let (true, Some((fix, t))) = (scoring, reached) {
                tags |= t;
                withheld.push(fix);
                if st.used > 1 {
                    match plan.last_mut() {
                        Some(last) if last.0 == st.used - 1 => last.1 |= tag::BEFORE_WITHHELD,
                        _ => plan.push((st.used - 1, tag::BEFORE_WITHHELD)),
                    }
                }
            }
            if tags != 0 {
                plan.push((st.used, tags));
            }
        })?;
    }
    let mut stats = SmoothStats {
        imu_steps: cur.filter.steps(),
        gnss_updates: cur.filter.stats.gnss.count,
        segments: checkpoints.len(),
        ..SmoothStats::default()
    };
    let forward_stats = cur.filter.stats.clone();
    let forward_final = Some(cur.filter.nav_state());
    drop(cur);

    // --- backward pass, segment by segment, newest first
    let mut lam = StateVec::zeros();
    let mut big: Rows = ZERO_ROWS;
    let mut smoothed_rev: Vec<TrajPoint> = Vec::with_capacity(forward.len());
    let mut scoring_rev: Vec<ScoringEpoch> = Vec::new();
    let mut seg_end = end;
    let mut out_idx = forward.len();
    // one trace allocation and one list of smoothed points for all segments
    let mut trace_buf: Vec<TraceEvent> = Vec::new();
    let mut points: Vec<TrajPoint> = Vec::new();
    let mut marks: Vec<Mark> = Vec::new();
    while let Some(mut cp) = checkpoints.pop() {
        cp.filter.set_trace_buffer(std::mem::take(&mut trace_buf));
        let seg_start = cp.imu;
        marks.clear();
        let mut next = plan.partition_point(|e| e.0 <= cp.used);
        advance(drive, &mut cp, seg_end, outage, &mut |f, st| {
            if plan.get(next).is_some_and(|e| e.0 == st.used) {
                let tags = plan[next].1;
                next += 1;
                marks.push(Mark { pos: f.trace_len(), tags, t_s: f.time_s(), nav: *f.nominal(), p: *f.covariance() });
            }
        })?;
        let n_events = cp.filter.trace_len();
        let buf = cp.filter.take_trace_buffer();
        let events = &buf[..n_events];
        stats.max_segment_events = stats.max_segment_events.max(n_events);
        stats.events += n_events as u64;
        seg_end = seg_start;
        drop(cp);
        // the re-run must be the forward pass again, bit for bit
        let decimated = marks.iter().filter(|m| m.tags & tag::DECIMATED != 0).count();
        let first = out_idx.checked_sub(decimated).ok_or(SmoothError::Recompute { t_s: t0 })?;
        for (m, fwd) in marks.iter().filter(|m| m.tags & tag::DECIMATED != 0).zip(&forward[first..out_idx]) {
            if m.nav.to_nav_state(m.t_s) != fwd.nav {
                return Err(SmoothError::Recompute { t_s: m.t_s });
            }
        }
        out_idx = first;

        points.clear();
        backward_segment(events, &marks, &mut lam, &mut big, &mut points)?;
        trace_buf = buf;
        // newest first, as the marks popped from the end
        for (m, point) in marks.iter().rev().zip(points.iter().copied()) {
            if m.tags & tag::DECIMATED != 0 {
                smoothed_rev.push(point);
            }
            if scoring {
                let withheld = match m.tags & (tag::AT_WITHHELD | tag::AT_WITHHELD_MID) != 0 {
                    true => Some(withheld.pop().ok_or(SmoothError::Recompute { t_s: m.t_s })?),
                    false => None,
                };
                scoring_rev.push(ScoringEpoch { tags: m.tags, point, withheld });
            }
        }
    }
    smoothed_rev.reverse();
    scoring_rev.reverse();
    Ok(Smoothed {
        forward,
        smoothed: smoothed_rev,
        stats,
        every_n,
        scoring_epochs: scoring_rev,
        forward_stats,
        forward_final,
    })
}

/// Push the drive's samples `cur.imu..stop` (and the GNSS fixes due before each, less those
/// an outage window withholds) into the filter, as `run::run_instance` does; `out` sees the
/// filter after every used step.
fn advance(
    drive: &PreparedDrive,
    cur: &mut Checkpoint,
    stop: usize,
    outage: Option<&OutagePlan>,
    out: &mut dyn FnMut(&Filter, Step),
) -> Result<(), SmoothError> {
    let f = &mut cur.filter;
    let tau = f.params.imu_time_offset_s;
    for s in &drive.imu[cur.imu..stop] {
        let t_end = s.t_s - tau;
        while cur.gnss < drive.gnss.len() && drive.gnss[cur.gnss].t_s <= t_end {
            let fix = drive.gnss[cur.gnss];
            cur.gnss += 1;
            if let Some(k) = outage.and_then(|o| o.window_index(fix.t_s - drive.t_first_s)) {
                let plan = outage.expect("a window of this plan");
                let next_same =
                    drive.gnss.get(cur.gnss).is_some_and(|n| plan.window_index(n.t_s - drive.t_first_s) == Some(k));
                if !next_same {
                    cur.target = Some(fix);
                } else {
                    cur.mids.push_back(fix);
                }
                continue; // withheld
            }
            f.push_gnss(&fix);
        }
        let gnss_seen = f.stats.gnss.count + f.stats.gnss.rejected;
        if f.push_imu(s) != ImuStatus::Used {
            if let Some(d) = f.diverged() {
                return Err(SmoothError::ForwardDiverged { reason: d.reason, t_s: d.t_s, step: d.step });
            }
            continue;
        }
        cur.used += 1;
        let reached = cur.target.filter(|t| f.time_s() >= t.t_s);
        let mut reached_mid = None;
        if reached.is_some() {
            cur.target = None;
            cur.mids.clear();
        } else if cur.mids.front().is_some_and(|m| f.time_s() >= m.t_s) {
            reached_mid = cur.mids.pop_front();
        }
        let gnss_epoch = f.stats.gnss.count + f.stats.gnss.rejected != gnss_seen;
        out(f, Step { used: cur.used, gnss_epoch, reached, reached_mid });
    }
    if let Some(d) = f.diverged() {
        return Err(SmoothError::ForwardDiverged { reason: d.reason, t_s: d.t_s, step: d.step });
    }
    cur.imu = stop;
    Ok(())
}

/// The backward recursion over one segment's events, newest first, taking λ, Λ from after its
/// end to before its start; the smoothed point of each mark (newest first) into `out`. On
/// x86-64 CPUs with AVX2 the same code runs built for AVX2 (the same operations in the same
/// order, wider registers: the same numbers).
fn backward_segment(
    events: &[TraceEvent],
    marks: &[Mark],
    lam: &mut StateVec,
    big: &mut Rows,
    out: &mut Vec<TrajPoint>,
) -> Result<(), SmoothError> {
    #[cfg(target_arch = "x86_64")]
    if egi_kernels::batch::avx2_fma() {
        // SAFETY: the CPU has AVX2 and FMA (checked just above)
        return unsafe { backward_segment_avx2(events, marks, lam, big, out) };
    }
    backward_segment_body(events, marks, lam, big, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn backward_segment_avx2(
    events: &[TraceEvent],
    marks: &[Mark],
    lam: &mut StateVec,
    big: &mut Rows,
    out: &mut Vec<TrajPoint>,
) -> Result<(), SmoothError> {
    backward_segment_body(events, marks, lam, big, out)
}

#[inline(always)]
fn backward_segment_body(
    events: &[TraceEvent],
    marks: &[Mark],
    lam: &mut StateVec,
    big: &mut Rows,
    out: &mut Vec<TrajPoint>,
) -> Result<(), SmoothError> {
    let mut scratch = Scratch { rows: [ZERO_ROWS; 2], group: Grouping::new() };
    let mut next = marks.len();
    let mut k = events.len();
    loop {
        while next > 0 && marks[next - 1].pos == k {
            out.push(smoothed_point(&marks[next - 1], lam, big)?);
            next -= 1;
        }
        if k == 0 {
            return Ok(());
        }
        k -= 1;
        match &events[k] {
            TraceEvent::Propagate { t_s, dt_s, f, .. } => {
                back_propagate(lam, big, &mut scratch, f, *dt_s);
                check_finite(lam, big, *t_s)?;
            }
            TraceEvent::Update(u) => back_update(lam, big, u),
            TraceEvent::ScaleBlock { blk, phi, .. } => back_scale_block(lam, big, *blk, *phi),
        }
    }
}

use egi_kernels::ekf::F_CAP;

/// The backward pass's working memory.
struct Scratch {
    rows: [Rows; 2],
    group: Grouping,
}

/// F's entries grouped by the row of Λ they add to (F's column), stably: entry `perm[p]` of F
/// is the `p`-th, `src[p]` its row; group `k` is `start[k]..start[k + 1]`. For F's pattern
/// `row[..n]`, `col[..n]`.
struct Grouping {
    n: usize,
    row: [u8; F_CAP],
    col: [u8; F_CAP],
    start: [usize; N_STATES + 1],
    src: [u8; F_CAP],
    perm: [u8; F_CAP],
}

impl Grouping {
    fn new() -> Self {
        // n = usize::MAX: no pattern yet
        Grouping {
            n: usize::MAX,
            row: [0; F_CAP],
            col: [0; F_CAP],
            start: [0; N_STATES + 1],
            src: [0; F_CAP],
            perm: [0; F_CAP],
        }
    }

    /// Counting sort of F's first `n` entries by column.
    fn regroup(&mut self, f: &SparseF, n: usize) {
        self.n = n;
        self.row[..n].copy_from_slice(&f.row[..n]);
        self.col[..n].copy_from_slice(&f.col[..n]);
        self.start = [0; N_STATES + 1];
        for &c in &f.col[..n] {
            self.start[(c as usize).min(N_STATES - 1) + 1] += 1;
        }
        for k in 0..N_STATES {
            self.start[k + 1] += self.start[k];
        }
        let mut fill = self.start;
        for e in 0..n {
            let k = (f.col[e] as usize).min(N_STATES - 1);
            self.src[fill[k]] = f.row[e];
            self.perm[fill[k]] = e as u8;
            fill[k] += 1;
        }
    }
}

/// λ ← Φᵀλ, Λ ← ΦᵀΛΦ with Φ = I + F·dt (F sparse): two row passes of Φᵀ (ΦᵀΛΦ = Φᵀ(ΦᵀΛ)ᵀ
/// for a symmetric Λ), then the upper triangle mirrored. F's entries are grouped by the row
/// they add to (F's column; stably, so each sum is added in F's order), and each row is summed
/// in registers and stored once (the grouping is kept while F's pattern stays the same).
#[inline(always)]
fn back_propagate(lam: &mut StateVec, big: &mut Rows, sc: &mut Scratch, f: &SparseF, dt_s: f64) {
    let n = f.len.min(F_CAP);
    let g = &mut sc.group;
    if !(g.n == n && g.row[..n] == f.row[..n] && g.col[..n] == f.col[..n]) {
        g.regroup(f, n);
    }
    let mut val = [0.0; F_CAP];
    for (v, &e) in val[..n].iter_mut().zip(&g.perm[..n]) {
        *v = f.val[e as usize] * dt_s;
    }
    let (start, src) = (&g.start, &g.src);
    let group = |k: usize| (start[k]..start[k + 1]).map(|p| (src[p] as usize, val[p]));
    let [m, a] = &mut sc.rows;
    let l0 = *lam;
    for k in 0..N_STATES {
        let mut acc = l0[k];
        for (i, v) in group(k) {
            acc += v * l0[i];
        }
        lam[k] = acc;
    }
    // m = Φᵀ Λ: row k of m = row k of Λ + Σ v · row i of Λ
    for k in 0..N_STATES {
        let mut acc = big[k];
        for (i, v) in group(k) {
            for (d, s) in acc.iter_mut().zip(&big[i]) {
                *d += v * s;
            }
        }
        m[k] = acc;
    }
    // a = mᵀ = Λ Φ; the result Φᵀ a
    for (i, row) in m.iter().enumerate() {
        for (j, x) in row[..N_STATES].iter().enumerate() {
            a[j][i] = *x;
        }
    }
    for k in 0..N_STATES {
        let mut acc = a[k];
        for (i, v) in group(k) {
            for (d, s) in acc.iter_mut().zip(&a[i]) {
                *d += v * s;
            }
        }
        big[k] = acc;
    }
    for i in 0..N_STATES {
        for j in 0..i {
            big[i][j] = big[j][i];
        }
    }
}

#[inline(always)]
/// Through an applied update, backwards (Bierman): λ⁻ = (I − KH)ᵀλ⁺ − HᵀS⁻¹ν,
/// Λ⁻ = (I − KH)ᵀΛ⁺(I − KH) + HᵀS⁻¹H, the latter as Λ − aH − (aH)ᵀ + Hᵀ(Kᵀa + S⁻¹)H with
/// a = ΛK (rank-m terms only). The reset that followed the update is the identity here.
/// λ ← Φᵀλ, Λ ← ΦᵀΛΦ over a Gauss-Markov block transition (Φ = I but φ on the block's 3
/// states: their entries of λ and their rows and columns of Λ × φ).
fn back_scale_block(lam: &mut StateVec, big: &mut Rows, blk: usize, phi: f64) {
    for i in blk..blk + 3 {
        lam[i] *= phi;
        for j in 0..N_STATES {
            big[i][j] *= phi;
            big[j][i] *= phi;
        }
    }
}

fn back_update(lam: &mut StateVec, big: &mut Rows, u: &UpdateTrace) {
    let h = &u.h;
    let k = &u.k;
    let c = u.s_inv * u.nu + k.transpose() * *lam;
    *lam -= h.transpose() * c;
    let l = Cov::from_fn(|i, j| big[i][j]);
    let a: SMatrix<f64, N_STATES, 3> = l * k;
    let b: Matrix3<f64> = k.transpose() * a + u.s_inv;
    let ah = a * h;
    let hbh = h.transpose() * b * h;
    for i in 0..N_STATES {
        for j in i..N_STATES {
            let v = l[(i, j)] - ah[(i, j)] - ah[(j, i)] + 0.5 * (hbh[(i, j)] + hbh[(j, i)]);
            big[i][j] = v;
            big[j][i] = v;
        }
    }
}

#[inline(always)]
fn check_finite(lam: &StateVec, big: &Rows, t_s: f64) -> Result<(), SmoothError> {
    for i in 0..N_STATES {
        if !lam[i].is_finite() || !big[i][i].is_finite() {
            return Err(SmoothError::Backward {
                t_s,
                what: format!("non-finite adjoint of state {} (λ {:e}, Λ {:e})", STATE_NAMES[i], lam[i], big[i][i]),
                reason: DivergenceReason::NonFinite,
            });
        }
    }
    Ok(())
}

/// The smoothed state at an output epoch: δx̂ˢ = −P⁺λ⁺ about the forward nominal there,
/// Pˢ = P⁺ − P⁺Λ⁺P⁺ (its diagonal), fed into the nominal as the forward filter's feedback does.
#[inline(always)]
fn smoothed_point(m: &Mark, lam: &StateVec, big: &Rows) -> Result<TrajPoint, SmoothError> {
    let p = &m.p;
    let dx: StateVec = -(p * lam);
    // P is symmetric: its column i (contiguous, column-major) is its row i
    let ps = p.as_slice();
    let prow = |i: usize| &ps[i * N_STATES..(i + 1) * N_STATES];
    // q = P Λ by rows (row i = Σ_j P_ij · row j of Λ); (P Λ P)_ij = row i of P · row j of q
    let mut q: Rows = ZERO_ROWS;
    for (i, qi) in q.iter_mut().enumerate() {
        for (j, &pij) in prow(i).iter().enumerate() {
            for (d, s) in qi.iter_mut().zip(&big[j]) {
                *d += pij * s;
            }
        }
    }
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut std = [0.0; N_STATES];
    let att_ne_cov_rad2 = p[(ATT, ATT + 1)] - dot(prow(ATT), &q[ATT + 1][..N_STATES]);
    for i in 0..N_STATES {
        let pii = p[(i, i)];
        let red = dot(prow(i), &q[i][..N_STATES]);
        let v = pii - red;
        // rounding may leave a variance a hair below zero where smoothing removes nearly all of
        // it; more than that is a covariance that is not positive definite
        if !v.is_finite() || v < -1e-9 * pii.abs() - 1e-300 {
            return Err(SmoothError::Backward {
                t_s: m.t_s,
                what: format!(
                    "smoothed variance of {} is {v:e} (forward {pii:e}): not positive definite",
                    STATE_NAMES[i]
                ),
                reason: if v.is_finite() { DivergenceReason::NegativeVariance } else { DivergenceReason::NonFinite },
            });
        }
        std[i] = v.max(0.0).sqrt();
    }
    if !dx.iter().all(|x| x.is_finite()) {
        return Err(SmoothError::Backward {
            t_s: m.t_s,
            what: "non-finite smoothed correction".into(),
            reason: DivergenceReason::NonFinite,
        });
    }
    Ok(TrajPoint { nav: corrected(&m.nav, &dx).to_nav_state(m.t_s), std, att_ne_cov_rad2 })
}

/// The nominal state with an estimated error δx (= estimated − true) removed, as
/// `Filter`'s feedback does.
pub fn corrected(nav: &NavNominal, dx: &StateVec) -> NavNominal {
    let dr: Vector3<f64> = dx.fixed_rows::<3>(POS).into_owned();
    let (lat, lon, h) = earth::geodetic_plus_ned(nav.lat_rad, nav.lon_rad, nav.h_m, &(-dr));
    let phi: Vector3<f64> = dx.fixed_rows::<3>(ATT).into_owned();
    NavNominal {
        lat_rad: lat,
        lon_rad: lon,
        h_m: h,
        vel_ned_m_s: nav.vel_ned_m_s - dx.fixed_rows::<3>(VEL),
        ned_from_body: quat_from_rotvec(&phi) * nav.ned_from_body,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::{evaluate, EvalReport};
    use egi_datasets::presets::TimingModel;
    use egi_datasets::sim::{simulate, Scenario, SimSpec};
    use egi_drive_io::init::InitSpec;
    use egi_drive_io::load::{scenario_drive, spec_sheet_params, LoadedDrive};
    use egi_kernels::align::FineAlignConfig;
    use egi_kernels::rot::dcm_from_euler;
    use egi_kernels::InitialState;

    struct Case {
        prepared: PreparedDrive,
        params: FilterParams,
    }

    /// A simulated drive with the filter configured from what the simulator knows: its IMU's
    /// noise, the IMU delay (τ) and the mounting. The scenario's own IMU (IMU1000) has an axis
    /// misalignment, and its time stamps jitter, drift while PPS is lost and lose samples:
    /// errors the filter has no model of.
    fn case(scenario: &str, seed: u64) -> Case {
        from_drive(scenario_drive(scenario, Some(seed)).unwrap(), |_| {})
    }

    /// The drive of `scenario` with an IMU and time stamps the filter's model describes
    /// exactly: the `leador-a15` preset (white noise, Gauss-Markov biases and scale factors;
    /// no axis misalignment, no quantisation) and ideal stamps with the scenario's constant
    /// delay (a filter parameter, τ). `adjust` changes the configuration before the alignment.
    fn model_exact_case(scenario: &str, seed: u64, adjust: impl FnOnce(&mut FilterParams)) -> Case {
        let sc = Scenario::load(scenario).unwrap();
        let mut spec = SimSpec::preset(scenario);
        spec.seed = Some(seed);
        spec.imu_preset = Some("leador-a15".into());
        spec.timing = Some(TimingModel { imu_delay_s: sc.imu_delay_ms * 1e-3, ..TimingModel::ideal() });
        // the filter's model is the truth's: no vehicle vibration (which the filter does not model)
        spec.vibration = Some("none".into());
        let drive = simulate(&spec).unwrap();
        let ld = LoadedDrive {
            name: format!("{scenario} (leador-a15, ideal stamps)"),
            file: None,
            sha256: None,
            base: spec_sheet_params("leador-a15", drive.meta.lever_arm_body_m.unwrap()),
            init: InitSpec::Auto(FineAlignConfig::default()),
            notes: vec![],
            drive,
        };
        from_drive(ld, adjust)
    }

    fn from_drive(ld: LoadedDrive, adjust: impl FnOnce(&mut FilterParams)) -> Case {
        let meta = &ld.drive.meta;
        let mut params = ld.base;
        params.imu_noise = meta.true_imu_noise.unwrap();
        params.imu_time_offset_s = meta.true_imu_delay_s.unwrap();
        params.vehicle_from_body_rpy_rad = meta.true_vehicle_from_body_rpy_rad.unwrap();
        adjust(&mut params);
        let prepared = PreparedDrive::new(&ld.drive, &params, &ld.init).unwrap();
        Case { prepared, params }
    }

    /// Share of the samples whose error lies inside ±3σ, per error state: position N, E, D,
    /// velocity N, E, D, attitude φ N, E, D (φ from C_est = (I − φ×)·C_true).
    fn coverage(c: &Case, points: &[TrajPoint]) -> [f64; 9] {
        let mut cur = TruthCursor::new(&c.prepared.truth, 1.0);
        let (mut n, mut inside) = (0usize, [0usize; 9]);
        for p in points {
            let Some(t) = cur.at(p.nav.t_s) else { continue };
            let dp = earth::ned_offset_m(t.lat_rad, t.lon_rad, t.h_m, p.nav.lat_rad, p.nav.lon_rad, p.nav.h_m);
            let dv = Vector3::from(p.nav.vel_ned_m_s) - Vector3::from(t.vel_ned_m_s);
            let m = dcm_from_euler(&t.rpy_rad) * dcm_from_euler(&p.nav.rpy_rad).transpose(); // I + φ×
            let phi = 0.5 * Vector3::new(m[(2, 1)] - m[(1, 2)], m[(0, 2)] - m[(2, 0)], m[(1, 0)] - m[(0, 1)]);
            let err = [dp[0], dp[1], dp[2], dv[0], dv[1], dv[2], phi[0], phi[1], phi[2]];
            n += 1;
            for a in 0..9 {
                if err[a].abs() <= 3.0 * p.std[POS + a] {
                    inside[a] += 1;
                }
            }
        }
        inside.map(|i| i as f64 / n as f64)
    }

    fn run(c: &Case, every_n: usize) -> (Smoothed, EvalReport, EvalReport) {
        let s = smooth(&c.prepared, &c.params, &SmoothOptions { every_n, ..SmoothOptions::default() }).unwrap();
        let rf = evaluate(&s.forward_navs(), &c.prepared.truth).unwrap();
        let rs = evaluate(&s.smoothed_navs(), &c.prepared.truth).unwrap();
        (s, rf, rs)
    }

    /// Smoothing lowers the RMSE of position, velocity and each attitude angle on every
    /// scenario (10 Hz samples), and on the tunnel the largest horizontal error to under 0.3 ×
    /// the forward filter's (which it reaches at the tunnel's exit). Each scenario twice: with
    /// an IMU and stamps the filter's model describes exactly (every RMSE strictly lower), and
    /// as simulated, with the IMU1000: there roll and pitch sit at the floor of its axis
    /// misalignment (10 µrad, not a filter state, the same for both passes; tunnel roll
    /// 0.000495° forward, 0.000495° smoothed), so they are held to within 2 % of the forward
    /// RMSE while everything else must be strictly lower.
    #[test]
    fn smoothed_errors_below_forward_on_every_scenario() {
        smoothed_errors_below_forward(false);
    }

    /// The same with the IMU and stamps of `model_exact_case`: every RMSE strictly lower.
    #[test]
    fn smoothed_errors_below_forward_on_every_model_exact_scenario() {
        smoothed_errors_below_forward(true);
    }

    fn smoothed_errors_below_forward(exact: bool) {
        for sc in ["tunnel", "urban", "open-sky", "default"] {
            let c = if exact { model_exact_case(sc, 1, |_| {}) } else { case(sc, 1) };
            let kind = if exact { "model-exact" } else { "as simulated" };
            let (s, rf, rs) = run(&c, 20);
            assert_eq!(s.forward.len(), s.smoothed.len());
            let pairs = [
                ("2D position", rf.position_2d_m.rmse, rs.position_2d_m.rmse, false),
                ("3D position", rf.position_3d_m.rmse, rs.position_3d_m.rmse, false),
                ("3D velocity", rf.velocity_3d_m_s.rmse, rs.velocity_3d_m_s.rmse, false),
                ("roll", rf.roll_deg.rmse, rs.roll_deg.rmse, !exact),
                ("pitch", rf.pitch_deg.rmse, rs.pitch_deg.rmse, !exact),
                ("heading", rf.heading_deg.rmse, rs.heading_deg.rmse, false),
            ];
            for (what, f, sm, at_floor) in pairs {
                eprintln!("{sc} ({kind}): {what} RMSE forward {f:.6}, smoothed {sm:.6}");
                if at_floor {
                    assert!(sm <= 1.02 * f, "{sc} ({kind}): smoothed {what} RMSE {sm} above the forward {f}");
                } else {
                    assert!(sm < f, "{sc} ({kind}): smoothed {what} RMSE {sm} not below the forward {f}");
                }
            }
            if sc == "tunnel" {
                let (f, sm) = (rf.position_2d_m.max, rs.position_2d_m.max);
                eprintln!("tunnel ({kind}): max 2D error forward {f:.3} m, smoothed {sm:.3} m");
                assert!(sm <= 0.3 * f, "tunnel ({kind}): smoothed max 2D error {sm} m against the forward {f} m");
            }
        }
    }

    /// The smoothed σ covers the smoothed error: at least 99 % of the 10 Hz samples inside
    /// ±3σ, for each of position, velocity and attitude on each axis, on drives where the
    /// filter's model is the truth's (IMU and stamps as in `model_exact_case`, NHC on, which
    /// the simulated vehicle obeys exactly). ZUPT and ZIHR are off: the static detector (σ of
    /// |f| over 1 s, GNSS speed below 0.1 m/s between 1 Hz fixes) keeps declaring the vehicle
    /// static for 1-2 s after a smooth start, and those ZUPTs at up to 0.3-0.7 m/s with σ
    /// 5 mm/s are wrong measurements no smoother can make consistent (docs/smoother.md,
    /// "Consistency").
    #[test]
    fn smoothed_sigma_covers_the_smoothed_error() {
        for (sc, seed) in [("tunnel", 1), ("tunnel", 2), ("open-sky", 1), ("open-sky", 2)] {
            let c = model_exact_case(sc, seed, |p| {
                p.updates.zupt_enabled = false;
                p.updates.zihr_enabled = false;
            });
            let (s, _, _) = run(&c, 20);
            let cov = coverage(&c, &s.smoothed);
            let fwd = coverage(&c, &s.forward);
            let pct = |v: [f64; 9]| v.map(|x| format!("{:.1}", 100.0 * x)).join(" ");
            eprintln!(
                "{sc}/{seed}: inside ±3σ (pos NED, vel NED, att NED) smoothed {}, forward {}",
                pct(cov),
                pct(fwd)
            );
            for a in 0..9 {
                assert!(
                    cov[a] >= 0.99,
                    "{sc}/{seed}: {:.2} % of the smoothed {} errors inside ±3σ",
                    100.0 * cov[a],
                    STATE_NAMES[POS + a]
                );
            }
        }
    }

    /// The backward pass is the fixed-interval smoother of the linearised system: on a short
    /// drive (5 s in motion at a 20 Hz IMU, 1 Hz GNSS fixes that split IMU steps, NHC, the
    /// filter's noise the simulator's) the smoothed positions equal, within 1e-6 m, those of a
    /// brute-force batch solution over all stacked error states at once: the prior of every
    /// node (P₀ propagated with Φ and the trapezoidal Qd, the known shifts of the closed-loop
    /// feedback Kν in its mean), every applied update's row z = Hδx + v stacked into one
    /// system, solved with one dense inverse of the stacked innovation covariance (the batch
    /// weighted least squares in covariance form); the smoothed σ equal its posterior σ.
    #[test]
    fn backward_pass_reproduces_batch_least_squares() {
        backward_pass_against_batch_least_squares(false);
    }

    /// The same with the fixes' Gauss-Markov error modelled: its block transitions at the fixes
    /// are nodes of the batch solution too (Φ = φ on the block, Qd = σ²(1 − φ²)).
    #[test]
    fn backward_pass_reproduces_batch_least_squares_with_the_fixes_error_modelled() {
        backward_pass_against_batch_least_squares(true);
    }

    fn backward_pass_against_batch_least_squares(multipath: bool) {
        use nalgebra::{DMatrix, DVector};
        let mut spec = SimSpec::preset("open-sky");
        spec.seed = Some(5);
        spec.imu_preset = Some("leador-a15".into());
        spec.imu_rate_hz = Some(20.0);
        spec.duration_override_s = Some(160.0);
        spec.reference_imu = Some(String::new());
        // ideal stamps, but an IMU clock 0.1 % slow, so that the 1 Hz fixes fall inside its steps
        spec.timing = Some(TimingModel { imu_delay_s: 0.0073, imu_clock_ppm: 1000.0, ..TimingModel::ideal() });
        let drive = simulate(&spec).unwrap();
        let meta = &drive.meta;
        let mut params = spec_sheet_params("leador-a15", meta.lever_arm_body_m.unwrap());
        params.imu_noise = meta.true_imu_noise.unwrap();
        params.imu_time_offset_s = meta.true_imu_delay_s.unwrap();
        // no static detection: started in motion, without a GNSS speed yet, a smooth straight
        // acceleration reads as static to it
        params.updates.zupt_enabled = false;
        params.updates.zihr_enabled = false;
        if multipath {
            params.updates.gnss_multipath_std_scale = 2.0;
            params.updates.gnss_multipath_tau_s = 20.0;
        }
        // start in motion (the static start ends at 120 s), from the truth with these σ
        let t0 = drive.truth[0].t_s + 130.0;
        // (ideal stamps: the filter's time, stamp − τ, is the true time)
        let truth0 = drive.truth[drive.truth.partition_point(|s| s.t_s < t0)];
        let init = InitialState::new(truth0, [0.05, 0.05, 0.08], [0.02, 0.02, 0.03], [2e-4, 2e-4, 1e-3]);
        let prepared = PreparedDrive::new(&drive, &params, &InitSpec::Explicit(init)).unwrap();
        let opts = SmoothOptions { every_n: 1, segment_s: f64::INFINITY, max_steps: Some(100), ..Default::default() };
        let sm = smooth(&prepared, &params, &opts).unwrap();

        // the forward pass once more, with its trace and the output epochs
        let g0 = prepared.gnss.partition_point(|f| f.t_s <= prepared.init.nav.t_s);
        let mut cp = Checkpoint {
            filter: prepared.filter(params),
            imu: prepared.start_index,
            gnss: g0,
            used: 0,
            target: None,
            mids: Default::default(),
        };
        cp.filter.set_trace(true);
        let end = prepared.start_index + 101;
        let mut marks = Vec::new();
        advance(&prepared, &mut cp, end, None, &mut |f, _| {
            marks.push(Mark {
                pos: f.trace_len(),
                tags: tag::DECIMATED,
                t_s: f.time_s(),
                nav: *f.nominal(),
                p: *f.covariance(),
            });
        })
        .unwrap();
        let events = cp.filter.take_trace();
        assert_eq!(marks.len(), sm.smoothed.len());

        // nodes: the start and the state after each propagation; updates act on the current node
        const N: usize = N_STATES;
        struct Row {
            node: usize,
            h: SMatrix<f64, 1, N>,
            z: f64,
            r: f64,
        }
        let mut phis: Vec<Cov> = Vec::new();
        let mut qds: Vec<Cov> = Vec::new();
        let mut rows: Vec<Row> = Vec::new();
        // shift of the error coordinates by the feedback since the node began, at each event
        let mut shift = StateVec::zeros();
        let mut shift_at_event = Vec::with_capacity(events.len() + 1);
        let mut node_at_event = Vec::with_capacity(events.len() + 1);
        let mut node_shift: Vec<StateVec> = Vec::new(); // total shift of each finished node
        for ev in &events {
            shift_at_event.push(shift);
            node_at_event.push(phis.len());
            match ev {
                TraceEvent::Propagate { dt_s, f, q, .. } => {
                    let phi = Cov::identity() + f.to_dense() * *dt_s;
                    let half = q.to_dense() * (0.5 * dt_s);
                    qds.push(phi * half * phi.transpose() + half);
                    phis.push(phi);
                    node_shift.push(shift);
                    shift = StateVec::zeros();
                }
                TraceEvent::Update(u) => {
                    // z̃ = ν + H·(shift so far) = H e_node + v, with e_node the node's error
                    // before any of its updates
                    for i in 0..u.m {
                        let h = u.h.fixed_rows::<1>(i).into_owned();
                        rows.push(Row { node: phis.len(), h, z: u.nu[i] + (h * shift)[0], r: u.r[i] });
                    }
                    shift += u.k.columns(0, u.m) * u.nu.rows(0, u.m);
                }
                TraceEvent::ScaleBlock { blk, phi, var_add, .. } => {
                    let (mut ph, mut qd) = (Cov::identity(), Cov::zeros());
                    for i in 0..3 {
                        ph[(blk + i, blk + i)] = *phi;
                        qd[(blk + i, blk + i)] = var_add[i];
                    }
                    qds.push(qd);
                    phis.push(ph);
                    node_shift.push(shift);
                    shift = StateVec::zeros();
                }
            }
        }
        let carried = events.iter().filter(|e| matches!(e, TraceEvent::ScaleBlock { phi, .. } if *phi > 0.9)).count();
        assert_eq!(carried > 0, multipath, "{carried} Gauss-Markov transitions carried the block from a fix");
        shift_at_event.push(shift);
        node_at_event.push(phis.len());
        let nodes = phis.len() + 1;
        let splits = events.iter().filter(|e| matches!(e, TraceEvent::Propagate { dt_s, .. } if *dt_s < 0.045)).count();
        assert!(
            splits >= 8 && rows.len() >= 4 * 3 + 4 * 2,
            "{nodes} nodes ({splits} split steps), {} rows",
            rows.len()
        );

        // prior mean and covariance of the stacked node errors
        let dim = nodes * N;
        let mut mu = DVector::<f64>::zeros(dim);
        let mut sig = DMatrix::<f64>::zeros(dim, dim);
        sig.fixed_view_mut::<N, N>(0, 0).copy_from(Filter::new(params, &prepared.init).covariance());
        for i in 0..nodes - 1 {
            let phi = &phis[i];
            let m_i: StateVec = mu.fixed_rows::<N>(i * N).into_owned() - node_shift[i];
            mu.fixed_rows_mut::<N>((i + 1) * N).copy_from(&(phi * m_i));
            for j in 0..=i {
                let c: Cov = phi * sig.fixed_view::<N, N>(i * N, j * N);
                sig.fixed_view_mut::<N, N>((i + 1) * N, j * N).copy_from(&c);
                sig.fixed_view_mut::<N, N>(j * N, (i + 1) * N).copy_from(&c.transpose());
            }
            let pii: Cov = sig.fixed_view::<N, N>(i * N, i * N).into_owned();
            let pn = phi * pii * phi.transpose() + qds[i];
            sig.fixed_view_mut::<N, N>((i + 1) * N, (i + 1) * N).copy_from(&(0.5 * (pn + pn.transpose())));
        }
        // stacked measurements and the batch solution
        let m = rows.len();
        let mut hs = DMatrix::<f64>::zeros(m, dim);
        let mut z = DVector::<f64>::zeros(m);
        let mut r = DMatrix::<f64>::zeros(m, m);
        for (k, row) in rows.iter().enumerate() {
            hs.view_mut((k, row.node * N), (1, N)).copy_from(&row.h);
            z[k] = row.z;
            r[(k, k)] = row.r;
        }
        let sh = &sig * hs.transpose();
        let s_mat = &hs * &sh + r;
        let s_inv = s_mat.clone().try_inverse().unwrap();
        let x_hat = &mu + &sh * (&s_inv * (&z - &hs * &mu));

        let (mut worst_m, mut worst_sigma) = (0.0f64, 0.0f64);
        for (mk, out) in marks.iter().zip(&sm.smoothed) {
            let node = node_at_event[mk.pos];
            let e: StateVec = x_hat.fixed_rows::<N>(node * N).into_owned() - shift_at_event[mk.pos];
            let batch = corrected(&mk.nav, &e);
            let d = earth::ned_offset_m(
                out.nav.lat_rad,
                out.nav.lon_rad,
                out.nav.h_m,
                batch.lat_rad,
                batch.lon_rad,
                batch.h_m,
            );
            worst_m = worst_m.max(d.norm());
            let b = sh.fixed_rows::<N>(node * N).into_owned();
            let post = sig.fixed_view::<N, N>(node * N, node * N) - &b * &s_inv * b.transpose();
            for i in 0..N {
                let sb = post[(i, i)].max(0.0).sqrt();
                worst_sigma = worst_sigma.max((sb - out.std[i]).abs() / sb.max(1e-300));
            }
        }
        eprintln!(
            "{nodes} nodes ({splits} split steps), {m} measurement rows: smoothed vs batch position {worst_m:.2e} m, σ {worst_sigma:.2e} relative"
        );
        assert!(worst_m < 1e-6, "smoothed positions differ from the batch solution by {worst_m} m");
        assert!(worst_sigma < 1e-6, "smoothed σ differ from the batch posterior σ by {worst_sigma} (relative)");
        let mp_std_m = sm.smoothed.last().unwrap().std[egi_kernels::state::MP];
        assert_eq!(mp_std_m > 1e-3, multipath, "σ of the fixes' error state {mp_std_m} m");
        // and smoothing did something: the batch moved the forward positions by more than that
        let moved = marks
            .iter()
            .zip(&sm.forward)
            .zip(&sm.smoothed)
            .map(|((_, f), s)| {
                earth::ned_offset_m(f.nav.lat_rad, f.nav.lon_rad, f.nav.h_m, s.nav.lat_rad, s.nav.lon_rad, s.nav.h_m)
                    .norm()
            })
            .fold(0.0f64, f64::max);
        eprintln!("smoothing moved the positions by up to {moved:.4} m");
        assert!(moved > 1e-3, "smoothing moved the positions by at most {moved} m");
    }

    /// Re-running the forward filter from checkpoints gives the same smoothed trajectory, bit
    /// for bit, as keeping the whole drive's trace (one segment), at any segment length.
    #[test]
    fn checkpoint_recomputation_is_bit_identical() {
        let c = case("default", 3);
        let opts = |segment_s| SmoothOptions { every_n: 7, segment_s, max_steps: Some(30_000), ..Default::default() };
        let whole = smooth(&c.prepared, &c.params, &opts(f64::INFINITY)).unwrap();
        assert_eq!(whole.stats.segments, 1);
        for seg in [0.37, 5.0, 20.0] {
            let s = smooth(&c.prepared, &c.params, &opts(seg)).unwrap();
            assert!(s.stats.segments > 1);
            assert!(s.stats.max_segment_events < whole.stats.max_segment_events);
            assert_eq!(s.stats.events, whole.stats.events);
            assert_eq!(s.forward, whole.forward, "segment {seg} s");
            assert_eq!(s.smoothed, whole.smoothed, "segment {seg} s");
        }
        // and the forward trajectory is run_with_trajectory's
        let ro = crate::run::RunOptions { max_steps: Some(30_000), ..Default::default() };
        let (_, navs) = crate::run::run_with_trajectory(&c.prepared, &c.params, &ro, 7);
        assert_eq!(whole.forward_navs(), navs);
    }

    #[test]
    fn errors_name_the_reason_and_time() {
        let c = case("default", 4);
        let opts = SmoothOptions { max_steps: Some(20_000), ..SmoothOptions::default() };
        // no GNSS
        let mut d = c.prepared.clone();
        d.gnss.clear();
        assert!(matches!(smooth(&d, &c.params, &opts), Err(SmoothError::NoGnss { .. })));
        // a forward pass that diverges: every fix gated out is a gate storm after 30 s
        let mut p = c.params;
        p.updates.gnss_gate_chi2 = 1e-12;
        p.updates.gnss_gate_inflate = false;
        match smooth(&c.prepared, &p, &opts) {
            Err(e @ SmoothError::ForwardDiverged { reason: DivergenceReason::GateStorm, t_s, .. }) => {
                assert!(t_s > c.prepared.init.nav.t_s + 25.0, "{e}");
                assert!(e.to_string().contains("t = "), "{e}");
            }
            r => panic!("expected a gate storm, got {:?}", r.map(|s| s.stats)),
        }
        // a non-finite adjoint in the backward pass
        let m = Mark {
            pos: 0,
            tags: tag::DECIMATED,
            t_s: 12.5,
            nav: NavNominal::from_nav_state(&c.prepared.init.nav),
            p: Cov::identity(),
        };
        let mut big = ZERO_ROWS;
        big[3][3] = f64::NAN;
        let e = smoothed_point(&m, &StateVec::zeros(), &big).unwrap_err();
        assert!(matches!(e, SmoothError::Backward { t_s, .. } if t_s == 12.5), "{e}");
        // a smoothed covariance that is not positive definite (Λ > P⁻¹)
        big[3][3] = 2.0;
        let e = smoothed_point(&m, &StateVec::zeros(), &big).unwrap_err();
        assert!(e.to_string().contains("not positive definite") && e.to_string().contains("dv_n"), "{e}");
    }
}
