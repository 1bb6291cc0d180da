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
    /// Of `rejected`: excluded on the judgment's fault track (a step in the fixes).
    #[serde(default)]
    pub fault_track: u64,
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

fn block_spread_is_empty(s: &[BlockSpread; 2]) -> bool {
    s[0].blocks == 0 && s[1].blocks == 0
}

impl TruthErrors {
    /// Whether no sample was added.
    pub fn is_empty(&self) -> bool {
        self.pos_2d_m.count == 0
    }

    /// The sums as an array, in [`TruthErrors::add`]'s order.
    pub fn sums(&self) -> [&ErrorSums; 7] {
        [
            &self.pos_2d_m,
            &self.pos_3d_m,
            &self.vel_2d_m_s,
            &self.vel_3d_m_s,
            &self.roll_rad,
            &self.pitch_rad,
            &self.heading_rad,
        ]
    }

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

/// Time blocks of a drive for a held-out score with truth objectives (`egi tune
/// --time-blocks`): block `k` covers `[start_s + k·length_s, start_s + (k + 1)·length_s)`
/// (times before `start_s` fall in block 0); even blocks are fitted, odd ones held out. The
/// truth errors of one run are split by block, so the split costs no extra run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthBlocks {
    pub start_s: f64,
    pub length_s: f64,
}

impl TruthBlocks {
    /// `n` equal blocks over `[first_s, last_s]` (the last instant falls in block `n − 1`);
    /// None for fewer than 2 blocks or an empty span.
    pub fn over(first_s: f64, last_s: f64, n: u32) -> Option<Self> {
        let span = last_s - first_s;
        (n >= 2 && span.is_finite() && span > 0.0).then(|| TruthBlocks {
            start_s: first_s,
            // a hair longer, so that `last_s` is inside the last block
            length_s: span / n as f64 * (1.0 + 1e-12),
        })
    }

    /// The start of block `k`, s.
    #[inline]
    pub fn boundary(&self, k: u32) -> f64 {
        self.start_s + k as f64 * self.length_s
    }

    /// The block index of time `t_s`: the largest `k ≥ 0` with `boundary(k) ≤ t_s` (the WGSL
    /// kernels compare with the same boundaries).
    #[inline]
    pub fn index(&self, t_s: f64) -> u32 {
        let guess = ((t_s - self.start_s) / self.length_s).floor();
        let mut k = if guess > 0.0 { guess.min(u32::MAX as f64 - 1.0) as u32 } else { 0 };
        while k > 0 && self.boundary(k) > t_s {
            k -= 1;
        }
        while self.boundary(k + 1) <= t_s {
            k += 1;
        }
        k
    }

    /// Whether block `k` is held out (odd).
    #[inline]
    pub fn held_out(k: u32) -> bool {
        k % 2 == 1
    }
}

/// The spread over time blocks of one parity (fitted or held out) of the decimated truth
/// errors' mean squares, for the standard error of an RMS over blocks: per block `b` with
/// `n_b` samples and `s_b = Σe²` of quantity `j` (in [`TruthErrors::add`]'s order), the sums
/// Σ n_b², Σ s_b² and Σ s_b·n_b.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BlockSpread {
    pub blocks: u64,
    pub sum_n2: f64,
    pub sum_s2: [f64; 7],
    pub sum_sn: [f64; 7],
}

impl BlockSpread {
    /// Add one finished block of `n` samples with squared-error sums `s`.
    pub fn add_block(&mut self, n: f64, s: &[f64; 7]) {
        self.blocks += 1;
        self.sum_n2 += n * n;
        for j in 0..7 {
            self.sum_s2[j] += s[j] * s[j];
            self.sum_sn[j] += s[j] * n;
        }
    }

    /// Add another spread's sums (pooling runs).
    pub fn merge(&mut self, o: &BlockSpread) {
        self.blocks += o.blocks;
        self.sum_n2 += o.sum_n2;
        for j in 0..7 {
            self.sum_s2[j] += o.sum_s2[j];
            self.sum_sn[j] += o.sum_sn[j];
        }
    }

    /// The standard error of `e.rmse()` (quantity `j`, whose sums over these blocks `e` is)
    /// from the spread over blocks: the ratio estimator's variance of the mean square
    /// `M = Σs_b / Σn_b`, `B/(B−1) · Σ(s_b − M·n_b)² / (Σn_b)²`, through `d√M = dM / 2√M`.
    /// None for fewer than 2 blocks or no error.
    pub fn rmse_se(&self, j: usize, e: &ErrorSums) -> Option<f64> {
        let b = self.blocks as f64;
        let n = e.count as f64;
        if self.blocks < 2 || n <= 0.0 || j >= 7 {
            return None;
        }
        let m = e.sum_sq / n;
        let dev = (self.sum_s2[j] - 2.0 * m * self.sum_sn[j] + m * m * self.sum_n2).max(0.0);
        let var_m = b / (b - 1.0) * dev / (n * n);
        let rms = m.sqrt();
        (rms > 0.0).then(|| var_m.sqrt() / (2.0 * rms))
    }
}

/// The time block being accumulated (the run cursors' and the GPU state's): its index, its
/// sample count and its squared-error sums per quantity.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BlockRun {
    pub index: u32,
    pub n: f64,
    pub s: [f64; 7],
}

impl BlockRun {
    /// Add one sample `e` at block `k`, first closing the block before it into `spread` (index
    /// 0 fitted, 1 held out) when `k` is a new block.
    pub fn add(&mut self, k: u32, e: &[f64; 7], spread: &mut [BlockSpread; 2]) {
        if self.n > 0.0 && k != self.index {
            self.close(spread);
        }
        self.index = k;
        self.n += 1.0;
        for j in 0..7 {
            self.s[j] += e[j] * e[j];
        }
    }

    /// Close the block being accumulated (if it holds samples) into `spread`.
    pub fn close(&mut self, spread: &mut [BlockSpread; 2]) {
        if self.n > 0.0 {
            spread[TruthBlocks::held_out(self.index) as usize].add_block(self.n, &self.s);
        }
        *self = BlockRun::default();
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
    /// With time blocks ([`TruthBlocks`]): the decimated truth errors of the held-out (odd)
    /// blocks; the fields above then hold the fitted (even) blocks' only. Empty without blocks.
    #[serde(default, skip_serializing_if = "TruthErrors::is_empty")]
    pub held_out: TruthErrors,
    /// With time blocks: the spread over the fitted (`[0]`) and the held-out (`[1]`) blocks.
    #[serde(default, skip_serializing_if = "block_spread_is_empty")]
    pub block_spread: [BlockSpread; 2],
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

impl CandidateMetrics {
    /// The truth errors at the IMU decimation (with time blocks: the fitted blocks').
    pub fn decimated(&self) -> TruthErrors {
        TruthErrors {
            pos_2d_m: self.pos_2d_m,
            pos_3d_m: self.pos_3d_m,
            vel_2d_m_s: self.vel_2d_m_s,
            vel_3d_m_s: self.vel_3d_m_s,
            roll_rad: self.roll_rad,
            pitch_rad: self.pitch_rad,
            heading_rad: self.heading_rad,
        }
    }

    fn set_decimated(&mut self, t: &TruthErrors) {
        self.pos_2d_m = t.pos_2d_m;
        self.pos_3d_m = t.pos_3d_m;
        self.vel_2d_m_s = t.vel_2d_m_s;
        self.vel_3d_m_s = t.vel_3d_m_s;
        self.roll_rad = t.roll_rad;
        self.pitch_rad = t.pitch_rad;
        self.heading_rad = t.heading_rad;
    }

    /// Add one truth sample of the IMU decimation: to the sums above, or, with time blocks
    /// (`block`: the sample's block index and the block being accumulated), to the held-out
    /// sums when its block is odd, and to the block's spread sums.
    pub fn add_decimated(&mut self, e: &[f64; 7], block: Option<(u32, &mut BlockRun)>) {
        match block {
            Some((k, run)) => {
                run.add(k, e, &mut self.block_spread);
                if TruthBlocks::held_out(k) {
                    self.held_out.add(*e);
                } else {
                    self.add_fitted(e);
                }
            }
            None => self.add_fitted(e),
        }
    }

    #[inline]
    fn add_fitted(&mut self, e: &[f64; 7]) {
        self.pos_2d_m.add(e[0]);
        self.pos_3d_m.add(e[1]);
        self.vel_2d_m_s.add(e[2]);
        self.vel_3d_m_s.add(e[3]);
        self.roll_rad.add(e[4]);
        self.pitch_rad.add(e[5]);
        self.heading_rad.add(e[6]);
    }

    /// Whether the truth errors were split into time blocks.
    pub fn has_time_blocks(&self) -> bool {
        !block_spread_is_empty(&self.block_spread)
    }

    /// The held-out blocks as a run of their own (decimated truth errors and spread of the
    /// held-out blocks in the fitted fields, no split): scored like the fitted ones. None
    /// without time blocks.
    pub fn held_out_view(&self) -> Option<CandidateMetrics> {
        if !self.has_time_blocks() {
            return None;
        }
        let mut v = self.clone();
        v.set_decimated(&self.held_out);
        v.held_out = TruthErrors::default();
        v.block_spread = [self.block_spread[1], BlockSpread::default()];
        Some(v)
    }
}
