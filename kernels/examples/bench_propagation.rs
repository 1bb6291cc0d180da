//! The batched covariance propagation alone, one batch of `preferred_lanes()` lanes, best of
//! five rounds: `cargo run --release -p egi-kernels --example bench_propagation -- [ITERS]`.
fn main() {
    let iters: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(20_000);
    let lanes = egi_kernels::batch::preferred_lanes();
    for _ in 0..3 {
        let (plain, fma) = match lanes {
            4 => (
                egi_kernels::batch::time_propagation::<4>(false, iters, 5),
                egi_kernels::batch::time_propagation::<4>(true, iters, 5),
            ),
            _ => (
                egi_kernels::batch::time_propagation::<2>(false, iters, 5),
                egi_kernels::batch::time_propagation::<2>(true, iters, 5),
            ),
        };
        let per = |s: f64| s / iters as f64 * 1e9 / lanes as f64;
        println!(
            "L = {lanes}, per instance-step: {:.0} ns ({:.1} Gflop/s at 7060 flop), with FMA {:.0} ns ({:.1} Gflop/s)",
            per(plain),
            7060.0 / per(plain),
            per(fma),
            7060.0 / per(fma)
        );
    }
}
