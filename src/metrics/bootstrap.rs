//! Inference over trials: the mean with its studentized-bootstrap (bootstrap-t) interval, the
//! paired sign-flip test, Holm's adjustment across a report's rows, and the fewest trial pairs
//! an effect may be called significant with. Why these methods: docs/statistics.md, whose
//! coverage table `tests/metrics.rs` (`interval_coverage`) measures.

use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use serde::Serialize;

use super::options::MetricsOptions;

/// A mean over trials with its bootstrap interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Estimate {
    pub mean: f64,
    pub lo: f64,
    pub hi: f64,
    /// Trials (or trial pairs) the estimate is made from.
    pub n: usize,
}

/// The fewest trial pairs an effect may be called significant with. The sign-flip test cannot
/// go below p = 2 / 2ⁿ, so with fewer than 6 pairs no effect reaches p ≤ 0.05 anyway; the
/// guard keeps a lower `confidence` from marking effects of a handful of trials.
pub const MIN_PAIRS: usize = 5;

/// Trial pairs up to which the sign-flip test enumerates every relabelling (2ⁿ of them); above,
/// it draws `resamples` relabellings at random.
pub const EXACT_PAIRS: usize = 20;

impl Estimate {
    pub fn excludes(&self, value: f64) -> bool {
        value < self.lo || value > self.hi
    }
}

/// Mean and standard error of `values` (`None` for no values; a single value has error 0).
fn mean_and_error(values: &[f64]) -> Option<(f64, f64)> {
    let n = values.len();
    if n == 0 {
        return None;
    }
    let m = mean(values);
    if n == 1 {
        return Some((m, 0.0));
    }
    let variance = values.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1) as f64;
    Some((m, (variance / n as f64).sqrt()))
}

/// Mean of `values` with its studentized-bootstrap interval; see [`studentized`].
pub fn bootstrap_mean(values: &[f64], options: &MetricsOptions) -> Option<Estimate> {
    studentized(
        values.len(),
        |drawn| drawn.iter().map(|&i| values[i]).collect(),
        options,
    )
}

/// The mean of `values_of(0..n)` with its studentized-bootstrap (bootstrap-t) interval.
/// `values_of(drawn)` gives the per-unit values of a resample of the `n` units (indices drawn
/// with replacement): a row whose values depend on a level estimated from the data (the time
/// to threshold) re-estimates it there, so its interval carries that uncertainty too.
///
/// Each resample gives t* = (m* − m) / se*; the interval is the symmetric m ± q · se, q the
/// `confidence` quantile of |t*| (Hall 1988: its two-sided coverage error is O(n⁻²), the
/// equal-tailed one's O(n⁻¹), and it over-covered capped data at n = 10). Unlike the percentile
/// bootstrap (which covers a mean 89% of the time at n = 10 for normal data) it corrects for
/// the spread's uncertainty and for skew; coverage measured in docs/statistics.md. A resample
/// without spread (se* = 0, possible when values tie) is studentized by se / √n, so it counts as
/// a large but finite t. The generator is seeded afresh from `options.seed` on every call, so an
/// interval depends only on its values.
pub fn studentized(
    n: usize,
    values_of: impl Fn(&[usize]) -> Vec<f64>,
    options: &MetricsOptions,
) -> Option<Estimate> {
    bootstrap_t(n, values_of, options).map(|(estimate, _)| estimate)
}

/// `studentized`'s interval with the two-sided p of the bootstrap-t test of a zero mean, from
/// the same resamples: p = (1 + #{|t*| ≥ |m| / se}) / (1 + resamples), so p ≤ 1 − `confidence`
/// exactly when the interval excludes 0. For a statistic whose level is estimated from the data
/// (time to threshold) this is the test that carries the level's uncertainty without
/// relabelling it: a sign flip recomputes the threshold from a mix of both conditions' curves,
/// which can lie beyond both asymptotes and so leaves many relabelled trials censored.
pub fn studentized_with_p(
    n: usize,
    values_of: impl Fn(&[usize]) -> Vec<f64>,
    options: &MetricsOptions,
) -> Option<(Estimate, f64)> {
    bootstrap_t(n, values_of, options)
}

fn bootstrap_t(
    n: usize,
    values_of: impl Fn(&[usize]) -> Vec<f64>,
    options: &MetricsOptions,
) -> Option<(Estimate, f64)> {
    let all: Vec<usize> = (0..n).collect();
    let values = values_of(&all);
    let (m, se) = mean_and_error(&values)?;
    // A symmetric interval can reach past every value (a rate below 0, a step count below 0,
    // where one trial is far out): a mean lies within its values' range, so the interval is
    // clipped to it (coverage with the clip: docs/statistics.md).
    let lowest = values.iter().copied().fold(f64::INFINITY, f64::min);
    let highest = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let point = Estimate {
        mean: m,
        lo: m,
        hi: m,
        n,
    };
    // Every unit the same (or just one): no resample can differ, and every one agrees.
    let agreed = if m == 0.0 {
        1.0
    } else {
        1.0 / (1.0 + options.resamples as f64)
    };
    if se == 0.0 {
        return Some((point, agreed));
    }
    let floor = se / (n as f64).sqrt();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(options.seed);
    let mut drawn = vec![0; n];
    let mut ts: Vec<f64> = (0..options.resamples)
        .filter_map(|_| {
            drawn.iter_mut().for_each(|i| *i = rng.random_range(0..n));
            let (m_star, se_star) = mean_and_error(&values_of(&drawn))?;
            let scale = if se_star > 0.0 { se_star } else { floor };
            (scale > 0.0 && m_star.is_finite()).then(|| (m_star - m) / scale)
        })
        .collect();
    if ts.is_empty() {
        return Some((point, agreed));
    }
    ts.iter_mut().for_each(|t| *t = t.abs());
    ts.sort_by(f64::total_cmp);
    let q = quantile(&ts, options.confidence);
    let observed = m.abs() / se;
    let beyond = ts.len() - ts.partition_point(|&t| t < observed);
    let p = (1.0 + beyond as f64) / (1.0 + ts.len() as f64);
    let estimate = Estimate {
        lo: (m - q * se).max(lowest),
        hi: (m + q * se).min(highest),
        ..point
    };
    Some((estimate, p))
}

/// Two-sided p of the paired sign-flip (permutation) test of "no effect" on the mean of paired
/// `values` whose null is 0: under it the two conditions of a pair are exchangeable, so
/// relabelling a pair (swapping which trial is FRT, which negates its value) is as likely as
/// not. p is the share of relabellings whose |mean| is at least the observed one: all 2ⁿ of
/// them up to `EXACT_PAIRS` pairs, else `options.resamples` drawn at random, p = (1 + hits) /
/// (1 + draws). `None` for no pairs or a mean that is not finite.
pub fn sign_flip_mean_p(values: &[f64], options: &MetricsOptions) -> Option<f64> {
    let n = values.len();
    let relabelled = |swapped: &[bool]| {
        values
            .iter()
            .zip(swapped)
            .map(|(v, &s)| if s { -v } else { *v })
            .sum::<f64>()
            / n as f64
    };
    let mut swapped = vec![false; n];
    let observed = relabelled(&swapped).abs();
    if n == 0 || !observed.is_finite() {
        return None;
    }
    // Ties in |mean| (common: flips of equal magnitudes) count as at least as extreme, allowing
    // for rounding in the sums.
    let at_least = |value: f64| value.abs() >= observed - 1e-9 * observed.max(1.0);
    if n <= EXACT_PAIRS {
        let total = 1u64 << n;
        let hits = (0..total)
            .filter(|mask| {
                swapped
                    .iter_mut()
                    .enumerate()
                    .for_each(|(k, s)| *s = mask >> k & 1 == 1);
                at_least(relabelled(&swapped))
            })
            .count();
        return Some(hits as f64 / total as f64);
    }
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(options.seed);
    let hits = (0..options.resamples)
        .filter(|_| {
            swapped.iter_mut().for_each(|s| *s = rng.random_bool(0.5));
            at_least(relabelled(&swapped))
        })
        .count();
    Some((1 + hits) as f64 / (1 + options.resamples) as f64)
}

/// Holm's step-down adjustment of `p` (family-wise error control over every p given; `None`s
/// are not tested and stay `None`): the k-th smallest of m becomes max over j ≤ k of
/// min(1, (m − j + 1) p₍ⱼ₎).
pub fn holm(p: &[Option<f64>]) -> Vec<Option<f64>> {
    let mut order: Vec<usize> = (0..p.len()).filter(|&i| p[i].is_some()).collect();
    order.sort_by(|&a, &b| p[a].unwrap_or(1.0).total_cmp(&p[b].unwrap_or(1.0)));
    let m = order.len();
    let mut adjusted = vec![None; p.len()];
    let mut running = 0.0_f64;
    for (j, &i) in order.iter().enumerate() {
        let scaled = ((m - j) as f64 * p[i].unwrap_or(1.0)).min(1.0);
        running = running.max(scaled);
        adjusted[i] = Some(running);
    }
    adjusted
}

/// Quantile `p` of sorted values, interpolating linearly between order statistics.
fn quantile(sorted: &[f64], p: f64) -> f64 {
    let position = p * (sorted.len() - 1) as f64;
    let below = position.floor() as usize;
    let above = position.ceil() as usize;
    sorted[below] + (sorted[above] - sorted[below]) * (position - below as f64)
}

pub(super) fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}
