//! `egi`: the thin command-line front of egi-workbench. Arguments become validated configs;
//! the work lives in the library crates. Errors are reported once, here, with anyhow.

use clap::{Parser, Subcommand};

mod calib_commands;
mod commands;
mod gpu_args;
mod smooth_command;
mod tune_cluster;

#[derive(Parser, Debug)]
#[command(name = "egi", version, about = "GNSS/INS filter workbench: run, simulate, tune, evaluate")]
struct Cli {
    /// More logging (-v info, -vv debug). RUST_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    #[command(subcommand)]
    cmd: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the filter: `--kf-gins CONFIG.yaml` does what KF-GINS does with that YAML; or a
    /// drive (MCAP) with an optional tuned config.
    Run(commands::RunArgs),
    /// Compare a navigation result with a reference (paper Tables 4-6).
    Eval(commands::EvalArgs),
    /// Simulate an IMU1000/OEM7720 drive (MCAP), optionally also as a KF-GINS triplet.
    Simulate(commands::SimulateArgs),
    /// Describe a log or drive: duration, rates, gaps, outages, solution types, CRC failures.
    Inspect(commands::InspectArgs),
    /// Convert a log (NovAtel, KF-GINS YAML) into an MCAP drive.
    Convert(commands::ConvertArgs),
    /// Search noise, constraint and time-offset parameters over a drive.
    Tune(commands::TuneArgs),
    /// Export a tuned config to another filter's format.
    Export(commands::ExportArgs),
    /// Filter-steps per second on every available backend.
    Bench(commands::BenchArgs),
    /// Time-sync check (paper eq. 1): IMU delay against a reference IMU by cross-correlation.
    Sync(calib_commands::SyncArgs),
    /// Allan-variance noise identification of a static log (paper Table 2); writes a noise config.
    Allan(calib_commands::AllanArgs),
    /// Accuracy class (RMS, 95 %, max) and the GNSS-outage eq. 15 check (paper Table 6).
    Accuracy(calib_commands::AccuracyArgs),
    /// Accelerometer (six-position) or gyro (rate table) bias and scale-factor calibration.
    Calibrate(calib_commands::CalibrateArgs),
    /// Forward filter and RTS smoother over a recorded drive (post-processing).
    Smooth(smooth_command::SmoothArgs),
    /// Open a rerun recording (`--rerun OUT.rrd` of run, tune, sync) in the rerun viewer.
    View(commands::ViewArgs),
}

fn main() {
    // The Vulkan loader and Mesa complain on stderr without XDG_RUNTIME_DIR. Set it here,
    // before any thread exists (setting the environment later would race with readers).
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        // SAFETY: single-threaded at this point of main.
        unsafe { std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir()) };
    }
    // Die quietly on a closed pipe (`egi … | head`) like other command-line tools, instead of
    // panicking in println!.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let level = match cli.verbose {
        0 => "warn",
        1 => "info",
        _ => "debug",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    // colour only on a terminal: a log piped to a file gets no escape sequences
    use std::io::IsTerminal as _;
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    let r = match cli.cmd {
        Command::Run(a) => commands::run(a),
        Command::Eval(a) => commands::eval(a),
        Command::Simulate(a) => commands::simulate(a),
        Command::Inspect(a) => commands::inspect(a),
        Command::Convert(a) => commands::convert(a),
        Command::Tune(a) => commands::tune(a),
        Command::Export(a) => commands::export(a),
        Command::Bench(a) => commands::bench(a),
        Command::Sync(a) => calib_commands::sync(a),
        Command::Allan(a) => calib_commands::allan(a),
        Command::Accuracy(a) => calib_commands::accuracy(a),
        Command::Calibrate(a) => calib_commands::calibrate(a),
        Command::Smooth(a) => smooth_command::smooth_cmd(a),
        Command::View(a) => commands::view(a),
    };
    if let Err(e) = r {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
