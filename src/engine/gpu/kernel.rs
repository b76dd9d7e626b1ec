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
use super::layout::{KernelLayout, STATUS_DIVERGED, STATUS_RUNNING, Shape, Variant};
use super::plan::{self, Plan, TrialFootprint, WEIGHT_BINDINGS};
use crate::engine::{Divergence, EpisodeRecord, LearnerWeights, Trajectory, TrialJob, TrialResult};
use crate::error::{Error, Result};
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
    padding: [u32; 2],
}

pub struct Kernel {
    pipeline: wgpu::ComputePipeline,
    shape: Shape,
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
            results.extend(self.run_batch(gpu, &jobs[batch.clone()], plan, progress, options)?);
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
        let control = Control {
            steps: options.steps_per_dispatch,
            batch_trials: trials as u32,
            record_capacity: options.records_per_drain,
            words_per_binding: plan.words_per_binding as u32,
            trajectory_stride: trajectory_stride as u32,
            records_base: records_base as u32,
            padding: [0; 2],
        };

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
        let records = buffer(device, "records", 4 * record_words as u64, storage);
        let trajectories = buffer(
            device,
            "trajectories",
            4 * trajectory_words.max(1) as u64,
            storage,
        );

        let initial = initial_weights(shape, jobs);
        let weight_buffers: Vec<wgpu::Buffer> = (0..self.weight_bindings)
            .map(|b| {
                let chunk = binding_chunk(&initial, plan.words_per_binding, b);
                // At least one (actor, critic) pair: a binding holds whole vec2s.
                let buffer = buffer(device, "weights", 4 * chunk.len().max(2) as u64, storage);
                gpu.queue
                    .write_buffer(&buffer, 0, bytemuck::cast_slice(chunk));
                buffer
            })
            .collect();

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
            let mut encoder = device.create_command_encoder(&Default::default());
            encoder.clear_buffer(&records, 0, Some(4 * records_base as u64));
            {
                let mut pass = encoder.begin_compute_pass(&Default::default());
                pass.set_pipeline(&self.pipeline);
                pass.set_bind_group(0, &bind_group, &[]);
                for _ in 0..options.dispatches_per_drain {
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
                match state[2] {
                    STATUS_RUNNING => running = true,
                    STATUS_DIVERGED => {
                        result.diverged = Some(Divergence {
                            learner: job.task.learners[state[3] as usize].name.clone(),
                            episode: state[4],
                            step: state[5],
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

        let weight_readback = Readback::new(
            device,
            &weight_buffers.iter().map(|b| b.size()).collect::<Vec<_>>(),
        );
        let mut encoder = device.create_command_encoder(&Default::default());
        weight_readback.copy(&mut encoder, &weight_buffers.iter().collect::<Vec<_>>());
        gpu.queue.submit([encoder.finish()]);
        // Bindings fill in order, so only the last used one may hold padding past the batch.
        let flat: Vec<f32> =
            bytemuck::cast_slice(&weight_readback.read(gpu, options)?.concat()).to_vec();
        let trial_words = shape.trial_weight_words() as usize;
        for (t, result) in results.iter_mut().enumerate() {
            let trial = &flat[t * trial_words..(t + 1) * trial_words];
            result.weights = (0..shape.learners)
                .map(|l| {
                    let at = shape.weight_offset(l);
                    LearnerWeights::from_consequents(bytemuck::cast_slice(
                        &trial[at..at + 2 * shape.rules[l]],
                    ))
                })
                .collect();
        }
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

/// Whether any of `jobs` records a trajectory: the kernel then has trajectory writes and a
/// trajectory buffer.
pub fn records_trajectories(jobs: &[&TrialJob]) -> bool {
    jobs.iter().any(|job| !job.record.is_empty())
}

/// The batches of `jobs` (all of `shape`) on this adapter.
pub fn plan_batches(
    shape: &Shape,
    trials_per_group: usize,
    gpu: &Gpu,
    jobs: &[&TrialJob],
    options: &GpuOptions,
) -> Result<Plan> {
    let max_steps = jobs
        .iter()
        .map(|j| j.task.run().max_steps)
        .max()
        .unwrap_or(1);
    let longest_record_list = jobs.iter().map(|j| j.record.len()).max().unwrap_or(0);
    let any_recorded = records_trajectories(jobs);
    let footprint = TrialFootprint {
        weight_words: shape.trial_weight_words(),
        param_bytes: 4 * (shape.trial_param_stride() + longest_record_list) as u64,
        state_bytes: 4 * shape.state_stride() as u64,
        // Two head words per trial (record count, pause flag), then its record slots.
        record_bytes: 4 * (2 + options.records_per_drain as usize * shape.record_stride()) as u64,
        trajectory_bytes: if any_recorded {
            4 * shape.trajectory_stride(max_steps) as u64
        } else {
            0
        },
    };
    let mut binding = gpu
        .limits
        .max_storage_buffer_binding_size
        .min(gpu.limits.max_buffer_size);
    if let Some(forced) = options.max_binding_bytes {
        binding = binding.min(forced);
    }
    let max_dim = gpu.limits.max_compute_workgroups_per_dimension as usize;
    let max_trials = max_dim * max_dim * trials_per_group;
    let one_weight_binding = options.one_weight_binding.unwrap_or(gpu.is_cpu());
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

/// How many trials share a workgroup: as many as fit `TARGET_WORKGROUP` lanes and the
/// adapter's limits, at least one.
pub fn trials_per_group(
    shape: &Shape,
    layout: KernelLayout,
    limits: &wgpu::Limits,
) -> Result<usize> {
    let lanes_per_trial = layout.lanes_per_trial(shape.fired_rules);
    let max_lanes = (limits
        .max_compute_invocations_per_workgroup
        .min(limits.max_compute_workgroup_size_x) as usize)
        .min(limits.max_compute_workgroup_storage_size as usize / 8);
    if lanes_per_trial > max_lanes {
        return Err(Error::Run(format!(
            "a controller fires {lanes_per_trial} rules per state, more than this adapter's {max_lanes} invocations per workgroup",
        )));
    }
    Ok((TARGET_WORKGROUP.min(max_lanes) / lanes_per_trial).max(1))
}

/// The batch's weights, trial after trial, each rule's (actor, critic) side by side (one access
/// in the kernel moves both): zeros (Algorithm 1) unless a job brings its own.
fn initial_weights(shape: &Shape, jobs: &[&TrialJob]) -> Vec<f32> {
    let mut flat = Vec::with_capacity(jobs.len() * shape.trial_weight_words() as usize);
    for job in jobs {
        for (l, &rules) in shape.rules.iter().enumerate() {
            match job.initial {
                Some(weights) => {
                    flat.extend_from_slice(bytemuck::cast_slice(&weights[l].consequents()))
                }
                None => flat.extend(std::iter::repeat_n(0.0, 2 * rules)),
            }
        }
    }
    flat
}

/// The words of weight binding `b`.
fn binding_chunk(flat: &[f32], words_per_binding: u64, b: u64) -> &[f32] {
    let start = ((b * words_per_binding) as usize).min(flat.len());
    let end = (((b + 1) * words_per_binding) as usize).min(flat.len());
    &flat[start..end]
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
        let (sender, receiver) = mpsc::channel();
        for (i, buffer) in self.buffers.iter().enumerate() {
            let sender = sender.clone();
            buffer.map_async(wgpu::MapMode::Read, .., move |result| {
                // The receiver lives until every callback has run (the poll below).
                let _ = sender.send((i, result));
            });
        }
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
        for _ in &self.buffers {
            let (i, result) = receiver
                .recv_timeout(options.poll_timeout)
                .map_err(|_| Error::Run("GPU readback did not complete".into()))?;
            result.map_err(|e| Error::Run(format!("mapping GPU readback buffer {i}: {e}")))?;
        }
        let words = self
            .buffers
            .iter()
            .map(|buffer| {
                let words = {
                    let view = buffer.get_mapped_range(..).expect("mapped above");
                    bytemuck::cast_slice(&view).to_vec()
                };
                buffer.unmap();
                words
            })
            .collect();
        Ok(words)
    }
}
