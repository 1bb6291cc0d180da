//! The error-state layout, defined once: the paper's 21 states, then the fixes' own error.
//!
//! Order (fixed, mirrored in the WGSL preludes generated from these constants): δr NED (m),
//! δv NED (m/s), φ (rad, attitude error in the navigation frame), b_g (rad/s), b_a (m/s²),
//! s_g (-), s_a (-), and δm NED (m), the error of the estimate of the GNSS fixes'
//! Gauss-Markov (multipath) error. The last block is exactly zero, with no effect on the other
//! 21, unless `UpdateParams::gnss_multipath_std_scale` and `gnss_multipath_tau_s` switch it
//! on; its down component is always zero (the fixes' error is modelled horizontally).
//!
//! Convention: every error is *estimated minus true* (δx = x̂ − x). Feedback subtracts it.

/// Number of error states.
pub const N_STATES: usize = 24;
/// The paper's 21 states (position to accelerometer scale factor), the ones KF-GINS has.
pub const N_INS_STATES: usize = 21;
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
/// The GNSS fixes' Gauss-Markov error, north/east/down, metres (down always zero).
pub const MP: usize = 21;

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
    "mp_n_m",
    "mp_e_m",
    "mp_d_m",
];

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn blocks_are_contiguous_and_cover_the_state() {
        let starts = [POS, VEL, ATT, BG, BA, SG, SA, MP];
        for (i, s) in starts.iter().enumerate() {
            assert_eq!(*s, 3 * i, "block {i} starts at {s}");
        }
        assert_eq!(SA + 3, N_INS_STATES);
        assert_eq!(MP + 3, N_STATES);
        assert_eq!(N_COV_UNIQUE, 300);
    }
}
