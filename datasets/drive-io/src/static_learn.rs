//! Static-detector thresholds learned from the drive itself: the IMU statistics the detector
//! uses (σ of the specific-force norm, mean angular-rate norm, over windows of
//! `static_detect.window_s`), measured over the drive's static start, times a margin.
//!
//! A car's engine shakes its IMU at a stop (idle vibration), well above the data-sheet
//! thresholds of a quiet IMU on a table; the drive's own static start (the alignment window)
//! shows how much. The start is where the GNSS says the vehicle stands: from the first IMU
//! sample until a few seconds before the first fix that lies beyond five reported σ (at least
//! 0.5 m) from the first fix. Learned values only ever raise the configured thresholds (a quiet
//! IMU keeps them) and stay below caps above which a moving car can look static.
//! docs/simulator.md ("Static thresholds learned from the drive") says more.

use std::str::FromStr;

use egi_datasets::Drive;
use egi_kernels::earth::ned_offset_m;
use egi_kernels::params::{StaticDetect, DEG};
use egi_kernels::ImuSample;
use serde::{Deserialize, Serialize};

/// Where the static detector's thresholds come from (manifest key `static_detect.thresholds`,
/// `egi run --static-thresholds`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ThresholdMode {
    /// The configured values as they are.
    Fixed,
    /// Learned from the static start; a drive without one is an error.
    Learned,
    /// Learned where the drive starts static, the configured values otherwise (the default).
    #[default]
    Auto,
}

impl FromStr for ThresholdMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "fixed" => Ok(ThresholdMode::Fixed),
            "learned" => Ok(ThresholdMode::Learned),
            "auto" => Ok(ThresholdMode::Auto),
            _ => Err(format!("static thresholds {s:?}: expected \"fixed\", \"learned\" or \"auto\"")),
        }
    }
}

/// Margin over the median statistic of the static start's windows.
pub const LEARN_MARGIN: f64 = 1.05;
/// Margin of the alignment's end test over the largest statistic of the static start.
pub const ALIGN_MARGIN: f64 = 1.2;
/// Caps of learned thresholds: a car driving on a smooth road shows about these.
pub const ACCEL_STD_CAP_M_S2: f64 = 0.3;
pub const GYRO_MEAN_CAP_RAD_S: f64 = 2.0 * DEG;
/// The static start must hold this many detector windows.
pub const MIN_WINDOWS: f64 = 3.0;
/// Seconds left out before the first fix that moved (the vehicle started before it).
const END_MARGIN_S: f64 = 3.0;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LearnError {
    #[error("static thresholds \"learned\": {0}")]
    NoStaticStart(String),
    #[error(
        "static thresholds \"learned\": the static start ({t0:.1}-{t1:.1} s) is not quiet enough: σ|f| {accel:.3} m/s², mean |ω| {gyro_deg:.2} °/s, ×{LEARN_MARGIN} above the caps {ACCEL_STD_CAP_M_S2} m/s², {cap_deg} °/s (does the vehicle stand there?)",
        cap_deg = GYRO_MEAN_CAP_RAD_S / DEG
    )]
    NotQuiet { t0: f64, t1: f64, accel: f64, gyro_deg: f64 },
}

/// What was learned, and the thresholds before and after.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LearnedStatic {
    /// The static start the statistics come from, s.
    pub span_s: [f64; 2],
    pub windows: usize,
    /// The median σ of the specific-force norm and mean angular-rate norm over its windows.
    pub accel_std_m_s2: f64,
    pub gyro_mean_rad_s: f64,
    pub before: StaticDetect,
    pub after: StaticDetect,
}

impl LearnedStatic {
    /// One line for the run's output.
    pub fn describe(&self) -> String {
        format!(
            "static thresholds learned over the static start {:.1}-{:.1} s ({} windows of {} s): median σ|f| {:.4} m/s², median mean |ω| {:.3} °/s; thresholds {:.4} → {:.4} m/s², {:.3} → {:.3} °/s",
            self.span_s[0],
            self.span_s[1],
            self.windows,
            self.before.window_s,
            self.accel_std_m_s2,
            self.gyro_mean_rad_s / DEG,
            self.before.accel_std_max_m_s2,
            self.after.accel_std_max_m_s2,
            self.before.gyro_mean_max_rad_s / DEG,
            self.after.gyro_mean_max_rad_s / DEG
        )
    }
}

/// The drive's static start, from its GNSS: [first IMU sample, a few seconds before the first
/// fix beyond max(0.5 m, 5σ) of the first fix], or why there is none.
pub fn static_start_span(drive: &Drive) -> Result<[f64; 2], String> {
    let t_imu = drive.imu.first().map(|s| s.t_s).ok_or("the drive has no IMU samples")?;
    let first = drive.gnss.first().ok_or("the drive has no GNSS fix to tell a static start by")?;
    if first.t_s > t_imu + 5.0 {
        return Err(format!("the first fix comes {:.1} s after the IMU's start", first.t_s - t_imu));
    }
    let sigma_h = |f: &egi_kernels::GnssFix| f.std_ned_m[0].hypot(f.std_ned_m[1]);
    let moved = drive.gnss.iter().find(|f| {
        let d = ned_offset_m(first.lat_rad, first.lon_rad, first.h_m, f.lat_rad, f.lon_rad, f.h_m);
        d.x.hypot(d.y) > (5.0 * sigma_h(first).max(sigma_h(f))).max(0.5)
    });
    let t_last_imu = drive.imu[drive.imu.len() - 1].t_s;
    let end = moved.map(|f| f.t_s).unwrap_or(t_last_imu).min(t_last_imu) - END_MARGIN_S;
    Ok([t_imu, end])
}

/// The detector's statistics over the half-overlapping windows of a static start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StartStatistics {
    pub span_s: [f64; 2],
    pub windows: usize,
    /// Median and largest σ of the specific-force norm, m/s².
    pub accel_std_median_m_s2: f64,
    pub accel_std_max_m_s2: f64,
    /// Median and largest mean angular-rate norm, rad/s.
    pub gyro_mean_median_rad_s: f64,
    pub gyro_mean_max_rad_s: f64,
}

/// The detector's statistics over half-overlapping windows of `window_s` over the drive's
/// static start. Rates are increment / the run's mean interval, as the detector's.
pub fn static_start_statistics(drive: &Drive, window_s: f64) -> Result<StartStatistics, LearnError> {
    let span = static_start_span(drive).map_err(LearnError::NoStaticStart)?;
    if span[1] - span[0] < MIN_WINDOWS * window_s {
        return Err(LearnError::NoStaticStart(format!(
            "the static start lasts {:.1} s, fewer than {MIN_WINDOWS} detector windows of {window_s} s (the drive starts moving)",
            (span[1] - span[0]).max(0.0)
        )));
    }
    let imu = &drive.imu;
    let a = imu.partition_point(|s| s.t_s <= span[0]);
    let b = imu.partition_point(|s| s.t_s <= span[1]);
    let samples: &[ImuSample] = &imu[a..b];
    let t_prev = imu[a.saturating_sub(1)].t_s.min(imu[a].t_s);
    let dt = (samples[samples.len() - 1].t_s - t_prev) / samples.len() as f64;
    let per = ((window_s / dt).round() as usize).max(2);
    let (mut acc, mut gyr) = (Vec::new(), Vec::new());
    let mut start = 0;
    while start + per <= samples.len() {
        let win = &samples[start..start + per];
        let f: Vec<f64> = win.iter().map(|s| nalgebra::Vector3::from(s.dvel_m_s).norm() / dt).collect();
        let mean = f.iter().sum::<f64>() / per as f64;
        let var = f.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / per as f64;
        acc.push(var.sqrt());
        gyr.push(win.iter().map(|s| nalgebra::Vector3::from(s.dtheta_rad).norm() / dt).sum::<f64>() / per as f64);
        start += per.div_ceil(2);
    }
    acc.sort_by(f64::total_cmp);
    gyr.sort_by(f64::total_cmp);
    let n = acc.len();
    Ok(StartStatistics {
        span_s: span,
        windows: n,
        accel_std_median_m_s2: acc[n / 2],
        accel_std_max_m_s2: acc[n - 1],
        gyro_mean_median_rad_s: gyr[n / 2],
        gyro_mean_max_rad_s: gyr[n - 1],
    })
}

/// Learn the thresholds over the drive's static start: [`LEARN_MARGIN`] × the median window
/// statistic (a door slammed or a passenger getting in at the start does not move it), never
/// below the configured value, refused above the caps.
pub fn learn_static_thresholds(drive: &Drive, configured: &StaticDetect) -> Result<LearnedStatic, LearnError> {
    let st = static_start_statistics(drive, configured.window_s)?;
    let (accel, gyro) = (st.accel_std_median_m_s2, st.gyro_mean_median_rad_s);
    let (acc_t, gyr_t) = (LEARN_MARGIN * accel, LEARN_MARGIN * gyro);
    if acc_t > ACCEL_STD_CAP_M_S2 || gyr_t > GYRO_MEAN_CAP_RAD_S {
        return Err(LearnError::NotQuiet { t0: st.span_s[0], t1: st.span_s[1], accel, gyro_deg: gyro / DEG });
    }
    let mut after = *configured;
    after.accel_std_max_m_s2 = configured.accel_std_max_m_s2.max(acc_t);
    after.gyro_mean_max_rad_s = configured.gyro_mean_max_rad_s.max(gyr_t);
    Ok(LearnedStatic {
        span_s: st.span_s,
        windows: st.windows,
        accel_std_m_s2: accel,
        gyro_mean_rad_s: gyro,
        before: *configured,
        after,
    })
}

/// The thresholds the static alignment ends its static period by: the configured ones, raised
/// to [`ALIGN_MARGIN`] × the *largest* window statistic of the drive's own static start (capped)
/// so that the engine's vibration does not end the alignment in its first window. Unlike the
/// run's detector (many decisions, where a stop taken at speed is costly), the alignment
/// decides once, and ending it early costs the heading. A quiet start changes nothing.
pub fn alignment_thresholds(drive: &Drive, configured: &StaticDetect) -> StaticDetect {
    let mut sd = *configured;
    if let Ok(st) = static_start_statistics(drive, configured.window_s) {
        let acc = (ALIGN_MARGIN * st.accel_std_max_m_s2).min(ACCEL_STD_CAP_M_S2);
        let gyr = (ALIGN_MARGIN * st.gyro_mean_max_rad_s).min(GYRO_MEAN_CAP_RAD_S);
        sd.accel_std_max_m_s2 = sd.accel_std_max_m_s2.max(acc);
        sd.gyro_mean_max_rad_s = sd.gyro_mean_max_rad_s.max(gyr);
    }
    sd
}

/// Apply `mode` to `sd` for `drive`: the learned thresholds (said in the log), or the configured
/// ones. `Auto` falls back to the configured values, saying why; `Learned` fails instead.
pub fn apply_threshold_mode(
    drive: &Drive,
    sd: &mut StaticDetect,
    mode: ThresholdMode,
) -> Result<Option<LearnedStatic>, LearnError> {
    if mode == ThresholdMode::Fixed {
        return Ok(None);
    }
    match learn_static_thresholds(drive, sd) {
        Ok(l) => {
            tracing::info!("{}", l.describe());
            sd.accel_std_max_m_s2 = l.after.accel_std_max_m_s2;
            sd.gyro_mean_max_rad_s = l.after.gyro_mean_max_rad_s;
            Ok(Some(l))
        }
        Err(e) if mode == ThresholdMode::Auto => {
            tracing::info!("static thresholds as configured ({e})");
            Ok(None)
        }
        Err(e) => Err(e),
    }
}
