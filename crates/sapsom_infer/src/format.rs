//! The policy artifact: its layout, its errors, and the writer.
//!
//! Version 1, every number little-endian:
//!
//! | offset | bytes | field |
//! |---|---|---|
//! | 0 | 8 | magic, `b"SAPSOMPL"` |
//! | 8 | 4 | version, u32 = 1 |
//! | 12 | 4 | header length, u32 = 64 (where the data starts) |
//! | 16 | 4 | rows, u32 >= 1 |
//! | 20 | 4 | cols, u32 >= 1 (`N = rows * cols` units) |
//! | 24 | 4 | dim, u32 >= 1 (`D`) |
//! | 28 | 4 | n_actions, u32 in 1..=256 |
//! | 32 | 4 | flags, u32: bit 0 = recognition weights present; no other bit set |
//! | 36 | 4 | total length of the artifact in bytes, u32 |
//! | 40 | 4 | checksum, u32: 32-bit FNV-1a of every other byte (0..40, then 44..total length) |
//! | 44 | 20 | planner name: 1 to 20 printable ASCII bytes, NUL-padded |
//! | 64 | 4 N D | codebook, f32, feature-major: `w[i * N + j]` is feature i of unit j; finite |
//! | | 4 D | recognition weights `lambda`, f32, when flag bit 0 is set: finite, >= 0, not all 0 |
//! | | N | decision table: the action of unit j, u8 < n_actions |
//! | | 0..3 | zeros, to a multiple of 4 bytes |
//!
//! A reader checks every field; any mismatch is an [`Error`], never a panic.

use core::fmt;

/// The first 8 bytes of every artifact.
pub const MAGIC: [u8; 8] = *b"SAPSOMPL";
/// The format version this crate reads and writes.
pub const VERSION: u32 = 1;
/// Bytes of the header; the f32 data starts here (4-byte aligned).
pub const HEADER_LEN: usize = 64;
/// Longest planner name.
pub const NAME_LEN: usize = 20;
/// Most actions a table can hold (one byte per unit).
pub const MAX_ACTIONS: usize = 256;
/// Flag bit: the recognition weights follow the codebook.
pub const FLAG_WEIGHTS: u32 = 1;

/// Why an artifact was refused or a decision could not be made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Error {
    /// Fewer bytes than the header, or than the header's total length.
    Truncated,
    /// The bytes do not start with [`MAGIC`].
    BadMagic,
    /// A version other than [`VERSION`].
    UnsupportedVersion(u32),
    /// A header field out of range: header length, zero rows, cols or dim,
    /// n_actions outside 1..=256, unknown flags, or sizes that overflow.
    BadHeader,
    /// The length the header implies differs from the bytes given.
    LengthMismatch {
        /// Bytes the header implies.
        expected: usize,
        /// Bytes given.
        got: usize,
    },
    /// The data does not match the header's checksum.
    ChecksumMismatch,
    /// The bytes do not start at a 4-byte aligned address (the f32 data is
    /// read in place).
    Misaligned,
    /// A big-endian target, which cannot read the little-endian f32 data in
    /// place.
    BigEndian,
    /// A codebook entry is NaN or infinite.
    NonFiniteCodebook,
    /// A recognition weight is negative or not finite, or all are 0.
    BadWeights,
    /// A table entry is not below n_actions, or the table has the wrong length.
    BadTable,
    /// The planner name is empty, not printable ASCII, or not NUL-padded.
    BadName,
    /// A state (or a writer's input) of the wrong dimension.
    WrongDimension {
        /// The artifact's D (or the length the writer needed).
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A state entry is NaN or infinite.
    NonFiniteState,
    /// The writer's output buffer is too small.
    BufferTooSmall {
        /// Bytes the artifact needs.
        needed: usize,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Truncated => f.write_str("the policy artifact is truncated"),
            Self::BadMagic => f.write_str("not a SapSom policy artifact (bad magic)"),
            Self::UnsupportedVersion(v) => {
                write!(
                    f,
                    "policy artifact version {v} is not supported (this reader reads {VERSION})"
                )
            }
            Self::BadHeader => f.write_str("the policy artifact's header is out of range"),
            Self::LengthMismatch { expected, got } => write!(
                f,
                "the policy artifact's header implies {expected} bytes, got {got}"
            ),
            Self::ChecksumMismatch => f.write_str("the policy artifact's checksum does not match"),
            Self::Misaligned => f.write_str("the policy artifact's bytes must be 4-byte aligned"),
            Self::BigEndian => {
                f.write_str("policy artifacts are read in place on little-endian targets only")
            }
            Self::NonFiniteCodebook => f.write_str("the policy artifact's codebook is not finite"),
            Self::BadWeights => f.write_str(
                "the policy artifact's recognition weights must be finite and >= 0, not all 0",
            ),
            Self::BadTable => {
                f.write_str("the policy artifact's decision table names an action out of range")
            }
            Self::BadName => f.write_str(
                "the policy artifact's planner name is not 1 to 20 printable ASCII bytes",
            ),
            Self::WrongDimension { expected, got } => {
                write!(f, "expected {expected} values, got {got}")
            }
            Self::NonFiniteState => f.write_str("the state must be finite"),
            Self::BufferTooSmall { needed } => write!(f, "the output buffer needs {needed} bytes"),
        }
    }
}

impl core::error::Error for Error {}

/// The checksum of an artifact (at least [`HEADER_LEN`] bytes): 32-bit
/// FNV-1a, `h = (h ^ b) * 16777619` from `h = 2166136261`, over every byte
/// but the checksum's own four (bytes 40..44).
pub fn checksum(artifact: &[u8]) -> u32 {
    let mut h = 0x811c_9dc5u32;
    for &b in artifact[..40].iter().chain(&artifact[44..]) {
        h = (h ^ u32::from(b)).wrapping_mul(0x0100_0193);
    }
    h
}

/// Bytes of an artifact for `n` units of dimension `dim`, with or without
/// recognition weights; `None` when it would not fit a u32.
pub fn encoded_len(n: usize, dim: usize, weights: bool) -> Option<usize> {
    let floats = n
        .checked_mul(dim)?
        .checked_add(if weights { dim } else { 0 })?;
    let len = HEADER_LEN
        .checked_add(floats.checked_mul(4)?)?
        .checked_add(n)?
        .checked_next_multiple_of(4)?;
    u32::try_from(len).ok()?;
    Some(len)
}

/// Fails unless `name` is 1 to [`NAME_LEN`] printable ASCII bytes.
pub(crate) fn check_name(name: &[u8]) -> Result<(), Error> {
    let ok = (1..=NAME_LEN).contains(&name.len()) && name.iter().all(|b| b.is_ascii_graphic());
    if ok { Ok(()) } else { Err(Error::BadName) }
}

/// Fails unless the weights are finite, >= 0 and not all 0.
pub(crate) fn check_weights(weights: impl Iterator<Item = f32> + Clone) -> Result<(), Error> {
    let mut any = false;
    for w in weights {
        if !(w.is_finite() && w >= 0.0) {
            return Err(Error::BadWeights);
        }
        any |= w != 0.0;
    }
    if any { Ok(()) } else { Err(Error::BadWeights) }
}

/// What an artifact describes besides its data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Meta<'a> {
    /// Rows of the lattice.
    pub rows: usize,
    /// Columns of the lattice.
    pub cols: usize,
    /// Actions the table chooses from (1..=256).
    pub n_actions: usize,
    /// The planner that compiled the table (`"search"`, `"path"`, `"value"`).
    pub planner: &'a str,
}

/// Writes the artifact of `meta` with the feature-major `codebook` (N x D,
/// `N = rows * cols`, finite), the recognition `weights` (D entries, or
/// `None` for the Euclidean metric) and the decision `table` (N actions)
/// into `out`, and returns its length ([`encoded_len`]). Checks what a
/// reader checks, so it never writes an artifact a reader refuses.
pub fn encode(
    out: &mut [u8],
    meta: &Meta<'_>,
    codebook: &[f32],
    weights: Option<&[f32]>,
    table: &[u8],
) -> Result<usize, Error> {
    let n = meta.rows.checked_mul(meta.cols).ok_or(Error::BadHeader)?;
    if n == 0 || !(1..=MAX_ACTIONS).contains(&meta.n_actions) {
        return Err(Error::BadHeader);
    }
    let (rows, cols, n_actions) = (
        u32::try_from(meta.rows).map_err(|_| Error::BadHeader)?,
        u32::try_from(meta.cols).map_err(|_| Error::BadHeader)?,
        meta.n_actions as u32,
    );
    if !codebook.len().is_multiple_of(n) || codebook.is_empty() {
        return Err(Error::WrongDimension {
            expected: n,
            got: codebook.len(),
        });
    }
    let dim = codebook.len() / n;
    let dim32 = u32::try_from(dim).map_err(|_| Error::BadHeader)?;
    check_name(meta.planner.as_bytes())?;
    if codebook.iter().any(|v| !v.is_finite()) {
        return Err(Error::NonFiniteCodebook);
    }
    if let Some(w) = weights {
        if w.len() != dim {
            return Err(Error::WrongDimension {
                expected: dim,
                got: w.len(),
            });
        }
        check_weights(w.iter().copied())?;
    }
    if table.len() != n || table.iter().any(|&a| usize::from(a) >= meta.n_actions) {
        return Err(Error::BadTable);
    }
    let len = encoded_len(n, dim, weights.is_some()).ok_or(Error::BadHeader)?;
    let out = out
        .get_mut(..len)
        .ok_or(Error::BufferTooSmall { needed: len })?;
    out.fill(0);
    let flags = if weights.is_some() { FLAG_WEIGHTS } else { 0 };
    out[..8].copy_from_slice(&MAGIC);
    let fields = [
        VERSION,
        HEADER_LEN as u32,
        rows,
        cols,
        dim32,
        n_actions,
        flags,
        len as u32,
    ];
    for (k, v) in fields.iter().enumerate() {
        out[8 + 4 * k..12 + 4 * k].copy_from_slice(&v.to_le_bytes());
    }
    out[44..44 + meta.planner.len()].copy_from_slice(meta.planner.as_bytes());
    let mut at = HEADER_LEN;
    for v in codebook.iter().chain(weights.unwrap_or(&[])) {
        out[at..at + 4].copy_from_slice(&v.to_le_bytes());
        at += 4;
    }
    out[at..at + n].copy_from_slice(table);
    let sum = checksum(out);
    out[40..44].copy_from_slice(&sum.to_le_bytes());
    Ok(len)
}
