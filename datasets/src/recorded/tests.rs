//! Tests of the recorded-data readers: the real rtklibexplorer walk files, synthetic variants
//! of each format, and fuzzing (random bytes, mutations and truncations) for panics.

use std::path::PathBuf;

use proptest::prelude::*;

use super::csv_gnss::{read_csv_gnss, read_csv_gnss_bytes, CsvGnssSpec};
use super::csv_imu::{read_csv_imu, read_csv_imu_bytes, AccelUnit, CsvImuSpec, GyroUnit, TimeColumns, G0_M_S2};
use super::gpstime::{gps_from_gpst_calendar, gps_from_utc, gps_from_week_sow};
use super::nmea::{read_nmea_bytes, NmeaOptions, SigmaSource, DEFAULT_UERE_M};
use super::rtklib_pos::{read_rtklib_pos, read_rtklib_pos_bytes, PosFormat, PosTimeSystem};
use super::rtklib_tag::{read_time_tag, read_time_tag_bytes};
use super::{ReadReport, RecordedError};
use egi_kernels::SolutionType;

fn walk(name: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/datasets/real-drives/rtklibexplorer-walk")
        .join(name);
    assert!(p.exists(), "real data file {} is missing (it must be there for these tests)", p.display());
    p
}

fn real_bytes(name: &str) -> Vec<u8> {
    std::fs::read(walk(name)).expect("real data file readable")
}

/// A tiny deterministic generator for the seeded fuzz loops.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        self.0 >> 33
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Random mutations of a file: truncation, byte flips, inserted/removed bytes, duplicated lines.
fn mutate(rng: &mut Lcg, src: &[u8]) -> Vec<u8> {
    let mut b = src.to_vec();
    for _ in 0..1 + rng.below(4) {
        if b.is_empty() {
            break;
        }
        let i = rng.below(b.len());
        match rng.below(6) {
            0 => b.truncate(i),
            1 => b[i] = rng.next() as u8,
            2 => b.insert(i, b",;.-eE\n\r 9NaN*$%"[rng.below(16)]),
            3 => {
                b.remove(i);
            }
            4 => {
                let j = (i + rng.below(200)).min(b.len());
                let chunk = b[i..j].to_vec();
                b.splice(i..i, chunk);
            }
            _ => b[i] = b'\n',
        }
    }
    b
}

fn assert_error_or_report(r: Result<ReadReport, RecordedError>) {
    match r {
        Ok(rep) => assert!(rep.records > 0),
        Err(e) => assert!(!e.to_string().is_empty()),
    }
}

// ---------------------------------------------------------------- CSV IMU

fn spec7() -> CsvImuSpec {
    CsvImuSpec::rtklibexplorer()
}

/// `n` rows `ax,ay,az,gx,gy,gz,t` in g, deg/s, clock ms (5 ms steps).
fn synth_csv(n: usize, delim: &str) -> String {
    let mut s = String::new();
    for i in 0..n {
        let t = 1000 + 5 * i;
        s.push_str(&format!("0.01{d}-0.02{d}1.001{d}0.5{d}-0.25{d}90{d}{t}\n", d = delim));
    }
    s
}

fn read7(text: &str) -> Result<(super::csv_imu::CsvImu, ReadReport), RecordedError> {
    read_csv_imu_bytes(text.as_bytes(), "x.csv", &spec7())
}

#[test]
fn real_imu_csv_reads_with_cut_first_and_last_lines_reported() {
    let (imu, rep) = read_csv_imu(&walk("imu_1730.csv"), &spec7()).expect("reads");
    assert_eq!(imu.rows.len(), 20_455);
    assert_eq!(rep.records, 20_455);
    assert_eq!(rep.skipped.len(), 2, "{:?}", rep.skipped);
    assert_eq!(rep.skipped[0].line, Some(1));
    assert_eq!(rep.skipped[0].reason, "cut line (6 of 7 fields)");
    assert_eq!(rep.skipped[1].line, Some(20_457));
    assert_eq!(rep.skipped[1].reason, "cut line (6 of 7 fields)");
    assert_eq!(rep.summary()[1], "2 lines (first 1, 20457): cut line (6 of 7 fields), skipped");
    assert!(!imu.increments);
    assert_eq!(imu.delimiter, ',');
    let r0 = imu.rows[0];
    assert_eq!(r0.line, 2);
    assert!((r0.t - 3326.345).abs() < 1e-9);
    assert!((r0.accel[2] - 1.011 * G0_M_S2).abs() < 1e-12);
    assert!((r0.gyro[2] - 0.160f64.to_radians()).abs() < 1e-15);
    // Stamps strictly increase; the median step is 6 ms.
    let mut dt: Vec<f64> = imu.rows.windows(2).map(|w| w[1].t - w[0].t).collect();
    assert!(dt.iter().all(|&d| d > 0.0));
    dt.sort_by(f64::total_cmp);
    assert!((dt[dt.len() / 2] - 0.006).abs() < 1e-9);
}

#[test]
fn cut_first_line_is_skipped_and_reported() {
    let text = format!("9,1.0,0.5,-0.25,90,995\n{}", synth_csv(200, ","));
    let (imu, rep) = read7(&text).expect("reads");
    assert_eq!(imu.rows.len(), 200);
    assert_eq!(rep.skipped.len(), 1);
    assert_eq!((rep.skipped[0].line, rep.skipped[0].reason.as_str()), (Some(1), "cut line (6 of 7 fields)"));
}

#[test]
fn cut_last_line_is_skipped_and_reported() {
    let mut text = synth_csv(200, ",");
    text.push_str("0.01,-0.02,1.0");
    let (imu, rep) = read7(&text).expect("reads");
    assert_eq!(imu.rows.len(), 200);
    assert_eq!(rep.skipped[0].line, Some(201));
    assert_eq!(rep.skipped[0].reason, "cut line (3 of 7 fields)");
    // A number cut mid-way ("1.0e") on the last line is a cut line too.
    let mut text = synth_csv(200, ",");
    text.push_str("0.01,-0.02,1.001,0.5,-0.25,90,2e");
    let (_, rep) = read7(&text).expect("reads");
    assert_eq!(rep.skipped[0].reason, "cut line (not a number in column t)");
}

#[test]
fn header_line_is_detected_and_skipped() {
    let text = format!("ax,ay,az,gx,gy,gz,t\n{}", synth_csv(100, ","));
    let (imu, rep) = read7(&text).expect("reads");
    assert_eq!(imu.rows.len(), 100);
    assert_eq!(imu.header.as_deref(), Some("ax,ay,az,gx,gy,gz,t"));
    assert_eq!(rep.skipped[0].reason, "header line");
    assert_eq!(imu.rows[0].line, 2);
}

#[test]
fn semicolon_tab_and_space_delimiters_are_detected() {
    for (d, want) in [(";", ';'), ("\t", '\t'), ("   ", ' '), (" , ", ',')] {
        let (imu, rep) = read7(&synth_csv(50, d)).expect("reads");
        assert_eq!(imu.delimiter, want, "delimiter {d:?}");
        assert_eq!(imu.rows.len(), 50);
        assert!(rep.skipped.is_empty());
        assert!((imu.rows[3].gyro[2] - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    }
    // Semicolons with decimal commas.
    let text = synth_csv(50, ";").replace('.', ",");
    let (imu, _) = read7(&text).expect("decimal commas read");
    assert!((imu.rows[0].accel[2] - 1.001 * G0_M_S2).abs() < 1e-12);
}

#[test]
fn crlf_line_ends_and_blank_lines_are_accepted() {
    let text = synth_csv(100, ",").replace('\n', "\r\n\r\n");
    let (imu, rep) = read7(&text).expect("reads");
    assert_eq!(imu.rows.len(), 100);
    assert!(rep.skipped.is_empty());
    assert_eq!(imu.rows[1].line, 3);
}

#[test]
fn nan_and_non_number_rows_in_the_middle_are_skipped_and_reported() {
    let mut lines: Vec<String> = synth_csv(300, ",").lines().map(str::to_string).collect();
    lines[100] = lines[100].replacen("0.5", "NaN", 1);
    lines[200] = lines[200].replacen("-0.25", "abc", 1);
    let (imu, rep) = read7(&lines.join("\n")).expect("1 % or fewer bad rows are tolerated");
    assert_eq!(imu.rows.len(), 298);
    assert_eq!(rep.skipped.len(), 2);
    assert_eq!(rep.skipped[0].line, Some(101));
    assert_eq!(rep.skipped[0].reason, "NaN or infinite value in column gx");
    assert_eq!(rep.skipped[1].line, Some(201));
    assert_eq!(rep.skipped[1].reason, "not a number in column gy");
}

#[test]
fn more_than_one_percent_bad_rows_fail_naming_the_first_bad_line() {
    let mut lines: Vec<String> = synth_csv(100, ",").lines().map(str::to_string).collect();
    lines[10] = lines[10].replacen("90", "inf", 1);
    lines[50] = lines[50].replacen("90", "x", 1);
    let err = read7(&lines.join("\n")).expect_err("2 of 100 bad");
    assert_eq!(err.key(), Some("imu.columns"));
    let msg = err.to_string();
    assert!(msg.starts_with("x.csv:11: NaN or infinite value in column gz"), "{msg}");
}

#[test]
fn repeated_and_backward_stamps_are_dropped_with_their_lines() {
    let text = "0,0,1,0,0,0,100\n0,0,1,0,0,0,105\n0,0,1,0,0,0,105\n0,0,1,0,0,0,90\n0,0,1,0,0,0,104\n0,0,1,0,0,0,110\n";
    let (imu, rep) = read7(text).expect("reads");
    let t: Vec<f64> = imu.rows.iter().map(|r| r.t).collect();
    assert_eq!(t, vec![0.100, 0.105, 0.110]);
    let drops: Vec<(Option<usize>, &str)> = rep.skipped.iter().map(|s| (s.line, s.reason.as_str())).collect();
    assert_eq!(
        drops,
        vec![
            (Some(3), "repeated time stamp"),
            (Some(4), "time stamp went backwards"),
            (Some(5), "time stamp went backwards")
        ]
    );
    assert_eq!(rep.summary()[1], "line 3: repeated time stamp, skipped");
    assert_eq!(rep.summary()[2], "2 lines (first 4, 5): time stamp went backwards, skipped");
}

#[test]
fn wrong_column_count_on_every_line_names_imu_columns_and_the_count() {
    let text = "1,2,3,4,5\n1,2,3,4,6\n1,2,3,4,7\n";
    let err = read7(text).expect_err("5 columns, spec has 7");
    assert_eq!(err.to_string(), "x.csv:1: 5 fields, expected 7 (set imu.columns)");
}

#[test]
fn empty_and_blank_files_are_errors() {
    for text in ["", "\n\n\r\n", "ax,ay,az,gx,gy,gz,t\n"] {
        let err = read7(text).expect_err("nothing to read");
        assert!(matches!(err, RecordedError::Parse { .. }), "{err}");
    }
}

#[test]
fn accel_unit_contradicted_by_the_median_is_an_error_naming_imu_accel_unit() {
    // Values in m/s² read as g.
    let text = synth_csv(100, ",").replace("1.001", "9.81");
    let err = read7(&text).expect_err("looks like m/s^2");
    assert_eq!(err.key(), Some("imu.accel_unit"));
    // Values in g read as m/s².
    let mut spec = spec7();
    spec.accel_unit = AccelUnit::MPerS2;
    let err = read_csv_imu_bytes(synth_csv(100, ",").as_bytes(), "x.csv", &spec).expect_err("looks like g");
    assert_eq!(err.key(), Some("imu.accel_unit"));
    assert!(err.to_string().contains("looks like g"));
    // And m/s² values said to be m/s² read as is.
    let text = synth_csv(100, ",").replace("1.001", "9.81");
    let (imu, _) = read_csv_imu_bytes(text.as_bytes(), "x.csv", &spec).expect("consistent");
    assert_eq!(imu.rows[0].accel[2], 9.81);
}

#[test]
fn mixing_rate_and_increment_columns_is_an_error_naming_imu_columns() {
    let spec = CsvImuSpec::from_words("ax,ay,az,dthx,dthy,dthz,t", "g", "deg", "clock-ms").expect("words");
    let err = read_csv_imu_bytes(synth_csv(10, ",").as_bytes(), "x.csv", &spec).expect_err("mixed");
    assert_eq!(err.key(), Some("imu.columns"));
    assert!(err.to_string().contains("mixed"));
}

#[test]
fn increments_and_gps_week_sow_columns_convert_to_si_and_gps_seconds() {
    let spec =
        CsvImuSpec::from_words("week t - dthx dthy dthz dvx dvy dvz", "m/s", "deg", "gps-week-sow").expect("spec");
    let text = "2381 408640.000 x 0.18 0 0 0.01 0 -0.049\n2381 408640.005 x 0.18 0 0 0.01 0 -0.049\n";
    let (imu, rep) = read_csv_imu_bytes(text.as_bytes(), "inc.txt", &spec).expect("reads");
    assert!(imu.increments);
    assert!(rep.skipped.is_empty());
    assert_eq!(imu.rows[0].t, gps_from_week_sow(2381, 408_640.0));
    assert!((imu.rows[0].gyro[0] - 0.18f64.to_radians()).abs() < 1e-15);
    assert_eq!(imu.rows[1].accel, [0.01, 0.0, -0.049]);
}

#[test]
fn unit_and_time_words_parse_and_list_the_valid_words_on_error() {
    assert_eq!(AccelUnit::parse("m/s^2"), Ok(AccelUnit::MPerS2));
    assert_eq!(GyroUnit::parse("rad"), Ok(GyroUnit::Rad));
    assert_eq!(TimeColumns::parse("unix-s"), Ok(TimeColumns::UnixS));
    let e = AccelUnit::parse("ft/s").expect_err("unknown");
    assert!(e.contains("\"g\", \"m/s^2\", \"m/s\""), "{e}");
    assert!(GyroUnit::parse("rpm").expect_err("unknown").contains("deg/s"));
    assert!(TimeColumns::parse("tai").expect_err("unknown").contains("clock-ms"));
    let spec = CsvImuSpec::from_words("ax,ay,az,gx,gy,gz,t,q", "g", "deg/s", "clock-ms").expect("words");
    let err = read_csv_imu_bytes(b"1", "x", &spec).expect_err("unknown column");
    assert_eq!(err.key(), Some("imu.columns"));
}

#[test]
fn csv_imu_survives_random_mutations_and_truncations_of_the_real_file() {
    let real = real_bytes("imu_1730.csv");
    let head = &real[..6000];
    let mut rng = Lcg(7);
    for _ in 0..300 {
        let b = mutate(&mut rng, head);
        assert_error_or_report(read_csv_imu_bytes(&b, "m.csv", &spec7()).map(|r| r.1));
    }
    // Truncated anywhere: either read with the cut line reported, or a clear error.
    for _ in 0..200 {
        let cut = 1 + rng.below(head.len() - 1);
        match read_csv_imu_bytes(&head[..cut], "t.csv", &spec7()) {
            Ok((imu, rep)) => {
                assert!(!imu.rows.is_empty());
                assert!(rep.skipped.iter().any(|s| s.line == Some(1)));
            }
            Err(e) => assert!(matches!(e, RecordedError::Parse { .. }), "{e}"),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]
    #[test]
    fn csv_imu_never_panics_on_random_bytes(b in proptest::collection::vec(any::<u8>(), 0..600)) {
        let _ = read_csv_imu_bytes(&b, "r.csv", &spec7());
    }
    #[test]
    fn rtklib_pos_never_panics_on_random_bytes(b in proptest::collection::vec(any::<u8>(), 0..600)) {
        let _ = read_rtklib_pos_bytes(&b, "r.pos");
    }
    #[test]
    fn time_tag_never_panics_on_random_bytes(b in proptest::collection::vec(any::<u8>(), 0..300)) {
        let mut v = b"TIMETAG RTKLIB".to_vec();
        v.extend(b);
        let _ = read_time_tag_bytes(&v, "r.tag");
    }
    #[test]
    fn nmea_never_panics_on_random_bytes(b in proptest::collection::vec(any::<u8>(), 0..600)) {
        let _ = read_nmea_bytes(&b, "r.nmea", &NmeaOptions { date: Some((2025, 8, 28)), uere_m: 3.0 });
    }
}

// ---------------------------------------------------------------- RTKLIB time tag

#[test]
fn real_time_tag_has_9560_records_ending_at_134271_ms() {
    let (tag, rep) = read_time_tag(&walk("imu_1730.csv.tag")).expect("reads");
    assert_eq!(tag.header, "TIMETAG RTKLIB EX");
    assert_eq!(tag.ticks_ms.len(), 9_560);
    assert_eq!(tag.byte_positions.len(), 9_560);
    assert_eq!(tag.ticks_ms.last(), Some(&134_271));
    assert!(rep.skipped.is_empty());
    let start = gps_from_gpst_calendar(2025, 8, 28, 17, 30, 40.961);
    assert!((tag.start_gps_s - start).abs() < 5e-4, "{} vs {start}", tag.start_gps_s);
    assert!((tag.end_gps_s() - (tag.start_gps_s + 134.271)).abs() < 1e-9);
    // The rtklibexplorer mapping of the CSV's clock onto [start, end].
    let (imu, _) = read_csv_imu(&walk("imu_1730.csv"), &spec7()).expect("csv");
    let (t0, t1) = (imu.rows[0].t, imu.rows[imu.rows.len() - 1].t);
    let f = tag.map_linear(t0, t1);
    assert_eq!(f(t0), tag.start_gps_s);
    assert!((f(t1) - tag.end_gps_s()).abs() < 1e-6);
    assert!((f(0.5 * (t0 + t1)) - 0.5 * (tag.start_gps_s + tag.end_gps_s())).abs() < 1e-6);
}

fn synth_tag(ticks: &[u32]) -> Vec<u8> {
    let mut b = vec![0u8; 60];
    b[..20].copy_from_slice(b"TIMETAG RTKLIB demo5");
    b.extend(7u32.to_le_bytes());
    b.extend(1_756_402_240u32.to_le_bytes());
    b.extend(0.25f64.to_le_bytes());
    for (i, t) in ticks.iter().enumerate() {
        b.extend(t.to_le_bytes());
        b.extend((i as u32 * 100).to_le_bytes());
    }
    b
}

#[test]
fn time_tag_trailing_partial_record_is_skipped_with_its_byte_offset() {
    let mut b = synth_tag(&[0, 10, 20]);
    b.extend([1, 2, 3]);
    let (tag, rep) = read_time_tag_bytes(&b, "p.tag").expect("reads");
    assert_eq!(tag.ticks_ms, vec![0, 10, 20]);
    assert_eq!(tag.tick_f, 7);
    assert_eq!(tag.header, "TIMETAG RTKLIB demo5");
    assert_eq!(rep.skipped.len(), 1);
    assert_eq!(rep.skipped[0].byte, Some(76 + 24));
    assert_eq!(rep.skipped[0].reason, "trailing partial record (3 of 8 bytes)");
    assert_eq!(rep.summary()[1], "byte 100: trailing partial record (3 of 8 bytes), skipped");
}

#[test]
fn time_tag_backward_ticks_are_dropped_and_counted() {
    let b = synth_tag(&[0, 10, 5, 8, 20]);
    let (tag, rep) = read_time_tag_bytes(&b, "b.tag").expect("reads");
    assert_eq!(tag.ticks_ms, vec![0, 10, 20]);
    assert_eq!(rep.count_reason("tick went backwards"), 2);
    assert_eq!(rep.skipped[0].byte, Some(76 + 16));
}

#[test]
fn time_tag_short_file_and_bad_magic_are_errors_with_offsets() {
    let b = synth_tag(&[]);
    let err = read_time_tag_bytes(&b[..50], "s.tag").expect_err("short");
    assert!(matches!(err, RecordedError::Corrupt { offset: 50, .. }), "{err}");
    let mut bad = b.clone();
    bad[0] = b'X';
    let err = read_time_tag_bytes(&bad, "m.tag").expect_err("magic");
    assert!(matches!(err, RecordedError::Corrupt { offset: 0, .. }));
    assert!(err.to_string().starts_with("m.tag: byte 0: not an RTKLIB time-tag file"), "{err}");
    let mut nan = b;
    nan[68..76].copy_from_slice(&f64::NAN.to_le_bytes());
    assert!(matches!(read_time_tag_bytes(&nan, "n.tag"), Err(RecordedError::Corrupt { offset: 68, .. })));
}

#[test]
fn time_tag_truncated_anywhere_reads_or_fails_clearly() {
    let real = real_bytes("imu_1730.csv.tag");
    let mut rng = Lcg(11);
    for _ in 0..300 {
        let cut = rng.below(real.len());
        match read_time_tag_bytes(&real[..cut], "t.tag") {
            Ok((tag, rep)) => {
                assert_eq!(tag.ticks_ms.len(), (cut - 76) / 8);
                assert_eq!(rep.skipped.len(), usize::from(!(cut - 76).is_multiple_of(8)));
            }
            Err(e) => {
                assert!(cut < 76);
                assert!(matches!(e, RecordedError::Corrupt { .. }));
            }
        }
        let m = mutate(&mut rng, &real[..2000]);
        let _ = read_time_tag_bytes(&m, "m.tag");
    }
}

// ---------------------------------------------------------------- RTKLIB .pos

#[test]
fn real_pos_file_has_536_epochs_349_fixed_187_float() {
    let (pos, rep) = read_rtklib_pos(&walk("gnss_1730_sf.pos")).expect("reads");
    assert_eq!(pos.records.len(), 536);
    assert!(rep.skipped.is_empty(), "{:?}", rep.summary());
    assert!(pos.header_found);
    assert_eq!((pos.time_system, pos.format), (PosTimeSystem::Gpst, PosFormat::LlhDeg));
    let r0 = pos.records[0];
    assert_eq!(r0.line, 2);
    assert!((r0.t_gps_s - gps_from_gpst_calendar(2025, 8, 28, 17, 30, 39.749)).abs() < 1e-6);
    let last = pos.records[535];
    assert!((last.t_gps_s - gps_from_gpst_calendar(2025, 8, 28, 17, 32, 53.499)).abs() < 1e-6);
    assert!((r0.lat_rad - 40.0966916f64.to_radians()).abs() < 1e-12);
    assert!((r0.lon_rad - (-105.1471665f64).to_radians()).abs() < 1e-12);
    assert_eq!(r0.h_m, 1601.435);
    assert_eq!((r0.q, r0.ns), (1, 25));
    assert_eq!(r0.std_ned_m, [0.0098995, 0.0098995, 0.01]);
    assert_eq!(r0.vel_ned_m_s, Some([0.001, -0.002, -0.027]));
    assert_eq!(r0.ratio, Some(0.0));
    let fixed = pos.records.iter().filter(|r| r.q == 1).count();
    let float = pos.records.iter().filter(|r| r.q == 2).count();
    assert_eq!((fixed, float), (349, 187));
    assert_eq!(super::rtklib_pos::solution_type(1), Some(SolutionType::RtkFixed));
    assert_eq!(super::rtklib_pos::solution_type(5), Some(SolutionType::Single));
    assert_eq!(super::rtklib_pos::solution_type(0), None);
}

#[test]
fn pos_xyz_output_is_converted_to_geodetic_with_covariance_rotated_to_ned() {
    // At lat 0, lon 0: north = +z ECEF, east = +y, down = −x.
    let text = "% program   : RTKLIB\n%  GPST          x-ecef(m)      y-ecef(m)      z-ecef(m)   Q  ns   sdx(m)   sdy(m)   sdz(m)  sdxy(m)  sdyz(m)  sdzx(m) age(s)  ratio\n\
                2025/08/28 17:30:39.749  6378237.0000  0.0000  0.0000   5  9  1.0000  2.0000  3.0000  0.0000  0.0000  0.0000  0.00  0.0\n";
    let (pos, _) = read_rtklib_pos_bytes(text.as_bytes(), "x.pos").expect("reads");
    assert_eq!(pos.format, PosFormat::Xyz);
    let r = pos.records[0];
    assert!(r.lat_rad.abs() < 1e-12 && r.lon_rad.abs() < 1e-12);
    assert!((r.h_m - 100.0).abs() < 1e-6);
    for (a, b) in r.std_ned_m.iter().zip([3.0, 2.0, 1.0]) {
        assert!((a - b).abs() < 1e-9, "{:?}", r.std_ned_m);
    }
    assert_eq!(r.q, 5);
    // Cross terms (signed square roots) enter the rotation.
    let text2 = text
        .replace("1.0000  2.0000  3.0000  0.0000  0.0000  0.0000", "1.0000  1.0000  1.0000  0.0000  0.5000  0.0000");
    let (pos2, _) = read_rtklib_pos_bytes(text2.as_bytes(), "x.pos").expect("reads");
    assert_eq!(pos2.records[0].std_ned_m[0], 1.0);
}

#[test]
fn ecef_to_geodetic_round_trips_from_equator_to_pole() {
    for &(lat, lon, h) in
        &[(0.0, 0.0, 0.0), (40.1, -105.1, 1601.4), (-89.9999, 10.0, -50.0), (90.0, 0.0, 2000.0), (45.0, 170.0, 2.0e7)]
    {
        let p = egi_kernels::earth::ecef_from_geodetic(f64::to_radians(lat), f64::to_radians(lon), h);
        let (la, lo, hh) = egi_kernels::earth::geodetic_from_ecef(&p);
        assert!((la.to_degrees() - lat).abs() < 1e-9, "{lat}: {}", la.to_degrees());
        if lat.abs() < 90.0 {
            assert!((lo.to_degrees() - lon).abs() < 1e-9);
        }
        assert!((hh - h).abs() < 1e-4, "{h}: {hh}");
    }
}

#[test]
fn pos_utc_week_tow_and_dms_variants_read_the_same_epoch() {
    let t = gps_from_gpst_calendar(2025, 8, 28, 17, 30, 39.75);
    let gpst = "%  GPST  latitude(deg) longitude(deg) height(m) Q ns sdn(m) sde(m) sdu(m) sdne(m) sdeu(m) sdun(m) age(s) ratio\n\
                2025/08/28 17:30:39.750   40.0966916 -105.1471665 1601.4350 1 25 0.0099 0.0099 0.0100 0 0 0 0.0 3.2\n";
    let utc = "%  UTC  latitude(deg) longitude(deg) height(m) Q ns sdn(m) sde(m) sdu(m) sdne(m) sdeu(m) sdun(m) age(s) ratio\n\
               2025/08/28 17:30:21.750   40.0966916 -105.1471665 1601.4350 1 25 0.0099 0.0099 0.0100 0 0 0 0.0 3.2\n";
    let tow = "%  GPST  latitude(deg) longitude(deg) height(m) Q ns sdn(m) sde(m) sdu(m) sdne(m) sdeu(m) sdun(m) age(s) ratio\n\
               2381 408639.750   40.0966916 -105.1471665 1601.4350 1 25 0.0099 0.0099 0.0100 0 0 0 0.0 3.2\n";
    // 40.0966916° = 40° 05' 48.08976"; −105.1471665° = −105° 08' 49.7994".
    let dms = "%  GPST                  latitude(d'\")   longitude(d'\")  height(m)   Q  ns   sdn(m)   sde(m)   sdu(m)  sdne(m)  sdeu(m)  sdun(m) age(s)  ratio\n\
               2025/08/28 17:30:39.750   40 05 48.08976 -105 08 49.79940 1601.4350 1 25 0.0099 0.0099 0.0100 0 0 0 0.0 3.2\n";
    for (name, text) in [("gpst", gpst), ("utc", utc), ("tow", tow), ("dms", dms)] {
        let (pos, rep) = read_rtklib_pos_bytes(text.as_bytes(), name).expect(name);
        assert!(rep.skipped.is_empty(), "{name}: {:?}", rep.skipped);
        let r = pos.records[0];
        assert!((r.t_gps_s - t).abs() < 1e-6, "{name}: {} vs {t}", r.t_gps_s);
        assert!((r.lat_rad.to_degrees() - 40.0966916).abs() < 1e-9, "{name}");
        assert!((r.lon_rad.to_degrees() + 105.1471665).abs() < 1e-9, "{name}");
        assert_eq!(r.ratio, Some(3.2));
        assert_eq!(r.vel_ned_m_s, None);
    }
    assert_eq!(read_rtklib_pos_bytes(dms.as_bytes(), "d").expect("dms").0.format, PosFormat::LlhDms);
    assert_eq!(read_rtklib_pos_bytes(utc.as_bytes(), "u").expect("utc").0.time_system, PosTimeSystem::Utc);
    let _ = gps_from_utc;
}

#[test]
fn pos_enu_baseline_output_is_an_error_asking_for_llh_or_xyz() {
    let text = "%  GPST  e-baseline(m) n-baseline(m) u-baseline(m) Q ns sde(m) sdn(m) sdu(m) sden(m) sdnu(m) sdue(m) age(s) ratio baseline(m)\n\
                2025/08/28 17:30:39.750  1.0 2.0 3.0 1 25 0.01 0.01 0.01 0 0 0 0 3 3.7\n";
    let err = read_rtklib_pos_bytes(text.as_bytes(), "e.pos").expect_err("enu");
    let msg = err.to_string();
    assert!(msg.contains("llh or xyz") && msg.contains("out-solformat") && msg.starts_with("e.pos:1:"), "{msg}");
}

#[test]
fn pos_bad_lines_are_skipped_with_their_line_numbers() {
    let real = String::from_utf8(real_bytes("gnss_1730_sf.pos")).expect("utf8");
    let mut lines: Vec<String> = real.lines().map(str::to_string).collect();
    lines[10] = lines[10].replacen("40.0966916", "nan", 1); // line 11
    lines[20] = "2025/08/28 17:30:44.500 0.0 0.0 0.0 0 0 0 0 0 0 0 0 0 0".to_string(); // line 21: zero garbage
    lines[30] = lines[5].clone(); // line 31: backwards in time
    let cut = lines.len() - 1;
    lines[cut].truncate(60); // last line cut
    let (pos, rep) = read_rtklib_pos_bytes(lines.join("\n").as_bytes(), "b.pos").expect("reads");
    assert_eq!(pos.records.len(), 536 - 4);
    let got: Vec<(Option<usize>, String)> = rep.skipped.iter().map(|s| (s.line, s.reason.clone())).collect();
    assert_eq!(got[0], (Some(11), "NaN or infinite value in column latitude".to_string()));
    assert_eq!(got[1], (Some(21), "zero position".to_string()));
    assert_eq!(got[2], (Some(31), "time went backwards".to_string()));
    assert_eq!(got[3].0, Some(537));
    assert!(got[3].1.starts_with("cut line ("), "{}", got[3].1);
}

#[test]
fn pos_survives_random_mutations_and_truncations() {
    let real = real_bytes("gnss_1730_sf.pos");
    let head = &real[..3000];
    let mut rng = Lcg(3);
    for _ in 0..300 {
        let b = mutate(&mut rng, head);
        assert_error_or_report(read_rtklib_pos_bytes(&b, "m.pos").map(|r| r.1));
        let cut = rng.below(head.len());
        match read_rtklib_pos_bytes(&head[..cut], "t.pos") {
            Ok((p, rep)) => {
                assert!(!p.records.is_empty());
                assert!(rep.skipped.len() <= 1);
            }
            Err(e) => assert!(matches!(e, RecordedError::Parse { .. })),
        }
    }
}

// ---------------------------------------------------------------- NMEA

fn nmea(body: &str) -> String {
    let cs = body.bytes().fold(0u8, |a, b| a ^ b);
    format!("${body}*{cs:02X}")
}

fn opts() -> NmeaOptions {
    NmeaOptions::default()
}

#[test]
fn gga_with_rmc_date_and_gst_sigma() {
    let text = [
        nmea("GNRMC,173022.00,A,4005.80150,N,10508.82999,W,0.01,,280825,,,D"),
        nmea("GNGGA,173022.00,4005.80150,N,10508.82999,W,4,12,0.8,1618.5,M,-17.1,M,1.0,0000"),
        nmea("GNGST,173022.00,0.5,0.02,0.01,30.0,0.011,0.012,0.025"),
        nmea("GPGGA,173023.00,4005.80150,N,10508.82999,W,5,12,0.8,1618.5,M,-17.1,M,1.0,0000"),
        nmea("GLGSV,3,1,10,65,10,200,30"),
    ]
    .join("\r\n");
    let (n, rep) = read_nmea_bytes(text.as_bytes(), "a.nmea", &opts()).expect("reads");
    assert_eq!(n.fixes.len(), 2);
    assert_eq!(n.date_source, "RMC");
    let f = n.fixes[0];
    assert_eq!(f.line, 2);
    assert_eq!(f.t_gps_s, gps_from_utc(2025, 8, 28, 17, 30, 22.0));
    assert_eq!(f.t_gps_s, gps_from_gpst_calendar(2025, 8, 28, 17, 30, 40.0));
    assert!((f.lat_rad.to_degrees() - (40.0 + 5.8015 / 60.0)).abs() < 1e-12);
    assert!((f.lon_rad.to_degrees() + (105.0 + 8.82999 / 60.0)).abs() < 1e-12);
    assert!((f.h_m - 1601.4).abs() < 1e-9);
    assert_eq!(
        (f.solution, f.sigma_source, f.std_ned_m),
        (SolutionType::RtkFixed, SigmaSource::Gst, [0.011, 0.012, 0.025])
    );
    let g = n.fixes[1];
    assert_eq!((g.solution, g.sigma_source), (SolutionType::RtkFloat, SigmaSource::Hdop));
    let sh = 0.8 * DEFAULT_UERE_M;
    assert_eq!(g.std_ned_m, [sh, sh, 1.5 * sh]);
    assert_eq!(rep.skipped.len(), 1);
    assert_eq!(rep.skipped[0].line, Some(5));
}

#[test]
fn bad_checksum_no_fix_and_dead_reckoning_are_skipped_with_reasons() {
    let mut bad = nmea("GPGGA,120000.00,4005.8,N,10508.8,W,1,8,1.2,1618.5,M,-17.1,M,,");
    bad.replace_range(bad.len() - 2.., "00");
    let text = [
        bad,
        nmea("GPGGA,120001.00,,,,,0,0,,,M,,M,,"),
        nmea("GPGGA,120002.00,4005.8,N,10508.8,W,6,8,1.2,1618.5,M,-17.1,M,,"),
        nmea("GPGGA,120003.00,4005.8,N,10508.8,W,2,8,1.2,1618.5,M,-17.1,M,,"),
        "GPGGA,120004.00,4005.8,N,10508.8,W,1,8,1.2,1618.5,M,-17.1,M,,".to_string(), // no $
        "$GPGGA,120005.00,4005.8,N,10508.8,W,1,8,1.2,1618.5,M,-17.1,M,,".to_string(), // no checksum: read
    ]
    .join("\n");
    let (n, rep) = read_nmea_bytes(text.as_bytes(), "b.nmea", &NmeaOptions { date: Some((2025, 1, 2)), uere_m: 2.0 })
        .expect("reads");
    assert_eq!(n.date_source, "option");
    assert_eq!(n.fixes.len(), 2);
    assert_eq!(n.fixes[0].solution, SolutionType::Dgnss);
    assert_eq!(n.fixes[0].std_ned_m[0], 1.2 * 2.0);
    assert_eq!(n.fixes[1].solution, SolutionType::Single);
    let got: Vec<(Option<usize>, &str)> = rep.skipped.iter().map(|s| (s.line, s.reason.as_str())).collect();
    assert_eq!(
        got,
        vec![
            (Some(1), "bad checksum"),
            (Some(2), "no fix (quality 0)"),
            (Some(3), "dead reckoning (quality 6), not a GNSS fix"),
            (Some(5), "not an NMEA sentence"),
        ]
    );
}

#[test]
fn nmea_without_a_date_fails_naming_gnss_date() {
    let text = nmea("GPGGA,120003.00,4005.8,N,10508.8,W,2,8,1.2,1618.5,M,-17.1,M,,");
    let err = read_nmea_bytes(text.as_bytes(), "d.nmea", &opts()).expect_err("no date");
    assert_eq!(err.key(), Some("gnss.date"));
    assert!(err.to_string().starts_with("d.nmea:1: "), "{err}");
}

#[test]
fn midnight_rollover_moves_to_the_next_day() {
    let text = [
        nmea("GPGGA,235959.00,4005.8,N,10508.8,W,1,8,1.0,1618.5,M,-17.1,M,,"),
        nmea("GPZDA,235959.50,31,12,2016,00,00"),
        nmea("GPGGA,235960.00,4005.8,N,10508.8,W,1,8,1.0,1618.5,M,-17.1,M,,"),
        nmea("GPGGA,000000.00,4005.8,N,10508.8,W,1,8,1.0,1618.5,M,-17.1,M,,"),
        nmea("GPGGA,000001.00,4005.8,N,10508.8,W,1,8,1.0,1618.5,M,-17.1,M,,"),
    ]
    .join("\n");
    let (n, rep) = read_nmea_bytes(text.as_bytes(), "m.nmea", &opts()).expect("reads");
    assert!(rep.skipped.is_empty(), "{:?}", rep.skipped);
    assert_eq!(n.date_source, "ZDA");
    let t: Vec<f64> = n.fixes.iter().map(|f| f.t_gps_s).collect();
    let t0 = gps_from_utc(2016, 12, 31, 23, 59, 59.0);
    // Across the 2016-12-31 leap second: 23:59:59, 23:59:60, 00:00:00, 00:00:01.
    assert_eq!(t, vec![t0, t0 + 1.0, t0 + 2.0, t0 + 3.0]);
    assert_eq!(t[2], gps_from_utc(2017, 1, 1, 0, 0, 0.0));
}

#[test]
fn nmea_missing_geoid_separation_is_counted() {
    let text = nmea("GPGGA,120003.00,4005.8,N,10508.8,W,1,8,1.2,1618.5,M,,M,,");
    let (n, _) = read_nmea_bytes(text.as_bytes(), "g.nmea", &NmeaOptions { date: Some((2025, 8, 28)), uere_m: 3.0 })
        .expect("reads");
    assert_eq!(n.geoid_separation_missing, 1);
    assert_eq!(n.fixes[0].h_m, 1618.5);
}

#[test]
fn nmea_survives_random_mutations_and_truncations() {
    let mut lines = Vec::new();
    for i in 0..40 {
        let tod = format!("2359{:02}.00", 20 + i);
        lines.push(nmea(&format!("GNRMC,{tod},A,4005.80150,N,10508.82999,W,0.01,,280825,,,D")));
        lines.push(nmea(&format!("GNGGA,{tod},4005.80150,N,10508.82999,W,4,12,0.8,1618.5,M,-17.1,M,1.0,0000")));
        lines.push(nmea(&format!("GNGST,{tod},0.5,0.02,0.01,30.0,0.011,0.012,0.025")));
    }
    let text = lines.join("\r\n").into_bytes();
    let mut rng = Lcg(5);
    let o = NmeaOptions::default();
    for _ in 0..300 {
        let b = mutate(&mut rng, &text);
        assert_error_or_report(read_nmea_bytes(&b, "m.nmea", &o).map(|r| r.1));
        let cut = rng.below(text.len());
        match read_nmea_bytes(&text[..cut], "t.nmea", &o) {
            Ok((n, rep)) => {
                assert!(!n.fixes.is_empty());
                assert!(rep.skipped.len() <= 1);
            }
            Err(e) => assert!(matches!(e, RecordedError::Parse { .. })),
        }
    }
}

fn highway(name: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/datasets/real-drives/comma2k19-highway")
        .join(name);
    assert!(p.exists(), "real data file {} is missing (it must be there for these tests)", p.display());
    p
}

/// The comma2k19 u-blox log: `gps_week, gps_sow_logged, utc_ms, lat_deg, lon_deg, alt_m, …`.
fn ublox_spec(fix_on_change: bool) -> CsvGnssSpec {
    CsvGnssSpec {
        columns: ["-", "-", "t", "lat_deg", "lon_deg", "height_m", "-", "-"].iter().map(|s| s.to_string()).collect(),
        time: TimeColumns::UnixS,
        time_scale: 1e-3,
        fix_on_change,
    }
}

#[test]
fn csv_gnss_reads_the_real_ublox_log_on_its_fix_epochs() {
    let (g, rep) = read_csv_gnss(&highway("gnss_ublox.csv"), &ublox_spec(false)).expect("reads");
    assert_eq!(g.rows.len(), 579);
    assert_eq!(rep.records, 579);
    assert_eq!(rep.count_reason("header line"), 1);
    // UNIX ms → s: 2018-08-02 16:14:48.299 UTC
    assert!((g.rows[0].t - 1_533_226_488.299).abs() < 1e-6, "{}", g.rows[0].t);
    assert!((g.rows[0].lat_rad.to_degrees() - 37.7209977).abs() < 1e-9);
    assert!((g.rows[0].lon_rad.to_degrees() + 122.4723053).abs() < 1e-9);
    assert!(g.rows.iter().all(|r| r.std_ned_m.is_none()));
    let dt: Vec<f64> = g.rows.windows(2).map(|w| w[1].t - w[0].t).collect();
    assert!(dt.iter().all(|d| *d > 0.05 && *d < 0.25), "about 10 Hz");
}

#[test]
fn csv_gnss_judges_missing_positions_held_rows_sigma_and_degrees() {
    let spec = |cols: &str, hold: bool| CsvGnssSpec {
        columns: cols.split(',').map(str::to_string).collect(),
        time: TimeColumns::GpsSow,
        time_scale: 1.0,
        fix_on_change: hold,
    };
    let held = "t,lat,lon,h\n1,,,\n2,nan,nan,nan\n3,47.1,8.5,400\n4,47.1,8.5,400\n5,47.2,8.5,400\n6,47.2,8.5,400\n";
    let (g, rep) = read_csv_gnss_bytes(held.as_bytes(), "h.csv", &spec("t,lat_deg,lon_deg,height_m", true)).unwrap();
    assert_eq!(g.rows.iter().map(|r| r.t).collect::<Vec<_>>(), vec![3.0, 5.0]);
    assert_eq!((g.repeated_rows, g.rows_without_fix), (2, 2));
    assert_eq!(rep.count_reason("no fix"), 2);
    let (g, _) = read_csv_gnss_bytes(held.as_bytes(), "h.csv", &spec("t,lat_deg,lon_deg,height_m", false)).unwrap();
    assert_eq!(g.rows.len(), 4, "without fix_on_change every row with a position is a fix");
    assert_eq!(g.repeated_rows, 2);
    // σ columns: all three or none; a NaN σ skips the row
    let e = read_csv_gnss_bytes(b"1,2,3,4,5", "s.csv", &spec("t,lat_deg,lon_deg,height_m,std_n_m", false))
        .expect_err("one σ column");
    assert_eq!(e.key(), Some("gnss.columns"));
    let text = "1,47,8,400,0.1,0.1,0.2\n2,47,8,400,nan,0.1,0.2\n3,47,8,400,0.1,0.1,0.2\n";
    let (g, rep) = read_csv_gnss_bytes(
        text.as_bytes(),
        "s.csv",
        &spec("t,lat_deg,lon_deg,height_m,std_n_m,std_e_m,std_u_m", false),
    )
    .unwrap();
    assert_eq!(g.rows.len(), 2);
    assert_eq!(g.rows[0].std_ned_m, Some([0.1, 0.1, 0.2]));
    assert_eq!(rep.count_reason("σ"), 1);
    // NMEA ddmm.mmmm is not decimal degrees: the line and the key
    let e = read_csv_gnss_bytes(b"1,4706.12,830.5,400\n", "d.csv", &spec("t,lat_deg,lon_deg,height_m", false))
        .expect_err("ddmm");
    assert!(e.to_string().contains("d.csv:1") && e.key() == Some("gnss.columns"), "{e}");
    // the IMU's columns are skipped, a GNSS-only name unknown to the IMU is not
    let (g, _) =
        read_csv_gnss_bytes(b"9.8,0,0,1,47,8,400\n", "i.csv", &spec("az,gx,gy,t,lat_deg,lon_deg,height_m", false))
            .unwrap();
    assert_eq!(g.rows.len(), 1);
    let e = read_csv_gnss_bytes(b"1", "x", &spec("t,lat_deg,lon_deg,height_m,sats", false)).expect_err("unknown");
    assert_eq!(e.key(), Some("gnss.columns"));
    // time_scale must be a positive factor
    let mut bad = spec("t,lat_deg,lon_deg,height_m", false);
    bad.time_scale = 0.0;
    assert_eq!(read_csv_gnss_bytes(b"1,47,8,400", "x", &bad).expect_err("zero").key(), Some("gnss.time_scale"));
}

#[test]
fn csv_gnss_survives_random_mutations_and_truncations_of_the_real_file() {
    let real = std::fs::read(highway("gnss_ublox.csv")).unwrap();
    let head = &real[..6000];
    let mut rng = Lcg(11);
    for _ in 0..300 {
        let b = mutate(&mut rng, head);
        for hold in [false, true] {
            assert_error_or_report(read_csv_gnss_bytes(&b, "m.csv", &ublox_spec(hold)).map(|r| r.1));
        }
    }
    for _ in 0..200 {
        let cut = 1 + rng.below(head.len() - 1);
        match read_csv_gnss_bytes(&head[..cut], "t.csv", &ublox_spec(false)) {
            Ok((g, _)) => assert!(g.rows.len() <= 100),
            Err(e) => assert!(matches!(e, RecordedError::Parse { .. }), "{e}"),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]
    #[test]
    fn csv_gnss_never_panics_on_random_bytes(b in proptest::collection::vec(any::<u8>(), 0..600)) {
        let _ = read_csv_gnss_bytes(&b, "r.csv", &ublox_spec(true));
    }
}
