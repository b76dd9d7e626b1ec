//! One kernel per task shape: pipeline, the buffers of one batch, dispatch and readback.
//!
//! A batch runs to the end of all its trials' episodes: the host submits `dispatches_per_drain`
//! dispatches of `steps_per_dispatch` steps, then copies the states and the episode records to
//! mappable buffers, drains them (results, progress) and clears the record counts and pause
//! flags. There is no
//! round trip per step; the kernel resets finished episodes itself.

use std::sync::mpsc;

use super::GpuOptions;
use super::buffers::{Control, RecordHeader, StateHeader};
use super::device::{Gpu, buffer};
use super::layout::{
    KernelLayout, STATUS_DIVERGED, STATUS_RUNNING, STEPS_PER_BURST, Shape, Variant,
};
use super::plan::{self, Plan, TrialFootprint, WEIGHT_BINDINGS};
use super::profile::Target;
use crate::engine::{Divergence, EpisodeRecord, LearnerWeights, Trajectory, TrialJob, TrialResult};
use crate::error::{Error, Result};
use crate::fuzzy::Consequents;
use crate::games::{Body, Outcome};

/// Workgroup size the engine aims for when it packs several small trials into one workgroup.
const TARGET_WORKGROUP: usize = 64;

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

    /// Trains every job (all of this kernel's shape) wave by wave as `plan` (from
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
        for wave in &plan.waves {
            let batches = &plan.batches[wave.clone()];
            let all = batches[0].start..batches[batches.len() - 1].end;
            if jobs[all.clone()].iter().any(|job| job.pausing()) {
                results.extend(
                    jobs[all]
                        .iter()
                        .map(|job| TrialResult::not_started(job.trial)),
                );
                continue;
            }
            let mut batches = batches
                .iter()
                .map(|range| Batch::new(self, gpu, &jobs[range.clone()], plan, options))
                .collect::<Result<Vec<_>>>()?;
            self.drain_until_done(gpu, &mut batches, progress, options)?;
            for batch in batches {
                results.extend(batch.finish(gpu, &self.shape, options)?);
            }
        }
        Ok(results)
    }

    /// Submits drains of every batch of a wave until none has a trial left to step. Two record
    /// sets take turns, so that the device runs one drain while the host parses the other;
    /// each drain starts with its set's record counts and pause flags cleared.
    fn drain_until_done(
        &self,
        gpu: &Gpu,
        batches: &mut [Batch],
        progress: &(dyn Fn(u64) + Sync),
        options: &GpuOptions,
    ) -> Result<()> {
        let submit = |batches: &mut [Batch], set: usize| {
            let mut encoder = gpu.device.create_command_encoder(&Default::default());
            for batch in batches.iter_mut() {
                batch.encode(self, gpu, &mut encoder, set);
            }
            gpu.queue.submit([encoder.finish()])
        };
        let mut in_flight = [Some(submit(batches, 0)), Some(submit(batches, 1))];
        let mut set = 0;
        while let Some(submission) = in_flight[set].take() {
            progress(drain(self, gpu, batches, set, submission, options)?);
            if batches.iter().any(|b| b.running) {
                in_flight[set] = Some(submit(batches, set));
            }
            set = 1 - set;
        }
        Ok(())
    }

    fn episode_record(&self, words: &[u32]) -> EpisodeRecord {
        let shape = &self.shape;
        let floats: &[f32] = bytemuck::cast_slice(words);
        let header = RecordHeader::read(words);
        let returns_at = RecordHeader::WORDS;
        let distances_at = returns_at + shape.learners;
        let bodies_at = shape.record_stride() - 3 * shape.bodies;
        EpisodeRecord {
            episode: header.episode,
            steps: header.steps,
            outcome: Outcome::from_code(header.outcome),
            returns: floats[returns_at..distances_at].into(),
            distances: floats[distances_at..bodies_at].into(),
            final_bodies: bodies(&floats[bodies_at..]).collect(),
        }
    }
}

/// One batch of a wave on the device: its buffers, a bind group and a readback per record set,
/// and what has been drained so far.
struct Batch<'a> {
    jobs: &'a [&'a TrialJob<'a>],
    control: Control,
    control_buffer: wgpu::Buffer,
    states: wgpu::Buffer,
    trajectories: wgpu::Buffer,
    weights: WeightBindings,
    sets: [RecordSet; 2],
    workgroups: (u32, u32),
    drains: Drains,
    /// Each trial's slot in `trajectories`, `u32::MAX` for one that records none.
    slots: Vec<u32>,
    trajectory_stride: usize,
    results: Vec<TrialResult>,
    /// Some trial was left mid-run by the last drain parsed.
    running: bool,
}

/// A batch's episode records of one drain: on the device, bound, and read back.
struct RecordSet {
    records: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    /// States, records and trajectories as the drain left them.
    readback: Readback,
    /// `Control::pausing` of the drain in flight on this set, if it includes this batch.
    in_flight: Option<u32>,
}

impl<'a> Batch<'a> {
    /// Makes the batch's buffers (in an out-of-memory scope, so that a device too small for the
    /// batch is an error naming it, not a panic) and uploads its starting weights.
    fn new(
        kernel: &Kernel,
        gpu: &Gpu,
        jobs: &'a [&'a TrialJob<'a>],
        plan: &Plan,
        options: &GpuOptions,
    ) -> Result<Self> {
        let shape = &kernel.shape;
        let device = &gpu.device;
        let trials = jobs.len();
        let drains = drains(shape, kernel.layout, gpu.is_cpu(), options);
        let capacity = drains.records_per_drain as usize;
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
            steps: drains.steps_per_dispatch,
            batch_trials: trials as u32,
            record_capacity: drains.records_per_drain,
            words_per_binding: plan.words_per_binding as u32,
            trajectory_stride: trajectory_stride as u32,
            records_base: records_base as u32,
            pausing: 0,
            loop_check: LOOP_CHECK,
        };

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
            let header = StateHeader {
                episode: job.episodes.start,
                ..StateHeader::default()
            };
            state[..StateHeader::WORDS].copy_from_slice(header.words());
        }
        gpu.queue
            .write_buffer(&states, 0, bytemuck::cast_slice(&start_states));
        drop(start_states);
        let trajectory_bytes = 4 * trajectory_words.max(1) as u64;
        let trajectories = buffer(device, "trajectories", trajectory_bytes, storage);
        let batch_words = trials as u64 * shape.trial_weight_words();
        let weight_buffers: Vec<wgpu::Buffer> = (0..kernel.weight_bindings)
            .map(|b| {
                let start = (b * plan.words_per_binding).min(batch_words);
                let end = ((b + 1) * plan.words_per_binding).min(batch_words);
                // At least one (actor, critic) pair: a binding holds whole vec2s.
                buffer(device, "weights", 4 * (end - start).max(2), storage)
            })
            .collect();
        let readback_sizes = [
            4 * state_words as u64,
            4 * record_words as u64,
            trajectory_bytes,
        ];
        let sets = [0, 1].map(|_| {
            let records = buffer(device, "records", 4 * record_words as u64, storage);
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
            RecordSet {
                bind_group: gpu.bind_buffers("trials", &kernel.pipeline, &bindings),
                records,
                readback: Readback::new(device, &readback_sizes),
                in_flight: None,
            }
        });
        if let Some(error) = pollster::block_on(out_of_memory.pop()) {
            let bytes: u64 = weight_buffers.iter().map(|b| b.size()).sum::<u64>()
                + 4 * (params.len() + state_words + 2 * record_words + trajectory_words) as u64;
            return Err(Error::Run(format!(
                "the GPU has too little memory for a batch of {trials} trials ({bytes} bytes of buffers): {error}"
            )));
        }
        let batch = Self {
            jobs,
            control,
            control_buffer,
            states,
            trajectories,
            weights: WeightBindings {
                buffers: weight_buffers,
                words_per_binding: plan.words_per_binding,
            },
            sets,
            workgroups: workgroups(trials.div_ceil(kernel.trials_per_group), &gpu.limits),
            drains,
            slots,
            trajectory_stride,
            results: jobs
                .iter()
                .map(|job| TrialResult {
                    episodes: Vec::with_capacity(job.episodes.len()),
                    ..TrialResult::not_started(job.trial)
                })
                .collect(),
            running: true,
        };
        batch.weights.upload(gpu, shape, jobs, options)?;
        Ok(batch)
    }

    /// Records one drain on record set `set`: its counts cleared, `dispatches_per_drain`
    /// dispatches, then the copies the host reads. A batch with no trial left running is not
    /// dispatched again.
    fn encode(
        &mut self,
        kernel: &Kernel,
        gpu: &Gpu,
        encoder: &mut wgpu::CommandEncoder,
        set: usize,
    ) {
        if !self.running {
            return;
        }
        if self.control.pausing == 0 && self.jobs.iter().any(|job| job.pausing()) {
            self.control.pausing = 1;
            gpu.queue
                .write_buffer(&self.control_buffer, 0, bytemuck::bytes_of(&self.control));
        }
        let records = &self.sets[set];
        encoder.clear_buffer(
            &records.records,
            0,
            Some(4 * u64::from(self.control.records_base)),
        );
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(&kernel.pipeline);
            pass.set_bind_group(0, &records.bind_group, &[]);
            for _ in 0..self.drains.dispatches_per_drain {
                pass.dispatch_workgroups(self.workgroups.0, self.workgroups.1, 1);
            }
        }
        records.readback.copy(
            encoder,
            &[&self.states, &records.records, &self.trajectories],
        );
        self.sets[set].in_flight = Some(self.control.pausing);
    }

    /// Takes the episode records (and trajectories) of one drain on `set` from `words` (its
    /// states, records and trajectories); returns the episodes it finished. Records are parsed
    /// straight into the trials' preallocated results; a record allocates nothing.
    fn parse(&mut self, kernel: &Kernel, gpu: &Gpu, words: &[&[u32]], pausing: u32) -> Result<u64> {
        let shape = &kernel.shape;
        let (state_words, record_words, trajectory_words) = (words[0], words[1], words[2]);
        let capacity = self.drains.records_per_drain as usize;
        let records_base = self.control.records_base as usize;
        let mut finished = 0u64;
        self.running = false;
        for (t, (job, result)) in self.jobs.iter().zip(&mut self.results).enumerate() {
            // The counts come first: only the records a trial wrote are read.
            let count = record_words[t] as usize;
            for k in 0..count {
                let at = records_base + (t * capacity + k) * shape.record_stride();
                let record = kernel.episode_record(&record_words[at..at + shape.record_stride()]);
                if job.record.contains(&record.episode) {
                    let base = self.slots[t] as usize * self.trajectory_stride;
                    let points: &[f32] = bytemuck::cast_slice(
                        &trajectory_words
                            [base..base + (record.steps as usize + 1) * 3 * shape.bodies],
                    );
                    result.trajectories.push(Trajectory {
                        episode: record.episode,
                        steps: points
                            .chunks(3 * shape.bodies)
                            .map(|point| bodies(point).collect())
                            .collect(),
                    });
                }
                result.episodes.push(record);
            }
            finished += count as u64;
            let state = StateHeader::read(&state_words[t * shape.state_stride()..]);
            if state.loops_cut != 0 {
                return Err(Error::Run(format!(
                    "the adapter `{}` ended the kernel's loops early ({} steps per dispatch ran past its limit on loop iterations), so the results would be wrong; pass a smaller --steps-per-dispatch",
                    gpu.report.name, self.drains.steps_per_dispatch
                )));
            }
            match state.status {
                // A paused trial waits between episodes.
                STATUS_RUNNING => self.running |= pausing == 0 || state.step != 0,
                STATUS_DIVERGED => {
                    result.diverged = Some(Divergence {
                        learner: job.task.learners[state.diverged_learner as usize]
                            .name
                            .clone(),
                        episode: state.diverged_episode,
                        step: state.diverged_step,
                    })
                }
                _ => {}
            }
        }
        Ok(finished)
    }

    /// Reads the trials' final weights into their results.
    fn finish(
        mut self,
        gpu: &Gpu,
        shape: &Shape,
        options: &GpuOptions,
    ) -> Result<Vec<TrialResult>> {
        self.weights
            .read_into(gpu, shape, &mut self.results, options)?;
        Ok(self.results)
    }
}

/// Waits for the drain `submission` on record set `set` and parses it for every batch it
/// includes (the other set's drain may still run); returns the episodes it finished.
fn drain(
    kernel: &Kernel,
    gpu: &Gpu,
    batches: &mut [Batch],
    set: usize,
    submission: wgpu::SubmissionIndex,
    options: &GpuOptions,
) -> Result<u64> {
    let drained: Vec<usize> = (0..batches.len())
        .filter(|&b| batches[b].sets[set].in_flight.is_some())
        .collect();
    let buffers: Vec<(&wgpu::Buffer, u64)> = drained
        .iter()
        .flat_map(|&b| batches[b].sets[set].readback.buffers.iter())
        .map(|buffer| (buffer, buffer.size()))
        .collect();
    map_read(gpu, options, &buffers, Some(submission))?;
    drop(buffers);
    let mut finished = 0;
    for b in drained {
        let batch = &mut batches[b];
        let pausing = batch.sets[set].in_flight.take().expect("drained above");
        let views: Vec<wgpu::BufferView> = batch.sets[set]
            .readback
            .buffers
            .iter()
            .map(|buffer| buffer.get_mapped_range(..).expect("mapped above"))
            .collect();
        let slices: Vec<&[u32]> = views.iter().map(|v| bytemuck::cast_slice(&v[..])).collect();
        let parsed = batch.parse(kernel, gpu, &slices, pausing);
        drop(slices);
        drop(views);
        batch.sets[set].readback.unmap();
        finished += parsed?;
    }
    Ok(finished)
}

/// Workgroups of a dispatch of `groups` workgroups, spread over y where x runs out.
fn workgroups(groups: usize, limits: &wgpu::Limits) -> (u32, u32) {
    let max_dim = limits.max_compute_workgroups_per_dimension as usize;
    (groups.min(max_dim) as u32, groups.div_ceil(max_dim) as u32)
}

/// How a batch's steps are submitted: steps per dispatch, dispatches per drain, and the episode
/// records a trial can leave between two drains.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drains {
    pub steps_per_dispatch: u32,
    pub dispatches_per_drain: u32,
    pub records_per_drain: u32,
}

/// The drains of `shape` in `layout`. On a software adapter, a dispatch's steps stay within
/// half of llvmpipe's limit on loop iterations (a 1v3 step of one invocation per trial runs
/// about 400), and dispatches per drain grow to keep the steps per drain. A trial ends at most
/// one episode per burst of steps (the next starts at the burst's end), so one record slot per
/// burst of the drain means that no trial ever waits for record space.
pub fn drains(shape: &Shape, layout: KernelLayout, software: bool, options: &GpuOptions) -> Drains {
    let requested = options.steps_per_dispatch;
    let limit = options
        .loop_limit
        .or(software.then_some(SOFTWARE_LOOP_LIMIT));
    let (steps_per_dispatch, dispatches_per_drain) = match limit {
        None => (requested, options.dispatches_per_drain),
        Some(limit) => {
            let per_step = shape.loop_iterations_per_step(layout);
            let fitting = (limit / 2 / per_step).clamp(1, u64::from(u32::MAX)) as u32;
            let steps = requested.min(fitting);
            let per_drain = u64::from(requested) * u64::from(options.dispatches_per_drain);
            (steps, per_drain.div_ceil(u64::from(steps)) as u32)
        }
    };
    let bursts = steps_per_dispatch.div_ceil(STEPS_PER_BURST) * dispatches_per_drain;
    Drains {
        steps_per_dispatch,
        dispatches_per_drain,
        records_per_drain: options.records_per_drain.unwrap_or(bursts),
    }
}

/// Whether any of `jobs` records a trajectory: the kernel then has trajectory writes and a
/// trajectory buffer.
pub fn records_trajectories(jobs: &[&TrialJob]) -> bool {
    jobs.iter().any(|job| !job.record.is_empty())
}

/// What one trial of `jobs` (all of `shape`) takes of the device's buffers, drained as
/// `drains` says.
pub fn trial_footprint(shape: &Shape, jobs: &[&TrialJob], drains: &Drains) -> TrialFootprint {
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
        // Two head words per trial (record count, pause flag), then its record slots; one
        // record set per drain in flight.
        record_bytes: 4 * (2 + drains.records_per_drain as usize * shape.record_stride()) as u64,
        record_sets: 2,
        trajectory_bytes: if records_trajectories(jobs) {
            4 * shape.trajectory_stride(max_steps) as u64
        } else {
            0
        },
    }
}

/// The batches and waves of `jobs` (all of `shape`) on this adapter.
pub fn plan_batches(
    shape: &Shape,
    trials_per_group: usize,
    target: &Target,
    jobs: &[&TrialJob],
    drains: &Drains,
    options: &GpuOptions,
) -> Result<Plan> {
    let footprint = trial_footprint(shape, jobs, drains);
    let mut binding = target
        .limits
        .max_storage_buffer_binding_size
        .min(target.limits.max_buffer_size);
    if let Some(forced) = options.max_binding_bytes {
        binding = binding.min(forced);
    }
    let max_dim = target.limits.max_compute_workgroups_per_dimension as usize;
    // A wave's buffers take at most 80% of the device's memory (its profile's: wgpu does not
    // report it), the rest left to the driver; an 8 GiB card gets waves of 6.4 GiB, not one
    // of 9.6 GB that fails. A software adapter's memory is the host's, which `check_memory`
    // covers.
    let device_trials = (!target.software).then(|| {
        ((target.profile.memory_gib << 30) / 5 * 4 / footprint.bytes().max(1)).max(1) as usize
    });
    let device_trials = match options.max_wave_trials {
        Some(cap) => Some(device_trials.map_or(cap, |n| n.min(cap)).max(1)),
        None => device_trials,
    };
    plan::plan(
        jobs.len(),
        footprint,
        binding,
        max_dim * max_dim * trials_per_group,
        device_trials,
        options.one_weight_binding,
    )
}

fn bodies(words: &[f32]) -> impl Iterator<Item = Body> + '_ {
    words.chunks(3).map(|b| Body {
        x: b[0],
        y: b[1],
        heading: b[2],
    })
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
struct WeightBindings {
    buffers: Vec<wgpu::Buffer>,
    words_per_binding: u64,
}

impl WeightBindings {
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
        wait(gpu, options, None)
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

/// Waits, with the configured timeout, until the device has finished `submission` (everything
/// submitted when `None`); fails if the device reported an error or was lost meanwhile.
fn wait(gpu: &Gpu, options: &GpuOptions, submission: Option<wgpu::SubmissionIndex>) -> Result<()> {
    gpu.device
        .poll(wgpu::PollType::Wait {
            submission_index: submission,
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

/// Maps the first `bytes` of each buffer for reading once the device has finished
/// `submission` (everything submitted when `None`).
fn map_read(
    gpu: &Gpu,
    options: &GpuOptions,
    buffers: &[(&wgpu::Buffer, u64)],
    submission: Option<wgpu::SubmissionIndex>,
) -> Result<()> {
    let (sender, receiver) = mpsc::channel();
    for (i, &(buffer, end)) in buffers.iter().enumerate() {
        let sender = sender.clone();
        buffer.map_async(wgpu::MapMode::Read, ..end, move |result| {
            // The receiver lives until every callback has run (the wait below).
            let _ = sender.send((i, result));
        });
    }
    wait(gpu, options, submission)?;
    for _ in buffers {
        let (i, result) = receiver
            .recv_timeout(options.poll_timeout)
            .map_err(|_| Error::Run("GPU readback did not complete".into()))?;
        result.map_err(|e| Error::Run(format!("mapping GPU readback buffer {i}: {e}")))?;
    }
    Ok(())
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

    fn unmap(&self) {
        for buffer in &self.buffers {
            buffer.unmap();
        }
    }

    /// Waits for everything submitted and hands `use_bytes` the first `bytes` bytes of each
    /// buffer (all of a shorter one) while they are mapped.
    fn read_with<T>(
        &self,
        gpu: &Gpu,
        options: &GpuOptions,
        bytes: u64,
        use_bytes: impl FnOnce(&[&[u8]]) -> T,
    ) -> Result<T> {
        let ranges: Vec<(&wgpu::Buffer, u64)> = self
            .buffers
            .iter()
            .map(|b| (b, b.size().min(bytes)))
            .collect();
        map_read(gpu, options, &ranges, None)?;
        let views: Vec<wgpu::BufferView> = ranges
            .iter()
            .map(|&(buffer, end)| buffer.get_mapped_range(..end).expect("mapped above"))
            .collect();
        let slices: Vec<&[u8]> = views.iter().map(|v| &v[..]).collect();
        let out = use_bytes(&slices);
        drop(slices);
        drop(views);
        self.unmap();
        Ok(out)
    }
}
