//! mes-nn's batch-1 control path does not allocate.

use mes_nn::{
    MelaNet, MelaWorkspace, Mlp, MlpConfig, MlpWorkspace, MoeNet, MoeWorkspace, MultiExpertConfig, seeded_rng,
};

use crate::alloc::allocations_during;

fn config(n: usize) -> MultiExpertConfig {
    MultiExpertConfig {
        obs_dim: 48,
        gate: MlpConfig::paper(48, n),
        gate_inputs: (0..48).collect(),
        expert: MlpConfig::paper(48, 12),
        expert_inputs: (0..n).map(|i| (0..48).map(|c| (c + i) % 48).collect()).collect(),
    }
}

#[test]
fn forward_into_does_not_allocate() {
    let x: Vec<f32> = (0..48).map(|i| (i as f32 * 0.3).sin()).collect();
    let mut out = [0.0f32; 12];

    let mlp = Mlp::<f32>::new(MlpConfig::paper(48, 12), &mut seeded_rng(1)).unwrap();
    let mut ws = MlpWorkspace::new(mlp.config());
    let n = allocations_during(|| (0..100).for_each(|_| mlp.forward_into(&x, &mut ws, &mut out)));
    assert_eq!(n, 0, "Mlp::forward_into allocated {n} times in 100 calls");

    let mela = MelaNet::<f32>::new(&config(4), &mut seeded_rng(2)).unwrap();
    let mut ws = MelaWorkspace::new(&mela);
    let n = allocations_during(|| (0..100).for_each(|_| mela.forward_into(&x, &mut ws, &mut out)));
    assert_eq!(n, 0, "MelaNet::forward_into allocated {n} times in 100 calls");
    assert!(out.iter().all(|v| v.is_finite()) && out.iter().any(|&v| v != 0.0));

    let moe = MoeNet::<f32>::new(&config(4), &mut seeded_rng(3)).unwrap();
    let mut ws = MoeWorkspace::new(&moe);
    let n = allocations_during(|| (0..100).for_each(|_| moe.forward_into(&x, &mut ws, &mut out)));
    assert_eq!(n, 0, "MoeNet::forward_into allocated {n} times in 100 calls");
}

#[test]
fn the_allocating_path_is_seen_by_the_counter() {
    let mela = MelaNet::<f32>::new(&config(2), &mut seeded_rng(4)).unwrap();
    let x = mes_nn::Tensor::<f32>::zeros(1, 48);
    assert!(allocations_during(|| drop(mela.forward_batch(&x, &mut mes_nn::TensorPool::new()))) > 0);
}
