//! The learned controller outside the engine: `facl export`'s FLL evaluated by pyfuzzylite (an
//! independent fuzzylite implementation; `.ci/run` installs it, so in CI it never skips), its
//! `.fis` read by a parser of MATLAB's documented format and evaluated as a `sugeno` system, the
//! rule-base size limit, `facl surface`, and the trial mean.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use facl::controller::{ActorOrCritic, Controller, Surface, TrialChoice};
use facl::fuzzy::Consequents;
use rand::{RngExt, SeedableRng};

fn facl(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_facl"))
        .args(args)
        .output()
        .unwrap()
}

/// Weights of a short run of `config` with `set` applied (learned, so far from zero near the
/// starts).
fn trained(dir: &Path, config: &str, trials: &str, episodes: &str, set: &[&str]) -> PathBuf {
    let out = dir.join(Path::new(config).file_stem().unwrap());
    let mut args = vec![
        "run",
        config,
        "--trials",
        trials,
        "--episodes",
        episodes,
        "--backend",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ];
    for set in set {
        args.extend(["--set", set]);
    }
    let run = facl(&args);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    out.join("weights.safetensors")
}

/// `facl export` of `agent`'s trial (or `mean`) in `format` to `out`, which must succeed.
fn exported(weights: &Path, agent: &str, trial: &str, format: &str, out: &Path) {
    let export = facl(&[
        "export",
        weights.to_str().unwrap(),
        "--agent",
        agent,
        "--trial",
        trial,
        "--format",
        format,
        "--out",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&export.stderr);
    assert!(export.status.success(), "{stderr}");
}

/// `count` states, each input uniform over its range widened by half its width either side, so
/// that about half the states fall outside some input's range; then every range's corners.
fn random_states(controller: &Controller, count: usize) -> Vec<Vec<f32>> {
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let mut states: Vec<Vec<f32>> = (0..count)
        .map(|_| {
            controller
                .inputs
                .iter()
                .map(|i| {
                    let [lo, hi] = i.range;
                    let w = hi - lo;
                    rng.random_range(lo - 0.5 * w..hi + 0.5 * w)
                })
                .collect()
        })
        .collect();
    states.push(controller.inputs.iter().map(|i| i.range[0]).collect());
    states.push(controller.inputs.iter().map(|i| i.range[1]).collect());
    states
}

fn engine_outputs(controller: &Controller, states: &[Vec<f32>]) -> Vec<Consequents> {
    let mut fired = controller.fired_rules();
    states
        .iter()
        .map(|s| controller.output(s, &mut fired))
        .collect()
}

/// `|a − b| ≤ 1e-5 · max(1, |b|)`: the engine evaluates in f32, the fuzzy tools in f64.
fn assert_close(what: &str, state: &[f32], a: f64, b: f32) {
    let b = f64::from(b);
    assert!(
        (a - b).abs() <= 1e-5 * b.abs().max(1.0),
        "{what} at {state:?}: {a} vs the engine's {b}"
    );
}

fn pyfuzzylite() -> bool {
    // Quietly: a missing module's traceback is an answer here, not an error to print.
    Command::new("python3")
        .args(["-c", "import fuzzylite, numpy"])
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

#[test]
fn pyfuzzylite_evaluates_the_fll_export_as_the_engine_does() {
    if !pyfuzzylite() {
        assert!(
            std::env::var("CI").is_err(),
            "CI must have python3 with pyfuzzylite"
        );
        eprintln!("skipped: python3 with pyfuzzylite not found");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // Three inputs of 7, 7 and 10 MFs (a turn-rate actor), and five inputs of 3 to 4 MFs (a
    // heading actor: pyfuzzylite took about 100 s to load the paper's 24,010 rules of it).
    let coarse = [
        "learners.invader.inputs.0.mfs=3",
        "learners.invader.inputs.1.mfs=3",
        "learners.invader.inputs.2.mfs=3",
        "learners.invader.inputs.3.mfs=3",
        "learners.invader.inputs.4.mfs=4",
    ];
    for (config, agent, set) in [
        ("configs/pursuit_1v1.toml", "evader", &[][..]),
        ("configs/territory_1v2.toml", "invader", &coarse[..]),
    ] {
        let weights = trained(dir.path(), config, "2", "40", set);
        for trial in ["1", "mean"] {
            let fll = dir.path().join(format!("{agent}-{trial}.fll"));
            exported(&weights, agent, trial, "fll", &fll);
            let controller = Controller::read(&weights, agent, trial.parse().unwrap()).unwrap();
            let states = random_states(&controller, 1000);
            let request = serde_json::json!({"inputs": controller.input_names(), "states": states});
            let mut python = Command::new("python3")
                .arg("tests/python/evaluate_fll.py")
                .arg(&fll)
                .stdin(std::process::Stdio::piped())
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap();
            serde_json::to_writer(python.stdin.take().unwrap(), &request).unwrap();
            let out = python.wait_with_output().unwrap();
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
            let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            let engine = engine_outputs(&controller, &states);
            assert!(
                engine.iter().any(|k| k.actor != 0.0),
                "{agent}: the actor learned"
            );
            for (name, pick) in [("u", ActorOrCritic::Actor), ("V", ActorOrCritic::Critic)] {
                let values = json[name].as_array().unwrap();
                assert_eq!(values.len(), states.len());
                for ((value, state), k) in values.iter().zip(&states).zip(&engine) {
                    let what = format!("{agent} trial {trial} {name}");
                    assert_close(&what, state, value.as_f64().unwrap(), pick.of(*k));
                }
            }
        }
    }
}

/// A `.fis` file as MATLAB's Fuzzy Logic Toolbox documents it: `[System]`, `[InputK]` and
/// `[OutputK]` sections of `Key=value` lines, MFs as `MFk='name':'type',[params]`, and a
/// `[Rules]` section of `antecedent indices, consequent indices (weight) : connection` lines.
struct Fis {
    system: BTreeMap<String, String>,
    inputs: Vec<FisVariable>,
    outputs: Vec<FisVariable>,
    rules: Vec<(Vec<usize>, Vec<usize>, f64, u32)>,
}

struct FisVariable {
    keys: BTreeMap<String, String>,
    mfs: Vec<(String, String, Vec<f64>)>,
}

fn unquote(text: &str) -> &str {
    text.strip_prefix('\'')
        .and_then(|t| t.strip_suffix('\''))
        .unwrap_or_else(|| panic!("`{text}` is not quoted"))
}

fn numbers(text: &str) -> Vec<f64> {
    let inner = text
        .trim()
        .strip_prefix('[')
        .and_then(|t| t.strip_suffix(']'));
    inner
        .unwrap_or_else(|| panic!("`{text}` is not [numbers]"))
        .split_whitespace()
        .map(|v| match v {
            "Inf" => f64::INFINITY,
            "-Inf" => f64::NEG_INFINITY,
            v => v
                .parse()
                .unwrap_or_else(|_| panic!("`{v}` is not a number")),
        })
        .collect()
}

fn parse_fis(text: &str) -> Fis {
    let mut fis = Fis {
        system: BTreeMap::new(),
        inputs: Vec::new(),
        outputs: Vec::new(),
        rules: Vec::new(),
    };
    let mut section = String::new();
    for line in text.lines().map(str::trim).filter(|l| !l.is_empty()) {
        if line.starts_with('[') && line.ends_with(']') {
            section = line[1..line.len() - 1].to_string();
            let variable = || FisVariable {
                keys: BTreeMap::new(),
                mfs: Vec::new(),
            };
            if let Some(k) = section.strip_prefix("Input") {
                assert_eq!(k.parse::<usize>().unwrap(), fis.inputs.len() + 1, "{line}");
                fis.inputs.push(variable());
            } else if let Some(k) = section.strip_prefix("Output") {
                assert_eq!(k.parse::<usize>().unwrap(), fis.outputs.len() + 1, "{line}");
                fis.outputs.push(variable());
            } else {
                assert!(["System", "Rules"].contains(&section.as_str()), "{line}");
            }
            continue;
        }
        if section == "Rules" {
            let (antecedent, rest) = line.split_once(',').expect("antecedent, consequent");
            let (consequent, rest) = rest.split_once('(').expect("(weight)");
            let (weight, connection) = rest.split_once(')').expect("(weight)");
            let connection = connection.trim().strip_prefix(':').expect(": connection");
            let indices = |t: &str| t.split_whitespace().map(|v| v.parse().unwrap()).collect();
            fis.rules.push((
                indices(antecedent),
                indices(consequent),
                weight.trim().parse().unwrap(),
                connection.trim().parse().unwrap(),
            ));
            continue;
        }
        let (key, value) = line.split_once('=').unwrap_or_else(|| panic!("`{line}`"));
        if section == "System" {
            fis.system.insert(key.into(), value.into());
            continue;
        }
        let variable = match section.starts_with("Input") {
            true => fis.inputs.last_mut(),
            false => fis.outputs.last_mut(),
        }
        .unwrap();
        if let Some(k) = key.strip_prefix("MF") {
            assert_eq!(
                k.parse::<usize>().unwrap(),
                variable.mfs.len() + 1,
                "{line}"
            );
            let (name, rest) = value.split_once(':').unwrap();
            let (kind, params) = rest.split_once(',').unwrap();
            variable
                .mfs
                .push((unquote(name).into(), unquote(kind).into(), numbers(params)));
        } else {
            variable.keys.insert(key.into(), value.into());
        }
    }
    fis
}

/// MATLAB's `trimf` and `trapmf` (a trapezoid whose feet coincide with its shoulders has
/// degree 1 there, as `trapmf` computes it).
fn membership(kind: &str, p: &[f64], x: f64) -> f64 {
    let rising = |a: f64, b: f64| match (x, a == b) {
        (x, _) if x < a => 0.0,
        (x, _) if x >= b => 1.0,
        (_, true) => 1.0,
        (x, false) => (x - a) / (b - a),
    };
    let falling = |c: f64, d: f64| match (x, c == d) {
        (x, _) if x > d => 0.0,
        (x, _) if x <= c => 1.0,
        (_, true) => 1.0,
        (x, false) => (d - x) / (d - c),
    };
    match kind {
        "trimf" => rising(p[0], p[1]).min(falling(p[1], p[2])),
        "trapmf" => rising(p[0], p[1]).min(falling(p[2], p[3])),
        other => panic!("unexpected MF type {other}"),
    }
}

impl Fis {
    /// A `sugeno` system with `prod` AND and `wtaver` defuzzification: output `o` is
    /// `Σ w_r z_r / Σ w_r` with `w_r` the product of rule `r`'s antecedent degrees.
    fn evaluate(&self, state: &[f32], o: usize) -> f64 {
        let (mut num, mut den) = (0.0, 0.0);
        for (antecedent, consequent, weight, _) in &self.rules {
            let w: f64 = antecedent
                .iter()
                .zip(&self.inputs)
                .zip(state)
                .map(|((&m, input), &x)| {
                    let (_, kind, params) = &input.mfs[m - 1];
                    membership(kind, params, f64::from(x))
                })
                .product::<f64>()
                * weight;
            let (_, kind, params) = &self.outputs[o].mfs[consequent[o] - 1];
            assert_eq!(kind, "constant");
            num += w * params[0];
            den += w;
        }
        num / den
    }
}

#[test]
fn the_fis_export_reads_as_matlab_documents_it_and_evaluates_as_the_engine_does() {
    let dir = tempfile::tempdir().unwrap();
    let weights = trained(dir.path(), "configs/pursuit_1v1.toml", "2", "40", &[]);
    let path = dir.path().join("evader.fis");
    exported(&weights, "evader", "0", "fis", &path);
    let fis = parse_fis(&std::fs::read_to_string(&path).unwrap());
    let controller = Controller::read(&weights, "evader", TrialChoice::Index(0)).unwrap();
    for (key, value) in [
        ("Name", "'evader'"),
        ("Type", "'sugeno'"),
        ("NumInputs", "3"),
        ("NumOutputs", "2"),
        ("NumRules", "490"),
        ("AndMethod", "'prod'"),
        ("DefuzzMethod", "'wtaver'"),
    ] {
        assert_eq!(fis.system[key], value, "[System] {key}");
    }
    let names: Vec<&str> = fis
        .inputs
        .iter()
        .map(|i| unquote(&i.keys["Name"]))
        .collect();
    assert_eq!(names, ["dx_pursuer1", "dy_pursuer1", "heading"]);
    for (input, section) in fis.inputs.iter().zip(&controller.inputs) {
        assert_eq!(input.keys["NumMFs"], section.mfs.to_string());
        assert_eq!(input.mfs.len(), section.mfs as usize);
        let range = numbers(&input.keys["Range"]);
        assert_eq!(range, section.range.map(f64::from));
    }
    assert_eq!(fis.outputs.len(), 2);
    assert_eq!(fis.outputs[0].mfs.len(), 490);
    assert_eq!(fis.rules.len(), 490);
    // Rule r's antecedent is rule r's MF-index vector (1-based), each an AND of weight 1.
    for (r, (antecedent, consequent, weight, connection)) in fis.rules.iter().enumerate() {
        let mfs: Vec<usize> = controller
            .rule_base
            .mf_indices(r)
            .iter()
            .map(|&m| m as usize + 1)
            .collect();
        assert_eq!(antecedent, &mfs);
        assert_eq!(consequent, &[r + 1, r + 1]);
        assert_eq!((*weight, *connection), (1.0, 1));
    }
    let states = random_states(&controller, 1000);
    for (state, k) in states.iter().zip(engine_outputs(&controller, &states)) {
        assert_close("u", state, fis.evaluate(state, 0), k.actor);
        assert_close("V", state, fis.evaluate(state, 1), k.critic);
    }
}

#[test]
fn a_rule_base_too_large_for_text_is_refused_with_its_size() {
    let dir = tempfile::tempdir().unwrap();
    let weights = trained(dir.path(), "configs/pursuit_1v3.toml", "1", "1", &[]);
    let export = facl(&[
        "export",
        weights.to_str().unwrap(),
        "--agent",
        "evader",
        "--format",
        "fll",
        "--out",
        dir.path().join("evader.fll").to_str().unwrap(),
    ]);
    assert_eq!(export.status.code(), Some(2));
    assert_eq!(
        String::from_utf8_lossy(&export.stderr),
        "error: --agent evader: `evader` has 1,176,490 rules, over the 100,000 a text format is \
         written with; pass --allow-large to write them anyway\n"
    );
    assert!(!dir.path().join("evader.fll").exists());
    // --force replaces an existing --out; it no longer lets a large rule base through.
    let forced = facl(&[
        "export",
        weights.to_str().unwrap(),
        "--agent",
        "evader",
        "--format",
        "fll",
        "--force",
        "--out",
        dir.path().join("evader.fll").to_str().unwrap(),
    ]);
    assert_eq!(forced.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&forced.stderr).contains("pass --allow-large"));
    assert!(!dir.path().join("evader.fll").exists());
}

#[test]
fn the_mean_controller_outputs_the_mean_of_the_trials_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let weights = trained(dir.path(), "configs/pursuit_1v1.toml", "3", "40", &[]);
    let mean = Controller::read(&weights, "evader", TrialChoice::Mean).unwrap();
    let trials: Vec<Controller> = (0..3)
        .map(|t| Controller::read(&weights, "evader", TrialChoice::Index(t)).unwrap())
        .collect();
    let states = random_states(&mean, 200);
    let per_trial: Vec<Vec<Consequents>> =
        trials.iter().map(|c| engine_outputs(c, &states)).collect();
    for (s, (state, k)) in states
        .iter()
        .zip(engine_outputs(&mean, &states))
        .enumerate()
    {
        let average = per_trial.iter().map(|o| f64::from(o[s].actor)).sum::<f64>() / 3.0;
        assert_close("mean u", state, average, k.actor);
    }
    assert_eq!(
        mean.provenance,
        format!("mean of 3 trials of {}", weights.display())
    );
}

#[test]
fn a_surface_samples_the_controller_with_the_other_inputs_held() {
    let dir = tempfile::tempdir().unwrap();
    let weights = trained(dir.path(), "configs/pursuit_1v1.toml", "1", "40", &[]);
    let controller = Controller::read(&weights, "evader", TrialChoice::Index(0)).unwrap();
    let at = [0.0, 0.0, 0.5];
    let surface = Surface::sample(&controller, ActorOrCritic::Critic, 0, Some(1), &at, 20);
    assert_eq!(surface.values.len(), 400);
    // Cell centres: the first of 20 cells over [-40, 40] is centred at -38.
    assert_eq!(surface.x.points[0], -38.0);
    assert_eq!(surface.y.as_ref().unwrap().points[19], 38.0);
    assert_eq!(surface.held, [("heading".to_string(), 0.5)]);
    let mut fired = controller.fired_rules();
    for (j, &y) in surface.y.as_ref().unwrap().points.iter().enumerate() {
        for (i, &x) in surface.x.points.iter().enumerate() {
            let k = controller.output(&[x, y, 0.5], &mut fired);
            assert_eq!(surface.values[j * 20 + i], f64::from(k.critic));
        }
    }
    // Over one input both ends are sampled.
    let line = Surface::sample(&controller, ActorOrCritic::Actor, 2, None, &at, 11);
    assert_eq!(line.x.points.first(), Some(&-std::f32::consts::PI));
    assert_eq!(line.x.points.last(), Some(&std::f32::consts::PI));
    assert_eq!(line.held.len(), 2);

    let png = dir.path().join("surface.png");
    let drawn = facl(&[
        "surface",
        weights.to_str().unwrap(),
        "--agent",
        "evader",
        "--x",
        "dx_pursuer1",
        "--y",
        "dy_pursuer1",
        "--at",
        "heading=0",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(
        drawn.status.success(),
        "{}",
        String::from_utf8_lossy(&drawn.stderr)
    );
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    let unwritten = dir.path().join("wrong.png");
    let wrong = facl(&[
        "surface",
        weights.to_str().unwrap(),
        "--agent",
        "evader",
        "--x",
        "dx_pursuer9",
        "--out",
        unwritten.to_str().unwrap(),
    ]);
    assert_eq!(
        String::from_utf8_lossy(&wrong.stderr),
        "error: --x dx_pursuer9: `evader` has no input `dx_pursuer9`; allowed: dx_pursuer1, \
         dy_pursuer1, heading\n"
    );
    assert!(!unwritten.exists());
}

#[test]
fn a_periodic_input_is_kept_in_the_schema_evaluated_on_its_ring_and_not_exported() {
    let dir = tempfile::tempdir().unwrap();
    let weights = trained(
        dir.path(),
        "configs/territory_1v1_relative.toml",
        "2",
        "20",
        &[],
    );
    // The schema says which inputs are periodic; a file without periodic inputs never has the
    // key (the shipped heading configs' files are unchanged).
    let reader = facl::output::weights::WeightReader::open(&weights).unwrap();
    let inputs = &reader.schema.learners["invader"].inputs;
    assert_eq!(
        inputs.iter().map(|i| i.periodic).collect::<Vec<_>>(),
        vec![false, true, true]
    );
    let plain = trained(dir.path(), "configs/territory_1v1.toml", "1", "2", &[]);
    let header = std::fs::read(&plain).unwrap();
    assert!(!String::from_utf8_lossy(&header[..4096.min(header.len())]).contains("periodic"));
    // Read back, the controller fires on the ring: −π and π are one state.
    let controller = Controller::read(&weights, "invader", TrialChoice::Index(0)).unwrap();
    let mut fired = controller.fired_rules();
    let pi = std::f32::consts::PI;
    let at = |fired: &mut _, angle: f32| controller.output(&[10.0, 0.3, angle], fired);
    let (minus, plus) = (at(&mut fired, -pi), at(&mut fired, pi));
    assert!((minus.actor - plus.actor).abs() < 1e-5 && (minus.critic - plus.critic).abs() < 1e-5);
    // fuzzylite and MATLAB cannot express a ring of MFs: the export says so and writes nothing.
    let out = dir.path().join("invader.fll");
    let export = facl(&[
        "export",
        weights.to_str().unwrap(),
        "--agent",
        "invader",
        "--format",
        "fll",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(export.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&export.stderr);
    assert!(
        stderr.contains("input `rel_bearing_guard1` of `invader` is periodic"),
        "{stderr}"
    );
    assert!(!out.exists());
}
