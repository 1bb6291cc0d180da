//! Scoring a config on artificial GNSS outages the way a user checks a real drive without a
//! reference: the fixes inside each outage window are withheld from the filter and compared
//! with its antenna position at their times. Per outage: the maximum and the end horizontal
//! drift; over the drive: the RMS of the per-outage maxima (the figure the real-drive checks
//! quote) and of the end drifts (what the tuner's `outage` objective minimises, computed in
//! `run::run_instance` and in the GPU kernels alike).

use egi_kernels::earth::ned_offset_m;
use egi_kernels::outage::OutagePlan;
use egi_kernels::updates::antenna_position;
use egi_kernels::FilterParams;
use nalgebra::Vector3;
use serde::Serialize;

use crate::run::{run_instance, PreparedDrive, RunOptions};

/// One outage window.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OutageDrift {
    /// Window index of the plan.
    pub window: u64,
    /// Time of the first and last withheld fix, s.
    pub first_fix_s: f64,
    pub last_fix_s: f64,
    /// Withheld fixes compared.
    pub fixes: usize,
    /// Largest horizontal distance between the filter's antenna position and a withheld fix, m.
    pub max_m: f64,
    /// The same at the last withheld fix, m.
    pub end_m: f64,
}

/// All outages of a run, and their summary.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OutageReport {
    pub plan_period_s: f64,
    pub plan_length_s: f64,
    pub plan_start_after_s: f64,
    pub outages: Vec<OutageDrift>,
    /// RMS over the outages of the per-outage maximum horizontal drift, m.
    pub rms_max_m: f64,
    /// RMS of the drift at each outage's last withheld fix, m.
    pub rms_end_m: f64,
    /// Why the run stopped early, if it did.
    pub diverged: Option<String>,
}

/// Run `params` over `drive` with the outages of `plan` as the drive scores it
/// ([`PreparedDrive::scored_outage_plan`]: not the windows in the filter's first seconds) and
/// compare the withheld fixes.
pub fn outage_report(drive: &PreparedDrive, params: &FilterParams, plan: &OutagePlan) -> OutageReport {
    let plan = &drive.scored_outage_plan(plan);
    let withheld: Vec<(u64, egi_kernels::GnssFix)> = drive
        .gnss
        .iter()
        .filter(|f| f.t_s > drive.init.nav.t_s)
        .filter_map(|f| plan.window_index(f.t_s - drive.t_first_s).map(|k| (k, *f)))
        .collect();
    let lever = Vector3::from(params.lever_arm_body_m);
    let opts = RunOptions { outage: Some(*plan), ..RunOptions::default() };
    let mut next = 0usize;
    let mut prev: Option<(f64, (f64, f64, f64))> = None;
    let mut outages: Vec<OutageDrift> = Vec::new();
    let m = run_instance(drive, params, &opts, &mut |f| {
        let t = f.time_s();
        let ant = antenna_position(f.nominal(), &lever);
        while next < withheld.len() && withheld[next].1.t_s <= t {
            let (k, fix) = withheld[next];
            next += 1;
            let (la, lo, h) = match prev {
                Some((tp, (a, b, c))) if t > tp && fix.t_s >= tp => {
                    let w = ((fix.t_s - tp) / (t - tp)).clamp(0.0, 1.0);
                    (a + w * (ant.0 - a), b + w * (ant.1 - b), c + w * (ant.2 - c))
                }
                _ => ant,
            };
            let d = ned_offset_m(fix.lat_rad, fix.lon_rad, fix.h_m, la, lo, h);
            let e = d.x.hypot(d.y);
            match outages.last_mut() {
                Some(o) if o.window == k => {
                    o.fixes += 1;
                    o.max_m = o.max_m.max(e);
                    o.end_m = e;
                    o.last_fix_s = fix.t_s;
                }
                _ => outages.push(OutageDrift {
                    window: k,
                    first_fix_s: fix.t_s,
                    last_fix_s: fix.t_s,
                    fixes: 1,
                    max_m: e,
                    end_m: e,
                }),
            }
        }
        prev = Some((t, ant));
    });
    let rms = |v: Vec<f64>| {
        if v.is_empty() {
            f64::NAN
        } else {
            (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
        }
    };
    OutageReport {
        plan_period_s: plan.period_s,
        plan_length_s: plan.length_s,
        plan_start_after_s: plan.start_after_s,
        rms_max_m: rms(outages.iter().map(|o| o.max_m).collect()),
        rms_end_m: rms(outages.iter().map(|o| o.end_m).collect()),
        outages,
        diverged: m.diverged.map(|d| format!("{} at t = {:.3} s", d.reason.name(), d.t_s)),
    }
}

impl OutageReport {
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "GNSS outages of {} s every {} s from {} s: {} outages; per-outage maximum horizontal drift RMS {:.3} m (end-of-outage drift RMS {:.3} m)\n",
            self.plan_length_s,
            self.plan_period_s,
            self.plan_start_after_s,
            self.outages.len(),
            self.rms_max_m,
            self.rms_end_m
        );
        s.push_str("  window  first fix (s)   fixes   max drift (m)   end drift (m)\n");
        for o in &self.outages {
            s.push_str(&format!(
                "  {:>6}  {:>13.3}  {:>6}  {:>14.3}  {:>14.3}\n",
                o.window, o.first_fix_s, o.fixes, o.max_m, o.end_m
            ));
        }
        if let Some(d) = &self.diverged {
            s.push_str(&format!("  the run diverged: {d}\n"));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// With the outage windows, the per-outage maximum is at least the end drift of every
    /// outage, every window of the plan that holds fixes is reported, and the end-drift RMS
    /// and the per-outage maximum RMS are the ones `run_instance` accumulates for the tuner
    /// (`outage-end` and `outage`): both interpolate the antenna between the two steps around
    /// each fix (the tuner's end drift, shared with the batched and GPU kernels, once used a
    /// step from the previous window instead).
    #[test]
    fn per_outage_maxima_bound_the_end_drift_that_the_tuner_scores() {
        let ld = egi_drive_io::load::scenario_drive("open-sky", Some(4)).expect("simulate");
        let p = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).expect("prepare");
        let plan = OutagePlan { period_s: 40.0, length_s: 15.0, start_after_s: 60.0 };
        let r = outage_report(&p, &ld.base, &plan);
        assert!(r.outages.len() >= 5, "{}", r.to_text());
        for o in &r.outages {
            assert!(o.max_m >= o.end_m && o.fixes >= 10, "{o:?}");
        }
        // the report scores the plan as a tuner batch does
        let opts = RunOptions { outage: Some(p.scored_outage_plan(&plan)), ..RunOptions::default() };
        let m = run_instance(&p, &ld.base, &opts, &mut |_| {});
        let end = m.outage_drift_2d_m.rmse();
        eprintln!("end drift RMS: tuner {end} m, report {} m", r.rms_end_m);
        assert!((end - r.rms_end_m).abs() <= 1e-9 * end.max(0.01), "tuner {end} vs report {}", r.rms_end_m);
        // the tuner's `outage` objective is the report's per-outage maximum, window for window
        // (the run scores the windows it closes: all of the report's but a last one cut short
        // by the drive's end)
        let n = m.outage_max_2d_m.count as usize;
        assert!(n == r.outages.len() || n + 1 == r.outages.len(), "{n} windows vs {}", r.outages.len());
        let closed = &r.outages[..n];
        let rms_max = (closed.iter().map(|o| o.max_m * o.max_m).sum::<f64>() / closed.len() as f64).sqrt();
        let max = m.outage_max_2d_m.rmse();
        eprintln!("maximum drift RMS: tuner {max} m, report {rms_max} m");
        assert!((max - rms_max).abs() <= 1e-12 * max, "tuner {max} vs report {rms_max}");
        assert!(max >= end);
    }
}
