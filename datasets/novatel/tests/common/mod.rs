//! Shared test helpers: locating the real logs and reading NovAtel's reference decodes.
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::PathBuf;

/// The five real logs of `../shared/datasets/novatel/` (relative to the repository root).
pub const LOGS: &[&str] = &[
    "oem7_driver/bestpos.gps",
    "oem7_driver/ins1.gps",
    "oem7_driver/ins2.gps",
    "span_driver_propak6/propak6-span-fix.stream.bin",
    "swri_gps_driver/gpgga-gprmc-bestpos.stream.bin",
];

pub fn data_dir() -> PathBuf {
    if let Ok(d) = std::env::var("EGI_NOVATEL_DATA") {
        return PathBuf::from(d);
    }
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/datasets/novatel");
    assert!(d.is_dir(), "real NovAtel logs not found at {} (set EGI_NOVATEL_DATA)", d.display());
    d
}

pub fn log_path(name: &str) -> PathBuf {
    data_dir().join(name)
}

pub fn read_log(name: &str) -> Vec<u8> {
    let p = log_path(name);
    std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// One record per line of `NAME.decoded.jsonl.gz`.
pub fn reference(name: &str) -> Vec<serde_json::Value> {
    let p = data_dir().join(format!("{name}.decoded.jsonl.gz"));
    let f = std::fs::File::open(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let r = BufReader::new(flate2::read::GzDecoder::new(f));
    r.lines()
        .enumerate()
        .map(|(i, l)| {
            let l = l.unwrap_or_else(|e| panic!("{}: line {}: {e}", p.display(), i + 1));
            serde_json::from_str(&l).unwrap_or_else(|e| panic!("{}: line {}: {e}", p.display(), i + 1))
        })
        .collect()
}

/// Byte ranges `(offset, len)` of the reference's framed messages (not unknown bytes, not
/// responses), in order.
pub fn reference_frames(refs: &[serde_json::Value]) -> Vec<(usize, usize, String)> {
    refs.iter()
        .filter(|r| r["name"] != "UNKNOWN_BYTES" && !r["name"].as_str().unwrap_or("").starts_with("RESPONSE"))
        .map(|r| {
            (
                r["offset"].as_u64().unwrap() as usize,
                r["length"].as_u64().unwrap() as usize,
                r["name"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

/// Recompute the CRC of a binary frame in place (after editing its header or body).
pub fn fix_binary_crc(frame: &mut [u8]) {
    let n = frame.len();
    let crc = egi_novatel::crc::crc32(&frame[..n - 4]);
    frame[n - 4..].copy_from_slice(&crc.to_le_bytes());
}
