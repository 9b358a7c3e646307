//! Reward sanity on the real tasks: doing nothing must pay clearly less than
//! doing the skill (issue "Locomotion experts": the old rewards paid
//! standing still 38% of the trot maximum and lying prone 74% of recovery's).

use mes_env::Env;

use super::tests::{reference, reward};
use super::*;
use crate::quadruped::task::ResetContext;
use crate::quadruped::{BaselineTrot, QuadrupedConfig, QuadrupedEnv, QuadrupedModel, Task, TrotConfig};

/// Return over one 10 s trot episode (or until it ends), with the mean of each term.
fn trot_episode(seed: u64, act: &mut dyn FnMut(&QuadrupedEnv) -> Vec<f32>) -> (f64, Vec<(String, f64)>, usize) {
    let task = Trot::new(&reward("locomotion.toml"), reference()).unwrap();
    let mut e =
        QuadrupedEnv::new(QuadrupedConfig { episode_s: 10.0, ..QuadrupedConfig::default() }, Box::new(task)).unwrap();
    e.reset(Some(seed));
    let (mut ret, mut sums, mut n) = (0.0, Vec::new(), 0);
    loop {
        let s = e.step(&act(&e));
        ret += s.reward;
        sums.resize(s.info.reward_terms.len(), (String::new(), 0.0));
        for ((name, v), (sn, sv)) in s.info.reward_terms.iter().zip(sums.iter_mut()) {
            *sn = name.to_string();
            *sv += v;
        }
        n += 1;
        if s.terminated || s.truncated {
            break;
        }
    }
    (ret, sums.into_iter().map(|(k, v)| (k, v / n as f64)).collect(), n)
}

#[test]
fn standing_still_earns_at_most_40_percent_of_the_baseline_trot() {
    let model = QuadrupedModel::load(QuadrupedModel::default_path()).unwrap();
    let mut trot = BaselineTrot::new(&model, TrotConfig::default()).unwrap();
    let max = Trot::new(&reward("locomotion.toml"), reference()).unwrap().max_reward();
    assert!((max - 1.0).abs() < 1e-12, "normalised: a step earns at most w_task + w_imitation = 1, not {max}");
    for seed in [11, 12] {
        let (baseline, terms, n) = trot_episode(seed, &mut |e| {
            if e.measurement().time_s == e.task().start_time_s() {
                trot.reset();
            }
            trot.act(e)
        });
        eprintln!("seed {seed}: baseline trot {baseline:.1} over {n} steps: {terms:.3?}");
        assert_eq!(n, 250, "the baseline trots the whole episode");
        let (still, terms, n) = trot_episode(seed, &mut |_| vec![0.0; 12]);
        eprintln!("seed {seed}: standing still {still:.1} over {n} steps: {terms:.3?}");
        assert!(baseline > 0.75 * 250.0, "the baseline trot earns {baseline:.1} of 250");
        assert!(still <= 0.4 * baseline, "standing still earns {still:.1}, the baseline trot {baseline:.1}");
    }
}

/// Mean per-step reward of gait recovery over steps 25..100 while holding the
/// start pose, from the first reset seed whose start matches `pose`.
fn lying_still(want_supine: bool) -> f64 {
    let task = GaitRecovery::new(&reward("gait_recovery.toml")).unwrap();
    let max = task.max_reward();
    let mut e = QuadrupedEnv::new(QuadrupedConfig::default(), Box::new(task)).unwrap();
    let seed = (0..50)
        .find(|&s| {
            e.reset(Some(s));
            (e.measurement().gravity[2] > 0.99) == want_supine && e.measurement().gravity[2].abs() > 0.99
        })
        .unwrap();
    e.reset(Some(seed));
    let hold: Vec<f32> = e.action_for_targets(&e.measurement().q).iter().map(|a| a.clamp(-1.0, 1.0) as f32).collect();
    let mut sum = 0.0;
    for k in 0..100 {
        let s = e.step(&hold);
        if k >= 25 {
            sum += s.reward;
        }
    }
    sum / 75.0 / max
}

#[test]
fn lying_still_earns_at_most_30_percent_and_standing_at_least_80() {
    let prone = lying_still(false);
    let supine = lying_still(true);
    // Standing at the nominal pose, scored by the gait-recovery reward.
    let mut probe = GaitRecovery::new(&reward("gait_recovery.toml")).unwrap();
    let mut e =
        QuadrupedEnv::new(QuadrupedConfig::default(), Box::new(Stand::new(&reward("stand.toml"), 0.0).unwrap()))
            .unwrap();
    let ctx = ResetContext { model: e.model(), nominal_q: e.nominal_q(), nominal_height: e.nominal_height() };
    probe.prepare(&ctx);
    e.reset(Some(0));
    let mut terms = vec![0.0; probe.term_names().len()];
    let mut sum = 0.0;
    for _ in 0..100 {
        e.step(&[0.0; 12]);
        sum += probe.evaluate(e.measurement(), &mut terms).reward;
    }
    let standing = sum / 100.0 / probe.max_reward();
    eprintln!(
        "gait recovery per step of max: prone still {prone:.3}, supine still {supine:.3}, standing {standing:.3}"
    );
    assert!(prone <= 0.3, "lying prone and still earns {prone:.3} of the maximum");
    assert!(supine <= 0.3, "lying supine and still earns {supine:.3} of the maximum");
    assert!(standing >= 0.8, "standing earns {standing:.3} of the maximum");
}
