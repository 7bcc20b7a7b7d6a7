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
pub mod local;

pub use format::{Error, Kind, Sections};

/// Bytes (or anything) at an 8-byte aligned address (table artifacts need
/// 4, the kinds with f64 data 8):
/// `static POLICY: Aligned<[u8; LEN]> = Aligned(*include_bytes!("policy.bin"));`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(C, align(8))]
pub struct Aligned<T: ?Sized>(pub T);

/// A compiled policy, borrowed from its artifact's bytes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Policy<'a> {
    kind: Kind,
    rows: usize,
    cols: usize,
    dim: usize,
    n_actions: usize,
    sections: Sections<'a>,
    planner: &'a str,
}

fn u32_at(bytes: &[u8], at: usize) -> u32 {
    let mut b = [0u8; 4];
    b.copy_from_slice(&bytes[at..at + 4]);
    u32::from_le_bytes(b)
}

/// Fails on a big-endian target, which cannot read the little-endian data
/// in place, or unless `bytes` (a multiple of `size` long) starts at an
/// address aligned to `size`.
fn check_view(bytes: &[u8], size: usize) -> Result<(), Error> {
    if cfg!(target_endian = "big") {
        return Err(Error::BigEndian);
    }
    if bytes.as_ptr().align_offset(size) != 0 || !bytes.len().is_multiple_of(size) {
        return Err(Error::Misaligned);
    }
    Ok(())
}

/// `bytes` (a multiple of 4 long, at a 4-byte aligned address) as f32.
fn as_f32(bytes: &[u8]) -> Result<&[f32], Error> {
    if bytes.is_empty() {
        return Ok(&[]);
    }
    check_view(bytes, 4)?;
    // SAFETY: the pointer is aligned for f32 (checked above), the length
    // covers exactly `bytes.len() / 4` f32 inside `bytes`, every bit pattern
    // is a valid f32, and the lifetime is that of `bytes`, borrowed shared.
    Ok(unsafe { core::slice::from_raw_parts(bytes.as_ptr().cast::<f32>(), bytes.len() / 4) })
}

/// `bytes` (a multiple of 8 long, at an 8-byte aligned address) as f64.
fn as_f64(bytes: &[u8]) -> Result<&[f64], Error> {
    if bytes.is_empty() {
        return Ok(&[]);
    }
    check_view(bytes, 8)?;
    // SAFETY: as in `as_f32`, for f64.
    Ok(unsafe { core::slice::from_raw_parts(bytes.as_ptr().cast::<f64>(), bytes.len() / 8) })
}

impl<'a> Policy<'a> {
    /// Checks an artifact (see [`format`]) and views it: the magic, version,
    /// header fields, length, checksum, and every section of its kind (a
    /// finite codebook, valid weights, a table of actions in range, finite
    /// maps and cost-to-go, a valid box) and the planner name. `bytes` must
    /// be exactly the artifact and 4-byte aligned (8-byte for the kinds with
    /// f64 data: `lqr`, `continuous_lqr`, `interpolated`).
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
        if !(1..=VERSION).contains(&version) {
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
        let code = (flags >> KIND_SHIFT) & 0xff;
        let kind = Kind::ALL
            .into_iter()
            .find(|k| k.code() == code)
            .ok_or(Error::BadHeader)?;
        let known_flags = FLAG_WEIGHTS | 0xff << KIND_SHIFT;
        if header != HEADER_LEN || flags & !known_flags != 0 || version < kind.version() {
            return Err(Error::BadHeader);
        }
        let shape = Shape {
            kind,
            units: rows.checked_mul(cols).ok_or(Error::BadHeader)?,
            dim,
            actions: n_actions,
            weights: flags & FLAG_WEIGHTS != 0,
        };
        check_shape(&shape, rows, cols)?;
        let layout = Layout::of(&shape).ok_or(Error::BadHeader)?;
        let expected = layout.total;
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
        let f32s = |at: &core::ops::Range<usize>| as_f32(&bytes[at.clone()]);
        let f64s = |at: &core::ops::Range<usize>| as_f64(&bytes[at.clone()]);
        let lookahead = kind == Kind::Lookahead;
        let sections = Sections {
            codebook: f32s(&layout.codebook)?,
            weights: if shape.weights {
                Some(f32s(&layout.weights)?)
            } else {
                None
            },
            table: &bytes[layout.table.clone()],
            maps: f32s(&layout.maps)?,
            known: &bytes[layout.known.clone()],
            target: if lookahead {
                &[]
            } else {
                f64s(&layout.target)?
            },
            target_f32: if lookahead {
                f32s(&layout.target)?
            } else {
                &[]
            },
            precision: f32s(&layout.precision)?,
            cost_to_go: f64s(&layout.cost_to_go)?,
            goal_maps: f64s(&layout.goal_maps)?,
            centre: f64s(&layout.centre)?,
            low: f64s(&layout.low)?,
            high: f64s(&layout.high)?,
            gain: f64s(&layout.gain)?,
            neighbours: &bytes[layout.neighbours.clone()],
            values: f64s(&layout.values)?,
        };
        sections.check(&shape, &layout)?;
        if !layout.padding_is_zero(bytes) {
            return Err(if kind == Kind::Table {
                Error::BadTable
            } else {
                Error::BadValues
            });
        }
        Ok(Self {
            kind,
            rows,
            cols,
            dim,
            n_actions,
            sections,
            planner,
        })
    }

    /// The action for state `u` (D finite entries) of a discrete policy,
    /// allocating nothing:
    ///
    /// - `table`: `pi(s*(u))`;
    /// - `lqr`: `argmin_a V(A_a u + c_a)` with the maps of the winner
    ///   `s*(u)` (the goal's for an action the winner has no data for) and
    ///   `V(u) = z^T P z`;
    /// - `lookahead`: `argmin_a d(u'_a, g)` with `u'_a` the local linear
    ///   readout's prediction by the winner's maps;
    /// - `interpolated`: `argmin_a sum_s w_s(u) Q(s, a)` over the `k` units
    ///   nearest `u` ([`kernels::interpolated_decision`]);
    ///
    /// ties to the lowest action ([`local`] has the arithmetic). A
    /// `continuous_lqr` policy is an [`Error::WrongKind`].
    #[inline]
    pub fn decide(&self, u: &[f32]) -> Result<usize, Error> {
        let s = self.winner(u)?;
        let sections = &self.sections;
        let (d, k) = (self.dim, self.n_actions);
        Ok(match self.kind {
            Kind::Table => usize::from(sections.table[s]),
            Kind::Lqr => {
                let mut state = [0.0f64; format::MAX_LOCAL_DIM];
                let mut next = [0.0f64; format::MAX_LOCAL_DIM];
                for (x, &v) in state.iter_mut().zip(u) {
                    *x = f64::from(v);
                }
                let goal = d * (d + 1);
                let map = |a: usize| {
                    if sections.known[a * self.n_units() + s] == 1 {
                        local::Affine::Unit(self.unit_map(a, s))
                    } else {
                        let at = &sections.goal_maps[a * goal..(a + 1) * goal];
                        let (a, c) = at.split_at(d * d);
                        local::Affine::Dense { a, c }
                    }
                };
                let (p, g) = (sections.cost_to_go, sections.target);
                local::lqr_choose(k, map, p, g, &state[..d], &mut next[..d], |_, _| {}).0
            }
            Kind::Lookahead => {
                let mut next = [0.0f32; format::MAX_LOCAL_DIM];
                let (g, pi) = (sections.target_f32, sections.precision);
                let map = |a: usize| self.unit_map(a, s);
                local::lookahead_choose(k, map, u, g, pi, &mut next[..d]).0
            }
            Kind::Interpolated => {
                let mut nearest = [(0.0f32, 0usize); format::MAX_NEIGHBOURS];
                let nearest = &mut nearest[..usize::from(sections.neighbours[0])];
                let (codebook, weights) = (sections.codebook, sections.weights);
                let values = sections.values;
                kernels::interpolated_decision(
                    codebook,
                    self.n_units(),
                    weights,
                    u,
                    values,
                    nearest,
                )
            }
            Kind::ContinuousLqr => unreachable!("winner refuses continuous policies"),
        })
    }

    /// The action of a `continuous_lqr` policy for state `u` (D finite
    /// entries) into `out` (M entries, as f32): `clip(v_bar - K z, low,
    /// high)` with `z = (u - g, 1)`, computed in f64. Allocates nothing; a
    /// discrete policy is an [`Error::WrongKind`].
    #[inline]
    pub fn decide_continuous(&self, u: &[f32], out: &mut [f32]) -> Result<(), Error> {
        if self.kind != Kind::ContinuousLqr {
            return Err(Error::WrongKind(self.kind));
        }
        self.check_state(u)?;
        if out.len() != self.n_actions {
            return Err(Error::WrongDimension {
                expected: self.n_actions,
                got: out.len(),
            });
        }
        let s = &self.sections;
        local::continuous_lqr(
            s.gain,
            s.target,
            s.centre,
            (s.low, s.high),
            |k| f64::from(u[k]),
            |j, v| out[j] = v as f32,
        );
        Ok(())
    }

    /// The local linear map of unit `s` for action `a`.
    #[inline]
    fn unit_map(&self, a: usize, s: usize) -> local::UnitMap<'a> {
        let d = self.dim;
        let len = d * d + 2 * d;
        let cell = a * self.n_units() + s;
        let map = &self.sections.maps[cell * len..(cell + 1) * len];
        let (jacobian, rest) = map.split_at(d * d);
        let (anchor, offset) = rest.split_at(d);
        local::UnitMap {
            jacobian,
            anchor,
            offset,
        }
    }

    /// Fails unless `u` has D finite entries.
    #[inline]
    fn check_state(&self, u: &[f32]) -> Result<(), Error> {
        if u.len() != self.dim {
            return Err(Error::WrongDimension {
                expected: self.dim,
                got: u.len(),
            });
        }
        if u.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFiniteState);
        }
        Ok(())
    }

    /// The winner `s*(u)` for state `u` (D finite entries); a
    /// `continuous_lqr` policy, which has no map, is an [`Error::WrongKind`].
    #[inline]
    pub fn winner(&self, u: &[f32]) -> Result<usize, Error> {
        if self.kind == Kind::ContinuousLqr {
            return Err(Error::WrongKind(self.kind));
        }
        self.check_state(u)?;
        let n = self.n_units();
        let unit = kernels::winner(self.sections.codebook, n, self.sections.weights, u);
        Ok(unit.min(n - 1))
    }

    /// What the policy decides with.
    pub fn kind(&self) -> Kind {
        self.kind
    }

    /// Rows of the lattice (0 for `continuous_lqr`).
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Columns of the lattice (0 for `continuous_lqr`).
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Units N = rows * cols.
    pub fn n_units(&self) -> usize {
        self.rows * self.cols
    }

    /// State dimension D.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Actions a discrete policy chooses from (K), or the components of a
    /// continuous policy's action (M).
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// The planner that compiled the policy.
    pub fn planner(&self) -> &'a str {
        self.planner
    }

    /// The codebook, feature-major: `codebook()[i * N + j]` is feature i of
    /// unit j (empty for `continuous_lqr`).
    pub fn codebook(&self) -> &'a [f32] {
        self.sections.codebook
    }

    /// The recognition weights `lambda`, `None` for the Euclidean metric.
    pub fn weights(&self) -> Option<&'a [f32]> {
        self.sections.weights
    }

    /// The decision table: the action of each unit (empty for the other
    /// kinds).
    pub fn table(&self) -> &'a [u8] {
        self.sections.table
    }

    /// Every section, as the artifact holds it.
    pub fn sections(&self) -> &Sections<'a> {
        &self.sections
    }
}

/// A policy that owns a copy of its artifact's bytes (with the `std`
/// feature): the C ABI's and the Python reader's, which load from buffers
/// and files of any alignment.
#[cfg(feature = "std")]
#[derive(Debug)]
pub struct OwnedPolicy {
    // Declared first, dropped first: it borrows `_words`' heap block.
    policy: Policy<'static>,
    _words: std::boxed::Box<[u64]>,
}

#[cfg(feature = "std")]
impl OwnedPolicy {
    /// Copies `bytes` (the whole artifact) into an 8-byte aligned block of
    /// its own and checks it ([`Policy::from_bytes`]).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, Error> {
        let len = bytes.len();
        let mut words = std::vec![0u64; len.div_ceil(8)].into_boxed_slice();
        // SAFETY: `words` holds `8 * words.len() >= len` bytes, borrowed
        // exclusively, and any bytes are valid u64.
        let block =
            unsafe { core::slice::from_raw_parts_mut(words.as_mut_ptr().cast::<u8>(), len) };
        block.copy_from_slice(bytes);
        // SAFETY: the view borrows the heap block of `words`, which this
        // value owns, never mutates, and frees only after the view (which
        // [`Self::policy`] hands out for no longer than `&self`).
        let view: &'static [u8] =
            unsafe { core::slice::from_raw_parts(words.as_ptr().cast::<u8>(), len) };
        Ok(Self {
            policy: Policy::from_bytes(view)?,
            _words: words,
        })
    }

    /// The policy, borrowed from this value.
    pub fn policy(&self) -> &Policy<'_> {
        &self.policy
    }
}
