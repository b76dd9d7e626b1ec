//! The references beside a learner (`controls`): the runner's straight lines against a
//! simulation of the game written here independently (f64, pure pursuit as eq. 33 moves a body
//! of constant heading over a step), and the no-learning control, which without exploration
//! noise must be the never-turning line exactly.

use std::process::Command;

use facl::config::Task;
use facl::controls::{self, StraightLine};

/// Steps until a straight-running evader escapes (every pursuer beyond `escape`) or is captured
/// (some pursuer within `capture`), pursuers heading at the evader's position at each step's
/// start: `(steps, escaped)`.
fn simulate(heading: f64, pursuers: &[[f64; 2]], dt: f64, max_steps: u32) -> (u32, bool) {
    let (v_evader, v_pursuer, capture, escape) = (1.2, 1.0, 0.5, 15.0);
    let mut evader = [0.0f64, 0.0];
    let mut pursuers = pursuers.to_vec();
    for step in 1..=max_steps {
        for p in &mut pursuers {
            let (dx, dy) = (evader[0] - p[0], evader[1] - p[1]);
            let d = dx.hypot(dy);
            p[0] += v_pursuer * dt * dx / d;
            p[1] += v_pursuer * dt * dy / d;
        }
        evader[0] += v_evader * dt * heading.cos();
        evader[1] += v_evader * dt * heading.sin();
        let distances: Vec<f64> = pursuers
            .iter()
            .map(|p| (evader[0] - p[0]).hypot(evader[1] - p[1]))
            .collect();
        if distances.iter().any(|&d| d < capture) {
            return (step, false);
        }
        if distances.iter().all(|&d| d > escape) {
            return (step, true);
        }
    }
    (max_steps, false)
}

fn line<'a>(lines: &'a [StraightLine], label: &str) -> &'a StraightLine {
    lines.iter().find(|l| l.label == label).unwrap()
}

#[test]
fn straight_lines_are_those_of_an_independent_simulation() {
    let task = Task::load("configs/pursuit_1v3.toml".as_ref()).unwrap();
    let pursuers = [[-5.0, 5.0], [10.0, 10.0], [0.0, -5.0]];
    let lines = controls::straight_lines(&task).unwrap().unwrap();
    // The evader starts heading along +x (evader_start = [0, 0, 0]).
    let never = line(&lines, "never turning");
    assert_eq!(never.heading, None);
    let (steps, escaped) = simulate(0.0, &pursuers, 0.1, 1000);
    assert!(escaped);
    assert!(
        (never.stats.0.mean_steps - f64::from(steps)).abs() <= 1.0,
        "never turning: {} steps, the simulation {steps}",
        never.stats.0.mean_steps
    );
    assert_eq!(never.stats.0.mean_steps, 699.0);

    let fastest = line(&lines, "fastest fixed heading (escape)");
    let heading = f64::from(fastest.heading.unwrap());
    let (steps, escaped) = simulate(heading, &pursuers, 0.1, 1000);
    assert!(escaped);
    assert!((fastest.stats.0.mean_steps - f64::from(steps)).abs() <= 1.0);
    // No heading of the 0.5° grid escapes sooner in the simulation either.
    let best = (0..720)
        .map(|k| -std::f64::consts::PI + f64::from(k) * std::f64::consts::PI / 360.0)
        .map(|h| simulate(h, &pursuers, 0.1, 1000))
        .filter(|&(_, escaped)| escaped)
        .map(|(steps, _)| steps)
        .min()
        .unwrap();
    assert!((fastest.stats.0.mean_steps - f64::from(best)).abs() <= 1.0);
    assert!(fastest.stats.0.mean_steps < never.stats.0.mean_steps);

    // The best return is a capture: eq. 35's summed distances make ending early pay.
    let best_return = line(&lines, "best fixed heading (return)");
    assert_eq!(best_return.stats.0.rate(facl::games::Outcome::Capture), 1.0);
    assert!(best_return.stats.0.mean_return > never.stats.0.mean_return);

    // With learning guards a straight line is no reference.
    let territory = Task::load("configs/territory_1v2.toml".as_ref()).unwrap();
    assert!(controls::straight_lines(&territory).unwrap().is_none());
}

#[test]
fn the_no_learning_control_without_noise_is_the_never_turning_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp");
    let run = Command::new(env!("CARGO_BIN_EXE_facl"))
        .args(["experiment", "configs/experiment_pursuit.toml"])
        .args(["--trials", "2", "--episodes", "4", "--backend", "cpu", "-q"])
        .args(["--set", "controls.no_learning=true"])
        .args(["--set", "target.learning.sigma0=0"])
        .args(["--set", "metrics.window=2", "--set", "metrics.smoothing=1"])
        .args(["--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(stdout.contains("no-learning control (β0 = 0, same seeds), last 2 episodes:"));
    assert!(stdout.contains("  never turning: escape 100%, 699.0 steps, return -394.40"));
    let references: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("references.json")).unwrap()).unwrap();
    let never = &references["straight_lines"][0];
    assert_eq!(never["label"], "never turning");
    let csv = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let of = |condition: &'static str| rows.iter().filter(move |r| r[0] == condition);
    assert_eq!(of("frt_no_learning").count(), 2 * 4);
    assert_eq!(of("scratch_no_learning").count(), 2 * 4);
    for row in of("scratch_no_learning") {
        assert_eq!((row[4], row[5]), ("699", "escape"));
        let ret: f64 = row[3].parse().unwrap();
        assert!((ret - never["mean_return"].as_f64().unwrap()).abs() < 1e-3);
    }
    assert!(
        std::fs::read_to_string(out.join("report.md"))
            .unwrap()
            .contains("**scratch, no learning (β0 = 0)**")
    );
}
