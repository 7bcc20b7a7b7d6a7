//! `SapSom`: the model behind a read-write lock, and its learning,
//! inspection, prediction, planning and file methods (one `#[pymethods]`
//! block).

use std::path::PathBuf;
use std::sync::{RwLock, RwLockReadGuard, RwLockWriteGuard, TryLockError};

use nalgebra::DMatrix;
use numpy::ndarray::{Array2, Array3};
use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use crate::model::{Ending, SapSom};
use crate::params::{CheckedParams, Params};
use crate::planner::continuous::{ContinuousKind, DEFAULT_ILQR_ITERATIONS, GoalModel};
use crate::planner::explorer::DEFAULT_SUPPORT;
use crate::planner::tracking::TrackingKind;
use crate::planner::{
    DEFAULT_ACTION_COST, DEFAULT_LQR_DISCOUNT, DEFAULT_MPC_HORIZON, DEFAULT_MPC_SAMPLES,
};
use crate::readout::{
    DEFAULT_READOUT_RIDGE, Readout, ReadoutStats, STATISTICS, input_statistic_shapes,
    statistic_shapes,
};
use crate::transitions::Transitions;

use super::continuous_planner::PyContinuousPlanner;
use super::control_result::PyControlResult;
use super::convert::{
    self, Bounds, ControlArgs, Count, action_rows, floats, index, indices, linearisation_dict,
    matrix, reals, rows, shape_text, usizes, vector,
};
use super::episode_stats::PyEpisodeStats;
use super::errors::{to_py, value_err};
use super::explorer::PyExplorer;
use super::goal::PyGoal;
use super::plan::PyPlan;
use super::planner::PyPlanner;
use super::planner_spec::{PyPlannerSpec, spec_of};
use super::tracker::PyTracker;
use super::trajectory::PyTrajectory;

/// The readout statistics `stats` as arrays of `shapes` by name
/// ([`STATISTICS`]); empty for a model that does not learn them.
fn stats_dict<'py>(
    py: Python<'py>,
    stats: Option<&ReadoutStats>,
    shapes: [Vec<usize>; 5],
) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let Some(stats) = stats else {
        return Ok(out);
    };
    for ((name, shape), values) in STATISTICS.into_iter().zip(shapes).zip(stats.to_arrays()) {
        out.set_item(name, PyArray1::from_slice(py, values).reshape(shape)?)?;
    }
    Ok(out)
}

fn readout(name: &str) -> PyResult<Readout> {
    Readout::from_name(name).map_err(to_py)
}

/// A planner named `name` of two kinds: `local` takes neither option, the
/// other (`search`) takes both, each defaulting (`what` names the planner
/// in the errors).
fn local_or_search<K>(
    name: &str,
    what: &str,
    (local, local_kind): (&str, K),
    search: &str,
    (first, first_value, first_default): (&str, Option<Count>, usize),
    (second, second_value, second_default): (&str, Option<Count>, usize),
    make: impl FnOnce(usize, usize) -> K,
) -> PyResult<K> {
    if name == local {
        if first_value.is_some() || second_value.is_some() {
            return Err(value_err(format!(
                "the {local} {what} takes no {first} and no {second}"
            )));
        }
        return Ok(local_kind);
    }
    if name != search {
        return Err(value_err(format!(
            "a {what} must be {local:?} or {search:?}, got {name:?}"
        )));
    }
    let count = |value: Option<Count>, label: &str, default: usize| {
        value
            .map(|v| v.usize(label))
            .transpose()
            .map(|v| v.unwrap_or(default))
    };
    Ok(make(
        count(first_value, first, first_default)?,
        count(second_value, second, second_default)?,
    ))
}

/// The tracker named `name` (`"lqr"`, `"mpc"`); only the search takes a
/// horizon (default [`DEFAULT_MPC_HORIZON`]), samples (default
/// [`DEFAULT_MPC_SAMPLES`]) and a tail (default 0).
fn tracking_kind(
    name: &str,
    horizon: Option<Count>,
    samples: Option<Count>,
    tail: Option<Count>,
) -> PyResult<TrackingKind> {
    let kind = local_or_search(
        name,
        "tracker",
        ("lqr", TrackingKind::Lqr),
        "mpc",
        ("horizon", horizon, DEFAULT_MPC_HORIZON),
        ("samples", samples, DEFAULT_MPC_SAMPLES),
        |horizon, samples| TrackingKind::Mpc {
            horizon,
            samples,
            tail: 0,
        },
    )?;
    match (kind, tail) {
        (_, None) => Ok(kind),
        (TrackingKind::Lqr, Some(_)) => Err(value_err("the lqr tracker takes no tail".into())),
        (
            TrackingKind::Mpc {
                horizon, samples, ..
            },
            Some(tail),
        ) => Ok(TrackingKind::Mpc {
            horizon,
            samples,
            tail: tail.usize("tail")?,
        }),
    }
}

/// The continuous planner named `name` (`"lqr"`, `"ilqr"`); only iLQR takes
/// a horizon (default [`DEFAULT_MPC_HORIZON`]) and iterations (default
/// [`DEFAULT_ILQR_ITERATIONS`]).
fn continuous_kind(
    name: &str,
    horizon: Option<Count>,
    iterations: Option<Count>,
) -> PyResult<ContinuousKind> {
    local_or_search(
        name,
        "continuous planner",
        ("lqr", ContinuousKind::Lqr),
        "ilqr",
        ("horizon", horizon, DEFAULT_MPC_HORIZON),
        ("iterations", iterations, DEFAULT_ILQR_ITERATIONS),
        |horizon, iterations| ContinuousKind::Ilqr {
            horizon,
            iterations,
        },
    )
}

/// A state-action-prediction self-organizing map, shared by threads: calls
/// that learn take the model's write lock, the others its read lock, so
/// readers run side by side and a writer waits for them (and they for it).
/// Every wait happens with the GIL released, so a thread waiting for the
/// model never holds up the one that has it.
#[pyclass(name = "SapSom", module = "sapsom_rs._core", frozen)]
pub(super) struct PySapSom {
    /// The model's parameters, fixed for its life (read without the lock).
    params: CheckedParams,
    model: RwLock<SapSom>,
}

impl PySapSom {
    fn wrap(model: SapSom) -> Self {
        Self {
            params: model.params().clone(),
            model: RwLock::new(model),
        }
    }

    /// The model to read: at once where no writer has it, otherwise once the
    /// writer is done (waiting with the GIL released).
    fn read(&self, py: Python<'_>) -> RwLockReadGuard<'_, SapSom> {
        loop {
            match self.model.try_read() {
                Ok(guard) => return guard,
                Err(TryLockError::Poisoned(poisoned)) => return poisoned.into_inner(),
                Err(TryLockError::WouldBlock) => py.detach(|| {
                    drop(self.model.read());
                }),
            }
        }
    }

    /// The model to change: at once where no call has it, otherwise once the
    /// calls that have it are done (waiting with the GIL released).
    fn write(&self, py: Python<'_>) -> RwLockWriteGuard<'_, SapSom> {
        loop {
            match self.model.try_write() {
                Ok(guard) => return guard,
                Err(TryLockError::Poisoned(poisoned)) => return poisoned.into_inner(),
                Err(TryLockError::WouldBlock) => py.detach(|| {
                    drop(self.model.write());
                }),
            }
        }
    }
}

/// How an episode ended, from gymnasium's `terminated`.
fn ending(terminated: bool) -> Ending {
    if terminated {
        Ending::Terminated
    } else {
        Ending::Truncated
    }
}

#[pymethods]
impl PySapSom {
    #[new]
    #[pyo3(
        signature = (
            *, rows = Count::of(16), cols = Count::of(16), dim = Count::of(4),
            n_actions = Count::of(2), seed = Count::of(0), sigma0 = None, sigma_min = 1.0,
            som_learning_rate = 0.05, transition_learning_rate = 0.05, support_threshold = 1e-6,
            recognition_weights = None, readout_ridge = DEFAULT_READOUT_RIDGE,
            learn_readouts = true, learn_termination = false, action_values = None
        ),
        text_signature = "(*, rows=16, cols=16, dim=4, n_actions=2, seed=0, sigma0=None, \
                          sigma_min=1.0, som_learning_rate=0.05, \
                          transition_learning_rate=0.05, support_threshold=1e-6, \
                          recognition_weights=None, readout_ridge=0.001, \
                          learn_readouts=True, learn_termination=False, action_values=None)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn new(
        rows: Count,
        cols: Count,
        dim: Count,
        n_actions: Count,
        seed: Count,
        sigma0: Option<f64>,
        sigma_min: f64,
        som_learning_rate: f64,
        transition_learning_rate: f64,
        support_threshold: f64,
        recognition_weights: Option<&Bound<'_, PyAny>>,
        readout_ridge: f64,
        learn_readouts: bool,
        learn_termination: bool,
        action_values: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let action_values = action_values
            .map(|obj| action_rows(obj, "action_values").map(|(values, _)| values))
            .transpose()?;
        let recognition_weights = match recognition_weights {
            None => None,
            Some(obj) => {
                let (values, shape) = reals(obj, "recognition_weights")?;
                if shape.len() != 1 {
                    return Err(value_err(format!(
                        "recognition_weights must be a 1-d array, got shape {}",
                        shape_text(&shape)
                    )));
                }
                Some(values)
            }
        };
        let params = Params {
            rows: rows.usize("rows")?,
            cols: cols.usize("cols")?,
            dim: dim.usize("dim")?,
            n_actions: n_actions.usize("n_actions")?,
            seed: seed.get("seed")?,
            sigma0,
            sigma_min,
            som_learning_rate,
            transition_learning_rate,
            support_threshold,
            recognition_weights,
            readout_ridge,
            learn_readouts,
            learn_termination,
            action_values,
        }
        .check()
        .map_err(to_py)?;
        Ok(Self::wrap(SapSom::new(&params)))
    }

    #[getter]
    fn rows(&self) -> usize {
        self.params.rows()
    }
    #[getter]
    fn cols(&self) -> usize {
        self.params.cols()
    }
    #[getter]
    fn dim(&self) -> usize {
        self.params.dim()
    }
    #[getter]
    fn n_actions(&self) -> usize {
        self.params.n_actions()
    }
    #[getter]
    fn n_units(&self) -> usize {
        self.params.n_units()
    }
    #[getter]
    fn seed(&self) -> u64 {
        self.params.seed()
    }
    #[getter]
    fn sigma0(&self) -> f64 {
        self.params.sigma0()
    }
    #[getter]
    fn sigma_min(&self) -> f64 {
        self.params.sigma_min()
    }
    #[getter]
    fn som_learning_rate(&self) -> f64 {
        self.params.som_learning_rate()
    }
    #[getter]
    fn transition_learning_rate(&self) -> f64 {
        self.params.transition_learning_rate()
    }
    #[getter]
    fn support_threshold(&self) -> f64 {
        self.params.support_threshold()
    }
    #[getter]
    fn recognition_weights<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        let model_guard = self.read(py);
        model_guard
            .params()
            .recognition_weights()
            .map(|w| PyArray1::from_slice(py, w))
    }
    #[getter]
    fn readout_ridge(&self) -> f64 {
        self.params.readout_ridge()
    }
    #[getter]
    fn learn_readouts(&self) -> bool {
        self.params.learn_readouts()
    }
    #[getter]
    fn learn_termination(&self) -> bool {
        self.params.learn_termination()
    }
    #[getter]
    fn action_values<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        let m = self.params.action_inputs();
        self.params
            .action_values()
            .map(|v| {
                let rows = PyArray1::from_slice(py, v).reshape([v.len() / m, m])?;
                Ok(rows)
            })
            .transpose()
    }
    #[getter]
    fn ends<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f32>>> {
        let model_guard = self.read(py);
        model_guard
            .ends()
            .map(|e| PyArray1::from_slice(py, e.tau()))
    }
    #[getter]
    fn readout_stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = &self.params;
        let (k, n, d) = (p.n_actions(), p.n_units(), p.dim());
        let model_guard = self.read(py);
        stats_dict(py, model_guard.readout_stats(), statistic_shapes(k, n, d))
    }
    #[getter]
    fn action_readout_stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (n, d) = (self.params.n_units(), self.params.dim());
        let model_guard = self.read(py);
        let stats = model_guard.action_readout_stats();
        let inputs = stats.map_or(d, ReadoutStats::inputs);
        stats_dict(py, stats, input_statistic_shapes(1, n, d, inputs))
    }
    #[pyo3(signature = (state, *, readout = "local_linear"))]
    fn linearise<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
        readout: &str,
    ) -> PyResult<Bound<'py, PyDict>> {
        let readout = self::readout(readout)?;
        let u = vector(state, "state", self.params.dim())?;
        let model_guard = self.read(py);
        let model = model_guard.linearise(&u, readout).map_err(to_py)?;
        linearisation_dict(py, &model)
    }
    #[pyo3(signature = (state, *, readout = "local_linear"))]
    fn linearise_input<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
        readout: &str,
    ) -> PyResult<Bound<'py, PyDict>> {
        let readout = self::readout(readout)?;
        let u = vector(state, "state", self.params.dim())?;
        let model_guard = self.read(py);
        let model = model_guard.linearise_input(&u, readout).map_err(to_py)?;
        let out = linearisation_dict(py, &model)?;
        for key in ["a", "b", "c"] {
            let stacked = out.get_item(key)?.expect("set by linearisation_dict");
            out.set_item(key, stacked.get_item(0)?)?;
        }
        out.set_item("known", model.known(0))?;
        Ok(out)
    }
    fn local_maps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = &self.params;
        let (k, n, d) = (p.n_actions(), p.n_units(), p.dim());
        let model_guard = self.read(py);
        let maps = model_guard.local_maps().map_err(to_py)?;
        let cells = || (0..k).flat_map(|a| (0..n).map(move |s| (a, s)));
        let known: Vec<bool> = cells().map(|(a, s)| maps.known(a, s)).collect();
        let gather = |part: fn(&crate::readout::LocalMaps, usize, usize) -> &[f32]| -> Vec<f32> {
            cells()
                .flat_map(|(a, s)| part(maps, a, s).to_vec())
                .collect()
        };
        let out = PyDict::new(py);
        out.set_item("known", PyArray1::from_vec(py, known).reshape([k, n])?)?;
        out.set_item(
            "anchor",
            PyArray1::from_vec(py, gather(crate::readout::LocalMaps::anchor)).reshape([k, n, d])?,
        )?;
        out.set_item(
            "offset",
            PyArray1::from_vec(py, gather(crate::readout::LocalMaps::offset)).reshape([k, n, d])?,
        )?;
        out.set_item(
            "jacobian",
            PyArray1::from_vec(py, gather(crate::readout::LocalMaps::jacobian))
                .reshape([k, n, d, d])?,
        )?;
        Ok(out)
    }
    #[getter]
    fn episodes_pretrained(&self, py: Python<'_>) -> u64 {
        let model_guard = self.read(py);
        model_guard.counters().episodes_pretrained
    }
    #[getter]
    fn episodes_trained(&self, py: Python<'_>) -> u64 {
        let model_guard = self.read(py);
        model_guard.counters().episodes_trained
    }
    #[getter]
    fn steps_trained(&self, py: Python<'_>) -> u64 {
        let model_guard = self.read(py);
        model_guard.counters().steps_trained
    }
    #[getter]
    fn transitions_trained(&self, py: Python<'_>) -> u64 {
        let model_guard = self.read(py);
        model_guard.counters().transitions_trained
    }
    #[getter]
    fn episode_open(&self, py: Python<'_>) -> bool {
        let model_guard = self.read(py);
        model_guard.episode_open()
    }

    #[getter]
    fn get_codebook<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        let d = self.params.dim();
        let mut values = vec![0.0; self.params.n_units() * d];
        let model_guard = self.read(py);
        for (j, row) in values.chunks_exact_mut(d).enumerate() {
            model_guard.som().unit_into(j, row);
        }
        matrix(py, values, d)
    }

    #[setter]
    fn set_codebook(&self, py: Python<'_>, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let (n, d) = (self.params.n_units(), self.params.dim());
        let (values, shape) = floats(value, "codebook")?;
        if shape != [n, d] {
            return Err(value_err(format!(
                "codebook must have shape ({n}, {d}), got {}",
                shape_text(&shape)
            )));
        }
        let mut model_guard = self.write(py);
        model_guard
            .set_codebook(DMatrix::from_row_slice(n, d, &values))
            .map_err(to_py)
    }

    #[getter]
    fn get_transitions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f32>> {
        let (k, n) = (self.params.n_actions(), self.params.n_units());
        let model_guard = self.read(py);
        let model = &*model_guard;
        let values = py.detach(|| model.transitions().to_row_major());
        Array3::from_shape_vec((k, n, n), values)
            .expect("k n n values")
            .into_pyarray(py)
    }

    #[setter]
    fn set_transitions(&self, py: Python<'_>, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let (k, n) = (self.params.n_actions(), self.params.n_units());
        let (values, shape) = floats(value, "transitions")?;
        if shape != [k, n, n] {
            return Err(value_err(format!(
                "transitions must have shape ({k}, {n}, {n}), got {}",
                shape_text(&shape)
            )));
        }
        let transitions = Transitions::from_row_major(&values, k, n).map_err(to_py)?;
        let mut model_guard = self.write(py);
        model_guard.set_transitions(transitions).map_err(to_py)
    }

    // -- learning -----------------------------------------------------------

    #[pyo3(signature = (states, *, sigma, eta))]
    fn pretrain_episode(
        &self,
        py: Python<'_>,
        states: &Bound<'_, PyAny>,
        sigma: f64,
        eta: f64,
    ) -> PyResult<PyEpisodeStats> {
        let states = rows(states, "states", self.params.dim())?;
        let mut model_guard = self.write(py);
        let model = &mut *model_guard;
        py.detach(|| model.pretrain_episode(&states, sigma, eta))
            .map(PyEpisodeStats)
            .map_err(to_py)
    }

    #[pyo3(signature = (states, actions, *, learn_transitions = true, terminated = false))]
    fn train_episode(
        &self,
        py: Python<'_>,
        states: &Bound<'_, PyAny>,
        actions: &Bound<'_, PyAny>,
        learn_transitions: bool,
        terminated: bool,
    ) -> PyResult<PyEpisodeStats> {
        let states = rows(states, "states", self.params.dim())?;
        let actions = indices(actions, "actions")?;
        let mut model_guard = self.write(py);
        let model = &mut *model_guard;
        let ending = ending(terminated);
        py.detach(|| model.train_episode_to(&states, &actions, learn_transitions, ending))
            .map(PyEpisodeStats)
            .map_err(to_py)
    }

    #[pyo3(signature = (state, *, learn_transitions = true))]
    fn begin_episode(
        &self,
        py: Python<'_>,
        state: &Bound<'_, PyAny>,
        learn_transitions: bool,
    ) -> PyResult<()> {
        let u = vector(state, "state", self.params.dim())?;
        let mut model_guard = self.write(py);
        model_guard
            .begin_episode(&u, learn_transitions)
            .map_err(to_py)
    }

    #[pyo3(signature = (action, next_state, *, action_input = None))]
    fn observe(
        &self,
        py: Python<'_>,
        action: &Bound<'_, PyAny>,
        next_state: &Bound<'_, PyAny>,
        action_input: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let action = index(action, "action")?;
        let u = vector(next_state, "next_state", self.params.dim())?;
        let input = action_input
            .map(|obj| action_rows(obj, "action_input").map(|(values, _)| values))
            .transpose()?;
        let mut model_guard = self.write(py);
        model_guard
            .observe_input(action, input.as_deref(), &u)
            .map_err(to_py)
    }

    #[pyo3(signature = (*, terminated = false))]
    fn end_episode(&self, py: Python<'_>, terminated: bool) -> PyResult<PyEpisodeStats> {
        let mut model_guard = self.write(py);
        model_guard
            .end_episode_as(ending(terminated))
            .map(PyEpisodeStats)
            .map_err(to_py)
    }

    // -- inspection -----------------------------------------------------------

    fn winner(&self, py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<usize> {
        let u = vector(state, "state", self.params.dim())?;
        let model_guard = self.read(py);
        model_guard.winner(&u).map_err(to_py)
    }

    fn winners<'py>(
        &self,
        py: Python<'py>,
        states: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let states = rows(states, "states", self.params.dim())?;
        let model_guard = self.read(py);
        let model = &*model_guard;
        let units = py.detach(|| model.winners(&states)).map_err(to_py)?;
        Ok(usizes(py, &units))
    }

    fn novelty<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let u = vector(state, "state", self.params.dim())?;
        let model_guard = self.read(py);
        let novelty = model_guard.novelty(&u).map_err(to_py)?;
        Ok(PyArray1::from_vec(py, novelty))
    }

    fn curious_action(&self, py: Python<'_>, state: &Bound<'_, PyAny>) -> PyResult<usize> {
        let u = vector(state, "state", self.params.dim())?;
        let model_guard = self.read(py);
        model_guard.curious_action(&u).map_err(to_py)
    }

    fn recognition_density<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let u = vector(state, "state", self.params.dim())?;
        let model_guard = self.read(py);
        let rec = model_guard.recognise(&u).map_err(to_py)?;
        Ok(PyArray1::from_slice(py, rec.density()))
    }

    fn quantization_error(&self, py: Python<'_>, states: &Bound<'_, PyAny>) -> PyResult<f64> {
        let states = rows(states, "states", self.params.dim())?;
        let model_guard = self.read(py);
        let som = model_guard.som();
        py.detach(|| som.quantization_error(&states)).map_err(to_py)
    }

    fn topographic_error(&self, py: Python<'_>, states: &Bound<'_, PyAny>) -> PyResult<f64> {
        let states = rows(states, "states", self.params.dim())?;
        let model_guard = self.read(py);
        let som = model_guard.som();
        py.detach(|| som.topographic_error(&states)).map_err(to_py)
    }

    fn distance_map<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        let model_guard = self.read(py);
        matrix(py, model_guard.som().distance_map(), self.params.cols())
    }

    fn next_units<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        let (k, n) = (self.params.n_actions(), self.params.n_units());
        let model_guard = self.read(py);
        let table = model_guard.next_units();
        let values: Vec<i64> = (0..k)
            .flat_map(|a| (0..n).map(move |s| (a, s)))
            .map(|(a, s)| {
                if table.known(a, s) {
                    table.next(a, s) as i64
                } else {
                    -1
                }
            })
            .collect();
        Array2::from_shape_vec((k, n), values)
            .expect("k n entries")
            .into_pyarray(py)
    }

    // -- prediction -------------------------------------------------------------

    #[pyo3(signature = (state, actions, *, readout = "mode"))]
    fn predict<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
        actions: &Bound<'py, PyAny>,
        readout: &str,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let readout = self::readout(readout)?;
        let u = vector(state, "state", self.params.dim())?;
        let actions = indices(actions, "actions")?;
        let model_guard = self.read(py);
        let model = &*model_guard;
        let states = py
            .detach(|| model.predict(&u, &actions, readout))
            .map_err(to_py)?;
        Ok(matrix(py, states, self.params.dim()))
    }

    #[pyo3(signature = (state, inputs, *, readout = "local_linear"))]
    fn predict_inputs<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
        inputs: &Bound<'py, PyAny>,
        readout: &str,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let readout = self::readout(readout)?;
        let u = vector(state, "state", self.params.dim())?;
        let (inputs, m) = action_rows(inputs, "inputs")?;
        if m != self.params.action_inputs() {
            return Err(value_err(format!(
                "inputs must have rows of the model's {} action components, got {m}",
                self.params.action_inputs()
            )));
        }
        let model_guard = self.read(py);
        let model = &*model_guard;
        let states = py
            .detach(|| model.predict_inputs(&u, &inputs, readout))
            .map_err(to_py)?;
        Ok(matrix(py, states, self.params.dim()))
    }

    #[pyo3(
        signature = (trajectory, *, planner = "lqr", continuous = false, horizon = None, samples = None, tail = None, discount = None, action_cost = None, readout = "local_linear", bounds = None),
        text_signature = "(self, trajectory, *, planner='lqr', continuous=False, horizon=None, samples=None, tail=None, discount=None, action_cost=None, readout='local_linear', bounds=None)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn tracker(
        &self,
        py: Python<'_>,
        trajectory: &Bound<'_, PyTrajectory>,
        planner: &str,
        continuous: bool,
        horizon: Option<Count>,
        samples: Option<Count>,
        tail: Option<Count>,
        discount: Option<f64>,
        action_cost: Option<f64>,
        readout: &str,
        bounds: Bounds<'_>,
    ) -> PyResult<PyTracker> {
        let kind = tracking_kind(planner, horizon, samples, tail)?;
        let readout = self::readout(readout)?;
        let trajectory = trajectory.get().0.clone();
        let discount = discount.unwrap_or(DEFAULT_LQR_DISCOUNT);
        let action_cost = action_cost.unwrap_or(DEFAULT_ACTION_COST);
        let bounds = convert::bounds(bounds)?;
        let bounds = bounds.as_ref().map(|(l, h)| (&l[..], &h[..]));
        let model_guard = self.read(py);
        let model = &*model_guard;
        py.detach(|| {
            model.tracker(
                trajectory,
                kind,
                continuous,
                discount,
                action_cost,
                readout,
                bounds,
            )
        })
        .map(PyTracker)
        .map_err(to_py)
    }

    #[pyo3(
        signature = (goal, *, planner = "lqr", horizon = None, iterations = None, discount = None, action_cost = None, readout = "local_linear", bounds = None, pool = None),
        text_signature = "(self, goal, *, planner='lqr', horizon=None, iterations=None, discount=None, action_cost=None, readout='local_linear', bounds=None, pool=None)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn continuous_planner(
        &self,
        py: Python<'_>,
        goal: &Bound<'_, PyGoal>,
        planner: &str,
        horizon: Option<Count>,
        iterations: Option<Count>,
        discount: Option<f64>,
        action_cost: Option<f64>,
        readout: &str,
        bounds: Bounds<'_>,
        pool: Option<f64>,
    ) -> PyResult<PyContinuousPlanner> {
        let kind = continuous_kind(planner, horizon, iterations)?;
        let goal_model = match pool {
            None => GoalModel::Unit,
            Some(share) => GoalModel::AtRest { share },
        };
        let readout = self::readout(readout)?;
        let goal = goal.get().0.clone();
        let discount = discount.unwrap_or(DEFAULT_LQR_DISCOUNT);
        let action_cost = action_cost.unwrap_or(DEFAULT_ACTION_COST);
        let bounds = convert::bounds(bounds)?;
        let model_guard = self.read(py);
        let model = &*model_guard;
        let planner = py
            .detach(|| {
                model.continuous_planner(&goal, goal_model, kind, discount, action_cost, readout)
            })
            .map_err(to_py)?;
        match bounds {
            Some((low, high)) => planner.with_bounds(&low, &high).map_err(to_py),
            None => Ok(planner),
        }
        .map(PyContinuousPlanner)
    }

    #[allow(clippy::type_complexity)]
    fn predict_units<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<bool>>)> {
        let u = vector(state, "state", self.params.dim())?;
        let actions = indices(actions, "actions")?;
        let model_guard = self.read(py);
        let model = &*model_guard;
        let (units, known) = py
            .detach(|| model.predict_units(&u, &actions))
            .map_err(to_py)?;
        Ok((usizes(py, &units), PyArray1::from_vec(py, known)))
    }

    // -- planning -----------------------------------------------------------------

    #[pyo3(
        signature = (goal, planner = None, **options),
        text_signature = "(self, goal, planner='search', **options)"
    )]
    fn planner(
        &self,
        py: Python<'_>,
        goal: &Bound<'_, PyGoal>,
        planner: Option<&Bound<'_, PyAny>>,
        options: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<PyPlanner> {
        let spec = spec_of(py, planner, options)?;
        let model_guard = self.read(py);
        let (model, goal) = (&*model_guard, &goal.get().0);
        if let Some(kept) = model.current_planner(goal, spec) {
            return Ok(PyPlanner(kept));
        }
        // Compiling walks the whole table (value iteration: many times).
        py.detach(|| model.planner_with(goal, spec))
            .map(PyPlanner)
            .map_err(to_py)
    }

    #[pyo3(
        signature = (spec, *, support = DEFAULT_SUPPORT),
        text_signature = "(self, spec, *, support=10.0)"
    )]
    fn explorer(
        &self,
        py: Python<'_>,
        spec: &Bound<'_, PyPlannerSpec>,
        support: f64,
    ) -> PyResult<PyExplorer> {
        let (model_guard, spec) = (self.read(py), spec.get().0);
        let model = &*model_guard;
        // Synthesising the chain steps every unit's points.
        py.detach(|| model.explorer(spec, support))
            .map(PyExplorer)
            .map_err(to_py)
    }

    #[pyo3(
        signature = (state, goal, planner = None, **options),
        text_signature = "(self, state, goal, planner='search', **options)"
    )]
    fn act(
        &self,
        py: Python<'_>,
        state: &Bound<'_, PyAny>,
        goal: &Bound<'_, PyGoal>,
        planner: Option<&Bound<'_, PyAny>>,
        options: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<usize> {
        let u = vector(state, "state", self.params.dim())?;
        let compiled = self.planner(py, goal, planner, options)?;
        compiled.0.act(&u).map_err(to_py)
    }

    #[pyo3(
        signature = (states, goal, planner = None, **options),
        text_signature = "(self, states, goal, planner='search', **options)"
    )]
    fn act_batch<'py>(
        &self,
        py: Python<'py>,
        states: &Bound<'py, PyAny>,
        goal: &Bound<'py, PyGoal>,
        planner: Option<&Bound<'py, PyAny>>,
        options: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let states = rows(states, "states", self.params.dim())?;
        let compiled = self.planner(py, goal, planner, options)?;
        let planner = &compiled.0;
        let actions = py.detach(|| planner.act_batch(&states)).map_err(to_py)?;
        Ok(usizes(py, &actions))
    }

    #[pyo3(
        signature = (state, goal, planner = None, *, steps = None, **options),
        text_signature = "(self, state, goal, planner='search', *, steps=None, **options)"
    )]
    fn plan(
        &self,
        py: Python<'_>,
        state: &Bound<'_, PyAny>,
        goal: &Bound<'_, PyGoal>,
        planner: Option<&Bound<'_, PyAny>>,
        steps: Option<Count>,
        options: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<PyPlan> {
        let compiled = self.planner(py, goal, planner, options)?;
        compiled.plan(state, steps)
    }

    #[pyo3(
        signature = (goal, seeds, planner = None, *, max_steps = Count::of(200), initial_states = None, **options),
        text_signature = "(self, goal, seeds, planner='search', *, max_steps=200, initial_states=None, **options)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn control_cartpole(
        &self,
        py: Python<'_>,
        goal: &Bound<'_, PyGoal>,
        seeds: &Bound<'_, PyAny>,
        planner: Option<&Bound<'_, PyAny>>,
        max_steps: Count,
        initial_states: Option<&Bound<'_, PyAny>>,
        options: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<PyControlResult> {
        let spec = spec_of(py, planner, options)?;
        let args = ControlArgs::new(seeds, max_steps, initial_states)?;
        let model_guard = self.read(py);
        let (model, goal) = (&*model_guard, &goal.get().0);
        let run = py
            .detach(|| {
                model.control_cartpole(
                    goal,
                    &args.seeds,
                    args.starts(),
                    spec.kind,
                    spec.readout,
                    args.max_steps,
                )
            })
            .map_err(to_py)?;
        Ok(PyControlResult::new(py, run))
    }

    #[pyo3(
        signature = (goal, seeds, planner = None, *, max_steps = Count::of(200), initial_states = None, **options),
        text_signature = "(self, goal, seeds, planner='search', *, max_steps=200, initial_states=None, **options)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn control_cartpole_online(
        &self,
        py: Python<'_>,
        goal: &Bound<'_, PyGoal>,
        seeds: &Bound<'_, PyAny>,
        planner: Option<&Bound<'_, PyAny>>,
        max_steps: Count,
        initial_states: Option<&Bound<'_, PyAny>>,
        options: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<PyControlResult> {
        let spec = spec_of(py, planner, options)?;
        let args = ControlArgs::new(seeds, max_steps, initial_states)?;
        let mut model_guard = self.write(py);
        let (model, goal) = (&mut *model_guard, &goal.get().0);
        let run = py
            .detach(|| {
                model.control_cartpole_online(
                    goal,
                    &args.seeds,
                    args.starts(),
                    spec.kind,
                    spec.readout,
                    args.max_steps,
                )
            })
            .map_err(to_py)?;
        Ok(PyControlResult::new(py, run))
    }

    // -- files ------------------------------------------------------------------

    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let model_guard = self.read(py);
        let model = &*model_guard;
        py.detach(|| model.save(&path)).map_err(to_py)
    }

    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        py.detach(|| SapSom::load(&path))
            .map(Self::wrap)
            .map_err(to_py)
    }

    fn to_bytes<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        let model_guard = self.read(py);
        let model = &*model_guard;
        let bytes = py.detach(|| model.to_bytes());
        PyBytes::new(py, &bytes)
    }

    /// Accepts bytes and any object with the buffer protocol (bytearray,
    /// memoryview, a uint8 numpy array), which `bytes(data)` copies.
    #[staticmethod]
    fn from_bytes(py: Python<'_>, data: &Bound<'_, PyAny>) -> PyResult<Self> {
        let data = match data.cast::<PyBytes>() {
            Ok(bytes) => bytes.clone(),
            Err(_) => py
                .get_type::<PyBytes>()
                .call1((data,))
                .map_err(|e| value_err(format!("data must be bytes or a buffer ({e})")))?
                .cast_into::<PyBytes>()?,
        };
        let data = data.as_bytes();
        py.detach(|| SapSom::from_bytes(data))
            .map(Self::wrap)
            .map_err(to_py)
    }

    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let from_bytes = py.get_type::<Self>().getattr("from_bytes")?;
        Ok((from_bytes, (slf.borrow().to_bytes(py),)))
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let model_guard = self.read(py);
        let (p, c) = (&self.params, model_guard.counters());
        format!(
            "SapSom(rows={}, cols={}, dim={}, n_actions={}, seed={}, episodes_pretrained={}, \
             episodes_trained={})",
            p.rows(),
            p.cols(),
            p.dim(),
            p.n_actions(),
            p.seed(),
            c.episodes_pretrained,
            c.episodes_trained
        )
    }
}
