//! The vibration of a real car's IMU, measured on the shared highway recording (comma2k19,
//! ../shared/datasets/real-drives/comma2k19-highway/): the figures docs/simulator.md gives
//! ("Vehicle vibration") and the simulator's `car` vibration preset takes are recomputed here
//! from the file. Run with `--nocapture` to see them.

use std::path::{Path, PathBuf};

use egi_datasets::sim::vibration::{measure, rates_of};
use egi_drive_io::load::load_drive;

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
    let car = egi_datasets::presets::vibration_preset("car").expect("car preset");
    for i in 0..3 {
        let (m, p) = (fa.residual_std[i], car.drive_accel_std_m_s2[i]);
        assert!((m / p - 1.0).abs() < 0.2, "accel axis {i}: measured {m:.3}, preset {p:.3} m/s²");
        let (m, p) = (wa.residual_std[i], car.drive_gyro_std_rad_s[i]);
        assert!((m / p - 1.0).abs() < 0.2, "gyro axis {i}: measured {m:.5}, preset {p:.5} rad/s");
    }
    // vertical specific force: the road band the preset resonates at
    let [a, b] = fa.half_power_band_hz[2];
    // the angular rate's: the body's pitch and roll, near the 2 Hz high-pass edge
    assert!((wa.peak_hz[1] - car.drive_gyro_freq_hz).abs() < 1.0, "gyro peak {} Hz", wa.peak_hz[1]);
    assert!(
        a <= car.drive_accel_freq_hz && car.drive_accel_freq_hz <= b,
        "preset {} Hz outside [{a}, {b}] Hz",
        car.drive_accel_freq_hz
    );
}
