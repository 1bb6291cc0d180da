//! Running one filter instance over a drive: the batch loop over the streaming filter, with
//! metrics against truth, artificial outages, and an optional per-step sink for outputs.

use egi_datasets::Drive;
use egi_kernels::align::{self, FineAlignConfig};
use egi_kernels::earth::{self, ned_offset_m};
use egi_kernels::filter::Filter;
use egi_kernels::metrics::{BlockRun, CandidateMetrics, TruthBlocks};
use egi_kernels::outage::OutagePlan;
use egi_kernels::rot::wrap_pi;
use egi_kernels::{FilterParams, GnssFix, ImuIncrementSpan, ImuSample, InitialState, NavState};
use nalgebra::Vector3;

use crate::cursor::{RunCursor, Step};

pub use egi_drive_io::init::InitSpec;

/// A scored outage window begins at least this long after the filter's start: a window in its
/// first seconds of GNSS-aided navigation measures how the initial state (a GNSS-course
/// heading, a fresh alignment) converges, not how the INS drifts, and one such window
/// outweighs the rest of a score (a MEMS car's 15 s window 1 s after its course alignment:
/// tens of metres, BENCHMARKS.md).
pub const OUTAGE_SETTLE_S: f64 = 30.0;

/// `InitSpec::Choose` gyrocompasses only when the gyro bias alone leaves a heading σ below this.
pub const GYROCOMPASS_MAX_HEADING_STD_RAD: f64 = 1.0 * egi_kernels::params::DEG;

#[derive(Debug, thiserror::Error)]
pub enum PrepareError {
    #[error("the drive has no IMU samples")]
    NoImu,
    #[error("the drive has no GNSS fix to take the initial position from")]
    NoGnss,
    /// The cause is in the message, not chained as a source, so that a report of the whole
    /// chain (`{:#}`) says it once.
    #[error("alignment failed: {0}")]
    Align(align::AlignError),
    #[error("initial time {t0_s:.3} s is outside the IMU data ({first_s:.3}..{last_s:.3} s)")]
    StartOutsideData { t0_s: f64, first_s: f64, last_s: f64 },
}

#[cfg(test)]
impl PrepareError {
    /// The error of an in-motion alignment on `drive` (tests).
    fn new_for_test(drive: &Drive, base: &FilterParams) -> Self {
        PreparedDrive::new(drive, base, &InitSpec::InMotion { min_speed_m_s: 1.0 }).unwrap_err()
    }
}

impl From<align::AlignError> for PrepareError {
    fn from(e: align::AlignError) -> Self {
        PrepareError::Align(e)
    }
}

/// A drive ready to run: the initial state of its base config and the index of the first IMU
/// sample to push. Where that state came from a static alignment, each filter over the drive
/// aligns again with its own IMU noise and lever arm over the same span
/// ([`PreparedDrive::init_for`]), as the real-time filter aligns with the config it is given;
/// the span (where the static start ends), the thresholds and τ = 0 stay the drive's.
#[derive(Clone, Debug)]
pub struct PreparedDrive {
    pub imu: Vec<ImuSample>,
    pub gnss: Vec<GnssFix>,
    pub truth: Vec<NavState>,
    pub init: InitialState,
    pub start_index: usize,
    /// Time of the first IMU sample: artificial outage windows are relative to it.
    pub t_first_s: f64,
    /// How the initial state was found, for the user.
    pub init_note: String,
    /// What one IMU increment covers (`DriveMeta::imu_increment_span`): every filter over
    /// this drive is told ([`PreparedDrive::filter`]), so that it fills in dropped samples
    /// where the source's increments are one sample interval each.
    pub imu_increment_span: ImuIncrementSpan,
    /// The static alignment behind `init`, to align again with a candidate's noise; None for
    /// an explicit, in-motion or GNSS-course initial state (which no noise parameter enters).
    pub realign: Option<Realign>,
}

/// A static alignment's inputs, kept to align again over the same span with other noise.
#[derive(Clone, Debug)]
pub struct Realign {
    /// The alignment used `imu[..imu_len]` of the drive.
    imu_len: usize,
    fix: GnssFix,
    /// The base config the drive aligned with (its static thresholds as the alignment used them).
    base: FilterParams,
    cfg: FineAlignConfig,
    span: align::AlignSpan,
    /// States already aligned, by the IMU noise and lever arm they were aligned with: the
    /// tuner runs a candidate once per outage phase, τ step and sensitivity probe that keep
    /// its noise, and a wgpu backend aligns every instance on the host. Shared by the clones
    /// of the drive; emptied when it reaches [`REALIGN_CACHE_MAX`] states.
    cache: std::sync::Arc<std::sync::Mutex<std::collections::HashMap<String, InitialState>>>,
}

/// The most aligned states a drive keeps (about 0.5 kB each).
const REALIGN_CACHE_MAX: usize = 1 << 14;

impl PreparedDrive {
    /// A filter over this drive: `params`, started at the drive's initial state for them
    /// ([`PreparedDrive::init_for`]), told what the drive's increments cover.
    pub fn filter(&self, params: FilterParams) -> Filter {
        let mut f = Filter::new(params, &self.init_for(&params));
        f.set_increment_span(self.imu_increment_span);
        f
    }

    /// The initial state of a filter with `params` on this drive. After a static alignment,
    /// the fine alignment again with `params`' IMU noise (and the lever arm from the IMU to the
    /// fix with theirs) over the span the base alignment found, so that every candidate starts
    /// at the same instant; the base's own state where the IMU noise and lever arm are the
    /// base's, or where no static alignment made it.
    pub fn init_for(&self, params: &FilterParams) -> InitialState {
        let Some(r) = &self.realign else { return self.init };
        if params.imu_noise == r.base.imu_noise && params.lever_arm_body_m == r.base.lever_arm_body_m {
            return self.init;
        }
        // the key: every field of both, exactly ({:?} of an f64 reads back to the same bits)
        let key = format!("{:?}|{:?}", params.imu_noise, params.lever_arm_body_m);
        if let Some(init) = r.cache.lock().ok().and_then(|c| c.get(&key).copied()) {
            return init;
        }
        let mut p = r.base;
        p.imu_noise = params.imu_noise;
        p.lever_arm_body_m = params.lever_arm_body_m;
        let a = align::static_alignment_over(
            &self.imu[..r.imu_len],
            r.fix.lat_rad,
            r.fix.lon_rad,
            r.fix.h_m,
            &p,
            &r.cfg,
            &r.span,
        );
        let init = initial_from_alignment(a.initial, &r.fix, &p.lever_arm_body_m);
        if let Ok(mut c) = r.cache.lock() {
            if c.len() >= REALIGN_CACHE_MAX {
                c.clear();
            }
            c.insert(key, init);
        }
        init
    }

    /// `n` equal time blocks over the span in which a run compares with truth (from the
    /// later of the filter's start and the first truth sample to the earlier of the last IMU
    /// sample and the last truth sample); None for n < 2 or no such span.
    pub fn truth_blocks(&self, n: u32) -> Option<TruthBlocks> {
        let (first, last) = (self.truth.first()?, self.truth.last()?);
        let start = first.t_s.max(self.init.nav.t_s);
        let end = last.t_s.min(self.imu.last().map_or(f64::NEG_INFINITY, |s| s.t_s));
        TruthBlocks::over(start, end, n)
    }

    /// `plan` as a run over this drive scores it (the tuner's batches, `egi run --outage-*`):
    /// without the windows that begin less than [`OUTAGE_SETTLE_S`] after the filter's start.
    pub fn scored_outage_plan(&self, plan: &OutagePlan) -> OutagePlan {
        plan.from_time(self.outage_settled_s())
    }

    /// The drive-relative time (from the first IMU sample) from which outage windows are
    /// scored: [`OUTAGE_SETTLE_S`] after the filter's start.
    pub fn outage_settled_s(&self) -> f64 {
        self.init.nav.t_s - self.t_first_s + OUTAGE_SETTLE_S
    }

    /// Samples that the filter will process (for filter-steps/s figures).
    pub fn steps(&self) -> usize {
        self.imu.len() - self.start_index
    }

    pub fn new(drive: &Drive, base: &FilterParams, spec: &InitSpec) -> Result<Self, PrepareError> {
        let imu = &drive.imu;
        if imu.is_empty() {
            return Err(PrepareError::NoImu);
        }
        let mut realign = None;
        let (init, start_index, note) = match spec {
            InitSpec::Explicit(s) => {
                let t0 = s.nav.t_s;
                let (first, last) = (imu[0].t_s, imu[imu.len() - 1].t_s);
                if t0 < first - 1.0 || t0 >= last {
                    return Err(PrepareError::StartOutsideData { t0_s: t0, first_s: first, last_s: last });
                }
                // the sample before t0 defines the first interval
                let i = imu.partition_point(|x| x.t_s <= t0).saturating_sub(1);
                (*s, i, format!("explicit initial state at {t0:.3} s"))
            }
            InitSpec::StaticAlignment(cfg) => static_init(drive, base, cfg, &mut realign)?,
            InitSpec::InMotion { min_speed_m_s } => in_motion_init(drive, base, *min_speed_m_s)?,
            InitSpec::Auto(cfg) => match static_init(drive, base, cfg, &mut realign) {
                Ok(x) => x,
                Err(PrepareError::Align(_)) => in_motion_init(drive, base, 5.0)?,
                Err(e) => return Err(e),
            },
            InitSpec::Choose { fine, course, allow_gyrocompass } => {
                choose_init(drive, base, fine, course, *allow_gyrocompass, &mut realign)?
            }
        };
        Ok(PreparedDrive {
            imu: drive.imu.clone(),
            gnss: drive.gnss.clone(),
            truth: drive.truth.clone(),
            init,
            start_index,
            t_first_s: imu[0].t_s,
            init_note: note,
            imu_increment_span: drive.meta.imu_increment_span,
            realign,
        })
    }
}

/// The aligned state of the IMU with the fix's position: the fix is of the antenna, so the
/// position moves by the lever arm with the aligned attitude, and its σ is at least the fix's.
fn initial_from_alignment(mut init: InitialState, fix: &GnssFix, lever_arm_body_m: &[f64; 3]) -> InitialState {
    let c = egi_kernels::rot::dcm_from_euler(&init.nav.rpy_rad);
    let l_n = c * Vector3::from(*lever_arm_body_m);
    let (lat, lon, h) = earth::geodetic_plus_ned(init.nav.lat_rad, init.nav.lon_rad, init.nav.h_m, &(-l_n));
    init.nav.lat_rad = lat;
    init.nav.lon_rad = lon;
    init.nav.h_m = h;
    for i in 0..3 {
        init.pos_std_ned_m[i] = init.pos_std_ned_m[i].max(fix.std_ned_m[i]);
    }
    init
}

fn static_init(
    drive: &Drive,
    base: &FilterParams,
    cfg: &FineAlignConfig,
    realign: &mut Option<Realign>,
) -> Result<(InitialState, usize, String), PrepareError> {
    let fix = drive.gnss.first().ok_or(PrepareError::NoGnss)?;
    // the static period ends at motion, not at the engine's vibration (static_learn); a start
    // that shakes that much hides the first metres of motion from the IMU, so the alignment
    // then also ends where the GNSS says the static start ends
    let mut align_base = *base;
    align_base.static_detect = egi_drive_io::static_learn::alignment_thresholds(drive, &base.static_detect);
    let mut imu = &drive.imu[..];
    if align_base.static_detect != base.static_detect {
        if let Ok([_, end]) = egi_drive_io::static_learn::static_start_span(drive) {
            imu = &drive.imu[..drive.imu.partition_point(|s| s.t_s <= end).max(2)];
        }
    }
    let r = align::static_alignment(imu, fix.lat_rad, fix.lon_rad, fix.h_m, &align_base, cfg)?;
    let init = initial_from_alignment(r.initial, fix, &base.lever_arm_body_m);
    *realign = Some(Realign {
        imu_len: imu.len(),
        fix: *fix,
        base: align_base,
        cfg: *cfg,
        span: r.span(),
        cache: Default::default(),
    });
    let note = format!(
        "static alignment: coarse (eq. 2-4) then fine (ZUPT+ECERU) until {:.1} s ({}), heading {:.3}°",
        r.end_t_s,
        if r.settled { "heading settled" } else { "static period or time limit ended first" },
        init.nav.rpy_rad[2].to_degrees()
    );
    Ok((init, r.next_sample.saturating_sub(1), note))
}

fn choose_init(
    drive: &Drive,
    base: &FilterParams,
    fine: &FineAlignConfig,
    course: &align::CourseAlignConfig,
    allow_gyrocompass: bool,
    realign: &mut Option<Realign>,
) -> Result<(InitialState, usize, String), PrepareError> {
    let fix = drive.gnss.first().ok_or(PrepareError::NoGnss)?;
    let heading_std = if allow_gyrocompass {
        align::gyrocompass_heading_std_rad(base, fix.lat_rad)
    } else {
        std::f64::consts::FRAC_PI_2
    };
    let why = if !allow_gyrocompass {
        "alignment.method = gnss-course".to_string()
    } else {
        format!(
            "gyro bias σ {:.3} °/h against earth rate {:.2} °/h here: gyrocompass heading σ {:.2}°",
            base.imu_noise.gyro_bias_std_rad_s.iter().fold(0.0f64, |a, b| a.max(b.abs())) / egi_kernels::params::DEG
                * 3600.0,
            egi_kernels::earth::WGS84_WIE_RAD_S * fix.lat_rad.cos().abs() / egi_kernels::params::DEG * 3600.0,
            heading_std.to_degrees()
        )
    };
    if heading_std < GYROCOMPASS_MAX_HEADING_STD_RAD {
        match static_init(drive, base, fine, realign) {
            Ok((init, i, note)) => return Ok((init, i, format!("{note} [chosen: {why}]"))),
            Err(PrepareError::Align(e)) => {
                tracing::info!("no static start for gyrocompassing ({e}); aligning on the GNSS course")
            }
            Err(e) => return Err(e),
        }
    }
    let r = align::level_then_course_alignment(&drive.imu, &drive.gnss, base, course)?;
    let level = match r.level_rpy_rad {
        Some([roll, pitch]) => format!(
            "roll {:.2}°, pitch {:.2}° levelled over the first {:.1} s (static), carried by the gyros",
            roll.to_degrees(),
            pitch.to_degrees(),
            r.levelled_s
        ),
        None => "no static start: roll 0, pitch from the climb".to_string(),
    };
    let note = format!(
        "level + GNSS-course alignment at {:.1} s: {level}; heading {:.2}° from the course above {:.1} m/s [chosen: {why}{}]",
        r.initial.nav.t_s,
        r.initial.nav.rpy_rad[2].to_degrees(),
        course.min_speed_m_s,
        if heading_std < GYROCOMPASS_MAX_HEADING_STD_RAD { "; the drive does not start static" } else { "; too coarse to gyrocompass" }
    );
    Ok((r.initial, r.next_sample, note))
}

fn in_motion_init(
    drive: &Drive,
    base: &FilterParams,
    min_speed: f64,
) -> Result<(InitialState, usize, String), PrepareError> {
    let init = align::in_motion_alignment(&drive.gnss, &base.lever_arm_body_m, min_speed)?;
    let i = drive.imu.partition_point(|x| x.t_s <= init.nav.t_s).saturating_sub(1);
    let note = format!(
        "in-motion alignment from GNSS course at {:.1} s, heading {:.2}°",
        init.nav.t_s,
        init.nav.rpy_rad[2].to_degrees()
    );
    Ok((init, i, note))
}

/// Options of a run that are not filter parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOptions {
    /// Compare with truth every n-th used IMU step (20 = 10 Hz at 200 Hz).
    pub eval_every_n: usize,
    pub outage: Option<OutagePlan>,
    /// Flag an instance as diverged when its 3D position error exceeds this (m).
    pub error_bound_m: f64,
    /// Stop after this many IMU steps (None = the whole drive).
    pub max_steps: Option<usize>,
    /// Split the truth errors of the IMU decimation into time blocks (fitted and held out,
    /// `CandidateMetrics::held_out`); None = no split.
    pub truth_blocks: Option<TruthBlocks>,
}

impl Default for RunOptions {
    fn default() -> Self {
        // 10 Hz at 200 Hz: errors sampled across the whole GNSS cycle. Sampling at 1 Hz in step
        // with the GNSS epochs scores only the instants right after (or before) each update,
        // which a tuner can game with the R scale and τ (seen on kf-gins-track-hard: −19 %
        // at 1 Hz, 0 % at 10 Hz).
        RunOptions { eval_every_n: 20, outage: None, error_bound_m: 1000.0, max_steps: None, truth_blocks: None }
    }
}

impl RunOptions {
    /// These options with a tuner batch's options applied on drive `drive`: its outage plan as
    /// the drive scores it ([`PreparedDrive::scored_outage_plan`]), and its time blocks over
    /// the drive's truth span.
    pub fn for_batch(&self, drive: &PreparedDrive, opts: &egi_tuner::backend::EvalOptions) -> RunOptions {
        RunOptions {
            outage: opts.outage.map(|p| drive.scored_outage_plan(&p)),
            truth_blocks: drive.truth_blocks(opts.time_blocks),
            ..self.clone()
        }
    }
}

/// Run one instance over the prepared drive. `sink` sees the filter after every used IMU step.
pub fn run_instance(
    drive: &PreparedDrive,
    params: &FilterParams,
    opts: &RunOptions,
    sink: &mut dyn FnMut(&Filter),
) -> CandidateMetrics {
    run_instance_hooked(drive, params, opts, None, sink)
}

/// [`run_instance`] with a diagnostic covariance hook ([`Filter::cov_hook`]; tests only).
#[doc(hidden)]
pub fn run_instance_hooked(
    drive: &PreparedDrive,
    params: &FilterParams,
    opts: &RunOptions,
    cov_hook: Option<fn(&mut egi_kernels::ekf::Cov, egi_kernels::filter::CovPoint)>,
    sink: &mut dyn FnMut(&Filter),
) -> CandidateMetrics {
    run_instance_inner(drive, params, opts, cov_hook, &mut |f| sink(f))
}

/// [`run_instance`] with a sink that may change what the filter records beside its numbers:
/// start or stop its smoother trace ([`Filter::set_trace`], [`Filter::take_trace_buffer`]),
/// e.g. over a GNSS outage for an error budget (`egi_calib::budget`). Recording never changes
/// the filter's own numbers, so the run is the one [`run_instance`] gives.
pub fn run_instance_recording(
    drive: &PreparedDrive,
    params: &FilterParams,
    opts: &RunOptions,
    sink: &mut dyn FnMut(&mut Filter),
) -> CandidateMetrics {
    run_instance_inner(drive, params, opts, None, sink)
}

fn run_instance_inner(
    drive: &PreparedDrive,
    params: &FilterParams,
    opts: &RunOptions,
    cov_hook: Option<fn(&mut egi_kernels::ekf::Cov, egi_kernels::filter::CovPoint)>,
    sink: &mut dyn FnMut(&mut Filter),
) -> CandidateMetrics {
    let mut f = drive.filter(*params);
    f.cov_hook = cov_hook;
    let mut run = RunCursor::new(drive, params, opts);
    for s in RunCursor::samples(drive, opts) {
        run.feed_gnss(s, &mut f);
        let status = f.push_imu(s);
        match run.after_imu(status, f.core()) {
            Step::Skipped => continue,
            Step::Done => break,
            Step::Used => sink(&mut f),
        }
    }
    run.finish(f.core())
}

/// Add one step's errors against truth `e` (from [`truth_errors`]) at time `t_s` to the sums
/// of the schedules that sample it: the IMU decimation (split by time block when `blocks` is
/// given: the blocks and the block being accumulated), and the GNSS epochs unless the
/// decimation's bound check ends the run at this step (the order the GPU kernels and the
/// batched CPU kernel keep too).
pub fn add_truth_errors(
    m: &mut CandidateMetrics,
    t_s: f64,
    e: &[f64; 7],
    (decimated, epoch, bound_hit): (bool, bool, bool),
    blocks: Option<(&TruthBlocks, &mut BlockRun)>,
) {
    if decimated {
        m.add_decimated(e, blocks.map(|(b, run)| (b.index(t_s), run)));
    }
    if epoch && !(decimated && bound_hit) {
        m.at_gnss.add(*e);
    }
}

/// Errors of `n` against truth `tr`, in `TruthErrors::add`'s order: horizontal and 3D position
/// (m), horizontal and 3D velocity (m/s), roll, pitch, heading (rad, wrapped).
pub fn truth_errors(n: &NavState, tr: &NavState) -> [f64; 7] {
    let d = ned_offset_m(tr.lat_rad, tr.lon_rad, tr.h_m, n.lat_rad, n.lon_rad, n.h_m);
    let dv = Vector3::from(n.vel_ned_m_s) - Vector3::from(tr.vel_ned_m_s);
    [
        d.x.hypot(d.y),
        d.norm(),
        dv.x.hypot(dv.y),
        dv.norm(),
        wrap_pi(n.rpy_rad[0] - tr.rpy_rad[0]),
        wrap_pi(n.rpy_rad[1] - tr.rpy_rad[1]),
        wrap_pi(n.rpy_rad[2] - tr.rpy_rad[2]),
    ]
}

/// Run one instance and keep its trajectory: the navigation state after every `every_n`-th
/// used IMU step (1 = every step).
pub fn run_with_trajectory(
    drive: &PreparedDrive,
    params: &FilterParams,
    opts: &RunOptions,
    every_n: usize,
) -> (CandidateMetrics, Vec<NavState>) {
    let every_n = every_n.max(1);
    let mut navs = Vec::with_capacity(drive.steps() / every_n + 1);
    let mut k = 0usize;
    let m = run_instance(drive, params, opts, &mut |f| {
        k += 1;
        if k.is_multiple_of(every_n) {
            navs.push(f.nav_state());
        }
    });
    (m, navs)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A report of the whole error chain (as the CLI prints it, `{:#}`) says the alignment's
    /// cause once: the cause is in the message and not chained again as a source.
    #[test]
    fn an_alignment_failure_is_said_once_in_the_error_chain() {
        let d = egi_drive_io::load::default_drive(None).unwrap();
        let mut drive = d.drive.clone();
        let t0 = drive.imu[0].t_s;
        drive.gnss.retain(|f| f.t_s < t0 + 50.0); // the static start only: no course
        let e = PrepareError::new_for_test(&drive, &d.base);
        let mut chain = e.to_string();
        let mut src = std::error::Error::source(&e);
        while let Some(s) = src {
            chain += &format!(": {s}");
            src = s.source();
        }
        assert_eq!(chain.matches("no GNSS fix pair").count(), 1, "{chain}");
        assert!(chain.starts_with("alignment failed: "), "{chain}");
    }

    /// A filter with other IMU noise aligns again with it over the span the base alignment
    /// found: the same instant, the state a static alignment with that noise gives (the default
    /// drive's static period, not the settling, ends its alignment, so the two spans are one),
    /// other IMU-error σ; the base's own noise gets the base's state, and the lever arm moves
    /// the IMU's position from the fix.
    #[test]
    fn a_filter_aligns_with_its_own_imu_noise_over_the_drives_alignment_span() {
        let d = egi_drive_io::load::default_drive(None).unwrap();
        let p = PreparedDrive::new(&d.drive, &d.base, &d.init).unwrap();
        assert!(p.realign.is_some(), "{}", p.init_note);
        assert_eq!(p.init_for(&d.base), p.init);
        let mut other = d.base;
        for (a, b) in other.imu_noise.arw_rad_sqrt_s.iter_mut().zip(&mut other.imu_noise.gyro_bias_std_rad_s) {
            *a *= 3.0;
            *b *= 0.3;
        }
        let own = PreparedDrive::new(&d.drive, &other, &d.init).unwrap();
        assert_eq!(own.start_index, p.start_index, "{}", own.init_note);
        let re = p.init_for(&other);
        assert_eq!(re, own.init);
        // a second filter with that noise (another phase, τ step) gets the same state
        assert_eq!(p.clone().init_for(&other), re);
        assert_eq!(re.nav.t_s, p.init.nav.t_s);
        let bias_std = |i: &InitialState| i.gyro_bias_std_rad_s.unwrap()[2];
        assert!(
            (bias_std(&re) / bias_std(&p.init) - 1.0).abs() > 0.5,
            "vertical gyro bias σ {} against {}",
            bias_std(&re),
            bias_std(&p.init)
        );
        assert_ne!(re.nav.rpy_rad[2], p.init.nav.rpy_rad[2]);
        let heading_var = p.filter(other).covariance()[(8, 8)];
        assert!((heading_var.sqrt() / re.att_std_rad[2] - 1.0).abs() < 1e-12);
        let mut moved = d.base;
        moved.lever_arm_body_m[0] += 1.0;
        let m = p.init_for(&moved);
        let (a, b) = (&p.init.nav, &m.nav);
        let north_east_m = ned_offset_m(a.lat_rad, a.lon_rad, a.h_m, b.lat_rad, b.lon_rad, b.h_m);
        assert!((north_east_m[0].hypot(north_east_m[1]) - 1.0).abs() < 1e-3, "{north_east_m:?}");
    }

    /// A tuner batch (and `egi run --outage-*`) scores an outage plan without the windows that
    /// begin in the filter's first `OUTAGE_SETTLE_S` of GNSS-aided navigation: on the default
    /// drive (aligned for about a minute), a plan every 20 s from 60 s scores from the first of
    /// its windows after that; a plan that begins later is unchanged; the run scores the
    /// scored plan's windows.
    #[test]
    fn outage_windows_in_the_filters_first_seconds_are_not_scored() {
        let d = egi_drive_io::load::default_drive(None).unwrap();
        let p = PreparedDrive::new(&d.drive, &d.base, &d.init).unwrap();
        let settled_s = p.outage_settled_s();
        assert!(settled_s > 60.0, "{settled_s}");
        let plan = OutagePlan { period_s: 20.0, length_s: 10.0, start_after_s: 60.0 };
        let scored = p.scored_outage_plan(&plan);
        assert!(scored.start_after_s >= settled_s && scored.start_after_s < settled_s + 20.0, "{scored:?}");
        assert_eq!((scored.start_after_s - 60.0) % 20.0, 0.0);
        let late = OutagePlan { start_after_s: 200.0, ..plan };
        assert_eq!(p.scored_outage_plan(&late), late);
        let batch = egi_tuner::backend::EvalOptions { outage: Some(plan), time_blocks: 0 };
        let opts = RunOptions { max_steps: Some(40_000), ..RunOptions::default() }.for_batch(&p, &batch);
        assert_eq!(opts.outage, Some(scored));
        let m = run_instance(&p, &d.base, &opts, &mut |_| {});
        let t_end = p.imu[p.start_index + 40_000].t_s;
        let fixes = || p.gnss.iter().map(|f| f.t_s).filter(|t| *t < t_end - 10.0);
        let n = scored.windows_with_fixes(fixes(), p.t_first_s);
        assert!(n >= 3 && n < plan.windows_with_fixes(fixes(), p.t_first_s), "{n}");
        assert_eq!(m.outage_max_2d_m.count as usize, n);
    }

    /// The GNSS-epoch error sums take one sample per IMU step that applied a fix (accepted or
    /// gated out), independent of the decimation schedule, and the same errors as the
    /// decimation's when both sample a step.
    #[test]
    fn errors_at_gnss_epochs_are_sampled_once_per_applied_fix() {
        let d = egi_drive_io::load::default_drive(None).unwrap();
        let p = PreparedDrive::new(&d.drive, &d.base, &d.init).unwrap();
        let opts = RunOptions { max_steps: Some(40_000), ..RunOptions::default() };
        let m = run_instance(&p, &d.base, &opts, &mut |_| {});
        let applied = m.gnss.count + m.gnss.rejected;
        assert!(applied > 150, "{applied} fixes applied in 200 s");
        assert_eq!(m.at_gnss.pos_2d_m.count, applied);
        assert_eq!(m.at_gnss.heading_rad.count, applied);
        assert!(m.at_gnss.pos_2d_m.rmse() > 0.0 && m.at_gnss.pos_2d_m.rmse() < 1.0, "{:?}", m.at_gnss.pos_2d_m);
        // no decimation: the decimation's sums are empty, the epochs' unchanged
        let m0 = run_instance(&p, &d.base, &RunOptions { eval_every_n: 0, ..opts.clone() }, &mut |_| {});
        assert_eq!(m0.pos_2d_m.count, 0);
        assert_eq!(m0.at_gnss, m.at_gnss);
        // sampling every step: the epochs are a subset of those samples
        let m1 = run_instance(&p, &d.base, &RunOptions { eval_every_n: 1, ..opts }, &mut |_| {});
        assert!(m1.pos_2d_m.max_abs >= m.at_gnss.pos_2d_m.max_abs && m1.pos_2d_m.count > m.at_gnss.pos_2d_m.count);
    }
}
