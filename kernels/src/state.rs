//! The 21-element error-state layout, defined once.
//!
//! Order (fixed, mirrored in `wgsl/state.wgsl`): δr NED (m), δv NED (m/s), φ (rad, attitude
//! error in the navigation frame), b_g (rad/s), b_a (m/s²), s_g (-), s_a (-).
//!
//! Convention: every error is *estimated minus true* (δx = x̂ − x). Feedback subtracts it.

/// Number of error states.
pub const N_STATES: usize = 21;
/// Position error, north/east/down, metres.
pub const POS: usize = 0;
/// Velocity error, north/east/down, m/s.
pub const VEL: usize = 3;
/// Attitude error φ (navigation frame), rad: ned_from_body_est = (I − φ×)·ned_from_body_true.
pub const ATT: usize = 6;
/// Gyro bias, rad/s, body axes.
pub const BG: usize = 9;
/// Accelerometer bias, m/s², body axes.
pub const BA: usize = 12;
/// Gyro scale factor, dimensionless (1e-6 = 1 ppm).
pub const SG: usize = 15;
/// Accelerometer scale factor, dimensionless.
pub const SA: usize = 18;

/// Number of unique entries of the symmetric covariance (upper triangle with diagonal).
pub const N_COV_UNIQUE: usize = N_STATES * (N_STATES + 1) / 2;

/// Human-readable name of each error state, for reports and error messages.
pub const STATE_NAMES: [&str; N_STATES] = [
    "dr_n_m",
    "dr_e_m",
    "dr_d_m",
    "dv_n_m_s",
    "dv_e_m_s",
    "dv_d_m_s",
    "phi_n_rad",
    "phi_e_rad",
    "phi_d_rad",
    "bg_x_rad_s",
    "bg_y_rad_s",
    "bg_z_rad_s",
    "ba_x_m_s2",
    "ba_y_m_s2",
    "ba_z_m_s2",
    "sg_x",
    "sg_y",
    "sg_z",
    "sa_x",
    "sa_y",
    "sa_z",
];

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn blocks_are_contiguous_and_cover_the_state() {
        let starts = [POS, VEL, ATT, BG, BA, SG, SA];
        for (i, s) in starts.iter().enumerate() {
            assert_eq!(*s, 3 * i, "block {i} starts at {s}");
        }
        assert_eq!(SA + 3, N_STATES);
        assert_eq!(N_COV_UNIQUE, 231);
    }
}
