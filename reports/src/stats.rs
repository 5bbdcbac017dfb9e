//! The statistics a success-rate comparison needs: Wilson score intervals for a rate,
//! McNemar's exact test for paired outcomes, and plain summaries.

/// Mean and population standard deviation (NaN for no values).
pub fn mean_std(values: &[f64]) -> (f64, f64) {
    if values.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    (
        mean,
        (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt(),
    )
}

/// The `q`-quantile (nearest rank) of `values`.
pub fn quantile(values: &[f64], q: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let rank = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// The 95 % Wilson score interval of `successes` out of `trials`. Unlike the normal
/// approximation it stays inside [0, 1] and is honest at 0 or n successes in 30 trials.
pub fn wilson_95(successes: usize, trials: usize) -> (f64, f64) {
    if trials == 0 {
        return (0.0, 1.0);
    }
    let z = 1.959_963_984_540_054_f64;
    let n = trials as f64;
    let p = successes as f64 / n;
    let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let half = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Two-sided exact McNemar p-value for paired outcomes: `only_a` pairs where only the
/// first policy succeeded, `only_b` where only the second did (concordant pairs carry no
/// information). The binomial test of `min(b, c)` in `b + c` at one half.
pub fn mcnemar_exact(only_a: usize, only_b: usize) -> f64 {
    let n = only_a + only_b;
    if n == 0 {
        return 1.0;
    }
    let k = only_a.min(only_b);
    // Sum C(n, i) / 2^n for i <= k, in logs to stay finite for large n.
    let ln_choose = |i: usize| -> f64 {
        (1..=i)
            .map(|j| ((n - i + j) as f64).ln() - (j as f64).ln())
            .sum()
    };
    let tail: f64 = (0..=k)
        .map(|i| (ln_choose(i) - n as f64 * std::f64::consts::LN_2).exp())
        .sum();
    (2.0 * tail).min(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_published_values() {
        // Agresti & Coull's classic: 0 of 10 gives [0, 0.278]; 15 of 30 gives
        // [0.332, 0.668] (computed by hand from the closed form).
        let (lo, hi) = wilson_95(0, 10);
        assert!(lo == 0.0 && (hi - 0.2775).abs() < 1e-3, "{lo} {hi}");
        let (lo, hi) = wilson_95(15, 30);
        assert!(
            (lo - 0.3315).abs() < 1e-3 && (hi - 0.6685).abs() < 1e-3,
            "{lo} {hi}"
        );
        let (lo, hi) = wilson_95(30, 30);
        assert!(
            (hi - 1.0).abs() < 1e-12 && (lo - 0.8865).abs() < 1e-3,
            "{lo} {hi}"
        );
    }

    #[test]
    fn mcnemar_is_the_exact_binomial_tail() {
        assert_eq!(mcnemar_exact(0, 0), 1.0);
        // 0 vs 5 discordant: 2 / 2^5.
        assert!((mcnemar_exact(0, 5) - 2.0 / 32.0).abs() < 1e-12);
        // 1 vs 9: 2 (1 + 10) / 1024.
        assert!((mcnemar_exact(9, 1) - 22.0 / 1024.0).abs() < 1e-12);
        // Balanced outcomes are no evidence at all.
        assert_eq!(mcnemar_exact(4, 4), 1.0);
        // Large counts stay finite.
        let p = mcnemar_exact(400, 600);
        assert!(p > 0.0 && p < 1e-9, "{p}");
    }

    #[test]
    fn quantile_is_nearest_rank() {
        assert_eq!(quantile(&[3.0, 1.0, 2.0, 4.0], 0.95), 4.0);
        assert_eq!(quantile(&[3.0, 1.0, 2.0, 4.0], 0.5), 2.0);
        assert!(quantile(&[], 0.5).is_nan());
    }
}
