// f32 elementary functions for the f32 kernels: our own polynomials rather than the
// GLSL.std.450 ones, whose precision Vulkan leaves loose (sin/cos: 2⁻¹¹ absolute; atan2:
// 4096 ulp). Same algorithms as math.wgsl with fewer terms; constants MATH_* from
// `shader::prelude_f32()`. Straight-line code, no loops. Accuracy (test
// `math_library_matches_libm`, f32 instance): about 1-2 ulp of f32.
// Names: the f32 library (math/earth/rot/mech_f32.wgsl) names its functions, structs and
// constants as the f64 library does (sincos_d, MATH_PI, …: the f64 names, `_d` suffix
// included, which here only tells the library's function from the builtin), so filter.wgsl
// calls one set of names; a function with df64 arguments has the f64 one's name where it
// computes the same thing (geodetic_plus_ned, ned_offset_m, quat_normalize, mech_step), and
// its own `_df` name where the f64 library has no counterpart.

fn sin_kernel_d(r: f32) -> f32 {
    // |r| ≤ π/4, to r¹¹ (first omitted term < 1e-11)
    let z = r * r;
    var p = MATH_INV_FACT_11;
    p = fma(p, -z, MATH_INV_FACT_9);
    p = fma(p, -z, MATH_INV_FACT_7);
    p = fma(p, -z, MATH_INV_FACT_5);
    p = fma(p, -z, MATH_INV_FACT_3);
    return fma(r * z, -p, r);
}

fn cos_kernel_d(r: f32) -> f32 {
    // to r¹² (first omitted term < 2e-10)
    let z = r * r;
    var p = MATH_INV_FACT_12;
    p = fma(p, -z, MATH_INV_FACT_10);
    p = fma(p, -z, MATH_INV_FACT_8);
    p = fma(p, -z, MATH_INV_FACT_6);
    p = fma(p, -z, MATH_INV_FACT_4);
    let hz = 0.5f * z;
    let w = 1.0f - hz;
    return w + (((1.0f - w) - hz) + z * z * p);
}

// (sin x, cos x); π/2 is split in three parts, the first two of 16 significant bits, so
// n·MATH_PIO2_1 is exact for |n| < 2⁸ (|x| < 400 rad).
fn sincos_d(x: f32) -> vec2<f32> {
    let n = floor(x * MATH_TWO_OVER_PI + 0.5f);
    // (opq: the compiler may reassociate, which would undo the Cody-Waite order)
    let r = opq(opq(x - n * MATH_PIO2_1) - n * MATH_PIO2_2) - n * MATH_PIO2_3;
    let s = sin_kernel_d(r);
    let c = cos_kernel_d(r);
    let q = n - 4.0f * floor(n * 0.25f);
    if (q < 0.5f) {
        return vec2<f32>(s, c);
    } else if (q < 1.5f) {
        return vec2<f32>(c, -s);
    } else if (q < 2.5f) {
        return vec2<f32>(-s, -c);
    }
    return vec2<f32>(-c, s);
}

fn sin_d(x: f32) -> f32 {
    return sincos_d(x).x;
}

fn cos_d(x: f32) -> f32 {
    return sincos_d(x).y;
}

fn tan_d(x: f32) -> f32 {
    let sc = sincos_d(x);
    return sc.x / sc.y;
}

fn atan_kernel_d(u: f32) -> f32 {
    // |u| ≤ tan(π/16), to u¹³
    let z = u * u;
    var p = MATH_INV_ODD_13;
    p = fma(p, -z, MATH_INV_ODD_11);
    p = fma(p, -z, MATH_INV_ODD_9);
    p = fma(p, -z, MATH_INV_ODD_7);
    p = fma(p, -z, MATH_INV_ODD_5);
    p = fma(p, -z, MATH_INV_ODD_3);
    return fma(u * z, -p, u);
}

fn atan_pos_d(a: f32) -> f32 {
    var t = a;
    var base = 0.0f;
    var sign = 1.0f;
    if (a > 1.0f) {
        t = 1.0f / a;
        base = MATH_PI_2;
        sign = -1.0f;
    }
    var base2 = 0.0f;
    if (t > MATH_TAN_PI_8) {
        t = (t - 1.0f) / (t + 1.0f);
        base2 = MATH_PI_4;
    }
    let u = t / (1.0f + sqrt(fma(t, t, 1.0f)));
    let at = base2 + 2.0f * atan_kernel_d(u);
    return base + sign * at;
}

fn atan_d(x: f32) -> f32 {
    if (x < 0.0f) {
        return -atan_pos_d(-x);
    }
    return atan_pos_d(x);
}

fn atan2_d(y: f32, x: f32) -> f32 {
    let ay = abs(y);
    let ax = abs(x);
    var a: f32;
    if (ax == 0.0f && ay == 0.0f) {
        a = 0.0f;
    } else if (ay <= ax) {
        a = atan_pos_d(ay / ax);
    } else {
        a = MATH_PI_2 - atan_pos_d(ax / ay);
    }
    if (x < 0.0f) {
        a = MATH_PI - a;
    }
    if (y < 0.0f) {
        a = -a;
    }
    return a;
}

fn asin_d(x: f32) -> f32 {
    return atan2_d(x, sqrt((1.0f - x) * (1.0f + x)));
}

// ln x for normal x > 0: x = m·2^e, m in [√½, √2), ln m = 2 atanh s, series to s¹⁵.
fn ln_d(x: f32) -> f32 {
    var m = x;
    var e = 0.0f;
    if (m >= MATH_TWO_P64) { m = m * MATH_TWO_M64; e = e + 64.0f; }
    if (m >= MATH_TWO_P32) { m = m * MATH_TWO_M32; e = e + 32.0f; }
    if (m >= MATH_TWO_P16) { m = m * MATH_TWO_M16; e = e + 16.0f; }
    if (m >= MATH_TWO_P8) { m = m * MATH_TWO_M8; e = e + 8.0f; }
    if (m >= 16.0f) { m = m * 0.0625f; e = e + 4.0f; }
    if (m >= 4.0f) { m = m * 0.25f; e = e + 2.0f; }
    if (m >= 2.0f) { m = m * 0.5f; e = e + 1.0f; }
    if (m < MATH_TWO_M63) { m = m * MATH_TWO_P64; e = e - 64.0f; }
    if (m < MATH_TWO_M31) { m = m * MATH_TWO_P32; e = e - 32.0f; }
    if (m < MATH_TWO_M15) { m = m * MATH_TWO_P16; e = e - 16.0f; }
    if (m < MATH_TWO_M7) { m = m * MATH_TWO_P8; e = e - 8.0f; }
    if (m < 0.125f) { m = m * 16.0f; e = e - 4.0f; }
    if (m < 0.5f) { m = m * 4.0f; e = e - 2.0f; }
    if (m < 1.0f) { m = m * 2.0f; e = e - 1.0f; }
    if (m > MATH_SQRT_2) { m = m * 0.5f; e = e + 1.0f; }
    let s = (m - 1.0f) / (m + 1.0f);
    let z = s * s;
    var p = MATH_INV_ODD_15;
    p = fma(p, z, MATH_INV_ODD_13);
    p = fma(p, z, MATH_INV_ODD_11);
    p = fma(p, z, MATH_INV_ODD_9);
    p = fma(p, z, MATH_INV_ODD_7);
    p = fma(p, z, MATH_INV_ODD_5);
    p = fma(p, z, MATH_INV_ODD_3);
    let lm = 2.0f * fma(s * z, p, s);
    return fma(e, MATH_LN2_HI, fma(e, MATH_LN2_LO, lm));
}

fn wrap_pi_d(a: f32) -> f32 {
    let k = a / MATH_TWO_PI;
    var n = floor(k);
    if (k < 0.0f) {
        n = ceil(k);
    }
    var x = a - n * MATH_TWO_PI;
    if (x > MATH_PI) {
        x = x - MATH_TWO_PI;
    } else if (x <= -MATH_PI) {
        x = x + MATH_TWO_PI;
    }
    return x;
}
