//! `PlannerSpec`: a planner, its parameters and its readout as one value,
//! parsed and checked once; every planning verb of `SapSom` takes one, or
//! the same keywords.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::planner::{ChainKind, PlannerOptions, PlannerSpec, Terminal};
use crate::readout::Readout;

use super::convert::Count;
use super::errors::{to_py, value_err};

/// A planner with its parameters and the readout it plans on, checked.
#[pyclass(name = "PlannerSpec", module = "sapsom_rs._core", frozen, eq)]
#[derive(Clone, PartialEq)]
pub(super) struct PyPlannerSpec(pub(super) PlannerSpec);

#[pymethods]
impl PyPlannerSpec {
    #[new]
    #[pyo3(
        signature = (planner = "search", *, horizon = None, discount = None, action_cost = None, samples = None, terminal = None, readout = None, chain = None, hold = None, max_hold = None, blend = None, seed = None, local = None, neighbours = None, step_cost = None, action_input = None),
        text_signature = "(planner='search', *, horizon=None, discount=None, action_cost=None, samples=None, terminal=None, readout=None, chain=None, hold=None, max_hold=None, blend=None, seed=None, local=None, neighbours=None, step_cost=None, action_input=None)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn new(
        planner: &str,
        horizon: Option<Count>,
        discount: Option<f64>,
        action_cost: Option<f64>,
        samples: Option<Count>,
        terminal: Option<&str>,
        readout: Option<&str>,
        chain: Option<&str>,
        hold: Option<Count>,
        max_hold: Option<Count>,
        blend: Option<f64>,
        seed: Option<Count>,
        local: Option<&str>,
        neighbours: Option<Count>,
        step_cost: Option<f64>,
        action_input: Option<bool>,
    ) -> PyResult<Self> {
        let count = |c: Option<Count>, name: &str| c.map(|c| c.usize(name)).transpose();
        let local = match local {
            None => false,
            Some("lqr") => true,
            Some(other) => {
                return Err(value_err(format!(
                    "local must be \"lqr\" or None, got {other:?}"
                )));
            }
        };
        let options = PlannerOptions {
            horizon: count(horizon, "horizon")?,
            discount,
            action_cost,
            samples: count(samples, "samples")?,
            terminal: terminal
                .map(Terminal::from_name)
                .transpose()
                .map_err(to_py)?,
            chain: chain.map(ChainKind::from_name).transpose().map_err(to_py)?,
            hold: count(hold, "hold")?,
            max_hold: count(max_hold, "max_hold")?,
            blend,
            seed: seed.map(|s| s.get("seed")).transpose()?,
            local,
            neighbours: count(neighbours, "neighbours")?,
            step_cost,
            action_input,
        };
        let readout = readout.map(Readout::from_name).transpose().map_err(to_py)?;
        PlannerSpec::from_name(planner, options, readout)
            .map(Self)
            .map_err(to_py)
    }

    #[getter]
    fn planner(&self) -> &'static str {
        self.0.kind.name()
    }
    #[getter]
    fn readout(&self) -> &'static str {
        self.0.readout.name()
    }
    #[getter]
    fn horizon(&self) -> Option<usize> {
        self.0.kind.horizon()
    }
    #[getter]
    fn discount(&self) -> Option<f64> {
        self.0.kind.discount()
    }
    #[getter]
    fn action_cost(&self) -> Option<f64> {
        self.0.kind.action_cost()
    }
    #[getter]
    fn samples(&self) -> Option<usize> {
        self.0.kind.samples()
    }
    #[getter]
    fn terminal(&self) -> Option<&'static str> {
        self.0.kind.terminal().map(Terminal::name)
    }
    #[getter]
    fn chain(&self) -> Option<&'static str> {
        self.0.kind.chain().map(|c| c.name())
    }
    #[getter]
    fn hold(&self) -> Option<usize> {
        self.synthesis().map(|s| s.hold)
    }
    #[getter]
    fn max_hold(&self) -> Option<usize> {
        self.synthesis().map(|s| s.max_hold)
    }
    #[getter]
    fn blend(&self) -> Option<f64> {
        self.synthesis().and_then(|s| s.blend)
    }
    #[getter]
    fn seed(&self) -> Option<u64> {
        self.synthesis().map(|s| s.seed)
    }
    #[getter]
    fn local(&self) -> Option<&'static str> {
        self.0.kind.local().map(|_| "lqr")
    }
    #[getter]
    fn neighbours(&self) -> Option<usize> {
        self.0.kind.neighbours()
    }
    #[getter]
    fn step_cost(&self) -> Option<f64> {
        self.0.kind.step_cost()
    }
    #[getter]
    fn action_input(&self) -> Option<bool> {
        self.synthesis().map(|s| s.action_input)
    }

    /// The keywords that build this spec again (those that apply to it).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        fn put<'py, T: IntoPyObject<'py>>(
            out: &Bound<'py, PyDict>,
            key: &str,
            value: Option<T>,
        ) -> PyResult<()> {
            match value {
                Some(value) => out.set_item(key, value),
                None => Ok(()),
            }
        }
        let out = PyDict::new(py);
        let kind = &self.0.kind;
        out.set_item("planner", self.planner())?;
        put(&out, "horizon", kind.horizon())?;
        put(&out, "discount", kind.discount())?;
        put(&out, "action_cost", kind.action_cost())?;
        put(&out, "samples", kind.samples())?;
        put(&out, "terminal", self.terminal())?;
        out.set_item("readout", self.readout())?;
        put(&out, "chain", self.chain())?;
        put(&out, "hold", self.hold())?;
        put(&out, "max_hold", self.max_hold())?;
        put(&out, "blend", self.blend())?;
        put(&out, "seed", self.seed())?;
        put(&out, "local", self.local())?;
        put(&out, "neighbours", self.neighbours())?;
        put(&out, "step_cost", self.step_cost())?;
        put(&out, "action_input", self.action_input())?;
        Ok(out)
    }

    fn __getnewargs_ex__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        Ok((PyTuple::empty(py), self.to_dict(py)?))
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let dict = self.to_dict(py)?;
        let parts: Vec<String> = dict
            .iter()
            .map(|(k, v)| Ok(format!("{}={}", k, v.repr()?)))
            .collect::<PyResult<_>>()?;
        Ok(format!("PlannerSpec({})", parts.join(", ")))
    }
}

impl PyPlannerSpec {
    fn synthesis(&self) -> Option<&crate::planner::Synthesis> {
        self.0.kind.chain().and_then(|c| c.synthesis())
    }
}

/// The spec a planning verb was given: `planner` a [`PyPlannerSpec`] (and no
/// keywords), or a planner's name (None: the paper's search) with the
/// keywords of `PlannerSpec(...)`, which checks them.
pub(super) fn spec_of(
    py: Python<'_>,
    planner: Option<&Bound<'_, PyAny>>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<PlannerSpec> {
    let keywords = options.filter(|o| !o.is_empty());
    if let Some(spec) = planner.and_then(|p| p.cast::<PyPlannerSpec>().ok()) {
        if let Some(keywords) = keywords {
            return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                "a PlannerSpec carries its options: give it alone, not with {}",
                keywords.keys().repr()?
            )));
        }
        return Ok(spec.get().0);
    }
    let name = match planner {
        None => Some("search".to_owned()),
        Some(p) => p.extract::<String>().ok(),
    };
    if let Some(name) = name {
        return from_keywords(&name, keywords).map(|spec| spec.0);
    }
    // Neither a name nor a spec: the constructor says what it takes.
    let spec = py
        .get_type::<PyPlannerSpec>()
        .call((planner,), keywords)?
        .cast_into::<PyPlannerSpec>()?;
    Ok(spec.get().0)
}

/// `PlannerSpec(name, **keywords)` read in Rust, without a call through
/// Python (a decision asked with keywords parses them on every call).
fn from_keywords(name: &str, keywords: Option<&Bound<'_, PyDict>>) -> PyResult<PyPlannerSpec> {
    let (mut horizon, mut samples, mut hold, mut max_hold, mut seed, mut neighbours) =
        (None, None, None, None, None, None);
    let (mut discount, mut action_cost, mut blend, mut step_cost) = (None, None, None, None);
    let (mut terminal, mut readout, mut chain, mut local) = (None, None, None, None);
    let mut action_input = None;
    for (key, value) in keywords.into_iter().flat_map(|k| k.iter()) {
        let key = key.extract::<String>()?;
        match key.as_str() {
            "horizon" => horizon = value.extract::<Option<Count>>()?,
            "samples" => samples = value.extract::<Option<Count>>()?,
            "hold" => hold = value.extract::<Option<Count>>()?,
            "max_hold" => max_hold = value.extract::<Option<Count>>()?,
            "seed" => seed = value.extract::<Option<Count>>()?,
            "neighbours" => neighbours = value.extract::<Option<Count>>()?,
            "discount" => discount = value.extract::<Option<f64>>()?,
            "action_cost" => action_cost = value.extract::<Option<f64>>()?,
            "blend" => blend = value.extract::<Option<f64>>()?,
            "step_cost" => step_cost = value.extract::<Option<f64>>()?,
            "terminal" => terminal = value.extract::<Option<String>>()?,
            "readout" => readout = value.extract::<Option<String>>()?,
            "chain" => chain = value.extract::<Option<String>>()?,
            "local" => local = value.extract::<Option<String>>()?,
            "action_input" => action_input = value.extract::<Option<bool>>()?,
            other => {
                return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                    "PlannerSpec() got an unexpected keyword argument '{other}'"
                )));
            }
        }
    }
    PyPlannerSpec::new(
        name,
        horizon,
        discount,
        action_cost,
        samples,
        terminal.as_deref(),
        readout.as_deref(),
        chain.as_deref(),
        hold,
        max_hold,
        blend,
        seed,
        local.as_deref(),
        neighbours,
        step_cost,
        action_input,
    )
}
