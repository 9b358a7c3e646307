//! Packed right operands kept with their tensor, so a weight is rounded
//! and packed into the tile layout once per change (once per optimiser
//! step) and reused by every bf16 product that reads it until then: the
//! forward products (`x W`, plain) and the backward ones (`g W^T`,
//! transposed) each have their own slot.
//!
//! Invariant: a slot is valid only while the tensor's elements are those
//! it was packed from. Every `&mut` access to a tensor's elements
//! ([`crate::Tensor::data_mut`], `row_mut`, `set`) calls
//! [`PackCache::invalidate`], which keeps the buffers (no allocation on
//! the next pack) but marks them stale. Packing is a pure function of the
//! elements, so a kept pack gives the very bits of packing per product
//! (tested in `tests.rs`).

use std::sync::{OnceLock, PoisonError, RwLock, RwLockReadGuard};

use super::pack;

/// The packed B forms of one tensor, plain and transposed, filled on first
/// use (read by several threads at once: a shared weight).
#[derive(Default)]
pub(crate) struct PackCache(OnceLock<Box<[RwLock<Slot>; 2]>>);

#[derive(Default)]
struct Slot {
    valid: bool,
    buf: Vec<u32>,
    len: usize,
}

/// A valid packed operand, readable while held.
pub(crate) struct Kept<'a>(RwLockReadGuard<'a, Slot>);

impl Kept<'_> {
    /// The packed dwords, 64-byte aligned as [`pack::aligned`] gives them.
    pub(crate) fn data(&self) -> &[u32] {
        let s = &*self.0;
        let offset = s.buf.as_ptr().align_offset(64).min(pack::TILE);
        &s.buf[offset..offset + s.len]
    }
}

impl PackCache {
    /// The packed form in slot `transposed`, of `len` dwords, written by
    /// `fill` first when stale.
    pub(crate) fn get(&self, transposed: bool, len: usize, fill: impl FnOnce(&mut [u32])) -> Kept<'_> {
        let slot = &self.0.get_or_init(Box::default)[usize::from(transposed)];
        {
            let s = slot.read().unwrap_or_else(PoisonError::into_inner);
            if s.valid && s.len == len {
                return Kept(s);
            }
        }
        {
            let mut s = slot.write().unwrap_or_else(PoisonError::into_inner);
            if !(s.valid && s.len == len) {
                s.valid = false;
                fill(pack::aligned(&mut s.buf, len));
                s.len = len;
                s.valid = true;
            }
        }
        Kept(slot.read().unwrap_or_else(PoisonError::into_inner))
    }

    /// Marks both slots stale (the tensor's elements are about to change).
    #[inline]
    pub(crate) fn invalidate(&mut self) {
        if let Some(slots) = self.0.get_mut() {
            for s in slots.iter_mut() {
                s.get_mut().unwrap_or_else(PoisonError::into_inner).valid = false;
            }
        }
    }

    /// Whether a slot holds a valid pack (for tests).
    #[cfg(test)]
    pub(crate) fn is_valid(&self, transposed: bool) -> bool {
        self.0.get().is_some_and(|s| s[usize::from(transposed)].read().is_ok_and(|s| s.valid))
    }
}

/// A copy starts empty: packs are a cache, rebuilt on the copy's first use.
impl Clone for PackCache {
    fn clone(&self) -> Self {
        Self::default()
    }
}

/// Caches never make tensors differ.
impl PartialEq for PackCache {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for PackCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("PackCache")
    }
}
