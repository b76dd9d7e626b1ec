// Unicycle kinematics (eq. 33), the twin of `src/games/kinematics.rs`. Needs from the composed
// header BODIES and the codes DRIVE_*; composed after `shaders/math.wgsl` (`sin_cos`,
// `polar_angle`) and body.wgsl.

fn advance_turn_rate(body: ptr<function, Body>, speed: f32, turn_rate: f32, dt: f32) {
    let mid = sin_cos((*body).heading + 0.5 * turn_rate * dt);
    (*body).x += speed * mid.y * dt;
    (*body).y += speed * mid.x * dt;
    (*body).heading = wrap_angle((*body).heading + turn_rate * dt);
}

fn advance_heading(body: ptr<function, Body>, speed: f32, heading: f32, dt: f32) {
    (*body).heading = wrap_angle(heading);
    let along = sin_cos((*body).heading);
    (*body).x += speed * along.y * dt;
    (*body).y += speed * along.x * dt;
}

// Pure pursuit: move straight at (x, y), the heading set to that line of sight; the unit vector
// comes from the offset itself. A body already at the point keeps its heading.
fn advance_toward(body: ptr<function, Body>, speed: f32, x: f32, y: f32, dt: f32) {
    let offset = vec2<f32>(x - (*body).x, y - (*body).y);
    let d = length(offset);
    if d > 0.0 {
        (*body).heading = polar_angle(offset.x, offset.y);
        (*body).x += speed * (offset.x / d) * dt;
        (*body).y += speed * (offset.y / d) * dt;
    } else {
        advance_heading(body, speed, (*body).heading, dt);
    }
}

// Moves every body one step from `before` into `after`; scripted bodies aim at `before`, and
// the game's own (DRIVE_SCRIPTED) are moved by its `steer`.
fn advance_bodies(
    speeds: ptr<function, array<f32, BODIES>>,
    drives: ptr<function, array<Drive, BODIES>>,
    actions: ptr<function, array<f32, BODIES>>,
    dt: f32,
    before: ptr<function, array<Body, BODIES>>,
    after: ptr<function, array<Body, BODIES>>,
) {
    for (var b = 0u; b < BODIES; b += 1u) {
        var body = (*before)[b];
        let drive = (*drives)[b];
        switch drive.kind {
            case DRIVE_TURN_RATE: {
                let omega = clamp((*actions)[b], -drive.max_turn_rate, drive.max_turn_rate);
                advance_turn_rate(&body, (*speeds)[b], omega, dt);
            }
            case DRIVE_HEADING: {
                advance_heading(&body, (*speeds)[b], (*actions)[b], dt);
            }
            case DRIVE_SCRIPTED: {
                body = steer(b, before, dt);
            }
            case DRIVE_PURE_PURSUIT, default: {
                let pursued = (*before)[drive.subject];
                advance_toward(&body, (*speeds)[b], pursued.x, pursued.y, dt);
            }
        }
        (*after)[b] = body;
    }
}
