// f64 parts of filter.wgsl that differ from the f32 variant's (filter_f32.wgsl) in their
// arithmetic: the whole values are plain f64 here. Shared by the invocation and the workgroup
// layout (WG: the variance check after the propagation is thread 0's).

fn is_finite_d(x: f64) -> bool {
    // NaN fails both comparisons; ±inf fails the bound
    return abs(x) <= 1.0e308lf;
}

// feedback of kernels/src/filter_core.rs
fn feedback(dx: array<vec3<f64>, N_BLK>) {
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
    // the fixes' Gauss-Markov error (MP, metres in both precisions; its down component stays 0)
    st.mp_m[0] = st.mp_m[0] - dx[B_MP].x;
    st.mp_m[1] = st.mp_m[1] - dx[B_MP].y;
}

// ---------------------------------------------------------------- streaming step
// Filter::propagate (kernels/src/filter.rs): correct, mechanize, propagate P, check; `coast`:
// a hold step across a recording gap (half_q_dt adds the vehicle's unknown motion to Q).
fn propagate(raw_dth: vec3<f64>, raw_dv: vec3<f64>, dt: f64, coast: bool) {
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
    let q = half_q_dt(dt, coast);
    propagate_cov(g, q);
#ifdef WG
    let bad = uniform_u32(check_variances());
#else
    let bad = check_variances();
#endif
    if (bad != 0u) {
        flag(bad);
        return;
    }
    let vn = sqrt(dot(nav.vel_ned_m_s, nav.vel_ned_m_s));
    if (!(is_finite_d(nav.lat_rad) && is_finite_d(nav.h_m) && is_finite_d(vn))) {
        flag(DIV_NON_FINITE);
    }
}

// seconds from time a to the filter's time
fn elapsed_s(a: f64) -> f64 {
    return st.t_s - a;
}

// StaticDetector::push + is_static (kernels/src/filter_core.rs)
fn detector_push(dt: f64, f: f64, w: f64, fh: vec2<f64>) -> bool {
    let slot = win_at(st.win_head + st.win_len);
    f_win[slot] = dt;
    f_win[slot + 1u] = f;
    f_win[slot + 2u] = w;
    f_win[slot + 3u] = fh.x;
    f_win[slot + 4u] = fh.y;
    st.win_sum_fh[0] = st.win_sum_fh[0] + fh.x;
    st.win_sum_fh[1] = st.win_sum_fh[1] + fh.y;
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
        st.win_sum_fh[0] = st.win_sum_fh[0] - f_win[o + 3u];
        st.win_sum_fh[1] = st.win_sum_fh[1] - f_win[o + 4u];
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
    let lim_h = prm.static_accel_horizontal_max_m_s2;
    let mh = vec2<f64>(st.win_sum_fh[0], st.win_sum_fh[1]) / n;
    let level = lim_h <= 0.0lf || sqrt(dot(mh, mh)) < lim_h;
    return sqrt(var_f) < prm.static_accel_std_max_m_s2 && st.win_sum_w / n < prm.static_gyro_mean_max_rad_s && level;
}

fn add_err(k: u32, e: f64) {
    st.errs[4u * k] = st.errs[4u * k] + 1.0lf;
    st.errs[4u * k + 1u] = st.errs[4u * k + 1u] + e;
    st.errs[4u * k + 2u] = st.errs[4u * k + 2u] + e * e;
    if (abs(e) > st.errs[4u * k + 3u]) {
        st.errs[4u * k + 3u] = abs(e);
    }
}

// metrics::TruthBlocks::index: the largest k with start + k·length ≤ t, from the block being
// accumulated on (the used steps' times only grow)
fn truth_block_of(t: f64) -> u32 {
    var k = st.blk_k;
    loop {
        if (fd.truth_block_start_s + f64(k + 1u) * fd.truth_block_length_s <= t) {
            k = k + 1u;
        } else {
            break;
        }
    }
    return k;
}

// metrics::BlockRun::close: the block being accumulated into its parity's BlockSpread
fn block_close() {
    if (st.blk_n > 0.0lf) {
        let o = BLOCK_SPREAD_LEN * (st.blk_k % 2u);
        st.blk_spread[o] = st.blk_spread[o] + 1.0lf;
        st.blk_spread[o + 1u] = st.blk_spread[o + 1u] + st.blk_n * st.blk_n;
        for (var j = 0u; j < 7u; j = j + 1u) {
            st.blk_spread[o + 2u + j] = st.blk_spread[o + 2u + j] + st.blk_s[j] * st.blk_s[j];
            st.blk_spread[o + 9u + j] = st.blk_spread[o + 9u + j] + st.blk_s[j] * st.blk_n;
        }
    }
    st.blk_n = 0.0lf;
    st.blk_s = array<f64, 7>();
    st.blk_k = 0u;
}

// metrics::BlockRun::add
fn block_add(k: u32, e: array<f64, 7>) {
    if (st.blk_n > 0.0lf && k != st.blk_k) {
        block_close();
    }
    st.blk_k = k;
    st.blk_n = st.blk_n + 1.0lf;
    for (var j = 0u; j < 7u; j = j + 1u) {
        st.blk_s[j] = st.blk_s[j] + e[j] * e[j];
    }
}

// TruthCursor::at (egi-drive-io) + the error sums of egi-runner's run cursor
// (host/runner/src/cursor.rs) into ERRS_ORDER slots base..base+6 (0: the IMU decimation,
// ERRS_AT_GNSS: the GNSS epochs); returns false if the error bound is hit.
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
    var e = array<f64, 7>(
        sqrt(d.x * d.x + d.y * d.y),
        d3,
        sqrt(dv.x * dv.x + dv.y * dv.y),
        sqrt(dot(dv, dv)),
        wrap_pi_d(rpy.x - rt.x),
        wrap_pi_d(rpy.y - rt.y),
        wrap_pi_d(rpy.z - rt.z),
    );
    var slot = base;
    if (base == 0u && fd.truth_block_length_s > 0.0lf) {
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
        st.div_t_s = t;
        return false;
    }
    return true;
}

// artificial outages (the run cursor): prev_ant_valid is the window's state, < 1.5 closed,
// 2 open (from its first withheld fix) with no antenna position yet, 3 open with the previous
// used step's antenna position
fn outage_open(fi: u32) {
    if (st.prev_ant_valid < 1.5lf) {
        st.prev_ant_valid = 2.0lf;
        // the window's first withheld fix: its maximum drift starts here
        st.outage_pend = fi;
        st.outage_max_m = 0.0lf;
    }
}

// the antenna position at a fix's time `tf`, interpolated between `p0` (geodetic, at `t0`) and
// `ant` (at `t`): the run cursor's `drift`
fn antenna_between(p0: vec3<f64>, t0: f64, ant: vec3<f64>, t: f64, tf: f64) -> vec3<f64> {
    let w = clamp((tf - t0) / (t - t0), 0.0lf, 1.0lf);
    return p0 + w * (ant - p0);
}

// the horizontal drift at withheld fix `g`, the antenna position interpolated to its time
// from the previous used step when that step is before it (the run cursor's `drift` with
// `from_before`)
fn drift_from_prev_step(g: GpuGnss, ant: vec3<f64>, t: f64) -> f64 {
    var p = ant;
    let tp = st.prev_step_t_s;
    if (st.prev_step_valid > 0.5lf && t > tp && g.t_s >= tp) {
        let p0 = vec3<f64>(st.prev_step_lat_rad, st.prev_step_lon_rad, st.prev_step_h_m);
        p = antenna_between(p0, tp, ant, t, g.t_s);
    }
    let d = ned_offset_m(g.lat_rad, g.lon_rad, g.h_m, p.x, p.y, p.z);
    return sqrt(d.x * d.x + d.y * d.y);
}

// artificial-outage drift at the last withheld fix of a window, interpolated from the step
// before it (the run cursor)
fn outage_check(t: f64) {
    let ant = geodetic_plus_ned(nav.lat_rad, nav.lon_rad, nav.h_m, lever_ned());
    if (st.prev_ant_valid > 1.5lf) {
        outage_window(t, ant);
    }
    st.prev_step_valid = 1.0lf;
    st.prev_step_t_s = t;
    st.prev_step_lat_rad = ant.x;
    st.prev_step_lon_rad = ant.y;
    st.prev_step_h_m = ant.z;
}

fn outage_window(t: f64, ant: vec3<f64>) {
    // the window's withheld fixes this step reaches, but its last: their largest drift
    while (st.outage_pend < st.gnss_next && st.outage_pend != st.outage_target && f_gnss[st.outage_pend].t_s <= t) {
        st.outage_max_m = max(st.outage_max_m, drift_from_prev_step(f_gnss[st.outage_pend], ant, t));
        st.outage_pend = st.outage_pend + 1u;
    }
    if (st.outage_target != NONE_U32) {
        let tgt = f_gnss[st.outage_target];
        if (t >= tgt.t_s) {
            var p = ant;
            if (st.prev_ant_valid > 2.5lf && t > st.prev_ant_t_s) {
                let p0 = vec3<f64>(st.prev_ant_lat_rad, st.prev_ant_lon_rad, st.prev_ant_h_m);
                p = antenna_between(p0, st.prev_ant_t_s, ant, t, tgt.t_s);
            }
            let d = ned_offset_m(tgt.lat_rad, tgt.lon_rad, tgt.h_m, p.x, p.y, p.z);
            let end = sqrt(d.x * d.x + d.y * d.y);
            let mx = max(st.outage_max_m, drift_from_prev_step(tgt, ant, t));
            add_err(7u, end);
            add_err(ERRS_OUTAGE_MAX, mx);
            // OutageSpread::add
            st.outage_spread[0] = st.outage_spread[0] + 1.0lf;
            st.outage_spread[1] = st.outage_spread[1] + (mx * mx) * (mx * mx);
            st.outage_spread[2] = st.outage_spread[2] + (end * end) * (end * end);
            st.outage_target = NONE_U32;
            st.prev_ant_valid = 1.0lf;
            return;
        }
    }
    st.prev_ant_valid = 3.0lf;
    st.prev_ant_t_s = t;
    st.prev_ant_lat_rad = ant.x;
    st.prev_ant_lon_rad = ant.y;
    st.prev_ant_h_m = ant.z;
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
// where the CPU replay samples (ReplayRecorder::observe, host/runner/src/replay.rs).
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
        let d = cov[BLK_DIAG * nav_blocks[b]];
        p.cov_nav[3u * b] = d[0][0];
        p.cov_nav[3u * b + 1u] = d[1][1];
        p.cov_nav[3u * b + 2u] = d[2][2];
    }
    p.cov_nav[9] = cov[BLK_DIAG * B_ATT][1][0];
    for (var u = 0u; u < 4u; u = u + 1u) {
        p.stats[2u * u] = st.stats[4u * u];
        p.stats[2u * u + 1u] = st.stats[4u * u + 1u];
    }
    p.valid = 1.0lf;
    f_traj[st.traj_slot * fd.traj_cap + k] = p;
}
