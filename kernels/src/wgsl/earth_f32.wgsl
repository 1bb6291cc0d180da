// WGS-84 for the f32 kernels (mirror of earth.wgsl). Radii, gravity, earth and transport rate
// in f32 from f32 sin/cos of the latitude: their relative error (~1e-7) changes a 5 ms
// position increment by < 1e-14 rad, gravity by ~1e-6 m/s² (0.1 µg) and the earth rate by
// ~1e-11 rad/s (0.04 % of a 0.005 °/h gyro bias). Geodetic positions are df64 (vec2 hi, lo):
// an f32 latitude would have 20 cm steps. Names as earth.wgsl's (see math_f32.wgsl).

fn radii_sc(s: f32) -> vec2<f32> {
    let w2 = 1.0f - EARTH_E2 * s * s;
    let w = sqrt(w2);
    let rn = EARTH_A_M / w;
    let rm = EARTH_A_M * (1.0f - EARTH_E2) / (w2 * w);
    return vec2<f32>(rm, rn);
}

fn normal_gravity_sc(s: f32, h_m: f32) -> f32 {
    let s2 = s * s;
    let g0 = 9.7803267715f * (1.0f + 0.0052790414f * s2 + 0.0000232718f * s2 * s2);
    return g0 - (3.087691089e-6f - 4.397731e-9f * s2) * h_m + 0.721e-12f * h_m * h_m;
}

// Normal gravity as df64: G0 (a df64 constant) plus the latitude/height terms (≤ 0.05 m/s²,
// f32 to ~5e-9 m/s²). The velocity update integrates g·dt 200 times a second; an f32 g (ulp
// 1e-6 m/s²) would bias it by ~1e-6 m/s², about 1 % of the velocity drift a ZUPT measures.
fn normal_gravity_df(s: f32, h_m: f32) -> vec2<f32> {
    let s2 = s * s;
    let g0 = vec2<f32>(EARTH_G0_HI, EARTH_G0_LO);
    let d = g0.x * (0.0052790414f * s2 + 0.0000232718f * s2 * s2) - (3.087691089e-6f - 4.397731e-9f * s2) * h_m + 0.721e-12f * h_m * h_m;
    return df_add_f(g0, d);
}

fn earth_rate_sc(sc: vec2<f32>) -> vec3<f32> {
    return vec3<f32>(EARTH_WIE_RAD_S * sc.y, 0.0f, -EARTH_WIE_RAD_S * sc.x);
}

fn transport_rate_sc(r: vec2<f32>, tan_lat: f32, h_m: f32, v: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(
        v.y / (r.y + h_m),
        -v.x / (r.x + h_m),
        -v.y * tan_lat / (r.y + h_m),
    );
}

struct GeoDf {
    lat: vec2<f32>,
    lon: vec2<f32>,
    h: vec2<f32>,
}

// Small NED offset (m) of (lat, lon, h) relative to the reference (earth::ned_offset_m); the
// angle differences are exact in df64, the radii f32.
fn ned_offset_m(ref_lat: vec2<f32>, ref_lon: vec2<f32>, ref_h: vec2<f32>, lat: vec2<f32>, lon: vec2<f32>, h: vec2<f32>) -> vec3<f32> {
    let sc = sincos_d(ref_lat.x);
    let r = radii_sc(sc.x);
    let hr = df_f(ref_h);
    return vec3<f32>(
        df_f(df_sub(lat, ref_lat)) * (r.x + hr),
        df_f(df_sub(lon, ref_lon)) * (r.y + hr) * sc.y,
        df_f(df_sub(ref_h, h)),
    );
}

// Geodetic position plus a small NED displacement (earth::geodetic_plus_ned).
fn geodetic_plus_ned(lat: vec2<f32>, lon: vec2<f32>, h: vec2<f32>, d: vec3<f32>) -> GeoDf {
    let sc = sincos_d(lat.x);
    let r = radii_sc(sc.x);
    let hh = df_f(h);
    return GeoDf(df_add_f(lat, d.x / (r.x + hh)), df_add_f(lon, d.y / ((r.y + hh) * sc.y)), df_add_f(h, -d.z));
}
