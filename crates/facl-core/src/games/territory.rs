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
    /// The invader's constant speed, distance units per second; by default faster than the
    /// guards, without which the game would be trivial.
    pub invader_speed: f32,
    /// Every guard's constant speed, distance units per second.
    pub guard_speed: f32,
    /// Centre `[x, y]` of the territory disc: the landmark `territory` that inputs and rewards
    /// measure to.
    pub territory_centre: [f32; 2],
    /// The invader reaches the territory when inside this radius of its centre.
    pub territory_radius: f32,
    /// A guard captures the invader when within this distance.
    pub capture_radius: f32,
    /// The invader's start `[x, y]`; its heading starts toward guard 1.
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
    /// Half-width of the uniform square jitter added to every start position per episode (0: the
    /// same starts every episode).
    pub start_jitter: f32,
    /// Which rational capture point reports measure captures from (`rational_capture_point`):
    /// capture at a point (Apollonius circles, the default) or within `capture_radius`.
    #[serde(skip_serializing_if = "CapturePoint::is_default")]
    pub capture_point: CapturePoint,
}

/// The geometry of `rational_capture_point`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CapturePoint {
    /// A guard captures at a point: the invader's dominance region is bounded by Apollonius
    /// circles (the analysis of the paper's ref. 32, cited in §4.2; `capture_radius` plays no
    /// part).
    #[default]
    Apollonius,
    /// A guard captures within `capture_radius`: the region is bounded by Cartesian ovals
    /// (`oval_capture_point`).
    CaptureRadius,
}

impl CapturePoint {
    fn is_default(&self) -> bool {
        *self == Self::default()
    }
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
            capture_point: CapturePoint::Apollonius,
        }
    }
}

const INVADER: usize = 0;

/// Guarding a territory (§4.2): body 0 is the learning invader, bodies 1, 2, … the learning guards,
/// and the territory's centre is a landmark; rewards are eqs. 39–41.
#[derive(Clone, Debug, PartialEq)]
pub struct Territory {
    /// The `[game]` table the game was built from.
    pub params: TerritoryParams,
    bodies: Vec<BodySpec>,
    landmarks: Vec<Landmark>,
}

impl Territory {
    /// The game of a `[game]` table: the invader (body 0), then one guard per `guard_starts` entry
    /// (`guard1`, `guard2`, …), and the landmark `territory`.
    pub fn new(params: TerritoryParams) -> Self {
        let mut bodies = vec![BodySpec {
            name: "invader".into(),
            speed: params.invader_speed,
            role: Role::Learner,
            max_turn_rate: f32::INFINITY,
        }];
        bodies.extend((0..params.guard_starts.len()).map(|g| BodySpec {
            name: format!("guard{}", g + 1),
            speed: params.guard_speed,
            role: Role::Learner,
            max_turn_rate: f32::INFINITY,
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

    fn capture_point_rule(&self) -> &'static str {
        match self.params.capture_point {
            CapturePoint::Apollonius => {
                "the point of the invader's dominance region (where it arrives before every guard: \
                 outside each guard's Apollonius disc when the invader is faster) nearest the \
                 territory centre, for the configured starts, ignoring start jitter and the capture \
                 radius; with several guards it is found on the boundary of the union of their \
                 discs, not per guard"
            }
            CapturePoint::CaptureRadius => {
                "the point of the invader's dominance region (where it arrives before any guard \
                 comes within the capture radius: |p − I|/v_I < (|p − G| − r_c)/v_G for every guard, \
                 bounded by Cartesian ovals) nearest the territory centre, for the configured \
                 starts, ignoring start jitter (`[game] capture_point = \"capture_radius\"`)"
            }
        }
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

/// The capture point of rational play for the configured starts (jitter ignored), in the geometry
/// `params.capture_point` names: `apollonius_capture_point` (capture at a point) or
/// `oval_capture_point` with the configured `capture_radius`.
pub fn rational_capture_point(params: &TerritoryParams) -> Option<Vector2<f64>> {
    match params.capture_point {
        CapturePoint::Apollonius => apollonius_capture_point(params),
        CapturePoint::CaptureRadius => oval_capture_point(params, f64::from(params.capture_radius)),
    }
}

/// The speeds and unjittered starts the rational capture points are found from, in f64;
/// `None` when the speeds are equal (no dominance region has a boundary).
struct Starts {
    v_i: f64,
    v_g: f64,
    invader: Vector2<f64>,
    territory: Vector2<f64>,
    guards: Vec<Vector2<f64>>,
}

impl Starts {
    fn of(params: &TerritoryParams) -> Option<Self> {
        let (v_i, v_g) = (
            f64::from(params.invader_speed),
            f64::from(params.guard_speed),
        );
        let point = |p: [f32; 2]| Vector2::new(f64::from(p[0]), f64::from(p[1]));
        (v_i != v_g).then(|| Self {
            v_i,
            v_g,
            invader: point(params.invader_start),
            territory: point(params.territory_centre),
            guards: params.guard_starts.iter().map(|&g| point(g)).collect(),
        })
    }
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
pub fn apollonius_capture_point(params: &TerritoryParams) -> Option<Vector2<f64>> {
    let Starts {
        v_i,
        v_g,
        invader,
        territory,
        guards,
    } = Starts::of(params)?;
    let circles: Vec<_> = guards
        .iter()
        .map(|&g| apollonius_circle(invader, v_i, g, v_g))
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

/// The capture point of rational play when a guard captures within `capture_radius` `r_c` of the
/// invader (jitter ignored): the point of the closure of the invader's dominance region nearest
/// the territory centre `T`, or `None` when `T` lies in the region (rational play ends in a
/// reach), the speeds are equal, or a guard starts within `r_c` of the invader (the region is
/// empty). With `r_c = 0` it is `apollonius_capture_point`'s (to rounding).
///
/// The invader at `I` (speed `v_I`) reaches `p` before guard `G_k` (speed `v_G`) comes within
/// `r_c` of it iff
///
/// ```text
/// |p − I| / v_I  <  (|p − G_k| − r_c) / v_G        for every guard k,
/// ```
///
/// the dominance region. Its boundary for one guard, `|p − G_k| = r_c + κ|p − I|` with
/// `κ = v_G / v_I`, is a Cartesian oval (the Apollonius circle when `r_c = 0`). In polar
/// coordinates about the slower body it is one radius per direction `u = (cos θ, sin θ)`:
///
/// - invader faster (`κ < 1`), about the guard, `p = G + ρu`, `b = u·(I − G)`, `D = |I − G|`:
///   `(1 − κ²)ρ² − 2(r_c − κ²b)ρ + (r_c² − κ²D²) = 0`, the larger root (the guard's zone is
///   `ρ < ρ(θ)`, the invader owns the outside);
/// - invader slower (`κ > 1`), about the invader, `p = I + su`, `b = u·(G − I)`:
///   `(κ² − 1)s² + 2(b + κr_c)s − (D² − r_c²) = 0`, the positive root (the invader owns
///   `s < s(θ)`).
///
/// (Along each such ray the margin `(|p − G| − r_c)/v_G − |p − I|/v_I` is monotonic, so the root
/// is unique; squaring adds only a root with `|p − G| − r_c < 0` or `s < 0`.) With several guards
/// the region is the intersection, and its nearest point to `T` lies on its boundary: at a point
/// of one oval where the distance to `T` is stationary along it (`(p − T)` normal to the oval) or
/// at a corner where two ovals cross. Each oval is sampled at 4,096 directions; every sign change
/// of the stationarity condition `(p − T)·t(p)` (`t` the tangent) and of another guard's margin is
/// refined by bisection in `θ` to rounding, and the candidates in the closed region (every margin
/// ≥ −1e-9 of the geometry's time scale) compete by distance to `T`, with the best sample.
pub fn oval_capture_point(params: &TerritoryParams, capture_radius: f64) -> Option<Vector2<f64>> {
    let Starts {
        v_i,
        v_g,
        invader,
        territory,
        guards,
    } = Starts::of(params)?;
    let r_c = capture_radius;
    if guards.iter().any(|g| (invader - g).norm() <= r_c) {
        return None;
    }
    let ovals: Vec<Oval> = guards
        .iter()
        .map(|&guard| Oval {
            invader,
            guard,
            v_i,
            v_g,
            r_c,
        })
        .collect();
    let scale = guards
        .iter()
        .chain([&territory])
        .map(|g| (invader - g).norm() + r_c)
        .fold(1.0, f64::max);
    let tolerance = 1e-9 * scale / v_i.min(v_g);
    let owns = |p: Vector2<f64>, margin: f64| ovals.iter().all(|o| o.margin(p) > margin);
    if owns(territory, tolerance) {
        return None;
    }
    const SAMPLES: usize = 4096;
    let mut candidates = Vec::new();
    for (k, oval) in ovals.iter().enumerate() {
        let theta = |n: usize| std::f64::consts::TAU * n as f64 / SAMPLES as f64;
        let points: Vec<Vector2<f64>> = (0..=SAMPLES).map(|n| oval.at(theta(n))).collect();
        candidates.extend(points.iter().copied());
        // Where the distance to T is stationary along the oval, and where the other ovals cross it.
        let stationary = |t: f64| oval.stationarity(oval.at(t), territory);
        candidates.extend(sign_changes(SAMPLES, theta, &stationary).map(|t| oval.at(t)));
        for (j, other) in ovals.iter().enumerate() {
            if j != k {
                let crossing = |t: f64| other.margin(oval.at(t));
                candidates.extend(sign_changes(SAMPLES, theta, &crossing).map(|t| oval.at(t)));
            }
        }
    }
    candidates
        .into_iter()
        .filter(|&p| owns(p, -tolerance))
        .min_by(|a, b| (a - territory).norm().total_cmp(&(b - territory).norm()))
}

/// The dominance boundary of the invader against one guard (`oval_capture_point`).
struct Oval {
    invader: Vector2<f64>,
    guard: Vector2<f64>,
    v_i: f64,
    v_g: f64,
    r_c: f64,
}

impl Oval {
    /// The guard's time to come within `r_c` of `p` less the invader's time to reach it:
    /// positive where the invader gets there first.
    fn margin(&self, p: Vector2<f64>) -> f64 {
        ((p - self.guard).norm() - self.r_c) / self.v_g - (p - self.invader).norm() / self.v_i
    }

    /// The boundary point in direction `theta` from the slower body (the larger root of the guard's
    /// quadratic, or the positive root of the invader's; see `oval_capture_point`), each root in
    /// the form without cancellation.
    fn at(&self, theta: f64) -> Vector2<f64> {
        let u = Vector2::new(theta.cos(), theta.sin());
        let d2 = (self.invader - self.guard).norm_squared();
        let r_c = self.r_c;
        if self.v_i > self.v_g {
            let k2 = (self.v_g / self.v_i).powi(2);
            let (a, h, c) = (
                1.0 - k2,
                r_c - k2 * u.dot(&(self.invader - self.guard)),
                r_c * r_c - k2 * d2,
            );
            let root = (h * h - a * c).max(0.0).sqrt();
            let rho = if h >= 0.0 {
                (h + root) / a
            } else {
                c / (h - root)
            };
            self.guard + u * rho
        } else {
            let k = self.v_g / self.v_i;
            let (a, h, c) = (
                k * k - 1.0,
                u.dot(&(self.guard - self.invader)) + k * r_c,
                d2 - r_c * r_c,
            );
            let root = (h * h + a * c).max(0.0).sqrt();
            let s = if h > 0.0 {
                c / (h + root)
            } else {
                (root - h) / a
            };
            self.invader + u * s
        }
    }

    /// `(p − T)` along the oval's tangent at `p`: zero where the distance to `T` is stationary.
    fn stationarity(&self, p: Vector2<f64>, territory: Vector2<f64>) -> f64 {
        let to_guard = p - self.guard;
        let to_invader = p - self.invader;
        let normal =
            to_guard / (to_guard.norm() * self.v_g) - to_invader / (to_invader.norm() * self.v_i);
        (p - territory).dot(&Vector2::new(-normal.y, normal.x))
    }
}

/// The roots of `f` between consecutive samples `theta(n)`, `theta(n + 1)` where its sign
/// changes, each refined by bisection until the interval stops shrinking.
fn sign_changes<'a>(
    samples: usize,
    theta: impl Fn(usize) -> f64 + 'a,
    f: &'a dyn Fn(f64) -> f64,
) -> impl Iterator<Item = f64> + 'a {
    (0..samples).filter_map(move |n| {
        let (mut a, mut b) = (theta(n), theta(n + 1));
        let (fa, fb) = (f(a), f(b));
        if fa == 0.0 {
            return Some(a);
        }
        if fa.signum() == fb.signum() {
            return None;
        }
        let negative_at_a = fa < 0.0;
        for _ in 0..100 {
            let mid = 0.5 * (a + b);
            if mid <= a || mid >= b {
                break;
            }
            if (f(mid) < 0.0) == negative_at_a {
                a = mid;
            } else {
                b = mid;
            }
        }
        Some(0.5 * (a + b))
    })
}
