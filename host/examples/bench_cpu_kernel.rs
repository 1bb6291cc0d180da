//! Scalar vs batched CPU kernel on one thread, same run, default drive (no rayon: the per-core
//! figures behind docs/cpu-kernel.md). `cargo run --release -p egi-host --example
//! bench_cpu_kernel -- [N] [STEPS] [scalar|batched|both]`.

use std::time::Instant;

use egi_runner::run::{run_instance, PreparedDrive, RunOptions};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(64);
    let steps: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(2000);
    let which = args.get(3).cloned().unwrap_or_else(|| "both".into());
    let ld = egi_drive_io::load::default_drive(None).expect("default drive");
    let drive = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).expect("prepare");
    let cands = egi_host::bench::candidates(&ld.base, n);
    let run = RunOptions { max_steps: Some(steps), ..RunOptions::default() };
    let lanes = egi_runner::cpu_batched::lanes();
    for round in 0..2 {
        if which != "batched" {
            let t = Instant::now();
            let total: u64 = cands.iter().map(|p| run_instance(&drive, p, &run, &mut |_| {}).steps).sum();
            let s = t.elapsed().as_secs_f64();
            println!(
                "round {round} scalar : {n} × {steps} steps, 1 thread: {:.3} s, {:.0} steps/s",
                s,
                total as f64 / s
            );
        }
        if which != "scalar" {
            use egi_kernels::batch::Isa;
            let isas: &[Isa] =
                if egi_kernels::batch::avx2_fma() { &[Isa::Avx2, Isa::Avx2Fma] } else { &[Isa::Portable] };
            for &isa in isas {
                let t = Instant::now();
                let total: u64 = cands
                    .chunks(lanes)
                    .flat_map(|c| match lanes {
                        4 => egi_runner::cpu_batched::run_batch_with::<4>(&drive, c, &run, isa),
                        _ => egi_runner::cpu_batched::run_batch_with::<2>(&drive, c, &run, isa),
                    })
                    .map(|m| m.steps)
                    .sum();
                let s = t.elapsed().as_secs_f64();
                println!(
                    "round {round} batched ({isa:?}): {n} × {steps} steps, 1 thread, L = {lanes}: {:.3} s, {:.0} steps/s",
                    s,
                    total as f64 / s
                );
            }
        }
    }
}
