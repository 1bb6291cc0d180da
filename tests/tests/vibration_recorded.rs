//! The vibration of a real car's IMU, measured on the shared highway recording (comma2k19,
//! ../shared/datasets/real-drives/comma2k19-highway/): the figures docs/simulator.md gives
//! ("Vehicle vibration") and the simulator's `car` vibration preset takes are recomputed here
//! from the file. Run with `--nocapture` to see them.

use std::path::{Path, PathBuf};

use egi_datasets::sim::vibration::{measure, rates_of};
use egi_drive_io::load::{load_drive, LoadedDrive};
use egi_drive_io::static_learn::{learn_static_thresholds, LearnError};
use egi_runner::run::{run_instance, PreparedDrive, RunOptions};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("repo root").to_path_buf()
}

/// CAN speed (t, m/s) of the highway car.
fn can_speed() -> Vec<(f64, f64)> {
    let p = repo().parent().unwrap().join("shared/datasets/real-drives/comma2k19-highway/can_speed.csv");
    let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            let week: f64 = c.first()?.parse().ok()?;
            let sow: f64 = c.get(1)?.parse().ok()?;
            Some((week * 604_800.0 + sow, c.get(2)?.parse().ok()?))
        })
        .collect()
}

#[test]
fn the_highway_car_vibrates_as_the_car_vibration_preset_says() {
    let ld = load_drive(&repo().join("docs/manifests/comma2k19-highway.toml"), None).expect("load");
    let imu = &ld.drive.imu;
    let t0 = imu[0].t_s - (imu[1].t_s - imu[0].t_s);
    let (f, w, dt) = rates_of(&imu[..], t0);
    let rate = 1.0 / dt;
    // the motion below 2 Hz (0.5 s moving average) removed; Welch over 256-sample (2.5 s) windows
    let fa = measure(&f, rate, 0.5, 256);
    let wa = measure(&w, rate, 0.5, 256);
    let deg = |x: [f64; 3]| x.map(f64::to_degrees);
    eprintln!("IMU {rate:.1} Hz, {} samples", imu.len());
    eprintln!(
        "accel residual σ {:?} m/s², peak {:?} Hz, half-power band {:?} Hz",
        fa.residual_std, fa.peak_hz, fa.half_power_band_hz
    );
    eprintln!(
        "gyro residual σ {:?} °/s, peak {:?} Hz, half-power band {:?} Hz",
        deg(wa.residual_std),
        wa.peak_hz,
        wa.half_power_band_hz
    );
    // by speed: 5 s pieces, each with its mean CAN speed
    let speed = can_speed();
    let v_at = |t: f64| {
        let k = speed.partition_point(|s| s.0 < t).min(speed.len() - 1);
        speed[k].1
    };
    let piece = (5.0 / dt) as usize;
    let mut by_speed = Vec::new();
    for a in (0..imu.len() - piece).step_by(piece) {
        let v = (a..a + piece).map(|k| v_at(imu[k].t_s)).sum::<f64>() / piece as f64;
        let (sa, sw) = (measure(&f[a..a + piece], rate, 0.5, 128), measure(&w[a..a + piece], rate, 0.5, 128));
        eprintln!("{v:5.1} m/s: accel σ {:.3?} m/s², gyro σ {:.3?} °/s", sa.residual_std, deg(sw.residual_std));
        by_speed.push((v, sa.residual_std[2]));
    }
    // no trend with speed over 8-20 m/s: the slowest and the fastest pieces vibrate alike
    let (slow, fast) = by_speed.iter().fold(((f64::MAX, 0.0), (0.0, 0.0)), |(s, f), p| {
        (if p.0 < s.0 { *p } else { s }, if p.0 > f.0 { *p } else { f })
    });
    eprintln!("slowest piece {:.1} m/s: vertical σ {:.3}; fastest {:.1} m/s: {:.3}", slow.0, slow.1, fast.0, fast.1);
    // the vibration band proper: above 5 Hz, without the body's bounce, pitch and roll on its
    // suspension (1-3 Hz), which is motion the simulator's smooth truth does not have
    let (mut acc5, mut gyr5) = ([(0.0, 0.0); 3], [(0.0, 0.0); 3]);
    for axis in 0..3 {
        let fx: Vec<f64> = f.iter().map(|v| v[axis]).collect();
        let wx: Vec<f64> = w.iter().map(|v| v[axis]).collect();
        let (sa, pa) = egi_datasets::sim::vibration::band_above(&fx, rate, 256, 5.0);
        let (sg, pg) = egi_datasets::sim::vibration::band_above(&wx, rate, 256, 5.0);
        eprintln!(
            "axis {axis} above 5 Hz: accel σ {sa:.3} m/s² (peak {pa:.1} Hz), gyro σ {:.3} °/s (peak {pg:.1} Hz)",
            sg.to_degrees()
        );
        acc5[axis] = (sa, pa);
        gyr5[axis] = (sg, pg);
    }
    let car = egi_datasets::presets::vibration_preset("car").expect("car preset");
    for i in 0..3 {
        let (m, p) = (acc5[i].0, car.drive_accel_std_m_s2[i]);
        assert!((m / p - 1.0).abs() < 0.1, "accel axis {i}: measured {m:.3}, preset {p:.3} m/s²");
        let (m, p) = (gyr5[i].0, car.drive_gyro_std_rad_s[i]);
        assert!((m / p - 1.0).abs() < 0.1, "gyro axis {i}: measured {m:.5}, preset {p:.5} rad/s");
    }
    // the wheel-hop band the preset resonates at: the vertical specific force's peak, inside
    // the half-power band of the residual above 2 Hz
    assert!((acc5[2].1 - car.drive_accel_freq_hz).abs() < 1.0, "vertical peak {} Hz", acc5[2].1);
    let [a, b] = fa.half_power_band_hz[2];
    assert!(a <= car.drive_accel_freq_hz && car.drive_accel_freq_hz <= b, "preset outside [{a}, {b}] Hz");
    // the angular rate above 5 Hz is broad (peaks at 5.7, 46 and 13.5 Hz): the preset puts it in
    // the same wheel-hop band
    assert_eq!(car.drive_gyro_freq_hz, car.drive_accel_freq_hz);
}

/// Times of the static detector's epochs with the IMU alone deciding (no GNSS speed veto, no
/// filter-speed guard), with the drive's base thresholds.
fn imu_only_static_times(ld: &LoadedDrive) -> Vec<f64> {
    let mut base = ld.base;
    base.static_detect.gnss_speed_max_m_s = f64::INFINITY;
    base.static_detect.filter_speed_max_m_s = 0.0;
    let p = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).expect("prepare");
    let (mut times, mut last) = (Vec::new(), 0u64);
    let m = run_instance(&p, &base, &RunOptions::default(), &mut |f| {
        if f.stats.static_epochs > last {
            last = f.stats.static_epochs;
            times.push(f.time_s());
        }
    });
    assert!(m.diverged.is_none(), "{:?}", m.diverged);
    times
}

/// Stops on the real recordings with thresholds learned from the drive (issue 25), the IMU alone
/// deciding. The walk (the one recording that starts standing) learns them from its start and
/// finds stops only where its RTK fixes stand (under 0.3 m/s over ±1 s); the highway car never
/// stands, so it has nothing to learn from (an error naming the missing static start) and its
/// driving vibration keeps the data-sheet thresholds off the whole drive (CAN speed 8-20 m/s).
#[test]
fn learned_thresholds_find_stops_where_the_recordings_stand_and_none_while_they_move() {
    let walk = load_drive(&repo().join("docs/manifests/rtklibexplorer-walk.toml"), None).expect("load walk");
    let learned = learn_static_thresholds(&walk.drive, &egi_kernels::params::StaticDetect::default()).expect("learn");
    eprintln!("walk: {}", learned.describe());
    assert_eq!(walk.base.static_detect, learned.after, "the manifest's default (auto) learns");
    let times = imu_only_static_times(&walk);
    let fixes = &walk.drive.gnss;
    let (mut judged, mut moving) = (0usize, Vec::new());
    for t in &times {
        let near: Vec<&egi_kernels::GnssFix> = fixes.iter().filter(|f| (f.t_s - t).abs() <= 1.0).collect();
        if near.len() < 2 {
            continue;
        }
        judged += 1;
        let (a, b) = (near[0], near[near.len() - 1]);
        let d = egi_kernels::earth::ned_offset_m(a.lat_rad, a.lon_rad, a.h_m, b.lat_rad, b.lon_rad, b.h_m);
        let speed = d.x.hypot(d.y) / (b.t_s - a.t_s);
        if speed >= 0.3 {
            moving.push((*t, speed));
        }
    }
    eprintln!(
        "walk: {} static epochs, {judged} inside the GNSS span, {} where the fixes move",
        times.len(),
        moving.len()
    );
    assert!(judged > 200, "{judged} static epochs inside the GNSS span (the walk stands at its start)");
    assert!(moving.is_empty(), "static while the RTK fixes move: {:?}", &moving[..moving.len().min(5)]);

    let car = load_drive(&repo().join("docs/manifests/comma2k19-highway.toml"), None).expect("load car");
    let e = learn_static_thresholds(&car.drive, &car.base.static_detect).expect_err("nothing to learn");
    assert!(matches!(e, LearnError::NoStaticStart(_)), "{e}");
    eprintln!("highway car: {e}");
    assert_eq!(car.base.static_detect, egi_kernels::params::StaticDetect::default());
    let times = imu_only_static_times(&car);
    assert!(times.is_empty(), "{} static epochs on the highway, the first at {:?}", times.len(), times.first());
}

/// `static_detect.thresholds` in a manifest: "learned" on a drive that never stands is an error
/// naming the key and the missing static start; an unknown mode names the key and the modes.
#[test]
fn manifest_static_thresholds_key_errors_name_the_key() {
    let text = std::fs::read_to_string(repo().join("docs/manifests/comma2k19-highway.toml")).unwrap();
    let shared = repo().parent().unwrap().join("shared");
    let text = text.replace("../../../shared", &shared.display().to_string());
    let dir = egi_tests::scratch_dir("static-thresholds-key");
    let error_of = |extra: &str| {
        let p = dir.join("drive.toml");
        std::fs::write(&p, format!("{text}\n[static_detect]\n{extra}\n")).unwrap();
        match load_drive(&p, None) {
            Ok(_) => panic!("accepted: {extra}"),
            Err(e) => e.to_string(),
        }
    };
    let e = error_of("thresholds = \"learned\"");
    assert!(e.contains("static_detect.thresholds") && e.contains("static start"), "{e}");
    let e = error_of("thresholds = \"sometimes\"");
    assert!(e.contains("static_detect.thresholds") && e.contains("\"fixed\""), "{e}");
    let e = error_of("thresholds = 3");
    assert!(e.contains("static_detect.thresholds"), "{e}");
    // fixed: the data-sheet values, as written
    let p = dir.join("drive.toml");
    std::fs::write(&p, format!("{text}\n[static_detect]\nthresholds = \"fixed\"\naccel_std_max_m_s2 = 0.07\n"))
        .unwrap();
    let ld = load_drive(&p, None).expect("fixed loads");
    assert_eq!(ld.base.static_detect.accel_std_max_m_s2, 0.07);
}
