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
//! The equations are written once, over `lanes::Real` (`step_core`): `Mechanizer::step` runs
//! them on one instance (`f64`), the batched CPU kernel on `L` side by side (`lanes::V<L>`).
//! All of a step's latitudes take their sin/cos from one libm `sin_cos` (angle sums with the
//! series of the small differences), tan = sin/cos, and the rotation vectors' half angles
//! from their series (libm beyond the series' range): within an ulp of libm, and SIMD.
//!
//! The WGSL mirror is `wgsl/mech.wgsl`; both are checked against each other in host tests
//! within their tolerance budgets.

use nalgebra::Vector3;

use crate::earth;
use crate::lanes::Real;
use crate::rot::Quat;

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

    /// Advance `nav` by one increment (`step_core` on one instance).
    pub fn step(&mut self, nav: &mut NavNominal, cur: &Increment) {
        let dt = cur.dt_s;
        if dt <= 0.0 {
            return;
        }
        let prev = self.prev_scaled(cur);
        let mut st = MechState::from_nominal(nav);
        let inc = MechInc {
            dtheta_rad: cur.dtheta_rad.into(),
            dvel_m_s: cur.dvel_m_s.into(),
            dt_s: dt,
            prev_dtheta_rad: prev.dtheta_rad.into(),
            prev_dvel_m_s: prev.dvel_m_s.into(),
            prev_dvel_ned_m_s: self.prev_dvel_ned_m_s.into(),
        };
        let dvel_ned = step_core(&mut st, &inc, nav.lat_rad.sin_cos());
        st.to_nominal(nav);
        self.prev_dvel_ned_m_s = dvel_ned.into();
        self.prev = Some(*cur);
    }

    /// The previous increment scaled to `cur`'s interval length, for the two-sample terms
    /// (`cur` itself at the first step or after a reset).
    pub fn prev_scaled(&self, cur: &Increment) -> Increment {
        match self.prev {
            Some(p) if p.dt_s > 0.0 => p.scaled(cur.dt_s / p.dt_s),
            _ => *cur,
        }
    }

    /// The previous (corrected) increment, if any.
    pub fn prev(&self) -> Option<Increment> {
        self.prev
    }

    /// The velocity change of the last step, NED, m/s.
    pub fn prev_dvel_ned_m_s(&self) -> Vector3<f64> {
        self.prev_dvel_ned_m_s
    }

    /// Record a step done outside (`step_core` on a batch): `cur` and its NED velocity change.
    pub fn record(&mut self, cur: &Increment, dvel_ned_m_s: Vector3<f64>) {
        self.prev_dvel_ned_m_s = dvel_ned_m_s;
        self.prev = Some(*cur);
    }
}

/// The whole-value state `step_core` integrates, for one instance (`T = f64`) or `L` side by
/// side (`T = lanes::V<L>`). `q_ned_from_body` is (w, i, j, k).
#[derive(Clone, Copy, Debug)]
pub struct MechState<T> {
    pub lat_rad: T,
    pub lon_rad: T,
    pub h_m: T,
    pub vel_ned_m_s: [T; 3],
    pub q_ned_from_body: [T; 4],
}

impl MechState<f64> {
    pub fn from_nominal(nav: &NavNominal) -> Self {
        let q = nav.ned_from_body.quaternion();
        MechState {
            lat_rad: nav.lat_rad,
            lon_rad: nav.lon_rad,
            h_m: nav.h_m,
            vel_ned_m_s: nav.vel_ned_m_s.into(),
            q_ned_from_body: [q.w, q.i, q.j, q.k],
        }
    }
    pub fn to_nominal(&self, nav: &mut NavNominal) {
        let [w, i, j, k] = self.q_ned_from_body;
        nav.lat_rad = self.lat_rad;
        nav.lon_rad = self.lon_rad;
        nav.h_m = self.h_m;
        nav.vel_ned_m_s = self.vel_ned_m_s.into();
        nav.ned_from_body = Quat::new_unchecked(nalgebra::Quaternion::new(w, i, j, k));
    }
}

/// One corrected increment with the mechanization's memory, for `step_core`.
#[derive(Clone, Copy, Debug)]
pub struct MechInc<T> {
    pub dtheta_rad: [T; 3],
    pub dvel_m_s: [T; 3],
    pub dt_s: T,
    /// The previous increment scaled to `dt_s` (`Mechanizer::prev_scaled`).
    pub prev_dtheta_rad: [T; 3],
    pub prev_dvel_m_s: [T; 3],
    pub prev_dvel_ned_m_s: [T; 3],
}

#[inline(always)]
fn add3<T: Real>(a: [T; 3], b: [T; 3]) -> [T; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline(always)]
fn sub3<T: Real>(a: [T; 3], b: [T; 3]) -> [T; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline(always)]
fn scale3<T: Real>(a: [T; 3], k: T) -> [T; 3] {
    [a[0] * k, a[1] * k, a[2] * k]
}
#[inline(always)]
fn cross3<T: Real>(a: [T; 3], b: [T; 3]) -> [T; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// Meridian and prime-vertical radii (`earth::radii_m`) from sin(lat).
#[inline(always)]
pub fn radii_from_sin<T: Real>(s: T) -> (T, T) {
    let w2 = T::splat(1.0) - T::splat(earth::WGS84_E2) * s * s;
    let w = w2.sqrt();
    let rn = T::splat(earth::WGS84_A_M) / w;
    let rm = T::splat(earth::WGS84_A_M * (1.0 - earth::WGS84_E2)) / (w2 * w);
    (rm, rn)
}

/// Earth rate plus transport rate in NED (`earth::earth_rate_ned_rad_s` +
/// `earth::transport_rate_ned_rad_s`) from sin and cos of the latitude; also the earth rate.
#[inline(always)]
fn rates<T: Real>(s: T, c: T, h: T, v: [T; 3]) -> ([T; 3], [T; 3]) {
    let wie = T::splat(earth::WGS84_WIE_RAD_S);
    let w_ie = [wie * c, T::splat(0.0), -(wie * s)];
    let (rm, rn) = radii_from_sin(s);
    let w_en = [v[1] / (rn + h), -v[0] / (rm + h), -(v[1] * (s / c)) / (rn + h)];
    (w_ie, w_en)
}

/// `rot::quat_from_rotvec` as (w, i, j, k).
#[inline(always)]
fn quat_from_rotvec4<T: Real>(v: [T; 3]) -> [T; 4] {
    let a2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    let (s, c) = T::half_angle(a2);
    [c, s * v[0], s * v[1], s * v[2]]
}

/// Hamilton product a·b of (w, i, j, k) quaternions.
#[inline(always)]
fn quat_mul<T: Real>(a: [T; 4], b: [T; 4]) -> [T; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// ned_from_body as a matrix (rows), from a unit (w, i, j, k): `UnitQuaternion::to_rotation_matrix`'s
/// formula and order.
#[inline(always)]
pub fn dcm_from_quat<T: Real>(q: [T; 4]) -> [[T; 3]; 3] {
    let [w, i, j, k] = q;
    let two = T::splat(2.0);
    let (ww, ii, jj, kk) = (w * w, i * i, j * j, k * k);
    let (ij, wk, wj, ik, jk, wi) = (i * j * two, w * k * two, w * j * two, i * k * two, j * k * two, w * i * two);
    [
        [ww + ii - jj - kk, ij - wk, wj + ik],
        [wk + ij, ww - ii + jj - kk, jk - wi],
        [ik - wj, wi + jk, ww - ii - jj + kk],
    ]
}

/// m·v in nalgebra's order (column by column).
#[inline(always)]
pub fn mat_vec<T: Real>(m: &[[T; 3]; 3], v: [T; 3]) -> [T; 3] {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

/// One mechanization step (the module's equations) of one instance or of `L` side by side;
/// returns the NED velocity change (the next step's extrapolation memory). All latitudes of
/// the step (the extrapolated and the trapezoidal mid-epoch) take their sin/cos from one
/// libm `sin_cos` of the epoch's latitude (`Real::sin_cos_near`), the rotation vectors' half
/// angles from their series (`Real::half_angle`); `sin_cos_lat` is (sin, cos) of `nav.lat_rad`
/// (libm's, which a batch may have from its last F). So a batch computes everything but one
/// `sin_cos` per lane in SIMD, with the scalar path's exact arithmetic. `dt_s` must be > 0.
#[inline(always)]
pub fn step_core<T: Real>(nav: &mut MechState<T>, inc: &MechInc<T>, sin_cos_lat: (T, T)) -> [T; 3] {
    let half = T::splat(0.5);
    let dt = inc.dt_s;
    let (lat, h) = (nav.lat_rad, nav.h_m);
    let (s0, c0) = sin_cos_lat;
    let (rm, _) = radii_from_sin(s0);

    // --- velocity, with rates at the extrapolated mid-epoch
    let v0 = nav.vel_ned_m_s;
    let v_ext = add3(v0, scale3(inc.prev_dvel_ned_m_s, half));
    let d_ext = half * dt * v_ext[0] / (rm + h);
    let h_ext = h - half * dt * v_ext[2];
    let (se, ce) = T::sin_cos_near(lat, s0, c0, d_ext);
    let (w_ie, w_en) = rates(se, ce, h_ext, v_ext);
    let zeta = scale3(add3(w_ie, w_en), dt);

    let (dth, dv) = (inc.dtheta_rad, inc.dvel_m_s);
    let (six, twelve) = (T::splat(6.0), T::splat(12.0));
    let c2 = cross3(dth, cross3(dth, dv));
    let two_sample = add3(cross3(inc.prev_dtheta_rad, dv), cross3(inc.prev_dvel_m_s, dth));
    let dv_b = add3(
        add3(add3(dv, scale3(cross3(dth, dv), half)), [c2[0] / six, c2[1] / six, c2[2] / six]),
        [two_sample[0] / twelve, two_sample[1] / twelve, two_sample[2] / twelve],
    );
    let c_nb = dcm_from_quat(nav.q_ned_from_body);
    let dv_n_body = mat_vec(&c_nb, dv_b);
    let dv_f = sub3(dv_n_body, scale3(cross3(zeta, dv_n_body), half));
    // earth::normal_gravity_m_s2
    let s2 = se * se;
    let g0 = T::splat(9.780_326_771_5)
        * (T::splat(1.0) + T::splat(0.005_279_041_4) * s2 + T::splat(0.000_023_271_8) * s2 * s2);
    let g =
        g0 - (T::splat(3.087_691_089e-6) - T::splat(4.397_731e-9) * s2) * h_ext + T::splat(0.721e-12) * h_ext * h_ext;
    let coriolis = cross3(add3(scale3(w_ie, T::splat(2.0)), w_en), v_ext);
    let dv_g = scale3(sub3([T::splat(0.0), T::splat(0.0), g], coriolis), dt);
    let v1 = add3(add3(v0, dv_f), dv_g);

    // --- position, trapezoidal velocity and radii at the mid-epoch
    let v_mid = scale3(add3(v0, v1), half);
    let h_mid = h - half * dt * v_mid[2];
    let d_mid = half * dt * v_mid[0] / (rm + h_mid);
    let (sm, cm) = T::sin_cos_near(lat, s0, c0, d_mid);
    let (rm_mid, rn_mid) = radii_from_sin(sm);
    let lat1 = lat + dt * v_mid[0] / (rm_mid + h_mid);
    let lon1 = nav.lon_rad + dt * v_mid[1] / ((rn_mid + h_mid) * cm);
    let h1 = h - dt * v_mid[2];

    // --- attitude, with the rates at the mid-epoch
    let (w_ie_m, w_en_m) = rates(sm, cm, h_mid, v_mid);
    let zeta_m = scale3(add3(w_ie_m, w_en_m), dt);
    let pc = cross3(inc.prev_dtheta_rad, dth);
    let phi_b = add3(dth, [pc[0] / twelve, pc[1] / twelve, pc[2] / twelve]);
    let q_b = quat_from_rotvec4(phi_b);
    let q_n = quat_from_rotvec4([-zeta_m[0], -zeta_m[1], -zeta_m[2]]);
    let q1 = quat_mul(quat_mul(q_n, nav.q_ned_from_body), q_b);
    let n = (q1[0] * q1[0] + q1[1] * q1[1] + q1[2] * q1[2] + q1[3] * q1[3]).sqrt();

    nav.lat_rad = lat1;
    nav.lon_rad = lon1;
    nav.h_m = h1;
    nav.vel_ned_m_s = v1;
    nav.q_ned_from_body = [q1[0] / n, q1[1] / n, q1[2] / n, q1[3] / n];
    sub3(v1, v0)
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
