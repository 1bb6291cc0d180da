//! `egi smooth`: forward filter and RTS smoother over a recorded drive (post-processing); the
//! smoothed trajectory in the KF-GINS .nav layout, its σ in the KF-GINS STD layout, and the
//! accuracy of both passes against truth when the drive has it.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use egi_datasets::kfgins;
use egi_runner::eval;
use egi_runner::run::PreparedDrive;
use egi_runner::smooth::{smooth, SmoothOptions};

#[derive(Args, Debug)]
pub struct SmoothArgs {
    /// The drive: a drive manifest (.toml), MCAP drive, ROS bag (.bag, ROS 2 .mcap), KF-GINS
    /// YAML or NovAtel log; `default` = the built-in simulated drive.
    pub drive: PathBuf,
    /// A tuned filter config (best.toml) instead of the drive's base configuration.
    #[arg(long, value_name = "BEST.toml")]
    pub config: Option<PathBuf>,
    /// Truth for the drive (KF-GINS .nav), else the drive's truth channel.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// The IMU rate of a NovAtel log whose IMU messages do not state it (CORRIMUDATA), Hz.
    #[arg(long, value_name = "HZ")]
    pub imu_rate_hz: Option<f64>,
    /// Write the smoothed trajectory (.nav, KF-GINS layout: GPS week and seconds of week of the
    /// drive's clock, week 0 when the drive's week is unknown).
    #[arg(long, value_name = "S.nav")]
    pub nav_out: Option<PathBuf>,
    /// Write the smoothed σ of the paper's 21 error states (KF-GINS STD layout, seconds of week first).
    #[arg(long, value_name = "S_STD.txt")]
    pub std_out: Option<PathBuf>,
    /// Keep every n-th IMU epoch (1 = every epoch; 20 = 10 Hz at 200 Hz).
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub every_n: usize,
    /// Seconds between checkpoints of the forward filter (the backward pass holds one segment).
    #[arg(long, default_value_t = 5.0, value_name = "S")]
    pub segment_s: f64,
    /// Write a rerun recording: the forward and the smoothed track, their errors against truth
    /// with their ±3σ, the GNSS fixes and outages (open it with `egi view OUT.rrd`).
    #[arg(long, value_name = "OUT.rrd")]
    pub rerun: Option<PathBuf>,
}

pub fn smooth_cmd(a: SmoothArgs) -> Result<()> {
    let params = match &a.config {
        Some(p) => Some(
            egi_config::FilterConfigFile::from_path(p)
                .with_context(|| format!("reading {}", p.display()))?
                .to_params()?,
        ),
        None => None,
    };
    let ld = if a.drive.as_os_str() == "default" {
        egi_drive_io::load::default_drive(None)?
    } else {
        let opts = egi_drive_io::load::LoadOptions { truth: a.truth.as_deref(), imu_rate_hz: a.imu_rate_hz };
        egi_drive_io::load::load_drive_with(&a.drive, &opts)
            .with_context(|| format!("loading {}", a.drive.display()))?
    };
    for n in &ld.notes {
        eprintln!("note: {n}");
    }
    let p = params.unwrap_or(ld.base);
    println!("updates on: {}", egi_drive_io::load::updates_on(&p));
    // aligned with the drive's base config, as `egi run` and `egi tune` align: a config tuned with
    // `egi tune --smoothed` smooths here as it was scored
    let prepared = PreparedDrive::new(&ld.drive, &ld.base, &ld.init)?;
    println!("initialisation: {}", prepared.init_note);
    let t = std::time::Instant::now();
    let opts = SmoothOptions { every_n: a.every_n.max(1), segment_s: a.segment_s, ..SmoothOptions::default() };
    let s = smooth(&prepared, &p, &opts).with_context(|| format!("smoothing {}", ld.name))?;
    println!(
        "{} IMU steps, {} GNSS updates; forward + backward in {:.2} s ({} segments, at most {} trace events held)",
        s.stats.imu_steps,
        s.stats.gnss_updates,
        t.elapsed().as_secs_f64(),
        s.stats.segments,
        s.stats.max_segment_events
    );
    let mut tables = String::new();
    if !prepared.truth.is_empty() {
        let rf = eval::evaluate(&s.forward_navs(), &prepared.truth)?;
        let rs = eval::evaluate(&s.smoothed_navs(), &prepared.truth)?;
        println!("\nForward filter against truth:\n{}", rf.to_table());
        println!("Smoothed against truth:\n{}", rs.to_table());
        tables = format!(
            "## forward filter against truth\n\n```\n{}```\n\n## smoothed against truth\n\n```\n{}```\n",
            rf.to_table(),
            rs.to_table()
        );
        println!(
            "RMSE forward → smoothed: 2D position {:.3} → {:.3} m, 3D velocity {:.4} → {:.4} m/s, heading {:.4} → {:.4}°",
            rf.position_2d_m.rmse,
            rs.position_2d_m.rmse,
            rf.velocity_3d_m_s.rmse,
            rs.velocity_3d_m_s.rmse,
            rf.heading_deg.rmse,
            rs.heading_deg.rmse
        );
    }
    if let Some(out) = &a.nav_out {
        kfgins::write_nav_in(out, &s.smoothed_navs(), crate::commands::nav_out_time_base(&ld.drive, out))?;
        println!("wrote {} ({} epochs)", out.display(), s.smoothed.len());
    }
    if let Some(out) = &a.std_out {
        // the seconds of week in the drive's clock (the σ layout has no week column)
        let mut w = kfgins::StdWriter::create_in(out, ld.drive.time_base())?;
        for pt in &s.smoothed {
            w.write_epoch_state_std(pt.nav.t_s, &pt.std)?;
        }
        let n = w.finish()?;
        println!("wrote {} ({n} epochs)", out.display());
    }
    if let Some(rrd) = &a.rerun {
        // about egi_viz::REPLAY_RATE_HZ samples per second
        let stride = (crate::commands::replay_every_n(ld.drive.meta.imu_rate_hz) / opts.every_n).max(1);
        let passes = s.replays(&prepared, &p, stride);
        let outages: Vec<[f64; 2]> = if ld.drive.meta.gnss_outages_s.is_empty() {
            prepared.gnss.windows(2).filter(|w| w[1].t_s - w[0].t_s > 1.5).map(|w| [w[0].t_s, w[1].t_s]).collect()
        } else {
            ld.drive.meta.gnss_outages_s.clone()
        };
        let md = format!(
            "# egi smooth\n\ndrive: {}\n\nconfig: {}\n\n{} IMU steps, {} GNSS updates, {} GNSS outages; forward (orange) and smoothed (blue) passes\n\n{tables}",
            ld.name,
            a.config.as_ref().map_or("drive's base config".to_string(), |c| c.display().to_string()),
            s.stats.imu_steps,
            s.stats.gnss_updates,
            outages.len()
        );
        let summary = egi_viz::record::record_smooth(rrd, &ld.drive, &passes, &outages, &md)?;
        crate::commands::print_recording(&summary);
    }
    Ok(())
}
