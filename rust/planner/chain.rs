//! Where the value planner's chain comes from: counted from visits (the
//! paper's `T_a`), or synthesised from the continuous readouts.
//!
//! The counted chain `P_a(s' | s)` needs many visits of every column before
//! its values mean anything. The local linear readouts pool the same data per
//! unit and predict any state in a unit's cell, so the chain can be imagined
//! instead, Dyna-style. For every unit `s` a set of points `X_s` in its cell
//! (its codebook vector, and draws from the unit's data, kept where `s` wins)
//! is stepped by the readout under each action `a`, the action held for at
//! least `h` steps and then until the state leaves `s`, at most `H` steps
//! (`h = H`: a fixed hold). A point `x` so followed through
//! `x_1, x_2, .., x_k` (winners `j_1 .. j_k`) gives the semi-Markov outcome
//!
//! ```text
//! C(x) = sum_{i=1..k} beta^(i-1) m_(i-1) c(x_i) (1 - tau_(j_i) + tau_(j_i) S),
//! m_i  = m_(i-1) (1 - tau_(j_i)),   m_0 = 1,
//! ```
//!
//! the discounted goal cost paid on the way (the cost of the state itself,
//! `c(x) = sum_i pi_i (x_i - g_i)^2 + kappa` with `kappa` the value planner's
//! step cost, so a chain step sees more than its units' codebook vectors;
//! `tau_j` the learned chance that entering `j` ends the episode and `S` what
//! an end costs, as in the value planner (`planner/value.rs`)), and the
//! landing `j_k` with the discounted surviving mass `beta^k m_k`. Averaged
//! over `X_s`:
//!
//! ```text
//! C_a(s) = mean_x C(x),      M_a(s', s) = mean_x beta^k(x) m_k(x) [j_k(x) = s'],
//! Q(s, a) = C_a(s) + sum_s' M_a(s', s) V(s'),      V(s) = min_a Q(s, a)
//! ```
//!
//! a discounted semi-Markov decision process whose columns sum to at most
//! `beta` (one step of the counted chain is the case `k = 1`), solved by the
//! value iteration of the value planner (`planner/value.rs`). Holding until the state leaves its
//! unit keeps a slow state (a pendulum at rest) from looking like a fixed
//! point: a column stays at `s` only if no held action moves any of its
//! points out within `H` steps.
//!
//! **The action as an input.** A model whose actions stand for continuous
//! ones (its action values `v_a`) also learns, per unit, one readout pooled
//! over all actions on the input `(u, v)` (`readout.rs`). With
//! `action_input` the points are stepped by it, `x_(i+1) = x_i + D(x_i,
//! v_a)`, instead of by each action's own fit, which sees only that
//! action's share of the unit's data.
//!
//! **Blending.** Where the counted chain is well supported, its column (one
//! step, written in the same form: `C_a(s) = sum_s' P_a(s' | s) c~(s')`,
//! `M_a(s', s) = P_a(s' | s) beta~(s')`, entries below [`BLEND_FLOOR`]
//! dropped) is mixed in with the weight `W / (W + W_0)`, `W` the readout's
//! count of transitions of `(a, s)` and `W_0` the blend's `support`: both
//! describe an option that starts with `a` at `s`.
//!
//! The draws are seeded per unit (from the planner's seed), so a chain is
//! the same whatever the number of threads that synthesise it.

use super::goal::{AtEnd, weighted_distance};
use super::{Tables, value};
use crate::error::{Result, value_error};
use crate::readout::{Predictor, PredictorScratch, ReadoutStats};
use crate::rng::Random;
use crate::som::Som;
use crate::transitions::MarkovChain;

/// Largest hold (readout steps a chain step may take).
pub const MAX_HOLD: usize = 1000;

/// Most points per unit a synthesised chain steps.
pub const MAX_CHAIN_SAMPLES: usize = 1024;

/// The hold of a readout chain when none is given.
pub const DEFAULT_HOLD: usize = 2;

/// The points per unit of a readout chain when none are given.
pub const DEFAULT_CHAIN_SAMPLES: usize = 16;

/// Entries of a counted column below this are left out of a blend.
pub const BLEND_FLOOR: f32 = 1e-3;

/// Draws per point kept before a unit's sampling gives up (draws that land
/// in another unit's cell are discarded).
const DRAWS_PER_POINT: usize = 4;

/// Where the value planner's `T_a` comes from.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Chain {
    /// The learned `T_a` (the paper's eq. 5), counted from visits.
    #[default]
    Counted,
    /// Synthesised from the continuous readouts (see the module).
    Readout(Synthesis),
    /// The same points and follows, the points themselves the chain's
    /// states (`planner/points.rs`).
    Points(Synthesis),
}

impl Chain {
    /// The chain's name, as Python spells it (`"counted"`, `"readout"`,
    /// `"points"`).
    pub fn name(&self) -> &'static str {
        match self {
            Self::Counted => "counted",
            Self::Readout(_) => "readout",
            Self::Points(_) => "points",
        }
    }

    /// The synthesis of a readout or point chain.
    pub fn synthesis(&self) -> Option<&Synthesis> {
        match self {
            Self::Counted => None,
            Self::Readout(s) | Self::Points(s) => Some(s),
        }
    }
}

/// How a chain is synthesised from the readouts (see the module).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Synthesis {
    /// `h`: readout steps an action is held at least.
    pub hold: usize,
    /// `H`: readout steps an action is held at most (until the state leaves
    /// its unit after `h`); `H = h` holds exactly `h`.
    pub max_hold: usize,
    /// Points per unit (its codebook vector and `samples - 1` draws).
    pub samples: usize,
    /// `W_0` of the blend with the counted chain; None: the readouts alone.
    pub blend: Option<f64>,
    /// Seeds the draws.
    pub seed: u64,
    /// Step by the readout that takes the action as an input (one fit per
    /// unit pooled over the actions, `u' = u + D(u, v_a)`) instead of each
    /// action's own (a model with action values only).
    pub action_input: bool,
}

impl Synthesis {
    /// Fails unless every parameter is in its range.
    pub fn check(&self) -> Result<()> {
        if !(1..=MAX_HOLD).contains(&self.hold) {
            return Err(value_error!(
                "hold must be in 1..={MAX_HOLD}, got {}",
                self.hold
            ));
        }
        if !(self.hold..=MAX_HOLD).contains(&self.max_hold) {
            return Err(value_error!(
                "max_hold must be in hold..={MAX_HOLD} ({}..={MAX_HOLD}), got {}",
                self.hold,
                self.max_hold
            ));
        }
        if !(1..=MAX_CHAIN_SAMPLES).contains(&self.samples) {
            return Err(value_error!(
                "a readout chain's samples (points per unit) must be in 1..={MAX_CHAIN_SAMPLES}, \
                 got {}",
                self.samples
            ));
        }
        if let Some(w0) = self.blend
            && !(w0 > 0.0 && w0.is_finite())
        {
            return Err(value_error!(
                "blend (the support at which the counted chain weighs half) must be positive \
                 and finite, got {w0}"
            ));
        }
        Ok(())
    }
}

/// A discounted semi-Markov chain: per action and unit the cost `C_a(s)` of a
/// chain step and its landings `M_a(s', s)` (probability times discount),
/// sparse (see the module).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct SemiChain {
    n_units: usize,
    /// `C_a(s)` at `[a * N + s]`.
    cost: Vec<f64>,
    /// Column `a * N + s` holds `landing[start[c]..start[c + 1]]`.
    start: Vec<usize>,
    /// `(s', M_a(s', s))`, by increasing `s'` within a column.
    landing: Vec<(u32, f64)>,
}

impl SemiChain {
    /// Number of units N.
    pub(crate) fn n_units(&self) -> usize {
        self.n_units
    }

    /// Number of actions K.
    pub(crate) fn n_actions(&self) -> usize {
        self.cost.len() / self.n_units
    }

    /// `C_a(s)`.
    #[inline]
    pub(crate) fn cost(&self, a: usize, s: usize) -> f64 {
        self.cost[a * self.n_units + s]
    }

    /// The landings of column `(a, s)`.
    #[inline]
    pub(crate) fn landing(&self, a: usize, s: usize) -> &[(u32, f64)] {
        let c = a * self.n_units + s;
        &self.landing[self.start[c]..self.start[c + 1]]
    }

    /// `M_a(s', s)` as a dense column (tests and inspection).
    pub(crate) fn column(&self, a: usize, s: usize) -> Vec<f64> {
        let mut out = vec![0.0; self.n_units];
        for &(j, m) in self.landing(a, s) {
            out[j as usize] = m;
        }
        out
    }

    /// The same landings with the costs `cost` (`C_a(s)` at `a * N + s`).
    pub(crate) fn with_costs(&self, cost: Vec<f64>) -> Self {
        assert_eq!(cost.len(), self.cost.len(), "a cost per action and unit");
        Self {
            cost,
            ..self.clone()
        }
    }

    /// The chain from its columns in cell order (`a * N + s`).
    fn from_columns(n_units: usize, columns: impl IntoIterator<Item = Column>) -> Self {
        let (mut cost, mut start, mut landing) = (Vec::new(), vec![0], Vec::new());
        for column in columns {
            cost.push(column.cost);
            landing.extend(column.landing);
            start.push(landing.len());
        }
        Self {
            n_units,
            cost,
            start,
            landing,
        }
    }

    /// The chain of `n_units` states (units, or a point chain's points) from
    /// its columns in cell order (`a * N + s`), each a cost and its landings
    /// in any order (one state's landings are added up).
    pub(crate) fn from_landings(
        n_units: usize,
        columns: impl IntoIterator<Item = (f64, Vec<(u32, f64)>)>,
    ) -> Self {
        Self::from_columns(
            n_units,
            columns.into_iter().map(|(cost, landing)| {
                let mut column = Column {
                    cost,
                    landing,
                    points: 0,
                };
                column.merge();
                column
            }),
        )
    }

    /// This chain mixed with `counted` column by column: weight
    /// `W / (W + support)` on the counted column of `(a, s)` (see the module),
    /// `W` from `stats`; `costs` are the units' goal costs.
    pub(crate) fn blend(
        &self,
        counted: &MarkovChain,
        stats: &ReadoutStats,
        costs: &[f64],
        discount: f64,
        at_end: AtEnd,
        support: f64,
    ) -> Self {
        let n = self.n_units;
        let entering = value::Entering::new(counted, costs, discount, None, at_end);
        let columns = (0..self.n_actions() * n).map(|cell| {
            let (a, s) = (cell / n, cell % n);
            let w = stats.weight(a, s);
            let alpha = w / (w + support);
            let mut out = Column {
                cost: (1.0 - alpha) * self.cost(a, s),
                landing: self
                    .landing(a, s)
                    .iter()
                    .map(|&(j, m)| (j, (1.0 - alpha) * m))
                    .collect(),
                points: 0,
            };
            if alpha > 0.0 {
                let p = counted.column(a, s);
                let kept: f64 = p
                    .iter()
                    .filter(|&&q| q >= BLEND_FLOOR)
                    .map(|&q| f64::from(q))
                    .sum();
                for (j, &q) in p.iter().enumerate() {
                    if q >= BLEND_FLOOR {
                        let share = alpha * f64::from(q) / kept;
                        out.cost += share * entering.cost[j];
                        out.landing.push((j as u32, share * entering.discount[j]));
                    }
                }
                out.merge();
            }
            out
        });
        Self::from_columns(n, columns.collect::<Vec<_>>())
    }
}

/// One column while it is built: its cost and landings (unsorted until
/// [`Column::merge`]).
#[derive(Clone, Debug, Default)]
struct Column {
    cost: f64,
    landing: Vec<(u32, f64)>,
    /// The points it was synthesised from.
    points: usize,
}

impl Column {
    /// Sorts the landings by unit and adds up those of one unit.
    fn merge(&mut self) {
        self.landing.sort_unstable_by_key(|&(j, _)| j);
        let mut merged: Vec<(u32, f64)> = Vec::with_capacity(self.landing.len());
        for &(j, m) in &self.landing {
            match merged.last_mut() {
                Some(last) if last.0 == j => last.1 += m,
                _ => merged.push((j, m)),
            }
        }
        self.landing = merged;
    }
}

/// What a chain is synthesised on and for.
pub(crate) struct Imagined<'a> {
    /// The continuous readout the points are stepped by.
    pub(crate) predictor: Predictor<'a>,
    /// The readouts' statistics (each unit's data, for its draws).
    pub(crate) stats: &'a ReadoutStats,
    pub(crate) n_actions: usize,
    /// The target planned for, and the goal's precisions.
    pub(crate) target: &'a [f32],
    pub(crate) precision: &'a [f32],
    /// `beta` per readout step.
    pub(crate) discount: f64,
    /// What an episode's end costs, and the learned `tau_s` if any.
    pub(crate) at_end: AtEnd,
    pub(crate) ends: Option<&'a [f32]>,
    /// `kappa`, added to every step's goal distance (the value planner's
    /// step cost).
    pub(crate) step_cost: f64,
    /// The readout that takes the action as an input, where the model has
    /// one: what a synthesis with `action_input` steps by.
    pub(crate) inputs: Option<Inputs<'a>>,
}

/// The readout on `(u, v)` and the continuous action `v_a` of each action.
#[derive(Clone)]
pub(crate) struct Inputs<'a> {
    pub(crate) predictor: Predictor<'a>,
    /// `v_a` at `[a * M..(a + 1) * M]`.
    pub(crate) values: &'a [f64],
}

impl Inputs<'_> {
    /// `v_a`.
    fn value(&self, a: usize, n_actions: usize) -> &[f64] {
        let m = self.values.len() / n_actions;
        &self.values[a * m..(a + 1) * m]
    }

    /// One step under action `a` of `n_actions`: `u' = u + D(u, v_a)` into
    /// `out` (see [`Predictor::step_input`]).
    pub(crate) fn step(
        &self,
        u: &[f32],
        a: usize,
        n_actions: usize,
        scratch: &mut PredictorScratch,
        out: &mut [f32],
    ) -> bool {
        self.predictor
            .step_input(u, self.value(a, n_actions), scratch, out)
    }
}

/// A chain synthesised by `synthesis` (see the module), every unit's points
/// (rows of D, flat, unit by unit) and the unit of each point.
pub(crate) fn synthesise(
    on: &Imagined<'_>,
    synthesis: &Synthesis,
) -> (SemiChain, Vec<f32>, Vec<usize>) {
    let som = on.predictor.som;
    let n = som.grid().len();
    let d = som.dim();
    let threads = std::thread::available_parallelism()
        .map_or(1, std::num::NonZeroUsize::get)
        .min(n);
    let per = n.div_ceil(threads);
    // Each thread synthesises the columns of a range of units, every action.
    let parts: Vec<(Vec<Vec<Column>>, Vec<f32>)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..n)
            .step_by(per)
            .map(|first| {
                scope.spawn(move || {
                    let mut worker = Worker::new(on, synthesis);
                    let (mut columns, mut points) = (Vec::new(), Vec::new());
                    for s in first..(first + per).min(n) {
                        let xs = worker.points(s);
                        columns.push(
                            (0..on.n_actions)
                                .map(|a| worker.column(s, a, &xs))
                                .collect(),
                        );
                        points.extend_from_slice(&xs);
                    }
                    (columns, points)
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a synthesis thread panicked"))
            .collect()
    });
    let mut by_unit: Vec<Vec<Column>> = Vec::with_capacity(n);
    let (mut points, mut units) = (Vec::new(), Vec::new());
    for (columns, xs) in parts {
        by_unit.extend(columns);
        points.extend(xs);
    }
    for (s, columns) in by_unit.iter().enumerate() {
        units.extend(std::iter::repeat_n(s, columns[0].points));
    }
    debug_assert_eq!(points.len(), units.len() * d);
    // Cell order is a * N + s.
    let columns = (0..on.n_actions).flat_map(|a| {
        let by_unit = &by_unit;
        (0..n).map(move |s| by_unit[s][a].clone())
    });
    (SemiChain::from_columns(n, columns), points, units)
}

/// Every unit's points (see [`Worker::points`]) by `synthesis`, unit by
/// unit (rows of D, flat), and the unit of each.
pub(crate) fn points_of(on: &Imagined<'_>, synthesis: &Synthesis) -> (Vec<f32>, Vec<usize>) {
    let d = on.predictor.som.dim();
    let mut worker = Worker::new(on, synthesis);
    let (mut points, mut units) = (Vec::new(), Vec::new());
    for s in 0..on.predictor.som.grid().len() {
        let xs = worker.points(s);
        units.extend(std::iter::repeat_n(s, xs.len() / d));
        points.extend(xs);
    }
    (points, units)
}

/// Every unit's points by the default synthesis: the starts of a hybrid on
/// the counted chain.
pub(crate) fn unit_points(on: &Imagined<'_>) -> (Vec<f32>, Vec<usize>) {
    let synthesis = Synthesis {
        hold: DEFAULT_HOLD,
        max_hold: DEFAULT_HOLD,
        samples: DEFAULT_CHAIN_SAMPLES,
        blend: None,
        seed: 0,
        action_input: false,
    };
    points_of(on, &synthesis)
}

/// How a point is followed under a held action (see the module): what it
/// is stepped by and what its steps cost. The synthesis of a chain and the
/// point chain's decisions (`planner/points.rs`) follow the same way.
pub(crate) struct Follow<'a> {
    pub(crate) predictor: &'a Predictor<'a>,
    /// The readout on `(u, v)` to step by instead of each action's own.
    pub(crate) inputs: Option<&'a Inputs<'a>>,
    pub(crate) n_actions: usize,
    pub(crate) target: &'a [f32],
    pub(crate) precision: &'a [f32],
    /// `beta` per readout step.
    pub(crate) discount: f64,
    /// `S`: the cost multiple of an end.
    pub(crate) stay: f64,
    pub(crate) ends: Option<&'a [f32]>,
    /// `kappa`.
    pub(crate) step_cost: f64,
    /// `h` and `H`.
    pub(crate) hold: usize,
    pub(crate) max_hold: usize,
}

/// `S` of [`super::value`]: what an end costs, in units of its state's cost.
pub(crate) fn end_multiple(at_end: AtEnd, discount: f64) -> f64 {
    match at_end {
        AtEnd::Stay => 1.0 / (1.0 - discount),
        AtEnd::Stop => 0.0,
    }
}

impl<'a> Follow<'a> {
    /// The follow of a synthesis on `on`.
    pub(crate) fn of(on: &'a Imagined<'a>, synthesis: &Synthesis) -> Self {
        debug_assert!(
            !synthesis.action_input || on.inputs.is_some(),
            "a model without action values refuses action_input before a chain is synthesised"
        );
        Self {
            predictor: &on.predictor,
            inputs: on.inputs.as_ref().filter(|_| synthesis.action_input),
            n_actions: on.n_actions,
            target: on.target,
            precision: on.precision,
            discount: on.discount,
            stay: end_multiple(on.at_end, on.discount),
            ends: on.ends,
            step_cost: on.step_cost,
            hold: synthesis.hold,
            max_hold: synthesis.max_hold,
        }
    }

    /// Follows the point `x` of unit `s` under action `a` (see the module):
    /// its discounted cost, landing unit and discounted surviving mass; the
    /// landing state is left in `buffers.current`.
    pub(crate) fn follow(
        &self,
        buffers: &mut FollowScratch,
        s: usize,
        a: usize,
        x: &[f32],
    ) -> (f64, usize, f64) {
        buffers.current.copy_from_slice(x);
        let (mut cost, mut mass, mut discount) = (0.0, 1.0f64, 1.0f64);
        let mut unit = s;
        for step in 1..=self.max_hold {
            let FollowScratch {
                scratch,
                current,
                next,
            } = buffers;
            match self.inputs {
                Some(inputs) => inputs.step(current, a, self.n_actions, scratch, next),
                None => self.predictor.step_from(current, unit, a, scratch, next),
            };
            if !next.iter().all(|v| v.is_finite()) {
                // A prediction that left the numbers: stay where it was.
                break;
            }
            unit = self.predictor.som.winner(next, &mut scratch.distances);
            let tau = self.ends.map_or(0.0, |t| f64::from(t[unit]));
            let c = weighted_distance(next, self.target, self.precision) + self.step_cost;
            cost += discount * mass * c * (1.0 - tau + tau * self.stay);
            mass *= 1.0 - tau;
            discount *= self.discount;
            std::mem::swap(current, next);
            if (step >= self.hold && unit != s) || mass <= 0.0 {
                break;
            }
        }
        (cost, unit, discount * mass)
    }
}

/// The buffers of a [`Follow`]; `current` holds the landing state after one.
#[derive(Clone, Debug)]
pub(crate) struct FollowScratch {
    scratch: PredictorScratch,
    pub(crate) current: Vec<f32>,
    next: Vec<f32>,
}

impl FollowScratch {
    pub(crate) fn new(som: &Som) -> Self {
        Self {
            scratch: PredictorScratch::new(som),
            current: vec![0.0; som.dim()],
            next: vec![0.0; som.dim()],
        }
    }

    /// The winner search's buffer.
    pub(crate) fn distances(&mut self) -> &mut Vec<f32> {
        &mut self.scratch.distances
    }
}

/// One thread's buffers.
struct Worker<'a> {
    on: &'a Imagined<'a>,
    synthesis: &'a Synthesis,
    follow: Follow<'a>,
    buffers: FollowScratch,
    mean: Vec<f64>,
    cov: Vec<f64>,
}

impl<'a> Worker<'a> {
    fn new(on: &'a Imagined<'a>, synthesis: &'a Synthesis) -> Self {
        let d = on.predictor.som.dim();
        Self {
            on,
            synthesis,
            follow: Follow::of(on, synthesis),
            buffers: FollowScratch::new(on.predictor.som),
            mean: vec![0.0; d],
            cov: vec![0.0; d * d],
        }
    }

    /// Unit `s`'s points: its codebook vector, then draws from a normal with
    /// the mean and covariance of the unit's data (pooled over actions) that
    /// `s` wins, until `samples` points or [`DRAWS_PER_POINT`] draws per
    /// point. A unit without data has its codebook vector only.
    fn points(&mut self, s: usize) -> Vec<f32> {
        let som = self.on.predictor.som;
        let d = som.dim();
        let samples = self.synthesis.samples;
        let mut points = vec![0.0f32; d];
        som.unit_into(s, &mut points);
        let weight = self.on.stats.unit_moments(s, &mut self.mean, &mut self.cov);
        if samples == 1 || weight <= 0.0 {
            return points;
        }
        let root = cholesky(&self.cov, d);
        let mut rng = Random::new(unit_seed(self.synthesis.seed, s));
        let (mut z, mut x) = (vec![0.0f64; d], vec![0.0f32; d]);
        for _ in 0..(samples - 1) * DRAWS_PER_POINT {
            if points.len() == samples * d {
                break;
            }
            z.iter_mut().for_each(|v| *v = rng.normal());
            for i in 0..d {
                let spread: f64 = (0..=i).map(|k| root[i * d + k] * z[k]).sum();
                x[i] = (self.mean[i] + spread) as f32;
            }
            if x.iter().all(|v| v.is_finite()) && som.winner(&x, self.buffers.distances()) == s {
                points.extend_from_slice(&x);
            }
        }
        points
    }

    /// Column `(a, s)` from unit `s`'s points `xs`.
    fn column(&mut self, s: usize, a: usize, xs: &[f32]) -> Column {
        let d = self.on.predictor.som.dim();
        let share = 1.0 / (xs.len() / d) as f64;
        let mut column = Column {
            points: xs.len() / d,
            ..Column::default()
        };
        for x in xs.chunks_exact(d) {
            let (cost, landing, mass) = self.follow.follow(&mut self.buffers, s, a, x);
            column.cost += share * cost;
            if mass > 0.0 {
                column.landing.push((landing as u32, share * mass));
            }
        }
        column.merge();
        column
    }
}

/// The seed of unit `s`'s draws.
fn unit_seed(seed: u64, s: usize) -> u64 {
    seed ^ (s as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// The lower Cholesky factor `L` (row-major D x D) of the covariance `cov`,
/// directions without spread (a pivot at or below 1e-12 of the largest
/// variance) left at zero.
fn cholesky(cov: &[f64], d: usize) -> Vec<f64> {
    let scale = (0..d).map(|i| cov[i * d + i]).fold(0.0f64, f64::max);
    let tiny = scale * 1e-12;
    let mut l = vec![0.0f64; d * d];
    for j in 0..d {
        let pivot = cov[j * d + j] - (0..j).map(|k| l[j * d + k] * l[j * d + k]).sum::<f64>();
        if pivot.is_nan() || pivot <= tiny {
            continue;
        }
        let root = pivot.sqrt();
        l[j * d + j] = root;
        for i in j + 1..d {
            let v = cov[i * d + j] - (0..j).map(|k| l[i * d + k] * l[j * d + k]).sum::<f64>();
            l[i * d + j] = v / root;
        }
    }
    l
}

/// The value planner's tables on a synthesised chain: the fixed point of
/// `V(s) = min_a C_a(s) + sum_s' M_a(s', s) V(s')` by the Gauss-Seidel sweeps
/// of the counted chain's value iteration, each unit's self-landing solved
/// exactly, `V(s) = min_a (C_a(s) + r_a) / (1 - M_a(s, s))` with
/// `r_a = sum_{s' != s} M_a(s', s) V(s')`. Every column sums to at most
/// `discount`, so the same contraction bound holds. Starts from `start` (a
/// refresh) or `min_a C_a(s) / (1 - discount)`.
pub(super) fn semi_fixed_point(chain: &SemiChain, discount: f64, start: Option<&[f64]>) -> Tables {
    let (n, k) = (chain.n_units(), chain.n_actions());
    let mut values = start.map_or_else(
        || {
            (0..n)
                .map(|s| {
                    (0..k)
                        .map(|a| chain.cost(a, s))
                        .fold(f64::INFINITY, f64::min)
                })
                .map(|c| c / (1.0 - discount))
                .collect()
        },
        <[f64]>::to_vec,
    );
    let sweeps = value::gauss_seidel(&mut values, discount, |s, values| {
        let mut best = f64::INFINITY;
        for a in 0..k {
            let (mut stay, mut rest) = (0.0, chain.cost(a, s));
            for &(j, m) in chain.landing(a, s) {
                if j as usize == s {
                    stay = m;
                } else {
                    rest += m * values[j as usize];
                }
            }
            best = best.min(rest / (1.0 - stay));
        }
        best
    });
    let mut q = vec![0.0; k * n];
    for (a, row) in q.chunks_exact_mut(n).enumerate() {
        for (s, q) in row.iter_mut().enumerate() {
            *q = chain.cost(a, s)
                + chain
                    .landing(a, s)
                    .iter()
                    .map(|&(j, m)| m * values[j as usize])
                    .sum::<f64>();
        }
    }
    value::greedy_tables(q, values, sweeps)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_synthesis_checks_its_parameters() {
        let ok = Synthesis {
            hold: 2,
            max_hold: 2,
            samples: 16,
            blend: None,
            seed: 0,
            action_input: false,
        };
        assert!(ok.check().is_ok());
        for bad in [
            Synthesis { hold: 0, ..ok },
            Synthesis { max_hold: 1, ..ok },
            Synthesis {
                max_hold: MAX_HOLD + 1,
                ..ok
            },
            Synthesis { samples: 0, ..ok },
            Synthesis {
                blend: Some(0.0),
                ..ok
            },
            Synthesis {
                blend: Some(f64::INFINITY),
                ..ok
            },
        ] {
            assert!(bad.check().is_err(), "{bad:?}");
        }
    }

    #[test]
    fn the_cholesky_factor_reproduces_the_covariance_and_skips_flat_directions() {
        let cov = [4.0, 2.0, 0.0, 2.0, 5.0, 0.0, 0.0, 0.0, 0.0];
        let l = cholesky(&cov, 3);
        for i in 0..3 {
            for k in 0..3 {
                let v: f64 = (0..3).map(|j| l[i * 3 + j] * l[k * 3 + j]).sum();
                assert!((v - cov[i * 3 + k]).abs() < 1e-12, "{l:?}");
            }
        }
        assert_eq!(l[8], 0.0);
    }

    #[test]
    fn columns_merge_their_landings_by_unit() {
        let mut c = Column {
            cost: 1.0,
            landing: vec![(3, 0.25), (1, 0.5), (3, 0.125)],
            points: 3,
        };
        c.merge();
        assert_eq!(c.landing, vec![(1, 0.5), (3, 0.375)]);
    }
}
