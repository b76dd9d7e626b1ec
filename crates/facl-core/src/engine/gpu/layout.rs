//! The kernel's shape and buffer layouts, and the WGSL it is composed from.
//!
//! Everything the kernel indexes by (sizes, word offsets into the parameter, state and record
//! buffers) and every code host and kernel exchange (drives, features, targets, trial statuses,
//! outcomes) is defined here once and emitted as WGSL constants in a header that precedes the
//! shader files, so the host and the kernel cannot disagree on a layout or a code.

use std::fmt::Write;

use crate::config::Task;
use crate::engine::TrialJob;
use crate::fuzzy::MAX_INPUTS;
use crate::games::{Drive, Feature, Outcome, Reference};
use crate::noise;

use super::buffers::{
    self, Binding, DriveLayout, InputLayout, LearnerLayout, LearnerParams, RecordHeader,
    StateHeader, TrialHeader, WEIGHT_BINDINGS, kernel_block,
};
use super::unroll::unroll_counted_loops;

/// The shader files in composition order; the game's own shader follows them.
const SHADERS: [&str; 7] = [
    include_str!("../../../shaders/math.wgsl"),
    include_str!("../../../shaders/noise.wgsl"),
    include_str!("../../../shaders/fuzzy.wgsl"),
    include_str!("../../../shaders/facl.wgsl"),
    include_str!("../../../shaders/games/body.wgsl"),
    include_str!("../../../shaders/games/observation.wgsl"),
    include_str!("../../../shaders/games/kinematics.wgsl"),
];
const KERNEL: &str = include_str!("../../../shaders/trials.wgsl");
/// How a trial's fired rules are spread over invocations (`KernelLayout`).
const RULE_LANES: &str = include_str!("../../../shaders/layouts/rule_lanes.wgsl");
const TRIAL_PER_INVOCATION: &str =
    include_str!("../../../shaders/layouts/trial_per_invocation.wgsl");
/// How the rule lanes sum over a trial: a tree in workgroup memory, or shuffles in a subgroup.
const SUMS_WORKGROUP: &str = include_str!("../../../shaders/layouts/sums/workgroup.wgsl");
const SUMS_SUBGROUP: &str = include_str!("../../../shaders/layouts/sums/subgroup.wgsl");
/// The weight bindings and accessors: one binding, or split over four.
const WEIGHTS_SINGLE: &str = include_str!("../../../shaders/weights/single.wgsl");
const WEIGHTS_SPLIT: &str = include_str!("../../../shaders/weights/split.wgsl");

/// Steps between the kernel's episode bookkeeping (see `shaders/trials.wgsl`): a trial whose
/// episode ends waits for the burst's end, so short bursts waste little; the bookkeeping runs
/// once per burst, so long bursts cost little. Measured on lavapipe (docs/performance.md).
pub const STEPS_PER_BURST: u32 = 32;
/// Defines the codes as Rust constants and lists them, by name, for the header.
macro_rules! kernel_codes {
    ($($name:ident = $value:literal),+ $(,)?) => {
        $(pub(super) const $name: u32 = $value;)+
        const CODES: &[(&str, u32)] = &[$((stringify!($name), $name)),+];
    };
}

// Drive kinds, feature kinds and target kinds of the structure; trial statuses of the state.
kernel_codes! {
    DRIVE_TURN_RATE = 0,
    DRIVE_HEADING = 1,
    DRIVE_PURE_PURSUIT = 2,
    DRIVE_SCRIPTED = 3,
    FEATURE_DX = 0,
    FEATURE_DY = 1,
    FEATURE_DISTANCE = 2,
    FEATURE_BEARING = 3,
    FEATURE_HEADING = 4,
    FEATURE_RELATIVE_BEARING = 5,
    FEATURE_ASPECT = 6,
    REFERENCE_BODY = 0,
    REFERENCE_LANDMARK = 1,
    STATUS_RUNNING = 0,
    STATUS_FINISHED = 1,
    STATUS_DIVERGED = 2,
}

/// How the kernel spreads a trial over invocations (`shaders/layouts/*.wgsl`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KernelLayout {
    /// This many lanes per trial (a power of two from 2 to the fired rules 2^n), each firing,
    /// summing and updating every L-th fired rule; u and V summed over them in shared memory,
    /// the trial's shared work done once, by its lead lane.
    RuleLanes(usize),
    /// One invocation steps its whole trial, looping over the fired rules.
    TrialPerInvocation,
}

impl KernelLayout {
    /// The layout with `lanes` lanes per trial (1: one invocation per trial).
    pub fn with_lanes(lanes: usize) -> Self {
        match lanes {
            0 | 1 => Self::TrialPerInvocation,
            lanes => Self::RuleLanes(lanes),
        }
    }

    /// Every layout for controllers firing at most `fired_rules` rules: 1, 2, 4, … `fired_rules`
    /// lanes per trial.
    pub fn all(fired_rules: usize) -> Vec<Self> {
        (0..=fired_rules.trailing_zeros())
            .map(|k| Self::with_lanes(1 << k))
            .collect()
    }

    /// Invocations one trial occupies.
    pub fn lanes_per_trial(self) -> usize {
        match self {
            Self::RuleLanes(lanes) => lanes,
            Self::TrialPerInvocation => 1,
        }
    }

    /// The layout's shader (`LaneRules`, `fire_lane`, `lane_sum`, `sum_lanes`, `lanes_in_order`,
    /// `share_memberships`, `share_updates`, `update_fired_rules`, `await_weight_updates`,
    /// `leaves_early`); the rule lanes with their sums, by subgroups when `subgroup_cluster` is
    /// set (`Variant::subgroup_cluster`; the header declares it as `SUBGROUP_CLUSTER`).
    pub fn wgsl(self, subgroup_cluster: Option<usize>) -> String {
        match (self, subgroup_cluster) {
            (Self::TrialPerInvocation, _) => TRIAL_PER_INVOCATION.into(),
            (Self::RuleLanes(_), None) => format!("{RULE_LANES}\n{SUMS_WORKGROUP}"),
            (Self::RuleLanes(_), Some(_)) => format!("{RULE_LANES}\n{SUMS_SUBGROUP}"),
        }
    }

    /// A name for files and tables: `trial_per_invocation`, `rule_lanes_8`.
    pub fn name(self) -> String {
        match self {
            Self::RuleLanes(lanes) => format!("rule_lanes_{lanes}"),
            Self::TrialPerInvocation => "trial_per_invocation".into(),
        }
    }
}

/// How one kernel of a shape is compiled: its layout and packing, its weight accessors, and
/// whether any of its trials records trajectories (without, the per-step trajectory writes are
/// compiled out; a SIMD software adapter would otherwise execute them, masked, every step).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variant {
    /// How a trial's step is spread over lanes.
    pub layout: KernelLayout,
    /// Trials one workgroup steps.
    pub trials_per_group: usize,
    /// Weights split over four bindings (`shaders/weights/split.wgsl`).
    pub split_weights: bool,
    /// Whether any trial of the kernel records trajectories.
    pub trajectories: bool,
    /// The rule lanes sum in clusters of this many lanes by subgroup shuffles
    /// (`shaders/layouts/sums/subgroup.wgsl`: L or the adapter's smallest subgroup, whichever is
    /// smaller); `None`: by a tree in workgroup memory (`sums/workgroup.wgsl`), the only way
    /// with one lane per trial or without subgroup operations.
    pub subgroup_cluster: Option<usize>,
}

impl Variant {
    /// The subgroup cluster of `layout` on a device whose smallest subgroup is `subgroup_size`
    /// (`None`: it has no subgroup operations, or the engine is not to use them).
    pub fn subgroup_cluster(layout: KernelLayout, subgroup_size: Option<usize>) -> Option<usize> {
        match layout {
            KernelLayout::RuleLanes(lanes) => subgroup_size.map(|size| lanes.min(size)),
            KernelLayout::TrialPerInvocation => None,
        }
    }

    /// Weight bindings the kernel declares: 1, or `WEIGHT_BINDINGS` when split.
    pub fn weight_bindings(self) -> u64 {
        if self.split_weights {
            WEIGHT_BINDINGS
        } else {
            1
        }
    }

    /// The kernel's bindings, as its header declares them.
    pub fn bindings(self) -> Vec<Binding> {
        buffers::bindings(self.weight_bindings())
    }
}

kernel_block! {
    /// The task's structure: the words of the kernel's constant `STRUCTURE`.
    pub struct StructureLayout of shape: Shape,
        prefix "LAYOUT", stride "STRUCTURE_WORDS" {
        after 0;
        /// A `DriveLayout` per body.
        drives: DriveLayout::WORDS * shape.bodies,
        /// A `LearnerLayout` per learner.
        learners: LearnerLayout::WORDS * shape.learners,
    }
}

kernel_block! {
    /// A trial's parameter block: its `TrialHeader`, then the sections below.
    pub struct ParamsLayout of shape: Shape,
        prefix "P", stride "TRIAL_PARAM_STRIDE" {
        after TrialHeader::WORDS;
        /// Each body's speed and turn-rate limit.
        bodies: 2 * shape.bodies,
        /// Each landmark's (x, y); one unused slot where the game has none.
        landmarks: 2 * shape.landmark_slots(),
        /// A `LearnerParams` per learner.
        learners: LearnerParams::WORDS * shape.learners,
        /// The game's parameters (`GpuParams`).
        game: shape.game_params,
    }
}

kernel_block! {
    /// A trial's state: its `StateHeader`, then the sections below.
    pub struct StateLayout of shape: Shape,
        prefix "S", stride "STATE_STRIDE" {
        after StateHeader::WORDS;
        /// Each body's (x, y, heading).
        bodies: 3 * shape.bodies,
        /// Each learner's return so far in the episode.
        returns: shape.learners,
    }
}

kernel_block! {
    /// An episode record: its `RecordHeader`, then the sections below.
    pub struct RecordLayout of shape: Shape,
        prefix "R", stride "RECORD_STRIDE" {
        after RecordHeader::WORDS;
        /// Each learner's return.
        returns: shape.learners,
        /// The game's distances at the episode's end.
        distances: shape.distances,
        /// Each body's final (x, y, heading).
        bodies: 3 * shape.bodies,
    }
}

/// What a compiled kernel depends on. Jobs whose tasks give equal shapes share one kernel and
/// one set of buffers; any numeric value (speeds, ranges, rates, rewards) may differ per trial.
#[derive(Clone, Debug, PartialEq)]
pub struct Shape {
    game_wgsl: &'static str,
    /// Words of the game's parameters, and the WGSL constants naming their blocks.
    game_params: usize,
    game_param_offsets: String,
    distances: usize,
    landmarks: usize,
    /// The structural words (the header's `STRUCTURE`): drives per body, then per learner its
    /// inputs and rule grid.
    structure: Vec<u32>,
    /// Bodies of the game.
    pub bodies: usize,
    /// Learners of the task.
    pub learners: usize,
    /// Rules of each learner's controllers.
    pub rules: Vec<usize>,
    /// Fired rules of the largest controller.
    pub fired_rules: usize,
}

impl Shape {
    /// The shape of `task`: what its kernel is compiled for.
    pub fn of(task: &Task) -> Self {
        let game = task.game.as_game();
        let mut structure = Vec::new();
        for drive in &task.drives {
            let (kind, target) = match *drive {
                Drive::TurnRate { .. } => (DRIVE_TURN_RATE, 0),
                Drive::Heading => (DRIVE_HEADING, 0),
                Drive::PurePursuit { target } => (DRIVE_PURE_PURSUIT, target as u32),
                Drive::Scripted => (DRIVE_SCRIPTED, 0),
            };
            structure.extend_from_slice(DriveLayout { kind, target }.words());
        }
        let mut weight_offset = 0u32;
        for learner in &task.learners {
            let rb = &learner.rule_base;
            let inputs = std::array::from_fn(|i| {
                match (rb.inputs.get(i), learner.features.get(i)) {
                    (Some(input), Some(&feature)) => {
                        let (feature, target) = feature_code(feature);
                        let (target_kind, target) = reference_code(target);
                        InputLayout {
                            mfs: input.mfs,
                            stride: rb.strides[i],
                            feature,
                            target_kind,
                            target,
                            periodic: u32::from(input.periodic),
                        }
                    }
                    // An unused input: a grid of two MFs, never fired.
                    _ => InputLayout {
                        mfs: 2,
                        ..InputLayout::default()
                    },
                }
            });
            let layout = LearnerLayout {
                body: learner.body as u32,
                input_count: rb.inputs.len() as u32,
                weight_offset,
                inputs,
            };
            structure.extend_from_slice(layout.words());
            weight_offset += 2 * rb.rules as u32;
        }
        let fired_rules = task
            .learners
            .iter()
            .map(|l| l.rule_base.fired_count())
            .max()
            .unwrap_or(1);
        Self {
            game_wgsl: game.wgsl(),
            game_params: game.gpu_params().values().len(),
            game_param_offsets: game.gpu_params().wgsl_offsets(),
            distances: game.distance_names().len(),
            landmarks: game.landmarks().len(),
            structure,
            bodies: game.bodies().len(),
            learners: task.learners.len(),
            rules: task.learners.iter().map(|l| l.rule_base.rules).collect(),
            fired_rules,
        }
    }

    /// f32 words of one trial's weights: actor and critic of every rule of every learner.
    pub fn trial_weight_words(&self) -> u64 {
        self.rules.iter().map(|&r| 2 * r as u64).sum()
    }

    /// Word offset of learner `l`'s weights inside a trial's: (actor, critic) of each rule.
    pub fn weight_offset(&self, l: usize) -> usize {
        self.rules[..l].iter().map(|&r| 2 * r).sum()
    }

    fn landmark_slots(&self) -> usize {
        self.landmarks.max(1)
    }

    /// Where the sections of a trial's parameter block lie.
    pub fn params_layout(&self) -> ParamsLayout {
        ParamsLayout::of(self)
    }

    /// Where the sections of a trial's state lie.
    pub fn state_layout(&self) -> StateLayout {
        StateLayout::of(self)
    }

    /// Where the sections of an episode record lie.
    pub fn record_layout(&self) -> RecordLayout {
        RecordLayout::of(self)
    }

    /// An upper bound on the loop iterations one invocation runs per step in `layout` (loops
    /// over a constant number of inputs, bodies or learners are written out by the composer,
    /// `unroll.rs`, and not counted, but are bounded here all the same): the firing, summing and update
    /// loops over the fired rules of each learner, or the shared-memory reductions.
    pub fn loop_iterations_per_step(&self, layout: KernelLayout) -> u64 {
        let lanes = layout.lanes_per_trial();
        // Firing and summing twice, updating once, over the lane's rules; two reductions.
        let per_learner =
            3 * self.fired_rules.div_ceil(lanes) + 2 * lanes.trailing_zeros() as usize;
        (self.learners * (per_learner + 4 * MAX_INPUTS) + 4 * self.bodies + 2) as u64
    }

    /// f32 words of one episode's trajectory of at most `max_steps` steps: (x, y, heading) per
    /// body, start included.
    pub fn trajectory_stride(&self, max_steps: u32) -> usize {
        (max_steps as usize + 1) * 3 * self.bodies
    }

    /// The constants of this shape that the kernel's loops count to, which the composer writes
    /// out (`unroll.rs`).
    fn loop_bounds(&self) -> [(&'static str, usize); 5] {
        [
            ("INPUTS", self.fired_rules.trailing_zeros() as usize),
            ("BODIES", self.bodies),
            ("LEARNERS", self.learners),
            ("LANDMARK_SLOTS", self.landmark_slots()),
            ("DISTANCES", self.distances),
        ]
    }

    /// The WGSL constants of this shape and kernel variant.
    fn header(&self, variant: Variant) -> String {
        let Variant {
            layout,
            trials_per_group,
            ..
        } = variant;
        let lanes_per_trial = layout.lanes_per_trial();
        let consts = [
            ("WORKGROUP_SIZE", trials_per_group * lanes_per_trial),
            ("LANES_PER_TRIAL", lanes_per_trial),
            ("TRIALS_PER_GROUP", trials_per_group),
            ("FIRED_RULES", self.fired_rules),
            ("STEPS_PER_BURST", STEPS_PER_BURST as usize),
            ("TRIAL_WEIGHT_WORDS", self.trial_weight_words() as usize),
        ]
        .into_iter()
        .chain(self.loop_bounds());
        let mut header =
            String::from("// Generated by src/engine/gpu/layout.rs for one task shape.\n");
        // naga 30 takes the subgroup functions without WGSL's `enable subgroups;`, which it
        // does not parse yet (wgpu's SUBGROUP feature enables them); Tint needs the directive,
        // which `tests/tint.rs` adds (`SUBGROUPS_DIRECTIVE`).
        if let Some(cluster) = variant.subgroup_cluster {
            writeln!(header, "const SUBGROUP_CLUSTER: u32 = {cluster}u;")
                .expect("writing to a String");
        }
        for (name, value) in consts {
            writeln!(header, "const {name}: u32 = {value}u;").expect("writing to a String");
        }
        header.push_str(&buffers::wgsl(variant.weight_bindings()));
        let structure = StructureLayout::of(self);
        debug_assert_eq!(structure.words, self.structure.len());
        for block in [
            structure.wgsl(),
            self.params_layout().wgsl(),
            self.state_layout().wgsl(),
            self.record_layout().wgsl(),
        ] {
            header.push_str(&block);
        }
        header.push_str(&self.game_param_offsets);
        header.push_str(&codes_wgsl());
        // The structure is a constant, not a buffer: the shader compiler then folds every
        // branch on a drive or a feature kind and every loop bound and stride. A software
        // adapter, which cannot know that such a branch is uniform, otherwise runs all its arms.
        writeln!(header, "const TRAJECTORIES = {};", variant.trajectories)
            .expect("writing to a String");
        let words: Vec<String> = self.structure.iter().map(|w| format!("{w}u")).collect();
        writeln!(
            header,
            "const STRUCTURE = array<u32, STRUCTURE_WORDS>({});",
            words.join(", ")
        )
        .expect("writing to a String");
        header
    }

    /// The whole kernel: header, the shared shader files, the game's shader, the kernel, its
    /// layout (with the rule lanes' sums) and the weight accessors (split over four bindings
    /// when `split_weights`).
    pub fn kernel_source(&self, variant: Variant) -> String {
        let mut source = self.header(variant);
        let weights = if variant.split_weights {
            WEIGHTS_SPLIT
        } else {
            WEIGHTS_SINGLE
        };
        let layout = variant.layout.wgsl(variant.subgroup_cluster);
        for part in SHADERS
            .iter()
            .chain([&self.game_wgsl, &KERNEL, &layout.as_str(), &weights])
        {
            source.push('\n');
            source.push_str(part);
        }
        let mut bounds = self.loop_bounds().to_vec();
        bounds.push(("MAX_INPUTS", MAX_INPUTS));
        unroll_counted_loops(&source, &bounds)
    }

    /// The parameter buffer of a batch: one block per trial, then the lists of
    /// recorded episodes. `trajectory_slots[k]` is trial k's slot (`u32::MAX`: none).
    pub fn params(&self, jobs: &[&TrialJob], trajectory_slots: &[u32]) -> Vec<u32> {
        let stride = self.params_layout().words;
        let blocks_end = jobs.len() * stride;
        let mut words = Vec::with_capacity(blocks_end);
        let mut lists = Vec::new();
        for (job, &slot) in jobs.iter().zip(trajectory_slots) {
            let task = job.task;
            let run = task.run();
            let game = task.game.as_game();
            let key = noise::seed_key(run.seed);
            let list_start = (blocks_end + lists.len()) as u32;
            lists.extend_from_slice(job.record);
            let mut block = TrialHeader {
                trial: job.trial,
                seed: key,
                max_steps: run.max_steps,
                episodes: job.episodes.end,
                dt: run.dt,
                record_list: list_start,
                record_count: job.record.len() as u32,
                trajectory_slot: slot,
            }
            .words()
            .to_vec();
            for (spec, drive) in game.bodies().iter().zip(&task.drives) {
                let limit = match *drive {
                    // f32::MAX rather than infinity: a clamp to it is the same for finite actions.
                    Drive::TurnRate { max_turn_rate } => max_turn_rate.min(f32::MAX),
                    _ => 0.0,
                };
                block.extend([spec.speed.to_bits(), limit.to_bits()]);
            }
            for k in 0..self.landmark_slots() {
                let point = game.landmarks().get(k).map_or([0.0, 0.0], |l| [l.x, l.y]);
                block.extend(point.map(f32::to_bits));
            }
            for learner in &task.learners {
                let grids = &learner.rule_base.inputs;
                let params = LearnerParams {
                    hyper: learner.hyper,
                    ranges: std::array::from_fn(|i| {
                        grids.get(i).map_or([0.0, 1.0], |g| [g.lo, g.hi])
                    }),
                };
                block.extend_from_slice(params.words());
            }
            block.extend(game.gpu_params().values().iter().map(|v| v.to_bits()));
            debug_assert_eq!(block.len(), stride);
            words.extend(block);
        }
        words.extend(lists);
        words
    }
}

/// The codes' constants, the outcomes' (`OUTCOME_ESCAPE`, …) and the kernel's `is_terminal`,
/// all from their Rust definitions.
fn codes_wgsl() -> String {
    let mut wgsl = String::new();
    for (name, value) in CODES {
        writeln!(wgsl, "const {name}: u32 = {value}u;").expect("writing to a String");
    }
    let outcome_const = |o: Outcome| format!("OUTCOME_{}", o.name().to_uppercase());
    for outcome in Outcome::ALL {
        let (name, code) = (outcome_const(outcome), outcome.code());
        writeln!(wgsl, "const {name}: u32 = {code}u;").expect("writing to a String");
    }
    let terminal: Vec<String> = Outcome::ALL
        .into_iter()
        .filter(|o| o.is_terminal())
        .map(|o| format!("outcome == {}", outcome_const(o)))
        .collect();
    writeln!(
        wgsl,
        "fn is_terminal(outcome: u32) -> bool {{\n    return {};\n}}",
        terminal.join(" || ")
    )
    .expect("writing to a String");
    wgsl
}

fn feature_code(feature: Feature) -> (u32, Reference) {
    match feature {
        Feature::Dx(t) => (FEATURE_DX, t),
        Feature::Dy(t) => (FEATURE_DY, t),
        Feature::Distance(t) => (FEATURE_DISTANCE, t),
        Feature::Bearing(t) => (FEATURE_BEARING, t),
        Feature::Heading => (FEATURE_HEADING, Reference::Body(0)),
        Feature::RelativeBearing(t) => (FEATURE_RELATIVE_BEARING, t),
        Feature::Aspect(b) => (FEATURE_ASPECT, Reference::Body(b)),
    }
}

fn reference_code(reference: Reference) -> (u32, u32) {
    match reference {
        Reference::Body(b) => (REFERENCE_BODY, b as u32),
        Reference::Landmark(l) => (REFERENCE_LANDMARK, l as u32),
    }
}
