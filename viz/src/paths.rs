//! Every entity path the workbench writes, in one place (the test that decodes a recording and
//! the blueprint use the same functions).

/// The timeline every time-series entity is logged on: GPS time, seconds of the GPS week (the
/// drive's own time base), as a rerun duration.
pub const TIMELINE_GPS: &str = "gps_time";
/// The sequence timeline of the tuning landscape: one tick per candidate id.
pub const TIMELINE_CANDIDATE: &str = "candidate";

/// The local ENU frame (origin: the first reference or GNSS position); x east, y north, z up.
pub const WORLD: &str = "world";
pub const WORLD_REFERENCE: &str = "world/reference";
/// The same tracks seen from above (2D: x east, y = −north so that rerun's y-down 2D view
/// reads north-up), m.
pub const TOP: &str = "top";
pub const TOP_REFERENCE: &str = "top/reference";
pub const TOP_OUTAGES: &str = "top/gnss_outages";
pub const WORLD_OUTAGES: &str = "world/gnss_outages";
pub const MAP_REFERENCE: &str = "map/reference";
pub const MAP_OUTAGES: &str = "map/gnss_outages";
/// 1 during a GNSS outage, 0 outside, on the GPS timeline.
pub const GNSS_OUTAGE_FLAG: &str = "gnss_outage";
pub const SUMMARY: &str = "summary";
pub const TUNING_SCORE: &str = "tuning/score";
pub const TUNING_TAU: &str = "tuning/tau_ms";
pub const SYNC_CORRELATION: &str = "sync/correlation";
pub const SYNC_PEAK: &str = "sync/peak";

/// `world/candidates/best_1`, … (rank from 1).
pub fn world_candidate(rank: usize) -> String {
    format!("world/candidates/best_{rank}")
}
pub fn top_candidate(rank: usize) -> String {
    format!("top/candidates/best_{rank}")
}
pub fn map_candidate(rank: usize) -> String {
    format!("map/candidates/best_{rank}")
}
/// GNSS fixes of one solution type (`rtk_fixed`, `rtk_float`, `dgnss`, `single`).
pub fn world_gnss(solution: &str) -> String {
    format!("world/gnss/{solution}")
}
pub fn top_gnss(solution: &str) -> String {
    format!("top/gnss/{solution}")
}
pub fn map_gnss(solution: &str) -> String {
    format!("map/gnss/{solution}")
}
/// `errors/{position,velocity,attitude}/{axis}/{error,plus_3sigma,minus_3sigma}`.
pub fn error_series(quantity: &str, axis: &str, part: &str) -> String {
    format!("errors/{quantity}/{axis}/{part}")
}
/// The two passes of `egi smooth`: `forward`, `smoothed`.
pub const SMOOTH_PASSES: [&str; 2] = ["forward", "smoothed"];
/// `world/passes/{forward,smoothed}` (and `top/…`): a pass's track.
pub fn world_pass(pass: &str) -> String {
    format!("world/passes/{pass}")
}
pub fn top_pass(pass: &str) -> String {
    format!("top/passes/{pass}")
}
pub fn map_pass(pass: &str) -> String {
    format!("map/passes/{pass}")
}
/// `errors/{position,velocity,attitude}/{axis}/{forward,smoothed}/{error,plus_3sigma,minus_3sigma}`.
pub fn pass_error_series(quantity: &str, axis: &str, pass: &str, part: &str) -> String {
    format!("errors/{quantity}/{axis}/{pass}/{part}")
}
/// `nis/{gnss,zupt,nhc,zihr}/{nis,chi2_lower,chi2_upper}`.
pub fn nis_series(kind: &str, part: &str) -> String {
    format!("nis/{kind}/{part}")
}
/// `imu/{gyro_bias,accel_bias,gyro_scale,accel_scale}/{x,y,z}/{estimate,true}`.
pub fn imu_series(group: &str, axis: &str, part: &str) -> String {
    format!("imu/{group}/{axis}/{part}")
}
/// `tuning/landscape/{parameter}`: score against the parameter.
pub fn landscape(parameter: &str) -> String {
    format!("tuning/landscape/{parameter}")
}

pub const POSITION_AXES: [&str; 3] = ["north", "east", "down"];
pub const ATTITUDE_AXES: [&str; 3] = ["roll", "pitch", "yaw"];
pub const BODY_AXES: [&str; 3] = ["x", "y", "z"];
pub const SOLUTION_NAMES: [&str; 4] = ["rtk_fixed", "rtk_float", "dgnss", "single"];
