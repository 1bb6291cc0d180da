//! `egi sync`, `egi allan`, `egi accuracy`: the calibration and checking tools of issue 4
//! (library: `egi_calib`).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Args;
use egi_calib::scenario_accuracy::{self, ConfigChoice, ScenarioAccuracy, SeedResult, SeedTable};
use egi_calib::{accuracy, allan, sync};
use egi_datasets::kfgins::{self, ReadMode};
use egi_datasets::sim::{simulate, SimSpec};
use egi_drive_io::load;
use egi_kernels::{ImuSample, NavState};

#[derive(Args, Debug)]
pub struct SyncArgs {
    /// A drive: an MCAP drive carrying a reference IMU, or any drive (manifest, bag, …) with
    /// `--reference gnss`. Default: simulate the default drive.
    pub drive: Option<PathBuf>,
    /// `gnss`: the drive's own GNSS is the reference (gyro yaw rate against the GNSS course
    /// rate; no reference IMU needed). Else a reference IMU, KF-GINS IMU text (7 columns: t,
    /// Δθ xyz rad, Δv xyz m/s); needs --imu.
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// IMU under test, KF-GINS IMU text; needs --reference.
    #[arg(long)]
    pub imu: Option<PathBuf>,
    /// With --reference gnss: fix pairs slower than this give no course, m/s.
    #[arg(long, default_value_t = 1.0)]
    pub min_speed_m_s: f64,
    /// When simulating: the true IMU delay, ms (default: the scenario's, 7.3 ms).
    #[arg(long)]
    pub sim_delay_ms: Option<f64>,
    /// When simulating: the scenario (default `default`).
    #[arg(long, default_value = "default")]
    pub scenario: String,
    /// When simulating: shorten the drive, s.
    #[arg(long)]
    pub duration_s: Option<f64>,
    #[arg(long)]
    pub seed: Option<u64>,
    /// Search window ±ms (default 50; 500 with --reference gnss, for loggers with their own clock).
    #[arg(long)]
    pub max_lag_ms: Option<f64>,
    /// Common grid rate, Hz.
    #[arg(long, default_value_t = 1000.0)]
    pub grid_hz: f64,
    /// Signals: auto (gyros that move; accelerometers only if none does), gyro, accel, both.
    #[arg(long, default_value = "auto")]
    pub signals: String,
    /// High-pass width, s (subtract a centred moving average before correlating; 0 = off).
    #[arg(long, default_value_t = 0.0)]
    pub highpass_s: f64,
    /// Write the correlation-versus-lag curve (Figure 4) as CSV.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write the correlation-versus-lag plot (Figure 4) as SVG.
    #[arg(long)]
    pub svg: Option<PathBuf>,
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Write a rerun recording of the correlation curve (Figure 4); open with `egi view`.
    #[arg(long, value_name = "OUT.rrd")]
    pub rerun: Option<PathBuf>,
}

fn read_imu_text(p: &PathBuf) -> Result<Vec<ImuSample>> {
    Ok(kfgins::read_imu(p, ReadMode::Strict).with_context(|| format!("reading {}", p.display()))?.records)
}

pub fn sync(a: SyncArgs) -> Result<()> {
    if a.reference.as_deref().is_some_and(|r| r.as_os_str() == "gnss") {
        return sync_gnss(&a);
    }
    if a.reference.is_some() != a.imu.is_some() {
        bail!("--reference FILE and --imu FILE go together (or --reference gnss with a DRIVE)");
    }
    let signals = match a.signals.as_str() {
        "auto" => sync::Signals::Auto,
        "gyro" => sync::Signals::Gyro,
        "accel" => sync::Signals::Accel,
        "both" => sync::Signals::Both,
        s => bail!("--signals `{s}`: one of auto, gyro, accel, both"),
    };
    let opts = sync::SyncOptions {
        max_lag_ms: a.max_lag_ms.unwrap_or(50.0),
        grid_hz: a.grid_hz,
        signals,
        highpass_s: a.highpass_s,
        ..Default::default()
    };
    let mut note = String::new();
    let r = match (&a.reference, &a.imu, &a.drive) {
        (Some(_), Some(_), Some(_)) => bail!("give either a DRIVE or --reference/--imu, not both"),
        (Some(rp), Some(ip), None) => {
            let (rf, im) = (read_imu_text(rp)?, read_imu_text(ip)?);
            sync::estimate_delay(&rf, &im, &opts)
                .with_context(|| format!("cross-correlating {} against {}", ip.display(), rp.display()))?
        }
        (_, _, Some(p)) => {
            let ld = load::load_drive(p, None)?;
            sync::estimate_delay_drive(&ld.drive, &opts)
                .with_context(|| format!("time-sync check of {}", p.display()))?
        }
        _ => {
            let mut spec = SimSpec::preset(&a.scenario);
            spec.imu_delay_s = a.sim_delay_ms.map(|d| d * 1e-3);
            spec.duration_override_s = a.duration_s;
            spec.seed = a.seed;
            let d = simulate(&spec)?;
            if let Some(t) = d.meta.true_imu_delay_s {
                note = format!("(simulated `{}` drive; true delay {:.3} ms)\n", a.scenario, t * 1e3);
            }
            sync::estimate_delay_drive(&d, &opts).context("time-sync check of the simulated drive")?
        }
    };
    if let Some(p) = &a.csv {
        std::fs::write(p, r.to_csv()).with_context(|| format!("writing {}", p.display()))?;
    }
    if let Some(p) = &a.svg {
        std::fs::write(p, r.to_svg()).with_context(|| format!("writing {}", p.display()))?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{}{note}", r.to_text());
        if let Some(p) = &a.csv {
            println!("correlation curve: {}", p.display());
        }
    }
    if let Some(rrd) = &a.rerun {
        let md = format!(
            "# egi sync\n\nIMU delay {:.3} ± {:.3} ms (peak correlation {:.3})\n\n{note}",
            r.delay_ms, r.delay_std_ms, r.peak_corr
        );
        let s = egi_viz::record::record_sync(rrd, &r, &md)?;
        if a.json {
            eprintln!("wrote rerun recording {}", s.path.display());
        } else {
            crate::commands::print_recording(&s);
        }
    }
    Ok(())
}

/// `egi sync DRIVE --reference gnss`: the IMU delay against the drive's GNSS course rate.
fn sync_gnss(a: &SyncArgs) -> Result<()> {
    use egi_calib::gnss_sync;
    let Some(p) = &a.drive else { bail!("--reference gnss needs a DRIVE (a manifest, bag, MCAP drive, …)") };
    let ld = load::load_drive(p, None).with_context(|| format!("loading {}", p.display()))?;
    for n in &ld.notes {
        eprintln!("note: {n}");
    }
    let opts = gnss_sync::GnssSyncOptions {
        max_lag_ms: a.max_lag_ms.unwrap_or(500.0),
        min_speed_m_s: a.min_speed_m_s,
        lever_arm_body_m: ld.base.lever_arm_body_m,
        ..Default::default()
    };
    let r = gnss_sync::estimate_delay_gnss(&ld.drive.imu, &ld.drive.gnss, &opts)
        .with_context(|| format!("GNSS-referenced time-sync check of {}", p.display()))?;
    if let Some(c) = &a.csv {
        std::fs::write(c, r.to_csv()).with_context(|| format!("writing {}", c.display()))?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        print!("{}", r.to_text());
        if let Some(t) = ld.drive.meta.true_imu_delay_s {
            println!("(simulated drive; true delay {:.3} ms)", t * 1e3);
        }
    }
    Ok(())
}

#[derive(Args, Debug)]
pub struct AllanArgs {
    /// A static log: MCAP drive, KF-GINS YAML, or KF-GINS IMU text (.txt/.imu, 7 columns).
    pub log: Option<PathBuf>,
    /// Instead of a log: simulate a static IMU for this many seconds (scenario `static`).
    #[arg(long, conflicts_with = "log")]
    pub simulate_static_s: Option<f64>,
    /// With --simulate-static-s: IMU preset and rate.
    #[arg(long, default_value = "imu1000-allan")]
    pub imu_preset: String,
    #[arg(long)]
    pub imu_rate_hz: Option<f64>,
    #[arg(long)]
    pub seed: Option<u64>,
    /// Use only the part of the log from this many seconds after its first sample ...
    #[arg(long)]
    pub start_s: Option<f64>,
    /// ... up to this many seconds after its first sample (e.g. the static start of a drive).
    #[arg(long)]
    pub end_s: Option<f64>,
    /// Write a filter config (best.toml schema) with the measured noise; the rest from the
    /// data-sheet configuration of the preset. `egi run --config` reads it.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Data-sheet preset for the non-measured fields of --out (scale factors, updates).
    #[arg(long, default_value = "imu1000-spec")]
    pub base_preset: String,
    /// The GNSS antenna lever arm for --out, body frame X,Y,Z in m (a static log cannot know
    /// it; default 0). `egi accuracy --noise-only` ignores it (the simulation's own lever arm
    /// stays); `egi run --config` and `egi tune --config` use it.
    #[arg(long, value_delimiter = ',', num_args = 3, allow_hyphen_values = true)]
    pub lever_arm_body_m: Option<Vec<f64>>,
    /// Write the Allan curves as CSV.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Write log-log plots as SVG: PREFIX-gyro.svg and PREFIX-accel.svg.
    #[arg(long)]
    pub svg: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

pub fn allan(a: AllanArgs) -> Result<()> {
    let imu: Vec<ImuSample> = match (&a.log, a.simulate_static_s) {
        (Some(p), _) => {
            let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
            if ext == "txt" || ext == "imu" {
                read_imu_text(p)?
            } else {
                load::load_drive(p, None)?.drive.imu
            }
        }
        (None, Some(s)) => {
            let mut spec = SimSpec::preset("static");
            spec.duration_override_s = Some(s);
            spec.imu_preset = Some(a.imu_preset.clone());
            spec.imu_rate_hz = a.imu_rate_hz;
            spec.seed = a.seed;
            simulate(&spec)?.imu
        }
        (None, None) => bail!("egi allan needs a static LOG or --simulate-static-s N"),
    };
    let imu: Vec<ImuSample> = match (imu.first().map(|s| s.t_s), a.start_s, a.end_s) {
        (Some(t0), s, e) if s.is_some() || e.is_some() => {
            let (lo, hi) = (t0 + s.unwrap_or(0.0), t0 + e.unwrap_or(f64::INFINITY));
            if hi <= lo {
                bail!("--end-s must be after --start-s");
            }
            imu.into_iter().filter(|x| x.t_s >= lo && x.t_s <= hi).collect()
        }
        _ => imu,
    };
    let r = allan::analyse(&imu, &allan::AllanOptions::default()).context("Allan analysis")?;
    let lever_arm_body_m = match a.lever_arm_body_m.as_deref() {
        None => [0.0; 3],
        Some([x, y, z]) if [x, y, z].iter().all(|v| v.is_finite()) => [*x, *y, *z],
        Some(v) => bail!("--lever-arm-body-m needs three finite values X,Y,Z in m, got {v:?}"),
    };
    let base = load::spec_sheet_params(&a.base_preset, lever_arm_body_m);
    if let Some(p) = &a.csv {
        std::fs::write(p, r.to_csv()).with_context(|| format!("writing {}", p.display()))?;
    }
    if let Some(p) = &a.svg {
        let (g, acc) = r.to_svg();
        for (suffix, text) in [("gyro", g), ("accel", acc)] {
            let f = PathBuf::from(format!("{}-{suffix}.svg", p.display()));
            std::fs::write(&f, text).with_context(|| format!("writing {}", f.display()))?;
        }
    }
    if let Some(p) = &a.out {
        r.to_config(&base).write(p).with_context(|| format!("writing {}", p.display()))?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    print!("{}", r.to_table());
    print!("\n{}", r.bias_model_text());
    println!("\nNoise block (filter config, best.toml schema):\n{}", r.noise_block_toml(&base));
    if let Some(p) = &a.out {
        println!("filter config written: {}", p.display());
        if a.lever_arm_body_m.is_none() {
            println!(
                "its lever_arm_body_m is [0, 0, 0] (a static log does not know it): give --lever-arm-body-m for \
                 `egi run --config`; `egi accuracy --noise-only` takes only the noise"
            );
        }
    }
    if let Some(p) = &a.csv {
        println!("Allan curves: {}", p.display());
    }
    Ok(())
}

#[derive(Args, Debug)]
pub struct AccuracyArgs {
    /// Navigation result (.nav, KF-GINS 11 columns); with --truth.
    #[arg(long, requires = "truth")]
    pub nav: Option<PathBuf>,
    /// Reference trajectory (.nav).
    #[arg(long, requires = "nav")]
    pub truth: Option<PathBuf>,
    /// Instead of files: simulate this scenario (e.g. tunnel), run the filter with the
    /// data-sheet configuration (or --config) and evaluate against the simulation's truth,
    /// with the error budget of each GNSS outage from the filter's own covariance.
    #[arg(long, conflicts_with = "nav")]
    pub scenario: Option<String>,
    /// With --scenario: the simulation's seed (default: the scenario's own).
    #[arg(long, requires = "scenario", conflicts_with = "seeds")]
    pub seed: Option<u64>,
    /// With --scenario: several seeds, one table row each: `1-10`, `1,4,9` or `1-3,7`.
    #[arg(long, requires = "scenario", value_name = "LIST")]
    pub seeds: Option<String>,
    /// With --scenario: also run the forward-backward smoother on each seed and check the
    /// smoothed solution in the outage (target 0.3 m).
    #[arg(long, requires = "scenario")]
    pub smoothed: bool,
    /// With --scenario: skip the error budget.
    #[arg(long, requires = "scenario")]
    pub no_budget: bool,
    /// With --scenario: shorten the simulated drive to this many seconds.
    #[arg(long, requires = "scenario", value_name = "S")]
    pub duration_s: Option<f64>,
    /// With --scenario: a filter config (best.toml) to run with.
    #[arg(long, requires = "scenario")]
    pub config: Option<PathBuf>,
    /// With --config: take only its [imu_noise] (e.g. from `egi allan --out`); lever arm and
    /// the rest stay the data sheet's with the simulation's lever arm.
    #[arg(long, requires = "config")]
    pub noise_only: bool,
    /// With --scenario: measure the IMU time offset with the eq. 1 check (`egi sync`) and use it.
    #[arg(long, requires = "scenario")]
    pub sync: bool,
    /// GNSS outage intervals START,END (s, same time base as the nav); simulated scenarios
    /// bring their own.
    #[arg(long, value_delimiter = ',', num_args = 2)]
    pub outage: Vec<f64>,
    /// b_g of eq. 15, deg/h (default: the IMU1000 data sheet's 0.005 deg/h, as the paper).
    #[arg(long, default_value_t = 0.005)]
    pub gyro_bias_deg_h: f64,
    /// Write a Markdown report (report.md) with its SVG plots into this folder (with several
    /// seeds: the first seed's plots and every seed's table).
    #[arg(long)]
    pub report: Option<PathBuf>,
    #[arg(long)]
    pub json: bool,
}

pub fn accuracy(a: AccuracyArgs) -> Result<()> {
    if !(a.gyro_bias_deg_h.is_finite() && a.gyro_bias_deg_h >= 0.0) {
        bail!("--gyro-bias-deg-h must be a finite value ≥ 0, got {}", a.gyro_bias_deg_h);
    }
    let b_g = a.gyro_bias_deg_h.to_radians() / 3600.0;
    let (nav, truth, mut outages, table): (Vec<NavState>, Vec<NavState>, Vec<[f64; 2]>, Option<SeedTable>) =
        match (&a.nav, &a.truth, &a.scenario) {
            (Some(n), Some(t), _) => {
                // the truth onto the nav's clock (the outages are given in it)
                let (nav, truth) = crate::commands::read_nav_and_reference(n, t)?;
                (nav, truth, vec![], None)
            }
            (None, None, Some(sc)) => {
                let t = scenario_table(&a, sc, b_g)?;
                let first = &t.rows[0];
                let outs = first.outages.iter().map(|o| [o.start_s, o.end_s]).collect();
                (first.navs.clone(), first.truth.clone(), outs, Some(t))
            }
            _ => bail!("egi accuracy needs --nav and --truth, or --scenario NAME"),
        };
    if !a.outage.is_empty() && table.is_some() {
        bail!("--outage is for --nav/--truth results: a simulated --scenario brings its own outages");
    }
    for w in a.outage.chunks(2) {
        if let [s, e] = w {
            outages.push([*s, *e]);
        }
    }
    let several = table.as_ref().is_some_and(|t| t.rows.len() > 1);
    let (rep, checks) = match &table {
        Some(t) => (t.rows[0].eval.clone(), t.rows[0].outages.clone()),
        None => (
            egi_runner::eval::evaluate(&nav, &truth)?,
            outages.iter().map(|iv| accuracy::outage_check(&nav, &truth, *iv, b_g)).collect::<Result<Vec<_>, _>>()?,
        ),
    };
    let cls = accuracy::classify(&rep);
    if let Some(dir) = &a.report {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let title = match (&a.scenario, &table) {
            (Some(s), Some(t)) => format!("egi accuracy: simulated `{s}`, seed {}", t.rows[0].seed),
            _ => "egi accuracy".into(),
        };
        let (mut md, plots) =
            accuracy::markdown_report(&title, &rep, &cls, &checks, &accuracy::error_series(&nav, &truth));
        if let Some(t) = &table {
            md.push_str(&format!("## Per seed\n\n```\n{}```\n\n", t.to_table()));
            for r in &t.rows {
                for (b, o) in r.budgets.iter().zip(&r.outages) {
                    md.push_str(&format!(
                        "## Error budget, seed {}\n\n```\n{}```\n\n",
                        r.seed,
                        b.to_table(Some(SeedResult::end_horizontal_m(o)))
                    ));
                }
            }
        }
        for (name, svg) in plots {
            std::fs::write(dir.join(&name), svg).with_context(|| format!("writing {}", dir.join(&name).display()))?;
        }
        std::fs::write(dir.join("report.md"), md)
            .with_context(|| format!("writing {}", dir.join("report.md").display()))?;
        eprintln!("report: {}", dir.join("report.md").display());
    }
    if a.json {
        let out = match &table {
            // the first seed's eval, class and outages as without a scenario, then every seed's
            Some(t) => serde_json::json!({
                "eval": rep, "class": cls, "outages": checks, "scenario": t.scenario, "seeds": t.rows
            }),
            None => serde_json::json!({ "eval": rep, "class": cls, "outages": checks }),
        };
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    if !several {
        print!("{}\n{}", rep.to_table(), cls.to_table(&rep));
        for c in &checks {
            print!("\n{}", c.to_table());
        }
    }
    if let Some(t) = &table {
        for r in &t.rows {
            for (k, (b, o)) in r.budgets.iter().zip(&r.outages).enumerate() {
                if several {
                    println!("seed {} outage {}: {}", r.seed, k + 1, b.statement());
                } else {
                    print!("\n{}", b.to_table(Some(SeedResult::end_horizontal_m(o))));
                }
            }
            if !several {
                for o in &r.smoothed_outages {
                    print!("\nSmoothed (forward-backward) solution:\n{}", o.to_table());
                }
            }
        }
        print!("\nPer seed ({} scenario, {}):\n{}", t.scenario, config_name(&a), t.to_table());
    }
    Ok(())
}

fn config_name(a: &AccuracyArgs) -> String {
    match (&a.config, a.noise_only) {
        (None, _) => "IMU1000 data-sheet config".into(),
        (Some(c), true) => format!("data sheet with the noise of {}", c.display()),
        (Some(c), false) => c.display().to_string(),
    }
    .to_string()
        + if a.sync { ", IMU delay from the eq. 1 check" } else { "" }
}

/// `egi accuracy --scenario`: flags → the library's per-seed run.
fn scenario_table(a: &AccuracyArgs, scenario: &str, b_g_rad_s: f64) -> Result<SeedTable> {
    let seeds = match (&a.seeds, a.seed) {
        (Some(list), _) => scenario_accuracy::parse_seeds(list).with_context(|| format!("--seeds {list:?}"))?,
        (None, Some(s)) => vec![s],
        (None, None) => vec![],
    };
    if let Some(d) = a.duration_s {
        if !(d.is_finite() && d > 0.0) {
            bail!("--duration-s must be a positive number of seconds, got {d}");
        }
    }
    let mut run = ScenarioAccuracy::new(scenario);
    run.sync = a.sync;
    run.smoothed = a.smoothed;
    run.budget = !a.no_budget;
    run.b_g_rad_s = b_g_rad_s;
    run.duration_s = a.duration_s;
    if let Some(c) = &a.config {
        let p = egi_config::FilterConfigFile::from_path(c)
            .with_context(|| format!("reading {} (--config)", c.display()))?
            .to_params()?;
        run.config = if a.noise_only { ConfigChoice::NoiseOnly(p.imu_noise) } else { ConfigChoice::Full(Box::new(p)) };
    }
    let many = seeds.len() > 1;
    let t = scenario_accuracy::run_seeds(&run, &seeds, &mut |r| {
        if let Some(ms) = r.sync_delay_ms {
            if !many {
                println!("IMU time offset from the eq. 1 check: {ms:.3} ms");
            }
        }
        if many {
            let max = r.main_outage().map(|i| r.outages[i].max_horizontal_m);
            match max {
                Some(m) => eprintln!("seed {}: max horizontal error in the outage {m:.3} m", r.seed),
                None => eprintln!("seed {}: 2D RMSE {:.3} m", r.seed, r.eval.position_2d_m.rmse),
            }
        }
    })
    .with_context(|| format!("egi accuracy --scenario {scenario}"))?;
    Ok(t)
}

#[derive(Args, Debug)]
pub struct CalibrateArgs {
    #[command(subcommand)]
    pub what: CalibrateWhat,
}

#[derive(clap::Subcommand, Debug)]
pub enum CalibrateWhat {
    /// Six-position static test: bias and scale factor per accelerometer axis.
    Accel(CalibrateAccelArgs),
    /// Rate-table runs at known rates: bias and scale factor per gyro axis.
    Gyro(CalibrateGyroArgs),
}

#[derive(Args, Debug)]
pub struct CalibrateAccelArgs {
    /// POSITION=FILE, six times: +x, -x, +y, -y, +z, -z (the axis pointing up or down), each a
    /// static KF-GINS IMU text file.
    #[arg(long = "pos", num_args = 1, required_unless_present = "simulate")]
    pub positions: Vec<String>,
    /// Instead of logs: synthesise the six positions (120 s each) from this IMU preset's error
    /// model and print the truth beside the estimate.
    #[arg(long, conflicts_with = "positions")]
    pub simulate: Option<String>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Site latitude (deg) and height (m) for normal gravity; or --g-m-s2.
    #[arg(long, default_value_t = 0.0)]
    pub lat_deg: f64,
    #[arg(long, default_value_t = 0.0)]
    pub h_m: f64,
    #[arg(long)]
    pub g_m_s2: Option<f64>,
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct CalibrateGyroArgs {
    /// AXIS:RATE_DEG_S=FILE per run (e.g. z:-100=run1.txt), the axis vertical pointing up.
    #[arg(long = "run", num_args = 1, required_unless_present = "simulate")]
    pub runs: Vec<String>,
    /// Instead of logs: synthesise runs at ±50 and ±200 °/s (60 s each) on every axis from
    /// this IMU preset's error model and print the truth beside the estimate.
    #[arg(long, conflicts_with = "runs")]
    pub simulate: Option<String>,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Site latitude (deg): Earth rate Ω·sin φ along the (upward) axis is added to the table rate.
    #[arg(long, default_value_t = 0.0)]
    pub lat_deg: f64,
    #[arg(long)]
    pub json: bool,
}

pub fn calibrate(a: CalibrateArgs) -> Result<()> {
    use egi_calib::sensor;
    match a.what {
        CalibrateWhat::Accel(c) => {
            let g = c.g_m_s2.unwrap_or_else(|| egi_kernels::earth::normal_gravity_m_s2(c.lat_deg.to_radians(), c.h_m));
            let mut logs = Vec::new();
            let mut truth = None;
            if let Some(name) = &c.simulate {
                let p =
                    egi_datasets::presets::imu_preset(name).with_context(|| format!("unknown IMU preset `{name}`"))?;
                let mut imu = sensor::SyntheticImu::new(p, c.seed);
                logs = imu.six_position_logs(g, c.lat_deg.to_radians(), 120.0);
                truth = Some(imu.truth().clone());
            }
            for p in &c.positions {
                let Some((pos, file)) = p.split_once('=') else {
                    bail!("--pos `{p}`: write POSITION=FILE, e.g. +x=xup.txt")
                };
                logs.push((sensor::Position::parse(pos)?, read_imu_text(&PathBuf::from(file))?));
            }
            let refs: Vec<(sensor::Position, &[ImuSample])> = logs.iter().map(|(p, s)| (*p, s.as_slice())).collect();
            let r = sensor::six_position(&refs, g)?;
            if c.json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                let ug = egi_datasets::presets::MICRO_G;
                println!(
                    "Six-position accelerometer calibration (g = {g:.5} m/s²)\n{:<6}{:>14}{:>14}",
                    "axis", "bias (µg)", "scale (ppm)"
                );
                for i in 0..3 {
                    print!("{:<6}{:>14.2}{:>14.2}", ["x", "y", "z"][i], r.bias_m_s2[i] / ug, r.scale[i] * 1e6);
                    if let Some(t) = &truth {
                        print!(
                            "   (synthetic truth: turn-on bias {:.2} µg, scale {:.2} ppm)",
                            t.accel_bias_m_s2[i] / ug,
                            t.accel_scale[i] * 1e6
                        );
                    }
                    println!();
                }
            }
        }
        CalibrateWhat::Gyro(c) => {
            let earth = egi_kernels::earth::WGS84_WIE_RAD_S * c.lat_deg.to_radians().sin();
            let mut logs = Vec::new();
            let mut truth = None;
            if let Some(name) = &c.simulate {
                let p =
                    egi_datasets::presets::imu_preset(name).with_context(|| format!("unknown IMU preset `{name}`"))?;
                let mut imu = sensor::SyntheticImu::new(p, c.seed);
                let rates: Vec<f64> = [-200.0f64, -50.0, 50.0, 200.0].iter().map(|r| r.to_radians()).collect();
                let lat = c.lat_deg.to_radians();
                for (ax, r, _, s) in
                    imu.rate_table_logs(&rates, egi_kernels::earth::normal_gravity_m_s2(lat, 0.0), lat, 60.0)
                {
                    logs.push((ax, r, s));
                }
                truth = Some(imu.truth().clone());
            }
            for r in &c.runs {
                let parsed = r.split_once('=').and_then(|(ar, f)| ar.split_once(':').map(|(ax, rate)| (ax, rate, f)));
                let Some((ax, rate, file)) = parsed else {
                    bail!("--run `{r}`: write AXIS:RATE_DEG_S=FILE, e.g. z:100=run.txt")
                };
                let axis = match ax {
                    "x" => 0,
                    "y" => 1,
                    "z" => 2,
                    _ => bail!("--run `{r}`: axis must be x, y or z"),
                };
                let rate: f64 = rate.parse().with_context(|| format!("--run `{r}`: rate `{rate}` is not a number"))?;
                logs.push((axis, rate.to_radians(), read_imu_text(&PathBuf::from(file))?));
            }
            let runs: Vec<sensor::RateRun> = logs
                .iter()
                .map(|(ax, w, s)| sensor::RateRun { axis: *ax, rate_rad_s: *w, earth_rate_rad_s: earth, samples: s })
                .collect();
            let r = sensor::rate_table(&runs)?;
            if c.json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                println!(
                    "Rate-table gyro calibration\n{:<6}{:>14}{:>14}{:>16}{:>6}",
                    "axis", "bias (°/h)", "scale (ppm)", "residual (°/h)", "runs"
                );
                for i in 0..3 {
                    let dh = |x: f64| x.to_degrees() * 3600.0;
                    print!(
                        "{:<6}{:>14.4}{:>14.2}{:>16.4}{:>6}",
                        ["x", "y", "z"][i],
                        dh(r.bias_rad_s[i]),
                        r.scale[i] * 1e6,
                        dh(r.residual_rms_rad_s[i]),
                        r.runs[i]
                    );
                    if let Some(t) = &truth {
                        print!(
                            "   (synthetic truth: turn-on bias {:.4} °/h, scale {:.2} ppm)",
                            dh(t.gyro_bias_rad_s[i]),
                            t.gyro_scale[i] * 1e6
                        );
                    }
                    println!();
                }
            }
        }
    }
    Ok(())
}
