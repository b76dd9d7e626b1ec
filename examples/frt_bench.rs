//! Times FRT for the pursuit evader, 1v1 (490 rules) → 1v3 (1,176,490 rules): the grid fast path,
//! the general search and Algorithm 2's literal `L_source × L_target` loop, and checks that all three
//! give the same bits. The reverse direction, 1v3 → 1v1, is where the general search costs as much
//! as the literal loop (490 projections × 1,176,490 source rules) and the fast path does not. The source weights are synthetic (about a third of the rules never updated, as
//! after training); the timing does not depend on their values.
//!
//!     cargo run --release --example frt_bench

use std::path::Path;
use std::time::Instant;

use facl::config::Task;
use facl::engine::LearnerWeights;
use facl::frt::{FrtOptions, RuleTransfer, Search, Selection, TiePolicy, View};
use facl::fuzzy::RuleBase;
use facl::noise::{philox4x32_10, seed_key, symmetric_unit};

fn evader(file: &str) -> Result<RuleBase, facl::error::Error> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("configs")
        .join(file);
    let task = Task::load(&path)?;
    let learner = task
        .learner("evader")
        .ok_or_else(|| facl::error::Error::Run(format!("{file}: no learner `evader`")))?;
    Ok(learner.rule_base.clone())
}

fn synthetic_weights(rules: usize) -> LearnerWeights {
    let key = seed_key(7);
    let (mut critic, mut actor) = (Vec::with_capacity(rules), Vec::with_capacity(rules));
    for s in 0..rules {
        let [a, b, c, _] = philox4x32_10([s as u32, 0, 0, 0], key);
        let updated = a % 3 != 0;
        critic.push(if updated {
            10.0 * symmetric_unit(b)
        } else {
            0.0
        });
        actor.push(if updated { symmetric_unit(c) } else { 0.0 });
    }
    LearnerWeights { critic, actor }
}

/// Median wall time of `runs` applications, in seconds, and the last result.
fn time(plan: &RuleTransfer, weights: &LearnerWeights, runs: usize) -> (f64, LearnerWeights) {
    let mut seconds = Vec::with_capacity(runs);
    let mut result = None;
    for _ in 0..runs {
        let start = Instant::now();
        result = Some(
            plan.apply(weights)
                .expect("weights fit the source rule base"),
        );
        seconds.push(start.elapsed().as_secs_f64());
    }
    seconds.sort_by(f64::total_cmp);
    (seconds[runs / 2], result.expect("at least one run"))
}

fn pursuer_views() -> Vec<View> {
    (1..=3)
        .map(|p| {
            View::from([
                (format!("dx_pursuer{p}"), "dx_pursuer1".to_string()),
                (format!("dy_pursuer{p}"), "dy_pursuer1".to_string()),
                ("heading".to_string(), "heading".to_string()),
            ])
        })
        .collect()
}

fn main() -> Result<(), facl::error::Error> {
    let one = evader("pursuit_1v1.toml")?;
    let three = evader("pursuit_1v3.toml")?;
    println!(
        "wall time: fast path median of 11 runs, general search median of 3, naive loop one run"
    );
    println!(
        "{:<48} {:>10} {:>12} {:>10}",
        "evader rules, options", "fast (s)", "general (s)", "naive (s)"
    );
    let forward = format!("{} → {}", one.rules, three.rules);
    let reverse = format!("{} → {}", three.rules, one.rules);
    let cases = [
        (
            &one,
            &three,
            format!("{forward}, ties = first"),
            TiePolicy::First,
            Selection::All,
            Vec::new(),
        ),
        (
            &one,
            &three,
            format!("{forward}, ties = mean"),
            TiePolicy::Mean,
            Selection::All,
            Vec::new(),
        ),
        (
            &one,
            &three,
            format!("{forward}, first, updated only"),
            TiePolicy::First,
            Selection::Updated,
            Vec::new(),
        ),
        (
            &one,
            &three,
            format!("{forward}, mean, 3 pursuer views"),
            TiePolicy::Mean,
            Selection::All,
            pursuer_views(),
        ),
        (
            &three,
            &one,
            format!("{reverse}, ties = mean"),
            TiePolicy::Mean,
            Selection::All,
            Vec::new(),
        ),
    ];
    for (source, target, label, ties, selection, views) in cases {
        let weights = synthetic_weights(source.rules);
        let plan = |search| {
            let options = FrtOptions {
                ties,
                selection,
                search,
                views: views.clone(),
                ..FrtOptions::default()
            };
            RuleTransfer::new(source, target, &options)
                .map_err(|e| facl::error::Error::Run(format!("{}: {}", e.key, e.message)))
        };
        let (fast_s, fast) = time(&plan(Search::Auto)?, &weights, 11);
        let (general_s, general) = time(&plan(Search::General)?, &weights, 3);
        let (naive_s, naive) = time(&plan(Search::Naive)?, &weights, 1);
        let same = fast == general && general == naive;
        println!(
            "{label:<48} {fast_s:>10.4} {general_s:>12.4} {naive_s:>10.3}   identical: {same}"
        );
        if !same {
            return Err(facl::error::Error::Run(format!(
                "{label}: the searches disagree"
            )));
        }
    }
    Ok(())
}
