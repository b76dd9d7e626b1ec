//! The engine's batched environments (`facl::engine::vector`) for other learners: one call
//! steps every environment, with the GIL released, into fresh NumPy arrays.

use facl::engine::vector::{self, StepOutput};
use facl::games::{ActionMode, Drive};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{Overrides, bad_argument, to_py};

/// `num_envs` environments of one task.
#[pyclass(module = "facl._facl")]
pub struct Environments {
    inner: vector::Environments,
}

/// Observations, rewards, terminated, truncated and outcome codes of one step.
type Stepped<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<u8>>,
);

#[pymethods]
impl Environments {
    /// `num_envs` environments of the task file `config` (or a built-in task's name) with the
    /// `--set` overrides `set`, reset with `seed`.
    #[new]
    #[pyo3(signature = (config, num_envs, seed = 0, set = Vec::new()))]
    fn new(
        py: Python<'_>,
        config: std::path::PathBuf,
        num_envs: usize,
        seed: u64,
        set: Vec<String>,
    ) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(bad_argument(py, "num_envs=0", "needs at least 1".into()));
        }
        let overrides = Overrides {
            set,
            trials: None,
            episodes: None,
            seed: None,
        };
        let task = overrides
            .load_task(&config, "facl.envs")
            .map_err(|e| to_py(py, e))?;
        Ok(Self {
            inner: vector::Environments::new(&task, num_envs, seed),
        })
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.count()
    }

    /// `run.max_steps`: the step that truncates an episode.
    #[getter]
    fn max_steps(&self) -> u32 {
        self.inner.task().run().max_steps
    }

    /// Every learner in order: its name, input names and ranges, its action (`turn_rate` or
    /// `heading`) and the bound on it (`max_turn_rate`, infinite when unlimited; π for a
    /// heading).
    fn learners<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        let task = self.inner.task();
        task.learners
            .iter()
            .map(|learner| {
                let section = &task.spec.learners[&learner.name];
                let entry = PyDict::new(py);
                entry.set_item("name", &learner.name)?;
                let names: Vec<&str> = section.inputs.iter().map(|i| i.name.as_str()).collect();
                let ranges: Vec<[f32; 2]> = section.inputs.iter().map(|i| i.range).collect();
                entry.set_item("inputs", names)?;
                entry.set_item("ranges", ranges)?;
                entry.set_item(
                    "action",
                    match learner.action {
                        ActionMode::TurnRate => "turn_rate",
                        ActionMode::Heading => "heading",
                    },
                )?;
                let bound = match task.drives[learner.body] {
                    Drive::TurnRate { max_turn_rate } => max_turn_rate,
                    _ => std::f32::consts::PI,
                };
                entry.set_item("bound", bound)?;
                Ok(entry)
            })
            .collect()
    }

    /// Starts episode 0 of every environment from `seed`; the observations `[N, inputs]`.
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let shape = [self.inner.count(), self.inner.observation_width()];
        let observations = PyArray2::<f32>::zeros(py, shape, false);
        {
            let mut view = observations.readwrite();
            let slice = view.as_slice_mut().expect("a fresh array is contiguous");
            py.detach(|| self.inner.reset(seed, slice));
        }
        Ok(observations)
    }

    /// One step of every environment with `actions` (`[N, learners]` float32); an environment
    /// that ended the step before starts its next episode instead (reward 0).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Stepped<'py>> {
        let (count, learners) = (self.inner.count(), self.inner.task().learners.len());
        if actions.shape() != [count, learners] {
            return Err(bad_argument(
                py,
                "actions",
                format!(
                    "has shape {:?}; these environments take [{count}, {learners}] (one action per environment and learner)",
                    actions.shape()
                ),
            ));
        }
        let actions = actions
            .as_slice()
            .map_err(|_| bad_argument(py, "actions", "must be C-contiguous".into()))?;
        let width = self.inner.observation_width();
        let observations = PyArray2::<f32>::zeros(py, [count, width], false);
        let rewards = PyArray2::<f32>::zeros(py, [count, learners], false);
        let terminated = PyArray1::<bool>::zeros(py, count, false);
        let truncated = PyArray1::<bool>::zeros(py, count, false);
        let outcome = PyArray1::<u8>::zeros(py, count, false);
        {
            let (mut o, mut r, mut te, mut tr, mut oc) = (
                observations.readwrite(),
                rewards.readwrite(),
                terminated.readwrite(),
                truncated.readwrite(),
                outcome.readwrite(),
            );
            let out = StepOutput {
                observations: o.as_slice_mut().expect("fresh"),
                rewards: r.as_slice_mut().expect("fresh"),
                terminated: te.as_slice_mut().expect("fresh"),
                truncated: tr.as_slice_mut().expect("fresh"),
                outcome: oc.as_slice_mut().expect("fresh"),
            };
            py.detach(|| self.inner.step(actions, out));
        }
        Ok((observations, rewards, terminated, truncated, outcome))
    }
}
