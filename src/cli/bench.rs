//! `facl bench [--json]`: throughput of every engine path on this machine.
//!
//! SIGTERM or SIGINT stops it at the point in progress; the report (tables, `--json-out`,
//! `--plot`) is still written with the points measured before it, and it exits with status 75.

use std::io::Write;
use std::path::{Path, PathBuf};

use clap::Args;

use super::{json_error, print};
use crate::bench::{self, BenchHooks, BenchOptions, CompletedPoint};
use crate::checkpoint::Preemption;
use crate::engine::cpu::StepBuild;
use crate::error::{Error, GpuError, GpuErrorKind, Result};
use crate::output::{NewFile, write_atomic};
use crate::report;

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Task files to measure.
    #[arg(long, num_args = 1.., default_values = ["configs/pursuit_1v1.toml", "configs/pursuit_1v2.toml", "configs/pursuit_1v3.toml", "configs/territory_1v2.toml"])]
    pub tasks: Vec<PathBuf>,
    /// Largest trial count (powers of 4 from 1 up to this).
    #[arg(long, default_value_t = 16_384, value_parser = clap::value_parser!(u32).range(1..))]
    pub max_trials: u32,
    /// Trial counts to measure instead of the powers of 4 (e.g. `--trial-counts 1,10,100`).
    #[arg(long, value_delimiter = ',', value_parser = clap::value_parser!(u32).range(1..))]
    pub trial_counts: Option<Vec<u32>>,
    /// Timed repetitions per point (after one warm-up).
    #[arg(long, default_value_t = 3, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub repetitions: usize,
    /// Agent-steps per repetition, at least.
    #[arg(long, default_value_t = 2_000_000)]
    pub min_agent_steps: u64,
    /// GiB of weights one point may hold; points above it (trial counts and steps-per-dispatch
    /// points alike) are left out.
    #[arg(long, default_value_t = 4.0, value_parser = positive_gib)]
    pub memory_gib: f64,
    /// Print one JSON document instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Also write the JSON document to this file (the tables still print).
    #[arg(long)]
    pub json_out: Option<PathBuf>,
    /// Append each point to this file as a line of JSON as soon as it is measured (with its
    /// task and sweep), so that a bench cut short keeps every point it finished.
    #[arg(long)]
    pub jsonl: Option<PathBuf>,
    /// Measure only the CPU paths.
    #[arg(long)]
    pub cpu_only: bool,
    /// Also measure the CPU path on all threads with the step compiled for these instruction
    /// sets (`baseline`, `avx2`, `avx512`; default: `avx2` on a CPU with AVX-512, where a run
    /// uses AVX-512, so that the two are compared in one bench).
    #[arg(long, value_delimiter = ',', value_parser = step_build)]
    pub cpu_builds: Option<Vec<StepBuild>>,
    /// Measure only the GPU paths (every usable adapter).
    #[arg(long, conflicts_with = "cpu_only")]
    pub gpu_only: bool,
    /// The FRT pass's source task file (with `--frt-target`: the paper's 490 → 1,176,490 rules).
    #[arg(long, default_value = "configs/pursuit_1v1.toml")]
    pub frt_source: PathBuf,
    /// The FRT pass's target task file.
    #[arg(long, default_value = "configs/pursuit_1v3.toml")]
    pub frt_target: PathBuf,
    /// Skip the FRT pass (and with it the naive loop).
    #[arg(long)]
    pub skip_frt: bool,
    /// Skip the naive FRT loop (it takes seconds).
    #[arg(long)]
    pub skip_naive_frt: bool,
    /// GPU paths: steps per dispatch to measure, at `--dispatch-trials` trials.
    #[arg(long, value_delimiter = ',', default_values_t = [10, 50, 250, 1000], value_parser = clap::value_parser!(u32).range(1..))]
    pub dispatch_steps: Vec<u32>,
    /// GPU paths: trials of the steps-per-dispatch points.
    #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(u32).range(1..))]
    pub dispatch_trials: u32,
    /// Skip the steps-per-dispatch points.
    #[arg(long)]
    pub skip_dispatch_scaling: bool,
    /// Also draw agent-steps per second against trials, per task and path, to this PNG.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Replace an existing --json-out or --plot file (never one of the task files read).
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub lanes: super::LanesArgs,
}

fn positive_gib(text: &str) -> std::result::Result<f64, String> {
    match text.parse::<f64>() {
        Ok(gib) if gib > 0.0 && gib.is_finite() => Ok(gib),
        Ok(_) => Err("must be above 0".into()),
        Err(e) => Err(e.to_string()),
    }
}

fn step_build(name: &str) -> std::result::Result<StepBuild, String> {
    let allowed: Vec<&str> = StepBuild::ALL.iter().map(|b| b.name()).collect();
    StepBuild::named(name)
        .ok_or_else(|| format!("allowed: {}", allowed.join(", ")))?
        .check()
}

pub fn main(args: BenchArgs) -> Result<()> {
    // Before the measurements (minutes) rather than after them.
    let mut inputs: Vec<(&str, &Path)> = args
        .tasks
        .iter()
        .map(|t| ("--tasks", t.as_path()))
        .collect();
    if !args.skip_frt {
        inputs.push(("--frt-source", args.frt_source.as_path()));
        inputs.push(("--frt-target", args.frt_target.as_path()));
    }
    let outputs = [
        ("--plot", &args.plot),
        ("--json-out", &args.json_out),
        ("--jsonl", &args.jsonl),
    ];
    for (flag, path) in outputs {
        if let Some(path) = path {
            NewFile::new(flag, path).check(args.force, &inputs)?;
        }
    }
    for (i, (flag, path)) in outputs.iter().enumerate() {
        let earlier = outputs[..i]
            .iter()
            .find(|(_, other)| other.is_some() && other == path);
        if let (Some(path), Some((other, _))) = (path, earlier) {
            return Err(Error::bad_input(
                path,
                *flag,
                format!("is also the {other}; give the two files different names"),
            ));
        }
    }
    if let Some(plot) = &args.plot {
        NewFile::new("--plot", plot).png()?;
    }
    let options = BenchOptions {
        tasks: args.tasks,
        max_trials: args.max_trials,
        trial_counts: args.trial_counts,
        repetitions: args.repetitions,
        min_agent_steps: args.min_agent_steps,
        memory_budget: (args.memory_gib * (1u64 << 30) as f64) as u64,
        paths: paths(
            &args.cpu_builds.unwrap_or_else(|| vec![StepBuild::Avx2]),
            args.cpu_only,
            args.gpu_only,
        )?,
        dispatch_steps: if args.skip_dispatch_scaling {
            Vec::new()
        } else {
            args.dispatch_steps
        },
        dispatch_trials: args.dispatch_trials,
        frt: (!args.skip_frt).then_some((args.frt_source, args.frt_target, !args.skip_naive_frt)),
        lanes: args.lanes.lanes,
    };
    let mut lines = match &args.jsonl {
        Some(path) => Some((
            path,
            std::fs::File::create(path).map_err(|e| Error::io(path, e))?,
        )),
        None => None,
    };
    let mut write_line = |point: &CompletedPoint| -> Result<()> {
        if let Some((path, file)) = &mut lines {
            let line = serde_json::to_string(point).map_err(json_error)? + "\n";
            // One write per line, unbuffered: a kill leaves whole lines behind.
            file.write_all(line.as_bytes())
                .and_then(|()| file.flush())
                .map_err(|e| Error::io(path, e))?;
        }
        Ok(())
    };
    let preemption = Preemption::install()?;
    let report = bench::run(
        &options,
        &mut BenchHooks {
            progress: &|what| eprintln!("bench: {what}"),
            point: &mut write_line,
            stop: Some(preemption.pause()),
        },
    )?;
    if let Some(path) = &args.plot {
        report::bench::throughput_figure(path, &report)?;
    }
    let json = serde_json::to_string_pretty(&report).map_err(json_error)? + "\n";
    if let Some(path) = &args.json_out {
        write_atomic(path, |w| w.write_all(json.as_bytes()))?;
    }
    if args.json {
        print(&json);
    } else {
        print(&report::bench::markdown(&report));
    }
    match preemption.signal_name() {
        Some(signal) if report.stopped => Err(Error::Interrupted(format!(
            "stopped by {signal}: the report holds the {} points measured before it",
            report
                .tasks
                .iter()
                .map(|t| t.points.len() + t.dispatch_points.len())
                .sum::<usize>()
        ))),
        _ => Ok(()),
    }
}

/// The engine paths asked for: the CPU's, the GPU's, or all this machine offers.
fn paths(
    cpu_builds: &[StepBuild],
    cpu_only: bool,
    gpu_only: bool,
) -> Result<Vec<bench::EnginePath>> {
    let paths: Vec<_> = bench::default_paths(cpu_builds)
        .into_iter()
        .filter(|p| match p {
            bench::EnginePath::Cpu { .. } => !gpu_only,
            bench::EnginePath::Gpu(_) => !cpu_only,
        })
        .collect();
    if paths.is_empty() {
        let none = GpuErrorKind::NoAdapter(
            "no usable GPU adapter (facl adapters lists what wgpu sees)".into(),
        );
        return Err(GpuError::new(none).doing("--gpu-only").into());
    }
    Ok(paths)
}
