//! Strapdown mechanization on IMU increments (Δθ, Δv) in the WGS-84 geodetic/NED frame.
//!
//! Per step k (interval dt, increments already corrected for bias and scale):
//! * velocity: Δv_f^n = [I − ½(ζ×)]·ned_from_body(k−1)·(Δv_k + ½ Δθ_k×Δv_k +
//!   (1/6) Δθ_k×(Δθ_k×Δv_k) + (1/12)(Δθ_{k−1}×Δv_k + Δv_{k−1}×Δθ_k)) (rotation, its
//!   third-order term for a constant rate, and sculling compensation), with
//!   ζ = (ω_ie^n + ω_en^n)·dt at the extrapolated mid-epoch; gravity/Coriolis
//!   Δv_g = [g^n − (2ω_ie^n + ω_en^n)×v^n]·dt at the same mid-epoch;
//! * position: trapezoidal velocity, radii at the mid-epoch position;
//! * attitude: body rotation vector Δθ_k + (1/12)Δθ_{k−1}×Δθ_k (two-sample coning) and the
//!   navigation-frame rotation ζ with the rates at the now-known mid-epoch.
//!
//! The WGSL mirror is `wgsl/mech.wgsl`; both are checked against each other in host tests.

use nalgebra::Vector3;

use crate::earth;
use crate::rot::{quat_from_rotvec, Quat};

/// The whole-value navigation state the mechanization integrates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NavNominal {
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub h_m: f64,
    pub vel_ned_m_s: Vector3<f64>,
    pub ned_from_body: Quat,
}

impl NavNominal {
    pub fn from_nav_state(s: &crate::NavState) -> Self {
        NavNominal {
            lat_rad: s.lat_rad,
            lon_rad: s.lon_rad,
            h_m: s.h_m,
            vel_ned_m_s: Vector3::from(s.vel_ned_m_s),
            ned_from_body: crate::rot::quat_from_euler(&s.rpy_rad),
        }
    }
    pub fn to_nav_state(&self, t_s: f64) -> crate::NavState {
        crate::NavState {
            t_s,
            lat_rad: self.lat_rad,
            lon_rad: self.lon_rad,
            h_m: self.h_m,
            vel_ned_m_s: self.vel_ned_m_s.into(),
            rpy_rad: crate::rot::euler_from_quat(&self.ned_from_body),
        }
    }
}

/// One corrected IMU increment over `dt_s`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Increment {
    pub dtheta_rad: Vector3<f64>,
    pub dvel_m_s: Vector3<f64>,
    pub dt_s: f64,
}

impl Increment {
    /// The first `fraction` of this increment (linear split, as for a GNSS epoch inside it).
    pub fn scaled(&self, fraction: f64) -> Increment {
        Increment {
            dtheta_rad: self.dtheta_rad * fraction,
            dvel_m_s: self.dvel_m_s * fraction,
            dt_s: self.dt_s * fraction,
        }
    }
}

/// The mechanization's memory: the previous increment (for coning/sculling) and the previous
/// velocity change (for the mid-epoch extrapolation).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Mechanizer {
    prev: Option<Increment>,
    prev_dvel_ned_m_s: Vector3<f64>,
}

impl Mechanizer {
    pub fn new() -> Self {
        Self::default()
    }

    /// Forget the previous increment (after a gap in the data).
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// Advance `nav` by one increment.
    pub fn step(&mut self, nav: &mut NavNominal, cur: &Increment) {
        let dt = cur.dt_s;
        if dt <= 0.0 {
            return;
        }
        // Previous increment scaled to the current interval length, for the two-sample terms.
        let prev = match self.prev {
            Some(p) if p.dt_s > 0.0 => p.scaled(dt / p.dt_s),
            _ => *cur,
        };

        // --- velocity, with rates at the extrapolated mid-epoch
        let v0 = nav.vel_ned_m_s;
        let v_ext = v0 + 0.5 * self.prev_dvel_ned_m_s;
        let (rm, rn) = earth::radii_m(nav.lat_rad);
        let lat_ext = nav.lat_rad + 0.5 * dt * v_ext.x / (rm + nav.h_m);
        let h_ext = nav.h_m - 0.5 * dt * v_ext.z;
        let _ = rn;
        let w_ie = earth::earth_rate_ned_rad_s(lat_ext);
        let w_en = earth::transport_rate_ned_rad_s(lat_ext, h_ext, &v_ext);
        let zeta = (w_ie + w_en) * dt;

        let dth = cur.dtheta_rad;
        let dv = cur.dvel_m_s;
        let dv_b = dv
            + 0.5 * dth.cross(&dv)
            + dth.cross(&dth.cross(&dv)) / 6.0
            + (prev.dtheta_rad.cross(&dv) + prev.dvel_m_s.cross(&dth)) / 12.0;
        let c0 = nav.ned_from_body.to_rotation_matrix();
        let dv_n_body = c0 * dv_b;
        let dv_f = dv_n_body - 0.5 * zeta.cross(&dv_n_body);
        let g = earth::normal_gravity_m_s2(lat_ext, h_ext);
        let dv_g = (Vector3::new(0.0, 0.0, g) - (2.0 * w_ie + w_en).cross(&v_ext)) * dt;
        let v1 = v0 + dv_f + dv_g;
        self.prev_dvel_ned_m_s = v1 - v0;

        // --- position, trapezoidal velocity and radii at the mid-epoch
        let v_mid = 0.5 * (v0 + v1);
        let h_mid = nav.h_m - 0.5 * dt * v_mid.z;
        let (rm0, _) = earth::radii_m(nav.lat_rad);
        let lat_mid = nav.lat_rad + 0.5 * dt * v_mid.x / (rm0 + h_mid);
        let (rm_mid, rn_mid) = earth::radii_m(lat_mid);
        let lat1 = nav.lat_rad + dt * v_mid.x / (rm_mid + h_mid);
        let lon1 = nav.lon_rad + dt * v_mid.y / ((rn_mid + h_mid) * lat_mid.cos());
        let h1 = nav.h_m - dt * v_mid.z;

        // --- attitude, with the rates at the mid-epoch
        let w_ie_m = earth::earth_rate_ned_rad_s(lat_mid);
        let w_en_m = earth::transport_rate_ned_rad_s(lat_mid, h_mid, &v_mid);
        let zeta_m = (w_ie_m + w_en_m) * dt;
        let phi_b = dth + prev.dtheta_rad.cross(&dth) / 12.0;
        let q_b = quat_from_rotvec(&phi_b);
        let q_n = quat_from_rotvec(&(-zeta_m));
        let q1 = q_n * nav.ned_from_body * q_b;

        nav.lat_rad = lat1;
        nav.lon_rad = lon1;
        nav.h_m = h1;
        nav.vel_ned_m_s = v1;
        nav.ned_from_body = Quat::new_normalize(q1.into_inner());
        self.prev = Some(*cur);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rot::dcm_from_euler;

    /// Exact increments of a body at rest on the ellipsoid with attitude `rpy`.
    fn static_increment(lat: f64, h: f64, rpy: &[f64; 3], dt: f64) -> Increment {
        let c = dcm_from_euler(rpy); // ned_from_body
        let w_ib_n = earth::earth_rate_ned_rad_s(lat);
        let g = earth::normal_gravity_m_s2(lat, h);
        // specific force at rest: f = −g^n − 0 (Coriolis is zero at v = 0)
        let f_n = Vector3::new(0.0, 0.0, -g);
        let ct = c.transpose();
        Increment { dtheta_rad: ct * w_ib_n * dt, dvel_m_s: ct * f_n * dt, dt_s: dt }
    }

    #[test]
    fn one_hour_at_rest_with_error_free_increments_drifts_less_than_1_mm() {
        let (lat, lon, h) = (30.44_f64.to_radians(), 114.47_f64.to_radians(), 20.9);
        let rpy = [0.015, -0.035, 3.24];
        let dt = 0.005;
        let inc = static_increment(lat, h, &rpy, dt);
        let mut nav = NavNominal {
            lat_rad: lat,
            lon_rad: lon,
            h_m: h,
            vel_ned_m_s: Vector3::zeros(),
            ned_from_body: crate::rot::quat_from_euler(&rpy),
        };
        let mut m = Mechanizer::new();
        for _ in 0..(3600 * 200) {
            m.step(&mut nav, &inc);
        }
        let d = earth::ned_offset_m(lat, lon, h, nav.lat_rad, nav.lon_rad, nav.h_m);
        assert!(d.norm() < 1e-3, "drift after 1 h: {d:?} m");
        let rpy1 = crate::rot::euler_from_quat(&nav.ned_from_body);
        for i in 0..3 {
            assert!(crate::rot::wrap_pi(rpy1[i] - rpy[i]).abs() < 1e-8, "attitude {i}: {rpy1:?}");
        }
    }
}
