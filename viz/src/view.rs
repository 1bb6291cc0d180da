//! The blueprint (viewer layout) of each recording, and starting the viewer.

use std::path::Path;
use std::process::Command;

use rerun::blueprint::components::PanelState;
use rerun::blueprint::{
    Blueprint, BlueprintPanel, ContainerLike, Grid, Horizontal, MapView, SelectionPanel, Spatial2DView, Spatial3DView,
    Tabs, TextDocumentView, TimePanel, TimeSeriesView, Vertical,
};

use crate::paths::*;
use crate::VizError;

/// Which command wrote the recording (decides the layout).
#[derive(Clone, Debug, PartialEq)]
pub enum Layout {
    /// `egi run`: trajectories, errors, NIS, IMU errors.
    Run,
    /// `egi tune`: as `Run`, plus the tuning landscape, one 2D view per free parameter.
    Tune { parameters: Vec<String> },
    /// `egi smooth`: the forward and the smoothed pass, their errors side by side per axis.
    Smooth,
    /// `egi sync`: the correlation curve.
    Sync,
}

fn series(name: &str, origin: &str) -> ContainerLike {
    TimeSeriesView::new(name).with_origin(origin).into()
}

/// The layout: trajectories (ENU 3D and map) on the left, the time series in tabs on the right.
pub fn blueprint(layout: Layout) -> Blueprint {
    if layout == Layout::Sync {
        return Blueprint::new(Vertical::new([
            Spatial2DView::new("time sync: correlation vs lag (ms)").with_origin("sync").into(),
            TextDocumentView::new("summary").with_origin(SUMMARY).into(),
        ]));
    }
    // the top view gets a near-square pane: rerun's 2D view fits the data's width
    let left: ContainerLike = Spatial2DView::new("trajectories, top view (east, north; m)").with_origin(TOP).into();
    if layout == Layout::Smooth {
        let grid = |name: &str, q: &str, axes: [&str; 3]| -> ContainerLike {
            let views: Vec<ContainerLike> = axes
                .iter()
                .map(|a| series(&format!("{a}: forward, smoothed ±3σ"), &format!("errors/{q}/{a}")))
                .collect();
            Vertical::new(views).with_name(name).into()
        };
        let tabs = vec![
            grid("position error (m)", "position", POSITION_AXES),
            grid("velocity error (m/s)", "velocity", POSITION_AXES),
            grid("attitude error (deg)", "attitude", ATTITUDE_AXES),
            series("GNSS outages", GNSS_OUTAGE_FLAG),
            Spatial3DView::new("trajectories, local ENU 3D (m)").with_origin(WORLD).into(),
            MapView::new("map (needs tile access)").with_origin("map").into(),
            TextDocumentView::new("summary").with_origin(SUMMARY).into(),
        ];
        return Blueprint::new(Horizontal::new([left, Tabs::new(tabs).into()]).with_column_shares([0.5, 0.5]))
            .with_blueprint_panel(BlueprintPanel::from_state(PanelState::Collapsed))
            .with_selection_panel(SelectionPanel::from_state(PanelState::Collapsed))
            .with_time_panel(TimePanel::new().with_state(PanelState::Collapsed));
    }
    let mut tabs = vec![
        series("position error (m) ±3σ", "errors/position"),
        series("velocity error (m/s) ±3σ", "errors/velocity"),
        series("attitude error (deg) ±3σ", "errors/attitude"),
        series("NIS with 95 % χ² bounds", "nis"),
        series("GNSS outages", GNSS_OUTAGE_FLAG),
        series("IMU errors (estimate vs true)", "imu"),
        Spatial3DView::new("trajectories, local ENU 3D (m)").with_origin(WORLD).into(),
        MapView::new("map (needs tile access)").with_origin("map").into(),
    ];
    if let Layout::Tune { parameters } = &layout {
        let views: Vec<ContainerLike> = parameters
            .iter()
            .map(|p| Spatial2DView::new(format!("score vs {p}")).with_origin(landscape(p)).into())
            .collect();
        tabs.insert(0, Grid::new(views).with_name("tuning landscape").into());
        tabs.push(series("score per candidate", TUNING_SCORE));
    }
    tabs.push(TextDocumentView::new("summary").with_origin(SUMMARY).into());
    Blueprint::new(Horizontal::new([left, Tabs::new(tabs).into()]).with_column_shares([0.5, 0.5]))
        .with_blueprint_panel(BlueprintPanel::from_state(PanelState::Collapsed))
        .with_selection_panel(SelectionPanel::from_state(PanelState::Collapsed))
        .with_time_panel(TimePanel::new().with_state(PanelState::Collapsed))
}

/// Where the viewer binary is looked for: `egi_rerun` (the CLI passes `$EGI_RERUN`), else
/// `rerun` in the directories of `path` (the CLI passes `$PATH`). The library does not read
/// the environment itself.
pub fn find_viewer(egi_rerun: Option<&std::ffi::OsStr>, path: Option<&std::ffi::OsStr>) -> Option<std::path::PathBuf> {
    if let Some(p) = egi_rerun {
        let p = std::path::PathBuf::from(p);
        return p.is_file().then_some(p);
    }
    std::env::split_paths(path?).map(|d| d.join("rerun")).find(|p| p.is_file())
}

/// How to get the viewer (printed when it is missing).
pub const VIEWER_HINT: &str = "the rerun viewer was not found (set EGI_RERUN or put `rerun` on the PATH); install it with `pip install rerun-sdk==0.36.3` (the version this workbench writes), which ships the `rerun` command";

/// Start the viewer `viewer` (from [`find_viewer`]; None: not found) on `rrd` and wait for
/// it to exit.
pub fn open_viewer(viewer: Option<&Path>, rrd: &Path, extra_args: &[String]) -> Result<(), VizError> {
    if !rrd.is_file() {
        return Err(VizError::Viewer(format!("{}: no such recording", rrd.display())));
    }
    let viewer = viewer.ok_or_else(|| VizError::Viewer(VIEWER_HINT.to_string()))?;
    let status = Command::new(viewer)
        .arg(rrd)
        .args(extra_args)
        .status()
        .map_err(|e| VizError::Viewer(format!("starting {}: {e}", viewer.display())))?;
    if !status.success() {
        return Err(VizError::Viewer(format!("{} exited with {status}", viewer.display())));
    }
    Ok(())
}
