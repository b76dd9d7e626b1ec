// Bodies on the plane with unicycle kinematics (eq. 33) and the observation features, the twin of
// `src/games/mod.rs`. Needs from the composed header: BODIES, LANDMARK_SLOTS and the codes
// DRIVE_*, FEATURE_* and TARGET_*; composed after
// `shaders/math.wgsl` (`sin_cos`, `polar_angle`, `PI`, `TAU`).

struct Body {
    x: f32,
    y: f32,
    heading: f32,
}

// How a body is steered: kind DRIVE_*, the pursued body, the turn-rate limit.
struct Drive {
    kind: u32,
    subject: u32,
    max_turn_rate: f32,
}

// One input feature: kind FEATURE_*, measured against a body or a landmark (TARGET_*).
struct Feature {
    kind: u32,
    subject_kind: u32,
    subject: u32,
}

fn wrap_angle(angle: f32) -> f32 {
    let wrapped = angle - TAU * floor((angle + PI) / TAU);
    return select(wrapped, wrapped - TAU, wrapped > PI);
}

fn distance(a: Body, b: Body) -> f32 {
    return length(vec2<f32>(b.x - a.x, b.y - a.y));
}

fn line_of_sight(viewer: Body, x: f32, y: f32) -> f32 {
    return polar_angle(x - viewer.x, y - viewer.y);
}

// A body at `start` displaced by `spread` times the episode's start jitter, with `heading`.
fn jittered_start(start: vec2<f32>, heading: f32, spread: f32, draws: vec2<f32>) -> Body {
    return Body(start.x + spread * draws.x, start.y + spread * draws.y, heading);
}

// A jittered start whose heading points at `toward`.
fn start_facing(start: vec2<f32>, spread: f32, draws: vec2<f32>, toward: Body) -> Body {
    var body = jittered_start(start, 0.0, spread, draws);
    body.heading = line_of_sight(body, toward.x, toward.y);
    return body;
}

fn target_point(feature: Feature, bodies: ptr<function, array<Body, BODIES>>, landmarks: ptr<function, array<vec2<f32>, LANDMARK_SLOTS>>) -> vec2<f32> {
    switch feature.subject_kind {
        case TARGET_LANDMARK: {
            return (*landmarks)[feature.subject];
        }
        case TARGET_BODY, default: {
            let body = (*bodies)[feature.subject];
            return vec2<f32>(body.x, body.y);
        }
    }
}

fn observe(feature: Feature, me: u32, bodies: ptr<function, array<Body, BODIES>>, landmarks: ptr<function, array<vec2<f32>, LANDMARK_SLOTS>>) -> f32 {
    let own = (*bodies)[me];
    if feature.kind == FEATURE_HEADING {
        return own.heading;
    }
    let point = target_point(feature, bodies, landmarks);
    switch feature.kind {
        case FEATURE_DX: {
            return point.x - own.x;
        }
        case FEATURE_DY: {
            return point.y - own.y;
        }
        case FEATURE_DISTANCE: {
            return length(point - vec2<f32>(own.x, own.y));
        }
        case FEATURE_BEARING, default: {
            return line_of_sight(own, point.x, point.y);
        }
    }
}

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

// Moves every body one step from `before` into `after`; scripted bodies aim at `before`.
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
            case DRIVE_PURE_PURSUIT, default: {
                let pursued = (*before)[drive.subject];
                advance_toward(&body, (*speeds)[b], pursued.x, pursued.y, dt);
            }
        }
        (*after)[b] = body;
    }
}
