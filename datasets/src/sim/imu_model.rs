//! IMU error model applied to exact increments: measured = (I + S + M)·true + b·dt + noise,
//! with S = diag(scale-factor errors, Gauss-Markov), M = axis misalignment (off-diagonal,
//! constant), b = turn-on bias + Gauss-Markov in-run bias, white noise of density N
//! (increment σ = N·√dt), and output quantization of the running sum.

use nalgebra::{Matrix3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha20Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use egi_kernels::ImuSample;

use crate::presets::{ImuPreset, TriadModel};

/// The drawn constants of one IMU (what a calibration would find), for the drive's metadata.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImuErrorsDrawn {
    pub gyro_turn_on_bias_rad_s: [f64; 3],
    pub accel_turn_on_bias_m_s2: [f64; 3],
    /// Initial Gauss-Markov bias, and initial total scale error (turn-on + Gauss-Markov).
    pub gyro_bias_initial_rad_s: [f64; 3],
    pub accel_bias_initial_m_s2: [f64; 3],
    pub gyro_scale_initial: [f64; 3],
    pub accel_scale_initial: [f64; 3],
    /// Misalignment matrices M (measured = (I + S + M)·true), row-major.
    pub gyro_misalignment: [[f64; 3]; 3],
    pub accel_misalignment: [[f64; 3]; 3],
    /// Total bias and scale at the end of the drive.
    pub gyro_bias_final_rad_s: [f64; 3],
    pub accel_bias_final_m_s2: [f64; 3],
}

fn n01(rng: &mut ChaCha20Rng) -> f64 {
    rng.sample::<f64, _>(StandardNormal)
}

struct Triad {
    m: TriadModel,
    turn_on: Vector3<f64>,
    bias_gm: Vector3<f64>,
    scale_on: Vector3<f64>,
    scale_gm: Vector3<f64>,
    mis: Matrix3<f64>,
    /// Quantization: running true sum and emitted sum.
    sum_in: Vector3<f64>,
    sum_out: Vector3<f64>,
}

impl Triad {
    fn draw(m: &TriadModel, rng: &mut ChaCha20Rng) -> Triad {
        let v = |rng: &mut ChaCha20Rng, s: f64| Vector3::new(s * n01(rng), s * n01(rng), s * n01(rng));
        let turn_on = v(rng, m.bias_turn_on_std);
        let bias_gm = v(rng, m.bias_gm_std);
        let scale_gm = v(rng, m.scale_gm_std);
        let scale_on = v(rng, m.scale_turn_on_std);
        let mut mis = Matrix3::zeros();
        for i in 0..3 {
            for j in 0..3 {
                if i != j {
                    mis[(i, j)] = m.misalignment_std_rad * n01(rng);
                }
            }
        }
        Triad { m: *m, turn_on, bias_gm, scale_on, scale_gm, mis, sum_in: Vector3::zeros(), sum_out: Vector3::zeros() }
    }

    /// One sample: advance the Gauss-Markov states over dt and corrupt the increment.
    #[inline]
    fn apply(&mut self, inc: &Vector3<f64>, dt: f64, rng: &mut ChaCha20Rng) -> Vector3<f64> {
        let m = &self.m;
        if m.bias_gm_std > 0.0 {
            let phi = (-dt / m.bias_gm_tau_s).exp();
            let q = m.bias_gm_std * (1.0 - phi * phi).sqrt();
            for i in 0..3 {
                self.bias_gm[i] = phi * self.bias_gm[i] + q * n01(rng);
            }
        }
        if m.scale_gm_std > 0.0 {
            let phi = (-dt / m.scale_gm_tau_s).exp();
            let q = m.scale_gm_std * (1.0 - phi * phi).sqrt();
            for i in 0..3 {
                self.scale_gm[i] = phi * self.scale_gm[i] + q * n01(rng);
            }
        }
        let mut out = inc
            + Matrix3::from_diagonal(&(self.scale_on + self.scale_gm)) * inc
            + self.mis * inc
            + (self.turn_on + self.bias_gm) * dt;
        if m.white_density > 0.0 {
            let s = m.white_density * dt.sqrt();
            for i in 0..3 {
                out[i] += s * n01(rng);
            }
        }
        if m.quantum > 0.0 {
            self.sum_in += out;
            let q = self.sum_in.map(|x| (x / m.quantum).round() * m.quantum);
            out = q - self.sum_out;
            self.sum_out = q;
        }
        out
    }
}

/// Corrupt exact increments (true times `true_t_s[k]` for sample k, `t0_s` before the first).
pub fn corrupt(
    preset: &ImuPreset,
    exact: &[ImuSample],
    t0_s: f64,
    rng: &mut ChaCha20Rng,
) -> (Vec<ImuSample>, ImuErrorsDrawn) {
    let mut g = Triad::draw(&preset.gyro, rng);
    let mut a = Triad::draw(&preset.accel, rng);
    let m3 = |m: &Matrix3<f64>| {
        [[m[(0, 0)], m[(0, 1)], m[(0, 2)]], [m[(1, 0)], m[(1, 1)], m[(1, 2)]], [m[(2, 0)], m[(2, 1)], m[(2, 2)]]]
    };
    let mut drawn = ImuErrorsDrawn {
        gyro_turn_on_bias_rad_s: g.turn_on.into(),
        accel_turn_on_bias_m_s2: a.turn_on.into(),
        gyro_bias_initial_rad_s: g.bias_gm.into(),
        accel_bias_initial_m_s2: a.bias_gm.into(),
        gyro_scale_initial: (g.scale_on + g.scale_gm).into(),
        accel_scale_initial: (a.scale_on + a.scale_gm).into(),
        gyro_misalignment: m3(&g.mis),
        accel_misalignment: m3(&a.mis),
        gyro_bias_final_rad_s: [0.0; 3],
        accel_bias_final_m_s2: [0.0; 3],
    };
    let mut prev_t = t0_s;
    let out = exact
        .iter()
        .map(|s| {
            let dt = s.t_s - prev_t;
            prev_t = s.t_s;
            let dth = g.apply(&Vector3::from(s.dtheta_rad), dt, rng);
            let dv = a.apply(&Vector3::from(s.dvel_m_s), dt, rng);
            ImuSample { t_s: s.t_s, dtheta_rad: dth.into(), dvel_m_s: dv.into() }
        })
        .collect();
    drawn.gyro_bias_final_rad_s = (g.turn_on + g.bias_gm).into();
    drawn.accel_bias_final_m_s2 = (a.turn_on + a.bias_gm).into();
    (out, drawn)
}
