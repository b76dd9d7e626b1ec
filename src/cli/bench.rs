//! `facl bench [--json]`: throughput of every engine path on this machine.

use std::fmt::Write;
use std::path::{Path, PathBuf};

use clap::Args;

use super::{json_error, print};
use crate::bench::{self, BenchOptions, BenchReport};
use crate::engine::cpu::StepBuild;
use crate::error::{Error, GpuError, GpuErrorKind, Result};
use crate::output::{NewFile, write_atomic};
use crate::report::plots;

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
    let outputs = [("--plot", &args.plot), ("--json-out", &args.json_out)];
    for (flag, path) in outputs {
        if let Some(path) = path {
            NewFile::new(flag, path).check(args.force, &inputs)?;
        }
    }
    if let (Some(plot), Some(json)) = (&args.plot, &args.json_out)
        && plot == json
    {
        return Err(Error::bad_input(
            json,
            "--json-out",
            "is also the --plot; give the two files different names",
        ));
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
    };
    let report = bench::run(&options, &|what| eprintln!("bench: {what}"))?;
    if let Some(path) = &args.plot {
        plots::throughput(
            path,
            "facl bench: throughput against trials",
            &series(&report),
            (600 * report.tasks.len().max(1) as u32, 520),
        )?;
    }
    let json = serde_json::to_string_pretty(&report).map_err(json_error)? + "\n";
    if let Some(path) = &args.json_out {
        write_atomic(path, |w| w.write_all(json.as_bytes()))?;
    }
    if args.json {
        print(&json);
    } else {
        print(&tables(&report));
    }
    Ok(())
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

/// Per task, one series per engine path.
fn series(report: &BenchReport) -> Vec<(String, Vec<plots::ThroughputSeries>)> {
    report
        .tasks
        .iter()
        .map(|task| {
            let mut series: Vec<plots::ThroughputSeries> = Vec::new();
            for p in &task.points {
                let point = (
                    p.trials as f64,
                    p.agent_steps_per_s,
                    p.agent_steps_per_s_min,
                    p.agent_steps_per_s_max,
                );
                match series.iter_mut().find(|s| s.label == p.path) {
                    Some(s) => s.points.push(point),
                    None => series.push(plots::ThroughputSeries {
                        label: p.path.clone(),
                        points: vec![point],
                    }),
                }
            }
            let inputs: Vec<String> = task.inputs.iter().map(usize::to_string).collect();
            let caption = format!("{} (n = {})", task.description, inputs.join(" + "));
            (caption, series)
        })
        .collect()
}

/// Markdown tables: the machine, then one table per task.
pub fn tables(report: &BenchReport) -> String {
    let m = &report.machine;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "machine: {} ({} threads, step built for {}); triad bandwidth {:.1} GB/s (1 thread) / {:.1} GB/s (all); \
         multiply-add {:.1} / {:.1} GFLOP/s; last-level cache {} MiB\n",
        m.cpu,
        m.threads,
        m.step_build,
        m.bandwidth_one_thread_gbs,
        m.bandwidth_all_threads_gbs,
        m.gflops_one_thread,
        m.gflops_all_threads,
        m.last_level_cache_bytes >> 20
    );
    for g in &m.gpus {
        let _ = writeln!(
            out,
            "{}: triad bandwidth {:.1} GB/s ({} MiB arrays); multiply-add {:.1} GFLOP/s\n",
            g.path,
            g.bandwidth_gbs,
            g.triad_array_bytes >> 20,
            g.gflops
        );
    }
    for task in &report.tasks {
        let r = &task.roofline;
        let _ = writeln!(
            out,
            "### {} — inputs {:?}, rules {:?}, {} fired per agent-step, {:.1} KiB of weights per trial\n\nroofline: {} B and {} flop per agent-step → CPU bound {:.1} M agent-steps/s ({})\n",
            task.task,
            task.inputs,
            task.rules,
            r.fired_rules_per_agent_step,
            task.weight_bytes_per_trial as f64 / 1024.0,
            r.bytes_per_agent_step,
            r.flops_per_agent_step,
            r.bound / 1e6,
            if r.cache_resident {
                "weights cache-resident: compute bound"
            } else {
                "min of memory and compute bounds"
            }
        );
        for g in &task.gpu_rooflines {
            let _ = writeln!(
                out,
                "roofline of {}: bound {:.1} M agent-steps/s (memory {:.1}, compute {:.1})\n",
                g.path,
                g.roofline.bound / 1e6,
                g.roofline.memory_bound / 1e6,
                g.roofline.compute_bound / 1e6
            );
        }
        // The same trials and steps can be a point of both scalings; each table says which.
        for (caption, points) in [
            ("against trials", &task.points),
            ("against steps per dispatch", &task.dispatch_points),
        ] {
            if points.is_empty() {
                continue;
            }
            let _ = writeln!(
                out,
                "{caption} (steady state: the steps' time, setup apart):\n\n| path | trials | steps per dispatch | episodes | M agent-steps/s (median) | min–max | setup s | steps s | M agent-steps/s with setup | M fired-rule updates/s | of bound |"
            );
            let _ = writeln!(
                out,
                "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
            );
            for p in points {
                let _ = writeln!(
                    out,
                    "| {} | {} | {} | {} | {:.2} | {:.2}–{:.2} | {:.3} | {:.3} | {:.2} | {:.1} | {:.1}% |",
                    p.path,
                    p.trials,
                    p.steps_per_dispatch.map_or("—".into(), |s| s.to_string()),
                    p.episodes,
                    p.agent_steps_per_s / 1e6,
                    p.agent_steps_per_s_min / 1e6,
                    p.agent_steps_per_s_max / 1e6,
                    p.setup_s,
                    p.steps_s,
                    p.agent_steps_per_s_with_setup / 1e6,
                    p.fired_rule_updates_per_s / 1e6,
                    100.0 * p.fraction_of_bound
                );
            }
            let _ = writeln!(out);
        }
    }
    let _ = write!(out, "{}", inputs_table(report));
    if let Some(f) = &report.frt {
        let _ = writeln!(
            out,
            "FRT {} → {} rules: fast path {:.4} s{}",
            f.source_rules,
            f.target_rules,
            f.fast_path_s,
            match (f.naive_s, f.identical) {
                (Some(n), Some(same)) => format!(
                    ", naive L_source × L_target loop {n:.2} s ({:.0}× slower; results {})",
                    n / f.fast_path_s,
                    if same { "identical" } else { "DIFFER" }
                ),
                _ => String::new(),
            }
        );
    }
    out
}

/// Scaling with the controllers' inputs: each path's peak over trial counts, task by task in
/// order of fired rules per agent-step.
fn inputs_table(report: &BenchReport) -> String {
    let mut tasks: Vec<_> = report.tasks.iter().zip(series(report)).collect();
    tasks.sort_by(|(a, _), (b, _)| {
        a.roofline
            .fired_rules_per_agent_step
            .total_cmp(&b.roofline.fired_rules_per_agent_step)
    });
    let mut out = String::from(
        "### scaling with inputs n (peak over trial counts)\n\n\
         | task | inputs n | fired per agent-step | path | trials | M agent-steps/s | M fired-rule updates/s |\n\
         |---|---|---:|---|---:|---:|---:|\n",
    );
    for (task, (_, paths)) in tasks {
        let fired = task.roofline.fired_rules_per_agent_step;
        for path in paths {
            let Some(&(trials, rate, _, _)) = path.points.iter().max_by(|a, b| a.1.total_cmp(&b.1))
            else {
                continue;
            };
            let _ = writeln!(
                out,
                "| {} | {:?} | {} | {} | {} | {:.2} | {:.1} |",
                task.task,
                task.inputs,
                fired,
                path.label,
                trials,
                rate / 1e6,
                rate * fired / 1e6
            );
        }
    }
    out.push('\n');
    out
}
