//! `variant = "crossq"`: batch-renormed critics without target networks.

use mes_nn::{Module, Norm, Precision, seeded_rng};

use super::Sac;
use super::tests::{ACT, OBS, batch, fingerprint};
use crate::{SacConfig, Variant};

fn crossq(precision: Precision, warmup: u64) -> Sac {
    let config =
        SacConfig { variant: Variant::CrossQ, precision, renorm_warmup_updates: warmup, ..SacConfig::default() };
    Sac::new(config, OBS, ACT, &mut seeded_rng(3)).unwrap()
}

/// Three updates: the critics are batch-renormed with no targets and no V;
/// their running statistics move; a rerun and two threads give the same
/// bits (f32 and bf16, the batch statistics and the renorm correction).
#[test]
fn crossq_trains_its_running_stats_and_is_deterministic() {
    let run = |precision, warmup, threads| {
        let mut sac = crossq(precision, warmup);
        assert!(sac.q_targets.is_none() && sac.v.is_none());
        assert_eq!(sac.q1.config().norm, Norm::BatchRenorm);
        assert_eq!(sac.actor.params().len(), 6, "the actor stays a plain MLP");
        let before = sac.q1.running_stats()[0].clone();
        sac.threads = threads;
        mes_nn::set_threads(threads);
        let mut rng = seeded_rng(4);
        let b = batch(0);
        let stats: Vec<String> = (0..3).map(|_| format!("{:?}", sac.update(&b, &mut rng).unwrap())).collect();
        mes_nn::set_threads(1);
        assert_ne!(sac.q1.running_stats()[0], before, "the running statistics did not move");
        let mut bits = fingerprint(&sac);
        for q in [&sac.q1, &sac.q2] {
            bits.extend(q.buffers().iter().flat_map(|t| t.data().iter().map(|v| v.to_bits())));
        }
        (bits, stats)
    };
    for precision in [Precision::F32, Precision::Bf16] {
        // Warm-up 0: the correction is on from the first update; 100: off.
        for warmup in [0, 100] {
            let one = run(precision, warmup, 1);
            assert_eq!(one, run(precision, warmup, 1), "{precision} {warmup}: rerun differs");
            assert_eq!(one, run(precision, warmup, 2), "{precision} {warmup}: two threads differ");
            assert!(one.1.iter().all(|s| !s.contains("NaN") && !s.contains("inf")), "{:?}", one.1);
        }
        assert_ne!(run(precision, 0, 1), run(precision, 100, 1), "{precision}: the correction changed nothing");
    }
}

/// The joint batch's second half is the bootstrap: the trace's target is
/// `r + gamma (1 - done) (min_j Q_j(s', a') - alpha log pi)` with the
/// critics' training-mode outputs, so it differs from the evaluation-mode
/// values of the same critics, and LayerNorm is refused beside it.
#[test]
fn crossq_bootstraps_from_the_joint_batch_and_refuses_a_second_norm() {
    let mut sac = crossq(Precision::F32, 100);
    let b = batch(0);
    let eps = mes_nn::Tensor::from_fn(b.obs.rows(), ACT, |r, c| ((r * 7 + c) % 5) as f32 * 0.1 - 0.2);
    let mut trace = crate::UpdateTrace::default();
    sac.update_with_noise(&b, &eps, &eps, Some(&mut trace)).unwrap();
    assert_eq!(trace.q_target.shape(), (b.obs.rows(), 1));
    assert!(trace.q_target.data().iter().all(|v| v.is_finite()));
    assert_eq!(trace.critic_grads.len(), sac.q1.params().len() + sac.q2.params().len());
    let config = SacConfig { variant: Variant::CrossQ, critic_norm: Norm::Layer, ..SacConfig::default() };
    let err = config.validate().unwrap_err().to_string();
    assert!(err.contains("sac.critic_norm") && err.contains("crossq"), "{err}");
}
