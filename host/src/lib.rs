//! egi-host: runs filters over drives — the CPU reference backend (rayon), the wgpu batch
//! backends (hardware GPU and lavapipe), evaluation against truth, and the pipelines the CLI
//! calls. The tuner sees only its `Backend` trait.

pub mod bench;
pub mod calib;
pub mod cpu;
pub mod cpu_batched;
pub mod eval;
pub mod export;
pub mod gpu;
pub mod gpu_backend;
pub mod inspect;
pub mod kfgins_run;
pub mod load;
pub mod manifest;
pub mod novatel_drive;
pub mod outage;
pub mod replay;
pub mod run;
pub mod smooth;
pub mod truth;
pub mod tune;
