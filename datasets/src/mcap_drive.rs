//! Drives as MCAP files (schema: docs/drive-format.md).
//!
//! Channels (message encoding `cdr`, schema encoding `ros2msg`, so Foxglove decodes them):
//! `/imu` and `/reference_imu` (`egi_msgs/msg/ImuIncrement`), `/gnss` (`egi_msgs/msg/GnssPvt`),
//! `/truth` (`egi_msgs/msg/NavState`). Every value is an f64 written bit for bit, so a drive
//! round-trips exactly. The drive's metadata (`DriveMeta`, JSON) is an MCAP metadata record
//! named `egi_drive`.
//!
//! The reader walks the records itself, so every error names the file and the byte offset of
//! the record where it found the damage; it checks the chunk CRCs, the data-section CRC, the
//! message counts of the summary and the message sequence numbers, and never panics.

use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::io::BufWriter;
use std::path::Path;

use thiserror::Error;

use egi_kernels::{GnssFix, ImuSample, NavState, SolutionType};

use crate::drive::{Drive, DriveMeta, ReferenceImu};

/// Target uncompressed chunk size: damage to one chunk loses about 4 s of a 200 Hz drive.
pub const CHUNK_BYTES: u64 = 256 * 1024;

/// Version tag of the layout, in the metadata record.
pub const FORMAT: &str = "egi-drive/1";
pub const METADATA_NAME: &str = "egi_drive";

/// True when the MCAP file holds an `egi_drive` metadata record (one of our drives); false for
/// other MCAP files (a ROS 2 bag, say). A damaged file is an error with its byte offset.
pub fn has_egi_metadata(path: impl AsRef<Path>) -> Result<bool, McapDriveError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let b = std::fs::read(path).map_err(|e| McapDriveError::Io { file: file.clone(), source: e })?;
    let magic = mcap::MAGIC;
    if b.len() < magic.len() || &b[..magic.len()] != magic {
        return Err(McapDriveError::Corrupt { file, offset: 0, msg: "not an MCAP file (bad magic)".into() });
    }
    let mut pr = Problems { file: &file, lenient: true, report: McapReadReport::default() };
    let mut found = false;
    walk(&b, &mut pr, &mut |r| {
        if let mcap::records::Record::Metadata(m) = r {
            found |= m.name == METADATA_NAME;
        }
        Ok(())
    })?;
    Ok(found)
}

pub const TOPIC_IMU: &str = "/imu";
pub const TOPIC_REFERENCE_IMU: &str = "/reference_imu";
pub const TOPIC_GNSS: &str = "/gnss";
pub const TOPIC_TRUTH: &str = "/truth";

pub const SCHEMA_IMU: &str = "egi_msgs/msg/ImuIncrement";
pub const SCHEMA_GNSS: &str = "egi_msgs/msg/GnssPvt";
pub const SCHEMA_NAV: &str = "egi_msgs/msg/NavState";

const DEF_IMU: &str = "# IMU increment over the interval ending at t_s (body frame, forward-right-down)\n\
float64 t_s          # stamped time, GPS s\n\
float64 true_t_s     # true time, GPS s (NaN when unknown)\n\
float64[3] dtheta_rad\n\
float64[3] dvel_m_s\n";
const DEF_GNSS: &str = "# GNSS PVT of the antenna (WGS-84)\n\
float64 t_s\n\
float64 lat_rad\n\
float64 lon_rad\n\
float64 h_m\n\
float64[3] std_ned_m   # receiver-reported sigma, north east down\n\
uint8 solution         # 0 rtk-fixed, 1 rtk-float, 2 dgnss, 3 single\n";
const DEF_NAV: &str = "# Navigation state of the IMU (truth)\n\
float64 t_s\n\
float64 lat_rad\n\
float64 lon_rad\n\
float64 h_m\n\
float64[3] vel_ned_m_s\n\
float64[3] rpy_rad     # roll pitch yaw, ZYX of ned_from_body\n";

pub const TOPIC_GNSS_FIX: &str = "/gnss/fix";
pub const TOPIC_TRUTH_FIX: &str = "/truth/fix";
pub const SCHEMA_NAVSATFIX: &str = "sensor_msgs/msg/NavSatFix";
/// Rate of the `/truth/fix` viewer copy, Hz.
pub const TRUTH_FIX_RATE_HZ: f64 = 10.0;

/// ROS 2 `sensor_msgs/msg/NavSatFix` with its dependencies, in the ros2msg schema layout.
const DEF_NAVSATFIX: &str = "std_msgs/Header header\n\
sensor_msgs/NavSatStatus status\n\
float64 latitude\n\
float64 longitude\n\
float64 altitude\n\
float64[9] position_covariance\n\
uint8 COVARIANCE_TYPE_UNKNOWN=0\n\
uint8 COVARIANCE_TYPE_APPROXIMATED=1\n\
uint8 COVARIANCE_TYPE_DIAGONAL_KNOWN=2\n\
uint8 COVARIANCE_TYPE_KNOWN=3\n\
uint8 position_covariance_type\n\
================================================================================\n\
MSG: std_msgs/Header\n\
builtin_interfaces/Time stamp\n\
string frame_id\n\
================================================================================\n\
MSG: builtin_interfaces/Time\n\
int32 sec\n\
uint32 nanosec\n\
================================================================================\n\
MSG: sensor_msgs/NavSatStatus\n\
int8 STATUS_NO_FIX=-1\n\
int8 STATUS_FIX=0\n\
int8 STATUS_SBAS_FIX=1\n\
int8 STATUS_GBAS_FIX=2\n\
int8 status\n\
uint16 SERVICE_GPS=1\n\
uint16 SERVICE_GLONASS=2\n\
uint16 SERVICE_COMPASS=4\n\
uint16 SERVICE_GALILEO=8\n\
uint16 service\n";

/// A NavSatFix message (viewer copy: degrees, ENU covariance), CDR little-endian.
fn enc_navsatfix(
    t_s: f64,
    frame: &str,
    lat_rad: f64,
    lon_rad: f64,
    h_m: f64,
    std_ned_m: [f64; 3],
    status: i8,
) -> Vec<u8> {
    let mut b = Vec::with_capacity(160);
    b.extend_from_slice(&CDR_LE);
    let align = |b: &mut Vec<u8>, n: usize| {
        while !(b.len() - 4).is_multiple_of(n) {
            b.push(0);
        }
    };
    let sec = t_s.floor();
    let nsec = ((t_s - sec) * 1e9).round().min(999_999_999.0);
    b.extend_from_slice(&(sec as i32).to_le_bytes());
    b.extend_from_slice(&(nsec as u32).to_le_bytes());
    b.extend_from_slice(&((frame.len() + 1) as u32).to_le_bytes());
    b.extend_from_slice(frame.as_bytes());
    b.push(0);
    b.push(status as u8);
    align(&mut b, 2);
    b.extend_from_slice(&1u16.to_le_bytes());
    align(&mut b, 8);
    put_f64s(&mut b, &[lat_rad.to_degrees(), lon_rad.to_degrees(), h_m]);
    let [n, e, d] = std_ned_m;
    put_f64s(&mut b, &[e * e, 0.0, 0.0, 0.0, n * n, 0.0, 0.0, 0.0, d * d]);
    b.push(if std_ned_m == [0.0; 3] { 0 } else { 2 });
    b
}

/// CDR little-endian encapsulation header.
const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
const IMU_LEN: usize = 4 + 8 * 8;
const GNSS_LEN: usize = 4 + 7 * 8 + 1;
const NAV_LEN: usize = 4 + 10 * 8;

#[derive(Debug, Error)]
pub enum McapDriveError {
    #[error("{file}: {source}")]
    Io { file: String, source: std::io::Error },
    #[error("{file}: writing MCAP: {source}")]
    Write { file: String, source: mcap::McapError },
    #[error("{file}: byte {offset}: {msg}")]
    Corrupt { file: String, offset: u64, msg: String },
    #[error("{file}: {msg}")]
    Invalid { file: String, msg: String },
}

fn put_f64s(buf: &mut Vec<u8>, xs: &[f64]) {
    for x in xs {
        buf.extend_from_slice(&x.to_le_bytes());
    }
}

fn enc_imu(s: &ImuSample, true_t: f64) -> Vec<u8> {
    let mut b = Vec::with_capacity(IMU_LEN);
    b.extend_from_slice(&CDR_LE);
    put_f64s(&mut b, &[s.t_s, true_t]);
    put_f64s(&mut b, &s.dtheta_rad);
    put_f64s(&mut b, &s.dvel_m_s);
    b
}

fn enc_gnss(f: &GnssFix) -> Vec<u8> {
    let mut b = Vec::with_capacity(GNSS_LEN);
    b.extend_from_slice(&CDR_LE);
    put_f64s(&mut b, &[f.t_s, f.lat_rad, f.lon_rad, f.h_m]);
    put_f64s(&mut b, &f.std_ned_m);
    b.push(f.solution.index() as u8);
    b
}

fn enc_nav(s: &NavState) -> Vec<u8> {
    let mut b = Vec::with_capacity(NAV_LEN);
    b.extend_from_slice(&CDR_LE);
    put_f64s(&mut b, &[s.t_s, s.lat_rad, s.lon_rad, s.h_m]);
    put_f64s(&mut b, &s.vel_ned_m_s);
    put_f64s(&mut b, &s.rpy_rad);
    b
}

fn f64s<const N: usize>(b: &[u8], at: usize) -> [f64; N] {
    let mut out = [0.0; N];
    for (i, o) in out.iter_mut().enumerate() {
        let s = at + 8 * i;
        *o = f64::from_le_bytes(b[s..s + 8].try_into().expect("8 bytes"));
    }
    out
}

fn log_time_ns(t_s: f64) -> u64 {
    if t_s.is_finite() && t_s > 0.0 {
        (t_s * 1e9).min(u64::MAX as f64) as u64
    } else {
        0
    }
}

/// Metadata record contents of a drive.
fn metadata_map(drive: &Drive) -> Result<BTreeMap<String, String>, serde_json::Error> {
    let mut m = BTreeMap::new();
    m.insert("format".into(), FORMAT.into());
    m.insert("meta_json".into(), serde_json::to_string(&drive.meta)?);
    m.insert("imu_true_t_present".into(), drive.imu_true_t_s.is_some().to_string());
    if let Some(r) = &drive.reference_imu {
        m.insert("reference_imu_preset".into(), r.preset.clone());
        m.insert("reference_imu_rate_hz".into(), serde_json::to_string(&r.rate_hz)?);
    }
    Ok(m)
}

/// Write a drive as one MCAP file (zstd-compressed chunks).
pub fn write_drive_mcap(drive: &Drive, path: impl AsRef<Path>) -> Result<(), McapDriveError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let invalid = |msg: String| McapDriveError::Invalid { file: file.clone(), msg };
    if let Some(t) = &drive.imu_true_t_s {
        if t.len() != drive.imu.len() {
            return Err(invalid(format!("imu_true_t_s has {} entries for {} IMU samples", t.len(), drive.imu.len())));
        }
    }
    if drive.imu.len() > u32::MAX as usize || drive.truth.len() > u32::MAX as usize {
        return Err(invalid("more than 2^32 messages on one channel".into()));
    }
    let f = std::fs::File::create(path).map_err(|e| McapDriveError::Io { file: file.clone(), source: e })?;
    let werr = |e: mcap::McapError| McapDriveError::Write { file: file.clone(), source: e };
    let opts = mcap::WriteOptions::new()
        .profile("egi-drive")
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(Some(CHUNK_BYTES));
    let mut w = opts.create(BufWriter::new(f)).map_err(werr)?;
    let s_imu = w.add_schema(SCHEMA_IMU, "ros2msg", DEF_IMU.as_bytes()).map_err(werr)?;
    let s_gnss = w.add_schema(SCHEMA_GNSS, "ros2msg", DEF_GNSS.as_bytes()).map_err(werr)?;
    let s_nav = w.add_schema(SCHEMA_NAV, "ros2msg", DEF_NAV.as_bytes()).map_err(werr)?;
    let none = BTreeMap::new();
    let c_imu = w.add_channel(s_imu, TOPIC_IMU, "cdr", &none).map_err(werr)?;
    let c_gnss = w.add_channel(s_gnss, TOPIC_GNSS, "cdr", &none).map_err(werr)?;
    let c_truth = w.add_channel(s_nav, TOPIC_TRUTH, "cdr", &none).map_err(werr)?;
    let s_fix = w.add_schema(SCHEMA_NAVSATFIX, "ros2msg", DEF_NAVSATFIX.as_bytes()).map_err(werr)?;
    let c_gnss_fix = w.add_channel(s_fix, TOPIC_GNSS_FIX, "cdr", &none).map_err(werr)?;
    let c_truth_fix = w.add_channel(s_fix, TOPIC_TRUTH_FIX, "cdr", &none).map_err(werr)?;
    let c_ref = match &drive.reference_imu {
        Some(_) => Some(w.add_channel(s_imu, TOPIC_REFERENCE_IMU, "cdr", &none).map_err(werr)?),
        None => None,
    };
    // metadata first, so that a truncated file still describes its drive
    let md = metadata_map(drive).map_err(|e| invalid(format!("metadata to JSON: {e}")))?;
    w.write_metadata(&mcap::records::Metadata { name: METADATA_NAME.into(), metadata: md }).map_err(werr)?;
    // messages interleaved by time (stable: ties keep channel order), so a damaged or truncated
    // file loses a time span of every channel rather than one channel
    #[derive(Clone, Copy)]
    enum Src {
        Imu,
        Gnss,
        Truth,
        GnssFix,
        TruthFix,
        Reference,
    }
    let mut order: Vec<(f64, Src, usize)> = Vec::new();
    order.extend(drive.imu.iter().enumerate().map(|(i, s)| (s.t_s, Src::Imu, i)));
    order.extend(drive.gnss.iter().enumerate().map(|(i, f)| (f.t_s, Src::Gnss, i)));
    order.extend(drive.gnss.iter().enumerate().map(|(i, f)| (f.t_s, Src::GnssFix, i)));
    order.extend(drive.truth.iter().enumerate().map(|(i, s)| (s.t_s, Src::Truth, i)));
    let mut truth_fix = Vec::new();
    let mut next_t = f64::NEG_INFINITY;
    for (i, s) in drive.truth.iter().enumerate() {
        if s.t_s >= next_t {
            order.push((s.t_s, Src::TruthFix, truth_fix.len()));
            truth_fix.push(i);
            next_t = s.t_s + 1.0 / TRUTH_FIX_RATE_HZ - 1e-9;
        }
    }
    if let Some(r) = &drive.reference_imu {
        order.extend(r.samples.iter().enumerate().map(|(i, s)| (s.t_s, Src::Reference, i)));
    }
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    for (t, src, i) in order {
        let (ch, data) = match src {
            Src::Imu => {
                let tt = drive.imu_true_t_s.as_ref().map(|v| v[i]).unwrap_or(f64::NAN);
                (c_imu, enc_imu(&drive.imu[i], tt))
            }
            Src::Gnss => (c_gnss, enc_gnss(&drive.gnss[i])),
            Src::GnssFix => {
                let f = &drive.gnss[i];
                let status = match f.solution {
                    SolutionType::RtkFixed | SolutionType::RtkFloat => 2,
                    SolutionType::Dgnss => 1,
                    SolutionType::Single => 0,
                };
                (c_gnss_fix, enc_navsatfix(f.t_s, "gnss_antenna", f.lat_rad, f.lon_rad, f.h_m, f.std_ned_m, status))
            }
            Src::Truth => (c_truth, enc_nav(&drive.truth[i])),
            Src::TruthFix => {
                let s = &drive.truth[truth_fix[i]];
                (c_truth_fix, enc_navsatfix(s.t_s, "imu", s.lat_rad, s.lon_rad, s.h_m, [0.0; 3], 2))
            }
            Src::Reference => {
                let s = &drive.reference_imu.as_ref().expect("reference present").samples[i];
                (c_ref.expect("reference channel"), enc_imu(s, s.t_s))
            }
        };
        let h = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: i as u32,
            log_time: log_time_ns(t),
            publish_time: log_time_ns(t),
        };
        w.write_to_known_channel(&h, &data).map_err(werr)?;
    }
    w.finish().map_err(werr)?;
    Ok(())
}

/// Read a drive written by `write_drive_mcap`. Any damage is an error naming the file and the
/// byte offset.
pub fn read_drive_mcap(path: impl AsRef<Path>) -> Result<Drive, McapDriveError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| McapDriveError::Io { file: file.clone(), source: e })?;
    read_drive_mcap_bytes(&bytes, &file)
}

/// One problem a lenient read skipped over.
#[derive(Clone, Debug, PartialEq)]
pub struct ReadProblem {
    /// Byte offset of the record where it was found (None: found when assembling the drive).
    pub offset: Option<u64>,
    pub msg: String,
}

/// What a lenient read kept and skipped.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct McapReadReport {
    pub problems: Vec<ReadProblem>,
    pub messages_read: u64,
    pub chunks_skipped: usize,
    /// Messages missing from the drive's channels (gaps in the sequence numbers).
    pub messages_missing: u64,
}

/// Read what can be read from a damaged drive: skips damaged chunks and messages, stops at a
/// broken record frame, and reports each problem with its byte offset. Errors only where no
/// drive can be built (not MCAP, no metadata record, I/O).
pub fn read_drive_mcap_lenient(path: impl AsRef<Path>) -> Result<(Drive, McapReadReport), McapDriveError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| McapDriveError::Io { file: file.clone(), source: e })?;
    read_impl(&bytes, &file, true)
}

/// Lenient read from bytes; `file` names the source in errors and problems.
pub fn read_drive_mcap_bytes_lenient(b: &[u8], file: &str) -> Result<(Drive, McapReadReport), McapDriveError> {
    read_impl(b, file, true)
}

struct Problems<'a> {
    file: &'a str,
    lenient: bool,
    report: McapReadReport,
}

impl Problems<'_> {
    /// Strict: the error. Lenient: note it and go on.
    fn at(&mut self, offset: usize, msg: String) -> Result<(), McapDriveError> {
        if self.lenient {
            self.report.problems.push(ReadProblem { offset: Some(offset as u64), msg });
            Ok(())
        } else {
            Err(McapDriveError::Corrupt { file: self.file.to_string(), offset: offset as u64, msg })
        }
    }
    fn assembling(&mut self, msg: String) -> Result<(), McapDriveError> {
        if self.lenient {
            self.report.problems.push(ReadProblem { offset: None, msg });
            Ok(())
        } else {
            Err(McapDriveError::Invalid { file: self.file.to_string(), msg })
        }
    }
}

#[derive(Default)]
struct Accum {
    schemas: HashMap<u16, String>,
    channels: HashMap<u16, (String, u16, String)>,
    imu: Vec<(u32, ImuSample, f64)>,
    reference: Vec<(u32, ImuSample)>,
    gnss: Vec<(u32, GnssFix)>,
    truth: Vec<(u32, NavState)>,
    metadata: Option<BTreeMap<String, String>>,
    messages: u64,
    per_channel: HashMap<u16, u64>,
}

/// Largest uncompressed chunk the reader accepts (guards against allocation bombs), bytes.
const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// Decompress a chunk into a buffer of exactly its announced size, and check its CRC.
fn decompress_chunk(h: &mcap::records::ChunkHeader, data: &[u8]) -> Result<Vec<u8>, String> {
    let n = h.uncompressed_size;
    if n > MAX_CHUNK_BYTES || n > 1000 * data.len() as u64 + (1 << 20) {
        return Err(format!("claims {n} uncompressed bytes for {} stored", data.len()));
    }
    let out = match h.compression.as_str() {
        "" => data.to_vec(),
        "zstd" => zstd::bulk::decompress(data, n as usize).map_err(|e| format!("zstd: {e}"))?,
        "lz4" => {
            use std::io::Read;
            let dec = lz4::Decoder::new(data).map_err(|e| format!("lz4: {e}"))?;
            let mut out = Vec::with_capacity(n as usize);
            dec.take(n + 1).read_to_end(&mut out).map_err(|e| format!("lz4: {e}"))?;
            out
        }
        other => return Err(format!("compression {other:?} not supported (zstd, lz4 and none are)")),
    };
    if out.len() as u64 != n {
        return Err(format!("{} bytes after decompression, header says {n}", out.len()));
    }
    if h.uncompressed_crc != 0 {
        let got = crc32fast::hash(&out);
        if got != h.uncompressed_crc {
            return Err(format!("CRC mismatch (stored {:08x}, computed {got:08x})", h.uncompressed_crc));
        }
    }
    Ok(out)
}

/// Read a drive from MCAP bytes; `file` names the source in errors.
pub fn read_drive_mcap_bytes(b: &[u8], file: &str) -> Result<Drive, McapDriveError> {
    read_impl(b, file, false).map(|x| x.0)
}

fn read_impl(b: &[u8], file: &str, lenient: bool) -> Result<(Drive, McapReadReport), McapDriveError> {
    let magic = mcap::MAGIC;
    if b.len() < magic.len() || &b[..magic.len()] != magic {
        return Err(McapDriveError::Corrupt {
            file: file.into(),
            offset: 0,
            msg: "not an MCAP file (bad magic)".into(),
        });
    }
    let mut pr = Problems { file, lenient, report: McapReadReport::default() };
    let mut acc = Accum::default();
    walk(b, &mut pr, &mut |r| on_record(r, &mut acc))?;
    pr.report.messages_read = acc.messages;
    let drive = assemble(acc, &mut pr)?;
    Ok((drive, pr.report))
}

fn count_message(r: &mcap::records::Record<'_>, messages: &mut u64, per_channel: &mut HashMap<u16, u64>) {
    if let mcap::records::Record::Message { header, .. } = r {
        *messages += 1;
        *per_channel.entry(header.channel_id).or_default() += 1;
    }
}

/// Walk an MCAP file's records (our own framing, chunk decompression and CRC checks), handing
/// each schema, channel, message and metadata record to `visit`; check the closing structure
/// (footer, magic, data and summary CRCs, summary message counts). Problems go to `pr`.
fn walk(
    b: &[u8],
    pr: &mut Problems,
    visit: &mut dyn FnMut(mcap::records::Record<'_>) -> Result<(), String>,
) -> Result<(), McapDriveError> {
    let magic = mcap::MAGIC;
    let mut messages = 0u64;
    let mut per_channel: HashMap<u16, u64> = HashMap::new();
    let mut pos = magic.len();
    let mut footer_end: Option<usize> = None;
    let mut data_end: Option<(usize, u32)> = None;
    let mut stats: Option<(u64, BTreeMap<u16, u64>)> = None;
    while pos < b.len() {
        if b.len() - pos < 9 {
            pr.at(pos, format!("truncated record header ({} bytes left)", b.len() - pos))?;
            break;
        }
        let op = b[pos];
        let len = u64::from_le_bytes(b[pos + 1..pos + 9].try_into().expect("8 bytes"));
        let left = (b.len() - pos - 9) as u64;
        if len > left {
            pr.at(pos, format!("record (opcode {op:#04x}) of {len} bytes exceeds the file ({left} bytes left): truncated or corrupt"))?;
            break;
        }
        let body = &b[pos + 9..pos + 9 + len as usize];
        let next = pos + 9 + len as usize;
        let rec = match mcap::read::parse_record(op, body) {
            Ok(r) => r,
            Err(e) => {
                pr.at(pos, format!("record opcode {op:#04x}: {e}"))?;
                pos = next;
                continue;
            }
        };
        match rec {
            mcap::records::Record::Chunk { header, data } => {
                let chunk = match decompress_chunk(&header, &data) {
                    Ok(c) => c,
                    Err(m) => {
                        pr.at(pos, format!("chunk: {m}"))?;
                        pr.report.chunks_skipped += 1;
                        pos = next;
                        continue;
                    }
                };
                // the chunk's records, framed like the top level (opcode, u64 length, body)
                let mut q = 0usize;
                let mut k = 0usize;
                while q < chunk.len() {
                    if chunk.len() - q < 9 {
                        pr.at(pos, format!("chunk, record {k}: truncated record header"))?;
                        break;
                    }
                    let op = chunk[q];
                    let len = u64::from_le_bytes(chunk[q + 1..q + 9].try_into().expect("8 bytes"));
                    if len > (chunk.len() - q - 9) as u64 {
                        pr.at(pos, format!("chunk, record {k}: length {len} exceeds the chunk"))?;
                        break;
                    }
                    let body = &chunk[q + 9..q + 9 + len as usize];
                    q += 9 + len as usize;
                    k += 1;
                    match mcap::read::parse_record(op, body) {
                        Ok(mcap::records::Record::Unknown { opcode, .. }) => {
                            pr.at(pos, format!("chunk, record {}: unknown opcode {opcode:#04x}", k - 1))?
                        }
                        Ok(r) => {
                            count_message(&r, &mut messages, &mut per_channel);
                            if let Err(m) = visit(r) {
                                pr.at(pos, format!("chunk, record {}: {m}", k - 1))?;
                            }
                        }
                        Err(e) => pr.at(pos, format!("chunk, record {} (opcode {op:#04x}): {e}", k - 1))?,
                    }
                }
            }
            mcap::records::Record::DataEnd(d) => data_end = Some((pos, d.data_section_crc)),
            mcap::records::Record::Statistics(s) => stats = Some((s.message_count, s.channel_message_counts.clone())),
            mcap::records::Record::Footer(f) => {
                if len != 20 {
                    pr.at(pos, format!("footer of {len} bytes, expected 20"))?;
                } else if f.summary_crc != 0 {
                    let start = if f.summary_start == 0 { pos as u64 } else { f.summary_start };
                    if start > pos as u64 {
                        pr.at(pos, format!("footer: summary start {start} after the footer"))?;
                    } else {
                        let got = crc32fast::hash(&b[start as usize..pos + 9 + 16]);
                        if got != f.summary_crc {
                            pr.at(pos, format!("summary-section CRC mismatch over bytes {start}..{} (stored {:08x}, computed {got:08x})", pos + 25, f.summary_crc))?;
                        }
                    }
                }
                footer_end = Some(next);
                break;
            }
            mcap::records::Record::Unknown { opcode, .. } => {
                pr.at(pos, format!("unknown record opcode {opcode:#04x}"))?
            }
            r => {
                count_message(&r, &mut messages, &mut per_channel);
                if let Err(m) = visit(r) {
                    pr.at(pos, m)?;
                }
            }
        }
        pos = next;
    }
    match footer_end {
        None => pr.at(b.len(), "file ends without a footer: truncated".into())?,
        Some(end) => {
            if b.len() != end + magic.len() || &b[end..] != magic {
                pr.at(end, "footer not followed by the closing magic (truncated or trailing bytes)".into())?;
            }
            match data_end {
                None => pr.at(end, "no data-end record".into())?,
                Some((de_pos, crc)) => {
                    if crc != 0 {
                        let got = crc32fast::hash(&b[..de_pos]);
                        if got != crc {
                            pr.at(de_pos, format!("data-section CRC mismatch over bytes 0..{de_pos} (stored {crc:08x}, computed {got:08x})"))?;
                        }
                    }
                }
            }
            if let Some((count, per)) = &stats {
                if *count != messages {
                    pr.at(end, format!("summary counts {count} messages, the data section holds {messages}"))?;
                }
                for (ch, n) in per {
                    let got = per_channel.get(ch).copied().unwrap_or(0);
                    if got != *n {
                        pr.at(end, format!("channel {ch}: summary counts {n} messages, found {got}"))?;
                    }
                }
            }
        }
    }
    Ok(())
}

fn on_record(r: mcap::records::Record<'_>, acc: &mut Accum) -> Result<(), String> {
    let corrupt = |msg: String| msg;
    use mcap::records::Record;
    match r {
        Record::Schema { header, .. } => {
            acc.schemas.insert(header.id, header.name.clone());
        }
        Record::Channel(c) => {
            acc.channels.insert(c.id, (c.topic.clone(), c.schema_id, c.message_encoding.clone()));
        }
        Record::Metadata(m) if m.name == METADATA_NAME => {
            acc.metadata = Some(m.metadata);
        }
        Record::Message { header, data } => {
            acc.messages += 1;
            *acc.per_channel.entry(header.channel_id).or_default() += 1;
            let (topic, schema_id, enc) = acc
                .channels
                .get(&header.channel_id)
                .cloned()
                .ok_or_else(|| corrupt(format!("message on unknown channel {}", header.channel_id)))?;
            let schema = acc.schemas.get(&schema_id).cloned().unwrap_or_default();
            let data: Cow<[u8]> = data;
            let want = |n: usize, name: &str| -> Result<(), String> {
                if enc != "cdr" {
                    return Err(corrupt(format!("channel {topic}: encoding {enc:?}, expected cdr")));
                }
                if schema != name {
                    return Err(corrupt(format!("channel {topic}: schema {schema:?}, expected {name}")));
                }
                if data.len() != n || data[..4] != CDR_LE {
                    return Err(corrupt(format!(
                        "{topic} message {}: {} bytes / bad CDR header, expected {n}",
                        header.sequence,
                        data.len()
                    )));
                }
                Ok(())
            };
            match topic.as_str() {
                TOPIC_IMU | TOPIC_REFERENCE_IMU => {
                    want(IMU_LEN, SCHEMA_IMU)?;
                    let v: [f64; 8] = f64s(&data, 4);
                    let s = ImuSample { t_s: v[0], dtheta_rad: [v[2], v[3], v[4]], dvel_m_s: [v[5], v[6], v[7]] };
                    if topic == TOPIC_IMU {
                        acc.imu.push((header.sequence, s, v[1]));
                    } else {
                        acc.reference.push((header.sequence, s));
                    }
                }
                TOPIC_GNSS => {
                    want(GNSS_LEN, SCHEMA_GNSS)?;
                    let v: [f64; 7] = f64s(&data, 4);
                    let code = data[4 + 56];
                    let solution = SolutionType::from_index(code as usize).ok_or_else(|| {
                        corrupt(format!("/gnss message {}: solution type {code} unknown", header.sequence))
                    })?;
                    acc.gnss.push((
                        header.sequence,
                        GnssFix {
                            t_s: v[0],
                            lat_rad: v[1],
                            lon_rad: v[2],
                            h_m: v[3],
                            std_ned_m: [v[4], v[5], v[6]],
                            solution,
                        },
                    ));
                }
                TOPIC_TRUTH => {
                    want(NAV_LEN, SCHEMA_NAV)?;
                    let v: [f64; 10] = f64s(&data, 4);
                    acc.truth.push((
                        header.sequence,
                        NavState {
                            t_s: v[0],
                            lat_rad: v[1],
                            lon_rad: v[2],
                            h_m: v[3],
                            vel_ned_m_s: [v[4], v[5], v[6]],
                            rpy_rad: [v[7], v[8], v[9]],
                        },
                    ));
                }
                _ => {} // other channels (viewer copies) are not part of the drive
            }
        }
        _ => {}
    }
    Ok(())
}

/// Order by sequence number; strict: exactly 0..n; lenient: drop duplicates, count the gaps.
fn in_sequence<T>(mut v: Vec<(u32, T)>, topic: &str, pr: &mut Problems) -> Result<Vec<T>, McapDriveError> {
    v.sort_by_key(|x| x.0);
    let before = v.len();
    v.dedup_by_key(|x| x.0);
    if v.len() != before {
        pr.assembling(format!("{topic}: {} messages with a repeated sequence number", before - v.len()))?;
    }
    let expected = v.last().map(|x| x.0 as u64 + 1).unwrap_or(0);
    if expected != v.len() as u64 {
        pr.report.messages_missing += expected - v.len() as u64;
        pr.assembling(format!(
            "{topic}: {} of {expected} messages missing (sequence gaps)",
            expected - v.len() as u64
        ))?;
    }
    Ok(v.into_iter().map(|x| x.1).collect())
}

fn assemble(acc: Accum, pr: &mut Problems) -> Result<Drive, McapDriveError> {
    let file = pr.file.to_string();
    let invalid = |msg: String| McapDriveError::Invalid { file: file.clone(), msg };
    let md = acc.metadata.ok_or_else(|| invalid(format!("no `{METADATA_NAME}` metadata record: not an egi drive")))?;
    match md.get("format") {
        Some(f) if f == FORMAT => {}
        other => return Err(invalid(format!("metadata format {other:?}, expected {FORMAT:?}"))),
    }
    let meta: DriveMeta =
        serde_json::from_str(md.get("meta_json").ok_or_else(|| invalid("metadata lacks meta_json".into()))?)
            .map_err(|e| invalid(format!("metadata meta_json: {e}")))?;
    let true_present = match md.get("imu_true_t_present").map(|s| s.as_str()) {
        Some("true") => true,
        Some("false") => false,
        other => return Err(invalid(format!("metadata imu_true_t_present = {other:?}"))),
    };
    let imu3 = in_sequence(acc.imu.into_iter().map(|(q, s, t)| (q, (s, t))).collect(), TOPIC_IMU, pr)?;
    let imu: Vec<ImuSample> = imu3.iter().map(|x| x.0).collect();
    let imu_true_t_s = if true_present {
        let t: Vec<f64> = imu3.iter().map(|x| x.1).collect();
        if t.iter().any(|x| x.is_nan()) {
            return Err(invalid("true IMU times announced but missing (NaN)".into()));
        }
        Some(t)
    } else {
        None
    };
    let reference_imu = match md.get("reference_imu_preset") {
        Some(p) => {
            let rate: f64 = serde_json::from_str(md.get("reference_imu_rate_hz").map(|s| s.as_str()).unwrap_or(""))
                .map_err(|e| invalid(format!("metadata reference_imu_rate_hz: {e}")))?;
            Some(ReferenceImu {
                preset: p.clone(),
                rate_hz: rate,
                samples: in_sequence(acc.reference, TOPIC_REFERENCE_IMU, pr)?,
            })
        }
        None => {
            if !acc.reference.is_empty() {
                return Err(invalid("reference IMU messages without reference_imu_preset metadata".into()));
            }
            None
        }
    };
    let gnss = in_sequence(acc.gnss, TOPIC_GNSS, pr)?;
    let truth = in_sequence(acc.truth, TOPIC_TRUTH, pr)?;
    Ok(Drive { imu, imu_true_t_s, gnss, truth, reference_imu, meta })
}

// ---------------------------------------------------------------------------------------------
// Foreign MCAP files: ROS 2 `sensor_msgs/msg/Imu` and `sensor_msgs/msg/NavSatFix` (CDR).

pub const SCHEMA_ROS_IMU: &str = "sensor_msgs/msg/Imu";

/// The `std_msgs/Header` of a little-endian CDR message (after the 4-byte encapsulation
/// header): int32 sec, uint32 nanosec, string frame_id (uint32 length counting the NUL, bytes,
/// NUL), and the field reader positioned after it (alignment relative to the first byte after
/// the encapsulation header).
fn ros_header(d: &[u8]) -> Result<(crate::ros_bag::RosHeader, crate::ros_bag::FieldReader<'_>), String> {
    if d.len() < 16 || d[..4] != CDR_LE {
        return Err(match d.get(..2) {
            Some([0x00, 0x00]) => "big-endian CDR not supported".into(),
            _ => "not little-endian CDR (encapsulation header)".into(),
        });
    }
    let mut r = crate::ros_bag::FieldReader::new(&d[4..], true);
    let sec = r.u32("header.stamp.sec")? as i32;
    let nsec = r.u32("header.stamp.nanosec")?;
    let slen = r.u32("header.frame_id length")? as usize;
    let s = r.bytes(slen, "frame_id").map_err(|_| format!("frame_id of {slen} bytes exceeds the message"))?;
    let frame = s.strip_suffix(&[0]).unwrap_or(s);
    Ok((crate::ros_bag::RosHeader::new(sec as i64, nsec, frame), r))
}

/// A CDR `sensor_msgs/msg/Imu`, every field (the message's frame: ROS's forward-left-up).
pub(crate) fn decode_ros_imu(d: &[u8]) -> Result<crate::ros_bag::RosImuMsg, String> {
    let (h, mut r) = ros_header(d)?;
    crate::ros_bag::imu_body(h, &mut r)
}

/// A CDR `sensor_msgs/msg/NavSatFix`, every field (degrees, ENU covariance).
pub(crate) fn decode_ros_navsatfix(d: &[u8]) -> Result<crate::ros_bag::RosFixMsg, String> {
    let (h, mut r) = ros_header(d)?;
    crate::ros_bag::fix_body(h, &mut r)
}

/// Walk a ROS 2 MCAP file (strictly: any damage is an error with its byte offset) and keep its
/// channels and the bytes of the messages whose schema is an Imu or NavSatFix (ROS 1 or 2 name).
fn read_ros2_mcap_collect(b: &[u8], file: &str) -> Result<crate::ros_bag::RawBag, McapDriveError> {
    use crate::ros_bag::{is_wanted_type, Loc, RawBag, RawConn, RawMsg};
    let magic = mcap::MAGIC;
    if b.len() < magic.len() || &b[..magic.len()] != magic {
        return Err(McapDriveError::Corrupt {
            file: file.into(),
            offset: 0,
            msg: "not an MCAP file (bad magic)".into(),
        });
    }
    let mut pr = Problems { file, lenient: false, report: McapReadReport::default() };
    let mut schemas: HashMap<u16, String> = HashMap::new();
    let mut conns: Vec<RawConn> = Vec::new();
    let mut by_id: HashMap<u16, usize> = HashMap::new();
    let mut msgs: Vec<RawMsg> = Vec::new();
    let mut n_msgs = 0u64;
    walk(b, &mut pr, &mut |r| {
        use mcap::records::Record;
        match r {
            Record::Schema { header, .. } => {
                schemas.insert(header.id, header.name.clone());
            }
            Record::Channel(c) => {
                let schema = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                let conn = RawConn {
                    id: c.id as u32,
                    topic: c.topic.clone(),
                    raw_type: schema,
                    encoding: c.message_encoding.clone(),
                    count: 0,
                    unusable: None,
                };
                match by_id.get(&c.id) {
                    // the summary section repeats the channels
                    Some(&i) => conns[i] = RawConn { count: conns[i].count, ..conn },
                    None => {
                        by_id.insert(c.id, conns.len());
                        conns.push(conn);
                    }
                }
            }
            Record::Message { header, data } => {
                n_msgs += 1;
                let i = *by_id
                    .get(&header.channel_id)
                    .ok_or_else(|| format!("message on unknown channel {}", header.channel_id))?;
                conns[i].count += 1;
                if is_wanted_type(&conns[i].raw_type) {
                    let loc = Loc::Mcap { sequence: header.sequence, log_time_ns: header.log_time };
                    msgs.push(RawMsg { conn: header.channel_id as u32, loc, data: data.into_owned() });
                }
            }
            _ => {}
        }
        Ok(())
    })?;
    Ok(RawBag { file: file.into(), format: "mcap", conns, msgs, messages_read: n_msgs, problems: Vec::new() })
}

/// Read the raw `sensor_msgs/Imu` and `sensor_msgs/NavSatFix` messages of a ROS 2 bag in MCAP
/// storage (CDR; ROS 1 serialised channels of an MCAP file too), as `ros_bag::read_ros1_bag`
/// does for ROS 1 bags.
pub fn read_ros2_mcap_raw(
    path: &Path,
    topics: &crate::ros_bag::RosTopics,
) -> Result<crate::ros_bag::RosBagData, crate::ros_bag::RosBagError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| crate::ros_bag::RosBagError::Io { file: file.clone(), source: e })?;
    read_ros2_mcap_raw_bytes(&bytes, &file, topics)
}

/// `read_ros2_mcap_raw` from bytes; `file` names the source.
pub fn read_ros2_mcap_raw_bytes(
    b: &[u8],
    file: &str,
    topics: &crate::ros_bag::RosTopics,
) -> Result<crate::ros_bag::RosBagData, crate::ros_bag::RosBagError> {
    let raw = read_ros2_mcap_collect(b, file)?;
    crate::ros_bag::finish(raw, topics)
}

/// Read a ROS 2 recording (MCAP with `sensor_msgs/msg/Imu` and `sensor_msgs/msg/NavSatFix` in
/// CDR) as a drive (topics with "truth" in their name only when there is no other): the Imu
/// topic with the most messages, rates turned into increments over
/// the preceding interval (Δθ = ω·Δt: exact only for constant rates), axes from ROS's
/// forward-left-up to forward-right-down; the NavSatFix topic with the most messages, σ from
/// the covariance diagonal (ENU → NED), status 2 (GBAS) → RTK fixed if σ_h < 5 cm else float,
/// 1 → DGNSS, 0 → single, −1 (no fix) skipped. Time stamps are the header stamps as they are
/// (ROS time is usually UNIX time, not GPS time). Damage to the file is an error with its byte
/// offset; what the conversion skipped is in the report. Built on the raw reader's walk and
/// decoders (`read_ros2_mcap_raw`), with this conversion's own topic choice and skip rules.
pub fn read_ros2_mcap(path: impl AsRef<Path>) -> Result<(Drive, McapReadReport), McapDriveError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| McapDriveError::Io { file: file.clone(), source: e })?;
    read_ros2_mcap_bytes(&bytes, &file)
}

/// `read_ros2_mcap` from bytes; `file` names the source.
pub fn read_ros2_mcap_bytes(b: &[u8], file: &str) -> Result<(Drive, McapReadReport), McapDriveError> {
    use crate::ros_bag::{decode_topic, DecodedMsg};
    let raw = read_ros2_mcap_collect(b, file)?;
    let mut report = McapReadReport { messages_read: raw.messages_read, ..McapReadReport::default() };
    let note = |report: &mut McapReadReport, msg: String| report.problems.push(ReadProblem { offset: None, msg });
    // CDR channels of the exact ROS 2 schema name, as this conversion always read them
    let cdr_count = |id: u32, schema: &str| {
        let is = |c: &&crate::ros_bag::RawConn| c.id == id && c.encoding == "cdr" && c.raw_type == schema;
        if raw.conns.iter().any(|c| is(&c)) {
            raw.msgs.iter().filter(|m| m.conn == id).count()
        } else {
            0
        }
    };
    let busiest = |schema: &str| {
        raw.conns
            .iter()
            .filter(|c| c.raw_type == schema)
            // a topic named like a reference/truth copy only when there is nothing else
            .max_by_key(|c| (!c.topic.contains("truth"), cdr_count(c.id, schema), std::cmp::Reverse(c.id)))
            .map(|c| (c.id, c.topic.clone(), c.encoding == "cdr"))
    };
    let mut meta = DriveMeta { scenario: file.to_string(), ..DriveMeta::default() };
    // IMU
    let mut imu = Vec::new();
    if let Some((id, topic, cdr)) = busiest(SCHEMA_ROS_IMU) {
        let mut rates = Vec::new();
        let ids: Vec<u32> = if cdr { vec![id] } else { Vec::new() };
        for (k, _, r) in decode_topic(&raw, &ids) {
            match r {
                Ok(DecodedMsg::Imu(m))
                    if m.t_s.is_finite() && m.gyro_rad_s.iter().chain(&m.accel_m_s2).all(|v| v.is_finite()) =>
                {
                    rates.push((m.t_s, m.gyro_rad_s, m.accel_m_s2))
                }
                Ok(_) => note(&mut report, format!("{topic} message {k}: non-finite values, skipped")),
                Err(m) => note(&mut report, format!("{topic} message {k}: {m}, skipped")),
            }
        }
        rates.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut dts: Vec<f64> = rates.windows(2).map(|w| w[1].0 - w[0].0).filter(|d| *d > 0.0).collect();
        dts.sort_by(|a, b| a.total_cmp(b));
        let median = dts.get(dts.len() / 2).copied().unwrap_or(0.0);
        if median > 0.0 {
            meta.imu_rate_hz = 1.0 / median;
        }
        let (mut gaps, mut dups) = (0usize, 0usize);
        for w in rates.windows(2) {
            let dt = w[1].0 - w[0].0;
            if dt <= 0.0 {
                dups += 1;
                continue;
            }
            if dt > 10.0 * median {
                gaps += 1;
                continue;
            }
            let (_, wf, af) = w[1];
            imu.push(ImuSample {
                t_s: w[1].0,
                dtheta_rad: [wf[0] * dt, -wf[1] * dt, -wf[2] * dt],
                dvel_m_s: [af[0] * dt, -af[1] * dt, -af[2] * dt],
            });
        }
        meta.notes.push(format!("IMU from {topic} ({} messages; first sample has no interval)", rates.len()));
        if dups > 0 {
            note(&mut report, format!("{topic}: {dups} samples with a repeated or earlier stamp skipped"));
        }
        if gaps > 0 {
            note(&mut report, format!("{topic}: {gaps} samples after gaps of more than 10 periods skipped"));
        }
    } else {
        note(&mut report, "no sensor_msgs/msg/Imu channel".into());
    }
    // GNSS
    let mut gnss = Vec::new();
    if let Some((id, topic, cdr)) = busiest(SCHEMA_NAVSATFIX) {
        let (mut no_fix, mut no_cov) = (0usize, 0usize);
        let ids: Vec<u32> = if cdr { vec![id] } else { Vec::new() };
        for (k, _, r) in decode_topic(&raw, &ids) {
            let f = match r {
                Ok(DecodedMsg::Fix(f)) => f,
                Ok(DecodedMsg::Imu(_)) => continue, // not reached: the channel's schema is NavSatFix
                Err(m) => {
                    note(&mut report, format!("{topic} message {k}: {m}, skipped"));
                    continue;
                }
            };
            if f.status < 0 {
                no_fix += 1;
                continue;
            }
            if ![f.t_s, f.lat_deg, f.lon_deg, f.alt_m].iter().all(|v| v.is_finite()) {
                note(&mut report, format!("{topic} message {k}: non-finite values, skipped"));
                continue;
            }
            let cov = [f.cov_enu[0], f.cov_enu[4], f.cov_enu[8]];
            let std_ned_m = if f.cov_type == 0 || cov.iter().any(|c| !(c.is_finite() && *c > 0.0)) {
                no_cov += 1;
                [f64::NAN; 3]
            } else {
                [cov[1].sqrt(), cov[0].sqrt(), cov[2].sqrt()]
            };
            let solution = match f.status {
                2 if std_ned_m[0].hypot(std_ned_m[1]) < 0.05 => SolutionType::RtkFixed,
                2 => SolutionType::RtkFloat,
                1 => SolutionType::Dgnss,
                _ => SolutionType::Single,
            };
            gnss.push(GnssFix {
                t_s: f.t_s,
                lat_rad: f.lat_deg.to_radians(),
                lon_rad: f.lon_deg.to_radians(),
                h_m: f.alt_m,
                std_ned_m,
                solution,
            });
        }
        gnss.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        meta.notes.push(format!("GNSS from {topic}"));
        if no_fix > 0 {
            note(&mut report, format!("{topic}: {no_fix} messages without a fix skipped"));
        }
        if no_cov > 0 {
            note(&mut report, format!("{topic}: {no_cov} fixes without a covariance (σ = NaN)"));
        }
    } else {
        note(&mut report, "no sensor_msgs/msg/NavSatFix channel".into());
    }
    Ok((Drive { imu, imu_true_t_s: None, gnss, truth: Vec::new(), reference_imu: None, meta }, report))
}
