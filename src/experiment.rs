//! A transfer study from one file (paper §4): train the source task, apply FRT per trial (target
//! trial k starts from source trial k), train the target with FRT and from scratch on the same
//! seeds, then compute the five transfer metrics and draw the figures.

use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::checkpoint::{self, Checkpoints, Stage};
use crate::config::keys::{Layered, Overrides};
use crate::config::{self, FileKind, Task};
use crate::controls::{self, Control, ControlsSection, StraightLine};
use crate::engine::gpu::GpuOptions;
use crate::engine::{LearnerWeights, StartWeights, TrialJob, TrialResult};
use crate::error::{Error, KeyError, NamedBy, Result};
use crate::frt::{TaskPlan, TransferSection};
use crate::metrics::{self, MetricsOptions, TransferReport};
use crate::study::JobGrid;
use crate::summary::{self, WindowStats};
use crate::train::{self, Backend, EngineMemory, Training, TrialCounts};

/// `[experiment]`: the two task files, relative to the experiment file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentSection {
    pub source: PathBuf,
    pub target: PathBuf,
    /// Where the target's random stream comes from.
    #[serde(default, skip_serializing_if = "TargetSeed::is_same")]
    pub target_seed: TargetSeed,
}

/// The target task's seed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetSeed {
    /// The target task's own `run.seed`: by default the source's, so that target trial k draws
    /// its start jitter and exploration from the same stream as source trial k.
    #[default]
    Same,
    /// A seed drawn from the source's (`noise::derived_seed`): the target's stream is
    /// independent of the source's, and still the same for FRT and scratch.
    Derived,
}

impl TargetSeed {
    fn is_same(&self) -> bool {
        *self == Self::Same
    }

    /// Gives `target` its seed: its own, or one derived from `source`'s.
    pub fn apply(self, source: &Task, target: &mut Task) {
        if self == Self::Derived {
            target.spec.run.seed = crate::noise::derived_seed(source.run().seed, TARGET_STREAM);
        }
    }
}

/// The counter words that derive a target seed ("targ", "et").
const TARGET_STREAM: [u32; 2] = [0x7461_7267, 0x6574_0000];

/// `[plots]`: whose trajectories to draw.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlotsSection {
    /// The trial whose episodes are drawn.
    pub trial: u32,
    /// Target episodes drawn for both conditions; empty: the first, the middle and the last.
    pub episodes: Vec<u32>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentFile {
    pub experiment: ExperimentSection,
    #[serde(default)]
    pub transfer: TransferSection,
    #[serde(default)]
    pub metrics: MetricsOptions,
    #[serde(default)]
    pub plots: PlotsSection,
    #[serde(default)]
    pub controls: ControlsSection,
}

/// A validated experiment: both tasks, the FRT plan and the settings.
pub struct Experiment {
    pub file: PathBuf,
    pub spec: ExperimentFile,
    pub source: Task,
    pub target: Task,
    pub plan: TaskPlan,
    /// Target episodes whose trajectories are recorded for the plots.
    pub plot_episodes: Vec<u32>,
    /// What the loading changed that the user did not ask for, for stderr: a default metrics
    /// window shortened to the episodes ([`DefaultWindows::fit`]).
    pub note: Option<String>,
}

/// Which `[metrics]` windows (`window`, `smoothing`) a file leaves to their defaults. Those are
/// fitted to the episodes asked for (`--episodes 30` is a quick try, not an error); a window
/// written in the file or by `--set` is validated as written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DefaultWindows {
    pub window: bool,
    pub smoothing: bool,
}

impl DefaultWindows {
    /// Every window written: nothing is fitted (a sweep rebuilt from its sweep.json).
    pub const NONE: Self = Self {
        window: false,
        smoothing: false,
    };

    /// Of the `metrics` table of a file (after `--set`); `None`: the file has no `[metrics]`.
    pub fn of(metrics: Option<&toml::Value>) -> Self {
        let unset = |key| {
            !metrics
                .and_then(toml::Value::as_table)
                .is_some_and(|m| m.contains_key(key))
        };
        Self {
            window: unset("window"),
            smoothing: unset("smoothing"),
        }
    }

    /// Shortens each default window longer than `episodes` to `episodes`, and says so.
    pub fn fit(self, options: &mut MetricsOptions, episodes: u32) -> Option<String> {
        let episodes = episodes as usize;
        let mut shortened = Vec::new();
        for (key, default, value) in [
            ("window", self.window, &mut options.window),
            ("smoothing", self.smoothing, &mut options.smoothing),
        ] {
            if default && *value > episodes {
                shortened.push(format!("metrics.{key} from its default {value}"));
                *value = episodes;
            }
        }
        (!shortened.is_empty()).then(|| {
            format!(
                "{} shortened to the {episodes} episodes per trial (--set metrics.window=N \
                 chooses)",
                shortened.join(" and ")
            )
        })
    }
}

/// (name, rule base) of every learner, in learner order, as FRT takes them.
fn named(task: &Task) -> Vec<(&str, &crate::fuzzy::RuleBase)> {
    task.learners
        .iter()
        .map(|l| (l.name.as_str(), &l.rule_base))
        .collect()
}

fn prefixed(prefix: &str, e: KeyError) -> KeyError {
    KeyError::new(format!("{prefix}.{}", e.key), e.message)
}

/// How a target trial starts: from its source trial's weights mapped by FRT, or from zeros.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Condition {
    Frt,
    Scratch,
}

/// A target condition of the experiment's batch: a learning condition, or a control beside them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Arm {
    Learning(Condition),
    Control(Control),
}

impl Condition {
    pub const BOTH: [Self; 2] = [Self::Frt, Self::Scratch];

    pub fn name(self) -> &'static str {
        match self {
            Self::Frt => "frt",
            Self::Scratch => "scratch",
        }
    }
}

impl Experiment {
    /// Refuses, before anything is written or any job is built, an experiment whose source
    /// stage, or target conditions (trained together beside the source's results, the larger
    /// stage), cannot fit in memory on `engine`: from the counts alone.
    pub fn check_memory(&self, engine: EngineMemory) -> Result<()> {
        // The source records the last episode of the plotted trial; the target both learning
        // conditions' plotted episodes of it.
        let source = TrialCounts {
            recorded: 1,
            ..TrialCounts::of(&self.source)
        };
        train::check_counts(&source, engine)?;
        let target = TrialCounts {
            conditions: self.target_conditions() as u64,
            recorded: 2 * self.plot_episodes.len() as u64,
            held_per_trial: train::trial_bytes(&self.source),
            held: train::trajectory_bytes(&self.source),
            ..TrialCounts::of(&self.target)
        };
        train::check_counts(&target, engine)
    }

    /// Target conditions trained together: FRT, scratch and every control of `[controls]`.
    pub fn target_conditions(&self) -> usize {
        2 + self.spec.controls.conditions().len()
    }
}

/// The FRT plan from `source` to `target` under `[transfer]` (error keys start with `transfer.`).
pub fn transfer_plan(
    source: &Task,
    target: &Task,
    transfer: &TransferSection,
) -> Result<TaskPlan, KeyError> {
    TaskPlan::new(&named(source), &named(target), transfer).map_err(|e| prefixed("transfer", e))
}

/// The target's initial weights from one source trial's final weights, mapped by FRT.
pub fn transferred(plan: &TaskPlan, source: &[LearnerWeights]) -> Result<Vec<LearnerWeights>> {
    plan.apply(source)
        .map_err(|e| Error::Run(format!("FRT: {}: {}", e.key, e.message)))
}

/// A target trial's start: its source trial's final weights mapped by FRT when the trial starts,
/// so that the target's initial weights are never all held beside the trained ones.
pub struct Transferred<'a> {
    pub plan: &'a TaskPlan,
    pub source: &'a [LearnerWeights],
}

impl StartWeights for Transferred<'_> {
    fn weights(&self) -> Result<Cow<'_, [LearnerWeights]>> {
        transferred(self.plan, self.source).map(Cow::Owned)
    }
}

/// A control's start: FRT's mapped weights altered as the control says (`Control::alter`),
/// computed when the trial starts as [`Transferred`]'s are.
pub struct ControlStart<'a> {
    pub transferred: &'a Transferred<'a>,
    pub control: Control,
    /// The target's `run.seed`.
    pub seed: u64,
    pub trial: u32,
}

impl StartWeights for ControlStart<'_> {
    fn weights(&self) -> Result<Cow<'_, [LearnerWeights]>> {
        let mut weights = self.transferred.weights()?.into_owned();
        self.control.alter(&mut weights, self.seed, self.trial);
        Ok(Cow::Owned(weights))
    }
}

/// The transfer metrics of `target` trained with FRT and from scratch; `file` (the experiment
/// or sweep file) names the `metrics` table in errors.
pub fn compare(
    file: &Path,
    target: &Task,
    transfer: &[TrialResult],
    scratch: &[TrialResult],
    options: &MetricsOptions,
) -> Result<TransferReport> {
    compare_with_controls(file, target, transfer, scratch, &[], options)
}

/// [`compare`] with each control's rows and its effect against FRT with learning.
pub fn compare_with_controls(
    file: &Path,
    target: &Task,
    transfer: &[TrialResult],
    scratch: &[TrialResult],
    controls: &[(Control, &[TrialResult])],
    options: &MetricsOptions,
) -> Result<TransferReport> {
    let controls: Vec<metrics::ControlTrials> = controls
        .iter()
        .map(|&(control, trials)| metrics::ControlTrials {
            name: control.name(),
            label: control.label(),
            trials,
        })
        .collect();
    metrics::compare_all(target, transfer, scratch, &controls, options)
        .map_err(|e| prefixed("metrics", e).in_file(file))
}

/// An experiment file holds an `[experiment]` table; a task file never does.
pub fn is_experiment(table: &toml::Table) -> bool {
    table.contains_key("experiment")
}

/// The path of one of an experiment's task files, which are relative to the experiment file.
pub fn task_path(experiment_file: &Path, relative: &Path) -> PathBuf {
    experiment_file
        .parent()
        .unwrap_or(Path::new("."))
        .join(relative)
}

/// An experiment file as one table: its own tables with its two task files' tables inlined as
/// `source` and `target`, the key space of `--set` and of a sweep grid over an experiment, each
/// value recorded as its file's.
pub fn read_inlined(path: &Path) -> Result<Layered> {
    let table = config::read_table(path)?;
    let spec: ExperimentFile = config::deserialize(path, table.clone())?;
    let mut inlined = Layered::new(path, table);
    for (name, relative) in [
        ("source", &spec.experiment.source),
        ("target", &spec.experiment.target),
    ] {
        let key = format!("experiment.{name}");
        let task_file = task_path(path, relative);
        let task = FileKind::read(&[FileKind::Task], &task_file, NamedBy::Key(path, &key))?;
        Task::check_as_written(&task_file, &task)?;
        inlined.inline(name, &task_file, task);
    }
    Ok(inlined)
}

/// Takes the inlined task table `name` out of an experiment table from [`read_inlined`].
pub fn take_task_table(path: &Path, inlined: &mut Layered, name: &str) -> Result<toml::Table> {
    inlined.take_table(name).ok_or_else(|| {
        Error::bad_input(
            path,
            name,
            "missing task table (not an experiment with its tasks inlined)",
        )
    })
}

/// What an experiment table with its tasks inlined makes: the settings, both tasks (the target
/// seeded as `target_seed` says) and the FRT plan; `facl experiment` and each point of a sweep
/// over an experiment build them alike.
pub struct Parts {
    pub spec: ExperimentFile,
    pub source: Task,
    pub target: Task,
    pub plan: TaskPlan,
}

impl Parts {
    /// Of `inlined` (from [`read_inlined`], with the overrides or a sweep point's values set),
    /// returned without its task tables; `blame` names what set the value under `within` (``,
    /// `source` or `target`) that an error is about.
    pub fn of_inlined(
        mut inlined: Layered,
        blame: impl Fn(&Layered, &str, Error) -> Error,
    ) -> Result<(Layered, Self)> {
        let path = &inlined.origins().file().to_path_buf();
        let source_table = take_task_table(path, &mut inlined, "source")?;
        let target_table = take_task_table(path, &mut inlined, "target")?;
        let table = &inlined;
        let spec: ExperimentFile =
            config::deserialize(path, table.table().clone()).map_err(|e| blame(table, "", e))?;
        let source = Task::from_table(&task_path(path, &spec.experiment.source), source_table)
            .map_err(|e| blame(table, "source", e))?;
        let mut target = Task::from_table(&task_path(path, &spec.experiment.target), target_table)
            .map_err(|e| blame(table, "target", e))?;
        spec.experiment.target_seed.apply(&source, &mut target);
        let plan = transfer_plan(&source, &target, &spec.transfer)
            .map_err(|e| blame(table, "", e.in_file(path)))?;
        let parts = Self {
            spec,
            source,
            target,
            plan,
        };
        Ok((inlined, parts))
    }
}

impl Experiment {
    /// Loads the experiment and its two tasks with the command line's `overrides`, set in the
    /// experiment table with its tasks inlined ([`read_inlined`]) before validation; an error
    /// in a key an override set names the override.
    pub fn load(path: &Path, overrides: &Overrides) -> Result<Self> {
        let mut table = read_inlined(path)?;
        overrides.apply(FileKind::Experiment, &mut table)?;
        let (table, parts) = Parts::of_inlined(table, |table, within, e| table.blame(within, e))?;
        let Parts {
            mut spec,
            source,
            target,
            plan,
        } = parts;
        let defaults = DefaultWindows::of(table.table().get("metrics"));
        // Every key error of the experiment file's own keys is an override's where one set it.
        let bad = |e: KeyError| table.blame("", e.in_file(path));
        let episodes = target.run().episodes;
        let note = defaults.fit(&mut spec.metrics, episodes);
        spec.metrics
            .validate(episodes as usize)
            .map_err(|e| bad(prefixed("metrics", e)))?;
        metrics::resolve_curve(&target, &spec.metrics).map_err(|e| bad(prefixed("metrics", e)))?;
        if source.run().trials != target.run().trials {
            return Err(Error::bad_input(
                path,
                "experiment",
                format!(
                    "source and target must run the same number of trials (target trial k starts from source trial k); got {} and {}",
                    source.run().trials,
                    target.run().trials
                ),
            ));
        }
        if spec.plots.trial >= target.run().trials {
            let message = format!("must be below the {} trials", target.run().trials);
            return Err(bad(KeyError::new("plots.trial", message)));
        }
        let plot_episodes = if spec.plots.episodes.is_empty() {
            let mut e = vec![0, episodes / 2, episodes - 1];
            e.dedup();
            e
        } else {
            spec.plots.episodes.clone()
        };
        if let Some(e) = plot_episodes.iter().find(|&&e| e >= episodes) {
            let message = format!("episode {e} is not below the {episodes} target episodes");
            return Err(bad(KeyError::new("plots.episodes", message)));
        }
        Ok(Self {
            file: path.to_path_buf(),
            spec,
            source,
            target,
            plan,
            plot_episodes,
            note,
        })
    }
}

/// Everything an experiment produced.
pub struct ExperimentResults {
    pub source: Training,
    /// Target trials trained with FRT, then from scratch, each in trial order.
    pub transfer: Vec<TrialResult>,
    pub scratch: Vec<TrialResult>,
    /// Every control of `[controls]`, in `ControlsSection::conditions` order, same seeds.
    pub controls: Vec<(Control, Vec<TrialResult>)>,
    /// The target runner's straight lines, where it is the only learner.
    pub straight_lines: Option<Vec<StraightLine>>,
    pub target_wall: std::time::Duration,
    pub target_agent_steps: u64,
    pub target_backend: Backend,
    pub report: TransferReport,
}

impl ExperimentResults {
    /// The trials of `control`, when `[controls]` trained it.
    pub fn control(&self, control: Control) -> Option<&[TrialResult]> {
        self.controls
            .iter()
            .find(|(c, _)| *c == control)
            .map(|(_, trials)| trials.as_slice())
    }

    /// With `[controls] no_learning`, both no-learning conditions' statistics over the last
    /// `[metrics] window` target episodes: FRT's, then scratch's.
    pub fn no_learning_windows(&self, experiment: &Experiment) -> Option<[WindowStats; 2]> {
        let episodes = experiment.target.run().episodes;
        let last = episodes.saturating_sub(experiment.spec.metrics.window as u32)..episodes;
        let frt = self.control(Control::FrtNoLearning)?;
        let scratch = self.control(Control::ScratchNoLearning)?;
        Some([frt, scratch].map(|trials| summary::window(trials, last.clone())))
    }
}

/// Runs the study. `progress(stage, episodes)` reports finished episodes per stage.
pub fn run(
    experiment: &Experiment,
    backend: Backend,
    progress: &(dyn Fn(&str, u64) + Sync),
) -> Result<ExperimentResults> {
    run_with(experiment, backend, &GpuOptions::default(), None, progress)
}

impl Experiment {
    /// What identifies the study's work in a checkpoint: its file and both tasks, after every
    /// override.
    pub fn identity(&self) -> serde_json::Map<String, serde_json::Value> {
        let json = |value: serde_json::Result<serde_json::Value>| {
            value.expect("a validated configuration is JSON")
        };
        serde_json::Map::from_iter([
            ("version".into(), env!("CARGO_PKG_VERSION").into()),
            ("experiment".into(), json(serde_json::to_value(&self.spec))),
            (
                "source".into(),
                json(serde_json::to_value(&self.source.spec)),
            ),
            (
                "target".into(),
                json(serde_json::to_value(&self.target.spec)),
            ),
        ])
    }
}

/// `run` with the GPU engine's settings given, and checkpoints written and resumed stage by
/// stage (the source, then both target conditions) where `checkpoints` says.
pub fn run_with(
    experiment: &Experiment,
    backend: Backend,
    gpu: &GpuOptions,
    checkpoints: Option<&Checkpoints>,
    progress: &(dyn Fn(&str, u64) + Sync),
) -> Result<ExperimentResults> {
    let identity = experiment.identity();
    let train_stage = |name: &str, task: &Task, jobs: &[TrialJob]| -> Result<Training> {
        let progress = |n| progress(name, n);
        match checkpoints {
            Some(checkpoints) => {
                let stage = Stage {
                    name,
                    task,
                    identity: identity.clone(),
                    // The target stage starts from the source's weights: a signal there must
                    // not cost the source.
                    keep_when_done: name == "source",
                };
                checkpoint::train_stage(&stage, jobs, backend, gpu, checkpoints, &progress)
            }
            None => train::train_with(jobs, backend, gpu, &progress),
        }
    };
    let trials = experiment.source.run().trials;
    let source_last = [experiment.source.run().episodes - 1];
    let source_jobs: Vec<TrialJob> = (0..trials)
        .map(|trial| TrialJob {
            record: if trial == experiment.spec.plots.trial {
                &source_last
            } else {
                &[]
            },
            ..TrialJob::new(&experiment.source, trial)
        })
        .collect();
    let source = train_stage("source", &experiment.source, &source_jobs)?;

    let initial: Vec<Transferred> = source
        .results
        .iter()
        .map(|r| Transferred {
            plan: &experiment.plan,
            source: &r.weights,
        })
        .collect();
    let record = |trial: u32| -> &[u32] {
        if trial == experiment.spec.plots.trial {
            &experiment.plot_episodes
        } else {
            &[]
        }
    };
    // Both target conditions and their controls train in one batch: the GPU steps them in the
    // same dispatches. Only the learning conditions record trajectories.
    let frozen = controls::without_learning(&experiment.target);
    let control_list = experiment.spec.controls.conditions();
    let seed = experiment.target.run().seed;
    let arms: Vec<Arm> = Condition::BOTH
        .into_iter()
        .map(Arm::Learning)
        .chain(control_list.iter().copied().map(Arm::Control))
        .collect();
    let grid = JobGrid::new(1, arms, trials);
    let starts: Vec<Option<ControlStart>> = grid
        .keys()
        .map(|key| match key.condition {
            Arm::Control(control) => Some(ControlStart {
                transferred: &initial[key.trial as usize],
                control,
                seed,
                trial: key.trial,
            }),
            Arm::Learning(_) => None,
        })
        .collect();
    let jobs: Vec<TrialJob> = grid
        .keys()
        .zip(&starts)
        .map(|(key, start)| {
            let trial = key.trial;
            match key.condition {
                Arm::Learning(condition) => TrialJob {
                    initial: (condition == Condition::Frt)
                        .then_some(&initial[trial as usize] as &dyn StartWeights),
                    record: record(trial),
                    ..TrialJob::new(&experiment.target, trial)
                },
                Arm::Control(control) => {
                    let task = if control.frozen() {
                        &frozen
                    } else {
                        &experiment.target
                    };
                    TrialJob {
                        initial: start
                            .as_ref()
                            .filter(|_| control.transferred())
                            .map(|s| s as &dyn StartWeights),
                        ..TrialJob::new(task, trial)
                    }
                }
            }
        })
        .collect();
    let started = Instant::now();
    let target = train_stage("target", &experiment.target, &jobs)?;
    let target_wall = started.elapsed();
    let target_agent_steps = target.agent_steps(&jobs);
    let target_backend = target.backend;
    let mut cells = grid.cells(target.results);
    let mut take = |arm: Arm| cells.take(0, arm).expect("an arm of the grid");
    let transfer = take(Arm::Learning(Condition::Frt));
    let scratch = take(Arm::Learning(Condition::Scratch));
    let controls: Vec<(Control, Vec<TrialResult>)> = control_list
        .iter()
        .map(|&c| (c, take(Arm::Control(c))))
        .collect();
    let straight_lines = controls::straight_lines(&experiment.target)?;
    let named: Vec<(Control, &[TrialResult])> =
        controls.iter().map(|(c, t)| (*c, t.as_slice())).collect();
    let report = compare_with_controls(
        &experiment.file,
        &experiment.target,
        &transfer,
        &scratch,
        &named,
        &experiment.spec.metrics,
    )?;
    Ok(ExperimentResults {
        source,
        transfer,
        scratch,
        controls,
        straight_lines,
        target_wall,
        target_agent_steps,
        target_backend,
        report,
    })
}
