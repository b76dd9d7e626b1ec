//! The CPU path's hot kernels, so a regression shows: fired-rule enumeration, controller
//! evaluation, the TD update and one game step, for the 3-input (8 fired rules) and 7-input
//! (128 fired rules) pursuit evaders.
//!
//!     cargo bench --bench kernels

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use facl::config::Task;
use facl::facl::{Hyper, episode_rates, td_steps, update};
use facl::fuzzy::{self, Consequents, FiredRules};
use facl::games::{self, Body};
use facl::noise;

fn task(name: &str) -> Task {
    Task::load(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("configs")
            .join(name),
    )
    .expect("shipped config")
}

fn kernels(c: &mut Criterion) {
    for (name, state) in [
        ("pursuit_1v1", vec![5.0, -3.0, 0.2]),
        ("pursuit_1v3", vec![5.0, -3.0, 12.0, 7.0, -8.0, 1.0, 0.2]),
    ] {
        let t = task(&format!("{name}.toml"));
        let rb = &t.learners[0].rule_base;
        let mut fired = FiredRules::for_rule_base(rb);
        let mut rules: Vec<Consequents> = (0..rb.rules)
            .map(|r| Consequents {
                actor: (r % 97) as f32 * 0.01,
                critic: (r % 89) as f32 * 0.01,
            })
            .collect();
        let rates = episode_rates(&Hyper::default(), 10);
        c.bench_function(&format!("{name}/fire"), |b| {
            b.iter(|| fuzzy::fire(rb, black_box(&state), &mut fired))
        });
        fuzzy::fire(rb, &state, &mut fired);
        let key = noise::seed_key(1);
        c.bench_function(&format!("{name}/exploration_noise"), |b| {
            let mut step = 0u32;
            b.iter(|| {
                step = step.wrapping_add(1);
                noise::gaussian(noise::stream_block(key, 3, 0, 17, black_box(step)))
            })
        });
        c.bench_function(&format!("{name}/evaluate"), |b| {
            b.iter(|| fuzzy::evaluate(black_box(&fired), &rules))
        });
        c.bench_function(&format!("{name}/update"), |b| {
            b.iter(|| {
                update(
                    black_box(&fired),
                    &[td_steps(&rates, 1e-3, 0.5)],
                    &mut rules,
                )
            })
        });
        let game = t.game.as_game();
        let mut bodies = vec![Body::default(); game.bodies().len()];
        game.start(&mut |_| [0.0, 0.0], &mut bodies);
        let lanes = games::single_lane(&bodies);
        let mut next_lanes = lanes.clone();
        let mut next = bodies.clone();
        let actions = vec![0.3; bodies.len()];
        let mut rewards = vec![0.0; t.learners.len()];
        c.bench_function(&format!("{name}/game_step"), |b| {
            b.iter(|| {
                games::advance_bodies(
                    game.bodies(),
                    &t.drives,
                    black_box(&actions),
                    0.1,
                    &lanes,
                    &mut next_lanes,
                );
                games::lane_bodies(&next_lanes, 0, &mut next);
                game.rewards(&bodies, &next, &mut rewards);
                game.outcome(&next)
            })
        });
    }
}

criterion_group!(benches, kernels);
criterion_main!(benches);
