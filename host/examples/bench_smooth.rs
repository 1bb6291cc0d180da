//! Peak memory and CPU time of the smoother (`egi_runner::smooth`) against the forward filter
//! alone (`run::run_with_trajectory`), on the simulated 57-minute 200 Hz `kf-gins-track` drive.
//!
//! `cargo run --release -p egi-host --example bench_smooth -- [every_n] [segment_s]`
//! (defaults: 20 = 10 Hz trajectories, 5 s segments as in `SmoothOptions::default()`). Each
//! pass runs in its own child process (this program re-executed with `forward` or `smooth`), so
//! that each has its own peak RSS: the child simulates the drive, prepares it (alignment), drops
//! the simulator's copy, resets the peak (`/proc/self/clear_refs`), runs, and reports VmHWM (the
//! peak over the run, the prepared drive included) and its CPU time (`/proc/self/stat`, user +
//! system).

use std::process::Command;
use std::time::Instant;

use egi_runner::run::{run_with_trajectory, PreparedDrive, RunOptions};
use egi_runner::smooth::{smooth, SmoothOptions};

fn status_kb(key: &str) -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find(|l| l.starts_with(key))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(0)
}

/// User + system CPU seconds of this process.
fn cpu_s() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // fields after the ")" of the command name: state is field 3, utime 14, stime 15
    let rest = s.rsplit_once(')').map(|x| x.1).unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let tick = 100.0; // USER_HZ on Linux
    let u: f64 = f.get(11).and_then(|x| x.parse().ok()).unwrap_or(0.0);
    let k: f64 = f.get(12).and_then(|x| x.parse().ok()).unwrap_or(0.0);
    (u + k) / tick
}

fn child(mode: &str, every_n: usize, segment_s: f64) {
    let ld = egi_drive_io::load::scenario_drive("kf-gins-track", Some(1)).expect("simulate kf-gins-track");
    let sim_peak = status_kb("VmHWM:");
    let prepared = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).expect("prepare");
    let params = ld.base;
    drop(ld);
    let _ = std::fs::write("/proc/self/clear_refs", "5"); // reset VmHWM to the current RSS
    let rss0 = status_kb("VmRSS:");
    let (c0, t0) = (cpu_s(), Instant::now());
    let (points, what) = match mode {
        "forward" => {
            let (m, navs) = run_with_trajectory(&prepared, &params, &RunOptions::default(), every_n);
            assert!(m.diverged.is_none(), "{:?}", m.diverged);
            (navs.len(), format!("{} steps", m.steps))
        }
        _ => {
            let s = smooth(&prepared, &params, &SmoothOptions { every_n, segment_s, ..SmoothOptions::default() })
                .expect("smooth");
            (
                s.smoothed.len(),
                format!(
                    "{} steps, {} segments, ≤ {} trace events held, {} events",
                    s.stats.imu_steps, s.stats.segments, s.stats.max_segment_events, s.stats.events
                ),
            )
        }
    };
    let (cpu, wall) = (cpu_s() - c0, t0.elapsed().as_secs_f64());
    let peak = status_kb("VmHWM:");
    println!(
        "RESULT {mode} cpu_s {cpu:.2} wall_s {wall:.2} peak_rss_mb {:.1} rss_before_mb {:.1} sim_peak_mb {:.1} points {points} ({what})",
        peak as f64 / 1024.0,
        rss0 as f64 / 1024.0,
        sim_peak as f64 / 1024.0
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Some(mode) = args.first().filter(|m| *m == "forward" || *m == "smooth") {
        let every_n = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(20);
        let segment_s = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(5.0);
        child(mode, every_n, segment_s);
        return;
    }
    let every_n: usize = args.first().and_then(|a| a.parse().ok()).unwrap_or(20);
    let segment_s: f64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(5.0);
    let exe = std::env::current_exe().expect("own path");
    let mut res = Vec::new();
    for mode in ["forward", "smooth"] {
        let out = Command::new(&exe)
            .args([mode, &every_n.to_string(), &segment_s.to_string()])
            .output()
            .expect("run the child");
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        print!("{text}");
        eprint!("{}", String::from_utf8_lossy(&out.stderr));
        let line = text.lines().find(|l| l.starts_with("RESULT")).unwrap_or("").to_string();
        let num = |key: &str| -> f64 {
            let f: Vec<&str> = line.split_whitespace().collect();
            f.iter().position(|x| *x == key).and_then(|i| f.get(i + 1)).and_then(|v| v.parse().ok()).unwrap_or(f64::NAN)
        };
        res.push((num("cpu_s"), num("peak_rss_mb")));
    }
    let (f, s) = (res[0], res[1]);
    println!(
        "kf-gins-track, every_n {every_n}, segments {segment_s} s: smoother / forward CPU {:.2}×, peak RSS {:.0} MB vs {:.0} MB (targets ≤ 3×, ≤ 300 MB)",
        s.0 / f.0,
        s.1,
        f.1
    );
}
