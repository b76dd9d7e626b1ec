//! `run`, `experiment`, `sweep` and `transfer` in-process: the library calls the command line
//! makes, with the trained trials handed back (`Trials`) and the files of a study read back
//! before a temporary output directory goes.

use std::path::{Path, PathBuf};

use facl::config::Task;
use facl::engine::TrialResult;
use facl::experiment::Experiment;
use facl::output::episodes;
use facl::runs::{self, Checkpointing, Engine, Finished, Output, SweepRequest};
use facl::sweep::Sweep;
use facl::train::Backend;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::{Counted, Overrides, bad_argument, to_py, train};

/// The trials of one task trained together (a run, or one condition of an experiment): their
/// episodes as NumPy columns, their weights as `[trials, rules]` arrays, and the library's own
/// writers of `episodes.csv` and `weights.safetensors`.
#[pyclass(frozen, module = "facl._facl")]
pub struct Trials {
    task: Task,
    results: Vec<TrialResult>,
}

#[pymethods]
impl Trials {
    /// `{column: array}` in `episodes.csv`'s column order: counts as uint32, numbers as
    /// float32, outcomes as strings.
    fn episodes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let condition = episodes::ConditionRows {
            name: None,
            task: &self.task,
            results: &self.results,
        };
        let names = episodes::header(&condition);
        let multi = self.task.learners.len() > 1;
        let rows = self.results.iter().flat_map(|trial| {
            trial
                .episodes
                .iter()
                .map(move |e| episodes::values(multi, trial.trial, e))
        });
        let mut columns: Vec<Vec<episodes::Field>> = vec![Vec::new(); names.len()];
        for row in rows {
            for (column, value) in columns.iter_mut().zip(row) {
                column.push(value);
            }
        }
        let table = PyDict::new(py);
        let numpy = py.import("numpy")?;
        for (name, column) in names.iter().zip(columns) {
            use episodes::Field;
            let array = match column.first() {
                Some(Field::Name(_)) => {
                    let texts: Vec<&str> = column
                        .iter()
                        .map(|f| match f {
                            Field::Name(text) => *text,
                            _ => "",
                        })
                        .collect();
                    numpy.call_method1("array", (PyList::new(py, texts)?,))?
                }
                Some(Field::Count(_)) => {
                    let counts: Vec<u32> = column
                        .iter()
                        .map(|f| match f {
                            Field::Count(n) => *n,
                            _ => 0,
                        })
                        .collect();
                    PyArray1::from_vec(py, counts).into_any()
                }
                _ => {
                    let numbers: Vec<f32> = column
                        .iter()
                        .map(|f| match f {
                            Field::Number(x) => *x,
                            _ => f32::NAN,
                        })
                        .collect();
                    PyArray1::from_vec(py, numbers).into_any()
                }
            };
            table.set_item(name, array)?;
        }
        Ok(table)
    }

    /// `{learner: {"actor": array, "critic": array}}`, each `[trials, rules]` float32 in the
    /// order of `weights.safetensors`' rows.
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let table = PyDict::new(py);
        for (l, learner) in self.task.learners.iter().enumerate() {
            let rows = |pick: fn(&facl::engine::LearnerWeights) -> &Vec<f32>| {
                let rows: Vec<Vec<f32>> = self
                    .results
                    .iter()
                    .map(|r| pick(&r.weights[l]).clone())
                    .collect();
                PyArray2::from_vec2(py, &rows)
                    .map_err(|e| to_py(py, facl::error::Error::Run(e.to_string())))
            };
            let both = PyDict::new(py);
            both.set_item("actor", rows(|w| &w.actor)?)?;
            both.set_item("critic", rows(|w| &w.critic)?)?;
            table.set_item(&learner.name, both)?;
        }
        Ok(table)
    }

    /// The learners' names, in the task's order.
    #[getter]
    fn learners(&self) -> Vec<String> {
        self.task.learners.iter().map(|l| l.name.clone()).collect()
    }

    /// Writes `episodes.csv` and `weights.safetensors` into `dir` (made if missing) with the
    /// writers of `facl run`: the same bytes for the same trials.
    fn save(&self, py: Python<'_>, dir: PathBuf) -> PyResult<()> {
        runs::write_condition(&dir, &self.task, &self.results).map_err(|e| to_py(py, e))
    }
}

/// `backend` by name, as `--backend` takes it.
fn backend(py: Python<'_>, name: &str) -> PyResult<Engine> {
    match Backend::ALL.iter().find(|b| b.name() == name) {
        Some(&backend) => Ok(Engine {
            backend,
            gpu: Default::default(),
        }),
        None => {
            let names: Vec<_> = Backend::ALL.iter().map(|b| b.name()).collect();
            Err(bad_argument(
                py,
                &format!("backend={name:?}"),
                format!("allowed: {}", names.join(", ")),
            ))
        }
    }
}

/// Where a study writes: `out`, or a temporary directory that goes when the call returns.
struct Place {
    output: Output,
    _temporary: Option<tempfile::TempDir>,
}

impl Place {
    fn new(py: Python<'_>, out: Option<PathBuf>, force: bool) -> PyResult<Self> {
        let (dir, temporary) = match out {
            Some(dir) => (dir, None),
            None => {
                let temporary = tempfile::tempdir().map_err(|e| {
                    to_py(
                        py,
                        facl::error::Error::Run(format!("a temporary directory: {e}")),
                    )
                })?;
                (temporary.path().join("study"), Some(temporary))
            }
        };
        Ok(Self {
            output: Output { dir, force },
            _temporary: temporary,
        })
    }

    /// A file the study wrote, as text (`None` where it wrote none).
    fn read(&self, name: &str) -> Option<String> {
        std::fs::read_to_string(self.output.dir.join(name)).ok()
    }

    /// The directory kept for the caller, if one was given.
    fn kept(&self) -> Option<String> {
        self._temporary
            .is_none()
            .then(|| self.output.dir.display().to_string())
    }
}

/// What a study says of its work besides its trials: engine, time, steps, directory.
fn info<'py>(
    py: Python<'py>,
    place: &Place,
    backend: String,
    wall_seconds: f64,
    agent_steps: u64,
) -> PyResult<Bound<'py, PyDict>> {
    let info = PyDict::new(py);
    info.set_item("backend", backend)?;
    info.set_item("wall_seconds", wall_seconds)?;
    info.set_item("agent_steps", agent_steps)?;
    info.set_item("dir", place.kept())?;
    info.set_item("run_json", place.read("run.json"))?;
    Ok(info)
}

/// A resume that found the work complete: nothing trained, nothing to return.
fn complete(py: Python<'_>, place: &Place) -> PyErr {
    let message = format!(
        "{} holds this command's completed work, of the same configuration; nothing to resume",
        place.output.dir.display()
    );
    to_py(py, facl::error::Error::Run(message))
}

/// What `run`, `experiment` and `sweep` take besides their own inputs: the command's flags,
/// as the Python wrappers (`facl/__init__.py`) pass them, by name.
#[derive(FromPyObject)]
#[pyo3(from_item_all)]
pub struct Call<'py> {
    config: PathBuf,
    set: Vec<String>,
    trials: Option<u32>,
    episodes: Option<u32>,
    seed: Option<u64>,
    out: Option<PathBuf>,
    force: bool,
    resume: bool,
    backend: String,
    progress: Option<Bound<'py, PyAny>>,
}

impl Call<'_> {
    fn overrides(&self) -> Overrides {
        Overrides {
            set: self.set.clone(),
            trials: self.trials,
            episodes: self.episodes,
            seed: self.seed,
        }
    }

    /// An experiment or sweep file of `kind`, read with the overrides by `load`, as `command`
    /// reads it.
    fn study_file<T>(
        &self,
        py: Python<'_>,
        kind: facl::config::FileKind,
        command: &str,
        load: fn(&Path, &facl::config::keys::Overrides) -> facl::error::Result<T>,
    ) -> PyResult<T> {
        let config = &self.config;
        kind.read_config(config, command)
            .and_then(|_| self.overrides().of_file(config))
            .and_then(|o| load(config, &o).map_err(|e| e.named_by(facl::config::CONFIG_ARG)))
            .map_err(|e| to_py(py, e))
    }

    /// The engine, the output's place, and `train`'s run of `work` (given how it checkpoints:
    /// `resume`, and the stop flag Ctrl-C raises).
    fn train<T: Send>(
        &self,
        py: Python<'_>,
        work: impl FnOnce(&Engine, &Output, Checkpointing, &Counted) -> facl::error::Result<Finished<T>>
        + Send,
    ) -> PyResult<(T, Place)> {
        let engine = backend(py, &self.backend)?;
        let place = Place::new(py, self.out.clone(), self.force)?;
        let resume = self.resume;
        let finished = train(py, self.progress.as_ref(), |counted, stop| {
            let checkpointing = Checkpointing {
                resume,
                stop: Some(stop),
                ..Checkpointing::default()
            };
            work(&engine, &place.output, checkpointing, counted)
        })?;
        match finished {
            Finished::Ran(ran) => Ok((ran, place)),
            Finished::AlreadyComplete => Err(complete(py, &place)),
        }
    }
}

/// `facl run`: trains `call.config` (a task file, or a built-in task's name), its trial k from
/// row k of the weights `init` if given; returns its trials and what ran.
#[pyfunction]
#[pyo3(signature = (call, init = None))]
pub fn run<'py>(
    py: Python<'py>,
    call: Call<'py>,
    init: Option<PathBuf>,
) -> PyResult<(Trials, Bound<'py, PyDict>)> {
    let task = call
        .overrides()
        .load_task(&call.config, "facl run")
        .map_err(|e| to_py(py, e))?;
    let (ran, place) = call.train(py, |engine, output, checkpointing, counted| {
        runs::run_task(
            &call.config,
            &task,
            init.as_deref(),
            engine,
            output,
            &checkpointing,
            counted,
        )
    })?;
    let training = ran.training;
    let info = info(
        py,
        &place,
        training.backend.to_string(),
        training.wall.as_secs_f64(),
        ran.agent_steps,
    )?;
    let trials = Trials {
        task,
        results: training.results,
    };
    Ok((trials, info))
}

/// Every condition's trials by name, and what ran.
type Conditions<'py> = (Vec<(String, Trials)>, Bound<'py, PyDict>);

/// `facl experiment`: the source, FRT and both target conditions (and the controls); returns
/// every condition's trials by name, and the experiment's `metrics.json` and `report.md`.
#[pyfunction]
pub fn experiment<'py>(py: Python<'py>, call: Call<'py>) -> PyResult<Conditions<'py>> {
    let exp = call.study_file(
        py,
        facl::config::FileKind::Experiment,
        "facl experiment",
        Experiment::load,
    )?;
    let (ran, place) = call.train(py, |engine, output, checkpointing, counted| {
        runs::run_experiment(&exp, engine, output, &checkpointing, counted)
    })?;
    let info = info(
        py,
        &place,
        ran.results.target_backend.to_string(),
        ran.wall_seconds,
        ran.agent_steps,
    )?;
    info.set_item("metrics_json", place.read("metrics.json"))?;
    info.set_item("report_md", place.read("report.md"))?;
    let results = ran.results;
    let target = |results| Trials {
        task: exp.target.clone(),
        results,
    };
    let source = Trials {
        task: exp.source.clone(),
        results: results.source.results,
    };
    let mut conditions = vec![
        ("source".to_string(), source),
        ("frt".to_string(), target(results.transfer)),
        ("scratch".to_string(), target(results.scratch)),
    ];
    conditions.extend(
        results
            .controls
            .into_iter()
            .map(|(control, trials)| (control.name().to_string(), target(trials))),
    );
    Ok((conditions, info))
}

/// `facl sweep`: every point's trials in chunks; returns what ran and the sweep's files
/// (`sweep.csv`, `episodes.csv`, `report.md`) as text.
#[pyfunction]
pub fn sweep<'py>(py: Python<'py>, call: Call<'py>) -> PyResult<Bound<'py, PyDict>> {
    let sweep = call.study_file(py, facl::config::FileKind::Sweep, "facl sweep", Sweep::load)?;
    let (ran, place) = call.train(py, |engine, output, checkpointing, counted| {
        let request = SweepRequest {
            sweep: &sweep,
            dir: &output.dir,
            force: output.force,
            checkpointing,
            shard: None,
        };
        runs::run_sweep(&request, engine, counted)
    })?;
    let info = info(
        py,
        &place,
        ran.backend.to_string(),
        ran.wall_seconds,
        ran.agent_steps,
    )?;
    for (key, file) in [
        ("sweep_csv", "sweep.csv"),
        ("episodes_csv", "episodes.csv"),
        ("report_md", "report.md"),
    ] {
        info.set_item(key, place.read(file))?;
    }
    Ok(info)
}

/// `facl transfer`: FRT of the weights `source` onto the task file `target` into `out`
/// (`[transfer]` options from `options`); returns what each target learner got, in words.
#[pyfunction]
#[pyo3(signature = (source, target, out, *, options = None, force = false))]
pub fn transfer(
    py: Python<'_>,
    source: PathBuf,
    target: PathBuf,
    out: PathBuf,
    options: Option<PathBuf>,
    force: bool,
) -> PyResult<Vec<String>> {
    py.detach(|| runs::transfer(&source, &target, options.as_deref(), &out, force))
        .map(|done| done.learners)
        .map_err(|e| to_py(py, e))
}
