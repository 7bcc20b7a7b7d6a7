//! `Goal`: a target state and a precision vector.

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::planner::{AtEnd, Goal};

use super::convert::{floats, shape_text, vector};
use super::errors::{to_py, value_err};

/// A target state and a precision vector.
#[pyclass(name = "Goal", module = "sapsom_rs._core", frozen)]
pub(super) struct PyGoal(pub(super) Goal);

#[pymethods]
impl PyGoal {
    #[new]
    #[pyo3(signature = (target, precision, *, imprint = true, at_end = "stay"))]
    fn new(
        target: &Bound<'_, PyAny>,
        precision: &Bound<'_, PyAny>,
        imprint: bool,
        at_end: &str,
    ) -> PyResult<Self> {
        let at_end = AtEnd::from_name(at_end).map_err(to_py)?;
        let (target, t_shape) = floats(target, "target")?;
        let (precision, p_shape) = floats(precision, "precision")?;
        if t_shape.len() != 1 || p_shape.len() != 1 {
            return Err(value_err(format!(
                "target and precision must be 1-d, got shapes {} and {}",
                shape_text(&t_shape),
                shape_text(&p_shape)
            )));
        }
        Goal::new(target, precision, imprint)
            .map(|g| Self(g.with_at_end(at_end)))
            .map_err(to_py)
    }

    #[staticmethod]
    #[pyo3(signature = (states, *, imprint = true, max_precision = 1.0, min_precision = 0.1))]
    fn from_demonstration(
        py: Python<'_>,
        states: &Bound<'_, PyAny>,
        imprint: bool,
        max_precision: f32,
        min_precision: f32,
    ) -> PyResult<Self> {
        let (values, shape) = floats(states, "states")?;
        let [_, dim] = shape[..] else {
            return Err(value_err(format!(
                "a demonstration must be a 2-d array (T, dim), got shape {}",
                shape_text(&shape)
            )));
        };
        py.detach(|| Goal::from_demonstration(&values, dim, imprint, max_precision, min_precision))
            .map(Self)
            .map_err(to_py)
    }

    #[getter]
    fn target<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_slice(py, self.0.target())
    }
    #[getter]
    fn precision<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_slice(py, self.0.precision())
    }
    #[getter]
    fn imprint(&self) -> bool {
        self.0.imprint()
    }
    #[getter]
    fn at_end(&self) -> &'static str {
        self.0.at_end().name()
    }
    #[getter]
    fn dim(&self) -> usize {
        self.0.dim()
    }

    fn in_metric(&self, weights: &Bound<'_, PyAny>) -> PyResult<Self> {
        let weights = vector(weights, "weights", self.0.dim())?;
        self.0.in_metric(&weights).map(Self).map_err(to_py)
    }

    fn distance(&self, state: &Bound<'_, PyAny>) -> PyResult<f64> {
        let u = vector(state, "state", self.0.dim())?;
        crate::error::check_finite("state", &u).map_err(to_py)?;
        Ok(self.0.distance(&u))
    }

    #[allow(clippy::type_complexity)]
    fn __getnewargs_ex__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(
        (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>),
        Bound<'py, PyDict>,
    )> {
        let kwargs = PyDict::new(py);
        kwargs.set_item("imprint", self.0.imprint())?;
        kwargs.set_item("at_end", self.0.at_end().name())?;
        Ok(((self.target(py), self.precision(py)), kwargs))
    }

    fn __repr__(&self) -> String {
        let at_end = match self.0.at_end() {
            AtEnd::Stay => String::new(),
            other => format!(", at_end='{}'", other.name()),
        };
        format!(
            "Goal(target={:?}, precision={:?}, imprint={}{at_end})",
            self.0.target(),
            self.0.precision(),
            if self.0.imprint() { "True" } else { "False" }
        )
    }
}
