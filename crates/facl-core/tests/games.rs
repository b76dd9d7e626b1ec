//! The games against analytic results: pure-pursuit distance growth, RK2 accuracy, the reward
//! equations on hand-made transitions, outcomes, the Apollonius capture point, and the capture
//! point with a capture radius against a brute-force search of the plane.

mod common;

use std::path::Path;

use facl_core::config::{GameInstance, Task};
use facl_core::games::territory::{
    CapturePoint, TerritoryParams, apollonius_capture_point, apollonius_circle, oval_capture_point,
    rational_capture_point,
};
use facl_core::games::{self, Body, Drive, Game, Outcome};
use nalgebra::Vector2;

fn task(name: &str) -> Task {
    Task::load(&common::configs().join(name)).expect("shipped config loads")
}

fn start(game: &dyn Game) -> Vec<Body> {
    let mut bodies = vec![Body::default(); game.bodies().len()];
    game.start(&mut |_| [0.0, 0.0], &mut bodies);
    bodies
}

#[test]
fn evader_running_straight_away_from_pure_pursuit_gains_speed_difference_per_step() {
    let t = task("pursuit_1v1.toml");
    let game = t.game.as_game();
    let mut bodies = start(game);
    // Face straight away from the pursuer at (-5, 5): heading -π/4, then hold it (ω = 0).
    bodies[0].heading = -std::f32::consts::FRAC_PI_4;
    let d0 = games::distance(&bodies[0], &bodies[1]);
    let mut lanes = common::single_lane(&bodies);
    let mut next = lanes.clone();
    for step in 1..=300 {
        games::advance_bodies(game, &t.drives, &[0.0, 0.0], 0.1, &lanes, &mut next);
        std::mem::swap(&mut lanes, &mut next);
        games::lane_bodies(&lanes, 0, &mut bodies);
        let d = games::distance(&bodies[0], &bodies[1]);
        let expected = d0 + step as f32 * (1.2 - 1.0) * 0.1;
        assert!(
            (d - expected).abs() < 1e-4 * expected,
            "step {step}: {d} vs {expected}"
        );
    }
}

#[test]
fn rk2_turn_rate_step_is_third_order_accurate() {
    // Constant ω from heading θ: exact displacement (2v/ω)·sin(ω·dt/2)·(cos, sin)(θ + ω·dt/2).
    let (v, omega, theta) = (1.2f32, 2.0f32, 0.3f32);
    for dt in [0.1f32, 0.05] {
        let mut body = Body {
            x: 0.0,
            y: 0.0,
            heading: theta,
        };
        games::advance_turn_rate(&mut body, v, omega, dt);
        let chord = 2.0 * v / omega * (omega * dt / 2.0).sin();
        let mid = theta + omega * dt / 2.0;
        let err =
            ((body.x - chord * mid.cos()).powi(2) + (body.y - chord * mid.sin()).powi(2)).sqrt();
        assert!(
            err < 0.05 * v * omega * omega * dt.powi(3),
            "dt {dt}: error {err}"
        );
        assert!((body.heading - (theta + omega * dt)).abs() < 1e-6);
    }
}

#[test]
fn headings_wrap_to_plus_minus_pi() {
    use std::f32::consts::PI;
    for (angle, wrapped) in [
        (0.0, 0.0),
        (PI + 0.5, -PI + 0.5),
        (-PI - 0.5, PI - 0.5),
        (7.0 * PI, PI),
        (2.0, 2.0),
    ] {
        let w = games::wrap_angle(angle);
        assert!(
            (w - wrapped).abs() < 1e-5
                || (w.abs() - PI).abs() < 1e-5 && (wrapped.abs() - PI).abs() < 1e-5,
            "{angle} → {w}"
        );
        assert!((-PI..=PI).contains(&w));
    }
}

#[test]
fn turn_rate_limit_clamps_the_action() {
    let specs = task("pursuit_1v1.toml");
    let game = specs.game.as_game();
    let bodies = common::single_lane(&start(game));
    let mut next = bodies.clone();
    let drives = [Drive::TurnRate { max_turn_rate: 1.0 }, specs.drives[1]];
    games::advance_bodies(game, &drives, &[50.0, 0.0], 0.1, &bodies, &mut next);
    assert!((next[0].heading[0] - 0.1).abs() < 1e-6);
}

#[test]
fn pursuit_rewards_follow_eqs_34_and_35() {
    let t = task("pursuit_1v3.toml");
    let game = t.game.as_game();
    let before = vec![
        Body {
            x: 0.0,
            y: 0.0,
            heading: 0.0,
        },
        Body {
            x: 3.0,
            y: 4.0,
            heading: 0.0,
        }, // 5 away
        Body {
            x: -6.0,
            y: 8.0,
            heading: 0.0,
        }, // 10 away
        Body {
            x: 0.0,
            y: -2.0,
            heading: 0.0,
        }, // 2 away
    ];
    let mut after = before.clone();
    after[0].x = -3.0; // now √52, √73, √13 away
    let mut r = [0.0];
    game.rewards(&before, &after, &mut r);
    let d = |a: &Body, b: &Body| ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt();
    let expected: f32 = (1..4)
        .map(|p| d(&after[0], &after[p]) - d(&before[0], &before[p]))
        .sum::<f32>()
        - 0.6;
    assert!((r[0] - expected).abs() < 1e-5);
    assert!(
        (r[0] - (52f32.sqrt() - 5.0 + 73f32.sqrt() - 10.0 + 13f32.sqrt() - 2.0 - 0.6)).abs() < 1e-4,
        "{}",
        r[0]
    );

    let t1 = task("pursuit_1v1.toml");
    t1.game.as_game().rewards(&before[..2], &after[..2], &mut r);
    assert!((r[0] - (52f32.sqrt() - 5.0 - 0.2)).abs() < 1e-4);
}

#[test]
fn territory_rewards_follow_eqs_39_to_41() {
    let t = task("territory_1v2.toml");
    let game = t.game.as_game();
    let before = vec![
        Body {
            x: -10.0,
            y: 0.0,
            heading: 0.0,
        }, // invader: 10 from territory
        Body {
            x: -4.0,
            y: 0.0,
            heading: 0.0,
        }, // guard1: 6 from invader, 4 from territory
        Body {
            x: 0.0,
            y: 5.0,
            heading: 0.0,
        }, // guard2: 5 from territory
    ];
    let mut after = before.clone();
    after[0].x = -9.0; // invader 1 closer to territory, 1 closer to guard1
    after[1].x = -5.0; // guard1 now 4 from invader, 5 from territory
    after[2].y = 4.0;
    let mut r = [0.0; 3];
    game.rewards(&before, &after, &mut r);
    let d = |a: &Body, b: &Body| ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt();
    let closing1 = d(&before[0], &before[1]) - d(&after[0], &after[1]); // 6 - 4 = 2
    let closing2 = d(&before[0], &before[2]) - d(&after[0], &after[2]);
    assert!((closing1 - 2.0).abs() < 1e-6);
    // Eq. 41: D·(10 − 9) − J1·closing1 − J2·closing2 with D = 3, J1 = J2 = 1.
    assert!((r[0] - (3.0 - closing1 - closing2)).abs() < 1e-5);
    // Eq. 40: P·closing + M·(approach to territory), P = 1.1, M = 1.
    assert!((r[1] - (1.1 * 2.0 + 1.0 * (4.0 - 5.0))).abs() < 1e-5);
    assert!((r[2] - (1.1 * closing2 + 1.0 * (5.0 - 4.0))).abs() < 1e-5);
}

#[test]
fn outcomes_capture_escape_reach() {
    let t = task("pursuit_1v3.toml");
    let game = t.game.as_game();
    let mut bodies = start(game);
    assert_eq!(game.outcome(&bodies), Outcome::Running);
    bodies[2] = Body {
        x: 0.3,
        y: 0.3,
        heading: 0.0,
    };
    assert_eq!(game.outcome(&bodies), Outcome::Capture);
    for (p, b) in bodies.iter_mut().enumerate().skip(1) {
        *b = Body {
            x: 15.5 + p as f32,
            y: 0.0,
            heading: 0.0,
        };
    }
    assert_eq!(game.outcome(&bodies), Outcome::Escape);
    bodies[3].x = 14.0; // one pursuer still within 15
    assert_eq!(game.outcome(&bodies), Outcome::Running);

    let t = task("territory_1v2.toml");
    let game = t.game.as_game();
    let mut bodies = start(game);
    assert_eq!(game.outcome(&bodies), Outcome::Running);
    bodies[0] = Body {
        x: 0.5,
        y: 0.0,
        heading: 0.0,
    };
    assert_eq!(game.outcome(&bodies), Outcome::Reach);
    bodies[2] = Body {
        x: 0.5,
        y: 0.9,
        heading: 0.0,
    }; // capture wins over reach
    assert_eq!(game.outcome(&bodies), Outcome::Capture);
}

#[test]
fn default_starts_are_the_spec_geometry() {
    let t = task("territory_1v2.toml");
    let bodies = start(t.game.as_game());
    assert_eq!((bodies[0].x, bodies[0].y), (-15.0, 10.0));
    assert_eq!((bodies[1].x, bodies[1].y), (2.0, 0.0));
    assert_eq!((bodies[2].x, bodies[2].y), (0.0, 2.0));
    // Headings start toward the opponent.
    assert!((bodies[1].heading - (10.0f32).atan2(-17.0)).abs() < 1e-6);
    let GameInstance::Territory(_) = t.game else {
        panic!("territory config")
    };
}

#[test]
fn apollonius_capture_point_of_the_default_territory_game() {
    let invader = Vector2::new(-15.0, 10.0);
    let guard = Vector2::new(2.0, 0.0);
    let (centre, radius) = apollonius_circle(invader, 1.3, guard, 1.0);
    // Slower guard: centre (G − ρ²I)/(1 − ρ²), radius ρ|G − I|/(1 − ρ²), ρ = 1/1.3.
    let rho2: f64 = 1.0 / 1.69;
    let expected_centre = (guard - invader * rho2) / (1.0 - rho2);
    assert!((centre - expected_centre).norm() < 1e-9);
    assert!((radius - (rho2.sqrt() * (guard - invader).norm() / (1.0 - rho2))).abs() < 1e-9);
    // The reports' capture point (`Game::capture_point`) of the default one-guard game.
    let params = TerritoryParams::default();
    let capture = rational_capture_point(&params).expect("guard holds the territory");
    assert!(
        (capture.x - -5.99).abs() < 0.05 && (capture.y - 3.26).abs() < 0.05,
        "{capture:?}"
    );
    assert!((capture.norm() - 6.8).abs() < 0.05);
    // Both players reach the capture point at the same time (at the config's f32 speeds).
    let (v_i, v_g) = (
        f64::from(params.invader_speed),
        f64::from(params.guard_speed),
    );
    assert!(((capture - invader).norm() / v_i - (capture - guard).norm() / v_g).abs() < 1e-9);
    // A guard far behind the invader cannot hold the territory.
    let far_guard = TerritoryParams {
        guard_starts: vec![[-40.0, 40.0]],
        ..params
    };
    assert!(rational_capture_point(&far_guard).is_none());
}

/// The territory games the capture-point tests try: 1 and 2 guards, a faster and a slower invader.
fn capture_geometries() -> Vec<(String, TerritoryParams)> {
    let mut games = Vec::new();
    for (guards, starts) in [
        ("1 guard", vec![[2.0, 0.0]]),
        ("2 guards", vec![[2.0, 0.0], [0.0, 2.0]]),
        ("2 guards apart", vec![[3.0, -4.0], [-6.0, -1.0]]),
    ] {
        for (speeds, v_i, v_g) in [("faster invader", 1.3, 1.0), ("slower invader", 0.8, 1.0)] {
            games.push((
                format!("{guards}, {speeds}"),
                TerritoryParams {
                    invader_speed: v_i,
                    guard_speed: v_g,
                    invader_guard_weights: vec![1.0; starts.len()],
                    guard_starts: starts.clone(),
                    ..TerritoryParams::default()
                },
            ));
        }
    }
    games
}

fn vector(p: [f32; 2]) -> Vector2<f64> {
    Vector2::new(f64::from(p[0]), f64::from(p[1]))
}

/// The dominance inequality itself: the invader reaches `p` before every guard comes within
/// `r_c` of it, `|p − I|/v_I < (|p − G_k| − r_c)/v_G`.
fn invader_first(params: &TerritoryParams, r_c: f64, p: Vector2<f64>) -> bool {
    let (v_i, v_g) = (
        f64::from(params.invader_speed),
        f64::from(params.guard_speed),
    );
    let invader_time = (p - vector(params.invader_start)).norm() / v_i;
    params
        .guard_starts
        .iter()
        .all(|&g| invader_time < ((p - vector(g)).norm() - r_c) / v_g)
}

#[test]
fn capture_point_with_no_capture_radius_is_the_apollonius_point() {
    let mut compared = 0;
    for (what, params) in capture_geometries() {
        for territory in [[0.0, 0.0], [-3.0, 1.5], [5.0, 5.0]] {
            let params = TerritoryParams {
                territory_centre: territory,
                ..params.clone()
            };
            let (oval, circles) = (
                oval_capture_point(&params, 0.0),
                apollonius_capture_point(&params),
            );
            match (oval, circles) {
                (Some(a), Some(b)) => {
                    assert!(
                        (a - b).norm() < 1e-9,
                        "{what}, T {territory:?}: {a:?} vs {b:?}"
                    );
                    compared += 1;
                }
                (None, None) => {}
                _ => panic!("{what}, T {territory:?}: {oval:?} vs {circles:?}"),
            }
        }
    }
    assert!(
        compared >= 12,
        "only {compared} geometries had a capture point"
    );
}

#[test]
fn capture_point_with_a_capture_radius_matches_a_brute_force_search() {
    // Every grid point (spacing h) of a square around the territory where the invader gets there
    // first; the nearest to the territory is within the grid spacing of the computed point.
    let h = 0.02;
    let half = 20.0;
    let steps = (2.0 * half / h) as i32;
    for (what, params) in capture_geometries() {
        let territory = vector(params.territory_centre);
        for r_c in [0.0, 0.5, 1.0, 2.0] {
            let computed = oval_capture_point(&params, r_c)
                .unwrap_or_else(|| panic!("{what}, r_c {r_c}: the guards hold the territory"));
            let mut best: Option<(f64, Vector2<f64>)> = None;
            for i in 0..=steps {
                for j in 0..=steps {
                    let p = territory
                        + Vector2::new(-half + f64::from(i) * h, -half + f64::from(j) * h);
                    let d = (p - territory).norm();
                    if best.is_none_or(|(b, _)| d < b) && invader_first(&params, r_c, p) {
                        best = Some((d, p));
                    }
                }
            }
            let (grid_distance, grid_point) =
                best.unwrap_or_else(|| panic!("{what}, r_c {r_c}: no grid point in the region"));
            let distance = (computed - territory).norm();
            let context = format!(
                "{what}, r_c {r_c}: computed {computed:?} at {distance}, grid {grid_point:?} at {grid_distance}"
            );
            assert!(grid_distance >= distance - 1e-9, "{context}");
            assert!(grid_distance <= distance + h * 2f64.sqrt(), "{context}");
            // Where the oval touches the circle about the territory the distance is flat along it,
            // so the position is less well determined than the distance: 0.1 apart at 1e-3 in
            // distance for one guard and r_c = 2.
            assert!((grid_point - computed).norm() < 15.0 * h, "{context}");
            assert!(
                distance < half - 1.0,
                "{context}: the square holds the point"
            );
            // On the boundary: the nearest guard comes within r_c exactly as the invader arrives.
            let (v_i, v_g) = (
                f64::from(params.invader_speed),
                f64::from(params.guard_speed),
            );
            let slack = params
                .guard_starts
                .iter()
                .map(|&g| {
                    ((computed - vector(g)).norm() - r_c) / v_g
                        - (computed - vector(params.invader_start)).norm() / v_i
                })
                .fold(f64::INFINITY, f64::min);
            assert!(slack.abs() < 1e-7, "{context}: slack {slack}");
        }
    }
}

#[test]
fn the_capture_point_accounts_for_the_capture_radius_when_configured() {
    let params = TerritoryParams {
        capture_radius: 1.5,
        ..TerritoryParams::default()
    };
    // The default: the Apollonius point, whatever the capture radius.
    assert_eq!(
        rational_capture_point(&params),
        apollonius_capture_point(&params)
    );
    let with_radius = TerritoryParams {
        capture_point: CapturePoint::CaptureRadius,
        ..params.clone()
    };
    let point = rational_capture_point(&with_radius).unwrap();
    assert_eq!(Some(point), oval_capture_point(&params, 1.5));
    // A guard that captures from farther holds more: the point lies farther from the territory.
    assert!(point.norm() > apollonius_capture_point(&params).unwrap().norm() + 0.5);
    // A guard that starts within the capture radius of the invader: no region to reach.
    let captured = TerritoryParams {
        guard_starts: vec![[-14.0, 10.0]],
        ..with_radius.clone()
    };
    assert!(rational_capture_point(&captured).is_none());
    // A territory the invader reaches first: no capture point.
    let far_guard = TerritoryParams {
        guard_starts: vec![[-40.0, 40.0]],
        ..with_radius
    };
    assert!(rational_capture_point(&far_guard).is_none());
}

#[test]
fn relative_bearing_is_the_line_of_sight_from_the_own_heading() {
    use games::{Feature, Landmark, Reference, observe};
    let pi = std::f32::consts::PI;
    let landmarks = [Landmark {
        name: "territory".into(),
        x: 1.0,
        y: 0.0,
    }];
    // (own heading, target offset, expected): dead ahead 0, to the right −π/2, to the left
    // +π/2, and across ±π (bearing −3.04, heading 3.0) wrapped to +0.24.
    let bearing = (-0.1f32).atan2(-1.0);
    for (heading, (dx, dy), expected) in [
        (0.0f32, (1.0f32, 0.0f32), 0.0f32),
        (pi / 2.0, (1.0, 0.0), -pi / 2.0),
        (-pi / 2.0, (1.0, 0.0), pi / 2.0),
        (3.0, (-1.0, -0.1), bearing - 3.0 + 2.0 * pi),
    ] {
        let me = Body {
            x: 5.0,
            y: -2.0,
            heading,
        };
        let other = Body {
            x: 5.0 + dx,
            y: -2.0 + dy,
            heading: 0.0,
        };
        let lanes = common::single_lane(&[me, other]);
        let [got] = observe(
            Feature::RelativeBearing(Reference::Body(1)),
            0,
            &lanes,
            &landmarks,
        );
        assert!(
            (got - expected).abs() < 1e-5,
            "heading {heading}: {got} vs {expected}"
        );
        assert!((-pi..=pi).contains(&got));
    }
    // Against a landmark: the territory at (1, 0) from the origin, heading π/4.
    let lanes = common::single_lane(&[Body {
        x: 0.0,
        y: 0.0,
        heading: pi / 4.0,
    }]);
    let [got] = observe(
        Feature::RelativeBearing(Reference::Landmark(0)),
        0,
        &lanes,
        &landmarks,
    );
    assert!((got + pi / 4.0).abs() < 1e-6);
}

#[test]
fn territory_options_are_configuration() {
    // The turn-rate variant: turn-rate actions, relative bearings on periodic grids, the capture
    // point with the capture radius; 700 rules per source learner, 49,000 for the target invader.
    let source = task("territory_1v1_relative.toml");
    let target = task("territory_1v2_relative.toml");
    assert!(
        source
            .drives
            .iter()
            .all(|d| matches!(d, Drive::TurnRate { .. }))
    );
    assert_eq!(source.learner("invader").unwrap().rule_base.rules, 700);
    assert_eq!(target.learner("invader").unwrap().rule_base.rules, 49_000);
    let invader = target.learner("invader").unwrap();
    assert!(invader.rule_base.inputs.iter().any(|i| i.periodic));
    assert!(matches!(
        invader.features[1],
        games::Feature::RelativeBearing(games::Reference::Body(1))
    ));
    let GameInstance::Territory(game) = &target.game else {
        panic!("territory config")
    };
    assert_eq!(game.params.capture_point, CapturePoint::CaptureRadius);
    assert_eq!(
        target.game.as_game().capture_point(),
        oval_capture_point(&game.params, 1.0).map(|p| [p.x, p.y])
    );
    // The capture radius and the territory radius are separate: a capture needs the guard
    // within capture_radius, a reach the invader within territory_radius.
    let text = std::fs::read_to_string(common::configs().join("territory_1v1.toml")).unwrap();
    let with = |from: &str, to: &str| {
        let table: toml::Table = text.replacen(from, to, 1).parse().unwrap();
        Task::from_table(Path::new("t.toml"), table)
    };
    let wide = with("capture_radius = 1.0 ", "capture_radius = 3.0 ").unwrap();
    let game = wide.game.as_game();
    let mut bodies = start(game);
    bodies[0] = Body {
        x: 2.0,
        y: 2.5,
        heading: 0.0,
    }; // 2.5 from guard1, 3.2 from the territory
    assert_eq!(game.outcome(&bodies), Outcome::Capture);
    let narrow = with("capture_radius = 1.0 ", "capture_radius = 0.5 ").unwrap();
    assert_eq!(narrow.game.as_game().outcome(&bodies), Outcome::Running);
    let big = with("territory_radius = 1.0 ", "territory_radius = 4.0 ").unwrap();
    assert_eq!(big.game.as_game().outcome(&bodies), Outcome::Reach);
    // An unknown capture point geometry names the key and the choices.
    let error = with(
        "capture_radius = 1.0 ",
        "capture_point = \"nearest\"\ncapture_radius = 1.0 ",
    )
    .unwrap_err()
    .to_string();
    assert!(
        error.contains("game.capture_point")
            && error.contains("apollonius")
            && error.contains("capture_radius"),
        "{error}"
    );
    // The default is unchanged and left out of what a run writes.
    let plain = with("capture_radius = 1.0 ", "capture_radius = 1.0 ").unwrap();
    let written = toml::to_string(&plain.spec).unwrap();
    assert!(
        !written.contains("capture_point") && !written.contains("periodic"),
        "{written}"
    );
}
