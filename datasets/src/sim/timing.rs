//! The MCU/RTC/PPS time-stamping chain of the paper's §2.1.
//!
//! The RTC is set to GPS time at each PPS (integer GPS seconds) while GNSS is tracked and
//! free-runs with a frequency error of `rtc_drift_ppm` in between, and for as long as PPS is
//! lost (tunnels). The MCU stamps each IMU sample with the RTC reading plus a constant latency
//! and a white jitter: stamped = true + rtc_error(true) + delay + jitter. Samples may be dropped
//! (missing from the log) or sent twice (identical record repeated).

use rand::Rng;
use rand_chacha::ChaCha20Rng;
use rand_distr::StandardNormal;

use crate::presets::TimingModel;

/// RTC error (RTC − GPS) at true time t, s.
pub fn rtc_error_s(t: f64, pps_lost: &[[f64; 2]], drift_ppm: f64) -> f64 {
    let mut s_last = t.floor();
    for iv in pps_lost {
        if s_last >= iv[0] && s_last < iv[1] {
            s_last = iv[0].ceil() - 1.0;
        }
    }
    drift_ppm * 1e-6 * (t - s_last)
}

/// Stamping result: for each emitted record, the index of the true sample and its stamp.
pub struct Stamps {
    pub index: Vec<usize>,
    pub stamp_s: Vec<f64>,
    pub dropped: usize,
    pub duplicated: usize,
}

/// Stamp samples at true times `t_true` (the first element is the start, not a sample).
pub fn stamp(t_true: &[f64], pps_lost: &[[f64; 2]], m: &TimingModel, rng: &mut ChaCha20Rng) -> Stamps {
    let mut s = Stamps {
        index: Vec::with_capacity(t_true.len()),
        stamp_s: Vec::with_capacity(t_true.len()),
        dropped: 0,
        duplicated: 0,
    };
    for (k, &t) in t_true.iter().enumerate() {
        let jitter = if m.jitter_std_s > 0.0 { m.jitter_std_s * rng.sample::<f64, _>(StandardNormal) } else { 0.0 };
        let st = t + rtc_error_s(t, pps_lost, m.rtc_drift_ppm) + m.imu_delay_s + jitter;
        if m.p_drop > 0.0 && rng.random::<f64>() < m.p_drop {
            s.dropped += 1;
            continue;
        }
        s.index.push(k);
        s.stamp_s.push(st);
        if m.p_duplicate > 0.0 && rng.random::<f64>() < m.p_duplicate {
            s.index.push(k);
            s.stamp_s.push(st);
            s.duplicated += 1;
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn rtc_free_runs_during_pps_loss_and_resets_after() {
        let lost = [[100.5, 316.0]];
        // tracked: error only since the last PPS
        assert!((rtc_error_s(50.25, &lost, 3.0) - 3e-6 * 0.25).abs() < 1e-15);
        // lost since the PPS at 100 s
        assert!((rtc_error_s(300.0, &lost, 3.0) - 3e-6 * 200.0).abs() < 1e-12);
        // PPS back at 316 s
        assert!((rtc_error_s(316.5, &lost, 3.0) - 3e-6 * 0.5).abs() < 1e-15);
    }
}
