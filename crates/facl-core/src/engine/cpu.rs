//! The CPU reference engine, the twin of `shaders/trials.wgsl`: trials are stepped up to `LANES`
//! at a time in lockstep, as a GPU steps the invocations of a subgroup, so that every step of the
//! algorithm is a loop over the lanes that the compiler turns into SIMD instructions. Each lane
//! computes exactly what a trial stepped alone would: results depend only on the seed and the
//! trial index, never on the lane, the batch or the thread count. Nothing is allocated per step.
//!
//! A lane whose trial ends takes the next trial of the same task from a shared queue; batches run
//! in parallel on all cores (rayon). The game's own science (start, rewards, outcome) runs per
//! lane on scalar bodies; integration, observation, firing, evaluation, noise and the update run
//! across the lanes.

use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

use super::table::Table;
use super::{
    Divergence, EpisodeRecord, LearnerWeights, SetupClock, Trajectory, TrialJob, TrialResult,
};
use crate::config::Task;
use crate::error::{Error, Result};
use crate::facl::{self, Rates};
use crate::fuzzy::{self, Consequents, FiredRules};
use crate::games::{self, Body, BodyLanes, Game, Outcome};
use crate::noise;

/// The most trials one worker steps together: 8 f32 lanes fill an AVX2 register (two SSE ones).
/// Fewer trials per thread take a narrower batch (`batch_width`), whose step costs less.
pub const LANES: usize = 8;
/// On a CPU with AVX-512, 16 lanes fill one of its registers (`WIDE_LANES`-lane batches).
pub const WIDE_LANES: usize = 16;

/// The instruction sets `step_all` is compiled for, narrowest first. Every build computes the
/// same IEEE arithmetic, so all train the same bits; `best` is what a run uses, and `facl bench`
/// measures the others beside it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum StepBuild {
    /// The target's baseline (SSE2 on x86_64): 4-wide lane loops.
    Baseline,
    /// AVX2: 8-wide lane loops.
    Avx2,
    /// AVX-512 (F, with the BW, DQ and VL extensions every AVX-512 CPU since Skylake-SP has):
    /// 16-wide lane loops, in `WIDE_LANES`-lane batches.
    Avx512,
}

impl StepBuild {
    /// Every build, narrowest first, whether or not this CPU runs it (`available` keeps those it
    /// does).
    pub const ALL: [Self; 3] = [Self::Baseline, Self::Avx2, Self::Avx512];

    /// Whether this CPU has the build's instruction set.
    fn runs_here(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            match self {
                Self::Baseline => true,
                Self::Avx2 => has!("avx2"),
                Self::Avx512 => {
                    has!("avx2")
                        && has!("avx512f")
                        && has!("avx512bw")
                        && has!("avx512dq")
                        && has!("avx512vl")
                }
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            self == Self::Baseline
        }
    }

    /// Every build this CPU runs, narrowest first.
    pub fn available() -> Vec<Self> {
        Self::ALL.into_iter().filter(|b| b.runs_here()).collect()
    }

    /// The widest build this CPU runs.
    pub fn best() -> Self {
        Self::available().pop().unwrap_or(Self::Baseline)
    }

    /// The build called `name` (`StepBuild::name`).
    pub fn named(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|b| b.name() == name)
    }

    /// The build's name in `--cpu-builds`, `facl bench`'s path labels and its machine line:
    /// `baseline`, `avx2`, `avx512`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Baseline => "baseline",
            Self::Avx2 => "avx2",
            Self::Avx512 => "avx512",
        }
    }

    /// This build, or why this CPU cannot run it (with the builds it runs).
    pub fn check(self) -> std::result::Result<Self, String> {
        if self.runs_here() {
            return Ok(self);
        }
        let runs: Vec<&str> = Self::available().iter().map(|b| b.name()).collect();
        Err(format!(
            "this CPU cannot run the step's {} build (it runs: {})",
            self.name(),
            runs.join(", ")
        ))
    }
}

/// Runs every job; `progress(episodes)` is called as episodes finish, from any thread. Results
/// come back in the order of `jobs`; a job paused before it started comes back not started.
/// Fails only where a job's starting weights cannot be had.
pub fn run(jobs: &[TrialJob], progress: &(dyn Fn(u64) + Sync)) -> Result<Vec<TrialResult>> {
    run_timed(jobs, progress, &SetupClock::default(), StepBuild::best())
}

/// `run` with the step compiled as `build`, counting on `setup` each batch's time outside its
/// steps (its allocation, the trials' starts written into its lanes, their results handed
/// over). Fails if this CPU cannot run `build`.
pub fn run_timed(
    jobs: &[TrialJob],
    progress: &(dyn Fn(u64) + Sync),
    setup: &SetupClock,
    build: StepBuild,
) -> Result<Vec<TrialResult>> {
    build.check().map_err(Error::Run)?;
    let threads = rayon::current_num_threads();
    let queues = task_queues(jobs);
    let wide = build == StepBuild::Avx512;
    // As many batches per task as there are threads, each with an equal share of the lanes, so
    // that a few trials still spread over every core.
    let batches: Vec<(&TaskQueue, usize)> = queues
        .iter()
        .flat_map(|queue| {
            let count = threads.min(queue.order.len());
            let width = batch_width(queue.order.len().div_ceil(count), wide);
            std::iter::repeat_n((queue, width), count)
        })
        .collect();
    let batches: Vec<Vec<(usize, TrialResult)>> = batches
        .into_par_iter()
        .map(|(queue, width)| {
            setup.add_timeline();
            match width {
                1 => Batch::<1>::new(jobs, queue, setup).run(progress, build),
                2 => Batch::<2>::new(jobs, queue, setup).run(progress, build),
                4 => Batch::<4>::new(jobs, queue, setup).run(progress, build),
                LANES => Batch::<LANES>::new(jobs, queue, setup).run(progress, build),
                _ => Batch::<WIDE_LANES>::new(jobs, queue, setup).run(progress, build),
            }
        })
        .collect::<Result<_>>()?;
    let mut results: Vec<Option<TrialResult>> = vec![None; jobs.len()];
    for (job, result) in batches.into_iter().flatten() {
        results[job] = Some(result);
    }
    Ok(results
        .into_iter()
        .zip(jobs)
        .map(|(result, job)| result.unwrap_or_else(|| TrialResult::not_started(job.trial)))
        .collect())
}

/// The lane count (1, 2, 4, `LANES`, or with `wide` AVX-512 `WIDE_LANES`) of a batch that runs
/// `trials` trials: the one that takes the least time when its lanes run the trials in waves,
/// `⌈trials / width⌉ · cost(width)`, an idle lane costing as much as a busy one. The relative
/// cost of one step of 1, 2, 4 and 8 lanes, 1 : 1.9 : 2.5 : 4, is measured on pursuit 1v1
/// (`facl bench`, 1 thread, AVX2): 10 trials take two 4-lane waves and a half rather than two
/// 8-lane ones, of which one is mostly idle. 16 lanes (AVX-512) at 7.8 is measured in
/// instructions, not time: no AVX-512 CPU has run the bench yet, so it ran in Bochs's
/// Skylake-X (`scripts/avx512/run-under-bochs`), whose clock is its instruction count. 32
/// trials on one thread took 2 waves of 16 lanes at 8.4 (pursuit 1v1) and 7.2 (territory 1v2)
/// against 4 waves of 8 at 4: the lane loops halve, the gathers of the rule tables and the
/// games' scalar code per lane do not.
fn batch_width(trials: usize, wide: bool) -> usize {
    const STEP_COST: [(usize, f64); 5] = [
        (WIDE_LANES, 7.8),
        (LANES, 4.0),
        (4, 2.5),
        (2, 1.9),
        (1, 1.0),
    ];
    let time = |&(width, cost): &(usize, f64)| trials.div_ceil(width) as f64 * cost;
    STEP_COST
        .iter()
        .filter(|&&(width, _)| wide || width != WIDE_LANES)
        .min_by(|a, b| time(a).total_cmp(&time(b)))
        .map_or(1, |&(width, _)| width)
}

/// The jobs of one task (lanes share the task's structure), handed out one at a time.
struct TaskQueue<'a> {
    task: &'a Task,
    order: Vec<usize>,
    next: AtomicUsize,
}

impl TaskQueue<'_> {
    fn take(&self) -> Option<usize> {
        self.order
            .get(self.next.fetch_add(1, Ordering::Relaxed))
            .copied()
    }
}

fn task_queues<'a>(jobs: &[TrialJob<'a>]) -> Vec<TaskQueue<'a>> {
    let mut queues: Vec<TaskQueue> = Vec::new();
    for (j, job) in jobs.iter().enumerate() {
        match queues.iter_mut().find(|q| std::ptr::eq(q.task, job.task)) {
            Some(queue) => queue.order.push(j),
            None => queues.push(TaskQueue {
                task: job.task,
                order: vec![j],
                next: AtomicUsize::new(0),
            }),
        }
    }
    queues
}

/// Per-learner working state of a batch, lane-minor (`[k·W + lane]`). `rules` holds the
/// lanes' (actor, critic) tables one after another (`fuzzy::lane_rules`), the layout of the GPU
/// kernel's weight slots within a trial, on huge pages where they are large (`Table`). A lane's
/// table is given back to the operating system when the lane runs out of trials
/// (`Table::discard`), so a trial's weights are held once: in its lane, then in its result.
struct LearnerLanes<const W: usize> {
    rules: Table<Consequents>,
    inputs: Vec<f32>,
    fired: FiredRules<W>,
    fired_next: FiredRules<W>,
    rates: [Rates; W],
    value: [f32; W],
    noise: [f32; W],
    episode_return: [f32; W],
}

/// What one lane's trial has produced so far.
struct Slot<'a> {
    job: usize,
    trial: &'a TrialJob<'a>,
    trajectory: Option<Vec<Vec<Body>>>,
    episodes: Vec<EpisodeRecord>,
    trajectories: Vec<Trajectory>,
    diverged: Option<Divergence>,
}

/// `W` trials of one task in flight.
struct Batch<'a, const W: usize> {
    jobs: &'a [TrialJob<'a>],
    queue: &'a TaskQueue<'a>,
    setup: &'a SetupClock,
    task: &'a Task,
    game: &'a dyn Game,
    key: [u32; 2],
    slots: [Option<Slot<'a>>; W],
    learners: Vec<LearnerLanes<W>>,
    bodies: Vec<BodyLanes<W>>,
    next: Vec<BodyLanes<W>>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    trial: [u32; W],
    episode: [u32; W],
    steps: [u32; W],
    outcome: [Outcome; W],
    /// Lanes that learn this step: a trial is loaded and has not diverged.
    learning: [bool; W],
    /// Lanes without a trial. They step in lockstep with the others with every fired rule on
    /// rule 0 or 1 (`park_idle`), so that an idle lane touches one page of its released table.
    idle: [bool; W],
    /// Some lane started an episode, so the fired rules of the present state are stale.
    refire: bool,
    /// Every lane's bodies before and after the step, lane-major (`[lane · bodies + b]`), and one
    /// lane's rewards, for the game's scalar code. All lanes are copied out before the game reads
    /// any: a body read back right after its copy (x and y in one 8-byte load from two 4-byte
    /// stores) waits for the stores to complete, 10–15% of a 1v1 step on 2 threads.
    before_lanes: Vec<Body>,
    after_lanes: Vec<Body>,
    lane_rewards: Vec<f32>,
    /// One lane's bodies: its start, a trajectory point, its final state.
    one_lane: Vec<Body>,
    results: Vec<(usize, TrialResult)>,
    /// Why a trial could not start; the batch stops.
    error: Option<Error>,
}

impl<'a, const W: usize> Batch<'a, W> {
    fn new(jobs: &'a [TrialJob<'a>], queue: &'a TaskQueue<'a>, setup: &'a SetupClock) -> Self {
        setup.time(|| Self::allocate(jobs, queue, setup))
    }

    fn allocate(jobs: &'a [TrialJob<'a>], queue: &'a TaskQueue<'a>, setup: &'a SetupClock) -> Self {
        let task = queue.task;
        let game = task.game.as_game();
        let learners = task
            .learners
            .iter()
            .map(|learner| LearnerLanes {
                // Zeroed lazily: pages of lanes that never run are never touched.
                rules: Table::zeroed(W * learner.rule_base.rules),
                inputs: vec![0.0; W * learner.features.len()],
                fired: FiredRules::for_lanes(&learner.rule_base),
                fired_next: FiredRules::for_lanes(&learner.rule_base),
                rates: [facl::episode_rates(&learner.hyper, 0); W],
                value: [0.0; W],
                noise: [0.0; W],
                episode_return: [0.0; W],
            })
            .collect();
        let body_count = game.bodies().len();
        Self {
            jobs,
            queue,
            setup,
            task,
            game,
            key: noise::seed_key(task.run().seed),
            slots: std::array::from_fn(|_| None),
            learners,
            bodies: vec![BodyLanes::default(); body_count],
            next: vec![BodyLanes::default(); body_count],
            actions: vec![0.0; W * body_count],
            rewards: vec![0.0; W * task.learners.len()],
            trial: [0; W],
            episode: [0; W],
            steps: [0; W],
            outcome: [Outcome::Running; W],
            learning: [false; W],
            idle: [true; W],
            refire: false,
            before_lanes: vec![Body::default(); W * body_count],
            after_lanes: vec![Body::default(); W * body_count],
            lane_rewards: vec![0.0; task.learners.len()],
            one_lane: vec![Body::default(); body_count],
            results: Vec::new(),
            error: None,
        }
    }

    /// Steps the trials of the queue until the queue is empty and every lane has finished, with
    /// the step compiled as `build` (AVX-512 for `WIDE_LANES`-lane batches only, AVX2 below
    /// them), which this CPU runs; the results with their job indices.
    fn run(
        mut self,
        progress: &(dyn Fn(u64) + Sync),
        build: StepBuild,
    ) -> Result<Vec<(usize, TrialResult)>> {
        debug_assert!(build.check().is_ok());
        for lane in 0..W {
            self.load(lane);
        }
        match build {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `run_timed` checked that the CPU has AVX-512 F, BW, DQ and VL.
            StepBuild::Avx512 if W == WIDE_LANES => unsafe { self.step_all_avx512(progress) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `run_timed` checked that the CPU has AVX2 (every AVX-512 CPU has it).
            StepBuild::Avx2 | StepBuild::Avx512 => unsafe { self.step_all_avx2(progress) },
            _ => self.step_all(progress),
        }
        self.results()
    }

    /// The results of a batch that has run, or why one of its trials could not start.
    fn results(self) -> Result<Vec<(usize, TrialResult)>> {
        match self.error {
            Some(error) => Err(error),
            None => Ok(self.results),
        }
    }

    /// `step_all` compiled for AVX2: every lane loop becomes one 8-wide instruction, not two
    /// 4-wide SSE ones. The same code and the same IEEE arithmetic (no fused multiply-adds), so
    /// the results are bit for bit those of `step_all`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn step_all_avx2(&mut self, progress: &(dyn Fn(u64) + Sync)) {
        self.step_all(progress);
    }

    /// `step_all` compiled for AVX-512, for `WIDE_LANES`-lane batches: every lane loop is one
    /// 16-wide instruction. As with AVX2, the same IEEE arithmetic (fused multiply-adds only
    /// where the code asks for `mul_add`, which is exactly rounded either way), so the results
    /// are bit for bit those of `step_all`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512bw,avx512dq,avx512vl")]
    unsafe fn step_all_avx512(&mut self, progress: &(dyn Fn(u64) + Sync)) {
        self.step_all(progress);
    }

    /// Steps until the queue is empty and every lane has finished.
    /// Everything a step calls is `#[inline(always)]`: a `#[target_feature]` function compiles
    /// for AVX2 only the code inlined into it.
    #[inline(always)]
    fn step_all(&mut self, progress: &(dyn Fn(u64) + Sync)) {
        while self.learning.contains(&true) {
            if std::mem::take(&mut self.refire) {
                self.fire_present();
            }
            self.act();
            self.advance();
            self.learn();
            self.end_step(progress);
        }
    }

    /// Loads the next trial of the queue into `lane`, or leaves the lane idle; a trial whose
    /// starting weights cannot be had stops the batch, and a paused one is left not started.
    fn load(&mut self, lane: usize) {
        let setup = self.setup;
        setup.time(|| self.load_untimed(lane));
    }

    fn load_untimed(&mut self, lane: usize) {
        let next = self
            .queue
            .take()
            .filter(|&job| self.error.is_none() && !self.jobs[job].pausing());
        if let Some(job) = next
            && let Err(error) = self.write_start(job, lane)
        {
            self.error = Some(error);
            self.learning = [false; W];
        }
        let Some(job) = next.filter(|_| self.error.is_none()) else {
            for state in &mut self.learners {
                let rules = state.rules.len() / W;
                state.rules.discard(lane * rules..(lane + 1) * rules);
            }
            self.learning[lane] = false;
            self.idle[lane] = true;
            // Parked at the next firing, so that it touches no more of its released table.
            self.refire = true;
            return;
        };
        self.idle[lane] = false;
        let trial = &self.jobs[job];
        self.slots[lane] = Some(Slot {
            job,
            trial,
            trajectory: None,
            episodes: Vec::with_capacity(trial.episodes.len()),
            trajectories: Vec::new(),
            diverged: None,
        });
        self.trial[lane] = trial.trial;
        self.episode[lane] = trial.episodes.start;
        self.learning[lane] = true;
        self.start_episode(lane);
    }

    /// Start state of the lane's episode and its rates; its fired rules follow in `fire_present`.
    fn start_episode(&mut self, lane: usize) {
        let (key, trial, episode) = (self.key, self.trial[lane], self.episode[lane]);
        self.game.start(
            &mut |body| jitter(key, trial, body, episode),
            &mut self.one_lane,
        );
        for (lanes, &body) in self.bodies.iter_mut().zip(&self.one_lane) {
            lanes.set_lane(lane, body);
        }
        if let Some(slot) = self.slots[lane].as_mut() {
            slot.trajectory = slot
                .trial
                .record
                .contains(&episode)
                .then(|| vec![self.one_lane.clone()]);
        }
        for (state, learner) in self.learners.iter_mut().zip(&self.task.learners) {
            state.rates[lane] = facl::episode_rates(&learner.hyper, episode);
            state.episode_return[lane] = 0.0;
        }
        self.steps[lane] = 0;
        self.outcome[lane] = Outcome::Running;
        self.refire = true;
    }

    /// Fired rules of the present state in every lane (after some lane started an episode).
    #[inline(always)]
    fn fire_present(&mut self) {
        for (l, state) in self.learners.iter_mut().enumerate() {
            observe_and_fire(
                self.task,
                self.game,
                l,
                &self.bodies,
                &self.idle,
                &mut state.inputs,
                &mut state.fired,
            );
        }
    }

    /// u and V with the current weights and the exploration noise: the actions of the step.
    #[inline(always)]
    fn act(&mut self) {
        let (actions, _) = self.actions.as_chunks_mut::<W>();
        let mut draws = [[0f32; W]; noise::GAUSSIANS_PER_BLOCK];
        for (l, (state, learner)) in self
            .learners
            .iter_mut()
            .zip(&self.task.learners)
            .enumerate()
        {
            let outputs = fuzzy::evaluate(&state.fired, &state.rules);
            let drawn = l % noise::GAUSSIANS_PER_BLOCK;
            if drawn == 0 {
                draws = exploration(
                    self.key,
                    &self.trial,
                    noise::exploration_block(l),
                    &self.episode,
                    &self.steps,
                );
            }
            let (mut value, mut noise, mut action) = ([0f32; W], [0f32; W], [0f32; W]);
            for lane in 0..W {
                value[lane] = outputs[lane].critic;
                noise[lane] = state.rates[lane].sigma * draws[drawn][lane];
                action[lane] = outputs[lane].actor + noise[lane];
            }
            (state.value, state.noise, actions[learner.body]) = (value, noise, action);
        }
    }

    /// Moves the bodies; the rewards and the outcome of each lane's transition.
    #[inline(always)]
    fn advance(&mut self) {
        games::advance_bodies(
            self.game,
            &self.task.drives,
            &self.actions,
            self.task.run().dt,
            &self.bodies,
            &mut self.next,
        );
        let count = self.one_lane.len();
        for lane in 0..W {
            let at = lane * count..(lane + 1) * count;
            games::lane_bodies(&self.bodies, lane, &mut self.before_lanes[at.clone()]);
            games::lane_bodies(&self.next, lane, &mut self.after_lanes[at]);
        }
        for lane in 0..W {
            if !self.learning[lane] {
                continue;
            }
            let at = lane * count..(lane + 1) * count;
            let (before, after) = (&self.before_lanes[at.clone()], &self.after_lanes[at]);
            self.game.rewards(before, after, &mut self.lane_rewards);
            for (l, &reward) in self.lane_rewards.iter().enumerate() {
                self.rewards[l * W + lane] = reward;
            }
            self.outcome[lane] = self.game.outcome(after);
        }
        for steps in &mut self.steps {
            *steps += 1;
        }
    }

    /// V(x_{t+1}) with the weights not yet updated, δ, then the fired rules of x_t. A lane stops
    /// at its first non-finite δ, return or action; its later learners keep their weights.
    #[inline(always)]
    fn learn(&mut self) {
        let (rewards, _) = self.rewards.as_chunks::<W>();
        let (actions, _) = self.actions.as_chunks::<W>();
        for (l, state) in self.learners.iter_mut().enumerate() {
            let learner = &self.task.learners[l];
            observe_and_fire(
                self.task,
                self.game,
                l,
                &self.next,
                &self.idle,
                &mut state.inputs,
                &mut state.fired_next,
            );
            // Only the critic's output is used; the actor sums of the inlined `evaluate` cost
            // nothing measurable (facl bench, pursuit 1v1).
            let next_value = fuzzy::evaluate(&state.fired_next, &state.rules).map(|k| k.critic);
            let (rewards, actions, learning) = (rewards[l], actions[learner.body], self.learning);
            let mut delta = [0f32; W];
            let mut steps = [Consequents::default(); W];
            let mut episode_return = state.episode_return;
            for lane in 0..W {
                // Terminal transitions do not bootstrap.
                let next = if self.outcome[lane].is_terminal() {
                    0.0
                } else {
                    next_value[lane]
                };
                delta[lane] =
                    facl::td_error(rewards[lane], learner.hyper.gamma, next, state.value[lane]);
                let step = facl::td_steps(&state.rates[lane], delta[lane], state.noise[lane]);
                steps[lane] = if learning[lane] {
                    step
                } else {
                    Consequents::default()
                };
                episode_return[lane] += rewards[lane];
            }
            state.episode_return = episode_return;
            facl::update(&state.fired, &steps, &mut state.rules);
            std::mem::swap(&mut state.fired, &mut state.fired_next);
            for lane in 0..W {
                let finite = delta[lane].is_finite()
                    && episode_return[lane].is_finite()
                    && actions[lane].is_finite();
                if learning[lane] && !finite {
                    self.learning[lane] = false;
                    if let Some(slot) = self.slots[lane].as_mut() {
                        slot.diverged = Some(Divergence {
                            learner: learner.name.clone(),
                            episode: self.episode[lane],
                            step: self.steps[lane],
                        });
                    }
                }
            }
        }
    }

    /// Takes the step; a lane at the end of an episode records it and starts the next, and a lane
    /// whose trial has ended (its last episode, or a pause) hands in its result and loads the
    /// next trial.
    fn end_step(&mut self, progress: &(dyn Fn(u64) + Sync)) {
        std::mem::swap(&mut self.bodies, &mut self.next);
        let run = self.task.run();
        for lane in 0..W {
            let Some(slot) = self.slots[lane].as_mut() else {
                continue;
            };
            let trial = slot.trial;
            if slot.diverged.is_some() {
                self.finish(lane);
                continue;
            }
            if let Some(t) = slot.trajectory.as_mut() {
                games::lane_bodies(&self.bodies, lane, &mut self.one_lane);
                t.push(self.one_lane.clone());
            }
            // As the kernel: only a terminal outcome or the step cap ends an episode.
            if !self.outcome[lane].is_terminal() && self.steps[lane] < run.max_steps {
                continue;
            }
            self.record_episode(lane);
            progress(1);
            self.episode[lane] += 1;
            if self.episode[lane] == trial.episodes.end || trial.pausing() {
                self.finish(lane);
            } else {
                self.start_episode(lane);
            }
        }
    }

    fn record_episode(&mut self, lane: usize) {
        let outcome = match self.outcome[lane] {
            ended if ended.is_terminal() => ended,
            _ => Outcome::Cap,
        };
        games::lane_bodies(&self.bodies, lane, &mut self.one_lane);
        let mut distances = Vec::new();
        self.game.distances(&self.one_lane, &mut distances);
        let record = EpisodeRecord {
            episode: self.episode[lane],
            steps: self.steps[lane],
            outcome,
            returns: self
                .learners
                .iter()
                .map(|s| s.episode_return[lane])
                .collect(),
            distances: distances.into(),
            final_bodies: self.one_lane.as_slice().into(),
        };
        let slot = self.slots[lane]
            .as_mut()
            .expect("a recording lane has a trial");
        slot.episodes.push(record);
        if let Some(steps) = slot.trajectory.take() {
            slot.trajectories.push(Trajectory {
                episode: self.episode[lane],
                steps,
            });
        }
    }

    /// Writes job `job`'s starting tables into `lane`: its start weights, or zeros (Algorithm 1).
    fn write_start(&mut self, job: usize, lane: usize) -> Result<()> {
        let initial = match self.jobs[job].initial {
            Some(start) => Some(start.weights()?),
            None => None,
        };
        for (l, state) in self.learners.iter_mut().enumerate() {
            let rules = fuzzy::lane_rules_mut::<W>(&mut state.rules, lane);
            match &initial {
                Some(initial) => rules.copy_from_slice(&initial[l].consequents()),
                None => rules.fill(Consequents::default()),
            }
        }
        Ok(())
    }

    /// Hands in the lane's result and loads the next trial.
    fn finish(&mut self, lane: usize) {
        let slot = self.slots[lane]
            .take()
            .expect("a finishing lane has a trial");
        let weights = self.setup.time(|| {
            self.learners
                .iter()
                .map(|s| LearnerWeights::from_consequents(fuzzy::lane_rules::<W>(&s.rules, lane)))
                .collect()
        });
        self.results.push((
            slot.job,
            TrialResult {
                trial: slot.trial.trial,
                episodes: slot.episodes,
                weights,
                trajectories: slot.trajectories,
                diverged: slot.diverged,
            },
        ));
        self.load(lane);
    }
}

/// The start jitter of `body` in one trial's episode: two uniform draws in [−1, 1).
pub(crate) fn jitter(key: [u32; 2], trial: u32, body: usize, episode: u32) -> [f32; 2] {
    let block = noise::stream_block(key, trial, body as u32, episode, noise::JITTER_STEP);
    [
        noise::symmetric_unit(block[0]),
        noise::symmetric_unit(block[1]),
    ]
}

/// Exploration block `block` of each lane's step (one trial, episode and step per lane): four
/// draws per lane, the draws of learners 4·block to 4·block + 3 (`noise::exploration_block`).
#[inline(always)]
fn exploration<const W: usize>(
    key: [u32; 2],
    trial: &[u32; W],
    block: u32,
    episode: &[u32; W],
    step: &[u32; W],
) -> [[f32; W]; noise::GAUSSIANS_PER_BLOCK] {
    let mut draws = [[0f32; W]; noise::GAUSSIANS_PER_BLOCK];
    for lane in 0..W {
        let words = noise::stream_block(key, trial[lane], block, episode[lane], step[lane]);
        for (draw, z) in draws.iter_mut().zip(noise::gaussians(words)) {
            draw[lane] = z;
        }
    }
    draws
}

/// Observation of learner `l` from `bodies` into its input buffer, then its fired rules; those
/// of `idle` lanes are parked on rule 0.
#[inline(always)]
fn observe_and_fire<const W: usize>(
    task: &Task,
    game: &dyn Game,
    l: usize,
    bodies: &[BodyLanes<W>],
    idle: &[bool; W],
    inputs: &mut [f32],
    fired: &mut FiredRules<W>,
) {
    let learner = &task.learners[l];
    let (features, _) = inputs.as_chunks_mut::<W>();
    for (x, &feature) in features.iter_mut().zip(&learner.features) {
        *x = games::observe(feature, learner.body, bodies, game.landmarks());
    }
    fuzzy::fire(&learner.rule_base, inputs, fired);
    if idle.contains(&true) {
        park_idle(idle, fired);
    }
}

/// Points the fired rules of the `idle` lanes at rules 0 and 1, corner by corner, so that
/// adjacent corners still fire adjacent rules (`FiredRules::adjacent_pairs`).
fn park_idle<const W: usize>(idle: &[bool; W], fired: &mut FiredRules<W>) {
    let (index, _) = fired.index.as_chunks_mut::<W>();
    for (corner, rules) in index.iter_mut().enumerate() {
        for (rule, &idle) in rules.iter_mut().zip(idle) {
            if idle {
                *rule = (corner % 2) as u32;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batch_width_fills_its_lanes() {
        let trials = [1, 2, 3, 4, 5, 8, 10, 12, 16, 17, 32, 1000];
        let widths =
            |wide| -> Vec<usize> { trials.iter().map(|&t| batch_width(t, wide)).collect() };
        assert_eq!(widths(false), [1, 2, 4, 4, 8, 8, 4, 4, 8, 8, 8, 8]);
        assert_eq!(widths(true), [1, 2, 4, 4, 8, 8, 4, 4, 16, 8, 16, 16]);
    }

    /// 16-, 8- and 1-lane batches train every trial bit for bit as a 1-lane batch of the
    /// baseline build does, with the step compiled as each build this CPU runs (on an AVX-512
    /// CPU the 16-lane batch runs `step_all_avx512`).
    #[test]
    fn every_width_and_build_trains_as_one_baseline_lane() {
        let task = Task::load(&crate::shipped_config("pursuit_1v1.toml")).unwrap();
        let mut spec = task.spec.clone();
        spec.run.episodes = 30;
        let task = Task::from_spec(&task.file, spec).unwrap();
        let jobs: Vec<TrialJob> = (0..20).map(|t| TrialJob::new(&task, t)).collect();
        let queue = || TaskQueue {
            task: &task,
            order: (0..jobs.len()).collect(),
            next: AtomicUsize::new(0),
        };
        let setup = SetupClock::default();
        let sorted = |mut results: Vec<(usize, TrialResult)>| {
            results.sort_by_key(|r| r.0);
            results
        };
        let reference = sorted(
            Batch::<1>::new(&jobs, &queue(), &setup)
                .run(&|_| {}, StepBuild::Baseline)
                .unwrap(),
        );
        assert_eq!(reference.len(), 20);
        for build in StepBuild::available() {
            let (q16, q8, q1) = (queue(), queue(), queue());
            let widths = [
                (
                    WIDE_LANES,
                    Batch::<WIDE_LANES>::new(&jobs, &q16, &setup).run(&|_| {}, build),
                ),
                (
                    LANES,
                    Batch::<LANES>::new(&jobs, &q8, &setup).run(&|_| {}, build),
                ),
                (1, Batch::<1>::new(&jobs, &q1, &setup).run(&|_| {}, build)),
            ];
            for (width, results) in widths {
                assert!(
                    sorted(results.unwrap()) == reference,
                    "{width}-lane batches of the {} build",
                    build.name()
                );
            }
        }
    }
}
