//! Filter-steps per second of the GPU batch (and of the CPU backend for comparison) on a
//! synthetic drive, for several batch sizes N.
//!
//! `cargo run --release -p egi-host --example bench_gpu -- [seconds of drive] [N ...]`
//! (defaults: 20 s, N ∈ {1, 64, 1024, 4096}). `EGI_GPU_ADAPTER=software|hardware|auto`;
//! `EGI_GPU_PRECISION=f64|f32` for one precision (default: both, in the same run);
//! `EGI_GPU_LAYOUT=invocation|workgroup` for one f64 layout (default: both, in the same run;
//! the workgroup-per-instance layout exists for f64 only).
//! One filter-step = one IMU increment of one instance with its share of updates.

use std::time::Instant;

use egi_gpu::{GpuBatch, GpuContext, GpuOptions, Layout, LayoutPreference, Precision, PrecisionPreference};
use egi_kernels::FilterParams;
use egi_runner::run::{run_instance, RunOptions};
use egi_runner::synthetic::synthetic_drive;
use rayon::prelude::*;

fn main() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        // silences Mesa's harmless warning; SAFETY: no other thread exists yet
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir()) };
    }
    let args: Vec<String> = std::env::args().skip(1).collect();
    let secs: f64 = args.first().and_then(|a| a.parse().ok()).unwrap_or(20.0);
    let ns: Vec<usize> = if args.len() > 1 {
        args[1..].iter().filter_map(|a| a.parse().ok()).collect()
    } else {
        vec![1, 64, 1024, 4096]
    };
    let drive = synthetic_drive(secs, 1);
    let steps = drive.steps() as f64;
    let run = RunOptions::default();
    // the EGI_GPU_* variables, read here at the edge (the library never reads them)
    let opts = GpuOptions::from_vars(|k| std::env::var(k).ok()).unwrap_or_else(|e| panic!("{e}"));
    let pref = opts.adapter;
    // EGI_GPU_PRECISION=f64|f32 measures one precision; auto (default) both, f64 where offered
    let precisions = match opts.precision {
        PrecisionPreference::F64 => vec![Precision::F64],
        PrecisionPreference::F32 => vec![Precision::F32],
        PrecisionPreference::Auto => vec![Precision::F64, Precision::F32],
    };
    // (precision, layout) variants: f64 in both layouts unless EGI_GPU_LAYOUT names one
    let layouts = match opts.layout {
        LayoutPreference::Invocation => vec![Layout::InvocationPerInstance],
        LayoutPreference::Workgroup => vec![Layout::WorkgroupPerInstance],
        LayoutPreference::Auto => vec![Layout::InvocationPerInstance, Layout::WorkgroupPerInstance],
    };
    let variants: Vec<(Precision, Layout)> = precisions
        .iter()
        .flat_map(|&p| layouts.iter().map(move |&l| (p, l)))
        .filter(|&(p, l)| p == Precision::F64 || l == Layout::InvocationPerInstance)
        .collect();
    let params_for = |n: usize| -> Vec<FilterParams> {
        let mut params = vec![FilterParams::default(); n];
        for (k, p) in params.iter_mut().enumerate() {
            p.imu_time_offset_s = (k % 41) as f64 * 1e-4 - 2e-3;
            p.updates.nhc_enabled = k % 2 == 0;
            p.updates.zupt_enabled = true;
        }
        params
    };
    println!("drive: {secs} s at 200 Hz ({steps} steps per instance)");
    // rows[variant][n] = (steps/s, worst final-position difference vs CPU)
    let mut rows: Vec<((Precision, Layout), Vec<(f64, f64)>)> = vec![];
    let mut cpu_rates = vec![0.0; ns.len()];
    let mut cpu_done = false;
    for &(prec, layout) in &variants {
        let variant = GpuOptions { adapter: pref, precision: prec.into(), layout: layout.into(), ..opts };
        let ctx = match GpuContext::new(&variant) {
            Ok(c) => c,
            Err(e) => {
                println!("{prec:?}: no adapter ({e})");
                continue;
            }
        };
        let t = Instant::now();
        let mut batch = GpuBatch::new(ctx, &variant).expect("pipeline");
        if let Some(v) = std::env::var("EGI_GPU_INSTANCE_STEPS").ok().and_then(|v| v.parse().ok()) {
            batch.plan.max_instance_steps_per_dispatch = v;
        }
        if let Some(v) = std::env::var("EGI_GPU_SAMPLES_PER_DISPATCH").ok().and_then(|v| v.parse().ok()) {
            batch.plan.max_samples_per_dispatch = v;
        }
        println!("{}", batch.describe());
        println!(
            "  dispatch plan: {:?}; pipeline build (JIT or cache): {:.1} s",
            batch.plan,
            t.elapsed().as_secs_f64()
        );
        let id = batch.add_drive(drive.clone()).expect("upload");
        let _ = batch.evaluate(id, &[FilterParams::default()], &RunOptions { max_steps: Some(10), ..run.clone() });
        let mut r = vec![];
        for (j, &n) in ns.iter().enumerate() {
            let params = params_for(n);
            let t = Instant::now();
            let g = batch.evaluate(id, &params, &run).expect("GPU batch");
            let gs = steps * n as f64 / t.elapsed().as_secs_f64();
            // the CPU reference on at most 256 instances (its rate does not depend on N beyond that)
            let nc = n.min(256);
            let t = Instant::now();
            let c: Vec<_> = params[..nc].par_iter().map(|p| run_instance(&drive, p, &run, &mut |_| {})).collect();
            if !cpu_done {
                cpu_rates[j] = steps * nc as f64 / t.elapsed().as_secs_f64();
            }
            let worst = g
                .iter()
                .zip(&c)
                .map(|(a, b)| {
                    let (x, y) = (a.final_nav.unwrap(), b.final_nav.unwrap());
                    egi_kernels::earth::ned_offset_m(y.lat_rad, y.lon_rad, y.h_m, x.lat_rad, x.lon_rad, x.h_m).norm()
                })
                .fold(0.0f64, f64::max);
            println!("  N = {n:>6}: {gs:>10.0} filter-steps/s (GPU−CPU final position ≤ {worst:.1e} m)");
            r.push((gs, worst));
        }
        // the top-k replay's cost: the same batch with 8 instances recording a 10 Hz trajectory
        if let Some(&n) = ns.iter().find(|&&n| n >= 64) {
            let params = params_for(n);
            let req = egi_gpu::TrajRequest { instances: (0..8).collect(), every_n: 20 };
            let t = Instant::now();
            let _ = batch.evaluate(id, &params, &run).expect("GPU batch");
            let plain = t.elapsed().as_secs_f64();
            let t = Instant::now();
            let (_, trajs) = batch.evaluate_recording(id, &params, &run, &req).expect("GPU batch with trajectories");
            let rec = t.elapsed().as_secs_f64();
            let points: usize = trajs.iter().map(Vec::len).sum();
            println!("  N = {n:>6} with 8 trajectories at 10 Hz ({points} points): {:.0} filter-steps/s, {:.2}× the time without", steps * n as f64 / rec, rec / plain);
        }
        cpu_done = true;
        rows.push(((prec, layout), r));
    }
    print!("{:>6} |", "N");
    let short = |l: Layout| if l == Layout::InvocationPerInstance { "inv" } else { "wg" };
    for ((p, l), _) in &rows {
        print!(" {:>16} |", format!("{} {} steps/s", p.name(), short(*l)));
    }
    // ratios against the first row (f64 invocation-per-instance when measured)
    let first = rows.first().map(|(v, _)| *v);
    for ((p, l), _) in rows.iter().skip(1) {
        let (p0, l0) = first.expect("a first row");
        print!(" {:>12} |", format!("{} {}/{} {}", p.name(), short(*l), p0.name(), short(l0)));
    }
    println!(" {:>14}", "CPU steps/s");
    for (j, &n) in ns.iter().enumerate() {
        print!("{n:>6} |");
        for (_, r) in &rows {
            print!(" {:>16.0} |", r[j].0);
        }
        for (_, r) in rows.iter().skip(1) {
            print!(" {:>12.2} |", r[j].0 / rows[0].1[j].0);
        }
        println!(" {:>14.0}", cpu_rates[j]);
    }
}
