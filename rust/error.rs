//! The one error type of the crate.
//!
//! Every public entry point validates its input and answers with an [`Error`]
//! whose message names the offending value; nothing a caller passes reaches a
//! panic. The Python binding maps [`Error::Value`] to `SapSomError` (a
//! `ValueError`), [`Error::Io`] to the matching `OSError` subclass and
//! [`Error::Format`] to `ModelFileError` (an `OSError`).

use std::path::PathBuf;

/// Everything that can go wrong in sapsom_rs.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An argument has the wrong shape, range or value.
    #[error("{0}")]
    Value(String),
    /// A model file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
    /// Bytes that claim to be a model are not a valid sapsom_rs model.
    #[error("not a valid sapsom_rs model: {0}")]
    Format(String),
}

/// `Result` with the crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// Shorthand for an [`Error::Value`] built with `format!`.
macro_rules! value_error {
    ($($arg:tt)*) => {
        $crate::error::Error::Value(format!($($arg)*))
    };
}
pub(crate) use value_error;

/// Fails unless `values` has exactly `expected` entries, all finite.
pub(crate) fn check_vector(name: &str, values: &[f32], expected: usize) -> Result<()> {
    if values.len() != expected {
        return Err(value_error!(
            "{name} must have {expected} entries (the model's dim), got {}",
            values.len()
        ));
    }
    check_finite(name, values)
}

/// Fails unless every entry of `values` is finite, naming the first that is not.
pub(crate) fn check_finite(name: &str, values: &[f32]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(value_error!(
            "{name} must be finite, but entry {i} is {}",
            values[i]
        )),
    }
}

/// Splits `values` into rows of `dim` finite entries, refusing an empty or
/// ragged array.
pub(crate) fn check_rows<'a>(
    name: &str,
    values: &'a [f32],
    dim: usize,
) -> Result<std::slice::ChunksExact<'a, f32>> {
    if dim == 0 || values.is_empty() || !values.len().is_multiple_of(dim) {
        return Err(value_error!(
            "{name} must be a non-empty array of rows of {dim} entries, got {} values",
            values.len()
        ));
    }
    check_finite(name, values)?;
    Ok(values.chunks_exact(dim))
}
