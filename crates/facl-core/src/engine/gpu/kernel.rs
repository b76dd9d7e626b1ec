//! One kernel per task shape: its pipeline, and the batches of a wave on the device.
//!
//! A wave runs to the end of all its trials' episodes: one submission per drain clears every
//! batch's record cursor, runs one compute pass of `dispatches_per_drain` rounds of
//! `steps_per_dispatch` steps, each round a dispatch per batch, then copies the states and the
//! records the drain wrote to mappable buffers; the host parses them (results, progress) while
//! the device runs the next drain on the batches' other record sets. There is no round trip per
//! step; the kernel resets finished episodes itself. How batches and drains are sized is
//! `plan`'s; the host–device copies are `staging`'s.
//!
//! wgpu 30 tracks each buffer's use per dispatch and puts a barrier before a dispatch whose
//! read-write buffers were written before it; on Vulkan that barrier waits for every earlier
//! dispatch, whatever it bound. Batches have their own buffers, so within a round they need no
//! barrier among themselves; before each later round the host moves every batch's read-write
//! buffers to copy-source use at once (one barrier on all the round before), so that each
//! dispatch's own barrier waits only for that transfer-stage barrier, not for the batches
//! dispatched before it in the round (design.md, "GPU").

use super::GpuOptions;
use rayon::prelude::*;

use super::buffers::{
    BatchBuffer, Binding, Control, RECORD_CURSOR_WORDS, RecordHeader, StateHeader,
};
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
            self.drain_until_done(gpu, &mut batches, progress, options, setup)?;
            for batch in batches {
                results.extend(setup.time(|| batch.finish(gpu, &self.shape, options))?);
            }
        }
        Ok(results)
    }

    /// Submits drains of every batch of a wave until none has a trial left to step. Two record
    /// sets take turns, so that the device runs one drain while the host parses the other;
    /// each drain starts with its set's cursor, record counts and pause flags cleared. The
    /// host's part of each drain counts on `clock` (`SetupClock::time_drain`).
    fn drain_until_done(
        &self,
        gpu: &Gpu,
        batches: &mut [Batch],
        progress: &(dyn Fn(u64) + Sync),
        options: &GpuOptions,
        clock: &SetupClock,
    ) -> Result<()> {
        let mut in_flight = [
            Some(self.submit(gpu, batches, 0)),
            Some(self.submit(gpu, batches, 1)),
        ];
        let mut set = 0;
        while in_flight.iter().any(Option::is_some) {
            if let Some(submission) = in_flight[set].take() {
                progress(drain(self, gpu, batches, set, submission, options, clock)?);
                if batches.iter().any(|b| b.running) {
                    in_flight[set] = Some(self.submit(gpu, batches, set));
                }
            }
            set = 1 - set;
        }
        Ok(())
    }

    /// Submits one drain on record set `set` of every batch with a trial left running: all
    /// the clears, then one compute pass with the batches' dispatches interleaved round by
    /// round, then all the copies the host reads.
    fn submit(&self, gpu: &Gpu, batches: &mut [Batch], set: usize) -> wgpu::SubmissionIndex {
        let mut encoder = gpu.device.create_command_encoder(&Default::default());
        let mut running: Vec<&mut Batch> = batches.iter_mut().filter(|b| b.running).collect();
        for batch in &mut running {
            batch.clear(gpu, &mut encoder, set);
        }
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.pipeline);
            for round in 0..self.drains.dispatches_per_drain {
                if round > 0 && running.len() > 1 {
                    // One barrier on the whole round before (see the module's doc).
                    let written = running.iter().flat_map(|b| b.read_write_buffers(set));
                    pass.transition_resources(
                        written.map(|buffer| wgpu::BufferTransition {
                            buffer,
                            state: wgpu::BufferUses::COPY_SRC,
                        }),
                        std::iter::empty(),
                    );
                }
                for batch in &running {
                    pass.set_bind_group(0, &batch.sets[set].bind_group, &[]);
                    pass.dispatch_workgroups(batch.workgroups.0, batch.workgroups.1, 1);
                }
            }
        }
        for batch in &running {
            batch.copy(&mut encoder, set);
        }
        gpu.queue.submit([encoder.finish()])
    }
}

/// The episode record in `words` (one record's), as `layout` places its sections.
fn episode_record(layout: &RecordLayout, words: &[u32]) -> EpisodeRecord {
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
    /// Record slots the next drain copies back (`BatchLayout::copied_slots`).
    copied_slots: usize,
}

/// A batch's episode records of one drain: on the device, bound, and read back.
struct RecordSet {
    records: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    /// States, records (the cursor and the slots copied) and trajectories as the drain left
    /// them.
    readback: Readback,
    /// The drain in flight on this set, if it includes this batch.
    in_flight: Option<InFlight>,
}

/// What the host needs to know of a drain it submitted.
#[derive(Clone, Copy, Debug)]
struct InFlight {
    /// `Control::pausing` of the drain.
    pausing: u32,
    /// Record slots its copy brought back.
    copied_slots: usize,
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
        let record_heads = layout.record_heads(trials);
        let record_words = layout.record_set_words(trials);
        let trajectory_words = recorded_trials as usize * trajectory_stride;
        let control = Control {
            steps: drains.steps_per_dispatch,
            batch_trials: trials as u32,
            record_capacity: layout.record_slots as u32,
            words_per_binding: plan.words_per_binding as u32,
            trajectory_stride: trajectory_stride as u32,
            record_heads: record_heads as u32,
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
            // Until a drain has been parsed, all of them.
            copied_slots: layout.batch_record_slots(trials),
        };
        batch.weights.upload(gpu, shape, jobs, options)?;
        Ok(batch)
    }

    /// Starts a drain on record set `set`: the checkpoint's pause flag raised if a job asks,
    /// and the set's cursor and heads (record counts, pause flags) cleared.
    fn clear(&mut self, gpu: &Gpu, encoder: &mut wgpu::CommandEncoder, set: usize) {
        if self.control.pausing == 0 && self.jobs.iter().any(|job| job.pausing()) {
            self.control.pausing = 1;
            gpu.queue
                .write_buffer(&self.control_buffer, 0, bytemuck::bytes_of(&self.control));
        }
        let records = &self.sets[set].records;
        let heads = 4 * (RECORD_CURSOR_WORDS + self.control.record_heads as usize) as u64;
        encoder.clear_buffer(records, 0, Some(4 * RECORD_CURSOR_WORDS as u64));
        encoder.clear_buffer(records, heads, None);
        self.sets[set].in_flight = Some(InFlight {
            pausing: self.control.pausing,
            copied_slots: self.copied_slots,
        });
    }

    /// The buffers the kernel writes when bound to record set `set`.
    fn read_write_buffers(&self, set: usize) -> impl Iterator<Item = &wgpu::Buffer> {
        [&self.states, &self.sets[set].records, &self.trajectories]
            .into_iter()
            .chain(&self.weights.buffers)
    }

    /// Copies what the host reads of a drain on `set`: the states, the cursor and the first
    /// `copied_slots` records, the trajectories.
    fn copy(&self, encoder: &mut wgpu::CommandEncoder, set: usize) {
        let records = &self.sets[set];
        let prefix = 4 * self.layout.record_prefix_words(self.copied_slots) as u64;
        records.readback.copy(
            encoder,
            &[
                (&self.states, self.states.size()),
                (&records.records, prefix),
                (&self.trajectories, self.trajectories.size()),
            ],
        );
    }

    /// The readbacks of a drain on `set` and the bytes of each to map: all of the states and
    /// trajectories, the records the drain's copy brought back.
    fn readback_ranges(&self, set: usize) -> Vec<(&wgpu::Buffer, u64)> {
        let records = &self.sets[set];
        let copied = records.in_flight.map_or(0, |drain| drain.copied_slots);
        let prefix = 4 * self.layout.record_prefix_words(copied) as u64;
        let buffers = &records.readback.buffers;
        vec![
            (&buffers[0], buffers[0].size()),
            (&buffers[1], prefix),
            (&buffers[2], buffers[2].size()),
        ]
    }

    /// The records a drain on `set` wrote, from its mapped cursor.
    fn written(&self, set: usize) -> usize {
        let cursor_bytes = 4 * RECORD_CURSOR_WORDS as u64;
        let view = self.sets[set].readback.buffers[1]
            .get_mapped_range(..cursor_bytes)
            .expect("mapped by the drain");
        bytemuck::cast_slice::<u8, u32>(&view[..])[0] as usize
    }

    /// Brings back the records of a drain on `set` past the `copied` its copy held, up to
    /// `written`, and maps them all: a second round trip, for a drain that ended more
    /// episodes than `BatchLayout::copied_slots` foresaw.
    fn copy_the_rest(
        &mut self,
        gpu: &Gpu,
        set: usize,
        copied: usize,
        written: usize,
        options: &GpuOptions,
    ) -> Result<()> {
        let records = &mut self.sets[set];
        let readback = &records.readback.buffers[1];
        readback.unmap();
        let from = 4 * self.layout.record_prefix_words(copied) as u64;
        let to = 4 * self.layout.record_prefix_words(written) as u64;
        let mut encoder = gpu.device.create_command_encoder(&Default::default());
        encoder.copy_buffer_to_buffer(&records.records, from, readback, from, Some(to - from));
        let submission = gpu.queue.submit([encoder.finish()]);
        map_read(gpu, options, &[(readback, to)], Some(submission))?;
        if let Some(drain) = &mut records.in_flight {
            drain.copied_slots = written;
        }
        Ok(())
    }

    /// Takes the episode records (and trajectories) of one drain from `words` (its states, the
    /// cursor and the records it wrote, its trajectories); returns the episodes it finished.
    /// The records lie in the order the trials wrote them: they are grouped by trial (a
    /// counting sort) and each trial's put in episode order, so that results never depend on
    /// that order, then parsed over the threads, each trial's straight into its preallocated
    /// result (a record allocates nothing).
    fn parse(&mut self, kernel: &Kernel, gpu: &Gpu, words: &[&[u32]], pausing: u32) -> Result<u64> {
        let (state_words, record_words, trajectory_words) = (words[0], words[1], words[2]);
        let stride = self.layout.record_words;
        let written = record_words[0] as usize;
        let records = &record_words[RECORD_CURSOR_WORDS..][..written * stride];
        let trials = self.jobs.len();
        let trial_of = |k: usize| RecordHeader::read(&records[k * stride..]).trial as usize;
        // Where each trial's records start in `order`, then the records in trial order.
        let mut starts = vec![0usize; trials + 1];
        for k in 0..written {
            let t = trial_of(k);
            if t >= trials {
                return Err(GpuError::new(GpuErrorKind::Validation(format!(
                    "an episode record names trial {t} of a batch of {trials}"
                )))
                .on(&gpu.report.name)
                .into());
            }
            starts[t + 1] += 1;
        }
        for t in 0..trials {
            starts[t + 1] += starts[t];
        }
        let mut order = vec![0u32; written];
        let mut next = starts.clone();
        for k in 0..written {
            let t = trial_of(k);
            order[next[t]] = k as u32;
            next[t] += 1;
        }
        let mut groups: Vec<&mut [u32]> = Vec::with_capacity(trials);
        let mut rest = order.as_mut_slice();
        for t in 0..trials {
            let (group, tail) = rest.split_at_mut(starts[t + 1] - starts[t]);
            groups.push(group);
            rest = tail;
        }

        let (jobs, slots, layout) = (self.jobs, &self.slots, &self.layout);
        let (record_layout, point_words) = (&kernel.record, 3 * kernel.shape.bodies);
        let steps_per_dispatch = self.drains.steps_per_dispatch;
        let adapter = gpu.report.name.as_str();
        let running = self
            .results
            .par_iter_mut()
            .zip(groups)
            .enumerate()
            .map(|(t, (result, group))| -> Result<bool> {
                let record = |k: u32| &records[k as usize * stride..][..stride];
                group.sort_unstable_by_key(|&k| RecordHeader::read(record(k)).episode);
                let job = jobs[t];
                for &k in group.iter() {
                    let record = episode_record(record_layout, record(k));
                    if job.record.contains(&record.episode) {
                        let base = slots[t] as usize * layout.trajectory_words;
                        let points: &[f32] = bytemuck::cast_slice(
                            &trajectory_words
                                [base..base + (record.steps as usize + 1) * point_words],
                        );
                        result.trajectories.push(Trajectory {
                            episode: record.episode,
                            steps: points
                                .chunks(point_words)
                                .map(|point| bodies(point).collect())
                                .collect(),
                        });
                    }
                    result.episodes.push(record);
                }
                let state = StateHeader::read(&state_words[t * layout.state_words..]);
                if state.loops_cut != 0 {
                    return Err(GpuError::new(GpuErrorKind::LoopsCut { steps_per_dispatch })
                        .on(adapter)
                        .into());
                }
                if state.lanes_out_of_order != 0 {
                    return Err(GpuError::new(GpuErrorKind::LanesOutOfOrder)
                        .on(adapter)
                        .into());
                }
                Ok(match state.status {
                    // A paused trial waits between episodes.
                    STATUS_RUNNING => pausing == 0 || state.step != 0,
                    STATUS_DIVERGED => {
                        result.diverged = Some(Divergence {
                            learner: job.task.learners[state.diverged_learner as usize]
                                .name
                                .clone(),
                            episode: state.diverged_episode,
                            step: state.diverged_step,
                        });
                        false
                    }
                    _ => false,
                })
            })
            .try_reduce(|| false, |a, b| Ok(a || b))?;
        self.running = running;
        self.copied_slots = layout.copied_slots(written, trials);
        Ok(written as u64)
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
/// includes (the other set's drain may still run); returns the episodes it finished. What the
/// host does once the device is done (mapping, a second copy where the first fell short,
/// parsing) counts on `clock` as the drain's.
fn drain(
    kernel: &Kernel,
    gpu: &Gpu,
    batches: &mut [Batch],
    set: usize,
    submission: wgpu::SubmissionIndex,
    options: &GpuOptions,
    clock: &SetupClock,
) -> Result<u64> {
    gpu.wait(Some(submission.clone()), Some(options.poll_timeout))?;
    clock.time_drain(|| {
        let drained: Vec<usize> = (0..batches.len())
            .filter(|&b| batches[b].sets[set].in_flight.is_some())
            .collect();
        let buffers: Vec<(&wgpu::Buffer, u64)> = drained
            .iter()
            .flat_map(|&b| batches[b].readback_ranges(set))
            .collect();
        map_read(gpu, options, &buffers, Some(submission))?;
        drop(buffers);
        let mut finished = 0;
        for b in drained {
            let batch = &mut batches[b];
            let drain = batch.sets[set].in_flight.expect("drained above");
            let written = batch.written(set);
            let slots = batch.layout.batch_record_slots(batch.jobs.len());
            if written > slots {
                return Err(GpuError::new(GpuErrorKind::Validation(format!(
                    "a drain wrote {written} episode records into {slots} slots"
                )))
                .on(&gpu.report.name)
                .into());
            }
            if written > drain.copied_slots {
                batch.copy_the_rest(gpu, set, drain.copied_slots, written, options)?;
            }
            let views: Vec<wgpu::BufferView> = batch
                .readback_ranges(set)
                .into_iter()
                .map(|(buffer, end)| buffer.get_mapped_range(..end).expect("mapped above"))
                .collect();
            let slices: Vec<&[u32]> = views.iter().map(|v| bytemuck::cast_slice(&v[..])).collect();
            let parsed = batch.parse(kernel, gpu, &slices, drain.pausing);
            drop(slices);
            drop(views);
            batch.sets[set].in_flight = None;
            batch.sets[set].readback.unmap();
            finished += parsed?;
        }
        Ok(finished)
    })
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
