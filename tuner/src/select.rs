//! Picking the result among scored candidates so that it holds on the parts of the drive that
//! were not fitted, and telling apart differences that are noise.
//!
//! With an outage objective run at several phases (`SweepSpec::outage_phases`), every
//! candidate has a *fitting* score (its windows at the even phases) with a standard error from
//! the spread over those windows, and a *held-out* score (the odd phases' windows, at other
//! times of the same drive). The lowest fitting score alone overfits the windows it is made
//! of, and more so the more candidates a search tries; [`pick`] takes, among the candidates
//! whose fitting score is within the noise of the lowest one (its standard error), the one
//! with the lowest held-out score. More budget adds candidates within the noise, each a new
//! chance of a better held-out score, instead of a lower fitting score that the noise made.

use serde::{Deserialize, Serialize};

/// Where the held-out score of the pick becomes a warning: more than this much worse than its
/// fitting score (relative).
pub const HOLDOUT_WARN_REL: f64 = 0.30;

/// Fewest windows the fitting (and the held-out) phases must hold together on the train drives
/// for an outage score to judge candidates by.
pub const MIN_WINDOWS: u64 = 6;

/// One candidate as [`pick`] sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scored {
    pub id: u64,
    /// Fitting score (lower is better); not finite = out of the running.
    pub fit: f64,
    /// Standard error of `fit` (None: unknown, taken as 0).
    pub fit_se: Option<f64>,
    /// Held-out score, if the sweep has one.
    pub holdout: Option<f64>,
}

/// The rule [`pick`] applies, in words (for `best.toml` and the summary).
pub const RULE: &str =
    "lowest held-out score among the candidates whose fitting score is within one standard error of the lowest";

/// The index in `c` of the candidate to report. The lowest fitting score `f₀` (ties: lowest id)
/// with standard error `s₀` sets the band `fit ≤ f₀ + s₀`; in it, the lowest held-out score wins
/// (ties: lower fitting score, then lower id). Without held-out scores, or a band with none,
/// the lowest fitting score is the pick. None when no fitting score is finite.
pub fn pick(c: &[Scored]) -> Option<usize> {
    let best = (0..c.len())
        .filter(|&i| c[i].fit.is_finite())
        .min_by(|&a, &b| c[a].fit.total_cmp(&c[b].fit).then(c[a].id.cmp(&c[b].id)))?;
    let band = c[best].fit + c[best].fit_se.filter(|s| s.is_finite() && *s > 0.0).unwrap_or(0.0);
    let held = |i: usize| c[i].holdout.filter(|h| h.is_finite());
    (0..c.len())
        .filter(|&i| c[i].fit.is_finite() && c[i].fit <= band && held(i).is_some())
        .min_by(|&a, &b| {
            let (ha, hb) = (held(a).unwrap_or(f64::INFINITY), held(b).unwrap_or(f64::INFINITY));
            ha.total_cmp(&hb).then(c[a].fit.total_cmp(&c[b].fit)).then(c[a].id.cmp(&c[b].id))
        })
        .or(Some(best))
}

/// Whether two scores differ beyond their noise: |a − b| > 2·√(se_a² + se_b²) (about 95 % for
/// independent errors). None when either standard error is unknown.
pub fn differ_beyond_noise(a: f64, se_a: Option<f64>, b: f64, se_b: Option<f64>) -> Option<bool> {
    let (sa, sb) = (se_a?, se_b?);
    Some((a - b).abs() > 2.0 * sa.hypot(sb))
}

/// The first two candidates of a leaderboard (by fitting score) and whether they differ
/// beyond noise.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TopTwo {
    pub first_id: u64,
    pub second_id: u64,
    pub first: f64,
    pub second: f64,
    /// 2·√(se₁² + se₂²), the difference that counts as beyond noise.
    pub noise: Option<f64>,
    pub beyond_noise: Option<bool>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(id: u64, fit: f64, se: f64, holdout: f64) -> Scored {
        Scored { id, fit, fit_se: Some(se), holdout: Some(holdout) }
    }

    /// On a constructed leaderboard: the lowest fitting score overfits (its held-out score is
    /// the worst); the pick is the best held-out score within the lowest fitting score's
    /// standard error, not a better held-out score outside it.
    #[test]
    fn pick_takes_the_best_holdout_within_the_fitting_noise() {
        let c = [
            s(0, 3.00, 0.20, 3.40), // the base
            s(1, 2.10, 0.30, 7.10), // lowest fit, overfits
            s(2, 2.30, 0.25, 3.00), // within 2.10 + 0.30: best held-out there
            s(3, 2.35, 0.25, 3.20), // within, worse held-out
            s(4, 2.60, 0.20, 2.50), // better held-out, but outside the band
            s(5, f64::INFINITY, 0.0, 1.0),
        ];
        assert_eq!(pick(&c).map(|i| c[i].id), Some(2));
    }

    /// More candidates (a bigger budget) that only lower the fitting score by noise do not
    /// move the pick to a worse held-out score.
    #[test]
    fn more_candidates_within_noise_do_not_worsen_the_held_out_score_of_the_pick() {
        let small = vec![s(0, 3.0, 0.2, 3.4), s(1, 2.5, 0.3, 3.1), s(2, 2.7, 0.3, 3.0)];
        let p0 = pick(&small).unwrap();
        let mut big = small.clone();
        big.push(s(3, 2.45, 0.3, 8.0)); // a lower fit by noise, overfitted
        big.push(s(4, 2.9, 0.3, 2.0)); // outside the band
        let p1 = pick(&big).unwrap();
        assert!(big[p1].holdout.unwrap() <= small[p0].holdout.unwrap(), "{:?} vs {:?}", big[p1], small[p0]);
        assert_eq!(big[p1].id, 2);
    }

    #[test]
    fn without_held_out_scores_the_lowest_fit_wins() {
        let c = [
            Scored { id: 4, fit: 1.0, fit_se: None, holdout: None },
            Scored { id: 2, fit: 1.0, fit_se: None, holdout: None },
            Scored { id: 1, fit: 1.5, fit_se: None, holdout: None },
        ];
        assert_eq!(pick(&c).map(|i| c[i].id), Some(2), "ties: lowest id");
        assert_eq!(pick(&[]), None);
        assert_eq!(pick(&[Scored { id: 0, fit: f64::NAN, fit_se: None, holdout: Some(1.0) }]), None);
        // no standard error: the band is the lowest fit itself
        let c = [Scored { id: 0, fit: 1.0, fit_se: None, holdout: Some(5.0) }, s(1, 1.01, 0.5, 1.0)];
        assert_eq!(pick(&c), Some(0));
    }

    #[test]
    fn noise_test_of_two_scores() {
        assert_eq!(differ_beyond_noise(1.0, Some(0.1), 1.5, Some(0.1)), Some(true));
        assert_eq!(differ_beyond_noise(1.0, Some(0.1), 1.2, Some(0.1)), Some(false));
        assert_eq!(differ_beyond_noise(1.0, None, 1.2, Some(0.1)), None);
    }
}
