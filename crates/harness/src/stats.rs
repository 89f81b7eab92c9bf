//! Statistics for collision rates: Wilson score intervals and McNemar's exact test for paired flights.

/// 95 % Wilson score interval for `k` successes in `n` trials, as fractions.
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
    wilson_z(k, n, 1.959_963_984_540_054)
}

/// Wilson score interval with normal quantile `z`.
pub fn wilson_z(k: usize, n: usize, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let n_f = n as f64;
    let p = k as f64 / n_f;
    let z2 = z * z;
    let denom = 1.0 + z2 / n_f;
    let centre = (p + z2 / (2.0 * n_f)) / denom;
    let half = z * (p * (1.0 - p) / n_f + z2 / (4.0 * n_f * n_f)).sqrt() / denom;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Binomial(n, 1/2) lower tail `P(X <= k)`, computed in log space (exact to f64 rounding).
fn binom_half_cdf(k: usize, n: usize) -> f64 {
    if k >= n {
        return 1.0;
    }
    let ln_half_n = -(n as f64) * std::f64::consts::LN_2;
    // ln C(n, i) built incrementally.
    let mut ln_c = 0.0f64;
    let mut terms = Vec::with_capacity(k + 1);
    for i in 0..=k {
        if i > 0 {
            ln_c += ((n - i + 1) as f64).ln() - (i as f64).ln();
        }
        terms.push(ln_c + ln_half_n);
    }
    let m = terms.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let s: f64 = terms.iter().map(|t| (t - m).exp()).sum();
    (m + s.ln()).exp().min(1.0)
}

/// McNemar's exact test on paired binary outcomes. `b` = pairs where only the first method collided,
/// `c` = pairs where only the second did. Returns the two-sided p-value.
pub fn mcnemar_exact(b: usize, c: usize) -> f64 {
    let n = b + c;
    if n == 0 {
        return 1.0;
    }
    (2.0 * binom_half_cdf(b.min(c), n)).min(1.0)
}

/// One-sided McNemar exact p-value for "the second method collides more than the first": the
/// probability of at least `c` second-only collisions among `b + c` discordant pairs under H0.
pub fn mcnemar_exact_one_sided(b: usize, c: usize) -> f64 {
    let n = b + c;
    if n == 0 || c == 0 {
        return 1.0;
    }
    // P(X >= c) = P(X <= n - c) by symmetry.
    binom_half_cdf(n - c, n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_reference_values() {
        // 26 of 100: (0.184047, 0.353710), computed independently from the textbook formula.
        let (lo, hi) = wilson(26, 100);
        assert!(
            (lo - 0.184047).abs() < 1e-6 && (hi - 0.353710).abs() < 1e-6,
            "{lo} {hi}"
        );
        let (lo, hi) = wilson(0, 400);
        assert!(lo < 1e-12);
        assert!((hi - 0.00951).abs() < 1e-4, "{hi}");
        assert_eq!(wilson(5, 0), (0.0, 1.0));
    }

    #[test]
    fn mcnemar_exact_matches_binomial_by_hand() {
        // b = 1, c = 9: p = 2 * (C(10,0) + C(10,1)) / 2^10 = 22 / 1024.
        assert!((mcnemar_exact(1, 9) - 22.0 / 1024.0).abs() < 1e-12);
        assert!((mcnemar_exact(9, 1) - 22.0 / 1024.0).abs() < 1e-12);
        assert_eq!(mcnemar_exact(0, 0), 1.0);
        assert_eq!(mcnemar_exact(5, 5), 1.0);
        // One-sided: P(X >= 9 | n = 10) = 11 / 1024.
        assert!((mcnemar_exact_one_sided(1, 9) - 11.0 / 1024.0).abs() < 1e-12);
        // Large n stays finite and tiny.
        let p = mcnemar_exact(10, 300);
        assert!(p > 0.0 && p < 1e-60, "{p}");
    }
}
