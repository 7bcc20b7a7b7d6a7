//! The Python binding, `sapsom_rs._core`: names, numpy in and out, errors to
//! exceptions, and the GIL released around every call that loops. No logic.

use std::path::PathBuf;
use std::sync::{Arc, RwLock, RwLockReadGuard, RwLockWriteGuard, TryLockError};

use nalgebra::DMatrix;
use numpy::ndarray::{Array2, Array3};
use numpy::prelude::*;
use numpy::{
    AllowTypeChange, PyArray1, PyArray2, PyArray3, PyArrayDyn, PyArrayLikeDyn, PyUntypedArray,
};
use pyo3::create_exception;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use crate::cartpole::CartPole;
use crate::control::ControlRun;
use crate::error::Error;
use crate::linear::Linearisation;
use crate::model::{Ending, EpisodeStats, SapSom};
use crate::params::{CheckedParams, Params};
use crate::planner::{
    AtEnd, Goal, MAX_HORIZON, Plan, Planner, PlannerKind, PlannerOptions, Terminal,
};
use crate::readout::{DEFAULT_READOUT_RIDGE, Readout, STATISTICS, statistic_shapes};
use crate::schedule::Schedule;
use crate::transitions::Transitions;

create_exception!(
    sapsom_rs._core,
    SapSomError,
    PyValueError,
    "A value handed to sapsom_rs is invalid (shape, range, NaN, ...)."
);
create_exception!(
    sapsom_rs._core,
    ModelFileError,
    PyOSError,
    "A model file (or byte string) is not a valid sapsom_rs model."
);

fn to_py(error: Error) -> PyErr {
    match error {
        Error::Value(message) => SapSomError::new_err(message),
        Error::Format(message) => ModelFileError::new_err(message),
        Error::Io { path, source } => {
            let path = path.display().to_string();
            match source.raw_os_error() {
                // OSError(errno, strerror, filename) picks the matching subclass and
                // reads like Python's own: "[Errno 2] No such file or directory: 'x'".
                Some(errno) => {
                    let text = source.to_string();
                    let strerror = text.split(" (os error").next().unwrap_or(&text).to_string();
                    PyOSError::new_err((errno, strerror, path))
                }
                None => PyOSError::new_err(format!("{path}: {source}")),
            }
        }
    }
}

fn value_err(message: String) -> PyErr {
    SapSomError::new_err(message)
}

// -- numpy in -----------------------------------------------------------------

/// `numpy.asarray(obj)`, as an array of any dtype.
fn asarray<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    what: &str,
) -> PyResult<Bound<'py, PyUntypedArray>> {
    let array = obj
        .py()
        .import("numpy")?
        .call_method1("asarray", (obj,))
        .map_err(|e| value_err(format!("{name} must be an array of {what} ({e})")))?;
    Ok(array.cast_into::<PyUntypedArray>()?)
}

/// `numpy.asarray(obj)`, refused unless its dtype kind is one of `kinds`
/// (b: bool, i: signed, u: unsigned, f: float); `what` names them.
fn numeric_array<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    kinds: &[u8],
    what: &str,
) -> PyResult<Bound<'py, PyUntypedArray>> {
    let array = asarray(obj, name, what)?;
    let dtype = array.dtype();
    if array.len() > 0 && !kinds.contains(&dtype.kind()) {
        return Err(value_err(format!(
            "{name} must be an array of {what}, got shape {} of dtype {dtype}",
            shape_text(array.shape())
        )));
    }
    Ok(array)
}

/// Any real array-like (bools, integers, floats; not complex numbers,
/// strings or objects) as f64 values in C order, and its shape.
fn reals(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let array = numeric_array(obj, name, b"biuf", "real numbers")?;
    let array: PyArrayLikeDyn<'_, f64, AllowTypeChange> = array
        .extract()
        .map_err(|e| value_err(format!("{name} must be an array of real numbers ({e})")))?;
    let view = array.as_array();
    Ok((view.iter().copied().collect(), view.shape().to_vec()))
}

/// Any real array-like as f32 values and its shape; float32 arrays are read
/// without a conversion, other dtypes must fit the float32 range.
fn floats(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<f32>, Vec<usize>)> {
    if let Ok(array) = obj.cast::<PyArrayDyn<f32>>() {
        let array = array.readonly();
        let shape = array.shape().to_vec();
        // A C-contiguous array is one copy; any other layout is walked in C order.
        let values = match array.as_slice() {
            Ok(slice) if array.is_c_contiguous() => slice.to_vec(),
            _ => array.as_array().iter().copied().collect(),
        };
        return Ok((values, shape));
    }
    let (values, shape) = reals(obj, name)?;
    if let Some(i) = values
        .iter()
        .position(|v| v.is_finite() && v.abs() > f64::from(f32::MAX))
    {
        return Err(value_err(format!(
            "{name} entry {i} = {} is beyond the float32 range the model stores",
            values[i]
        )));
    }
    Ok((values.into_iter().map(|v| v as f32).collect(), shape))
}

fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// A 1-d array of `dim` numbers.
fn vector(obj: &Bound<'_, PyAny>, name: &str, dim: usize) -> PyResult<Vec<f32>> {
    let (values, shape) = floats(obj, name)?;
    if shape != [dim] {
        return Err(value_err(format!(
            "{name} must be a 1-d array of {dim} numbers, got shape {}",
            shape_text(&shape)
        )));
    }
    Ok(values)
}

/// A 2-d array of rows of `dim` numbers (at least one row).
fn rows(obj: &Bound<'_, PyAny>, name: &str, dim: usize) -> PyResult<Vec<f32>> {
    let (values, shape) = floats(obj, name)?;
    match shape.as_slice() {
        [n, d] if *n >= 1 && *d == dim => Ok(values),
        _ => Err(value_err(format!(
            "{name} must be a 2-d array of shape (n >= 1, {dim}), got shape {}",
            shape_text(&shape)
        ))),
    }
}

/// A 1-d array of nonnegative integers (integer or bool dtype; an empty
/// sequence of any dtype).
fn indices(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<usize>> {
    let array = asarray(obj, name, "integers")?;
    if array.ndim() != 1 {
        return Err(value_err(format!(
            "{name} must be a 1-d array of integers, got shape {}",
            shape_text(array.shape())
        )));
    }
    if array.len() == 0 {
        return Ok(Vec::new());
    }
    let dtype = array.dtype();
    if !matches!(dtype.kind(), b'b' | b'i' | b'u') {
        return Err(value_err(format!(
            "{name} must be integers, got dtype {dtype}"
        )));
    }
    let negative =
        |i: usize, v: i64| value_err(format!("{name} must be >= 0, but entry {i} is {v}"));
    let too_large = |i: usize, v: u64| value_err(format!("{name} entry {i} = {v} is too large"));
    if dtype.kind() == b'u' {
        let ints = array.call_method1("astype", ("uint64",))?;
        let ints = ints.cast::<PyArray1<u64>>()?.readonly();
        let view = ints.as_array();
        view.iter()
            .enumerate()
            .map(|(i, &v)| usize::try_from(v).map_err(|_| too_large(i, v)))
            .collect()
    } else {
        let ints = array.call_method1("astype", ("int64",))?;
        let ints = ints.cast::<PyArray1<i64>>()?.readonly();
        let view = ints.as_array();
        view.iter()
            .enumerate()
            .map(|(i, &v)| usize::try_from(v).map_err(|_| negative(i, v)))
            .collect()
    }
}

/// One nonnegative integer (a Python or numpy integer, not a float).
fn index(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<usize> {
    obj.extract::<Count>()?.usize(name)
}

/// Why an integer argument was refused, with the value as Python shows it.
#[derive(Clone, Debug)]
enum BadCount {
    NotAnInteger(String),
    Negative(String),
    TooLarge(String),
}

/// A Python integer argument, kept as given so that a bad one (negative,
/// too large, not an integer) is refused by [`Count::get`] with a
/// `SapSomError` that names the argument, instead of pyo3's `OverflowError`.
#[derive(Clone, Debug)]
struct Count(Result<u64, BadCount>);

impl Count {
    fn of(value: u64) -> Self {
        Self(Ok(value))
    }

    fn get(&self, name: &str) -> PyResult<u64> {
        self.0.clone().map_err(|bad| match bad {
            BadCount::NotAnInteger(got) => {
                value_err(format!("{name} must be an integer, got {got}"))
            }
            BadCount::Negative(got) => value_err(format!("{name} must be >= 0, got {got}")),
            BadCount::TooLarge(got) => {
                value_err(format!("{name} must be at most {}, got {got}", u64::MAX))
            }
        })
    }

    fn usize(&self, name: &str) -> PyResult<usize> {
        let value = self.get(name)?;
        usize::try_from(value).map_err(|_| value_err(format!("{name} is too large: {value}")))
    }
}

impl<'a, 'py> FromPyObject<'a, 'py> for Count {
    type Error = PyErr;

    fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        if let Ok(value) = obj.extract::<u64>() {
            return Ok(Self(Ok(value)));
        }
        let shown = obj
            .repr()
            .map_or_else(|_| "?".to_string(), |r| r.to_string());
        // operator.index accepts exactly the integers (Python's and numpy's).
        let index = obj.py().import("operator")?.call_method1("index", (&*obj,));
        Ok(Self(Err(match index {
            Err(_) => BadCount::NotAnInteger(shown),
            Ok(i) if i.lt(0)? => BadCount::Negative(shown),
            Ok(_) => BadCount::TooLarge(shown),
        })))
    }
}

fn readout(name: &str) -> PyResult<Readout> {
    Readout::from_name(name).map_err(to_py)
}

/// The planner named `name` with the parameters given, and the readout it
/// plans on: `readout`, or by default the mode walk for the table planners
/// and the local linear readout for LQR and MPC.
fn planning(
    name: &str,
    horizon: Option<Count>,
    discount: Option<f64>,
    action_cost: Option<f64>,
    samples: Option<Count>,
    terminal: Option<&str>,
    readout: Option<&str>,
) -> PyResult<(PlannerKind, Readout)> {
    let options = PlannerOptions {
        horizon: horizon.map(|h| h.usize("horizon")).transpose()?,
        discount,
        action_cost,
        samples: samples.map(|s| s.usize("samples")).transpose()?,
        terminal: terminal
            .map(Terminal::from_name)
            .transpose()
            .map_err(to_py)?,
    };
    let kind = PlannerKind::from_name(name, options).map_err(to_py)?;
    let readout = match readout {
        Some(name) => self::readout(name)?,
        None if kind.is_model_based() => Readout::LocalLinear,
        None => Readout::Mode,
    };
    Ok((kind, readout))
}

/// `initial_states` of a CartPole control call: one row of 4 per seed.
fn cartpole_starts(
    obj: Option<&Bound<'_, PyAny>>,
    seeds: usize,
) -> PyResult<Option<Vec<[f64; 4]>>> {
    let Some(obj) = obj else {
        return Ok(None);
    };
    let (values, shape) = reals(obj, "initial_states")?;
    if shape != [seeds, 4] {
        return Err(value_err(format!(
            "initial_states must have shape ({seeds}, 4), one row per seed, got {}",
            shape_text(&shape)
        )));
    }
    Ok(Some(
        values
            .chunks_exact(4)
            .map(|r| [r[0], r[1], r[2], r[3]])
            .collect(),
    ))
}

fn seed_list(obj: &Bound<'_, PyAny>) -> PyResult<Vec<u64>> {
    Ok(indices(obj, "seeds")?
        .into_iter()
        .map(|s| s as u64)
        .collect())
}

/// The episode arguments every CartPole control call takes, converted and checked.
struct ControlArgs {
    seeds: Vec<u64>,
    starts: Option<Vec<[f64; 4]>>,
    max_steps: usize,
}

impl ControlArgs {
    fn new(
        seeds: &Bound<'_, PyAny>,
        max_steps: Count,
        initial_states: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let max_steps = max_steps.usize("max_steps")?;
        let seeds = seed_list(seeds)?;
        let starts = cartpole_starts(initial_states, seeds.len())?;
        Ok(Self {
            seeds,
            starts,
            max_steps,
        })
    }

    fn starts(&self) -> Option<&[[f64; 4]]> {
        self.starts.as_deref()
    }
}

// -- numpy out ----------------------------------------------------------------

fn matrix<'py>(py: Python<'py>, values: Vec<f32>, cols: usize) -> Bound<'py, PyArray2<f32>> {
    let rows = values.len() / cols.max(1);
    Array2::from_shape_vec((rows, cols), values)
        .expect("rows * cols values")
        .into_pyarray(py)
}

fn usizes<'py>(py: Python<'py>, values: &[usize]) -> Bound<'py, PyArray1<i64>> {
    PyArray1::from_iter(py, values.iter().map(|&v| v as i64))
}

// -- classes ------------------------------------------------------------------

/// Statistics of one training episode.
#[pyclass(name = "EpisodeStats", module = "sapsom_rs._core", frozen)]
struct PyEpisodeStats(EpisodeStats);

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

/// A target state and a precision vector.
#[pyclass(name = "Goal", module = "sapsom_rs._core", frozen)]
struct PyGoal(Goal);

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

/// The best action sequence of a search and what it predicts.
#[pyclass(name = "Plan", module = "sapsom_rs._core", frozen)]
struct PyPlan {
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
    fn new(planner: &Planner, plan: Plan) -> Self {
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

/// `{"a": (K, D, D), "c": (K, D), "known": (K,)}` of a linearisation.
fn linearisation_dict<'py>(py: Python<'py>, model: &Linearisation) -> PyResult<Bound<'py, PyDict>> {
    let (k, d) = (model.n_actions(), model.dim());
    let a: Vec<f64> = (0..k).flat_map(|a| model.a(a).to_vec()).collect();
    let c: Vec<f64> = (0..k).flat_map(|a| model.c(a).to_vec()).collect();
    let known: Vec<bool> = (0..k).map(|a| model.known(a)).collect();
    let out = PyDict::new(py);
    out.set_item("a", PyArray1::from_vec(py, a).reshape([k, d, d])?)?;
    out.set_item("c", PyArray1::from_vec(py, c).reshape([k, d])?)?;
    out.set_item("known", PyArray1::from_vec(py, known))?;
    Ok(out)
}

/// A goal compiled for one planner: its tables, and the verbs that read them.
#[pyclass(name = "Planner", module = "sapsom_rs._core", frozen)]
struct PyPlanner(Arc<Planner>);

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
    fn plan(&self, state: &Bound<'_, PyAny>, steps: Option<Count>) -> PyResult<PyPlan> {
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

/// Greedy-control episodes on the native CartPole.
#[pyclass(name = "ControlResult", module = "sapsom_rs._core", frozen)]
struct PyControlResult {
    steps: Py<PyArray1<i64>>,
    terminated: Py<PyArray1<bool>>,
    states: Py<PyArray3<f64>>,
    actions: Py<PyArray2<i64>>,
    episodes: usize,
}

impl PyControlResult {
    fn new(py: Python<'_>, run: ControlRun) -> Self {
        let n = run.steps.len();
        let m = run.max_steps;
        let states = Array3::from_shape_vec((n, m + 1, 4), run.states).expect("n (m+1) 4 states");
        let actions = Array2::from_shape_vec((n, m), run.actions).expect("n m actions");
        Self {
            steps: usizes(py, &run.steps).unbind(),
            terminated: PyArray1::from_vec(py, run.terminated).unbind(),
            states: states.into_pyarray(py).unbind(),
            actions: actions.into_pyarray(py).unbind(),
            episodes: n,
        }
    }
}

#[pymethods]
impl PyControlResult {
    #[getter]
    fn steps(&self, py: Python<'_>) -> Py<PyArray1<i64>> {
        self.steps.clone_ref(py)
    }
    #[getter]
    fn terminated(&self, py: Python<'_>) -> Py<PyArray1<bool>> {
        self.terminated.clone_ref(py)
    }
    #[getter]
    fn states(&self, py: Python<'_>) -> Py<PyArray3<f64>> {
        self.states.clone_ref(py)
    }
    #[getter]
    fn actions(&self, py: Python<'_>) -> Py<PyArray2<i64>> {
        self.actions.clone_ref(py)
    }
    fn __len__(&self) -> usize {
        self.episodes
    }
    fn __repr__(&self) -> String {
        format!("ControlResult(episodes={})", self.episodes)
    }
}

/// A state-action-prediction self-organizing map, shared by threads: calls
/// that learn take the model's write lock, the others its read lock, so
/// readers run side by side and a writer waits for them (and they for it).
/// Every wait happens with the GIL released, so a thread waiting for the
/// model never holds up the one that has it.
#[pyclass(name = "SapSom", module = "sapsom_rs._core", frozen)]
struct PySapSom {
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
            learn_readouts = true, learn_termination = false
        ),
        text_signature = "(*, rows=16, cols=16, dim=4, n_actions=2, seed=0, sigma0=None, \
                          sigma_min=1.0, som_learning_rate=0.05, \
                          transition_learning_rate=0.05, support_threshold=1e-6, \
                          recognition_weights=None, readout_ridge=0.001, \
                          learn_readouts=True, learn_termination=False)"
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
    ) -> PyResult<Self> {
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
            action_values: None,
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
        let (names, shapes) = (STATISTICS, statistic_shapes(k, n, d));
        let out = PyDict::new(py);
        let model_guard = self.read(py);
        let Some(stats) = model_guard.readout_stats() else {
            return Ok(out);
        };
        for ((name, shape), values) in names.into_iter().zip(shapes).zip(stats.to_arrays()) {
            out.set_item(name, PyArray1::from_slice(py, values).reshape(shape)?)?;
        }
        Ok(out)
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

    fn observe(
        &self,
        py: Python<'_>,
        action: &Bound<'_, PyAny>,
        next_state: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let action = index(action, "action")?;
        let u = vector(next_state, "next_state", self.params.dim())?;
        let mut model_guard = self.write(py);
        model_guard.observe(action, &u).map_err(to_py)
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
        signature = (goal, *, planner = "search", horizon = None, discount = None, action_cost = None, samples = None, terminal = None, readout = None),
        text_signature = "(self, goal, *, planner='search', horizon=None, discount=None, action_cost=None, samples=None, terminal=None, readout=None)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn planner(
        &self,
        py: Python<'_>,
        goal: &Bound<'_, PyGoal>,
        planner: &str,
        horizon: Option<Count>,
        discount: Option<f64>,
        action_cost: Option<f64>,
        samples: Option<Count>,
        terminal: Option<&str>,
        readout: Option<&str>,
    ) -> PyResult<PyPlanner> {
        let (kind, readout) = planning(
            planner,
            horizon,
            discount,
            action_cost,
            samples,
            terminal,
            readout,
        )?;
        let model_guard = self.read(py);
        let (model, goal) = (&*model_guard, &goal.get().0);
        // Compiling walks the whole table (value iteration: many times).
        py.detach(|| model.planner_for(goal, kind, readout))
            .map(PyPlanner)
            .map_err(to_py)
    }

    #[pyo3(
        signature = (state, goal, *, planner = "search", horizon = None, discount = None, action_cost = None, samples = None, terminal = None, readout = None),
        text_signature = "(self, state, goal, *, planner='search', horizon=None, discount=None, action_cost=None, samples=None, terminal=None, readout=None)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn act(
        &self,
        py: Python<'_>,
        state: &Bound<'_, PyAny>,
        goal: &Bound<'_, PyGoal>,
        planner: &str,
        horizon: Option<Count>,
        discount: Option<f64>,
        action_cost: Option<f64>,
        samples: Option<Count>,
        terminal: Option<&str>,
        readout: Option<&str>,
    ) -> PyResult<usize> {
        let u = vector(state, "state", self.params.dim())?;
        let compiled = self.planner(
            py,
            goal,
            planner,
            horizon,
            discount,
            action_cost,
            samples,
            terminal,
            readout,
        )?;
        compiled.0.act(&u).map_err(to_py)
    }

    #[pyo3(
        signature = (states, goal, *, planner = "search", horizon = None, discount = None, action_cost = None, samples = None, terminal = None, readout = None),
        text_signature = "(self, states, goal, *, planner='search', horizon=None, discount=None, action_cost=None, samples=None, terminal=None, readout=None)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn act_batch<'py>(
        &self,
        py: Python<'py>,
        states: &Bound<'py, PyAny>,
        goal: &Bound<'py, PyGoal>,
        planner: &str,
        horizon: Option<Count>,
        discount: Option<f64>,
        action_cost: Option<f64>,
        samples: Option<Count>,
        terminal: Option<&str>,
        readout: Option<&str>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let states = rows(states, "states", self.params.dim())?;
        let compiled = self.planner(
            py,
            goal,
            planner,
            horizon,
            discount,
            action_cost,
            samples,
            terminal,
            readout,
        )?;
        let planner = &compiled.0;
        let actions = py.detach(|| planner.act_batch(&states)).map_err(to_py)?;
        Ok(usizes(py, &actions))
    }

    #[pyo3(
        signature = (state, goal, *, planner = "search", horizon = None, discount = None, action_cost = None, samples = None, terminal = None, readout = None, steps = None),
        text_signature = "(self, state, goal, *, planner='search', horizon=None, discount=None, action_cost=None, samples=None, terminal=None, readout=None, steps=None)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn plan(
        &self,
        py: Python<'_>,
        state: &Bound<'_, PyAny>,
        goal: &Bound<'_, PyGoal>,
        planner: &str,
        horizon: Option<Count>,
        discount: Option<f64>,
        action_cost: Option<f64>,
        samples: Option<Count>,
        terminal: Option<&str>,
        readout: Option<&str>,
        steps: Option<Count>,
    ) -> PyResult<PyPlan> {
        let compiled = self.planner(
            py,
            goal,
            planner,
            horizon,
            discount,
            action_cost,
            samples,
            terminal,
            readout,
        )?;
        compiled.plan(state, steps)
    }

    #[pyo3(
        signature = (
            goal, seeds, *, planner = "search", horizon = None, discount = None, action_cost = None, samples = None, terminal = None, readout = None,
            max_steps = Count::of(200), initial_states = None
        ),
        text_signature = "(self, goal, seeds, *, planner='search', horizon=None, discount=None, action_cost=None, samples=None, terminal=None, readout=None, \
                          max_steps=200, initial_states=None)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn control_cartpole(
        &self,
        py: Python<'_>,
        goal: &Bound<'_, PyGoal>,
        seeds: &Bound<'_, PyAny>,
        planner: &str,
        horizon: Option<Count>,
        discount: Option<f64>,
        action_cost: Option<f64>,
        samples: Option<Count>,
        terminal: Option<&str>,
        readout: Option<&str>,
        max_steps: Count,
        initial_states: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyControlResult> {
        let (kind, readout) = planning(
            planner,
            horizon,
            discount,
            action_cost,
            samples,
            terminal,
            readout,
        )?;
        let args = ControlArgs::new(seeds, max_steps, initial_states)?;
        let model_guard = self.read(py);
        let (model, goal) = (&*model_guard, &goal.get().0);
        let run = py
            .detach(|| {
                model.control_cartpole(
                    goal,
                    &args.seeds,
                    args.starts(),
                    kind,
                    readout,
                    args.max_steps,
                )
            })
            .map_err(to_py)?;
        Ok(PyControlResult::new(py, run))
    }

    #[pyo3(
        signature = (
            goal, seeds, *, planner = "search", horizon = None, discount = None, action_cost = None, samples = None, terminal = None, readout = None,
            max_steps = Count::of(200), initial_states = None
        ),
        text_signature = "(self, goal, seeds, *, planner='search', horizon=None, discount=None, action_cost=None, samples=None, terminal=None, readout=None, \
                          max_steps=200, initial_states=None)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn control_cartpole_online(
        &self,
        py: Python<'_>,
        goal: &Bound<'_, PyGoal>,
        seeds: &Bound<'_, PyAny>,
        planner: &str,
        horizon: Option<Count>,
        discount: Option<f64>,
        action_cost: Option<f64>,
        samples: Option<Count>,
        terminal: Option<&str>,
        readout: Option<&str>,
        max_steps: Count,
        initial_states: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyControlResult> {
        let (kind, readout) = planning(
            planner,
            horizon,
            discount,
            action_cost,
            samples,
            terminal,
            readout,
        )?;
        let args = ControlArgs::new(seeds, max_steps, initial_states)?;
        let mut model_guard = self.write(py);
        let (model, goal) = (&mut *model_guard, &goal.get().0);
        let run = py
            .detach(|| {
                model.control_cartpole_online(
                    goal,
                    &args.seeds,
                    args.starts(),
                    kind,
                    readout,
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

/// Gymnasium-exact CartPole.
#[pyclass(name = "CartPole", module = "sapsom_rs._core")]
struct PyCartPole(CartPole);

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

/// `start * (end / start) ** (k / episodes)` for k = 0 .. episodes - 1.
#[pyfunction]
fn exponential_schedule<'py>(
    py: Python<'py>,
    start: f64,
    end: f64,
    episodes: Count,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let episodes = episodes.usize("episodes")?;
    let schedule = Schedule::exponential(start, end, episodes).map_err(to_py)?;
    Ok(PyArray1::from_vec(py, schedule.values(episodes)))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("MAX_HORIZON", MAX_HORIZON)?;
    m.add("SapSomError", py.get_type::<SapSomError>())?;
    m.add("ModelFileError", py.get_type::<ModelFileError>())?;
    m.add_class::<PySapSom>()?;
    m.add_class::<PyGoal>()?;
    m.add_class::<PyPlan>()?;
    m.add_class::<PyPlanner>()?;
    m.add_class::<PyEpisodeStats>()?;
    m.add_class::<PyControlResult>()?;
    m.add_class::<PyCartPole>()?;
    m.add_function(wrap_pyfunction!(exponential_schedule, m)?)?;
    Ok(())
}
