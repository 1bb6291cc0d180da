// Mechanization-only kernel: every instance integrates the shared IMU increments
// [first_sample, first_sample + n_samples) from its own GpuNav state. Used to check
// mech.wgsl against mech::Mechanizer::step.

struct MechDispatch {
    first_sample: u32,
    n_samples: u32,
    n_instances: u32,
    // (bits of 1.0f for the f32 kernel's df_one)
    one_bits: u32,
}

@group(0) @binding(0) var<uniform> mech_dispatch: MechDispatch;
@group(0) @binding(1) var<storage, read> mech_imu: array<GpuImu>;
@group(0) @binding(2) var<storage, read_write> mech_nav: array<GpuNav>;

fn load_nav(g: GpuNav) -> NavNominal {
    return NavNominal(
        g.lat_rad, g.lon_rad, g.h_m,
        vec3<f64>(g.vel_ned_m_s[0], g.vel_ned_m_s[1], g.vel_ned_m_s[2]),
        vec4<f64>(g.q_ned_from_body[0], g.q_ned_from_body[1], g.q_ned_from_body[2], g.q_ned_from_body[3]),
    );
}

fn load_mem(g: GpuNav) -> MechMemory {
    return MechMemory(
        vec3<f64>(g.prev_dtheta_rad[0], g.prev_dtheta_rad[1], g.prev_dtheta_rad[2]),
        vec3<f64>(g.prev_dvel_m_s[0], g.prev_dvel_m_s[1], g.prev_dvel_m_s[2]),
        g.prev_dt_s,
        g.has_prev,
        vec3<f64>(g.prev_dvel_ned_m_s[0], g.prev_dvel_ned_m_s[1], g.prev_dvel_ned_m_s[2]),
    );
}

fn store_nav(n: NavNominal, m: MechMemory) -> GpuNav {
    var g: GpuNav;
    g.lat_rad = n.lat_rad;
    g.lon_rad = n.lon_rad;
    g.h_m = n.h_m;
    g.vel_ned_m_s = array<f64, 3>(n.vel_ned_m_s.x, n.vel_ned_m_s.y, n.vel_ned_m_s.z);
    g.q_ned_from_body = array<f64, 4>(n.q_ned_from_body.x, n.q_ned_from_body.y, n.q_ned_from_body.z, n.q_ned_from_body.w);
    g.prev_dtheta_rad = array<f64, 3>(m.prev_dtheta_rad.x, m.prev_dtheta_rad.y, m.prev_dtheta_rad.z);
    g.prev_dvel_m_s = array<f64, 3>(m.prev_dvel_m_s.x, m.prev_dvel_m_s.y, m.prev_dvel_m_s.z);
    g.prev_dt_s = m.prev_dt_s;
    g.has_prev = m.has_prev;
    g.prev_dvel_ned_m_s = array<f64, 3>(m.prev_dvel_ned_m_s.x, m.prev_dvel_ned_m_s.y, m.prev_dvel_ned_m_s.z);
    return g;
}

@compute @workgroup_size(64)
fn mech_run(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = gid.x;
    if (k >= mech_dispatch.n_instances) {
        return;
    }
    let g = mech_nav[k];
    var nav = load_nav(g);
    var mem = load_mem(g);
    for (var s = 0u; s < mech_dispatch.n_samples; s = s + 1u) {
        let i = mech_dispatch.first_sample + s;
        if (i == 0u) {
            continue;
        }
        let cur = mech_imu[i];
        let dt = cur.t_s - mech_imu[i - 1u].t_s;
        let dth = vec3<f64>(cur.dtheta_rad[0], cur.dtheta_rad[1], cur.dtheta_rad[2]);
        let dv = vec3<f64>(cur.dvel_m_s[0], cur.dvel_m_s[1], cur.dvel_m_s[2]);
        mech_step(&nav, &mem, dth, dv, dt);
    }
    mech_nav[k] = store_nav(nav, mem);
}
