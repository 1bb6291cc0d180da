//! The error model against the mechanization it linearises, and each update's H against a
//! numerical Jacobian of its measurement function.

mod common;

use common::*;
use egi_kernels::ekf::{self, SparseF};
use egi_kernels::mech::{Increment, Mechanizer, NavNominal};
use egi_kernels::params::ImuNoise;
use egi_kernels::rot::{euler_from_quat, quat_from_euler};
use egi_kernels::state::*;
use egi_kernels::{earth, updates};
use nalgebra::{Matrix3, SMatrix, Vector3};

fn moving_nominal() -> NavNominal {
    NavNominal {
        lat_rad: 30.5_f64.to_radians(),
        lon_rad: 114.4_f64.to_radians(),
        h_m: 25.0,
        vel_ned_m_s: Vector3::new(12.0, -7.0, 0.3),
        ned_from_body: quat_from_euler(&[0.03, -0.05, 2.6]),
    }
}

/// Increments of a turning, accelerating vehicle (constant in the body frame).
fn increment(dt: f64) -> Increment {
    Increment {
        dtheta_rad: Vector3::new(0.002, -0.001, 0.05) * dt,
        dvel_m_s: Vector3::new(0.8, 0.6, -9.75) * dt,
        dt_s: dt,
    }
}

/// Apply the estimated IMU errors of δx to a raw increment: the "estimated" filter compensates
/// with b̂ = b + δb, ŝ = s + δs while the data have b = s = 0.
fn compensated(inc: &Increment, dx: &X) -> Increment {
    let bg = Vector3::new(dx[BG], dx[BG + 1], dx[BG + 2]);
    let ba = Vector3::new(dx[BA], dx[BA + 1], dx[BA + 2]);
    let sg = Vector3::new(dx[SG], dx[SG + 1], dx[SG + 2]);
    let sa = Vector3::new(dx[SA], dx[SA + 1], dx[SA + 2]);
    Increment {
        dtheta_rad: (inc.dtheta_rad - bg * inc.dt_s).component_div(&(Vector3::repeat(1.0) + sg)),
        dvel_m_s: (inc.dvel_m_s - ba * inc.dt_s).component_div(&(Vector3::repeat(1.0) + sa)),
        dt_s: inc.dt_s,
    }
}

#[test]
fn transition_matrix_matches_numerical_linearisation_of_the_mechanization() {
    let dt = 0.005;
    let steps = 200; // 1 s
    let noise = ImuNoise::kf_gins_demo();
    let inc = increment(dt);
    // Φ along the true trajectory
    let mut truth = moving_nominal();
    let mut m = Mechanizer::new();
    let mut phi_total = SMatrix::<f64, N_STATES, N_STATES>::identity();
    let mut f = SparseF::default();
    let mut truths = vec![truth];
    for _ in 0..steps {
        m.step(&mut truth, &inc);
        ekf::system_matrix(&truth, &(inc.dvel_m_s / dt), &(inc.dtheta_rad / dt), &noise, &mut f);
        let phi = SMatrix::<f64, N_STATES, N_STATES>::identity() + f.to_dense() * dt;
        phi_total = phi * phi_total;
        truths.push(truth);
    }
    // per-state perturbation sizes
    let eps = [
        1.0, 1.0, 1.0, 0.1, 0.1, 0.1, 1e-4, 1e-4, 1e-4, 1e-5, 1e-5, 1e-5, 1e-3, 1e-3, 1e-3, 1e-4, 1e-4, 1e-4, 1e-4,
        1e-4, 1e-4,
    ];
    // the fixes' error has no dynamics in F (its transition is applied at the fixes)
    for j in MP..N_STATES {
        assert_eq!(phi_total.column(j), SMatrix::<f64, N_STATES, N_STATES>::identity().column(j));
        assert!(phi_total.row(j).iter().enumerate().all(|(k, &v)| v == if k == j { 1.0 } else { 0.0 }));
    }
    for j in 0..N_INS_STATES {
        let mut dx = X::zeros();
        dx[j] = eps[j];
        let mut est = perturbed(&truths[0], &dx);
        let mut me = Mechanizer::new();
        let inc_hat = compensated(&inc, &dx);
        for _ in 0..steps {
            me.step(&mut est, &inc_hat);
        }
        let numerical = nav_error(&truths[steps], &est);
        let predicted = phi_total.column(j) * eps[j];
        // compare each navigation error component, scaled by the component's typical size
        for i in 0..9 {
            let scale = [eps[0], eps[0], eps[0], eps[3], eps[3], eps[3], eps[6], eps[6], eps[6]][i];
            let err = (numerical[i] - predicted[i]).abs();
            let tol = 0.02 * numerical[i].abs().max(predicted[i].abs()) + 2e-3 * scale;
            assert!(
                err <= tol,
                "state {} ({}) → error {} ({}): numerical {:e}, Φ·δx {:e}",
                j,
                STATE_NAMES[j],
                i,
                STATE_NAMES[i],
                numerical[i],
                predicted[i]
            );
        }
    }
}

fn numerical_jacobian<const M: usize>(
    nav: &NavNominal,
    h_of: impl Fn(&NavNominal, &X) -> [f64; M],
    eps: f64,
    cols: &[usize],
) -> Vec<[f64; M]> {
    cols.iter()
        .map(|&j| {
            let mut dp = X::zeros();
            dp[j] = eps;
            let mut dm = X::zeros();
            dm[j] = -eps;
            let a = h_of(&perturbed(nav, &dp), &dp);
            let b = h_of(&perturbed(nav, &dm), &dm);
            std::array::from_fn(|i| (a[i] - b[i]) / (2.0 * eps))
        })
        .collect()
}

fn assert_h_matches<const M: usize>(name: &str, h: &SMatrix<f64, M, N_STATES>, num: &[[f64; M]], cols: &[usize]) {
    for (c, &j) in cols.iter().enumerate() {
        for i in 0..M {
            let (a, b) = (h[(i, j)], num[c][i]);
            // 1e-4: the small-offset geodetic conversions differ from the linear model at that level
            assert!(
                (a - b).abs() <= 1e-4 * a.abs().max(b.abs()).max(1e-3),
                "{name}: H[{i}][{}] = {a:e}, numerical {b:e}",
                STATE_NAMES[j]
            );
        }
    }
}

#[test]
fn cupt_h_matches_numerical_jacobian() {
    let nav = moving_nominal();
    let lever = Vector3::new(0.136, -0.301, -0.184);
    let (ant_lat, ant_lon, ant_h) = updates::antenna_position(&nav, &lever);
    let (h, z0, _) = updates::cupt_eq9_11(&nav, &lever, ant_lat, ant_lon, ant_h, &Vector3::repeat(0.01));
    assert!(z0.norm() < 1e-9, "z at the truth is {z0}");
    let cols: Vec<usize> = (0..N_STATES).collect();
    let num = numerical_jacobian::<3>(
        &nav,
        |n, _| {
            let (_, z, _) = updates::cupt_eq9_11(n, &lever, ant_lat, ant_lon, ant_h, &Vector3::repeat(0.01));
            [z.x, z.y, z.z]
        },
        1e-4,
        &cols,
    );
    assert_h_matches("CUPT", &h, &num, &cols);
}

#[test]
fn zupt_and_nhc_h_match_numerical_jacobians() {
    let nav = moving_nominal();
    let cols: Vec<usize> = (0..N_STATES).collect();
    let (h, _, _) = updates::zupt_eq5_6(&nav, 0.01);
    let num = numerical_jacobian::<3>(
        &nav,
        |n, _| {
            let (_, z, _) = updates::zupt_eq5_6(n, 0.01);
            [z.x, z.y, z.z]
        },
        1e-5,
        &cols,
    );
    assert_h_matches("ZUPT", &h, &num, &cols);
    let c_vb = egi_kernels::rot::dcm_from_euler(&[0.0, 0.01, -0.02]).transpose();
    let (h, _, _) = updates::nhc_eq12(&nav, &c_vb, 0.1);
    let num = numerical_jacobian::<2>(
        &nav,
        |n, _| {
            let (_, z, _) = updates::nhc_eq12(n, &c_vb, 0.1);
            [z.x, z.y]
        },
        1e-6,
        &cols,
    );
    assert_h_matches("NHC", &h, &num, &cols);
}

/// Static increments of a body at rest with attitude `rpy`.
fn static_increment(lat: f64, h: f64, rpy: &[f64; 3], dt: f64) -> Increment {
    let c: Matrix3<f64> = egi_kernels::rot::dcm_from_euler(rpy);
    let ct = c.transpose();
    let g = earth::normal_gravity_m_s2(lat, h);
    Increment {
        dtheta_rad: ct * earth::earth_rate_ned_rad_s(lat) * dt,
        dvel_m_s: ct * Vector3::new(0.0, 0.0, -g) * dt,
        dt_s: dt,
    }
}

#[test]
fn zihr_h_matches_the_heading_change_caused_by_a_gyro_bias_error() {
    let rpy = [0.2, -0.1, 1.0];
    let mut nav = moving_nominal();
    nav.vel_ned_m_s = Vector3::zeros();
    nav.ned_from_body = quat_from_euler(&rpy);
    let (dt, interval_s) = (0.005, 1.0);
    let inc = static_increment(nav.lat_rad, nav.h_m, &rpy, dt);
    let (h, _, _) = updates::zihr_eq13_14(&nav, rpy[2], interval_s, 1e-4);
    // numerical: mechanize the interval with a bias error, measure the heading change
    for j in [BG, BG + 1, BG + 2] {
        let eps = 1e-6;
        let mut dx = X::zeros();
        dx[j] = eps;
        let mut est = nav;
        let mut m = Mechanizer::new();
        let inc_hat = compensated(&inc, &dx);
        for _ in 0..(interval_s / dt) as usize {
            m.step(&mut est, &inc_hat);
        }
        let dpsi = egi_kernels::rot::wrap_pi(euler_from_quat(&est.ned_from_body)[2] - rpy[2]);
        let num = dpsi / eps;
        // tolerance relative to the row's size (|H| ≈ Δt): the x-axis coupling is second order
        let row = (h[(0, BG + 1)].powi(2) + h[(0, BG + 2)].powi(2)).sqrt();
        assert!(
            (h[(0, j)] - num).abs() < 1e-3 * row,
            "ZIHR H[{}] = {:e}, numerical {:e}",
            STATE_NAMES[j],
            h[(0, j)],
            num
        );
    }
}

#[test]
fn eceru_h_matches_numerical_jacobian() {
    let rpy = [0.02, -0.03, 0.7];
    let mut nav = moving_nominal();
    nav.vel_ned_m_s = Vector3::zeros();
    nav.ned_from_body = quat_from_euler(&rpy);
    let w_b = nav.ned_from_body.inverse() * earth::earth_rate_ned_rad_s(nav.lat_rad);
    let (h, z0, _) = updates::eceru_eq7_8(&nav, &w_b, 1e-7);
    assert!(z0[0].abs() < 1e-18);
    let cols: Vec<usize> = (0..N_STATES).collect();
    let num = numerical_jacobian::<1>(
        &nav,
        |n, dx| {
            let w_hat = w_b - Vector3::new(dx[BG], dx[BG + 1], dx[BG + 2]);
            let (_, z, _) = updates::eceru_eq7_8(n, &w_hat, 1e-7);
            [z[0]]
        },
        1e-6,
        &cols,
    );
    // ECERU's H neglects the position dependence of ω_ie (second order at rest)
    let cols_checked: Vec<usize> = (ATT..N_STATES).collect();
    let num_checked: Vec<[f64; 1]> = num[ATT..].to_vec();
    for (c, &j) in cols_checked.iter().enumerate() {
        let (a, b) = (h[(0, j)], num_checked[c][0]);
        assert!(
            (a - b).abs() <= 1e-6 * a.abs().max(b.abs()) + 1e-12,
            "ECERU H[{}] = {a:e}, numerical {b:e}",
            STATE_NAMES[j]
        );
    }
}
