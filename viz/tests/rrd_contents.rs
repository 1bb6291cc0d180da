//! Recordings decoded with rerun's own reader hold the expected entity paths and row
//! counts, computed from what was logged (the replays, the leaderboard, the drive).

use egi_datasets::sim::{simulate, SimSpec};
use egi_drive_io::load;
use egi_host::tune::{tune, BackendChoice, TuneConfig};
use egi_runner::replay::{replay, UpdateKind};
use egi_runner::run::PreparedDrive;
use egi_viz::paths::*;
use egi_viz::read::read_rrd;
use egi_viz::{record, MAX_SERIES_POINTS};

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("egi-viz-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn tune_recording_holds_tracks_errors_nis_imu_errors_and_the_landscape() {
    let dir = scratch("tune");
    let ld = load::default_drive(None).unwrap();
    let drive = ld.drive.clone();
    let cfg = TuneConfig {
        train: vec![ld],
        validation: vec![],
        space: None,
        strategy: egi_tuner::StrategyKind::Sobol,
        candidates: 8,
        objective: "rmse2d".parse().unwrap(),
        backend: BackendChoice::Cpu,
        gpu: Default::default(),
        seed: 5,
        out_dir: dir.join("sweep"),
        progress: false,
        tau_steps_ms: vec![5.0],
        resume: false,
        outage: None,
        smoothed: false,
        outage_phases: 0,
        pick_rule: Default::default(),
        time_blocks: None,
        holdout_drives: None,
    };
    let mut o = tune(cfg).unwrap();
    let (replays, source) = o.replay_best(3, 20);
    assert!(source.starts_with("CPU"), "{source}");
    assert_eq!(replays.len(), 4, "3 best + the base config");
    assert_eq!(replays[0].params, o.best, "best #1 is the sweep's best");
    let rrd = dir.join("tune.rrd");
    let tuned = record::TuneLandscape {
        leaderboard: &o.leaderboard,
        space: &o.space,
        tau_ms: o.report.tau_ms,
        true_delay_ms: o.true_delay_ms,
    };
    let written = record::record_tune(&rrd, &drive, &tuned, &replays, "# test").unwrap();
    let c = read_rrd(&rrd).unwrap();
    assert!(c.blueprint_messages > 0, "the layout is stored in the file");

    // tracks: the reference and every replay, in ENU and on the map, one static row each
    for e in [WORLD_REFERENCE.to_string(), TOP_REFERENCE.to_string(), MAP_REFERENCE.to_string()]
        .into_iter()
        .chain((1..=4).flat_map(|k| [world_candidate(k), top_candidate(k), map_candidate(k)]))
    {
        assert_eq!(c.rows(&e), 1, "{e}: {:?}", c.entities.get(&e));
    }
    assert_eq!(c.instances(&world_candidate(1), "LineStrips3D:strips"), 1);
    // a track's vertices: the replay's samples (thinned to the cap)
    assert_eq!(
        c.vertices(&world_candidate(1), "LineStrips3D:strips"),
        replays[0].samples.len().min(egi_viz::MAX_TRACK_VERTICES)
    );
    assert_eq!(
        c.vertices(&map_candidate(2), "GeoLineStrings:line_strings"),
        replays[1].samples.len().min(egi_viz::MAX_TRACK_VERTICES)
    );
    // GNSS fixes coloured by solution type: every fix, each under its type
    let mut total = 0;
    for (i, name) in SOLUTION_NAMES.iter().enumerate() {
        let n = drive.gnss.iter().filter(|f| f.solution.index() == i).count();
        assert_eq!(c.instances(&world_gnss(name), "Points3D:positions"), n, "{name}");
        assert_eq!(c.instances(&map_gnss(name), "GeoPoints:positions"), n, "{name}");
        assert_eq!(c.instances(&top_gnss(name), "Points2D:positions"), n, "{name}");
        total += n;
    }
    assert_eq!(total, drive.gnss.len());

    // errors with ±3σ: one row per replay sample with truth, on the GPS timeline
    let best = &replays[0];
    let with_truth = best.samples.iter().filter(|s| s.errors.is_some()).count();
    assert!(with_truth > 1000);
    for q in ["position", "velocity", "attitude"] {
        let axes = if q == "attitude" { ATTITUDE_AXES } else { POSITION_AXES };
        for a in axes {
            for part in ["error", "plus_3sigma", "minus_3sigma"] {
                let e = error_series(q, a, part);
                let st = c.entities.get(&e).unwrap_or_else(|| panic!("{e} missing"));
                assert_eq!(st.rows - st.static_rows, with_truth, "{e}");
                assert_eq!(st.timelines, vec![TIMELINE_GPS.to_string()], "{e}");
            }
        }
    }
    // NIS: every accepted update of each type, with its two bounds
    for kind in UpdateKind::ALL {
        let n = best.nis.iter().filter(|e| e.kind == kind).count();
        let e = nis_series(kind.name(), "nis");
        let st = c.entities.get(&e);
        assert_eq!(st.map_or(0, |s| s.rows - s.static_rows), n.min(MAX_SERIES_POINTS), "{e}");
        if n > 0 {
            assert_eq!(c.rows(&nis_series(kind.name(), "chi2_upper")) - 1, 2);
        }
    }
    assert!(best.nis.iter().any(|e| e.kind == UpdateKind::Gnss) && best.nis.iter().any(|e| e.kind == UpdateKind::Zupt));
    // the GNSS judgment's marks: one point per fix of each verdict, none where there is none
    for (verdict, part, _, _) in egi_viz::gnss_verdict_marks() {
        let n = best.nis.iter().filter(|e| e.kind == UpdateKind::Gnss && e.verdict == verdict).count();
        let e = nis_series("gnss", part);
        assert_eq!(c.entities.get(&e).map_or(0, |s| s.rows - s.static_rows), n.min(MAX_SERIES_POINTS), "{e}");
    }
    // estimated IMU errors every sample; the simulator's true values at the start (and end for biases)
    let e = imu_series("gyro_bias", "x", "estimate");
    assert_eq!(c.rows(&e) - 1, best.samples.len());
    assert_eq!(c.rows(&imu_series("accel_bias", "z", "true")) - 1, 2);
    assert_eq!(c.rows(&imu_series("gyro_scale", "y", "true")) - 1, 1);
    // the landscape: one 2D point per finished candidate, for each free parameter
    let finished = o.leaderboard.entries.iter().filter(|e| e.score.is_some_and(f64::is_finite) && !e.diverged).count();
    assert!(finished >= 8);
    let free: Vec<_> = o
        .space
        .params()
        .iter()
        .enumerate()
        .filter(|(_, p)| p.is_free())
        .map(|(j, _)| o.leaderboard.parameters[j].clone())
        .collect();
    assert!(free.len() >= 4);
    for p in &free {
        assert_eq!(c.instances(&landscape(p), "Points2D:positions"), finished, "{p}");
    }
    let st = c.entities.get(TUNING_SCORE).unwrap();
    assert_eq!(st.rows - st.static_rows, finished);
    assert_eq!(st.timelines, vec![TIMELINE_CANDIDATE.to_string()]);
    assert_eq!(c.rows(TUNING_TAU), 1);
    assert_eq!(c.rows(SUMMARY), 1);
    // the writer's own account agrees with the file
    for (path, rows) in &written.entities {
        assert!(c.entities.contains_key(path.as_str()), "{path} logged but not in the file");
        let _ = rows;
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn run_recording_marks_gnss_outages_and_thins_long_series() {
    let dir = scratch("run");
    let d = simulate(&SimSpec::preset("tunnel")).unwrap();
    assert!(!d.meta.gnss_outages_s.is_empty(), "the tunnel scenario has an outage");
    let base = load::spec_sheet_params("imu1000-spec", d.meta.lever_arm_body_m.unwrap_or([0.0; 3]));
    let init = egi_runner::run::InitSpec::Auto(Default::default());
    let p = PreparedDrive::new(&d, &base, &init).unwrap();
    // every step kept: far more samples than a series may hold
    let r = replay(&p, &base, "spec sheet", 1);
    assert!(r.samples.len() > MAX_SERIES_POINTS * 2, "{} samples", r.samples.len());
    let rrd = dir.join("run.rrd");
    record::record_run(&rrd, &d, &r, "# run").unwrap();
    let c = read_rrd(&rrd).unwrap();
    assert_eq!(c.instances(WORLD_OUTAGES, "LineStrips3D:strips"), d.meta.gnss_outages_s.len());
    assert_eq!(c.instances(MAP_OUTAGES, "GeoLineStrings:line_strings"), d.meta.gnss_outages_s.len());
    let st = c.entities.get(GNSS_OUTAGE_FLAG).expect("outage flag series");
    assert_eq!(st.rows - st.static_rows, 4 * d.meta.gnss_outages_s.len());
    assert_eq!(st.timelines, vec![TIMELINE_GPS.to_string()]);
    let e = error_series("position", "north", "error");
    assert_eq!(c.rows(&e) - 1, MAX_SERIES_POINTS, "thinned to the cap");
    assert!(c.rows(&imu_series("gyro_bias", "z", "estimate")) - 1 == MAX_SERIES_POINTS);
    // no tuning entities in a run recording
    assert!(!c.entities.keys().any(|k| k.starts_with("tuning/")));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sync_recording_holds_the_correlation_curve_and_its_peak() {
    let dir = scratch("sync");
    let mut spec = SimSpec::preset("default");
    spec.duration_override_s = Some(180.0);
    let d = simulate(&spec).unwrap();
    let s = egi_calib::sync::estimate_delay_drive(&d, &Default::default()).unwrap();
    let rrd = dir.join("sync.rrd");
    record::record_sync(&rrd, &s, "# sync").unwrap();
    let c = read_rrd(&rrd).unwrap();
    let finite = s.lags_ms.iter().zip(&s.corr).filter(|(l, c)| l.is_finite() && c.is_finite()).count();
    assert!(finite > 50);
    // one strip whose vertices are the curve's points
    assert_eq!(c.instances(SYNC_CORRELATION, "LineStrips2D:strips"), 1);
    assert_eq!(c.vertices(SYNC_CORRELATION, "LineStrips2D:strips"), finite);
    assert_eq!(c.instances(SYNC_PEAK, "Points2D:positions"), 1);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_truncated_recording_is_an_error_naming_the_file() {
    let dir = scratch("trunc");
    let mut spec = SimSpec::preset("default");
    spec.duration_override_s = Some(120.0);
    let d = simulate(&spec).unwrap();
    let s = egi_calib::sync::estimate_delay_drive(&d, &Default::default()).unwrap();
    let rrd = dir.join("sync.rrd");
    record::record_sync(&rrd, &s, "# sync").unwrap();
    let bytes = std::fs::read(&rrd).unwrap();
    let cut = dir.join("cut.rrd");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    match read_rrd(&cut) {
        Err(e) => assert!(e.to_string().contains("cut.rrd"), "{e}"),
        Ok(c) => panic!("a half file decoded: {} messages", c.recording_messages),
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn smooth_recording_holds_both_passes_their_errors_and_the_outage() {
    use egi_runner::smooth::{smooth, SmoothOptions};
    let dir = scratch("smooth");
    let ld = load::scenario_drive("tunnel", Some(1)).unwrap();
    let prepared = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).unwrap();
    let s = smooth(&prepared, &ld.base, &SmoothOptions { every_n: 20, ..SmoothOptions::default() }).unwrap();
    let passes = s.replays(&prepared, &ld.base, 1);
    assert_eq!(passes[1].samples.len(), s.smoothed.len());
    let outages = ld.drive.meta.gnss_outages_s.clone();
    assert_eq!(outages.len(), 1, "the tunnel");
    let rrd = dir.join("smooth.rrd");
    record::record_smooth(&rrd, &ld.drive, &passes, &outages, "# smooth").unwrap();
    let c = read_rrd(&rrd).unwrap();
    assert!(c.blueprint_messages > 0);
    for (pass, r) in SMOOTH_PASSES.iter().zip(&passes) {
        for e in [world_pass(pass), top_pass(pass), map_pass(pass)] {
            assert_eq!(c.rows(&e), 1, "{e}");
        }
        assert_eq!(
            c.vertices(&world_pass(pass), "LineStrips3D:strips"),
            r.samples.len().min(egi_viz::MAX_TRACK_VERTICES)
        );
        let with_truth = r.samples.iter().filter(|x| x.errors.is_some()).count();
        assert!(with_truth > 5000, "{with_truth}");
        for q in ["position", "velocity", "attitude"] {
            let axes = if q == "attitude" { ATTITUDE_AXES } else { POSITION_AXES };
            for a in axes {
                for part in ["error", "plus_3sigma", "minus_3sigma"] {
                    let e = pass_error_series(q, a, pass, part);
                    let st = c.entities.get(&e).unwrap_or_else(|| panic!("{e} missing"));
                    assert_eq!(st.rows - st.static_rows, with_truth, "{e}");
                    assert_eq!(st.timelines, vec![TIMELINE_GPS.to_string()], "{e}");
                }
            }
        }
    }
    // the smoothed pass's σ is the smaller one inside the tunnel
    let (a, b) = (outages[0][0], outages[0][1]);
    let mid = |r: &egi_runner::replay::Replay| {
        r.samples.iter().find(|x| x.nav.t_s >= 0.5 * (a + b)).map(|x| x.pos_std_ned_m[0]).unwrap()
    };
    assert!(mid(&passes[1]) < 0.5 * mid(&passes[0]), "{} vs {}", mid(&passes[1]), mid(&passes[0]));
    // the outage: drawn once along the reference, and as a 0/1 step on the timeline
    assert_eq!(c.instances(WORLD_OUTAGES, "LineStrips3D:strips"), 1);
    assert_eq!(c.rows(GNSS_OUTAGE_FLAG) - 1, 4);
    assert!(c.entities.contains_key(SUMMARY));
    // the smoother keeps no NIS and no IMU-error estimates: none are drawn (the drive's true
    // IMU errors are)
    assert!(!c.entities.keys().any(|k| k.starts_with("nis/") || k.ends_with("/estimate")), "{:?}", c.entities.keys());
    let _ = std::fs::remove_dir_all(&dir);
}
