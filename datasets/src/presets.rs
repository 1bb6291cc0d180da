//! Sensor presets: every number of every simulated sensor lives in this file.
//!
//! Units at the edges are those of the data sheets (°/h, °/√h, µg, m/s/√h, ppm); the
//! constructors convert to SI (rad/s, rad/√s, m/s², m/s/√s, dimensionless) once.
//!
//! ## Bias instability ↔ Gauss-Markov σ (the mapping used throughout)
//! Data sheets and the paper quote the *bias-instability coefficient* B of IEEE Std 952
//! (flicker noise): its Allan deviation is flat at σ_A = √(2 ln 2 / π)·B = 0.664·B. We simulate
//! the in-run bias as a first-order Gauss-Markov process (σ_gm, τ_c), whose Allan deviation has a
//! single hump of height 0.6174·σ_gm at τ ≈ 1.89·τ_c (the maximum of its closed form, checked in
//! `sim::allan` tests).
//! We pick σ_gm so that the hump's top equals the flicker floor, 0.664·B:
//!
//! σ_gm = 0.664·B / 0.6174 = 1.0755·B
//!
//! so that reading the simulated data's Allan floor and dividing by 0.664 (what a calibration
//! would do) returns B. Where a source gives the Gauss-Markov σ directly (KF-GINS's `gbstd`,
//! `abstd`) it is used as σ_gm unchanged.

use egi_kernels::ImuNoise;
use serde::{Deserialize, Serialize};

use egi_kernels::earth::G0_M_S2;
use egi_kernels::params::{DEG, HOUR_S, PPM};

/// √(2 ln 2 / π): Allan-deviation floor of flicker noise per unit bias-instability coefficient.
pub const FLICKER_FLOOR_FACTOR: f64 = 0.664;
/// Peak of the Allan deviation of a first-order Gauss-Markov process per unit σ.
pub const GM_ALLAN_PEAK_FACTOR: f64 = 0.6174;
/// The Allan-deviation peak of a first-order Gauss-Markov process lies at τ ≈ 1.89·τ_c.
pub const GM_ALLAN_PEAK_TAU_FACTOR: f64 = 1.89;
/// 1 µg in m/s².
pub const MICRO_G: f64 = 1e-6 * G0_M_S2;
/// The random-walk time T with which the filter reads a data sheet's bias bound that comes
/// without an in-run figure (the IMU1000's 1000 µg): the bias may move by its bound within
/// T/2 ≈ 14 h. Measured against 10⁶ s, 10⁷ s and a random constant in BENCHMARKS.md.
pub const DATA_SHEET_BIAS_WALK_TIME_S: f64 = 1e5;

/// Gauss-Markov σ from a bias-instability coefficient B (see the module documentation).
pub fn gm_sigma_from_bias_instability(b: f64) -> f64 {
    b * FLICKER_FLOOR_FACTOR / GM_ALLAN_PEAK_FACTOR
}

/// Error model of one sensor triad (three gyros or three accelerometers), SI units.
/// Rates and accelerations: rad/s or m/s²; white noise densities: rad/√s or m/s/√s.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TriadModel {
    /// White noise density (ARW in rad/√s, or VRW in m/s/√s).
    pub white_density: f64,
    /// In-run bias: first-order Gauss-Markov σ (rad/s or m/s²) ...
    pub bias_gm_std: f64,
    /// ... and its correlation time, s.
    pub bias_gm_tau_s: f64,
    /// Turn-on bias σ (constant for the run), rad/s or m/s². Zero where the data sheet gives none.
    pub bias_turn_on_std: f64,
    /// How the filter reads a turn-on bias that comes without an in-run figure (0: as the rest,
    /// one Gauss-Markov state of σ = √(σ_gm² + σ_turn-on²)): a random walk whose initial σ is
    /// the turn-on σ and whose density is q = 2σ²/T for this T, s, so that the filter allows
    /// the bias to move by its whole bound within T/2. Absent in drives written before it
    /// existed: 0.
    #[serde(default)]
    pub bias_filter_walk_time_s: f64,
    /// Scale-factor error (dimensionless): constant turn-on part σ ...
    pub scale_turn_on_std: f64,
    /// ... plus a Gauss-Markov part (σ, correlation time s).
    pub scale_gm_std: f64,
    pub scale_gm_tau_s: f64,
    /// Axis misalignment σ per off-diagonal element, rad (not estimated by the filter).
    pub misalignment_std_rad: f64,
    /// Output quantum of the increment (rad or m/s); 0 = none. Applied to the running sum, so
    /// quantization never accumulates.
    pub quantum: f64,
}

/// A complete IMU preset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImuPreset {
    pub name: String,
    pub description: String,
    pub rate_hz: f64,
    pub gyro: TriadModel,
    pub accel: TriadModel,
    /// Where the numbers come from.
    pub source: String,
}

impl ImuPreset {
    /// The same IMU with its white noise densities and bias Gauss-Markov σ multiplied by `k`
    /// (gyro and accelerometer alike); scale factors, turn-on biases and quantisation unchanged.
    pub fn with_noise_scale(mut self, k: f64) -> ImuPreset {
        for t in [&mut self.gyro, &mut self.accel] {
            t.white_density *= k;
            t.bias_gm_std *= k;
        }
        self.source = format!("{} with white noise and bias Gauss-Markov sigma times {k}", self.source);
        self
    }

    /// The noise model the filter should use for this IMU (the "oracle").
    /// Bias and scale σ = √(σ_gm² + σ_turn-on²) (the filter models both as one Gauss-Markov
    /// state), correlation times those of the Gauss-Markov parts.
    /// A triad with `bias_filter_walk_time_s` > 0 gets a random-walk bias instead (σ its
    /// turn-on σ, `corr_time_s` = −T: see [`TriadModel::bias_filter_walk_time_s`]).
    pub fn oracle_noise(&self) -> ImuNoise {
        let b = |t: &TriadModel| (t.bias_gm_std.powi(2) + t.bias_turn_on_std.powi(2)).sqrt();
        let bias_corr = |t: &TriadModel| {
            if t.bias_filter_walk_time_s > 0.0 {
                -t.bias_filter_walk_time_s
            } else {
                t.bias_gm_tau_s
            }
        };
        let s = |t: &TriadModel| (t.scale_gm_std.powi(2) + t.scale_turn_on_std.powi(2)).sqrt();
        ImuNoise {
            arw_rad_sqrt_s: [self.gyro.white_density; 3],
            vrw_m_s_sqrt_s: [self.accel.white_density; 3],
            gyro_bias_std_rad_s: [b(&self.gyro); 3],
            accel_bias_std_m_s2: [b(&self.accel); 3],
            gyro_scale_std: [s(&self.gyro); 3],
            accel_scale_std: [s(&self.accel); 3],
            corr_time_s: [
                bias_corr(&self.gyro),
                bias_corr(&self.accel),
                self.gyro.scale_gm_tau_s,
                self.accel.scale_gm_tau_s,
            ],
        }
    }

    /// Same preset without any error (exact increments), for round-trip checks.
    pub fn error_free(&self) -> ImuPreset {
        let z = TriadModel {
            white_density: 0.0,
            bias_gm_std: 0.0,
            bias_gm_tau_s: self.gyro.bias_gm_tau_s,
            bias_turn_on_std: 0.0,
            bias_filter_walk_time_s: 0.0,
            scale_turn_on_std: 0.0,
            scale_gm_std: 0.0,
            scale_gm_tau_s: self.gyro.scale_gm_tau_s,
            misalignment_std_rad: 0.0,
            quantum: 0.0,
        };
        ImuPreset {
            name: format!("{}-error-free", self.name),
            description: format!("{} without errors", self.description),
            rate_hz: self.rate_hz,
            gyro: z,
            accel: TriadModel {
                bias_gm_tau_s: self.accel.bias_gm_tau_s,
                scale_gm_tau_s: self.accel.scale_gm_tau_s,
                ..z
            },
            source: self.source.clone(),
        }
    }
}

/// Names of the IMU presets.
pub const IMU_PRESETS: [&str; 7] =
    ["imu1000-spec", "imu1000-allan", "imar-rqh", "leador-a15", "leador-a15-x4", "adis16465", "perfect"];

fn deg_h(x: f64) -> f64 {
    x * DEG / HOUR_S
}
fn deg_sqrt_h(x: f64) -> f64 {
    x * DEG / 60.0
}
fn m_s_sqrt_h(x: f64) -> f64 {
    x / 60.0
}

/// Look up an IMU preset by name.
pub fn imu_preset(name: &str) -> Option<ImuPreset> {
    let p = match name {
        // Paper Table 2, "Specifications (IMU1000)". The accelerometer "bias instability" of
        // 1000 µg is read as the bias's bound, not as an in-run (Allan) floor: it is 800× the
        // 1.2 µg the paper's own Allan test measures, and a navigation-grade accelerometer
        // with 1 mg of in-run instability would not be one. So it is simulated as a turn-on
        // bias (constant for the run), and the filter reads it as a random walk that starts at
        // 1 mg and may move by that bound within half a day (T = 10⁵ s: q = 2σ²/T). With the
        // earlier reading (in-run Gauss-Markov, σ 1.0755 mg, an assumed τ of 100 s) the filter
        // let the bias estimate that absorbed the alignment's tilt decay in every GNSS outage:
        // 3 of 10 tunnel seeds within the paper's 4.3 m, against 10 of 10 with this one
        // (BENCHMARKS.md, "the data sheet's accelerometer bias").
        "imu1000-spec" => ImuPreset {
            name: name.into(),
            description: "IMU1000, data-sheet values (paper Table 2, specifications)".into(),
            rate_hz: 200.0,
            gyro: TriadModel {
                white_density: deg_sqrt_h(0.0007),
                bias_gm_std: gm_sigma_from_bias_instability(deg_h(0.005)),
                bias_gm_tau_s: 1000.0,
                bias_turn_on_std: 0.0,
                bias_filter_walk_time_s: 0.0,
                scale_turn_on_std: 10.0 * PPM,
                scale_gm_std: 0.0,
                scale_gm_tau_s: 4.0 * HOUR_S,
                misalignment_std_rad: 10e-6,
                quantum: 1e-9,
            },
            accel: TriadModel {
                white_density: m_s_sqrt_h(0.009),
                bias_gm_std: 0.0,
                bias_gm_tau_s: 100.0,
                bias_turn_on_std: 1000.0 * MICRO_G,
                bias_filter_walk_time_s: DATA_SHEET_BIAS_WALK_TIME_S,
                scale_turn_on_std: 100.0 * PPM,
                scale_gm_std: 0.0,
                scale_gm_tau_s: 4.0 * HOUR_S,
                misalignment_std_rad: 10e-6,
                quantum: 1e-7,
            },
            source: "Huang et al., EGI-1000 paper, Table 2 (specifications); scale, misalignment, \
                     quantum and correlation times assumed"
                .into(),
        },
        // Paper Table 2, "Allan variance (EGI-1000)".
        "imu1000-allan" => ImuPreset {
            name: name.into(),
            description: "IMU1000, Allan-variance values measured on EGI-1000 (paper Table 2)".into(),
            rate_hz: 200.0,
            gyro: TriadModel {
                white_density: deg_sqrt_h(0.0005),
                bias_gm_std: gm_sigma_from_bias_instability(deg_h(0.0015)),
                bias_gm_tau_s: 1000.0,
                bias_turn_on_std: 0.0,
                bias_filter_walk_time_s: 0.0,
                scale_turn_on_std: 10.0 * PPM,
                scale_gm_std: 0.0,
                scale_gm_tau_s: 4.0 * HOUR_S,
                misalignment_std_rad: 10e-6,
                quantum: 1e-9,
            },
            accel: TriadModel {
                white_density: m_s_sqrt_h(0.003),
                bias_gm_std: gm_sigma_from_bias_instability(1.211 * MICRO_G),
                bias_gm_tau_s: 100.0,
                bias_turn_on_std: 0.0,
                bias_filter_walk_time_s: 0.0,
                scale_turn_on_std: 100.0 * PPM,
                scale_gm_std: 0.0,
                scale_gm_tau_s: 4.0 * HOUR_S,
                misalignment_std_rad: 10e-6,
                quantum: 1e-7,
            },
            source: "Huang et al., EGI-1000 paper, Table 2 (Allan variance); scale, misalignment, \
                     quantum and correlation times assumed"
                .into(),
        },
        // Paper Table 3 (the reference IMU). VRW is given as 8 µg/√Hz = 8 µg·√s.
        "imar-rqh" => ImuPreset {
            name: name.into(),
            description: "iMAR iNAV-RQH-10018 reference IMU (paper Table 3)".into(),
            rate_hz: 250.0,
            gyro: TriadModel {
                white_density: deg_sqrt_h(0.0015),
                bias_gm_std: gm_sigma_from_bias_instability(deg_h(0.002)),
                bias_gm_tau_s: 3600.0,
                bias_turn_on_std: 0.0,
                bias_filter_walk_time_s: 0.0,
                scale_turn_on_std: 5.0 * PPM,
                scale_gm_std: 0.0,
                scale_gm_tau_s: 4.0 * HOUR_S,
                misalignment_std_rad: 5e-6,
                quantum: 1e-9,
            },
            accel: TriadModel {
                white_density: 8.0 * MICRO_G,
                bias_gm_std: gm_sigma_from_bias_instability(10.0 * MICRO_G),
                bias_gm_tau_s: 600.0,
                bias_turn_on_std: 0.0,
                bias_filter_walk_time_s: 0.0,
                scale_turn_on_std: 50.0 * PPM,
                scale_gm_std: 0.0,
                scale_gm_tau_s: 4.0 * HOUR_S,
                misalignment_std_rad: 5e-6,
                quantum: 1e-7,
            },
            source: "Huang et al., EGI-1000 paper, Table 3; rate, scale, misalignment, quantum and \
                     correlation times assumed"
                .into(),
        },
        // KF-GINS demo configuration (kf-gins.yaml): exactly the filter's model, nothing else
        // (no misalignment, no quantization), so that KF-GINS's own noise values are the oracle.
        "leador-a15" => {
            let n = ImuNoise::kf_gins_demo();
            ImuPreset {
                name: name.into(),
                description: "Leador-A15 navigation grade (KF-GINS demo noise values)".into(),
                rate_hz: 200.0,
                gyro: TriadModel {
                    white_density: n.arw_rad_sqrt_s[0],
                    bias_gm_std: n.gyro_bias_std_rad_s[0],
                    bias_gm_tau_s: n.corr_time_s[0],
                    bias_turn_on_std: 0.0,
                    bias_filter_walk_time_s: 0.0,
                    scale_turn_on_std: 0.0,
                    scale_gm_std: n.gyro_scale_std[0],
                    scale_gm_tau_s: n.corr_time_s[2],
                    misalignment_std_rad: 0.0,
                    quantum: 0.0,
                },
                accel: TriadModel {
                    white_density: n.vrw_m_s_sqrt_s[0],
                    bias_gm_std: n.accel_bias_std_m_s2[0],
                    bias_gm_tau_s: n.corr_time_s[1],
                    bias_turn_on_std: 0.0,
                    bias_filter_walk_time_s: 0.0,
                    scale_turn_on_std: 0.0,
                    scale_gm_std: n.accel_scale_std[0],
                    scale_gm_tau_s: n.corr_time_s[3],
                    misalignment_std_rad: 0.0,
                    quantum: 0.0,
                },
                source: "KF-GINS dataset/kf-gins.yaml: arw 0.003 deg/sqrt(h), vrw 0.03 m/s/sqrt(h), \
                         gbstd 0.027 deg/h, abstd 15 mGal, gsstd/asstd 300 ppm, corrtime 4 h \
                         (used as Gauss-Markov sigma directly)"
                    .into(),
            }
        }
        // The KF-GINS demo IMU with four times its stated noise and bias instability: a drive
        // whose true errors are unlike the demo YAML's, for tuning experiments (issue 7).
        "leador-a15-x4" => {
            let mut p = imu_preset("leador-a15")?.with_noise_scale(4.0);
            p.name = name.into();
            p.description = "Leador-A15 with 4x the KF-GINS demo noise and bias (tuning experiments)".into();
            p
        }
        // Analog Devices ADIS16465-1 data sheet (typical): gyro in-run bias stability 2 °/h,
        // ARW 0.15 °/√h, ±0.05° axis-to-axis misalignment; accelerometer in-run bias stability
        // 3.6 µg, VRW 0.012 m/s/√h. Turn-on biases (bias repeatability) and scale errors are
        // assumed round values of the same order as the data sheet's.
        "adis16465" => ImuPreset {
            name: name.into(),
            description: "Analog Devices ADIS16465-1 industrial MEMS IMU".into(),
            rate_hz: 200.0,
            gyro: TriadModel {
                white_density: deg_sqrt_h(0.15),
                bias_gm_std: gm_sigma_from_bias_instability(deg_h(2.0)),
                bias_gm_tau_s: 100.0,
                bias_turn_on_std: 0.005 * DEG,
                bias_filter_walk_time_s: 0.0,
                scale_turn_on_std: 1000.0 * PPM,
                scale_gm_std: 0.0,
                scale_gm_tau_s: 4.0 * HOUR_S,
                misalignment_std_rad: 0.05 * DEG / 3.0,
                quantum: 0.0,
            },
            accel: TriadModel {
                white_density: m_s_sqrt_h(0.012),
                bias_gm_std: gm_sigma_from_bias_instability(3.6 * MICRO_G),
                bias_gm_tau_s: 100.0,
                bias_turn_on_std: 2000.0 * MICRO_G,
                bias_filter_walk_time_s: 0.0,
                scale_turn_on_std: 1000.0 * PPM,
                scale_gm_std: 0.0,
                scale_gm_tau_s: 4.0 * HOUR_S,
                misalignment_std_rad: 0.05 * DEG / 3.0,
                quantum: 0.0,
            },
            source: "ADIS16465 data sheet (typical values, -1 model); turn-on bias 0.005 deg/s and \
                     2 mg, scale 1000 ppm, correlation times 100 s assumed"
                .into(),
        },
        // An error-free IMU (exact increments).
        "perfect" => {
            let mut p = imu_preset("imu1000-allan")?.error_free();
            p.name = name.into();
            p.description = "error-free increments".into();
            p
        }
        _ => return None,
    };
    Some(p)
}

/// GNSS receiver model of one environment (reported σ and the real error).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GnssEnvModel {
    /// Markov chain of the solution type: probability per epoch of leaving each state
    /// [fixed→float, float→fixed, float→single, single→float].
    pub p_fixed_to_float: f64,
    pub p_float_to_fixed: f64,
    pub p_float_to_single: f64,
    pub p_single_to_float: f64,
    /// Reported σ (horizontal, vertical) per solution type [fixed, float, single], m.
    pub reported_std_h_m: [f64; 3],
    pub reported_std_v_m: [f64; 3],
    /// Relative spread of the reported σ (log-normal, slowly varying), dimensionless.
    pub reported_std_spread: f64,
    /// True error = reported σ × unit white noise × `white_scale` + multipath.
    pub white_scale: f64,
    /// Multipath: Gauss-Markov σ (horizontal, vertical) per solution type, m, and τ, s.
    pub multipath_std_h_m: [f64; 3],
    pub multipath_std_v_m: [f64; 3],
    pub multipath_tau_s: f64,
    /// Probability per epoch that a fixed solution starts a wrong fix (wrong integer ambiguity:
    /// a constant offset of σ `wrong_fix_std_m` per axis for a mean duration of
    /// `wrong_fix_mean_duration_s`) while still reporting fixed with a small σ.
    pub p_wrong_fix: f64,
    pub wrong_fix_std_m: f64,
    pub wrong_fix_mean_duration_s: f64,
    /// Probability per epoch of an outlier (isolated jump of σ `outlier_std_m` per axis).
    pub p_outlier: f64,
    pub outlier_std_m: f64,
    /// Probability per epoch that a fix is missing (short dropout).
    pub p_missing: f64,
}

/// Names of the GNSS environments.
pub const GNSS_ENVS: [&str; 4] = ["open-sky", "open-sky-noisy", "urban", "tunnel"];

/// NovAtel OEM7720 models per environment. "tunnel" has no fixes at all (and no PPS).
pub fn gnss_env_model(env: &str) -> Option<GnssEnvModel> {
    Some(match env {
        // RTK fixed throughout (float/single only while reacquiring after an outage), reported σ
        // honest (error ≈ reported σ, white).
        "open-sky" => GnssEnvModel {
            p_fixed_to_float: 0.0,
            p_float_to_fixed: 0.2,
            p_float_to_single: 0.0,
            p_single_to_float: 0.5,
            reported_std_h_m: [0.010, 0.10, 1.2],
            reported_std_v_m: [0.020, 0.20, 2.5],
            reported_std_spread: 0.15,
            white_scale: 1.0,
            multipath_std_h_m: [0.0, 0.0, 0.0],
            multipath_std_v_m: [0.0, 0.0, 0.0],
            multipath_tau_s: 30.0,
            p_wrong_fix: 0.0,
            wrong_fix_std_m: 0.0,
            wrong_fix_mean_duration_s: 1.0,
            p_outlier: 0.0,
            outlier_std_m: 0.0,
            p_missing: 0.0,
        },
        // Open sky with a receiver whose reported σ is too optimistic: RTK fixed, white errors
        // 3× the reported σ, no multipath (the "GNSS noise above the reported σ" that a tuned
        // GNSS scale can absorb, unlike multipath).
        "open-sky-noisy" => GnssEnvModel {
            p_fixed_to_float: 0.0,
            p_float_to_fixed: 0.2,
            p_float_to_single: 0.0,
            p_single_to_float: 0.5,
            reported_std_h_m: [0.010, 0.10, 1.2],
            reported_std_v_m: [0.020, 0.20, 2.5],
            reported_std_spread: 0.15,
            white_scale: 3.0,
            multipath_std_h_m: [0.0, 0.0, 0.0],
            multipath_std_v_m: [0.0, 0.0, 0.0],
            multipath_tau_s: 30.0,
            p_wrong_fix: 0.0,
            wrong_fix_std_m: 0.0,
            wrong_fix_mean_duration_s: 1.0,
            p_outlier: 0.0,
            outlier_std_m: 0.0,
            p_missing: 0.0,
        },
        // Urban canyon (paper §4.2): float/fixed switching, multipath larger than the reported σ,
        // wrong fixes, outliers, short dropouts.
        "urban" => GnssEnvModel {
            p_fixed_to_float: 0.02,
            p_float_to_fixed: 0.05,
            p_float_to_single: 0.01,
            p_single_to_float: 0.1,
            reported_std_h_m: [0.02, 0.25, 2.0],
            reported_std_v_m: [0.04, 0.45, 4.0],
            reported_std_spread: 0.25,
            white_scale: 1.0,
            multipath_std_h_m: [0.06, 0.45, 3.0],
            multipath_std_v_m: [0.10, 0.8, 5.0],
            multipath_tau_s: 20.0,
            p_wrong_fix: 0.005,
            wrong_fix_std_m: 0.5,
            wrong_fix_mean_duration_s: 30.0,
            p_outlier: 0.005,
            outlier_std_m: 3.0,
            p_missing: 0.02,
        },
        "tunnel" => GnssEnvModel {
            p_fixed_to_float: 0.0,
            p_float_to_fixed: 0.0,
            p_float_to_single: 0.0,
            p_single_to_float: 0.0,
            reported_std_h_m: [0.0; 3],
            reported_std_v_m: [0.0; 3],
            reported_std_spread: 0.0,
            white_scale: 0.0,
            multipath_std_h_m: [0.0; 3],
            multipath_std_v_m: [0.0; 3],
            multipath_tau_s: 1.0,
            p_wrong_fix: 0.0,
            wrong_fix_std_m: 0.0,
            wrong_fix_mean_duration_s: 1.0,
            p_outlier: 0.0,
            outlier_std_m: 0.0,
            p_missing: 1.0,
        },
        _ => return None,
    })
}

/// RTC / MCU time-stamping model (paper §2.1). All times in s, drift in ppm.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TimingModel {
    /// Constant MCU stamping latency: stamped = RTC(true) + delay.
    pub imu_delay_s: f64,
    /// White jitter σ of each stamp, s.
    pub jitter_std_s: f64,
    /// RTC (EPSON RX8900SA, TCXO) frequency error while free-running, ppm.
    pub rtc_drift_ppm: f64,
    /// Probability per sample that the MCU drops it / sends it twice.
    pub p_drop: f64,
    pub p_duplicate: f64,
    /// IMU oscillator frequency error (the true sample period is (1 + ppm·1e-6)/rate), ppm.
    pub imu_clock_ppm: f64,
}

impl TimingModel {
    /// The EGI-1000 chain: RX8900SA RTC (±3.4 ppm class), 20 µs jitter, rare drops/duplicates.
    pub fn egi1000(imu_delay_s: f64) -> Self {
        TimingModel {
            imu_delay_s,
            jitter_std_s: 20e-6,
            rtc_drift_ppm: 3.0,
            p_drop: 1e-5,
            p_duplicate: 1e-5,
            imu_clock_ppm: 0.0,
        }
    }
    /// Perfect stamping (true times).
    pub fn ideal() -> Self {
        TimingModel {
            imu_delay_s: 0.0,
            jitter_std_s: 0.0,
            rtc_drift_ppm: 0.0,
            p_drop: 0.0,
            p_duplicate: 0.0,
            imu_clock_ppm: 0.0,
        }
    }
}

/// Names of the vehicle vibration presets (scenario key `vibration`).
pub const VIBRATION_PRESETS: [&str; 2] = ["none", "car"];

/// A vehicle's vibration on its IMU by preset name (`none`: no vibration; docs/simulator.md,
/// "Vehicle vibration", says where the numbers come from).
pub fn vibration_preset(name: &str) -> Option<crate::sim::vibration::VibrationModel> {
    match name {
        "none" => None,
        // Driving: measured on the shared highway car above 5 Hz (comma2k19, 8-20 m/s; tests/
        // tests/vibration_recorded.rs recomputes it): the wheel-hop band, without the body's
        // 1-3 Hz motion on its suspension. Idle: not in any shared recording (no car
        // there stands with its engine on): the specific force set above the default static
        // threshold (0.05 m/s²) as the real car of issue 25 showed, at a four-cylinder engine's
        // idle firing frequency (750 rpm: 25 Hz); the angular rate kept small (its angle, σ/ω ≈
        // 0.0006°, is what a static start's gyrocompassing averages out).
        "car" => Some(VIBRATION_CAR),
        _ => None,
    }
}

/// The `car` preset.
pub const VIBRATION_CAR: crate::sim::vibration::VibrationModel = crate::sim::vibration::VibrationModel {
    idle_accel_std_m_s2: [0.04, 0.04, 0.08],
    idle_gyro_std_rad_s: [0.1 * DEG, 0.1 * DEG, 0.05 * DEG],
    idle_freq_hz: 25.0,
    drive_accel_std_m_s2: [0.37, 0.31, 0.41],
    drive_gyro_std_rad_s: [0.34 * DEG, 0.56 * DEG, 0.13 * DEG],
    drive_accel_freq_hz: 11.4,
    drive_gyro_freq_hz: 11.4,
    drive_ref_speed_m_s: 8.0,
    damping: 0.3,
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_exists_and_maps_to_finite_filter_noise() {
        for name in IMU_PRESETS {
            let p = imu_preset(name).unwrap_or_else(|| panic!("preset {name}"));
            let n = p.oracle_noise();
            let all: Vec<f64> =
                [n.arw_rad_sqrt_s, n.vrw_m_s_sqrt_s, n.gyro_bias_std_rad_s, n.accel_bias_std_m_s2].concat();
            assert!(all.iter().all(|x| x.is_finite() && *x >= 0.0), "{name}: {n:?}");
            // positive: a Gauss-Markov time; negative: a random walk's T (never 0)
            assert!(n.corr_time_s.iter().all(|t| t.is_finite() && *t != 0.0), "{name}");
        }
        assert!(imu_preset("nope").is_none());
    }

    #[test]
    fn the_data_sheet_accel_bias_is_a_bound_the_filter_reads_as_a_slow_walk() {
        let p = imu_preset("imu1000-spec").unwrap();
        // simulated as a turn-on bias of 1 mg, no in-run part
        assert!((p.accel.bias_turn_on_std / (1000.0 * MICRO_G) - 1.0).abs() < 1e-12);
        assert_eq!(p.accel.bias_gm_std, 0.0);
        let n = p.oracle_noise();
        // the filter: a random walk (negative T) from σ 1 mg, q = 2σ²/T
        assert!(n.is_random_walk(egi_kernels::params::ACCEL_BIAS));
        assert_eq!(n.corr_time_s[egi_kernels::params::ACCEL_BIAS], -DATA_SHEET_BIAS_WALK_TIME_S);
        assert!((n.accel_bias_std_m_s2[0] / (1000.0 * MICRO_G) - 1.0).abs() < 1e-12);
        // the gyro keeps its Gauss-Markov reading, and so does every preset without a bound
        assert!(!n.is_random_walk(egi_kernels::params::GYRO_BIAS));
        for name in IMU_PRESETS.iter().filter(|n| **n != "imu1000-spec") {
            let o = imu_preset(name).unwrap().oracle_noise();
            assert!(o.corr_time_s.iter().all(|t| *t > 0.0), "{name}: {:?}", o.corr_time_s);
        }
    }

    #[test]
    fn table_values_convert_to_si() {
        let p = imu_preset("imu1000-allan").unwrap();
        // 0.0005 °/√h = 0.0005·π/180/60 rad/√s
        assert!((p.gyro.white_density - 1.454441e-7).abs() < 1e-12);
        // 0.003 m/s/√h = 5e-5 m/s/√s
        assert!((p.accel.white_density - 5e-5).abs() < 1e-15);
        let l = imu_preset("leador-a15").unwrap().oracle_noise();
        assert_eq!(l, ImuNoise::kf_gins_demo());
    }
}
