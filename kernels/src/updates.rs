//! Measurement models, one function per update of the paper, each returning (H, z, R-diagonal)
//! for `ekf::joseph_update`. z is always "INS-predicted minus measured" (δx = x̂ − x).

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::earth;
use crate::mech::NavNominal;
use crate::rot::{euler_from_quat, skew, wrap_pi};
use crate::state::*;

pub type H1 = SMatrix<f64, 1, N_STATES>;
pub type H2 = SMatrix<f64, 2, N_STATES>;
pub type H3 = SMatrix<f64, 3, N_STATES>;

/// Antenna position predicted by the INS: IMU position + ned_from_body · lever arm.
pub fn antenna_position(nav: &NavNominal, lever_arm_body_m: &Vector3<f64>) -> (f64, f64, f64) {
    let l_n = nav.ned_from_body * lever_arm_body_m;
    earth::geodetic_plus_ned(nav.lat_rad, nav.lon_rad, nav.h_m, &l_n)
}

/// CUPT, paper eq. 9-11: z = r_INS,antenna − r_GNSS (NED, m); H = [I 0 A 0] with
/// A = ((ned_from_body · l^b)×); R = diag(σ²) with σ the reported σ × scale.
pub fn cupt_eq9_11(
    nav: &NavNominal,
    lever_arm_body_m: &Vector3<f64>,
    gnss_lat_rad: f64,
    gnss_lon_rad: f64,
    gnss_h_m: f64,
    std_ned_m: &Vector3<f64>,
) -> (H3, SVector<f64, 3>, SVector<f64, 3>) {
    let l_n = nav.ned_from_body * lever_arm_body_m;
    let (la, lo, hh) = earth::geodetic_plus_ned(nav.lat_rad, nav.lon_rad, nav.h_m, &l_n);
    let z = earth::ned_offset_m(gnss_lat_rad, gnss_lon_rad, gnss_h_m, la, lo, hh);
    let mut h = H3::zeros();
    h.fixed_view_mut::<3, 3>(0, POS).copy_from(&Matrix3::identity());
    h.fixed_view_mut::<3, 3>(0, ATT).copy_from(&skew(&l_n));
    (h, z, std_ned_m.component_mul(std_ned_m))
}

/// ZUPT, paper eq. 5-6: z = vⁿ_INS − 0, H = [0 I 0].
pub fn zupt_eq5_6(nav: &NavNominal, std_m_s: f64) -> (H3, SVector<f64, 3>, SVector<f64, 3>) {
    let mut h = H3::zeros();
    h.fixed_view_mut::<3, 3>(0, VEL).copy_from(&Matrix3::identity());
    (h, nav.vel_ned_m_s, SVector::<f64, 3>::repeat(std_m_s * std_m_s))
}

/// NHC, paper eq. 12: the lateral and vertical velocity in the vehicle frame are zero.
/// v^v = C_vb · body_from_ned · vⁿ; H_v = C_vb Cᵀ, H_φ = −C_vb Cᵀ (vⁿ×) (rows y, z).
pub fn nhc_eq12(
    nav: &NavNominal,
    vehicle_from_body: &Matrix3<f64>,
    std_m_s: f64,
) -> (H2, SVector<f64, 2>, SVector<f64, 2>) {
    let c = *nav.ned_from_body.to_rotation_matrix().matrix();
    let vehicle_from_ned = vehicle_from_body * c.transpose();
    let v_v = vehicle_from_ned * nav.vel_ned_m_s;
    let h_phi = -vehicle_from_ned * skew(&nav.vel_ned_m_s);
    let mut h = H2::zeros();
    for (row, axis) in [(0usize, 1usize), (1, 2)] {
        for j in 0..3 {
            h[(row, VEL + j)] = vehicle_from_ned[(axis, j)];
            h[(row, ATT + j)] = h_phi[(axis, j)];
        }
    }
    (h, SVector::<f64, 2>::new(v_v.y, v_v.z), SVector::<f64, 2>::repeat(std_m_s * std_m_s))
}

/// ZIHR, paper eq. 13-14: z = ψ̂ − ψ_stored, the INS heading change over Δt while static;
/// H maps the residual gyro bias onto it: ψ̇ = (sin φ·ω_y + cos φ·ω_z)/cos θ, so with
/// δb = b̂ − b the change is −(sin φ δb_y + cos φ δb_z)/cos θ · Δt.
pub fn zihr_eq13_14(
    nav: &NavNominal,
    stored_heading_rad: f64,
    dt_s: f64,
    std_rad: f64,
) -> (H1, SVector<f64, 1>, SVector<f64, 1>) {
    let rpy = euler_from_quat(&nav.ned_from_body);
    let (sr, cr) = rpy[0].sin_cos();
    let cp = rpy[1].cos();
    let mut h = H1::zeros();
    h[(0, BG + 1)] = -sr / cp * dt_s;
    h[(0, BG + 2)] = -cr / cp * dt_s;
    (h, SVector::<f64, 1>::new(wrap_pi(rpy[2] - stored_heading_rad)), SVector::<f64, 1>::new(std_rad * std_rad))
}

/// ECERU, paper eq. 7-8: at rest the east component of the sensed earth rate is zero.
/// z = (ned_from_body · ω̂_ib^b)_E (rad/s, the mean over the static window);
/// H = [0₆, ω_D, 0, −ω_N, −C(E,:), 0₉] for δx = x̂ − x.
pub fn eceru_eq7_8(
    nav: &NavNominal,
    mean_gyro_in_body_rad_s: &Vector3<f64>,
    std_rad_s: f64,
) -> (H1, SVector<f64, 1>, SVector<f64, 1>) {
    let c = *nav.ned_from_body.to_rotation_matrix().matrix();
    let w_n = c * mean_gyro_in_body_rad_s;
    let w_ie = earth::earth_rate_ned_rad_s(nav.lat_rad);
    let mut h = H1::zeros();
    h[(0, ATT)] = w_ie.z;
    h[(0, ATT + 2)] = -w_ie.x;
    for j in 0..3 {
        h[(0, BG + j)] = -c[(1, j)];
    }
    (h, SVector::<f64, 1>::new(w_n.y), SVector::<f64, 1>::new(std_rad_s * std_rad_s))
}
