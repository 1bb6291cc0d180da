//! The config file's error type. Every variant names what was wrong and where (the file with
//! line and column, or the origin and the field).

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// A TOML file that does not parse or holds a bad value.
    #[error("{file}:{line}:{column}: {msg}")]
    File { file: String, line: usize, column: usize, msg: String },
    /// A bad value that has no position (built in code rather than read from a file).
    #[error("{origin}: `{field}`: {msg}")]
    Field { origin: String, field: String, msg: String },
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: cannot encode {what}: {msg}")]
    Encode { path: PathBuf, what: String, msg: String },
}

impl ConfigError {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        ConfigError::Io { path: path.into(), source }
    }
}

/// 1-based line and column of a byte offset in `text` (also used by the tuner's search-space
/// errors).
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let col = before.rfind('\n').map_or(offset, |p| offset - p - 1) + 1;
    (line, col)
}

/// Convert a toml deserialisation error into a `ConfigError::File` with its position.
pub(crate) fn toml_error(file: &str, text: &str, e: &toml::de::Error) -> ConfigError {
    let (line, column) = e.span().map_or((0, 0), |s| line_col(text, s.start));
    ConfigError::File { file: file.to_string(), line, column, msg: e.message().trim().to_string() }
}
