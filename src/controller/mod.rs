//! A learned controller, as a fuzzy-control tool sees it: one learner's rule base and input
//! variables with the consequents of one trial, or their rule-by-rule mean over trials (the
//! outputs are linear in the consequents, so the mean controller's output is the mean of the
//! trials' outputs). It evaluates a state as the engines do (`fuzzy::fire` then
//! `fuzzy::evaluate`), so what `facl fis`, `facl surface` and `facl export` show is what ran.
//!
//! - `surface`: the actor's or critic's output over one or two inputs, the others held.
//! - `fll` and `matlab`: the controller as fuzzylite's FLL and MATLAB's `.fis` text, one
//!   zero-order Takagi–Sugeno rule per rule of the base.

mod fll;
mod matlab;
mod surface;

use std::path::Path;

pub use fll::fll;
pub use matlab::matlab_fis;
pub use surface::{Axis, Surface};

use crate::config::{FeatureKind, InputSection, Task};
use crate::engine::LearnerWeights;
use crate::error::{Error, NamedBy, Result};
use crate::fuzzy::{self, Consequents, FiredRules, RuleBase};
use crate::games::ActionMode;
use crate::output::weights::WeightReader;

/// Which trial's weights of a file: one trial, or the mean over every trial.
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

/// Which of the two controllers sharing the rule base.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActorOrCritic {
    /// The actor's action u (eq. 3).
    Actor,
    /// The critic's value V (eq. 9).
    Critic,
}

impl ActorOrCritic {
    pub fn symbol(self) -> &'static str {
        match self {
            Self::Actor => "u",
            Self::Critic => "V",
        }
    }

    pub fn of(self, k: Consequents) -> f32 {
        match self {
            Self::Actor => k.actor,
            Self::Critic => k.critic,
        }
    }
}

/// The unit of an input feature: lengths in the game's length unit (metres, as its speeds are
/// per second), angles in radians.
pub fn feature_unit(feature: FeatureKind) -> &'static str {
    match feature {
        FeatureKind::Dx | FeatureKind::Dy | FeatureKind::Distance => "m",
        FeatureKind::Bearing
        | FeatureKind::Heading
        | FeatureKind::RelativeBearing
        | FeatureKind::Aspect => "rad",
    }
}

/// Largest rule base `facl export` writes as text without `--allow-large`: each rule is a line,
/// and a million lines is more than the fuzzy tools load in reasonable time.
pub const MAX_TEXT_RULES: usize = 100_000;

/// One membership function of an exported input. The outer two are shoulders (full degree from
/// their centre outwards), so a state outside the range fires as the engines' clamping fires it.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Membership {
    /// Degree 1 up to `top`, falling to 0 at `zero`.
    FallingShoulder { top: f64, zero: f64 },
    /// Feet at `[0]` and `[2]`, apex at `[1]`.
    Triangle([f64; 3]),
    /// Degree 0 up to `zero`, rising to 1 at `top` and beyond.
    RisingShoulder { zero: f64, top: f64 },
}

/// An input's MFs, in order: uniform triangles on the grid's centres (in f64, so the vertices
/// are those the grid's f32 range defines) with shoulders at both ends.
fn memberships(input: &InputSection) -> Vec<Membership> {
    let [lo, hi] = input.range.map(f64::from);
    let last = input.mfs as usize - 1;
    let centre = |k: usize| lo + k as f64 * (hi - lo) / last as f64;
    (0..=last)
        .map(|k| match k {
            0 => Membership::FallingShoulder {
                top: centre(0),
                zero: centre(1),
            },
            k if k == last => Membership::RisingShoulder {
                zero: centre(last - 1),
                top: centre(last),
            },
            k => Membership::Triangle([centre(k - 1), centre(k), centre(k + 1)]),
        })
        .collect()
}

/// A name both formats take unquoted in rules: a letter or `_`, then letters, digits or `_`.
fn check_name(what: &str, name: &str) -> Result<()> {
    let mut chars = name.chars();
    let valid = chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_');
    if valid {
        Ok(())
    } else {
        Err(Error::Run(format!(
            "{what} `{name}` is not a name fuzzy tools accept (a letter or `_`, then letters, digits or `_`)"
        )))
    }
}

/// The range an exported output declares: its consequents' extent, widened by 1 either side
/// when every consequent is equal (both formats want `lo < hi`).
fn output_range(rules: &[Consequents], output: ActorOrCritic) -> [f64; 2] {
    let (lo, hi) = rules
        .iter()
        .map(|&k| f64::from(output.of(k)))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo < hi {
        [lo, hi]
    } else {
        [lo - 1.0, hi + 1.0]
    }
}

/// One learner's learned controllers (actor and critic) on its rule base.
#[derive(Clone, Debug)]
pub struct Controller {
    /// The learner's name.
    pub agent: String,
    pub inputs: Vec<InputSection>,
    pub rule_base: RuleBase,
    /// One per rule, in rule order.
    pub rules: Vec<Consequents>,
    /// Whose weights, in words: `trial 3 of runs/x/weights.safetensors`.
    pub provenance: String,
    /// The same without the file, for a figure's title: `trial 3`, `mean of 30 trials`.
    pub whose: String,
    /// What the actor's output drives, where known (weights files record it since it mattered
    /// for a figure's unit).
    pub action: Option<ActionMode>,
}

impl Controller {
    /// The controller of `agent` on `inputs` with the consequents `weights`.
    pub fn new(
        agent: &str,
        inputs: &[InputSection],
        weights: &LearnerWeights,
        provenance: String,
    ) -> Self {
        Self {
            agent: agent.to_string(),
            inputs: inputs.to_vec(),
            rule_base: RuleBase::new(inputs.iter().map(InputSection::grid).collect()),
            rules: weights.consequents(),
            whose: provenance.clone(),
            provenance,
            action: None,
        }
    }

    /// `agent`'s controller in the weights file `path`: trial `choice`'s, or the mean over every
    /// trial (read a trial at a time).
    pub fn read(path: &Path, agent: &str, choice: TrialChoice) -> Result<Self> {
        let reader = WeightReader::open_input(path, NamedBy::Arg("WEIGHTS"))?;
        Self::from_reader(&reader, agent, choice)
    }

    /// `read`, of a file whose learners must match `task`'s by name and inputs.
    pub fn read_for_task(
        path: &Path,
        task: &Task,
        agent: &str,
        choice: TrialChoice,
    ) -> Result<Self> {
        let reader = WeightReader::open_input(path, NamedBy::Arg("--weights"))?;
        reader.schema.columns_for(path, task)?;
        Self::from_reader(&reader, agent, choice)
    }

    fn from_reader(reader: &WeightReader, agent: &str, choice: TrialChoice) -> Result<Self> {
        let path = reader.path();
        let schema = &reader.schema;
        let Some(column) = schema.learner_index(agent) else {
            return Err(Error::BadArgument {
                argument: format!("--agent {agent}"),
                message: format!(
                    "{} holds no learner `{agent}`; allowed: {}",
                    path.display(),
                    schema.learner_names()
                ),
            });
        };
        let learner = &schema.learners[agent];
        let trials = schema.trials;
        let (rules, which) = match choice {
            TrialChoice::Index(t) if t < trials => {
                (reader.read(t, column)?.consequents(), format!("trial {t}"))
            }
            TrialChoice::Index(t) => {
                return Err(Error::BadArgument {
                    argument: format!("--trial {t}"),
                    message: format!(
                        "{} holds {}: give 0 to {} or `mean`",
                        path.display(),
                        crate::text::counted(trials, "trial"),
                        trials.saturating_sub(1)
                    ),
                });
            }
            TrialChoice::Mean => {
                let mut sum = vec![Consequents::default(); learner.rules];
                for t in 0..trials {
                    for (s, k) in sum.iter_mut().zip(reader.read(t, column)?.consequents()) {
                        s.actor += k.actor;
                        s.critic += k.critic;
                    }
                }
                // `open_input` refused a file of no trials, so this mean is of one or more.
                let n = trials as f32;
                let mean = sum
                    .into_iter()
                    .map(|k| Consequents {
                        actor: k.actor / n,
                        critic: k.critic / n,
                    })
                    .collect();
                (
                    mean,
                    format!("mean of {}", crate::text::counted(trials, "trial")),
                )
            }
        };
        Ok(Self {
            agent: agent.to_string(),
            inputs: learner.inputs.clone(),
            rule_base: learner.rule_base(),
            rules,
            provenance: format!("{which} of {}", path.display()),
            whose: which,
            action: learner.action,
        })
    }

    /// Position of the input `name`, or an error naming `argument` and the inputs there are.
    pub fn input(&self, argument: &str, name: &str) -> Result<usize> {
        self.rule_base
            .input_position(name)
            .ok_or_else(|| Error::BadArgument {
                argument: format!("{argument} {name}"),
                message: format!(
                    "`{}` has no input `{name}`; allowed: {}",
                    self.agent,
                    self.input_names().join(", ")
                ),
            })
    }

    pub fn input_names(&self) -> Vec<&str> {
        self.inputs.iter().map(|i| i.name.as_str()).collect()
    }

    /// A fired-rule buffer for `output`'s calls.
    pub fn fired_rules(&self) -> FiredRules {
        FiredRules::for_rule_base(&self.rule_base)
    }

    /// Both controllers' outputs at `state` (one value per input, clamped to its range as the
    /// engines clamp it), with `fired` as scratch space.
    pub fn output(&self, state: &[f32], fired: &mut FiredRules) -> Consequents {
        fuzzy::fire(&self.rule_base, state, fired);
        fuzzy::evaluate::<1>(fired, &self.rules)[0]
    }

    /// Refuses a rule base too large for a text format unless `allow_large` (`--allow-large`),
    /// and names the fuzzy tools cannot read.
    pub fn check_exportable(&self, allow_large: bool) -> Result<()> {
        if self.rule_base.rules > MAX_TEXT_RULES && !allow_large {
            return Err(Error::BadArgument {
                argument: format!("--agent {}", self.agent),
                message: format!(
                    "`{}` has {} rules, over the {} a text format is written with; pass \
                     --allow-large to write them anyway",
                    self.agent,
                    crate::text::grouped(self.rule_base.rules as u64),
                    crate::text::grouped(MAX_TEXT_RULES as u64)
                ),
            });
        }
        check_name("learner", &self.agent)?;
        for input in &self.inputs {
            check_name("input", &input.name)?;
            if input.periodic {
                return Err(Error::Run(format!(
                    "input `{}` of `{}` is periodic (its first and last MFs meet across ±π), which \
                     neither fuzzylite nor MATLAB's .fis can express: their MFs lie on a line",
                    input.name, self.agent
                )));
            }
        }
        Ok(())
    }

    /// The middle of each input's range: where `facl surface` holds inputs not given, as
    /// MATLAB's `gensurf` does.
    pub fn range_midpoints(&self) -> Vec<f32> {
        self.inputs
            .iter()
            .map(|i| 0.5 * (i.range[0] + i.range[1]))
            .collect()
    }
}
