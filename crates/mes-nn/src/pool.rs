//! Recycled tensor buffers, so that repeated forward and backward passes
//! (one per SAC update) reuse memory instead of asking the allocator, and
//! the kernel, for fresh pages each time.

use crate::{Scalar, Tensor};

/// A free list of buffers. Hand it to [`crate::Graph::with_pool`] and take
/// it back with [`crate::Graph::into_pool`] to reuse one pass's memory in the next.
#[derive(Clone, Debug, Default)]
pub struct TensorPool<T = f32> {
    free: Vec<Vec<T>>,
}

impl<T: Scalar> TensorPool<T> {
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
        let best = self
            .free
            .iter()
            .enumerate()
            .filter(|(_, b)| b.capacity() >= n)
            .min_by_key(|(_, b)| b.capacity())
            .map(|(i, _)| i);
        match best {
            Some(i) => self.free.swap_remove(i),
            None => Vec::with_capacity(n),
        }
    }

    /// Returns a tensor's buffer for reuse.
    pub fn recycle(&mut self, t: Tensor<T>) {
        if !t.is_empty() {
            self.free.push(t.into_vec());
        }
    }
}
