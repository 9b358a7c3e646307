//! The value function `V(s)` that Algorithm 2 probes: any closure, a
//! trained V network, or the critics of the twin-Q variant.

use mes_nn::{Mlp, MlpWorkspace, Network};
use mes_sac::{PolicyNet, PolicyWorkspace, forward_one};

use crate::StateSelError;

/// `V: R^n -> R`, the accumulated reward expected from state `s` under the
/// policy (section 4.2). `&mut self` lets implementations keep buffers.
pub trait ValueFunction {
    /// `V(obs)` for one observation of the layout's width.
    fn value(&mut self, obs: &[f32]) -> f64;
}

impl<F: FnMut(&[f32]) -> f64> ValueFunction for F {
    fn value(&mut self, obs: &[f32]) -> f64 {
        self(obs)
    }
}

fn check_input(net: &Mlp, what: &str, expected: usize) -> Result<(), StateSelError> {
    if net.input_dim() != expected {
        return Err(StateSelError::ValueNet(format!("{what} reads {} columns, expected {expected}", net.input_dim())));
    }
    Ok(())
}

/// A trained V network (the paper's variant, section 3.2) with one output.
#[derive(Clone, Debug)]
pub struct MlpValue {
    net: Mlp,
    ws: MlpWorkspace,
}

impl MlpValue {
    /// Fails unless the network has exactly one output.
    pub fn new(net: Mlp) -> Result<Self, StateSelError> {
        if net.output_dim() != 1 {
            return Err(StateSelError::ValueNet(format!("V has {} outputs, expected 1", net.output_dim())));
        }
        let ws = MlpWorkspace::new(net.config());
        Ok(Self { net, ws })
    }
}

impl ValueFunction for MlpValue {
    fn value(&mut self, obs: &[f32]) -> f64 {
        let mut out = [0.0f32];
        self.net.forward_into(obs, &mut self.ws, &mut out);
        f64::from(out[0])
    }
}

/// For the twin-Q variant, which has no V network:
/// `V(s) ~ min(Q1, Q2)(s, tanh(mu(s)))`, the critics at the policy's mean
/// action. The entropy term of the soft value is left out: it depends on `s`
/// only through `sigma(s)` and is small next to the returns state selection
/// compares.
#[derive(Clone, Debug)]
pub struct TwinQValue {
    actor: PolicyNet,
    q: [Mlp; 2],
    actor_ws: PolicyWorkspace,
    q_ws: [MlpWorkspace; 2],
    raw: Vec<f32>,
    sa: Vec<f32>,
}

impl TwinQValue {
    /// Fails unless the critics read `[obs, action]` of the actor's widths
    /// and have one output each.
    pub fn new(actor: PolicyNet, q1: Mlp, q2: Mlp) -> Result<Self, StateSelError> {
        let (obs_dim, act_dim) = (actor.input_dim(), actor.output_dim() / 2);
        for (what, q) in [("Q1", &q1), ("Q2", &q2)] {
            check_input(q, what, obs_dim + act_dim)?;
            if q.output_dim() != 1 {
                return Err(StateSelError::ValueNet(format!("{what} has {} outputs, expected 1", q.output_dim())));
            }
        }
        let actor_ws = PolicyWorkspace::new(&actor);
        let q_ws = [MlpWorkspace::new(q1.config()), MlpWorkspace::new(q2.config())];
        let raw = vec![0.0; actor.output_dim()];
        Ok(Self { actor, q: [q1, q2], actor_ws, q_ws, raw, sa: vec![0.0; obs_dim + act_dim] })
    }
}

impl ValueFunction for TwinQValue {
    fn value(&mut self, obs: &[f32]) -> f64 {
        forward_one(&self.actor, obs, &mut self.actor_ws, &mut self.raw);
        let n = obs.len();
        self.sa[..n].copy_from_slice(obs);
        for (a, mu) in self.sa[n..].iter_mut().zip(&self.raw) {
            *a = mu.tanh();
        }
        let mut out = [[0.0f32]; 2];
        for j in 0..2 {
            self.q[j].forward_into(&self.sa, &mut self.q_ws[j], &mut out[j]);
        }
        f64::from(out[0][0].min(out[1][0]))
    }
}

#[cfg(test)]
mod tests {
    use mes_nn::{Activation, MlpConfig, seeded_rng};

    use super::*;

    fn mlp(sizes: &[usize], seed: u64) -> Mlp {
        let config = MlpConfig {
            sizes: sizes.to_vec(),
            hidden: Activation::Relu,
            output: Activation::Identity,
            norm: Default::default(),
        };
        Mlp::new(config, &mut seeded_rng(seed)).unwrap()
    }

    #[test]
    fn mlp_value_matches_the_network_and_rejects_wide_outputs() {
        let net = mlp(&[3, 8, 1], 1);
        let mut expected = [0.0f32];
        net.forward_into(&[0.1, 0.2, 0.3], &mut MlpWorkspace::new(net.config()), &mut expected);
        let mut v = MlpValue::new(net).unwrap();
        assert_eq!(v.value(&[0.1, 0.2, 0.3]), f64::from(expected[0]));
        assert!(
            matches!(MlpValue::new(mlp(&[3, 8, 2], 1)), Err(StateSelError::ValueNet(m)) if m.contains("2 outputs"))
        );
    }

    #[test]
    fn twin_q_value_is_the_smaller_critic_at_the_mean_action() {
        let actor = PolicyNet::Mlp(mlp(&[3, 8, 4], 2));
        let (q1, q2) = (mlp(&[5, 8, 1], 3), mlp(&[5, 8, 1], 4));
        let obs = [0.5f32, -0.2, 0.1];
        let mut raw = [0.0f32; 4];
        forward_one(&actor, &obs, &mut PolicyWorkspace::new(&actor), &mut raw);
        let sa = [obs[0], obs[1], obs[2], raw[0].tanh(), raw[1].tanh()];
        let q = |net: &Mlp| {
            let mut out = [0.0f32];
            net.forward_into(&sa, &mut MlpWorkspace::new(net.config()), &mut out);
            out[0]
        };
        let expected = q(&q1).min(q(&q2));
        let mut v = TwinQValue::new(actor.clone(), q1, q2).unwrap();
        assert_eq!(v.value(&obs), f64::from(expected));
        let err = TwinQValue::new(actor, mlp(&[4, 8, 1], 3), mlp(&[5, 8, 1], 4)).unwrap_err();
        assert!(err.to_string().contains("Q1 reads 4 columns, expected 5"), "{err}");
    }
}
