//! One function per command: what `egi run`, `egi tune`, `egi smooth` and `egi sync` put in
//! their recording.

use std::path::Path;

use egi_calib::sync::SyncResult;
use egi_datasets::Drive;
use egi_kernels::NavState;
use egi_runner::replay::Replay;
use egi_tuner::output::Leaderboard;
use egi_tuner::space::SearchSpace;

use crate::view::Layout;
use crate::{RecordingSummary, RrdWriter, VizError};

/// What `egi tune --rerun` draws of a sweep besides its replays: every candidate's score over
/// the searched parameters (the host's `TuneOutcome` holds all four).
#[derive(Clone, Copy, Debug)]
pub struct TuneLandscape<'a> {
    /// Every candidate, as written to `leaderboard.json`.
    pub leaderboard: &'a Leaderboard,
    /// The space that was searched (maps leaderboard rows back to parameters).
    pub space: &'a SearchSpace,
    /// The sweep's τ estimate, ms.
    pub tau_ms: Option<f64>,
    /// The drive's true IMU delay where it is known (simulated drives), ms.
    pub true_delay_ms: Option<f64>,
}

/// `egi tune --rerun`: the drive, the replayed best candidates (rank 1 with errors, NIS and
/// IMU errors; the others as tracks), the base config's track last, and the landscape.
pub fn record_tune(
    path: &Path,
    drive: &Drive,
    landscape: &TuneLandscape<'_>,
    replays: &[Replay],
    summary_md: &str,
) -> Result<RecordingSummary, VizError> {
    let parameters: Vec<String> = landscape
        .space
        .params()
        .iter()
        .enumerate()
        .filter(|(_, p)| p.is_free())
        .map(|(j, p)| landscape.leaderboard.parameters.get(j).cloned().unwrap_or_else(|| p.id.name().to_string()))
        .collect();
    let mut w = RrdWriter::create(path, Layout::Tune { parameters })?;
    w.log_drive(drive)?;
    for (i, r) in replays.iter().enumerate() {
        w.log_replay(i + 1, r)?;
    }
    w.log_landscape(landscape.leaderboard, landscape.space, landscape.tau_ms, landscape.true_delay_ms)?;
    w.log_summary(summary_md)?;
    w.finish()
}

/// `egi run --rerun`: the drive and the one run.
pub fn record_run(path: &Path, drive: &Drive, replay: &Replay, summary_md: &str) -> Result<RecordingSummary, VizError> {
    let mut w = RrdWriter::create(path, Layout::Run)?;
    w.log_drive(drive)?;
    w.log_replay(1, replay)?;
    w.log_summary(summary_md)?;
    w.finish()
}

/// `egi smooth --rerun`: the drive, the forward and the smoothed pass (`passes`, forward
/// first: tracks, errors with their ±3σ) and the GNSS outages. `outages` are drawn where the
/// drive's metadata has none (a recording: its GNSS gaps), along the smoothed track when the
/// drive has no reference.
pub fn record_smooth(
    path: &Path,
    drive: &Drive,
    passes: &[Replay; 2],
    outages: &[[f64; 2]],
    summary_md: &str,
) -> Result<RecordingSummary, VizError> {
    let mut w = RrdWriter::create(path, Layout::Smooth)?;
    w.log_drive(drive)?;
    for (name, r) in crate::paths::SMOOTH_PASSES.iter().zip(passes) {
        w.log_pass(name, r)?;
    }
    if drive.meta.gnss_outages_s.is_empty() || drive.truth.is_empty() {
        let track: Vec<NavState> = if drive.truth.is_empty() {
            passes[1].samples.iter().map(|s| s.nav).collect()
        } else {
            drive.truth.clone()
        };
        w.log_outages(&track, outages)?;
    }
    w.log_summary(summary_md)?;
    w.finish()
}

/// `egi sync --rerun`: the correlation curve and its peak.
pub fn record_sync(path: &Path, sync: &SyncResult, summary_md: &str) -> Result<RecordingSummary, VizError> {
    let mut w = RrdWriter::create(path, Layout::Sync)?;
    w.log_sync(sync)?;
    w.log_summary(summary_md)?;
    w.finish()
}
