//! Matrix products through faer, with a process-wide thread setting.
//!
//! faer parallelises with rayon; threads only pay for large products, so a
//! product runs on several threads only when the thread count is above one
//! *and* it has at least [`PARALLEL_MIN_FLOPS`] multiply-adds. Batch-1 paths
//! therefore always stay single-threaded.

use std::num::NonZeroUsize;
use std::sync::atomic::{AtomicUsize, Ordering};

use faer::{Accum, MatMut, MatRef, Par};

use crate::{Scalar, Tensor};

static THREADS: AtomicUsize = AtomicUsize::new(1);

/// Products smaller than this many multiply-adds run on one thread: below it
/// faer's two-thread product is slower than its one-thread one on a 2-core
/// machine (measured: 256x256x256 takes 265 us on one thread, 408 us on
/// two; 512x256x256 665 vs 1111 us; 1024x256x256 1466 vs 1169 us), so SAC's
/// batch-256 products stay sequential and `mes-sac` parallelises over
/// independent tapes instead.
pub const PARALLEL_MIN_FLOPS: usize = 1 << 26;

/// Sets how many threads large matrix products may use (1 = sequential, the default).
pub fn set_threads(threads: usize) {
    THREADS.store(threads.max(1), Ordering::Relaxed);
}

/// The thread count set by [`set_threads`].
pub fn threads() -> usize {
    THREADS.load(Ordering::Relaxed)
}

fn par_for(macs: usize) -> Par {
    let t = threads();
    if t > 1 && macs >= PARALLEL_MIN_FLOPS {
        Par::Rayon(NonZeroUsize::new(t).unwrap_or(NonZeroUsize::MIN))
    } else {
        Par::Seq
    }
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

/// `dst = a * b` or, with `accumulate`, `dst += a * b`.
pub(crate) fn matmul<T: Scalar>(dst: &mut Tensor<T>, a: Operand<'_, T>, b: Operand<'_, T>, accumulate: bool) {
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
    let k = a.ncols();
    let dst = MatMut::from_row_major_slice_mut(dst.data_mut(), m, n);
    let accum = if accumulate { Accum::Add } else { Accum::Replace };
    faer::linalg::matmul::matmul(dst, accum, a, b, T::ONE, par_for(m * n * k));
    clear_upper_vector_state();
}

/// faer's AVX-512 kernels return with the upper halves of the vector
/// registers dirty. Code compiled for baseline x86-64 (legacy SSE, i.e.
/// every element-wise op here) then pays a state-transition penalty on each
/// instruction: a 256x4 softmax took 650 us instead of 14 us after a
/// product. One `vzeroupper` after each product removes it.
#[inline]
fn clear_upper_vector_state() {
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
