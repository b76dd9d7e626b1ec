// Bodies on the plane and the plane's geometry, the twin of `src/games/body.rs`. Composed after
// `shaders/math.wgsl` (`polar_angle`, `PI`, `TAU`).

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
