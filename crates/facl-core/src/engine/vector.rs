//! A task's game as many environments stepped together for another learner (gymnax's pure
//! reset/step, EnvPool's batches): the caller gives every learner's action, the game moves its
//! bodies (scripted ones by their drives), and each environment's observation (the learners'
//! inputs), rewards, termination (a terminal outcome) and truncation (`run.max_steps`) come back.
//! Environments are stepped `LANES` at a time through the very functions the CPU engine's trials
//! use (`games::advance_bodies`, `games::observe`, the game's `rewards` and `outcome`), so a lane
//! loop is a SIMD loop; chunks of lanes run in parallel on all cores.
//!
//! Arrays are environment-major: `actions[e·L + l]` is learner `l`'s action in environment `e`
//! (learners in the task's order), `rewards` likewise, and `observations[e·I + …]` the inputs of
//! every learner one after another (`I` = `observation_width`).
//!
//! An environment that ended is started again by the next `step`, which ignores its actions and
//! returns its start observation with reward 0 (Gymnasium's `NEXT_STEP` autoreset). Episode `k`
//! of environment `e` starts from the jitter the engine's trial `e` draws for its episode `k`
//! under the same seed.

use rayon::prelude::*;

use super::cpu::{LANES, StepBuild, jitter};
use crate::config::Task;
use crate::games::{self, Body, BodyLanes, Outcome};
use crate::noise;

/// Chunks per parallel work item: 2,048 environments, so that the 4,096 of a typical batch make
/// one item per core of a 2-core machine, with as few hand-offs between threads per call (each
/// a wake-up) as that allows.
const CHUNKS_PER_JOB: usize = 256;

/// `LANES` environments stepped as one.
#[derive(Clone)]
struct Chunk {
    bodies: Vec<BodyLanes<LANES>>,
    next: Vec<BodyLanes<LANES>>,
    /// Steps taken in the current episode.
    steps: [u32; LANES],
    /// Episodes started before the current one.
    episode: [u32; LANES],
    /// The last step ended the episode: the next one starts another.
    ended: [bool; LANES],
    /// Environment index of lane 0.
    first: u32,
    /// Scratch: every body's action in each lane (`advance_bodies`'s layout), and each lane's
    /// bodies before and after the step (lane `l`'s at `l·bodies..`; lane 0's also where an
    /// episode starts).
    actions: Vec<f32>,
    before: Vec<Body>,
    after: Vec<Body>,
}

/// What one `step` returns per environment.
pub struct StepOutput<'a> {
    /// `observation_width` inputs per environment.
    pub observations: &'a mut [f32],
    /// One per learner per environment.
    pub rewards: &'a mut [f32],
    /// The episode ended in a terminal outcome (an escape, a capture, a reach).
    pub terminated: &'a mut [bool],
    /// The episode reached `run.max_steps` without one.
    pub truncated: &'a mut [bool],
    /// `Outcome::code` of how the episode ended (`Running` while it goes on).
    pub outcome: &'a mut [u8],
}

/// `count` environments of one task.
pub struct Environments {
    task: Task,
    count: usize,
    key: [u32; 2],
    chunks: Vec<Chunk>,
}

impl Environments {
    /// `count` environments of `task`, every one reset with `seed`.
    pub fn new(task: &Task, count: usize, seed: u64) -> Self {
        let bodies = task.game.as_game().bodies().len();
        let chunk = Chunk {
            bodies: vec![BodyLanes::default(); bodies],
            next: vec![BodyLanes::default(); bodies],
            steps: [0; LANES],
            episode: [0; LANES],
            ended: [false; LANES],
            first: 0,
            actions: vec![0.0; bodies * LANES],
            before: vec![Body::default(); bodies * LANES],
            after: vec![Body::default(); bodies * LANES],
        };
        let chunks = (0..count.div_ceil(LANES))
            .map(|c| Chunk {
                first: (c * LANES) as u32,
                ..chunk.clone()
            })
            .collect();
        let mut environments = Self {
            task: task.clone(),
            count,
            key: noise::seed_key(seed),
            chunks,
        };
        environments.reset(
            seed,
            &mut vec![0.0; count * environments.observation_width()],
        );
        environments
    }

    /// The task the environments play.
    pub fn task(&self) -> &Task {
        &self.task
    }

    /// How many environments there are.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Inputs per environment: every learner's, in the task's learner order.
    pub fn observation_width(&self) -> usize {
        self.task.learners.iter().map(|l| l.features.len()).sum()
    }

    /// Starts episode 0 of every environment from `seed`'s stream, writing the start
    /// observations.
    pub fn reset(&mut self, seed: u64, observations: &mut [f32]) {
        self.key = noise::seed_key(seed);
        let width = self.observation_width();
        let (task, key) = (&self.task, self.key);
        self.chunks
            .par_chunks_mut(CHUNKS_PER_JOB)
            .zip(observations.par_chunks_mut(CHUNKS_PER_JOB * LANES * width))
            .for_each(|(chunks, observations)| {
                for (chunk, observations) in chunks
                    .iter_mut()
                    .zip(observations.chunks_mut(LANES * width))
                {
                    chunk.episode = [0; LANES];
                    for lane in 0..LANES {
                        chunk.start(task, key, lane);
                    }
                    chunk.observe(task, observations, width);
                }
            });
    }

    /// One step of every environment with `actions`; an environment that ended in the step
    /// before starts its next episode instead.
    pub fn step(&mut self, actions: &[f32], out: StepOutput) {
        let (width, learners) = (self.observation_width(), self.task.learners.len());
        assert_eq!(
            actions.len(),
            self.count * learners,
            "one action per learner and environment"
        );
        let (task, key, build) = (&self.task, self.key, StepBuild::best());
        let per_job = CHUNKS_PER_JOB * LANES;
        self.chunks
            .par_chunks_mut(CHUNKS_PER_JOB)
            .zip(actions.par_chunks(per_job * learners))
            .zip(out.observations.par_chunks_mut(per_job * width))
            .zip(out.rewards.par_chunks_mut(per_job * learners))
            .zip(out.terminated.par_chunks_mut(per_job))
            .zip(out.truncated.par_chunks_mut(per_job))
            .zip(out.outcome.par_chunks_mut(per_job))
            .for_each(
                |(
                    (((((chunks, actions), observations), rewards), terminated), truncated),
                    outcome,
                )| {
                    let job = Job {
                        task,
                        key,
                        actions,
                        out: StepOutput {
                            observations,
                            rewards,
                            terminated,
                            truncated,
                            outcome,
                        },
                    };
                    match build {
                        #[cfg(target_arch = "x86_64")]
                        // SAFETY: `StepBuild::best` found AVX2 on this CPU.
                        StepBuild::Avx2 | StepBuild::Avx512 => unsafe { job.step_avx2(chunks) },
                        _ => job.step(chunks),
                    }
                },
            );
    }
}

/// The environments of one parallel work item: their actions and their share of the output.
struct Job<'a> {
    task: &'a Task,
    key: [u32; 2],
    actions: &'a [f32],
    out: StepOutput<'a>,
}

impl Job<'_> {
    /// `step` compiled for AVX2: every lane loop one 8-wide instruction (the same IEEE
    /// arithmetic, so the same bits as `step`).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn step_avx2(self, chunks: &mut [Chunk]) {
        self.step(chunks);
    }

    /// Steps `chunks`, then observes them. Everything it calls is `#[inline(always)]`: a
    /// `#[target_feature]` function compiles for AVX2 only the code inlined into it.
    #[inline(always)]
    fn step(self, chunks: &mut [Chunk]) {
        let Self {
            task,
            key,
            actions,
            out,
        } = self;
        let learners = task.learners.len();
        let width = out.observations.len() / out.terminated.len();
        let lanes = chunks.iter_mut().zip(
            actions
                .chunks(LANES * learners)
                .zip(out.observations.chunks_mut(LANES * width)),
        );
        for (c, (chunk, (actions, observations))) in lanes.enumerate() {
            let at = c * LANES..(c * LANES + LANES).min(out.terminated.len());
            let lane_out = LaneOutput {
                rewards: &mut out.rewards[at.start * learners..at.end * learners],
                terminated: &mut out.terminated[at.clone()],
                truncated: &mut out.truncated[at.clone()],
                outcome: &mut out.outcome[at],
            };
            chunk.step(task, key, actions, lane_out);
            chunk.observe(task, observations, width);
        }
    }
}

/// One chunk's share of a `StepOutput` other than its observations (the last chunk's may hold
/// fewer than `LANES` environments).
struct LaneOutput<'a> {
    rewards: &'a mut [f32],
    terminated: &'a mut [bool],
    truncated: &'a mut [bool],
    outcome: &'a mut [u8],
}

impl Chunk {
    /// Starts the lane's episode `episode[lane]` from the stream `key`.
    fn start(&mut self, task: &Task, key: [u32; 2], lane: usize) {
        let game = task.game.as_game();
        let (env, episode) = (self.first + lane as u32, self.episode[lane]);
        game.start(
            &mut |body| jitter(key, env, body, episode),
            &mut self.before,
        );
        for (lanes, &body) in self.bodies.iter_mut().zip(&self.before) {
            lanes.set_lane(lane, body);
        }
        self.steps[lane] = 0;
        self.ended[lane] = false;
    }

    /// Moves the bodies one step with `actions` (`LANES × learners`, fewer in a last chunk),
    /// then starts again the lanes whose episode ended the step before.
    #[inline(always)]
    fn step(&mut self, task: &Task, key: [u32; 2], actions: &[f32], out: LaneOutput) {
        let game = task.game.as_game();
        let learners = task.learners.len();
        for (l, learner) in task.learners.iter().enumerate() {
            for (lane, row) in actions.chunks(learners).enumerate() {
                self.actions[learner.body * LANES + lane] = row[l];
            }
        }
        games::advance_bodies(
            game,
            &task.drives,
            &self.actions,
            task.run().dt,
            &self.bodies,
            &mut self.next,
        );
        let max_steps = task.run().max_steps;
        let restart = self.ended;
        // Every lane gathered before any is read, as the CPU engine does: a read straight after
        // the scalar stores of its gather would wait on them.
        let count = self.bodies.len();
        for lane in 0..LANES {
            let at = lane * count..(lane + 1) * count;
            games::lane_bodies(&self.bodies, lane, &mut self.before[at.clone()]);
            games::lane_bodies(&self.next, lane, &mut self.after[at]);
        }
        for lane in (0..out.terminated.len()).filter(|&lane| !restart[lane]) {
            let at = lane * count..(lane + 1) * count;
            let (before, after) = (&self.before[at.clone()], &self.after[at]);
            game.rewards(
                before,
                after,
                &mut out.rewards[lane * learners..(lane + 1) * learners],
            );
            self.steps[lane] += 1;
            let outcome = match game.outcome(after) {
                Outcome::Running if self.steps[lane] >= max_steps => Outcome::Cap,
                outcome => outcome,
            };
            out.terminated[lane] = !matches!(outcome, Outcome::Running | Outcome::Cap);
            out.truncated[lane] = outcome == Outcome::Cap;
            out.outcome[lane] = outcome.code() as u8;
            self.ended[lane] = outcome != Outcome::Running;
        }
        std::mem::swap(&mut self.bodies, &mut self.next);
        for lane in (0..out.terminated.len()).filter(|&lane| restart[lane]) {
            self.episode[lane] += 1;
            self.start(task, key, lane);
            out.rewards[lane * learners..(lane + 1) * learners].fill(0.0);
            (out.terminated[lane], out.truncated[lane]) = (false, false);
            out.outcome[lane] = Outcome::Running.code() as u8;
        }
    }

    /// Every learner's inputs in each lane, into `observations` (`width` per environment).
    #[inline(always)]
    fn observe(&self, task: &Task, observations: &mut [f32], width: usize) {
        let landmarks = task.game.as_game().landmarks();
        let mut column = 0;
        for learner in &task.learners {
            for &feature in &learner.features {
                let values = games::observe(feature, learner.body, &self.bodies, landmarks);
                for (row, value) in observations.chunks_mut(width).zip(values) {
                    row[column] = value;
                }
                column += 1;
            }
        }
    }
}
