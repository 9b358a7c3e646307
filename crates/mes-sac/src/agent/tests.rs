//! The two-thread update computes exactly what the one-thread update does:
//! split tapes (`Sac::threads`) and halved products, Adam and Polyak steps
//! and element-wise passes (`mes_nn::set_threads`).

use mes_nn::{Module, Tensor, seeded_rng, uniform};

use super::Sac;
use crate::{Batch, SacConfig, Variant};

/// The bench's sizes: observation 48, action 12, 256x256 networks, batch 256.
const OBS: usize = 48;
const ACT: usize = 12;
const BATCH: usize = 256;

fn batch(joint_pos: usize) -> Batch {
    let mut rng = seeded_rng(1);
    Batch {
        obs: uniform(BATCH, OBS, -1.0, 1.0, &mut rng),
        act: uniform(BATCH, ACT, -1.0, 1.0, &mut rng),
        reward: uniform(BATCH, 1, -1.0, 1.0, &mut rng),
        next_obs: uniform(BATCH, OBS, -1.0, 1.0, &mut rng),
        done: Tensor::from_fn(BATCH, 1, |r, _| if r % 7 == 0 { 1.0 } else { 0.0 }),
        joint_pos: uniform(BATCH, joint_pos, -1.0, 1.0, &mut rng),
    }
}

/// Every parameter and optimiser moment of the agent, as bits.
fn fingerprint(sac: &Sac) -> Vec<u32> {
    let mut nets: Vec<&Tensor> = sac.actor.params();
    nets.extend(sac.q1.params());
    nets.extend(sac.q2.params());
    if let Some((v, t)) = &sac.v {
        nets.extend(v.params());
        nets.extend(t.params());
    }
    if let Some((t1, t2)) = &sac.q_targets {
        nets.extend(t1.params());
        nets.extend(t2.params());
    }
    nets.push(&sac.log_alpha);
    nets.iter().flat_map(|t| t.data().iter().map(|v| v.to_bits())).collect()
}

fn run(variant: Variant, smoothness: f64, threads: usize) -> (Vec<u32>, Vec<String>) {
    let config = SacConfig { variant, smoothness, ..SacConfig::default() };
    let mut rng = seeded_rng(3);
    let mut sac = Sac::new(config, OBS, ACT, &mut rng).unwrap();
    sac.threads = threads;
    // Process-wide: a test beside this one may reset it, which only makes
    // part of a two-thread run sequential; it cannot make this test fail.
    mes_nn::set_threads(threads);
    let b = batch(if smoothness > 0.0 { ACT } else { 0 });
    let stats = (0..3).map(|_| format!("{:?}", sac.update(&b, &mut rng).unwrap())).collect();
    mes_nn::set_threads(1);
    (fingerprint(&sac), stats)
}

#[test]
fn two_threads_give_the_one_thread_result_bit_for_bit() {
    for variant in [Variant::ValueNet, Variant::TwinQ] {
        for smoothness in [0.0, 0.5] {
            let one = run(variant, smoothness, 1);
            let two = run(variant, smoothness, 2);
            assert_eq!(one.1, two.1, "{variant:?}, smoothness {smoothness}: stats differ");
            let differing = one.0.iter().zip(&two.0).filter(|(a, b)| a != b).count();
            assert_eq!(
                differing,
                0,
                "{variant:?}, smoothness {smoothness}: {differing} of {} values differ",
                one.0.len()
            );
        }
    }
}

/// The two-thread update hands tensors from the critics' tapes to the
/// actor's; the pools stay bounded all the same (they once grew by four
/// buffers an update, and memory with them).
#[test]
fn the_tape_pools_stay_bounded_over_many_updates() {
    let mut rng = seeded_rng(3);
    let config = SacConfig { variant: Variant::TwinQ, hidden: vec![16, 16], ..SacConfig::default() };
    let mut sac = Sac::new(config, OBS, ACT, &mut rng).unwrap();
    sac.threads = 2;
    let b = batch(0);
    for _ in 0..200 {
        sac.update(&b, &mut rng).unwrap();
    }
    let cap = mes_nn::TensorPool::<f32>::MAX_FREE;
    assert!(
        sac.pool.len() <= cap && sac.side.iter().all(|p| p.len() <= cap),
        "{} {:?}",
        sac.pool.len(),
        sac.side.iter().map(mes_nn::TensorPool::len).collect::<Vec<_>>()
    );
    assert!(sac.pool.len() > 100, "the main pool should have reached its cap here: {}", sac.pool.len());
}
