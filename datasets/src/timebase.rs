//! Which clock a drive's times count, how a time is written as GPS week and seconds of week,
//! and how the times of two sources are brought onto one clock.
//!
//! Times in the workbench are f64 seconds on one of two clocks:
//! - absolute GPS seconds since 1980-01-06 00:00:00 GPST ([`TimeBase::GpsAbsolute`]: the
//!   RTKLIB, NovAtel, NMEA, ROS and `gps-week-sow`/`unix-s`/`clock-*` readers,
//!   `recorded::gpstime`);
//! - seconds of a GPS week ([`TimeBase::SecondsOfWeek`]: KF-GINS files, `gps-sow` CSV columns),
//!   the week known (a KF-GINS `.nav` reference carries it in its first column) or not. A
//!   drive that runs into the next week keeps counting: its seconds then pass 604 800.
//!
//! A drive's readers record its time base in `DriveMeta::time_base`; where they did not
//! (simulated drives, whose scenario start may be either, and MCAP drives written before the
//! field existed) it is taken from the magnitude of the first time ([`TimeBase::from_magnitude`]):
//! seconds of week are below 604 800 s, absolute GPS times since 1980-01-13 are not.

use serde::{Deserialize, Serialize};

use crate::recorded::gpstime::{week_sow_from_gps, WEEK_S};

/// The clock of a drive's (or a file's) times.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TimeBase {
    /// GPS seconds since 1980-01-06 00:00:00 GPST.
    GpsAbsolute,
    /// Seconds of GPS week `week` (`None`: the week is not known); times past 604 800 s lie
    /// in the weeks after it.
    SecondsOfWeek { week: Option<u32> },
}

/// Largest GPS week written or read (a full week number; 0 stands for "not known").
pub const MAX_GPS_WEEK: i64 = 65_535;

impl TimeBase {
    /// Seconds of a GPS week nobody stated.
    pub const UNKNOWN_WEEK: TimeBase = TimeBase::SecondsOfWeek { week: None };

    /// The base of times whose reader did not say: below one week (604 800 s) seconds of an
    /// unknown week, else absolute GPS seconds. A non-finite time gives an unknown week.
    pub fn from_magnitude(t_s: f64) -> TimeBase {
        if t_s >= WEEK_S {
            TimeBase::GpsAbsolute
        } else {
            TimeBase::UNKNOWN_WEEK
        }
    }

    /// False only for seconds of an unknown week.
    pub fn week_known(self) -> bool {
        self != TimeBase::UNKNOWN_WEEK
    }

    /// (GPS week, seconds of week in [0, 604 800)) of a time in this base. Seconds of an
    /// unknown week are returned as they are with week 0 (KF-GINS's "week not given"). For
    /// seconds of a known week the seconds are exact (unchanged within the week itself).
    pub fn week_sow(self, t_s: f64) -> (i64, f64) {
        match self {
            TimeBase::GpsAbsolute => week_sow_from_gps(t_s),
            TimeBase::SecondsOfWeek { week: Some(w) } => {
                let k = (t_s / WEEK_S).floor();
                if k == 0.0 || !k.is_finite() {
                    return (w as i64, t_s);
                }
                let mut sow = t_s - k * WEEK_S;
                let mut k = k as i64;
                if sow >= WEEK_S {
                    sow -= WEEK_S;
                    k += 1;
                }
                (w as i64 + k, sow)
            }
            TimeBase::SecondsOfWeek { week: None } => (0, t_s),
        }
    }

    /// In words, for notes.
    pub fn describe(self) -> String {
        match self {
            TimeBase::GpsAbsolute => "absolute GPS seconds (since 1980-01-06)".into(),
            TimeBase::SecondsOfWeek { week: Some(w) } => format!("seconds of GPS week {w}"),
            TimeBase::SecondsOfWeek { week: None } => "seconds of an unknown GPS week".into(),
        }
    }
}

/// How the times of a source are brought into a drive's time base: see [`align`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Alignment {
    /// Added to every time of the source.
    pub offset_s: f64,
    /// The drive's base afterwards: seconds of an unknown week become seconds of the
    /// source's week when the source knows it.
    pub base: TimeBase,
    /// A week the rule had to choose for seconds of an unknown week (see [`align`]).
    pub chosen_week: Option<u32>,
}

/// The week for seconds-of-week time `sow_t_s` next to absolute time `abs_t_s`: the absolute
/// time's own week, or the week before or after it where that puts the two within half a week
/// of each other and nearer (a drive across a rollover). Never further: seconds of week far
/// outside a week (a logger clock taken for them) are not pulled onto the absolute times.
fn nearest_week(abs_t_s: f64, sow_t_s: f64) -> Option<u32> {
    if !(abs_t_s.is_finite() && sow_t_s.is_finite()) {
        return None;
    }
    let own = week_sow_from_gps(abs_t_s).0;
    let gap = |w: i64| (abs_t_s - (w as f64 * WEEK_S + sow_t_s)).abs();
    let mut best = own;
    for w in [own - 1, own + 1] {
        if gap(w) < 0.5 * WEEK_S && gap(w) < gap(best) {
            best = w;
        }
    }
    (0..=MAX_GPS_WEEK).contains(&best).then_some(best as u32)
}

/// Bring times of base `from` (first time `from_t0_s`) into base `to` (first time `to_t0_s`):
/// `t_to = t_from + offset_s`.
///
/// - The same base, or either week unknown between two seconds-of-week bases: no shift (the
///   unknown week is taken to be the other's); a target of unknown week learns the source's.
/// - Known weeks: whole weeks between them (`week·604 800` between absolute and week seconds).
/// - Absolute against seconds of an unknown week: the week is chosen (`chosen_week`): the
///   absolute side's week at its start, or the week before or after it where that puts the two
///   starts nearer each other (a rollover between them); a target of unknown week then counts
///   seconds of that week. No shift when no such week exists (times before 1980).
pub fn align(from: TimeBase, from_t0_s: f64, to: TimeBase, to_t0_s: f64) -> Alignment {
    use TimeBase::*;
    let w = |w: u32| w as f64 * WEEK_S;
    let keep = |offset_s: f64| Alignment { offset_s, base: to, chosen_week: None };
    match (from, to) {
        (GpsAbsolute, GpsAbsolute) => keep(0.0),
        (GpsAbsolute, SecondsOfWeek { week: Some(b) }) => keep(-w(b)),
        (GpsAbsolute, SecondsOfWeek { week: None }) => match nearest_week(from_t0_s, to_t0_s) {
            Some(c) => Alignment { offset_s: -w(c), base: SecondsOfWeek { week: Some(c) }, chosen_week: Some(c) },
            None => keep(0.0),
        },
        (SecondsOfWeek { week: Some(a) }, GpsAbsolute) => keep(w(a)),
        (SecondsOfWeek { week: None }, GpsAbsolute) => match nearest_week(to_t0_s, from_t0_s) {
            Some(c) => Alignment { offset_s: w(c), base: to, chosen_week: Some(c) },
            None => keep(0.0),
        },
        (SecondsOfWeek { week: Some(a) }, SecondsOfWeek { week: Some(b) }) => keep(w(a) - w(b)),
        (SecondsOfWeek { week: Some(a) }, SecondsOfWeek { week: None }) => {
            Alignment { offset_s: 0.0, base: SecondsOfWeek { week: Some(a) }, chosen_week: None }
        }
        (SecondsOfWeek { week: None }, SecondsOfWeek { .. }) => keep(0.0),
    }
}

impl Alignment {
    /// What the alignment did, in words (`None` when it changed nothing): the source `what`
    /// (base `from`) brought onto `onto` (base `to`, the one it was aligned into), e.g.
    /// `note("truth", "the drive", …)`.
    pub fn note(&self, what: &str, onto: &str, from: TimeBase, to: TimeBase) -> Option<String> {
        if self.offset_s == 0.0 && self.base == to {
            return None;
        }
        let mut s = format!("{what} counts {}, {onto} {}", from.describe(), to.describe());
        if let Some(c) = self.chosen_week {
            s.push_str(&format!(
                "; the unknown week taken to be GPS week {c} (the absolute side's week at its start, or the one beside it that puts the two starts nearer)"
            ));
        }
        if self.offset_s != 0.0 {
            s.push_str(&format!("; {what} shifted by {} s onto {onto}'s clock", self.offset_s));
        }
        if self.base != to {
            s.push_str(&format!("; {onto} now counts {}", self.base.describe()));
        }
        Some(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn week_and_seconds_of_week_in_each_base() {
        let t = 2017.0 * WEEK_S + 456_300.005;
        assert_eq!(TimeBase::GpsAbsolute.week_sow(t), (2017, t - 2017.0 * WEEK_S));
        // the last epoch of a week and the first of the next
        assert_eq!(TimeBase::GpsAbsolute.week_sow(2018.0 * WEEK_S - 0.5), (2017, WEEK_S - 0.5));
        assert_eq!(TimeBase::GpsAbsolute.week_sow(2018.0 * WEEK_S + 0.5), (2018, 0.5));
        let known = TimeBase::SecondsOfWeek { week: Some(2017) };
        assert_eq!(known.week_sow(456_300.005), (2017, 456_300.005));
        assert_eq!(known.week_sow(WEEK_S + 1.25), (2018, 1.25));
        assert_eq!(known.week_sow(-0.5), (2016, WEEK_S - 0.5));
        assert_eq!(TimeBase::UNKNOWN_WEEK.week_sow(456_300.005), (0, 456_300.005));
        assert_eq!(TimeBase::UNKNOWN_WEEK.week_sow(WEEK_S + 1.0), (0, WEEK_S + 1.0));
        assert_eq!(known.week_sow(f64::NAN).0, 2017);
    }

    #[test]
    fn magnitude_rule_is_one_week() {
        assert_eq!(TimeBase::from_magnitude(456_000.0), TimeBase::UNKNOWN_WEEK);
        assert_eq!(TimeBase::from_magnitude(WEEK_S - 1e-6), TimeBase::UNKNOWN_WEEK);
        assert_eq!(TimeBase::from_magnitude(WEEK_S), TimeBase::GpsAbsolute);
        assert_eq!(TimeBase::from_magnitude(1.4e9), TimeBase::GpsAbsolute);
        assert_eq!(TimeBase::from_magnitude(f64::NAN), TimeBase::UNKNOWN_WEEK);
    }

    #[test]
    fn alignment_of_each_pair_of_bases() {
        use TimeBase::*;
        const UNKNOWN_WEEK: TimeBase = TimeBase::UNKNOWN_WEEK;
        let wk = |w| SecondsOfWeek { week: Some(w) };
        let abs0 = 2017.0 * WEEK_S + 456_300.0;
        assert_eq!(align(GpsAbsolute, abs0, GpsAbsolute, abs0).offset_s, 0.0);
        assert_eq!(align(wk(2017), 456_300.0, GpsAbsolute, abs0).offset_s, 2017.0 * WEEK_S);
        assert_eq!(align(GpsAbsolute, abs0, wk(2017), 456_300.0).offset_s, -2017.0 * WEEK_S);
        assert_eq!(align(wk(2018), 0.0, wk(2017), 456_300.0).offset_s, WEEK_S);
        // a known week teaches a drive of unknown week
        let a = align(wk(2017), 456_300.0, UNKNOWN_WEEK, 456_300.0);
        assert_eq!((a.offset_s, a.base, a.chosen_week), (0.0, wk(2017), None));
        assert!(a
            .note("truth", "the drive", wk(2017), UNKNOWN_WEEK)
            .unwrap()
            .contains("now counts seconds of GPS week 2017"));
        assert_eq!(
            align(UNKNOWN_WEEK, 456_300.0, wk(2017), 456_300.0),
            Alignment { offset_s: 0.0, base: wk(2017), chosen_week: None }
        );
        // absolute against an unknown week: the absolute side's week, or the one beside it
        // just across a rollover
        let a = align(GpsAbsolute, abs0, UNKNOWN_WEEK, 456_290.0);
        assert_eq!((a.offset_s, a.base, a.chosen_week), (-2017.0 * WEEK_S, wk(2017), Some(2017)));
        // a source starting 10 s before the rollover into week 2018, the drive 5 s after it
        let a = align(GpsAbsolute, 2018.0 * WEEK_S - 10.0, UNKNOWN_WEEK, 5.0);
        assert_eq!((a.offset_s, a.chosen_week), (-2018.0 * WEEK_S, Some(2018)), "{a:?}");
        let a = align(UNKNOWN_WEEK, 456_300.0, GpsAbsolute, abs0);
        assert_eq!((a.offset_s, a.base, a.chosen_week), (2017.0 * WEEK_S, GpsAbsolute, Some(2017)));
        assert!(a.note("truth", "the drive", UNKNOWN_WEEK, GpsAbsolute).unwrap().contains("GPS week 2017"));
        assert_eq!(align(UNKNOWN_WEEK, 1.0, UNKNOWN_WEEK, 2.0).note("x", "y", UNKNOWN_WEEK, UNKNOWN_WEEK), None);
        // "seconds of week" far beyond a week (a logger clock) are not pulled onto the
        // absolute times: the absolute side's own week, and no overlap for the caller to find
        let a = align(GpsAbsolute, abs0, UNKNOWN_WEEK, 12_345_678.0);
        assert_eq!(a.chosen_week, Some(2017));
    }
}
