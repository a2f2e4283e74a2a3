//! The statistics of the tables: intervals for a success rate, an exact binomial tail and
//! McNemar's exact test for paired grasps, a bootstrap over objects for the difference of
//! two variants, and the normal-approximation sample size for a difference of two rates.
//! All deterministic: the bootstrap draws from a fixed seed, so the tables rebuild byte for
//! byte.
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The standard normal quantile of 0.975: a two-sided 95 % interval is ± this many
/// standard errors.
pub const Z95: f64 = 1.959_963_984_540_054;

/// The standard normal quantile of 0.8: 80 % power.
pub const Z80: f64 = 0.841_621_233_572_914_3;

/// The Wilson score interval of `count` successes out of `total` at the normal quantile `z`
/// (Wilson 1927), as fractions: (p̂ + z²/2n ± z √(p̂(1−p̂)/n + z²/4n²)) / (1 + z²/n). Unlike the
/// normal (Wald) interval it stays inside [0, 1] and is not empty at 0 or n successes.
/// `None` for no trials.
pub fn wilson(count: usize, total: usize, z: f64) -> Option<(f64, f64)> {
    if total == 0 {
        return None;
    }
    let n = total as f64;
    let p = count as f64 / n;
    let z2 = z * z;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = z / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    // At 0 or n successes one end is exactly 0 or 1; clamp the rounding.
    let lo = if count == 0 {
        0.0
    } else {
        (centre - half).max(0.0)
    };
    let hi = if count == total {
        1.0
    } else {
        (centre + half).min(1.0)
    };
    Some((lo, hi))
}

/// The 95 % Wilson interval in percent.
pub fn wilson95_pct(count: usize, total: usize) -> Option<(f64, f64)> {
    wilson(count, total, Z95).map(|(lo, hi)| (100.0 * lo, 100.0 * hi))
}

/// P(X ≤ k) for X ~ Binomial(n, p), summed exactly term by term in log space (so large n
/// do not underflow).
pub fn binomial_cdf(k: usize, n: usize, p: f64) -> f64 {
    if k >= n {
        return 1.0;
    }
    if p <= 0.0 {
        return 1.0;
    }
    if p >= 1.0 {
        return 0.0;
    }
    let (lp, lq) = (p.ln(), (1.0 - p).ln());
    // ln C(n, i), built up from ln C(n, 0) = 0.
    let mut ln_choose = 0.0;
    let mut sum = 0.0;
    for i in 0..=k {
        if i > 0 {
            ln_choose += ((n - i + 1) as f64).ln() - (i as f64).ln();
        }
        sum += (ln_choose + i as f64 * lp + (n - i) as f64 * lq).exp();
    }
    sum.min(1.0)
}

/// McNemar's exact test on paired binary outcomes: `b` pairs where only the first holds,
/// `c` where only the second does (the concordant pairs carry no information). Under the
/// null each discordant pair goes either way with probability ½, so the two-sided p is
/// 2 · P(X ≤ min(b, c)) for X ~ Binomial(b + c, ½), at most 1 (1 when there are no
/// discordant pairs).
pub fn mcnemar_exact(b: usize, c: usize) -> f64 {
    let n = b + c;
    if n == 0 {
        return 1.0;
    }
    (2.0 * binomial_cdf(b.min(c), n, 0.5)).min(1.0)
}

/// One cluster of a paired comparison: an object's successes and grasps under the variant
/// and under the reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairedCluster {
    pub held: usize,
    pub grasps: usize,
    pub reference_held: usize,
    pub reference_grasps: usize,
}

/// Resamples of [`bootstrap_difference`].
pub const BOOTSTRAP_RESAMPLES: usize = 2000;

/// The seed of [`bootstrap_difference`]'s draws (fixed, so tables are reproducible).
pub const BOOTSTRAP_SEED: u64 = 16;

/// The difference of pooled success rates, variant − reference, over `clusters` (objects),
/// with a percentile bootstrap interval at `level` (e.g. 0.95): `resamples` times, draw as
/// many objects as there are with replacement, each keeping all its grasps under both
/// (grasps are nested in objects, and the two arms of one object stay together), and take
/// the difference of the pooled rates. Fractions, not percent. `None` without grasps.
pub fn bootstrap_difference(
    clusters: &[PairedCluster],
    resamples: usize,
    level: f64,
    seed: u64,
) -> Option<(f64, (f64, f64))> {
    let diff = |held: usize, grasps: usize, rh: usize, rg: usize| -> Option<f64> {
        (grasps > 0 && rg > 0).then(|| held as f64 / grasps as f64 - rh as f64 / rg as f64)
    };
    let sum = |it: &mut dyn Iterator<Item = &PairedCluster>| {
        it.fold((0, 0, 0, 0), |a, c| {
            (
                a.0 + c.held,
                a.1 + c.grasps,
                a.2 + c.reference_held,
                a.3 + c.reference_grasps,
            )
        })
    };
    let all = sum(&mut clusters.iter());
    let point = diff(all.0, all.1, all.2, all.3)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut draws: Vec<f64> = Vec::with_capacity(resamples);
    let n = clusters.len();
    for _ in 0..resamples {
        let picked = sum(&mut (0..n).map(|_| &clusters[rng.random_range(0..n)]));
        // A resample of objects without grasps under one arm says nothing: skip it.
        if let Some(d) = diff(picked.0, picked.1, picked.2, picked.3) {
            draws.push(d);
        }
    }
    draws.sort_by(f64::total_cmp);
    let tail = (1.0 - level) / 2.0;
    Some((
        point,
        (quantile(&draws, tail), quantile(&draws, 1.0 - tail)),
    ))
}

/// The `q`-quantile of sorted `values` by linear interpolation between order statistics
/// (type 7 of Hyndman and Fan, R's default).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let h = (n - 1) as f64 * q.clamp(0.0, 1.0);
            let (i, frac) = (h.floor() as usize, h - h.floor());
            if i + 1 >= n {
                sorted[n - 1]
            } else {
                sorted[i] + frac * (sorted[i + 1] - sorted[i])
            }
        }
    }
}

/// Trials per arm to tell rate `p1` from `p2` with a two-sided test at level 5 % and power
/// 80 %, by the normal approximation for two independent proportions (Fleiss, without the
/// continuity correction): n = (z₀.₉₇₅ √(2 p̄ q̄) + z₀.₈ √(p₁q₁ + p₂q₂))² / (p₁ − p₂)², rounded
/// up. `None` when the rates are equal.
pub fn two_proportion_sample_size(p1: f64, p2: f64) -> Option<usize> {
    let delta = (p1 - p2).abs();
    if delta == 0.0 {
        return None;
    }
    let pbar = (p1 + p2) / 2.0;
    let a = Z95 * (2.0 * pbar * (1.0 - pbar)).sqrt();
    let b = Z80 * (p1 * (1.0 - p1) + p2 * (1.0 - p2)).sqrt();
    Some(((a + b) * (a + b) / (delta * delta)).ceil() as usize)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn wilson_matches_published_values() {
        // 0/10: [0, 0.2775]; 5/10: [0.2366, 0.7634]; 10/10: [0.7225, 1] (z = 1.96).
        let (lo, hi) = wilson(0, 10, Z95).unwrap();
        assert_eq!(lo, 0.0);
        assert!(close(hi, 0.27753, 1e-4), "{hi}");
        let (lo, hi) = wilson(5, 10, Z95).unwrap();
        assert!(
            close(lo, 0.23659, 1e-4) && close(hi, 0.76341, 1e-4),
            "{lo} {hi}"
        );
        assert!(close(lo + hi, 1.0, 1e-12), "symmetric at one half");
        let (lo, hi) = wilson(10, 10, Z95).unwrap();
        assert!(close(lo, 0.72247, 1e-4), "{lo}");
        assert_eq!(hi, 1.0);
        // 16/80: [0.1270, 0.3005].
        let (lo, hi) = wilson(16, 80, Z95).unwrap();
        assert!(
            close(lo, 0.12703, 1e-4) && close(hi, 0.30046, 1e-4),
            "{lo} {hi}"
        );
        assert_eq!(wilson(0, 0, Z95), None);
    }

    #[test]
    fn the_binomial_tail_matches_exact_sums() {
        // P(X ≤ 2), X ~ Bin(10, ½) = (1 + 10 + 45) / 1024.
        assert!(close(binomial_cdf(2, 10, 0.5), 56.0 / 1024.0, 1e-15));
        // P(X ≤ 1), X ~ Bin(5, 0.3) = 0.7⁵ + 5 · 0.3 · 0.7⁴ = 0.52822.
        assert!(close(binomial_cdf(1, 5, 0.3), 0.52822, 1e-12));
        assert_eq!(binomial_cdf(10, 10, 0.5), 1.0);
        // A large n does not underflow: P(X ≤ 1000), X ~ Bin(2000, ½) is just over ½.
        let half = binomial_cdf(1000, 2000, 0.5);
        assert!(half > 0.5 && half < 0.51, "{half}");
    }

    #[test]
    fn mcnemar_on_a_hand_computed_table() {
        // 2 pairs only the first holds, 8 only the second: p = 2 · 56/1024 = 0.109375.
        assert!(close(mcnemar_exact(2, 8), 0.109375, 1e-15));
        assert_eq!(mcnemar_exact(8, 2), mcnemar_exact(2, 8), "two-sided");
        // 0 against 6: p = 2 / 64 = 0.03125, resolved at 5 %.
        assert!(close(mcnemar_exact(0, 6), 0.03125, 1e-15));
        // Balanced or empty: p = 1.
        assert_eq!(mcnemar_exact(5, 5), 1.0);
        assert_eq!(mcnemar_exact(0, 0), 1.0);
    }

    fn clusters() -> Vec<PairedCluster> {
        [
            (3, 16, 1, 16),
            (0, 16, 0, 16),
            (8, 16, 5, 16),
            (2, 16, 4, 16),
            (5, 16, 1, 16),
        ]
        .map(
            |(held, grasps, reference_held, reference_grasps)| PairedCluster {
                held,
                grasps,
                reference_held,
                reference_grasps,
            },
        )
        .to_vec()
    }

    #[test]
    fn a_variant_against_itself_differs_by_exactly_zero() {
        let same: Vec<PairedCluster> = clusters()
            .iter()
            .map(|c| PairedCluster {
                reference_held: c.held,
                reference_grasps: c.grasps,
                ..*c
            })
            .collect();
        let (d, (lo, hi)) =
            bootstrap_difference(&same, BOOTSTRAP_RESAMPLES, 0.95, BOOTSTRAP_SEED).unwrap();
        assert_eq!((d, lo, hi), (0.0, 0.0, 0.0));
        assert_eq!(mcnemar_exact(0, 0), 1.0);
    }

    #[test]
    fn the_bootstrap_interval_holds_the_difference_and_is_reproducible() {
        let c = clusters();
        let (d, (lo, hi)) =
            bootstrap_difference(&c, BOOTSTRAP_RESAMPLES, 0.95, BOOTSTRAP_SEED).unwrap();
        // Pooled: 18/80 − 11/80.
        assert!(close(d, 7.0 / 80.0, 1e-15), "{d}");
        assert!(lo < d && d < hi, "{lo} {d} {hi}");
        // Object 4 goes the other way, so a resample can show no gain; the largest possible
        // gain is object 5's 4/16 alone.
        assert!(lo > -2.0 / 16.0 && hi <= 4.0 / 16.0, "{lo} {hi}");
        assert_eq!(
            bootstrap_difference(&c, BOOTSTRAP_RESAMPLES, 0.95, BOOTSTRAP_SEED),
            Some((d, (lo, hi))),
            "same seed, same interval"
        );
        let (_, other) =
            bootstrap_difference(&c, BOOTSTRAP_RESAMPLES, 0.95, BOOTSTRAP_SEED + 1).unwrap();
        assert_ne!(other, (lo, hi), "the interval does come from the draws");
        assert_eq!(bootstrap_difference(&[], 10, 0.95, 0), None);
    }

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let v = [1.0, 2.0, 3.0, 4.0, 5.0];
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert_eq!(quantile(&v, 0.5), 3.0);
        assert_eq!(quantile(&v, 0.25), 2.0);
        assert_eq!(quantile(&v, 0.125), 1.5);
        assert_eq!(quantile(&v, 1.0), 5.0);
    }

    #[test]
    fn the_sample_size_matches_the_textbook_case() {
        // 0.5 against 0.6 at 5 % / 80 %: 387.3, so 388 per arm (Fleiss, no continuity correction).
        assert_eq!(two_proportion_sample_size(0.5, 0.6), Some(388));
        // 0.1 against 0.15: 685.6, so 686 per arm.
        assert_eq!(two_proportion_sample_size(0.10, 0.15), Some(686));
        assert_eq!(two_proportion_sample_size(0.3, 0.3), None);
    }
}
