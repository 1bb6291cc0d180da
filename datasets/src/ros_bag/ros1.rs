//! The ROS bag 2.0 container (wiki.ros.org/Bags/Format/2.0), walked record by record.
//!
//! A record is `uint32 header_len, header, uint32 data_len, data`; the header is a run of
//! `uint32 len, name=value` fields, `op` (one byte) telling the kind: 0x03 bag header (first,
//! padded to 4096 bytes), 0x05 chunk (`compression` none/bz2/lz4, `size` uncompressed; holds
//! 0x07 connection and 0x02 message data records), 0x04 index data (after each chunk, per
//! connection), then from the bag header's `index_pos` on the index section: 0x07 connections
//! and 0x06 chunk infos (per chunk, the message count of each connection). Every length and
//! count is checked before use; any damage is an error at the byte offset of the record.

use std::collections::HashMap;
use std::io::Read;

use super::{is_wanted_type, normalise_type, Loc, RawBag, RawConn, RawMsg, RosBagError, ROS1_MAGIC};
use super::{MD5_IMU, MD5_NAVSATFIX, TYPE_IMU, TYPE_NAVSATFIX};

/// Largest uncompressed chunk accepted (guards against allocation bombs), bytes.
const MAX_CHUNK_BYTES: u64 = 1 << 30;

/// A record header's (name, value) fields.
type Fields<'a> = Vec<(&'a [u8], &'a [u8])>;

struct Record<'a> {
    fields: Fields<'a>,
    data: &'a [u8],
    next: usize,
}

fn u32_at(b: &[u8], at: usize) -> Option<u32> {
    b.get(at..at.checked_add(4)?).map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
}

/// The record at `pos` of `b`.
fn read_record(b: &[u8], pos: usize) -> Result<Record<'_>, String> {
    let left = b.len() - pos;
    let hlen =
        u32_at(b, pos).ok_or_else(|| format!("truncated record ({left} bytes left, no header length)"))? as usize;
    let h0 = pos + 4;
    if hlen > b.len() - h0 {
        return Err(format!(
            "record header of {hlen} bytes exceeds the data ({} bytes left): truncated or corrupt",
            b.len() - h0
        ));
    }
    let header = &b[h0..h0 + hlen];
    let d_at = h0 + hlen;
    let dlen = u32_at(b, d_at).ok_or_else(|| "truncated record (no data length)".to_string())? as usize;
    let d0 = d_at + 4;
    if dlen > b.len() - d0 {
        return Err(format!(
            "record data of {dlen} bytes exceeds the data ({} bytes left): truncated or corrupt",
            b.len() - d0
        ));
    }
    Ok(Record { fields: parse_fields(header)?, data: &b[d0..d0 + dlen], next: d0 + dlen })
}

/// `uint32 len, name=value` fields.
fn parse_fields(h: &[u8]) -> Result<Fields<'_>, String> {
    let mut out = Vec::new();
    let mut q = 0usize;
    while q < h.len() {
        let n = u32_at(h, q).ok_or("header field cut short")? as usize;
        let f0 = q + 4;
        if n > h.len() - f0 {
            return Err(format!("header field of {n} bytes exceeds the header ({} bytes left)", h.len() - f0));
        }
        let f = &h[f0..f0 + n];
        let eq = f.iter().position(|&c| c == b'=').ok_or("header field without '='")?;
        out.push((&f[..eq], &f[eq + 1..]));
        q = f0 + n;
    }
    Ok(out)
}

impl<'a> Record<'a> {
    fn field(&self, name: &str) -> Option<&'a [u8]> {
        self.fields.iter().find(|(n, _)| *n == name.as_bytes()).map(|(_, v)| *v)
    }
    fn op(&self) -> Result<u8, String> {
        match self.field("op") {
            Some([op]) => Ok(*op),
            Some(v) => Err(format!("op field of {} bytes", v.len())),
            None => Err("record without an op field".into()),
        }
    }
    fn u32(&self, name: &str) -> Result<u32, String> {
        match self.field(name) {
            Some(v) if v.len() == 4 => Ok(u32::from_le_bytes([v[0], v[1], v[2], v[3]])),
            Some(v) => Err(format!("field {name} of {} bytes, expected 4", v.len())),
            None => Err(format!("no field {name}")),
        }
    }
    fn u64(&self, name: &str) -> Result<u64, String> {
        match self.field(name) {
            Some(v) if v.len() == 8 => {
                let mut a = [0u8; 8];
                a.copy_from_slice(v);
                Ok(u64::from_le_bytes(a))
            }
            Some(v) => Err(format!("field {name} of {} bytes, expected 8", v.len())),
            None => Err(format!("no field {name}")),
        }
    }
    fn string(&self, name: &str) -> Result<String, String> {
        self.field(name).map(|v| String::from_utf8_lossy(v).into_owned()).ok_or_else(|| format!("no field {name}"))
    }
}

/// A chunk's records, decompressed to exactly the announced size.
fn decompress(compression: &[u8], size: u32, data: &[u8]) -> Result<Vec<u8>, String> {
    let n = size as u64;
    if n > MAX_CHUNK_BYTES || n > 1000 * data.len() as u64 + (1 << 20) {
        return Err(format!("chunk claims {n} uncompressed bytes for {} stored", data.len()));
    }
    let mut out = Vec::with_capacity(n as usize);
    match compression {
        b"none" => out.extend_from_slice(data),
        b"bz2" => {
            bzip2::read::BzDecoder::new(data).take(n + 1).read_to_end(&mut out).map_err(|e| format!("bz2: {e}"))?;
        }
        b"lz4" => {
            let dec = lz4::Decoder::new(data).map_err(|e| format!("lz4: {e}"))?;
            dec.take(n + 1).read_to_end(&mut out).map_err(|e| format!("lz4: {e}"))?;
        }
        other => {
            return Err(format!(
                "chunk compression {:?} not supported (none, bz2 and lz4 are)",
                String::from_utf8_lossy(other)
            ))
        }
    }
    if out.len() as u64 != n {
        return Err(format!("chunk of {} bytes after decompression, its header says {n}", out.len()));
    }
    Ok(out)
}

#[derive(Default)]
struct State {
    conns: Vec<RawConn>,
    by_id: HashMap<u32, usize>,
    counts: HashMap<u32, usize>,
    msgs: Vec<RawMsg>,
    messages: u64,
    /// (chunk position, connection) → messages.
    per_chunk: HashMap<(u64, u32), u32>,
    chunks: Vec<u64>,
    chunk_infos: usize,
}

impl State {
    /// A connection record (in a chunk or in the index section).
    fn connection(&mut self, r: &Record) -> Result<(), String> {
        let id = r.u32("conn")?;
        let topic = r.string("topic")?;
        let inner =
            Record { fields: parse_fields(r.data).map_err(|m| format!("connection {id}: {m}"))?, data: &[], next: 0 };
        let raw_type = inner.string("type").map_err(|m| format!("connection {id} ({topic}): {m}"))?;
        let md5 = inner.string("md5sum").unwrap_or_default();
        if let Some(&i) = self.by_id.get(&id) {
            let c = &self.conns[i];
            if c.topic != topic || c.raw_type != raw_type {
                return Err(format!(
                    "connection {id} redefined: {} ({}) then {topic} ({raw_type})",
                    c.topic, c.raw_type
                ));
            }
            return Ok(());
        }
        let want = match normalise_type(&raw_type).as_str() {
            TYPE_IMU => Some(MD5_IMU),
            TYPE_NAVSATFIX => Some(MD5_NAVSATFIX),
            _ => None,
        };
        let unusable = want.filter(|w| *w != md5).map(|w| {
            format!("md5sum {md5:?}, the standard {raw_type} has {w}: another definition of the message, not decoded")
        });
        self.by_id.insert(id, self.conns.len());
        self.conns.push(RawConn { id, topic, raw_type, encoding: "ros1".into(), count: 0, unusable });
        Ok(())
    }

    /// A message data record.
    fn message(&mut self, r: &Record, loc: Loc, chunk_pos: u64) -> Result<(), String> {
        let conn = r.u32("conn")?;
        r.u64("time")?;
        self.messages += 1;
        *self.counts.entry(conn).or_default() += 1;
        *self.per_chunk.entry((chunk_pos, conn)).or_default() += 1;
        // keep the bytes of the types decoded here, and of connections not (yet) described
        let keep = match self.by_id.get(&conn) {
            Some(&i) => is_wanted_type(&self.conns[i].raw_type),
            None => true,
        };
        if keep {
            self.msgs.push(RawMsg { conn, loc, data: r.data.to_vec() });
        }
        Ok(())
    }
}

/// Walk a ROS 1 bag: its connections and the messages of the types decoded here.
pub(super) fn collect(b: &[u8], file: &str) -> Result<RawBag, RosBagError> {
    let corrupt = |offset: usize, msg: String| RosBagError::Corrupt { file: file.into(), offset: offset as u64, msg };
    if !b.starts_with(ROS1_MAGIC) {
        let msg = if b.starts_with(b"#ROSBAG V") {
            let line: String = b.iter().take(20).take_while(|&&c| c != b'\n').map(|&c| c as char).collect();
            format!("{line:?}: only ROS bag format 2.0 is supported")
        } else {
            "not a ROS 1 bag (no \"#ROSBAG V2.0\" line)".into()
        };
        return Err(corrupt(0, msg));
    }
    let mut pos = ROS1_MAGIC.len();
    let hdr = read_record(b, pos).map_err(|m| corrupt(pos, format!("bag header: {m}")))?;
    let head = (|| -> Result<(u64, u32, u32), String> {
        match hdr.op()? {
            0x03 => Ok((hdr.u64("index_pos")?, hdr.u32("conn_count")?, hdr.u32("chunk_count")?)),
            op => Err(format!("first record has op {op:#04x}, expected the bag header (0x03)")),
        }
    })();
    let (index_pos, conn_count, chunk_count) = head.map_err(|m| corrupt(pos, format!("bag header: {m}")))?;
    let mut st = State::default();
    let mut problems = Vec::new();
    if index_pos == 0 {
        problems.push((
            Some(pos as u64),
            "the bag has no index (index_pos 0: the recording was not closed; `rosbag reindex` writes one): \
             its chunks are read in order without the index's cross-checks"
                .to_string(),
        ));
    } else if index_pos > b.len() as u64 {
        return Err(corrupt(
            pos,
            format!("bag header: the index starts at byte {index_pos}, beyond the file's {} bytes: truncated", b.len()),
        ));
    } else if index_pos < hdr.next as u64 {
        return Err(corrupt(pos, format!("bag header: index position {index_pos} inside the bag header")));
    }
    let index_pos = index_pos as usize;
    pos = hdr.next;
    let mut last_chunk: Option<u64> = None;
    while pos < b.len() {
        let rec = read_record(b, pos).map_err(|m| corrupt(pos, m))?;
        let in_index = index_pos != 0 && pos >= index_pos;
        if index_pos != 0 && pos < index_pos && rec.next > index_pos {
            return Err(corrupt(pos, format!("record runs past the index start (byte {index_pos})")));
        }
        let op = rec.op().map_err(|m| corrupt(pos, m))?;
        match op {
            0x05 if !in_index => {
                let size = rec.u32("size").map_err(|m| corrupt(pos, format!("chunk: {m}")))?;
                let comp =
                    rec.field("compression").ok_or_else(|| corrupt(pos, "chunk: no compression field".into()))?;
                let chunk = decompress(comp, size, rec.data).map_err(|m| corrupt(pos, m))?;
                let chunk_pos = pos as u64;
                st.chunks.push(chunk_pos);
                last_chunk = Some(chunk_pos);
                let mut q = 0usize;
                let mut k = 0usize;
                while q < chunk.len() {
                    let at = |m: String| corrupt(pos, format!("chunk record {k} (chunk byte {q}): {m}"));
                    let r = read_record(&chunk, q).map_err(at)?;
                    let loc = Loc::Ros1 { chunk_pos, record: k };
                    match r.op().map_err(at)? {
                        0x07 => st.connection(&r).map_err(at)?,
                        0x02 => st.message(&r, loc, chunk_pos).map_err(at)?,
                        op => return Err(at(format!("op {op:#04x} does not belong in a chunk"))),
                    }
                    q = r.next;
                    k += 1;
                }
            }
            0x04 if !in_index => {
                let check = || -> Result<(), String> {
                    let ver = rec.u32("ver")?;
                    let conn = rec.u32("conn")?;
                    let count = rec.u32("count")?;
                    if ver != 1 {
                        return Err(format!("index data version {ver}, expected 1"));
                    }
                    if rec.data.len() as u64 != 12 * count as u64 {
                        return Err(format!("index data of {} bytes for {count} entries", rec.data.len()));
                    }
                    let chunk = last_chunk.ok_or("index data before any chunk")?;
                    let got = st.per_chunk.get(&(chunk, conn)).copied().unwrap_or(0);
                    if got != count {
                        return Err(format!(
                            "index data: connection {conn} has {count} messages in the chunk at byte {chunk}, the chunk holds {got}"
                        ));
                    }
                    Ok(())
                };
                check().map_err(|m| corrupt(pos, m))?;
            }
            0x07 => st.connection(&rec).map_err(|m| corrupt(pos, m))?,
            0x06 if in_index => {
                let check = |st: &State| -> Result<(), String> {
                    let ver = rec.u32("ver")?;
                    let chunk = rec.u64("chunk_pos")?;
                    let n = rec.u32("count")?;
                    if ver != 1 {
                        return Err(format!("chunk info version {ver}, expected 1"));
                    }
                    if !st.chunks.contains(&chunk) {
                        return Err(format!("chunk info for byte {chunk}, where no chunk starts"));
                    }
                    if rec.data.len() as u64 != 8 * n as u64 {
                        return Err(format!("chunk info of {} bytes for {n} connections", rec.data.len()));
                    }
                    for e in rec.data.chunks_exact(8) {
                        let conn = u32::from_le_bytes([e[0], e[1], e[2], e[3]]);
                        let count = u32::from_le_bytes([e[4], e[5], e[6], e[7]]);
                        let got = st.per_chunk.get(&(chunk, conn)).copied().unwrap_or(0);
                        if got != count {
                            return Err(format!(
                                "chunk info: connection {conn} has {count} messages in the chunk at byte {chunk}, the chunk holds {got}"
                            ));
                        }
                    }
                    Ok(())
                };
                check(&st).map_err(|m| corrupt(pos, m))?;
                st.chunk_infos += 1;
            }
            0x02 if !in_index => {
                // format 2.0 keeps messages in chunks; one outside is read all the same
                st.message(&rec, Loc::Ros1 { chunk_pos: pos as u64, record: 0 }, pos as u64)
                    .map_err(|m| corrupt(pos, m))?
            }
            op => {
                let where_ = if in_index { "the index section" } else { "the chunk section" };
                return Err(corrupt(pos, format!("record op {op:#04x} does not belong in {where_}")));
            }
        }
        pos = rec.next;
    }
    if index_pos != 0 {
        let at = index_pos;
        if st.chunks.len() != chunk_count as usize {
            return Err(corrupt(
                at,
                format!("bag header counts {chunk_count} chunks, the file holds {}", st.chunks.len()),
            ));
        }
        if st.chunk_infos != st.chunks.len() {
            return Err(corrupt(at, format!("{} chunk infos for {} chunks", st.chunk_infos, st.chunks.len())));
        }
        if st.conns.len() != conn_count as usize {
            return Err(corrupt(
                at,
                format!("bag header counts {conn_count} connections, the file describes {}", st.conns.len()),
            ));
        }
    }
    for c in st.conns.iter_mut() {
        c.count = st.counts.get(&c.id).copied().unwrap_or(0);
    }
    // messages kept before their connection was known, of types not decoded here
    let by_id = &st.by_id;
    let conns = &st.conns;
    st.msgs.retain(|m| by_id.get(&m.conn).is_none_or(|&i| is_wanted_type(&conns[i].raw_type)));
    Ok(RawBag {
        file: file.into(),
        format: "ros1",
        conns: st.conns,
        msgs: st.msgs,
        messages_read: st.messages,
        problems,
    })
}
