//! `episodes.csv` read back is what was written: every column of every row, for a game with one
//! learner and one with several, with and without a condition column.

use std::path::Path;

use facl::config::{Task, read_table, set_key};
use facl::engine::{TrialJob, TrialResult, cpu};
use facl::games::Body;
use facl::output::episodes::{self, ConditionRows};

fn trained(path: &str) -> (Task, Vec<TrialResult>) {
    let path = Path::new(path);
    let mut table = read_table(path).unwrap();
    set_key(&mut table, "run.trials", toml::Value::Integer(3)).unwrap();
    set_key(&mut table, "run.episodes", toml::Value::Integer(30)).unwrap();
    let task = Task::from_table(path, table).unwrap();
    let results = cpu::run(&TrialJob::every_trial(&task), &|_| {}).unwrap();
    (task, results)
}

/// The rows `results` give, as the file holds them: final positions without headings, which
/// `episodes.csv` does not record.
fn expected(condition: Option<&str>, results: &[TrialResult]) -> Vec<episodes::Row> {
    results
        .iter()
        .flat_map(|t| {
            t.episodes.iter().map(move |e| {
                let mut record = e.clone();
                for body in record.final_bodies.iter_mut() {
                    *body = Body {
                        heading: 0.0,
                        ..*body
                    };
                }
                episodes::Row {
                    condition: condition.map(String::from),
                    trial: t.trial,
                    record,
                }
            })
        })
        .collect()
}

#[test]
fn episodes_read_back_as_written() {
    let dir = tempfile::tempdir().unwrap();
    for config in ["configs/pursuit_1v3.toml", "configs/territory_1v2.toml"] {
        let (task, results) = trained(config);
        let file = dir.path().join("episodes.csv");
        let single = ConditionRows {
            name: None,
            task: &task,
            results: &results,
        };
        episodes::write(&file, &[single]).unwrap();
        assert_eq!(
            episodes::read(&file, &task).unwrap(),
            expected(None, &results),
            "{config}"
        );

        let (frt, scratch) = results.split_at(1);
        let conditions =
            [("frt", frt), ("scratch", scratch)].map(|(name, results)| ConditionRows {
                name: Some(name),
                task: &task,
                results,
            });
        episodes::write(&file, &conditions).unwrap();
        let mut both = expected(Some("frt"), frt);
        both.extend(expected(Some("scratch"), scratch));
        assert_eq!(episodes::read(&file, &task).unwrap(), both, "{config}");
    }
}

#[test]
fn an_unreadable_value_names_its_column() {
    let dir = tempfile::tempdir().unwrap();
    let (task, results) = trained("configs/pursuit_1v1.toml");
    let file = dir.path().join("episodes.csv");
    let condition = ConditionRows {
        name: None,
        task: &task,
        results: &results,
    };
    episodes::write(&file, &[condition]).unwrap();
    let text = std::fs::read_to_string(&file).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[1] = lines[1]
        .replacen(",escape,", ",sprint,", 1)
        .replacen(",cap,", ",sprint,", 1);
    lines[1] = lines[1].replacen(",capture,", ",sprint,", 1);
    std::fs::write(&file, lines.join("\n")).unwrap();
    let error = episodes::read(&file, &task).unwrap_err().to_string();
    assert!(
        error.contains("outcome") && error.contains("`sprint`"),
        "{error}"
    );
}
