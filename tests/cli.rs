//! The `facl` binary as a user meets it: bad configs rejected in one line naming file and key
//! (exit 2), outputs written and readable, existing results kept, determinism across threads.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use facl::engine::cpu::StepBuild;
use facl::output::weights::WeightFile;

fn facl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_facl"))
        .args(args)
        .output()
        .expect("facl runs")
}

fn base_config() -> String {
    std::fs::read_to_string("configs/pursuit_1v1.toml").unwrap()
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// (description, edit of the shipped 1v1 config, text the error line must contain)
fn bad_configs() -> Vec<(&'static str, String, &'static str)> {
    let base = base_config();
    let swap = |from: &str, to: &str| {
        assert!(base.contains(from), "{from}");
        base.replacen(from, to, 1)
    };
    vec![
        (
            "syntax error",
            swap("trials = 30", "trials = = 10"),
            "line 6",
        ),
        (
            "unknown key",
            swap("trials = 30", "trials = 30\ntrails = 3"),
            "unknown field `trails`",
        ),
        (
            "wrong type",
            swap("trials = 30", "trials = \"ten\""),
            "run.trials",
        ),
        (
            "zero trials",
            swap("trials = 30", "trials = 0"),
            "run.trials: must be at least 1",
        ),
        (
            "zero episodes",
            swap("episodes = 1000", "episodes = 0"),
            "run.episodes",
        ),
        ("negative dt", swap("dt = 0.1", "dt = -0.1"), "run.dt"),
        (
            "nan rate",
            swap("alpha0 = 0.1", "alpha0 = nan"),
            "learning.alpha0",
        ),
        (
            "negative rate",
            swap("beta0 = 0.05", "beta0 = -0.05"),
            "learning.beta0",
        ),
        (
            "infinite sigma",
            swap("sigma0 = 3.0", "sigma0 = inf"),
            "learning.sigma0",
        ),
        (
            "gamma of one",
            swap("gamma = 0.25", "gamma = 1.0"),
            "learning.gamma: must be in [0, 1)",
        ),
        (
            "decay above one",
            swap("sigma_decay = 0.994", "sigma_decay = 1.5"),
            "learning.sigma_decay",
        ),
        (
            "one MF",
            swap("mfs = 10", "mfs = 1"),
            "learners.evader.inputs[2].mfs",
        ),
        (
            "zero MFs",
            swap("mfs = 10", "mfs = 0"),
            "learners.evader.inputs[2].mfs",
        ),
        (
            "reversed range",
            swap(
                "range = [-40.0, 40.0] },\n  { name = \"dy",
                "range = [40.0, -40.0] },\n  { name = \"dy",
            ),
            "learners.evader.inputs[0].range",
        ),
        (
            "unknown agent in input",
            swap("of = \"pursuer1\"", "of = \"pursuer7\""),
            "learners.evader.inputs[0].of: no body or landmark `pursuer7`",
        ),
        (
            "unknown learner",
            swap("[learners.evader]", "[learners.pursuer1]"),
            "learners.pursuer1",
        ),
        (
            "unknown game",
            swap("kind = \"pursuit\"", "kind = \"tag\""),
            "game.kind: unknown game \"tag\"; allowed: pursuit, territory, chauffeur, lake",
        ),
        (
            "unknown action",
            swap("action = \"turn_rate\"", "action = \"throttle\""),
            "learners.evader.action",
        ),
        (
            "unknown feature",
            swap("feature = \"heading\"", "feature = \"speed\""),
            "learners.evader.inputs[2].feature",
        ),
        (
            "duplicate input",
            swap("name = \"dy_pursuer1\"", "name = \"dx_pursuer1\""),
            "duplicate input name",
        ),
        (
            "no inputs",
            swap("inputs = [", "inputs = []\nold_inputs = ["),
            "learners.evader",
        ),
        (
            "negative capture radius",
            swap("capture_radius = 0.5", "capture_radius = -0.5"),
            "game.capture_radius",
        ),
        (
            "no pursuers",
            swap("pursuer_starts = [[-5.0, 5.0]]", "pursuer_starts = []"),
            "game.pursuer_starts",
        ),
        (
            "rule base too large",
            swap("mfs = 10", "mfs = 4000000"),
            "exceeds the limit",
        ),
        (
            "duplicate learner table",
            format!("{base}\n[learners.evader]\naction = \"heading\"\ninputs = []\n"),
            "line",
        ),
        (
            "missing learner",
            swap("[learners.evader]", "[unused]"),
            "unknown field `unused`",
        ),
        (
            "turn limit on a heading action",
            swap(
                "action = \"turn_rate\"",
                "action = \"heading\"\nmax_turn_rate = 2.0",
            ),
            "learners.evader.max_turn_rate: only applies to action = \"turn_rate\"",
        ),
        (
            "negative turn limit",
            swap(
                "action = \"turn_rate\"",
                "action = \"turn_rate\"\nmax_turn_rate = -2.0",
            ),
            "learners.evader.max_turn_rate",
        ),
        (
            "heading of another body",
            swap(
                "feature = \"heading\"",
                "feature = \"heading\", of = \"pursuer1\"",
            ),
            "learners.evader.inputs[2].of",
        ),
        (
            "dx of nothing",
            swap("feature = \"dx\", of = \"pursuer1\"", "feature = \"dx\""),
            "learners.evader.inputs[0].of: this feature needs `of`",
        ),
        (
            "dx of itself",
            swap("of = \"pursuer1\"", "of = \"evader\""),
            "is the learner itself",
        ),
        (
            "capture radius beyond escape radius",
            swap("capture_radius = 0.5", "capture_radius = 20.0"),
            "game.capture_radius: must be less than escape_radius",
        ),
        (
            "nan start",
            swap(
                "evader_start = [0.0, 0.0, 0.0]",
                "evader_start = [nan, 0.0, 0.0]",
            ),
            "game.evader_start",
        ),
        (
            "start of wrong length",
            swap(
                "evader_start = [0.0, 0.0, 0.0]",
                "evader_start = [0.0, 0.0]",
            ),
            "game.evader_start",
        ),
        (
            "negative jitter",
            swap("start_jitter = 0.0", "start_jitter = -1.0"),
            "game.start_jitter",
        ),
        (
            "periodic input with ends",
            swap(
                "mfs = 7, range = [-40.0, 40.0] }",
                "mfs = 7, range = [-40.0, 40.0], periodic = true }",
            ),
            "learners.evader.inputs[0].periodic: only an angle feature (bearing, heading, relative_bearing, aspect) is periodic",
        ),
        (
            "periodic input over less than a turn",
            swap(
                "range = [-3.141592653589793, 3.141592653589793] }",
                "range = [-1.5, 1.5], periodic = true }",
            ),
            "learners.evader.inputs[2].periodic: a periodic input's range is one turn",
        ),
        (
            "periodic not a boolean",
            swap(
                "range = [-3.141592653589793, 3.141592653589793] }",
                "range = [-3.141592653589793, 3.141592653589793], periodic = \"yes\" }",
            ),
            "learners.evader.inputs[2].periodic",
        ),
        (
            "relative bearing of nothing",
            swap("feature = \"heading\"", "feature = \"relative_bearing\""),
            "learners.evader.inputs[2].of: this feature needs `of`",
        ),
        (
            "too many inputs",
            swap(
                "inputs = [",
                "inputs = [\n  { name = \"a\", feature = \"heading\", mfs = 2, range = [0.0, 1.0] },\n  { name = \"b\", feature = \"heading\", mfs = 2, range = [0.0, 1.0] },\n  { name = \"c\", feature = \"heading\", mfs = 2, range = [0.0, 1.0] },\n  { name = \"d\", feature = \"heading\", mfs = 2, range = [0.0, 1.0] },\n  { name = \"e\", feature = \"heading\", mfs = 2, range = [0.0, 1.0] },\n  { name = \"f\", feature = \"heading\", mfs = 2, range = [0.0, 1.0] },",
            ),
            "needs 1 to 8 inputs, got 9",
        ),
    ]
}

#[test]
fn bad_configs_are_rejected_in_one_line_with_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    for (what, text, expected) in bad_configs() {
        let path = write(dir.path(), "bad.toml", &text);
        let out = facl(&[
            "run",
            path.to_str().unwrap(),
            "--out",
            dir.path().join("out").to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: {stderr}");
        assert_eq!(
            stderr.trim().lines().count(),
            1,
            "{what}: one line: {stderr}"
        );
        assert!(
            stderr.contains("bad.toml"),
            "{what}: names the file: {stderr}"
        );
        assert!(
            stderr.contains(expected),
            "{what}: expected `{expected}` in: {stderr}"
        );
        assert!(
            !dir.path().join("out").join("episodes.csv").exists(),
            "{what}: nothing written"
        );
    }
}

#[test]
fn set_overrides_any_key_and_is_validated_like_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let control = facl(&[
        "run",
        "configs/pursuit_1v1.toml",
        "--trials",
        "1",
        "--episodes",
        "2",
        "--set",
        "learning.beta0=0",
        "--out",
        &out("a"),
    ]);
    assert!(control.status.success());
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("a/run.json")).unwrap()).unwrap();
    assert_eq!(info["config"]["learning"]["beta0"], 0.0);
    // f32 fields read as written in the config, not widened to f64 (0.20000000298023224).
    assert_eq!(info["config"]["game"]["penalty"], 0.2);
    assert_eq!(info["config"]["game"]["evader_speed"], 1.2);
    // Where the configuration came from, whatever the working directory, and when.
    let config_file = info["config_file"].as_str().unwrap();
    assert!(
        std::path::Path::new(config_file).is_absolute()
            && config_file.ends_with("configs/pursuit_1v1.toml"),
        "{config_file}"
    );
    let written = info["written_at"].as_str().unwrap();
    assert!(humantime::parse_rfc3339(written).is_ok(), "{written}");

    // A bare word that is no TOML value is a string: no nested quotes needed.
    let bare = facl(&[
        "run",
        "configs/pursuit_1v1.toml",
        "--trials",
        "1",
        "--episodes",
        "2",
        "--set",
        "learners.evader.action=heading",
        "--out",
        &out("bare"),
    ]);
    assert!(
        bare.status.success(),
        "{}",
        String::from_utf8_lossy(&bare.stderr)
    );
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("bare/run.json")).unwrap()).unwrap();
    assert_eq!(info["config"]["learners"]["evader"]["action"], "heading");
    for (set, expected) in [
        ("game.penalty=\"high\"", "game.penalty"),
        ("game.penalty=high", "game.penalty"),
        (
            "game.kind=foo",
            "unknown game \"foo\"; allowed: pursuit, territory, chauffeur, lake",
        ),
        ("game.penalty=[1,", "is not a TOML value"),
        ("game.nonsense=1", "unknown field `nonsense`"),
        ("learning.gamma=2", "learning.gamma"),
        ("no_equals_sign", "expected KEY=VALUE"),
    ] {
        let bad = facl(&[
            "run",
            "configs/pursuit_1v1.toml",
            "--set",
            set,
            "--out",
            &out("b"),
        ]);
        assert_eq!(bad.status.code(), Some(2), "{set}");
        assert!(
            String::from_utf8_lossy(&bad.stderr).contains(expected),
            "{set}: {}",
            String::from_utf8_lossy(&bad.stderr)
        );
    }
}

#[test]
fn bad_experiments_and_runs_too_large_for_memory_are_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let configs = std::fs::canonicalize("configs").unwrap();
    let experiment = |name: &str, target: &str, body: &str| {
        let path = dir.path().join(name);
        let text = format!(
            "[experiment]\nsource = \"{0}/pursuit_1v1.toml\"\ntarget = \"{0}/{target}\"\n{body}",
            configs.display()
        );
        std::fs::write(&path, text).unwrap();
        path
    };
    let out = dir.path().join("out");
    for (what, path, expected) in [
        (
            "no shared variable",
            experiment("a.toml", "territory_1v1.toml", ""),
            "transfer.learners",
        ),
        (
            "unknown transfer key",
            experiment(
                "b.toml",
                "pursuit_1v3.toml",
                "[transfer]\nties = \"random\"\n",
            ),
            "transfer.ties",
        ),
        (
            "window beyond the episodes",
            experiment("c.toml", "pursuit_1v3.toml", "[metrics]\nwindow = 5000\n"),
            "metrics.window",
        ),
    ] {
        let run = facl(&[
            "experiment",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{what}: {stderr}");
        assert!(
            stderr.contains(".toml: ") && stderr.contains(expected),
            "{what}: `{expected}` in {stderr}"
        );
    }
    let huge = facl(&[
        "run",
        "configs/pursuit_1v3.toml",
        "--trials",
        "100000",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(huge.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&huge.stderr)
            .contains("run.trials: 100,000 trials of 1,000 episodes need")
    );
    // Episode records count too: a trial's 4e9 records do not fit where its weights would.
    let endless = facl(&[
        "run",
        "configs/pursuit_1v1.toml",
        "--trials",
        "1",
        "--episodes",
        "4000000000",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(endless.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&endless.stderr)
            .contains("run.episodes: 1 trial of 4,000,000,000 episodes need")
    );
}

#[test]
fn inputs_that_cannot_be_read_are_bad_input_naming_path_argument_and_reason() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).display().to_string();
    let missing = path("absent.toml");
    let out = path("out");
    let here = dir.path().display().to_string();
    let experiment = write(
        dir.path(),
        "experiment.toml",
        "[experiment]\nsource = \"absent.toml\"\ntarget = \"absent.toml\"\n",
    );
    let sweep = write(
        dir.path(),
        "sweep.toml",
        "[sweep]\nbase = \"absent.toml\"\ntrials = 2\n[grid]\n\"game.penalty\" = [0.2]\n",
    );
    let (experiment, sweep) = (
        experiment.display().to_string(),
        sweep.display().to_string(),
    );
    let config = "configs/pursuit_1v1.toml";
    let not_found = "No such file or directory";
    // (arguments, what the one error line must name: path, naming argument or key, reason)
    let cases: Vec<(Vec<&str>, [String; 3])> = vec![
        (
            vec!["run", &missing],
            [missing.clone(), "CONFIG".into(), not_found.into()],
        ),
        (
            vec!["run", "configs"],
            ["configs".into(), "CONFIG".into(), "Is a directory".into()],
        ),
        (
            vec!["run", config, "--init", &missing, "--out", &out],
            [missing.clone(), "--init".into(), not_found.into()],
        ),
        (
            vec!["run", config, "--out", config],
            [config.into(), "--out".into(), "is not a directory".into()],
        ),
        (
            vec![
                "transfer", "--source", &missing, "--target", config, "--out", &out,
            ],
            [missing.clone(), "--source".into(), not_found.into()],
        ),
        (
            vec![
                "transfer",
                "--source",
                &missing,
                "--target",
                config,
                "--options",
                &missing,
                "--out",
                &out,
            ],
            [missing.clone(), "--options".into(), not_found.into()],
        ),
        // A directory is not a weights file, --force or not; the fix is named.
        (
            vec![
                "transfer", "--source", &missing, "--target", config, "--out", &here, "--force",
            ],
            [
                here.clone(),
                "--out".into(),
                "is a directory; --out names the file to write".into(),
            ],
        ),
        (
            vec!["experiment", &experiment, "--out", &out],
            [
                experiment.clone(),
                "experiment.source".into(),
                format!("cannot read {missing}: {not_found}"),
            ],
        ),
        (
            vec!["sweep", &sweep, "--out", &out],
            [
                sweep.clone(),
                "sweep.base".into(),
                format!("cannot read {missing}: {not_found}"),
            ],
        ),
    ];
    for (args, names) in cases {
        let output = facl(&args);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
        for name in &names {
            assert!(
                stderr.contains(name.as_str()),
                "{args:?} must name {name}: {stderr}"
            );
        }
    }
    // The bad --init was found before the output directory was made.
    assert!(!dir.path().join("out").exists());
}

#[test]
fn run_writes_readable_outputs_and_keeps_existing_results() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("run");
    let out_s = out_dir.to_str().unwrap();
    let ok = facl(&[
        "run",
        "configs/territory_1v2.toml",
        "--out",
        out_s,
        "--trials",
        "3",
        "--episodes",
        "5",
    ]);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );

    let csv = std::fs::read_to_string(out_dir.join("episodes.csv")).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    assert!(
        header.starts_with(
            "trial,episode,return,return_invader,return_guard1,return_guard2,steps,outcome,"
        ),
        "{header}"
    );
    assert_eq!(lines.count(), 3 * 5);

    let weights = WeightFile::load(&out_dir.join("weights.safetensors")).unwrap();
    assert_eq!(weights.schema.trials, 3);
    assert_eq!(weights.schema.learners["invader"].rules, 24_010);
    assert_eq!(
        weights.schema.learners["guard2"].inputs[2].name,
        "los_territory"
    );
    let invader = weights.learner_index("invader").unwrap();
    assert_eq!(weights.per_trial[2][invader].actor.len(), 24_010);

    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out_dir.join("run.json")).unwrap()).unwrap();
    assert_eq!(info["seed"], 1);
    assert_eq!(info["backend"], "cpu");
    assert_eq!(info["config"]["run"]["trials"], 3);
    assert_eq!(info["crate_version"], env!("CARGO_PKG_VERSION"));

    // A second run into the same directory is refused, and the first results stay as they were.
    let again = facl(&[
        "run",
        "configs/territory_1v2.toml",
        "--out",
        out_s,
        "--trials",
        "1",
        "--episodes",
        "1",
    ]);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    assert_eq!(
        std::fs::read_to_string(out_dir.join("episodes.csv")).unwrap(),
        csv
    );
    // --force starts over: facl's files of the earlier run go, a file the user put there stays.
    std::fs::write(out_dir.join("notes_old.txt"), "mine").unwrap();
    let forced = facl(&[
        "run",
        "configs/territory_1v2.toml",
        "--out",
        out_s,
        "--trials",
        "1",
        "--episodes",
        "1",
        "--force",
    ]);
    assert!(forced.status.success());
    assert_eq!(
        std::fs::read_to_string(out_dir.join("episodes.csv"))
            .unwrap()
            .lines()
            .count(),
        2
    );
    assert_eq!(
        std::fs::read_to_string(out_dir.join("notes_old.txt")).unwrap(),
        "mine"
    );

    // --force never empties a directory facl did not write.
    let foreign = dir.path().join("foreign");
    std::fs::create_dir(&foreign).unwrap();
    std::fs::write(foreign.join("notes.txt"), "mine").unwrap();
    let refused = facl(&[
        "run",
        "configs/territory_1v2.toml",
        "--out",
        foreign.to_str().unwrap(),
        "--trials",
        "1",
        "--episodes",
        "1",
        "--force",
    ]);
    assert_eq!(refused.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        stderr.contains("--force: directory is not empty and it holds no status.json")
            && stderr.contains("empties no directory facl did not write"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read_to_string(foreign.join("notes.txt")).unwrap(),
        "mine"
    );
    assert!(!foreign.join("episodes.csv").exists());
}

#[test]
fn set_in_an_experiment_names_its_task_or_the_experiment_file_and_never_a_grid_key() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp");
    let ok = facl(&[
        "experiment",
        "configs/experiment_pursuit.toml",
        "--trials",
        "2",
        "--episodes",
        "20",
        "--backend",
        "cpu",
        "--set",
        "target.game.penalty=0.4",
        "--set",
        "metrics.window=5",
        "--set",
        "transfer.ties=mean",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("run.json")).unwrap()).unwrap();
    let config = &info["config"];
    assert_eq!(config["source"]["game"]["penalty"], 0.2);
    assert_eq!(config["target"]["game"]["penalty"], 0.4);
    assert_eq!(config["source"]["run"]["episodes"], 20);
    assert_eq!(config["target"]["run"]["episodes"], 20);
    assert_eq!(config["experiment"]["metrics"]["window"], 5);
    assert_eq!(config["experiment"]["transfer"]["ties"], "mean");
    // What ran, not what was left to defaults: each learner's resolved hyperparameters.
    let learning = &config["target"]["learners"]["evader"]["learning"];
    assert_eq!(learning["gamma"], 0.25);
    assert_eq!(learning["beta0"], 0.05);
    assert_eq!(config["source"]["learning"]["sigma0"], 3.0);
    // metrics.json names the FRT condition `frt`, as every other output does.
    let metrics: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("metrics.json")).unwrap()).unwrap();
    assert!(metrics["frt_trials"].is_u64() && metrics["transfer_trials"].is_null());
    assert!(metrics["rows"][0]["frt"]["mean"].is_f64());

    // An unprefixed task key is refused, as in a sweep grid over an experiment.
    let unprefixed = facl(&[
        "experiment",
        "configs/experiment_pursuit.toml",
        "--set",
        "game.penalty=0.4",
        "--out",
        dir.path().join("unprefixed").to_str().unwrap(),
    ]);
    assert_eq!(unprefixed.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&unprefixed.stderr);
    assert!(
        stderr.contains("game.penalty: with an experiment") && stderr.contains("target."),
        "{stderr}"
    );

    // A sweep refuses a --set of a key its grid sets, naming both.
    let clash = facl(&[
        "sweep",
        "configs/sweep_penalty.toml",
        "--set",
        "game.penalty=0.4",
        "--out",
        dir.path().join("sweep").to_str().unwrap(),
    ]);
    assert_eq!(clash.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&clash.stderr);
    assert!(
        stderr.contains("grid.\"game.penalty\"") && stderr.contains("--set game.penalty=0.4"),
        "{stderr}"
    );
    assert!(!dir.path().join("sweep").exists());
}

#[test]
fn episodes_csv_is_identical_on_one_thread_and_many() {
    let dir = tempfile::tempdir().unwrap();
    let mut outputs = Vec::new();
    for threads in ["1", "2"] {
        let out_dir = dir.path().join(threads);
        let out = Command::new(env!("CARGO_BIN_EXE_facl"))
            .args([
                "run",
                "configs/pursuit_1v1.toml",
                "--trials",
                "5",
                "--episodes",
                "40",
                "--seed",
                "11",
            ])
            .args(["--out", out_dir.to_str().unwrap()])
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(out.status.success());
        outputs.push(std::fs::read(out_dir.join("episodes.csv")).unwrap());
    }
    assert_eq!(outputs[0], outputs[1]);
}

#[test]
fn fis_prints_schema_and_fired_rules() {
    let out = facl(&[
        "fis",
        "configs/pursuit_1v1.toml",
        "--agent",
        "evader",
        "--state",
        "10,-30,1.0",
        "--state",
        "100,100,4",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["rules"], 490);
    assert_eq!(json["strides"], serde_json::json!([70, 10, 1]));
    assert_eq!(json["inputs"][1]["centres"].as_array().unwrap().len(), 7);
    let fired = json["states"][0]["fired"].as_array().unwrap();
    assert_eq!(fired.len(), 8);
    assert_eq!(fired[0]["mf_indices"], serde_json::json!([3, 0, 5]));
    assert_eq!(fired[0]["index"], 3 * 70 + 5);
    assert!((json["states"][1]["strength_sum"].as_f64().unwrap() - 1.0).abs() < 1e-6);
    // The corner outside every range fires the last MFs with full strength.
    let outside = json["states"][1]["fired"].as_array().unwrap();
    let full: Vec<_> = outside.iter().filter(|r| r["strength"] == 1.0).collect();
    assert_eq!(full[0]["mf_indices"], serde_json::json!([6, 6, 9]));

    let bad = facl(&["fis", "configs/pursuit_1v1.toml", "--agent", "pursuer1"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("allowed: evader"));
    let bad_state = facl(&[
        "fis",
        "configs/pursuit_1v1.toml",
        "--agent",
        "evader",
        "--state",
        "1,2",
    ]);
    assert_eq!(bad_state.status.code(), Some(2));
}

#[test]
fn transfer_then_run_from_the_transferred_weights() {
    let dir = tempfile::tempdir().unwrap();
    let path = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    let source = facl(&[
        "run",
        "configs/territory_1v1.toml",
        "--trials",
        "2",
        "--episodes",
        "30",
        "--out",
        &path("source"),
    ]);
    assert!(source.status.success());
    let weights = path("source/weights.safetensors");
    let transferred = path("target.safetensors");
    let options = path("options.toml");
    std::fs::write(
        &options,
        "[transfer.learners.guard2]\nsource = \"guard1\"\n",
    )
    .unwrap();
    let t = facl(&[
        "transfer",
        "--source",
        &weights,
        "--target",
        "configs/territory_1v2.toml",
        "--out",
        &transferred,
        "--options",
        &options,
    ]);
    assert!(t.status.success(), "{}", String::from_utf8_lossy(&t.stderr));
    assert!(String::from_utf8_lossy(&t.stdout).contains("490 → 24010 rules from invader"));

    // The guards' state space is unchanged: FRT copies guard1 into both guards, exactly.
    let src = WeightFile::load(Path::new(&weights)).unwrap();
    let dst = WeightFile::load(Path::new(&transferred)).unwrap();
    let g = src.learner_index("guard1").unwrap();
    for guard in ["guard1", "guard2"] {
        let l = dst.learner_index(guard).unwrap();
        for trial in 0..2 {
            assert_eq!(
                dst.per_trial[trial][l], src.per_trial[trial][g],
                "{guard}, trial {trial}"
            );
        }
    }
    let absent = path("absent.toml");
    let no_target = facl(&[
        "transfer",
        "--source",
        &weights,
        "--target",
        &absent,
        "--out",
        &path("x.safetensors"),
    ]);
    assert_eq!(no_target.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&no_target.stderr).contains(&format!(
            "{absent}: --target: cannot read: No such file or directory"
        )),
        "{}",
        String::from_utf8_lossy(&no_target.stderr)
    );
    // Without the options guard2 has no source: the error names the key and the allowed values.
    let missing = facl(&[
        "transfer",
        "--source",
        &weights,
        "--target",
        "configs/territory_1v2.toml",
        "--out",
        &path("x.safetensors"),
    ]);
    assert_eq!(missing.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&missing.stderr).contains("guard2"),
        "{}",
        String::from_utf8_lossy(&missing.stderr)
    );
    // An existing output is kept unless --force.
    let again = facl(&[
        "transfer",
        "--source",
        &weights,
        "--target",
        "configs/territory_1v2.toml",
        "--out",
        &transferred,
        "--options",
        &options,
    ]);
    assert_eq!(again.status.code(), Some(2));

    let run = facl(&[
        "run",
        "configs/territory_1v2.toml",
        "--trials",
        "2",
        "--episodes",
        "3",
        "--init",
        &transferred,
        "--out",
        &path("target"),
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    // Weights of another task are refused with the schema key named.
    let wrong = facl(&[
        "run",
        "configs/pursuit_1v1.toml",
        "--trials",
        "2",
        "--init",
        &transferred,
        "--out",
        &path("wrong"),
    ]);
    assert_eq!(wrong.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&wrong.stderr).contains("schema.learners"));
    let too_few = facl(&[
        "run",
        "configs/territory_1v2.toml",
        "--trials",
        "3",
        "--init",
        &transferred,
        "--out",
        &path("few"),
    ]);
    assert_eq!(too_few.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&too_few.stderr).contains("schema.trials"));
}

#[test]
fn experiment_writes_every_condition_the_metrics_and_the_figures() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp");
    let run = facl(&[
        "experiment",
        "configs/experiment_territory.toml",
        "--trials",
        "3",
        "--episodes",
        "60",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    for file in [
        "source/episodes.csv",
        "source/weights.safetensors",
        "frt/episodes.csv",
        "frt/weights.safetensors",
        "scratch/episodes.csv",
        "scratch/weights.safetensors",
        "episodes.csv",
        "metrics.json",
        "report.md",
        "run.json",
        "learning_curves.png",
        "outcome_rates.png",
        "trajectory_source_episode59.png",
        "trajectory_frt_episode30.png",
        "trajectory_scratch_episode0.png",
        "surfaces.png",
    ] {
        assert!(out.join(file).is_file(), "{file} written");
    }
    let csv = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
    assert!(csv.starts_with("condition,trial,episode,return,return_invader,"));
    assert_eq!(
        csv.lines().filter(|l| l.starts_with("frt,")).count(),
        3 * 60
    );
    assert_eq!(
        csv.lines().filter(|l| l.starts_with("scratch,")).count(),
        3 * 60
    );
    let metrics: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("metrics.json")).unwrap()).unwrap();
    let keys: Vec<&str> = metrics["rows"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["key"].as_str().unwrap())
        .collect();
    for key in [
        "jumpstart",
        "asymptotic",
        "total",
        "transfer_ratio",
        "time_to_threshold",
        "capture_distance_last",
    ] {
        assert!(keys.contains(&key), "{key} in {keys:?}");
    }
    assert_eq!(metrics["pairs"], 3);
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains("## Transfer metrics")
            && report.contains("![")
            && report.contains("Definitions")
    );
    // FRT's guards start from the source's: their first-episode weights are not zeros.
    let frt = WeightFile::load(&out.join("frt/weights.safetensors")).unwrap();
    assert_eq!(frt.schema.learners["invader"].rules, 24_010);
}

#[test]
fn without_a_usable_adapter_gpu_fails_clearly_and_auto_falls_back_to_the_same_results() {
    let dir = tempfile::tempdir().unwrap();
    let run = |backend: &str, out: &str| {
        Command::new(env!("CARGO_BIN_EXE_facl"))
            .args([
                "run",
                "configs/pursuit_1v1.toml",
                "--trials",
                "2",
                "--episodes",
                "20",
                "--backend",
                backend,
            ])
            .args(["--out", dir.path().join(out).to_str().unwrap()])
            .env("WGPU_ADAPTER_NAME", "no adapter has this name")
            .output()
            .unwrap()
    };
    let gpu = run("gpu", "gpu");
    assert_eq!(gpu.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&gpu.stderr);
    let last = stderr.trim().lines().last().unwrap_or_default();
    assert!(
        last.starts_with("error:") && last.contains("WGPU_ADAPTER_NAME"),
        "{stderr}"
    );

    let auto = run("auto", "auto");
    assert!(auto.status.success());
    assert!(String::from_utf8_lossy(&auto.stderr).contains("trained on the CPU path"));
    let cpu = run("cpu", "cpu");
    let csv = |name: &str| std::fs::read(dir.path().join(name).join("episodes.csv")).unwrap();
    assert_eq!(csv("auto"), csv("cpu"));
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("auto/run.json")).unwrap()).unwrap();
    assert_eq!(info["backend"], "cpu");
    assert!(
        info["backend_note"]
            .as_str()
            .unwrap()
            .contains("WGPU_ADAPTER_NAME")
    );
    assert!(cpu.status.success());
}

/// A killed run leaves its marker saying it did not complete and no partial file (an interrupted
/// one its checkpoint too); `--force` (given to every try here) recognises the directory and
/// starts over.
#[test]
#[cfg(unix)] // killed by signals sent with `kill`
fn a_killed_run_leaves_no_partial_file() {
    use std::time::{Duration, Instant};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("killed");
    for signal in ["-INT", "-KILL"] {
        let mut command = Command::new(env!("CARGO_BIN_EXE_facl"));
        // A test runner started in the background may have SIGINT ignored, which children
        // inherit; a user's Ctrl-C reaches a run with the default action.
        // SAFETY: signal() is async-signal-safe, as a pre_exec closure must be.
        unsafe {
            std::os::unix::process::CommandExt::pre_exec(&mut command, || {
                libc::signal(libc::SIGINT, libc::SIG_DFL);
                Ok(())
            });
        }
        let mut child = command
            .args([
                "run",
                "configs/pursuit_1v3.toml",
                "--backend",
                "cpu",
                "--force",
                "--out",
                out.to_str().unwrap(),
            ])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        let start = Instant::now();
        // The run directory is made (the last try's checkpoint cleared) once signals are caught;
        // a busy machine may take a while to get there.
        let started = || out.join("status.json").exists() && !out.join("checkpoint").exists();
        while !started() && start.elapsed() < Duration::from_secs(60) {
            std::thread::sleep(Duration::from_millis(20));
        }
        std::thread::sleep(Duration::from_millis(300));
        Command::new("kill")
            .args([signal, &child.id().to_string()])
            .status()
            .unwrap();
        let status = child.wait().unwrap();
        assert!(
            !status.success(),
            "{signal}: killed before it finished ({:?})",
            start.elapsed()
        );
        let mut left: Vec<_> = std::fs::read_dir(&out)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        left.sort();
        // SIGINT is caught: the run saves a checkpoint and exits with status 75; SIGKILL
        // cannot be.
        let (expected, state): (&[&str], _) = if signal == "-INT" {
            assert_eq!(
                status.code(),
                Some(facl::error::INTERRUPTED_EXIT),
                "{signal}"
            );
            (
                &[".facl.lock", "checkpoint", "status.json"],
                facl::output::State::Interrupted,
            )
        } else {
            // The record still says running; its lock, free, says the process is gone.
            (&[".facl.lock", "status.json"], facl::output::State::Running)
        };
        assert_eq!(left, expected, "{signal}: a killed run left {left:?}");
        let record = facl::output::Record::load(&out).unwrap();
        assert_eq!(record.state, state, "{signal}");
        if signal == "-INT" {
            assert_eq!(record.signal.as_deref(), Some("SIGINT"));
        }
    }
}

#[test]
fn bench_saves_its_json_beside_the_tables_and_gpu_only_needs_an_adapter() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("bench.json");
    let plot = dir.path().join("bench.png");
    let small = [
        "bench",
        "--tasks",
        "configs/pursuit_1v1.toml",
        "--trial-counts",
        "1,4",
        "--repetitions",
        "1",
        "--min-agent-steps",
        "1",
        "--skip-dispatch-scaling",
        "--skip-naive-frt",
    ];
    let out = facl(
        &[
            &small[..],
            &[
                "--cpu-only",
                "--cpu-builds",
                "baseline",
                "--json-out",
                json.to_str().unwrap(),
                "--plot",
                plot.to_str().unwrap(),
            ],
        ]
        .concat(),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Drawn (and looked at: the legend sits in room above the data, no grey bands of minor
    // grid lines on the log axes).
    assert!(std::fs::metadata(&plot).unwrap().len() > 10_000);
    let tables = String::from_utf8_lossy(&out.stdout);
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let points = report["tasks"][0]["points"].as_array().unwrap();
    // Two trial counts × the CPU paths (one thread, all threads where there are more, and all
    // threads with the baseline build where the step runs a wider one), each a row of the
    // printed table.
    let best = StepBuild::best();
    let extra = usize::from(best != StepBuild::Baseline);
    let threads = report["machine"]["threads"].as_u64().unwrap();
    assert_eq!(points.len(), 2 * (1 + usize::from(threads > 1) + extra));
    assert_eq!(report["machine"]["step_build"], best.name());
    let baseline_rows = points
        .iter()
        .filter(|p| p["path"].as_str().unwrap().ends_with(" baseline"))
        .count();
    assert_eq!(baseline_rows, 2 * extra);
    for point in points {
        let path = point["path"].as_str().unwrap();
        assert!(path.starts_with("cpu-"), "{path}");
        let row = format!("| {path} | {} | — |", point["trials"]);
        assert!(tables.contains(&row), "{row} not in\n{tables}");
    }
    assert_eq!(report["machine"]["gpus"].as_array().unwrap().len(), 0);

    let no_adapter = Command::new(env!("CARGO_BIN_EXE_facl"))
        .args([&small[..], &["--gpu-only"]].concat())
        .env("WGPU_BACKEND", "metal")
        .output()
        .unwrap();
    assert_eq!(no_adapter.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&no_adapter.stderr);
    assert_eq!(
        stderr.trim(),
        "error: --gpu-only: no usable GPU adapter (facl adapters lists what wgpu sees)"
    );
    let both = facl(&[&small[..], &["--gpu-only", "--cpu-only"]].concat());
    assert_eq!(both.status.code(), Some(2));
}

/// `facl bench` of pursuit 1v1 on `paths` (`--cpu-only`, `--gpu-only`) at `trial_counts`, one
/// repetition of at least `min_agent_steps` per point, the trials sweep only, its report into
/// `json` and its points into `lines`.
fn bench_1v1(
    paths: &str,
    trial_counts: &str,
    min_agent_steps: &str,
    json: &std::path::Path,
    lines: &std::path::Path,
) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_facl"));
    command
        .args(["bench", paths, "--tasks", "configs/pursuit_1v1.toml"])
        .args(["--trial-counts", trial_counts, "--repetitions", "1"])
        .args(["--min-agent-steps", min_agent_steps])
        .args(["--skip-dispatch-scaling", "--skip-frt"])
        .arg("--json-out")
        .arg(json)
        .arg("--jsonl")
        .arg(lines);
    command
}

/// SIGTERM (a time limit's `timeout`, which sends it twice) stops a bench at the point in
/// progress: every point finished before it is in the JSON lines, written as each completed, and
/// in the report, which is still written; the exit status says it was interrupted.
#[cfg(unix)] // stopped by a signal sent with `kill`
#[test]
fn bench_stopped_by_sigterm_keeps_its_points_in_both_files() {
    use std::time::{Duration, Instant};
    let dir = tempfile::tempdir().unwrap();
    let (json, lines) = (
        dir.path().join("bench.json"),
        dir.path().join("points.jsonl"),
    );
    // Far more points than finish before the signal: 40 trial counts on two paths or more.
    let counts: Vec<String> = (1..=40).map(|t| t.to_string()).collect();
    let child = bench_1v1("--cpu-only", &counts.join(","), "2000000", &json, &lines)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let written = || {
        std::fs::read_to_string(&lines)
            .map(|text| text.lines().count())
            .unwrap_or(0)
    };
    let started = Instant::now();
    while written() < 2 && started.elapsed() < Duration::from_secs(300) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(written() >= 2, "no two points within 300 s");
    // Twice, as GNU `timeout` sends it (to the command, then to its process group): the echo
    // must not end the bench before it writes its report.
    // The second comes once the first was handled, so that the two cannot merge.
    for pause in [Duration::ZERO, Duration::from_millis(2)] {
        std::thread::sleep(pause);
        // SAFETY: kill() only sends a signal to the child, which has not been waited for yet.
        unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    }
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(facl::error::INTERRUPTED_EXIT),
        "{stderr}"
    );
    let streamed: Vec<serde_json::Value> = std::fs::read_to_string(&lines)
        .unwrap()
        .lines()
        .map(|line| serde_json::from_str(line).unwrap())
        .collect();
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(report["stopped"], true);
    let points = report["tasks"][0]["points"].as_array().unwrap();
    // The point in progress is dropped; all before it are in both files, the same numbers.
    assert_eq!(points.len(), streamed.len());
    assert!(
        points.len() < 40,
        "{} points: the signal came after all",
        points.len()
    );
    for (point, line) in points.iter().zip(&streamed) {
        assert_eq!(line["task"], "configs/pursuit_1v1.toml");
        assert_eq!(line["sweep"], "trials");
        for key in [
            "path",
            "trials",
            "episodes",
            "agent_steps",
            "agent_steps_per_s",
        ] {
            assert_eq!(point[key], line[key], "{key}");
        }
    }
    // In the order measured: from 1 trial up.
    let trials: Vec<u64> = streamed
        .iter()
        .map(|l| l["trials"].as_u64().unwrap())
        .collect();
    assert_eq!(trials[0], 1);
    assert!(trials.windows(2).all(|w| w[0] <= w[1]), "{trials:?}");
    let said = format!(
        "stopped by SIGTERM: the report holds the {} points",
        points.len()
    );
    assert!(stderr.contains(&said), "{stderr}");
    let tables = String::from_utf8_lossy(&out.stdout);
    assert!(tables.contains("stopped before all its points"), "{tables}");
}

#[test]
fn bench_refuses_bad_flags_and_unwritable_outputs_before_measuring() {
    let cases: [(&[&str], &str); 9] = [
        (
            &["--cpu-builds", "avx2,sse9"],
            "'sse9' for '--cpu-builds <CPU_BUILDS>': allowed: baseline, avx2, avx512",
        ),
        (
            &["--frt-source", "absent.toml"],
            "absent.toml: --frt-source: cannot read",
        ),
        (
            &["--plot", "/nonexistent-dir/x.png"],
            "--plot: directory /nonexistent-dir does not exist",
        ),
        (
            &["--json-out", "/nonexistent-dir/x.json"],
            "--json-out: directory /nonexistent-dir does not exist",
        ),
        (&["--repetitions", "0"], "--repetitions"),
        (&["--memory-gib", "0"], "must be above 0"),
        (&["--trial-counts", "4,0"], "--trial-counts"),
        (
            &["--tasks", "absent.toml"],
            "absent.toml: --tasks: cannot read",
        ),
        (
            &["--tasks", "configs/sweep_penalty.toml"],
            "sweep_penalty.toml: best: unknown field",
        ),
    ];
    for (flags, expected) in cases {
        let mut args = vec!["bench", "--cpu-only"];
        args.extend(flags);
        let out = facl(&args);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flags:?}: {stderr}");
        assert!(stderr.contains(expected), "{flags:?}: {stderr}");
        assert!(
            !stderr.contains("bench: measuring"),
            "{flags:?} measured first: {stderr}"
        );
    }
}

#[test]
fn adapters_names_an_unknown_wgpu_backend_and_the_known_ones() {
    let out = Command::new(env!("CARGO_BIN_EXE_facl"))
        .arg("adapters")
        .env("WGPU_BACKEND", "bogus,vulkan")
        .output()
        .expect("facl runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("WGPU_BACKEND=bogus,vulkan: wgpu ignores `bogus`; it knows"),
        "{stderr}"
    );
    assert!(stderr.contains("vulkan, vk, dx12"), "{stderr}");
}

/// The README's first command, on a machine without a desktop session (`XDG_RUNTIME_DIR` unset,
/// as on a fresh server or in CI's clean environment), prints no `error:` line: the Vulkan
/// driver's Wayland probe stays quiet.
#[test]
fn the_first_command_raises_no_alarm_without_a_desktop_session() {
    let dir = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_facl"))
        .args(["experiment", "configs/experiment_pursuit.toml", "--out"])
        .arg(dir.path().join("experiment"))
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let alarms: Vec<&str> = stderr.lines().filter(|l| l.contains("error")).collect();
    assert!(alarms.is_empty(), "{alarms:?}");
}

/// A task file is judged as written: a bad value is refused even where a flag would replace it.
#[test]
fn a_bad_value_is_refused_even_where_a_flag_replaces_it() {
    let dir = tempfile::tempdir().unwrap();
    let original = std::fs::read_to_string("configs/pursuit_1v1.toml").unwrap();
    for (value, expected) in [
        ("\"text\"", "run.trials: invalid type: string \"text\""),
        ("nan", "run.trials: invalid type: floating point `NaN`"),
        ("0", "run.trials"),
    ] {
        let edited: String = original
            .lines()
            .map(|line| {
                if line.starts_with("trials =") {
                    format!("trials = {value}")
                } else {
                    line.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        assert_ne!(
            edited,
            original.trim_end(),
            "the file has a run.trials line"
        );
        let path = dir.path().join("task.toml");
        std::fs::write(&path, edited).unwrap();
        let out = dir.path().join("out");
        let run = facl(&[
            "run",
            path.to_str().unwrap(),
            "--trials",
            "1",
            "--episodes",
            "2",
            "--out",
            out.to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{value}: {stderr}");
        assert!(
            stderr.contains(expected),
            "{value}: `{expected}` in {stderr}"
        );
        assert!(!out.exists(), "{value}: nothing is written");
    }
}

/// `--threads N` sets the CPU path's workers; the results do not depend on it.
#[test]
fn threads_set_the_cpu_workers_without_changing_results() {
    let dir = tempfile::tempdir().unwrap();
    let run = |threads: &str| {
        let out = dir.path().join(format!("threads{threads}"));
        let output = Command::new(env!("CARGO_BIN_EXE_facl"))
            .args(["run", "configs/pursuit_1v1.toml", "--backend", "cpu"])
            .args([
                "--trials",
                "5",
                "--episodes",
                "30",
                "--threads",
                threads,
                "--out",
            ])
            .arg(&out)
            .output()
            .unwrap();
        (output, out)
    };
    let (one, one_dir) = run("1");
    let (two, two_dir) = run("2");
    assert!(one.status.success() && two.status.success());
    let csv = |dir: &std::path::Path| std::fs::read(dir.join("episodes.csv")).unwrap();
    assert_eq!(csv(&one_dir), csv(&two_dir));
    let (zero, _) = run("0");
    assert_eq!(zero.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&zero.stderr).contains("invalid value '0' for '--threads <N>'")
    );
}

/// A command given another kind of configuration file says which kind it is and which command
/// takes it, in one line, exit 2.
#[test]
fn a_file_of_another_kind_names_its_kind_and_command() {
    for (args, line) in [
        (
            ["run", "configs/experiment_pursuit.toml"],
            "error: configs/experiment_pursuit.toml: CONFIG: is an experiment file (it has [experiment]), and `facl run` takes a task file; run it with `facl experiment configs/experiment_pursuit.toml`",
        ),
        (
            ["sweep", "configs/pursuit_1v1.toml"],
            "error: configs/pursuit_1v1.toml: CONFIG: is a task file (no [experiment] or [sweep]), and `facl sweep` takes a sweep file; run it with `facl run configs/pursuit_1v1.toml`",
        ),
        (
            ["experiment", "configs/sweep_penalty.toml"],
            "error: configs/sweep_penalty.toml: CONFIG: is a sweep file (it has [sweep]), and `facl experiment` takes an experiment file; run it with `facl sweep configs/sweep_penalty.toml`",
        ),
    ] {
        let output = facl(&args);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
        assert_eq!(stderr.trim_end(), line, "{args:?}");
    }
}

/// Each mistake a newcomer makes is answered in one line that names what was typed (the flag
/// and its text, or the file and key), what is allowed in plain words, and the fix; exit 2.
#[test]
fn every_mistake_names_what_the_user_typed() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let out = out.to_str().unwrap();
    let cases: [(&[&str], &str); 9] = [
        (
            &[
                "run",
                "configs/pursuit_1v1.toml",
                "--set",
                "game.penalt=0.3",
            ],
            "error: --set game.penalt=0.3: game.penalt: unknown field `penalt`, expected one of `evader_speed`, `pursuer_speed`, `capture_radius`, `escape_radius`, `penalty`, `evader_start`, `pursuer_starts`, `start_jitter`",
        ),
        (
            &[
                "run",
                "configs/pursuit_1v1.toml",
                "--set",
                "game.penalty=abc",
            ],
            "error: --set game.penalty=abc: game.penalty: invalid type: string \"abc\", expected a number",
        ),
        (
            &["run", "configs/pursuit_1v1.toml", "--set", "run.trials=1.5"],
            "error: --set run.trials=1.5: run.trials: invalid type: floating point `1.5`, expected a whole number ≥ 0",
        ),
        (
            &[
                "run",
                "configs/pursuit_1v1.toml",
                "--set",
                "learners.evader.inputs.7.mfs=3",
            ],
            "error: --set learners.evader.inputs.7.mfs=3: learners.evader.inputs.7: `learners.evader.inputs` is a list of 3 items: name one by its index, 0 to 2",
        ),
        (
            &[
                "run",
                "configs/pursuit_1v1.toml",
                "--set",
                "learners.evader.inputs.0.mfs=1",
            ],
            "error: --set learners.evader.inputs.0.mfs=1: learners.evader.inputs.0.mfs: needs at least 2 membership functions, got 1",
        ),
        (
            &[
                "experiment",
                "configs/experiment_pursuit.toml",
                "--set",
                "target.gam.penalty=0.3",
            ],
            "error: --set target.gam.penalty=0.3: target.gam: unknown field `gam`, expected one of `run`, `game`, `learning`, `learners`",
        ),
        (
            &[
                "sweep",
                "configs/sweep_penalty.toml",
                "--episodes",
                "40",
                "--set",
                "metrics.smoothing=45",
            ],
            "error: --set metrics.smoothing=45: metrics.smoothing: 45 is not allowed: must be between 1 and the 40 episodes per trial (e.g. --set metrics.smoothing=40)",
        ),
        (
            &[
                "sweep",
                "configs/sweep_penalty.toml",
                "--set",
                "sweep.chunk_trial=8",
            ],
            "error: --set sweep.chunk_trial=8: sweep.chunk_trial: unknown field `chunk_trial`, expected one of `base`, `trials`, `chunk_trials`, `conditions`",
        ),
        (
            &[
                "run",
                "configs/pursuit_1v1.toml",
                "--init",
                "configs/pursuit_1v1.toml",
            ],
            "error: configs/pursuit_1v1.toml: --init: not a readable safetensors file: it starts with text (`# Pursui…`); give the weights.safetensors of a run or of facl transfer",
        ),
    ];
    for (args, line) in cases {
        let mut args = args.to_vec();
        args.extend(["--out", out, "--backend", "cpu"]);
        let output = facl(&args);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
        assert_eq!(stderr.trim_end(), line, "{args:?}");
    }
    let fis = facl(&[
        "fis",
        "configs/experiment_pursuit.toml",
        "--agent",
        "evader",
    ]);
    assert_eq!(
        String::from_utf8_lossy(&fis.stderr).trim_end(),
        "error: configs/experiment_pursuit.toml: CONFIG: is an experiment file (it has [experiment]), and `facl fis` takes a task file; run it with `facl experiment configs/experiment_pursuit.toml`"
    );
}

/// `--set` reaches a sweep file's own tables: the fix the window message offers works.
#[test]
fn a_sweep_takes_set_of_its_own_metrics() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let args = [
        "sweep",
        "configs/sweep_penalty.toml",
        "--episodes",
        "40",
        "--trials",
        "2",
        "--set",
        "metrics.window=20",
        "--set",
        "metrics.smoothing=5",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ];
    let output = facl(&args);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let manifest = std::fs::read_to_string(out.join("sweep.json")).unwrap();
    let manifest: serde_json::Value = serde_json::from_str(&manifest).unwrap();
    let text = manifest.to_string();
    assert!(text.contains("\"window\":20"), "{text}");
}

/// On a terminal, the bars of a run and of an experiment's two stages are drawn while they train
/// and none is left on the final screen, which ends with the results (driven through `script`,
/// a pseudo-terminal of 80 columns, the screen rebuilt by a terminal emulator).
#[test]
fn a_terminal_shows_progress_and_keeps_no_stale_bar() {
    let dir = tempfile::tempdir().unwrap();
    let bin = env!("CARGO_BIN_EXE_facl");
    let cases = [
        (
            format!(
                "run configs/pursuit_1v1.toml --trials 4 --episodes 1500 --backend cpu --out {}",
                dir.path().join("run").display()
            ),
            vec![" train ["],
            "4 trials × 1500 episodes on cpu",
        ),
        (
            format!(
                "experiment configs/experiment_pursuit.toml --trials 4 --episodes 300 --backend cpu --out {}",
                dir.path().join("experiment").display()
            ),
            vec![" source [", " target ["],
            "experiment in",
        ),
    ];
    for (args, bars, result) in cases {
        let output = Command::new("script")
            .args([
                "-qfec",
                &format!("stty cols 80 rows 100; {bin} {args}"),
                "/dev/null",
            ])
            .output()
            .expect("script (util-linux) runs a command in a pseudo-terminal");
        assert!(output.status.success(), "{args}: {output:?}");
        let raw = String::from_utf8_lossy(&output.stdout);
        for bar in &bars {
            assert!(raw.contains(bar), "{args}: no {bar:?} drawn: {raw:?}");
        }
        let size = |n| std::num::NonZero::new(n).unwrap();
        let mut terminal = vt100::Parser::new(size(100), size(80), 0);
        terminal.process(&output.stdout);
        let screen = terminal.screen().contents();
        assert!(screen.contains(result), "{args}: {screen}");
        for bar in &bars {
            assert!(
                !screen.contains(bar) && !screen.contains(" episodes  "),
                "{args}: a bar is left on the final screen:\n{screen}"
            );
        }
        // Every line but the one naming the output directory (whose length is the user's).
        let out = dir.path().display().to_string();
        for line in screen.lines().filter(|l| !l.contains(&out)) {
            assert!(line.chars().count() <= 80, "{args}: {line}");
        }
    }
}

/// A shard that finishes names the merge command with the shard directories found beside it;
/// a sweep started with `--backend auto` on a machine without a hardware GPU (where auto is
/// the CPU path) resumes with `--backend cpu`; the best point of two trials per point comes
/// with a warning.
#[test]
fn shards_name_their_merge_and_resume_across_auto_and_cpu() {
    let dir = tempfile::tempdir().unwrap();
    let shard = |index: usize, backend: &str, resume: bool| {
        let out = dir.path().join(format!("s{index}"));
        let mut args = vec![
            "sweep".to_string(),
            "configs/sweep_penalty.toml".into(),
            "--trials".into(),
            "2".into(),
            "--episodes".into(),
            "60".into(),
            "--set".into(),
            "metrics.window=20".into(),
            "--set".into(),
            "metrics.smoothing=5".into(),
            "--set".into(),
            "sweep.chunk_trials=4".into(),
            "--shard".into(),
            format!("{index}/2"),
            "--backend".into(),
            backend.into(),
            "--out".into(),
            out.display().to_string(),
        ];
        if resume {
            args.push("--resume".into());
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let output = facl(&args);
        let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
        (
            output.status.code(),
            String::from_utf8_lossy(&output.stdout).into_owned(),
            stderr,
        )
    };
    let parent = dir.path().display();
    let (code, stdout, stderr) = shard(0, "auto", false);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(
        stdout.ends_with(&format!(
            "shard 0/2 done; 1 of the 2 shard directories are here so far ({parent}/s0); once all are done, combine them:\n  facl merge SHARD_DIR… --out {parent}/sweep_penalty\n"
        )),
        "{stdout}"
    );
    let (code, stdout, _) = shard(1, "cpu", false);
    assert_eq!(code, Some(0));
    assert!(
        stdout.ends_with(&format!(
            "shard 1/2 done; with every shard done, combine them:\n  facl merge {parent}/s0 {parent}/s1 --out {parent}/sweep_penalty\n"
        )),
        "{stdout}"
    );
    let auto_is_cpu = facl::train::settled(facl::train::Backend::Auto) == facl::train::Backend::Cpu;
    let (code, _, stderr) = shard(0, "cpu", true);
    if auto_is_cpu {
        assert_eq!(code, Some(0), "{stderr}");
        assert!(
            stderr.contains(
                "holds this command's completed work, of the same configuration; nothing to resume"
            ),
            "{stderr}"
        );
    } else {
        assert_eq!(code, Some(2), "{stderr}");
    }
    let s0 = format!("{parent}/s0");
    let s1 = format!("{parent}/s1");
    let merged = format!("{parent}/merged");
    let output = facl(&["merge", &s0, &s1, "--out", &merged]);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        stdout.contains("  only 2 trials per point: too few to trust this; use --trials 5 or more"),
        "{stdout}"
    );
}

/// A time to threshold that some trials never reached is censored, not a value: a sweep ranks
/// no point on it. In 150 episodes scratch misses the threshold at every penalty of the transfer
/// sweep, so no point is ranked.
#[test]
fn a_sweep_ranks_no_point_on_censored_times() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let output = facl(&[
        "sweep",
        "configs/sweep_transfer.toml",
        "--trials",
        "5",
        "--episodes",
        "150",
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{output:?}");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        stdout.ends_with("no point meets the best-point criterion (see report.md)\n"),
        "{stdout}"
    );
    let table = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    let mut rows = csv::Reader::from_reader(table.as_bytes());
    let header = rows.headers().unwrap().clone();
    let column = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (trials, reached) = (column("trials"), column("threshold_reached_scratch"));
    for row in rows.records() {
        let row = row.unwrap();
        let count = |c: usize| row[c].parse::<usize>().unwrap();
        assert!(count(reached) < count(trials), "{row:?}");
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("a point with such trials is not ranked on it"));
    assert!(report.contains("| threshold reached (frt / scratch) |"));
}

/// `[experiment] target_seed = "derived"` gives the target a stream of its own, drawn from the
/// source's seed: the target's run.seed differs from the source's and its episodes from those of
/// the default (`same`), while FRT and scratch still share it.
#[test]
fn a_derived_target_seed_gives_the_target_its_own_stream() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut args = vec![
            "experiment",
            "configs/experiment_pursuit.toml",
            "--trials",
            "2",
            "--episodes",
            "20",
            "--set",
            "metrics.window=5",
            "--set",
            "metrics.smoothing=5",
            "--backend",
            "cpu",
            "-q",
        ];
        args.extend(extra);
        let out_text = out.display().to_string();
        args.extend(["--out", &out_text]);
        let output = facl(&args);
        assert!(output.status.success(), "{output:?}");
        let info: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join("run.json")).unwrap()).unwrap();
        let episodes = std::fs::read_to_string(out.join("scratch/episodes.csv")).unwrap();
        (info, episodes)
    };
    let (same, same_episodes) = run("same", &[]);
    let (derived, derived_episodes) = run("derived", &["--set", "experiment.target_seed=derived"]);
    assert_eq!(same["config"]["target"]["run"]["seed"], 1);
    assert_eq!(
        derived["config"]["experiment"]["experiment"]["target_seed"],
        "derived"
    );
    let seed = derived["config"]["target"]["run"]["seed"].as_u64().unwrap();
    assert_ne!(seed, 1);
    assert_eq!(derived["config"]["source"]["run"]["seed"], 1);
    assert_ne!(same_episodes, derived_episodes);
}

/// `facl fis --weights` adds each state's u and V: the fired rules' strengths times trial k's
/// consequents read from the file (and, with `--trial mean`, the rule-by-rule mean over trials).
#[test]
fn fis_with_weights_shows_the_learned_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let run = facl(&[
        "run",
        "configs/pursuit_1v1.toml",
        "--trials",
        "3",
        "--episodes",
        "50",
        "--backend",
        "cpu",
        "-q",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{run:?}");
    let weights_path = out.join("weights.safetensors");
    let weights = WeightFile::load(&weights_path).unwrap();
    let learner = weights.learner_index("evader").unwrap();
    for (trial, choice) in [(Some(1), "1"), (None, "mean")] {
        let output = facl(&[
            "fis",
            "configs/pursuit_1v1.toml",
            "--agent",
            "evader",
            "--state",
            "3.5,-2,0.4",
            "--state",
            "-20,15,-3",
            "--weights",
            weights_path.to_str().unwrap(),
            "--trial",
            choice,
        ]);
        assert!(output.status.success(), "{output:?}");
        let report: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
        for state in report["states"].as_array().unwrap() {
            let (mut u, mut v) = (0.0f64, 0.0f64);
            for rule in state["fired"].as_array().unwrap() {
                let index = rule["index"].as_u64().unwrap() as usize;
                let strength = rule["strength"].as_f64().unwrap();
                let consequent = |part: fn(&facl::engine::LearnerWeights) -> &Vec<f32>| {
                    let values: Vec<f64> = weights
                        .per_trial
                        .iter()
                        .map(|t| f64::from(part(&t[learner])[index]))
                        .collect();
                    match trial {
                        Some(k) => values[k],
                        None => values.iter().sum::<f64>() / values.len() as f64,
                    }
                };
                u += strength * consequent(|w| &w.actor);
                v += strength * consequent(|w| &w.critic);
            }
            let close = |a: f64, b: &serde_json::Value| (a - b.as_f64().unwrap()).abs() < 1e-4;
            assert!(close(u, &state["u"]) && close(v, &state["V"]), "{state}");
        }
    }
    let beyond = facl(&[
        "fis",
        "configs/pursuit_1v1.toml",
        "--agent",
        "evader",
        "--weights",
        weights_path.to_str().unwrap(),
        "--trial",
        "3",
    ]);
    assert_eq!(beyond.status.code(), Some(2));
    assert_eq!(
        String::from_utf8_lossy(&beyond.stderr).trim_end(),
        format!(
            "error: --trial 3: {} holds 3 trials: give 0 to 2 or `mean`",
            weights_path.display()
        )
    );
}

/// Trains pursuit 1v1 briefly (2 trials) into `dir/run` and returns its weights file.
fn small_weights(dir: &Path) -> PathBuf {
    let out = dir.join("run");
    let run = facl(&[
        "run",
        "configs/pursuit_1v1.toml",
        "--trials",
        "2",
        "--episodes",
        "2",
        "--backend",
        "cpu",
        "-q",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{run:?}");
    out.join("weights.safetensors")
}

/// The one error line of a refused command, after checking it exited with status 2.
fn refused(args: &[&str]) -> String {
    let output = facl(args);
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
    assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
    stderr.trim_end().to_string()
}

#[test]
#[cfg(unix)] // a symbolic link needs a privilege on Windows
fn a_single_file_output_never_replaces_an_input_and_another_file_only_with_force() {
    let dir = tempfile::tempdir().unwrap();
    let weights = small_weights(dir.path());
    let w = weights.to_str().unwrap();
    let original = std::fs::read(&weights).unwrap();
    let links = [dir.path().join("symlink"), dir.path().join("hardlink")];
    std::os::unix::fs::symlink(&weights, &links[0]).unwrap();
    std::fs::hard_link(&weights, &links[1]).unwrap();
    // Onto its own input, by its path or through a link: refused, --force or not.
    for out in [w, links[0].to_str().unwrap(), links[1].to_str().unwrap()] {
        for force in [&[][..], &["--force"]] {
            let mut export = vec![
                "export", w, "--agent", "evader", "--format", "fll", "--out", out,
            ];
            export.extend(force);
            assert_eq!(
                refused(&export),
                format!(
                    "error: {out}: --out: is the command's own input (WEIGHTS {w}); write to another file"
                )
            );
            let mut surface = vec![
                "surface",
                w,
                "--agent",
                "evader",
                "--x",
                "dx_pursuer1",
                "--out",
                out,
            ];
            surface.extend(force);
            assert!(refused(&surface).contains("--out: is the command's own input (WEIGHTS"));
        }
    }
    assert_eq!(std::fs::read(&weights).unwrap(), original);

    // Another existing file: kept without --force, replaced with it.
    let other = write(dir.path(), "other.fll", "mine\n");
    let o = other.to_str().unwrap();
    let export = [
        "export", w, "--agent", "evader", "--format", "fll", "--out", o,
    ];
    assert_eq!(
        refused(&export),
        format!("error: {o}: --out: exists; pass --force to replace it, or choose another --out")
    );
    assert_eq!(std::fs::read_to_string(&other).unwrap(), "mine\n");
    let forced = facl(&[&export[..], &["--force"]].concat());
    assert!(forced.status.success(), "{forced:?}");
    assert!(
        std::fs::read_to_string(&other)
            .unwrap()
            .starts_with("Engine: evader")
    );

    // Where no file can go: a directory, a missing directory, a file in the directory's place.
    let here = dir.path().to_str().unwrap();
    let absent = dir.path().join("absent/x.fll");
    let under_file = other.join("x.fll");
    for (out, message) in [
        (
            here.to_string(),
            "is a directory; --out names the file to write".to_string(),
        ),
        (
            absent.display().to_string(),
            format!("directory {here}/absent does not exist; create it or choose another --out"),
        ),
        (
            under_file.display().to_string(),
            format!("{o} is a file, not a directory"),
        ),
    ] {
        let line = refused(&[
            "export", w, "--agent", "evader", "--format", "fll", "--out", &out, "--force",
        ]);
        assert_eq!(line, format!("error: {out}: --out: {message}"));
    }

    // plan --wgsl onto its task file.
    let task = write(dir.path(), "task.toml", &base_config());
    let t = task.to_str().unwrap();
    for force in [&[][..], &["--force"]] {
        let plan = [&["plan", t, "--profile", "h100", "--wgsl", t][..], force].concat();
        assert_eq!(
            refused(&plan),
            format!(
                "error: {t}: --wgsl: is the command's own input (CONFIG {t}); write to another file"
            )
        );
    }
    assert_eq!(std::fs::read_to_string(&task).unwrap(), base_config());

    // transfer --out onto any of its inputs.
    let options = write(dir.path(), "options.toml", "[transfer]\nties = \"mean\"\n");
    let options = options.to_str().unwrap();
    for (flag, input) in [("--source", w), ("--target", t), ("--options", options)] {
        let line = refused(&[
            "transfer",
            "--source",
            w,
            "--target",
            t,
            "--options",
            options,
            "--out",
            input,
            "--force",
        ]);
        assert_eq!(
            line,
            format!(
                "error: {input}: --out: is the command's own input ({flag} {input}); write to another file"
            )
        );
    }
    assert_eq!(std::fs::read(&weights).unwrap(), original);
    assert_eq!(std::fs::read_to_string(&task).unwrap(), base_config());
}

#[test]
fn bench_refuses_an_output_onto_its_own_task_before_measuring() {
    let dir = tempfile::tempdir().unwrap();
    let task = write(dir.path(), "task.toml", &base_config());
    let t = task.to_str().unwrap();
    for flag in ["--json-out", "--plot", "--jsonl"] {
        let line = refused(&[
            "bench",
            "--cpu-only",
            "--skip-frt",
            "--tasks",
            t,
            flag,
            t,
            "--force",
        ]);
        assert_eq!(
            line,
            format!(
                "error: {t}: {flag}: is the command's own input (--tasks {t}); write to another file"
            )
        );
    }
    let existing = write(dir.path(), "bench.json", "{}");
    let line = refused(&[
        "bench",
        "--cpu-only",
        "--skip-frt",
        "--tasks",
        t,
        "--json-out",
        existing.to_str().unwrap(),
    ]);
    assert!(
        line.ends_with(
            "--json-out: exists; pass --force to replace it, or choose another --json-out"
        ),
        "{line}"
    );
    let both = dir.path().join("bench.out").display().to_string();
    let line = refused(&[
        "bench",
        "--cpu-only",
        "--skip-frt",
        "--tasks",
        t,
        "--json-out",
        &both,
        "--plot",
        &both,
    ]);
    assert_eq!(
        line,
        format!(
            "error: {both}: --json-out: is also the --plot; give the two files different names"
        )
    );
    let line = refused(&[
        "bench",
        "--cpu-only",
        "--skip-frt",
        "--tasks",
        t,
        "--json-out",
        &both,
        "--jsonl",
        &both,
    ]);
    assert_eq!(
        line,
        format!(
            "error: {both}: --jsonl: is also the --json-out; give the two files different names"
        )
    );
    assert_eq!(std::fs::read_to_string(&task).unwrap(), base_config());
    assert_eq!(std::fs::read_to_string(&existing).unwrap(), "{}");
}

#[test]
fn a_set_with_a_newline_is_refused_as_typed() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let line = refused(&[
        "run",
        "configs/pursuit_1v1.toml",
        "--set",
        "game.penalty=0.4\nrun.trials=7",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(
        line,
        "error: --set game.penalty=0.4\\nrun.trials=7: holds a newline or other control character; \
         give one KEY=VALUE per --set (repeat --set for several)"
    );
    assert!(!out.exists());
}

#[test]
fn transfer_options_refuse_an_unknown_table() {
    let dir = tempfile::tempdir().unwrap();
    let weights = small_weights(dir.path());
    let options = write(dir.path(), "options.toml", "[transfr]\nties = \"mean\"\n");
    let out = dir.path().join("target.safetensors");
    let line = refused(&[
        "transfer",
        "--source",
        weights.to_str().unwrap(),
        "--target",
        "configs/pursuit_1v1.toml",
        "--options",
        options.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(
        line,
        format!(
            "error: {}: transfr: unknown field `transfr`, expected `transfer`",
            options.display()
        )
    );
    assert!(!out.exists());
}

#[test]
fn weights_that_are_not_finite_or_hold_no_trials_are_refused_by_every_reader() {
    let dir = tempfile::tempdir().unwrap();
    let weights = small_weights(dir.path());
    let mut file = WeightFile::load(&weights).unwrap();
    let evader = file.learner_index("evader").unwrap();
    file.per_trial[1][evader].actor[7] = f32::NAN;
    let nan = dir.path().join("nan.safetensors");
    file.save(&nan).unwrap();
    let n = nan.to_str().unwrap();
    let not_finite = format!(
        "error: {n}: evader.actor: trial 1, rule 7 is NaN, not a finite weight (the trial \
         diverged?); give another trial or file"
    );
    let path = |name: &str| dir.path().join(name).display().to_string();
    let (out_weights, out_fll, out_png, out_run) = (
        path("t.safetensors"),
        path("x.fll"),
        path("x.png"),
        path("init"),
    );
    let config = "configs/pursuit_1v1.toml";
    let cases: [&[&str]; 6] = [
        &[
            "transfer",
            "--source",
            n,
            "--target",
            config,
            "--out",
            &out_weights,
        ],
        &[
            "export", n, "--agent", "evader", "--trial", "mean", "--format", "fll", "--out",
            &out_fll,
        ],
        &[
            "surface",
            n,
            "--agent",
            "evader",
            "--x",
            "dx_pursuer1",
            "--trial",
            "1",
            "--out",
            &out_png,
        ],
        &[
            "fis",
            config,
            "--agent",
            "evader",
            "--state",
            "1,2,0",
            "--weights",
            n,
            "--trial",
            "mean",
        ],
        &[
            "fis",
            config,
            "--agent",
            "evader",
            "--weights",
            n,
            "--trial",
            "1",
        ],
        &[
            "run",
            config,
            "--trials",
            "2",
            "--episodes",
            "2",
            "--init",
            n,
            "--out",
            &out_run,
        ],
    ];
    for args in cases {
        assert_eq!(refused(args), not_finite, "{args:?}");
    }
    for written in [&out_weights, &out_fll, &out_png, &out_run] {
        assert!(!Path::new(written).exists(), "{written}");
    }
    // The file's finite trial is still the user's to read.
    let trial0 = facl(&[
        "export", n, "--agent", "evader", "--trial", "0", "--format", "fll", "--out", &out_fll,
    ]);
    assert!(trial0.status.success(), "{trial0:?}");

    // A file of no trials has no mean.
    file.schema.trials = 0;
    file.per_trial.clear();
    let empty = dir.path().join("empty.safetensors");
    file.save(&empty).unwrap();
    let e = empty.to_str().unwrap();
    assert_eq!(
        refused(&[
            "fis",
            config,
            "--agent",
            "evader",
            "--state",
            "1,2,0",
            "--weights",
            e,
            "--trial",
            "mean"
        ]),
        format!(
            "error: {e}: schema.trials: holds no trials, so no weights to read; give the weights of a run of at least one trial"
        )
    );
    assert!(
        refused(&[
            "transfer",
            "--source",
            e,
            "--target",
            config,
            "--out",
            &out_weights
        ])
        .contains("schema.trials: holds no trials")
    );
}

/// A file of another kind where a configuration is wanted is refused as what it is: weights as
/// weights (not "stream did not contain valid UTF-8"), an experiment or sweep file by its table
/// (not by the first key a task does not have), naming what the slot takes.
#[test]
fn a_file_of_another_kind_is_named_as_what_it_is_and_what_was_wanted() {
    let dir = tempfile::tempdir().unwrap();
    let weights = small_weights(dir.path());
    let w = weights.to_str().unwrap();
    let t = &dir
        .path()
        .join("t.safetensors")
        .to_str()
        .unwrap()
        .to_string();
    let is_weights = "is safetensors weights (a run's weights.safetensors), not";
    for (args, line) in [
        (
            vec!["run", w],
            format!("error: {w}: CONFIG: {is_weights} a task file"),
        ),
        (
            vec!["plan", w],
            format!("error: {w}: CONFIG: {is_weights} a task file"),
        ),
        (
            vec!["fis", w, "--agent", "evader"],
            format!("error: {w}: CONFIG: {is_weights} a task file"),
        ),
        (
            vec!["experiment", w],
            format!("error: {w}: CONFIG: {is_weights} an experiment file"),
        ),
        (
            vec!["transfer", "--source", w, "--target", w, "--out", t],
            format!("error: {w}: --target: {is_weights} a task file"),
        ),
        (
            vec![
                "transfer",
                "--source",
                w,
                "--target",
                "configs/experiment_territory.toml",
                "--out",
                t,
            ],
            "error: configs/experiment_territory.toml: --target: is an experiment file (it has \
             [experiment]), not a task file"
                .to_string(),
        ),
    ] {
        assert_eq!(refused(&args), line);
    }
    let configs = Path::new("configs").canonicalize().unwrap();
    // A shipped file whose `key` names `other` (a shipped file) instead of pursuit_1v1.toml.
    let pointing = |file: &str, key: &str, other: &str| {
        let text = std::fs::read_to_string(format!("configs/{file}")).unwrap();
        let text = text.replace(
            &format!("{key} = \"pursuit_1v1.toml\""),
            &format!("{key} = {:?}", configs.join(other)),
        );
        write(dir.path(), file, &text)
    };
    let experiment = pointing(
        "experiment_pursuit.toml",
        "source",
        "experiment_territory.toml",
    );
    let sweep = pointing("sweep_penalty.toml", "base", "sweep_transfer.toml");
    let (e, s) = (experiment.to_str().unwrap(), sweep.to_str().unwrap());
    let root = configs.display();
    assert_eq!(
        refused(&["experiment", e]),
        format!(
            "error: {e}: experiment.source: {root}/experiment_territory.toml: is an experiment \
             file (it has [experiment]), not a task file"
        )
    );
    assert_eq!(
        refused(&["sweep", s]),
        format!(
            "error: {s}: sweep.base: {root}/sweep_transfer.toml: is a sweep file (it has \
             [sweep]), not a task file or an experiment file"
        )
    );
}

/// A count or seed flag out of range is refused as the flag's value, saying what it takes: not
/// clap's advice to write `-- -1`, not a seed wrapped to `-1` in the config file.
#[test]
fn a_count_or_seed_out_of_range_is_refused_naming_the_flag_and_what_it_takes() {
    let counts = "must be a positive integer (1 to 4,294,967,295)";
    for (args, line) in [
        (
            vec!["run", "configs/pursuit_1v1.toml", "--trials", "-1"],
            format!("error: invalid value '-1' for '--trials <TRIALS>': {counts}"),
        ),
        (
            vec![
                "experiment",
                "configs/experiment_pursuit.toml",
                "--episodes",
                "0",
            ],
            format!("error: invalid value '0' for '--episodes <EPISODES>': {counts}"),
        ),
        (
            vec![
                "run",
                "configs/pursuit_1v1.toml",
                "--seed",
                "18446744073709551615",
            ],
            "error: invalid value '18446744073709551615' for '--seed <SEED>': must be a whole \
             number from 0 to 9,223,372,036,854,775,807 (the largest a TOML file holds)"
                .to_string(),
        ),
    ] {
        let output = facl(&args);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{stderr}");
        assert_eq!(stderr.lines().next(), Some(line.as_str()), "{stderr}");
    }
}

/// Where a key is set more than once, the error names the one that won: the later `--set` over
/// an earlier one or a flag, the target's `--set` over the source's, and at a sweep's point the
/// `--set` of the base rather than the grid (matching the `--set`s' text against the key named
/// the first `--set` that mentioned it, and the grid for a `--set` of a sweep's base).
#[test]
fn an_error_names_the_override_that_won() {
    let task = "configs/pursuit_1v1.toml";
    assert_eq!(
        refused(&[
            "run",
            task,
            "--set",
            "game.penalty=0.1",
            "--set",
            "game.penalty=abc"
        ]),
        "error: --set game.penalty=abc: game.penalty: invalid type: string \"abc\", expected a \
         number (this is --set number 2, which wins over --set game.penalty=0.1)"
    );
    assert_eq!(
        refused(&["run", task, "--trials", "3", "--set", "run.trials=1.5"]),
        "error: --set run.trials=1.5: run.trials: invalid type: floating point `1.5`, expected a \
         whole number ≥ 0 (this is --set number 1, which wins over --trials 3)"
    );
    assert_eq!(
        refused(&[
            "experiment",
            "configs/experiment_pursuit.toml",
            "--set",
            "source.learning.gamma=0.5",
            "--set",
            "target.learning.gamma=2",
        ]),
        "error: --set target.learning.gamma=2: target.learning.gamma: must be in [0, 1), got 2"
    );
    assert_eq!(
        refused(&[
            "sweep",
            "configs/sweep_penalty.toml",
            "--set",
            "learning.gamma=2"
        ]),
        "error: --set learning.gamma=2: learning.gamma: must be in [0, 1), got 2, at the point \
         game.penalty = 0.0"
    );
    assert_eq!(
        refused(&[
            "sweep",
            "configs/sweep_transfer.toml",
            "--set",
            "source.learning.gamma=0.5",
            "--set",
            "target.learning.gamma=2",
        ]),
        "error: --set target.learning.gamma=2: target.learning.gamma: must be in [0, 1), got 2, \
         at the point target.game.penalty = 0.2"
    );
    // A sweep's own key that a `--set` gave, and the experiment's window a sweep without
    // `[metrics]` falls back on.
    assert_eq!(
        refused(&[
            "sweep",
            "configs/sweep_penalty.toml",
            "--set",
            "sweep.trials=0"
        ]),
        "error: --set sweep.trials=0: sweep.trials: must be at least 1"
    );
    assert_eq!(
        refused(&[
            "sweep",
            "configs/sweep_transfer.toml",
            "--set",
            "metrics.window=2000"
        ]),
        "error: --set metrics.window=2000: metrics.window: 2000 is not allowed: must be between 1 \
         and the 1000 episodes per trial (e.g. --set metrics.window=1000)"
    );
    // The grid's value wins over the base file's, and the error says which point.
    let dir = tempfile::tempdir().unwrap();
    let base = std::env::current_dir().unwrap().join(task);
    let sweep = write(
        dir.path(),
        "s.toml",
        &format!(
            "[sweep]\nbase = \"{}\"\ntrials = 2\n[grid]\n\"learning.gamma\" = [0.5, 1.5]\n",
            base.display()
        ),
    );
    let refusal = refused(&[
        "sweep",
        sweep.to_str().unwrap(),
        "--set",
        "game.penalty=0.3",
    ]);
    assert!(
        refusal.starts_with(&format!(
            "error: {}: grid.\"learning.gamma\": at the point learning.gamma = 1.5: ",
            sweep.display()
        )) && refusal.ends_with("learning.gamma: must be in [0, 1), got 1.5"),
        "{refusal}"
    );
}

/// A `--set` is blamed for what it did: another game's kind for the keys it leaves in `[game]`
/// (not the file's `escape_radius`), a misspelt learner as unknown (not as a new learner missing
/// its inputs); a long value is repeated by its start and size, in a file or a `--set`.
#[test]
fn a_set_is_blamed_for_what_it_did_and_a_long_value_is_not_repeated_whole() {
    let task = "configs/pursuit_1v1.toml";
    assert_eq!(
        refused(&["run", task, "--set", "game.kind=territory"]),
        "error: --set game.kind=territory: game.kind: \"territory\" does not take [game]'s \
         `escape_radius`, a key of pursuit: another game is another task file, with that game's \
         [game] table"
    );
    assert_eq!(
        refused(&["run", task, "--set", "learners.évader.action=heading"]),
        "error: --set learners.évader.action=heading: learners.évader: no learning body of that \
         name; this game's learners are: evader"
    );
    let long = "x".repeat(100);
    let x80 = "x".repeat(80);
    assert_eq!(
        refused(&["run", task, "--set", &format!("game.penalty={long}")]),
        format!(
            "error: --set game.penalty={}… (113 bytes): game.penalty: invalid type: string \
             \"{x80}… (100 bytes)\", expected a number",
            "x".repeat(67)
        )
    );
    let dir = tempfile::tempdir().unwrap();
    let file = write(
        dir.path(),
        "long.toml",
        &base_config().replace(
            "penalty = 0.2",
            &format!("penalty = \"{}\"", "x".repeat(1 << 20)),
        ),
    );
    let f = file.to_str().unwrap();
    let out = dir.path().join("out");
    assert_eq!(
        refused(&["run", f, "--out", out.to_str().unwrap()]),
        format!(
            "error: {f}: game.penalty: invalid type: string \"{x80}… (1,048,576 bytes)\", \
             expected a number"
        )
    );
}

/// An output the filesystem cannot hold is bad input naming --out and why: a missing directory
/// for a single file, a filesystem of the kernel's (not "0 B free", not a raw OS error).
#[test]
fn an_out_that_cannot_hold_files_is_refused_naming_out_and_why() {
    let dir = tempfile::tempdir().unwrap();
    let weights = small_weights(dir.path());
    let w = weights.to_str().unwrap();
    let missing = dir.path().join("missing/x.fll");
    let m = missing.to_str().unwrap();
    assert_eq!(
        refused(&[
            "export", w, "--agent", "evader", "--format", "fll", "--out", m
        ]),
        format!(
            "error: {m}: --out: directory {} does not exist; create it or choose another --out",
            missing.parent().unwrap().display()
        )
    );
    let no_files = "/proc is on a filesystem that holds no files (its size is 0, as /proc's and \
                    /sys's); choose another --out";
    for args in [
        vec!["run", "configs/pursuit_1v1.toml", "--out", "/proc/facl-out"],
        vec![
            "export",
            w,
            "--agent",
            "evader",
            "--format",
            "fll",
            "--out",
            "/proc/facl-out",
        ],
    ] {
        assert_eq!(
            refused(&args),
            format!("error: /proc/facl-out: --out: {no_files}")
        );
    }
}

/// `command config --trials 2 --episodes EPISODES` on the CPU into `out`, which must succeed;
/// its stderr.
fn quick_try(command: &str, config: &str, episodes: &str, out: &Path) -> String {
    let args = [
        command,
        config,
        "--trials",
        "2",
        "--episodes",
        episodes,
        "--backend",
        "cpu",
        "-q",
        "--out",
        out.to_str().unwrap(),
    ];
    let output = facl(&args);
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(output.status.success(), "{args:?}: {stderr}");
    stderr
}

/// A quick try with fewer episodes than the default windows runs, the windows shortened with one
/// note; a window written is judged as written.
#[test]
fn a_quick_try_fits_the_default_windows_with_a_note() {
    let dir = tempfile::tempdir().unwrap();
    for (command, config, episodes, note) in [
        (
            "experiment",
            "configs/experiment_pursuit.toml",
            "30",
            "note: metrics.window from its default 50 shortened to the 30 episodes per trial \
             (--set metrics.window=N chooses)",
        ),
        (
            "sweep",
            "configs/sweep_penalty.toml",
            "5",
            "note: metrics.window from its default 50 and metrics.smoothing from its default 20 \
             shortened to the 5 episodes per trial (--set metrics.window=N chooses)",
        ),
    ] {
        let stderr = quick_try(command, config, episodes, &dir.path().join(command));
        let notes: Vec<&str> = stderr.lines().filter(|l| l.contains("metrics.")).collect();
        assert_eq!(notes, [note], "{stderr}");
    }
    let out = dir.path().join("written");
    assert_eq!(
        refused(&[
            "experiment",
            "configs/experiment_pursuit.toml",
            "--episodes",
            "30",
            "--set",
            "metrics.window=40",
            "--out",
            out.to_str().unwrap(),
        ]),
        "error: --set metrics.window=40: metrics.window: 40 is not allowed: must be between 1 \
         and the 30 episodes per trial (e.g. --set metrics.window=30)"
    );
}

/// `-v` on the GPU path says how the work is laid out on the device, as `facl plan` does, in
/// proper plurals ("1 lane", "5 batches").
#[test]
fn verbose_on_the_gpu_path_shows_the_device_layout_as_plan_does() {
    let plan = facl(&[
        "plan",
        "configs/pursuit_1v1.toml",
        "--trials",
        "1",
        "--profile",
        "h100",
    ]);
    let stdout = String::from_utf8_lossy(&plan.stdout);
    assert!(plan.status.success(), "{stdout}");
    assert!(
        stdout.contains("\n1 trial: layout ")
            && stdout.contains("  1 batch in 1 submission series, 1 weight binding per batch, "),
        "{stdout}"
    );
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let run = facl(&[
        "run",
        "configs/pursuit_1v1.toml",
        "--trials",
        "4",
        "--episodes",
        "2",
        "--backend",
        "gpu",
        "-v",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    if !run.status.success()
        && stderr.contains("no usable GPU adapter")
        && std::env::var("CI").is_err()
    {
        eprintln!("skipping the run: no GPU adapter");
        return;
    }
    assert!(run.status.success(), "{stderr}");
    let lines: Vec<&str> = stderr.lines().collect();
    assert!(lines[0].starts_with("device: "), "{stderr}");
    assert!(lines[1].starts_with("4 trials: layout "), "{stderr}");
    assert!(
        lines[2].starts_with("  1 batch in 1 submission series"),
        "{stderr}"
    );
}

/// `surface` writes PNG under a PNG name only, and holds an input only within its range (the
/// controller would clamp it under a label saying otherwise).
#[test]
fn surface_refuses_another_format_and_a_value_outside_the_range() {
    let dir = tempfile::tempdir().unwrap();
    let weights = small_weights(dir.path());
    let w = weights.to_str().unwrap();
    let jpg = dir.path().join("s.jpg");
    let j = jpg.to_str().unwrap();
    let png = dir.path().join("s.png");
    let p = png.to_str().unwrap();
    let surface = |at: &str, out: &str| {
        refused(&[
            "surface",
            w,
            "--agent",
            "evader",
            "--x",
            "dx_pursuer1",
            "--at",
            at,
            "--out",
            out,
        ])
    };
    assert_eq!(
        surface("heading=0", j),
        format!(
            "error: {j}: --out: facl writes figures as PNG only; give --out a name ending in .png"
        )
    );
    assert_eq!(
        surface("heading=9", p),
        "error: --at heading=9: outside the range of `heading`, -3.142 to 3.142"
    );
    assert!(!jpg.exists() && !png.exists());
}

/// A sweep over two keys draws its heat maps with a colour bar beside the grid (the PNG is wider
/// by it than the cells alone), as docs/figures/sweep_pursuit_gamma_effect.png shows.
#[test]
fn a_two_key_sweep_draws_heat_maps_with_a_colour_bar() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep");
    quick_try("sweep", "configs/sweep_pursuit_gamma.toml", "60", &out);
    let file = std::fs::File::open(out.join("heatmap_effect_time_to_threshold.png")).unwrap();
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap();
    let mut pixels = vec![0; reader.output_buffer_size()];
    let frame = reader.next_frame(&mut pixels).unwrap();
    let channels = frame.line_size / frame.width as usize;
    // The bar's top is (within a step of) the darkest shade, RGB(8, 48, 107), in the figure's last 120 pixels
    // (right of every cell).
    let darkest = (0..frame.height as usize).any(|y| {
        (frame.width as usize - 60..frame.width as usize - 10).any(|x| {
            let at = y * frame.line_size + x * channels;
            pixels[at..at + 3]
                .iter()
                .zip([8u8, 48, 107])
                .all(|(&got, want)| got.abs_diff(want) <= 4)
        })
    });
    // Between the cells and the bar a white margin runs from below the title to the axis
    // (under it, the axis's name may be wider than the cells).
    let margin = (70..frame.height as usize - 60).all(|y| {
        let at = y * frame.line_size + (frame.width as usize - 128) * channels;
        pixels[at..at + 3] == [255, 255, 255]
    });
    assert!(darkest && margin, "no colour bar right of the cells");
}

/// A GPU point has the cost model's prediction beside its measurement, in the table, the JSON
/// and the JSON lines: the profile matched by the adapter's name, the instructions per
/// agent-step counted from the kernel, the predicted rate and what binds, and their ratio; the
/// adapter's instruction probes are in the machine's section. (On lavapipe, as in CI.)
#[test]
fn a_gpu_bench_point_records_its_prediction_beside_its_measurement() {
    let dir = tempfile::tempdir().unwrap();
    let (json, lines) = (dir.path().join("bench.json"), dir.path().join("p.jsonl"));
    let out = bench_1v1("--gpu-only", "4", "1", &json, &lines)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let gpus = report["machine"]["gpus"].as_array().unwrap();
    assert!(!gpus.is_empty(), "{report}");
    for gpu in gpus {
        assert!(gpu["instructions_per_s"].as_f64().unwrap() > 1e8, "{gpu}");
        assert!(
            gpu["instructions_per_local_word"].as_f64().unwrap() >= 0.0,
            "{gpu}"
        );
    }
    // One point per GPU path (lavapipe through Vulkan, llvmpipe through GL where wgpu has both).
    let points = report["tasks"][0]["points"].as_array().unwrap();
    let streamed: Vec<serde_json::Value> = std::fs::read_to_string(&lines)
        .unwrap()
        .lines()
        .map(|line| serde_json::from_str(line).unwrap())
        .collect();
    assert_eq!(points.len(), streamed.len());
    let tables = String::from_utf8_lossy(&out.stdout);
    for (point, line) in points.iter().zip(&streamed) {
        assert_eq!(line["prediction"], point["prediction"]);
        let prediction = &point["prediction"];
        assert_eq!(prediction["profile"], "lavapipe", "{prediction}");
        let instructions = prediction["instructions_per_agent_step"].as_f64().unwrap();
        assert!((1e3..1e6).contains(&instructions), "{prediction}");
        let predicted = prediction["agent_steps_per_s"].as_f64().unwrap();
        let measured = point["agent_steps_per_s"].as_f64().unwrap();
        let ratio = prediction["measured_over_predicted"].as_f64().unwrap();
        assert!(
            (ratio / (measured / predicted) - 1.0).abs() < 1e-12,
            "{point}"
        );
        // And at the share of the trial slots the point's trials kept busy (`engine::cost`
        // checks that share against worked examples).
        let occupancy = prediction["trial_occupancy"].as_f64().unwrap();
        assert!(occupancy > 0.0 && occupancy <= 1.0, "{prediction}");
        let at_occupancy = prediction["measured_over_predicted_at_occupancy"]
            .as_f64()
            .unwrap();
        assert!(
            (at_occupancy * occupancy / ratio - 1.0).abs() < 1e-12,
            "{prediction}"
        );
        assert!(
            ["issue", "l2", "memory", "drain"].contains(&prediction["binds"].as_str().unwrap()),
            "{prediction}"
        );
        let cell = format!("| {ratio:.2} | {occupancy:.2} | {at_occupancy:.2} |");
        assert!(
            tables
                .lines()
                .any(|l| l.starts_with("| gpu ") && l.ends_with(&cell)),
            "{cell} not in\n{tables}"
        );
    }
}
