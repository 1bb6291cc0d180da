//! `egi bench`: filter-steps per second (one step = one IMU increment with its share of
//! updates) for N instances on every available backend, on a prepared drive.

use std::time::Instant;

use egi_kernels::FilterParams;
use egi_tuner::backend::{Backend, EvalOptions};

use crate::cpu::CpuBackend;
use crate::run::{PreparedDrive, RunOptions};

/// One measurement.
#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchRow {
    pub backend: String,
    pub instances: usize,
    pub steps_per_instance: usize,
    pub seconds: f64,
    pub filter_steps_per_s: f64,
}

/// `n` candidates around `base`, with τ and the noise spread so the instances differ.
pub fn candidates(base: &FilterParams, n: usize) -> Vec<FilterParams> {
    (0..n)
        .map(|k| {
            let mut p = *base;
            let u = (k as f64 + 0.5) / n as f64;
            p.imu_time_offset_s = (u - 0.5) * 0.02;
            for a in &mut p.imu_noise.arw_rad_sqrt_s {
                *a *= 0.5 + u;
            }
            p
        })
        .collect()
}

/// Time `backend` on `n` instances of `steps` IMU steps each.
pub fn measure(
    backend: &mut dyn Backend,
    base: &FilterParams,
    n: usize,
    steps: usize,
) -> Result<BenchRow, egi_tuner::BackendError> {
    let c = candidates(base, n);
    let t = Instant::now();
    let m = backend.evaluate(0, &c, &EvalOptions::default())?;
    let s = t.elapsed().as_secs_f64();
    let total: u64 = m.iter().map(|x| x.steps).sum();
    Ok(BenchRow {
        backend: backend.describe(),
        instances: n,
        steps_per_instance: steps,
        seconds: s,
        filter_steps_per_s: total as f64 / s,
    })
}

/// CPU rows for each N (steps per instance capped so each row takes about a second).
pub fn cpu_rows(drive: &PreparedDrive, base: &FilterParams, ns: &[usize], steps: usize) -> Vec<BenchRow> {
    let run = RunOptions { max_steps: Some(steps), ..RunOptions::default() };
    let mut b = CpuBackend::new(vec![drive.clone()], run);
    ns.iter().filter_map(|&n| measure(&mut b, base, n, steps).ok()).collect()
}
