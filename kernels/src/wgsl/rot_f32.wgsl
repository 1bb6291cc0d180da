// Rotation helpers for the f32 kernels (mirror of rot.wgsl; cross3 is mech.wgsl's). Quaternions
// vec4(w, x, y, z). Names as rot.wgsl's (see math_f32.wgsl); the df64 ones without an f64
// counterpart end in `_df`.

fn skew_d(a: vec3<f32>) -> mat3x3<f32> {
    return mat3x3<f32>(
        vec3<f32>(0.0f, a.z, -a.y),
        vec3<f32>(-a.z, 0.0f, a.x),
        vec3<f32>(a.y, -a.x, 0.0f),
    );
}

fn cross3(a: vec3<f32>, b: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}

fn quat_mul(a: vec4<f32>, b: vec4<f32>) -> vec4<f32> {
    return vec4<f32>(
        a.x * b.x - a.y * b.y - a.z * b.z - a.w * b.w,
        a.x * b.y + a.y * b.x + a.z * b.w - a.w * b.z,
        a.x * b.z - a.y * b.w + a.z * b.x + a.w * b.y,
        a.x * b.w + a.y * b.z - a.z * b.y + a.w * b.x,
    );
}

fn dcm_from_quat(q: vec4<f32>) -> mat3x3<f32> {
    let w = q.x;
    let x = q.y;
    let y = q.z;
    let z = q.w;
    let xx = x * x;
    let yy = y * y;
    let zz = z * z;
    let xy = x * y;
    let xz = x * z;
    let yz = y * z;
    let wx = w * x;
    let wy = w * y;
    let wz = w * z;
    return mat3x3<f32>(
        vec3<f32>(1.0f - 2.0f * (yy + zz), 2.0f * (xy + wz), 2.0f * (xz - wy)),
        vec3<f32>(2.0f * (xy - wz), 1.0f - 2.0f * (xx + zz), 2.0f * (yz + wx)),
        vec3<f32>(2.0f * (xz + wy), 2.0f * (yz - wx), 1.0f - 2.0f * (xx + yy)),
    );
}

fn euler_from_dcm(c: mat3x3<f32>) -> vec3<f32> {
    let c20 = c[0][2];
    let c21 = c[1][2];
    let c22 = c[2][2];
    let pitch = atan2_d(-c20, sqrt(c21 * c21 + c22 * c22));
    let roll = atan2_d(c21, c22);
    let yaw = atan2_d(c[0][1], c[0][0]);
    return vec3<f32>(roll, pitch, yaw);
}

// q ⊗ (0, v) in df64 (q, v df64): the part of a rotation update that must keep the small
// angle increments (1e-10 rad and below) that an f32 quaternion (ulp 6e-8) would drop.
fn quat_mul_vec_df(q: Df4, v: Df3) -> Df4 {
    let w = vec2<f32>(q.hi.x, q.lo.x);
    let qv = Df3(q.hi.yzw, q.lo.yzw);
    let s = df_sub(vec2<f32>(0.0f), df3_dot(qv, v));
    let r = df3_add(df3_scale(v, w), df3_cross(qv, v));
    return Df4(vec4<f32>(s.x, r.hi), vec4<f32>(s.y, r.lo));
}

// q ⊗ (0, v) ⊗ q* in df64 for a unit q: v + 2 q_v × (q_v × v + w v).
fn quat_rotate_df(q: Df4, v: Df3) -> Df3 {
    let w = vec2<f32>(q.hi.x, q.lo.x);
    let qv = Df3(q.hi.yzw, q.lo.yzw);
    let t = df3_add(df3_cross(qv, v), df3_scale(v, w));
    let u = df3_cross(qv, t);
    return df3_add(v, Df3(2.0f * u.hi, 2.0f * u.lo));
}

// The horizontal heading direction of a df64 quaternion: (C00, C10) = (1 − 2(y² + z²),
// 2(xy + wz)) ∝ (cos ψ, sin ψ), in df64.
struct HeadingDf {
    c: vec2<f32>,
    s: vec2<f32>,
}

fn heading_df(q: Df4) -> HeadingDf {
    let w = vec2<f32>(q.hi.x, q.lo.x);
    let x = vec2<f32>(q.hi.y, q.lo.y);
    let y = vec2<f32>(q.hi.z, q.lo.z);
    let z = vec2<f32>(q.hi.w, q.lo.w);
    let c = df_add_f(df_mul_f(df_add(df_mul(y, y), df_mul(z, z)), -2.0f), 1.0f);
    let s = df_mul_f(df_add(df_mul(x, y), df_mul(w, z)), 2.0f);
    return HeadingDf(c, s);
}

// wrap(ψ_b − ψ_a) = atan2(a × b, a · b), the products in df64
fn heading_diff_df(a: HeadingDf, b: HeadingDf) -> f32 {
    let cr = df_sub(df_mul(a.c, b.s), df_mul(a.s, b.c));
    let dt = df_add(df_mul(a.c, b.c), df_mul(a.s, b.s));
    return atan2_d(df_f(cr), df_f(dt));
}

// a direction turned by a small f32 angle d (|d| ≲ 0.1): cos d − 1 = −2 sin²(d/2)
fn dir_turn_df(a: HeadingDf, d: f32) -> HeadingDf {
    let sd = sin_d(d);
    let h = sin_d(0.5f * d);
    let cm1 = -2.0f * h * h;
    return HeadingDf(df_add_f(a.c, a.c.x * cm1 - a.s.x * sd), df_add_f(a.s, a.s.x * cm1 + a.c.x * sd));
}

// roll, pitch and yaw directions of a df64 quaternion: (C22, C21), (√(C21² + C22²), −C20),
// (C00, C10), as rot::euler_from_dcm's atan2 arguments
struct AttDirs {
    roll: HeadingDf,
    pitch: HeadingDf,
    yaw: HeadingDf,
}

fn att_dirs_df(q: Df4) -> AttDirs {
    let w = vec2<f32>(q.hi.x, q.lo.x);
    let x = vec2<f32>(q.hi.y, q.lo.y);
    let y = vec2<f32>(q.hi.z, q.lo.z);
    let z = vec2<f32>(q.hi.w, q.lo.w);
    let c20 = df_mul_f(df_sub(df_mul(x, z), df_mul(w, y)), 2.0f);
    let c21 = df_mul_f(df_add(df_mul(y, z), df_mul(w, x)), 2.0f);
    let c22 = df_add_f(df_mul_f(df_add(df_mul(x, x), df_mul(y, y)), -2.0f), 1.0f);
    let horiz = df_sqrt(df_add(df_mul(c21, c21), df_mul(c22, c22)));
    return AttDirs(HeadingDf(c22, c21), HeadingDf(horiz, -c20), heading_df(q));
}

// (1 + δc, v) ⊗ q with small δc and v (|v| ≲ 1e-3): q + f32 product of the small parts.
fn quat_small_left_df(dc: f32, v: vec3<f32>, q: Df4) -> Df4 {
    let d = quat_mul(vec4<f32>(dc, v), q.hi);
    return df4_add_f(q, d);
}

// Normalise a df64 quaternion: q·(1 − ε/2 + 3ε²/8), ε = |q|² − 1 (tiny after each step).
fn quat_normalize(q: Df4) -> Df4 {
    let qq = df4_mul(q, q);
    let n2 = df_add(df_add(vec2<f32>(qq.hi.x, qq.lo.x), vec2<f32>(qq.hi.y, qq.lo.y)), df_add(vec2<f32>(qq.hi.z, qq.lo.z), vec2<f32>(qq.hi.w, qq.lo.w)));
    let eps = df_f(df_add_f(n2, -1.0f));
    if (abs(eps) > 1e-3f) {
        // far from unit (not reached by the filter): plain f32 normalisation
        let h = q.hi / sqrt(eps + 1.0f);
        return Df4(h, vec4<f32>(0.0f));
    }
    let k = -0.5f * eps + 0.375f * eps * eps;
    return df4_add_f(q, q.hi * k);
}

// Quaternion of a small rotation vector as (δc, s·v) with c = 1 + δc: series of cos(a/2) − 1
// and sin(a/2)/a for a² < 0.01 (|a| < 0.1 rad, 20 rad/s at 200 Hz), else f32 sin/cos.
struct SmallQuat {
    dc: f32,
    // sin(a/2)/a − ½
    ds: f32,
}

fn small_quat_f(a2: f32) -> SmallQuat {
    if (a2 < 0.01f) {
        let dc = a2 * (-0.125f + a2 * (1.0f / 384.0f - a2 * (1.0f / 46080.0f - a2 / 10321920.0f)));
        let ds = a2 * (-1.0f / 48.0f + a2 * (1.0f / 3840.0f - a2 * (1.0f / 645120.0f)));
        return SmallQuat(dc, ds);
    }
    let a = sqrt(a2);
    let sc = sincos_d(0.5f * a);
    return SmallQuat(sc.y - 1.0f, sc.x / a - 0.5f);
}
