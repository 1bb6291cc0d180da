//! `egi bench`: filter-steps per second (one step = one IMU increment with its share of
//! updates) for N instances on every available backend, on a prepared drive.

use std::time::Instant;

use egi_kernels::FilterParams;
use egi_tuner::backend::{Backend, EvalOptions};

use crate::cpu::{CpuBackend, Kernel};
use crate::run::{PreparedDrive, RunOptions};

/// One measurement. JSON (`egi bench --json`): `backend`, `kernel`, `n`, `steps_per_instance`,
/// `seconds`, `steps_per_s`.
#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchRow {
    pub backend: String,
    /// The CPU kernel ("scalar" or "batched"), or the GPU variant.
    pub kernel: String,
    #[serde(rename = "n")]
    pub instances: usize,
    pub steps_per_instance: usize,
    pub seconds: f64,
    #[serde(rename = "steps_per_s")]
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
        kernel: String::new(),
        instances: n,
        steps_per_instance: steps,
        seconds: s,
        filter_steps_per_s: total as f64 / s,
    })
}

/// CPU rows for each N, both kernels measured in the same run (scalar then batched at each N,
/// so that both see the same machine load); `steps` IMU steps per instance.
pub fn cpu_rows(drive: &PreparedDrive, base: &FilterParams, ns: &[usize], steps: usize) -> Vec<BenchRow> {
    let run = RunOptions { max_steps: Some(steps), ..RunOptions::default() };
    let mut rows = Vec::new();
    for &n in ns {
        for kernel in [Kernel::Scalar, Kernel::Batched] {
            let mut b = CpuBackend::new(vec![drive.clone()], run.clone()).with_kernel(kernel);
            if let Ok(mut r) = measure(&mut b, base, n, steps) {
                r.kernel = kernel.name().into();
                rows.push(r);
            }
        }
    }
    rows
}
