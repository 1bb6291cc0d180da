//! Files a sweep writes: `leaderboard.csv`, `leaderboard.json`, `sensitivity.csv`,
//! `recheck.csv`, and readers for the leaderboard (so other tools, and the tests, can load
//! it back).

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::TunerError;
use crate::objective::DriveScore;

/// Where a candidate came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Phase {
    /// The base config itself.
    Base,
    /// The strategy's points.
    Search,
    /// The 1-D τ refinement around the best.
    Tau,
    /// Probes around the optimum for the sensitivity table.
    Sensitivity,
    /// Existing candidates re-run on the validation drives.
    Validation,
    /// Existing candidates re-run on the reference backend.
    Recheck,
}

impl Phase {
    pub fn name(self) -> &'static str {
        match self {
            Phase::Base => "base",
            Phase::Search => "search",
            Phase::Tau => "tau",
            Phase::Sensitivity => "sensitivity",
            Phase::Validation => "validation",
            Phase::Recheck => "recheck",
        }
    }
    pub fn from_name(s: &str) -> Option<Self> {
        [Phase::Base, Phase::Search, Phase::Tau, Phase::Sensitivity, Phase::Validation, Phase::Recheck]
            .into_iter()
            .find(|p| p.name() == s)
    }
}

/// One candidate of the leaderboard.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LeaderboardEntry {
    pub id: u64,
    pub phase: Phase,
    /// True for the base config (its values are read from it, not applied).
    pub base: bool,
    /// (parameter name with unit, user value), in the space's order.
    pub params: Vec<(String, f64)>,
    /// Mean objective over the train drives; `None` = +∞ (diverged or undefined).
    pub score: Option<f64>,
    pub diverged: bool,
    pub reason: Option<String>,
    pub validation_score: Option<f64>,
    /// Standard error of `score` (outage objectives: from the spread over the windows).
    #[serde(default)]
    pub score_se: Option<f64>,
    /// The score on the held-out outage phases of the train drives (outage objectives at
    /// several phases; `score` is on the fitting phases).
    #[serde(default)]
    pub holdout_score: Option<f64>,
    /// Per train drive: score and headline metrics.
    #[serde(default)]
    pub per_drive: Vec<DriveScore>,
}

impl LeaderboardEntry {
    pub fn score_or_inf(&self) -> f64 {
        self.score.unwrap_or(f64::INFINITY)
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Leaderboard {
    pub objective: String,
    pub strategy: String,
    pub seed: u64,
    pub backend: String,
    pub parameters: Vec<String>,
    pub best_id: Option<u64>,
    /// Which solution the scores are of (`forward` when absent).
    #[serde(default)]
    pub scored_on: crate::backend::Scoring,
    /// The first two candidates by score and whether they differ beyond the noise of their
    /// scores (outage objectives; None without a noise estimate or with fewer than two).
    #[serde(default)]
    pub top_two: Option<crate::select::TopTwo>,
    /// Sorted by score (ascending, +∞ last), then id.
    pub entries: Vec<LeaderboardEntry>,
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn fmt_f64(v: f64) -> String {
    format!("{v}")
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map(fmt_f64).unwrap_or_default()
}

impl Leaderboard {
    pub fn to_csv(&self) -> String {
        let mut s = String::from("id,phase");
        for p in &self.parameters {
            s.push(',');
            s.push_str(p);
        }
        // a smoothed sweep's scores are named so in the header: `smoothed_score`
        s.push_str(match self.scored_on {
            crate::backend::Scoring::Forward => ",score,diverged,reason,validation_score,score_se,holdout_score\n",
            crate::backend::Scoring::Smoothed => {
                ",smoothed_score,diverged,reason,smoothed_validation_score,smoothed_score_se,smoothed_holdout_score\n"
            }
        });
        for e in &self.entries {
            let _ = write!(s, "{},{}", e.id, e.phase.name());
            for (_, v) in &e.params {
                let _ = write!(s, ",{}", fmt_f64(*v));
            }
            let score = e.score.map_or_else(|| "inf".to_string(), fmt_f64);
            let _ = writeln!(
                s,
                ",{},{},{},{},{},{}",
                score,
                e.diverged,
                csv_field(e.reason.as_deref().unwrap_or("")),
                fmt_opt(e.validation_score),
                fmt_opt(e.score_se),
                fmt_opt(e.holdout_score)
            );
        }
        s
    }

    pub fn write(&self, dir: &Path) -> Result<(), TunerError> {
        let csv = dir.join("leaderboard.csv");
        std::fs::write(&csv, self.to_csv()).map_err(|e| TunerError::io(&csv, e))?;
        let json = dir.join("leaderboard.json");
        let text = serde_json::to_string_pretty(self).map_err(|e| TunerError::Encode {
            path: json.clone(),
            what: "leaderboard".into(),
            msg: e.to_string(),
        })?;
        std::fs::write(&json, text).map_err(|e| TunerError::io(&json, e))
    }

    pub fn read_json(path: &Path) -> Result<Self, TunerError> {
        let text = std::fs::read_to_string(path).map_err(|e| TunerError::io(path, e))?;
        serde_json::from_str(&text).map_err(|e| TunerError::Journal {
            path: path.into(),
            line: e.line(),
            msg: e.to_string(),
        })
    }

    /// Read a `leaderboard.csv` back (per-drive details are not in the CSV).
    pub fn read_csv(path: &Path) -> Result<Vec<LeaderboardEntry>, TunerError> {
        let text = std::fs::read_to_string(path).map_err(|e| TunerError::io(path, e))?;
        let bad = |line: usize, msg: String| TunerError::Journal { path: path.into(), line, msg };
        let mut lines = text.lines().enumerate();
        let (_, header) = lines.next().ok_or_else(|| bad(1, "empty file".into()))?;
        let cols = split_csv(header);
        let n = cols.len();
        // the score column and the three after it (older files end there; newer ones add the
        // standard error and the held-out score)
        let tail = if n >= 8 && ["score_se", "smoothed_score_se"].contains(&cols[n - 2].as_str()) { 6 } else { 4 };
        if n < tail + 2
            || cols[0] != "id"
            || cols[1] != "phase"
            || !["score", "smoothed_score"].contains(&cols[n - tail].as_str())
        {
            return Err(bad(1, "not a leaderboard header".into()));
        }
        let names: Vec<String> = cols[2..n - tail].to_vec();
        let k = n - tail;
        let mut out = Vec::new();
        for (i, line) in lines {
            let ln = i + 1;
            let f = split_csv(line);
            if f.len() != n {
                return Err(bad(ln, format!("expected {n} fields, found {}", f.len())));
            }
            let num = |j: usize| -> Result<f64, TunerError> {
                f[j].parse::<f64>().map_err(|_| bad(ln, format!("column `{}`: `{}` is not a number", cols[j], f[j])))
            };
            let id = f[0].parse().map_err(|_| bad(ln, format!("bad id `{}`", f[0])))?;
            let phase = Phase::from_name(&f[1]).ok_or_else(|| bad(ln, format!("bad phase `{}`", f[1])))?;
            let mut params = Vec::new();
            for (k, name) in names.iter().enumerate() {
                params.push((name.clone(), num(2 + k)?));
            }
            let score = num(k)?;
            let diverged = f[k + 1] == "true";
            let opt = |j: usize| -> Result<Option<f64>, TunerError> {
                if j >= n || f[j].is_empty() {
                    Ok(None)
                } else {
                    num(j).map(Some)
                }
            };
            out.push(LeaderboardEntry {
                id,
                phase,
                base: phase == Phase::Base,
                params,
                score: score.is_finite().then_some(score),
                diverged,
                reason: (!f[k + 2].is_empty()).then(|| f[k + 2].clone()),
                validation_score: opt(k + 3)?,
                score_se: if tail == 6 { opt(k + 4)? } else { None },
                holdout_score: if tail == 6 { opt(k + 5)? } else { None },
                per_drive: Vec::new(),
            });
        }
        Ok(out)
    }
}

/// Split one CSV line (RFC 4180 quoting).
fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            (true, '"') => quoted = false,
            (false, '"') if cur.is_empty() => quoted = true,
            (false, ',') => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// One probe of the sensitivity table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensitivityRow {
    pub parameter: String,
    /// Offset from the optimum in normalised units (0 = the optimum).
    pub offset_norm: f64,
    pub value: f64,
    pub score: f64,
    /// score − best score.
    pub delta_score: f64,
    pub reason: Option<String>,
    /// Standard error of `score` (outage objectives: over the windows).
    #[serde(default)]
    pub score_se: Option<f64>,
    /// Whether `score` differs from the optimum's beyond noise (2 standard errors of the
    /// difference); None at the optimum itself or without a noise estimate.
    #[serde(default)]
    pub beyond_noise: Option<bool>,
}

pub fn write_sensitivity(dir: &Path, rows: &[SensitivityRow]) -> Result<(), TunerError> {
    let mut s = String::from("parameter,offset_norm,value,score,delta_score,reason,score_se,beyond_noise\n");
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{}",
            r.parameter,
            fmt_f64(r.offset_norm),
            fmt_f64(r.value),
            fmt_f64(r.score),
            fmt_f64(r.delta_score),
            csv_field(r.reason.as_deref().unwrap_or("")),
            fmt_opt(r.score_se),
            r.beyond_noise.map_or(String::new(), |b| b.to_string())
        );
    }
    let p = dir.join("sensitivity.csv");
    std::fs::write(&p, s).map_err(|e| TunerError::io(&p, e))
}

/// One re-checked candidate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecheckRow {
    pub id: u64,
    pub batch_score: f64,
    pub reference_score: f64,
    pub rel_diff: f64,
    pub within_budget: bool,
}

pub fn write_recheck(dir: &Path, budget_rel: f64, rows: &[RecheckRow]) -> Result<(), TunerError> {
    let mut s = format!("# budget_rel = {budget_rel}\nid,batch_score,reference_score,rel_diff,within_budget\n");
    for r in rows {
        let _ = writeln!(
            s,
            "{},{},{},{},{}",
            r.id,
            fmt_f64(r.batch_score),
            fmt_f64(r.reference_score),
            fmt_f64(r.rel_diff),
            r.within_budget
        );
    }
    let p = dir.join("recheck.csv");
    std::fs::write(&p, s).map_err(|e| TunerError::io(&p, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_quoting_round_trips() {
        let f = split_csv(&format!("1,{},x", csv_field("a, \"b\"")));
        assert_eq!(f, vec!["1", "a, \"b\"", "x"]);
    }
}
