// The f32 variant of filter.wgsl (for adapters without SHADER_F64): the same algorithm,
// statement for statement, with
//  * times exact on the f64 grid (Time of df64.wgsl: t − τ rounded as the CPU rounds it);
//  * whole values in df64 (vec2<f32> hi + lo, Df3, Df4 of df64.wgsl): geodetic positions,
//    velocity, the attitude quaternion (mech_f32.wgsl),
//    IMU increments and their bias/scale corrections, the static detector's window sums, the
//    interval comparisons, the metric and innovation accumulators;
//  * the ZIHR innovation and the attitude errors against truth as angles between df64
//    direction vectors (rot_f32.wgsl), not differences of f32 angles;
//  * the covariance as a compensated f32 pair (cov + cov_lo): propagation and the Joseph
//    update compute only P's change, in f32, and add it by two_sum (cov_acc), so the small
//    per-step changes are not rounded into P's ulp (docs/gpu.md, "Compensated covariance");
//  * the gains, innovations and P's changes in f32, with the bias and scale-factor error states
//    in the units of gpu_layout::f32_scale (F32_SCALE_*: δx_stored = δx / s), so Φ's blocks
//    that couple them to velocity/attitude are multiplied by s, the ZIHR row by s_bg, the
//    feedback by s, and Q / P₀ are scaled on the host.
// Needs df64.wgsl, math_f32.wgsl, earth_f32.wgsl, rot_f32.wgsl, mech_f32.wgsl and the f32
// prelude/structs.

@group(0) @binding(0) var<uniform> fd: GpuFilterDispatchF32;
@group(0) @binding(1) var<storage, read> f_params: array<GpuParamsF32>;
@group(0) @binding(2) var<storage, read> f_imu: array<GpuImuF32>;
@group(0) @binding(3) var<storage, read> f_gnss: array<GpuGnssF32>;
@group(0) @binding(4) var<storage, read> f_truth: array<GpuTruthF32>;
@group(0) @binding(5) var<storage, read_write> f_nav: array<GpuNavF32>;
@group(0) @binding(6) var<storage, read_write> f_cov: array<f32>;
@group(0) @binding(7) var<storage, read_write> f_state: array<GpuFilterStateF32>;
@group(0) @binding(8) var<storage, read_write> f_win: array<f32>;
@group(0) @binding(9) var<storage, read_write> f_traj: array<GpuTrajPointF32>;

// DIV_* (DivergenceReason codes), GATE_STORM_LEN, PF_* (GpuParams flags), GNSS_* (GpuGnss
// flags) and NONE_U32 come from the generated prelude.
const NO_BLOCK: u32 = 99u;

// ---- per-invocation working copies
// P = cov + cov_lo (compensated: every change of P is computed in f32 and added to the
// (hi, lo) pair by two_sum, so the small per-step increments are not rounded into P's
// ulp; see propagate_cov)
var<private> cov: array<mat3x3<f32>, 49>;
var<private> cov_lo: array<mat3x3<f32>, 49>;
var<private> scratch: array<mat3x3<f32>, 49>;
var<private> nav: NavF;
var<private> mem: MechMemF;
var<private> st: GpuFilterStateF32;
var<private> prm: GpuParamsF32;
var<private> inst: u32;

fn v3a(a: array<f32, 3>) -> vec3<f32> {
    return vec3<f32>(a[0], a[1], a[2]);
}

fn d2(a: array<f32, 2>) -> vec2<f32> {
    return vec2<f32>(a[0], a[1]);
}

fn a2(v: vec2<f32>) -> array<f32, 2> {
    return array<f32, 2>(v.x, v.y);
}

fn a3(v: vec3<f32>) -> array<f32, 3> {
    return array<f32, 3>(v.x, v.y, v.z);
}

// f32 views of the df64 navigation state (enough for Jacobians, rates and measurement models)
fn nav_vel() -> vec3<f32> {
    return df3_f(nav.vel);
}

fn nav_dcm() -> mat3x3<f32> {
    return dcm_from_quat_f(df4_f(nav.q));
}

fn ierr(k: u32) -> vec3<f32> {
    return vec3<f32>(st.imu_err[3u * k], st.imu_err[3u * k + 1u], st.imu_err[3u * k + 2u]);
}

fn set_ierr(k: u32, v: vec3<f32>) {
    st.imu_err[3u * k] = v.x;
    st.imu_err[3u * k + 1u] = v.y;
    st.imu_err[3u * k + 2u] = v.z;
}

fn diag3(d: vec3<f32>) -> mat3x3<f32> {
    return mat3x3<f32>(vec3<f32>(d.x, 0.0f, 0.0f), vec3<f32>(0.0f, d.y, 0.0f), vec3<f32>(0.0f, 0.0f, d.z));
}

fn is_finite_f(x: f32) -> bool {
    // NaN fails both comparisons; ±inf fails the bound
    return abs(x) <= 3.4e38f;
}

fn flag(reason: u32) {
    if (st.div_reason == 0u) {
        st.div_reason = reason;
        st.div_step = st.step;
        st.div_t_s = st.t_s;
    }
}

fn diverged() -> bool {
    return st.div_reason != 0u;
}

// ---------------------------------------------------------------- covariance propagation
// G = F·dt by blocks (ekf::system_matrix), for the current nav and corrected f^b, ω^b.
struct GBlocks {
    rr: mat3x3<f32>,
    vr: mat3x3<f32>,
    vv: mat3x3<f32>,
    vp: mat3x3<f32>,
    vba: mat3x3<f32>,
    vsa: mat3x3<f32>,
    pr: mat3x3<f32>,
    pv: mat3x3<f32>,
    pp: mat3x3<f32>,
    pbg: mat3x3<f32>,
    psg: mat3x3<f32>,
    // −dt/T per Gauss-Markov group (Φ's diagonal there is 1 − dt/T)
    gm: vec4<f32>,
    dt: f32,
}

// m from row-major entries
fn m3(a: f32, b: f32, c: f32, d: f32, e: f32, f: f32, g: f32, h: f32, i: f32) -> mat3x3<f32> {
    return mat3x3<f32>(vec3<f32>(a, d, g), vec3<f32>(b, e, h), vec3<f32>(c, f, i));
}

fn system_blocks(f_b: vec3<f32>, w_b: vec3<f32>, dt: f32) -> GBlocks {
    var g: GBlocks;
    let lat = nav.lat.x;
    let h = df_f(nav.h);
    let sc = sincos_f(lat);
    let r = radii_sc_f(sc.x);
    let rm = r.x;
    let rn = r.y;
    let rmh = rm + h;
    let rnh = rn + h;
    let v_n = nav_vel();
    let vn = v_n.x;
    let ve = v_n.y;
    let vd = v_n.z;
    let sl = sc.x;
    let cl = sc.y;
    let tl = sl / cl;
    let wie = EARTH_WIE_RAD_S;
    let grav = normal_gravity_sc_f(sl, h);
    let c = nav_dcm();

    g.rr = m3(-vd / rmh, 0.0f, vn / rmh,
              ve * tl / rnh, -(vd + vn * tl) / rnh, ve / rnh,
              0.0f, 0.0f, 0.0f) * dt;
    g.vr = m3(-2.0f * ve * wie * cl / rmh - ve * ve / (rnh * rmh * cl * cl),
              0.0f,
              vn * vd / (rmh * rmh) - ve * ve * tl / (rnh * rnh),
              2.0f * wie * (vn * cl - vd * sl) / rmh + vn * ve / (rnh * rmh * cl * cl),
              0.0f,
              (ve * vd + vn * ve * tl) / (rnh * rnh),
              2.0f * wie * ve * sl / rmh,
              0.0f,
              -ve * ve / (rnh * rnh) - vn * vn / (rmh * rmh) + 2.0f * grav / (sqrt(rm * rn) + h)) * dt;
    g.vv = m3(vd / rmh,
              -2.0f * (wie * sl + ve * tl / rnh),
              vn / rmh,
              2.0f * wie * sl + ve * tl / rnh,
              (vd + vn * tl) / rnh,
              2.0f * wie * cl + ve / rnh,
              -2.0f * vn / rmh,
              -2.0f * (wie * cl + ve / rnh),
              0.0f) * dt;
    let f_n = c * f_b;
    g.vp = skew_f(f_n) * dt;
    // (scaled states: the columns of BA and SA carry their scale)
    g.vba = c * (-dt * F32_SCALE_BA);
    g.vsa = (c * diag3(f_b)) * (-dt * F32_SCALE_SA);
    g.pr = m3(-wie * sl / rmh, 0.0f, ve / (rnh * rnh),
              0.0f, 0.0f, -vn / (rmh * rmh),
              -wie * cl / rmh - ve / (rmh * rnh * cl * cl), 0.0f, -ve * tl / (rnh * rnh)) * dt;
    g.pv = m3(0.0f, 1.0f / rnh, 0.0f, -1.0f / rmh, 0.0f, 0.0f, 0.0f, -tl / rnh, 0.0f) * dt;
    let w_in = earth_rate_sc_f(sc) + transport_rate_sc_f(r, tl, h, v_n);
    g.pp = skew_f(w_in) * (-dt);
    g.pbg = c * (dt * F32_SCALE_BG);
    g.psg = (c * diag3(w_b)) * (dt * F32_SCALE_SG);
    let ct = vec4<f32>(prm.corr_time_s[0], prm.corr_time_s[1], prm.corr_time_s[2], prm.corr_time_s[3]);
    // Φ diagonal of the Gauss-Markov states: 1 + (−1/T)·dt, as ekf::propagate_covariance
    // f32: only the small part δ = −dt/T is stored (Φ = 1 + δ is applied as P + δP): 1 − 1.4e-6
    // rounded to f32 would be off by up to 9 % in δ, i.e. in the correlation time
    g.gm = (-1.0f / ct) * dt;
    g.dt = dt;
    return g;
}

// ½·dt·Q blocks (ekf::process_noise): VEL and ATT full blocks, the rest diagonal.
struct HalfQ {
    vel: mat3x3<f32>,
    att: mat3x3<f32>,
    bg: vec3<f32>,
    ba: vec3<f32>,
    sg: vec3<f32>,
    sa: vec3<f32>,
}

fn half_q_dt(dt: f32) -> HalfQ {
    var q: HalfQ;
    let c = nav_dcm();
    let vrw = v3a(prm.vrw_m_s_sqrt_s);
    let arw = v3a(prm.arw_rad_sqrt_s);
    let k = 0.5f * dt;
    q.vel = (c * diag3(vrw * vrw) * transpose(c)) * k;
    q.att = (c * diag3(arw * arw) * transpose(c)) * k;
    // σ in the scaled units (host-side conversion)
    let s_bg = v3a(prm.gyro_bias_std_scaled);
    let s_ba = v3a(prm.accel_bias_std_scaled);
    let s_sg = v3a(prm.gyro_scale_std_scaled);
    let s_sa = v3a(prm.accel_scale_std_scaled);
    q.bg = (2.0f * s_bg * s_bg / prm.corr_time_s[0]) * k;
    q.ba = (2.0f * s_ba * s_ba / prm.corr_time_s[1]) * k;
    q.sg = (2.0f * s_sg * s_sg / prm.corr_time_s[2]) * k;
    q.sa = (2.0f * s_sa * s_sa / prm.corr_time_s[3]) * k;
    return q;
}

// block k of P += d, compensated: (hi, lo) ← two_sum(hi, d + lo), so hi + lo = P + d up to the
// rounding of d + lo (≤ ½ ulp(d) + ulp(lo)); |lo| ≤ ½ ulp(hi) stays normalised.
fn cov_acc(k: u32, d: mat3x3<f32>) {
    let h = cov[k];
    let l = cov_lo[k];
    let c0 = two_sum3(h[0], d[0] + l[0]);
    let c1 = two_sum3(h[1], d[1] + l[1]);
    let c2 = two_sum3(h[2], d[2] + l[2]);
    cov[k] = mat3x3<f32>(c0.hi, c1.hi, c2.hi);
    cov_lo[k] = mat3x3<f32>(c0.lo, c1.lo, c2.lo);
}

fn add_half_q(q: HalfQ) {
    cov_acc(8u * B_VEL, q.vel);
    cov_acc(8u * B_ATT, q.att);
    cov_acc(8u * B_BG, diag3(q.bg));
    cov_acc(8u * B_BA, diag3(q.ba));
    cov_acc(8u * B_SG, diag3(q.sg));
    cov_acc(8u * B_SA, diag3(q.sa));
}

// P += ½(Δ + Δᵀ) with Δ in scratch[0..49), compensated; the lower blocks are the mirrors of
// the upper ones (hi and lo), so P stays exactly symmetric.
fn cov_add_sym_scratch() {
    for (var i = 0u; i < 7u; i = i + 1u) {
        cov_acc(8u * i, 0.5f * (scratch[8u * i] + transpose(scratch[8u * i])));
        for (var j = i + 1u; j < 7u; j = j + 1u) {
            cov_acc(7u * i + j, 0.5f * (scratch[7u * i + j] + transpose(scratch[7u * j + i])));
            cov[7u * j + i] = transpose(cov[7u * i + j]);
            cov_lo[7u * j + i] = transpose(cov_lo[7u * i + j]);
        }
    }
}

// P ← Φ (P + ½dtQ) Φᵀ + ½dtQ, symmetrised (ekf::propagate_covariance).
// f32: with Φ = I + G, only the change Δ = Φ A Φᵀ − A = D + (A + D) Gᵀ, D = G A, is computed
// (in f32, from A's hi part: its relative error ~1e-7 is of Δ, ~1e-5 of P per step), and added
// to P's (hi, lo) pair. Plain f32 (P ← Φ A Φᵀ rounded each step) rounds an increment of
// 1e-5…1e-7 of P to P's f32 grid (error ≤ ½ ulp = 3-6e-8 of P) every 5 ms: the bias, scale and attitude variances
// then follow their Q / Gauss-Markov balance with percent-level, systematic errors.
fn propagate_cov(g: GBlocks, q: HalfQ) {
    add_half_q(q);
    // scratch = D = G·A, one block column J at a time
    for (var j = 0u; j < 7u; j = j + 1u) {
        let a_r = cov[7u * B_POS + j];
        let a_v = cov[7u * B_VEL + j];
        let a_p = cov[7u * B_ATT + j];
        let a_bg = cov[7u * B_BG + j];
        let a_ba = cov[7u * B_BA + j];
        let a_sg = cov[7u * B_SG + j];
        let a_sa = cov[7u * B_SA + j];
        scratch[7u * B_POS + j] = g.rr * a_r + a_v * g.dt;
        scratch[7u * B_VEL + j] = g.vr * a_r + g.vv * a_v + g.vp * a_p + g.vba * a_ba + g.vsa * a_sa;
        scratch[7u * B_ATT + j] = g.pr * a_r + g.pv * a_v + g.pp * a_p + g.pbg * a_bg + g.psg * a_sg;
        scratch[7u * B_BG + j] = a_bg * g.gm.x;
        scratch[7u * B_BA + j] = a_ba * g.gm.y;
        scratch[7u * B_SG + j] = a_sg * g.gm.z;
        scratch[7u * B_SA + j] = a_sa * g.gm.w;
    }
    // scratch = Δ = D + M Gᵀ with M = Φ A = A + D, one block row I at a time:
    // (M Φᵀ − A)[I][J] = D[I][J] + Σ_K M[I][K] G[J][K]ᵀ
    let t_rr = transpose(g.rr);
    let t_vr = transpose(g.vr);
    let t_vv = transpose(g.vv);
    let t_vp = transpose(g.vp);
    let t_vba = transpose(g.vba);
    let t_vsa = transpose(g.vsa);
    let t_pr = transpose(g.pr);
    let t_pv = transpose(g.pv);
    let t_pp = transpose(g.pp);
    let t_pbg = transpose(g.pbg);
    let t_psg = transpose(g.psg);
    for (var i = 0u; i < 7u; i = i + 1u) {
        let d_r = scratch[7u * i + B_POS];
        let d_v = scratch[7u * i + B_VEL];
        let d_p = scratch[7u * i + B_ATT];
        let d_bg = scratch[7u * i + B_BG];
        let d_ba = scratch[7u * i + B_BA];
        let d_sg = scratch[7u * i + B_SG];
        let d_sa = scratch[7u * i + B_SA];
        let m_r = cov[7u * i + B_POS] + d_r;
        let m_v = cov[7u * i + B_VEL] + d_v;
        let m_p = cov[7u * i + B_ATT] + d_p;
        let m_bg = cov[7u * i + B_BG] + d_bg;
        let m_ba = cov[7u * i + B_BA] + d_ba;
        let m_sg = cov[7u * i + B_SG] + d_sg;
        let m_sa = cov[7u * i + B_SA] + d_sa;
        scratch[7u * i + B_POS] = d_r + m_r * t_rr + m_v * g.dt;
        scratch[7u * i + B_VEL] = d_v + m_r * t_vr + m_v * t_vv + m_p * t_vp + m_ba * t_vba + m_sa * t_vsa;
        scratch[7u * i + B_ATT] = d_p + m_r * t_pr + m_v * t_pv + m_p * t_pp + m_bg * t_pbg + m_sg * t_psg;
        scratch[7u * i + B_BG] = d_bg + m_bg * g.gm.x;
        scratch[7u * i + B_BA] = d_ba + m_ba * g.gm.y;
        scratch[7u * i + B_SG] = d_sg + m_sg * g.gm.z;
        scratch[7u * i + B_SA] = d_sa + m_sa * g.gm.w;
    }
    // P ← A + ½(Δ + Δᵀ) (the symmetrisation), then + ½dtQ
    cov_add_sym_scratch();
    add_half_q(q);
}

// 0 if every variance is finite and ≥ 0, else the divergence reason (first offending state).
fn check_variances() -> u32 {
    for (var b = 0u; b < 7u; b = b + 1u) {
        let m = cov[8u * b];
        for (var k = 0u; k < 3u; k = k + 1u) {
            let d = m[k][k];
            if (!is_finite_f(d)) {
                return DIV_NON_FINITE;
            }
            if (d < 0.0f) {
                return DIV_NEGATIVE_VARIANCE;
            }
        }
    }
    return 0u;
}

// ---------------------------------------------------------------- measurement update
// H (m ≤ 3 rows) has non-zeros in at most two state blocks: h0 in block b0, h1 in block b1
// (b1 = NO_BLOCK if none); h·[r] is row r (a measurement), rows ≥ m are zero.
struct Meas {
    m: u32,
    b0: u32,
    h0: mat3x3<f32>,
    b1: u32,
    h1: mat3x3<f32>,
    z: vec3<f32>,
    r: vec3<f32>,
}

struct Outcome {
    ok: bool,
    accepted: bool,
    nis: f32,
    nll: f32,
}

struct Chol {
    ok: bool,
    l: mat3x3<f32>,
}

// Lower Cholesky factor of a symmetric 3×3 matrix (fails unless positive definite).
fn chol3(s: mat3x3<f32>) -> Chol {
    var c: Chol;
    c.ok = false;
    let d0 = s[0][0];
    if (!(d0 > 0.0f)) {
        return c;
    }
    let l00 = sqrt(d0);
    let l10 = s[0][1] / l00;
    let l20 = s[0][2] / l00;
    let d1 = s[1][1] - l10 * l10;
    if (!(d1 > 0.0f)) {
        return c;
    }
    let l11 = sqrt(d1);
    let l21 = (s[1][2] - l20 * l10) / l11;
    let d2 = s[2][2] - l20 * l20 - l21 * l21;
    if (!(d2 > 0.0f)) {
        return c;
    }
    let l22 = sqrt(d2);
    c.ok = is_finite_f(l00 + l11 + l22 + l10 + l20 + l21);
    c.l = m3(l00, 0.0f, 0.0f, l10, l11, 0.0f, l20, l21, l22);
    return c;
}

// Inverse of a lower-triangular 3×3 matrix.
fn inv_lower3(l: mat3x3<f32>) -> mat3x3<f32> {
    let a = l[0][0];
    let b = l[0][1];
    let c = l[1][1];
    let d = l[0][2];
    let e = l[1][2];
    let f = l[2][2];
    let ia = 1.0f / a;
    let ic = 1.0f / c;
    let i_f = 1.0f / f;
    let x10 = -b * ia * ic;
    let x21 = -e * ic * i_f;
    let x20 = -(d * ia + e * x10) * i_f;
    return m3(ia, 0.0f, 0.0f, x10, ic, 0.0f, x20, x21, i_f);
}

fn blk(i: u32, j: u32) -> mat3x3<f32> {
    if (j == NO_BLOCK) {
        return mat3x3<f32>();
    }
    return cov[7u * i + j];
}

// Joseph-form update (ekf::joseph_update) with dx = 0 before it; feeds dx back when accepted.
fn joseph(ms: Meas, gate_chi2: f32, inflate: bool) -> Outcome {
    var o: Outcome;
    o.ok = false;
    o.accepted = false;
    // padding: unused rows get R = 1 and zero H, ν = 0 (no effect on NIS, det, K)
    var r = ms.r;
    var used = vec3<f32>(1.0f, 1.0f, 1.0f);
    if (ms.m < 3u) { r.z = 1.0f; used.z = 0.0f; }
    if (ms.m < 2u) { r.y = 1.0f; used.y = 0.0f; }
    let nu = ms.z * used;
    let t_h0 = transpose(ms.h0);
    let t_h1 = transpose(ms.h1);
    // U = P Hᵀ by block rows (scratch[i], 3 × m)
    for (var i = 0u; i < 7u; i = i + 1u) {
        scratch[i] = blk(i, ms.b0) * t_h0 + blk(i, ms.b1) * t_h1;
    }
    var u0 = scratch[ms.b0];
    var u1 = mat3x3<f32>();
    if (ms.b1 != NO_BLOCK) {
        u1 = scratch[ms.b1];
    }
    let hph = ms.h0 * u0 + ms.h1 * u1;
    var s = hph + diag3(r);
    var ch = chol3(s);
    if (!ch.ok) {
        return o;
    }
    var linv = inv_lower3(ch.l);
    let y = linv * nu;
    o.nis = dot(y, y);
    let ln_det = 2.0f * (ln_f(ch.l[0][0]) + ln_f(ch.l[1][1]) + ln_f(ch.l[2][2]));
    o.nll = 0.5f * (ln_det + f32(ms.m) * MATHF_LN_2PI + o.nis);
    o.ok = true;
    if (gate_chi2 > 0.0f && o.nis > gate_chi2) {
        if (!inflate) {
            return o;
        }
        let k = o.nis / gate_chi2;
        r = ms.r * k;
        if (ms.m < 3u) { r.z = 1.0f; }
        if (ms.m < 2u) { r.y = 1.0f; }
        s = hph + diag3(r);
        ch = chol3(s);
        if (!ch.ok) {
            o.ok = false;
            return o;
        }
        linv = inv_lower3(ch.l);
    }
    o.accepted = true;
    let s_inv = transpose(linv) * linv;
    // K = U S⁻¹ (block rows, into scratch[7 + i]); dx = K ν
    var dx: array<vec3<f32>, 7>;
    for (var i = 0u; i < 7u; i = i + 1u) {
        let k_i = scratch[i] * s_inv;
        scratch[7u + i] = k_i;
        dx[i] = k_i * nu;
    }
    // W = A Hᵀ with A = (I − KH)P = P − K Uᵀ, by block rows (scratch[14 + i])
    let t_u0 = transpose(u0);
    let t_u1 = transpose(u1);
    for (var i = 0u; i < 7u; i = i + 1u) {
        let k_i = scratch[7u + i];
        let a0 = blk(i, ms.b0) - k_i * t_u0;
        var w = a0 * t_h0;
        if (ms.b1 != NO_BLOCK) {
            let a1 = blk(i, ms.b1) - k_i * t_u1;
            w = w + a1 * t_h1;
        }
        scratch[14u + i] = w;
    }
    // P' = A − W Kᵀ + K R Kᵀ with A = P − K Uᵀ: f32 computes only the change
    // Δ = K R Kᵀ − K Uᵀ − W Kᵀ (from U, K, W; no P needed) and adds it to P's (hi, lo) pair,
    // upper blocks (the diagonal ones symmetrised), mirrored into the lower ones
    let rm = diag3(r * used);
    for (var i = 0u; i < 7u; i = i + 1u) {
        let k_i = scratch[7u + i];
        let w_i = scratch[14u + i];
        let kr = k_i * rm;
        for (var j = i; j < 7u; j = j + 1u) {
            let t_kj = transpose(scratch[7u + j]);
            var d_ij = kr * t_kj - k_i * transpose(scratch[j]) - w_i * t_kj;
            if (j == i) {
                d_ij = 0.5f * (d_ij + transpose(d_ij));
            }
            cov_acc(7u * i + j, d_ij);
            if (j != i) {
                cov[7u * j + i] = transpose(cov[7u * i + j]);
                cov_lo[7u * j + i] = transpose(cov_lo[7u * i + j]);
            }
        }
    }
    let bad = check_variances();
    if (bad != 0u) {
        o.ok = false;
        flag(bad);
        return o;
    }
    feedback(dx);
    return o;
}

// filter::Filter::feedback
fn feedback(dx: array<vec3<f32>, 7>) {
    let p = geodetic_plus_ned_df(nav.lat, nav.lon, nav.h, -dx[B_POS]);
    nav.lat = p.lat;
    nav.lon = p.lon;
    nav.h = p.h;
    nav.vel = df3_add_f(nav.vel, -dx[B_VEL]);
    // quat_from_rotvec(φ) ⊗ q with the small rotation in f32 and q in df64
    let phi = dx[B_ATT];
    let sq = small_quat_f(dot(phi, phi));
    nav.q = quat_small_left_df(sq.dc, (0.5f + sq.ds) * phi, nav.q);
    // the scaled bias / scale-factor states back in their natural units
    set_ierr(0u, ierr(0u) - dx[B_BG] * F32_SCALE_BG);
    set_ierr(1u, ierr(1u) - dx[B_BA] * F32_SCALE_BA);
    set_ierr(2u, ierr(2u) - dx[B_SG] * F32_SCALE_SG);
    set_ierr(3u, ierr(3u) - dx[B_SA] * F32_SCALE_SA);
}

// df64 accumulators (stats / errs hold (hi, lo) pairs)
fn acc_stat(i: u32, v: f32) {
    let r = df_add_f(vec2<f32>(st.stats[2u * i], st.stats[2u * i + 1u]), v);
    st.stats[2u * i] = r.x;
    st.stats[2u * i + 1u] = r.y;
}

fn acc_err(i: u32, v: f32) {
    let r = df_add_f(vec2<f32>(st.errs[2u * i], st.errs[2u * i + 1u]), v);
    st.errs[2u * i] = r.x;
    st.errs[2u * i + 1u] = r.y;
}

// Filter::apply + record: run the update, flag on failure, accumulate the statistics
// (stats slot k: count, Σ NIS, Σ NLL, rejected).
fn apply_and_record(ms: Meas, gate_chi2: f32, inflate: bool, k: u32) -> Outcome {
    let o = joseph(ms, gate_chi2, inflate);
    if (!o.ok) {
        // a failed Cholesky is reported as non-finite (as the CPU does); a failed variance
        // check has flagged its own reason already
        flag(DIV_NON_FINITE);
        return o;
    }
    if (o.accepted) {
        acc_stat(4u * k, 1.0f);
        acc_stat(4u * k + 1u, o.nis);
        acc_stat(4u * k + 2u, o.nll);
    } else {
        acc_stat(4u * k + 3u, 1.0f);
    }
    return o;
}

const UPD_GNSS: u32 = 0u;
const UPD_ZUPT: u32 = 1u;
const UPD_NHC: u32 = 2u;
const UPD_ZIHR: u32 = 3u;
const UPD_NONE: u32 = 99u;

fn identity3() -> mat3x3<f32> {
    return mat3x3<f32>(vec3<f32>(1.0f, 0.0f, 0.0f), vec3<f32>(0.0f, 1.0f, 0.0f), vec3<f32>(0.0f, 0.0f, 1.0f));
}

// The measurement of update `kind` (its `stats` slot is `kind`) at the current state.
// CUPT, paper eq. 9-11 (updates::cupt_eq9_11 with Filter::gnss_update's σ): fix `fi`.
// ZUPT, eq. 5-6; NHC, eq. 12; ZIHR, eq. 13-14 over `since_s`.
fn build_meas(kind: u32, fi: u32, since_s: f32) -> Meas {
    var ms: Meas;
    ms.b1 = NO_BLOCK;
    let c = nav_dcm();
    if (kind == UPD_GNSS) {
        let fix = f_gnss[fi];
        let scale = prm.gnss_std_scale[fix.solution];
        let fl = prm.gnss_std_floor_m;
        let sd = vec3<f32>(max(fix.std_ned_m[0], fl), max(fix.std_ned_m[1], fl), max(fix.std_ned_m[2], fl)) * scale;
        let l_n = c * v3a(prm.lever_arm_body_m);
        let ant = geodetic_plus_ned_df(nav.lat, nav.lon, nav.h, l_n);
        ms.m = 3u;
        ms.z = ned_offset_df(d2(fix.lat_rad), d2(fix.lon_rad), d2(fix.h_m), ant.lat, ant.lon, ant.h);
        ms.b0 = B_POS;
        ms.h0 = identity3();
        ms.b1 = B_ATT;
        ms.h1 = skew_f(l_n);
        ms.r = sd * sd;
    } else if (kind == UPD_ZUPT) {
        ms.m = 3u;
        ms.b0 = B_VEL;
        ms.h0 = identity3();
        ms.z = nav_vel();
        let s = prm.zupt_std_m_s;
        ms.r = vec3<f32>(s * s);
    } else if (kind == UPD_NHC) {
        let p = prm.vehicle_from_body;
        let vfb = m3(p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8]);
        let vfn = vfb * transpose(c);
        let v = nav_vel();
        let v_v = vfn * v;
        let h_phi = vfn * skew_f(-v);
        ms.m = 2u;
        // rows y, z (row r of a WGSL matrix is (m[0][r], m[1][r], m[2][r]))
        ms.b0 = B_VEL;
        ms.h0 = m3(vfn[0][1], vfn[1][1], vfn[2][1], vfn[0][2], vfn[1][2], vfn[2][2], 0.0f, 0.0f, 0.0f);
        ms.b1 = B_ATT;
        ms.h1 = m3(h_phi[0][1], h_phi[1][1], h_phi[2][1], h_phi[0][2], h_phi[1][2], h_phi[2][2], 0.0f, 0.0f, 0.0f);
        ms.z = vec3<f32>(v_v.y, v_v.z, 0.0f);
        let s = prm.nhc_std_m_s;
        ms.r = vec3<f32>(s * s, s * s, 0.0f);
    } else {
        let rpy = euler_from_dcm_f(c);
        let sr = sincos_f(rpy.x);
        let cp = cos_f(rpy.y);
        ms.m = 1u;
        ms.b0 = B_BG;
        // row 0 = (0, −sin φ / cos θ · Δt, −cos φ / cos θ · Δt), times the BG scale
        let k = since_s * F32_SCALE_BG;
        ms.h0 = m3(0.0f, -sr.x / cp * k, -sr.y / cp * k, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f);
        // wrap(ψ − ψ_ref) from the df64 heading directions
        let hr = st.zihr_heading;
        let h_ref = HeadingDf(vec2<f32>(hr[0], hr[1]), vec2<f32>(hr[2], hr[3]));
        ms.z = vec3<f32>(heading_diff_df(h_ref, heading_df(nav.q)), 0.0f, 0.0f);
        let s = prm.zihr_std_rad;
        ms.r = vec3<f32>(s * s, 0.0f, 0.0f);
    }
    return ms;
}

// One update of any kind (the single call site of the Joseph update, so that it is inlined
// once), with Filter::gnss_update's gate-storm bookkeeping for GNSS.
fn run_update(kind: u32, fi: u32, since_s: f32) {
    if (kind == UPD_GNSS && diverged()) {
        return;
    }
    let ms = build_meas(kind, fi, since_s);
    var gate = 0.0f;
    var inflate = false;
    if (kind == UPD_GNSS) {
        gate = prm.gnss_gate_chi2;
        inflate = (prm.flags & PF_GATE_INFLATE) != 0u;
    }
    let o = apply_and_record(ms, gate, inflate, kind);
    if (kind == UPD_GNSS && o.ok) {
        if (o.accepted) {
            st.rejected_run = 0u;
        } else {
            st.rejected_run = st.rejected_run + 1u;
            if (st.rejected_run >= GATE_STORM_LEN) {
                flag(DIV_GATE_STORM);
            }
        }
    }
}

fn lever_ned() -> vec3<f32> {
    return nav_dcm() * v3a(prm.lever_arm_body_m);
}

fn set_zihr_ref() {
    let h = heading_df(nav.q);
    st.zihr_heading = array<f32, 4>(h.c.x, h.c.y, h.s.x, h.s.y);
}

fn yaw_of_nav() -> vec3<f32> {
    return euler_from_dcm_f(nav_dcm());
}

// ---------------------------------------------------------------- streaming step
// Filter::propagate: correct, mechanize, propagate P, check.
// The increments are df64: (raw − b·dt)/(1 + s) = x − x·s/(1 + s) with x = raw − b·dt, the
// small terms b·dt and x·s/(1 + s) in f32.
// `t_after` is the filter time at the end of the piece (the CPU's t + dt: the GNSS epoch after
// a split, else t_end), set before the checks so that a divergence carries it, as on the CPU.
fn propagate(raw_dth: Df3, raw_dv: Df3, dt_df: vec2<f32>, t_after: array<f32, 3>) {
    let dt = df_f(dt_df);
    let one = vec3<f32>(1.0f);
    let xg = df3_add_f(raw_dth, -ierr(0u) * dt);
    let sg = ierr(2u);
    let dth = df3_add_f(xg, -df3_f(xg) * (sg / (one + sg)));
    let xa = df3_add_f(raw_dv, -ierr(1u) * dt);
    let sa = ierr(3u);
    let dv = df3_add_f(xa, -df3_f(xa) * (sa / (one + sa)));
    var n = nav;
    var m = mem;
    mech_step_f(&n, &m, dth, dv, dt_df);
    nav = n;
    mem = m;
    st.t_s = t_after;
    let g = system_blocks(df3_f(dv) / dt, df3_f(dth) / dt, dt);
    let q = half_q_dt(dt);
    propagate_cov(g, q);
    let bad = check_variances();
    if (bad != 0u) {
        flag(bad);
        return;
    }
    let v_n = nav_vel();
    let vn = sqrt(dot(v_n, v_n));
    if (!(is_finite_f(nav.lat.x) && is_finite_f(nav.h.x) && is_finite_f(vn))) {
        flag(DIV_NON_FINITE);
    }
}

// Filter::push_gnss (the queue is the index range [pend_lo, gnss_next) minus withheld
// fixes). A late fix (at or before the filter time; run_instance never produces one) is
// applied by the next push_imu before it propagates anything, i.e. at the same filter time
// as the CPU applies it, but only if that sample is used.
fn push_gnss(fi: u32) {
    st.last_fix = fi;
}

fn gnss_speed_ok() -> bool {
    if (st.last_fix == NONE_U32) {
        return true;
    }
    let v = f_gnss[st.last_fix].speed_m_s;
    return v < 0.0f || v < prm.static_gnss_speed_max_m_s;
}

fn win_at(k: u32) -> u32 {
    return (inst * fd.win_cap + (k % fd.win_cap)) * 4u;
}

// StaticDetector::push + is_static. Entries (dt hi, dt lo, f, w); the window sums are df64
// (f32 running sums of 96 (m/s²)² over 10⁵ pushes and pops would drift by more than the
// variances they measure).
fn detector_push(dt: vec2<f32>, f: f32, w: f32) -> bool {
    let slot = win_at(st.win_head + st.win_len);
    f_win[slot] = dt.x;
    f_win[slot + 1u] = dt.y;
    f_win[slot + 2u] = f;
    f_win[slot + 3u] = w;
    st.win_len = st.win_len + 1u;
    var sdt = df_add(d2(st.win_sum_dt), dt);
    var sf = df_add_f(d2(st.win_sum_f), f);
    var sf2 = df_add(d2(st.win_sum_f2), two_prod(f, f));
    var sw = df_add_f(d2(st.win_sum_w), w);
    let window_s = d2(prm.static_window_s);
    while (df_gt(sdt, window_s) && st.win_len > 1u) {
        let o = win_at(st.win_head);
        let d = vec2<f32>(f_win[o], f_win[o + 1u]);
        let a = f_win[o + 2u];
        let b = f_win[o + 3u];
        st.win_head = (st.win_head + 1u) % fd.win_cap;
        st.win_len = st.win_len - 1u;
        sdt = df_sub(sdt, d);
        sf = df_add_f(sf, -a);
        sf2 = df_sub(sf2, two_prod(a, a));
        sw = df_add_f(sw, -b);
    }
    st.win_sum_dt = a2(sdt);
    st.win_sum_f = a2(sf);
    st.win_sum_f2 = a2(sf2);
    st.win_sum_w = a2(sw);
    let n = f32(st.win_len);
    if (n < 2.0f || df_lt(sdt, d2(prm.static_window_min_s))) {
        return false;
    }
    let mean_f = df_div_f(sf, n);
    let var_f = max(df_f(df_sub(df_div_f(sf2, n), df_mul(mean_f, mean_f))), 0.0f);
    return sqrt(var_f) < prm.static_accel_std_max_m_s2 && df_f(sw) / n < prm.static_gyro_mean_max_rad_s;
}

// Filter::push_imu with Filter::motion_constraints, as a loop of actions (optionally
// propagate a piece of the increment, then optionally one update) so that the propagation
// and the update each have a single call site. Returns true when the sample was used.
// Times, the increment and its pieces are df64; a GNSS epoch splits the increment into
// p = r·(part/r_dt) and r − p, so the pieces add up to the increment.
fn push_imu(si: u32) -> bool {
    if (diverged()) {
        return false;
    }
    let s = f_imu[si];
    let t_end = time_sub_round(time_of(s.t_s), time_of(prm.imu_time_offset_s), s.t_grid_s, fd.time_unit_s);
    if (st.has_prev_t_end < 0.5f) {
        st.prev_t_end_s = time_arr(t_end);
        st.has_prev_t_end = 1.0f;
        return false;
    }
    let t_begin = time_of(st.prev_t_end_s);
    if (!time_lt(t_begin, t_end)) {
        // duplicate or backward stamp: skipped
        return false;
    }
    st.prev_t_end_s = time_arr(t_end);
    if (time_le(t_end, time_of(st.t_s))) {
        return false;
    }
    let dt_full = time_diff(t_end, t_begin);
    if (time_lt(time_of(st.t_s), t_begin)) {
        st.t_s = time_arr(t_begin);
    }
    let f_dth = Df3(v3a(s.dtheta_rad_hi), v3a(s.dtheta_rad_lo));
    let f_dv = Df3(v3a(s.dvel_m_s_hi), v3a(s.dvel_m_s_lo));
    // remaining = full.scaled((t_end − t)/dt_full): the full increment unless the filter time
    // lies inside it
    var r_dth = f_dth;
    var r_dv = f_dv;
    var r_dt = dt_full;
    let rem = time_diff(t_end, time_of(st.t_s));
    if (df_lt(rem, dt_full)) {
        let fr0 = df_div(rem, dt_full);
        r_dth = df3_scale(f_dth, fr0);
        r_dv = df3_scale(f_dv, fr0);
        r_dt = rem;
    }
    // stage 0: pending fixes up to t_end; 1: the rest of the increment; 2: motion constraints
    var stage = 0u;
    var do_zupt = false;
    var do_zihr = false;
    var do_nhc = false;
    var since = 0.0f;
    loop {
        var prop = false;
        var p_dth = r_dth;
        var p_dv = r_dv;
        var p_dt = r_dt;
        var kind = UPD_NONE;
        var fi = 0u;
        var finish_step = false;
        var split_t = time_arr(t_end);
        if (stage == 0u) {
            var found = false;
            while (st.pend_lo < st.gnss_next) {
                let cand = f_gnss[st.pend_lo];
                if ((cand.flags & GNSS_WITHHELD) != 0u) {
                    st.pend_lo = st.pend_lo + 1u; // withheld: never queued
                    continue;
                }
                if (time_le(time_of(cand.t_s), t_end)) {
                    found = true;
                    fi = st.pend_lo;
                    st.pend_lo = st.pend_lo + 1u;
                }
                break;
            }
            if (found) {
                kind = UPD_GNSS;
                let part_dt = time_diff(time_of(f_gnss[fi].t_s), time_of(st.t_s));
                if (part_dt.x > 0.0f && r_dt.x > 0.0f) {
                    split_t = f_gnss[fi].t_s;
                    let a = df_div(part_dt, r_dt);
                    prop = true;
                    p_dth = df3_scale(r_dth, a);
                    p_dv = df3_scale(r_dv, a);
                    p_dt = part_dt;
                    r_dth = df3_sub(r_dth, p_dth);
                    r_dv = df3_sub(r_dv, p_dv);
                    r_dt = df_sub(r_dt, part_dt);
                }
            } else {
                prop = r_dt.x > 1e-12f;
                finish_step = true;
                stage = 2u;
            }
        } else {
            if (do_zupt) {
                kind = UPD_ZUPT;
                do_zupt = false;
            } else if (do_zihr) {
                kind = UPD_ZIHR;
                do_zihr = false;
            } else if (do_nhc) {
                kind = UPD_NHC;
                do_nhc = false;
            } else {
                break;
            }
        }
        if (prop) {
            // the CPU's t + (part/r)·r is the GNSS epoch (to its rounding)
            propagate(p_dth, p_dv, p_dt, split_t);
        }
        if (finish_step) {
            st.t_s = time_arr(t_end);
            st.step = st.step + 1u;
            // Filter::motion_constraints: decide the updates of this step
            let dtf = df_f(dt_full);
            if (st.mean_dt_s > 0.0f) {
                st.mean_dt_s = st.mean_dt_s + 0.01f * (dtf - st.mean_dt_s);
            } else {
                st.mean_dt_s = dtf;
            }
            let nominal = st.mean_dt_s;
            let th = df3_f(f_dth);
            let dvv = df3_f(f_dv);
            let det = detector_push(dt_full, sqrt(dot(dvv, dvv)) / nominal, sqrt(dot(th, th)) / nominal);
            if (gnss_speed_ok() && det) {
                if (st.is_static < 0.5f) {
                    st.is_static = 1.0f;
                    st.static_since_s = st.t_s;
                    st.last_static_update_s = st.t_s;
                    set_zihr_ref();
                }
                let since_df = time_diff(time_of(st.t_s), time_of(st.last_static_update_s));
                since = df_f(since_df);
                if (df_ge(since_df, d2(prm.static_update_interval_s))) {
                    do_zupt = (prm.flags & PF_ZUPT) != 0u;
                    do_zihr = (prm.flags & PF_ZIHR) != 0u;
                    st.last_static_update_s = st.t_s;
                }
            } else {
                st.is_static = 0.0f;
                let v_n = nav_vel();
                if ((prm.flags & PF_NHC) != 0u && df_ge(time_diff(time_of(st.t_s), time_of(st.last_nhc_s)), d2(prm.nhc_interval_s))
                    && sqrt(dot(v_n, v_n)) > prm.nhc_min_speed_m_s) {
                    do_nhc = true;
                    st.last_nhc_s = st.t_s;
                }
            }
        }
        if (kind != UPD_NONE) {
            run_update(kind, fi, since);
            if (kind == UPD_ZIHR) {
                set_zihr_ref();
            }
        }
    }
    return !diverged();
}

fn acc_err_df(i: u32, v: vec2<f32>) {
    let r = df_add(vec2<f32>(st.errs[2u * i], st.errs[2u * i + 1u]), v);
    st.errs[2u * i] = r.x;
    st.errs[2u * i + 1u] = r.y;
}

// error sums slot k: count, Σe, Σe² (exact squares added in df64), max|e|
fn add_err(k: u32, e: f32) {
    acc_err(4u * k, 1.0f);
    acc_err(4u * k + 1u, e);
    acc_err_df(4u * k + 2u, two_prod(e, e));
    let m = 2u * (4u * k + 3u);
    if (abs(e) > st.errs[m]) {
        st.errs[m] = abs(e);
        st.errs[m + 1u] = 0.0f;
    }
}

// TruthCursor::at + the error sums of run_instance into ERRS_ORDER slots base..base+6 (0: the
// IMU decimation, ERRS_AT_GNSS: the GNSS epochs); returns false if the error bound is hit.
fn eval_truth(t: Time, base: u32) -> bool {
    let n = fd.n_truth;
    if (n == 0u || time_lt(t, time_of(f_truth[0].t_s)) || time_lt(time_of(f_truth[n - 1u].t_s), t)) {
        return true;
    }
    while (st.truth_i + 1u < n && time_lt(time_of(f_truth[st.truth_i + 1u].t_s), t)) {
        st.truth_i = st.truth_i + 1u;
    }
    let a = f_truth[st.truth_i];
    var b = a;
    if (st.truth_i + 1u < n) {
        b = f_truth[st.truth_i + 1u];
    }
    let span = time_diff(time_of(b.t_s), time_of(a.t_s));
    if (df_f(span) > fd.truth_max_gap_s) {
        return true;
    }
    var w = 0.0f;
    if (span.x > 0.0f) {
        w = clamp(df_f(df_div(time_diff(t, time_of(a.t_s)), span)), 0.0f, 1.0f);
    }
    let lat = df_add(d2(a.lat_rad), df_mul_f(df_sub(d2(b.lat_rad), d2(a.lat_rad)), w));
    let lon = df_add(d2(a.lon_rad), df_mul_f(df_sub(d2(b.lon_rad), d2(a.lon_rad)), w));
    let h = df_add(d2(a.h_m), df_mul_f(df_sub(d2(b.h_m), d2(a.h_m)), w));
    let va = v3a(a.vel_ned_m_s);
    let vt = va + w * (v3a(b.vel_ned_m_s) - va);
    // attitude errors wrap(est − (ra + w·wrap(rb − ra))) as angles between df64 directions
    let est = att_dirs_df(nav.q);
    var e_att = vec3<f32>(0.0f);
    for (var k = 0u; k < 3u; k = k + 1u) {
        let da = HeadingDf(vec2<f32>(a.att_cos_sin[4u * k], a.att_cos_sin[4u * k + 1u]), vec2<f32>(a.att_cos_sin[4u * k + 2u], a.att_cos_sin[4u * k + 3u]));
        let db = HeadingDf(vec2<f32>(b.att_cos_sin[4u * k], b.att_cos_sin[4u * k + 1u]), vec2<f32>(b.att_cos_sin[4u * k + 2u], b.att_cos_sin[4u * k + 3u]));
        let dt_ = dir_turn_df(da, w * heading_diff_df(da, db));
        var de = est.yaw;
        if (k == 0u) {
            de = est.roll;
        } else if (k == 1u) {
            de = est.pitch;
        }
        e_att[k] = heading_diff_df(dt_, de);
    }
    let d = ned_offset_df(lat, lon, h, nav.lat, nav.lon, nav.h);
    let dv = df3_f(df3_add_f(nav.vel, -vt));
    let d3 = sqrt(dot(d, d));
    add_err(base + 0u, sqrt(d.x * d.x + d.y * d.y));
    add_err(base + 1u, d3);
    add_err(base + 2u, sqrt(dv.x * dv.x + dv.y * dv.y));
    add_err(base + 3u, sqrt(dot(dv, dv)));
    add_err(base + 4u, e_att.x);
    add_err(base + 5u, e_att.y);
    add_err(base + 6u, e_att.z);
    if (!(d3 <= fd.error_bound_m) && !diverged()) {
        st.div_reason = DIV_ERROR_BOUND;
        st.div_step = st.step;
        st.div_t_s = time_arr(t);
        return false;
    }
    return true;
}

// artificial-outage drift at the last withheld fix of a window (run_instance)
fn outage_check(t: Time) {
    if (st.outage_target == NONE_U32) {
        return;
    }
    let tgt = f_gnss[st.outage_target];
    let ant = geodetic_plus_ned_df(nav.lat, nav.lon, nav.h, lever_ned());
    let tt = time_of(tgt.t_s);
    if (time_le(tt, t)) {
        var p = ant;
        let pt = time_of(st.prev_ant_t_s);
        if (st.prev_ant_valid > 0.5f && time_lt(pt, t)) {
            let w = clamp(df_f(df_div(time_diff(tt, pt), time_diff(t, pt))), 0.0f, 1.0f);
            let la = d2(st.prev_ant_lat_rad);
            let lo = d2(st.prev_ant_lon_rad);
            let ha = d2(st.prev_ant_h_m);
            p = GeoDf(
                df_add(la, df_mul_f(df_sub(ant.lat, la), w)),
                df_add(lo, df_mul_f(df_sub(ant.lon, lo), w)),
                df_add(ha, df_mul_f(df_sub(ant.h, ha), w)),
            );
        }
        let d = ned_offset_df(d2(tgt.lat_rad), d2(tgt.lon_rad), d2(tgt.h_m), p.lat, p.lon, p.h);
        add_err(7u, sqrt(d.x * d.x + d.y * d.y));
        st.outage_target = NONE_U32;
    }
    st.prev_ant_valid = 1.0f;
    st.prev_ant_t_s = time_arr(t);
    st.prev_ant_lat_rad = a2(ant.lat);
    st.prev_ant_lon_rad = a2(ant.lon);
    st.prev_ant_h_m = a2(ant.h);
}

// ---------------------------------------------------------------- load / store
// f_cov per instance: the packed hi parts, then the packed lo parts (PackedCovF32)
fn load_cov() {
    let base = inst * 2u * N_COV_UNIQUE;
    var k = 0u;
    for (var i = 0u; i < N_STATES; i = i + 1u) {
        for (var j = i; j < N_STATES; j = j + 1u) {
            let v = f_cov[base + k];
            let l = f_cov[base + N_COV_UNIQUE + k];
            k = k + 1u;
            cov[7u * (i / 3u) + j / 3u][j % 3u][i % 3u] = v;
            cov[7u * (j / 3u) + i / 3u][i % 3u][j % 3u] = v;
            cov_lo[7u * (i / 3u) + j / 3u][j % 3u][i % 3u] = l;
            cov_lo[7u * (j / 3u) + i / 3u][i % 3u][j % 3u] = l;
        }
    }
}

fn store_cov() {
    let base = inst * 2u * N_COV_UNIQUE;
    var k = 0u;
    for (var i = 0u; i < N_STATES; i = i + 1u) {
        for (var j = i; j < N_STATES; j = j + 1u) {
            f_cov[base + k] = cov[7u * (i / 3u) + j / 3u][j % 3u][i % 3u];
            f_cov[base + N_COV_UNIQUE + k] = cov_lo[7u * (i / 3u) + j / 3u][j % 3u][i % 3u];
            k = k + 1u;
        }
    }
}

fn v4a(a: array<f32, 4>) -> vec4<f32> {
    return vec4<f32>(a[0], a[1], a[2], a[3]);
}

fn a4(v: vec4<f32>) -> array<f32, 4> {
    return array<f32, 4>(v.x, v.y, v.z, v.w);
}

fn load_nav_state(g: GpuNavF32) {
    nav = NavF(
        d2(g.lat_rad), d2(g.lon_rad), d2(g.h_m),
        Df3(v3a(g.vel_ned_m_s_hi), v3a(g.vel_ned_m_s_lo)),
        Df4(v4a(g.q_ned_from_body_hi), v4a(g.q_ned_from_body_lo)),
    );
    mem = MechMemF(v3a(g.prev_dtheta_rad), v3a(g.prev_dvel_m_s), g.prev_dt_s, g.has_prev, v3a(g.prev_dvel_ned_m_s));
}

fn store_nav_state() {
    var g: GpuNavF32;
    g.lat_rad = a2(nav.lat);
    g.lon_rad = a2(nav.lon);
    g.h_m = a2(nav.h);
    g.vel_ned_m_s_hi = a3(nav.vel.hi);
    g.vel_ned_m_s_lo = a3(nav.vel.lo);
    g.q_ned_from_body_hi = a4(nav.q.hi);
    g.q_ned_from_body_lo = a4(nav.q.lo);
    g.prev_dtheta_rad = a3(mem.prev_dtheta_rad);
    g.prev_dvel_m_s = a3(mem.prev_dvel_m_s);
    g.prev_dt_s = mem.prev_dt_s;
    g.has_prev = mem.has_prev;
    g.prev_dvel_ned_m_s = a3(mem.prev_dvel_ned_m_s);
    f_nav[inst] = g;
}

// ---------------------------------------------------------------- trajectories
// As filter.wgsl's record_traj: point k after the (k+1)·traj_every_n-th used step.
fn record_traj() {
    if (st.traj_slot == NONE_U32 || fd.traj_every_n == 0u || st.used % fd.traj_every_n != 0u) {
        return;
    }
    let k = st.used / fd.traj_every_n - 1u;
    if (k >= fd.traj_cap) {
        return;
    }
    var p: GpuTrajPointF32;
    p.t_s = st.t_s;
    p.lat_rad = a2(nav.lat);
    p.lon_rad = a2(nav.lon);
    p.h_m = a2(nav.h);
    p.vel_ned_m_s_hi = a3(nav.vel.hi);
    p.vel_ned_m_s_lo = a3(nav.vel.lo);
    p.q_ned_from_body_hi = a4(nav.q.hi);
    p.q_ned_from_body_lo = a4(nav.q.lo);
    p.imu_err = st.imu_err;
    var nav_blocks = array<u32, 3>(B_POS, B_VEL, B_ATT);
    for (var b = 0u; b < 3u; b = b + 1u) {
        let d = cov[8u * nav_blocks[b]];
        let l = cov_lo[8u * nav_blocks[b]];
        p.cov_nav_hi[3u * b] = d[0][0];
        p.cov_nav_hi[3u * b + 1u] = d[1][1];
        p.cov_nav_hi[3u * b + 2u] = d[2][2];
        p.cov_nav_lo[3u * b] = l[0][0];
        p.cov_nav_lo[3u * b + 1u] = l[1][1];
        p.cov_nav_lo[3u * b + 2u] = l[2][2];
    }
    p.cov_nav_hi[9] = cov[8u * B_ATT][1][0];
    p.cov_nav_lo[9] = cov_lo[8u * B_ATT][1][0];
    for (var u = 0u; u < 4u; u = u + 1u) {
        p.stats[4u * u] = st.stats[8u * u];
        p.stats[4u * u + 1u] = st.stats[8u * u + 1u];
        p.stats[4u * u + 2u] = st.stats[8u * u + 2u];
        p.stats[4u * u + 3u] = st.stats[8u * u + 3u];
    }
    p.valid = 1.0;
    f_traj[st.traj_slot * fd.traj_cap + k] = p;
}

// ---------------------------------------------------------------- the batch loop
@compute @workgroup_size(64)
fn filter_run(@builtin(global_invocation_id) gid: vec3<u32>) {
    if (gid.x >= fd.n_instances) {
        return;
    }
    df_init(fd.opaque_one);
    inst = fd.first_instance + gid.x;
    st = f_state[inst];
    if (st.done != 0u) {
        return;
    }
    prm = f_params[inst];
    load_nav_state(f_nav[inst]);
    load_cov();
    for (var s = 0u; s < fd.n_samples; s = s + 1u) {
        let si = fd.first_sample + s;
        let t_end = time_sub_round(time_of(f_imu[si].t_s), time_of(prm.imu_time_offset_s), f_imu[si].t_grid_s, fd.time_unit_s);
        while (st.gnss_next < fd.n_gnss && time_le(time_of(f_gnss[st.gnss_next].t_s), t_end)) {
            let fi = st.gnss_next;
            st.gnss_next = fi + 1u;
            let fl = f_gnss[fi].flags;
            if ((fl & GNSS_WITHHELD) != 0u) {
                if ((fl & GNSS_OUTAGE_TARGET) != 0u) {
                    st.outage_target = fi;
                }
                continue;
            }
            push_gnss(fi);
        }
        // GNSS fixes applied (accepted or gated out) so far, as the hi parts of the df64
        // counts (integers, exact): the step that applies one is a GNSS epoch
        let gnss_seen = vec2<f32>(st.stats[0], st.stats[6]);
        if (!push_imu(si)) {
            if (diverged()) {
                st.done = 1u;
                break;
            }
            continue;
        }
        st.used = st.used + 1u;
        let t = time_of(st.t_s);
        outage_check(t);
        if (fd.eval_every_n > 0u && st.used % fd.eval_every_n == 0u) {
            if (!eval_truth(t, 0u)) {
                st.done = 1u;
                break;
            }
        }
        if (st.stats[0] != gnss_seen.x || st.stats[6] != gnss_seen.y) {
            if (!eval_truth(t, ERRS_AT_GNSS)) {
                st.done = 1u;
                break;
            }
        }
        record_traj();
    }
    f_state[inst] = st;
    store_nav_state();
    store_cov();
}
