//! The binding's exceptions, and the core's errors mapped onto them (and onto
//! Python's own `OSError` for file errors).

use pyo3::create_exception;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;

use crate::error::Error;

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
create_exception!(
    sapsom_rs._core,
    PolicyFileError,
    PyOSError,
    "A policy artifact (file or byte string) is damaged, not a policy artifact, or of a newer version."
);

pub(super) fn to_py(error: Error) -> PyErr {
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

pub(super) fn value_err(message: String) -> PyErr {
    SapSomError::new_err(message)
}
