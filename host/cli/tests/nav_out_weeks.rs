//! `egi run --nav-out` and `egi smooth --nav-out/--std-out` write each epoch's time as KF-GINS's
//! layout has it: GPS week and seconds of week in the `.nav` (the week from the drive's
//! absolute GPS times, or the week a truth `.nav` names for a KF-GINS drive; 0 when no one
//! knows it), seconds of week in the σ file; and what they write lines up again with the
//! drive's times and with a reference in `egi eval`.

use std::path::{Path, PathBuf};
use std::process::Command;

use egi_datasets::kfgins::{self, ReadMode};
use egi_datasets::recorded::gpstime::{gps_from_week_sow, week_sow_from_gps, WEEK_S};
use egi_datasets::TimeBase;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("egi-cli-weeks-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn egi(args: &[&str]) -> (String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_egi")).args(args).env_remove("EGI_RERUN").output().unwrap();
    let (stdout, stderr) =
        (String::from_utf8_lossy(&out.stdout).to_string(), String::from_utf8_lossy(&out.stderr).to_string());
    assert!(!stderr.contains("panicked"), "egi panicked: {stderr}");
    assert_eq!(out.status.code(), Some(0), "egi {args:?}:\n{stdout}\n{stderr}");
    (stdout, stderr)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A 60 s scenario (20 s standing, then driving) starting at GPS time `t0_s`.
fn scenario(dir: &Path, t0_s: f64) -> PathBuf {
    let text = format!(
        "name = \"weeks\"\ndescription = \"a short drive\"\nseed = 3\nimu = \"imu1000-spec\"\ngnss_env = \"open-sky\"\nlever_arm_body_m = [0.0, 0.0, -1.0]\n\n[start]\nlat_deg = 30.0\nlon_deg = 114.0\nh_m = 20.0\nheading_deg = 30.0\nt0_s = {t0_s:?}\n\n[[segment]]\nkind = \"static\"\nduration_s = 20.0\n\n[[segment]]\nkind = \"accelerate\"\nto_speed_m_s = 10.0\naccel_m_s2 = 1.0\n\n[[segment]]\nkind = \"cruise\"\ndistance_m = 300.0\n"
    );
    let p = dir.join("scenario.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// The first two fields of every line: the week as written, and the seconds of week.
fn week_sow(path: &Path) -> Vec<(String, f64)> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| {
            let mut f = l.split_whitespace();
            (f.next().unwrap().to_string(), f.next().unwrap().parse().unwrap())
        })
        .collect()
}

fn columns(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| l.split_whitespace().map(|f| f.parse().unwrap()).collect())
        .collect()
}

#[test]
fn nav_out_of_an_absolute_time_drive_gives_gps_week_and_seconds_of_week_across_a_rollover() {
    let dir = scratch("absolute");
    // 30 s before the rollover from GPS week 2017 to 2018
    let t0 = gps_from_week_sow(2018, 0.0) - 30.0;
    let mcap = dir.join("d.mcap");
    egi(&["simulate", "--scenario", s(&scenario(&dir, t0)), "--out", s(&mcap)]);
    let drive = egi_datasets::mcap_drive::read_drive_mcap(&mcap).unwrap();
    assert_eq!(drive.time_base(), TimeBase::GpsAbsolute);
    let imu_t: Vec<f64> = drive.imu.iter().map(|s| s.t_s).collect();

    let nav = dir.join("r.nav");
    let (_, err) = egi(&["run", s(&mcap), "--nav-out", s(&nav)]);
    assert!(!err.contains("unknown GPS week"), "{err}");
    let fields = week_sow(&nav);
    for (w, sow) in &fields {
        assert!(w == "2017" || w == "2018", "a whole GPS week: {w}");
        assert!((0.0..WEEK_S).contains(sow), "{sow}");
    }
    // each line is an IMU epoch of the drive, its week and seconds of week exactly those of
    // the epoch's GPS time; the weeks change at the rollover
    let back = kfgins::read_nav_timed(&nav, ReadMode::Strict).unwrap();
    assert_eq!(back.time_base, TimeBase::SecondsOfWeek { week: Some(2017) });
    let a = egi_datasets::timebase::align(back.time_base, back.report.records[0].t_s, drive.time_base(), imu_t[0]);
    for ((w, sow), b) in fields.iter().zip(&back.report.records) {
        let t = b.t_s + a.offset_s;
        assert!(imu_t.binary_search_by(|x| x.total_cmp(&t)).is_ok(), "{t} is no IMU epoch");
        let (ew, esow) = week_sow_from_gps(t);
        assert_eq!((w.as_str(), *sow), (ew.to_string().as_str(), esow));
    }
    let k = fields.iter().position(|f| f.0 == "2018").expect("the drive runs into week 2018");
    assert!(k > 0 && fields[k - 1].0 == "2017" && fields[k..].iter().all(|f| f.0 == "2018"));
    assert!(fields[k - 1].1 > WEEK_S - 0.01 && fields[k].1 < 0.01, "{:?} {:?}", fields[k - 1], fields[k]);

    // the smoother: the same weeks in its .nav, its σ file's first column the same seconds
    let (snav, sstd) = (dir.join("s.nav"), dir.join("s_std.txt"));
    egi(&["smooth", s(&mcap), "--every-n", "20", "--nav-out", s(&snav), "--std-out", s(&sstd)]);
    let (sf, std) = (week_sow(&snav), columns(&sstd));
    assert_eq!(sf.len(), std.len());
    assert!(sf.iter().any(|f| f.0 == "2017") && sf.iter().any(|f| f.0 == "2018"));
    for ((w, sow), row) in sf.iter().zip(&std) {
        assert_eq!(row.len(), 22);
        assert!((row[0] - sow).abs() <= 0.5e-9 + 1e-9, "{} vs {sow}", row[0]);
        assert!(w == "2017" || w == "2018");
    }

    // `egi eval` against the drive's truth, written with weeks or in GPS seconds with week 0
    for (name, base) in [("truth-weeks.nav", TimeBase::GpsAbsolute), ("truth-gps-s.nav", TimeBase::UNKNOWN_WEEK)] {
        let t = dir.join(name);
        kfgins::write_nav_in(&t, &drive.truth, base).unwrap();
        let (out, _) = egi(&["eval", "--nav", s(&nav), "--truth", s(&t)]);
        assert!(out.contains(&format!("({} epochs compared", fields.len() - 1)), "{name}:\n{out}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn nav_out_of_a_kf_gins_drive_writes_the_week_of_its_truth_else_0() {
    let dir = scratch("kf-gins");
    let kf = dir.join("kf");
    egi(&["simulate", "--scenario", s(&scenario(&dir, 456_000.0)), "--kf-gins-out", s(&kf)]);
    let yaml = kf.join("kf-gins.yaml");
    let truth = kf.join("truth.nav");
    // the same truth with GPS week 2017 in its first column, as KF-GINS's truth files have it
    let truth_w = dir.join("truth-2017.nav");
    let text = std::fs::read_to_string(&truth).unwrap();
    std::fs::write(
        &truth_w,
        text.lines().map(|l| format!("2017{}\n", l.strip_prefix('0').unwrap())).collect::<String>(),
    )
    .unwrap();
    let imu_t: Vec<f64> =
        kfgins::read_imu(kf.join("imu.txt"), ReadMode::Strict).unwrap().records.iter().map(|s| s.t_s).collect();

    let nav = dir.join("r.nav");
    let (out, err) = egi(&["run", s(&yaml), "--truth", s(&truth_w), "--nav-out", s(&nav)]);
    assert!(out.contains("epochs compared") && err.contains("now counts seconds of GPS week 2017"), "{out}\n{err}");
    let fields = week_sow(&nav);
    assert!(fields.len() > 10_000);
    for (w, sow) in &fields {
        assert_eq!(w, "2017");
        assert!(imu_t.binary_search_by(|x| x.total_cmp(sow)).is_ok(), "{sow} is no IMU epoch of the file");
    }
    // a drive manifest of the same files with the truth as its reference: the same week
    let m = dir.join("d.toml");
    std::fs::write(
        &m,
        format!(
            "[imu]\npath = {:?}\nformat = \"kf-gins\"\n[gnss]\npath = {:?}\nformat = \"kf-gins\"\n[reference]\npath = {:?}\nformat = \"kf-gins-nav\"\n[imu_noise]\npreset = \"imu1000-spec\"\n[alignment]\nmethod = \"static\"\n",
            s(&kf.join("imu.txt")),
            s(&kf.join("gnss.txt")),
            s(&truth_w)
        ),
    )
    .unwrap();
    let mnav = dir.join("m.nav");
    egi(&["run", s(&m), "--nav-out", s(&mnav)]);
    assert!(week_sow(&mnav).iter().all(|f| f.0 == "2017"));

    // without a week anywhere: week 0 and a note saying so
    let nav0 = dir.join("r0.nav");
    let (_, err) = egi(&["run", s(&yaml), "--nav-out", s(&nav0)]);
    assert!(err.contains("unknown GPS week, so its week column is 0"), "{err}");
    let f0 = week_sow(&nav0);
    assert_eq!(f0.len(), fields.len());
    assert!(f0.iter().zip(&fields).all(|(a, b)| a.0 == "0" && a.1 == b.1), "the same seconds of week");
    // either result against either truth in `egi eval`: the same epochs line up
    for (n, t) in [(&nav, &truth), (&nav0, &truth_w), (&nav, &truth_w)] {
        let (out, _) = egi(&["eval", "--nav", s(n), "--truth", s(t)]);
        assert!(out.contains(&format!("({} epochs compared", fields.len() - 1)), "{n:?} {t:?}:\n{out}");
    }

    // the KF-GINS drop-in writes KF-GINS's layout: week 0 (its files name none), the seconds of
    // week first in all three files, 11, 13 and 22 columns
    egi(&["run", "--kf-gins", s(&yaml)]);
    let o = kf.join("out");
    let (n, e, sd) = (
        columns(&o.join(kfgins::NAV_RESULT_FILE)),
        columns(&o.join(kfgins::IMU_ERR_FILE)),
        columns(&o.join(kfgins::STD_FILE)),
    );
    assert!(!n.is_empty() && n.len() == e.len() && n.len() == sd.len());
    for ((n, e), sd) in n.iter().zip(&e).zip(&sd) {
        assert_eq!((n.len(), e.len(), sd.len()), (11, 13, 22));
        assert_eq!(n[0], 0.0);
        assert!(n[1] > 456_000.0 && n[1] < WEEK_S && e[0] == n[1] && sd[0] == n[1]);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
