//! Per-instance metrics accumulated while a filter runs: errors against truth, innovation
//! statistics per update type, and divergence. The same accumulator is mirrored on the GPU.

use serde::{Deserialize, Serialize};

/// Why an instance was flagged as diverged. Once flagged an instance stops updating its
/// metrics; other instances are never affected.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DivergenceReason {
    /// A NaN or infinity appeared in the state or covariance.
    NonFinite = 1,
    /// A diagonal covariance element became negative (never silently clamped).
    NegativeVariance = 2,
    /// Too many consecutive GNSS fixes rejected by the χ² gate.
    GateStorm = 3,
    /// Position error against truth beyond a sanity bound (1 km).
    ErrorBound = 4,
}

impl DivergenceReason {
    pub fn from_code(c: u32) -> Option<Self> {
        match c {
            1 => Some(Self::NonFinite),
            2 => Some(Self::NegativeVariance),
            3 => Some(Self::GateStorm),
            4 => Some(Self::ErrorBound),
            _ => None,
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            Self::NonFinite => "non-finite state or covariance",
            Self::NegativeVariance => "negative variance",
            Self::GateStorm => "gate storm (consecutive GNSS rejections)",
            Self::ErrorBound => "position error beyond 1 km",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Divergence {
    /// IMU step index at which it was detected.
    pub step: u64,
    pub t_s: f64,
    pub reason: DivergenceReason,
}

/// Innovation statistics of one update type.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct InnovationStats {
    pub count: u64,
    /// Σ νᵀ S⁻¹ ν.
    pub nis_sum: f64,
    /// Σ of the Gaussian negative log-likelihood ½(ln det(2πS) + νᵀS⁻¹ν).
    pub nll_sum: f64,
    /// Measurement dimension (for the expected NIS).
    pub dim: u32,
    /// Updates rejected by a gate (GNSS: excluded by the judgment).
    pub rejected: u64,
    /// Of `count`: applied with R inflated (GNSS: down-weighted by the judgment, or taken on
    /// the way back).
    #[serde(default)]
    pub downweighted: u64,
    /// Of `downweighted`: taken on the judgment's way back (after a run of exclusions).
    #[serde(default)]
    pub way_back: u64,
}

impl InnovationStats {
    pub fn mean_nis(&self) -> f64 {
        if self.count == 0 {
            f64::NAN
        } else {
            self.nis_sum / self.count as f64
        }
    }
}

/// Error sums of one quantity: Σe, Σe², max|e| and the count.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ErrorSums {
    pub count: u64,
    pub sum: f64,
    pub sum_sq: f64,
    pub max_abs: f64,
}

impl ErrorSums {
    #[inline]
    pub fn add(&mut self, e: f64) {
        self.count += 1;
        self.sum += e;
        self.sum_sq += e * e;
        if e.abs() > self.max_abs {
            self.max_abs = e.abs();
        }
    }
    pub fn rmse(&self) -> f64 {
        if self.count == 0 {
            f64::NAN
        } else {
            (self.sum_sq / self.count as f64).sqrt()
        }
    }
    pub fn mean(&self) -> f64 {
        if self.count == 0 {
            f64::NAN
        } else {
            self.sum / self.count as f64
        }
    }
}

/// Error sums of the navigation state against truth at one sampling schedule.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TruthErrors {
    pub pos_2d_m: ErrorSums,
    pub pos_3d_m: ErrorSums,
    pub vel_2d_m_s: ErrorSums,
    pub vel_3d_m_s: ErrorSums,
    pub roll_rad: ErrorSums,
    pub pitch_rad: ErrorSums,
    pub heading_rad: ErrorSums,
}

impl TruthErrors {
    /// Add one sample: horizontal and 3D position error norms (m), velocity error norms
    /// (m/s), roll/pitch/heading errors (rad, wrapped).
    pub fn add(&mut self, e: [f64; 7]) {
        for (s, v) in [
            &mut self.pos_2d_m,
            &mut self.pos_3d_m,
            &mut self.vel_2d_m_s,
            &mut self.vel_3d_m_s,
            &mut self.roll_rad,
            &mut self.pitch_rad,
            &mut self.heading_rad,
        ]
        .into_iter()
        .zip(e)
        {
            s.add(v);
        }
    }
}

/// Fourth-power sums of the per-window outage drifts (m⁴): with the squares' sums of
/// `CandidateMetrics::outage_max_2d_m` and `outage_drift_2d_m` they give the variance over
/// windows of the squared drift, hence the standard error of an RMS over windows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct OutageSpread {
    /// Windows added (equal to `outage_max_2d_m.count` where the sums are kept).
    pub count: u64,
    /// Σ max⁴ over the windows.
    pub max_pow4: f64,
    /// Σ end⁴ over the windows.
    pub end_pow4: f64,
}

impl OutageSpread {
    /// Add one window's maximum and end drift (m).
    #[inline]
    pub fn add(&mut self, max_m: f64, end_m: f64) {
        self.count += 1;
        self.max_pow4 += (max_m * max_m) * (max_m * max_m);
        self.end_pow4 += (end_m * end_m) * (end_m * end_m);
    }
}

/// Recording gaps in the IMU stream that a filter coasted across: how many, their total and
/// longest length (s), and the filter time at the end of the first one (s); and the dropped
/// samples (a few intervals, not a gap) it filled in (`FilterCore::dropped_fill`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GapStats {
    pub count: u64,
    pub total_s: f64,
    pub longest_s: f64,
    pub first_end_s: f64,
    #[serde(default)]
    pub filled_samples: u64,
}

/// Everything one candidate run produces. Scores are computed from it by the tuner.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CandidateMetrics {
    /// Recording gaps in the IMU stream that the filter coasted across (CPU kernels; the GPU
    /// kernels coast the same way and leave this empty).
    #[serde(default)]
    pub gaps: GapStats,
    /// Horizontal and 3D position error norms (m), vs truth.
    pub pos_2d_m: ErrorSums,
    pub pos_3d_m: ErrorSums,
    /// Horizontal and 3D velocity error norms (m/s).
    pub vel_2d_m_s: ErrorSums,
    pub vel_3d_m_s: ErrorSums,
    /// Attitude errors (rad, heading wrapped).
    pub roll_rad: ErrorSums,
    pub pitch_rad: ErrorSums,
    pub heading_rad: ErrorSums,
    /// Innovations per update type.
    pub gnss: InnovationStats,
    pub zupt: InnovationStats,
    pub nhc: InnovationStats,
    pub zihr: InnovationStats,
    /// Artificial-outage drift: horizontal error (m) at the end of each withheld window, vs the
    /// withheld GNSS fix.
    pub outage_drift_2d_m: ErrorSums,
    /// Artificial-outage drift: the largest horizontal error (m) over the withheld fixes of
    /// each window, one sample per window (what `egi run --outage-*` reports as a window's
    /// maximum). The CPU kernels fill it; the WGSL kernels leave it empty (count 0).
    #[serde(default)]
    pub outage_max_2d_m: ErrorSums,
    /// Fourth-power sums of the per-window drifts, for the spread over windows (the score's
    /// uncertainty). Filled where `outage_max_2d_m` is.
    #[serde(default)]
    pub outage_spread: OutageSpread,
    /// The same errors against truth as the fields above, sampled at the GNSS epochs instead of
    /// the IMU decimation: at the end of every IMU step that applied a GNSS fix (accepted or
    /// gated out), i.e. within one increment after the update.
    #[serde(default)]
    pub at_gnss: TruthErrors,
    pub steps: u64,
    pub diverged: Option<Divergence>,
    /// Final navigation state (for CPU/GPU agreement checks).
    pub final_nav: Option<crate::types::NavState>,
}
