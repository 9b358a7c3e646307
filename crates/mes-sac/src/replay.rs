//! The replay buffer: a ring of f32 transitions, sampled uniformly.

use mes_nn::{NamedTensors, Rng, Tensor};
use rand::RngExt;

/// One sampled minibatch; every field has one row per transition.
#[derive(Clone, Debug)]
pub struct Batch {
    pub obs: Tensor,
    /// Actions in the policy's `[-1, 1]` units.
    pub act: Tensor,
    pub reward: Tensor,
    pub next_obs: Tensor,
    /// 1 where the transition terminated (no bootstrapping), 0 otherwise,
    /// including time-limit truncations.
    pub done: Tensor,
    /// Measured joint positions in action units, for the smoothness loss
    /// (zero columns when the env reports none).
    pub joint_pos: Tensor,
}

/// A ring buffer of at most `capacity` transitions. Storage grows as
/// transitions arrive, so a large capacity costs nothing until used.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayBuffer {
    capacity: usize,
    obs_dim: usize,
    act_dim: usize,
    q_dim: usize,
    len: usize,
    pos: usize,
    obs: Vec<f32>,
    act: Vec<f32>,
    reward: Vec<f32>,
    next_obs: Vec<f32>,
    done: Vec<f32>,
    joint_pos: Vec<f32>,
}

impl ReplayBuffer {
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize, q_dim: usize) -> Self {
        Self {
            capacity,
            obs_dim,
            act_dim,
            q_dim,
            len: 0,
            pos: 0,
            obs: Vec::new(),
            act: Vec::new(),
            reward: Vec::new(),
            next_obs: Vec::new(),
            done: Vec::new(),
            joint_pos: Vec::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Width of the stored joint positions (0 without the smoothness loss).
    pub fn joint_pos_dim(&self) -> usize {
        self.q_dim
    }

    /// Stores a transition, overwriting the oldest when full.
    ///
    /// # Panics
    /// If a slice's width differs from the buffer's.
    pub fn push(
        &mut self,
        obs: &[f32],
        act: &[f32],
        reward: f32,
        next_obs: &[f32],
        terminated: bool,
        joint_pos: &[f32],
    ) {
        assert!(obs.len() == self.obs_dim && next_obs.len() == self.obs_dim && act.len() == self.act_dim);
        assert_eq!(joint_pos.len(), self.q_dim, "joint positions in the info changed width");
        let done = if terminated { 1.0 } else { 0.0 };
        if self.len < self.capacity {
            self.obs.extend_from_slice(obs);
            self.act.extend_from_slice(act);
            self.reward.push(reward);
            self.next_obs.extend_from_slice(next_obs);
            self.done.push(done);
            self.joint_pos.extend_from_slice(joint_pos);
            self.len += 1;
        } else {
            let i = self.pos;
            self.obs[i * self.obs_dim..(i + 1) * self.obs_dim].copy_from_slice(obs);
            self.act[i * self.act_dim..(i + 1) * self.act_dim].copy_from_slice(act);
            self.reward[i] = reward;
            self.next_obs[i * self.obs_dim..(i + 1) * self.obs_dim].copy_from_slice(next_obs);
            self.done[i] = done;
            self.joint_pos[i * self.q_dim..(i + 1) * self.q_dim].copy_from_slice(joint_pos);
        }
        self.pos = (self.pos + 1) % self.capacity;
    }

    /// `batch` transitions drawn uniformly with replacement.
    ///
    /// # Panics
    /// If the buffer is empty.
    pub fn sample(&self, batch: usize, rng: &mut Rng) -> Batch {
        sample_from(&[(self, batch)], rng)
    }

    /// RLPD's symmetric sampling: half of `batch` from `demos` (the first
    /// rows), half from `online`; all from `demos` while `online` is empty.
    ///
    /// # Panics
    /// If both are empty, or their widths differ.
    pub fn sample_symmetric(online: &ReplayBuffer, demos: &ReplayBuffer, batch: usize, rng: &mut Rng) -> Batch {
        let from_demos = if online.is_empty() { batch } else { batch / 2 };
        sample_from(&[(demos, from_demos), (online, batch - from_demos)], rng)
    }

    /// The buffer as named tensors plus `(len, pos, capacity)`, for checkpoints.
    pub fn to_tensors(&self) -> (Vec<(String, Tensor)>, [usize; 3]) {
        let t = |name: &str, data: &[f32], width: usize| {
            (name.to_string(), Tensor::from_vec(self.len, width, data.to_vec()).expect("sized"))
        };
        let tensors = vec![
            t("obs", &self.obs, self.obs_dim),
            t("act", &self.act, self.act_dim),
            t("reward", &self.reward, 1),
            t("next_obs", &self.next_obs, self.obs_dim),
            t("done", &self.done, 1),
            t("joint_pos", &self.joint_pos, self.q_dim),
        ];
        (tensors, [self.len, self.pos, self.capacity])
    }

    /// Every stored value is finite and at most `bound` in magnitude (a
    /// restored file is checked with this).
    pub fn is_bounded(&self, bound: f32) -> bool {
        [&self.obs, &self.act, &self.reward, &self.next_obs, &self.done, &self.joint_pos]
            .iter()
            .all(|v| v.iter().all(|x| x.is_finite() && x.abs() <= bound))
    }

    /// Restores a buffer saved by [`ReplayBuffer::to_tensors`].
    pub fn from_tensors(
        file: &mut NamedTensors,
        [len, pos, capacity]: [usize; 3],
        dims: (usize, usize, usize),
    ) -> Result<Self, mes_nn::NnError> {
        let (obs_dim, act_dim, q_dim) = dims;
        let mut take = |name: &str, width: usize| file.take(name, len, width).map(Tensor::into_vec);
        Ok(Self {
            capacity,
            obs_dim,
            act_dim,
            q_dim,
            len,
            pos,
            obs: take("obs", obs_dim)?,
            act: take("act", act_dim)?,
            reward: take("reward", 1)?,
            next_obs: take("next_obs", obs_dim)?,
            done: take("done", 1)?,
            joint_pos: take("joint_pos", q_dim)?,
        })
    }
}

/// `n` rows drawn uniformly with replacement from each `(buffer, n)` in
/// turn (indices drawn in that order), stacked into one batch.
fn sample_from(parts: &[(&ReplayBuffer, usize)], rng: &mut Rng) -> Batch {
    let first = parts[0].0;
    let batch: usize = parts.iter().map(|(_, n)| n).sum();
    let mut idx = Vec::with_capacity(batch);
    for (buf, n) in parts {
        assert!(*n == 0 || buf.len > 0, "sampling an empty replay buffer");
        assert!((buf.obs_dim, buf.act_dim, buf.q_dim) == (first.obs_dim, first.act_dim, first.q_dim), "widths differ");
        idx.extend((0..*n).map(|_| (*buf, rng.random_range(0..buf.len))));
    }
    let gather = |field: fn(&ReplayBuffer) -> (&[f32], usize)| {
        let width = field(first).1;
        let mut data = Vec::with_capacity(batch * width);
        for &(buf, i) in &idx {
            data.extend_from_slice(&field(buf).0[i * width..(i + 1) * width]);
        }
        Tensor::from_vec(batch, width, data).expect("sized")
    };
    Batch {
        obs: gather(|b| (&b.obs, b.obs_dim)),
        act: gather(|b| (&b.act, b.act_dim)),
        reward: gather(|b| (&b.reward, 1)),
        next_obs: gather(|b| (&b.next_obs, b.obs_dim)),
        done: gather(|b| (&b.done, 1)),
        joint_pos: gather(|b| (&b.joint_pos, b.q_dim)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mes_nn::seeded_rng;

    /// Half the batch from the demonstrations (the first rows), half from
    /// online replay; all demonstrations while there is no online data.
    #[test]
    fn symmetric_sampling_takes_half_from_each_buffer() {
        let (mut online, mut demos) = (ReplayBuffer::new(10, 1, 1, 0), ReplayBuffer::new(10, 1, 1, 0));
        for i in 0..5 {
            demos.push(&[-1.0 - i as f32], &[0.0], 0.0, &[0.0], false, &[]);
        }
        let all = ReplayBuffer::sample_symmetric(&online, &demos, 8, &mut seeded_rng(1));
        assert!(all.obs.data().iter().all(|&x| x < 0.0));
        for i in 0..5 {
            online.push(&[1.0 + i as f32], &[0.0], 0.0, &[0.0], false, &[]);
        }
        let b = ReplayBuffer::sample_symmetric(&online, &demos, 9, &mut seeded_rng(1));
        let (d, o) = b.obs.data().split_at(4);
        assert!(d.iter().all(|&x| x < 0.0) && o.iter().all(|&x| x > 0.0), "{:?}", b.obs.data());
        assert_eq!(b.reward.rows(), 9);
    }

    /// `sample` draws what it drew before symmetric sampling existed: the
    /// indices in order, one generator draw each.
    #[test]
    fn sample_draws_one_index_per_row_in_order() {
        let mut rb = ReplayBuffer::new(100, 1, 1, 0);
        for i in 0..50 {
            rb.push(&[i as f32], &[0.0], 0.0, &[0.0], false, &[]);
        }
        let mut rng = seeded_rng(3);
        let want: Vec<f32> = (0..16).map(|_| rng.random_range(0..50usize) as f32).collect();
        assert_eq!(rb.sample(16, &mut seeded_rng(3)).obs.data(), &want[..]);
    }

    #[test]
    fn ring_overwrites_the_oldest_and_samples_stored_rows() {
        let mut rb = ReplayBuffer::new(3, 2, 1, 0);
        for i in 0..5 {
            let x = i as f32;
            rb.push(&[x, x], &[x], x, &[x + 1.0, x + 1.0], i == 4, &[]);
        }
        assert_eq!(rb.len(), 3);
        let b = rb.sample(64, &mut seeded_rng(0));
        for r in 0..64 {
            let x = b.obs.get(r, 0);
            assert!([2.0, 3.0, 4.0].contains(&x), "sampled an overwritten row {x}");
            assert_eq!(b.next_obs.get(r, 1), x + 1.0);
            assert_eq!(b.reward.get(r, 0), x);
            assert_eq!(b.done.get(r, 0), if x == 4.0 { 1.0 } else { 0.0 });
        }
    }

    #[test]
    fn same_seed_same_batch() {
        let mut rb = ReplayBuffer::new(100, 1, 1, 1);
        for i in 0..50 {
            rb.push(&[i as f32], &[0.0], 0.0, &[0.0], false, &[0.5]);
        }
        let a = rb.sample(16, &mut seeded_rng(7));
        let b = rb.sample(16, &mut seeded_rng(7));
        assert_eq!(a.obs, b.obs);
        assert_eq!(a.joint_pos.get(3, 0), 0.5);
    }
}
