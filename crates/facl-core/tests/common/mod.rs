//! Shared helpers of the GPU tests.
#![allow(dead_code)] // each test binary uses a different part of these helpers

pub mod wgsl_accuracy;

use std::path::{Path, PathBuf};

use facl_core::config::Task;
use facl_core::engine::gpu::{Gpu, GpuOptions, Layout};

/// `bodies` as lane 0 of a one-lane batch.
pub fn single_lane(bodies: &[facl_core::games::Body]) -> Vec<facl_core::games::BodyLanes<1>> {
    bodies
        .iter()
        .map(|b| facl_core::games::BodyLanes {
            x: [b.x],
            y: [b.y],
            heading: [b.heading],
        })
        .collect()
}

/// The task files: `configs/` of the working directory where it has one (a GPU bundle's run),
/// else the repository's.
pub fn configs() -> PathBuf {
    let here = Path::new("configs");
    match here.is_dir() {
        true => here.to_path_buf(),
        false => Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs"),
    }
}

/// The adapter the engine picks. Without one the test is skipped, except in CI (`CI=true`),
/// where a missing adapter (lavapipe is installed there) is a failure.
pub fn gpu() -> Option<Gpu> {
    match Gpu::open() {
        Ok(gpu) => Some(gpu),
        Err(e) if std::env::var("CI").is_ok_and(|v| v == "true") => {
            panic!(
                "CI=true but no GPU adapter is usable (install mesa-vulkan-drivers for lavapipe): {e}"
            )
        }
        Err(e) => {
            eprintln!("skipping: no GPU adapter ({e})");
            None
        }
    }
}

/// The default options with the kernel layout forced, for each kind in turn: one invocation per
/// trial, two lanes per trial (each looping over half the fired rules) summing by the workgroup
/// tree, one lane per fired rule summing by subgroups where the adapter has them (lavapipe
/// does), so that both sums run.
pub fn layouts() -> impl Iterator<Item = (Layout, GpuOptions)> {
    [
        (Layout::TrialPerInvocation, true),
        (Layout::LanesPerTrial(2), false),
        (Layout::RulePerLane, true),
    ]
    .into_iter()
    .map(|(layout, subgroups)| {
        (
            layout,
            GpuOptions {
                layout,
                subgroups,
                ..GpuOptions::default()
            },
        )
    })
}

/// A paper config with `[run]` overridden.
pub fn task(config: &str, trials: u32, episodes: u32, max_steps: u32) -> Task {
    // Relative to the package root, where cargo runs tests (and where a test binary carried to
    // another machine is run: scripts/gpu-bench).
    let path = configs().join(config);
    let mut spec = Task::load(&path).expect("config loads").spec;
    spec.run.trials = trials;
    spec.run.episodes = episodes;
    spec.run.max_steps = max_steps;
    Task::from_spec(&path, spec).expect("overridden config validates")
}

/// The task files of `configs/` (file names, sorted): every `.toml` there that is not an
/// experiment (`[experiment]`) or a sweep (`[sweep]`) over tasks.
pub fn task_configs() -> Vec<String> {
    let mut configs: Vec<String> = std::fs::read_dir(configs())
        .expect("configs/ lists")
        .map(|entry| entry.expect("configs/ entry").path())
        .filter(|path| path.extension().is_some_and(|e| e == "toml"))
        .filter(|path| {
            let text = std::fs::read_to_string(path).expect("config reads");
            let table: toml::Table = text
                .parse()
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            !table.contains_key("experiment") && !table.contains_key("sweep")
        })
        .map(|path| path.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    configs.sort();
    assert!(!configs.is_empty(), "no task files in configs/");
    configs
}

/// Every kernel the engine can compile for the task files of `configs/`
/// (`gpu::kernel_variants`), as (name, source); names are distinct and end in `.wgsl`.
pub fn composed_kernels() -> Vec<(String, String)> {
    let mut kernels = Vec::new();
    for config in task_configs() {
        let task = task(&config, 1, 1, 10);
        let stem = config.trim_end_matches(".toml");
        for variant in facl_core::engine::gpu::kernel_variants(&task) {
            let layout = variant.layout.name();
            let sums = variant
                .subgroup_cluster
                .map_or("".into(), |cluster| format!("-subgroup{cluster}"));
            let name = format!(
                "{stem}-{layout}{sums}-{}trials-{}-{}.wgsl",
                variant.trials_per_group,
                if variant.split_weights {
                    "split"
                } else {
                    "single"
                },
                if variant.trajectories {
                    "trajectories"
                } else {
                    "no_trajectories"
                },
            );
            kernels.push((name, facl_core::engine::gpu::kernel_source(&task, variant)));
        }
    }
    kernels
}

/// One job per trial of `task`.
pub fn jobs<'a>(task: &'a Task, record: &'a [u32]) -> Vec<facl_core::engine::TrialJob<'a>> {
    facl_core::engine::TrialJob::every_trial(task)
        .into_iter()
        .map(|job| facl_core::engine::TrialJob { record, ..job })
        .collect()
}

/// Runs a test probe: `inputs` are bound read-only at 0.., then `read_write` buffers after them
/// (their contents updated in place), dispatched over `workgroups`. Returns the read-write
/// buffers' final words.
pub fn run_probe(
    gpu: &Gpu,
    source: &str,
    inputs: &[&[u32]],
    read_write: &[&[u32]],
    workgroups: u32,
) -> Vec<Vec<u32>> {
    use wgpu::util::DeviceExt;
    let device = &gpu.device;
    let pipeline = gpu
        .compute_pipeline("probe", source, "main")
        .expect("probe compiles");
    let usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC;
    let buffers: Vec<wgpu::Buffer> = inputs
        .iter()
        .chain(read_write)
        .map(|words| {
            device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("probe"),
                contents: bytemuck::cast_slice(words),
                usage,
            })
        })
        .collect();
    let bind_group = gpu.bind_buffers("probe", &pipeline, &buffers.iter().collect::<Vec<_>>());
    let staging: Vec<wgpu::Buffer> = buffers[inputs.len()..]
        .iter()
        .map(|b| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("probe readback"),
                size: b.size(),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        })
        .collect();
    let mut encoder = device.create_command_encoder(&Default::default());
    {
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &bind_group, &[]);
        pass.dispatch_workgroups(workgroups, 1, 1);
    }
    for (source, target) in buffers[inputs.len()..].iter().zip(&staging) {
        encoder.copy_buffer_to_buffer(source, 0, target, 0, Some(source.size()));
    }
    gpu.queue.submit([encoder.finish()]);
    for buffer in &staging {
        buffer.map_async(wgpu::MapMode::Read, .., |result| {
            result.expect("probe readback maps")
        });
    }
    device
        .poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: Some(std::time::Duration::from_secs(120)),
        })
        .expect("probe finishes");
    staging
        .iter()
        .map(|b| bytemuck::cast_slice(&b.get_mapped_range(..).expect("mapped")).to_vec())
        .collect()
}
