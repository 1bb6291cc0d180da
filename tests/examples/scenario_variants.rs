//! The data-sheet filter on a simulated scenario over several seeds, once per variant of its
//! configuration: how a setting moves the distribution of 2D RMSE and max, seed by seed.
//!
//! `VARIANTS="base;gnss_multipath_std_scale=2,gnss_multipath_tau_s=20" \
//!   cargo run --release -p egi-tests --example scenario_variants -- [scenario] [seeds]`
//!
//! A variant is `base` or a comma list of `name=value`, each name a tuner parameter
//! (`egi_tuner::space::ParamId`, user units, as in best.toml's leaderboard columns) or
//! `gnss_robust_way_back_bounded` (`true`/`false`). Defaults:
//! `urban`, seeds `1,2,3,5,11,7,13,17,19,23`. `IMU=preset` swaps the simulated IMU (the filter
//! takes that IMU's data sheet). Prints, per variant, the mean and worst RMSE, how many seeds
//! stay at or below a max of 1.25 m, and each seed's RMSE/max (m).

mod common;

use std::error::Error;

use egi_drive_io::load::{scenario_drive_spec, LoadedDrive};
use egi_runner::run::{run_instance, PreparedDrive, RunOptions};
use egi_tuner::space::ParamId;

fn variant_params(ld: &LoadedDrive, v: &str) -> Result<egi_kernels::params::FilterParams, Box<dyn Error>> {
    let mut p = ld.base;
    if v == "base" {
        return Ok(p);
    }
    for kv in v.split(',') {
        let (k, x) = kv.split_once('=').ok_or_else(|| format!("`{kv}`: want name=value"))?;
        if k.trim() == "gnss_robust_way_back_bounded" {
            p.updates.gnss_robust_way_back_bounded = x.trim().parse()?;
            continue;
        }
        let id = ParamId::from_name(k.trim()).ok_or_else(|| format!("`{k}` is no tuner parameter"))?;
        id.set(&mut p, x.trim().parse()?);
    }
    Ok(p)
}

/// One line of the error timeline: time, 2D error (N, E), the filter's horizontal σ, its
/// speed, the last fix's judgment and the fixes' error estimate.
fn trace_line(f: &egi_kernels::filter::Filter, truth: &[egi_kernels::NavState], min_m: f64, last_t_s: &mut f64) {
    let c = f.core();
    let t_s = c.time_s();
    if t_s - *last_t_s < 1.0 {
        return;
    }
    *last_t_s = t_s;
    let n = c.nav_state();
    let tr = truth[truth.partition_point(|x| x.t_s < t_s).min(truth.len() - 1)];
    let e = egi_kernels::earth::ned_offset_m(tr.lat_rad, tr.lon_rad, tr.h_m, n.lat_rad, n.lon_rad, n.h_m);
    if e.x.hypot(e.y) > min_m {
        let sd = f.std_dev();
        let m = c.multipath_m();
        println!(
            "t {t_s:.0} err {:.2} ({:.2}, {:.2}) σ {:.3} v {:.1} m̂ ({:.2}, {:.2}) last {:?}",
            e.x.hypot(e.y),
            e.x,
            e.y,
            sd[0].hypot(sd[1]),
            n.vel_ned_m_s[0].hypot(n.vel_ned_m_s[1]),
            m.x,
            m.y,
            c.last_gnss.map(|j| (j.t_s.round(), (j.nis * 10.0).round() / 10.0, j.verdict))
        );
    }
}

fn main() -> Result<(), Box<dyn Error>> {
    let (scenario, seeds) = common::scenario_and_seeds()?;
    let variants: Vec<String> =
        std::env::var("VARIANTS").unwrap_or("base".into()).split(';').map(String::from).collect();
    let drives = seeds
        .iter()
        .map(|&seed| {
            let mut spec = egi_datasets::sim::SimSpec::preset(&scenario);
            spec.seed = Some(seed);
            if let Ok(imu) = std::env::var("IMU") {
                spec.imu_preset = Some(imu);
            }
            scenario_drive_spec(&spec)
        })
        .collect::<Result<Vec<_>, _>>()?;
    // TRACE=m: a line a second wherever the 2D error is above m metres
    let trace_m: f64 = std::env::var("TRACE").ok().and_then(|v| v.parse().ok()).unwrap_or(0.0);
    println!("{scenario}, seeds {seeds:?}");
    for v in &variants {
        let runs: Vec<Result<(f64, f64), String>> = std::thread::scope(|s| {
            let handles: Vec<_> = drives
                .iter()
                .map(|ld| {
                    s.spawn(move || -> Result<(f64, f64), String> {
                        let p = variant_params(ld, v).map_err(|e| e.to_string())?;
                        let prep = PreparedDrive::new(&ld.drive, &p, &ld.init).map_err(|e| e.to_string())?;
                        let mut last_t_s = f64::NEG_INFINITY;
                        let mut sink = |f: &egi_kernels::filter::Filter| {
                            if trace_m > 0.0 {
                                trace_line(f, &ld.drive.truth, trace_m, &mut last_t_s);
                            }
                        };
                        let m = run_instance(&prep, &p, &RunOptions::default(), &mut sink);
                        let e = m.pos_2d_m;
                        Ok(((e.sum_sq / e.count.max(1) as f64).sqrt(), e.max_abs))
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().expect("a seed's run panicked")).collect()
        });
        let runs = runs.into_iter().collect::<Result<Vec<_>, _>>()?;
        let n = runs.len() as f64;
        let mean = runs.iter().map(|r| r.0).sum::<f64>() / n;
        let worst = runs.iter().map(|r| r.0).fold(0.0, f64::max);
        let held = runs.iter().filter(|r| r.1 <= 1.25).count();
        let row: String = runs.iter().map(|(r, m)| format!(" {r:.3}/{m:.2}")).collect();
        println!("{v}\n  mean {mean:.3} worst {worst:.3} max≤1.25 on {held}/{}:{row}", runs.len());
    }
    Ok(())
}
