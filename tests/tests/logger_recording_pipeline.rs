//! A simulated consumer-MEMS car drive written the way a logger with its own clock records it
//! (CSV of rates in g and deg/s stamped in ms since power-up, 120 ms late; RTKLIB time tags;
//! an RTKLIB `.pos` at 4 Hz; the IMU mounted rotated in the car), described only by a
//! manifest and tuned with the outage objective: the GNSS course-rate sync and the tuner find
//! the delay, and the tuned config drifts less than the base over outages it was not tuned on.

use std::fmt::Write as _;
use std::io::Write as _;

use egi_datasets::recorded::gpstime;
use egi_drive_io::load::load_drive;
use egi_host::tune::{tune, BackendChoice, TuneConfig};
use egi_kernels::outage::OutagePlan;
use egi_runner::outage::outage_report;
use egi_runner::run::PreparedDrive;
use nalgebra::{Matrix3, Vector3};

const DELAY_S: f64 = 0.120;
const WEEK: i64 = 2381;

#[test]
fn a_logger_recording_with_an_unknown_delay_is_synced_tuned_and_beats_its_base_on_new_outages() {
    let mut spec = egi_datasets::sim::SimSpec::preset("kf-gins-track");
    spec.imu_preset = Some("adis16465".into());
    spec.imu_rate_hz = Some(100.0);
    spec.imu_delay_s = Some(DELAY_S);
    spec.duration_override_s = Some(540.0);
    spec.seed = Some(11);
    let d = egi_datasets::sim::simulate(&spec).expect("simulate");
    let dir = egi_tests::scratch_dir("logger-recording");

    // the IMU is mounted with body = M · imu; the logger writes imu-frame rates
    let m = egi_kernels::rot::dcm_from_euler(&[std::f64::consts::PI, 0.0, -std::f64::consts::FRAC_PI_2]);
    let imu_from_body: Matrix3<f64> = m.transpose();
    let g0 = 9.80665;
    let t0 = d.imu[0].t_s; // stamped seconds of week
    let power_up_ms = 3_326_339.0;
    let mut csv = String::with_capacity(d.imu.len() * 60);
    for w in d.imu.windows(2) {
        let dt = w[1].t_s - w[0].t_s;
        let a = imu_from_body * Vector3::from(w[1].dvel_m_s) / dt / g0;
        let g = imu_from_body * Vector3::from(w[1].dtheta_rad) / dt;
        let t_ms = power_up_ms + ((w[1].t_s - t0) * 1000.0).round();
        writeln!(
            csv,
            "{:.6},{:.6},{:.6},{:.5},{:.5},{:.5},{t_ms}",
            a.x,
            a.y,
            a.z,
            g.x.to_degrees(),
            g.y.to_degrees(),
            g.z.to_degrees()
        )
        .unwrap();
    }
    std::fs::write(dir.join("imu.csv"), &csv).unwrap();
    // time tags: the logger's start and its ticks (ms since the start), the CSV's first and
    // last rows at the tag file's start and end
    let t_first = d.imu[1].t_s;
    let t_last = d.imu[d.imu.len() - 1].t_s;
    let start_gps = gpstime::gps_from_week_sow(WEEK, t_first);
    let start_posix = start_gps + gpstime::GPS_EPOCH_UNIX_S;
    let mut tag = Vec::new();
    let mut header = b"TIMETAG RTKLIB demo5".to_vec();
    header.resize(60, 0);
    tag.extend_from_slice(&header);
    tag.extend_from_slice(&1000u32.to_le_bytes());
    tag.extend_from_slice(&(start_posix.floor() as u32).to_le_bytes());
    tag.extend_from_slice(&(start_posix - start_posix.floor()).to_le_bytes());
    let span_ms = ((t_last - t_first) * 1000.0).round() as u32;
    for k in (0..=span_ms).step_by(100) {
        tag.extend_from_slice(&k.to_le_bytes());
        tag.extend_from_slice(&(k * 50).to_le_bytes());
    }
    tag.extend_from_slice(&span_ms.to_le_bytes());
    tag.extend_from_slice(&(span_ms * 50).to_le_bytes());
    std::fs::write(dir.join("imu.csv.tag"), &tag).unwrap();
    // RTKLIB solution at the GNSS rate, GPST calendar times
    let mut pos = String::from("% program   : simulated\n%  GPST                  latitude(deg) longitude(deg)  height(m)   Q  ns   sdn(m)   sde(m)   sdu(m)  sdne(m)  sdeu(m)  sdun(m) age(s)  ratio\n");
    for f in &d.gnss {
        let (y, mo, da, h, mi, s) = gpstime::gpst_calendar_from_gps(gpstime::gps_from_week_sow(WEEK, f.t_s));
        writeln!(
            pos,
            "{y:04}/{mo:02}/{da:02} {h:02}:{mi:02}:{s:06.3} {:14.9} {:14.9} {:10.4} {:3} {:3} {:8.4} {:8.4} {:8.4} {:8.4} {:8.4} {:8.4} {:6.2} {:6.1}",
            f.lat_rad.to_degrees(),
            f.lon_rad.to_degrees(),
            f.h_m,
            1,
            20,
            f.std_ned_m[0],
            f.std_ned_m[1],
            f.std_ned_m[2],
            0.0,
            0.0,
            0.0,
            0.0,
            5.0
        )
        .unwrap();
    }
    std::fs::write(dir.join("gnss.pos"), &pos).unwrap();
    let lever = d.meta.lever_arm_body_m.expect("lever arm");
    let manifest = format!(
        "name = \"simulated logger car\"\n[imu]\npath = \"imu.csv\"\nformat = \"csv\"\ncolumns = [\"ax\", \"ay\", \"az\", \"gx\", \"gy\", \"gz\", \"t\"]\naccel_unit = \"g\"\ngyro_unit = \"deg/s\"\ntime = \"clock-ms\"\ntime_tags = \"imu.csv.tag\"\nrate_hz = 100\nbody_from_imu_rpy_deg = [180, 0, -90]\n[gnss]\npath = \"gnss.pos\"\nformat = \"rtklib-pos\"\nlever_arm_body_m = [{}, {}, {}]\n[imu_noise]\npreset = \"adis16465\"\n",
        lever[0], lever[1], lever[2]
    );
    let mp = dir.join("car.toml");
    std::fs::File::create(&mp).unwrap().write_all(manifest.as_bytes()).unwrap();

    let ld = load_drive(&mp, None).expect("the manifest loads");
    // the GNSS course-rate sync sees the delay
    let (range, base_tau, note) = egi_host::tune::recorded_tau_range_ms(&ld);
    assert!(base_tau.is_some(), "a confident estimate expected: {note}");
    eprintln!("{note}");
    assert!(range[0] <= DELAY_S * 1e3 && DELAY_S * 1e3 <= range[1], "τ range {range:?} misses the delay");
    let sync = egi_calib::gnss_sync::estimate_delay_gnss(
        &ld.drive.imu,
        &ld.drive.gnss,
        &egi_calib::gnss_sync::GnssSyncOptions { lever_arm_body_m: lever, ..Default::default() },
    )
    .expect("sync");
    assert!((sync.delay_ms - DELAY_S * 1e3).abs() < 40.0, "GNSS sync {} ms, true {} ms", sync.delay_ms, DELAY_S * 1e3);

    // tune with 15 s outages, then score on outages shifted by half a period
    let train_plan = OutagePlan { period_s: 60.0, length_s: 15.0, start_after_s: 90.0 };
    let out = dir.join("tune");
    let cfg = TuneConfig {
        train: vec![ld.clone()],
        validation: vec![],
        space: None,
        strategy: "sobol".parse().expect("strategy"),
        candidates: 48,
        objective: "outage".parse().unwrap(),
        backend: BackendChoice::Cpu,
        seed: 3,
        out_dir: out,
        progress: false,
        tau_steps_ms: vec![5.0, 1.0],
        resume: false,
        outage: Some(train_plan),
        gpu: Default::default(),
        smoothed: false,
        outage_phases: 0,
        pick_rule: Default::default(),
        time_blocks: None,
        holdout_drives: None,
    };
    let o = tune(cfg).expect("tune");
    let tau = o.report.tau_ms.expect("a τ");
    assert!((tau - DELAY_S * 1e3).abs() < 30.0, "tuned τ {tau} ms, true {} ms", DELAY_S * 1e3);
    let best = o.report.best.params;
    let p = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).expect("prepare");
    // (scored as the tuner scores a plan: its window 2 s after the course alignment, which
    // measures the alignment, not the drift, is left out)
    let check = OutagePlan { period_s: 60.0, length_s: 15.0, start_after_s: 120.0 };
    let tuned = outage_report(&p, &best, &check);
    let base = outage_report(&p, &ld.base, &check);
    eprintln!("base:\n{}tuned:\n{}", base.to_text(), tuned.to_text());
    assert!(tuned.outages.len() >= 6, "{}", tuned.to_text());
    assert!(tuned.rms_max_m < base.rms_max_m, "tuned {} m vs base {} m", tuned.rms_max_m, base.rms_max_m);
}
