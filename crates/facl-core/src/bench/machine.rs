//! The machine's own limits, which `facl bench`'s roofline divides by: the memory bandwidth and
//! arithmetic rate of the CPU (one thread and all) and of each GPU adapter measured. The GPU
//! probes are `shaders/bench/machine.wgsl`, the twins of `triad_gbs` and `gflops` here, and
//! `shaders/bench/issue.wgsl`, the adapter's instruction rate that calibrates the cost model.

use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::engine::cpu::StepBuild;
use crate::engine::gpu::device::buffer;
use crate::engine::gpu::profile::DeviceModel;
use crate::engine::gpu::{Gpu, count};
use crate::error::Result;

/// The machine `facl bench` ran on and its measured limits: what the CPU paths' roofline divides
/// by, and each GPU path's adapter.
#[derive(Clone, Debug, Serialize)]
pub struct Machine {
    /// The CPU's model name (`/proc/cpuinfo`), or the architecture where there is none.
    pub cpu: String,
    /// Threads of the all-threads measurements and CPU path (rayon's pool size).
    pub threads: usize,
    /// The instruction set the CPU path's step is compiled for in a run (`StepBuild::best`).
    pub step_build: String,
    /// STREAM-style triad over three 64 MiB arrays, GB/s.
    pub bandwidth_one_thread_gbs: f64,
    /// The same triad on every thread at once, each over its own arrays, GB/s: the CPU roofline's
    /// bandwidth.
    pub bandwidth_all_threads_gbs: f64,
    /// Independent multiply-add chains in f32, GFLOP/s.
    pub gflops_one_thread: f64,
    /// The same chains on every thread at once, GFLOP/s: the CPU roofline's arithmetic rate.
    pub gflops_all_threads: f64,
    /// Largest cache of CPU 0 (sysfs; 32 MiB where unreadable): when every thread's trial fits it
    /// together, the CPU roofline drops the memory bound.
    pub last_level_cache_bytes: u64,
    /// Each GPU path's adapter, measured by its own probes.
    pub gpus: Vec<GpuMachine>,
}

/// One adapter's limits, measured as the CPU's are: a triad over three arrays of up to 64 MiB
/// (`vec4` per invocation) and 16 independent multiply-add chains per invocation over 2^20
/// invocations, each timed over enough dispatches to take at least `PROBE_SECONDS`.
#[derive(Clone, Debug, Serialize)]
pub struct GpuMachine {
    /// The GPU path it bounds (`EnginePath` label).
    pub path: String,
    /// Bytes of each of the triad's three arrays: 64 MiB, less where the adapter's binding or
    /// buffer limit is smaller.
    pub triad_array_bytes: u64,
    /// Triad bandwidth, GB/s (three arrays' bytes per dispatch): the GPU path's roofline bandwidth.
    pub bandwidth_gbs: f64,
    /// Multiply-add rate in f32, GFLOP/s (two flops per multiply-add): the GPU path's roofline
    /// arithmetic rate.
    pub gflops: f64,
    /// The instruction probe's rate (`shaders/bench/issue.wgsl`, 2^16 invocations), its
    /// instructions counted as the cost model counts the kernel's: what calibrates a software
    /// adapter's profile (`profile::DeviceProfile::issue_per_clock`).
    pub instructions_per_s: f64,
    /// The instructions one word of a dynamically indexed private array costs, from the spill
    /// probe's time at `instructions_per_s`: what calibrates a software adapter's
    /// `profile::DeviceProfile::instructions_per_local_word`.
    pub instructions_per_local_word: f64,
}

fn cpu_name() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string())
}

fn last_level_cache() -> u64 {
    (0..8)
        .filter_map(|i| {
            std::fs::read_to_string(format!("/sys/devices/system/cpu/cpu0/cache/index{i}/size"))
                .ok()
        })
        .filter_map(|s| {
            let s = s.trim();
            let (num, mult) = match s.strip_suffix('K') {
                Some(n) => (n, 1024),
                None => match s.strip_suffix('M') {
                    Some(n) => (n, 1024 * 1024),
                    None => (s, 1),
                },
            };
            num.parse::<u64>().ok().map(|n| n * mult)
        })
        .max()
        .unwrap_or(32 << 20)
}

/// Triad `a = b + s·c` over 64 MiB arrays per worker: 12 bytes per element moved.
fn triad_gbs(workers: usize) -> f64 {
    const N: usize = 16 << 20;
    let mut arrays: Vec<(Vec<f32>, Vec<f32>, Vec<f32>)> = (0..workers)
        .map(|_| (vec![0.0; N], vec![1.0; N], vec![2.0; N]))
        .collect();
    let mut best = 0.0f64;
    for _ in 0..4 {
        let start = Instant::now();
        arrays.par_iter_mut().for_each(|(a, b, c)| {
            for ((a, b), c) in a.iter_mut().zip(b.iter()).zip(c.iter()) {
                *a = b + 0.5 * c;
            }
            std::hint::black_box(&a);
        });
        best = best.max((workers * N * 12) as f64 / start.elapsed().as_secs_f64() / 1e9);
    }
    best
}

/// 16 independent multiply-add lanes per worker, 2 flops each per iteration.
fn gflops(workers: usize) -> f64 {
    const ITERS: usize = 20_000_000;
    let start = Instant::now();
    let sums: f32 = (0..workers)
        .into_par_iter()
        .map(|w| {
            let mut acc = [w as f32 * 1e-3; 16];
            let (m, a) = std::hint::black_box((0.999_999f32, 1e-7f32));
            for _ in 0..ITERS {
                for x in &mut acc {
                    *x = *x * m + a;
                }
            }
            acc.iter().sum::<f32>()
        })
        .sum();
    std::hint::black_box(sums);
    (workers * ITERS * 16 * 2) as f64 / start.elapsed().as_secs_f64() / 1e9
}

/// The CPU's limits; `gpus` is filled in by the caller, one per GPU path.
pub fn measure_machine() -> Machine {
    let threads = rayon::current_num_threads();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("thread pool");
    Machine {
        cpu: cpu_name(),
        threads,
        step_build: StepBuild::best().name().to_string(),
        bandwidth_one_thread_gbs: one.install(|| triad_gbs(1)),
        bandwidth_all_threads_gbs: triad_gbs(threads),
        gflops_one_thread: one.install(|| gflops(1)),
        gflops_all_threads: gflops(threads),
        last_level_cache_bytes: last_level_cache(),
        gpus: Vec::new(),
    }
}

const PROBE: &str = include_str!("../../shaders/bench/machine.wgsl");
/// The instruction probe and the shader files it calls.
const ISSUE_PROBE: [&str; 3] = [
    include_str!("../../shaders/math.wgsl"),
    include_str!("../../shaders/noise.wgsl"),
    include_str!("../../shaders/bench/issue.wgsl"),
];
/// Invocations of the instruction probe (whole workgroups of `ISSUE_WORKGROUP`).
const ISSUE_INVOCATIONS: u32 = 1 << 16;
/// `WORKGROUP` of `shaders/bench/issue.wgsl`.
const ISSUE_WORKGROUP: u32 = 64;
/// Invocations per workgroup of the probes (`WORKGROUP` in the shader).
const WORKGROUP: u32 = 256;
/// Each timed pass runs at least this long, so that submission and polling cost little.
const PROBE_SECONDS: f64 = 0.05;

/// Times `count` dispatches of `workgroups` workgroups in one submission, waiting for the end.
fn time_dispatches(
    gpu: &Gpu,
    pipeline: &wgpu::ComputePipeline,
    bind_group: &wgpu::BindGroup,
    workgroups: u32,
    count: u32,
) -> Result<f64> {
    let mut encoder = gpu.device.create_command_encoder(&Default::default());
    {
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, bind_group, &[]);
        for _ in 0..count {
            pass.dispatch_workgroups(workgroups, 1, 1);
        }
    }
    let start = Instant::now();
    gpu.queue.submit([encoder.finish()]);
    gpu.wait(None, None)?;
    Ok(start.elapsed().as_secs_f64())
}

/// The best rate `work(size) / time` over three passes, with `size` doubled from `first` until
/// a pass takes `PROBE_SECONDS` (after an untimed pass that compiles and first-touches).
fn best_rate(
    first: u32,
    work: impl Fn(u32) -> f64,
    time: impl Fn(u32) -> Result<f64>,
) -> Result<f64> {
    time(first)?;
    let mut size = first;
    while time(size)? < PROBE_SECONDS && size < (1 << 24) {
        size *= 2;
    }
    let mut best = 0.0f64;
    for _ in 0..3 {
        best = best.max(work(size) / time(size)?);
    }
    Ok(best)
}

/// The limits of `gpu`'s adapter, for the GPU path labelled `path`.
pub fn measure_gpu(gpu: &Gpu, path: String) -> Result<GpuMachine> {
    let limits = &gpu.limits;
    // Whole vec4s, whole workgroups, one dispatch dimension.
    let max_elements = (limits.max_compute_workgroups_per_dimension as u64) * WORKGROUP as u64;
    let elements = (64u64 << 20)
        .min(limits.max_storage_buffer_binding_size)
        .min(limits.max_buffer_size)
        / 16;
    let elements = elements.min(max_elements) / WORKGROUP as u64 * WORKGROUP as u64;
    let array_bytes = elements * 16;
    let usage = wgpu::BufferUsages::STORAGE;
    let (a, b, c) = (
        buffer(&gpu.device, "triad a", array_bytes, usage),
        buffer(&gpu.device, "triad b", array_bytes, usage),
        buffer(&gpu.device, "triad c", array_bytes, usage),
    );
    // The multiply-adds per chain are a constant of the source, so that the loop is the
    // shader's only work.
    let probe = |iterations: u32| format!("const ITERATIONS: u32 = {iterations}u;\n{PROBE}");

    let triad = gpu.compute_pipeline("triad probe", &probe(0), "triad")?;
    let triad_group = gpu.bind_buffers("triad probe", &triad, &[&a, &b, &c]);
    let workgroups = (elements / WORKGROUP as u64) as u32;
    let bandwidth = best_rate(
        1,
        |count| count as f64 * array_bytes as f64 * 3.0,
        |count| time_dispatches(gpu, &triad, &triad_group, workgroups, count),
    )?;

    let invocations = (1u32 << 20).min(elements as u32);
    let flops = best_rate(
        64,
        |iterations| invocations as f64 * iterations as f64 * 16.0 * 2.0,
        |iterations| {
            let pipeline =
                gpu.compute_pipeline("multiply-add probe", &probe(iterations), "multiply_add")?;
            let group = gpu.bind_buffers("multiply-add probe", &pipeline, &[&a]);
            time_dispatches(gpu, &pipeline, &group, invocations / WORKGROUP, 1)
        },
    )?;
    let (instructions_per_s, instructions_per_local_word) = calibrate(gpu, &a)?;
    Ok(GpuMachine {
        path,
        triad_array_bytes: array_bytes,
        bandwidth_gbs: bandwidth / 1e9,
        gflops: flops / 1e9,
        instructions_per_s,
        instructions_per_local_word,
    })
}

impl GpuMachine {
    /// `model` with the cost model's speeds as measured here, where it is a software adapter
    /// (whose profile's are this project's VM's, and which shares the host with everything else
    /// running): the instruction probe's rate and the triad's bandwidth. A spilled word's cost
    /// stays the profile's: a ratio of the adapter's code, not of the host's speed, and the
    /// spill probe's reading, a difference of two timings, varies 3× between runs on a shared
    /// host. A GPU keeps all its profile's figures, which the bench checks.
    pub fn applied(&self, mut model: DeviceModel) -> DeviceModel {
        if model.software {
            model.rates.instructions_per_s = self.instructions_per_s;
            model.rates.memory_bytes_per_s = self.bandwidth_gbs * 1e9;
        }
        model
    }
}

/// Times the instruction probes on `gpu`, with `table` (at least 64 KiB) as their storage: the
/// instruction rate and the instructions a spilled word costs.
fn calibrate(gpu: &Gpu, table: &wgpu::Buffer) -> Result<(f64, f64)> {
    let issue_probe = |iterations: u32| {
        let mut source = format!("const ITERATIONS: u32 = {iterations}u;\n");
        for part in ISSUE_PROBE {
            source.push_str(part);
            source.push('\n');
        }
        source
    };
    // Instructions and spilled words of one invocation of `entry`, per iteration and apart from
    // them (the count is linear in the iterations: counted at one and two), and the best rate of
    // instructions and words over the adapter's time.
    let probe_rate = |entry: &str, weight: &dyn Fn(&count::Count) -> f64| -> Result<f64> {
        let counted = |iterations| count::count(&issue_probe(iterations), entry, &[]);
        let (one, two) = (weight(&counted(1)?), weight(&counted(2)?));
        best_rate(
            4,
            |iterations| {
                f64::from(ISSUE_INVOCATIONS) * (one + (two - one) * f64::from(iterations - 1))
            },
            |iterations| {
                let pipeline =
                    gpu.compute_pipeline("instruction probe", &issue_probe(iterations), entry)?;
                let group = gpu.bind_buffers("instruction probe", &pipeline, &[table]);
                time_dispatches(
                    gpu,
                    &pipeline,
                    &group,
                    ISSUE_INVOCATIONS / ISSUE_WORKGROUP,
                    1,
                )
            },
        )
    };
    let instructions = probe_rate("instructions", &|c| c.instructions)?;
    // `spilled`'s invocation is so many instructions and spilled words; the words' share of its
    // time at the first probe's rate gives their cost (at least none).
    let per_iteration = |c: &count::Count| c.instructions + c.local_words;
    let spilled_rate = probe_rate("spilled", &per_iteration)?;
    let spilled = count::count(&issue_probe(1024), "spilled", &[])?;
    let seconds = (spilled.instructions + spilled.local_words) / spilled_rate;
    let instructions_per_local_word =
        ((seconds * instructions - spilled.instructions) / spilled.local_words).max(0.0);
    Ok((instructions, instructions_per_local_word))
}
