//! Known-answer tests of the reference filter (issue 2): Schuler oscillation and coarse
//! alignment against theory.

mod common;

use common::*;
use egi_kernels::align::coarse_align_eq2_4;
use egi_kernels::earth;
use egi_kernels::mech::{Increment, Mechanizer, NavNominal};
use egi_kernels::rot::{dcm_from_euler, quat_from_euler, wrap_pi};
use egi_kernels::state::POS;
use egi_kernels::ImuSample;
use nalgebra::Vector3;

fn static_increment(lat: f64, h: f64, rpy: &[f64; 3], dt: f64, gyro_bias_rad_s: Vector3<f64>) -> Increment {
    let ct = dcm_from_euler(rpy).transpose();
    let g = earth::normal_gravity_m_s2(lat, h);
    Increment {
        dtheta_rad: (ct * earth::earth_rate_ned_rad_s(lat) + gyro_bias_rad_s) * dt,
        dvel_m_s: ct * Vector3::new(0.0, 0.0, -g) * dt,
        dt_s: dt,
    }
}

#[test]
fn one_metre_north_error_oscillates_with_the_schuler_period() {
    let (lat, lon, h) = (30.0_f64.to_radians(), 114.0_f64.to_radians(), 0.0);
    let rpy = [0.0, 0.0, 0.3];
    let dt = 0.05;
    let inc = static_increment(lat, h, &rpy, dt, Vector3::zeros());
    let truth = NavNominal {
        lat_rad: lat,
        lon_rad: lon,
        h_m: h,
        vel_ned_m_s: Vector3::zeros(),
        ned_from_body: quat_from_euler(&rpy),
    };
    // A 1 m north error of a system that navigates consistently in its own (displaced) frame:
    // ψ = φ − δθ = 0, so φ = δθ = (0, −δr_N/(R_M + h), 0). The computed gravity then points
    // off the true vertical by δθ, which drives the Schuler loop.
    let (rm0, _) = earth::radii_m(lat);
    let mut dx = X::zeros();
    dx[POS] = 1.0;
    dx[egi_kernels::state::ATT + 1] = -1.0 / (rm0 + h);
    let mut est = perturbed(&truth, &dx);
    let mut m = Mechanizer::new();
    // record downward zero crossings of the north error (linear interpolation)
    let mut prev = 1.0;
    let mut crossings = Vec::new();
    let steps = (3.0 * 84.4 * 60.0 / dt) as usize;
    for k in 1..=steps {
        m.step(&mut est, &inc);
        // The free vertical channel is unstable (e-folding √(R/2g) ≈ 9.5 min) and would couple
        // into the horizontal channels over hours; hold it at the truth, as a baro aid would.
        est.h_m = truth.h_m;
        est.vel_ned_m_s.z = 0.0;
        let e = nav_error(&truth, &est)[0];
        if prev > 0.0 && e <= 0.0 {
            let frac = prev / (prev - e);
            crossings.push((k as f64 - 1.0 + frac) * dt);
        }
        prev = e;
    }
    assert!(crossings.len() >= 2, "fewer than two periods: {crossings:?}");
    let period_min = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64 / 60.0;
    let (rm, rn) = earth::radii_m(lat);
    let theory_min = 2.0 * std::f64::consts::PI * ((rm * rn).sqrt() / earth::normal_gravity_m_s2(lat, h)).sqrt() / 60.0;
    assert!((period_min - 84.4).abs() < 0.01 * 84.4, "Schuler period {period_min:.2} min (theory {theory_min:.2})");
    assert!(
        (period_min - theory_min).abs() < 0.005 * theory_min,
        "Schuler period {period_min:.3} min vs theory {theory_min:.3}"
    );
}

fn static_samples(lat: f64, h: f64, rpy: &[f64; 3], seconds: f64, gyro_bias_rad_s: Vector3<f64>) -> Vec<ImuSample> {
    let dt = 0.005;
    let inc = static_increment(lat, h, rpy, dt, gyro_bias_rad_s);
    (0..=(seconds / dt) as usize)
        .map(|k| ImuSample { t_s: k as f64 * dt, dtheta_rad: inc.dtheta_rad.into(), dvel_m_s: inc.dvel_m_s.into() })
        .collect()
}

#[test]
fn coarse_alignment_recovers_attitude_from_error_free_data() {
    let (lat, h) = (30.44_f64.to_radians(), 20.0);
    let rpy = [0.012, -0.034, 3.0];
    let got = coarse_align_eq2_4(&static_samples(lat, h, &rpy, 30.0, Vector3::zeros()), lat, h, 10.0).unwrap();
    for i in 0..3 {
        assert!(wrap_pi(got[i] - rpy[i]).abs() < 1e-9, "axis {i}: {got:?} vs {rpy:?}");
    }
}

#[test]
fn coarse_alignment_heading_error_matches_east_gyro_bias_theory() {
    // Level, heading 0: the body y axis points east, so a y-gyro bias is an east bias ε_E.
    let (lat, h) = (30.44_f64.to_radians(), 20.0);
    let rpy = [0.0, 0.0, 0.0];
    let eps_e = (0.01_f64).to_radians() / 3600.0; // 0.01 °/h
    let got =
        coarse_align_eq2_4(&static_samples(lat, h, &rpy, 30.0, Vector3::new(0.0, eps_e, 0.0)), lat, h, 10.0).unwrap();
    let theory = -eps_e / (earth::WGS84_WIE_RAD_S * lat.cos());
    let err = wrap_pi(got[2] - rpy[2]);
    assert!(
        (err - theory).abs() < 0.02 * theory.abs(),
        "heading error {:.5}° vs theory ε_E/(ω_ie cos φ) = {:.5}°",
        err.to_degrees(),
        theory.to_degrees()
    );
}

#[test]
fn coarse_alignment_rejects_short_or_moving_data() {
    let (lat, h) = (0.5, 0.0);
    let short = static_samples(lat, h, &[0.0; 3], 2.0, Vector3::zeros());
    assert!(matches!(coarse_align_eq2_4(&short, lat, h, 10.0), Err(egi_kernels::align::AlignError::TooShort { .. })));
    let mut moving = static_samples(lat, h, &[0.0; 3], 20.0, Vector3::zeros());
    for s in &mut moving {
        s.dvel_m_s[0] += 0.03; // 6 m/s² forward
    }
    assert!(matches!(coarse_align_eq2_4(&moving, lat, h, 10.0), Err(egi_kernels::align::AlignError::NotStatic { .. })));
}
