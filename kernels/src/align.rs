//! Initial alignment: coarse (paper eq. 2-4), fine (EKF with ZUPT + ECERU, eq. 5-8, ending
//! automatically when the heading settles, paper §5), and in-motion alignment from GNSS course.

use nalgebra::{Matrix3, Vector3};

use crate::earth;
use crate::filter::Filter;
use crate::params::{FilterParams, InitialState, DEG};
use crate::rot::{euler_from_dcm, euler_from_quat, wrap_pi};
use crate::types::{GnssFix, ImuSample, NavState};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AlignError {
    #[error("coarse alignment needs at least {need_s} s of static data, got {got_s:.2} s")]
    TooShort { need_s: f64, got_s: f64 },
    #[error("the data are not static enough for alignment: specific-force norm {f_norm_m_s2:.4} m/s² vs gravity {g_m_s2:.4}")]
    NotStatic { f_norm_m_s2: f64, g_m_s2: f64 },
    #[error("no GNSS fix pair with speed above {min_speed_m_s} m/s for in-motion alignment")]
    NoMotion { min_speed_m_s: f64 },
}

/// Mean specific force and angular rate (body frame) of a run of increments.
pub fn mean_rates(samples: &[ImuSample]) -> (Vector3<f64>, Vector3<f64>, f64) {
    let (mut dth, mut dv, mut t) = (Vector3::zeros(), Vector3::zeros(), 0.0);
    for w in samples.windows(2) {
        let dt = w[1].t_s - w[0].t_s;
        if dt > 0.0 {
            dth += Vector3::from(w[1].dtheta_rad);
            dv += Vector3::from(w[1].dvel_m_s);
            t += dt;
        }
    }
    if t > 0.0 {
        (dv / t, dth / t, t)
    } else {
        (Vector3::zeros(), Vector3::zeros(), 0.0)
    }
}

/// Coarse alignment, eq. 2-4: C_b^n = [fⁿ; ωⁿ; vⁿ]⁻¹ · [f^b; ω^b; v^b] (rows), with
/// fⁿ = (0, 0, −γ), ωⁿ = ω_ieⁿ, v = f × ω; re-orthonormalised. Returns roll, pitch, yaw (rad).
pub fn coarse_align_eq2_4(
    static_samples: &[ImuSample],
    lat_rad: f64,
    h_m: f64,
    min_duration_s: f64,
) -> Result<[f64; 3], AlignError> {
    let (f_b, w_b, t) = mean_rates(static_samples);
    if t < min_duration_s {
        return Err(AlignError::TooShort { need_s: min_duration_s, got_s: t });
    }
    let g = earth::normal_gravity_m_s2(lat_rad, h_m);
    if (f_b.norm() - g).abs() > 0.05 * g {
        return Err(AlignError::NotStatic { f_norm_m_s2: f_b.norm(), g_m_s2: g });
    }
    let f_n = Vector3::new(0.0, 0.0, -g);
    let w_n = earth::earth_rate_ned_rad_s(lat_rad);
    let a_n = Matrix3::from_rows(&[f_n.transpose(), w_n.transpose(), f_n.cross(&w_n).transpose()]);
    let a_b = Matrix3::from_rows(&[f_b.transpose(), w_b.transpose(), f_b.cross(&w_b).transpose()]);
    let c = a_n.try_inverse().unwrap_or_else(Matrix3::identity) * a_b;
    // nearest rotation (polar decomposition through the SVD)
    let svd = c.svd(true, true);
    let (u, vt) = (svd.u.unwrap_or_else(Matrix3::identity), svd.v_t.unwrap_or_else(Matrix3::identity));
    let r = u * vt;
    Ok(euler_from_dcm(&r))
}

/// Settings of the fine alignment.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FineAlignConfig {
    /// Seconds of static data for the coarse step.
    pub coarse_s: f64,
    /// ECERU/ZUPT window, s (the paper uses 1 s).
    pub window_s: f64,
    /// End when the std of the last `settle_windows` per-window headings is below this (rad).
    pub heading_std_threshold_rad: f64,
    pub settle_windows: usize,
    /// Give up refining after this long (s): alignment ends with whatever it has.
    pub max_duration_s: f64,
    pub zupt_std_m_s: f64,
    /// Initial heading σ after the coarse step, rad.
    pub initial_heading_std_rad: f64,
}

impl Default for FineAlignConfig {
    fn default() -> Self {
        FineAlignConfig {
            coarse_s: 10.0,
            window_s: 1.0,
            heading_std_threshold_rad: 0.01 * DEG,
            settle_windows: 10,
            max_duration_s: 600.0,
            zupt_std_m_s: 0.001,
            initial_heading_std_rad: 2.0 * DEG,
        }
    }
}

/// Outcome of a static alignment.
#[derive(Clone, Debug, PartialEq)]
pub struct AlignmentResult {
    pub initial: InitialState,
    pub coarse_rpy_rad: [f64; 3],
    /// When the fine alignment ended, and whether it settled (else it hit `max_duration_s`).
    pub end_t_s: f64,
    pub settled: bool,
    /// Per-window heading (rad), for plots.
    pub heading_history_rad: Vec<f64>,
    /// Index of the first IMU sample after the alignment.
    pub next_sample: usize,
}

impl AlignmentResult {
    /// The samples and windows this alignment used, to align again over them with other noise
    /// ([`static_alignment_over`]).
    pub fn span(&self) -> AlignSpan {
        AlignSpan {
            coarse_rpy_rad: self.coarse_rpy_rad,
            windows: self.heading_history_rad.len(),
            next_sample: self.next_sample,
            settled: self.settled,
        }
    }
}

/// What a static alignment found about its data, independent of the noise it assumed: the
/// coarse attitude (eq. 2-4 use the data alone), how many ZUPT/ECERU windows the fine step
/// applied and where it ended. A fine alignment over the same span with other noise
/// parameters ([`static_alignment_over`]) ends at the same sample, so filters with different
/// parameters start at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AlignSpan {
    pub coarse_rpy_rad: [f64; 3],
    pub windows: usize,
    pub next_sample: usize,
    /// Whether the span ended because the heading settled (else the static period, the time
    /// limit or the data ended it).
    pub settled: bool,
}

/// Coarse then fine alignment on a static start. `imu` starts at the beginning of the static
/// period; `lat/lon/h` come from the first GNSS fix.
pub fn static_alignment(
    imu: &[ImuSample],
    lat_rad: f64,
    lon_rad: f64,
    h_m: f64,
    params: &FilterParams,
    cfg: &FineAlignConfig,
) -> Result<AlignmentResult, AlignError> {
    let n_coarse = coarse_samples(imu, cfg);
    let coarse = coarse_align_eq2_4(&imu[..n_coarse], lat_rad, h_m, 0.9 * cfg.coarse_s)?;
    Ok(fine_alignment(imu, [lat_rad, lon_rad, h_m], params, cfg, coarse, None))
}

/// The fine alignment of [`static_alignment`] with `params`' noise over the span `span` that
/// an earlier alignment of the same `imu` found: the same coarse attitude, windows and last
/// sample, no end test (a candidate's noise changes how the heading settles, not the data).
pub fn static_alignment_over(
    imu: &[ImuSample],
    lat_rad: f64,
    lon_rad: f64,
    h_m: f64,
    params: &FilterParams,
    cfg: &FineAlignConfig,
    span: &AlignSpan,
) -> AlignmentResult {
    fine_alignment(imu, [lat_rad, lon_rad, h_m], params, cfg, span.coarse_rpy_rad, Some(span))
}

/// How many samples at the start of `imu` the coarse step uses (its first `coarse_s`).
fn coarse_samples(imu: &[ImuSample], cfg: &FineAlignConfig) -> usize {
    let t0 = imu.first().map(|s| s.t_s).unwrap_or(0.0);
    imu.iter().take_while(|s| s.t_s - t0 <= cfg.coarse_s).count()
}

fn fine_alignment(
    imu: &[ImuSample],
    [lat_rad, lon_rad, h_m]: [f64; 3],
    params: &FilterParams,
    cfg: &FineAlignConfig,
    coarse: [f64; 3],
    span: Option<&AlignSpan>,
) -> AlignmentResult {
    let n_coarse = coarse_samples(imu, cfg);
    let t_start = imu[n_coarse.saturating_sub(1)].t_s;
    let nav = NavState { t_s: t_start, lat_rad, lon_rad, h_m, vel_ned_m_s: [0.0; 3], rpy_rad: coarse };
    let n = &params.imu_noise;
    let init = InitialState {
        nav,
        pos_std_ned_m: [0.05; 3],
        vel_std_ned_m_s: [0.01; 3],
        att_std_rad: [0.05 * DEG, 0.05 * DEG, cfg.initial_heading_std_rad],
        gyro_bias_rad_s: [0.0; 3],
        accel_bias_m_s2: [0.0; 3],
        gyro_scale: [0.0; 3],
        accel_scale: [0.0; 3],
        gyro_bias_std_rad_s: Some(n.gyro_bias_std_rad_s),
        accel_bias_std_m_s2: Some(n.accel_bias_std_m_s2),
        gyro_scale_std: Some(n.gyro_scale_std),
        accel_scale_std: Some(n.accel_scale_std),
    };
    let mut p = *params;
    p.imu_time_offset_s = 0.0;
    p.updates.zupt_enabled = false; // ZUPT is applied here explicitly, per window
    p.updates.zihr_enabled = false;
    p.updates.nhc_enabled = false;
    let mut f = Filter::new(p, &init);
    let arw = n.arw_rad_sqrt_s.iter().fold(0.0f64, |a, b| a.max(*b));
    // ECERU's noise: the gyro's white noise over a window, or, when the static start shakes
    // more than that (a running engine's vibration), the scatter of the window means over the
    // coarse step (the earth rate and the bias are common to every window, so the scatter is
    // the noise alone)
    let white = (arw / cfg.window_s.sqrt()).max(1e-9);
    let scatter = window_mean_scatter_rad_s(&imu[..n_coarse], cfg.window_s);
    let shaken = scatter > 3.0 * white;
    let eceru_std = if shaken { scatter } else { white };
    // the static specific force in the body frame (the coarse step's mean), against which a
    // window's mean tells a pull-away whatever the filter's attitude does meanwhile
    let (f_static_b, _, _) = mean_rates(&imu[..n_coarse]);
    let mut history = Vec::new();
    let mut win_start = n_coarse.saturating_sub(1);
    let mut settled = false;
    let mut i = win_start;
    while i < span.map_or(imu.len(), |s| s.next_sample.min(imu.len())) {
        f.push_imu(&imu[i]);
        i += 1;
        if imu[i - 1].t_s - imu[win_start].t_s >= cfg.window_s {
            let (f_b, w_b, _) = mean_rates(&imu[win_start..i]);
            // stop at the end of the static period: the window's mean specific force must
            // still be gravity and its mean rate small (the first moving window is not used);
            // over a given span, where that span stopped
            let g = earth::normal_gravity_m_s2(lat_rad, h_m);
            let sd = &params.static_detect;
            let moved = match span {
                Some(s) => history.len() >= s.windows,
                None => {
                    (f_b.norm() - g).abs() > sd.accel_std_max_m_s2
                        || w_b.norm() > sd.gyro_mean_max_rad_s
                        || window_moving(&imu[win_start..i], sd.accel_std_max_m_s2)
                        || pulls_away(&f_static_b, &f_b, sd.accel_horizontal_max_m_s2)
                }
            };
            if moved {
                // the filter has mechanized this window already (without ZUPT): it stays valid
                break;
            }
            f.update_zupt(cfg.zupt_std_m_s);
            f.update_eceru(&w_b, eceru_std);
            history.push(euler_from_quat(&f.nominal().ned_from_body)[2]);
            win_start = i - 1;
            if span.is_some() {
                continue;
            }
            let k = cfg.settle_windows;
            // shaken, each window moves the heading little: a still heading is no sign that it
            // settled, so the whole static period is used
            if !shaken && history.len() >= k {
                let last = &history[history.len() - k..];
                let mean = last.iter().fold(0.0, |a, h| a + wrap_pi(h - last[0])) / k as f64;
                let var = last.iter().map(|h| (wrap_pi(h - last[0]) - mean).powi(2)).sum::<f64>() / (k - 1) as f64;
                if var.sqrt() < cfg.heading_std_threshold_rad {
                    settled = true;
                    break;
                }
            }
            if imu[i - 1].t_s - t_start >= cfg.max_duration_s {
                break;
            }
        }
    }
    let std = f.std_dev();
    let mut nav = f.nav_state();
    let mut e = *f.imu_errors();
    // level on the accelerometers: hand over the attitude whose tilt the static specific force
    // defines, with no horizontal accelerometer bias (see `relevel_without_horizontal_accel_bias`)
    let (f_b, _, _) = mean_rates(&imu[..(win_start + 1).min(i)]);
    let (rpy, accel_bias) =
        relevel_without_horizontal_accel_bias(&nav.rpy_rad, &f_b, &e.accel_bias_m_s2, &e.accel_scale);
    nav.rpy_rad = rpy;
    e.accel_bias_m_s2 = accel_bias;
    // attitude σ: φ is in the navigation frame; for a level vehicle φ_N, φ_E, φ_D ≈ roll, pitch, heading
    let initial = InitialState {
        nav,
        pos_std_ned_m: [std[0], std[1], std[2]],
        vel_std_ned_m_s: [std[3], std[4], std[5]],
        att_std_rad: [std[6], std[7], std[8]],
        gyro_bias_rad_s: e.gyro_bias_rad_s.into(),
        accel_bias_m_s2: e.accel_bias_m_s2.into(),
        gyro_scale: e.gyro_scale.into(),
        accel_scale: e.accel_scale.into(),
        gyro_bias_std_rad_s: Some([std[9], std[10], std[11]]),
        accel_bias_std_m_s2: Some([std[12], std[13], std[14]]),
        gyro_scale_std: Some([std[15], std[16], std[17]]),
        accel_scale_std: Some([std[18], std[19], std[20]]),
    };
    AlignmentResult {
        initial,
        coarse_rpy_rad: coarse,
        end_t_s: nav.t_s,
        settled: span.map_or(settled, |s| s.settled),
        heading_history_rad: history,
        next_sample: i,
    }
}

/// Move a static alignment's state along its unobservable tilt/accelerometer-bias direction to
/// zero horizontal bias: returns the attitude and the accelerometer bias with the part of the
/// bias that lies in the horizontal plane of the navigation frame removed, the tilt rotated so
/// that the mean static specific force `mean_f_b` (raw, m/s²), corrected by the remaining bias
/// and `accel_scale`, points where the corrected one pointed before. At rest a horizontal bias b
/// and a tilt of b/g produce the same specific force, so no static measurement separates them;
/// the fine alignment's filter nevertheless moves along that direction, by as much as its
/// accelerometer-bias prior lets it: with a data-sheet prior of 1 mg the tilt σ stays ≈ 0.04°, and
/// the ECERU updates, which see roll through Ω_ie·sin φ as well as heading through Ω_ie·cos φ,
/// pass a share of the gyro noise of the heading (≈ 0.03° after 20 s) to roll: 50-190 µrad of
/// tilt with the opposite horizontal bias estimate (≈ 100 µg), where the IMU's own errors
/// explain ≈ 15 µrad. The pair cancels only at rest: once the vehicle turns or accelerates, or a
/// run with the IMU's real (µg) bias model holds the wrong bias estimate, the tilt is an error.
/// Levelling on the accelerometers (bias taken as its zero prior mean) is what the static data
/// support under any bias model; the covariance is left as the alignment found it.
pub fn relevel_without_horizontal_accel_bias(
    rpy_rad: &[f64; 3],
    mean_f_b: &Vector3<f64>,
    accel_bias_m_s2: &Vector3<f64>,
    accel_scale: &Vector3<f64>,
) -> ([f64; 3], Vector3<f64>) {
    let one = Vector3::repeat(1.0);
    let corrected = |b: &Vector3<f64>| (mean_f_b - b).component_div(&(one + accel_scale));
    let c0 = crate::rot::dcm_from_euler(rpy_rad);
    let before = c0 * corrected(accel_bias_m_s2);
    let (mut c, mut b) = (c0, *accel_bias_m_s2);
    // the new tilt moves the vertical bias by tilt × b_z: three rounds bring that to < 1e-15 m/s²
    for _ in 0..3 {
        let b_n = c * b;
        b -= c.transpose() * Vector3::new(b_n.x, b_n.y, 0.0);
        // the rotation taking the corrected specific force onto where it pointed before
        let after = c * corrected(&b);
        let axis = after.cross(&before);
        let (s, cos) = (axis.norm(), after.dot(&before));
        if !(s.is_finite() && cos > 0.0) {
            return (*rpy_rad, *accel_bias_m_s2);
        }
        if s > 0.0 {
            c = crate::rot::quat_from_rotvec(&(axis * (s.atan2(cos) / s))).to_rotation_matrix().matrix() * c;
        }
    }
    (euler_from_dcm(&c), b)
}

/// The largest per-axis standard deviation of the mean angular rate over consecutive windows
/// of `window_s` (0 with fewer than three windows), rad/s.
fn window_mean_scatter_rad_s(samples: &[ImuSample], window_s: f64) -> f64 {
    let mut means = Vec::new();
    let mut start = 0;
    for i in 1..samples.len() {
        if samples[i].t_s - samples[start].t_s >= window_s {
            means.push(mean_rates(&samples[start..=i]).1);
            start = i;
        }
    }
    if means.len() < 3 {
        return 0.0;
    }
    let n = means.len() as f64;
    let mean = means.iter().sum::<Vector3<f64>>() / n;
    let var = means.iter().map(|m| (m - mean).component_mul(&(m - mean))).sum::<Vector3<f64>>() / (n - 1.0);
    var.max().sqrt()
}

/// True when the window's mean specific force `f_b` leans from the static one `f_static_b`
/// (both in the body frame) by more than `horizontal_max_m_s2`
/// (`StaticDetect::accel_horizontal_max_m_s2`; 0 = no such test): its part across the static
/// direction is the horizontal acceleration. A vehicle pulling away straight at a steady
/// 1.2 m/s² changes |f| by only 0.07 m/s² and turns nothing, which a start's vibration hides
/// from the other two tests. In the body frame the test is blind to the alignment's own
/// attitude changes (a consumer IMU's fine alignment moves its tilt by degrees).
fn pulls_away(f_static_b: &Vector3<f64>, f_b: &Vector3<f64>, horizontal_max_m_s2: f64) -> bool {
    let n = f_static_b.norm();
    if horizontal_max_m_s2 <= 0.0 || n <= 0.0 {
        return false;
    }
    let u = f_static_b / n;
    (f_b - u * f_b.dot(&u)).norm() > horizontal_max_m_s2
}

/// True when the specific-force norm inside the window varies more than `std_max` (m/s²).
/// Each |Δv| is divided by the window's mean interval, not its own stamped interval, so that
/// time-stamp jitter does not read as motion.
fn window_moving(samples: &[ImuSample], std_max: f64) -> bool {
    let mut n = 0.0;
    let (mut s1, mut s2) = (0.0, 0.0);
    let Some(span) = samples.last().zip(samples.first()).map(|(b, a)| b.t_s - a.t_s) else { return false };
    let dt = span / (samples.len().max(2) - 1) as f64;
    for w in samples.windows(2) {
        if w[1].t_s > w[0].t_s && dt > 0.0 {
            let f = Vector3::from(w[1].dvel_m_s).norm() / dt;
            n += 1.0;
            s1 += f;
            s2 += f * f;
        }
    }
    n > 1.0 && ((s2 / n - (s1 / n).powi(2)).max(0.0)).sqrt() > std_max
}

/// In-motion alignment from GNSS course: the first pair of fixes (≤ 1.5 s apart) with a speed
/// above `min_speed_m_s` gives velocity, heading = course over ground, pitch from the climb,
/// roll = 0. The state is at the second fix's time, at that fix's antenna position corrected
/// by the lever arm.
pub fn in_motion_alignment(
    gnss: &[GnssFix],
    lever_arm_body_m: &[f64; 3],
    min_speed_m_s: f64,
) -> Result<InitialState, AlignError> {
    for w in gnss.windows(2) {
        let dt = w[1].t_s - w[0].t_s;
        if !(dt > 0.0 && dt <= 1.5) {
            continue;
        }
        let d = earth::ned_offset_exact_m(w[0].lat_rad, w[0].lon_rad, w[0].h_m, w[1].lat_rad, w[1].lon_rad, w[1].h_m);
        let v = d / dt;
        let vh = v.x.hypot(v.y);
        if vh < min_speed_m_s {
            continue;
        }
        let rpy = [0.0, (-v.z).atan2(vh), v.y.atan2(v.x)];
        let c = crate::rot::dcm_from_euler(&rpy);
        let l_n = c * Vector3::from(*lever_arm_body_m);
        let (lat, lon, h) = earth::geodetic_plus_ned(w[1].lat_rad, w[1].lon_rad, w[1].h_m, &(-l_n));
        let s = w[1].std_ned_m;
        let nav = NavState { t_s: w[1].t_s, lat_rad: lat, lon_rad: lon, h_m: h, vel_ned_m_s: v.into(), rpy_rad: rpy };
        let vel_std = [0.1 + 2.0 * s[0] / dt, 0.1 + 2.0 * s[1] / dt, 0.1 + 2.0 * s[2] / dt];
        return Ok(InitialState::new(nav, s, vel_std, [2.0 * DEG, 2.0 * DEG, 3.0 * DEG]));
    }
    Err(AlignError::NoMotion { min_speed_m_s })
}

/// How well a static gyrocompass (eq. 2-4 and the fine alignment) can find heading with this
/// IMU: the heading σ that the gyro bias σ alone leaves, atan(σ_bg / (Ω_ie·cos φ)), rad. A
/// navigation-grade IMU resolves earth rate (0.005 °/h against 11.5 °/h at 40°: σψ ≈ 0.03°);
/// a consumer MEMS IMU does not (10 °/h: σψ ≈ 40°, i.e. no heading at all).
pub fn gyrocompass_heading_std_rad(params: &FilterParams, lat_rad: f64) -> f64 {
    let bg = params.imu_noise.gyro_bias_std_rad_s.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    let horizontal_earth_rate = earth::WGS84_WIE_RAD_S * lat_rad.cos().abs();
    if horizontal_earth_rate <= 0.0 {
        return std::f64::consts::FRAC_PI_2;
    }
    (bg / horizontal_earth_rate).atan()
}

/// Options of `level_then_course_alignment`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CourseAlignConfig {
    /// Horizontal GNSS speed above which the course is taken as heading, m/s.
    pub min_speed_m_s: f64,
    /// "Straight": the course of three consecutive fix pairs within this, rad.
    pub max_course_change_rad: f64,
    /// Static seconds at the start used for levelling (and the gyro bias).
    pub level_s: f64,
    /// Heading σ of the initial state, rad.
    pub heading_std_rad: f64,
}

impl Default for CourseAlignConfig {
    fn default() -> Self {
        CourseAlignConfig {
            min_speed_m_s: 1.0,
            max_course_change_rad: 5.0 * DEG,
            level_s: 5.0,
            heading_std_rad: 3.0 * DEG,
        }
    }
}

/// What `level_then_course_alignment` did.
#[derive(Clone, Debug, PartialEq)]
pub struct CourseAlignment {
    pub initial: InitialState,
    /// Index of the first IMU sample to push after the initial state.
    pub next_sample: usize,
    /// Seconds of static data levelled at the start (0 when the drive starts moving).
    pub levelled_s: f64,
    /// Roll, pitch from levelling at the start (rad), when it was static.
    pub level_rpy_rad: Option<[f64; 2]>,
}

/// Alignment for IMUs that cannot gyrocompass: roll and pitch by levelling the static start
/// (mean specific force; the mean angular rate there is taken as the gyro bias), the attitude
/// carried by the gyros (bias removed) until the vehicle first moves straight above
/// `min_speed_m_s` (three consecutive GNSS fix pairs whose courses agree within
/// `max_course_change_rad`), where heading = the GNSS course (body x-axis along the velocity:
/// a land vehicle, or the body frame the manifest's `body_from_imu` defines). Position and
/// velocity from the fixes at that epoch (lever arm removed with the new attitude). Without a
/// static start, roll = 0 and pitch from the climb (as `in_motion_alignment`).
pub fn level_then_course_alignment(
    imu: &[ImuSample],
    gnss: &[GnssFix],
    params: &FilterParams,
    cfg: &CourseAlignConfig,
) -> Result<CourseAlignment, AlignError> {
    let first = imu.first().ok_or(AlignError::TooShort { need_s: cfg.level_s, got_s: 0.0 })?;
    // 1. the static start: as long as windows of `static_detect.window_s` stay static
    let g = gnss.first().map(|f| earth::normal_gravity_m_s2(f.lat_rad, f.h_m)).unwrap_or(9.80665);
    let sd = &params.static_detect;
    let win = sd.window_s.max(0.1);
    let mut end = 0usize;
    let mut start = 0usize;
    while start < imu.len() {
        let stop = start + imu[start..].iter().take_while(|s| s.t_s - imu[start].t_s <= win).count();
        if stop >= imu.len() || stop - start < 3 {
            break;
        }
        let w = &imu[start..stop];
        let (f_b, w_b, _) = mean_rates(w);
        if (f_b.norm() - g).abs() > 0.1 * g.min(10.0)
            || w_b.norm() > sd.gyro_mean_max_rad_s.max(2.0 * DEG)
            || window_moving(w, sd.accel_std_max_m_s2.max(0.2))
        {
            break;
        }
        end = stop;
        start = stop - 1;
    }
    let levelled_s = if end > 0 { imu[end - 1].t_s - first.t_s } else { 0.0 };
    let (level, gyro_bias) = if levelled_s >= cfg.level_s.min(1.0) {
        let (f_b, w_b, _) = mean_rates(&imu[..end]);
        let roll = (-f_b.y).atan2(-f_b.z);
        let pitch = f_b.x.atan2(f_b.y.hypot(f_b.z));
        (Some([roll, pitch]), w_b)
    } else {
        (None, Vector3::zeros())
    };
    // 2. the first straight motion in the GNSS: chords from a fix to the first fix at least
    // 1 s later whose displacement reaches 5 horizontal σ (the course of adjacent fixes of a
    // slow vehicle is mostly receiver noise); three consecutive chords above the speed whose
    // courses agree
    let chord = |k: usize| -> Option<(usize, Vector3<f64>, f64)> {
        let a = &gnss[k];
        let sigma = a.std_ned_m[0].hypot(a.std_ned_m[1]);
        let sigma = if sigma.is_finite() { sigma } else { 1.0 };
        for (j, b) in gnss.iter().enumerate().skip(k + 1) {
            let dt = b.t_s - a.t_s;
            if dt > 5.0 || b.t_s - gnss[j - 1].t_s > 1.5 {
                return None;
            }
            if dt < 1.0 {
                continue;
            }
            let d = earth::ned_offset_exact_m(a.lat_rad, a.lon_rad, a.h_m, b.lat_rad, b.lon_rad, b.h_m);
            if d.x.hypot(d.y) >= 5.0 * sigma {
                return (d.x.hypot(d.y) / dt >= cfg.min_speed_m_s).then_some((j, d, dt));
            }
        }
        None
    };
    let t_moving_from = imu[end.saturating_sub(1)].t_s;
    let mut found = None;
    for k in 0..gnss.len() {
        if gnss[k].t_s < t_moving_from.max(first.t_s) {
            continue;
        }
        let Some(c0) = chord(k) else { continue };
        let (Some(c1), Some(c2)) = (chord(k + 1), chord(k + 2)) else { continue };
        let course = |c: &(usize, Vector3<f64>, f64)| c.1.y.atan2(c.1.x);
        let (a0, a1, a2) = (course(&c0), course(&c1), course(&c2));
        if wrap_pi(a1 - a0).abs() > cfg.max_course_change_rad || wrap_pi(a2 - a1).abs() > cfg.max_course_change_rad {
            continue;
        }
        found = Some(c2);
        break;
    }
    let Some((j, d, dt_chord)) = found else { return Err(AlignError::NoMotion { min_speed_m_s: cfg.min_speed_m_s }) };
    let fix = gnss[j];
    let v = d / dt_chord;
    let heading = v.y.atan2(v.x);
    // 3. roll and pitch carried from the levelled start by the gyros (bias removed)
    let next = imu.partition_point(|s| s.t_s <= fix.t_s);
    let (roll, pitch) = match level {
        Some([r, p]) => {
            let mut q = crate::rot::quat_from_euler(&[r, p, 0.0]);
            for w in imu[end.saturating_sub(1)..next].windows(2) {
                let dt = w[1].t_s - w[0].t_s;
                if dt > 0.0 {
                    q *= crate::rot::quat_from_rotvec(&(Vector3::from(w[1].dtheta_rad) - gyro_bias * dt));
                }
            }
            let e = euler_from_quat(&q);
            (e[0], e[1])
        }
        None => (0.0, (-v.z).atan2(v.x.hypot(v.y))),
    };
    let rpy = [roll, pitch, heading];
    let c = crate::rot::dcm_from_euler(&rpy);
    let l_n = c * Vector3::from(params.lever_arm_body_m);
    let (lat, lon, h) = earth::geodetic_plus_ned(fix.lat_rad, fix.lon_rad, fix.h_m, &(-l_n));
    let nav = NavState { t_s: fix.t_s, lat_rad: lat, lon_rad: lon, h_m: h, vel_ned_m_s: v.into(), rpy_rad: rpy };
    let s = fix.std_ned_m.map(|x| if x.is_finite() && x > 0.0 { x } else { 5.0 });
    // the chord's mean velocity stands for the velocity at its end (the motion is straight)
    let vel_std = [0.05 + 2.0 * s[0] / dt_chord, 0.05 + 2.0 * s[1] / dt_chord, 0.05 + 2.0 * s[2] / dt_chord];
    let level_std = if level.is_some() { 1.0 * DEG } else { 3.0 * DEG };
    let mut initial = InitialState::new(nav, s, vel_std, [level_std, level_std, cfg.heading_std_rad]);
    if level.is_some() {
        initial.gyro_bias_rad_s = gyro_bias.into();
    }
    Ok(CourseAlignment { initial, next_sample: next.saturating_sub(1), levelled_s, level_rpy_rad: level })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relevelling_removes_the_horizontal_bias_and_keeps_the_static_specific_force() {
        // a level-ish IMU at rest whose alignment holds a 100 µg horizontal bias against a tilt
        let rpy = [0.02, -0.01, 1.2];
        let c = crate::rot::dcm_from_euler(&rpy);
        let g = 9.79;
        let bias = Vector3::new(9.8e-4, -6.0e-4, 3.0e-4);
        let scale = Vector3::new(1e-4, -5e-5, 8e-5);
        // the raw mean specific force that this state explains exactly: corrected = -g in nav
        let mean_f = (c.transpose() * Vector3::new(0.0, 0.0, -g)).component_mul(&(Vector3::repeat(1.0) + scale)) + bias;
        let (rpy2, b2) = relevel_without_horizontal_accel_bias(&rpy, &mean_f, &bias, &scale);
        let c2 = crate::rot::dcm_from_euler(&rpy2);
        let b_n = c2 * b2;
        assert!(b_n.x.hypot(b_n.y) < 1e-12, "horizontal bias left {:e}", b_n.x.hypot(b_n.y));
        let f_n = c2 * (mean_f - b2).component_div(&(Vector3::repeat(1.0) + scale));
        assert!(f_n.x.hypot(f_n.y) < 1e-12 * g, "the static specific force leans {:e} m/s²", f_n.x.hypot(f_n.y));
        // the tilt moved by the bias over g (≈ 117 µrad), the heading only at second order
        let tilt = (rpy2[0] - rpy[0]).hypot(rpy2[1] - rpy[1]);
        assert!((tilt - 1.17e-4).abs() < 0.05e-4, "tilt change {tilt:e} rad");
        assert!(wrap_pi(rpy2[2] - rpy[2]).abs() < 5e-6, "heading change {:e} rad", rpy2[2] - rpy[2]);
        // nothing to do without a horizontal bias
        let (rpy3, b3) = relevel_without_horizontal_accel_bias(&rpy2, &mean_f, &b2, &scale);
        assert!((0..3).all(|k| (rpy3[k] - rpy2[k]).abs() < 1e-12) && (b3 - b2).norm() < 1e-15);
    }
}
