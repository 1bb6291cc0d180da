//! Benchmark of the KF-GINS text readers and writers (not a test).
//!
//! `cargo run --release -p egi-datasets --example bench_kfgins_read [-- --keep]`
//!
//! Writes a synthetic 1-hour 200 Hz IMU file (720,000 lines) to a temporary folder in two
//! number styles (our shortest-exact writer, and KF-GINS-like fixed 15-decimal columns), then
//! times: std's `str::parse::<f64>` alone over every field (the floor of any reader built on
//! it), `read_imu` on all rayon threads and on one, `write_imu`, and the three KF-GINS output
//! writers for 684,000 epochs. Prints the best and median of several runs.

use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

use egi_datasets::kfgins::{read_imu, write_imu, KfGinsOutputs, ReadMode};
use egi_kernels::ImuSample;

const RUNS: usize = 5;

/// Wall and CPU (user + system, all threads of the process) time of several runs.
struct Times {
    wall: Vec<Duration>,
    cpu_s: Vec<f64>,
}

fn stats(t: Times) -> String {
    let mut d = t.wall;
    d.sort();
    let mut c = t.cpu_s;
    c.sort_by(f64::total_cmp);
    let cpu =
        if c.iter().all(|x| x.is_nan()) { String::from("cpu n/a") } else { format!("cpu best {:7.1} ms", c[0] * 1e3) };
    format!(
        "wall best {:7.1} ms, median {:7.1} ms; {cpu}",
        d[0].as_secs_f64() * 1e3,
        d[d.len() / 2].as_secs_f64() * 1e3
    )
}

/// CPU time of this process so far, s (Linux: /proc/self/stat, 10 ms ticks); NaN elsewhere.
fn cpu_s() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else { return f64::NAN };
    // Fields after the parenthesised command name; utime and stime are fields 14 and 15.
    let Some(rest) = stat.rsplit_once(')').map(|(_, r)| r) else { return f64::NAN };
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok()).unwrap_or(f64::NAN);
    (ticks(11) + ticks(12)) / 100.0
}

fn time<T>(runs: usize, mut f: impl FnMut() -> T) -> (Times, T) {
    let mut out = None;
    let mut t = Times { wall: Vec::new(), cpu_s: Vec::new() };
    for _ in 0..runs {
        let c0 = cpu_s();
        let t0 = Instant::now();
        out = Some(f());
        t.wall.push(t0.elapsed());
        t.cpu_s.push(cpu_s() - c0);
    }
    (t, out.expect("runs > 0"))
}

struct Rng(u64);
impl Rng {
    fn sym(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let u = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (u >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

fn synthetic_hour() -> Vec<ImuSample> {
    let mut r = Rng(42);
    (0..720_000)
        .map(|i| ImuSample {
            t_s: 456300.0 + (i + 1) as f64 * 0.005,
            dtheta_rad: [r.sym() * 2e-5, r.sym() * 2e-5, r.sym() * 1e-3],
            dvel_m_s: [r.sym() * 5e-3, r.sym() * 2e-3, -0.049 + r.sym() * 1e-3],
        })
        .collect()
}

fn parse_only(bytes: &[u8]) -> (usize, f64) {
    let text = std::str::from_utf8(bytes).expect("ascii");
    let mut n = 0;
    let mut sum = 0.0;
    for line in text.lines() {
        for f in line.split_ascii_whitespace() {
            sum += f.parse::<f64>().expect("number");
            n += 1;
        }
    }
    (n, sum)
}

fn bench_file(label: &str, path: &Path, samples: &[ImuSample]) {
    let bytes = std::fs::read(path).expect("read");
    println!("\n[{label}] {} : {} lines, {:.1} MB", path.display(), samples.len(), bytes.len() as f64 / 1e6);
    let (d, (n, _)) = time(RUNS, || parse_only(&bytes));
    println!("  std str::parse::<f64> only, 1 thread ({n} fields, file in memory): {}", stats(d));
    let (d, r) = time(RUNS, || read_imu(path, ReadMode::Strict).expect("read_imu"));
    assert_eq!(r.records.len(), samples.len());
    println!("  read_imu strict, {} rayon threads (incl. file read): {}", rayon::current_num_threads(), stats(d));
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
    let (d, _) = time(RUNS, || pool.install(|| read_imu(path, ReadMode::Strict).expect("read_imu")));
    println!("  read_imu strict, 1 thread: {}", stats(d));
    let (d, _) = time(RUNS, || read_imu(path, ReadMode::Lenient).expect("read_imu"));
    println!("  read_imu lenient, {} threads: {}", rayon::current_num_threads(), stats(d));
}

fn main() {
    let keep = std::env::args().any(|a| a == "--keep");
    let dir = std::env::temp_dir().join(format!("egi-bench-kfgins-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let samples = synthetic_hour();

    // 1. Our writer (shortest exact numbers).
    let exact = dir.join("imu_exact.txt");
    let (d, ()) = time(3, || write_imu(&exact, &samples).expect("write_imu"));
    println!("write_imu, 720000 samples: {}", stats(d));
    let back = read_imu(&exact, ReadMode::Strict).expect("read");
    assert!(back.records == samples, "round trip not exact");
    bench_file("shortest exact", &exact, &samples);

    // 2. KF-GINS-like fixed columns (15 decimals, padded).
    let fixed = dir.join("imu_fixed.txt");
    {
        let mut w = std::io::BufWriter::new(std::fs::File::create(&fixed).expect("create"));
        for s in &samples {
            writeln!(
                w,
                "{:.9} {:20.15} {:20.15} {:20.15} {:20.15} {:20.15} {:20.15}",
                s.t_s, s.dtheta_rad[0], s.dtheta_rad[1], s.dtheta_rad[2], s.dvel_m_s[0], s.dvel_m_s[1], s.dvel_m_s[2]
            )
            .expect("write");
        }
    }
    bench_file("fixed 15 decimals", &fixed, &samples);

    // 3. The three output files, 684,000 epochs (57 min at 200 Hz).
    let out_dir = dir.join("out");
    let mut caller = Vec::new();
    let (d, counts) = time(3, || {
        let t0 = Instant::now();
        let mut out = KfGinsOutputs::create(&out_dir).expect("create outputs");
        let std21 = [1e-3; egi_kernels::state::N_STATES];
        for (i, s) in samples.iter().take(684_000).enumerate() {
            let k = i as f64 * 1e-7;
            out.nav
                .write_epoch(s.t_s, [0.5313 + k, 1.9979 - k, 20.9 + k], [1.0 + k, -2.0, 0.01], [0.01, -0.03, 3.2 - k])
                .expect("nav");
            out.imu_err.write_epoch(s.t_s, [1e-7 + k * 1e-9; 3], [1e-4; 3], [3e-4; 3], [-2e-4; 3]).expect("err");
            out.std.write_epoch_state_std(s.t_s, &std21).expect("std");
        }
        caller.push(t0.elapsed());
        out.finish().expect("finish")
    });
    caller.sort();
    let size: u64 = ["KF_GINS_Navresult.nav", "KF_GINS_IMU_ERR.txt", "KF_GINS_STD.txt"]
        .iter()
        .map(|f| std::fs::metadata(out_dir.join(f)).map(|m| m.len()).unwrap_or(0))
        .sum();
    println!(
        "\noutput writers, {} epochs x 3 files ({:.1} MB), until finish() returns: {}",
        counts[0],
        size as f64 / 1e6,
        stats(d)
    );
    println!(
        "  of which the caller's write_epoch loop (formatting runs on 3 background threads): best {:.1} ms",
        caller[0].as_secs_f64() * 1e3
    );

    if keep {
        println!("kept {}", dir.display());
    } else {
        let _ = std::fs::remove_dir_all(&dir);
    }
}
