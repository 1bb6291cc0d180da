//! egi-datasets: drives in memory, readers and writers of log formats, and the simulator.
//!
//! Knows nothing about filters' internals, GPUs, tuning or the CLI.

pub mod drive;
pub mod kfgins;
pub mod mcap_drive;
pub mod presets;
pub mod recorded;
pub mod ros_bag;
pub mod sim;
pub mod timebase;

pub use drive::{Drive, DriveMeta, ReferenceImu};
pub use timebase::TimeBase;
