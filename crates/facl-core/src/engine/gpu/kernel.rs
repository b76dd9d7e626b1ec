//! One kernel per task shape: its pipeline, and the batches of a wave on the device.
//!
//! A wave runs to the end of all its trials' episodes: for every batch the host submits
//! `dispatches_per_drain` dispatches of `steps_per_dispatch` steps, then copies the states and
//! the episode records to mappable buffers and drains them (results, progress) while the device
//! runs the next drain on the batch's other record set. There is no round trip per step; the
//! kernel resets finished episodes itself. How batches and drains are sized is `plan`'s; the
//! host–device copies are `staging`'s.

use super::GpuOptions;
use super::buffers::{BatchBuffer, Binding, Control, RecordHeader, StateHeader};
use super::device::{Gpu, buffer};
use super::layout::{RecordLayout, STATUS_DIVERGED, STATUS_RUNNING, Shape, Variant};
use super::plan::{BatchLayout, DevicePlan, Drains, RECORD_SETS};
use super::staging::{Readback, WeightBindings, map_read};
use crate::engine::{Divergence, EpisodeRecord, SetupClock, Trajectory, TrialJob, TrialResult};
use crate::error::gpu::one_line;
use crate::error::{GpuError, GpuErrorKind, Result};
use crate::games::{Body, Outcome};

/// Iterations of the kernel's end-of-dispatch loop check.
const LOOP_CHECK: u32 = 2;

pub struct Kernel {
    pipeline: wgpu::ComputePipeline,
    shape: Shape,
    /// Where an episode record's sections lie.
    record: RecordLayout,
    trials_per_group: usize,
    /// The bindings the pipeline declares, the weights' last.
    bindings: Vec<Binding>,
    /// How its batches' steps are submitted and drained.
    drains: Drains,
}

impl Kernel {
    pub fn new(gpu: &Gpu, shape: Shape, variant: Variant, drains: Drains) -> Result<Self> {
        let source = shape.kernel_source(variant);
        let pipeline = gpu.compute_pipeline("trials", &source, "main")?;
        Ok(Self {
            pipeline,
            record: shape.record_layout(),
            shape,
            trials_per_group: variant.trials_per_group,
            bindings: variant.bindings(),
            drains,
        })
    }

    /// Trains every job (all of this kernel's shape) wave by wave as `plan` (from
    /// `plan_batches`) says; results in job order. Making the batches and reading their weights
    /// back counts on `setup`.
    pub fn run(
        &self,
        gpu: &Gpu,
        jobs: &[&TrialJob],
        plan: &DevicePlan,
        progress: &(dyn Fn(u64) + Sync),
        options: &GpuOptions,
        setup: &SetupClock,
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
            let mut batches = setup.time(|| {
                batches
                    .iter()
                    .map(|range| Batch::new(self, gpu, &jobs[range.clone()], plan, options))
                    .collect::<Result<Vec<_>>>()
            })?;
            self.drain_until_done(gpu, &mut batches, progress, options)?;
            for batch in batches {
                results.extend(setup.time(|| batch.finish(gpu, &self.shape, options))?);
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
        while in_flight.iter().any(Option::is_some) {
            if let Some(submission) = in_flight[set].take() {
                progress(drain(self, gpu, batches, set, submission, options)?);
                if batches.iter().any(|b| b.running) {
                    in_flight[set] = Some(submit(batches, set));
                }
            }
            set = 1 - set;
        }
        Ok(())
    }

    fn episode_record(&self, words: &[u32]) -> EpisodeRecord {
        let layout = &self.record;
        let floats: &[f32] = bytemuck::cast_slice(words);
        let header = RecordHeader::read(words);
        EpisodeRecord {
            episode: header.episode,
            steps: header.steps,
            outcome: Outcome::from_code(header.outcome),
            returns: floats[layout.returns.clone()].into(),
            distances: floats[layout.distances.clone()].into(),
            final_bodies: bodies(&floats[layout.bodies.clone()]).collect(),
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
    sets: [RecordSet; RECORD_SETS],
    workgroups: (u32, u32),
    drains: Drains,
    /// The words of its buffers.
    layout: BatchLayout,
    /// Each trial's slot in `trajectories`, `u32::MAX` for one that records none.
    slots: Vec<u32>,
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
        plan: &DevicePlan,
        options: &GpuOptions,
    ) -> Result<Self> {
        let shape = &kernel.shape;
        let layout = &plan.layout;
        let device = &gpu.device;
        let trials = jobs.len();
        let drains = kernel.drains;
        let trajectory_stride = layout.trajectory_words;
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
        let state_words = trials * layout.state_words;
        let records_base = layout.records_base(trials);
        let record_words = layout.record_set_words(trials);
        let trajectory_words = recorded_trials as usize * trajectory_stride;
        let control = Control {
            steps: drains.steps_per_dispatch,
            batch_trials: trials as u32,
            record_capacity: layout.record_slots as u32,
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
        for (state, job) in start_states.chunks_exact_mut(layout.state_words).zip(jobs) {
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
        let batch_words = trials as u64 * layout.trial_weight_words;
        let weight_count = kernel
            .bindings
            .iter()
            .filter(|b| matches!(b.buffer, BatchBuffer::Weights(_)))
            .count();
        let weight_buffers: Vec<wgpu::Buffer> = (0..weight_count as u64)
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
        let sets = [(); RECORD_SETS].map(|_| {
            let records = buffer(device, "records", 4 * record_words as u64, storage);
            let bindings: Vec<&wgpu::Buffer> = kernel
                .bindings
                .iter()
                .map(|binding| match binding.buffer {
                    BatchBuffer::Control => &control_buffer,
                    BatchBuffer::Params => &params_buffer,
                    BatchBuffer::States => &states,
                    BatchBuffer::Records => &records,
                    BatchBuffer::Trajectories => &trajectories,
                    BatchBuffer::Weights(k) => &weight_buffers[k],
                })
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
            return Err(GpuError::new(GpuErrorKind::OutOfMemory {
                bytes: Some(bytes),
                message: one_line(&error.to_string()),
            })
            .doing(format!(
                "making a batch of {}",
                crate::text::counted(trials, "trial")
            ))
            .on(&gpu.report.name)
            .into());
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
            layout: layout.clone(),
            slots,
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
        let (record_stride, state_stride) = (self.layout.record_words, self.layout.state_words);
        let (state_words, record_words, trajectory_words) = (words[0], words[1], words[2]);
        let capacity = self.layout.record_slots;
        let records_base = self.control.records_base as usize;
        let mut finished = 0u64;
        self.running = false;
        for (t, (job, result)) in self.jobs.iter().zip(&mut self.results).enumerate() {
            // The counts come first: only the records a trial wrote are read.
            let count = record_words[t] as usize;
            for k in 0..count {
                let at = records_base + (t * capacity + k) * record_stride;
                let record = kernel.episode_record(&record_words[at..at + record_stride]);
                if job.record.contains(&record.episode) {
                    let base = self.slots[t] as usize * self.layout.trajectory_words;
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
            let state = StateHeader::read(&state_words[t * state_stride..]);
            if state.loops_cut != 0 {
                return Err(GpuError::new(GpuErrorKind::LoopsCut {
                    steps_per_dispatch: self.drains.steps_per_dispatch,
                })
                .on(&gpu.report.name)
                .into());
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

fn bodies(words: &[f32]) -> impl Iterator<Item = Body> + '_ {
    words.chunks(3).map(|b| Body {
        x: b[0],
        y: b[1],
        heading: b[2],
    })
}
