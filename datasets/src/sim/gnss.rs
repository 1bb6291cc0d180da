//! NovAtel OEM7720 PVT model: 1 Hz fixes of the antenna with a solution-type Markov chain,
//! the receiver-reported σ, and the real error (white part of the reported size, time-correlated
//! multipath, wrong fixes, outliers, dropouts), per GNSS environment.

use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha20Rng;
use rand_distr::StandardNormal;

use egi_kernels::earth;
use egi_kernels::{GnssFix, SolutionType};

use crate::presets::GnssEnvModel;

use super::trajectory::Trajectory;

fn n01(rng: &mut ChaCha20Rng) -> f64 {
    rng.sample::<f64, _>(StandardNormal)
}

/// The environment in force over [start, end).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EnvInterval {
    pub start_s: f64,
    pub end_s: f64,
    pub env: String,
}

/// One simulated fix with its true error (for tests and metadata statistics).
#[derive(Clone, Copy, Debug)]
pub struct SimFix {
    pub fix: GnssFix,
    pub error_ned_m: [f64; 3],
    pub wrong_fix: bool,
    pub outlier: bool,
}

/// Simulate fixes at every integer second in [t_start, t_end].
pub fn simulate_gnss(
    traj: &Trajectory,
    envs: &[EnvInterval],
    models: &[(String, GnssEnvModel)],
    lever_arm_body_m: &[f64; 3],
    rng: &mut ChaCha20Rng,
) -> Vec<SimFix> {
    let model_of = |name: &str| models.iter().find(|m| m.0 == name).map(|m| m.1);
    let mut out = Vec::new();
    let mut state = 0usize; // 0 fixed, 1 float, 2 single
    let mut mp = Vector3::<f64>::zeros(); // unit Gauss-Markov multipath state
    let mut spread = 0.0f64; // unit Gauss-Markov of the reported-σ spread
    let mut wrong: Option<(Vector3<f64>, f64)> = None; // (offset, remaining s)
    let mut in_outage = false;
    let lever = Vector3::from(*lever_arm_body_m);
    let mut t = traj.t_start_s.ceil();
    while t <= traj.t_end_s {
        let env = envs.iter().find(|e| t >= e.start_s && t < e.end_s).or(envs.last());
        let Some(env) = env else { break };
        let Some(m) = model_of(&env.env) else { break };
        if m.p_missing >= 1.0 {
            in_outage = true;
            t += 1.0;
            continue;
        }
        if in_outage {
            // reacquisition after an outage starts from a single-point solution
            in_outage = false;
            state = 2;
            wrong = None;
        }
        // solution-type chain
        let u: f64 = rng.random();
        state = match state {
            0 if u < m.p_fixed_to_float => 1,
            1 if u < m.p_float_to_fixed => 0,
            1 if u < m.p_float_to_fixed + m.p_float_to_single => 2,
            2 if u < m.p_single_to_float => 1,
            s => s,
        };
        // Gauss-Markov states over 1 s
        let phi = (-1.0 / m.multipath_tau_s).exp();
        let q = (1.0 - phi * phi).sqrt();
        for i in 0..3 {
            mp[i] = phi * mp[i] + q * n01(rng);
        }
        let phi_s = (-1.0f64 / 30.0).exp();
        spread = phi_s * spread + (1.0 - phi_s * phi_s).sqrt() * n01(rng);
        let r = (m.reported_std_spread * spread).exp();
        let std_ned =
            [m.reported_std_h_m[state] * r, 0.9 * m.reported_std_h_m[state] * r, m.reported_std_v_m[state] * r];
        // wrong fixes (fixed state only) and outliers
        if state != 0 {
            wrong = None;
        }
        if let Some((_, rem)) = wrong.as_mut() {
            *rem -= 1.0;
        }
        if matches!(wrong, Some((_, rem)) if rem <= 0.0) {
            wrong = None;
        }
        if state == 0 && wrong.is_none() && rng.random::<f64>() < m.p_wrong_fix {
            let off = Vector3::new(n01(rng), n01(rng), 1.5 * n01(rng)) * m.wrong_fix_std_m;
            let dur = -m.wrong_fix_mean_duration_s * (1.0 - rng.random::<f64>()).ln();
            wrong = Some((off, dur));
        }
        let outlier = rng.random::<f64>() < m.p_outlier;
        let missing = rng.random::<f64>() < m.p_missing;
        let mut err = Vector3::zeros();
        for i in 0..3 {
            err[i] = m.white_scale * std_ned[i] * n01(rng);
        }
        err += Vector3::new(
            m.multipath_std_h_m[state] * mp[0],
            m.multipath_std_h_m[state] * mp[1],
            m.multipath_std_v_m[state] * mp[2],
        );
        if let Some((off, _)) = wrong {
            err += off;
        }
        if outlier {
            err += Vector3::new(n01(rng), n01(rng), n01(rng)) * m.outlier_std_m;
        }
        if !missing {
            let k = traj.eval(t);
            let ant = k.ned_from_body * lever + err;
            let (lat, lon, h) = earth::geodetic_plus_ned(k.lat_rad, k.lon_rad, k.h_m, &ant);
            let solution = [SolutionType::RtkFixed, SolutionType::RtkFloat, SolutionType::Single][state];
            out.push(SimFix {
                fix: GnssFix { t_s: t, lat_rad: lat, lon_rad: lon, h_m: h, std_ned_m: std_ned, solution },
                error_ned_m: err.into(),
                wrong_fix: wrong.is_some(),
                outlier,
            });
        }
        t += 1.0;
    }
    out
}
