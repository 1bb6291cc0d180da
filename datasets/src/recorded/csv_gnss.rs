//! GNSS position fixes as delimited text: one row per fix, or (`fix_on_change`) a
//! sample-and-hold log that repeats the last fix on every row of another sensor.
//!
//! Column names: `t` (time) and, for `gps-week-sow`, `week`; `lat_deg`, `lon_deg`,
//! `height_m` (ellipsoidal, m); optionally `std_n_m`, `std_e_m`, `std_u_m` (the fix's own 1σ,
//! all three or none); `-` skips a column. The IMU's column names (`ax` … `dthz`) are skipped
//! too, so that one `columns` list serves a file that carries both sensors.
//!
//! The delimited-text handling (delimiter, header, cut lines, bad rows, repeated or backward
//! stamps) is the IMU reader's ([`super::csv_imu`]). On top of it:
//! - a row whose position is empty or NaN is a row without a fix: skipped and counted, not an
//!   error (a logger writes them before the first fix);
//! - a latitude beyond ±90° or a longitude beyond ±180° stops the read (not decimal degrees:
//!   NMEA's ddmm.mmmm, or a projected coordinate);
//! - with `fix_on_change`, a row is a new fix only when its position differs from the row
//!   before it; the repeats are counted. Without it, when most rows repeat the row before, the
//!   reader says so (a sample-and-hold log read as one fix per row).

use std::path::Path;

use super::csv_imu::TimeColumns;
use super::csv_table::{check_spec, read_table, Col, TableSpec};
use super::{read_all, ReadReport, RecordedError};

/// How to read a GNSS CSV.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CsvGnssSpec {
    /// One name per column, in file order (see the module docs).
    pub columns: Vec<String>,
    pub time: TimeColumns,
    /// The factor that turns the `t` column into seconds (after `clock-ms`'s 1/1000).
    pub time_scale: f64,
    /// A new fix is a row whose position changed (sample-and-hold logs).
    pub fix_on_change: bool,
}

/// One fix. Angles in radians, `t` in seconds of the column's own base (see [`TimeColumns`]).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct GnssRow {
    /// 1-based line in the file.
    pub line: usize,
    pub t: f64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub h_m: f64,
    /// The fix's own 1σ north, east, down (m), when the file has σ columns.
    pub std_ned_m: Option<[f64; 3]>,
}

/// What [`read_csv_gnss`] read.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CsvGnss {
    pub rows: Vec<GnssRow>,
    /// Rows that repeated the row before (with `fix_on_change`: not new fixes; without it:
    /// kept, only counted).
    pub repeated_rows: usize,
    /// Rows without a position (empty or NaN).
    pub rows_without_fix: usize,
    pub delimiter: char,
    pub header: Option<String>,
}

/// The IMU column names, skipped here.
const IMU_COLUMN_NAMES: [&str; 12] = ["ax", "ay", "az", "gx", "gy", "gz", "dvx", "dvy", "dvz", "dthx", "dthy", "dthz"];

const LAT: usize = 0;
const LON: usize = 1;
const H: usize = 2;
const STD_N: usize = 3;

fn layout(spec: &CsvGnssSpec, file: &str) -> Result<(Vec<Col>, bool), RecordedError> {
    let key = Some("gnss.columns");
    let has_week = spec.columns.iter().any(|c| c.trim() == "week");
    let week_base = spec.time == TimeColumns::GpsWeekSow;
    check_spec(file, spec.columns.len(), 4, spec.time_scale, week_base, has_week, ("gnss.columns", "gnss.time_scale"))?;
    let mut cols = Vec::with_capacity(spec.columns.len());
    let mut seen = [0u8; 8]; // lat lon h std_n std_e std_u t week
    for name in &spec.columns {
        let n = name.trim();
        let (col, slot) = match n {
            "lat_deg" => (Col::Value { slot: LAT, missing_ok: true }, Some(0)),
            "lon_deg" => (Col::Value { slot: LON, missing_ok: true }, Some(1)),
            "height_m" => (Col::Value { slot: H, missing_ok: true }, Some(2)),
            "std_n_m" => (Col::Value { slot: STD_N, missing_ok: true }, Some(3)),
            "std_e_m" => (Col::Value { slot: STD_N + 1, missing_ok: true }, Some(4)),
            "std_u_m" => (Col::Value { slot: STD_N + 2, missing_ok: true }, Some(5)),
            "t" => (Col::T, Some(6)),
            "week" => (Col::Week, Some(7)),
            "-" | "" => (Col::Skip, None),
            i if IMU_COLUMN_NAMES.contains(&i) => (Col::Skip, None),
            o => {
                return Err(RecordedError::parse(
                    file,
                    0,
                    format!(
                        "unknown column \"{o}\"; expected t, week, lat_deg, lon_deg, height_m, std_n_m, std_e_m, std_u_m or - (IMU columns ax … dthz are skipped)"
                    ),
                    key,
                ))
            }
        };
        if let Some(s) = slot {
            seen[s] += 1;
            if seen[s] > 1 {
                return Err(RecordedError::parse(file, 0, format!("column \"{n}\" named twice"), key));
            }
        }
        cols.push(col);
    }
    if seen[0] == 0 || seen[1] == 0 || seen[2] == 0 || seen[6] == 0 {
        return Err(RecordedError::parse(file, 0, "columns must name t, lat_deg, lon_deg and height_m", key));
    }
    let stds = seen[3] + seen[4] + seen[5];
    if stds != 0 && stds != 3 {
        return Err(RecordedError::parse(
            file,
            0,
            "σ columns: give all three of std_n_m, std_e_m, std_u_m, or none (then gnss.std_m)",
            key,
        ));
    }
    Ok((cols, stds == 3))
}

/// Reads a GNSS CSV file.
pub fn read_csv_gnss(path: &Path, spec: &CsvGnssSpec) -> Result<(CsvGnss, ReadReport), RecordedError> {
    let (bytes, name) = read_all(path)?;
    read_csv_gnss_bytes(&bytes, &name, spec)
}

/// Reads GNSS CSV text from memory; `file_name` is used in reports and errors.
pub fn read_csv_gnss_bytes(
    bytes: &[u8],
    file_name: &str,
    spec: &CsvGnssSpec,
) -> Result<(CsvGnss, ReadReport), RecordedError> {
    let (cols, has_std) = layout(spec, file_name)?;
    let t_scale = spec.time.seconds_per_unit(spec.time_scale);
    let mut report = ReadReport::new(file_name);
    let table_spec = TableSpec { cols: &cols, names: &spec.columns, key: "gnss.columns", t_scale };
    let table = read_table(bytes, file_name, &table_spec, &mut report)?;
    let mut rows = Vec::with_capacity(table.rows.len());
    let (mut repeated_rows, mut rows_without_fix) = (0usize, 0usize);
    let mut previous: Option<[f64; 3]> = None;
    for r in &table.rows {
        let pos = [r.v[LAT], r.v[LON], r.v[H]];
        if pos.iter().any(|v| v.is_nan()) {
            rows_without_fix += 1;
            report.skip_line(r.line, "no fix (empty or NaN position)");
            previous = None;
            continue;
        }
        if pos[LAT].abs() > 90.0 || pos[LON].abs() > 180.0 {
            return Err(RecordedError::parse(
                file_name,
                r.line,
                format!(
                    "latitude {} / longitude {}: not decimal degrees (NMEA's ddmm.mmmm, or a projected coordinate?)",
                    pos[LAT], pos[LON]
                ),
                Some("gnss.columns"),
            ));
        }
        let std_ned_m = if has_std {
            let s = [r.v[STD_N], r.v[STD_N + 1], r.v[STD_N + 2]];
            if s.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
                report.skip_line(r.line, "σ empty, NaN or negative");
                continue;
            }
            Some(s)
        } else {
            None
        };
        let repeat = previous == Some(pos);
        previous = Some(pos);
        if repeat {
            repeated_rows += 1;
            if spec.fix_on_change {
                continue;
            }
        }
        rows.push(GnssRow {
            line: r.line,
            t: r.t,
            lat_rad: pos[LAT].to_radians(),
            lon_rad: pos[LON].to_radians(),
            h_m: pos[H],
            std_ned_m,
        });
    }
    report.skipped.sort_by_key(|s| s.line);
    report.records = rows.len();
    Ok((CsvGnss { rows, repeated_rows, rows_without_fix, delimiter: table.delimiter, header: table.header }, report))
}
