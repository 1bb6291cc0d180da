//! Filter parameters: everything a candidate of a sweep can change, in SI units.
//! One `FilterParams` per filter instance; the GPU mirror is `gpu::GpuParams`.

use serde::{Deserialize, Serialize};

use crate::types::SolutionType;

/// IMU stochastic model (per body axis). White noise densities and first-order Gauss-Markov
/// processes for biases and scale factors.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImuNoise {
    /// Angular random walk, rad/√s.
    pub arw_rad_sqrt_s: [f64; 3],
    /// Velocity random walk, m/s/√s.
    pub vrw_m_s_sqrt_s: [f64; 3],
    /// Gyro bias (steady-state) σ, rad/s.
    pub gyro_bias_std_rad_s: [f64; 3],
    /// Accelerometer bias σ, m/s².
    pub accel_bias_std_m_s2: [f64; 3],
    /// Gyro scale factor σ, dimensionless.
    pub gyro_scale_std: [f64; 3],
    /// Accelerometer scale factor σ, dimensionless.
    pub accel_scale_std: [f64; 3],
    /// Gauss-Markov correlation times, s: [gyro bias, accel bias, gyro scale, accel scale].
    /// A negative value encodes a random walk (no decay, F = 0) of density q = 2σ²/|τ|: see
    /// `ekf::imu_error_q` and [`ImuNoise::random_walk_corr_time_s`]. 0 is invalid.
    pub corr_time_s: [f64; 4],
}

/// Index of each IMU-error group in [`ImuNoise::corr_time_s`].
pub const GYRO_BIAS: usize = 0;
pub const ACCEL_BIAS: usize = 1;
pub const GYRO_SCALE: usize = 2;
pub const ACCEL_SCALE: usize = 3;

pub const DEG: f64 = std::f64::consts::PI / 180.0;
pub const HOUR_S: f64 = 3600.0;
/// 1 mGal in m/s².
pub const MGAL: f64 = 1e-5;
pub const PPM: f64 = 1e-6;

impl ImuNoise {
    /// Build from the units of a KF-GINS YAML (deg/√h, m/s/√h, deg/h, mGal, ppm, hours).
    #[allow(clippy::too_many_arguments)]
    pub fn from_kf_gins_units(
        arw_deg_sqrt_h: [f64; 3],
        vrw_m_s_sqrt_h: [f64; 3],
        gbstd_deg_h: [f64; 3],
        abstd_mgal: [f64; 3],
        gsstd_ppm: [f64; 3],
        asstd_ppm: [f64; 3],
        corrtime_h: f64,
    ) -> Self {
        let m = |a: [f64; 3], k: f64| a.map(|x| x * k);
        ImuNoise {
            arw_rad_sqrt_s: m(arw_deg_sqrt_h, DEG / 60.0),
            vrw_m_s_sqrt_s: m(vrw_m_s_sqrt_h, 1.0 / 60.0),
            gyro_bias_std_rad_s: m(gbstd_deg_h, DEG / HOUR_S),
            accel_bias_std_m_s2: m(abstd_mgal, MGAL),
            gyro_scale_std: m(gsstd_ppm, PPM),
            accel_scale_std: m(asstd_ppm, PPM),
            corr_time_s: [corrtime_h * HOUR_S; 4],
        }
    }

    /// The encoded `corr_time_s` of a random walk of density `k` (unit/√s) whose prior σ is
    /// `std`: −2σ²/K² (q = 2σ²/|τ| = K²). `None` when K or σ is not positive and finite.
    pub fn random_walk_corr_time_s(std: f64, k: f64) -> Option<f64> {
        let t = 2.0 * std * std / (k * k);
        (std > 0.0 && k > 0.0 && t.is_finite() && t > 0.0).then_some(-t)
    }

    /// Whether IMU-error group `g` (`GYRO_BIAS` …) is a random walk (encoded τ < 0).
    pub fn is_random_walk(&self, g: usize) -> bool {
        self.corr_time_s[g] < 0.0
    }

    /// The KF-GINS demo values (Leador-A15 grade).
    pub fn kf_gins_demo() -> Self {
        Self::from_kf_gins_units([0.003; 3], [0.03; 3], [0.027; 3], [15.0; 3], [300.0; 3], [300.0; 3], 4.0)
    }
}

/// Static (zero-velocity) detection thresholds, for ZUPT/ZIHR.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StaticDetect {
    /// Window length, s.
    pub window_s: f64,
    /// Maximum standard deviation of the specific-force norm inside the window, m/s².
    pub accel_std_max_m_s2: f64,
    /// Maximum mean angular-rate norm (earth rate removed is not needed at these thresholds), rad/s.
    pub gyro_mean_max_rad_s: f64,
    /// Maximum GNSS speed when a fix is available, m/s (ignored without GNSS).
    pub gnss_speed_max_m_s: f64,
    /// Maximum horizontal speed of the filter itself beyond three times its σ, m/s: a stop is
    /// never declared while the filter knows it moves (0 = no such condition).
    #[serde(default = "default_filter_speed_max_m_s")]
    pub filter_speed_max_m_s: f64,
    /// Maximum mean horizontal specific force over the window, in the navigation frame (the
    /// raw increments rotated by the filter's attitude), m/s²: a vehicle pulling away at a
    /// steady 1 m/s² reads a constant |f| (no spread) and no rotation, which the two IMU tests
    /// above take for a stop, but its horizontal specific force is the acceleration itself.
    /// 0 = no such condition.
    #[serde(default = "default_accel_horizontal_max_m_s2")]
    pub accel_horizontal_max_m_s2: f64,
}

/// [`StaticDetect::filter_speed_max_m_s`]'s default, m/s.
pub const DEFAULT_FILTER_SPEED_MAX_M_S: f64 = 0.05;
/// [`StaticDetect::accel_horizontal_max_m_s2`]'s default, m/s²: a start at 1.2 m/s² trips it
/// within 0.2 s of the 1 s window (at 0.2 m/s); at rest the mean is the tilt error × g plus the
/// horizontal accel bias the alignment did not level away (a consumer MEMS bias of 20 mg
/// turned by a change of heading stays below it).
pub const DEFAULT_ACCEL_HORIZONTAL_MAX_M_S2: f64 = 0.2;

/// Serde default of the field (the config file's too).
pub fn default_accel_horizontal_max_m_s2() -> f64 {
    DEFAULT_ACCEL_HORIZONTAL_MAX_M_S2
}

/// Serde default of the field (the config file's too).
pub fn default_filter_speed_max_m_s() -> f64 {
    DEFAULT_FILTER_SPEED_MAX_M_S
}

impl Default for StaticDetect {
    fn default() -> Self {
        StaticDetect {
            window_s: 1.0,
            accel_std_max_m_s2: 0.05,
            gyro_mean_max_rad_s: 0.5 * DEG,
            gnss_speed_max_m_s: 0.1,
            filter_speed_max_m_s: DEFAULT_FILTER_SPEED_MAX_M_S,
            accel_horizontal_max_m_s2: DEFAULT_ACCEL_HORIZONTAL_MAX_M_S2,
        }
    }
}

/// The GNSS judgment's defaults. Full weight up to NIS 30 (d = 5.5, about 3× the reported σ
/// on each axis: receivers' σ are inputs, not truth, and urban RTK fixes run at 3× theirs);
/// down-weighted up to 400 (d = 20); excluded beyond. The way back after one exclusion: a lone
/// outlier (a 3 m jump of a fix that reports 2 cm) is dropped, a second disagreeing fix in a
/// row is taken Huber-style. Chosen on the simulated urban and default drives (seeds 1, 2,
/// 3, 5, 11; BENCHMARKS.md) against χ²₃(95 %) = 7.81 / 40 and 20 / 200, and the way back
/// after 3 or 10: tighter bands down-weight good fixes whose σ is too small, and a later way
/// back lets a filter that lags at the start of a drive lock itself out.
pub const DEFAULT_GNSS_ROBUST_K0_CHI2: f64 = 30.0;
pub const DEFAULT_GNSS_ROBUST_K1_CHI2: f64 = 400.0;
pub const DEFAULT_GNSS_ROBUST_WAY_BACK_N: u32 = 1;
/// Serde default of the field (the config file's too).
pub fn default_gnss_robust_k0_chi2() -> f64 {
    DEFAULT_GNSS_ROBUST_K0_CHI2
}
/// Serde default of the field (the config file's too).
pub fn default_gnss_robust_k1_chi2() -> f64 {
    DEFAULT_GNSS_ROBUST_K1_CHI2
}
/// Serde default of the field (the config file's too).
pub fn default_gnss_robust_way_back_n() -> u32 {
    DEFAULT_GNSS_ROBUST_WAY_BACK_N
}
/// The fault track (`UpdateParams::gnss_fault_step_chi2`): a step of χ²₂ = 30 between two
/// consecutive fixes (≈ 5.5σ of what the fixes moved against the INS), a track that ends when
/// it drifts 0.3 m from where it began, and 60 s at most. Chosen on the simulated urban and
/// default drives (seeds 1, 2, 3, 5, 11; BENCHMARKS.md, "Wrong fixes and correlated fixes"):
/// without the drift end the filter that is itself off locks out the good fixes (urban 2D RMSE
/// 0.32-0.59 m), with 0.5 m it ends too late, and a step of χ² 60 changes little.
pub const DEFAULT_GNSS_FAULT_STEP_CHI2: f64 = 30.0;
pub const DEFAULT_GNSS_FAULT_DRIFT_M: f64 = 0.3;
pub const DEFAULT_GNSS_FAULT_MAX_S: f64 = 60.0;
/// The fixes' noise is not learned by default (`UpdateParams::gnss_std_learn_fixes`): on the
/// shared real recordings, whose consumer IMUs do not hold the filter over the fixes' error
/// correlation, the learned scale took in the filter's own errors and the outage drift grew
/// (comma2k19 0.80 → 6.19 m, the Husky 9.6 → 11.3 m; BENCHMARKS.md, "Wrong fixes and
/// correlated fixes"). A data-sheet config of a navigation-grade IMU turns it on
/// ([`GNSS_STD_LEARN_FIXES_NAV_GRADE`]).
pub const DEFAULT_GNSS_STD_LEARN_FIXES: f64 = 0.0;
/// Over how many fixes a navigation-grade IMU's data-sheet config learns the fixes' noise: 20
/// and 50 gave the simulated urban figures within 3 %.
pub const GNSS_STD_LEARN_FIXES_NAV_GRADE: f64 = 30.0;
/// A data sheet's gyro bias σ up to which its IMU counts as navigation grade here (rad/s,
/// 0.1 °/h): its INS holds the filter to centimetres over the tens of seconds that a float
/// fix's multipath lasts, so a fix's innovation is its own error.
pub const NAV_GRADE_GYRO_BIAS_MAX_RAD_S: f64 = 0.1 * DEG / 3600.0;
/// Serde default of the field (the config file's too).
pub fn default_gnss_std_learn_fixes() -> f64 {
    DEFAULT_GNSS_STD_LEARN_FIXES
}
/// The fixes' Gauss-Markov error (`UpdateParams::gnss_multipath_std_scale`, `_tau_s`) is off
/// by default, in every data-sheet config too: it helps where the fixes carry slow errors and
/// costs where they do not. On the simulated urban drive (ten seeds, navigation-grade IMU, with
/// the bounded way back) [`URBAN_GNSS_MULTIPATH_STD_SCALE`] and [`URBAN_GNSS_MULTIPATH_TAU_S`]
/// take the mean 2D RMSE from 0.306 to 0.208 m, better on every seed; on the open-sky tunnel
/// drive, whose fixes are white, the same setting weakens the calibration before the tunnel and
/// the INS drifts further through it (seed 5: 0.61 → 1.35 m; BENCHMARKS.md, "The fixes'
/// Gauss-Markov error on every backend").
pub const DEFAULT_GNSS_MULTIPATH_STD_SCALE: f64 = 0.0;
pub const DEFAULT_GNSS_MULTIPATH_TAU_S: f64 = 0.0;
/// The fixes' Gauss-Markov error for an urban drive: σ twice the fix's weighted σ, τ 20 s (3×
/// gives 0.201 m but larger maxima, 1.5× 0.229 m, τ 40 s 0.215 m).
pub const URBAN_GNSS_MULTIPATH_STD_SCALE: f64 = 2.0;
pub const URBAN_GNSS_MULTIPATH_TAU_S: f64 = 20.0;
/// Serde default of the field (the config file's too).
pub fn default_gnss_multipath_std_scale() -> f64 {
    DEFAULT_GNSS_MULTIPATH_STD_SCALE
}
/// Serde default of the field (the config file's too).
pub fn default_gnss_multipath_tau_s() -> f64 {
    DEFAULT_GNSS_MULTIPATH_TAU_S
}
/// Serde default of the field (the config file's too).
pub fn default_gnss_fault_step_chi2() -> f64 {
    DEFAULT_GNSS_FAULT_STEP_CHI2
}
/// Serde default of the field (the config file's too).
pub fn default_gnss_fault_drift_m() -> f64 {
    DEFAULT_GNSS_FAULT_DRIFT_M
}
/// Serde default of the field (the config file's too).
pub fn default_gnss_fault_max_s() -> f64 {
    DEFAULT_GNSS_FAULT_MAX_S
}

/// Which updates run and with what noise.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct UpdateParams {
    /// Multiplier on the receiver-reported σ, per solution type (index: `SolutionType`).
    pub gnss_std_scale: [f64; SolutionType::COUNT],
    /// Floor on the reported σ, m (guards against receivers that report 0).
    pub gnss_std_floor_m: f64,
    /// χ² gate on the GNSS innovation (3 DoF). 0 = gate off (default, as in the paper).
    pub gnss_gate_chi2: f64,
    /// Inflate R instead of rejecting when the gate trips (R × NIS/gate), if true.
    pub gnss_gate_inflate: bool,
    /// GNSS quality judgment (`ekf::Gate::Igg3`): each fix's NIS (3 DoF) against the INS
    /// prediction with the filter's own covariance; full weight up to this χ² value, 0 = off.
    /// A χ² gate (`gnss_gate_chi2` > 0) takes its place.
    #[serde(default = "default_gnss_robust_k0_chi2")]
    pub gnss_robust_k0_chi2: f64,
    /// Down-weighted up to this χ² value, excluded beyond it.
    #[serde(default = "default_gnss_robust_k1_chi2")]
    pub gnss_robust_k1_chi2: f64,
    /// After this many consecutive fixes excluded by the judgment, the next ones are taken
    /// Huber-style (R × NIS/k0²) until one is accepted again: the way back when the filter
    /// rather than the fixes is wrong. 0 = never (a run of `GATE_STORM_LEN` exclusions then
    /// flags a gate storm).
    #[serde(default = "default_gnss_robust_way_back_n")]
    pub gnss_robust_way_back_n: u32,
    /// The way back's pull bounded also where the filter's own variance dominates the
    /// innovation's (`ekf::Gate::Igg3`'s `bounded`): right for a navigation-grade INS, whose
    /// grown P after a run of exclusions is still a good one and the fixes that disagree are
    /// wrong; wrong for a consumer IMU after a bad alignment, whose tight P is not (the
    /// bounded pull then cannot catch it up: the simulated urban drive on an ADIS16465 goes
    /// from 12 m to 570 m 2D RMSE). Off by default: alone it is mixed on the urban drive (seeds
    /// 3 and 13 worse); with the fixes' Gauss-Markov error modelled it is what bounds the
    /// maxima there.
    #[serde(default)]
    pub gnss_robust_way_back_bounded: bool,
    /// The fault track of the judgment: a fix whose innovation steps from the previous fix's
    /// post-update residual (what the fixes moved against what the INS moved) by more than
    /// this χ² (2 DoF, horizontal, with both fixes' R and the INS's covariance growth between
    /// them), while the previous fix agreed with the filter and this one does not, starts a
    /// fault: the fixes on its track are excluded, with no way back, until one agrees with
    /// the filter, the track drifts from the filter by `gnss_fault_drift_m`, or
    /// `gnss_fault_max_s` have passed. 0 = off.
    #[serde(default = "default_gnss_fault_step_chi2")]
    pub gnss_fault_step_chi2: f64,
    #[serde(default = "default_gnss_fault_drift_m")]
    pub gnss_fault_drift_m: f64,
    #[serde(default = "default_gnss_fault_max_s")]
    pub gnss_fault_max_s: f64,
    /// The fixes' own noise, learned per solution type (`filter_core::GnssNoiseLearned`):
    /// a scale on the reported variance and the lag-1 correlation of consecutive fixes' errors,
    /// exponential averages over this many fixes, learned only where the filter's own variance
    /// is small beside the fix's. Receivers' σ are inputs, not truth: an urban float fix
    /// reports 0.25 m where its multipath is 0.45 m and lasts 20 s. 0 = off (R as reported).
    #[serde(default = "default_gnss_std_learn_fixes")]
    pub gnss_std_learn_fixes: f64,
    /// The fixes' own slowly varying error (multipath, the RTK float solution's ambiguity
    /// residual) as a first-order Gauss-Markov state (`state::MP`, north and east): its σ is
    /// this many times the fix's horizontal σ as weighted (reported, floored, times
    /// `gnss_std_scale`), its correlation time `gnss_multipath_tau_s`; a new solution type
    /// starts it afresh. The fix then measures position + this error, and the INS tells the
    /// two apart. 0 (either) = off: the fixes' errors are white and the state stays zero.
    #[serde(default = "default_gnss_multipath_std_scale")]
    pub gnss_multipath_std_scale: f64,
    #[serde(default = "default_gnss_multipath_tau_s")]
    pub gnss_multipath_tau_s: f64,
    /// Enable non-holonomic constraint, its σ (m/s) and the rate at which it is applied (Hz).
    pub nhc_enabled: bool,
    pub nhc_std_m_s: f64,
    pub nhc_rate_hz: f64,
    /// Minimum speed for NHC, m/s (below it the vehicle may be turning on the spot / static).
    pub nhc_min_speed_m_s: f64,
    /// ZUPT when static, its σ (m/s).
    pub zupt_enabled: bool,
    pub zupt_std_m_s: f64,
    /// ZIHR when static, its σ on the heading change over one interval (rad).
    pub zihr_enabled: bool,
    pub zihr_std_rad: f64,
    /// Interval between ZUPT/ZIHR updates while static, s.
    pub static_update_interval_s: f64,
}

impl UpdateParams {
    /// The GNSS judgment is in force: on (`gnss_robust_k0_chi2` > 0) and no χ² gate in its
    /// place (`gnss_gate_chi2` > 0).
    pub fn gnss_judged(&self) -> bool {
        self.gnss_gate_chi2 <= 0.0 && self.gnss_robust_k0_chi2 > 0.0
    }
}

impl Default for UpdateParams {
    fn default() -> Self {
        UpdateParams {
            gnss_std_scale: [1.0; SolutionType::COUNT],
            gnss_std_floor_m: 0.002,
            gnss_gate_chi2: 0.0,
            gnss_gate_inflate: false,
            gnss_robust_k0_chi2: DEFAULT_GNSS_ROBUST_K0_CHI2,
            gnss_robust_k1_chi2: DEFAULT_GNSS_ROBUST_K1_CHI2,
            gnss_robust_way_back_n: DEFAULT_GNSS_ROBUST_WAY_BACK_N,
            gnss_robust_way_back_bounded: false,
            gnss_fault_step_chi2: DEFAULT_GNSS_FAULT_STEP_CHI2,
            gnss_fault_drift_m: DEFAULT_GNSS_FAULT_DRIFT_M,
            gnss_fault_max_s: DEFAULT_GNSS_FAULT_MAX_S,
            gnss_std_learn_fixes: DEFAULT_GNSS_STD_LEARN_FIXES,
            gnss_multipath_std_scale: DEFAULT_GNSS_MULTIPATH_STD_SCALE,
            gnss_multipath_tau_s: DEFAULT_GNSS_MULTIPATH_TAU_S,
            nhc_enabled: false,
            nhc_std_m_s: 0.1,
            nhc_rate_hz: 1.0,
            nhc_min_speed_m_s: 1.0,
            zupt_enabled: false,
            zupt_std_m_s: 0.01,
            zihr_enabled: false,
            zihr_std_rad: 0.01 * DEG,
            static_update_interval_s: 1.0,
        }
    }
}

/// Everything one filter instance needs besides the data and the initial state.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FilterParams {
    pub imu_noise: ImuNoise,
    pub updates: UpdateParams,
    pub static_detect: StaticDetect,
    /// GNSS antenna position in the body frame (forward-right-down), m.
    pub lever_arm_body_m: [f64; 3],
    /// Vehicle-frame-from-body mounting angles (roll, pitch, yaw), rad, used by NHC.
    pub vehicle_from_body_rpy_rad: [f64; 3],
    /// IMU time offset τ, s: the filter uses sample i at `t_stamped(i) − τ`.
    /// A positive τ means the MCU stamps the samples τ late.
    pub imu_time_offset_s: f64,
}

impl Default for FilterParams {
    fn default() -> Self {
        FilterParams {
            imu_noise: ImuNoise::kf_gins_demo(),
            updates: UpdateParams::default(),
            static_detect: StaticDetect::default(),
            lever_arm_body_m: [0.0; 3],
            vehicle_from_body_rpy_rad: [0.0; 3],
            imu_time_offset_s: 0.0,
        }
    }
}

/// Initial state and its uncertainty, as KF-GINS takes it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct InitialState {
    pub nav: crate::types::NavState,
    pub pos_std_ned_m: [f64; 3],
    pub vel_std_ned_m_s: [f64; 3],
    /// Roll, pitch, yaw σ, rad.
    pub att_std_rad: [f64; 3],
    pub gyro_bias_rad_s: [f64; 3],
    pub accel_bias_m_s2: [f64; 3],
    pub gyro_scale: [f64; 3],
    pub accel_scale: [f64; 3],
    /// σ of the initial IMU errors; `None` = the Gauss-Markov σ of `ImuNoise`.
    pub gyro_bias_std_rad_s: Option<[f64; 3]>,
    pub accel_bias_std_m_s2: Option<[f64; 3]>,
    pub gyro_scale_std: Option<[f64; 3]>,
    pub accel_scale_std: Option<[f64; 3]>,
}

impl InitialState {
    /// A state with the given σ, zero initial IMU errors, and IMU-error σ taken from the noise
    /// model (as KF-GINS does when `initbgstd` etc. are absent).
    pub fn new(
        nav: crate::types::NavState,
        pos_std_ned_m: [f64; 3],
        vel_std_ned_m_s: [f64; 3],
        att_std_rad: [f64; 3],
    ) -> Self {
        InitialState {
            nav,
            pos_std_ned_m,
            vel_std_ned_m_s,
            att_std_rad,
            gyro_bias_rad_s: [0.0; 3],
            accel_bias_m_s2: [0.0; 3],
            gyro_scale: [0.0; 3],
            accel_scale: [0.0; 3],
            gyro_bias_std_rad_s: None,
            accel_bias_std_m_s2: None,
            gyro_scale_std: None,
            accel_scale_std: None,
        }
    }

    /// With the KF-GINS demo configuration's initial σ (5/4/8 mm, 3/4/4 mm/s, 0.003/0.003/0.023°).
    pub fn with_kf_gins_demo_std(nav: crate::types::NavState) -> Self {
        Self::new(nav, [0.005, 0.004, 0.008], [0.003, 0.004, 0.004], [0.003 * DEG, 0.003 * DEG, 0.023 * DEG])
    }
}
