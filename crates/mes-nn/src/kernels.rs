//! Hand-written batch-1 kernels for the 25 Hz control path.
//!
//! A general GEMM spends most of a 1-row product on dispatch and packing,
//! so the batch-1 forward passes use this matrix-vector kernel instead. It is
//! compiled for AVX-512, AVX2+FMA and plain x86-64 and picked at run time
//! (multiversion), so a binary built on one machine runs on any other.

use multiversion::multiversion;
use multiversion::target::target_cfg_f;

/// `y += scale * x^T W` for a row-major `W` of `x.len() x y.len()`.
///
/// Does not allocate. `scale` lets MELA blend expert `i` with weight
/// `alpha_i` in the same pass (eq. 15) instead of in a second sweep.
#[multiversion(targets("x86_64+avx512f+avx512vl+fma", "x86_64+avx2+fma"))]
pub(crate) fn gemv_acc(y: &mut [f32], x: &[f32], w: &[f32], scale: f32) {
    assert_eq!(w.len(), x.len() * y.len(), "gemv_acc: {}x{} weights, got {}", x.len(), y.len(), w.len());
    let fma = target_cfg_f!(target_feature = "fma");
    // Columns per pass: as many accumulators as the register file holds
    // (32 zmm with AVX-512, 16 ymm with AVX2), so each weight row streams
    // through once, contiguously, and the FMA chains hide their latency.
    if target_cfg_f!(target_feature = "avx512f") {
        gemv_blocked::<256>(y, x, w, scale, fma);
    } else {
        gemv_blocked::<64>(y, x, w, scale, fma);
    }
}

#[inline(always)]
fn gemv_blocked<const BLOCK: usize>(y: &mut [f32], x: &[f32], w: &[f32], scale: f32, fma: bool) {
    let n = y.len();
    let mut c0 = 0;
    while c0 + BLOCK <= n {
        let mut acc = [0.0f32; BLOCK];
        acc.copy_from_slice(&y[c0..c0 + BLOCK]);
        for (j, &xj) in x.iter().enumerate() {
            let s = scale * xj;
            let row: &[f32; BLOCK] = w[j * n + c0..j * n + c0 + BLOCK].try_into().expect("block");
            if fma {
                for t in 0..BLOCK {
                    acc[t] = s.mul_add(row[t], acc[t]);
                }
            } else {
                for t in 0..BLOCK {
                    acc[t] += s * row[t];
                }
            }
        }
        y[c0..c0 + BLOCK].copy_from_slice(&acc);
        c0 += BLOCK;
    }
    if c0 < n {
        let tail = &mut y[c0..];
        for (j, &xj) in x.iter().enumerate() {
            let s = scale * xj;
            let row = &w[j * n + c0..(j + 1) * n];
            for (yt, &wt) in tail.iter_mut().zip(row) {
                *yt = if fma { s.mul_add(wt, *yt) } else { *yt + s * wt };
            }
        }
    }
}

/// `y += scale * x` element-wise.
pub(crate) fn axpy(y: &mut [f32], x: &[f32], scale: f32) {
    for (yi, &xi) in y.iter_mut().zip(x) {
        *yi += scale * xi;
    }
}

/// The element-wise Adam update with constants `[clip, beta1, beta2,
/// step size, sqrt(1 - beta2^t), eps]`. Slices are re-cut to one length up
/// front so the loop has no bounds checks and vectorises. With `flush`,
/// moments below f32's smallest normal number become zero (see
/// [`crate::Adam::step`]); without, the IEEE operations alone.
#[inline(always)]
pub(crate) fn adam_update<T: crate::Scalar>(p: &mut [T], g: &[T], m: &mut [T], v: &mut [T], c: [T; 6], flush: bool) {
    if flush {
        adam_loop::<T, true>(p, g, m, v, c);
    } else {
        adam_loop::<T, false>(p, g, m, v, c);
    }
}

#[inline(always)]
fn adam_loop<T: crate::Scalar, const FLUSH: bool>(p: &mut [T], g: &[T], m: &mut [T], v: &mut [T], c: [T; 6]) {
    let [clip, b1, b2, step, bias2_sqrt, eps] = c;
    let n = p.len();
    let (g, m, v) = (&g[..n], &mut m[..n], &mut v[..n]);
    let (c1, c2) = (T::ONE - b1, T::ONE - b2);
    let tiny = T::from_f64(f64::from(f32::MIN_POSITIVE));
    for j in 0..n {
        let gj = g[j] * clip;
        let mut mj = b1 * m[j] + c1 * gj;
        let mut vj = b2 * v[j] + c2 * gj * gj;
        if FLUSH {
            mj = if mj.abs() < tiny { T::ZERO } else { mj };
            vj = if vj < tiny { T::ZERO } else { vj };
        }
        m[j] = mj;
        v[j] = vj;
        p[j] -= step * mj / (vj.sqrt() / bias2_sqrt + eps);
    }
}

/// [`adam_update`] for f32, compiled for AVX-512 and AVX2 too.
#[multiversion(targets("x86_64+avx512f+avx512vl+fma", "x86_64+avx2+fma"))]
pub(crate) fn adam_update_f32(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], c: [f32; 6], flush: bool) {
    adam_update(p, g, m, v, c, flush);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gemv_matches_naive_for_blocked_and_tail_widths() {
        for (k, n) in [(3, 5), (48, 256), (7, 130), (256, 12)] {
            let x: Vec<f32> = (0..k).map(|i| (i as f32 * 0.37).sin()).collect();
            let w: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
            let mut y: Vec<f32> = (0..n).map(|i| i as f32 * 0.01).collect();
            let mut expected = y.clone();
            for (c, e) in expected.iter_mut().enumerate() {
                *e += 0.5 * (0..k).map(|j| x[j] * w[j * n + c]).sum::<f32>();
            }
            gemv_acc(&mut y, &x, &w, 0.5);
            let err = y.iter().zip(&expected).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
            assert!(err < 1e-4, "k={k} n={n}: max error {err}");
        }
    }
}
