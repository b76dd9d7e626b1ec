//! The references beside a learner (`controls`): the runner's straight lines against a
//! simulation of the game written here independently (f64, pure pursuit as eq. 33 moves a body
//! of constant heading over a step), and the no-learning control, which without exploration
//! noise must be the never-turning line exactly.

use std::process::Command;

use facl::config::Task;
use facl::controls::{self, Control, StraightLine};
use facl::output::weights::WeightFile;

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

/// `facl experiment` of the shipped pursuit experiment on the CPU, `[trials, episodes]`, each
/// of `sets` a `--set`, into `out`; its standard output once it has succeeded.
fn experiment(out: &std::path::Path, [trials, episodes]: [&str; 2], sets: &[&str]) -> String {
    let mut command = Command::new(env!("CARGO_BIN_EXE_facl"));
    command
        .args(["experiment", "configs/experiment_pursuit.toml"])
        .args([
            "--trials",
            trials,
            "--episodes",
            episodes,
            "--backend",
            "cpu",
            "-q",
        ])
        .args(["--out", out.to_str().unwrap()]);
    for set in sets {
        command.args(["--set", set]);
    }
    let run = command.output().unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    String::from_utf8_lossy(&run.stdout).into_owned()
}

#[test]
fn the_no_learning_control_without_noise_is_the_never_turning_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp");
    let stdout = experiment(
        &out,
        ["2", "4"],
        &[
            "controls.no_learning=true",
            "target.learning.sigma0=0",
            "metrics.window=2",
            "metrics.smoothing=1",
        ],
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

fn weights(rules: usize) -> facl::engine::LearnerWeights {
    facl::engine::LearnerWeights {
        actor: (0..rules).map(|i| i as f32).collect(),
        critic: (0..rules).map(|i| 1000.0 + i as f32).collect(),
    }
}

fn sorted(values: &[f32]) -> Vec<f32> {
    let mut v = values.to_vec();
    v.sort_by(f32::total_cmp);
    v
}

#[test]
fn the_shuffled_mapping_is_a_seeded_permutation_of_each_learners_rules() {
    let original = weights(49);
    let shuffled = controls::shuffled(&original, 7);
    // The same values, each rule's (actor, critic) pair kept together, in another order.
    assert_eq!(sorted(&shuffled.actor), original.actor);
    assert_eq!(sorted(&shuffled.critic), original.critic);
    for (a, c) in shuffled.actor.iter().zip(&shuffled.critic) {
        assert_eq!(*c, 1000.0 + a);
    }
    let moved = (0..49).filter(|&i| shuffled.actor[i] != original.actor[i]);
    assert!(moved.count() > 40, "{:?}", shuffled.actor);
    // Deterministic from its seed; another seed, another order.
    assert_eq!(controls::shuffled(&original, 7), shuffled);
    assert_ne!(controls::shuffled(&original, 8), shuffled);
    // Each trial and each learner draws its own permutation from the run's seed.
    let seeds = [
        controls::shuffle_seed(1, 0, 0),
        controls::shuffle_seed(1, 1, 0),
        controls::shuffle_seed(1, 0, 1),
        controls::shuffle_seed(2, 0, 0),
    ];
    for (i, a) in seeds.iter().enumerate() {
        assert!(seeds[i + 1..].iter().all(|b| b != a), "{seeds:?}");
    }
    let mut both = vec![weights(49), weights(49)];
    Control::Shuffled.alter(&mut both, 1, 3);
    assert_eq!(
        both[0],
        controls::shuffled(&original, controls::shuffle_seed(1, 3, 0))
    );
    assert_eq!(
        both[1],
        controls::shuffled(&original, controls::shuffle_seed(1, 3, 1))
    );
    assert_ne!(both[0], both[1]);

    let mut actor_only = vec![weights(4)];
    Control::ActorOnly.alter(&mut actor_only, 1, 0);
    assert_eq!(actor_only[0].actor, [0.0, 1.0, 2.0, 3.0]);
    assert_eq!(actor_only[0].critic, [0.0; 4]);
    let mut critic_only = vec![weights(4)];
    Control::CriticOnly.alter(&mut critic_only, 1, 0);
    assert_eq!(critic_only[0].actor, [0.0; 4]);
    assert_eq!(critic_only[0].critic, [1000.0, 1001.0, 1002.0, 1003.0]);
}

fn json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

fn number(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// With neither critic nor actor learning in the target, each control's final weights are its
/// start: FRT's, with the critic or the actor at zeros, or on permuted rules.
#[test]
fn controls_train_in_the_batch_start_as_defined_and_get_their_table_against_frt() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp");
    experiment(
        &out,
        ["6", "10"],
        &[
            "controls.no_learning=false",
            "controls.actor_only=true",
            "controls.critic_only=true",
            "controls.shuffled=true",
            "target.learning.alpha0=0",
            "target.learning.beta0=0",
            "metrics.window=5",
            "metrics.smoothing=5",
        ],
    );
    let load = |condition: &str| {
        WeightFile::load(&out.join(condition).join("weights.safetensors")).unwrap()
    };
    let frt = load("frt");
    let (actor_only, critic_only, shuffled) =
        (load("actor_only"), load("critic_only"), load("shuffled"));
    let seed = json(&out.join("run.json"))["seed"].as_u64().unwrap();
    let evader = frt.learner_index("evader").unwrap();
    for trial in 0..6 {
        let f = &frt.per_trial[trial][evader];
        assert!(f.critic.iter().any(|&c| c != 0.0) && f.actor.iter().any(|&a| a != 0.0));
        let a = &actor_only.per_trial[trial][evader];
        assert_eq!(
            (&a.actor, a.critic.iter().all(|&c| c == 0.0)),
            (&f.actor, true)
        );
        let c = &critic_only.per_trial[trial][evader];
        assert_eq!(
            (&c.critic, c.actor.iter().all(|&a| a == 0.0)),
            (&f.critic, true)
        );
        let s = &shuffled.per_trial[trial][evader];
        assert_eq!(sorted(&s.actor), sorted(&f.actor));
        assert_ne!(s.actor, f.actor);
        // The evader is the target's only learner: learner 0 of the seed's derivation.
        assert_eq!(
            *s,
            controls::shuffled(f, controls::shuffle_seed(seed, trial as u32, 0))
        );
    }
    let csv = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
    for condition in ["frt", "scratch", "actor_only", "critic_only", "shuffled"] {
        let rows = csv
            .lines()
            .filter(|l| l.starts_with(&format!("{condition},")));
        assert_eq!(rows.count(), 6 * 10, "{condition}");
        assert!(out.join(condition).join("episodes.csv").is_file());
    }
    assert!(!out.join("frt_no_learning").exists());

    let metrics = json(&out.join("metrics.json"));
    let main = metrics["rows"].as_array().unwrap();
    let controls = metrics["controls"].as_array().unwrap();
    let names: Vec<&str> = controls
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["actor_only", "critic_only", "shuffled"]);
    let mut p = Vec::new();
    let mut p_holm = Vec::new();
    for row in main
        .iter()
        .chain(controls.iter().flat_map(|c| c["rows"].as_array().unwrap()))
    {
        p.push(row["p"].as_f64());
        p_holm.push(row["p_holm"].as_f64());
    }
    // Holm over every table's rows together, and nothing marked but from its adjusted p.
    assert_eq!(metrics["holm_family"], p.iter().flatten().count());
    assert_eq!(facl::metrics::holm(&p), p_holm);
    for control in controls {
        let rows = control["rows"].as_array().unwrap();
        let keys = |rows: &[serde_json::Value]| -> Vec<String> {
            rows.iter()
                .map(|r| r["key"].as_str().unwrap().to_string())
                .collect()
        };
        assert_eq!(keys(rows), keys(main));
        assert_eq!(control["pairs"], 6);
        for (row, main_row) in rows.iter().zip(main) {
            assert_eq!(row["frt"], main_row["frt"], "{}", row["key"]);
            if row["effect_kind"] != "difference" || row["effect"].is_null() {
                continue;
            }
            // Control − FRT with learning, trial k with trial k.
            let of = |values: &serde_json::Value, trial: u64| {
                values
                    .as_array()
                    .unwrap()
                    .iter()
                    .find(|v| v["trial"] == trial)
                    .map(|v| number(&v["value"]))
            };
            let differences: Vec<f64> = (0..6)
                .filter_map(|k| Some(of(&row["control_values"], k)? - of(&row["frt_values"], k)?))
                .collect();
            let mean = differences.iter().sum::<f64>() / differences.len() as f64;
            let effect = number(&row["effect"]["mean"]);
            assert!(
                (effect - mean).abs() < 1e-9,
                "{}: {effect} vs {mean}",
                row["key"]
            );
        }
    }
    // The critic-only control starts with FRT's critic and a zero actor: its first episodes
    // are scratch's (same seeds, and with β0 = 0 neither's actor moves).
    let jumpstart = |rows: &serde_json::Value| {
        rows.as_array()
            .unwrap()
            .iter()
            .find(|r| r["key"] == "jumpstart")
            .cloned()
            .unwrap()
    };
    let critic_jumpstart = jumpstart(&controls[1]["rows"]);
    assert_eq!(
        critic_jumpstart["control"],
        jumpstart(&metrics["rows"])["scratch"]
    );
    let rates = metrics["outcome_rates"].as_array().unwrap();
    assert_eq!(rates.len(), 5 * 3);
    assert!(
        rates
            .iter()
            .all(|r| r["episode"] == serde_json::json!([4.0, 9.0]))
    );
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("### Controls against FRT with learning"));
    assert!(report.contains("**shuffled mapping (FRT's values on permuted rules)** (`shuffled`)"));
    assert!(out.join("outcome_rates.png").is_file());
}
