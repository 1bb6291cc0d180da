//! A small synthetic land-vehicle drive for GPU tests and benchmarks (no files needed):
//! static start, accelerations, turns and stops, with the truth produced by the reference
//! mechanization itself and a navigation-grade IMU error model on top.

use egi_kernels::earth;
use egi_kernels::mech::{Increment, Mechanizer, NavNominal};
use egi_kernels::params::DEG;
use egi_kernels::{FilterParams, GnssFix, ImuSample, InitialState, NavState, SolutionType};
use nalgebra::Vector3;

use crate::run::PreparedDrive;

/// SplitMix64 + Box-Muller: a dependency-free deterministic normal generator.
pub struct SplitMix(u64);
impl SplitMix {
    pub fn new(seed: u64) -> Self {
        SplitMix(seed ^ 0x5DEE_CE66_D1CE_4E5B)
    }
    /// The generator with its state set to `state` (no seed mixing).
    pub fn from_state(state: u64) -> Self {
        SplitMix(state)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// Body-frame forward acceleration (m/s²) and yaw rate (rad/s) of the synthetic manoeuvre at
/// time `t` since the start: 20 s static, then cycles of 130 s: accelerate for 20 s to 12 m/s,
/// cruise with S-turns for 80 s, brake to a stop and stand still for the rest.
fn manoeuvre(t: f64, speed: f64) -> (f64, f64) {
    if t < 20.0 {
        return (0.0, 0.0);
    }
    let tc = (t - 20.0) % 130.0;
    let a = if tc < 20.0 {
        0.6
    } else if tc >= 100.0 && speed > 0.0 {
        -(speed.min(1.0))
    } else {
        0.0
    };
    let w = if speed > 2.0 && (20.0..100.0).contains(&tc) {
        0.08 * (2.0 * std::f64::consts::PI * (tc - 20.0) / 40.0).sin()
    } else {
        0.0
    };
    (a, w)
}

/// A drive of `duration_s` at 200 Hz with 1 Hz RTK-grade GNSS (σ 2 cm) and a lever arm of
/// (0.5, −0.3, −1.2) m; `seed` draws the IMU and GNSS noise.
pub fn synthetic_drive(duration_s: f64, seed: u64) -> PreparedDrive {
    let dt = 0.005;
    let n = (duration_s / dt).round() as usize + 1;
    let t0 = 1000.0;
    let lever = Vector3::new(0.5, -0.3, -1.2);
    let rpy0 = [0.01, -0.02, 0.5];
    let mut nav = NavNominal {
        lat_rad: 30.5 * DEG,
        lon_rad: 114.4 * DEG,
        h_m: 20.0,
        vel_ned_m_s: Vector3::zeros(),
        ned_from_body: egi_kernels::rot::quat_from_euler(&rpy0),
    };
    let mut rng = SplitMix::new(seed);
    let bg = Vector3::new(1.0e-7, -1.5e-7, 0.8e-7);
    let ba = Vector3::new(1.0e-4, -2.0e-4, 1.5e-4);
    let arw = 0.003 * DEG / 60.0 * dt.sqrt();
    let vrw = 0.03 / 60.0 * dt.sqrt();
    let mut mech = Mechanizer::new();
    let mut imu = Vec::with_capacity(n);
    let mut truth = Vec::with_capacity(n);
    let mut gnss = vec![];
    let mut speed = 0.0f64;
    truth.push(nav.to_nav_state(t0));
    imu.push(ImuSample { t_s: t0, dtheta_rad: [0.0; 3], dvel_m_s: [0.0; 3] });
    for i in 1..n {
        let t = t0 + i as f64 * dt;
        let (a_fwd, w_z) = manoeuvre(t - t0, speed);
        let c = *nav.ned_from_body.to_rotation_matrix().matrix();
        let ct = c.transpose();
        let w_ie = earth::earth_rate_ned_rad_s(nav.lat_rad);
        let w_en = earth::transport_rate_ned_rad_s(nav.lat_rad, nav.h_m, &nav.vel_ned_m_s);
        let g = Vector3::new(0.0, 0.0, earth::normal_gravity_m_s2(nav.lat_rad, nav.h_m));
        let cor = (2.0 * w_ie + w_en).cross(&nav.vel_ned_m_s);
        let dth_true = (ct * (w_ie + w_en) + Vector3::new(0.0, 0.0, w_z)) * dt;
        let dv_true = (ct * (-g + cor) + Vector3::new(a_fwd, speed * w_z, 0.0)) * dt;
        let inc = Increment { dtheta_rad: dth_true, dvel_m_s: dv_true, dt_s: dt };
        mech.step(&mut nav, &inc);
        speed = (ct * nav.vel_ned_m_s).x.max(0.0);
        truth.push(nav.to_nav_state(t));
        let noise = |r: &mut SplitMix, s: f64| Vector3::new(r.normal() * s, r.normal() * s, r.normal() * s);
        let dth_m = dth_true + bg * dt + noise(&mut rng, arw);
        let dv_m = dv_true + ba * dt + noise(&mut rng, vrw);
        imu.push(ImuSample { t_s: t, dtheta_rad: dth_m.into(), dvel_m_s: dv_m.into() });
        if i % 200 == 0 {
            let l_n = nav.ned_from_body * lever;
            let (la, lo, h) = earth::geodetic_plus_ned(nav.lat_rad, nav.lon_rad, nav.h_m, &l_n);
            let e = noise(&mut rng, 0.02);
            let (la, lo, h) = earth::geodetic_plus_ned(la, lo, h, &e);
            gnss.push(GnssFix {
                t_s: t,
                lat_rad: la,
                lon_rad: lo,
                h_m: h,
                std_ned_m: [0.02, 0.02, 0.04],
                solution: SolutionType::RtkFixed,
            });
        }
    }
    let init_nav: NavState = truth[0];
    let init = InitialState::new(init_nav, [0.05, 0.05, 0.1], [0.05, 0.05, 0.05], [0.05 * DEG, 0.05 * DEG, 0.2 * DEG]);
    PreparedDrive {
        imu,
        gnss,
        truth,
        init,
        start_index: 0,
        t_first_s: t0,
        init_note: "synthetic drive, true initial state".into(),
        // each increment integrates its own 5 ms
        imu_increment_span: egi_kernels::ImuIncrementSpan::SampleInterval,
        realign: None,
    }
}

/// Small deterministic generator for test inputs (SplitMix64, the seed as given), for the random
/// parameter sets of the CPU and GPU agreement tests.
pub struct SweepRng(SplitMix);
impl SweepRng {
    pub fn new(seed: u64) -> Self {
        SweepRng(SplitMix::from_state(seed))
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }
    /// Uniform in [a, b).
    pub fn uniform(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.0.uniform()
    }
}

/// `drive` with recorded-data defects, as the CPU and GPU agreement tests use it: stamp
/// jitter of ±0.3 ms, a duplicated sample (after sample 4000) and a backward stamp (after
/// 7000), both skipped by the filter, so GNSS epochs split increments at every τ; three
/// dropped samples (one at 5000, two in a row at 9000), which the filter fills in; GNSS
/// outliers of 3, 6 and 9 m north (fixes 25, 33, 41) for the χ² gate and R inflation; a run
/// of float fixes (10-21: σ 0.3 m reported, a slowly turning 0.4 m error) for the learned
/// noise; and a wrong RTK fix (45-51: reported 2 cm, 0.8 m east) for the fault track.
pub fn with_recorded_defects(mut drive: PreparedDrive) -> PreparedDrive {
    let mut rng = SweepRng::new(3);
    for s in drive.imu.iter_mut().skip(1) {
        s.t_s += rng.uniform(-3e-4, 3e-4);
    }
    // (the later indices first: removing one shifts those after it)
    for k in [9001usize, 9000, 5000] {
        drive.imu.remove(k);
    }
    let dup = drive.imu[4000];
    drive.imu.insert(4001, dup);
    let mut back = drive.imu[7000];
    back.t_s -= 0.01;
    drive.imu.insert(7001, back);
    for (j, k) in [25usize, 33, 41].into_iter().enumerate() {
        let f = &mut drive.gnss[k];
        let (la, lo, h) =
            earth::geodetic_plus_ned(f.lat_rad, f.lon_rad, f.h_m, &Vector3::new(3.0 * (j + 1) as f64, 0.0, 0.0));
        f.lat_rad = la;
        f.lon_rad = lo;
        f.h_m = h;
    }
    let mut shift = |k: usize, d: Vector3<f64>| {
        if let Some(f) = drive.gnss.get_mut(k) {
            let (la, lo, h) = earth::geodetic_plus_ned(f.lat_rad, f.lon_rad, f.h_m, &d);
            (f.lat_rad, f.lon_rad, f.h_m) = (la, lo, h);
        }
    };
    for k in 10..=21usize {
        let a = 0.3 * k as f64;
        shift(k, Vector3::new(0.4 * a.cos(), 0.4 * a.sin(), 0.1));
    }
    for k in 45..=51usize {
        shift(k, Vector3::new(0.0, 0.8, 0.0));
    }
    for k in 10..=21usize {
        if let Some(f) = drive.gnss.get_mut(k) {
            f.solution = SolutionType::RtkFloat;
            f.std_ned_m = [0.3, 0.3, 0.5];
        }
    }
    drive
}

/// Candidate `k` of a random sweep around the KF-GINS demo values: every noise σ and
/// correlation time, R scales, NHC/ZUPT/ZIHR switches and σ, the gate, and τ.
pub fn random_params(rng: &mut SweepRng) -> FilterParams {
    let mut p = FilterParams::default();
    let sc = |r: &mut SweepRng, lo: f64, hi: f64| 10f64.powf(r.uniform(lo.log10(), hi.log10()));
    let n = &mut p.imu_noise;
    for i in 0..3 {
        n.arw_rad_sqrt_s[i] *= sc(rng, 0.5, 2.0);
        n.vrw_m_s_sqrt_s[i] *= sc(rng, 0.5, 2.0);
        n.gyro_bias_std_rad_s[i] *= sc(rng, 0.3, 3.0);
        n.accel_bias_std_m_s2[i] *= sc(rng, 0.3, 3.0);
        n.gyro_scale_std[i] *= sc(rng, 0.3, 3.0);
        n.accel_scale_std[i] *= sc(rng, 0.3, 3.0);
    }
    for i in 0..4 {
        n.corr_time_s[i] *= sc(rng, 0.25, 4.0);
    }
    let u = &mut p.updates;
    u.gnss_std_scale[0] = sc(rng, 0.5, 3.0);
    u.nhc_enabled = rng.uniform(0.0, 1.0) < 0.6;
    u.nhc_std_m_s = sc(rng, 0.02, 0.5);
    u.nhc_rate_hz = [1.0, 5.0, 20.0][(rng.uniform(0.0, 3.0) as usize).min(2)];
    u.zupt_enabled = rng.uniform(0.0, 1.0) < 0.7;
    u.zupt_std_m_s = sc(rng, 0.002, 0.05);
    u.zihr_enabled = rng.uniform(0.0, 1.0) < 0.5;
    u.zihr_std_rad = sc(rng, 0.003, 0.1) * egi_kernels::params::DEG;
    if rng.uniform(0.0, 1.0) < 0.3 {
        u.gnss_gate_chi2 = sc(rng, 8.0, 30.0);
        u.gnss_gate_inflate = rng.uniform(0.0, 1.0) < 0.5;
    }
    p.lever_arm_body_m =
        [0.5 + rng.uniform(-0.02, 0.02), -0.3 + rng.uniform(-0.02, 0.02), -1.2 + rng.uniform(-0.02, 0.02)];
    p.imu_time_offset_s = rng.uniform(-0.02, 0.02);
    // drawn from a generator of its own (seeded by this set's τ), so that the shared sequence,
    // and with it every set drawn before the judgment existed, stays as it was
    let rng = &mut SweepRng::new(p.imu_time_offset_s.to_bits());
    let u = &mut p.updates;
    if u.gnss_gate_chi2 <= 0.0 && rng.uniform(0.0, 1.0) < 0.6 {
        // the GNSS judgment with a band tight enough that the synthetic fixes are excluded,
        // down-weighted and taken on the way back (else the default band)
        u.gnss_robust_k0_chi2 = sc(rng, 3.0, 12.0);
        u.gnss_robust_k1_chi2 = u.gnss_robust_k0_chi2 * sc(rng, 1.5, 6.0);
        u.gnss_robust_way_back_n = [1, 1, 3, 0][(rng.uniform(0.0, 4.0) as usize).min(3)];
    }
    // the fault track off, as default or tighter, and the learned noise off, as default or
    // faster (drawn after the others, so that they stay as they were)
    u.gnss_fault_step_chi2 = [0.0, 30.0, 12.0][(rng.uniform(0.0, 3.0) as usize).min(2)];
    u.gnss_std_learn_fixes = [0.0, 30.0, 5.0][(rng.uniform(0.0, 3.0) as usize).min(2)];
    // the fixes' Gauss-Markov error off, or on with a τ short and long beside the drive
    // (drawn last, so that the others stay as they were)
    if rng.uniform(0.0, 1.0) < 0.6 {
        u.gnss_multipath_std_scale = sc(rng, 0.5, 3.0);
        u.gnss_multipath_tau_s = [2.0, 20.0, 120.0][(rng.uniform(0.0, 3.0) as usize).min(2)];
    }
    p
}
