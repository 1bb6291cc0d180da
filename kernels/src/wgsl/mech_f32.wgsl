// Strapdown mechanization for the f32 kernels (mirror of mech.wgsl / mech::Mechanizer::step)
// with the whole values in df64: latitude, longitude, height, velocity, the attitude
// quaternion, and the increments themselves. Rates (earth, transport), radii, gravity and the
// second-order coning/sculling terms are f32: they enter as small increments whose f32
// rounding is far below the navigation-grade budget (see earth_f32.wgsl). The attitude update
// q ← q_n ⊗ q ⊗ q_b keeps the body increment in df64 (q ⊗ (0, v) by df64 products), so a
// 1.2e-10 rad gyro-bias part of a 1e-3 rad increment survives. Names as mech.wgsl's
// (NavNominal, MechMemory, mech_step; the fields differ: df64 values).

struct NavNominal {
    lat: vec2<f32>,
    lon: vec2<f32>,
    h: vec2<f32>,
    vel: Df3,
    // ned_from_body (w, x, y, z)
    q: Df4,
}

struct MechMemory {
    prev_dtheta_rad: vec3<f32>,
    prev_dvel_m_s: vec3<f32>,
    prev_dt_s: f32,
    has_prev: f32,
    prev_dvel_ned_m_s: vec3<f32>,
}

fn mech_step(nav: ptr<function, NavNominal>, mem: ptr<function, MechMemory>, dth: Df3, dv: Df3, dt_df: vec2<f32>) {
    let dt = df_f(dt_df);
    if (!(dt > 0.0f)) {
        return;
    }
    let th = df3_f(dth);
    let vv = df3_f(dv);
    var p_dth = th;
    var p_dv = vv;
    if ((*mem).has_prev > 0.5f && (*mem).prev_dt_s > 0.0f) {
        let k = dt / (*mem).prev_dt_s;
        p_dth = (*mem).prev_dtheta_rad * k;
        p_dv = (*mem).prev_dvel_m_s * k;
    }
    let lat0 = (*nav).lat.x;
    let h0 = df_f((*nav).h);

    // velocity, rates at the extrapolated mid-epoch
    let v0 = df3_f((*nav).vel);
    let v_ext = v0 + 0.5f * (*mem).prev_dvel_ned_m_s;
    let r0 = radii_sc(sin_d(lat0));
    let lat_ext = lat0 + 0.5f * dt * v_ext.x / (r0.x + h0);
    let h_ext = h0 - 0.5f * dt * v_ext.z;
    let sc_e = sincos_d(lat_ext);
    let w_ie = earth_rate_sc(sc_e);
    let w_en = transport_rate_sc(radii_sc(sc_e.x), sc_e.x / sc_e.y, h_ext, v_ext);
    let zeta = (w_ie + w_en) * dt;

    let corr = 0.5f * cross3(th, vv) + cross3(th, cross3(th, vv)) / 6.0f
        + (cross3(p_dth, vv) + cross3(p_dv, th)) / 12.0f;
    let dv_b = df3_add_f(dv, corr);
    // C·dv_b and g·dt in df64 (the static ZUPT innovations are velocity drifts of ~1e-4 m/s
    // per second: an f32 DCM or g would change them by ~1 %); the rest are small f32 terms
    let dv_n_body = quat_rotate_df((*nav).q, dv_b);
    let dv_f = df3_add_f(dv_n_body, -0.5f * cross3(zeta, df3_f(dv_n_body)));
    let g_dt = df_mul(normal_gravity_df(sc_e.x, h_ext), dt_df);
    let dv_cor = -cross3(2.0f * w_ie + w_en, v_ext) * dt;
    let v1 = df3_add_f(df3_add(df3_add((*nav).vel, dv_f), Df3(vec3<f32>(0.0f, 0.0f, g_dt.x), vec3<f32>(0.0f, 0.0f, g_dt.y))), dv_cor);
    let dvel = df3_f(df3_sub(v1, (*nav).vel));
    (*mem).prev_dvel_ned_m_s = dvel;

    // position: trapezoidal velocity, radii at the mid-epoch
    let v_mid = v0 + 0.5f * dvel;
    let h_mid = h0 - 0.5f * dt * v_mid.z;
    let lat_mid = lat0 + 0.5f * dt * v_mid.x / (r0.x + h_mid);
    let sc_m = sincos_d(lat_mid);
    let r_mid = radii_sc(sc_m.x);
    let lat1 = df_add_f((*nav).lat, dt * v_mid.x / (r_mid.x + h_mid));
    let lon1 = df_add_f((*nav).lon, dt * v_mid.y / ((r_mid.y + h_mid) * sc_m.y));
    let h1 = df_add_f((*nav).h, -dt * v_mid.z);

    // attitude, rates at the mid-epoch
    let w_ie_m = earth_rate_sc(sc_m);
    let w_en_m = transport_rate_sc(r_mid, sc_m.x / sc_m.y, h_mid, v_mid);
    let zeta_m = (w_ie_m + w_en_m) * dt;
    let phi_b = df3_add_f(dth, cross3(p_dth, th) / 12.0f);
    let sb = small_quat_f(dot(phi_b.hi, phi_b.hi));
    // q_b = (1 + δc, (½ + δs)·φ): ½φ is exact in df64, δs·φ is small
    let v_b = df3_add_f(Df3(0.5f * phi_b.hi, 0.5f * phi_b.lo), sb.ds * phi_b.hi);
    let q0 = (*nav).q;
    let qb = df4_add_f(df4_add(q0, quat_mul_vec_df(q0, v_b)), q0.hi * sb.dc);
    let sn = small_quat_f(dot(zeta_m, zeta_m));
    let q1 = quat_small_left_df(sn.dc, -(0.5f + sn.ds) * zeta_m, qb);

    (*nav).lat = lat1;
    (*nav).lon = lon1;
    (*nav).h = h1;
    (*nav).vel = v1;
    (*nav).q = quat_normalize(q1);
    (*mem).prev_dtheta_rad = th;
    (*mem).prev_dvel_m_s = vv;
    (*mem).prev_dt_s = dt;
    (*mem).has_prev = 1.0f;
}
