//! Sensor records and navigation states shared by every crate (datasets produce them, filters
//! consume them). Radians and SI units inside; degrees only at the edges.

use serde::{Deserialize, Serialize};

/// One IMU increment over the interval that *ends* at `t_s` (KF-GINS convention).
/// Axes: body frame, forward-right-down.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImuSample {
    /// Time stamp of the end of the increment, GPS seconds (of week or continuous; a drive
    /// uses one consistently). For recorded data this is the *stamped* time.
    pub t_s: f64,
    /// Angle increment Δθ, rad.
    pub dtheta_rad: [f64; 3],
    /// Velocity increment Δv (specific force integrated), m/s.
    pub dvel_m_s: [f64; 3],
}

/// What time one IMU increment of a source covers: a property of the source, stated by its
/// reader (`DriveMeta::imu_increment_span`), that decides what a missing sample means.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ImuIncrementSpan {
    /// The increment covers the whole interval since the previous stamp: rates times the
    /// stamp interval (ROS `sensor_msgs/Imu`), or a logger's rates integrated on a grid. A
    /// missing sample leaves nothing out.
    #[default]
    StampInterval,
    /// The increment covers one sample interval of the sensor, at its end (the sensor's own
    /// Δθ/Δv output: NovAtel RAWIMU, KF-GINS files, increment logs, the simulator). A
    /// missing sample takes its interval's rotation and velocity change with it; the filter
    /// fills them in (`FilterCore::begin_imu`).
    SampleInterval,
}

impl ImuIncrementSpan {
    pub const ALL: [ImuIncrementSpan; 2] = [ImuIncrementSpan::StampInterval, ImuIncrementSpan::SampleInterval];
    /// The span of a name ([`ImuIncrementSpan::name`], as in files and manifests).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }
    pub fn name(self) -> &'static str {
        match self {
            ImuIncrementSpan::StampInterval => "stamp-interval",
            ImuIncrementSpan::SampleInterval => "sample-interval",
        }
    }
}

/// GNSS solution type, ordered from best to worst. The index is used for per-type R scales.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "kebab-case")]
pub enum SolutionType {
    RtkFixed = 0,
    RtkFloat = 1,
    Dgnss = 2,
    Single = 3,
}

impl SolutionType {
    pub const COUNT: usize = 4;
    pub const ALL: [SolutionType; 4] =
        [SolutionType::RtkFixed, SolutionType::RtkFloat, SolutionType::Dgnss, SolutionType::Single];
    pub fn index(self) -> usize {
        self as usize
    }
    pub fn from_index(i: usize) -> Option<Self> {
        Self::ALL.get(i).copied()
    }
    pub fn name(self) -> &'static str {
        match self {
            SolutionType::RtkFixed => "rtk-fixed",
            SolutionType::RtkFloat => "rtk-float",
            SolutionType::Dgnss => "dgnss",
            SolutionType::Single => "single",
        }
    }
}

/// A GNSS position fix of the antenna phase centre (WGS-84 geodetic).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GnssFix {
    /// GPS time of the fix, s (same time base as the IMU).
    pub t_s: f64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    /// Ellipsoidal height, m.
    pub h_m: f64,
    /// Receiver-reported standard deviation, north/east/down, m.
    pub std_ned_m: [f64; 3],
    pub solution: SolutionType,
}

/// A full navigation state (truth, reference or filter output).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NavState {
    pub t_s: f64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub h_m: f64,
    pub vel_ned_m_s: [f64; 3],
    /// Roll, pitch, yaw (ZYX Euler angles of ned_from_body), rad.
    pub rpy_rad: [f64; 3],
}
