//! Weight files are written a trial at a time (header first, then each trial's rows at their
//! offsets) and read a trial at a time; the bytes are exactly those of serialising every tensor
//! at once with `safetensors::serialize`, and reading gives back the values written.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use facl::config::Task;
use facl::engine::LearnerWeights;
use facl::output::weights::{WeightFile, WeightReader};
use safetensors::Dtype;
use safetensors::tensor::TensorView;

/// What the in-memory serialiser makes of `file`'s tensors and schema.
fn serialized_in_memory(file: &WeightFile) -> Vec<u8> {
    let mut tensors = Vec::new();
    for (l, (name, learner)) in file.schema.learners.iter().enumerate() {
        for (part, values) in [
            (
                "actor",
                (|w: &LearnerWeights| w.actor.clone()) as fn(&LearnerWeights) -> Vec<f32>,
            ),
            ("critic", |w: &LearnerWeights| w.critic.clone()),
        ] {
            let floats: Vec<f32> = file.per_trial.iter().flat_map(|t| values(&t[l])).collect();
            let bytes: Vec<u8> = floats.iter().flat_map(|f| f.to_le_bytes()).collect();
            tensors.push((
                format!("{name}.{part}"),
                vec![file.per_trial.len(), learner.rules],
                bytes,
            ));
        }
    }
    let views = tensors.iter().map(|(name, shape, bytes)| {
        (
            name,
            TensorView::new(Dtype::F32, shape.clone(), bytes).unwrap(),
        )
    });
    let schema = serde_json::to_string(&file.schema).unwrap();
    safetensors::serialize(views, Some(HashMap::from([("schema".to_string(), schema)]))).unwrap()
}

/// `trials` saved in `dir` as `w.safetensors`, checked to be the bytes `safetensors` serialises.
fn saved_as_serialized(dir: &Path, task: &Task, trials: &[Vec<LearnerWeights>]) -> PathBuf {
    let path = dir.join("w.safetensors");
    let file = WeightFile::from_trials(task, trials.to_vec());
    file.save(&path).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), serialized_in_memory(&file));
    path
}

#[test]
fn a_run_writes_the_bytes_safetensors_serialises() {
    let dir = tempfile::tempdir().unwrap();
    // Three learners, so the tensors' order (by name) differs from the task's learner order.
    let run = Command::new(env!("CARGO_BIN_EXE_facl"))
        .args([
            "run",
            "configs/territory_1v2.toml",
            "--trials",
            "3",
            "--episodes",
            "15",
        ])
        .args(["--backend", "cpu", "--out", dir.path().to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let path = dir.path().join("weights.safetensors");
    let written = std::fs::read(&path).unwrap();
    let file = WeightFile::load(&path).unwrap();
    assert_eq!(file.per_trial.len(), 3);
    assert!(
        file.per_trial
            .iter()
            .flatten()
            .any(|w| w.critic.iter().any(|&c| c != 0.0)),
        "the run learned something"
    );
    assert_eq!(written, serialized_in_memory(&file));
}

#[test]
fn trials_read_one_at_a_time_are_the_trials_written() {
    let task = Task::load(Path::new("configs/territory_1v2.toml")).unwrap();
    // Distinct values everywhere: trial, learner and rule in each.
    let trials: Vec<Vec<LearnerWeights>> = (0..4)
        .map(|t| {
            task.learners
                .iter()
                .enumerate()
                .map(|(l, learner)| {
                    let value =
                        |r: usize, part: f32| (t * 1_000_000 + l * 100_000 + r) as f32 * part;
                    let rules = learner.rule_base.rules;
                    LearnerWeights {
                        actor: (0..rules).map(|r| value(r, 1.0)).collect(),
                        critic: (0..rules).map(|r| value(r, -1.0)).collect(),
                    }
                })
                .collect()
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let path = saved_as_serialized(dir.path(), &task, &trials);
    let reader = WeightReader::open(&path).unwrap();
    let columns = reader.schema.columns_for(&path, &task).unwrap();
    for t in [2, 0, 3, 1] {
        assert_eq!(reader.read_trial(t, &columns).unwrap(), trials[t]);
    }
    // Each learner's action is recorded (the unit of its actor's output); a schema of an
    // earlier version, without it, still reads.
    let actions: Vec<_> = reader.schema.learners.values().map(|l| l.action).collect();
    assert_eq!(actions, vec![Some(facl::games::ActionMode::TurnRate); 3]);
    let mut earlier = serde_json::to_value(&reader.schema).unwrap();
    for learner in earlier["learners"].as_object_mut().unwrap().values_mut() {
        learner.as_object_mut().unwrap().remove("action");
    }
    let earlier: facl::output::weights::Schema = serde_json::from_value(earlier).unwrap();
    assert!(earlier.learners.values().all(|l| l.action.is_none()));
    // No temporary file is left beside it.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

/// Blocks of zeros (an untrained rule's weights) are left unwritten, holes of the new file: the
/// file reads back the same bytes, every nonzero value in place (−0.0 among them, whose bits are
/// not zero), and where the filesystem keeps holes it takes a fraction of its length on disk.
#[test]
fn blocks_of_zeros_are_holes_and_read_back_as_written() {
    let task = Task::load(Path::new("configs/pursuit_1v3.toml")).unwrap();
    let rules = task.learners[0].rule_base.rules;
    let trials: Vec<Vec<LearnerWeights>> = (0..2)
        .map(|t| {
            let mut actor = vec![0.0f32; rules];
            let mut critic = vec![0.0f32; rules];
            // Both ends, both sides of a 4 KiB block boundary, a dense stretch and −0.0.
            for r in [0, 1023, 1024, 500_000, rules - 1] {
                actor[r] = 1.0 + (t * rules + r) as f32;
                critic[r] = -actor[r];
            }
            for (r, value) in actor.iter_mut().enumerate().skip(700_000).take(10_000) {
                *value = r as f32;
            }
            critic[900_001] = -0.0;
            vec![LearnerWeights { actor, critic }]
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let path = saved_as_serialized(dir.path(), &task, &trials);
    let read = WeightFile::load(&path).unwrap();
    for (t, trial) in trials.iter().enumerate() {
        let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&read.per_trial[t][0].actor), bits(&trial[0].actor));
        assert_eq!(bits(&read.per_trial[t][0].critic), bits(&trial[0].critic));
    }
    // A file only sized, never written, tells whether this filesystem keeps holes (the blocks
    // a file holds are Unix's metadata).
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        let probe = dir.path().join("probe");
        std::fs::File::create(&probe)
            .unwrap()
            .set_len(1 << 20)
            .unwrap();
        if std::fs::metadata(&probe).unwrap().blocks() == 0 {
            let meta = std::fs::metadata(&path).unwrap();
            let on_disk = meta.blocks() * 512;
            assert!(
                on_disk * 20 < meta.len(),
                "{on_disk} bytes on disk for a file of {}",
                meta.len()
            );
        }
    }
}
