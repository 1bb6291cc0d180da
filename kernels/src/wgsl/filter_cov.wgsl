// Covariance of the invocation layout (one invocation per instance), both precisions: P and
// the scratch blocks in private memory (filter.wgsl declares them), every loop in this
// invocation.
// F32: P is a compensated f32 pair (cov + cov_lo); propagation and the Joseph update
// (filter.wgsl's joseph under F32) compute only P's change, in f32, and add it by two_sum
// (cov_acc), so the small per-step changes are not rounded into P's ulp (docs/gpu.md,
// "Compensated covariance").

#ifdef F32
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
    cov_acc(BLK_DIAG * B_VEL, q.vel);
    cov_acc(BLK_DIAG * B_ATT, q.att);
    cov_acc(BLK_DIAG * B_BG, diag3(q.bg));
    cov_acc(BLK_DIAG * B_BA, diag3(q.ba));
    cov_acc(BLK_DIAG * B_SG, diag3(q.sg));
    cov_acc(BLK_DIAG * B_SA, diag3(q.sa));
}

// P += ½(Δ + Δᵀ) with Δ in scratch[0..N_BLK_SQ), compensated; the lower blocks are the
// mirrors of the upper ones (hi and lo), so P stays exactly symmetric.
fn cov_add_sym_scratch() {
    for (var i = 0u; i < N_BLK; i = i + 1u) {
        cov_acc(BLK_DIAG * i, 0.5f * (scratch[BLK_DIAG * i] + transpose(scratch[BLK_DIAG * i])));
        for (var j = i + 1u; j < N_BLK; j = j + 1u) {
            cov_acc(N_BLK * i + j, 0.5f * (scratch[N_BLK * i + j] + transpose(scratch[N_BLK * j + i])));
            cov[N_BLK * j + i] = transpose(cov[N_BLK * i + j]);
            cov_lo[N_BLK * j + i] = transpose(cov_lo[N_BLK * i + j]);
        }
    }
}
#else
fn add_half_q(q: HalfQ) {
    cov[BLK_DIAG * B_VEL] = cov[BLK_DIAG * B_VEL] + q.vel;
    cov[BLK_DIAG * B_ATT] = cov[BLK_DIAG * B_ATT] + q.att;
    cov[BLK_DIAG * B_BG] = cov[BLK_DIAG * B_BG] + diag3(q.bg);
    cov[BLK_DIAG * B_BA] = cov[BLK_DIAG * B_BA] + diag3(q.ba);
    cov[BLK_DIAG * B_SG] = cov[BLK_DIAG * B_SG] + diag3(q.sg);
    cov[BLK_DIAG * B_SA] = cov[BLK_DIAG * B_SA] + diag3(q.sa);
}
#endif

// P ← Φ (P + ½dtQ) Φᵀ + ½dtQ, symmetrised (ekf::propagate_covariance).
// F32: with Φ = I + G, only the change Δ = Φ A Φᵀ − A = D + (A + D) Gᵀ, D = G A, is computed
// (in f32, from A's hi part: its relative error ~1e-7 is of Δ, ~1e-5 of P per step), and added
// to P's (hi, lo) pair. Plain f32 (P ← Φ A Φᵀ rounded each step) rounds an increment of
// 1e-5…1e-7 of P to P's f32 grid (error ≤ ½ ulp = 3-6e-8 of P) every 5 ms: the bias, scale and
// attitude variances then follow their Q / Gauss-Markov balance with percent-level,
// systematic errors.
fn propagate_cov(g: GBlocks, q: HalfQ) {
    add_half_q(q);
    // scratch = Φ·A (F32: D = G·A), one block column J at a time; the fixes' Gauss-Markov
    // error block MP has F = 0 (Φ = I there, its Gauss-Markov step is FilterCore's GNSS step):
    // its rows of Φ·A are A's own (F32: of D, zero)
    for (var j = 0u; j < N_BLK; j = j + 1u) {
        let a_r = cov[N_BLK * B_POS + j];
        let a_v = cov[N_BLK * B_VEL + j];
        let a_p = cov[N_BLK * B_ATT + j];
        let a_bg = cov[N_BLK * B_BG + j];
        let a_ba = cov[N_BLK * B_BA + j];
        let a_sg = cov[N_BLK * B_SG + j];
        let a_sa = cov[N_BLK * B_SA + j];
#ifdef F32
        scratch[N_BLK * B_POS + j] = g.rr * a_r + a_v * g.dt;
        scratch[N_BLK * B_VEL + j] = g.vr * a_r + g.vv * a_v + g.vp * a_p + g.vba * a_ba + g.vsa * a_sa;
        scratch[N_BLK * B_ATT + j] = g.pr * a_r + g.pv * a_v + g.pp * a_p + g.pbg * a_bg + g.psg * a_sg;
        scratch[N_BLK * B_MP + j] = mat3x3<f32>();
#else
        scratch[N_BLK * B_POS + j] = a_r + g.rr * a_r + a_v * g.dt;
        scratch[N_BLK * B_VEL + j] = a_v + g.vr * a_r + g.vv * a_v + g.vp * a_p + g.vba * a_ba + g.vsa * a_sa;
        scratch[N_BLK * B_ATT + j] = a_p + g.pr * a_r + g.pv * a_v + g.pp * a_p + g.pbg * a_bg + g.psg * a_sg;
        scratch[N_BLK * B_MP + j] = cov[N_BLK * B_MP + j];
#endif
        scratch[N_BLK * B_BG + j] = a_bg * g.gm.x;
        scratch[N_BLK * B_BA + j] = a_ba * g.gm.y;
        scratch[N_BLK * B_SG + j] = a_sg * g.gm.z;
        scratch[N_BLK * B_SA + j] = a_sa * g.gm.w;
    }
    // cov = scratch·Φᵀ, one block row I at a time: (M Φᵀ)[I][J] = M[I][J] + Σ_K M[I][K] G[J][K]ᵀ
    // (F32: scratch = Δ = D + M Gᵀ with M = Φ A = A + D: (M Φᵀ − A)[I][J] = D[I][J] + Σ_K M[I][K] G[J][K]ᵀ)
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
    for (var i = 0u; i < N_BLK; i = i + 1u) {
#ifdef F32
        let d_r = scratch[N_BLK * i + B_POS];
        let d_v = scratch[N_BLK * i + B_VEL];
        let d_p = scratch[N_BLK * i + B_ATT];
        let d_bg = scratch[N_BLK * i + B_BG];
        let d_ba = scratch[N_BLK * i + B_BA];
        let d_sg = scratch[N_BLK * i + B_SG];
        let d_sa = scratch[N_BLK * i + B_SA];
        let m_r = cov[N_BLK * i + B_POS] + d_r;
        let m_v = cov[N_BLK * i + B_VEL] + d_v;
        let m_p = cov[N_BLK * i + B_ATT] + d_p;
        let m_bg = cov[N_BLK * i + B_BG] + d_bg;
        let m_ba = cov[N_BLK * i + B_BA] + d_ba;
        let m_sg = cov[N_BLK * i + B_SG] + d_sg;
        let m_sa = cov[N_BLK * i + B_SA] + d_sa;
        scratch[N_BLK * i + B_POS] = d_r + m_r * t_rr + m_v * g.dt;
        scratch[N_BLK * i + B_VEL] = d_v + m_r * t_vr + m_v * t_vv + m_p * t_vp + m_ba * t_vba + m_sa * t_vsa;
        scratch[N_BLK * i + B_ATT] = d_p + m_r * t_pr + m_v * t_pv + m_p * t_pp + m_bg * t_pbg + m_sg * t_psg;
        scratch[N_BLK * i + B_BG] = d_bg + m_bg * g.gm.x;
        scratch[N_BLK * i + B_BA] = d_ba + m_ba * g.gm.y;
        scratch[N_BLK * i + B_SG] = d_sg + m_sg * g.gm.z;
        scratch[N_BLK * i + B_SA] = d_sa + m_sa * g.gm.w;
        // (MP column: Δ = D there, already in scratch)
    }
    // P ← A + ½(Δ + Δᵀ) (the symmetrisation), then + ½dtQ
    cov_add_sym_scratch();
#else
        let m_r = scratch[N_BLK * i + B_POS];
        let m_v = scratch[N_BLK * i + B_VEL];
        let m_p = scratch[N_BLK * i + B_ATT];
        let m_bg = scratch[N_BLK * i + B_BG];
        let m_ba = scratch[N_BLK * i + B_BA];
        let m_sg = scratch[N_BLK * i + B_SG];
        let m_sa = scratch[N_BLK * i + B_SA];
        cov[N_BLK * i + B_POS] = m_r + m_r * t_rr + m_v * g.dt;
        cov[N_BLK * i + B_VEL] = m_v + m_r * t_vr + m_v * t_vv + m_p * t_vp + m_ba * t_vba + m_sa * t_vsa;
        cov[N_BLK * i + B_ATT] = m_p + m_r * t_pr + m_v * t_pv + m_p * t_pp + m_bg * t_pbg + m_sg * t_psg;
        cov[N_BLK * i + B_BG] = m_bg * g.gm.x;
        cov[N_BLK * i + B_BA] = m_ba * g.gm.y;
        cov[N_BLK * i + B_SG] = m_sg * g.gm.z;
        cov[N_BLK * i + B_SA] = m_sa * g.gm.w;
        cov[N_BLK * i + B_MP] = scratch[N_BLK * i + B_MP];
    }
    symmetrize_cov();
#endif
    add_half_q(q);
}

// The Gauss-Markov step of the fixes' error (filter.wgsl's mp_gm_step, FilterCore's
// scale_block(MP, φ, var_add)): every entry of the MP rows and columns times φ (the MP block's
// own entries times φ twice), then var_add on the MP diagonal. (MP is the last block: the
// blocks (I, MP), I < MP, are the upper ones.)
#ifdef F32
// (hi, lo) of block k times φ, compensated: hi·φ = p + e exactly (two_prod), lo·φ + e added
fn cov_scale(k: u32, phi: f32) {
    let f = vec3<f32>(phi);
    var h = cov[k];
    var l = cov_lo[k];
    for (var c = 0u; c < 3u; c = c + 1u) {
        let p = two_prod3(h[c], f);
        let q = two_sum3(p.hi, p.lo + l[c] * f);
        h[c] = q.hi;
        l[c] = q.lo;
    }
    cov[k] = h;
    cov_lo[k] = l;
}

fn scale_mp_block(phi: f32, var_add: vec3<f32>) {
    for (var i = 0u; i < B_MP; i = i + 1u) {
        cov_scale(N_BLK * i + B_MP, phi);
        cov[N_BLK * B_MP + i] = transpose(cov[N_BLK * i + B_MP]);
        cov_lo[N_BLK * B_MP + i] = transpose(cov_lo[N_BLK * i + B_MP]);
    }
    cov_scale(BLK_DIAG * B_MP, phi);
    cov_scale(BLK_DIAG * B_MP, phi);
    cov_acc(BLK_DIAG * B_MP, diag3(var_add));
}
#else
fn scale_mp_block(phi: f64, var_add: vec3<f64>) {
    for (var i = 0u; i < B_MP; i = i + 1u) {
        cov[N_BLK * i + B_MP] = cov[N_BLK * i + B_MP] * phi;
        cov[N_BLK * B_MP + i] = cov[N_BLK * B_MP + i] * phi;
    }
    let d = BLK_DIAG * B_MP;
    cov[d] = (cov[d] * phi) * phi + diag3(var_add);
}
#endif

#ifndef F32
// cov ← ½(cov + covᵀ)
fn symmetrize_cov() {
    for (var i = 0u; i < N_BLK; i = i + 1u) {
        cov[BLK_DIAG * i] = 0.5lf * (cov[BLK_DIAG * i] + transpose(cov[BLK_DIAG * i]));
        for (var j = i + 1u; j < N_BLK; j = j + 1u) {
            let s = 0.5lf * (cov[N_BLK * i + j] + transpose(cov[N_BLK * j + i]));
            cov[N_BLK * i + j] = s;
            cov[N_BLK * j + i] = transpose(s);
        }
    }
}
#endif

// ---------------------------------------------------------------- load / store
// f_cov per instance: the packed upper triangle (F32: the packed hi parts, then the packed lo
// parts, PackedCovF32)
fn load_cov() {
#ifdef F32
    let base = inst * 2u * N_COV_UNIQUE;
#else
    let base = inst * N_COV_UNIQUE;
#endif
    var k = 0u;
    for (var i = 0u; i < N_STATES; i = i + 1u) {
        for (var j = i; j < N_STATES; j = j + 1u) {
            let v = f_cov[base + k];
#ifdef F32
            let l = f_cov[base + N_COV_UNIQUE + k];
#endif
            k = k + 1u;
            cov[N_BLK * (i / 3u) + j / 3u][j % 3u][i % 3u] = v;
            cov[N_BLK * (j / 3u) + i / 3u][i % 3u][j % 3u] = v;
#ifdef F32
            cov_lo[N_BLK * (i / 3u) + j / 3u][j % 3u][i % 3u] = l;
            cov_lo[N_BLK * (j / 3u) + i / 3u][i % 3u][j % 3u] = l;
#endif
        }
    }
}

fn store_cov() {
#ifdef F32
    let base = inst * 2u * N_COV_UNIQUE;
#else
    let base = inst * N_COV_UNIQUE;
#endif
    var k = 0u;
    for (var i = 0u; i < N_STATES; i = i + 1u) {
        for (var j = i; j < N_STATES; j = j + 1u) {
            f_cov[base + k] = cov[N_BLK * (i / 3u) + j / 3u][j % 3u][i % 3u];
#ifdef F32
            f_cov[base + N_COV_UNIQUE + k] = cov_lo[N_BLK * (i / 3u) + j / 3u][j % 3u][i % 3u];
#endif
            k = k + 1u;
        }
    }
}
