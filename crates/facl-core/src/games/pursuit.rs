//! Pursuit–evasion (paper §4.1): one FACL evader, any number of pure-pursuit pursuers.
//! Mirrored by `shaders/games/pursuit.wgsl`.

use serde::{Deserialize, Serialize};

use super::{
    Body, BodySpec, DefaultCurve, Game, GpuParams, Outcome, Role, distance, jittered_start,
    start_facing,
};
use crate::error::{KeyError, check};

/// The `[game]` table of a pursuit config; defaults are the paper's 1 vs 1 source task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PursuitParams {
    /// The evader's constant speed, distance units per second; by default faster than the
    /// pursuers: a slower evader could not outrun pure pursuit.
    pub evader_speed: f32,
    /// Every pursuer's constant speed, distance units per second.
    pub pursuer_speed: f32,
    /// The evader is captured when a pursuer comes closer than this (distance units).
    pub capture_radius: f32,
    /// The evader has escaped when every pursuer is farther than this (distance units); must exceed
    /// `capture_radius`.
    pub escape_radius: f32,
    /// Step penalty `p` of eqs. 34 and 35.
    pub penalty: f32,
    /// Evader start `[x, y, heading]`.
    pub evader_start: [f32; 3],
    /// One `[x, y]` per pursuer; pursuers are named `pursuer1`, `pursuer2`, … in this order.
    pub pursuer_starts: Vec<[f32; 2]>,
    /// Half-width of the uniform square jitter added to every start position per episode.
    pub start_jitter: f32,
}

impl Default for PursuitParams {
    fn default() -> Self {
        Self {
            evader_speed: 1.2,
            pursuer_speed: 1.0,
            capture_radius: 0.5,
            escape_radius: 15.0,
            penalty: 0.2,
            evader_start: [0.0, 0.0, 0.0],
            pursuer_starts: vec![[-5.0, 5.0]],
            start_jitter: 0.0,
        }
    }
}

const EVADER: usize = 0;

/// Pursuit–evasion (§4.1): body 0 is the learning evader, bodies 1, 2, … the pure-pursuit pursuers,
/// all chasing it; the evader's reward is eqs. 34/35.
#[derive(Clone, Debug, PartialEq)]
pub struct Pursuit {
    /// The `[game]` table the game was built from.
    pub params: PursuitParams,
    bodies: Vec<BodySpec>,
}

impl Pursuit {
    /// The game of a `[game]` table: the evader (body 0), then one pursuer per `pursuer_starts`
    /// entry, named `pursuer1`, `pursuer2`, …
    pub fn new(params: PursuitParams) -> Self {
        let mut bodies = vec![BodySpec {
            name: "evader".into(),
            speed: params.evader_speed,
            role: Role::Learner,
            max_turn_rate: f32::INFINITY,
        }];
        bodies.extend((0..params.pursuer_starts.len()).map(|p| BodySpec {
            name: format!("pursuer{}", p + 1),
            speed: params.pursuer_speed,
            role: Role::PurePursuit { target: EVADER },
            max_turn_rate: f32::INFINITY,
        }));
        Self { params, bodies }
    }

    fn pursuers(&self) -> std::ops::Range<usize> {
        1..self.bodies.len()
    }
}

impl Game for Pursuit {
    fn bodies(&self) -> &[BodySpec] {
        &self.bodies
    }

    fn describe(&self) -> String {
        let pursuers = self.bodies.len() - 1;
        let plural = if pursuers == 1 { "" } else { "s" };
        format!("pursuit–evasion, 1 evader against {pursuers} pursuer{plural}")
    }

    fn validate(&self) -> Result<(), KeyError> {
        let p = &self.params;
        check::positive("evader_speed", p.evader_speed)?;
        check::positive("pursuer_speed", p.pursuer_speed)?;
        check::positive("capture_radius", p.capture_radius)?;
        check::positive("escape_radius", p.escape_radius)?;
        check::finite("penalty", p.penalty)?;
        check::non_negative("start_jitter", p.start_jitter)?;
        check::all_finite("evader_start", &p.evader_start)?;
        if p.pursuer_starts.is_empty() {
            return Err(KeyError::new("pursuer_starts", "needs at least one [x, y]"));
        }
        for (i, start) in p.pursuer_starts.iter().enumerate() {
            check::all_finite(&format!("pursuer_starts[{i}]"), start)?;
        }
        if p.capture_radius >= p.escape_radius {
            return Err(KeyError::new(
                "capture_radius",
                "must be less than escape_radius",
            ));
        }
        Ok(())
    }

    fn start(&self, jitter: &mut dyn FnMut(usize) -> [f32; 2], bodies: &mut [Body]) {
        let p = &self.params;
        let [x, y, heading] = p.evader_start;
        let evader = jittered_start([x, y], heading, p.start_jitter, jitter(EVADER));
        bodies[EVADER] = evader;
        for (b, &start) in self.pursuers().zip(&p.pursuer_starts) {
            bodies[b] = start_facing(start, p.start_jitter, jitter(b), &evader);
        }
    }

    /// Eqs. 34/35: the sum over pursuers of the change in distance, minus the step penalty.
    fn rewards(&self, before: &[Body], after: &[Body], rewards: &mut [f32]) {
        let gained: f32 = self
            .pursuers()
            .map(|b| distance(&after[EVADER], &after[b]) - distance(&before[EVADER], &before[b]))
            .sum();
        rewards[0] = gained - self.params.penalty;
    }

    /// Capture when any pursuer is within the capture radius; escape when every pursuer is
    /// farther than the escape radius.
    fn outcome(&self, bodies: &[Body]) -> Outcome {
        let nearest = self
            .pursuers()
            .map(|b| distance(&bodies[EVADER], &bodies[b]))
            .fold(f32::INFINITY, f32::min);
        if nearest < self.params.capture_radius {
            Outcome::Capture
        } else if nearest > self.params.escape_radius {
            Outcome::Escape
        } else {
            Outcome::Running
        }
    }

    fn outcomes(&self) -> &'static [Outcome] {
        &[Outcome::Escape, Outcome::Capture, Outcome::Cap]
    }

    fn default_curve(&self) -> DefaultCurve {
        DefaultCurve::FirstLearnerReturn
    }

    fn runner_goal(&self) -> Outcome {
        Outcome::Escape
    }

    fn runner(&self) -> usize {
        EVADER
    }

    fn distance_names(&self) -> Vec<String> {
        self.pursuers()
            .map(|b| format!("distance_{}", self.bodies[b].name))
            .collect()
    }

    fn distances(&self, bodies: &[Body], out: &mut Vec<f32>) {
        out.clear();
        out.extend(
            self.pursuers()
                .map(|b| distance(&bodies[EVADER], &bodies[b])),
        );
    }

    fn wgsl(&self) -> &'static str {
        include_str!("../../shaders/games/pursuit.wgsl")
    }

    fn gpu_params(&self) -> GpuParams {
        let p = &self.params;
        GpuParams::new("PURSUIT")
            .with("CAPTURE_RADIUS", [p.capture_radius])
            .with("ESCAPE_RADIUS", [p.escape_radius])
            .with("PENALTY", [p.penalty])
            .with("EVADER_START", p.evader_start)
            .with("START_JITTER", [p.start_jitter])
            .with("PURSUER_STARTS", p.pursuer_starts.iter().flatten().copied())
    }
}
