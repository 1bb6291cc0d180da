//! Deterministic sensor calibration of the paper's §2.3: accelerometer bias and scale factor
//! from a six-position static test, gyro bias and scale factor from rate-table runs (the
//! EVO-20M of Table 1).
//!
//! Six-position: each accelerometer axis is pointed up and then down; at rest it reads
//! f_up = (1 + s)·g + b and f_down = −(1 + s)·g + b, so
//! b = (f_up + f_down)/2 and s = (f_up − f_down)/(2g) − 1.
//!
//! Rate table: the axis under test is vertical on the table, turned at known rates ω_k; it
//! reads ω_meas = (1 + s)·(ω_k + Ω_axis) + b with Ω_axis the Earth-rate component along it
//! (Ω·sin φ for an axis pointing up at latitude φ, given by the user or 0). A least-squares
//! line through (ω_k + Ω_axis, ω_meas) gives slope 1 + s and intercept b.

use egi_kernels::ImuSample;
use serde::{Deserialize, Serialize};

use super::rates_of;

#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    #[error("{what}: {n} usable samples, need at least {need}")]
    TooFewSamples { what: String, n: usize, need: usize },
    #[error("axis {axis}: the six-position test needs one log with it up and one with it down ({missing} missing)")]
    MissingPosition { axis: char, missing: &'static str },
    #[error("{what}: the IMU is not static (specific-force std {std_m_s2:.4} m/s²)")]
    NotStatic { what: String, std_m_s2: f64 },
    #[error(
        "{what}: the axis pointed {dir} reads {read_m_s2:.4} m/s², not near ±g ({g_m_s2:.4}); wrong orientation label?"
    )]
    WrongOrientation { what: String, dir: &'static str, read_m_s2: f64, g_m_s2: f64 },
    #[error("axis {axis}: rate-table runs at {n} distinct rates; need at least two")]
    TooFewRates { axis: char, n: usize },
    #[error("invalid input: {0}")]
    Bad(String),
}

/// Mean of the six rates over a log (rad/s, m/s²), its std, and the sample count.
fn mean_rates(samples: &[ImuSample]) -> ([f64; 6], [f64; 6], usize) {
    let (_, v, _) = rates_of(samples);
    let n = v.len();
    let mut m = [0.0; 6];
    let mut sd = [0.0; 6];
    if n == 0 {
        return (m, sd, 0);
    }
    for r in &v {
        for i in 0..6 {
            m[i] += r[i] / n as f64;
        }
    }
    for r in &v {
        for i in 0..6 {
            sd[i] += (r[i] - m[i]).powi(2) / n as f64;
        }
    }
    (m, sd.map(f64::sqrt), n)
}

/// One static position of the six-position test: which axis points up (+) or down (−).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Position {
    /// 0 = x, 1 = y, 2 = z.
    pub axis: usize,
    pub up: bool,
}

impl Position {
    /// "+x" (x up), "-z" (z down) …
    pub fn parse(s: &str) -> Result<Position, CalibrationError> {
        let s = s.trim();
        let (sign, ax) = s.split_at(1.min(s.len()));
        let up = match sign {
            "+" => true,
            "-" => false,
            _ => {
                return Err(CalibrationError::Bad(format!(
                    "position `{s}`: write +x, -x, +y, -y, +z or -z (axis up or down)"
                )))
            }
        };
        let axis = match ax {
            "x" | "X" => 0,
            "y" | "Y" => 1,
            "z" | "Z" => 2,
            _ => return Err(CalibrationError::Bad(format!("position `{s}`: axis must be x, y or z"))),
        };
        Ok(Position { axis, up })
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AccelCalibration {
    pub bias_m_s2: [f64; 3],
    /// Scale-factor error (dimensionless; ×1e6 for ppm).
    pub scale: [f64; 3],
    pub g_m_s2: f64,
    /// Samples averaged per position (up, down) per axis.
    pub samples: [[usize; 2]; 3],
}

/// Six-position accelerometer calibration. `g_m_s2`: local gravity (e.g. `egi_kernels::earth`
/// normal gravity at the site).
pub fn six_position(logs: &[(Position, &[ImuSample])], g_m_s2: f64) -> Result<AccelCalibration, CalibrationError> {
    if !(g_m_s2 > 9.0 && g_m_s2 < 10.5) {
        return Err(CalibrationError::Bad(format!("gravity {g_m_s2} m/s² is not a terrestrial value")));
    }
    let mut reads = [[None::<f64>; 2]; 3];
    let mut counts = [[0usize; 2]; 3];
    for (p, s) in logs {
        let what = format!("position {}{}", if p.up { '+' } else { '-' }, ['x', 'y', 'z'][p.axis]);
        let (m, sd, n) = mean_rates(s);
        if n < 100 {
            return Err(CalibrationError::TooFewSamples { what, n, need: 100 });
        }
        let worst = sd[3..].iter().copied().fold(0.0, f64::max);
        if worst > 0.05 {
            return Err(CalibrationError::NotStatic { what, std_m_s2: worst });
        }
        let f = m[3 + p.axis];
        let want = if p.up { g_m_s2 } else { -g_m_s2 };
        if (f - want).abs() > 0.1 * g_m_s2 {
            return Err(CalibrationError::WrongOrientation {
                what,
                dir: if p.up { "up" } else { "down" },
                read_m_s2: f,
                g_m_s2,
            });
        }
        let k = if p.up { 0 } else { 1 };
        reads[p.axis][k] = Some(f);
        counts[p.axis][k] = n;
    }
    let mut bias = [0.0; 3];
    let mut scale = [0.0; 3];
    for ax in 0..3 {
        let axis = ['x', 'y', 'z'][ax];
        let up = reads[ax][0].ok_or(CalibrationError::MissingPosition { axis, missing: "up" })?;
        let down = reads[ax][1].ok_or(CalibrationError::MissingPosition { axis, missing: "down" })?;
        bias[ax] = 0.5 * (up + down);
        scale[ax] = (up - down) / (2.0 * g_m_s2) - 1.0;
    }
    Ok(AccelCalibration { bias_m_s2: bias, scale, g_m_s2, samples: counts })
}

/// One rate-table run.
#[derive(Clone, Copy, Debug)]
pub struct RateRun<'a> {
    /// Axis under test (0 = x …), vertical on the table.
    pub axis: usize,
    /// Commanded table rate, rad/s (sign: about the axis under test).
    pub rate_rad_s: f64,
    /// Earth-rate component along the axis during the run, rad/s (Ω·sin φ pointing up).
    pub earth_rate_rad_s: f64,
    pub samples: &'a [ImuSample],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GyroCalibration {
    pub bias_rad_s: [f64; 3],
    pub scale: [f64; 3],
    /// RMS of the line fit residuals per axis, rad/s.
    pub residual_rms_rad_s: [f64; 3],
    pub runs: [usize; 3],
}

/// Rate-table gyro calibration. Every axis needs runs at two or more distinct rates.
pub fn rate_table(runs: &[RateRun<'_>]) -> Result<GyroCalibration, CalibrationError> {
    let mut pts: [Vec<(f64, f64)>; 3] = [vec![], vec![], vec![]];
    for r in runs {
        if r.axis > 2 || !r.rate_rad_s.is_finite() || !r.earth_rate_rad_s.is_finite() {
            return Err(CalibrationError::Bad(format!("run on axis {} at {} rad/s", r.axis, r.rate_rad_s)));
        }
        let (m, _, n) = mean_rates(r.samples);
        if n < 100 {
            return Err(CalibrationError::TooFewSamples {
                what: format!("run at {:.3} °/s", r.rate_rad_s.to_degrees()),
                n,
                need: 100,
            });
        }
        pts[r.axis].push((r.rate_rad_s + r.earth_rate_rad_s, m[r.axis]));
    }
    let mut out = GyroCalibration { bias_rad_s: [0.0; 3], scale: [0.0; 3], residual_rms_rad_s: [0.0; 3], runs: [0; 3] };
    for ax in 0..3 {
        let p = &pts[ax];
        let mut rates: Vec<f64> = p.iter().map(|x| x.0).collect();
        rates.sort_by(|a, b| a.total_cmp(b));
        rates.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
        if rates.len() < 2 {
            return Err(CalibrationError::TooFewRates { axis: ['x', 'y', 'z'][ax], n: rates.len() });
        }
        let n = p.len() as f64;
        let mx = p.iter().map(|x| x.0).sum::<f64>() / n;
        let my = p.iter().map(|x| x.1).sum::<f64>() / n;
        let sxx: f64 = p.iter().map(|x| (x.0 - mx).powi(2)).sum();
        let sxy: f64 = p.iter().map(|x| (x.0 - mx) * (x.1 - my)).sum();
        let slope = sxy / sxx;
        let icpt = my - slope * mx;
        out.scale[ax] = slope - 1.0;
        out.bias_rad_s[ax] = icpt;
        out.residual_rms_rad_s[ax] = (p.iter().map(|x| (x.1 - icpt - slope * x.0).powi(2)).sum::<f64>() / n).sqrt();
        out.runs[ax] = p.len();
    }
    Ok(out)
}

/// A small deterministic normal generator (xorshift64* + Box-Muller) for synthetic logs.
struct Normal(u64);
impl Normal {
    fn new(seed: u64) -> Normal {
        Normal(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn sample(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

/// The constants a synthetic calibration log was made with (what the calibration should find).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SyntheticTruth {
    pub gyro_bias_rad_s: [f64; 3],
    pub gyro_scale: [f64; 3],
    pub accel_bias_m_s2: [f64; 3],
    pub accel_scale: [f64; 3],
}

/// Synthetic calibration logs from a preset's error model (the simulator does not make them):
/// one IMU, i.e. one draw of turn-on bias and scale factor per axis, kept for all logs; the
/// in-run bias a first-order Gauss-Markov process; white noise of the preset's density.
/// Misalignment and quantization are left out.
pub struct SyntheticImu {
    preset: egi_datasets::presets::ImuPreset,
    truth: SyntheticTruth,
    rng: Normal,
    /// Gauss-Markov in-run bias state, gyro then accel.
    gm: [f64; 6],
}

impl SyntheticImu {
    pub fn new(preset: egi_datasets::presets::ImuPreset, seed: u64) -> SyntheticImu {
        let mut rng = Normal::new(seed);
        let (g, a) = (preset.gyro, preset.accel);
        let mut d = |sd: f64| sd * rng.sample();
        let truth = SyntheticTruth {
            gyro_bias_rad_s: [d(g.bias_turn_on_std), d(g.bias_turn_on_std), d(g.bias_turn_on_std)],
            gyro_scale: [d(g.scale_turn_on_std), d(g.scale_turn_on_std), d(g.scale_turn_on_std)],
            accel_bias_m_s2: [d(a.bias_turn_on_std), d(a.bias_turn_on_std), d(a.bias_turn_on_std)],
            accel_scale: [d(a.scale_turn_on_std), d(a.scale_turn_on_std), d(a.scale_turn_on_std)],
        };
        let mut gm = [0.0; 6];
        for (i, x) in gm.iter_mut().enumerate() {
            *x = if i < 3 { g.bias_gm_std } else { a.bias_gm_std } * rng.sample();
        }
        SyntheticImu { preset, truth, rng, gm }
    }

    pub fn truth(&self) -> &SyntheticTruth {
        &self.truth
    }

    /// `secs` of data at the preset's rate with true body rate `w_rad_s` and specific force
    /// `f_m_s2` (constant), starting at `t0_s`.
    #[allow(clippy::needless_range_loop)]
    pub fn log(&mut self, w_rad_s: [f64; 3], f_m_s2: [f64; 3], secs: f64, t0_s: f64) -> Vec<ImuSample> {
        let dt = 1.0 / self.preset.rate_hz;
        let (g, a) = (self.preset.gyro, self.preset.accel);
        let n = (secs / dt).round() as usize;
        let phi = [(-dt / g.bias_gm_tau_s).exp(), (-dt / a.bias_gm_tau_s).exp()];
        let mut out = Vec::with_capacity(n);
        for k in 1..=n {
            let mut s = ImuSample { t_s: t0_s + k as f64 * dt, dtheta_rad: [0.0; 3], dvel_m_s: [0.0; 3] };
            for i in 0..6 {
                let (m, p) = if i < 3 { (&g, phi[0]) } else { (&a, phi[1]) };
                self.gm[i] = p * self.gm[i] + m.bias_gm_std * (1.0 - p * p).sqrt() * self.rng.sample();
                let white = m.white_density * dt.sqrt() * self.rng.sample();
                if i < 3 {
                    let t = &self.truth;
                    s.dtheta_rad[i] =
                        ((1.0 + t.gyro_scale[i]) * w_rad_s[i] + t.gyro_bias_rad_s[i] + self.gm[i]) * dt + white;
                } else {
                    let (t, j) = (&self.truth, i - 3);
                    s.dvel_m_s[j] =
                        ((1.0 + t.accel_scale[j]) * f_m_s2[j] + t.accel_bias_m_s2[j] + self.gm[i]) * dt + white;
                }
            }
            out.push(s);
        }
        out
    }

    /// The six static positions: the axis up then down, `secs` each; Earth rate along the
    /// vertical axis at latitude `lat_rad` (the horizontal part is left out).
    pub fn six_position_logs(&mut self, g_m_s2: f64, lat_rad: f64, secs: f64) -> Vec<(Position, Vec<ImuSample>)> {
        let wv = egi_kernels::earth::WGS84_WIE_RAD_S * lat_rad.sin();
        let mut out = Vec::new();
        let mut t0 = 0.0;
        for axis in 0..3 {
            for up in [true, false] {
                let (mut f, mut w) = ([0.0; 3], [0.0; 3]);
                f[axis] = if up { g_m_s2 } else { -g_m_s2 };
                w[axis] = if up { wv } else { -wv };
                out.push((Position { axis, up }, self.log(w, f, secs, t0)));
                t0 += secs + 10.0;
            }
        }
        out
    }

    /// Rate-table runs: for each axis (vertical, pointing up) and each rate, `secs` of data.
    /// Returns (axis, table rate rad/s, Earth-rate component rad/s, log).
    pub fn rate_table_logs(
        &mut self,
        rates_rad_s: &[f64],
        g_m_s2: f64,
        lat_rad: f64,
        secs: f64,
    ) -> Vec<(usize, f64, f64, Vec<ImuSample>)> {
        let wv = egi_kernels::earth::WGS84_WIE_RAD_S * lat_rad.sin();
        let mut out = Vec::new();
        let mut t0 = 0.0;
        for axis in 0..3 {
            for &r in rates_rad_s {
                let (mut f, mut w) = ([0.0; 3], [0.0; 3]);
                f[axis] = g_m_s2;
                w[axis] = r + wv;
                out.push((axis, r, wv, self.log(w, f, secs, t0)));
                t0 += secs + 10.0;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use egi_datasets::presets::{imu_preset, MICRO_G};

    #[allow(clippy::too_many_arguments)]
    fn synth(
        truth_gyro: [f64; 3],
        truth_acc: [f64; 3],
        bg: [f64; 3],
        sg: [f64; 3],
        ba: [f64; 3],
        sa: [f64; 3],
        secs: f64,
        seed: u64,
    ) -> Vec<ImuSample> {
        let p = imu_preset("imu1000-allan").unwrap();
        let dt = 1.0 / p.rate_hz;
        let mut rng = Normal::new(seed);
        let n = (secs / dt) as usize;
        (1..=n)
            .map(|k| {
                let mut s = ImuSample { t_s: k as f64 * dt, dtheta_rad: [0.0; 3], dvel_m_s: [0.0; 3] };
                for i in 0..3 {
                    let wg = rng.sample();
                    let wa = rng.sample();
                    s.dtheta_rad[i] =
                        ((1.0 + sg[i]) * truth_gyro[i] + bg[i]) * dt + p.gyro.white_density * dt.sqrt() * wg;
                    s.dvel_m_s[i] =
                        ((1.0 + sa[i]) * truth_acc[i] + ba[i]) * dt + p.accel.white_density * dt.sqrt() * wa;
                }
                s
            })
            .collect()
    }

    #[test]
    fn six_position_recovers_bias_and_scale() {
        let g = 9.7883;
        let ba = [120.0 * MICRO_G, -80.0 * MICRO_G, 45.0 * MICRO_G];
        let sa = [150e-6, -90e-6, 60e-6];
        let mut logs = Vec::new();
        for ax in 0..3 {
            for up in [true, false] {
                let mut f = [0.0; 3];
                f[ax] = if up { g } else { -g };
                logs.push((
                    Position { axis: ax, up },
                    synth([0.0; 3], f, [0.0; 3], [0.0; 3], ba, sa, 60.0, (ax * 2 + up as usize) as u64),
                ));
            }
        }
        let refs: Vec<(Position, &[ImuSample])> = logs.iter().map(|(p, s)| (*p, s.as_slice())).collect();
        let c = six_position(&refs, g).unwrap();
        for i in 0..3 {
            // 60 s at VRW 5e-5 m/s/√s: mean noise 6.5e-6 m/s² ≈ 0.7 µg, scale noise ≈ 0.5 ppm
            assert!((c.bias_m_s2[i] - ba[i]).abs() < 3.0 * MICRO_G, "bias {i}: {} vs {}", c.bias_m_s2[i], ba[i]);
            assert!((c.scale[i] - sa[i]).abs() < 3e-6, "scale {i}: {} vs {}", c.scale[i], sa[i]);
        }
        // a missing position, a wrong label, a short log
        assert!(matches!(six_position(&refs[..5], g), Err(CalibrationError::MissingPosition { axis: 'z', .. })));
        let mut bad = refs.clone();
        bad[0].0.up = false;
        assert!(matches!(six_position(&bad, g), Err(CalibrationError::WrongOrientation { .. })));
        let mut short = refs.clone();
        short[2].1 = &refs[2].1[..10];
        assert!(matches!(six_position(&short, g), Err(CalibrationError::TooFewSamples { .. })));
        assert!(matches!(Position::parse("x"), Err(CalibrationError::Bad(_))));
        assert_eq!(Position::parse("-y").unwrap(), Position { axis: 1, up: false });
    }

    #[test]
    fn synthetic_preset_logs_calibrate_back() {
        // the ADIS16465 has turn-on biases and scale factors worth finding
        let p = imu_preset("adis16465").unwrap();
        let mut imu = SyntheticImu::new(p, 7);
        let lat = 23.0f64.to_radians();
        let g = egi_kernels::earth::normal_gravity_m_s2(lat, 40.0);
        let logs = imu.six_position_logs(g, lat, 120.0);
        let refs: Vec<(Position, &[ImuSample])> = logs.iter().map(|(p, s)| (*p, s.as_slice())).collect();
        let a = six_position(&refs, g).unwrap();
        let rates: Vec<f64> = [-200.0f64, -50.0, 50.0, 200.0].iter().map(|r| r.to_radians()).collect();
        let runs_data = imu.rate_table_logs(&rates, g, lat, 60.0);
        let runs: Vec<RateRun> = runs_data
            .iter()
            .map(|(ax, r, e, s)| RateRun { axis: *ax, rate_rad_s: *r, earth_rate_rad_s: *e, samples: s })
            .collect();
        let gc = rate_table(&runs).unwrap();
        let t = imu.truth().clone();
        let pa = imu_preset("adis16465").unwrap();
        for i in 0..3 {
            // the in-run (Gauss-Markov) bias is not a constant: allow a few of its σ
            let tol_a = 4.0 * pa.accel.bias_gm_std + 1e-5;
            assert!(
                (a.bias_m_s2[i] - t.accel_bias_m_s2[i]).abs() < tol_a,
                "accel bias {i}: {} vs {}",
                a.bias_m_s2[i],
                t.accel_bias_m_s2[i]
            );
            assert!(
                (a.scale[i] - t.accel_scale[i]).abs() < 1e-4,
                "accel scale {i}: {} vs {}",
                a.scale[i],
                t.accel_scale[i]
            );
            let tol_g = 4.0 * pa.gyro.bias_gm_std + 1e-6;
            assert!(
                (gc.bias_rad_s[i] - t.gyro_bias_rad_s[i]).abs() < tol_g,
                "gyro bias {i}: {} vs {}",
                gc.bias_rad_s[i],
                t.gyro_bias_rad_s[i]
            );
            assert!(
                (gc.scale[i] - t.gyro_scale[i]).abs() < 2e-5,
                "gyro scale {i}: {} vs {}",
                gc.scale[i],
                t.gyro_scale[i]
            );
        }
    }

    #[test]
    fn rate_table_recovers_bias_and_scale() {
        let bg = [0.01f64.to_radians() / 3600.0 * 100.0, -2e-7, 3e-7];
        let sg = [12e-6, -8e-6, 20e-6];
        let earth = 7.292115e-5 * 23.0f64.to_radians().sin();
        let rates_deg: [f64; 4] = [-100.0, -10.0, 10.0, 100.0];
        let mut logs = Vec::new();
        for ax in 0..3 {
            for (k, r) in rates_deg.iter().enumerate() {
                let mut w = [0.0; 3];
                w[ax] = r.to_radians() + earth;
                logs.push((
                    ax,
                    r.to_radians(),
                    synth(w, [0.0, 0.0, -9.79], bg, sg, [0.0; 3], [0.0; 3], 30.0, 100 + (ax * 4 + k) as u64),
                ));
            }
        }
        let runs: Vec<RateRun> = logs
            .iter()
            .map(|(ax, r, s)| RateRun { axis: *ax, rate_rad_s: *r, earth_rate_rad_s: earth, samples: s })
            .collect();
        let c = rate_table(&runs).unwrap();
        for i in 0..3 {
            assert!((c.bias_rad_s[i] - bg[i]).abs() < 5e-8, "bias {i}: {} vs {}", c.bias_rad_s[i], bg[i]);
            assert!((c.scale[i] - sg[i]).abs() < 1e-6, "scale {i}: {} vs {}", c.scale[i], sg[i]);
        }
        // one rate per axis is not enough
        let one: Vec<RateRun> = runs.iter().filter(|r| r.rate_rad_s > 1.0).copied().collect();
        assert!(matches!(rate_table(&one), Err(CalibrationError::TooFewRates { .. })));
    }
}
