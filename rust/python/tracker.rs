//! `Tracker`: a trajectory compiled for tracking on the model, and its
//! decisions at each step.

use numpy::prelude::*;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::planner::tracking::{Tracker, TrackingKind};

use super::convert::vector;
use super::errors::{to_py, value_err};
use super::trajectory::PyTrajectory;

/// A trajectory compiled for tracking: `act(state, t)` decides at step `t`.
#[pyclass(name = "Tracker", module = "sapsom_rs._core", frozen)]
pub(super) struct PyTracker(pub(super) Tracker);

impl PyTracker {
    fn state(&self, state: &Bound<'_, PyAny>) -> PyResult<Vec<f32>> {
        let u = vector(state, "state", self.0.trajectory().dim())?;
        crate::error::check_finite("state", &u).map_err(to_py)?;
        Ok(u)
    }
}

#[pymethods]
impl PyTracker {
    #[getter]
    fn name(&self) -> &'static str {
        match self.0.kind() {
            TrackingKind::Lqr => "lqr",
            TrackingKind::Mpc { .. } => "mpc",
        }
    }
    #[getter]
    fn horizon(&self) -> Option<usize> {
        match self.0.kind() {
            TrackingKind::Lqr => None,
            TrackingKind::Mpc { horizon, .. } => Some(horizon),
        }
    }
    #[getter]
    fn samples(&self) -> Option<usize> {
        match self.0.kind() {
            TrackingKind::Lqr => None,
            TrackingKind::Mpc { samples, .. } => Some(samples),
        }
    }
    #[getter]
    fn tail(&self) -> Option<usize> {
        match self.0.kind() {
            TrackingKind::Lqr => None,
            TrackingKind::Mpc { tail, .. } => Some(tail),
        }
    }
    #[getter]
    fn continuous(&self) -> bool {
        self.0.is_continuous()
    }
    #[getter]
    fn discount(&self) -> f64 {
        self.0.discount()
    }
    #[getter]
    fn action_cost(&self) -> f64 {
        self.0.action_cost()
    }
    #[getter]
    fn trajectory(&self) -> PyTrajectory {
        PyTrajectory(self.0.trajectory().clone())
    }
    #[getter]
    #[allow(clippy::type_complexity)]
    fn bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> Option<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
        self.0.bounds().map(|(low, high)| {
            (
                PyArray1::from_slice(py, low),
                PyArray1::from_slice(py, high),
            )
        })
    }

    fn cost_to_go<'py>(&self, py: Python<'py>, t: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.0.trajectory().dim() + 1;
        PyArray1::from_slice(py, self.0.cost_to_go(t)).reshape([n, n])
    }

    fn gain<'py>(&self, py: Python<'py>, t: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.0.trajectory().dim() + 1;
        let gain = self
            .0
            .gain(t)
            .ok_or_else(|| value_err("a tracker of discrete actions has no gain".into()))?;
        PyArray1::from_slice(py, gain).reshape([gain.len() / n, n])
    }

    fn value(&self, t: usize, state: &Bound<'_, PyAny>) -> PyResult<f64> {
        Ok(self.0.value(t, &self.state(state)?))
    }

    /// The decision at step `t`: a model action, or for a continuous
    /// tracker the action vector.
    fn act(&self, py: Python<'_>, state: &Bound<'_, PyAny>, t: usize) -> PyResult<Py<PyAny>> {
        let u = self.state(state)?;
        if self.0.is_continuous() {
            let v = self.0.decide_continuous(&u, t).map_err(to_py)?;
            Ok(PyArray1::from_vec(py, v).into_any().unbind())
        } else {
            let a = py.detach(|| self.0.decide_discrete(&u, t)).map_err(to_py)?;
            Ok(a.into_pyobject(py)?.into_any().unbind())
        }
    }

    fn __repr__(&self) -> String {
        format!(
            "Tracker(name='{}', steps={}, continuous={})",
            self.name(),
            self.0.trajectory().steps(),
            if self.0.is_continuous() {
                "True"
            } else {
                "False"
            }
        )
    }
}
