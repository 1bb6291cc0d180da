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

use super::{lines, parse_f64, read_all, trim, ReadReport, RecordedError};

/// Standard gravity, m/s² (for accelerometers logging in g).
pub const G0_M_S2: f64 = 9.80665;

/// Most columns a spec may name.
pub const MAX_COLUMNS: usize = 64;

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
}

/// How to read an IMU CSV.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CsvImuSpec {
    /// One name per column, in file order (see the module docs).
    pub columns: Vec<String>,
    pub accel_unit: AccelUnit,
    pub gyro_unit: GyroUnit,
    pub time: TimeColumns,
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
        })
    }

    /// The rtklibexplorer GNSS_IMU logger: `ax,ay,az,gx,gy,gz,t` in g, deg/s and clock ms.
    pub fn rtklibexplorer() -> Self {
        CsvImuSpec {
            columns: ["ax", "ay", "az", "gx", "gy", "gz", "t"].iter().map(|s| s.to_string()).collect(),
            accel_unit: AccelUnit::G,
            gyro_unit: GyroUnit::DegPerS,
            time: TimeColumns::ClockMs,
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

struct Layout {
    roles: Vec<Role>,
    increments: bool,
}

fn layout(spec: &CsvImuSpec, file: &str) -> Result<Layout, RecordedError> {
    let key = Some("imu.columns");
    if spec.columns.is_empty() || spec.columns.len() > MAX_COLUMNS {
        return Err(RecordedError::parse(
            file,
            0,
            format!("{} columns named; expected 7 to {MAX_COLUMNS}", spec.columns.len()),
            key,
        ));
    }
    let mut roles = Vec::with_capacity(spec.columns.len());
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
            o => {
                return Err(RecordedError::parse(
                    file,
                    0,
                    format!(
                    "unknown column \"{o}\"; expected ax ay az gx gy gz, or dvx dvy dvz dthx dthy dthz, t, week, or -"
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
        roles.push(r);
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
    let week_needed = spec.time == TimeColumns::GpsWeekSow;
    if week_needed != (seen[7] == 1) {
        let msg = if week_needed {
            "time gps-week-sow needs a \"week\" column next to \"t\""
        } else {
            "a \"week\" column is only read with time gps-week-sow"
        };
        return Err(RecordedError::parse(file, 0, msg, key));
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
    Ok(Layout { roles, increments })
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Delim {
    Byte(u8),
    Whitespace,
}

/// Splits a line into at most `MAX_COLUMNS` trimmed fields; returns the full field count.
#[inline]
fn split_fields<'a>(line: &'a [u8], delim: Delim, out: &mut [&'a [u8]; MAX_COLUMNS]) -> usize {
    let mut n = 0usize;
    match delim {
        Delim::Byte(d) => {
            for f in line.split(|&b| b == d) {
                if n < MAX_COLUMNS {
                    out[n] = trim(f);
                }
                n += 1;
            }
        }
        Delim::Whitespace => {
            for f in line.split(|&b| b == b' ' || b == b'\t').filter(|f| !f.is_empty()) {
                if n < MAX_COLUMNS {
                    out[n] = f;
                }
                n += 1;
            }
        }
    }
    n
}

/// Parses a field; with a semicolon delimiter a decimal comma is accepted.
#[inline]
fn field_f64(f: &[u8], decimal_comma: bool) -> Option<f64> {
    if let Some(v) = parse_f64(f) {
        return Some(v);
    }
    if decimal_comma && f.len() <= 64 && f.contains(&b',') {
        let mut buf = [0u8; 64];
        for (o, &b) in buf.iter_mut().zip(f) {
            *o = if b == b',' { b'.' } else { b };
        }
        return parse_f64(&buf[..f.len()]);
    }
    None
}

fn detect_delim(bytes: &[u8]) -> Delim {
    let mut commas = 0;
    let mut semis = 0;
    let mut tabs = 0;
    for (_, l) in lines(bytes).filter(|(_, l)| !trim(l).is_empty()).take(8) {
        commas += l.iter().filter(|&&b| b == b',').count();
        semis += l.iter().filter(|&&b| b == b';').count();
        tabs += l.iter().filter(|&&b| b == b'\t').count();
    }
    if semis > 0 && semis * 2 >= commas {
        Delim::Byte(b';')
    } else if commas > 0 {
        Delim::Byte(b',')
    } else if tabs > 0 {
        Delim::Byte(b'\t')
    } else {
        Delim::Whitespace
    }
}

/// A header: at least half of the fields are words (not numbers, NaN or inf).
fn looks_like_header(fields: &[&[u8]]) -> bool {
    let words = fields
        .iter()
        .filter(|f| {
            f.first().is_some_and(|b| b.is_ascii_alphabetic() || *b == b'"' || *b == b'_')
                && parse_f64(f).is_none()
                && !f.eq_ignore_ascii_case(b"nan")
                && !f.eq_ignore_ascii_case(b"inf")
        })
        .count();
    !fields.is_empty() && 2 * words >= fields.len()
}

/// Why a data line was bad.
enum Bad {
    Fields(usize),
    NotANumber(usize),
    NonFinite(usize),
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
    let ncols = lay.roles.len();
    let delim = detect_delim(bytes);
    let decimal_comma = delim == Delim::Byte(b';');
    let (a_scale, g_scale) = (spec.accel_unit.scale(), spec.gyro_unit.scale());
    let t_scale = if spec.time == TimeColumns::ClockMs { 1e-3 } else { 1.0 };

    let mut report = ReadReport::new(file_name);
    // A rough capacity: real rows are 30-80 bytes.
    let mut rows: Vec<ImuRow> = Vec::with_capacity(bytes.len() / 40 + 1);
    let mut bad: Vec<(usize, Bad)> = Vec::new();
    let mut header: Option<String> = None;
    let mut data_lines = 0usize;
    let mut first_data_line = 0usize;
    let mut last_data_line = 0usize;
    let mut last_t = f64::NEG_INFINITY;
    // Monotonicity drops are reported after the loop, once cut lines are known.
    let mut drops: Vec<(usize, bool)> = Vec::new(); // (line, repeated?)
    let mut fields: [&[u8]; MAX_COLUMNS] = [&[]; MAX_COLUMNS];

    for (ln, raw) in lines(bytes) {
        let l = trim(raw);
        if l.is_empty() {
            continue;
        }
        if l[0] == b'#' || l[0] == b'%' {
            report.skip_line(ln, "comment line");
            continue;
        }
        let n = split_fields(l, delim, &mut fields);
        if data_lines == 0 && header.is_none() && looks_like_header(&fields[..n.min(MAX_COLUMNS)]) {
            header = Some(String::from_utf8_lossy(l).into_owned());
            report.skip_line(ln, "header line");
            continue;
        }
        data_lines += 1;
        if data_lines == 1 {
            first_data_line = ln;
        }
        last_data_line = ln;
        if n != ncols {
            bad.push((ln, Bad::Fields(n)));
            continue;
        }
        let mut acc = [0.0f64; 3];
        let mut gyr = [0.0f64; 3];
        let mut t = 0.0f64;
        let mut week = 0.0f64;
        let mut problem: Option<Bad> = None;
        for (i, role) in lay.roles.iter().enumerate() {
            if *role == Role::Skip {
                continue;
            }
            let Some(v) = field_f64(fields[i], decimal_comma) else {
                problem = Some(Bad::NotANumber(i));
                break;
            };
            if !v.is_finite() {
                problem = Some(Bad::NonFinite(i));
                break;
            }
            match *role {
                Role::Accel(k) => acc[k] = v * a_scale,
                Role::Gyro(k) => gyr[k] = v * g_scale,
                Role::T => t = v * t_scale,
                Role::Week => week = v,
                Role::Skip => {}
            }
        }
        if let Some(p) = problem {
            bad.push((ln, p));
            continue;
        }
        if spec.time == TimeColumns::GpsWeekSow {
            if week.fract() != 0.0 || !(0.0..=1e5).contains(&week) {
                bad.push((ln, Bad::NotANumber(lay.roles.iter().position(|r| *r == Role::Week).unwrap_or(0))));
                continue;
            }
            t += week * super::gpstime::WEEK_S;
        }
        if t <= last_t {
            drops.push((ln, t == last_t));
            continue;
        }
        last_t = t;
        rows.push(ImuRow { line: ln, t, gyro: gyr, accel: acc });
    }

    if data_lines == 0 {
        let msg = if header.is_some() { "no data lines after the header" } else { "empty file (no data lines)" };
        return Err(RecordedError::parse(file_name, 0, msg, None));
    }

    let col_name = |i: usize| spec.columns.get(i).map(|s| s.as_str()).unwrap_or("?").to_string();
    let describe = |b: &Bad| match b {
        Bad::Fields(n) => format!("{n} of {ncols} fields"),
        Bad::NotANumber(i) => format!("not a number in column {}", col_name(*i)),
        Bad::NonFinite(i) => format!("NaN or infinite value in column {}", col_name(*i)),
    };

    // Every line has the wrong field count: the spec's columns are wrong.
    if rows.is_empty() && drops.is_empty() {
        if let Some((ln, Bad::Fields(n))) = bad.iter().find(|(l, _)| *l != last_data_line || data_lines == 1) {
            return Err(RecordedError::parse(
                file_name,
                *ln,
                format!("{n} fields, expected {ncols}"),
                Some("imu.columns"),
            ));
        }
        if let Some((ln, b)) = bad.first() {
            return Err(RecordedError::parse(
                file_name,
                *ln,
                format!("no readable rows: {}", describe(b)),
                Some("imu.columns"),
            ));
        }
    }

    let mut middle_bad = 0usize;
    let mut first_middle_bad: Option<(usize, String)> = None;
    let mut skips: Vec<(usize, String)> = Vec::with_capacity(bad.len() + drops.len());
    for (ln, b) in &bad {
        let cut = (*ln == first_data_line || *ln == last_data_line)
            && match b {
                Bad::Fields(n) => *n < ncols,
                Bad::NotANumber(_) => true,
                Bad::NonFinite(_) => false,
            };
        if cut {
            skips.push((*ln, format!("cut line ({})", describe(b))));
        } else {
            middle_bad += 1;
            let reason = match b {
                Bad::Fields(n) => format!("{n} fields, expected {ncols}"),
                _ => describe(b),
            };
            if first_middle_bad.is_none() {
                first_middle_bad = Some((*ln, reason.clone()));
            }
            skips.push((*ln, reason));
        }
    }
    let judged = data_lines.saturating_sub(data_lines.min(2));
    if middle_bad > 0 && (middle_bad as f64) > 0.01 * judged.max(1) as f64 {
        if let Some((ln, reason)) = first_middle_bad {
            return Err(RecordedError::parse(
                file_name,
                ln,
                format!("{reason}; {middle_bad} of {data_lines} rows are bad (more than 1 %)"),
                Some("imu.columns"),
            ));
        }
    }
    for (ln, repeated) in drops {
        skips.push((ln, if repeated { "repeated time stamp" } else { "time stamp went backwards" }.to_string()));
    }
    skips.sort_by_key(|(l, _)| *l);
    report.skipped.reserve(skips.len());
    for (ln, r) in skips {
        report.skip_line(ln, r);
    }
    report.skipped.sort_by_key(|s| s.line);

    if rows.is_empty() {
        return Err(RecordedError::parse(file_name, first_data_line, "no readable rows", Some("imu.columns")));
    }

    if !lay.increments {
        check_accel_unit(&rows, spec.accel_unit, a_scale, file_name, first_data_line)?;
    }

    report.records = rows.len();
    let delimiter = match delim {
        Delim::Byte(b) => b as char,
        Delim::Whitespace => ' ',
    };
    Ok((CsvImu { rows, increments: lay.increments, time: spec.time, delimiter, header }, report))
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
