//! Experiment (issue 7): every no-truth statistic against the IMU time offset τ on the default
//! drive, the other parameters held at the spec sheet's or the oracle's values.
//! `cargo run --release -p egi-tests --example tau_scan -- [spec|oracle] [seed]`
use egi_drive_io::load;
use egi_runner::run::{run_instance, PreparedDrive, RunOptions};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map(String::as_str).unwrap_or("spec");
    let seed = args.get(2).and_then(|s| s.parse().ok());
    let ld = load::default_drive(seed).unwrap();
    let pd = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).unwrap();
    let mut p = ld.base;
    if which == "oracle" {
        p.imu_noise = ld.drive.meta.true_imu_noise.unwrap();
    }
    let true_ms = ld.drive.meta.true_imu_delay_s.unwrap() * 1e3;
    println!("true tau {true_ms:.3} ms, params {which}");
    println!(
        "{:>7} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "tau_ms", "rmse2d", "head_deg", "gnssNLL", "gnssNIS", "nhcNLL", "nhcNIS", "zuptNLL", "zihrNLL", "allNLL"
    );
    let mut tau = -4.0;
    while tau <= 20.0 + 1e-9 {
        p.imu_time_offset_s = tau * 1e-3;
        let m = run_instance(&pd, &p, &RunOptions::default(), &mut |_| {});
        let mean =
            |s: &egi_kernels::metrics::InnovationStats| if s.count > 0 { s.nll_sum / s.count as f64 } else { f64::NAN };
        let nis = |s: &egi_kernels::metrics::InnovationStats| {
            if s.count > 0 {
                s.nis_sum / s.count as f64 / s.dim.max(1) as f64
            } else {
                f64::NAN
            }
        };
        let all_n = m.gnss.count + m.nhc.count + m.zupt.count + m.zihr.count;
        let all = (m.gnss.nll_sum + m.nhc.nll_sum + m.zupt.nll_sum + m.zihr.nll_sum) / all_n.max(1) as f64;
        println!(
            "{tau:>7.2} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:>9.4}",
            m.pos_2d_m.rmse(),
            m.heading_rad.rmse().to_degrees(),
            mean(&m.gnss),
            nis(&m.gnss),
            mean(&m.nhc),
            nis(&m.nhc),
            mean(&m.zupt),
            mean(&m.zihr),
            all
        );
        tau += 1.0;
    }
}
