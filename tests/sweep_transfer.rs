//! `facl sweep` over an experiment base: each point's numbers against `facl experiment` and
//! `experiment::run` on the same seed, shared source runs, bad keys, and a killed and resumed
//! sweep and merged shards against the uninterrupted sweep (byte for byte).

mod sweep_support;

use std::path::{Path, PathBuf};

use facl::config::keys::{Definition, KeyPath, Overrides, Value};
use facl::experiment::{self, Experiment};
use facl::sweep::Sweep;
use facl::train::Backend;
use sweep_support::{
    assert_refused, assert_same_outputs, chunk_files, csv_file, facl, kill_sweep, merge, read,
    resume_matches, run_shards, sweep, text,
};

fn configs() -> PathBuf {
    std::env::current_dir().unwrap().join("configs")
}

/// A sweep file in `dir` over the shipped pursuit experiment.
fn sweep_file(dir: &Path, name: &str, sweep_extra: &str, rest: &str) -> PathBuf {
    let path = dir.join(name);
    let text = format!(
        "[sweep]\nbase = \"{}\"\ntrials = 2\n{sweep_extra}\n{rest}\n",
        configs().join("experiment_pursuit.toml").display()
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// `sweep.csv`'s value of `column` at row `point` (empty: `None`).
fn cell(
    table: &(csv::StringRecord, Vec<csv::StringRecord>),
    point: usize,
    column: &str,
) -> Option<f64> {
    let c = table
        .0
        .iter()
        .position(|h| h == column)
        .unwrap_or_else(|| panic!("no column {column}"));
    let field = &table.1[point][c];
    (!field.is_empty()).then(|| field.parse().unwrap())
}

/// Every row of a transfer report against the point's `frt_`, `scratch_` and `effect_` columns:
/// the same f64 values, not merely close ones.
fn assert_point_is_report(
    table: &(csv::StringRecord, Vec<csv::StringRecord>),
    point: usize,
    rows: &[(String, [Option<[f64; 3]>; 3])],
) {
    for (key, parts) in rows {
        for (prefix, part) in ["frt", "scratch", "effect"].iter().zip(parts) {
            let column = format!("{prefix}_{key}");
            if !table.0.iter().any(|h| h == format!("{column}_mean")) {
                assert!(part.is_none() || *prefix != "effect", "{column} missing");
                continue;
            }
            let got = ["mean", "lo", "hi"].map(|s| cell(table, point, &format!("{column}_{s}")));
            assert_eq!(got, part.map_or([None; 3], |p| p.map(Some)), "{column}");
        }
    }
}

#[test]
fn experiment_sweep_points_are_facl_experiment_on_the_same_seed() {
    let dir = tempfile::tempdir().unwrap();
    let path = sweep_file(
        dir.path(),
        "s.toml",
        "",
        "[grid]\n\"target.game.penalty\" = [0.2, 0.6]",
    );
    let common = ["--episodes", "150", "--seed", "5", "--backend", "cpu"];

    // Both points share one source task: it is trained once per trial.
    // Overrides reach the experiment table with both tasks inlined, as `--episodes`/`--seed` do.
    let flags = vec![
        (
            KeyPath::parse("run.episodes"),
            Value::flag("--episodes", 150),
        ),
        (KeyPath::parse("run.seed"), Value::flag("--seed", 5)),
    ];
    let overrides = Overrides {
        every_task: flags.clone(),
        set: Vec::new(),
    };
    let loaded = Sweep::load(&path, &overrides).unwrap();
    let plan = loaded.plan().unwrap();
    assert_eq!(loaded.experiment.as_ref().unwrap().sources.len(), 1);
    assert_eq!(plan.source_jobs, 2);
    // 2 points × 2 conditions × 2 trials of 1,176,490 target rules, each FRT job also holding
    // its 490-rule source: f32 critic and actor.
    assert_eq!(plan.jobs, 8);
    assert_eq!(plan.bytes_per_trial, 8 * (1_176_490 + 490));

    let out_dir = dir.path().join("sweep");
    sweep(path.to_str().unwrap(), &out_dir, &common);
    let table = csv_file(&out_dir.join("sweep.csv"));
    assert_eq!(table.1.len(), 2);

    // Point 1 (p = 0.6) is the shipped experiment itself: `facl experiment` on the same seed.
    let experiment_dir = dir.path().join("experiment");
    let experiment_file = configs().join("experiment_pursuit.toml");
    let mut args = vec![
        "experiment",
        experiment_file.to_str().unwrap(),
        "--trials",
        "2",
        "--out",
        experiment_dir.to_str().unwrap(),
    ];
    args.extend(common);
    let out = facl(&args);
    assert!(out.status.success(), "{}", text(&out));
    // metrics.json holds the same numbers (serde_json's float parsing may differ from the exact
    // value in the last bit, so this comparison allows that; the in-process one below is exact).
    let metrics: serde_json::Value =
        serde_json::from_slice(&read(&experiment_dir.join("metrics.json"))).unwrap();
    let mut compared = 0;
    for row in metrics["rows"].as_array().unwrap() {
        let key = row["key"].as_str().unwrap();
        for (prefix, part) in [
            ("frt", "transfer"),
            ("scratch", "scratch"),
            ("effect", "effect"),
        ] {
            for s in ["mean", "lo", "hi"] {
                let Some(expected) = row[part][s].as_f64() else {
                    continue;
                };
                let got = cell(&table, 1, &format!("{prefix}_{key}_{s}")).unwrap();
                assert!(
                    (got - expected).abs() <= 1e-12 * expected.abs().max(1.0),
                    "{prefix}_{key}_{s}: {got} vs {expected}"
                );
                compared += 1;
            }
        }
    }
    assert!(compared > 60, "{compared}");
    // The Kaplan–Meier medians and the paired restricted-mean test are the experiment's too.
    let survival = &metrics["survival"];
    for condition in ["frt", "scratch"] {
        for (json, csv) in [("median", "median"), ("lo", "lo"), ("hi", "hi")] {
            let expected = survival[condition][json].as_f64();
            let got = cell(&table, 1, &format!("{condition}_km_{csv}"));
            assert_eq!(got, expected, "{condition}_km_{csv}");
        }
    }
    let p = cell(&table, 1, "rmst_p");
    assert!(
        p.is_some(),
        "a trial reaches the threshold in 150 episodes: {survival}"
    );
    assert_eq!(p, survival["rmst"]["p"].as_f64());
    let difference = cell(&table, 1, "rmst_difference");
    assert_eq!(difference, survival["rmst"]["difference"]["mean"].as_f64());
    // ... and its episodes are the experiment's, row for row (a sweep runs no controls).
    let (_, sweep_rows) = csv_file(&out_dir.join("episodes.csv"));
    let (_, experiment_rows) = csv_file(&experiment_dir.join("episodes.csv"));
    let point1: Vec<Vec<&str>> = sweep_rows
        .iter()
        .filter(|r| &r[0] == "1")
        .map(|r| r.iter().skip(2).collect())
        .collect();
    let experiment: Vec<Vec<&str>> = experiment_rows
        .iter()
        .filter(|r| ["frt", "scratch"].contains(&&r[0]))
        .map(|r| r.iter().collect())
        .collect();
    assert_eq!(point1, experiment);

    // Both points are `experiment::run` (what `facl experiment` calls) with the point's target
    // penalty, to the bit: p = 0.2 in the target only, and the shipped p = 0.6.
    for (point, penalty) in [(0, 0.2), (1, 0.6)] {
        let text = format!("target.game.penalty={penalty}");
        let (key, val) = facl::config::parse_assignment(&text).unwrap();
        let target_only = Overrides {
            every_task: [(KeyPath::parse("run.trials"), Value::flag("--trials", 2))]
                .into_iter()
                .chain(flags.clone())
                .collect(),
            set: vec![(
                KeyPath::parse(&key),
                Value {
                    val,
                    definition: Definition::Set { text, position: 1 },
                },
            )],
        };
        let experiment =
            Experiment::load(&configs().join("experiment_pursuit.toml"), &target_only).unwrap();
        let results = experiment::run(&experiment, Backend::Cpu, &|_, _| {}).unwrap();
        let estimate = |e: Option<facl::metrics::Estimate>| e.map(|e| [e.mean, e.lo, e.hi]);
        let rows: Vec<(String, [Option<[f64; 3]>; 3])> = results
            .report
            .rows
            .iter()
            .map(|r| {
                (
                    r.key.clone(),
                    [
                        estimate(r.transfer),
                        estimate(r.scratch),
                        estimate(r.effect),
                    ],
                )
            })
            .collect();
        assert!(rows.len() > 10);
        assert_point_is_report(&table, point, &rows);
        assert_eq!(
            cell(&table, point, "threshold"),
            Some(results.report.threshold)
        );
    }
    // The two target penalties give different numbers (the test compares something).
    assert_ne!(
        cell(&table, 0, "scratch_asymptotic_mean"),
        cell(&table, 1, "scratch_asymptotic_mean")
    );

    let report = std::fs::read_to_string(out_dir.join("report.md")).unwrap();
    assert!(report.contains("effect_time_to_threshold"), "{report}");
    assert!(report.contains("## Best point"), "{report}");
    assert!(out_dir.join("sweep.png").is_file());
}

#[test]
fn bad_experiment_sweeps_name_file_key_and_allowed_values() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "",
            "[grid]\n\"game.penalty\" = [0.1]",
            "grid.\"game.penalty\": with an experiment base a key starts with one of `source.`, `target.`, `transfer.`",
        ),
        (
            "",
            "[grid]\n\"target.run.seed\" = [1, 2]",
            "grid.\"target.run.seed\": cannot be swept",
        ),
        (
            "",
            "[grid]\n\"transfer.tiez\" = [\"first\"]",
            "unknown field `tiez`",
        ),
        (
            "",
            "[grid]\n\"transfer.ties\" = [\"last\"]",
            "grid.\"transfer.ties\": at the point transfer.ties = \"last\"",
        ),
        (
            "",
            "[grid]\n\"target.learning.gamma\" = [1.5]",
            "grid.\"target.learning.gamma\": at the point",
        ),
        (
            "conditions = [\"frt\", \"frt\"]",
            "[grid]\n\"target.game.penalty\" = [0.1]",
            "sweep.conditions",
        ),
        (
            "conditions = [\"frt\"]",
            "[grid]\n\"target.game.penalty\" = [0.1]",
            "metrics.threshold: a fraction threshold",
        ),
        (
            "",
            "[grid]\n\"target.game.penalty\" = [0.1]\n[best]\nmetric = \"time_to_threshold\"\ngoal = \"min\"",
            "best.metric: unknown metric `time_to_threshold`; allowed: frt_jumpstart, scratch_jumpstart, effect_jumpstart",
        ),
    ];
    for (i, (extra, rest, expected)) in cases.iter().enumerate() {
        let path = sweep_file(dir.path(), &format!("bad{i}.toml"), extra, rest);
        assert_refused(&path, &dir.path().join(format!("o{i}")), expected);
    }
}

#[test]
fn a_killed_experiment_sweep_resumes_to_the_uninterrupted_result_and_shards_merge_to_it() {
    let dir = tempfile::tempdir().unwrap();
    // 2 source penalties × 3 target penalties × 2 conditions × 2 trials in chunks of one job:
    // 24 target batches; 2 distinct sources × 2 trials in 4 source batches. Batches this small
    // leave the kill below time to land mid-run.
    let path = sweep_file(
        dir.path(),
        "s.toml",
        "chunk_trials = 1",
        "[grid]\n\"source.game.penalty\" = [0.2, 0.4]\n\"target.game.penalty\" = [0.2, 0.6, 1.0]\n\
         [metrics]\nwindow = 5\nsmoothing = 3\nresamples = 200\n",
    );
    let config = path.to_str().unwrap();
    let common = ["--episodes", "40", "--seed", "3", "--backend", "cpu"];
    let whole = dir.path().join("whole");
    let out = sweep(config, &whole, &common);
    assert!(
        text(&out).contains("source: 2 distinct source tasks × 2 trials = 4 source trials"),
        "{}",
        text(&out)
    );
    assert_eq!(chunk_files(&whole).len(), 24);
    assert!(whole.join("chunks/source-00003.safetensors").is_file());
    assert!(whole.join("heatmap_effect_time_to_threshold.png").is_file());

    // Kill a sweep once a few target chunks are written, then resume it.
    let killed = dir.path().join("killed");
    let written = kill_sweep(config, &killed, &common, 3, 24);
    resume_matches(config, &killed, &common, &written, 24, &whole);
    // run.json's wall time and agent-steps are those of both invocations.
    let timing = facl::sweep::Timing::load(&killed).unwrap();
    assert_eq!(timing.invocations.len(), 2);
    assert!(
        timing
            .invocations
            .iter()
            .all(|i| i.wall_seconds > 0.0 && i.agent_steps > 0)
    );
    let run: serde_json::Value = serde_json::from_slice(&read(&killed.join("run.json"))).unwrap();
    // (serde_json's float parsing may be off in the last bit.)
    let wall = run["wall_seconds"].as_f64().unwrap();
    assert!((wall - timing.wall_seconds()).abs() < 1e-9, "{wall}");
    assert_eq!(run["agent_steps"].as_u64(), Some(timing.agent_steps()));

    // Three shards, each training the source chunks its target chunks start from, then merge.
    let shards = run_shards(config, dir.path(), &common, 3);
    let merged = dir.path().join("merged");
    let out = merge(&shards, &merged);
    assert!(out.status.success(), "{}", text(&out));
    assert_same_outputs(&merged, &whole, "after merge");
    assert_eq!(
        facl::sweep::Timing::load(&merged)
            .unwrap()
            .invocations
            .len(),
        3
    );
}

/// An experiment sweep's best point is confirmed on fresh trials as a task sweep's is: the best
/// point and the runner-up are trained again, sources, FRT and both conditions, on stream indices
/// after the search's, and the lead is exactly what `facl experiment` gives on those trials.
#[test]
fn an_experiment_sweeps_best_point_is_confirmed_on_fresh_trials() {
    let dir = tempfile::tempdir().unwrap();
    let path = sweep_file(
        dir.path(),
        "s.toml",
        "",
        "[grid]\n\"target.game.penalty\" = [0.2, 0.6]\n[best]\nmetric = \"effect_jumpstart\"\ngoal = \"max\"",
    );
    let out_dir = dir.path().join("sweep");
    sweep(
        path.to_str().unwrap(),
        &out_dir,
        &["--episodes", "60", "--seed", "5", "--backend", "cpu"],
    );
    let report = std::fs::read_to_string(out_dir.join("report.md")).unwrap();
    let marker = "trained again beside the runner-up, target.game.penalty = ";
    let at = report.find(marker).unwrap_or_else(|| panic!("{report}")) + marker.len();
    let runner_up = &report[at..at + 3];
    let best = if runner_up == "0.2" { "0.6" } else { "0.2" };
    assert!(
        report[at..].starts_with(&format!("{runner_up}, on trials 2–3")),
        "{report}"
    );

    // The same points by `facl experiment` with four trials: trials 2 and 3 are the fresh ones.
    let experiment_file = configs().join("experiment_pursuit.toml");
    let jumpstart_effects = |penalty: &str| -> Vec<f64> {
        let out = dir.path().join(format!("experiment{penalty}"));
        let set = format!("target.game.penalty={penalty}");
        let ran = facl(&[
            "experiment",
            experiment_file.to_str().unwrap(),
            "--trials",
            "4",
            "--episodes",
            "60",
            "--seed",
            "5",
            "--backend",
            "cpu",
            "--set",
            &set,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(ran.status.success(), "{}", text(&ran));
        let metrics: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap())
                .unwrap();
        let row = metrics["rows"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["key"] == "jumpstart")
            .unwrap();
        let value = |side: &str, trial: u64| {
            row[side]
                .as_array()
                .unwrap()
                .iter()
                .find(|v| v["trial"] == trial)
                .unwrap()["value"]
                .as_f64()
                .unwrap()
        };
        [2, 3]
            .map(|k| value("frt_values", k) - value("scratch_values", k))
            .to_vec()
    };
    let (b, r) = (jumpstart_effects(best), jumpstart_effects(runner_up));
    let lead = (b[0] - r[0] + b[1] - r[1]) / 2.0;
    let expected = format!("it leads by {}", facl::text::number(lead));
    assert!(report.contains(&expected), "{expected}\n{report}");
}
