//! Guarding a territory (paper §4.2): one invader and any number of guards, all learning.
//! Mirrored by `shaders/games/territory.wgsl`.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::{
    Body, BodySpec, DefaultCurve, Game, GpuParams, Landmark, Outcome, Role, Zone, distance,
    jittered_start, line_of_sight, start_facing,
};
use crate::error::{KeyError, check};

/// The `[game]` table of a territory config; defaults are the paper's 1 vs 1 source task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerritoryParams {
    pub invader_speed: f32,
    pub guard_speed: f32,
    pub territory_centre: [f32; 2],
    /// The invader reaches the territory when inside this radius of its centre.
    pub territory_radius: f32,
    /// A guard captures the invader when within this distance.
    pub capture_radius: f32,
    pub invader_start: [f32; 2],
    /// One `[x, y]` per guard; guards are named `guard1`, `guard2`, … in this order.
    pub guard_starts: Vec<[f32; 2]>,
    /// Weight `D` of the invader's approach to the territory (eqs. 39, 41).
    pub invader_territory_weight: f32,
    /// Weights `J1, J2, …` of the invader's distance to each guard (eqs. 39, 41), one per guard.
    pub invader_guard_weights: Vec<f32>,
    /// Weight `P` of a guard's approach to the invader (eq. 40).
    pub guard_invader_weight: f32,
    /// Weight `M` of a guard's approach to the territory (eq. 40).
    pub guard_territory_weight: f32,
    pub start_jitter: f32,
}

impl Default for TerritoryParams {
    fn default() -> Self {
        Self {
            invader_speed: 1.3,
            guard_speed: 1.0,
            territory_centre: [0.0, 0.0],
            territory_radius: 1.0,
            capture_radius: 1.0,
            invader_start: [-15.0, 10.0],
            guard_starts: vec![[2.0, 0.0]],
            invader_territory_weight: 3.0,
            invader_guard_weights: vec![1.0],
            guard_invader_weight: 1.1,
            guard_territory_weight: 1.0,
            start_jitter: 0.0,
        }
    }
}

const INVADER: usize = 0;

#[derive(Clone, Debug, PartialEq)]
pub struct Territory {
    pub params: TerritoryParams,
    bodies: Vec<BodySpec>,
    landmarks: Vec<Landmark>,
}

impl Territory {
    pub fn new(params: TerritoryParams) -> Self {
        let mut bodies = vec![BodySpec {
            name: "invader".into(),
            speed: params.invader_speed,
            role: Role::Learner,
        }];
        bodies.extend((0..params.guard_starts.len()).map(|g| BodySpec {
            name: format!("guard{}", g + 1),
            speed: params.guard_speed,
            role: Role::Learner,
        }));
        let landmarks = vec![Landmark {
            name: "territory".into(),
            x: params.territory_centre[0],
            y: params.territory_centre[1],
        }];
        Self {
            params,
            bodies,
            landmarks,
        }
    }

    fn guards(&self) -> std::ops::Range<usize> {
        1..self.bodies.len()
    }

    fn to_territory(&self, body: &Body) -> f32 {
        let [cx, cy] = self.params.territory_centre;
        super::length(cx - body.x, cy - body.y)
    }
}

impl Game for Territory {
    fn bodies(&self) -> &[BodySpec] {
        &self.bodies
    }

    fn describe(&self) -> String {
        let guards = self.bodies.len() - 1;
        let plural = if guards == 1 { "" } else { "s" };
        format!("guarding a territory, {guards} guard{plural} against 1 invader")
    }

    fn landmarks(&self) -> &[Landmark] {
        &self.landmarks
    }

    fn validate(&self) -> Result<(), KeyError> {
        let p = &self.params;
        check::positive("invader_speed", p.invader_speed)?;
        check::positive("guard_speed", p.guard_speed)?;
        check::positive("territory_radius", p.territory_radius)?;
        check::positive("capture_radius", p.capture_radius)?;
        check::all_finite("territory_centre", &p.territory_centre)?;
        check::all_finite("invader_start", &p.invader_start)?;
        check::non_negative("start_jitter", p.start_jitter)?;
        for (key, value) in [
            ("invader_territory_weight", p.invader_territory_weight),
            ("guard_invader_weight", p.guard_invader_weight),
            ("guard_territory_weight", p.guard_territory_weight),
        ] {
            check::finite(key, value)?;
        }
        if p.guard_starts.is_empty() {
            return Err(KeyError::new("guard_starts", "needs at least one [x, y]"));
        }
        for (i, start) in p.guard_starts.iter().enumerate() {
            check::all_finite(&format!("guard_starts[{i}]"), start)?;
        }
        if p.invader_guard_weights.len() != p.guard_starts.len() {
            return Err(KeyError::new(
                "invader_guard_weights",
                format!(
                    "needs one weight per guard ({} guards, {} weights)",
                    p.guard_starts.len(),
                    p.invader_guard_weights.len()
                ),
            ));
        }
        check::all_finite("invader_guard_weights", &p.invader_guard_weights)
    }

    /// Headings start toward the opponent: the invader toward guard 1, each guard toward the invader.
    fn start(&self, jitter: &mut dyn FnMut(usize) -> [f32; 2], bodies: &mut [Body]) {
        let p = &self.params;
        let invader = jittered_start(p.invader_start, 0.0, p.start_jitter, jitter(INVADER));
        for (b, &start) in self.guards().zip(&p.guard_starts) {
            bodies[b] = start_facing(start, p.start_jitter, jitter(b), &invader);
        }
        bodies[INVADER] = invader;
        bodies[INVADER].heading = line_of_sight(&bodies[INVADER], bodies[1].x, bodies[1].y);
    }

    /// Invader: eq. 39/41, `D·(approach to territory) − Σ J_g·(approach to guard g)`.
    /// Guard g: eq. 40, `P·(approach to invader) + M·(approach to territory)`.
    fn rewards(&self, before: &[Body], after: &[Body], rewards: &mut [f32]) {
        let p = &self.params;
        let territory_gain =
            self.to_territory(&before[INVADER]) - self.to_territory(&after[INVADER]);
        let mut invader = p.invader_territory_weight * territory_gain;
        for (g, weight) in self.guards().zip(&p.invader_guard_weights) {
            let closing =
                distance(&before[INVADER], &before[g]) - distance(&after[INVADER], &after[g]);
            invader -= weight * closing;
            rewards[g] = p.guard_invader_weight * closing
                + p.guard_territory_weight
                    * (self.to_territory(&before[g]) - self.to_territory(&after[g]));
        }
        rewards[INVADER] = invader;
    }

    /// A capture wins over a reach in the same step: the guard got there first along the step.
    fn outcome(&self, bodies: &[Body]) -> Outcome {
        let captured = self
            .guards()
            .any(|g| distance(&bodies[INVADER], &bodies[g]) < self.params.capture_radius);
        if captured {
            Outcome::Capture
        } else if self.to_territory(&bodies[INVADER]) < self.params.territory_radius {
            Outcome::Reach
        } else {
            Outcome::Running
        }
    }

    fn outcomes(&self) -> &'static [Outcome] {
        &[Outcome::Capture, Outcome::Reach, Outcome::Cap]
    }

    /// Steps per episode, as the paper plots the territory game (Figs. 13/14).
    fn default_curve(&self) -> DefaultCurve {
        DefaultCurve::Steps
    }

    fn runner_goal(&self) -> Outcome {
        Outcome::Reach
    }

    fn runner(&self) -> usize {
        INVADER
    }

    fn capture_point(&self) -> Option<[f64; 2]> {
        rational_capture_point(&self.params).map(|p| [p.x, p.y])
    }

    fn zones(&self) -> Vec<Zone> {
        let [x, y] = self.params.territory_centre;
        vec![Zone {
            name: "territory".into(),
            centre: [f64::from(x), f64::from(y)],
            radius: f64::from(self.params.territory_radius),
        }]
    }

    fn distance_names(&self) -> Vec<String> {
        let mut names = vec!["distance_territory".to_string()];
        names.extend(
            self.guards()
                .map(|g| format!("distance_{}", self.bodies[g].name)),
        );
        names
    }

    fn distances(&self, bodies: &[Body], out: &mut Vec<f32>) {
        out.clear();
        out.push(self.to_territory(&bodies[INVADER]));
        out.extend(
            self.guards()
                .map(|g| distance(&bodies[INVADER], &bodies[g])),
        );
    }

    fn wgsl(&self) -> &'static str {
        include_str!("../../shaders/games/territory.wgsl")
    }

    fn gpu_params(&self) -> GpuParams {
        let p = &self.params;
        GpuParams::new("TERRITORY")
            .with("CENTRE", p.territory_centre)
            .with("RADIUS", [p.territory_radius])
            .with("CAPTURE_RADIUS", [p.capture_radius])
            .with("INVADER_START", p.invader_start)
            .with("START_JITTER", [p.start_jitter])
            .with("INVADER_TERRITORY_WEIGHT", [p.invader_territory_weight])
            .with("GUARD_INVADER_WEIGHT", [p.guard_invader_weight])
            .with("GUARD_TERRITORY_WEIGHT", [p.guard_territory_weight])
            .with("GUARD_STARTS", p.guard_starts.iter().flatten().copied())
            // One `J` (eq. 39) per guard.
            .with(
                "INVADER_GUARD_WEIGHTS",
                p.invader_guard_weights.iter().copied(),
            )
    }
}

/// The Apollonius circle of an evader at `e` (speed `v_e`) and a pursuer at `p` (speed `v_p`):
/// the points both reach at the same time. Returns `(centre, radius)`; with `α = v_e / v_p < 1`
/// it is centred at `(e − α²p)/(1 − α²)` with radius `α|e − p|/(1 − α²)`. For a faster evader
/// (`α > 1`) the roles swap: the circle is that of the pursuer against the evader.
pub fn apollonius_circle(
    e: Vector2<f64>,
    v_e: f64,
    p: Vector2<f64>,
    v_p: f64,
) -> (Vector2<f64>, f64) {
    let (near, far, ratio) = if v_e < v_p {
        (e, p, v_e / v_p)
    } else {
        (p, e, v_p / v_e)
    };
    let a2 = ratio * ratio;
    let centre = (near - far * a2) / (1.0 - a2);
    (centre, ratio * (near - far).norm() / (1.0 - a2))
}

/// The capture point of rational play for the configured starts (jitter ignored, point capture):
/// the point of the invader's dominance region nearest the territory centre, or `None` when the
/// territory itself lies in that region (rational play ends in a reach) or the speeds are equal
/// (the Apollonius circles degenerate into lines).
///
/// The invader's region is where it arrives strictly before every guard: the intersection, over
/// guards, of the outside of each guard's Apollonius disc (invader faster) or of its inside
/// (invader slower). With one guard it is the point of that disc nearest the centre. With
/// several, taking one guard's point would be wrong: the point of the nearer disc lies inside the
/// other guard's disc, and even the farther one may lie inside the other disc. The nearest point of the
/// region lies on its boundary, made of arcs of the circles: the distance to the centre along an
/// arc is least either at the circle's own nearest point or at an arc's end, an intersection of
/// two circles. So the candidates are each circle's nearest point and every pairwise
/// intersection, kept when they lie in the region, and the nearest one wins.
pub fn rational_capture_point(params: &TerritoryParams) -> Option<Vector2<f64>> {
    let v_i = f64::from(params.invader_speed);
    let v_g = f64::from(params.guard_speed);
    if v_i == v_g {
        return None;
    }
    let point = |p: [f32; 2]| Vector2::new(f64::from(p[0]), f64::from(p[1]));
    let invader = point(params.invader_start);
    let territory = point(params.territory_centre);
    let circles: Vec<_> = params
        .guard_starts
        .iter()
        .map(|&g| apollonius_circle(invader, v_i, point(g), v_g))
        .collect();
    let tolerance = 1e-9 * circles.iter().map(|c| c.1).fold(1.0, f64::max);
    // A faster invader owns the outside of each disc, a slower one the inside.
    let invader_owns = |p: Vector2<f64>, strict: bool| {
        circles.iter().all(|(c, r)| {
            let outside = (p - c).norm() - r;
            let margin = if strict { -tolerance } else { tolerance };
            if v_i > v_g {
                outside > -margin
            } else {
                -outside > -margin
            }
        })
    };
    if invader_owns(territory, true) {
        return None;
    }
    let mut candidates: Vec<Vector2<f64>> = circles
        .iter()
        .filter_map(|(c, r)| {
            let towards = territory - c;
            (towards.norm() > 0.0).then(|| c + towards.normalize() * *r)
        })
        .collect();
    for (i, &(c1, r1)) in circles.iter().enumerate() {
        for &(c2, r2) in &circles[i + 1..] {
            candidates.extend(circle_intersections(c1, r1, c2, r2));
        }
    }
    candidates
        .into_iter()
        .filter(|&p| invader_owns(p, false))
        .min_by(|a, b| (a - territory).norm().total_cmp(&(b - territory).norm()))
}

fn circle_intersections(c1: Vector2<f64>, r1: f64, c2: Vector2<f64>, r2: f64) -> Vec<Vector2<f64>> {
    let d = (c2 - c1).norm();
    if d == 0.0 || d > r1 + r2 || d < (r1 - r2).abs() {
        return Vec::new();
    }
    let along = (d * d + r1 * r1 - r2 * r2) / (2.0 * d);
    let half_chord = (r1 * r1 - along * along).max(0.0).sqrt();
    let axis = (c2 - c1) / d;
    let normal = Vector2::new(-axis.y, axis.x);
    let foot = c1 + axis * along;
    vec![foot + normal * half_chord, foot - normal * half_chord]
}
