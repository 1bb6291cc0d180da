//! Sensor models seen through the simulator: Allan deviation of a static IMU, GNSS error vs
//! reported σ per environment, reproducibility, timing chain.

use egi_datasets::presets::imu_preset;
use egi_datasets::sim::allan::{
    bias_instability, fit_white_gauss_markov, log_spaced_clusters, overlapping_adev, white_density,
};
use egi_datasets::sim::{simulate, simulate_full, SimSpec};
use egi_datasets::Drive;

fn static_drive(duration_s: f64, rate_hz: f64) -> Drive {
    let mut spec = SimSpec::preset("static");
    spec.duration_override_s = Some(duration_s);
    spec.imu_rate_hz = Some(rate_hz);
    simulate(&spec).unwrap()
}

/// Per-axis increments of the gyros (0) or accelerometers (1).
fn axis(d: &Drive, sensor: usize, i: usize) -> Vec<f64> {
    d.imu.iter().map(|s| if sensor == 0 { s.dtheta_rad[i] } else { s.dvel_m_s[i] }).collect()
}

#[test]
fn static_hour_shows_arw_vrw_and_accel_bias_instability() {
    let d = static_drive(3600.0, 200.0);
    let p = imu_preset("imu1000-allan").unwrap();
    let tau0 = 1.0 / 200.0;
    let mut b_acc = Vec::new();
    for i in 0..3 {
        for sensor in 0..2 {
            let x = axis(&d, sensor, i);
            let c = overlapping_adev(&x, tau0, &log_spaced_clusters(x.len(), 10));
            let want = if sensor == 0 { p.gyro.white_density } else { p.accel.white_density };
            let n = white_density(&c, 0.1, 2.0).unwrap();
            eprintln!("axis {i} sensor {sensor}: white {n:.4e} (preset {want:.4e})");
            assert!((n / want - 1.0).abs() < 0.10, "axis {i} sensor {sensor}: {n} vs {want}");
            if sensor == 1 {
                // bias instability from the floor, with enough clusters (τ ≤ ~T/8)
                let (b_max, tau) = bias_instability(&c, n, x.len() * 3 / 4).unwrap();
                let fit = fit_white_gauss_markov(&c, 0.1, 0).unwrap();
                let ug = egi_datasets::presets::MICRO_G;
                eprintln!(
                    "axis {i} accel: B fitted {:.3} µg (τc {:.0} s); curve maximum read-off {:.3} µg at τ = {tau:.0} s",
                    fit.bias_instability / ug,
                    fit.gm_corr_time_s,
                    b_max / ug
                );
                b_acc.push(fit.bias_instability);
            }
        }
    }
    let b_mean = b_acc.iter().sum::<f64>() / 3.0;
    let b_want = 1.211 * egi_datasets::presets::MICRO_G;
    eprintln!(
        "accel bias instability, 3-axis mean: {:.3} µg (preset 1.211 µg)",
        b_mean / egi_datasets::presets::MICRO_G
    );
    assert!((b_mean / b_want - 1.0).abs() < 0.15, "{b_mean} vs {b_want}");
}

/// The gyro's bias instability (0.0015 °/h) only rises above its ARW (0.0005 °/√h) beyond
/// τ ≈ (N / 0.664 B)² ≈ 900 s, which an hour cannot resolve: a 24-hour static at 10 Hz
/// (as many samples as an hour at 200 Hz) does.
#[test]
fn day_long_static_shows_gyro_bias_instability() {
    let d = static_drive(24.0 * 3600.0, 10.0);
    let p = imu_preset("imu1000-allan").unwrap();
    let mut bs = Vec::new();
    for i in 0..3 {
        let x = axis(&d, 0, i);
        let c = overlapping_adev(&x, 0.1, &log_spaced_clusters(x.len(), 10));
        let n = white_density(&c, 1.0, 20.0).unwrap();
        assert!((n / p.gyro.white_density - 1.0).abs() < 0.10, "ARW axis {i}: {n}");
        let (b_max, tau) = bias_instability(&c, n, x.len() * 3 / 4).unwrap();
        let fit = fit_white_gauss_markov(&c, 1.0, 0).unwrap();
        let dh = |x: f64| x.to_degrees() * 3600.0;
        eprintln!(
            "axis {i} gyro: B fitted {:.5} deg/h (τc {:.0} s); curve maximum read-off {:.5} deg/h at τ = {tau:.0} s",
            dh(fit.bias_instability),
            fit.gm_corr_time_s,
            dh(b_max)
        );
        bs.push(fit.bias_instability);
    }
    let b_mean = bs.iter().sum::<f64>() / 3.0;
    let want = 0.0015f64.to_radians() / 3600.0;
    eprintln!("gyro bias instability, 3-axis mean: {:.5} deg/h (preset 0.0015)", b_mean.to_degrees() * 3600.0);
    assert!((b_mean / want - 1.0).abs() < 0.15, "{b_mean} vs {want}");
}

fn gnss_ratio(scenario: &str, duration_s: f64) -> (f64, f64, usize) {
    let mut spec = SimSpec::preset(scenario);
    spec.duration_override_s = Some(duration_s);
    spec.reference_imu = Some(String::new());
    let out = simulate_full(&spec).unwrap();
    let mut se = 0.0;
    let mut ss = 0.0;
    for (f, e) in out.drive.gnss.iter().zip(&out.gnss_errors_ned_m) {
        se += e[0] * e[0] + e[1] * e[1];
        ss += f.std_ned_m[0].powi(2) + f.std_ned_m[1].powi(2);
    }
    let n = out.drive.gnss.len();
    // the recorded error really is fix − (truth + lever arm): check one fix
    let k = n / 2;
    let f = &out.drive.gnss[k];
    let s = out.trajectory.eval(f.t_s);
    let lever = nalgebra::Vector3::from(out.drive.meta.lever_arm_body_m.unwrap());
    let ant = s.ned_from_body * lever;
    let d = egi_kernels::earth::ned_offset_m(s.lat_rad, s.lon_rad, s.h_m, f.lat_rad, f.lon_rad, f.h_m) - ant;
    let e = out.gnss_errors_ned_m[k];
    assert!((d.x - e[0]).abs() < 1e-3 && (d.y - e[1]).abs() < 1e-3 && (d.z - e[2]).abs() < 1e-3, "{d:?} vs {e:?}");
    ((se / ss).sqrt(), (ss / n as f64).sqrt(), n)
}

#[test]
fn urban_gnss_errors_exceed_the_reported_sigma_and_open_sky_matches_it() {
    let (r_urban, s_urban, n_urban) = gnss_ratio("urban", 1800.0);
    let (r_open, s_open, n_open) = gnss_ratio("open-sky", 1800.0);
    eprintln!("urban: RMS error / RMS σ = {r_urban:.2} (RMS σ {s_urban:.3} m, {n_urban} fixes)");
    eprintln!("open-sky: RMS error / RMS σ = {r_open:.2} (RMS σ {s_open:.3} m, {n_open} fixes)");
    assert!(r_urban > 1.5, "{r_urban}");
    assert!(r_open > 0.8 && r_open < 1.2, "{r_open}");
    assert!(s_urban > s_open);
}

#[test]
fn urban_switches_between_fixed_and_float_and_tunnel_loses_gnss_and_pps() {
    let mut spec = SimSpec::preset("urban");
    spec.duration_override_s = Some(1200.0);
    spec.reference_imu = Some(String::new());
    let d = simulate(&spec).unwrap();
    let info = d.meta.sim.as_ref().unwrap();
    eprintln!(
        "urban 20 min: solution counts {:?}, wrong fixes {}, outliers {}",
        info.gnss_solution_counts, info.gnss_wrong_fixes, info.gnss_outliers
    );
    assert!(info.gnss_solution_counts[0] > 100 && info.gnss_solution_counts[1] > 20, "{:?}", info.gnss_solution_counts);
    let switches = d.gnss.windows(2).filter(|w| w[0].solution != w[1].solution).count();
    assert!(switches > 10, "{switches}");

    let mut spec = SimSpec::preset("tunnel");
    spec.reference_imu = Some(String::new());
    let d = simulate(&spec).unwrap();
    assert_eq!(d.meta.gnss_outages_s.len(), 1);
    let [a, b] = d.meta.gnss_outages_s[0];
    eprintln!("tunnel outage {:.1} s", b - a);
    assert!(((b - a) - 215.0).abs() < 1e-6, "{a} {b}");
    // no fix inside, fixes right before and after
    assert!(d.gnss.iter().all(|f| f.t_s < a || f.t_s >= b));
    let gap = d.gnss.windows(2).map(|w| w[1].t_s - w[0].t_s).fold(0.0, f64::max);
    assert!((215.0..=217.0).contains(&gap), "{gap}");
    // the stamps drift while PPS is lost (3 ppm) and snap back after
    let t_true = d.imu_true_t_s.as_ref().unwrap();
    let delay = d.meta.true_imu_delay_s.unwrap();
    let err_at = |t: f64| {
        let k = t_true.partition_point(|x| *x < t);
        d.imu[k].t_s - t_true[k] - delay
    };
    let e_end = err_at(b - 1.0);
    eprintln!("RTC error at the end of the tunnel: {:.1} µs", e_end * 1e6);
    assert!((e_end - 3e-6 * (b - 1.0 - a.floor())).abs() < 2e-4, "{e_end}");
    assert!(err_at(b + 5.5).abs() < 2e-4);
}

#[test]
fn default_drive_has_the_documented_shape() {
    let d = simulate(&SimSpec::preset("default")).unwrap();
    let dur = d.truth.last().unwrap().t_s - d.truth[0].t_s;
    eprintln!("default: {dur:.0} s, {} IMU samples, {} fixes", d.imu.len(), d.gnss.len());
    assert!((300.0..=480.0).contains(&dur), "{dur}");
    assert_eq!(d.meta.imu_preset.as_deref(), Some("imu1000-allan"));
    assert_eq!(d.meta.true_imu_delay_s, Some(7.3e-3));
    let info = d.meta.sim.as_ref().unwrap();
    // the first stop is the 60 s alignment
    assert!((info.stops_s[0][1] - info.stops_s[0][0] - 60.0).abs() < 1e-9);
    assert!(info.stops_s.len() >= 3);
    // stamps = true + delay + small RTC/jitter terms
    let tt = d.imu_true_t_s.as_ref().unwrap();
    let off: Vec<f64> = d.imu.iter().zip(tt).map(|(s, t)| s.t_s - t - 7.3e-3).collect();
    assert!(off.iter().all(|o| o.abs() < 2e-4));
    // reference IMU at its own rate, correctly stamped
    let r = d.reference_imu.as_ref().unwrap();
    assert_eq!(r.rate_hz, 250.0);
    assert!((r.samples.len() as f64 - dur * 250.0).abs() < 2.0);
    // truth held exactly static in the alignment period
    assert!(d.truth[..11_000].iter().all(|s| s.vel_ned_m_s == [0.0; 3] && s.rpy_rad == d.truth[0].rpy_rad));
}

#[test]
fn same_seed_is_bit_identical_and_another_seed_differs() {
    let mut spec = SimSpec::preset("default");
    spec.duration_override_s = Some(120.0);
    let a = simulate(&spec).unwrap();
    let b = simulate(&spec).unwrap();
    assert!(a == b, "same seed gave different drives");
    let bits = |d: &Drive| {
        d.imu.iter().flat_map(|s| s.dtheta_rad.iter().chain(&s.dvel_m_s).map(|x| x.to_bits())).collect::<Vec<_>>()
    };
    assert_eq!(bits(&a), bits(&b));
    spec.seed = Some(12345);
    let c = simulate(&spec).unwrap();
    assert_eq!(a.truth, c.truth, "the seed changes errors, not the trajectory");
    let differ = a.imu.iter().zip(&c.imu).filter(|(x, y)| x.dtheta_rad != y.dtheta_rad).count();
    assert!(differ > a.imu.len() / 2, "{differ}");
    assert!(a.gnss.iter().zip(&c.gnss).any(|(x, y)| x.lat_rad != y.lat_rad));
}

#[test]
fn bad_scenarios_give_clear_errors() {
    use egi_datasets::sim::{Scenario, SimError};
    let e = simulate(&SimSpec::preset("no-such")).unwrap_err();
    assert!(matches!(e, SimError::UnknownScenario(_)), "{e}");
    let mut spec = SimSpec::preset("default");
    spec.imu_preset = Some("bogus".into());
    assert!(matches!(simulate(&spec).unwrap_err(), SimError::UnknownImu(_)));
    let bad = "name = \"x\"\nseed = 1\nimu = \"perfect\"\n[start]\nlat_deg = 1.0\nlon_deg = 2.0\nh_m = 0.0\nheading_deg = 0.0\n[[segment]]\nkind = \"cruise\"\ndistance_m = 100.0\n";
    let sc = Scenario::parse(bad, "x.toml").unwrap();
    let err = egi_datasets::sim::build_trajectory(&sc, &SimSpec::preset("x")).err().unwrap();
    assert!(err.to_string().contains("segment 0"), "{err}");
    let e = Scenario::parse("name = 3", "y.toml").unwrap_err();
    assert!(e.to_string().starts_with("y.toml"), "{e}");
}

#[test]
fn scenario_noise_overrides_scale_the_imu_model_and_the_gnss_errors() {
    // `imu_noise_scale` and `gnss_white_scale` (the kf-gins-track-hard scenario uses both)
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/open-sky.toml")).unwrap();
    let dir = std::env::temp_dir().join(format!("egi-sim-overrides-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let with =
        text.replacen("imu_delay_ms = 7.3", "imu_delay_ms = 7.3\nimu_noise_scale = 3.0\ngnss_white_scale = 2.0", 1);
    assert_ne!(with, text, "open-sky.toml changed: the override lines were not inserted");
    let file = dir.join("open-sky-x.toml");
    std::fs::write(&file, with).unwrap();
    let run = |scenario: &str| {
        let mut spec = SimSpec::preset(scenario);
        spec.duration_override_s = Some(900.0);
        spec.reference_imu = Some(String::new());
        simulate_full(&spec).unwrap()
    };
    let (plain, scaled) = (run("open-sky"), run(file.to_str().unwrap()));
    let ratio = |o: &egi_datasets::sim::SimOutput| {
        let (mut se, mut ss) = (0.0, 0.0);
        for (f, e) in o.drive.gnss.iter().zip(&o.gnss_errors_ned_m) {
            se += e[0] * e[0] + e[1] * e[1];
            ss += f.std_ned_m[0].powi(2) + f.std_ned_m[1].powi(2);
        }
        (se / ss).sqrt()
    };
    let (r_plain, r_scaled) = (ratio(&plain), ratio(&scaled));
    eprintln!("GNSS RMS error / RMS σ: open-sky {r_plain:.3}, with gnss_white_scale = 2: {r_scaled:.3}");
    assert!((r_scaled / r_plain - 2.0).abs() < 0.2, "{r_scaled} vs 2 × {r_plain}");
    let (a, b) = (plain.drive.meta.true_imu_noise.unwrap(), scaled.drive.meta.true_imu_noise.unwrap());
    for i in 0..3 {
        assert!((b.arw_rad_sqrt_s[i] / a.arw_rad_sqrt_s[i] - 3.0).abs() < 1e-12);
        assert!((b.vrw_m_s_sqrt_s[i] / a.vrw_m_s_sqrt_s[i] - 3.0).abs() < 1e-12);
        // the oracle's bias σ combines Gauss-Markov (scaled) and turn-on (not scaled) parts
        assert!(b.gyro_bias_std_rad_s[i] > 1.5 * a.gyro_bias_std_rad_s[i]);
        assert_eq!(b.gyro_scale_std[i], a.gyro_scale_std[i]);
    }
    // and the IMU really is noisier: the increments differ from the same seed's
    let differ = plain.drive.imu.iter().zip(&scaled.drive.imu).filter(|(x, y)| x.dtheta_rad != y.dtheta_rad).count();
    assert!(differ > plain.drive.imu.len() / 2, "{differ}");
    let bad = text.replacen("imu_delay_ms = 7.3", "imu_delay_ms = 7.3\ngnss_white_scale = -1.0", 1);
    std::fs::write(&file, bad).unwrap();
    let mut spec = SimSpec::preset(file.to_str().unwrap());
    spec.duration_override_s = Some(300.0);
    let e = simulate(&spec).unwrap_err();
    assert!(e.to_string().contains("gnss_white_scale"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The urban GNSS stays as harsh as it was before the vibration came (issue 25): the raw fixes'
/// horizontal error statistics per seed, in bands around the values measured when it was
/// pinned (2D RMS, max, share of fixes beyond 3× their reported horizontal σ).
#[test]
fn urban_raw_fix_statistics_are_pinned() {
    // (seed, RMS m, max m, share beyond 3σ)
    let pinned = [(11u64, 0.922, 11.48, 0.370), (3, 1.373, 13.39, 0.395)];
    for (seed, rms0, max0, share0) in pinned {
        let mut spec = SimSpec::preset("urban");
        spec.seed = Some(seed);
        let out = simulate_full(&spec).unwrap();
        let fixes = &out.drive.gnss;
        let e_h: Vec<f64> = out.gnss_errors_ned_m.iter().map(|e| e[0].hypot(e[1])).collect();
        let n = e_h.len() as f64;
        let rms = (e_h.iter().map(|e| e * e).sum::<f64>() / n).sqrt();
        let max = e_h.iter().fold(0.0f64, |a, b| a.max(*b));
        let beyond =
            e_h.iter().zip(fixes).filter(|(e, f)| **e > 3.0 * f.std_ned_m[0].hypot(f.std_ned_m[1])).count() as f64 / n;
        eprintln!(
            "urban seed {seed}: {} fixes, 2D RMS {rms:.3} m, max {max:.2} m, {:.1} % beyond 3σ",
            n,
            100.0 * beyond
        );
        assert!((rms / rms0 - 1.0).abs() < 0.05, "seed {seed}: RMS {rms:.3} m, pinned {rms0}");
        assert!((max / max0 - 1.0).abs() < 0.05, "seed {seed}: max {max:.2} m, pinned {max0}");
        assert!((beyond - share0).abs() < 0.02, "seed {seed}: {beyond:.3} beyond 3σ, pinned {share0}");
    }
}

/// The reference IMU rides on the main IMU's body: it senses the same vibration (the tunnel
/// with the car's, idle and driving). Summed over common 20 ms windows (4 main samples at
/// 200 Hz, 5 reference samples at 250 Hz, at the true times), the two IMUs' angle increments
/// differ by under 1 % of what the vibration adds to the main one; without the vibration on the
/// reference they would differ by all of it, which the time-sync check takes for timing.
#[test]
fn the_reference_imu_senses_the_main_imus_vibration() {
    let run = |vibration: Option<&str>| {
        let mut spec = SimSpec::preset("tunnel");
        spec.duration_override_s = Some(200.0);
        spec.vibration = vibration.map(str::to_string);
        simulate(&spec).unwrap()
    };
    let (vib, calm) = (run(None), run(Some("none")));
    // Σ Δθ (x, y) of the samples whose true end time lies in each window, for windows with
    // exactly `n` samples (drops and duplicates leave windows out)
    let sums = |t: &[f64], s: &[egi_kernels::ImuSample], n: usize, t0: f64| {
        let mut out = std::collections::BTreeMap::new();
        for (k, ti) in t.iter().enumerate() {
            let w = ((ti - t0) / 0.02 - 1e-6).floor() as i64;
            let e = out.entry(w).or_insert((0usize, [0.0f64; 2]));
            e.0 += 1;
            e.1[0] += s[k].dtheta_rad[0];
            e.1[1] += s[k].dtheta_rad[1];
        }
        out.into_iter()
            .filter(|(_, (c, _))| *c == n)
            .map(|(w, (_, v))| (w, v))
            .collect::<std::collections::BTreeMap<_, _>>()
    };
    let t0 = vib.truth[0].t_s;
    let main = |d: &Drive| sums(d.imu_true_t_s.as_ref().unwrap(), &d.imu, 4, t0);
    let r = vib.reference_imu.as_ref().expect("the tunnel has a reference IMU");
    let rt: Vec<f64> = r.samples.iter().map(|s| s.t_s).collect();
    let (m_vib, m_calm, refs) = (main(&vib), main(&calm), sums(&rt, &r.samples, 5, t0));
    let (mut d_ref, mut d_vib, mut n) = (0.0, 0.0, 0usize);
    for (w, a) in &m_vib {
        let (Some(b), Some(c)) = (refs.get(w), m_calm.get(w)) else { continue };
        for i in 0..2 {
            d_ref += (a[i] - b[i]).powi(2);
            d_vib += (a[i] - c[i]).powi(2);
        }
        n += 1;
    }
    assert!(n > 8000, "{n} common windows");
    let (rms_ref, rms_vib) = ((d_ref / n as f64).sqrt(), (d_vib / n as f64).sqrt());
    eprintln!("20 ms angle sums: reference − main RMS {rms_ref:.3e} rad, vibration's share {rms_vib:.3e} rad");
    assert!(rms_vib > 1e-5, "the vibration adds {rms_vib:.2e} rad per 20 ms");
    assert!(rms_ref < 0.01 * rms_vib, "the reference misses the vibration: {rms_ref:.2e} against {rms_vib:.2e} rad");
}
