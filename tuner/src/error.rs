//! The tuner's error type. Every variant names what was wrong and where (file and line, the
//! parameter or field, the drive and batch).

use std::path::PathBuf;

use crate::backend::BackendError;

/// One re-checked candidate whose scores disagree beyond the budget.
#[derive(Clone, Debug, PartialEq)]
pub struct RecheckMismatch {
    pub id: u64,
    pub batch_score: f64,
    pub reference_score: f64,
    pub rel_diff: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum TunerError {
    /// A search-space TOML file that does not parse or holds a bad value.
    #[error("{file}:{line}:{column}: {msg}")]
    File { file: String, line: usize, column: usize, msg: String },
    /// A bad value that has no position (built in code rather than read from a file).
    #[error("{origin}: `{field}`: {msg}")]
    Field { origin: String, field: String, msg: String },
    /// The filter config file (`best.toml`): read, written or checked by egi-config.
    #[error(transparent)]
    Config(#[from] egi_config::ConfigError),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("invalid sweep spec: {0}")]
    Spec(String),
    #[error("backend `{backend}` failed on drive {drive} (journal batch {batch}): {source}")]
    Backend { backend: String, drive: usize, batch: u64, source: BackendError },
    #[error("{path}:{line}: {msg}")]
    Journal { path: PathBuf, line: usize, msg: String },
    #[error("objective `{objective}`: {msg}")]
    Objective { objective: String, msg: String },
    #[error(
        "re-check on the reference backend failed: {} of the top candidates disagree by more than {:.3} % (worst: id {} batch {} vs reference {}, {:.3} %)",
        .mismatches.len(), .budget_rel * 100.0,
        .mismatches[0].id, .mismatches[0].batch_score, .mismatches[0].reference_score,
        .mismatches[0].rel_diff * 100.0
    )]
    RecheckMismatch { budget_rel: f64, mismatches: Vec<RecheckMismatch> },
    #[error("{path}: cannot encode {what}: {msg}")]
    Encode { path: PathBuf, what: String, msg: String },
    /// A shard (or merge) whose drive file is not the one the sharded sweep was started with.
    #[error(
        "drive {drive} ({name}, {file}): its SHA-256 is {got}, but the sweep recorded in {} was started with a file whose SHA-256 is {recorded}: a different file; refusing to evaluate it (give every shard the same drive files)",
        .path.display()
    )]
    DriveMismatch { drive: usize, name: String, file: String, got: String, recorded: String, path: PathBuf },
    /// A merge of a sharded sweep some of whose shards have not finished.
    #[error("{}", crate::shard::describe_incomplete(.out_dir, *.count, .missing))]
    ShardsIncomplete { out_dir: PathBuf, count: usize, missing: Vec<crate::shard::MissingShard> },
}

impl TunerError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        TunerError::Io { path: path.into(), source }
    }
}

pub(crate) use egi_config::error::line_col;

/// Convert a toml deserialisation error into a `TunerError::File` with its position.
pub(crate) fn toml_error(file: &str, text: &str, e: &toml::de::Error) -> TunerError {
    let (line, column) = e.span().map_or((0, 0), |s| line_col(text, s.start));
    TunerError::File { file: file.to_string(), line, column, msg: e.message().trim().to_string() }
}
