//! The lady in the lake (Isaacs, *Differential Games*; Nahin, *Chases and Escapes*): a learning
//! lady swims at speed v in a disc of radius r; a scripted runner on the shore at speed k·v
//! runs along the shorter arc toward her polar angle. She escapes if she lands where he is not.
//! Mirrored by `shaders/games/lake.wgsl`.

use std::f32::consts::{FRAC_PI_2, PI};

use serde::{Deserialize, Serialize};

use super::{
    Body, BodySpec, DefaultCurve, Game, GpuParams, Landmark, Outcome, Role, Zone, distance,
    jittered_start, length, wrap_angle,
};
use crate::error::{KeyError, check};
use crate::math;

/// The `[game]` table of a lady-in-the-lake config.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LakeParams {
    /// The lake's radius r; its centre is the origin.
    pub radius: f32,
    /// The lady's constant swimming speed v.
    pub lady_speed: f32,
    /// k, the runner's speed on the shore over hers.
    pub speed_ratio: f32,
    /// She is caught when she lands within this distance of the runner.
    pub capture_radius: f32,
    /// The lady's start `[x, y]`, inside the lake; she starts facing away from the centre.
    pub lady_start: [f32; 2],
    /// The runner's start: his polar angle on the shore, rad.
    pub runner_start: f32,
    /// Half-width of the uniform square jitter added to the lady's start per episode.
    pub start_jitter: f32,
    /// Weight of her gain in angular gap to the runner (over π) in her step reward.
    pub gap_weight: f32,
    /// Weight of her gain in distance from the centre (over r) in her step reward.
    pub shore_weight: f32,
    /// Her reward on landing free, and her loss on landing caught.
    pub escape_reward: f32,
    /// Her price on each step: without one, staying in the lake to the step cap beats a capture.
    pub penalty: f32,
}

impl Default for LakeParams {
    fn default() -> Self {
        Self {
            radius: 1.0,
            lady_speed: 1.0,
            speed_ratio: 4.0,
            capture_radius: 0.05,
            lady_start: [0.2, 0.0],
            runner_start: PI,
            start_jitter: 0.05,
            gap_weight: 1.0,
            shore_weight: 1.0,
            escape_reward: 2.0,
            penalty: 0.01,
        }
    }
}

const LADY: usize = 0;
const RUNNER: usize = 1;

/// The lady in the lake: body 0 is the learning lady, body 1 the runner the game moves along
/// the shore (`Role::Scripted`, `steer`); the centre is the landmark `centre`.
#[derive(Clone, Debug, PartialEq)]
pub struct Lake {
    /// The `[game]` table the game was built from.
    pub params: LakeParams,
    bodies: Vec<BodySpec>,
    landmarks: Vec<Landmark>,
}

impl Lake {
    /// The game of a `[game]` table: `lady` (body 0), `runner` (body 1) and the landmark
    /// `centre` at the origin.
    pub fn new(params: LakeParams) -> Self {
        let bodies = vec![
            BodySpec {
                name: "lady".into(),
                speed: params.lady_speed,
                role: Role::Learner,
                max_turn_rate: f32::INFINITY,
            },
            BodySpec {
                name: "runner".into(),
                speed: params.speed_ratio * params.lady_speed,
                role: Role::Scripted,
                max_turn_rate: f32::INFINITY,
            },
        ];
        let landmarks = vec![Landmark {
            name: "centre".into(),
            x: 0.0,
            y: 0.0,
        }];
        Self {
            params,
            bodies,
            landmarks,
        }
    }

    /// Her angular distance from the runner seen from the centre, in [0, π].
    fn gap(lady: &Body, runner: &Body) -> f32 {
        wrap_angle(math::polar_angle(lady.x, lady.y) - math::polar_angle(runner.x, runner.y)).abs()
    }
}

/// One step of a runner on a shore of radius `radius` about the origin at `speed`: along the
/// shorter arc toward `chased`'s polar angle, stopping on it rather than overshooting; he
/// faces the way he runs (and keeps his heading when he stands).
pub fn shore_step(runner: &Body, chased: &Body, radius: f32, speed: f32, dt: f32) -> Body {
    let at = math::polar_angle(runner.x, runner.y);
    let ahead = wrap_angle(math::polar_angle(chased.x, chased.y) - at);
    let reach = speed * dt / radius;
    let turn = ahead.clamp(-reach, reach);
    let angle = at + turn;
    let (sin, cos) = math::sin_cos(angle);
    let heading = if turn == 0.0 {
        runner.heading
    } else {
        wrap_angle(angle + FRAC_PI_2.copysign(turn))
    };
    Body {
        x: radius * cos,
        y: radius * sin,
        heading,
    }
}

impl Game for Lake {
    fn bodies(&self) -> &[BodySpec] {
        &self.bodies
    }

    fn describe(&self) -> String {
        format!(
            "lady in the lake, the runner on the shore at k = {} times her speed",
            self.params.speed_ratio
        )
    }

    fn landmarks(&self) -> &[Landmark] {
        &self.landmarks
    }

    fn validate(&self) -> Result<(), KeyError> {
        let p = &self.params;
        check::positive("radius", p.radius)?;
        check::positive("lady_speed", p.lady_speed)?;
        check::positive("speed_ratio", p.speed_ratio)?;
        check::positive("capture_radius", p.capture_radius)?;
        if p.capture_radius >= p.radius {
            return Err(KeyError::new(
                "capture_radius",
                format!("must be less than radius ({})", p.radius),
            ));
        }
        check::all_finite("lady_start", &p.lady_start)?;
        check::finite("runner_start", p.runner_start)?;
        check::non_negative("start_jitter", p.start_jitter)?;
        let farthest = length(p.lady_start[0].abs(), p.lady_start[1].abs())
            + p.start_jitter * std::f32::consts::SQRT_2;
        if farthest >= p.radius {
            return Err(KeyError::new(
                "lady_start",
                format!(
                    "she must start inside the lake: |lady_start| + √2·start_jitter must be less \
                     than radius ({}), got {farthest}",
                    p.radius
                ),
            ));
        }
        check::finite("gap_weight", p.gap_weight)?;
        check::finite("shore_weight", p.shore_weight)?;
        check::finite("escape_reward", p.escape_reward)?;
        check::finite("penalty", p.penalty)?;
        Ok(())
    }

    fn start(&self, jitter: &mut dyn FnMut(usize) -> [f32; 2], bodies: &mut [Body]) {
        let p = &self.params;
        let mut lady = jittered_start(p.lady_start, 0.0, p.start_jitter, jitter(LADY));
        lady.heading = math::polar_angle(lady.x, lady.y);
        bodies[LADY] = lady;
        let (sin, cos) = math::sin_cos(p.runner_start);
        bodies[RUNNER] = Body {
            x: p.radius * cos,
            y: p.radius * sin,
            heading: wrap_angle(p.runner_start + FRAC_PI_2),
        };
    }

    fn steer(&self, body: usize, before: &[Body], dt: f32) -> Body {
        let speed = self.bodies[RUNNER].speed;
        shore_step(&before[body], &before[LADY], self.params.radius, speed, dt)
    }

    /// Her gains in angular gap (over π) and in distance from the centre (over r), weighted,
    /// less the step penalty, and ±`escape_reward` when she lands free or caught.
    fn rewards(&self, before: &[Body], after: &[Body], rewards: &mut [f32]) {
        let p = &self.params;
        let gap =
            Self::gap(&after[LADY], &after[RUNNER]) - Self::gap(&before[LADY], &before[RUNNER]);
        let out = length(after[LADY].x, after[LADY].y) - length(before[LADY].x, before[LADY].y);
        let mut reward = p.gap_weight * gap / PI + p.shore_weight * out / p.radius - p.penalty;
        match self.outcome(after) {
            Outcome::Escape => reward += p.escape_reward,
            Outcome::Capture => reward -= p.escape_reward,
            _ => {}
        }
        rewards[0] = reward;
    }

    /// On reaching the shore she is caught if the runner is within `capture_radius`, else free.
    fn outcome(&self, bodies: &[Body]) -> Outcome {
        let lady = &bodies[LADY];
        if length(lady.x, lady.y) < self.params.radius {
            Outcome::Running
        } else if distance(lady, &bodies[RUNNER]) < self.params.capture_radius {
            Outcome::Capture
        } else {
            Outcome::Escape
        }
    }

    fn outcomes(&self) -> &'static [Outcome] {
        &[Outcome::Escape, Outcome::Capture, Outcome::Cap]
    }

    fn default_curve(&self) -> DefaultCurve {
        DefaultCurve::FirstLearnerReturn
    }

    fn runner(&self) -> usize {
        LADY
    }

    fn runner_goal(&self) -> Outcome {
        Outcome::Escape
    }

    fn zones(&self) -> Vec<Zone> {
        vec![Zone {
            name: "lake".into(),
            centre: [0.0, 0.0],
            radius: f64::from(self.params.radius),
        }]
    }

    fn distance_names(&self) -> Vec<String> {
        vec!["distance_runner".into(), "distance_centre".into()]
    }

    fn distances(&self, bodies: &[Body], out: &mut Vec<f32>) {
        out.clear();
        let lady = &bodies[LADY];
        out.extend([distance(lady, &bodies[RUNNER]), length(lady.x, lady.y)]);
    }

    fn wgsl(&self) -> &'static str {
        include_str!("../../shaders/games/lake.wgsl")
    }

    /// The runner's speed is repeated here: `steer` moves him, not the engine's drives.
    fn gpu_params(&self) -> GpuParams {
        let p = &self.params;
        GpuParams::new("LAKE")
            .with("RADIUS", [p.radius])
            .with("RUNNER_SPEED", [self.bodies[RUNNER].speed])
            .with("CAPTURE_RADIUS", [p.capture_radius])
            .with("LADY_START", p.lady_start)
            .with("RUNNER_START", [p.runner_start])
            .with("START_JITTER", [p.start_jitter])
            .with("GAP_WEIGHT", [p.gap_weight])
            .with("SHORE_WEIGHT", [p.shore_weight])
            .with("ESCAPE_REWARD", [p.escape_reward])
            .with("PENALTY", [p.penalty])
    }
}
