//! A candidate's metrics from its smoothed solution (`egi tune --smoothed`): the same error
//! sums against truth as the forward scoring (`run::run_instance`: the IMU decimation, the GNSS
//! epochs, the 3D error bound), the artificial-outage drift at the withheld fixes, all taken
//! from the smoothed trajectory; the innovation statistics, step count and final state are the
//! forward pass's (a smoother has no innovations of its own).

use egi_kernels::earth::ned_offset_m;
use egi_kernels::mech::NavNominal;
use egi_kernels::metrics::{BlockRun, CandidateMetrics, Divergence, DivergenceReason};
use egi_kernels::updates::antenna_position;
use egi_kernels::FilterParams;
use nalgebra::Vector3;

use crate::run::{add_truth_errors, truth_errors, PreparedDrive, RunOptions};
use crate::smooth::{smooth, tag, SmoothError, SmoothOptions};
use egi_drive_io::truth::TruthCursor;

/// Score `params` on `drive` by its smoothed solution, sampled as `run` samples the forward
/// one (`eval_every_n`, GNSS epochs, `outage`, `error_bound_m`, `max_steps`).
///
/// A forward pass that diverges, or a backward pass that meets a non-finite adjoint or a
/// smoothed covariance that is not positive definite, is the candidate's divergence (in
/// `CandidateMetrics::diverged`), not an error; the errors are a drive without GNSS to smooth
/// with and a re-run that is not the forward pass ([`SmoothError::Recompute`], a bug).
pub fn smoothed_metrics(
    drive: &PreparedDrive,
    params: &FilterParams,
    run: &RunOptions,
) -> Result<CandidateMetrics, SmoothError> {
    let opts = SmoothOptions {
        // no decimation (0): only the GNSS epochs (a count never reaches usize::MAX)
        every_n: if run.eval_every_n == 0 { usize::MAX } else { run.eval_every_n },
        segment_s: SmoothOptions::default().segment_s,
        max_steps: run.max_steps,
        outage: run.outage,
        scoring_epochs: true,
    };
    let s = match smooth(drive, params, &opts) {
        Ok(s) => s,
        Err(SmoothError::ForwardDiverged { reason, t_s, step }) => {
            let diverged = Some(Divergence { step, t_s, reason });
            return Ok(CandidateMetrics { steps: step, diverged, ..CandidateMetrics::default() });
        }
        Err(SmoothError::Backward { t_s, reason, .. }) => {
            let diverged = Some(Divergence { step: 0, t_s, reason });
            return Ok(CandidateMetrics { diverged, ..CandidateMetrics::default() });
        }
        Err(e) => return Err(e),
    };
    let mut m = CandidateMetrics::default();
    let mut truth = TruthCursor::new(&drive.truth, 1.0);
    let lever = Vector3::from(params.lever_arm_body_m);
    let antenna = |p: &crate::smooth::TrajPoint| antenna_position(&NavNominal::from_nav_state(&p.nav), &lever);
    let mut before: Option<(f64, (f64, f64, f64))> = None;
    // the largest drift over the open window's withheld fixes so far
    let mut window_max = 0.0f64;
    let mut block = BlockRun::default();
    for ep in &s.scoring_epochs {
        let t = ep.point.nav.t_s;
        if ep.tags & tag::BEFORE_WITHHELD != 0 {
            before = Some((t, antenna(&ep.point)));
        }
        if let (true, Some(fix)) = (ep.tags & (tag::AT_WITHHELD | tag::AT_WITHHELD_MID) != 0, ep.withheld) {
            // the smoothed antenna position interpolated to the fix's time between the steps
            // on either side of it
            let ant = antenna(&ep.point);
            let (la, lo, h) = match before.take() {
                Some((tp, (a, b, c))) if t > tp => {
                    let w = ((fix.t_s - tp) / (t - tp)).clamp(0.0, 1.0);
                    (a + w * (ant.0 - a), b + w * (ant.1 - b), c + w * (ant.2 - c))
                }
                _ => ant,
            };
            let d = ned_offset_m(fix.lat_rad, fix.lon_rad, fix.h_m, la, lo, h);
            let e = d.x.hypot(d.y);
            window_max = window_max.max(e);
            if ep.tags & tag::AT_WITHHELD != 0 {
                // the window's last fix: its end drift and its maximum
                m.outage_drift_2d_m.add(e);
                m.outage_max_2d_m.add(window_max);
                m.outage_spread.add(window_max, e);
                window_max = 0.0;
            }
        }
        let decimated = ep.tags & tag::DECIMATED != 0;
        let epoch = ep.tags & tag::GNSS_EPOCH != 0;
        if decimated || epoch {
            if let Some(tr) = truth.at(t) {
                let e = truth_errors(&ep.point.nav, &tr);
                let bound_hit = e[1].is_nan() || e[1] > run.error_bound_m;
                let blocks = run.truth_blocks.as_ref().map(|b| (b, &mut block));
                add_truth_errors(&mut m, t, &e, (decimated, epoch, bound_hit), blocks);
                if bound_hit {
                    m.diverged = Some(Divergence { step: 0, t_s: t, reason: DivergenceReason::ErrorBound });
                    break;
                }
            }
        }
    }
    block.close(&mut m.block_spread);
    m.steps = s.stats.imu_steps;
    let f = &s.forward_stats;
    (m.gnss, m.zupt, m.nhc, m.zihr) = (f.gnss, f.zupt, f.nhc, f.zihr);
    m.final_nav = s.forward_final;
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::evaluate;
    use crate::run::run_instance;
    use egi_kernels::outage::OutagePlan;

    fn default_drive() -> (PreparedDrive, FilterParams) {
        let d = egi_drive_io::load::default_drive(None).unwrap();
        (PreparedDrive::new(&d.drive, &d.base, &d.init).unwrap(), d.base)
    }

    /// The smoothed scores are the smoother's own accuracy at the same epochs (the 10 Hz
    /// decimation, as `egi smooth --every-n 20` evaluates it), not the forward run's (2D RMSE
    /// 0.218 m forward, 0.200 m smoothed over the default drive's first 150 s), with
    /// the forward pass's innovation statistics and the same sampling schedules.
    #[test]
    fn smoothed_scores_are_the_smoothers_accuracy_and_differ_from_the_forward_scores() {
        let (p, base) = default_drive();
        let run = RunOptions { max_steps: Some(30_000), ..RunOptions::default() };
        let sm = smoothed_metrics(&p, &base, &run).unwrap();
        let fw = run_instance(&p, &base, &run, &mut |_| {});
        assert!(sm.diverged.is_none() && fw.diverged.is_none());
        let s =
            smooth(&p, &base, &SmoothOptions { every_n: 20, max_steps: Some(30_000), ..Default::default() }).unwrap();
        let own = evaluate(&s.smoothed_navs(), &p.truth).unwrap();
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        eprintln!(
            "2D RMSE forward {:.4} m, smoothed {:.4} m (smoother's own {:.4} m); heading {:.5}° → {:.5}°",
            fw.pos_2d_m.rmse(),
            sm.pos_2d_m.rmse(),
            own.position_2d_m.rmse,
            fw.heading_rad.rmse().to_degrees(),
            sm.heading_rad.rmse().to_degrees()
        );
        assert!(rel(sm.pos_2d_m.rmse(), own.position_2d_m.rmse) < 1e-9);
        assert!(rel(sm.pos_3d_m.rmse(), own.position_3d_m.rmse) < 1e-9);
        assert!(rel(sm.heading_rad.rmse().to_degrees(), own.heading_deg.rmse) < 1e-9);
        // (the base config does not know the drive's IMU delay: its smoothed heading is worse)
        assert!(sm.pos_2d_m.rmse() < 0.95 * fw.pos_2d_m.rmse(), "smoothed {:?} forward {:?}", sm.pos_2d_m, fw.pos_2d_m);
        assert!(rel(sm.heading_rad.rmse(), fw.heading_rad.rmse()) > 0.01);
        // the same schedules: as many decimated samples and GNSS epochs as the forward scoring
        assert_eq!(sm.pos_2d_m.count, fw.pos_2d_m.count);
        assert_eq!(sm.at_gnss.pos_2d_m.count, fw.at_gnss.pos_2d_m.count);
        assert!(sm.at_gnss.pos_2d_m.rmse() < fw.at_gnss.pos_2d_m.rmse());
        // innovations, steps, final state: the forward pass's
        assert_eq!((sm.gnss, sm.zupt, sm.nhc, sm.zihr), (fw.gnss, fw.zupt, fw.nhc, fw.zihr));
        assert_eq!((sm.steps, sm.final_nav), (fw.steps, fw.final_nav));
        // time blocks split the same samples into fitted and held-out ones, forward and smoothed
        let tb = egi_kernels::metrics::TruthBlocks { start_s: p.init.nav.t_s, length_s: 10.0 };
        let blocks = RunOptions { truth_blocks: Some(tb), ..run };
        let (smb, fwb) = (smoothed_metrics(&p, &base, &blocks).unwrap(), run_instance(&p, &base, &blocks, &mut |_| {}));
        for (b, whole) in [(&smb, &sm), (&fwb, &fw)] {
            assert_eq!(b.pos_2d_m.count + b.held_out.pos_2d_m.count, whole.pos_2d_m.count);
            assert!(rel(b.pos_2d_m.sum_sq + b.held_out.pos_2d_m.sum_sq, whole.pos_2d_m.sum_sq) < 1e-9);
            assert!(b.held_out.pos_2d_m.count > 0 && b.block_spread[0].blocks >= 2 && b.block_spread[1].blocks >= 2);
            assert_eq!(b.at_gnss, whole.at_gnss, "the GNSS-epoch errors are not split");
        }
    }

    /// With artificial outages the smoothed drift is measured at the same withheld fixes as the
    /// forward one (one per window), from the smoothed trajectory, which the fixes after each
    /// window pull back: far below the forward filter's INS-only drift.
    #[test]
    fn smoothed_outage_drift_is_scored_at_the_withheld_fixes() {
        let (p, base) = default_drive();
        // 30 s windows: long enough for the forward drift to stand out of the fixes' own
        // errors (~0.2 m here; a navigation-grade IMU drifts ~0.2 m in 10 s, ~0.4 m in 20 s)
        let plan = OutagePlan { period_s: 50.0, length_s: 30.0, start_after_s: 90.0 };
        let run = RunOptions { max_steps: Some(60_000), outage: Some(plan), ..RunOptions::default() };
        let sm = smoothed_metrics(&p, &base, &run).unwrap();
        let fw = run_instance(&p, &base, &run, &mut |_| {});
        eprintln!(
            "outage drift RMS forward {:.3} m, smoothed {:.3} m",
            fw.outage_drift_2d_m.rmse(),
            sm.outage_drift_2d_m.rmse()
        );
        assert!(fw.outage_drift_2d_m.count >= 4, "{:?}", fw.outage_drift_2d_m);
        // each window's maximum too, one per window, never below its end drift
        for m in [&sm, &fw] {
            assert_eq!(m.outage_max_2d_m.count, m.outage_drift_2d_m.count);
            assert_eq!(m.outage_spread.count, m.outage_drift_2d_m.count);
            assert!(m.outage_max_2d_m.rmse() >= m.outage_drift_2d_m.rmse(), "{:?}", m.outage_max_2d_m);
        }
        eprintln!(
            "outage max drift RMS forward {:.3} m, smoothed {:.3} m",
            fw.outage_max_2d_m.rmse(),
            sm.outage_max_2d_m.rmse()
        );
        // (the maximum over a window's fixes holds the fixes' own errors, up to half a metre on
        // this drive's multipath, which no smoothing removes: below the forward one, not far)
        assert!(sm.outage_max_2d_m.rmse() < fw.outage_max_2d_m.rmse());
        assert_eq!(sm.outage_drift_2d_m.count, fw.outage_drift_2d_m.count);
        assert!(sm.outage_drift_2d_m.rmse() < 0.5 * fw.outage_drift_2d_m.rmse());
        // the withheld fixes are withheld from the smoother's forward pass too
        assert_eq!(sm.gnss, fw.gnss);
    }

    /// A forward pass that diverges is the candidate's divergence, not an error.
    #[test]
    fn a_diverging_candidate_is_scored_as_diverged() {
        let (p, mut params) = default_drive();
        params.updates.gnss_gate_chi2 = 1e-12;
        params.updates.gnss_gate_inflate = false;
        let run = RunOptions { max_steps: Some(20_000), ..RunOptions::default() };
        let m = smoothed_metrics(&p, &params, &run).unwrap();
        assert_eq!(m.diverged.map(|d| d.reason), Some(DivergenceReason::GateStorm));
    }
}
