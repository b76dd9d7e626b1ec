//! Bodies on the plane: their position and heading (one trial's, and the SIMD lanes' of the CPU
//! engine), how the game declares and the config resolves who steers them, fixed points and
//! zones of the arena, and the plane's geometry (wrapped angles, distances, lines of sight,
//! jittered starts). The twin of `shaders/games/body.wgsl`.

use serde::{Deserialize, Serialize};

use crate::math;

/// Position and heading of one body. Headings are wrapped to [−π, π].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Body {
    /// x coordinate of the position, in the arena's distance units (speeds are these units per
    /// second).
    pub x: f32,
    /// y coordinate of the position, in the same units as `x`.
    pub y: f32,
    /// Direction of travel in rad, counter-clockwise from the x-axis: the unicycle heading of
    /// eq. 33.
    pub heading: f32,
}

/// One body in each of `W` lanes (trials stepped together by the CPU engine), one array per
/// coordinate so that a loop over the lanes is a SIMD operation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyLanes<const W: usize> {
    /// `Body::x` of every lane, lane `l` at index `l`.
    pub x: [f32; W],
    /// `Body::y` of every lane, lane `l` at index `l`.
    pub y: [f32; W],
    /// `Body::heading` of every lane (rad, in [−π, π]), lane `l` at index `l`.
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
    /// The body of lane `l`, gathered from the three coordinate arrays.
    #[inline]
    pub fn lane(&self, l: usize) -> Body {
        Body {
            x: self.x[l],
            y: self.y[l],
            heading: self.heading[l],
        }
    }

    /// Writes `body` into lane `l`: the inverse of `lane`.
    #[inline]
    pub fn set_lane(&mut self, l: usize, body: Body) {
        self.x[l] = body.x;
        self.y[l] = body.y;
        self.heading[l] = body.heading;
    }

    /// Applies `step(lane, body)` to the body of every lane: a scalar step as one SIMD loop.
    #[inline(always)]
    pub(super) fn each_lane(&mut self, step: impl Fn(usize, &mut Body)) {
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
    /// The output is a turn rate ω (rad/s), held over the step: eq. 33, the paper's dynamics
    /// for both games (§4.1, §4.2).
    TurnRate,
    /// The output is the heading to run in (rad), set at the start of the step: not in the
    /// paper, a variant (territory_1v1_heading.toml) where an agent may reverse at once.
    Heading,
}

impl ActionMode {
    /// The unit of the actor's output.
    pub fn unit(self) -> &'static str {
        match self {
            Self::TurnRate => "rad/s",
            Self::Heading => "rad",
        }
    }
}

/// Who steers a body, as the game declares it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Role {
    /// A FACL agent; its config gives its inputs and action mode.
    Learner,
    /// Pure pursuit of another body: heading set each step to the line of sight at its start.
    PurePursuit {
        /// Index in `Game::bodies` of the body chased (the evader, for §4.1's pursuers).
        target: usize,
    },
    /// Moved by the game itself (`Game::steer`), for a motion no drive here covers: the lady in
    /// the lake's runner, held to the shore.
    Scripted,
}

/// One body as its game declares it (`Game::bodies`): name, speed and who steers it. The config
/// adds a learner's inputs and action mode, which give its `Drive`.
#[derive(Clone, Debug, PartialEq)]
pub struct BodySpec {
    /// How task files, learners and output columns name the body: `evader`, `pursuer1`, `guard2`, …
    /// (a learner's `[learners.NAME]` table is its body's).
    pub name: String,
    /// Constant forward speed of eq. 33, in distance units per second: a body never slows or stops,
    /// it only turns.
    pub speed: f32,
    /// Whether a FACL agent or a scripted pursuer steers it.
    pub role: Role,
    /// The fastest the body can turn, rad/s: a car's speed over its minimum turning radius (the
    /// homicidal chauffeur's); `f32::INFINITY` for a body that turns at will. A learner's
    /// turn-rate action is clamped to it, and it cannot take the heading action.
    pub max_turn_rate: f32,
}

/// How a body's control is turned into motion, resolved from its role and its learner's config.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Drive {
    /// Turn rate from the actor, limited to `±max_turn_rate` (infinite when unlimited).
    TurnRate {
        /// Largest |ω| in rad/s the actor's output is clamped to (`learners.NAME.max_turn_rate`;
        /// `f32::INFINITY` when the task sets none).
        max_turn_rate: f32,
    },
    /// Heading from the actor.
    Heading,
    /// Pure pursuit of another body (`Role::PurePursuit`): the heading is set to the line of sight
    /// at the start of each step; the body takes no action.
    PurePursuit {
        /// Index in `Game::bodies` of the body chased.
        target: usize,
    },
    /// Moved by the game's `steer` from the state at the start of the step; takes no action.
    Scripted,
}

/// A fixed named point of the arena, e.g. the territory's centre.
#[derive(Clone, Debug, PartialEq)]
pub struct Landmark {
    /// How a learner's inputs name the point as their target (`of = "territory"` in a task file).
    pub name: String,
    /// x coordinate of the point, in the arena's distance units.
    pub x: f32,
    /// y coordinate of the point, in the arena's distance units.
    pub y: f32,
}

/// A disc of the arena drawn in trajectory plots, e.g. the territory.
#[derive(Clone, Debug, PartialEq)]
pub struct Zone {
    /// The zone's label in trajectory plots (`territory`).
    pub name: String,
    /// Centre `[x, y]` of the disc, in the arena's distance units.
    pub centre: [f64; 2],
    /// Radius of the disc, in the arena's distance units (the territory's `territory_radius`).
    pub radius: f64,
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

/// Euclidean distance between the positions of `a` and `b` (headings play no part): what capture
/// and escape radii are compared with.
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
