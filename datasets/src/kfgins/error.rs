//! Errors of the KF-GINS readers, writers and configuration.

use std::path::PathBuf;

use thiserror::Error;

/// What is wrong with one line of a KF-GINS text file.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum LineError {
    /// The line has a column count the format does not allow.
    #[error("expected {expected} columns, found {found}")]
    ColumnCount {
        /// Human-readable allowed counts, e.g. "7 or 8", or "7 (as on line 3)" when the first data
        /// line with an allowed count fixed it.
        expected: String,
        found: usize,
    },
    /// A field is not a number. `column` is 1-based.
    #[error("column {column}: cannot parse {text:?} as a number")]
    BadNumber { column: usize, text: String },
    /// A field is NaN or infinite. `column` is 1-based.
    #[error("column {column}: non-finite value {text:?}")]
    NonFinite { column: usize, text: String },
    /// A field is a number but outside its valid range (latitude beyond ±90°, negative σ, …).
    #[error("column {column} ({name}): {value} is out of range ({allowed})")]
    OutOfRange { column: usize, name: &'static str, value: f64, allowed: &'static str },
    /// The same time stamp as another (kept) record's.
    #[error("duplicate time stamp {t_s} s (also on line {other_line})")]
    DuplicateTime { t_s: f64, other_line: usize },
    /// A time stamp earlier than that of the previous (kept) record.
    #[error("time stamp {t_s} s goes backwards (line {previous_line} had {previous_t_s} s)")]
    NonMonotonicTime { t_s: f64, previous_t_s: f64, previous_line: usize },
    /// Lenient mode only: a time stamp later than that of the next kept record (e.g. a line
    /// moved earlier in the file, or a corrupted digit that jumps ahead).
    #[error("time stamp {t_s} s is out of order (later than line {next_line}'s {next_t_s} s that follows it)")]
    TimeOutOfOrder { t_s: f64, next_t_s: f64, next_line: usize },
}

/// Any error of the `kfgins` module. Every variant names the file; line errors also the
/// 1-based line, configuration errors the YAML field.
#[derive(Debug, Error)]
pub enum KfGinsError {
    /// The file could not be opened, read, created or written.
    #[error("{}: {source}", .path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A data line is bad (strict mode: the first bad line of the file).
    #[error("{}:{line}: {reason}", .path.display())]
    Line { path: PathBuf, line: usize, reason: LineError },
    /// The file holds no data records at all (strict mode).
    #[error("{}: no data records ({lines} lines, {skipped} of them bad)", .path.display())]
    NoRecords { path: PathBuf, lines: usize, skipped: usize },
    /// The YAML could not be parsed into a KF-GINS configuration (missing or mistyped field;
    /// serde_yaml's message names the field and the line/column).
    #[error("{}: {message}", .path.display())]
    Yaml { path: PathBuf, message: String },
    /// A configuration field parsed but its value is invalid.
    #[error("{}: field `{field}`: {message}", .path.display())]
    ConfigValue { path: PathBuf, field: String, message: String },
    /// A `.nav` file gives the GPS week on some lines and 0 (not given) on others.
    #[error(
        "{}: data record {record} has GPS week {week} but the first has {first_week}: a .nav file gives the week on every line or on none (0)",
        .path.display()
    )]
    NavWeeks { path: PathBuf, record: usize, week: u32, first_week: u32 },
    /// A writer was handed a value it cannot write into a file the readers accept.
    #[error("{}: record {index}: {message}", .path.display())]
    InvalidRecord { path: PathBuf, index: usize, message: String },
}

impl KfGinsError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        KfGinsError::Io { path: path.into(), source }
    }
}
