//! Planning on the learned model: a goal compiled once into a table, so that a
//! decision is a winner search and a look-up.
//!
//! Every planner scores map units by the goal distance of their codebook
//! vector, the per-unit cost
//!
//! ```text
//! c(s) = d(w_s, g) = sum_i pi_i (w_s,i - g_i)^2
//! ```
//!
//! with `g` the goal's target, imprinted onto `w_{s*(u_g)}` when the goal asks
//! for it (the paper's default). They differ in what they know of the future:
//!
//! - [`PlannerKind::Search`], the paper's tau-step search (3.3.2): the best
//!   action sequence of length `tau` on the mode walk `s -> next_a(s)`,
//!   scored by the cost of its *final* state only;
//! - [`PlannerKind::Path`]: the same walk scored by the discounted cost of
//!   *every* predicted state, `sum_{k=1..H} beta^(k-1) c(s_k)`;
//! - [`PlannerKind::Value`]: the expected discounted cost on the learned
//!   Markov chain `P_a(s' | s)` (the paper's "natural link with model-based
//!   RL"), by value iteration or, with a horizon, finite-horizon dynamic
//!   programming.
//!
//! - [`PlannerKind::Lqr`]: the goal as LQR's quadratic cost on the local
//!   linear model linearised at the goal ([`lqr`]): a decision predicts each
//!   action one step ahead and takes the one whose quadratic cost-to-go is
//!   lowest;
//! - [`PlannerKind::Mpc`]: a receding horizon on continuous rollouts of the
//!   local linear readout, searched by the cross-entropy method, with the
//!   LQR cost-to-go at the horizon ([`mpc`]).
//!
//! Continuous actions (a model with action values) are planned by
//! [`continuous::ContinuousPlanner`]: LQR with `B` from the readout on
//! `(u, v)`, clipped to the actions' box, or iLQR over a receding horizon.
//!
//! A trajectory goal ([`trajectory::Trajectory`], a target per step) is
//! tracked by [`tracking::Tracker`]: time-varying LQR along the targets, or
//! the model-predictive search over the moving window of targets.
//!
//! Each compiles to the action values `Q(s, a)`, the values
//! `V(s) = min_a Q(s, a)` and the policy `argmin_a Q(s, a)` (ties to the
//! lowest action), the tables a [`Planner`] answers from.
//!
//! With a continuous readout ([`Readout::is_continuous`]) the two searches
//! run on predicted states instead of the mode walk ([`rollout`]): a
//! decision searches every action sequence from the state itself, and the
//! tables are those of the mode walk, kept for inspection. The LQR and
//! model-predictive planners plan on a continuous readout only; their tables
//! are the LQR decision at each unit's codebook vector.

use std::sync::Arc;

pub mod chain;
pub mod continuous;
pub mod explorer;
mod goal;
mod hybrid;
pub mod lqr;
mod model_based;
pub mod mpc;
mod neighbours;
mod points;
pub mod riccati;
pub mod rollout;
mod search;
mod settle;
pub mod tracking;
pub mod trajectory;
mod value;

pub use chain::{Chain, Synthesis};
pub use explorer::Explorer;
pub(crate) use goal::weighted_distance;
pub use goal::{AtEnd, Goal};
pub use neighbours::MAX_NEIGHBOURS;
pub use points::DEFAULT_POINT_NEIGHBOURS;

use crate::error::{Result, check_rows, check_vector, value_error};
use crate::linear::Linearisation;
use crate::readout::{LocalMaps, Predictor, Reading, Readout, ReadoutStats};
use crate::som::Som;
use crate::transitions::{MarkovChain, NextUnits};
use lqr::LqrScratch;
use model_based::ModelControl;
use neighbours::NeighbourScratch;
use rollout::Rollouts;

/// What a rollout planner predicts with: the model's compiled local maps
/// and how the readout is read, and the statistics they were compiled from
/// (a readout chain draws each unit's points from them).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Prediction<'a> {
    pub(crate) maps: &'a LocalMaps,
    pub(crate) reading: Reading,
    pub(crate) stats: &'a ReadoutStats,
    /// The readout that takes the action as an input and the action values
    /// `v_a` (K x M), for a readout chain stepped by it.
    pub(crate) inputs: Option<(&'a LocalMaps, &'a [f64])>,
}

/// Largest horizon accepted (the tables take `horizon * N` bytes).
pub const MAX_HORIZON: usize = 1000;

/// The discount of [`PlannerKind::Value`] when none is given.
pub const DEFAULT_VALUE_DISCOUNT: f64 = 0.95;

/// Value iteration stops once every value is within this fraction of the
/// largest value of the fixed point, by the contraction bound
/// `|V - V*| <= beta / (1 - beta) * (change of the last sweep)` (or after
/// [`MAX_VALUE_ITERATIONS`] sweeps).
pub const VALUE_TOLERANCE: f64 = 1e-4;

/// Most sweeps value iteration makes without a horizon.
pub const MAX_VALUE_ITERATIONS: usize = 10_000;

/// The discount of [`PlannerKind::Lqr`] and [`PlannerKind::Mpc`] when none
/// is given.
pub const DEFAULT_LQR_DISCOUNT: f64 = 0.99;

/// The action cost `rho` of the LQR relaxation (`R = rho I`) when none is
/// given.
pub const DEFAULT_ACTION_COST: f64 = 0.1;

/// The horizon of [`PlannerKind::Mpc`] when none is given.
pub const DEFAULT_MPC_HORIZON: usize = 10;

/// The sequences drawn per round of [`PlannerKind::Mpc`] when none is given.
pub const DEFAULT_MPC_SAMPLES: usize = 32;

/// Most sequences a round of [`PlannerKind::Mpc`] draws.
pub const MAX_MPC_SAMPLES: usize = 1 << 14;

/// Most rollout steps (`horizon * samples`) a round of [`PlannerKind::Mpc`]
/// makes: a decision then costs at most about a second at 16 x 16.
pub const MAX_MPC_STEPS: usize = 1 << 20;

/// What the model-predictive planner charges for the state its horizon
/// ends in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Terminal {
    /// LQR's quadratic cost-to-go `V(u) = z^T P z` (exact near the goal).
    Lqr,
    /// `c(u) + beta V(s*(u))` with `V` the value planner's expected
    /// discounted cost on the learned chain (it sees the whole map).
    Value,
}

impl Terminal {
    /// The terminal cost by name (`"lqr"`, `"value"`).
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "lqr" => Ok(Self::Lqr),
            "value" => Ok(Self::Value),
            other => Err(value_error!(
                "terminal must be \"lqr\" or \"value\", got {other:?}"
            )),
        }
    }

    /// The name, as Python spells it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Lqr => "lqr",
            Self::Value => "value",
        }
    }
}

/// Where the value planner's chain comes from, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ChainKind {
    /// The learned `T_a` ([`Chain::Counted`]).
    Counted,
    /// Synthesised from the readouts ([`Chain::Readout`]).
    Readout,
    /// The readout chain's points as its states ([`Chain::Points`]).
    Points,
}

impl ChainKind {
    /// `"counted"`, `"readout"` or `"points"`.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "counted" => Ok(Self::Counted),
            "readout" => Ok(Self::Readout),
            "points" => Ok(Self::Points),
            other => Err(value_error!(
                "chain must be \"counted\", \"readout\" or \"points\", got {other:?}"
            )),
        }
    }
}

/// The local controller a value planner holds the goal with (the hybrid).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Local {
    /// `rho > 0` of its LQR.
    pub action_cost: f64,
}

/// A planner's parameters as a caller names them; `None` takes the
/// planner's default (see [`PlannerKind::from_name`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlannerOptions {
    /// Steps looked ahead.
    pub horizon: Option<usize>,
    /// `beta`.
    pub discount: Option<f64>,
    /// `rho` of the LQR relaxation.
    pub action_cost: Option<f64>,
    /// Sequences per round of the model-predictive search; points per unit
    /// of a readout chain.
    pub samples: Option<usize>,
    /// The model-predictive planner's terminal cost.
    pub terminal: Option<Terminal>,
    /// Where the value planner's chain comes from (default counted).
    pub chain: Option<ChainKind>,
    /// A readout chain's least hold.
    pub hold: Option<usize>,
    /// A readout chain's longest hold (default: the hold).
    pub max_hold: Option<usize>,
    /// A readout chain's blend with the counted chain.
    pub blend: Option<f64>,
    /// The seed of a readout chain's draws (default 0).
    pub seed: Option<u64>,
    /// Whether the value planner holds the goal with LQR where it holds.
    pub local: bool,
    /// The units a value planner's decision interpolates (default 1: the
    /// winner's own action).
    pub neighbours: Option<usize>,
    /// `kappa`: what every step before the episode's end costs a value
    /// planner on top of the goal distance (default 0, the paper's cost).
    pub step_cost: Option<f64>,
    /// Whether a readout or point chain steps by the readout that takes the
    /// action as an input (default false: each action's own).
    pub action_input: Option<bool>,
}

/// Which planner, with its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlannerKind {
    /// The paper's search: the first action of the `horizon`-step mode walk
    /// whose final state is closest to the goal.
    Search {
        /// `tau`, in `1..=MAX_HORIZON`.
        horizon: usize,
    },
    /// The mode walk scored along the way: `sum_{k=1..H} beta^(k-1) c(s_k)`.
    Path {
        /// `H`, in `1..=MAX_HORIZON`.
        horizon: usize,
        /// `beta`, in (0, 1].
        discount: f64,
    },
    /// Expected discounted cost on the learned chain:
    /// `Q(s, a) = sum_s' P_a(s' | s) (c(s') + beta V(s'))`, on the counted
    /// chain or one synthesised from the readouts ([`chain`]), optionally
    /// with the goal held by LQR where it holds (`planner/hybrid.rs`).
    Value {
        /// `beta`: in (0, 1) without a horizon, (0, 1] with one.
        discount: f64,
        /// `None`: value iteration to convergence; `Some(H)`: H backups from
        /// `V = 0` (finite-horizon dynamic programming; counted chains only).
        horizon: Option<usize>,
        /// Where `T_a` comes from.
        chain: Chain,
        /// The goal's LQR, switched in where it holds.
        local: Option<Local>,
        /// `k`: a decision interpolates the action values of the `k` units
        /// nearest the state (`planner/neighbours.rs`); 1 reads the winner's.
        neighbours: usize,
        /// `kappa >= 0`: every step costs `c(u) = d(u, g) + kappa` (see
        /// [`Self::step_cost`]); 0 is the paper's cost.
        step_cost: f64,
    },
    /// LQR on the local linear model at the goal: `argmin_a V(u'_a)` with
    /// `V(u) = z^T P z` the discounted quadratic cost-to-go ([`lqr`]).
    Lqr {
        /// `beta`, in (0, 1].
        discount: f64,
        /// `rho > 0`: the cost of the relaxed action, `R = rho I`.
        action_cost: f64,
    },
    /// A receding horizon on local linear rollouts, searched by the
    /// cross-entropy method, LQR's cost-to-go at the horizon ([`mpc`]).
    Mpc {
        /// `H`, in `1..=MAX_HORIZON`.
        horizon: usize,
        /// `beta`, in (0, 1].
        discount: f64,
        /// `rho > 0` of the terminal LQR.
        action_cost: f64,
        /// Sequences drawn per round, in `1..=MAX_MPC_SAMPLES`.
        samples: usize,
        /// What the state at the horizon costs.
        terminal: Terminal,
    },
}

impl PlannerKind {
    /// The paper's planner: [`Self::Search`] with horizon `tau`.
    pub fn search(horizon: usize) -> Self {
        Self::Search { horizon }
    }

    /// A planner by name (`"search"`, `"path"`, `"value"`, `"lqr"`,
    /// `"mpc"`) with the parameters given and the defaults for the rest: the
    /// search looks 1 step ahead unless told otherwise, the path search needs
    /// a horizon and sums undiscounted costs by default, the value planner
    /// iterates to convergence with discount [`DEFAULT_VALUE_DISCOUNT`] by
    /// default on the counted chain (a readout or point chain holds
    /// [`chain::DEFAULT_HOLD`] steps and steps [`chain::DEFAULT_CHAIN_SAMPLES`]
    /// points per unit by default, a point chain reading each landing from
    /// [`DEFAULT_POINT_NEIGHBOURS`] points); LQR and MPC discount by
    /// [`DEFAULT_LQR_DISCOUNT`] with action cost [`DEFAULT_ACTION_COST`], MPC
    /// looks [`DEFAULT_MPC_HORIZON`] steps ahead with [`DEFAULT_MPC_SAMPLES`]
    /// samples. The search takes no discount; only LQR, MPC and a value
    /// planner with a local LQR take an action cost; only MPC and a readout
    /// chain take samples; only MPC a terminal cost; only the value planner a
    /// chain or a local controller, and only a readout chain its hold,
    /// blend and seed; LQR takes no horizon, nor does a readout chain.
    pub fn from_name(name: &str, options: PlannerOptions) -> Result<Self> {
        let PlannerOptions {
            horizon,
            discount,
            action_cost,
            samples,
            terminal,
            chain,
            hold,
            max_hold,
            blend,
            seed,
            local,
            neighbours,
            step_cost,
            action_input,
        } = options;
        let on_points = name == "value" && chain == Some(ChainKind::Points);
        let readout_chain = on_points || (name == "value" && chain == Some(ChainKind::Readout));
        let refuse = |given: bool, what: &str, who: &str| {
            if given {
                Err(value_error!(
                    "only {who} takes {what}, not the {name:?} planner"
                ))
            } else {
                Ok(())
            }
        };
        refuse(
            action_cost.is_some() && !(matches!(name, "lqr" | "mpc") || (name == "value" && local)),
            "an action cost",
            "the lqr or mpc planner, or the value planner with a local lqr,",
        )?;
        refuse(
            samples.is_some() && name != "mpc" && !readout_chain,
            "samples",
            "the mpc planner or a value planner on the readout chain",
        )?;
        refuse(
            terminal.is_some() && name != "mpc",
            "a terminal cost",
            "the mpc planner",
        )?;
        refuse(
            (chain.is_some() || local) && name != "value",
            "a chain or a local controller",
            "the value planner",
        )?;
        refuse(
            (hold.is_some()
                || max_hold.is_some()
                || blend.is_some()
                || seed.is_some()
                || action_input.is_some())
                && !readout_chain,
            "a hold, a blend, a seed or an action input",
            "a value planner on the readout chain or the point chain (chain=\"readout\" or \
             \"points\")",
        )?;
        if on_points && blend.is_some() {
            return Err(value_error!(
                "a point chain blends with no counted chain: give no blend (chain=\"readout\" \
                 takes one)"
            ));
        }
        refuse(
            neighbours.is_some() && name != "value",
            "neighbours",
            "the value planner",
        )?;
        refuse(
            step_cost.is_some() && name != "value",
            "a step cost",
            "the value planner",
        )?;
        let kind = match name {
            "search" => {
                if let Some(discount) = discount {
                    return Err(value_error!(
                        "the search planner scores the final state only and takes no \
                         discount, got discount={discount}"
                    ));
                }
                Self::Search {
                    horizon: horizon.unwrap_or(1),
                }
            }
            "path" => Self::Path {
                horizon: horizon.ok_or_else(|| {
                    value_error!("the path planner needs a horizon (the steps it sums over)")
                })?,
                discount: discount.unwrap_or(1.0),
            },
            "value" => {
                let chain = if readout_chain {
                    if let Some(horizon) = horizon {
                        return Err(value_error!(
                            "a value planner on a readout or point chain iterates to its fixed point \
                             and takes no horizon, got horizon={horizon}"
                        ));
                    }
                    let hold = hold.unwrap_or(chain::DEFAULT_HOLD);
                    let synthesis = Synthesis {
                        hold,
                        max_hold: max_hold.unwrap_or(hold),
                        samples: samples.unwrap_or(chain::DEFAULT_CHAIN_SAMPLES),
                        blend,
                        seed: seed.unwrap_or(0),
                        action_input: action_input.unwrap_or(false),
                    };
                    if on_points {
                        Chain::Points(synthesis)
                    } else {
                        Chain::Readout(synthesis)
                    }
                } else {
                    Chain::Counted
                };
                Self::Value {
                    discount: discount.unwrap_or(DEFAULT_VALUE_DISCOUNT),
                    horizon,
                    chain,
                    local: local.then(|| Local {
                        action_cost: action_cost.unwrap_or(DEFAULT_ACTION_COST),
                    }),
                    neighbours: neighbours.unwrap_or(if on_points {
                        DEFAULT_POINT_NEIGHBOURS
                    } else {
                        1
                    }),
                    step_cost: step_cost.unwrap_or(0.0),
                }
            }
            "lqr" => {
                if let Some(horizon) = horizon {
                    return Err(value_error!(
                        "the lqr planner looks ahead by its cost-to-go and takes no horizon, \
                         got horizon={horizon}"
                    ));
                }
                Self::Lqr {
                    discount: discount.unwrap_or(DEFAULT_LQR_DISCOUNT),
                    action_cost: action_cost.unwrap_or(DEFAULT_ACTION_COST),
                }
            }
            "mpc" => Self::Mpc {
                horizon: horizon.unwrap_or(DEFAULT_MPC_HORIZON),
                discount: discount.unwrap_or(DEFAULT_LQR_DISCOUNT),
                action_cost: action_cost.unwrap_or(DEFAULT_ACTION_COST),
                samples: samples.unwrap_or(DEFAULT_MPC_SAMPLES),
                terminal: terminal.unwrap_or(Terminal::Lqr),
            },
            other => {
                return Err(value_error!(
                    "planner must be \"search\", \"path\", \"value\", \"lqr\" or \"mpc\", \
                     got {other:?}"
                ));
            }
        };
        kind.check()?;
        Ok(kind)
    }

    /// A value planner on the counted chain (the paper's `T_a`), without a
    /// local controller.
    pub fn value(discount: f64, horizon: Option<usize>) -> Self {
        Self::Value {
            discount,
            horizon,
            chain: Chain::Counted,
            local: None,
            neighbours: 1,
            step_cost: 0.0,
        }
    }

    /// The discount, for the planners that have one.
    pub fn discount(&self) -> Option<f64> {
        match *self {
            Self::Search { .. } => None,
            Self::Path { discount, .. }
            | Self::Value { discount, .. }
            | Self::Lqr { discount, .. }
            | Self::Mpc { discount, .. } => Some(discount),
        }
    }

    /// `rho` of the LQR relaxation, for the planners that have one.
    pub fn action_cost(&self) -> Option<f64> {
        match *self {
            Self::Lqr { action_cost, .. } | Self::Mpc { action_cost, .. } => Some(action_cost),
            Self::Value {
                local: Some(local), ..
            } => Some(local.action_cost),
            _ => None,
        }
    }

    /// Where the value planner's chain comes from.
    pub fn chain(&self) -> Option<&Chain> {
        match self {
            Self::Value { chain, .. } => Some(chain),
            _ => None,
        }
    }

    /// The value planner's local controller.
    pub fn local(&self) -> Option<Local> {
        match *self {
            Self::Value { local, .. } => local,
            _ => None,
        }
    }

    /// `kappa` of a value planner: what every step before the episode's end
    /// costs on top of the goal distance, `c(u) = d(u, g) + kappa`. The
    /// paper's cost (`kappa = 0`) fades as the state nears the goal, so a
    /// plan towards a goal that ending reaches ([`AtEnd::Stop`]: the
    /// mountain car's flag) is in less of a hurry the closer it gets; with
    /// `kappa > 0` the time to the end counts too, and as `kappa` grows the
    /// plan becomes the shortest way to the end. With
    /// [`AtEnd::Stay`] every step costs `kappa` whether or not the
    /// episode ended, so the plans do not change (the values shift).
    pub fn step_cost(&self) -> Option<f64> {
        match *self {
            Self::Value { step_cost, .. } => Some(step_cost),
            _ => None,
        }
    }

    /// Whether a readout or point chain steps by the readout that takes the
    /// action as an input.
    pub fn action_input(&self) -> bool {
        self.chain()
            .and_then(|c| c.synthesis())
            .is_some_and(|s| s.action_input)
    }

    /// The units a value planner's decision interpolates.
    pub fn neighbours(&self) -> Option<usize> {
        match *self {
            Self::Value { neighbours, .. } => Some(neighbours),
            _ => None,
        }
    }

    /// Whether the planner needs a continuous readout: LQR and MPC plan on
    /// the local linear model, a readout chain is synthesised from it and a
    /// local LQR linearises it.
    pub fn needs_readout(&self) -> bool {
        self.is_model_based()
            || matches!(
                self,
                Self::Value {
                    chain: Chain::Readout(_) | Chain::Points(_),
                    ..
                }
            )
            || self.local().is_some()
    }

    /// Sequences per round of the model-predictive search; points per unit
    /// of a readout chain.
    pub fn samples(&self) -> Option<usize> {
        match self {
            Self::Mpc { samples, .. } => Some(*samples),
            Self::Value {
                chain: Chain::Readout(synthesis) | Chain::Points(synthesis),
                ..
            } => Some(synthesis.samples),
            _ => None,
        }
    }

    /// The model-predictive planner's terminal cost.
    pub fn terminal(&self) -> Option<Terminal> {
        match *self {
            Self::Mpc { terminal, .. } => Some(terminal),
            _ => None,
        }
    }

    /// Whether the planner plans on the local linear model (LQR, MPC) and
    /// so needs a continuous readout.
    pub fn is_model_based(&self) -> bool {
        matches!(self, Self::Lqr { .. } | Self::Mpc { .. })
    }

    /// What the planner is, for messages: its name, and a value planner's
    /// chain or local controller.
    pub fn description(&self) -> String {
        match self {
            Self::Value {
                chain: Chain::Readout(_),
                ..
            } => "value planner on the readout chain".into(),
            Self::Value {
                chain: Chain::Points(_),
                ..
            } => "value planner on the point chain".into(),
            Self::Value { local: Some(_), .. } => "value planner with a local lqr".into(),
            other => format!("{} planner", other.name()),
        }
    }

    /// The planner's name, as Python spells it.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Search { .. } => "search",
            Self::Path { .. } => "path",
            Self::Value { .. } => "value",
            Self::Lqr { .. } => "lqr",
            Self::Mpc { .. } => "mpc",
        }
    }

    /// Steps of the plan a finite-horizon planner looks ahead.
    pub fn horizon(&self) -> Option<usize> {
        match *self {
            Self::Search { horizon } | Self::Path { horizon, .. } | Self::Mpc { horizon, .. } => {
                Some(horizon)
            }
            Self::Value { horizon, .. } => horizon,
            Self::Lqr { .. } => None,
        }
    }

    /// Fails unless every parameter is in its range.
    pub fn check(&self) -> Result<()> {
        if let Some(horizon) = self.horizon() {
            check_horizon(horizon)?;
        }
        match *self {
            Self::Search { .. } => Ok(()),
            Self::Path { discount, .. } => check_discount(discount, true),
            Self::Value {
                discount,
                horizon,
                chain,
                local,
                neighbours,
                step_cost,
            } => {
                check_discount(discount, horizon.is_some())?;
                if !(step_cost.is_finite() && step_cost >= 0.0) {
                    return Err(value_error!(
                        "step_cost must be finite and >= 0, got {step_cost}"
                    ));
                }
                if !(1..=MAX_NEIGHBOURS).contains(&neighbours) {
                    return Err(value_error!(
                        "neighbours must be in 1..={MAX_NEIGHBOURS}, got {neighbours}"
                    ));
                }
                if let Some(local) = local {
                    check_action_cost(local.action_cost)?;
                }
                match chain {
                    Chain::Counted => Ok(()),
                    Chain::Readout(_) | Chain::Points(_) if horizon.is_some() => Err(value_error!(
                        "a value planner on a readout or point chain takes no horizon"
                    )),
                    Chain::Readout(synthesis) | Chain::Points(synthesis) => synthesis.check(),
                }
            }
            Self::Lqr {
                discount,
                action_cost,
            } => {
                check_discount(discount, true)?;
                check_action_cost(action_cost)
            }
            Self::Mpc {
                discount,
                action_cost,
                samples,
                terminal,
                ..
            } => {
                // The value terminal iterates values to their fixed point.
                check_discount(discount, terminal == Terminal::Lqr)?;
                check_action_cost(action_cost)?;
                if !(1..=MAX_MPC_SAMPLES).contains(&samples) {
                    return Err(value_error!(
                        "samples must be in 1..={MAX_MPC_SAMPLES}, got {samples}"
                    ));
                }
                let steps = samples.saturating_mul(self.horizon().unwrap_or(1));
                if steps > MAX_MPC_STEPS {
                    return Err(value_error!(
                        "horizon x samples must be at most {MAX_MPC_STEPS} rollout steps a \
                         round, got {steps}"
                    ));
                }
                Ok(())
            }
        }
    }
}

fn check_action_cost(action_cost: f64) -> Result<()> {
    if action_cost > 0.0 && action_cost.is_finite() {
        Ok(())
    } else {
        Err(value_error!(
            "action_cost must be positive and finite, got {action_cost}"
        ))
    }
}

/// A planner with its parameters and the readout it plans on, checked
/// together once: what the model's planning verbs take.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlannerSpec {
    /// The planner and its parameters.
    pub kind: PlannerKind,
    /// `Readout::Mode` (the mode walk's tables) or a continuous readout:
    /// rollouts for the searches, the local linear model for LQR and MPC,
    /// the readout a chain is synthesised from or a local LQR linearises.
    pub readout: Readout,
}

impl PlannerSpec {
    /// `kind` on `readout`, by default the mode walk for the planners that
    /// read the tables only and the local linear readout for those that need
    /// a continuous one ([`PlannerKind::needs_readout`]). Fails for a kind
    /// that is out of range or a readout it cannot plan on.
    pub fn new(kind: PlannerKind, readout: Option<Readout>) -> Result<Self> {
        kind.check()?;
        let readout = readout.unwrap_or(if kind.needs_readout() {
            Readout::LocalLinear
        } else {
            Readout::Mode
        });
        if readout == Readout::Expectation {
            return Err(value_error!(
                "planning reads the mode walk or a continuous readout, not \"expectation\""
            ));
        }
        match (kind, readout.is_continuous()) {
            (PlannerKind::Value { .. }, true) if !kind.needs_readout() => Err(value_error!(
                "the {} readout plans with the search, path, lqr or mpc planner, or with a \
                 value planner on the readout chain or with a local lqr, not the value planner \
                 on the counted chain",
                readout.name()
            )),
            (_, false) if kind.needs_readout() => Err(value_error!(
                "the {} needs a continuous readout (\"local_linear\" or \
                 \"local_linear_density\"), not the mode walk",
                kind.description()
            )),
            _ => Ok(Self { kind, readout }),
        }
    }

    /// The planner named `name` with `options` on `readout` (see
    /// [`PlannerKind::from_name`] and [`Self::new`]).
    pub fn from_name(
        name: &str,
        options: PlannerOptions,
        readout: Option<Readout>,
    ) -> Result<Self> {
        Self::new(PlannerKind::from_name(name, options)?, readout)
    }
}

/// The paper's search with this horizon: `model.act(&u, &goal, 1)` is the
/// paper's one-step greedy plan.
impl From<usize> for PlannerKind {
    fn from(horizon: usize) -> Self {
        Self::search(horizon)
    }
}

/// Fails unless `horizon` is in `1..=MAX_HORIZON`.
pub(crate) fn check_horizon(horizon: usize) -> Result<()> {
    if (1..=MAX_HORIZON).contains(&horizon) {
        Ok(())
    } else {
        Err(value_error!(
            "horizon must be in 1..={MAX_HORIZON}, got {horizon}"
        ))
    }
}

fn check_discount(discount: f64, one_allowed: bool) -> Result<()> {
    let ok = discount > 0.0 && (discount < 1.0 || (one_allowed && discount == 1.0));
    if ok {
        Ok(())
    } else if one_allowed {
        Err(value_error!("discount must be in (0, 1], got {discount}"))
    } else {
        Err(value_error!(
            "discount must be in (0, 1) without a horizon (value iteration), got {discount}"
        ))
    }
}

/// A plan from one unit and what it predicts: the planner's actions walked
/// on the mode table.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The unit planning started from, `s*(u_0)`.
    pub start_unit: usize,
    /// `a_1 .. a_H`.
    pub actions: Vec<usize>,
    /// The predicted unit after each action: the mode walk, or the winners
    /// of the predicted states of a rollout planner.
    pub units: Vec<usize>,
    /// The predicted states of a rollout planner (rows of D, flat); empty
    /// for the table planners, whose states are the units' codebook vectors.
    pub states: Vec<f32>,
    /// `V(s_0)`: for the search, `d(w_{s_H}, g)`; for the path search, the
    /// discounted cost summed along the walk; for the value planner, the
    /// expected discounted cost.
    pub cost: f64,
}

/// A goal compiled against a model for one planner: the tables a decision
/// reads, with the copy of the map and of the mode table it was compiled on,
/// so that it acts on its own (a model that goes on learning does not change
/// it).
#[derive(Clone, Debug, PartialEq)]
pub struct Planner {
    goal: Goal,
    kind: PlannerKind,
    som: Som,
    table: NextUnits,
    target: Vec<f32>,
    n_units: usize,
    costs: Vec<f64>,
    /// `Q(s, a)` at `[a * N + s]`.
    q: Vec<f64>,
    values: Vec<f64>,
    /// `choices[k * N + s]`: the best action with `k + 1` steps to go
    /// (finite horizons; one row, the stationary policy, otherwise).
    choices: Vec<u8>,
    iterations: usize,
    /// The readout planned on ([`PlannerSpec::readout`]).
    readout: Readout,
    /// A readout chain and the points it was synthesised from.
    synthesised: Option<Arc<Synthesised>>,
    /// A point chain's points and values.
    points: Option<Arc<points::PointValues>>,
    /// The continuous predictions a rollout, LQR, model-predictive or
    /// hybrid planner decides on.
    rollouts: Option<Rollouts>,
    /// What the LQR, model-predictive and hybrid planners compiled.
    model: Option<ModelControl>,
}

/// A readout chain as a planner keeps it: the chain and every unit's points
/// (rows of D, flat), with the unit each point belongs to.
#[derive(Clone, Debug, PartialEq)]
pub struct Synthesised {
    pub(crate) chain: chain::SemiChain,
    /// Rows of D.
    pub points: Vec<f32>,
    /// The unit of each point.
    pub point_units: Vec<usize>,
}

impl Synthesised {
    /// `C_a(s)` at `[a * N + s]` (see [`chain`]).
    pub fn costs(&self) -> Vec<f64> {
        let n = self.chain.n_units();
        (0..self.chain.n_actions() * n)
            .map(|c| self.chain.cost(c / n, c % n))
            .collect()
    }

    /// `M_a(s', s)` at `[(a * N + s') * N + s]` (K x N x N, `[action, next,
    /// current]` as the transition matrices), dense.
    pub fn landings(&self) -> Vec<f64> {
        let (n, k) = (self.chain.n_units(), self.chain.n_actions());
        let mut out = vec![0.0; k * n * n];
        for a in 0..k {
            for s in 0..n {
                for (j, m) in self.chain.column(a, s).into_iter().enumerate() {
                    out[(a * n + j) * n + s] = m;
                }
            }
        }
        out
    }
}

/// What a planner's compilation produced (before it is wrapped in a
/// [`Planner`]).
struct Tables {
    q: Vec<f64>,
    values: Vec<f64>,
    choices: Vec<u8>,
    iterations: usize,
}

/// Buffers a decision reuses: the winner search's, and the LQR's once a
/// model-based planner needs them.
#[derive(Clone, Debug)]
pub(crate) struct Scratch {
    distances: Vec<f32>,
    lqr: Option<LqrScratch>,
    q: Vec<f64>,
    neighbours: NeighbourScratch,
    points: Option<points::PointScratch>,
}

impl Planner {
    /// Compiles `goal` for `spec` on `som`, its mode `table` and its learned
    /// `chain` (asked for by the value planner on the counted chain only, so
    /// that the other planners never build it), with `prediction`, the
    /// continuous readout of a spec that plans on one, and `ends`, the
    /// learned `tau_s` the value and model-predictive planners weigh by.
    /// [`SapSom::planner`](crate::SapSom::planner) is the public way in.
    pub(crate) fn new(
        som: &Som,
        table: &NextUnits,
        chain: impl FnOnce() -> Arc<MarkovChain>,
        goal: &Goal,
        spec: PlannerSpec,
        prediction: Option<Prediction<'_>>,
        ends: Option<&[f32]>,
    ) -> Result<Self> {
        let PlannerSpec { kind, readout } = PlannerSpec::new(spec.kind, Some(spec.readout))?;
        if goal.dim() != som.dim() {
            return Err(value_error!(
                "the goal has dimension {}, the model {}",
                goal.dim(),
                som.dim()
            ));
        }
        if readout.is_continuous() != prediction.is_some() {
            return Err(value_error!(
                "the {} readout's predictions were not given",
                readout.name()
            ));
        }
        if let (PlannerKind::Search { horizon } | PlannerKind::Path { horizon, .. }, Some(_)) =
            (kind, prediction)
        {
            rollout::check_size(table.n_actions(), horizon)?;
        }
        Self::build(som, table, chain, goal, kind, None, prediction, ends)
    }

    /// This planner's goal and kind compiled again on `som`, its `table` and
    /// `chain` after the model learned: value iteration starts from this
    /// planner's values, so a small change in the model takes a few sweeps
    /// instead of a full solve (the result is the same fixed point, to
    /// [`VALUE_TOLERANCE`]). The other planners are compiled anew.
    /// [`SapSom::planner`](crate::SapSom::planner) refreshes a stale planner.
    pub(crate) fn refreshed<'m>(
        &self,
        som: &Som,
        table: &NextUnits,
        chain: impl FnOnce() -> Arc<MarkovChain>,
        prediction: impl FnOnce(Readout, bool) -> Result<Prediction<'m>>,
        ends: Option<&[f32]>,
    ) -> Result<Self> {
        let prediction = if self.readout.is_continuous() {
            Some(prediction(self.readout, self.kind.action_input())?)
        } else {
            None
        };
        Self::build(
            som,
            table,
            chain,
            &self.goal,
            self.kind,
            Some(&self.values),
            prediction,
            ends,
        )
    }

    /// The tables of `kind` for `goal`, value iteration starting from `start`.
    #[allow(clippy::too_many_arguments)]
    fn build(
        som: &Som,
        table: &NextUnits,
        chain: impl FnOnce() -> Arc<MarkovChain>,
        goal: &Goal,
        kind: PlannerKind,
        start: Option<&[f64]>,
        prediction: Option<Prediction<'_>>,
        ends: Option<&[f32]>,
    ) -> Result<Self> {
        let (target, mut costs) = unit_costs(som, goal);
        let step_cost = kind.step_cost().unwrap_or(0.0);
        costs.iter_mut().for_each(|c| *c += step_cost);
        let n_actions = table.n_actions();
        // Asked for by the value planner, or by MPC's value terminal: once.
        let mut chain = Some(chain);
        let mut chain = || chain.take().expect("the chain is asked for once")();
        let readout = prediction.map_or(Readout::Mode, |p| p.reading.readout);
        // Every planner on a continuous readout decides on it, but for the
        // value planner, whose readout chain leaves it a table.
        // A point chain decides on the readout too.
        let decides_on_readout = !matches!(
            kind,
            PlannerKind::Value {
                local: None,
                chain: Chain::Counted | Chain::Readout(_),
                ..
            }
        );
        // A chain's decisions are planned on the readout its points were
        // stepped by (a hybrid's LQR on each action's own, `decision_rollout`).
        let steps_by_input = kind.action_input();
        let rollouts = prediction.filter(|_| decides_on_readout).map(|p| Rollouts {
            maps: p.maps.clone(),
            reading: p.reading,
            inputs: p
                .inputs
                .filter(|_| steps_by_input)
                .map(|(maps, values)| (maps.clone(), values.to_vec())),
        });
        let imagined = prediction.map(|p| chain::Imagined {
            predictor: Predictor {
                som,
                maps: p.maps,
                reading: p.reading,
            },
            stats: p.stats,
            n_actions,
            target: &target,
            precision: goal.precision(),
            discount: kind.discount().unwrap_or(DEFAULT_VALUE_DISCOUNT),
            at_end: goal.at_end(),
            ends,
            step_cost,
            inputs: p.inputs.map(|(maps, values)| chain::Inputs {
                predictor: Predictor {
                    som,
                    maps,
                    reading: p.reading,
                },
                values,
            }),
        });
        let mut synthesised = match (kind.chain(), &imagined) {
            (Some(Chain::Readout(synthesis)), Some(on)) => Some(chain::synthesise(on, synthesis)),
            _ => None,
        };
        let mut point_set = match (kind, &imagined) {
            (
                PlannerKind::Value {
                    chain: Chain::Points(synthesis),
                    neighbours,
                    ..
                },
                Some(on),
            ) => {
                let units = som.grid().len();
                let landings = [units, synthesis.samples, n_actions, neighbours]
                    .iter()
                    .try_fold(1usize, |acc, &x| acc.checked_mul(x));
                if landings.is_none_or(|l| l > points::MAX_POINT_LANDINGS) {
                    return Err(value_error!(
                        "a point chain of {units} units x {} points x {n_actions} actions x \
                         {neighbours} neighbours would hold more than {} landings; give fewer \
                         samples or neighbours",
                        synthesis.samples,
                        points::MAX_POINT_LANDINGS
                    ));
                }
                Some(chain::points_of(on, &synthesis))
            }
            _ => None,
        };
        let (mut kept, mut point_values) = (None, None);
        let model = match (kind, &imagined) {
            (PlannerKind::Lqr { .. } | PlannerKind::Mpc { .. }, Some(on)) => {
                let on = model_based::On {
                    predictor: on.predictor.clone(),
                    n_actions,
                    target: &target,
                    costs: &costs,
                };
                Some(ModelControl::compile(kind, goal, &on, ends, &mut chain)?)
            }
            (PlannerKind::Value { local: Some(_), .. }, Some(on)) => {
                // The chain's own points, or (on the counted chain) the
                // points a readout chain would step.
                let unit_points;
                let starts: &[f32] = match (&synthesised, &point_set) {
                    (Some((_, points, _)), _) | (None, Some((points, _))) => points,
                    (None, None) => {
                        unit_points = chain::unit_points(on).0;
                        &unit_points
                    }
                };
                Some(ModelControl::hybrid(kind, goal, on, starts)?)
            }
            _ => None,
        };
        let tables = match (kind, &model) {
            (PlannerKind::Search { horizon }, _) => search::final_cost(table, &costs, horizon),
            (PlannerKind::Path { horizon, discount }, _) => {
                search::path_cost(table, &costs, horizon, discount)
            }
            (
                PlannerKind::Value {
                    discount,
                    chain: Chain::Points(synthesis),
                    neighbours,
                    ..
                },
                _,
            ) => {
                let on = imagined.as_ref().expect("a point chain plans on a readout");
                let (points, units) = point_set.take().expect("drawn above");
                let follow = chain::Follow::of(on, &synthesis);
                let (values, tables) = points::PointValues::compile(
                    &follow, som, points, &units, neighbours, discount,
                );
                point_values = Some(Arc::new(values));
                tables
            }
            (
                PlannerKind::Value {
                    discount,
                    chain: Chain::Readout(synthesis),
                    ..
                },
                _,
            ) => {
                let (semi, points, point_units) = synthesised.take().expect("synthesised above");
                let semi = match (synthesis.blend, &prediction) {
                    (Some(support), Some(p)) => {
                        semi.blend(&chain(), p.stats, &costs, discount, goal.at_end(), support)
                    }
                    _ => semi,
                };
                let tables = chain::semi_fixed_point(&semi, discount, start);
                kept = Some(Arc::new(Synthesised {
                    chain: semi,
                    points,
                    point_units,
                }));
                tables
            }
            (
                PlannerKind::Value {
                    discount, horizon, ..
                },
                _,
            ) => value::expected_cost(&chain(), &costs, discount, horizon, goal.at_end(), start),
            (_, Some(model)) => {
                let rollouts = rollouts.as_ref().expect("checked above");
                model.lqr_tables(som, n_actions, &rollouts.predictor(som))
            }
            (_, None) => unreachable!("a model-based planner compiled its LQR"),
        };
        Ok(Self {
            goal: goal.clone(),
            kind,
            som: som.clone(),
            table: table.clone(),
            target,
            n_units: table.n_units(),
            costs,
            q: tables.q,
            values: tables.values,
            choices: tables.choices,
            iterations: tables.iterations,
            readout,
            synthesised: kept,
            points: point_values,
            rollouts,
            model,
        })
    }

    /// Whether this planner answers for `goal` with `kind` and `readout`.
    pub fn serves(&self, goal: &Goal, spec: PlannerSpec) -> bool {
        self.kind == spec.kind && self.goal == *goal && self.readout == spec.readout
    }

    /// The readout planned on: [`Readout::Mode`] for the table planners, a
    /// continuous one for a rollout or model-based planner, the one a readout
    /// chain was synthesised from or a local LQR linearises.
    pub fn readout(&self) -> Readout {
        self.readout
    }

    /// Whether decisions come from the compiled tables (a winner search and
    /// a look-up, [`Self::act_from_unit`]) rather than a rollout search or
    /// the local linear model.
    pub fn is_tabular(&self) -> bool {
        self.rollouts.is_none()
    }

    /// The readout chain this value planner planned on, and its points.
    pub fn synthesised(&self) -> Option<&Synthesised> {
        self.synthesised.as_deref()
    }

    /// A point chain's points (rows of D) and their values `V(x_i)`
    /// (`planner/points.rs`).
    pub fn point_chain(&self) -> Option<(&[f32], &[f64])> {
        self.points.as_deref().map(|p| (p.points(), p.values()))
    }

    /// The hybrid's level `l`: decisions from states of LQR cost-to-go
    /// `V(u) <= l` are LQR's, the others the chain's (`planner/hybrid.rs`); None for
    /// the other planners.
    pub fn region(&self) -> Option<f64> {
        self.model.as_ref().and_then(|m| m.region)
    }

    /// The goal compiled.
    pub fn goal(&self) -> &Goal {
        &self.goal
    }

    /// The planner and its parameters.
    pub fn kind(&self) -> PlannerKind {
        self.kind
    }

    /// The target planned for (imprinted or raw).
    pub fn target(&self) -> &[f32] {
        &self.target
    }

    /// `c(s)` for every unit.
    pub fn costs(&self) -> &[f64] {
        &self.costs
    }

    /// `V(s)` for every unit (with the full horizon to go).
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// `Q(s, a)`, indexed `[a * N + s]` (with the full horizon to go).
    pub fn q_values(&self) -> &[f64] {
        &self.q
    }

    /// Backups made: the horizon, or the sweeps of value iteration.
    pub fn iterations(&self) -> usize {
        self.iterations
    }

    /// The map the planner recognises states with.
    pub fn som(&self) -> &Som {
        &self.som
    }

    /// The mode table plans are walked on.
    pub fn next_units(&self) -> &NextUnits {
        &self.table
    }

    /// The LQR and model-predictive planners' quadratic cost-to-go
    /// `V(u) = z^T P z` on `z = (u - g, 1)`: `P` ((D + 1) x (D + 1),
    /// row-major) and the linearisation at the goal it was solved on.
    pub fn cost_to_go(&self) -> Option<(&[f64], &Linearisation)> {
        self.model
            .as_ref()
            .map(|m| (m.lqr.cost_to_go_matrix(), m.lqr.at_goal()))
    }

    /// The first action from unit `s0` by the tables: `argmin_a Q(s0, a)`
    /// (`s0 < N`). A rollout planner decides from states ([`Self::act`]);
    /// its tables are the mode walk's.
    #[inline]
    pub fn act_from_unit(&self, s0: usize) -> usize {
        let last = self.choices.len() - self.n_units;
        usize::from(self.choices[last + s0])
    }

    /// The first action from state `u`: a winner search and a look-up, the
    /// rollout search of a continuous readout, or the LQR and
    /// model-predictive decisions on the local linear model.
    pub fn act(&self, u: &[f32]) -> Result<usize> {
        check_vector("state", u, self.som.dim())?;
        Ok(self.decide(u, &mut self.scratch()))
    }

    /// The action values `Q(u, a)` a decision from state `u` minimises (see
    /// `planner/points.rs` for the point chain, which follows `u` itself), or
    /// the table's `Q(s*(u), a)` of a table planner deciding by the winner;
    /// one per action. Refused for the planners that search rollouts or
    /// interpolate between units, whose decisions keep no such values.
    pub fn action_values(&self, u: &[f32]) -> Result<Vec<f64>> {
        check_vector("state", u, self.som.dim())?;
        let mut scratch = self.scratch();
        // The point chain's own decision, whatever a local LQR decides near the goal.
        if self.act_on_points(u, &mut scratch).is_some() {
            return Ok(scratch.q);
        }
        if self.rollouts.is_some() || self.kind.neighbours().is_some_and(|k| k > 1) {
            return Err(value_error!(
                "the {} keeps no action values of a state (it searches rollouts or \
                 interpolates between units); its tables are q_values",
                self.kind.description()
            ));
        }
        let (n, s) = (self.n_units, self.som.winner(u, &mut scratch.distances));
        Ok((0..self.table.n_actions())
            .map(|a| self.q[a * n + s])
            .collect())
    }

    /// [`Self::act`] for each row of `states`.
    pub fn act_batch(&self, states: &[f32]) -> Result<Vec<usize>> {
        let mut scratch = self.scratch();
        Ok(check_rows("states", states, self.som.dim())?
            .map(|u| self.decide(u, &mut scratch))
            .collect())
    }

    /// Buffers for [`Self::decide`].
    pub(crate) fn scratch(&self) -> Scratch {
        Scratch {
            distances: vec![0.0; self.n_units],
            lqr: None,
            q: vec![0.0; self.table.n_actions()],
            neighbours: NeighbourScratch::default(),
            points: None,
        }
    }

    /// Whether a value planner with a local LQR leaves checked state `u` to
    /// its chain (outside the region LQR holds).
    fn outside_region(&self, u: &[f32]) -> bool {
        self.model.as_ref().is_some_and(|model| {
            model
                .region
                .is_some_and(|level| outside(model.lqr.value_f32(u), level))
        })
    }

    /// Whether LQR makes the decision from checked state `u`: an LQR or MPC
    /// planner's, or a hybrid's inside its region.
    pub(super) fn lqr_decides(&self, u: &[f32]) -> bool {
        self.model.is_some() && !self.outside_region(u)
    }

    /// The first action from a checked state `u`.
    pub(crate) fn decide(&self, u: &[f32], scratch: &mut Scratch) -> usize {
        match (&self.rollouts, &self.model) {
            (None, _) => self.act_from_cell(u, scratch),
            (Some(_), None) if self.points.is_some() => self.act_from_cell(u, scratch),
            (Some(rollouts), None) => self.search_rollouts(rollouts, u).actions[0],
            (Some(_), Some(_)) if self.outside_region(u) => self.act_from_cell(u, scratch),
            (Some(rollouts), Some(model)) => {
                let predictor = rollouts.predictor(&self.som);
                let n_actions = self.table.n_actions();
                let lqr_scratch = scratch
                    .lqr
                    .get_or_insert_with(|| LqrScratch::new(&predictor, n_actions));
                match &model.sampler {
                    None => {
                        model
                            .lqr
                            .choose(&predictor, u, None, lqr_scratch, &mut scratch.q)
                            .0
                    }
                    Some(sampler) => {
                        sampler
                            .search(&self.scored(predictor, model), u, lqr_scratch)
                            .actions[0]
                    }
                }
            }
        }
    }

    /// The table's action for checked state `u`: the winner's, or with
    /// `neighbours > 1` the action of the interpolated action values
    /// ([`neighbours`]); a point chain's decision from `u` itself
    /// (`planner/points.rs`).
    fn act_from_cell(&self, u: &[f32], scratch: &mut Scratch) -> usize {
        if let Some(action) = self.act_on_points(u, scratch) {
            return action;
        }
        match self.kind.neighbours() {
            Some(k) if k > 1 => {
                neighbours::interpolated_action(&self.som, &self.q, k, u, &mut scratch.neighbours)
            }
            _ => self.act_from_unit(self.som.winner(u, &mut scratch.distances)),
        }
    }

    /// A point chain's decision from checked state `u`, its action values
    /// left in `scratch.q`; None for the other planners.
    fn act_on_points(&self, u: &[f32], scratch: &mut Scratch) -> Option<usize> {
        let (values, rollouts) = self.points.as_deref().zip(self.rollouts.as_ref())?;
        let predictor = rollouts.predictor(&self.som);
        let inputs = rollouts.inputs(&self.som);
        let follow = self.point_follow(&predictor, inputs.as_ref(), values);
        let buffers = scratch
            .points
            .get_or_insert_with(|| points::PointScratch::new(&self.som));
        Some(values.act(&follow, u, buffers, &mut scratch.q))
    }

    /// How a point chain's decisions follow a state: as its points were
    /// followed when it was compiled.
    fn point_follow<'a>(
        &'a self,
        predictor: &'a Predictor<'a>,
        inputs: Option<&'a chain::Inputs<'a>>,
        values: &'a points::PointValues,
    ) -> chain::Follow<'a> {
        let synthesis = self
            .kind
            .chain()
            .and_then(|c| c.synthesis().copied())
            .expect("a point chain has its synthesis");
        let discount = self.kind.discount().unwrap_or(DEFAULT_VALUE_DISCOUNT);
        chain::Follow {
            predictor,
            inputs,
            n_actions: self.table.n_actions(),
            target: &self.target,
            precision: self.goal.precision(),
            discount,
            stay: chain::end_multiple(self.goal.at_end(), discount),
            ends: values.ends(),
            step_cost: self.kind.step_cost().unwrap_or(0.0),
            hold: synthesis.hold,
            max_hold: synthesis.max_hold,
        }
    }

    fn search_rollouts(&self, rollouts: &Rollouts, u: &[f32]) -> rollout::Best {
        let (horizon, discount) = match self.kind {
            PlannerKind::Path { horizon, discount } => (horizon, Some(discount)),
            other => (other.horizon().unwrap_or(1), None),
        };
        let scoring = rollout::Scoring {
            target: &self.target,
            precision: self.goal.precision(),
            horizon,
            discount,
        };
        rollouts.search(&self.som, self.table.n_actions(), u, scoring)
    }

    /// The plan from state `u` for `steps` steps (see [`Self::plan_from_unit`]);
    /// `None` is the planner's horizon, which the value and LQR planners do
    /// not have.
    pub fn plan(&self, u: &[f32], steps: Option<usize>) -> Result<Plan> {
        check_vector("state", u, self.som.dim())?;
        if let Some(rollouts) = &self.rollouts {
            return self.plan_rollouts(rollouts, u, steps);
        }
        let steps = match steps.or(self.kind.horizon()) {
            Some(steps) => steps,
            None => {
                return Err(value_error!(
                    "the value planner without a horizon plans any number of steps; give steps"
                ));
            }
        };
        self.plan_from_unit(self.som.winner(u, &mut vec![0.0; self.n_units]), steps)
    }

    /// The planner's actions from unit `s0` walked on the mode table for
    /// `steps` steps. Finite-horizon planners have one step fewer to go at
    /// each step and need `steps <= horizon`; the stationary policy of value
    /// iteration takes any number of steps up to [`MAX_HORIZON`].
    pub fn plan_from_unit(&self, s0: usize, steps: usize) -> Result<Plan> {
        let n = self.n_units;
        let rows = self.choices.len() / n;
        let stationary = self.kind.horizon().is_none() || self.model.is_some();
        let most = if stationary { MAX_HORIZON } else { rows };
        if steps == 0 || steps > most {
            return Err(value_error!(
                "a plan of the {} planner takes 1..={most} steps, got {steps}",
                self.kind.name(),
            ));
        }
        if s0 >= n {
            return Err(value_error!("unit must be in 0..{n}, got {s0}"));
        }
        let (mut actions, mut units) = (Vec::with_capacity(steps), Vec::with_capacity(steps));
        let mut s = s0;
        for k in 0..steps {
            let row = if stationary { 0 } else { rows - 1 - k };
            let a = usize::from(self.choices[row * n + s]);
            s = self.table.next(a, s);
            actions.push(a);
            units.push(s);
        }
        Ok(Plan {
            start_unit: s0,
            actions,
            units,
            states: Vec::new(),
            cost: self.values[s0],
        })
    }

    /// A rollout planner's best sequence from `u`: exactly its horizon; the
    /// LQR planner's decisions rolled out on the readout for `steps` steps.
    fn plan_rollouts(&self, rollouts: &Rollouts, u: &[f32], steps: Option<usize>) -> Result<Plan> {
        let mut scratch = vec![0.0; self.n_units];
        let best = match &self.model {
            Some(model) if model.sampler.is_none() => {
                let steps = steps.ok_or_else(|| {
                    value_error!("the lqr planner plans any number of steps; give steps")
                })?;
                if steps == 0 || steps > MAX_HORIZON {
                    return Err(value_error!(
                        "a plan of the lqr planner takes 1..={MAX_HORIZON} steps, got {steps}"
                    ));
                }
                self.decision_rollout(rollouts, u, steps, model.lqr.value_f32(u))
            }
            None if self.points.is_some() => {
                let steps = steps.ok_or_else(|| {
                    value_error!(
                        "the value planner on the point chain plans any number of steps; give steps"
                    )
                })?;
                if steps == 0 || steps > MAX_HORIZON {
                    return Err(value_error!(
                        "a plan of the value planner takes 1..={MAX_HORIZON} steps, got {steps}"
                    ));
                }
                let mut first = self.scratch();
                self.act_on_points(u, &mut first);
                let cost = first.q.iter().copied().fold(f64::INFINITY, f64::min);
                self.decision_rollout(rollouts, u, steps, cost)
            }
            _ => {
                let horizon = self.kind.horizon().unwrap_or(1);
                if steps.is_some_and(|s| s != horizon) {
                    return Err(value_error!(
                        "a rollout planner plans exactly its horizon ({horizon} steps), got \
                         steps={}",
                        steps.unwrap_or_default()
                    ));
                }
                match &self.model {
                    Some(model) => {
                        let predictor = rollouts.predictor(&self.som);
                        let sampler = model.sampler.as_ref().expect("mpc");
                        let mut lqr = LqrScratch::new(&predictor, self.table.n_actions());
                        sampler.search(&self.scored(predictor, model), u, &mut lqr)
                    }
                    None => self.search_rollouts(rollouts, u),
                }
            }
        };
        let units = best
            .states
            .chunks_exact(self.som.dim())
            .map(|row| self.som.winner(row, &mut scratch))
            .collect();
        Ok(Plan {
            start_unit: self.som.winner(u, &mut scratch),
            actions: best.actions,
            units,
            states: best.states,
            cost: best.cost,
        })
    }

    /// The compiled local maps a rollout or model-based planner predicts
    /// with (what its policy artifact holds).
    pub(crate) fn local_maps(&self) -> Option<&LocalMaps> {
        self.rollouts.as_ref().map(|r| &r.maps)
    }
}

/// Whether a state of LQR cost-to-go `v` lies outside the hybrid's region of
/// level `level` (a cost-to-go that is not a number is outside).
fn outside(v: f64, level: f64) -> bool {
    v > level || v.is_nan()
}

/// The target planned for and `c(s) = d(w_s, target)` for every unit.
fn unit_costs(som: &Som, goal: &Goal) -> (Vec<f32>, Vec<f64>) {
    let n = som.grid().len();
    let mut target = goal.target().to_vec();
    if goal.imprint() {
        let mut scratch = vec![0.0; n];
        som.unit_into(som.winner(goal.target(), &mut scratch), &mut target);
    }
    let mut unit = vec![0.0; som.dim()];
    let costs = (0..n)
        .map(|s| {
            som.unit_into(s, &mut unit);
            weighted_distance(&unit, &target, goal.precision())
        })
        .collect();
    (target, costs)
}

/// `argmin_a q[a * N + s]` for every unit (ties to the lowest action) into
/// `choice`, and the minimum into `values`.
fn greedy(q: &[f64], n: usize, choice: &mut [u8], values: &mut [f64]) {
    for s in 0..n {
        let (mut best_a, mut best_v) = (0, q[s]);
        for (a, row) in q.chunks_exact(n).enumerate().skip(1) {
            if row[s] < best_v {
                (best_a, best_v) = (a, row[s]);
            }
        }
        choice[s] = best_a as u8;
        values[s] = best_v;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_check_their_parameters() {
        assert!(PlannerKind::search(1).check().is_ok());
        assert!(PlannerKind::search(0).check().is_err());
        assert!(PlannerKind::search(MAX_HORIZON + 1).check().is_err());
        let path = |discount| PlannerKind::Path {
            horizon: 3,
            discount,
        };
        assert!(path(1.0).check().is_ok() && path(0.5).check().is_ok());
        assert!(path(0.0).check().is_err() && path(1.5).check().is_err());
        assert!(path(f64::NAN).check().is_err());
        let value = PlannerKind::value;
        assert!(value(0.95, None).check().is_ok());
        let err = value(1.0, None).check().unwrap_err().to_string();
        assert!(err.contains("without a horizon"), "{err}");
        assert!(value(1.0, Some(10)).check().is_ok());
        assert!(value(0.9, Some(0)).check().is_err());
        assert_eq!(PlannerKind::from(3), PlannerKind::Search { horizon: 3 });
        assert_eq!(value(0.9, None).name(), "value");
    }

    #[test]
    fn kinds_by_name_take_their_defaults() {
        let by = |name, horizon, discount| {
            PlannerKind::from_name(
                name,
                PlannerOptions {
                    horizon,
                    discount,
                    ..PlannerOptions::default()
                },
            )
        };
        assert_eq!(by("search", None, None).unwrap(), PlannerKind::search(1));
        assert_eq!(by("search", Some(4), None).unwrap(), PlannerKind::search(4));
        assert!(by("search", None, Some(0.9)).is_err());
        assert!(by("path", None, None).is_err());
        assert_eq!(
            by("path", Some(5), None).unwrap(),
            PlannerKind::Path {
                horizon: 5,
                discount: 1.0
            }
        );
        assert_eq!(
            by("value", None, None).unwrap(),
            PlannerKind::value(DEFAULT_VALUE_DISCOUNT, None)
        );
        assert!(by("value", None, Some(1.0)).is_err());
        assert!(by("value", Some(0), None).is_err());
        let err = by("greedy", None, None).unwrap_err().to_string();
        assert!(err.contains("\"greedy\""), "{err}");
    }
}
