//! Benchmark of the recorded-IMU CSV reader (not a test).
//!
//! `cargo run --release -p egi-datasets --example bench_csv_imu_read [-- --keep]`
//!
//! Writes a synthetic 1-hour 200 Hz IMU CSV (720,000 rows `ax,ay,az,gx,gy,gz,t`, in g, deg/s
//! and clock ms, with a header line and 3-6 decimals like real loggers) to a temporary folder,
//! then times `read_csv_imu` over the file (read from disk included) several times and prints
//! the best and median wall time and rows per second. The budget is 1 s for the file.

use std::io::Write;
use std::time::{Duration, Instant};

use egi_datasets::recorded::csv_imu::{read_csv_imu, CsvImuSpec};

const ROWS: usize = 720_000;
const RUNS: usize = 5;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let keep = std::env::args().any(|a| a == "--keep");
    let dir = std::env::temp_dir().join(format!("egi-bench-csv-imu-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let path = dir.join("imu_1h_200hz.csv");
    {
        let mut w = std::io::BufWriter::new(std::fs::File::create(&path)?);
        writeln!(w, "ax,ay,az,gx,gy,gz,t")?;
        for i in 0..ROWS {
            let s = (i as f64 * 0.01).sin();
            let c = (i as f64 * 0.013).cos();
            writeln!(
                w,
                "{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{}",
                0.01 * s,
                -0.02 * c,
                1.0 + 0.05 * s * c,
                12.5 * s,
                -3.25 * c,
                0.75 * s,
                1_000_000 + 5 * i
            )?;
        }
        w.flush()?;
    }
    let size = std::fs::metadata(&path)?.len();
    let spec = CsvImuSpec::rtklibexplorer();
    let mut times: Vec<Duration> = Vec::with_capacity(RUNS);
    let mut rows = 0usize;
    for _ in 0..RUNS {
        let t0 = Instant::now();
        let (imu, report) = read_csv_imu(&path, &spec)?;
        times.push(t0.elapsed());
        rows = imu.rows.len();
        assert_eq!(report.skipped.len(), 1, "only the header is skipped");
    }
    times.sort();
    let best = times[0].as_secs_f64();
    let median = times[RUNS / 2].as_secs_f64();
    println!(
        "read_csv_imu: {rows} rows, {:.1} MB: best {:.1} ms, median {:.1} ms; {:.2} M rows/s (best), {:.0} MB/s",
        size as f64 / 1e6,
        best * 1e3,
        median * 1e3,
        rows as f64 / best / 1e6,
        size as f64 / best / 1e6
    );
    println!("budget 1 s for 720,000 rows: {}", if median <= 1.0 { "met" } else { "NOT met" });
    if keep {
        println!("kept {}", path.display());
    } else {
        std::fs::remove_dir_all(&dir)?;
    }
    Ok(())
}
