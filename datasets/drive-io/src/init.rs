//! How a drive's filter is initialised: the description a loader attaches to a drive
//! (`host/runner`'s `PreparedDrive::new` carries it out).

use egi_kernels::align::{self, FineAlignConfig};
use egi_kernels::InitialState;

/// How the filter is initialised.
#[derive(Clone, Debug, PartialEq)]
pub enum InitSpec {
    /// An explicit initial state (KF-GINS `initpos`/`initvel`/`initatt` …).
    Explicit(InitialState),
    /// Coarse + fine alignment on the drive's static start.
    StaticAlignment(FineAlignConfig),
    /// From GNSS course, for drives that start moving.
    InMotion { min_speed_m_s: f64 },
    /// Static alignment if the drive starts static, else in-motion.
    Auto(FineAlignConfig),
    /// Chosen from the IMU and the drive, for recordings whose attitude nobody gives: static
    /// gyrocompassing (coarse + fine) when the IMU's gyro bias σ resolves earth rate (heading σ
    /// below `GYROCOMPASS_MAX_HEADING_STD_RAD`) and the drive starts static; otherwise roll and
    /// pitch by levelling the static start and heading from the GNSS course once the vehicle
    /// moves straight (`align::level_then_course_alignment`). The note says which and why.
    Choose { fine: FineAlignConfig, course: align::CourseAlignConfig, allow_gyrocompass: bool },
}

impl InitSpec {
    /// The alignment of recorded drives: chosen from the IMU, with the default settings.
    pub fn recorded() -> Self {
        InitSpec::Choose {
            fine: FineAlignConfig::default(),
            course: align::CourseAlignConfig::default(),
            allow_gyrocompass: true,
        }
    }
}
