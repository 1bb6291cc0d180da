// The whole 24-state filter (the paper's 21 states and the fixes' Gauss-Markov error MP), one source for the three kernels (composed by
// gpu_layout::shader::filter_module*, preprocessor of gpu_layout::compose): mirror of
// kernels/src/ekf.rs (system matrix, trapezoidal covariance propagation, Joseph update),
// updates.rs (CUPT, ZUPT, NHC, ZIHR), filter_core.rs (push_imu / push_gnss, GNSS epochs
// splitting an increment, the coast across IMU recording gaps, static detection, motion
// constraints, feedback, divergence) and
// egi-runner's run cursor (host/runner/src/cursor.rs: the batch loop, GNSS push order,
// artificial outages, metrics against truth).
//
// Kernels (flags):
//  * (none): f64, one invocation per instance; covariance in private memory (filter_cov.wgsl);
//  * WG: f64, one workgroup per instance; P in workgroup memory, the covariance work split over
//    the group's threads (filter_cov_wg.wgsl, which explains the thread roles); the scalar work
//    runs redundantly in every thread, and the decisions that select barrier-containing code
//    are thread 0's (uniform_u32), so every barrier is in uniform control flow by construction;
//  * F32: the f32 variant for adapters without SHADER_F64 (filter_f32.wgsl: df64 whole values
//    and exact times; filter_cov.wgsl under F32: the compensated covariance).
// filter_f64.wgsl holds the f64 parts of both f64 kernels whose arithmetic differs from f32's.
// The code below is written once for all three: `real` is f64 or f32 and `lf` literals become
// f32 ones under F32 (`#real`); the libraries of both precisions and the GPU structs have one
// set of names (the f32 library's functions, structs and constants are named as the f64
// one's, the f32 mirrors are declared under the f64 mirrors' names), so no name is mapped;
// NAV_DCM / NAV_VEL are the f32 views of the df64 attitude and velocity under F32. What
// genuinely differs is in `#ifdef`s, with the same function names where only the argument
// types differ (geodetic_plus_ned / ned_offset_m take df64 positions in f32).
//
// Covariance: N_BLK × N_BLK (8 × 8) blocks of mat3x3<real> (block (I, J) holds rows 3I..3I+2,
// columns 3J..3J+2; WGSL matrices are column-major, so P[3I+r][3J+c] = cov[N_BLK·I+J][c][r];
// the diagonal block b is cov[BLK_DIAG·b]). Φ = I + F·dt is applied block-sparsely (F has 15
// non-zero 3×3 blocks plus the Gauss-Markov diagonal; none in the MP block, whose Φ is I), so
// one propagation is a few dozen 3×3 products and ~20 loop iterations; the storage copy is the
// packed upper triangle (N_COV_UNIQUE = 300 values; f32: hi parts then lo parts).
// Needs the library of its precision (math, earth, rot, mech; f32: df64 too) and the generated
// prelude/structs. The host sets the workgroup size through the override WG_SIZE.

#ifdef F32
#real f32
#define NAV_DCM nav_dcm()
#define NAV_VEL nav_vel()
#define WIN_STRIDE 6u
#else
#real f64
#define NAV_DCM dcm_from_quat(nav.q_ned_from_body)
#define NAV_VEL nav.vel_ned_m_s
#define WIN_STRIDE 5u
#endif

@group(0) @binding(0) var<uniform> fd: GpuFilterDispatch;
@group(0) @binding(1) var<storage, read> f_params: array<GpuParams>;
@group(0) @binding(2) var<storage, read> f_imu: array<GpuImu>;
@group(0) @binding(3) var<storage, read> f_gnss: array<GpuGnss>;
@group(0) @binding(4) var<storage, read> f_truth: array<GpuTruth>;
@group(0) @binding(5) var<storage, read_write> f_nav: array<GpuNav>;
@group(0) @binding(6) var<storage, read_write> f_cov: array<real>;
@group(0) @binding(7) var<storage, read_write> f_state: array<GpuFilterState>;
@group(0) @binding(8) var<storage, read_write> f_win: array<real>;
@group(0) @binding(9) var<storage, read_write> f_traj: array<GpuTrajPoint>;

// DIV_* (DivergenceReason codes), GATE_STORM_LEN, GAP_* (the recording-gap constants of
// filter_core.rs), PF_* (GpuParams flags), GNSS_* (GpuGnss flags) and NONE_U32 come from the
// generated prelude.
const NO_BLOCK: u32 = 99u;

#ifdef WG
// ---- per-workgroup (per-instance) covariance and scratch
var<workgroup> cov: array<mat3x3<f64>, N_BLK_SQ>;
var<workgroup> scratch: array<mat3x3<f64>, N_BLK_SQ>;
var<workgroup> wg_word: u32;
// ---- per-invocation copies of the scalar state (identical in every thread of a group)
#else
// ---- per-invocation working copies
var<private> cov: array<mat3x3<real>, N_BLK_SQ>;
#ifdef F32
// P = cov + cov_lo (compensated: every change of P is computed in f32 and added to the
// (hi, lo) pair by two_sum, so the small per-step increments are not rounded into P's
// ulp; see filter_cov.wgsl)
var<private> cov_lo: array<mat3x3<f32>, N_BLK_SQ>;
#endif
var<private> scratch: array<mat3x3<real>, N_BLK_SQ>;
#endif
var<private> nav: NavNominal;
var<private> mem: MechMemory;
var<private> st: GpuFilterState;
var<private> prm: GpuParams;
var<private> inst: u32;
#ifdef WG
// this thread's index in the group and its block pair (pi = N_BLK: no pair)
var<private> lid: u32;
var<private> pi: u32;
var<private> pj: u32;
#endif

#ifdef F32
#import filter_f32
#else
#import filter_f64
#endif

fn v3a(a: array<real, 3>) -> vec3<real> {
    return vec3<real>(a[0], a[1], a[2]);
}

fn ierr(k: u32) -> vec3<real> {
    return vec3<real>(st.imu_err[3u * k], st.imu_err[3u * k + 1u], st.imu_err[3u * k + 2u]);
}

fn set_ierr(k: u32, v: vec3<real>) {
    st.imu_err[3u * k] = v.x;
    st.imu_err[3u * k + 1u] = v.y;
    st.imu_err[3u * k + 2u] = v.z;
}

fn diag3(d: vec3<real>) -> mat3x3<real> {
    return mat3x3<real>(vec3<real>(d.x, 0.0lf, 0.0lf), vec3<real>(0.0lf, d.y, 0.0lf), vec3<real>(0.0lf, 0.0lf, d.z));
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
// (f32: the bias / scale-factor states are scaled by F32_SCALE_*, so the blocks that couple
// them to velocity and attitude carry the scale, and gm holds only δ = −dt/T of Φ = 1 + δ.)
struct GBlocks {
    rr: mat3x3<real>,
    vr: mat3x3<real>,
    vv: mat3x3<real>,
    vp: mat3x3<real>,
    vba: mat3x3<real>,
    vsa: mat3x3<real>,
    pr: mat3x3<real>,
    pv: mat3x3<real>,
    pp: mat3x3<real>,
    pbg: mat3x3<real>,
    psg: mat3x3<real>,
    // 1 + F·dt per IMU-error group (Φ's diagonal there, F = −1/T or 0 for a random walk; f32: F·dt)
    gm: vec4<real>,
    dt: real,
}

// m from row-major entries
fn m3(a: real, b: real, c: real, d: real, e: real, f: real, g: real, h: real, i: real) -> mat3x3<real> {
    return mat3x3<real>(vec3<real>(a, d, g), vec3<real>(b, e, h), vec3<real>(c, f, i));
}

// ekf::imu_error_f per group: −1/T for a Gauss-Markov state (T > 0), 0 for a random walk (T < 0).
fn imu_error_f(ct: vec4<real>) -> vec4<real> {
    return select(vec4<real>(0.0lf), vec4<real>(-1.0lf) / ct, ct > vec4<real>(0.0lf));
}

fn system_blocks(f_b: vec3<real>, w_b: vec3<real>, dt: real) -> GBlocks {
    var g: GBlocks;
#ifdef F32
    let lat = nav.lat.x;
    let h = df_f(nav.h);
#else
    let lat = nav.lat_rad;
    let h = nav.h_m;
#endif
    let sc = sincos_d(lat);
    let r = radii_sc(sc.x);
    let rm = r.x;
    let rn = r.y;
    let rmh = rm + h;
    let rnh = rn + h;
#ifdef F32
    let v_n = nav_vel();
    let vn = v_n.x;
    let ve = v_n.y;
    let vd = v_n.z;
#else
    let vn = nav.vel_ned_m_s.x;
    let ve = nav.vel_ned_m_s.y;
    let vd = nav.vel_ned_m_s.z;
#endif
    let sl = sc.x;
    let cl = sc.y;
    let tl = sl / cl;
    let wie = EARTH_WIE_RAD_S;
    let grav = normal_gravity_sc(sl, h);
    let c = NAV_DCM;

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
#ifdef F32
    g.vba = c * (-dt * F32_SCALE_BA);
    g.vsa = (c * diag3(f_b)) * (-dt * F32_SCALE_SA);
#else
    g.vba = c * (-dt);
    g.vsa = (c * diag3(f_b)) * (-dt);
#endif
    g.pr = m3(-wie * sl / rmh, 0.0lf, ve / (rnh * rnh),
              0.0lf, 0.0lf, -vn / (rmh * rmh),
              -wie * cl / rmh - ve / (rmh * rnh * cl * cl), 0.0lf, -ve * tl / (rnh * rnh)) * dt;
    g.pv = m3(0.0lf, 1.0lf / rnh, 0.0lf, -1.0lf / rmh, 0.0lf, 0.0lf, 0.0lf, -tl / rnh, 0.0lf) * dt;
#ifdef F32
    let w_in = earth_rate_sc(sc) + transport_rate_sc(r, tl, h, v_n);
    g.pp = skew_d(w_in) * (-dt);
    g.pbg = c * (dt * F32_SCALE_BG);
    g.psg = (c * diag3(w_b)) * (dt * F32_SCALE_SG);
#else
    let w_in = earth_rate_sc(sc) + transport_rate_sc(r, tl, h, nav.vel_ned_m_s);
    g.pp = skew_d(w_in) * (-dt);
    g.pbg = c * dt;
    g.psg = (c * diag3(w_b)) * dt;
#endif
    let ct = vec4<real>(prm.corr_time_s[0], prm.corr_time_s[1], prm.corr_time_s[2], prm.corr_time_s[3]);
    // Φ diagonal of the Gauss-Markov states: 1 + F·dt with F = ekf::imu_error_f(T) (−1/T, or 0
    // for a random walk, T < 0), as ekf::propagate_covariance
#ifdef F32
    // f32: only the small part δ = F·dt is stored (Φ = 1 + δ is applied as P + δP): 1 − 1.4e-6
    // rounded to f32 would be off by up to 9 % in δ, i.e. in the correlation time
    g.gm = imu_error_f(ct) * dt;
#else
    g.gm = vec4<f64>(1.0lf) + imu_error_f(ct) * dt;
#endif
    g.dt = dt;
    return g;
}

// ½·dt·Q blocks (ekf::process_noise): VEL and ATT full blocks, the rest diagonal; `coast`: a
// hold step across a recording gap, with the vehicle's unknown motion added to Q's velocity
// and heading diagonal (GAP_Q_*, as Filter::propagate / BatchFilter::propagate add them).
struct HalfQ {
    vel: mat3x3<real>,
    att: mat3x3<real>,
    bg: vec3<real>,
    ba: vec3<real>,
    sg: vec3<real>,
    sa: vec3<real>,
}

fn half_q_dt(dt: real, coast: bool) -> HalfQ {
    var q: HalfQ;
    let c = NAV_DCM;
    let vrw = v3a(prm.vrw_m_s_sqrt_s);
    let arw = v3a(prm.arw_rad_sqrt_s);
    let k = 0.5lf * dt;
    var qv = c * diag3(vrw * vrw) * transpose(c);
    var qa = c * diag3(arw * arw) * transpose(c);
    if (coast) {
        qv = qv + diag3(vec3<real>(GAP_Q_VEL_N, GAP_Q_VEL_E, GAP_Q_VEL_D));
        qa[2][2] = qa[2][2] + GAP_Q_HEADING;
    }
    q.vel = qv * k;
    q.att = qa * k;
#ifdef F32
    // σ in the scaled units (host-side conversion)
    let s_bg = v3a(prm.gyro_bias_std_scaled);
    let s_ba = v3a(prm.accel_bias_std_scaled);
    let s_sg = v3a(prm.gyro_scale_std_scaled);
    let s_sa = v3a(prm.accel_scale_std_scaled);
#else
    let s_bg = v3a(prm.gyro_bias_std_rad_s);
    let s_ba = v3a(prm.accel_bias_std_m_s2);
    let s_sg = v3a(prm.gyro_scale_std);
    let s_sa = v3a(prm.accel_scale_std);
#endif
    // ekf::imu_error_q: 2σ²/|T| (T < 0: a random walk of the same q)
    q.bg = (2.0lf * s_bg * s_bg / abs(prm.corr_time_s[0])) * k;
    q.ba = (2.0lf * s_ba * s_ba / abs(prm.corr_time_s[1])) * k;
    q.sg = (2.0lf * s_sg * s_sg / abs(prm.corr_time_s[2])) * k;
    q.sa = (2.0lf * s_sa * s_sa / abs(prm.corr_time_s[3])) * k;
    return q;
}

// The covariance of the kernel's layout and precision: propagate_cov (P ← Φ(P + ½dtQ)Φᵀ +
// ½dtQ, symmetrised), load_cov / store_cov, and what they need.
#ifdef WG
#import filter_cov_wg
#else
#import filter_cov
#endif

// 0 if every variance is finite and ≥ 0, else the divergence reason (first offending state).
// (WG: reads only; every thread gets the same answer, callers take thread 0's with uniform_u32.)
fn check_variances() -> u32 {
    for (var b = 0u; b < N_BLK; b = b + 1u) {
        let m = cov[BLK_DIAG * b];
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
// H (m ≤ 3 rows) has non-zeros in at most three state blocks: h0 in block b0, h1 in block
// b1, h2 in block b2 (b1, b2 = NO_BLOCK if none; b2 is the fixes' Gauss-Markov error MP of a
// GNSS fix where that model is on); h·[r] is row r (a measurement), rows ≥ m are zero.
struct Meas {
    m: u32,
    b0: u32,
    h0: mat3x3<real>,
    b1: u32,
    h1: mat3x3<real>,
    b2: u32,
    h2: mat3x3<real>,
    z: vec3<real>,
    r: vec3<real>,
}

struct Outcome {
    ok: bool,
    accepted: bool,
    nis: real,
    nll: real,
    // the factor on R the update was applied with (ekf::UpdateOutcome::r_scale)
    r_scale: real,
}

// ekf::Gate: how an update's NIS is judged. OPEN; CHI2 (a = the gate, flag = inflate); IGG3
// (a = k0², b = k1², flag = on the way back, bounded = the way back's pull bounded).
const GATE_OPEN: u32 = 0u;
const GATE_CHI2: u32 = 1u;
const GATE_IGG3: u32 = 2u;
// ekf::Gate::Closed: never applied (a fix on the judgment's fault track)
const GATE_CLOSED: u32 = 3u;
struct Gate {
    mode: u32,
    a: real,
    b: real,
    flag: bool,
    bounded: bool,
}

fn gate_open() -> Gate {
    var g: Gate;
    g.mode = GATE_OPEN;
    return g;
}

// ekf::Gate::r_scale: the factor on R for an update of this NIS, −1 when it is not applied;
// `hph_over_r` = tr(H P Hᵀ) / tr(R) (R before any scaling) bounds the IGG-III way back where
// the gate's `bounded` says so.
fn gate_r_scale(g: Gate, nis: real, hph_over_r: real) -> real {
    if (g.mode == GATE_CLOSED) {
        return -1.0lf;
    }
    if (g.mode == GATE_CHI2) {
        if (g.a <= 0.0lf || nis <= g.a) {
            return 1.0lf;
        }
        if (g.flag) {
            return nis / g.a;
        }
        return -1.0lf;
    }
    if (g.mode == GATE_IGG3) {
        if (nis <= g.a) {
            return 1.0lf;
        }
        if (g.flag) {
            // the way back: with R scaled by s the NIS is ≈ NIS·(1 + a)/(s + a), so s =
            // NIS·(1 + a)/k0² − a brings it to k0² (bounded); unbounded a = 0, R × NIS/k0²
            var a = 0.0lf;
            if (g.bounded) {
                a = hph_over_r;
            }
            return max(1.0lf, nis * (1.0lf + a) / g.a - a);
        }
        if (nis <= g.b) {
            let d = sqrt(nis);
            let k0 = sqrt(g.a);
            let k1 = sqrt(g.b);
            let t = (k1 - d) / (k1 - k0);
            let w = (k0 / d) * t * t;
            if (w >= IGG3_MIN_WEIGHT) {
                return 1.0lf / w;
            }
        }
        return -1.0lf;
    }
    return 1.0lf;
}

struct Chol {
    ok: bool,
    l: mat3x3<real>,
}

// Lower Cholesky factor of a symmetric 3×3 matrix (fails unless positive definite).
fn chol3(s: mat3x3<real>) -> Chol {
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
fn inv_lower3(l: mat3x3<real>) -> mat3x3<real> {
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

fn blk(i: u32, j: u32) -> mat3x3<real> {
    if (j == NO_BLOCK) {
        return mat3x3<real>();
    }
    return cov[N_BLK * i + j];
}

// Joseph-form update (ekf::joseph_update) with dx = 0 before it; feeds dx back when accepted.
// WG: called in uniform control flow by every thread; the scalar part (S, its Cholesky factor,
// NIS, the gate and inflation) runs in every thread on the same workgroup data, and thread 0's
// verdict is the group's; the block-row work is one row per thread (t < N_BLK), P' by block pairs.
fn joseph(ms: Meas, g: Gate) -> Outcome {
    var o: Outcome;
    o.ok = false;
    o.accepted = false;
    o.r_scale = 0.0lf;
    // padding: unused rows get R = 1 and zero H, ν = 0 (no effect on NIS, det, K)
    var r = ms.r;
    var used = vec3<real>(1.0lf, 1.0lf, 1.0lf);
    if (ms.m < 3u) { r.z = 1.0lf; used.z = 0.0lf; }
    if (ms.m < 2u) { r.y = 1.0lf; used.y = 0.0lf; }
    let nu = ms.z * used;
    let t_h0 = transpose(ms.h0);
    let t_h1 = transpose(ms.h1);
    let t_h2 = transpose(ms.h2);
    let has_b2 = ms.b2 != NO_BLOCK;
    // U = P Hᵀ by block rows (scratch[i], 3 × m)
#ifdef WG
    workgroupBarrier(); // earlier readers of scratch are done
    if (lid < N_BLK) {
        var u = blk(lid, ms.b0) * t_h0 + blk(lid, ms.b1) * t_h1;
        if (has_b2) {
            u = u + blk(lid, ms.b2) * t_h2;
        }
        scratch[lid] = u;
    }
    workgroupBarrier();
#else
    for (var i = 0u; i < N_BLK; i = i + 1u) {
        var u = blk(i, ms.b0) * t_h0 + blk(i, ms.b1) * t_h1;
        if (has_b2) {
            u = u + blk(i, ms.b2) * t_h2;
        }
        scratch[i] = u;
    }
#endif
    var u0 = scratch[ms.b0];
    var u1 = mat3x3<real>();
    if (ms.b1 != NO_BLOCK) {
        u1 = scratch[ms.b1];
    }
    var u2 = mat3x3<real>();
    var hph = ms.h0 * u0 + ms.h1 * u1;
    if (has_b2) {
        u2 = scratch[ms.b2];
        hph = hph + ms.h2 * u2;
    }
    // tr(H P Hᵀ) / tr(R) over the used rows (R before scaling): the way back's bound
    let a_ratio = dot(vec3<real>(hph[0][0], hph[1][1], hph[2][2]), used) / dot(ms.r, used);
    var s = hph + diag3(r);
    var ch = chol3(s);
#ifdef WG
    var verdict = JOSEPH_FAIL;
    var linv = mat3x3<f64>();
    if (ch.ok) {
        linv = inv_lower3(ch.l);
        let y = linv * nu;
        o.nis = dot(y, y);
        let ln_det = 2.0lf * (ln_d(ch.l[0][0]) + ln_d(ch.l[1][1]) + ln_d(ch.l[2][2]));
        o.nll = 0.5lf * (ln_det + f64(ms.m) * MATH_LN_2PI + o.nis);
        verdict = JOSEPH_ACCEPT;
        let rs = gate_r_scale(g, o.nis, a_ratio);
        if (rs < 0.0lf) {
            verdict = JOSEPH_REJECT;
        } else {
            o.r_scale = rs;
            if (rs != 1.0lf) {
                r = ms.r * rs;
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
#else
    if (!ch.ok) {
        return o;
    }
    var linv = inv_lower3(ch.l);
    let y = linv * nu;
    o.nis = dot(y, y);
    let ln_det = 2.0lf * (ln_d(ch.l[0][0]) + ln_d(ch.l[1][1]) + ln_d(ch.l[2][2]));
    o.nll = 0.5lf * (ln_det + real(ms.m) * MATH_LN_2PI + o.nis);
    o.ok = true;
    let rs = gate_r_scale(g, o.nis, a_ratio);
    if (rs < 0.0lf) {
        return o;
    }
    o.r_scale = rs;
    if (rs != 1.0lf) {
        r = ms.r * rs;
        if (ms.m < 3u) { r.z = 1.0lf; }
        if (ms.m < 2u) { r.y = 1.0lf; }
        s = hph + diag3(r);
        ch = chol3(s);
        if (!ch.ok) {
            o.ok = false;
            return o;
        }
        linv = inv_lower3(ch.l);
    }
#endif
    o.accepted = true;
    let s_inv = transpose(linv) * linv;
    // K = U S⁻¹ (block rows, into scratch[N_BLK + i]); dx = K ν
    var dx: array<vec3<real>, N_BLK>;
#ifdef WG
    // (dx in every thread, for the feedback)
    for (var i = 0u; i < N_BLK; i = i + 1u) {
        dx[i] = (scratch[i] * s_inv) * nu;
    }
    if (lid < N_BLK) {
        scratch[N_BLK + lid] = scratch[lid] * s_inv;
    }
    workgroupBarrier();
#else
    for (var i = 0u; i < N_BLK; i = i + 1u) {
        let k_i = scratch[i] * s_inv;
        scratch[N_BLK + i] = k_i;
        dx[i] = k_i * nu;
    }
#endif
    // W = A Hᵀ with A = (I − KH)P = P − K Uᵀ, by block rows (scratch[2·N_BLK + i])
    let t_u0 = transpose(u0);
    let t_u1 = transpose(u1);
    let t_u2 = transpose(u2);
#ifdef WG
    if (lid < N_BLK) {
        let k_i = scratch[N_BLK + lid];
        let a0 = blk(lid, ms.b0) - k_i * t_u0;
        var w = a0 * t_h0;
        if (ms.b1 != NO_BLOCK) {
            let a1 = blk(lid, ms.b1) - k_i * t_u1;
            w = w + a1 * t_h1;
        }
        if (has_b2) {
            let a2 = blk(lid, ms.b2) - k_i * t_u2;
            w = w + a2 * t_h2;
        }
        scratch[2u * N_BLK + lid] = w;
    }
    workgroupBarrier();
#else
    for (var i = 0u; i < N_BLK; i = i + 1u) {
        let k_i = scratch[N_BLK + i];
        let a0 = blk(i, ms.b0) - k_i * t_u0;
        var w = a0 * t_h0;
        if (ms.b1 != NO_BLOCK) {
            let a1 = blk(i, ms.b1) - k_i * t_u1;
            w = w + a1 * t_h1;
        }
        if (has_b2) {
            let a2 = blk(i, ms.b2) - k_i * t_u2;
            w = w + a2 * t_h2;
        }
        scratch[2u * N_BLK + i] = w;
    }
#endif
    // P' = A − W Kᵀ + K R Kᵀ, symmetrised
    let rm = diag3(r * used);
#ifdef WG
    // by block pairs: the pair's thread computes both halves (each block only needs its own
    // cov block and U, K, W, so it is in place without races)
    if (pi < N_BLK) {
        let p_ij = joseph_block(pi, pj, rm);
        if (pi == pj) {
            cov[BLK_DIAG * pi] = 0.5lf * (p_ij + transpose(p_ij));
        } else {
            let p_ji = joseph_block(pj, pi, rm);
            let sym = 0.5lf * (p_ij + transpose(p_ji));
            cov[N_BLK * pi + pj] = sym;
            cov[N_BLK * pj + pi] = transpose(sym);
        }
    }
    workgroupBarrier();
    let bad = uniform_u32(check_variances());
#else
#ifdef F32
    // with A = P − K Uᵀ: f32 computes only the change Δ = K R Kᵀ − K Uᵀ − W Kᵀ (from U, K, W;
    // no P needed) and adds it to P's (hi, lo) pair, upper blocks (the diagonal ones
    // symmetrised), mirrored into the lower ones
    for (var i = 0u; i < N_BLK; i = i + 1u) {
        let k_i = scratch[N_BLK + i];
        let w_i = scratch[2u * N_BLK + i];
        let kr = k_i * rm;
        for (var j = i; j < N_BLK; j = j + 1u) {
            let t_kj = transpose(scratch[N_BLK + j]);
            var d_ij = kr * t_kj - k_i * transpose(scratch[j]) - w_i * t_kj;
            if (j == i) {
                d_ij = 0.5f * (d_ij + transpose(d_ij));
            }
            cov_acc(N_BLK * i + j, d_ij);
            if (j != i) {
                cov[N_BLK * j + i] = transpose(cov[N_BLK * i + j]);
                cov_lo[N_BLK * j + i] = transpose(cov_lo[N_BLK * i + j]);
            }
        }
    }
#else
    // block by block (in place row by row, A[I][J] needs only cov[I][J] and U[J]), then
    // symmetrised
    for (var i = 0u; i < N_BLK; i = i + 1u) {
        let k_i = scratch[N_BLK + i];
        let w_i = scratch[2u * N_BLK + i];
        let kr = k_i * rm;
        for (var j = 0u; j < N_BLK; j = j + 1u) {
            let t_kj = transpose(scratch[N_BLK + j]);
            let a_ij = cov[N_BLK * i + j] - k_i * transpose(scratch[j]);
            cov[N_BLK * i + j] = a_ij - w_i * t_kj + kr * t_kj;
        }
    }
    symmetrize_cov();
#endif
    let bad = check_variances();
#endif
    if (bad != 0u) {
        o.ok = false;
        flag(bad);
        return o;
    }
    feedback(dx);
    return o;
}

// apply + record of kernels/src/filter_core.rs: run the update, flag on failure, accumulate
// the statistics (stats slot k: count, Σ NIS, Σ NLL, rejected).
fn apply_and_record(ms: Meas, g: Gate, k: u32) -> Outcome {
    let o = joseph(ms, g);
    if (!o.ok) {
        // a failed Cholesky is reported as non-finite (as the CPU does); a failed variance
        // check has flagged its own reason already
        flag(DIV_NON_FINITE);
        return o;
    }
    if (o.accepted) {
#ifdef F32
        acc_stat(4u * k, 1.0f);
        acc_stat(4u * k + 1u, o.nis);
        acc_stat(4u * k + 2u, o.nll);
        if (o.r_scale != 1.0f) {
            acc_stat(STATS_GNSS_DOWNWEIGHTED, 1.0f);
        }
    } else {
        acc_stat(4u * k + 3u, 1.0f);
#else
        st.stats[4u * k] = st.stats[4u * k] + 1.0lf;
        st.stats[4u * k + 1u] = st.stats[4u * k + 1u] + o.nis;
        st.stats[4u * k + 2u] = st.stats[4u * k + 2u] + o.nll;
        if (o.r_scale != 1.0lf) {
            st.stats[STATS_GNSS_DOWNWEIGHTED] = st.stats[STATS_GNSS_DOWNWEIGHTED] + 1.0lf;
        }
    } else {
        st.stats[4u * k + 3u] = st.stats[4u * k + 3u] + 1.0lf;
#endif
    }
    return o;
}

const UPD_GNSS: u32 = 0u;
const UPD_ZUPT: u32 = 1u;
const UPD_NHC: u32 = 2u;
const UPD_ZIHR: u32 = 3u;
const UPD_NONE: u32 = 99u;

fn identity3() -> mat3x3<real> {
    return mat3x3<real>(vec3<real>(1.0lf, 0.0lf, 0.0lf), vec3<real>(0.0lf, 1.0lf, 0.0lf), vec3<real>(0.0lf, 0.0lf, 1.0lf));
}

// The measurement of update `kind` (its `stats` slot is `kind`) at the current state.
// CUPT, paper eq. 9-11 (updates::cupt_eq9_11 with the σ of filter_core.rs's gnss_update):
// fix `fi`. ZUPT, eq. 5-6; NHC, eq. 12; ZIHR, eq. 13-14 over `since_s`.
fn build_meas(kind: u32, fi: u32, since_s: real) -> Meas {
    var ms: Meas;
    ms.b1 = NO_BLOCK;
    ms.b2 = NO_BLOCK;
    let c = NAV_DCM;
    if (kind == UPD_GNSS) {
        let fix = f_gnss[fi];
        let l_n = c * v3a(prm.lever_arm_body_m);
#ifdef F32
        let ant = geodetic_plus_ned(nav.lat, nav.lon, nav.h, l_n);
        ms.m = 3u;
        ms.z = ned_offset_m(d2(fix.lat_rad), d2(fix.lon_rad), d2(fix.h_m), ant.lat, ant.lon, ant.h);
#else
        let ant = geodetic_plus_ned(nav.lat_rad, nav.lon_rad, nav.h_m, l_n);
        ms.m = 3u;
        ms.z = ned_offset_m(fix.lat_rad, fix.lon_rad, fix.h_m, ant.x, ant.y, ant.z);
#endif
        ms.b0 = B_POS;
        ms.h0 = identity3();
        ms.b1 = B_ATT;
        ms.h1 = skew_d(l_n);
        ms.r = gnss_r_level(fi) * learned_inflation(fix.solution);
        if (mp_on()) {
            // the fix measures position + the fixes' Gauss-Markov error: z' = z + m̂ (m̂_d = 0),
            // H = diag(1, 1, 0) on MP
            ms.z = ms.z + vec3<real>(st.mp_m[0], st.mp_m[1], st.mp_m[2]);
            ms.b2 = B_MP;
            ms.h2 = diag3(vec3<real>(1.0lf, 1.0lf, 0.0lf));
        }
    } else if (kind == UPD_ZUPT) {
        ms.m = 3u;
        ms.b0 = B_VEL;
        ms.h0 = identity3();
        ms.z = NAV_VEL;
        let s = prm.zupt_std_m_s;
        ms.r = vec3<real>(s * s);
    } else if (kind == UPD_NHC) {
        let p = prm.vehicle_from_body;
        let vfb = m3(p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8]);
        let vfn = vfb * transpose(c);
        let v = NAV_VEL;
        let v_v = vfn * v;
        let h_phi = vfn * skew_d(-v);
        ms.m = 2u;
        // rows y, z (row r of a WGSL matrix is (m[0][r], m[1][r], m[2][r]))
        ms.b0 = B_VEL;
        ms.h0 = m3(vfn[0][1], vfn[1][1], vfn[2][1], vfn[0][2], vfn[1][2], vfn[2][2], 0.0lf, 0.0lf, 0.0lf);
        ms.b1 = B_ATT;
        ms.h1 = m3(h_phi[0][1], h_phi[1][1], h_phi[2][1], h_phi[0][2], h_phi[1][2], h_phi[2][2], 0.0lf, 0.0lf, 0.0lf);
        ms.z = vec3<real>(v_v.y, v_v.z, 0.0lf);
        let s = prm.nhc_std_m_s;
        ms.r = vec3<real>(s * s, s * s, 0.0lf);
    } else {
        let rpy = euler_from_dcm(c);
        let sr = sincos_d(rpy.x);
        let cp = cos_d(rpy.y);
        ms.m = 1u;
        ms.b0 = B_BG;
        // row 0 = (0, −sin φ / cos θ · Δt, −cos φ / cos θ · Δt)
#ifdef F32
        // times the BG scale
        let k = since_s * F32_SCALE_BG;
        ms.h0 = m3(0.0f, -sr.x / cp * k, -sr.y / cp * k, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f);
        // wrap(ψ − ψ_ref) from the df64 heading directions
        let hr = st.zihr_heading;
        let h_ref = HeadingDf(vec2<f32>(hr[0], hr[1]), vec2<f32>(hr[2], hr[3]));
        ms.z = vec3<f32>(heading_diff_df(h_ref, heading_df(nav.q)), 0.0f, 0.0f);
#else
        ms.h0 = m3(0.0lf, -sr.x / cp * since_s, -sr.y / cp * since_s, 0.0lf, 0.0lf, 0.0lf, 0.0lf, 0.0lf, 0.0lf);
        ms.z = vec3<f64>(wrap_pi_d(rpy.z - st.zihr_heading_rad), 0.0lf, 0.0lf);
#endif
        let s = prm.zihr_std_rad;
        ms.r = vec3<real>(s * s, 0.0lf, 0.0lf);
    }
    return ms;
}

// exp(x) for |x| ≤ 5 (the learned variance scale, whose log is clamped to [ln 0.1, ln 100]):
// the Taylor series of exp(x/32) to x¹⁰, squared five times (FilterCore takes f64::exp;
// ~1e-14 apart).
fn exp_small(x: real) -> real {
    let y = x / 32.0lf;
    var t = 1.0lf;
    var e = 1.0lf;
    for (var k = 1u; k <= 10u; k = k + 1u) {
        t = t * y / real(k);
        e = e + t;
    }
    for (var k = 0u; k < 5u; k = k + 1u) {
        e = e * e;
    }
    return e;
}

// The R of a fix at its learned level (FilterCore::gnss_update's r_level): the reported σ
// floored, times the solution type's scale, times the learned variance scale.
fn gnss_r_level(fi: u32) -> vec3<real> {
    let fix = f_gnss[fi];
    let scale = prm.gnss_std_scale[fix.solution];
    let fl = prm.gnss_std_floor_m;
    let sd = vec3<real>(max(fix.std_ned_m[0], fl), max(fix.std_ned_m[1], fl), max(fix.std_ned_m[2], fl)) * scale;
    return sd * sd * exp_small(st.learn_ln_var_scale[fix.solution]);
}

// GnssNoiseLearned::inflation: (1 + ρ)/(1 − ρ) of the solution type's learned lag-1 correlation.
fn learned_inflation(i: u32) -> real {
    var rho = 0.0lf;
    if (st.learn_c0[i] > 0.0lf) {
        rho = clamp(st.learn_c1[i] / st.learn_c0[i], 0.0lf, LEARN_RHO_MAX);
    }
    return (1.0lf + rho) / (1.0lf - rho);
}

// GnssNoiseLearned::learn: a fix of solution type i with innovation z and level R r_level.
fn learn_noise(i: u32, z: vec3<real>, r_level: vec3<real>) {
    let n = prm.gnss_std_learn_fixes;
    let nis = z.x * z.x / r_level.x + z.y * z.y / r_level.y + z.z * z.z / r_level.z;
    let x = ln_d(clamp(nis, LEARN_NIS_MIN, LEARN_NIS_CAP) / 3.0lf) - E_LN_CHI2_3_OVER_3;
    st.learn_ln_var_scale[i] = clamp(st.learn_ln_var_scale[i] + x / n, LEARN_LN_MIN, LEARN_LN_MAX);
    let u = vec2<real>(z.x / sqrt(r_level.x), z.y / sqrt(r_level.y));
    st.learn_c0[i] = st.learn_c0[i] + (0.5lf * (u.x * u.x + u.y * u.y) - st.learn_c0[i]) / n;
    if (st.learn_prev_valid != 0.0lf && u32(st.learn_prev_sol) == i && elapsed_s(st.learn_prev_t_s) <= FIX_PAIR_MAX_GAP_S) {
        let up = vec2<real>(st.learn_prev_u[0], st.learn_prev_u[1]);
        st.learn_c1[i] = st.learn_c1[i] + (0.5lf * (u.x * up.x + u.y * up.y) - st.learn_c1[i]) / n;
    }
    st.learn_prev_valid = 1.0lf;
    st.learn_prev_sol = real(i);
    st.learn_prev_t_s = st.t_s;
    st.learn_prev_u[0] = u.x;
    st.learn_prev_u[1] = u.y;
}

// FilterCore::on_fault_track (kernels/src/filter_core.rs): the fault track's part of the
// judgment of a fix with horizontal innovation z_h and R r_h, p_h the filter's horizontal
// variance before its update. True: the fix is on the track (excluded).
fn on_fault_track(p_h: vec2<real>, z_h: vec2<real>, r_h: vec2<real>) -> bool {
    if (st.fault_active != 0.0lf) {
        let d = z_h - vec2<real>(st.fault_innov_m[0], st.fault_innov_m[1]);
        let to_track = sqrt(d.x * d.x + d.y * d.y);
        let to_filter = sqrt(z_h.x * z_h.x + z_h.y * z_h.y);
        if (elapsed_s(st.fault_since_s) > prm.gnss_fault_max_s || to_track > prm.gnss_fault_drift_m) {
            st.fault_active = 0.0lf;
            return false;
        }
        if (to_filter < to_track) {
            st.fault_active = 0.0lf;
            st.rejected_run = 0u;
            return false;
        }
        return true;
    }
    if (st.pf_valid == 0.0lf || st.pf_agreed == 0.0lf || elapsed_s(st.pf_t_s) > FIX_PAIR_MAX_GAP_S) {
        return false;
    }
    // across a recording gap the INS coasts on the vehicle's unknown motion: no step told
    if (st.coasted != 0.0lf && elapsed_s(st.coast_end_s) <= FIX_PAIR_MAX_GAP_S) {
        return false;
    }
    let d = z_h - vec2<real>(st.pf_resid_m[0], st.pf_resid_m[1]);
    var chi2 = 0.0lf;
    for (var i = 0u; i < 2u; i = i + 1u) {
        chi2 = chi2 + d[i] * d[i] / (r_h[i] + st.pf_r_m2[i] + max(p_h[i] - st.pf_p_post_m2[i], 0.0lf));
    }
    // a step smaller than the drift that ends a track is no track
    if (chi2 > prm.gnss_fault_step_chi2 && sqrt(d.x * d.x + d.y * d.y) > prm.gnss_fault_drift_m) {
        st.fault_active = 1.0lf;
        st.fault_innov_m[0] = z_h.x;
        st.fault_innov_m[1] = z_h.y;
        st.fault_since_s = st.t_s;
        return true;
    }
    return false;
}

// filter_core.rs's gnss_gate: the judgment of the next GNSS fix, the χ² gate where one is
// set, else the IGG-III judgment (on its way back, with `way_back`, after
// gnss_robust_way_back_n consecutive exclusions).
fn gnss_gate(way_back: bool) -> Gate {
    var g: Gate;
    if (prm.gnss_gate_chi2 <= 0.0lf && prm.gnss_robust_k0_chi2 > 0.0lf) {
        g.mode = GATE_IGG3;
        g.a = prm.gnss_robust_k0_chi2;
        g.b = prm.gnss_robust_k1_chi2;
        let n = prm.gnss_robust_way_back_n;
        g.flag = way_back && n > 0u && st.rejected_run >= n;
        g.bounded = (prm.flags & PF_WAY_BACK_BOUNDED) != 0u;
    } else {
        g.mode = GATE_CHI2;
        g.a = prm.gnss_gate_chi2;
        g.flag = (prm.flags & PF_GATE_INFLATE) != 0u;
    }
    return g;
}

// The fixes' Gauss-Markov error (state MP, UpdateParams::gnss_multipath_*) is modelled.
fn mp_on() -> bool {
    return prm.gnss_multipath_std_scale > 0.0lf && prm.gnss_multipath_tau_s > 0.0lf;
}

// e^(−x) for x ≥ 0 (the fixes' Gauss-Markov φ; FilterCore takes f64::exp): x = k·ln 2 + r,
// r ∈ [0, ln 2), e^(−r) by its Taylor series (Horner, to r¹⁸/18!), times 2^(−k) by exact
// halvings; 0 below the smallest normal value.
fn exp_neg(x: real) -> real {
    if (!(x < 700.0lf)) {
        return 0.0lf;
    }
    let k = floor(x / (MATH_LN2_HI + MATH_LN2_LO));
    let r = (x - k * MATH_LN2_HI) - k * MATH_LN2_LO;
    var e = 1.0lf;
    for (var n = 18u; n >= 1u; n = n - 1u) {
        e = 1.0lf - r * e / real(n);
    }
    var ki = u32(max(k, 0.0lf));
    var half = 0.5lf;
    while (ki > 0u) {
        if ((ki & 1u) != 0u) {
            e = e * half;
        }
        half = half * half;
        ki = ki >> 1u;
    }
    return e;
}

// FilterCore::multipath_to: the Gauss-Markov step of the fixes' error at GNSS fix `fi`, before its measurement
// is built (after the divergence check; whatever the judgment then decides): φ = e^(−Δt/τ)
// since the last step if that was of the same solution type, else 0 (a new type starts the
// error afresh); the MP rows and columns of P times φ, the MP diagonal + σ²(1 − φ²) with σ = c
// times the fix's floored, scaled σ (north, east; down 0), m̂ ← φ·m̂.
fn mp_gm_step(fi: u32) {
    let fix = f_gnss[fi];
    let ti = fix.solution;
    let c = prm.gnss_multipath_std_scale;
    let fl = prm.gnss_std_floor_m;
    let scale = prm.gnss_std_scale[ti];
    // (FilterCore::multipath_to: (c·s)²(1 − φ²) with s the floored σ times the type's scale)
    let s_n = c * (max(fix.std_ned_m[0], fl) * scale);
    let s_e = c * (max(fix.std_ned_m[1], fl) * scale);
    var phi = 0.0lf;
    if (st.mp_prev_valid != 0.0lf && u32(st.mp_prev_sol) == ti) {
        phi = exp_neg(max(elapsed_s(st.mp_prev_t_s), 0.0lf) / prm.gnss_multipath_tau_s);
    }
    let k = 1.0lf - phi * phi;
    scale_mp_block(phi, vec3<real>(s_n * s_n * k, s_e * s_e * k, 0.0lf));
    st.mp_m[0] = phi * st.mp_m[0];
    st.mp_m[1] = phi * st.mp_m[1];
    st.mp_m[2] = 0.0lf;
    st.mp_prev_valid = 1.0lf;
    st.mp_prev_t_s = st.t_s;
    st.mp_prev_sol = real(ti);
}

// One update of any kind (the single call site of the Joseph update, so that it is inlined
// once), with the bookkeeping of filter_core.rs's gnss_update for GNSS: the fault track, the
// run of exclusions, the way back, the gate storm and the learned noise.
fn run_update(kind: u32, fi: u32, since_s: real) {
    if (kind == UPD_GNSS && diverged()) {
        return;
    }
#ifdef WG
    // (thread 0's decision: scale_mp_block has barriers)
    if (kind == UPD_GNSS && uniform_u32(select(0u, 1u, mp_on())) != 0u) {
#else
    if (kind == UPD_GNSS && mp_on()) {
#endif
        mp_gm_step(fi);
    }
    let ms = build_meas(kind, fi, since_s);
    var g = gate_open();
    var on_track = false;
    var learn = false;
    var r_level = vec3<real>(0.0lf);
    let fault_on = prm.gnss_gate_chi2 <= 0.0lf && prm.gnss_robust_k0_chi2 > 0.0lf && prm.gnss_fault_step_chi2 > 0.0lf;
    if (kind == UPD_GNSS) {
        let pb = cov[BLK_DIAG * B_POS];
        let p_h = vec2<real>(pb[0][0], pb[1][1]);
        r_level = gnss_r_level(fi);
        learn = prm.gnss_std_learn_fixes > 0.0lf && p_h.x + p_h.y < LEARN_P_OVER_R * (r_level.x + r_level.y);
        // (the fault track may end the run of exclusions, so the gate comes after it)
        if (fault_on) {
            on_track = on_fault_track(p_h, ms.z.xy, ms.r.xy);
        }
        g = gnss_gate(true);
        if (on_track) {
            g.mode = GATE_CLOSED;
        }
    }
    let o = apply_and_record(ms, g, kind);
    if (kind == UPD_GNSS && o.ok) {
        // (without the way back, whose bound `a` does not matter)
        let taken = gate_r_scale(gnss_gate(false), o.nis, 0.0lf) >= 0.0lf;
        if (on_track) {
#ifdef F32
            acc_stat(STATS_GNSS_FAULT_TRACK, 1.0f);
#else
            st.stats[STATS_GNSS_FAULT_TRACK] = st.stats[STATS_GNSS_FAULT_TRACK] + 1.0lf;
#endif
            st.rejected_run = st.rejected_run + 1u;
        } else if (taken) {
            // the run of exclusions ends with a fix the judgment itself takes
            st.rejected_run = 0u;
        } else {
            st.rejected_run = st.rejected_run + 1u;
            let has_way_back = g.mode == GATE_IGG3 && prm.gnss_robust_way_back_n > 0u;
            if (o.accepted) {
#ifdef F32
                acc_stat(STATS_GNSS_WAY_BACK, 1.0f);
#else
                st.stats[STATS_GNSS_WAY_BACK] = st.stats[STATS_GNSS_WAY_BACK] + 1.0lf;
#endif
            } else if (st.rejected_run >= GATE_STORM_LEN && !has_way_back) {
                flag(DIV_GATE_STORM);
            }
        }
        if (learn && o.accepted) {
            learn_noise(f_gnss[fi].solution, ms.z, r_level);
        } else {
            st.learn_prev_valid = 0.0lf;
        }
        if (fault_on) {
            var resid = ms.z.xy;
            if (o.accepted) {
                resid = build_meas(UPD_GNSS, fi, since_s).z.xy;
            }
            let pb = cov[BLK_DIAG * B_POS];
            st.pf_valid = 1.0lf;
            st.pf_t_s = st.t_s;
            st.pf_resid_m[0] = resid.x;
            st.pf_resid_m[1] = resid.y;
            st.pf_r_m2[0] = ms.r.x;
            st.pf_r_m2[1] = ms.r.y;
            st.pf_p_post_m2[0] = pb[0][0];
            st.pf_p_post_m2[1] = pb[1][1];
            st.pf_agreed = select(0.0lf, 1.0lf, o.accepted && !on_track && taken);
        }
    }
}

fn lever_ned() -> vec3<real> {
    return NAV_DCM * v3a(prm.lever_arm_body_m);
}

fn yaw_of_nav() -> vec3<real> {
    return euler_from_dcm(NAV_DCM);
}

// ---------------------------------------------------------------- streaming step
// push_gnss of kernels/src/filter_core.rs (the queue is the index range [pend_lo, gnss_next)
// minus withheld fixes). A late fix (at or before the filter time; the run cursor never
// produces one) is applied by the next push_imu before it propagates anything, i.e. at the
// same filter time as the CPU applies it, but only if that sample is used.
fn push_gnss(fi: u32) {
    st.last_fix = fi;
}

fn gnss_speed_ok() -> bool {
    // (a pair older than GNSS_SPEED_MAX_AGE_S vouches for nothing: an outage's stops)
    if (st.last_fix == NONE_U32 || elapsed_s(f_gnss[st.last_fix].t_s) > GNSS_SPEED_MAX_AGE_S) {
        return true;
    }
    let v = f_gnss[st.last_fix].speed_m_s;
    return v < 0.0lf || v < prm.static_gnss_speed_max_m_s;
}

// FilterCore::filter_speed_allows_static (kernels/src/filter_core.rs): the filter's own
// horizontal speed at most static_filter_speed_max_m_s beyond three times its σ.
fn filter_speed_ok() -> bool {
    let lim = prm.static_filter_speed_max_m_s;
    if (lim <= 0.0lf) {
        return true;
    }
#ifdef F32
    let v = nav_vel();
#else
    let v = nav.vel_ned_m_s;
#endif
    let m = cov[BLK_DIAG * B_VEL];
    return sqrt(v.x * v.x + v.y * v.y) <= lim + 3.0lf * sqrt(m[0][0] + m[1][1]);
}

fn win_at(k: u32) -> u32 {
    return (inst * fd.win_cap + (k % fd.win_cap)) * WIN_STRIDE;
}

// The first queued fix (withheld fixes are never queued: skipped), NONE_U32 when none is.
fn pending_front() -> u32 {
    while (st.pend_lo < st.gnss_next) {
        if ((f_gnss[st.pend_lo].flags & GNSS_WITHHELD) == 0u) {
            return st.pend_lo;
        }
        st.pend_lo = st.pend_lo + 1u;
    }
    return NONE_U32;
}

// Mechanizer::new (kernels/src/mech.rs): the two-sample memory forgotten.
fn mech_reset() {
    mem = MechMemory(vec3<real>(0.0lf), vec3<real>(0.0lf), 0.0lf, 0.0lf, vec3<real>(0.0lf));
}

// The start of a recording gap (FilterCore::begin_imu, kernels/src/filter_core.rs): the static
// detector's window, the static flag and the two-sample memory do not reach across it.
fn gap_begin() {
    st.win_len = 0u;
#ifdef F32
    st.win_sum_dt = array<f32, 2>(0.0f, 0.0f);
    st.win_sum_f = array<f32, 2>(0.0f, 0.0f);
    st.win_sum_f2 = array<f32, 2>(0.0f, 0.0f);
    st.win_sum_w = array<f32, 2>(0.0f, 0.0f);
    st.win_sum_fh = array<f32, 4>(0.0f, 0.0f, 0.0f, 0.0f);
#else
    st.win_sum_dt = 0.0lf;
    st.win_sum_f = 0.0lf;
    st.win_sum_f2 = 0.0lf;
    st.win_sum_w = 0.0lf;
    st.win_sum_fh = array<f64, 2>(0.0lf, 0.0lf);
#endif
    st.is_static = 0.0lf;
    // nor does a fault track (FilterCore::begin_imu)
    st.fault_active = 0.0lf;
    mech_reset();
}

// A raw IMU increment (F32: df64 parts).
struct HoldInc {
#ifdef F32
    dth: Df3,
    dv: Df3,
#else
    dth: vec3<f64>,
    dv: vec3<f64>,
#endif
}

// FilterCore::hold_increment (kernels/src/filter_core.rs): the raw increment over dt under
// which the mechanization keeps the nominal velocity and attitude in the navigation frame:
// f_n = (2ω_ie + ω_en) × v − g and ω_ib = ω_ie + ω_en in the body frame, with the estimated IMU
// errors put back (raw = corrected·(1 + s) + b·dt). (F32: g·dt in df64 and the velocity
// increment rotated by the df64 attitude, as mech_step rotates it back and subtracts g·dt: an
// f32 one would be ~1e-7 m/s off per step.)
#ifdef F32
fn hold_increment(dt_df: vec2<f32>) -> HoldInc {
    let dt = df_f(dt_df);
    let lat = nav.lat.x;
    let h = df_f(nav.h);
#else
fn hold_increment(dt: f64) -> HoldInc {
    let lat = nav.lat_rad;
    let h = nav.h_m;
#endif
    let v = NAV_VEL;
    let sc = sincos_d(lat);
    let w_ie = earth_rate_sc(sc);
    let w_en = transport_rate_sc(radii_sc(sc.x), sc.x / sc.y, h, v);
    let cor = cross3(2.0lf * w_ie + w_en, v);
    let w_b = transpose(NAV_DCM) * (w_ie + w_en);
    var o: HoldInc;
#ifdef F32
    let g_dt = df_mul(normal_gravity_df(sc.x, h), dt_df);
    let fn_dt = df3_add_f(Df3(vec3<f32>(0.0f, 0.0f, -g_dt.x), vec3<f32>(0.0f, 0.0f, -g_dt.y)), cor * dt);
    let conj = vec4<f32>(1.0f, -1.0f, -1.0f, -1.0f);
    let x = quat_rotate_df(Df4(nav.q.hi * conj, nav.q.lo * conj), fn_dt);
    o.dv = df3_add_f(x, df3_f(x) * ierr(3u) + ierr(1u) * dt);
    let xg = w_b * dt;
    o.dth = two_sum3(xg, xg * ierr(2u) + ierr(0u) * dt);
#else
    let g = vec3<f64>(0.0lf, 0.0lf, normal_gravity_sc(sc.x, h));
    let f_b = transpose(NAV_DCM) * (cor - g);
    let one = vec3<f64>(1.0lf);
    o.dth = (w_b * dt) * (one + ierr(2u)) + ierr(0u) * dt;
    o.dv = (f_b * dt) * (one + ierr(3u)) + ierr(1u) * dt;
#endif
    return o;
}

// push_imu with motion_constraints (kernels/src/filter_core.rs), as a loop of actions
// (optionally propagate a piece of the increment, then optionally one update) so that the
// propagation and the update each have a single call site. Returns true when the sample was used.
// (F32: times, the increment and its pieces are df64; a GNSS epoch splits the increment into
// p = r·(part/r_dt) and r − p, so the pieces add up to the increment.)
// A recording gap (FilterCore::begin_imu: a stamp interval longer than GAP_MIN_INTERVALS
// nominal intervals) makes the first actions a coast (FilterCore::next_coast): hold steps
// (hold_increment, at most GAP_COAST_STEP_S each, propagated with the coast's Q) up to
// t_end − nominal, split at the fixes inside the gap, which are applied at their times; the
// increment is then taken over one nominal interval at its end (dt_full = nominal).
fn push_imu(si: u32) -> bool {
    if (diverged()) {
        return false;
    }
    let s = f_imu[si];
#ifdef F32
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
    var dt_full = time_diff(t_end, t_begin);
    if (time_lt(time_of(st.t_s), t_begin)) {
        st.t_s = time_arr(t_begin);
    }
    // a recording gap (FilterCore::begin_imu)
    let nominal0 = st.mean_dt_s;
    let coast_until = time_add(t_end, df(-nominal0), fd.time_unit_s);
    var coasting = nominal0 > 0.0f && df_gt(dt_full, df(GAP_MIN_INTERVALS * nominal0)) && time_lt(time_of(st.t_s), coast_until);
    let hold_still = coasting && st.is_static > 0.5f;
    var t_from = time_of(st.t_s);
    if (coasting) {
        dt_full = df(nominal0);
        t_from = coast_until;
        st.coasted = 1.0f;
        st.coast_end_s = time_arr(coast_until);
        gap_begin();
    }
    var f_dth = Df3(v3a(s.dtheta_rad_hi), v3a(s.dtheta_rad_lo));
    var f_dv = Df3(v3a(s.dvel_m_s_hi), v3a(s.dvel_m_s_lo));
    // dropped samples of a source whose increments cover one sample interval
    // (FilterCore::dropped_fill): round(dt/nominal) − 1 intervals at the mean of the previous
    // sample's raw rates and this one's
    // (FilterCore::begin_imu's intervals and samples)
    var intervals = 1.0f;
    if (!coasting && nominal0 > 0.0f) {
        intervals = max(floor(df_f(dt_full) / nominal0 + 0.5f), 1.0f);
    }
    var samples = intervals;
    if (fd.imu_fill_dropped != 0u) {
        samples = 1.0f;
    }
    if (!coasting && fd.imu_fill_dropped != 0u && nominal0 > 0.0f && mem.has_prev > 0.5f && mem.prev_dt_s > 0.0f) {
        let missing = intervals - 1.0f;
        if (missing >= 1.0f) {
            let one = vec3<f32>(1.0f);
            let w_prev = (mem.prev_dtheta_rad / mem.prev_dt_s) * (one + ierr(2u)) + ierr(0u);
            let a_prev = (mem.prev_dvel_m_s / mem.prev_dt_s) * (one + ierr(3u)) + ierr(1u);
            let half_fill_s = 0.5f * missing * nominal0;
            f_dth = df3_add_f(f_dth, (w_prev + df3_f(f_dth) / nominal0) * half_fill_s);
            f_dv = df3_add_f(f_dv, (a_prev + df3_f(f_dv) / nominal0) * half_fill_s);
            samples = samples + missing;
        }
    }
    // remaining = full.scaled((t_end − t)/dt_full): the full increment unless the filter time
    // (after a coast: its end) lies inside it
    var r_dth = f_dth;
    var r_dv = f_dv;
    var r_dt = dt_full;
    let rem = time_diff(t_end, t_from);
    if (df_lt(rem, dt_full)) {
        let fr0 = df_div(rem, dt_full);
        r_dth = df3_scale(f_dth, fr0);
        r_dv = df3_scale(f_dv, fr0);
        r_dt = rem;
    }
#else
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
    var dt_full = t_end - t_begin;
    if (t_begin > st.t_s) {
        st.t_s = t_begin;
    }
    // a recording gap (FilterCore::begin_imu)
    let nominal0 = st.mean_dt_s;
    let coast_until = t_end - nominal0;
    var coasting = nominal0 > 0.0lf && dt_full > GAP_MIN_INTERVALS * nominal0 && coast_until > st.t_s;
    let hold_still = coasting && st.is_static > 0.5lf;
    var t_from = st.t_s;
    if (coasting) {
        dt_full = nominal0;
        t_from = coast_until;
        st.coasted = 1.0lf;
        st.coast_end_s = coast_until;
        gap_begin();
    }
    var f_dth = v3a(s.dtheta_rad);
    var f_dv = v3a(s.dvel_m_s);
    // dropped samples of a source whose increments cover one sample interval
    // (FilterCore::dropped_fill)
    // (FilterCore::begin_imu's intervals and samples)
    var intervals = 1.0lf;
    if (!coasting && nominal0 > 0.0lf) {
        intervals = max(floor(dt_full / nominal0 + 0.5lf), 1.0lf);
    }
    var samples = intervals;
    if (fd.imu_fill_dropped != 0u) {
        samples = 1.0lf;
    }
    if (!coasting && fd.imu_fill_dropped != 0u && nominal0 > 0.0lf && mem.has_prev > 0.5lf && mem.prev_dt_s > 0.0lf) {
        let missing = intervals - 1.0lf;
        if (missing >= 1.0lf) {
            let one = vec3<f64>(1.0lf);
            let w_prev = (mem.prev_dtheta_rad / mem.prev_dt_s) * (one + ierr(2u)) + ierr(0u);
            let a_prev = (mem.prev_dvel_m_s / mem.prev_dt_s) * (one + ierr(3u)) + ierr(1u);
            let half_fill_s = 0.5lf * missing * nominal0;
            f_dth = f_dth + (w_prev + f_dth / nominal0) * half_fill_s;
            f_dv = f_dv + (a_prev + f_dv / nominal0) * half_fill_s;
            samples = samples + missing;
        }
    }
    // remaining = full.scaled((t_end − t)/dt_full), t after the coast
    let fr0 = (t_end - t_from) / dt_full;
    var r_dth = f_dth * fr0;
    var r_dv = f_dv * fr0;
    var r_dt = dt_full * fr0;
#endif
    // (coasting: the coast across a recording gap first) stage 0: pending fixes up to t_end,
    // then the rest of the increment; 2: motion constraints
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
        var coast_step = false;
#ifdef F32
        var split_t = time_arr(t_end);
#endif
#ifdef WG
        var stop = false;
#endif
        if (coasting) {
            // FilterCore::next_coast: the fix at the filter's time, else a hold step up to the
            // next fix inside the gap or the coast's end; the coast ends there
            let front = pending_front();
#ifdef F32
            var coast_to = coast_until;
            if (front != NONE_U32 && time_le(time_of(f_gnss[front].t_s), coast_until)) {
                if (df_f(time_diff(time_of(f_gnss[front].t_s), time_of(st.t_s))) <= 1e-9f) {
#else
            var coast_to = coast_until;
            if (front != NONE_U32 && f_gnss[front].t_s <= coast_until) {
                if (f_gnss[front].t_s - st.t_s <= 1e-9lf) {
#endif
                    kind = UPD_GNSS;
                    fi = front;
                    st.pend_lo = front + 1u;
                } else {
#ifdef F32
                    coast_to = time_of(f_gnss[front].t_s);
#else
                    coast_to = f_gnss[front].t_s;
#endif
                }
            }
            if (kind == UPD_NONE) {
#ifdef F32
                var dt = time_diff(coast_to, time_of(st.t_s));
                let over = df_f(dt) <= 1e-9f;
#else
                let dt = min(coast_to - st.t_s, GAP_COAST_STEP_S);
                let over = dt <= 1e-9lf;
#endif
                if (over) {
                    coasting = false;
                    mech_reset();
                } else {
#ifdef F32
                    split_t = time_arr(coast_to);
                    if (df_gt(dt, df(GAP_COAST_STEP_S))) {
                        dt = df(GAP_COAST_STEP_S);
                        split_t = time_arr(time_add(time_of(st.t_s), dt, fd.time_unit_s));
                    }
#endif
                    if (hold_still) {
#ifdef F32
                        nav.vel = Df3(vec3<f32>(0.0f), vec3<f32>(0.0f));
#else
                        nav.vel_ned_m_s = vec3<f64>(0.0lf);
#endif
                    }
                    let hold = hold_increment(dt);
                    prop = true;
                    coast_step = true;
                    p_dth = hold.dth;
                    p_dv = hold.dv;
                    p_dt = dt;
                }
            }
        } else if (stage == 0u) {
            let front = pending_front();
#ifdef F32
            let found = front != NONE_U32 && time_le(time_of(f_gnss[front].t_s), t_end);
#else
            let found = front != NONE_U32 && f_gnss[front].t_s <= t_end;
#endif
            if (found) {
                fi = front;
                st.pend_lo = front + 1u;
                kind = UPD_GNSS;
#ifdef F32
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
#else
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
#endif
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
#ifdef WG
                stop = true;
#else
                break;
#endif
            }
        }
#ifdef WG
        // thread 0's decision for the group (every thread computed the same one)
        let dec = uniform_u32(kind * 4u + select(0u, 2u, prop) + select(0u, 1u, stop));
        kind = dec / 4u;
        prop = (dec & 2u) != 0u;
        if ((dec & 1u) != 0u) {
            break;
        }
#endif
        if (prop) {
#ifdef F32
            // the CPU's t + (part/r)·r is the GNSS epoch (to its rounding)
            propagate(p_dth, p_dv, p_dt, split_t, coast_step);
#else
            propagate(p_dth, p_dv, p_dt, coast_step);
#endif
        }
        if (finish_step) {
#ifdef F32
            st.t_s = time_arr(t_end);
#else
            st.t_s = t_end;
#endif
            st.step = st.step + 1u;
            // motion_constraints (filter_core.rs): decide the updates of this step
#ifdef F32
            let dtf = df_f(dt_full) / intervals;
            if (st.mean_dt_s > 0.0f) {
                st.mean_dt_s = st.mean_dt_s + 0.01f * (dtf - st.mean_dt_s);
            } else {
                st.mean_dt_s = dtf;
            }
            // the time the increment's data covers (more than one interval after a fill)
            let nominal = st.mean_dt_s * samples;
            let th = df3_f(f_dth);
            let dvv = df3_f(f_dv);
            // the raw specific force in NED by the filter's attitude, for the level test
            let fh = (NAV_DCM * dvv).xy / nominal;
            let det = detector_push(dt_full, sqrt(dot(dvv, dvv)) / nominal, sqrt(dot(th, th)) / nominal, fh);
#else
            // rates over the nominal interval (running mean), immune to stamp jitter
            let dt_one = dt_full / intervals;
            if (st.mean_dt_s > 0.0lf) {
                st.mean_dt_s = st.mean_dt_s + 0.01lf * (dt_one - st.mean_dt_s);
            } else {
                st.mean_dt_s = dt_one;
            }
            // the time the increment's data covers (more than one interval after a fill)
            let nominal = st.mean_dt_s * samples;
            // the raw specific force in NED by the filter's attitude, for the level test
            let fh = (NAV_DCM * f_dv).xy / nominal;
            let det = detector_push(dt_full, sqrt(dot(f_dv, f_dv)) / nominal, sqrt(dot(f_dth, f_dth)) / nominal, fh);
#endif
            if (det && gnss_speed_ok() && filter_speed_ok()) {
                if (st.is_static < 0.5lf) {
                    st.is_static = 1.0lf;
                    st.static_since_s = st.t_s;
                    st.last_static_update_s = st.t_s;
#ifdef F32
                    set_zihr_ref();
#else
                    st.zihr_heading_rad = yaw_of_nav().z;
#endif
                }
#ifdef F32
                let since_df = time_diff(time_of(st.t_s), time_of(st.last_static_update_s));
                since = df_f(since_df);
                if (df_ge(since_df, d2(prm.static_update_interval_s))) {
#else
                since = st.t_s - st.last_static_update_s;
                if (since >= prm.static_update_interval_s) {
#endif
                    do_zupt = (prm.flags & PF_ZUPT) != 0u;
                    do_zihr = (prm.flags & PF_ZIHR) != 0u;
                    st.last_static_update_s = st.t_s;
                }
            } else {
                st.is_static = 0.0lf;
#ifdef F32
                let v_n = nav_vel();
                if ((prm.flags & PF_NHC) != 0u && df_ge(time_diff(time_of(st.t_s), time_of(st.last_nhc_s)), d2(prm.nhc_interval_s))
                    && sqrt(dot(v_n, v_n)) > prm.nhc_min_speed_m_s) {
#else
                if ((prm.flags & PF_NHC) != 0u && st.t_s - st.last_nhc_s >= prm.nhc_interval_s
                    && sqrt(dot(nav.vel_ned_m_s, nav.vel_ned_m_s)) > prm.nhc_min_speed_m_s) {
#endif
                    do_nhc = true;
                    st.last_nhc_s = st.t_s;
                }
            }
        }
        if (kind != UPD_NONE) {
            run_update(kind, fi, since);
            if (kind == UPD_ZIHR) {
#ifdef F32
                set_zihr_ref();
#else
                st.zihr_heading_rad = yaw_of_nav().z;
#endif
            }
        }
    }
    return !diverged();
}

// ---------------------------------------------------------------- the batch loop
#ifdef WG
override WG_SIZE: u32 = 36u;

// One workgroup per instance (workgroup_id.x = instance − fd.first_instance); WG_SIZE ≥
// N_BLK_PAIRS (36).
@compute @workgroup_size(WG_SIZE)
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
    // block pair of this thread: the lid-th (I, J), I ≤ J, row by row; pi = N_BLK for
    // lid ≥ N_BLK_PAIRS
    var k = lid;
    var i = 0u;
    while (i < N_BLK && k >= N_BLK - i) {
        k = k - (N_BLK - i);
        i = i + 1u;
    }
    pi = i;
    pj = i + k;
    prm = f_params[inst];
    load_nav_state(f_nav[inst]);
    load_cov(); // its barrier also orders every thread's reads above before thread 0's stores below
#else
override WG_SIZE: u32 = 64u;

@compute @workgroup_size(WG_SIZE)
fn filter_run(@builtin(global_invocation_id) gid: vec3<u32>) {
    if (gid.x >= fd.n_instances) {
        return;
    }
#ifdef F32
    df_init(fd.opaque_one);
#endif
    inst = fd.first_instance + gid.x;
    st = f_state[inst];
    if (st.done != 0u) {
        return;
    }
    prm = f_params[inst];
    load_nav_state(f_nav[inst]);
    load_cov();
#endif
    for (var s = 0u; s < fd.n_samples; s = s + 1u) {
        let si = fd.first_sample + s;
#ifdef F32
        let t_end = time_sub_round(time_of(f_imu[si].t_s), time_of(prm.imu_time_offset_s), f_imu[si].t_grid_s, fd.time_unit_s);
        while (st.gnss_next < fd.n_gnss && time_le(time_of(f_gnss[st.gnss_next].t_s), t_end)) {
#else
        let t_end = f_imu[si].t_s - prm.imu_time_offset_s;
        while (st.gnss_next < fd.n_gnss && f_gnss[st.gnss_next].t_s <= t_end) {
#endif
            let fi = st.gnss_next;
            st.gnss_next = fi + 1u;
            let fl = f_gnss[fi].flags;
            if ((fl & GNSS_WITHHELD) != 0u) {
                if ((fl & GNSS_OUTAGE_TARGET) != 0u) {
                    st.outage_target = fi;
                }
                outage_open(fi);
                continue;
            }
            push_gnss(fi);
        }
#ifdef WG
        var stop = false;
        var used_step = false;
#endif
        // GNSS fixes applied (accepted or gated out) so far: the step that applies one is a
        // GNSS epoch for the error sums (F32: the hi parts of the df64 counts, integers, exact)
#ifdef F32
        let gnss_seen = vec2<f32>(st.stats[0], st.stats[6]);
#else
        let gnss_seen = st.stats[0] + st.stats[3];
#endif
#ifdef WG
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
#else
        if (!push_imu(si)) {
            if (diverged()) {
                st.done = 1u;
                break;
            }
            continue;
        }
        st.used = st.used + 1u;
#ifdef F32
        let t = time_of(st.t_s);
#else
        let t = st.t_s;
#endif
        outage_check(t);
        if (fd.eval_every_n > 0u && st.used % fd.eval_every_n == 0u) {
            if (!eval_truth(t, 0u)) {
                st.done = 1u;
                break;
            }
        }
#ifdef F32
        if (st.stats[0] != gnss_seen.x || st.stats[6] != gnss_seen.y) {
#else
        if (st.stats[0] + st.stats[3] != gnss_seen) {
#endif
            if (!eval_truth(t, ERRS_AT_GNSS)) {
                st.done = 1u;
                break;
            }
        }
        record_traj();
    }
    f_state[inst] = st;
    store_nav_state();
#endif
    store_cov();
}
