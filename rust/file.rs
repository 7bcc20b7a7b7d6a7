//! Model files: safetensors with metadata, written atomically.
//!
//! Two f32 tensors, `codebook` (N, D) and `transitions` (K, N, N) indexed
//! `[a, next, current]` (row-major, as the Python properties show them), and
//! string metadata: `format = "sapsom_rs"`, `format_version`, the grid, the
//! dimensions, every hyperparameter and the training counters. Loading checks
//! all of it (sizes against the metadata before any tensor is decoded, values
//! finite, parameters valid) and reads a file only as far as a valid model
//! of the declared dimensions reaches.
//!
//! Versions: 1 is the paper's model; 2 adds the metadata key
//! `recognition_weights` (D comma-separated numbers); 3 adds the continuous
//! readouts ([`crate::readout`]): the metadata key `readout_ridge` and five
//! f64 tensors, `readout_weight` (K, N), `readout_mean_state` and
//! `readout_mean_displacement` (K, N, D), `readout_state_scatter` and
//! `readout_cross_scatter` (K, N, D, D), and the key `learn_readouts`
//! (`true` or `false`; a model that does not learn them holds no readout
//! tensors); 4 adds where episodes end ([`crate::transitions::Ends`]): the
//! key `learn_termination` (`true` or `false`) and, when it is true, the f32
//! tensor `ends` (N); 5 adds the action values
//! ([`Params::action_values`](crate::Params::action_values)): the key
//! `action_inputs` (M), the f64 tensor `action_values` (K, M) and the
//! statistics of the readout on `(u, v)` (`P = D + M` inputs, one pooled
//! action): `action_readout_weight` (1, N), `action_readout_mean_state`
//! (1, N, P), `action_readout_mean_displacement` (1, N, D),
//! `action_readout_state_scatter` (1, N, P, P) and
//! `action_readout_cross_scatter` (1, N, D, P). A file is written with the
//! lowest version that holds the model, so a model that learned no readout
//! (and has the default ridge) still gives the bytes earlier readers load;
//! this library reads all five (an earlier file's model has learned no
//! readout, no ends and has no action values).
//!
//! Every file this library writes carries the metadata key `checksum`: 16
//! hex digits of the 64-bit FNV-1a hash ([`model_checksum`]) of the other
//! metadata (each key and value, in key order) and of the tensors' bytes. A
//! file whose checksum does not match is refused, naming the file and the
//! check; a file without the key (written before it existed) loads as
//! before. Readers that predate it ignore the key.

use std::collections::{BTreeMap, HashMap};
use std::fs;
use std::io::{ErrorKind, Read, Write};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::atomic::{AtomicU64, Ordering};

use nalgebra::DMatrix;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::model::{Counters, SapSom};
use crate::params::{CheckedParams, Params};
use crate::readout::{
    DEFAULT_READOUT_RIDGE, ReadoutStats, input_statistic_shapes, statistic_shapes,
};
use crate::som::Som;
use crate::transitions::{Ends, Transitions};

/// The `format` metadata value of every sapsom_rs model file.
pub const FORMAT: &str = "sapsom_rs";
/// The newest file format version this library writes and reads.
pub const FORMAT_VERSION: u32 = 5;

/// The readout tensors of a version-3 file: the statistics
/// [`crate::readout::STATISTICS`], in that order.
const READOUT_TENSORS: [&str; 5] = [
    "readout_weight",
    "readout_mean_state",
    "readout_mean_displacement",
    "readout_state_scatter",
    "readout_cross_scatter",
];
/// The tensors of the readout on `(u, v)` in a version-5 file, in
/// [`crate::readout::STATISTICS`] order.
const ACTION_READOUT_TENSORS: [&str; 5] = [
    "action_readout_weight",
    "action_readout_mean_state",
    "action_readout_mean_displacement",
    "action_readout_state_scatter",
    "action_readout_cross_scatter",
];
/// No model header is longer (ours take about 1 KiB).
const MAX_HEADER_BYTES: u64 = 1 << 20;

/// The metadata key of the checksum.
const CHECKSUM_KEY: &str = "checksum";

/// The 64-bit FNV-1a hash (`h = (h ^ b) * 1099511628211` from
/// `h = 14695981039346656037`) of `meta` (each key, a 0 byte, its value, a 0
/// byte, in key order, the checksum's own key left out) and then of `data`,
/// the tensors' bytes as the file stores them.
pub fn model_checksum<'a>(meta: impl IntoIterator<Item = (&'a str, &'a str)>, data: &[u8]) -> u64 {
    let mut pairs: Vec<_> = meta
        .into_iter()
        .filter(|(k, _)| *k != CHECKSUM_KEY)
        .collect();
    pairs.sort_unstable();
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let bytes = pairs
        .iter()
        .flat_map(|(k, v)| k.bytes().chain([0]).chain(v.bytes()).chain([0]))
        .chain(data.iter().copied());
    for b in bytes {
        h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
    }
    h
}

fn format_error(message: impl Into<String>) -> Error {
    Error::Format(message.into())
}

/// One tensor of a file: its name, dtype (`"F32"` or `"F64"`), shape and
/// little-endian bytes.
type TensorBytes<'a> = (&'a str, &'static str, Vec<usize>, Vec<u8>);

/// A safetensors file of the given tensors, in their order: an 8-byte
/// little-endian header length, the JSON header (sorted keys, padded with
/// spaces to a multiple of 8) and the data.
fn safetensors_bytes(tensors: &[TensorBytes<'_>], meta: &BTreeMap<&str, String>) -> Vec<u8> {
    let data: Vec<u8> = tensors.iter().flat_map(|t| t.3.iter().copied()).collect();
    let sum = model_checksum(meta.iter().map(|(k, v)| (*k, v.as_str())), &data);
    let mut meta = meta.clone();
    meta.insert(CHECKSUM_KEY, format!("{sum:016x}"));
    let mut header = serde_json::Map::new();
    header.insert("__metadata__".into(), serde_json::json!(meta));
    let mut offset = 0;
    for (name, dtype, shape, data) in tensors {
        let end = offset + data.len();
        let info =
            serde_json::json!({"dtype": dtype, "shape": shape, "data_offsets": [offset, end]});
        header.insert((*name).into(), info);
        offset = end;
    }
    let mut text = serde_json::Value::Object(header).to_string().into_bytes();
    text.resize(text.len().next_multiple_of(8), b' ');
    let mut bytes = Vec::with_capacity(8 + text.len() + offset);
    bytes.extend((text.len() as u64).to_le_bytes());
    bytes.extend(text);
    bytes.extend(data);
    bytes
}

fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn f64_bytes(values: &[f64]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// The bytes of tensor `name` after checking its dtype and shape.
fn tensor_data<'a>(
    view: &'a TensorView<'_>,
    name: &str,
    dtype: Dtype,
    shape: &[usize],
) -> Result<&'a [u8]> {
    if view.dtype() != dtype {
        return Err(format_error(format!(
            "tensor {name} must be {dtype:?}, got {:?}",
            view.dtype()
        )));
    }
    if view.shape() != shape {
        return Err(format_error(format!(
            "tensor {name} must have shape {shape:?}, got {:?}",
            view.shape()
        )));
    }
    Ok(view.data())
}

fn f32_values(view: &TensorView<'_>, name: &str, shape: &[usize]) -> Result<Vec<f32>> {
    let values: Vec<f32> = tensor_data(view, name, Dtype::F32, shape)?
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    finite(values, name)
}

fn f64_values(view: &TensorView<'_>, name: &str, shape: &[usize]) -> Result<Vec<f64>> {
    let values: Vec<f64> = tensor_data(view, name, Dtype::F64, shape)?
        .chunks_exact(8)
        .map(|b| f64::from_le_bytes(b.try_into().expect("chunks of 8 bytes")))
        .collect();
    finite(values, name)
}

/// `values`, unless one is not finite.
fn finite<T: Copy + Into<f64>>(values: Vec<T>, name: &str) -> Result<Vec<T>> {
    if let Some(i) = values.iter().position(|&v| !v.into().is_finite()) {
        return Err(format_error(format!(
            "tensor {name} holds a non-finite value at {i}"
        )));
    }
    Ok(values)
}

fn field<T: FromStr>(meta: &HashMap<String, String>, key: &str) -> Result<T> {
    let text = meta
        .get(key)
        .ok_or_else(|| format_error(format!("metadata lacks {key:?}")))?;
    text.parse()
        .map_err(|_| format_error(format!("metadata {key:?} = {text:?} is not valid")))
}

/// What a header's metadata declares, checked: the format, its version, and
/// parameters that describe a valid model.
struct Header {
    version: u32,
    /// Checked without the action values, which are a tensor.
    params: CheckedParams,
    /// `M`, the components of each action value (0: none).
    action_inputs: usize,
    counters: Counters,
}

fn header_params(meta: &HashMap<String, String>) -> Result<Header> {
    if meta.get("format").map(String::as_str) != Some(FORMAT) {
        return Err(format_error(format!(
            "metadata \"format\" is not {FORMAT:?}"
        )));
    }
    let version: u32 = field(meta, "format_version")?;
    if !(1..=FORMAT_VERSION).contains(&version) {
        return Err(format_error(format!(
            "format version {version}, but this library reads versions 1 to {FORMAT_VERSION}"
        )));
    }
    let recognition_weights = match (version, meta.get("recognition_weights")) {
        (_, None) => None,
        (1, Some(_)) => {
            return Err(format_error(
                "a version-1 file cannot hold \"recognition_weights\"",
            ));
        }
        (_, Some(text)) => Some(
            text.split(',')
                .map(|v| v.trim().parse::<f64>())
                .collect::<std::result::Result<Vec<_>, _>>()
                .map_err(|_| {
                    format_error(format!(
                        "metadata \"recognition_weights\" = {text:?} is not valid"
                    ))
                })?,
        ),
    };
    let readout_ridge = match (version, meta.contains_key("readout_ridge")) {
        (3.., true) => field(meta, "readout_ridge")?,
        (_, true) => {
            return Err(format_error(format!(
                "a version-{version} file cannot hold \"readout_ridge\""
            )));
        }
        (_, false) => DEFAULT_READOUT_RIDGE,
    };
    let learn_readouts = match (version, meta.get("learn_readouts").map(String::as_str)) {
        (_, None) => true,
        (3.., Some("true")) => true,
        (3.., Some("false")) => false,
        (3.., Some(other)) => {
            return Err(format_error(format!(
                "metadata \"learn_readouts\" = {other:?} is not true or false"
            )));
        }
        (_, Some(_)) => {
            return Err(format_error(format!(
                "a version-{version} file cannot hold \"learn_readouts\""
            )));
        }
    };
    let learn_termination = match (version, meta.get("learn_termination").map(String::as_str)) {
        (_, None) => false,
        (4.., Some("true")) => true,
        (4.., Some("false")) => false,
        (4.., Some(other)) => {
            return Err(format_error(format!(
                "metadata \"learn_termination\" = {other:?} is not true or false"
            )));
        }
        (_, Some(_)) => {
            return Err(format_error(format!(
                "a version-{version} file cannot hold \"learn_termination\""
            )));
        }
    };
    let action_inputs = match (version, meta.contains_key("action_inputs")) {
        (5.., true) => field(meta, "action_inputs")?,
        (_, true) => {
            return Err(format_error(format!(
                "a version-{version} file cannot hold \"action_inputs\""
            )));
        }
        (_, false) => 0,
    };
    if action_inputs > crate::params::MAX_DIM {
        return Err(format_error(format!(
            "metadata \"action_inputs\" = {action_inputs} is more than {}",
            crate::params::MAX_DIM
        )));
    }
    let params = Params {
        rows: field(meta, "rows")?,
        cols: field(meta, "cols")?,
        dim: field(meta, "dim")?,
        n_actions: field(meta, "n_actions")?,
        seed: field(meta, "seed")?,
        sigma0: Some(field(meta, "sigma0")?),
        sigma_min: field(meta, "sigma_min")?,
        som_learning_rate: field(meta, "som_learning_rate")?,
        transition_learning_rate: field(meta, "transition_learning_rate")?,
        support_threshold: field(meta, "support_threshold")?,
        recognition_weights,
        readout_ridge,
        learn_readouts,
        learn_termination,
        action_values: None,
    }
    .check()
    .map_err(|e| format_error(format!("invalid hyperparameters: {e}")))?;
    let counters = Counters {
        episodes_pretrained: field(meta, "episodes_pretrained")?,
        episodes_trained: field(meta, "episodes_trained")?,
        steps_trained: field(meta, "steps_trained")?,
        transitions_trained: field(meta, "transitions_trained")?,
    };
    Ok(Header {
        version,
        params,
        action_inputs,
        counters,
    })
}

/// Bytes of tensor data a file of this header holds.
fn data_bytes(header: &Header) -> u64 {
    let (version, params) = (header.version, &header.params);
    let (n, d, k) = (
        params.n_units() as u64,
        params.dim() as u64,
        params.n_actions() as u64,
    );
    let (m, p) = (
        header.action_inputs as u64,
        (header.action_inputs + params.dim()) as u64,
    );
    let actions = if m > 0 {
        8 * (k * m + n * (1 + p + d + p * p + d * p))
    } else {
        0
    };
    let model = 4 * (n * d + k * n * n);
    let readouts = if version >= 3 && params.learn_readouts() {
        8 * k * n * (1 + 2 * d + 2 * d * d)
    } else {
        0
    };
    let ends = if params.learn_termination() { 4 * n } else { 0 };
    model + readouts + ends + actions
}

/// Reads a model file without trusting it: a header of at most
/// [`MAX_HEADER_BYTES`], then exactly the data its dimensions need, then
/// nothing. Memory grows only with the bytes actually read, so a small file
/// whose header claims a huge model (or an endless one, like /dev/zero)
/// costs nothing.
fn read_model_bytes(path: &Path) -> Result<Vec<u8>> {
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let ends_inside = |what: &str| format_error(format!("the file ends inside {what}"));
    let mut file = fs::File::open(path).map_err(io)?;
    let mut length = [0u8; 8];
    file.read_exact(&mut length).map_err(|e| match e.kind() {
        ErrorKind::UnexpectedEof => ends_inside("the 8-byte header length"),
        _ => io(e),
    })?;
    let n = u64::from_le_bytes(length);
    if n > MAX_HEADER_BYTES {
        return Err(format_error(format!(
            "the header claims {n} bytes, more than a model header takes ({MAX_HEADER_BYTES})"
        )));
    }
    let mut bytes = length.to_vec();
    let header_end = 8 + n as usize;
    (&mut file).take(n).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() != header_end {
        return Err(ends_inside("the header"));
    }
    let header: serde_json::Value = serde_json::from_slice(&bytes[8..])
        .map_err(|e| format_error(format!("the header is not JSON ({e})")))?;
    let meta: HashMap<String, String> = header
        .get("__metadata__")
        .and_then(|m| serde_json::from_value(m.clone()).ok())
        .ok_or_else(|| format_error("the header has no metadata of strings"))?;
    let header = header_params(&meta)?;
    let data = data_bytes(&header);
    (&mut file).take(data).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 != header_end as u64 + data {
        return Err(ends_inside("the tensors"));
    }
    if file.read(&mut [0u8; 1]).map_err(io)? != 0 {
        return Err(format_error("bytes follow the tensors"));
    }
    Ok(bytes)
}

impl SapSom {
    /// The model as the bytes of a safetensors file. The same model always
    /// gives the same bytes (the header's keys are sorted).
    pub fn to_bytes(&self) -> Vec<u8> {
        let p = self.params();
        let c = self.counters();
        let (n, d, k) = (p.n_units(), p.dim(), p.n_actions());
        let mut codebook = Vec::with_capacity(n * d);
        let mut row = vec![0.0; d];
        for j in 0..n {
            self.som().unit_into(j, &mut row);
            codebook.extend_from_slice(&row);
        }
        let weights = p
            .recognition_weights()
            .map(|w| w.iter().map(f64::to_string).collect::<Vec<_>>().join(","));
        let ends = self.ends();
        // Versions 4 and 5 hold all of version 3 (their readers expect the
        // readouts' keys).
        let readouts = self.readout_stats().is_none_or(|r| !r.is_empty())
            || p.readout_ridge() != DEFAULT_READOUT_RIDGE
            || ends.is_some()
            || p.action_values().is_some();
        let version = if p.action_values().is_some() {
            5
        } else if ends.is_some() {
            4
        } else if readouts {
            3
        } else if weights.is_some() {
            2
        } else {
            1
        };
        let mut meta: BTreeMap<&str, String> = [
            ("format", FORMAT.to_string()),
            ("format_version", version.to_string()),
            ("library_version", env!("CARGO_PKG_VERSION").to_string()),
            ("rows", p.rows().to_string()),
            ("cols", p.cols().to_string()),
            ("dim", d.to_string()),
            ("n_actions", k.to_string()),
            ("seed", p.seed().to_string()),
            ("sigma0", p.sigma0().to_string()),
            ("sigma_min", p.sigma_min().to_string()),
            ("som_learning_rate", p.som_learning_rate().to_string()),
            (
                "transition_learning_rate",
                p.transition_learning_rate().to_string(),
            ),
            ("support_threshold", p.support_threshold().to_string()),
            ("episodes_pretrained", c.episodes_pretrained.to_string()),
            ("episodes_trained", c.episodes_trained.to_string()),
            ("steps_trained", c.steps_trained.to_string()),
            ("transitions_trained", c.transitions_trained.to_string()),
        ]
        .into_iter()
        .collect();
        if let Some(weights) = weights {
            meta.insert("recognition_weights", weights);
        }
        let mut tensors: Vec<TensorBytes<'_>> = vec![
            ("codebook", "F32", vec![n, d], f32_bytes(&codebook)),
            (
                "transitions",
                "F32",
                vec![k, n, n],
                f32_bytes(&self.transitions().to_row_major()),
            ),
        ];
        if readouts {
            meta.insert("readout_ridge", p.readout_ridge().to_string());
            meta.insert("learn_readouts", p.learn_readouts().to_string());
        }
        if let Some(ends) = ends {
            meta.insert("learn_termination", true.to_string());
            tensors.push(("ends", "F32", vec![n], f32_bytes(ends.tau())));
        }
        if let Some(stats) = self.readout_stats().filter(|_| readouts) {
            let shapes = statistic_shapes(k, n, d);
            for ((name, shape), values) in READOUT_TENSORS
                .into_iter()
                .zip(shapes)
                .zip(stats.to_arrays())
            {
                tensors.push((name, "F64", shape, f64_bytes(values)));
            }
        }
        if let (Some(values), Some(stats)) = (p.action_values(), self.action_readout_stats()) {
            let m = p.action_inputs();
            meta.insert("action_inputs", m.to_string());
            tensors.push(("action_values", "F64", vec![k, m], f64_bytes(values)));
            let shapes = input_statistic_shapes(1, n, d, d + m);
            for ((name, shape), values) in ACTION_READOUT_TENSORS
                .into_iter()
                .zip(shapes)
                .zip(stats.to_arrays())
            {
                tensors.push((name, "F64", shape, f64_bytes(values)));
            }
        }
        safetensors_bytes(&tensors, &meta)
    }

    /// A model from the bytes of a model file, checked throughout.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        let (header_len, header) = SafeTensors::read_metadata(bytes)
            .map_err(|e| format_error(format!("not a safetensors file ({e})")))?;
        let meta = header
            .metadata()
            .as_ref()
            .ok_or_else(|| format_error("the safetensors header has no metadata"))?;
        let Header {
            version,
            params,
            action_inputs,
            counters,
        } = header_params(meta)?;
        check_checksum(meta, &bytes[8 + header_len..])?;
        let tensors = SafeTensors::deserialize(bytes)
            .map_err(|e| format_error(format!("not a safetensors file ({e})")))?;
        let mut names = tensors.names();
        names.sort_unstable();
        let mut expected = vec!["codebook", "transitions"];
        let stored = version >= 3 && params.learn_readouts();
        if stored {
            expected.extend(READOUT_TENSORS);
        }
        if params.learn_termination() {
            expected.push("ends");
        }
        if action_inputs > 0 {
            expected.push("action_values");
            expected.extend(ACTION_READOUT_TENSORS);
        }
        expected.sort_unstable();
        if names != expected {
            return Err(format_error(format!(
                "a version-{version} file holds the tensors {expected:?}, got {names:?}"
            )));
        }
        let (n, d, k) = (params.n_units(), params.dim(), params.n_actions());
        let tensor = |name: &str| {
            tensors
                .tensor(name)
                .map_err(|e| format_error(format!("tensor {name}: {e}")))
        };
        let codebook = f32_values(&tensor("codebook")?, "codebook", &[n, d])?;
        let transitions = f32_values(&tensor("transitions")?, "transitions", &[k, n, n])?;
        let grid = Grid::new(params.rows(), params.cols());
        let som = Som::from_codebook(grid, DMatrix::from_row_slice(n, d, &codebook))
            .map_err(|e| format_error(e.to_string()))?
            .with_weights(params.som_weights());
        let transitions = Transitions::from_row_major(&transitions, k, n)
            .map_err(|e| format_error(e.to_string()))?;
        let readout = if stored {
            let arrays: Vec<Vec<f64>> = READOUT_TENSORS
                .into_iter()
                .zip(statistic_shapes(k, n, d))
                .map(|(name, shape)| f64_values(&tensor(name)?, name, &shape))
                .collect::<Result<_>>()?;
            let arrays: [Vec<f64>; 5] = arrays
                .try_into()
                .map_err(|_| format_error("five readout tensors"))?;
            Some(
                ReadoutStats::from_arrays(k, n, d, arrays)
                    .map_err(|e| format_error(e.to_string()))?,
            )
        } else {
            params.learn_readouts().then(|| ReadoutStats::new(k, n, d))
        };
        let ends = if params.learn_termination() {
            let tau = f32_values(&tensor("ends")?, "ends", &[n])?;
            Some(Ends::from_vec(tau).map_err(|e| format_error(e.to_string()))?)
        } else {
            None
        };
        let (params, action_readout) = if action_inputs > 0 {
            let m = action_inputs;
            let values = f64_values(&tensor("action_values")?, "action_values", &[k, m])?;
            let params = Params {
                action_values: Some(values),
                ..params.to_params()
            }
            .check()
            .map_err(|e| format_error(format!("invalid hyperparameters: {e}")))?;
            let arrays: Vec<Vec<f64>> = ACTION_READOUT_TENSORS
                .into_iter()
                .zip(input_statistic_shapes(1, n, d, d + m))
                .map(|(name, shape)| f64_values(&tensor(name)?, name, &shape))
                .collect::<Result<_>>()?;
            let arrays: [Vec<f64>; 5] = arrays
                .try_into()
                .map_err(|_| format_error("five action readout tensors"))?;
            let stats = ReadoutStats::from_input_arrays(1, n, d, d + m, arrays)
                .map_err(|e| format_error(e.to_string()))?;
            (params, Some(stats))
        } else {
            (params, None)
        };
        Ok(SapSom::from_parts(
            params,
            som,
            transitions,
            [readout, action_readout],
            ends,
            counters,
        ))
    }

    /// Writes the model to `path` atomically: the bytes go to a temporary
    /// file beside it, are flushed to disk, and replace `path` by a rename, so
    /// an interrupted save leaves any previous file intact.
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        write_atomically(path.as_ref(), &self.to_bytes())
    }

    /// Reads a model written by [`Self::save`] (or any valid model file).
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let in_file = |e: Error| match e {
            Error::Format(message) => format_error(format!("{}: {message}", path.display())),
            other => other,
        };
        let bytes = read_model_bytes(path).map_err(in_file)?;
        Self::from_bytes(&bytes).map_err(in_file)
    }
}

/// Fails unless the metadata's `checksum` (where there is one) is that of
/// `meta` and `data` ([`model_checksum`]).
fn check_checksum(meta: &HashMap<String, String>, data: &[u8]) -> Result<()> {
    let Some(stored) = meta.get(CHECKSUM_KEY) else {
        return Ok(());
    };
    let computed = model_checksum(meta.iter().map(|(k, v)| (k.as_str(), v.as_str())), data);
    if u64::from_str_radix(stored, 16).ok() != Some(computed) || stored.len() != 16 {
        return Err(format_error(format!(
            "the checksum of the metadata and tensors does not match (stored {stored:?}, \
             computed \"{computed:016x}\"): the file is damaged"
        )));
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically: they go to a temporary file beside
/// it, are flushed to disk, and replace `path` by a rename, so an
/// interrupted write leaves any previous file intact.
pub(crate) fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let temporary = temporary_path(path).map_err(io)?;
    let written = (|| {
        let mut file = fs::File::create_new(&temporary)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        fs::rename(&temporary, path)
    })();
    if let Err(e) = written {
        let _ = fs::remove_file(&temporary);
        return Err(io(e));
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        // Persist the rename itself; not every platform can open a directory.
        if let Ok(dir) = fs::File::open(dir) {
            let _ = dir.sync_all();
        }
    }
    Ok(())
}

/// `.<name>.tmp-<pid>-<counter>` in the directory of `path`.
fn temporary_path(path: &Path) -> std::io::Result<PathBuf> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let name = path.file_name().ok_or_else(|| {
        std::io::Error::new(std::io::ErrorKind::InvalidInput, "the path names no file")
    })?;
    let unique = COUNTER.fetch_add(1, Ordering::Relaxed);
    let temporary = format!(
        ".{}.tmp-{}-{unique}",
        name.to_string_lossy(),
        std::process::id()
    );
    Ok(path.with_file_name(temporary))
}
