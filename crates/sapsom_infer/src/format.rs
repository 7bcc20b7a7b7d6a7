//! The policy artifact: its layout, its errors, and the writers.
//!
//! Every number is little-endian. The 64-byte header is the same in every
//! version:
//!
//! | offset | bytes | field |
//! |---|---|---|
//! | 0 | 8 | magic, `b"SAPSOMPL"` |
//! | 8 | 4 | version, u32: 1 (the table only), 2 (every [`Kind`] but `interpolated`) or 3 (every [`Kind`]) |
//! | 12 | 4 | header length, u32 = 64 (where the data starts) |
//! | 16 | 4 | rows, u32 >= 1 (0 for `continuous_lqr`, which has no map) |
//! | 20 | 4 | cols, u32 >= 1 (0 for `continuous_lqr`; `N = rows * cols` units) |
//! | 24 | 4 | dim, u32 >= 1 (`D`; at most [`MAX_LOCAL_DIM`] for `lqr` and `lookahead`) |
//! | 28 | 4 | n_actions, u32 in 1..=256 (`K`); for `continuous_lqr` the action's components `M` >= 1 |
//! | 32 | 4 | flags, u32: bit 0 = recognition weights present; bits 8..15 = the [`Kind`] (version 2; 0 in version 1); no other bit set |
//! | 36 | 4 | total length of the artifact in bytes, u32 |
//! | 40 | 4 | checksum, u32: 32-bit FNV-1a of every other byte (0..40, then 44..total length) |
//! | 44 | 20 | planner name: 1 to 20 printable ASCII bytes, NUL-padded |
//!
//! The data follows at 64, by kind (f32 data at offsets that are multiples
//! of 4, f64 data at multiples of 8, zeros in between; `cell = a * N + s`):
//!
//! | kind | sections, in order |
//! |---|---|
//! | `table` (0) | codebook f32 `D x N`; weights f32 `D` (flag bit 0); decision table u8 `N` (< K) |
//! | `lqr` (1) | codebook; weights; maps f32 `K N (D^2 + 2 D)`; known u8 `K N` (0 or 1); target `g` f64 `D`; cost-to-go `P` f64 `(D+1)^2`; the goal's maps f64 `K (D^2 + D)` |
//! | `lookahead` (2) | codebook; weights; maps f32 `K N (D^2 + 2 D)`; target `g` f32 `D`; precision `pi` f32 `D` (>= 0) |
//! | `continuous_lqr` (3) | target `g` f64 `D`; nominal action `v_bar` f64 `M`; low f64 `M`; high f64 `M` (low <= high); gain `K` f64 `M (D+1)` |
//! | `interpolated` (4) | codebook; weights; neighbours `k` u8 `1` (1..=[`MAX_NEIGHBOURS`], at most N); action values `Q` f64 `K N` |
//!
//! - The codebook is feature-major: `w[i * N + j]` is feature i of unit j,
//!   finite. The weights `lambda` are finite, >= 0, not all 0.
//! - A cell's map (`lqr`, `lookahead`) is the local linear readout of unit
//!   `s` for action `a`: the Jacobian `J` (D x D row-major), the anchor
//!   `mu_u` (D) and the offset `mu_d` (D), finite ([`crate::local`] gives the
//!   arithmetic). `known` says whether the unit had data for the action.
//! - `P` is row-major on `z = (u - g, 1)`; the goal's map of action `a` is
//!   `A_a` (D x D row-major) then `c_a` (D): where a decision's unit has no
//!   data for an action, LQR predicts with it.
//! - `K` is row-major on `z`; a decision is `clip(v_bar - K z, low, high)`.
//! - `Q` holds a value planner's action values at `cell`; a decision
//!   interpolates them over the `k` units nearest the state
//!   ([`crate::kernels::interpolated_action`]).
//! - Every section is finite. The artifact ends at a multiple of 4 bytes
//!   (`table`, `lookahead`) or 8 bytes (`lqr`, `continuous_lqr`,
//!   `interpolated`), zeros after the last section.
//!
//! Each kind is written in the first version that has it ([`Kind::version`]):
//! table artifacts as version 1, so that every reader reads them, `lqr`,
//! `lookahead` and `continuous_lqr` as version 2, `interpolated` as version
//! 3. A reader refuses a later version than its own by number
//! ([`Error::UnsupportedVersion`]). A reader checks every
//! field; any mismatch is an [`Error`], never a panic.

use core::fmt;
use core::ops::Range;

/// The first 8 bytes of every artifact.
pub const MAGIC: [u8; 8] = *b"SAPSOMPL";
/// The latest format version, the one this crate writes the kinds beyond the
/// table in; it reads every version up to this one.
pub const VERSION: u32 = 3;
/// The version table artifacts are written in (every reader reads it).
pub const TABLE_VERSION: u32 = 1;
/// Bytes of the header; the f32 data starts here (4-byte aligned).
pub const HEADER_LEN: usize = 64;
/// Longest planner name.
pub const NAME_LEN: usize = 20;
/// Most actions a table can hold (one byte per unit).
pub const MAX_ACTIONS: usize = 256;
/// Flag bit: the recognition weights follow the codebook.
pub const FLAG_WEIGHTS: u32 = 1;
/// The flag bits that hold the [`Kind`] (version 2).
pub const KIND_SHIFT: u32 = 8;
/// Largest state dimension of the `lqr` and `lookahead` kinds, whose
/// decisions keep a predicted state on the stack.
pub const MAX_LOCAL_DIM: usize = 64;
/// Most neighbours an `interpolated` artifact reads (its decision keeps
/// them on the stack).
pub const MAX_NEIGHBOURS: usize = 64;

/// What an artifact decides with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kind {
    /// One action per unit: `pi(s*(u))`.
    Table,
    /// LQR on the local linear readout: `argmin_a V(A_a u + c_a)`.
    Lqr,
    /// The one-step lookahead on the local linear readout:
    /// `argmin_a d(u'_a, g)`.
    Lookahead,
    /// Continuous LQR at the goal: `clip(v_bar - K z)`.
    ContinuousLqr,
    /// A value planner's action values interpolated over the `k` units
    /// nearest the state: `argmin_a sum_s w_s(u) Q(s, a)`.
    Interpolated,
}

impl Kind {
    /// Every kind, by code.
    pub const ALL: [Self; 5] = [
        Self::Table,
        Self::Lqr,
        Self::Lookahead,
        Self::ContinuousLqr,
        Self::Interpolated,
    ];

    /// The kind's name: `"table"`, `"lqr"`, `"lookahead"`,
    /// `"continuous_lqr"`, `"interpolated"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Table => "table",
            Self::Lqr => "lqr",
            Self::Lookahead => "lookahead",
            Self::ContinuousLqr => "continuous_lqr",
            Self::Interpolated => "interpolated",
        }
    }

    /// The format version the kind is written in (the first that has it).
    pub fn version(self) -> u32 {
        match self {
            Self::Table => TABLE_VERSION,
            Self::Lqr | Self::Lookahead | Self::ContinuousLqr => 2,
            Self::Interpolated => 3,
        }
    }

    /// The code in flag bits 8..15.
    pub fn code(self) -> u32 {
        self as u32
    }

    /// Whether the kind decides continuous actions.
    pub fn is_continuous(self) -> bool {
        self == Self::ContinuousLqr
    }
}

/// Why an artifact was refused or a decision could not be made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Error {
    /// Fewer bytes than the header, or than the header's total length.
    Truncated,
    /// The bytes do not start with [`MAGIC`].
    BadMagic,
    /// A version this reader does not read: 0, or later than [`VERSION`]
    /// (written by a newer `sapsom_rs`).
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
    /// A section beyond the table (maps, known flags, target, precision,
    /// cost-to-go, the goal's maps, the gain or the action box) is not
    /// finite or out of range.
    BadValues,
    /// A decision asked of the wrong kind: [`crate::Policy::decide`] of a
    /// continuous policy, or [`crate::Policy::decide_continuous`] of a
    /// discrete one.
    WrongKind(Kind),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Truncated => f.write_str("the policy artifact is truncated"),
            Self::BadMagic => f.write_str("not a SapSom policy artifact (bad magic)"),
            Self::UnsupportedVersion(v) if v > VERSION => write!(
                f,
                "policy artifact version {v} is newer than this reader, which reads versions 1 \
                 to {VERSION}: read it with a newer sapsom_infer"
            ),
            Self::UnsupportedVersion(v) => write!(
                f,
                "policy artifact version {v} is not supported (this reader reads 1 to {VERSION})"
            ),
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
            Self::BadValues => f.write_str(
                "the policy artifact's maps, goal, cost-to-go, gain or action box are not \
                 finite or out of range",
            ),
            Self::WrongKind(kind) if kind.is_continuous() => write!(
                f,
                "a {} policy decides continuous actions: use decide_continuous",
                kind.name()
            ),
            Self::WrongKind(kind) => write!(
                f,
                "a {} policy decides discrete actions: use decide",
                kind.name()
            ),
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

/// Bytes of a table artifact for `n` units of dimension `dim`, with or
/// without recognition weights; `None` when it would not fit a u32.
pub fn encoded_len(n: usize, dim: usize, weights: bool) -> Option<usize> {
    Shape {
        kind: Kind::Table,
        units: n,
        dim,
        actions: 1,
        weights,
    }
    .encoded_len()
}

/// The sizes an artifact's layout follows from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shape {
    /// The kind.
    pub kind: Kind,
    /// Units `N` (0 for `continuous_lqr`).
    pub units: usize,
    /// State dimension `D`.
    pub dim: usize,
    /// Actions `K`, or the action's components `M` for `continuous_lqr`.
    pub actions: usize,
    /// Whether recognition weights follow the codebook.
    pub weights: bool,
}

impl Shape {
    /// Bytes of the artifact (see the [module](self) docs for each kind's
    /// sections); `None` when it would not fit a u32.
    pub fn encoded_len(&self) -> Option<usize> {
        Some(Layout::of(self)?.total)
    }
}

/// Where each section of an artifact lies, in bytes from its start (empty
/// ranges for the sections its kind has not).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub(crate) struct Layout {
    pub(crate) codebook: Range<usize>,
    pub(crate) weights: Range<usize>,
    pub(crate) table: Range<usize>,
    pub(crate) maps: Range<usize>,
    pub(crate) known: Range<usize>,
    pub(crate) target: Range<usize>,
    pub(crate) precision: Range<usize>,
    pub(crate) cost_to_go: Range<usize>,
    pub(crate) goal_maps: Range<usize>,
    pub(crate) centre: Range<usize>,
    pub(crate) low: Range<usize>,
    pub(crate) high: Range<usize>,
    pub(crate) gain: Range<usize>,
    pub(crate) neighbours: Range<usize>,
    pub(crate) values: Range<usize>,
    pub(crate) total: usize,
}

/// Sections laid one after the other, each aligned to its element's size.
struct Cursor(usize);

impl Cursor {
    fn take(&mut self, count: usize, size: usize) -> Option<Range<usize>> {
        let start = self.0.checked_next_multiple_of(size)?;
        let end = start.checked_add(count.checked_mul(size)?)?;
        self.0 = end;
        Some(start..end)
    }
}

/// f32 entries of one cell's map: `J` (D x D), `mu_u` (D), `mu_d` (D).
pub fn map_len(dim: usize) -> Option<usize> {
    dim.checked_mul(dim)?.checked_add(dim.checked_mul(2)?)
}

impl Layout {
    pub(crate) fn of(shape: &Shape) -> Option<Self> {
        let Shape {
            kind,
            units: n,
            dim: d,
            actions: k,
            weights,
        } = *shape;
        let mut at = Cursor(HEADER_LEN);
        let mut out = Self::default();
        let cells = k.checked_mul(n)?;
        let z = d.checked_add(1)?;
        if kind != Kind::ContinuousLqr {
            out.codebook = at.take(n.checked_mul(d)?, 4)?;
            out.weights = at.take(if weights { d } else { 0 }, 4)?;
        }
        match kind {
            Kind::Table => out.table = at.take(n, 1)?,
            Kind::Lqr => {
                out.maps = at.take(cells.checked_mul(map_len(d)?)?, 4)?;
                out.known = at.take(cells, 1)?;
                out.target = at.take(d, 8)?;
                out.cost_to_go = at.take(z.checked_mul(z)?, 8)?;
                out.goal_maps = at.take(k.checked_mul(d.checked_mul(z)?)?, 8)?;
            }
            Kind::Lookahead => {
                out.maps = at.take(cells.checked_mul(map_len(d)?)?, 4)?;
                out.target = at.take(d, 4)?;
                out.precision = at.take(d, 4)?;
            }
            Kind::ContinuousLqr => {
                out.target = at.take(d, 8)?;
                out.centre = at.take(k, 8)?;
                out.low = at.take(k, 8)?;
                out.high = at.take(k, 8)?;
                out.gain = at.take(k.checked_mul(z)?, 8)?;
            }
            Kind::Interpolated => {
                out.neighbours = at.take(1, 1)?;
                out.values = at.take(cells, 8)?;
            }
        }
        out.total =
            at.0.checked_next_multiple_of(if kind == Kind::Table { 4 } else { 8 })?;
        u32::try_from(out.total).ok()?;
        Some(out)
    }
}

impl Layout {
    /// Whether every byte of `bytes` (the artifact) after the header that
    /// no section holds is 0.
    pub(crate) fn padding_is_zero(&self, bytes: &[u8]) -> bool {
        let sections = [
            &self.codebook,
            &self.weights,
            &self.table,
            &self.maps,
            &self.known,
            &self.target,
            &self.precision,
            &self.cost_to_go,
            &self.goal_maps,
            &self.centre,
            &self.low,
            &self.high,
            &self.gain,
            &self.neighbours,
            &self.values,
        ];
        let mut at = HEADER_LEN;
        for range in sections.into_iter().filter(|r| !r.is_empty()) {
            if bytes[at..range.start].iter().any(|&b| b != 0) {
                return false;
            }
            at = range.end;
        }
        bytes[at..self.total].iter().all(|&b| b == 0)
    }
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

/// An artifact's data, by section (empty for the sections its kind has
/// not): what the writers take and the reader views.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sections<'a> {
    /// The codebook, feature-major N x D.
    pub codebook: &'a [f32],
    /// The recognition weights (D), `None` for the Euclidean metric.
    pub weights: Option<&'a [f32]>,
    /// `table`: the action of each unit (N).
    pub table: &'a [u8],
    /// `lqr`, `lookahead`: each cell's `J`, `mu_u`, `mu_d` (K N (D^2 + 2 D)).
    pub maps: &'a [f32],
    /// `lqr`: whether each cell had data, 0 or 1 (K N).
    pub known: &'a [u8],
    /// `lqr`, `continuous_lqr`: the target `g` (D).
    pub target: &'a [f64],
    /// `lookahead`: the target `g` (D).
    pub target_f32: &'a [f32],
    /// `lookahead`: the precision `pi` (D, >= 0).
    pub precision: &'a [f32],
    /// `lqr`: `P` on `z = (u - g, 1)`, row-major ((D + 1)^2).
    pub cost_to_go: &'a [f64],
    /// `lqr`: per action the goal's `A_a` (D x D) then `c_a` (D).
    pub goal_maps: &'a [f64],
    /// `continuous_lqr`: `v_bar` (M).
    pub centre: &'a [f64],
    /// `continuous_lqr`: the box's low corner (M).
    pub low: &'a [f64],
    /// `continuous_lqr`: the box's high corner (M, >= low).
    pub high: &'a [f64],
    /// `continuous_lqr`: `K`, row-major M x (D + 1).
    pub gain: &'a [f64],
    /// `interpolated`: `k`, the units a decision reads (1 entry).
    pub neighbours: &'a [u8],
    /// `interpolated`: `Q(s, a)` at `a * N + s` (K N).
    pub values: &'a [f64],
}

fn all_finite<T: Copy + Into<f64>>(values: &[T]) -> bool {
    values.iter().all(|&v| v.into().is_finite())
}

impl Sections<'_> {
    /// Fails unless every section has its length in `layout` and valid
    /// values (see the [module](self) docs).
    pub(crate) fn check(&self, shape: &Shape, layout: &Layout) -> Result<(), Error> {
        let target = if shape.kind == Kind::Lookahead { 4 } else { 8 };
        let lengths = [
            (self.codebook.len(), &layout.codebook, 4),
            (self.weights.map_or(0, <[f32]>::len), &layout.weights, 4),
            (self.table.len(), &layout.table, 1),
            (self.maps.len(), &layout.maps, 4),
            (self.known.len(), &layout.known, 1),
            (
                self.target.len() + self.target_f32.len(),
                &layout.target,
                target,
            ),
            (self.precision.len(), &layout.precision, 4),
            (self.cost_to_go.len(), &layout.cost_to_go, 8),
            (self.goal_maps.len(), &layout.goal_maps, 8),
            (self.centre.len(), &layout.centre, 8),
            (self.low.len(), &layout.low, 8),
            (self.high.len(), &layout.high, 8),
            (self.gain.len(), &layout.gain, 8),
            (self.neighbours.len(), &layout.neighbours, 1),
            (self.values.len(), &layout.values, 8),
        ];
        let wrong = lengths
            .iter()
            .find(|(got, range, size)| *got != range.len() / size);
        if let Some(&(got, range, size)) = wrong {
            return Err(Error::WrongDimension {
                expected: range.len() / size,
                got,
            });
        }
        let f32_target = shape.kind == Kind::Lookahead;
        if (f32_target && !self.target.is_empty()) || (!f32_target && !self.target_f32.is_empty()) {
            return Err(Error::BadValues);
        }
        if !all_finite(self.codebook) {
            return Err(Error::NonFiniteCodebook);
        }
        if let Some(w) = self.weights {
            check_weights(w.iter().copied())?;
        }
        if self.table.iter().any(|&a| usize::from(a) >= shape.actions) {
            return Err(Error::BadTable);
        }
        let box_ok = self.low.iter().zip(self.high).all(|(lo, hi)| lo <= hi);
        let ok = all_finite(self.maps)
            && self.known.iter().all(|&b| b <= 1)
            && all_finite(self.target)
            && all_finite(self.target_f32)
            && self.precision.iter().all(|&p| p.is_finite() && p >= 0.0)
            && all_finite(self.cost_to_go)
            && all_finite(self.goal_maps)
            && all_finite(self.centre)
            && all_finite(self.low)
            && all_finite(self.high)
            && all_finite(self.gain)
            && all_finite(self.values)
            && self
                .neighbours
                .iter()
                .all(|&k| (1..=MAX_NEIGHBOURS.min(shape.units)).contains(&usize::from(k)))
            && box_ok;
        if ok { Ok(()) } else { Err(Error::BadValues) }
    }
}

/// Writes the table artifact of `meta` with the feature-major `codebook` (N x D,
/// `N = rows * cols`, finite), the recognition `weights` (D entries, or
/// `None` for the Euclidean metric) and the decision `table` (N actions)
/// into `out`, and returns its length ([`encoded_len`]). Checks what a
/// reader checks, so it never writes an artifact a reader refuses. Table
/// artifacts are written as version [`TABLE_VERSION`].
pub fn encode(
    out: &mut [u8],
    meta: &Meta<'_>,
    codebook: &[f32],
    weights: Option<&[f32]>,
    table: &[u8],
) -> Result<usize, Error> {
    let n = meta.rows.checked_mul(meta.cols).ok_or(Error::BadHeader)?;
    if n == 0 {
        return Err(Error::BadHeader);
    }
    if !codebook.len().is_multiple_of(n) || codebook.is_empty() {
        return Err(Error::WrongDimension {
            expected: n,
            got: codebook.len(),
        });
    }
    if table.len() != n {
        return Err(Error::BadTable);
    }
    let sections = Sections {
        codebook,
        weights,
        table,
        ..Sections::default()
    };
    write(out, Kind::Table, meta, codebook.len() / n, &sections)
}

/// Writes an `lqr`, `lookahead` or `interpolated` artifact (`kind`) of `meta` (its
/// `n_actions` is K) and `sections` (the codebook, weights and maps, and the
/// kind's own sections: see [`Sections`]) into `out` and returns its length.
/// Checks what a reader checks.
pub fn encode_local(
    out: &mut [u8],
    kind: Kind,
    meta: &Meta<'_>,
    sections: &Sections<'_>,
) -> Result<usize, Error> {
    let n = meta.rows.checked_mul(meta.cols).ok_or(Error::BadHeader)?;
    let local = matches!(kind, Kind::Lqr | Kind::Lookahead | Kind::Interpolated);
    if !local || n == 0 || sections.codebook.is_empty() {
        return Err(Error::BadHeader);
    }
    if !sections.codebook.len().is_multiple_of(n) {
        return Err(Error::WrongDimension {
            expected: n,
            got: sections.codebook.len(),
        });
    }
    write(out, kind, meta, sections.codebook.len() / n, sections)
}

/// Writes a `continuous_lqr` artifact named `planner` of dimension `D =
/// sections.target.len()` and `M = sections.centre.len()` action components
/// into `out` and returns its length. Checks what a reader checks.
pub fn encode_continuous(
    out: &mut [u8],
    planner: &str,
    sections: &Sections<'_>,
) -> Result<usize, Error> {
    let meta = Meta {
        rows: 0,
        cols: 0,
        n_actions: sections.centre.len(),
        planner,
    };
    write(
        out,
        Kind::ContinuousLqr,
        &meta,
        sections.target.len(),
        sections,
    )
}

/// Fails unless the header's sizes are in range for `kind`.
pub(crate) fn check_shape(shape: &Shape, rows: usize, cols: usize) -> Result<(), Error> {
    let ok = match shape.kind {
        Kind::ContinuousLqr => rows == 0 && cols == 0 && !shape.weights && shape.actions >= 1,
        kind => {
            rows >= 1
                && cols >= 1
                && (1..=MAX_ACTIONS).contains(&shape.actions)
                && (kind == Kind::Table || shape.dim <= MAX_LOCAL_DIM)
        }
    };
    if ok && shape.dim >= 1 {
        Ok(())
    } else {
        Err(Error::BadHeader)
    }
}

/// The artifact of `kind`: the header, then each of `sections` where the
/// layout puts it, then the checksum.
fn write(
    out: &mut [u8],
    kind: Kind,
    meta: &Meta<'_>,
    dim: usize,
    sections: &Sections<'_>,
) -> Result<usize, Error> {
    let shape = Shape {
        kind,
        units: meta.rows.checked_mul(meta.cols).ok_or(Error::BadHeader)?,
        dim,
        actions: meta.n_actions,
        weights: sections.weights.is_some(),
    };
    check_shape(&shape, meta.rows, meta.cols)?;
    let layout = Layout::of(&shape).ok_or(Error::BadHeader)?;
    let header = |v: usize| u32::try_from(v).map_err(|_| Error::BadHeader);
    let (rows, cols, dim32, actions) = (
        header(meta.rows)?,
        header(meta.cols)?,
        header(dim)?,
        header(meta.n_actions)?,
    );
    check_name(meta.planner.as_bytes())?;
    sections.check(&shape, &layout)?;
    let len = layout.total;
    let out = out
        .get_mut(..len)
        .ok_or(Error::BufferTooSmall { needed: len })?;
    out.fill(0);
    let flags = u32::from(shape.weights) | kind.code() << KIND_SHIFT;
    let version = kind.version();
    out[..8].copy_from_slice(&MAGIC);
    let fields = [
        version,
        HEADER_LEN as u32,
        rows,
        cols,
        dim32,
        actions,
        flags,
        len as u32,
    ];
    for (k, v) in fields.iter().enumerate() {
        out[8 + 4 * k..12 + 4 * k].copy_from_slice(&v.to_le_bytes());
    }
    out[44..44 + meta.planner.len()].copy_from_slice(meta.planner.as_bytes());
    fn put<const B: usize, T: Copy>(
        out: &mut [u8],
        at: &Range<usize>,
        v: &[T],
        le: fn(T) -> [u8; B],
    ) {
        for (chunk, &x) in out[at.clone()].chunks_exact_mut(B).zip(v) {
            chunk.copy_from_slice(&le(x));
        }
    }
    let f32s = [
        (&layout.codebook, sections.codebook),
        (&layout.weights, sections.weights.unwrap_or(&[])),
        (&layout.maps, sections.maps),
        (&layout.precision, sections.precision),
    ];
    for (at, v) in f32s {
        put(out, at, v, f32::to_le_bytes);
    }
    if kind == Kind::Lookahead {
        put(out, &layout.target, sections.target_f32, f32::to_le_bytes);
    } else {
        put(out, &layout.target, sections.target, f64::to_le_bytes);
    }
    let f64s = [
        (&layout.cost_to_go, sections.cost_to_go),
        (&layout.goal_maps, sections.goal_maps),
        (&layout.centre, sections.centre),
        (&layout.low, sections.low),
        (&layout.high, sections.high),
        (&layout.gain, sections.gain),
        (&layout.values, sections.values),
    ];
    for (at, v) in f64s {
        put(out, at, v, f64::to_le_bytes);
    }
    out[layout.table.clone()].copy_from_slice(sections.table);
    out[layout.known.clone()].copy_from_slice(sections.known);
    out[layout.neighbours.clone()].copy_from_slice(sections.neighbours);
    let sum = checksum(out);
    out[40..44].copy_from_slice(&sum.to_le_bytes());
    Ok(len)
}
