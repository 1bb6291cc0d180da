// Double-float ("df64") arithmetic on f32: a value is the unevaluated sum hi + lo of two f32
// with |lo| ≤ ½ ulp(hi) (about 48 significant bits). Scalars are vec2<f32>(hi, lo); vectors
// are Df3 / Df4 (hi and lo vectors). Built on the error-free transforms two_sum (Knuth, no
// branch) and two_prod (fma). They rely on IEEE f32 addition without reassociation; the
// test `df64_primitives_match_f64` checks them on the adapter against Rust f64.
// No loops (lavapipe's loop cap), no f64.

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
    let s = a + b;
    let bb = s - a;
    let e = (a - (s - bb)) + (b - bb);
    return vec2<f32>(s, e);
}

// s + e = a + b exactly, for |a| ≥ |b|
fn quick_two_sum(a: f32, b: f32) -> vec2<f32> {
    let s = a + b;
    return vec2<f32>(s, b - (s - a));
}

// p + e = a·b exactly
fn two_prod(a: f32, b: f32) -> vec2<f32> {
    let p = a * b;
    return vec2<f32>(p, fma(a, b, -p));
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
    let s = a + b;
    let bb = s - a;
    return Df3(s, (a - (s - bb)) + (b - bb));
}

fn quick_two_sum3(a: vec3<f32>, b: vec3<f32>) -> Df3 {
    let s = a + b;
    return Df3(s, b - (s - a));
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
    let p = a.hi * b.hi;
    let e = fma(a.hi, b.hi, -p);
    return quick_two_sum3(p, e + (a.hi * b.lo + a.lo * b.hi));
}

// times a df64 scalar
fn df3_scale(a: Df3, k: vec2<f32>) -> Df3 {
    let kh = vec3<f32>(k.x);
    let p = a.hi * kh;
    let e = fma(a.hi, kh, -p);
    return quick_two_sum3(p, e + (a.hi * k.y + a.lo * kh));
}

// times an f32 scalar
fn df3_scale_f(a: Df3, k: f32) -> Df3 {
    let kh = vec3<f32>(k);
    let p = a.hi * kh;
    let e = fma(a.hi, kh, -p);
    return quick_two_sum3(p, e + a.lo * kh);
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
    let s = a + b;
    let bb = s - a;
    return Df4(s, (a - (s - bb)) + (b - bb));
}

fn quick_two_sum4(a: vec4<f32>, b: vec4<f32>) -> Df4 {
    let s = a + b;
    return Df4(s, b - (s - a));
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
    let p = a.hi * b.hi;
    let e = fma(a.hi, b.hi, -p);
    return quick_two_sum4(p, e + (a.hi * b.lo + a.lo * b.hi));
}

fn df4_f(a: Df4) -> vec4<f32> {
    return a.hi + a.lo;
}
