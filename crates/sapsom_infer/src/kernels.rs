//! The winner search, the one copy the main crate (`sapsom_rs`) and every
//! decision share.
//!
//! The codebook is stored feature-major (column-major N x D):
//! `codebook[i * N + j]` is feature `i` of unit `j`, so each feature is a
//! contiguous run over the units and the distance loops run over units in
//! vector lanes.
//!
//! The squared distance of unit `j` to a state `u` is
//!
//! ```text
//! d_j(u) = sum_i lambda_i (u_i - w_j,i)^2      (lambda_i = 1: Euclidean)
//! ```
//!
//! accumulated in f32 feature by feature, in the order `i = 0 .. D-1`, from 0;
//! features of weight 0 are skipped. The winner is `argmin_j d_j(u)`, ties to
//! the lowest index; when the smallest f32 distance is not finite (a square
//! overflowed, for inputs beyond about 1e19) it is recomputed in f64.
//!
//! On x86-64, [`winner`] is one fused pass: for each chunk of 4 units (SSE2,
//! the x86-64 baseline, so also without `std`) or 8 units (AVX2) the
//! distances `d_j` stay in a vector register, summed over all features, and
//! update a running per-lane minimum and index (`d_j < best`, so each lane
//! keeps its first minimum); the lanes are merged by (value, index), which
//! sends ties to the lowest unit, and the last `N mod lanes` units are
//! searched in scalar code. Up to 4 features (of nonzero weight) are
//! unrolled, with `u_i` and `lambda_i` in registers. Elsewhere the search is
//! blocked: the distances of [`BLOCK`] units at a time into a stack buffer,
//! then [`argmin`] over it.
//!
//! With the `std` feature the entry points run an AVX2 copy on x86-64 CPUs
//! that have it (detected at run time); without it they use the baseline
//! target's instructions (SSE2 on x86-64), or AVX2 when the build enables it.
//! No copy uses fused multiply-add, and each adds the same terms in the same
//! order, so every copy gives the same bits.

/// Units whose distances the blocked search (the portable path) computes
/// together: it keeps one block of distances on the stack (1 KiB), whatever
/// the map's size.
pub const BLOCK: usize = 256;

/// Whether the AVX2 copies of the kernels may run on this CPU: detected at
/// run time with the `std` feature, fixed at compile time without it.
#[inline]
pub fn has_avx2() -> bool {
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(all(feature = "std", target_arch = "x86_64")))]
    {
        cfg!(target_feature = "avx2")
    }
}

/// Defines `$vis fn $name`, whose body is compiled for the baseline target
/// and, on x86-64, again with AVX2 enabled; the AVX2 copy runs where
/// [`has_avx2`] says the CPU has it. The main crate defines its training
/// kernels with it too.
#[doc(hidden)]
#[macro_export]
macro_rules! dispatched {
    ($(#[$doc:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block) => {
        $(#[$doc])*
        #[inline]
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            fn portable($($arg: $ty),*) $(-> $ret)? $body

            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                fn avx2($($arg: $ty),*) $(-> $ret)? {
                    portable($($arg),*)
                }
                if $crate::kernels::has_avx2() {
                    // SAFETY: the running CPU has AVX2 (detected at run time,
                    // or enabled for the whole build).
                    return unsafe { avx2($($arg),*) };
                }
            }
            portable($($arg),*)
        }
    };
}

/// `out[j] += (u - w[j])^2`: one feature's share of the squared distances
/// (the scalar reference; the entry points inline it).
#[inline(always)]
pub fn add_squared_difference(out: &mut [f32], u: f32, w: &[f32]) {
    for (o, &v) in out.iter_mut().zip(w) {
        let e = u - v;
        *o += e * e;
    }
}

/// `out[j] += lambda * (u - w[j])^2`: one feature's share of the squared
/// distances under a weighted metric.
#[inline(always)]
pub fn add_weighted_squared_difference(out: &mut [f32], u: f32, lambda: f32, w: &[f32]) {
    for (o, &v) in out.iter_mut().zip(w) {
        let e = u - v;
        *o += lambda * (e * e);
    }
}

/// `d_j(u)` in f32 for the units `j0 .. j0 + out.len()` into `out`.
#[inline(always)]
fn block_distances(
    codebook: &[f32],
    n: usize,
    weights: Option<&[f32]>,
    u: &[f32],
    j0: usize,
    out: &mut [f32],
) {
    let end = j0 + out.len();
    out.fill(0.0);
    let features = codebook.chunks_exact(n).zip(u);
    match weights {
        None => {
            for (feature, &ui) in features {
                add_squared_difference(out, ui, &feature[j0..end]);
            }
        }
        Some(weights) => {
            for ((feature, &ui), &lambda) in features.zip(weights) {
                if lambda != 0.0 {
                    add_weighted_squared_difference(out, ui, lambda, &feature[j0..end]);
                }
            }
        }
    }
}

dispatched! {
    /// `d_j(u)` in f32 for every unit into `out` (N entries): `codebook` is
    /// feature-major N x D with `n = N >= 1`, `u` and `weights` have D entries.
    /// Infinite where a square overflows f32.
    pub fn squared_distances(codebook: &[f32], n: usize, weights: Option<&[f32]>, u: &[f32], out: &mut [f32]) {
        if n != 0 {
            block_distances(codebook, n, weights, u, 0, &mut out[..n]);
        }
    }
}

/// `d_j(u)` in f64 for one unit `j`: the path for inputs whose squares
/// overflow f32 (`lambda_i (u_i - w_j,i)^2` summed in f64 over every feature).
#[inline]
pub fn squared_distance_f64(
    codebook: &[f32],
    n: usize,
    weights: Option<&[f32]>,
    u: &[f32],
    j: usize,
) -> f64 {
    let mut d = 0.0f64;
    for (i, (feature, &ui)) in codebook.chunks_exact(n).zip(u).enumerate() {
        let lambda = weights.map_or(1.0, |w| f64::from(w[i]));
        let e = f64::from(ui) - f64::from(feature[j]);
        d += lambda * (e * e);
    }
    d
}

/// The winner `s*(u) = argmin_j d_j(u)`, ties to the lowest index, with no
/// allocation: `codebook` is feature-major N x D with `n = N >= 1`, `u`
/// (finite) and `weights` have D entries (`weights` finite and >= 0).
///
/// Distances are compared squared in f32, `d_j = sum_i lambda_i (u_i -
/// w_j,i)^2` accumulated from 0 in the order `i = 0 .. D-1` (features of
/// weight 0 skipped), in one pass: on x86-64 each chunk of 4 (SSE2) or 8
/// (AVX2) units gets its distances in vector registers and updates a running
/// per-lane minimum and index (strict `<`, so each lane keeps its first
/// minimum); the lanes are merged by (value, index) and the `N mod lanes`
/// last units are searched in scalar code. Elsewhere the search is the
/// blocked two-pass one (see the module docs). When the smallest f32
/// distance is not finite, all distances are compared again in f64
/// ([`squared_distance_f64`]). Every path performs the same f32 operations in
/// the same order (no fused multiply-add), so every path returns the same
/// unit.
#[inline]
pub fn winner(codebook: &[f32], n: usize, weights: Option<&[f32]>, u: &[f32]) -> usize {
    if n == 0 {
        return 0;
    }
    let (d, j) = nearest_f32(codebook, n, weights, u);
    if d.is_finite() {
        return j;
    }
    winner_f64(codebook, n, weights, u)
}

/// `(min_j d_j(u), first j attaining it)` in f32: the fused search on
/// x86-64, the blocked one elsewhere (and for maps of 2^30 units or more,
/// whose indices do not fit the i32 lanes).
#[inline]
fn nearest_f32(codebook: &[f32], n: usize, weights: Option<&[f32]>, u: &[f32]) -> (f32, usize) {
    #[cfg(target_arch = "x86_64")]
    let best = if n >= fused::MAX_UNITS {
        nearest_huge(codebook, n, weights, u)
    } else if has_avx2() {
        // SAFETY: the running CPU has AVX2 (detected at run time, or enabled
        // for the whole build).
        unsafe { fused::avx2::nearest(codebook, n, weights, u) }
    } else {
        // SAFETY: SSE2 is part of the x86-64 baseline: every x86-64 CPU has
        // it.
        unsafe { fused::sse2::nearest(codebook, n, weights, u) }
    };
    #[cfg(not(target_arch = "x86_64"))]
    let best = nearest_blocked(codebook, n, weights, u);
    best
}

/// The blocked search for maps of 2^30 units or more on x86-64, out of line
/// so that its block of distances stays off the fused search's stack.
#[cfg(target_arch = "x86_64")]
#[cold]
#[inline(never)]
fn nearest_huge(codebook: &[f32], n: usize, weights: Option<&[f32]>, u: &[f32]) -> (f32, usize) {
    nearest_blocked(codebook, n, weights, u)
}

/// `argmin_j d_j(u)` in f64 over every unit, ties to the lowest index.
fn winner_f64(codebook: &[f32], n: usize, weights: Option<&[f32]>, u: &[f32]) -> usize {
    let mut best = (f64::INFINITY, 0usize);
    for j in 0..n {
        let d = squared_distance_f64(codebook, n, weights, u, j);
        if j == 0 || d < best.0 {
            best = (d, j);
        }
    }
    best.1
}

dispatched! {
    /// `(min_j d_j(u), first j attaining it)` in f32, two passes per block:
    /// the distances of [`BLOCK`] units into a stack buffer, then [`argmin`].
    fn nearest_blocked(
        codebook: &[f32],
        n: usize,
        weights: Option<&[f32]>,
        u: &[f32],
    ) -> (f32, usize) {
        let mut block = [0.0f32; BLOCK];
        let mut best = (f32::INFINITY, 0usize);
        let mut j0 = 0;
        while j0 < n {
            let len = BLOCK.min(n - j0);
            let out = &mut block[..len];
            block_distances(codebook, n, weights, u, j0, out);
            let k = argmin(out);
            if j0 == 0 || out[k] < best.0 {
                best = (out[k], j0 + k);
            }
            j0 += len;
        }
        best
    }
}

/// The `best.len()` units nearest `u`, nearest first, ties to the lowest
/// index, into `best` as `(d_j(u), j)`, with no allocation: the distances of
/// [`BLOCK`] units at a time on the stack (the same f32 operations as
/// [`winner`]'s), each kept by insertion when it beats the last kept. `None`
/// when a distance is not finite (the caller then decides by [`winner`],
/// which compares in f64). `best` must hold 1 to N entries.
pub fn nearest_units(
    codebook: &[f32],
    n: usize,
    weights: Option<&[f32]>,
    u: &[f32],
    best: &mut [(f32, usize)],
) -> Option<()> {
    let k = best.len();
    if k == 0 || k > n {
        return None;
    }
    let mut block = [0.0f32; BLOCK];
    let mut kept = 0;
    let mut j0 = 0;
    while j0 < n {
        let len = BLOCK.min(n - j0);
        let out = &mut block[..len];
        block_distances(codebook, n, weights, u, j0, out);
        for (i, &d) in out.iter().enumerate() {
            if !d.is_finite() {
                return None;
            }
            // Strictly nearer than a kept unit: indices come in order, so a
            // tie keeps the lower one.
            if kept == k && d >= best[k - 1].0 {
                continue;
            }
            let mut at = kept.min(k - 1);
            while at > 0 && d < best[at - 1].0 {
                best[at] = best[at - 1];
                at -= 1;
            }
            best[at] = (d, j0 + i);
            kept = (kept + 1).min(k);
        }
        j0 += len;
    }
    Some(())
}

/// The action of the interpolated action values over the `nearest` units
/// (from [`nearest_units`]): `Q~(a) = sum_s w_s Q(s, a)` with `w_s = d_s^-1 /
/// sum_s' d_s'^-1` in f64 (Shepard's interpolation; a unit at distance 0
/// alone decides), `values` the action values at `[a * n + s]`, and
/// `argmin_a Q~(a)`, ties to the lowest action.
pub fn interpolated_action(values: &[f64], n: usize, nearest: &[(f32, usize)]) -> usize {
    let n_actions = values.len() / n;
    let on = nearest.iter().find(|&&(d, _)| d == 0.0).map(|&(_, s)| s);
    let total: f64 = nearest.iter().map(|&(d, _)| 1.0 / f64::from(d)).sum();
    let q = |a: usize| match on {
        Some(s) => values[a * n + s],
        None => nearest
            .iter()
            .map(|&(d, s)| 1.0 / f64::from(d) / total * values[a * n + s])
            .sum(),
    };
    let mut best = (q(0), 0);
    for a in 1..n_actions {
        let v = q(a);
        if v < best.0 {
            best = (v, a);
        }
    }
    best.1
}

/// The `interpolated` decision from `u`: [`interpolated_action`] over the
/// `nearest.len()` units nearest `u` ([`nearest_units`], into `nearest`), or
/// over the winner alone ([`winner`], in f64) where a distance overflows f32.
/// What the planner and the policy artifact both decide by.
pub fn interpolated_decision(
    codebook: &[f32],
    n: usize,
    weights: Option<&[f32]>,
    u: &[f32],
    values: &[f64],
    nearest: &mut [(f32, usize)],
) -> usize {
    match nearest_units(codebook, n, weights, u, nearest) {
        Some(()) => interpolated_action(values, n, nearest),
        None => interpolated_action(values, n, &[(0.0, winner(codebook, n, weights, u))]),
    }
}

/// The winner by the blocked two-pass search (the portable path of
/// [`winner`], and its x86-64 path before the fused search): the distances of
/// [`BLOCK`] units at a time into a stack buffer, then [`argmin`] over it;
/// the f64 comparison when the smallest f32 distance is not finite. The same
/// unit as [`winner`]; kept for comparisons and benchmarks.
#[doc(hidden)]
pub fn winner_blocked(codebook: &[f32], n: usize, weights: Option<&[f32]>, u: &[f32]) -> usize {
    if n == 0 {
        return 0;
    }
    let (d, j) = nearest_blocked(codebook, n, weights, u);
    if d.is_finite() {
        return j;
    }
    winner_f64(codebook, n, weights, u)
}

/// The fused winner search on x86-64: one copy in 4-lane SSE2 (`__m128`, the
/// baseline of x86-64, usable without `std`) and one in 8-lane AVX2
/// (`__m256`), written once in `fused_search!` over each one's primitives.
#[cfg(target_arch = "x86_64")]
mod fused {
    /// Units the i32 index lanes can count (with room for the last steps).
    pub(super) const MAX_UNITS: usize = 1 << 30;

    /// Features held in registers whole (their `u_i` and `lambda_i` splat
    /// once per search); a search over more features splats them per chunk.
    const UNROLLED: usize = 4;

    /// The features of one search: with `K > 0`, the `K` features of nonzero
    /// weight, unrolled (`w[k]` points at feature k's N weights); with
    /// `K = 0`, all `dim` features of `codebook`, looped over.
    struct Features<'a, const K: usize> {
        w: [*const f32; K],
        u: [f32; K],
        lambda: [f32; K],
        codebook: *const f32,
        n: usize,
        dim: usize,
        u_all: &'a [f32],
        lambda_all: &'a [f32],
    }

    /// `nearest(codebook, n, weights, u) -> (min_j d_j(u), first j)`, the
    /// fused search, over the vector type `V` of `LANES` f32 and the index
    /// type `I` of `LANES` i32 and the primitives the invoking module
    /// defines (`zero splat load sub mul add min lt select splat_i lanes_i
    /// add_i hmin eq_mask store_i`), each function carrying `$attr`.
    macro_rules! fused_search {
        ($(#[$attr:meta])*) => {
            /// `d_j` for the `LANES` units from `j`: `sum_k lambda_k (u_k -
            /// w_j,k)^2` from 0, feature by feature in order.
            ///
            /// # Safety
            /// `j + LANES <= n` and every pointer of `f` covers `n` f32.
            $(#[$attr])*
            unsafe fn chunk<const K: usize, const WEIGHTED: bool>(
                f: &Features<'_, K>,
                us: &[V; K],
                lambdas: &[V; K],
                j: usize,
            ) -> V {
                debug_assert!(j + LANES <= f.n);
                let mut acc = zero();
                if K > 0 {
                    for k in 0..K {
                        // SAFETY: `w[k]` covers n f32 and j + LANES <= n.
                        let e = sub(us[k], unsafe { load(f.w[k].add(j)) });
                        let sq = mul(e, e);
                        acc = add(acc, if WEIGHTED { mul(lambdas[k], sq) } else { sq });
                    }
                } else {
                    for i in 0..f.dim {
                        let lambda = if WEIGHTED { f.lambda_all[i] } else { 1.0 };
                        if lambda == 0.0 {
                            continue;
                        }
                        // SAFETY: i < dim <= codebook.len() / n, so feature
                        // i's n f32 start at i * n, and j + LANES <= n.
                        let w = unsafe { load(f.codebook.add(i * f.n + j)) };
                        let e = sub(splat(f.u_all[i]), w);
                        let sq = mul(e, e);
                        acc = add(acc, if WEIGHTED { mul(splat(lambda), sq) } else { sq });
                    }
                }
                acc
            }

            /// `d_j` of one unit `j < n` in scalar f32, the same operations.
            ///
            /// # Safety
            /// `j < n` and every pointer of `f` covers `n` f32.
            $(#[$attr])*
            unsafe fn scalar<const K: usize, const WEIGHTED: bool>(
                f: &Features<'_, K>,
                j: usize,
            ) -> f32 {
                debug_assert!(j < f.n);
                let mut d = 0.0f32;
                if K > 0 {
                    for k in 0..K {
                        // SAFETY: `w[k]` covers n f32 and j < n.
                        let e = f.u[k] - unsafe { *f.w[k].add(j) };
                        d += if WEIGHTED { f.lambda[k] * (e * e) } else { e * e };
                    }
                } else {
                    for i in 0..f.dim {
                        let lambda = if WEIGHTED { f.lambda_all[i] } else { 1.0 };
                        if lambda == 0.0 {
                            continue;
                        }
                        // SAFETY: as in `chunk`, with j < n.
                        let e = f.u_all[i] - unsafe { *f.codebook.add(i * f.n + j) };
                        d += if WEIGHTED { lambda * (e * e) } else { e * e };
                    }
                }
                d
            }

            /// `(min_j d_j, first j)` over the `n` units of `f`: a running
            /// minimum and index per lane, updated where `d_j < minimum`,
            /// merged by (value, index); then the last `n mod LANES` units
            /// in scalar code. (Two sets of lanes, for even and odd chunks,
            /// measured slower on the development machine, an AMD EPYC.)
            ///
            /// # Safety
            /// Every pointer of `f` covers `n` f32, `n < MAX_UNITS`.
            $(#[$attr])*
            unsafe fn search<const K: usize, const WEIGHTED: bool>(
                f: &Features<'_, K>,
            ) -> (f32, usize) {
                let n = f.n;
                let mut us = [zero(); K];
                let mut lambdas = [zero(); K];
                for k in 0..K {
                    us[k] = splat(f.u[k]);
                    lambdas[k] = splat(f.lambda[k]);
                }
                let mut value = splat(f32::INFINITY);
                let mut index = splat_i(0);
                let step = splat_i(LANES as i32);
                let mut at = lanes_i();
                let mut j = 0;
                while j + LANES <= n {
                    // SAFETY: j + LANES <= n.
                    let d = unsafe { chunk::<K, WEIGHTED>(f, &us, &lambdas, j) };
                    let better = lt(d, value);
                    value = min(d, value);
                    index = select(better, at, index);
                    at = add_i(at, step);
                    j += LANES;
                }
                // The smallest value, then the lowest index among the lanes
                // holding it (each lane holds its first index of its minimum).
                let mut best = (hmin(value), usize::MAX);
                let lanes = store_i(index);
                let mut mask = eq_mask(value, best.0);
                while mask != 0 {
                    let lane = mask.trailing_zeros() as usize;
                    best.1 = best.1.min(lanes[lane] as usize);
                    mask &= mask - 1;
                }
                while j < n {
                    // SAFETY: j < n.
                    let d = unsafe { scalar::<K, WEIGHTED>(f, j) };
                    if d < best.0 {
                        best = (d, j);
                    }
                    j += 1;
                }
                best
            }

            /// The first `K` of the `UNROLLED` features gathered in `w, u,
            /// lambda`, searched unrolled.
            ///
            /// # Safety
            /// As [`search`], `K <= UNROLLED`.
            $(#[$attr])*
            unsafe fn unrolled<const K: usize, const WEIGHTED: bool>(
                gathered: (&[*const f32; UNROLLED], &[f32; UNROLLED], &[f32; UNROLLED]),
                n: usize,
            ) -> (f32, usize) {
                let (w, u, lambda) = gathered;
                let mut f = Features::<'_, K> {
                    w: [core::ptr::null(); K],
                    u: [0.0; K],
                    lambda: [0.0; K],
                    codebook: core::ptr::null(),
                    n,
                    dim: 0,
                    u_all: &[],
                    lambda_all: &[],
                };
                f.w.copy_from_slice(&w[..K]);
                f.u.copy_from_slice(&u[..K]);
                f.lambda.copy_from_slice(&lambda[..K]);
                // SAFETY: the caller's pointers each cover n f32.
                unsafe { search::<K, WEIGHTED>(&f) }
            }

            /// `(min_j d_j(u), first j attaining it)` in f32, the fused
            /// search; `n` in `1 .. MAX_UNITS`, D the fewest of
            /// `codebook.len() / n`, `u.len()` and `weights.len()`.
            $(#[$attr])*
            pub(in super::super) fn nearest(
                codebook: &[f32],
                n: usize,
                weights: Option<&[f32]>,
                u: &[f32],
            ) -> (f32, usize) {
                debug_assert!(n > 0 && n < MAX_UNITS);
                let dim = u.len().min(weights.map_or(usize::MAX, <[f32]>::len));
                // (no division unless the codebook is short)
                let dim = if dim.checked_mul(n).is_some_and(|len| len <= codebook.len()) {
                    dim
                } else {
                    dim.min(codebook.len() / n)
                };
                let base = codebook.as_ptr();
                // The features of nonzero weight, in order, if few enough.
                let mut w = [core::ptr::null::<f32>(); UNROLLED];
                let mut ui = [0.0f32; UNROLLED];
                let mut lambda = [0.0f32; UNROLLED];
                let mut active = 0;
                for i in 0..dim {
                    let l = weights.map_or(1.0, |weights| weights[i]);
                    if l == 0.0 {
                        continue;
                    }
                    if active == UNROLLED {
                        active += 1;
                        break;
                    }
                    // SAFETY: i < dim <= codebook.len() / n: feature i's n
                    // f32 start at i * n inside `codebook`.
                    w[active] = unsafe { base.add(i * n) };
                    (ui[active], lambda[active]) = (u[i], l);
                    active += 1;
                }
                let g = (&w, &ui, &lambda);
                // SAFETY (every arm): the gathered pointers, and `codebook`
                // for `dim` features, each cover n f32 inside `codebook`;
                // n < MAX_UNITS.
                unsafe {
                    match (weights.is_some(), active) {
                        (_, 0) => (0.0, 0),
                        (false, 1) => unrolled::<1, false>(g, n),
                        (false, 2) => unrolled::<2, false>(g, n),
                        (false, 3) => unrolled::<3, false>(g, n),
                        (false, 4) => unrolled::<4, false>(g, n),
                        (true, 1) => unrolled::<1, true>(g, n),
                        (true, 2) => unrolled::<2, true>(g, n),
                        (true, 3) => unrolled::<3, true>(g, n),
                        (true, 4) => unrolled::<4, true>(g, n),
                        (weighted, _) => {
                            let f = Features::<'_, 0> {
                                w: [],
                                u: [],
                                lambda: [],
                                codebook: base,
                                n,
                                dim,
                                u_all: u,
                                lambda_all: weights.unwrap_or(&[]),
                            };
                            if weighted {
                                search::<0, true>(&f)
                            } else {
                                search::<0, false>(&f)
                            }
                        }
                    }
                }
            }
        };
    }

    /// The search in 4 lanes of SSE2, the baseline of every x86-64 CPU.
    pub(super) mod sse2 {
        use super::{Features, MAX_UNITS, UNROLLED};
        use core::arch::x86_64::*;

        type V = __m128;
        type I = __m128i;
        const LANES: usize = 4;

        #[inline]
        #[target_feature(enable = "sse2")]
        fn zero() -> V {
            _mm_setzero_ps()
        }
        #[inline]
        #[target_feature(enable = "sse2")]
        fn splat(x: f32) -> V {
            _mm_set1_ps(x)
        }
        /// # Safety
        /// `p` points at `LANES` readable f32.
        #[inline]
        #[target_feature(enable = "sse2")]
        unsafe fn load(p: *const f32) -> V {
            // SAFETY: the caller's; no alignment is needed.
            unsafe { _mm_loadu_ps(p) }
        }
        #[inline]
        #[target_feature(enable = "sse2")]
        fn sub(a: V, b: V) -> V {
            _mm_sub_ps(a, b)
        }
        #[inline]
        #[target_feature(enable = "sse2")]
        fn mul(a: V, b: V) -> V {
            _mm_mul_ps(a, b)
        }
        #[inline]
        #[target_feature(enable = "sse2")]
        fn add(a: V, b: V) -> V {
            _mm_add_ps(a, b)
        }
        /// `a < b ? a : b` per lane (b where a is NaN).
        #[inline]
        #[target_feature(enable = "sse2")]
        fn min(a: V, b: V) -> V {
            _mm_min_ps(a, b)
        }
        #[inline]
        #[target_feature(enable = "sse2")]
        fn lt(a: V, b: V) -> V {
            _mm_cmplt_ps(a, b)
        }
        /// `mask ? a : b` per lane.
        #[inline]
        #[target_feature(enable = "sse2")]
        fn select(mask: V, a: I, b: I) -> I {
            let mask = _mm_castps_si128(mask);
            _mm_or_si128(_mm_and_si128(mask, a), _mm_andnot_si128(mask, b))
        }
        #[inline]
        #[target_feature(enable = "sse2")]
        fn splat_i(x: i32) -> I {
            _mm_set1_epi32(x)
        }
        #[inline]
        #[target_feature(enable = "sse2")]
        fn lanes_i() -> I {
            _mm_setr_epi32(0, 1, 2, 3)
        }
        #[inline]
        #[target_feature(enable = "sse2")]
        fn add_i(a: I, b: I) -> I {
            _mm_add_epi32(a, b)
        }
        /// The smallest lane (of lanes holding no NaN).
        #[inline]
        #[target_feature(enable = "sse2")]
        fn hmin(v: V) -> f32 {
            let t = _mm_min_ps(v, _mm_movehl_ps(v, v));
            _mm_cvtss_f32(_mm_min_ps(t, _mm_shuffle_ps::<0b01>(t, t)))
        }
        /// Bit k set where lane k equals `x`.
        #[inline]
        #[target_feature(enable = "sse2")]
        fn eq_mask(v: V, x: f32) -> u32 {
            _mm_movemask_ps(_mm_cmpeq_ps(v, splat(x))) as u32
        }
        #[inline]
        #[target_feature(enable = "sse2")]
        fn store_i(v: I) -> [i32; LANES] {
            let mut out = [0i32; LANES];
            // SAFETY: `out` has room for LANES i32; no alignment is needed.
            unsafe { _mm_storeu_si128(out.as_mut_ptr().cast(), v) };
            out
        }

        fused_search!(#[inline] #[target_feature(enable = "sse2")]);
    }

    /// The search in 8 lanes of AVX2 (where [`super::has_avx2`] says so).
    pub(super) mod avx2 {
        use super::{Features, MAX_UNITS, UNROLLED};
        use core::arch::x86_64::*;

        type V = __m256;
        type I = __m256i;
        const LANES: usize = 8;

        #[inline]
        #[target_feature(enable = "avx2")]
        fn zero() -> V {
            _mm256_setzero_ps()
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        fn splat(x: f32) -> V {
            _mm256_set1_ps(x)
        }
        /// # Safety
        /// `p` points at `LANES` readable f32.
        #[inline]
        #[target_feature(enable = "avx2")]
        unsafe fn load(p: *const f32) -> V {
            // SAFETY: the caller's; no alignment is needed.
            unsafe { _mm256_loadu_ps(p) }
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        fn sub(a: V, b: V) -> V {
            _mm256_sub_ps(a, b)
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        fn mul(a: V, b: V) -> V {
            _mm256_mul_ps(a, b)
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        fn add(a: V, b: V) -> V {
            _mm256_add_ps(a, b)
        }
        /// `a < b ? a : b` per lane (b where a is NaN).
        #[inline]
        #[target_feature(enable = "avx2")]
        fn min(a: V, b: V) -> V {
            _mm256_min_ps(a, b)
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        fn lt(a: V, b: V) -> V {
            _mm256_cmp_ps::<_CMP_LT_OQ>(a, b)
        }
        /// `mask ? a : b` per lane.
        #[inline]
        #[target_feature(enable = "avx2")]
        fn select(mask: V, a: I, b: I) -> I {
            _mm256_castps_si256(_mm256_blendv_ps(
                _mm256_castsi256_ps(b),
                _mm256_castsi256_ps(a),
                mask,
            ))
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        fn splat_i(x: i32) -> I {
            _mm256_set1_epi32(x)
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        fn lanes_i() -> I {
            _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7)
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        fn add_i(a: I, b: I) -> I {
            _mm256_add_epi32(a, b)
        }
        /// The smallest lane (of lanes holding no NaN).
        #[inline]
        #[target_feature(enable = "avx2")]
        fn hmin(v: V) -> f32 {
            let t = _mm_min_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps::<1>(v));
            let t = _mm_min_ps(t, _mm_movehl_ps(t, t));
            _mm_cvtss_f32(_mm_min_ps(t, _mm_shuffle_ps::<0b01>(t, t)))
        }
        /// Bit k set where lane k equals `x`.
        #[inline]
        #[target_feature(enable = "avx2")]
        fn eq_mask(v: V, x: f32) -> u32 {
            _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_EQ_OQ>(v, splat(x))) as u32
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        fn store_i(v: I) -> [i32; LANES] {
            let mut out = [0i32; LANES];
            // SAFETY: `out` has room for LANES i32; no alignment is needed.
            unsafe { _mm256_storeu_si256(out.as_mut_ptr().cast(), v) };
            out
        }

        fused_search!(#[inline] #[target_feature(enable = "avx2")]);
    }
}

/// The first index of the minimum of `d` (0 when `d` is empty), in lanes of
/// 8 so that the loop compiles to branch-free vector compares; each lane
/// keeps its first minimum and the lanes are merged by (value, index), so
/// ties go to the lowest index. `d` must hold no NaN.
#[inline]
pub fn argmin<T: Copy + PartialOrd>(d: &[T]) -> usize {
    const LANES: usize = 8;
    if d.len() < LANES {
        return (1..d.len()).fold(0, |best, j| if d[j] < d[best] { j } else { best });
    }
    let mut value = [d[0]; LANES];
    let mut index = [0usize; LANES];
    for (lane, (v, i)) in value.iter_mut().zip(index.iter_mut()).enumerate() {
        (*v, *i) = (d[lane], lane);
    }
    let chunks = d.chunks_exact(LANES);
    let tail = chunks.remainder();
    for (c, chunk) in chunks.enumerate().skip(1) {
        for lane in 0..LANES {
            if chunk[lane] < value[lane] {
                value[lane] = chunk[lane];
                index[lane] = c * LANES + lane;
            }
        }
    }
    let mut best = (value[0], index[0]);
    for lane in 1..LANES {
        let better = value[lane] < best.0 || (value[lane] == best.0 && index[lane] < best.1);
        if better {
            best = (value[lane], index[lane]);
        }
    }
    let start = d.len() - tail.len();
    for (k, &v) in tail.iter().enumerate() {
        if v < best.0 {
            best = (v, start + k);
        }
    }
    best.1
}

/// The winner computed the plain way, the reference the tests hold
/// [`winner`] to: every distance into `scratch` (N entries) with the scalar
/// kernels, then the first minimum (in f64 when it is not finite).
#[doc(hidden)]
pub fn winner_reference(
    codebook: &[f32],
    n: usize,
    weights: Option<&[f32]>,
    u: &[f32],
    scratch: &mut [f32],
) -> usize {
    let d = &mut scratch[..n];
    d.fill(0.0);
    for (i, (feature, &ui)) in codebook.chunks_exact(n).zip(u).enumerate() {
        match weights {
            None => add_squared_difference(d, ui, feature),
            Some(w) if w[i] != 0.0 => add_weighted_squared_difference(d, ui, w[i], feature),
            Some(_) => {}
        }
    }
    let mut best = 0;
    for j in 1..n {
        if d[j] < d[best] {
            best = j;
        }
    }
    if d[best].is_finite() {
        return best;
    }
    let mut best = (f64::INFINITY, 0);
    for j in 0..n {
        let dj = squared_distance_f64(codebook, n, weights, u, j);
        if j == 0 || dj < best.0 {
            best = (dj, j);
        }
    }
    best.1
}
