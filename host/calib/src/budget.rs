//! The error budget of a GNSS outage from the filter's own covariance: which error source the
//! filter's model says the horizontal position drift comes from.
//!
//! At the outage's start the filter's covariance P₀ is taken; the forward filter's own record of
//! the outage (its smoother trace, [`egi_kernels::filter::TraceEvent`]: per step the sparse F,
//! dt and Q, per applied update — NHC, ZUPT, ZIHR in a tunnel — H, R and the gain K) is then
//! replayed on several covariances at once, each through the filter's own propagation
//! ([`egi_kernels::ekf::propagate_covariance`], Φ = I + F·dt with the trapezoidal Q) and the
//! Joseph form with the filter's gains, P ← (I − KH) P (I − KH)ᵀ + K R Kᵀ:
//!
//! - one per 3-state block of P₀ (initial position, velocity, attitude φ, gyro bias, accel bias,
//!   gyro scale, accel scale): P₀ restricted to that block's rows and columns, no Q, no R;
//! - the whole P₀ without Q and R: what it gives beyond the sum of the blocks is the
//!   cross-correlation of the initial errors ("correlation", of either sign);
//! - one per process-noise term, from zero: VRW (Q's velocity block, with the coast's unknown
//!   motion across a recording gap), ARW (its attitude block, likewise), the Gauss-Markov
//!   driving noise of the gyro biases, of the accel biases, and of the scale factors;
//! - the constraint updates' measurement noise K R Kᵀ, from zero.
//!
//! With the gains fixed (those the filter used) the replay is linear in (P₀, Q, R), so the
//! parts sum to the end-of-outage covariance exactly (to rounding), and the replay of the whole
//! (P₀, Q, R) is the filter's own covariance at the outage's end: both are checked
//! ([`ErrorBudget::sum_of_parts_m2`], [`ErrorBudget::filter_horizontal_var_m2`]).

use egi_kernels::ekf::{self, Cov, ProcessNoise};
use egi_kernels::filter::{TraceEvent, UpdateTrace};
use egi_kernels::state::{ATT, BA, BG, POS, SA, SG, VEL};
use nalgebra::{Matrix3, SMatrix};
use serde::{Deserialize, Serialize};

/// One source of the end-of-outage horizontal position variance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Source {
    InitialPosition,
    InitialVelocity,
    InitialAttitude,
    GyroBias,
    AccelBias,
    GyroScale,
    AccelScale,
    /// The cross-correlation of the initial errors (P₀ minus its diagonal blocks).
    Correlation,
    VelocityRandomWalk,
    AngleRandomWalk,
    GyroBiasInstability,
    AccelBiasInstability,
    ScaleFactorInstability,
    /// The constraint updates' R inside the outage (NHC, ZUPT, ZIHR).
    UpdateNoise,
}

impl Source {
    /// Every source, in the order of [`ErrorBudget::parts`].
    pub const ALL: [Source; 14] = [
        Source::InitialPosition,
        Source::InitialVelocity,
        Source::InitialAttitude,
        Source::GyroBias,
        Source::AccelBias,
        Source::GyroScale,
        Source::AccelScale,
        Source::Correlation,
        Source::VelocityRandomWalk,
        Source::AngleRandomWalk,
        Source::GyroBiasInstability,
        Source::AccelBiasInstability,
        Source::ScaleFactorInstability,
        Source::UpdateNoise,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Source::InitialPosition => "initial position",
            Source::InitialVelocity => "initial velocity",
            Source::InitialAttitude => "initial attitude (φ)",
            Source::GyroBias => "gyro bias",
            Source::AccelBias => "accel bias",
            Source::GyroScale => "gyro scale factor",
            Source::AccelScale => "accel scale factor",
            Source::Correlation => "correlation of the initial errors",
            Source::VelocityRandomWalk => "VRW (accel white noise)",
            Source::AngleRandomWalk => "ARW (gyro white noise)",
            Source::GyroBiasInstability => "gyro bias instability (its process noise)",
            Source::AccelBiasInstability => "accel bias instability (its process noise)",
            Source::ScaleFactorInstability => "scale-factor instability (its process noise)",
            Source::UpdateNoise => "constraint-update noise (NHC/ZUPT/ZIHR R)",
        }
    }

    /// The kind of error the source is (the plain statement's grouping).
    pub fn kind(self) -> Kind {
        match self {
            Source::GyroBias | Source::GyroBiasInstability | Source::AngleRandomWalk => Kind::Gyro,
            Source::AccelBias | Source::AccelBiasInstability | Source::VelocityRandomWalk => Kind::Accel,
            Source::InitialAttitude => Kind::Attitude,
            Source::GyroScale | Source::AccelScale | Source::ScaleFactorInstability => Kind::Scale,
            Source::InitialPosition | Source::InitialVelocity => Kind::PositionVelocity,
            Source::Correlation => Kind::Correlation,
            Source::UpdateNoise => Kind::UpdateNoise,
        }
    }

    /// The block of P₀ this source restricts it to (initial-error sources only).
    fn block(self) -> Option<usize> {
        match self {
            Source::InitialPosition => Some(POS),
            Source::InitialVelocity => Some(VEL),
            Source::InitialAttitude => Some(ATT),
            Source::GyroBias => Some(BG),
            Source::AccelBias => Some(BA),
            Source::GyroScale => Some(SG),
            Source::AccelScale => Some(SA),
            _ => None,
        }
    }
}

/// Sources grouped by the kind of error (gyro: bias, its instability, ARW; accel: bias, its
/// instability, VRW; initial attitude; scale factors; initial position and velocity).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    Gyro,
    Accel,
    Attitude,
    Scale,
    PositionVelocity,
    Correlation,
    UpdateNoise,
}

impl Kind {
    pub const ALL: [Kind; 7] = [
        Kind::Gyro,
        Kind::Accel,
        Kind::Attitude,
        Kind::Scale,
        Kind::PositionVelocity,
        Kind::Correlation,
        Kind::UpdateNoise,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Kind::Gyro => "gyro (bias, instability, ARW)",
            Kind::Accel => "accel (bias, instability, VRW)",
            Kind::Attitude => "initial attitude",
            Kind::Scale => "scale factors",
            Kind::PositionVelocity => "initial position and velocity",
            Kind::Correlation => "correlation",
            Kind::UpdateNoise => "constraint-update noise",
        }
    }
}

/// One source's share of the end-of-outage covariance.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BudgetPart {
    pub source: Source,
    /// North and east position variance this source contributes, m² (the correlation part may
    /// be negative).
    pub north_var_m2: f64,
    pub east_var_m2: f64,
}

impl BudgetPart {
    pub fn horizontal_var_m2(&self) -> f64 {
        self.north_var_m2 + self.east_var_m2
    }
}

#[derive(Debug, thiserror::Error)]
pub enum BudgetError {
    #[error("the outage's covariance has a non-finite or negative horizontal variance ({0})")]
    BadCovariance(f64),
    #[error("no propagation step inside the outage: nothing to budget")]
    Empty,
}

/// The error budget of one outage (module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorBudget {
    /// Filter time of P₀ and of the last replayed event, s.
    pub start_s: f64,
    pub end_s: f64,
    /// One part per [`Source::ALL`], in that order.
    pub parts: Vec<BudgetPart>,
    /// The replay of the whole (P₀, Q, R): north + east position variance at the end, m².
    pub total_horizontal_var_m2: f64,
    /// The filter's own north + east position variance at the same time, m² (when known).
    pub filter_horizontal_var_m2: Option<f64>,
    pub propagations: usize,
    pub updates: usize,
    /// Updates that observed position (GNSS fixes) inside the window; 0 in a real outage.
    pub position_updates: usize,
    /// Within the initial attitude's part: P₀ restricted to the tilt (φ_N, φ_E) and to the
    /// heading (φ_D) alone, north + east m² (the rest of that part is their correlation).
    pub attitude_tilt_var_m2: f64,
    pub attitude_heading_var_m2: f64,
}

/// A covariance being replayed and what it takes from each event.
struct Lane {
    p: Cov,
    q: fn(&ProcessNoise) -> ProcessNoise,
    with_r: bool,
}

fn no_q(_: &ProcessNoise) -> ProcessNoise {
    ProcessNoise { vel: Matrix3::zeros(), att: Matrix3::zeros(), imu_diag: [0.0; 12] }
}
fn all_q(q: &ProcessNoise) -> ProcessNoise {
    *q
}
fn vel_q(q: &ProcessNoise) -> ProcessNoise {
    ProcessNoise { vel: q.vel, ..no_q(q) }
}
fn att_q(q: &ProcessNoise) -> ProcessNoise {
    ProcessNoise { att: q.att, ..no_q(q) }
}
fn imu_q(q: &ProcessNoise, range: std::ops::Range<usize>) -> ProcessNoise {
    let mut d = [0.0; 12];
    d[range.clone()].copy_from_slice(&q.imu_diag[range]);
    ProcessNoise { imu_diag: d, ..no_q(q) }
}
fn gyro_bias_q(q: &ProcessNoise) -> ProcessNoise {
    imu_q(q, 0..3)
}
fn accel_bias_q(q: &ProcessNoise) -> ProcessNoise {
    imu_q(q, 3..6)
}
fn scale_q(q: &ProcessNoise) -> ProcessNoise {
    imu_q(q, 6..12)
}

/// The fixed-gain Joseph form of an applied update, P ← (I − KH) P (I − KH)ᵀ (+ K R Kᵀ), with
/// the rank-m products of `ekf::joseph_update`: B = P − K(HP), B(I − KH)ᵀ = B − (BHᵀ)Kᵀ.
fn apply_update(p: &mut Cov, u: &UpdateTrace, with_r: bool) {
    let k = &u.k;
    let h = &u.h;
    let b = *p - k * (h * *p);
    let mut pn = b - (b * h.transpose()) * k.transpose();
    if with_r {
        let r = Matrix3::from_diagonal(&u.r);
        pn += k * r * k.transpose();
    }
    *p = 0.5 * (pn + pn.transpose());
}

/// The replay in progress: feed it the outage's trace events as the filter records them
/// ([`BudgetReplay::push`]), then [`BudgetReplay::finish`].
pub struct BudgetReplay {
    /// One lane per `Source::ALL` with the correlation lane holding the whole P₀, then the
    /// whole (P₀, Q, R), then the tilt and the heading of P₀'s attitude block.
    lanes: Vec<Lane>,
    start_s: f64,
    end_s: f64,
    propagations: usize,
    updates: usize,
    position_updates: usize,
}

impl BudgetReplay {
    /// Start from the filter's covariance `p0` at filter time `t0_s`.
    pub fn new(p0: &Cov, t0_s: f64) -> BudgetReplay {
        let mut lanes = Vec::with_capacity(Source::ALL.len() + 1);
        for s in Source::ALL {
            let lane = match s {
                Source::Correlation => Lane { p: *p0, q: no_q, with_r: false },
                Source::VelocityRandomWalk => Lane { p: Cov::zeros(), q: vel_q, with_r: false },
                Source::AngleRandomWalk => Lane { p: Cov::zeros(), q: att_q, with_r: false },
                Source::GyroBiasInstability => Lane { p: Cov::zeros(), q: gyro_bias_q, with_r: false },
                Source::AccelBiasInstability => Lane { p: Cov::zeros(), q: accel_bias_q, with_r: false },
                Source::ScaleFactorInstability => Lane { p: Cov::zeros(), q: scale_q, with_r: false },
                Source::UpdateNoise => Lane { p: Cov::zeros(), q: no_q, with_r: true },
                _ => {
                    let b = s.block().expect("an initial-error source");
                    let mut p = Cov::zeros();
                    p.fixed_view_mut::<3, 3>(b, b).copy_from(&p0.fixed_view::<3, 3>(b, b));
                    Lane { p, q: no_q, with_r: false }
                }
            };
            lanes.push(lane);
        }
        lanes.push(Lane { p: *p0, q: all_q, with_r: true });
        // the attitude block split: tilt (φ_N, φ_E), heading (φ_D)
        let mut tilt = Cov::zeros();
        tilt.fixed_view_mut::<2, 2>(ATT, ATT).copy_from(&p0.fixed_view::<2, 2>(ATT, ATT));
        lanes.push(Lane { p: tilt, q: no_q, with_r: false });
        let mut heading = Cov::zeros();
        heading[(ATT + 2, ATT + 2)] = p0[(ATT + 2, ATT + 2)];
        lanes.push(Lane { p: heading, q: no_q, with_r: false });
        BudgetReplay { lanes, start_s: t0_s, end_s: t0_s, propagations: 0, updates: 0, position_updates: 0 }
    }

    /// Replay one event of the filter's trace on every lane.
    pub fn push(&mut self, ev: &TraceEvent) {
        match ev {
            TraceEvent::Propagate { t_s, dt_s, f, q } => {
                for l in &mut self.lanes {
                    ekf::propagate_covariance(&mut l.p, f, &(l.q)(q), *dt_s);
                }
                self.end_s = *t_s;
                self.propagations += 1;
            }
            TraceEvent::Update(u) => {
                for l in &mut self.lanes {
                    apply_update(&mut l.p, u, l.with_r);
                }
                let pos: SMatrix<f64, 3, 3> = u.h.fixed_columns::<3>(POS).into_owned();
                if pos.iter().any(|x| *x != 0.0) {
                    self.position_updates += 1;
                }
                self.end_s = self.end_s.max(u.t_s);
                self.updates += 1;
            }
            // (no fix reaches the filter inside an outage; should one, its Gauss-Markov error
            // is the measurements' noise: its driving noise goes with R)
            TraceEvent::ScaleBlock { t_s, blk, phi, var_add } => {
                for l in &mut self.lanes {
                    let add = if l.with_r { *var_add } else { [0.0; 3] };
                    egi_kernels::filter::scale_block(&mut l.p, *blk, *phi, add);
                }
                self.end_s = self.end_s.max(*t_s);
            }
        }
    }

    /// The budget; `filter_p_end`: the filter's own covariance at the last event, to compare.
    pub fn finish(self, filter_p_end: Option<&Cov>) -> Result<ErrorBudget, BudgetError> {
        if self.propagations == 0 {
            return Err(BudgetError::Empty);
        }
        let ne = |p: &Cov| (p[(POS, POS)], p[(POS + 1, POS + 1)]);
        let n = Source::ALL.len();
        let mut parts: Vec<BudgetPart> = Source::ALL
            .iter()
            .zip(&self.lanes)
            .map(|(s, l)| {
                let (a, b) = ne(&l.p);
                BudgetPart { source: *s, north_var_m2: a, east_var_m2: b }
            })
            .collect();
        // the correlation lane holds the whole P₀: its remainder over the blocks
        let blocks: Vec<&BudgetPart> = parts.iter().filter(|p| p.source.block().is_some()).collect();
        let (bn, be) = blocks.iter().fold((0.0, 0.0), |(a, b), p| (a + p.north_var_m2, b + p.east_var_m2));
        let c = parts.iter_mut().find(|p| p.source == Source::Correlation).expect("correlation part");
        c.north_var_m2 -= bn;
        c.east_var_m2 -= be;
        let (tn, te) = ne(&self.lanes[n].p);
        let total = tn + te;
        if !(total.is_finite() && total >= 0.0) {
            return Err(BudgetError::BadCovariance(total));
        }
        Ok(ErrorBudget {
            start_s: self.start_s,
            end_s: self.end_s,
            parts,
            total_horizontal_var_m2: total,
            filter_horizontal_var_m2: filter_p_end.map(|p| {
                let (a, b) = ne(p);
                a + b
            }),
            propagations: self.propagations,
            updates: self.updates,
            position_updates: self.position_updates,
            attitude_tilt_var_m2: {
                let (a, b) = ne(&self.lanes[n + 1].p);
                a + b
            },
            attitude_heading_var_m2: {
                let (a, b) = ne(&self.lanes[n + 2].p);
                a + b
            },
        })
    }
}

/// The budget of the events `events` recorded from covariance `p0` at `t0_s` (a convenience
/// over [`BudgetReplay`]).
pub fn error_budget(p0: &Cov, t0_s: f64, events: &[TraceEvent]) -> Result<ErrorBudget, BudgetError> {
    let mut r = BudgetReplay::new(p0, t0_s);
    for e in events {
        r.push(e);
    }
    r.finish(None)
}

impl ErrorBudget {
    /// The predicted horizontal 1σ at the outage's end, √(σ_N² + σ_E²), m.
    pub fn sigma_horizontal_m(&self) -> f64 {
        self.total_horizontal_var_m2.max(0.0).sqrt()
    }
    /// The sum of the parts' horizontal variances (= the total to rounding), m².
    pub fn sum_of_parts_m2(&self) -> f64 {
        self.parts.iter().map(|p| p.horizontal_var_m2()).sum()
    }
    /// A source's share of the total horizontal variance (0..1; the correlation's may be
    /// negative).
    pub fn share(&self, s: Source) -> f64 {
        let v = self.parts.iter().find(|p| p.source == s).map_or(0.0, |p| p.horizontal_var_m2());
        if self.total_horizontal_var_m2 > 0.0 {
            v / self.total_horizontal_var_m2
        } else {
            0.0
        }
    }
    pub fn kind_share(&self, k: Kind) -> f64 {
        Source::ALL.iter().filter(|s| s.kind() == k).map(|s| self.share(*s)).sum()
    }
    /// The sources (the correlation left out) by share, largest first.
    pub fn ranked(&self) -> Vec<(Source, f64)> {
        let mut v: Vec<(Source, f64)> =
            Source::ALL.iter().filter(|s| **s != Source::Correlation).map(|s| (*s, self.share(*s))).collect();
        v.sort_by(|a, b| b.1.total_cmp(&a.1));
        v
    }
    /// The source with the largest share.
    pub fn dominant(&self) -> Source {
        self.ranked()[0].0
    }

    /// The plain statement: "drift dominated by accel bias (61 % of …), then initial attitude
    /// (22 %)"; the correlation's share is said when it is over 5 %.
    pub fn statement(&self) -> String {
        let r = self.ranked();
        let mut s = format!(
            "drift dominated by {} ({:.0} % of the horizontal variance at the outage end)",
            r[0].0.name(),
            100.0 * r[0].1
        );
        if r[0].0 == Source::InitialAttitude {
            s += &self.attitude_split();
        }
        if r.len() > 1 && r[1].1 >= 0.005 {
            s += &format!(", then {} ({:.0} %)", r[1].0.name(), 100.0 * r[1].1);
            if r[1].0 == Source::InitialAttitude {
                s += &self.attitude_split();
            }
        }
        let c = self.share(Source::Correlation);
        if c.abs() >= 0.05 {
            s += &format!("; correlation of the initial errors {:+.0} %", 100.0 * c);
        }
        s
    }

    /// " (tilt 70 %, heading 30 % of it)": the initial attitude's part by its tilt and heading
    /// (their correlation the rest).
    pub fn attitude_split(&self) -> String {
        let a = self.parts.iter().find(|p| p.source == Source::InitialAttitude).map_or(0.0, |p| p.horizontal_var_m2());
        if a <= 0.0 {
            return String::new();
        }
        format!(
            " (tilt {:.0} %, heading {:.0} % of it)",
            100.0 * self.attitude_tilt_var_m2 / a,
            100.0 * self.attitude_heading_var_m2 / a
        )
    }

    /// The budget as a table: each source's σ contribution and share, by kind, the total and
    /// (when given) the actual horizontal error at the outage's end.
    pub fn to_table(&self, actual_end_horizontal_m: Option<f64>) -> String {
        let mut s = format!(
            "Error budget of the outage {:.1}..{:.1} s (the filter's own covariance: P0 at the outage start \
             through its {} propagations and {} constraint updates)\n{:<44}{:>12}{:>10}{:>9}\n",
            self.start_s, self.end_s, self.propagations, self.updates, "source", "var (m²)", "√var (m)", "share"
        );
        for p in &self.parts {
            let v = p.horizontal_var_m2();
            s += &format!(
                "{:<44}{:>12.4e}{:>10.3}{:>8.1} %\n",
                p.source.name(),
                v,
                v.signum() * v.abs().sqrt(),
                100.0 * self.share(p.source)
            );
            if p.source == Source::InitialAttitude {
                for (name, w) in [
                    ("  of it: tilt (φ_N, φ_E)", self.attitude_tilt_var_m2),
                    ("  of it: heading (φ_D)", self.attitude_heading_var_m2),
                    ("  of it: tilt-heading correlation", v - self.attitude_tilt_var_m2 - self.attitude_heading_var_m2),
                ] {
                    s += &format!(
                        "{:<44}{:>12.4e}{:>10.3}{:>10}\n",
                        name,
                        w,
                        w.signum() * w.abs().sqrt(),
                        format!("({:.1} %)", 100.0 * w / self.total_horizontal_var_m2.max(f64::MIN_POSITIVE))
                    );
                }
            }
        }
        s += &format!(
            "{:<44}{:>12.4e}{:>10.3}{:>8.1} %\n",
            "total (sum of the parts)",
            self.sum_of_parts_m2(),
            self.sum_of_parts_m2().max(0.0).sqrt(),
            100.0 * self.sum_of_parts_m2() / self.total_horizontal_var_m2.max(f64::MIN_POSITIVE)
        );
        if let Some(f) = self.filter_horizontal_var_m2 {
            s += &format!("{:<44}{:>12.4e}{:>10.3}\n", "the filter's own P at the outage end", f, f.max(0.0).sqrt());
        }
        s += "by kind: ";
        s += &Kind::ALL
            .iter()
            .map(|k| format!("{} {:.1} %", k.name(), 100.0 * self.kind_share(*k)))
            .collect::<Vec<_>>()
            .join(", ");
        s += "\n";
        s += &self.statement();
        s += "\n";
        if let Some(e) = actual_end_horizontal_m {
            s += &format!(
                "predicted horizontal 1σ at the outage end {:.3} m; actual horizontal error {:.3} m ({:.2} σ)\n",
                self.sigma_horizontal_m(),
                e,
                e / self.sigma_horizontal_m().max(f64::MIN_POSITIVE)
            );
        }
        if self.position_updates > 0 {
            s += &format!("note: {} position (GNSS) updates inside the window\n", self.position_updates);
        }
        s
    }
}

/// Per-source shares averaged over several budgets (seeds), in [`Source::ALL`]'s order.
pub fn mean_shares(budgets: &[&ErrorBudget]) -> Vec<(Source, f64)> {
    Source::ALL
        .iter()
        .map(|s| {
            let m = budgets.iter().map(|b| b.share(*s)).sum::<f64>() / budgets.len().max(1) as f64;
            (*s, m)
        })
        .collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use egi_kernels::filter::Filter;
    use egi_kernels::params::DEG;
    use egi_kernels::{FilterParams, ImuNoise};

    /// Run the filter without GNSS over the first `secs` of the synthetic drive (it starts
    /// static, then drives) with `noise` and initial σ `init_att_std_rad`, recording its
    /// trace from the start; the budget of the whole run and the filter's own P at its end.
    fn budget_of(noise: ImuNoise, init_att_std_rad: [f64; 3], nhc: bool, secs: f64) -> ErrorBudget {
        let drive = egi_runner::synthetic::synthetic_drive(secs, 7);
        let mut params = FilterParams { imu_noise: noise, ..FilterParams::default() };
        params.updates.nhc_enabled = nhc;
        params.updates.zupt_enabled = false;
        params.updates.zihr_enabled = false;
        let mut init = drive.init;
        init.att_std_rad = init_att_std_rad;
        init.pos_std_ned_m = [1e-4; 3];
        init.vel_std_ned_m_s = [1e-4; 3];
        let mut f = Filter::new(params, &init);
        let p0 = *f.covariance();
        f.set_trace(true);
        let mut replay = BudgetReplay::new(&p0, f.time_s());
        for s in &drive.imu[1..] {
            f.push_imu(s);
            for e in f.take_trace() {
                replay.push(&e);
            }
        }
        replay.finish(Some(f.covariance())).unwrap()
    }

    /// An IMU with (almost) no errors: white noise, biases, scale factors all at 1e-9 of a
    /// navigation-grade one.
    pub(crate) fn quiet_noise() -> ImuNoise {
        let mut n = ImuNoise::kf_gins_demo();
        n.arw_rad_sqrt_s = [1e-12; 3];
        n.vrw_m_s_sqrt_s = [1e-12; 3];
        n.gyro_bias_std_rad_s = [1e-14; 3];
        n.accel_bias_std_m_s2 = [1e-12; 3];
        n.gyro_scale_std = [1e-12; 3];
        n.accel_scale_std = [1e-12; 3];
        n
    }

    /// The parts add up to the replay of the whole (P₀, Q, R), which is the filter's own
    /// covariance at the end: with constraint updates in the window and every source non-zero.
    #[test]
    fn budget_parts_sum_to_the_filters_own_covariance() {
        let b = budget_of(ImuNoise::kf_gins_demo(), [0.05 * DEG, 0.05 * DEG, 0.2 * DEG], true, 60.0);
        assert!(b.updates > 20, "NHC updates in the window: {}", b.updates);
        assert_eq!(b.position_updates, 0);
        let total = b.total_horizontal_var_m2;
        let f = b.filter_horizontal_var_m2.unwrap();
        assert!(total > 0.0);
        assert!((b.sum_of_parts_m2() - total).abs() <= 1e-9 * total, "{} vs {total}", b.sum_of_parts_m2());
        assert!((f - total).abs() <= 1e-9 * total, "replay {total} vs the filter's {f}");
        // every source but the (here tiny) initial position contributes something
        for s in [Source::InitialAttitude, Source::GyroBias, Source::AccelBias, Source::VelocityRandomWalk] {
            assert!(b.share(s) > 1e-6, "{s:?}: {}", b.share(s));
        }
        assert!(b.share(Source::UpdateNoise) > 0.0);
        let shares: f64 = Source::ALL.iter().map(|s| b.share(*s)).sum();
        assert!((shares - 1.0).abs() < 1e-9, "{shares}");
    }

    /// A filter whose only uncertainty is its initial attitude: the budget gives it all to
    /// the attitude, and says so.
    #[test]
    fn an_attitude_only_filter_is_attributed_to_the_initial_attitude() {
        let b = budget_of(quiet_noise(), [0.1 * DEG, 0.1 * DEG, 0.5 * DEG], false, 40.0);
        assert!(b.share(Source::InitialAttitude) > 0.99, "{}", b.to_table(None));
        assert_eq!(b.dominant(), Source::InitialAttitude);
        assert!(b.statement().starts_with("drift dominated by initial attitude (φ) (100 %"), "{}", b.statement());
        // its tilt and heading (and their correlation) make up the attitude's part
        let a = b.share(Source::InitialAttitude) * b.total_horizontal_var_m2;
        assert!(b.attitude_tilt_var_m2 > 0.0 && b.attitude_heading_var_m2 > 0.0);
        assert!(b.attitude_tilt_var_m2 + b.attitude_heading_var_m2 <= 1.5 * a, "{}", b.to_table(None));
    }

    /// A filter whose only large uncertainty is the accelerometer bias (σ 1 mg): attributed to
    /// the accel bias.
    #[test]
    fn an_accel_bias_only_filter_is_attributed_to_the_accel_bias() {
        let mut n = quiet_noise();
        n.accel_bias_std_m_s2 = [1e-2; 3];
        n.corr_time_s[1] = 1e9; // a constant bias: no instability noise worth the name
        let b = budget_of(n, [1e-9; 3], false, 40.0);
        assert!(b.share(Source::AccelBias) > 0.99, "{}", b.to_table(None));
        assert_eq!(b.dominant(), Source::AccelBias);
        assert!(b.kind_share(Kind::Accel) > 0.99);
        assert!(b.share(Source::AccelBiasInstability) < 0.01);
    }

    /// Only the gyros' white noise: attributed to ARW (a process-noise part, not P₀).
    #[test]
    fn an_arw_only_filter_is_attributed_to_the_angle_random_walk() {
        let mut n = quiet_noise();
        n.arw_rad_sqrt_s = [0.1 * DEG / 60.0; 3];
        let b = budget_of(n, [1e-9; 3], false, 40.0);
        assert!(b.share(Source::AngleRandomWalk) > 0.99, "{}", b.to_table(None));
        assert_eq!(b.dominant().kind(), Kind::Gyro);
    }

    #[test]
    fn an_empty_window_is_an_error() {
        assert!(matches!(error_budget(&Cov::identity(), 0.0, &[]), Err(BudgetError::Empty)));
    }
}
