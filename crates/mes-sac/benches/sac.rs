//! Criterion bench of one SAC gradient update: observation 48, action 12,
//! 256x256 networks, batch 256 (the quadruped's sizes). Ids fixed so
//! results compare over time: `v_t1`, `v_t2` (paper variant, 1 and 2
//! threads), `twinq_t1`, `twinq_t2` (V-less variant), `twinq_ln_t1`,
//! `twinq_ln_t2` and `v_ln_t1`, `v_ln_t2` (LayerNorm critics, `critic_norm =
//! "layer"`), `crossq_t1`, `crossq_t2` (CrossQ: batch-renormed critics, the
//! joint batch, no targets); `_bf16` after an id: the same with
//! `sac.precision = "bf16"`.

use criterion::{Criterion, criterion_group, criterion_main};
use mes_nn::{Norm, Precision};
use mes_nn::{Tensor, seeded_rng, set_threads, uniform};
use mes_sac::{Batch, Sac, SacConfig, Variant};

fn batch() -> Batch {
    let mut rng = seeded_rng(1);
    Batch {
        obs: uniform(256, 48, -1.0, 1.0, &mut rng),
        act: uniform(256, 12, -1.0, 1.0, &mut rng),
        reward: uniform(256, 1, -1.0, 1.0, &mut rng),
        next_obs: uniform(256, 48, -1.0, 1.0, &mut rng),
        done: Tensor::zeros(256, 1),
        joint_pos: Tensor::zeros(256, 0),
    }
}

fn sac_update(c: &mut Criterion) {
    let batch = batch();
    let mut group = c.benchmark_group("sac_update");
    let variants = [
        ("v", Variant::ValueNet, Norm::None),
        ("twinq", Variant::TwinQ, Norm::None),
        ("v_ln", Variant::ValueNet, Norm::Layer),
        ("twinq_ln", Variant::TwinQ, Norm::Layer),
        ("crossq", Variant::CrossQ, Norm::None),
    ];
    for (name, variant, norm) in variants {
        for threads in [1, 2] {
            for precision in [Precision::F32, Precision::Bf16] {
                set_threads(threads);
                let mut config = SacConfig::default();
                (config.variant, config.precision, config.critic_norm) = (variant, precision, norm);
                let mut rng = seeded_rng(0);
                let mut sac = Sac::new(config, 48, 12, &mut rng).unwrap();
                let suffix = if precision == Precision::Bf16 { "_bf16" } else { "" };
                group.bench_function(format!("{name}_t{threads}{suffix}"), |b| {
                    b.iter(|| sac.update(&batch, &mut rng).unwrap())
                });
            }
        }
    }
    set_threads(1);
    group.finish();
}

criterion_group!(benches, sac_update);
criterion_main!(benches);
