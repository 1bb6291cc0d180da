//! The paper's evaluation beyond Tables 4-5: accuracy classes (Figure 1: which road ≤ 5 m,
//! which lane ≤ 1.5 m, where in lane ≤ 1.0 m, active control ≤ 0.1 m) by RMS, 95th
//! percentile and maximum, and the GNSS-outage check of §4.3 (Table 6): the largest horizontal
//! and 3D errors inside an outage against the gyro-bias drift bound of eq. 15,
//!
//! E(t) = 1/6 · g · b_g · t³   (b_g in rad/s, t the time since the outage began),
//!
//! and the error drift per distance travelled and per time.

use egi_kernels::earth::{ned_offset_m, G0_M_S2};
use egi_kernels::NavState;
use serde::{Deserialize, Serialize};

use egi_drive_io::truth::TruthCursor;
use egi_runner::eval::{EvalReport, Stats};

/// Accuracy classes of the paper's Figure 1, best first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AccuracyClass {
    ActiveControl,
    WhereInLane,
    WhichLane,
    WhichRoad,
    /// Worse than 5 m.
    None,
}

impl AccuracyClass {
    /// Upper limits, m.
    pub const LIMITS_M: [(AccuracyClass, f64); 4] = [
        (AccuracyClass::ActiveControl, 0.1),
        (AccuracyClass::WhereInLane, 1.0),
        (AccuracyClass::WhichLane, 1.5),
        (AccuracyClass::WhichRoad, 5.0),
    ];
    /// The best class whose limit the error meets (NaN: `None`).
    pub fn of(err_m: f64) -> AccuracyClass {
        Self::LIMITS_M.iter().find(|(_, lim)| err_m.abs() <= *lim).map(|x| x.0).unwrap_or(AccuracyClass::None)
    }
    pub fn name(self) -> &'static str {
        match self {
            AccuracyClass::ActiveControl => "active control (≤ 0.1 m)",
            AccuracyClass::WhereInLane => "where in lane (≤ 1.0 m)",
            AccuracyClass::WhichLane => "which lane (≤ 1.5 m)",
            AccuracyClass::WhichRoad => "which road (≤ 5 m)",
            AccuracyClass::None => "none (> 5 m)",
        }
    }
}

/// Class of one position-error statistic by RMS, 95 % and max.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClassBy {
    pub rms: AccuracyClass,
    pub p95: AccuracyClass,
    pub max: AccuracyClass,
}

impl ClassBy {
    pub fn of(s: &Stats) -> ClassBy {
        ClassBy { rms: AccuracyClass::of(s.rmse), p95: AccuracyClass::of(s.p95), max: AccuracyClass::of(s.max) }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClassReport {
    pub horizontal: ClassBy,
    pub three_d: ClassBy,
}

pub fn classify(r: &EvalReport) -> ClassReport {
    ClassReport { horizontal: ClassBy::of(&r.position_2d_m), three_d: ClassBy::of(&r.position_3d_m) }
}

impl ClassReport {
    pub fn to_table(&self, r: &EvalReport) -> String {
        let mut s = format!(
            "Accuracy class (paper Figure 1)\n{:<8}{:>10}  {:<26}{:>10}  {:<26}\n",
            "by", "2D (m)", "2D class", "3D (m)", "3D class"
        );
        for (name, a, b, ca, cb) in [
            ("RMS", r.position_2d_m.rmse, r.position_3d_m.rmse, self.horizontal.rms, self.three_d.rms),
            ("95%", r.position_2d_m.p95, r.position_3d_m.p95, self.horizontal.p95, self.three_d.p95),
            ("Max", r.position_2d_m.max, r.position_3d_m.max, self.horizontal.max, self.three_d.max),
        ] {
            s.push_str(&format!("{name:<8}{a:>10.3}  {:<26}{b:>10.3}  {:<26}\n", ca.name(), cb.name()));
        }
        s
    }
}

/// The eq. 15 bound after `t_s` seconds without GNSS for a gyro bias `b_g_rad_s`.
pub fn eq15_bound_m(b_g_rad_s: f64, t_s: f64) -> f64 {
    G0_M_S2 * b_g_rad_s.abs() * t_s.powi(3) / 6.0
}

#[derive(Debug, thiserror::Error)]
pub enum OutageError {
    #[error("outage interval [{start_s:.3}, {end_s:.3}] s is empty or not finite")]
    BadInterval { start_s: f64, end_s: f64 },
    #[error("no epoch of the result inside the outage [{start_s:.3}, {end_s:.3}] s has a reference to compare with")]
    NoEpochs { start_s: f64, end_s: f64 },
    #[error("invalid gyro bias {0} rad/s for the eq. 15 bound")]
    BadBias(f64),
}

/// The Table 6 check of one outage.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutageCheck {
    pub start_s: f64,
    pub end_s: f64,
    pub duration_s: f64,
    /// Distance travelled in the outage (reference trajectory), m.
    pub distance_m: f64,
    pub max_horizontal_m: f64,
    pub max_3d_m: f64,
    /// Errors at the start of the outage (what the filter carried in), m.
    pub start_horizontal_m: f64,
    pub b_g_rad_s: f64,
    /// eq. 15 at the outage's duration, m.
    pub bound_m: f64,
    /// Largest error growth over eq. 15 at the same elapsed time, max_t (e_h(t) − e_h(t0) − E(t − t0)), m.
    /// Negative: the growth stayed under the bound throughout.
    pub worst_excess_horizontal_m: f64,
    /// max horizontal error / distance (Table 6's "error drift"), %.
    pub drift_percent_of_distance: f64,
    /// max horizontal error / duration, cm/s.
    pub drift_cm_s: f64,
    /// Horizontal maximum within eq. 15 (the bound is a horizontal, gyro-bias theory).
    pub within_bound: bool,
    /// 3D maximum within eq. 15 (the paper's Table 6 also compares it; the vertical channel
    /// of a free inertial solution drifts for reasons eq. 15 does not model).
    pub within_bound_3d: bool,
    /// (t since outage start s, horizontal error m, 3D error m, bound m), every epoch compared.
    pub series: Vec<[f64; 4]>,
}

/// Compare `result` with `truth` inside `[start_s, end_s]`.
pub fn outage_check(
    result: &[NavState],
    truth: &[NavState],
    interval_s: [f64; 2],
    b_g_rad_s: f64,
) -> Result<OutageCheck, OutageError> {
    let [start_s, end_s] = interval_s;
    if !(start_s.is_finite() && end_s.is_finite() && end_s > start_s) {
        return Err(OutageError::BadInterval { start_s, end_s });
    }
    if !b_g_rad_s.is_finite() || b_g_rad_s < 0.0 {
        return Err(OutageError::BadBias(b_g_rad_s));
    }
    let mut cur = TruthCursor::new(truth, 1.5);
    let mut series = Vec::new();
    let mut prev_truth: Option<NavState> = None;
    let mut distance_m = 0.0;
    for s in result.iter().filter(|s| s.t_s >= start_s && s.t_s <= end_s) {
        let Some(t) = cur.at(s.t_s) else { continue };
        let d = ned_offset_m(t.lat_rad, t.lon_rad, t.h_m, s.lat_rad, s.lon_rad, s.h_m);
        if let Some(p) = prev_truth {
            distance_m += ned_offset_m(p.lat_rad, p.lon_rad, p.h_m, t.lat_rad, t.lon_rad, t.h_m).norm();
        }
        prev_truth = Some(t);
        let el = s.t_s - start_s;
        series.push([el, d.x.hypot(d.y), d.norm(), eq15_bound_m(b_g_rad_s, el)]);
    }
    if series.is_empty() {
        return Err(OutageError::NoEpochs { start_s, end_s });
    }
    let max_h = series.iter().map(|x| x[1]).fold(0.0, f64::max);
    let max_3d = series.iter().map(|x| x[2]).fold(0.0, f64::max);
    let e0 = series[0][1];
    let duration_s = end_s - start_s;
    let bound_m = eq15_bound_m(b_g_rad_s, duration_s);
    let worst = series.iter().map(|x| x[1] - e0 - x[3]).fold(f64::NEG_INFINITY, f64::max);
    Ok(OutageCheck {
        start_s,
        end_s,
        duration_s,
        distance_m,
        max_horizontal_m: max_h,
        max_3d_m: max_3d,
        start_horizontal_m: e0,
        b_g_rad_s,
        bound_m,
        worst_excess_horizontal_m: worst,
        drift_percent_of_distance: if distance_m > 0.0 { 100.0 * max_h / distance_m } else { f64::NAN },
        drift_cm_s: 100.0 * max_h / duration_s,
        within_bound: max_h <= bound_m,
        within_bound_3d: max_3d <= bound_m,
        series,
    })
}

impl OutageCheck {
    /// Table 6 layout.
    pub fn to_table(&self) -> String {
        format!(
            "GNSS outage {:.1}..{:.1} s ({:.1} s, {:.0} m travelled), b_g = {:.4} deg/h\n\
             {:<34}{:>10.3}\n{:<34}{:>10.3}\n{:<34}{:>10.3}\n{:<34}{:>10.3}\n{:<34}{:>10.3}\n{:<34}{:>10.4}\n{:<34}{:>10}\n{:<34}{:>10}\n",
            self.start_s,
            self.end_s,
            self.duration_s,
            self.distance_m,
            self.b_g_rad_s.to_degrees() * 3600.0,
            "Theoretical maximum (eq. 15) (m)",
            self.bound_m,
            "Horizontal maximum error (m)",
            self.max_horizontal_m,
            "3D maximum error (m)",
            self.max_3d_m,
            "Error at outage start (m)",
            self.start_horizontal_m,
            "Drift per time (cm/s)",
            self.drift_cm_s,
            "Drift per distance (%)",
            self.drift_percent_of_distance,
            "Horizontal within eq. 15",
            if self.within_bound { "yes" } else { "NO" },
            "3D within eq. 15",
            if self.within_bound_3d { "yes" } else { "NO" }
        )
    }
}

/// Horizontal and 3D position error per epoch of `result` (t s, e_h m, e_3d m).
pub fn error_series(result: &[NavState], truth: &[NavState]) -> Vec<[f64; 3]> {
    let mut cur = TruthCursor::new(truth, 1.5);
    result
        .iter()
        .filter_map(|s| {
            let t = cur.at(s.t_s)?;
            let d = ned_offset_m(t.lat_rad, t.lon_rad, t.h_m, s.lat_rad, s.lon_rad, s.h_m);
            Some([s.t_s, d.x.hypot(d.y), d.norm()])
        })
        .collect()
}

/// A Markdown report: Tables 4-6, the accuracy class, each outage against eq. 15, and the
/// SVG plots it links to (returned as (file name, SVG text) for the caller to write beside it).
pub fn markdown_report(
    title: &str,
    eval: &EvalReport,
    class: &ClassReport,
    outages: &[OutageCheck],
    errors: &[[f64; 3]],
) -> (String, Vec<(String, String)>) {
    let mut md = format!(
        "# {title}\n\n## Accuracy (paper Tables 4-5, with the 95th percentile)\n\n```\n{}```\n\n",
        eval.to_table()
    );
    md.push_str(&format!("## Accuracy class (paper Figure 1)\n\n```\n{}```\n\n", class.to_table(eval)));
    let mut plots = Vec::new();
    if let Some(first) = errors.first() {
        let t0 = first[0];
        let h: Vec<(f64, f64)> = errors.iter().map(|e| (e[0] - t0, e[1])).collect();
        let d3: Vec<(f64, f64)> = errors.iter().map(|e| (e[0] - t0, e[2])).collect();
        let svg = super::svg_plot(
            "position error",
            &[("horizontal", h), ("3D", d3)],
            false,
            false,
            &format!("t − {t0:.1} s"),
            "error (m)",
        );
        plots.push(("error-vs-time.svg".to_string(), svg));
        md.push_str("![position error versus time](error-vs-time.svg)\n\n");
    }
    for (k, o) in outages.iter().enumerate() {
        md.push_str(&format!("## GNSS outage {} (paper Table 6, eq. 15)\n\n```\n{}```\n\n", k + 1, o.to_table()));
        let series = [
            ("horizontal", o.series.iter().map(|x| (x[0], x[1])).collect()),
            ("3D", o.series.iter().map(|x| (x[0], x[2])).collect()),
            ("eq. 15", o.series.iter().map(|x| (x[0], x[3])).collect()),
        ];
        let name = format!("outage-{}.svg", k + 1);
        plots.push((
            name.clone(),
            super::svg_plot(
                &format!("outage {}: error vs eq. 15", k + 1),
                &series,
                false,
                false,
                "time in outage (s)",
                "error (m)",
            ),
        ));
        md.push_str(&format!("![outage {} against eq. 15]({name})\n\n", k + 1));
    }
    (md, plots)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_and_bound() {
        assert_eq!(AccuracyClass::of(0.05), AccuracyClass::ActiveControl);
        assert_eq!(AccuracyClass::of(0.1), AccuracyClass::ActiveControl);
        assert_eq!(AccuracyClass::of(0.5), AccuracyClass::WhereInLane);
        assert_eq!(AccuracyClass::of(1.2), AccuracyClass::WhichLane);
        assert_eq!(AccuracyClass::of(4.0), AccuracyClass::WhichRoad);
        assert_eq!(AccuracyClass::of(6.0), AccuracyClass::None);
        assert_eq!(AccuracyClass::of(f64::NAN), AccuracyClass::None);
        // 0.005 °/h over 215 s
        let b = 0.005f64.to_radians() / 3600.0;
        let e = eq15_bound_m(b, 215.0);
        assert!((e - G0_M_S2 * b * 215f64.powi(3) / 6.0).abs() < 1e-12 && e > 0.3 && e < 0.5, "{e}");
        assert!(matches!(outage_check(&[], &[], [5.0, 1.0], b), Err(OutageError::BadInterval { .. })));
        assert!(matches!(outage_check(&[], &[], [0.0, 1.0], b), Err(OutageError::NoEpochs { .. })));
    }

    /// Run the filter over the simulated tunnel drive (215 s outage) as `egi run` would after
    /// the calibration steps: noise from the Allan analysis of an hour of static data
    /// (unresolved terms from the data sheet), IMU delay as `egi sync` measures it; then check
    /// class and eq. 15. The data-sheet configuration alone is run for comparison.
    #[test]
    fn tunnel_scenario_class_and_eq15() {
        use egi_datasets::sim::{simulate, SimSpec};
        use egi_runner::run::{run_instance, PreparedDrive, RunOptions};
        // without the car's vibration: the simulated reference IMU that `egi sync` compares with
        // carries none (with it the delay reads 9.5 ms for the true 7.3)
        let mut tunnel = SimSpec::preset("tunnel");
        tunnel.vibration = Some("none".into());
        let drive = simulate(&tunnel).unwrap();
        let spec_sheet = egi_drive_io::load::spec_sheet_params("imu1000-spec", drive.meta.lever_arm_body_m.unwrap());
        let mut st = SimSpec::preset("static");
        st.duration_override_s = Some(3600.0);
        let allan = super::super::allan::analyse(&simulate(&st).unwrap().imu, &Default::default()).unwrap();
        let mut base = allan.to_config(&spec_sheet).to_params().unwrap();
        let sync = super::super::sync::estimate_delay_drive(&drive, &Default::default()).unwrap();
        eprintln!("{}", sync.to_text());
        assert!((sync.delay_ms - 7.3).abs() < 0.2, "{}", sync.delay_ms);
        base.imu_time_offset_s = sync.delay_ms * 1e-3;
        let run = |p: &egi_kernels::FilterParams| {
            let prep = PreparedDrive::new(&drive, p, &egi_runner::run::InitSpec::Auto(Default::default())).unwrap();
            let mut navs = Vec::new();
            let mut k = 0usize;
            let m = run_instance(&prep, p, &RunOptions::default(), &mut |f| {
                k += 1;
                if k == 20 {
                    k = 0;
                    navs.push(f.nav_state());
                }
            });
            assert!(m.diverged.is_none(), "{:?}", m.diverged);
            navs
        };
        let b_g = 0.005f64.to_radians() / 3600.0;
        let iv = drive.meta.gnss_outages_s[0];
        let mut sheet = spec_sheet;
        sheet.imu_time_offset_s = base.imu_time_offset_s;
        let sheet_navs = run(&sheet);
        let so = outage_check(&sheet_navs, &drive.truth, iv, b_g).unwrap();
        eprintln!("data-sheet configuration:\n{}", so.to_table());
        let navs = run(&base);
        let rep = egi_runner::eval::evaluate(&navs, &drive.truth).unwrap();
        let cls = classify(&rep);
        eprintln!("{}{}", rep.to_table(), cls.to_table(&rep));
        assert_eq!(drive.meta.gnss_outages_s.len(), 1);
        // eq. 15 with the data-sheet gyro bias instability, as the paper's Table 6 uses
        let o = outage_check(&navs, &drive.truth, iv, b_g).unwrap();
        eprintln!("{}", o.to_table());
        // GNSS-aided open sky with one 215 s outage: the RMS is at least "which lane"
        assert!(cls.horizontal.rms <= AccuracyClass::WhichLane, "{:?}", cls.horizontal);
        assert!((iv[1] - iv[0] - 215.0).abs() < 5.0, "outage {iv:?}");
        assert!(o.distance_m > 4000.0 && o.distance_m < 6000.0, "{}", o.distance_m);
        assert!(o.max_horizontal_m > 0.0 && o.max_3d_m >= o.max_horizontal_m);
        assert!(
            o.within_bound,
            "max horizontal {:.3} m, 3D {:.3} m, bound {:.3} m",
            o.max_horizontal_m, o.max_3d_m, o.bound_m
        );
        let (md, plots) =
            markdown_report("tunnel", &rep, &cls, std::slice::from_ref(&o), &error_series(&navs, &drive.truth));
        assert!(md.contains("Accuracy class") && md.contains("outage-1.svg") && plots.len() == 2);
        // the data-sheet configuration (accelerometer bias σ 1000 µg with τ 100 s) drifts far
        // beyond it: the check discriminates
        assert!(
            !so.within_bound && so.max_horizontal_m > 3.0 * o.max_horizontal_m,
            "{} vs {}",
            so.max_horizontal_m,
            o.max_horizontal_m
        );
    }
}
