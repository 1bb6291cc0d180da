//! The drive simulator: truth trajectory (scripted or from a recorded track), inverse
//! mechanization into exact increments, IMU/GNSS/time-stamp error models, scenario presets.
//!
//! Entry point: [`simulate`] with a [`SimSpec`] (usually `SimSpec::preset("default")`).
//! Every random draw comes from ChaCha20 streams derived from the seed, so a (spec, seed)
//! reproduces the drive bit for bit on any machine.

pub mod allan;
pub mod bspline;
pub mod gnss;
pub mod imu_model;
pub mod inverse;
pub mod jet;
pub mod path;
pub mod timing;
pub mod trajectory;
pub mod vibration;

use std::path::{Path, PathBuf};

use rand::SeedableRng;
use rand_chacha::ChaCha20Rng;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use egi_kernels::{GnssFix, ImuSample};

use crate::drive::{Drive, DriveMeta, ReferenceImu};
use crate::presets::{self, ImuPreset, TimingModel};

pub use gnss::EnvInterval;
pub use imu_model::ImuErrorsDrawn;
pub use path::{Segment, StartPose};
pub use trajectory::{KinState, Trajectory};

#[derive(Debug, Error)]
pub enum SimError {
    #[error("unknown scenario {0:?} (built-in: {list})", list = SCENARIOS.join(", "))]
    UnknownScenario(String),
    #[error("unknown IMU preset {0:?} (known: {list})", list = presets::IMU_PRESETS.join(", "))]
    UnknownImu(String),
    #[error("{file}: {msg}")]
    ScenarioFile { file: String, msg: String },
    #[error("scenario script, segment {segment}: {msg}")]
    Script { segment: usize, msg: String },
    #[error("{file}:{line}: {msg}")]
    Track { file: String, line: usize, msg: String },
    #[error("trajectory fit: {0}")]
    Fit(String),
    #[error("{file}: {source}")]
    Io { file: String, source: std::io::Error },
    #[error("invalid simulation spec: {0}")]
    Spec(String),
}

/// Built-in scenarios (files in `datasets/scenarios/`).
pub const SCENARIOS: [&str; 8] =
    ["default", "open-sky", "urban", "tunnel", "tunnel-stop", "kf-gins-track", "kf-gins-track-hard", "static"];

fn builtin_scenario_text(name: &str) -> Option<&'static str> {
    Some(match name {
        "default" => include_str!("../../scenarios/default.toml"),
        "open-sky" => include_str!("../../scenarios/open-sky.toml"),
        "urban" => include_str!("../../scenarios/urban.toml"),
        "tunnel" => include_str!("../../scenarios/tunnel.toml"),
        "tunnel-stop" => include_str!("../../scenarios/tunnel-stop.toml"),
        "kf-gins-track" => include_str!("../../scenarios/kf-gins-track.toml"),
        "kf-gins-track-hard" => include_str!("../../scenarios/kf-gins-track-hard.toml"),
        "static" => include_str!("../../scenarios/static.toml"),
        _ => return None,
    })
}

fn default_rate() -> f64 {
    200.0
}
fn default_roll_gain() -> f64 {
    -0.08
}
fn default_env() -> String {
    "open-sky".into()
}

/// Time-stamping section of a scenario file (defaults: the EGI-1000 chain).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimingSection {
    #[serde(default = "d_jitter")]
    pub jitter_us: f64,
    #[serde(default = "d_drift")]
    pub rtc_drift_ppm: f64,
    #[serde(default = "d_p")]
    pub p_drop: f64,
    #[serde(default = "d_p")]
    pub p_duplicate: f64,
    #[serde(default)]
    pub imu_clock_ppm: f64,
}
fn d_jitter() -> f64 {
    20.0
}
fn d_drift() -> f64 {
    3.0
}
fn d_p() -> f64 {
    1e-5
}

/// A recorded track as the trajectory source.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackSection {
    /// KF-GINS 7-column GNSS text; relative paths are relative to the workspace root.
    pub file: String,
    #[serde(default = "d_knot")]
    pub knot_step_s: f64,
    #[serde(default = "d_lambda")]
    pub pos_lambda: f64,
}
fn d_knot() -> f64 {
    1.0
}
fn d_lambda() -> f64 {
    0.05
}

/// A scenario file (`datasets/scenarios/*.toml`); see docs/simulator.md.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub seed: u64,
    pub imu: String,
    #[serde(default = "default_rate")]
    pub imu_rate_hz: f64,
    #[serde(default)]
    pub imu_delay_ms: f64,
    /// Multiplies the IMU preset's white noise densities and bias Gauss-Markov σ (absent: 1).
    #[serde(default)]
    pub imu_noise_scale: Option<f64>,
    /// Replaces every GNSS environment's white-error scale (error = scale × reported σ; absent:
    /// the environment's own, 1 for open sky).
    #[serde(default)]
    pub gnss_white_scale: Option<f64>,
    /// Vehicle vibration on the IMU: a preset of `presets::VIBRATION_PRESETS` ("car" for the
    /// car drives; absent or "none": no vibration). docs/simulator.md, "Vehicle vibration".
    #[serde(default)]
    pub vibration: Option<String>,
    /// Reference IMU preset ("" or absent: none) and its rate.
    #[serde(default)]
    pub reference_imu: Option<String>,
    #[serde(default)]
    pub reference_rate_hz: Option<f64>,
    /// GNSS environment at the start ("open-sky", "urban", "tunnel").
    #[serde(default = "default_env")]
    pub gnss_env: String,
    #[serde(default)]
    pub lever_arm_body_m: [f64; 3],
    /// φ = atan(k·a_lat/g): negative = the body leans out of the turn, as a car does.
    #[serde(default = "default_roll_gain")]
    pub roll_gain: f64,
    /// IMU mounting in the vehicle: vehicle_from_body roll, pitch, yaw, degrees (NHC holds in
    /// the vehicle frame, not in the IMU's).
    #[serde(default)]
    pub mount_rpy_deg: [f64; 3],
    #[serde(default)]
    pub timing: Option<TimingSection>,
    /// Scripted drive: start pose and segments ...
    #[serde(default)]
    pub start: Option<StartPose>,
    #[serde(default)]
    pub segment: Vec<Segment>,
    /// ... or a recorded track.
    #[serde(default)]
    pub track: Option<TrackSection>,
}

impl Scenario {
    pub fn parse(text: &str, file: &str) -> Result<Scenario, SimError> {
        toml::from_str(text).map_err(|e| SimError::ScenarioFile { file: file.into(), msg: e.to_string() })
    }
    /// A built-in name or a path to a TOML file.
    pub fn load(name_or_path: &str) -> Result<Scenario, SimError> {
        if let Some(t) = builtin_scenario_text(name_or_path) {
            return Scenario::parse(t, &format!("scenarios/{name_or_path}.toml"));
        }
        if name_or_path.ends_with(".toml") || Path::new(name_or_path).exists() {
            let text = std::fs::read_to_string(name_or_path)
                .map_err(|e| SimError::Io { file: name_or_path.into(), source: e })?;
            return Scenario::parse(&text, name_or_path);
        }
        Err(SimError::UnknownScenario(name_or_path.into()))
    }
}

/// What to simulate. `SimSpec::preset(name)` takes everything from the scenario; the
/// `Option` fields override it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimSpec {
    /// Built-in scenario name or path to a scenario TOML.
    pub scenario: String,
    pub imu_preset: Option<String>,
    pub imu_delay_s: Option<f64>,
    pub seed: Option<u64>,
    /// Shorten the drive to this many seconds; for `static`, its length.
    pub duration_override_s: Option<f64>,
    pub imu_rate_hz: Option<f64>,
    /// `Some("")` = no reference IMU.
    pub reference_imu: Option<String>,
    pub timing: Option<TimingModel>,
    /// Track file override for track scenarios.
    pub track_file: Option<PathBuf>,
    /// Vibration preset instead of the scenario's (`Some("none")`: switched off).
    #[serde(default)]
    pub vibration: Option<String>,
    /// Exact increments (no IMU errors, ideal stamps, no vibration) — for round-trip checks.
    pub error_free_imu: bool,
    /// Quadrature panels per IMU interval (4 sub-steps each, Boole's rule).
    pub quadrature_panels: usize,
}

impl SimSpec {
    pub fn preset(name: &str) -> SimSpec {
        SimSpec {
            scenario: name.into(),
            imu_preset: None,
            imu_delay_s: None,
            seed: None,
            duration_override_s: None,
            imu_rate_hz: None,
            reference_imu: None,
            timing: None,
            track_file: None,
            vibration: None,
            error_free_imu: false,
            quadrature_panels: 1,
        }
    }
}

/// Simulation details stored with the drive (`DriveMeta.sim`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimInfo {
    pub spec: SimSpec,
    pub scenario: Scenario,
    pub imu_model: ImuPreset,
    /// The vehicle vibration added to the IMU (None: none).
    #[serde(default)]
    pub vibration: Option<vibration::VibrationModel>,
    pub reference_imu_model: Option<ImuPreset>,
    pub timing: TimingModel,
    pub gnss_envs: Vec<EnvInterval>,
    /// Intervals without PPS (RTC free-running), s.
    pub pps_lost_s: Vec<[f64; 2]>,
    pub stops_s: Vec<[f64; 2]>,
    pub imu_errors: ImuErrorsDrawn,
    pub reference_imu_errors: Option<ImuErrorsDrawn>,
    pub dropped_imu_samples: usize,
    pub duplicated_imu_samples: usize,
    pub distance_m: f64,
    /// Fix counts by solution type [fixed, float, dgnss, single], wrong fixes and outliers.
    pub gnss_solution_counts: [usize; 4],
    pub gnss_wrong_fixes: usize,
    pub gnss_outliers: usize,
    /// RMS of the true GNSS error and of the reported σ, horizontal, m.
    pub gnss_rms_error_h_m: f64,
    pub gnss_rms_std_h_m: f64,
}

/// Everything `simulate` produces, beyond the drive: the truth model and the GNSS errors.
pub struct SimOutput {
    pub drive: Drive,
    pub trajectory: Trajectory,
    pub gnss_errors_ned_m: Vec<[f64; 3]>,
    /// The vibration's motion of the IMU against the truth at the true sample times (t_0..t_N),
    /// when the drive has vibration: what a strapdown solution of the increments follows.
    pub vibration_path: Option<vibration::VibrationPath>,
}

fn resolve_track_path(file: &str) -> PathBuf {
    let p = PathBuf::from(file);
    if p.is_absolute() || p.exists() {
        return p;
    }
    // relative to the workspace root (this crate's parent)
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(file)
}

/// Build the truth trajectory of a scenario (and its GNSS environment timeline).
pub fn build_trajectory(sc: &Scenario, spec: &SimSpec) -> Result<(Trajectory, Vec<EnvInterval>, f64), SimError> {
    let fit = path::FitOptions { knot_step_s: 0.5, pos_lambda: 1e-8, angle_lambda: 1e-8, roll_gain: sc.roll_gain };
    if let Some(tr) = &sc.track {
        let file = spec.track_file.clone().unwrap_or_else(|| resolve_track_path(&tr.file));
        let fname = file.display().to_string();
        let text = std::fs::read_to_string(&file).map_err(|e| SimError::Io { file: fname.clone(), source: e })?;
        let mut fixes = path::parse_kf_gins_gnss_text(&text, &fname)?;
        if let Some(d) = spec.duration_override_s {
            let t0 = fixes.first().map(|f| f.t_s).unwrap_or(0.0);
            fixes.retain(|f| f.t_s <= t0 + d);
        }
        let opts =
            path::FitOptions { knot_step_s: tr.knot_step_s, pos_lambda: tr.pos_lambda, angle_lambda: 1.0, ..fit };
        let tf = path::trajectory_from_track(&fixes, &opts)?;
        let t = &tf.trajectory;
        let envs = vec![EnvInterval { start_s: t.t_start_s, end_s: t.t_end_s + 1.0, env: sc.gnss_env.clone() }];
        return Ok((tf.trajectory, envs, tf.distance_m));
    }
    let start = sc.start.ok_or_else(|| SimError::ScenarioFile {
        file: sc.name.clone(),
        msg: "a scripted scenario needs a [start] table (or a [track])".into(),
    })?;
    let mut segments = sc.segment.clone();
    if sc.name == "static" {
        if let Some(d) = spec.duration_override_s {
            segments = vec![Segment::Static { duration_s: d, env: None }];
        }
    }
    let sp = path::script_samples(&start, &segments, &sc.gnss_env)?;
    let mut traj = path::trajectory_from_script(&start, &sp, &fit)?;
    if let Some(d) = spec.duration_override_s {
        if d <= 0.0 {
            return Err(SimError::Spec(format!("duration_override_s must be positive, got {d}")));
        }
        traj.t_end_s = traj.t_end_s.min(traj.t_start_s + d);
    }
    let mut envs = Vec::new();
    for (i, (t, e)) in sp.envs.iter().enumerate() {
        let end = sp.envs.get(i + 1).map(|x| x.0).unwrap_or(traj.t_end_s + 1.0);
        if end > *t {
            envs.push(EnvInterval { start_s: *t, end_s: end, env: e.clone() });
        }
    }
    Ok((traj, envs, sp.distance_m))
}

/// The vibration a simulation adds: the spec's preset, else the scenario's, else none.
fn vibration_model(sc: &Scenario, spec: &SimSpec) -> Result<Option<vibration::VibrationModel>, SimError> {
    let name = spec.vibration.as_deref().or(sc.vibration.as_deref()).unwrap_or("none");
    if !presets::VIBRATION_PRESETS.contains(&name) {
        return Err(SimError::Spec(format!(
            "unknown vibration preset {name:?} (key `vibration`; known: {})",
            presets::VIBRATION_PRESETS.join(", ")
        )));
    }
    let v = presets::vibration_preset(name);
    if let Some(m) = &v {
        m.validate().map_err(SimError::Spec)?;
    }
    Ok(v)
}

fn stream(seed: u64, id: u64) -> ChaCha20Rng {
    let mut r = ChaCha20Rng::seed_from_u64(seed);
    r.set_stream(id);
    r
}

/// Simulate a drive.
pub fn simulate(spec: &SimSpec) -> Result<Drive, SimError> {
    simulate_full(spec).map(|o| o.drive)
}

/// Simulate a drive and keep the truth model and the GNSS errors.
pub fn simulate_full(spec: &SimSpec) -> Result<SimOutput, SimError> {
    let sc = Scenario::load(&spec.scenario)?;
    let seed = spec.seed.unwrap_or(sc.seed);
    let imu_name = spec.imu_preset.clone().unwrap_or_else(|| sc.imu.clone());
    let mut imu = presets::imu_preset(&imu_name).ok_or_else(|| SimError::UnknownImu(imu_name.clone()))?;
    if let Some(k) = sc.imu_noise_scale {
        if !(k.is_finite() && k > 0.0 && k <= 1000.0) {
            return Err(SimError::Spec(format!("imu_noise_scale {k} out of range (0, 1000]")));
        }
        imu = imu.with_noise_scale(k);
    }
    if let Some(k) = sc.gnss_white_scale {
        if !(k.is_finite() && (0.0..=1000.0).contains(&k)) {
            return Err(SimError::Spec(format!("gnss_white_scale {k} out of range [0, 1000]")));
        }
    }
    imu.rate_hz = spec.imu_rate_hz.unwrap_or(sc.imu_rate_hz);
    if !(imu.rate_hz > 0.0 && imu.rate_hz <= 10_000.0) {
        return Err(SimError::Spec(format!("IMU rate {} Hz out of range", imu.rate_hz)));
    }
    let delay = spec.imu_delay_s.unwrap_or(sc.imu_delay_ms * 1e-3);
    let mut timing = spec.timing.unwrap_or_else(|| {
        let t = sc.timing.unwrap_or(TimingSection {
            jitter_us: d_jitter(),
            rtc_drift_ppm: d_drift(),
            p_drop: d_p(),
            p_duplicate: d_p(),
            imu_clock_ppm: 0.0,
        });
        TimingModel {
            imu_delay_s: delay,
            jitter_std_s: t.jitter_us * 1e-6,
            rtc_drift_ppm: t.rtc_drift_ppm,
            p_drop: t.p_drop,
            p_duplicate: t.p_duplicate,
            imu_clock_ppm: t.imu_clock_ppm,
        }
    });
    if spec.error_free_imu {
        imu = imu.error_free();
        timing = TimingModel::ideal();
    }
    let (mut traj, envs, distance_m) = build_trajectory(&sc, spec)?;
    let mount_rpy_rad = sc.mount_rpy_deg.map(|x| x.to_radians());
    traj.set_vehicle_from_body_rpy(mount_rpy_rad);

    // true sample times
    let period = (1.0 + timing.imu_clock_ppm * 1e-6) / imu.rate_hz;
    let sample_times = |period: f64| -> Vec<f64> {
        let n = ((traj.t_end_s - traj.t_start_s) / period + 1e-9).floor() as usize;
        (0..=n).map(|k| traj.t_start_s + k as f64 * period).collect()
    };
    let t_true = sample_times(period);
    if t_true.len() < 2 {
        return Err(SimError::Spec("the drive is shorter than one IMU period".into()));
    }
    let exact = inverse::exact_increments(&traj, &t_true, spec.quadrature_panels);
    // vehicle vibration: sensed motion, so it goes through the IMU's errors (own stream: the
    // other draws do not change with it)
    let vibration = if spec.error_free_imu { None } else { vibration_model(&sc, spec)? };
    let mut sensed = exact.samples.clone();
    let vibration_path = vibration.as_ref().map(|v| {
        let speed: Vec<f64> = exact.truth[1..].iter().map(|n| n.vel_ned_m_s[0].hypot(n.vel_ned_m_s[1])).collect();
        vibration::add_vibration(v, &mut sensed, t_true[0], &speed, &mut stream(seed, 5))
    });
    let (imu_meas, imu_errors) = imu_model::corrupt(&imu, &sensed, t_true[0], &mut stream(seed, 1));

    // PPS lost where the GNSS environment is a tunnel
    let pps_lost: Vec<[f64; 2]> = envs
        .iter()
        .filter(|e| presets::gnss_env_model(&e.env).map(|m| m.p_missing >= 1.0).unwrap_or(false))
        .map(|e| [e.start_s, e.end_s.min(traj.t_end_s)])
        .collect();
    let stamps = timing::stamp(&t_true[1..], &pps_lost, &timing, &mut stream(seed, 2));
    let imu_samples: Vec<ImuSample> =
        stamps.index.iter().zip(&stamps.stamp_s).map(|(&k, &st)| ImuSample { t_s: st, ..imu_meas[k] }).collect();
    let imu_true_t: Vec<f64> = stamps.index.iter().map(|&k| t_true[k + 1]).collect();

    // reference IMU: own rate, correct stamps
    let ref_name = spec.reference_imu.clone().or(sc.reference_imu.clone()).filter(|s| !s.is_empty());
    let (reference_imu, reference_model, reference_errors) = match ref_name {
        Some(name) => {
            let mut p = presets::imu_preset(&name).ok_or_else(|| SimError::UnknownImu(name.clone()))?;
            p.rate_hz = sc.reference_rate_hz.unwrap_or(p.rate_hz);
            if spec.error_free_imu {
                p = p.error_free();
            }
            let t_ref = sample_times(1.0 / p.rate_hz);
            let mut ex = inverse::exact_increments(&traj, &t_ref, spec.quadrature_panels);
            // on the same body: the same vibration
            if let Some(path) = &vibration_path {
                vibration::apply_path(path, t_true[0], period, &mut ex.samples, t_ref[0]);
            }
            let (meas, errs) = imu_model::corrupt(&p, &ex.samples, t_ref[0], &mut stream(seed, 3));
            (Some(ReferenceImu { preset: p.name.clone(), rate_hz: p.rate_hz, samples: meas }), Some(p), Some(errs))
        }
        None => (None, None, None),
    };

    // GNSS
    let models: Vec<(String, presets::GnssEnvModel)> = envs
        .iter()
        .map(|e| {
            presets::gnss_env_model(&e.env)
                .map(|mut m| {
                    if let Some(k) = sc.gnss_white_scale {
                        m.white_scale = k;
                    }
                    (e.env.clone(), m)
                })
                .ok_or_else(|| SimError::Spec(format!("unknown GNSS environment {:?}", e.env)))
        })
        .collect::<Result<_, _>>()?;
    let fixes = gnss::simulate_gnss(&traj, &envs, &models, &sc.lever_arm_body_m, &mut stream(seed, 4));
    let mut counts = [0usize; 4];
    let (mut se, mut ss) = (0.0, 0.0);
    for f in &fixes {
        counts[f.fix.solution.index()] += 1;
        se += f.error_ned_m[0].powi(2) + f.error_ned_m[1].powi(2);
        ss += f.fix.std_ned_m[0].powi(2) + f.fix.std_ned_m[1].powi(2);
    }
    let nf = fixes.len().max(1) as f64;
    let gnss: Vec<GnssFix> = fixes.iter().map(|f| f.fix).collect();

    let info = SimInfo {
        spec: spec.clone(),
        scenario: sc.clone(),
        imu_model: imu.clone(),
        vibration,
        reference_imu_model: reference_model,
        timing,
        gnss_envs: envs.clone(),
        pps_lost_s: pps_lost.clone(),
        stops_s: traj.stops.iter().map(|s| [s.t_start_s, s.t_end_s]).collect(),
        imu_errors,
        reference_imu_errors: reference_errors,
        dropped_imu_samples: stamps.dropped,
        duplicated_imu_samples: stamps.duplicated,
        distance_m,
        gnss_solution_counts: counts,
        gnss_wrong_fixes: fixes.iter().filter(|f| f.wrong_fix).count(),
        gnss_outliers: fixes.iter().filter(|f| f.outlier).count(),
        gnss_rms_error_h_m: (se / nf).sqrt(),
        gnss_rms_std_h_m: (ss / nf).sqrt(),
    };
    let meta = DriveMeta {
        scenario: sc.name.clone(),
        seed: Some(seed),
        imu_preset: Some(imu.name.clone()),
        imu_rate_hz: imu.rate_hz,
        true_imu_delay_s: Some(timing.imu_delay_s),
        lever_arm_body_m: Some(sc.lever_arm_body_m),
        true_imu_noise: Some(imu.oracle_noise()),
        gnss_outages_s: pps_lost,
        notes: vec![format!("egi-datasets {} simulator", env!("CARGO_PKG_VERSION"))],
        true_vehicle_from_body_rpy_rad: Some(mount_rpy_rad),
        sim: Some(Box::new(info)),
        // a scenario's start may be absolute GPS seconds or seconds of week: by magnitude
        time_base: None,
        // each increment integrates its own sample interval; the timing chain drops some
        imu_increment_span: egi_kernels::ImuIncrementSpan::SampleInterval,
    };
    let drive =
        Drive { imu: imu_samples, imu_true_t_s: Some(imu_true_t), gnss, truth: exact.truth, reference_imu, meta };
    Ok(SimOutput {
        drive,
        trajectory: traj,
        gnss_errors_ned_m: fixes.iter().map(|f| f.error_ned_m).collect(),
        vibration_path,
    })
}
