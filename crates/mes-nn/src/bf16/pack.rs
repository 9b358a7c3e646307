//! f32 -> bfloat16 rounding and the tile layout both bf16 kernels read.
//!
//! A bf16 pair is one dword: the element of even `k` in the low half, odd
//! `k` in the high half, as `TDPBF16PS` and `VDPBF16PS` multiply them.
//! `k` is padded with zeros to a multiple of [`KBLK`], rows and columns to
//! a multiple of [`BLOCK`]; zeros add nothing to a product, so padding
//! never changes a result.
//!
//! - Packed A (`m x k`): tiles `(t, kb)` of 16 rows x 16 pairs, tile at
//!   `(t * kbs + kb) * 256` dwords; row `r`, pair `p` holds
//!   `A[16t + r][32kb + 2p ..= 32kb + 2p + 1]`.
//! - Packed B (`k x n`): tiles `(t, kb)` of 16 pair-rows x 16 columns;
//!   pair-row `p`, column `c` holds `B[32kb + 2p ..= 32kb + 2p + 1][16t + c]`
//!   (the "VNNI" layout).
//!
//! Plain A and plain B read contiguous runs of the source; a transposed
//! source is converted the other way round into a 16 x 16 block of pairs
//! and transposed as dwords in L1.

use crate::matmul::Operand;

/// Rows of a tile and pairs (dwords) in one of its rows.
pub(crate) const TILE: usize = 16;
/// `k` values covered by one tile (16 pairs).
pub(crate) const KBLK: usize = 32;
/// Rows and columns of one output block: 2 x 2 tiles.
pub(crate) const BLOCK: usize = 32;
/// Dwords in one tile (1 KiB).
pub(crate) const TILE_DWORDS: usize = TILE * TILE;

/// `x` rounded to bfloat16, to nearest with ties to even (the top 16 bits
/// of the f32 after rounding), as `VCVTNE2PS2BF16` does: NaN stays NaN
/// (quieted), overflow gives inf, and subnormal inputs count as (signed)
/// zero, as both kernels would treat them anyway.
#[inline(always)]
pub(crate) fn to_bf16(x: f32) -> u16 {
    let b = x.to_bits();
    if x.is_nan() {
        ((b >> 16) as u16) | 0x40
    } else if b & 0x7f80_0000 == 0 {
        ((b >> 16) as u16) & 0x8000
    } else {
        (b.wrapping_add(0x7fff + ((b >> 16) & 1)) >> 16) as u16
    }
}

/// The f32 value of a bfloat16.
#[cfg(test)]
pub(crate) fn from_bf16(h: u16) -> f32 {
    f32::from_bits(u32::from(h) << 16)
}

#[inline(always)]
fn pair(lo: f32, hi: f32) -> u32 {
    u32::from(to_bf16(lo)) | (u32::from(to_bf16(hi)) << 16)
}

/// The padded sizes of one product `(m x k) * (k x n)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Dims {
    pub m: usize,
    pub k: usize,
    pub n: usize,
    /// Tile rows of packed A (a multiple of 2).
    pub mt: usize,
    /// Tile columns of packed B (a multiple of 2).
    pub nt: usize,
    /// Tiles along `k`.
    pub kbs: usize,
}

impl Dims {
    pub(crate) fn new(m: usize, k: usize, n: usize) -> Self {
        Self { m, k, n, mt: m.div_ceil(BLOCK) * 2, nt: n.div_ceil(BLOCK) * 2, kbs: k.div_ceil(KBLK).max(1) }
    }

    pub(crate) fn a_len(&self) -> usize {
        self.mt * self.kbs * TILE_DWORDS
    }

    pub(crate) fn b_len(&self) -> usize {
        self.nt * self.kbs * TILE_DWORDS
    }
}

use super::arch::{self, Stored};

/// An operand: a window of its stored matrix and whether it is used transposed.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Side<'a> {
    stored: Stored<'a>,
    transposed: bool,
}

impl<'a> Side<'a> {
    pub(crate) fn of(op: Operand<'a, f32>) -> Self {
        let (t, transposed) = match op {
            Operand::Plain(t) => (t, false),
            Operand::Transposed(t) => (t, true),
        };
        Self { stored: Stored { data: t.data(), rows: t.rows(), cols: t.cols(), ld: t.cols() }, transposed }
    }

    /// Rows and columns as used.
    pub(crate) fn shape(&self) -> (usize, usize) {
        let s = &self.stored;
        if self.transposed { (s.cols, s.rows) } else { (s.rows, s.cols) }
    }

    /// Rows `r0..r1` as used (columns of the stored matrix when transposed).
    pub(crate) fn rows(self, r0: usize, r1: usize) -> Self {
        let s = self.stored;
        let stored = if self.transposed {
            Stored { data: &s.data[r0.min(s.data.len())..], cols: r1 - r0, ..s }
        } else {
            Stored { data: &s.data[(r0 * s.ld).min(s.data.len())..], rows: r1 - r0, ..s }
        };
        Self { stored, ..self }
    }
}

/// Stored row `r`, columns `c0..c0 + N`, zeros outside the matrix.
#[inline(always)]
fn run<const N: usize>(src: Stored<'_>, r: usize, c0: usize) -> [f32; N] {
    let mut out = [0.0f32; N];
    if r < src.rows && c0 < src.cols {
        let end = (c0 + N).min(src.cols);
        out[..end - c0].copy_from_slice(&src.data[r * src.ld + c0..r * src.ld + end]);
    }
    out
}

#[inline(always)]
fn store_tile(lines: &[[u32; TILE]; TILE], transpose: bool, tile: &mut [u32]) {
    for r in 0..TILE {
        for c in 0..TILE {
            tile[r * TILE + c] = if transpose { lines[c][r] } else { lines[r][c] };
        }
    }
}

/// The portable form of [`arch::tile_from_runs`] (same bits).
pub(crate) fn tile_from_runs(src: Stored<'_>, row0: usize, col0: usize, transpose: bool, tile: &mut [u32]) {
    let lines: [[u32; TILE]; TILE] = std::array::from_fn(|l| {
        let v = run::<KBLK>(src, row0 + l, col0);
        std::array::from_fn(|p| pair(v[2 * p], v[2 * p + 1]))
    });
    store_tile(&lines, transpose, tile);
}

/// The portable form of [`arch::tile_from_pairs`] (same bits).
pub(crate) fn tile_from_pairs(src: Stored<'_>, row0: usize, col0: usize, transpose: bool, tile: &mut [u32]) {
    let lines: [[u32; TILE]; TILE] = std::array::from_fn(|p| {
        let (lo, hi) = (run::<TILE>(src, row0 + 2 * p, col0), run::<TILE>(src, row0 + 2 * p + 1, col0));
        std::array::from_fn(|c| pair(lo[c], hi[c]))
    });
    store_tile(&lines, transpose, tile);
}

/// Which tile builders run: AVX-512 where present, else the portable ones.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Packer {
    Simd,
    Portable,
}

impl Packer {
    pub(crate) fn best() -> Self {
        if arch::simd_pack_usable() { Packer::Simd } else { Packer::Portable }
    }

    fn runs(self, src: Stored<'_>, row0: usize, col0: usize, transpose: bool, tile: &mut [u32]) {
        match self {
            Packer::Simd => arch::tile_from_runs(src, row0, col0, transpose, tile),
            Packer::Portable => tile_from_runs(src, row0, col0, transpose, tile),
        }
    }

    fn pairs(self, src: Stored<'_>, row0: usize, col0: usize, transpose: bool, tile: &mut [u32]) {
        match self {
            Packer::Simd => arch::tile_from_pairs(src, row0, col0, transpose, tile),
            Packer::Portable => tile_from_pairs(src, row0, col0, transpose, tile),
        }
    }
}

/// `len` dwords of `buf` starting on a 64-byte boundary: a tile row is then
/// one cache line (a row across two lines made each tile load twice as slow).
/// The buffer only grows (every packer writes all of its tiles, so stale
/// contents never matter), so products of changing sizes do not zero it
/// again and again.
pub(crate) fn aligned(buf: &mut Vec<u32>, len: usize) -> &mut [u32] {
    if buf.len() < len + TILE {
        buf.resize(len + TILE, 0);
    }
    let offset = buf.as_ptr().align_offset(64).min(TILE);
    &mut buf[offset..offset + len]
}

/// Packs the left operand of `dims` into `out` ([`Dims::a_len`] dwords).
pub(crate) fn pack_a(a: Side<'_>, dims: Dims, out: &mut [u32], packer: Packer) {
    assert_eq!(out.len(), dims.a_len(), "packed A");
    pack(a, dims.mt, dims.kbs, out, packer, false);
}

/// Packs the right operand of `dims` into `out` ([`Dims::b_len`] dwords).
pub(crate) fn pack_b(b: Side<'_>, dims: Dims, out: &mut [u32], packer: Packer) {
    assert_eq!(out.len(), dims.b_len(), "packed B");
    pack(b, dims.nt, dims.kbs, out, packer, true);
}

/// `tiles x kbs` tiles of one operand. A's tile rows run along `k` in a
/// stored row when A is plain, B's when B is transposed (`B[kk][j]` stored
/// at `[j][kk]`); otherwise a tile pairs up stored rows `kk`, `kk + 1`. A
/// transposed source is transposed back in the tile.
fn pack(op: Side<'_>, tiles: usize, kbs: usize, out: &mut [u32], packer: Packer, is_b: bool) {
    let (src, transposed) = (op.stored, op.transposed);
    for t in 0..tiles {
        for kb in 0..kbs {
            let at = (t * kbs + kb) * TILE_DWORDS;
            let tile = &mut out[at..at + TILE_DWORDS];
            if transposed == is_b {
                packer.runs(src, t * TILE, kb * KBLK, transposed, tile);
            } else {
                packer.pairs(src, kb * KBLK, t * TILE, transposed, tile);
            }
        }
    }
}

/// A tensor with every element rounded to bf16 (for tests and references).
#[cfg(test)]
pub(crate) fn rounded(t: &crate::Tensor<f32>) -> crate::Tensor<f32> {
    t.map(|x| from_bf16(to_bf16(x)))
}
