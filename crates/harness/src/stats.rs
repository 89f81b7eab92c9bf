//! Statistics for collision rates: Wilson score intervals, McNemar's exact test for paired flights,
//! and that test's power (what a gate of n paired flights can catch).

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

/// Binomial(n, p) probabilities `P(X = k)` for `k` in `0..=n`, cut past the mean where a term falls
/// below 1e-18 (the terms fall faster than geometrically there, so what is cut adds nothing a power
/// figure shows; the vector is shorter then).
pub fn binomial_pmf(n: usize, p: f64) -> Vec<f64> {
    let p = p.clamp(0.0, 1.0);
    if p == 0.0 {
        return vec![1.0];
    }
    if p == 1.0 {
        let mut v = vec![0.0; n + 1];
        v[n] = 1.0;
        return v;
    }
    let (lp, lq) = (p.ln(), (1.0 - p).ln());
    let mut ln_c = 0.0f64;
    let mut out = Vec::new();
    for k in 0..=n {
        if k > 0 {
            ln_c += ((n - k + 1) as f64).ln() - (k as f64).ln();
        }
        let pk = (ln_c + k as f64 * lp + (n - k) as f64 * lq).exp();
        out.push(pk);
        if k as f64 > n as f64 * p + 1.0 && pk < 1e-18 {
            break;
        }
    }
    out
}

/// The distribution of a sum of independent variables, given theirs.
fn convolve(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

/// One group of paired flights for [`mcnemar_power`]: `flights` flights, each of which only the
/// reference fails with probability `p_ref_only`, and only the new method with `p_new_only`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairedGroup {
    pub flights: usize,
    pub p_ref_only: f64,
    pub p_new_only: f64,
}

/// Power of the paired one-sided McNemar exact test at level `alpha` (the gate's test: does the new
/// method fail more?): the probability that `mcnemar_exact_one_sided(b, c) < alpha`, where `b` and `c`
/// (flights only the reference fails, only the new one fails) are sums over the groups (maps) of
/// binomials with each group's rates, taken as independent (the usual model; exact when the rates
/// are small, as a gate's are).
pub fn mcnemar_power(groups: &[PairedGroup], alpha: f64) -> f64 {
    let mut pb = vec![1.0];
    let mut pc = vec![1.0];
    for g in groups {
        pb = convolve(&pb, &binomial_pmf(g.flights, g.p_ref_only));
        pc = convolve(&pc, &binomial_pmf(g.flights, g.p_new_only));
    }
    let mut power = 0.0;
    for (b, wb) in pb.iter().enumerate() {
        if *wb < 1e-15 {
            continue;
        }
        for (c, wc) in pc.iter().enumerate() {
            if *wc >= 1e-15 && mcnemar_exact_one_sided(b, c) < alpha {
                power += wb * wc;
            }
        }
    }
    power.min(1.0)
}

/// The smallest regression (fraction of `flights` newly failing, in steps of 0.0005) that the
/// one-sided McNemar test at `alpha` catches with probability `target`, when a fraction `churn` of
/// flights also flips each way by chance; `None` above one half.
pub fn smallest_regression(flights: usize, churn: f64, alpha: f64, target: f64) -> Option<f64> {
    (1..=1000).map(|k| k as f64 * 0.0005).find(|&delta| {
        let g = PairedGroup {
            flights,
            p_ref_only: churn,
            p_new_only: churn + delta,
        };
        mcnemar_power(&[g], alpha) >= target
    })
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

    #[test]
    fn binomial_pmf_sums_to_one_and_matches_by_hand() {
        let v = binomial_pmf(4, 0.5);
        let want = [1.0, 4.0, 6.0, 4.0, 1.0].map(|x| x / 16.0);
        assert_eq!(v.len(), 5);
        for (a, b) in v.iter().zip(want) {
            assert!((a - b).abs() < 1e-12, "{a} {b}");
        }
        let v = binomial_pmf(600, 0.02);
        assert!(v.len() < 601, "the far tail is cut");
        assert!((v.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert_eq!(binomial_pmf(10, 0.0), vec![1.0]);
        assert_eq!(binomial_pmf(3, 1.0), vec![0.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn mcnemar_power_by_hand_and_in_the_limits() {
        // 5 flights, no churn, each newly fails with probability 1/2: b = 0, and c >= 5 is needed
        // (p(0, 4) = 1/16 > 0.05, p(0, 5) = 1/32), so the power is P(c = 5) = 1/32.
        let g = PairedGroup {
            flights: 5,
            p_ref_only: 0.0,
            p_new_only: 0.5,
        };
        assert!((mcnemar_power(&[g], 0.05) - 1.0 / 32.0).abs() < 1e-12);
        // Nothing changes: never caught. A big regression on many flights: always caught.
        let same = PairedGroup {
            flights: 600,
            p_ref_only: 0.02,
            p_new_only: 0.02,
        };
        assert!(mcnemar_power(&[same], 0.05) < 0.05, "the level holds");
        let big = PairedGroup {
            p_new_only: 0.2,
            ..same
        };
        assert!(mcnemar_power(&[big], 0.05) > 0.999);
        // Two groups of 300 are one group of 600 when their rates are equal.
        let half = PairedGroup {
            flights: 300,
            p_ref_only: 0.01,
            p_new_only: 0.03,
        };
        let whole = PairedGroup {
            flights: 600,
            ..half
        };
        let (a, b) = (
            mcnemar_power(&[half, half], 0.05),
            mcnemar_power(&[whole], 0.05),
        );
        assert!((a - b).abs() < 1e-9, "{a} {b}");
        // More flights, more power.
        let small = PairedGroup {
            flights: 100,
            ..half
        };
        assert!(mcnemar_power(&[small], 0.05) < b);
    }

    #[test]
    fn smallest_regression_grows_with_churn_and_shrinks_with_flights() {
        let a = smallest_regression(600, 0.0, 0.05, 0.8).unwrap();
        let b = smallest_regression(600, 0.02, 0.05, 0.8).unwrap();
        let c = smallest_regression(200, 0.02, 0.05, 0.8).unwrap();
        assert!(a < b && b < c, "{a} {b} {c}");
        // With no churn, c new failures and b = 0 give p = 2^-c: c = 5 is the least caught; with 600
        // flights P(c >= 5) >= 0.8 needs a rate near 1.15 %.
        assert!((a - 0.0115).abs() < 0.001, "{a}");
    }
}
