//! ROS bags: the husky ROS 1 bag and its ROS 2 MCAP copy read into the same raw messages;
//! topic choice and topic errors; damaged and odd bags never panic and say what they skipped.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use egi_datasets::ros_bag::{
    read_ros1_bag, read_ros1_bag_bytes, read_ros2_mcap_raw, read_ros2_mcap_raw_bytes, read_ros_bag, read_ros_bag_bytes,
    RosBagData, RosBagError, RosFixMsg, RosImuMsg, RosTopics, MD5_IMU, MD5_NAVSATFIX,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn husky(name: &str) -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/datasets/real-drives/husky-ros").join(name);
    assert!(p.exists(), "{} is missing: the husky-ros data set (shared/datasets/real-drives) is needed", p.display());
    p
}

fn both() -> (RosBagData, RosBagData) {
    let t = RosTopics::default();
    (read_ros1_bag(&husky("test1.bag"), &t).unwrap(), read_ros2_mcap_raw(&husky("test1-ros2.mcap"), &t).unwrap())
}

fn same_f64s(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits() || (x - y).abs() <= 1e-12)
}

fn same_imu(a: &RosImuMsg, b: &RosImuMsg) -> bool {
    a.stamp_ns == b.stamp_ns
        && a.t_s.to_bits() == b.t_s.to_bits()
        && a.frame_id == b.frame_id
        && same_f64s(&a.gyro_rad_s, &b.gyro_rad_s)
        && same_f64s(&a.accel_m_s2, &b.accel_m_s2)
        && same_f64s(&a.orientation_xyzw, &b.orientation_xyzw)
        && same_f64s(&a.orientation_cov, &b.orientation_cov)
        && same_f64s(&a.gyro_cov, &b.gyro_cov)
        && same_f64s(&a.accel_cov, &b.accel_cov)
}

fn same_fix(a: &RosFixMsg, b: &RosFixMsg) -> bool {
    a.stamp_ns == b.stamp_ns
        && a.t_s.to_bits() == b.t_s.to_bits()
        && a.frame_id == b.frame_id
        && a.status == b.status
        && a.service == b.service
        && same_f64s(&[a.lat_deg, a.lon_deg, a.alt_m], &[b.lat_deg, b.lon_deg, b.alt_m])
        && same_f64s(&a.cov_enu, &b.cov_enu)
        && a.cov_type == b.cov_type
}

#[test]
fn ros1_bag_and_its_ros2_copy_give_the_same_messages() {
    let (r1, r2) = both();
    assert_eq!((r1.format, r2.format), ("ros1", "mcap"));
    assert_eq!(r1.imu.len(), 11_865);
    assert_eq!(r1.fixes.len(), 989);
    assert_eq!(r1.imu.len(), r2.imu.len());
    assert_eq!(r1.fixes.len(), r2.fixes.len());
    for (k, (a, b)) in r1.imu.iter().zip(&r2.imu).enumerate() {
        assert!(same_imu(a, b), "IMU message {k} differs:\n{a:?}\n{b:?}");
    }
    for (k, (a, b)) in r1.fixes.iter().zip(&r2.fixes).enumerate() {
        assert!(same_fix(a, b), "fix {k} differs:\n{a:?}\n{b:?}");
    }
    assert!(r1.imu.windows(2).all(|w| w[0].stamp_ns <= w[1].stamp_ns));
    assert!(r1.fixes.windows(2).all(|w| w[0].stamp_ns <= w[1].stamp_ns));
    assert!(r1.report.problems.is_empty(), "{:?}", r1.report.problems);
    assert!(r2.report.problems.is_empty(), "{:?}", r2.report.problems);

    // facts a user of the set needs
    let imu = &r1.imu;
    let mut dts: Vec<i64> = imu.windows(2).map(|w| w[1].stamp_ns - w[0].stamp_ns).collect();
    dts.sort();
    let median_dt = dts[dts.len() / 2] as f64 * 1e-9;
    let t0 = imu[0].t_s;
    let first5: Vec<&RosImuMsg> = imu.iter().filter(|m| m.t_s < t0 + 5.0).collect();
    let mean = |i: usize| first5.iter().map(|m| m.accel_m_s2[i]).sum::<f64>() / first5.len() as f64;
    let g = [mean(0), mean(1), mean(2)];
    let mut status: BTreeMap<i8, usize> = BTreeMap::new();
    let mut cov_types: BTreeMap<u8, usize> = BTreeMap::new();
    for f in &r1.fixes {
        *status.entry(f.status).or_default() += 1;
        *cov_types.entry(f.cov_type).or_default() += 1;
    }
    let frames = |v: Vec<&str>| {
        let mut v = v;
        v.sort();
        v.dedup();
        v.join(", ")
    };
    let (f0, f1) = (r1.fixes[0].t_s, r1.fixes.last().unwrap().t_s);
    eprintln!(
        "husky test1: IMU {} msgs, median Δt {:.4} s ({:.2} Hz), max Δt {:.3} s, min Δt {:.4} s; IMU stamps {:.3} .. {:.3} ({:.1} s); \
         mean accel of the first 5 s [{:.3}, {:.3}, {:.3}] m/s² ({} samples); fixes {:.3} .. {:.3} ({:.1} s), median Δt {:.3} s; \
         fix status {:?}; covariance types {:?}; services {:?}; IMU frames {}; fix frames {}; \
         first fix {:.7} {:.7} {:.2} m, cov diag {:?}; IMU gyro cov[0] {}, accel cov[0] {}, orientation cov[0] {}",
        imu.len(),
        median_dt,
        1.0 / median_dt,
        *dts.last().unwrap() as f64 * 1e-9,
        dts[0] as f64 * 1e-9,
        t0,
        imu.last().unwrap().t_s,
        imu.last().unwrap().t_s - t0,
        g[0],
        g[1],
        g[2],
        first5.len(),
        f0,
        f1,
        f1 - f0,
        {
            let mut d: Vec<f64> = r1.fixes.windows(2).map(|w| w[1].t_s - w[0].t_s).collect();
            d.sort_by(|a, b| a.total_cmp(b));
            d[d.len() / 2]
        },
        status,
        cov_types,
        r1.fixes.iter().map(|f| f.service).collect::<std::collections::BTreeSet<_>>(),
        frames(imu.iter().map(|m| m.frame_id.as_str()).collect()),
        frames(r1.fixes.iter().map(|m| m.frame_id.as_str()).collect()),
        r1.fixes[0].lat_deg,
        r1.fixes[0].lon_deg,
        r1.fixes[0].alt_m,
        [r1.fixes[0].cov_enu[0], r1.fixes[0].cov_enu[4], r1.fixes[0].cov_enu[8]],
        imu[0].gyro_cov[0],
        imu[0].accel_cov[0],
        imu[0].orientation_cov[0],
    );
    // what the README says: ~30 Hz, gravity on +y, status 1 for every fix
    assert!((1.0 / median_dt - 30.0).abs() < 3.0);
    let iy = (0..3).max_by(|&a, &b| g[a].abs().total_cmp(&g[b].abs())).unwrap();
    assert_eq!(iy, 1);
    assert!(g[1] > 9.0 && g[1] < 10.6);
    assert_eq!(status.get(&1), Some(&989));
}

#[test]
fn topic_listing_and_counts_are_as_in_the_readme_for_both_formats() {
    let (r1, r2) = both();
    for r in [&r1, &r2] {
        let l: Vec<(&str, &str, usize)> =
            r.topics.iter().map(|t| (t.topic.as_str(), t.msg_type.as_str(), t.count)).collect();
        assert_eq!(
            l,
            vec![
                ("/fix", "sensor_msgs/NavSatFix", 989),
                ("/husky_velocity_controller/odom", "nav_msgs/Odometry", 3952),
                ("/imu/data", "sensor_msgs/Imu", 11_865),
            ],
            "{}",
            r.file
        );
        assert_eq!(r.report.messages_read, 16_806);
        assert_eq!((r.report.imu_skipped, r.report.fixes_skipped), (0, 0));
    }
}

#[test]
fn busiest_topic_is_the_default_and_a_named_topic_is_read() {
    let (r1, _) = both();
    assert_eq!(r1.imu_topic.as_deref(), Some("/imu/data"));
    assert_eq!(r1.fix_topic.as_deref(), Some("/fix"));
    let named = RosTopics { imu: Some("/imu/data".into()), gnss: Some("/fix".into()) };
    let n1 = read_ros_bag(&husky("test1.bag"), &named).unwrap();
    assert_eq!(n1.imu, r1.imu);
    assert_eq!(n1.fixes, r1.fixes);
    // two Imu topics, two NavSatFix topics: the busier of each, in both formats
    let msgs = vec![
        Msg::imu(0, 10, "a"),
        Msg::imu(1, 11, "b"),
        Msg::imu(1, 12, "b"),
        Msg::fix(2, 13, "g1"),
        Msg::fix(3, 14, "g2"),
        Msg::fix(3, 15, "g2"),
        Msg::fix(3, 16, "g2"),
        Msg::imu(1, 17, "b"),
    ];
    let topics = [("/imu/a", 'i'), ("/imu/b", 'i'), ("/gps/one", 'f'), ("/gps/two", 'f')];
    for (file, b) in [("two.bag", ros1_bag(&topics, &msgs, true)), ("two.mcap", mcap_bag(&topics, &msgs))] {
        let r = read_ros_bag_bytes(&b, file, &RosTopics::default()).unwrap();
        assert_eq!(r.imu_topic.as_deref(), Some("/imu/b"), "{file}");
        assert_eq!(r.fix_topic.as_deref(), Some("/gps/two"), "{file}");
        assert_eq!((r.imu.len(), r.fixes.len()), (3, 3), "{file}");
        let r = read_ros_bag_bytes(&b, file, &RosTopics { imu: Some("/imu/a".into()), gnss: Some("/gps/one".into()) })
            .unwrap();
        assert_eq!((r.imu.len(), r.fixes.len()), (1, 1), "{file}");
        assert_eq!(r.imu[0].frame_id, "a");
    }
}

#[test]
fn a_named_missing_or_mistyped_topic_is_an_error_listing_the_topics() {
    for f in ["test1.bag", "test1-ros2.mcap"] {
        let p = husky(f);
        let e = read_ros_bag(&p, &RosTopics { imu: Some("/imu/nope".into()), gnss: None }).unwrap_err();
        let s = e.to_string();
        eprintln!("{s}");
        assert!(matches!(e, RosBagError::Topic { .. }));
        assert!(s.starts_with(&p.display().to_string()), "{s}");
        assert!(s.contains("imu.topic") && s.contains("/imu/nope") && s.contains("no such topic"), "{s}");
        assert!(s.contains("/imu/data (sensor_msgs/Imu, 11865 messages)"), "{s}");
        assert!(s.contains("/fix (sensor_msgs/NavSatFix, 989 messages)"), "{s}");
        assert!(s.contains("/husky_velocity_controller/odom (nav_msgs/Odometry, 3952 messages)"), "{s}");
        let e = read_ros_bag(&p, &RosTopics { imu: None, gnss: Some("/imu/data".into()) }).unwrap_err();
        let s = e.to_string();
        assert!(s.contains("gnss.topic") && s.contains("type sensor_msgs/Imu, expected sensor_msgs/NavSatFix"), "{s}");
    }
}

#[test]
fn the_format_is_told_by_magic_bytes_not_by_the_extension() {
    let dir = std::env::temp_dir().join(format!("egi-ros-bags-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let fake = dir.join("really-ros1.mcap");
    std::fs::copy(husky("test1.bag"), &fake).unwrap();
    let r = read_ros_bag(&fake, &RosTopics::default()).unwrap();
    assert_eq!(r.format, "ros1");
    assert_eq!(r.imu.len(), 11_865);
    let e = read_ros_bag_bytes(b"PK\x03\x04 not a bag at all", "x.bag", &RosTopics::default()).unwrap_err();
    assert!(e.to_string().contains("neither a ROS 1 bag"), "{e}");
    let e = read_ros_bag_bytes(b"#ROSBAG V1.2\n", "old.bag", &RosTopics::default()).unwrap_err();
    assert!(e.to_string().contains("only ROS bag format 2.0"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bags_of_both_formats_decode_alike_for_every_frame_id_length_and_sort_by_stamp() {
    // frame ids of 0..9 bytes move the CDR alignment of every later field
    let mut msgs = Vec::new();
    for k in 0..10u32 {
        let frame: String = "abcdefghij"[..k as usize].to_string();
        msgs.push(Msg::imu(0, 100 - k, &frame));
        msgs.push(Msg::fix(1, 200 - k, &frame));
    }
    msgs.push(Msg::imu(0, 95, "dup")); // equal stamp: stays after the first with that stamp
    let topics = [("/imu", 'i'), ("/fix", 'f')];
    let r1 = read_ros1_bag_bytes(&ros1_bag(&topics, &msgs, true), "s.bag", &RosTopics::default()).unwrap();
    let r2 = read_ros2_mcap_raw_bytes(&mcap_bag(&topics, &msgs), "s.mcap", &RosTopics::default()).unwrap();
    assert_eq!(r1.imu.len(), 11);
    assert_eq!(r1.imu, r2.imu);
    assert_eq!(r1.fixes, r2.fixes);
    assert!(r1.imu.windows(2).all(|w| w[0].stamp_ns <= w[1].stamp_ns));
    let at95: Vec<&str> = r1.imu.iter().filter(|m| m.stamp_ns == stamp_ns(95)).map(|m| m.frame_id.as_str()).collect();
    assert_eq!(at95, vec!["abcde", "dup"]);
    // every field comes back as written
    let m = r1.imu.iter().find(|m| m.frame_id == "abc").unwrap();
    let want = Msg::imu(0, 97, "abc");
    assert!((m.t_s - (1_432_235_000.0 + 97.0 * 0.01)).abs() < 1e-6);
    assert_eq!(m.stamp_ns, stamp_ns(97));
    let v = want.values();
    assert_eq!(m.orientation_xyzw.to_vec(), v[0..4].to_vec());
    assert_eq!(m.accel_cov.to_vec(), v[28..37].to_vec());
    let f = r1.fixes.iter().find(|m| m.frame_id == "abcd").unwrap();
    assert_eq!((f.status, f.service, f.cov_type), (2, 1 | 8, 3));
    assert_eq!(f.lat_deg, 45.0 + 196.0 * 1e-6);
}

#[test]
fn non_finite_and_short_messages_are_skipped_and_reported() {
    let topics = [("/imu", 'i'), ("/fix", 'f')];
    let mut msgs: Vec<Msg> = (0..6).map(|k| Msg::imu(0, k, "imu")).collect();
    msgs.extend((0..4).map(|k| Msg::fix(1, 50 + k, "gps")));
    msgs[2].nan_at = Some(13); // angular_velocity x
    msgs[3].nan_at = Some(30); // a linear_acceleration covariance
    msgs[4].cut = 7; // short
    msgs[7].nan_at = Some(0); // latitude
    msgs[8].status = -1; // no fix …
    msgs[8].nan_at = Some(1); // … and NaN longitude, as drivers write it
    for (file, b) in [("nf.bag", ros1_bag(&topics, &msgs, true)), ("nf.mcap", mcap_bag(&topics, &msgs))] {
        let r = read_ros_bag_bytes(&b, file, &RosTopics::default()).unwrap();
        eprintln!("{file}: {:?}", r.report.problems);
        assert_eq!((r.imu.len(), r.report.imu_skipped), (3, 3), "{file}");
        assert_eq!((r.fixes.len(), r.report.fixes_skipped), (2, 2), "{file}");
        let p: Vec<&str> = r.report.problems.iter().map(|p| p.1.as_str()).collect();
        assert!(p.iter().any(|s| s.contains("/imu message 2") && s.contains("non-finite angular_velocity")), "{p:?}");
        assert!(p.iter().any(|s| s.contains("/imu message 3") && s.contains("non-finite linear_acceleration_cov")));
        assert!(p.iter().any(|s| s.contains("/imu message 4") && s.contains("too short")), "{p:?}");
        assert!(p.iter().any(|s| s.contains("/fix message 1") && s.contains("non-finite position")));
        assert!(p.iter().any(|s| s.contains("/fix message 2") && s.contains("no fix")));
        assert!(r.imu.iter().all(|m| m.gyro_rad_s.iter().chain(&m.accel_cov).all(|x| x.is_finite())));
        if file.ends_with(".bag") {
            // ROS 1: the chunk's byte offset is known
            assert!(r.report.problems.iter().all(|p| p.0.is_some()), "{:?}", r.report.problems);
        }
    }
}

#[test]
fn a_ros1_connection_with_another_md5sum_is_skipped_with_the_reason() {
    let topics = [("/imu", 'i'), ("/fix", 'f')];
    let msgs = vec![Msg::imu(0, 1, "i"), Msg::fix(1, 2, "g")];
    let mut b = ros1_bag(&topics, &msgs, true);
    // change the Imu md5sum everywhere it is written (in the chunk and in the index section)
    let bad = b"00000000000000000000000000000000";
    let mut i = 0;
    while let Some(k) = b[i..].windows(32).position(|w| w == MD5_IMU.as_bytes()) {
        b[i + k..i + k + 32].copy_from_slice(bad);
        i += k + 32;
    }
    let r = read_ros1_bag_bytes(&b, "md5.bag", &RosTopics::default()).unwrap();
    assert_eq!(r.imu_topic, None);
    assert_eq!(r.fixes.len(), 1);
    assert!(r.report.problems.iter().any(|p| p.1.contains("md5sum") && p.1.contains(MD5_IMU)), "{:?}", r.report);
    let e = read_ros1_bag_bytes(&b, "md5.bag", &RosTopics { imu: Some("/imu".into()), gnss: None }).unwrap_err();
    assert!(e.to_string().contains("md5sum"), "{e}");
}

#[test]
fn an_unindexed_ros1_bag_is_read_with_a_note() {
    let topics = [("/imu", 'i'), ("/fix", 'f')];
    let msgs = vec![Msg::imu(0, 1, "i"), Msg::imu(0, 2, "i"), Msg::fix(1, 2, "g")];
    let r = read_ros1_bag_bytes(&ros1_bag(&topics, &msgs, false), "noidx.bag", &RosTopics::default()).unwrap();
    assert_eq!((r.imu.len(), r.fixes.len()), (2, 1));
    assert!(r.report.problems.iter().any(|p| p.1.contains("no index")));
}

/// Whatever a read of a damaged file returns: an error naming the file, or data whose skips
/// account for every message of the chosen topics.
fn check_damaged(res: Result<RosBagData, RosBagError>, file: &str) -> bool {
    match res {
        Err(e) => {
            assert!(e.to_string().starts_with(file), "{e}");
            false
        }
        Ok(r) => {
            let count = |t: &Option<String>| r.topics.iter().find(|x| Some(&x.topic) == t.as_ref()).map(|x| x.count);
            if let Some(n) = count(&r.imu_topic) {
                assert_eq!(r.imu.len() + r.report.imu_skipped, n, "{file}: {:?}", r.report);
            }
            if let Some(n) = count(&r.fix_topic) {
                assert_eq!(r.fixes.len() + r.report.fixes_skipped, n, "{file}: {:?}", r.report);
            }
            assert!(r.imu.windows(2).all(|w| w[0].stamp_ns <= w[1].stamp_ns));
            assert!(r.imu.iter().all(|m| m.gyro_rad_s.iter().chain(&m.accel_m_s2).all(|x| x.is_finite())));
            assert!(r.fixes.iter().all(|m| [m.lat_deg, m.lon_deg, m.alt_m].iter().all(|x| x.is_finite())));
            true
        }
    }
}

fn mutate(rng: &mut ChaCha8Rng, b: &[u8]) -> Vec<u8> {
    let mut c = b.to_vec();
    for _ in 0..rng.random_range(1..=6) {
        let i = rng.random_range(0..c.len());
        match rng.random_range(0..4) {
            0 => c[i] ^= 1 << rng.random_range(0..8),
            1 => c[i] = rng.random(),
            2 => c[i] = [0x00, 0xff, 0x7f, 0x80][rng.random_range(0..4)],
            _ => {
                // a length-like field gets a large value
                let v: u32 = [u32::MAX, 0x7fff_ffff, 1 << 20, 0][rng.random_range(0..4)];
                let j = i.min(c.len().saturating_sub(4));
                c[j..j + 4].copy_from_slice(&v.to_le_bytes());
            }
        }
    }
    c
}

#[test]
fn truncated_bags_of_both_formats_are_errors_never_panics() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x705_ba9);
    let real1 = std::fs::read(husky("test1.bag")).unwrap();
    let real2 = std::fs::read(husky("test1-ros2.mcap")).unwrap();
    let topics = [("/imu", 'i'), ("/fix", 'f'), ("/other", 'i')];
    let msgs: Vec<Msg> = (0..40)
        .map(|k| if k % 4 == 0 { Msg::fix(1, k, "g") } else { Msg::imu([0, 2][k as usize % 2], k, "i") })
        .collect();
    let syn1 = ros1_bag(&topics, &msgs, true);
    let syn2 = mcap_bag(&topics, &msgs);
    let mut n = 0;
    for (b, file, cases) in
        [(&real1, "t.bag", 30), (&real2, "t.mcap", 30), (&syn1, "s.bag", 120), (&syn2, "s.mcap", 120)]
    {
        for _ in 0..cases {
            let cut = rng.random_range(0..b.len());
            let res = read_ros_bag_bytes(&b[..cut], file, &RosTopics::default());
            assert!(res.is_err(), "{file} cut to {cut} of {} bytes read without an error", b.len());
            check_damaged(res, file);
            n += 1;
        }
    }
    eprintln!("{n} truncated bags: all errors");
}

#[test]
fn mutated_bags_of_both_formats_never_panic_and_account_for_every_message() {
    let mut rng = ChaCha8Rng::seed_from_u64(0xbad_ba9);
    let real1 = std::fs::read(husky("test1.bag")).unwrap();
    let real2 = std::fs::read(husky("test1-ros2.mcap")).unwrap();
    let topics = [("/imu", 'i'), ("/fix", 'f'), ("/other", 'i')];
    let msgs: Vec<Msg> = (0..40)
        .map(|k| if k % 4 == 0 { Msg::fix(1, k, "g") } else { Msg::imu([0, 2][k as usize % 2], k, "i") })
        .collect();
    let syn1 = ros1_bag(&topics, &msgs, true);
    let syn2 = mcap_bag(&topics, &msgs);
    let mut tally: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
    for (b, file, cases) in
        [(&real1, "t.bag", 30), (&real2, "t.mcap", 30), (&syn1, "s.bag", 150), (&syn2, "s.mcap", 150)]
    {
        for _ in 0..cases {
            let c = mutate(&mut rng, b);
            let ok = check_damaged(read_ros_bag_bytes(&c, file, &RosTopics::default()), file);
            let e = tally.entry(file).or_default();
            if ok {
                e.0 += 1
            } else {
                e.1 += 1
            }
        }
    }
    eprintln!("mutated bags (read, errors): {tally:?}");
}

// ---------------------------------------------------------------------------------------------
// Writers of small bags in both formats.

/// One message: connection index, stamp step, frame, and damage to apply.
#[derive(Clone)]
struct Msg {
    conn: usize,
    step: u32,
    frame: String,
    imu: bool,
    status: i8,
    nan_at: Option<usize>,
    cut: usize,
}

fn stamp_ns(step: u32) -> i64 {
    1_432_235_000 * 1_000_000_000 + step as i64 * 10_000_000 + 1
}

impl Msg {
    fn imu(conn: usize, step: u32, frame: &str) -> Msg {
        Msg { conn, step, frame: frame.into(), imu: true, status: 2, nan_at: None, cut: 0 }
    }
    fn fix(conn: usize, step: u32, frame: &str) -> Msg {
        Msg { imu: false, ..Msg::imu(conn, step, frame) }
    }
    fn sec_nsec(&self) -> (u32, u32) {
        let ns = stamp_ns(self.step);
        ((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32)
    }
    /// The message's f64 fields in order (Imu: 37; NavSatFix: lat, lon, alt, 9 cov).
    fn values(&self) -> Vec<f64> {
        let s = self.step as f64;
        let mut v: Vec<f64> = if self.imu {
            (0..37).map(|i| s * 0.5 + i as f64 * 0.25 - 3.0).collect()
        } else {
            let mut v = vec![45.0 + s * 1e-6, 7.0 - s * 1e-6, 300.0 + s];
            v.extend((0..9).map(|i| if i % 4 == 0 { 0.5 + i as f64 } else { 0.01 }));
            v
        };
        if let Some(i) = self.nan_at {
            v[i] = if i % 2 == 0 { f64::NAN } else { f64::INFINITY };
        }
        v
    }
    fn ros1(&self) -> Vec<u8> {
        let (sec, nsec) = self.sec_nsec();
        let mut b = Vec::new();
        b.extend_from_slice(&self.step.to_le_bytes()); // seq
        b.extend_from_slice(&sec.to_le_bytes());
        b.extend_from_slice(&nsec.to_le_bytes());
        b.extend_from_slice(&(self.frame.len() as u32).to_le_bytes());
        b.extend_from_slice(self.frame.as_bytes());
        let v = self.values();
        if self.imu {
            v.iter().for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
        } else {
            b.push(self.status as u8);
            b.extend_from_slice(&9u16.to_le_bytes());
            v.iter().for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
            b.push(3);
        }
        b.truncate(b.len() - self.cut);
        b
    }
    fn cdr(&self) -> Vec<u8> {
        let (sec, nsec) = self.sec_nsec();
        let mut b = vec![0u8, 1, 0, 0];
        let pad = |b: &mut Vec<u8>, n: usize| {
            while !(b.len() - 4).is_multiple_of(n) {
                b.push(0);
            }
        };
        b.extend_from_slice(&(sec as i32).to_le_bytes());
        b.extend_from_slice(&nsec.to_le_bytes());
        b.extend_from_slice(&(self.frame.len() as u32 + 1).to_le_bytes());
        b.extend_from_slice(self.frame.as_bytes());
        b.push(0);
        let v = self.values();
        if self.imu {
            pad(&mut b, 8);
            v.iter().for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
        } else {
            b.push(self.status as u8);
            pad(&mut b, 2);
            b.extend_from_slice(&9u16.to_le_bytes());
            pad(&mut b, 8);
            v.iter().for_each(|x| b.extend_from_slice(&x.to_le_bytes()));
            b.push(3);
        }
        b.truncate(b.len() - self.cut);
        b
    }
}

fn field(name: &str, v: &[u8]) -> Vec<u8> {
    let mut f = ((name.len() + 1 + v.len()) as u32).to_le_bytes().to_vec();
    f.extend_from_slice(name.as_bytes());
    f.push(b'=');
    f.extend_from_slice(v);
    f
}

fn record(out: &mut Vec<u8>, fields: &[Vec<u8>], data: &[u8]) {
    let h: Vec<u8> = fields.concat();
    out.extend_from_slice(&(h.len() as u32).to_le_bytes());
    out.extend_from_slice(&h);
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    out.extend_from_slice(data);
}

/// A ROS 1 bag with one uncompressed chunk; `topics`: (name, 'i' Imu | 'f' NavSatFix).
fn ros1_bag(topics: &[(&str, char)], msgs: &[Msg], indexed: bool) -> Vec<u8> {
    let conn_rec = |out: &mut Vec<u8>, id: usize| {
        let (topic, t) = topics[id];
        let (ty, md5) = if t == 'i' { ("sensor_msgs/Imu", MD5_IMU) } else { ("sensor_msgs/NavSatFix", MD5_NAVSATFIX) };
        let data = [field("topic", topic.as_bytes()), field("type", ty.as_bytes()), field("md5sum", md5.as_bytes())];
        record(
            out,
            &[field("op", &[7]), field("conn", &(id as u32).to_le_bytes()), field("topic", topic.as_bytes())],
            &data.concat(),
        );
    };
    let mut inner = Vec::new();
    for id in 0..topics.len() {
        conn_rec(&mut inner, id);
    }
    let mut counts = vec![0u32; topics.len()];
    for m in msgs {
        let (sec, nsec) = m.sec_nsec();
        let t = ((nsec as u64) << 32) | sec as u64;
        record(
            &mut inner,
            &[field("op", &[2]), field("conn", &(m.conn as u32).to_le_bytes()), field("time", &t.to_le_bytes())],
            &m.ros1(),
        );
        counts[m.conn] += 1;
    }
    let header = |index_pos: u64| {
        let mut h = Vec::new();
        let f = [
            field("op", &[3]),
            field("index_pos", &index_pos.to_le_bytes()),
            field("conn_count", &(topics.len() as u32).to_le_bytes()),
            field("chunk_count", &1u32.to_le_bytes()),
        ];
        record(&mut h, &f, &[b' '; 64]);
        h
    };
    let mut out = b"#ROSBAG V2.0\n".to_vec();
    let chunk_pos = out.len() + header(0).len();
    let mut body = Vec::new();
    record(
        &mut body,
        &[field("op", &[5]), field("compression", b"none"), field("size", &(inner.len() as u32).to_le_bytes())],
        &inner,
    );
    for (id, &n) in counts.iter().enumerate() {
        let f = [
            field("op", &[4]),
            field("ver", &1u32.to_le_bytes()),
            field("conn", &(id as u32).to_le_bytes()),
            field("count", &n.to_le_bytes()),
        ];
        record(&mut body, &f, &vec![0u8; 12 * n as usize]);
    }
    let index_pos = chunk_pos + body.len();
    if indexed {
        for id in 0..topics.len() {
            conn_rec(&mut body, id);
        }
        let data: Vec<u8> = counts
            .iter()
            .enumerate()
            .flat_map(|(id, n)| [(id as u32).to_le_bytes(), n.to_le_bytes()].concat())
            .collect();
        let f = [
            field("op", &[6]),
            field("ver", &1u32.to_le_bytes()),
            field("chunk_pos", &(chunk_pos as u64).to_le_bytes()),
            field("start_time", &0u64.to_le_bytes()),
            field("end_time", &0u64.to_le_bytes()),
            field("count", &(topics.len() as u32).to_le_bytes()),
        ];
        record(&mut body, &f, &data);
    }
    out.extend_from_slice(&header(if indexed { index_pos as u64 } else { 0 }));
    out.extend_from_slice(&body);
    out
}

/// A ROS 2 bag in MCAP storage (CDR), one channel per topic.
fn mcap_bag(topics: &[(&str, char)], msgs: &[Msg]) -> Vec<u8> {
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let mut w = mcap::WriteOptions::new().compression(None).create(&mut buf).unwrap();
        let s_imu = w.add_schema("sensor_msgs/msg/Imu", "ros2msg", b"(omitted)").unwrap();
        let s_fix = w.add_schema("sensor_msgs/msg/NavSatFix", "ros2msg", b"(omitted)").unwrap();
        let none = BTreeMap::new();
        let ch: Vec<u16> = topics
            .iter()
            .map(|(t, k)| w.add_channel(if *k == 'i' { s_imu } else { s_fix }, t, "cdr", &none).unwrap())
            .collect();
        for (k, m) in msgs.iter().enumerate() {
            let h = mcap::records::MessageHeader {
                channel_id: ch[m.conn],
                sequence: k as u32,
                log_time: stamp_ns(m.step) as u64,
                publish_time: stamp_ns(m.step) as u64,
            };
            w.write_to_known_channel(&h, &m.cdr()).unwrap();
        }
        w.finish().unwrap();
    }
    buf.into_inner()
}

#[test]
fn the_ros2_drive_reader_is_built_on_the_same_messages() {
    let (_, raw) = both();
    let (d, rep) = egi_datasets::mcap_drive::read_ros2_mcap(husky("test1-ros2.mcap")).unwrap();
    eprintln!(
        "drive from test1-ros2.mcap: {} IMU, {} GNSS, {:.2} Hz, {:?}",
        d.imu.len(),
        d.gnss.len(),
        d.meta.imu_rate_hz,
        rep
    );
    assert_eq!(d.imu.len(), raw.imu.len() - 1);
    assert_eq!(d.gnss.len(), raw.fixes.len());
    let (a, b) = (&raw.imu[0], &raw.imu[1]);
    let dt = b.t_s - a.t_s;
    assert_eq!(d.imu[0].t_s, b.t_s);
    assert_eq!(d.imu[0].dtheta_rad, [b.gyro_rad_s[0] * dt, -b.gyro_rad_s[1] * dt, -b.gyro_rad_s[2] * dt]);
    assert_eq!(d.imu[0].dvel_m_s, [b.accel_m_s2[0] * dt, -b.accel_m_s2[1] * dt, -b.accel_m_s2[2] * dt]);
    assert_eq!(d.gnss[0].lat_rad, raw.fixes[0].lat_deg.to_radians());
    assert_eq!(d.gnss[0].std_ned_m[2], raw.fixes[0].cov_enu[8].sqrt());
}
