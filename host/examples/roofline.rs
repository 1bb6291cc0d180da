//! The machine's roofline for docs/cpu-kernel.md: peak f64 FMA throughput of all cores (a tiny
//! loop of independent 256-bit FMA chains) and memory bandwidth (a large copy, read + write
//! bytes counted). `cargo run --release -p egi-host --example roofline -- [threads]`.

use std::time::Instant;

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn fma_loop(iters: u64, seed: f64) -> f64 {
    use std::arch::x86_64::*;
    // 12 independent chains hide the FMA latency (4-5 cycles × 2 pipes)
    let a = _mm256_set1_pd(1.000_000_001);
    let b = _mm256_set1_pd(1e-9);
    let mut acc = [_mm256_set1_pd(seed); 12];
    for _ in 0..iters {
        for x in acc.iter_mut() {
            *x = _mm256_fmadd_pd(*x, a, b);
        }
    }
    let mut s = 0.0;
    for x in acc {
        let mut v = [0.0f64; 4];
        _mm256_storeu_pd(v.as_mut_ptr(), x);
        s += v.iter().sum::<f64>();
    }
    s
}

fn main() {
    let threads: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(2);
    assert!(std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma"), "needs AVX2 + FMA");
    // peak FMA: flops = iters × 12 chains × 4 lanes × 2
    let iters = 200_000_000u64;
    for round in 0..3 {
        let t = Instant::now();
        let hs: Vec<_> =
            (0..threads).map(|k| std::thread::spawn(move || unsafe { fma_loop(iters / 4, 1.0 + k as f64) })).collect();
        let s: f64 = hs.into_iter().map(|h| h.join().unwrap()).sum();
        let secs = t.elapsed().as_secs_f64();
        let flops = (iters / 4) as f64 * 12.0 * 4.0 * 2.0 * threads as f64;
        println!(
            "round {round}: peak FMA f64, {threads} threads: {:.1} Gflop/s ({secs:.2} s, checksum {s:.3e})",
            flops / secs / 1e9
        );
    }
    // memory bandwidth: each thread copies its own 256 MiB buffer 5 times
    let len = 32 << 20; // f64s = 256 MiB
    for round in 0..3 {
        let t = Instant::now();
        let hs: Vec<_> = (0..threads)
            .map(|_| {
                std::thread::spawn(move || {
                    let src = vec![1.0f64; len];
                    let mut dst = vec![0.0f64; len];
                    let t = Instant::now();
                    for _ in 0..5 {
                        dst.copy_from_slice(&src);
                        std::hint::black_box(&mut dst);
                    }
                    t.elapsed().as_secs_f64()
                })
            })
            .collect();
        let worst = hs.into_iter().map(|h| h.join().unwrap()).fold(0.0f64, f64::max);
        let bytes = 5.0 * 2.0 * (len * 8) as f64 * threads as f64;
        println!(
            "round {round}: copy bandwidth, {threads} threads: {:.1} GB/s (read + write; {worst:.2} s for the copies, {:.2} s with allocation)",
            bytes / worst / 1e9,
            t.elapsed().as_secs_f64()
        );
    }
}
