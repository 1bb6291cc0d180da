//! Objectives: how a candidate's `CandidateMetrics` on the train drives become one score
//! (lower is better). Diverged candidates score +∞ and carry the reason.

use std::fmt;
use std::str::FromStr;

use egi_kernels::metrics::CandidateMetrics;
use egi_kernels::params::DEG;
use serde::{Deserialize, Serialize};

/// One scalar term.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Term {
    /// Horizontal position RMSE vs truth, m.
    Rmse2d,
    /// 3D position RMSE vs truth, m.
    Rmse3d,
    /// 3D velocity RMSE vs truth, m/s.
    Velocity,
    /// Heading RMSE vs truth, deg.
    Heading,
    /// Mean GNSS innovation negative log-likelihood per update (no truth needed).
    Nll,
    /// |mean GNSS NIS / dim − 1| (no truth needed).
    Nis,
    /// RMS over artificial outage windows of each window's largest horizontal drift, m (no
    /// truth needed): what `egi run --outage-*` reports as the per-outage maximum.
    Outage,
    /// RMS horizontal drift at the end of artificial outage windows (the last withheld fix),
    /// m (no truth needed).
    OutageEnd,
    /// Mean NHC innovation NIS per dimension (no truth needed): how well the INS attitude and
    /// timing agree with a vehicle that does not slide. An IMU time offset shows up here in
    /// every turn.
    Nhc,
}

impl Term {
    pub const ALL: [Term; 9] = [
        Term::Rmse2d,
        Term::Rmse3d,
        Term::Velocity,
        Term::Heading,
        Term::Nll,
        Term::Nis,
        Term::Outage,
        Term::OutageEnd,
        Term::Nhc,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Term::Rmse2d => "rmse2d",
            Term::Rmse3d => "rmse3d",
            Term::Velocity => "velocity",
            Term::Heading => "heading",
            Term::Nll => "nll",
            Term::Nis => "nis",
            Term::Outage => "outage",
            Term::OutageEnd => "outage-end",
            Term::Nhc => "nhc",
        }
    }

    /// Unit of the term's value, for reports.
    pub fn unit(self) -> &'static str {
        match self {
            Term::Rmse2d | Term::Rmse3d | Term::Outage | Term::OutageEnd => "m",
            Term::Velocity => "m/s",
            Term::Heading => "deg",
            Term::Nll | Term::Nis | Term::Nhc => "1",
        }
    }

    pub fn needs_truth(self) -> bool {
        matches!(self, Term::Rmse2d | Term::Rmse3d | Term::Velocity | Term::Heading)
    }

    /// The term's value; NaN when the metrics hold nothing to compute it from.
    pub fn value(self, m: &CandidateMetrics) -> f64 {
        match self {
            Term::Rmse2d => m.pos_2d_m.rmse(),
            Term::Rmse3d => m.pos_3d_m.rmse(),
            Term::Velocity => m.vel_3d_m_s.rmse(),
            Term::Heading => m.heading_rad.rmse() / DEG,
            Term::Nll => {
                if m.gnss.count == 0 {
                    f64::NAN
                } else {
                    m.gnss.nll_sum / m.gnss.count as f64
                }
            }
            Term::Nis => {
                if m.gnss.dim == 0 {
                    f64::NAN
                } else {
                    (m.gnss.mean_nis() / m.gnss.dim as f64 - 1.0).abs()
                }
            }
            Term::Outage => m.outage_max_2d_m.rmse(),
            Term::OutageEnd => m.outage_drift_2d_m.rmse(),
            Term::Nhc => {
                if m.nhc.count == 0 || m.nhc.dim == 0 {
                    f64::NAN
                } else {
                    m.nhc.mean_nis() / m.nhc.dim as f64
                }
            }
        }
    }

    /// How many samples the term is computed from (0 = undefined rather than broken).
    fn samples(self, m: &CandidateMetrics) -> u64 {
        match self {
            Term::Rmse2d => m.pos_2d_m.count,
            Term::Rmse3d => m.pos_3d_m.count,
            Term::Velocity => m.vel_3d_m_s.count,
            Term::Heading => m.heading_rad.count,
            Term::Nll | Term::Nis => m.gnss.count,
            Term::Outage => m.outage_max_2d_m.count,
            Term::OutageEnd => m.outage_drift_2d_m.count,
            Term::Nhc => m.nhc.count,
        }
    }

    /// Whether the term is an outage drift (needs an outage plan; scored per window).
    pub fn is_outage(self) -> bool {
        matches!(self, Term::Outage | Term::OutageEnd)
    }

    /// The standard error of the term's value from the spread over the windows it is made of
    /// (the outage terms, where the backend keeps the fourth-power sums); None for the others,
    /// whose samples (consecutive epochs of one run) are not independent.
    ///
    /// For an RMS `r = √(Σx²/n)` over `n` windows: the squares' mean has the standard error
    /// `s(x²)/√n` (sample standard deviation over the windows), and `r`, to first order, half
    /// of it divided by `r`.
    ///
    /// The truth terms, where the truth errors were split into time blocks
    /// (`CandidateMetrics::block_spread`): the standard error from the spread over the fitted
    /// blocks ([`egi_kernels::metrics::BlockSpread::rmse_se`]).
    pub fn std_error(self, m: &CandidateMetrics) -> Option<f64> {
        let (e, pow4) = match self {
            Term::Outage => (&m.outage_max_2d_m, m.outage_spread.max_pow4),
            Term::OutageEnd => (&m.outage_drift_2d_m, m.outage_spread.end_pow4),
            Term::Rmse2d => return m.block_spread[0].rmse_se(0, &m.pos_2d_m),
            Term::Rmse3d => return m.block_spread[0].rmse_se(1, &m.pos_3d_m),
            Term::Velocity => return m.block_spread[0].rmse_se(3, &m.vel_3d_m_s),
            Term::Heading => return m.block_spread[0].rmse_se(6, &m.heading_rad).map(|s| s / DEG),
            _ => return None,
        };
        let n = e.count;
        if n < 2 || m.outage_spread.count != n {
            return None;
        }
        let nf = n as f64;
        let mean_sq = e.sum_sq / nf;
        let var_sq = ((pow4 - nf * mean_sq * mean_sq) / (nf - 1.0)).max(0.0);
        let r = mean_sq.sqrt();
        let se = (var_sq / nf).sqrt() / (2.0 * r.max(f64::MIN_POSITIVE));
        se.is_finite().then_some(se)
    }

    /// Why the term is undefined (for the reason column).
    fn missing(self) -> &'static str {
        match self {
            Term::Rmse2d | Term::Rmse3d | Term::Velocity | Term::Heading => "no truth comparisons",
            Term::Nll | Term::Nis => "no GNSS updates",
            Term::Outage | Term::OutageEnd => "no outage windows scored",
            Term::Nhc => "no NHC updates (enable NHC in the base config)",
        }
    }
}

impl FromStr for Term {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Term::ALL.iter().copied().find(|t| t.name() == s.trim()).ok_or_else(|| {
            let names: Vec<&str> = Term::ALL.iter().map(|t| t.name()).collect();
            format!("unknown objective `{s}` (known: {})", names.join(", "))
        })
    }
}

/// A weighted sum of terms (a single objective is one term of weight 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Objective {
    pub terms: Vec<(Term, f64)>,
}

impl Default for Objective {
    fn default() -> Self {
        Objective::single(Term::Rmse2d)
    }
}

/// The outcome of scoring one candidate on one drive.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DriveScore {
    /// The objective's value; `None` when diverged or undefined.
    pub score: Option<f64>,
    /// Why there is no score.
    pub reason: Option<String>,
    /// True when the filter diverged (as opposed to an undefined objective).
    pub diverged: bool,
    /// Headline metrics, for the leaderboard (each `None` when undefined).
    pub summary: MetricSummary,
    /// The standard error of `score` from the spread over the outage windows it is made of
    /// (outage objectives only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub score_se: Option<f64>,
    /// Outage objectives over several phases: `score` is on the fitting phases (even), this
    /// on the held-out ones (odd) of the same drive; `None` when undefined or diverged there.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub holdout: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub holdout_se: Option<f64>,
    /// Outage objectives: the windows scored in each phase, in phase order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub windows: Vec<u64>,
    /// A held-out drive (`SweepSpec::holdout_drives`): scored whole, its score is its
    /// `holdout` and takes no part in the fitting score ([`Objective::combine`]).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub held_out_drive: bool,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MetricSummary {
    pub rmse2d_m: Option<f64>,
    pub rmse3d_m: Option<f64>,
    pub vel_rmse_m_s: Option<f64>,
    pub heading_rmse_deg: Option<f64>,
    pub gnss_nll_per_update: Option<f64>,
    pub gnss_nis_per_dim: Option<f64>,
    pub outage_drift_rms_m: Option<f64>,
    /// RMS over the windows of each window's largest drift, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outage_max_drift_rms_m: Option<f64>,
    pub gnss_updates: u64,
    pub gnss_rejected: u64,
    pub steps: u64,
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

impl MetricSummary {
    pub fn of(m: &CandidateMetrics) -> Self {
        MetricSummary {
            rmse2d_m: finite(Term::Rmse2d.value(m)),
            rmse3d_m: finite(Term::Rmse3d.value(m)),
            vel_rmse_m_s: finite(Term::Velocity.value(m)),
            heading_rmse_deg: finite(Term::Heading.value(m)),
            gnss_nll_per_update: finite(Term::Nll.value(m)),
            gnss_nis_per_dim: finite(m.gnss.mean_nis() / m.gnss.dim.max(1) as f64),
            outage_drift_rms_m: finite(Term::OutageEnd.value(m)),
            outage_max_drift_rms_m: finite(Term::Outage.value(m)),
            gnss_updates: m.gnss.count,
            gnss_rejected: m.gnss.rejected,
            steps: m.steps,
        }
    }
}

impl Objective {
    pub fn single(t: Term) -> Self {
        Objective { terms: vec![(t, 1.0)] }
    }

    pub fn needs_truth(&self) -> bool {
        self.terms.iter().any(|(t, _)| t.needs_truth())
    }
    pub fn needs_outage(&self) -> bool {
        self.terms.iter().any(|(t, _)| t.is_outage())
    }

    pub fn validate(&self) -> Result<(), String> {
        if self.terms.is_empty() {
            return Err("the objective has no term".into());
        }
        for (t, w) in &self.terms {
            if !(w.is_finite() && *w > 0.0) {
                return Err(format!("weight of `{}` must be > 0, got {w}", t.name()));
            }
        }
        Ok(())
    }

    /// Score one drive's metrics.
    pub fn score_drive(&self, m: &CandidateMetrics) -> DriveScore {
        let summary = MetricSummary::of(m);
        let none = |reason: String, diverged: bool, summary: MetricSummary| DriveScore {
            score: None,
            reason: Some(reason),
            diverged,
            summary,
            score_se: None,
            holdout: None,
            holdout_se: None,
            windows: Vec::new(),
            held_out_drive: false,
        };
        if let Some(d) = &m.diverged {
            return none(format!("{} at t = {:.3} s (step {})", d.reason.name(), d.t_s, d.step), true, summary);
        }
        let mut s = 0.0;
        let mut se = Some(0.0);
        for (t, w) in &self.terms {
            let v = t.value(m);
            if !v.is_finite() && t.samples(m) > 0 {
                // Sums that hold NaN or ∞ although the filter did not flag itself: a broken
                // run, scored like a diverged one.
                let r = format!("objective `{}` is {v} over {} samples (non-finite metrics)", t.name(), t.samples(m));
                return none(r, true, summary);
            }
            if *t == Term::Outage && m.outage_max_2d_m.count == 0 && m.outage_drift_2d_m.count > 0 {
                // a backend that measures the end of each window only (none of this
                // workspace's: every one fills the maximum; a guard for other `Backend`s)
                return none(
                    format!(
                        "objective `outage` undefined: the backend measures only the drift at each window's end ({} windows), not each window's maximum; use --objective outage-end, or --backend cpu",
                        m.outage_drift_2d_m.count
                    ),
                    false,
                    summary,
                );
            }
            if !v.is_finite() {
                return none(format!("objective `{}` undefined: {}", t.name(), t.missing()), false, summary);
            }
            s += w * v;
            se = match (se, t.std_error(m)) {
                (Some(a), Some(b)) => Some(a + w * b),
                _ => None,
            };
        }
        let windows = if self.needs_outage() {
            vec![m.outage_drift_2d_m.count]
        } else if m.has_time_blocks() {
            m.block_spread.iter().map(|b| b.blocks).collect()
        } else {
            Vec::new()
        };
        let mut out = DriveScore {
            score: Some(s),
            reason: None,
            diverged: false,
            summary,
            score_se: se,
            holdout: None,
            holdout_se: None,
            windows,
            held_out_drive: false,
        };
        if let Some(held) = m.held_out_view().filter(|_| self.all_truth()) {
            // time blocks: the same objective over the held-out blocks
            let h = self.score_drive(&held);
            out.holdout = h.score;
            out.holdout_se = h.score_se;
            if h.score.is_none() {
                out.reason = h.reason.map(|r| format!("held-out time blocks: {r}"));
            }
        }
        out
    }

    /// Whether every term compares with truth (the objectives that time blocks split).
    pub fn all_truth(&self) -> bool {
        !self.terms.is_empty() && self.terms.iter().all(|(t, _)| t.needs_truth())
    }

    /// Score one drive run at the phases of an outage plan (`per_phase[j]`: the metrics with
    /// phase `j`'s windows): with one phase, [`Objective::score_drive`]; with several, the
    /// fitting phases (even `j`) pooled into `score` (their windows together: one RMS over all
    /// of them, the other sums added), the held-out phases (odd `j`) into `holdout`. A
    /// divergence in any fitting phase is the candidate's.
    pub fn score_phases(&self, per_phase: &[CandidateMetrics]) -> DriveScore {
        if per_phase.len() <= 1 {
            return per_phase
                .first()
                .map_or_else(|| self.score_drive(&CandidateMetrics::default()), |m| self.score_drive(m));
        }
        let fit = pool(per_phase.iter().step_by(2));
        let held = pool(per_phase.iter().skip(1).step_by(2));
        let mut s = self.score_drive(&fit);
        let h = self.score_drive(&held);
        s.holdout = h.score;
        s.holdout_se = h.score_se;
        s.windows = per_phase.iter().map(|m| m.outage_drift_2d_m.count).collect();
        if s.score.is_some() && h.score.is_none() {
            // the fitting phases score, the held-out ones do not: say why in the reason
            s.reason = h.reason.map(|r| format!("held-out phases: {r}"));
        }
        s
    }

    /// Score one drive whole: every phase's windows pooled into `score` (no held-out part).
    /// `held_out`: the drive is a held-out drive, its score is also its `holdout`.
    pub fn score_whole(&self, per_phase: &[CandidateMetrics], held_out: bool) -> DriveScore {
        let mut s = self.score_drive(&pool(per_phase.iter()));
        s.windows = if self.needs_outage() {
            vec![per_phase.iter().map(|m| m.outage_drift_2d_m.count).sum()]
        } else {
            Vec::new()
        };
        if held_out {
            s.held_out_drive = true;
            s.holdout = s.score;
            s.holdout_se = s.score_se;
        }
        s
    }

    /// Combine per-drive scores: the mean over the fitted drives (all but the held-out ones);
    /// +∞ with the first reason when any of them has no score.
    pub fn combine(per_drive: &[DriveScore], drives: &[usize]) -> (f64, Option<String>) {
        let mut sum = 0.0;
        let mut n = 0usize;
        for (d, s) in drives.iter().zip(per_drive) {
            if s.held_out_drive {
                continue;
            }
            match s.score {
                Some(v) => sum += v,
                None => {
                    let r = s.reason.clone().unwrap_or_else(|| "no score".into());
                    return (f64::INFINITY, Some(format!("drive {d}: {r}")));
                }
            }
            n += 1;
        }
        if n == 0 {
            return (f64::INFINITY, Some("no drive".into()));
        }
        (sum / n as f64, None)
    }
}

/// Windows-fitting and held-out score combinations over drives: the mean over drives of each
/// drive's held-out score (None when a drive has none).
/// With held-out drives: the mean of their scores.
pub fn combine_holdout(per_drive: &[DriveScore]) -> Option<f64> {
    let per_drive = holdout_side(per_drive);
    if per_drive.is_empty() {
        return None;
    }
    let mut sum = 0.0;
    for d in &per_drive {
        sum += d.holdout?;
    }
    Some(sum / per_drive.len() as f64)
}

/// The standard error of the mean over drives of `score` (`holdout`: of the held-out
/// scores): √(Σ se²) / n; None when a drive has none.
pub fn combine_se(per_drive: &[DriveScore], holdout: bool) -> Option<f64> {
    let per_drive: Vec<&DriveScore> =
        if holdout { holdout_side(per_drive) } else { per_drive.iter().filter(|d| !d.held_out_drive).collect() };
    if per_drive.is_empty() {
        return None;
    }
    let mut sum = 0.0;
    for d in &per_drive {
        let se = if holdout { d.holdout_se? } else { d.score_se? };
        sum += se * se;
    }
    Some(sum.sqrt() / per_drive.len() as f64)
}

/// The drives a held-out score is made of: the held-out drives where there are any, else every
/// drive (each with its own held-out phases or time blocks).
fn holdout_side(per_drive: &[DriveScore]) -> Vec<&DriveScore> {
    if per_drive.iter().any(|d| d.held_out_drive) {
        per_drive.iter().filter(|d| d.held_out_drive).collect()
    } else {
        per_drive.iter().collect()
    }
}

/// The metrics of several runs of one candidate on one drive as one run's: every sum added,
/// in order (so that the pooled score is the same bit for bit wherever it is computed), the
/// first divergence kept.
pub fn pool<'a>(runs: impl IntoIterator<Item = &'a CandidateMetrics>) -> CandidateMetrics {
    use egi_kernels::metrics::{ErrorSums, InnovationStats, TruthErrors};
    fn es(a: &mut ErrorSums, b: &ErrorSums) {
        a.count += b.count;
        a.sum += b.sum;
        a.sum_sq += b.sum_sq;
        a.max_abs = a.max_abs.max(b.max_abs);
    }
    fn inn(a: &mut InnovationStats, b: &InnovationStats) {
        a.count += b.count;
        a.nis_sum += b.nis_sum;
        a.nll_sum += b.nll_sum;
        a.dim = a.dim.max(b.dim);
        a.rejected += b.rejected;
    }
    fn truth(a: &mut TruthErrors, b: &TruthErrors) {
        es(&mut a.pos_2d_m, &b.pos_2d_m);
        es(&mut a.pos_3d_m, &b.pos_3d_m);
        es(&mut a.vel_2d_m_s, &b.vel_2d_m_s);
        es(&mut a.vel_3d_m_s, &b.vel_3d_m_s);
        es(&mut a.roll_rad, &b.roll_rad);
        es(&mut a.pitch_rad, &b.pitch_rad);
        es(&mut a.heading_rad, &b.heading_rad);
    }
    let mut m = CandidateMetrics::default();
    for r in runs {
        es(&mut m.pos_2d_m, &r.pos_2d_m);
        es(&mut m.pos_3d_m, &r.pos_3d_m);
        es(&mut m.vel_2d_m_s, &r.vel_2d_m_s);
        es(&mut m.vel_3d_m_s, &r.vel_3d_m_s);
        es(&mut m.roll_rad, &r.roll_rad);
        es(&mut m.pitch_rad, &r.pitch_rad);
        es(&mut m.heading_rad, &r.heading_rad);
        truth(&mut m.held_out, &r.held_out);
        m.block_spread[0].merge(&r.block_spread[0]);
        m.block_spread[1].merge(&r.block_spread[1]);
        truth(&mut m.at_gnss, &r.at_gnss);
        inn(&mut m.gnss, &r.gnss);
        inn(&mut m.zupt, &r.zupt);
        inn(&mut m.nhc, &r.nhc);
        inn(&mut m.zihr, &r.zihr);
        es(&mut m.outage_drift_2d_m, &r.outage_drift_2d_m);
        es(&mut m.outage_max_2d_m, &r.outage_max_2d_m);
        m.outage_spread.count += r.outage_spread.count;
        m.outage_spread.max_pow4 += r.outage_spread.max_pow4;
        m.outage_spread.end_pow4 += r.outage_spread.end_pow4;
        m.steps += r.steps;
        if m.diverged.is_none() {
            m.diverged = r.diverged;
        }
        m.gaps = r.gaps;
        m.final_nav = r.final_nav;
    }
    m
}

impl fmt::Display for Objective {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let [(t, w)] = self.terms.as_slice() {
            if *w == 1.0 {
                return f.write_str(t.name());
            }
        }
        let parts: Vec<String> = self.terms.iter().map(|(t, w)| format!("{}={}", t.name(), w)).collect();
        f.write_str(&parts.join(","))
    }
}

impl FromStr for Objective {
    type Err = String;
    /// `rmse2d`, `nll`, … or a weighted sum `rmse2d=1,heading=0.5` (optionally prefixed
    /// `weighted:`).
    fn from_str(s: &str) -> Result<Self, String> {
        let s = s.trim();
        let body = s.strip_prefix("weighted:").unwrap_or(s);
        if !body.contains('=') && !body.contains(',') {
            return Ok(Objective::single(body.parse()?));
        }
        let mut terms = Vec::new();
        for part in body.split(',') {
            let (name, w) =
                part.split_once('=').ok_or_else(|| format!("objective term `{part}`: expected `name=weight`"))?;
            let t: Term = name.parse()?;
            let w: f64 =
                w.trim().parse().map_err(|_| format!("objective term `{part}`: weight `{w}` is not a number"))?;
            if terms.iter().any(|(u, _)| *u == t) {
                return Err(format!("objective term `{}` listed twice", t.name()));
            }
            terms.push((t, w));
        }
        let o = Objective { terms };
        o.validate()?;
        Ok(o)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use egi_kernels::metrics::{Divergence, DivergenceReason};

    fn metrics() -> CandidateMetrics {
        let mut m = CandidateMetrics::default();
        for e in [3.0, 4.0] {
            m.pos_2d_m.add(e);
            m.heading_rad.add(e * DEG);
        }
        m.gnss.count = 4;
        m.gnss.dim = 3;
        m.gnss.nis_sum = 4.0 * 3.0 * 1.5;
        m.gnss.nll_sum = 10.0;
        m
    }

    #[test]
    fn terms_and_weighted_sums() {
        let m = metrics();
        let rms = (12.5f64).sqrt();
        assert!((Term::Rmse2d.value(&m) - rms).abs() < 1e-12);
        assert!((Term::Heading.value(&m) - rms).abs() < 1e-9);
        assert!((Term::Nis.value(&m) - 0.5).abs() < 1e-12);
        assert!((Term::Nll.value(&m) - 2.5).abs() < 1e-12);
        let o: Objective = "rmse2d=2,nis=1".parse().unwrap();
        assert_eq!(o.to_string(), "rmse2d=2,nis=1");
        let s = o.score_drive(&m);
        assert!((s.score.unwrap() - (2.0 * rms + 0.5)).abs() < 1e-12);
        assert_eq!("heading".parse::<Objective>().unwrap(), Objective::single(Term::Heading));
        assert!("rmse4d".parse::<Objective>().unwrap_err().contains("rmse4d"));
        assert!("rmse2d=-1".parse::<Objective>().is_err());
        assert!("rmse2d=1,rmse2d=2".parse::<Objective>().is_err());
    }

    #[test]
    fn diverged_undefined_and_broken_are_told_apart() {
        let o = Objective::default();
        let mut m = metrics();
        m.diverged = Some(Divergence { step: 7, t_s: 1.5, reason: DivergenceReason::NegativeVariance });
        let s = o.score_drive(&m);
        assert!(s.diverged && s.score.is_none());
        assert!(s.reason.unwrap().contains("negative variance at t = 1.500 s"));

        let s = o.score_drive(&CandidateMetrics::default());
        assert!(!s.diverged && s.reason.unwrap().contains("no truth"));

        let mut m = metrics();
        m.pos_2d_m.sum_sq = f64::NAN;
        let s = o.score_drive(&m);
        assert!(s.diverged && s.reason.as_deref().unwrap().contains("non-finite"));

        let ok = o.score_drive(&metrics());
        let (mean, r) = Objective::combine(&[ok.clone(), ok.clone()], &[0, 1]);
        assert_eq!((mean, r), (ok.score.unwrap(), None));
        let (inf, r) = Objective::combine(&[ok, s], &[0, 3]);
        assert!(inf.is_infinite() && r.unwrap().starts_with("drive 3:"));
    }
}
