//! Truth lookup: linear interpolation of a time-ordered trajectory (attitude angles wrapped),
//! with a forward cursor for streaming use (O(1) amortised per query).

use egi_kernels::rot::wrap_pi;
use egi_kernels::NavState;

/// Interpolate between two states at time `t_s` (a ≤ t ≤ b).
pub fn interpolate(a: &NavState, b: &NavState, t_s: f64) -> NavState {
    let span = b.t_s - a.t_s;
    let w = if span > 0.0 { ((t_s - a.t_s) / span).clamp(0.0, 1.0) } else { 0.0 };
    let lerp = |x: f64, y: f64| x + w * (y - x);
    NavState {
        t_s,
        lat_rad: lerp(a.lat_rad, b.lat_rad),
        lon_rad: lerp(a.lon_rad, b.lon_rad),
        h_m: lerp(a.h_m, b.h_m),
        vel_ned_m_s: std::array::from_fn(|i| lerp(a.vel_ned_m_s[i], b.vel_ned_m_s[i])),
        rpy_rad: std::array::from_fn(|i| wrap_pi(a.rpy_rad[i] + w * wrap_pi(b.rpy_rad[i] - a.rpy_rad[i]))),
    }
}

/// A forward-only cursor over a trajectory.
#[derive(Clone, Debug)]
pub struct TruthCursor<'a> {
    states: &'a [NavState],
    i: usize,
    /// Largest gap bridged by interpolation, s (beyond it, `at` returns None).
    pub max_gap_s: f64,
}

impl<'a> TruthCursor<'a> {
    pub fn new(states: &'a [NavState], max_gap_s: f64) -> Self {
        TruthCursor { states, i: 0, max_gap_s }
    }

    /// The trajectory at `t_s` (must be non-decreasing across calls), or None outside it.
    pub fn at(&mut self, t_s: f64) -> Option<NavState> {
        let s = self.states;
        if s.is_empty() || t_s < s[0].t_s || t_s > s[s.len() - 1].t_s {
            return None;
        }
        while self.i + 1 < s.len() && s[self.i + 1].t_s < t_s {
            self.i += 1;
        }
        let a = &s[self.i];
        let b = if self.i + 1 < s.len() { &s[self.i + 1] } else { a };
        if b.t_s - a.t_s > self.max_gap_s {
            return None;
        }
        Some(interpolate(a, b, t_s))
    }
}
