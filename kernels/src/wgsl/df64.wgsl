// Double-float ("df64") arithmetic on f32: a value is the unevaluated sum hi + lo of two f32
// with |lo| ≤ ½ ulp(hi) (about 48 significant bits). Scalars are vec2<f32>(hi, lo); vectors
// are Df3 / Df4 (hi and lo vectors). Built on the error-free transforms two_sum (Knuth, no
// branch) and two_prod (fma).
//
// SPIR-V arithmetic without the NoContraction decoration (which WGSL cannot express) is
// "inexact" to Mesa, and lavapipe compiles it with reassociation allowed: measured there,
// Knuth's two_sum came out with error term 0 and fma(a, b, −a·b) with 0 too (ffma is lowered
// to a multiply and an add). So:
//  * every intermediate of an error-free transform passes through `opq`, an identity the
//    compiler cannot see through (an xor of the bits with `df_zero_bits`, a 0 loaded at run
//    time), so it cannot be cancelled or reordered across;
//  * two_prod is Dekker's (Veltkamp split, no fma), exact under any fma lowering.
// Each entry point calls `df_init(one)` with a 1.0 read from a buffer the host fills. The
// test `math_library_matches_libm` (f32 instance) checks two_sum and two_prod bit for bit
// against Rust on the adapter. No loops (lavapipe's loop cap), no f64.

// 1.0 and 0 at run time, unknown to the compiler
var<private> df_one: f32;
var<private> df_zero_bits: u32;

fn df_init(one: f32) {
    df_one = one;
    df_zero_bits = bitcast<u32>(one) ^ 0x3f800000u;
}

fn opq(x: f32) -> f32 {
    return bitcast<f32>(bitcast<u32>(x) ^ df_zero_bits);
}

fn opq3(x: vec3<f32>) -> vec3<f32> {
    return bitcast<vec3<f32>>(bitcast<vec3<u32>>(x) ^ vec3<u32>(df_zero_bits));
}

fn opq4(x: vec4<f32>) -> vec4<f32> {
    return bitcast<vec4<f32>>(bitcast<vec4<u32>>(x) ^ vec4<u32>(df_zero_bits));
}

struct Df3 {
    hi: vec3<f32>,
    lo: vec3<f32>,
}

struct Df4 {
    hi: vec4<f32>,
    lo: vec4<f32>,
}

// s + e = a + b exactly
fn two_sum(a: f32, b: f32) -> vec2<f32> {
    let s = opq(a + b);
    let bb = opq(s - a);
    return vec2<f32>(s, opq(a - opq(s - bb)) + opq(b - bb));
}

// s + e = a + b exactly, for |a| ≥ |b|
fn quick_two_sum(a: f32, b: f32) -> vec2<f32> {
    let s = opq(a + b);
    return vec2<f32>(s, b - opq(s - a));
}

// Veltkamp split: a = hi + lo, 12 significant bits each
fn df_split(a: f32) -> vec2<f32> {
    let c = opq(4097.0f * a);
    let hi = opq(c - opq(c - a));
    return vec2<f32>(hi, a - hi);
}

// p + e = a·b exactly (Dekker)
fn two_prod(a: f32, b: f32) -> vec2<f32> {
    let p = opq(a * b);
    let x = df_split(a);
    let y = df_split(b);
    let e1 = opq(x.x * y.x - p);
    let e2 = opq(e1 + x.x * y.y);
    let e3 = opq(e2 + x.y * y.x);
    return vec2<f32>(p, e3 + x.y * y.y);
}

fn df(x: f32) -> vec2<f32> {
    return vec2<f32>(x, 0.0f);
}

// the nearest f32
fn df_f(a: vec2<f32>) -> f32 {
    return a.x + a.y;
}

fn df_add(a: vec2<f32>, b: vec2<f32>) -> vec2<f32> {
    let s = two_sum(a.x, b.x);
    let t = two_sum(a.y, b.y);
    let u = quick_two_sum(s.x, s.y + t.x);
    return quick_two_sum(u.x, u.y + t.y);
}

fn df_sub(a: vec2<f32>, b: vec2<f32>) -> vec2<f32> {
    return df_add(a, -b);
}

fn df_add_f(a: vec2<f32>, b: f32) -> vec2<f32> {
    let s = two_sum(a.x, b);
    return quick_two_sum(s.x, s.y + a.y);
}

fn df_mul(a: vec2<f32>, b: vec2<f32>) -> vec2<f32> {
    let p = two_prod(a.x, b.x);
    return quick_two_sum(p.x, p.y + (a.x * b.y + a.y * b.x));
}

fn df_mul_f(a: vec2<f32>, b: f32) -> vec2<f32> {
    let p = two_prod(a.x, b);
    return quick_two_sum(p.x, p.y + a.y * b);
}

fn df_div(a: vec2<f32>, b: vec2<f32>) -> vec2<f32> {
    let q1 = a.x / b.x;
    let r = df_sub(a, df_mul_f(b, q1));
    let q2 = r.x / b.x;
    let r2 = df_sub(r, df_mul_f(b, q2));
    let q3 = r2.x / b.x;
    return df_add_f(quick_two_sum(q1, q2), q3);
}

fn df_div_f(a: vec2<f32>, b: f32) -> vec2<f32> {
    return df_div(a, df(b));
}

fn df_sqrt(a: vec2<f32>) -> vec2<f32> {
    if (!(a.x > 0.0f)) {
        return vec2<f32>(sqrt(a.x), 0.0f);
    }
    let x = sqrt(a.x);
    // one Newton step on the df64 residual: √a ≈ x + (a − x²)/(2x)
    let r = df_sub(a, two_prod(x, x));
    return quick_two_sum(x, r.x / (2.0f * x));
}

fn df_lt(a: vec2<f32>, b: vec2<f32>) -> bool {
    return a.x < b.x || (a.x == b.x && a.y < b.y);
}

fn df_le(a: vec2<f32>, b: vec2<f32>) -> bool {
    return a.x < b.x || (a.x == b.x && a.y <= b.y);
}

fn df_gt(a: vec2<f32>, b: vec2<f32>) -> bool {
    return df_lt(b, a);
}

fn df_ge(a: vec2<f32>, b: vec2<f32>) -> bool {
    return df_le(b, a);
}

// ---- vectors (componentwise; the same formulas on vec3/vec4)
fn df3(hi: vec3<f32>) -> Df3 {
    return Df3(hi, vec3<f32>(0.0f));
}

fn df3_f(a: Df3) -> vec3<f32> {
    return a.hi + a.lo;
}

fn two_sum3(a: vec3<f32>, b: vec3<f32>) -> Df3 {
    let s = opq3(a + b);
    let bb = opq3(s - a);
    return Df3(s, opq3(a - opq3(s - bb)) + opq3(b - bb));
}

fn quick_two_sum3(a: vec3<f32>, b: vec3<f32>) -> Df3 {
    let s = opq3(a + b);
    return Df3(s, b - opq3(s - a));
}

fn two_prod3(a: vec3<f32>, b: vec3<f32>) -> Df3 {
    let p = opq3(a * b);
    let ca = opq3(4097.0f * a);
    let ah = opq3(ca - opq3(ca - a));
    let al = a - ah;
    let cb = opq3(4097.0f * b);
    let bh = opq3(cb - opq3(cb - b));
    let bl = b - bh;
    let e1 = opq3(ah * bh - p);
    let e2 = opq3(e1 + ah * bl);
    let e3 = opq3(e2 + al * bh);
    return Df3(p, e3 + al * bl);
}

fn df3_add(a: Df3, b: Df3) -> Df3 {
    let s = two_sum3(a.hi, b.hi);
    let t = two_sum3(a.lo, b.lo);
    let u = quick_two_sum3(s.hi, s.lo + t.hi);
    return quick_two_sum3(u.hi, u.lo + t.lo);
}

fn df3_neg(a: Df3) -> Df3 {
    return Df3(-a.hi, -a.lo);
}

fn df3_sub(a: Df3, b: Df3) -> Df3 {
    return df3_add(a, df3_neg(b));
}

fn df3_add_f(a: Df3, b: vec3<f32>) -> Df3 {
    let s = two_sum3(a.hi, b);
    return quick_two_sum3(s.hi, s.lo + a.lo);
}

// componentwise product
fn df3_mul(a: Df3, b: Df3) -> Df3 {
    let p = two_prod3(a.hi, b.hi);
    return quick_two_sum3(p.hi, p.lo + (a.hi * b.lo + a.lo * b.hi));
}

// times a df64 scalar
fn df3_scale(a: Df3, k: vec2<f32>) -> Df3 {
    let kh = vec3<f32>(k.x);
    let p = two_prod3(a.hi, kh);
    return quick_two_sum3(p.hi, p.lo + (a.hi * k.y + a.lo * kh));
}

// times an f32 scalar
fn df3_scale_f(a: Df3, k: f32) -> Df3 {
    let kh = vec3<f32>(k);
    let p = two_prod3(a.hi, kh);
    return quick_two_sum3(p.hi, p.lo + a.lo * kh);
}

fn df3_x(a: Df3) -> vec2<f32> {
    return vec2<f32>(a.hi.x, a.lo.x);
}

fn df3_y(a: Df3) -> vec2<f32> {
    return vec2<f32>(a.hi.y, a.lo.y);
}

fn df3_z(a: Df3) -> vec2<f32> {
    return vec2<f32>(a.hi.z, a.lo.z);
}

fn df3_sum(a: Df3) -> vec2<f32> {
    return df_add(df_add(df3_x(a), df3_y(a)), df3_z(a));
}

fn df3_dot(a: Df3, b: Df3) -> vec2<f32> {
    return df3_sum(df3_mul(a, b));
}

fn df3_cross(a: Df3, b: Df3) -> Df3 {
    let a1 = Df3(a.hi.yzx, a.lo.yzx);
    let b2 = Df3(b.hi.zxy, b.lo.zxy);
    let a2 = Df3(a.hi.zxy, a.lo.zxy);
    let b1 = Df3(b.hi.yzx, b.lo.yzx);
    return df3_sub(df3_mul(a1, b2), df3_mul(a2, b1));
}

fn two_sum4(a: vec4<f32>, b: vec4<f32>) -> Df4 {
    let s = opq4(a + b);
    let bb = opq4(s - a);
    return Df4(s, opq4(a - opq4(s - bb)) + opq4(b - bb));
}

fn quick_two_sum4(a: vec4<f32>, b: vec4<f32>) -> Df4 {
    let s = opq4(a + b);
    return Df4(s, b - opq4(s - a));
}

fn two_prod4(a: vec4<f32>, b: vec4<f32>) -> Df4 {
    let p = opq4(a * b);
    let ca = opq4(4097.0f * a);
    let ah = opq4(ca - opq4(ca - a));
    let al = a - ah;
    let cb = opq4(4097.0f * b);
    let bh = opq4(cb - opq4(cb - b));
    let bl = b - bh;
    let e1 = opq4(ah * bh - p);
    let e2 = opq4(e1 + ah * bl);
    let e3 = opq4(e2 + al * bh);
    return Df4(p, e3 + al * bl);
}

fn df4_add(a: Df4, b: Df4) -> Df4 {
    let s = two_sum4(a.hi, b.hi);
    let t = two_sum4(a.lo, b.lo);
    let u = quick_two_sum4(s.hi, s.lo + t.hi);
    return quick_two_sum4(u.hi, u.lo + t.lo);
}

fn df4_add_f(a: Df4, b: vec4<f32>) -> Df4 {
    let s = two_sum4(a.hi, b);
    return quick_two_sum4(s.hi, s.lo + a.lo);
}

fn df4_mul(a: Df4, b: Df4) -> Df4 {
    let p = two_prod4(a.hi, b.hi);
    return quick_two_sum4(p.hi, p.lo + (a.hi * b.lo + a.lo * b.hi));
}

fn df4_f(a: Df4) -> vec4<f32> {
    return a.hi + a.lo;
}

// ---- exact times (gpu_layout::split_time): t = c + f with c a multiple of the drive's time
// unit u (exact in f32) and f ∈ [0, u) a df64 that holds the f64 stamp's low bits exactly.
struct Time {
    c: f32,
    f: vec2<f32>,
}

fn time_of(a: array<f32, 3>) -> Time {
    return Time(a[0], vec2<f32>(a[1], a[2]));
}

fn time_arr(t: Time) -> array<f32, 3> {
    return array<f32, 3>(t.c, t.f.x, t.f.y);
}

// a − b in seconds as df64 (exact for the differences the filter forms: steps, windows,
// intervals)
fn time_diff(a: Time, b: Time) -> vec2<f32> {
    return df_add_f(df_sub(a.f, b.f), a.c - b.c);
}

fn time_lt(a: Time, b: Time) -> bool {
    return a.c < b.c || (a.c == b.c && df_lt(a.f, b.f));
}

fn time_le(a: Time, b: Time) -> bool {
    return a.c < b.c || (a.c == b.c && df_le(a.f, b.f));
}

// t + d (d in seconds, df64, |d| ≪ 2²³·u), renormalised to f ∈ [0, u): the end of a coast step
// across a recording gap and the coast's end t_end − nominal (FilterCore::begin_imu /
// next_coast); not rounded to a stamp grid (the CPU rounds t + d to its f64 grid: ~1 ulp).
fn time_add(t: Time, d: vec2<f32>, u: f32) -> Time {
    let s = df_add(t.f, d);
    let k = floor(s.x / u);
    return time_renorm(t.c + k * u, df_add_f(s, -k * u), u);
}

// The CPU's t − τ: the exact difference rounded to the nearest point of the f64 grid g of t
// (`gpu_layout::time_grid`, a power of two), renormalised to f ∈ [0, u).
fn time_sub_round(t: Time, tau: Time, g: f32, u: f32) -> Time {
    let c = t.c - tau.c;
    let q = df_mul_f(df_sub(t.f, tau.f), 1.0f / g);
    let h = round(q.x);
    let r = round(df_f(df_add_f(vec2<f32>(q.x - h, 0.0f), q.y)));
    return time_renorm(c, df_mul_f(two_sum(h, r), g), u);
}

// (c, f) with f moved into [0, u) by one unit u either way (f within one u of it).
fn time_renorm(c0: f32, f0: vec2<f32>, u: f32) -> Time {
    var c = c0;
    var f = f0;
    if (f.x < 0.0f) {
        f = df_add_f(f, u);
        c = c - u;
    }
    if (!df_lt(f, vec2<f32>(u, 0.0f))) {
        f = df_add_f(f, -u);
        c = c + u;
    }
    return Time(c, f);
}
