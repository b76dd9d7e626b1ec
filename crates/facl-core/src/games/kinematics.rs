//! Unicycle kinematics (eq. 33): one RK2 step for a turn-rate control, a heading control and
//! pure pursuit, and the step of every body of a game. The twin of
//! `shaders/games/kinematics.wgsl`.

use super::Game;
use super::body::{Body, BodyLanes, Drive, lane_bodies, length, wrap_angle};
use crate::math;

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

/// Moves every body of `game` one step from `before` into `after`, in each lane.
/// `actions[b·W + l]` is the action of learner body `b` in lane `l` (ignored for scripted bodies,
/// which aim at the state at the start of the step; the game's own, `Drive::Scripted`, are moved
/// by `Game::steer`). The drive is the same in every lane, so each lane loop is one
/// straight-line SIMD loop.
#[inline(always)] // into the engine's AVX2 build of the step (engine::cpu)
pub fn advance_bodies<const W: usize>(
    game: &dyn Game,
    drives: &[Drive],
    actions: &[f32],
    dt: f32,
    before: &[BodyLanes<W>],
    after: &mut [BodyLanes<W>],
) {
    let (actions, _) = actions.as_chunks::<W>();
    for (b, (spec, drive)) in game.bodies().iter().zip(drives).enumerate() {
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
            Drive::Scripted => {
                let mut lane = vec![Body::default(); before.len()];
                for l in 0..W {
                    lane_bodies(before, l, &mut lane);
                    body.set_lane(l, game.steer(b, &lane, dt));
                }
            }
        }
        after[b] = body;
    }
}
