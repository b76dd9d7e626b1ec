//! One FACL step on the GPU, with the kernel's own WGSL functions in each kernel layout, against
//! the CPU functions.

mod common;

use facl_core::engine::gpu::{self, KernelLayout};
use facl_core::facl::{self as learning, Rates};
use facl_core::fuzzy::{self, Consequents, FiredRules, InputGrid, MAX_INPUTS, RuleBase};
use facl_core::noise;

use common::wgsl_accuracy::{
    ROUNDED_ULPS, ULP, degree_error, multiply_add_error, strength_error, weighted_mean_error,
};

/// The pursuit evader's rule base; `periodic`: its heading input is periodic.
fn rule_base(periodic: bool) -> RuleBase {
    let grid = |name: &str, mfs, lo, hi, periodic| InputGrid {
        name: name.into(),
        mfs,
        lo,
        hi,
        periodic,
    };
    let pi = std::f32::consts::PI;
    RuleBase::new(vec![
        grid("dx", 7, -40.0, 40.0, false),
        grid("dy", 7, -40.0, 40.0, false),
        grid("heading", 10, -pi, pi, periodic),
    ])
}

/// `cpu` and `gpu` differ by at most `bound` (what WGSL allows, `common::wgsl_accuracy`).
fn within(cpu: f32, gpu: f32, bound: f32, what: &str) {
    assert!(
        (cpu - gpu).abs() <= bound,
        "{what}: cpu {cpu} gpu {gpu}, differ by {:e} > WGSL's bound {bound:e}",
        (cpu - gpu).abs()
    );
}

/// u, V, V(x_{t+1}), δ and the updated weights agree within what WGSL allows, and the rules
/// the CPU fires change, in every kernel layout (1, 2, 4 and 8 lanes per trial): at a generic
/// state, and at one on MF centres and the heading's ±π ends, where a GPU's division may put
/// an input on the neighbouring pair of MFs (the rule the CPU fires with degree 0 swapped for
/// one the GPU fires with degree 0).
#[test]
fn one_step_matches_the_cpu() {
    let Some(gpu) = common::gpu() else { return };
    let pi = std::f32::consts::PI;
    let generic = ([5.3f32, -12.25, 0.7], [5.1f32, -12.0, 0.95]);
    let on_centres = ([0.0f32, 80.0 / 6.0 - 40.0, pi], [40.0f32, 0.0, -pi]);
    for (x, x_next) in [generic, on_centres] {
        for (layout, cluster) in layouts(&gpu, rule_base(false).fired_count()) {
            one_step_matches_the_cpu_in(&gpu, &rule_base(false), layout, cluster, x, x_next);
        }
    }
}

/// A periodic heading (10 MFs on the ring, centres −π + k·π/5): states in the seam's gap, where
/// MFs 9 and 0 fire, at ±π (MF 0's centre) and past π (wrapped), in every layout.
#[test]
fn one_step_matches_the_cpu_with_a_periodic_input() {
    let Some(gpu) = common::gpu() else { return };
    let pi = std::f32::consts::PI;
    let seam = ([5.3f32, -12.25, 3.0], [5.1f32, -12.0, -3.05]);
    let ends = ([0.0f32, 80.0 / 6.0 - 40.0, pi], [40.0f32, 0.0, -pi]);
    let wrapped = (
        [-7.5f32, 30.0, 0.7 + 2.0 * pi],
        [12.0f32, 3.5, -2.9 - 2.0 * pi],
    );
    for (x, x_next) in [seam, ends, wrapped] {
        for (layout, cluster) in layouts(&gpu, rule_base(true).fired_count()) {
            one_step_matches_the_cpu_in(&gpu, &rule_base(true), layout, cluster, x, x_next);
        }
    }
}

/// Every layout for `fired_rules` rules, the rule lanes summing by the workgroup tree and, where
/// the adapter has subgroups, by them (`Variant::subgroup_cluster`).
fn layouts(gpu: &gpu::Gpu, fired_rules: usize) -> Vec<(KernelLayout, Option<usize>)> {
    let subgroup_size = gpu.model().subgroup_size;
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        assert!(subgroup_size.is_some(), "lavapipe has subgroups");
    }
    let mut layouts: Vec<_> = KernelLayout::all(fired_rules)
        .into_iter()
        .flat_map(|layout| {
            [None, subgroup_size].map(|size| (layout, gpu::Variant::subgroup_cluster(layout, size)))
        })
        .collect();
    // A layout that sums by neither (one lane, or no subgroups) has its two entries side by side.
    layouts.dedup();
    layouts
}

fn one_step_matches_the_cpu_in(
    gpu: &facl_core::engine::gpu::Gpu,
    rb: &RuleBase,
    layout: KernelLayout,
    subgroup_cluster: Option<usize>,
    x: [f32; 3],
    x_next: [f32; 3],
) {
    let rb = rb.clone();
    let n = rb.inputs.len();
    let fired_count = rb.fired_count();
    let lanes = layout.lanes_per_trial();
    let header = format!(
        "const WORKGROUP_SIZE: u32 = {lanes}u;\nconst LANES_PER_TRIAL: u32 = {lanes}u;\n\
         const TRIALS_PER_GROUP: u32 = 1u;\nconst INPUTS: u32 = {n}u;\nconst FIRED_RULES: u32 = {fired_count}u;\n\
         const LEARNERS: u32 = 1u;\n{}",
        subgroup_cluster.map_or(String::new(), |c| format!(
            "const SUBGROUP_CLUSTER: u32 = {c}u;\n"
        ))
    );
    let hyper = gpu::hyper_wgsl();
    let source = [
        header.as_str(),
        hyper.as_str(),
        include_str!("../shaders/fuzzy.wgsl"),
        include_str!("../shaders/facl.wgsl"),
        &layout.wgsl(subgroup_cluster),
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
    let (reward, gamma, noise_term) = (-0.17f32, 0.25f32, 1.3f32);
    let rates = Rates {
        alpha: 0.1 * 0.999f32.powi(3),
        beta: 0.05 * 0.995f32.powi(3),
        sigma: 0.0,
    };

    let mut input = vec![n as u32];
    for i in 0..MAX_INPUTS {
        match rb.inputs.get(i) {
            // The MF count with the periodic flag in its top bit.
            Some(g) => input.extend([
                g.mfs | u32::from(g.periodic) << 31,
                rb.strides[i],
                g.lo.to_bits(),
                g.hi.to_bits(),
            ]),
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
    let what = |name: &str| format!("{name} ({layout:?}, x {x:?}, x' {x_next:?})");
    let scalars = gpu_out;

    // The budgets: each input's degree, each rule's strength, then the means and δ.
    let t_max = rb
        .inputs
        .iter()
        .map(|g| g.gaps() as f32)
        .fold(0.0, f32::max);
    let strength = strength_error(n, degree_error(t_max));
    let mean_error = |fired: &FiredRules, value: fn(&Consequents) -> f32| {
        let values: Vec<f32> = fired
            .index
            .iter()
            .map(|&k| value(&rules[k as usize]))
            .collect();
        weighted_mean_error(&fired.strength, &values, strength)
    };
    let (du, dv) = (
        mean_error(&fired, |c| c.actor),
        mean_error(&fired, |c| c.critic),
    );
    let dv_next = mean_error(&fired_next, |c| c.critic);
    let ddelta = multiply_add_error(gamma, next_value, reward, 0.0, dv_next, 0.0)
        + dv
        + 2.0 * ROUNDED_ULPS * ULP * delta.abs();
    within(u, f32::from_bits(scalars[0]), du, &what("u"));
    within(value, f32::from_bits(scalars[1]), dv, &what("V"));
    within(
        next_value,
        f32::from_bits(scalars[2]),
        dv_next,
        &what("V(x_t+1)"),
    );
    within(delta, f32::from_bits(scalars[3]), ddelta, &what("delta"));

    let steps = learning::td_steps(&rates, delta, noise_term);
    let mut cpu_rules = rules.clone();
    learning::update(&fired, &[steps], &mut cpu_rules);
    // α δ and β δ ε: δ's error scaled, and the products' rounding on both engines.
    let step_error =
        |rate_scale: f32, step: f32| rate_scale * ddelta + 4.0 * ROUNDED_ULPS * ULP * step.abs();
    let d_actor_step = step_error((rates.beta * noise_term).abs(), steps.actor);
    let d_critic_step = step_error(rates.alpha, steps.critic);
    for r in 0..rb.rules {
        let (gpu_actor, gpu_critic) = (
            f32::from_bits(gpu_weights[2 * r]),
            f32::from_bits(gpu_weights[2 * r + 1]),
        );
        // A rule the CPU does not fire has strength 0 there, and at most `strength` on the GPU.
        let phi = fired
            .index
            .iter()
            .position(|&k| k as usize == r)
            .map_or(0.0, |i| fired.strength[i]);
        let (w, z) = (rules[r].actor, rules[r].critic);
        let actor_bound = multiply_add_error(steps.actor, phi, w, d_actor_step, strength, 0.0);
        let critic_bound = multiply_add_error(steps.critic, phi, z, d_critic_step, strength, 0.0);
        within(
            cpu_rules[r].actor,
            gpu_actor,
            actor_bound,
            &what("actor weight"),
        );
        within(
            cpu_rules[r].critic,
            gpu_critic,
            critic_bound,
            &what("critic weight"),
        );
        // Every rule the CPU fires with a strength above the GPU's possible error moves there.
        if phi > strength && steps.critic * phi != 0.0 {
            assert_ne!(
                gpu_critic, z,
                "rule {r} ({layout:?}) fires with strength {phi} but its critic did not change"
            );
        }
    }
}
