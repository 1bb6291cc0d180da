//! egi-viz: the only crate that knows rerun. It turns what the host computed — drives, replays
//! of the best candidates, leaderboards, time-sync curves — into a `.rrd` recording with a
//! blueprint, and starts the viewer. It never runs a filter and never reads a drive file.
//!
//! Decimation (so an hour of 200 Hz stays responsive): the host replays at ≤ 10 Hz
//! ([`REPLAY_RATE_HZ`]); time series are thinned by striding to at most
//! [`MAX_SERIES_POINTS`] points and each 3D/map track to at most [`MAX_TRACK_VERTICES`]
//! vertices; every NIS value and every GNSS fix is kept up to [`MAX_SERIES_POINTS`].

pub mod chi2;
pub mod paths;
pub mod read;
pub mod record;
pub mod view;

use std::path::{Path, PathBuf};

use egi_calib::sync::SyncResult;
use egi_datasets::Drive;
use egi_kernels::earth::ned_offset_m;
use egi_kernels::filter_core::GnssVerdict;
use egi_kernels::{NavState, SolutionType};
use egi_runner::replay::{Replay, UpdateKind};
use egi_tuner::output::Leaderboard;
use egi_tuner::space::{Range, SearchSpace};
use rerun::{Color, RecordingStream, TimeColumn};

use crate::paths::*;

/// Replay rate the host is asked for (samples per second of drive).
pub const REPLAY_RATE_HZ: f64 = 10.0;
/// Largest number of points logged per time series.
pub const MAX_SERIES_POINTS: usize = 20_000;
/// Largest number of vertices per drawn track (ENU line strip or map line string).
pub const MAX_TRACK_VERTICES: usize = 5_000;

const DEG: f64 = std::f64::consts::PI / 180.0;
/// Width of a landscape plot in its normalised units (height 1): fills a grid cell better.
const LANDSCAPE_WIDTH: f64 = 1.6;

#[derive(Debug, thiserror::Error)]
pub enum VizError {
    #[error("rerun recording {path}: {message}")]
    Rerun { path: PathBuf, message: String },
    #[error("reading recording {path}: {message}")]
    Read { path: PathBuf, message: String },
    #[error("{0}")]
    Viewer(String),
}

/// The colour of a solution type (fixed green, float yellow, DGNSS orange, single red).
pub fn solution_color(s: SolutionType) -> Color {
    match s {
        SolutionType::RtkFixed => Color::from_rgb(60, 200, 80),
        SolutionType::RtkFloat => Color::from_rgb(230, 210, 40),
        SolutionType::Dgnss => Color::from_rgb(240, 140, 30),
        SolutionType::Single => Color::from_rgb(230, 50, 50),
    }
}

/// Track colours: the reference white, best #1 orange, the others blues.
fn candidate_color(rank: usize) -> Color {
    const C: [(u8, u8, u8); 6] =
        [(255, 120, 0), (70, 150, 255), (120, 190, 255), (90, 110, 220), (160, 130, 255), (100, 220, 230)];
    let (r, g, b) = C[(rank.max(1) - 1) % C.len()];
    Color::from_rgb(r, g, b)
}

/// Per-axis colours (north/x red, east/y green, down/z blue): the line and its pale σ band.
fn axis_colors(k: usize) -> (Color, Color) {
    match k {
        0 => (Color::from_rgb(240, 90, 60), Color::from_rgb(150, 95, 85)),
        1 => (Color::from_rgb(80, 210, 110), Color::from_rgb(90, 140, 100)),
        _ => (Color::from_rgb(80, 150, 250), Color::from_rgb(90, 115, 160)),
    }
}

/// Indices that keep at most `max` of `n` items, evenly spread, first and last included.
pub fn stride_indices(n: usize, max: usize) -> Vec<usize> {
    if n <= max {
        return (0..n).collect();
    }
    if max < 2 {
        return (0..max).collect();
    }
    let step = (n - 1) as f64 / (max - 1) as f64;
    let mut v: Vec<usize> = (0..max).map(|k| ((k as f64 * step).round() as usize).min(n - 1)).collect();
    v.dedup();
    v
}

/// The marks of the GNSS judgment's verdicts on the GNSS NIS plot: verdict, entity part
/// (`nis/gnss/{part}`), label, colour. Accepted fixes are the plain NIS points.
pub fn gnss_verdict_marks() -> [(GnssVerdict, &'static str, &'static str, Color); 4] {
    [
        (
            GnssVerdict::DownWeighted,
            "downweighted",
            "GNSS down-weighted by the judgment",
            Color::from_rgb(240, 160, 30),
        ),
        (GnssVerdict::WayBack, "way_back", "GNSS taken on the judgment's way back", Color::from_rgb(150, 70, 200)),
        (GnssVerdict::Excluded, "excluded", "GNSS excluded by the judgment", Color::from_rgb(220, 40, 40)),
        (
            GnssVerdict::FaultTrack,
            "fault_track",
            "GNSS excluded on the judgment's fault track (a step in the fixes)",
            Color::from_rgb(120, 20, 20),
        ),
    ]
}

/// What a finished recording holds (for the CLI's summary line and the tests).
#[derive(Clone, Debug, Default)]
pub struct RecordingSummary {
    pub path: PathBuf,
    /// Entity path and number of rows logged to it (rows = time points, or 1 for static data).
    pub entities: Vec<(String, usize)>,
}

/// A recording being written to a `.rrd` file.
pub struct RrdWriter {
    rec: RecordingStream,
    path: PathBuf,
    origin: Option<(f64, f64, f64)>,
    summary: RecordingSummary,
}

fn rerr(path: &Path) -> impl Fn(rerun::RecordingStreamError) -> VizError + '_ {
    move |e| VizError::Rerun { path: path.to_path_buf(), message: e.to_string() }
}

impl RrdWriter {
    /// Create `path` (overwritten) and send the workbench's blueprint (`view::blueprint`).
    pub fn create(path: &Path, blueprint: view::Layout) -> Result<Self, VizError> {
        let rec = rerun::RecordingStreamBuilder::new("egi-workbench").save(path).map_err(rerr(path))?;
        view::blueprint(blueprint).send(&rec, rerun::blueprint::BlueprintActivation::default()).map_err(rerr(path))?;
        rec.log_static(WORLD, &rerun::ViewCoordinates::RIGHT_HAND_Z_UP()).map_err(rerr(path))?;
        let mut w = RrdWriter {
            rec,
            path: path.to_path_buf(),
            origin: None,
            summary: RecordingSummary { path: path.to_path_buf(), entities: vec![] },
        };
        w.note(WORLD, 1);
        Ok(w)
    }

    fn note(&mut self, entity: &str, rows: usize) {
        self.summary.entities.push((entity.to_string(), rows));
    }

    fn err(&self) -> impl Fn(rerun::RecordingStreamError) -> VizError + '_ {
        rerr(&self.path)
    }

    /// ENU coordinates of a position relative to the recording's origin (set on first use).
    fn enu(&mut self, lat_rad: f64, lon_rad: f64, h_m: f64) -> [f32; 3] {
        let (la, lo, h) = *self.origin.get_or_insert((lat_rad, lon_rad, h_m));
        let d = ned_offset_m(la, lo, h, lat_rad, lon_rad, h_m);
        [d.y as f32, d.x as f32, -d.z as f32]
    }

    /// A time series: `values[i]` at GPS time `t_s[i]`, thinned to [`MAX_SERIES_POINTS`].
    fn series(&mut self, entity: &str, t_s: &[f64], values: &[f64]) -> Result<(), VizError> {
        let keep: Vec<usize> =
            stride_indices(t_s.len(), MAX_SERIES_POINTS).into_iter().filter(|&i| values[i].is_finite()).collect();
        if keep.is_empty() {
            return Ok(());
        }
        let times = TimeColumn::new_duration_secs(TIMELINE_GPS, keep.iter().map(|&i| t_s[i]));
        let cols = rerun::Scalars::new(keep.iter().map(|&i| values[i]))
            .columns_of_unit_batches()
            .map_err(|e| VizError::Rerun { path: self.path.clone(), message: e.to_string() })?;
        self.rec.send_columns(entity, [times], cols).map_err(self.err())?;
        self.note(entity, keep.len());
        Ok(())
    }

    fn style_line(&mut self, entity: &str, name: &str, color: Color, width: f32) -> Result<(), VizError> {
        self.rec
            .log_static(entity, &rerun::SeriesLines::new().with_names([name]).with_colors([color]).with_widths([width]))
            .map_err(self.err())
    }

    fn style_points(&mut self, entity: &str, name: &str, color: Color, size: f32) -> Result<(), VizError> {
        self.rec
            .log_static(
                entity,
                &rerun::SeriesPoints::new().with_names([name]).with_colors([color]).with_marker_sizes([size]),
            )
            .map_err(self.err())
    }

    /// A track in ENU (3D and top-down) and on the map, thinned to [`MAX_TRACK_VERTICES`].
    fn track(
        &mut self,
        world: &str,
        map: &str,
        label: &str,
        navs: &[(f64, f64, f64)],
        color: Color,
        radius_ui: f32,
        draw_order: f32,
    ) -> Result<(), VizError> {
        // a diverged replay ends in non-finite states: draw what is finite
        let finite: Vec<(f64, f64, f64)> =
            navs.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite() && p.2.is_finite()).collect();
        let navs = &finite[..];
        let keep = stride_indices(navs.len(), MAX_TRACK_VERTICES);
        if keep.is_empty() {
            return Ok(());
        }
        let enu: Vec<[f32; 3]> = keep.iter().map(|&i| self.enu(navs[i].0, navs[i].1, navs[i].2)).collect();
        let top: Vec<[f32; 2]> = enu.iter().map(|p| [p[0], -p[1]]).collect();
        self.rec
            .log_static(
                world,
                &rerun::LineStrips3D::new([enu])
                    .with_colors([color])
                    .with_radii([rerun::Radius::new_ui_points(radius_ui)])
                    .with_labels([label])
                    .with_show_labels(false),
            )
            .map_err(self.err())?;
        self.note(world, 1);
        // the top view mirrors the world tree: world/X → top/X (paths.rs)
        let top_path = format!("{TOP}{}", world.strip_prefix(WORLD).unwrap_or(world));
        self.rec
            .log_static(
                top_path.as_str(),
                &rerun::LineStrips2D::new([top])
                    .with_colors([color])
                    .with_radii([rerun::Radius::new_ui_points(radius_ui)])
                    .with_labels([label])
                    .with_show_labels(false)
                    .with_draw_order(draw_order),
            )
            .map_err(self.err())?;
        self.note(&top_path, 1);
        let ll = rerun::components::GeoLineString::from_iter(keep.iter().map(|&i| (navs[i].0 / DEG, navs[i].1 / DEG)));
        self.rec
            .log_static(
                map,
                &rerun::GeoLineStrings::from_lat_lon([ll])
                    .with_colors([color])
                    .with_radii([rerun::Radius::new_ui_points(radius_ui)]),
            )
            .map_err(self.err())?;
        self.note(map, 1);
        Ok(())
    }

    /// The drive: reference trajectory (truth), GNSS fixes coloured by solution type, GNSS
    /// outage intervals (the reference during them, in magenta), and — on simulated drives —
    /// the true IMU biases and scale factors.
    pub fn log_drive(&mut self, drive: &Drive) -> Result<(), VizError> {
        let truth: &[NavState] = &drive.truth;
        if let Some(t) = truth.first() {
            self.origin.get_or_insert((t.lat_rad, t.lon_rad, t.h_m));
        } else if let Some(g) = drive.gnss.first() {
            self.origin.get_or_insert((g.lat_rad, g.lon_rad, g.h_m));
        }
        if !truth.is_empty() {
            let pts: Vec<_> = truth.iter().map(|n| (n.lat_rad, n.lon_rad, n.h_m)).collect();
            self.track(WORLD_REFERENCE, MAP_REFERENCE, "reference", &pts, Color::from_rgb(235, 235, 235), 2.5, 20.0)?;
        }
        for s in SolutionType::ALL {
            let fixes: Vec<_> = drive.gnss.iter().filter(|f| f.solution == s).collect();
            if fixes.is_empty() {
                continue;
            }
            let keep = stride_indices(fixes.len(), MAX_SERIES_POINTS);
            let name = SOLUTION_NAMES[s.index()];
            let enu: Vec<[f32; 3]> =
                keep.iter().map(|&i| self.enu(fixes[i].lat_rad, fixes[i].lon_rad, fixes[i].h_m)).collect();
            let (we, me) = (world_gnss(name), map_gnss(name));
            let top: Vec<[f32; 2]> = enu.iter().map(|p| [p[0], -p[1]]).collect();
            self.rec
                .log_static(
                    we.as_str(),
                    &rerun::Points3D::new(enu)
                        .with_colors([solution_color(s)])
                        .with_radii([rerun::Radius::new_ui_points(2.5)]),
                )
                .map_err(self.err())?;
            self.note(&we, keep.len());
            let te = top_gnss(name);
            self.rec
                .log_static(
                    te.as_str(),
                    &rerun::Points2D::new(top)
                        .with_colors([solution_color(s)])
                        .with_radii([rerun::Radius::new_ui_points(2.0)])
                        .with_draw_order(10.0),
                )
                .map_err(self.err())?;
            self.note(&te, keep.len());
            self.rec
                .log_static(
                    me.as_str(),
                    &rerun::GeoPoints::from_lat_lon(
                        keep.iter().map(|&i| (fixes[i].lat_rad / DEG, fixes[i].lon_rad / DEG)),
                    )
                    .with_colors([solution_color(s)])
                    .with_radii([rerun::Radius::new_ui_points(3.0)]),
                )
                .map_err(self.err())?;
            self.note(&me, keep.len());
        }
        // outages: the reference during each interval
        if !truth.is_empty() {
            self.log_outages(truth, &drive.meta.gnss_outages_s)?;
        }
        // true IMU errors (simulated drives): total bias at the start and at the end, scale at the start
        if let Some(sim) = drive.meta.sim.as_deref() {
            let e = &sim.imu_errors;
            let (t0, t1) = match (drive.imu.first(), drive.imu.last()) {
                (Some(a), Some(b)) => (a.t_s, b.t_s),
                _ => return Ok(()),
            };
            let gb0: [f64; 3] = std::array::from_fn(|i| e.gyro_turn_on_bias_rad_s[i] + e.gyro_bias_initial_rad_s[i]);
            let ab0: [f64; 3] = std::array::from_fn(|i| e.accel_turn_on_bias_m_s2[i] + e.accel_bias_initial_m_s2[i]);
            let white = Color::from_rgb(235, 235, 235);
            for k in 0..3 {
                let ax = BODY_AXES[k];
                for (group, start, end, unit) in [
                    ("gyro_bias", gb0[k] / DEG * 3600.0, Some(e.gyro_bias_final_rad_s[k] / DEG * 3600.0), "deg/h"),
                    ("accel_bias", ab0[k] / 1e-5, Some(e.accel_bias_final_m_s2[k] / 1e-5), "mGal"),
                    ("gyro_scale", e.gyro_scale_initial[k] * 1e6, None, "ppm"),
                    ("accel_scale", e.accel_scale_initial[k] * 1e6, None, "ppm"),
                ] {
                    let ent = imu_series(group, ax, "true");
                    self.style_points(&ent, &format!("true {group} {ax} ({unit})"), white, 6.0)?;
                    match end {
                        Some(v1) => self.series(&ent, &[t0, t1], &[start, v1])?,
                        None => self.series(&ent, &[t0], &[start])?,
                    }
                }
            }
        }
        Ok(())
    }

    /// GNSS outage intervals: `track` (the reference, or an estimated trajectory where there is
    /// none) during each, in magenta, in ENU, top-down and on the map, and a 0/1 step on the
    /// timeline.
    pub fn log_outages(&mut self, track: &[NavState], outages: &[[f64; 2]]) -> Result<(), VizError> {
        if !outages.is_empty() {
            let mut strips = Vec::new();
            let mut geo = Vec::new();
            for [a, b] in outages {
                let seg: Vec<&NavState> = track.iter().filter(|n| n.t_s >= *a && n.t_s <= *b).collect();
                let keep = stride_indices(seg.len(), 1000);
                if keep.len() < 2 {
                    continue;
                }
                strips.push(
                    keep.iter().map(|&i| self.enu(seg[i].lat_rad, seg[i].lon_rad, seg[i].h_m)).collect::<Vec<_>>(),
                );
                geo.push(rerun::components::GeoLineString::from_iter(
                    keep.iter().map(|&i| (seg[i].lat_rad / DEG, seg[i].lon_rad / DEG)),
                ));
            }
            let magenta = Color::from_rgb(230, 40, 220);
            let labels: Vec<String> = outages.iter().map(|[a, b]| format!("GNSS outage {:.0} s", b - a)).collect();
            let n = strips.len();
            let top: Vec<Vec<[f32; 2]>> = strips.iter().map(|st| st.iter().map(|p| [p[0], -p[1]]).collect()).collect();
            self.rec
                .log_static(
                    TOP_OUTAGES,
                    &rerun::LineStrips2D::new(top)
                        .with_colors([magenta])
                        .with_radii([rerun::Radius::new_ui_points(5.0)])
                        .with_labels(labels.clone())
                        .with_draw_order(15.0),
                )
                .map_err(self.err())?;
            self.rec
                .log_static(
                    WORLD_OUTAGES,
                    &rerun::LineStrips3D::new(strips)
                        .with_colors([magenta])
                        .with_radii([rerun::Radius::new_ui_points(4.0)])
                        .with_labels(labels),
                )
                .map_err(self.err())?;
            self.note(WORLD_OUTAGES, n);
            self.rec
                .log_static(
                    MAP_OUTAGES,
                    &rerun::GeoLineStrings::from_lat_lon(geo)
                        .with_colors([magenta])
                        .with_radii([rerun::Radius::new_ui_points(5.0)]),
                )
                .map_err(self.err())?;
            self.note(MAP_OUTAGES, n);
            // the intervals on the timeline: a 0/1 step per outage
            let (mut t, mut v) = (Vec::new(), Vec::new());
            for [a, b] in outages {
                t.extend([a - 1e-3, *a, *b, b + 1e-3]);
                v.extend([0.0, 1.0, 1.0, 0.0]);
            }
            self.style_line(GNSS_OUTAGE_FLAG, "GNSS outage (1 = no fixes)", magenta, 2.0)?;
            self.series(GNSS_OUTAGE_FLAG, &t, &v)?;
        }
        Ok(())
    }

    /// One replayed candidate (rank 1 = the best). Every rank draws its track; rank 1 also
    /// draws its errors with the filter's own ±3σ, its NIS with the two-sided 95 % χ² bounds,
    /// and its estimated biases and scale factors.
    pub fn log_replay(&mut self, rank: usize, r: &Replay) -> Result<(), VizError> {
        let pts: Vec<_> = r.samples.iter().map(|s| (s.nav.lat_rad, s.nav.lon_rad, s.nav.h_m)).collect();
        // best #1 drawn on top, thicker
        self.track(
            &world_candidate(rank),
            &map_candidate(rank),
            &r.label,
            &pts,
            candidate_color(rank),
            if rank == 1 { 2.0 } else { 1.2 },
            40.0 - rank as f32,
        )?;
        if rank != 1 {
            return Ok(());
        }
        let t: Vec<f64> = r.samples.iter().map(|s| s.nav.t_s).collect();
        let with: Vec<usize> = (0..r.samples.len()).filter(|&i| r.samples[i].errors.is_some()).collect();
        let te: Vec<f64> = with.iter().map(|&i| t[i]).collect();
        type Pick = fn(&egi_runner::replay::ReplaySample) -> ([f64; 3], [f64; 3]);
        let quantities: [(&str, &str, f64, [&str; 3], Pick); 3] = [
            ("position", "m", 1.0, POSITION_AXES, |s| (s.errors.unwrap().pos_ned_m, s.pos_std_ned_m)),
            ("velocity", "m/s", 1.0, POSITION_AXES, |s| (s.errors.unwrap().vel_ned_m_s, s.vel_std_ned_m_s)),
            ("attitude", "deg", 1.0 / DEG, ATTITUDE_AXES, |s| (s.errors.unwrap().rpy_rad, s.rpy_std_rad)),
        ];
        if !with.is_empty() {
            for (q, unit, scale, axes, pick) in quantities {
                for k in 0..3 {
                    let e: Vec<f64> = with.iter().map(|&i| pick(&r.samples[i]).0[k] * scale).collect();
                    let s3: Vec<f64> = with.iter().map(|&i| 3.0 * pick(&r.samples[i]).1[k] * scale).collect();
                    let neg: Vec<f64> = s3.iter().map(|v| -v).collect();
                    let base = error_series(q, axes[k], "error");
                    let (strong, pale) = axis_colors(k);
                    self.style_line(&base, &format!("{} error ({unit})", axes[k]), strong, 1.5)?;
                    self.series(&base, &te, &e)?;
                    let p = error_series(q, axes[k], "plus_3sigma");
                    self.style_line(&p, &format!("{} +3σ", axes[k]), pale, 1.0)?;
                    self.series(&p, &te, &s3)?;
                    let m = error_series(q, axes[k], "minus_3sigma");
                    self.style_line(&m, &format!("{} −3σ", axes[k]), pale, 1.0)?;
                    self.series(&m, &te, &neg)?;
                }
            }
        }
        for kind in UpdateKind::ALL {
            let ev: Vec<_> = r.nis.iter().filter(|e| e.kind == kind).collect();
            if ev.is_empty() {
                continue;
            }
            let tn: Vec<f64> = ev.iter().map(|e| e.t_s).collect();
            let v: Vec<f64> = ev.iter().map(|e| e.nis).collect();
            let ent = nis_series(kind.name(), "nis");
            self.style_points(&ent, &format!("{} NIS (χ², {} dof)", kind.name(), kind.dim()), candidate_color(1), 2.0)?;
            self.series(&ent, &tn, &v)?;
            if kind == UpdateKind::Gnss {
                // the GNSS judgment's marks over the NIS of every fix it judged
                for (verdict, part, name, color) in gnss_verdict_marks() {
                    let (tm, vm): (Vec<f64>, Vec<f64>) =
                        ev.iter().filter(|e| e.verdict == verdict).map(|e| (e.t_s, e.nis)).unzip();
                    if tm.is_empty() {
                        continue;
                    }
                    let e = nis_series(kind.name(), part);
                    self.style_points(&e, name, color, 4.0)?;
                    self.series(&e, &tm, &vm)?;
                }
            }
            let (lo, hi) = (chi2::chi2_quantile(0.025, kind.dim()), chi2::chi2_quantile(0.975, kind.dim()));
            let ends = [tn[0], tn[tn.len() - 1]];
            let red = Color::from_rgb(220, 60, 60);
            for (part, q, name) in [("chi2_lower", lo, "χ² 2.5 %"), ("chi2_upper", hi, "χ² 97.5 %")] {
                let e = nis_series(kind.name(), part);
                self.style_line(&e, name, red, 1.0)?;
                self.series(&e, &ends, &[q, q])?;
            }
        }
        let groups: [(&str, &str, f64, fn(&egi_runner::replay::ReplaySample) -> [f64; 3]); 4] = [
            ("gyro_bias", "deg/h", 3600.0 / DEG, |s| s.gyro_bias_rad_s),
            ("accel_bias", "mGal", 1e5, |s| s.accel_bias_m_s2),
            ("gyro_scale", "ppm", 1e6, |s| s.gyro_scale),
            ("accel_scale", "ppm", 1e6, |s| s.accel_scale),
        ];
        for (g, unit, scale, pick) in groups {
            for k in 0..3 {
                let v: Vec<f64> = r.samples.iter().map(|s| pick(s)[k] * scale).collect();
                let ent = imu_series(g, BODY_AXES[k], "estimate");
                self.style_line(&ent, &format!("{g} {} ({unit})", BODY_AXES[k]), axis_colors(k).0, 1.5)?;
                self.series(&ent, &t, &v)?;
            }
        }
        Ok(())
    }

    /// One pass of `egi smooth` (`pass` in [`SMOOTH_PASSES`]): its track, and its errors
    /// against truth with its own ±3σ, next to the other pass's (one plot per axis).
    pub fn log_pass(&mut self, pass: &str, r: &Replay) -> Result<(), VizError> {
        let smoothed = pass == SMOOTH_PASSES[1];
        let (strong, pale) = if smoothed {
            (Color::from_rgb(60, 170, 255), Color::from_rgb(70, 110, 150))
        } else {
            (Color::from_rgb(255, 120, 0), Color::from_rgb(150, 100, 60))
        };
        let pts: Vec<_> = r.samples.iter().map(|s| (s.nav.lat_rad, s.nav.lon_rad, s.nav.h_m)).collect();
        let (w, m) = (world_pass(pass), map_pass(pass));
        self.track(
            &w,
            &m,
            &r.label,
            &pts,
            strong,
            if smoothed { 2.0 } else { 1.5 },
            if smoothed { 40.0 } else { 39.0 },
        )?;
        let with: Vec<&egi_runner::replay::ReplaySample> = r.samples.iter().filter(|s| s.errors.is_some()).collect();
        if with.is_empty() {
            return Ok(());
        }
        let te: Vec<f64> = with.iter().map(|s| s.nav.t_s).collect();
        type Pick = fn(&egi_runner::replay::ReplaySample) -> ([f64; 3], [f64; 3]);
        let quantities: [(&str, &str, f64, [&str; 3], Pick); 3] = [
            ("position", "m", 1.0, POSITION_AXES, |s| (s.errors.unwrap().pos_ned_m, s.pos_std_ned_m)),
            ("velocity", "m/s", 1.0, POSITION_AXES, |s| (s.errors.unwrap().vel_ned_m_s, s.vel_std_ned_m_s)),
            ("attitude", "deg", 1.0 / DEG, ATTITUDE_AXES, |s| (s.errors.unwrap().rpy_rad, s.rpy_std_rad)),
        ];
        for (q, unit, scale, axes, pick) in quantities {
            for k in 0..3 {
                let e: Vec<f64> = with.iter().map(|s| pick(s).0[k] * scale).collect();
                let s3: Vec<f64> = with.iter().map(|s| 3.0 * pick(s).1[k] * scale).collect();
                let neg: Vec<f64> = s3.iter().map(|v| -v).collect();
                let base = pass_error_series(q, axes[k], pass, "error");
                self.style_line(&base, &format!("{pass} {} error ({unit})", axes[k]), strong, 1.5)?;
                self.series(&base, &te, &e)?;
                for (part, sign, v) in [("plus_3sigma", "+", &s3), ("minus_3sigma", "−", &neg)] {
                    let ent = pass_error_series(q, axes[k], pass, part);
                    self.style_line(&ent, &format!("{pass} {sign}3σ"), pale, 1.0)?;
                    self.series(&ent, &te, v)?;
                }
            }
        }
        Ok(())
    }

    /// The tuning landscape: the score of every finished candidate against each free
    /// parameter. Rerun's 2D view has equal axis scales, so both axes are normalised: x is the
    /// parameter's position within its search bounds (the tuner's own coordinate; log-scale
    /// parameters are log-spaced), labelled with the bounds' values; y is the score from the
    /// best (bottom) to the 90th percentile (top; worse scores are clipped at the top edge).
    /// Each point's label (on hover) holds its value and score; the best candidate is white.
    pub fn log_landscape(
        &mut self,
        lb: &Leaderboard,
        space: &SearchSpace,
        tau_ms: Option<f64>,
        true_tau_ms: Option<f64>,
    ) -> Result<(), VizError> {
        let finished: Vec<_> =
            lb.entries.iter().filter(|e| e.score.is_some_and(f64::is_finite) && !e.diverged).collect();
        if finished.is_empty() {
            return Ok(());
        }
        let mut sorted: Vec<f64> = finished.iter().map(|e| e.score.unwrap()).collect();
        sorted.sort_by(f64::total_cmp);
        let smin = sorted[0];
        let s90 = sorted[((sorted.len() - 1) as f64 * 0.9).round() as usize];
        let span = if s90 > smin { s90 - smin } else { 1.0 };
        for (j, spec) in space.params().iter().enumerate() {
            let Range::Free { min, max, .. } = spec.range else { continue };
            let name = lb.parameters.get(j).cloned().unwrap_or_else(|| spec.id.name().to_string());
            let mut pts = Vec::new();
            let mut colors = Vec::new();
            let mut labels = Vec::new();
            let mut radii = Vec::new();
            for e in &finished {
                let Some((_, v)) = e.params.get(j) else { continue };
                let Some(u) = spec.encode(*v) else { continue };
                let sc = e.score.unwrap();
                let norm = ((sc - smin) / span).clamp(0.0, 1.0);
                // rerun's 2D y axis points down: the best score at the bottom
                pts.push([(LANDSCAPE_WIDTH * u) as f32, (1.0 - norm) as f32]);
                let best = Some(e.id) == lb.best_id;
                colors.push(if best {
                    Color::from_rgb(255, 255, 255)
                } else {
                    Color::from_rgb(
                        (255.0 * (1.0 - norm)) as u8,
                        (120.0 * (1.0 - norm) + 100.0 * norm) as u8,
                        (255.0 * norm) as u8,
                    )
                });
                radii.push(rerun::Radius::new_ui_points(if best { 5.0 } else { 2.5 }));
                labels.push(format!("{name} = {v:.6}, score {sc:.6} (candidate {})", e.id));
            }
            let ent = landscape(&name);
            let n = pts.len();
            self.rec
                .log_static(
                    ent.as_str(),
                    &rerun::Points2D::new(pts)
                        .with_colors(colors)
                        .with_radii(radii)
                        .with_labels(labels)
                        .with_show_labels(false),
                )
                .map_err(self.err())?;
            self.note(&ent, n);
            // the axes: bounds under the baseline, the score range on the left
            let grey = Color::from_rgb(170, 170, 170);
            self.rec
                .log_static(
                    format!("{ent}/axes"),
                    &rerun::Points2D::new([[0.0f32, 1.1], [LANDSCAPE_WIDTH as f32, 1.1], [-0.12, 1.0], [-0.12, 0.0]])
                        .with_colors([grey])
                        .with_radii([rerun::Radius::new_ui_points(1.0)])
                        .with_labels([
                            format!("{min:.3}"),
                            format!("{max:.3}"),
                            format!("{smin:.4}"),
                            format!("{s90:.4}"),
                        ]),
                )
                .map_err(self.err())?;
        }
        let mut by_id: Vec<_> = finished.iter().map(|e| (e.id, e.score.unwrap())).collect();
        by_id.sort_by_key(|x| x.0);
        let ids = TimeColumn::new_sequence(TIMELINE_CANDIDATE, by_id.iter().map(|x| x.0 as i64));
        self.style_points(TUNING_SCORE, &format!("score ({})", lb.objective), candidate_color(2), 2.0)?;
        let cols = rerun::Scalars::new(by_id.iter().map(|x| x.1))
            .columns_of_unit_batches()
            .map_err(|e| VizError::Rerun { path: self.path.clone(), message: e.to_string() })?;
        self.rec.send_columns(TUNING_SCORE, [ids], cols).map_err(self.err())?;
        self.note(TUNING_SCORE, by_id.len());
        if let Some(tau) = tau_ms {
            let text = match true_tau_ms {
                Some(t) => {
                    format!("recovered IMU time offset τ = {tau:.3} ms (true {t:.3} ms, error {:+.3} ms)", tau - t)
                }
                None => format!("recovered IMU time offset τ = {tau:.3} ms"),
            };
            self.rec.log_static(TUNING_TAU, &rerun::TextDocument::new(text)).map_err(self.err())?;
            self.note(TUNING_TAU, 1);
        }
        Ok(())
    }

    /// The time-sync correlation curve (Figure 4 of the paper) and its peak.
    pub fn log_sync(&mut self, r: &SyncResult) -> Result<(), VizError> {
        let pts: Vec<[f32; 2]> = r
            .lags_ms
            .iter()
            .zip(&r.corr)
            .filter(|(l, c)| l.is_finite() && c.is_finite())
            .map(|(l, c)| [*l as f32, *c as f32])
            .collect();
        let n = pts.len();
        self.rec
            .log_static(
                SYNC_CORRELATION,
                &rerun::LineStrips2D::new([pts])
                    .with_colors([candidate_color(2)])
                    .with_labels(["normalised cross-correlation vs lag (ms)"]),
            )
            .map_err(self.err())?;
        self.note(SYNC_CORRELATION, n);
        self.rec
            .log_static(
                SYNC_PEAK,
                &rerun::Points2D::new([[r.delay_ms as f32, r.peak_corr as f32]])
                    .with_colors([candidate_color(1)])
                    .with_radii([rerun::Radius::new_ui_points(5.0)])
                    .with_labels([format!("delay {:.3} ± {:.3} ms", r.delay_ms, r.delay_std_ms)]),
            )
            .map_err(self.err())?;
        self.note(SYNC_PEAK, 1);
        Ok(())
    }

    /// A Markdown summary shown beside the views.
    pub fn log_summary(&mut self, markdown: &str) -> Result<(), VizError> {
        self.rec.log_static(SUMMARY, &rerun::TextDocument::from_markdown(markdown)).map_err(self.err())?;
        self.note(SUMMARY, 1);
        Ok(())
    }

    /// Flush and close the file.
    pub fn finish(self) -> Result<RecordingSummary, VizError> {
        self.rec.flush_blocking().map_err(|e| VizError::Rerun { path: self.path.clone(), message: e.to_string() })?;
        drop(self.rec);
        Ok(self.summary)
    }
}
