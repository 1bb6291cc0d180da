// The whole 21-state filter with ONE WORKGROUP PER INSTANCE (the second f64 layout; the first,
// one invocation per instance, is filter.wgsl). Same algorithm, same bindings and buffer
// layouts, same host tables: only the covariance work is split over the workgroup's threads.
//
// * P and the scratch blocks live in workgroup memory as 7×7 blocks of mat3x3<f64> (block
//   (I, J) holds rows 3I..3I+2, columns 3J..3J+2; P[3I+r][3J+c] = cov[7I+J][c][r]), 2 × 4.7 KB.
// * The scalar nominal-state work (mechanization, G = F·dt and ½dtQ, measurement building,
//   gating, feedback, static detection, truth errors) is done redundantly by every thread on
//   identical data, so every thread holds the same nav/st; the decisions that select
//   barrier-containing code (propagate? which update? update accepted? variance check failed?
//   instance done?) are in addition taken from thread 0 through workgroupUniformLoad
//   (`uniform_u32`), so the control flow around every barrier is uniform by construction.
// * Covariance phases: thread t < 28 owns the block pair (I, J), I ≤ J, of the upper block
//   triangle (28 pairs) and computes both (I, J) and (J, I) of each product, so that the
//   symmetrisation ½(M + Mᵀ) of the product is done by the thread that computed both halves
//   (same expressions, same order as filter.wgsl's propagate_cov + symmetrize_cov and its
//   Joseph loop + symmetrize_cov); threads t < 7 do the block-row work of the update
//   (U = PHᵀ, K = US⁻¹, W = AHᵀ); threads t < 21 load/store one packed row each.
// * Every function outside "layout-specific" below is a verbatim copy of filter.wgsl's (the
//   kernels test `wg_kernel_shares_the_scalar_code` checks that, function by function).
// Needs math.wgsl, earth.wgsl, rot.wgsl, mech.wgsl and the generated prelude/structs; the
// host replaces the workgroup size (default 28, one thread per block pair; at least 28).

@group(0) @binding(0) var<uniform> fd: GpuFilterDispatch;
@group(0) @binding(1) var<storage, read> f_params: array<GpuParams>;
@group(0) @binding(2) var<storage, read> f_imu: array<GpuImu>;
@group(0) @binding(3) var<storage, read> f_gnss: array<GpuGnss>;
@group(0) @binding(4) var<storage, read> f_truth: array<GpuTruth>;
@group(0) @binding(5) var<storage, read_write> f_nav: array<GpuNav>;
@group(0) @binding(6) var<storage, read_write> f_cov: array<f64>;
@group(0) @binding(7) var<storage, read_write> f_state: array<GpuFilterState>;
@group(0) @binding(8) var<storage, read_write> f_win: array<f64>;
@group(0) @binding(9) var<storage, read_write> f_traj: array<GpuTrajPoint>;

// DIV_* (DivergenceReason codes), GATE_STORM_LEN, PF_* (GpuParams flags), GNSS_* (GpuGnss
// flags) and NONE_U32 come from the generated prelude.
const NO_BLOCK: u32 = 99u;

// ---- per-workgroup (per-instance) covariance and scratch
var<workgroup> cov: array<mat3x3<f64>, 49>;
var<workgroup> scratch: array<mat3x3<f64>, 49>;
var<workgroup> wg_word: u32;
// ---- per-invocation copies of the scalar state (identical in every thread of a group)
var<private> nav: NavNominal;
var<private> mem: MechMemory;
var<private> st: GpuFilterState;
var<private> prm: GpuParams;
var<private> inst: u32;
// this thread's index in the group and its block pair (pi = 7: no pair)
var<private> lid: u32;
var<private> pi: u32;
var<private> pj: u32;

fn v3a(a: array<f64, 3>) -> vec3<f64> {
    return vec3<f64>(a[0], a[1], a[2]);
}

fn ierr(k: u32) -> vec3<f64> {
    return vec3<f64>(st.imu_err[3u * k], st.imu_err[3u * k + 1u], st.imu_err[3u * k + 2u]);
}

fn set_ierr(k: u32, v: vec3<f64>) {
    st.imu_err[3u * k] = v.x;
    st.imu_err[3u * k + 1u] = v.y;
    st.imu_err[3u * k + 2u] = v.z;
}

fn diag3(d: vec3<f64>) -> mat3x3<f64> {
    return mat3x3<f64>(vec3<f64>(d.x, 0.0lf, 0.0lf), vec3<f64>(0.0lf, d.y, 0.0lf), vec3<f64>(0.0lf, 0.0lf, d.z));
}

fn is_finite_d(x: f64) -> bool {
    // NaN fails both comparisons; ±inf fails the bound
    return abs(x) <= 1.0e308lf;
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
    rr: mat3x3<f64>,
    vr: mat3x3<f64>,
    vv: mat3x3<f64>,
    vp: mat3x3<f64>,
    vba: mat3x3<f64>,
    vsa: mat3x3<f64>,
    pr: mat3x3<f64>,
    pv: mat3x3<f64>,
    pp: mat3x3<f64>,
    pbg: mat3x3<f64>,
    psg: mat3x3<f64>,
    // 1 − dt/T per Gauss-Markov group (Φ's diagonal there)
    gm: vec4<f64>,
    dt: f64,
}

// m from row-major entries
fn m3(a: f64, b: f64, c: f64, d: f64, e: f64, f: f64, g: f64, h: f64, i: f64) -> mat3x3<f64> {
    return mat3x3<f64>(vec3<f64>(a, d, g), vec3<f64>(b, e, h), vec3<f64>(c, f, i));
}

fn system_blocks(f_b: vec3<f64>, w_b: vec3<f64>, dt: f64) -> GBlocks {
    var g: GBlocks;
    let lat = nav.lat_rad;
    let h = nav.h_m;
    let sc = sincos_d(lat);
    let r = radii_sc(sc.x);
    let rm = r.x;
    let rn = r.y;
    let rmh = rm + h;
    let rnh = rn + h;
    let vn = nav.vel_ned_m_s.x;
    let ve = nav.vel_ned_m_s.y;
    let vd = nav.vel_ned_m_s.z;
    let sl = sc.x;
    let cl = sc.y;
    let tl = sl / cl;
    let wie = EARTH_WIE_RAD_S;
    let grav = normal_gravity_sc(sl, h);
    let c = dcm_from_quat(nav.q_ned_from_body);

    g.rr = m3(-vd / rmh, 0.0lf, vn / rmh,
              ve * tl / rnh, -(vd + vn * tl) / rnh, ve / rnh,
              0.0lf, 0.0lf, 0.0lf) * dt;
    g.vr = m3(-2.0lf * ve * wie * cl / rmh - ve * ve / (rnh * rmh * cl * cl),
              0.0lf,
              vn * vd / (rmh * rmh) - ve * ve * tl / (rnh * rnh),
              2.0lf * wie * (vn * cl - vd * sl) / rmh + vn * ve / (rnh * rmh * cl * cl),
              0.0lf,
              (ve * vd + vn * ve * tl) / (rnh * rnh),
              2.0lf * wie * ve * sl / rmh,
              0.0lf,
              -ve * ve / (rnh * rnh) - vn * vn / (rmh * rmh) + 2.0lf * grav / (sqrt(rm * rn) + h)) * dt;
    g.vv = m3(vd / rmh,
              -2.0lf * (wie * sl + ve * tl / rnh),
              vn / rmh,
              2.0lf * wie * sl + ve * tl / rnh,
              (vd + vn * tl) / rnh,
              2.0lf * wie * cl + ve / rnh,
              -2.0lf * vn / rmh,
              -2.0lf * (wie * cl + ve / rnh),
              0.0lf) * dt;
    let f_n = c * f_b;
    g.vp = skew_d(f_n) * dt;
    g.vba = c * (-dt);
    g.vsa = (c * diag3(f_b)) * (-dt);
    g.pr = m3(-wie * sl / rmh, 0.0lf, ve / (rnh * rnh),
              0.0lf, 0.0lf, -vn / (rmh * rmh),
              -wie * cl / rmh - ve / (rmh * rnh * cl * cl), 0.0lf, -ve * tl / (rnh * rnh)) * dt;
    g.pv = m3(0.0lf, 1.0lf / rnh, 0.0lf, -1.0lf / rmh, 0.0lf, 0.0lf, 0.0lf, -tl / rnh, 0.0lf) * dt;
    let w_in = earth_rate_sc(sc) + transport_rate_sc(r, tl, h, nav.vel_ned_m_s);
    g.pp = skew_d(w_in) * (-dt);
    g.pbg = c * dt;
    g.psg = (c * diag3(w_b)) * dt;
    let ct = vec4<f64>(prm.corr_time_s[0], prm.corr_time_s[1], prm.corr_time_s[2], prm.corr_time_s[3]);
    // Φ diagonal of the Gauss-Markov states: 1 + (−1/T)·dt, as ekf::propagate_covariance
    g.gm = vec4<f64>(1.0lf) + (-1.0lf / ct) * dt;
    g.dt = dt;
    return g;
}

// ½·dt·Q blocks (ekf::process_noise): VEL and ATT full blocks, the rest diagonal.
struct HalfQ {
    vel: mat3x3<f64>,
    att: mat3x3<f64>,
    bg: vec3<f64>,
    ba: vec3<f64>,
    sg: vec3<f64>,
    sa: vec3<f64>,
}

fn half_q_dt(dt: f64) -> HalfQ {
    var q: HalfQ;
    let c = dcm_from_quat(nav.q_ned_from_body);
    let vrw = v3a(prm.vrw_m_s_sqrt_s);
    let arw = v3a(prm.arw_rad_sqrt_s);
    let k = 0.5lf * dt;
    q.vel = (c * diag3(vrw * vrw) * transpose(c)) * k;
    q.att = (c * diag3(arw * arw) * transpose(c)) * k;
    let s_bg = v3a(prm.gyro_bias_std_rad_s);
    let s_ba = v3a(prm.accel_bias_std_m_s2);
    let s_sg = v3a(prm.gyro_scale_std);
    let s_sa = v3a(prm.accel_scale_std);
    q.bg = (2.0lf * s_bg * s_bg / prm.corr_time_s[0]) * k;
    q.ba = (2.0lf * s_ba * s_ba / prm.corr_time_s[1]) * k;
    q.sg = (2.0lf * s_sg * s_sg / prm.corr_time_s[2]) * k;
    q.sa = (2.0lf * s_sa * s_sa / prm.corr_time_s[3]) * k;
    return q;
}

// ======================================================== layout-specific: covariance phases
// Thread 0's value of x, for every thread of the group (barrier, load, barrier).
fn uniform_u32(x: u32) -> u32 {
    if (lid == 0u) {
        wg_word = x;
    }
    return workgroupUniformLoad(&wg_word);
}

// ½dtQ block of diagonal block b (filter.wgsl's add_half_q; POS has none)
fn add_half_q_block(b: u32, m: mat3x3<f64>, q: HalfQ) -> mat3x3<f64> {
    switch (b) {
        case B_VEL: { return m + q.vel; }
        case B_ATT: { return m + q.att; }
        case B_BG: { return m + diag3(q.bg); }
        case B_BA: { return m + diag3(q.ba); }
        case B_SG: { return m + diag3(q.sg); }
        case B_SA: { return m + diag3(q.sa); }
        default: { return m; }
    }
}

// (Φ·A)[I][J] with A = cov (filter.wgsl's first loop of propagate_cov)
fn phi_a_block(g: GBlocks, i: u32, j: u32) -> mat3x3<f64> {
    switch (i) {
        case B_POS: {
            let a_r = cov[7u * B_POS + j];
            let a_v = cov[7u * B_VEL + j];
            return a_r + g.rr * a_r + a_v * g.dt;
        }
        case B_VEL: {
            let a_r = cov[7u * B_POS + j];
            let a_v = cov[7u * B_VEL + j];
            let a_p = cov[7u * B_ATT + j];
            let a_ba = cov[7u * B_BA + j];
            let a_sa = cov[7u * B_SA + j];
            return a_v + g.vr * a_r + g.vv * a_v + g.vp * a_p + g.vba * a_ba + g.vsa * a_sa;
        }
        case B_ATT: {
            let a_r = cov[7u * B_POS + j];
            let a_v = cov[7u * B_VEL + j];
            let a_p = cov[7u * B_ATT + j];
            let a_bg = cov[7u * B_BG + j];
            let a_sg = cov[7u * B_SG + j];
            return a_p + g.pr * a_r + g.pv * a_v + g.pp * a_p + g.pbg * a_bg + g.psg * a_sg;
        }
        case B_BG: { return cov[7u * B_BG + j] * g.gm.x; }
        case B_BA: { return cov[7u * B_BA + j] * g.gm.y; }
        case B_SG: { return cov[7u * B_SG + j] * g.gm.z; }
        default: { return cov[7u * B_SA + j] * g.gm.w; }
    }
}

// (M·Φᵀ)[I][J] with M = scratch (filter.wgsl's second loop of propagate_cov)
fn a_phit_block(g: GBlocks, i: u32, j: u32) -> mat3x3<f64> {
    switch (j) {
        case B_POS: {
            let m_r = scratch[7u * i + B_POS];
            let m_v = scratch[7u * i + B_VEL];
            return m_r + m_r * transpose(g.rr) + m_v * g.dt;
        }
        case B_VEL: {
            let m_r = scratch[7u * i + B_POS];
            let m_v = scratch[7u * i + B_VEL];
            let m_p = scratch[7u * i + B_ATT];
            let m_ba = scratch[7u * i + B_BA];
            let m_sa = scratch[7u * i + B_SA];
            return m_v + m_r * transpose(g.vr) + m_v * transpose(g.vv) + m_p * transpose(g.vp) + m_ba * transpose(g.vba) + m_sa * transpose(g.vsa);
        }
        case B_ATT: {
            let m_r = scratch[7u * i + B_POS];
            let m_v = scratch[7u * i + B_VEL];
            let m_p = scratch[7u * i + B_ATT];
            let m_bg = scratch[7u * i + B_BG];
            let m_sg = scratch[7u * i + B_SG];
            return m_p + m_r * transpose(g.pr) + m_v * transpose(g.pv) + m_p * transpose(g.pp) + m_bg * transpose(g.pbg) + m_sg * transpose(g.psg);
        }
        case B_BG: { return scratch[7u * i + B_BG] * g.gm.x; }
        case B_BA: { return scratch[7u * i + B_BA] * g.gm.y; }
        case B_SG: { return scratch[7u * i + B_SG] * g.gm.z; }
        default: { return scratch[7u * i + B_SA] * g.gm.w; }
    }
}

// P ← Φ (P + ½dtQ) Φᵀ + ½dtQ, symmetrised (ekf::propagate_covariance), over the 28 pairs.
// Called in uniform control flow by every thread.
fn propagate_cov(g: GBlocks, q: HalfQ) {
    workgroupBarrier(); // earlier readers of cov (variance checks) are done
    if (pi < 7u && pi == pj) {
        cov[8u * pi] = add_half_q_block(pi, cov[8u * pi], q);
    }
    workgroupBarrier();
    if (pi < 7u) {
        scratch[7u * pi + pj] = phi_a_block(g, pi, pj);
        if (pi != pj) {
            scratch[7u * pj + pi] = phi_a_block(g, pj, pi);
        }
    }
    workgroupBarrier();
    if (pi < 7u) {
        let c_ij = a_phit_block(g, pi, pj);
        if (pi == pj) {
            cov[8u * pi] = add_half_q_block(pi, 0.5lf * (c_ij + transpose(c_ij)), q);
        } else {
            let c_ji = a_phit_block(g, pj, pi);
            let s = 0.5lf * (c_ij + transpose(c_ji));
            cov[7u * pi + pj] = s;
            cov[7u * pj + pi] = transpose(s);
        }
    }
    workgroupBarrier();
}

// 0 if every variance is finite and ≥ 0, else the divergence reason (first offending state).
// Reads only; every thread gets the same answer (callers take thread 0's with uniform_u32).
fn check_variances() -> u32 {
    for (var b = 0u; b < 7u; b = b + 1u) {
        let m = cov[8u * b];
        for (var k = 0u; k < 3u; k = k + 1u) {
            let d = m[k][k];
            if (!is_finite_d(d)) {
                return DIV_NON_FINITE;
            }
            if (d < 0.0lf) {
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
    h0: mat3x3<f64>,
    b1: u32,
    h1: mat3x3<f64>,
    z: vec3<f64>,
    r: vec3<f64>,
}

struct Outcome {
    ok: bool,
    accepted: bool,
    nis: f64,
    nll: f64,
}

struct Chol {
    ok: bool,
    l: mat3x3<f64>,
}

// Lower Cholesky factor of a symmetric 3×3 matrix (fails unless positive definite).
fn chol3(s: mat3x3<f64>) -> Chol {
    var c: Chol;
    c.ok = false;
    let d0 = s[0][0];
    if (!(d0 > 0.0lf)) {
        return c;
    }
    let l00 = sqrt(d0);
    let l10 = s[0][1] / l00;
    let l20 = s[0][2] / l00;
    let d1 = s[1][1] - l10 * l10;
    if (!(d1 > 0.0lf)) {
        return c;
    }
    let l11 = sqrt(d1);
    let l21 = (s[1][2] - l20 * l10) / l11;
    let d2 = s[2][2] - l20 * l20 - l21 * l21;
    if (!(d2 > 0.0lf)) {
        return c;
    }
    let l22 = sqrt(d2);
    c.ok = is_finite_d(l00 + l11 + l22 + l10 + l20 + l21);
    c.l = m3(l00, 0.0lf, 0.0lf, l10, l11, 0.0lf, l20, l21, l22);
    return c;
}

// Inverse of a lower-triangular 3×3 matrix.
fn inv_lower3(l: mat3x3<f64>) -> mat3x3<f64> {
    let a = l[0][0];
    let b = l[0][1];
    let c = l[1][1];
    let d = l[0][2];
    let e = l[1][2];
    let f = l[2][2];
    let ia = 1.0lf / a;
    let ic = 1.0lf / c;
    let i_f = 1.0lf / f;
    let x10 = -b * ia * ic;
    let x21 = -e * ic * i_f;
    let x20 = -(d * ia + e * x10) * i_f;
    return m3(ia, 0.0lf, 0.0lf, x10, ic, 0.0lf, x20, x21, i_f);
}

fn blk(i: u32, j: u32) -> mat3x3<f64> {
    if (j == NO_BLOCK) {
        return mat3x3<f64>();
    }
    return cov[7u * i + j];
}

// P'[I][J] = A − W Kᵀ + K R Kᵀ with A = P − K Uᵀ (filter.wgsl's in-place Joseph loop)
fn joseph_block(i: u32, j: u32, rm: mat3x3<f64>) -> mat3x3<f64> {
    let k_i = scratch[7u + i];
    let w_i = scratch[14u + i];
    let kr = k_i * rm;
    let t_kj = transpose(scratch[7u + j]);
    let a_ij = cov[7u * i + j] - k_i * transpose(scratch[j]);
    return a_ij - w_i * t_kj + kr * t_kj;
}

const JOSEPH_FAIL: u32 = 0u;
const JOSEPH_REJECT: u32 = 1u;
const JOSEPH_ACCEPT: u32 = 2u;

// Joseph-form update (ekf::joseph_update) with dx = 0 before it; feeds dx back when accepted.
// Called in uniform control flow by every thread; the scalar part (S, its Cholesky factor,
// NIS, the gate and inflation) runs in every thread on the same workgroup data, and thread 0's
// verdict is the group's.
fn joseph(ms: Meas, gate_chi2: f64, inflate: bool) -> Outcome {
    var o: Outcome;
    o.ok = false;
    o.accepted = false;
    // padding: unused rows get R = 1 and zero H, ν = 0 (no effect on NIS, det, K)
    var r = ms.r;
    var used = vec3<f64>(1.0lf, 1.0lf, 1.0lf);
    if (ms.m < 3u) { r.z = 1.0lf; used.z = 0.0lf; }
    if (ms.m < 2u) { r.y = 1.0lf; used.y = 0.0lf; }
    let nu = ms.z * used;
    let t_h0 = transpose(ms.h0);
    let t_h1 = transpose(ms.h1);
    // U = P Hᵀ by block rows (scratch[i], 3 × m), one row per thread
    workgroupBarrier(); // earlier readers of scratch are done
    if (lid < 7u) {
        scratch[lid] = blk(lid, ms.b0) * t_h0 + blk(lid, ms.b1) * t_h1;
    }
    workgroupBarrier();
    var u0 = scratch[ms.b0];
    var u1 = mat3x3<f64>();
    if (ms.b1 != NO_BLOCK) {
        u1 = scratch[ms.b1];
    }
    let hph = ms.h0 * u0 + ms.h1 * u1;
    var s = hph + diag3(r);
    var ch = chol3(s);
    var verdict = JOSEPH_FAIL;
    var linv = mat3x3<f64>();
    if (ch.ok) {
        linv = inv_lower3(ch.l);
        let y = linv * nu;
        o.nis = dot(y, y);
        let ln_det = 2.0lf * (ln_d(ch.l[0][0]) + ln_d(ch.l[1][1]) + ln_d(ch.l[2][2]));
        o.nll = 0.5lf * (ln_det + f64(ms.m) * MATH_LN_2PI + o.nis);
        verdict = JOSEPH_ACCEPT;
        if (gate_chi2 > 0.0lf && o.nis > gate_chi2) {
            if (!inflate) {
                verdict = JOSEPH_REJECT;
            } else {
                let k = o.nis / gate_chi2;
                r = ms.r * k;
                if (ms.m < 3u) { r.z = 1.0lf; }
                if (ms.m < 2u) { r.y = 1.0lf; }
                s = hph + diag3(r);
                ch = chol3(s);
                if (!ch.ok) {
                    verdict = JOSEPH_FAIL;
                } else {
                    linv = inv_lower3(ch.l);
                }
            }
        }
    }
    verdict = uniform_u32(verdict);
    if (verdict == JOSEPH_FAIL) {
        return o;
    }
    o.ok = true;
    if (verdict == JOSEPH_REJECT) {
        return o;
    }
    o.accepted = true;
    let s_inv = transpose(linv) * linv;
    // K = U S⁻¹ (block rows, into scratch[7 + i]); dx = K ν (every thread, for the feedback)
    var dx: array<vec3<f64>, 7>;
    for (var i = 0u; i < 7u; i = i + 1u) {
        dx[i] = (scratch[i] * s_inv) * nu;
    }
    if (lid < 7u) {
        scratch[7u + lid] = scratch[lid] * s_inv;
    }
    workgroupBarrier();
    // W = A Hᵀ with A = (I − KH)P = P − K Uᵀ, by block rows (scratch[14 + i])
    let t_u0 = transpose(u0);
    let t_u1 = transpose(u1);
    if (lid < 7u) {
        let k_i = scratch[7u + lid];
        let a0 = blk(lid, ms.b0) - k_i * t_u0;
        var w = a0 * t_h0;
        if (ms.b1 != NO_BLOCK) {
            let a1 = blk(lid, ms.b1) - k_i * t_u1;
            w = w + a1 * t_h1;
        }
        scratch[14u + lid] = w;
    }
    workgroupBarrier();
    // P' = A − W Kᵀ + K R Kᵀ, symmetrised, by block pairs: the pair's thread computes both
    // halves (each block only needs its own cov block and U, K, W)
    let rm = diag3(r * used);
    if (pi < 7u) {
        let p_ij = joseph_block(pi, pj, rm);
        if (pi == pj) {
            cov[8u * pi] = 0.5lf * (p_ij + transpose(p_ij));
        } else {
            let p_ji = joseph_block(pj, pi, rm);
            let sym = 0.5lf * (p_ij + transpose(p_ji));
            cov[7u * pi + pj] = sym;
            cov[7u * pj + pi] = transpose(sym);
        }
    }
    workgroupBarrier();
    let bad = uniform_u32(check_variances());
    if (bad != 0u) {
        o.ok = false;
        flag(bad);
        return o;
    }
    feedback(dx);
    return o;
}

// filter::Filter::feedback
fn feedback(dx: array<vec3<f64>, 7>) {
    let p = geodetic_plus_ned(nav.lat_rad, nav.lon_rad, nav.h_m, -dx[B_POS]);
    nav.lat_rad = p.x;
    nav.lon_rad = p.y;
    nav.h_m = p.z;
    nav.vel_ned_m_s = nav.vel_ned_m_s - dx[B_VEL];
    nav.q_ned_from_body = quat_mul(quat_from_rotvec(dx[B_ATT]), nav.q_ned_from_body);
    set_ierr(0u, ierr(0u) - dx[B_BG]);
    set_ierr(1u, ierr(1u) - dx[B_BA]);
    set_ierr(2u, ierr(2u) - dx[B_SG]);
    set_ierr(3u, ierr(3u) - dx[B_SA]);
}

// Filter::apply + record: run the update, flag on failure, accumulate the statistics
// (stats slot k: count, Σ NIS, Σ NLL, rejected).
fn apply_and_record(ms: Meas, gate_chi2: f64, inflate: bool, k: u32) -> Outcome {
    let o = joseph(ms, gate_chi2, inflate);
    if (!o.ok) {
        // a failed Cholesky is reported as non-finite (as the CPU does); a failed variance
        // check has flagged its own reason already
        flag(DIV_NON_FINITE);
        return o;
    }
    if (o.accepted) {
        st.stats[4u * k] = st.stats[4u * k] + 1.0lf;
        st.stats[4u * k + 1u] = st.stats[4u * k + 1u] + o.nis;
        st.stats[4u * k + 2u] = st.stats[4u * k + 2u] + o.nll;
    } else {
        st.stats[4u * k + 3u] = st.stats[4u * k + 3u] + 1.0lf;
    }
    return o;
}

const UPD_GNSS: u32 = 0u;
const UPD_ZUPT: u32 = 1u;
const UPD_NHC: u32 = 2u;
const UPD_ZIHR: u32 = 3u;
const UPD_NONE: u32 = 99u;

fn identity3() -> mat3x3<f64> {
    return mat3x3<f64>(vec3<f64>(1.0lf, 0.0lf, 0.0lf), vec3<f64>(0.0lf, 1.0lf, 0.0lf), vec3<f64>(0.0lf, 0.0lf, 1.0lf));
}

// The measurement of update `kind` (its `stats` slot is `kind`) at the current state.
// CUPT, paper eq. 9-11 (updates::cupt_eq9_11 with Filter::gnss_update's σ): fix `fi`.
// ZUPT, eq. 5-6; NHC, eq. 12; ZIHR, eq. 13-14 over `since_s`.
fn build_meas(kind: u32, fi: u32, since_s: f64) -> Meas {
    var ms: Meas;
    ms.b1 = NO_BLOCK;
    let c = dcm_from_quat(nav.q_ned_from_body);
    if (kind == UPD_GNSS) {
        let fix = f_gnss[fi];
        let scale = prm.gnss_std_scale[fix.solution];
        let fl = prm.gnss_std_floor_m;
        let sd = vec3<f64>(max(fix.std_ned_m[0], fl), max(fix.std_ned_m[1], fl), max(fix.std_ned_m[2], fl)) * scale;
        let l_n = c * v3a(prm.lever_arm_body_m);
        let ant = geodetic_plus_ned(nav.lat_rad, nav.lon_rad, nav.h_m, l_n);
        ms.m = 3u;
        ms.z = ned_offset_m(fix.lat_rad, fix.lon_rad, fix.h_m, ant.x, ant.y, ant.z);
        ms.b0 = B_POS;
        ms.h0 = identity3();
        ms.b1 = B_ATT;
        ms.h1 = skew_d(l_n);
        ms.r = sd * sd;
    } else if (kind == UPD_ZUPT) {
        ms.m = 3u;
        ms.b0 = B_VEL;
        ms.h0 = identity3();
        ms.z = nav.vel_ned_m_s;
        let s = prm.zupt_std_m_s;
        ms.r = vec3<f64>(s * s);
    } else if (kind == UPD_NHC) {
        let p = prm.vehicle_from_body;
        let vfb = m3(p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8]);
        let vfn = vfb * transpose(c);
        let v = nav.vel_ned_m_s;
        let v_v = vfn * v;
        let h_phi = vfn * skew_d(-v);
        ms.m = 2u;
        // rows y, z (row r of a WGSL matrix is (m[0][r], m[1][r], m[2][r]))
        ms.b0 = B_VEL;
        ms.h0 = m3(vfn[0][1], vfn[1][1], vfn[2][1], vfn[0][2], vfn[1][2], vfn[2][2], 0.0lf, 0.0lf, 0.0lf);
        ms.b1 = B_ATT;
        ms.h1 = m3(h_phi[0][1], h_phi[1][1], h_phi[2][1], h_phi[0][2], h_phi[1][2], h_phi[2][2], 0.0lf, 0.0lf, 0.0lf);
        ms.z = vec3<f64>(v_v.y, v_v.z, 0.0lf);
        let s = prm.nhc_std_m_s;
        ms.r = vec3<f64>(s * s, s * s, 0.0lf);
    } else {
        let rpy = euler_from_dcm(c);
        let sr = sincos_d(rpy.x);
        let cp = cos_d(rpy.y);
        ms.m = 1u;
        ms.b0 = B_BG;
        // row 0 = (0, −sin φ / cos θ · Δt, −cos φ / cos θ · Δt)
        ms.h0 = m3(0.0lf, -sr.x / cp * since_s, -sr.y / cp * since_s, 0.0lf, 0.0lf, 0.0lf, 0.0lf, 0.0lf, 0.0lf);
        ms.z = vec3<f64>(wrap_pi_d(rpy.z - st.zihr_heading_rad), 0.0lf, 0.0lf);
        let s = prm.zihr_std_rad;
        ms.r = vec3<f64>(s * s, 0.0lf, 0.0lf);
    }
    return ms;
}

// One update of any kind (the single call site of the Joseph update, so that it is inlined
// once), with Filter::gnss_update's gate-storm bookkeeping for GNSS.
fn run_update(kind: u32, fi: u32, since_s: f64) {
    if (kind == UPD_GNSS && diverged()) {
        return;
    }
    let ms = build_meas(kind, fi, since_s);
    var gate = 0.0lf;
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

fn lever_ned() -> vec3<f64> {
    return dcm_from_quat(nav.q_ned_from_body) * v3a(prm.lever_arm_body_m);
}

fn yaw_of_nav() -> vec3<f64> {
    return euler_from_dcm(dcm_from_quat(nav.q_ned_from_body));
}

// ---------------------------------------------------------------- streaming step
// Filter::propagate: correct, mechanize, propagate P, check.
fn propagate(raw_dth: vec3<f64>, raw_dv: vec3<f64>, dt: f64) {
    let one = vec3<f64>(1.0lf);
    let dth = (raw_dth - ierr(0u) * dt) / (one + ierr(2u));
    let dv = (raw_dv - ierr(1u) * dt) / (one + ierr(3u));
    var n = nav;
    var m = mem;
    mech_step(&n, &m, dth, dv, dt);
    nav = n;
    mem = m;
    st.t_s = st.t_s + dt;
    let g = system_blocks(dv / dt, dth / dt, dt);
    let q = half_q_dt(dt);
    propagate_cov(g, q);
    let bad = uniform_u32(check_variances());
    if (bad != 0u) {
        flag(bad);
        return;
    }
    let vn = sqrt(dot(nav.vel_ned_m_s, nav.vel_ned_m_s));
    if (!(is_finite_d(nav.lat_rad) && is_finite_d(nav.h_m) && is_finite_d(vn))) {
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
    return v < 0.0lf || v < prm.static_gnss_speed_max_m_s;
}

fn win_at(k: u32) -> u32 {
    return (inst * fd.win_cap + (k % fd.win_cap)) * 3u;
}

// StaticDetector::push + is_static
fn detector_push(dt: f64, f: f64, w: f64) -> bool {
    let slot = win_at(st.win_head + st.win_len);
    f_win[slot] = dt;
    f_win[slot + 1u] = f;
    f_win[slot + 2u] = w;
    st.win_len = st.win_len + 1u;
    st.win_sum_dt = st.win_sum_dt + dt;
    st.win_sum_f = st.win_sum_f + f;
    st.win_sum_f2 = st.win_sum_f2 + f * f;
    st.win_sum_w = st.win_sum_w + w;
    let window_s = prm.static_window_s;
    while (st.win_sum_dt > window_s && st.win_len > 1u) {
        let o = win_at(st.win_head);
        let d = f_win[o];
        let a = f_win[o + 1u];
        let b = f_win[o + 2u];
        st.win_head = (st.win_head + 1u) % fd.win_cap;
        st.win_len = st.win_len - 1u;
        st.win_sum_dt = st.win_sum_dt - d;
        st.win_sum_f = st.win_sum_f - a;
        st.win_sum_f2 = st.win_sum_f2 - a * a;
        st.win_sum_w = st.win_sum_w - b;
    }
    let n = f64(st.win_len);
    if (n < 2.0lf || st.win_sum_dt < 0.9lf * window_s) {
        return false;
    }
    let mean_f = st.win_sum_f / n;
    let var_f = max(st.win_sum_f2 / n - mean_f * mean_f, 0.0lf);
    return sqrt(var_f) < prm.static_accel_std_max_m_s2 && st.win_sum_w / n < prm.static_gyro_mean_max_rad_s;
}

// Filter::push_imu with Filter::motion_constraints, as a loop of actions (optionally
// propagate a piece of the increment, then optionally one update) so that the propagation
// and the update each have a single call site. Returns true when the sample was used.
fn push_imu(si: u32) -> bool {
    if (diverged()) {
        return false;
    }
    let s = f_imu[si];
    let t_end = s.t_s - prm.imu_time_offset_s;
    if (st.has_prev_t_end < 0.5lf) {
        st.prev_t_end_s = t_end;
        st.has_prev_t_end = 1.0lf;
        return false;
    }
    let t_begin = st.prev_t_end_s;
    if (!(t_end > t_begin)) {
        // duplicate or backward stamp: skipped
        return false;
    }
    st.prev_t_end_s = t_end;
    if (t_end <= st.t_s) {
        return false;
    }
    let dt_full = t_end - t_begin;
    if (t_begin > st.t_s) {
        st.t_s = t_begin;
    }
    let f_dth = v3a(s.dtheta_rad);
    let f_dv = v3a(s.dvel_m_s);
    // remaining = full.scaled((t_end − t)/dt_full)
    let fr0 = (t_end - st.t_s) / dt_full;
    var r_dth = f_dth * fr0;
    var r_dv = f_dv * fr0;
    var r_dt = dt_full * fr0;
    // stage 0: pending fixes up to t_end; 1: the rest of the increment; 2: motion constraints
    var stage = 0u;
    var do_zupt = false;
    var do_zihr = false;
    var do_nhc = false;
    var since = 0.0lf;
    loop {
        var prop = false;
        var p_dth = r_dth;
        var p_dv = r_dv;
        var p_dt = r_dt;
        var kind = UPD_NONE;
        var fi = 0u;
        var finish_step = false;
        var stop = false;
        if (stage == 0u) {
            var found = false;
            while (st.pend_lo < st.gnss_next) {
                let cand = f_gnss[st.pend_lo];
                if ((cand.flags & GNSS_WITHHELD) != 0u) {
                    st.pend_lo = st.pend_lo + 1u; // withheld: never queued
                    continue;
                }
                if (cand.t_s <= t_end) {
                    found = true;
                    fi = st.pend_lo;
                    st.pend_lo = st.pend_lo + 1u;
                }
                break;
            }
            if (found) {
                kind = UPD_GNSS;
                let part_dt = f_gnss[fi].t_s - st.t_s;
                if (part_dt > 0.0lf && r_dt > 0.0lf) {
                    let a = part_dt / r_dt;
                    prop = true;
                    p_dth = r_dth * a;
                    p_dv = r_dv * a;
                    p_dt = r_dt * a;
                    let b = (r_dt - part_dt) / r_dt;
                    r_dth = r_dth * b;
                    r_dv = r_dv * b;
                    r_dt = r_dt * b;
                }
            } else {
                prop = r_dt > 1e-12lf;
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
                stop = true;
            }
        }
        // thread 0's decision for the group (every thread computed the same one)
        let dec = uniform_u32(kind * 4u + select(0u, 2u, prop) + select(0u, 1u, stop));
        kind = dec / 4u;
        prop = (dec & 2u) != 0u;
        if ((dec & 1u) != 0u) {
            break;
        }
        if (prop) {
            propagate(p_dth, p_dv, p_dt);
        }
        if (finish_step) {
            st.t_s = t_end;
            st.step = st.step + 1u;
            // Filter::motion_constraints: decide the updates of this step
            // rates over the nominal interval (running mean), immune to stamp jitter
            if (st.mean_dt_s > 0.0lf) {
                st.mean_dt_s = st.mean_dt_s + 0.01lf * (dt_full - st.mean_dt_s);
            } else {
                st.mean_dt_s = dt_full;
            }
            let nominal = st.mean_dt_s;
            let det = detector_push(dt_full, sqrt(dot(f_dv, f_dv)) / nominal, sqrt(dot(f_dth, f_dth)) / nominal);
            if (gnss_speed_ok() && det) {
                if (st.is_static < 0.5lf) {
                    st.is_static = 1.0lf;
                    st.static_since_s = st.t_s;
                    st.last_static_update_s = st.t_s;
                    st.zihr_heading_rad = yaw_of_nav().z;
                }
                since = st.t_s - st.last_static_update_s;
                if (since >= prm.static_update_interval_s) {
                    do_zupt = (prm.flags & PF_ZUPT) != 0u;
                    do_zihr = (prm.flags & PF_ZIHR) != 0u;
                    st.last_static_update_s = st.t_s;
                }
            } else {
                st.is_static = 0.0lf;
                if ((prm.flags & PF_NHC) != 0u && st.t_s - st.last_nhc_s >= prm.nhc_interval_s
                    && sqrt(dot(nav.vel_ned_m_s, nav.vel_ned_m_s)) > prm.nhc_min_speed_m_s) {
                    do_nhc = true;
                    st.last_nhc_s = st.t_s;
                }
            }
        }
        if (kind != UPD_NONE) {
            run_update(kind, fi, since);
            if (kind == UPD_ZIHR) {
                st.zihr_heading_rad = yaw_of_nav().z;
            }
        }
    }
    return !diverged();
}

fn add_err(k: u32, e: f64) {
    st.errs[4u * k] = st.errs[4u * k] + 1.0lf;
    st.errs[4u * k + 1u] = st.errs[4u * k + 1u] + e;
    st.errs[4u * k + 2u] = st.errs[4u * k + 2u] + e * e;
    if (abs(e) > st.errs[4u * k + 3u]) {
        st.errs[4u * k + 3u] = abs(e);
    }
}

// TruthCursor::at + the error sums of run_instance into ERRS_ORDER slots base..base+6 (0: the
// IMU decimation, ERRS_AT_GNSS: the GNSS epochs); returns false if the error bound is hit.
fn eval_truth(t: f64, base: u32) -> bool {
    let n = fd.n_truth;
    if (n == 0u || t < f_truth[0].t_s || t > f_truth[n - 1u].t_s) {
        return true;
    }
    while (st.truth_i + 1u < n && f_truth[st.truth_i + 1u].t_s < t) {
        st.truth_i = st.truth_i + 1u;
    }
    let a = f_truth[st.truth_i];
    var b = a;
    if (st.truth_i + 1u < n) {
        b = f_truth[st.truth_i + 1u];
    }
    if (b.t_s - a.t_s > fd.truth_max_gap_s) {
        return true;
    }
    let span = b.t_s - a.t_s;
    var w = 0.0lf;
    if (span > 0.0lf) {
        w = clamp((t - a.t_s) / span, 0.0lf, 1.0lf);
    }
    let lat = a.lat_rad + w * (b.lat_rad - a.lat_rad);
    let lon = a.lon_rad + w * (b.lon_rad - a.lon_rad);
    let h = a.h_m + w * (b.h_m - a.h_m);
    let va = v3a(a.vel_ned_m_s);
    let vt = va + w * (v3a(b.vel_ned_m_s) - va);
    let ra = v3a(a.rpy_rad);
    let rb = v3a(b.rpy_rad);
    let rt = vec3<f64>(
        wrap_pi_d(ra.x + w * wrap_pi_d(rb.x - ra.x)),
        wrap_pi_d(ra.y + w * wrap_pi_d(rb.y - ra.y)),
        wrap_pi_d(ra.z + w * wrap_pi_d(rb.z - ra.z)),
    );
    let d = ned_offset_m(lat, lon, h, nav.lat_rad, nav.lon_rad, nav.h_m);
    let dv = nav.vel_ned_m_s - vt;
    let rpy = yaw_of_nav();
    let d3 = sqrt(dot(d, d));
    add_err(base + 0u, sqrt(d.x * d.x + d.y * d.y));
    add_err(base + 1u, d3);
    add_err(base + 2u, sqrt(dv.x * dv.x + dv.y * dv.y));
    add_err(base + 3u, sqrt(dot(dv, dv)));
    add_err(base + 4u, wrap_pi_d(rpy.x - rt.x));
    add_err(base + 5u, wrap_pi_d(rpy.y - rt.y));
    add_err(base + 6u, wrap_pi_d(rpy.z - rt.z));
    if (!(d3 <= fd.error_bound_m) && !diverged()) {
        st.div_reason = DIV_ERROR_BOUND;
        st.div_step = st.step;
        st.div_t_s = t;
        return false;
    }
    return true;
}

// artificial-outage drift at the last withheld fix of a window (run_instance)
fn outage_check(t: f64) {
    if (st.outage_target == NONE_U32) {
        return;
    }
    let tgt = f_gnss[st.outage_target];
    let ant = geodetic_plus_ned(nav.lat_rad, nav.lon_rad, nav.h_m, lever_ned());
    if (t >= tgt.t_s) {
        var p = ant;
        if (st.prev_ant_valid > 0.5lf && t > st.prev_ant_t_s) {
            let w = clamp((tgt.t_s - st.prev_ant_t_s) / (t - st.prev_ant_t_s), 0.0lf, 1.0lf);
            p = vec3<f64>(
                st.prev_ant_lat_rad + w * (ant.x - st.prev_ant_lat_rad),
                st.prev_ant_lon_rad + w * (ant.y - st.prev_ant_lon_rad),
                st.prev_ant_h_m + w * (ant.z - st.prev_ant_h_m),
            );
        }
        let d = ned_offset_m(tgt.lat_rad, tgt.lon_rad, tgt.h_m, p.x, p.y, p.z);
        add_err(7u, sqrt(d.x * d.x + d.y * d.y));
        st.outage_target = NONE_U32;
    }
    st.prev_ant_valid = 1.0lf;
    st.prev_ant_t_s = t;
    st.prev_ant_lat_rad = ant.x;
    st.prev_ant_lon_rad = ant.y;
    st.prev_ant_h_m = ant.z;
}

// ======================================================== layout-specific: load / store
// Thread t < 21 moves packed row t (21 − t values, row start t(43 − t)/2).
fn load_cov() {
    if (lid < N_STATES) {
        let i = lid;
        let base = inst * N_COV_UNIQUE + (i * (2u * N_STATES + 1u - i)) / 2u;
        for (var j = i; j < N_STATES; j = j + 1u) {
            let v = f_cov[base + j - i];
            cov[7u * (i / 3u) + j / 3u][j % 3u][i % 3u] = v;
            cov[7u * (j / 3u) + i / 3u][i % 3u][j % 3u] = v;
        }
    }
    workgroupBarrier();
}

fn store_cov() {
    workgroupBarrier();
    if (lid < N_STATES) {
        let i = lid;
        let base = inst * N_COV_UNIQUE + (i * (2u * N_STATES + 1u - i)) / 2u;
        for (var j = i; j < N_STATES; j = j + 1u) {
            f_cov[base + j - i] = cov[7u * (i / 3u) + j / 3u][j % 3u][i % 3u];
        }
    }
}

fn load_nav_state(g: GpuNav) {
    nav = NavNominal(
        g.lat_rad, g.lon_rad, g.h_m,
        v3a(g.vel_ned_m_s),
        vec4<f64>(g.q_ned_from_body[0], g.q_ned_from_body[1], g.q_ned_from_body[2], g.q_ned_from_body[3]),
    );
    mem = MechMemory(v3a(g.prev_dtheta_rad), v3a(g.prev_dvel_m_s), g.prev_dt_s, g.has_prev, v3a(g.prev_dvel_ned_m_s));
}

fn store_nav_state() {
    var g: GpuNav;
    g.lat_rad = nav.lat_rad;
    g.lon_rad = nav.lon_rad;
    g.h_m = nav.h_m;
    g.vel_ned_m_s = array<f64, 3>(nav.vel_ned_m_s.x, nav.vel_ned_m_s.y, nav.vel_ned_m_s.z);
    g.q_ned_from_body = array<f64, 4>(nav.q_ned_from_body.x, nav.q_ned_from_body.y, nav.q_ned_from_body.z, nav.q_ned_from_body.w);
    g.prev_dtheta_rad = array<f64, 3>(mem.prev_dtheta_rad.x, mem.prev_dtheta_rad.y, mem.prev_dtheta_rad.z);
    g.prev_dvel_m_s = array<f64, 3>(mem.prev_dvel_m_s.x, mem.prev_dvel_m_s.y, mem.prev_dvel_m_s.z);
    g.prev_dt_s = mem.prev_dt_s;
    g.has_prev = mem.has_prev;
    g.prev_dvel_ned_m_s = array<f64, 3>(mem.prev_dvel_ned_m_s.x, mem.prev_dvel_ned_m_s.y, mem.prev_dvel_ned_m_s.z);
    f_nav[inst] = g;
}

// ---------------------------------------------------------------- trajectories
// Point k of an instance with a trajectory slot: after its (k+1)·traj_every_n-th used step,
// where the CPU replay samples (host/src/replay.rs).
fn record_traj() {
    if (st.traj_slot == NONE_U32 || fd.traj_every_n == 0u || st.used % fd.traj_every_n != 0u) {
        return;
    }
    let k = st.used / fd.traj_every_n - 1u;
    if (k >= fd.traj_cap) {
        return;
    }
    var p: GpuTrajPoint;
    p.t_s = st.t_s;
    p.lat_rad = nav.lat_rad;
    p.lon_rad = nav.lon_rad;
    p.h_m = nav.h_m;
    p.vel_ned_m_s = array<f64, 3>(nav.vel_ned_m_s.x, nav.vel_ned_m_s.y, nav.vel_ned_m_s.z);
    p.q_ned_from_body = array<f64, 4>(nav.q_ned_from_body.x, nav.q_ned_from_body.y, nav.q_ned_from_body.z, nav.q_ned_from_body.w);
    p.imu_err = st.imu_err;
    var nav_blocks = array<u32, 3>(B_POS, B_VEL, B_ATT);
    for (var b = 0u; b < 3u; b = b + 1u) {
        let d = cov[8u * nav_blocks[b]];
        p.cov_nav[3u * b] = d[0][0];
        p.cov_nav[3u * b + 1u] = d[1][1];
        p.cov_nav[3u * b + 2u] = d[2][2];
    }
    p.cov_nav[9] = cov[8u * B_ATT][1][0];
    for (var u = 0u; u < 4u; u = u + 1u) {
        p.stats[2u * u] = st.stats[4u * u];
        p.stats[2u * u + 1u] = st.stats[4u * u + 1u];
    }
    p.valid = 1.0lf;
    f_traj[st.traj_slot * fd.traj_cap + k] = p;
}

// ---------------------------------------------------------------- the batch loop
// One workgroup per instance (workgroup_id.x = instance − fd.first_instance).
@compute @workgroup_size(28)
fn filter_run(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    // both exits are taken by the whole group (the same values for every thread)
    if (wid.x >= fd.n_instances) {
        return;
    }
    lid = li;
    inst = fd.first_instance + wid.x;
    st = f_state[inst];
    if (st.done != 0u) {
        return;
    }
    // block pair of this thread: the lid-th (I, J), I ≤ J, row by row; pi = 7 for lid ≥ 28
    var k = lid;
    var i = 0u;
    while (i < 7u && k >= 7u - i) {
        k = k - (7u - i);
        i = i + 1u;
    }
    pi = i;
    pj = i + k;
    prm = f_params[inst];
    load_nav_state(f_nav[inst]);
    load_cov(); // its barrier also orders every thread's reads above before thread 0's stores below
    for (var s = 0u; s < fd.n_samples; s = s + 1u) {
        let si = fd.first_sample + s;
        let t_end = f_imu[si].t_s - prm.imu_time_offset_s;
        while (st.gnss_next < fd.n_gnss && f_gnss[st.gnss_next].t_s <= t_end) {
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
        var stop = false;
        var used_step = false;
        let gnss_seen = st.stats[0] + st.stats[3];
        if (!push_imu(si)) {
            if (diverged()) {
                st.done = 1u;
                stop = true;
            }
        } else {
            used_step = true;
            st.used = st.used + 1u;
            let t = st.t_s;
            outage_check(t);
            if (fd.eval_every_n > 0u && st.used % fd.eval_every_n == 0u) {
                if (!eval_truth(t, 0u)) {
                    st.done = 1u;
                    stop = true;
                }
            }
            if (!stop && st.stats[0] + st.stats[3] != gnss_seen) {
                if (!eval_truth(t, ERRS_AT_GNSS)) {
                    st.done = 1u;
                    stop = true;
                }
            }
        }
        // (its workgroupUniformLoad is a barrier: every thread's covariance writes of this
        // step are visible to thread 0's record_traj below)
        if (uniform_u32(select(0u, 1u, stop)) != 0u) {
            break;
        }
        if (used_step && lid == 0u) {
            record_traj();
        }
    }
    if (lid == 0u) {
        f_state[inst] = st;
        store_nav_state();
    }
    store_cov();
}
