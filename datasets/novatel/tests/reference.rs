//! Every real log against NovAtel's own decoder (novatel-edie 2.10.11): message counts, framing
//! (offset, length, encoding), header time, and every field of every message.

mod common;

use common::*;
use egi_novatel::*;
use serde_json::Value;
use std::collections::{BTreeMap, HashMap};

/// NovAtel's decoder names a few fields differently depending on the message definition
/// version the header's definition CRC selects; these are the same bytes.
fn alias(key: &str) -> &str {
    match key {
        "char_as_int" => "measurement_source",
        "gal_signals" => "gal_and_bds_mask",
        k => k,
    }
}

/// Enum fields: the reference prints the number, this crate the NovAtel name.
fn enum_value(field: &str, name: &str) -> Option<u64> {
    let v = match field {
        "solution_status" | "status" => SolutionStatus::from_name(name)?.0 as u64,
        "position_type" | "type" => PositionType::from_name(name)?.0 as u64,
        "ins_solution_status" => InsStatus::from_name(name)?.0 as u64,
        "datum_id" => Datum::from_name(name)?.0 as u64,
        "imu_type" => ImuType::from_name(name)?.0 as u64,
        "clock_model_status" => ClockStatus::from_name(name)?.0 as u64,
        "utc_time_status" => UtcStatus::from_name(name)?.0 as u64,
        "alignment_mode" => AlignmentMode::from_name(name)?.0 as u64,
        _ => return None,
    };
    Some(v)
}

fn same(field: &str, mine: &Value, theirs: &Value, path: &str, errors: &mut Vec<String>) {
    match (mine, theirs) {
        (Value::Number(a), Value::Number(b)) => {
            // Exact: f64 fields must be bit-equal, f32 fields are carried as f32 and widened
            // exactly (as NovAtel's decoder does), ints are ints.
            let ok = match (a.as_i64(), b.as_i64()) {
                (Some(x), Some(y)) => x == y,
                _ => a.as_f64().unwrap() == b.as_f64().unwrap(),
            };
            if !ok {
                errors.push(format!("{path}: {a} != reference {b}"));
            }
        }
        (Value::String(s), Value::Number(b)) => match enum_value(field, s) {
            Some(v) if Some(v) == b.as_u64() => {}
            _ => errors.push(format!("{path}: enum {s} != reference {b}")),
        },
        (Value::Array(a), Value::Array(b)) => {
            if a.len() != b.len() {
                errors.push(format!("{path}: {} elements != reference {}", a.len(), b.len()));
                return;
            }
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                same(field, x, y, &format!("{path}[{i}]"), errors);
            }
        }
        (Value::Object(a), Value::Object(b)) => {
            for (k, y) in b {
                let k2 = alias(k);
                match a.get(k2) {
                    Some(x) => same(k2, x, y, &format!("{path}.{k}"), errors),
                    None => errors.push(format!("{path}: field {k} missing")),
                }
            }
            let theirs: Vec<&str> = b.keys().map(|k| alias(k)).collect();
            for k in a.keys() {
                if !theirs.contains(&k.as_str()) {
                    errors.push(format!("{path}: extra field {k}"));
                }
            }
        }
        (a, b) if a == b => {}
        (a, b) => errors.push(format!("{path}: {a} != reference {b}")),
    }
}

fn check_log(name: &str) {
    let log = read_file(&log_path(name)).unwrap();
    let refs = reference(name);
    let mut errors = Vec::new();

    // Counts by name, whatever the encoding; duplicates are kept once here, the reference
    // keeps every copy.
    let mut ref_counts: BTreeMap<String, usize> = BTreeMap::new();
    let mut ref_responses: BTreeMap<String, usize> = BTreeMap::new();
    let mut ref_unknown_bytes = 0;
    let mut ref_response_bytes = 0;
    for r in &refs {
        let n = r["name"].as_str().unwrap();
        let len = r["length"].as_u64().unwrap() as usize;
        if n == "UNKNOWN_BYTES" {
            ref_unknown_bytes += len;
        } else if let Some(resp) = n.strip_prefix("RESPONSE<") {
            *ref_responses.entry(resp.to_string()).or_default() += 1;
            ref_response_bytes += len;
        } else if n == "NMEA" {
            let text = r["text"].as_str().unwrap();
            let sentence = text[1..].split([',', '*']).next().unwrap();
            *ref_counts.entry(sentence.to_string()).or_default() += 1;
        } else {
            *ref_counts.entry(n.to_string()).or_default() += 1;
        }
    }
    let mut mine = log.counts.clone();
    for (k, v) in &log.duplicate_counts {
        *mine.entry(k.clone()).or_default() += v;
    }
    assert_eq!(mine, ref_counts, "{name}: message counts (kept + duplicates)");
    assert_eq!(log.responses, ref_responses, "{name}: receiver responses");
    assert_eq!(log.crc_failures, 0, "{name}");
    assert_eq!(log.rejected_bytes, 0, "{name}: {:?}", log.skipped);
    assert_eq!(log.non_message_bytes, ref_unknown_bytes + ref_response_bytes, "{name}: non-message bytes");
    let kept: usize = log.messages.iter().map(|m| m.len).sum();
    let dup: usize = log.skipped.iter().filter(|s| s.kind == SkipKind::Duplicate).map(|s| s.len).sum();
    assert_eq!(kept + dup + log.non_message_bytes + log.rejected_bytes, log.total_bytes, "{name}: byte accounting");

    // Each of the reference's unknown-byte runs and responses is one non-message item here,
    // at the same offset with the same length.
    for r in refs.iter().filter(|r| r["name"] == "UNKNOWN_BYTES" || r["name"].as_str().unwrap().starts_with("RESPONSE"))
    {
        let (off, len) = (r["offset"].as_u64().unwrap() as usize, r["length"].as_u64().unwrap() as usize);
        assert!(
            log.skipped.iter().any(|s| s.kind == SkipKind::NonMessage && s.offset == off && s.len == len),
            "{name}: reference {} at {off}+{len} not a non-message item here: {:?}",
            r["name"],
            log.skipped
        );
    }

    // First/last GPS time over stamped messages.
    let times: Vec<(u64, u64)> = refs
        .iter()
        .filter(|r| r.get("format").is_some() && r["week"].as_u64().unwrap_or(0) > 0)
        .map(|r| (r["week"].as_u64().unwrap(), r["ms"].as_f64().unwrap() as u64))
        .collect();
    let first = times.iter().min().unwrap();
    let last = times.iter().max().unwrap();
    let f = log.first_gps_time.unwrap();
    let l = log.last_gps_time.unwrap();
    assert_eq!((f.week as u64, f.ms as u64), *first, "{name}: first GPS time");
    assert_eq!((l.week as u64, l.ms as u64), *last, "{name}: last GPS time");

    // Every framed item, field by field.
    let by_offset: HashMap<usize, &Message> = log.messages.iter().map(|m| (m.offset, m)).collect();
    let dup_offsets: Vec<usize> =
        log.skipped.iter().filter(|s| s.kind == SkipKind::Duplicate).map(|s| s.offset).collect();
    let mut fields_checked = 0usize;
    for r in &refs {
        let n = r["name"].as_str().unwrap();
        if n == "UNKNOWN_BYTES" || n.starts_with("RESPONSE") {
            continue;
        }
        let off = r["offset"].as_u64().unwrap() as usize;
        let len = r["length"].as_u64().unwrap() as usize;
        let Some(m) = by_offset.get(&off) else {
            if !dup_offsets.contains(&off) {
                errors.push(format!("{name}: {n} at byte {off} not decoded"));
            }
            continue;
        };
        if m.len != len {
            errors.push(format!("{name}: {n} at {off}: length {} != {len}", m.len));
        }
        if n == "NMEA" {
            let text = r["text"].as_str().unwrap();
            let sentence = text[1..].split([',', '*']).next().unwrap();
            if m.name != sentence || m.encoding != Encoding::Nmea {
                errors.push(format!("{name}: NMEA at {off}: {} {:?}", m.name, m.encoding));
            }
            continue;
        }
        if m.name != n {
            errors.push(format!("{name}: at {off}: name {} != {n}", m.name));
        }
        if m.encoding.name() != r["format"].as_str().unwrap() {
            errors.push(format!("{name}: {n} at {off}: encoding {} != {}", m.encoding.name(), r["format"]));
        }
        if m.header.week as u64 != r["week"].as_u64().unwrap() || m.header.ms as f64 != r["ms"].as_f64().unwrap() {
            errors.push(format!(
                "{name}: {n} at {off}: time {} {} != {} {}",
                m.header.week, m.header.ms, r["week"], r["ms"]
            ));
        }
        let body = serde_json::to_value(&m.body).unwrap();
        if matches!(m.body, Body::NotDecoded) {
            continue; // BESTUTM, PSRDOP2: counted only
        }
        let theirs = &r["fields"];
        fields_checked += theirs.as_object().map_or(0, |o| o.len());
        same("", &body, theirs, &format!("{name}: {n}@{off}"), &mut errors);
    }
    assert!(errors.is_empty(), "{} mismatches, first: {:#?}", errors.len(), &errors[..errors.len().min(20)]);
    assert!(fields_checked > 0, "{name}: no fields compared");
    eprintln!("{name}: {} messages, {fields_checked} fields equal to the reference", log.messages.len());
}

#[test]
fn bestpos_gps_matches_reference() {
    check_log(LOGS[0]);
}

#[test]
fn ins1_gps_matches_reference() {
    check_log(LOGS[1]);
}

#[test]
fn ins2_gps_matches_reference() {
    check_log(LOGS[2]);
}

#[test]
fn propak6_span_matches_reference() {
    check_log(LOGS[3]);
}

#[test]
fn swri_ascii_nmea_matches_reference() {
    check_log(LOGS[4]);
}
