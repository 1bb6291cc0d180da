//! `egi inspect`: what a log or drive holds — durations, rates, gaps, GNSS outages, static
//! periods, solution types; for NovAtel logs also message counts, rejected bytes, CRC failures.

use egi_datasets::Drive;
use egi_kernels::SolutionType;
use serde::Serialize;

/// A gap in a time series.
#[derive(Clone, Debug, Serialize)]
pub struct Gap {
    pub start_s: f64,
    pub end_s: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct DriveSummary {
    pub imu_samples: usize,
    pub imu_first_s: Option<f64>,
    pub imu_last_s: Option<f64>,
    pub imu_rate_hz: f64,
    /// Intervals longer than 1.5 nominal intervals (dropped samples).
    pub imu_gaps: usize,
    pub imu_largest_gap_s: f64,
    pub imu_duplicate_stamps: usize,
    /// What one increment covers (`DriveMeta::imu_increment_span`): `sample-interval` (the
    /// filter fills dropped samples in) or `stamp-interval`.
    pub imu_increments: egi_kernels::ImuIncrementSpan,
    pub gnss_fixes: usize,
    pub gnss_rate_hz: f64,
    /// GNSS outages (gaps > 1.5 s).
    pub gnss_outages: Vec<Gap>,
    pub solution_types: std::collections::BTreeMap<String, usize>,
    /// Static periods ≥ 5 s by GNSS speed < 0.1 m/s.
    pub static_periods: Vec<Gap>,
    pub truth_epochs: usize,
    pub reference_imu_samples: usize,
    pub true_imu_delay_ms: Option<f64>,
}

pub fn summarize(d: &Drive) -> DriveSummary {
    let dts: Vec<f64> = d.imu.windows(2).map(|w| w[1].t_s - w[0].t_s).collect();
    let mut sorted: Vec<f64> = dts.iter().copied().filter(|x| *x > 0.0).collect();
    sorted.sort_by(f64::total_cmp);
    let nominal = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    let gaps: Vec<f64> = dts.iter().copied().filter(|x| nominal > 0.0 && *x > 1.5 * nominal).collect();
    let mut sol = std::collections::BTreeMap::new();
    for f in &d.gnss {
        *sol.entry(f.solution.name().to_string()).or_insert(0) += 1;
    }
    for t in SolutionType::ALL {
        sol.entry(t.name().to_string()).or_insert(0);
    }
    let mut outages = Vec::new();
    for w in d.gnss.windows(2) {
        if w[1].t_s - w[0].t_s > 1.5 {
            outages.push(Gap { start_s: w[0].t_s, end_s: w[1].t_s });
        }
    }
    let mut statics = Vec::new();
    let mut start: Option<f64> = None;
    for w in d.gnss.windows(2) {
        let dt = w[1].t_s - w[0].t_s;
        let v = egi_kernels::earth::ned_offset_m(
            w[0].lat_rad,
            w[0].lon_rad,
            w[0].h_m,
            w[1].lat_rad,
            w[1].lon_rad,
            w[1].h_m,
        )
        .norm()
            / dt.max(1e-9);
        let still = dt <= 1.5 && v < 0.1;
        match (still, start) {
            (true, None) => start = Some(w[0].t_s),
            (false, Some(s)) => {
                if w[0].t_s - s >= 5.0 {
                    statics.push(Gap { start_s: s, end_s: w[0].t_s });
                }
                start = None;
            }
            _ => {}
        }
    }
    if let (Some(s), Some(l)) = (start, d.gnss.last()) {
        if l.t_s - s >= 5.0 {
            statics.push(Gap { start_s: s, end_s: l.t_s });
        }
    }
    let span = |a: Option<f64>, b: Option<f64>, n: usize| match (a, b) {
        (Some(a), Some(b)) if b > a && n > 1 => (n - 1) as f64 / (b - a),
        _ => 0.0,
    };
    DriveSummary {
        imu_samples: d.imu.len(),
        imu_first_s: d.imu.first().map(|s| s.t_s),
        imu_last_s: d.imu.last().map(|s| s.t_s),
        imu_rate_hz: span(d.imu.first().map(|s| s.t_s), d.imu.last().map(|s| s.t_s), d.imu.len()),
        imu_gaps: gaps.len(),
        imu_largest_gap_s: gaps.iter().copied().fold(0.0, f64::max),
        imu_duplicate_stamps: dts.iter().filter(|x| **x == 0.0).count(),
        imu_increments: d.meta.imu_increment_span,
        gnss_fixes: d.gnss.len(),
        gnss_rate_hz: span(d.gnss.first().map(|s| s.t_s), d.gnss.last().map(|s| s.t_s), d.gnss.len()),
        gnss_outages: outages,
        solution_types: sol,
        static_periods: statics,
        truth_epochs: d.truth.len(),
        reference_imu_samples: d.reference_imu.as_ref().map(|r| r.samples.len()).unwrap_or(0),
        true_imu_delay_ms: d.meta.true_imu_delay_s.map(|s| s * 1e3),
    }
}

impl DriveSummary {
    pub fn to_text(&self) -> String {
        let mut s = String::new();
        let t = |x: Option<f64>| x.map(|v| format!("{v:.3}")).unwrap_or("-".into());
        s.push_str(&format!(
            "IMU: {} samples, {} .. {} s, {:.2} Hz, {} gaps (largest {:.3} s), {} duplicate stamps\n",
            self.imu_samples,
            t(self.imu_first_s),
            t(self.imu_last_s),
            self.imu_rate_hz,
            self.imu_gaps,
            self.imu_largest_gap_s,
            self.imu_duplicate_stamps
        ));
        s.push_str(match self.imu_increments {
            _ if self.imu_samples == 0 => "",
            egi_kernels::ImuIncrementSpan::SampleInterval => "IMU increments: one sample interval each (the sensor's own); the filter fills dropped samples in\n",
            _ => "IMU increments: over the interval since the previous stamp (rates × Δt); a dropped sample leaves nothing out\n",
        });
        s.push_str(&format!(
            "GNSS: {} fixes, {:.2} Hz; solution types: {}\n",
            self.gnss_fixes,
            self.gnss_rate_hz,
            self.solution_types.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", ")
        ));
        s.push_str(&format!("GNSS outages (> 1.5 s): {}\n", self.gnss_outages.len()));
        for g in self.gnss_outages.iter().take(20) {
            s.push_str(&format!("  {:.1} .. {:.1} s ({:.1} s)\n", g.start_s, g.end_s, g.end_s - g.start_s));
        }
        s.push_str(&format!("static periods (≥ 5 s): {}\n", self.static_periods.len()));
        for g in self.static_periods.iter().take(30) {
            s.push_str(&format!("  {:.1} .. {:.1} s ({:.1} s)\n", g.start_s, g.end_s, g.end_s - g.start_s));
        }
        s.push_str(&format!(
            "truth: {} epochs; reference IMU: {} samples\n",
            self.truth_epochs, self.reference_imu_samples
        ));
        if let Some(d) = self.true_imu_delay_ms {
            s.push_str(&format!("true IMU delay (simulated): {d:.3} ms\n"));
        }
        s
    }
}
