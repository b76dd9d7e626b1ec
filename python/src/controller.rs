//! A learned controller as a function: `facl::controller::Controller` (what `facl fis`,
//! `surface` and `export` read) evaluated over the rows of an `[N, n]` array.

use std::path::PathBuf;

use facl::controller::TrialChoice;
use numpy::{PyArray1, PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::{bad_argument, to_py};

/// One learner's actor and critic from a weights file: a trial's, or the mean over trials.
#[pyclass(frozen, module = "facl._facl")]
pub struct Controller {
    inner: facl::controller::Controller,
}

/// u and V at each state, and where asked the fired rules and their strengths.
type Evaluated<'py> = (
    Bound<'py, PyArray1<f32>>,
    Bound<'py, PyArray1<f32>>,
    Option<(Bound<'py, PyArray2<u32>>, Bound<'py, PyArray2<f32>>)>,
);

#[pymethods]
impl Controller {
    /// `agent`'s controller in `weights` (a `weights.safetensors`): trial `trial` (an index, or
    /// `"mean"`).
    #[new]
    #[pyo3(signature = (weights, agent, trial = "0".to_string()))]
    fn new(py: Python<'_>, weights: PathBuf, agent: &str, trial: String) -> PyResult<Self> {
        let choice: TrialChoice = trial
            .parse()
            .map_err(|message| bad_argument(py, &format!("trial={trial:?}"), message))?;
        facl::controller::Controller::read(&weights, agent, choice)
            .map(|inner| Self { inner })
            .map_err(|e| to_py(py, e))
    }

    /// The learner's name.
    #[getter]
    fn agent(&self) -> &str {
        &self.inner.agent
    }

    /// The inputs' names, in the order of a state's columns.
    #[getter]
    fn inputs(&self) -> Vec<String> {
        self.inner.inputs.iter().map(|i| i.name.clone()).collect()
    }

    /// Each input's `[lo, hi]`; a state is clamped to it, as the engines clamp it.
    #[getter]
    fn ranges(&self) -> Vec<[f32; 2]> {
        self.inner.inputs.iter().map(|i| i.range).collect()
    }

    /// Rules of the rule base.
    #[getter]
    fn rules(&self) -> usize {
        self.inner.rule_base.rules
    }

    /// Whose weights, in words (`trial 3 of runs/x/weights.safetensors`).
    #[getter]
    fn provenance(&self) -> &str {
        &self.inner.provenance
    }

    /// u (the actor) and V (the critic) at each row of `states` (`[N, inputs]`); with `fired`,
    /// also the `2^n` fired rules of each state and their firing strengths (`[N, 2^n]`).
    #[pyo3(signature = (states, fired = false))]
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        states: PyReadonlyArray2<'py, f32>,
        fired: bool,
    ) -> PyResult<Evaluated<'py>> {
        let inputs = self.inner.inputs.len();
        let shape = states.shape();
        if shape[1] != inputs {
            return Err(bad_argument(
                py,
                "states",
                format!(
                    "has {} columns; `{}` takes {inputs} ({})",
                    shape[1],
                    self.inner.agent,
                    self.inputs().join(", ")
                ),
            ));
        }
        let states = states.as_array();
        let rows: Vec<Vec<f32>> = states.rows().into_iter().map(|r| r.to_vec()).collect();
        let corners = 1usize << inputs;
        let (u, v, index, strength) = py.detach(|| {
            let mut scratch = self.inner.fired_rules();
            let (mut u, mut v) = (
                Vec::with_capacity(rows.len()),
                Vec::with_capacity(rows.len()),
            );
            let (mut index, mut strength) = (Vec::new(), Vec::new());
            for row in &rows {
                let out = self.inner.output(row, &mut scratch);
                u.push(out.actor);
                v.push(out.critic);
                if fired {
                    index.push(scratch.index.clone());
                    strength.push(scratch.strength.clone());
                }
            }
            (u, v, index, strength)
        });
        let fired = match fired {
            true => {
                let as_array =
                    |e: numpy::FromVecError| to_py(py, facl::error::Error::Run(e.to_string()));
                let index = if rows.is_empty() {
                    PyArray2::zeros(py, [0, corners], false)
                } else {
                    PyArray2::from_vec2(py, &index).map_err(as_array)?
                };
                let strength = if rows.is_empty() {
                    PyArray2::zeros(py, [0, corners], false)
                } else {
                    PyArray2::from_vec2(py, &strength).map_err(as_array)?
                };
                Some((index, strength))
            }
            false => None,
        };
        Ok((PyArray1::from_vec(py, u), PyArray1::from_vec(py, v), fired))
    }
}
