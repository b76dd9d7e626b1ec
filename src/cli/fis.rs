//! `facl fis CONFIG --agent NAME [--state x1,x2,...]... [--weights FILE [--trial K|mean]]`: a
//! controller's schema and fired rules, and with learned weights its output at each state.

use std::path::PathBuf;

use clap::Args;
use serde::Serialize;

use super::{json_error, print};
use crate::config::Task;
use crate::error::{Error, NamedBy, Result};
use crate::fuzzy::{self, Consequents, FiredRules, InputGrid};
use crate::output::weights::WeightReader;

#[derive(Args, Debug)]
pub struct FisArgs {
    /// Task file.
    pub config: PathBuf,
    /// The learner whose controller to show.
    #[arg(long)]
    pub agent: String,
    /// A state, one value per input in the config's order, comma-separated; may repeat.
    #[arg(long, allow_hyphen_values = true)]
    pub state: Vec<String>,
    /// Learned weights (a run's weights.safetensors, or facl transfer's): each state also gets
    /// the actor's output u and the critic's value V.
    #[arg(long, value_name = "FILE")]
    pub weights: Option<PathBuf>,
    /// Whose weights: a trial index, or `mean` for the rule-by-rule mean over every trial.
    #[arg(long, value_name = "K|mean", default_value = "0", requires = "weights")]
    pub trial: TrialChoice,
}

/// A trial of a weights file, or their mean.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TrialChoice {
    Index(usize),
    Mean,
}

impl std::str::FromStr for TrialChoice {
    type Err = String;

    fn from_str(text: &str) -> std::result::Result<Self, String> {
        match text {
            "mean" => Ok(Self::Mean),
            _ => text
                .parse()
                .map(Self::Index)
                .map_err(|_| format!("`{text}` is neither a trial index (0, 1, …) nor `mean`")),
        }
    }
}

/// The agent's learned rules from `path`: trial `choice`'s, or the mean over every trial.
fn learned_rules(
    path: &std::path::Path,
    task: &Task,
    agent: usize,
    choice: TrialChoice,
) -> Result<Vec<Consequents>> {
    let reader = WeightReader::open(path).map_err(|e| e.named_by(NamedBy::Arg("--weights")))?;
    let column = reader.schema.columns_for(path, task)?[agent];
    let trials = reader.schema.trials;
    match choice {
        TrialChoice::Index(t) if t < trials => Ok(reader.read(t, column)?.consequents()),
        TrialChoice::Index(t) => Err(Error::BadArgument {
            argument: format!("--trial {t}"),
            message: format!(
                "{} holds {}: give 0 to {} or `mean`",
                path.display(),
                crate::text::counted(trials, "trial"),
                trials.saturating_sub(1)
            ),
        }),
        TrialChoice::Mean => {
            let mut sum: Vec<Consequents> = Vec::new();
            for t in 0..trials {
                let rules = reader.read(t, column)?.consequents();
                if sum.is_empty() {
                    sum = vec![Consequents::default(); rules.len()];
                }
                for (s, k) in sum.iter_mut().zip(&rules) {
                    s.actor += k.actor;
                    s.critic += k.critic;
                }
            }
            let n = trials.max(1) as f32;
            Ok(sum
                .into_iter()
                .map(|k| Consequents {
                    actor: k.actor / n,
                    critic: k.critic / n,
                })
                .collect())
        }
    }
}

#[derive(Serialize)]
struct FiredRule {
    index: u32,
    mf_indices: Vec<u32>,
    strength: f32,
}

#[derive(Serialize)]
struct StateReport {
    state: Vec<f32>,
    fired: Vec<FiredRule>,
    strength_sum: f32,
    /// With `--weights`: the actor's output u (eq. 3) and the critic's value V (eq. 9).
    #[serde(skip_serializing_if = "Option::is_none")]
    u: Option<f32>,
    #[serde(rename = "V", skip_serializing_if = "Option::is_none")]
    v: Option<f32>,
}

#[derive(Serialize)]
struct InputReport<'a> {
    #[serde(flatten)]
    grid: &'a InputGrid,
    centres: Vec<f32>,
}

#[derive(Serialize)]
struct FisReport<'a> {
    agent: &'a str,
    rules: usize,
    fired_per_state: usize,
    strides: &'a [u32],
    inputs: Vec<InputReport<'a>>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    states: Vec<StateReport>,
}

pub fn main(args: FisArgs) -> Result<()> {
    let table =
        crate::config::read_table(&args.config).map_err(|e| e.named_by(super::CONFIG_ARG))?;
    crate::config::FileKind::Task.expect(&args.config, &table, "facl fis")?;
    let task = Task::from_table(&args.config, table)?;
    let learner = task.learner(&args.agent).ok_or_else(|| {
        let names: Vec<&str> = task.learners.iter().map(|l| l.name.as_str()).collect();
        Error::bad_input(
            &args.config,
            "--agent",
            format!("no learner `{}`; allowed: {}", args.agent, names.join(", ")),
        )
    })?;
    let rb = &learner.rule_base;
    let agent = task
        .learners
        .iter()
        .position(|l| l.name == learner.name)
        .expect("found above");
    let learned = match &args.weights {
        Some(path) => Some(learned_rules(path, &task, agent, args.trial)?),
        None => None,
    };
    let mut fired = FiredRules::for_rule_base(rb);
    let mut states = Vec::new();
    for text in &args.state {
        let state: Vec<f32> = text
            .split(',')
            .filter_map(|v| v.trim().parse().ok())
            .collect();
        if state.len() != rb.inputs.len()
            || text.split(',').count() != state.len()
            || state.iter().any(|x| !x.is_finite())
        {
            let names: Vec<&str> = rb.inputs.iter().map(|i| i.name.as_str()).collect();
            return Err(Error::bad_input(
                &args.config,
                "--state",
                format!(
                    "needs {} comma-separated finite numbers ({}), got `{text}`",
                    names.len(),
                    names.join(",")
                ),
            ));
        }
        fuzzy::fire(rb, &state, &mut fired);
        let output = learned
            .as_ref()
            .map(|rules| fuzzy::evaluate::<1>(&fired, rules)[0]);
        states.push(StateReport {
            u: output.map(|k| k.actor),
            v: output.map(|k| k.critic),
            fired: fired
                .index
                .iter()
                .zip(&fired.strength)
                .map(|(&index, &strength)| FiredRule {
                    index,
                    mf_indices: rb.mf_indices(index as usize),
                    strength,
                })
                .collect(),
            strength_sum: fired.strength.iter().sum(),
            state,
        });
    }
    let report = FisReport {
        agent: &learner.name,
        rules: rb.rules,
        fired_per_state: rb.fired_count(),
        strides: &rb.strides,
        inputs: rb
            .inputs
            .iter()
            .map(|grid| InputReport {
                grid,
                centres: grid.centres(),
            })
            .collect(),
        states,
    };
    print(&(serde_json::to_string_pretty(&report).map_err(json_error)? + "\n"));
    Ok(())
}
