//! Benchmark: decode a 1-hour SPAN-like log built in memory from real frames.
//!
//! `cargo run --release -p egi-novatel --example bench_span [-- --write PATH]`
//!
//! CORRIMUDATA at 200 Hz and INSPVAX at 10 Hz (long binary frames of the ProPak6 log, cycled
//! in order), BESTPOS at 1 Hz (the long binary BESTPOS of bestpos.gps), all re-stamped with
//! shifted times (header week/ms, and CORRIMUDATA's own week/seconds) and their CRCs
//! recomputed. Decoding is timed over several runs; conversions are timed separately.

use egi_novatel::*;
use std::path::PathBuf;
use std::time::Instant;

fn data_dir() -> PathBuf {
    std::env::var("EGI_NOVATEL_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|_| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/datasets/novatel"))
}

fn frames(log: &NovatelLog, bytes: &[u8], name: &str) -> Vec<Vec<u8>> {
    log.by_name(name)
        .filter(|m| m.encoding == Encoding::Binary)
        .map(|m| bytes[m.offset..m.offset + m.len].to_vec())
        .collect()
}

fn restamp(f: &mut [u8], t_ms: u64, body_time: bool) {
    let week = (t_ms / 604_800_000) as u16;
    let ms = (t_ms % 604_800_000) as u32;
    f[14..16].copy_from_slice(&week.to_le_bytes());
    f[16..20].copy_from_slice(&ms.to_le_bytes());
    if body_time {
        f[28..32].copy_from_slice(&(week as u32).to_le_bytes());
        f[32..40].copy_from_slice(&(ms as f64 / 1000.0).to_le_bytes());
    }
    let n = f.len();
    let crc = crc::crc32(&f[..n - 4]);
    f[n - 4..].copy_from_slice(&crc.to_le_bytes());
}

fn main() {
    let write_to = std::env::args().skip_while(|a| a != "--write").nth(1);
    let dir = data_dir();
    let span_bytes = std::fs::read(dir.join("span_driver_propak6/propak6-span-fix.stream.bin")).expect("ProPak6 log");
    let oem7_bytes = std::fs::read(dir.join("oem7_driver/bestpos.gps")).expect("bestpos.gps");
    let span = decode_bytes(&span_bytes);
    let oem7 = decode_bytes(&oem7_bytes);
    let imu = frames(&span, &span_bytes, "CORRIMUDATA");
    let pva = frames(&span, &span_bytes, "INSPVAX");
    let pos = frames(&oem7, &oem7_bytes, "BESTPOS");
    assert!(!imu.is_empty() && !pva.is_empty() && !pos.is_empty());

    // One hour from week 1816, 247694 s; 5 ms steps.
    let t0_ms: u64 = 1816 * 604_800_000 + 247_694_000;
    let steps = 3600 * 200;
    let mut stream = Vec::with_capacity(steps * 92 + 36_000 * 158 + 3600 * 104);
    let (mut ki, mut kp, mut kb) = (0, 0, 0);
    let t_build = Instant::now();
    for s in 0..steps {
        let t = t0_ms + 5 * s as u64;
        let mut f = imu[ki % imu.len()].clone();
        ki += 1;
        restamp(&mut f, t, true);
        stream.extend_from_slice(&f);
        if s % 20 == 0 {
            let mut f = pva[kp % pva.len()].clone();
            kp += 1;
            restamp(&mut f, t, false);
            stream.extend_from_slice(&f);
        }
        if s % 200 == 0 {
            let mut f = pos[kb % pos.len()].clone();
            kb += 1;
            restamp(&mut f, t, false);
            stream.extend_from_slice(&f);
        }
    }
    let build_s = t_build.elapsed().as_secs_f64();
    if let Some(p) = &write_to {
        std::fs::write(p, &stream).expect("write");
        println!("wrote {p}");
    }

    let mut times = Vec::new();
    let mut log = None;
    for _ in 0..5 {
        let t = Instant::now();
        let l = decode_bytes(&stream);
        times.push(t.elapsed().as_secs_f64());
        log = Some(l);
    }
    let log = log.unwrap();
    assert_eq!(log.count("CORRIMUDATA"), steps);
    assert_eq!(log.count("INSPVAX"), steps / 20);
    assert_eq!(log.count("BESTPOS"), steps / 200);
    assert_eq!((log.rejected_bytes, log.crc_failures, log.duplicates), (0, 0, 0));
    times.sort_by(f64::total_cmp);

    let t = Instant::now();
    let imu_s = log.corrected_imu(CorrImuSource::CorrImuData, Some(200.0)).unwrap();
    let nav = log.nav_states(NavSource::Inspvax);
    let gnss = log.gnss_fixes(GnssSource::BestPos);
    let conv_s = t.elapsed().as_secs_f64();

    let mb = stream.len() as f64 / 1e6;
    println!("log: 1 h, {} messages, {:.1} MB (built in {:.2} s)", log.messages.len(), mb, build_s);
    println!(
        "decode_bytes: min {:.3} s, median {:.3} s, max {:.3} s over {} runs ({:.0} MB/s, {:.2} M messages/s at the median)",
        times[0],
        times[times.len() / 2],
        times[times.len() - 1],
        times.len(),
        mb / times[times.len() / 2],
        log.messages.len() as f64 / times[times.len() / 2] / 1e6
    );
    println!(
        "conversions: {} IMU samples, {} nav states, {} GNSS fixes ({} skipped: {:?}) in {:.3} s",
        imu_s.items.len(),
        nav.items.len(),
        gnss.items.len(),
        gnss.skipped.len(),
        gnss.skip_counts(),
        conv_s
    );
    println!("summary: {}", log.summary_json());
}
