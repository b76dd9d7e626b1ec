// Guarding a territory (§4.2), the twin of `src/games/territory.rs`: body 0 is the invader,
// bodies 1.. are guards, all learners (learner index = body index). Parameters are read with
// `game_param` at the offsets that `Territory::gpu_params` names (`TERRITORY_*`, in the
// generated header); `jitter` and `game_param` are the kernel's.

const INVADER: u32 = 0u;

// Guard g's weight J_g.
fn invader_guard_weight(guard: u32) -> f32 {
    return game_param(TERRITORY_INVADER_GUARD_WEIGHTS + guard - 1u);
}

fn to_territory(body: Body) -> f32 {
    return length(vec2<f32>(game_param(TERRITORY_CENTRE) - body.x, game_param(TERRITORY_CENTRE + 1u) - body.y));
}

fn start(stream: TrialStream, episode: u32, bodies: ptr<function, array<Body, BODIES>>) {
    let spread = game_param(TERRITORY_START_JITTER);
    let at = TERRITORY_INVADER_START;
    let invader = jittered_start(vec2<f32>(game_param(at), game_param(at + 1u)), 0.0, spread, jitter(stream, INVADER, episode));
    for (var g = 1u; g < BODIES; g += 1u) {
        let start = TERRITORY_GUARD_STARTS + 2u * (g - 1u);
        (*bodies)[g] = start_facing(vec2<f32>(game_param(start), game_param(start + 1u)), spread, jitter(stream, g, episode), invader);
    }
    (*bodies)[INVADER] = invader;
    let first_guard = (*bodies)[1];
    (*bodies)[INVADER].heading = line_of_sight(invader, first_guard.x, first_guard.y);
}

// `Game::steer`'s default: no body of this game is the game's to move (the kernel's
// advance_bodies names `steer` for every game).
fn steer(b: u32, before: ptr<function, array<Body, BODIES>>, dt: f32) -> Body {
    return (*before)[b];
}

fn rewards(before: ptr<function, array<Body, BODIES>>, after: ptr<function, array<Body, BODIES>>, out: ptr<function, array<f32, LEARNERS>>) {
    let territory_gain = to_territory((*before)[INVADER]) - to_territory((*after)[INVADER]);
    var invader = game_param(TERRITORY_INVADER_TERRITORY_WEIGHT) * territory_gain;
    for (var g = 1u; g < BODIES; g += 1u) {
        let closing = distance((*before)[INVADER], (*before)[g]) - distance((*after)[INVADER], (*after)[g]);
        invader -= invader_guard_weight(g) * closing;
        (*out)[g] = game_param(TERRITORY_GUARD_INVADER_WEIGHT) * closing
            + game_param(TERRITORY_GUARD_TERRITORY_WEIGHT) * (to_territory((*before)[g]) - to_territory((*after)[g]));
    }
    (*out)[INVADER] = invader;
}

fn outcome(bodies: ptr<function, array<Body, BODIES>>) -> u32 {
    for (var g = 1u; g < BODIES; g += 1u) {
        if distance((*bodies)[INVADER], (*bodies)[g]) < game_param(TERRITORY_CAPTURE_RADIUS) {
            return OUTCOME_CAPTURE;
        }
    }
    if to_territory((*bodies)[INVADER]) < game_param(TERRITORY_RADIUS) {
        return OUTCOME_REACH;
    }
    return OUTCOME_RUNNING;
}

fn distances(bodies: ptr<function, array<Body, BODIES>>, out: ptr<function, array<f32, DISTANCES>>) {
    (*out)[0] = to_territory((*bodies)[INVADER]);
    for (var g = 1u; g < BODIES; g += 1u) {
        (*out)[g] = distance((*bodies)[INVADER], (*bodies)[g]);
    }
}
