//! `facl fis CONFIG --agent NAME [--state x1,x2,...]... [--weights FILE [--trial K|mean]]`: a
//! controller's schema and fired rules, and with learned weights its output at each state.

use std::path::PathBuf;

use clap::Args;
use serde::Serialize;

use super::{json_error, print};
use crate::config::Task;
use crate::controller::{Controller, TrialChoice};
use crate::error::{Error, Result};
use crate::fuzzy::{self, FiredRules, InputGrid};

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
    let table = crate::config::FileKind::Task.read_config(&args.config, "facl fis")?;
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
    let learned = match &args.weights {
        Some(path) => Some(Controller::read_for_task(
            path,
            &task,
            &learner.name,
            args.trial,
        )?),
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
            .map(|controller| fuzzy::evaluate::<1>(&fired, &controller.rules)[0]);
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
