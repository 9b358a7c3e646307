//! bfloat16 matrix products with f32 accumulation (mixed precision, as in
//! GPU training): the inputs of a product are rounded to bf16 (to nearest,
//! ties to even), the products summed in f32; master weights, optimiser
//! state and all element-wise work stay f32.
//!
//! [`Precision`] says which products a tape uses: [`with_precision`] sets
//! it for the current thread (and [`crate::join`]'s helper while it runs a
//! job of this thread), a [`crate::Graph`] takes it when made and keeps it
//! ([`crate::Graph::set_precision`] overrides), and [`crate::Tensor::matmul`]
//! follows it. f64 products (the gradient checks) are always f64.
//!
//! Where the products run, chosen once per process ([`bf16_path`]): AMX
//! tiles (`TDPBF16PS`) where the CPU has them and Linux grants the tile
//! state, else AVX512-BF16 (`VDPBF16PS`), else the f32 products of faer
//! (no rounding at all). Each is deterministic: the same inputs on the same
//! path give the same bits, whatever the thread count (a bf16 product is
//! never split across threads). The paths differ from each other, and from
//! f32, by rounding (within the bound tested in `tests.rs`).
//!
//! Products with an output or inner dimension below [`MIN_DIM`] stay f32:
//! a 32-wide tile would be mostly padding, and there is nothing to gain
//! on the 1-column outputs of the critics.

mod arch;
mod kept;
mod pack;
#[cfg(test)]
mod tests;

use std::cell::Cell;
use std::fmt;
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

use crate::Tensor;
use crate::matmul::Operand;
use arch::Load;
pub(crate) use kept::PackCache;
use pack::{BLOCK, Dims, Side, TILE_DWORDS};

/// The arithmetic of matrix products.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// f32 inputs, f32 products (faer).
    #[default]
    F32,
    /// Inputs rounded to bfloat16, sums in f32 ([`bf16_path`] says where).
    Bf16,
}

impl Precision {
    /// What a SAC update uses unless told otherwise: bf16 where the CPU has
    /// AMX tiles (there the update costs a third, and learns as f32 does:
    /// docs/RESULTS.md), else f32 (AVX512-BF16 alone is no faster than
    /// f32 at these shapes).
    pub fn native() -> Self {
        if bf16_path() == Bf16Path::Amx { Precision::Bf16 } else { Precision::F32 }
    }

    /// What this precision computes on this machine: [`Precision::Bf16`]
    /// where [`bf16_path`] has bf16 products, else [`Precision::F32`]. On
    /// a CPU without bf16 hardware a bf16 run is an f32 run, bit for bit:
    /// the fused ops and the subnormal flush that go with bf16 products
    /// (`Mlp`'s `linear_relu`, the policy's squash, Adam's flush) switch
    /// off with them, so no half-changed numerics are left behind.
    pub fn resolved(self) -> Self {
        match self {
            Precision::Bf16 if bf16_path() == Bf16Path::F32 => Precision::F32,
            p => p,
        }
    }

    /// `"f32"` or `"bf16"`, as in config files.
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::Bf16 => "bf16",
        }
    }
}

impl fmt::Display for Precision {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

thread_local! {
    static PRECISION: Cell<Precision> = const { Cell::new(Precision::F32) };
}

/// The precision of products made on this thread now ([`Precision::F32`]
/// unless inside [`with_precision`]).
pub fn precision() -> Precision {
    PRECISION.with(Cell::get)
}

/// Runs `f` with products in `precision` on this thread (restored after,
/// also on a panic). The scope holds [`Precision::resolved`]: bf16 on a
/// machine without bf16 products is f32.
pub fn with_precision<R>(precision: Precision, f: impl FnOnce() -> R) -> R {
    let precision = precision.resolved();
    struct Restore(Precision);
    impl Drop for Restore {
        fn drop(&mut self) {
            PRECISION.with(|p| p.set(self.0));
        }
    }
    let _restore = Restore(PRECISION.with(|p| p.replace(precision)));
    f()
}

/// Where [`Precision::Bf16`] products run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Bf16Path {
    /// AMX tiles, `TDPBF16PS`.
    Amx,
    /// AVX-512 with the BF16 extension, `VDPBF16PS`.
    Avx512Bf16,
    /// faer's f32 products (no bf16 hardware, or forced by
    /// [`BF16_PATH_VAR`]); [`Precision::Bf16`] is then exactly f32.
    F32,
}

impl Bf16Path {
    pub fn name(self) -> &'static str {
        match self {
            Bf16Path::Amx => "amx-bf16",
            Bf16Path::Avx512Bf16 => "avx512-bf16",
            Bf16Path::F32 => "f32",
        }
    }

    /// The path [`BF16_PATH_VAR`] names: `amx`, `avx512-bf16` or `f32`.
    pub fn parse(name: &str) -> Option<Self> {
        match name.trim() {
            "amx" | "amx-bf16" => Some(Bf16Path::Amx),
            "avx512-bf16" | "avx512bf16" => Some(Bf16Path::Avx512Bf16),
            "f32" => Some(Bf16Path::F32),
            _ => None,
        }
    }

    /// Whether this CPU and OS can run the path.
    pub fn available(self) -> bool {
        match self {
            Bf16Path::Amx => arch::amx_usable(),
            Bf16Path::Avx512Bf16 => arch::avx512_bf16_usable(),
            Bf16Path::F32 => true,
        }
    }
}

impl fmt::Display for Bf16Path {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The environment variable that forces [`bf16_path`]: `amx`,
/// `avx512-bf16` or `f32`, so one machine with AMX can test every path
/// (`.ci/run` runs mes-nn's and mes-sac's tests with `f32`).
pub const BF16_PATH_VAR: &str = "MES_BF16_PATH";

/// The path of this process's bf16 products: the one [`BF16_PATH_VAR`]
/// names, else the first available of AMX, AVX512-BF16 and f32, chosen
/// once (the first call asks Linux for the AMX tile state). A forced path
/// this machine lacks, or a value that names none, is said once on stderr
/// and the detected path is used.
pub fn bf16_path() -> Bf16Path {
    static PATH: OnceLock<Bf16Path> = OnceLock::new();
    *PATH.get_or_init(|| {
        let detected =
            [Bf16Path::Amx, Bf16Path::Avx512Bf16].into_iter().find(|p| p.available()).unwrap_or(Bf16Path::F32);
        let Ok(value) = std::env::var(BF16_PATH_VAR) else { return detected };
        match Bf16Path::parse(&value) {
            Some(p) if p.available() => p,
            Some(p) => {
                eprintln!("{BF16_PATH_VAR}={value}: this machine cannot run {p}; bf16 products run on {detected}");
                detected
            }
            None => {
                eprintln!(
                    "{BF16_PATH_VAR}={value:?} names no path (amx, avx512-bf16 or f32); bf16 products run on {detected}"
                );
                detected
            }
        }
    })
}

/// Output columns, output rows and inner dimension below which a bf16
/// product runs in f32 instead.
pub const MIN_DIM: usize = 16;

/// Whether a product of this shape runs in bf16 when asked to.
pub(crate) fn worth_bf16(m: usize, k: usize, n: usize) -> bool {
    m >= MIN_DIM && k >= MIN_DIM && n >= MIN_DIM
}

thread_local! {
    /// Packed left and right operands, reused between products on this
    /// thread (right ones only when not kept with their tensor).
    static PACKED_A: Cell<Vec<u32>> = const { Cell::new(Vec::new()) };
    static PACKED_B: Cell<Vec<u32>> = const { Cell::new(Vec::new()) };
}

/// Whether a product may keep its right operand's packed form with the
/// tensor for later products (see `kept.rs`): yes for a tape's borrowed
/// leaves (weights, which change once per optimiser step), no for
/// activations and gradients, which are read once.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Keep {
    No,
    B,
}

/// `dst = a b`, `dst += a b` or `dst = bias + a b`, as `start` says, on
/// `path` (which must be [`Bf16Path::available`]). B is packed once, or
/// taken from its tensor's kept packs with [`Keep::B`] (the same bits).
/// With [`crate::threads`] above one, a product of at least
/// [`crate::matmul::SPLIT_MIN_MACS`] multiply-adds and 64 rows runs as two
/// row halves on the lanes of [`crate::join`], which share packed B; each
/// output element is computed alike either way (tested).
pub(crate) fn product(
    dst: &mut Tensor<f32>,
    a: Operand<'_, f32>,
    b: Operand<'_, f32>,
    start: Start<'_>,
    path: Bf16Path,
    keep: Keep,
) {
    assert!(path.available(), "bf16 matmul on {path}, which this machine lacks");
    if path == Bf16Path::F32 {
        let accumulate = !matches!(start, Start::Zero);
        if let Start::Bias(bias) | Start::BiasRelu(bias) = start {
            fill_rows(dst.data_mut(), bias);
        }
        crate::matmul::matmul(dst, a, b, accumulate, crate::Precision::F32, crate::matmul::Keep::No);
        if matches!(start, Start::BiasRelu(_)) {
            relu_in_place(dst.data_mut());
        }
        return;
    }
    let (sa, sb) = (Side::of(a), Side::of(b));
    let ((m, k), (kb, n)) = (sa.shape(), sb.shape());
    assert!(dst.shape() == (m, n) && k == kb, "bf16 matmul: ({m}x{k}) * ({kb}x{n}) into {:?}", dst.shape());
    let dst = dst.data_mut();
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        match start {
            Start::Zero => dst.fill(0.0),
            Start::Dst => {}
            Start::Bias(bias) => fill_rows(dst, bias),
            Start::BiasRelu(bias) => {
                fill_rows(dst, bias);
                relu_in_place(dst);
            }
        }
        return;
    }
    let split = crate::threads() > 1 && m >= 64 && m * k * n >= crate::matmul::SPLIT_MIN_MACS;
    let dims = Dims::new(m, k, n);
    let packer = pack::Packer::best();
    let fill = |out: &mut [u32]| pack::pack_b(sb, dims, out, packer);
    if keep == Keep::B {
        let (tensor, transposed) = match b {
            Operand::Plain(t) => (t, false),
            Operand::Transposed(t) => (t, true),
        };
        let kept = tensor.packs().get(transposed, dims.b_len(), fill);
        product_rows(dst, sa, kept.data(), (start, path), split);
    } else {
        let mut b_buf = PACKED_B.take();
        let pb = pack::aligned(&mut b_buf, dims.b_len());
        fill(pb);
        product_rows(dst, sa, pb, (start, path), split);
        PACKED_B.set(b_buf);
    }
    crate::matmul::clear_upper_vector_state();
}

/// [`product`] into the rows `dst` (`m x n`, row-major) of `a` times the
/// packed `pb`, in two halves (a multiple of 16 rows, so the halves keep
/// whole tiles) with `split`. Packed B does not depend on `m`, so both
/// halves read the same one.
fn product_rows(dst: &mut [f32], a: Side<'_>, pb: &[u32], (start, path): (Start<'_>, Bf16Path), split: bool) {
    let (m, k) = a.shape();
    let n = dst.len() / m;
    if split {
        let h = m / 32 * 16;
        let (top, bottom) = dst.split_at_mut(h * n);
        let (a_top, a_bottom) = (a.rows(0, h), a.rows(h, m));
        crate::join(
            || product_rows(top, a_top, pb, (start, path), false),
            || product_rows(bottom, a_bottom, pb, (start, path), false),
        );
        return;
    }
    let dims = Dims::new(m, k, n);
    let mut a_buf = PACKED_A.take();
    let pa = pack::aligned(&mut a_buf, dims.a_len());
    pack::pack_a(a, dims, pa, pack::Packer::best());
    match path {
        Bf16Path::Amx => {
            let tiles = arch::AmxTiles::begin().expect("AMX is available");
            for_blocks(dims, (pa, pb), dst, start, |a, b, c, ldc, load| tiles.block(a, b, dims.kbs, c, ldc, load));
        }
        Bf16Path::Avx512Bf16 => {
            for_blocks(dims, (pa, pb), dst, start, |a, b, c, ldc, load| {
                arch::avx512_block(a, b, dims.kbs, c, ldc, load)
            });
        }
        Bf16Path::F32 => unreachable!("f32 runs through faer"),
    }
    PACKED_A.set(a_buf);
}

/// Every row of `dst` set to `row`.
fn fill_rows(dst: &mut [f32], row: &[f32]) {
    for r in dst.chunks_exact_mut(row.len().max(1)) {
        r.copy_from_slice(row);
    }
}

/// Where a product's sums start.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Start<'a> {
    /// `dst = a b`.
    Zero,
    /// `dst += a b`.
    Dst,
    /// `dst = bias + a b` with the `1 x n` row `bias` in every row (read
    /// by the kernel directly: no pass that copies it into `dst` first).
    Bias(&'a [f32]),
    /// `dst = relu(bias + a b)`: as `Bias`, with the ReLU applied to each
    /// output block while it is in L1 (no pass of its own).
    BiasRelu(&'a [f32]),
}

/// ReLU as the tape's op computes it (`v > 0 ? v : 0`, so NaN gives 0).
#[inline(always)]
pub(crate) fn relu_in_place(x: &mut [f32]) {
    for v in x {
        *v = if *v > 0.0 { *v } else { 0.0 };
    }
}

/// Runs `kernel(a_block, b_block, c, ldc, load)` over the 32 x 32 blocks
/// of the output, row blocks outer (a block row of packed A, `2 kbs` KiB,
/// stays in L1 while B streams). Whole blocks are computed in place;
/// blocks cut by the edge of the output go through a 32 x 32 scratch
/// block, so the kernel never sees a partial block.
fn for_blocks(
    dims: Dims,
    (pa, pb): (&[u32], &[u32]),
    dst: &mut [f32],
    start: Start<'_>,
    mut kernel: impl FnMut(&[u32], &[u32], &mut [f32], usize, Load<'_>),
) {
    let (m, n) = (dims.m, dims.n);
    let span = 2 * dims.kbs * TILE_DWORDS;
    #[repr(align(64))]
    struct Scratch([f32; BLOCK * BLOCK]);
    let mut scratch = Scratch([0.0; BLOCK * BLOCK]);
    let scratch = &mut scratch.0;
    let mut bias_block;
    for bm in 0..dims.mt / 2 {
        let a = &pa[bm * span..(bm + 1) * span];
        for bn in 0..dims.nt / 2 {
            let b = &pb[bn * span..(bn + 1) * span];
            let (r0, c0) = (bm * BLOCK, bn * BLOCK);
            let (rows, cols) = ((m - r0).min(BLOCK), (n - c0).min(BLOCK));
            let load = match start {
                Start::Zero => Load::Zero,
                Start::Dst => Load::Out,
                Start::Bias(bias) | Start::BiasRelu(bias) => {
                    bias_block = [0.0; BLOCK];
                    bias_block[..cols].copy_from_slice(&bias[c0..c0 + cols]);
                    Load::Rows(&bias_block)
                }
            };
            let relu = matches!(start, Start::BiasRelu(_));
            if rows == BLOCK && cols == BLOCK {
                kernel(a, b, &mut dst[r0 * n + c0..], n, load);
                if relu {
                    for r in 0..BLOCK {
                        relu_in_place(&mut dst[(r0 + r) * n + c0..][..BLOCK]);
                    }
                }
                continue;
            }
            scratch.fill(0.0);
            if matches!(start, Start::Dst) {
                for r in 0..rows {
                    scratch[r * BLOCK..r * BLOCK + cols].copy_from_slice(&dst[(r0 + r) * n + c0..][..cols]);
                }
            }
            kernel(a, b, scratch, BLOCK, load);
            if relu {
                relu_in_place(scratch);
            }
            for r in 0..rows {
                dst[(r0 + r) * n + c0..][..cols].copy_from_slice(&scratch[r * BLOCK..r * BLOCK + cols]);
            }
        }
    }
}
