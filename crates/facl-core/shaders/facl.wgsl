// Fuzzy Actor-Critic Learning (Algorithm 1, eqs. 2, 8, 12) and the per-episode decay, the twin
// of `src/facl.rs`. `update_rule` is one rule of one lane of Rust's `update` loop; a kernel layout
// calls it for each fired rule an invocation holds. Needs `consequents_load` and `consequents_store`
// from the composition (shaders/weights/*.wgsl), and `Hyper`, which the generated header defines
// from Rust's `facl::Hyper`.

struct Rates {
    alpha: f32,
    beta: f32,
    sigma: f32,
}

// `base^exponent` by binary powering, the product order of Rust's `f32::powi` (compiler-rt's
// `__powisf2`), so that the decayed rates agree bit for bit. WGSL has no `powi`.
fn powi(base: f32, exponent: u32) -> f32 {
    var result = 1.0;
    var factor = base;
    var e = exponent;
    loop {
        if (e & 1u) == 1u {
            result *= factor;
        }
        e /= 2u;
        if e == 0u {
            break;
        }
        factor *= factor;
    }
    return result;
}

fn episode_rates(hyper: Hyper, episode: u32) -> Rates {
    return Rates(
        hyper.alpha0 * powi(hyper.alpha_decay, episode),
        hyper.beta0 * powi(hyper.beta_decay, episode),
        hyper.sigma0 * powi(hyper.sigma_decay, episode),
    );
}

fn td_error(reward: f32, gamma: f32, next_value: f32, value: f32) -> f32 {
    return reward + gamma * next_value - value;
}

// The steps of the actor (eq. 8) and critic (eq. 12) updates before the firing strength:
// (β δ ε, α δ), with `noise` the exploration term ε = a_t − u_t.
fn td_steps(rates: Rates, delta: f32, noise: f32) -> vec2<f32> {
    return vec2<f32>(rates.beta * delta * noise, rates.alpha * delta);
}

// One learner's update from a trial's lead (trials.wgsl `learn`): its `td_steps`, and whether
// its fired rules take them (the trial stepped and no earlier learner diverged).
struct RuleUpdate {
    steps: vec2<f32>,
    applies: bool,
}

// The updated (actor, critic) consequents of one fired rule: k += steps · Φ.
fn update(fired: FiredRule, steps: vec2<f32>, consequents: vec2<f32>) -> vec2<f32> {
    return consequents + steps * fired.strength;
}

// Updates one fired rule of a controller whose rules start at weight slot `rules_at`.
fn update_rule(fired: FiredRule, steps: vec2<f32>, rules_at: u32) {
    let slot = rules_at + fired.index;
    consequents_store(slot, update(fired, steps, consequents_load(slot)));
}
