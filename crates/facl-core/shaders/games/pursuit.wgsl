// Pursuit–evasion (§4.1), the twin of `src/games/pursuit.rs`: body 0 is the evader, bodies
// 1.. are pure-pursuit pursuers. Parameters are read with `game_param` at the offsets that
// `Pursuit::gpu_params` names (`PURSUIT_*`, in the generated header); `jitter` and
// `game_param` are the kernel's.

const EVADER: u32 = 0u;

fn start(stream: TrialStream, episode: u32, bodies: ptr<function, array<Body, BODIES>>) {
    let spread = game_param(PURSUIT_START_JITTER);
    let at = PURSUIT_EVADER_START;
    let evader = jittered_start(vec2<f32>(game_param(at), game_param(at + 1u)), game_param(at + 2u), spread, jitter(stream, EVADER, episode));
    (*bodies)[EVADER] = evader;
    for (var b = 1u; b < BODIES; b += 1u) {
        let start = PURSUIT_PURSUER_STARTS + 2u * (b - 1u);
        (*bodies)[b] = start_facing(vec2<f32>(game_param(start), game_param(start + 1u)), spread, jitter(stream, b, episode), evader);
    }
}

// `Game::steer`'s default: no body of this game is the game's to move (the kernel's
// advance_bodies names `steer` for every game).
fn steer(b: u32, before: ptr<function, array<Body, BODIES>>, dt: f32) -> Body {
    return (*before)[b];
}

fn rewards(before: ptr<function, array<Body, BODIES>>, after: ptr<function, array<Body, BODIES>>, out: ptr<function, array<f32, LEARNERS>>) {
    var gained = 0.0;
    for (var b = 1u; b < BODIES; b += 1u) {
        gained += distance((*after)[EVADER], (*after)[b]) - distance((*before)[EVADER], (*before)[b]);
    }
    (*out)[0] = gained - game_param(PURSUIT_PENALTY);
}

fn outcome(bodies: ptr<function, array<Body, BODIES>>) -> u32 {
    // The largest finite f32 (f32::MAX), by its bits: the decimal 3.4028235e38 lies above it
    // and only rounds to it, which Tint rejects as not representable.
    var nearest = bitcast<f32>(0x7f7fffffu);
    for (var b = 1u; b < BODIES; b += 1u) {
        nearest = min(nearest, distance((*bodies)[EVADER], (*bodies)[b]));
    }
    if nearest < game_param(PURSUIT_CAPTURE_RADIUS) {
        return OUTCOME_CAPTURE;
    }
    if nearest > game_param(PURSUIT_ESCAPE_RADIUS) {
        return OUTCOME_ESCAPE;
    }
    return OUTCOME_RUNNING;
}

fn distances(bodies: ptr<function, array<Body, BODIES>>, out: ptr<function, array<f32, DISTANCES>>) {
    for (var b = 1u; b < BODIES; b += 1u) {
        (*out)[b - 1u] = distance((*bodies)[EVADER], (*bodies)[b]);
    }
}
