//! The parsers never panic on hostile input: thousands of random and mutated task files and
//! weight files are fed to them, and each must come back as a value (Ok or a clear Err).

use std::path::Path;

use facl::config::Task;
use facl::engine::LearnerWeights;
use facl::output::weights::WeightFile;
use proptest::prelude::*;

const CONFIGS: [&str; 4] = [
    "pursuit_1v1",
    "pursuit_1v3",
    "territory_1v1",
    "territory_1v2",
];

fn config_text(i: usize) -> String {
    std::fs::read_to_string(format!("configs/{}.toml", CONFIGS[i % 4])).unwrap()
}

/// Fragments a mutation may splice in: numbers at the edges of what is allowed, wrong types,
/// structural characters and key names.
const FRAGMENTS: [&str; 24] = [
    "0",
    "-1",
    "1e39",
    "nan",
    "inf",
    "-inf",
    "4294967296",
    "99999999999",
    "\"x\"",
    "[]",
    "[[",
    "{",
    "}",
    "=",
    "\n",
    "[learners.evader]",
    "[game]",
    "kind = \"territory\"",
    "mfs = 1",
    "range = [1.0, 1.0]",
    "of = \"territory\"",
    "trials = 0",
    "\u{0}",
    "é",
];

fn mutate(text: &str, edits: &[(usize, usize, usize)]) -> String {
    let mut bytes = text.as_bytes().to_vec();
    for &(kind, at, pick) in edits {
        let at = at % (bytes.len() + 1);
        match kind % 4 {
            0 => {
                bytes.splice(at..at, FRAGMENTS[pick % FRAGMENTS.len()].bytes());
            }
            1 => {
                let end = (at + pick % 16).min(bytes.len());
                bytes.drain(at..end);
            }
            2 => {
                if at < bytes.len() {
                    bytes[at] ^= 1 << (pick % 8);
                }
            }
            _ => bytes.truncate(at),
        }
    }
    String::from_utf8_lossy(&bytes).into_owned()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 5000, ..ProptestConfig::default() })]

    /// Mutated task files: parsing and validation return a value, and whatever validates is usable.
    #[test]
    fn mutated_task_files_never_panic(which in 0usize..4, edits in prop::collection::vec((0usize..4, 0usize..4000, 0usize..64), 1..6)) {
        let text = mutate(&config_text(which), &edits);
        if let Ok(table) = text.parse::<toml::Table>()
            && let Ok(task) = Task::from_table(Path::new("fuzz.toml"), table)
        {
            prop_assert!(task.learners.iter().all(|l| l.rule_base.rules >= 2));
        }
    }
}

/// A small valid weights file: territory 1v2, two trials, values that are not all zero.
fn valid_weights() -> Vec<u8> {
    let task = Task::load(Path::new("configs/territory_1v2.toml")).unwrap();
    let trials = (0..2)
        .map(|t| {
            task.learners
                .iter()
                .map(|l| LearnerWeights {
                    critic: (0..l.rule_base.rules)
                        .map(|r| (r + t) as f32 * 0.5)
                        .collect(),
                    actor: (0..l.rule_base.rules).map(|r| -(r as f32)).collect(),
                })
                .collect()
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.safetensors");
    WeightFile::from_trials(&task, trials).save(&path).unwrap();
    std::fs::read(path).unwrap()
}

fn load(bytes: &[u8]) -> Result<WeightFile, facl::error::Error> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.safetensors");
    std::fs::write(&path, bytes).unwrap();
    WeightFile::load(&path)
}

/// Replaces the JSON header of a safetensors file (keeping its tensors' data).
fn with_header(bytes: &[u8], edit: impl Fn(&mut serde_json::Value)) -> Vec<u8> {
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let mut header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    edit(&mut header);
    let text = serde_json::to_vec(&header).unwrap();
    let mut out = (text.len() as u64).to_le_bytes().to_vec();
    out.extend(text);
    out.extend(&bytes[8 + n..]);
    out
}

fn with_schema(bytes: &[u8], edit: impl Fn(&mut serde_json::Value)) -> Vec<u8> {
    with_header(bytes, |h| {
        let mut schema: serde_json::Value =
            serde_json::from_str(h["__metadata__"]["schema"].as_str().unwrap()).unwrap();
        edit(&mut schema);
        h["__metadata__"]["schema"] = serde_json::Value::String(schema.to_string());
    })
}

#[test]
fn the_valid_file_loads() {
    let w = load(&valid_weights()).unwrap();
    assert_eq!(w.per_trial.len(), 2);
    assert_eq!(
        w.per_trial[1][w.learner_index("invader").unwrap()].critic[3],
        2.0
    );
}

#[test]
fn broken_weight_files_give_clear_errors() {
    let valid = valid_weights();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("empty", vec![], "not a readable safetensors file"),
        (
            "truncated",
            valid[..valid.len() / 2].to_vec(),
            "not a readable safetensors file",
        ),
        (
            "absurd header length",
            [u64::MAX.to_le_bytes().to_vec(), valid[8..].to_vec()].concat(),
            "not a readable",
        ),
        (
            "no schema",
            with_header(&valid, |h| {
                h["__metadata__"] = serde_json::json!({});
            }),
            "no `schema`",
        ),
        (
            "schema not JSON",
            with_header(&valid, |h| {
                h["__metadata__"]["schema"] = "{".into();
            }),
            "unreadable schema",
        ),
        (
            "wrong format",
            with_schema(&valid, |s| {
                s["format"] = "other/9".into();
            }),
            "schema.format",
        ),
        (
            "absurd trials",
            with_schema(&valid, |s| {
                s["trials"] = serde_json::json!(1u64 << 50);
            }),
            "shape must be",
        ),
        (
            "wrong rule count",
            with_schema(&valid, |s| {
                s["learners"]["guard1"]["rules"] = 491.into();
            }),
            "schema.learners.guard1",
        ),
        (
            "one MF",
            with_schema(&valid, |s| {
                s["learners"]["guard1"]["inputs"][0]["mfs"] = 1.into();
            }),
            "inputs[0].mfs",
        ),
        (
            "huge MF counts",
            with_schema(&valid, |s| {
                s["learners"]["guard1"]["inputs"][0]["mfs"] = 4_000_000_000u64.into();
            }),
            "exceeds the limit",
        ),
        (
            "no learners",
            with_schema(&valid, |s| {
                s["learners"] = serde_json::json!({});
            }),
            "holds no learner",
        ),
        (
            "wrong dtype",
            with_header(&valid, |h| {
                h["guard1.actor"]["dtype"] = "F16".into();
            }),
            "not a readable",
        ),
        (
            "wrong shape",
            with_header(&valid, |h| {
                h["guard1.actor"]["shape"] = serde_json::json!([1, 980]);
            }),
            "shape must be",
        ),
        (
            "missing tensor",
            with_header(&valid, |h| {
                h.as_object_mut().unwrap().remove("invader.critic");
            }),
            "not a readable",
        ),
    ];
    for (what, bytes, expected) in cases {
        let err = load(&bytes)
            .err()
            .unwrap_or_else(|| panic!("{what}: loaded"));
        let text = err.to_string();
        assert_eq!(err.exit_code(), 2, "{what}: {text}");
        assert!(text.contains(expected), "{what}: `{expected}` in `{text}`");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 5000, ..ProptestConfig::default() })]

    /// Random byte edits and truncations of a valid file: loading returns a value, never panics.
    #[test]
    fn mutated_weight_files_never_panic(edits in prop::collection::vec((0usize..3, any::<usize>(), any::<u8>()), 1..8)) {
        let mut bytes = valid_weights_cached().clone();
        for (kind, at, value) in edits {
            let at = at % bytes.len().max(1);
            match kind {
                0 => bytes[at] = value,
                1 => bytes.truncate(at),
                _ => bytes.insert(at, value),
            }
            if bytes.is_empty() { break; }
        }
        let _ = load(&bytes);
    }

    /// Random bytes are not a weights file.
    #[test]
    fn random_bytes_are_rejected(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        prop_assert!(load(&bytes).is_err());
    }
}

fn valid_weights_cached() -> &'static Vec<u8> {
    static VALID: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    VALID.get_or_init(valid_weights)
}
