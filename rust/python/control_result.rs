//! `ControlResult`: the arrays of a batch of greedy-control CartPole episodes.

use numpy::ndarray::{Array2, Array3};
use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;

use crate::control::ControlRun;

use super::convert::usizes;

/// Greedy-control episodes on the native CartPole.
#[pyclass(name = "ControlResult", module = "sapsom_rs._core", frozen)]
pub(super) struct PyControlResult {
    steps: Py<PyArray1<i64>>,
    terminated: Py<PyArray1<bool>>,
    states: Py<PyArray3<f64>>,
    actions: Py<PyArray2<i64>>,
    episodes: usize,
}

impl PyControlResult {
    pub(super) fn new(py: Python<'_>, run: ControlRun) -> Self {
        let n = run.steps.len();
        let m = run.max_steps;
        let states = Array3::from_shape_vec((n, m + 1, 4), run.states).expect("n (m+1) 4 states");
        let actions = Array2::from_shape_vec((n, m), run.actions).expect("n m actions");
        Self {
            steps: usizes(py, &run.steps).unbind(),
            terminated: PyArray1::from_vec(py, run.terminated).unbind(),
            states: states.into_pyarray(py).unbind(),
            actions: actions.into_pyarray(py).unbind(),
            episodes: n,
        }
    }
}

#[pymethods]
impl PyControlResult {
    #[getter]
    fn steps(&self, py: Python<'_>) -> Py<PyArray1<i64>> {
        self.steps.clone_ref(py)
    }
    #[getter]
    fn terminated(&self, py: Python<'_>) -> Py<PyArray1<bool>> {
        self.terminated.clone_ref(py)
    }
    #[getter]
    fn states(&self, py: Python<'_>) -> Py<PyArray3<f64>> {
        self.states.clone_ref(py)
    }
    #[getter]
    fn actions(&self, py: Python<'_>) -> Py<PyArray2<i64>> {
        self.actions.clone_ref(py)
    }
    fn __len__(&self) -> usize {
        self.episodes
    }
    fn __repr__(&self) -> String {
        format!("ControlResult(episodes={})", self.episodes)
    }
}
