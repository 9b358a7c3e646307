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
        assert!(self.len > 0, "sampling an empty replay buffer");
        let idx: Vec<usize> = (0..batch).map(|_| rng.random_range(0..self.len)).collect();
        let gather = |src: &[f32], width: usize| {
            let mut data = Vec::with_capacity(batch * width);
            for &i in &idx {
                data.extend_from_slice(&src[i * width..(i + 1) * width]);
            }
            Tensor::from_vec(batch, width, data).expect("sized")
        };
        Batch {
            obs: gather(&self.obs, self.obs_dim),
            act: gather(&self.act, self.act_dim),
            reward: gather(&self.reward, 1),
            next_obs: gather(&self.next_obs, self.obs_dim),
            done: gather(&self.done, 1),
            joint_pos: gather(&self.joint_pos, self.q_dim),
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use mes_nn::seeded_rng;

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
