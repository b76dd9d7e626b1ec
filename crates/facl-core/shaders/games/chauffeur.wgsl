// The homicidal chauffeur, the twin of `src/games/chauffeur.rs`: body 0 is the car (the
// pursuer), bodies 1.. the evaders, all learners (learner index = body index). Parameters are
// read with `game_param` at the offsets that `Chauffeur::gpu_params` names (`CHAUFFEUR_*`, in
// the generated header); `jitter` and `game_param` are the kernel's.

const PURSUER: u32 = 0u;

fn start(stream: TrialStream, episode: u32, bodies: ptr<function, array<Body, BODIES>>) {
    let spread = game_param(CHAUFFEUR_START_JITTER);
    let at = CHAUFFEUR_PURSUER_START;
    let car = jittered_start(vec2<f32>(game_param(at), game_param(at + 1u)), game_param(at + 2u), spread, jitter(stream, PURSUER, episode));
    (*bodies)[PURSUER] = car;
    for (var e = 1u; e < BODIES; e += 1u) {
        let start = CHAUFFEUR_EVADER_STARTS + 2u * (e - 1u);
        var evader = jittered_start(vec2<f32>(game_param(start), game_param(start + 1u)), 0.0, spread, jitter(stream, e, episode));
        evader.heading = line_of_sight(car, evader.x, evader.y);
        (*bodies)[e] = evader;
    }
}

// `Game::steer`'s default: no body of this game is the game's to move (the kernel's
// advance_bodies names `steer` for every game).
fn steer(b: u32, before: ptr<function, array<Body, BODIES>>, dt: f32) -> Body {
    return (*before)[b];
}

fn rewards(before: ptr<function, array<Body, BODIES>>, after: ptr<function, array<Body, BODIES>>, out: ptr<function, array<f32, LEARNERS>>) {
    let reach = game_param(CHAUFFEUR_CAPTURE_RADIUS);
    let prize = game_param(CHAUFFEUR_CAPTURE_REWARD);
    // The largest finite f32 (f32::MAX) by its bits, as pursuit.wgsl's `outcome`.
    var nearest_before = bitcast<f32>(0x7f7fffffu);
    var nearest_after = bitcast<f32>(0x7f7fffffu);
    var caught = false;
    for (var e = 1u; e < BODIES; e += 1u) {
        let d0 = distance((*before)[PURSUER], (*before)[e]);
        let d1 = distance((*after)[PURSUER], (*after)[e]);
        nearest_before = min(nearest_before, d0);
        nearest_after = min(nearest_after, d1);
        (*out)[e] = d1 - d0;
        if d1 < reach {
            (*out)[e] -= prize;
            caught = true;
        }
    }
    (*out)[PURSUER] = nearest_before - nearest_after - game_param(CHAUFFEUR_PENALTY);
    if caught {
        (*out)[PURSUER] += prize;
    }
}

fn outcome(bodies: ptr<function, array<Body, BODIES>>) -> u32 {
    for (var e = 1u; e < BODIES; e += 1u) {
        if distance((*bodies)[PURSUER], (*bodies)[e]) < game_param(CHAUFFEUR_CAPTURE_RADIUS) {
            return OUTCOME_CAPTURE;
        }
    }
    return OUTCOME_RUNNING;
}

fn distances(bodies: ptr<function, array<Body, BODIES>>, out: ptr<function, array<f32, DISTANCES>>) {
    for (var e = 1u; e < BODIES; e += 1u) {
        (*out)[e - 1u] = distance((*bodies)[PURSUER], (*bodies)[e]);
    }
}
