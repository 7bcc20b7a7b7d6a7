//! `Planner`: a goal compiled for one planner, its tables, and the verbs that
//! read them.

use std::path::PathBuf;
use std::sync::Arc;

use numpy::ndarray::Array2;
use numpy::prelude::*;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::planner::{Planner, PlannerSpec, Terminal};

use super::control_result::PyControlResult;
use super::convert::{ControlArgs, Count, linearisation_dict, rows, usizes, vector};
use super::errors::to_py;
use super::goal::PyGoal;
use super::plan::PyPlan;
use super::planner_spec::PyPlannerSpec;

/// A goal compiled for one planner: its tables, and the verbs that read them.
#[pyclass(name = "Planner", module = "sapsom_rs._core", frozen)]
pub(super) struct PyPlanner(pub(super) Arc<Planner>);

#[pymethods]
impl PyPlanner {
    #[getter]
    fn name(&self) -> &'static str {
        self.0.kind().name()
    }
    #[getter]
    fn horizon(&self) -> Option<usize> {
        self.0.kind().horizon()
    }
    #[getter]
    fn discount(&self) -> Option<f64> {
        self.0.kind().discount()
    }
    #[getter]
    fn action_cost(&self) -> Option<f64> {
        self.0.kind().action_cost()
    }
    #[getter]
    fn samples(&self) -> Option<usize> {
        self.0.kind().samples()
    }
    #[getter]
    fn terminal(&self) -> Option<&'static str> {
        self.0.kind().terminal().map(Terminal::name)
    }
    #[getter]
    fn cost_to_go<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some((p, at_goal)) = self.0.cost_to_go() else {
            return Ok(None);
        };
        let n = self.0.som().dim() + 1;
        let out = linearisation_dict(py, at_goal)?;
        out.set_item("p", PyArray1::from_slice(py, p).reshape([n, n])?)?;
        Ok(Some(out))
    }
    #[getter]
    fn readout(&self) -> &'static str {
        self.0.readout().name()
    }
    #[getter]
    fn spec(&self) -> PyPlannerSpec {
        PyPlannerSpec(PlannerSpec {
            kind: self.0.kind(),
            readout: self.0.readout(),
        })
    }
    #[getter]
    fn region(&self) -> Option<f64> {
        self.0.region()
    }
    #[getter]
    fn readout_chain<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(chain) = self.0.synthesised() else {
            return Ok(None);
        };
        let (n, d) = (self.0.costs().len(), self.0.som().dim());
        let k = chain.costs().len() / n;
        let out = PyDict::new(py);
        out.set_item(
            "cost",
            PyArray1::from_vec(py, chain.costs()).reshape([k, n])?,
        )?;
        out.set_item(
            "landing",
            PyArray1::from_vec(py, chain.landings()).reshape([k, n, n])?,
        )?;
        out.set_item(
            "points",
            PyArray1::from_slice(py, &chain.points).reshape([chain.point_units.len(), d])?,
        )?;
        out.set_item("point_units", usizes(py, &chain.point_units))?;
        Ok(Some(out))
    }
    #[getter]
    fn point_chain<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some((points, values)) = self.0.point_chain() else {
            return Ok(None);
        };
        let out = PyDict::new(py);
        let d = self.0.som().dim();
        out.set_item(
            "points",
            PyArray1::from_slice(py, points).reshape([values.len(), d])?,
        )?;
        out.set_item("values", PyArray1::from_slice(py, values))?;
        Ok(Some(out))
    }
    #[getter]
    fn goal(&self) -> PyGoal {
        PyGoal(self.0.goal().clone())
    }
    #[getter]
    fn target<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_slice(py, self.0.target())
    }
    #[getter]
    fn costs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.0.costs())
    }
    #[getter]
    fn values<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.0.values())
    }
    #[getter]
    fn q_values<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let n = self.0.costs().len();
        Array2::from_shape_vec((self.0.q_values().len() / n, n), self.0.q_values().to_vec())
            .expect("k n values")
            .into_pyarray(py)
    }
    #[getter]
    fn policy<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        let n = self.0.costs().len();
        PyArray1::from_iter(py, (0..n).map(|s| self.0.act_from_unit(s) as i64))
    }
    #[getter]
    fn iterations(&self) -> usize {
        self.0.iterations()
    }

    fn act(&self, state: &Bound<'_, PyAny>) -> PyResult<usize> {
        let u = vector(state, "state", self.0.som().dim())?;
        self.0.act(&u).map_err(to_py)
    }

    fn action_values<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let u = vector(state, "state", self.0.som().dim())?;
        let q = self.0.action_values(&u).map_err(to_py)?;
        Ok(PyArray1::from_vec(py, q))
    }

    fn act_batch<'py>(
        &self,
        py: Python<'py>,
        states: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let states = rows(states, "states", self.0.som().dim())?;
        let planner = &self.0;
        let actions = py.detach(|| planner.act_batch(&states)).map_err(to_py)?;
        Ok(usizes(py, &actions))
    }

    /// Writes the policy artifact (codebook, recognition weights, decision
    /// table) that the no_std crate and the C ABI decide from, atomically.
    fn save_policy(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let planner = &self.0;
        py.detach(|| planner.save_policy(&path)).map_err(to_py)
    }

    #[pyo3(signature = (state, *, steps = None))]
    pub(super) fn plan(&self, state: &Bound<'_, PyAny>, steps: Option<Count>) -> PyResult<PyPlan> {
        let u = vector(state, "state", self.0.som().dim())?;
        let steps = steps.map(|s| s.usize("steps")).transpose()?;
        let plan = self.0.plan(&u, steps).map_err(to_py)?;
        Ok(PyPlan::new(&self.0, plan))
    }

    #[pyo3(
        signature = (seeds, *, max_steps = Count::of(200), initial_states = None),
        text_signature = "(self, seeds, *, max_steps=200, initial_states=None)"
    )]
    fn control_cartpole(
        &self,
        py: Python<'_>,
        seeds: &Bound<'_, PyAny>,
        max_steps: Count,
        initial_states: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyControlResult> {
        let args = ControlArgs::new(seeds, max_steps, initial_states)?;
        let planner = &self.0;
        let run = py
            .detach(|| planner.control_cartpole(&args.seeds, args.starts(), args.max_steps))
            .map_err(to_py)?;
        Ok(PyControlResult::new(py, run))
    }

    fn __repr__(&self) -> String {
        let kind = self.0.kind();
        format!(
            "Planner(name={:?}, horizon={:?}, discount={:?}, iterations={})",
            kind.name(),
            kind.horizon(),
            kind.discount(),
            self.0.iterations()
        )
    }
}
