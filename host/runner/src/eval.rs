//! `egi eval`: a navigation result against a reference, in the layout of the paper's
//! Tables 4-6 (mean, max, std, RMSE of 2D/3D position and velocity errors; roll, pitch,
//! heading errors with the heading wrapped).

use egi_kernels::earth::ned_offset_m;
use egi_kernels::rot::wrap_pi;
use egi_kernels::NavState;
use serde::{Deserialize, Serialize};

use egi_drive_io::truth::TruthCursor;

/// Mean, max, std and RMSE of one error quantity. Signed quantities (attitude) report the
/// signed mean and the max of |e| with its sign, as the paper's tables do.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    pub mean: f64,
    pub max: f64,
    pub std: f64,
    pub rmse: f64,
    /// 95th percentile of |e|.
    pub p95: f64,
}

impl Stats {
    pub fn from_values(v: &[f64]) -> Stats {
        if v.is_empty() {
            return Stats { mean: f64::NAN, max: f64::NAN, std: f64::NAN, rmse: f64::NAN, p95: f64::NAN };
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
        let rmse = (v.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
        let max = v.iter().copied().fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
        let mut a: Vec<f64> = v.iter().map(|x| x.abs()).collect();
        a.sort_by(|x, y| x.total_cmp(y));
        let p95 = a[((0.95 * n).ceil() as usize).clamp(1, a.len()) - 1];
        Stats { mean, max, std: var.sqrt(), rmse, p95 }
    }
}

/// The whole report; field names are the JSON keys of `egi eval --json`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    pub position_2d_m: Stats,
    pub position_3d_m: Stats,
    pub velocity_2d_m_s: Stats,
    pub velocity_3d_m_s: Stats,
    pub roll_deg: Stats,
    pub pitch_deg: Stats,
    pub heading_deg: Stats,
    /// Epochs compared, and epochs of the result outside the reference (not compared).
    pub epochs: usize,
    pub epochs_outside_truth: usize,
}

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("no epoch of the result lies inside the reference's time span ({result_span}, reference {truth_span})")]
    NoOverlap { result_span: String, truth_span: String },
}

/// Compare `result` with `truth` (truth interpolated to the result's epochs).
pub fn evaluate(result: &[NavState], truth: &[NavState]) -> Result<EvalReport, EvalError> {
    let mut cur = TruthCursor::new(truth, 1.5);
    let (mut p2, mut p3, mut v2, mut v3, mut r, mut p, mut hd) =
        (vec![], vec![], vec![], vec![], vec![], vec![], vec![]);
    let mut outside = 0;
    for s in result {
        let Some(t) = cur.at(s.t_s) else {
            outside += 1;
            continue;
        };
        let d = ned_offset_m(t.lat_rad, t.lon_rad, t.h_m, s.lat_rad, s.lon_rad, s.h_m);
        p2.push(d.x.hypot(d.y));
        p3.push(d.norm());
        let dv: Vec<f64> = (0..3).map(|i| s.vel_ned_m_s[i] - t.vel_ned_m_s[i]).collect();
        v2.push(dv[0].hypot(dv[1]));
        v3.push((dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2]).sqrt());
        r.push(wrap_pi(s.rpy_rad[0] - t.rpy_rad[0]).to_degrees());
        p.push(wrap_pi(s.rpy_rad[1] - t.rpy_rad[1]).to_degrees());
        hd.push(wrap_pi(s.rpy_rad[2] - t.rpy_rad[2]).to_degrees());
    }
    if p2.is_empty() {
        let span = |v: &[NavState]| {
            v.first().map(|a| format!("{:.3}..{:.3} s", a.t_s, v[v.len() - 1].t_s)).unwrap_or("empty".into())
        };
        return Err(EvalError::NoOverlap { result_span: span(result), truth_span: span(truth) });
    }
    Ok(EvalReport {
        position_2d_m: Stats::from_values(&p2),
        position_3d_m: Stats::from_values(&p3),
        velocity_2d_m_s: Stats::from_values(&v2),
        velocity_3d_m_s: Stats::from_values(&v3),
        roll_deg: Stats::from_values(&r),
        pitch_deg: Stats::from_values(&p),
        heading_deg: Stats::from_values(&hd),
        epochs: p2.len(),
        epochs_outside_truth: outside,
    })
}

impl EvalReport {
    /// The paper's table layout (Tables 4-6), plus the 95th percentile.
    pub fn to_table(&self) -> String {
        let mut s = String::new();
        let row = |s: &mut String, name: &str, a: &Stats, b: &Stats, f: fn(&Stats) -> f64| {
            s.push_str(&format!("{name:<12}{:>10.3}{:>10.3}\n", f(a), f(b)));
        };
        for (title, a, b) in [
            ("Position (m)", &self.position_2d_m, &self.position_3d_m),
            ("Velocity (m/s)", &self.velocity_2d_m_s, &self.velocity_3d_m_s),
        ] {
            s.push_str(&format!("{title}\n{:<12}{:>10}{:>10}\n", "Error", "2D", "3D"));
            row(&mut s, "Mean", a, b, |x| x.mean);
            row(&mut s, "Max", a, b, |x| x.max);
            row(&mut s, "Std", a, b, |x| x.std);
            row(&mut s, "RMSE", a, b, |x| x.rmse);
            row(&mut s, "95%", a, b, |x| x.p95);
        }
        s.push_str(&format!("Attitude (degree)\n{:<12}{:>10}{:>10}{:>10}\n", "Error", "Roll", "Pitch", "Heading"));
        for (name, f) in [
            ("Mean", (|x: &Stats| x.mean) as fn(&Stats) -> f64),
            ("Max", |x| x.max),
            ("Std", |x| x.std),
            ("RMSE", |x| x.rmse),
            ("95%", |x| x.p95),
        ] {
            s.push_str(&format!(
                "{name:<12}{:>10.4}{:>10.4}{:>10.4}\n",
                f(&self.roll_deg),
                f(&self.pitch_deg),
                f(&self.heading_deg)
            ));
        }
        s.push_str(&format!(
            "({} epochs compared, {} outside the reference)\n",
            self.epochs, self.epochs_outside_truth
        ));
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn stats_of_known_values() {
        let s = Stats::from_values(&[3.0, -4.0]);
        assert_eq!(s.mean, -0.5);
        assert_eq!(s.max, -4.0);
        assert!((s.rmse - 12.5f64.sqrt()).abs() < 1e-12);
        assert!((s.std - 3.5).abs() < 1e-12);
    }
    #[test]
    fn heading_error_is_wrapped() {
        let a = NavState {
            t_s: 0.0,
            lat_rad: 0.5,
            lon_rad: 1.0,
            h_m: 0.0,
            vel_ned_m_s: [0.0; 3],
            rpy_rad: [0.0, 0.0, 3.1],
        };
        let mut b = a;
        b.rpy_rad[2] = -3.1;
        let mut b2 = b;
        b2.t_s = 1.0;
        let mut a2 = a;
        a2.t_s = 1.0;
        let r = evaluate(&[a, a2], &[b, b2]).unwrap();
        assert!((r.heading_deg.rmse - (2.0 * std::f64::consts::PI - 6.2).to_degrees()).abs() < 1e-9);
    }
}
