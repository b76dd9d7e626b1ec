//! The homicidal chauffeur (Isaacs, *Differential Games*, 1965; Merz's thesis, 1971): a car of
//! speed v_P and minimum turning radius R chases one or more evaders of simple motion at speed
//! γ·v_P < v_P; an evader is captured within l = β·R of the car. Both sides learn. Mirrored by
//! `shaders/games/chauffeur.wgsl`.

use serde::{Deserialize, Serialize};

use super::{
    Body, BodySpec, DefaultCurve, Game, GpuParams, Outcome, Role, distance, jittered_start,
    line_of_sight,
};
use crate::error::{KeyError, check};

/// The `[game]` table of a homicidal-chauffeur config.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChauffeurParams {
    /// The car's constant speed v_P, distance units per second.
    pub pursuer_speed: f32,
    /// The car's minimum turning radius R: it turns at most v_P/R rad/s.
    pub turn_radius: f32,
    /// γ = v_E/v_P, every evader's speed over the car's, in (0, 1).
    pub speed_ratio: f32,
    /// β = l/R, the capture radius l in turning radii.
    pub capture_ratio: f32,
    /// Step penalty of the car (a price on time), subtracted from its reward each step.
    pub penalty: f32,
    /// Reward of the car on a capture, and the captured evader's loss.
    pub capture_reward: f32,
    /// The car's start `[x, y, heading]`.
    pub pursuer_start: [f32; 3],
    /// One `[x, y]` per evader: `evader` when there is one, else `evader1`, `evader2`, …
    pub evader_starts: Vec<[f32; 2]>,
    /// Half-width of the uniform square jitter added to every start position per episode.
    pub start_jitter: f32,
}

impl Default for ChauffeurParams {
    fn default() -> Self {
        Self {
            pursuer_speed: 1.0,
            turn_radius: 1.0,
            speed_ratio: 0.5,
            capture_ratio: 0.3,
            penalty: 0.05,
            capture_reward: 1.0,
            pursuer_start: [0.0, 0.0, std::f32::consts::FRAC_PI_2],
            evader_starts: vec![[2.5, 0.0]],
            start_jitter: 1.0,
        }
    }
}

const PURSUER: usize = 0;

/// The capture ratio β above which the car captures from every start, for speed ratio `gamma`
/// in (0, 1): β* = √(1 − γ²) + γ·arcsin γ − 1, the condition issue 36 attributes to Isaacs
/// (1965) and Merz (1971); no primary text of it was at hand (`tests/chauffeur.rs` says what
/// was checked). Below it the barrier closes and an evader near the car can escape for ever.
pub fn barrier_capture_ratio(gamma: f64) -> f64 {
    (1.0 - gamma * gamma).sqrt() + gamma * gamma.asin() - 1.0
}

/// The homicidal chauffeur: body 0 is the learning car (turn-rate action, limited to v_P/R),
/// bodies 1, 2, … the learning evaders. A capture of any evader ends the episode; the step cap
/// is the evaders' win.
#[derive(Clone, Debug, PartialEq)]
pub struct Chauffeur {
    /// The `[game]` table the game was built from.
    pub params: ChauffeurParams,
    bodies: Vec<BodySpec>,
}

impl Chauffeur {
    /// The game of a `[game]` table: the car `pursuer` (body 0), then one evader per
    /// `evader_starts` entry.
    pub fn new(params: ChauffeurParams) -> Self {
        let mut bodies = vec![BodySpec {
            name: "pursuer".into(),
            speed: params.pursuer_speed,
            role: Role::Learner,
            max_turn_rate: params.pursuer_speed / params.turn_radius,
        }];
        let evaders = params.evader_starts.len();
        bodies.extend((0..evaders).map(|e| BodySpec {
            name: if evaders == 1 {
                "evader".into()
            } else {
                format!("evader{}", e + 1)
            },
            speed: params.speed_ratio * params.pursuer_speed,
            role: Role::Learner,
            max_turn_rate: f32::INFINITY,
        }));
        Self { params, bodies }
    }

    /// l = β·R.
    pub fn capture_radius(&self) -> f32 {
        self.params.capture_ratio * self.params.turn_radius
    }

    fn evaders(&self) -> std::ops::Range<usize> {
        1..self.bodies.len()
    }
}

impl Game for Chauffeur {
    fn bodies(&self) -> &[BodySpec] {
        &self.bodies
    }

    fn describe(&self) -> String {
        let p = &self.params;
        let evaders = self.bodies.len() - 1;
        let plural = if evaders == 1 { "" } else { "s" };
        format!(
            "homicidal chauffeur, a car against {evaders} evader{plural} (γ = {}, β = {})",
            p.speed_ratio, p.capture_ratio
        )
    }

    fn validate(&self) -> Result<(), KeyError> {
        let p = &self.params;
        check::positive("pursuer_speed", p.pursuer_speed)?;
        check::positive("turn_radius", p.turn_radius)?;
        if !(p.speed_ratio > 0.0 && p.speed_ratio < 1.0) {
            return Err(KeyError::new(
                "speed_ratio",
                format!(
                    "must be in (0, 1) (the evader is the slower), got {}",
                    p.speed_ratio
                ),
            ));
        }
        check::positive("capture_ratio", p.capture_ratio)?;
        check::finite("penalty", p.penalty)?;
        check::finite("capture_reward", p.capture_reward)?;
        check::all_finite("pursuer_start", &p.pursuer_start)?;
        check::non_negative("start_jitter", p.start_jitter)?;
        if p.evader_starts.is_empty() {
            return Err(KeyError::new("evader_starts", "needs at least one [x, y]"));
        }
        for (i, start) in p.evader_starts.iter().enumerate() {
            check::all_finite(&format!("evader_starts[{i}]"), start)?;
        }
        Ok(())
    }

    /// The car at its start; each evader at its own, heading away from the car.
    fn start(&self, jitter: &mut dyn FnMut(usize) -> [f32; 2], bodies: &mut [Body]) {
        let p = &self.params;
        let [x, y, heading] = p.pursuer_start;
        let car = jittered_start([x, y], heading, p.start_jitter, jitter(PURSUER));
        bodies[PURSUER] = car;
        for (e, &start) in self.evaders().zip(&p.evader_starts) {
            let mut evader = jittered_start(start, 0.0, p.start_jitter, jitter(e));
            evader.heading = line_of_sight(&car, evader.x, evader.y);
            bodies[e] = evader;
        }
    }

    /// The car: its closing on the nearest evader, less the penalty, plus `capture_reward` on
    /// a capture; each evader: its gain in distance, less `capture_reward` when it is caught.
    fn rewards(&self, before: &[Body], after: &[Body], rewards: &mut [f32]) {
        let (reach, prize) = (self.capture_radius(), self.params.capture_reward);
        let (mut nearest_before, mut nearest_after) = (f32::INFINITY, f32::INFINITY);
        let mut caught = false;
        for e in self.evaders() {
            let (d0, d1) = (
                distance(&before[PURSUER], &before[e]),
                distance(&after[PURSUER], &after[e]),
            );
            nearest_before = nearest_before.min(d0);
            nearest_after = nearest_after.min(d1);
            rewards[e] = d1 - d0;
            if d1 < reach {
                rewards[e] -= prize;
                caught = true;
            }
        }
        rewards[PURSUER] = nearest_before - nearest_after - self.params.penalty;
        if caught {
            rewards[PURSUER] += prize;
        }
    }

    /// Capture when any evader is within l = β·R of the car.
    fn outcome(&self, bodies: &[Body]) -> Outcome {
        let reach = self.capture_radius();
        if self
            .evaders()
            .any(|e| distance(&bodies[PURSUER], &bodies[e]) < reach)
        {
            Outcome::Capture
        } else {
            Outcome::Running
        }
    }

    fn outcomes(&self) -> &'static [Outcome] {
        &[Outcome::Capture, Outcome::Cap]
    }

    fn default_curve(&self) -> DefaultCurve {
        DefaultCurve::Steps
    }

    fn runner(&self) -> usize {
        1
    }

    /// The evaders play for the step cap: a slower body never gets away, it only avoids capture.
    fn runner_goal(&self) -> Outcome {
        Outcome::Cap
    }

    fn distance_names(&self) -> Vec<String> {
        self.evaders()
            .map(|e| format!("distance_{}", self.bodies[e].name))
            .collect()
    }

    fn distances(&self, bodies: &[Body], out: &mut Vec<f32>) {
        out.clear();
        out.extend(
            self.evaders()
                .map(|e| distance(&bodies[PURSUER], &bodies[e])),
        );
    }

    fn wgsl(&self) -> &'static str {
        include_str!("../../shaders/games/chauffeur.wgsl")
    }

    fn gpu_params(&self) -> GpuParams {
        let p = &self.params;
        GpuParams::new("CHAUFFEUR")
            .with("CAPTURE_RADIUS", [self.capture_radius()])
            .with("PENALTY", [p.penalty])
            .with("CAPTURE_REWARD", [p.capture_reward])
            .with("PURSUER_START", p.pursuer_start)
            .with("START_JITTER", [p.start_jitter])
            .with("EVADER_STARTS", p.evader_starts.iter().flatten().copied())
    }
}
