//! The inner loops of training, compiled twice: for the baseline target
//! (SSE2 on x86-64) and with AVX2, chosen at run time. The distance kernels
//! and the winner search live in `sapsom_infer::kernels` (no_std, shared with
//! every embedded decision), whose `dispatched!` macro compiles these too.
//!
//! A wheel has to run on any x86-64 CPU, so it cannot be built with
//! `-C target-cpu=native`; runtime dispatch gives AVX2 machines 8-wide float
//! loops anyway. The AVX2 copies use no fused multiply-add (Rust never
//! contracts `a * b + c`, and only `avx2` is enabled), so both copies round
//! exactly alike and results do not depend on the CPU.

use sapsom_infer::dispatched;

dispatched! {
    /// `out[j] += a * x[j]`.
    pub(crate) fn add_scaled(out: &mut [f32], a: f32, x: &[f32]) {
        for (o, &v) in out.iter_mut().zip(x) {
            *o += a * v;
        }
    }
}

dispatched! {
    /// `t[j] = flush(t[j] + a * e[j])`, with magnitudes below `tiny` set to 0.
    pub(crate) fn add_scaled_flushed(t: &mut [f32], a: f32, e: &[f32], tiny: f32) {
        for (t, &v) in t.iter_mut().zip(e) {
            let value = *t + a * v;
            *t = if value.abs() < tiny { 0.0 } else { value };
        }
    }
}

dispatched! {
    /// `sum_j x[j] y[j]` over the common length, in 32 lanes (four vectors of
    /// 8, so that the additions do not wait on each other) summed pairwise at
    /// the end: a fixed order, so both copies give the same bits.
    pub(crate) fn dot(x: &[f32], y: &[f32]) -> f32 {
        const LANES: usize = 32;
        let mut lanes = [0.0f32; LANES];
        let (x_chunks, y_chunks) = (x.chunks_exact(LANES), y.chunks_exact(LANES));
        let mut tail = 0.0f32;
        for (&a, &b) in x_chunks.remainder().iter().zip(y_chunks.remainder()) {
            tail += a * b;
        }
        for (a, b) in x_chunks.zip(y_chunks) {
            let (a, b): (&[f32; LANES], &[f32; LANES]) = (
                a.try_into().expect("chunks of LANES"),
                b.try_into().expect("chunks of LANES"),
            );
            for lane in 0..LANES {
                lanes[lane] += a[lane] * b[lane];
            }
        }
        let mut width = LANES;
        while width > 1 {
            width /= 2;
            for lane in 0..width {
                lanes[lane] += lanes[lane + width];
            }
        }
        lanes[0] + tail
    }
}

dispatched! {
    /// `w[j] = (1 - k) w[j] + k u` with `k = eta h[j]`: one feature's share of
    /// the map's learning step.
    pub(crate) fn convex_step(w: &mut [f32], u: f32, eta: f32, h: &[f32]) {
        for (w, &hj) in w.iter_mut().zip(h) {
            let k = eta * hj;
            *w = (1.0 - k) * *w + k * u;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernels_compute_their_formulas() {
        let x: Vec<f32> = (0..37).map(|i| i as f32 * 0.25 - 3.0).collect();
        let mut out = vec![1.0f32; 37];
        add_scaled(&mut out, 2.0, &x);
        assert!(out.iter().zip(&x).all(|(o, v)| *o == 1.0 + 2.0 * v));

        let mut t = vec![1e-20f32; 37];
        add_scaled_flushed(&mut t, 0.5, &x, 1e-15);
        for (j, (&t, &v)) in t.iter().zip(&x).enumerate() {
            let expect = 1e-20 + 0.5 * v;
            assert_eq!(
                t,
                if expect.abs() < 1e-15 { 0.0 } else { expect },
                "entry {j}"
            );
        }

        let y: Vec<f32> = (0..37).map(|i| 1.0 / (1.0 + i as f32)).collect();
        let exact: f64 = x
            .iter()
            .zip(&y)
            .map(|(&a, &b)| f64::from(a) * f64::from(b))
            .sum();
        assert!((f64::from(dot(&x, &y)) - exact).abs() < 1e-5);
        assert_eq!(
            dot(&x[..5], &y[..5]),
            x[..5].iter().zip(&y).map(|(a, b)| a * b).sum::<f32>()
        );

        let mut w = x.clone();
        let h: Vec<f32> = (0..37).map(|i| (i % 5) as f32 / 4.0).collect();
        convex_step(&mut w, 2.0, 0.5, &h);
        for ((w, &v), &hj) in w.iter().zip(&x).zip(&h) {
            let k = 0.5 * hj;
            assert_eq!(*w, (1.0 - k) * v + k * 2.0);
        }
    }
}
