//! The CPU backend's batched kernel: [`run::run_instance`](crate::run::run_instance) for `L`
//! instances at once on `egi_kernels::batch::BatchFilter` (the covariance propagation
//! vectorised across instances; design in that module and `docs/cpu-kernel.md`).
//!
//! Per lane this is `run_instance`: the same run cursor (`egi_runner::cursor`: the GNSS/IMU merge
//! at the lane's own τ, the artificial outages, the truth metrics in the same accumulation
//! order, the error bound and divergence) driving a lane instead of the scalar filter. A lane
//! whose run ends (diverged, error bound) is retired and no longer stepped; the others go on
//! unchanged.

use egi_kernels::batch::{BatchFilter, Isa};
use egi_kernels::ekf::Cov;
use egi_kernels::filter_core::FilterCore;
use egi_kernels::metrics::CandidateMetrics;
use egi_kernels::FilterParams;
use rayon::prelude::*;

use crate::cursor::{BatchLane, RunCursor, Step};
use crate::replay::{Replay, ReplayRecorder};
use crate::run::{PreparedDrive, RunOptions};

/// Run `params.len()` ≤ `L` instances over the drive in one batch (missing lanes run a copy
/// of the last parameter set, discarded). Results in the order of `params`.
pub fn run_batch<const L: usize>(
    drive: &PreparedDrive,
    params: &[FilterParams],
    opts: &RunOptions,
) -> Vec<CandidateMetrics> {
    run_batch_with::<L>(drive, params, opts, Isa::best())
}

/// [`run_batch`] on a chosen build of the kernel (tests, benchmarks).
pub fn run_batch_with<const L: usize>(
    drive: &PreparedDrive,
    params: &[FilterParams],
    opts: &RunOptions,
    isa: Isa,
) -> Vec<CandidateMetrics> {
    run_batch_observed::<L>(drive, params, opts, isa, &mut |_, _, _| {})
}

/// [`run_batch_with`] that hands `sink(lane, core, covariance)` every used IMU step of every
/// lane, where `run::run_instance` hands its sink the scalar filter (the replays of the top-k).
pub fn run_batch_observed<const L: usize>(
    drive: &PreparedDrive,
    params: &[FilterParams],
    opts: &RunOptions,
    isa: Isa,
    sink: &mut dyn FnMut(usize, &FilterCore, &dyn Fn() -> Cov),
) -> Vec<CandidateMetrics> {
    let n = params.len();
    assert!(n >= 1 && n <= L, "1..={L} parameter sets per batch, got {n}");
    let lanes: Vec<FilterParams> = (0..L).map(|l| params[l.min(n - 1)]).collect();
    let inits: Vec<_> = lanes.iter().map(|p| drive.init_for(p)).collect();
    let mut f = BatchFilter::<L>::new(&lanes, &inits);
    f.set_increment_span(drive.imu_increment_span);
    f.set_isa(isa);
    let mut runs: Vec<RunCursor> = lanes.iter().map(|p| RunCursor::new(drive, p, opts)).collect();
    // the padding lanes run along but are never looked at
    for (l, r) in runs.iter_mut().enumerate().skip(n) {
        r.stop();
        f.retire(l);
    }
    let mut live = n;
    for s in RunCursor::samples(drive, opts) {
        if live == 0 {
            break;
        }
        for (l, r) in runs.iter_mut().enumerate() {
            if !r.is_done() {
                r.feed_gnss(s, &mut BatchLane(&mut f, l));
            }
        }
        let status = f.push_imu(s);
        for (l, r) in runs.iter_mut().enumerate() {
            if r.is_done() {
                continue;
            }
            match r.after_imu(status[l], f.lane(l)) {
                Step::Skipped => {}
                Step::Used => sink(l, f.lane(l), &|| f.covariance(l)),
                Step::Done => {
                    f.retire(l);
                    live -= 1;
                }
            }
        }
    }
    runs.into_iter().take(n).enumerate().map(|(l, r)| r.finish(f.lane(l))).collect()
}

/// Replay each `(label, params)` with the batched kernel ([`lanes`] at a time, rayon across
/// batches): the same [`Replay`]s as `replay::replay` on the scalar reference.
pub fn replays(drive: &PreparedDrive, jobs: &[(String, FilterParams)], every_n: usize) -> Vec<Replay> {
    fn batch<const L: usize>(drive: &PreparedDrive, jobs: &[(String, FilterParams)], every_n: usize) -> Vec<Replay> {
        let params: Vec<FilterParams> = jobs.iter().map(|j| j.1).collect();
        let mut recs: Vec<ReplayRecorder> = jobs.iter().map(|_| ReplayRecorder::new(drive, every_n)).collect();
        let n = jobs.len();
        let metrics =
            run_batch_observed::<L>(drive, &params, &RunOptions::default(), Isa::best(), &mut |l, core, cov| {
                if l < n {
                    recs[l].observe(core, cov)
                }
            });
        recs.into_iter().zip(jobs).zip(metrics).map(|((r, (label, p)), m)| r.finish(p, label, m)).collect()
    }
    let width = lanes();
    let chunks: Vec<&[(String, FilterParams)]> = jobs.chunks(width).collect();
    chunks
        .par_iter()
        .map(|c| match c.len() {
            1 => vec![crate::replay::replay(drive, &c[0].1, &c[0].0, every_n)],
            2 => batch::<2>(drive, c, every_n),
            3 | 4 => batch::<4>(drive, c, every_n),
            _ => c.chunks(8).flat_map(|c| batch::<8>(drive, c, every_n)).collect(),
        })
        .flatten()
        .collect()
}

/// The lane width the batched kernel uses on this CPU (`egi_kernels::batch::preferred_lanes`).
pub fn lanes() -> usize {
    egi_kernels::batch::preferred_lanes()
}

/// Evaluate candidates on one drive with the batched kernel: batches of [`lanes`] instances,
/// rayon across batches. A last, partial batch runs at the narrowest width that holds it (one
/// instance: the scalar reference).
pub fn evaluate(drive: &PreparedDrive, candidates: &[FilterParams], run: &RunOptions) -> Vec<CandidateMetrics> {
    let width = lanes();
    let chunks: Vec<&[FilterParams]> = candidates.chunks(width).collect();
    chunks
        .par_iter()
        .map(|c| match c.len() {
            1 => vec![crate::run::run_instance(drive, &c[0], run, &mut |_| {})],
            2 => run_batch::<2>(drive, c, run),
            3 | 4 => run_batch::<4>(drive, c, run),
            _ => c.chunks(8).flat_map(|c| run_batch::<8>(drive, c, run)).collect(),
        })
        .flatten()
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::run_instance;
    use egi_kernels::earth::ned_offset_m;
    use egi_kernels::metrics::DivergenceReason;

    use crate::synthetic::{random_params, SweepRng as Rng};

    fn rel(a: f64, b: f64) -> f64 {
        if a == b || (a.is_nan() && b.is_nan()) {
            0.0
        } else {
            (a - b).abs() / a.abs().max(b.abs())
        }
    }

    /// Largest relative difference over every metric of two results, and the final-position
    /// difference (m); panics where a count, flag or divergence differs.
    fn compare(k: usize, b: &CandidateMetrics, s: &CandidateMetrics) -> (f64, f64) {
        assert_eq!(b.steps, s.steps, "instance {k}: steps");
        assert_eq!(b.diverged, s.diverged, "instance {k}: divergence");
        let mut worst = 0.0f64;
        let sums = [
            (&b.pos_2d_m, &s.pos_2d_m),
            (&b.pos_3d_m, &s.pos_3d_m),
            (&b.vel_2d_m_s, &s.vel_2d_m_s),
            (&b.vel_3d_m_s, &s.vel_3d_m_s),
            (&b.roll_rad, &s.roll_rad),
            (&b.pitch_rad, &s.pitch_rad),
            (&b.heading_rad, &s.heading_rad),
            (&b.outage_drift_2d_m, &s.outage_drift_2d_m),
            (&b.outage_max_2d_m, &s.outage_max_2d_m),
            (&b.at_gnss.pos_2d_m, &s.at_gnss.pos_2d_m),
            (&b.at_gnss.pos_3d_m, &s.at_gnss.pos_3d_m),
            (&b.at_gnss.vel_2d_m_s, &s.at_gnss.vel_2d_m_s),
            (&b.at_gnss.vel_3d_m_s, &s.at_gnss.vel_3d_m_s),
            (&b.at_gnss.roll_rad, &s.at_gnss.roll_rad),
            (&b.at_gnss.pitch_rad, &s.at_gnss.pitch_rad),
            (&b.at_gnss.heading_rad, &s.at_gnss.heading_rad),
            (&b.held_out.pos_2d_m, &s.held_out.pos_2d_m),
            (&b.held_out.pos_3d_m, &s.held_out.pos_3d_m),
            (&b.held_out.vel_3d_m_s, &s.held_out.vel_3d_m_s),
            (&b.held_out.heading_rad, &s.held_out.heading_rad),
        ];
        for (x, y) in b.block_spread.iter().zip(&s.block_spread) {
            assert_eq!((x.blocks, x.sum_n2), (y.blocks, y.sum_n2), "instance {k}: time blocks");
            for j in 0..7 {
                worst = worst.max(rel(x.sum_s2[j], y.sum_s2[j])).max(rel(x.sum_sn[j], y.sum_sn[j]));
            }
        }
        for (i, (x, y)) in sums.iter().enumerate() {
            assert_eq!(x.count, y.count, "instance {k}: error sum {i} count");
            for (a, c) in [(x.sum, y.sum), (x.sum_sq, y.sum_sq), (x.max_abs, y.max_abs)] {
                worst = worst.max(rel(a, c));
            }
        }
        for (i, (x, y)) in
            [(&b.gnss, &s.gnss), (&b.zupt, &s.zupt), (&b.nhc, &s.nhc), (&b.zihr, &s.zihr)].into_iter().enumerate()
        {
            assert_eq!((x.count, x.rejected, x.dim), (y.count, y.rejected, y.dim), "instance {k}: update {i} counts");
            worst = worst.max(rel(x.nis_sum, y.nis_sum)).max(rel(x.nll_sum, y.nll_sum));
        }
        let (fb, fs) = (b.final_nav.unwrap(), s.final_nav.unwrap());
        let d = ned_offset_m(fs.lat_rad, fs.lon_rad, fs.h_m, fb.lat_rad, fb.lon_rad, fb.h_m).norm();
        (worst, d)
    }

    /// A drive with recorded-data defects (stamp jitter, a duplicated and a backward sample,
    /// GNSS outliers), so that GNSS epochs split increments at every τ and the gate trips.
    fn test_drive(duration_s: f64) -> PreparedDrive {
        crate::synthetic::with_recorded_defects(crate::synthetic::synthetic_drive(duration_s, 5))
    }

    fn run_opts() -> RunOptions {
        RunOptions {
            outage: Some(egi_kernels::outage::OutagePlan { period_s: 40.0, length_s: 10.0, start_after_s: 30.0 }),
            // the truth errors split into time blocks of 7 s (as many as each test's drive holds)
            truth_blocks: Some(egi_kernels::metrics::TruthBlocks { start_s: 0.0, length_s: 7.0 }),
            ..RunOptions::default()
        }
    }

    /// One test body for every lane width: 256 random parameter sets (noise, updates, gates,
    /// τ) in batches of `L` against the scalar reference, on every build of the kernel (portable, AVX2, AVX2 with FMA).
    fn agrees_with_scalar<const L: usize>(drive: &PreparedDrive, params: &[FilterParams], scalar: &[CandidateMetrics]) {
        let run = run_opts();
        let isas: &[Isa] =
            if egi_kernels::batch::avx2_fma() { &[Isa::Portable, Isa::Avx2, Isa::Avx2Fma] } else { &[Isa::Portable] };
        for &isa in isas {
            let batched: Vec<CandidateMetrics> =
                params.par_chunks(L).flat_map(|c| run_batch_with::<L>(drive, c, &run, isa)).collect();
            let (mut worst, mut worst_pos) = (0.0f64, 0.0f64);
            for k in 0..params.len() {
                let (w, d) = compare(k, &batched[k], &scalar[k]);
                assert!(w <= 1e-9 && d <= 1e-9, "L = {L}, instance {k}: metric rel {w:e}, final position {d:e} m");
                worst = worst.max(w);
                worst_pos = worst_pos.max(d);
            }
            eprintln!(
                "L = {L} ({isa:?}): {} instances, worst metric relative difference {worst:.2e}, final position {worst_pos:.2e} m",
                params.len()
            );
        }
    }

    #[test]
    fn batched_kernel_agrees_with_scalar_256_random_sets_every_width() {
        let drive = test_drive(50.0);
        let mut rng = Rng::new(17);
        let params: Vec<FilterParams> = (0..256).map(|_| random_params(&mut rng)).collect();
        let run = run_opts();
        let scalar: Vec<CandidateMetrics> =
            params.par_iter().map(|p| run_instance(&drive, p, &run, &mut |_| {})).collect();
        let n = |f: fn(&CandidateMetrics) -> u64| scalar.iter().map(f).sum::<u64>();
        let (gnss, rej, zupt, zihr, nhc) =
            (n(|m| m.gnss.count), n(|m| m.gnss.rejected), n(|m| m.zupt.count), n(|m| m.zihr.count), n(|m| m.nhc.count));
        assert!(gnss > 0 && rej > 0 && zupt > 0 && zihr > 0 && nhc > 0, "{gnss} {rej} {zupt} {zihr} {nhc}");
        assert!(scalar.iter().any(|m| m.outage_drift_2d_m.count > 0));
        agrees_with_scalar::<1>(&drive, &params, &scalar);
        agrees_with_scalar::<2>(&drive, &params, &scalar);
        agrees_with_scalar::<4>(&drive, &params, &scalar);
        agrees_with_scalar::<8>(&drive, &params, &scalar);
        // the backend's own chunking (partial batches included)
        let b = evaluate(&drive, &params[..255], &run);
        for k in 0..255 {
            let (w, d) = compare(k, &b[k], &scalar[k]);
            assert!(w <= 1e-9 && d <= 1e-9);
        }
    }

    /// Across recording gaps (the IMU cut for 7.3 s, then IMU and GNSS for 4 s) every lane
    /// coasts as the scalar filter does, bit for bit: 64 random sets, every width.
    #[test]
    fn batched_kernel_agrees_with_scalar_across_recording_gaps() {
        let mut drive = test_drive(50.0);
        let t0 = drive.imu[drive.start_index].t_s;
        let n0 = drive.imu.len();
        drive.imu.retain(|s| !(s.t_s > t0 + 15.0 && s.t_s < t0 + 22.3));
        drive.imu.retain(|s| !(s.t_s > t0 + 32.0 && s.t_s < t0 + 36.0));
        drive.gnss.retain(|f| !(f.t_s > t0 + 32.0 && f.t_s < t0 + 36.0));
        assert!(n0 - drive.imu.len() > 2000);
        let mut rng = Rng::new(23);
        let params: Vec<FilterParams> = (0..64).map(|_| random_params(&mut rng)).collect();
        let run = run_opts();
        let scalar: Vec<CandidateMetrics> =
            params.par_iter().map(|p| run_instance(&drive, p, &run, &mut |_| {})).collect();
        assert!(scalar.iter().filter(|m| m.diverged.is_none()).count() > 32);
        for (k, p) in params.iter().enumerate().take(4) {
            let mut gaps = 0;
            run_instance(&drive, p, &run, &mut |f| gaps = f.stats.gaps.count);
            assert_eq!(gaps, 2, "instance {k}");
        }
        for chunk in [1usize, 2, 4, 8] {
            let batched: Vec<CandidateMetrics> = match chunk {
                1 => params.par_chunks(1).flat_map(|c| run_batch::<1>(&drive, c, &run)).collect(),
                2 => params.par_chunks(2).flat_map(|c| run_batch::<2>(&drive, c, &run)).collect(),
                4 => params.par_chunks(4).flat_map(|c| run_batch::<4>(&drive, c, &run)).collect(),
                _ => params.par_chunks(8).flat_map(|c| run_batch::<8>(&drive, c, &run)).collect(),
            };
            for k in 0..params.len() {
                let (w, d) = compare(k, &batched[k], &scalar[k]);
                assert!(w == 0.0 && d == 0.0, "L = {chunk}, instance {k}: metric rel {w:e}, final position {d:e} m");
            }
        }
    }

    /// A lane that diverges (NaN noise: non-finite covariance at the first step; an error
    /// bound of 1 m hit by one lane only) never changes the other lanes: their results are
    /// bit-identical to a batch without it, and every lane equals the scalar reference.
    #[test]
    fn a_diverged_lane_never_changes_the_others() {
        let drive = test_drive(50.0);
        let mut rng = Rng::new(5);
        let good: Vec<FilterParams> = (0..4).map(|_| random_params(&mut rng)).collect();
        let mut bad = good[0];
        bad.imu_noise.arw_rad_sqrt_s[1] = f64::NAN;
        let mut loose = good[1];
        loose.imu_noise.gyro_bias_std_rad_s = [1e-1; 3];
        loose.updates.gnss_std_scale = [1e4; 4];
        // half a second of IMU time offset: 5 m along track at 10 m/s, which the fixes (R × 10⁸)
        // do not pull back
        loose.imu_time_offset_s = 0.5;
        let run = run_opts();
        for l in 0..4 {
            let mut mixed = good.clone();
            mixed[l] = bad;
            let got = run_batch::<4>(&drive, &mixed, &run);
            assert_eq!(got[l].diverged.map(|d| d.reason), Some(DivergenceReason::NonFinite));
            let reference = run_instance(&drive, &bad, &run, &mut |_| {});
            assert_eq!(got[l].diverged, reference.diverged);
            assert_eq!(got[l].steps, reference.steps);
            let alone = run_batch::<4>(&drive, &good, &run);
            for k in (0..4).filter(|&k| k != l) {
                assert_eq!(format!("{:?}", got[k]), format!("{:?}", alone[k]), "lane {k} changed by lane {l}");
                let s = run_instance(&drive, &good[k], &run, &mut |_| {});
                let (w, d) = compare(k, &got[k], &s);
                assert!(w <= 1e-9 && d <= 1e-9);
            }
        }
        // a lane retired by the error bound while the others go on
        let tight = RunOptions { error_bound_m: 2.0, ..run };
        let mut mixed = good.clone();
        mixed[2] = loose;
        let got = run_batch::<4>(&drive, &mixed, &tight);
        for k in 0..4 {
            let s = run_instance(&drive, &mixed[k], &tight, &mut |_| {});
            let (w, d) = compare(k, &got[k], &s);
            assert!(w <= 1e-9 && d <= 1e-9, "lane {k}");
        }
        assert!(got.iter().any(|m| m.diverged.is_some()), "some lane must hit the 2 m bound");
        assert!(got.iter().any(|m| m.diverged.is_none()), "some lane must run to the end");
    }

    /// The top-k replays from the batched kernel are the scalar reference's, sample by
    /// sample and NIS event by event (7 candidates: a batch of 4 and one of 3, different τ).
    #[test]
    fn batched_replays_equal_the_scalar_replays() {
        let drive = test_drive(50.0);
        let mut rng = Rng::new(77);
        let jobs: Vec<(String, FilterParams)> = (0..7).map(|k| (format!("#{k}"), random_params(&mut rng))).collect();
        let every_n = 7;
        let batched = replays(&drive, &jobs, every_n);
        assert_eq!(batched.len(), jobs.len());
        for (b, (label, p)) in batched.iter().zip(&jobs) {
            let s = crate::replay::replay(&drive, p, label, every_n);
            assert_eq!(b.label, s.label);
            assert!(s.samples.len() > 100, "{label}: {} samples", s.samples.len());
            assert_eq!(b.samples.len(), s.samples.len(), "{label}: samples");
            for (k, (x, y)) in b.samples.iter().zip(&s.samples).enumerate() {
                assert_eq!(x.nav, y.nav, "{label}: sample {k}");
                assert_eq!(x.pos_std_ned_m, y.pos_std_ned_m, "{label}: sample {k} σ");
                assert_eq!(x.rpy_std_rad, y.rpy_std_rad, "{label}: sample {k} attitude σ");
                assert_eq!(x.accel_scale, y.accel_scale, "{label}: sample {k} IMU errors");
            }
            assert_eq!(b.nis.len(), s.nis.len(), "{label}: NIS events");
            for (x, y) in b.nis.iter().zip(&s.nis) {
                assert_eq!((x.t_s, x.kind, x.nis), (y.t_s, y.kind, y.nis), "{label}: NIS event");
            }
            let (worst, d) = compare(0, &b.metrics, &s.metrics);
            assert!(worst == 0.0 && d == 0.0, "{label}: metrics differ by {worst:e}, final position by {d:e} m");
        }
    }
}
