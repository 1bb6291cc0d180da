//! χ² quantiles for the NIS bounds (1 to 3 degrees of freedom: the dimensions of the filter's
//! updates), from closed-form CDFs and bisection.

/// CDF of the χ² distribution with `dof` ∈ {1, 2, 3} degrees of freedom.
pub fn chi2_cdf(x: f64, dof: u32) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    match dof {
        1 => libm::erf((x / 2.0).sqrt()),
        2 => 1.0 - (-x / 2.0).exp(),
        3 => libm::erf((x / 2.0).sqrt()) - (2.0 * x / std::f64::consts::PI).sqrt() * (-x / 2.0).exp(),
        _ => f64::NAN,
    }
}

/// The `p`-quantile of χ²(dof), dof ∈ {1, 2, 3}; NaN otherwise.
pub fn chi2_quantile(p: f64, dof: u32) -> f64 {
    if !(0.0..1.0).contains(&p) || !(1..=3).contains(&dof) {
        return f64::NAN;
    }
    let (mut lo, mut hi) = (0.0f64, 100.0f64);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if chi2_cdf(mid, dof) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_match_the_tables() {
        // standard table values (e.g. NIST/SEMATECH e-Handbook, χ² critical values)
        for (p, dof, q) in [
            (0.975, 1, 5.024),
            (0.025, 1, 0.000982),
            (0.975, 2, 7.378),
            (0.025, 2, 0.0506),
            (0.975, 3, 9.348),
            (0.025, 3, 0.2158),
            (0.95, 3, 7.815),
        ] {
            let got = chi2_quantile(p, dof);
            assert!((got - q).abs() <= 1e-3 * q.max(0.1), "χ²({dof}) {p}: {got} vs {q}");
        }
        assert!(chi2_quantile(0.5, 4).is_nan());
    }
}
