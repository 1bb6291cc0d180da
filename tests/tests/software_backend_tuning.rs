//! The WGSL batch on lavapipe (`--backend software`) serves the tuner through the
//! same `Backend` trait as the CPU, and the sweep's re-check of the top candidates on the CPU
//! reference agrees with it (a disagreement beyond 1 % would fail the sweep); the top-k replay
//! (`egi tune --rerun`) then comes from trajectories the kernel recorded, and matches the CPU
//! reference's replay. In CI a missing Vulkan adapter is a failure here, not a skip.

use egi_datasets::sim::{simulate, SimSpec};
use egi_drive_io::load::{spec_sheet_params, LoadedDrive};
use egi_host::tune::{tune, BackendChoice, TuneConfig};
use egi_kernels::align::FineAlignConfig;
use egi_runner::run::InitSpec;

fn open_sky_150_s() -> LoadedDrive {
    let mut spec = SimSpec::preset("open-sky");
    spec.duration_override_s = Some(150.0);
    // quiet: an idling start aligns to its end (most of these 150 s), and this test is about
    // the backends' agreement over the drive
    spec.vibration = Some("none".into());
    let drive = simulate(&spec).unwrap();
    let lever = drive.meta.lever_arm_body_m.unwrap();
    LoadedDrive {
        name: "open-sky 150 s".into(),
        file: None,
        sha256: None,
        base: spec_sheet_params("imu1000-spec", lever),
        init: InitSpec::Auto(FineAlignConfig::default()),
        notes: vec![],
        drive,
    }
}

#[test]
fn software_backend_sweep_agrees_with_the_cpu_recheck() {
    let ld = open_sky_150_s();
    let dir = egi_tests::scratch_dir("issue6-software");
    let cfg = TuneConfig {
        train: vec![ld],
        validation: vec![],
        space: None,
        strategy: egi_tuner::StrategyKind::Sobol,
        candidates: 4,
        objective: "rmse2d".parse().unwrap(),
        backend: BackendChoice::Software,
        // the EGI_GPU_* variables of the test process (read here, not in the library)
        gpu: egi_gpu::GpuOptions::from_vars(|k| std::env::var(k).ok()).expect("EGI_GPU_* variables"),
        seed: 1,
        out_dir: dir.clone(),
        progress: false,
        tau_steps_ms: vec![2.0],
        resume: false,
        outage: None,
        smoothed: false,
        outage_phases: 0,
        pick_rule: Default::default(),
        time_blocks: None,
        holdout_drives: None,
    };
    let mut o = tune(cfg).expect("sweep on lavapipe with the CPU re-check");
    assert!(o.backend.starts_with("software"), "backend {}", o.backend);
    let recheck = std::fs::read_to_string(dir.join("recheck.csv")).expect("recheck.csv");
    let rows: Vec<&str> = recheck.lines().filter(|l| !l.starts_with('#') && !l.starts_with("id,")).collect();
    assert!(!rows.is_empty(), "no re-checked candidates");
    for r in rows {
        assert!(r.trim_end().ends_with("true"), "re-check outside the budget: {r}");
    }
    assert!(o.report.best.score.is_finite() && o.report.best.score <= o.report.base_score);

    // the replays of the two best and the base config, from the kernel's trajectories
    let (replays, source) = o.replay_best(2, 20);
    assert!(source.starts_with("trajectories recorded by the kernel"), "{source}");
    assert_eq!(replays.len(), 3);
    assert_eq!(replays[0].params, o.best);
    for r in &replays {
        let cpu = egi_runner::replay::replay(&o.train0, &r.params, "cpu", 20);
        assert_eq!(r.samples.len(), cpu.samples.len(), "{}", r.label);
        assert!(r.samples.len() > 1000, "{}: {} samples", r.label, r.samples.len());
        let (g, c) = (r.samples.last().unwrap(), cpu.samples.last().unwrap());
        let d = egi_kernels::earth::ned_offset_m(
            c.nav.lat_rad,
            c.nav.lon_rad,
            c.nav.h_m,
            g.nav.lat_rad,
            g.nav.lon_rad,
            g.nav.h_m,
        )
        .norm();
        assert!(d < 1e-3, "{}: last replay sample {d:e} m from the CPU replay's", r.label);
        assert_eq!(r.metrics.gnss.count, cpu.metrics.gnss.count, "{}", r.label);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The `outage` objective (each window's maximum drift, at phases that cover the drive, with a
/// held-out score and a standard error) runs on lavapipe as on the CPU: the re-check of the top
/// candidates on the CPU reference agrees within 1 %, and the scores have their noise.
#[test]
fn software_backend_scores_each_outage_windows_maximum_as_the_cpu_does() {
    let dir = egi_tests::scratch_dir("outage-software");
    // one free parameter (a short sweep on lavapipe: 2 Sobol points and 2 sensitivity probes a
    // round, each at 2 phases)
    let space = egi_tuner::SearchSpace::new(vec![egi_tuner::ParamSpec::free(
        egi_tuner::ParamId::GnssStdScale,
        0.5,
        5.0,
        egi_tuner::Scale::Log,
    )])
    .unwrap();
    let cfg = TuneConfig {
        train: vec![open_sky_150_s()],
        validation: vec![],
        space: Some(space),
        strategy: egi_tuner::StrategyKind::Sobol,
        candidates: 2,
        objective: "outage".parse().unwrap(),
        backend: BackendChoice::Software,
        gpu: egi_gpu::GpuOptions::from_vars(|k| std::env::var(k).ok()).expect("EGI_GPU_* variables"),
        seed: 1,
        out_dir: dir.clone(),
        progress: false,
        tau_steps_ms: vec![2.0],
        resume: false,
        // 5 s without GNSS every 10 s from 30 s: 2 phases of 12 windows
        outage: Some(egi_kernels::outage::OutagePlan { period_s: 10.0, length_s: 5.0, start_after_s: 30.0 }),
        smoothed: false,
        outage_phases: 0,
        pick_rule: Default::default(),
        time_blocks: None,
        holdout_drives: None,
    };
    let o = tune(cfg).expect("the outage objective on lavapipe with the CPU re-check");
    assert!(o.backend.starts_with("software"), "backend {}", o.backend);
    let recheck = std::fs::read_to_string(dir.join("recheck.csv")).expect("recheck.csv");
    let rows: Vec<&str> = recheck.lines().filter(|l| !l.starts_with('#') && !l.starts_with("id,")).collect();
    assert!(!rows.is_empty(), "no re-checked candidates");
    for r in rows {
        assert!(r.trim_end().ends_with("true"), "re-check outside the budget: {r}");
    }
    let b = &o.report.best;
    assert!(b.score.is_finite() && b.score_se.is_some_and(|s| s > 0.0) && b.holdout_score.is_some(), "{b:?}");
    assert!(
        o.report.outage_windows.iter().all(|w| w.len() == 2 && w.iter().all(|&n| n >= 6)),
        "{:?}",
        o.report.outage_windows
    );
    let _ = std::fs::remove_dir_all(&dir);
}
