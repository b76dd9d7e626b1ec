//! Differential games on the plane (paper §4): bodies with unicycle kinematics (eq. 33), the
//! observation features learners see, and the `Game` trait each game implements.
//!
//! A game owns only its science: who the bodies are, where they start, how scripted bodies steer,
//! the rewards and the end of an episode, and what its reports show (its outcomes, default curve,
//! runner, capture point and zones). Integration, observation, learning and reporting are shared,
//! so a new game is a new module here, a shader in `shaders/games/`, its line in `registry`
//! (`games!`) and a config.
//! Mirrored function for function by `shaders/games/common.wgsl` and the per-game shaders.

pub mod pursuit;
pub mod registry;
pub mod territory;

use serde::{Deserialize, Serialize};

use crate::error::KeyError;
use crate::math;

pub use pursuit::Pursuit;
pub use territory::Territory;

/// Position and heading of one body. Headings are wrapped to [−π, π].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Body {
    pub x: f32,
    pub y: f32,
    pub heading: f32,
}

/// One body in each of `W` lanes (trials stepped together by the CPU engine), one array per
/// coordinate so that a loop over the lanes is a SIMD operation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyLanes<const W: usize> {
    pub x: [f32; W],
    pub y: [f32; W],
    pub heading: [f32; W],
}

impl<const W: usize> Default for BodyLanes<W> {
    fn default() -> Self {
        Self {
            x: [0.0; W],
            y: [0.0; W],
            heading: [0.0; W],
        }
    }
}

impl<const W: usize> BodyLanes<W> {
    #[inline]
    pub fn lane(&self, l: usize) -> Body {
        Body {
            x: self.x[l],
            y: self.y[l],
            heading: self.heading[l],
        }
    }

    #[inline]
    pub fn set_lane(&mut self, l: usize, body: Body) {
        self.x[l] = body.x;
        self.y[l] = body.y;
        self.heading[l] = body.heading;
    }

    /// Applies `step(lane, body)` to the body of every lane: a scalar step as one SIMD loop.
    #[inline(always)]
    fn each_lane(&mut self, step: impl Fn(usize, &mut Body)) {
        for l in 0..W {
            let mut body = self.lane(l);
            step(l, &mut body);
            self.set_lane(l, body);
        }
    }
}

/// The bodies of one lane out of `lanes`, into `out`.
pub fn lane_bodies<const W: usize>(lanes: &[BodyLanes<W>], l: usize, out: &mut [Body]) {
    for (body, lane) in out.iter_mut().zip(lanes) {
        *body = lane.lane(l);
    }
}

/// How an actor's output drives its body.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionMode {
    /// The output is a turn rate ω (rad/s), held over the step (§4.1).
    TurnRate,
    /// The output is the heading to run in (rad), set at the start of the step (§4.2).
    Heading,
}

/// Who steers a body, as the game declares it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Role {
    /// A FACL agent; its config gives its inputs and action mode.
    Learner,
    /// Pure pursuit of another body: heading set each step to the line of sight at its start.
    PurePursuit { target: usize },
}

#[derive(Clone, Debug, PartialEq)]
pub struct BodySpec {
    pub name: String,
    pub speed: f32,
    pub role: Role,
}

/// How a body's control is turned into motion, resolved from its role and its learner's config.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Drive {
    /// Turn rate from the actor, limited to `±max_turn_rate` (infinite when unlimited).
    TurnRate {
        max_turn_rate: f32,
    },
    /// Heading from the actor.
    Heading,
    PurePursuit {
        target: usize,
    },
}

/// A fixed named point of the arena, e.g. the territory's centre.
#[derive(Clone, Debug, PartialEq)]
pub struct Landmark {
    pub name: String,
    pub x: f32,
    pub y: f32,
}

/// What an observation feature is measured against.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    Body(usize),
    Landmark(usize),
}

/// One input of a learner's controllers, measured from its own body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Feature {
    /// `x_other − x_self` (the paper's "Manhattan distance w.r.t. x-axis").
    Dx(Target),
    /// `y_other − y_self`.
    Dy(Target),
    /// Euclidean distance to the target.
    Distance(Target),
    /// Angle of the line of sight to the target w.r.t. the x-axis (θ_T of §4.2).
    Bearing(Target),
    /// Own heading w.r.t. the x-axis (θ_hd of §4.1).
    Heading,
}

/// How an episode ended: a vocabulary shared by the games (each declares in `Game::outcomes`
/// which of these it can end in). `Running` only while it goes on; `Cap` is the engine's (the
/// step limit), every other outcome is a game's terminal one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[repr(u32)]
pub enum Outcome {
    Running = 0,
    Escape = 1,
    Capture = 2,
    Reach = 3,
    Cap = 4,
}

impl Outcome {
    /// Every outcome, in code order; the kernel's `OUTCOME_*` constants are generated from it.
    pub const ALL: [Self; 5] = [
        Self::Running,
        Self::Escape,
        Self::Capture,
        Self::Reach,
        Self::Cap,
    ];

    /// The outcome of a kernel record's code (`Running` for an unknown one).
    pub fn from_code(code: u32) -> Self {
        Self::ALL
            .into_iter()
            .find(|&o| o.code() == code)
            .unwrap_or(Self::Running)
    }

    pub fn code(self) -> u32 {
        self as u32
    }

    /// The outcome written `name` in `episodes.csv`.
    pub fn named(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|o| o.name() == name)
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Running => "running",
            Self::Escape => "escape",
            Self::Capture => "capture",
            Self::Reach => "reach",
            Self::Cap => "cap",
        }
    }

    /// Terminal transitions do not bootstrap; the step cap is a truncation and does.
    pub fn is_terminal(self) -> bool {
        !matches!(self, Self::Running | Self::Cap)
    }
}

/// The curve that judges learning in a game's reports unless the user picks one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DefaultCurve {
    /// The return of the first learner.
    FirstLearnerReturn,
    /// Steps per episode.
    Steps,
}

/// A disc of the arena drawn in trajectory plots, e.g. the territory.
#[derive(Clone, Debug, PartialEq)]
pub struct Zone {
    pub name: String,
    pub centre: [f64; 2],
    pub radius: f64,
}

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
    fn bodies(&self) -> &[BodySpec];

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

    /// `Running` or how the episode has just ended (the step cap is the engine's business).
    fn outcome(&self, bodies: &[Body]) -> Outcome;

    /// The outcomes an episode can end in, `Cap` included, in report order; the first is the
    /// one a sweep optimises by default.
    fn outcomes(&self) -> &'static [Outcome];

    fn default_curve(&self) -> DefaultCurve;

    /// The body plotted and measured as the one being chased (the others chase it).
    fn runner(&self) -> usize;

    /// Where rational play ends in a capture of the runner (jitter ignored), for the capture
    /// distance row of reports and the plots' marker; `None` when the game has no such point.
    fn capture_point(&self) -> Option<[f64; 2]> {
        None
    }

    /// Discs of the arena drawn in trajectory plots.
    fn zones(&self) -> Vec<Zone> {
        Vec::new()
    }

    /// Names of the distances recorded at the end of each episode.
    fn distance_names(&self) -> Vec<String>;

    /// The distances named by `distance_names`, in that order.
    fn distances(&self, bodies: &[Body], out: &mut Vec<f32>);

    /// The game's WGSL twin (`start`, `rewards`, `outcome`, `distances`), composed into the GPU
    /// kernel after `shaders/games/common.wgsl`.
    fn wgsl(&self) -> &'static str;

    /// The numeric parameters the shader reads with `game_param(i)`, as named blocks. Body
    /// speeds, drives and landmarks are the engine's business and not repeated here.
    fn gpu_params(&self) -> GpuParams;
}

/// Wraps an angle to [−π, π].
#[inline]
pub fn wrap_angle(angle: f32) -> f32 {
    use std::f32::consts::{PI, TAU};
    let wrapped = angle - TAU * math::floor((angle + PI) / TAU);
    if wrapped > PI { wrapped - TAU } else { wrapped }
}

/// Euclidean length of `(dx, dy)`, as WGSL's `length`. Offsets here are far from overflow, so
/// the plain square root replaces `hypot`, which costs several times as much.
#[inline]
pub fn length(dx: f32, dy: f32) -> f32 {
    (dx * dx + dy * dy).sqrt()
}

#[inline]
pub fn distance(a: &Body, b: &Body) -> f32 {
    length(b.x - a.x, b.y - a.y)
}

/// Heading of the line of sight from `from` to `(x, y)`.
#[inline]
pub fn line_of_sight(from: &Body, x: f32, y: f32) -> f32 {
    math::polar_angle(x - from.x, y - from.y)
}

/// A body at `start` displaced by `spread` times the episode's start jitter `draws` (two uniform
/// draws in [−1, 1)), with `heading`.
pub fn jittered_start(start: [f32; 2], heading: f32, spread: f32, draws: [f32; 2]) -> Body {
    Body {
        x: start[0] + spread * draws[0],
        y: start[1] + spread * draws[1],
        heading,
    }
}

/// A jittered start whose heading points at `toward`.
pub fn start_facing(start: [f32; 2], spread: f32, draws: [f32; 2], toward: &Body) -> Body {
    let mut body = jittered_start(start, 0.0, spread, draws);
    body.heading = line_of_sight(&body, toward.x, toward.y);
    body
}

/// Value of one observation feature of body `me` in each lane.
#[inline(always)] // into the engine's AVX2 build of the step (engine::cpu)
pub fn observe<const W: usize>(
    feature: Feature,
    me: usize,
    bodies: &[BodyLanes<W>],
    landmarks: &[Landmark],
) -> [f32; W] {
    let own = bodies[me];
    // The offsets (other minus self) in local arrays, so the lane loops vectorise.
    let offsets = |target: Target| {
        let (x, y) = match target {
            Target::Body(b) => (bodies[b].x, bodies[b].y),
            Target::Landmark(m) => ([landmarks[m].x; W], [landmarks[m].y; W]),
        };
        let (mut dx, mut dy) = ([0f32; W], [0f32; W]);
        for l in 0..W {
            (dx[l], dy[l]) = (x[l] - own.x[l], y[l] - own.y[l]);
        }
        (dx, dy)
    };
    let mut out = [0f32; W];
    match feature {
        Feature::Heading => return own.heading,
        Feature::Dx(t) => return offsets(t).0,
        Feature::Dy(t) => return offsets(t).1,
        Feature::Distance(t) => {
            let (dx, dy) = offsets(t);
            for l in 0..W {
                out[l] = length(dx[l], dy[l]);
            }
        }
        Feature::Bearing(t) => {
            let (dx, dy) = offsets(t);
            for l in 0..W {
                out[l] = math::polar_angle(dx[l], dy[l]);
            }
        }
    }
    out
}

/// One RK2 (midpoint) step of the unicycle for a turn-rate control held over the step.
#[inline]
pub fn advance_turn_rate(body: &mut Body, speed: f32, turn_rate: f32, dt: f32) {
    let (sin, cos) = math::sin_cos(body.heading + 0.5 * turn_rate * dt);
    body.x += speed * cos * dt;
    body.y += speed * sin * dt;
    body.heading = wrap_angle(body.heading + turn_rate * dt);
}

/// A heading control: the heading is set, then the body moves along it (RK2 is exact here).
#[inline]
pub fn advance_heading(body: &mut Body, speed: f32, heading: f32, dt: f32) {
    body.heading = wrap_angle(heading);
    let (sin, cos) = math::sin_cos(body.heading);
    body.x += speed * cos * dt;
    body.y += speed * sin * dt;
}

/// Pure pursuit: move straight at the point `(x, y)`, the heading set to that line of sight.
/// The unit vector comes from the offset itself (no sin/cos of the angle); a body already at the
/// point keeps its heading and moves along it.
#[inline]
pub fn advance_toward(body: &mut Body, speed: f32, x: f32, y: f32, dt: f32) {
    let (dx, dy) = (x - body.x, y - body.y);
    let d = length(dx, dy);
    if d > 0.0 {
        body.heading = math::polar_angle(dx, dy);
        body.x += speed * (dx / d) * dt;
        body.y += speed * (dy / d) * dt;
    } else {
        advance_heading(body, speed, body.heading, dt);
    }
}

/// Moves every body one step from `before` into `after`, in each lane. `actions[b·W + l]` is
/// the action of learner body `b` in lane `l` (ignored for scripted bodies, which aim at the
/// state at the start of the step). The drive is the same in every lane, so each lane loop is
/// one straight-line SIMD loop.
#[inline(always)] // into the engine's AVX2 build of the step (engine::cpu)
pub fn advance_bodies<const W: usize>(
    specs: &[BodySpec],
    drives: &[Drive],
    actions: &[f32],
    dt: f32,
    before: &[BodyLanes<W>],
    after: &mut [BodyLanes<W>],
) {
    let (actions, _) = actions.as_chunks::<W>();
    for (b, (spec, drive)) in specs.iter().zip(drives).enumerate() {
        // Local copies: the lane loops then touch no memory the compiler must assume aliased.
        let (mut body, actions) = (before[b], actions[b]);
        let speed = spec.speed;
        match *drive {
            Drive::TurnRate { max_turn_rate } => body.each_lane(|l, one| {
                let omega = actions[l].clamp(-max_turn_rate, max_turn_rate);
                advance_turn_rate(one, speed, omega, dt);
            }),
            Drive::Heading => body.each_lane(|l, one| advance_heading(one, speed, actions[l], dt)),
            Drive::PurePursuit { target } => {
                let aim = before[target];
                body.each_lane(|l, one| advance_toward(one, speed, aim.x[l], aim.y[l], dt));
            }
        }
        after[b] = body;
    }
}
