//! Differential games on the plane (paper §4): bodies with unicycle kinematics (eq. 33), the
//! observation features learners see, and the `Game` trait each game implements.
//!
//! A game owns only its science: who the bodies are, where they start, how scripted bodies steer,
//! the rewards and the end of an episode, and what its reports show (its outcomes, default curve,
//! runner, capture point and zones). Integration, observation, learning and reporting are shared,
//! so a new game is a new module here, a shader in `shaders/games/`, its line in `registry`
//! (`games!`) and a config.
//! The shared parts have their own files (`body`, `kinematics`, `observation`, `outcome`), each
//! mirrored function for function by its WGSL twin in `shaders/games/`; each game's module by its
//! shader.

mod body;
pub mod chauffeur;
mod kinematics;
pub mod lake;
mod observation;
mod outcome;
pub mod pursuit;
pub mod registry;
pub mod territory;

use crate::error::KeyError;

pub use body::{
    ActionMode, Body, BodyLanes, BodySpec, Drive, Landmark, Role, Zone, distance, jittered_start,
    lane_bodies, length, line_of_sight, start_facing, wrap_angle,
};
pub use chauffeur::Chauffeur;
pub use kinematics::{advance_bodies, advance_heading, advance_toward, advance_turn_rate};
pub use lake::Lake;
pub use observation::{Feature, Reference, observe};
pub use outcome::{DefaultCurve, Outcome};
pub use pursuit::Pursuit;
pub use territory::Territory;

/// A game's numeric parameters for its shader: named blocks of f32, in order. The kernel's
/// generated header names each block's first word `PREFIX_NAME` (what `game_param` adds to),
/// so a game's WGSL reads `game_param(PURSUIT_CAPTURE_RADIUS)` and keeps no offsets by hand.
#[derive(Clone, Debug, PartialEq)]
pub struct GpuParams {
    prefix: &'static str,
    /// Each block's name and first word.
    blocks: Vec<(&'static str, usize)>,
    values: Vec<f32>,
}

impl GpuParams {
    /// No blocks yet; their constants will be named `prefix_…`.
    pub fn new(prefix: &'static str) -> Self {
        Self {
            prefix,
            blocks: Vec::new(),
            values: Vec::new(),
        }
    }

    /// Appends the block `name` of `values`.
    pub fn with(mut self, name: &'static str, values: impl IntoIterator<Item = f32>) -> Self {
        self.blocks.push((name, self.values.len()));
        self.values.extend(values);
        self
    }

    /// Every block's values, one after another: the words the shader's `game_param(i)` reads.
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    /// The WGSL constants of the blocks' first words.
    pub fn wgsl_offsets(&self) -> String {
        self.blocks
            .iter()
            .map(|(name, at)| format!("const {}_{name}: u32 = {at}u;\n", self.prefix))
            .collect()
    }
}

/// The science of one game. Bodies are indexed in `bodies()` order everywhere.
pub trait Game: Send + Sync {
    /// Every body of the game, in the order that every body index means: name, speed and role of
    /// each, learners and scripted bodies alike.
    fn bodies(&self) -> &[BodySpec];

    /// The task in words, for the titles of figures: `pursuit–evasion, 1 evader against 3
    /// pursuers`.
    fn describe(&self) -> String;

    /// Fixed points that observation features may measure against (`Reference::Landmark` indexes
    /// these); none by default.
    fn landmarks(&self) -> &[Landmark] {
        &[]
    }

    /// Start state of an episode. `jitter(body)` gives two uniform draws in [−1, 1) from the
    /// trial's stream for that body and episode.
    fn start(&self, jitter: &mut dyn FnMut(usize) -> [f32; 2], bodies: &mut [Body]);

    /// Checks the game's own parameters; the key is relative to the `[game]` table.
    fn validate(&self) -> Result<(), KeyError>;

    /// Rewards of the learners (learner index = rank among the learner bodies) for `before → after`.
    fn rewards(&self, before: &[Body], after: &[Body], rewards: &mut [f32]);

    /// Where the game moves its `Role::Scripted` body `body` in one step of `dt` from `before`
    /// (every body at the start of the step). Only a game that declares such a body is asked;
    /// the default, for the others, leaves the body where it is.
    fn steer(&self, body: usize, before: &[Body], _dt: f32) -> Body {
        before[body]
    }

    /// `Running` or how the episode has just ended (the step cap is the engine's business).
    fn outcome(&self, bodies: &[Body]) -> Outcome;

    /// The outcomes an episode can end in, `Cap` included, in report order; the first is the
    /// one a sweep optimises by default.
    fn outcomes(&self) -> &'static [Outcome];

    /// The learning curve reports judge learning by (the curve the transfer metrics are computed
    /// on) unless `metrics.curve` names another.
    fn default_curve(&self) -> DefaultCurve;

    /// The body plotted and measured as the one being chased (the others chase it).
    fn runner(&self) -> usize;

    /// The outcome the runner plays for (an escape, reaching the territory): the goal of its
    /// straight-line references (`controls::straight_lines`).
    fn runner_goal(&self) -> Outcome;

    /// Where rational play ends in a capture of the runner (jitter ignored), for the capture
    /// distance row of reports and the plots' marker; `None` when the game has no such point.
    fn capture_point(&self) -> Option<[f64; 2]> {
        None
    }

    /// How `capture_point` is found, in words, for a report's definition of the capture
    /// distance.
    fn capture_point_rule(&self) -> &'static str {
        ""
    }

    /// Discs of the arena drawn in trajectory plots.
    fn zones(&self) -> Vec<Zone> {
        Vec::new()
    }

    /// Names of the distances recorded at the end of each episode.
    fn distance_names(&self) -> Vec<String>;

    /// The distances named by `distance_names`, in that order.
    fn distances(&self, bodies: &[Body], out: &mut Vec<f32>);

    /// The game's WGSL twin (`start`, `steer`, `rewards`, `outcome`, `distances`), composed into the GPU
    /// kernel after `shaders/games/{body,observation,kinematics}.wgsl`.
    fn wgsl(&self) -> &'static str;

    /// The numeric parameters the shader reads with `game_param(i)`, as named blocks. Body
    /// speeds, drives and landmarks are the engine's business and not repeated here.
    fn gpu_params(&self) -> GpuParams;
}

/// Body `me`'s `features` at the game's start without jitter: where the experiment report holds
/// the inputs its control surfaces do not sweep.
pub fn start_observation(game: &dyn Game, me: usize, features: &[Feature]) -> Vec<f32> {
    let mut bodies = vec![Body::default(); game.bodies().len()];
    game.start(&mut |_| [0.0, 0.0], &mut bodies);
    let lanes: Vec<BodyLanes<1>> = bodies
        .iter()
        .map(|&body| {
            let mut lane = BodyLanes::default();
            lane.set_lane(0, body);
            lane
        })
        .collect();
    features
        .iter()
        .map(|&feature| observe::<1>(feature, me, &lanes, game.landmarks())[0])
        .collect()
}
