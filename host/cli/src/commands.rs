//! Argument structs and their translation into library calls. No filter logic lives here.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;

use egi_datasets::kfgins::{self, ReadMode};
use egi_host::export;
use egi_runner::{eval, kfgins_run};

#[derive(Args, Debug)]
pub struct RunArgs {
    /// A drive to run the streaming filter over: a drive manifest (.toml), MCAP drive, ROS bag
    /// (.bag, ROS 2 .mcap), KF-GINS YAML or NovAtel log; `default` = the built-in simulated drive.
    pub drive: Option<PathBuf>,
    /// The IMU rate of a NovAtel log whose IMU messages do not state it (CORRIMUDATA), Hz.
    #[arg(long, value_name = "HZ")]
    pub imu_rate_hz: Option<f64>,
    /// Score the config on artificial GNSS outages: LENGTH s withheld every PERIOD s (from
    /// --outage-start-s on; default 90 s); prints the RMS of the drift at each outage's end and
    /// the per-outage maxima.
    #[arg(long, value_name = "PERIOD")]
    pub outage_period_s: Option<f64>,
    #[arg(long, value_name = "LENGTH")]
    pub outage_length_s: Option<f64>,
    #[arg(long, value_name = "START")]
    pub outage_start_s: Option<f64>,
    /// A KF-GINS YAML: read its files and write KF-GINS's three output files into `outputpath`.
    #[arg(long, value_name = "CONFIG.yaml")]
    pub kf_gins: Option<PathBuf>,
    /// Truth for the drive (KF-GINS .nav), else the drive's truth channel.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Write the navigation result (.nav, KF-GINS layout, every IMU epoch): the GPS week and
    /// seconds of week of the drive's clock (week 0 when the drive's week is unknown).
    #[arg(long)]
    pub nav_out: Option<PathBuf>,
    /// A tuned filter config (best.toml) whose parameters replace the YAML's noise block.
    #[arg(long, value_name = "BEST.toml")]
    pub config: Option<PathBuf>,
    /// Where the `--config`'s static-detector thresholds come from: `fixed` (as written),
    /// `learned` (from the drive's static start, an error without one) or `auto` (learned where
    /// the drive starts static). Without `--config` the drive's own thresholds are learned as
    /// its loader says (a manifest's `static_detect.thresholds`, else auto).
    #[arg(long, value_name = "MODE", default_value = "auto")]
    pub static_thresholds: String,
    /// Write a rerun recording of the run (trajectory vs reference, errors with 3σ, NIS,
    /// IMU errors); open it with `egi view OUT.rrd`.
    #[arg(long, value_name = "OUT.rrd")]
    pub rerun: Option<PathBuf>,
}

pub fn run(a: RunArgs) -> Result<()> {
    let params = match &a.config {
        Some(p) => Some(
            egi_config::FilterConfigFile::from_path(p)
                .with_context(|| format!("reading {}", p.display()))?
                .to_params()?,
        ),
        None => None,
    };
    let Some(yaml) = a.kf_gins else {
        let Some(drive) = &a.drive else {
            bail!("egi run needs a DRIVE or --kf-gins CONFIG.yaml (see `egi run --help`)");
        };
        let opts = egi_drive_io::load::LoadOptions { truth: a.truth.as_deref(), imu_rate_hz: a.imu_rate_hz };
        let outage = egi_host::tune::outage_plan_from_flags(a.outage_period_s, a.outage_length_s, a.outage_start_s)
            .map_err(anyhow::Error::msg)?;
        let run = egi_runner::run::RunOptions { outage, ..egi_runner::run::RunOptions::default() };
        let mode: egi_drive_io::static_learn::ThresholdMode =
            a.static_thresholds.parse().map_err(|e: String| anyhow::anyhow!("--static-thresholds: {e}"))?;
        // the --config's thresholds (the drive's own were learned by its loader)
        let params = params.map(|p| (p, mode));
        return run_drive(drive, &opts, params, &run, a.nav_out.as_deref(), a.rerun.as_deref());
    };
    if a.rerun.is_some() {
        bail!("--rerun records DRIVE runs (`egi run CONFIG.yaml --rerun OUT.rrd` loads the YAML as a drive); --kf-gins only writes KF-GINS's files");
    }
    let t = std::time::Instant::now();
    let s = kfgins_run::run_kf_gins(&yaml, params)?;
    println!(
        "egi run: {} IMU samples, {} GNSS fixes ({} used, {} rejected by the gate), {} epochs written to {} in {:.2} s",
        s.imu_samples,
        s.gnss_fixes,
        s.gnss_updates,
        s.gnss_rejected,
        s.epochs_written[0],
        s.output_dir.display(),
        t.elapsed().as_secs_f64()
    );
    if s.skipped_imu > 0 {
        println!("skipped {} IMU samples with duplicate or backward time stamps", s.skipped_imu);
    }
    if let Some(d) = s.diverged {
        bail!("the filter diverged: {d}");
    }
    Ok(())
}

/// What the filter did across the drive's IMU recording gaps (None without any).
/// What the GNSS judgment decided: accepted at full weight, down-weighted (of which on the way
/// back), excluded; or the χ² gate's count where a gate replaces it.
pub(crate) fn gnss_judgment_report(g: &egi_kernels::metrics::InnovationStats, p: &egi_kernels::FilterParams) -> String {
    let u = &p.updates;
    let applied = g.count + g.rejected;
    if u.gnss_gate_chi2 > 0.0 {
        return format!(
            "GNSS fixes {applied}: {} accepted, {} {} by the χ² gate {} (updates.gnss_gate_chi2)",
            g.count,
            if u.gnss_gate_inflate { g.downweighted } else { g.rejected },
            if u.gnss_gate_inflate { "inflated" } else { "rejected" },
            u.gnss_gate_chi2
        );
    }
    if !u.gnss_judged() {
        return format!("GNSS fixes {applied}: all accepted (the judgment is off: updates.gnss_robust_k0_chi2 = 0)");
    }
    format!(
        "GNSS judgment (NIS full weight ≤ {}, excluded > {}): {} accepted, {} down-weighted ({} on the way back), {} excluded ({} on a fault track: a step in the fixes that the INS did not make), of {applied} fixes",
        u.gnss_robust_k0_chi2,
        u.gnss_robust_k1_chi2,
        g.count - g.downweighted,
        g.downweighted,
        g.way_back,
        g.rejected,
        g.fault_track
    )
}

pub(crate) fn gap_report(g: &egi_kernels::metrics::GapStats) -> Option<String> {
    (g.count > 0).then(|| {
        format!(
            "recording gaps: {} in the IMU stream (stamps more than {} nominal intervals apart), {:.1} s in all, the longest {:.1} s, the first ending at t = {:.3} s; the filter coasted across each (its velocity and attitude held, a vehicle standing at the gap's start held still, the covariance grown by the vehicle's unknown motion, the fixes inside the gap applied at their times)",
            g.count,
            egi_kernels::filter_core::GAP_MIN_INTERVALS,
            g.total_s,
            g.longest_s,
            g.first_end_s
        )
    })
}

/// What the filter did with dropped IMU samples (a few intervals, not a gap), by what the
/// drive's increments cover.
pub(crate) fn dropped_report(g: &egi_kernels::metrics::GapStats, span: egi_kernels::ImuIncrementSpan) -> String {
    use egi_kernels::ImuIncrementSpan::*;
    match span {
        SampleInterval => format!(
            "dropped IMU samples: {} filled in (the drive's increments cover one sample interval each, so a dropped one took its rotation and velocity change with it; each filled at the mean rate of its neighbours)",
            g.filled_samples
        ),
        StampInterval => "dropped IMU samples: none filled in (the drive's increments cover the interval since the previous stamp, so a dropped sample leaves nothing out)".to_string(),
    }
}

/// The streaming filter over a drive with a config; prints what `egi tune` scores.
fn run_drive(
    path: &std::path::Path,
    opts: &egi_drive_io::load::LoadOptions,
    params: Option<(egi_kernels::FilterParams, egi_drive_io::static_learn::ThresholdMode)>,
    run_opts: &egi_runner::run::RunOptions,
    nav_out: Option<&std::path::Path>,
    rerun: Option<&std::path::Path>,
) -> Result<()> {
    use egi_runner::run::{run_with_trajectory, PreparedDrive};
    let ld = if path.as_os_str() == "default" {
        egi_drive_io::load::default_drive(None)?
    } else {
        egi_drive_io::load::load_drive_with(path, opts).with_context(|| format!("loading {}", path.display()))?
    };
    for n in &ld.notes {
        eprintln!("note: {n}");
    }
    let tuned = params.is_some();
    let p = match params {
        Some((mut p, mode)) => {
            if let Some(l) = egi_drive_io::static_learn::apply_threshold_mode(&ld.drive, &mut p.static_detect, mode)
                .context("--static-thresholds")?
            {
                println!("{}", l.describe());
            }
            p
        }
        None => ld.base,
    };
    println!("updates on: {}", egi_drive_io::load::updates_on(&p));
    let prepared = PreparedDrive::new(&ld.drive, &ld.base, &ld.init)?;
    println!("initialisation: {}", prepared.init_note);
    let mut run_opts = run_opts.clone();
    if let Some(plan) = run_opts.outage {
        // as the tuner scores the plan
        let scored = prepared.scored_outage_plan(&plan);
        if scored != plan {
            println!(
                "outage windows from {:.0} s: the ones beginning before {:.0} s, in the filter's first {:.0} s of GNSS-aided navigation, are not scored (they measure how the initial state converges, not how the INS drifts)",
                scored.start_after_s,
                prepared.outage_settled_s(),
                egi_runner::run::OUTAGE_SETTLE_S
            );
        }
        run_opts.outage = Some(scored);
    }
    let run_opts = &run_opts;
    if tuned && prepared.realign.is_some() {
        // one rule for egi run, egi accuracy and egi tune (PreparedDrive::init_for)
        println!(
            "alignment: the --config filter aligns again with its own IMU noise and lever arm over the span above (found with the drive's base config), as `egi tune` scores candidates and `egi accuracy --config` runs them"
        );
    }
    let t = std::time::Instant::now();
    let (m, navs) = run_with_trajectory(&prepared, &p, run_opts, 1);
    println!(
        "{} IMU steps in {:.2} s; GNSS updates {} (rejected {}), ZUPT {}, NHC {}, ZIHR {}",
        m.steps,
        t.elapsed().as_secs_f64(),
        m.gnss.count,
        m.gnss.rejected,
        m.zupt.count,
        m.nhc.count,
        m.zihr.count
    );
    println!("{}", gnss_judgment_report(&m.gnss, &p));
    if let Some(line) = gap_report(&m.gaps) {
        println!("{line}");
    }
    println!("{}", dropped_report(&m.gaps, prepared.imu_increment_span));
    if let Some(d) = m.diverged {
        println!("diverged: {} at step {} (t = {:.3} s)", d.reason.name(), d.step, d.t_s);
    }
    if let Some(plan) = &run_opts.outage {
        print!("{}", egi_runner::outage::outage_report(&prepared, &p, plan).to_text());
    }
    for term in egi_tuner::Term::ALL {
        let v = term.value(&m);
        if v.is_finite() {
            println!("  {:<10} {:.6} {}", term.name(), v, term.unit());
        }
    }
    if !prepared.truth.is_empty() {
        let r = eval::evaluate(&navs, &prepared.truth)?;
        print!("{}", r.to_table());
    }
    if let Some(out) = nav_out {
        kfgins::write_nav_in(out, &navs, nav_out_time_base(&ld.drive, out))?;
        println!("wrote {}", out.display());
    }
    if let Some(rrd) = rerun {
        let every_n = replay_every_n(ld.drive.meta.imu_rate_hz);
        let label = if tuned { "tuned config" } else { "drive's base config" };
        let r = egi_runner::replay::replay(&prepared, &p, label, every_n);
        let md = format!(
            "# egi run\n\ndrive: {}\n\nconfig: {label}\n\n{} IMU steps, GNSS updates {}, diverged: {}\n",
            ld.name,
            m.steps,
            m.gnss.count,
            m.diverged.map_or("no".to_string(), |d| d.reason.name().to_string())
        );
        let s = egi_viz::record::record_run(rrd, &ld.drive, &r, &md)?;
        print_recording(&s);
    }
    Ok(())
}

/// The clock in which a `.nav` output of the drive writes its GPS week and seconds of week
/// (the drive's own); a note on stderr when its week is not known (week column 0).
pub(crate) fn nav_out_time_base(drive: &egi_datasets::Drive, out: &std::path::Path) -> egi_datasets::TimeBase {
    let base = drive.time_base();
    if !base.week_known() {
        eprintln!(
            "note: {}: the drive's times are seconds of an unknown GPS week, so its week column is 0 (a truth .nav with weeks, --truth, gives the drive its week)",
            out.display()
        );
    }
    base
}

/// A navigation result and a reference `.nav`, the reference brought onto the result's clock
/// (`egi_datasets::timebase::align`: whole weeks between files that give weeks, one of
/// absolute GPS seconds and one of week 0, …), said on stderr when it had to be.
pub(crate) fn read_nav_and_reference(
    nav: &std::path::Path,
    reference: &std::path::Path,
) -> Result<(Vec<egi_kernels::NavState>, Vec<egi_kernels::NavState>)> {
    // (a KfGinsError names its file)
    let n = kfgins::read_nav_timed(nav, ReadMode::Strict)?;
    let r = kfgins::read_nav_timed(reference, ReadMode::Strict)?;
    let mut states = r.report.records;
    if let (Some(n0), Some(r0)) = (n.report.records.first(), states.first()) {
        let a = egi_datasets::timebase::align(r.time_base, r0.t_s, n.time_base, n0.t_s);
        if a.offset_s != 0.0 {
            for s in &mut states {
                s.t_s += a.offset_s;
            }
        }
        if let Some(note) =
            a.note(&reference.display().to_string(), &nav.display().to_string(), r.time_base, n.time_base)
        {
            eprintln!("note: {note}");
        }
    }
    Ok((n.report.records, states))
}

/// Replay decimation for recordings: about `egi_viz::REPLAY_RATE_HZ` samples per second.
pub fn replay_every_n(imu_rate_hz: f64) -> usize {
    let r = if imu_rate_hz.is_finite() && imu_rate_hz > 0.0 { imu_rate_hz } else { 200.0 };
    ((r / egi_viz::REPLAY_RATE_HZ).round() as usize).max(1)
}

pub fn print_recording(s: &egi_viz::RecordingSummary) {
    let rows: usize = s.entities.iter().map(|e| e.1).sum();
    println!(
        "wrote rerun recording {} ({} entities, {rows} rows); open it with `egi view {}`",
        s.path.display(),
        s.entities.len(),
        s.path.display()
    );
}

#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Navigation result (.nav, 11 columns: GPS week or 0, sow, lat, lon, h, vN, vE, vD, roll,
    /// pitch, yaw).
    #[arg(long)]
    pub nav: PathBuf,
    /// Reference trajectory in the same format (brought onto the result's clock: whole weeks
    /// between files that give weeks; a week-0 file taken to be in the other's week).
    #[arg(long)]
    pub truth: PathBuf,
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also write a Markdown report (tables, accuracy class, error-vs-time plots) into DIR.
    #[arg(long, value_name = "DIR")]
    pub report: Option<PathBuf>,
}

pub fn eval(a: EvalArgs) -> Result<()> {
    let (nav, truth) = read_nav_and_reference(&a.nav, &a.truth)?;
    let r = eval::evaluate(&nav, &truth)
        .with_context(|| format!("comparing {} with {}", a.nav.display(), a.truth.display()))?;
    let class = egi_calib::accuracy::classify(&r);
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{}", r.to_table());
        print!("{}", class.to_table(&r));
    }
    if let Some(dir) = &a.report {
        let errors = egi_calib::accuracy::error_series(&nav, &truth);
        let title = format!("{} against {}", a.nav.display(), a.truth.display());
        let (md, files) = egi_calib::accuracy::markdown_report(&title, &r, &class, &[], &errors);
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        std::fs::write(dir.join("report.md"), md).with_context(|| format!("writing {}", dir.display()))?;
        for (name, text) in files {
            std::fs::write(dir.join(&name), text).with_context(|| format!("writing {name}"))?;
        }
        eprintln!("wrote {}", dir.join("report.md").display());
    }
    Ok(())
}

#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// Scenario: default, open-sky, urban, tunnel, kf-gins-track, static, or a scenario TOML.
    #[arg(long, default_value = "default")]
    pub scenario: String,
    /// IMU preset: imu1000-spec, imu1000-allan, imar-rqh, leador-a15, adis16465.
    #[arg(long)]
    pub imu: Option<String>,
    /// True MCU stamping latency of the IMU, ms.
    #[arg(long)]
    pub imu_delay_ms: Option<f64>,
    #[arg(long)]
    pub seed: Option<u64>,
    /// Shorten the drive (s).
    #[arg(long)]
    pub duration_s: Option<f64>,
    /// Output MCAP drive.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also write the KF-GINS triplet and a ready kf-gins.yaml into this folder.
    #[arg(long)]
    pub kf_gins_out: Option<PathBuf>,
    /// Noise block of that kf-gins.yaml: `oracle` (the simulated sensor's true model) or `demo`
    /// (the KF-GINS demo YAML's values, as a user would start).
    #[arg(long, default_value = "oracle")]
    pub kf_gins_noise: String,
}

pub fn simulate(a: SimulateArgs) -> Result<()> {
    if a.out.is_none() && a.kf_gins_out.is_none() {
        bail!("egi simulate needs --out drive.mcap and/or --kf-gins-out DIR");
    }
    let mut spec = egi_datasets::sim::SimSpec::preset(&a.scenario);
    spec.imu_preset = a.imu;
    spec.imu_delay_s = a.imu_delay_ms.map(|x| x * 1e-3);
    spec.seed = a.seed;
    spec.duration_override_s = a.duration_s;
    let t = std::time::Instant::now();
    let drive = egi_datasets::sim::simulate(&spec).with_context(|| format!("simulating scenario {}", a.scenario))?;
    eprintln!(
        "simulated {}: {} IMU samples, {} GNSS fixes, {:.0} s in {:.2} s",
        a.scenario,
        drive.imu.len(),
        drive.gnss.len(),
        drive.truth.last().map(|s| s.t_s).unwrap_or(0.0) - drive.truth.first().map(|s| s.t_s).unwrap_or(0.0),
        t.elapsed().as_secs_f64()
    );
    if let Some(out) = &a.out {
        egi_datasets::mcap_drive::write_drive_mcap(&drive, out)
            .with_context(|| format!("writing {}", out.display()))?;
        println!("wrote {}", out.display());
    }
    if let Some(dir) = &a.kf_gins_out {
        let noise = match a.kf_gins_noise.as_str() {
            "demo" => egi_kernels::ImuNoise::kf_gins_demo(),
            "oracle" => drive.meta.true_imu_noise.unwrap_or_else(egi_kernels::ImuNoise::kf_gins_demo),
            other => bail!("--kf-gins-noise {other}: expected oracle or demo"),
        };
        let p = export::write_kf_gins_triplet(&drive, dir, &noise, 1.0)?;
        println!("wrote {}, {}, {} and {}", p.imu.display(), p.gnss.display(), p.truth.display(), p.yaml.display());
    }
    Ok(())
}

#[derive(Args, Debug)]
pub struct InspectArgs {
    /// A drive manifest (.toml), NovAtel log, MCAP drive, ROS bag or KF-GINS YAML.
    pub file: PathBuf,
    #[arg(long)]
    pub json: bool,
    /// The IMU rate of a NovAtel log whose IMU messages do not state it (CORRIMUDATA), Hz.
    #[arg(long, value_name = "HZ")]
    pub imu_rate_hz: Option<f64>,
}

pub fn inspect(a: InspectArgs) -> Result<()> {
    use egi_drive_io::{inspect, load};
    let ext = a.file.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let (format, novatel) = match ext.as_str() {
        "mcap" => ("mcap", None),
        "bag" => ("ros1-bag", None),
        "toml" => ("drive manifest", None),
        "yaml" | "yml" => ("kf-gins", None),
        _ => ("novatel", Some(egi_novatel::read_file(&a.file)?)),
    };
    let mut notes = Vec::new();
    let drive = match &novatel {
        Some(log) => match egi_drive_io::novatel_drive::drive_from_novatel(log, &a.file, a.imu_rate_hz, &mut notes) {
            Ok(d) => Some(d),
            Err(e) => {
                notes.push(format!("not a drive: {e}"));
                None
            }
        },
        None => {
            let opts = load::LoadOptions { imu_rate_hz: a.imu_rate_hz, ..Default::default() };
            let ld = load::load_drive_with(&a.file, &opts).with_context(|| format!("reading {}", a.file.display()))?;
            notes.extend(ld.notes);
            Some(ld.drive)
        }
    };
    let summary = drive.as_ref().map(inspect::summarize);
    if a.json {
        let mut v = match &novatel {
            Some(log) => log.summary_json(),
            None => serde_json::json!({ "format": format }),
        };
        v["drive"] = serde_json::to_value(&summary)?;
        v["notes"] = serde_json::to_value(&notes)?;
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!("{} ({format})", a.file.display());
    if let Some(log) = &novatel {
        println!("{:<20} {:>8}", "message", "count");
        for (k, v) in &log.counts {
            println!("{k:<20} {v:>8}");
        }
        println!(
            "rejected bytes {}, CRC failures {}, truncated {}, duplicates {}, non-message bytes {}",
            log.rejected_bytes, log.crc_failures, log.truncated, log.duplicates, log.non_message_bytes
        );
        if let (Some(a), Some(b)) = (log.first_gps_time, log.last_gps_time) {
            println!("GPS time {:.3} .. {:.3} s", a.seconds(), b.seconds());
        }
        for s in log.skipped.iter().take(10) {
            println!("skipped: bytes {}..{} ({} bytes): {}", s.offset, s.offset + s.len, s.len, s.reason);
        }
        if log.skipped.len() > 10 {
            println!("… and {} more skipped items", log.skipped.len() - 10);
        }
    }
    if let Some(s) = &summary {
        print!("{}", s.to_text());
    }
    for n in &notes {
        println!("note: {n}");
    }
    Ok(())
}

#[derive(Args, Debug)]
pub struct ConvertArgs {
    /// A drive manifest (.toml), NovAtel log, ROS bag or KF-GINS YAML.
    pub log: PathBuf,
    #[arg(long)]
    pub out: PathBuf,
    /// The IMU rate of a NovAtel log whose IMU messages do not state it (CORRIMUDATA), Hz.
    #[arg(long, value_name = "HZ")]
    pub imu_rate_hz: Option<f64>,
}

pub fn convert(a: ConvertArgs) -> Result<()> {
    let opts = egi_drive_io::load::LoadOptions { imu_rate_hz: a.imu_rate_hz, ..Default::default() };
    let ld =
        egi_drive_io::load::load_drive_with(&a.log, &opts).with_context(|| format!("reading {}", a.log.display()))?;
    for n in &ld.notes {
        eprintln!("note: {n}");
    }
    egi_datasets::mcap_drive::write_drive_mcap(&ld.drive, &a.out)
        .with_context(|| format!("writing {}", a.out.display()))?;
    println!(
        "wrote {} ({} IMU samples, {} GNSS fixes, {} truth epochs)",
        a.out.display(),
        ld.drive.imu.len(),
        ld.drive.gnss.len(),
        ld.drive.truth.len()
    );
    Ok(())
}

#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct TuneArgs {
    /// Drives to tune on: drive manifests (.toml), MCAP drives, ROS bags, KF-GINS YAMLs or
    /// NovAtel logs (none = the built-in default drive).
    pub drives: Vec<PathBuf>,
    /// A filter config (best.toml) as the base of the search for every drive (its updates,
    /// noise, lever arm and τ replace the drive's own base), e.g. to switch on NHC, ZUPT, ZIHR.
    #[arg(long, value_name = "BEST.toml")]
    pub base: Option<PathBuf>,
    /// The IMU rate of a NovAtel log whose IMU messages do not state it (CORRIMUDATA), Hz.
    #[arg(long, value_name = "HZ")]
    pub imu_rate_hz: Option<f64>,
    /// Truth for the (first) drive: a KF-GINS .nav file (else the drive's truth channel).
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Validation drives (scored with the best config, never used to pick it).
    #[arg(long)]
    pub validate: Vec<PathBuf>,
    /// Truth for the validation drives, in the same order (KF-GINS .nav).
    #[arg(long)]
    pub validate_truth: Vec<PathBuf>,
    /// Search-space TOML (default: ARW, VRW, gyro/accel bias σ, GNSS σ scale, τ).
    #[arg(long)]
    pub space: Option<PathBuf>,
    /// grid | sobol | lhs | cmaes
    #[arg(long, default_value = "sobol")]
    pub strategy: egi_tuner::StrategyKind,
    #[arg(long, default_value_t = 128)]
    pub candidates: usize,
    /// rmse2d | rmse3d | velocity | heading | nll | nis | nhc | outage | outage-end, or
    /// weights like rmse2d=1,heading=0.5. Default: rmse2d; for the built-in drive
    /// rmse2d=1,heading=10. `outage`: the RMS over artificial GNSS outages of each window's
    /// largest drift; `outage-end`: of the drift at each window's end.
    #[arg(long)]
    pub objective: Option<String>,
    /// auto | gpu | software | cpu
    #[arg(long, default_value = "auto")]
    pub backend: String,
    /// Score each candidate by its smoothed solution (forward-backward, as `egi smooth`
    /// computes it) instead of the forward (real-time) filter's: for tuning a post-processing
    /// config. CPU backend only (auto and cpu); the truth terms and the outage drift come from
    /// the smoothed trajectory, nll/nis/nhc stay the forward pass's innovations.
    #[arg(long)]
    pub smoothed: bool,
    #[command(flatten)]
    pub gpu: crate::gpu_args::GpuArgs,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output directory (leaderboard.csv/json, best.toml, sensitivity.csv).
    #[arg(long, default_value = "out/tune")]
    pub out: PathBuf,
    /// Continue a killed sweep in DIR (the spec is read back from DIR).
    #[arg(long, value_name = "DIR")]
    pub resume: Option<PathBuf>,
    /// Replace an existing sweep in the output directory.
    #[arg(long)]
    pub force: bool,
    /// Write a rerun recording: the best candidates' trajectories against the reference, the
    /// best one's errors with 3σ bands, NIS, IMU errors, and the tuning landscape.
    #[arg(long, value_name = "OUT.rrd")]
    pub rerun: Option<PathBuf>,
    /// `outage` objectives: GNSS withheld for LENGTH s every PERIOD s (default 10 s every 60 s,
    /// from 90 s on), at several phases (--outage-phases); the score is the INS-only drift in
    /// each window (its maximum; `outage-end`: at its end).
    #[arg(long, value_name = "PERIOD")]
    pub outage_period_s: Option<f64>,
    #[arg(long, value_name = "LENGTH")]
    pub outage_length_s: Option<f64>,
    /// The first window's start, s after the drive's first IMU sample (default 90), as in
    /// `egi run`.
    #[arg(long, value_name = "START")]
    pub outage_start_s: Option<f64>,
    /// `outage` objectives: run the outage plan at K phases (phase j: its windows j·PERIOD/K
    /// later); even phases are fitted, odd ones held out, and the best is picked among the
    /// candidates within the noise of the lowest fitting score (--pick-rule). 0 (default):
    /// ⌈PERIOD / LENGTH⌉ phases, so that every instant after START lies in a window; 1: the
    /// plan alone, no held-out score. Each phase is one more run per candidate.
    #[arg(long, value_name = "K", default_value_t = 0)]
    pub outage_phases: usize,
    /// With held-out phases, how the best is picked among the candidates whose fitting score
    /// is within one standard error of the lowest: `holdout-in-band` (default), the one with
    /// the lowest held-out score (which makes it a selection score); `parsimony`, the one
    /// closest to the base config in the space's normalised coordinates (the held-out score
    /// stays an honest check; it tuned less well on the drives measured, BENCHMARKS.md).
    /// `fit-in-holdout-band`: the lowest fitting score among the candidates whose held-out
    /// score is within one standard error of the lowest held-out score.
    #[arg(long, value_name = "RULE", default_value_t = egi_tuner::select::PickRule::default())]
    pub pick_rule: egi_tuner::select::PickRule,
    /// Truth objectives (rmse2d, rmse3d, velocity, heading): cut each drive's truth span into N
    /// equal time blocks; even blocks are fitted, odd ones held out, and the best is picked as
    /// with held-out phases (--pick-rule), from one run per candidate. Default 12 (6 of each,
    /// the fewest the tuner judges by); 0: no held-out score (the lowest score over the whole
    /// drive).
    #[arg(long, value_name = "N")]
    pub time_blocks: Option<u32>,
    /// With several train drives: hold K of them out whole (the 2nd, 4th, … given, then the
    /// 3rd, 5th, …): every candidate is scored on them, their scores make the held-out score
    /// and the others' the fitting one, each drive scored whole (no held-out phases or time
    /// blocks within drives). Default 0 (none; see BENCHMARKS.md, "held-out drives").
    #[arg(long, value_name = "K")]
    pub holdout_drives: Option<usize>,
    /// How many of the best candidates the recording replays.
    #[arg(long, default_value_t = 3)]
    pub rerun_top_k: usize,
    /// Take the base's IMU noise (ARW, VRW, bias σ and correlation times, scale-factor σ) from
    /// this filter config, e.g. the one `egi allan --out` writes from a static recording; the
    /// rest of each drive's base (updates, lever arm, initial state) stays.
    #[arg(long, value_name = "CONFIG.toml")]
    pub imu_noise_from: Option<PathBuf>,
    /// --shard, --slurm and the Slurm flags (docs/cluster.md).
    #[command(flatten)]
    pub cluster: crate::tune_cluster::ClusterArgs,
    #[command(subcommand)]
    pub action: Option<crate::tune_cluster::TuneAction>,
}

pub fn tune(a: TuneArgs) -> Result<()> {
    if let Some(crate::tune_cluster::TuneAction::Merge(m)) = &a.action {
        return tune(crate::tune_cluster::merge_args(m)?);
    }
    use egi_drive_io::load;
    use egi_host::tune::{self, BackendChoice, TuneConfig};
    let backend: BackendChoice = a.backend.parse().map_err(anyhow::Error::msg)?;
    // On the built-in drive the 2D RMSE is dominated by urban multipath that no setting can
    // remove, and it hardly moves with the IMU delay; heading is where a delay shows (ω·τ in
    // every turn), so the main job weighs it in: 1 cm of RMSE ~ 0.001° of heading RMSE.
    let objective_text = a.objective.clone().unwrap_or_else(|| {
        if a.drives.is_empty() {
            "rmse2d=1,heading=10".into()
        } else {
            "rmse2d".into()
        }
    });
    let objective: egi_tuner::Objective = objective_text.parse().map_err(|e| anyhow::anyhow!("--objective: {e}"))?;
    let mut train = Vec::new();
    if a.drives.is_empty() {
        eprintln!("no drive given: simulating the built-in default drive (IMU1000/OEM7720, 8 min, unknown IMU delay)");
        train.push(load::default_drive(None)?);
    } else {
        for (i, d) in a.drives.iter().enumerate() {
            let truth = if i == 0 { a.truth.as_deref() } else { None };
            let opts = load::LoadOptions { truth, imu_rate_hz: a.imu_rate_hz };
            train.push(load::load_drive_with(d, &opts).with_context(|| format!("loading {}", d.display()))?);
        }
    }
    let mut validation = Vec::new();
    if !a.validate_truth.is_empty() && a.validate_truth.len() != a.validate.len() {
        bail!("--validate-truth: {} files for {} validation drives", a.validate_truth.len(), a.validate.len());
    }
    for (i, d) in a.validate.iter().enumerate() {
        let truth = a.validate_truth.get(i).map(|p| p.as_path());
        let opts = load::LoadOptions { truth, imu_rate_hz: a.imu_rate_hz };
        validation.push(load::load_drive_with(d, &opts).with_context(|| format!("loading {}", d.display()))?);
    }
    if let Some(f) = &a.base {
        let p = egi_config::FilterConfigFile::from_path(f)
            .with_context(|| format!("reading {}", f.display()))?
            .to_params()
            .with_context(|| format!("reading {}", f.display()))?;
        eprintln!("base config of every drive: {}", f.display());
        for d in train.iter_mut().chain(validation.iter_mut()) {
            d.base = p;
        }
    }
    for d in train.iter().chain(validation.iter()) {
        for n in &d.notes {
            eprintln!("{}: {n}", d.name);
        }
    }
    if let Some(f) = &a.imu_noise_from {
        let p = egi_config::FilterConfigFile::from_path(f)
            .with_context(|| format!("reading {}", f.display()))?
            .to_params()?;
        eprintln!("IMU noise of the base taken from {}", f.display());
        for d in train.iter_mut().chain(validation.iter_mut()) {
            d.base.imu_noise = p.imu_noise;
        }
    }
    let space = match &a.space {
        Some(p) => Some(egi_tuner::SearchSpace::from_path(p)?),
        None => None,
    };
    let (out_dir, resume) = match &a.resume {
        Some(d) => (d.clone(), true),
        None => (a.out.clone(), false),
    };
    if !resume && !crate::tune_cluster::continues_out(&a.cluster) && out_dir.join("journal.jsonl").exists() {
        if a.force {
            std::fs::remove_dir_all(&out_dir).with_context(|| format!("removing {}", out_dir.display()))?;
        } else {
            bail!(
                "{} already holds a sweep: continue it with --resume {}, or replace it with --force",
                out_dir.display(),
                out_dir.display()
            );
        }
    }
    let drive0 = a.rerun.as_ref().map(|_| (train[0].drive.clone(), train[0].name.clone()));
    let cfg = TuneConfig {
        train,
        validation,
        space,
        strategy: a.strategy,
        candidates: a.candidates,
        objective,
        backend,
        gpu: a.gpu.options()?,
        seed: a.seed,
        out_dir: out_dir.clone(),
        progress: true,
        tau_steps_ms: egi_tuner::TauRefine::default().steps_ms,
        resume,
        outage: tune::outage_plan_from_flags(a.outage_period_s, a.outage_length_s, a.outage_start_s)
            .map_err(anyhow::Error::msg)?,
        smoothed: a.smoothed,
        outage_phases: a.outage_phases,
        pick_rule: a.pick_rule,
        time_blocks: a.time_blocks,
        holdout_drives: a.holdout_drives,
    };
    println!("updates on in the base: {}", load::updates_on(&cfg.train[0].base));
    let t = std::time::Instant::now();
    // --shard / --slurm print their own lines; a merge reports as a sweep does
    let Some(mut o) = crate::tune_cluster::run(&a, cfg)? else {
        return Ok(());
    };
    // the summary below names the backend; this line says why it was chosen
    println!("backend choice: {}", o.backend_reason);
    println!("objective: {objective_text}, scored on the {} solution", o.scoring.describe());
    for n in &o.objective_notes {
        println!("{n}");
    }
    for n in &o.init_notes {
        println!("initialisation: {n}");
    }
    println!("{}", o.report.summary());
    match (o.report.tau_ms, o.true_delay_ms) {
        (Some(tau), Some(truth)) => {
            println!("recovered IMU delay τ = {tau:.2} ms (true delay {truth:.2} ms, error {:+.2} ms)", tau - truth)
        }
        (Some(tau), None) => println!("recovered IMU delay τ = {tau:.2} ms"),
        _ => {}
    }
    if let Some(c) = &o.tau_check {
        // a disagreement was logged as a WARNING as well
        println!("{}{}", if c.disagree { "WARNING: " } else { "" }, c.text());
    }
    if let (Some(b), Some(s)) = (&o.best_accuracy, &o.base_accuracy) {
        let (of, on) = match o.scoring {
            egi_tuner::Scoring::Forward => ("forward (real-time) solution", "CPU reference"),
            egi_tuner::Scoring::Smoothed => ("smoothed solution", "CPU smoother"),
        };
        println!("\nAccuracy of the tuned config's {of} ({on}, first drive):\n{}", b.to_table());
        println!(
            "Spec-sheet config's {of} for comparison: 2D RMSE {:.3} m, 3D RMSE {:.3} m, heading RMSE {:.4}°",
            s.position_2d_m.rmse, s.position_3d_m.rmse, s.heading_deg.rmse
        );
    }
    if let (Some(rrd), Some((drive, name))) = (&a.rerun, &drive0) {
        let (replays, source) = o.replay_best(a.rerun_top_k.max(1), replay_every_n(drive.meta.imu_rate_hz));
        println!("replays of the {} best and the base config: {source}", replays.len().saturating_sub(1));
        let mut md = format!(
            "# egi tune\n\ndrive: {name}\n\nobjective: {objective_text} (scores of the {} solution), backend: {}\n\n",
            o.scoring.describe(),
            o.backend
        );
        if let Some(tau) = o.report.tau_ms {
            md.push_str(&format!(
                "recovered IMU delay τ = {tau:.2} ms{}\n\n",
                o.true_delay_ms.map_or(String::new(), |t| format!(" (true {t:.2} ms)"))
            ));
        }
        md.push_str("| track | score |\n|---|---|\n");
        for r in &replays {
            md.push_str(&format!("| {} | 2D RMSE {:.3} m |\n", r.label, r.metrics.pos_2d_m.rmse()));
        }
        let landscape = egi_viz::record::TuneLandscape {
            leaderboard: &o.leaderboard,
            space: &o.space,
            tau_ms: o.report.tau_ms,
            true_delay_ms: o.true_delay_ms,
        };
        let s = egi_viz::record::record_tune(rrd, drive, &landscape, &replays, &md)?;
        print_recording(&s);
    }
    println!("outputs in {} ({:.1} s)", out_dir.display(), t.elapsed().as_secs_f64());
    Ok(())
}

#[derive(Args, Debug)]
pub struct ViewArgs {
    /// A recording written with --rerun.
    pub rrd: PathBuf,
    /// Decode the recording with rerun's reader and list its entities instead of opening it.
    #[arg(long)]
    pub list: bool,
    /// Arguments passed on to the viewer (e.g. -- --headless --screenshot-to shot.png).
    #[arg(last = true)]
    pub viewer_args: Vec<String>,
}

pub fn view(a: ViewArgs) -> Result<()> {
    if a.list {
        let c = egi_viz::read::read_rrd(&a.rrd)?;
        println!(
            "{}: {} recording messages, {} blueprint messages",
            a.rrd.display(),
            c.recording_messages,
            c.blueprint_messages
        );
        for (path, e) in &c.entities {
            let inst: Vec<String> = e.instances.iter().map(|(k, v)| format!("{k}={v}")).collect();
            println!("{path:<45} rows {:>6} (static {:>3})  {}", e.rows, e.static_rows, inst.join(" "));
        }
        return Ok(());
    }
    // the viewer's location is read from the environment here, at the edge
    let viewer =
        egi_viz::view::find_viewer(std::env::var_os("EGI_RERUN").as_deref(), std::env::var_os("PATH").as_deref());
    egi_viz::view::open_viewer(viewer.as_deref(), &a.rrd, &a.viewer_args)?;
    Ok(())
}

#[derive(Args, Debug)]
pub struct ExportArgs {
    /// The tuned config (best.toml).
    pub config: PathBuf,
    /// Target format (only kf-gins).
    #[arg(long, default_value = "kf-gins")]
    pub to: String,
    /// The KF-GINS YAML whose paths and initial state are kept.
    #[arg(long)]
    pub base: PathBuf,
    /// Output YAML.
    pub out: PathBuf,
    /// Also write a copy of the IMU file shifted by −τ, and point the YAML at it.
    #[arg(long, value_name = "IMU.txt")]
    pub shifted_imu: Option<PathBuf>,
    /// Also write a copy of the GNSS file with its σ floored and multiplied by the tuned
    /// per-solution-type scale (every fix of a KF-GINS file is RTK-fixed to our reader), and
    /// point the YAML at it.
    #[arg(long, value_name = "GNSS.txt")]
    pub scaled_gnss: Option<PathBuf>,
}

pub fn export(a: ExportArgs) -> Result<()> {
    if a.to != "kf-gins" {
        bail!("--to {}: only kf-gins is supported", a.to);
    }
    let params = egi_config::FilterConfigFile::from_path(&a.config)?.to_params()?;
    let r = export::export_to_kf_gins(&params, &a.base, &a.out, a.shifted_imu.as_deref(), a.scaled_gnss.as_deref())?;
    println!("wrote {} (paths absolute)", r.yaml.display());
    if let Some(p) = &r.shifted_imu {
        println!("wrote {} (IMU times shifted by −τ)", p.display());
    }
    if let Some(g) = &r.scaled_gnss {
        let scales: Vec<String> = g.scales.iter().map(|(t, s, n)| format!("{t:?} × {s}, {n} fixes")).collect();
        println!("wrote {} (GNSS σ floored at {} m, then scaled: {})", g.path.display(), g.floor_m, scales.join("; "));
    }
    for l in &r.not_expressible {
        println!("as a comment (KF-GINS cannot express it): {l}");
    }
    Ok(())
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Instance counts.
    #[arg(long, value_delimiter = ',', default_values_t = vec![1usize, 64, 1024, 4096, 16384])]
    pub n: Vec<usize>,
    /// IMU steps per instance for the CPU rows.
    #[arg(long, default_value_t = 2000)]
    pub cpu_steps: usize,
    /// IMU steps per instance for the wgpu rows.
    #[arg(long, default_value_t = 400)]
    pub gpu_steps: usize,
    /// Skip the wgpu backends.
    #[arg(long)]
    pub cpu_only: bool,
    /// Print the rows as a JSON array on stdout (backend, kernel, n, steps_per_s, …); the
    /// text goes to stderr.
    #[arg(long)]
    pub json: bool,
    /// Largest N measured for the workgroup-per-instance layout on the software adapter
    /// (lavapipe runs it ~20× slower than the invocation layout).
    #[arg(long, default_value_t = 1024)]
    pub software_wg_max_n: usize,
    #[command(flatten)]
    pub gpu: crate::gpu_args::GpuArgs,
}

pub fn bench(a: BenchArgs) -> Result<()> {
    use egi_gpu::{Layout, Precision};
    use egi_host::bench::{self, BenchEvent, BenchPlan};
    // --json: the rows as one JSON array on stdout, every other line on stderr
    let json = a.json;
    macro_rules! out {
        ($($t:tt)*) => {
            if json {
                eprintln!($($t)*)
            } else {
                println!($($t)*)
            }
        };
    }
    let plan = BenchPlan {
        ns: a.n.clone(),
        cpu_steps: a.cpu_steps,
        gpu_steps: a.gpu_steps,
        cpu_only: a.cpu_only,
        software_wg_max_n: a.software_wg_max_n,
        gpu: a.gpu.options()?,
    };
    // short names in the table; each backend is described once, on the line above its rows
    let report = bench::run_bench(&plan, &mut |e| {
        match e {
        BenchEvent::Drive { name, steps } => out!("drive: {name} ({steps} IMU steps after alignment)"),
        BenchEvent::CpuKernel { kernel, backend } => out!("cpu, {kernel} kernel: {backend}"),
        BenchEvent::TableHeader => out!(
            "{:<28} {:>8} {:>9} {:>8} {:>10} {:>16}",
            "backend",
            "kernel",
            "instances",
            "steps",
            "seconds",
            "filter-steps/s"
        ),
        BenchEvent::Row(r) => out!(
            "{:<28} {:>8} {:>9} {:>8} {:>10.3} {:>16.0}",
            r.backend,
            r.kernel,
            r.instances,
            r.steps_per_instance,
            r.seconds,
            r.filter_steps_per_s
        ),
        BenchEvent::CpuRatio { n, ratio } => out!("cpu, N = {n}: batched/scalar throughput ratio {ratio:.2}"),
        BenchEvent::Adapter { preference, adapter } => out!("{preference:?} adapter: {adapter}"),
        BenchEvent::SkippedSoftwareWorkgroup { backend, n, max_n } => {
            out!("{backend}: N = {n}: skipped on the software adapter (above --software-wg-max-n {max_n})")
        }
        BenchEvent::Failed { backend, n, error } => out!("{backend}: N = {n}: {error}"),
        BenchEvent::Unavailable { preference, precision, layout, error } => {
            out!("{preference:?} adapter, {precision:?} {}: not available ({error})", layout.name())
        }
        BenchEvent::GpuRatio { preference, variant, n, ratio } => {
            let what = match variant {
                (Precision::F32, _) => "f32/f64",
                (_, Layout::WorkgroupPerInstance) => "f64 workgroup/invocation layout",
                _ => "f64 invocation layout",
            };
            out!("{preference:?} adapter, N = {n}: {what} throughput ratio {ratio:.2}")
        }
        BenchEvent::Sweep(s) => out!(
            "4096-candidate sweep over the 57-min kf-gins-track drive (682,200 steps), from the N = 4096 rate: {:.0} s on {}",
            s.seconds,
            s.backend
        ),
    }
    })?;
    if json {
        println!("{}", serde_json::to_string_pretty(&report.rows)?);
    }
    Ok(())
}
