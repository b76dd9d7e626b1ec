//! Time to threshold as survival data: a trial that never reaches the threshold is
//! right-censored at the run's length, not counted as reaching it there. Kaplan–Meier medians
//! per condition with a 95% interval. The paired test of FRT against scratch is not here: a
//! trial's time capped at the run's length is its restricted survival time, so the
//! time-to-threshold row's sign-flip test (report.rs) is the paired test of the restricted mean
//! survival time; the log-rank test would treat the seed-paired trials as independent.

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
    /// Its 95% interval (Brookmeyer–Crowley: every time whose pointwise log-log interval of the
    /// Kaplan–Meier estimate, with Greenwood's variance, holds one half; R's `survfit` with
    /// `conf.type = "log-log"`); an open end is `None`. The log transform's upper end cannot
    /// close at n = 10 (S · exp(z√Greenwood) stays above one half until S = 0); the log-log one
    /// does once S is small enough.
    pub lo: Option<f64>,
    pub hi: Option<f64>,
    pub reached: usize,
    pub trials: usize,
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
    // The pointwise interval of S on the log(−log) scale: S^exp(∓z √v), v = greenwood / ln²S;
    // it stays inside (0, 1). S = 0 (every trial left has reached) is the point 0.
    let bound = |s: f64, g: f64, sign: f64| {
        if s <= 0.0 {
            0.0
        } else if s >= 1.0 {
            1.0
        } else {
            s.powf((sign * Z95 * (g.sqrt() / s.ln().abs())).exp())
        }
    };
    let upper = |s: f64, g: f64| bound(s, g, -1.0);
    let lower = |s: f64, g: f64| bound(s, g, 1.0);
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
