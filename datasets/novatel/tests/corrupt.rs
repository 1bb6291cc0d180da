//! Corrupt input: every bad run is reported with its byte offset, every good message around it
//! is kept, and the byte accounting still adds up.

mod common;

use common::*;
use egi_novatel::*;

fn accounting_holds(log: &NovatelLog) {
    let kept: usize = log.messages.iter().map(|m| m.len).sum();
    let dup: usize = log.skipped.iter().filter(|s| s.kind == SkipKind::Duplicate).map(|s| s.len).sum();
    assert_eq!(kept + dup + log.non_message_bytes + log.rejected_bytes, log.total_bytes, "byte accounting");
    let rejected_in_skips: usize = log
        .skipped
        .iter()
        .filter(|s| !matches!(s.kind, SkipKind::NonMessage | SkipKind::Duplicate))
        .map(|s| s.len)
        .sum();
    assert_eq!(rejected_in_skips, log.rejected_bytes, "every rejected byte is in a listed skip");
}

fn offsets(log: &NovatelLog) -> Vec<usize> {
    log.messages.iter().map(|m| m.offset).collect()
}

#[test]
fn truncated_file_keeps_every_complete_message() {
    let bytes = read_log(LOGS[3]);
    let frames = reference_frames(&reference(LOGS[3]));
    // Cut in the middle of frame 1000.
    let (cut_off, cut_len, _) = frames[1000].clone();
    let cut = cut_off + cut_len / 2;
    let log = decode_bytes(&bytes[..cut]);
    assert_eq!(log.messages.len(), 1000, "the 1000 complete frames before the cut");
    assert_eq!(log.truncated, 1);
    assert_eq!(log.crc_failures, 0);
    let s = log.skipped.last().unwrap();
    assert_eq!((s.offset, s.len, s.kind), (cut_off, cut - cut_off, SkipKind::Truncated), "{}", s.reason);
    assert_eq!(log.rejected_bytes, cut - cut_off);
    accounting_holds(&log);
}

#[test]
fn flipped_byte_loses_only_its_own_message() {
    let mut bytes = read_log(LOGS[2]);
    let full = decode_bytes(&bytes);
    let frames = reference_frames(&reference(LOGS[2]));
    for &k in &[1usize, 100, 400] {
        let (off, len, _) = frames[k].clone();
        bytes[off + len / 2] ^= 0x5A;
        let _ = off;
    }
    let log = decode_bytes(&bytes);
    assert_eq!(log.crc_failures, 3);
    assert_eq!(log.messages.len() + log.duplicates, full.messages.len() + full.duplicates - 3);
    let expected: Vec<usize> =
        offsets(&full).into_iter().filter(|o| ![frames[1].0, frames[100].0, frames[400].0].contains(o)).collect();
    assert_eq!(offsets(&log), expected, "every other message kept, at its offset");
    let bad: Vec<(usize, SkipKind)> =
        log.skipped.iter().filter(|s| s.kind != SkipKind::NonMessage).map(|s| (s.offset, s.kind)).collect();
    assert_eq!(
        bad,
        vec![
            (frames[1].0, SkipKind::CrcFailure),
            (frames[100].0, SkipKind::CrcFailure),
            (frames[400].0, SkipKind::CrcFailure)
        ]
    );
    for k in [1usize, 100, 400] {
        let s = log.skipped.iter().find(|s| s.offset == frames[k].0).unwrap();
        assert_eq!(s.len, frames[k].1, "rejected run ends where the next message starts: {}", s.reason);
        assert!(s.reason.contains("CRC mismatch"), "{}", s.reason);
    }
    accounting_holds(&log);
}

#[test]
fn bad_ascii_crc_and_bad_nmea_checksum_are_rejected_with_offsets() {
    let mut bytes = read_log(LOGS[4]);
    let full = decode_bytes(&bytes);
    let frames = reference_frames(&reference(LOGS[4]));
    // Frame 0 is #BESTPOSA: change one CRC digit. Frame 1 is $GPGGA: change its checksum.
    let (a_off, a_len, _) = frames[0].clone();
    let star = a_off + bytes[a_off..a_off + a_len].iter().position(|&c| c == b'*').unwrap();
    bytes[star + 3] = if bytes[star + 3] == b'0' { b'1' } else { b'0' };
    let (n_off, n_len, _) = frames[1].clone();
    let nstar = n_off + bytes[n_off..n_off + n_len].iter().position(|&c| c == b'*').unwrap();
    bytes[nstar + 1] = if bytes[nstar + 1] == b'0' { b'1' } else { b'0' };
    let log = decode_bytes(&bytes);
    assert_eq!(log.crc_failures, 2);
    assert_eq!(log.messages.len(), full.messages.len() - 2);
    assert_eq!(log.count("BESTPOS"), full.count("BESTPOS") - 1);
    assert_eq!(log.count("GPGGA"), full.count("GPGGA") - 1);
    assert_eq!(log.messages[0].offset, frames[2].0, "the GPRMC after the two bad ones is kept");
    let s = &log.skipped[0];
    assert_eq!((s.offset, s.kind), (a_off, SkipKind::CrcFailure), "{}", s.reason);
    assert!(s.reason.contains("BESTPOSA") && s.reason.contains("CRC mismatch"), "{}", s.reason);
    assert!(log.skipped.iter().any(|s| s.offset == n_off && s.reason.contains("NMEA GPGGA")), "{:?}", log.skipped);
    accounting_holds(&log);
}

#[test]
fn garbage_between_messages_is_counted_and_nothing_is_lost() {
    let bytes = read_log(LOGS[0]);
    let full = decode_bytes(&bytes);
    let frames = reference_frames(&reference(LOGS[0]));
    let at = frames[5].0; // between two binary messages
                          // Garbage that contains sync-like fragments: a lone AA 44 12 with a wild length, a '#'
                          // without '*', a '$' without a name, a stray '['.
    let garbage: Vec<u8> = [
        &[0x01u8, 0x02, 0xAA, 0x44, 0x12, 0x1C, 0x2A, 0x00, 0x00, 0x00, 0xFF, 0xFF][..],
        b"#BESTPOSA,COM1 broken",
        b"$$ [x ",
        &[0xAA, 0x44, 0x13, 0x05],
    ]
    .concat();
    let mut corrupt = bytes[..at].to_vec();
    corrupt.extend_from_slice(&garbage);
    corrupt.extend_from_slice(&bytes[at..]);
    let log = decode_bytes(&corrupt);
    assert_eq!(log.counts, full.counts, "every message kept");
    assert_eq!(log.rejected_bytes, garbage.len());
    let bad: Vec<&Skip> = log.skipped.iter().filter(|s| s.kind != SkipKind::NonMessage).collect();
    // The garbage is reported as contiguous skips tiling exactly its bytes; the fake long
    // binary header (length 0xFFFF runs past the end) and the fake short binary frame get
    // their own items.
    assert_eq!(bad[0].offset, at, "{bad:#?}");
    for w in bad.windows(2) {
        assert_eq!(w[0].offset + w[0].len, w[1].offset, "{bad:#?}");
    }
    assert_eq!(bad.iter().map(|s| s.len).sum::<usize>(), garbage.len());
    let kinds: Vec<SkipKind> = bad.iter().map(|s| s.kind).collect();
    assert_eq!(kinds, vec![SkipKind::Garbage, SkipKind::Truncated, SkipKind::CrcFailure], "{bad:#?}");
    assert_eq!(bad[1].offset, at + 2);
    // The messages after the garbage sit `garbage.len()` further on.
    let shifted: Vec<usize> = offsets(&full).into_iter().map(|o| if o >= at { o + garbage.len() } else { o }).collect();
    assert_eq!(offsets(&log), shifted);
    accounting_holds(&log);
}

#[test]
fn corrupted_length_field_does_not_swallow_following_messages() {
    let mut bytes = read_log(LOGS[3]);
    let full = decode_bytes(&bytes);
    let frames = reference_frames(&reference(LOGS[3]));
    let (off, _, _) = frames[10].clone();
    // A long-binary message length of 60000: the frame then spans ~650 following messages.
    bytes[off + 8] = 0x60;
    bytes[off + 9] = 0xEA;
    let log = decode_bytes(&bytes);
    assert_eq!(log.messages.len(), full.messages.len() - 1);
    assert_eq!(log.crc_failures, 1);
    assert_eq!(log.skipped.iter().filter(|s| s.kind != SkipKind::NonMessage).count(), 1, "{:#?}", log.skipped);
    accounting_holds(&log);
}

#[test]
fn duplicates_are_kept_once_and_reported() {
    let bytes = read_log(LOGS[3]);
    let full = decode_bytes(&bytes);
    let frames = reference_frames(&reference(LOGS[3]));
    let (off, len, name) = frames[20].clone();
    let mut dup = bytes[..off + len].to_vec();
    dup.extend_from_slice(&bytes[off..off + len]); // the same message twice in a row
    dup.extend_from_slice(&bytes[off + len..]);
    let log = decode_bytes(&dup);
    assert_eq!(log.counts, full.counts);
    assert_eq!(log.duplicates, full.duplicates + 1);
    assert_eq!(log.duplicate_counts.get(&name), Some(&1));
    let s = log.skipped.iter().find(|s| s.kind == SkipKind::Duplicate).unwrap();
    assert_eq!((s.offset, s.len), (off + len, len));
    assert!(s.reason.contains(&format!("byte {off}")), "{}", s.reason);
    // Same stamp, different payload: not a duplicate.
    let mut other = bytes[off..off + len].to_vec();
    other[28 + 20] ^= 1;
    fix_binary_crc(&mut other);
    let mut two = bytes[..off + len].to_vec();
    two.extend_from_slice(&other);
    two.extend_from_slice(&bytes[off + len..]);
    let log2 = decode_bytes(&two);
    assert_eq!(log2.count(&name), full.count(&name) + 1);
    assert_eq!(log2.duplicates, full.duplicates);
    accounting_holds(&log);
}

#[test]
fn gps_week_rollover_inside_a_log_gives_continuous_time() {
    // Re-stamp INSPVAS frames of ins2.gps (short binary: week at 6, ms at 8; body week at 0,
    // seconds at 4) across the end of week 2100.
    let bytes = read_log(LOGS[2]);
    let frames: Vec<(usize, usize, String)> =
        reference_frames(&reference(LOGS[2])).into_iter().filter(|f| f.2 == "INSPVAS").collect();
    let mut stream = Vec::new();
    let start_ms: u64 = 604_800_000 - 300; // 0.3 s before the rollover, 10 Hz
    for (k, (off, len, _)) in frames.iter().take(6).enumerate() {
        let mut f = bytes[*off..off + len].to_vec();
        let t_ms = start_ms + 100 * k as u64;
        let (week, ms) = (2100 + (t_ms / 604_800_000) as u16, (t_ms % 604_800_000) as u32);
        f[6..8].copy_from_slice(&week.to_le_bytes());
        f[8..12].copy_from_slice(&ms.to_le_bytes());
        f[12..16].copy_from_slice(&(week as u32).to_le_bytes());
        f[16..24].copy_from_slice(&(ms as f64 / 1000.0).to_le_bytes());
        fix_binary_crc(&mut f);
        stream.extend_from_slice(&f);
    }
    let log = decode_bytes(&stream);
    assert_eq!(log.count("INSPVAS"), 6);
    let weeks: Vec<u16> = log.messages.iter().map(|m| m.header.week).collect();
    assert_eq!(weeks, vec![2100, 2100, 2100, 2101, 2101, 2101]);
    assert_eq!(log.first_gps_time.unwrap().week, 2100);
    assert_eq!(log.last_gps_time, Some(GpsTime { week: 2101, ms: 200 }));
    let nav = log.nav_states(NavSource::Inspva);
    assert_eq!(nav.items.len(), 6);
    for w in nav.items.windows(2) {
        let dt = w[1].t_s - w[0].t_s;
        assert!((dt - 0.1).abs() < 1e-6, "continuous time step {dt}");
    }
}

#[test]
fn truncated_ascii_and_nmea_at_the_end() {
    let bytes = read_log(LOGS[4]);
    let frames = reference_frames(&reference(LOGS[4]));
    for k in [3usize, 4] {
        let (off, len, _) = frames[k].clone();
        let cut = off + len - 6; // inside the CRC / checksum
        let log = decode_bytes(&bytes[..cut]);
        assert_eq!(log.messages.len(), k);
        let s = log.skipped.last().unwrap();
        assert_eq!((s.offset, s.len, s.kind), (off, cut - off, SkipKind::Truncated), "{}", s.reason);
        accounting_holds(&log);
    }
}

#[test]
fn read_file_names_the_file() {
    let missing = std::path::Path::new("/nonexistent/dir/log.gps");
    let e = read_file(missing).unwrap_err();
    assert!(e.to_string().contains("/nonexistent/dir/log.gps"), "{e}");
    let mut log = read_file(&log_path(LOGS[0])).unwrap();
    let s = log.skipped[0].clone();
    let text = log.describe_skip(&s);
    assert!(text.contains("bestpos.gps") && text.contains("byte 0"), "{text}");
    log.source = None;
    assert!(log.describe_skip(&s).starts_with("<bytes>"));
}

#[test]
fn empty_and_tiny_inputs() {
    for input in [&b""[..], b"\xAA", b"\xAA\x44", b"\xAA\x44\x12", b"#", b"$", b"<", b"[", b"%B"] {
        let log = decode_bytes(input);
        assert!(log.messages.is_empty());
        accounting_holds(&log);
    }
}
