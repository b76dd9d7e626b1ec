//! The `facl` command line: one file per subcommand, parsing and printing only.

mod adapters;
mod bench;
mod experiment;
mod export;
mod fis;
mod merge;
mod plan;
mod progress;
mod run;
mod surface;
mod sweep;
mod transfer;

use std::path::{Path, PathBuf};

use clap::{Args, Parser, Subcommand};

use crate::config::keys::{Definition, KeyPath, Layered, Overrides, Value};
use crate::config::{self, FileKind, Task};
use crate::engine::gpu::{GpuOptions, Layout};
use crate::error::{Error, Result};
use crate::runs;
use crate::train::Backend;

#[derive(Parser, Debug)]
#[command(
    name = "facl",
    version,
    about = "GPU-batched Fuzzy Actor-Critic Learning trials with Fuzzy Rule Transfer"
)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The commands, in the order the README gives them. Options shared by several commands (the
/// overrides of `TaskArgs`) take each command's own help where their meaning differs.
#[derive(Subcommand, Debug)]
enum Command {
    /// Train every trial of one task and write episodes.csv, weights.safetensors and run.json.
    Run(run::RunArgs),
    /// Source → FRT → target with and without transfer; writes the metrics report and plots.
    #[command(
        mut_arg("trials", |a| a.help("Trials of each task, so trials per condition (overrides run.trials of both)")),
        mut_arg("episodes", |a| a.help("Episodes per trial of both tasks (overrides run.episodes of both)")),
        mut_arg("seed", |a| a.help("Seed of both tasks (overrides run.seed of both)")),
        mut_arg("set", |a| a.help(SET_IN_EXPERIMENT)),
    )]
    Experiment(experiment::ExperimentArgs),
    /// Fuzzy Rule Transfer alone: map trained source weights onto a target task's rule bases.
    Transfer(transfer::TransferArgs),
    /// A grid of task parameters × trials in resumable, shardable chunks; sweep.csv and report.md.
    #[command(
        mut_arg("trials", |a| a.help("Trials per point (overrides sweep.trials)")),
        mut_arg("episodes", |a| a.help("Episodes per trial at every point (overrides run.episodes of the base)")),
        mut_arg("seed", |a| a.help("Seed of every point (overrides run.seed of the base)")),
        mut_arg("set", |a| a.help(SET_IN_SWEEP)),
    )]
    Sweep(sweep::SweepArgs),
    /// Combine the shard directories of one sweep.
    Merge(merge::MergeArgs),
    /// How the GPU path would run a task's trials here or on a profiled device (--profile h100).
    Plan(plan::PlanArgs),
    /// List the adapters wgpu sees, their limits, and which one the engine would pick.
    Adapters(adapters::AdaptersArgs),
    /// Print a controller's rule-base schema and, for given states, its fired rules (JSON).
    Fis(fis::FisArgs),
    /// Draw a learned actor (or critic) over one or two inputs, the others held (a PNG).
    Surface(surface::SurfaceArgs),
    /// Write a learned controller as fuzzylite's FLL or MATLAB's .fis.
    Export(export::ExportArgs),
    /// Measure throughput (agent-steps per second) of every engine path.
    Bench(bench::BenchArgs),
}

const SET_IN_EXPERIMENT: &str = "Set a key of either task as `source.KEY` or `target.KEY` (give both \
    to set both), or of the experiment file's `transfer.`, `metrics.` and `plots.` tables, e.g. \
    `--set target.game.penalty=0.4`; may repeat. VALUE is TOML (`0.4`, `true`, `\"text\"`, \
    `[1.0, 2.0]`); a bare word that is none of these is a string; a number names a list item \
    (`target.learners.evader.inputs.0.mfs=5`)";

const SET_IN_SWEEP: &str = "Set a key of the sweep file's own `sweep.`, `metrics.` and `best.` \
    tables, or of its base (a task key; with an experiment base `source.KEY`, `target.KEY`, \
    `transfer.KEY`), e.g. `--set metrics.window=20` or `--set learning.gamma=0.9`; may repeat. A \
    key the grid sets is refused. VALUE is TOML (`0.4`, `true`, `\"text\"`, `[1.0, 2.0]`); a bare \
    word that is none of these is a string; a number names a list item";

pub fn dispatch(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run(args) => run::main(args),
        Command::Fis(args) => fis::main(args),
        Command::Surface(args) => surface::main(args),
        Command::Export(args) => export::main(args),
        Command::Bench(args) => bench::main(args),
        Command::Plan(args) => plan::main(args),
        Command::Adapters(args) => adapters::main(args),
        Command::Experiment(args) => experiment::main(args),
        Command::Transfer(args) => transfer::main(args),
        Command::Sweep(args) => sweep::main(args),
        Command::Merge(args) => merge::main(args),
    }
}

/// Overrides of a task's configuration (an experiment's or a sweep's: their commands give
/// these options their own help).
#[derive(Args, Debug, Clone)]
pub struct TaskArgs {
    /// Trials (overrides run.trials).
    #[arg(long, value_parser = positive_count, allow_negative_numbers = true)]
    pub trials: Option<u32>,
    /// Episodes per trial (overrides run.episodes).
    #[arg(long, value_parser = positive_count, allow_negative_numbers = true)]
    pub episodes: Option<u32>,
    /// Seed of the random stream (overrides run.seed).
    #[arg(long, value_parser = seed, allow_negative_numbers = true)]
    pub seed: Option<u64>,
    /// Set any key of the task file, e.g. `--set learning.beta0=0` (the no-learning control) or
    /// `--set game.penalty=0.4`; may repeat. VALUE is TOML (`0.4`, `true`, `"text"`, `[1.0,
    /// 2.0]`); a bare word that is none of these is a string (`--set
    /// learners.evader.action=heading`); a number names a list item
    /// (`learners.evader.inputs.0.mfs=5`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

/// A count flag's value (`--trials 64`): a whole number from 1. `--trials -1` reaches this (not
/// clap's advice to write `-- -1`), so that the refusal says what the flag takes.
pub fn positive_count(text: &str) -> std::result::Result<u32, String> {
    match text.trim().parse::<i128>() {
        Ok(n) if (1..=i128::from(u32::MAX)).contains(&n) => Ok(n as u32),
        _ => Err(format!(
            "must be a positive integer (1 to {})",
            crate::text::grouped(u32::MAX.into())
        )),
    }
}

/// `--seed`'s value: a whole number TOML can hold (up to 2^63 − 1), as `run.seed` in the file
/// and in run.json; a larger one would wrap to a negative seed.
pub fn seed(text: &str) -> std::result::Result<u64, String> {
    match text.trim().parse::<i128>() {
        Ok(n) if (0..=i128::from(i64::MAX)).contains(&n) => Ok(n as u64),
        _ => Err(format!(
            "must be a whole number from 0 to {} (the largest a TOML file holds)",
            crate::text::grouped(i64::MAX as u64)
        )),
    }
}

/// Overrides and engine choices shared by every command that trains.
#[derive(Args, Debug, Clone)]
pub struct TrainArgs {
    #[command(flatten)]
    pub task: TaskArgs,
    #[arg(long, default_value = "auto", value_parser = backend_parser())]
    pub backend: Backend,
    /// CPU path: worker threads (default: one per core, or RAYON_NUM_THREADS); on a shared
    /// machine or a Slurm node, the cores given to the job.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
    #[command(flatten)]
    pub gpu: GpuArgs,
    #[command(flatten)]
    pub display: progress::DisplayArgs,
}

/// `--backend`'s values, named and explained by the engine's [`Backend`].
fn backend_parser() -> impl clap::builder::TypedValueParser<Value = Backend> {
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(Backend::ALL.map(|b| PossibleValue::new(b.name()).help(b.help())))
        .map(|name| {
            *Backend::ALL
                .iter()
                .find(|b| b.name() == name)
                .expect("the parser accepts only the backends' names")
        })
}

/// `--lanes N` (run, plan, bench): the GPU kernel's lanes per trial, forced.
#[derive(Args, Debug, Clone)]
pub struct LanesArgs {
    /// GPU path: lanes per trial (a power of two from 1 to the rules the task's largest
    /// controller fires; default: the planner's choice, 1 on a software adapter).
    #[arg(long, value_name = "N")]
    pub lanes: Option<usize>,
}

impl LanesArgs {
    /// `options` with the lanes forced for `task` (read from `config`), if any.
    pub fn apply(&self, config: &Path, task: &Task, options: GpuOptions) -> Result<GpuOptions> {
        let Some(lanes) = self.lanes else {
            return Ok(options);
        };
        let layout = Layout::forced(lanes, task)
            .map_err(|message| Error::bad_input(config, "--lanes", message))?;
        Ok(GpuOptions { layout, ..options })
    }
}

/// How the GPU path runs.
#[derive(Args, Debug, Clone)]
pub struct GpuArgs {
    /// GPU path: steps each dispatch runs (bounds a dispatch's duration).
    #[arg(long, default_value_t = GpuOptions::default().steps_per_dispatch, value_parser = clap::value_parser!(u32).range(1..))]
    pub steps_per_dispatch: u32,
}

impl GpuArgs {
    pub fn options(&self) -> GpuOptions {
        GpuOptions {
            steps_per_dispatch: self.steps_per_dispatch,
            ..GpuOptions::default()
        }
    }
}

impl TrainArgs {
    pub fn gpu_options(&self) -> GpuOptions {
        self.gpu.options()
    }

    pub fn engine(&self) -> runs::Engine {
        runs::Engine {
            backend: self.backend,
            gpu: self.gpu_options(),
        }
    }

    /// Sets the CPU path's worker threads (`--threads`) for the rest of the process.
    pub fn set_threads(&self) -> Result<()> {
        let Some(threads) = self.threads else {
            return Ok(());
        };
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads.into())
            .build_global()
            .map_err(|e| Error::Run(format!("--threads {threads}: {e}")))
    }
}

impl TaskArgs {
    /// The overrides as typed, each with its flag or `--set` (and its position): `--trials`,
    /// `--episodes` and `--seed` set every task of the file `config`, then the `--set`s in
    /// order. A `--set` with a control character is refused as typed: TOML would read a
    /// newline's second line as another key and drop it.
    pub fn overrides(&self, config: &Path) -> Result<Overrides> {
        let flags = [
            ("--trials", "run.trials", self.trials.map(i64::from)),
            ("--episodes", "run.episodes", self.episodes.map(i64::from)),
            ("--seed", "run.seed", self.seed.map(|s| s as i64)),
        ];
        let every_task = flags
            .into_iter()
            .filter_map(|(flag, key, value)| Some((KeyPath::parse(key), Value::flag(flag, value?))))
            .collect();
        let set = self
            .set
            .iter()
            .enumerate()
            .map(|(i, text)| {
                if text.chars().any(char::is_control) {
                    let typed = text.escape_debug().to_string();
                    return Err(Error::BadArgument {
                        argument: format!("--set {}", crate::text::echo(&typed)),
                        message: "holds a newline or other control character; give one \
                                  KEY=VALUE per --set (repeat --set for several)"
                            .into(),
                    });
                }
                let definition = Definition::Set {
                    text: text.clone(),
                    position: i + 1,
                };
                let (key, val) = config::parse_assignment(text).map_err(|e| {
                    if text.contains('=') {
                        definition.blame(e, config)
                    } else {
                        Error::BadArgument {
                            argument: definition.to_string(),
                            message: e.message,
                        }
                    }
                })?;
                Ok((KeyPath::parse(&key), Value { val, definition }))
            })
            .collect::<Result<_>>()?;
        Ok(Overrides { every_task, set })
    }

    /// The task file `path` for `command`, validated as written, then with the overrides.
    pub fn load_task(&self, path: &Path, command: &str) -> Result<Task> {
        let table = config::FileKind::Task.read_config(path, command)?;
        self.task_of_table(path, table)
    }

    /// `table`, read from the task file `path`, validated as written, then with the overrides.
    pub fn task_of_table(&self, path: &Path, table: toml::Table) -> Result<Task> {
        Task::check_as_written(path, &table)?;
        let mut task = Layered::new(path, table);
        self.overrides(path)?.apply(FileKind::Task, &mut task)?;
        Task::from_table(path, task.table().clone()).map_err(|e| task.blame("", e))
    }
}

/// How errors name the positional input file of `run`, `fis`, `experiment` and `sweep`.
pub use crate::config::CONFIG_ARG;

/// Output directory and whether existing files may be overwritten.
#[derive(Args, Debug, Clone)]
pub struct OutArgs {
    /// Output directory (default: `runs/<config name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Start over in an existing output directory facl wrote: first remove the files its
    /// record (status.json) lists, and nothing else. Refused for a directory without facl's
    /// record, and for one another command is writing.
    #[arg(long)]
    pub force: bool,
}

impl OutArgs {
    pub fn output(&self, config: &Path) -> runs::Output {
        runs::Output::for_config(config, self.out.clone(), self.force)
    }
}

/// Checkpoints of `run`, `experiment` and `sweep` (its chunk in progress).
#[derive(Args, Debug, Clone)]
pub struct CheckpointArgs {
    /// Write a checkpoint this often: a duration (`90s`, `10m`, `1h 30m`) or a count of
    /// episodes (`50ep`). SIGTERM and SIGINT write one in any case, then exit with status 75.
    #[arg(long, value_name = "DURATION|Nep")]
    pub checkpoint_every: Option<crate::checkpoint::Interval>,
    /// Go on from the output directory's checkpoint, to the files an uninterrupted run writes;
    /// with no directory or no checkpoint yet, start from the beginning (so that a requeued job
    /// can always pass it); a run that completed is left as it is.
    #[arg(long, conflicts_with = "force")]
    pub resume: bool,
}

impl CheckpointArgs {
    pub fn checkpointing(&self) -> runs::Checkpointing {
        runs::Checkpointing {
            every: self.checkpoint_every,
            resume: self.resume,
            stop: None,
        }
    }
}

/// What a resume of a completed run says.
pub fn completed(out: &runs::Output) {
    eprintln!(
        "note: {} holds this command's completed work, of the same configuration; nothing to resume",
        out.dir.display()
    );
}

pub fn json_error(e: serde_json::Error) -> Error {
    Error::Run(format!("JSON: {e}"))
}

/// Writes to stdout; a closed pipe (`facl … | head`) is not an error worth a panic.
pub fn print(text: &str) {
    use std::io::Write;
    let _ = std::io::stdout().write_all(text.as_bytes());
}
