// The kernel that trains a batch of trials, the twin of `src/engine/cpu.rs`. Composed after
// the generated header (sizes and buffer layouts, see `src/engine/gpu/layout.rs`), noise.wgsl,
// fuzzy.wgsl, facl.wgsl, games/{body,observation,kinematics}.wgsl, one game's shader, one
// kernel layout of layouts/*.wgsl (`LaneRules`, `fire_lane`, `lane_sum`, `sum_lanes`,
// `lanes_in_order`, `share_memberships`, `share_updates`, `update_fired_rules`,
// `await_weight_updates`, `leaves_early`: how a trial's fired rules are spread over invocations
// and what a lane keeps of them, how its lanes share a step, and whether they may leave the step
// loops; the rule-lanes layout takes `sum_lanes` and `lanes_in_order` from one of
// layouts/sums/*.wgsl) and one of weights/*.wgsl (`consequents_load`, `consequents_store`).
//
// The composer writes each loop that counts to a shape constant (LEARNERS, INPUTS, MAX_INPUTS,
// BODIES, LANDMARK_SLOTS, DISTANCES) out, a block per trip (unroll.rs), so that the arrays it
// indexes stay in registers: write such loops as `for (var l = 0u; l < LEARNERS; l += 1u) {`
// (any start, `<` or `<=`), without `break` or `continue`.
//
// A workgroup holds TRIALS_PER_GROUP trials of LANES_PER_TRIAL lanes each (1 or 2^n, as the
// layout says). A trial's shared work is done once per step, by its lead lane (lane j of the
// workgroup leads its trial j): observation, memberships, the exploration draw, the game's
// step, rewards, outcome, the TD error and the trial's state and records. Its rule work (firing,
// summing and updating the fired rules) is spread over its segment of LANES_PER_TRIAL lanes; the
// layout hands the memberships and update steps from the lead to the segment and the sums back.
// With one lane per trial a lane is both. One dispatch runs up to `control.steps` steps;
// finished episodes start the next one in place and leave a record for the host, which drains
// the records between dispatch batches. A trial pauses until the next drain when its record
// slots are full or a recorded episode (trajectory) just ended.
//
// `main` is cpu.rs `Batch` for one trial, function for function: `load`, then per step `act`,
// `advance`, `learn` and `end_step`, `start_episode` and `record_episode` where an episode
// starts and ends, and `finish`.

// The outcome codes OUTCOME_*, `is_terminal(outcome)` and the trial statuses STATUS_* come from
// the header.

// So do the bindings (`control`, the uniform of one dispatch; `params`, `states`, `records`,
// `trajectories`, the weights), the word offsets of the headers and of their blocks' sections,
// and `read_hyper` (`src/engine/gpu/buffers.rs`, `layout.rs`).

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

// The stream draws of one trial (cpu.rs `jitter` and `exploration`, the latter over its lanes):
// `exploration` gives the draws of learners 4·block to 4·block + 3 of one step.
struct TrialStream {
    key: vec2<u32>,
    trial: u32,
}

fn jitter(stream: TrialStream, body: u32, episode: u32) -> vec2<f32> {
    let block = stream_block(stream.key, stream.trial, body, episode, JITTER_STEP);
    return vec2<f32>(symmetric_unit(block.x), symmetric_unit(block.y));
}

fn exploration(stream: TrialStream, block: u32, episode: u32, step: u32) -> vec4<f32> {
    return gaussians(stream_block(stream.key, stream.trial, block, episode, step));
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
    return read_hyper(P_LEARNERS + l * P_LEARNER_STRIDE + P_HYPER);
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
        let at = LAYOUT_DRIVES + b * DRIVE_LAYOUT_STRIDE;
        drives[b] = Drive(STRUCTURE[at + D_KIND], STRUCTURE[at + D_TARGET], trial_f32(P_BODIES + 2u * b + 1u));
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

// One trial as its lead steps it through a dispatch (a lane of cpu.rs `Batch`): the
// constants its steps read, its state, and what a step hands from one function to the next.
// The bodies, and the arrays the game's functions take by pointer (speeds, drives, landmarks,
// a step's actions, next bodies and rewards), are `main`'s own variables: WGSL passes a pointer
// only to a whole variable.
struct Trial {
    t: u32,
    stream: TrialStream,
    max_steps: u32,
    // The end of the trial's episode range.
    episodes: u32,
    dt: f32,
    rule_bases: array<RuleBase, LEARNERS>,
    hypers: array<Hyper, LEARNERS>,
    observers: array<Observer, LEARNERS>,
    episode: u32,
    step: u32,
    status: u32,
    rates: array<Rates, LEARNERS>,
    returns: array<f32, LEARNERS>,
    // The head of `records`: the trial's record count, then its pause flag (set when a
    // recorded episode ended, so that its trajectory survives until the host drains it).
    record_count: u32,
    paused: bool,
    recorded: bool,
    // Steps in this dispatch; in this burst.
    live: bool,
    stepping: bool,
    // The step's V and exploration noise per learner (cpu.rs `LearnerLanes::value`, `noise`),
    // its outcome, and whether a learner diverged in it.
    values: array<f32, LEARNERS>,
    noises: array<f32, LEARNERS>,
    outcome: u32,
    diverged: bool,
    // The episode ended in this burst, with this outcome: recorded at the burst's end.
    ended: bool,
    end_outcome: u32,
    // Learner, episode and step of a divergence in this dispatch, stored once at its end.
    divergence: vec3<u32>,
    diverged_now: bool,
}

// What a lane needs for its part of its segment's trial's rules (all of them with one lane
// per trial): the trial's rule bases and weight slots, and its fired rules of the present state
// (cpu.rs `LearnerLanes::fired`).
struct RuleLane {
    corner: u32,
    rule_bases: array<RuleBase, LEARNERS>,
    // The weight slot of each learner's first rule.
    slots: array<u32, LEARNERS>,
    fired: array<LaneRules, LEARNERS>,
}

fn load_rule_lane(t: u32, corner: u32) -> RuleLane {
    trial_block = t * TRIAL_PARAM_STRIDE;
    var rules: RuleLane;
    rules.corner = corner;
    for (var l = 0u; l < LEARNERS; l += 1u) {
        rules.rule_bases[l] = learner_rule_base(l);
        rules.slots[l] = rules_slot(t * TRIAL_WEIGHT_WORDS, l);
    }
    return rules;
}

// The memberships of every learner's state at `bodies` (the lead's), valid when `valid`.
fn observe_memberships(trial: ptr<function, Trial>, bodies: ptr<function, array<Body, BODIES>>, landmarks: ptr<function, array<vec2<f32>, LANDMARK_SLOTS>>, valid: bool) -> StateMemberships {
    var state: StateMemberships;
    state.valid = valid;
    if valid {
        for (var l = 0u; l < LEARNERS; l += 1u) {
            state.m[l] = memberships((*trial).rule_bases[l], observe_inputs((*trial).observers[l], bodies, landmarks));
        }
    }
    return state;
}

// The lane's fired rules of every learner's state at memberships `state` (the firing of cpu.rs
// `observe_and_fire`).
fn fire_learners(rules: ptr<function, RuleLane>, state: StateMemberships) -> array<LaneRules, LEARNERS> {
    var fired: array<LaneRules, LEARNERS>;
    for (var l = 0u; l < LEARNERS; l += 1u) {
        fired[l] = fire_lane((*rules).rule_bases[l], state.m[l], (*rules).corner);
    }
    return fired;
}

// cpu.rs `load`: trial `t` where the last dispatch left it, with its constants (`speeds`,
// `drives` and `landmarks` into the caller's variables); it steps in this dispatch if it is in
// the batch, running, not paused, not waiting for a checkpoint and has record slots left.
fn load(t: u32, in_batch: bool, speeds: ptr<function, array<f32, BODIES>>, drives: ptr<function, array<Drive, BODIES>>, landmarks: ptr<function, array<vec2<f32>, LANDMARK_SLOTS>>, bodies: ptr<function, array<Body, BODIES>>) -> Trial {
    trial_block = t * TRIAL_PARAM_STRIDE;
    var trial: Trial;
    trial.t = t;
    trial.stream = TrialStream(vec2<u32>(trial_u32(P_SEED), trial_u32(P_SEED + 1u)), trial_u32(P_TRIAL));
    trial.max_steps = trial_u32(P_MAX_STEPS);
    trial.episodes = trial_u32(P_EPISODES);
    trial.dt = trial_f32(P_DT);
    *speeds = body_speeds();
    *drives = body_drives();
    *landmarks = trial_landmarks();
    for (var l = 0u; l < LEARNERS; l += 1u) {
        trial.rule_bases[l] = learner_rule_base(l);
        trial.hypers[l] = learner_hyper(l);
        trial.observers[l] = learner_observer(l);
    }

    let state = t * STATE_STRIDE;
    trial.episode = states[state + S_EPISODE];
    trial.step = states[state + S_STEP];
    trial.status = states[state + S_STATUS];
    *bodies = load_bodies(state);
    trial.returns = load_returns(state);
    for (var l = 0u; l < LEARNERS; l += 1u) {
        trial.rates[l] = episode_rates(trial.hypers[l], trial.episode);
    }
    trial.record_count = records.words[control.record_heads + t];
    trial.paused = records.words[control.record_heads + control.batch_trials + t] != 0u;
    trial.recorded = is_recorded(trial.episode);
    let waits_for_checkpoint = control.pausing != 0u && trial.step == 0u;
    trial.live = in_batch && trial.status == STATUS_RUNNING && !trial.paused && !waits_for_checkpoint && trial.record_count < control.record_capacity;
    trial.end_outcome = OUTCOME_CAP;
    return trial;
}

// cpu.rs `start_episode`: the episode's start, its decayed rates, its returns cleared, and the
// first point of its trajectory if it is recorded.
fn start_episode(trial: ptr<function, Trial>, bodies: ptr<function, array<Body, BODIES>>) {
    start((*trial).stream, (*trial).episode, bodies);
    for (var l = 0u; l < LEARNERS; l += 1u) {
        (*trial).rates[l] = episode_rates((*trial).hypers[l], (*trial).episode);
        (*trial).returns[l] = 0.0;
    }
    (*trial).recorded = is_recorded((*trial).episode);
    if TRAJECTORIES && (*trial).recorded {
        write_trajectory_point(0u, bodies);
    }
}

// cpu.rs `act`: u and V with the current weights (summed over the rule lanes) and the
// exploration noise, all learners at once: the actions of the step. One Philox block serves
// four learners (noise.wgsl `exploration_block`): a second is drawn only for a fifth learner.
fn act(trial: ptr<function, Trial>, rules: ptr<function, RuleLane>, lane: u32, actions: ptr<function, array<f32, BODIES>>) {
    // Summed whether or not the state is valid: a branch around the sums costs a SIMD adapter
    // more than they do (12% of the one-lane step, territory 1v1 on lavapipe), and a trial that
    // does not step uses none of them.
    var parts: array<vec2<f32>, LEARNERS>;
    for (var l = 0u; l < LEARNERS; l += 1u) {
        parts[l] = lane_sum((*rules).rule_bases[l], (*rules).fired[l], (*rules).corner, (*rules).slots[l]);
    }
    let outputs = sum_lanes(lane, parts);
    if (*trial).stepping {
        // Block 0 before the loop, later blocks only in a kernel with more learners: a constant
        // condition the compiler folds, where a branch on `l` alone would run the draw's code
        // (masked) at every learner on a SIMD adapter.
        var draws = exploration((*trial).stream, 0u, (*trial).episode, (*trial).step);
        for (var l = 0u; l < LEARNERS; l += 1u) {
            if LEARNERS > GAUSSIANS_PER_BLOCK && l > 0u && l % GAUSSIANS_PER_BLOCK == 0u {
                draws = exploration((*trial).stream, exploration_block(l), (*trial).episode, (*trial).step);
            }
            let body = (*trial).observers[l].me;
            (*trial).values[l] = outputs[l].y;
            (*trial).noises[l] = (*trial).rates[l].sigma * draws[l % GAUSSIANS_PER_BLOCK];
            (*actions)[body] = outputs[l].x + (*trial).noises[l];
        }
    }
}

// cpu.rs `advance`: the bodies moved into `next`; the rewards and the outcome of the transition
// (a stepping trial's lead only).
fn advance(trial: ptr<function, Trial>, speeds: ptr<function, array<f32, BODIES>>, drives: ptr<function, array<Drive, BODIES>>, actions: ptr<function, array<f32, BODIES>>, bodies: ptr<function, array<Body, BODIES>>, next: ptr<function, array<Body, BODIES>>, reward: ptr<function, array<f32, LEARNERS>>) {
    advance_bodies(speeds, drives, actions, (*trial).dt, bodies, next);
    rewards(bodies, next, reward);
    (*trial).outcome = outcome(next);
    (*trial).step += 1u;
}

// cpu.rs `learn`: V(x_{t+1}) with the weights not yet updated (x_{t+1}'s memberships from the
// lead, fired and summed over the rule lanes), δ, then the fired rules of x_t, which x_{t+1}'s
// then replace (the next step's x_t). A trial stops at its first non-finite δ, return or action; its later
// learners keep their weights.
fn learn(trial: ptr<function, Trial>, rules: ptr<function, RuleLane>, lane: u32, next: ptr<function, array<Body, BODIES>>, landmarks: ptr<function, array<vec2<f32>, LANDMARK_SLOTS>>, actions: ptr<function, array<f32, BODIES>>, reward: ptr<function, array<f32, LEARNERS>>) {
    let bootstraps = (*trial).stepping && !is_terminal((*trial).outcome);
    let next_state = share_memberships(lane, observe_memberships(trial, next, landmarks, bootstraps));
    let fired_next = fire_learners(rules, next_state);
    // Summed whether or not x_{t+1} is valid (as in `act`); V(x_{t+1}) = 0 where it is not
    // (a terminal state, or a trial that does not step).
    var parts: array<vec2<f32>, LEARNERS>;
    for (var l = 0u; l < LEARNERS; l += 1u) {
        let value = lane_sum((*rules).rule_bases[l], fired_next[l], (*rules).corner, (*rules).slots[l]).y;
        parts[l] = vec2<f32>(0.0, select(0.0, value, next_state.valid));
    }
    let next_values = sum_lanes(lane, parts);
    (*trial).diverged = false;
    var updates: array<RuleUpdate, LEARNERS>;
    for (var l = 0u; l < LEARNERS; l += 1u) {
        if (*trial).stepping && !(*trial).diverged {
            let delta = td_error((*reward)[l], (*trial).hypers[l].gamma, next_values[l].y, (*trial).values[l]);
            updates[l] = RuleUpdate(td_steps((*trial).rates[l], delta, (*trial).noises[l]), true);
            (*trial).returns[l] += (*reward)[l];
            let action = (*actions)[(*trial).observers[l].me];
            if !(is_finite(delta) && is_finite((*trial).returns[l]) && is_finite(action)) {
                (*trial).diverged = true;
                (*trial).divergence = vec3<u32>(l, (*trial).episode, (*trial).step);
            }
        }
    }
    let mine = share_updates(lane, updates);
    for (var l = 0u; l < LEARNERS; l += 1u) {
        if mine[l].applies {
            update_fired_rules((*rules).corner, (*rules).rule_bases[l], (*rules).fired[l], mine[l].steps, (*rules).slots[l]);
        }
    }
    (*rules).fired = fired_next;
}

// cpu.rs `end_step`: takes the step. A trial that diverged stops; else its bodies move on, a
// recorded episode's trajectory gets its point, and an episode that ended stops the burst for
// the trial, to be recorded at the burst's end (`record_episode`).
fn end_step(trial: ptr<function, Trial>, bodies: ptr<function, array<Body, BODIES>>, next: ptr<function, array<Body, BODIES>>) {
    if (*trial).stepping && (*trial).diverged {
        (*trial).status = STATUS_DIVERGED;
        (*trial).diverged_now = true;
        (*trial).live = false;
        (*trial).stepping = false;
    } else if (*trial).stepping {
        *bodies = *next;
        if TRAJECTORIES && (*trial).recorded {
            write_trajectory_point((*trial).step, bodies);
        }
        let terminal = is_terminal((*trial).outcome);
        if terminal || (*trial).step >= (*trial).max_steps {
            (*trial).ended = true;
            (*trial).end_outcome = select(OUTCOME_CAP, (*trial).outcome, terminal);
            (*trial).stepping = false;
        }
    }
}

// cpu.rs `record_episode`, and what `end_step` does after it there, which the kernel does at the
// end of the burst: the ended episode's record, with its trial, in the drain's next free slot
// (the batch's trials append through one cursor, so the host copies only the slots written),
// then the next episode (which starts at the next burst), or the trial stops: finished, paused
// after a recorded episode, out of record slots, or for a checkpoint. A trial leaves at most
// `record_capacity` records per drain, so the cursor stays within the batch's slots.
fn record_episode(trial: ptr<function, Trial>, bodies: ptr<function, array<Body, BODIES>>) {
    (*trial).ended = false;
    let at = atomicAdd(&records.cursor, 1u) * RECORD_STRIDE;
    records.words[at + R_EPISODE] = (*trial).episode;
    records.words[at + R_STEPS] = (*trial).step;
    records.words[at + R_OUTCOME] = (*trial).end_outcome;
    records.words[at + R_TRIAL] = (*trial).t;
    for (var l = 0u; l < LEARNERS; l += 1u) {
        records.words[at + R_RETURNS + l] = bitcast<u32>((*trial).returns[l]);
    }
    var ends: array<f32, DISTANCES>;
    distances(bodies, &ends);
    for (var k = 0u; k < DISTANCES; k += 1u) {
        records.words[at + R_DISTANCES + k] = bitcast<u32>(ends[k]);
    }
    for (var b = 0u; b < BODIES; b += 1u) {
        records.words[at + R_BODIES + 3u * b] = bitcast<u32>((*bodies)[b].x);
        records.words[at + R_BODIES + 3u * b + 1u] = bitcast<u32>((*bodies)[b].y);
        records.words[at + R_BODIES + 3u * b + 2u] = bitcast<u32>((*bodies)[b].heading);
    }
    (*trial).record_count += 1u;
    (*trial).episode += 1u;
    (*trial).step = 0u;
    if (*trial).episode >= (*trial).episodes {
        (*trial).status = STATUS_FINISHED;
        (*trial).live = false;
    } else if (*trial).recorded || (*trial).record_count >= control.record_capacity || control.pausing != 0u {
        (*trial).paused = (*trial).recorded;
        (*trial).live = false;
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

// cpu.rs `finish`, and what the next dispatch loads: the trial's position, status and returns,
// its record count and pause flag (its head, after the drain's record slots), a divergence,
// whether its loops were cut (the check runs in every invocation, last; a rule lane may sit in
// another SIMD vector than its lead, so each lane marks the trial whose rules it fired) and
// whether its lanes were out of the order the subgroup sums take (`in_order`).
fn finish(trial: ptr<function, Trial>, in_batch: bool, rule_trial: u32, in_order: bool, bodies: ptr<function, array<Body, BODIES>>) {
    // Kept until the host has seen it: a later dispatch of a finished trial runs no loop.
    if !loops_ran_in_full() && rule_trial < control.batch_trials {
        states[rule_trial * STATE_STRIDE + S_LOOPS_CUT] = 1u;
    }
    if !in_order && rule_trial < control.batch_trials {
        states[rule_trial * STATE_STRIDE + S_LANES_OUT_OF_ORDER] = 1u;
    }
    if !in_batch {
        return;
    }
    let t = (*trial).t;
    let state = t * STATE_STRIDE;
    if (*trial).diverged_now {
        states[state + S_DIVERGED_LEARNER] = (*trial).divergence.x;
        states[state + S_DIVERGED_EPISODE] = (*trial).divergence.y;
        states[state + S_DIVERGED_STEP] = (*trial).divergence.z;
    }
    states[state + S_EPISODE] = (*trial).episode;
    states[state + S_STEP] = (*trial).step;
    states[state + S_STATUS] = (*trial).status;
    for (var b = 0u; b < BODIES; b += 1u) {
        let at = state + S_BODIES + 3u * b;
        states[at] = bitcast<u32>((*bodies)[b].x);
        states[at + 1u] = bitcast<u32>((*bodies)[b].y);
        states[at + 2u] = bitcast<u32>((*bodies)[b].heading);
    }
    for (var l = 0u; l < LEARNERS; l += 1u) {
        states[state + S_RETURNS + l] = bitcast<u32>((*trial).returns[l]);
    }
    records.words[control.record_heads + t] = (*trial).record_count;
    records.words[control.record_heads + control.batch_trials + t] = select(0u, 1u, (*trial).paused);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn main(
    @builtin(local_invocation_index) lane: u32,
    @builtin(workgroup_id) group: vec3<u32>,
    @builtin(num_workgroups) groups: vec3<u32>,
) {
    let first = (group.x + group.y * groups.x) * TRIALS_PER_GROUP;
    // The trial whose rules this lane fires (its segment's), and the trial it leads (lanes 0 to
    // TRIALS_PER_GROUP − 1 lead one each; with one lane per trial, the same trial).
    let rule_trial = first + lane / LANES_PER_TRIAL;
    let led_trial = first + min(lane, TRIALS_PER_GROUP - 1u);
    let in_batch = lane < TRIALS_PER_GROUP && led_trial < control.batch_trials;
    // Lanes past the batch's end mirror its last trial (reads only) so that every lane reaches
    // the barriers of the rule-lanes layout.
    let last = control.batch_trials - 1u;
    let in_order = lanes_in_order(lane);
    var rules = load_rule_lane(min(rule_trial, last), lane % LANES_PER_TRIAL);
    var speeds: array<f32, BODIES>;
    var drives: array<Drive, BODIES>;
    var landmarks: array<vec2<f32>, LANDMARK_SLOTS>;
    var bodies: array<Body, BODIES>;
    var trial = load(min(led_trial, last), in_batch, &speeds, &drives, &landmarks, &bodies);

    // Steps run in bursts of STEPS_PER_BURST with only the hot path inside; starting an
    // episode and recording the end of one happen between bursts. A SIMD adapter (lavapipe,
    // and a GPU within a warp) executes every arm of a divergent branch, so rare work inside
    // the step loop would cost every step; a trial whose episode ended waits for the burst's
    // end instead (half a burst per episode on average).
    for (var s = 0u; s < control.steps; s += STEPS_PER_BURST) {
        // A trial that stopped (finished, diverged, paused) stays stopped until the next
        // dispatch; it leaves now unless its lanes must keep meeting the layout's barriers
        // (the layout's `leaves_early`: a constant false where the loops hold barriers, so that
        // these loops stay uniform by construction, as WGSL's uniformity analysis requires).
        if leaves_early(!trial.live) {
            break;
        }
        if trial.live && trial.step == 0u {
            start_episode(&trial, &bodies);
        }
        trial.stepping = trial.live;
        // x_t of the burst's first step; each step then hands on its x_{t+1}.
        rules.fired = fire_learners(&rules, share_memberships(lane, observe_memberships(&trial, &bodies, &landmarks, trial.stepping)));
        for (var k = 0u; k < STEPS_PER_BURST; k += 1u) {
            if leaves_early(!trial.stepping || s + k >= control.steps) {
                break;
            }
            trial.stepping = trial.stepping && s + k < control.steps;
            var actions: array<f32, BODIES>;
            var next: array<Body, BODIES>;
            var reward: array<f32, LEARNERS>;
            act(&trial, &rules, lane, &actions);
            if trial.stepping {
                advance(&trial, &speeds, &drives, &actions, &bodies, &next, &reward);
            }
            learn(&trial, &rules, lane, &next, &landmarks, &actions, &reward);
            await_weight_updates();
            end_step(&trial, &bodies, &next);
        }
        if trial.live && trial.ended {
            record_episode(&trial, &bodies);
        }
    }
    finish(&trial, in_batch, rule_trial, in_order, &bodies);
}
