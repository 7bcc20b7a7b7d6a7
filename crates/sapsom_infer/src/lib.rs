//! # sapsom_infer
//!
//! Decisions of a compiled SapSom policy (state-action-prediction
//! self-organizing map, Stetter & Lang) with no operating system and no
//! allocator: `#![no_std]`, no `alloc`.
//!
//! A policy artifact (written by `sapsom_rs`: `Planner::save_policy` in Rust,
//! `Planner.save_policy` in Python; the layout is in [`format`]) holds a map's
//! codebook `w_j` (N units x D features), its recognition weights `lambda`
//! (or none, for the Euclidean metric) and the planner's decision table
//! `pi(j)`, one action per unit. A decision is
//!
//! ```text
//! a(u) = pi(s*(u)),   s*(u) = argmin_j sum_i lambda_i (u_i - w_j,i)^2
//! ```
//!
//! with ties going to the lowest unit: the same winner, bit for bit, as
//! `sapsom_rs` (whose winner search is this crate's [`kernels::winner`]).
//!
//! [`Policy`] is a view over the artifact's bytes, checked once; deciding
//! reads them in place and allocates nothing. The bytes must be 4-byte
//! aligned (the f32 data is read in place; [`Aligned`] makes
//! `include_bytes!` aligned):
//!
//! ```
//! use sapsom_infer::{Aligned, Policy, format};
//!
//! // A 1 x 2 map of dimension 1: units at 0 and 1, actions 1 and 0.
//! let mut buffer = Aligned([0u8; 80]);
//! let meta = format::Meta { rows: 1, cols: 2, n_actions: 2, planner: "search" };
//! let len = format::encode(&mut buffer.0, &meta, &[0.0, 1.0], None, &[1, 0])?;
//! let policy = Policy::from_bytes(&buffer.0[..len])?;
//! assert_eq!(policy.decide(&[0.2])?, 1);
//! assert_eq!(policy.decide(&[0.9])?, 0);
//! # Ok::<(), sapsom_infer::Error>(())
//! ```
//!
//! With the `std` feature (off by default) the winner search runs an AVX2
//! copy on x86-64 CPUs that have it, detected at run time; the results are
//! the same bits.
#![no_std]
#![deny(missing_docs)]

#[cfg(feature = "std")]
extern crate std;

pub mod format;
pub mod kernels;

pub use format::Error;

/// Bytes (or anything) at a 4-byte aligned address:
/// `static POLICY: Aligned<[u8; LEN]> = Aligned(*include_bytes!("policy.bin"));`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(C, align(4))]
pub struct Aligned<T: ?Sized>(pub T);

/// A compiled policy, borrowed from its artifact's bytes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Policy<'a> {
    rows: usize,
    cols: usize,
    dim: usize,
    n_actions: usize,
    codebook: &'a [f32],
    weights: Option<&'a [f32]>,
    table: &'a [u8],
    planner: &'a str,
}

fn u32_at(bytes: &[u8], at: usize) -> u32 {
    let mut b = [0u8; 4];
    b.copy_from_slice(&bytes[at..at + 4]);
    u32::from_le_bytes(b)
}

/// `bytes` (a multiple of 4 long, at a 4-byte aligned address) as f32.
fn as_f32(bytes: &[u8]) -> Result<&[f32], Error> {
    if cfg!(target_endian = "big") {
        return Err(Error::BigEndian);
    }
    if bytes.as_ptr().align_offset(core::mem::align_of::<f32>()) != 0
        || !bytes.len().is_multiple_of(4)
    {
        return Err(Error::Misaligned);
    }
    // SAFETY: the pointer is aligned for f32 (checked above), the length
    // covers exactly `bytes.len() / 4` f32 inside `bytes`, every bit pattern
    // is a valid f32, and the lifetime is that of `bytes`, borrowed shared.
    Ok(unsafe { core::slice::from_raw_parts(bytes.as_ptr().cast::<f32>(), bytes.len() / 4) })
}

impl<'a> Policy<'a> {
    /// Checks an artifact (see [`format`]) and views it: the magic, version,
    /// header fields, length, checksum, a finite codebook, valid weights, a
    /// table of actions in range and the planner name. `bytes` must be
    /// exactly the artifact and 4-byte aligned.
    pub fn from_bytes(bytes: &'a [u8]) -> Result<Self, Error> {
        use format::*;
        if bytes.len() < HEADER_LEN {
            return Err(if bytes.len() >= 8 && bytes[..8] != MAGIC {
                Error::BadMagic
            } else {
                Error::Truncated
            });
        }
        if bytes[..8] != MAGIC {
            return Err(Error::BadMagic);
        }
        let version = u32_at(bytes, 8);
        if version != VERSION {
            return Err(Error::UnsupportedVersion(version));
        }
        let field = |k: usize| u32_at(bytes, 12 + 4 * k) as usize;
        let (header, rows, cols, dim, n_actions, flags, total, sum) = (
            field(0),
            field(1),
            field(2),
            field(3),
            field(4),
            field(5) as u32,
            field(6),
            field(7) as u32,
        );
        let n = rows.checked_mul(cols).ok_or(Error::BadHeader)?;
        let ok = header == HEADER_LEN
            && n > 0
            && dim > 0
            && (1..=MAX_ACTIONS).contains(&n_actions)
            && flags & !FLAG_WEIGHTS == 0;
        if !ok {
            return Err(Error::BadHeader);
        }
        let has_weights = flags & FLAG_WEIGHTS != 0;
        let expected = encoded_len(n, dim, has_weights).ok_or(Error::BadHeader)?;
        if total != expected {
            return Err(Error::BadHeader);
        }
        if bytes.len() != expected {
            return Err(if bytes.len() < expected {
                Error::Truncated
            } else {
                Error::LengthMismatch {
                    expected,
                    got: bytes.len(),
                }
            });
        }
        let name = &bytes[44..44 + NAME_LEN];
        let name_len = name.iter().position(|&b| b == 0).unwrap_or(NAME_LEN);
        if name[name_len..].iter().any(|&b| b != 0) {
            return Err(Error::BadName);
        }
        check_name(&name[..name_len])?;
        let planner = core::str::from_utf8(&name[..name_len]).map_err(|_| Error::BadName)?;
        if checksum(bytes) != sum {
            return Err(Error::ChecksumMismatch);
        }
        let floats = n * dim + if has_weights { dim } else { 0 };
        let data = as_f32(&bytes[HEADER_LEN..HEADER_LEN + 4 * floats])?;
        let (codebook, weights) = data.split_at(n * dim);
        if codebook.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFiniteCodebook);
        }
        let weights = if has_weights {
            check_weights(weights.iter().copied())?;
            Some(weights)
        } else {
            None
        };
        let at = HEADER_LEN + 4 * floats;
        let table = &bytes[at..at + n];
        if table.iter().any(|&a| usize::from(a) >= n_actions)
            || bytes[at + n..].iter().any(|&b| b != 0)
        {
            return Err(Error::BadTable);
        }
        Ok(Self {
            rows,
            cols,
            dim,
            n_actions,
            codebook,
            weights,
            table,
            planner,
        })
    }

    /// The action for state `u` (D finite entries): `pi(s*(u))`. Allocates
    /// nothing.
    #[inline]
    pub fn decide(&self, u: &[f32]) -> Result<usize, Error> {
        let unit = self.winner(u)?;
        Ok(usize::from(self.table[unit]))
    }

    /// The winner `s*(u)` for state `u` (D finite entries).
    #[inline]
    pub fn winner(&self, u: &[f32]) -> Result<usize, Error> {
        if u.len() != self.dim {
            return Err(Error::WrongDimension {
                expected: self.dim,
                got: u.len(),
            });
        }
        if u.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFiniteState);
        }
        let n = self.table.len();
        let unit = kernels::winner(self.codebook, n, self.weights, u);
        Ok(unit.min(n - 1))
    }

    /// Rows of the lattice.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Columns of the lattice.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Units N = rows * cols.
    pub fn n_units(&self) -> usize {
        self.table.len()
    }

    /// State dimension D.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Actions the table chooses from.
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// The planner that compiled the table.
    pub fn planner(&self) -> &'a str {
        self.planner
    }

    /// The codebook, feature-major: `codebook()[i * N + j]` is feature i of
    /// unit j.
    pub fn codebook(&self) -> &'a [f32] {
        self.codebook
    }

    /// The recognition weights `lambda`, `None` for the Euclidean metric.
    pub fn weights(&self) -> Option<&'a [f32]> {
        self.weights
    }

    /// The decision table: the action of each unit.
    pub fn table(&self) -> &'a [u8] {
        self.table
    }
}
