//! The framer: one pass over the byte stream, recognising every framing a NovAtel receiver
//! writes, checking CRCs, resynchronising after bad frames and building a [`NovatelLog`].

use crate::crc::crc32;
use crate::enums::TimeStatus;
use crate::fields::{AsciiSrc, BinSrc};
use crate::messages::{decode_body, id_of_name, name_of_id, Body, NmeaSentence};
use crate::{Encoding, GpsTime, Header, Message, NovatelLog, Skip, SkipKind};
use std::borrow::Cow;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// Longest ASCII message searched for its `*` (RANGEA of a 4-constellation receiver is ~20 kB).
const MAX_ASCII_LEN: usize = 64 * 1024;
/// Longest NMEA sentence accepted (the standard says 82; proprietary ones run longer).
const MAX_NMEA_LEN: usize = 512;
/// Longest abbreviated-ASCII response line (`<OK`, `<ERROR:…`) accepted.
const MAX_RESPONSE_LEN: usize = 512;
/// Longest port prompt (`[COM1]`, `[ICOM1]`, `[USB1]`).
const MAX_PROMPT_LEN: usize = 16;

/// Bytes that may start something: every other byte is skipped without a look.
static CANDIDATE: [bool; 256] = {
    let mut t = [false; 256];
    t[0xAA] = true;
    t[b'#' as usize] = true;
    t[b'%' as usize] = true;
    t[b'$' as usize] = true;
    t[b'<' as usize] = true;
    t[b'[' as usize] = true;
    t[b'\r' as usize] = true;
    t[b'\n' as usize] = true;
    t
};

enum NonMessageKind {
    LineEnd,
    Prompt,
    Response(String),
}

/// A frame whose CRC checked.
struct Frame<'a> {
    len: usize,
    encoding: Encoding,
    name: Cow<'static, str>,
    header: Header,
    /// Binary: the body bytes. ASCII: the field list between `;` and `*`. NMEA: after the name.
    payload: &'a [u8],
    payload_start: usize,
}

enum Attempt<'a> {
    Frame(Frame<'a>),
    NonMessage(usize, NonMessageKind),
    /// Looked like a sync pattern but is not a good frame: (kind, reason).
    Bad(SkipKind, String),
    /// Not a sync pattern at all.
    NoSync,
}

#[derive(Default)]
struct FastHasher(u64);
impl Hasher for FastHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0.rotate_left(5) ^ b as u64).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
        }
    }
    fn write_u16(&mut self, v: u16) {
        self.write_u64(v as u64)
    }
    fn write_u32(&mut self, v: u32) {
        self.write_u64(v as u64)
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    fn write_usize(&mut self, v: usize) {
        self.write_u64(v as u64)
    }
}
type FastMap<K, V> = HashMap<K, V, BuildHasherDefault<FastHasher>>;

/// Duplicate detection window, in milliseconds of stamp: a message is compared with the kept
/// messages of the same name stamped at most this long before that name's newest stamp.
/// Duplicates are emitted at one epoch, next to each other; a window keeps the lookup in cache
/// for a one-hour 200 Hz log (a global map of every stamp was 70 % of the decode time).
pub(crate) const DUPLICATE_WINDOW_MS: u64 = 10_000;

#[derive(Default)]
struct Recent {
    /// (continuous stamp in ms, message index), in arrival order.
    entries: std::collections::VecDeque<(u64, u32)>,
    newest_ms: u64,
}

struct PendingReject {
    start: usize,
    kind: SkipKind,
    reason: String,
    extra_candidates: usize,
}

struct Decoder<'a> {
    bytes: &'a [u8],
    log: NovatelLog,
    pending: Option<PendingReject>,
    /// Per message name (by hash): the recently kept messages, for duplicate detection.
    recent: FastMap<u64, Recent>,
    /// Payload range of each kept message (for duplicate comparison).
    payloads: Vec<(usize, usize)>,
}

pub(crate) fn decode(bytes: &[u8]) -> NovatelLog {
    let mut d = Decoder {
        bytes,
        log: NovatelLog { total_bytes: bytes.len(), ..NovatelLog::default() },
        pending: None,
        recent: FastMap::default(),
        payloads: Vec::new(),
    };
    // Typical frames are 60-160 bytes: reserve for the common case up front (one allocation
    // instead of repeated doubling of a large vector).
    let guess = bytes.len() / 96 + 16;
    d.log.messages.reserve(guess);
    d.payloads.reserve(guess);
    let n = bytes.len();
    let mut i = 0;
    while i < n {
        let attempt = if CANDIDATE[bytes[i] as usize] { d.attempt(i) } else { Attempt::NoSync };
        match attempt {
            Attempt::Frame(f) => {
                d.flush_reject(i);
                let len = f.len;
                d.accept(i, f);
                i += len;
            }
            // A line-end byte inside a rejected run is part of the run (binary bodies hold
            // 0x0A and 0x0D); between good items it is a non-message byte.
            Attempt::NonMessage(_, NonMessageKind::LineEnd) if d.pending.is_some() => {
                i = next_candidate(bytes, i + 1);
            }
            Attempt::NonMessage(len, kind) => {
                d.flush_reject(i);
                d.non_message(i, len, kind);
                i += len;
            }
            Attempt::Bad(kind, reason) => {
                if kind == SkipKind::CrcFailure {
                    d.log.crc_failures += 1;
                }
                if kind == SkipKind::Truncated {
                    d.log.truncated += 1;
                }
                d.reject(i, kind, reason);
                i = next_candidate(bytes, i + 1);
            }
            Attempt::NoSync => {
                d.reject(i, SkipKind::Garbage, "bytes outside any message (no sync pattern)".into());
                i = next_candidate(bytes, i + 1);
            }
        }
    }
    d.flush_reject(n);
    d.finish()
}

fn name_hash(name: &str) -> u64 {
    name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

fn next_candidate(bytes: &[u8], from: usize) -> usize {
    let mut j = from;
    while j < bytes.len() && !CANDIDATE[bytes[j] as usize] {
        j += 1;
    }
    j
}

fn u16le(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}
fn u32le(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn message_name(id: u16) -> Cow<'static, str> {
    match name_of_id(id) {
        Some(n) => Cow::Borrowed(n),
        None => Cow::Owned(format!("ID{id}")),
    }
}

fn is_printable(c: u8) -> bool {
    (0x20..=0x7E).contains(&c)
}

fn hex_digit(c: u8) -> Option<u32> {
    (c as char).to_digit(16)
}

/// "339804.750" → 339804750 ms, exactly (no float rounding).
fn seconds_to_ms(s: &str) -> Option<u32> {
    let (int, frac) = match s.split_once('.') {
        Some((a, b)) => (a, b),
        None => (s, ""),
    };
    if int.is_empty() || !int.bytes().all(|c| c.is_ascii_digit()) || !frac.bytes().all(|c| c.is_ascii_digit()) {
        return None;
    }
    let mut ms: u64 = int.parse::<u64>().ok()?.checked_mul(1000)?;
    let mut scale = 100;
    for c in frac.bytes().take(3) {
        ms += (c - b'0') as u64 * scale;
        scale /= 10;
    }
    u32::try_from(ms).ok()
}

impl<'a> Decoder<'a> {
    fn attempt(&self, i: usize) -> Attempt<'a> {
        match self.bytes[i] {
            0xAA => self.binary(i),
            b'#' => self.ascii(i, false),
            b'%' => self.ascii(i, true),
            b'$' => self.nmea(i),
            b'<' => self.response(i),
            b'[' => self.prompt(i),
            b'\r' | b'\n' => Attempt::NonMessage(1, NonMessageKind::LineEnd),
            _ => Attempt::NoSync,
        }
    }

    fn binary(&self, i: usize) -> Attempt<'a> {
        let b = self.bytes;
        let n = b.len();
        let left = n - i;
        if left < 3 {
            if b[i..].iter().zip([0xAAu8, 0x44]).all(|(x, y)| *x == y) {
                return Attempt::Bad(SkipKind::Truncated, "binary sync at the end of the data (truncated)".into());
            }
            return Attempt::NoSync;
        }
        if b[i + 1] != 0x44 || (b[i + 2] != 0x12 && b[i + 2] != 0x13) {
            return Attempt::NoSync;
        }
        let long = b[i + 2] == 0x12;
        let (hdr_len, enc_name) = if long { (28usize, "long binary") } else { (12usize, "short binary") };
        if left < hdr_len {
            return Attempt::Bad(
                SkipKind::Truncated,
                format!("{enc_name} header needs {hdr_len} bytes, only {left} remain (truncated)"),
            );
        }
        let (hdr_len, body_len, id) = if long {
            let h = b[i + 3] as usize;
            if h < 28 {
                return Attempt::Bad(SkipKind::Malformed, format!("long binary header length {h} < 28"));
            }
            (h, u16le(b, i + 8) as usize, u16le(b, i + 4))
        } else {
            (12, b[i + 3] as usize, u16le(b, i + 4))
        };
        let total = hdr_len + body_len + 4;
        let name = message_name(id);
        if total > left {
            return Attempt::Bad(
                SkipKind::Truncated,
                format!("{name} ({enc_name}): header says {total} bytes, only {left} remain (truncated)"),
            );
        }
        let computed = crc32(&b[i..i + hdr_len + body_len]);
        let stored = u32le(b, i + hdr_len + body_len);
        if computed != stored {
            return Attempt::Bad(
                SkipKind::CrcFailure,
                format!(
                    "{name} ({enc_name}, {total} bytes): CRC mismatch (stored {stored:08x}, computed {computed:08x})"
                ),
            );
        }
        let header = if long {
            let msg_type = b[i + 6];
            if msg_type & 0x80 != 0 {
                // A binary response to a command, not a log.
                return Attempt::NonMessage(total, NonMessageKind::Response(format!("binary response to {name}")));
            }
            Header {
                message_id: id,
                message_type: msg_type,
                port_address: b[i + 7],
                port_name: None,
                sequence: u16le(b, i + 10),
                idle_time_raw: b[i + 12],
                time_status: TimeStatus(b[i + 13]),
                week: u16le(b, i + 14),
                ms: u32le(b, i + 16),
                receiver_status: u32le(b, i + 20),
                msg_def_crc: u16le(b, i + 24),
                sw_version: u16le(b, i + 26),
            }
        } else {
            Header {
                message_id: id,
                time_status: TimeStatus::UNKNOWN,
                week: u16le(b, i + 6),
                ms: u32le(b, i + 8),
                ..Header::default()
            }
        };
        let encoding = if long { Encoding::Binary } else { Encoding::ShortBinary };
        let payload_start = i + hdr_len;
        Attempt::Frame(Frame {
            len: total,
            encoding,
            name,
            header,
            payload: &b[payload_start..payload_start + body_len],
            payload_start,
        })
    }

    fn ascii(&self, i: usize, short: bool) -> Attempt<'a> {
        let b = self.bytes;
        let n = b.len();
        let limit = n.min(i + MAX_ASCII_LEN);
        let mut j = i + 1;
        // A sync needs a message name right after it.
        if j >= n || !b[j].is_ascii_uppercase() {
            return if j >= n {
                Attempt::Bad(SkipKind::Truncated, "ASCII sync at the end of the data".into())
            } else {
                Attempt::NoSync
            };
        }
        while j < limit && b[j] != b'*' && is_printable(b[j]) {
            j += 1;
        }
        let enc_name = if short { "short ASCII" } else { "ASCII" };
        if j >= n {
            return Attempt::Bad(
                SkipKind::Truncated,
                format!("{enc_name} message without `*`CRC before the end of the data (truncated)"),
            );
        }
        if b[j] != b'*' {
            return Attempt::Bad(
                SkipKind::Malformed,
                format!("{enc_name} message ended (byte {:#04x} at {}) before `*`CRC", b[j], j),
            );
        }
        let star = j;
        if star + 9 > n {
            return Attempt::Bad(
                SkipKind::Truncated,
                format!("{enc_name} CRC cut off by the end of the data (truncated)"),
            );
        }
        let mut stored = 0u32;
        for &c in &b[star + 1..star + 9] {
            match hex_digit(c) {
                Some(d) => stored = (stored << 4) | d,
                None => {
                    return Attempt::Bad(SkipKind::Malformed, format!("{enc_name} CRC after `*` is not 8 hex digits"))
                }
            }
        }
        let text = &b[i + 1..star];
        let computed = crc32(text);
        // Name for the messages below (text is printable ASCII, so valid UTF-8).
        let text_str = std::str::from_utf8(text).unwrap_or("");
        let raw_name = text_str.split([',', ';']).next().unwrap_or("");
        if computed != stored {
            return Attempt::Bad(
                SkipKind::CrcFailure,
                format!("{raw_name} ({enc_name}): CRC mismatch (stored {stored:08x}, computed {computed:08x})"),
            );
        }
        let mut len = star + 9 - i;
        if b.get(i + len) == Some(&b'\r') {
            len += 1;
        }
        if b.get(i + len) == Some(&b'\n') {
            len += 1;
        }
        let Some(semi) = text.iter().position(|&c| c == b';') else {
            return Attempt::Bad(
                SkipKind::Malformed,
                format!("{raw_name} ({enc_name}): no `;` between header and fields"),
            );
        };
        let hdr_text = &text_str[..semi];
        match parse_ascii_header(hdr_text, short) {
            Ok((name, header)) => Attempt::Frame(Frame {
                len,
                encoding: if short { Encoding::ShortAscii } else { Encoding::Ascii },
                name,
                header,
                payload: &text[semi + 1..],
                payload_start: i + 1 + semi + 1,
            }),
            Err(why) => Attempt::Bad(SkipKind::Malformed, format!("{raw_name} ({enc_name}) header: {why}")),
        }
    }

    fn nmea(&self, i: usize) -> Attempt<'a> {
        let b = self.bytes;
        let n = b.len();
        let limit = n.min(i + MAX_NMEA_LEN);
        let mut j = i + 1;
        while j < limit && b[j].is_ascii_alphanumeric() {
            j += 1;
        }
        let name_len = j - (i + 1);
        if j >= n {
            return if name_len > 0 {
                Attempt::Bad(SkipKind::Truncated, "NMEA sentence cut off by the end of the data".into())
            } else {
                Attempt::NoSync
            };
        }
        if !(2..=10).contains(&name_len) || (b[j] != b',' && b[j] != b'*') {
            return Attempt::NoSync;
        }
        let name_end = j;
        while j < limit && b[j] != b'*' && is_printable(b[j]) {
            j += 1;
        }
        if j >= n || j + 3 > n {
            return Attempt::Bad(SkipKind::Truncated, "NMEA sentence cut off by the end of the data".into());
        }
        if b[j] != b'*' {
            return Attempt::Bad(SkipKind::Malformed, "NMEA sentence without `*`checksum".into());
        }
        let star = j;
        let (Some(h), Some(l)) = (hex_digit(b[star + 1]), hex_digit(b[star + 2])) else {
            return Attempt::Bad(SkipKind::Malformed, "NMEA checksum is not 2 hex digits".into());
        };
        let stored = (h << 4 | l) as u8;
        let computed = b[i + 1..star].iter().fold(0u8, |a, &c| a ^ c);
        let name = std::str::from_utf8(&b[i + 1..name_end]).unwrap_or("").to_string();
        if stored != computed {
            return Attempt::Bad(
                SkipKind::CrcFailure,
                format!("NMEA {name}: checksum mismatch (stored {stored:02x}, computed {computed:02x})"),
            );
        }
        let mut len = star + 3 - i;
        if b.get(i + len) == Some(&b'\r') {
            len += 1;
        }
        if b.get(i + len) == Some(&b'\n') {
            len += 1;
        }
        Attempt::Frame(Frame {
            len,
            encoding: Encoding::Nmea,
            name: Cow::Owned(name),
            header: Header::default(),
            payload: &b[name_end..star],
            payload_start: name_end,
        })
    }

    fn response(&self, i: usize) -> Attempt<'a> {
        let b = self.bytes;
        let n = b.len();
        let limit = n.min(i + MAX_RESPONSE_LEN);
        let mut j = i + 1;
        while j < limit && is_printable(b[j]) {
            j += 1;
        }
        let at_end = j == n;
        if !(at_end || b[j] == b'\r' || b[j] == b'\n') || j == i + 1 {
            return Attempt::NoSync;
        }
        let text = String::from_utf8_lossy(&b[i + 1..j]).trim().to_string();
        let mut len = j - i;
        if b.get(i + len) == Some(&b'\r') {
            len += 1;
        }
        if b.get(i + len) == Some(&b'\n') {
            len += 1;
        }
        Attempt::NonMessage(len, NonMessageKind::Response(text))
    }

    fn prompt(&self, i: usize) -> Attempt<'a> {
        let b = self.bytes;
        let limit = b.len().min(i + MAX_PROMPT_LEN);
        let mut j = i + 1;
        while j < limit && (b[j].is_ascii_uppercase() || b[j].is_ascii_digit() || b[j] == b'_') {
            j += 1;
        }
        if j < limit && b[j] == b']' && j > i + 1 {
            Attempt::NonMessage(j + 1 - i, NonMessageKind::Prompt)
        } else {
            Attempt::NoSync
        }
    }

    fn reject(&mut self, i: usize, kind: SkipKind, reason: String) {
        // Every CRC failure and truncation is its own skip item (its offset matters); garbage
        // and malformed sync candidates join the run in progress.
        if matches!(kind, SkipKind::CrcFailure | SkipKind::Truncated) && self.pending.is_some() {
            self.flush_reject(i);
        }
        match &mut self.pending {
            Some(p) => {
                if kind != SkipKind::Garbage {
                    p.extra_candidates += 1;
                }
                if p.kind == SkipKind::Garbage && kind != SkipKind::Garbage {
                    p.kind = kind;
                    p.reason = format!("{} then {}", p.reason, reason);
                    p.extra_candidates -= 1;
                }
            }
            None => self.pending = Some(PendingReject { start: i, kind, reason, extra_candidates: 0 }),
        }
    }

    fn flush_reject(&mut self, end: usize) {
        if let Some(p) = self.pending.take() {
            let len = end - p.start;
            self.log.rejected_bytes += len;
            let mut reason = p.reason;
            if p.extra_candidates > 0 {
                reason.push_str(&format!("; {} more bad sync candidates inside", p.extra_candidates));
            }
            reason.push_str(&format!("; {len} bytes rejected, resynchronised at byte {end}"));
            self.log.skipped.push(Skip { offset: p.start, len, kind: p.kind, reason });
        }
    }

    fn non_message(&mut self, i: usize, len: usize, kind: NonMessageKind) {
        self.log.non_message_bytes += len;
        let reason = match kind {
            NonMessageKind::LineEnd => {
                // Merge line ends into the preceding non-message item when adjacent.
                if let Some(last) = self.log.skipped.last_mut() {
                    if last.kind == SkipKind::NonMessage && last.offset + last.len == i {
                        last.len += len;
                        return;
                    }
                }
                "line end between messages".to_string()
            }
            NonMessageKind::Prompt => {
                format!("receiver port prompt {}", String::from_utf8_lossy(&self.bytes[i..i + len]))
            }
            NonMessageKind::Response(text) => {
                let key = text.split_whitespace().next().unwrap_or("").to_string();
                *self.log.responses.entry(key).or_insert(0) += 1;
                format!("receiver response <{text}")
            }
        };
        self.log.skipped.push(Skip { offset: i, len, kind: SkipKind::NonMessage, reason });
    }

    fn accept(&mut self, i: usize, f: Frame<'a>) {
        let name_str: &str = &f.name;
        // Duplicates: same name, same stamp, same payload bytes.
        let timed = f.encoding != Encoding::Nmea && f.header.week != 0;
        let name_key = name_hash(name_str);
        let t_ms = f.header.week as u64 * 604_800_000 + f.header.ms as u64;
        if timed {
            if let Some(r) = self.recent.get(&name_key) {
                // Newest first; in a time-ordered stream the first entry older than `t_ms` ends
                // the search.
                for &(et, k) in r.entries.iter().rev() {
                    if et < t_ms && r.newest_ms <= t_ms {
                        break;
                    }
                    if et != t_ms {
                        continue;
                    }
                    let (ps, pl) = self.payloads[k as usize];
                    let m = &self.log.messages[k as usize];
                    if m.name == name_str && m.encoding == f.encoding && &self.bytes[ps..ps + pl] == f.payload {
                        self.log.duplicates += 1;
                        *self.log.duplicate_counts.entry(name_str.to_string()).or_insert(0) += 1;
                        self.log.skipped.push(Skip {
                            offset: i,
                            len: f.len,
                            kind: SkipKind::Duplicate,
                            reason: format!(
                                "{name_str}: duplicate of the message at byte {} (same stamp {} {} ms, same payload); kept once",
                                m.offset, f.header.week, f.header.ms
                            ),
                        });
                        return;
                    }
                }
            }
        }
        let body = if f.encoding == Encoding::Nmea {
            let text = String::from_utf8_lossy(f.payload);
            let fields: Vec<String> = text.split(',').skip(1).map(str::to_string).collect();
            Ok(Some(Body::Nmea(NmeaSentence { sentence: name_str.to_string(), fields })))
        } else if matches!(f.encoding, Encoding::Binary | Encoding::ShortBinary) {
            decode_body(name_str, &mut BinSrc::new(f.payload))
        } else {
            decode_body(name_str, &mut AsciiSrc::new(f.payload))
        };
        let body = match body {
            Ok(Some(b)) => b,
            Ok(None) => Body::NotDecoded,
            Err(e) => {
                self.log.rejected_bytes += f.len;
                self.log.undecodable += 1;
                self.log.skipped.push(Skip {
                    offset: i,
                    len: f.len,
                    kind: SkipKind::Undecodable,
                    reason: format!("{name_str} ({}, CRC good): {e}", f.encoding.name()),
                });
                return;
            }
        };
        let idx = self.log.messages.len() as u32;
        if timed {
            let r = self.recent.entry(name_key).or_default();
            r.newest_ms = r.newest_ms.max(t_ms);
            r.entries.push_back((t_ms, idx));
            while let Some(&(et, _)) = r.entries.front() {
                if et + DUPLICATE_WINDOW_MS < r.newest_ms {
                    r.entries.pop_front();
                } else {
                    break;
                }
            }
        }
        self.payloads.push((f.payload_start, f.payload.len()));
        match self.log.counts.get_mut(name_str) {
            Some(c) => *c += 1,
            None => {
                self.log.counts.insert(name_str.to_string(), 1);
            }
        }
        self.log.messages.push(Message {
            offset: i,
            len: f.len,
            encoding: f.encoding,
            name: f.name,
            header: f.header,
            body,
        });
    }

    fn finish(mut self) -> NovatelLog {
        let mut first: Option<GpsTime> = None;
        let mut last: Option<GpsTime> = None;
        for m in &self.log.messages {
            if let Some(t) = m.gps_time() {
                if first.is_none_or(|f| t < f) {
                    first = Some(t);
                }
                if last.is_none_or(|l| t > l) {
                    last = Some(t);
                }
            }
        }
        self.log.first_gps_time = first;
        self.log.last_gps_time = last;
        self.log
    }
}

fn parse_ascii_header(h: &str, short: bool) -> Result<(Cow<'static, str>, Header), String> {
    let toks: Vec<&str> = h.split(',').collect();
    let want = if short { 3 } else { 10 };
    if toks.len() < want {
        return Err(format!("{} header fields, expected {want}", toks.len()));
    }
    let full = toks[0];
    let base = full.split('_').next().unwrap_or(full);
    let Some(stem) = base.strip_suffix('A') else {
        return Err(format!("message name `{full}` does not end in `A`"));
    };
    let (id, name): (u16, Cow<'static, str>) = match id_of_name(stem) {
        Some((id, n)) => (id, Cow::Borrowed(n)),
        None => (0, Cow::Owned(stem.to_string())),
    };
    let bad = |what: &str, t: &str| format!("{what} `{t}` is not valid");
    let mut header = Header { message_id: id, ..Header::default() };
    if short {
        header.week = toks[1].parse().map_err(|_| bad("week", toks[1]))?;
        header.ms = seconds_to_ms(toks[2]).ok_or_else(|| bad("seconds", toks[2]))?;
        header.time_status = TimeStatus::UNKNOWN;
    } else {
        header.port_name = Some(toks[1].to_string());
        header.sequence = toks[2].parse().map_err(|_| bad("sequence", toks[2]))?;
        let idle: f32 = toks[3].parse().map_err(|_| bad("idle time", toks[3]))?;
        header.idle_time_raw = (idle * 2.0).round().clamp(0.0, 255.0) as u8;
        header.time_status = TimeStatus::from_name(toks[4]).ok_or_else(|| bad("time status", toks[4]))?;
        header.week = toks[5].parse().map_err(|_| bad("week", toks[5]))?;
        header.ms = seconds_to_ms(toks[6]).ok_or_else(|| bad("seconds", toks[6]))?;
        header.receiver_status = u32::from_str_radix(toks[7], 16).map_err(|_| bad("receiver status", toks[7]))?;
        header.msg_def_crc = u16::from_str_radix(toks[8], 16).map_err(|_| bad("reserved", toks[8]))?;
        header.sw_version = toks[9].parse().map_err(|_| bad("software version", toks[9]))?;
    }
    Ok((name, header))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seconds_parse_exactly() {
        assert_eq!(seconds_to_ms("339804.750"), Some(339_804_750));
        assert_eq!(seconds_to_ms("0.001"), Some(1));
        assert_eq!(seconds_to_ms("604799.999"), Some(604_799_999));
        assert_eq!(seconds_to_ms("12"), Some(12_000));
        assert_eq!(seconds_to_ms("1.5"), Some(1_500));
        assert_eq!(seconds_to_ms("-1.0"), None);
        assert_eq!(seconds_to_ms("1e3"), None);
    }
}
