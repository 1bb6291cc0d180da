//! Calibration and checking tools of the paper's §2.2, §2.3 and §4 (issue 4):
//!
//! - [`sync`]: the time-synchronisation check of eq. 1 (cross-correlation of a reference IMU
//!   with the IMU under test, the delay below one sample, with an uncertainty);
//! - [`allan`]: Allan-variance noise identification of a static log (Table 2) and the noise
//!   block for the filter configuration;
//! - [`accuracy`]: accuracy classes of a navigation result and the GNSS-outage drift check of
//!   eq. 15 (Table 6);
//! - [`budget`]: the error budget of a GNSS outage from the filter's own covariance (which
//!   error source the horizontal drift comes from);
//! - [`scenario_accuracy`]: `egi accuracy --scenario NAME --seeds LIST`, the per-seed table
//!   of the outage checks, budgets and smoothed results;
//! - [`sensor`]: six-position accelerometer and rate-table gyro calibration (bias, scale factor).

pub mod accuracy;
pub mod allan;
pub mod budget;
pub mod gnss_sync;
pub mod scenario_accuracy;
pub mod sensor;
pub mod sync;

use egi_kernels::ImuSample;

/// Rates of a stream of increments: (time of the interval's middle, [ω; f]) with the nominal
/// period, dropping records whose stamp does not increase (duplicates, backward stamps).
/// Each increment is divided by the nominal period (the median of the stamp steps), so stamp
/// jitter does not become rate noise and a dropped sample leaves a gap, not a spike.
pub(crate) fn rates_of(samples: &[ImuSample]) -> (Vec<f64>, Vec<[f64; 6]>, f64) {
    let mut kept: Vec<&ImuSample> = Vec::with_capacity(samples.len());
    for s in samples {
        if !s.t_s.is_finite() || s.dtheta_rad.iter().chain(&s.dvel_m_s).any(|x| !x.is_finite()) {
            continue;
        }
        if kept.last().is_none_or(|p| s.t_s > p.t_s) {
            kept.push(s);
        }
    }
    let mut steps: Vec<f64> = kept.windows(2).map(|w| w[1].t_s - w[0].t_s).collect();
    if steps.is_empty() {
        return (vec![], vec![], f64::NAN);
    }
    steps.sort_by(|a, b| a.total_cmp(b));
    let dt = steps[steps.len() / 2];
    let t = kept.iter().map(|s| s.t_s - 0.5 * dt).collect();
    let r = kept
        .iter()
        .map(|s| {
            let mut v = [0.0; 6];
            for i in 0..3 {
                v[i] = s.dtheta_rad[i] / dt;
                v[i + 3] = s.dvel_m_s[i] / dt;
            }
            v
        })
        .collect();
    (t, r, dt)
}

/// Names of the six signals, in the order of [`rates_of`].
pub const AXIS_NAMES: [&str; 6] = ["gyro-x", "gyro-y", "gyro-z", "accel-x", "accel-y", "accel-z"];

/// A minimal SVG line plot (no plotting crate): `series` of (name, points), optional log axes
/// (non-positive values are skipped there), axis labels, decade or linear ticks.
pub fn svg_plot(
    title: &str,
    series: &[(&str, Vec<(f64, f64)>)],
    log_x: bool,
    log_y: bool,
    x_label: &str,
    y_label: &str,
) -> String {
    let (w, h, ml, mr, mt, mb) = (720.0, 480.0, 80.0, 150.0, 40.0, 60.0);
    let tx = |v: f64| if log_x { v.log10() } else { v };
    let ty = |v: f64| if log_y { v.log10() } else { v };
    let ok = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite() && (!log_x || p.0 > 0.0) && (!log_y || p.1 > 0.0);
    let pts: Vec<(f64, f64)> =
        series.iter().flat_map(|s| s.1.iter().filter(|p| ok(p)).map(|p| (tx(p.0), ty(p.1)))).collect();
    let mut s = format!("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n");
    s.push_str(&format!(
        "<text x=\"{}\" y=\"24\" text-anchor=\"middle\" font-size=\"14\">{}</text>\n",
        ml + (w - ml - mr) / 2.0,
        xml_escape(title)
    ));
    if pts.is_empty() {
        s.push_str("</svg>\n");
        return s;
    }
    let (mut x0, mut x1, mut y0, mut y1) = pts.iter().fold((f64::MAX, f64::MIN, f64::MAX, f64::MIN), |a, p| {
        (a.0.min(p.0), a.1.max(p.0), a.2.min(p.1), a.3.max(p.1))
    });
    if log_x {
        x0 = x0.floor();
        x1 = x1.ceil();
    }
    if log_y {
        y0 = y0.floor();
        y1 = y1.ceil();
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if y1 <= y0 {
        let d = y0.abs().max(1e-12) * 1e-3;
        y0 -= d;
        y1 += d;
    }
    let (pw, ph) = (w - ml - mr, h - mt - mb);
    let px = |x: f64| ml + (x - x0) / (x1 - x0) * pw;
    let py = |y: f64| mt + ph - (y - y0) / (y1 - y0) * ph;
    s.push_str(&format!(
        "<rect x=\"{ml}\" y=\"{mt}\" width=\"{pw}\" height=\"{ph}\" fill=\"none\" stroke=\"black\"/>\n"
    ));
    let ticks = |a: f64, b: f64, log: bool| -> Vec<f64> {
        if log {
            (a as i64..=b as i64).map(|k| k as f64).collect()
        } else {
            (0..=5).map(|k| a + (b - a) * k as f64 / 5.0).collect()
        }
    };
    let lab = |v: f64, log: bool| if log { format!("1e{}", v as i64) } else { format!("{v:.4}") };
    for t in ticks(x0, x1, log_x) {
        s.push_str(&format!("<line x1=\"{0}\" y1=\"{mt}\" x2=\"{0}\" y2=\"{1}\" stroke=\"#ddd\"/><text x=\"{0}\" y=\"{2}\" text-anchor=\"middle\">{3}</text>\n", px(t), mt + ph, mt + ph + 16.0, lab(t, log_x)));
    }
    for t in ticks(y0, y1, log_y) {
        s.push_str(&format!("<line x1=\"{ml}\" y1=\"{0}\" x2=\"{1}\" y2=\"{0}\" stroke=\"#ddd\"/><text x=\"{2}\" y=\"{3}\" text-anchor=\"end\">{4}</text>\n", py(t), ml + pw, ml - 4.0, py(t) + 4.0, lab(t, log_y)));
    }
    s.push_str(&format!(
        "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n",
        ml + pw / 2.0,
        h - 16.0,
        xml_escape(x_label)
    ));
    s.push_str(&format!(
        "<text x=\"16\" y=\"{}\" text-anchor=\"middle\" transform=\"rotate(-90 16 {})\">{}</text>\n",
        mt + ph / 2.0,
        mt + ph / 2.0,
        xml_escape(y_label)
    ));
    const COLORS: [&str; 7] = ["#000000", "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"];
    for (k, (name, p)) in series.iter().enumerate() {
        let c = COLORS[k % COLORS.len()];
        let d: Vec<String> =
            p.iter().filter(|q| ok(q)).map(|q| format!("{:.2},{:.2}", px(tx(q.0)), py(ty(q.1)))).collect();
        if d.is_empty() {
            continue;
        }
        s.push_str(&format!(
            "<polyline fill=\"none\" stroke=\"{c}\" stroke-width=\"1.5\" points=\"{}\"/>\n",
            d.join(" ")
        ));
        let ly = mt + 14.0 + 18.0 * k as f64;
        s.push_str(&format!("<line x1=\"{0}\" y1=\"{ly}\" x2=\"{1}\" y2=\"{ly}\" stroke=\"{c}\" stroke-width=\"2\"/><text x=\"{2}\" y=\"{3}\">{4}</text>\n", ml + pw + 10.0, ml + pw + 30.0, ml + pw + 36.0, ly + 4.0, xml_escape(name)));
    }
    s.push_str("</svg>\n");
    s
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}
