//! Policy artifacts: a compiled [`Planner`] (or [`ContinuousPlanner`]) as
//! the small file that the no_std crate [`sapsom_infer`] (and the C ABI
//! above it) decides from. The byte layout is documented in
//! [`sapsom_infer::format`]; [`sapsom_infer::Policy::from_bytes`] checks it.
//! Each planner that has a fixed, allocation-free decision writes one kind:
//!
//! | planner | kind | a decision |
//! |---|---|---|
//! | the table planners (`search`, `path`, `value` on the mode walk) | `table` | `pi(s*(u))` |
//! | `lqr` on the `local_linear` readout | `lqr` | `argmin_a V(A_a u + c_a)`, the winner's maps |
//! | `search` with horizon 1 on the `local_linear` readout | `lookahead` | `argmin_a d(u'_a, g)` |
//! | [`ContinuousPlanner`] of kind `lqr` | `continuous_lqr` | `clip(v_bar - K z)` |
//! | `value` with `neighbours` k in 2..=64 | `interpolated` | `argmin_a sum_s w_s(u) Q(s, a)` over the k nearest units |
//!
//! with `s*(u) = argmin_j sum_i lambda_i (u_i - w_j,i)^2`. A decision from
//! the artifact is exactly [`Planner::act`] (and [`ContinuousPlanner::decide`]
//! to f32 rounding): both run the winner search of
//! [`sapsom_infer::kernels::winner`] (or its `nearest_units` and
//! `interpolated_action`) and the arithmetic of [`sapsom_infer::local`].
//! The other planners refuse, and say why: the model-predictive search
//! samples sequences at each decision, longer rollout searches enumerate
//! `K^H` sequences, the density readouts average their maps under the
//! recognition density, and iLQR optimises a whole horizon of actions at
//! each decision.
//!
//! ```
//! use sapsom_rs::{Goal, Params, PlannerKind, SapSom};
//!
//! let model = SapSom::new(&Params { rows: 4, cols: 4, ..Default::default() }.check()?);
//! let goal = Goal::new(vec![0.0; 4], vec![0.0, 0.0, 1.0, 1.0], true)?;
//! let planner = model.planner(&goal, PlannerKind::search(1))?;
//! let bytes = planner.policy_bytes()?;
//! // The reader views the bytes in place; `OwnedPolicy` copies them to an
//! // aligned block first.
//! let owned = sapsom_infer::OwnedPolicy::from_bytes(&bytes).expect("valid");
//! let u = [0.01, 0.1, -0.02, -0.15];
//! assert_eq!(owned.policy().decide(&u).expect("ok"), planner.act(&u)?);
//! # Ok::<(), sapsom_rs::Error>(())
//! ```

use std::path::Path;

use sapsom_infer::format::{self, Kind, Sections};

use crate::error::{Result, value_error};
use crate::file::write_atomically;
use crate::planner::chain::Chain;
use crate::planner::continuous::{ContinuousKind, ContinuousPlanner};
use crate::planner::{Planner, PlannerKind};
use crate::readout::Readout;

impl Planner {
    /// The policy artifact of this planner (see the [module](crate::policy)
    /// docs for the kind each planner writes): fails, saying why, for a
    /// planner with no artifact form, a map too large for the format (more
    /// than 4 GiB of data), more than 256 actions, or (for `lqr` and
    /// `lookahead`) more than [`format::MAX_LOCAL_DIM`] dimensions.
    pub fn policy_bytes(&self) -> Result<Vec<u8>> {
        if self.is_tabular() {
            return match self.kind().neighbours() {
                Some(k) if k > 1 => self.interpolated_bytes(k),
                _ => self.table_bytes(),
            };
        }
        let readout = self.readout();
        let kind = match self.kind() {
            PlannerKind::Lqr { .. } => Kind::Lqr,
            PlannerKind::Search { horizon: 1 } => Kind::Lookahead,
            PlannerKind::Value {
                chain: Chain::Points(_),
                ..
            } => {
                return Err(value_error!(
                    "the value planner on the point chain reads its points' values through a \
                     nearest-neighbour search at each decision, which no policy artifact holds; \
                     its goal on chain=\"readout\" exports as a table (an interpolated one \
                     with neighbours > 1)"
                ));
            }
            PlannerKind::Value { local: Some(_), .. } => {
                return Err(value_error!(
                    "the value planner with a local lqr switches between its table and LQR at \
                     the region's level, which no policy artifact holds; its table exports \
                     without local=\"lqr\", its LQR with planner \"lqr\""
                ));
            }
            PlannerKind::Mpc { .. } => {
                return Err(value_error!(
                    "the mpc planner samples action sequences at each decision and has no \
                     policy artifact; its goal compiled with planner \"lqr\" exports as one"
                ));
            }
            other => {
                return Err(value_error!(
                    "a lookahead policy artifact looks one step ahead; the {} planner with \
                     horizon {} on the {} readout searches every action sequence at each \
                     decision (compile it with planner \"search\" and horizon 1)",
                    other.name(),
                    other.horizon().unwrap_or(1),
                    readout.name()
                ));
            }
        };
        if readout != Readout::LocalLinear {
            return Err(value_error!(
                "a {} policy artifact holds the local_linear readout's maps; the {} readout \
                 {} (compile the planner with readout \"local_linear\")",
                kind.name(),
                readout.name(),
                if readout.is_density() {
                    "averages its maps under the recognition density"
                } else {
                    "predicts by the displacement alone"
                }
            ));
        }
        let maps = self
            .local_maps()
            .expect("a planner on a continuous readout has its maps");
        let som = self.som();
        let (n, d, k) = (som.grid().len(), som.dim(), self.next_units().n_actions());
        if d > format::MAX_LOCAL_DIM {
            return Err(value_error!(
                "a {} policy artifact holds states of at most {} dimensions, got {d}",
                kind.name(),
                format::MAX_LOCAL_DIM
            ));
        }
        let cells = (0..k).flat_map(|a| (0..n).map(move |s| (a, s)));
        let mut unit_maps = Vec::with_capacity(k * n * (d * d + 2 * d));
        for (a, s) in cells.clone() {
            let unit = maps.unit(a, s);
            unit_maps.extend_from_slice(unit.jacobian);
            unit_maps.extend_from_slice(unit.anchor);
            unit_maps.extend_from_slice(unit.offset);
        }
        let known: Vec<u8> = cells.map(|(a, s)| u8::from(maps.known(a, s))).collect();
        let target: Vec<f64> = self.target().iter().map(|&v| f64::from(v)).collect();
        let mut goal_maps = Vec::new();
        let mut sections = Sections {
            codebook: som.codebook().as_slice(),
            weights: som.weights(),
            maps: &unit_maps,
            ..Sections::default()
        };
        match self.cost_to_go() {
            Some((p, at_goal)) if kind == Kind::Lqr => {
                for a in 0..k {
                    goal_maps.extend_from_slice(at_goal.a(a));
                    goal_maps.extend_from_slice(at_goal.c(a));
                }
                sections.known = &known;
                sections.target = &target;
                sections.cost_to_go = p;
                sections.goal_maps = &goal_maps;
            }
            _ => {
                sections.target_f32 = self.target();
                sections.precision = self.goal().precision();
            }
        }
        let meta = self.meta(k)?;
        encode(kind, |out| {
            format::encode_local(out, kind, &meta, &sections)
        })
    }

    /// The `table` artifact: the first action at every unit.
    fn table_bytes(&self) -> Result<Vec<u8>> {
        let som = self.som();
        let n = som.grid().len();
        let table: Vec<u8> = (0..n)
            .map(|s| u8::try_from(self.act_from_unit(s)))
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| value_error!("a policy artifact holds at most 256 actions"))?;
        let meta = self.meta(self.next_units().n_actions())?;
        encode(Kind::Table, |out| {
            format::encode(out, &meta, som.codebook().as_slice(), som.weights(), &table)
        })
    }

    /// The `interpolated` artifact: the map and the action values a
    /// decision interpolates over its `k` nearest units (at most N).
    fn interpolated_bytes(&self, k: usize) -> Result<Vec<u8>> {
        let som = self.som();
        let k = k.min(som.grid().len());
        let neighbours = u8::try_from(k)
            .ok()
            .filter(|&k| usize::from(k) <= format::MAX_NEIGHBOURS)
            .ok_or_else(|| {
                value_error!(
                    "an interpolated policy artifact reads at most {} neighbours (its decision \
                     keeps them on the stack), got {k}",
                    format::MAX_NEIGHBOURS
                )
            })?;
        let sections = Sections {
            codebook: som.codebook().as_slice(),
            weights: som.weights(),
            neighbours: &[neighbours],
            values: self.q_values(),
            ..Sections::default()
        };
        let meta = self.meta(self.next_units().n_actions())?;
        encode(Kind::Interpolated, |out| {
            format::encode_local(out, Kind::Interpolated, &meta, &sections)
        })
    }

    /// The header's description of this planner with `k` actions.
    fn meta(&self, k: usize) -> Result<format::Meta<'static>> {
        if k > format::MAX_ACTIONS {
            return Err(value_error!(
                "a policy artifact holds at most {} actions, got {k}",
                format::MAX_ACTIONS
            ));
        }
        let grid = self.som().grid();
        Ok(format::Meta {
            rows: grid.rows(),
            cols: grid.cols(),
            n_actions: k,
            planner: self.kind().name(),
        })
    }

    /// Writes [`Self::policy_bytes`] to `path` atomically (a temporary file
    /// beside it, flushed, then renamed over `path`), as model files are.
    pub fn save_policy(&self, path: impl AsRef<Path>) -> Result<()> {
        write_atomically(path.as_ref(), &self.policy_bytes()?)
    }
}

impl ContinuousPlanner {
    /// The `continuous_lqr` policy artifact of this planner (see the
    /// [module](crate::policy) docs): the goal `g`, the nominal action
    /// `v_bar`, the box and the gain `K`. Fails for iLQR, which optimises
    /// `H` actions at each decision (its working memory grows with the
    /// horizon, which an allocation-free decision cannot hold).
    pub fn policy_bytes(&self) -> Result<Vec<u8>> {
        if let ContinuousKind::Ilqr { horizon, .. } = self.kind() {
            return Err(value_error!(
                "the ilqr planner optimises {horizon} actions at each decision and has no \
                 policy artifact; its goal compiled with kind \"lqr\" exports as one"
            ));
        }
        let (low, high) = self.bounds();
        let gain = self.gain();
        let sections = Sections {
            target: self.target(),
            centre: self.centre(),
            low,
            high,
            gain: &gain,
            ..Sections::default()
        };
        encode(Kind::ContinuousLqr, |out| {
            format::encode_continuous(out, "lqr", &sections)
        })
    }

    /// Writes [`Self::policy_bytes`] to `path` atomically, as model files
    /// are.
    pub fn save_policy(&self, path: impl AsRef<Path>) -> Result<()> {
        write_atomically(path.as_ref(), &self.policy_bytes()?)
    }
}

/// The artifact `write` makes, in a buffer of the length it asks for.
fn encode(
    kind: Kind,
    write: impl Fn(&mut [u8]) -> std::result::Result<usize, format::Error>,
) -> Result<Vec<u8>> {
    let describe =
        |e: format::Error| value_error!("cannot write the {} policy artifact: {e}", kind.name());
    let needed = match write(&mut []) {
        Err(format::Error::BufferTooSmall { needed }) => needed,
        Err(e) => return Err(describe(e)),
        Ok(len) => len,
    };
    let mut bytes = vec![0u8; needed];
    let len = write(&mut bytes).map_err(describe)?;
    bytes.truncate(len);
    Ok(bytes)
}
