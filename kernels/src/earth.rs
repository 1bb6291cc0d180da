//! WGS-84 earth model: radii of curvature, normal gravity, earth and transport rates in NED,
//! geodetic/ECEF conversions and small geodetic↔NED offsets.

use nalgebra::Vector3;

/// Semi-major axis, m.
pub const WGS84_A_M: f64 = 6_378_137.0;
/// Flattening.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// First eccentricity squared.
pub const WGS84_E2: f64 = WGS84_F * (2.0 - WGS84_F);
/// Earth rotation rate, rad/s.
pub const WGS84_WIE_RAD_S: f64 = 7.292_115e-5;
/// Nominal gravity for unit conversions (mGal, µg), m/s².
pub const G0_M_S2: f64 = 9.780_325_333_8;

/// Meridian (RM) and prime-vertical (RN) radii of curvature, m.
#[inline]
pub fn radii_m(lat_rad: f64) -> (f64, f64) {
    let s = lat_rad.sin();
    let w2 = 1.0 - WGS84_E2 * s * s;
    let w = w2.sqrt();
    let rn = WGS84_A_M / w;
    let rm = WGS84_A_M * (1.0 - WGS84_E2) / (w2 * w);
    (rm, rn)
}

/// Normal gravity magnitude at latitude and ellipsoidal height (Somigliana with the usual
/// second-order height correction), m/s². Positive down.
#[inline]
pub fn normal_gravity_m_s2(lat_rad: f64, h_m: f64) -> f64 {
    let s2 = lat_rad.sin().powi(2);
    let g0 = 9.780_326_771_5 * (1.0 + 0.005_279_041_4 * s2 + 0.000_023_271_8 * s2 * s2);
    g0 - (3.087_691_089e-6 - 4.397_731e-9 * s2) * h_m + 0.721e-12 * h_m * h_m
}

/// Earth rate in the navigation frame, rad/s.
#[inline]
pub fn earth_rate_ned_rad_s(lat_rad: f64) -> Vector3<f64> {
    Vector3::new(WGS84_WIE_RAD_S * lat_rad.cos(), 0.0, -WGS84_WIE_RAD_S * lat_rad.sin())
}

/// Transport rate ω_en^n, rad/s.
#[inline]
pub fn transport_rate_ned_rad_s(lat_rad: f64, h_m: f64, vel_ned_m_s: &Vector3<f64>) -> Vector3<f64> {
    let (rm, rn) = radii_m(lat_rad);
    Vector3::new(vel_ned_m_s.y / (rn + h_m), -vel_ned_m_s.x / (rm + h_m), -vel_ned_m_s.y * lat_rad.tan() / (rn + h_m))
}

/// Geodetic → ECEF, m.
pub fn ecef_from_geodetic(lat_rad: f64, lon_rad: f64, h_m: f64) -> Vector3<f64> {
    let (_, rn) = radii_m(lat_rad);
    let (sl, cl) = lat_rad.sin_cos();
    let (so, co) = lon_rad.sin_cos();
    Vector3::new((rn + h_m) * cl * co, (rn + h_m) * cl * so, (rn * (1.0 - WGS84_E2) + h_m) * sl)
}

/// ECEF → WGS-84 geodetic (lat, lon, h) by Bowring's formula with one refinement; valid
/// from the Earth's centre region to orbit heights, including the poles (the one ECEF →
/// geodetic conversion: the RTKLIB `.pos` reader's and the pose-CSV reader's).
pub fn geodetic_from_ecef(p_ecef_m: &Vector3<f64>) -> (f64, f64, f64) {
    let (x, y, z) = (p_ecef_m.x, p_ecef_m.y, p_ecef_m.z);
    let a = WGS84_A_M;
    let b = a * (1.0 - WGS84_F);
    let e2 = WGS84_E2;
    let ep2 = (a * a - b * b) / (b * b);
    let p = x.hypot(y);
    let lon = y.atan2(x);
    let th = (z * a).atan2(p * b);
    let (st, ct) = th.sin_cos();
    let mut lat = (z + ep2 * b * st * st * st).atan2(p - e2 * a * ct * ct * ct);
    let height = |lat: f64| {
        let (sl, cl) = lat.sin_cos();
        let n = a / (1.0 - e2 * sl * sl).sqrt();
        if cl.abs() > 1e-3 {
            (p / cl - n, n)
        } else {
            (z / sl - n * (1.0 - e2), n)
        }
    };
    for _ in 0..2 {
        let (h, n) = height(lat);
        if (n + h).abs() > 1e-9 {
            lat = z.atan2(p * (1.0 - e2 * n / (n + h)));
        }
    }
    let (h, _) = height(lat);
    (lat, lon, h)
}

/// Rotation matrix NED-from-ECEF at a geodetic position.
pub fn ned_from_ecef(lat_rad: f64, lon_rad: f64) -> nalgebra::Matrix3<f64> {
    let (sl, cl) = lat_rad.sin_cos();
    let (so, co) = lon_rad.sin_cos();
    nalgebra::Matrix3::new(
        -sl * co,
        -sl * so,
        cl, //
        -so,
        co,
        0.0, //
        -cl * co,
        -cl * so,
        -sl,
    )
}

/// Small offset in NED metres of `(lat, lon, h)` relative to a reference point, using the
/// radii of curvature at the reference (exact to first order; use ECEF for large baselines).
#[inline]
pub fn ned_offset_m(ref_lat: f64, ref_lon: f64, ref_h: f64, lat: f64, lon: f64, h: f64) -> Vector3<f64> {
    let (rm, rn) = radii_m(ref_lat);
    Vector3::new((lat - ref_lat) * (rm + ref_h), (lon - ref_lon) * (rn + ref_h) * ref_lat.cos(), ref_h - h)
}

/// Exact NED offset of a point from a reference through ECEF (any baseline).
pub fn ned_offset_exact_m(ref_lat: f64, ref_lon: f64, ref_h: f64, lat: f64, lon: f64, h: f64) -> Vector3<f64> {
    let d = ecef_from_geodetic(lat, lon, h) - ecef_from_geodetic(ref_lat, ref_lon, ref_h);
    ned_from_ecef(ref_lat, ref_lon) * d
}

/// Add a small NED displacement to a geodetic position (inverse of `ned_offset_m`).
#[inline]
pub fn geodetic_plus_ned(lat: f64, lon: f64, h: f64, d_ned_m: &Vector3<f64>) -> (f64, f64, f64) {
    let (rm, rn) = radii_m(lat);
    (lat + d_ned_m.x / (rm + h), lon + d_ned_m.y / ((rn + h) * lat.cos()), h - d_ned_m.z)
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn gravity_and_radii_match_known_values() {
        let g_eq = normal_gravity_m_s2(0.0, 0.0);
        assert!((g_eq - 9.7803267715).abs() < 1e-9);
        let g_pole = normal_gravity_m_s2(std::f64::consts::FRAC_PI_2, 0.0);
        // the series form differs from the closed Somigliana value by ~1e-6 at the pole
        assert!((g_pole - 9.8321863685).abs() < 3e-6, "{g_pole}");
        let (rm, rn) = radii_m(0.0);
        assert!((rn - WGS84_A_M).abs() < 1e-6);
        assert!((rm - 6_335_439.327).abs() < 1e-2, "{rm}");
    }
    #[test]
    fn ecef_round_trip() {
        for &(lat, lon, h) in &[(0.53, 2.0, 20.0), (-1.2, -0.3, 3000.0), (1.5, 0.1, -50.0)] {
            let p = ecef_from_geodetic(lat, lon, h);
            let (a, b, c) = geodetic_from_ecef(&p);
            assert!((a - lat).abs() < 1e-12 && (b - lon).abs() < 1e-12 && (c - h).abs() < 1e-6);
        }
    }
    #[test]
    fn small_offsets_agree_with_ecef() {
        let (lat, lon, h) = (0.5314, 1.998, 21.0);
        let (l2, o2, h2) = geodetic_plus_ned(lat, lon, h, &Vector3::new(30.0, -40.0, 2.0));
        let exact = ned_offset_exact_m(lat, lon, h, l2, o2, h2);
        assert!((exact - Vector3::new(30.0, -40.0, 2.0)).norm() < 1e-3, "{exact}");
    }
}
