//! `EpisodeStats`: the statistics of one training episode, read-only.

use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::model::EpisodeStats;

/// Statistics of one training episode.
#[pyclass(name = "EpisodeStats", module = "sapsom_rs._core", frozen)]
pub(super) struct PyEpisodeStats(pub(super) EpisodeStats);

#[pymethods]
impl PyEpisodeStats {
    #[getter]
    fn states(&self) -> usize {
        self.0.states
    }
    #[getter]
    fn transitions(&self) -> usize {
        self.0.transitions
    }
    #[getter]
    fn quantization_error(&self) -> f64 {
        self.0.quantization_error
    }
    #[getter]
    fn sigma(&self) -> f64 {
        self.0.sigma
    }
    #[getter]
    fn transition_error(&self) -> f64 {
        self.0.transition_error
    }
    #[getter]
    fn next_unit_accuracy(&self) -> f64 {
        self.0.next_unit_accuracy
    }

    fn as_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("states", self.0.states)?;
        d.set_item("transitions", self.0.transitions)?;
        d.set_item("quantization_error", self.0.quantization_error)?;
        d.set_item("sigma", self.0.sigma)?;
        d.set_item("transition_error", self.0.transition_error)?;
        d.set_item("next_unit_accuracy", self.0.next_unit_accuracy)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let s = &self.0;
        format!(
            "EpisodeStats(states={}, transitions={}, quantization_error={:.4}, sigma={:.3}, \
             transition_error={:.4}, next_unit_accuracy={:.3})",
            s.states,
            s.transitions,
            s.quantization_error,
            s.sigma,
            s.transition_error,
            s.next_unit_accuracy
        )
    }
}
