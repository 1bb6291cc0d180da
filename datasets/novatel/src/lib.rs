//! egi-novatel: NovAtel receiver logs (OEM6/OEM7, SPAN) as they are really written.
//!
//! One pass over a byte stream frames every encoding a receiver writes, in any mix:
//! long binary (`AA 44 12`, 28-byte header), short binary (`AA 44 13`, 12-byte header),
//! ASCII (`#NAMEA,header;fields*crc`), short ASCII (`%NAMEA,week,seconds;fields*crc`), NMEA
//! (`$GPGGA,…*hh`), and the receiver's prompts and responses (`[COM1]`, `<OK`) in between.
//! Binary and ASCII CRCs (NovAtel's CRC-32) and NMEA checksums are checked; a bad or
//! truncated frame is rejected and the framer resynchronises one byte later, so a good
//! message after a bad one is never lost. Duplicates (same name, same GPS week/ms, same
//! payload) are kept once and reported.
//!
//! ```no_run
//! let log = egi_novatel::read_file(std::path::Path::new("drive.gps")).unwrap();
//! println!("{}", log.summary_json());
//! for m in &log.messages {
//!     if let egi_novatel::Body::BestPos(p) = &m.body {
//!         println!("{} {} {} {}", m.name, p.pos_type, p.lat_deg, p.lon_deg);
//!     }
//! }
//! let fixes = log.gnss_fixes(egi_novatel::GnssSource::Auto);
//! println!("{} fixes, skipped: {:?}", fixes.items.len(), fixes.skip_counts());
//! ```
//!
//! Decoded messages: BESTPOS, BESTGNSSPOS, BESTVEL, BESTGNSSVEL, INSPVA, INSPVAS, INSPVAX,
//! INSCOV, INSCOVS, INSSTDEV, CORRIMUDATA, CORRIMUDATAS, CORRIMUS, IMURATECORRIMUS, RAWIMU,
//! RAWIMUS, RAWIMUX, RAWIMUSX, TIME, INSCONFIG. Any other message is framed, CRC-checked and
//! counted by name (body [`Body::NotDecoded`]); that is not an error.
//!
//! Time: NovAtel stamps GPS week + milliseconds of week. Continuous GPS seconds
//! (`week·604800 + ms/1000`, see [`GpsTime::seconds`]) are used everywhere times are compared
//! or converted, so a week rollover inside a log is seamless.

pub mod convert;
pub mod crc;
mod decode;
pub mod enums;
pub mod fields;
pub mod messages;

pub use convert::{
    frd_from_rfu, restore_gravity_and_earth_rate, Converted, CorrImuSource, GnssSource, ImuScale, NavSource,
    RawImuConfig, SkippedRecord,
};
pub use enums::{
    AlignmentMode, ClockStatus, Datum, ImuType, InsStatus, PositionType, SolutionStatus, TimeStatus, UtcStatus,
};
pub use messages::{
    BestPos, BestVel, Body, CorrImuData, CorrImus, InsConfig, InsCov, InsOffsetEntry, InsStdev, Inspva, Inspvax,
    NmeaSentence, RawImu, RawImuX, TimeLog,
};

use serde::Serialize;
use serde_json::json;
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Errors of this crate. Decoding itself never fails (bad bytes are skipped and reported in
/// [`NovatelLog::skipped`]); reading a file or converting a log can.
#[derive(Debug, thiserror::Error)]
pub enum NovatelError {
    #[error("{path}: cannot read: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{context}: no IMU scale factors: {why}")]
    NoImuScale { context: String, why: String },
}

/// How a message was framed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum Encoding {
    /// `AA 44 12`, 28-byte header.
    Binary,
    /// `AA 44 13`, 12-byte header.
    ShortBinary,
    /// `#NAMEA,…;…*crc`.
    Ascii,
    /// `%NAMEA,week,seconds;…*crc`.
    ShortAscii,
    /// `$…*hh`.
    Nmea,
}

impl Encoding {
    /// The name NovAtel's tools use (BINARY, SHORT_BINARY, ASCII, SHORT_ASCII, NMEA).
    pub fn name(self) -> &'static str {
        match self {
            Encoding::Binary => "BINARY",
            Encoding::ShortBinary => "SHORT_BINARY",
            Encoding::Ascii => "ASCII",
            Encoding::ShortAscii => "SHORT_ASCII",
            Encoding::Nmea => "NMEA",
        }
    }
}

/// A GPS time as NovAtel stamps it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub struct GpsTime {
    pub week: u16,
    /// Milliseconds of the GPS week.
    pub ms: u32,
}

impl GpsTime {
    pub const SECONDS_PER_WEEK: f64 = 604_800.0;
    /// Continuous GPS seconds since the GPS epoch: `week·604800 + ms/1000`.
    pub fn seconds(self) -> f64 {
        self.week as f64 * Self::SECONDS_PER_WEEK + self.ms as f64 / 1000.0
    }
}

/// Continuous GPS seconds from a week and seconds of week (the time fields inside INSPVA,
/// CORRIMUDATA, RAWIMU…).
pub fn gps_seconds(week: u32, seconds_of_week: f64) -> f64 {
    week as f64 * GpsTime::SECONDS_PER_WEEK + seconds_of_week
}

/// A message header. Long binary and ASCII fill every field; short binary and short ASCII
/// only `message_id`, `week` and `ms` (the rest are zero, time status UNKNOWN).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Header {
    pub message_id: u16,
    /// Binary message type byte (format and response bits).
    pub message_type: u8,
    /// Binary port address; ASCII logs name the port instead (`port_name`).
    pub port_address: u8,
    pub port_name: Option<String>,
    pub sequence: u16,
    /// Receiver idle time in units of 0.5 % (binary as written; ASCII percent × 2).
    pub idle_time_raw: u8,
    pub time_status: TimeStatus,
    pub week: u16,
    pub ms: u32,
    pub receiver_status: u32,
    /// "Reserved" in the manual: the message definition CRC.
    pub msg_def_crc: u16,
    pub sw_version: u16,
}

impl Default for TimeStatus {
    fn default() -> Self {
        TimeStatus::UNKNOWN
    }
}

/// One framed, CRC-checked message.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Message {
    /// Byte offset of the first sync byte in the input.
    pub offset: usize,
    /// Framed length in bytes (header, body, CRC; for ASCII and NMEA the trailing CR LF too).
    pub len: usize,
    pub encoding: Encoding,
    /// NovAtel message name without the encoding suffix (`BESTPOS`, `INSPVAS`); NMEA sentence
    /// name (`GPGGA`); `ID<n>` for a binary ID this crate does not know.
    pub name: Cow<'static, str>,
    pub header: Header,
    pub body: Body,
}

impl Message {
    /// The header's GPS time, or `None` where there is none (NMEA, week 0).
    pub fn gps_time(&self) -> Option<GpsTime> {
        if self.encoding == Encoding::Nmea || self.header.week == 0 {
            None
        } else {
            Some(GpsTime { week: self.header.week, ms: self.header.ms })
        }
    }
}

/// What kind of bytes were skipped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SkipKind {
    /// Receiver prompts (`[COM1]`), command responses (`<OK`), line ends: not messages, not
    /// errors. Counted in `non_message_bytes`.
    NonMessage,
    /// A complete frame whose CRC (or NMEA checksum) did not match.
    CrcFailure,
    /// A frame cut off by the end of the data.
    Truncated,
    /// A sync pattern followed by something that is not a frame.
    Malformed,
    /// Bytes outside any message.
    Garbage,
    /// A frame with a good CRC whose body could not be decoded.
    Undecodable,
    /// A repeat of a message already kept.
    Duplicate,
}

/// One skipped run of bytes: where, how long, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Skip {
    pub offset: usize,
    pub len: usize,
    pub kind: SkipKind,
    pub reason: String,
}

/// A decoded NovAtel log.
///
/// Byte accounting: every input byte is in exactly one of: a kept message (`messages[i].len`),
/// a duplicate, `non_message_bytes`, or `rejected_bytes` (CRC failures, truncated, malformed
/// and garbage runs, undecodable frames).
#[derive(Clone, Debug, Default, Serialize)]
pub struct NovatelLog {
    /// The file it came from (set by [`read_file`]), for error messages.
    pub source: Option<PathBuf>,
    pub total_bytes: usize,
    /// Kept messages in stream order (duplicates removed).
    pub messages: Vec<Message>,
    /// Kept messages per name, whatever their encoding.
    pub counts: BTreeMap<String, usize>,
    pub rejected_bytes: usize,
    /// Prompts, responses and line ends between messages.
    pub non_message_bytes: usize,
    /// Frames with a bad CRC or NMEA checksum.
    pub crc_failures: usize,
    /// Frames cut off by the end of the data.
    pub truncated: usize,
    /// Frames with a good CRC and a body that could not be decoded.
    pub undecodable: usize,
    pub duplicates: usize,
    pub duplicate_counts: BTreeMap<String, usize>,
    /// Receiver command responses by their first word (`OK`, `ERROR:…`).
    pub responses: BTreeMap<String, usize>,
    pub first_gps_time: Option<GpsTime>,
    pub last_gps_time: Option<GpsTime>,
    pub skipped: Vec<Skip>,
}

/// Decode a byte stream. Never fails and never panics: what cannot be decoded is skipped and
/// listed in [`NovatelLog::skipped`] with its byte offset and reason.
pub fn decode_bytes(bytes: &[u8]) -> NovatelLog {
    decode::decode(bytes)
}

/// Read and decode a file.
pub fn read_file(path: &Path) -> Result<NovatelLog, NovatelError> {
    let bytes = std::fs::read(path).map_err(|source| NovatelError::Io { path: path.to_path_buf(), source })?;
    let mut log = decode_bytes(&bytes);
    log.source = Some(path.to_path_buf());
    Ok(log)
}

fn time_json(t: Option<GpsTime>) -> serde_json::Value {
    match t {
        Some(t) => json!({"week": t.week, "ms": t.ms, "gps_seconds": t.seconds()}),
        None => serde_json::Value::Null,
    }
}

impl NovatelLog {
    /// `{"format": "novatel", "messages": {"BESTPOS": 2288, …}, "rejected_bytes": N,
    /// "crc_failures": N, "duplicates": N, "first_gps_time": {"week", "ms", "gps_seconds"} or
    /// null, "last_gps_time": …}` plus `non_message_bytes`, `truncated`, `undecodable`,
    /// `responses`, `total_bytes`, `skipped_items`.
    pub fn summary_json(&self) -> serde_json::Value {
        json!({
            "format": "novatel",
            "messages": self.counts,
            "rejected_bytes": self.rejected_bytes,
            "crc_failures": self.crc_failures,
            "duplicates": self.duplicates,
            "first_gps_time": time_json(self.first_gps_time),
            "last_gps_time": time_json(self.last_gps_time),
            "non_message_bytes": self.non_message_bytes,
            "truncated": self.truncated,
            "undecodable": self.undecodable,
            "responses": self.responses,
            "total_bytes": self.total_bytes,
            "skipped_items": self.skipped.len(),
        })
    }

    /// Kept messages named `name`.
    pub fn by_name<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a Message> + 'a {
        self.messages.iter().filter(move |m| m.name == name)
    }

    /// The count of `name`, 0 if absent.
    pub fn count(&self, name: &str) -> usize {
        self.counts.get(name).copied().unwrap_or(0)
    }

    /// A skip as a one-line error text naming the file (when known) and byte offset.
    pub fn describe_skip(&self, s: &Skip) -> String {
        let file = self.source.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "<bytes>".into());
        format!("{file}: byte {} (+{}): {:?}: {}", s.offset, s.len, s.kind, s.reason)
    }
}
