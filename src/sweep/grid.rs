//! Grid values: the cartesian product of the value lists and how a point is named.

use super::Sweep;
use crate::config::{FileKind, Task};

/// A grid value as a CSV field and report text: strings bare, anything else as TOML writes it.
pub fn value_text(value: &toml::Value) -> String {
    match value {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn value_number(value: &toml::Value) -> Option<f64> {
    match value {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// The cartesian product of the value lists, the last list varying fastest.
pub fn cartesian(lists: &[Vec<toml::Value>]) -> Vec<Vec<toml::Value>> {
    lists.iter().fold(vec![Vec::new()], |points, values| {
        points
            .iter()
            .flat_map(|prefix| {
                values.iter().map(move |v| {
                    let mut point = prefix.clone();
                    point.push(v.clone());
                    point
                })
            })
            .collect()
    })
}

/// A grid key as a figure's axis names it: the quantity in the paper's words with its symbol
/// and the key after it (`step penalty p (game.penalty)`); an experiment's task prefix says
/// whose (`target's discount γ`). A key without a name is the key.
pub fn axis_name(key: &str) -> String {
    const NAMES: [(&str, &str); 11] = [
        ("game.penalty", "step penalty p"),
        ("learning.gamma", "discount γ"),
        ("learning.alpha0", "critic rate α0"),
        ("learning.beta0", "actor rate β0"),
        ("learning.sigma0", "exploration noise σ0"),
        ("learning.alpha_decay", "critic rate decay"),
        ("learning.beta_decay", "actor rate decay"),
        ("learning.sigma_decay", "noise decay"),
        ("run.max_steps", "step cap"),
        ("run.dt", "time step dt"),
        ("transfer.ties", "FRT ties"),
    ];
    let task = FileKind::Experiment.task_regions().find_map(|region| {
        let rest = key.strip_prefix(region.key)?.strip_prefix('.')?;
        Some((region.key, rest))
    });
    let (whose, task_key) = match task {
        Some((whose, rest)) => (Some(whose), rest),
        None => (None, key),
    };
    match NAMES.iter().find(|(k, _)| *k == task_key) {
        Some((_, name)) => match whose {
            Some(whose) => format!("{whose}'s {name} ({key})"),
            None => format!("{name} ({key})"),
        },
        None => key.to_string(),
    }
}

/// `key = value, …` of a point.
pub fn describe_point(sweep: &Sweep, p: usize) -> String {
    sweep
        .keys
        .iter()
        .zip(&sweep.points[p].values)
        .map(|(k, v)| format!("{k} = {}", value_text(v)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// A point's grid values as numbers, when every value of that key is a number.
pub fn numeric_axis(sweep: &Sweep, key: usize) -> Option<Vec<f64>> {
    sweep.spec.grid[&sweep.keys[key]]
        .iter()
        .map(value_number)
        .collect()
}

/// The episodes per trial of `sources`, for the terminal and the report: one number, or the
/// range `min–max` where a grid key sets them differently.
pub fn episodes_text(sources: &[Task]) -> String {
    let episodes = sources.iter().map(|s| s.run().episodes);
    match (episodes.clone().min(), episodes.max()) {
        (Some(lo), Some(hi)) if lo != hi => format!("{lo}–{hi}"),
        (lo, _) => lo.unwrap_or(0).to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::axis_name;

    #[test]
    fn axes_are_named_in_the_papers_words_with_their_key() {
        assert_eq!(axis_name("game.penalty"), "step penalty p (game.penalty)");
        assert_eq!(
            axis_name("target.learning.gamma"),
            "target's discount γ (target.learning.gamma)"
        );
        assert_eq!(axis_name("game.escape_radius"), "game.escape_radius");
    }
}
