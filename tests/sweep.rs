//! `facl sweep` and `facl merge`: the grid, the plan, the statistics against hand computation,
//! common random numbers against `facl run`, a killed and resumed sweep against an uninterrupted
//! one, and merged shards against the whole sweep (byte for byte).

mod sweep_support;

use std::path::{Path, PathBuf};

use facl::config::GameSection;
use facl::config::keys::Overrides;
use facl::sweep::{Shard, Sweep};
use sweep_support::{
    assert_refused, assert_same_outputs, chunk_files, csv_file, facl, kill_sweep, merge,
    resume_matches, run_shards, sweep, text,
};

fn base() -> String {
    std::env::current_dir()
        .unwrap()
        .join("configs/pursuit_1v1.toml")
        .display()
        .to_string()
}

/// A sweep file in `dir` over the shipped 1v1 task with the given `[sweep]` extras and grid.
fn sweep_file(dir: &Path, name: &str, sweep_extra: &str, grid: &str) -> PathBuf {
    let path = dir.join(name);
    let text = format!(
        "[sweep]\nbase = \"{}\"\ntrials = 2\n{sweep_extra}\n[grid]\n{grid}\n[metrics]\nwindow = 5\nsmoothing = 3\nresamples = 200\n",
        base()
    );
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn grid_is_the_cartesian_product_with_the_last_key_fastest() {
    let dir = tempfile::tempdir().unwrap();
    let path = sweep_file(
        dir.path(),
        "s.toml",
        "",
        "\"learning.sigma0\" = [1.0, 2.0, 3.0]\n\"game.penalty\" = [0.1, 0.7]",
    );
    let sweep = Sweep::load(&path, &Overrides::default()).unwrap();
    assert_eq!(sweep.keys, ["game.penalty", "learning.sigma0"]);
    let seen: Vec<(f32, f32)> = sweep
        .points
        .iter()
        .map(|p| {
            let GameSection::Pursuit(game) = &p.task.spec.game else {
                panic!("pursuit")
            };
            (game.penalty, p.task.learners[0].hyper.sigma0)
        })
        .collect();
    assert_eq!(
        seen,
        [
            (0.1, 1.0),
            (0.1, 2.0),
            (0.1, 3.0),
            (0.7, 1.0),
            (0.7, 2.0),
            (0.7, 3.0)
        ]
    );
    assert!(sweep.points.iter().all(|p| p.task.run().trials == 2));
}

#[test]
fn plan_cuts_point_major_chunks_and_shards_take_every_nth() {
    let dir = tempfile::tempdir().unwrap();
    let path = sweep_file(
        dir.path(),
        "s.toml",
        "chunk_trials = 3",
        "\"game.penalty\" = [0.0, 0.5, 1.0, 1.5]",
    );
    let sweep = Sweep::load(&path, &Overrides::default()).unwrap();
    let plan = sweep.plan().unwrap();
    assert_eq!(plan.jobs, 8);
    assert_eq!(plan.chunks, [0..3, 3..6, 6..8]);
    // 7·7·10 rules, critic and actor, 4 bytes each.
    assert_eq!(plan.bytes_per_trial, 490 * 8);
    let shard: Shard = "1/2".parse().unwrap();
    assert_eq!(plan.shard_chunks(Some(shard)), [1]);
    assert_eq!(plan.shard_chunks(None), [0, 1, 2]);
    assert!("2/2".parse::<Shard>().is_err());
}

#[test]
fn bad_sweep_files_name_file_key_and_allowed_values() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "trails = 3",
            "\"game.penalty\" = [0.1]",
            "unknown field `trails`",
        ),
        (
            "",
            "\"run.seed\" = [1, 2]",
            "grid.\"run.seed\": cannot be swept",
        ),
        (
            "",
            "\"game.penalty\" = []",
            "grid.\"game.penalty\": needs at least one value",
        ),
        (
            "",
            "\"game.penalty\" = [\"high\"]",
            "grid.\"game.penalty\": at the point game.penalty = \"high\"",
        ),
        (
            "",
            "\"learning.gamma\" = [0.5, 1.0]",
            "learning.gamma: must be in [0, 1)",
        ),
        (
            "chunk_trials = 0",
            "\"game.penalty\" = [0.1]",
            "sweep.chunk_trials",
        ),
        // Conditions belong to experiment bases.
        (
            "conditions = [\"scratch\"]",
            "\"game.penalty\" = [0.1]",
            "sweep.conditions: only a sweep whose base is an experiment",
        ),
    ];
    for (i, (extra, grid, expected)) in cases.iter().enumerate() {
        let path = sweep_file(dir.path(), &format!("bad{i}.toml"), extra, grid);
        assert_refused(&path, &dir.path().join(format!("o{i}")), expected);
    }
    let path = dir.path().join("best.toml");
    std::fs::write(
        &path,
        format!(
            "[sweep]\nbase = \"{}\"\ntrials = 2\n[grid]\n\"game.penalty\" = [0.1]\n[best]\nmetric = \"speed\"\ngoal = \"min\"\n",
            base()
        ),
    )
    .unwrap();
    let out = facl(&[
        "sweep",
        path.to_str().unwrap(),
        "--episodes",
        "60",
        "--out",
        dir.path().join("o_best").to_str().unwrap(),
    ]);
    let message = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{message}");
    assert!(
        message.contains("best.metric: unknown metric `speed`; allowed: rate_escape_last"),
        "{message}"
    );
}

/// Column `name` of a CSV file's rows.
fn column(rows: &[csv::StringRecord], header: &csv::StringRecord, name: &str) -> Vec<String> {
    let c = header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("{name}"));
    rows.iter().map(|r| r[c].to_string()).collect()
}

#[test]
fn points_are_plain_runs_on_common_random_numbers_and_statistics_match_the_episodes() {
    let dir = tempfile::tempdir().unwrap();
    let path = sweep_file(dir.path(), "s.toml", "", "\"game.penalty\" = [0.0, 0.6]");
    let out_dir = dir.path().join("sweep");
    let out = facl(&[
        "sweep",
        path.to_str().unwrap(),
        "--episodes",
        "20",
        "--seed",
        "7",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));

    // Point 1 (p = 0.6) is exactly `facl run` of that task on the same seed: trial k of every
    // point is trial k of the seed's stream.
    let run_dir = dir.path().join("run");
    let out = facl(&[
        "run",
        &base(),
        "--trials",
        "2",
        "--episodes",
        "20",
        "--seed",
        "7",
        "--set",
        "game.penalty=0.6",
        "--out",
        run_dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    let (sweep_header, sweep_rows) = csv_file(&out_dir.join("episodes.csv"));
    let (run_header, run_rows) = csv_file(&run_dir.join("episodes.csv"));
    assert_eq!(
        &sweep_header.iter().skip(2).collect::<Vec<_>>(),
        &run_header.iter().collect::<Vec<_>>()
    );
    let point1: Vec<Vec<String>> = sweep_rows
        .iter()
        .filter(|r| &r[0] == "1")
        .map(|r| r.iter().skip(2).map(String::from).collect())
        .collect();
    let run: Vec<Vec<String>> = run_rows
        .iter()
        .map(|r| r.iter().map(String::from).collect())
        .collect();
    assert_eq!(point1, run);
    assert!(
        sweep_rows
            .iter()
            .filter(|r| &r[0] == "1")
            .all(|r| &r[1] == "0.6")
    );

    // sweep.csv means against the episodes, by hand: last 5 episodes of each of the 2 trials.
    let (stats_header, stats_rows) = csv_file(&out_dir.join("sweep.csv"));
    let points = column(&sweep_rows, &sweep_header, "point");
    let episodes = column(&sweep_rows, &sweep_header, "episode");
    let steps = column(&sweep_rows, &sweep_header, "steps");
    let outcomes = column(&sweep_rows, &sweep_header, "outcome");
    for (p, row) in stats_rows.iter().enumerate() {
        let last: Vec<usize> = (0..sweep_rows.len())
            .filter(|&i| points[i] == p.to_string() && episodes[i].parse::<u32>().unwrap() >= 15)
            .collect();
        assert_eq!(last.len(), 10);
        let escape_rate = last.iter().filter(|&&i| outcomes[i] == "escape").count() as f64 / 10.0;
        let mean_steps = last
            .iter()
            .map(|&i| steps[i].parse::<f64>().unwrap())
            .sum::<f64>()
            / 10.0;
        let get = |name: &str| -> f64 {
            let c = stats_header.iter().position(|h| h == name).unwrap();
            row[c].parse().unwrap()
        };
        assert!((get("rate_escape_last_mean") - escape_rate).abs() < 1e-12);
        assert!((get("steps_last_mean") - mean_steps).abs() < 1e-9);
        assert!(get("steps_last_lo") <= mean_steps && mean_steps <= get("steps_last_hi"));
        assert_eq!(get("trials"), 2.0);
    }
    let report = std::fs::read_to_string(out_dir.join("report.md")).unwrap();
    assert!(report.contains("Common random numbers"), "{report}");
    assert!(report.contains("## Best point"), "{report}");
    assert!(out_dir.join("sweep.png").is_file());
}

#[test]
fn a_killed_sweep_resumes_to_the_uninterrupted_result_and_shards_merge_to_it() {
    let dir = tempfile::tempdir().unwrap();
    // 10 points × 2 trials in chunks of one trial: 20 batches.
    let grid = "\"game.penalty\" = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]";
    let path = sweep_file(dir.path(), "s.toml", "chunk_trials = 1", grid);
    let config = path.to_str().unwrap();
    let common = ["--episodes", "40", "--seed", "3"];
    let whole = dir.path().join("whole");
    sweep(config, &whole, &common);
    assert_eq!(chunk_files(&whole).len(), 20);

    // Kill a sweep once a few chunks are written.
    let killed = dir.path().join("killed");
    let written = kill_sweep(config, &killed, &common, 3, 20);
    // Every chunk present is complete: its header and 40 episodes of one trial.
    for chunk in &written {
        assert_eq!(
            std::fs::read_to_string(chunk).unwrap().lines().count(),
            41,
            "{}",
            chunk.display()
        );
    }

    // A different configuration is refused, naming the difference.
    let out = facl(&[
        "sweep",
        config,
        "--out",
        killed.to_str().unwrap(),
        "--resume",
        "--episodes",
        "40",
        "--seed",
        "4",
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        text(&out).contains("sweep.base.run.seed: 3 there, 4 here"),
        "{}",
        text(&out)
    );
    resume_matches(config, &killed, &common, &written, 20, &whole);

    // Three shards, then merge.
    let shards = run_shards(config, dir.path(), &common, 3);
    let merged = dir.path().join("merged");
    let out = merge(&shards[..2], &merged);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        text(&out).contains("lack chunks 2, 5, 8, 11, 14, 17 of 20"),
        "{}",
        text(&out)
    );
    let out = merge(&shards, &merged);
    assert!(out.status.success(), "{}", text(&out));
    assert_same_outputs(&merged, &whole, "after merge");
    // The merged run.json sums the shards' work: the same agent-steps as the whole sweep, the
    // wall time of every shard's invocations.
    let run_json = |dir: &Path| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(dir.join("run.json")).unwrap()).unwrap()
    };
    let merged_run = run_json(&merged);
    assert_eq!(merged_run["agent_steps"], run_json(&whole)["agent_steps"]);
    let shard_walls: f64 = shards
        .iter()
        .map(|s| run_json(s)["wall_seconds"].as_f64().unwrap())
        .sum();
    let merged_wall = merged_run["wall_seconds"].as_f64().unwrap();
    assert!(
        (merged_wall - shard_walls).abs() < 1e-9,
        "{merged_wall} vs {shard_walls}"
    );
    assert_eq!(merged_run["backend"], run_json(&whole)["backend"]);

    // Merging again into the merged sweep needs --force (merge has no --resume).
    let out = merge(&shards, &merged);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        text(&out).contains("pass --force to replace it"),
        "{}",
        text(&out)
    );
    assert!(!text(&out).contains("--resume"), "{}", text(&out));
    // A directory that no sweep wrote is named as such.
    let out = merge(
        &[shards[0].clone(), dir.path().to_path_buf()],
        &dir.path().join("m2"),
    );
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        text(&out).contains("DIR: not a sweep shard directory (no sweep.json)"),
        "{}",
        text(&out)
    );
}

/// SIGTERM (as Slurm sends before it preempts a job) stops a sweep at the end of its episodes:
/// exit 75, the record says so, and `--resume` gives the uninterrupted sweep's bytes. A chunk
/// file cut short at a line boundary, or another chunk's file copied over it, is set aside on
/// resume and run again; `facl merge` refuses it, a directory named twice and the whole sweep
/// beside its shards, writing nothing.
#[test]
#[cfg(unix)] // stopped by signals sent with `kill`
fn stopped_sweeps_say_so_and_chunk_files_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let grid = "\"game.penalty\" = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]";
    let path = sweep_file(dir.path(), "s.toml", "chunk_trials = 1", grid);
    let config = path.to_str().unwrap();
    let common = [
        "--episodes",
        "300",
        "--seed",
        "3",
        "--backend",
        "cpu",
        "--threads",
        "1",
    ];
    let whole = dir.path().join("whole");
    sweep(config, &whole, &common);

    let stopped = dir.path().join("stopped");
    let mut args = vec!["sweep", config, "--out", stopped.to_str().unwrap()];
    args.extend(common);
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_facl"))
        .args(&args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    while chunk_files(&stopped).len() < 2 {
        assert!(
            std::time::Instant::now() < deadline,
            "no chunk written in time"
        );
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    // SAFETY: kill() only sends a signal to the child, which has not been waited for yet.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(facl::error::INTERRUPTED_EXIT),
        "{stderr}"
    );
    assert!(stderr.contains("stopped by a signal after"), "{stderr}");
    let record = facl::output::Record::load(&stopped).unwrap();
    assert_eq!(record.state, facl::output::State::Interrupted);
    assert_eq!(record.signal.as_deref(), Some("SIGTERM"));
    assert!(!stopped.join("sweep.csv").exists());

    // Started with SIGINT ignored (a non-interactive shell's background job), Ctrl-C's signal
    // still stops it the same way.
    let ignoring = dir.path().join("ignoring");
    let mut args = vec!["sweep", config, "--out", ignoring.to_str().unwrap()];
    args.extend(common);
    let mut command = std::process::Command::new(env!("CARGO_BIN_EXE_facl"));
    // SAFETY: signal() is async-signal-safe, as a pre_exec closure must be.
    unsafe {
        std::os::unix::process::CommandExt::pre_exec(&mut command, || {
            libc::signal(libc::SIGINT, libc::SIG_IGN);
            Ok(())
        });
    }
    let child = command
        .args(&args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    while chunk_files(&ignoring).is_empty() {
        assert!(
            std::time::Instant::now() < deadline,
            "no chunk written in time"
        );
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    // SAFETY: as above.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(facl::error::INTERRUPTED_EXIT));
    let record = facl::output::Record::load(&ignoring).unwrap();
    assert_eq!(record.signal.as_deref(), Some("SIGINT"));

    // Damage a finished chunk: cut it at a line boundary.
    let chunks = chunk_files(&stopped);
    let cut = std::fs::read_to_string(&chunks[1]).unwrap();
    let kept: String = cut.lines().take(100).map(|l| format!("{l}\n")).collect();
    std::fs::write(&chunks[1], kept).unwrap();
    let mut resume = common.to_vec();
    resume.push("--resume");
    let out = sweep(config, &stopped, &resume);
    assert!(
        text(&out).contains(&format!(
            "warning: {} is not the finished chunk: its bytes differ",
            chunks[1].display()
        )),
        "{}",
        text(&out)
    );
    assert!(chunks[1].with_extension("csv.rejected").is_file());
    assert_same_outputs(&stopped, &whole, "after resuming past a cut chunk");

    // Shards; one of them damaged.
    let shards = run_shards(config, dir.path(), &common, 3);
    let merged = dir.path().join("merged");
    let shard_chunks = chunk_files(&shards[1]);
    let original = std::fs::read(&shard_chunks[1]).unwrap();
    std::fs::copy(&shard_chunks[0], &shard_chunks[1]).unwrap();
    let out = merge(&shards, &merged);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        text(&out).contains(&format!(
            "{}: (chunk): is not the finished chunk",
            shard_chunks[1].display()
        )),
        "{}",
        text(&out)
    );
    assert!(!merged.exists(), "a refused merge wrote its --out");
    std::fs::write(&shard_chunks[1], original).unwrap();
    let twice = [
        shards[0].clone(),
        shards[0].clone(),
        shards[1].clone(),
        shards[2].clone(),
    ];
    let out = merge(&twice, &merged);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("is named twice"), "{}", text(&out));
    let beside = [
        whole.clone(),
        shards[0].clone(),
        shards[1].clone(),
        shards[2].clone(),
    ];
    let out = merge(&beside, &merged);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        text(&out).contains("holds the whole sweep, not a shard"),
        "{}",
        text(&out)
    );
    assert!(!merged.exists(), "a refused merge wrote its --out");
    let out = merge(&shards, &merged);
    assert!(out.status.success(), "{}", text(&out));
    assert_same_outputs(&merged, &whole, "after merge");
}

/// Statistics of one point whose only values are the best metric's (per trial) and the escape rate.
fn stats_of(sweep: &Sweep, best: &[Option<f64>], escape_rate: f64) -> facl::sweep::PointStats {
    let m = facl::sweep::metric_index(sweep, "steps_per_escape_last");
    let r = facl::sweep::metric_index(sweep, "rate_escape_last");
    let options = &sweep.options;
    let mut per_trial = vec![vec![None; best.len()]; sweep.metrics.len()];
    per_trial[m] = best.to_vec();
    per_trial[r] = vec![Some(escape_rate); best.len()];
    let estimates = per_trial
        .iter()
        .map(|v| {
            facl::metrics::bootstrap_mean(&v.iter().flatten().copied().collect::<Vec<_>>(), options)
        })
        .collect();
    facl::sweep::PointStats {
        complete: best.len(),
        diverged: 0,
        threshold: 0.0,
        reached: vec![0],
        estimates,
        per_trial,
        survival: None,
    }
}

#[test]
fn best_point_probability_is_the_paired_bootstrap_share_of_wins() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.toml");
    std::fs::write(
        &path,
        format!(
            "[sweep]\nbase = \"{}\"\ntrials = 2\n[grid]\n\"game.penalty\" = [0.0, 0.5, 1.0]\n[metrics]\nresamples = 20000\n",
            base()
        ),
    )
    .unwrap();
    let sweep = Sweep::load(&path, &Overrides::default()).unwrap();
    // Point 0 wins when both resampled trials are trial 0, and on the tie of a mixed pair (2.5
    // each; the earlier point wins ties); point 1 only when both are trial 1: P = 3/4 and 1/4.
    // Point 2 is fastest but escapes too rarely to be eligible.
    let stats = [
        stats_of(&sweep, &[Some(1.0), Some(4.0)], 1.0),
        stats_of(&sweep, &[Some(3.0), Some(2.0)], 0.995),
        stats_of(&sweep, &[Some(0.5), Some(0.5)], 0.9),
    ];
    let choice = facl::sweep::choose(&sweep, &stats);
    assert_eq!(choice.eligible, [0, 1]);
    assert_eq!(choice.best, Some(0));
    assert!(
        (choice.probability[0] - 0.75).abs() < 0.01,
        "{:?}",
        choice.probability
    );
    assert!((choice.probability[0] + choice.probability[1] - 1.0).abs() < 1e-12);
    assert_eq!(choice.overlapping, [1]);
}

/// Mean steps of the escape episodes among the last `window` episodes of each of `trials`, from
/// a run's `episodes.csv` (`None` for a trial without an escape there).
fn steps_per_escape_last(
    dir: &Path,
    trials: std::ops::Range<u32>,
    episodes: u32,
    window: u32,
) -> Vec<Option<f64>> {
    let (header, rows) = csv_file(&dir.join("episodes.csv"));
    let at = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (trial, episode, steps, outcome) = (at("trial"), at("episode"), at("steps"), at("outcome"));
    trials
        .map(|k| {
            let escapes: Vec<f64> = rows
                .iter()
                .filter(|r| r[trial].parse::<u32>().unwrap() == k)
                .filter(|r| r[episode].parse::<u32>().unwrap() >= episodes - window)
                .filter(|r| &r[outcome] == "escape")
                .map(|r| r[steps].parse().unwrap())
                .collect();
            (!escapes.is_empty()).then(|| escapes.iter().sum::<f64>() / escapes.len() as f64)
        })
        .collect()
}

/// The best point is trained again beside the runner-up on fresh trials (stream indices after
/// the search's), and the report names it the best only when it still leads there: a faster
/// evader is confirmed, a difference the search saw by chance is not. The fresh trials are
/// exactly `facl run`'s trials 10–19 of those points.
#[test]
fn the_best_point_is_confirmed_on_fresh_trials() {
    let dir = tempfile::tempdir().unwrap();
    let grid = "\"game.evader_speed\" = [1.2, 1.6]";
    let path = sweep_file(dir.path(), "s.toml", "", grid);
    let out_dir = dir.path().join("sweep");
    let episodes = "60";
    let args = |out: &Path| {
        vec![
            "sweep".to_string(),
            path.display().to_string(),
            "--trials".into(),
            "10".into(),
            "--episodes".into(),
            episodes.into(),
            "--backend".into(),
            "cpu".into(),
            "--out".into(),
            out.display().to_string(),
        ]
    };
    let out = facl(
        &args(&out_dir)
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains("confirmed on 10 fresh trials against game.evader_speed = 1.2"),
        "{}",
        text(&out)
    );
    let report = std::fs::read_to_string(out_dir.join("report.md")).unwrap();
    assert!(report.contains("**Confirmed on fresh trials**: trained again beside the runner-up, game.evader_speed = 1.2, on trials 10–19"), "{report}");
    // Ten pairs all favouring the faster evader: the exact sign-flip p is 2/2¹⁰.
    assert!(report.contains("sign-flip p = 0.001953"), "{report}");

    // The lead is runner-up − best (a min goal) of `facl run`'s trials 10–19 of each point.
    let mut per_point = Vec::new();
    for speed in ["1.6", "1.2"] {
        let run_dir = dir.path().join(format!("run{speed}"));
        let set = format!("game.evader_speed={speed}");
        let run = facl(&[
            "run",
            &base(),
            "--trials",
            "20",
            "--episodes",
            episodes,
            "--backend",
            "cpu",
            "--set",
            &set,
            "--out",
            run_dir.to_str().unwrap(),
        ]);
        assert!(run.status.success(), "{}", text(&run));
        per_point.push(steps_per_escape_last(&run_dir, 10..20, 60, 5));
    }
    let leads: Vec<f64> = per_point[0]
        .iter()
        .zip(&per_point[1])
        .filter_map(|(b, r)| Some(r.as_ref()? - b.as_ref()?))
        .collect();
    let mean = leads.iter().sum::<f64>() / leads.len() as f64;
    let expected = format!("it leads by {}", facl::text::number(mean));
    assert!(report.contains(&expected), "{expected}\n{report}");

    // Two points that differ by a hair: whatever the search picks, fresh trials do not confirm it.
    let path = sweep_file(
        dir.path(),
        "t.toml",
        "",
        "\"game.escape_radius\" = [15.0, 15.0001]",
    );
    let tie_dir = dir.path().join("tie");
    let mut tie = args(&tie_dir);
    tie[1] = path.display().to_string();
    let out = facl(&tie.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(out.status.success(), "{}", text(&out));
    let report = std::fs::read_to_string(tie_dir.join("report.md")).unwrap();
    assert!(
        report.contains(
            "**Not confirmed on fresh trials** (read it as one of the best points, not the best)"
        ),
        "{report}"
    );
}
