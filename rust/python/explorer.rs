//! `Explorer`: exploration planned on a model's readout chain, and the verbs
//! that read it.

use numpy::ndarray::Array2;
use numpy::prelude::*;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::planner::Explorer;

use super::convert::{rows, usizes, vector};
use super::errors::to_py;

/// Exploration compiled on a model: novelty bonuses, their values and the
/// greedy action of every unit.
#[pyclass(name = "Explorer", module = "sapsom_rs._core", frozen)]
pub(super) struct PyExplorer(pub(super) Explorer);

/// A K x N table of `[a * N + s]` entries as an array.
fn by_action<'py>(py: Python<'py>, table: &[f64], n: usize) -> Bound<'py, PyArray2<f64>> {
    Array2::from_shape_vec((table.len() / n, n), table.to_vec())
        .expect("k n entries")
        .into_pyarray(py)
}

#[pymethods]
impl PyExplorer {
    #[getter]
    fn support(&self) -> f64 {
        self.0.support()
    }
    #[getter]
    fn bonus<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        by_action(py, self.0.bonus(), self.0.values().len())
    }
    #[getter]
    fn q_values<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        by_action(py, self.0.q_values(), self.0.values().len())
    }
    #[getter]
    fn values<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.0.values())
    }
    #[getter]
    fn policy<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        PyArray1::from_iter(py, self.0.choices().iter().map(|&a| i64::from(a)))
    }
    #[getter]
    fn iterations(&self) -> usize {
        self.0.iterations()
    }

    fn act(&self, state: &Bound<'_, PyAny>) -> PyResult<usize> {
        let u = vector(state, "state", self.0.dim())?;
        self.0.act(&u).map_err(to_py)
    }

    fn act_batch<'py>(
        &self,
        py: Python<'py>,
        states: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let states = rows(states, "states", self.0.dim())?;
        let explorer = &self.0;
        let actions = py.detach(|| explorer.act_batch(&states)).map_err(to_py)?;
        Ok(usizes(py, &actions))
    }

    fn __repr__(&self) -> String {
        format!(
            "Explorer(support={}, units={}, iterations={})",
            self.0.support(),
            self.0.values().len(),
            self.0.iterations()
        )
    }
}
