//! KF-GINS `.nav` text (truth and navigation results): 11 columns
//! `week sow lat_deg lon_deg h_m vn ve vd roll_deg pitch_deg yaw_deg`. The first column is the
//! GPS week, 0 where it is not given (KF-GINS's own results write 0; truth files and egi's
//! results of drives that know their week carry it). Yaw is kept as written (no wrapping).
//!
//! Times read: a file whose lines carry a week gives seconds of its first line's week
//! ([`TimeBase::SecondsOfWeek`]; lines of later weeks count on past 604 800 s, so a drive
//! across a week rollover stays in order); a file of week 0 gives the second column as it is,
//! seconds of an unknown week, or, when its first time is 604 800 s or more, absolute GPS
//! seconds (what egi wrote before it wrote weeks). A file that gives the week on some lines
//! and 0 on others is refused.

use std::io::Write as _;
use std::path::Path;

use egi_kernels::NavState;

use super::error::{KfGinsError, LineError};
use super::fmt::{degrees_for_round_trip, push_exact};
use super::text::{check_range, read_text, ReadMode, ReadReport, TextFormat};
use super::writeutil::{check_finite, write_records};
use crate::recorded::gpstime::WEEK_S;
use crate::timebase::{TimeBase, MAX_GPS_WEEK};

pub(crate) struct NavFormat;

/// One line: its GPS week (0: not given) and the state with `t_s` = seconds of that week.
pub(crate) struct NavRecord {
    week: u32,
    state: NavState,
}

impl TextFormat for NavFormat {
    type Record = NavRecord;
    fn allowed_columns(&self) -> &[usize] {
        &[11]
    }
    #[inline]
    fn build(&self, v: &[f64]) -> Result<NavRecord, LineError> {
        let week = v[0];
        if !(week >= 0.0 && week <= MAX_GPS_WEEK as f64 && week.fract() == 0.0) {
            return Err(LineError::OutOfRange {
                column: 1,
                name: "GPS week",
                value: week,
                allowed: "a whole week 0 to 65535, 0 where not given",
            });
        }
        let lat = check_range(v[2], 3, "latitude", -90.0, 90.0, "-90 to 90 deg")?;
        let lon = check_range(v[3], 4, "longitude", -180.0, 360.0, "-180 to 360 deg")?;
        Ok(NavRecord {
            week: week as u32,
            state: NavState {
                t_s: v[1],
                lat_rad: lat.to_radians(),
                lon_rad: lon.to_radians(),
                h_m: v[4],
                vel_ned_m_s: [v[5], v[6], v[7]],
                rpy_rad: [v[8].to_radians(), v[9].to_radians(), v[10].to_radians()],
            },
        })
    }
    /// Time order across weeks: GPS seconds where the week is given.
    fn time_s(r: &NavRecord) -> f64 {
        r.week as f64 * WEEK_S + r.state.t_s
    }
}

/// A `.nav` file read with the clock of its times.
#[derive(Clone, Debug, PartialEq)]
pub struct NavRead {
    /// The states, `t_s` in `time_base`.
    pub report: ReadReport<NavState>,
    /// Seconds of the first line's week when the file gives weeks; else seconds of an unknown
    /// week, or absolute GPS seconds for times of 604 800 s and more (see the module docs).
    pub time_base: TimeBase,
}

/// Read an 11-column `.nav` file (degrees converted to radians) with its time base.
pub fn read_nav_timed(path: impl AsRef<Path>, mode: ReadMode) -> Result<NavRead, KfGinsError> {
    let path = path.as_ref();
    let r = read_text(path, &NavFormat, mode)?;
    let first_week = r.records.first().map_or(0, |x| x.week);
    if let Some((i, x)) = r.records.iter().enumerate().find(|(_, x)| (x.week == 0) != (first_week == 0)) {
        return Err(KfGinsError::NavWeeks { path: path.to_path_buf(), record: i + 1, week: x.week, first_week });
    }
    let records: Vec<NavState> = r
        .records
        .into_iter()
        .map(|x| {
            let mut s = x.state;
            if x.week != first_week {
                s.t_s += (x.week - first_week) as f64 * WEEK_S;
            }
            s
        })
        .collect();
    let time_base = if first_week > 0 {
        TimeBase::SecondsOfWeek { week: Some(first_week) }
    } else {
        records.first().map_or(TimeBase::UNKNOWN_WEEK, |s| TimeBase::from_magnitude(s.t_s))
    };
    let report = ReadReport {
        path: r.path,
        records,
        skipped: r.skipped,
        columns: r.columns,
        lines: r.lines,
        comment_or_blank_lines: r.comment_or_blank_lines,
    };
    Ok(NavRead { report, time_base })
}

/// Read an 11-column `.nav` file (degrees converted to radians); `t_s` as
/// [`read_nav_timed`] gives it (for a file with weeks: seconds of its first line's week).
pub fn read_nav(path: impl AsRef<Path>, mode: ReadMode) -> Result<ReadReport<NavState>, KfGinsError> {
    Ok(read_nav_timed(path, mode)?.report)
}

/// Write an 11-column `.nav` file with week 0 and the times as they are (seconds of an
/// unknown week): [`write_nav_in`] with [`TimeBase::UNKNOWN_WEEK`].
pub fn write_nav(path: impl AsRef<Path>, states: &[NavState]) -> Result<(), KfGinsError> {
    write_nav_in(path, states, TimeBase::UNKNOWN_WEEK)
}

/// Write an 11-column `.nav` file in shortest exact form, each state's time as GPS week and
/// seconds of week in `base` ([`TimeBase::week_sow`]; week 0 for seconds of an unknown week).
/// Reading it back ([`read_nav_timed`], then [`crate::timebase::align`] into `base`) gives the
/// same times bit for bit, and the same states bit for bit for angles that were themselves
/// read from degrees, within 1 ulp for any other angle (see `degrees_for_round_trip`).
pub fn write_nav_in(path: impl AsRef<Path>, states: &[NavState], base: TimeBase) -> Result<(), KfGinsError> {
    const NAMES: [&str; 10] =
        ["t_s", "lat", "lon", "h_m", "vel_n_m_s", "vel_e_m_s", "vel_d_m_s", "roll", "pitch", "yaw"];
    write_records(path.as_ref(), states.len(), |buf, ryu_buf, i| {
        let s = &states[i];
        let (week, sow) = base.week_sow(s.t_s);
        let v = [
            sow,
            degrees_for_round_trip(s.lat_rad),
            degrees_for_round_trip(s.lon_rad),
            s.h_m,
            s.vel_ned_m_s[0],
            s.vel_ned_m_s[1],
            s.vel_ned_m_s[2],
            degrees_for_round_trip(s.rpy_rad[0]),
            degrees_for_round_trip(s.rpy_rad[1]),
            degrees_for_round_trip(s.rpy_rad[2]),
        ];
        check_finite(&NAMES, &v)?;
        if !(-90.0..=90.0).contains(&v[1]) {
            return Err(format!("latitude {} deg out of range", v[1]));
        }
        if !(-180.0..=360.0).contains(&v[2]) {
            return Err(format!("longitude {} deg out of range", v[2]));
        }
        if !(0..=MAX_GPS_WEEK).contains(&week) {
            return Err(format!("time {} s is in GPS week {week}, outside 0 to {MAX_GPS_WEEK}", s.t_s));
        }
        let _ = write!(buf, "{week}");
        for x in v {
            buf.push(b' ');
            push_exact(buf, x, ryu_buf);
        }
        buf.push(b'\n');
        Ok(())
    })
}
