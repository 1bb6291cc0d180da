//! Building a `Trajectory` from a scenario script or from a recorded GNSS track.

use serde::{Deserialize, Serialize};

use egi_kernels::earth;
use egi_kernels::params::DEG;
use egi_kernels::GnssFix;

use super::bspline::UniformSpline;
use super::trajectory::{Stop, Trajectory};
use super::SimError;

/// Start pose of a scripted drive.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartPose {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub h_m: f64,
    pub heading_deg: f64,
    /// GPS time of the start, s (continuous GPS seconds or seconds of week).
    #[serde(default = "default_t0")]
    pub t0_s: f64,
}
fn default_t0() -> f64 {
    456_000.0
}

fn default_decel() -> f64 {
    1.0
}

/// One segment of a scenario script. `env`, when given, switches the GNSS environment
/// ("open-sky", "urban", "tunnel") from the start of this segment on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Segment {
    /// Stand still (speed must be 0).
    Static {
        duration_s: f64,
        #[serde(default)]
        env: Option<String>,
    },
    /// Change speed with a smooth (raised-cosine) acceleration profile of peak `accel_m_s2`.
    Accelerate {
        to_speed_m_s: f64,
        accel_m_s2: f64,
        #[serde(default)]
        env: Option<String>,
    },
    /// Keep speed and heading for a distance.
    Cruise {
        distance_m: f64,
        #[serde(default)]
        env: Option<String>,
    },
    /// Turn by an angle (positive = right, clockwise seen from above) at a peak yaw rate.
    Turn {
        angle_deg: f64,
        rate_deg_s: f64,
        #[serde(default)]
        env: Option<String>,
    },
    /// Decelerate to standstill (peak `decel_m_s2`), then stand for `hold_s`.
    Stop {
        #[serde(default = "default_decel")]
        decel_m_s2: f64,
        #[serde(default)]
        hold_s: f64,
        #[serde(default)]
        env: Option<String>,
    },
    /// Change height by `height_m` over a path length of `distance_m` at the current speed.
    Climb {
        height_m: f64,
        distance_m: f64,
        #[serde(default)]
        env: Option<String>,
    },
}

impl Segment {
    pub fn env(&self) -> Option<&str> {
        match self {
            Segment::Static { env, .. }
            | Segment::Accelerate { env, .. }
            | Segment::Cruise { env, .. }
            | Segment::Turn { env, .. }
            | Segment::Stop { env, .. }
            | Segment::Climb { env, .. } => env.as_deref(),
        }
    }
}

/// Raised-cosine trapezoid: rises 0 → p over `ramp`, holds for `hold`, falls back over `ramp`.
#[derive(Clone, Copy, Debug)]
struct Trapezoid {
    p: f64,
    ramp: f64,
    hold: f64,
}

impl Trapezoid {
    /// Integral `area` at peak `p` (signs follow `area`) with a ramp of at most `max_ramp`.
    fn with_area(area: f64, peak: f64, max_ramp: f64) -> Trapezoid {
        let a = area.abs();
        let pk = peak.abs();
        let ramp = max_ramp.min(a / pk);
        Trapezoid { p: pk * area.signum(), ramp, hold: a / pk - ramp }
    }
    fn duration(&self) -> f64 {
        2.0 * self.ramp + self.hold
    }
    fn value(&self, tau: f64) -> f64 {
        let pi = std::f64::consts::PI;
        if tau <= 0.0 {
            0.0
        } else if tau < self.ramp {
            self.p * 0.5 * (1.0 - (pi * tau / self.ramp).cos())
        } else if tau <= self.ramp + self.hold {
            self.p
        } else if tau < self.duration() {
            let u = tau - self.ramp - self.hold;
            self.p * 0.5 * (1.0 + (pi * u / self.ramp).cos())
        } else {
            0.0
        }
    }
    fn integral(&self, tau: f64) -> f64 {
        let pi = std::f64::consts::PI;
        let r = self.ramp;
        if tau <= 0.0 {
            0.0
        } else if tau < r {
            self.p * (0.5 * tau - r / (2.0 * pi) * (pi * tau / r).sin())
        } else if tau <= r + self.hold {
            self.p * (0.5 * r + (tau - r))
        } else if tau < self.duration() {
            let u = tau - r - self.hold;
            self.p * (0.5 * r + self.hold + 0.5 * u + r / (2.0 * pi) * (pi * u / r).sin())
        } else {
            self.p * (r + self.hold)
        }
    }
}

#[derive(Clone, Copy, Debug)]
enum PieceKind {
    Hold,
    Speed(Trapezoid),
    Yaw(Trapezoid),
    Climb(Trapezoid),
}

#[derive(Clone, Copy, Debug)]
struct Piece {
    t0: f64,
    dur: f64,
    speed0: f64,
    yaw0: f64,
    kind: PieceKind,
}

impl Piece {
    /// (path speed, yaw, vertical speed up) at absolute time t.
    fn at(&self, t: f64) -> (f64, f64, f64) {
        let tau = (t - self.t0).clamp(0.0, self.dur);
        match self.kind {
            PieceKind::Hold => (self.speed0, self.yaw0, 0.0),
            PieceKind::Speed(z) => (self.speed0 + z.integral(tau), self.yaw0, 0.0),
            PieceKind::Yaw(z) => (self.speed0, self.yaw0 + z.integral(tau), 0.0),
            PieceKind::Climb(z) => (self.speed0, self.yaw0, z.value(tau)),
        }
    }
}

/// A scripted drive as produced by `script_samples`: dense samples and exact stop intervals.
pub struct ScriptPath {
    pub t_s: Vec<f64>,
    pub ned_m: Vec<[f64; 3]>,
    pub yaw_rad: Vec<f64>,
    pub pitch_rad: Vec<f64>,
    pub stops_s: Vec<[f64; 2]>,
    /// (start time, environment) switches, first at the start.
    pub envs: Vec<(f64, String)>,
    pub t_end_s: f64,
    pub distance_m: f64,
}

/// Integrate a script (unicycle model: path speed, yaw, climb rate) into dense samples.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
pub fn script_samples(start: &StartPose, segments: &[Segment], initial_env: &str) -> Result<ScriptPath, SimError> {
    let bad = |i: usize, msg: String| SimError::Script { segment: i, msg };
    let mut pieces = Vec::new();
    let mut t = start.t0_s;
    let mut speed = 0.0;
    let mut yaw = start.heading_deg * DEG;
    let mut envs = vec![(t, initial_env.to_string())];
    let mut stops: Vec<[f64; 2]> = Vec::new();
    let add_stop = |a: f64, b: f64, stops: &mut Vec<[f64; 2]>| {
        if b <= a {
            return;
        }
        if let Some(last) = stops.last_mut() {
            if (last[1] - a).abs() < 1e-9 {
                last[1] = b;
                return;
            }
        }
        stops.push([a, b]);
    };
    for (i, seg) in segments.iter().enumerate() {
        if let Some(e) = seg.env() {
            if crate::presets::gnss_env_model(e).is_none() {
                return Err(bad(i, format!("unknown GNSS environment {e:?}")));
            }
            envs.push((t, e.to_string()));
        }
        let pos = |x: f64, what: &str| -> Result<f64, SimError> {
            if x.is_finite() && x > 0.0 {
                Ok(x)
            } else {
                Err(bad(i, format!("{what} must be positive and finite, got {x}")))
            }
        };
        let moving = |speed: f64| -> Result<(), SimError> {
            if speed > 0.0 {
                Ok(())
            } else {
                Err(bad(i, "the vehicle is standing; accelerate first".into()))
            }
        };
        match seg {
            Segment::Static { duration_s, .. } => {
                let d = pos(*duration_s, "duration_s")?;
                if speed != 0.0 {
                    return Err(bad(i, format!("static while moving at {speed} m/s; add a stop first")));
                }
                pieces.push(Piece { t0: t, dur: d, speed0: 0.0, yaw0: yaw, kind: PieceKind::Hold });
                add_stop(t, t + d, &mut stops);
                t += d;
            }
            Segment::Accelerate { to_speed_m_s, accel_m_s2, .. } => {
                let a = pos(*accel_m_s2, "accel_m_s2")?;
                if !(to_speed_m_s.is_finite() && *to_speed_m_s >= 0.0) {
                    return Err(bad(i, format!("to_speed_m_s must be ≥ 0, got {to_speed_m_s}")));
                }
                let dv = to_speed_m_s - speed;
                if dv == 0.0 {
                    continue;
                }
                let z = Trapezoid::with_area(dv, a, 2.0);
                pieces.push(Piece { t0: t, dur: z.duration(), speed0: speed, yaw0: yaw, kind: PieceKind::Speed(z) });
                t += z.duration();
                speed = *to_speed_m_s;
            }
            Segment::Cruise { distance_m, .. } => {
                let d = pos(*distance_m, "distance_m")?;
                moving(speed)?;
                pieces.push(Piece { t0: t, dur: d / speed, speed0: speed, yaw0: yaw, kind: PieceKind::Hold });
                t += d / speed;
            }
            Segment::Turn { angle_deg, rate_deg_s, .. } => {
                let r = pos(*rate_deg_s, "rate_deg_s")?;
                moving(speed)?;
                if !angle_deg.is_finite() || *angle_deg == 0.0 {
                    return Err(bad(i, format!("angle_deg must be non-zero, got {angle_deg}")));
                }
                let z = Trapezoid::with_area(angle_deg * DEG, r * DEG, 2.0);
                pieces.push(Piece { t0: t, dur: z.duration(), speed0: speed, yaw0: yaw, kind: PieceKind::Yaw(z) });
                t += z.duration();
                yaw += angle_deg * DEG;
            }
            Segment::Stop { decel_m_s2, hold_s, .. } => {
                let a = pos(*decel_m_s2, "decel_m_s2")?;
                if speed > 0.0 {
                    let z = Trapezoid::with_area(-speed, a, 2.0);
                    pieces.push(Piece {
                        t0: t,
                        dur: z.duration(),
                        speed0: speed,
                        yaw0: yaw,
                        kind: PieceKind::Speed(z),
                    });
                    t += z.duration();
                    speed = 0.0;
                }
                if *hold_s > 0.0 {
                    pieces.push(Piece { t0: t, dur: *hold_s, speed0: 0.0, yaw0: yaw, kind: PieceKind::Hold });
                    add_stop(t, t + hold_s, &mut stops);
                    t += hold_s;
                } else if !(*hold_s >= 0.0) {
                    return Err(bad(i, format!("hold_s must be ≥ 0, got {hold_s}")));
                }
            }
            Segment::Climb { height_m, distance_m, .. } => {
                let d = pos(*distance_m, "distance_m")?;
                moving(speed)?;
                let dur = d / speed;
                let ramp = (dur / 3.0).min(3.0);
                let p = height_m / (dur - ramp);
                if p.abs() >= 0.5 * speed {
                    return Err(bad(i, format!("climb of {height_m} m over {d} m is too steep")));
                }
                let z = Trapezoid { p, ramp, hold: dur - 2.0 * ramp };
                pieces.push(Piece { t0: t, dur, speed0: speed, yaw0: yaw, kind: PieceKind::Climb(z) });
                t += dur;
            }
        }
    }
    if pieces.is_empty() {
        return Err(SimError::Script { segment: 0, msg: "the script has no segments".into() });
    }
    // Integrate Ṅ = s cosθ cosψ, Ė = s cosθ sinψ, Ḋ = −v_up on a fine grid (RK4 with time-only
    // integrands = Simpson's rule), keeping every 5th point (10 Hz).
    let t0 = start.t0_s;
    let t_end = t;
    let step = 0.02;
    let n_steps = ((t_end - t0) / step).ceil() as usize;
    let mut k_piece = 0usize;
    let mut state_at = |tt: f64| -> (f64, f64, f64) {
        while k_piece + 1 < pieces.len() && tt >= pieces[k_piece + 1].t0 {
            k_piece += 1;
        }
        while k_piece > 0 && tt < pieces[k_piece].t0 {
            k_piece -= 1;
        }
        pieces[k_piece].at(tt)
    };
    let rate = |s: f64, y: f64, vu: f64| -> [f64; 3] {
        let vh = (s * s - vu * vu).max(0.0).sqrt();
        [vh * y.cos(), vh * y.sin(), -vu]
    };
    let mut path = ScriptPath {
        t_s: Vec::new(),
        ned_m: Vec::new(),
        yaw_rad: Vec::new(),
        pitch_rad: Vec::new(),
        stops_s: stops,
        envs,
        t_end_s: t_end,
        distance_m: 0.0,
    };
    let mut p = [0.0f64; 3];
    let mut dist = 0.0;
    let pitch_of = |s: f64, vu: f64| if s > 0.0 { (vu / s).asin() } else { 0.0 };
    for k in 0..=n_steps {
        let ta = (t0 + k as f64 * step).min(t_end);
        let (s0, y0, u0) = state_at(ta);
        if k % 5 == 0 || k == n_steps {
            path.t_s.push(ta);
            path.ned_m.push(p);
            path.yaw_rad.push(y0);
            path.pitch_rad.push(pitch_of(s0, u0));
        }
        if k == n_steps {
            break;
        }
        let tb = (ta + step).min(t_end);
        let h = tb - ta;
        let (s1, y1, u1) = state_at(0.5 * (ta + tb));
        let (s2, y2, u2) = state_at(tb);
        let (r0, r1, r2) = (rate(s0, y0, u0), rate(s1, y1, u1), rate(s2, y2, u2));
        for j in 0..3 {
            p[j] += h / 6.0 * (r0[j] + 4.0 * r1[j] + r2[j]);
        }
        dist += h / 6.0 * (s0 + 4.0 * s1 + s2);
        if tb >= t_end {
            path.t_s.push(tb);
            path.ned_m.push(p);
            path.yaw_rad.push(y2);
            path.pitch_rad.push(pitch_of(s2, u2));
            break;
        }
    }
    path.distance_m = dist;
    Ok(path)
}

/// Options of the spline fit.
#[derive(Clone, Copy, Debug)]
pub struct FitOptions {
    pub knot_step_s: f64,
    /// Penalty weight on third differences of the position coefficients (per unit data weight).
    pub pos_lambda: f64,
    pub angle_lambda: f64,
    pub roll_gain: f64,
}

#[allow(clippy::too_many_arguments)]
fn fit_or_err(
    what: &str,
    t0: f64,
    t1: f64,
    h: f64,
    t: &[f64],
    y: &[f64],
    w: &[f64],
    lambda: f64,
) -> Result<UniformSpline, SimError> {
    UniformSpline::fit(t0, t1, h, t, y, w, lambda)
        .ok_or_else(|| SimError::Fit(format!("the {what} spline fit is singular (no data?)")))
}

/// Build the trajectory of a script: the samples are exact, so the fit is an (almost)
/// interpolating spline; stops are held exactly.
pub fn trajectory_from_script(start: &StartPose, path: &ScriptPath, opts: &FitOptions) -> Result<Trajectory, SimError> {
    let origin = (start.lat_deg * DEG, start.lon_deg * DEG, start.h_m);
    let t0 = path.t_s[0];
    let t1 = path.t_end_s;
    let w = vec![1.0; path.t_s.len()];
    let col = |j: usize| path.ned_m.iter().map(|p| p[j]).collect::<Vec<_>>();
    let h = opts.knot_step_s;
    let north = fit_or_err("north", t0, t1, h, &path.t_s, &col(0), &w, opts.pos_lambda)?;
    let east = fit_or_err("east", t0, t1, h, &path.t_s, &col(1), &w, opts.pos_lambda)?;
    let down = fit_or_err("down", t0, t1, h, &path.t_s, &col(2), &w, opts.pos_lambda)?;
    let yaw = fit_or_err("yaw", t0, t1, h, &path.t_s, &path.yaw_rad, &w, opts.angle_lambda)?;
    let pitch = fit_or_err("pitch", t0, t1, h, &path.t_s, &path.pitch_rad, &w, opts.angle_lambda)?;
    let stops = make_stops(&path.stops_s, 0.5, &north, &east, &down, &yaw, &pitch);
    Ok(Trajectory::new(origin, north, east, down, yaw, pitch, stops, opts.roll_gain, t0, t1))
}

fn make_stops(
    intervals: &[[f64; 2]],
    max_blend_s: f64,
    n: &UniformSpline,
    e: &UniformSpline,
    d: &UniformSpline,
    yaw: &UniformSpline,
    pitch: &UniformSpline,
) -> Vec<Stop> {
    let t_first = n.t0_s;
    let t_last = n.t_end_s();
    intervals
        .iter()
        .filter(|s| s[1] - s[0] >= 1.0)
        .map(|s| {
            let blend = (max_blend_s).min((s[1] - s[0]) / 3.0);
            // a stop at the very start or end of the drive needs no blend on that side
            let blend_in = if s[0] <= t_first + 1e-9 { 0.0 } else { blend };
            let blend_out = if s[1] >= t_last - 1e-9 { 0.0 } else { blend };
            let tm = 0.5 * (s[0] + s[1]);
            Stop {
                t_start_s: s[0],
                t_end_s: s[1],
                blend_in_s: blend_in,
                blend_out_s: blend_out,
                ned_m: [n.eval(tm).v(), e.eval(tm).v(), d.eval(tm).v()],
                yaw_rad: yaw.eval(tm).v(),
                pitch_rad: pitch.eval(tm).v(),
            }
        })
        .collect()
}

/// Result of fitting a recorded track.
pub struct TrackFit {
    pub trajectory: Trajectory,
    /// Stop intervals found in the fixes, s.
    pub stops_s: Vec<[f64; 2]>,
    /// RMS and max horizontal distance between the truth and the input fixes, m.
    pub rms_residual_h_m: f64,
    pub max_residual_h_m: f64,
    pub distance_m: f64,
}

/// Find stops in a track: runs of epochs with speed (central difference) below
/// `speed_max_m_s` lasting at least `min_duration_s`.
pub fn detect_stops(t: &[f64], ned: &[[f64; 3]], speed_max_m_s: f64, min_duration_s: f64) -> Vec<[f64; 2]> {
    let n = t.len();
    let mut out = Vec::new();
    let mut run_start: Option<usize> = None;
    for k in 0..n {
        let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
        let dt = t[b] - t[a];
        let speed = if dt > 0.0 {
            ((ned[b][0] - ned[a][0]).powi(2) + (ned[b][1] - ned[a][1]).powi(2)).sqrt() / dt
        } else {
            0.0
        };
        let slow = speed < speed_max_m_s;
        match (slow, run_start) {
            (true, None) => run_start = Some(k),
            (false, Some(s)) => {
                if t[k - 1] - t[s] >= min_duration_s {
                    out.push([t[s], t[k - 1]]);
                }
                run_start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = run_start {
        if t[n - 1] - t[s] >= min_duration_s {
            out.push([t[s], t[n - 1]]);
        }
    }
    out
}

/// Build the trajectory of a recorded GNSS track: P-spline through the fixes (weights 1/σ²),
/// heading from the course over ground and pitch from the climb angle (each its own P-spline,
/// weighted by speed so that slow epochs do not steer it), stops held exactly static.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
pub fn trajectory_from_track(fixes: &[GnssFix], opts: &FitOptions) -> Result<TrackFit, SimError> {
    if fixes.len() < 10 {
        return Err(SimError::Fit(format!("a track needs at least 10 fixes, got {}", fixes.len())));
    }
    for (k, w) in fixes.windows(2).enumerate() {
        if !(w[1].t_s > w[0].t_s) {
            return Err(SimError::Fit(format!(
                "track fix {} at t = {} s is not after the previous one",
                k + 1,
                w[1].t_s
            )));
        }
    }
    let f0 = &fixes[0];
    let origin = (f0.lat_rad, f0.lon_rad, f0.h_m);
    let (rm0, rn0) = earth::radii_m(origin.0);
    let m0 = rm0 + origin.2;
    let p0 = (rn0 + origin.2) * origin.0.cos();
    let t: Vec<f64> = fixes.iter().map(|f| f.t_s).collect();
    let ned: Vec<[f64; 3]> =
        fixes.iter().map(|f| [(f.lat_rad - origin.0) * m0, (f.lon_rad - origin.1) * p0, origin.2 - f.h_m]).collect();
    let t0 = t[0];
    let t1 = *t.last().unwrap();
    let h = opts.knot_step_s;
    let mut splines = Vec::new();
    for j in 0..3 {
        let y: Vec<f64> = ned.iter().map(|p| p[j]).collect();
        let w: Vec<f64> = fixes.iter().map(|f| 1.0 / f.std_ned_m[j].max(0.002).powi(2)).collect();
        let mean_w = w.iter().sum::<f64>() / w.len() as f64;
        splines.push(fit_or_err("track position", t0, t1, h, &t, &y, &w, opts.pos_lambda * mean_w)?);
    }
    let (north, east, down) = (splines[0].clone(), splines[1].clone(), splines[2].clone());
    // course over ground and climb angle at 10 Hz
    let n_s = ((t1 - t0) / 0.1).floor() as usize;
    let (mut ts, mut yaw, mut yaw_w, mut pitch, mut pitch_w) = (vec![], vec![], vec![], vec![], vec![]);
    let mut prev_yaw: Option<f64> = None;
    for k in 0..=n_s {
        let tt = t0 + k as f64 * 0.1;
        let (vn, ve, vd) = (north.eval(tt).d1(), east.eval(tt).d1(), down.eval(tt).d1());
        let vh = (vn * vn + ve * ve).sqrt();
        let mut y = ve.atan2(vn);
        if let Some(py) = prev_yaw {
            y = py + egi_kernels::rot::wrap_pi(y - py);
        }
        // weight ramps from 0 at 0.5 m/s to 1 at 3 m/s; none within 3 s of the track's ends,
        // where the smoothing spline's velocity is ill-conditioned (a spurious course there
        // would be held through a stop at the start or the end)
        let edge = tt - t0 < 3.0 || t1 - tt < 3.0;
        let wgt = if edge { 0.0 } else { ((vh - 0.5) / 2.5).clamp(0.0, 1.0).powi(2) };
        if wgt > 0.0 {
            prev_yaw = Some(y);
        }
        ts.push(tt);
        yaw.push(if wgt > 0.0 { y } else { prev_yaw.unwrap_or(0.0) });
        yaw_w.push(wgt.max(1e-9));
        pitch.push((-vd).atan2(vh.max(1e-3)));
        pitch_w.push(wgt.max(1e-9));
    }
    // Inside stops the course over ground is undefined: hold the heading and pitch of the
    // arrival (for a stop at the start, of the departure) with full weight, so the angle
    // splines pass smoothly through the stop instead of extrapolating.
    let stops_s = detect_stops(&t, &ned, 0.1, 5.0);
    for st in &stops_s {
        let inside = |tt: f64| tt >= st[0] && tt <= st[1];
        let good = |k: usize| yaw_w[k] >= 0.25;
        let before = (0..ts.len()).rev().find(|&k| ts[k] < st[0] && good(k));
        let after = (0..ts.len()).find(|&k| ts[k] > st[1] && good(k));
        let Some(src) = before.or(after) else { continue };
        let (hy, hp) = (yaw[src], pitch[src]);
        for k in 0..ts.len() {
            if inside(ts[k]) {
                yaw[k] = hy;
                pitch[k] = hp;
                yaw_w[k] = 1.0;
                pitch_w[k] = 1.0;
            }
        }
    }
    let yaw_s = fit_or_err("heading", t0, t1, h, &ts, &yaw, &yaw_w, opts.angle_lambda)?;
    let pitch_s = fit_or_err("pitch", t0, t1, h, &ts, &pitch, &pitch_w, opts.angle_lambda)?;
    let stops = make_stops(&stops_s, 1.0, &north, &east, &down, &yaw_s, &pitch_s);
    let trajectory = Trajectory::new(origin, north, east, down, yaw_s, pitch_s, stops, opts.roll_gain, t0, t1);
    // residuals of the truth (not the raw spline) against the fixes, and the distance driven
    let (mut ss, mut mx, mut dist) = (0.0, 0.0f64, 0.0);
    let mut prev: Option<egi_kernels::NavState> = None;
    for f in fixes {
        let s = trajectory.eval(f.t_s).nav_state();
        let d = earth::ned_offset_m(f.lat_rad, f.lon_rad, f.h_m, s.lat_rad, s.lon_rad, s.h_m);
        let dh = (d.x * d.x + d.y * d.y).sqrt();
        ss += dh * dh;
        mx = mx.max(dh);
        if let Some(p) = prev {
            let e = earth::ned_offset_m(p.lat_rad, p.lon_rad, p.h_m, s.lat_rad, s.lon_rad, s.h_m);
            dist += (e.x * e.x + e.y * e.y).sqrt();
        }
        prev = Some(s);
    }
    Ok(TrackFit {
        trajectory,
        stops_s,
        rms_residual_h_m: (ss / fixes.len() as f64).sqrt(),
        max_residual_h_m: mx,
        distance_m: dist,
    })
}

/// Parse the KF-GINS 7-column GNSS text (sow, lat deg, lon deg, h m, σN σE σD m).
/// A tiny local reader for the simulator's own use; errors name the file and line.
pub fn parse_kf_gins_gnss_text(text: &str, file: &str) -> Result<Vec<GnssFix>, SimError> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let cols: Vec<&str> = line.split_whitespace().collect();
        let err = |msg: String| SimError::Track { file: file.to_string(), line: i + 1, msg };
        if cols.len() < 7 {
            return Err(err(format!("expected 7 columns, found {}", cols.len())));
        }
        let mut v = [0.0; 7];
        for j in 0..7 {
            v[j] = cols[j].parse::<f64>().map_err(|e| err(format!("column {}: {e}", j + 1)))?;
            if !v[j].is_finite() {
                return Err(err(format!("column {} is not finite", j + 1)));
            }
        }
        out.push(GnssFix {
            t_s: v[0],
            lat_rad: v[1] * DEG,
            lon_rad: v[2] * DEG,
            h_m: v[3],
            std_ned_m: [v[4], v[5], v[6]],
            solution: egi_kernels::SolutionType::RtkFixed,
        });
    }
    Ok(out)
}
