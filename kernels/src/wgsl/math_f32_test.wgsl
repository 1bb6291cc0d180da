// Test entry point of df64.wgsl and math_f32.wgsl. Input i: a = (a_hi, a_lo), b = (b_hi,
// b_lo) (df64 pairs). Output i (20 f32): two_sum(a_hi, b_hi), two_prod(a_hi, b_hi),
// a + b, a·b, a / b, √|a| (df64 pairs), then sin, cos, tan, atan of a_hi, atan2(b_hi, a_hi),
// asin(clamp(b_hi, −1, 1)), ln|a_hi|, wrap_pi(a_hi) in f32. The last input row holds df_one.

@group(0) @binding(0) var<storage, read> t_in: array<f32>;
@group(0) @binding(1) var<storage, read_write> t_out: array<f32>;

@compute @workgroup_size(64)
fn math_f32_eval(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    let n = arrayLength(&t_in) / 4u - 1u;
    df_init(t_in[4u * n]);
    if (i >= n) {
        return;
    }
    let a = vec2<f32>(t_in[4u * i], t_in[4u * i + 1u]);
    let b = vec2<f32>(t_in[4u * i + 2u], t_in[4u * i + 3u]);
    let o = 20u * i;
    let ts = two_sum(a.x, b.x);
    let tp = two_prod(a.x, b.x);
    let s = df_add(a, b);
    let p = df_mul(a, b);
    let q = df_div(a, b);
    let r = df_sqrt(vec2<f32>(abs(a.x), sign(a.x) * a.y));
    t_out[o] = ts.x;
    t_out[o + 1u] = ts.y;
    t_out[o + 2u] = tp.x;
    t_out[o + 3u] = tp.y;
    t_out[o + 4u] = s.x;
    t_out[o + 5u] = s.y;
    t_out[o + 6u] = p.x;
    t_out[o + 7u] = p.y;
    t_out[o + 8u] = q.x;
    t_out[o + 9u] = q.y;
    t_out[o + 10u] = r.x;
    t_out[o + 11u] = r.y;
    let x = a.x;
    let y = b.x;
    let sc = sincos_d(x);
    t_out[o + 12u] = sc.x;
    t_out[o + 13u] = sc.y;
    t_out[o + 14u] = tan_d(x);
    t_out[o + 15u] = atan_d(x);
    t_out[o + 16u] = atan2_d(y, x);
    t_out[o + 17u] = asin_d(clamp(y, -1.0f, 1.0f));
    t_out[o + 18u] = ln_d(abs(x));
    t_out[o + 19u] = wrap_pi_d(x);
}
