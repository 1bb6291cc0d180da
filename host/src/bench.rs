//! `egi bench`: filter-steps per second (one step = one IMU increment with its share of
//! updates) for N instances on every available backend, on a prepared drive. [`run_bench`]
//! plans and runs the whole benchmark (CPU kernels, then every wgpu adapter, precision and
//! layout the options allow) and reports each step as a [`BenchEvent`]; the CLI prints them.

use std::time::Instant;

use egi_drive_io::load::{self, LoadError};
use egi_gpu::gpu_backend::GpuBackend;
use egi_gpu::{AdapterPreference, GpuOptions, Layout, LayoutPreference, Precision, PrecisionPreference};
use egi_kernels::FilterParams;
use egi_runner::run::{PrepareError, PreparedDrive, RunOptions};
use egi_tuner::backend::{Backend, EvalOptions};

use egi_runner::cpu::{CpuBackend, Kernel};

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

/// IMU steps of the yardstick drive, the 57-minute kf-gins-track drive: a 4096-candidate
/// sweep over it takes `4096 · TRACK_STEPS / rate` at a backend's N = 4096 rate.
pub const TRACK_STEPS: f64 = 682_200.0;

/// What `egi bench` measures (the CLI fills it from its flags).
#[derive(Clone, Debug)]
pub struct BenchPlan {
    /// Instance counts, measured in this order on every backend.
    pub ns: Vec<usize>,
    /// IMU steps per instance for the CPU rows.
    pub cpu_steps: usize,
    /// IMU steps per instance for the wgpu rows.
    pub gpu_steps: usize,
    /// Skip the wgpu backends.
    pub cpu_only: bool,
    /// Largest N measured for the workgroup-per-instance layout on the software adapter.
    pub software_wg_max_n: usize,
    /// The adapter, precision and layout to measure (`Auto`: every one available).
    pub gpu: GpuOptions,
}

/// The time a 4096-candidate sweep over the kf-gins-track drive would take on one backend.
#[derive(Clone, Debug, PartialEq)]
pub struct SweepEstimate {
    pub backend: String,
    pub seconds: f64,
}

/// One step of [`run_bench`], in the order it happens.
#[derive(Clone, Debug)]
pub enum BenchEvent {
    /// The drive is prepared: its name and IMU steps after alignment.
    Drive { name: String, steps: usize },
    /// A CPU kernel's backend described (once per kernel, before the table).
    CpuKernel { kernel: String, backend: String },
    /// The table starts here.
    TableHeader,
    /// A measured row (CPU rows are named "cpu", wgpu rows by the backend's short name).
    Row(BenchRow),
    /// The batched CPU kernel's throughput over the scalar one's at `n` instances.
    CpuRatio { n: usize, ratio: f64 },
    /// The adapter behind `preference`, described once before its first row.
    Adapter { preference: AdapterPreference, adapter: String },
    /// `n` not measured: the workgroup layout on the software adapter above `max_n`.
    SkippedSoftwareWorkgroup { backend: String, n: usize, max_n: usize },
    /// A wgpu measurement that failed.
    Failed { backend: String, n: usize, error: String },
    /// A precision and layout the adapter does not offer.
    Unavailable { preference: AdapterPreference, precision: Precision, layout: Layout, error: String },
    /// Throughput of `variant` over the f64 invocation-per-instance kernel's at `n` instances
    /// on the adapter behind `preference`.
    GpuRatio { preference: AdapterPreference, variant: (Precision, Layout), n: usize, ratio: f64 },
    /// The 4096-candidate sweep estimate of a backend measured at N = 4096 (after every row).
    Sweep(SweepEstimate),
}

/// Everything [`run_bench`] measured.
#[derive(Clone, Debug)]
pub struct BenchReport {
    pub drive: String,
    /// IMU steps of the prepared drive after alignment.
    pub drive_steps: usize,
    /// The rows as reported (CPU rows named "cpu"), in measurement order.
    pub rows: Vec<BenchRow>,
    /// The sweep estimates of every backend measured at N = 4096.
    pub sweeps: Vec<SweepEstimate>,
}

/// Why the benchmark could not start (a backend that is unavailable or fails is reported as an
/// event instead).
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error(transparent)]
    Load(#[from] LoadError),
    #[error(transparent)]
    Prepare(#[from] PrepareError),
}

/// Runs `egi bench` on the built-in default drive: both CPU kernels at every N, then, unless
/// `plan.cpu_only`, every adapter (hardware and software unless the options name one) in each
/// precision and layout it offers (f64 in both layouts, f32 in the invocation layout, unless
/// the options name a precision or layout). `on_event` sees every step as it happens.
pub fn run_bench(plan: &BenchPlan, on_event: &mut dyn FnMut(BenchEvent)) -> Result<BenchReport, BenchError> {
    let ld = load::default_drive(None)?;
    let drive = PreparedDrive::new(&ld.drive, &ld.base, &ld.init)?;
    on_event(BenchEvent::Drive { name: ld.name.clone(), steps: drive.steps() });
    let mut rows = Vec::new();
    let mut sweeps = Vec::new();
    let mut row = |r: BenchRow, on_event: &mut dyn FnMut(BenchEvent)| {
        rows.push(r.clone());
        on_event(BenchEvent::Row(r));
    };

    let cpu = cpu_rows(&drive, &ld.base, &plan.ns, plan.cpu_steps);
    for r in cpu.iter().take(2) {
        on_event(BenchEvent::CpuKernel { kernel: r.kernel.clone(), backend: r.backend.clone() });
    }
    on_event(BenchEvent::TableHeader);
    for r in &cpu {
        let mut r = r.clone();
        r.backend = "cpu".into();
        if r.instances == 4096 {
            sweeps.push(SweepEstimate {
                backend: format!("cpu ({} kernel)", r.kernel),
                seconds: 4096.0 * TRACK_STEPS / r.filter_steps_per_s,
            });
        }
        row(r, on_event);
    }
    for r in cpu.iter().filter(|r| r.kernel == "batched") {
        if let Some(s) = cpu.iter().find(|s| s.kernel == "scalar" && s.instances == r.instances) {
            on_event(BenchEvent::CpuRatio { n: r.instances, ratio: r.filter_steps_per_s / s.filter_steps_per_s });
        }
    }

    if !plan.cpu_only {
        let gpu = plan.gpu;
        // every adapter unless the options name one
        let adapters = match gpu.adapter {
            AdapterPreference::Auto => vec![AdapterPreference::Hardware, AdapterPreference::Software],
            p => vec![p],
        };
        // both precisions on every adapter (f64 only where it offers SHADER_F64), f64 in
        // both layouts (the workgroup-per-instance one exists for f64 only), unless the
        // options name a precision or a layout
        let variants: Vec<(Precision, Layout)> = [
            (Precision::F64, Layout::InvocationPerInstance),
            (Precision::F64, Layout::WorkgroupPerInstance),
            (Precision::F32, Layout::InvocationPerInstance),
        ]
        .into_iter()
        .filter(|&(p, _)| gpu.precision == PrecisionPreference::Auto || PrecisionPreference::from(p) == gpu.precision)
        .filter(|&(_, l)| gpu.layout == LayoutPreference::Auto || LayoutPreference::from(l) == gpu.layout)
        .collect();
        for pref in adapters {
            let mut rates: Vec<((Precision, Layout), Vec<(usize, f64)>)> = vec![];
            let mut described = false;
            for &(prec, layout) in &variants {
                let run = RunOptions { max_steps: Some(plan.gpu_steps), ..RunOptions::default() };
                let opts = GpuOptions { adapter: pref, precision: prec.into(), layout: layout.into(), ..gpu };
                match GpuBackend::new(&opts, vec![drive.clone()], run) {
                    Ok(mut b) => {
                        if !described {
                            on_event(BenchEvent::Adapter { preference: pref, adapter: b.adapter() });
                            described = true;
                        }
                        let name = b.short_name();
                        let mut r = vec![];
                        for &n in &plan.ns {
                            // ~20× slower on lavapipe (BENCHMARKS.md): large N would take most of an hour
                            if b.is_software() && layout == Layout::WorkgroupPerInstance && n > plan.software_wg_max_n {
                                on_event(BenchEvent::SkippedSoftwareWorkgroup {
                                    backend: name.clone(),
                                    n,
                                    max_n: plan.software_wg_max_n,
                                });
                                continue;
                            }
                            match measure(&mut b, &ld.base, n, plan.gpu_steps) {
                                Ok(mut m) => {
                                    m.backend = name.clone();
                                    m.kernel = format!("{prec:?} {}", layout.name());
                                    r.push((n, m.filter_steps_per_s));
                                    if m.instances == 4096 {
                                        sweeps.push(SweepEstimate {
                                            backend: m.backend.clone(),
                                            seconds: 4096.0 * TRACK_STEPS / m.filter_steps_per_s,
                                        });
                                    }
                                    row(m, on_event);
                                }
                                Err(e) => {
                                    on_event(BenchEvent::Failed { backend: name.clone(), n, error: e.to_string() })
                                }
                            }
                        }
                        rates.push(((prec, layout), r));
                    }
                    Err(e) => on_event(BenchEvent::Unavailable {
                        preference: pref,
                        precision: prec,
                        layout,
                        error: e.to_string(),
                    }),
                }
            }
            let find = |v: (Precision, Layout)| rates.iter().find(|(k, _)| *k == v).map(|(_, r)| r);
            let inv64 = find((Precision::F64, Layout::InvocationPerInstance));
            for v in [(Precision::F64, Layout::WorkgroupPerInstance), (Precision::F32, Layout::InvocationPerInstance)] {
                if let (Some(base), Some(other)) = (inv64, find(v)) {
                    for (n, b) in base {
                        if let Some((_, o)) = other.iter().find(|(m, _)| m == n) {
                            on_event(BenchEvent::GpuRatio { preference: pref, variant: v, n: *n, ratio: o / b });
                        }
                    }
                }
            }
        }
    }
    for s in &sweeps {
        on_event(BenchEvent::Sweep(s.clone()));
    }
    Ok(BenchReport { drive: ld.name, drive_steps: drive.steps(), rows, sweeps })
}
