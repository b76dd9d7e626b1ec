//! The CPU path's hot kernels, so a regression shows: fired-rule enumeration, controller
//! evaluation, the TD update, the exploration draw and one game step, for the 3-input (8 fired
//! rules) and 7-input (128 fired rules) pursuit evaders, each for one lane (`…/1`) and for the
//! engine's widest batch (`…/8`, `cpu::LANES` trials at once; compiled here for the baseline
//! target, so 4-wide SSE2 on x86-64 — the engine itself also runs an AVX2 build).
//!
//!     cargo bench --bench kernels

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use facl::config::Task;
use facl::engine::cpu::LANES;
use facl::facl::{Hyper, episode_rates, td_steps, update};
use facl::fuzzy::{self, Consequents, FiredRules};
use facl::games::{self, Body, BodyLanes};
use facl::noise;

fn task(name: &str) -> Task {
    Task::load(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("configs")
            .join(name),
    )
    .expect("shipped config")
}

/// The kernels of `W` lanes, every lane at `state` (input-major, as the engine lays them out).
fn kernels_for<const W: usize>(c: &mut Criterion, name: &str, t: &Task, state: &[f32]) {
    let rb = &t.learners[0].rule_base;
    let x: Vec<f32> = state.iter().flat_map(|&v| [v; W]).collect();
    let mut fired = FiredRules::<W>::for_lanes(rb);
    let mut rules: Vec<Consequents> = (0..W * rb.rules)
        .map(|r| Consequents {
            actor: (r % 97) as f32 * 0.01,
            critic: (r % 89) as f32 * 0.01,
        })
        .collect();
    let steps = [td_steps(&episode_rates(&Hyper::default(), 10), 1e-3, 0.5); W];
    c.bench_function(&format!("{name}/fire/{W}"), |b| {
        b.iter(|| fuzzy::fire(rb, black_box(&x), &mut fired))
    });
    fuzzy::fire(rb, &x, &mut fired);
    let key = noise::seed_key(1);
    c.bench_function(&format!("{name}/exploration_noise/{W}"), |b| {
        let mut step = 0u32;
        b.iter(|| {
            step = step.wrapping_add(1);
            // One block per lane (trial): the draws of up to four learners.
            let mut draws = [[0f32; noise::GAUSSIANS_PER_BLOCK]; W];
            for (lane, draw) in draws.iter_mut().enumerate() {
                let block = noise::stream_block(key, lane as u32, 0, 17, black_box(step));
                *draw = noise::gaussians(block);
            }
            draws
        })
    });
    c.bench_function(&format!("{name}/evaluate/{W}"), |b| {
        b.iter(|| fuzzy::evaluate(black_box(&fired), &rules))
    });
    c.bench_function(&format!("{name}/update/{W}"), |b| {
        b.iter(|| update(black_box(&fired), &steps, &mut rules))
    });
    let game = t.game.as_game();
    let mut bodies = vec![Body::default(); game.bodies().len()];
    game.start(&mut |_| [0.0, 0.0], &mut bodies);
    let lanes: Vec<BodyLanes<W>> = bodies
        .iter()
        .map(|b| BodyLanes {
            x: [b.x; W],
            y: [b.y; W],
            heading: [b.heading; W],
        })
        .collect();
    let mut next_lanes = lanes.clone();
    let (mut before, mut after) = (bodies.clone(), bodies.clone());
    let actions = vec![0.3; W * bodies.len()];
    let mut rewards = vec![0.0; t.learners.len()];
    c.bench_function(&format!("{name}/game_step/{W}"), |b| {
        b.iter(|| {
            games::advance_bodies(
                game,
                &t.drives,
                black_box(&actions),
                0.1,
                &lanes,
                &mut next_lanes,
            );
            (0..W)
                .map(|lane| {
                    games::lane_bodies(&lanes, lane, &mut before);
                    games::lane_bodies(&next_lanes, lane, &mut after);
                    game.rewards(&before, &after, &mut rewards);
                    game.outcome(&after)
                })
                .last()
        })
    });
}

fn kernels(c: &mut Criterion) {
    for (name, state) in [
        ("pursuit_1v1", vec![5.0, -3.0, 0.2]),
        ("pursuit_1v3", vec![5.0, -3.0, 12.0, 7.0, -8.0, 1.0, 0.2]),
    ] {
        let t = task(&format!("{name}.toml"));
        kernels_for::<1>(c, name, &t, &state);
        kernels_for::<LANES>(c, name, &t, &state);
    }
}

criterion_group!(benches, kernels);
criterion_main!(benches);
