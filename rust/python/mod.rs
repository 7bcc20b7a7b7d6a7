//! The Python binding, `sapsom_rs._core`: names, numpy in and out, errors to
//! exceptions, and the GIL released around every call that loops. No logic.
//!
//! This file only registers the module's names: the exceptions are in
//! `errors`, the numpy conversions in `convert`, and each exposed class (and
//! the one function) has a file of its own.

use pyo3::prelude::*;

use crate::planner::MAX_HORIZON;

mod cartpole;
mod continuous_planner;
mod control_result;
mod convert;
mod episode_stats;
mod errors;
mod explorer;
mod goal;
mod plan;
mod planner;
mod planner_spec;
mod policy;
mod sapsom;
mod schedule;
mod tracker;
mod trajectory;

use cartpole::PyCartPole;
use continuous_planner::PyContinuousPlanner;
use control_result::PyControlResult;
use episode_stats::PyEpisodeStats;
use errors::{ModelFileError, PolicyFileError, SapSomError};
use explorer::PyExplorer;
use goal::PyGoal;
use plan::PyPlan;
use planner::PyPlanner;
use planner_spec::PyPlannerSpec;
use policy::PyPolicy;
use sapsom::PySapSom;
use schedule::exponential_schedule;
use tracker::PyTracker;
use trajectory::PyTrajectory;

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("MAX_HORIZON", MAX_HORIZON)?;
    m.add("SapSomError", py.get_type::<SapSomError>())?;
    m.add("ModelFileError", py.get_type::<ModelFileError>())?;
    m.add("PolicyFileError", py.get_type::<PolicyFileError>())?;
    m.add_class::<PySapSom>()?;
    m.add_class::<PyGoal>()?;
    m.add_class::<PyPlan>()?;
    m.add_class::<PyPlanner>()?;
    m.add_class::<PyPlannerSpec>()?;
    m.add_class::<PyExplorer>()?;
    m.add_class::<PyContinuousPlanner>()?;
    m.add_class::<PyPolicy>()?;
    m.add_class::<PyTrajectory>()?;
    m.add_class::<PyTracker>()?;
    m.add_class::<PyEpisodeStats>()?;
    m.add_class::<PyControlResult>()?;
    m.add_class::<PyCartPole>()?;
    m.add_function(wrap_pyfunction!(exponential_schedule, m)?)?;
    Ok(())
}
