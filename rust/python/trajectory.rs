//! `Trajectory`: a target and its precisions per step, the goal one-shot
//! imitation tracks.

use numpy::PyArray2;
use pyo3::prelude::*;

use crate::planner::trajectory::Trajectory;

use super::convert::{floats, matrix, shape_text, vector};
use super::errors::{to_py, value_err};

/// Targets `g_t` and precisions `pi_t`, `t = 0..=T`.
#[pyclass(name = "Trajectory", module = "sapsom_rs._core", frozen)]
pub(super) struct PyTrajectory(pub(super) Trajectory);

/// `(T + 1, dim)` rows of a 2-d array named `name`.
fn path_rows(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<f32>, usize)> {
    let (values, shape) = floats(obj, name)?;
    match shape[..] {
        [_, dim] if dim >= 1 => Ok((values, dim)),
        _ => Err(value_err(format!(
            "{name} must be a 2-d array (T + 1, dim), got shape {}",
            shape_text(&shape)
        ))),
    }
}

#[pymethods]
impl PyTrajectory {
    #[new]
    fn new(targets: &Bound<'_, PyAny>, precisions: &Bound<'_, PyAny>) -> PyResult<Self> {
        let (targets, dim) = path_rows(targets, "targets")?;
        let (precisions, shape) = floats(precisions, "precisions")?;
        if shape.len() > 2 {
            return Err(value_err(format!(
                "precisions must be 1-d (dim,) or 2-d (T + 1, dim), got shape {}",
                shape_text(&shape)
            )));
        }
        Trajectory::new(targets, precisions, dim)
            .map(Self)
            .map_err(to_py)
    }

    #[staticmethod]
    #[pyo3(signature = (states, *, half_width = 5, max_precision = 1.0, min_precision = 0.0))]
    fn from_demonstration(
        py: Python<'_>,
        states: &Bound<'_, PyAny>,
        half_width: usize,
        max_precision: f32,
        min_precision: f32,
    ) -> PyResult<Self> {
        let (values, dim) = path_rows(states, "states")?;
        py.detach(|| {
            Trajectory::from_demonstration(&values, dim, half_width, max_precision, min_precision)
        })
        .map(Self)
        .map_err(to_py)
    }

    #[getter]
    fn targets<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        matrix(py, self.0.targets().to_vec(), self.0.dim())
    }
    #[getter]
    fn precisions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        matrix(py, self.0.precisions().to_vec(), self.0.dim())
    }
    #[getter]
    fn dim(&self) -> usize {
        self.0.dim()
    }
    #[getter]
    fn steps(&self) -> usize {
        self.0.steps()
    }

    fn distance(&self, t: usize, state: &Bound<'_, PyAny>) -> PyResult<f64> {
        let u = vector(state, "state", self.0.dim())?;
        crate::error::check_finite("state", &u).map_err(to_py)?;
        Ok(self.0.distance(t, &u))
    }

    #[pyo3(signature = (state, start, window))]
    fn locate(&self, state: &Bound<'_, PyAny>, start: usize, window: usize) -> PyResult<usize> {
        let u = vector(state, "state", self.0.dim())?;
        crate::error::check_finite("state", &u).map_err(to_py)?;
        Ok(self.0.locate(&u, start, window))
    }

    fn __len__(&self) -> usize {
        self.0.steps() + 1
    }

    #[allow(clippy::type_complexity)]
    fn __getnewargs__<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray2<f32>>) {
        (self.targets(py), self.precisions(py))
    }

    fn __repr__(&self) -> String {
        format!("Trajectory(steps={}, dim={})", self.0.steps(), self.0.dim())
    }
}
