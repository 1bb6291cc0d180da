//! Diagnostics of the f32 variant's agreement budget (CPU only, ignored by default): how
//! sensitive is the CPU f64 reference on the issue-size sweep (256 random parameter sets ×
//! 10 min, the same drive, parameters and outage plan as `gpu_filter_agreement_full_256x10min`)
//! to the covariance's precision? Each variant runs the CPU reference with a covariance hook
//! ([`egi_kernels::filter::Filter::cov_hook`]) and is compared with the unmodified CPU run by
//! the same criteria as the GPU-vs-CPU tests (final position ≤ 1 cm, metrics ≤ 1 %, counts
//! equal):
//! * `round f32`: P rounded to f32 after every propagation and update (what an f32 covariance
//!   store does at the least; the bias/scale scaling of the f32 kernel is by powers of two, so
//!   rounding scaled or unscaled values is the same), optionally keeping some blocks exact;
//! * `perturb`: every entry × (1 + 1e-7·u), u uniform in [−1, 1) (symmetric), once at the
//!   first propagation or after every propagation and update: the filter's own sensitivity.
//!
//! `cargo test -p egi-host --release cpu_covariance_sensitivity -- --ignored --nocapture`

use std::cell::Cell;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

use egi_kernels::ekf::Cov;
use egi_kernels::filter::CovPoint;
use egi_kernels::metrics::CandidateMetrics;
use egi_kernels::state::N_STATES;
use egi_kernels::FilterParams;

use super::tests::{assert_metrics_agree, random_params, Rng};
use super::Precision;
use egi_runner::run::{PreparedDrive, RunOptions};

const MODE_ROUND: u32 = 1;
const MODE_PERTURB_EACH: u32 = 2;
const MODE_PERTURB_ONCE: u32 = 3;
/// P kept exact (a compensated hi + lo store), each change of it (propagation, update)
/// rounded to f32 after a relative perturbation eps·u (the f32 arithmetic that computes it)
const MODE_ROUND_INCREMENT: u32 = 4;

/// hook configuration (the hook is a plain fn pointer; variants run one at a time)
static MODE: AtomicU32 = AtomicU32::new(0);
/// blocks (bit b = states 3b..3b+3) whose mutual entries stay exact when rounding
static KEEP_BLOCKS: AtomicU32 = AtomicU32::new(0);
/// bit 0: after propagations, bit 1: after updates
static POINTS: AtomicU32 = AtomicU32::new(3);
static SALT: AtomicU64 = AtomicU64::new(0);
/// relative size of a perturbation, as f64 bits
static EPS_BITS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    static CALLS: Cell<u64> = const { Cell::new(0) };
    static LAST: Cell<Option<Cov>> = const { Cell::new(None) };
}

fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn hook(p: &mut Cov, at: CovPoint) {
    let bit = match at {
        CovPoint::Propagated => 1,
        CovPoint::Updated => 2,
    };
    let calls = CALLS.with(|c| {
        let n = c.get();
        c.set(n + 1);
        n
    });
    match MODE.load(Ordering::Relaxed) {
        MODE_ROUND => {
            if POINTS.load(Ordering::Relaxed) & bit == 0 {
                return;
            }
            let keep = KEEP_BLOCKS.load(Ordering::Relaxed);
            for i in 0..N_STATES {
                for j in 0..N_STATES {
                    let exact = keep & (1 << (i / 3)) != 0 && keep & (1 << (j / 3)) != 0;
                    if !exact {
                        p[(i, j)] = p[(i, j)] as f32 as f64;
                    }
                }
            }
        }
        MODE_PERTURB_EACH | MODE_PERTURB_ONCE => {
            if MODE.load(Ordering::Relaxed) == MODE_PERTURB_ONCE && calls != 0 {
                return;
            }
            let eps = f64::from_bits(EPS_BITS.load(Ordering::Relaxed));
            let salt = SALT.load(Ordering::Relaxed);
            for i in 0..N_STATES {
                for j in i..N_STATES {
                    let v = p[(i, j)];
                    let u = (mix(v.to_bits() ^ salt ^ ((i * 32 + j) as u64)) >> 11) as f64 / (1u64 << 52) as f64 - 1.0;
                    let w = v * (1.0 + eps * u);
                    p[(i, j)] = w;
                    p[(j, i)] = w;
                }
            }
        }
        MODE_ROUND_INCREMENT => {
            let eps = f64::from_bits(EPS_BITS.load(Ordering::Relaxed));
            let salt = SALT.load(Ordering::Relaxed);
            if let Some(last) = LAST.with(|c| c.get()) {
                if calls != 0 {
                    for i in 0..N_STATES {
                        for j in i..N_STATES {
                            let d = p[(i, j)] - last[(i, j)];
                            let u = (mix(d.to_bits() ^ salt ^ ((i * 32 + j) as u64)) >> 11) as f64
                                / (1u64 << 52) as f64
                                - 1.0;
                            let w = last[(i, j)] + (d * (1.0 + eps * u)) as f32 as f64;
                            p[(i, j)] = w;
                            p[(j, i)] = w;
                        }
                    }
                }
            }
            LAST.with(|c| c.set(Some(*p)));
        }
        _ => {}
    }
}

fn run_all(drive: &PreparedDrive, params: &[FilterParams], run: &RunOptions, hooked: bool) -> Vec<CandidateMetrics> {
    use rayon::prelude::*;
    params
        .par_iter()
        .map(|p| {
            CALLS.with(|c| c.set(0));
            LAST.with(|c| c.set(None));
            let h: Option<fn(&mut Cov, CovPoint)> = if hooked { Some(hook) } else { None };
            egi_runner::run::run_instance_hooked(drive, p, run, h, &mut |_| {})
        })
        .collect()
}

/// The f32 criteria of `assert_metrics_agree` without panicking: (final-position difference,
/// first violated criterion).
fn check(k: usize, a: &CandidateMetrics, b: &CandidateMetrics) -> (f64, Option<String>) {
    let gn = a.final_nav.expect("final nav");
    let cn = b.final_nav.expect("final nav");
    let d = egi_kernels::earth::ned_offset_m(cn.lat_rad, cn.lon_rad, cn.h_m, gn.lat_rad, gn.lon_rad, gn.h_m).norm();
    let r =
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| assert_metrics_agree(k, a, b, 1e-2, Precision::F32)));
    let msg = r.err().map(|e| e.downcast_ref::<String>().cloned().unwrap_or_else(|| "?".into()));
    (d, msg.map(|m| m.lines().next().unwrap_or("").to_string()))
}

#[test]
#[ignore = "diagnostics: 11 CPU runs of 256 × 10 min (3-10 min each in release on 2 cores)"]
fn cpu_covariance_sensitivity_256x10min() {
    let drive = egi_runner::synthetic::synthetic_drive(600.0, 5);
    let mut rng = Rng::new(99);
    let params: Vec<FilterParams> = (0..256).map(|_| random_params(&mut rng)).collect();
    let run = RunOptions {
        outage: Some(egi_kernels::outage::OutagePlan { period_s: 40.0, length_s: 10.0, start_after_s: 30.0 }),
        ..RunOptions::default()
    };
    let t0 = std::time::Instant::now();
    let base = run_all(&drive, &params, &run, false);
    eprintln!("baseline CPU 256 × 600 s: {:.1} s", t0.elapsed().as_secs_f64());
    let only = std::env::var("EGI_DIAG_ONLY").ok();
    // (name, mode, keep blocks, points, eps)
    let all_blocks = 0x7f;
    let variants: &[(&str, u32, u32, u32, f64)] = &[
        ("perturb once 1e-7", MODE_PERTURB_ONCE, 0, 3, 1e-7),
        ("perturb once 1e-9", MODE_PERTURB_ONCE, 0, 3, 1e-9),
        ("perturb each 6e-8", MODE_PERTURB_EACH, 0, 3, 6e-8),
        ("round f32 all", MODE_ROUND, 0, 3, 0.0),
        ("round f32 after propagation only", MODE_ROUND, 0, 1, 0.0),
        ("round f32 after updates only", MODE_ROUND, 0, 2, 0.0),
        ("round f32, att+bg blocks exact", MODE_ROUND, (1 << 2) | (1 << 3), 3, 0.0),
        ("round f32, pos+vel+att+bg exact", MODE_ROUND, 0b1111, 3, 0.0),
        ("f32 increments (eps 2e-7) on an exact P", MODE_ROUND_INCREMENT, 0, 3, 2e-7),
        ("round none (hook identity, control)", MODE_ROUND, all_blocks, 3, 0.0),
    ];
    let quiet = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let mut report = Vec::new();
    for (vi, &(name, mode, keep, points, eps)) in variants.iter().enumerate() {
        if let Some(o) = &only {
            if !o.split(',').any(|x| x.trim() == vi.to_string()) {
                continue;
            }
        }
        MODE.store(mode, Ordering::Relaxed);
        KEEP_BLOCKS.store(keep, Ordering::Relaxed);
        POINTS.store(points, Ordering::Relaxed);
        EPS_BITS.store(eps.to_bits(), Ordering::Relaxed);
        SALT.store(0x1234_5678 + vi as u64, Ordering::Relaxed);
        let t = std::time::Instant::now();
        let v = run_all(&drive, &params, &run, true);
        let mut ds = Vec::new();
        let mut over = Vec::new();
        let mut fails = Vec::new();
        for k in 0..params.len() {
            let (d, m) = check(k, &v[k], &base[k]);
            ds.push(d);
            if d > 1e-2 {
                over.push((k, d));
            }
            if let Some(m) = m {
                fails.push((k, m));
            }
        }
        let mut sorted = ds.clone();
        sorted.sort_by(f64::total_cmp);
        let line = format!(
            "[{vi}] {name}: final position vs CPU f64 median {:.1e} m, max {:.3e} m, {} of 256 > 1 cm {:?}; {} instances fail the f32 criteria ({:.0} s)",
            sorted[128],
            sorted[255],
            over.len(),
            over.iter().map(|(k, d)| format!("{k}:{d:.3}")).collect::<Vec<_>>(),
            fails.len(),
            t.elapsed().as_secs_f64()
        );
        eprintln!("{line}");
        for (k, m) in fails.iter().take(40) {
            eprintln!("    {k}: {m}");
        }
        report.push((name, over.len(), fails.len()));
        if mode == MODE_PERTURB_ONCE || mode == MODE_ROUND_INCREMENT {
            // what the compensated f32 covariance relies on: the reference is not chaotic at
            // this size (a one-time 1e-7 change of P stays far inside the budget), and f32
            // errors in P's changes alone (P itself kept exact) meet the f32 budget
            assert!(
                fails.is_empty(),
                "{name}: {} instances outside the f32 budget: {:?}",
                fails.len(),
                &fails[..fails.len().min(5)]
            );
        }
        if mode == MODE_ROUND && keep == all_blocks {
            // the control must reproduce the baseline bit for bit
            assert!(fails.is_empty() && sorted[255] == 0.0, "identity hook changed results");
        }
    }
    std::panic::set_hook(quiet);
    MODE.store(0, Ordering::Relaxed);
    assert!(!report.is_empty());
}
