//! The only `unsafe` code of the bf16 products: what the CPU and Linux
//! allow, and the two kernels, each computing one 32 x 32 output block
//! `C (+)= A B` from the packed layouts of `pack.rs`:
//!
//! - AMX: `LDTILECFG` once per product (16 rows x 64 bytes in all 8
//!   tiles), then per 32 `k` four `TILELOADD`s (two A tiles, two B tiles)
//!   and four `TDPBF16PS` into the accumulators `tmm0..tmm3`.
//! - AVX512-BF16: eight rows at a time, 16 `zmm` accumulators, a pair of
//!   A broadcast against a row of pairs of B (`VDPBF16PS`).
//!
//! Both are written in `asm!` or `core::arch` intrinsics, stable Rust.
//! The safe wrappers check every length the raw code relies on.

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::{
    __m512, __m512bh, __m512i, _mm512_dpbf16_ps, _mm512_loadu_ps, _mm512_set1_epi32, _mm512_setzero_ps,
};
use std::marker::PhantomData;
use std::sync::OnceLock;

use super::pack::{BLOCK, TILE, TILE_DWORDS};

/// Whether this CPU has AMX-BF16 and Linux lets this process use the tile
/// data (asked once per process).
pub(super) fn amx_usable() -> bool {
    static USABLE: OnceLock<bool> = OnceLock::new();
    *USABLE.get_or_init(|| cpu_has_amx() && request_tile_data())
}

/// Whether this CPU (and OS) run AVX512-BF16.
pub(super) fn avx512_bf16_usable() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512bf16")
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// CPUID leaf 7: EDX bit 22 is AMX-BF16, bit 24 AMX-TILE. (`std`'s
/// detection of AMX is not stable in Rust 1.95.)
fn cpu_has_amx() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{__cpuid, __cpuid_count};
        if __cpuid(0).eax < 7 {
            return false;
        }
        let edx = __cpuid_count(7, 0).edx;
        (edx >> 22) & 1 == 1 && (edx >> 24) & 1 == 1
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// `arch_prctl(ARCH_REQ_XCOMP_PERM, XFEATURE_XTILEDATA)`: Linux (5.16 and
/// later) hands out the 8 KiB tile state only to processes that ask;
/// without it the first tile instruction raises SIGILL. The permission is
/// process-wide. Any error (older kernel, other OS, seccomp) means no AMX.
fn request_tile_data() -> bool {
    #[cfg(all(target_arch = "x86_64", target_os = "linux"))]
    {
        const SYS_ARCH_PRCTL: usize = 158;
        const ARCH_REQ_XCOMP_PERM: usize = 0x1023;
        const XFEATURE_XTILEDATA: usize = 18;
        let ret: isize;
        // SAFETY: this request takes two integers, reads and writes no
        // memory of ours and only extends the process's permitted
        // xsave features; the `syscall` instruction clobbers rcx and r11,
        // declared, and the result comes back in rax.
        unsafe {
            std::arch::asm!(
                "syscall",
                inlateout("rax") SYS_ARCH_PRCTL as isize => ret,
                in("rdi") ARCH_REQ_XCOMP_PERM,
                in("rsi") XFEATURE_XTILEDATA,
                lateout("rcx") _,
                lateout("r11") _,
                options(nostack, preserves_flags),
            );
        }
        ret == 0
    }
    #[cfg(not(all(target_arch = "x86_64", target_os = "linux")))]
    false
}

/// Checks what both kernels read and write: `kbs` tiles of each of the two
/// tile rows (columns) of `a` (`b`), and a 32 x 32 block of `c` with row
/// stride `ldc`.
fn check_block(a: &[u32], b: &[u32], kbs: usize, c: &[f32], ldc: usize) {
    assert!(kbs > 0, "bf16 block: no k");
    assert!(a.len() >= 2 * kbs * TILE_DWORDS && b.len() >= 2 * kbs * TILE_DWORDS, "bf16 block: short operands");
    assert!(ldc >= BLOCK && c.len() >= (BLOCK - 1) * ldc + BLOCK, "bf16 block: short output");
}

/// Where a block's f32 sums start.
#[derive(Clone, Copy, Debug)]
pub(super) enum Load<'a> {
    /// At zero: `C = A B`.
    Zero,
    /// At the block's values in `c`: `C += A B`.
    Out,
    /// At these 32 values in every row (a bias row): `C = bias + A B`.
    Rows(&'a [f32; BLOCK]),
}

/// The tile configuration is loaded while this lives, on this thread (so
/// it is neither `Send` nor `Sync`); dropping it releases the tiles.
#[derive(Debug)]
pub(super) struct AmxTiles {
    _this_thread: PhantomData<*const ()>,
}

/// `LDTILECFG`'s 64 bytes: palette 1, all 8 tiles 16 rows x 64 bytes.
#[repr(C, align(64))]
struct TileConfig([u8; 64]);

impl TileConfig {
    fn full() -> Self {
        let mut cfg = [0u8; 64];
        cfg[0] = 1;
        for t in 0..8 {
            cfg[16 + 2 * t..18 + 2 * t].copy_from_slice(&64u16.to_le_bytes());
            cfg[48 + t] = TILE as u8;
        }
        Self(cfg)
    }
}

impl AmxTiles {
    /// Loads the tile configuration; `None` where AMX is not usable.
    pub(super) fn begin() -> Option<Self> {
        if !amx_usable() {
            return None;
        }
        let cfg = TileConfig::full();
        #[cfg(target_arch = "x86_64")]
        // SAFETY: AMX is present and permitted (checked above); the
        // configuration is 64 valid bytes (palette 1, 16 rows x 64 bytes
        // per tile, within palette 1's limits).
        unsafe {
            std::arch::asm!("ldtilecfg [{}]", in(reg) cfg.0.as_ptr(), options(nostack, readonly, preserves_flags))
        };
        Some(Self { _this_thread: PhantomData })
    }

    /// `C (+)= A B` for one 32 x 32 block: `a` holds the block's two tile
    /// rows of packed A (`kbs` tiles each, the second after the first), `b`
    /// its two tile columns of packed B; `c` the block at row stride `ldc`,
    /// overwritten with the sums started as `load` says.
    pub(super) fn block(&self, a: &[u32], b: &[u32], kbs: usize, c: &mut [f32], ldc: usize, load: Load<'_>) {
        check_block(a, b, kbs, c, ldc);
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the configuration is loaded (`self` exists on this
        // thread); every tile read lies in `a` and `b` and every C row
        // read and written in `c` (checked above).
        unsafe {
            amx_block(a.as_ptr(), b.as_ptr(), kbs, c.as_mut_ptr(), ldc, load)
        }
    }
}

impl Drop for AmxTiles {
    fn drop(&mut self) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: AMX is usable (this value exists); TILERELEASE returns
        // the tiles to their initial state.
        unsafe {
            std::arch::asm!("tilerelease", options(nostack, nomem, preserves_flags))
        };
    }
}

/// # Safety
/// The tile configuration of [`TileConfig::full`] is loaded on this
/// thread; `a` and `b` hold `2 * kbs` tiles each; `c` is valid for 32 rows
/// of 32 f32 at a stride of `ldc` elements.
#[cfg(target_arch = "x86_64")]
unsafe fn amx_block(a: *const u32, b: *const u32, kbs: usize, c: *mut f32, ldc: usize, load: Load<'_>) {
    let (tile_stride, c_stride) = (TILE * 4, ldc * 4);
    // SAFETY: in bounds by the contract (row 16, column 16 of the block).
    let (c01, c10) = unsafe { (c.add(TILE), c.add(TILE * ldc)) };
    // SAFETY: likewise.
    let c11 = unsafe { c10.add(TILE) };
    let start = match load {
        Load::Zero => None,
        Load::Out => Some((c.cast_const(), c01.cast_const(), c10.cast_const(), c11.cast_const(), c_stride)),
        // Row stride 0: every row of the tile reads the same 16 values.
        Load::Rows(row) => {
            let (left, right) = (row.as_ptr(), row[TILE..].as_ptr());
            Some((left, right, left, right, 0))
        }
    };
    if let Some((s00, s01, s10, s11, stride)) = start {
        // SAFETY: 16 rows of 64 bytes at each corner, inside `c` (`Out`),
        // or the same 64 bytes 16 times, inside the row (`Rows`).
        unsafe {
            std::arch::asm!(
                "tileloadd tmm0, [{c00} + {s}*1]",
                "tileloadd tmm1, [{c01} + {s}*1]",
                "tileloadd tmm2, [{c10} + {s}*1]",
                "tileloadd tmm3, [{c11} + {s}*1]",
                c00 = in(reg) s00, c01 = in(reg) s01, c10 = in(reg) s10, c11 = in(reg) s11, s = in(reg) stride,
                options(nostack, readonly, preserves_flags),
            );
        }
    } else {
        // SAFETY: touches tile registers only.
        unsafe {
            std::arch::asm!(
                "tilezero tmm0",
                "tilezero tmm1",
                "tilezero tmm2",
                "tilezero tmm3",
                options(nostack, nomem, preserves_flags)
            )
        };
    }
    for kb in 0..kbs {
        // SAFETY: tile `kb` of each tile row (column) lies inside `a` (`b`).
        let (a0, a1, b0, b1) = unsafe {
            (
                a.add(kb * TILE_DWORDS),
                a.add((kbs + kb) * TILE_DWORDS),
                b.add(kb * TILE_DWORDS),
                b.add((kbs + kb) * TILE_DWORDS),
            )
        };
        // SAFETY: four 1 KiB tiles read from the operands; the products
        // accumulate in tile registers.
        unsafe {
            std::arch::asm!(
                // Each product starts as soon as its two tiles are in.
                "tileloadd tmm4, [{a0} + {s}*1]",
                "tileloadd tmm6, [{b0} + {s}*1]",
                "tdpbf16ps tmm0, tmm4, tmm6",
                "tileloadd tmm7, [{b1} + {s}*1]",
                "tdpbf16ps tmm1, tmm4, tmm7",
                "tileloadd tmm5, [{a1} + {s}*1]",
                "tdpbf16ps tmm2, tmm5, tmm6",
                "tdpbf16ps tmm3, tmm5, tmm7",
                a0 = in(reg) a0, a1 = in(reg) a1, b0 = in(reg) b0, b1 = in(reg) b1, s = in(reg) tile_stride,
                options(nostack, readonly, preserves_flags),
            );
        }
    }
    // SAFETY: 16 rows of 64 bytes at each corner, inside `c`.
    unsafe {
        std::arch::asm!(
            "tilestored [{c00} + {s}*1], tmm0",
            "tilestored [{c01} + {s}*1], tmm1",
            "tilestored [{c10} + {s}*1], tmm2",
            "tilestored [{c11} + {s}*1], tmm3",
            c00 = in(reg) c, c01 = in(reg) c01, c10 = in(reg) c10, c11 = in(reg) c11, s = in(reg) c_stride,
            options(nostack, preserves_flags),
        );
    }
}

/// [`AmxTiles::block`] on AVX512-BF16.
///
/// # Panics
/// Where the CPU lacks AVX512-BF16 (callers check [`avx512_bf16_usable`]).
pub(super) fn avx512_block(a: &[u32], b: &[u32], kbs: usize, c: &mut [f32], ldc: usize, load: Load<'_>) {
    check_block(a, b, kbs, c, ldc);
    assert!(avx512_bf16_usable(), "AVX512-BF16 kernel on a CPU without it");
    #[cfg(target_arch = "x86_64")]
    // SAFETY: the CPU has the features the kernel is compiled for (checked
    // above); every read and write is inside the slices (checked above).
    unsafe {
        avx512_kernel(a.as_ptr(), b.as_ptr(), kbs, c.as_mut_ptr(), ldc, load);
    }
}

/// # Safety
/// AVX512F and AVX512-BF16 are present; the pointers are as for [`amx_block`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bf16")]
unsafe fn avx512_kernel(a: *const u32, b: *const u32, kbs: usize, c: *mut f32, ldc: usize, load: Load<'_>) {
    const ROWS: usize = 8;
    for group in 0..BLOCK / ROWS {
        // SAFETY (all offsets below): inside the tiles and the block, by
        // the contract: tile row `group / 2`, rows `8 (group % 2)..+8`.
        let at = unsafe { a.add((group / 2) * kbs * TILE_DWORDS + (group % 2) * ROWS * TILE) };
        let cg = unsafe { c.add(group * ROWS * ldc) };
        let mut acc: [[__m512; 2]; ROWS] = [[_mm512_setzero_ps(); 2]; ROWS];
        match load {
            Load::Zero => {}
            Load::Out => {
                for (r, row) in acc.iter_mut().enumerate() {
                    // SAFETY: row `r` of this group, columns 0..32.
                    unsafe { *row = [_mm512_loadu_ps(cg.add(r * ldc)), _mm512_loadu_ps(cg.add(r * ldc + TILE))] };
                }
            }
            Load::Rows(values) => {
                // SAFETY: the 32 values of the row.
                let start = unsafe { [_mm512_loadu_ps(values.as_ptr()), _mm512_loadu_ps(values.as_ptr().add(TILE))] };
                acc = [start; ROWS];
            }
        }
        for kb in 0..kbs {
            let (ak, b0, b1) =
                unsafe { (at.add(kb * TILE_DWORDS), b.add(kb * TILE_DWORDS), b.add((kbs + kb) * TILE_DWORDS)) };
            for p in 0..TILE {
                // SAFETY: pair-row `p` of two B tiles (64 bytes each);
                // __m512bh and __m512 are both 64 plain bytes.
                let (bv0, bv1) = unsafe {
                    (
                        std::mem::transmute::<__m512, __m512bh>(_mm512_loadu_ps(b0.add(p * TILE).cast())),
                        std::mem::transmute::<__m512, __m512bh>(_mm512_loadu_ps(b1.add(p * TILE).cast())),
                    )
                };
                for (r, row) in acc.iter_mut().enumerate() {
                    // SAFETY: pair `p` of row `r`; the transmute as above.
                    let av = unsafe {
                        std::mem::transmute::<__m512i, __m512bh>(_mm512_set1_epi32(*ak.add(r * TILE + p) as i32))
                    };
                    row[0] = _mm512_dpbf16_ps(row[0], av, bv0);
                    row[1] = _mm512_dpbf16_ps(row[1], av, bv1);
                }
            }
        }
        for (r, row) in acc.iter().enumerate() {
            // SAFETY: row `r` of this group, columns 0..32.
            unsafe {
                std::arch::x86_64::_mm512_storeu_ps(cg.add(r * ldc), row[0]);
                std::arch::x86_64::_mm512_storeu_ps(cg.add(r * ldc + TILE), row[1]);
            }
        }
    }
}

/// Whether the AVX-512 tile packers run here (AVX512F, BW and BF16).
pub(super) fn simd_pack_usable() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        avx512_bf16_usable() && std::arch::is_x86_feature_detected!("avx512bw")
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// A window of a stored row-major matrix, as the packers read it: `rows`
/// rows of `cols` values, row `r` starting at `r * ld` in `data`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Stored<'a> {
    pub data: &'a [f32],
    pub rows: usize,
    pub cols: usize,
    pub ld: usize,
}

impl Stored<'_> {
    /// Whether `data` holds every row of the window (checked before any raw read).
    fn holds_its_rows(&self) -> bool {
        self.cols <= self.ld && (self.rows == 0 || self.data.len() >= (self.rows - 1) * self.ld + self.cols)
    }
}

/// One tile of packed pairs from 16 runs of 32 values: run `l` is stored
/// row `row0 + l`, columns `col0..col0 + 32` (zeros outside the matrix);
/// it becomes tile row `l`, or tile column `l` with `transpose`.
/// Bit-for-bit what `pack::tile_from_runs` gives.
///
/// # Panics
/// Without AVX512F/BW/BF16 ([`simd_pack_usable`]), or with `tile` shorter than a tile.
pub(super) fn tile_from_runs(src: Stored<'_>, row0: usize, col0: usize, transpose: bool, tile: &mut [u32]) {
    assert!(simd_pack_usable() && tile.len() >= TILE_DWORDS && src.holds_its_rows());
    #[cfg(target_arch = "x86_64")]
    // SAFETY: the features are present (checked above); `simd` reads only
    // in-bounds lanes (masked loads) and writes inside `tile`.
    unsafe {
        simd::tile(src, row0, col0, transpose, true, tile)
    }
}

/// One tile of packed pairs from 16 pairs of runs of 16 values: pair `p`
/// is stored rows `row0 + 2p` (low halves) and `row0 + 2p + 1`, columns
/// `col0..col0 + 16`; it becomes tile row `p`, or tile column `p` with
/// `transpose`. Bit-for-bit what `pack::tile_from_pairs` gives.
///
/// # Panics
/// As [`tile_from_runs`].
pub(super) fn tile_from_pairs(src: Stored<'_>, row0: usize, col0: usize, transpose: bool, tile: &mut [u32]) {
    assert!(simd_pack_usable() && tile.len() >= TILE_DWORDS && src.holds_its_rows());
    #[cfg(target_arch = "x86_64")]
    // SAFETY: as in `tile_from_runs`.
    unsafe {
        simd::tile(src, row0, col0, transpose, false, tile)
    }
}

#[cfg(target_arch = "x86_64")]
mod simd {
    use std::arch::x86_64::*;

    use super::{Stored, TILE};

    /// Stored row `r`, columns `c0..c0 + 16`, zeros outside the matrix.
    ///
    /// # Safety
    /// `src` holds its rows (`Stored::holds_its_rows`).
    #[target_feature(enable = "avx512f")]
    unsafe fn load16(src: Stored<'_>, r: usize, c0: usize) -> __m512 {
        if r >= src.rows || c0 >= src.cols {
            return _mm512_setzero_ps();
        }
        let valid = (src.cols - c0).min(TILE);
        let mask = if valid == TILE { u16::MAX } else { (1u16 << valid) - 1 };
        // SAFETY: row `r` starts at `r * ld`; lanes `0..valid` lie in its
        // `cols` values (in `data` by the contract) and the masked-off lanes
        // are not read.
        unsafe { _mm512_maskz_loadu_ps(mask, src.data.as_ptr().add(r * src.ld + c0)) }
    }

    /// One tile (see `tile_from_runs` / `tile_from_pairs`).
    ///
    /// # Safety
    /// AVX512F, BW and BF16 are present; `src` holds its rows; `tile`
    /// holds 256.
    #[target_feature(enable = "avx512f,avx512bw,avx512bf16")]
    pub(super) unsafe fn tile(
        src: Stored<'_>,
        row0: usize,
        col0: usize,
        transpose: bool,
        runs: bool,
        tile: &mut [u32],
    ) {
        // `VCVTNE2PS2BF16` puts the second operand's 16 bf16 in the low
        // words, the first's in the high ones; a pair-row interleaves them.
        let interleave = _mm512_set_epi16(
            31, 15, 30, 14, 29, 13, 28, 12, 27, 11, 26, 10, 25, 9, 24, 8, 23, 7, 22, 6, 21, 5, 20, 4, 19, 3, 18, 2, 17,
            1, 16, 0,
        );
        let mut lines = [_mm512_setzero_si512(); TILE];
        for (l, line) in lines.iter_mut().enumerate() {
            // SAFETY: `load16` reads in bounds only (the caller's contract).
            // __m512bh and __m512i are both 64 plain bytes.
            *line = unsafe {
                if runs {
                    let (a, b) = (load16(src, row0 + l, col0), load16(src, row0 + l, col0 + TILE));
                    std::mem::transmute::<__m512bh, __m512i>(_mm512_cvtne2ps_pbh(b, a))
                } else {
                    let (lo, hi) = (load16(src, row0 + 2 * l, col0), load16(src, row0 + 2 * l + 1, col0));
                    let words = std::mem::transmute::<__m512bh, __m512i>(_mm512_cvtne2ps_pbh(hi, lo));
                    _mm512_permutexvar_epi16(interleave, words)
                }
            };
        }
        if transpose {
            lines = transpose16(lines);
        }
        for (r, line) in lines.iter().enumerate() {
            // SAFETY: row `r` of the tile, inside `tile` (256 dwords).
            unsafe { _mm512_storeu_si512(tile.as_mut_ptr().add(r * TILE).cast(), *line) };
        }
    }

    /// The transpose of a 16 x 16 matrix of dwords (row `i` in `r[i]`).
    #[target_feature(enable = "avx512f")]
    fn transpose16(r: [__m512i; TILE]) -> [__m512i; TILE] {
        // Within each 128-bit lane L: t[2a] = rows 2a, 2a + 1 at columns
        // 4L, 4L + 1 interleaved; t[2a + 1] at 4L + 2, 4L + 3.
        let t: [__m512i; TILE] = std::array::from_fn(|i| {
            let (x, y) = (r[i & !1], r[i | 1]);
            if i % 2 == 0 { _mm512_unpacklo_epi32(x, y) } else { _mm512_unpackhi_epi32(x, y) }
        });
        // s[4b + j], lane L: rows 4b..4b + 4 of column 4L + j.
        let s: [__m512i; TILE] = std::array::from_fn(|i| {
            let (b, j) = (i / 4, i % 4);
            let (x, y) = (t[4 * b + j / 2], t[4 * b + 2 + j / 2]);
            if j % 2 == 0 { _mm512_unpacklo_epi64(x, y) } else { _mm512_unpackhi_epi64(x, y) }
        });
        // Column 4L + j: lane L of s[j], s[4 + j], s[8 + j], s[12 + j].
        let mut out = [_mm512_setzero_si512(); TILE];
        for j in 0..4 {
            let p0 = _mm512_shuffle_i32x4::<0x44>(s[j], s[4 + j]);
            let p1 = _mm512_shuffle_i32x4::<0xee>(s[j], s[4 + j]);
            let q0 = _mm512_shuffle_i32x4::<0x44>(s[8 + j], s[12 + j]);
            let q1 = _mm512_shuffle_i32x4::<0xee>(s[8 + j], s[12 + j]);
            out[j] = _mm512_shuffle_i32x4::<0x88>(p0, q0);
            out[4 + j] = _mm512_shuffle_i32x4::<0xdd>(p0, q0);
            out[8 + j] = _mm512_shuffle_i32x4::<0x88>(p1, q1);
            out[12 + j] = _mm512_shuffle_i32x4::<0xdd>(p1, q1);
        }
        out
    }
}
