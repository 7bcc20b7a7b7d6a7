//! `Policy`: a policy artifact read by the no_std crate's own code
//! (`sapsom_infer::Policy`), so that an artifact can be tested from Python
//! before it is flashed.

use std::path::PathBuf;

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use sapsom_infer::{Error as ArtifactError, Kind, OwnedPolicy};

use super::convert::vector;
use super::errors::{PolicyFileError, to_py, value_err};
use crate::error::Error;

/// A policy artifact, checked once, deciding as the embedded code does.
#[pyclass(name = "Policy", module = "sapsom_rs._core", frozen)]
pub(super) struct PyPolicy(OwnedPolicy);

impl PyPolicy {
    fn read(bytes: &[u8], origin: &str) -> PyResult<Self> {
        OwnedPolicy::from_bytes(bytes)
            .map(Self)
            .map_err(|e| PolicyFileError::new_err(format!("{origin}: {e}")))
    }
}

fn decision_err(e: ArtifactError) -> PyErr {
    value_err(e.to_string())
}

#[pymethods]
impl PyPolicy {
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let bytes = py.detach(|| std::fs::read(&path)).map_err(|source| {
            to_py(Error::Io {
                path: path.clone(),
                source,
            })
        })?;
        Self::read(&bytes, &path.display().to_string())
    }

    #[staticmethod]
    fn from_bytes(data: &Bound<'_, PyBytes>) -> PyResult<Self> {
        Self::read(data.as_bytes(), "policy bytes")
    }

    #[getter]
    fn kind(&self) -> &'static str {
        self.0.policy().kind().name()
    }
    #[getter]
    fn planner(&self) -> String {
        self.0.policy().planner().to_owned()
    }
    #[getter]
    fn dim(&self) -> usize {
        self.0.policy().dim()
    }
    #[getter]
    fn n_units(&self) -> usize {
        self.0.policy().n_units()
    }
    #[getter]
    fn n_actions(&self) -> usize {
        self.0.policy().n_actions()
    }

    /// The action for `state`: an int for the discrete kinds, a float32
    /// array of the action's components for `continuous_lqr`.
    fn decide<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let policy = self.0.policy();
        let u = vector(state, "state", policy.dim())?;
        if policy.kind() == Kind::ContinuousLqr {
            let mut out = vec![0.0f32; policy.n_actions()];
            policy
                .decide_continuous(&u, &mut out)
                .map_err(decision_err)?;
            Ok(PyArray1::from_vec(py, out).into_any())
        } else {
            let action = policy.decide(&u).map_err(decision_err)?;
            Ok(action.into_pyobject(py)?.into_any())
        }
    }

    fn __repr__(&self) -> String {
        let policy = self.0.policy();
        format!(
            "Policy(kind={:?}, planner={:?}, dim={}, n_units={}, n_actions={})",
            policy.kind().name(),
            policy.planner(),
            policy.dim(),
            policy.n_units(),
            policy.n_actions()
        )
    }
}
