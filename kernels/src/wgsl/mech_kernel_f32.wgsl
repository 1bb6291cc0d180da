// Mechanization-only kernel of the f32 variant (mirror of mech_kernel.wgsl): every instance
// integrates the shared IMU increments [first_sample, first_sample + n_samples) from its own
// GpuNav state (the f32 mirror GpuNavF32) with mech_step. Used to check mech_f32.wgsl against
// mech::Mechanizer::step (and the gyro-bias test).

struct MechDispatch {
    first_sample: u32,
    n_samples: u32,
    n_instances: u32,
    // bits of 1.0f: df_one
    one_bits: u32,
}

@group(0) @binding(0) var<uniform> mech_dispatch: MechDispatch;
@group(0) @binding(1) var<storage, read> mech_imu: array<GpuImu>;
@group(0) @binding(2) var<storage, read_write> mech_nav: array<GpuNav>;

fn m_v3(a: array<f32, 3>) -> vec3<f32> {
    return vec3<f32>(a[0], a[1], a[2]);
}

fn m_v4(a: array<f32, 4>) -> vec4<f32> {
    return vec4<f32>(a[0], a[1], a[2], a[3]);
}

@compute @workgroup_size(64)
fn mech_run(@builtin(global_invocation_id) gid: vec3<u32>) {
    df_init(bitcast<f32>(mech_dispatch.one_bits));
    let k = gid.x;
    if (k >= mech_dispatch.n_instances) {
        return;
    }
    var g = mech_nav[k];
    var nav = NavNominal(
        vec2<f32>(g.lat_rad[0], g.lat_rad[1]), vec2<f32>(g.lon_rad[0], g.lon_rad[1]), vec2<f32>(g.h_m[0], g.h_m[1]),
        Df3(m_v3(g.vel_ned_m_s_hi), m_v3(g.vel_ned_m_s_lo)),
        Df4(m_v4(g.q_ned_from_body_hi), m_v4(g.q_ned_from_body_lo)),
    );
    var mem = MechMemory(m_v3(g.prev_dtheta_rad), m_v3(g.prev_dvel_m_s), g.prev_dt_s, g.has_prev, m_v3(g.prev_dvel_ned_m_s));
    for (var s = 0u; s < mech_dispatch.n_samples; s = s + 1u) {
        let i = mech_dispatch.first_sample + s;
        if (i == 0u) {
            continue;
        }
        let cur = mech_imu[i];
        let prev = mech_imu[i - 1u];
        let dt = time_diff(time_of(cur.t_s), time_of(prev.t_s));
        let dth = Df3(m_v3(cur.dtheta_rad_hi), m_v3(cur.dtheta_rad_lo));
        let dv = Df3(m_v3(cur.dvel_m_s_hi), m_v3(cur.dvel_m_s_lo));
        mech_step(&nav, &mem, dth, dv, dt);
    }
    g.lat_rad = array<f32, 2>(nav.lat.x, nav.lat.y);
    g.lon_rad = array<f32, 2>(nav.lon.x, nav.lon.y);
    g.h_m = array<f32, 2>(nav.h.x, nav.h.y);
    g.vel_ned_m_s_hi = array<f32, 3>(nav.vel.hi.x, nav.vel.hi.y, nav.vel.hi.z);
    g.vel_ned_m_s_lo = array<f32, 3>(nav.vel.lo.x, nav.vel.lo.y, nav.vel.lo.z);
    g.q_ned_from_body_hi = array<f32, 4>(nav.q.hi.x, nav.q.hi.y, nav.q.hi.z, nav.q.hi.w);
    g.q_ned_from_body_lo = array<f32, 4>(nav.q.lo.x, nav.q.lo.y, nav.q.lo.z, nav.q.lo.w);
    g.prev_dtheta_rad = array<f32, 3>(mem.prev_dtheta_rad.x, mem.prev_dtheta_rad.y, mem.prev_dtheta_rad.z);
    g.prev_dvel_m_s = array<f32, 3>(mem.prev_dvel_m_s.x, mem.prev_dvel_m_s.y, mem.prev_dvel_m_s.z);
    g.prev_dt_s = mem.prev_dt_s;
    g.has_prev = mem.has_prev;
    g.prev_dvel_ned_m_s = array<f32, 3>(mem.prev_dvel_ned_m_s.x, mem.prev_dvel_ned_m_s.y, mem.prev_dvel_ned_m_s.z);
    mech_nav[k] = g;
}
