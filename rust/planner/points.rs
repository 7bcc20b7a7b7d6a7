//! The value planner on a chain of points: values at every point a readout
//! chain steps, not only at every unit.
//!
//! A readout chain (`planner/chain.rs`) averages its points' outcomes into
//! one column per unit, so its values and its policy are as coarse as the
//! map's cells: a pendulum's swing is timed to the cell, not to the state.
//! With `chain = "points"` the points themselves are the chain's states.
//! Each point `x_i` of the synthesis (every unit's codebook vector and
//! draws from its data) is followed under each action `a` as a readout
//! chain follows it (held `h` to `H` readout steps, by each action's own
//! readout or, with `action_input`, by the readout on `(u, v_a)`; a
//! decision and a plan step the same one), to a landing state
//! `y_a(x_i)` with the discounted cost `C_a(x_i)` paid on the way and the
//! discounted surviving mass `m_a(x_i)`. A landing's value is Shepard's
//! interpolation over its `k` nearest points in the recognition metric:
//!
//! ```text
//! V~(y)      = sum_{j in N_k(y)} w_j(y) V(x_j),
//! w_j(y)     = d_j(y)^-1 / sum_{j' in N_k(y)} d_j'(y)^-1,   d_j(y) = sum_i lambda_i (y_i - x_j,i)^2,
//! Q(x_i, a)  = C_a(x_i) + m_a(x_i) V~(y_a(x_i)),            V(x_i) = min_a Q(x_i, a)
//! ```
//!
//! (a landing on a point, `d_j = 0`, takes that point's value alone;
//! neighbours at equal distance are taken by index; a point whose first
//! readout step leaves the numbers stays where it is, `C = c(x_i)`,
//! `m = beta`). That is a discounted
//! semi-Markov chain on the points, `M_a(j, i) = m_a(x_i) w_j(y_a(x_i))`,
//! whose columns sum to at most `beta`: the readout chain's value iteration
//! solves it. A decision from a state `u` follows `u` the same way from its
//! winner and takes `argmin_a C_a(u) + m_a(u) V~(y_a(u))` (the lowest action
//! on ties); the unit tables (values, action values and policy) are these
//! at every unit's codebook vector, followed from its own unit (a codebook
//! vector that another unit's equals is decided from that one's). The chain's resolution is the points',
//! `samples` per unit, which costs a nearest-neighbour search per landing
//! ([`KdTree`]) at compile and at every decision.

use super::chain::{Follow, FollowScratch, SemiChain, semi_fixed_point};
use super::goal::weighted_distance;
use super::value;
use super::{Tables, greedy};
use crate::som::Som;

/// The points a landing's value is read from when none are given.
pub const DEFAULT_POINT_NEIGHBOURS: usize = 16;

/// Most landings a point chain may hold (units x points per unit x actions
/// x neighbours): about a gigabyte.
pub const MAX_POINT_LANDINGS: usize = 1 << 26;

/// A column of the chain while it is built: `C_a(x_i)` and the weighted
/// landings `(j, M_a(j, i))`.
type Column = (f64, Vec<(u32, f64)>);

/// Points a leaf of the tree holds.
const LEAF: usize = 8;

/// A static k-d tree over points in a weighted metric
/// `d(x, y) = sum_i lambda_i (x_i - y_i)^2`: the median of the widest
/// (weighted) coordinate splits each range, kept in place in `order`.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct KdTree {
    dim: usize,
    /// Rows of D, in the points' own order.
    points: Vec<f32>,
    weights: Vec<f64>,
    /// The points' indices in tree order.
    order: Vec<u32>,
    /// The coordinate split at each range's middle position.
    split: Vec<u32>,
}

impl KdTree {
    /// The tree of `points` (rows of `weights.len()`) in the metric of `weights`.
    pub(crate) fn new(points: Vec<f32>, weights: &[f32]) -> Self {
        let dim = weights.len();
        let n = points.len() / dim;
        let mut tree = Self {
            dim,
            points,
            weights: weights.iter().map(|&w| f64::from(w)).collect(),
            order: (0..n as u32).collect(),
            split: vec![0; n],
        };
        let (mut order, mut split) = (
            std::mem::take(&mut tree.order),
            std::mem::take(&mut tree.split),
        );
        tree.build(&mut order, &mut split);
        tree.order = order;
        tree.split = split;
        tree
    }

    /// Number of points.
    pub(crate) fn len(&self) -> usize {
        self.order.len()
    }

    /// Point `i`.
    pub(crate) fn point(&self, i: usize) -> &[f32] {
        &self.points[i * self.dim..(i + 1) * self.dim]
    }

    fn build(&self, order: &mut [u32], split: &mut [u32]) {
        if order.len() <= LEAF {
            return;
        }
        let widest = (0..self.dim)
            .map(|c| {
                let (lo, hi) =
                    order
                        .iter()
                        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &i| {
                            let x = self.point(i as usize)[c];
                            (lo.min(x), hi.max(x))
                        });
                self.weights[c] * f64::from(hi - lo).powi(2)
            })
            .enumerate()
            .fold((0, f64::NEG_INFINITY), |best, (c, w)| {
                if w > best.1 { (c, w) } else { best }
            })
            .0;
        let mid = order.len() / 2;
        order.select_nth_unstable_by(mid, |&a, &b| {
            let (x, y) = (
                self.point(a as usize)[widest],
                self.point(b as usize)[widest],
            );
            x.total_cmp(&y).then(a.cmp(&b))
        });
        split[mid] = widest as u32;
        let (left, rest) = order.split_at_mut(mid);
        let (left_split, rest_split) = split.split_at_mut(mid);
        self.build(left, left_split);
        self.build(&mut rest[1..], &mut rest_split[1..]);
    }

    /// The `k` points nearest `q` into `out` as `(distance, index)`, nearest
    /// first (equal distances by index).
    pub(crate) fn nearest(&self, q: &[f32], k: usize, out: &mut Vec<(f64, u32)>) {
        out.clear();
        if k > 0 {
            self.search(0, self.len(), q, k, out);
        }
    }

    fn search(&self, lo: usize, hi: usize, q: &[f32], k: usize, out: &mut Vec<(f64, u32)>) {
        if hi - lo <= LEAF {
            for &i in &self.order[lo..hi] {
                self.consider(i, q, k, out);
            }
            return;
        }
        let mid = lo + (hi - lo) / 2;
        let p = self.order[mid];
        self.consider(p, q, k, out);
        let c = self.split[mid] as usize;
        let diff = f64::from(q[c]) - f64::from(self.point(p as usize)[c]);
        let (near, far) = if diff <= 0.0 {
            ((lo, mid), (mid + 1, hi))
        } else {
            ((mid + 1, hi), (lo, mid))
        };
        self.search(near.0, near.1, q, k, out);
        let bound = self.weights[c] * diff * diff;
        if out.len() < k || out.last().is_some_and(|w| bound <= w.0) {
            self.search(far.0, far.1, q, k, out);
        }
    }

    fn consider(&self, i: u32, q: &[f32], k: usize, out: &mut Vec<(f64, u32)>) {
        let d: f64 = self
            .point(i as usize)
            .iter()
            .zip(q)
            .zip(&self.weights)
            .map(|((&x, &y), &w)| w * (f64::from(x) - f64::from(y)).powi(2))
            .sum();
        let entry = (d, i);
        if out.len() == k && out.last().is_some_and(|w| !lower(entry, *w)) {
            return;
        }
        let at = out.partition_point(|&w| lower(w, entry));
        out.insert(at, entry);
        out.truncate(k);
    }
}

/// Whether `a` comes before `b`: nearer, or as near with a lower index.
fn lower(a: (f64, u32), b: (f64, u32)) -> bool {
    a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).is_lt()
}

/// Shepard's weights `w_j(y)` of the nearest points `nearest` (see the
/// module) into `out` as `(j, w_j)`: the nearest alone where it is at
/// distance 0 or the weights are not numbers.
fn shepard(nearest: &[(f64, u32)], out: &mut Vec<(u32, f64)>) {
    out.clear();
    let total: f64 = nearest.iter().map(|&(d, _)| 1.0 / d).sum();
    if nearest[0].0 > 0.0 && total.is_finite() && total > 0.0 {
        out.extend(nearest.iter().map(|&(d, j)| (j, 1.0 / d / total)));
    } else {
        out.push((nearest[0].1, 1.0));
    }
}

/// The points' values and what a decision reads them with.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct PointValues {
    tree: KdTree,
    /// `V(x_i)`, in the points' order.
    values: Vec<f64>,
    /// `k`.
    neighbours: usize,
    /// The learned `tau_s` the follows weigh by.
    ends: Option<Vec<f32>>,
}

/// A decision's buffers.
#[derive(Clone, Debug)]
pub(crate) struct PointScratch {
    follow: FollowScratch,
    nearest: Vec<(f64, u32)>,
    weights: Vec<(u32, f64)>,
}

impl PointScratch {
    pub(crate) fn new(som: &Som) -> Self {
        Self {
            follow: FollowScratch::new(som),
            nearest: Vec::new(),
            weights: Vec::new(),
        }
    }
}

/// What a point's or a state's follow under `a` leads to: `C_a`, and the
/// landing's Shepard weights times `m_a` into `landing`.
fn outcome(
    follow: &Follow<'_>,
    tree: &KdTree,
    neighbours: usize,
    scratch: &mut PointScratch,
    (s, a, x): (usize, usize, &[f32]),
    landing: &mut Vec<(u32, f64)>,
) -> f64 {
    let (mut cost, _, mut mass) = follow.follow(&mut scratch.follow, s, a, x);
    landing.clear();
    if mass > follow.discount {
        // Not one step was predicted (the readout left the numbers at once):
        // the point stays where it is and pays its own cost, as an untrained
        // column of the value planner stays at its unit.
        cost = weighted_distance(x, follow.target, follow.precision) + follow.step_cost;
        mass = follow.discount;
    }
    if mass > 0.0 {
        tree.nearest(&scratch.follow.current, neighbours, &mut scratch.nearest);
        shepard(&scratch.nearest, landing);
        landing.iter_mut().for_each(|(_, w)| *w *= mass);
    }
    cost
}

impl PointValues {
    /// The chain on `points` (rows of D) of units `units`, followed by
    /// `follow` and read through `neighbours` points in the metric of
    /// `weights`, solved to its fixed point with `discount`; with the unit
    /// tables of `som` (see the module).
    pub(crate) fn compile(
        follow: &Follow<'_>,
        som: &Som,
        points: Vec<f32>,
        units: &[usize],
        neighbours: usize,
        discount: f64,
    ) -> (Self, Tables) {
        let n_actions = follow.n_actions;
        let ones = vec![1.0; som.dim()];
        let tree = KdTree::new(points, som.weights().unwrap_or(&ones));
        let p = tree.len();
        let neighbours = neighbours.min(p);
        let threads = std::thread::available_parallelism()
            .map_or(1, std::num::NonZeroUsize::get)
            .min(p.max(1));
        let per = p.div_ceil(threads).max(1);
        // Each thread follows a range of points under every action.
        let parts: Vec<Vec<Vec<Column>>> = std::thread::scope(|scope| {
            let handles: Vec<_> = (0..p)
                .step_by(per)
                .map(|first| {
                    let tree = &tree;
                    scope.spawn(move || {
                        let mut scratch = PointScratch::new(som);
                        (0..n_actions)
                            .map(|a| {
                                (first..(first + per).min(p))
                                    .map(|i| {
                                        let mut landing = Vec::new();
                                        let at = (units[i], a, tree.point(i));
                                        let cost = outcome(
                                            follow,
                                            tree,
                                            neighbours,
                                            &mut scratch,
                                            at,
                                            &mut landing,
                                        );
                                        (cost, landing)
                                    })
                                    .collect()
                            })
                            .collect()
                    })
                })
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("a point chain thread panicked"))
                .collect()
        });
        // Cell order is a * P + i.
        let mut parts = parts;
        let mut columns = Vec::with_capacity(n_actions * p);
        for a in 0..n_actions {
            for part in &mut parts {
                columns.append(&mut part[a]);
            }
        }
        let chain = SemiChain::from_landings(p, columns);
        let solved = semi_fixed_point(&chain, discount, None);
        let this = Self {
            tree,
            values: solved.values,
            neighbours,
            ends: follow.ends.map(<[f32]>::to_vec),
        };
        let n = som.grid().len();
        let (mut scratch, mut q, mut unit) = (
            PointScratch::new(som),
            vec![0.0; n_actions * n],
            vec![0.0f32; som.dim()],
        );
        let mut row = vec![0.0; n_actions];
        for s in 0..n {
            som.unit_into(s, &mut unit);
            this.q_values_from(follow, s, &unit, &mut scratch, &mut row);
            for (a, v) in row.iter().enumerate() {
                q[a * n + s] = *v;
            }
        }
        (
            this,
            value::greedy_tables(q, vec![0.0; n], solved.iterations),
        )
    }

    /// `Q(u, a)` for every action into `q`, `u` of unit `s` (see the module).
    fn q_values_from(
        &self,
        follow: &Follow<'_>,
        s: usize,
        u: &[f32],
        scratch: &mut PointScratch,
        q: &mut [f64],
    ) {
        let mut landing = std::mem::take(&mut scratch.weights);
        for (a, out) in q.iter_mut().enumerate() {
            let cost = outcome(
                follow,
                &self.tree,
                self.neighbours,
                scratch,
                (s, a, u),
                &mut landing,
            );
            *out = cost
                + landing
                    .iter()
                    .map(|&(j, w)| w * self.values[j as usize])
                    .sum::<f64>();
        }
        scratch.weights = landing;
    }

    /// The decision from state `u` (see the module), `q` one per action.
    pub(crate) fn act(
        &self,
        follow: &Follow<'_>,
        u: &[f32],
        scratch: &mut PointScratch,
        q: &mut [f64],
    ) -> usize {
        let s = follow.predictor.som.winner(u, scratch.follow.distances());
        self.q_values_from(follow, s, u, scratch, q);
        let (mut choice, mut best) = ([0u8], [0.0]);
        greedy(q, 1, &mut choice, &mut best);
        usize::from(choice[0])
    }

    /// `V(x_i)` for every point.
    pub(crate) fn values(&self) -> &[f64] {
        &self.values
    }

    /// The points, rows of D in their order.
    pub(crate) fn points(&self) -> &[f32] {
        &self.tree.points
    }

    /// The learned `tau_s` the follows weigh by.
    pub(crate) fn ends(&self) -> Option<&[f32]> {
        self.ends.as_deref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tree_finds_the_nearest_points_of_a_brute_force_search() {
        let mut rng = crate::rng::Random::new(7);
        let d = 3;
        let mut points: Vec<f32> = (0..500 * d).map(|_| rng.normal() as f32).collect();
        // Repeated points tie: they are taken by index.
        let repeated = points[..10 * d].to_vec();
        points.extend(repeated);
        let weights = [1.0f32, 4.0, 0.25];
        let tree = KdTree::new(points.clone(), &weights);
        let mut out = Vec::new();
        for t in 0..50 {
            let q: Vec<f32> = if t < 10 {
                points[t * d..(t + 1) * d].to_vec()
            } else {
                (0..d).map(|_| rng.normal() as f32 * 1.5).collect()
            };
            let mut brute: Vec<(f64, u32)> = points
                .chunks_exact(d)
                .enumerate()
                .map(|(i, x)| {
                    let dist = x
                        .iter()
                        .zip(&q)
                        .zip(&weights)
                        .map(|((&a, &b), &w)| f64::from(w) * (f64::from(a) - f64::from(b)).powi(2))
                        .sum();
                    (dist, i as u32)
                })
                .collect();
            brute.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            for k in [1, 5, 16] {
                tree.nearest(&q, k, &mut out);
                assert_eq!(out, brute[..k].to_vec(), "query {t}, k {k}");
            }
        }
    }

    #[test]
    fn the_tree_breaks_lattice_ties_by_index_and_ignores_unweighted_coordinates() {
        // A 6 x 6 x 6 lattice: many points at equal distance from a lattice query.
        let points: Vec<f32> = (0..216)
            .flat_map(|i| [(i % 6) as f32, ((i / 6) % 6) as f32, (i / 36) as f32])
            .collect();
        let weights = [1.0f32, 0.0, 2.0];
        let tree = KdTree::new(points.clone(), &weights);
        let mut out = Vec::new();
        for q in [[2.0f32, 3.0, 1.0], [0.5, 0.0, 2.5], [5.0, 5.0, 5.0]] {
            let mut brute: Vec<(f64, u32)> = points
                .chunks_exact(3)
                .enumerate()
                .map(|(i, x)| {
                    let d = (0..3)
                        .map(|c| f64::from(weights[c]) * f64::from(x[c] - q[c]).powi(2))
                        .sum();
                    (d, i as u32)
                })
                .collect();
            brute.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            for k in [1, 7, 40, 216, 300] {
                tree.nearest(&q, k, &mut out);
                assert_eq!(out, brute[..k.min(216)].to_vec(), "query {q:?}, k {k}");
            }
        }
    }

    #[test]
    fn shepard_weights_sum_to_one_and_a_point_on_a_point_takes_it_alone() {
        let mut out = Vec::new();
        shepard(&[(1.0, 3), (3.0, 1)], &mut out);
        assert_eq!(out, vec![(3, 0.75), (1, 0.25)]);
        shepard(&[(0.0, 2), (1.0, 0)], &mut out);
        assert_eq!(out, vec![(2, 1.0)]);
    }
}
