//! GPS time as f64 seconds since the GPS epoch, 1980-01-06 00:00:00 GPST ("gps seconds").
//!
//! GPS time has no leap seconds; UTC has. [`LEAP_SECONDS`] lists every step of GPS − UTC
//! from 0 s at the GPS epoch up to 18 s since 2017-01-01 00:00:00 UTC. As of 2026 no further
//! leap second has been announced (IERS Bulletin C has said "no leap second" every six months
//! since); when one is, add a row here.

/// Seconds between the UNIX epoch (1970-01-01 UTC) and the GPS epoch (1980-01-06), counted
/// without leap seconds.
pub const GPS_EPOCH_UNIX_S: f64 = 315_964_800.0;
/// Seconds in a GPS week.
pub const WEEK_S: f64 = 604_800.0;

/// (UTC date the step took effect at 00:00:00, GPS − UTC from then on, s).
pub const LEAP_SECONDS: [((i32, u32, u32), i32); 18] = [
    ((1981, 7, 1), 1),
    ((1982, 7, 1), 2),
    ((1983, 7, 1), 3),
    ((1985, 7, 1), 4),
    ((1988, 1, 1), 5),
    ((1990, 1, 1), 6),
    ((1991, 1, 1), 7),
    ((1992, 7, 1), 8),
    ((1993, 7, 1), 9),
    ((1994, 7, 1), 10),
    ((1996, 1, 1), 11),
    ((1997, 7, 1), 12),
    ((1999, 1, 1), 13),
    ((2006, 1, 1), 14),
    ((2009, 1, 1), 15),
    ((2012, 7, 1), 16),
    ((2015, 7, 1), 17),
    ((2017, 1, 1), 18),
];

/// Days since 1970-01-01 of a proleptic Gregorian date (any month/day numbers are accepted
/// and counted on, e.g. day 0 is the last day of the previous month).
pub fn days_from_civil(y: i32, mo: u32, d: u32) -> i64 {
    // Months beyond 12 roll into years.
    let y = y as i64 + (mo.saturating_sub(1) / 12) as i64;
    let mo = ((mo.max(1) - 1) % 12 + 1) as i64;
    let y = if mo <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (mo + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d as i64 - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// Calendar date (y, mo, d) of a day count since 1970-01-01.
pub fn civil_from_days(z: i64) -> (i32, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + if m <= 2 { 1 } else { 0 };
    (y as i32, m, d)
}

/// True if the date exists in the Gregorian calendar.
pub fn valid_date(y: i32, mo: u32, d: u32) -> bool {
    if !(1..=12).contains(&mo) || d == 0 {
        return false;
    }
    let leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
    let dim = [31, if leap { 29 } else { 28 }, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31];
    d <= dim[(mo - 1) as usize]
}

/// GPS − UTC, s, in effect at a UNIX time (UTC seconds since 1970 without leap seconds).
pub fn gps_minus_utc_at_unix(unix_s: f64) -> i32 {
    let mut leap = 0;
    for &((y, mo, d), n) in &LEAP_SECONDS {
        if unix_s >= (days_from_civil(y, mo, d) * 86_400) as f64 {
            leap = n;
        }
    }
    leap
}

/// GPS − UTC, s, in effect at a GPS time.
pub fn gps_minus_utc_at_gps(gps_s: f64) -> i32 {
    let mut leap = 0;
    for &((y, mo, d), n) in &LEAP_SECONDS {
        // The step's instant in GPS seconds: UTC midnight + the new offset.
        let step_gps = (days_from_civil(y, mo, d) * 86_400) as f64 - GPS_EPOCH_UNIX_S + n as f64;
        if gps_s >= step_gps {
            leap = n;
        }
    }
    leap
}

/// GPS seconds of a UNIX time stamp (UTC, leap seconds not counted, as POSIX clocks do).
pub fn gps_from_unix_s(unix_s: f64) -> f64 {
    unix_s - GPS_EPOCH_UNIX_S + gps_minus_utc_at_unix(unix_s) as f64
}

/// UNIX time (UTC) of a GPS time.
pub fn unix_from_gps(gps_s: f64) -> f64 {
    gps_s + GPS_EPOCH_UNIX_S - gps_minus_utc_at_gps(gps_s) as f64
}

/// GPS seconds of a UTC calendar time. `s` may be 60.x during a leap second (the offset is
/// taken at the start of the minute, so 23:59:60 maps to the second before 00:00:00).
pub fn gps_from_utc(y: i32, mo: u32, d: u32, h: u32, mi: u32, s: f64) -> f64 {
    let minute_unix = (days_from_civil(y, mo, d) * 86_400 + h as i64 * 3600 + mi as i64 * 60) as f64;
    minute_unix - GPS_EPOCH_UNIX_S + gps_minus_utc_at_unix(minute_unix) as f64 + s
}

/// GPS seconds of a calendar time already on the GPS scale (GPST; no leap seconds).
pub fn gps_from_gpst_calendar(y: i32, mo: u32, d: u32, h: u32, mi: u32, s: f64) -> f64 {
    (days_from_civil(y, mo, d) * 86_400 + h as i64 * 3600 + mi as i64 * 60) as f64 - GPS_EPOCH_UNIX_S + s
}

/// GPS seconds of a GPS week and seconds of week.
pub fn gps_from_week_sow(week: i64, sow: f64) -> f64 {
    week as f64 * WEEK_S + sow
}

/// (GPS week, seconds of week) of a GPS time; sow in [0, 604800).
pub fn week_sow_from_gps(gps_s: f64) -> (i64, f64) {
    let week = (gps_s / WEEK_S).floor();
    let mut sow = gps_s - week * WEEK_S;
    let mut week = week as i64;
    if sow >= WEEK_S {
        sow -= WEEK_S;
        week += 1;
    }
    (week, sow)
}

/// GPS seconds of RTKLIB's "GPST counted like POSIX time": seconds since 1970-01-01 00:00:00
/// on the GPS scale, with no leap seconds (RTKLIB's `gtime_t` holding a GPST epoch).
pub fn gps_from_gpst_posix(posix_like_s: f64) -> f64 {
    posix_like_s - GPS_EPOCH_UNIX_S
}

/// Calendar GPST (y, mo, d, h, mi, s) of a GPS time (for messages and checks).
pub fn gpst_calendar_from_gps(gps_s: f64) -> (i32, u32, u32, u32, u32, f64) {
    let t = gps_s + GPS_EPOCH_UNIX_S;
    let days = (t / 86_400.0).floor();
    let sod = t - days * 86_400.0;
    let (y, mo, d) = civil_from_days(days as i64);
    let h = (sod / 3600.0).floor();
    let mi = ((sod - h * 3600.0) / 60.0).floor();
    let s = sod - h * 3600.0 - mi * 60.0;
    (y, mo, d, h as u32, mi as u32, s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gps_epoch_is_zero_and_1980_01_06_is_a_sunday() {
        assert_eq!(gps_from_gpst_calendar(1980, 1, 6, 0, 0, 0.0), 0.0);
        assert_eq!(gps_from_utc(1980, 1, 6, 0, 0, 0.0), 0.0);
        assert_eq!(days_from_civil(1980, 1, 6) * 86_400, 315_964_800);
        assert_eq!(week_sow_from_gps(0.0), (0, 0.0));
    }

    #[test]
    fn recording_date_2025_08_28_17_30_40_gpst_is_week_2381_thursday() {
        // 1980-01-06 → 2025-08-28 is 16,671 days = 2381 weeks + 4 days (Thursday):
        // sow = 4·86400 + 17·3600 + 30·60 + 40 = 408,640 s.
        let t = gps_from_gpst_calendar(2025, 8, 28, 17, 30, 40.0);
        assert_eq!(t, 2381.0 * 604_800.0 + 408_640.0);
        let (w, sow) = week_sow_from_gps(t);
        assert_eq!((w, sow), (2381, 408_640.0));
        assert_eq!(gps_from_week_sow(2381, 408_640.0), t);
        assert_eq!(gpst_calendar_from_gps(t), (2025, 8, 28, 17, 30, 40.0));
        // The same instant in UTC is 18 s earlier on the clock face.
        assert_eq!(gps_from_utc(2025, 8, 28, 17, 30, 22.0), t);
    }

    #[test]
    fn utc_2017_01_01_is_gps_minus_18_s_and_the_leap_second_before_it_is_17() {
        let unix_2017 = days_from_civil(2017, 1, 1) as f64 * 86_400.0;
        assert_eq!(unix_2017, 1_483_228_800.0);
        assert_eq!(gps_from_unix_s(unix_2017), unix_2017 - GPS_EPOCH_UNIX_S + 18.0);
        assert_eq!(gps_from_unix_s(unix_2017 - 1.0), unix_2017 - 1.0 - GPS_EPOCH_UNIX_S + 17.0);
        // 2016-12-31 23:59:60 UTC sits between 23:59:59 and 00:00:00.
        let a = gps_from_utc(2016, 12, 31, 23, 59, 59.0);
        let leap = gps_from_utc(2016, 12, 31, 23, 59, 60.0);
        let b = gps_from_utc(2017, 1, 1, 0, 0, 0.0);
        assert_eq!((leap - a, b - leap), (1.0, 1.0));
        assert_eq!(gps_minus_utc_at_gps(b), 18);
        assert_eq!(gps_minus_utc_at_gps(leap), 17);
        assert_eq!(unix_from_gps(b), unix_2017);
        assert_eq!(gps_minus_utc_at_unix(0.0), 0);
        assert_eq!(gps_minus_utc_at_unix(1_800_000_000.0), 18);
    }

    #[test]
    fn gpst_posix_like_count_has_no_leap_seconds() {
        // The real time-tag file's start: time = 1,756,402,240 (GPST counted from 1970).
        let t = gps_from_gpst_posix(1_756_402_240.0);
        assert_eq!(t, gps_from_gpst_calendar(2025, 8, 28, 17, 30, 40.0));
    }

    #[test]
    fn calendar_round_trips_over_centuries() {
        for z in (-800_000i64..800_000).step_by(997) {
            let (y, m, d) = civil_from_days(z);
            assert!(valid_date(y, m, d));
            assert_eq!(days_from_civil(y, m, d), z);
        }
        assert!(!valid_date(2025, 2, 29));
        assert!(valid_date(2024, 2, 29));
        assert_eq!(week_sow_from_gps(-1.0), (-1, 604_799.0));
    }
}
