//! Where the urban error comes from: the data-sheet filter on a simulated drive, then with the
//! GNSS replaced by what an oracle would hand it, with and without the IMU delay known.
//!
//! Variants (the same drive and filter each time; only the fixes or τ change):
//! - `as recorded`: every fix, the filter's own judgment;
//! - `right fixed`: only RTK fixed fixes whose true horizontal error is below 0.2 m (a perfect
//!   judgment that also drops every float and single-point fix);
//! - `perfect fixed`: those fixes moved onto the truth (no multipath left);
//! - `perfect fixed + float`: the perfect fixed fixes and the float and single-point fixes as
//!   recorded (a perfect RTK judgment, the rest to the filter);
//!
//! each with τ = 0 (the data sheet: the IMU delay unknown) and τ = the simulated delay.
//!
//! `cargo run --release -p egi-tests --example urban_oracle -- [scenario] [seeds]`
//! (defaults: `urban`, `1,2,3,5,11,7,13,17,19,23`). Prints 2D RMSE and max per seed and variant.

mod common;

use egi_drive_io::load::scenario_drive;
use egi_kernels::{earth, GnssFix, NavState, SolutionType};
use egi_runner::run::{run_instance, PreparedDrive, RunOptions};
use nalgebra::Vector3;

fn truth_at(truth: &[NavState], t_s: f64) -> NavState {
    truth[truth.partition_point(|n| n.t_s < t_s).min(truth.len() - 1)]
}

/// The true antenna error of a fix (NED, m).
fn fix_error_ned_m(truth: &[NavState], lever_body_m: &Vector3<f64>, g: &GnssFix) -> Vector3<f64> {
    let t = truth_at(truth, g.t_s);
    let antenna = egi_kernels::rot::dcm_from_euler(&t.rpy_rad) * lever_body_m;
    earth::ned_offset_m(t.lat_rad, t.lon_rad, t.h_m, g.lat_rad, g.lon_rad, g.h_m) - antenna
}

#[derive(Clone, Copy, PartialEq)]
enum Fixes {
    AsRecorded,
    RightFixed,
    PerfectFixed,
    PerfectFixedAndFloat,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (scenario, seeds) = common::scenario_and_seeds()?;
    let variants = [
        (Fixes::AsRecorded, "as recorded"),
        (Fixes::RightFixed, "right fixed"),
        (Fixes::PerfectFixed, "perfect fixed"),
        (Fixes::PerfectFixedAndFloat, "perfect fixed + float"),
    ];
    println!("{scenario}: 2D RMSE / max (m) per seed, data-sheet config");
    println!(
        "{:<24} {:>6} {}",
        "fixes",
        "τ ms",
        seeds.iter().map(|s| format!("{:>13}", format!("seed {s}"))).collect::<String>()
    );
    // each seed simulated once; every variant starts from a copy
    let drives = seeds.iter().map(|&seed| scenario_drive(&scenario, Some(seed))).collect::<Result<Vec<_>, _>>()?;
    for (fixes, name) in variants {
        for tau_known in [false, true] {
            let mut row = String::new();
            let mut tau_ms = 0.0;
            for recorded in &drives {
                let mut ld = recorded.clone();
                let truth = &recorded.drive.truth;
                let lever = Vector3::from(ld.base.lever_arm_body_m);
                if tau_known {
                    ld.base.imu_time_offset_s = ld.drive.meta.true_imu_delay_s.unwrap_or(0.0);
                    tau_ms = ld.base.imu_time_offset_s * 1e3;
                }
                if fixes != Fixes::AsRecorded {
                    ld.drive.gnss.retain(|g| {
                        let e = fix_error_ned_m(truth, &lever, g);
                        let right_fixed = g.solution == SolutionType::RtkFixed && e.x.hypot(e.y) < 0.2;
                        right_fixed || (fixes == Fixes::PerfectFixedAndFloat && g.solution != SolutionType::RtkFixed)
                    });
                }
                if matches!(fixes, Fixes::PerfectFixed | Fixes::PerfectFixedAndFloat) {
                    for g in ld.drive.gnss.iter_mut().filter(|g| g.solution == SolutionType::RtkFixed) {
                        let t = truth_at(truth, g.t_s);
                        let antenna = egi_kernels::rot::dcm_from_euler(&t.rpy_rad) * lever;
                        (g.lat_rad, g.lon_rad, g.h_m) = earth::geodetic_plus_ned(t.lat_rad, t.lon_rad, t.h_m, &antenna);
                    }
                }
                let p = PreparedDrive::new(&ld.drive, &ld.base, &ld.init)?;
                let m = run_instance(&p, &ld.base, &RunOptions::default(), &mut |_| {});
                let e = m.pos_2d_m;
                let rmse = (e.sum_sq / e.count.max(1) as f64).sqrt();
                row.push_str(&format!("{:>13}", format!("{rmse:.3}/{:.2}", e.max_abs)));
            }
            println!("{name:<24} {tau_ms:>6.1} {row}");
        }
    }
    Ok(())
}
