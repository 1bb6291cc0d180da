//! IMU logs as delimited text: one row per sample, columns named by a [`CsvImuSpec`].
//!
//! Column names: `ax ay az gx gy gz` (specific force and angular rate) or
//! `dvx dvy dvz dthx dthy dthz` (velocity and angle increments), `t` (time) and, for
//! `gps-week-sow`, `week`; `-` skips a column. Values come back in SI units (m/s², rad/s, or
//! m/s and rad for increments) in the IMU's own axes; `t` in seconds of the column's own time
//! base (see [`TimeColumns`]).
//!
//! What real logs do, and what the reader does about it:
//! - a header line (first non-blank line with a non-numeric word) is skipped and reported;
//!   lines starting with `#` or `%` are comments;
//! - the delimiter (comma, semicolon, tab or spaces) is detected from the first lines;
//!   with semicolons a decimal comma is accepted;
//! - a cut first or last data line (too few fields, or a number that does not parse) is
//!   skipped and reported as "cut line";
//! - in the middle of the file, a row with NaN/inf, a non-number or a wrong field count is
//!   skipped and reported; if more than 1 % of the rows are bad the read fails;
//! - repeated stamps (the first is kept) and backward jumps (rows are dropped until time
//!   passes the last kept stamp) are dropped and reported;
//! - a wrong field count on every line, a unit that the median |accel| contradicts, an empty
//!   file: errors naming the manifest key to fix.

use std::path::Path;

pub use super::csv_table::MAX_COLUMNS;
use super::csv_table::{check_spec, read_table, Col, TableSpec};
use super::{read_all, ReadReport, RecordedError};

/// Standard gravity, m/s² (for accelerometers logging in g).
pub const G0_M_S2: f64 = 9.80665;

/// Unit of the accelerometer columns.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum AccelUnit {
    /// Specific force in standard g (9.80665 m/s²): "g".
    G,
    /// Specific force in m/s²: "m/s^2".
    MPerS2,
    /// Velocity increments in m/s: "m/s".
    MPerSIncrement,
}

impl AccelUnit {
    pub const WORDS: &'static str = "\"g\", \"m/s^2\", \"m/s\"";
    pub fn parse(s: &str) -> Result<Self, String> {
        match s.trim() {
            "g" | "G" => Ok(AccelUnit::G),
            "m/s^2" | "m/s2" | "m/s²" => Ok(AccelUnit::MPerS2),
            "m/s" => Ok(AccelUnit::MPerSIncrement),
            o => Err(format!("unknown accelerometer unit \"{o}\"; expected one of {}", Self::WORDS)),
        }
    }
    fn scale(self) -> f64 {
        match self {
            AccelUnit::G => G0_M_S2,
            AccelUnit::MPerS2 | AccelUnit::MPerSIncrement => 1.0,
        }
    }
    fn is_increment(self) -> bool {
        self == AccelUnit::MPerSIncrement
    }
}

/// Unit of the gyro columns.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum GyroUnit {
    /// "deg/s"
    DegPerS,
    /// "rad/s"
    RadPerS,
    /// Angle increments in degrees: "deg".
    Deg,
    /// Angle increments in radians: "rad".
    Rad,
}

impl GyroUnit {
    pub const WORDS: &'static str = "\"deg/s\", \"rad/s\", \"deg\", \"rad\"";
    pub fn parse(s: &str) -> Result<Self, String> {
        match s.trim() {
            "deg/s" | "°/s" => Ok(GyroUnit::DegPerS),
            "rad/s" => Ok(GyroUnit::RadPerS),
            "deg" | "°" => Ok(GyroUnit::Deg),
            "rad" => Ok(GyroUnit::Rad),
            o => Err(format!("unknown gyro unit \"{o}\"; expected one of {}", Self::WORDS)),
        }
    }
    fn scale(self) -> f64 {
        match self {
            GyroUnit::DegPerS | GyroUnit::Deg => std::f64::consts::PI / 180.0,
            GyroUnit::RadPerS | GyroUnit::Rad => 1.0,
        }
    }
    fn is_increment(self) -> bool {
        matches!(self, GyroUnit::Deg | GyroUnit::Rad)
    }
}

/// What the time column(s) hold, and so what [`ImuRow::t`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum TimeColumns {
    /// `t` = GPS seconds of week (returned as is): "gps-sow".
    GpsSow,
    /// `week` + `t` (seconds of week) → GPS seconds since the GPS epoch: "gps-week-sow".
    GpsWeekSow,
    /// `t` = UNIX seconds, UTC (returned as is; the composer converts): "unix-s".
    UnixS,
    /// `t` = seconds of a logger clock (as is): "clock-s".
    ClockS,
    /// `t` = milliseconds of a logger clock (returned in seconds, /1000): "clock-ms".
    ClockMs,
}

impl TimeColumns {
    pub const WORDS: &'static str = "\"gps-sow\", \"gps-week-sow\", \"unix-s\", \"clock-s\", \"clock-ms\"";
    pub fn parse(s: &str) -> Result<Self, String> {
        match s.trim() {
            "gps-sow" => Ok(TimeColumns::GpsSow),
            "gps-week-sow" => Ok(TimeColumns::GpsWeekSow),
            "unix-s" => Ok(TimeColumns::UnixS),
            "clock-s" => Ok(TimeColumns::ClockS),
            "clock-ms" => Ok(TimeColumns::ClockMs),
            o => Err(format!("unknown time base \"{o}\"; expected one of {}", Self::WORDS)),
        }
    }
    /// Seconds per unit of the `t` column: `time_scale`, after `clock-ms`'s 1/1000.
    pub fn seconds_per_unit(self, time_scale: f64) -> f64 {
        time_scale * if self == TimeColumns::ClockMs { 1e-3 } else { 1.0 }
    }
}

/// How to read an IMU CSV.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CsvImuSpec {
    /// One name per column, in file order (see the module docs).
    pub columns: Vec<String>,
    pub accel_unit: AccelUnit,
    pub gyro_unit: GyroUnit,
    pub time: TimeColumns,
    /// The factor that turns the `t` column into seconds (after `clock-ms`'s 1/1000; default 1).
    #[serde(default = "one")]
    pub time_scale: f64,
}

fn one() -> f64 {
    1.0
}

impl CsvImuSpec {
    /// A spec from manifest-style words: columns comma- or space-separated
    /// ("ax,ay,az,gx,gy,gz,t"), units and time base as their `parse` words.
    pub fn from_words(columns: &str, accel_unit: &str, gyro_unit: &str, time: &str) -> Result<Self, String> {
        Ok(CsvImuSpec {
            columns: columns.split([',', ' ', ';', '\t']).filter(|s| !s.is_empty()).map(str::to_string).collect(),
            accel_unit: AccelUnit::parse(accel_unit)?,
            gyro_unit: GyroUnit::parse(gyro_unit)?,
            time: TimeColumns::parse(time)?,
            time_scale: 1.0,
        })
    }

    /// The rtklibexplorer GNSS_IMU logger: `ax,ay,az,gx,gy,gz,t` in g, deg/s and clock ms.
    pub fn rtklibexplorer() -> Self {
        CsvImuSpec {
            columns: ["ax", "ay", "az", "gx", "gy", "gz", "t"].iter().map(|s| s.to_string()).collect(),
            accel_unit: AccelUnit::G,
            gyro_unit: GyroUnit::DegPerS,
            time: TimeColumns::ClockMs,
            time_scale: 1.0,
        }
    }
}

/// One sample. `gyro` in rad/s (rates) or rad (increments), `accel` in m/s² or m/s.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ImuRow {
    /// 1-based line in the file.
    pub line: usize,
    /// Seconds in the time column's own base (see [`TimeColumns`]).
    pub t: f64,
    pub gyro: [f64; 3],
    pub accel: [f64; 3],
}

/// What [`read_csv_imu`] read.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CsvImu {
    pub rows: Vec<ImuRow>,
    /// True: `gyro`/`accel` are increments (rad, m/s); false: rates (rad/s, m/s²).
    pub increments: bool,
    pub time: TimeColumns,
    /// The detected delimiter: ',', ';', '\t' or ' ' (any run of spaces/tabs).
    pub delimiter: char,
    /// The header line, if the file had one.
    pub header: Option<String>,
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Role {
    Accel(usize),
    Gyro(usize),
    T,
    Week,
    Skip,
}

/// The GNSS column names: skipped by the IMU reader, so that one `columns` list can serve a
/// file that carries both (see [`super::csv_gnss`]).
pub(crate) const GNSS_COLUMN_NAMES: [&str; 6] = ["lat_deg", "lon_deg", "height_m", "std_n_m", "std_e_m", "std_u_m"];

struct Layout {
    cols: Vec<Col>,
    increments: bool,
}

fn layout(spec: &CsvImuSpec, file: &str) -> Result<Layout, RecordedError> {
    let key = Some("imu.columns");
    let has_week = spec.columns.iter().any(|c| c.trim() == "week");
    let week_base = spec.time == TimeColumns::GpsWeekSow;
    check_spec(file, spec.columns.len(), 7, spec.time_scale, week_base, has_week, ("imu.columns", "imu.time_scale"))?;
    let mut cols = Vec::with_capacity(spec.columns.len());
    let (mut rate, mut incr) = (0usize, 0usize);
    let mut seen = [0u8; 8]; // accel xyz, gyro xyz, t, week
    for name in &spec.columns {
        let r = match name.trim() {
            "ax" => Role::Accel(0),
            "ay" => Role::Accel(1),
            "az" => Role::Accel(2),
            "gx" => Role::Gyro(0),
            "gy" => Role::Gyro(1),
            "gz" => Role::Gyro(2),
            "dvx" => Role::Accel(0),
            "dvy" => Role::Accel(1),
            "dvz" => Role::Accel(2),
            "dthx" => Role::Gyro(0),
            "dthy" => Role::Gyro(1),
            "dthz" => Role::Gyro(2),
            "t" => Role::T,
            "week" => Role::Week,
            "-" | "" => Role::Skip,
            g if GNSS_COLUMN_NAMES.contains(&g) => Role::Skip,
            o => {
                return Err(RecordedError::parse(
                    file,
                    0,
                    format!(
                    "unknown column \"{o}\"; expected ax ay az gx gy gz, or dvx dvy dvz dthx dthy dthz, t, week, or - (GNSS columns {} are skipped)", GNSS_COLUMN_NAMES.join(" ")
                ),
                    key,
                ))
            }
        };
        let n = name.trim();
        if n.starts_with("dv") || n.starts_with("dth") {
            incr += 1;
        } else if matches!(r, Role::Accel(_) | Role::Gyro(_)) {
            rate += 1;
        }
        let slot = match r {
            Role::Accel(i) => Some(i),
            Role::Gyro(i) => Some(3 + i),
            Role::T => Some(6),
            Role::Week => Some(7),
            Role::Skip => None,
        };
        if let Some(s) = slot {
            seen[s] += 1;
            if seen[s] > 1 {
                return Err(RecordedError::parse(file, 0, format!("column \"{n}\" named twice"), key));
            }
        }
        cols.push(match r {
            Role::Accel(i) => Col::Value { slot: i, missing_ok: false },
            Role::Gyro(i) => Col::Value { slot: 3 + i, missing_ok: false },
            Role::T => Col::T,
            Role::Week => Col::Week,
            Role::Skip => Col::Skip,
        });
    }
    if rate > 0 && incr > 0 {
        return Err(RecordedError::parse(
            file,
            0,
            "rate columns (ax.. gx..) mixed with increment columns (dvx.. dthx..); use one kind",
            key,
        ));
    }
    if seen[..7].contains(&0) {
        return Err(RecordedError::parse(
            file,
            0,
            "columns must name all three accelerometer axes, all three gyro axes and t",
            key,
        ));
    }
    let increments = incr > 0;
    if spec.accel_unit.is_increment() != increments {
        let msg = if increments {
            "increment columns (dvx..) need accel_unit \"m/s\"".to_string()
        } else {
            format!("rate columns (ax..) need accel_unit \"g\" or \"m/s^2\", not {:?}", spec.accel_unit)
        };
        return Err(RecordedError::parse(file, 0, msg, Some("imu.accel_unit")));
    }
    if spec.gyro_unit.is_increment() != increments {
        let msg = if increments {
            "increment columns (dthx..) need gyro_unit \"deg\" or \"rad\""
        } else {
            "rate columns (gx..) need gyro_unit \"deg/s\" or \"rad/s\""
        };
        return Err(RecordedError::parse(file, 0, msg, Some("imu.gyro_unit")));
    }
    Ok(Layout { cols, increments })
}

/// Reads an IMU CSV file.
pub fn read_csv_imu(path: &Path, spec: &CsvImuSpec) -> Result<(CsvImu, ReadReport), RecordedError> {
    let (bytes, name) = read_all(path)?;
    read_csv_imu_bytes(&bytes, &name, spec)
}

/// Reads IMU CSV text from memory; `file_name` is used in reports and errors.
pub fn read_csv_imu_bytes(
    bytes: &[u8],
    file_name: &str,
    spec: &CsvImuSpec,
) -> Result<(CsvImu, ReadReport), RecordedError> {
    let lay = layout(spec, file_name)?;
    let (a_scale, g_scale) = (spec.accel_unit.scale(), spec.gyro_unit.scale());
    let t_scale = spec.time.seconds_per_unit(spec.time_scale);
    let mut report = ReadReport::new(file_name);
    let table_spec = TableSpec { cols: &lay.cols, names: &spec.columns, key: "imu.columns", t_scale };
    let table = read_table(bytes, file_name, &table_spec, &mut report)?;
    let rows: Vec<ImuRow> = table
        .rows
        .iter()
        .map(|r| ImuRow {
            line: r.line,
            t: r.t,
            accel: [r.v[0] * a_scale, r.v[1] * a_scale, r.v[2] * a_scale],
            gyro: [r.v[3] * g_scale, r.v[4] * g_scale, r.v[5] * g_scale],
        })
        .collect();
    if !lay.increments {
        check_accel_unit(&rows, spec.accel_unit, a_scale, file_name, table.first_data_line)?;
    }
    report.records = rows.len();
    Ok((
        CsvImu { rows, increments: lay.increments, time: spec.time, delimiter: table.delimiter, header: table.header },
        report,
    ))
}

/// Median |accel| of the file, in the file's own unit, against the unit it was said to be in.
fn check_accel_unit(
    rows: &[ImuRow],
    unit: AccelUnit,
    scale: f64,
    file: &str,
    line: usize,
) -> Result<(), RecordedError> {
    let stride = (rows.len() / 20_000).max(1);
    let mut norms: Vec<f64> = rows
        .iter()
        .step_by(stride)
        .map(|r| (r.accel[0] * r.accel[0] + r.accel[1] * r.accel[1] + r.accel[2] * r.accel[2]).sqrt() / scale)
        .collect();
    if norms.is_empty() {
        return Ok(());
    }
    let mid = norms.len() / 2;
    let (_, m, _) = norms.select_nth_unstable_by(mid, f64::total_cmp);
    let m = *m;
    let looks_g = (0.5..=2.0).contains(&m);
    let looks_ms2 = (5.0..=15.0).contains(&m);
    match unit {
        AccelUnit::G if looks_ms2 => Err(RecordedError::parse(
            file,
            line,
            format!("median |accel| is {m:.2} in the file's unit, which looks like m/s^2, but accel_unit is \"g\""),
            Some("imu.accel_unit"),
        )),
        AccelUnit::MPerS2 if looks_g => Err(RecordedError::parse(
            file,
            line,
            format!("median |accel| is {m:.3} in the file's unit, which looks like g, but accel_unit is \"m/s^2\""),
            Some("imu.accel_unit"),
        )),
        _ => Ok(()),
    }
}
