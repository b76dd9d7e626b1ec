//! `facl plan CONFIG`: how the GPU engine would run a task's trials, on this machine's adapter or
//! on a profiled device, without training.

use std::path::PathBuf;

use clap::Args;

use super::{GpuArgs, LanesArgs, TaskArgs, json_error, print};
use crate::engine::TrialJob;
use crate::engine::gpu::{self, Gpu, profile};
use crate::error::{Error, Result};
use crate::output::{NewFile, write_atomic};
use crate::text::{self, counted};
use crate::train;

#[derive(Args, Debug)]
pub struct PlanArgs {
    /// Task file (see configs/).
    pub config: PathBuf,
    #[command(flatten)]
    pub task: TaskArgs,
    #[command(flatten)]
    pub gpu: GpuArgs,
    #[command(flatten)]
    pub lanes: LanesArgs,
    /// Plan for a profiled device instead of this machine's adapter (h100, h100-pcie, a100, l4,
    /// rtx4090, apple-m2-max, rx7900xtx, lavapipe, unknown-gpu).
    #[arg(long, value_name = "NAME")]
    pub profile: Option<String>,
    /// Print the plan as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write the kernel the plan would compile to FILE.
    #[arg(long, value_name = "FILE")]
    pub wgsl: Option<PathBuf>,
    /// Replace an existing --wgsl file (never the CONFIG read).
    #[arg(long, requires = "wgsl")]
    pub force: bool,
}

#[derive(serde::Serialize)]
struct PlanReport<'a> {
    device: &'a str,
    profile: &'a profile::DeviceProfile,
    resident_invocations: usize,
    /// What the cost model priced with: the profile's rates, or a software adapter's as
    /// `facl bench`'s probes measured them just now.
    rates: &'a crate::engine::cost::DeviceRates,
    calibrated: bool,
    groups: &'a [gpu::GroupPlan],
}

pub fn main(args: PlanArgs) -> Result<()> {
    if let Some(path) = &args.wgsl {
        NewFile::new("--wgsl", path).check(args.force, &[("CONFIG", args.config.as_path())])?;
    }
    let task = args.task.load_task(&args.config, "facl plan")?;
    check_trials(&task)?;
    let target = match &args.profile {
        Some(name) => profile::named(name)
            .ok_or_else(|| {
                let names: Vec<&str> = profile::PROFILES
                    .iter()
                    .chain([&profile::UNKNOWN_GPU])
                    .map(|p| p.name)
                    .collect();
                Error::bad_input(
                    &args.config,
                    "--profile",
                    format!("unknown device `{name}`; known: {}", names.join(", ")),
                )
            })?
            .model(),
        None => {
            let gpu = Gpu::open()?;
            let model = gpu.model();
            // A software adapter's speed is this machine's: measured, not the profile's VM's.
            if model.software {
                crate::bench::measure_gpu(&gpu, gpu.report.name.clone())?.applied(model)
            } else {
                model
            }
        }
    };
    let calibrated = target.software && args.profile.is_none();
    let jobs = TrialJob::every_trial(&task);
    let options = args.lanes.apply(&args.config, &task, args.gpu.options())?;
    let groups = gpu::describe(&target, &jobs, &options)?;
    if let Some(path) = &args.wgsl {
        let variant = groups.first().expect("a task has trials").variant;
        let kernel = gpu::kernel_source(&task, variant);
        write_atomic(path, |out| out.write_all(kernel.as_bytes()))?;
    }
    let report = PlanReport {
        device: &target.name,
        profile: target.profile,
        resident_invocations: target.profile.resident_invocations(),
        rates: &target.rates,
        calibrated,
        groups: &groups,
    };
    if args.json {
        let json = serde_json::to_string_pretty(&report).map_err(json_error)?;
        print(&format!("{json}\n"));
    } else {
        print(&describe(&report));
    }
    Ok(())
}

/// Most trials a plan lists: its work grows with them (10^7 take about 17 s and 0.8 GB on a
/// 2-core EPYC), and 10^7 is more trials than any machine's memory holds of a real task's
/// weights and records.
const MAX_PLAN_TRIALS: u32 = 10_000_000;

/// What the plan holds per trial beside its job: the trial's place in its group, its batch and
/// its wave.
const PLAN_BYTES_PER_TRIAL: u64 = 64;

/// Refuses, from `run.trials` alone and before the trials are listed, a plan whose list of
/// trials cannot fit in memory. (The plan trains nothing: the trials' weights are the memory of
/// the machine that will run them, which `facl run` checks there.)
fn check_trials(task: &crate::config::Task) -> Result<()> {
    if task.run().trials > MAX_PLAN_TRIALS {
        return Err(Error::bad_input(
            &task.file,
            "run.trials",
            format!(
                "{} is not allowed in a plan, which lists every trial: at most {}",
                text::grouped(task.run().trials.into()),
                text::grouped(MAX_PLAN_TRIALS.into())
            ),
        ));
    }
    let trials = train::Count {
        key: "run.trials",
        value: u64::from(task.run().trials),
        per_unit: size_of::<TrialJob>() as u64 + PLAN_BYTES_PER_TRIAL,
        rest: train::fixed_bytes(train::EngineMemory::least(), 0, 0, 0),
    };
    let what = format!(
        "the plan's {}",
        counted(task.run().trials as usize, "trial")
    );
    let parts = format!("{} per trial and the program", text::bytes(trials.per_unit));
    train::refuse_counts(&task.file, &what, &parts, trials.need(), &[trials])
}

fn describe(report: &PlanReport) -> String {
    let profile = report.profile;
    let mut out = format!(
        "device {} (profile {}: {} compute units × {} resident invocations = {}; {} GHz × {} \
         instructions per clock per unit; {} L2 at {} GB/s; memory {} GB/s; host link {} GB/s)\n",
        report.device,
        profile.name,
        profile.compute_units,
        profile.resident_per_unit,
        report.resident_invocations,
        profile.clock_ghz,
        profile.issue_per_clock,
        text::bytes(profile.l2_bytes),
        profile.l2_gb_s,
        profile.bandwidth_gb_s,
        profile.host_link_gb_s,
    );
    if report.calibrated {
        out += &format!(
            "  measured just now (facl bench's probes): {:.2} G instructions/s, {:.1} GB/s\n",
            report.rates.instructions_per_s / 1e9,
            report.rates.memory_bytes_per_s / 1e9
        );
    }
    for g in report.groups {
        out += &g.describe();
    }
    out
}
