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
//! With the `std` feature the entry points run an AVX2 copy on x86-64 CPUs
//! that have it (detected at run time); without it they use the baseline
//! target's instructions, or AVX2 when the build enables it. The AVX2 copies
//! use no fused multiply-add, so every copy gives the same bits.

/// Units whose distances are computed together: the search keeps one block of
/// distances on the stack (1 KiB), whatever the map's size.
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

dispatched! {
    /// The winner `s*(u) = argmin_j d_j(u)`, ties to the lowest index, with
    /// no allocation and a fixed stack of [`BLOCK`] distances: `codebook` is
    /// feature-major N x D with `n = N >= 1`, `u` (finite) and `weights` have
    /// D entries. Distances are compared squared in f32; when the smallest is
    /// not finite, all of them are compared again in f64.
    pub fn winner(codebook: &[f32], n: usize, weights: Option<&[f32]>, u: &[f32]) -> usize {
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
        if best.0.is_finite() {
            return best.1;
        }
        let mut best = (f64::INFINITY, 0usize);
        for j in 0..n {
            let d = squared_distance_f64(codebook, n, weights, u, j);
            if j == 0 || d < best.0 {
                best = (d, j);
            }
        }
        best.1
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
