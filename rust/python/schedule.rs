//! `exponential_schedule`: the core's exponential `Schedule` as a numpy array.

use numpy::PyArray1;
use pyo3::prelude::*;

use crate::schedule::Schedule;

use super::convert::Count;
use super::errors::to_py;

/// `start * (end / start) ** (k / episodes)` for k = 0 .. episodes - 1.
#[pyfunction]
pub(super) fn exponential_schedule<'py>(
    py: Python<'py>,
    start: f64,
    end: f64,
    episodes: Count,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let episodes = episodes.usize("episodes")?;
    let schedule = Schedule::exponential(start, end, episodes).map_err(to_py)?;
    Ok(PyArray1::from_vec(py, schedule.values(episodes)))
}
