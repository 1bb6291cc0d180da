//! One arithmetic for one instance (`f64`) and for `L` instances side by side (`V<L>`, one
//! SIMD vector of `L` lanes): the mechanization core (`mech::step_core`) and the batched
//! kernel's F/Q fill are written once over [`Real`] and run as the scalar reference with
//! `f64` and as the batched kernel with `V<L>`.
//!
//! Every operation of [`Real`] is element-wise and IEEE-exact per lane (add, sub, mul, div,
//! sqrt are correctly rounded in scalar and vector form alike), and the few transcendental
//! functions run per lane through the same scalar code, so lane `l` of a `V<L>` computation
//! is bit-identical to the same computation in `f64` on lane `l`'s inputs. A lane never meets
//! another one.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// The numbers the lane-generic code computes with.
pub trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    fn splat(x: f64) -> Self;
    fn sqrt(self) -> Self;
    /// (sin x, cos x), libm per lane.
    fn sin_cos(self) -> (Self, Self);
    /// (sin(x0 + d), cos(x0 + d)) from s0 = sin x0, c0 = cos x0 (see [`sin_cos_near`]).
    fn sin_cos_near(x0: Self, s0: Self, c0: Self, d: Self) -> (Self, Self);
    /// (sin(a/2)/a, cos(a/2)) from a² (see [`half_angle`]).
    fn half_angle(a2: Self) -> (Self, Self);
}

/// Largest |d| for which [`sin_cos_near`] uses its series (above: libm on x0 + d).
pub const NEAR_MAX_RAD: f64 = 1e-3;
/// Largest a² for which [`half_angle`] uses its series (a ≤ 0.05 rad).
pub const HALF_ANGLE_SERIES_MAX_A2: f64 = 2.5e-3;

/// sin(x0 + d), cos(x0 + d) by the angle sum with sin d, cos d from their series: at
/// |d| ≤ 1e-3 the first neglected terms (d⁷/5040, d⁶/720) are below 1e-24, far under one ulp.
/// The mechanization's mid-epoch latitudes differ from the epoch's by v·dt/2R (≈ 1e-6 rad at
/// 200 Hz), so one libm call per step gives all its latitudes.
#[inline(always)]
pub fn sin_cos_near_f64(x0: f64, s0: f64, c0: f64, d: f64) -> (f64, f64) {
    if d.abs() <= NEAR_MAX_RAD {
        let d2 = d * d;
        let sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0));
        let cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0);
        (s0 * cd + c0 * sd, c0 * cd - s0 * sd)
    } else {
        (x0 + d).sin_cos()
    }
}

/// sin(a/2)/a and cos(a/2) from a²: Taylor series to a⁸ for a ≤ 0.05 rad (first neglected
/// terms ≈ a¹⁰/8·10¹⁰ and a¹⁰/3.7·10⁹: below 1e-22), libm above. An IMU step's rotation
/// vector is ω·dt ≈ 0.015 rad at 3 rad/s and 200 Hz.
#[inline(always)]
pub fn half_angle_f64(a2: f64) -> (f64, f64) {
    if a2 <= HALF_ANGLE_SERIES_MAX_A2 {
        let s = 0.5 - a2 / 48.0 * (1.0 - a2 / 80.0 * (1.0 - a2 / 168.0 * (1.0 - a2 / 288.0)));
        let c = 1.0 - a2 / 8.0 * (1.0 - a2 / 48.0 * (1.0 - a2 / 120.0 * (1.0 - a2 / 224.0)));
        (s, c)
    } else {
        let a = a2.sqrt();
        ((0.5 * a).sin() / a, (0.5 * a).cos())
    }
}

impl Real for f64 {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        f64::sin_cos(self)
    }
    #[inline(always)]
    fn sin_cos_near(x0: Self, s0: Self, c0: Self, d: Self) -> (Self, Self) {
        sin_cos_near_f64(x0, s0, c0, d)
    }
    #[inline(always)]
    fn half_angle(a2: Self) -> (Self, Self) {
        half_angle_f64(a2)
    }
}

/// `L` lanes of f64, one per instance.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(transparent)]
pub struct V<const L: usize>(pub [f64; L]);

impl<const L: usize> V<L> {
    #[inline(always)]
    pub fn map(self, f: impl Fn(f64) -> f64) -> Self {
        V(self.0.map(f))
    }
    #[inline(always)]
    fn all(self, f: impl Fn(f64) -> bool) -> bool {
        let mut ok = true;
        for l in 0..L {
            ok &= f(self.0[l]);
        }
        ok
    }
    /// Lanes of `self` where `mask`, else 0.
    #[inline(always)]
    pub fn or_zero(self, mask: &[bool; L]) -> Self {
        let mut o = [0.0; L];
        for l in 0..L {
            o[l] = if mask[l] { self.0[l] } else { 0.0 };
        }
        V(o)
    }
}

macro_rules! lane_op {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const L: usize> $tr for V<L> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                let mut r = [0.0; L];
                for l in 0..L {
                    r[l] = self.0[l] $op o.0[l];
                }
                V(r)
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl<const L: usize> Neg for V<L> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|x| -x)
    }
}

impl<const L: usize> Real for V<L> {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        V([x; L])
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (mut s, mut c) = ([0.0; L], [0.0; L]);
        for l in 0..L {
            (s[l], c[l]) = self.0[l].sin_cos();
        }
        (V(s), V(c))
    }
    #[inline(always)]
    fn sin_cos_near(x0: Self, s0: Self, c0: Self, d: Self) -> (Self, Self) {
        if d.all(|d| d.abs() <= NEAR_MAX_RAD) {
            // the f64 series, lane-wise (same operations, same order)
            let one = V::splat(1.0);
            let d2 = d * d;
            let sd = d * (one - d2 / V::splat(6.0) * (one - d2 / V::splat(20.0)));
            let cd = one - d2 / V::splat(2.0) * (one - d2 / V::splat(12.0));
            (s0 * cd + c0 * sd, c0 * cd - s0 * sd)
        } else {
            let (mut s, mut c) = ([0.0; L], [0.0; L]);
            for l in 0..L {
                (s[l], c[l]) = sin_cos_near_f64(x0.0[l], s0.0[l], c0.0[l], d.0[l]);
            }
            (V(s), V(c))
        }
    }
    #[inline(always)]
    fn half_angle(a2: Self) -> (Self, Self) {
        if a2.all(|a2| a2 <= HALF_ANGLE_SERIES_MAX_A2) {
            let (one, half) = (V::splat(1.0), V::splat(0.5));
            let k = |x: f64| V::splat(x);
            let s = half - a2 / k(48.0) * (one - a2 / k(80.0) * (one - a2 / k(168.0) * (one - a2 / k(288.0))));
            let c = one - a2 / k(8.0) * (one - a2 / k(48.0) * (one - a2 / k(120.0) * (one - a2 / k(224.0))));
            (s, c)
        } else {
            let (mut s, mut c) = ([0.0; L], [0.0; L]);
            for l in 0..L {
                (s[l], c[l]) = half_angle_f64(a2.0[l]);
            }
            (V(s), V(c))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_match_libm_to_an_ulp_or_two() {
        for &x0 in &[0.0, 0.3, 0.61, 1.2, -0.9, 1.5] {
            let (s0, c0) = x0.sin_cos();
            for &d in &[0.0, 1e-9, -3e-7, 2e-6, 1e-4, -9e-4, 1e-3] {
                let (s, c) = sin_cos_near_f64(x0, s0, c0, d);
                let (ws, wc) = (x0 + d).sin_cos();
                assert!((s - ws).abs() <= 4e-16, "sin({x0} + {d}): {s} vs {ws}");
                assert!((c - wc).abs() <= 4e-16, "cos({x0} + {d}): {c} vs {wc}");
            }
        }
        for &a in &[0.0, 1e-8, 1e-4, 0.01, 0.03, 0.05] {
            let (s, c) = half_angle_f64(a * a);
            let (ws, wc) = if a == 0.0 { (0.5, 1.0) } else { ((0.5 * a).sin() / a, (0.5 * a).cos()) };
            assert!((s - ws).abs() <= 2e-16, "sin(a/2)/a at {a}: {s} vs {ws}");
            assert!((c - wc).abs() <= 2e-16, "cos(a/2) at {a}: {c} vs {wc}");
        }
    }

    #[test]
    fn lanes_compute_what_f64_computes_bit_for_bit() {
        let x = V([0.3, 0.61, -0.9, 1.2]);
        let d = V([1e-6, -2e-7, 5e-4, 0.0]);
        let (s0, c0) = x.sin_cos();
        let (s, c) = V::sin_cos_near(x, s0, c0, d);
        let a2 = V([1e-10, 4e-6, 2e-3, 0.0]);
        let (hs, hc) = V::half_angle(a2);
        for l in 0..4 {
            let (s0l, c0l) = x.0[l].sin_cos();
            let (sl, cl) = f64::sin_cos_near(x.0[l], s0l, c0l, d.0[l]);
            assert_eq!((s.0[l].to_bits(), c.0[l].to_bits()), (sl.to_bits(), cl.to_bits()));
            let (hsl, hcl) = f64::half_angle(a2.0[l]);
            assert_eq!((hs.0[l].to_bits(), hc.0[l].to_bits()), (hsl.to_bits(), hcl.to_bits()));
        }
        // a lane beyond the series' range falls back to libm in that lane only
        let d = V([1e-6, 0.2, 0.0, 0.0]);
        let (s, _) = V::sin_cos_near(x, s0, c0, d);
        assert_eq!(s.0[1], (x.0[1] + 0.2).sin());
        assert_eq!(s.0[0].to_bits(), sin_cos_near_f64(x.0[0], s0.0[0], c0.0[0], 1e-6).0.to_bits());
    }
}
