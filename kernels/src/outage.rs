//! Periodic artificial GNSS outages: the windows in which a run withholds its GNSS fixes, for
//! the no-truth `outage` objective. The scalar runner, the batched CPU kernel and both WGSL
//! kernels implement the same windows; the tuner passes a plan to its backends through
//! `EvalOptions`.

use serde::{Deserialize, Serialize};

/// Periodic artificial GNSS outages, for the no-truth `outage` objective.
///
/// Times are relative to the first IMU sample of the drive. Window `k` (k = 0, 1, …) covers
/// `[start_after_s + k·period_s, start_after_s + k·period_s + length_s)`; the GNSS fixes inside
/// it are withheld from the filter (INS only). At the *last withheld fix* of each window the
/// backend adds the horizontal distance between the filter's antenna position and that fix to
/// `CandidateMetrics::outage_drift_2d_m`. Windows that run past the end of the drive, or hold
/// no fix, add nothing.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutagePlan {
    pub period_s: f64,
    pub length_s: f64,
    pub start_after_s: f64,
}

impl OutagePlan {
    /// Index of the outage window that holds drive-relative time `t_rel_s`, if any.
    pub fn window_index(&self, t_rel_s: f64) -> Option<u64> {
        if t_rel_s.is_nan() || t_rel_s < self.start_after_s {
            return None;
        }
        let x = t_rel_s - self.start_after_s;
        let k = (x / self.period_s).floor();
        let into = x - k * self.period_s;
        (into < self.length_s).then_some(k as u64)
    }

    /// How many windows withhold at least one of the fixes stamped `fix_times_s` (drive time
    /// starting at `t_first_s`): the windows an outage score is made of.
    pub fn windows_with_fixes(&self, fix_times_s: impl IntoIterator<Item = f64>, t_first_s: f64) -> usize {
        let mut k: Vec<u64> = fix_times_s.into_iter().filter_map(|t| self.window_index(t - t_first_s)).collect();
        k.sort_unstable();
        k.dedup();
        k.len()
    }

    /// How many phases it takes for the windows to cover every instant from `start_after_s`
    /// on: ⌈period / length⌉ (phase `j` of `k` is the plan moved by `j·period/k`).
    pub fn phases_to_cover(&self) -> usize {
        ((self.period_s / self.length_s).ceil() as usize).max(1)
    }

    /// Phase `j` of `k`: the same windows, started `j·period/k` later.
    pub fn phase(&self, j: usize, k: usize) -> OutagePlan {
        OutagePlan { start_after_s: self.start_after_s + j as f64 * self.period_s / k.max(1) as f64, ..*self }
    }

    /// This plan without the windows that begin before drive-relative time `t_rel_s`: the same
    /// grid of windows, its start moved on by whole periods.
    pub fn from_time(&self, t_rel_s: f64) -> OutagePlan {
        let later = t_rel_s > self.start_after_s && self.period_s > 0.0;
        if !later {
            return *self;
        }
        let k = ((t_rel_s - self.start_after_s) / self.period_s).ceil();
        OutagePlan { start_after_s: self.start_after_s + k * self.period_s, ..*self }
    }

    /// Checks that the plan describes real windows; the message names the bad field.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.period_s.is_finite() && self.period_s > 0.0) {
            return Err(format!("outage.period_s must be > 0, got {}", self.period_s));
        }
        if !(self.length_s.is_finite() && self.length_s > 0.0 && self.length_s < self.period_s) {
            return Err(format!(
                "outage.length_s must be > 0 and < period_s ({}), got {}",
                self.period_s, self.length_s
            ));
        }
        if !(self.start_after_s.is_finite() && self.start_after_s >= 0.0) {
            return Err(format!("outage.start_after_s must be ≥ 0, got {}", self.start_after_s));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Windows that begin before the given time are dropped whole; the others keep their grid.
    #[test]
    fn a_plan_from_a_time_keeps_the_grid_and_drops_the_earlier_windows() {
        let o = OutagePlan { period_s: 60.0, length_s: 10.0, start_after_s: 90.0 };
        assert_eq!(o.from_time(50.0), o);
        assert_eq!(o.from_time(90.0), o);
        assert_eq!(o.from_time(90.5).start_after_s, 150.0);
        assert_eq!(o.from_time(150.0).start_after_s, 150.0);
        assert_eq!(o.from_time(151.0).start_after_s, 210.0);
        assert_eq!(o.from_time(f64::NAN), o);
        let moved = o.from_time(200.0);
        assert_eq!(moved.window_index(215.0), Some(0));
        assert_eq!(moved.window_index(155.0), None);
        assert_eq!(o.window_index(215.0), Some(2));
    }

    #[test]
    fn outage_windows() {
        let o = OutagePlan { period_s: 60.0, length_s: 10.0, start_after_s: 100.0 };
        assert_eq!(o.window_index(99.9), None);
        assert_eq!(o.window_index(100.0), Some(0));
        assert_eq!(o.window_index(109.99), Some(0));
        assert_eq!(o.window_index(110.0), None);
        assert_eq!(o.window_index(165.0), Some(1));
        assert_eq!(o.window_index(f64::NAN), None);
        assert!(o.validate().is_ok());
        let fixes = (0..400).map(|s| 1000.0 + s as f64);
        assert_eq!(o.windows_with_fixes(fixes, 1000.0), 5, "windows at 100, 160, 220, 280, 340 s");
        let bad = OutagePlan { length_s: 60.0, ..o };
        assert!(bad.validate().unwrap_err().contains("length_s"));
    }

    /// ⌈period / length⌉ phases of a plan put every instant after its start in some window
    /// (and fewer phases leave gaps).
    #[test]
    fn phases_cover_the_drive() {
        for (period_s, length_s) in [(60.0, 10.0), (40.0, 15.0), (7.0, 3.0), (60.0, 25.0)] {
            let o = OutagePlan { period_s, length_s, start_after_s: 90.0 };
            let k = o.phases_to_cover();
            assert!(k as f64 * length_s >= period_s && (k - 1) as f64 * length_s < period_s);
            let covered = |k: usize, t: f64| (0..k).any(|j| o.phase(j, k).window_index(t).is_some());
            let times: Vec<f64> = (0..200_000).map(|i| 90.0 + i as f64 * 0.013).collect();
            assert!(times.iter().all(|&t| covered(k, t)), "{k} phases of {o:?}");
            assert!(!times.iter().all(|&t| covered(k - 1, t)), "{} phases of {o:?} leave gaps", k - 1);
            assert!(!covered(k, 89.99), "nothing before start_after_s");
        }
        assert_eq!(OutagePlan { period_s: 60.0, length_s: 10.0, start_after_s: 90.0 }.phase(2, 6).start_after_s, 110.0);
    }
}
