//! The bf16 products against an f64 reference, on every path this machine
//! has (each forced through `product`'s `path` argument).
//!
//! The bound. bf16 keeps 8 significant bits, so rounding to nearest has
//! relative error at most `u = 2^-8` (half the spacing 2^-7 of [1, 2)).
//! The products of two rounded inputs are exact in f32 (8 + 8 bits) and
//! satisfy `|a~ b~ - a b| <= (2u + u^2) |a| |b|`. Summing `k` of them onto
//! the initial `c` in f32, in any order, adds at most
//! `gamma_{k+1} (|c| + sum |a~| |b~|)` with `gamma_j = j 2^-24 / (1 - j 2^-24)`
//! and `|a~| |b~| <= (1 + u)^2 |a| |b|`. So each element obeys
//! `|c~ - c| <= (2u + u^2) S + gamma_{k+1} (|c0| + (1 + u)^2 S)`, `S = sum_k |a| |b|`.
//! (Inputs below 2^-126 count as zero in both kernels; the test data has none.)

use super::*;
use crate::{seeded_rng, uniform};

const U: f64 = 1.0 / 256.0;

fn gamma(j: usize) -> f64 {
    let x = j as f64 * f64::from(f32::EPSILON) / 2.0;
    x / (1.0 - x)
}

/// Element `(i, j)` of the operand in its logical orientation.
fn at(op: Operand<'_, f32>, i: usize, j: usize) -> f64 {
    f64::from(match op {
        Operand::Plain(t) => t.get(i, j),
        Operand::Transposed(t) => t.get(j, i),
    })
}

/// The exact product `c0 + a b` in f64 and the per-element bound above.
fn reference(a: Operand<'_, f32>, b: Operand<'_, f32>, c0: &Tensor<f32>, accumulate: bool) -> (Vec<f64>, Vec<f64>) {
    let ((m, k), (_, n)) = (Side::of(a).shape(), Side::of(b).shape());
    let (mut exact, mut bound) = (vec![0.0; m * n], vec![0.0; m * n]);
    for i in 0..m {
        for j in 0..n {
            let start = if accumulate { f64::from(c0.get(i, j)) } else { 0.0 };
            let (mut sum, mut abs) = (start, 0.0);
            for kk in 0..k {
                let (x, y) = (at(a, i, kk), at(b, kk, j));
                sum += x * y;
                abs += (x * y).abs();
            }
            exact[i * n + j] = sum;
            bound[i * n + j] = (2.0 * U + U * U) * abs + gamma(k + 1) * (start.abs() + (1.0 + U).powi(2) * abs);
        }
    }
    (exact, bound)
}

fn packed_a(op: Operand<'_, f32>, dims: Dims, packer: pack::Packer) -> Vec<u32> {
    let mut out = vec![0; dims.a_len()];
    pack::pack_a(Side::of(op), dims, &mut out, packer);
    out
}

fn packed_b(op: Operand<'_, f32>, dims: Dims, packer: pack::Packer) -> Vec<u32> {
    let mut out = vec![0; dims.b_len()];
    pack::pack_b(Side::of(op), dims, &mut out, packer);
    out
}

fn transposed(t: &Tensor<f32>) -> Tensor<f32> {
    Tensor::from_fn(t.cols(), t.rows(), |r, c| t.get(c, r))
}

fn paths() -> Vec<Bf16Path> {
    let all = [Bf16Path::Amx, Bf16Path::Avx512Bf16, Bf16Path::F32];
    let have: Vec<Bf16Path> = all.into_iter().filter(|p| p.available()).collect();
    if have.len() < all.len() {
        eprintln!("bf16 tests: this machine runs only {have:?}");
    }
    have
}

fn run(path: Bf16Path, a: Operand<'_, f32>, b: Operand<'_, f32>, c0: &Tensor<f32>, accumulate: bool) -> Tensor<f32> {
    let mut c = c0.clone();
    product(&mut c, a, b, if accumulate { Start::Dst } else { Start::Zero }, path, Keep::No);
    c
}

/// Shapes off the 16/32 grid (the edges and the padding of `k`), on it,
/// SAC's, and degenerate ones.
const SHAPES: [(usize, usize, usize); 9] = [
    (255, 47, 13),
    (256, 256, 256),
    (33, 65, 17),
    (1, 1, 1),
    (31, 33, 64),
    (256, 60, 256),
    (60, 256, 256),
    (64, 3, 100),
    (17, 300, 40),
];

#[test]
fn every_path_is_within_the_bf16_bound_of_the_exact_product_with_transposes_and_accumulation() {
    let mut rng = seeded_rng(7);
    for &(m, k, n) in &SHAPES {
        let a: Tensor<f32> = uniform(m, k, -2.0, 2.0, &mut rng);
        let at: Tensor<f32> = uniform(k, m, -2.0, 2.0, &mut rng);
        let b: Tensor<f32> = uniform(k, n, -1.0, 1.0, &mut rng);
        let bt: Tensor<f32> = uniform(n, k, -1.0, 1.0, &mut rng);
        let c0: Tensor<f32> = uniform(m, n, -3.0, 3.0, &mut rng);
        let lhs = [Operand::Plain(&a), Operand::Transposed(&at)];
        let rhs = [Operand::Plain(&b), Operand::Transposed(&bt)];
        for (x, y) in lhs.iter().flat_map(|x| rhs.iter().map(move |y| (*x, *y))) {
            for accumulate in [false, true] {
                let (exact, bound) = reference(x, y, &c0, accumulate);
                let mut results = Vec::new();
                for path in paths() {
                    let c = run(path, x, y, &c0, accumulate);
                    for (e, ((&got, &want), &tol)) in c.data().iter().zip(&exact).zip(&bound).enumerate() {
                        let err = (f64::from(got) - want).abs();
                        assert!(
                            err <= tol,
                            "{path}: {m}x{k}x{n} {x:?}/{y:?} accumulate {accumulate}: element {e} off by {err:e} > {tol:e}"
                        );
                    }
                    results.push((path, c));
                }
                // Paths against each other: within the sum of their bounds.
                for (p, c) in &results[1..] {
                    let (q, first) = &results[0];
                    for ((u, v), tol) in c.data().iter().zip(first.data()).zip(&bound) {
                        assert!((f64::from(*u) - f64::from(*v)).abs() <= 2.0 * tol, "{p} against {q}, {m}x{k}x{n}");
                    }
                }
            }
        }
    }
}

/// The hardware paths really round: their error exceeds what f32 inputs
/// could give, and equals the exact product of the rounded inputs up to
/// f32 summation.
#[test]
fn hardware_paths_compute_the_product_of_the_rounded_inputs() {
    let mut rng = seeded_rng(8);
    let (m, k, n) = (96, 200, 70);
    let a: Tensor<f32> = uniform(m, k, -1.0, 1.0, &mut rng);
    let b: Tensor<f32> = uniform(k, n, -1.0, 1.0, &mut rng);
    let zero = Tensor::zeros(m, n);
    let (ra, rb) = (pack::rounded(&a), pack::rounded(&b));
    let (exact_rounded, _) = reference(Operand::Plain(&ra), Operand::Plain(&rb), &zero, false);
    let (exact, _) = reference(Operand::Plain(&a), Operand::Plain(&b), &zero, false);
    for path in paths().into_iter().filter(|&p| p != Bf16Path::F32) {
        let c = run(path, Operand::Plain(&a), Operand::Plain(&b), &zero, false);
        let mut worst = 0.0f64;
        for (i, &got) in c.data().iter().enumerate() {
            let s: f64 = (0..k).map(|kk| f64::from(ra.get(i / n, kk) * rb.get(kk, i % n)).abs()).sum();
            assert!((f64::from(got) - exact_rounded[i]).abs() <= gamma(k) * s, "{path}: element {i}");
            worst = worst.max((f64::from(got) - exact[i]).abs() / s);
        }
        assert!(worst > gamma(k), "{path}: no sign of bf16 rounding (worst relative error {worst:e})");
    }
}

#[test]
fn same_inputs_same_path_same_bits() {
    let mut rng = seeded_rng(9);
    let a: Tensor<f32> = uniform(255, 47, -1.0, 1.0, &mut rng);
    let b: Tensor<f32> = uniform(13, 47, -1.0, 1.0, &mut rng);
    let c0: Tensor<f32> = uniform(255, 13, -1.0, 1.0, &mut rng);
    for path in paths() {
        let first = run(path, Operand::Plain(&a), Operand::Transposed(&b), &c0, true);
        for _ in 0..3 {
            let again = run(path, Operand::Plain(&a), Operand::Transposed(&b), &c0, true);
            assert!(first.data().iter().zip(again.data()).all(|(x, y)| x.to_bits() == y.to_bits()), "{path}");
        }
    }
}

/// The AVX-512 packers give the portable packers' bits, edges, NaN and all.
#[test]
fn simd_and_portable_packing_agree_bit_for_bit() {
    if !arch::simd_pack_usable() {
        eprintln!("no AVX-512 packers here");
        return;
    }
    let mut rng = seeded_rng(16);
    for &(m, k, n) in &SHAPES {
        let mut a: Tensor<f32> = uniform(m, k, -3.0, 3.0, &mut rng);
        let specials = [f32::NAN, -f32::INFINITY, f32::MAX, 1e-40, -1e-39, 1.0 + 1.0 / 256.0, -0.0];
        for (v, x) in a.data_mut().iter_mut().step_by(7).zip(specials) {
            *v = x;
        }
        let b: Tensor<f32> = uniform(k, n, -1e30, 1e30, &mut rng);
        let dims = Dims::new(m, k, n);
        let (at, bt) = (transposed(&a), transposed(&b));
        for (x, y) in [(Operand::Plain(&a), Operand::Plain(&b)), (Operand::Transposed(&at), Operand::Transposed(&bt))] {
            let (simd, portable) = (pack::Packer::Simd, pack::Packer::Portable);
            assert_eq!(packed_a(x, dims, simd), packed_a(x, dims, portable), "A {m}x{k}x{n} {x:?}");
            assert_eq!(packed_b(y, dims, simd), packed_b(y, dims, portable), "B {m}x{k}x{n} {y:?}");
        }
        // Plain and transposed sources of the same matrix pack alike.
        let simd = pack::Packer::Simd;
        assert_eq!(packed_a(Operand::Plain(&a), dims, simd), packed_a(Operand::Transposed(&at), dims, simd));
        assert_eq!(packed_b(Operand::Plain(&b), dims, simd), packed_b(Operand::Transposed(&bt), dims, simd));
    }
}

/// Row halves (the two-thread product) give the whole product's bits,
/// plain and transposed, for halves cut inside a 32-row block too.
#[test]
fn row_halves_give_the_whole_products_bits() {
    let mut rng = seeded_rng(18);
    for &(m, k, n) in &[(256, 256, 256), (80, 47, 33), (255, 60, 13), (64, 300, 70)] {
        let a: Tensor<f32> = uniform(m, k, -1.0, 1.0, &mut rng);
        let at = transposed(&a);
        let b: Tensor<f32> = uniform(k, n, -1.0, 1.0, &mut rng);
        let c0: Tensor<f32> = uniform(m, n, -1.0, 1.0, &mut rng);
        for path in paths().into_iter().filter(|&p| p != Bf16Path::F32) {
            for (x, accumulate) in [(Operand::Plain(&a), false), (Operand::Transposed(&at), true)] {
                let dims = Dims::new(m, k, n);
                let pb = packed_b(Operand::Plain(&b), dims, pack::Packer::best());
                let (mut whole, mut halves) = (c0.clone(), c0.clone());
                let start = if accumulate { Start::Dst } else { Start::Zero };
                product_rows(whole.data_mut(), Side::of(x), &pb, (start, path), false);
                product_rows(halves.data_mut(), Side::of(x), &pb, (start, path), true);
                assert!(
                    whole.data().iter().zip(halves.data()).all(|(u, v)| u.to_bits() == v.to_bits()),
                    "{path} {m}x{k}x{n}"
                );
            }
        }
    }
}

/// A bias row read by the kernel gives what copying it into every row and
/// accumulating gives, bit for bit, edges included.
#[test]
fn a_bias_start_equals_copying_the_bias_first() {
    let mut rng = seeded_rng(19);
    for &(m, k, n) in &[(256, 256, 256), (255, 47, 13), (40, 64, 70)] {
        let x: Tensor<f32> = uniform(m, k, -1.0, 1.0, &mut rng);
        let w: Tensor<f32> = uniform(k, n, -1.0, 1.0, &mut rng);
        let bias: Tensor<f32> = uniform(1, n, -1.0, 1.0, &mut rng);
        let copied = Tensor::from_fn(m, n, |_, c| bias.get(0, c));
        for path in paths() {
            let mut read = Tensor::full(m, n, f32::NAN);
            product(&mut read, Operand::Plain(&x), Operand::Plain(&w), Start::Bias(bias.data()), path, Keep::No);
            let first = run(path, Operand::Plain(&x), Operand::Plain(&w), &copied, true);
            assert!(
                read.data().iter().zip(first.data()).all(|(u, v)| u.to_bits() == v.to_bits()),
                "{path} {m}x{k}x{n}"
            );
        }
    }
}

/// `mean((tanh(x w1 + b1) w2)^2)` on a tape in `precision`, run backward:
/// the loss and the gradients of `[x, w1, b1, w2]` (`x` a parameter when
/// `x_param`, else a constant with a zero gradient).
fn two_layer_pass(precision: Precision, [x, w1, b1, w2]: [&Tensor<f32>; 4], x_param: bool) -> (f32, Vec<Tensor<f32>>) {
    let mut g = crate::Graph::new();
    g.set_precision(precision);
    let xv = if x_param { g.param(x) } else { g.constant(x) };
    let (w1v, b1v, w2v) = (g.param(w1), g.param(b1), g.param(w2));
    let h = g.linear(xv, w1v, b1v);
    let h = g.tanh(h);
    let y = g.matmul(h, w2v);
    let sq = g.square(y);
    let loss = g.mean(sq);
    g.backward(loss).unwrap();
    (g.value(loss).item(), g.take_grads(&[xv, w1v, b1v, w2v]))
}

/// Kept packs (`Keep::B`) give the bits of packing per product, for plain
/// and transposed B, with one and two threads (the row halves share the
/// pack), and are rebuilt after every change to the tensor: a stale pack
/// would give the old weights' product.
#[test]
fn kept_packs_equal_packing_per_product_and_follow_every_change() {
    let mut rng = seeded_rng(23);
    let bits = |t: &Tensor<f32>| t.data().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    for &(m, k, n) in &[(256, 256, 256), (255, 47, 13), (256, 60, 256), (64, 300, 40)] {
        let a: Tensor<f32> = uniform(m, k, -1.0, 1.0, &mut rng);
        let mut w: Tensor<f32> = uniform(k, n, -1.0, 1.0, &mut rng);
        let mut wt: Tensor<f32> = uniform(n, k, -1.0, 1.0, &mut rng);
        for path in paths().into_iter().filter(|&p| p != Bf16Path::F32) {
            for threads in [1, 2] {
                crate::set_threads(threads);
                for change in 0..3 {
                    for (b, transposed) in [(&w, false), (&wt, true)] {
                        let op = if transposed { Operand::Transposed(b) } else { Operand::Plain(b) };
                        let mut fresh = Tensor::zeros(m, n);
                        product(&mut fresh, Operand::Plain(&a), op, Start::Zero, path, Keep::No);
                        assert!(!b.packs().is_valid(transposed), "stale before the first product");
                        for _ in 0..2 {
                            let mut kept = Tensor::full(m, n, f32::NAN);
                            product(&mut kept, Operand::Plain(&a), op, Start::Zero, path, Keep::B);
                            assert!(b.packs().is_valid(transposed), "packed on first use");
                            assert_eq!(bits(&kept), bits(&fresh), "{path} {m}x{k}x{n} t{threads} change {change}");
                        }
                    }
                    // Each way of changing a tensor drops its packs.
                    match change {
                        0 => w.data_mut()[0] += 0.5,
                        1 => w.row_mut(k - 1)[n - 1] -= 0.25,
                        _ => w.set(k / 2, n / 2, 3.0),
                    }
                    wt.data_mut().iter_mut().for_each(|v| *v *= 0.5);
                    assert!(!w.packs().is_valid(false) && !wt.packs().is_valid(true));
                }
                // So that the next thread count starts from stale packs again.
                w.data_mut();
                wt.data_mut();
            }
        }
    }
    crate::set_threads(1);
}

/// On a tape, weights (borrowed leaves) keep their packs across passes;
/// activations and gradients never do, and a kept pack changes no bit of
/// the loss or the gradients.
#[test]
fn a_tape_keeps_packs_of_its_weights_only() {
    let mut rng = seeded_rng(24);
    let x: Tensor<f32> = uniform(64, 48, -1.0, 1.0, &mut rng);
    let w1: Tensor<f32> = uniform(48, 64, -0.3, 0.3, &mut rng);
    let b1: Tensor<f32> = uniform(1, 64, -0.1, 0.1, &mut rng);
    let w2: Tensor<f32> = uniform(64, 32, -0.3, 0.3, &mut rng);
    let pass = |w1: &Tensor<f32>, w2: &Tensor<f32>| {
        let (loss, grads) = two_layer_pass(Precision::Bf16, [&x, w1, &b1, w2], false);
        (loss.to_bits(), grads.iter().flat_map(|t| t.data().iter().map(|v| v.to_bits())).collect::<Vec<_>>())
    };
    let first = pass(&w1, &w2);
    if bf16_path() != Bf16Path::F32 {
        assert!(w1.packs().is_valid(false) && w2.packs().is_valid(false), "forward packs kept");
        assert!(w2.packs().is_valid(true), "backward pack of w2 (g w2^T) kept");
        assert!(!w1.packs().is_valid(true), "no gradient reaches x, so no g w1^T");
        assert!(!x.packs().is_valid(false) && !x.packs().is_valid(true));
    }
    // Again from the kept packs, then from copies (which start without any).
    assert_eq!(pass(&w1, &w2), first);
    assert_eq!(pass(&w1.clone(), &w2.clone()), first);
}

/// `linear_relu` (the ReLU in the product's epilogue) gives the bits of
/// `linear` then `relu`, values and gradients, on bf16 blocks, edge
/// blocks and the thin products that stay f32.
#[test]
fn a_fused_linear_relu_equals_linear_then_relu_bit_for_bit() {
    let mut rng = seeded_rng(25);
    for &(m, k, n) in &[(256, 256, 256), (255, 47, 40), (64, 60, 13)] {
        let x: Tensor<f32> = uniform(m, k, -1.0, 1.0, &mut rng);
        let w: Tensor<f32> = uniform(k, n, -0.3, 0.3, &mut rng);
        let b: Tensor<f32> = uniform(1, n, -0.1, 0.1, &mut rng);
        let w2: Tensor<f32> = uniform(n, 7, -0.3, 0.3, &mut rng);
        let pass = |fused: bool| {
            let mut g = crate::Graph::new();
            g.set_precision(Precision::Bf16);
            let (xv, wv, bv, w2v) = (g.param(&x), g.param(&w), g.param(&b), g.param(&w2));
            let h = if fused {
                g.linear_relu(xv, wv, bv)
            } else {
                let z = g.linear(xv, wv, bv);
                g.relu(z)
            };
            let y = g.matmul(h, w2v);
            let sq = g.square(y);
            let loss = g.mean(sq);
            g.backward(loss).unwrap();
            let mut out: Vec<u32> = g.value(h).data().iter().map(|v| v.to_bits()).collect();
            for t in g.take_grads(&[xv, wv, bv, w2v]) {
                out.extend(t.data().iter().map(|v| v.to_bits()));
            }
            out
        };
        let fused = pass(true);
        assert!(fused == pass(false), "{m}x{k}x{n}");
        assert!(fused[..m * n].contains(&0) && fused[..m * n].iter().any(|&v| v != 0));
    }
}

#[test]
fn rounding_is_to_nearest_even() {
    assert_eq!(pack::to_bf16(1.0), 0x3f80);
    assert_eq!(pack::to_bf16(-2.0), 0xc000);
    // 1 + 2^-8 is halfway between 1 and 1 + 2^-7: ties to the even 1.
    assert_eq!(pack::to_bf16(1.0 + 1.0 / 256.0), 0x3f80);
    // 1 + 3 2^-8 is halfway between 1 + 2^-7 and 1 + 2^-6: ties to the even 1 + 2^-6.
    assert_eq!(pack::to_bf16(1.0 + 3.0 / 256.0), 0x3f82);
    assert_eq!(pack::to_bf16(1.0 + 1.0 / 256.0 + 1.0 / 65536.0), 0x3f81);
    assert_eq!(pack::to_bf16(f32::MAX), 0x7f80, "overflow rounds to inf");
    assert_eq!(pack::to_bf16(f32::INFINITY), 0x7f80);
    assert_eq!(pack::to_bf16(-0.0), 0x8000);
    assert_eq!(pack::to_bf16(-f32::MIN_POSITIVE / 2.0), 0x8000, "subnormals are zero");
    assert_eq!(pack::to_bf16(f32::MIN_POSITIVE), 0x0080);
    assert!(pack::from_bf16(pack::to_bf16(f32::NAN)).is_nan());
    assert!(pack::from_bf16(pack::to_bf16(f32::from_bits(0x7f80_0001))).is_nan(), "a NaN that would round to inf");
    let mut rng = seeded_rng(10);
    let xs: Tensor<f32> = uniform(1, 10_000, -1e6, 1e6, &mut rng);
    for &x in xs.data() {
        let r = pack::from_bf16(pack::to_bf16(x));
        assert!(f64::from((r - x).abs()) <= U * f64::from(x.abs()), "{x} -> {r}");
    }
}

#[test]
fn a_nan_input_reaches_the_output_on_every_path() {
    let mut a: Tensor<f32> = uniform(40, 40, -1.0, 1.0, &mut seeded_rng(11));
    let b: Tensor<f32> = uniform(40, 40, -1.0, 1.0, &mut seeded_rng(12));
    a.data_mut()[5] = f32::NAN;
    for path in paths() {
        let c = run(path, Operand::Plain(&a), Operand::Plain(&b), &Tensor::zeros(40, 40), false);
        assert!(c.row(0).iter().all(|v| v.is_nan()), "{path}");
        assert!(c.data()[40..].iter().all(|v| v.is_finite()), "{path}");
    }
}

#[test]
fn the_scope_sets_graphs_products_and_the_join_helper() {
    assert_eq!(crate::precision(), Precision::F32);
    let a: Tensor<f32> = uniform(64, 64, -1.0, 1.0, &mut seeded_rng(13));
    let f32_product = a.matmul(&a);
    let (inner, graph, (left, right), bf) = crate::with_precision(Precision::Bf16, || {
        let g = crate::Graph::<f32>::new();
        (crate::precision(), g.precision(), crate::join(crate::precision, crate::precision), a.matmul(&a))
    });
    // Without bf16 products the scope holds f32 (Precision::resolved).
    let want = if bf16_path() == Bf16Path::F32 { Precision::F32 } else { Precision::Bf16 };
    assert_eq!((inner, graph, left, right), (want, want, want, want));
    assert_eq!(crate::precision(), Precision::F32, "restored");
    assert_eq!(
        bf16_path() == Bf16Path::F32,
        bf == f32_product,
        "a bf16 product differs from f32 where it runs in bf16"
    );
    let back: Precision = serde_json::from_str("\"bf16\"").unwrap();
    assert_eq!(back, Precision::Bf16);
    assert!(serde_json::from_str::<Precision>("\"fp16\"").is_err());
}

/// The thin products SAC's critics make stay f32 even in bf16.
#[test]
fn thin_products_stay_f32() {
    assert!(!worth_bf16(256, 256, 1) && !worth_bf16(256, 12, 256) && worth_bf16(256, 48, 256));
    let a: Tensor<f32> = uniform(256, 256, -1.0, 1.0, &mut seeded_rng(14));
    let w: Tensor<f32> = uniform(256, 1, -1.0, 1.0, &mut seeded_rng(15));
    assert_eq!(a.matmul(&w), crate::with_precision(Precision::Bf16, || a.matmul(&w)));
}

/// A tape in bf16 (forward, and the transposed products of the backward)
/// gives the f32 tape's loss and gradients to bf16 accuracy. (tanh, not
/// ReLU: a ReLU whose input changes sign by rounding changes its gradient
/// by a whole term, so with a fraction f of such units the gradients
/// differ by about sqrt(f) in norm: several percent here.)
#[test]
fn a_bf16_tape_matches_the_f32_tape_to_bf16_accuracy() {
    let mut rng = seeded_rng(17);
    let x: Tensor<f32> = uniform(100, 60, -1.0, 1.0, &mut rng);
    let w1: Tensor<f32> = uniform(60, 70, -0.3, 0.3, &mut rng);
    let b1: Tensor<f32> = uniform(1, 70, -0.1, 0.1, &mut rng);
    let w2: Tensor<f32> = uniform(70, 20, -0.3, 0.3, &mut rng);
    let pass = |precision| two_layer_pass(precision, [&x, &w1, &b1, &w2], true);
    let ((l32, g32), (l16, g16)) = (pass(Precision::F32), pass(Precision::Bf16));
    assert!(((l16 - l32) / l32).abs() < 0.02, "loss {l16} against {l32}");
    for (i, (a, b)) in g16.iter().zip(&g32).enumerate() {
        let diff: f64 = a.data().iter().zip(b.data()).map(|(u, v)| f64::from(u - v).powi(2)).sum::<f64>().sqrt();
        let norm = b.sum_squares().sqrt();
        assert!(diff <= 0.02 * norm, "gradient {i}: |bf16 - f32| = {diff:e}, |f32| = {norm:e}");
        if bf16_path() != Bf16Path::F32 {
            assert!(diff > 0.0, "gradient {i} computed in f32");
        }
    }
}

/// Where a 256^3 bf16 product's time goes (not a test: prints best-of-300
/// timings; `cargo test --release -p mes-nn --lib bf16_time_breakdown -- --ignored --nocapture`).
#[test]
#[ignore]
fn bf16_time_breakdown() {
    use std::time::Instant;
    let (m, k, n) = (256, 256, 256);
    let a: Tensor<f32> = uniform(m, k, -1.0, 1.0, &mut seeded_rng(1));
    let b: Tensor<f32> = uniform(k, n, -1.0, 1.0, &mut seeded_rng(2));
    let dims = Dims::new(m, k, n);
    let (mut a_buf, mut b_buf) = (Vec::new(), Vec::new());
    let (pa, pb) = (pack::aligned(&mut a_buf, dims.a_len()), pack::aligned(&mut b_buf, dims.b_len()));
    let mut c = Tensor::zeros(m, n);
    let best_us = |f: &mut dyn FnMut()| {
        let once = |f: &mut dyn FnMut()| {
            let t = Instant::now();
            (0..5).for_each(|_| f());
            t.elapsed().as_secs_f64() / 5.0 * 1e6
        };
        (0..300).map(|_| once(f)).fold(f64::MAX, f64::min)
    };
    for packer in [pack::Packer::Simd, pack::Packer::Portable] {
        for (name, x, y) in [
            ("plain", Operand::Plain(&a), Operand::Plain(&b)),
            ("transposed", Operand::Transposed(&a), Operand::Transposed(&b)),
        ] {
            let ta = best_us(&mut || pack::pack_a(Side::of(x), dims, pa, packer));
            let tb = best_us(&mut || pack::pack_b(Side::of(y), dims, pb, packer));
            eprintln!("{packer:?} packers, {name}: A {ta:.1} us, B {tb:.1} us");
        }
    }
    for path in paths().into_iter().filter(|&p| p != Bf16Path::F32) {
        let t = best_us(&mut || match path {
            Bf16Path::Amx => {
                let tiles = arch::AmxTiles::begin().expect("available");
                for_blocks(dims, (pa, pb), c.data_mut(), Start::Zero, |a, b, c, ld, load| {
                    tiles.block(a, b, dims.kbs, c, ld, load)
                })
            }
            _ => for_blocks(dims, (pa, pb), c.data_mut(), Start::Zero, |a, b, c, ld, load| {
                arch::avx512_block(a, b, dims.kbs, c, ld, load)
            }),
        });
        let whole =
            best_us(&mut || product(&mut c, Operand::Plain(&a), Operand::Plain(&b), Start::Zero, path, Keep::No));
        eprintln!("{path}: kernel {t:.1} us ({:.0} GMAC/s), whole product {whole:.1} us", (m * n * k) as f64 / t / 1e3);
    }
    let f32 = best_us(&mut || {
        crate::matmul::matmul(&mut c, Operand::Plain(&a), Operand::Plain(&b), false, Precision::F32, Keep::No)
    });
    eprintln!("f32 (faer): {f32:.1} us");
}

/// `MES_BF16_PATH` names each path, and a run under it uses the path it
/// names where this machine has it (`.ci/run` runs the tests so with
/// `f32`, which every machine has: the fallback is tested on AMX hosts).
#[test]
fn the_forced_path_is_the_one_used() {
    assert_eq!(Bf16Path::parse("amx"), Some(Bf16Path::Amx));
    assert_eq!(Bf16Path::parse(" avx512-bf16 "), Some(Bf16Path::Avx512Bf16));
    assert_eq!(Bf16Path::parse("f32"), Some(Bf16Path::F32));
    assert_eq!(Bf16Path::parse("fp16"), None);
    for p in [Bf16Path::Amx, Bf16Path::Avx512Bf16, Bf16Path::F32] {
        assert_eq!(Bf16Path::parse(p.name()), Some(p), "{p}");
    }
    if let Some(forced) = std::env::var(crate::BF16_PATH_VAR).ok().and_then(|v| Bf16Path::parse(&v))
        && forced.available()
    {
        assert_eq!(bf16_path(), forced);
    }
    // bf16 without bf16 products resolves to f32, and only then.
    assert_eq!(Precision::Bf16.resolved() == Precision::F32, bf16_path() == Bf16Path::F32);
    assert_eq!(Precision::F32.resolved(), Precision::F32);
}
