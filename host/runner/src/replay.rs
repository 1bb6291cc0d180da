//! Replays for looking at: one instance re-run on the CPU reference with everything a viewer
//! draws — the navigation state, the filter's own standard deviations, the estimated IMU errors,
//! the errors against truth, and every update's NIS — decimated to a stated rate.
//!
//! This module knows nothing of rerun; `egi-viz` turns a [`Replay`] into a recording.

use egi_kernels::earth::ned_offset_m;
use egi_kernels::ekf::Cov;
use egi_kernels::filter_core::{FilterCore, GnssVerdict};
use egi_kernels::gpu_layout::GpuTrajPoint;
use egi_kernels::mech::NavNominal;
use egi_kernels::rot::wrap_pi;
use egi_kernels::state::{ATT, POS, VEL};
use egi_kernels::{FilterParams, NavState};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::run::{run_instance, PreparedDrive, RunOptions};
use egi_drive_io::truth::TruthCursor;
use egi_kernels::metrics::CandidateMetrics;
use egi_tuner::backend::{Backend, BackendError};

/// The update types whose NIS is recorded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum UpdateKind {
    Gnss,
    Zupt,
    Nhc,
    Zihr,
}

impl UpdateKind {
    pub const ALL: [UpdateKind; 4] = [UpdateKind::Gnss, UpdateKind::Zupt, UpdateKind::Nhc, UpdateKind::Zihr];
    pub fn name(self) -> &'static str {
        match self {
            UpdateKind::Gnss => "gnss",
            UpdateKind::Zupt => "zupt",
            UpdateKind::Nhc => "nhc",
            UpdateKind::Zihr => "zihr",
        }
    }
    /// Measurement dimension (the NIS's degrees of freedom).
    pub fn dim(self) -> u32 {
        match self {
            UpdateKind::Gnss | UpdateKind::Zupt => 3,
            UpdateKind::Nhc => 2,
            UpdateKind::Zihr => 1,
        }
    }
}

/// One NIS value of one update: accepted (every kind), or, for GNSS, as the judgment took it
/// (down-weighted, on the way back, excluded: the NIS an excluded fix would have had).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NisEvent {
    pub t_s: f64,
    pub kind: UpdateKind,
    pub nis: f64,
    pub verdict: GnssVerdict,
}

/// Estimation errors (estimate − truth).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NavErrors {
    pub pos_ned_m: [f64; 3],
    pub vel_ned_m_s: [f64; 3],
    /// Roll, pitch, yaw errors, rad (wrapped).
    pub rpy_rad: [f64; 3],
}

/// One decimated sample of a replay.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReplaySample {
    pub nav: NavState,
    /// The filter's 1σ of the position error, north/east/down, m.
    pub pos_std_ned_m: [f64; 3],
    pub vel_std_ned_m_s: [f64; 3],
    /// 1σ of roll, pitch, yaw, rad: φ's north/east covariance rotated into the heading
    /// frame for roll/pitch, φ_D for yaw (first order, exact for a level vehicle).
    pub rpy_std_rad: [f64; 3],
    pub gyro_bias_rad_s: [f64; 3],
    pub accel_bias_m_s2: [f64; 3],
    pub gyro_scale: [f64; 3],
    pub accel_scale: [f64; 3],
    /// Errors against the drive's truth at this time, when it has truth there.
    pub errors: Option<NavErrors>,
}

/// A replayed instance.
#[derive(Clone, Debug)]
pub struct Replay {
    pub label: String,
    pub params: FilterParams,
    pub metrics: CandidateMetrics,
    pub samples: Vec<ReplaySample>,
    pub nis: Vec<NisEvent>,
    /// Samples are kept every `every_n` used IMU steps.
    pub every_n: usize,
}

/// A backend that also replays candidates for looking at (the top-k replay of `egi tune
/// --rerun`): the CPU backend re-runs them with [`replay`]; the wgpu backends record their
/// trajectories in the kernel ([`replay_from_gpu_points`]).
pub trait ReplayBackend: Backend {
    /// Replay each `(label, params)` on drive `drive`, a sample every `every_n` used IMU steps.
    fn replays(
        &mut self,
        drive: usize,
        jobs: &[(String, FilterParams)],
        every_n: usize,
    ) -> Result<Vec<Replay>, BackendError>;
    /// Where the replays come from (for the output).
    fn replay_source(&self) -> String;
    /// This backend as the tuner sees it.
    fn as_backend(&mut self) -> &mut dyn Backend;
}

/// Builds a [`Replay`] from the steps of one run: `observe` after every used IMU step (the
/// steps `run::run_instance` hands its sink), `finish` with the run's metrics.
pub struct ReplayRecorder<'a> {
    samples: Vec<ReplaySample>,
    nis: Vec<NisEvent>,
    truth: TruthCursor<'a>,
    k: usize,
    last: [(u64, f64); 4],
    /// GNSS fixes applied (accepted or not) so far.
    gnss_seen: u64,
    every_n: usize,
}

impl<'a> ReplayRecorder<'a> {
    pub fn new(drive: &'a PreparedDrive, every_n: usize) -> Self {
        let every_n = every_n.max(1);
        ReplayRecorder {
            samples: Vec::with_capacity(drive.steps() / every_n + 1),
            nis: Vec::new(),
            truth: TruthCursor::new(&drive.truth, 1.0),
            k: 0,
            last: [(0, 0.0); 4],
            gnss_seen: 0,
            every_n,
        }
    }

    /// One used step of the instance `f` (the scalar filter's core, or a batch lane's), with
    /// its covariance (read only on the steps the decimation keeps).
    pub fn observe(&mut self, f: &FilterCore, covariance: impl FnOnce() -> Cov) {
        let t_s = f.time_s();
        let st = &f.stats;
        for (i, (kind, s)) in [
            (UpdateKind::Gnss, &st.gnss),
            (UpdateKind::Zupt, &st.zupt),
            (UpdateKind::Nhc, &st.nhc),
            (UpdateKind::Zihr, &st.zihr),
        ]
        .into_iter()
        .enumerate()
        {
            if kind == UpdateKind::Gnss {
                // every fix applied, with the judgment's verdict (one per step at most)
                let seen = s.count + s.rejected;
                if seen > self.gnss_seen {
                    if let Some(j) = f.last_gnss {
                        self.nis.push(NisEvent { t_s, kind, nis: j.nis, verdict: j.verdict });
                    }
                    self.gnss_seen = seen;
                }
                continue;
            }
            if s.count > self.last[i].0 {
                // one accepted update per type and step at most; several are averaged
                let n = (s.count - self.last[i].0) as f64;
                self.nis.push(NisEvent {
                    t_s,
                    kind,
                    nis: (s.nis_sum - self.last[i].1) / n,
                    verdict: GnssVerdict::Accepted,
                });
                self.last[i] = (s.count, s.nis_sum);
            }
        }
        self.k += 1;
        if !self.k.is_multiple_of(self.every_n) {
            return;
        }
        let nav = f.nav_state();
        let p = covariance();
        let sd = |i: usize| p[(i, i)].max(0.0).sqrt();
        let (roll_var, pitch_var) =
            roll_pitch_var(nav.rpy_rad[2], p[(ATT, ATT)], p[(ATT + 1, ATT + 1)], p[(ATT, ATT + 1)]);
        let e = f.imu_errors();
        let errors = self.truth.at(t_s).map(|tr| errors_against(&nav, &tr));
        self.samples.push(ReplaySample {
            nav,
            pos_std_ned_m: [sd(POS), sd(POS + 1), sd(POS + 2)],
            vel_std_ned_m_s: [sd(VEL), sd(VEL + 1), sd(VEL + 2)],
            rpy_std_rad: [roll_var.max(0.0).sqrt(), pitch_var.max(0.0).sqrt(), sd(ATT + 2)],
            gyro_bias_rad_s: e.gyro_bias_rad_s.into(),
            accel_bias_m_s2: e.accel_bias_m_s2.into(),
            gyro_scale: e.gyro_scale.into(),
            accel_scale: e.accel_scale.into(),
            errors,
        });
    }

    pub fn finish(self, params: &FilterParams, label: &str, metrics: CandidateMetrics) -> Replay {
        Replay {
            label: label.to_string(),
            params: *params,
            metrics,
            samples: self.samples,
            nis: self.nis,
            every_n: self.every_n,
        }
    }
}

/// Re-run `params` over `drive` on the CPU reference, keeping a sample every `every_n` used
/// IMU steps and every update's NIS (updates are ≤ a few per second, so they are all kept).
pub fn replay(drive: &PreparedDrive, params: &FilterParams, label: &str, every_n: usize) -> Replay {
    let mut rec = ReplayRecorder::new(drive, every_n);
    let metrics =
        run_instance(drive, params, &RunOptions::default(), &mut |f| rec.observe(f.core(), || *f.covariance()));
    rec.finish(params, label, metrics)
}

/// The replay of `params` from the trajectory points the GPU kernel recorded for it
/// (`GpuBatch::evaluate_recording`, a point every `every_n` used IMU steps, the same steps
/// [`replay`] samples). Errors against truth are computed here, as [`replay`] does. NIS
/// events: the kernel records each update type's running (count, Σ NIS) at every point, so
/// an event is the mean NIS of the accepted updates between two points, stamped at the later
/// point (exact when at most one update of a type falls between two points, as GNSS at 1 Hz
/// does for every_n ≤ the IMU rate).
pub fn replay_from_gpu_points(
    drive: &PreparedDrive,
    params: &FilterParams,
    label: &str,
    metrics: CandidateMetrics,
    points: &[GpuTrajPoint],
    every_n: usize,
) -> Replay {
    let mut truth = TruthCursor::new(&drive.truth, 1.0);
    let mut nis = Vec::new();
    let mut last = [(0.0f64, 0.0f64); 4];
    let mut samples = Vec::with_capacity(points.len());
    for p in points {
        for (u, kind) in UpdateKind::ALL.into_iter().enumerate() {
            let (count, sum) = (p.stats[2 * u], p.stats[2 * u + 1]);
            if count > last[u].0 {
                // (the kernel records accepted updates only: no verdicts)
                nis.push(NisEvent {
                    t_s: p.t_s,
                    kind,
                    nis: (sum - last[u].1) / (count - last[u].0),
                    verdict: GnssVerdict::Accepted,
                });
                last[u] = (count, sum);
            }
        }
        let q = UnitQuaternion::new_unchecked(Quaternion::new(
            p.q_ned_from_body[0],
            p.q_ned_from_body[1],
            p.q_ned_from_body[2],
            p.q_ned_from_body[3],
        ));
        let nom = NavNominal {
            lat_rad: p.lat_rad,
            lon_rad: p.lon_rad,
            h_m: p.h_m,
            vel_ned_m_s: Vector3::from(p.vel_ned_m_s),
            ned_from_body: q,
        };
        let nav = nom.to_nav_state(p.t_s);
        let c = &p.cov_nav;
        let sd = |v: f64| v.max(0.0).sqrt();
        let e = &p.imu_err;
        samples.push(ReplaySample {
            nav,
            pos_std_ned_m: [sd(c[0]), sd(c[1]), sd(c[2])],
            vel_std_ned_m_s: [sd(c[3]), sd(c[4]), sd(c[5])],
            rpy_std_rad: {
                let (rv, pv) = roll_pitch_var(nav.rpy_rad[2], c[6], c[7], c[9]);
                [sd(rv), sd(pv), sd(c[8])]
            },
            gyro_bias_rad_s: [e[0], e[1], e[2]],
            accel_bias_m_s2: [e[3], e[4], e[5]],
            gyro_scale: [e[6], e[7], e[8]],
            accel_scale: [e[9], e[10], e[11]],
            errors: truth.at(p.t_s).map(|tr| errors_against(&nav, &tr)),
        });
    }
    Replay { label: label.to_string(), params: *params, metrics, samples, nis, every_n: every_n.max(1) }
}

/// Roll and pitch variances from φ's north/east covariance rotated into the heading frame
/// (first order, exact for a level vehicle).
pub(crate) fn roll_pitch_var(yaw_rad: f64, pnn: f64, pee: f64, pne: f64) -> (f64, f64) {
    let (s, c) = yaw_rad.sin_cos();
    (c * c * pnn + s * s * pee + 2.0 * c * s * pne, s * s * pnn + c * c * pee - 2.0 * c * s * pne)
}

pub(crate) fn errors_against(nav: &NavState, tr: &NavState) -> NavErrors {
    let d = ned_offset_m(tr.lat_rad, tr.lon_rad, tr.h_m, nav.lat_rad, nav.lon_rad, nav.h_m);
    NavErrors {
        pos_ned_m: [d.x, d.y, d.z],
        vel_ned_m_s: std::array::from_fn(|i| nav.vel_ned_m_s[i] - tr.vel_ned_m_s[i]),
        rpy_rad: std::array::from_fn(|i| wrap_pi(nav.rpy_rad[i] - tr.rpy_rad[i])),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use egi_drive_io::load::default_drive;

    #[test]
    fn replay_records_samples_nis_and_errors_within_their_sigma() {
        let d = default_drive(None).unwrap();
        let p = PreparedDrive::new(&d.drive, &d.base, &d.init).unwrap();
        let r = replay(&p, &d.base, "base", 20);
        assert!(r.metrics.diverged.is_none());
        let n_expected = p.steps() / 20;
        assert!(
            r.samples.len() + 2 >= n_expected && r.samples.len() <= n_expected + 1,
            "{} samples for {} steps",
            r.samples.len(),
            p.steps()
        );
        let judged: Vec<&NisEvent> = r.nis.iter().filter(|e| e.kind == UpdateKind::Gnss).collect();
        let g = &r.metrics.gnss;
        assert_eq!(judged.len() as u64, g.count + g.rejected, "one NIS event per GNSS fix judged");
        let verdicts = |v: GnssVerdict| judged.iter().filter(|e| e.verdict == v).count() as u64;
        assert_eq!(verdicts(GnssVerdict::Excluded) + verdicts(GnssVerdict::FaultTrack), g.rejected);
        assert_eq!(verdicts(GnssVerdict::FaultTrack), g.fault_track);
        assert_eq!(verdicts(GnssVerdict::DownWeighted) + verdicts(GnssVerdict::WayBack), g.downweighted);
        assert_eq!(verdicts(GnssVerdict::WayBack), g.way_back);
        // the events of the fixes applied carry the NIS the statistics sum
        let excluded = |v: GnssVerdict| matches!(v, GnssVerdict::Excluded | GnssVerdict::FaultTrack);
        let taken: Vec<f64> = judged.iter().filter(|e| !excluded(e.verdict)).map(|e| e.nis).collect();
        let gnss = taken.len() as u64;
        assert_eq!(gnss, g.count);
        let mean: f64 = taken.iter().sum::<f64>() / gnss as f64;
        assert!(
            (mean - r.metrics.gnss.mean_nis()).abs() < 1e-9 * mean.abs().max(1.0),
            "{mean} vs {}",
            r.metrics.gnss.mean_nis()
        );
        // the horizontal errors sit inside 4σ most of the time (not all of it: in the urban
        // block the multipath exceeds the receiver's σ and the spec-sheet config is
        // over-confident there; a σ in the wrong unit, e.g. a variance, would put almost
        // nothing inside)
        let with = r.samples.iter().filter(|s| s.errors.is_some()).count();
        assert!(with > r.samples.len() * 9 / 10);
        let inside = r
            .samples
            .iter()
            .filter_map(|s| s.errors.map(|e| (e, s)))
            .filter(|(e, s)| {
                e.pos_ned_m[0].abs() <= 4.0 * s.pos_std_ned_m[0] && e.pos_ned_m[1].abs() <= 4.0 * s.pos_std_ned_m[1]
            })
            .count();
        assert!(inside as f64 > 0.7 * with as f64, "{inside} of {with} inside 4σ");
        let yaw_inside = r
            .samples
            .iter()
            .filter_map(|s| s.errors.map(|e| e.rpy_rad[2].abs() <= 4.0 * s.rpy_std_rad[2]))
            .filter(|b| *b)
            .count();
        assert!(yaw_inside as f64 > 0.7 * with as f64, "heading: {yaw_inside} of {with} inside 4σ");
        assert!(r.samples.iter().all(|s| s.rpy_std_rad.iter().all(|v| v.is_finite() && *v > 0.0)));
    }
}
