//! The critics' bias on the evaluation episodes: how far `min Q(s, a)`
//! (eq. 7's minimum) sits above the discounted return the policy actually
//! collected from `(s, a)`. Over-estimation on actions the buffer does not
//! hold is the suspected cause of every unlearned clone; this makes it a
//! number (`q_bias`, `q_bias_rel` in `log.csv`).
//!
//! The return from step `t` of an episode of `T` steps is
//! `G_t = sum_{k=t}^{T-1} gamma^(k-t) r_k` when the episode terminated (a
//! true end: nothing follows). At a time limit the critic bootstraps, so
//! the return would be cut short: there `G_t` sums the rewards up to the
//! last step and adds `gamma^(T-1-t) min Q(s_{T-1}, a_{T-1})` for the rest,
//! and only the first half of the episode counts (where that tail weighs
//! `gamma^(T/2)` or less, so a biased tail shrinks the measured bias by at
//! most that factor rather than inventing one). The critics estimate the
//! soft value of the stochastic policy, the episodes are the deterministic
//! policy's, and the reward is the env's (no reward hook). The soft value's
//! entropy bonus (`-alpha log pi` of later steps) is not in the return, so
//! a calibrated critic reads somewhat below 0 (about -20 on the trot with
//! alpha near 0.01): the sign and the trend say more than the size.

use mes_nn::{Tensor, TensorPool};

use crate::agent::Sac;
use crate::eval::EvalEpisode;

/// The bias of one evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QBias {
    /// Mean of `min Q(s, a) - G` over the counted states.
    pub bias: f64,
    /// `bias / mean |G|` (0 where every return is 0).
    pub relative: f64,
    /// How many states were counted.
    pub states: usize,
}

/// `min(Q1, Q2)(s, a)` for each row of `obs` and `actions` (row-major,
/// `rows x obs_dim` and `rows x act_dim`, actions in `[-1, 1]`).
pub fn min_q(sac: &Sac, obs: &[f32], actions: &[f32]) -> Vec<f32> {
    let (od, ad) = (sac.obs_dim, sac.act_dim);
    let rows = obs.len() / od.max(1);
    assert!(obs.len() == rows * od && actions.len() == rows * ad, "min_q: {rows} rows of {od} + {ad}");
    let x = Tensor::from_fn(rows, od + ad, |r, c| if c < od { obs[r * od + c] } else { actions[r * ad + c - od] });
    let mut pool = TensorPool::new();
    let (q1, q2) = sac.critics();
    let (a, b) = (q1.forward_batch(&x, &mut pool), q2.forward_batch(&x, &mut pool));
    a.data().iter().zip(b.data()).map(|(u, v)| u.min(*v)).collect()
}

/// The critics' bias over `episodes` with discount `gamma`; `None` when no
/// state counts (no episode, or only one-step truncated ones).
pub fn q_bias(sac: &Sac, episodes: &[EvalEpisode], gamma: f64) -> Option<QBias> {
    let (mut sum_bias, mut sum_abs, mut n) = (0.0f64, 0.0f64, 0usize);
    for ep in episodes {
        let steps = ep.steps();
        if steps == 0 {
            continue;
        }
        let q = min_q(sac, &ep.obs, &ep.actions);
        let counted = if ep.terminated { steps } else { steps / 2 };
        // Backwards: G_{T-1} is r_{T-1} at a true end, Q(s_{T-1}, a_{T-1}) at a time limit.
        let mut g = if ep.terminated { 0.0 } else { f64::from(q[steps - 1]) };
        let last = if ep.terminated { steps } else { steps - 1 };
        let mut returns = vec![0.0; steps];
        if !ep.terminated {
            returns[steps - 1] = g;
        }
        for t in (0..last).rev() {
            g = ep.rewards[t] + gamma * g;
            returns[t] = g;
        }
        for t in 0..counted {
            sum_bias += f64::from(q[t]) - returns[t];
            sum_abs += returns[t].abs();
            n += 1;
        }
    }
    (n > 0).then(|| {
        let bias = sum_bias / n as f64;
        let mean_abs = sum_abs / n as f64;
        QBias { bias, relative: if mean_abs > 0.0 { bias / mean_abs } else { 0.0 }, states: n }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SacConfig;

    fn sac() -> Sac {
        let config = SacConfig { hidden: vec![8, 8], ..SacConfig::default() };
        Sac::new(config, 3, 2, &mut mes_nn::seeded_rng(0)).unwrap()
    }

    fn episode(steps: usize, terminated: bool, reward: f64) -> EvalEpisode {
        EvalEpisode {
            obs: (0..steps * 3).map(|i| (i as f32 * 0.37).sin()).collect(),
            actions: (0..steps * 2).map(|i| (i as f32 * 0.11).cos()).collect(),
            rewards: vec![reward; steps],
            terminated,
        }
    }

    /// A terminated episode's returns are the plain discounted sums: the
    /// bias is the mean Q minus their mean, computed here by hand.
    #[test]
    fn a_terminated_episode_compares_q_with_its_discounted_return() {
        let sac = sac();
        let ep = episode(5, true, 1.0);
        let q = min_q(&sac, &ep.obs, &ep.actions);
        let gamma: f64 = 0.9;
        let g: Vec<f64> = (0..5).map(|t| (0..5 - t).map(|k| gamma.powi(k)).sum()).collect();
        let want = (0..5).map(|t| f64::from(q[t]) - g[t]).sum::<f64>() / 5.0;
        let got = q_bias(&sac, std::slice::from_ref(&ep), gamma).unwrap();
        assert_eq!(got.states, 5);
        assert!((got.bias - want).abs() < 1e-9, "{} against {want}", got.bias);
        let mean_g = g.iter().sum::<f64>() / 5.0;
        assert!((got.relative - want / mean_g).abs() < 1e-9);
    }

    /// At a time limit the tail is the critic's own value, so only the
    /// first half counts, and rewards that raise the return lower the bias.
    #[test]
    fn a_truncated_episode_counts_its_first_half_and_bootstraps() {
        let sac = sac();
        let low = q_bias(&sac, &[episode(10, false, 0.0)], 0.99).unwrap();
        let high = q_bias(&sac, &[episode(10, false, 1.0)], 0.99).unwrap();
        assert_eq!(low.states, 5);
        assert!(high.bias < low.bias - 1.0, "{} vs {}", high.bias, low.bias);
        assert!(q_bias(&sac, &[episode(1, false, 1.0)], 0.99).is_none());
        assert!(q_bias(&sac, &[], 0.99).is_none());
    }

    /// `min_q` is the row-wise minimum of the two critics on `[s, a]`.
    #[test]
    fn min_q_is_the_minimum_of_both_critics() {
        let sac = sac();
        let ep = episode(4, true, 0.0);
        let q = min_q(&sac, &ep.obs, &ep.actions);
        let (q1, q2) = sac.critics();
        let mut ws = mes_nn::MlpWorkspace::new(q1.config());
        for r in 0..4 {
            let x: Vec<f32> = ep.obs[r * 3..r * 3 + 3].iter().chain(&ep.actions[r * 2..r * 2 + 2]).copied().collect();
            let (mut a, mut b) = ([0.0f32], [0.0f32]);
            q1.forward_into(&x, &mut ws, &mut a);
            q2.forward_into(&x, &mut ws, &mut b);
            assert!((q[r] - a[0].min(b[0])).abs() < 1e-5, "row {r}");
        }
    }
}
