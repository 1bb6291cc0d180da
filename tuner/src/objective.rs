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
    /// RMS horizontal drift at the end of artificial outage windows, m (no truth needed).
    Outage,
    /// Mean NHC innovation NIS per dimension (no truth needed): how well the INS attitude and
    /// timing agree with a vehicle that does not slide. An IMU time offset shows up here in
    /// every turn.
    Nhc,
}

impl Term {
    pub const ALL: [Term; 8] =
        [Term::Rmse2d, Term::Rmse3d, Term::Velocity, Term::Heading, Term::Nll, Term::Nis, Term::Outage, Term::Nhc];

    pub fn name(self) -> &'static str {
        match self {
            Term::Rmse2d => "rmse2d",
            Term::Rmse3d => "rmse3d",
            Term::Velocity => "velocity",
            Term::Heading => "heading",
            Term::Nll => "nll",
            Term::Nis => "nis",
            Term::Outage => "outage",
            Term::Nhc => "nhc",
        }
    }

    /// Unit of the term's value, for reports.
    pub fn unit(self) -> &'static str {
        match self {
            Term::Rmse2d | Term::Rmse3d | Term::Outage => "m",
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
            Term::Outage => m.outage_drift_2d_m.rmse(),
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
            Term::Outage => m.outage_drift_2d_m.count,
            Term::Nhc => m.nhc.count,
        }
    }

    /// Why the term is undefined (for the reason column).
    fn missing(self) -> &'static str {
        match self {
            Term::Rmse2d | Term::Rmse3d | Term::Velocity | Term::Heading => "no truth comparisons",
            Term::Nll | Term::Nis => "no GNSS updates",
            Term::Outage => "no outage windows scored",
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
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DriveScore {
    /// The objective's value; `None` when diverged or undefined.
    pub score: Option<f64>,
    /// Why there is no score.
    pub reason: Option<String>,
    /// True when the filter diverged (as opposed to an undefined objective).
    pub diverged: bool,
    /// Headline metrics, for the leaderboard (each `None` when undefined).
    pub summary: MetricSummary,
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
            outage_drift_rms_m: finite(Term::Outage.value(m)),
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
        self.terms.iter().any(|(t, _)| *t == Term::Outage)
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
        if let Some(d) = &m.diverged {
            return DriveScore {
                score: None,
                reason: Some(format!("{} at t = {:.3} s (step {})", d.reason.name(), d.t_s, d.step)),
                diverged: true,
                summary,
            };
        }
        let mut s = 0.0;
        for (t, w) in &self.terms {
            let v = t.value(m);
            if !v.is_finite() && t.samples(m) > 0 {
                // Sums that hold NaN or ∞ although the filter did not flag itself: a broken
                // run, scored like a diverged one.
                return DriveScore {
                    score: None,
                    reason: Some(format!(
                        "objective `{}` is {v} over {} samples (non-finite metrics)",
                        t.name(),
                        t.samples(m)
                    )),
                    diverged: true,
                    summary,
                };
            }
            if !v.is_finite() {
                return DriveScore {
                    score: None,
                    reason: Some(format!("objective `{}` undefined: {}", t.name(), t.missing())),
                    diverged: false,
                    summary,
                };
            }
            s += w * v;
        }
        DriveScore { score: Some(s), reason: None, diverged: false, summary }
    }

    /// Combine per-drive scores: the mean over drives; +∞ with the first reason when any
    /// drive has no score.
    pub fn combine(per_drive: &[DriveScore], drives: &[usize]) -> (f64, Option<String>) {
        let mut sum = 0.0;
        for (d, s) in drives.iter().zip(per_drive) {
            match s.score {
                Some(v) => sum += v,
                None => {
                    let r = s.reason.clone().unwrap_or_else(|| "no score".into());
                    return (f64::INFINITY, Some(format!("drive {d}: {r}")));
                }
            }
        }
        if per_drive.is_empty() {
            return (f64::INFINITY, Some("no drive".into()));
        }
        (sum / per_drive.len() as f64, None)
    }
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
