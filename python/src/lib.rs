//! `facl._facl`, the native half of the Python package `facl` (`python/facl/` is the other):
//! thin calls into the library the command line calls — task loading with its overrides,
//! `runs::run_task`, `run_experiment`, `run_sweep`, `transfer`, the learned `Controller` and the
//! engine's batched environments — with results as NumPy arrays and errors as the exceptions of
//! `facl.errors`. Training runs on a worker thread with the GIL released; the calling thread
//! waits in short slices, hearing Ctrl-C and calling the progress callback.

mod controller;
mod envs;
mod study;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use facl::checkpoint::Preemption;
use facl::cli::TaskArgs;
use facl::config::Task;
use facl::error::Error;
use facl::runs::Progress;
use pyo3::prelude::*;

#[pymodule]
fn _facl(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(study::run, m)?)?;
    m.add_function(wrap_pyfunction!(study::experiment, m)?)?;
    m.add_function(wrap_pyfunction!(study::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(study::transfer, m)?)?;
    m.add_function(wrap_pyfunction!(bundled_tasks, m)?)?;
    m.add_class::<study::Trials>()?;
    m.add_class::<controller::Controller>()?;
    m.add_class::<envs::Environments>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}

/// The shipped task files, built in: a name among these (`pursuit_1v3`) loads without a path.
const BUNDLED: &[(&str, &str)] = &[
    (
        "pursuit_1v1",
        include_str!("../../configs/pursuit_1v1.toml"),
    ),
    (
        "pursuit_1v2",
        include_str!("../../configs/pursuit_1v2.toml"),
    ),
    (
        "pursuit_1v3",
        include_str!("../../configs/pursuit_1v3.toml"),
    ),
    (
        "territory_1v1",
        include_str!("../../configs/territory_1v1.toml"),
    ),
    (
        "territory_1v2",
        include_str!("../../configs/territory_1v2.toml"),
    ),
];

/// The names of the built-in task files.
#[pyfunction]
fn bundled_tasks() -> Vec<&'static str> {
    BUNDLED.iter().map(|(name, _)| *name).collect()
}

/// The overrides of `--trials`, `--episodes`, `--seed` and `--set`, as the command line takes them.
pub(crate) struct Overrides {
    pub set: Vec<String>,
    pub trials: Option<u32>,
    pub episodes: Option<u32>,
    pub seed: Option<u64>,
}

impl Overrides {
    fn args(&self) -> TaskArgs {
        TaskArgs {
            trials: self.trials,
            episodes: self.episodes,
            seed: self.seed,
            set: self.set.clone(),
        }
    }

    /// The task file `config` (or a built-in task's name) with the overrides, as `command`
    /// loads it.
    pub fn load_task(&self, config: &Path, command: &str) -> facl::error::Result<Task> {
        let bundled = BUNDLED.iter().find(|(name, _)| config.as_os_str() == *name);
        match bundled {
            Some((name, text)) => {
                let path = PathBuf::from(format!("configs/{name}.toml"));
                let table = text
                    .parse::<toml::Table>()
                    .map_err(|e| Error::Run(format!("the built-in {name}: {e}")))?;
                self.args().task_of_table(&path, table)
            }
            None => self.args().load_task(config, command),
        }
    }

    /// What the command line makes of them for an experiment or sweep file.
    pub fn of_file(&self, config: &Path) -> facl::error::Result<facl::config::keys::Overrides> {
        self.args().overrides(config)
    }
}

/// A facl error as the exception of its kind from `facl.errors`, naming what the command line
/// names (the file and key, the argument, the path).
pub(crate) fn to_py(py: Python<'_>, error: Error) -> PyErr {
    let text = error.to_string();
    let made = py.import("facl.errors").and_then(|errors| match &error {
        Error::BadInput { file, key, message } => errors.getattr("ConfigError")?.call1((
            text,
            file.display().to_string(),
            key.clone(),
            message.clone(),
        )),
        Error::BadArgument { argument, message } => {
            errors
                .getattr("ArgumentError")?
                .call1((text, argument.clone(), message.clone()))
        }
        Error::Io { path, .. } => errors
            .getattr("FileError")?
            .call1((text, path.display().to_string())),
        Error::Gpu(_) => errors.getattr("GpuError")?.call1((text,)),
        Error::Interrupted(_) => errors.getattr("Interrupted")?.call1((text,)),
        Error::Run(_) => errors.getattr("RunError")?.call1((text,)),
    });
    match made {
        Ok(exception) => PyErr::from_value(exception),
        Err(e) => e,
    }
}

/// A bad argument of a Python call, as the command line refuses a bad flag.
pub(crate) fn bad_argument(py: Python<'_>, argument: &str, message: String) -> PyErr {
    let error = Error::BadArgument {
        argument: argument.to_string(),
        message,
    };
    to_py(py, error)
}

/// Episodes counted as the work reports them, for the progress callback.
#[derive(Default)]
pub(crate) struct Counted {
    done: AtomicU64,
    total: AtomicU64,
}

impl Progress for Counted {
    fn start(&self, _: &str, episodes: u64) {
        self.total.fetch_add(episodes, Ordering::Relaxed);
    }
    fn advance(&self, _: &str, episodes: u64) {
        self.done.fetch_add(episodes, Ordering::Relaxed);
    }
    fn status(&self, _: &str, _: String) {}
    fn finish(&self) {}
    fn note(&self, _: &str) {}
    fn detail(&self, _: &str) {}
    fn warn(&self, _: &str) {}
}

impl Counted {
    fn now(&self) -> (u64, u64) {
        (
            self.done.load(Ordering::Relaxed),
            self.total.load(Ordering::Relaxed),
        )
    }
}

/// How often the waiting thread looks for Ctrl-C: well within the second a stop may take.
const POLL: Duration = Duration::from_millis(20);
/// The least time between two calls of the progress callback.
const PROGRESS_EVERY: Duration = Duration::from_millis(500);

/// Runs `work` on a worker thread with the GIL released. Ctrl-C (any exception
/// `check_signals` raises) or an exception of `progress` raises the stop flag `work` is given,
/// so that it ends at its trials' episode ends, and is raised once it has; `progress(done,
/// total)` hears the episodes finished at most every `PROGRESS_EVERY`, and once at the end.
pub(crate) fn train<T: Send>(
    py: Python<'_>,
    progress: Option<&Bound<'_, PyAny>>,
    work: impl FnOnce(&Counted, Preemption) -> facl::error::Result<T> + Send,
) -> PyResult<T> {
    let stop = Preemption::none();
    let counted = Counted::default();
    let (joined, raised) = std::thread::scope(|scope| {
        let (count, flag) = (&counted, stop.clone());
        let worker = scope.spawn(move || work(count, flag));
        let mut raised: Option<PyErr> = None;
        let mut shown = Instant::now();
        while !worker.is_finished() {
            py.detach(|| std::thread::sleep(POLL));
            if raised.is_some() {
                continue;
            }
            let heard = py.check_signals().and_then(|()| match progress {
                Some(callback) if shown.elapsed() >= PROGRESS_EVERY => {
                    shown = Instant::now();
                    callback.call1(counted.now()).map(drop)
                }
                _ => Ok(()),
            });
            if let Err(e) = heard {
                stop.stop();
                raised = Some(e);
            }
        }
        (worker.join(), raised)
    });
    let result = match joined {
        Ok(result) => result,
        Err(panic) => std::panic::resume_unwind(panic),
    };
    if let Some(raised) = raised {
        return Err(raised);
    }
    let done = result.map_err(|e| to_py(py, e))?;
    if let Some(callback) = progress {
        callback.call1(counted.now())?;
    }
    Ok(done)
}
