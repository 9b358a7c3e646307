//! Recycled tensor buffers, so that repeated forward and backward passes
//! (one per SAC update) reuse memory instead of asking the allocator, and
//! the kernel, for fresh pages each time.

use crate::{Scalar, Tensor};

/// A free list of buffers. Hand it to [`crate::Graph::with_pool`] and take
/// it back with [`crate::Graph::into_pool`] to reuse one pass's memory in the next.
///
/// Invariants: the list is sorted by capacity (best fit by binary search)
/// and holds at most [`TensorPool::MAX_FREE`] buffers. The cap matters when
/// tensors move between tapes (the two-thread SAC update hands one tape's
/// outputs to another): the receiving pool would otherwise grow by those
/// buffers on every pass, and with it memory and the cost of a lookup.
#[derive(Clone, Debug, Default)]
pub struct TensorPool<T = f32> {
    free: Vec<Vec<T>>,
}

impl<T: Scalar> TensorPool<T> {
    /// Three times what one SAC update's tapes hold (42 buffers).
    pub const MAX_FREE: usize = 128;

    pub fn new() -> Self {
        Self { free: Vec::new() }
    }

    /// Number of buffers waiting for reuse.
    pub fn len(&self) -> usize {
        self.free.len()
    }

    pub fn is_empty(&self) -> bool {
        self.free.is_empty()
    }

    /// A zeroed `rows x cols` tensor, in the smallest free buffer that fits.
    pub fn zeros(&mut self, rows: usize, cols: usize) -> Tensor<T> {
        let mut data = self.take(rows * cols);
        data.clear();
        data.resize(rows * cols, T::ZERO);
        Tensor::from_vec(rows, cols, data).expect("sized above")
    }

    /// A `rows x cols` tensor whose contents are unspecified (stale values
    /// of an earlier use), for outputs the caller overwrites entirely: it
    /// skips the zeroing pass.
    pub fn overwritten(&mut self, rows: usize, cols: usize) -> Tensor<T> {
        let mut data = self.take(rows * cols);
        data.truncate(rows * cols);
        data.resize(rows * cols, T::ZERO);
        Tensor::from_vec(rows, cols, data).expect("sized above")
    }

    fn take(&mut self, n: usize) -> Vec<T> {
        if n == 0 {
            return Vec::new();
        }
        let i = self.free.partition_point(|b| b.capacity() < n);
        if i < self.free.len() { self.free.remove(i) } else { Vec::with_capacity(n) }
    }

    /// Returns a tensor's buffer for reuse (or frees it when the pool is full).
    pub fn recycle(&mut self, t: Tensor<T>) {
        if t.is_empty() {
            return;
        }
        let data = t.into_vec();
        if self.free.len() >= Self::MAX_FREE {
            // Keep the larger buffers: they are the costly ones to allocate.
            if self.free[0].capacity() >= data.capacity() {
                return;
            }
            self.free.remove(0);
        }
        let i = self.free.partition_point(|b| b.capacity() < data.capacity());
        self.free.insert(i, data);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_smallest_buffer_that_fits_is_reused() {
        let mut pool = TensorPool::<f32>::new();
        for n in [64, 16, 256, 32] {
            pool.recycle(Tensor::zeros(1, n));
        }
        let t = pool.zeros(2, 10);
        assert_eq!(t.into_vec().capacity(), 32);
        assert_eq!(pool.len(), 3);
        let big = pool.overwritten(1, 1000);
        assert_eq!(big.len(), 1000);
        assert_eq!(pool.len(), 3, "nothing fits 1000: a fresh buffer, the pool untouched");
    }

    #[test]
    fn the_pool_stops_growing_at_its_cap_and_keeps_the_larger_buffers() {
        let mut pool = TensorPool::<f32>::new();
        for i in 0..4 * TensorPool::<f32>::MAX_FREE {
            pool.recycle(Tensor::zeros(1, 1 + i % 700));
        }
        assert_eq!(pool.len(), TensorPool::<f32>::MAX_FREE);
        let sizes: Vec<usize> = pool.free.iter().map(Vec::capacity).collect();
        assert!(sizes.windows(2).all(|w| w[0] <= w[1]), "sorted by capacity");
        assert!(sizes[0] > 100, "small buffers were dropped first: smallest kept {}", sizes[0]);
        let z = pool.zeros(3, 3);
        assert!(z.data().iter().all(|&v| v == 0.0));
    }
}
