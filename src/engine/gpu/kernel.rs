//! One kernel per task shape: pipeline, the buffers of one batch, dispatch and readback.
//!
//! A batch runs to the end of all its trials' episodes: the host submits `dispatches_per_drain`
//! dispatches of `steps_per_dispatch` steps, then copies the states and the episode records to
//! mappable buffers, drains them (results, progress) and clears the record counts and pause
//! flags. There is no
//! round trip per step; the kernel resets finished episodes itself.

use std::sync::mpsc;

use bytemuck::{Pod, Zeroable};

use super::GpuOptions;
use super::device::{Gpu, buffer};
use super::layout::{
    KernelLayout, S_DIVERGED_EPISODE, S_DIVERGED_LEARNER, S_DIVERGED_STEP, S_EPISODE, S_LOOPS_CUT,
    S_STATUS, S_STEP, STATUS_DIVERGED, STATUS_RUNNING, Shape, Variant,
};
use super::plan::{self, Plan, TrialFootprint, WEIGHT_BINDINGS};
use super::profile::Target;
use crate::engine::{Divergence, EpisodeRecord, LearnerWeights, Trajectory, TrialJob, TrialResult};
use crate::error::{Error, Result};
use crate::fuzzy::Consequents;
use crate::games::{Body, Outcome};

/// Workgroup size the engine aims for when it packs several small trials into one workgroup.
const TARGET_WORKGROUP: usize = 64;

/// `Control` of `shaders/trials.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Control {
    steps: u32,
    batch_trials: u32,
    record_capacity: u32,
    words_per_binding: u32,
    trajectory_stride: u32,
    records_base: u32,
    /// Nonzero when a checkpoint is due: trials stop at the end of their episode.
    pausing: u32,
    /// Trip count of the kernel's check that every loop ran to its end (`S_LOOPS_CUT`).
    loop_check: u32,
}

/// Iterations of the kernel's end-of-dispatch loop check.
const LOOP_CHECK: u32 = 2;

/// llvmpipe's limit on an invocation's loop iterations in all (gallivm's
/// `LP_MAX_TGSI_LOOP_ITERATIONS`), past which it ends every loop.
pub const SOFTWARE_LOOP_LIMIT: u64 = 65_535;

pub struct Kernel {
    pipeline: wgpu::ComputePipeline,
    shape: Shape,
    layout: KernelLayout,
    trials_per_group: usize,
    /// Weight bindings the pipeline declares: 1, or `WEIGHT_BINDINGS` when split.
    weight_bindings: u64,
}

impl Kernel {
    pub fn new(gpu: &Gpu, shape: Shape, variant: Variant) -> Result<Self> {
        let source = shape.kernel_source(variant);
        let pipeline = gpu.compute_pipeline("trials", &source, "main")?;
        Ok(Self {
            pipeline,
            shape,
            layout: variant.layout,
            trials_per_group: variant.trials_per_group,
            weight_bindings: if variant.split_weights {
                WEIGHT_BINDINGS
            } else {
                1
            },
        })
    }

    /// Trains every job (all of this kernel's shape) batch by batch as `plan` (from
    /// `plan_batches`) says; results in job order.
    pub fn run(
        &self,
        gpu: &Gpu,
        jobs: &[&TrialJob],
        plan: &Plan,
        progress: &(dyn Fn(u64) + Sync),
        options: &GpuOptions,
    ) -> Result<Vec<TrialResult>> {
        let mut results = Vec::with_capacity(jobs.len());
        for batch in &plan.batches {
            let batch = &jobs[batch.clone()];
            if batch.iter().any(|job| job.pausing()) {
                results.extend(batch.iter().map(|job| TrialResult::not_started(job.trial)));
            } else {
                results.extend(self.run_batch(gpu, batch, plan, progress, options)?);
            }
        }
        Ok(results)
    }

    fn run_batch(
        &self,
        gpu: &Gpu,
        jobs: &[&TrialJob],
        plan: &Plan,
        progress: &(dyn Fn(u64) + Sync),
        options: &GpuOptions,
    ) -> Result<Vec<TrialResult>> {
        let shape = &self.shape;
        let device = &gpu.device;
        let trials = jobs.len();
        let capacity = options.records_per_drain as usize;
        let max_steps = jobs
            .iter()
            .map(|j| j.task.run().max_steps)
            .max()
            .unwrap_or(1);
        let trajectory_stride = shape.trajectory_stride(max_steps);
        let mut slots = Vec::with_capacity(trials);
        let mut recorded_trials = 0u32;
        for job in jobs {
            if job.record.is_empty() {
                slots.push(u32::MAX);
            } else {
                slots.push(recorded_trials);
                recorded_trials += 1;
            }
        }
        let params = shape.params(jobs, &slots);
        let state_words = trials * shape.state_stride();
        // Record counts and pause flags precede the records (see `shaders/trials.wgsl`).
        let records_base = (2 * trials).next_multiple_of(4);
        let record_words = records_base + trials * capacity * shape.record_stride();
        let trajectory_words = recorded_trials as usize * trajectory_stride;
        let (steps_per_dispatch, dispatches_per_drain) =
            dispatch_steps(shape, self.layout, gpu.is_cpu(), options);
        let mut control = Control {
            steps: steps_per_dispatch,
            batch_trials: trials as u32,
            record_capacity: options.records_per_drain,
            words_per_binding: plan.words_per_binding as u32,
            trajectory_stride: trajectory_stride as u32,
            records_base: records_base as u32,
            pausing: 0,
            loop_check: LOOP_CHECK,
        };

        // Every buffer of the batch is made in an out-of-memory scope, so that a device too
        // small for the batch is an error naming it, not a panic.
        let out_of_memory = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let storage = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST;
        let control_buffer = buffer(
            device,
            "control",
            size_of::<Control>() as u64,
            wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        );
        gpu.queue
            .write_buffer(&control_buffer, 0, bytemuck::bytes_of(&control));
        let params_buffer = buffer(device, "params", 4 * params.len() as u64, storage);
        gpu.queue
            .write_buffer(&params_buffer, 0, bytemuck::cast_slice(&params));
        let states = buffer(device, "states", 4 * state_words as u64, storage);
        // Each trial starts at the first episode of its range, at step 0, running.
        let mut start_states = vec![0u32; state_words];
        for (state, job) in start_states
            .chunks_exact_mut(shape.state_stride())
            .zip(jobs)
        {
            state[S_EPISODE] = job.episodes.start;
        }
        gpu.queue
            .write_buffer(&states, 0, bytemuck::cast_slice(&start_states));
        drop(start_states);
        let records = buffer(device, "records", 4 * record_words as u64, storage);
        let trajectories = buffer(
            device,
            "trajectories",
            4 * trajectory_words.max(1) as u64,
            storage,
        );

        let batch_words = trials as u64 * shape.trial_weight_words();
        let weight_buffers: Vec<wgpu::Buffer> = (0..self.weight_bindings)
            .map(|b| {
                let start = (b * plan.words_per_binding).min(batch_words);
                let end = ((b + 1) * plan.words_per_binding).min(batch_words);
                // At least one (actor, critic) pair: a binding holds whole vec2s.
                buffer(device, "weights", 4 * (end - start).max(2), storage)
            })
            .collect();
        let weights = WeightBindings {
            buffers: &weight_buffers,
            words_per_binding: plan.words_per_binding,
        };
        if let Some(error) = pollster::block_on(out_of_memory.pop()) {
            let bytes: u64 = weight_buffers.iter().map(|b| b.size()).sum::<u64>()
                + 4 * (params.len() + state_words + record_words + trajectory_words) as u64;
            return Err(Error::Run(format!(
                "the GPU has too little memory for a batch of {trials} trials ({bytes} bytes of buffers): {error}"
            )));
        }
        weights.upload(gpu, shape, jobs, options)?;

        let bindings: Vec<&wgpu::Buffer> = [
            &control_buffer,
            &params_buffer,
            &states,
            &records,
            &trajectories,
        ]
        .into_iter()
        .chain(&weight_buffers)
        .collect();
        let bind_group = gpu.bind_buffers("trials", &self.pipeline, &bindings);
        let groups = trials.div_ceil(self.trials_per_group);
        let max_dim = gpu.limits.max_compute_workgroups_per_dimension as usize;
        let (groups_x, groups_y) = (groups.min(max_dim), groups.div_ceil(max_dim));

        let readback = Readback::new(
            device,
            &[
                4 * state_words as u64,
                4 * record_words as u64,
                4 * trajectory_words.max(1) as u64,
            ],
        );
        let mut results: Vec<TrialResult> = jobs
            .iter()
            .map(|job| TrialResult {
                trial: job.trial,
                episodes: Vec::with_capacity(job.task.run().episodes as usize),
                weights: Vec::new(),
                trajectories: Vec::new(),
                diverged: None,
            })
            .collect();
        loop {
            if control.pausing == 0 && jobs.iter().any(|job| job.pausing()) {
                control.pausing = 1;
                gpu.queue
                    .write_buffer(&control_buffer, 0, bytemuck::bytes_of(&control));
            }
            let mut encoder = device.create_command_encoder(&Default::default());
            encoder.clear_buffer(&records, 0, Some(4 * records_base as u64));
            {
                let mut pass = encoder.begin_compute_pass(&Default::default());
                pass.set_pipeline(&self.pipeline);
                pass.set_bind_group(0, &bind_group, &[]);
                for _ in 0..dispatches_per_drain {
                    pass.dispatch_workgroups(groups_x as u32, groups_y as u32, 1);
                }
            }
            readback.copy(&mut encoder, &[&states, &records, &trajectories]);
            gpu.queue.submit([encoder.finish()]);
            let words = readback.read(gpu, options)?;
            let (state_words, record_words, trajectory_words) = (&words[0], &words[1], &words[2]);
            let mut finished_episodes = 0u64;
            let mut running = false;
            for (t, (job, result)) in jobs.iter().zip(&mut results).enumerate() {
                let count = record_words[t] as usize;
                for k in 0..count {
                    let at = records_base + (t * capacity + k) * shape.record_stride();
                    let record = self.episode_record(&record_words[at..at + shape.record_stride()]);
                    if job.record.contains(&record.episode) {
                        let base = slots[t] as usize * trajectory_stride;
                        let points: &[f32] = bytemuck::cast_slice(
                            &trajectory_words
                                [base..base + (record.steps as usize + 1) * 3 * shape.bodies],
                        );
                        result.trajectories.push(Trajectory {
                            episode: record.episode,
                            steps: points.chunks(3 * shape.bodies).map(bodies).collect(),
                        });
                    }
                    result.episodes.push(record);
                }
                finished_episodes += count as u64;
                let state = &state_words[t * shape.state_stride()..(t + 1) * shape.state_stride()];
                if state[S_LOOPS_CUT] != 0 {
                    return Err(Error::Run(format!(
                        "the adapter `{}` ended the kernel's loops early ({steps_per_dispatch} steps per dispatch ran past its limit on loop iterations), so the results would be wrong; pass a smaller --steps-per-dispatch",
                        gpu.report.name
                    )));
                }
                match state[S_STATUS] {
                    // A paused trial waits between episodes.
                    STATUS_RUNNING => running |= control.pausing == 0 || state[S_STEP] != 0,
                    STATUS_DIVERGED => {
                        result.diverged = Some(Divergence {
                            learner: job.task.learners[state[S_DIVERGED_LEARNER] as usize]
                                .name
                                .clone(),
                            episode: state[S_DIVERGED_EPISODE],
                            step: state[S_DIVERGED_STEP],
                        })
                    }
                    _ => {}
                }
            }
            progress(finished_episodes);
            if !running {
                break;
            }
        }

        weights.read_into(gpu, shape, &mut results, options)?;
        Ok(results)
    }

    fn episode_record(&self, words: &[u32]) -> EpisodeRecord {
        let shape = &self.shape;
        let floats: &[f32] = bytemuck::cast_slice(words);
        let returns_at = 3;
        let distances_at = returns_at + shape.learners;
        let bodies_at = shape.record_stride() - 3 * shape.bodies;
        EpisodeRecord {
            episode: words[0],
            steps: words[1],
            outcome: Outcome::from_code(words[2]),
            returns: floats[returns_at..distances_at].to_vec(),
            distances: floats[distances_at..bodies_at].to_vec(),
            final_bodies: bodies(&floats[bodies_at..]),
        }
    }
}

/// Steps per dispatch and dispatches per drain of `shape` in `layout`. On a software adapter, a
/// dispatch's steps stay within half of llvmpipe's limit on loop iterations (a 1v3 step of one
/// invocation per trial runs about 400), and dispatches per drain grow to keep the steps per
/// drain.
pub fn dispatch_steps(
    shape: &Shape,
    layout: KernelLayout,
    software: bool,
    options: &GpuOptions,
) -> (u32, u32) {
    let requested = options.steps_per_dispatch;
    let limit = options
        .loop_limit
        .or(software.then_some(SOFTWARE_LOOP_LIMIT));
    let Some(limit) = limit else {
        return (requested, options.dispatches_per_drain);
    };
    let per_step = shape.loop_iterations_per_step(layout);
    let fitting = (limit / 2 / per_step).clamp(1, u64::from(u32::MAX)) as u32;
    let steps = requested.min(fitting);
    let per_drain = u64::from(requested) * u64::from(options.dispatches_per_drain);
    (steps, per_drain.div_ceil(u64::from(steps)) as u32)
}

/// Whether any of `jobs` records a trajectory: the kernel then has trajectory writes and a
/// trajectory buffer.
pub fn records_trajectories(jobs: &[&TrialJob]) -> bool {
    jobs.iter().any(|job| !job.record.is_empty())
}

/// What one trial of `jobs` (all of `shape`) takes of the device's buffers.
pub fn trial_footprint(shape: &Shape, jobs: &[&TrialJob], options: &GpuOptions) -> TrialFootprint {
    let max_steps = jobs
        .iter()
        .map(|j| j.task.run().max_steps)
        .max()
        .unwrap_or(1);
    let longest_record_list = jobs.iter().map(|j| j.record.len()).max().unwrap_or(0);
    TrialFootprint {
        weight_words: shape.trial_weight_words(),
        param_bytes: 4 * (shape.trial_param_stride() + longest_record_list) as u64,
        state_bytes: 4 * shape.state_stride() as u64,
        // Two head words per trial (record count, pause flag), then its record slots.
        record_bytes: 4 * (2 + options.records_per_drain as usize * shape.record_stride()) as u64,
        trajectory_bytes: if records_trajectories(jobs) {
            4 * shape.trajectory_stride(max_steps) as u64
        } else {
            0
        },
    }
}

/// The batches of `jobs` (all of `shape`) on this adapter.
pub fn plan_batches(
    shape: &Shape,
    trials_per_group: usize,
    target: &Target,
    jobs: &[&TrialJob],
    options: &GpuOptions,
) -> Result<Plan> {
    let footprint = trial_footprint(shape, jobs, options);
    let mut binding = target
        .limits
        .max_storage_buffer_binding_size
        .min(target.limits.max_buffer_size);
    if let Some(forced) = options.max_binding_bytes {
        binding = binding.min(forced);
    }
    let max_dim = target.limits.max_compute_workgroups_per_dimension as usize;
    // A batch's buffers take at most 80% of the device's memory (its profile's: wgpu does not
    // report it), the rest left to the driver; an 8 GiB card gets batches of 6.4 GiB, not one
    // of 9.6 GB that fails. A software adapter's memory is the host's, which `check_memory`
    // covers.
    let device_trials = match target.software {
        true => usize::MAX,
        false => ((target.profile.memory_gib << 30) / 5 * 4 / footprint.bytes().max(1)) as usize,
    };
    let max_trials = (max_dim * max_dim * trials_per_group).min(device_trials.max(1));
    let one_weight_binding = options.one_weight_binding.unwrap_or(target.software);
    plan::plan(
        jobs.len(),
        footprint,
        binding,
        max_trials,
        one_weight_binding,
    )
}

fn bodies(words: &[f32]) -> Vec<Body> {
    words
        .chunks(3)
        .map(|b| Body {
            x: b[0],
            y: b[1],
            heading: b[2],
        })
        .collect()
}

/// The most invocations a workgroup of the kernel may have on an adapter with `limits` (each
/// holds a (u, V) pair of the reduction in workgroup memory).
pub fn max_lanes(limits: &wgpu::Limits) -> usize {
    (limits
        .max_compute_invocations_per_workgroup
        .min(limits.max_compute_workgroup_size_x) as usize)
        .min(limits.max_compute_workgroup_storage_size as usize / 8)
}

/// The most trials a workgroup holds: as many as fit `TARGET_WORKGROUP` lanes and the
/// adapter's limits, at least one.
pub fn most_trials_per_group(layout: KernelLayout, limits: &wgpu::Limits) -> Result<usize> {
    let lanes_per_trial = layout.lanes_per_trial();
    let max_lanes = max_lanes(limits);
    if lanes_per_trial > max_lanes {
        return Err(Error::Run(format!(
            "a controller fires {lanes_per_trial} rules per state, more than this adapter's {max_lanes} invocations per workgroup",
        )));
    }
    Ok((TARGET_WORKGROUP.min(max_lanes) / lanes_per_trial).max(1))
}

/// How many of `trials` trials share a workgroup on a device of `compute_units` units: at most
/// `most_trials_per_group`, and few enough that every unit gets a workgroup where the trials
/// allow (a workgroup runs on one unit: 10 trials of 1v1 packed 8 to a workgroup would use two
/// of an H100's 132 SMs, or one of lavapipe's two threads). A power of two, so that the kernels
/// the planner can choose are few enough to validate.
pub fn trials_per_group(
    layout: KernelLayout,
    limits: &wgpu::Limits,
    trials: usize,
    compute_units: usize,
) -> Result<usize> {
    let most = most_trials_per_group(layout, limits)?;
    let spread = (trials / compute_units.max(1)).clamp(1, most);
    Ok(1 << spread.ilog2())
}

/// Most bytes of weights staged on the host at once on their way to or from the device, so that
/// the host never holds a second copy of a batch's weights.
pub const WEIGHT_STAGING_BYTES: u64 = 32 << 20;

/// A batch's weights on the device: trial after trial, each rule's (actor, critic) side by side
/// (one access in the kernel moves both), filling binding 0 first, then 1, …
struct WeightBindings<'a> {
    buffers: &'a [wgpu::Buffer],
    words_per_binding: u64,
}

impl WeightBindings<'_> {
    /// The pieces of the batch's words `start..start + len` in the bindings: (binding, word
    /// offset in the binding, word offset in the range, words).
    fn pieces(&self, start: u64, len: u64) -> impl Iterator<Item = (usize, u64, u64, u64)> {
        let per = self.words_per_binding;
        let end = start + len;
        (start / per..end.div_ceil(per)).map(move |b| {
            let from = start.max(b * per);
            let to = end.min((b + 1) * per);
            (b as usize, from - b * per, from - start, to - from)
        })
    }

    /// Writes the jobs' starting weights (zeros, Algorithm 1, are what wgpu initialises buffers
    /// to), staging at most `WEIGHT_STAGING_BYTES` at a time.
    fn upload(
        &self,
        gpu: &Gpu,
        shape: &Shape,
        jobs: &[&TrialJob],
        options: &GpuOptions,
    ) -> Result<()> {
        let trial_words = shape.trial_weight_words();
        let mut staged: Vec<f32> = Vec::new();
        let mut staged_from = 0;
        for (t, job) in jobs.iter().enumerate() {
            let Some(initial) = job.initial else {
                continue;
            };
            let start = t as u64 * trial_words;
            let contiguous = staged_from + staged.len() as u64 == start;
            if !contiguous || 4 * (staged.len() as u64 + trial_words) > WEIGHT_STAGING_BYTES {
                self.write(gpu, staged_from, &staged, options)?;
                staged.clear();
            }
            if staged.is_empty() {
                staged_from = start;
            }
            for learner in initial.weights()?.iter() {
                staged.extend_from_slice(bytemuck::cast_slice(&learner.consequents()));
            }
        }
        self.write(gpu, staged_from, &staged, options)
    }

    /// Writes `words` at word `start` of the batch and waits until the queue has taken them, so
    /// that their staging copy is freed before the next.
    fn write(&self, gpu: &Gpu, start: u64, words: &[f32], options: &GpuOptions) -> Result<()> {
        if words.is_empty() {
            return Ok(());
        }
        for (b, offset, at, len) in self.pieces(start, words.len() as u64) {
            let piece = &words[at as usize..(at + len) as usize];
            gpu.queue
                .write_buffer(&self.buffers[b], 4 * offset, bytemuck::cast_slice(piece));
        }
        gpu.queue.submit([]);
        wait(gpu, options)
    }

    /// Reads every trial's final weights into its result, through one mappable buffer of at most
    /// `WEIGHT_STAGING_BYTES` (at least one trial).
    fn read_into(
        &self,
        gpu: &Gpu,
        shape: &Shape,
        results: &mut [TrialResult],
        options: &GpuOptions,
    ) -> Result<()> {
        let trial_words = shape.trial_weight_words();
        let per_chunk = ((WEIGHT_STAGING_BYTES / 4 / trial_words.max(1)) as usize).max(1);
        let staging = Readback::new(
            &gpu.device,
            &[4 * trial_words * per_chunk.min(results.len()) as u64],
        );
        for (c, chunk) in results.chunks_mut(per_chunk).enumerate() {
            let start = (c * per_chunk) as u64 * trial_words;
            let len = chunk.len() as u64 * trial_words;
            let mut encoder = gpu.device.create_command_encoder(&Default::default());
            for (b, offset, at, words) in self.pieces(start, len) {
                encoder.copy_buffer_to_buffer(
                    &self.buffers[b],
                    4 * offset,
                    &staging.buffers[0],
                    4 * at,
                    Some(4 * words),
                );
            }
            gpu.queue.submit([encoder.finish()]);
            staging.read_with(gpu, options, 4 * len, |words| {
                let pairs: &[Consequents] = bytemuck::cast_slice(words[0]);
                let trials = pairs.chunks_exact(trial_words as usize / 2);
                for (result, trial) in chunk.iter_mut().zip(trials) {
                    result.weights = (0..shape.learners)
                        .map(|l| {
                            let at = shape.weight_offset(l) / 2;
                            LearnerWeights::from_consequents(&trial[at..at + shape.rules[l]])
                        })
                        .collect();
                }
            })?;
        }
        Ok(())
    }
}

/// Waits, with the configured timeout, until the device has finished what was submitted; fails
/// if the device reported an error or was lost meanwhile.
fn wait(gpu: &Gpu, options: &GpuOptions) -> Result<()> {
    gpu.device
        .poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: Some(options.poll_timeout),
        })
        .map_err(|e| {
            Error::Run(format!(
                "waiting for the GPU (timeout {:?}): {e}",
                options.poll_timeout
            ))
        })?;
    gpu.check()
}

/// Mappable copies of storage buffers.
struct Readback {
    buffers: Vec<wgpu::Buffer>,
}

impl Readback {
    fn new(device: &wgpu::Device, sizes: &[u64]) -> Self {
        Self {
            buffers: sizes
                .iter()
                .map(|&size| {
                    buffer(
                        device,
                        "readback",
                        size,
                        wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    )
                })
                .collect(),
        }
    }

    fn copy(&self, encoder: &mut wgpu::CommandEncoder, sources: &[&wgpu::Buffer]) {
        for (source, target) in sources.iter().zip(&self.buffers) {
            encoder.copy_buffer_to_buffer(
                source,
                0,
                target,
                0,
                Some(source.size().min(target.size())),
            );
        }
    }

    /// Waits (with the configured timeout) for the last submission and returns the words.
    fn read(&self, gpu: &Gpu, options: &GpuOptions) -> Result<Vec<Vec<u32>>> {
        let whole = self.buffers.iter().map(|b| b.size()).max().unwrap_or(0);
        self.read_with(gpu, options, whole, |views| {
            views
                .iter()
                .map(|v| bytemuck::cast_slice(v).to_vec())
                .collect()
        })
    }

    /// Waits for the last submission and hands `use_bytes` the first `bytes` bytes of each buffer
    /// (all of a shorter one) while they are mapped.
    fn read_with<T>(
        &self,
        gpu: &Gpu,
        options: &GpuOptions,
        bytes: u64,
        use_bytes: impl FnOnce(&[&[u8]]) -> T,
    ) -> Result<T> {
        let (sender, receiver) = mpsc::channel();
        let ranges: Vec<u64> = self.buffers.iter().map(|b| b.size().min(bytes)).collect();
        for (i, (buffer, &end)) in self.buffers.iter().zip(&ranges).enumerate() {
            let sender = sender.clone();
            buffer.map_async(wgpu::MapMode::Read, ..end, move |result| {
                // The receiver lives until every callback has run (the wait below).
                let _ = sender.send((i, result));
            });
        }
        wait(gpu, options)?;
        for _ in &self.buffers {
            let (i, result) = receiver
                .recv_timeout(options.poll_timeout)
                .map_err(|_| Error::Run("GPU readback did not complete".into()))?;
            result.map_err(|e| Error::Run(format!("mapping GPU readback buffer {i}: {e}")))?;
        }
        let views: Vec<wgpu::BufferView> = self
            .buffers
            .iter()
            .zip(&ranges)
            .map(|(buffer, &end)| buffer.get_mapped_range(..end).expect("mapped above"))
            .collect();
        let slices: Vec<&[u8]> = views.iter().map(|v| &v[..]).collect();
        let out = use_bytes(&slices);
        drop(slices);
        drop(views);
        for buffer in &self.buffers {
            buffer.unmap();
        }
        Ok(out)
    }
}
