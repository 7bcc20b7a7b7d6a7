//! `Plan`: the best action sequence of a search and what it predicts.

use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::planner::{Plan, Planner};

use super::convert::{matrix, usizes};

/// The best action sequence of a search and what it predicts.
#[pyclass(name = "Plan", module = "sapsom_rs._core", frozen)]
pub(super) struct PyPlan {
    plan: Plan,
    states: Vec<f32>,
    target: Vec<f32>,
}

#[pymethods]
impl PyPlan {
    #[getter]
    fn actions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        usizes(py, &self.plan.actions)
    }
    #[getter]
    fn units<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        usizes(py, &self.plan.units)
    }
    #[getter]
    fn states<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        matrix(py, self.states.clone(), self.target.len())
    }
    #[getter]
    fn start_unit(&self) -> usize {
        self.plan.start_unit
    }
    #[getter]
    fn cost(&self) -> f64 {
        self.plan.cost
    }
    #[getter]
    fn target<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_slice(py, &self.target)
    }

    fn __repr__(&self) -> String {
        format!(
            "Plan(actions={:?}, cost={:.6})",
            self.plan.actions, self.plan.cost
        )
    }
}

impl PyPlan {
    /// The plan's predicted states: a rollout planner's own, or the
    /// codebook vectors of the mode walk's units.
    pub(super) fn new(planner: &Planner, plan: Plan) -> Self {
        let d = planner.som().dim();
        let mut states = plan.states.clone();
        if states.is_empty() {
            states = vec![0.0; plan.units.len() * d];
            for (row, &s) in states.chunks_exact_mut(d).zip(&plan.units) {
                planner.som().unit_into(s, row);
            }
        }
        Self {
            plan,
            states,
            target: planner.target().to_vec(),
        }
    }
}
