//! Policy artifacts: a compiled [`Planner`] as the small file that the no_std
//! crate [`sapsom_infer`] (and the C ABI above it) decides from.
//!
//! An artifact holds what a decision reads and nothing else: the map's
//! codebook `w_j` (N x D f32, feature-major), its recognition weights
//! `lambda` (or none, for the Euclidean metric), the planner's first action
//! `pi(j) = argmin_a Q(j, a)` for every unit, and the lattice, the number of
//! actions and the planner's name. Deciding from it,
//!
//! ```text
//! a(u) = pi(s*(u)),   s*(u) = argmin_j sum_i lambda_i (u_i - w_j,i)^2
//! ```
//!
//! gives exactly [`Planner::act`]: both run the winner search of
//! [`sapsom_infer::kernels::winner`]. The byte layout is documented in
//! [`sapsom_infer::format`]; [`sapsom_infer::Policy::from_bytes`] checks it.
//!
//! ```
//! use sapsom_rs::{Goal, Params, PlannerKind, SapSom};
//!
//! let model = SapSom::new(&Params { rows: 4, cols: 4, ..Default::default() }.check()?);
//! let goal = Goal::new(vec![0.0; 4], vec![0.0, 0.0, 1.0, 1.0], true)?;
//! let planner = model.planner(&goal, PlannerKind::search(1))?;
//! let bytes = planner.policy_bytes()?;
//! // The no_std reader views the bytes in place; they must be 4-byte aligned.
//! let aligned: Vec<u32> = bytes.chunks(4).map(|c| {
//!     let mut w = [0u8; 4];
//!     w[..c.len()].copy_from_slice(c);
//!     u32::from_ne_bytes(w)
//! }).collect();
//! // SAFETY: `aligned` holds at least `bytes.len()` bytes.
//! let view = unsafe { std::slice::from_raw_parts(aligned.as_ptr().cast::<u8>(), bytes.len()) };
//! let policy = sapsom_infer::Policy::from_bytes(view).expect("valid");
//! let u = [0.01, 0.1, -0.02, -0.15];
//! assert_eq!(policy.decide(&u).expect("ok"), planner.act(&u)?);
//! # Ok::<(), sapsom_rs::Error>(())
//! ```

use std::path::Path;

use sapsom_infer::format;

use crate::error::{Result, value_error};
use crate::file::write_atomically;
use crate::planner::Planner;

impl Planner {
    /// The policy artifact of this planner (see the [module](crate::policy)
    /// docs): fails for a rollout planner (its decisions are searched, not
    /// looked up: there is no table to write), a map too large for the format
    /// (more than 4 GiB of data) or more than 256 actions.
    pub fn policy_bytes(&self) -> Result<Vec<u8>> {
        if !self.is_tabular() {
            return Err(value_error!(
                "a policy artifact holds a table of decisions; the {} readout's rollout \
                 planner searches each decision and has none (compile it with readout \"mode\")",
                self.readout().name()
            ));
        }
        let som = self.som();
        let grid = som.grid();
        let n = grid.len();
        let table: Vec<u8> = (0..n)
            .map(|s| u8::try_from(self.act_from_unit(s)))
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| value_error!("a policy artifact holds at most 256 actions"))?;
        let weights = som.weights();
        let len = format::encoded_len(n, som.dim(), weights.is_some()).ok_or_else(|| {
            value_error!(
                "a {n}-unit map of dimension {} is too large for a policy artifact",
                som.dim()
            )
        })?;
        let meta = format::Meta {
            rows: grid.rows(),
            cols: grid.cols(),
            n_actions: self.next_units().n_actions(),
            planner: self.kind().name(),
        };
        let mut bytes = vec![0u8; len];
        format::encode(
            &mut bytes,
            &meta,
            som.codebook().as_slice(),
            weights,
            &table,
        )
        .map_err(|e| value_error!("cannot write the policy artifact: {e}"))?;
        Ok(bytes)
    }

    /// Writes [`Self::policy_bytes`] to `path` atomically (a temporary file
    /// beside it, flushed, then renamed over `path`), as model files are.
    pub fn save_policy(&self, path: impl AsRef<Path>) -> Result<()> {
        write_atomically(path.as_ref(), &self.policy_bytes()?)
    }
}
