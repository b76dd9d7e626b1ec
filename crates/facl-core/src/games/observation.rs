//! The observation features a learner's inputs measure from its own body (eq. 36's offsets,
//! distances, bearings and headings), against a body or a landmark. The twin of
//! `shaders/games/observation.wgsl`.

use super::body::{BodyLanes, Landmark, length, wrap_angle};
use crate::math;

/// What an observation feature is measured against.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reference {
    /// The body of this index in `Game::bodies` (an opponent, a fellow guard).
    Body(usize),
    /// The landmark of this index in `Game::landmarks` (the territory's centre).
    Landmark(usize),
}

/// One input of a learner's controllers, measured from its own body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Feature {
    /// `x_other − x_self` (the paper's "Manhattan distance w.r.t. x-axis").
    Dx(Reference),
    /// `y_other − y_self`.
    Dy(Reference),
    /// Euclidean distance to the target.
    Distance(Reference),
    /// Angle of the line of sight to the target w.r.t. the x-axis (θ_T of §4.2).
    Bearing(Reference),
    /// Own heading w.r.t. the x-axis (θ_hd of §4.1).
    Heading,
    /// Angle of the line of sight to the target w.r.t. the learner's own heading, `bearing −
    /// heading` wrapped to [−π, π] (`wrap_angle`): 0 dead ahead, positive to the left.
    RelativeBearing(Reference),
    /// Where body `b` sees the learner w.r.t. `b`'s own heading: `bearing` from `b` to the
    /// learner minus `b`'s heading, wrapped to [−π, π] (the aspect angle: 0 dead ahead of `b`,
    /// positive to its left). With the distance, the learner's position in `b`'s frame.
    Aspect(usize),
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
    let offsets = |target: Reference| {
        let (x, y) = match target {
            Reference::Body(b) => (bodies[b].x, bodies[b].y),
            Reference::Landmark(m) => ([landmarks[m].x; W], [landmarks[m].y; W]),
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
        Feature::RelativeBearing(t) => {
            let (dx, dy) = offsets(t);
            for l in 0..W {
                out[l] = wrap_angle(math::polar_angle(dx[l], dy[l]) - own.heading[l]);
            }
        }
        Feature::Aspect(b) => {
            let (dx, dy) = offsets(Reference::Body(b));
            let viewer = bodies[b].heading;
            for l in 0..W {
                out[l] = wrap_angle(math::polar_angle(-dx[l], -dy[l]) - viewer[l]);
            }
        }
    }
    out
}
