//! The in-memory drive: what every reader produces and every filter run consumes.

use egi_kernels::{GnssFix, ImuNoise, ImuSample, NavState};
use serde::{Deserialize, Serialize};

/// A second IMU on the same body (the reference IMU of the time-sync check).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ReferenceImu {
    pub preset: String,
    pub rate_hz: f64,
    /// Correctly stamped increments.
    pub samples: Vec<ImuSample>,
}

/// What the simulator knows and a real log may not: the true offsets and models.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DriveMeta {
    /// Scenario name (or the source file for real logs).
    pub scenario: String,
    pub seed: Option<u64>,
    pub imu_preset: Option<String>,
    pub imu_rate_hz: f64,
    /// Constant MCU stamping latency: stamped = true + delay (s). `None` for real logs.
    pub true_imu_delay_s: Option<f64>,
    /// True antenna lever arm, body frame, m.
    pub lever_arm_body_m: Option<[f64; 3]>,
    /// The IMU noise model the data was simulated with, in filter units (the "oracle").
    pub true_imu_noise: Option<ImuNoise>,
    /// GNSS outage intervals [start, end] in s (no fixes, PPS lost).
    pub gnss_outages_s: Vec<[f64; 2]>,
    /// Free-form provenance (file names, hashes, tool version).
    pub notes: Vec<String>,
    /// True IMU mounting: vehicle_from_body roll, pitch, yaw, rad (`FilterParams::vehicle_from_body_rpy_rad`).
    #[serde(default)]
    pub true_vehicle_from_body_rpy_rad: Option<[f64; 3]>,
    /// Simulated drives: the full simulation record (models, drawn errors, timelines).
    #[serde(default)]
    pub sim: Option<Box<crate::sim::SimInfo>>,
    /// The clock of the drive's times, as its readers found it; `None` where they could not
    /// tell (simulated drives, MCAP drives from before this field): [`Drive::time_base`]
    /// then decides by magnitude.
    #[serde(default)]
    pub time_base: Option<crate::TimeBase>,
    /// What one IMU increment covers, as the reader knows its source: one sample interval
    /// (the sensor's own increments: a dropped sample is filled in by the filter) or the
    /// interval since the previous stamp (rates times the interval). Files from before this
    /// field read as the stamp interval (nothing is filled in).
    #[serde(default)]
    pub imu_increment_span: egi_kernels::ImuIncrementSpan,
}

/// One drive. IMU sample times are the *stamped* times; `imu_true_t_s`, when present, holds
/// the true time of each sample (same length as `imu`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Drive {
    pub imu: Vec<ImuSample>,
    pub imu_true_t_s: Option<Vec<f64>>,
    pub gnss: Vec<GnssFix>,
    /// Truth at the IMU rate (or whatever rate the reference has), ordered by time.
    pub truth: Vec<NavState>,
    pub reference_imu: Option<ReferenceImu>,
    pub meta: DriveMeta,
}

impl Drive {
    /// The first time stamp of the drive (IMU, else GNSS, else truth).
    pub fn first_time_s(&self) -> Option<f64> {
        self.imu
            .first()
            .map(|s| s.t_s)
            .or_else(|| self.gnss.first().map(|f| f.t_s))
            .or_else(|| self.truth.first().map(|n| n.t_s))
    }

    /// The clock of the drive's times: `meta.time_base` when its readers recorded it, else by
    /// the magnitude of its first time ([`crate::TimeBase::from_magnitude`]: below 604 800 s
    /// seconds of an unknown week, else absolute GPS seconds).
    pub fn time_base(&self) -> crate::TimeBase {
        self.meta.time_base.unwrap_or_else(|| match self.first_time_s() {
            Some(t) => crate::TimeBase::from_magnitude(t),
            None => crate::TimeBase::UNKNOWN_WEEK,
        })
    }
}
