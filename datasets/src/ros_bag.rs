//! ROS bags — ROS 1 `.bag` (format 2.0) and ROS 2 MCAP — read into raw sensor messages, in one
//! API: `sensor_msgs/Imu` and `sensor_msgs/NavSatFix`, every field as the message holds it (the
//! message's own frame and units, no axis change, no conversion to a `Drive`).
//!
//! `read_ros_bag` picks the format by the file's magic bytes (`#ROSBAG V2.0\n` or MCAP's), not
//! by its extension. Both readers hand the messages of the chosen topics back sorted by header
//! stamp (stable, so equal stamps keep the order they have in the file), with the listing of
//! every topic (type normalised to `pkg/Name` for ROS 1 and ROS 2 alike, message count).
//!
//! What is skipped is never dropped silently: a message that is too short, has non-finite
//! values, an unknown encoding or a connection whose definition (ROS 1 md5sum) differs from the
//! standard one is skipped and named in the report, with the message's index in its topic and,
//! where known, the byte offset (ROS 1: the chunk that holds it). Damage to the container (a
//! truncated file, a broken record, a chunk that does not decompress, counts that do not match
//! the index) is a `RosBagError` naming the file and the byte offset.
//!
//! # ROS 1: our own reader of the bag format, not the `rosbag` crate
//! The format (wiki.ros.org/Bags/Format/2.0) is small: records of a length-prefixed header of
//! `name=value` fields and a length-prefixed body; a bag header, chunks (compression `none`,
//! `bz2` or `lz4`) of connection and message records, index records after each chunk, then the
//! index section (connections, chunk infos). The crate `rosbag` 0.6.3 (newpavlov/rosbag-rs)
//! reads it, but on damaged input it panics or worse, which a reader of field recordings must
//! not: `RosBag::new` maps the file (`unsafe` mmap: undefined behaviour if the bag is still being
//! written or is truncated meanwhile), `chunk_records()` slices `data[start_pos..index_pos]` with
//! the header's `index_pos` unchecked (a truncated bag, or an unindexed one from an interrupted
//! recording with `index_pos = 0`, panics), bz2 chunks allocate the header's claimed size up
//! front (up to 4 GiB from one corrupt field) and lz4 chunks decompress without a bound; its
//! errors carry no byte offset. Wrapping it would mean re-validating everything it parses, so
//! this module walks the records itself (about as much code as the wrapping), decompresses bz2
//! with the `bzip2` crate (its default backend is the pure-Rust libbz2-rs-sys) and lz4 (the
//! frame format of roslz4) with the `lz4` crate already used for MCAP, with the size bounded by
//! the chunk header, and checks the chunk infos' and index records' message counts.
//! `test1.bag` of the husky set uses bz2 chunks.
//!
//! The message bodies of both formats are decoded by the same field reader: ROS 1 serialisation
//! is CDR without alignment, so `FieldReader` runs with alignment off for ROS 1 and on (relative
//! to the first byte after the 4-byte encapsulation header) for CDR. The CDR header decoder
//! lives with the MCAP code (`mcap_drive::decode_ros_imu`, `decode_ros_navsatfix`), where
//! `read_ros2_mcap` turns the same decoded messages into a `Drive`.

mod ros1;

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use thiserror::Error;

pub use crate::mcap_drive::{read_ros2_mcap_raw, read_ros2_mcap_raw_bytes};

/// First bytes of a ROS 1 bag (format 2.0).
pub const ROS1_MAGIC: &[u8] = b"#ROSBAG V2.0\n";
/// Normalised type names.
pub const TYPE_IMU: &str = "sensor_msgs/Imu";
pub const TYPE_NAVSATFIX: &str = "sensor_msgs/NavSatFix";
/// md5sums of the standard ROS 1 definitions (a connection with another is skipped).
pub const MD5_IMU: &str = "6a62c6daae103f4ff57a132d6f95cec2";
pub const MD5_NAVSATFIX: &str = "2d3a8cd499b9b4a0249fb98fd05cfa48";
/// Manifest keys named in topic errors.
pub const KEY_IMU_TOPIC: &str = "imu.topic";
pub const KEY_GNSS_TOPIC: &str = "gnss.topic";
/// At most this many per-message problem lines per topic; the rest are counted in one line.
pub const MAX_PROBLEM_LINES_PER_TOPIC: usize = 1000;

/// A `sensor_msgs/Imu` as in the message: the message's own frame, no axis change.
#[derive(Clone, Debug, PartialEq)]
pub struct RosImuMsg {
    /// Header stamp, s (ROS time; usually UNIX time): `sec + nsec·1e-9`.
    pub t_s: f64,
    /// Header stamp, ns (exact).
    pub stamp_ns: i64,
    pub frame_id: String,
    pub gyro_rad_s: [f64; 3],
    pub accel_m_s2: [f64; 3],
    pub orientation_xyzw: [f64; 4],
    /// Row-major 3×3; element 0 = −1 means "no estimate" (ROS convention).
    pub orientation_cov: [f64; 9],
    pub gyro_cov: [f64; 9],
    pub accel_cov: [f64; 9],
}

/// A `sensor_msgs/NavSatFix` as in the message.
#[derive(Clone, Debug, PartialEq)]
pub struct RosFixMsg {
    /// Header stamp, s (ROS time; usually UNIX time).
    pub t_s: f64,
    /// Header stamp, ns (exact).
    pub stamp_ns: i64,
    pub frame_id: String,
    /// −1 no fix, 0 fix, 1 SBAS, 2 GBAS.
    pub status: i8,
    /// Bit set: 1 GPS, 2 GLONASS, 4 COMPASS, 8 GALILEO.
    pub service: u16,
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// Altitude above the WGS-84 ellipsoid, m (per the message definition).
    pub alt_m: f64,
    /// Position covariance, row-major, ENU, m².
    pub cov_enu: [f64; 9],
    /// 0 unknown, 1 approximated, 2 diagonal known, 3 known.
    pub cov_type: u8,
}

/// One topic of the file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RosTopicInfo {
    pub topic: String,
    /// Normalised `pkg/Name` ("sensor_msgs/Imu" for ROS 1 and ROS 2's "sensor_msgs/msg/Imu").
    pub msg_type: String,
    pub count: usize,
}

/// What a read skipped, and why.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RosReadReport {
    /// (byte offset where known, what and why).
    pub problems: Vec<(Option<u64>, String)>,
    /// Message records in the file, all topics.
    pub messages_read: u64,
    /// Messages of the chosen Imu / NavSatFix topics that were skipped.
    pub imu_skipped: usize,
    pub fixes_skipped: usize,
}

/// The raw messages of one bag.
#[derive(Clone, Debug, PartialEq)]
pub struct RosBagData {
    pub file: String,
    /// "ros1" or "mcap".
    pub format: &'static str,
    /// Every topic, sorted by name.
    pub topics: Vec<RosTopicInfo>,
    pub imu_topic: Option<String>,
    pub fix_topic: Option<String>,
    /// Sorted by header stamp (stable).
    pub imu: Vec<RosImuMsg>,
    pub fixes: Vec<RosFixMsg>,
    pub report: RosReadReport,
}

/// Which topics to read; None = the Imu (resp. NavSatFix) topic with the most messages.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RosTopics {
    pub imu: Option<String>,
    pub gnss: Option<String>,
}

#[derive(Debug, Error)]
pub enum RosBagError {
    #[error("{file}: {source}")]
    Io { file: String, source: std::io::Error },
    #[error("{file}: byte {offset}: {msg}")]
    Corrupt { file: String, offset: u64, msg: String },
    #[error("{file}: {msg}")]
    Invalid { file: String, msg: String },
    #[error("{file}: {key} = {topic:?}: {msg}; the file's topics: {listing}")]
    Topic { file: String, key: &'static str, topic: String, msg: String, listing: String },
}

impl From<crate::mcap_drive::McapDriveError> for RosBagError {
    fn from(e: crate::mcap_drive::McapDriveError) -> Self {
        use crate::mcap_drive::McapDriveError as E;
        match e {
            E::Io { file, source } => RosBagError::Io { file, source },
            E::Corrupt { file, offset, msg } => RosBagError::Corrupt { file, offset, msg },
            E::Invalid { file, msg } => RosBagError::Invalid { file, msg },
            E::Write { file, source } => RosBagError::Invalid { file, msg: source.to_string() },
        }
    }
}

fn read_file(path: &Path) -> Result<(Vec<u8>, String), RosBagError> {
    let file = path.display().to_string();
    let b = std::fs::read(path).map_err(|e| RosBagError::Io { file: file.clone(), source: e })?;
    Ok((b, file))
}

/// Read a ROS 1 bag (format 2.0).
pub fn read_ros1_bag(path: &Path, topics: &RosTopics) -> Result<RosBagData, RosBagError> {
    let (b, file) = read_file(path)?;
    read_ros1_bag_bytes(&b, &file, topics)
}

/// `read_ros1_bag` from bytes; `file` names the source in errors.
pub fn read_ros1_bag_bytes(b: &[u8], file: &str, topics: &RosTopics) -> Result<RosBagData, RosBagError> {
    let raw = ros1::collect(b, file)?;
    finish(raw, topics)
}

/// Read a ROS 1 bag or a ROS 2 MCAP bag, told apart by their magic bytes.
pub fn read_ros_bag(path: &Path, topics: &RosTopics) -> Result<RosBagData, RosBagError> {
    let (b, file) = read_file(path)?;
    read_ros_bag_bytes(&b, &file, topics)
}

/// `read_ros_bag` from bytes.
pub fn read_ros_bag_bytes(b: &[u8], file: &str, topics: &RosTopics) -> Result<RosBagData, RosBagError> {
    if b.starts_with(b"#ROSBAG V") {
        read_ros1_bag_bytes(b, file, topics)
    } else if b.starts_with(mcap::MAGIC) {
        read_ros2_mcap_raw_bytes(b, file, topics)
    } else {
        let head: String = b.iter().take(13).map(|&c| if c.is_ascii_graphic() { c as char } else { '.' }).collect();
        Err(RosBagError::Corrupt {
            file: file.into(),
            offset: 0,
            msg: format!("neither a ROS 1 bag (\"#ROSBAG V2.0\") nor an MCAP file (starts with {head:?})"),
        })
    }
}

// ---------------------------------------------------------------------------------------------
// What the container readers hand over: connections and the bytes of the messages of interest.

/// Where a message was found, for the report.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Loc {
    /// ROS 1: the chunk record's byte offset and the record's index inside the chunk.
    Ros1 { chunk_pos: u64, record: usize },
    /// MCAP: the message's sequence number and log time.
    Mcap { sequence: u32, log_time_ns: u64 },
}

impl Loc {
    fn offset(&self) -> Option<u64> {
        match self {
            Loc::Ros1 { chunk_pos, .. } => Some(*chunk_pos),
            Loc::Mcap { .. } => None,
        }
    }
    fn describe(&self) -> String {
        match self {
            Loc::Ros1 { chunk_pos, record } => format!("record {record} of the chunk at byte {chunk_pos}"),
            Loc::Mcap { sequence, log_time_ns } => format!("sequence {sequence}, log time {log_time_ns} ns"),
        }
    }
}

/// A connection (ROS 1) or channel (MCAP).
#[derive(Clone, Debug)]
pub(crate) struct RawConn {
    pub id: u32,
    pub topic: String,
    /// The type as the file names it (ROS 1 `type`, MCAP schema name).
    pub raw_type: String,
    /// "ros1" for ROS 1 bags, the MCAP channel's message encoding otherwise.
    pub encoding: String,
    pub count: usize,
    /// Why its messages cannot be decoded (e.g. md5sum mismatch).
    pub unusable: Option<String>,
}

#[derive(Clone, Debug)]
pub(crate) struct RawMsg {
    pub conn: u32,
    pub loc: Loc,
    pub data: Vec<u8>,
}

/// A file's connections and the messages whose type this module decodes, in file order.
#[derive(Debug, Default)]
pub(crate) struct RawBag {
    pub file: String,
    pub format: &'static str,
    pub conns: Vec<RawConn>,
    pub msgs: Vec<RawMsg>,
    pub messages_read: u64,
    pub problems: Vec<(Option<u64>, String)>,
}

/// `pkg/msg/Name` → `pkg/Name`.
pub(crate) fn normalise_type(t: &str) -> String {
    match t.split('/').collect::<Vec<_>>().as_slice() {
        [pkg, "msg", name] => format!("{pkg}/{name}"),
        _ => t.to_string(),
    }
}

/// Whether this module decodes messages of this (raw) type.
pub(crate) fn is_wanted_type(raw_type: &str) -> bool {
    let t = normalise_type(raw_type);
    t == TYPE_IMU || t == TYPE_NAVSATFIX
}

// ---------------------------------------------------------------------------------------------
// Message bodies: one field reader for both serialisations.

/// Reads little-endian fields; with `align`, each primitive is aligned to its size relative to
/// the start of the slice (CDR after the encapsulation header), without it packed (ROS 1).
pub(crate) struct FieldReader<'a> {
    b: &'a [u8],
    pos: usize,
    align: bool,
}

impl<'a> FieldReader<'a> {
    pub(crate) fn new(b: &'a [u8], align: bool) -> Self {
        FieldReader { b, pos: 0, align }
    }
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        if self.align && n > 1 {
            self.pos = self.pos.div_ceil(n) * n;
        }
        let end = self.pos.checked_add(n).filter(|&e| e <= self.b.len()).ok_or_else(|| {
            format!(
                "message too short: {what} needs bytes {}..{} of {}",
                self.pos,
                self.pos.saturating_add(n),
                self.b.len()
            )
        })?;
        let s = &self.b[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    pub(crate) fn u8(&mut self, what: &str) -> Result<u8, String> {
        Ok(self.take(1, what)?[0])
    }
    pub(crate) fn u16(&mut self, what: &str) -> Result<u16, String> {
        let s = self.take(2, what)?;
        Ok(u16::from_le_bytes([s[0], s[1]]))
    }
    pub(crate) fn u32(&mut self, what: &str) -> Result<u32, String> {
        let s = self.take(4, what)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    pub(crate) fn f64(&mut self, what: &str) -> Result<f64, String> {
        let s = self.take(8, what)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(s);
        Ok(f64::from_le_bytes(a))
    }
    pub(crate) fn f64s<const N: usize>(&mut self, what: &str) -> Result<[f64; N], String> {
        let mut out = [0.0; N];
        for o in out.iter_mut() {
            *o = self.f64(what)?;
        }
        Ok(out)
    }
    /// `n` raw bytes (no alignment: string contents).
    pub(crate) fn bytes(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.b.len()).ok_or_else(|| {
            format!("{what} of {n} bytes exceeds the message ({} bytes left)", self.b.len() - self.pos)
        })?;
        let s = &self.b[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    pub(crate) fn left(&self) -> usize {
        self.b.len() - self.pos
    }
}

/// A decoded `std_msgs/Header` (stamp and frame id).
pub(crate) struct RosHeader {
    pub t_s: f64,
    pub stamp_ns: i64,
    pub frame_id: String,
}

impl RosHeader {
    pub(crate) fn new(sec: i64, nsec: u32, frame: &[u8]) -> Self {
        RosHeader {
            t_s: sec as f64 + nsec as f64 * 1e-9,
            stamp_ns: sec * 1_000_000_000 + nsec as i64,
            frame_id: String::from_utf8_lossy(frame).into_owned(),
        }
    }
}

/// The body of a `sensor_msgs/Imu` after its header.
pub(crate) fn imu_body(h: RosHeader, r: &mut FieldReader) -> Result<RosImuMsg, String> {
    Ok(RosImuMsg {
        t_s: h.t_s,
        stamp_ns: h.stamp_ns,
        frame_id: h.frame_id,
        orientation_xyzw: r.f64s("orientation")?,
        orientation_cov: r.f64s("orientation_covariance")?,
        gyro_rad_s: r.f64s("angular_velocity")?,
        gyro_cov: r.f64s("angular_velocity_covariance")?,
        accel_m_s2: r.f64s("linear_acceleration")?,
        accel_cov: r.f64s("linear_acceleration_covariance")?,
    })
}

/// The body of a `sensor_msgs/NavSatFix` after its header.
pub(crate) fn fix_body(h: RosHeader, r: &mut FieldReader) -> Result<RosFixMsg, String> {
    Ok(RosFixMsg {
        t_s: h.t_s,
        stamp_ns: h.stamp_ns,
        frame_id: h.frame_id,
        status: r.u8("status.status")? as i8,
        service: r.u16("status.service")?,
        lat_deg: r.f64("latitude")?,
        lon_deg: r.f64("longitude")?,
        alt_m: r.f64("altitude")?,
        cov_enu: r.f64s("position_covariance")?,
        cov_type: r.u8("position_covariance_type")?,
    })
}

/// ROS 1 header: uint32 seq, uint32 sec, uint32 nsec, string (uint32 length + bytes).
fn ros1_header(r: &mut FieldReader) -> Result<RosHeader, String> {
    let _seq = r.u32("header.seq")?;
    let sec = r.u32("header.stamp.sec")?;
    let nsec = r.u32("header.stamp.nsec")?;
    let n = r.u32("header.frame_id length")? as usize;
    let frame = r.bytes(n, "header.frame_id")?;
    Ok(RosHeader::new(sec as i64, nsec, frame))
}

fn ros1_exact(r: &FieldReader) -> Result<(), String> {
    match r.left() {
        0 => Ok(()),
        n => Err(format!("{n} bytes after the last field (not this message type)")),
    }
}

/// A ROS 1 serialised `sensor_msgs/Imu`.
pub fn decode_ros1_imu(d: &[u8]) -> Result<RosImuMsg, String> {
    let mut r = FieldReader::new(d, false);
    let h = ros1_header(&mut r)?;
    let m = imu_body(h, &mut r)?;
    ros1_exact(&r)?;
    Ok(m)
}

/// A ROS 1 serialised `sensor_msgs/NavSatFix`.
pub fn decode_ros1_navsatfix(d: &[u8]) -> Result<RosFixMsg, String> {
    let mut r = FieldReader::new(d, false);
    let h = ros1_header(&mut r)?;
    let m = fix_body(h, &mut r)?;
    ros1_exact(&r)?;
    Ok(m)
}

/// The first non-finite field of a message, if any.
fn imu_non_finite(m: &RosImuMsg) -> Option<&'static str> {
    let groups: [(&'static str, &[f64]); 6] = [
        ("angular_velocity", &m.gyro_rad_s),
        ("linear_acceleration", &m.accel_m_s2),
        ("orientation", &m.orientation_xyzw),
        ("orientation_covariance", &m.orientation_cov),
        ("angular_velocity_covariance", &m.gyro_cov),
        ("linear_acceleration_covariance", &m.accel_cov),
    ];
    groups.iter().find(|(_, v)| v.iter().any(|x| !x.is_finite())).map(|(n, _)| *n)
}

fn fix_non_finite(m: &RosFixMsg) -> Option<&'static str> {
    if ![m.lat_deg, m.lon_deg, m.alt_m].iter().all(|x| x.is_finite()) {
        Some("position")
    } else if !m.cov_enu.iter().all(|x| x.is_finite()) {
        Some("position_covariance")
    } else {
        None
    }
}

// ---------------------------------------------------------------------------------------------
// From connections and message bytes to the raw data.

#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Imu,
    Fix,
}

impl Kind {
    fn type_name(self) -> &'static str {
        match self {
            Kind::Imu => TYPE_IMU,
            Kind::Fix => TYPE_NAVSATFIX,
        }
    }
    fn key(self) -> &'static str {
        match self {
            Kind::Imu => KEY_IMU_TOPIC,
            Kind::Fix => KEY_GNSS_TOPIC,
        }
    }
}

fn decode(kind: Kind, encoding: &str, d: &[u8]) -> Result<DecodedMsg, String> {
    match (kind, encoding) {
        (Kind::Imu, "ros1") => decode_ros1_imu(d).map(DecodedMsg::Imu),
        (Kind::Fix, "ros1") => decode_ros1_navsatfix(d).map(DecodedMsg::Fix),
        (Kind::Imu, "cdr") => crate::mcap_drive::decode_ros_imu(d).map(DecodedMsg::Imu),
        (Kind::Fix, "cdr") => crate::mcap_drive::decode_ros_navsatfix(d).map(DecodedMsg::Fix),
        (_, other) => Err(format!("message encoding {other:?} not supported (ros1 and cdr are)")),
    }
}

/// Topics sorted by name; a topic whose connections disagree on the type lists them all.
fn topic_listing(conns: &[RawConn]) -> Vec<RosTopicInfo> {
    let mut by: BTreeMap<&str, (Vec<String>, usize)> = BTreeMap::new();
    for c in conns {
        let e = by.entry(c.topic.as_str()).or_default();
        let t = normalise_type(&c.raw_type);
        if !e.0.contains(&t) {
            e.0.push(t);
        }
        e.1 += c.count;
    }
    by.into_iter()
        .map(|(t, (types, n))| RosTopicInfo { topic: t.into(), msg_type: types.join(" | "), count: n })
        .collect()
}

fn listing_text(topics: &[RosTopicInfo]) -> String {
    if topics.is_empty() {
        return "none".into();
    }
    topics.iter().map(|t| format!("{} ({}, {} messages)", t.topic, t.msg_type, t.count)).collect::<Vec<_>>().join(", ")
}

/// Choose the topic of one kind; Err for a named topic that is missing or unusable.
fn choose(
    raw: &RawBag,
    kind: Kind,
    named: Option<&str>,
    listing: &[RosTopicInfo],
) -> Result<Option<String>, RosBagError> {
    let of_kind = |c: &&RawConn| normalise_type(&c.raw_type) == kind.type_name();
    if let Some(name) = named {
        let err = |msg: String| RosBagError::Topic {
            file: raw.file.clone(),
            key: kind.key(),
            topic: name.into(),
            msg,
            listing: listing_text(listing),
        };
        let conns: Vec<&RawConn> = raw.conns.iter().filter(|c| c.topic == name).collect();
        if conns.is_empty() {
            return Err(err("no such topic".into()));
        }
        if let Some(c) = conns.iter().find(|c| !of_kind(c)) {
            return Err(err(format!("type {}, expected {}", normalise_type(&c.raw_type), kind.type_name())));
        }
        if conns.iter().all(|c| c.unusable.is_some()) {
            return Err(err(conns[0].unusable.clone().unwrap_or_default()));
        }
        return Ok(Some(name.into()));
    }
    // busiest usable topic; ties: the one that appears first in the file
    let mut counts: Vec<(String, usize, usize)> = Vec::new();
    for (i, c) in raw.conns.iter().enumerate().filter(|(_, c)| of_kind(c) && c.unusable.is_none()) {
        match counts.iter_mut().find(|x| x.0 == c.topic) {
            Some(x) => x.1 += c.count,
            None => counts.push((c.topic.clone(), c.count, i)),
        }
    }
    Ok(counts.into_iter().max_by_key(|x| (x.1, std::cmp::Reverse(x.2))).map(|x| x.0))
}

/// Decoded messages of the given connections, in file order, each with its index among them
/// and where it was found.
pub(crate) fn decode_topic(raw: &RawBag, conn_ids: &[u32]) -> Vec<(usize, Loc, Result<DecodedMsg, String>)> {
    let conns: HashMap<u32, (Option<Kind>, &str)> = raw
        .conns
        .iter()
        .filter(|c| conn_ids.contains(&c.id))
        .map(|c| {
            let t = normalise_type(&c.raw_type);
            let k = match t.as_str() {
                TYPE_IMU => Some(Kind::Imu),
                TYPE_NAVSATFIX => Some(Kind::Fix),
                _ => None,
            };
            (c.id, (k, c.encoding.as_str()))
        })
        .collect();
    raw.msgs
        .iter()
        .filter_map(|m| conns.get(&m.conn).map(|c| (m, c)))
        .enumerate()
        .map(|(k, (m, (kind, enc)))| {
            let r = match kind {
                Some(kind) => decode(*kind, enc, &m.data),
                None => Err("not a sensor_msgs/Imu or NavSatFix".into()),
            };
            (k, m.loc, r)
        })
        .collect()
}

/// A decoded message (crate-internal view for the Drive reader).
pub(crate) enum DecodedMsg {
    Imu(RosImuMsg),
    Fix(RosFixMsg),
}

/// Collects per-topic problem lines up to the cap.
struct TopicProblems<'a> {
    topic: &'a str,
    lines: usize,
    more: usize,
}

impl TopicProblems<'_> {
    fn push(&mut self, out: &mut Vec<(Option<u64>, String)>, offset: Option<u64>, msg: String) {
        if self.lines < MAX_PROBLEM_LINES_PER_TOPIC {
            out.push((offset, msg));
            self.lines += 1;
        } else {
            self.more += 1;
        }
    }
    fn close(self, out: &mut Vec<(Option<u64>, String)>) {
        if self.more > 0 {
            out.push((None, format!("{}: {} more skipped messages not listed", self.topic, self.more)));
        }
    }
}

pub(crate) fn finish(raw: RawBag, topics: &RosTopics) -> Result<RosBagData, RosBagError> {
    let listing = topic_listing(&raw.conns);
    let imu_topic = choose(&raw, Kind::Imu, topics.imu.as_deref(), &listing)?;
    let fix_topic = choose(&raw, Kind::Fix, topics.gnss.as_deref(), &listing)?;
    let mut report =
        RosReadReport { problems: raw.problems.clone(), messages_read: raw.messages_read, ..Default::default() };
    // connections of the two types that cannot be decoded
    for c in &raw.conns {
        if let Some(why) = &c.unusable {
            report.problems.push((
                None,
                format!("{} ({}): connection {} skipped ({} messages): {why}", c.topic, c.raw_type, c.id, c.count),
            ));
        }
    }
    // messages whose connection no record describes
    let known: Vec<u32> = raw.conns.iter().map(|c| c.id).collect();
    let mut orphans: BTreeMap<u32, (usize, Option<u64>)> = BTreeMap::new();
    for m in raw.msgs.iter().filter(|m| !known.contains(&m.conn)) {
        let e = orphans.entry(m.conn).or_insert((0, m.loc.offset()));
        e.0 += 1;
    }
    for (id, (n, off)) in orphans {
        report
            .problems
            .push((off, format!("{n} messages on connection {id}, which no connection record describes, skipped")));
    }
    let ids_of = |topic: &Option<String>| -> Vec<u32> {
        match topic {
            Some(t) => raw.conns.iter().filter(|c| &c.topic == t && c.unusable.is_none()).map(|c| c.id).collect(),
            None => Vec::new(),
        }
    };
    let mut imu = Vec::new();
    let mut fixes = Vec::new();
    for (topic, kind) in [(&imu_topic, Kind::Imu), (&fix_topic, Kind::Fix)] {
        let Some(name) = topic else {
            report.problems.push((None, format!("no usable {} topic", kind.type_name())));
            continue;
        };
        let mut tp = TopicProblems { topic: name, lines: 0, more: 0 };
        let mut skipped = 0usize;
        for (k, loc, r) in decode_topic(&raw, &ids_of(topic)) {
            let why = match r {
                Ok(DecodedMsg::Imu(m)) => match imu_non_finite(&m) {
                    None => {
                        imu.push(m);
                        continue;
                    }
                    Some(f) => format!("non-finite {f}"),
                },
                Ok(DecodedMsg::Fix(m)) => match fix_non_finite(&m) {
                    None => {
                        fixes.push(m);
                        continue;
                    }
                    Some(f) if m.status < 0 => format!("non-finite {f} (status {}: no fix)", m.status),
                    Some(f) => format!("non-finite {f}"),
                },
                Err(m) => m,
            };
            skipped += 1;
            tp.push(
                &mut report.problems,
                loc.offset(),
                format!("{name} message {k} ({}): {why}, skipped", loc.describe()),
            );
        }
        tp.close(&mut report.problems);
        match kind {
            Kind::Imu => report.imu_skipped = skipped,
            Kind::Fix => report.fixes_skipped = skipped,
        }
    }
    imu.sort_by_key(|m| m.stamp_ns);
    fixes.sort_by_key(|m| m.stamp_ns);
    Ok(RosBagData { file: raw.file, format: raw.format, topics: listing, imu_topic, fix_topic, imu, fixes, report })
}
