//! The bias model: a random-walk bias (encoded τ < 0) propagates its variance as q·dt with no
//! decay, a Gauss-Markov one levels off at σ²; and with no update the filter holds its bias
//! estimate (the error-state feedback only moves it), for either model.

use egi_kernels::ekf::{imu_error_f, imu_error_q, process_noise, propagate_covariance, system_matrix, Cov, SparseF};
use egi_kernels::filter::Filter;
use egi_kernels::mech::NavNominal;
use egi_kernels::params::{ACCEL_BIAS, GYRO_BIAS};
use egi_kernels::state::{BA, BG, N_STATES};
use egi_kernels::{FilterParams, ImuNoise, ImuSample, InitialState, NavState};
use nalgebra::Vector3;

fn nav0() -> NavState {
    NavState { t_s: 0.0, lat_rad: 0.53, lon_rad: 2.0, h_m: 30.0, vel_ned_m_s: [0.0; 3], rpy_rad: [0.0, 0.0, 0.3] }
}

#[test]
fn random_walk_bias_variance_grows_as_q_dt_and_gauss_markov_levels_off() {
    let k = 2e-5; // m/s²/√s
    let sigma = 1e-3;
    let mut noise = ImuNoise::kf_gins_demo();
    noise.accel_bias_std_m_s2 = [sigma; 3];
    noise.corr_time_s[ACCEL_BIAS] = ImuNoise::random_walk_corr_time_s(sigma, k).unwrap();
    assert!(noise.is_random_walk(ACCEL_BIAS) && !noise.is_random_walk(GYRO_BIAS));
    assert_eq!(imu_error_f(noise.corr_time_s[ACCEL_BIAS]), 0.0);
    assert!((imu_error_q(sigma, noise.corr_time_s[ACCEL_BIAS]) / (k * k) - 1.0).abs() < 1e-12);
    let nav = NavNominal::from_nav_state(&nav0());
    let mut f = SparseF::default();
    system_matrix(&nav, &Vector3::new(0.0, 0.0, -9.8), &Vector3::zeros(), &noise, &mut f);
    // no F entry on the random walk's diagonal, −1/τ on the Gauss-Markov gyro bias
    let fd = f.to_dense();
    for i in 0..3 {
        assert_eq!(fd[(BA + i, BA + i)], 0.0);
        assert!((fd[(BG + i, BG + i)] + 1.0 / noise.corr_time_s[GYRO_BIAS]).abs() < 1e-18);
    }
    let q = process_noise(&nav, &noise);
    let p0 = 1e-8;
    let mut p = Cov::identity() * p0;
    let (dt, n) = (0.005, 20_000); // 100 s
    for _ in 0..n {
        propagate_covariance(&mut p, &f, &q, dt);
    }
    let t = dt * n as f64;
    for i in 0..3 {
        let want = p0 + k * k * t;
        assert!((p[(BA + i, BA + i)] / want - 1.0).abs() < 1e-9, "P_ba {} vs p0 + q·t {want}", p[(BA + i, BA + i)]);
    }
    // a Gauss-Markov accel bias of the same σ and τ = 10 s over the same 100 s: levels off at σ²
    let mut gm = noise;
    gm.corr_time_s[ACCEL_BIAS] = 10.0;
    system_matrix(&nav, &Vector3::new(0.0, 0.0, -9.8), &Vector3::zeros(), &gm, &mut f);
    let q = process_noise(&nav, &gm);
    let mut p = Cov::identity() * p0;
    for _ in 0..n {
        propagate_covariance(&mut p, &f, &q, dt);
    }
    assert!((p[(BA, BA)] / (sigma * sigma) - 1.0).abs() < 0.01, "GM P_ba {} vs σ² {}", p[(BA, BA)], sigma * sigma);
    assert!(p.iter().all(|x| x.is_finite()) && p.nrows() == N_STATES);
}

/// 200 s of IMU samples and no update of any kind: the bias estimate the filter started with
/// is held exactly (no decay of the whole value), for a random-walk and a Gauss-Markov model;
/// the random walk's σ grows as √(σ0² + q·t).
#[test]
fn bias_estimate_is_held_through_an_outage() {
    for rw in [true, false] {
        let mut p = FilterParams::default();
        p.updates.nhc_enabled = false;
        p.updates.zupt_enabled = false;
        p.updates.zihr_enabled = false;
        let (sigma, k) = (5e-4, 1e-5);
        p.imu_noise.accel_bias_std_m_s2 = [sigma; 3];
        p.imu_noise.corr_time_s[ACCEL_BIAS] =
            if rw { ImuNoise::random_walk_corr_time_s(sigma, k).unwrap() } else { 100.0 };
        let mut init = InitialState::new(nav0(), [1.0; 3], [0.1; 3], [1e-3; 3]);
        init.accel_bias_m_s2 = [3e-4, -2e-4, 1e-4];
        init.gyro_bias_rad_s = [1e-7, -2e-7, 3e-7];
        let mut f = Filter::new(p, &init);
        let dt = 0.005;
        let n = 40_000;
        for i in 1..=n {
            let s = ImuSample { t_s: i as f64 * dt, dtheta_rad: [0.0; 3], dvel_m_s: [0.0, 0.0, -9.8 * dt] };
            f.push_imu(&s);
        }
        let b = f.core().imu_errors().accel_bias_m_s2;
        let g = f.core().imu_errors().gyro_bias_rad_s;
        for i in 0..3 {
            assert_eq!(b[i], init.accel_bias_m_s2[i], "rw {rw}: accel bias estimate moved without an update");
            assert_eq!(g[i], init.gyro_bias_rad_s[i], "rw {rw}: gyro bias estimate moved without an update");
        }
        let var = f.covariance()[(BA, BA)];
        let t = n as f64 * dt;
        if rw {
            // (within one sample: the first one starts the filter's clock)
            let want = sigma * sigma + k * k * t;
            assert!((var - want).abs() <= 1.01 * k * k * dt, "RW σ² {var} vs {want}");
        } else {
            assert!((var / (sigma * sigma) - 1.0).abs() < 1e-4, "GM from steady state stays at σ²: {var}");
        }
    }
}
