//! Which solution of a candidate its scores are of; recorded in a tuned config's provenance
//! (`provenance.scored_on`) and reported by the tuner's backends (`Backend::scoring`).

use serde::{Deserialize, Serialize};

/// Which solution of a candidate is scored: the forward (real-time) filter's, the one a tuned
/// config gives the real-time filter, or the forward-backward smoothed one (post-processing,
/// `egi smooth`), for users who tune a post-processing config.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scoring {
    #[default]
    Forward,
    Smoothed,
}

impl Scoring {
    /// How outputs name it: "forward (real-time)" or "smoothed".
    pub fn describe(self) -> &'static str {
        match self {
            Scoring::Forward => "forward (real-time)",
            Scoring::Smoothed => "smoothed",
        }
    }
    pub fn is_forward(&self) -> bool {
        *self == Scoring::Forward
    }
}
