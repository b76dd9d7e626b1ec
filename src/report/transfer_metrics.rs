//! The transfer metrics section of an experiment's `report.md`: a table of every metric per
//! condition with the paired FRT-vs-scratch effect, each control's table against FRT, and the
//! definitions a reader needs to interpret them.

use super::document::{Document, Table};
use crate::metrics::{
    Better, ControlReport, Effect, Estimate, MetricRow, SurvivalMedian, Threshold, ThresholdBase,
    TransferReport,
};
use crate::text::number;

fn estimate(e: Option<Estimate>, signed: bool) -> String {
    match e {
        None => "—".into(),
        Some(e) => {
            let mean = if signed && e.mean > 0.0 {
                format!("+{}", number(e.mean))
            } else {
                number(e.mean)
            };
            format!("{mean} [{}, {}]", number(e.lo), number(e.hi))
        }
    }
}

fn better(b: Better) -> &'static str {
    match b {
        Better::Higher => "higher",
        Better::Lower => "lower",
        Better::Neither => "—",
    }
}

/// A table of metric rows under `header`, one row per metric.
fn metrics_table(header: [&str; 9], rows: &[MetricRow]) -> Table {
    let mut table = Table::new(header);
    for r in rows {
        table.row(row(r));
    }
    table
}

fn row(r: &MetricRow) -> Vec<String> {
    let (effect, verdict) = match (r.effect_kind, r.effect) {
        (_, None) => ("—".to_string(), "—"),
        (kind, Some(e)) => (
            match kind {
                Effect::Difference => estimate(Some(e), true),
                Effect::Ratio => format!("{} (ratio)", estimate(Some(e), false)),
            },
            if r.significant {
                "yes"
            } else if e.n < crate::metrics::MIN_PAIRS {
                "too few pairs"
            } else {
                "no"
            },
        ),
    };
    let p = |p: Option<f64>| p.map_or("—".to_string(), p_text);
    let n = |e: Option<Estimate>| e.map_or(0, |e| e.n);
    vec![
        r.name.clone(),
        better(r.better).to_string(),
        estimate(r.transfer, false),
        estimate(r.scratch, false),
        effect,
        p(r.p),
        p(r.p_holm),
        verdict.to_string(),
        format!("{}/{}/{}", n(r.transfer), n(r.scratch), n(r.effect)),
    ]
}

/// A p value: four significant digits, small ones in exponent form.
pub fn p_text(p: f64) -> String {
    if p < 1e-4 {
        format!("{p:.1e}")
    } else {
        number(p)
    }
}

/// A median with its interval: `186 [170, 210]`, an open end as `…`, none as `not reached`.
fn median_text(m: &SurvivalMedian) -> String {
    let end = |x: Option<f64>| x.map_or("…".to_string(), number);
    match m.median {
        None => format!(
            "not reached by half the trials ({} of {})",
            m.reached, m.trials
        ),
        Some(median) => format!(
            "{} [{}, {}] ({} of {} reached)",
            number(median),
            end(m.lo),
            end(m.hi),
            m.reached,
            m.trials
        ),
    }
}

/// Time to threshold as survival data, in one sentence: trials that never reach the threshold
/// are censored at the run's length, not counted as reaching it there.
pub fn survival_text(report: &TransferReport) -> String {
    let s = &report.survival;
    let test = match s.rmst {
        Some(t) => format!(
            "; restricted mean time to threshold (at {} episodes), FRT − scratch {}, paired \
             bootstrap-t p = {}{}",
            number(t.horizon),
            estimate(Some(t.difference), true),
            p_text(t.p),
            t.p_holm
                .map_or(String::new(), |p| format!(" (Holm {})", p_text(p)))
        ),
        None => String::new(),
    };
    format!(
        "Kaplan–Meier median time to threshold (a trial that never reaches it is censored at {} \
         episodes): with FRT {}, from scratch {}{test}.",
        report.episodes,
        median_text(&s.frt),
        median_text(&s.scratch)
    )
}

/// What the report's trial count can and cannot show: the smallest p the sign-flip test can
/// give, and whether that survives Holm over the report's rows.
pub fn what_n_can_show(report: &TransferReport) -> String {
    let n = report.pairs;
    let m = report.holm_family.max(1);
    let alpha = 1.0 - report.options.confidence;
    let exact = n <= crate::metrics::EXACT_PAIRS;
    let smallest = if exact {
        2.0 / 2f64.powi(n as i32)
    } else {
        1.0 / (1.0 + report.options.resamples as f64)
    };
    let verdict = if smallest * m as f64 <= alpha {
        "an effect can be marked"
    } else {
        "no effect can be marked however large"
    };
    format!(
        "With {n} pairs the smallest p is {} (every pair favouring one side{}); Holm over {m} rows \
         needs p ≤ {} for the first mark, so {verdict}. An interval at this n is measured to cover \
         a mean within a point or two of its nominal level (docs/statistics.md); a null result \
         says the effect is smaller than n can resolve, not that there is none.",
        p_text(smallest),
        if exact { "" } else { ", Monte Carlo floor" },
        p_text(alpha / m as f64)
    )
}

/// Which rows Holm adjusts over, in words.
fn holm_family_text(report: &TransferReport) -> String {
    let tested = |rows: &[MetricRow]| rows.iter().filter(|r| r.p.is_some()).count();
    if report.controls.is_empty() {
        return format!("{} rows with a test", report.holm_family);
    }
    let controls: Vec<String> = report
        .controls
        .iter()
        .map(|c| format!("{} of `{}` − FRT", tested(&c.rows), c.name))
        .collect();
    format!(
        "{} rows with a test of every table of this report together ({} of FRT vs scratch, {})",
        report.holm_family,
        tested(&report.rows),
        controls.join(", ")
    )
}

/// Each control's table against FRT with learning.
fn controls(doc: &mut Document, report: &TransferReport) {
    if report.controls.is_empty() {
        return;
    }
    doc.heading(3, "Controls against FRT with learning");
    doc.paragraph(&format!(
        "Each control trains on the same seeds as FRT and scratch. \"Control − FRT\" is the mean of \
         the per-trial differences control − FRT with learning (trial k with trial k), for the ratio \
         the mean of the per-pair ratios of the control's area over FRT's above their common worst \
         level; time to threshold uses the threshold above (re-estimated from the scratch trials of \
         every resample). p and Holm p as above: Holm is over the {}. n counts the control's \
         trials / FRT's / pairs.",
        holm_family_text(report)
    ));
    for c in &report.controls {
        doc.paragraph(&control_summary(c));
        doc.table(&metrics_table(
            [
                "Metric",
                "Better",
                "Control",
                "With FRT",
                "Control − FRT",
                "p",
                "Holm p",
                "Significant",
                "n",
            ],
            &c.rows,
        ));
    }
}

/// A control's trials, pairs, threshold and median, and the trials left out.
fn control_summary(c: &ControlReport) -> String {
    format!(
        "**{}** (`{}`): {} trials, {} pairs with FRT; threshold reached by {} of {}; Kaplan–Meier \
         median {}.{}",
        c.label,
        c.name,
        c.trials,
        c.pairs,
        c.reached,
        c.trials,
        median_text(&c.survival),
        if c.diverged.is_empty() {
            String::new()
        } else {
            format!(
                " Left out because they diverged: trials {}.",
                trial_list(&c.diverged)
            )
        }
    )
}

fn trial_list(trials: &[u32]) -> String {
    let list: Vec<_> = trials.iter().map(u32::to_string).collect();
    list.join(", ")
}

/// The report's answer to its headline question in a few plain sentences: does FRT reach the
/// threshold sooner, by how much, how sure (Holm's p, the interval), whether it ends at the same
/// level, and, where the frozen control ran, how much of the gain is learning in the target.
pub fn verdict(report: &TransferReport) -> String {
    let find = |rows: &[MetricRow], key: &str| rows.iter().find(|r| r.key == key).cloned();
    let sure = |r: &MetricRow| {
        format!(
            "{} episodes, {} pairs, Holm p = {}",
            estimate(r.effect, true),
            r.effect.map_or(0, |e| e.n),
            r.p_holm.map_or("—".into(), p_text)
        )
    };
    let mut sentences = vec![match find(&report.rows, "time_to_threshold") {
        Some(r) if r.significant && r.effect.is_some_and(|e| e.mean < 0.0) => format!(
            "FRT reaches the threshold sooner than learning from scratch: FRT − scratch {}.",
            sure(&r)
        ),
        Some(r) if r.significant => format!(
            "FRT reaches the threshold later than learning from scratch: FRT − scratch {}.",
            sure(&r)
        ),
        Some(r) => format!(
            "No difference in time to threshold that these trials can resolve: FRT − scratch {}.",
            sure(&r)
        ),
        None => "No time to threshold was measured.".into(),
    }];
    if let Some(r) = find(&report.rows, "asymptotic") {
        let ending = match (r.significant, r.effect.map(|e| e.mean)) {
            (true, Some(d)) if (d > 0.0) == (report.curve.better == Better::Higher) => {
                "It ends at a better level than scratch"
            }
            (true, Some(_)) => "It ends at a worse level than scratch",
            _ => "Its final level is not distinguishable from scratch's",
        };
        sentences.push(format!(
            "{ending} over the last {} episodes (FRT − scratch {}, Holm p = {}).",
            report.options.window,
            estimate(r.effect, true),
            r.p_holm.map_or("—".into(), p_text)
        ));
    }
    let frozen = report.controls.iter().find(|c| c.name == "frt_no_learning");
    if let Some(r) = frozen.and_then(|c| find(&c.rows, "time_to_threshold")) {
        let learning = if r.significant && r.effect.is_some_and(|e| e.mean > 0.0) {
            "learning in the target adds to the head start FRT's initial weights give"
        } else {
            "a gain from learning in the target beyond that head start is not resolved at Holm's level"
        };
        sentences.push(format!(
            "Against FRT's weights frozen (β0 = 0): frozen − FRT {}; {learning}.",
            sure(&r)
        ));
    }
    format!("**Verdict.** {}", sentences.join(" "))
}

/// The metrics section: what was compared, the threshold, how to read the table, the table,
/// each control's table, then the definitions.
pub fn section(doc: &mut Document, report: &TransferReport) {
    doc.heading(2, "Transfer metrics");
    doc.lines(compared(report));
    doc.paragraph(&threshold_text(report));
    doc.paragraph(&survival_text(report));
    doc.paragraph(&reading_text(report));
    doc.paragraph(&what_n_can_show(report));
    doc.table(&metrics_table(
        [
            "Metric",
            "Better",
            "With FRT",
            "Without FRT",
            "FRT vs scratch",
            "p",
            "Holm p",
            "Significant",
            "n",
        ],
        &report.rows,
    ));
    controls(doc, report);
    doc.heading(3, "Definitions");
    doc.list(definitions(report));
}

/// The curve, the trial counts, and the trials left out of each condition, a line each.
fn compared(report: &TransferReport) -> Vec<String> {
    let mut lines = vec![format!(
        "Learning curve: **{}** ({} is better). {} episodes per trial; {} trials with FRT, {} from \
         scratch, {} pairs of the same trial index.",
        report.curve.label,
        better(report.curve.better),
        report.episodes,
        report.transfer_trials,
        report.scratch_trials,
        report.pairs
    )];
    for (condition, diverged) in [
        ("with FRT", &report.diverged_transfer),
        ("from scratch", &report.diverged_scratch),
    ] {
        if !diverged.is_empty() {
            lines.push(format!(
                "Left out because they diverged ({condition}): trials {}.",
                trial_list(diverged)
            ));
        }
    }
    lines
}

/// The threshold's level, how it is set, and how many trials reached it.
fn threshold_text(report: &TransferReport) -> String {
    let o = &report.options;
    format!(
        "Threshold: {} ({}); reached by {} of {} trials with FRT and {} of {} from scratch.",
        number(report.threshold),
        match o.threshold {
            Threshold::Fraction(f) => format!(
                "{} of the way from the {} of the scratch mean curve to its asymptotic level",
                number(f),
                match o.threshold_from.unwrap_or(ThresholdBase::default_for(true)) {
                    ThresholdBase::Worst => "worst level",
                    ThresholdBase::First => "initial level",
                }
            ),
            Threshold::Value(_) => "configured value".into(),
            Threshold::Outcome { outcome, .. } => format!(
                "the configured {} rate of the trailing {}-episode window",
                outcome.name(),
                o.smoothing
            ),
        },
        report.reached_transfer,
        report.transfer_trials,
        report.reached_scratch,
        report.scratch_trials,
    )
}

/// How to read a cell, an effect, p and Holm p, and n.
fn reading_text(report: &TransferReport) -> String {
    let o = &report.options;
    let percent = o.confidence * 100.0;
    let alpha = 1.0 - o.confidence;
    format!(
        "Each cell is the mean over trials [{percent}% studentized-bootstrap interval]. \
         \"FRT vs scratch\" is the mean of the per-trial differences FRT − scratch (pairs by trial index), or for \
         the transfer ratio the mean of the per-pair ratios. p is the paired sign-flip test of no effect (exact \
         over all 2ⁿ relabellings up to {} pairs, else {} random ones; for the ratio, of the log ratios; for time \
         to threshold, the bootstrap-t test of 0 from its interval's resamples, each re-estimating the threshold); \"Holm p\" adjusts it over \
         the {}, and \"significant\" marks Holm p ≤ {} only. n counts trials with FRT / from \
         scratch / pairs.",
        crate::metrics::EXACT_PAIRS,
        o.resamples,
        holm_family_text(report),
        number(alpha),
    )
}

/// Each metric's definition, a list item each.
fn definitions(report: &TransferReport) -> Vec<String> {
    let o = &report.options;
    let w = o.window;
    let label = &report.curve.label;
    let mut definitions = vec![
        format!(
            "**Curve.** The five transfer metrics read the curve of each trial, one value per episode \
             ({label}), unsmoothed unless stated. {}",
            match report.curve.better {
                Better::Lower => "Fewer steps is better: the game ends sooner (for the territory game, the guards \
                                  capture sooner, the paper's Figs. 13/14).",
                _ => "Higher is better.",
            }
        ),
        format!(
            "**Jumpstart.** Initial performance is the mean of the curve over the first {w} episodes of a trial; \
             the jumpstart is its FRT − scratch difference."
        ),
        format!(
            "**Asymptotic performance.** The mean of the curve over the last {w} episodes of a trial; the \
             asymptotic gain is its FRT − scratch difference."
        ),
        "**Total reward** (total steps for a steps curve). The area under the unsmoothed learning curve with \
         unit episode width: the sum of the curve over all episodes of a trial."
            .into(),
        format!(
            "**Transfer ratio.** For each pair of trials, the ratio of their areas measured above one common \
             baseline, the worst value of the curve in any episode of either condition (here {}): \
             Σ(y_FRT − b) / Σ(y_scratch − b), with the curve oriented so that larger is better. Returns here are \
             negative (step penalties), so a plain ratio of total rewards would fall below 1 exactly when FRT does \
             better; above the common worst level both areas are non-negative and a ratio above 1 means FRT \
             accumulated more. The ratio depends on that baseline, so compare ratios only within one report.",
            number(report.ratio_baseline)
        ),
        format!(
            "**Time to threshold.** The number of episodes until the trailing moving average of the curve over {} \
             episodes reaches the threshold and stays there to the end of the run (a curve that starts on the \
             good side and leaves it has not reached it). {} A trial that never reaches it counts as {} episodes (the \
             whole run, a lower bound), and the counts of trials that reached it are given above.",
            o.smoothing,
            match o.threshold {
                Threshold::Fraction(f) => format!(
                    "The threshold is W + {}·(F − W), where W is the worst level of the scratch condition's mean \
                     smoothed curve and F its asymptotic performance averaged over its trials: a level learning \
                     from scratch demonstrably reaches, measured from where it was worst (with step penalties a \
                     curve can start high, on quick captures, and dip before it improves).",
                    number(f)
                ),
                Threshold::Value(v) => format!("The threshold is the configured value {}.", number(v)),
                Threshold::Outcome { outcome, rate } => format!(
                    "Here the curve read is not the learning curve but each episode's {0} indicator (1 where it \
                     ends in {0}, else 0), so the moving average is the {0} rate and the threshold is the \
                     configured rate {1}: the first episode from which the rate stays at {1} or above.",
                    outcome.name(),
                    number(rate)
                ),
            },
            report.episodes
        ),
        format!(
            "**Outcome rates and steps per episode.** The fraction of the first (or last) {w} episodes of a trial \
             that end in each outcome (a cap is the step limit, never an escape), and their mean steps; \
             steps per escape (capture, reach) is the mean over the episodes among the last {w} that ended so \
             (trials with none have no value). Returns \
             alone mislead: with the paper's step penalties a quick capture can score higher than a slow escape."
        ),
        format!(
            "**Intervals.** Percentile bootstrap over trials: {} resamples of the per-trial values (or per-pair \
             differences) with replacement, the interval being the {}th and {}th percentiles of the resampled \
             means; the generator (Xoshiro256++) is seeded with {} so a report is reproducible. With few trials \
             the percentile bootstrap is narrower than a t interval would be.",
            o.resamples,
            number((1.0 - o.confidence) / 2.0 * 100.0),
            number((1.0 + o.confidence) / 2.0 * 100.0),
            o.seed
        ),
    ];
    if let Some(p) = report.capture_point {
        definitions.push(format!(
            "**Capture position** (territory game). The mean distance of the invader's position at capture from \
             the capture point of rational play, over the capture episodes among the last {w} of a trial (trials \
             without a capture there have no value). That point, here ({}, {}), is {}.",
            number(p[0]),
            number(p[1]),
            report.capture_point_rule
        ));
    }
    definitions
}
