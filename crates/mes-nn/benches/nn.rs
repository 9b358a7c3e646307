//! Criterion benches of mes-nn. Group and id names are fixed so results
//! compare over time (see docs/PERFORMANCE.md).
//!
//! Networks are the paper's: gate and experts 48-256-256, expert output
//! 12, ReLU; one thread. `matmul/f32_256` and `matmul/bf16_256`: one
//! 256 x 256 x 256 product from f32 inputs (the bf16 one rounds and packs
//! both operands on every call), on one thread. `_bf16` after an id: the
//! same in `Precision::Bf16`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use mes_nn::{
    Adam, AdamConfig, Graph, MelaNet, MelaWorkspace, Mlp, MlpConfig, Module, MoeNet, MoeWorkspace, MultiExpertConfig,
    Network, Precision, Tensor, TensorPool, seeded_rng, set_threads, uniform, with_precision,
};

fn matmul(c: &mut Criterion) {
    set_threads(1);
    eprintln!("bf16 products run on: {}", mes_nn::bf16_path());
    let mut rng = seeded_rng(3);
    let a: Tensor = uniform(256, 256, -1.0, 1.0, &mut rng);
    let b: Tensor = uniform(256, 256, -1.0, 1.0, &mut rng);
    let mut out = Tensor::zeros(256, 256);
    let mut group = c.benchmark_group("matmul");
    for precision in [Precision::F32, Precision::Bf16] {
        group.bench_function(format!("{precision}_256"), |bench| {
            with_precision(precision, || bench.iter(|| black_box(&a).matmul_into(black_box(&b), &mut out)))
        });
    }
    group.finish();
}

/// One group of batch-1 and batch-256 forwards for `n4` and `n8` experts.
fn multi_expert_group<N>(
    c: &mut Criterion,
    name: &str,
    make: impl Fn(&MultiExpertConfig) -> N,
    b1: impl for<'a> Fn(&'a N) -> Box<dyn FnMut(&[f32], &mut [f32]) + 'a>,
    b256: impl Fn(&N, &Tensor, &mut TensorPool) -> Tensor,
) {
    set_threads(1);
    let mut group = c.benchmark_group(name);
    for n in [4, 8] {
        let net = make(&MultiExpertConfig::paper(48, n, 12));
        let x: Tensor = uniform(256, 48, -1.0, 1.0, &mut seeded_rng(1));
        let mut out = [0.0f32; 12];
        let mut forward_one = b1(&net);
        group.bench_function(format!("n{n}_b1"), |b| b.iter(|| forward_one(black_box(x.row(0)), &mut out)));
        let mut pool = TensorPool::new();
        group.bench_function(format!("n{n}_b256"), |b| b.iter(|| b256(&net, black_box(&x), &mut pool)));
        group.bench_function(format!("n{n}_b256_bf16"), |b| {
            with_precision(Precision::Bf16, || b.iter(|| b256(&net, black_box(&x), &mut pool)))
        });
    }
    group.finish();
}

fn mela_forward(c: &mut Criterion) {
    multi_expert_group(
        c,
        "mela_forward",
        |cfg| MelaNet::<f32>::new(cfg, &mut seeded_rng(0)).unwrap(),
        |net| {
            let mut ws = MelaWorkspace::new(net);
            Box::new(move |x, out| net.forward_into(x, &mut ws, out))
        },
        |net, x, pool| net.forward_batch(x, pool).0,
    );
}

fn moe_forward(c: &mut Criterion) {
    multi_expert_group(
        c,
        "moe_forward",
        |cfg| MoeNet::<f32>::new(cfg, &mut seeded_rng(0)).unwrap(),
        |net| {
            let mut ws = MoeWorkspace::new(net);
            Box::new(move |x, out| net.forward_into(x, &mut ws, out))
        },
        |net, x, pool| net.forward_batch(x, pool).0,
    );
}

fn mlp_train_step(c: &mut Criterion) {
    set_threads(1);
    let mut net = Mlp::<f32>::new(MlpConfig::paper(48, 12), &mut seeded_rng(0)).unwrap();
    let mut adam = Adam::new(AdamConfig::default(), &net.params()).unwrap();
    let x: Tensor = uniform(256, 48, -1.0, 1.0, &mut seeded_rng(1));
    let target: Tensor = uniform(256, 12, -1.0, 1.0, &mut seeded_rng(2));
    let mut pool = TensorPool::new();
    let mut group = c.benchmark_group("mlp_train_step");
    group.bench_function("b256", |b| {
        b.iter(|| {
            let grads = {
                let mut g = Graph::with_pool(std::mem::take(&mut pool));
                let p = g.params(net.params());
                let (xv, tv) = (g.constant(&x), g.constant(&target));
                let y = net.forward(&mut g, &p, xv);
                let d = g.sub(y, tv);
                let sq = g.square(d);
                let loss = g.mean(sq);
                g.backward(loss).unwrap();
                let grads = g.take_grads(&p);
                pool = g.into_pool();
                grads
            };
            adam.step(net.params_mut(), &grads).unwrap()
        })
    });
    group.finish();
}

criterion_group!(benches, matmul, mela_forward, moe_forward, mlp_train_step);
criterion_main!(benches);
