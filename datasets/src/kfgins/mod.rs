//! KF-GINS formats and configuration (the KF-GINS drop-in of issue 2, the readers and writers
//! of issue 3). Formats are documented in `docs/kf-gins.md` and in each submodule.
//!
//! - Readers ([`read_imu`], [`read_imu_columns`], [`read_gnss`], [`read_gnss_posvel`],
//!   [`read_nav`]): whole file at once, parsed in parallel chunks; [`ReadMode::Strict`] (first
//!   bad line is an error naming file and line) or [`ReadMode::Lenient`] (bad lines skipped and
//!   listed with reasons in [`ReadReport::skipped`]). `#` comment lines and blank lines are not
//!   data. Time stamps must increase strictly; a lenient read keeps the longest strictly
//!   increasing subsequence of them and reports the rest.
//! - Writers of the input files ([`write_imu`], [`write_gnss`], [`write_nav`]): shortest exact
//!   numbers, bit-for-bit round trip. [`write_nav_in`] writes each time as GPS week and seconds
//!   of week in a [`crate::TimeBase`]; [`read_nav_timed`] reads a `.nav` with its time base.
//! - Streaming writers of KF-GINS's three output files ([`KfGinsOutputs`], [`NavResultWriter`],
//!   [`ImuErrWriter`], [`StdWriter`]), SI in, KF-GINS units out.
//! - [`KfGinsConfig`]: the YAML, its conversions to [`egi_kernels::InitialState`] and
//!   [`egi_kernels::ImuNoise`], and a writer; [`KfGinsConfig::read_inputs`] reads the files it
//!   names; [`write_drive`] writes a [`crate::Drive`] as KF-GINS files plus a ready YAML.

mod config;
mod drive_io;
mod error;
mod fmt;
mod gnss;
mod imu;
mod nav;
mod output;
mod text;
mod writeutil;

#[cfg(test)]
mod tests;

pub use config::{KfGinsConfig, KfGinsImuNoise, KfGinsPaths};
pub use drive_io::{
    write_drive, KfGinsDriveFiles, KfGinsInputs, DRIVE_GNSS_FILE, DRIVE_IMU_FILE, DRIVE_TRUTH_FILE, DRIVE_YAML_FILE,
};
pub use error::{KfGinsError, LineError};
pub use gnss::{read_gnss, read_gnss_posvel, write_gnss, GnssPosVel};
pub use imu::{read_imu, read_imu_columns, write_imu};
pub use nav::{read_nav, read_nav_timed, write_nav, write_nav_in, NavRead};
pub use output::{
    ImuErrWriter, KfGinsOutputs, NavResultWriter, StdWriter, DECIMALS, IMU_ERR_FILE, LATLON_DECIMALS, NAV_RESULT_FILE,
    STD_FILE,
};
pub use text::{ReadMode, ReadReport, SkippedLine};
