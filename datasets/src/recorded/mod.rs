//! Readers for real recordings: CSV IMU logs, RTKLIB time-tag files and solution (`.pos`)
//! files, NMEA 0183 GGA/GST/RMC/ZDA, and GPS time conversions.
//!
//! Everything here is a *reader*: values come back in SI units and in the file's own frames
//! and time bases. Composing a drive (body-from-IMU rotations, rates → increments, mapping a
//! logger clock to GPS time) is done on top of this API by the caller.
//!
//! Every reader returns, next to what it read, a [`ReadReport`] that lists each thing it
//! skipped with its line (text) or byte offset (binary) and why. Problems that stop a read are
//! [`RecordedError`]s naming the file, the line or byte, what is wrong and, where one exists,
//! the manifest key that would fix it.
//!
//! The parsers are hand-written on byte slices rather than built on the `csv` crate: the
//! IMU files need per-line recovery (a cut first/last line, a field count that differs on one
//! line, delimiter detection among comma, semicolon and whitespace, decimal commas) with
//! line numbers in every report, and the `.pos`/NMEA formats are whitespace- or
//! sentence-framed rather than CSV. Splitting lines on a byte and parsing fields with
//! `str::parse::<f64>` reads 720,000 IMU rows well inside the 1 s budget without a dependency.

use std::collections::BTreeMap;
use std::path::Path;

pub mod csv_gnss;
pub mod csv_imu;
pub mod csv_pose;
mod csv_table;
pub mod gpstime;
pub mod nmea;
pub mod rtklib_pos;
pub mod rtklib_tag;

#[cfg(test)]
mod tests;

/// One thing a reader skipped, with where it was (1-based line, or byte offset for binary files).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Skipped {
    pub line: Option<usize>,
    pub byte: Option<u64>,
    pub reason: String,
}

/// What a reader read and what it skipped (every skip is listed; `summary()` gives counts per
/// reason in human words, e.g. "line 1: cut line (6 of 7 fields), skipped").
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct ReadReport {
    pub file: String,
    pub records: usize,
    pub skipped: Vec<Skipped>,
}

impl ReadReport {
    pub(crate) fn new(file: &str) -> Self {
        ReadReport { file: file.to_string(), records: 0, skipped: Vec::new() }
    }

    pub(crate) fn skip_line(&mut self, line: usize, reason: impl Into<String>) {
        self.skipped.push(Skipped { line: Some(line), byte: None, reason: reason.into() });
    }

    pub(crate) fn skip_byte(&mut self, byte: u64, reason: impl Into<String>) {
        self.skipped.push(Skipped { line: None, byte: Some(byte), reason: reason.into() });
    }

    /// Number of skips whose reason starts with `prefix`.
    pub fn count_reason(&self, prefix: &str) -> usize {
        self.skipped.iter().filter(|s| s.reason.starts_with(prefix)).count()
    }

    /// One line per distinct reason, in order of first appearance: the count and the first
    /// places it happened, e.g. "line 1: cut line (6 of 7 fields), skipped" or
    /// "3 lines (first 5, 9, 12): repeated time stamp, skipped".
    pub fn summary(&self) -> Vec<String> {
        let mut order: Vec<&str> = Vec::new();
        let mut groups: BTreeMap<&str, Vec<&Skipped>> = BTreeMap::new();
        for s in &self.skipped {
            let g = groups.entry(s.reason.as_str()).or_default();
            if g.is_empty() {
                order.push(s.reason.as_str());
            }
            g.push(s);
        }
        let mut out = Vec::with_capacity(order.len() + 1);
        out.push(format!("{}: {} records read, {} skipped", self.file, self.records, self.skipped.len()));
        for reason in order {
            let Some(g) = groups.get(reason) else { continue };
            let place = |s: &Skipped| match (s.line, s.byte) {
                (Some(l), _) => l.to_string(),
                (None, Some(b)) => b.to_string(),
                (None, None) => String::from("?"),
            };
            let unit = if g[0].line.is_some() { "line" } else { "byte" };
            if g.len() == 1 {
                out.push(format!("{unit} {}: {reason}, skipped", place(g[0])));
            } else {
                let first: Vec<String> = g.iter().take(5).map(|s| place(s)).collect();
                let more = if g.len() > 5 { ", …" } else { "" };
                let units = if unit == "line" { "lines" } else { "records" };
                let at = if unit == "line" { "" } else { " at bytes" };
                out.push(format!("{} {units} (first{at} {}{more}): {reason}, skipped", g.len(), first.join(", ")));
            }
        }
        out
    }
}

/// Why a read stopped.
#[derive(Debug, thiserror::Error)]
pub enum RecordedError {
    #[error("{file}: {source}")]
    Io { file: String, source: std::io::Error },
    /// A text problem that stops the read: names the file, the 1-based line (0 = the file as a
    /// whole or the reader's settings), what is wrong, and (when one exists) the manifest key
    /// that would fix it, e.g. "imu.columns" or "imu.accel_unit".
    #[error("{}", fmt_parse(file, *line, msg, key.as_deref()))]
    Parse { file: String, line: usize, msg: String, key: Option<String> },
    /// A binary problem: file, byte offset, msg.
    #[error("{file}: byte {offset}: {msg}")]
    Corrupt { file: String, offset: u64, msg: String },
}

fn fmt_parse(file: &str, line: usize, msg: &str, key: Option<&str>) -> String {
    let at = if line == 0 { format!("{file}: ") } else { format!("{file}:{line}: ") };
    match key {
        Some(k) => format!("{at}{msg} (set {k})"),
        None => format!("{at}{msg}"),
    }
}

impl RecordedError {
    pub(crate) fn parse(file: &str, line: usize, msg: impl Into<String>, key: Option<&str>) -> Self {
        RecordedError::Parse { file: file.to_string(), line, msg: msg.into(), key: key.map(str::to_string) }
    }
    pub(crate) fn corrupt(file: &str, offset: u64, msg: impl Into<String>) -> Self {
        RecordedError::Corrupt { file: file.to_string(), offset, msg: msg.into() }
    }
    /// The manifest key named by a `Parse` error, if any.
    pub fn key(&self) -> Option<&str> {
        match self {
            RecordedError::Parse { key, .. } => key.as_deref(),
            _ => None,
        }
    }
}

/// Reads a whole file, naming it in the error.
pub(crate) fn read_all(path: &Path) -> Result<(Vec<u8>, String), RecordedError> {
    let name = path.display().to_string();
    match std::fs::read(path) {
        Ok(b) => Ok((b, name)),
        Err(source) => Err(RecordedError::Io { file: name, source }),
    }
}

/// Lines of a text buffer: (1-based line number, line without '\n' and a trailing '\r').
pub(crate) fn lines(bytes: &[u8]) -> impl Iterator<Item = (usize, &[u8])> {
    let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
    let n = bytes.len();
    let mut parts = bytes.split(|&b| b == b'\n').enumerate();
    let mut consumed = 0usize;
    std::iter::from_fn(move || {
        let (i, l) = parts.next()?;
        let start = consumed;
        consumed += l.len() + 1;
        // The empty piece after a final '\n' is not a line.
        if start >= n && l.is_empty() {
            return None;
        }
        Some((i + 1, l.strip_suffix(b"\r").unwrap_or(l)))
    })
}

/// Trims ASCII whitespace from both ends.
#[inline]
pub(crate) fn trim(b: &[u8]) -> &[u8] {
    b.trim_ascii()
}

/// Parses an ASCII field as f64 (None for anything else, including empty).
#[inline]
pub(crate) fn parse_f64(b: &[u8]) -> Option<f64> {
    if b.is_empty() {
        return None;
    }
    std::str::from_utf8(b).ok()?.parse::<f64>().ok()
}

/// Short printable form of some bytes for messages.
pub(crate) fn show(b: &[u8]) -> String {
    let s = String::from_utf8_lossy(&b[..b.len().min(40)]).into_owned();
    if b.len() > 40 {
        format!("{s}…")
    } else {
        s
    }
}
