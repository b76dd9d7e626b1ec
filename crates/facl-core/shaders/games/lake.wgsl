// The lady in the lake, the twin of `src/games/lake.rs`: body 0 is the lady (the learner),
// body 1 the runner this shader moves along the shore (`steer`). Parameters are read with
// `game_param` at the offsets that `Lake::gpu_params` names (`LAKE_*`, in the generated
// header); `jitter` and `game_param` are the kernel's.

const LADY: u32 = 0u;
const RUNNER: u32 = 1u;

// Her angular distance from the runner seen from the centre, in [0, π].
fn gap(lady: Body, runner: Body) -> f32 {
    return abs(wrap_angle(polar_angle(lady.x, lady.y) - polar_angle(runner.x, runner.y)));
}

fn shore_step(runner: Body, chased: Body, radius: f32, speed: f32, dt: f32) -> Body {
    let at = polar_angle(runner.x, runner.y);
    let ahead = wrap_angle(polar_angle(chased.x, chased.y) - at);
    let reach = speed * dt / radius;
    let turn = clamp(ahead, -reach, reach);
    let angle = at + turn;
    let along = sin_cos(angle);
    let heading = select(wrap_angle(angle + select(-0.5, 0.5, turn > 0.0) * PI), runner.heading, turn == 0.0);
    return Body(radius * along.y, radius * along.x, heading);
}

fn start(stream: TrialStream, episode: u32, bodies: ptr<function, array<Body, BODIES>>) {
    let at = LAKE_LADY_START;
    var lady = jittered_start(vec2<f32>(game_param(at), game_param(at + 1u)), 0.0, game_param(LAKE_START_JITTER), jitter(stream, LADY, episode));
    lady.heading = polar_angle(lady.x, lady.y);
    (*bodies)[LADY] = lady;
    let angle = game_param(LAKE_RUNNER_START);
    let along = sin_cos(angle);
    let radius = game_param(LAKE_RADIUS);
    (*bodies)[RUNNER] = Body(radius * along.y, radius * along.x, wrap_angle(angle + 0.5 * PI));
}

fn steer(b: u32, before: ptr<function, array<Body, BODIES>>, dt: f32) -> Body {
    return shore_step((*before)[b], (*before)[LADY], game_param(LAKE_RADIUS), game_param(LAKE_RUNNER_SPEED), dt);
}

fn rewards(before: ptr<function, array<Body, BODIES>>, after: ptr<function, array<Body, BODIES>>, out: ptr<function, array<f32, LEARNERS>>) {
    let lady = (*after)[LADY];
    let was = (*before)[LADY];
    let gained = gap(lady, (*after)[RUNNER]) - gap(was, (*before)[RUNNER]);
    let out_by = length(vec2<f32>(lady.x, lady.y)) - length(vec2<f32>(was.x, was.y));
    var reward = game_param(LAKE_GAP_WEIGHT) * gained / PI + game_param(LAKE_SHORE_WEIGHT) * out_by / game_param(LAKE_RADIUS) - game_param(LAKE_PENALTY);
    switch outcome(after) {
        case OUTCOME_ESCAPE: {
            reward += game_param(LAKE_ESCAPE_REWARD);
        }
        case OUTCOME_CAPTURE: {
            reward -= game_param(LAKE_ESCAPE_REWARD);
        }
        default: {}
    }
    (*out)[0] = reward;
}

fn outcome(bodies: ptr<function, array<Body, BODIES>>) -> u32 {
    let lady = (*bodies)[LADY];
    if length(vec2<f32>(lady.x, lady.y)) < game_param(LAKE_RADIUS) {
        return OUTCOME_RUNNING;
    }
    if distance(lady, (*bodies)[RUNNER]) < game_param(LAKE_CAPTURE_RADIUS) {
        return OUTCOME_CAPTURE;
    }
    return OUTCOME_ESCAPE;
}

fn distances(bodies: ptr<function, array<Body, BODIES>>, out: ptr<function, array<f32, DISTANCES>>) {
    let lady = (*bodies)[LADY];
    (*out)[0] = distance(lady, (*bodies)[RUNNER]);
    (*out)[1] = length(vec2<f32>(lady.x, lady.y));
}
