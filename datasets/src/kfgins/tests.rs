//! Tests of the KF-GINS readers, writers and configuration.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use egi_kernels::{GnssFix, ImuNoise, ImuSample, NavState, SolutionType};

use super::*;

const SHARED: &str = "/work/shared/datasets/kf-gins";

/// A fresh temporary folder, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        static N: AtomicUsize = AtomicUsize::new(0);
        let dir = std::env::temp_dir().join(format!(
            "egi-kfgins-{}-{}-{name}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
    fn file(&self, name: &str, text: &str) -> PathBuf {
        let p = self.0.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }
    fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// xorshift64*, deterministic.
struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in [-1, 1).
    fn sym(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

fn imu_samples(n: usize, seed: u64) -> Vec<ImuSample> {
    let mut r = Rng(seed);
    (0..n)
        .map(|i| ImuSample {
            t_s: 456300.0 + i as f64 * 0.005,
            dtheta_rad: [r.sym() * 1e-4, r.sym() * 3e-6, r.sym() * 1e-2],
            dvel_m_s: [r.sym() * 1e-2, r.sym() * 5e-4, -0.049 + r.sym() * 1e-3],
        })
        .collect()
}

fn assert_imu_bits_eq(a: &[ImuSample], b: &[ImuSample]) {
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let bx: Vec<u64> = [x.t_s].iter().chain(&x.dtheta_rad).chain(&x.dvel_m_s).map(|v| v.to_bits()).collect();
        let by: Vec<u64> = [y.t_s].iter().chain(&y.dtheta_rad).chain(&y.dvel_m_s).map(|v| v.to_bits()).collect();
        assert_eq!(bx, by, "sample {i}: {x:?} vs {y:?}");
    }
}

fn line_error(e: KfGinsError) -> (PathBuf, usize, LineError) {
    match e {
        KfGinsError::Line { path, line, reason } => (path, line, reason),
        other => panic!("expected a line error, got {other}"),
    }
}

// ---------------------------------------------------------------- IMU

#[test]
fn imu_write_read_is_bit_exact() {
    let dir = TempDir::new("imu-rt");
    let mut samples = imu_samples(5000, 7);
    // Awkward values: negative zero, tiny, huge exponent, many digits.
    samples[1].dtheta_rad = [-0.0, 1e-300, 5e-324];
    samples[2].dvel_m_s = [1.0 / 3.0, -2.0f64.sqrt(), 1e22];
    let path = dir.path("imu.txt");
    write_imu(&path, &samples).unwrap();
    let back = read_imu(&path, ReadMode::Strict).unwrap();
    assert_eq!(back.columns, Some(7));
    assert!(back.skipped.is_empty());
    assert_eq!(back.lines, samples.len());
    assert_imu_bits_eq(&samples, &back.records);
}

#[test]
fn imu_reads_8_columns_using_the_first_7() {
    let dir = TempDir::new("imu8");
    let p = dir
        .file("imu8.txt", "# header comment\n\n100.0 1e-5 2e-5 3e-5 0.1 0.2 -9.8 12345\r\n100.005 1 2 3 4 5 6 7\r\n");
    let r = read_imu(&p, ReadMode::Strict).unwrap();
    assert_eq!(r.columns, Some(8));
    assert_eq!(r.records.len(), 2);
    assert_eq!(r.comment_or_blank_lines, 2);
    assert_eq!(r.records[0].dtheta_rad, [1e-5, 2e-5, 3e-5]);
    assert_eq!(r.records[0].dvel_m_s, [0.1, 0.2, -9.8]);
    assert_eq!(r.records[1].t_s, 100.005);
    // With imudatalen = 7 the 8-column lines are wrong.
    let (path, line, reason) = line_error(read_imu_columns(&p, 7, ReadMode::Strict).unwrap_err());
    assert_eq!(path, p);
    assert_eq!(line, 3);
    assert!(matches!(reason, LineError::ColumnCount { found: 8, .. }), "{reason:?}");
    assert!(read_imu_columns(&p, 6, ReadMode::Strict).is_err());
    assert_eq!(read_imu_columns(&p, 8, ReadMode::Strict).unwrap().records, r.records);
}

/// Every kind of bad line, strict (first error, file and line named) and lenient (kept and
/// skipped records).
#[test]
fn imu_bad_lines_strict_and_lenient() {
    let dir = TempDir::new("imu-bad");
    let good = |t: f64| format!("{t} 0.001 0.002 0.003 0.01 0.02 -0.05\n");
    type Check = fn(&LineError) -> bool;
    let cases: Vec<(&str, String, Check)> = vec![
        (
            "malformed",
            "10.01 0.001 0.0x2 0.003 0.01 0.02 -0.05\n".into(),
            |e| matches!(e, LineError::BadNumber { column: 3, text } if text == "0.0x2"),
        ),
        ("columns", "10.01 0.001 0.002 0.003 0.01 0.02\n".into(), |e| {
            matches!(e, LineError::ColumnCount { found: 6, .. })
        }),
        ("nan", "10.01 0.001 NaN 0.003 0.01 0.02 -0.05\n".into(), |e| {
            matches!(e, LineError::NonFinite { column: 3, .. })
        }),
        ("inf", "10.01 0.001 0.002 0.003 0.01 inf -0.05\n".into(), |e| {
            matches!(e, LineError::NonFinite { column: 6, .. })
        }),
        ("duplicate", good(10.0), |e| matches!(e, LineError::DuplicateTime { other_line: 3, .. })),
        (
            "backwards",
            good(9.5),
            |e| matches!(e, LineError::NonMonotonicTime { previous_line: 3, previous_t_s, .. } if *previous_t_s == 10.0),
        ),
        ("non-ascii", "10.01 0.001 0.002 \u{fffd}\u{e9} 0.01 0.02 -0.05\n".into(), |e| {
            matches!(e, LineError::BadNumber { column: 4, .. })
        }),
    ];
    for (name, bad, check) in cases {
        // Lines: 1 comment, 2 good(9.99), 3 good(10.0), 4 BAD, 5 good(10.02)
        let text = format!("# sow dtheta dvel\n{}{}{bad}{}", good(9.99), good(10.0), good(10.02));
        let p = dir.file(&format!("{name}.txt"), &text);
        let err = read_imu(&p, ReadMode::Strict).unwrap_err();
        let msg = err.to_string();
        assert!(msg.starts_with(&format!("{}:4: ", p.display())), "{name}: {msg}");
        let (_, line, reason) = line_error(err);
        assert_eq!(line, 4, "{name}");
        assert!(check(&reason), "{name}: {reason:?}");

        let r = read_imu(&p, ReadMode::Lenient).unwrap();
        let times: Vec<f64> = r.records.iter().map(|s| s.t_s).collect();
        assert_eq!(times, vec![9.99, 10.0, 10.02], "{name}");
        assert_eq!(r.skipped.len(), 1, "{name}");
        assert_eq!(r.skipped[0].line, 4);
        assert!(check(&r.skipped[0].reason), "{name}");
        assert_eq!(r.skipped_messages()[0], format!("{}:4: {}", p.display(), r.skipped[0].reason));
    }
}

/// Lenient mode keeps the longest increasing run of time stamps: one corrupted stamp that
/// jumps ahead, or two swapped lines, cost one record each, not the rest of the file.
#[test]
fn lenient_time_order_drops_as_few_records_as_possible() {
    let dir = TempDir::new("order");
    let line = |t: f64| format!("{t} 0 0 0 0 0 0\n");
    let times = [1.0, 2.0, 3.0, 999.0, 5.0, 6.0, 8.0, 7.0, 9.0, 9.0, 10.0];
    let text: String = times.iter().map(|&t| line(t)).collect();
    let p = dir.file("order.txt", &text);
    // Strict: the first line whose stamp is not after its predecessor's.
    let (_, l, reason) = line_error(read_imu(&p, ReadMode::Strict).unwrap_err());
    assert_eq!(l, 5);
    assert!(
        matches!(reason, LineError::NonMonotonicTime { previous_line: 4, previous_t_s, .. } if previous_t_s == 999.0)
    );
    let r = read_imu(&p, ReadMode::Lenient).unwrap();
    let kept: Vec<f64> = r.records.iter().map(|s| s.t_s).collect();
    assert_eq!(kept.len(), 8, "{kept:?}");
    assert!(kept.windows(2).all(|w| w[1] > w[0]));
    assert!(!kept.contains(&999.0));
    let lines: Vec<usize> = r.skipped.iter().map(|s| s.line).collect();
    assert_eq!(lines.len(), 3, "{:?}", r.skipped);
    assert_eq!(lines[0], 4);
    assert!(matches!(r.skipped[0].reason, LineError::TimeOutOfOrder { next_line: 5, next_t_s, .. } if next_t_s == 5.0));
    // One of the swapped pair (lines 7, 8) and the second 9.0 (line 10).
    assert!(lines[1] == 7 || lines[1] == 8);
    assert_eq!(lines[2], 10);
    assert!(matches!(r.skipped[2].reason, LineError::DuplicateTime { other_line: 9, .. }));
    for s in r.skipped_messages() {
        assert!(s.starts_with(&format!("{}:", p.display())), "{s}");
    }
}

#[test]
fn missing_and_empty_files_are_errors_naming_the_file() {
    let dir = TempDir::new("missing");
    let missing = dir.path("nope.txt");
    let err = read_imu(&missing, ReadMode::Strict).unwrap_err();
    assert!(matches!(err, KfGinsError::Io { ref path, .. } if *path == missing));
    assert!(err.to_string().contains("nope.txt"), "{err}");
    assert!(read_gnss(&missing, ReadMode::Lenient).is_err());
    assert!(read_nav(&missing, ReadMode::Lenient).is_err());
    assert!(KfGinsConfig::from_path(&missing).is_err());

    let empty = dir.file("empty.txt", "# only a comment\n\n   \n");
    let err = read_imu(&empty, ReadMode::Strict).unwrap_err();
    assert!(matches!(err, KfGinsError::NoRecords { lines: 3, .. }), "{err}");
    let r = read_imu(&empty, ReadMode::Lenient).unwrap();
    assert!(r.records.is_empty() && r.skipped.is_empty());
    assert_eq!(r.comment_or_blank_lines, 3);
}

/// A file large enough to be parsed in several parallel chunks: line numbers of errors must
/// be global, strict must report the first error, lenient every bad line.
#[test]
fn parallel_chunks_keep_line_numbers_and_order() {
    let dir = TempDir::new("chunks");
    let samples = imu_samples(40_000, 11);
    let path = dir.path("big.txt");
    write_imu(&path, &samples).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.len() > 3 << 20, "file too small to be chunked: {}", text.len());
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    // 1-based line numbers of the corruption.
    let bad_number = [5_000usize, 21_000, 39_999];
    for &l in &bad_number {
        lines[l - 1] = lines[l - 1].replacen(' ', " x", 1);
    }
    // A duplicate time stamp at line 30_000 (copy of line 29_999).
    lines[29_999] = lines[29_998].clone();
    let corrupt = dir.file("corrupt.txt", &(lines.join("\n") + "\n"));

    let (_, line, reason) = line_error(read_imu(&corrupt, ReadMode::Strict).unwrap_err());
    assert_eq!(line, 5_000);
    assert!(matches!(reason, LineError::BadNumber { column: 2, .. }), "{reason:?}");

    let r = read_imu(&corrupt, ReadMode::Lenient).unwrap();
    let skipped: Vec<usize> = r.skipped.iter().map(|s| s.line).collect();
    assert_eq!(skipped, vec![5_000, 21_000, 30_000, 39_999]);
    assert!(matches!(r.skipped[2].reason, LineError::DuplicateTime { other_line: 29_999, .. }));
    assert_eq!(r.records.len(), samples.len() - 4);
    assert_eq!(r.lines, samples.len());
    // The kept records are exactly the uncorrupted ones.
    let expected: Vec<ImuSample> = samples
        .iter()
        .enumerate()
        .filter(|(i, _)| ![4_999usize, 20_999, 29_999, 39_998].contains(i))
        .map(|(_, s)| *s)
        .collect();
    assert_imu_bits_eq(&expected, &r.records);
}

// ---------------------------------------------------------------- GNSS

#[test]
fn reads_the_real_kf_gins_rtk_file() {
    let p = Path::new(SHARED).join("GNSS-RTK.txt");
    let r = read_gnss(&p, ReadMode::Strict).unwrap();
    assert_eq!(r.records.len(), 3413);
    assert_eq!(r.columns, Some(7));
    let first = &r.records[0];
    assert_eq!(first.t_s, 456250.0);
    assert_eq!(r.records.last().unwrap().t_s, 459662.0);
    assert_eq!(first.lat_rad, 30.4447858054f64.to_radians());
    assert_eq!(first.lon_rad, 114.4718661162f64.to_radians());
    assert_eq!(first.h_m, 21.095);
    assert_eq!(first.std_ned_m, [0.010, 0.009, 0.019]);
    assert!(r.records.iter().all(|f| f.solution == SolutionType::RtkFixed));
    // 1 Hz, no gaps (README).
    assert!(r.records.windows(2).all(|w| w[1].t_s - w[0].t_s == 1.0));
}

#[test]
fn gnss_round_trip_is_bit_exact() {
    let dir = TempDir::new("gnss-rt");
    let real = read_gnss(Path::new(SHARED).join("GNSS-RTK.txt"), ReadMode::Strict).unwrap().records;
    let p = dir.path("gnss.txt");
    write_gnss(&p, &real).unwrap();
    let back = read_gnss(&p, ReadMode::Strict).unwrap().records;
    assert_eq!(back.len(), real.len());
    for (a, b) in real.iter().zip(&back) {
        assert_eq!(a.lat_rad.to_bits(), b.lat_rad.to_bits());
        assert_eq!(a.lon_rad.to_bits(), b.lon_rad.to_bits());
        assert_eq!(a, b);
    }
    // Arbitrary radians (not from degrees): within one ulp.
    let mut r = Rng(3);
    let fixes: Vec<GnssFix> = (0..2000)
        .map(|i| GnssFix {
            t_s: i as f64,
            lat_rad: r.sym() * 1.5,
            lon_rad: r.sym() * 3.1,
            h_m: r.sym() * 100.0,
            std_ned_m: [0.01, 0.02, r.sym().abs()],
            solution: SolutionType::RtkFixed,
        })
        .collect();
    write_gnss(&p, &fixes).unwrap();
    let back = read_gnss(&p, ReadMode::Strict).unwrap().records;
    for (a, b) in fixes.iter().zip(&back) {
        assert!((a.lat_rad - b.lat_rad).abs() <= f64::EPSILON * a.lat_rad.abs(), "{a:?} {b:?}");
        assert!((a.lon_rad - b.lon_rad).abs() <= f64::EPSILON * a.lon_rad.abs(), "{a:?} {b:?}");
        assert_eq!((a.t_s, a.h_m, a.std_ned_m), (b.t_s, b.h_m, b.std_ned_m));
    }
}

#[test]
fn gnss_13_column_posvel_form() {
    let dir = TempDir::new("gnss13");
    let p = dir.file(
        "posvel.txt",
        "456250.0 30.5 114.5 21.0 0.01 0.02 0.03 1.5 -2.5 0.1 0.05 0.06 0.07\n\
         456251.0 30.5 114.5 21.1 0.01 0.02 0.03 1.6 -2.4 0.0 0.05 0.06 0.07\n",
    );
    let r = read_gnss_posvel(&p, ReadMode::Strict).unwrap();
    assert_eq!(r.columns, Some(13));
    assert_eq!(r.records[0].fix.std_ned_m, [0.01, 0.02, 0.03]);
    assert_eq!(r.records[0].vel_ned_m_s, Some([1.5, -2.5, 0.1]));
    assert_eq!(r.records[1].vel_std_ned_m_s, Some([0.05, 0.06, 0.07]));
    let fixes = read_gnss(&p, ReadMode::Strict).unwrap();
    assert_eq!(fixes.records[1].h_m, 21.1);

    // Mixed forms and range errors.
    let p = dir.file(
        "mixed.txt",
        "1.0 30.5 114.5 21.0 0.01 0.02 0.03\n\
         2.0 30.5 114.5 21.0 0.01 0.02 0.03 1 2 3 4 5 6\n\
         3.0 95.0 114.5 21.0 0.01 0.02 0.03\n\
         4.0 30.5 114.5 21.0 0.01 -0.02 0.03\n\
         5.0 30.5 114.5 21.0 0.01 0.02 0.03\n",
    );
    let (_, line, reason) = line_error(read_gnss(&p, ReadMode::Strict).unwrap_err());
    assert_eq!(line, 2);
    assert!(matches!(reason, LineError::ColumnCount { found: 13, .. }), "{reason:?}");
    assert_eq!(reason.to_string(), "expected 7 (as on line 1) columns, found 13");
    let r = read_gnss(&p, ReadMode::Lenient).unwrap();
    assert_eq!(r.records.iter().map(|f| f.t_s).collect::<Vec<_>>(), vec![1.0, 5.0]);
    assert!(matches!(r.skipped[1].reason, LineError::OutOfRange { column: 2, .. }), "{:?}", r.skipped);
    assert!(matches!(r.skipped[2].reason, LineError::OutOfRange { column: 6, .. }), "{:?}", r.skipped);
}

#[test]
fn writers_refuse_values_the_readers_would_reject() {
    let dir = TempDir::new("refuse");
    let mut s = imu_samples(3, 1);
    s[2].dvel_m_s[1] = f64::NAN;
    let err = write_imu(dir.path("imu.txt"), &s).unwrap_err();
    assert!(matches!(err, KfGinsError::InvalidRecord { index: 2, .. }), "{err}");
    let fix = GnssFix {
        t_s: 1.0,
        lat_rad: 0.5,
        lon_rad: 2.0,
        h_m: 1.0,
        std_ned_m: [0.01, -0.01, 0.01],
        solution: SolutionType::Single,
    };
    assert!(write_gnss(dir.path("g.txt"), &[fix]).is_err());
}

// ---------------------------------------------------------------- .nav

fn nav_states(n: usize, seed: u64) -> Vec<NavState> {
    let mut r = Rng(seed);
    (0..n)
        .map(|i| NavState {
            t_s: 456300.0 + i as f64 * 0.005,
            lat_rad: r.sym() * 1.5,
            lon_rad: r.sym() * 3.1,
            h_m: 20.0 + r.sym(),
            vel_ned_m_s: [r.sym() * 15.0, r.sym() * 15.0, r.sym()],
            rpy_rad: [r.sym() * 0.1, r.sym() * 0.1, r.sym() * 3.1],
        })
        .collect()
}

#[test]
fn nav_round_trip() {
    let dir = TempDir::new("nav");
    let p = dir.path("truth.nav");
    let states = nav_states(3000, 5);
    write_nav(&p, &states).unwrap();
    let once = read_nav(&p, ReadMode::Strict).unwrap().records;
    assert_eq!(once.len(), states.len());
    for (a, b) in states.iter().zip(&once) {
        for (x, y) in [a.lat_rad, a.lon_rad, a.rpy_rad[0], a.rpy_rad[1], a.rpy_rad[2]].iter().zip([
            b.lat_rad,
            b.lon_rad,
            b.rpy_rad[0],
            b.rpy_rad[1],
            b.rpy_rad[2],
        ]) {
            assert!((x - y).abs() <= f64::EPSILON * x.abs(), "{x} vs {y}");
        }
        assert_eq!((a.t_s, a.h_m, a.vel_ned_m_s), (b.t_s, b.h_m, b.vel_ned_m_s));
    }
    // Values that came from degrees (as any read record) round-trip bit for bit.
    write_nav(&p, &once).unwrap();
    let twice = read_nav(&p, ReadMode::Strict).unwrap().records;
    assert_eq!(once, twice);
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(text.lines().all(|l| l.starts_with("0 ") && l.split_whitespace().count() == 11));
}

#[test]
fn nav_reads_degrees_and_rejects_bad_lines() {
    let dir = TempDir::new("nav-bad");
    let p = dir.file(
        "t.nav",
        "0 456300.000 30.4447873701 114.4718632047 20.899 0.1 -0.2 0.01 0.85421502 -2.03480295 185.70235133\n\
         0 456300.005 30.4447873701 114.4718632047 20.899 0.1 -0.2 0.01 0.85421502 -2.03480295\n",
    );
    let (_, line, _) = line_error(read_nav(&p, ReadMode::Strict).unwrap_err());
    assert_eq!(line, 2);
    let r = read_nav(&p, ReadMode::Lenient).unwrap();
    let s = r.records[0];
    assert_eq!(s.t_s, 456300.0);
    assert_eq!(s.lat_rad, 30.4447873701f64.to_radians());
    assert_eq!(s.rpy_rad[2], 185.70235133f64.to_radians());
    assert_eq!(s.vel_ned_m_s, [0.1, -0.2, 0.01]);
    assert_eq!(r.skipped.len(), 1);
}

/// GPS seconds of `sow` in `week`.
fn gps(week: u32, sow: f64) -> f64 {
    crate::recorded::gpstime::gps_from_week_sow(week as i64, sow)
}

/// The first two fields of every line: the week as written, and the seconds of week.
fn week_sow_fields(path: &Path) -> Vec<(String, f64)> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| {
            let mut f = l.split_whitespace();
            (f.next().unwrap().to_string(), f.next().unwrap().parse().unwrap())
        })
        .collect()
}

/// A drive of absolute GPS times across the rollover from week 2017 to 2018 (at 128 Hz, so
/// that every time is exact: the rollover is epoch 128).
fn states_across_a_rollover() -> Vec<NavState> {
    let mut states = nav_states(400, 11);
    for (i, s) in states.iter_mut().enumerate() {
        s.t_s = gps(2017, 604_799.0) + i as f64 / 128.0;
    }
    states
}

#[test]
fn nav_of_absolute_times_writes_gps_week_and_seconds_of_week_and_reads_back_across_a_rollover() {
    let dir = TempDir::new("nav-weeks");
    let p = dir.path("r.nav");
    let states = states_across_a_rollover();
    write_nav_in(&p, &states, crate::TimeBase::GpsAbsolute).unwrap();
    let fields = week_sow_fields(&p);
    for (s, (week, sow)) in states.iter().zip(&fields) {
        let (w, expected) = crate::recorded::gpstime::week_sow_from_gps(s.t_s);
        assert_eq!(week, &w.to_string(), "a whole week, as written");
        assert_eq!(*sow, expected);
        assert!((0.0..604_800.0).contains(sow));
    }
    // the epoch straddling the boundary: the last of week 2017 and the first of 2018
    let k = states.iter().position(|s| s.t_s >= gps(2018, 0.0)).unwrap();
    assert_eq!(k, 128);
    assert_eq!(fields[k - 1], ("2017".to_string(), 604_799.992_187_5));
    assert_eq!(fields[k], ("2018".to_string(), 0.0));
    // read back: seconds of the first line's week, counting on past the rollover in order;
    // onto absolute GPS seconds again, every time bit for bit
    let back = read_nav_timed(&p, ReadMode::Strict).unwrap();
    assert_eq!(back.time_base, crate::TimeBase::SecondsOfWeek { week: Some(2017) });
    assert_eq!(back.report.records[k].t_s, 604_800.0);
    let a = crate::timebase::align(back.time_base, back.report.records[0].t_s, crate::TimeBase::GpsAbsolute, 0.0);
    assert_eq!(a.offset_s, 2017.0 * 604_800.0);
    for (s, b) in states.iter().zip(&back.report.records) {
        assert_eq!(b.t_s + a.offset_s, s.t_s);
        assert_eq!((b.h_m, b.vel_ned_m_s), (s.h_m, s.vel_ned_m_s));
    }
}

#[test]
fn nav_of_seconds_of_a_known_week_writes_that_week_and_of_an_unknown_week_writes_0() {
    let dir = TempDir::new("nav-known-week");
    let p = dir.path("r.nav");
    let states = nav_states(50, 3);
    write_nav_in(&p, &states, crate::TimeBase::SecondsOfWeek { week: Some(2017) }).unwrap();
    let fields = week_sow_fields(&p);
    assert!(fields.iter().zip(&states).all(|((w, sow), s)| w == "2017" && *sow == s.t_s));
    let back = read_nav_timed(&p, ReadMode::Strict).unwrap();
    assert_eq!(back.time_base, crate::TimeBase::SecondsOfWeek { week: Some(2017) });
    assert_eq!(back.report.records, read_nav(&p, ReadMode::Strict).unwrap().records);
    assert!(back.report.records.iter().zip(&states).all(|(b, s)| b.t_s == s.t_s));
    // seconds past the week's end are the next week's
    let late = [NavState { t_s: 604_800.0 + 1.5, ..states[0] }];
    write_nav_in(&p, &late, crate::TimeBase::SecondsOfWeek { week: Some(2017) }).unwrap();
    assert_eq!(week_sow_fields(&p), [("2018".to_string(), 1.5)]);
    // unknown week: week 0 and the times as they are, as KF-GINS writes its results
    write_nav_in(&p, &states, crate::TimeBase::UNKNOWN_WEEK).unwrap();
    assert!(week_sow_fields(&p).iter().zip(&states).all(|((w, sow), s)| w == "0" && *sow == s.t_s));
    assert_eq!(read_nav_timed(&p, ReadMode::Strict).unwrap().time_base, crate::TimeBase::UNKNOWN_WEEK);
    // a time before the GPS epoch has no week to write
    let e = write_nav_in(&p, &[NavState { t_s: -1.0, ..states[0] }], crate::TimeBase::GpsAbsolute).unwrap_err();
    assert!(matches!(e, KfGinsError::InvalidRecord { index: 0, .. }), "{e}");
}

#[test]
fn nav_week_column_must_be_a_whole_week_on_every_line_or_on_none() {
    let dir = TempDir::new("nav-week-column");
    let rest = "30.4447873701 114.4718632047 20.899 0.1 -0.2 0.01 0.85421502 -2.03480295 185.70235133";
    let file = |name: &str, lines: &[(&str, &str)]| {
        let text: String = lines.iter().map(|(w, t)| format!("{w} {t} {rest}\n")).collect();
        dir.file(name, &text)
    };
    for bad in ["2017.5", "-1", "70000"] {
        let p = file("bad.nav", &[("2017", "456300.0"), (bad, "456300.005")]);
        let (_, line, reason) = line_error(read_nav(&p, ReadMode::Strict).unwrap_err());
        assert_eq!(line, 2);
        assert!(matches!(reason, LineError::OutOfRange { column: 1, .. }), "{bad}: {reason}");
    }
    // the week on one line, 0 on a later one
    let p = file("mixed.nav", &[("0", "456300.0"), ("2017", "456300.005")]);
    let e = read_nav(&p, ReadMode::Strict).unwrap_err();
    assert!(matches!(e, KfGinsError::NavWeeks { record: 2, week: 2017, first_week: 0, .. }), "{e}");
    assert!(e.to_string().contains("on every line or on none"), "{e}");
    // weeks go with the time order: a later week's small seconds are later
    let p = file("rollover.nav", &[("2017", "604799.5"), ("2018", "0.0")]);
    let r = read_nav_timed(&p, ReadMode::Strict).unwrap();
    assert_eq!(r.report.records.iter().map(|s| s.t_s).collect::<Vec<_>>(), [604_799.5, 604_800.0]);
    let p = file("backwards.nav", &[("2018", "0.0"), ("2017", "604799.5")]);
    let (_, line, reason) = line_error(read_nav(&p, ReadMode::Strict).unwrap_err());
    assert!(line == 2 && matches!(reason, LineError::NonMonotonicTime { .. }), "{reason}");
    // week 0 and GPS seconds since 1980 (what egi wrote before it wrote weeks): absolute
    let p = file("legacy.nav", &[("0", "1220486370.0"), ("0", "1220486370.005")]);
    let r = read_nav_timed(&p, ReadMode::Strict).unwrap();
    assert_eq!(r.time_base, crate::TimeBase::GpsAbsolute);
    assert_eq!(r.report.records[0].t_s, 1_220_486_370.0);
}

// ---------------------------------------------------------------- output files

fn columns(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| l.split_whitespace().map(|f| f.parse::<f64>().unwrap()).collect())
        .collect()
}

#[test]
fn output_files_are_in_kf_gins_units() {
    use egi_kernels::params::{DEG, HOUR_S, MGAL, PPM};
    let dir = TempDir::new("out");
    let out_dir = dir.path("result");
    let mut out = KfGinsOutputs::create(&out_dir).unwrap();
    let state = NavState {
        t_s: 456300.005,
        lat_rad: 30.4447873701f64.to_radians(),
        lon_rad: 114.4718632047f64.to_radians(),
        h_m: 20.899,
        vel_ned_m_s: [1.25, -0.5, 0.001],
        rpy_rad: [0.85421502 * DEG, -2.03480295 * DEG, 185.70235133 * DEG],
    };
    out.nav.write_state(&state).unwrap();
    out.nav.write_epoch(456300.010, [0.1, 0.2, 3.0], [0.0; 3], [0.0, 0.0, -0.5]).unwrap();
    out.imu_err
        .write_epoch(
            456300.005,
            [1.0 * DEG / HOUR_S, -2.0 * DEG / HOUR_S, 0.027 * DEG / HOUR_S],
            [15.0 * MGAL, 0.0, -250.0 * MGAL],
            [300.0 * PPM; 3],
            [-1000.0 * PPM, 0.0, 1.0 * PPM],
        )
        .unwrap();
    let mut std21 = [0.0; egi_kernels::state::N_STATES];
    for (i, v) in std21.iter_mut().enumerate() {
        *v = (i + 1) as f64;
    }
    out.std.write_epoch_state_std(456300.005, &std21).unwrap();
    let counts = out.finish().unwrap();
    assert_eq!(counts, [2, 1, 1]);

    // The nav result is a valid .nav file for our reader, to the written precision.
    let nav = read_nav(out_dir.join(NAV_RESULT_FILE), ReadMode::Strict).unwrap().records;
    assert_eq!(nav.len(), 2);
    assert!((nav[0].lat_rad - state.lat_rad).abs() < 1e-10 * DEG);
    assert!((nav[0].rpy_rad[2] - state.rpy_rad[2]).abs() < 1e-9 * DEG);
    assert_eq!(nav[0].vel_ned_m_s, state.vel_ned_m_s);
    assert_eq!(nav[1].t_s, 456300.010);
    let nav_cols = columns(&out_dir.join(NAV_RESULT_FILE));
    assert_eq!(nav_cols[0][0], 0.0);
    assert_eq!(nav_cols[0][2], 30.4447873701);
    assert!((nav_cols[1][10] - (-0.5f64).to_degrees()).abs() <= 0.5e-9 + 1e-14);
    let text = std::fs::read_to_string(out_dir.join(NAV_RESULT_FILE)).unwrap();
    assert!(text.contains(" 30.4447873701 114.4718632047 20.899000000 "), "{text}");

    let err = columns(&out_dir.join(IMU_ERR_FILE));
    assert_eq!(err[0].len(), 13);
    assert_eq!(&err[0][1..], &[1.0, -2.0, 0.027, 15.0, 0.0, -250.0, 300.0, 300.0, 300.0, -1000.0, 0.0, 1.0]);

    let std = columns(&out_dir.join(STD_FILE));
    assert_eq!(std[0].len(), 22);
    assert_eq!(&std[0][1..7], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 + 1e-15 * b.abs();
    assert!(close(std[0][7], 7f64.to_degrees()));
    assert!(close(std[0][10], 10.0 * HOUR_S / DEG), "{}", std[0][10]);
    assert!(close(std[0][13], 13.0 / MGAL));
    assert!(close(std[0][16], 16.0 / PPM) && close(std[0][21], 21.0 / PPM));
}

/// The three output files of a drive in absolute GPS time: the nav result's first column is
/// the GPS week (a whole number), its second the seconds of week, as KF-GINS's layout has them;
/// the IMU error and σ files keep their 13 and 22 columns with the seconds of week first.
#[test]
fn output_files_of_absolute_times_write_gps_week_and_seconds_of_week_in_kf_gins_layout() {
    let dir = TempDir::new("out-weeks");
    let out_dir = dir.path("o");
    let states = states_across_a_rollover();
    let mut out = KfGinsOutputs::create_in(&out_dir, crate::TimeBase::GpsAbsolute).unwrap();
    for s in &states {
        out.nav.write_state(s).unwrap();
        out.imu_err.write_epoch(s.t_s, [0.0; 3], [0.0; 3], [0.0; 3], [0.0; 3]).unwrap();
        out.std.write_epoch_state_std(s.t_s, &[1.0; egi_kernels::state::N_STATES]).unwrap();
    }
    assert_eq!(out.finish().unwrap(), [400; 3]);
    let text = std::fs::read_to_string(out_dir.join(NAV_RESULT_FILE)).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[127].starts_with("2017 604799.992187500 "), "{}", lines[127]);
    assert!(lines[128].starts_with("2018 0.000000000 "), "{}", lines[128]);
    let nav = columns(&out_dir.join(NAV_RESULT_FILE));
    let err = columns(&out_dir.join(IMU_ERR_FILE));
    let std = columns(&out_dir.join(STD_FILE));
    for (i, s) in states.iter().enumerate() {
        let (w, sow) = crate::recorded::gpstime::week_sow_from_gps(s.t_s);
        assert_eq!((nav[i].len(), err[i].len(), std[i].len()), (11, 13, 22));
        assert_eq!(nav[i][0], w as f64);
        assert!((nav[i][1] - sow).abs() <= 0.5e-9, "{} vs {sow}", nav[i][1]);
        assert_eq!((err[i][0], std[i][0]), (nav[i][1], nav[i][1]), "the same seconds of week");
    }
    // and it reads back onto the drive's clock
    let back = read_nav_timed(out_dir.join(NAV_RESULT_FILE), ReadMode::Strict).unwrap();
    let a = crate::timebase::align(back.time_base, back.report.records[0].t_s, crate::TimeBase::GpsAbsolute, 0.0);
    for (s, b) in states.iter().zip(&back.report.records) {
        assert!((b.t_s + a.offset_s - s.t_s).abs() < 1e-6);
    }
}

/// Many blocks through the background threads: every epoch arrives, in order.
#[test]
fn output_writers_stream_many_blocks_in_order() {
    let dir = TempDir::new("out-many");
    let states = nav_states(10_001, 9);
    let mut out = KfGinsOutputs::create(dir.path("o")).unwrap();
    for (i, s) in states.iter().enumerate() {
        out.nav.write_state(s).unwrap();
        out.imu_err.write_epoch(s.t_s, [i as f64 * 1e-9; 3], [0.0; 3], [0.0; 3], [0.0; 3]).unwrap();
    }
    assert_eq!(out.finish().unwrap(), [10_001, 10_001, 0]);
    let back = read_nav(dir.path("o").join(NAV_RESULT_FILE), ReadMode::Strict).unwrap().records;
    assert_eq!(back.len(), states.len());
    for (a, b) in states.iter().zip(&back) {
        assert_eq!(a.t_s, b.t_s);
        assert!((a.lat_rad - b.lat_rad).abs() <= 0.51e-10f64.to_radians());
        assert!((a.vel_ned_m_s[2] - b.vel_ned_m_s[2]).abs() <= 0.51e-9);
    }
    let err = columns(&dir.path("o").join(IMU_ERR_FILE));
    assert_eq!(err.len(), 10_001);
    assert!(std::fs::read_to_string(dir.path("o").join(STD_FILE)).unwrap().is_empty());
    // A folder that cannot be created is an error naming it.
    let blocker = dir.file("blocker", "x");
    let e = KfGinsOutputs::create(blocker.join("sub")).err().expect("must fail");
    assert!(e.to_string().contains("blocker"), "{e}");
}

/// Extreme values (widest fast-path numbers, std's slow path, NaN) in every column.
#[test]
fn output_writers_handle_extreme_values() {
    let dir = TempDir::new("out-extreme");
    let mut out = KfGinsOutputs::create(dir.path("o")).unwrap();
    let wide = -9.007e6; // × 10^9 close to 2^53: the widest numbers of the fast path
    let values = [wide, 1e300, -1e-300, f64::NAN, 0.5e-9, f64::INFINITY, 123.456];
    for (i, v) in values.iter().enumerate() {
        out.std.write_epoch_state_std(i as f64, &[*v; egi_kernels::state::N_STATES]).unwrap();
        out.imu_err.write_epoch(i as f64, [*v; 3], [*v; 3], [*v; 3], [*v; 3]).unwrap();
    }
    out.finish().unwrap();
    let text = std::fs::read_to_string(dir.path("o").join(STD_FILE)).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), values.len());
    for (line, v) in lines.iter().zip(values) {
        let cols: Vec<&str> = line.split(' ').collect();
        assert_eq!(cols.len(), 22, "{line}");
        // Position σ columns are written unconverted.
        let expected = if v.is_nan() {
            "nan".to_string()
        } else if v.is_infinite() {
            "inf".to_string()
        } else {
            let s = format!("{v:.9}");
            if s.starts_with('-') && s[1..].bytes().all(|b| b == b'0' || b == b'.') {
                s[1..].to_string()
            } else {
                s
            }
        };
        assert_eq!(cols[1], expected);
    }
}

// ---------------------------------------------------------------- configuration

#[test]
fn parses_the_demo_yaml_and_converts_it() {
    let p = Path::new(SHARED).join("kf-gins.yaml");
    let c = KfGinsConfig::from_path(&p).unwrap();
    assert_eq!(c.imupath, "./dataset/Leador-A15.txt");
    assert_eq!(c.gnsspath, "./dataset/GNSS-RTK.txt");
    assert_eq!(c.outputpath, "./dataset");
    assert_eq!((c.imudatalen, c.imudatarate), (7, 200.0));
    assert_eq!((c.starttime, c.end_time_s()), (456300.0, None));
    assert_eq!(c.initatt, [0.85421502, -2.03480295, 185.70235133]);
    assert_eq!(c.initbgstd, None);
    assert_eq!(c.antlever, [0.136, -0.301, -0.184]);
    assert!(c.unknown_fields.is_empty(), "{:?}", c.unknown_fields);
    c.validate_for_run(&p).unwrap();

    // The demo noise block is KF-GINS's demo model.
    assert_eq!(c.imu_noise(), ImuNoise::kf_gins_demo());
    assert_eq!(c.filter_params().lever_arm_body_m, c.antlever);
    let init = c.initial_state();
    assert_eq!(init.nav.t_s, 456300.0);
    assert_eq!(init.nav.lat_rad, 30.4447873701f64.to_radians());
    assert_eq!(init.nav.rpy_rad[2], 185.70235133f64.to_radians());
    assert_eq!(init.pos_std_ned_m, [0.005, 0.004, 0.008]);
    assert!((init.att_std_rad[2] - 0.023f64.to_radians()).abs() < 1e-18);
    assert_eq!(init.gyro_bias_std_rad_s, None);
    assert_eq!(c.imu_dt_s(), 0.005);

    // Relative paths resolve against the working directory (here: a given base).
    let paths = c.resolved_paths_from(Path::new("/data/run"));
    assert_eq!(paths.imu, Path::new("/data/run/./dataset/Leador-A15.txt"));
    assert_eq!(paths.nav_result, Path::new("/data/run/./dataset/KF_GINS_Navresult.nav"));
    assert_eq!(paths.std, Path::new("/data/run/./dataset").join(STD_FILE));
    let cwd = std::env::current_dir().unwrap();
    assert_eq!(c.resolved_paths().unwrap().gnss, cwd.join("./dataset/GNSS-RTK.txt"));
}

#[test]
fn parses_the_template_yaml() {
    let p = Path::new(SHARED).join("kf-gins-config-template.yaml");
    let c = KfGinsConfig::from_path(&p).unwrap();
    assert_eq!(c.imupath, "");
    assert_eq!(c.imunoise.arw, [0.24; 3]);
    assert_eq!(c.imunoise.corrtime, 1.0);
    assert_eq!(c.end_time_s(), Some(0.0));
    // Empty paths: parses, but is not runnable.
    let err = c.validate_for_run(&p).unwrap_err();
    assert!(matches!(err, KfGinsError::ConfigValue { ref field, .. } if field == "imupath"), "{err}");
}

fn demo_text() -> String {
    std::fs::read_to_string(Path::new(SHARED).join("kf-gins.yaml")).unwrap()
}

#[test]
fn yaml_errors_name_field_file_and_line() {
    let file = Path::new("/cfg/bad.yaml");
    let check = |text: String, field: &str| {
        let err = KfGinsConfig::from_yaml_str(&text, file).unwrap_err();
        let msg = err.to_string();
        assert!(msg.starts_with("/cfg/bad.yaml: "), "{msg}");
        assert!(msg.contains(field), "field {field} not named: {msg}");
        msg
    };
    // Missing field.
    let text = demo_text().replace("gnsspath: \"./dataset/GNSS-RTK.txt\"\n", "");
    let msg = check(text, "gnsspath");
    assert!(msg.contains("missing"), "{msg}");
    // Mistyped fields, with line numbers.
    let text = demo_text().replace("initvel: [ 0.0, 0.0, 0.0 ]", "initvel: [ 0.0, fast, 0.0 ]");
    let line = text.lines().position(|l| l.starts_with("initvel:")).unwrap() + 1;
    let msg = check(text, "initvel");
    assert!(msg.contains(&format!("line {line}")), "{msg}");
    let msg = check(demo_text().replace("imudatarate: 200", "imudatarate: fast"), "imudatarate");
    assert!(msg.contains("line"), "{msg}");
    check(demo_text().replace("antlever:  [ 0.136, -0.301, -0.184 ]", "antlever: [ 0.136, -0.301 ]"), "antlever");
    check(demo_text().replace("  corrtime: 4.0", "  corrtime: [4.0]"), "corrtime");
    check(demo_text().replace("  vrw: [0.03, 0.03, 0.03]", "  vrw: 0.03"), "vrw");
    check(demo_text().replace("imudatalen: 7", "imudatalen: seven"), "imudatalen");
    // Bad values.
    let err = KfGinsConfig::from_yaml_str(&demo_text().replace("initposstd: [ 0.005,", "initposstd: [ -0.005,"), file)
        .unwrap_err();
    assert!(matches!(err, KfGinsError::ConfigValue { ref field, .. } if field == "initposstd"), "{err}");
    let err = KfGinsConfig::from_yaml_str(&demo_text().replace("  corrtime: 4.0", "  corrtime: 0"), file).unwrap_err();
    assert!(matches!(err, KfGinsError::ConfigValue { ref field, .. } if field == "imunoise.corrtime"), "{err}");
    let err = KfGinsConfig::from_yaml_str(&demo_text().replace("imudatalen: 7", "imudatalen: 5"), file).unwrap_err();
    assert!(err.to_string().contains("imudatalen"), "{err}");
    let err = KfGinsConfig::from_yaml_str(&demo_text().replace("initatt: [ 0.85421502", "initatt: [ .nan"), file)
        .unwrap_err();
    assert!(matches!(err, KfGinsError::ConfigValue { ref field, .. } if field == "initatt"), "{err}");
    let c = KfGinsConfig::from_yaml_str(&demo_text().replace("endtime: -1", "endtime: 456300"), file).unwrap();
    assert!(c.validate_for_run(file).unwrap_err().to_string().contains("endtime"));
}

#[test]
fn optional_and_unknown_fields() {
    let text = demo_text()
        .replace("#initbgstd: [ 1, 1, 1 ]", "initbgstd: [ 1, 2, 3 ]")
        .replace("#initsastd: [ 300, 300, 300 ]", "initsastd: [ 100, 100, 100 ]")
        + "odonhc: true\nimunoise2: 1\n";
    let text = text.replace("  corrtime: 4.0", "  corrtime: 4.0\n  gbtau: 2");
    let c = KfGinsConfig::from_yaml_str(&text, "x.yaml").unwrap();
    assert_eq!(c.initbgstd, Some([1.0, 2.0, 3.0]));
    assert_eq!(c.initbastd, None);
    assert_eq!(c.unknown_fields, vec!["imunoise.gbtau", "odonhc", "imunoise2"]);
    let init = c.initial_state();
    let bg = init.gyro_bias_std_rad_s.unwrap();
    assert!((bg[2] - 3.0f64.to_radians() / 3600.0).abs() < 1e-20);
    assert_eq!(init.accel_scale_std, Some([100.0 * egi_kernels::params::PPM; 3]));
}

#[test]
fn config_writer_round_trips() {
    let demo = KfGinsConfig::from_path(Path::new(SHARED).join("kf-gins.yaml")).unwrap();
    let back = KfGinsConfig::from_yaml_str(&demo.to_yaml_string().unwrap(), "w.yaml").unwrap();
    assert_eq!(back, demo);

    // From SI types: values come back in KF-GINS units, and converting again gives SI.
    let mut init = demo.initial_state();
    init.gyro_bias_std_rad_s = Some([1e-7, 2e-7, 3e-9]);
    init.accel_bias_m_s2 = [1e-4, -2e-5, 0.0];
    let noise = ImuNoise::kf_gins_demo();
    let cfg = KfGinsConfig::from_si(
        "imu \"quoted\".txt",
        "C:\\gnss.txt",
        "out",
        200.0,
        456300.0,
        Some(459000.0),
        &init,
        &noise,
        [0.1, 0.2, 0.3],
    )
    .unwrap();
    let dir = TempDir::new("yaml");
    let p = dir.path("kf-gins.yaml");
    cfg.write_to_path(&p).unwrap();
    let back = KfGinsConfig::from_path(&p).unwrap();
    assert_eq!(back, cfg);
    assert_eq!(back.imupath, "imu \"quoted\".txt");
    assert_eq!(back.gnsspath, "C:\\gnss.txt");
    assert_eq!(back.end_time_s(), Some(459000.0));
    back.validate_for_run(&p).unwrap();
    let rel = |a: f64, b: f64| (a - b).abs() <= 4.0 * f64::EPSILON * b.abs();
    let init2 = back.initial_state();
    assert!(rel(init2.nav.lat_rad, init.nav.lat_rad));
    assert!(init2
        .gyro_bias_std_rad_s
        .unwrap()
        .iter()
        .zip(&init.gyro_bias_std_rad_s.unwrap())
        .all(|(a, b)| rel(*a, *b)));
    assert!(init2.accel_bias_m_s2.iter().zip(&init.accel_bias_m_s2).all(|(a, b)| rel(*a, *b)));
    let n2 = back.imu_noise();
    assert!(n2.arw_rad_sqrt_s.iter().zip(&noise.arw_rad_sqrt_s).all(|(a, b)| rel(*a, *b)));
    assert!(rel(n2.corr_time_s[3], noise.corr_time_s[3]));

    // Differing correlation times cannot be written.
    let mut n = noise;
    n.corr_time_s[1] *= 2.0;
    assert!(KfGinsConfig::from_si("a", "b", "c", 200.0, 0.0, None, &init, &n, [0.0; 3]).is_err());
}

// ---------------------------------------------------------------- whole drives

#[test]
fn drive_written_as_kf_gins_files_reads_back() {
    let dir = TempDir::new("drive");
    let gnss = read_gnss(Path::new(SHARED).join("GNSS-RTK.txt"), ReadMode::Strict).unwrap().records;
    let truth = read_nav_states_from_degrees(400);
    let mut drive = crate::Drive {
        imu: imu_samples(2000, 3),
        gnss: gnss[..10].to_vec(),
        truth: truth.clone(),
        ..Default::default()
    };
    drive.meta.imu_rate_hz = 200.0;
    let demo = KfGinsConfig::from_path(Path::new(SHARED).join("kf-gins.yaml")).unwrap();
    let init = demo.initial_state();
    let files = write_drive(&dir.0, &drive, &init, &demo.imu_noise(), demo.antlever, None).unwrap();
    assert!(files.yaml.is_absolute() && files.truth.is_some());

    let cfg = KfGinsConfig::from_path(&files.yaml).unwrap();
    cfg.validate_for_run(&files.yaml).unwrap();
    assert_eq!(cfg.imudatarate, 200.0);
    assert_eq!(cfg.end_time_s(), None);
    assert_eq!(cfg.starttime, init.nav.t_s);
    // Absolute paths: resolving against any folder gives the written files.
    let paths = cfg.resolved_paths_from(Path::new("/somewhere/else"));
    assert_eq!(paths.imu, files.imu);
    let inputs = cfg.read_inputs_at(paths, ReadMode::Strict).unwrap();
    let back = inputs.to_drive(&cfg);
    assert_imu_bits_eq(&drive.imu, &back.imu);
    assert_eq!(back.gnss, drive.gnss);
    assert_eq!(back.meta.imu_rate_hz, 200.0);
    assert_eq!(read_nav(files.truth.unwrap(), ReadMode::Strict).unwrap().records, truth);
}

/// States whose angles came from degrees (as if read from a file).
fn read_nav_states_from_degrees(n: usize) -> Vec<NavState> {
    let dir = TempDir::new("navdeg");
    let p = dir.path("t.nav");
    write_nav(&p, &nav_states(n, 21)).unwrap();
    read_nav(&p, ReadMode::Strict).unwrap().records
}

// ---------------------------------------------------------------- corrupted bytes

/// Randomly corrupted files (flipped bytes, deleted and inserted bytes, truncation) never
/// panic, and in lenient mode every line is accounted for: a record, a skipped line with a
/// reason, or a comment/blank line — nothing is dropped silently. Strict mode either succeeds
/// with exactly the lenient records (no skips) or fails on the first skipped line.
#[test]
fn corrupted_files_never_panic_and_every_line_is_accounted_for() {
    let dir = TempDir::new("fuzz");
    let clean_path = dir.path("clean.txt");
    write_imu(&clean_path, &imu_samples(300, 17)).unwrap();
    let clean = std::fs::read(&clean_path).unwrap();
    let gnss_clean = std::fs::read(Path::new(SHARED).join("GNSS-RTK.txt")).unwrap()[..20_000].to_vec();
    let mut r = Rng(99);
    let p = dir.path("corrupt.txt");
    for round in 0..400 {
        let mut bytes = if round % 2 == 0 { clean.clone() } else { gnss_clean.clone() };
        for _ in 0..1 + (r.next_u64() % 8) {
            let at = (r.next_u64() as usize) % bytes.len();
            match r.next_u64() % 5 {
                0 => bytes[at] ^= 1 << (r.next_u64() % 8),
                1 => {
                    bytes.remove(at);
                }
                2 => bytes.insert(at, b"\n# e.-+x\t\r\xff9"[(r.next_u64() % 12) as usize]),
                3 => bytes.truncate(at.max(1)),
                _ => {
                    // Swap two lines' worth of bytes.
                    let other = (r.next_u64() as usize) % bytes.len();
                    bytes.swap(at, other);
                }
            }
        }
        std::fs::write(&p, &bytes).unwrap();
        let lines = bytes.split(|&b| b == b'\n').count() - usize::from(bytes.last() == Some(&b'\n'));
        for (name, lenient, strict) in [
            (
                "imu",
                read_imu(&p, ReadMode::Lenient)
                    .map(|r| (r.records.len(), r.skipped.clone(), r.lines, r.comment_or_blank_lines)),
                read_imu(&p, ReadMode::Strict).map(|r| r.records.len()),
            ),
            (
                "gnss",
                read_gnss(&p, ReadMode::Lenient)
                    .map(|r| (r.records.len(), r.skipped.clone(), r.lines, r.comment_or_blank_lines)),
                read_gnss(&p, ReadMode::Strict).map(|r| r.records.len()),
            ),
            (
                "nav",
                read_nav(&p, ReadMode::Lenient)
                    .map(|r| (r.records.len(), r.skipped.clone(), r.lines, r.comment_or_blank_lines)),
                read_nav(&p, ReadMode::Strict).map(|r| r.records.len()),
            ),
        ] {
            let (n_rec, skipped, n_lines, n_comments) = lenient.unwrap();
            assert_eq!(n_lines, lines, "round {round} {name}");
            assert_eq!(n_rec + skipped.len() + n_comments, n_lines, "round {round} {name}: a line is unaccounted for");
            let mut seen: Vec<usize> = skipped.iter().map(|s| s.line).collect();
            seen.dedup();
            assert_eq!(seen.len(), skipped.len(), "round {round} {name}: a line skipped twice");
            match strict {
                Ok(n) => {
                    assert!(skipped.is_empty(), "round {round} {name}: strict passed over {:?}", skipped[0]);
                    assert_eq!(n, n_rec);
                }
                Err(KfGinsError::Line { line, reason, .. }) => {
                    // A bad line is skipped by both modes; of two consecutive records out of
                    // time order, lenient drops at least one (which one is its choice).
                    let partner = match reason {
                        LineError::DuplicateTime { other_line, .. } => other_line,
                        LineError::NonMonotonicTime { previous_line, .. } => previous_line,
                        _ => line,
                    };
                    assert!(
                        skipped.iter().any(|s| s.line == line || s.line == partner),
                        "round {round} {name}: strict error at line {line} ({reason}) not skipped by lenient"
                    );
                }
                Err(KfGinsError::NoRecords { .. }) => assert_eq!(n_rec, 0),
                Err(e) => panic!("round {round} {name}: unexpected {e}"),
            }
        }
    }
}
