//! egi-drive-io: drives as users have them — the built-in and simulated drives, MCAP drives,
//! KF-GINS YAMLs, NovAtel logs, ROS bags and drive manifests — loaded with what the tools need
//! besides the data (the base filter parameters a user would start from and how the filter is
//! initialised), plus drive summaries and truth interpolation.
//!
//! Never knows: how a filter runs, GPUs, tuning, the CLI.

pub mod init;
pub mod inspect;
pub mod kfgins_load;
pub mod load;
pub mod manifest;
pub mod novatel_drive;
pub mod static_learn;
pub mod truth;

pub use init::InitSpec;
