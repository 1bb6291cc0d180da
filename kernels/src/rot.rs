//! Rotation helpers: quaternions (scalar first), DCMs, Euler angles (ZYX: yaw, pitch, roll),
//! rotation vectors. Named by frame: `ned_from_body` rotates body vectors into NED.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

pub type Quat = UnitQuaternion<f64>;

/// Skew-symmetric (cross-product) matrix: skew(a)·b = a × b.
#[inline]
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// DCM ned_from_body from roll, pitch, yaw (rad), ZYX convention.
pub fn dcm_from_euler(rpy: &[f64; 3]) -> Matrix3<f64> {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    Matrix3::new(
        cp * cy,
        -cr * sy + sr * sp * cy,
        sr * sy + cr * sp * cy, //
        cp * sy,
        cr * cy + sr * sp * sy,
        -sr * cy + cr * sp * sy, //
        -sp,
        sr * cp,
        cr * cp,
    )
}

/// Roll, pitch, yaw (rad) of a DCM ned_from_body. Yaw in (−π, π].
pub fn euler_from_dcm(c: &Matrix3<f64>) -> [f64; 3] {
    let pitch = (-c[(2, 0)]).atan2((c[(2, 1)].powi(2) + c[(2, 2)].powi(2)).sqrt());
    let roll = c[(2, 1)].atan2(c[(2, 2)]);
    let yaw = c[(1, 0)].atan2(c[(0, 0)]);
    [roll, pitch, yaw]
}

pub fn quat_from_euler(rpy: &[f64; 3]) -> Quat {
    UnitQuaternion::from_matrix_eps(&dcm_from_euler(rpy), 1e-15, 64, UnitQuaternion::identity())
}

pub fn euler_from_quat(q: &Quat) -> [f64; 3] {
    euler_from_dcm(q.to_rotation_matrix().matrix())
}

/// Quaternion of a rotation vector (exact, with a series near zero).
#[inline]
pub fn quat_from_rotvec(v: &Vector3<f64>) -> Quat {
    let a2 = v.norm_squared();
    let (s, c) = if a2 < 1e-12 {
        // sin(a/2)/a and cos(a/2) by their series (error < 1e-26 at a² < 1e-12)
        (0.5 - a2 / 48.0, 1.0 - a2 / 8.0)
    } else {
        let a = a2.sqrt();
        ((0.5 * a).sin() / a, (0.5 * a).cos())
    };
    UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(c, s * v.x, s * v.y, s * v.z))
}

/// Wrap an angle to (−π, π].
#[inline]
pub fn wrap_pi(a: f64) -> f64 {
    let mut x = a % (2.0 * std::f64::consts::PI);
    if x > std::f64::consts::PI {
        x -= 2.0 * std::f64::consts::PI;
    } else if x <= -std::f64::consts::PI {
        x += 2.0 * std::f64::consts::PI;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn euler_round_trip() {
        let rpy = [0.1, -0.4, 2.9];
        let back = euler_from_dcm(&dcm_from_euler(&rpy));
        for i in 0..3 {
            assert!((back[i] - rpy[i]).abs() < 1e-12);
        }
        let q = quat_from_euler(&rpy);
        let back = euler_from_quat(&q);
        for i in 0..3 {
            assert!((back[i] - rpy[i]).abs() < 1e-12);
        }
    }
    #[test]
    fn rotvec_matches_nalgebra() {
        let v = Vector3::new(0.3, -0.2, 0.1);
        let a = quat_from_rotvec(&v);
        let b = UnitQuaternion::from_scaled_axis(v);
        assert!(a.angle_to(&b) < 1e-14);
    }
}
