//! Matrix products through faer, with a process-wide thread setting.
//!
//! With the thread count above one, a product of at least [`SPLIT_MIN_MACS`]
//! multiply-adds is cut into two halves (rows of the result, or columns
//! when it has few rows) that run on the two lanes of [`crate::join`]; one
//! of at least [`PARALLEL_MIN_FLOPS`] goes to faer's rayon-parallel product
//! on all threads. Each output element is computed by the same kernel
//! over the same inner dimension either way, so results do not depend on
//! the thread count (tested below). Batch-1 paths stay single-threaded.
//!
//! With [`Precision::Bf16`], f32 products of at least
//! [`crate::bf16::MIN_DIM`] in every dimension go to `bf16.rs` instead
//! (on one thread).

use std::num::NonZeroUsize;
use std::sync::atomic::{AtomicUsize, Ordering};

use faer::{Accum, MatMut, MatRef, Par};

use std::any::Any;

pub(crate) use crate::bf16::Keep;
use crate::bf16::Start;
use crate::{Precision, Scalar, Tensor};

static THREADS: AtomicUsize = AtomicUsize::new(1);

/// Products smaller than this many multiply-adds run on one thread: below it
/// faer's two-thread product is slower than its one-thread one on a 2-core
/// machine (measured: 256x256x256 takes 265 us on one thread, 408 us on
/// two; 512x256x256 665 vs 1111 us; 1024x256x256 1466 vs 1169 us), so SAC's
/// batch-256 products stay sequential and `mes-sac` parallelises over
/// independent tapes instead.
pub const PARALLEL_MIN_FLOPS: usize = 1 << 26;

/// Products with fewer multiply-adds than this stay whole: below about
/// 64x64x128 the fork costs more than the half it saves.
pub const SPLIT_MIN_MACS: usize = 1 << 19;

/// Sets how many threads large matrix products may use (1 = sequential, the default).
pub fn set_threads(threads: usize) {
    THREADS.store(threads.max(1), Ordering::Relaxed);
}

/// The thread count set by [`set_threads`].
pub fn threads() -> usize {
    THREADS.load(Ordering::Relaxed)
}

/// How a product of `macs` multiply-adds runs.
enum Plan {
    Whole(Par),
    Halves,
}

fn plan_for(macs: usize, m: usize, n: usize) -> Plan {
    let t = threads();
    if t > 1 && macs >= PARALLEL_MIN_FLOPS {
        Plan::Whole(Par::Rayon(NonZeroUsize::new(t).unwrap_or(NonZeroUsize::MIN)))
    } else if t > 1 && macs >= SPLIT_MIN_MACS && m.max(n) >= 32 {
        Plan::Halves
    } else {
        Plan::Whole(Par::Seq)
    }
}

/// Where to cut `len` in two: near the middle, on a multiple of 16 (one
/// AVX-512 register of f32) so both halves keep whole kernel tiles. (Four
/// pieces taken from a shared counter, so a faster lane could take three,
/// measured no faster: 4.5-5.2 ms against 4.4-5.3 ms for `twinq_t2`.)
fn cut(len: usize) -> usize {
    (len / 32).max(1) * 16
}

/// A matrix operand, possibly transposed (a view, never a copy).
#[derive(Clone, Copy, Debug)]
pub(crate) enum Operand<'a, T> {
    Plain(&'a Tensor<T>),
    Transposed(&'a Tensor<T>),
}

impl<'a, T: Scalar> Operand<'a, T> {
    fn view(self) -> MatRef<'a, T> {
        match self {
            Operand::Plain(t) => MatRef::from_row_major_slice(t.data(), t.rows(), t.cols()),
            Operand::Transposed(t) => MatRef::from_row_major_slice(t.data(), t.rows(), t.cols()).transpose(),
        }
    }
}

impl<'a, T: Scalar> Operand<'a, T> {
    /// The same operand as f32, when `T` is f32.
    fn as_f32(self) -> Option<Operand<'a, f32>> {
        let cast = |t: &'a Tensor<T>| (t as &'a dyn Any).downcast_ref::<Tensor<f32>>();
        match self {
            Operand::Plain(t) => cast(t).map(Operand::Plain),
            Operand::Transposed(t) => cast(t).map(Operand::Transposed),
        }
    }
}

/// `dst = a * b` or, with `accumulate`, `dst += a * b`, in `precision`
/// (f64 products are always f64); `keep` says whether a bf16 product may
/// keep `b`'s packed form with it.
pub(crate) fn matmul<T: Scalar>(
    dst: &mut Tensor<T>,
    a: Operand<'_, T>,
    b: Operand<'_, T>,
    accumulate: bool,
    precision: Precision,
    keep: Keep,
) {
    let start = if accumulate { Start::Dst } else { Start::Zero };
    if precision == Precision::Bf16 && in_bf16(dst, a, b, start, keep) {
        return;
    }
    let (a, b) = (a.view(), b.view());
    let (m, n) = dst.shape();
    assert!(
        a.nrows() == m && b.ncols() == n && a.ncols() == b.nrows(),
        "matmul: ({}x{}) * ({}x{}) into {m}x{n}",
        a.nrows(),
        a.ncols(),
        b.nrows(),
        b.ncols()
    );
    let plan = plan_for(m * n * a.ncols(), m, n);
    run(MatMut::from_row_major_slice_mut(dst.data_mut(), m, n), a, b, accumulate, plan);
}

/// `dst = bias + x * w`, the `1 x n` row `bias` in every row, in
/// `precision`; with `relu`, `dst = relu(bias + x * w)` (in bf16 applied
/// to each output block in the product's epilogue).
pub(crate) fn linear<T: Scalar>(
    dst: &mut Tensor<T>,
    (x, w): (Operand<'_, T>, Operand<'_, T>),
    bias: &Tensor<T>,
    precision: Precision,
    keep: Keep,
    relu: bool,
) {
    if precision == Precision::Bf16 {
        let bias32 = (bias as &dyn Any).downcast_ref::<Tensor<f32>>();
        if let Some(bias) = bias32 {
            let start = if relu { Start::BiasRelu(bias.data()) } else { Start::Bias(bias.data()) };
            if in_bf16(dst, x, w, start, keep) {
                return;
            }
        }
    }
    for r in 0..dst.rows() {
        dst.row_mut(r).copy_from_slice(bias.data());
    }
    matmul(dst, x, w, true, Precision::F32, Keep::No);
    if relu {
        for v in dst.data_mut() {
            *v = if *v > T::ZERO { *v } else { T::ZERO };
        }
    }
}

/// Runs the product in bf16 if `T` is f32, the CPU has bf16 products and
/// the shape is worth it; says whether it did.
fn in_bf16<T: Scalar>(dst: &mut Tensor<T>, a: Operand<'_, T>, b: Operand<'_, T>, start: Start<'_>, keep: Keep) -> bool {
    let path = crate::bf16_path();
    let k = a.view().ncols();
    let (m, n) = dst.shape();
    if path != crate::Bf16Path::F32
        && crate::bf16::worth_bf16(m, k, n)
        && let (Some(dst), Some(a), Some(b)) =
            ((dst as &mut dyn Any).downcast_mut::<Tensor<f32>>(), a.as_f32(), b.as_f32())
    {
        crate::bf16::product(dst, a, b, start, path, keep);
        return true;
    }
    false
}

fn run<T: Scalar>(dst: MatMut<'_, T>, a: MatRef<'_, T>, b: MatRef<'_, T>, accumulate: bool, plan: Plan) {
    let (m, n) = (dst.nrows(), dst.ncols());
    let accum = if accumulate { Accum::Add } else { Accum::Replace };
    match plan {
        Plan::Whole(par) => product(dst, accum, a, b, par),
        Plan::Halves if m >= n => {
            let h = cut(m);
            let (top, bottom) = dst.split_at_row_mut(h);
            let (a_top, a_bottom) = a.split_at_row(h);
            crate::join(|| product(top, accum, a_top, b, Par::Seq), || product(bottom, accum, a_bottom, b, Par::Seq));
        }
        Plan::Halves => {
            let h = cut(n);
            let (left, right) = dst.split_at_col_mut(h);
            let (b_left, b_right) = b.split_at_col(h);
            crate::join(|| product(left, accum, a, b_left, Par::Seq), || product(right, accum, a, b_right, Par::Seq));
        }
    }
}

fn product<T: Scalar>(dst: MatMut<'_, T>, accum: Accum, a: MatRef<'_, T>, b: MatRef<'_, T>, par: Par) {
    faer::linalg::matmul::matmul(dst, accum, a, b, T::ONE, par);
    clear_upper_vector_state();
}

/// faer's AVX-512 kernels return with the upper halves of the vector
/// registers dirty. Code compiled for baseline x86-64 (legacy SSE, i.e.
/// every element-wise op here) then pays a state-transition penalty on each
/// instruction: a 256x4 softmax took 650 us instead of 14 us after a
/// product. One `vzeroupper` after each product removes it.
#[inline]
pub(crate) fn clear_upper_vector_state() {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU supports AVX, checked just above.
        unsafe { zero_upper() }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn zero_upper() {
    std::arch::x86_64::_mm256_zeroupper();
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{seeded_rng, uniform};

    /// The same in f64 (the gradient checks' type), whose kernels switch
    /// tile shapes on the destination's width.
    #[test]
    fn halves_equal_the_whole_product_bit_for_bit_in_f64() {
        let mut rng = seeded_rng(4);
        for &(m, k, n) in &[(48, 256, 60), (33, 300, 96), (256, 64, 256), (60, 256, 256), (20, 64, 130)] {
            let a: Tensor<f64> = uniform(m, k, -1.0, 1.0, &mut rng);
            let b: Tensor<f64> = uniform(k, n, -1.0, 1.0, &mut rng);
            let mut whole = Tensor::<f64>::zeros(m, n);
            let mut halves = Tensor::<f64>::zeros(m, n);
            for (dst, plan) in [(&mut whole, Plan::Whole(Par::Seq)), (&mut halves, Plan::Halves)] {
                let dst = MatMut::from_row_major_slice_mut(dst.data_mut(), m, n);
                run(dst, Operand::Plain(&a).view(), Operand::Plain(&b).view(), false, plan);
            }
            assert!(whole.data().iter().zip(halves.data()).all(|(x, y)| x.to_bits() == y.to_bits()), "{m}x{k}x{n}");
        }
    }

    /// Halves give the very bits of the whole product, for the shapes of
    /// SAC's batch-256 update (forward, data and weight gradients, the
    /// transposed views they use, accumulation).
    #[test]
    fn halves_equal_the_whole_product_bit_for_bit() {
        let mut rng = seeded_rng(3);
        for &(m, k, n) in &[
            (256, 48, 256),
            (256, 256, 256),
            (256, 256, 24),
            (48, 256, 256),
            (60, 256, 256),
            (256, 256, 60),
            (33, 300, 70),
        ] {
            let a: Tensor<f32> = uniform(m, k, -1.0, 1.0, &mut rng);
            let at: Tensor<f32> = uniform(k, m, -1.0, 1.0, &mut rng);
            let b: Tensor<f32> = uniform(k, n, -1.0, 1.0, &mut rng);
            let start: Tensor<f32> = uniform(m, n, -1.0, 1.0, &mut rng);
            for (lhs, accumulate) in [(Operand::Plain(&a), false), (Operand::Transposed(&at), true)] {
                let mut whole = start.clone();
                let mut halves = start.clone();
                for (dst, plan) in [(&mut whole, Plan::Whole(Par::Seq)), (&mut halves, Plan::Halves)] {
                    let dst = MatMut::from_row_major_slice_mut(dst.data_mut(), m, n);
                    run(dst, lhs.view(), Operand::Plain(&b).view(), accumulate, plan);
                }
                assert!(
                    whole.data().iter().zip(halves.data()).all(|(x, y)| x.to_bits() == y.to_bits()),
                    "{m}x{k}x{n}, accumulate {accumulate}"
                );
            }
        }
    }
}
