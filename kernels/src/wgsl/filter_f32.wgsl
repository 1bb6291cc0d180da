// f32 parts of filter.wgsl (the F32 kernel, for adapters without SHADER_F64) whose arithmetic
// differs from the f64 kernels' (filter_f64.wgsl); the rest of the algorithm, statement for
// statement the f64 one, is shared in filter.wgsl. In the f32 variant
//  * times are exact on the f64 grid (Time of df64.wgsl: t − τ rounded as the CPU rounds it);
//  * whole values are df64 (vec2<f32> hi + lo, Df3, Df4 of df64.wgsl): geodetic positions,
//    velocity, the attitude quaternion (mech_f32.wgsl), IMU increments and their bias/scale
//    corrections, the static detector's window sums, the interval comparisons, the metric and
//    innovation accumulators;
//  * the ZIHR innovation and the attitude errors against truth are angles between df64
//    direction vectors (rot_f32.wgsl), not differences of f32 angles;
//  * the covariance is a compensated f32 pair (cov + cov_lo, filter_cov.wgsl under F32; docs/gpu.md,
//    "Compensated covariance");
//  * the gains, innovations and P's changes are f32, with the bias and scale-factor error
//    states in the units of gpu_layout::f32_scale (F32_SCALE_*: δx_stored = δx / s), so Φ's
//    blocks that couple them to velocity/attitude are multiplied by s, the ZIHR row by s_bg,
//    the feedback by s, and Q / P₀ are scaled on the host.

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
    return dcm_from_quat(df4_f(nav.q));
}

fn is_finite_d(x: f32) -> bool {
    // NaN fails both comparisons; ±inf fails the bound
    return abs(x) <= 3.4e38f;
}

// feedback of kernels/src/filter_core.rs
fn feedback(dx: array<vec3<f32>, N_BLK>) {
    let p = geodetic_plus_ned(nav.lat, nav.lon, nav.h, -dx[B_POS]);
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
    // the fixes' Gauss-Markov error (MP, metres in both precisions; its down component stays 0)
    st.mp_m[0] = st.mp_m[0] - dx[B_MP].x;
    st.mp_m[1] = st.mp_m[1] - dx[B_MP].y;
}

// df64 accumulators (stats / errs hold (hi, lo) pairs)
// seconds from time a to the filter's time (FIX_PAIR_MAX_GAP_S and gnss_fault_max_s are far
// above f32's resolution of a difference of exact times)
fn elapsed_s(a: array<f32, 3>) -> f32 {
    return df_f(time_diff(time_of(st.t_s), time_of(a)));
}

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

fn set_zihr_ref() {
    let h = heading_df(nav.q);
    st.zihr_heading = array<f32, 4>(h.c.x, h.c.y, h.s.x, h.s.y);
}

// ---------------------------------------------------------------- streaming step
// Filter::propagate (kernels/src/filter.rs): correct, mechanize, propagate P, check.
// The increments are df64: (raw − b·dt)/(1 + s) = x − x·s/(1 + s) with x = raw − b·dt, the
// small terms b·dt and x·s/(1 + s) in f32.
// `t_after` is the filter time at the end of the piece (the CPU's t + dt: the GNSS epoch after
// a split, else t_end; the end of a coast step), set before the checks so that a divergence
// carries it, as on the CPU. `coast`: a hold step across a recording gap (half_q_dt adds the
// vehicle's unknown motion to Q).
fn propagate(raw_dth: Df3, raw_dv: Df3, dt_df: vec2<f32>, t_after: array<f32, 3>, coast: bool) {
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
    mech_step(&n, &m, dth, dv, dt_df);
    nav = n;
    mem = m;
    st.t_s = t_after;
    let g = system_blocks(df3_f(dv) / dt, df3_f(dth) / dt, dt);
    let q = half_q_dt(dt, coast);
    propagate_cov(g, q);
    let bad = check_variances();
    if (bad != 0u) {
        flag(bad);
        return;
    }
    let v_n = nav_vel();
    let vn = sqrt(dot(v_n, v_n));
    if (!(is_finite_d(nav.lat.x) && is_finite_d(nav.h.x) && is_finite_d(vn))) {
        flag(DIV_NON_FINITE);
    }
}

// StaticDetector::push + is_static (kernels/src/filter_core.rs). Entries (dt hi, dt lo, f, w);
// the window sums are df64 (f32 running sums of 96 (m/s²)² over 10⁵ pushes and pops would
// drift by more than the variances they measure).
fn detector_push(dt: vec2<f32>, f: f32, w: f32, fh: vec2<f32>) -> bool {
    let slot = win_at(st.win_head + st.win_len);
    f_win[slot] = dt.x;
    f_win[slot + 1u] = dt.y;
    f_win[slot + 2u] = f;
    f_win[slot + 3u] = w;
    f_win[slot + 4u] = fh.x;
    f_win[slot + 5u] = fh.y;
    var sfn = df_add_f(vec2<f32>(st.win_sum_fh[0], st.win_sum_fh[1]), fh.x);
    var sfe = df_add_f(vec2<f32>(st.win_sum_fh[2], st.win_sum_fh[3]), fh.y);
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
        sfn = df_add_f(sfn, -f_win[o + 4u]);
        sfe = df_add_f(sfe, -f_win[o + 5u]);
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
    st.win_sum_fh = array<f32, 4>(sfn.x, sfn.y, sfe.x, sfe.y);
    let n = f32(st.win_len);
    if (n < 2.0f || df_lt(sdt, d2(prm.static_window_min_s))) {
        return false;
    }
    let mean_f = df_div_f(sf, n);
    let var_f = max(df_f(df_sub(df_div_f(sf2, n), df_mul(mean_f, mean_f))), 0.0f);
    let lim_h = prm.static_accel_horizontal_max_m_s2;
    let mh = vec2<f32>(df_f(sfn), df_f(sfe)) / n;
    let level = lim_h <= 0.0f || sqrt(dot(mh, mh)) < lim_h;
    return sqrt(var_f) < prm.static_accel_std_max_m_s2 && df_f(sw) / n < prm.static_gyro_mean_max_rad_s && level;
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

// metrics::TruthBlocks::index: the largest k with start + k·length ≤ t, from the block being
// accumulated on (the used steps' times only grow)
fn truth_block_of(t: Time) -> u32 {
    let start = Time(fd.truth_block_start_c, vec2<f32>(fd.truth_block_start_hi, fd.truth_block_start_lo));
    let len = vec2<f32>(fd.truth_block_length_hi, fd.truth_block_length_lo);
    var k = st.blk_k;
    loop {
        if (time_le(time_add(start, df_mul_f(len, f32(k + 1u)), fd.time_unit_s), t)) {
            k = k + 1u;
        } else {
            break;
        }
    }
    return k;
}

fn blk_get(i: u32) -> vec2<f32> {
    return vec2<f32>(st.blk_spread[2u * i], st.blk_spread[2u * i + 1u]);
}

fn blk_acc(i: u32, v: vec2<f32>) {
    let r = df_add(blk_get(i), v);
    st.blk_spread[2u * i] = r.x;
    st.blk_spread[2u * i + 1u] = r.y;
}

// metrics::BlockRun::close: the block being accumulated into its parity's BlockSpread (df64)
fn block_close() {
    let n = vec2<f32>(st.blk_n[0], st.blk_n[1]);
    if (n.x > 0.0f) {
        let o = BLOCK_SPREAD_LEN * (st.blk_k % 2u);
        blk_acc(o, vec2<f32>(1.0f, 0.0f));
        blk_acc(o + 1u, df_mul(n, n));
        for (var j = 0u; j < 7u; j = j + 1u) {
            let sj = vec2<f32>(st.blk_s[2u * j], st.blk_s[2u * j + 1u]);
            blk_acc(o + 2u + j, df_mul(sj, sj));
            blk_acc(o + 9u + j, df_mul(sj, n));
        }
    }
    st.blk_n = array<f32, 2>();
    st.blk_s = array<f32, 14>();
    st.blk_k = 0u;
}

// metrics::BlockRun::add
fn block_add(k: u32, e: array<f32, 7>) {
    if (st.blk_n[0] > 0.0f && k != st.blk_k) {
        block_close();
    }
    st.blk_k = k;
    let n = df_add_f(vec2<f32>(st.blk_n[0], st.blk_n[1]), 1.0f);
    st.blk_n = array<f32, 2>(n.x, n.y);
    for (var j = 0u; j < 7u; j = j + 1u) {
        let r = df_add(vec2<f32>(st.blk_s[2u * j], st.blk_s[2u * j + 1u]), two_prod(e[j], e[j]));
        st.blk_s[2u * j] = r.x;
        st.blk_s[2u * j + 1u] = r.y;
    }
}

// TruthCursor::at (egi-drive-io) + the error sums of egi-runner's run cursor
// (host/runner/src/cursor.rs) into ERRS_ORDER slots base..base+6 (0: the IMU decimation,
// ERRS_AT_GNSS: the GNSS epochs); returns false if the error bound is hit.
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
    let d = ned_offset_m(lat, lon, h, nav.lat, nav.lon, nav.h);
    let dv = df3_f(df3_add_f(nav.vel, -vt));
    let d3 = sqrt(dot(d, d));
    var e = array<f32, 7>(
        sqrt(d.x * d.x + d.y * d.y),
        d3,
        sqrt(dv.x * dv.x + dv.y * dv.y),
        sqrt(dot(dv, dv)),
        e_att.x,
        e_att.y,
        e_att.z,
    );
    var slot = base;
    if (base == 0u && fd.truth_block_length_hi > 0.0f) {
        // time blocks (CandidateMetrics::add_decimated): an odd block's errors are held out
        let k = truth_block_of(t);
        block_add(k, e);
        if (k % 2u == 1u) {
            slot = ERRS_HELD_OUT;
        }
    }
    for (var j = 0u; j < 7u; j = j + 1u) {
        add_err(slot + j, e[j]);
    }
    if (!(d3 <= fd.error_bound_m) && !diverged()) {
        st.div_reason = DIV_ERROR_BOUND;
        st.div_step = st.step;
        st.div_t_s = time_arr(t);
        return false;
    }
    return true;
}

// artificial outages (the run cursor): prev_ant_valid is the window's state, < 1.5 closed,
// 2 open (from its first withheld fix) with no antenna position yet, 3 open with the previous
// used step's antenna position
fn outage_open(fi: u32) {
    if (st.prev_ant_valid < 1.5f) {
        st.prev_ant_valid = 2.0f;
        // the window's first withheld fix: its maximum drift starts here
        st.outage_pend = fi;
        st.outage_max_m = 0.0f;
    }
}

// the antenna position at a fix's time `tf`, interpolated between `p0` (at `t0`) and `ant` (at
// `t`), df64: the run cursor's `drift`
fn antenna_between(p0: GeoDf, t0: Time, ant: GeoDf, t: Time, tf: Time) -> GeoDf {
    let w = clamp(df_f(df_div(time_diff(tf, t0), time_diff(t, t0))), 0.0f, 1.0f);
    return GeoDf(
        df_add(p0.lat, df_mul_f(df_sub(ant.lat, p0.lat), w)),
        df_add(p0.lon, df_mul_f(df_sub(ant.lon, p0.lon), w)),
        df_add(p0.h, df_mul_f(df_sub(ant.h, p0.h), w)),
    );
}

// the horizontal drift at withheld fix `g`, the antenna position interpolated to its time
// from the previous used step when that step is before it (the run cursor's `drift` with
// `from_before`)
fn drift_from_prev_step(g: GpuGnss, ant: GeoDf, t: Time) -> f32 {
    var p = ant;
    let tt = time_of(g.t_s);
    let tp = time_of(st.prev_step_t_s);
    if (st.prev_step_valid > 0.5f && time_lt(tp, t) && time_le(tp, tt)) {
        let p0 = GeoDf(d2(st.prev_step_lat_rad), d2(st.prev_step_lon_rad), d2(st.prev_step_h_m));
        p = antenna_between(p0, tp, ant, t, tt);
    }
    let d = ned_offset_m(d2(g.lat_rad), d2(g.lon_rad), d2(g.h_m), p.lat, p.lon, p.h);
    return sqrt(d.x * d.x + d.y * d.y);
}

fn acc_spread(i: u32, v: vec2<f32>) {
    let r = df_add(vec2<f32>(st.outage_spread[2u * i], st.outage_spread[2u * i + 1u]), v);
    st.outage_spread[2u * i] = r.x;
    st.outage_spread[2u * i + 1u] = r.y;
}

// artificial-outage drift at the last withheld fix of a window, interpolated from the step
// before it (the run cursor)
fn outage_check(t: Time) {
    let ant = geodetic_plus_ned(nav.lat, nav.lon, nav.h, lever_ned());
    if (st.prev_ant_valid > 1.5f) {
        outage_window(t, ant);
    }
    st.prev_step_valid = 1.0f;
    st.prev_step_t_s = time_arr(t);
    st.prev_step_lat_rad = a2(ant.lat);
    st.prev_step_lon_rad = a2(ant.lon);
    st.prev_step_h_m = a2(ant.h);
}

fn outage_window(t: Time, ant: GeoDf) {
    // the window's withheld fixes this step reaches, but its last: their largest drift
    while (st.outage_pend < st.gnss_next && st.outage_pend != st.outage_target && time_le(time_of(f_gnss[st.outage_pend].t_s), t)) {
        st.outage_max_m = max(st.outage_max_m, drift_from_prev_step(f_gnss[st.outage_pend], ant, t));
        st.outage_pend = st.outage_pend + 1u;
    }
    if (st.outage_target != NONE_U32) {
        let tgt = f_gnss[st.outage_target];
        let tt = time_of(tgt.t_s);
        if (time_le(tt, t)) {
            var p = ant;
            let pt = time_of(st.prev_ant_t_s);
            if (st.prev_ant_valid > 2.5f && time_lt(pt, t)) {
                let p0 = GeoDf(d2(st.prev_ant_lat_rad), d2(st.prev_ant_lon_rad), d2(st.prev_ant_h_m));
                p = antenna_between(p0, pt, ant, t, tt);
            }
            let d = ned_offset_m(d2(tgt.lat_rad), d2(tgt.lon_rad), d2(tgt.h_m), p.lat, p.lon, p.h);
            let end = sqrt(d.x * d.x + d.y * d.y);
            let mx = max(st.outage_max_m, drift_from_prev_step(tgt, ant, t));
            add_err(7u, end);
            add_err(ERRS_OUTAGE_MAX, mx);
            // OutageSpread::add (df64 sums of exact squares' squares)
            acc_spread(0u, vec2<f32>(1.0f, 0.0f));
            let m2 = two_prod(mx, mx);
            let e2 = two_prod(end, end);
            acc_spread(1u, df_mul(m2, m2));
            acc_spread(2u, df_mul(e2, e2));
            st.outage_target = NONE_U32;
            st.prev_ant_valid = 1.0f;
            return;
        }
    }
    st.prev_ant_valid = 3.0f;
    st.prev_ant_t_s = time_arr(t);
    st.prev_ant_lat_rad = a2(ant.lat);
    st.prev_ant_lon_rad = a2(ant.lon);
    st.prev_ant_h_m = a2(ant.h);
}

fn v4a(a: array<f32, 4>) -> vec4<f32> {
    return vec4<f32>(a[0], a[1], a[2], a[3]);
}

fn a4(v: vec4<f32>) -> array<f32, 4> {
    return array<f32, 4>(v.x, v.y, v.z, v.w);
}

fn load_nav_state(g: GpuNav) {
    nav = NavNominal(
        d2(g.lat_rad), d2(g.lon_rad), d2(g.h_m),
        Df3(v3a(g.vel_ned_m_s_hi), v3a(g.vel_ned_m_s_lo)),
        Df4(v4a(g.q_ned_from_body_hi), v4a(g.q_ned_from_body_lo)),
    );
    mem = MechMemory(v3a(g.prev_dtheta_rad), v3a(g.prev_dvel_m_s), g.prev_dt_s, g.has_prev, v3a(g.prev_dvel_ned_m_s));
}

fn store_nav_state() {
    var g: GpuNav;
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
// As filter_f64.wgsl's record_traj: point k after the (k+1)·traj_every_n-th used step.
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
        let d = cov[BLK_DIAG * nav_blocks[b]];
        let l = cov_lo[BLK_DIAG * nav_blocks[b]];
        p.cov_nav_hi[3u * b] = d[0][0];
        p.cov_nav_hi[3u * b + 1u] = d[1][1];
        p.cov_nav_hi[3u * b + 2u] = d[2][2];
        p.cov_nav_lo[3u * b] = l[0][0];
        p.cov_nav_lo[3u * b + 1u] = l[1][1];
        p.cov_nav_lo[3u * b + 2u] = l[2][2];
    }
    p.cov_nav_hi[9] = cov[BLK_DIAG * B_ATT][1][0];
    p.cov_nav_lo[9] = cov_lo[BLK_DIAG * B_ATT][1][0];
    for (var u = 0u; u < 4u; u = u + 1u) {
        p.stats[4u * u] = st.stats[8u * u];
        p.stats[4u * u + 1u] = st.stats[8u * u + 1u];
        p.stats[4u * u + 2u] = st.stats[8u * u + 2u];
        p.stats[4u * u + 3u] = st.stats[8u * u + 3u];
    }
    p.valid = 1.0;
    f_traj[st.traj_slot * fd.traj_cap + k] = p;
}
