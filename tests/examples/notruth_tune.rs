//! Experiment (issue 7): the main job's sweep with a no-truth objective on the default drive,
//! then every statistic against τ around the tuned parameters.
//! `cargo run --release -p egi-tests --example notruth_tune -- OBJECTIVE [CANDIDATES] [SEED]`
use egi_drive_io::load;
use egi_host::tune::tune;
use egi_runner::run::{run_instance, PreparedDrive, RunOptions};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let objective = args.get(1).cloned().unwrap_or_else(|| "nll".into());
    let candidates: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(16);
    let seed: u64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(3);
    let dir = std::env::temp_dir().join(format!("egi-notruth-{}", std::process::id()));
    let cfg = egi_tests::cpu_sobol_sweep(load::default_drive(None).unwrap(), &objective, candidates, seed, dir.clone());
    let o = tune(cfg).unwrap();
    println!("{}", o.report.summary());
    for (n, v) in &o.report.best.values {
        println!("  {n} = {v:.6}");
    }
    let ld = load::default_drive(None).unwrap();
    let pd = PreparedDrive::new(&ld.drive, &ld.base, &ld.init).unwrap();
    let mut p = o.best;
    println!(
        "{:>7} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "tau_ms", "rmse2d", "head_deg", "gnssNLL", "gnssNIS", "nhcNLL", "nhcNIS", "allNLL"
    );
    for k in 0..=12 {
        let tau = -4.0 + 2.0 * k as f64;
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
            "{tau:>7.2} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:>9.4}",
            m.pos_2d_m.rmse(),
            m.heading_rad.rmse().to_degrees(),
            mean(&m.gnss),
            nis(&m.gnss),
            mean(&m.nhc),
            nis(&m.nhc),
            all
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
