//! Picking the result among scored candidates so that it holds on the parts of the drive that
//! were not fitted, and telling apart differences that are noise.
//!
//! With an outage objective run at several phases (`SweepSpec::outage_phases`), every
//! candidate has a *fitting* score (its windows at the even phases) with a standard error from
//! the spread over those windows, and a *held-out* score (the odd phases' windows, at other
//! times of the same drive). The lowest fitting score alone overfits the windows it is made
//! of, and more so the more candidates a search tries. Both rules of [`pick`] start from the
//! band of candidates whose fitting score is within one standard error of the lowest one:
//!
//! - [`PickRule::Parsimony`] takes the candidate of the band closest to the base
//!   config in the space's normalised coordinates (`sweep::parsimony_coords`: τ, a delay to be
//!   estimated, does not count): the "simplest model" of the classical one-standard-error rule. The held-out score plays no part in the pick, so it stays an
//!   honest check of it. A bigger search can move the pick further from the base only when
//!   one of the new candidates fits better than the old pick by more than its own standard
//!   error (the band otherwise keeps the old pick, and the new candidates in it can only be
//!   closer); candidates that only fit the windows' noise a little better move nothing.
//! - [`PickRule::HoldoutInBand`] (the default) takes the band's lowest held-out score, which
//!   makes that score a selection score. On the walk (BENCHMARKS.md, "Issue 24") its band
//!   narrowed as the budget grew, and before the GNSS judgment 4096 candidates held out worse
//!   than 128 (0.504 against 0.437 m); on today's filter +2 % (0.460 → 0.469 m). It stays the
//!   default because it tuned better than parsimony on both drives measured, on the held-out
//!   windows and on outage plans no sweep scored (walk: 0.460 against 0.552 m held out with
//!   128 candidates; the simulated MEMS car 0.408 against 0.610 m).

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
    /// Standard error of `holdout` (None: unknown, taken as 0).
    pub holdout_se: Option<f64>,
    /// Distance from the base config in the space's normalised coordinates
    /// ([`normalised_distance`]); [`PickRule::Parsimony`] needs it.
    pub base_dist: Option<f64>,
}

/// How [`pick`] chooses within the fitting score's noise band.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PickRule {
    /// The band's candidate closest to the base config (normalised coordinates of the space).
    Parsimony,
    /// The band's lowest held-out score (the default, and the rule of sweeps whose state file
    /// names none).
    #[default]
    HoldoutInBand,
    /// The one-standard-error rule on the held-out score: among the candidates whose held-out
    /// score is within one standard error of the lowest, the lowest fitting score.
    FitInHoldoutBand,
}

impl PickRule {
    pub const ALL: [PickRule; 3] = [PickRule::Parsimony, PickRule::HoldoutInBand, PickRule::FitInHoldoutBand];

    /// The name on the command line (`egi tune --pick-rule`) and in state files.
    pub fn name(self) -> &'static str {
        match self {
            PickRule::Parsimony => "parsimony",
            PickRule::HoldoutInBand => "holdout-in-band",
            PickRule::FitInHoldoutBand => "fit-in-holdout-band",
        }
    }

    /// The rule in words (for `best.toml` and the summary).
    pub fn describe(self) -> &'static str {
        match self {
            PickRule::Parsimony => {
                "parsimony (one-standard-error rule): the candidate closest to the base config in the space's normalised coordinates (every free parameter but the IMU time offset) among those whose fitting score is within one standard error of the lowest; the held-out score is not used to pick"
            }
            PickRule::HoldoutInBand => {
                "holdout-in-band: lowest held-out score among the candidates whose fitting score is within one standard error of the lowest"
            }
            PickRule::FitInHoldoutBand => {
                "fit-in-holdout-band (one-standard-error rule on the held-out score): lowest fitting score among the candidates whose held-out score is within one standard error of the lowest"
            }
        }
    }

    /// The rule of a state file that names none: the one sweeps were started with before the
    /// rule was recorded (so that they resume as they began).
    pub fn legacy() -> PickRule {
        PickRule::HoldoutInBand
    }
}

impl std::fmt::Display for PickRule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for PickRule {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        PickRule::ALL.into_iter().find(|r| r.name() == s).ok_or_else(|| {
            format!(
                "unknown pick rule {s:?} ({})",
                PickRule::ALL.iter().map(|r| r.name()).collect::<Vec<_>>().join(", ")
            )
        })
    }
}

/// The band of [`pick`]: the indices of the candidates whose fitting score is within one
/// standard error of the lowest (`fit ≤ f₀ + s₀`, `f₀` the lowest finite fitting score, ties:
/// lowest id; an unknown standard error counts as 0), and the index of `f₀`'s candidate.
/// None when no fitting score is finite.
pub fn band(c: &[Scored]) -> Option<(Vec<usize>, usize)> {
    let best = (0..c.len())
        .filter(|&i| c[i].fit.is_finite())
        .min_by(|&a, &b| c[a].fit.total_cmp(&c[b].fit).then(c[a].id.cmp(&c[b].id)))?;
    let top = c[best].fit + c[best].fit_se.filter(|s| s.is_finite() && *s > 0.0).unwrap_or(0.0);
    Some(((0..c.len()).filter(|&i| c[i].fit.is_finite() && c[i].fit <= top).collect(), best))
}

/// The index in `c` of the candidate to report under `rule`, in the band of [`band`]:
/// - [`PickRule::Parsimony`]: the smallest distance to the base (ties: lower fitting score,
///   then lower id); candidates without a distance are not in the running, and a band where
///   none has one gives the lowest fitting score;
/// - [`PickRule::HoldoutInBand`]: the lowest held-out score (ties: lower fitting score, then
///   lower id); without held-out scores, or a band with none, the lowest fitting score.
///
/// None when no fitting score is finite.
pub fn pick(c: &[Scored], rule: PickRule) -> Option<usize> {
    if rule == PickRule::FitInHoldoutBand {
        return pick_in_holdout_band(c);
    }
    let (band, best) = band(c)?;
    let key = |i: usize| {
        match rule {
            PickRule::Parsimony => c[i].base_dist,
            PickRule::HoldoutInBand | PickRule::FitInHoldoutBand => c[i].holdout,
        }
        .filter(|v| v.is_finite())
    };
    band.into_iter()
        .filter(|&i| key(i).is_some())
        .min_by(|&a, &b| {
            let (ka, kb) = (key(a).unwrap_or(f64::INFINITY), key(b).unwrap_or(f64::INFINITY));
            ka.total_cmp(&kb).then(c[a].fit.total_cmp(&c[b].fit)).then(c[a].id.cmp(&c[b].id))
        })
        .or(Some(best))
}

/// [`PickRule::FitInHoldoutBand`]: among the candidates with a finite fitting score and a
/// held-out score within one standard error of the lowest held-out score (`h ≤ h₀ + s₀`, an
/// unknown standard error taken as 0), the lowest fitting score (ties: lower held-out score,
/// then lower id); without held-out scores, the lowest fitting score.
fn pick_in_holdout_band(c: &[Scored]) -> Option<usize> {
    let (_, lowest_fit) = band(c)?;
    let held = |i: usize| c[i].holdout.filter(|h| h.is_finite() && c[i].fit.is_finite());
    let Some(h0) = (0..c.len())
        .filter(|&i| held(i).is_some())
        .min_by(|&a, &b| held(a).unwrap().total_cmp(&held(b).unwrap()).then(c[a].id.cmp(&c[b].id)))
    else {
        return Some(lowest_fit);
    };
    let top = held(h0).unwrap() + c[h0].holdout_se.filter(|s| s.is_finite() && *s > 0.0).unwrap_or(0.0);
    (0..c.len()).filter(|&i| held(i).is_some_and(|h| h <= top)).min_by(|&a, &b| {
        c[a].fit.total_cmp(&c[b].fit).then(held(a).unwrap().total_cmp(&held(b).unwrap())).then(c[a].id.cmp(&c[b].id))
    })
}

/// Euclidean distance between two points of a space's normalised coordinates
/// (`SearchSpace::encode`: every free parameter on [0, 1], log ones by their logarithm).
pub fn normalised_distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f64>().sqrt()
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
        Scored { id, fit, fit_se: Some(se), holdout: Some(holdout), holdout_se: None, base_dist: None }
    }

    /// A candidate with a distance from the base and no held-out score.
    fn d(id: u64, fit: f64, se: f64, dist: f64) -> Scored {
        Scored { id, fit, fit_se: Some(se), holdout: None, holdout_se: None, base_dist: Some(dist) }
    }

    /// On a constructed leaderboard: the lowest fitting score overfits (its held-out score is
    /// the worst); the old rule's pick is the best held-out score within the lowest fitting
    /// score's standard error, not a better held-out score outside it.
    #[test]
    fn holdout_in_band_takes_the_best_holdout_within_the_fitting_noise() {
        let c = [
            s(0, 3.00, 0.20, 3.40), // the base
            s(1, 2.10, 0.30, 7.10), // lowest fit, overfits
            s(2, 2.30, 0.25, 3.00), // within 2.10 + 0.30: best held-out there
            s(3, 2.35, 0.25, 3.20), // within, worse held-out
            s(4, 2.60, 0.20, 2.50), // better held-out, but outside the band
            s(5, f64::INFINITY, 0.0, 1.0),
        ];
        assert_eq!(pick(&c, PickRule::HoldoutInBand).map(|i| c[i].id), Some(2));
    }

    /// On a constructed leaderboard: the lowest held-out score is itself noise; the rule
    /// takes the lowest fitting score among the candidates whose held-out score is within the
    /// lowest one's standard error, not the lowest fit outside it.
    #[test]
    fn fit_in_holdout_band_takes_the_lowest_fit_within_the_held_out_noise() {
        let h = |id, fit, holdout, holdout_se| Scored {
            id,
            fit,
            fit_se: Some(0.2),
            holdout: Some(holdout),
            holdout_se: Some(holdout_se),
            base_dist: None,
        };
        let c = [
            h(0, 3.00, 3.40, 0.3),         // the base
            h(1, 2.10, 7.10, 0.5),         // lowest fit, holds out badly
            h(2, 2.60, 2.50, 0.4),         // lowest held-out: the band reaches 2.90
            h(3, 2.40, 2.85, 0.4),         // within the band, lower fit: the pick
            h(4, 2.45, 2.80, 0.4),         // within, higher fit
            h(5, 2.20, 2.95, 0.1),         // lower fit still, but outside the band
            h(6, f64::INFINITY, 1.0, 0.1), // no fitting score: out of the running, and not h₀
        ];
        assert_eq!(pick(&c, PickRule::FitInHoldoutBand).map(|i| c[i].id), Some(3));
        assert_eq!(pick(&c, PickRule::HoldoutInBand).map(|i| c[i].id), Some(5), "the band 2.10 + 0.2 holds 1 and 5");
        // an unknown held-out standard error: the band is the lowest held-out score itself
        let mut d = c;
        d[2].holdout_se = None;
        assert_eq!(pick(&d, PickRule::FitInHoldoutBand).map(|i| d[i].id), Some(2));
        // without held-out scores: the lowest fitting score
        let n: Vec<Scored> = c.iter().map(|x| Scored { holdout: None, ..*x }).collect();
        assert_eq!(pick(&n, PickRule::FitInHoldoutBand).map(|i| n[i].id), Some(1));
    }

    /// On a constructed leaderboard: a candidate close to the base whose fitting score is
    /// within the lowest one's standard error wins over the lowest-fitting one far from the
    /// base, whatever their held-out scores say; one closer still but outside the band does
    /// not.
    #[test]
    fn parsimony_picks_the_candidate_nearest_the_base_within_the_fitting_noise() {
        let mut c = vec![
            d(0, 3.00, 0.20, 0.00), // the base: outside the band
            d(1, 2.10, 0.30, 0.90), // lowest fit, far from the base
            d(2, 2.35, 0.25, 0.30), // within 2.10 + 0.30, nearest the base there
            d(3, 2.30, 0.25, 0.50), // within, lower fit, further
            d(4, 2.45, 0.20, 0.10), // nearer still, but outside the band
            d(5, f64::NAN, 0.0, 0.0),
        ];
        assert_eq!(pick(&c, PickRule::Parsimony).map(|i| c[i].id), Some(2));
        // held-out scores play no part in it
        c[1].holdout = Some(0.1);
        c[2].holdout = Some(9.0);
        assert_eq!(pick(&c, PickRule::Parsimony).map(|i| c[i].id), Some(2));
        assert_eq!(pick(&c, PickRule::HoldoutInBand).map(|i| c[i].id), Some(1));
        // equal distances: the lower fitting score, then the lower id
        let e = [d(7, 2.2, 0.3, 0.4), d(6, 2.1, 0.3, 0.4), d(5, 2.1, 0.3, 0.4)];
        assert_eq!(pick(&e, PickRule::Parsimony).map(|i| e[i].id), Some(5));
        // nobody in the band has a distance: the lowest fitting score
        let n = [s(0, 1.0, 0.5, 1.0), s(1, 1.2, 0.5, 0.5)];
        assert_eq!(pick(&n, PickRule::Parsimony), Some(0));
    }

    /// A deterministic pseudo-random stream in [0, 1) (splitmix64).
    fn unit(state: &mut u64) -> f64 {
        *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = *state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A superset sweep (more budget: the same candidates and more) moves the parsimony pick
    /// further from the base only when a new candidate fits better than the old pick by more
    /// than its own standard error; otherwise the pick stays or comes closer. Over many
    /// constructed leaderboards, with noisy fitting scores that fall as candidates leave the
    /// base (what a bigger search finds), and once by hand.
    #[test]
    fn a_superset_sweep_moves_the_parsimony_pick_away_from_the_base_only_for_a_fit_better_beyond_noise() {
        let mut st = 7u64;
        let (mut moved_away, mut came_closer) = (0, 0);
        for trial in 0..400 {
            let n0 = 2 + (unit(&mut st) * 30.0) as usize;
            let n1 = n0 + 1 + (unit(&mut st) * 200.0) as usize;
            let c: Vec<Scored> = (0..n1 as u64)
                .map(|id| {
                    let dist = if id == 0 { 0.0 } else { unit(&mut st) * 1.5 };
                    let fit = 1.0 - 0.4 * dist.min(0.8) + 0.3 * unit(&mut st);
                    d(id, fit, 0.05 + 0.1 * unit(&mut st), dist)
                })
                .collect();
            let (small, big) = (&c[..n0], &c[..]);
            let p0 = pick(small, PickRule::Parsimony).unwrap();
            let p1 = pick(big, PickRule::Parsimony).unwrap();
            let (d0, d1) = (small[p0].base_dist.unwrap(), big[p1].base_dist.unwrap());
            if d1 > d0 {
                moved_away += 1;
                let beats = big[n0..].iter().any(|j| j.fit + j.fit_se.unwrap() < small[p0].fit);
                assert!(
                    beats,
                    "trial {trial}: pick {:?} → {:?} with no new candidate beyond noise",
                    small[p0], big[p1]
                );
            } else if d1 < d0 {
                came_closer += 1;
            }
        }
        // the property was exercised both ways
        assert!(moved_away > 10 && came_closer > 10, "{moved_away} moved away, {came_closer} came closer");

        // by hand: a new lower fit within the old pick's reach keeps the pick
        let small = vec![d(0, 3.0, 0.2, 0.0), d(1, 2.5, 0.3, 0.8), d(2, 2.7, 0.3, 0.3)];
        assert_eq!(pick(&small, PickRule::Parsimony), Some(2));
        let mut big = small.clone();
        big.push(d(3, 2.45, 0.3, 1.2)); // lower fit by noise: 2.45 + 0.3 ≥ 2.7
        big.push(d(4, 2.9, 0.3, 0.1)); // nearer, outside the band
        assert_eq!(pick(&big, PickRule::Parsimony).map(|i| big[i].id), Some(2));
        // one that fits better beyond its noise (2.2 + 0.1 < 2.7) narrows the band
        big.push(d(5, 2.2, 0.1, 0.9));
        assert_eq!(pick(&big, PickRule::Parsimony).map(|i| big[i].id), Some(5));
    }

    #[test]
    fn without_held_out_scores_the_lowest_fit_wins() {
        let c = [
            Scored { id: 4, fit: 1.0, fit_se: None, holdout: None, holdout_se: None, base_dist: None },
            Scored { id: 2, fit: 1.0, fit_se: None, holdout: None, holdout_se: None, base_dist: None },
            Scored { id: 1, fit: 1.5, fit_se: None, holdout: None, holdout_se: None, base_dist: None },
        ];
        for rule in PickRule::ALL {
            assert_eq!(pick(&c, rule).map(|i| c[i].id), Some(2), "ties: lowest id");
            assert_eq!(pick(&[], rule), None);
            let nan = [Scored {
                id: 0,
                fit: f64::NAN,
                fit_se: None,
                holdout: Some(1.0),
                holdout_se: None,
                base_dist: Some(0.0),
            }];
            assert_eq!(pick(&nan, rule), None);
        }
        // no standard error: the band is the lowest fit itself
        let c = [
            Scored { id: 0, fit: 1.0, fit_se: None, holdout: Some(5.0), holdout_se: None, base_dist: Some(1.0) },
            Scored { id: 1, fit: 1.01, fit_se: Some(0.5), holdout: Some(1.0), holdout_se: None, base_dist: Some(0.0) },
        ];
        assert_eq!(pick(&c, PickRule::HoldoutInBand), Some(0));
        assert_eq!(pick(&c, PickRule::Parsimony), Some(0));
    }

    #[test]
    fn pick_rules_parse_from_their_names_and_old_state_files_keep_the_old_rule() {
        for r in PickRule::ALL {
            assert_eq!(r.name().parse::<PickRule>(), Ok(r));
            assert_eq!(serde_json::to_string(&r).unwrap(), format!("\"{}\"", r.name()));
        }
        assert!("lowest".parse::<PickRule>().unwrap_err().contains("parsimony, holdout-in-band, fit-in-holdout-band"));
        assert_eq!(PickRule::default(), PickRule::HoldoutInBand);
        assert_eq!(PickRule::legacy(), PickRule::HoldoutInBand);
        assert!(PickRule::Parsimony.describe().starts_with("parsimony"));
    }

    #[test]
    fn noise_test_of_two_scores() {
        assert_eq!(differ_beyond_noise(1.0, Some(0.1), 1.5, Some(0.1)), Some(true));
        assert_eq!(differ_beyond_noise(1.0, Some(0.1), 1.2, Some(0.1)), Some(false));
        assert_eq!(differ_beyond_noise(1.0, None, 1.2, Some(0.1)), None);
    }
}
