//! One FACL step on the GPU, with the kernel's own WGSL functions in each kernel layout, against
//! the CPU functions.

mod common;

use facl::engine::gpu::KernelLayout;
use facl::facl::{self as learning, Rates};
use facl::fuzzy::{self, Consequents, FiredRules, InputGrid, MAX_INPUTS, RuleBase};
use facl::noise;

fn rule_base() -> RuleBase {
    let grid = |name: &str, mfs, lo, hi| InputGrid {
        name: name.into(),
        mfs,
        lo,
        hi,
    };
    RuleBase::new(vec![
        grid("dx", 7, -40.0, 40.0),
        grid("dy", 7, -40.0, 40.0),
        grid("heading", 10, -std::f32::consts::PI, std::f32::consts::PI),
    ])
}

fn close(a: f32, b: f32, what: &str) {
    // Relative 1e-5 of the larger magnitude (floor 1e-6): the rule-lanes layouts sum u and V
    // as a tree, and the GPU may fuse multiply-adds; everything else is the same f32 arithmetic.
    let scale = a.abs().max(b.abs()).max(0.1);
    assert!((a - b).abs() <= 1e-5 * scale, "{what}: cpu {a} gpu {b}");
}

/// u, V, V(x_{t+1}), δ and the updated weights agree, and exactly the fired rules change, in
/// every kernel layout (1, 2, 4 and 8 lanes per trial).
#[test]
fn one_step_matches_the_cpu() {
    let Some(gpu) = common::gpu() else { return };
    for layout in KernelLayout::all(rule_base().fired_count()) {
        one_step_matches_the_cpu_in(&gpu, layout);
    }
}

fn one_step_matches_the_cpu_in(gpu: &facl::engine::gpu::Gpu, layout: KernelLayout) {
    let rb = rule_base();
    let n = rb.inputs.len();
    let fired_count = rb.fired_count();
    let lanes = layout.lanes_per_trial();
    let header = format!(
        "const WORKGROUP_SIZE: u32 = {lanes}u;\nconst LANES_PER_TRIAL: u32 = {lanes}u;\n\
         const INPUTS: u32 = {n}u;\nconst FIRED_RULES: u32 = {fired_count}u;\nconst LEARNERS: u32 = 1u;\n"
    );
    let source = [
        header.as_str(),
        include_str!("../shaders/fuzzy.wgsl"),
        include_str!("../shaders/facl.wgsl"),
        layout.wgsl(),
        include_str!("shaders/step_probe.wgsl"),
    ]
    .join("\n");

    // Weights and states from the stream, so that every fired rule has its own value.
    let key = noise::seed_key(7);
    let draw = |i: u32| noise::symmetric_unit(noise::stream_block(key, i, 0, 0, 0)[0]);
    let rules: Vec<Consequents> = (0..rb.rules as u32)
        .map(|i| Consequents {
            actor: 2.0 * draw(i),
            critic: -5.0 * draw(i + 10_000),
        })
        .collect();
    let x = [5.3f32, -12.25, 0.7];
    let x_next = [5.1f32, -12.0, 0.95];
    let (reward, gamma, noise_term) = (-0.17f32, 0.25f32, 1.3f32);
    let rates = Rates {
        alpha: 0.1 * 0.999f32.powi(3),
        beta: 0.05 * 0.995f32.powi(3),
        sigma: 0.0,
    };

    let mut input = vec![n as u32];
    for i in 0..MAX_INPUTS {
        match rb.inputs.get(i) {
            Some(g) => input.extend([g.mfs, rb.strides[i], g.lo.to_bits(), g.hi.to_bits()]),
            None => input.extend([2, 0, 0f32.to_bits(), 1f32.to_bits()]),
        }
    }
    for state in [&x, &x_next] {
        input.extend((0..MAX_INPUTS).map(|i| state.get(i).copied().unwrap_or(0.0).to_bits()));
    }
    input.extend([reward, gamma, rates.alpha, rates.beta, noise_term].map(f32::to_bits));
    let weights: Vec<u32> = bytemuck::cast_slice(&rules).to_vec();
    let out = common::run_probe(gpu, &source, &[&input], &[&weights, &[0u32; 4]], 1);
    let (gpu_weights, gpu_out) = (&out[0], &out[1]);

    let mut fired = FiredRules::for_rule_base(&rb);
    let mut fired_next = FiredRules::for_rule_base(&rb);
    fuzzy::fire(&rb, &x, &mut fired);
    fuzzy::fire(&rb, &x_next, &mut fired_next);
    let [outputs] = fuzzy::evaluate(&fired, &rules);
    let (u, value) = (outputs.actor, outputs.critic);
    let [next] = fuzzy::evaluate(&fired_next, &rules);
    let next_value = next.critic;
    let delta = learning::td_error(reward, gamma, next_value, value);
    let what = |name: &str| format!("{name} ({layout:?})");
    let scalars = gpu_out;
    close(u, f32::from_bits(scalars[0]), &what("u"));
    close(value, f32::from_bits(scalars[1]), &what("V"));
    close(next_value, f32::from_bits(scalars[2]), &what("V(x_t+1)"));
    close(delta, f32::from_bits(scalars[3]), &what("delta"));

    let mut cpu_rules = rules.clone();
    learning::update(
        &fired,
        &[learning::td_steps(&rates, delta, noise_term)],
        &mut cpu_rules,
    );
    let mut changed = 0;
    for r in 0..rb.rules {
        let (gpu_actor, gpu_critic) = (
            f32::from_bits(gpu_weights[2 * r]),
            f32::from_bits(gpu_weights[2 * r + 1]),
        );
        close(cpu_rules[r].actor, gpu_actor, &what("actor weight"));
        close(cpu_rules[r].critic, gpu_critic, &what("critic weight"));
        let gpu_changed = gpu_critic != rules[r].critic;
        assert_eq!(
            gpu_changed,
            fired.index.contains(&(r as u32)),
            "rule {r} ({layout:?}): only the fired rules change"
        );
        changed += usize::from(gpu_changed);
    }
    assert_eq!(changed, fired_count, "{layout:?}: every fired rule changes");
}
