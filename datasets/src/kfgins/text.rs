//! The shared engine of the KF-GINS text readers: whole-file read, fast line splitting,
//! parallel parsing in chunks (rayon), column checks, time-order checks, strict and lenient
//! modes.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::error::{KfGinsError, LineError};

/// How a reader treats bad lines.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ReadMode {
    /// The first bad line is an error (file and 1-based line). The default, used by `egi run`.
    #[default]
    Strict,
    /// Bad lines are skipped and reported in [`ReadReport::skipped`]; good records are kept.
    /// Used by `egi inspect`.
    Lenient,
}

/// A line that a lenient read skipped, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct SkippedLine {
    /// 1-based line number.
    pub line: usize,
    pub reason: LineError,
}

/// What a reader returns: the records, and what it skipped.
#[derive(Clone, Debug, PartialEq)]
pub struct ReadReport<T> {
    pub path: PathBuf,
    /// Good records in file order (time strictly increasing).
    pub records: Vec<T>,
    /// Bad lines (always empty in strict mode), ordered by line.
    pub skipped: Vec<SkippedLine>,
    /// The column count of the data lines (fixed by the first data line with an allowed count).
    pub columns: Option<usize>,
    /// All lines of the file, data or not.
    pub lines: usize,
    /// `#` comment lines and blank lines (not data, not counted as skipped).
    pub comment_or_blank_lines: usize,
}

impl<T> ReadReport<T> {
    /// One line per skipped line, `path:line: reason`, for printing.
    pub fn skipped_messages(&self) -> Vec<String> {
        self.skipped.iter().map(|s| format!("{}:{}: {}", self.path.display(), s.line, s.reason)).collect()
    }
}

/// A line-oriented KF-GINS text format.
pub(crate) trait TextFormat: Sync {
    type Record: Send;
    /// Column counts this format allows on a data line.
    fn allowed_columns(&self) -> &[usize];
    /// Build one record from the parsed (finite) values of a line.
    fn build(&self, values: &[f64]) -> Result<Self::Record, LineError>;
    fn time_s(record: &Self::Record) -> f64;
}

/// At most this many columns are parsed; longer lines are counted and rejected.
const MAX_FIELDS: usize = 16;
/// Files smaller than this are parsed in one piece.
const PARALLEL_MIN_BYTES: usize = 1 << 20;
const CHUNK_MIN_BYTES: usize = 1 << 19;

/// Field separators inside a line ('\n' ends the line and is handled apart).
#[inline]
fn is_space(b: u8) -> bool {
    matches!(b, b' ' | b'\t' | b'\r' | b'\x0b' | b'\x0c')
}

/// One line, tokenized.
struct Line {
    /// Number of fields (may exceed MAX_FIELDS; only the first MAX_FIELDS are stored).
    n: usize,
    /// `#` comment or blank.
    comment: bool,
    /// Byte ranges of the fields within the chunk.
    fields: [(usize, usize); MAX_FIELDS],
}

/// Tokenize the line starting at `*pos` in one pass and move `*pos` past its '\n'.
#[inline]
fn next_line(data: &[u8], pos: &mut usize, line: &mut Line) {
    let len = data.len();
    let mut i = *pos;
    let mut n = 0usize;
    line.comment = false;
    loop {
        while i < len && is_space(data[i]) {
            i += 1;
        }
        if i == len || data[i] == b'\n' {
            break;
        }
        if n == 0 && data[i] == b'#' {
            line.comment = true;
            i = data[i..].iter().position(|&b| b == b'\n').map_or(len, |p| i + p);
            break;
        }
        let start = i;
        while i < len && data[i] != b'\n' && !is_space(data[i]) {
            i += 1;
        }
        if n < MAX_FIELDS {
            line.fields[n] = (start, i);
        }
        n += 1;
    }
    line.n = n;
    if n == 0 {
        line.comment = true;
    }
    *pos = i + 1;
}

fn field_text(field: &[u8]) -> String {
    let s = String::from_utf8_lossy(field);
    if s.chars().count() > 40 {
        let mut t: String = s.chars().take(40).collect();
        t.push('…');
        t
    } else {
        s.into_owned()
    }
}

/// Parse one field. `text` is the chunk as `str` when it is valid UTF-8 (checked once).
#[inline]
fn parse_field(data: &[u8], text: Option<&str>, (s, e): (usize, usize), column: usize) -> Result<f64, LineError> {
    let field = match text.and_then(|t| t.get(s..e)) {
        Some(f) => Some(f),
        None => std::str::from_utf8(&data[s..e]).ok(),
    };
    let v = field
        .and_then(|f| f.parse::<f64>().ok())
        .ok_or_else(|| LineError::BadNumber { column, text: field_text(&data[s..e]) })?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(LineError::NonFinite { column, text: field_text(&data[s..e]) })
    }
}

fn describe(allowed: &[usize]) -> String {
    match allowed {
        [one] => one.to_string(),
        _ => {
            let (last, rest) = allowed.split_last().expect("non-empty");
            let rest: Vec<String> = rest.iter().map(|c| c.to_string()).collect();
            format!("{} or {last}", rest.join(", "))
        }
    }
}

struct Chunk<R> {
    records: Vec<R>,
    /// Chunk-local 0-based line index of each record.
    record_lines: Vec<usize>,
    /// Chunk-local 0-based line index and reason.
    skipped: Vec<(usize, LineError)>,
    lines: usize,
    comments: usize,
}

fn parse_chunk<F: TextFormat>(
    fmt: &F,
    data: &[u8],
    columns: Option<usize>,
    allowed_text: &str,
    strict: bool,
) -> Chunk<F::Record> {
    let text = std::str::from_utf8(data).ok();
    let mut chunk = Chunk {
        records: Vec::with_capacity(data.len() / 64 + 1),
        record_lines: Vec::with_capacity(data.len() / 64 + 1),
        skipped: Vec::new(),
        lines: 0,
        comments: 0,
    };
    let mut values = [0f64; MAX_FIELDS];
    let mut line = Line { n: 0, comment: false, fields: [(0, 0); MAX_FIELDS] };
    let mut pos = 0usize;
    let mut idx = 0usize;
    while pos < data.len() {
        next_line(data, &mut pos, &mut line);
        idx += 1;
        if line.comment {
            chunk.comments += 1;
            continue;
        }
        let n = line.n;
        let result = (|| {
            if columns != Some(n) {
                return Err(LineError::ColumnCount { expected: allowed_text.to_string(), found: n });
            }
            for (k, (value, &field)) in values.iter_mut().zip(&line.fields[..n]).enumerate() {
                *value = parse_field(data, text, field, k + 1)?;
            }
            fmt.build(&values[..n])
        })();
        match result {
            Ok(r) => {
                chunk.records.push(r);
                chunk.record_lines.push(idx - 1);
            }
            Err(e) => {
                chunk.skipped.push((idx - 1, e));
                if strict {
                    break;
                }
            }
        }
    }
    chunk.lines = idx;
    chunk
}

/// Chunk boundaries: each chunk but the last ends just after a '\n'.
fn chunk_bounds(data: &[u8]) -> Vec<usize> {
    let mut bounds = vec![0usize];
    if data.len() >= PARALLEL_MIN_BYTES {
        let threads = rayon::current_num_threads().max(1);
        let n = (data.len() / CHUNK_MIN_BYTES).clamp(1, threads * 8);
        for i in 1..n {
            let target = i * data.len() / n;
            let last = *bounds.last().expect("non-empty");
            if target <= last {
                continue;
            }
            match data[target..].iter().position(|&b| b == b'\n') {
                Some(p) if target + p + 1 < data.len() => bounds.push(target + p + 1),
                _ => break,
            }
        }
    }
    bounds.push(data.len());
    bounds
}

/// Read and parse a whole file.
pub(crate) fn read_text<F: TextFormat>(
    path: &Path,
    fmt: &F,
    mode: ReadMode,
) -> Result<ReadReport<F::Record>, KfGinsError> {
    let bytes = std::fs::read(path).map_err(|e| KfGinsError::io(path, e))?;
    parse_text(path, &bytes, fmt, mode)
}

/// Parse the bytes of a file (`path` is only used in messages).
pub(crate) fn parse_text<F: TextFormat>(
    path: &Path,
    bytes: &[u8],
    fmt: &F,
    mode: ReadMode,
) -> Result<ReadReport<F::Record>, KfGinsError> {
    let data = bytes.strip_prefix(b"\xEF\xBB\xBF".as_slice()).unwrap_or(bytes);
    let strict = mode == ReadMode::Strict;
    let allowed = fmt.allowed_columns();

    // The first data line with an allowed column count fixes the count for the whole file.
    let mut columns = None;
    let mut first_line = 0usize;
    let mut line = Line { n: 0, comment: false, fields: [(0, 0); MAX_FIELDS] };
    let mut pos = 0usize;
    while pos < data.len() {
        next_line(data, &mut pos, &mut line);
        first_line += 1;
        if !line.comment && allowed.contains(&line.n) {
            columns = Some(line.n);
            break;
        }
    }
    let allowed_text = match columns {
        Some(n) if allowed.len() > 1 => format!("{n} (as on line {first_line})"),
        Some(n) => n.to_string(),
        None => describe(allowed),
    };

    let bounds = chunk_bounds(data);
    let chunks: Vec<Chunk<F::Record>> =
        bounds.par_windows(2).map(|w| parse_chunk(fmt, &data[w[0]..w[1]], columns, &allowed_text, strict)).collect();

    // Sequential merge: global line numbers.
    let total_records: usize = chunks.iter().map(|c| c.records.len()).sum();
    let mut records = Vec::with_capacity(total_records);
    let mut record_lines = Vec::with_capacity(total_records);
    let mut skipped = Vec::new();
    let mut lines = 0usize;
    let mut comments = 0usize;
    for chunk in chunks {
        let offset = lines;
        records.extend(chunk.records);
        record_lines.extend(chunk.record_lines.into_iter().map(|l| offset + l + 1));
        skipped.extend(chunk.skipped.into_iter().map(|(l, reason)| SkippedLine { line: offset + l + 1, reason }));
        lines += chunk.lines;
        comments += chunk.comments;
    }
    let times: Vec<f64> = records.iter().map(F::time_s).collect();

    if strict {
        // The first error of the file: a bad line, or an earlier time-order error.
        let first_bad = skipped.first().map_or(usize::MAX, |s| s.line);
        for i in 1..times.len() {
            if record_lines[i] > first_bad {
                break;
            }
            let (t, pt) = (times[i], times[i - 1]);
            if t <= pt {
                let reason = if t == pt {
                    LineError::DuplicateTime { t_s: t, other_line: record_lines[i - 1] }
                } else {
                    LineError::NonMonotonicTime { t_s: t, previous_t_s: pt, previous_line: record_lines[i - 1] }
                };
                return Err(KfGinsError::Line { path: path.to_path_buf(), line: record_lines[i], reason });
            }
        }
        if let Some(s) = skipped.first() {
            return Err(KfGinsError::Line { path: path.to_path_buf(), line: s.line, reason: s.reason.clone() });
        }
        if records.is_empty() {
            return Err(KfGinsError::NoRecords { path: path.to_path_buf(), lines, skipped: 0 });
        }
    } else if times.windows(2).any(|w| w[1] <= w[0]) {
        // Keep the longest strictly increasing subsequence of time stamps (fewest records dropped).
        let keep = longest_increasing(&times);
        let kept_idx: Vec<usize> = (0..times.len()).filter(|&i| keep[i]).collect();
        let mut k = 0usize; // kept_idx[k] is the first kept index after i
        for i in 0..times.len() {
            while k < kept_idx.len() && kept_idx[k] < i {
                k += 1;
            }
            if keep[i] {
                continue;
            }
            let t = times[i];
            let dup = kept_idx.binary_search_by(|&j| times[j].total_cmp(&t)).ok();
            let prev = k.checked_sub(1).map(|p| kept_idx[p]);
            let next = kept_idx.get(k).copied();
            let reason = match (dup, prev, next) {
                (Some(d), _, _) => LineError::DuplicateTime { t_s: t, other_line: record_lines[kept_idx[d]] },
                (None, Some(p), _) if t < times[p] => {
                    LineError::NonMonotonicTime { t_s: t, previous_t_s: times[p], previous_line: record_lines[p] }
                }
                (None, _, Some(n)) => {
                    LineError::TimeOutOfOrder { t_s: t, next_t_s: times[n], next_line: record_lines[n] }
                }
                // Unreachable for a maximal increasing subsequence; report it as going backwards.
                (None, p, None) => LineError::NonMonotonicTime {
                    t_s: t,
                    previous_t_s: p.map_or(f64::NAN, |p| times[p]),
                    previous_line: p.map_or(0, |p| record_lines[p]),
                },
            };
            skipped.push(SkippedLine { line: record_lines[i], reason });
        }
        let mut i = 0usize;
        records.retain(|_| {
            i += 1;
            keep[i - 1]
        });
        skipped.sort_by_key(|s| s.line);
    }
    Ok(ReadReport { path: path.to_path_buf(), records, skipped, columns, lines, comment_or_blank_lines: comments })
}

/// Mask of a longest strictly increasing subsequence of `t` (patience sorting, O(n log n)).
/// Of equal time stamps the earliest that fits is kept.
fn longest_increasing(t: &[f64]) -> Vec<bool> {
    let mut tails: Vec<usize> = Vec::new();
    let mut pred = vec![usize::MAX; t.len()];
    for (i, &x) in t.iter().enumerate() {
        let p = tails.partition_point(|&j| t[j] < x);
        if p < tails.len() && t[tails[p]] == x {
            continue; // an equal, earlier record already ends a chain of this length
        }
        if p > 0 {
            pred[i] = tails[p - 1];
        }
        if p == tails.len() {
            tails.push(i);
        } else {
            tails[p] = i;
        }
    }
    let mut keep = vec![false; t.len()];
    let mut k = tails.last().copied().unwrap_or(usize::MAX);
    while k != usize::MAX {
        keep[k] = true;
        k = pred[k];
    }
    keep
}

/// Range check helper for `TextFormat::build`.
#[inline]
pub(crate) fn check_range(
    value: f64,
    column: usize,
    name: &'static str,
    lo: f64,
    hi: f64,
    allowed: &'static str,
) -> Result<f64, LineError> {
    if value >= lo && value <= hi {
        Ok(value)
    } else {
        Err(LineError::OutOfRange { column, name, value, allowed })
    }
}
