//! Conversions to the workbench's types: GNSS fixes, IMU increments, reference navigation
//! states. Every record that is not converted is listed with its byte offset and reason.
//!
//! # Frames
//! The workbench's body frame is forward-right-down (FRD) and its navigation frame NED.
//! NovAtel SPAN outputs (INSPVA*, CORRIMU*) use the *vehicle* frame x right, y forward, z up
//! (RFU). The map RFU → FRD is a proper rotation: `frd = [y, x, −z]` ([`frd_from_rfu`]), and
//! rotation increments (axial vectors) map the same way.
//!
//! # Attitude
//! NovAtel's roll is a right-handed rotation about the vehicle's forward axis (right side down
//! positive), pitch a right-handed rotation about the right axis (nose up positive), azimuth
//! the heading clockwise from true north; the rotation from local level to the vehicle is
//! applied azimuth, then pitch, then roll. Expressed with an FRD body that is exactly the ZYX
//! sequence yaw (about down), pitch (about the new right axis), roll (about the new forward
//! axis) of `ned_from_body`, with the same signs: `rpy = [roll, pitch, azimuth]` converted to
//! radians, yaw wrapped to (−π, π].
//!
//! # RAWIMU axes
//! RAWIMU/RAWIMUS/RAWIMUSX counts are in the IMU's own (enclosure) frame, written z, −y, x.
//! [`RawImuConfig::frd_from_imu`] maps that frame to the body; the default assumes the
//! enclosure axes are x right, y forward, z up (NovAtel's marking with zero rotation
//! configured), i.e. [`frd_from_rfu`]. An IMU mounted otherwise needs its own matrix.

use crate::enums::{ImuType, InsStatus, PositionType, SolutionStatus};
use crate::messages::Body;
use crate::{gps_seconds, NovatelError, NovatelLog};
use egi_kernels::{GnssFix, ImuSample, NavState, SolutionType};
use nalgebra::{Matrix3, Vector3};
use std::collections::BTreeMap;
use std::f64::consts::PI;

/// A converted series plus what was left out.
#[derive(Clone, Debug, PartialEq)]
pub struct Converted<T> {
    pub items: Vec<T>,
    pub skipped: Vec<SkippedRecord>,
}

/// A message that was not converted.
#[derive(Clone, Debug, PartialEq)]
pub struct SkippedRecord {
    /// Byte offset of the message in the log.
    pub offset: usize,
    pub name: String,
    pub reason: String,
}

impl<T> Default for Converted<T> {
    fn default() -> Self {
        Converted { items: Vec::new(), skipped: Vec::new() }
    }
}

impl<T> Converted<T> {
    /// Skipped records per reason.
    pub fn skip_counts(&self) -> BTreeMap<String, usize> {
        let mut m = BTreeMap::new();
        for s in &self.skipped {
            *m.entry(s.reason.clone()).or_insert(0) += 1;
        }
        m
    }
}

/// The 3×3 matrix taking RFU (x right, y forward, z up) vectors to FRD.
pub fn frd_from_rfu() -> [[f64; 3]; 3] {
    [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]
}

fn apply(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

fn wrap_pi(a: f64) -> f64 {
    let mut x = a % (2.0 * PI);
    if x > PI {
        x -= 2.0 * PI;
    } else if x <= -PI {
        x += 2.0 * PI;
    }
    x
}

/// NovAtel position type → the workbench's solution type, or why it is not a GNSS fix.
pub fn solution_type(t: PositionType) -> Result<SolutionType, String> {
    use PositionType as P;
    match t {
        P::NARROW_INT | P::L1_INT | P::WIDE_INT => Ok(SolutionType::RtkFixed),
        P::NARROW_FLOAT | P::L1_FLOAT | P::IONOFREE_FLOAT => Ok(SolutionType::RtkFloat),
        P::PSRDIFF | P::WAAS | P::PPP | P::PPP_BASIC => Ok(SolutionType::Dgnss),
        P::SINGLE | P::PPP_CONVERGING | P::PPP_BASIC_CONVERGING => Ok(SolutionType::Single),
        P::NONE => Err("position type NONE".into()),
        t if t.name().is_some_and(|n| n.starts_with("INS")) || t == P::RTK_DIRECT_INS => {
            Err(format!("position type {t} is INS-aided, not a GNSS fix (log BESTGNSSPOS)"))
        }
        t => Err(format!("position type {t} is not a GNSS position fix")),
    }
}

/// Which position log feeds the GNSS channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GnssSource {
    /// BESTGNSSPOS when the log has any (GNSS-only on a SPAN system), else BESTPOS.
    Auto,
    BestPos,
    BestGnssPos,
}

/// Which INS log gives the reference trajectory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NavSource {
    /// Whichever of INSPVA(+INSPVAS) and INSPVAX has more messages.
    Auto,
    /// INSPVA and INSPVAS.
    Inspva,
    Inspvax,
}

/// Which corrected-IMU log gives increments.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CorrImuSource {
    /// Whichever of the three has the most messages.
    Auto,
    /// CORRIMUDATA and CORRIMUDATAS.
    CorrImuData,
    ImuRateCorrImus,
    CorrImus,
}

/// RAWIMU scale factors as increments: one LSB of a gyro count is `gyro_rad_per_lsb` of angle,
/// one LSB of an accelerometer count `accel_m_s_per_lsb` of velocity, per sample at `rate_hz`.
/// For IMUs whose counts are rates (Epson), the table entry already divides by the rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImuScale {
    pub gyro_rad_per_lsb: f64,
    pub accel_m_s_per_lsb: f64,
    pub rate_hz: f64,
}

const FT_M: f64 = 0.3048;
const DEG: f64 = PI / 180.0;

impl ImuScale {
    /// NovAtel's documented RAWIMU scale factors for common IMU types (OEM7 manual, RAWIMUSX
    /// "Raw IMU Scale Factors" table). `None` for a type not in this table: pass a custom
    /// [`ImuScale`] (e.g. for the IMU1000, from its interface control document).
    pub fn for_type(t: ImuType) -> Option<ImuScale> {
        use ImuType as T;
        let honeywell =
            ImuScale { gyro_rad_per_lsb: 2f64.powi(-33), accel_m_s_per_lsb: 2f64.powi(-27) * FT_M, rate_hz: 100.0 };
        Some(match t {
            T::HG1700_AG11
            | T::HG1700_AG17
            | T::HG1700_AG58
            | T::HG1700_AG62
            | T::HG1900_CA29
            | T::HG1900_CA50
            | T::HG1930_AA99
            | T::HG1930_CA50
            | T::HG4930_AN01
            | T::HG4930_AN04 => honeywell,
            T::LN200 => {
                ImuScale { gyro_rad_per_lsb: 2f64.powi(-19), accel_m_s_per_lsb: 2f64.powi(-14), rate_hz: 200.0 }
            }
            T::IMAR_FSAS => ImuScale {
                gyro_rad_per_lsb: 0.1 * 2f64.powi(-8) * DEG / 3600.0,
                accel_m_s_per_lsb: 0.05 * 2f64.powi(-15),
                rate_hz: 200.0,
            },
            T::ISA100C => ImuScale { gyro_rad_per_lsb: 1.0e-9, accel_m_s_per_lsb: 2.0e-8, rate_hz: 200.0 },
            T::STIM300 | T::STIM300D => {
                ImuScale { gyro_rad_per_lsb: 2f64.powi(-21) * DEG, accel_m_s_per_lsb: 2f64.powi(-22), rate_hz: 125.0 }
            }
            T::ADIS16488 => ImuScale {
                gyro_rad_per_lsb: 720.0 / 2f64.powi(31) * DEG,
                accel_m_s_per_lsb: 200.0 / 2f64.powi(31),
                rate_hz: 200.0,
            },
            // Rate outputs: (0.008/65536) deg/s and (0.200/65536) mg per LSB, per sample.
            T::EPSON_G320 | T::EPSON_G320_200HZ => {
                let rate_hz = if t == T::EPSON_G320 { 125.0 } else { 200.0 };
                ImuScale {
                    gyro_rad_per_lsb: 0.008 / 65536.0 * DEG / rate_hz,
                    accel_m_s_per_lsb: 0.200 / 65536.0 * 9.806_65e-3 / rate_hz,
                    rate_hz,
                }
            }
            _ => return None,
        })
    }
}

/// How to turn RAWIMU counts into increments.
#[derive(Clone, Debug, PartialEq)]
pub struct RawImuConfig {
    /// IMU type to use; `None`: RAWIMUSX's own field, else the log's INSCONFIG.
    pub imu_type: Option<ImuType>,
    /// Custom scale factors; override the table (required for an IMU the table lacks).
    pub scale: Option<ImuScale>,
    /// Body (FRD) from IMU enclosure axes. Default [`frd_from_rfu`].
    pub frd_from_imu: [[f64; 3]; 3],
}

impl Default for RawImuConfig {
    fn default() -> Self {
        RawImuConfig { imu_type: None, scale: None, frd_from_imu: frd_from_rfu() }
    }
}

fn ins_usable(s: InsStatus) -> Result<(), String> {
    match s {
        InsStatus::INS_SOLUTION_GOOD
        | InsStatus::INS_ALIGNMENT_COMPLETE
        | InsStatus::INS_HIGH_VARIANCE
        | InsStatus::INS_SOLUTION_FREE => Ok(()),
        s => Err(format!("INS status {s}")),
    }
}

impl NovatelLog {
    /// BESTPOS or BESTGNSSPOS as GNSS fixes: ellipsoidal height (`height + undulation`), σ
    /// lat/lon/height as north/east/down, time in continuous GPS seconds. Skipped: solution
    /// status other than SOL_COMPUTED, position types that are not GNSS fixes (NONE, INS-aided,
    /// FIXEDPOS…), datums other than WGS84.
    pub fn gnss_fixes(&self, source: GnssSource) -> Converted<GnssFix> {
        let name = match source {
            GnssSource::BestPos => "BESTPOS",
            GnssSource::BestGnssPos => "BESTGNSSPOS",
            GnssSource::Auto => {
                if self.count("BESTGNSSPOS") > 0 {
                    "BESTGNSSPOS"
                } else {
                    "BESTPOS"
                }
            }
        };
        let mut out = Converted::default();
        for m in self.by_name(name) {
            let (Body::BestPos(p), Some(t)) = (&m.body, m.gps_time()) else { continue };
            let skip = |reason: String| SkippedRecord { offset: m.offset, name: name.to_string(), reason };
            if p.sol_status != SolutionStatus::SOL_COMPUTED {
                out.skipped.push(skip(format!("solution status {}", p.sol_status)));
                continue;
            }
            if p.datum != crate::enums::Datum::WGS84 {
                out.skipped.push(skip(format!("datum {} is not WGS84", p.datum)));
                continue;
            }
            match solution_type(p.pos_type) {
                Ok(solution) => out.items.push(GnssFix {
                    t_s: t.seconds(),
                    lat_rad: p.lat_deg * DEG,
                    lon_rad: p.lon_deg * DEG,
                    h_m: p.hgt_msl_m + p.undulation_m as f64,
                    std_ned_m: [p.lat_std_m as f64, p.lon_std_m as f64, p.hgt_std_m as f64],
                    solution,
                }),
                Err(why) => out.skipped.push(skip(why)),
            }
        }
        out
    }

    /// INSPVA/INSPVAS or INSPVAX as navigation states (see the module docs for the attitude
    /// mapping). Time: the message's own week/seconds for INSPVA(S), the header for INSPVAX.
    /// Skipped: INS status other than SOLUTION_GOOD, ALIGNMENT_COMPLETE, HIGH_VARIANCE,
    /// SOLUTION_FREE.
    pub fn nav_states(&self, source: NavSource) -> Converted<NavState> {
        let use_x = match source {
            NavSource::Inspva => false,
            NavSource::Inspvax => true,
            NavSource::Auto => self.count("INSPVAX") > self.count("INSPVA") + self.count("INSPVAS"),
        };
        let mut out = Converted::default();
        for m in &self.messages {
            let (status, nav) = match (&m.body, use_x) {
                (Body::Inspva(p), false) => (
                    p.ins_status,
                    NavState {
                        t_s: gps_seconds(p.week, p.seconds_of_week),
                        lat_rad: p.lat_deg * DEG,
                        lon_rad: p.lon_deg * DEG,
                        h_m: p.height_ellipsoid_m,
                        vel_ned_m_s: [p.north_vel_m_s, p.east_vel_m_s, -p.up_vel_m_s],
                        rpy_rad: [p.roll_deg * DEG, p.pitch_deg * DEG, wrap_pi(p.azimuth_deg * DEG)],
                    },
                ),
                (Body::Inspvax(p), true) => {
                    let Some(t) = m.gps_time() else { continue };
                    (
                        p.ins_status,
                        NavState {
                            t_s: t.seconds(),
                            lat_rad: p.lat_deg * DEG,
                            lon_rad: p.lon_deg * DEG,
                            h_m: p.height_msl_m + p.undulation_m as f64,
                            vel_ned_m_s: [p.north_vel_m_s, p.east_vel_m_s, -p.up_vel_m_s],
                            rpy_rad: [p.roll_deg * DEG, p.pitch_deg * DEG, wrap_pi(p.azimuth_deg * DEG)],
                        },
                    )
                }
                _ => continue,
            };
            match ins_usable(status) {
                Ok(()) => out.items.push(nav),
                Err(reason) => out.skipped.push(SkippedRecord { offset: m.offset, name: m.name.to_string(), reason }),
            }
        }
        out
    }

    /// RAWIMU, RAWIMUS, RAWIMUX, RAWIMUSX as FRD increments. Scale factors: `cfg.scale`, else
    /// the table entry of `cfg.imu_type`, RAWIMUSX's IMU type, or the log's INSCONFIG. Error
    /// when a log with raw IMU data has none of these.
    pub fn raw_imu(&self, cfg: &RawImuConfig) -> Result<Converted<ImuSample>, NovatelError> {
        let insconfig_type = self.messages.iter().rev().find_map(|m| match &m.body {
            Body::InsConfig(c) => Some(c.imu_type),
            _ => None,
        });
        let context = self.source.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "<bytes>".into());
        let mut out = Converted::default();
        for m in &self.messages {
            let (week, sow, own_type, counts) = match &m.body {
                Body::RawImu(r) => (
                    r.week,
                    r.seconds_of_week,
                    None,
                    [r.x_accel_lsb, r.neg_y_accel_lsb, r.z_accel_lsb, r.x_gyro_lsb, r.neg_y_gyro_lsb, r.z_gyro_lsb],
                ),
                Body::RawImuX(r) => (
                    r.week as u32,
                    r.seconds_of_week,
                    Some(r.imu_type),
                    [r.x_accel_lsb, r.neg_y_accel_lsb, r.z_accel_lsb, r.x_gyro_lsb, r.neg_y_gyro_lsb, r.z_gyro_lsb],
                ),
                _ => continue,
            };
            let scale = match cfg.scale {
                Some(s) => s,
                None => {
                    let t = cfg.imu_type.or(own_type).or(insconfig_type);
                    match t.and_then(ImuScale::for_type) {
                        Some(s) => s,
                        None => {
                            return Err(NovatelError::NoImuScale {
                                context: format!("{context}: {} at byte {}", m.name, m.offset),
                                why: match t {
                                    Some(t) => format!("IMU type {t} is not in the scale-factor table; pass RawImuConfig::scale"),
                                    None => "no IMU type (no RAWIMUSX type field, no INSCONFIG); pass RawImuConfig::imu_type or scale".into(),
                                },
                            })
                        }
                    }
                }
            };
            let [ax, nay, az, gx, ngy, gz] = counts.map(|c| c as f64);
            let dv_imu = [ax * scale.accel_m_s_per_lsb, -nay * scale.accel_m_s_per_lsb, az * scale.accel_m_s_per_lsb];
            let dth_imu = [gx * scale.gyro_rad_per_lsb, -ngy * scale.gyro_rad_per_lsb, gz * scale.gyro_rad_per_lsb];
            out.items.push(ImuSample {
                t_s: gps_seconds(week, sow),
                dtheta_rad: apply(&cfg.frd_from_imu, dth_imu),
                dvel_m_s: apply(&cfg.frd_from_imu, dv_imu),
            });
        }
        Ok(out)
    }

    /// CORRIMUDATA(S), IMURATECORRIMUS or CORRIMUS as FRD increments over each log interval
    /// (vehicle frame RFU mapped by [`frd_from_rfu`]).
    ///
    /// These are NovAtel's *corrected* data: gravity, the earth's rotation and the estimated
    /// sensor errors are removed, so they are not specific force; see
    /// [`restore_gravity_and_earth_rate`] for raw-like increments.
    ///
    /// Scale: CORRIMUDATA and IMURATECORRIMUS carry the increment of *one IMU sample*
    /// (NovAtel: "multiply by the data rate to get rad/s"), CORRIMUS the sum over
    /// `imu_data_count` samples. The increment over a log interval is therefore
    /// `value · imu_rate_hz · dt_log` (CORRIMUS: `value · imu_rate_hz / count · dt_log`), with
    /// `dt_log` the nominal (median) spacing of the log. IMURATECORRIMUS is logged at the IMU
    /// rate and needs no rate. The IMU rate is `imu_rate_hz`, else that of the log's INSCONFIG
    /// IMU type; without either, an error (a 50 Hz CORRIMUDATA from a 100 Hz IMU would
    /// otherwise come out at half its true size: the ProPak6 test log shows exactly that).
    pub fn corrected_imu(
        &self,
        source: CorrImuSource,
        imu_rate_hz: Option<f64>,
    ) -> Result<Converted<ImuSample>, NovatelError> {
        let cd = self.count("CORRIMUDATA") + self.count("CORRIMUDATAS");
        let ir = self.count("IMURATECORRIMUS");
        let cs = self.count("CORRIMUS");
        let source = match source {
            CorrImuSource::Auto if cd >= ir && cd >= cs => CorrImuSource::CorrImuData,
            CorrImuSource::Auto if ir >= cs => CorrImuSource::ImuRateCorrImus,
            CorrImuSource::Auto => CorrImuSource::CorrImus,
            s => s,
        };
        let picked: Vec<&crate::Message> = self
            .messages
            .iter()
            .filter(|m| match source {
                CorrImuSource::CorrImuData => m.name == "CORRIMUDATA" || m.name == "CORRIMUDATAS",
                CorrImuSource::ImuRateCorrImus => m.name == "IMURATECORRIMUS",
                CorrImuSource::CorrImus => m.name == "CORRIMUS",
                CorrImuSource::Auto => false,
            })
            .collect();
        let mut out = Converted::default();
        if picked.is_empty() {
            return Ok(out);
        }
        let time = |m: &crate::Message| match &m.body {
            Body::CorrImuData(c) => Some(gps_seconds(c.week, c.seconds_of_week)),
            _ => m.gps_time().map(|t| t.seconds()),
        };
        let mut dts: Vec<f64> =
            picked.windows(2).filter_map(|w| Some(time(w[1])? - time(w[0])?)).filter(|d| *d > 0.0).collect();
        dts.sort_by(f64::total_cmp);
        let dt_log = dts.get(dts.len() / 2).copied();
        let rate = match (source, imu_rate_hz) {
            (CorrImuSource::ImuRateCorrImus, _) => None,
            (_, Some(r)) => Some(r),
            (_, None) => {
                let t = self.messages.iter().rev().find_map(|m| match &m.body {
                    Body::InsConfig(c) => Some(c.imu_type),
                    _ => None,
                });
                match t.and_then(ImuScale::for_type) {
                    Some(s) => Some(s.rate_hz),
                    None => {
                        return Err(NovatelError::NoImuScale {
                            context: self.source.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "<bytes>".into()),
                            why: format!(
                                "{} needs the IMU data rate (imu_rate_hz), and the log has no INSCONFIG with a known IMU type",
                                picked[0].name
                            ),
                        })
                    }
                }
            }
        };
        let rfu = frd_from_rfu();
        for m in picked {
            let Some(t_s) = time(m) else { continue };
            let skip = |reason: String| SkippedRecord { offset: m.offset, name: m.name.to_string(), reason };
            let (dth, dv, samples) = match &m.body {
                Body::CorrImuData(c) => {
                    ([c.pitch_rad, c.roll_rad, c.yaw_rad], [c.lateral_m_s, c.longitudinal_m_s, c.vertical_m_s], 1.0)
                }
                Body::CorrImus(c) => {
                    if c.imu_data_count == 0 {
                        out.skipped.push(skip("CORRIMUS with imu_data_count 0".into()));
                        continue;
                    }
                    (c.dtheta_rad, c.dvel_m_s, c.imu_data_count as f64)
                }
                _ => continue,
            };
            // Factor from "per `samples` IMU samples" to "per log interval".
            let k = match (rate, dt_log) {
                (None, _) => 1.0,
                (Some(r), Some(dt)) => r * dt / samples,
                (Some(_), None) => {
                    out.skipped.push(skip("a single corrected-IMU message: no log interval".into()));
                    continue;
                }
            };
            out.items.push(ImuSample {
                t_s,
                dtheta_rad: apply(&rfu, dth.map(|x| x * k)),
                dvel_m_s: apply(&rfu, dv.map(|x| x * k)),
            });
        }
        Ok(out)
    }
}

/// Undo NovAtel's gravity and earth-rate correction of a corrected increment over `dt_s`,
/// given the attitude and position at that time: Δθ += C_bn·ω_ie^n·dt, Δv −= C_bn·g^n·dt
/// (g^n = [0, 0, γ] normal gravity). Sensor-error corrections are not undone (they are not in
/// the log). The result approximates an FRD specific-force increment.
pub fn restore_gravity_and_earth_rate(s: &ImuSample, nav: &NavState, dt_s: f64) -> ImuSample {
    let ned_from_body: Matrix3<f64> = egi_kernels::rot::dcm_from_euler(&nav.rpy_rad);
    let body_from_ned = ned_from_body.transpose();
    let w = body_from_ned * egi_kernels::earth::earth_rate_ned_rad_s(nav.lat_rad) * dt_s;
    let g =
        body_from_ned * Vector3::new(0.0, 0.0, egi_kernels::earth::normal_gravity_m_s2(nav.lat_rad, nav.h_m)) * dt_s;
    ImuSample {
        t_s: s.t_s,
        dtheta_rad: [s.dtheta_rad[0] + w.x, s.dtheta_rad[1] + w.y, s.dtheta_rad[2] + w.z],
        dvel_m_s: [s.dvel_m_s[0] - g.x, s.dvel_m_s[1] - g.y, s.dvel_m_s[2] - g.z],
    }
}
