//! `ContinuousPlanner`: a goal compiled for continuous actions (LQR or iLQR
//! on the readout that takes the action as an input), and its decisions.

use std::path::PathBuf;

use numpy::prelude::*;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::planner::continuous::{
    ContinuousKind, ContinuousPlanner, DEFAULT_REGION_HORIZON, DEFAULT_REGION_SHARE,
};

use super::convert::{Count, linearisation_dict, rows, vector};
use super::errors::to_py;

/// A goal compiled for continuous actions: `act` gives the action vector.
#[pyclass(name = "ContinuousPlanner", module = "sapsom_rs._core", frozen)]
pub(super) struct PyContinuousPlanner(pub(super) ContinuousPlanner);

impl PyContinuousPlanner {
    fn state(&self, state: &Bound<'_, PyAny>) -> PyResult<Vec<f32>> {
        vector(state, "state", self.0.at_goal().dim())
    }
}

#[pymethods]
impl PyContinuousPlanner {
    #[getter]
    fn name(&self) -> &'static str {
        match self.0.kind() {
            ContinuousKind::Lqr => "lqr",
            ContinuousKind::Ilqr { .. } => "ilqr",
        }
    }
    #[getter]
    fn horizon(&self) -> Option<usize> {
        match self.0.kind() {
            ContinuousKind::Lqr => None,
            ContinuousKind::Ilqr { horizon, .. } => Some(horizon),
        }
    }
    #[getter]
    fn iterations(&self) -> Option<usize> {
        match self.0.kind() {
            ContinuousKind::Lqr => None,
            ContinuousKind::Ilqr { iterations, .. } => Some(iterations),
        }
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
    fn bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>) {
        let (low, high) = self.0.bounds();
        (
            PyArray1::from_slice(py, low),
            PyArray1::from_slice(py, high),
        )
    }
    #[getter]
    fn cost_to_go<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.0.at_goal().dim() + 1;
        PyArray1::from_vec(py, self.0.cost_to_go()).reshape([n, n])
    }
    #[getter]
    fn gain<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.0.at_goal().dim() + 1;
        let gain = self.0.gain();
        let m = gain.len() / n;
        PyArray1::from_vec(py, gain).reshape([m, n])
    }
    fn linearisation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let model = self.0.at_goal();
        let out = linearisation_dict(py, model)?;
        for key in ["a", "b", "c"] {
            let stacked = out.get_item(key)?.expect("set by linearisation_dict");
            out.set_item(key, stacked.get_item(0)?)?;
        }
        out.set_item("known", model.known(0))?;
        Ok(out)
    }
    fn act<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let u = self.state(state)?;
        let planner = &self.0;
        let v = py.detach(|| planner.decide(&u)).map_err(to_py)?;
        Ok(PyArray1::from_vec(py, v))
    }
    fn excess(&self, state: &Bound<'_, PyAny>) -> PyResult<f64> {
        let u = self.state(state)?;
        self.0.excess(&u).map_err(to_py)
    }
    #[pyo3(signature = (starts, *, horizon = None, share = None))]
    fn region(
        &self,
        py: Python<'_>,
        starts: &Bound<'_, PyAny>,
        horizon: Option<Count>,
        share: Option<f64>,
    ) -> PyResult<f64> {
        let starts = rows(starts, "starts", self.0.at_goal().dim())?;
        let horizon = match horizon {
            Some(h) => h.usize("horizon")?,
            None => DEFAULT_REGION_HORIZON,
        };
        let share = share.unwrap_or(DEFAULT_REGION_SHARE);
        let planner = &self.0;
        py.detach(|| planner.region(&starts, horizon, share))
            .map_err(to_py)
    }
    fn act_discrete(&self, py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<usize> {
        let u = self.state(state)?;
        let planner = &self.0;
        py.detach(|| planner.decide_discrete(&u)).map_err(to_py)
    }
    #[pyo3(signature = (state, *, steps = None))]
    fn plan<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
        steps: Option<Count>,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, f64)> {
        let u = self.state(state)?;
        let steps = match steps {
            Some(s) => s.usize("steps")?,
            None => self
                .horizon()
                .unwrap_or(crate::planner::DEFAULT_MPC_HORIZON),
        };
        let planner = &self.0;
        let (actions, cost) = py.detach(|| planner.plan(&u, steps)).map_err(to_py)?;
        let m = actions.len() / steps;
        Ok((PyArray1::from_vec(py, actions).reshape([steps, m])?, cost))
    }
    /// Writes the continuous_lqr policy artifact (goal, nominal action, box,
    /// gain) that the no_std crate and the C ABI decide from, atomically.
    fn save_policy(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let planner = &self.0;
        py.detach(|| planner.save_policy(&path)).map_err(to_py)
    }

    fn __repr__(&self) -> String {
        match self.0.kind() {
            ContinuousKind::Lqr => format!(
                "ContinuousPlanner(planner='lqr', discount={}, action_cost={})",
                self.0.discount(),
                self.0.action_cost()
            ),
            ContinuousKind::Ilqr {
                horizon,
                iterations,
            } => format!(
                "ContinuousPlanner(planner='ilqr', horizon={horizon}, iterations={iterations}, \
                 discount={}, action_cost={})",
                self.0.discount(),
                self.0.action_cost()
            ),
        }
    }
}
