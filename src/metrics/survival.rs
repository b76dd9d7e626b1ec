//! Time to threshold as survival data: a trial that never reaches the threshold is
//! right-censored at the run's length, not counted as reaching it there. Kaplan–Meier medians
//! per condition with a 95% interval, and the log-rank test of FRT against scratch.

use serde::Serialize;

/// One trial's time: the episode count at which it reached the threshold (`reached`), or at
/// which the run ended without reaching it (censored).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrialTime {
    pub time: f64,
    pub reached: bool,
}

/// The Kaplan–Meier median of one condition's times.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SurvivalMedian {
    /// The first time at which the estimated share of trials yet to reach the threshold is at
    /// most one half; `None` when more than half never reached it.
    pub median: Option<f64>,
    /// Its 95% interval (Brookmeyer–Crowley, from the log-transformed pointwise interval of the
    /// Kaplan–Meier estimate with Greenwood's variance: R's `survfit` default); an open end is
    /// `None`.
    pub lo: Option<f64>,
    pub hi: Option<f64>,
    pub reached: usize,
    pub trials: usize,
}

/// The log-rank test of two conditions' times.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct LogRank {
    /// Chi-square statistic on one degree of freedom.
    pub chi_square: f64,
    pub p: f64,
}

/// The Kaplan–Meier estimate at each distinct time at which some trial reached the threshold:
/// (time, share not yet reached, Greenwood's sum Σ d / (n (n − d))).
fn kaplan_meier(times: &[TrialTime]) -> Vec<(f64, f64, f64)> {
    let mut sorted = times.to_vec();
    sorted.sort_by(|a, b| a.time.total_cmp(&b.time));
    let mut at_risk = sorted.len();
    let (mut survival, mut greenwood) = (1.0, 0.0);
    let mut steps = Vec::new();
    let mut i = 0;
    while i < sorted.len() {
        let t = sorted[i].time;
        let same = sorted[i..].iter().take_while(|x| x.time == t).count();
        let reached = sorted[i..i + same].iter().filter(|x| x.reached).count();
        if reached > 0 {
            let (n, d) = (at_risk as f64, reached as f64);
            survival *= 1.0 - d / n;
            if n > d {
                greenwood += d / (n * (n - d));
            } else {
                greenwood = f64::INFINITY;
            }
            steps.push((t, survival, greenwood));
        }
        at_risk -= same;
        i += same;
    }
    steps
}

/// The z of a two-sided 95% interval.
const Z95: f64 = 1.959_963_984_540_054;

/// The Kaplan–Meier median of `times` with its 95% interval.
pub fn median(times: &[TrialTime]) -> SurvivalMedian {
    let steps = kaplan_meier(times);
    let first_at_most_half = |bound: &dyn Fn(f64, f64) -> f64| {
        steps
            .iter()
            .find(|&&(_, s, g)| bound(s, g) <= 0.5 + 1e-12)
            .map(|&(t, ..)| t)
    };
    // The pointwise interval of S on the log scale: S · exp(±z √greenwood), capped at 1.
    let upper = |s: f64, g: f64| (s * (Z95 * g.sqrt()).exp()).min(1.0);
    let lower = |s: f64, g: f64| {
        if s > 0.0 {
            s * (-Z95 * g.sqrt()).exp()
        } else {
            0.0
        }
    };
    // The interval holds every time whose pointwise interval of S holds one half: it starts
    // where the lower bound falls to one half and ends where the upper bound does.
    SurvivalMedian {
        median: median_time(&steps),
        lo: first_at_most_half(&lower),
        hi: first_at_most_half(&upper),
        reached: times.iter().filter(|t| t.reached).count(),
        trials: times.len(),
    }
}

/// The first time S falls to one half or below; where S is exactly one half until the next
/// step, the midpoint of the two times (as R's `survfit` takes it).
fn median_time(steps: &[(f64, f64, f64)]) -> Option<f64> {
    let k = steps.iter().position(|&(_, s, _)| s <= 0.5 + 1e-12)?;
    let (t, s, _) = steps[k];
    match steps.get(k + 1) {
        Some(&(next, ..)) if (s - 0.5).abs() <= 1e-12 => Some((t + next) / 2.0),
        _ => Some(t),
    }
}

/// The log-rank test of `a` against `b` (`None` when no trial of either reached the threshold).
pub fn log_rank(a: &[TrialTime], b: &[TrialTime]) -> Option<LogRank> {
    let mut event_times: Vec<f64> = a
        .iter()
        .chain(b)
        .filter(|t| t.reached)
        .map(|t| t.time)
        .collect();
    event_times.sort_by(f64::total_cmp);
    event_times.dedup();
    let at_risk = |group: &[TrialTime], t: f64| group.iter().filter(|x| x.time >= t).count() as f64;
    let reached_at = |group: &[TrialTime], t: f64| {
        group.iter().filter(|x| x.reached && x.time == t).count() as f64
    };
    let (mut observed_minus_expected, mut variance) = (0.0, 0.0);
    for &t in &event_times {
        let (n1, n2) = (at_risk(a, t), at_risk(b, t));
        let (d1, d2) = (reached_at(a, t), reached_at(b, t));
        let (n, d) = (n1 + n2, d1 + d2);
        observed_minus_expected += d1 - d * n1 / n;
        if n > 1.0 {
            variance += d * (n1 / n) * (n2 / n) * (n - d) / (n - 1.0);
        }
    }
    (variance > 0.0).then(|| {
        let chi_square = observed_minus_expected * observed_minus_expected / variance;
        LogRank {
            chi_square,
            // The upper tail of a chi-square of one degree of freedom.
            p: libm::erfc((chi_square / 2.0).sqrt()),
        }
    })
}
