// Covariance of the f64 workgroup layout (one workgroup per instance, WG): P and the scratch
// blocks in workgroup memory (2 × N_BLK_SQ = 2 × 64 mat3x3<f64>, 12.3 KB), the work split over
// the group.
// * Thread t < N_BLK_PAIRS (36) owns the block pair (I, J), I ≤ J, of the upper block triangle and
//   computes both (I, J) and (J, I) of each product, so that the symmetrisation ½(M + Mᵀ) of
//   the product is done by the thread that computed both halves (the same expressions in the
//   same order as filter_cov.wgsl's propagate_cov + symmetrize_cov and filter.wgsl's Joseph
//   loop + symmetrize_cov); threads t < N_BLK do the block-row work of the update (U = PHᵀ,
//   K = US⁻¹, W = AHᵀ, in filter.wgsl's joseph); threads t < N_STATES load/store one packed
//   row each.
// * Every function here is called in uniform control flow by every thread of the group.

// Thread 0's value of x, for every thread of the group (barrier, load, barrier).
fn uniform_u32(x: u32) -> u32 {
    if (lid == 0u) {
        wg_word = x;
    }
    return workgroupUniformLoad(&wg_word);
}

// ½dtQ block of diagonal block b (filter_cov.wgsl's add_half_q; POS and MP have none)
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

// (Φ·A)[I][J] with A = cov (filter_cov.wgsl's first loop of propagate_cov; Φ = I on MP)
fn phi_a_block(g: GBlocks, i: u32, j: u32) -> mat3x3<f64> {
    switch (i) {
        case B_POS: {
            let a_r = cov[N_BLK * B_POS + j];
            let a_v = cov[N_BLK * B_VEL + j];
            return a_r + g.rr * a_r + a_v * g.dt;
        }
        case B_VEL: {
            let a_r = cov[N_BLK * B_POS + j];
            let a_v = cov[N_BLK * B_VEL + j];
            let a_p = cov[N_BLK * B_ATT + j];
            let a_ba = cov[N_BLK * B_BA + j];
            let a_sa = cov[N_BLK * B_SA + j];
            return a_v + g.vr * a_r + g.vv * a_v + g.vp * a_p + g.vba * a_ba + g.vsa * a_sa;
        }
        case B_ATT: {
            let a_r = cov[N_BLK * B_POS + j];
            let a_v = cov[N_BLK * B_VEL + j];
            let a_p = cov[N_BLK * B_ATT + j];
            let a_bg = cov[N_BLK * B_BG + j];
            let a_sg = cov[N_BLK * B_SG + j];
            return a_p + g.pr * a_r + g.pv * a_v + g.pp * a_p + g.pbg * a_bg + g.psg * a_sg;
        }
        case B_BG: { return cov[N_BLK * B_BG + j] * g.gm.x; }
        case B_BA: { return cov[N_BLK * B_BA + j] * g.gm.y; }
        case B_SG: { return cov[N_BLK * B_SG + j] * g.gm.z; }
        case B_SA: { return cov[N_BLK * B_SA + j] * g.gm.w; }
        default: { return cov[N_BLK * B_MP + j]; }
    }
}

// (M·Φᵀ)[I][J] with M = scratch (filter_cov.wgsl's second loop of propagate_cov; Φ = I on MP)
fn a_phit_block(g: GBlocks, i: u32, j: u32) -> mat3x3<f64> {
    switch (j) {
        case B_POS: {
            let m_r = scratch[N_BLK * i + B_POS];
            let m_v = scratch[N_BLK * i + B_VEL];
            return m_r + m_r * transpose(g.rr) + m_v * g.dt;
        }
        case B_VEL: {
            let m_r = scratch[N_BLK * i + B_POS];
            let m_v = scratch[N_BLK * i + B_VEL];
            let m_p = scratch[N_BLK * i + B_ATT];
            let m_ba = scratch[N_BLK * i + B_BA];
            let m_sa = scratch[N_BLK * i + B_SA];
            return m_v + m_r * transpose(g.vr) + m_v * transpose(g.vv) + m_p * transpose(g.vp) + m_ba * transpose(g.vba) + m_sa * transpose(g.vsa);
        }
        case B_ATT: {
            let m_r = scratch[N_BLK * i + B_POS];
            let m_v = scratch[N_BLK * i + B_VEL];
            let m_p = scratch[N_BLK * i + B_ATT];
            let m_bg = scratch[N_BLK * i + B_BG];
            let m_sg = scratch[N_BLK * i + B_SG];
            return m_p + m_r * transpose(g.pr) + m_v * transpose(g.pv) + m_p * transpose(g.pp) + m_bg * transpose(g.pbg) + m_sg * transpose(g.psg);
        }
        case B_BG: { return scratch[N_BLK * i + B_BG] * g.gm.x; }
        case B_BA: { return scratch[N_BLK * i + B_BA] * g.gm.y; }
        case B_SG: { return scratch[N_BLK * i + B_SG] * g.gm.z; }
        case B_SA: { return scratch[N_BLK * i + B_SA] * g.gm.w; }
        default: { return scratch[N_BLK * i + B_MP]; }
    }
}

// P ← Φ (P + ½dtQ) Φᵀ + ½dtQ, symmetrised (ekf::propagate_covariance), over the N_BLK_PAIRS pairs.
// Called in uniform control flow by every thread.
fn propagate_cov(g: GBlocks, q: HalfQ) {
    workgroupBarrier(); // earlier readers of cov (variance checks) are done
    if (pi < N_BLK && pi == pj) {
        cov[BLK_DIAG * pi] = add_half_q_block(pi, cov[BLK_DIAG * pi], q);
    }
    workgroupBarrier();
    if (pi < N_BLK) {
        scratch[N_BLK * pi + pj] = phi_a_block(g, pi, pj);
        if (pi != pj) {
            scratch[N_BLK * pj + pi] = phi_a_block(g, pj, pi);
        }
    }
    workgroupBarrier();
    if (pi < N_BLK) {
        let c_ij = a_phit_block(g, pi, pj);
        if (pi == pj) {
            cov[BLK_DIAG * pi] = add_half_q_block(pi, 0.5lf * (c_ij + transpose(c_ij)), q);
        } else {
            let c_ji = a_phit_block(g, pj, pi);
            let s = 0.5lf * (c_ij + transpose(c_ji));
            cov[N_BLK * pi + pj] = s;
            cov[N_BLK * pj + pi] = transpose(s);
        }
    }
    workgroupBarrier();
}

// The Gauss-Markov step of the fixes' error (filter_cov.wgsl's scale_mp_block), one block of
// the MP column and its mirror per thread t < N_BLK (t = MP: the MP block itself). Called in
// uniform control flow by every thread.
fn scale_mp_block(phi: f64, var_add: vec3<f64>) {
    workgroupBarrier(); // earlier readers of cov are done
    if (lid < B_MP) {
        cov[N_BLK * lid + B_MP] = cov[N_BLK * lid + B_MP] * phi;
        cov[N_BLK * B_MP + lid] = cov[N_BLK * B_MP + lid] * phi;
    } else if (lid == B_MP) {
        let d = BLK_DIAG * B_MP;
        cov[d] = (cov[d] * phi) * phi + diag3(var_add);
    }
    workgroupBarrier();
}

// P'[I][J] = A − W Kᵀ + K R Kᵀ with A = P − K Uᵀ (the invocation layout's in-place Joseph loop in filter.wgsl)
fn joseph_block(i: u32, j: u32, rm: mat3x3<f64>) -> mat3x3<f64> {
    let k_i = scratch[N_BLK + i];
    let w_i = scratch[2u * N_BLK + i];
    let kr = k_i * rm;
    let t_kj = transpose(scratch[N_BLK + j]);
    let a_ij = cov[N_BLK * i + j] - k_i * transpose(scratch[j]);
    return a_ij - w_i * t_kj + kr * t_kj;
}

const JOSEPH_FAIL: u32 = 0u;

const JOSEPH_REJECT: u32 = 1u;

const JOSEPH_ACCEPT: u32 = 2u;

// ---------------------------------------------------------------- load / store
// Thread t < N_STATES moves packed row t (N_STATES − t values, row start t(2·N_STATES + 1 − t)/2).
fn load_cov() {
    if (lid < N_STATES) {
        let i = lid;
        let base = inst * N_COV_UNIQUE + (i * (2u * N_STATES + 1u - i)) / 2u;
        for (var j = i; j < N_STATES; j = j + 1u) {
            let v = f_cov[base + j - i];
            cov[N_BLK * (i / 3u) + j / 3u][j % 3u][i % 3u] = v;
            cov[N_BLK * (j / 3u) + i / 3u][i % 3u][j % 3u] = v;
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
            f_cov[base + j - i] = cov[N_BLK * (i / 3u) + j / 3u][j % 3u][i % 3u];
        }
    }
}
