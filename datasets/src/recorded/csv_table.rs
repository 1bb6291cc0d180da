//! The delimited-text machinery shared by the IMU and the GNSS CSV readers: delimiter
//! detection, header and comment lines, cut first/last lines, bad rows (more than 1 % fails the
//! read), repeated and backward stamps, and errors that name the file, the line and the
//! manifest key. What the columns mean is the caller's: a [`Col`] per column.

use super::{lines, parse_f64, trim, ReadReport, RecordedError};

/// Most columns a spec may name.
pub const MAX_COLUMNS: usize = 64;

/// Most value slots one row carries.
pub(crate) const MAX_SLOTS: usize = 10;

/// What one column holds.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) enum Col {
    /// A number into value slot `slot`. `missing_ok`: an empty, NaN or infinite field is stored
    /// as NaN for the caller to judge (a GNSS column before the first fix) instead of making the
    /// row bad.
    Value { slot: usize, missing_ok: bool },
    /// The time stamp.
    T,
    /// The GPS week (added to `t` as whole weeks).
    Week,
    /// Not read.
    Skip,
}

/// How to read one table.
pub(crate) struct TableSpec<'a> {
    /// One per column, in file order.
    pub cols: &'a [Col],
    /// The names the user gave the columns (for messages).
    pub names: &'a [String],
    /// The manifest key that lists the columns (named in errors), e.g. "imu.columns".
    pub key: &'static str,
    /// The factor that turns the `t` column into seconds.
    pub t_scale: f64,
}

/// The checks every CSV spec shares: 1 ..= `MAX_COLUMNS` columns (at least `min`), a positive
/// time scale, and a `week` column exactly when the time base is `gps-week-sow`. `keys`: the
/// manifest's columns and time-scale keys, named in the errors.
pub(crate) fn check_spec(
    file: &str,
    n_columns: usize,
    min: usize,
    time_scale: f64,
    week_base: bool,
    has_week: bool,
    keys: (&'static str, &'static str),
) -> Result<(), RecordedError> {
    let (columns_key, scale_key) = keys;
    if n_columns == 0 || n_columns > MAX_COLUMNS {
        return Err(RecordedError::parse(
            file,
            0,
            format!("{n_columns} columns named; expected {min} to {MAX_COLUMNS}"),
            Some(columns_key),
        ));
    }
    if !(time_scale.is_finite() && time_scale > 0.0) {
        return Err(RecordedError::parse(
            file,
            0,
            format!("time scale {time_scale}: expected a positive factor (seconds per unit of the t column)"),
            Some(scale_key),
        ));
    }
    if week_base != has_week {
        let msg = if week_base {
            "time gps-week-sow needs a \"week\" column next to \"t\""
        } else {
            "a \"week\" column is only read with time gps-week-sow"
        };
        return Err(RecordedError::parse(file, 0, msg, Some(columns_key)));
    }
    Ok(())
}

/// One row: its 1-based line, its stamp (seconds, weeks added), its values by slot.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TableRow {
    pub line: usize,
    pub t: f64,
    pub v: [f64; MAX_SLOTS],
}

/// What [`read_table`] read.
pub(crate) struct Table {
    pub rows: Vec<TableRow>,
    /// ',', ';', '\t' or ' ' (any run of spaces/tabs).
    pub delimiter: char,
    pub header: Option<String>,
    /// The first data line (1-based).
    pub first_data_line: usize,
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
    Week(usize),
}

/// Reads a delimited table; what it skips goes into `report`.
pub(crate) fn read_table(
    bytes: &[u8],
    file_name: &str,
    spec: &TableSpec,
    report: &mut ReadReport,
) -> Result<Table, RecordedError> {
    let ncols = spec.cols.len();
    let key = Some(spec.key);
    let delim = detect_delim(bytes);
    let decimal_comma = delim == Delim::Byte(b';');
    // A rough capacity: real rows are 30-80 bytes.
    let mut rows: Vec<TableRow> = Vec::with_capacity(bytes.len() / 40 + 1);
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
        let mut v = [0.0f64; MAX_SLOTS];
        let mut t = 0.0f64;
        let mut week = 0.0f64;
        let mut problem: Option<Bad> = None;
        for (i, col) in spec.cols.iter().enumerate() {
            if *col == Col::Skip {
                continue;
            }
            let value = field_f64(fields[i], decimal_comma);
            if let Col::Value { slot, missing_ok: true } = *col {
                v[slot] = match value {
                    Some(x) if x.is_finite() => x,
                    Some(_) => f64::NAN,
                    None if fields[i].is_empty() => f64::NAN,
                    None => {
                        problem = Some(Bad::NotANumber(i));
                        break;
                    }
                };
                continue;
            }
            let Some(x) = value else {
                problem = Some(Bad::NotANumber(i));
                break;
            };
            if !x.is_finite() {
                problem = Some(Bad::NonFinite(i));
                break;
            }
            match *col {
                Col::Value { slot, .. } => v[slot] = x,
                Col::T => t = x * spec.t_scale,
                Col::Week => week = x,
                Col::Skip => {}
            }
        }
        if let Some(p) = problem {
            bad.push((ln, p));
            continue;
        }
        if let Some(w) = spec.cols.iter().position(|c| *c == Col::Week) {
            if week.fract() != 0.0 || !(0.0..=1e5).contains(&week) {
                bad.push((ln, Bad::Week(w)));
                continue;
            }
            t += week * super::gpstime::WEEK_S;
        }
        if t <= last_t {
            drops.push((ln, t == last_t));
            continue;
        }
        last_t = t;
        rows.push(TableRow { line: ln, t, v });
    }

    if data_lines == 0 {
        let msg = if header.is_some() { "no data lines after the header" } else { "empty file (no data lines)" };
        return Err(RecordedError::parse(file_name, 0, msg, None));
    }

    let col_name = |i: usize| spec.names.get(i).map(|s| s.as_str()).unwrap_or("?").to_string();
    let describe = |b: &Bad| match b {
        Bad::Fields(n) => format!("{n} of {ncols} fields"),
        Bad::NotANumber(i) => format!("not a number in column {}", col_name(*i)),
        Bad::NonFinite(i) => format!("NaN or infinite value in column {}", col_name(*i)),
        Bad::Week(i) => format!("not a GPS week (a whole number 0 .. 100000) in column {}", col_name(*i)),
    };

    // Every line has the wrong field count: the spec's columns are wrong.
    if rows.is_empty() && drops.is_empty() {
        if let Some((ln, Bad::Fields(n))) = bad.iter().find(|(l, _)| *l != last_data_line || data_lines == 1) {
            return Err(RecordedError::parse(file_name, *ln, format!("{n} fields, expected {ncols}"), key));
        }
        if let Some((ln, b)) = bad.first() {
            return Err(RecordedError::parse(file_name, *ln, format!("no readable rows: {}", describe(b)), key));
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
                Bad::NonFinite(_) | Bad::Week(_) => false,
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
                key,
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
        return Err(RecordedError::parse(file_name, first_data_line, "no readable rows", key));
    }
    let delimiter = match delim {
        Delim::Byte(b) => b as char,
        Delim::Whitespace => ' ',
    };
    Ok(Table { rows, delimiter, header, first_data_line })
}
