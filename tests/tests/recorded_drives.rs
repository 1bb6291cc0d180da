//! Real recordings described by drive manifests (docs/manifests/*.toml, ../shared/datasets/
//! real-drives/): they load, run and align as a user would see them, the ROS 1 bag and its
//! ROS 2 copy are the same drive, and bad manifests are errors that name the key to fix.

use std::path::{Path, PathBuf};

use egi_drive_io::load::{load_drive, LoadedDrive};
use egi_runner::run::{run_instance, PreparedDrive, RunOptions};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("repo root").to_path_buf()
}

fn shared(rel: &str) -> PathBuf {
    let p = repo().parent().expect("above the repo").join("shared/datasets/real-drives").join(rel);
    assert!(p.exists(), "{} is missing: the real recordings are part of the test data", p.display());
    p
}

fn manifest(name: &str) -> LoadedDrive {
    let p = repo().join("docs/manifests").join(name);
    load_drive(&p, None).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn error_of(text: &str) -> String {
    let dir = egi_tests::scratch_dir(&format!(
        "manifest-{:x}",
        text.len() * 31 + text.bytes().map(|b| b as usize).sum::<usize>()
    ));
    let p = dir.join("drive.toml");
    std::fs::write(&p, text).unwrap();
    match load_drive(&p, None) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => format!("{e}"),
    }
}

fn walk_manifest_text() -> String {
    let d = shared("rtklibexplorer-walk");
    format!(
        "[imu]\npath = {:?}\nformat = \"csv\"\ncolumns = [\"ax\", \"ay\", \"az\", \"gx\", \"gy\", \"gz\", \"t\"]\naccel_unit = \"g\"\ngyro_unit = \"deg/s\"\ntime = \"clock-ms\"\ntime_tags = {:?}\nbody_from_imu = [[0, -1, 0], [-1, 0, 0], [0, 0, -1]]\n[gnss]\npath = {:?}\nformat = \"rtklib-pos\"\n",
        d.join("imu_1730.csv").display().to_string(),
        d.join("imu_1730.csv.tag").display().to_string(),
        d.join("gnss_1730_sf.pos").display().to_string()
    )
}

#[test]
fn ros1_bag_and_its_ros2_copy_are_the_same_drive_and_run_alike() {
    let a = manifest("husky-ros1.toml");
    let b = manifest("husky-ros2.toml");
    assert!(a.drive.imu.len() > 11_000, "{} IMU samples", a.drive.imu.len());
    assert_eq!(a.drive.gnss.len(), 989);
    assert_eq!(a.drive.imu, b.drive.imu, "IMU samples differ");
    assert_eq!(a.drive.gnss, b.drive.gnss, "GNSS fixes differ");
    let pa = PreparedDrive::new(&a.drive, &a.base, &a.init).expect("prepare ROS 1");
    let pb = PreparedDrive::new(&b.drive, &b.base, &b.init).expect("prepare ROS 2");
    let ma = run_instance(&pa, &a.base, &RunOptions::default(), &mut |_| {});
    let mb = run_instance(&pb, &b.base, &RunOptions::default(), &mut |_| {});
    assert!(ma.diverged.is_none(), "{:?}", ma.diverged);
    assert!(ma.gnss.count > 500, "{} GNSS updates", ma.gnss.count);
    assert_eq!(ma, mb, "the same drive ran differently");
}

#[test]
fn walk_csv_with_time_tags_reads_reports_cut_lines_and_lands_in_gps_time() {
    let ld = manifest("rtklibexplorer-walk.toml");
    let notes = ld.notes.join("\n");
    assert!(notes.contains("cut line"), "the cut first/last lines are not reported:\n{notes}");
    assert!(notes.contains("first 1,"), "the first line's number is not said:\n{notes}");
    // 2025-08-28 17:30:40.961 GPST (the tag file's start) in GPS seconds
    let start = 1_440_437_440.961;
    let t0 = ld.drive.imu[0].t_s;
    assert!((t0 - start).abs() < 0.05, "first IMU sample at {t0}, the tags start at {start}");
    assert_eq!(ld.drive.gnss.len(), 536);
    let fixed = ld.drive.gnss.iter().filter(|f| f.solution == egi_kernels::SolutionType::RtkFixed).count();
    assert_eq!(fixed, 349);
    // uniform grid: every increment spans the same interval
    let dts: Vec<f64> = ld.drive.imu.windows(2).map(|w| w[1].t_s - w[0].t_s).collect();
    let (lo, hi) = dts.iter().fold((f64::MAX, f64::MIN), |a, d| (a.0.min(*d), a.1.max(*d)));
    assert!(hi - lo < 1e-6, "grid intervals {lo}..{hi}");
    // rates integrated over each grid interval: a dropped row leaves nothing out
    assert_eq!(ld.drive.meta.imu_increment_span, egi_kernels::ImuIncrementSpan::StampInterval);
    // mounting: standing still, the body-frame specific force points up (−z, FRD)
    let f: Vec<f64> = (0..3).map(|i| ld.drive.imu[..300].iter().map(|s| s.dvel_m_s[i]).sum::<f64>()).collect();
    let span = ld.drive.imu[299].t_s - ld.drive.imu[0].t_s;
    assert!(f[2] / span < -9.5 && f[0].abs() / span < 0.5 && f[1].abs() / span < 0.5, "{f:?} over {span} s");
}

#[test]
fn walk_runs_aligned_on_the_gnss_course_because_its_gyro_cannot_gyrocompass() {
    let ld = manifest("rtklibexplorer-walk.toml");
    let p = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).expect("prepare");
    assert!(p.init_note.contains("GNSS-course"), "{}", p.init_note);
    assert!(p.init_note.contains("levelled"), "the static start was not levelled: {}", p.init_note);
    let m = run_instance(&p, &ld.base, &RunOptions::default(), &mut |_| {});
    assert!(m.diverged.is_none(), "{:?}", m.diverged);
    assert!(m.gnss.count > 400, "{} GNSS updates", m.gnss.count);
    assert!(m.zupt.count > 0, "no ZUPT in the standing periods");
    // innovations consistent with the receiver's σ to within an order of magnitude
    let nis = egi_tuner::Term::Nis.value(&m);
    assert!(nis.is_finite() && nis < 20.0, "mean GNSS NIS {nis}");
}

#[test]
fn a_navigation_grade_imu_still_gyrocompasses_under_the_chosen_alignment() {
    let mut ld = egi_drive_io::load::scenario_drive("static", Some(2)).expect("simulate");
    ld.drive.gnss.truncate(ld.drive.gnss.len().min(120));
    let init = egi_runner::run::InitSpec::Choose {
        fine: egi_kernels::align::FineAlignConfig::default(),
        course: egi_kernels::align::CourseAlignConfig::default(),
        allow_gyrocompass: true,
    };
    let p = PreparedDrive::new(&ld.drive, &ld.base, &init).expect("prepare");
    assert!(p.init_note.starts_with("static alignment"), "{}", p.init_note);
}

#[test]
fn a_manifest_error_names_the_key_that_fixes_it() {
    let good = walk_manifest_text();
    // sanity: the good one loads
    let dir = egi_tests::scratch_dir("manifest-good");
    std::fs::write(dir.join("d.toml"), &good).unwrap();
    load_drive(&dir.join("d.toml"), None).expect("the reference manifest loads");

    let cases: Vec<(String, &str)> = vec![
        (good.replace("columns = [\"ax\", \"ay\", \"az\", \"gx\", \"gy\", \"gz\", \"t\"]\n", ""), "imu.columns"),
        (good.replace("time_tags =", "# time_tags ="), "imu.time_tags"),
        (good.replace("format = \"csv\"", "format = \"xls\""), "imu.format"),
        (good.replace("accel_unit = \"g\"", "accel_unit = \"furlong\""), "imu.accel_unit"),
        (good.replace("[0, 0, -1]]", "[0, 0, 1]]"), "imu.body_from_imu"),
        (
            good.replace("[0, 0, -1]]", "[0, 0, -1]]\nbody_from_imu_rpy_deg = [180, 0, -90]"),
            "imu.body_from_imu_rpy_deg",
        ),
        (good.replace("[0, 0, -1]]", "[0, 0, -2]]"), "imu.body_from_imu"),
        (good.replace("time = \"clock-ms\"", "time = \"clock-s\""), "imu.time"),
        (good.replace("imu_1730.csv\"", "no-such-file.csv\""), "imu.path"),
        (format!("{good}\n[alignment]\nmethod = \"telepathy\"\n"), "alignment.method"),
        (format!("{good}\n[imu_noise]\npreset = \"unobtainium\"\n"), "imu_noise.preset"),
        (format!("{good}\n[imu_noise]\npreset = \"adis16465\"\narw_deg_sqrt_hz = 0.1\n"), "imu_noise"),
        (good.replace("format = \"rtklib-pos\"", "format = \"rtklib-pos\"\ndate = \"2025-08-28\""), "gnss.date"),
        (good.replace("time = \"clock-ms\"", "time = \"clock-ms\"\nincrements = \"sometimes\""), "imu.increments"),
    ];
    for (text, key) in cases {
        let e = error_of(&text);
        assert!(e.contains(&format!("`{key}`")), "expected the key `{key}` in: {e}");
        assert!(e.contains("drive.toml"), "the manifest is not named: {e}");
    }
    // a misspelt key: the TOML error names the line and the key
    let e = error_of(&good.replace("accel_unit", "acel_unit"));
    assert!(e.contains("acel_unit") && e.contains("line"), "{e}");
    // GPS seconds of week on a logger clock: no overlap with the GNSS, said with both spans
    let e =
        error_of(&good.replace("time = \"clock-ms\"", "time = \"gps-sow\"").replace("time_tags =", "# time_tags ="));
    assert!(e.contains("do not overlap"), "{e}");
}

#[test]
fn truncated_and_mutated_recordings_are_reported_or_refused_never_a_panic() {
    let d = shared("rtklibexplorer-walk");
    let csv = std::fs::read(d.join("imu_1730.csv")).unwrap();
    let pos = std::fs::read(d.join("gnss_1730_sf.pos")).unwrap();
    let dir = egi_tests::scratch_dir("manifest-truncated");
    std::fs::copy(d.join("imu_1730.csv.tag"), dir.join("imu.csv.tag")).unwrap();
    let text = walk_manifest_text()
        .replace(&d.join("imu_1730.csv.tag").display().to_string(), "imu.csv.tag")
        .replace(&d.join("imu_1730.csv").display().to_string(), "imu.csv")
        .replace(&d.join("gnss_1730_sf.pos").display().to_string(), "gnss.pos");
    std::fs::write(dir.join("d.toml"), &text).unwrap();
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = |n: usize| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state % n as u64) as usize
    };
    for case in 0..24 {
        let mut c = csv.clone();
        let mut p = pos.clone();
        match case % 3 {
            0 => c.truncate(next(c.len())),
            1 => p.truncate(next(p.len())),
            _ => {
                for _ in 0..20 {
                    let i = next(c.len());
                    c[i] = next(256) as u8;
                }
            }
        }
        std::fs::write(dir.join("imu.csv"), &c).unwrap();
        std::fs::write(dir.join("gnss.pos"), &p).unwrap();
        match load_drive(&dir.join("d.toml"), None) {
            Ok(ld) => {
                if case % 3 == 0 && c.len() < csv.len() {
                    assert!(ld.drive.imu.len() < 22_374, "a truncated CSV gave as many samples");
                }
            }
            Err(e) => {
                let s = e.to_string();
                assert!(s.contains("d.toml") || s.contains("imu.csv") || s.contains("gnss.pos"), "unnamed error: {s}");
            }
        }
    }
}

#[test]
fn kf_gins_files_in_a_manifest_take_the_known_delay_and_switch_the_constraints_on() {
    let mut spec = egi_datasets::sim::SimSpec::preset("open-sky");
    spec.duration_override_s = Some(300.0);
    let d = egi_datasets::sim::simulate(&spec).expect("simulate");
    let dir = egi_tests::scratch_dir("manifest-kfgins");
    let p = egi_host::export::write_kf_gins_triplet(&d, &dir, &egi_kernels::ImuNoise::kf_gins_demo(), 1.0)
        .expect("write the KF-GINS files");
    let text = format!(
        "[imu]\npath = {:?}\nformat = \"kf-gins\"\ntime_offset_ms = 10\n[gnss]\npath = {:?}\nformat = \"kf-gins\"\nlever_arm_body_m = [0.1, 0.0, -0.8]\n[imu_noise]\npreset = \"imu1000-spec\"\n[updates]\nnhc_enabled = true\nzupt_enabled = false\n",
        p.imu.display().to_string(),
        p.gnss.display().to_string()
    );
    let mp = dir.join("kfgins.toml");
    std::fs::write(&mp, &text).unwrap();
    let ld = load_drive(&mp, None).expect("load");
    let raw = egi_datasets::kfgins::read_imu(&p.imu, egi_datasets::kfgins::ReadMode::Strict).unwrap().records;
    assert_eq!(ld.drive.imu.len(), raw.len());
    for (a, b) in ld.drive.imu.iter().zip(&raw) {
        assert!((a.t_s - (b.t_s - 0.010)).abs() < 1e-9, "stamp {} vs file {}", a.t_s, b.t_s);
        assert_eq!(a.dtheta_rad, b.dtheta_rad);
    }
    assert!(ld.base.updates.nhc_enabled && !ld.base.updates.zupt_enabled);
    assert_eq!(ld.base.lever_arm_body_m, [0.1, 0.0, -0.8]);
    // KF-GINS files hold the sensor's own increments: a dropped one is filled in; a logger
    // whose increments are rates × the stamp interval says so with imu.increments
    use egi_kernels::ImuIncrementSpan::{SampleInterval, StampInterval};
    assert_eq!(ld.drive.meta.imu_increment_span, SampleInterval);
    let mp2 = dir.join("kfgins-stamp.toml");
    std::fs::write(
        &mp2,
        text.replace("time_offset_ms = 10\n", "time_offset_ms = 10\nincrements = \"stamp-interval\"\n"),
    )
    .unwrap();
    let ld2 = load_drive(&mp2, None).expect("load with imu.increments");
    assert_eq!(ld2.drive.meta.imu_increment_span, StampInterval);
    assert!(ld2.notes.iter().any(|n| n.contains("imu.increments")), "the override is said: {:?}", ld2.notes);
    let pd = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).expect("prepare");
    assert_eq!(pd.imu_increment_span, SampleInterval, "the prepared drive tells its filters");
    assert!(pd.init_note.contains("static alignment"), "a navigation-grade preset gyrocompasses: {}", pd.init_note);
    let m = run_instance(&pd, &ld.base, &RunOptions::default(), &mut |_| {});
    assert!(
        m.diverged.is_none() && m.nhc.count > 0,
        "{:?}, NHC {}, {} steps, {}",
        m.diverged,
        m.nhc.count,
        m.steps,
        pd.init_note
    );
}

/// A 20 s recording gap cut into the walk's CSV (the logger paused, the GNSS went on): the
/// filter coasts across it, says so, and ends where the uncut run ends; mechanizing the first
/// increment after the gap over the whole gap (the old behaviour) free-fell at g for 20 s.
#[test]
fn a_gap_cut_into_the_walk_csv_is_coasted_and_the_run_ends_where_the_uncut_one_does() {
    let d = shared("rtklibexplorer-walk");
    let csv = std::fs::read_to_string(d.join("imu_1730.csv")).unwrap();
    let clock_ms = |line: &str| line.rsplit(',').next().and_then(|t| t.trim().parse::<f64>().ok());
    let t0 = csv.lines().find_map(clock_ms).unwrap();
    let (from, to) = (t0 + 60_000.0, t0 + 80_000.0);
    let cut: String =
        csv.lines().filter(|l| clock_ms(l).is_none_or(|t| t <= from || t >= to)).map(|l| format!("{l}\n")).collect();
    assert!(csv.lines().count() - cut.lines().count() > 2000, "nothing cut");
    let dir = egi_tests::scratch_dir("walk-gap");
    std::fs::write(dir.join("imu.csv"), cut).unwrap();
    std::fs::copy(d.join("imu_1730.csv.tag"), dir.join("imu.csv.tag")).unwrap();
    let text = walk_manifest_text()
        .replace(&d.join("imu_1730.csv.tag").display().to_string(), "imu.csv.tag")
        .replace(&d.join("imu_1730.csv").display().to_string(), "imu.csv")
        + "[updates]\nnhc_enabled = false\n[imu_noise]\npreset = \"adis16465\"\n";
    std::fs::write(dir.join("d.toml"), &text).unwrap();
    let run = |ld: &LoadedDrive| {
        let p = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).expect("prepare");
        run_instance(&p, &ld.base, &RunOptions::default(), &mut |_| {})
    };
    let whole = run(&manifest("rtklibexplorer-walk.toml"));
    let ld = load_drive(&dir.join("d.toml"), None).unwrap_or_else(|e| panic!("{e}"));
    assert!(ld.notes.iter().any(|n| n.contains("gaps longer than 10 sample intervals")), "{:?}", ld.notes);
    let m = run(&ld);
    assert!(m.diverged.is_none(), "{:?}", m.diverged);
    assert_eq!(m.gaps.count, 1, "{:?}", m.gaps);
    assert!((m.gaps.longest_s - 20.0).abs() < 0.1, "{:?}", m.gaps);
    assert_eq!(whole.gaps.count, 0);
    let (a, b) = (whole.final_nav.unwrap(), m.final_nav.unwrap());
    let e = egi_kernels::earth::ned_offset_m(a.lat_rad, a.lon_rad, a.h_m, b.lat_rad, b.lon_rad, b.h_m);
    assert!(e.x.hypot(e.y) < 0.5 && e.z.abs() < 1.0, "the runs end {e:?} m apart");
    // (the GNSS judgment excludes the first fixes after the coast, 12 of them, where the walker's
    // 20 s of unknown motion lies beyond the coast's covariance; its way back takes the rest, and
    // the run ends where the uncut one does, above)
    assert!(
        m.gnss.rejected <= whole.gnss.rejected + 15,
        "{} fixes gated out (uncut: {})",
        m.gnss.rejected,
        whole.gnss.rejected
    );
}

/// `body_from_imu` as axis letters: the walk's mounting as `"lbu"` (its x points left, y back,
/// z up) reads the same drive as its matrix; a left-handed triple and an unknown letter are
/// errors that name the key.
#[test]
fn body_from_imu_takes_axis_letters_as_the_matrix_it_names() {
    let text = walk_manifest_text();
    let matrix = "body_from_imu = [[0, -1, 0], [-1, 0, 0], [0, 0, -1]]";
    assert!(text.contains(matrix));
    let dir = egi_tests::scratch_dir("manifest-axes");
    let load = |t: &str, name: &str| {
        let p = dir.join(name);
        std::fs::write(&p, t).unwrap();
        load_drive(&p, None)
    };
    let a = load(&text, "matrix.toml").unwrap();
    let b = load(&text.replace(matrix, "body_from_imu = \"lbu\""), "letters.toml").unwrap();
    assert_eq!(a.drive.imu.len(), b.drive.imu.len());
    assert!(a.drive.imu.iter().zip(&b.drive.imu).all(|(x, y)| x == y), "the same increments");
    let e = error_of(&text.replace(matrix, "body_from_imu = \"lbd\""));
    assert!(e.contains("imu.body_from_imu") && e.contains("reflection"), "{e}");
    let e = error_of(&text.replace(matrix, "body_from_imu = \"lbx\""));
    assert!(e.contains("body_from_imu") && e.contains("three axis letters"), "{e}");
}

/// `[imu_noise]` with some keys takes them over the preset (the rest stay the preset's), and
/// `[static_detect]` takes best.toml's keys; unknown keys are errors that name the table.
#[test]
fn manifest_noise_keys_override_the_preset_and_static_detect_is_a_manifest_key() {
    let text = walk_manifest_text();
    let dir = egi_tests::scratch_dir("manifest-noise-keys");
    let load = |t: &str, name: &str| {
        let p = dir.join(name);
        std::fs::write(&p, t).unwrap();
        load_drive(&p, None).unwrap_or_else(|e| panic!("{e}"))
    };
    let preset = load(&format!("{text}[imu_noise]\npreset = \"adis16465\"\n"), "preset.toml");
    let some = load(
        &format!("{text}[imu_noise]\narw_deg_sqrt_h = 0.5\ngyro_bias_corr_time_h = 0.25\n[static_detect]\naccel_std_max_m_s2 = 0.08\n"),
        "some.toml",
    );
    let (a, b) = (&preset.base.imu_noise, &some.base.imu_noise);
    let arw = 0.5 * egi_kernels::params::DEG / 60.0;
    assert!(b.arw_rad_sqrt_s.iter().all(|v| (v - arw).abs() < 1e-12 * arw), "{:?}", b.arw_rad_sqrt_s);
    assert!((b.corr_time_s[0] - 900.0).abs() < 1e-9, "{:?}", b.corr_time_s);
    assert_eq!(a.vrw_m_s_sqrt_s, b.vrw_m_s_sqrt_s, "a key not given keeps the preset's value");
    assert_eq!(a.accel_bias_std_m_s2, b.accel_bias_std_m_s2);
    assert_ne!(a.arw_rad_sqrt_s, b.arw_rad_sqrt_s);
    assert!(some.notes.iter().any(|n| n.contains("arw_deg_sqrt_h") && n.contains("adis16465")), "{:?}", some.notes);
    assert_eq!(some.base.static_detect.accel_std_max_m_s2, 0.08);
    assert_eq!(some.base.static_detect.window_s, preset.base.static_detect.window_s);
    let e = error_of(&format!("{text}[imu_noise]\narw_deg_sqrt_hz = 0.5\n"));
    assert!(e.contains("imu_noise") && e.contains("arw_deg_sqrt_hz"), "{e}");
    let e = error_of(&format!("{text}[static_detect]\nwindow = 2\n"));
    assert!(e.contains("static_detect") && e.contains("window"), "{e}");
}

/// A GNSS file with no usable fix: the error names the file and says what reading skipped
/// (a failed load prints no notes of its own).
#[test]
fn no_usable_gnss_fix_says_what_reading_skipped() {
    let d = shared("rtklibexplorer-walk");
    let pos = std::fs::read_to_string(d.join("gnss_1730_sf.pos")).unwrap();
    // the header, then every record with its latitude out of range
    let bad: String = pos
        .lines()
        .map(|l| {
            if l.starts_with('%') || l.trim().is_empty() {
                format!("{l}\n")
            } else {
                let mut f: Vec<String> = l.split_whitespace().map(str::to_string).collect();
                if f.len() > 2 {
                    f[2] = "123.0".into();
                }
                format!("{}\n", f.join(" "))
            }
        })
        .collect();
    let dir = egi_tests::scratch_dir("manifest-no-gnss");
    std::fs::write(dir.join("gnss.pos"), bad).unwrap();
    let text = walk_manifest_text().replace(&d.join("gnss_1730_sf.pos").display().to_string(), "gnss.pos");
    std::fs::write(dir.join("d.toml"), &text).unwrap();
    let e = match load_drive(&dir.join("d.toml"), None) {
        Ok(_) => panic!("a GNSS file without a usable fix was accepted"),
        Err(e) => e.to_string(),
    };
    // the reader refuses it with the file, line and reason; were the fixes dropped later, the
    // composed drive's error would carry the reading notes
    assert!(e.contains("gnss.pos") && (e.contains("no readable") || e.contains("what reading found")), "{e}");
}

/// A rate that disagrees with the stamps by more than 10 % is said (a stamp column in other
/// units would otherwise be upsampled quietly), and so is an IMU span that the GNSS covers only
/// in part.
#[test]
fn a_rate_that_disagrees_with_the_stamps_and_a_partial_gnss_span_are_said() {
    let d = shared("rtklibexplorer-walk");
    let pos = std::fs::read_to_string(d.join("gnss_1730_sf.pos")).unwrap();
    // the first 60 % of the records
    let n = pos.lines().filter(|l| !l.starts_with('%')).count();
    let mut kept = 0;
    let cut: String = pos
        .lines()
        .filter(|l| {
            if l.starts_with('%') {
                return true;
            }
            kept += 1;
            kept <= n * 6 / 10
        })
        .map(|l| format!("{l}\n"))
        .collect();
    let dir = egi_tests::scratch_dir("manifest-rate-span");
    std::fs::write(dir.join("gnss.pos"), cut).unwrap();
    let text = walk_manifest_text().replace(&d.join("gnss_1730_sf.pos").display().to_string(), "gnss.pos");
    let text = text.replace("time_tags = ", "rate_hz = 100\ntime_tags = ");
    std::fs::write(dir.join("d.toml"), &text).unwrap();
    let ld = load_drive(&dir.join("d.toml"), None).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        ld.notes
            .iter()
            .any(|n| n.contains("WARNING") && n.contains("imu.rate_hz = 100.00 Hz") && n.contains("imu.time_scale")),
        "{:#?}",
        ld.notes
    );
    let span = ld.notes.iter().find(|n| n.contains("covers") && n.contains("% of the IMU span"));
    assert!(span.is_some_and(|n| n.contains("after the last")), "{:#?}", ld.notes);
    // the whole recording at its own rate: neither is said
    let whole = manifest("rtklibexplorer-walk.toml");
    assert!(!whole.notes.iter().any(|n| n.contains("disagree")), "{:#?}", whole.notes);
}

/// The walk's RTKLIB fixes and their GPS times (the drive as the `.pos` reader gives it).
fn walk_pos_fixes() -> Vec<egi_kernels::GnssFix> {
    let ld = load_drive(&write_manifest("walk-pos", &walk_manifest_text()), None).unwrap_or_else(|e| panic!("{e}"));
    ld.drive.gnss
}

fn write_manifest(dir: &str, text: &str) -> PathBuf {
    let p = egi_tests::scratch_dir(dir).join("d.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// The walk's IMU CSV with the GNSS fix held on every row (a sample-and-hold logger): three
/// columns `lat_deg, lon_deg, height_m` appended, empty before the first fix. Returns the
/// file's text.
fn walk_csv_with_held_fixes(fixes: &[egi_kernels::GnssFix]) -> String {
    use egi_datasets::recorded::{csv_imu, rtklib_tag};
    let d = shared("rtklibexplorer-walk");
    let (rows, _) = csv_imu::read_csv_imu(&d.join("imu_1730.csv"), &csv_imu::CsvImuSpec::rtklibexplorer()).unwrap();
    let (tag, _) = rtklib_tag::read_time_tag(&d.join("imu_1730.csv.tag")).unwrap();
    let gps_of = tag.map_linear(rows.rows[0].t, rows.rows[rows.rows.len() - 1].t);
    let mut gps_of_line = std::collections::HashMap::new();
    for r in &rows.rows {
        gps_of_line.insert(r.line, gps_of(r.t));
    }
    let text = std::fs::read_to_string(d.join("imu_1730.csv")).unwrap();
    let mut next = 0usize;
    let mut out = String::with_capacity(text.len() * 2);
    for (i, line) in text.lines().enumerate() {
        let held = match gps_of_line.get(&(i + 1)) {
            Some(t) => {
                while next < fixes.len() && fixes[next].t_s <= *t {
                    next += 1;
                }
                next.checked_sub(1).map(|k| &fixes[k])
            }
            None => None,
        };
        match held {
            Some(f) => out.push_str(&format!(
                "{line},{:.9},{:.9},{:.4}\n",
                f.lat_rad.to_degrees(),
                f.lon_rad.to_degrees(),
                f.h_m
            )),
            None => out.push_str(&format!("{line},,,\n")),
        }
    }
    out
}

/// A GNSS CSV with σ columns reads as the same fixes as the `.pos` it was written from; a
/// sample-and-hold log inside the IMU's own CSV (one file for both tables, `fix_on_change`)
/// gives each fix back at the first IMU row that shows it, mapped through the IMU's time tags,
/// and runs like the `.pos` drive; read without `fix_on_change` it is said to look held.
#[test]
fn gnss_in_a_csv_reads_as_its_own_file_or_held_on_the_imu_rows() {
    let pos = walk_pos_fixes();
    let d = shared("rtklibexplorer-walk");
    // (1) its own file, GPS week + seconds of week, σ columns
    let mut csv = String::from("week,sow,lat,lon,h,sn,se,su\n");
    for f in &pos {
        let (week, sow) = egi_datasets::recorded::gpstime::week_sow_from_gps(f.t_s);
        csv.push_str(&format!(
            "{week},{sow:.3},{:.10},{:.10},{:.4},{},{},{}\n",
            f.lat_rad.to_degrees(),
            f.lon_rad.to_degrees(),
            f.h_m,
            f.std_ned_m[0],
            f.std_ned_m[1],
            f.std_ned_m[2]
        ));
    }
    let dir = egi_tests::scratch_dir("gnss-csv-own");
    std::fs::write(dir.join("gnss.csv"), &csv).unwrap();
    let own = walk_manifest_text().replace(
        &format!("path = {:?}\nformat = \"rtklib-pos\"", d.join("gnss_1730_sf.pos").display().to_string()),
        "path = \"gnss.csv\"\nformat = \"csv\"\ncolumns = [\"week\", \"t\", \"lat_deg\", \"lon_deg\", \"height_m\", \"std_n_m\", \"std_e_m\", \"std_u_m\"]\ntime = \"gps-week-sow\"\nsolution = \"rtk-fixed\"",
    );
    std::fs::write(dir.join("d.toml"), &own).unwrap();
    let ld = load_drive(&dir.join("d.toml"), None).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(ld.drive.gnss.len(), pos.len());
    for (a, b) in ld.drive.gnss.iter().zip(&pos) {
        assert!((a.t_s - b.t_s).abs() < 1e-3, "{} vs {}", a.t_s, b.t_s);
        assert!((a.lat_rad - b.lat_rad).abs() < 1e-11 && (a.lon_rad - b.lon_rad).abs() < 1e-11);
        assert!((a.h_m - b.h_m).abs() < 1e-3);
        assert_eq!(a.std_ned_m, b.std_ned_m);
        assert_eq!(a.solution, egi_kernels::SolutionType::RtkFixed);
    }

    // (2) held on every IMU row of the IMU's own CSV; columns and time from [imu]
    let dir = egi_tests::scratch_dir("gnss-csv-held");
    std::fs::write(dir.join("imu.csv"), walk_csv_with_held_fixes(&pos)).unwrap();
    std::fs::copy(d.join("imu_1730.csv.tag"), dir.join("imu.csv.tag")).unwrap();
    let held = walk_manifest_text()
        .replace(&d.join("imu_1730.csv.tag").display().to_string(), "imu.csv.tag")
        .replace(&d.join("imu_1730.csv").display().to_string(), "imu.csv")
        .replace(
            "\"gz\", \"t\"]",
            "\"gz\", \"t\", \"lat_deg\", \"lon_deg\", \"height_m\"]",
        )
        .replace(
            &format!("path = {:?}\nformat = \"rtklib-pos\"", d.join("gnss_1730_sf.pos").display().to_string()),
            "path = \"imu.csv\"\nformat = \"csv\"\nfix_on_change = true\nstd_m = [0.02, 0.02, 0.05]\nsolution = \"rtk-fixed\"",
        );
    std::fs::write(dir.join("d.toml"), &held).unwrap();
    let ld = load_drive(&dir.join("d.toml"), None).unwrap_or_else(|e| panic!("{e}"));
    // a new fix is a row whose position changed: a fix that repeats the position before it
    // (standing, to the file's 1e-9°) is not one; the first row holds a fix from before the IMU
    let changed = |k: usize| {
        k == 0
            || (pos[k].lat_rad, pos[k].lon_rad, pos[k].h_m) != (pos[k - 1].lat_rad, pos[k - 1].lon_rad, pos[k - 1].h_m)
    };
    let t0 = ld.drive.imu[0].t_s;
    let expected = (0..pos.len()).filter(|&k| pos[k].t_s >= t0 - 0.02 && changed(k)).count() + 1;
    assert_eq!(ld.drive.gnss.len(), expected, "{:#?}", ld.notes);
    for a in &ld.drive.gnss[1..] {
        let b = pos.iter().rev().find(|f| f.t_s <= a.t_s + 1e-6).expect("a fix before");
        let late_s = a.t_s - b.t_s;
        assert!((-1e-6..0.05).contains(&late_s), "held fix {late_s} s after its epoch");
        assert!((a.lat_rad - b.lat_rad).abs() < 1e-10 && (a.lon_rad - b.lon_rad).abs() < 1e-10);
        assert_eq!(a.std_ned_m, [0.02, 0.02, 0.05]);
    }
    let notes = ld.notes.join("\n");
    assert!(notes.contains("fix_on_change") && notes.contains("repeated"), "{notes}");
    assert!(notes.contains("IMU's time tags"), "{notes}");
    let run = |ld: &LoadedDrive| {
        let p = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).expect("prepare");
        run_instance(&p, &ld.base, &RunOptions::default(), &mut |_| {})
    };
    let m = run(&ld);
    assert!(m.diverged.is_none(), "{:?}", m.diverged);
    assert!(m.gnss.count > 400, "{} GNSS updates", m.gnss.count);
    // without fix_on_change the repeats are kept, and said to look held
    std::fs::write(dir.join("d2.toml"), held.replace("fix_on_change = true\n", "")).unwrap();
    let ld = load_drive(&dir.join("d2.toml"), None).unwrap_or_else(|e| panic!("{e}"));
    assert!(ld.drive.gnss.len() > 20_000, "every row is a fix: {}", ld.drive.gnss.len());
    assert!(ld.notes.iter().any(|n| n.contains("WARNING") && n.contains("gnss.fix_on_change")), "{:#?}", ld.notes);
}

/// Keys of a GNSS CSV that are wrong say which key fixes them.
#[test]
fn a_gnss_csv_manifest_error_names_the_key_that_fixes_it() {
    let d = shared("rtklibexplorer-walk");
    let pos = format!("path = {:?}\nformat = \"rtklib-pos\"", d.join("gnss_1730_sf.pos").display().to_string());
    let dir = egi_tests::scratch_dir("gnss-csv-errors");
    std::fs::write(dir.join("g.csv"), "t,lat,lon,h\n1,47.1,8.5,400\n2,47.1,8.5,400\n").unwrap();
    let gnss_csv = |extra: &str| {
        walk_manifest_text()
            .replace(&pos, &format!("path = {:?}\nformat = \"csv\"\n{extra}", dir.join("g.csv").display().to_string()))
    };
    let cols = "columns = [\"t\", \"lat_deg\", \"lon_deg\", \"height_m\"]\n";
    let cases: Vec<(String, &str)> = vec![
        (gnss_csv("time = \"gps-sow\"\nstd_m = [1, 1, 2]\n"), "gnss.columns"),
        (gnss_csv(&format!("{cols}std_m = [1, 1, 2]\n")), "gnss.time"),
        (gnss_csv(&format!("{cols}time = \"gps-sow\"\n")), "gnss.std_m"),
        (gnss_csv(&format!("{cols}time = \"gps-sow\"\nstd_m = [1, 0, 2]\n")), "gnss.std_m"),
        (gnss_csv(&format!("{cols}time = \"gps-sow\"\nstd_m = [1, 1, 2]\nsolution = \"rtk\"\n")), "gnss.solution"),
        (
            gnss_csv("columns = [\"t\", \"lat_deg\", \"lon\", \"height_m\"]\ntime = \"gps-sow\"\nstd_m = [1, 1, 2]\n"),
            "gnss.columns",
        ),
        // a GNSS on a logger clock while the IMU is not on one
        (
            gnss_csv(&format!("{cols}time = \"clock-s\"\nstd_m = [1, 1, 2]\n"))
                .replace("time = \"clock-ms\"", "time = \"gps-sow\"")
                .replace("time_tags =", "# time_tags ="),
            "gnss.time",
        ),
        (gnss_csv(&format!("{cols}time = \"clock-ms\"\ntime_scale = 2\nstd_m = [1, 1, 2]\n")), "gnss.time_scale"),
        // CSV keys on another format
        (walk_manifest_text().replace(&pos, &format!("{pos}\nfix_on_change = true")), "gnss.fix_on_change"),
        (walk_manifest_text().replace(&pos, &format!("{pos}\nstd_m = [1, 1, 2]")), "gnss.std_m"),
        // an IMU on a logger clock without tags needs the GNSS on the same clock
        (walk_manifest_text().replace("time_tags =", "# time_tags ="), "imu.time_tags"),
    ];
    for (text, key) in cases {
        let e = error_of(&text);
        assert!(
            e.contains(&format!("`{key}`")) || e.contains(&format!("(set {key})")),
            "expected the key `{key}` in: {e}"
        );
    }
    // degrees that are not degrees: the file, the line and the key
    std::fs::write(dir.join("g.csv"), "t,lat,lon,h\n1,4706.12,830.5,400\n").unwrap();
    let e = error_of(&gnss_csv(&format!("{cols}time = \"gps-sow\"\nstd_m = [1, 1, 2]\n")));
    assert!(e.contains("g.csv:2") && e.contains("decimal degrees") && e.contains("gnss.columns"), "{e}");
}

/// `time_scale` turns a stamp column in other units into seconds: the walk's clock written in
/// 0.1 s units reads as the original drive with `time_scale = 0.1`, and read as seconds it is
/// refused against the time tags; on top of `clock-ms` it is refused as ambiguous.
#[test]
fn time_scale_reads_a_stamp_column_in_other_units() {
    let d = shared("rtklibexplorer-walk");
    let text = std::fs::read_to_string(d.join("imu_1730.csv")).unwrap();
    let decis: String = text
        .lines()
        .map(|l| match l.rsplit_once(',') {
            Some((head, t)) => match t.trim().parse::<f64>() {
                Ok(ms) => format!("{head},{}\n", ms / 100.0),
                Err(_) => format!("{l}\n"),
            },
            None => format!("{l}\n"),
        })
        .collect();
    let dir = egi_tests::scratch_dir("imu-time-scale");
    std::fs::write(dir.join("imu.csv"), decis).unwrap();
    std::fs::copy(d.join("imu_1730.csv.tag"), dir.join("imu.csv.tag")).unwrap();
    let base = walk_manifest_text()
        .replace(&d.join("imu_1730.csv.tag").display().to_string(), "imu.csv.tag")
        .replace(&d.join("imu_1730.csv").display().to_string(), "imu.csv");
    let scaled = base.replace("time = \"clock-ms\"", "time = \"clock-s\"\ntime_scale = 0.1");
    std::fs::write(dir.join("d.toml"), &scaled).unwrap();
    let a = load_drive(&dir.join("d.toml"), None).unwrap_or_else(|e| panic!("{e}"));
    let b = manifest("rtklibexplorer-walk.toml");
    assert_eq!(a.drive.imu.len(), b.drive.imu.len());
    let worst = a.drive.imu.iter().zip(&b.drive.imu).map(|(x, y)| (x.t_s - y.t_s).abs()).fold(0.0, f64::max);
    assert!(worst < 1e-6, "stamps differ by {worst} s");
    std::fs::write(dir.join("d2.toml"), base.replace("time = \"clock-ms\"", "time = \"clock-s\"")).unwrap();
    let Err(e) = load_drive(&dir.join("d2.toml"), None) else { panic!("0.1 s units read as seconds were accepted") };
    let e = e.to_string();
    assert!(e.contains("imu.time") && e.contains("wrong clock unit"), "{e}");
    let e = error_of(&walk_manifest_text().replace("time = \"clock-ms\"", "time = \"clock-ms\"\ntime_scale = 0.001"));
    assert!(e.contains("`imu.time_scale`") && e.contains("clock-ms"), "{e}");
    let e = error_of(&walk_manifest_text().replace("time = \"clock-ms\"", "time = \"clock-s\"\ntime_scale = -1"));
    assert!(e.contains("`imu.time_scale`"), "{e}");
}

/// IMU and GNSS on one logger clock without time tags: the drive loads on the clock's seconds,
/// says that absolute time is unknown and which epoch it assumes, and runs as the tagged drive
/// does; a reference in GPS time cannot join it.
#[test]
fn a_shared_logger_clock_without_time_tags_runs_and_says_absolute_time_is_unknown() {
    let pos = walk_pos_fixes();
    let d = shared("rtklibexplorer-walk");
    let dir = egi_tests::scratch_dir("shared-clock");
    std::fs::write(dir.join("imu.csv"), walk_csv_with_held_fixes(&pos)).unwrap();
    let text = walk_manifest_text()
        .replace(&format!("time_tags = {:?}\n", d.join("imu_1730.csv.tag").display().to_string()), "")
        .replace(&d.join("imu_1730.csv").display().to_string(), "imu.csv")
        .replace("\"gz\", \"t\"]", "\"gz\", \"t\", \"lat_deg\", \"lon_deg\", \"height_m\"]")
        .replace(
            &format!("path = {:?}\nformat = \"rtklib-pos\"", d.join("gnss_1730_sf.pos").display().to_string()),
            "path = \"imu.csv\"\nformat = \"csv\"\nfix_on_change = true\nstd_m = [0.02, 0.02, 0.05]\nsolution = \"rtk-fixed\"",
        );
    assert!(!text.contains("time_tags"));
    std::fs::write(dir.join("d.toml"), &text).unwrap();
    let ld = load_drive(&dir.join("d.toml"), None).unwrap_or_else(|e| panic!("{e}"));
    assert!(ld.notes.iter().any(|n| n.contains("absolute time unknown") && n.contains("clock 0")), "{:#?}", ld.notes);
    // the clock's seconds: the walk's logger clock starts near 0, far below GPS time
    assert!(ld.drive.imu[0].t_s < 1.0e5, "{}", ld.drive.imu[0].t_s);
    assert!(ld.drive.gnss.len() > 500);
    let p = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).expect("prepare");
    let m = run_instance(&p, &ld.base, &RunOptions::default(), &mut |_| {});
    assert!(m.diverged.is_none(), "{:?}", m.diverged);
    let tagged = manifest("rtklibexplorer-walk.toml");
    let pt = PreparedDrive::new(&tagged.drive, &tagged.base, &tagged.init).expect("prepare");
    let mt = run_instance(&pt, &tagged.base, &RunOptions::default(), &mut |_| {});
    let (a, b) = (m.final_nav.unwrap(), mt.final_nav.unwrap());
    let e = egi_kernels::earth::ned_offset_m(a.lat_rad, a.lon_rad, a.h_m, b.lat_rad, b.lon_rad, b.h_m);
    assert!(e.x.hypot(e.y) < 1.0, "the shared-clock run ends {e:?} m from the tagged one");
    // a GPS-time reference cannot be lined up with the clock
    std::fs::write(
        dir.join("truth.nav"),
        "2381 408640.0 30.0 114.0 20.0 0 0 0 0 0 0\n2381 408641.0 30.0 114.0 20.0 0 0 0 0 0 0\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("r.toml"),
        format!("{text}\n[reference]\npath = \"truth.nav\"\nformat = \"kf-gins-nav\"\n"),
    )
    .unwrap();
    let Err(e) = load_drive(&dir.join("r.toml"), None) else { panic!("a GPS-time reference on a clock was accepted") };
    let e = e.to_string();
    assert!(e.contains("`reference.path`") && e.contains("logger clock"), "{e}");
}

/// The comma2k19 highway car as its manifest reads it: the u-blox CSV on its fix epochs (UNIX
/// milliseconds through `time_scale`, UTC to GPS through the leap seconds) lies within the
/// documented 1.5-2 m bias (and an undocumented camera-to-antenna lever arm) of the
/// post-processed reference pose (the manifest's `[reference]`, an ECEF pose CSV), where a
/// wrong leap second would put it 17 m away; the drive runs, and its 2D error against the
/// reference stays within the fixes' bias.
#[test]
fn the_highway_car_reads_its_ublox_csv_on_the_fix_epochs_and_runs() {
    let ld = manifest("comma2k19-highway.toml");
    assert_eq!(ld.drive.gnss.len(), 579);
    // 2018-08-02 16:14:48.299 UTC = GPS 1217261706.299 (18 leap seconds)
    assert!((ld.drive.gnss[0].t_s - 1_217_261_706.299).abs() < 1e-3, "{}", ld.drive.gnss[0].t_s);
    // the reference pose (the manifest's [reference]: ECEF, GPS week + sow), interpolated at
    // each fix
    let reference = &ld.drive.truth;
    assert_eq!(reference.len(), 1200);
    let horizontal_rms_m = |shift_s: f64| {
        let (mut sum, mut n) = (0.0, 0usize);
        for f in &ld.drive.gnss {
            let t = f.t_s + shift_s;
            let Some(k) = reference.windows(2).position(|w| w[0].t_s <= t && t < w[1].t_s) else { continue };
            let (a, b) = (reference[k], reference[k + 1]);
            let u = (t - a.t_s) / (b.t_s - a.t_s);
            let lerp = |x: f64, y: f64| x + u * (y - x);
            let (lat, lon, h) = (lerp(a.lat_rad, b.lat_rad), lerp(a.lon_rad, b.lon_rad), lerp(a.h_m, b.h_m));
            let e = egi_kernels::earth::ned_offset_m(lat, lon, h, f.lat_rad, f.lon_rad, f.h_m);
            sum += e.x * e.x + e.y * e.y;
            n += 1;
        }
        assert!(n > 400, "{n} fixes inside the reference");
        (sum / n as f64).sqrt()
    };
    let on_epoch = horizontal_rms_m(0.0);
    assert!(on_epoch < 3.0, "fixes {on_epoch:.2} m RMS from the reference");
    for leap_s in [-1.0, 1.0] {
        let off = horizontal_rms_m(leap_s);
        assert!(off > 10.0, "a leap second off: {off:.2} m");
    }
    let p = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).expect("prepare");
    let m = run_instance(&p, &ld.base, &RunOptions::default(), &mut |_| {});
    assert!(m.diverged.is_none(), "{:?}", m.diverged);
    assert!(m.gnss.count > 500 && m.gnss.rejected == 0, "{:?}", m.gnss);
    // scored against the reference: within the fixes' own 1.5-2 m bias of it
    let e = m.pos_2d_m;
    let rmse = (e.sum_sq / e.count.max(1) as f64).sqrt();
    assert!(e.count > 250 && rmse < 2.5, "2D RMSE {rmse:.3} m against the reference over {} epochs", e.count);
}

/// A pose-CSV reference stamped by a logger clock, or whose position and velocity columns are
/// swapped, is refused with the manifest key that fixes it (and the line).
#[test]
fn a_pose_csv_reference_on_a_clock_or_with_its_columns_swapped_names_the_key_to_fix() {
    let src = std::fs::read_to_string(repo().join("docs/manifests/comma2k19-highway.toml")).unwrap();
    let dir = std::env::temp_dir().join(format!("egi-pose-ref-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // the manifest's paths are relative to docs/manifests/
    let text = src.replace("../../../shared/", &format!("{}/shared/", repo().parent().unwrap().display()));
    let write_load = |edited: String| {
        let path = dir.join("car.toml");
        std::fs::write(&path, edited).unwrap();
        match load_drive(&path, None) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("loaded"),
        }
    };
    // (the reference's time line is the manifest's last; the IMU's has the same words)
    let at = text.rfind("time = \"gps-week-sow\"").unwrap();
    let e = write_load(format!("{}time = \"clock-s\"{}", &text[..at], &text[at + "time = \"gps-week-sow\"".len()..]));
    assert!(e.contains("reference.time") && e.contains("logger clock"), "{e}");
    let e = write_load(text.replace(
        "\"x_ecef_m\", \"y_ecef_m\", \"z_ecef_m\", \"vx_ecef_m_s\", \"vy_ecef_m_s\", \"vz_ecef_m_s\"",
        "\"vx_ecef_m_s\", \"vy_ecef_m_s\", \"vz_ecef_m_s\", \"x_ecef_m\", \"y_ecef_m\", \"z_ecef_m\"",
    ));
    assert!(
        e.contains("reference_pose.csv:2:") && e.contains("not ECEF metres") && e.contains("reference.columns"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Stops on the real recordings: on the walk every ZUPT inside the GNSS span falls where the RTK
/// fixes around it stand (less than 0.3 m/s over ±1 s), and the highway car, which never stops,
/// gets none.
#[test]
fn stationarity_updates_on_the_real_recordings_fall_where_they_stand() {
    let zupt_times = |ld: &LoadedDrive| {
        let p = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).expect("prepare");
        let (mut times, mut last) = (Vec::new(), 0u64);
        let m = run_instance(&p, &ld.base, &RunOptions::default(), &mut |f| {
            if f.stats.zupt.count > last {
                last = f.stats.zupt.count;
                times.push(f.time_s());
            }
        });
        assert!(m.diverged.is_none(), "{:?}", m.diverged);
        times
    };
    let walk = manifest("rtklibexplorer-walk.toml");
    let times = zupt_times(&walk);
    assert!(times.len() >= 5, "{} ZUPTs on the walk (it stands at its start)", times.len());
    let fixes = &walk.drive.gnss;
    let mut judged = 0;
    for t in &times {
        let near: Vec<&egi_kernels::GnssFix> = fixes.iter().filter(|f| (f.t_s - t).abs() <= 1.0).collect();
        if near.len() < 2 {
            // after the last fix (the IMU runs on): nothing to judge it by
            assert!(*t > fixes[fixes.len() - 1].t_s, "no fixes around the ZUPT at {t}");
            continue;
        }
        judged += 1;
        let (a, b) = (near[0], near[near.len() - 1]);
        let d = egi_kernels::earth::ned_offset_m(a.lat_rad, a.lon_rad, a.h_m, b.lat_rad, b.lon_rad, b.h_m);
        let speed = d.x.hypot(d.y) / (b.t_s - a.t_s);
        assert!(speed < 0.3, "a ZUPT at {t} where the RTK fixes move at {speed:.2} m/s");
    }
    assert!(judged >= 5, "{judged} of {} ZUPTs inside the GNSS span", times.len());
    assert!(zupt_times(&manifest("comma2k19-highway.toml")).is_empty(), "a ZUPT on the highway");
}
