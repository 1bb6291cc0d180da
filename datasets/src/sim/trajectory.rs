//! The truth trajectory: position, velocity, acceleration, attitude and angular rate as smooth
//! functions of time, evaluated exactly at any instant.
//!
//! Representation: five uniform quintic B-splines on one knot grid — north, east, down in a local
//! *curvilinear* frame (N = (lat − lat0)(RM0 + h0), E = (lon − lon0)(RN0 + h0)cos lat0,
//! D = h0 − h), yaw (unwrapped) and pitch — plus stop intervals where everything is blended
//! (C³ "smootherstep") onto constants, so that the vehicle is *exactly* static there (zero
//! velocity, fixed attitude). The geodetic position follows from the spline in closed form, and
//! the NED velocity from the exact chain rule through the radii of curvature:
//! v_N = (RM(lat) + h)·dlat/dt, v_E = (RN(lat) + h)·cos(lat)·dlon/dt, v_D = −dh/dt.
//! Roll is the vehicle's lean in turns: φ = atan(k·a_lat/g0) with a_lat = v_h·dψ/dt.
//! All derivatives are carried by third-order jets, so v, a, ω_nb^b are exact derivatives.

use nalgebra::{Matrix3, Vector3};

use egi_kernels::earth::{self, WGS84_A_M, WGS84_E2};
use egi_kernels::rot::{dcm_from_euler, euler_from_dcm, wrap_pi};

use super::bspline::UniformSpline;
use super::jet::Jet;

/// A stop: the vehicle is held exactly static on [t_start_s + blend_s, t_end_s − blend_s] and
/// blends smoothly into and out of it inside the interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stop {
    pub t_start_s: f64,
    pub t_end_s: f64,
    pub blend_in_s: f64,
    pub blend_out_s: f64,
    /// Held position (local curvilinear NED, m), yaw and pitch (rad).
    pub ned_m: [f64; 3],
    pub yaw_rad: f64,
    pub pitch_rad: f64,
}

/// One evaluated instant of the truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KinState {
    pub t_s: f64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub h_m: f64,
    pub vel_ned_m_s: Vector3<f64>,
    pub accel_ned_m_s2: Vector3<f64>,
    /// Roll, pitch, yaw (ZYX of ned_from_body), yaw wrapped to (−π, π].
    pub rpy_rad: [f64; 3],
    pub ned_from_body: Matrix3<f64>,
    /// Body rate relative to the navigation frame, in body axes, rad/s.
    pub omega_nb_body_rad_s: Vector3<f64>,
}

impl KinState {
    pub fn nav_state(&self) -> egi_kernels::NavState {
        egi_kernels::NavState {
            t_s: self.t_s,
            lat_rad: self.lat_rad,
            lon_rad: self.lon_rad,
            h_m: self.h_m,
            vel_ned_m_s: self.vel_ned_m_s.into(),
            rpy_rad: self.rpy_rad,
        }
    }

    /// Angular rate ω_ib^b = ω_nb^b + C_n^b (ω_ie^n + ω_en^n), rad/s.
    #[inline]
    pub fn omega_ib_body_rad_s(&self) -> Vector3<f64> {
        let w_ie = earth::earth_rate_ned_rad_s(self.lat_rad);
        let w_en = earth::transport_rate_ned_rad_s(self.lat_rad, self.h_m, &self.vel_ned_m_s);
        self.omega_nb_body_rad_s + self.ned_from_body.transpose() * (w_ie + w_en)
    }

    /// Specific force f^b = C_n^b (dv^n/dt − g^n + (2ω_ie^n + ω_en^n) × v^n), m/s².
    #[inline]
    pub fn specific_force_body_m_s2(&self) -> Vector3<f64> {
        let w_ie = earth::earth_rate_ned_rad_s(self.lat_rad);
        let w_en = earth::transport_rate_ned_rad_s(self.lat_rad, self.h_m, &self.vel_ned_m_s);
        let g = Vector3::new(0.0, 0.0, earth::normal_gravity_m_s2(self.lat_rad, self.h_m));
        let f_n = self.accel_ned_m_s2 - g + (2.0 * w_ie + w_en).cross(&self.vel_ned_m_s);
        self.ned_from_body.transpose() * f_n
    }

    /// Both, sharing the earth terms: (ω_ib^b, f^b).
    #[inline]
    pub fn imu_rates(&self) -> (Vector3<f64>, Vector3<f64>) {
        let w_ie = earth::earth_rate_ned_rad_s(self.lat_rad);
        let w_en = earth::transport_rate_ned_rad_s(self.lat_rad, self.h_m, &self.vel_ned_m_s);
        let g = Vector3::new(0.0, 0.0, earth::normal_gravity_m_s2(self.lat_rad, self.h_m));
        let c_bn = self.ned_from_body.transpose();
        let w = self.omega_nb_body_rad_s + c_bn * (w_ie + w_en);
        let f = c_bn * (self.accel_ned_m_s2 - g + (2.0 * w_ie + w_en).cross(&self.vel_ned_m_s));
        (w, f)
    }
}

/// The truth trajectory.
#[derive(Clone, Debug)]
pub struct Trajectory {
    pub origin_lat_rad: f64,
    pub origin_lon_rad: f64,
    pub origin_h_m: f64,
    north: UniformSpline,
    east: UniformSpline,
    down: UniformSpline,
    yaw: UniformSpline,
    pitch: UniformSpline,
    /// Sorted, non-overlapping.
    pub stops: Vec<Stop>,
    /// Roll per unit lateral acceleration in g: φ = atan(k·a_lat/g0). Positive banks into the turn.
    pub roll_gain: f64,
    pub t_start_s: f64,
    pub t_end_s: f64,
    /// IMU mounting: vehicle_from_body DCM (identity = IMU axes along the vehicle's).
    vehicle_from_body: Option<Matrix3<f64>>,
    m0: f64,
    p0: f64,
}

/// C³ smootherstep 35x⁴ − 84x⁵ + 70x⁶ − 20x⁷ on [0, 1] and its derivatives.
#[inline]
fn smootherstep(x: Jet) -> Jet {
    let u = x.v();
    if u <= 0.0 {
        return Jet::constant(0.0);
    }
    if u >= 1.0 {
        return Jet::constant(1.0);
    }
    let u2 = u * u;
    let u3 = u2 * u;
    let u4 = u3 * u;
    let f0 = u4 * (35.0 - 84.0 * u + 70.0 * u2 - 20.0 * u3);
    let f1 = 140.0 * u3 * (1.0 - u).powi(3);
    let f2 = 420.0 * u2 * (1.0 - u).powi(2) * (1.0 - 2.0 * u);
    let f3 = 840.0 * u * (1.0 - u) * (1.0 - 5.0 * u + 5.0 * u2);
    x.compose(f0, f1, f2, f3)
}

impl Trajectory {
    /// Assemble from fitted splines (all on the same knot grid) and stops.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        origin: (f64, f64, f64),
        north: UniformSpline,
        east: UniformSpline,
        down: UniformSpline,
        yaw: UniformSpline,
        pitch: UniformSpline,
        stops: Vec<Stop>,
        roll_gain: f64,
        t_start_s: f64,
        t_end_s: f64,
    ) -> Self {
        let (rm0, rn0) = earth::radii_m(origin.0);
        for s in [&east, &down, &yaw, &pitch] {
            assert_eq!(s.coef.len(), north.coef.len());
            assert_eq!(s.t0_s, north.t0_s);
            assert_eq!(s.knot_step_s, north.knot_step_s);
        }
        Trajectory {
            origin_lat_rad: origin.0,
            origin_lon_rad: origin.1,
            origin_h_m: origin.2,
            north,
            east,
            down,
            yaw,
            pitch,
            stops,
            roll_gain,
            t_start_s,
            t_end_s,
            vehicle_from_body: None,
            m0: rm0 + origin.2,
            p0: (rn0 + origin.2) * origin.0.cos(),
        }
    }

    /// Mount the IMU with vehicle_from_body = DCM of `rpy_rad` (ZYX). The spline attitude is
    /// the vehicle's (velocity along its x axis); the truth and the increments are the IMU's.
    pub fn set_vehicle_from_body_rpy(&mut self, rpy_rad: [f64; 3]) {
        self.vehicle_from_body = if rpy_rad == [0.0; 3] { None } else { Some(dcm_from_euler(&rpy_rad)) };
    }

    pub fn duration_s(&self) -> f64 {
        self.t_end_s - self.t_start_s
    }

    /// Geodetic position of a local curvilinear NED point.
    pub fn geodetic_of_local(&self, ned_m: &[f64; 3]) -> (f64, f64, f64) {
        (self.origin_lat_rad + ned_m[0] / self.m0, self.origin_lon_rad + ned_m[1] / self.p0, self.origin_h_m - ned_m[2])
    }

    /// Blend weight toward the held stop state (1 = static), and the stop.
    #[inline]
    fn stop_blend(&self, t: f64) -> Option<(Jet, &Stop)> {
        // last stop starting at or before t
        let k = self.stops.partition_point(|s| s.t_start_s <= t);
        if k == 0 {
            return None;
        }
        let s = &self.stops[k - 1];
        if t > s.t_end_s {
            return None;
        }
        let tj = Jet([t, 1.0, 0.0, 0.0]);
        let b_in = if s.blend_in_s > 0.0 {
            smootherstep((tj + (-s.t_start_s)).scale(1.0 / s.blend_in_s))
        } else {
            Jet::constant(1.0)
        };
        let b_out = if s.blend_out_s > 0.0 {
            smootherstep((tj + (-s.t_end_s)).scale(-1.0 / s.blend_out_s))
        } else {
            Jet::constant(1.0)
        };
        Some((b_in * b_out, s))
    }

    /// Whether t lies where the vehicle is held exactly static.
    pub fn is_static(&self, t: f64) -> bool {
        match self.stop_blend(t) {
            Some((b, _)) => b.v() == 1.0 && b.d1() == 0.0,
            None => false,
        }
    }

    /// Evaluate the truth at t.
    pub fn eval(&self, t: f64) -> KinState {
        let (i, tab) = self.north.locate_basis(t);
        let mut n = self.north.eval_located(i, &tab);
        let mut e = self.east.eval_located(i, &tab);
        let mut d = self.down.eval_located(i, &tab);
        let mut yaw = self.yaw.eval_located(i, &tab);
        let mut pitch = self.pitch.eval_located(i, &tab);
        let mut hold = Jet::constant(0.0);
        if let Some((b, s)) = self.stop_blend(t) {
            if b == Jet::constant(1.0) {
                // held exactly: constants, not x + (target − x) rounding
                n = Jet::constant(s.ned_m[0]);
                e = Jet::constant(s.ned_m[1]);
                d = Jet::constant(s.ned_m[2]);
                yaw = Jet::constant(s.yaw_rad);
                pitch = Jet::constant(s.pitch_rad);
            }
            let blend =
                |x: Jet, target: f64| if b == Jet::constant(1.0) { x } else { x + b * (Jet::constant(target) - x) };
            n = blend(n, s.ned_m[0]);
            e = blend(e, s.ned_m[1]);
            d = blend(d, s.ned_m[2]);
            yaw = blend(yaw, s.yaw_rad);
            pitch = blend(pitch, s.pitch_rad);
            hold = b;
        }
        let lat = n.scale(1.0 / self.m0) + self.origin_lat_rad;
        let lon = e.scale(1.0 / self.p0) + self.origin_lon_rad;
        let h = (-d) + self.origin_h_m;
        // radii of curvature as jets: W = 1 − e² sin²(lat)
        let sl = lat.sin();
        let w = Jet::constant(1.0) - (sl * sl).scale(WGS84_E2);
        let rm = w.powf(-1.5).scale(WGS84_A_M * (1.0 - WGS84_E2));
        let rn = w.powf(-0.5).scale(WGS84_A_M);
        let vn = (rm + h) * lat.deriv();
        let ve = (rn + h) * lat.cos() * lon.deriv();
        let vd = d.deriv();
        // The yaw and pitch splines are the course and climb angle in the curvilinear frame,
        // whose north and east metres are scaled by sN = (RM + h)/m0 and sE = (RN + h)cos(lat)/p0
        // against the true NED's (1 at the origin, ±0.3 % 50 km away). Mapped into the true
        // frame so that the vehicle's x axis stays along its velocity (NHC holds exactly):
        // tan ψ = (sE/sN) tan ψc, tan θ = tan θc / s(ψc) with s = |(sN cos ψc, sE sin ψc)|.
        let s_n = (rm + h).scale(1.0 / self.m0);
        let s_e = (rn + h) * lat.cos().scale(1.0 / self.p0);
        let (sy, cy) = (yaw.sin(), yaw.cos());
        let k = s_e.div(&s_n);
        let dyaw = ((k + (-1.0)) * sy * cy).div(&(cy * cy + k * sy * sy)).atan();
        let s_h = ((s_n * cy) * (s_n * cy) + (s_e * sy) * (s_e * sy)).sqrt();
        let pitch = (pitch.sin().div(&pitch.cos()).div(&s_h)).atan();
        let yaw = yaw + dyaw;
        // roll from the lateral acceleration of the turn
        let vh = (vn * vn + ve * ve + 1e-6).sqrt();
        let a_lat = vh * yaw.deriv();
        let mut roll = (a_lat.scale(self.roll_gain / earth::G0_M_S2)).atan();
        if hold.v() == 1.0 {
            roll = Jet::constant(0.0);
        }
        let rpy = [roll.v(), pitch.v(), yaw.v()];
        let (sr, cr) = rpy[0].sin_cos();
        let (sp, cp) = rpy[1].sin_cos();
        let (dr, dp, dy) = (roll.d1(), pitch.d1(), yaw.d1());
        let mut omega = Vector3::new(dr - dy * sp, dp * cr + dy * sr * cp, -dp * sr + dy * cr * cp);
        let mut c_nb = dcm_from_euler(&rpy);
        let mut rpy_out = [rpy[0], rpy[1], wrap_pi(rpy[2])];
        if let Some(c_vb) = &self.vehicle_from_body {
            // C_nb = C_nv C_vb, ω_nb^b = C_bv ω_nv^v (the mount is fixed)
            c_nb *= c_vb;
            omega = c_vb.transpose() * omega;
            rpy_out = euler_from_dcm(&c_nb);
        }
        KinState {
            t_s: t,
            lat_rad: lat.v(),
            lon_rad: lon.v(),
            h_m: h.v(),
            vel_ned_m_s: Vector3::new(vn.v(), ve.v(), vd.v()),
            accel_ned_m_s2: Vector3::new(vn.d1(), ve.d1(), vd.d1()),
            rpy_rad: rpy_out,
            ned_from_body: c_nb,
            omega_nb_body_rad_s: omega,
        }
    }
}
