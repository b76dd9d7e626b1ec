// The kernel that trains a batch of trials, the twin of `src/engine/cpu.rs`. Composed after
// the generated header (sizes and buffer layouts, see `src/engine/gpu/layout.rs`), noise.wgsl,
// fuzzy.wgsl, facl.wgsl, games/{body,observation,kinematics}.wgsl, one game's shader, one
// kernel layout of layouts/*.wgsl (`act`, `next_value`, `learn`, `await_weight_updates`,
// `leaves_early`: how a trial's fired rules are spread over invocations, and whether its lanes
// may leave the step loops) and one of weights/*.wgsl (`consequents_load`, `consequents_store`
// and the weight bindings from binding 5 on).
//
// A workgroup holds TRIALS_PER_GROUP trials of LANES_PER_TRIAL lanes each (1 or 2^n, as the
// layout says). Every lane of a trial steps the same game state in its own registers (same
// inputs, same operations, same result). One dispatch runs up to `control.steps` steps;
// finished episodes start the next one in place and leave a record for the host, which drains
// the records between dispatch batches. A trial pauses until the next drain when its record
// slots are full or a recorded episode (trajectory) just ended.

// The outcome codes OUTCOME_*, `is_terminal(outcome)` and the trial statuses STATUS_* come from
// the header.

// `Control` (the uniform of one dispatch) and the word offsets of the headers come from the
// generated header too (`src/engine/gpu/buffers.rs`).

@group(0) @binding(0) var<uniform> control: Control;
@group(0) @binding(1) var<storage, read> params: array<u32>;
@group(0) @binding(2) var<storage, read_write> states: array<u32>;
@group(0) @binding(3) var<storage, read_write> records: array<u32>;
@group(0) @binding(4) var<storage, read_write> trajectories: array<f32>;
// First word of the parameters of this lane's trial.
var<private> trial_block: u32;

fn trial_u32(i: u32) -> u32 {
    return params[trial_block + i];
}

fn trial_f32(i: u32) -> f32 {
    return bitcast<f32>(params[trial_block + i]);
}

fn game_param(i: u32) -> f32 {
    return trial_f32(P_GAME + i);
}

// The stream draws of one trial (cpu.rs `jitter` and `exploration`, the latter over its lanes).
struct TrialStream {
    key: vec2<u32>,
    trial: u32,
}

fn jitter(stream: TrialStream, body: u32, episode: u32) -> vec2<f32> {
    let block = stream_block(stream.key, stream.trial, body, episode, JITTER_STEP);
    return vec2<f32>(symmetric_unit(block.x), symmetric_unit(block.y));
}

fn exploration(stream: TrialStream, body: u32, episode: u32, step: u32) -> f32 {
    return gaussian(stream_block(stream.key, stream.trial, body, episode, step));
}

// WGSL has no isfinite: a float is finite unless its exponent bits are all set.
fn is_finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7F800000u) != 0x7F800000u;
}

fn learner_layout(l: u32, field: u32) -> u32 {
    return STRUCTURE[LAYOUT_LEARNERS + l * LEARNER_LAYOUT_STRIDE + field];
}

fn input_layout(l: u32, i: u32, field: u32) -> u32 {
    return learner_layout(l, L_INPUTS + i * INPUT_LAYOUT_STRIDE + field);
}

fn learner_rule_base(l: u32) -> RuleBase {
    var rule_base: RuleBase;
    rule_base.inputs = learner_layout(l, L_INPUT_COUNT);
    for (var i = 0u; i < MAX_INPUTS; i += 1u) {
        let ranges = P_LEARNERS + l * P_LEARNER_STRIDE + P_RANGES + 2u * i;
        rule_base.grids[i] = InputGrid(input_layout(l, i, I_MFS), trial_f32(ranges), trial_f32(ranges + 1u), input_layout(l, i, I_PERIODIC) == 1u);
        rule_base.strides[i] = input_layout(l, i, I_STRIDE);
    }
    return rule_base;
}

fn learner_hyper(l: u32) -> Hyper {
    let at = P_LEARNERS + l * P_LEARNER_STRIDE;
    return Hyper(trial_f32(at + P_ALPHA0), trial_f32(at + P_BETA0), trial_f32(at + P_GAMMA), trial_f32(at + P_SIGMA0), trial_f32(at + P_ALPHA_DECAY), trial_f32(at + P_BETA_DECAY), trial_f32(at + P_SIGMA_DECAY));
}

// What learner `l` observes: its body and its input features. Read from the structure once per
// dispatch, so that the step loop observes from registers.
struct Observer {
    me: u32,
    inputs: u32,
    features: array<Feature, MAX_INPUTS>,
}

fn learner_observer(l: u32) -> Observer {
    var observer: Observer;
    observer.me = learner_layout(l, L_BODY);
    observer.inputs = learner_layout(l, L_INPUT_COUNT);
    for (var i = 0u; i < INPUTS; i += 1u) {
        observer.features[i] = Feature(input_layout(l, i, I_FEATURE), input_layout(l, i, I_TARGET_KIND), input_layout(l, i, I_TARGET));
    }
    return observer;
}

// Observation of one learner (cpu.rs `observe_and_fire`, before the firing).
fn observe_inputs(observer: Observer, bodies: ptr<function, array<Body, BODIES>>, landmarks: ptr<function, array<vec2<f32>, LANDMARK_SLOTS>>) -> array<f32, MAX_INPUTS> {
    var x: array<f32, MAX_INPUTS>;
    // To the constant INPUTS so that `x` stays in registers (see fuzzy.wgsl `memberships`).
    for (var i = 0u; i < INPUTS; i += 1u) {
        if i < observer.inputs {
            x[i] = observe(observer.features[i], observer.me, bodies, landmarks);
        }
    }
    return x;
}

// The weight slot (one rule's actor and critic, two words) of learner `l`'s first rule in the
// trial whose weights start at word `weight_base`.
fn rules_slot(weight_base: u32, l: u32) -> u32 {
    return (weight_base + learner_layout(l, L_WEIGHT_OFFSET)) / 2u;
}

fn is_recorded(episode: u32) -> bool {
    let first = trial_u32(P_RECORD_LIST);
    for (var k = 0u; k < trial_u32(P_RECORD_COUNT); k += 1u) {
        if params[first + k] == episode {
            return true;
        }
    }
    return false;
}

fn write_trajectory_point(step: u32, bodies: ptr<function, array<Body, BODIES>>) {
    let base = trial_u32(P_TRAJECTORY_SLOT) * control.trajectory_stride + step * 3u * BODIES;
    for (var b = 0u; b < BODIES; b += 1u) {
        let body = (*bodies)[b];
        trajectories[base + 3u * b] = body.x;
        trajectories[base + 3u * b + 1u] = body.y;
        trajectories[base + 3u * b + 2u] = body.heading;
    }
}

// The per-trial constants a dispatch reads once (cpu.rs `load`), so that the step loop runs
// from registers.
fn body_speeds() -> array<f32, BODIES> {
    var speeds: array<f32, BODIES>;
    for (var b = 0u; b < BODIES; b += 1u) {
        speeds[b] = trial_f32(P_BODIES + 2u * b);
    }
    return speeds;
}

fn body_drives() -> array<Drive, BODIES> {
    var drives: array<Drive, BODIES>;
    for (var b = 0u; b < BODIES; b += 1u) {
        drives[b] = Drive(STRUCTURE[LAYOUT_DRIVES + 2u * b], STRUCTURE[LAYOUT_DRIVES + 2u * b + 1u], trial_f32(P_BODIES + 2u * b + 1u));
    }
    return drives;
}

fn trial_landmarks() -> array<vec2<f32>, LANDMARK_SLOTS> {
    var landmarks: array<vec2<f32>, LANDMARK_SLOTS>;
    for (var k = 0u; k < LANDMARK_SLOTS; k += 1u) {
        landmarks[k] = vec2<f32>(trial_f32(P_LANDMARKS + 2u * k), trial_f32(P_LANDMARKS + 2u * k + 1u));
    }
    return landmarks;
}

// Where the last dispatch left the trial (cpu.rs `load` of a trial mid-run).
fn load_bodies(state: u32) -> array<Body, BODIES> {
    var bodies: array<Body, BODIES>;
    for (var b = 0u; b < BODIES; b += 1u) {
        let at = state + S_BODIES + 3u * b;
        bodies[b] = Body(bitcast<f32>(states[at]), bitcast<f32>(states[at + 1u]), bitcast<f32>(states[at + 2u]));
    }
    return bodies;
}

fn load_returns(state: u32) -> array<f32, LEARNERS> {
    var returns: array<f32, LEARNERS>;
    for (var l = 0u; l < LEARNERS; l += 1u) {
        returns[l] = bitcast<f32>(states[state + S_RETURNS + l]);
    }
    return returns;
}

// cpu.rs `start_episode`: the episode's start, its decayed rates, its returns cleared.
fn start_episode(stream: TrialStream, episode: u32, hypers: ptr<function, array<Hyper, LEARNERS>>, bodies: ptr<function, array<Body, BODIES>>, rates: ptr<function, array<Rates, LEARNERS>>, returns: ptr<function, array<f32, LEARNERS>>) {
    start(stream, episode, bodies);
    for (var l = 0u; l < LEARNERS; l += 1u) {
        (*rates)[l] = episode_rates((*hypers)[l], episode);
        (*returns)[l] = 0.0;
    }
}

// cpu.rs `record_episode`: the ended episode's record in slot `slot` of trial `t`.
fn record_episode(t: u32, slot: u32, episode: u32, steps: u32, outcome: u32, returns: ptr<function, array<f32, LEARNERS>>, bodies: ptr<function, array<Body, BODIES>>) {
    let at = control.records_base + (t * control.record_capacity + slot) * RECORD_STRIDE;
    records[at + R_EPISODE] = episode;
    records[at + R_STEPS] = steps;
    records[at + R_OUTCOME] = outcome;
    for (var l = 0u; l < LEARNERS; l += 1u) {
        records[at + R_RETURNS + l] = bitcast<u32>((*returns)[l]);
    }
    var ends: array<f32, DISTANCES>;
    distances(bodies, &ends);
    for (var k = 0u; k < DISTANCES; k += 1u) {
        records[at + R_DISTANCES + k] = bitcast<u32>(ends[k]);
    }
    for (var b = 0u; b < BODIES; b += 1u) {
        records[at + R_BODIES + 3u * b] = bitcast<u32>((*bodies)[b].x);
        records[at + R_BODIES + 3u * b + 1u] = bitcast<u32>((*bodies)[b].y);
        records[at + R_BODIES + 3u * b + 2u] = bitcast<u32>((*bodies)[b].heading);
    }
}

// Whether this invocation's loops all ran to their end. llvmpipe ends every loop of an
// invocation, silently, once its loops have run 65,535 iterations in all since it began
// (gallivm's loop limiter, counted for the whole SIMD vector): the trial's later steps would
// then be wrong. A loop whose trip count the compiler cannot know, run last, comes up short
// exactly when that happened. The host keeps each dispatch's steps under the limit (kernel.rs
// `drains`) and fails if it was hit. (The check must stay a loop that runs: LLVM may compute a
// plain counting loop's result without running it, so its trip count comes from the uniform.)
fn loops_ran_in_full() -> bool {
    var loop_check = 0u;
    for (var i = 0u; i < control.loop_check; i += 1u) {
        loop_check += 1u;
    }
    return loop_check == control.loop_check;
}

// cpu.rs `finish` and what the next dispatch loads: the trial's position, status and returns,
// its record count and pause flag.
fn store_trial(t: u32, episode: u32, step: u32, status: u32, bodies: ptr<function, array<Body, BODIES>>, returns: ptr<function, array<f32, LEARNERS>>, record_count: u32, paused: bool) {
    let state = t * STATE_STRIDE;
    states[state + S_EPISODE] = episode;
    states[state + S_STEP] = step;
    states[state + S_STATUS] = status;
    for (var b = 0u; b < BODIES; b += 1u) {
        let at = state + S_BODIES + 3u * b;
        states[at] = bitcast<u32>((*bodies)[b].x);
        states[at + 1u] = bitcast<u32>((*bodies)[b].y);
        states[at + 2u] = bitcast<u32>((*bodies)[b].heading);
    }
    for (var l = 0u; l < LEARNERS; l += 1u) {
        states[state + S_RETURNS + l] = bitcast<u32>((*returns)[l]);
    }
    records[t] = record_count;
    records[control.batch_trials + t] = select(0u, 1u, paused);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(
    @builtin(local_invocation_index) lane: u32,
    @builtin(workgroup_id) group: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let corner = lane % LANES_PER_TRIAL;
    let local_trial = (group.x + group.y * groups.x) * TRIALS_PER_GROUP + lane / LANES_PER_TRIAL;
    let in_batch = local_trial < control.batch_trials;
    // Lanes past the batch's end mirror its last trial (reads only) so that every lane reaches
    // the barriers of the rule-lanes layout.
    let t = min(local_trial, control.batch_trials - 1u);
    trial_block = t * TRIAL_PARAM_STRIDE;

    let stream = TrialStream(vec2<u32>(trial_u32(P_SEED), trial_u32(P_SEED + 1u)), trial_u32(P_TRIAL));
    let max_steps = trial_u32(P_MAX_STEPS);
    let episodes = trial_u32(P_EPISODES);
    let dt = trial_f32(P_DT);
    var speeds = body_speeds();
    var drives = body_drives();
    var landmarks = trial_landmarks();
    var rule_bases: array<RuleBase, LEARNERS>;
    var hypers: array<Hyper, LEARNERS>;
    var observers: array<Observer, LEARNERS>;
    for (var l = 0u; l < LEARNERS; l += 1u) {
        rule_bases[l] = learner_rule_base(l);
        hypers[l] = learner_hyper(l);
        observers[l] = learner_observer(l);
    }

    let state = t * STATE_STRIDE;
    var episode = states[state + S_EPISODE];
    var step = states[state + S_STEP];
    var status = states[state + S_STATUS];
    var bodies = load_bodies(state);
    var returns = load_returns(state);
    var rates: array<Rates, LEARNERS>;
    for (var l = 0u; l < LEARNERS; l += 1u) {
        rates[l] = episode_rates(hypers[l], episode);
    }
    // The head of `records`: each trial's record count, then its pause flag (set when a
    // recorded episode ended, so that its trajectory survives until the host drains it).
    var record_count = records[t];
    var paused = records[control.batch_trials + t] != 0u;
    var recorded = is_recorded(episode);
    var slots: array<u32, LEARNERS>;
    for (var l = 0u; l < LEARNERS; l += 1u) {
        slots[l] = rules_slot(t * TRIAL_WEIGHT_WORDS, l);
    }
    let waits_for_checkpoint = control.pausing != 0u && step == 0u;
    var live = in_batch && status == STATUS_RUNNING && !paused && !waits_for_checkpoint && record_count < control.record_capacity;

    // Steps run in bursts of STEPS_PER_BURST with only the hot path inside; starting an
    // episode and recording the end of one happen between bursts. A SIMD adapter (lavapipe,
    // and a GPU within a warp) executes every arm of a divergent branch, so rare work inside
    // the step loop would cost every step; a trial whose episode ended waits for the burst's
    // end instead (half a burst per episode on average).
    var ended = false;
    var end_outcome = OUTCOME_CAP;
    // Learner, episode and step of a divergence in this dispatch, stored once at its end.
    var divergence = vec3<u32>(0u);
    var diverged_now = false;
    for (var s = 0u; s < control.steps; s += STEPS_PER_BURST) {
        // A trial that stopped (finished, diverged, paused) stays stopped until the next
        // dispatch; it leaves now unless its lanes must keep meeting the layout's barriers
        // (the layout's `leaves_early`: a constant false where the loops hold barriers, so that
        // these loops stay uniform by construction, as WGSL's uniformity analysis requires).
        if leaves_early(!live) {
            break;
        }
        if live && step == 0u {
            start_episode(stream, episode, &hypers, &bodies, &rates, &returns);
            recorded = is_recorded(episode);
            if TRAJECTORIES && recorded && corner == 0u {
                write_trajectory_point(0u, &bodies);
            }
        }
        var stepping = live;
        for (var k = 0u; k < STEPS_PER_BURST; k += 1u) {
            if leaves_early(!stepping || s + k >= control.steps) {
                break;
            }
            stepping = stepping && s + k < control.steps;

            // Act: u and V with the current weights, exploration noise, all learners at once.
            var values: array<f32, LEARNERS>;
            var noises: array<f32, LEARNERS>;
            var actions: array<f32, BODIES>;
            for (var l = 0u; l < LEARNERS; l += 1u) {
                var x: array<f32, MAX_INPUTS>;
                if stepping {
                    x = observe_inputs(observers[l], &bodies, &landmarks);
                }
                let output = act(lane, corner, l, rule_bases[l], x, slots[l], stepping);
                let body = observers[l].me;
                values[l] = output.y;
                noises[l] = rates[l].sigma * exploration(stream, body, episode, step);
                actions[body] = output.x + noises[l];
            }
            var next: array<Body, BODIES>;
            advance_bodies(&speeds, &drives, &actions, dt, &bodies, &next);
            var reward: array<f32, LEARNERS>;
            rewards(&bodies, &next, &reward);
            let result = outcome(&next);
            let terminal = is_terminal(result);
            if stepping {
                step += 1u;
            }

            // Learn: V(x_{t+1}) with the weights not yet updated, δ, then the fired rules.
            var diverged = false;
            for (var l = 0u; l < LEARNERS; l += 1u) {
                var x_next: array<f32, MAX_INPUTS>;
                if stepping && !terminal {
                    x_next = observe_inputs(observers[l], &next, &landmarks);
                }
                let value_next = next_value(lane, corner, rule_bases[l], x_next, slots[l], stepping && !terminal);
                if stepping && !diverged {
                    let delta = td_error(reward[l], hypers[l].gamma, value_next, values[l]);
                    learn(corner, l, rule_bases[l], rates[l], delta, noises[l], slots[l]);
                    returns[l] += reward[l];
                    let action = actions[observers[l].me];
                    if !(is_finite(delta) && is_finite(returns[l]) && is_finite(action)) {
                        diverged = true;
                        divergence = vec3<u32>(l, episode, step);
                    }
                }
            }
            await_weight_updates();

            if stepping && diverged {
                status = STATUS_DIVERGED;
                diverged_now = true;
                live = false;
                stepping = false;
            } else if stepping {
                bodies = next;
                if TRAJECTORIES && recorded && corner == 0u {
                    write_trajectory_point(step, &bodies);
                }
                if terminal || step >= max_steps {
                    ended = true;
                    end_outcome = select(OUTCOME_CAP, result, terminal);
                    stepping = false;
                }
            }
        }

        if live && ended {
            ended = false;
            if corner == 0u {
                record_episode(t, record_count, episode, step, end_outcome, &returns, &bodies);
            }
            record_count += 1u;
            episode += 1u;
            step = 0u;
            if episode >= episodes {
                status = STATUS_FINISHED;
                live = false;
            } else if recorded || record_count >= control.record_capacity || control.pausing != 0u {
                paused = recorded;
                live = false;
            }
        }
    }

    let loops_cut = !loops_ran_in_full();
    if in_batch && corner == 0u {
        // Kept until the host has seen it: a later dispatch of a finished trial runs no loop.
        if loops_cut {
            states[state + S_LOOPS_CUT] = 1u;
        }
        if diverged_now {
            states[state + S_DIVERGED_LEARNER] = divergence.x;
            states[state + S_DIVERGED_EPISODE] = divergence.y;
            states[state + S_DIVERGED_STEP] = divergence.z;
        }
        store_trial(t, episode, step, status, &bodies, &returns, record_count, paused);
    }
}
