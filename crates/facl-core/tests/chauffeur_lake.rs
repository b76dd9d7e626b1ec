//! The homicidal chauffeur and the lady in the lake against their closed-form answers, on the
//! games alone with scripted play: the car's turning circle and capture test, the barrier
//! formula's values; the lady's naive plan escaping just below π + 1 and caught just above, and
//! the J-shaped plan escaping just below k* (tan θ = θ + π, k* = sec θ) and caught just above.

mod common;

use std::f64::consts::PI;

use facl_core::config::Task;
use facl_core::games::chauffeur::{ChauffeurParams, barrier_capture_ratio};
use facl_core::games::lake::LakeParams;
use facl_core::games::{self, Body, Chauffeur, Drive, Game, Lake, Outcome};

fn task(name: &str) -> Task {
    Task::load(&common::configs().join(name)).expect("shipped config loads")
}

/// The shipped chauffeur task with `key = value` set (as `--set` does).
fn chauffeur_with(key: &str, value: &str) -> facl_core::error::Result<Task> {
    task_with("chauffeur_1v1.toml", key, value)
}

/// A shipped task with `key = value` set (as `--set` does).
fn task_with(name: &str, key: &str, value: &str) -> facl_core::error::Result<Task> {
    let path = common::configs().join(name);
    let mut table: toml::Table = std::fs::read_to_string(&path).unwrap().parse().unwrap();
    facl_core::config::set_key(
        &mut table,
        key,
        value
            .parse::<toml::Value>()
            .unwrap_or_else(|_| toml::Value::String(value.into())),
    )
    .unwrap();
    Task::from_table(&path, table)
}

/// One engine step of every body (`advance_bodies`, as the CPU engine takes it) with `actions`.
fn step(game: &dyn Game, drives: &[Drive], actions: &[f32], dt: f32, bodies: &mut [Body]) {
    let before = common::single_lane(bodies);
    let mut after = before.clone();
    games::advance_bodies(game, drives, actions, dt, &before, &mut after);
    games::lane_bodies(&after, 0, bodies);
}

#[test]
fn the_car_asking_for_more_than_its_limit_drives_its_minimum_turning_circle() {
    // v_P = 2, R = 0.5: the task's drive is clamped to v_P/R = 4 rad/s, so after asking for
    // 50 rad/s over one full turn (2π/4 s) the car is back at its start, and at every step it is
    // R from the circle's centre (R to its left of the start: (0, 0.5) for heading 0).
    let mut t = task("chauffeur_1v1.toml");
    let params = ChauffeurParams {
        pursuer_speed: 2.0,
        turn_radius: 0.5,
        pursuer_start: [0.0, 0.0, 0.0],
        ..ChauffeurParams::default()
    };
    let game = Chauffeur::new(params);
    assert_eq!(game.bodies()[0].max_turn_rate, 4.0);
    t.drives[0] = Drive::TurnRate {
        max_turn_rate: game.bodies()[0].max_turn_rate,
    };
    let mut bodies = vec![Body::default(); 2];
    game.start(&mut |_| [0.0, 0.0], &mut bodies);
    let dt = 0.001f32;
    let steps = (2.0 * PI / 4.0 / f64::from(dt)).round() as usize;
    let mut farthest = 0f32;
    for _ in 0..steps {
        step(&game, &t.drives, &[50.0, 0.0], dt, &mut bodies);
        let radius = games::length(bodies[0].x, bodies[0].y - 0.5);
        farthest = farthest.max((radius - 0.5).abs());
    }
    assert!(farthest < 1e-4, "off the circle of radius R by {farthest}");
    let home = games::length(bodies[0].x, bodies[0].y);
    assert!(home < 2e-3, "one turn ends {home} from the start");
}

#[test]
fn a_car_is_refused_the_heading_action_and_its_task_limit_is_the_lower_one() {
    let error = chauffeur_with("learners.pursuer.action", "heading").unwrap_err();
    let text = error.to_string();
    assert!(
        text.contains("learners.pursuer.action") && text.contains("turn_rate"),
        "{text}"
    );
    let slower = chauffeur_with("learners.pursuer.max_turn_rate", "0.5").unwrap();
    assert_eq!(slower.drives[0], Drive::TurnRate { max_turn_rate: 0.5 });
    let faster = chauffeur_with("learners.pursuer.max_turn_rate", "3.0").unwrap();
    assert_eq!(faster.drives[0], Drive::TurnRate { max_turn_rate: 1.0 });
}

#[test]
fn bad_parameters_are_refused_naming_the_key_and_what_is_allowed() {
    for (file, key, value, says) in [
        (
            "chauffeur_1v1.toml",
            "game.speed_ratio",
            "1.0",
            "must be in (0, 1)",
        ),
        (
            "chauffeur_1v1.toml",
            "game.turn_radius",
            "0.0",
            "must be a finite number > 0",
        ),
        (
            "chauffeur_1v1.toml",
            "game.capture_ratio",
            "-0.1",
            "must be a finite number > 0",
        ),
        (
            "chauffeur_1v1.toml",
            "game.start_jitter",
            "-1.0",
            "must be a finite number ≥ 0",
        ),
        (
            "lake.toml",
            "game.capture_radius",
            "1.0",
            "must be less than radius (1)",
        ),
        (
            "lake.toml",
            "game.lady_start",
            "[0.99, 0.0]",
            "must start inside the lake",
        ),
        (
            "lake.toml",
            "game.speed_ratio",
            "0.0",
            "must be a finite number > 0",
        ),
        (
            "lake.toml",
            "learners.lady.inputs.0.feature",
            "aspect",
            "`centre` is a landmark, which has no heading",
        ),
    ] {
        let text = task_with(file, key, value).unwrap_err().to_string();
        let named = key.replace(".inputs.0.feature", ".inputs[0].of");
        assert!(
            text.contains(&named) && text.contains(says),
            "{file} {key} = {value}: {text}"
        );
    }
}

#[test]
fn capture_is_a_distance_below_beta_times_r_and_pays_the_car() {
    let game = Chauffeur::new(ChauffeurParams {
        turn_radius: 2.0,
        capture_ratio: 0.25,
        ..ChauffeurParams::default()
    });
    assert_eq!(game.capture_radius(), 0.5);
    let car = Body::default();
    let at = |x: f32| Body {
        x,
        y: 0.0,
        heading: 0.0,
    };
    assert_eq!(game.outcome(&[car, at(0.51)]), Outcome::Running);
    assert_eq!(game.outcome(&[car, at(0.49)]), Outcome::Capture);
    let mut rewards = [0.0; 2];
    game.rewards(&[car, at(0.6)], &[car, at(0.49)], &mut rewards);
    let closing = 0.6 - 0.49;
    assert!(
        (rewards[0] - (closing - 0.05 + 1.0)).abs() < 1e-6,
        "{rewards:?}"
    );
    assert!((rewards[1] - (-closing - 1.0)).abs() < 1e-6, "{rewards:?}");
}

#[test]
fn the_barrier_formula_takes_the_values_the_game_is_known_by() {
    // Source: no primary text was found with the stored-reference search (Isaacs' book and
    // Merz's thesis are not in it; the pages found describe the game, not this bound). What is
    // checked instead: the worked value (γ = 0.5: 0.1278), the limits a reader can
    // derive (an evader at rest is caught by any capture circle, β* → 0 as γ → 0; γ → 1 gives
    // π/2 − 1), that β* rises with γ, and √(1 − γ²) + γ·arcsin γ − 1 by a second route: its
    // derivative in γ is arcsin γ (so β*(γ) = ∫₀^γ arcsin s ds), summed numerically here.
    assert!((barrier_capture_ratio(0.5) - 0.1278).abs() < 5e-5);
    assert!(barrier_capture_ratio(1e-6).abs() < 1e-9);
    assert!((barrier_capture_ratio(1.0) - (PI / 2.0 - 1.0)).abs() < 1e-12);
    for gamma in [0.1, 0.3, 0.5, 0.7, 0.9] {
        let n = 100_000;
        let integral: f64 = (0..n)
            .map(|i| ((i as f64 + 0.5) * gamma / n as f64).asin() * gamma / n as f64)
            .sum();
        assert!(
            (integral - barrier_capture_ratio(gamma)).abs() < 1e-9,
            "γ = {gamma}: {integral} vs {}",
            barrier_capture_ratio(gamma)
        );
        assert!(barrier_capture_ratio(gamma) < barrier_capture_ratio(gamma + 0.05));
    }
}

/// tan θ = θ + π on (0, π/2) by Newton's method; k* = sec θ.
fn critical_speed_ratio() -> f64 {
    let mut theta = 1.3f64;
    for _ in 0..50 {
        let f = theta.tan() - theta - PI;
        let slope = 1.0 / theta.cos().powi(2) - 1.0;
        theta -= f / slope;
    }
    1.0 / theta.cos()
}

/// A lake of radius 1, the lady at `lady` facing out, the runner at polar angle `runner`.
fn lake(k: f32, lady: [f32; 2], runner: f32) -> (Lake, Vec<Body>) {
    let game = Lake::new(LakeParams {
        speed_ratio: k,
        capture_radius: 0.01,
        lady_start: lady,
        runner_start: runner,
        start_jitter: 0.0,
        ..LakeParams::default()
    });
    let mut bodies = vec![Body::default(); 2];
    game.start(&mut |_| [0.0, 0.0], &mut bodies);
    (game, bodies)
}

/// Plays her scripted plan (`heading(lady)` each step) against the runner, with the engine's
/// own step (`Drive::Heading` for her, the game's `steer` for him), to the shore.
fn swim(game: &Lake, bodies: &mut [Body], heading: impl Fn(&Body) -> f32) -> Outcome {
    let dt = 1e-4f32;
    let drives = [Drive::Heading, Drive::Scripted];
    for _ in 0..100_000 {
        let aim = heading(&bodies[0]);
        step(game, &drives, &[aim, 0.0], dt, bodies);
        let outcome = game.outcome(bodies);
        if outcome != Outcome::Running {
            return outcome;
        }
    }
    panic!("she never reached the shore");
}

#[test]
fn the_runner_keeps_to_the_shore_and_takes_the_shorter_arc_at_speed_k() {
    // She stays still at polar angle 0.5; he starts at −1 and must run +1.5 rad at 4 rad/s.
    let (game, mut bodies) = lake(4.0, [0.5 * 0.5f32.cos(), 0.5 * 0.5f32.sin()], -1.0);
    let dt = 0.01f32;
    for n in 1..=50 {
        bodies[1] = game.steer(1, &bodies, dt);
        let angle = f64::from(bodies[1].y.atan2(bodies[1].x));
        let expected = (-1.0 + 4.0 * f64::from(dt) * f64::from(n)).min(0.5);
        assert!(
            (angle - expected).abs() < 1e-5,
            "step {n}: {angle} vs {expected}"
        );
        assert!((games::length(bodies[1].x, bodies[1].y) - 1.0).abs() < 1e-6);
    }
}

#[test]
fn the_naive_plan_escapes_just_below_pi_plus_one_and_is_caught_just_above() {
    // At r/k with the runner opposite, she swims straight out: 1 − 1/k to his π/k.
    let radial = |lady: &Body| lady.y.atan2(lady.x);
    let threshold = PI + 1.0;
    for (k, expected) in [
        (threshold * 0.99, Outcome::Escape),
        (threshold * 1.01, Outcome::Capture),
    ] {
        let k = k as f32;
        let (game, mut bodies) = lake(k, [1.0 / k, 0.0], std::f32::consts::PI);
        assert_eq!(swim(&game, &mut bodies, radial), expected, "k = {k}");
    }
}

#[test]
fn the_j_shaped_plan_escapes_just_below_k_star_and_is_caught_just_above() {
    // At r/k, the runner just behind opposite and running her way round (0.01 rad short of π
    // counter-clockwise), she swims along the tangent of the r/k circle in the sense she was
    // circling: her angular speed falls below his, so he stays on the long arc, π + θ with
    // cos θ = 1/k, against her tangent, tan θ / k.
    let k_star = critical_speed_ratio();
    assert!((k_star - 4.603339).abs() < 1e-6, "k* = {k_star}");
    for (k, expected) in [
        (k_star * 0.99, Outcome::Escape),
        (k_star * 1.01, Outcome::Capture),
    ] {
        let k = k as f32;
        let start = [1.0 / k, 0.0];
        let (game, mut bodies) = lake(k, start, -std::f32::consts::PI + 0.01);
        let tangent = std::f32::consts::FRAC_PI_2;
        assert_eq!(swim(&game, &mut bodies, |_| tangent), expected, "k = {k}");
    }
    // The naive plan at 0.99·k* is caught: the J is what buys the margin over π + 1.
    let k = (k_star * 0.99) as f32;
    let (game, mut bodies) = lake(k, [1.0 / k, 0.0], std::f32::consts::PI);
    assert_eq!(
        swim(&game, &mut bodies, |lady| lady.y.atan2(lady.x)),
        Outcome::Capture
    );
}
