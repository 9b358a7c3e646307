//! Criterion benches of mes-nn. Group and id names are fixed so results
//! compare over time (see docs/PERFORMANCE.md).
//!
//! Networks are the paper's: gate and experts 48-256-256, expert output
//! 12, ReLU; one thread.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use mes_nn::{
    Adam, AdamConfig, Graph, MelaNet, MelaWorkspace, Mlp, MlpConfig, Module, MoeNet, MoeWorkspace, MultiExpertConfig,
    Network, Tensor, TensorPool, seeded_rng, set_threads, uniform,
};

fn config(n: usize) -> MultiExpertConfig {
    MultiExpertConfig {
        obs_dim: 48,
        gate: MlpConfig::paper(48, n),
        gate_inputs: (0..48).collect(),
        expert: MlpConfig::paper(48, 12),
        expert_inputs: vec![(0..48).collect(); n],
    }
}

fn mela_forward(c: &mut Criterion) {
    set_threads(1);
    let mut group = c.benchmark_group("mela_forward");
    for n in [4, 8] {
        let net = MelaNet::<f32>::new(&config(n), &mut seeded_rng(0)).unwrap();
        let mut ws = MelaWorkspace::new(&net);
        let x: Tensor = uniform(256, 48, -1.0, 1.0, &mut seeded_rng(1));
        let mut out = [0.0f32; 12];
        group.bench_function(format!("n{n}_b1"), |b| {
            b.iter(|| net.forward_into(black_box(x.row(0)), &mut ws, &mut out))
        });
        let mut pool = TensorPool::new();
        group.bench_function(format!("n{n}_b256"), |b| b.iter(|| net.forward_batch(black_box(&x), &mut pool)));
    }
    group.finish();
}

fn moe_forward(c: &mut Criterion) {
    set_threads(1);
    let mut group = c.benchmark_group("moe_forward");
    for n in [4, 8] {
        let net = MoeNet::<f32>::new(&config(n), &mut seeded_rng(0)).unwrap();
        let mut ws = MoeWorkspace::new(&net);
        let x: Tensor = uniform(256, 48, -1.0, 1.0, &mut seeded_rng(1));
        let mut out = [0.0f32; 12];
        group.bench_function(format!("n{n}_b1"), |b| {
            b.iter(|| net.forward_into(black_box(x.row(0)), &mut ws, &mut out))
        });
        let mut pool = TensorPool::new();
        group.bench_function(format!("n{n}_b256"), |b| b.iter(|| net.forward_batch(black_box(&x), &mut pool)));
    }
    group.finish();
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

criterion_group!(benches, mela_forward, moe_forward, mlp_train_step);
criterion_main!(benches);
