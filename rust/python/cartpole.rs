//! `CartPole`: the native, gymnasium-exact CartPole, one environment a step
//! at a time.

use numpy::PyArray1;
use pyo3::prelude::*;

use crate::cartpole::CartPole;

use super::convert::{Count, index, reals, shape_text};
use super::errors::{to_py, value_err};

/// Gymnasium-exact CartPole.
#[pyclass(name = "CartPole", module = "sapsom_rs._core")]
pub(super) struct PyCartPole(CartPole);

#[pymethods]
impl PyCartPole {
    #[new]
    #[pyo3(signature = (*, seed = Count::of(0)), text_signature = "(*, seed=0)")]
    fn new(seed: Count) -> PyResult<Self> {
        Ok(Self(CartPole::new(seed.get("seed")?)))
    }

    #[pyo3(signature = (seed = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<Count>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let seed = seed.map(|s| s.get("seed")).transpose()?;
        Ok(PyArray1::from_slice(py, &self.0.reset(seed)))
    }

    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, bool)> {
        let action = index(action, "action")?;
        let (obs, terminated) = self.0.step(action).map_err(to_py)?;
        Ok((PyArray1::from_slice(py, &obs), terminated))
    }

    #[getter]
    fn get_state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.0.state())
    }

    #[setter]
    fn set_state(&mut self, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let (values, shape) = reals(value, "state")?;
        let [x, x_dot, theta, theta_dot] = values[..] else {
            return Err(value_err(format!(
                "state must be a 1-d array of 4 numbers, got shape {}",
                shape_text(&shape)
            )));
        };
        if shape.len() != 1 {
            return Err(value_err(format!(
                "state must be a 1-d array of 4 numbers, got shape {}",
                shape_text(&shape)
            )));
        }
        self.0
            .set_state([x, x_dot, theta, theta_dot])
            .map_err(to_py)
    }

    #[getter]
    fn observation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_slice(py, &self.0.observation())
    }

    fn __repr__(&self) -> String {
        format!("CartPole(state={:?})", self.0.state())
    }
}
