//! RTKLIB time-tag files (`*.tag`, written by RTKLIB's stream server with the "time-tag"
//! option): they map a logger's byte stream and millisecond ticks to GPST.
//!
//! Layout, little-endian:
//! - 60 bytes: text header, NUL-padded, starting "TIMETAG RTKLIB" (e.g. "TIMETAG RTKLIB demo5");
//! - uint32 tick_f: the logger's tick (ms) when the file was opened;
//! - uint32 time: whole seconds of the start, GPST counted like POSIX time (from 1970, no leap
//!   seconds);
//! - float64 sec: the fraction of a second of the start;
//! - then 8-byte records: uint32 tick (ms since the start), uint32 byte position in the stream.

use std::path::Path;

use super::{gpstime, read_all, ReadReport, RecordedError};

/// Bytes before the first record.
pub const HEADER_LEN: usize = 76;
/// Bytes of the text header.
pub const TEXT_LEN: usize = 60;
/// Bytes of one record.
pub const RECORD_LEN: usize = 8;
/// What the text header must start with.
pub const MAGIC: &str = "TIMETAG RTKLIB";

/// A decoded time-tag file.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct TimeTag {
    /// The text header without its NUL padding, e.g. "TIMETAG RTKLIB EX".
    pub header: String,
    pub tick_f: u32,
    /// GPS seconds of the start (time + sec).
    pub start_gps_s: f64,
    /// Record ticks, ms since the start (records whose tick went backwards are dropped).
    pub ticks_ms: Vec<u32>,
    /// Byte positions in the logged stream, one per tick.
    pub byte_positions: Vec<u32>,
}

impl TimeTag {
    /// GPS seconds of the last record: start + last tick / 1000 (the start if no records).
    pub fn end_gps_s(&self) -> f64 {
        self.start_gps_s + self.ticks_ms.last().map_or(0.0, |&t| t as f64 * 1e-3)
    }

    /// The rtklibexplorer conversion of a logger clock to GPS seconds: the clock's first and
    /// last stamps (s) are stretched linearly onto [start, end]:
    /// t_gps = start + (t − t_first)·(end − start)/(t_last − t_first).
    /// With t_last = t_first the clock is taken to run at 1 s/s from the start.
    pub fn map_linear(&self, t_first_clock_s: f64, t_last_clock_s: f64) -> impl Fn(f64) -> f64 {
        let start = self.start_gps_s;
        let span = t_last_clock_s - t_first_clock_s;
        let scale = if span.is_finite() && span != 0.0 { (self.end_gps_s() - start) / span } else { 1.0 };
        move |t| start + (t - t_first_clock_s) * scale
    }
}

fn u32_at(b: &[u8], off: usize) -> Option<u32> {
    let s: [u8; 4] = b.get(off..off + 4)?.try_into().ok()?;
    Some(u32::from_le_bytes(s))
}

/// Reads a time-tag file.
pub fn read_time_tag(path: &Path) -> Result<(TimeTag, ReadReport), RecordedError> {
    let (bytes, name) = read_all(path)?;
    read_time_tag_bytes(&bytes, &name)
}

/// Decodes a time-tag file from memory; `file` names it in reports and errors.
pub fn read_time_tag_bytes(bytes: &[u8], file: &str) -> Result<(TimeTag, ReadReport), RecordedError> {
    if bytes.len() < HEADER_LEN {
        return Err(RecordedError::corrupt(
            file,
            bytes.len() as u64,
            format!("file is {} bytes, shorter than the {HEADER_LEN}-byte time-tag header", bytes.len()),
        ));
    }
    let text = &bytes[..TEXT_LEN];
    if !text.starts_with(MAGIC.as_bytes()) {
        let shown: String =
            text.iter().take(16).map(|&b| if b.is_ascii_graphic() || b == b' ' { b as char } else { '.' }).collect();
        return Err(RecordedError::corrupt(
            file,
            0,
            format!("not an RTKLIB time-tag file: header starts \"{shown}\", expected \"{MAGIC}\""),
        ));
    }
    let end = text.iter().position(|&b| b == 0).unwrap_or(TEXT_LEN);
    let header = String::from_utf8_lossy(&text[..end]).trim_end().to_string();
    let (Some(tick_f), Some(time)) = (u32_at(bytes, 60), u32_at(bytes, 64)) else {
        return Err(RecordedError::corrupt(file, 60, "header cut"));
    };
    let sec = match bytes.get(68..76).and_then(|s| <[u8; 8]>::try_from(s).ok()) {
        Some(s) => f64::from_le_bytes(s),
        None => return Err(RecordedError::corrupt(file, 68, "header cut")),
    };
    if !(sec.is_finite() && (0.0..1.0).contains(&sec)) {
        return Err(RecordedError::corrupt(file, 68, format!("start fraction of a second is {sec}, not in [0, 1)")));
    }
    let start_gps_s = gpstime::gps_from_gpst_posix(time as f64 + sec);

    let mut report = ReadReport::new(file);
    let body = &bytes[HEADER_LEN..];
    let n = body.len() / RECORD_LEN;
    let mut ticks_ms = Vec::with_capacity(n);
    let mut byte_positions = Vec::with_capacity(n);
    for (i, rec) in body.chunks_exact(RECORD_LEN).enumerate() {
        let off = (HEADER_LEN + i * RECORD_LEN) as u64;
        let (Some(tick), Some(pos)) = (u32_at(rec, 0), u32_at(rec, 4)) else { continue };
        if ticks_ms.last().is_some_and(|&last| tick < last) {
            report.skip_byte(off, "tick went backwards");
            continue;
        }
        ticks_ms.push(tick);
        byte_positions.push(pos);
    }
    let rest = body.len() % RECORD_LEN;
    if rest != 0 {
        let off = (HEADER_LEN + n * RECORD_LEN) as u64;
        report.skip_byte(off, format!("trailing partial record ({rest} of {RECORD_LEN} bytes)"));
    }
    report.records = ticks_ms.len();
    Ok((TimeTag { header, tick_f, start_gps_s, ticks_ms, byte_positions }, report))
}
