//! The conversions the classes share: Python and numpy arguments in (checked,
//! refused with a `SapSomError` that names the argument) and numpy arrays out.

use numpy::ndarray::Array2;
use numpy::prelude::*;
use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArrayDyn, PyArrayLikeDyn, PyUntypedArray};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::linear::Linearisation;

use super::errors::value_err;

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
pub(super) fn reals(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let array = numeric_array(obj, name, b"biuf", "real numbers")?;
    let array: PyArrayLikeDyn<'_, f64, AllowTypeChange> = array
        .extract()
        .map_err(|e| value_err(format!("{name} must be an array of real numbers ({e})")))?;
    let view = array.as_array();
    Ok((view.iter().copied().collect(), view.shape().to_vec()))
}

/// A planner's `bounds=(low, high)` keyword as two real vectors (their
/// lengths are checked by the planner, against its action dimension).
pub(super) type Bounds<'py> = Option<(Bound<'py, PyAny>, Bound<'py, PyAny>)>;

/// [`Bounds`] read as real vectors: `None` where none was given.
pub(super) fn bounds(bounds: Bounds<'_>) -> PyResult<Option<(Vec<f64>, Vec<f64>)>> {
    bounds
        .map(|(low, high)| {
            Ok((
                reals(&low, "bounds' low")?.0,
                reals(&high, "bounds' high")?.0,
            ))
        })
        .transpose()
}

/// Any real array-like as f32 values and its shape; float32 arrays are read
/// without a conversion, other dtypes must fit the float32 range.
pub(super) fn floats(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<f32>, Vec<usize>)> {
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

pub(super) fn shape_text(shape: &[usize]) -> String {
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
pub(super) fn vector(obj: &Bound<'_, PyAny>, name: &str, dim: usize) -> PyResult<Vec<f32>> {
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
pub(super) fn rows(obj: &Bound<'_, PyAny>, name: &str, dim: usize) -> PyResult<Vec<f32>> {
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
pub(super) fn indices(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<usize>> {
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
pub(super) fn index(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<usize> {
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
pub(super) struct Count(Result<u64, BadCount>);

impl Count {
    pub(super) fn of(value: u64) -> Self {
        Self(Ok(value))
    }

    pub(super) fn get(&self, name: &str) -> PyResult<u64> {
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

    pub(super) fn usize(&self, name: &str) -> PyResult<usize> {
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
pub(super) struct ControlArgs {
    pub(super) seeds: Vec<u64>,
    starts: Option<Vec<[f64; 4]>>,
    pub(super) max_steps: usize,
}

impl ControlArgs {
    pub(super) fn new(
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

    pub(super) fn starts(&self) -> Option<&[[f64; 4]]> {
        self.starts.as_deref()
    }
}

// -- numpy out ----------------------------------------------------------------

pub(super) fn matrix<'py>(
    py: Python<'py>,
    values: Vec<f32>,
    cols: usize,
) -> Bound<'py, PyArray2<f32>> {
    let rows = values.len() / cols.max(1);
    Array2::from_shape_vec((rows, cols), values)
        .expect("rows * cols values")
        .into_pyarray(py)
}

pub(super) fn usizes<'py>(py: Python<'py>, values: &[usize]) -> Bound<'py, PyArray1<i64>> {
    PyArray1::from_iter(py, values.iter().map(|&v| v as i64))
}

/// `{"a": (K, D, D), "c": (K, D), "known": (K,)}` of a linearisation.
pub(super) fn linearisation_dict<'py>(
    py: Python<'py>,
    model: &Linearisation,
) -> PyResult<Bound<'py, PyDict>> {
    let (k, d) = (model.n_actions(), model.dim());
    let a: Vec<f64> = (0..k).flat_map(|a| model.a(a).to_vec()).collect();
    let c: Vec<f64> = (0..k).flat_map(|a| model.c(a).to_vec()).collect();
    let known: Vec<bool> = (0..k).map(|a| model.known(a)).collect();
    let out = PyDict::new(py);
    out.set_item("a", PyArray1::from_vec(py, a).reshape([k, d, d])?)?;
    out.set_item("c", PyArray1::from_vec(py, c).reshape([k, d])?)?;
    out.set_item("known", PyArray1::from_vec(py, known))?;
    if model.inputs() > 0 {
        let m = model.inputs();
        let b: Vec<f64> = (0..k).flat_map(|a| model.b(a).to_vec()).collect();
        out.set_item("b", PyArray1::from_vec(py, b).reshape([k, d, m])?)?;
    }
    Ok(out)
}

/// Action values or continuous actions: a 1-d array of `K` scalars (one
/// component each) or a 2-d array `(K, M)`, as flat values and `(K, M)`.
pub(super) fn action_rows(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<f64>, usize)> {
    let (values, shape) = reals(obj, name)?;
    match shape[..] {
        [_] => Ok((values, 1)),
        [_, m] => Ok((values, m)),
        _ => Err(value_err(format!(
            "{name} must be a 1-d array (one component each) or a 2-d array (rows, components), \
             got shape {}",
            shape_text(&shape)
        ))),
    }
}
