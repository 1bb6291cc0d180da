//! MCAP drive files: exact round trip, errors with file and byte offset on corrupt input.

use std::path::PathBuf;

use egi_datasets::mcap_drive::{
    read_drive_mcap, read_drive_mcap_bytes, read_drive_mcap_bytes_lenient, write_drive_mcap, McapDriveError,
};
use egi_datasets::sim::{simulate, SimSpec};
use egi_datasets::Drive;
use proptest::prelude::*;

fn tmp(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("egi-mcap-tests");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(format!("{}-{name}", std::process::id()))
}

fn short_drive(seconds: f64) -> Drive {
    let mut spec = SimSpec::preset("default");
    spec.duration_override_s = Some(seconds);
    simulate(&spec).unwrap()
}

fn bytes_of(d: &Drive, name: &str) -> (Vec<u8>, PathBuf) {
    let p = tmp(name);
    write_drive_mcap(d, &p).unwrap();
    (std::fs::read(&p).unwrap(), p)
}

#[test]
fn simulated_drive_round_trips_exactly() {
    let d = short_drive(90.0);
    assert!(d.reference_imu.is_some() && d.imu_true_t_s.is_some() && d.meta.sim.is_some());
    let p = tmp("roundtrip.mcap");
    write_drive_mcap(&d, &p).unwrap();
    let size = std::fs::metadata(&p).unwrap().len();
    eprintln!(
        "90 s drive: {} IMU, {} reference, {} truth, {} fixes -> {size} bytes",
        d.imu.len(),
        d.reference_imu.as_ref().unwrap().samples.len(),
        d.truth.len(),
        d.gnss.len()
    );
    let back = read_drive_mcap(&p).unwrap();
    assert!(back == d, "round trip differs");
    // bit-exact, including the metadata's floats
    assert_eq!(serde_json::to_string(&back.meta).unwrap(), serde_json::to_string(&d.meta).unwrap());
    let bits = |d: &Drive| d.imu.iter().map(|s| s.dvel_m_s[2].to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&back), bits(&d));
}

/// Other MCAP tools read the file: the `mcap` crate's own stream sees every channel, and the
/// NavSatFix viewer copies decode to the fixes.
#[test]
fn files_open_in_the_mcap_crate_with_navsatfix_copies() {
    let d = short_drive(20.0);
    let (b, _) = bytes_of(&d, "interop.mcap");
    let mut topics = std::collections::BTreeMap::<String, usize>::new();
    let mut fixes = Vec::new();
    for m in mcap::MessageStream::new(&b).unwrap() {
        let m = m.unwrap();
        *topics.entry(m.channel.topic.clone()).or_default() += 1;
        if m.channel.topic == "/gnss/fix" {
            assert_eq!(m.channel.schema.as_ref().unwrap().name, "sensor_msgs/msg/NavSatFix");
            let p = &m.data[4..];
            let sec = i32::from_le_bytes(p[0..4].try_into().unwrap());
            let slen = u32::from_le_bytes(p[8..12].try_into().unwrap()) as usize;
            let mut o = 12 + slen + 1; // string, then int8 status
            o += o % 2; // uint16 service
            o += 2;
            o = o.div_ceil(8) * 8;
            let lat = f64::from_le_bytes(p[o..o + 8].try_into().unwrap());
            fixes.push((sec, lat));
        }
    }
    eprintln!("topics: {topics:?}");
    assert_eq!(topics["/imu"], d.imu.len());
    assert_eq!(topics["/truth"], d.truth.len());
    assert_eq!(topics["/gnss/fix"], d.gnss.len());
    assert!((topics["/truth/fix"] as f64 - 20.0 * 10.0).abs() <= 2.0);
    for ((sec, lat), f) in fixes.iter().zip(&d.gnss) {
        assert_eq!(*sec as f64, f.t_s.floor());
        assert!((lat - f.lat_rad.to_degrees()).abs() < 1e-12);
    }
}

#[test]
fn a_drive_without_optional_parts_round_trips() {
    let mut d = short_drive(5.0);
    d.imu_true_t_s = None;
    d.reference_imu = None;
    d.meta.sim = None;
    let p = tmp("plain.mcap");
    write_drive_mcap(&d, &p).unwrap();
    assert!(read_drive_mcap(&p).unwrap() == d);
    // inconsistent drives are refused by the writer
    d.imu_true_t_s = Some(vec![0.0; 3]);
    assert!(matches!(write_drive_mcap(&d, tmp("bad.mcap")), Err(McapDriveError::Invalid { .. })));
}

#[test]
fn truncated_files_give_errors_with_file_and_offset() {
    let (b, _) = bytes_of(&short_drive(10.0), "trunc.mcap");
    for cut in [0, 3, 8, 12, 100, b.len() / 3, b.len() / 2, b.len() - 30, b.len() - 9, b.len() - 1] {
        let e = read_drive_mcap_bytes(&b[..cut], "drive.mcap").unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("drive.mcap: byte "), "cut {cut}: {msg}");
        if let McapDriveError::Corrupt { offset, .. } = e {
            assert!(offset as usize <= cut, "cut {cut}: offset {offset}");
        } else {
            panic!("cut {cut}: {msg}");
        }
    }
}

#[test]
fn every_flipped_byte_is_detected() {
    let (b, _) = bytes_of(&short_drive(10.0), "flip.mcap");
    let n = b.len();
    let mut seen_offsets = std::collections::BTreeSet::new();
    for k in 0..200 {
        let at = (k * 7919 + 13) % n;
        let mut c = b.clone();
        c[at] ^= 1 << (k % 8);
        match read_drive_mcap_bytes(&c, "drive.mcap") {
            Ok(_) => panic!("flip at byte {at} of {n} not detected"),
            Err(e) => {
                let msg = e.to_string();
                assert!(msg.starts_with("drive.mcap"), "{msg}");
                if let McapDriveError::Corrupt { offset, .. } = e {
                    seen_offsets.insert(offset);
                }
            }
        }
    }
    assert!(seen_offsets.len() > 3, "errors name several distinct offsets: {seen_offsets:?}");
}

/// Lenient reading keeps the good records and reports what it skipped, with offsets.
#[test]
fn lenient_read_keeps_good_records_and_counts_the_skipped() {
    let d = short_drive(30.0);
    let (b, _) = bytes_of(&d, "lenient.mcap");
    let same_as_original = |k: &Drive| {
        // every kept IMU sample is the original one with the same true time
        let orig: std::collections::HashMap<u64, _> =
            d.imu.iter().zip(d.imu_true_t_s.as_ref().unwrap()).map(|(s, t)| (t.to_bits(), *s)).collect();
        k.imu.iter().zip(k.imu_true_t_s.as_ref().unwrap()).all(|(s, t)| orig.get(&t.to_bits()) == Some(s))
    };
    // a flipped byte in the middle of the second chunk: that chunk lost, the rest kept
    let mut chunks = Vec::new();
    let mut pos = 8;
    while pos + 9 <= b.len() {
        let len = u64::from_le_bytes(b[pos + 1..pos + 9].try_into().unwrap()) as usize;
        if b[pos] == 0x06 {
            chunks.push((pos, len));
        }
        if b[pos] == 0x02 {
            break; // footer
        }
        pos += 9 + len;
    }
    assert!(chunks.len() >= 3, "{chunks:?}");
    let mut c = b.clone();
    c[chunks[1].0 + 9 + chunks[1].1 / 2] ^= 0x10;
    assert!(read_drive_mcap_bytes(&c, "l.mcap").is_err());
    let (k, rep) = read_drive_mcap_bytes_lenient(&c, "l.mcap").unwrap();
    eprintln!(
        "flip: kept {} of {} IMU, report {:?}",
        k.imu.len(),
        d.imu.len(),
        rep.problems.iter().map(|p| (p.offset, p.msg.clone())).collect::<Vec<_>>()
    );
    assert_eq!(rep.chunks_skipped, 1);
    assert!(
        rep.problems[0].offset == Some(chunks[1].0 as u64) && rep.problems[0].msg.contains("chunk"),
        "{:?}",
        rep.problems
    );
    let lost = (d.imu.len() - k.imu.len())
        + (d.truth.len() - k.truth.len())
        + (d.gnss.len() - k.gnss.len())
        + (d.reference_imu.as_ref().unwrap().samples.len() - k.reference_imu.as_ref().unwrap().samples.len());
    assert!(lost > 0 && rep.messages_missing as usize >= lost / 2, "lost {lost}, report {}", rep.messages_missing);
    assert!(same_as_original(&k));
    // truncated: the prefix is kept
    let (k, rep) = read_drive_mcap_bytes_lenient(&b[..b.len() * 6 / 10], "l.mcap").unwrap_or_else(|e| panic!("{e}"));
    eprintln!("truncated at 60 %: kept {} of {} IMU; {} problems", k.imu.len(), d.imu.len(), rep.problems.len());
    assert!(rep.problems.iter().any(|p| p.msg.contains("truncated")));
    assert!(same_as_original(&k));
}

#[test]
fn other_files_are_refused_clearly() {
    let e = read_drive_mcap("/nonexistent/drive.mcap").unwrap_err();
    assert!(e.to_string().starts_with("/nonexistent/drive.mcap"), "{e}");
    let e = read_drive_mcap_bytes(b"hello world, not mcap", "x.mcap").unwrap_err();
    assert!(e.to_string().contains("byte 0"), "{e}");
}

proptest! {
    // EGI_FUZZ_CASES=N runs N cases (default 300); see docs/simulator.md for the long runs.
    #![proptest_config(ProptestConfig {
        cases: std::env::var("EGI_FUZZ_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(300),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]
    /// Arbitrary damage (flips, truncation, inserted or deleted runs): never a panic (strict,
    /// lenient and ROS 2 readers), and a file the strict reader accepts is the original drive.
    #[test]
    fn mutated_files_never_panic(
        flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..6),
        cut in proptest::option::of(any::<usize>()),
        insert in proptest::option::of((any::<usize>(), proptest::collection::vec(any::<u8>(), 1..40))),
        delete in proptest::option::of((any::<usize>(), 1usize..64)),
    ) {
        use std::sync::OnceLock;
        static ORIG: OnceLock<(Drive, Vec<u8>)> = OnceLock::new();
        let (drive, bytes) = ORIG.get_or_init(|| {
            let d = short_drive(4.0);
            let (b, _) = bytes_of(&d, "prop.mcap");
            (d, b)
        });
        let mut c = bytes.clone();
        for (at, x) in flips {
            let i = at % c.len();
            c[i] ^= x;
        }
        if let Some((at, run)) = insert {
            let i = at % (c.len() + 1);
            c.splice(i..i, run);
        }
        if let Some((at, n)) = delete {
            let i = at % c.len();
            let j = (i + n).min(c.len());
            c.drain(i..j);
        }
        if let Some(k) = cut {
            c.truncate(k % (c.len() + 1));
        }
        match read_drive_mcap_bytes(&c, "p.mcap") {
            Ok(d) => prop_assert!(&d == drive, "damaged file read as a different drive"),
            Err(e) => prop_assert!(e.to_string().starts_with("p.mcap")),
        }
        if let Ok((d, rep)) = read_drive_mcap_bytes_lenient(&c, "p.mcap") {
            prop_assert!(d.imu.len() <= drive.imu.len() || !rep.problems.is_empty());
        }
        let _ = egi_datasets::mcap_drive::read_ros2_mcap_bytes(&c, "p.mcap");
    }
}

/// A ROS 2 recording (sensor_msgs/Imu in FLU rates, sensor_msgs/NavSatFix) reads as a drive.
#[test]
fn ros2_imu_and_navsatfix_recordings_read_as_drives() {
    use egi_datasets::mcap_drive::read_ros2_mcap;
    let d = short_drive(20.0);
    let header = |t: f64, frame: &str| {
        let mut b = vec![0u8, 1, 0, 0];
        let sec = t.floor();
        b.extend_from_slice(&(sec as i32).to_le_bytes());
        b.extend_from_slice(&(((t - sec) * 1e9).round() as u32).to_le_bytes());
        b.extend_from_slice(&((frame.len() + 1) as u32).to_le_bytes());
        b.extend_from_slice(frame.as_bytes());
        b.push(0);
        b
    };
    let pad = |b: &mut Vec<u8>, n: usize| {
        while !(b.len() - 4).is_multiple_of(n) {
            b.push(0);
        }
    };
    let f64s = |b: &mut Vec<u8>, xs: &[f64]| xs.iter().for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
    // ROS time stamps have ns resolution: use stamps on a 5 ms grid so dt is exact
    let t0 = d.imu[0].t_s.floor();
    let p = tmp("ros2.mcap");
    {
        let f = std::io::BufWriter::new(std::fs::File::create(&p).unwrap());
        // lz4 chunks, as rosbag2 may write them
        let mut w = mcap::WriteOptions::new().compression(Some(mcap::Compression::Lz4)).create(f).unwrap();
        let s_imu = w.add_schema("sensor_msgs/msg/Imu", "ros2msg", b"(definition omitted in test)").unwrap();
        let s_fix = w.add_schema("sensor_msgs/msg/NavSatFix", "ros2msg", b"(definition omitted in test)").unwrap();
        let none = std::collections::BTreeMap::new();
        let c_imu = w.add_channel(s_imu, "/imu/data", "cdr", &none).unwrap();
        let c_fix = w.add_channel(s_fix, "/gps/fix", "cdr", &none).unwrap();
        for (k, s) in d.imu.iter().enumerate() {
            let t = t0 + 0.005 * (k + 1) as f64;
            let mut b = header(t, "imu_link");
            pad(&mut b, 8);
            f64s(&mut b, &[0.0, 0.0, 0.0, 1.0]);
            f64s(&mut b, &[0.0; 9]);
            // FRD increments → FLU rates
            let r = |v: [f64; 3]| [v[0] / 0.005, -v[1] / 0.005, -v[2] / 0.005];
            f64s(&mut b, &r(s.dtheta_rad));
            f64s(&mut b, &[0.0; 9]);
            f64s(&mut b, &r(s.dvel_m_s));
            f64s(&mut b, &[0.0; 9]);
            let h = mcap::records::MessageHeader {
                channel_id: c_imu,
                sequence: k as u32,
                log_time: (t * 1e9) as u64,
                publish_time: (t * 1e9) as u64,
            };
            w.write_to_known_channel(&h, &b).unwrap();
        }
        for (k, g) in d.gnss.iter().enumerate() {
            let mut b = header(g.t_s, "gps");
            b.push(if k == 3 { 0xff } else { 2 }); // one epoch without a fix
            pad(&mut b, 2);
            b.extend_from_slice(&1u16.to_le_bytes());
            pad(&mut b, 8);
            f64s(&mut b, &[g.lat_rad.to_degrees(), g.lon_rad.to_degrees(), g.h_m]);
            let [n, e, dd] = g.std_ned_m;
            f64s(&mut b, &[e * e, 0.0, 0.0, 0.0, n * n, 0.0, 0.0, 0.0, dd * dd]);
            b.push(2);
            let h = mcap::records::MessageHeader {
                channel_id: c_fix,
                sequence: k as u32,
                log_time: (g.t_s * 1e9) as u64,
                publish_time: (g.t_s * 1e9) as u64,
            };
            w.write_to_known_channel(&h, &b).unwrap();
        }
        w.finish().unwrap();
    }
    let (r, rep) = read_ros2_mcap(&p).unwrap();
    eprintln!(
        "ros2: {} IMU, {} fixes, rate {:.1} Hz, report {:?}",
        r.imu.len(),
        r.gnss.len(),
        r.meta.imu_rate_hz,
        rep.problems
    );
    // the first sample has no interval; the others come back as the original increments
    assert_eq!(r.imu.len(), d.imu.len() - 1);
    assert!((r.meta.imu_rate_hz - 200.0).abs() < 1e-3);
    for (a, b) in r.imu.iter().zip(&d.imu[1..]) {
        for i in 0..3 {
            assert!((a.dtheta_rad[i] - b.dtheta_rad[i]).abs() < 1e-12 * (1.0 + b.dtheta_rad[i].abs()) + 1e-15);
            assert!((a.dvel_m_s[i] - b.dvel_m_s[i]).abs() < 1e-9);
        }
    }
    assert_eq!(r.gnss.len(), d.gnss.len() - 1);
    assert!(rep.problems.iter().any(|p| p.msg.contains("without a fix")));
    let g = &r.gnss[5];
    let o = d.gnss.iter().find(|x| (x.t_s - g.t_s).abs() < 1e-6).unwrap();
    assert!((g.lat_rad - o.lat_rad).abs() < 1e-15 && (g.h_m - o.h_m).abs() < 1e-12);
    for i in 0..3 {
        assert!((g.std_ned_m[i] - o.std_ned_m[i]).abs() < 1e-12);
    }
    assert_eq!(g.solution, o.solution);
    // our own drive files are ROS-readable too (the NavSatFix copies), without an IMU topic
    let (b, _) = bytes_of(&d, "own-as-ros.mcap");
    let (r2, rep2) = egi_datasets::mcap_drive::read_ros2_mcap_bytes(&b, "own.mcap").unwrap();
    assert_eq!(r2.gnss.len(), d.gnss.len());
    assert!(rep2.problems.iter().any(|p| p.msg.contains("no sensor_msgs/msg/Imu")));
}
