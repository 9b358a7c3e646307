//! The two-thread update computes exactly what the one-thread update does:
//! split tapes (`Sac::threads`) and halved products, Adam and Polyak steps
//! and element-wise passes (`mes_nn::set_threads`).

use mes_nn::{Bf16Path, Module, Precision, Tensor, seeded_rng, uniform};

use super::Sac;
use crate::{Batch, SacConfig, Variant};

/// The bench's sizes: observation 48, action 12, 256x256 networks, batch 256.
pub(super) const OBS: usize = 48;
pub(super) const ACT: usize = 12;
const BATCH: usize = 256;

pub(super) fn batch(joint_pos: usize) -> Batch {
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
pub(super) fn fingerprint(sac: &Sac) -> Vec<u32> {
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
    run_in(Precision::F32, variant, smoothness, threads)
}

fn run_in(precision: Precision, variant: Variant, smoothness: f64, threads: usize) -> (Vec<u32>, Vec<String>) {
    let config = SacConfig { variant, smoothness, precision, ..SacConfig::default() };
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

/// `sac.precision = "bf16"`: the same seed gives the same bits, on one
/// thread or two (the split tapes run their products in bf16 too), and
/// numbers of their own where the CPU has bf16 products; on the f32 path
/// (no bf16 hardware, or `MES_BF16_PATH=f32`) exactly f32's bits.
#[test]
fn bf16_updates_are_deterministic_and_thread_independent() {
    for variant in [Variant::ValueNet, Variant::TwinQ] {
        let one = run_in(Precision::Bf16, variant, 0.0, 1);
        assert_eq!(one, run_in(Precision::Bf16, variant, 0.0, 1), "{variant:?}: rerun differs");
        assert_eq!(one, run_in(Precision::Bf16, variant, 0.0, 2), "{variant:?}: two threads differ");
        let f32 = run(variant, 0.0, 1);
        assert_eq!(one == f32, mes_nn::bf16_path() == Bf16Path::F32, "{variant:?}: bf16 against f32");
        assert!(one.1.iter().all(|s| !s.contains("NaN") && !s.contains("inf")), "{variant:?}: {:?}", one.1);
    }
}

/// In bf16 the weights keep their packed tile forms from one product to
/// the next until an optimiser step or Polyak average changes them
/// (mes-nn's `bf16/kept.rs`). An agent whose packs are all dropped before
/// every update (a clone starts without any) gives the same bits: no
/// product ever read a stale pack.
#[test]
fn kept_weight_packs_give_the_bits_of_packing_afresh() {
    let b = batch(0);
    for variant in [Variant::ValueNet, Variant::TwinQ] {
        for threads in [1, 2] {
            let config = SacConfig { variant, precision: Precision::Bf16, ..SacConfig::default() };
            let mut rng = seeded_rng(3);
            let mut kept = Sac::new(config, OBS, ACT, &mut rng).unwrap();
            kept.threads = threads;
            mes_nn::set_threads(threads);
            let (mut fresh, mut fresh_rng) = (kept.clone(), rng.clone());
            for _ in 0..3 {
                let stats = kept.update(&b, &mut rng).unwrap();
                fresh = fresh.clone();
                assert_eq!(stats, fresh.update(&b, &mut fresh_rng).unwrap(), "{variant:?}, {threads} threads");
            }
            mes_nn::set_threads(1);
            assert!(fingerprint(&kept) == fingerprint(&fresh), "{variant:?}, {threads} threads");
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

/// The noise `Sac::update` draws: `eps` at the observations, then `eps_next`.
fn draw_noise(rows: usize, rng: &mut mes_nn::Rng) -> (Tensor, Tensor) {
    (super::normal(rows, ACT, rng), super::normal(rows, ACT, rng))
}

/// `update_with_noise` with the noise `update` would have drawn gives
/// `update`'s result bit for bit, traced or not, on one thread or two.
#[test]
fn update_with_given_noise_is_update() {
    for variant in [Variant::ValueNet, Variant::TwinQ] {
        let config = SacConfig { variant, hidden: vec![32, 32], ..SacConfig::default() };
        let b = batch(0);
        let fresh = || {
            let mut rng = seeded_rng(5);
            (Sac::new(config.clone(), OBS, ACT, &mut rng).unwrap(), rng)
        };
        let (mut drawn, mut rng_a) = fresh();
        let (mut given, mut rng_b) = fresh();
        let (mut traced, mut rng_c) = fresh();
        traced.threads = 2;
        for _ in 0..3 {
            let a = drawn.update(&b, &mut rng_a).unwrap();
            let (eps, eps_next) = draw_noise(BATCH, &mut rng_b);
            let g = given.update_with_noise(&b, &eps, &eps_next, None).unwrap();
            let (eps, eps_next) = draw_noise(BATCH, &mut rng_c);
            let mut trace = super::UpdateTrace::default();
            let t = traced.update_with_noise(&b, &eps, &eps_next, Some(&mut trace)).unwrap();
            assert_eq!(format!("{a:?}"), format!("{g:?}"), "{variant:?}");
            assert_eq!(format!("{a:?}"), format!("{t:?}"), "{variant:?}");
        }
        assert_eq!(fingerprint(&drawn), fingerprint(&given), "{variant:?}");
        assert_eq!(fingerprint(&drawn), fingerprint(&traced), "{variant:?}");
    }
}

fn critic_params(s: &Sac) -> Vec<&Tensor> {
    s.q1.params().into_iter().chain(s.q2.params()).collect()
}

/// The trace holds the gradients the optimisers stepped with: Adam's first
/// step from zero moments moves each weight by `lr g / (|g| + eps)`.
#[test]
fn the_trace_holds_the_gradients_of_the_first_adam_step() {
    for variant in [Variant::ValueNet, Variant::TwinQ] {
        let config = SacConfig { variant, hidden: vec![32, 32], ..SacConfig::default() };
        let mut rng = seeded_rng(7);
        let mut sac = Sac::new(config, OBS, ACT, &mut rng).unwrap();
        let before = sac.clone();
        let (eps, eps_next) = draw_noise(BATCH, &mut rng);
        let mut trace = super::UpdateTrace::default();
        let stats = sac.update_with_noise(&batch(0), &eps, &eps_next, Some(&mut trace)).unwrap();
        assert_eq!(trace.q_target.shape(), (BATCH, 1));
        let lr = 3e-4f64;
        let step_matches = |what: &str, old: Vec<&Tensor>, new: Vec<&Tensor>, grads: &[Tensor]| {
            assert_eq!(grads.len(), old.len(), "{variant:?} {what}: one gradient per parameter tensor");
            for ((o, n), g) in old.iter().zip(&new).zip(grads) {
                for ((&o, &n), &g) in o.data().iter().zip(n.data()).zip(g.data()) {
                    let g = f64::from(g);
                    let expected = f64::from(o) - lr * g / (g.abs() + 1e-8);
                    assert!((f64::from(n) - expected).abs() < 1e-7, "{variant:?} {what}: {n} vs {expected}");
                }
            }
        };
        step_matches("critics", critic_params(&before), critic_params(&sac), &trace.critic_grads);
        step_matches("actor", before.actor.params(), sac.actor.params(), &trace.actor_grads);
        if variant == Variant::ValueNet {
            let v = |s| Sac::value_net(s).unwrap().params();
            step_matches("V", v(&before), v(&sac), &trace.value_grads);
        } else {
            assert!(trace.value_grads.is_empty());
        }
        let g = trace.log_alpha_grad.expect("the temperature was stepped");
        assert!((f64::from(g) - (stats.entropy + ACT as f64)).abs() < 1e-5, "{g} vs {}", stats.entropy);
        let a = Tensor::scalar(g);
        step_matches("log alpha", vec![&before.log_alpha], vec![&sac.log_alpha], &[a]);
    }
}

#[test]
fn update_noise_of_the_wrong_shape_is_an_error() {
    let mut rng = seeded_rng(1);
    let config = SacConfig { variant: Variant::TwinQ, hidden: vec![8], ..SacConfig::default() };
    let mut sac = Sac::new(config, OBS, ACT, &mut rng).unwrap();
    let (eps, _) = draw_noise(BATCH, &mut rng);
    let short = Tensor::zeros(BATCH - 1, ACT);
    let err = sac.update_with_noise(&batch(0), &eps, &short, None).unwrap_err().to_string();
    assert!(err.contains("eps_next"), "{err}");
    assert_eq!(sac.updates(), 0);
}

/// `critic_norm = "layer"`: every critic (and V, and each target) carries
/// a norm after each hidden layer; an update moves the norms' gains and
/// offsets, gives the same bits on a rerun and on two threads (the split
/// tapes run the normed critics too), and differs from the plain critics.
#[test]
fn layer_normed_critics_train_and_are_thread_independent() {
    let run_normed = |variant, precision, threads| {
        let config = SacConfig { variant, precision, critic_norm: mes_nn::Norm::Layer, ..SacConfig::default() };
        let mut rng = seeded_rng(3);
        let mut sac = Sac::new(config, OBS, ACT, &mut rng).unwrap();
        assert_eq!(sac.q1.norms().len(), 2);
        assert!(
            sac.actor.params().len()
                == Sac::new(SacConfig::default(), OBS, ACT, &mut seeded_rng(3)).unwrap().actor.params().len()
        );
        let gains_before = sac.q1.norms()[0].gain.clone();
        sac.threads = threads;
        mes_nn::set_threads(threads);
        let b = batch(0);
        let stats: Vec<String> = (0..3).map(|_| format!("{:?}", sac.update(&b, &mut rng).unwrap())).collect();
        mes_nn::set_threads(1);
        assert_ne!(sac.q1.norms()[0].gain, gains_before, "{variant:?}: the norm's gain did not move");
        if let Some((v, t)) = &sac.v {
            assert!(v.norms().len() == 2 && t.norms().len() == 2);
        }
        (fingerprint(&sac), stats)
    };
    for variant in [Variant::ValueNet, Variant::TwinQ] {
        for precision in [Precision::F32, Precision::Bf16] {
            let one = run_normed(variant, precision, 1);
            assert_eq!(one, run_normed(variant, precision, 1), "{variant:?} {precision}: rerun differs");
            assert_eq!(one, run_normed(variant, precision, 2), "{variant:?} {precision}: two threads differ");
            assert!(one.1.iter().all(|s| !s.contains("NaN") && !s.contains("inf")), "{:?}", one.1);
        }
        let plain = run(variant, 0.0, 1);
        assert_ne!(run_normed(variant, Precision::F32, 1).1, plain.1, "{variant:?}: the norm changed nothing");
    }
}
