//! Estimates over trials: the mean with its percentile-bootstrap interval, and the fewest
//! trial pairs an effect may be called significant with.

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

/// The fewest trial pairs whose bootstrap interval may mark an effect significant. Below it the
/// percentile bootstrap cannot be trusted: one pair's interval is a single point and two pairs'
/// resample means take three values, so an effect of one or two trials would always look certain.
pub const MIN_PAIRS: usize = 5;

impl Estimate {
    /// The interval excludes `null` and rests on at least `MIN_PAIRS` pairs.
    pub fn significant_against(&self, null: f64) -> bool {
        self.n >= MIN_PAIRS && self.excludes(null)
    }

    pub fn excludes(&self, value: f64) -> bool {
        value < self.lo || value > self.hi
    }
}

/// Mean of `values` with its percentile-bootstrap interval: `resamples` resamples of the values
/// with replacement, the interval being the (1 − c)/2 and (1 + c)/2 quantiles of their means
/// (linear interpolation between order statistics). `None` for no values. The generator is
/// seeded afresh from `options.seed` on every call, so an interval depends only on its values.
pub fn bootstrap_mean(values: &[f64], options: &MetricsOptions) -> Option<Estimate> {
    let n = values.len();
    if n == 0 {
        return None;
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(options.seed);
    let mut means: Vec<f64> = (0..options.resamples)
        .map(|_| (0..n).map(|_| values[rng.random_range(0..n)]).sum::<f64>() / n as f64)
        .collect();
    means.sort_by(f64::total_cmp);
    let tail = (1.0 - options.confidence) / 2.0;
    Some(Estimate {
        mean,
        lo: quantile(&means, tail),
        hi: quantile(&means, 1.0 - tail),
        n,
    })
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
