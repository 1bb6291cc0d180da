//! Unit conversions between the SI values inside `FilterParams` and the user units in file
//! field names (of the config file and of the tuner's search-space files), done so that a value
//! that came from user units converts back bit-exactly.

/// SI value of a user-unit value: `u · k`. Every conversion into `FilterParams` goes through
/// this one expression, so equal inputs give equal bits.
#[inline]
pub fn to_si(user: f64, k: f64) -> f64 {
    user * k
}

/// User-unit value of an SI value. Among the doubles near `si / k` that `to_si` maps back
/// onto `si` exactly, the one with the shortest decimal form is returned (so 0.12 deg/√h is
/// written as 0.12, not 0.11999999999999998); if none exists (not every double is `u · k`
/// for some double `u`), the nearest quotient is returned (≤ 1 ulp off after a round trip).
pub fn from_si(si: f64, k: f64) -> f64 {
    if k == 1.0 || !si.is_finite() {
        return si;
    }
    let q = si / k;
    let mut best: Option<(usize, u32, f64)> = None;
    let mut consider = |u: f64, dist: u32| {
        if to_si(u, k) == si {
            let len = format!("{u}").len();
            if best.is_none_or(|(l, d, _)| (len, dist) < (l, d)) {
                best = Some((len, dist, u));
            }
        }
    };
    consider(q, 0);
    let (mut up, mut down) = (q, q);
    for dist in 1..=8 {
        up = next_up(up);
        down = next_down(down);
        consider(up, dist);
        consider(down, dist);
    }
    best.map_or(q, |b| b.2)
}

fn next_up(x: f64) -> f64 {
    if x.is_nan() || x == f64::INFINITY {
        return x;
    }
    if x == 0.0 {
        return f64::from_bits(1);
    }
    let b = x.to_bits();
    f64::from_bits(if x > 0.0 { b + 1 } else { b - 1 })
}

fn next_down(x: f64) -> f64 {
    -next_up(-x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use egi_kernels::params::DEG;

    #[test]
    fn user_values_round_trip_exactly() {
        let ks = [DEG / 60.0, 1.0 / 60.0, DEG / 3600.0, 1e-5, 1e-6, 3600.0, 1e-3, DEG];
        let mut x = 0.000123_f64;
        let mut worst = 0u32;
        for _ in 0..2000 {
            x = (x * 1.618_033_988_7 + 0.37) % 97.0;
            for &k in &ks {
                let si = to_si(x, k);
                let back = from_si(si, k);
                assert_eq!(to_si(back, k), si, "x = {x}, k = {k}");
                worst = worst.max((back.to_bits() as i64 - x.to_bits() as i64).unsigned_abs() as u32);
            }
        }
        assert!(worst <= 8, "user values drift by {worst} ulps");
    }
}
