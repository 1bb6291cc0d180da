//! Cross-crate integration tests of egi-workbench live in `tests/tests/`; this library holds
//! their shared helpers.

use std::path::PathBuf;

/// A fresh, empty scratch folder under the system temp dir, unique per test and process.
pub fn scratch_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("egi-tests-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create scratch dir");
    d
}

/// The sweep the issue-7 experiments run: Sobol on the CPU backend, τ refined 5 → 0.05 ms, no
/// validation drive, no progress bar (each example sets what it varies afterwards).
pub fn cpu_sobol_sweep(
    train: egi_drive_io::load::LoadedDrive,
    objective: &str,
    candidates: usize,
    seed: u64,
    out_dir: PathBuf,
) -> egi_host::tune::TuneConfig {
    egi_host::tune::TuneConfig {
        train: vec![train],
        validation: vec![],
        space: None,
        strategy: egi_tuner::StrategyKind::Sobol,
        candidates,
        objective: objective.parse().expect("objective"),
        backend: egi_host::tune::BackendChoice::Cpu,
        gpu: Default::default(),
        seed,
        out_dir,
        progress: false,
        tau_steps_ms: egi_tuner::TauRefine::default().steps_ms,
        resume: false,
        outage: None,
        smoothed: false,
        outage_phases: 0,
        pick_rule: Default::default(),
        time_blocks: None,
        holdout_drives: None,
    }
}
