//! A warm start of the behaviour network, beyond the paper (which learns
//! the gate with SAC from a random start): the gate is first fitted, by
//! cross entropy, to say which expert should act in states where that is
//! known (e.g. the gait-recovery expert while the robot is fallen). A
//! random gate blends the experts' weights half and half, and a MELA actor
//! halfway between two experts does neither skill; fitted, stage 2 starts
//! from a policy that already switches, and SAC refines when and how.

use mes_nn::{Adam, AdamConfig, BehaviourNet, Graph, Module, Network, Rng, Tensor};
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use crate::error::config_error;
use crate::{PolicyNet, SacError};

/// Settings of [`fit_gate`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
#[non_exhaustive]
pub struct GateFitConfig {
    /// Passes over the labelled states. Typical 10-50.
    pub epochs: usize,
    pub batch_size: usize,
    /// Adam learning rate (a fresh optimiser).
    pub lr: f64,
}

impl Default for GateFitConfig {
    fn default() -> Self {
        Self { epochs: 20, batch_size: 256, lr: 1e-3 }
    }
}

impl GateFitConfig {
    pub fn validate(&self) -> Result<(), SacError> {
        if self.epochs == 0 || self.epochs > 10_000 {
            return Err(config_error("gate_fit.epochs", self.epochs, "must be in [1, 10000]"));
        }
        if self.batch_size == 0 {
            return Err(config_error("gate_fit.batch_size", 0, "must be positive"));
        }
        if !(self.lr > 0.0 && self.lr < 1.0) {
            return Err(config_error("gate_fit.lr", self.lr, "must be in (0, 1)"));
        }
        Ok(())
    }
}

/// The behaviour network of a MELA or MoE actor.
fn gate_of(actor: &mut PolicyNet) -> Result<&mut BehaviourNet<f32>, SacError> {
    match actor {
        PolicyNet::Mela(n) => Ok(n.gate_mut()),
        PolicyNet::Moe(n) => Ok(n.gate_mut()),
        PolicyNet::Mlp(_) => Err(SacError::Env("fitting a gate needs a MELA or MoE actor, not an MLP".into())),
    }
}

/// Fits the gate of `actor` so that `argmax alpha(s_b) = labels[b]` on the
/// stage-2 observations `obs` (`n x obs_dim`, row-major); the experts are
/// untouched. Returns the mean cross entropy and the accuracy of the last
/// epoch. Deterministic for a given `rng`.
pub fn fit_gate(
    actor: &mut PolicyNet,
    obs: &[f32],
    labels: &[usize],
    config: &GateFitConfig,
    rng: &mut Rng,
) -> Result<(f64, f64), SacError> {
    config.validate()?;
    let od = actor.input_dim();
    let gate = gate_of(actor)?;
    let k = gate.num_experts();
    let n = labels.len();
    if n == 0 || obs.len() != n * od {
        return Err(SacError::Env(format!(
            "fitting the gate needs n x {od} observations and n labels, got {} values and {n} labels",
            obs.len()
        )));
    }
    if let Some(&l) = labels.iter().find(|&&l| l >= k) {
        return Err(SacError::Env(format!("gate label {l}: the gate weighs {k} experts")));
    }
    let mlp = gate.mlp().clone();
    let inputs = gate.inputs().to_vec();
    let mut opt = Adam::new(AdamConfig { lr: config.lr, ..AdamConfig::default() }, &gate.params())?;
    let mut order: Vec<usize> = (0..n).collect();
    let b = config.batch_size.min(n);
    let mut last = (f64::NAN, 0.0);
    for epoch in 0..config.epochs {
        order.shuffle(rng);
        let (mut loss_sum, mut hits, mut seen, mut batches) = (0.0, 0usize, 0usize, 0usize);
        for chunk in order.chunks(b).filter(|c| c.len() == b) {
            let x = Tensor::from_fn(b, inputs.len(), |r, c| obs[chunk[r] * od + inputs[c]]);
            let y = Tensor::from_fn(b, k, |r, c| if labels[chunk[r]] == c { 1.0 } else { 0.0 });
            let mut g = Graph::new();
            let p = g.params(gate.params());
            let (xv, yv) = (g.input(x), g.input(y));
            let logits = mlp.forward(&mut g, &p, xv);
            let loss = g.cross_entropy(logits, yv);
            g.backward(loss)?;
            loss_sum += f64::from(g.value(loss).item());
            let out = g.value(logits);
            for (r, &i) in chunk.iter().enumerate() {
                let row = out.row(r);
                let best = (0..k).max_by(|&a, &c| row[a].total_cmp(&row[c])).unwrap_or(0);
                hits += usize::from(best == labels[i]);
            }
            seen += b;
            batches += 1;
            let grads = g.take_grads(&p);
            drop(g);
            opt.step(gate.params_mut(), &grads)?;
        }
        let mean = loss_sum / batches.max(1) as f64;
        if !mean.is_finite() {
            return Err(SacError::NonFinite {
                what: "gate-fit cross entropy".into(),
                epoch: epoch + 1,
                update: 0,
                value: mean.to_string(),
            });
        }
        last = (mean, hits as f64 / seen.max(1) as f64);
    }
    Ok(last)
}

#[cfg(test)]
mod tests {
    use mes_nn::{GateWorkspace, seeded_rng, uniform};

    use super::*;
    use crate::synthesis::tests::expert;
    use crate::{ActorKind, SynthesisConfig, synthesise};

    /// Two experts, a gate reading column 0: after fitting, the gate picks
    /// expert 1 where x0 > 0.3 and expert 0 elsewhere, and the experts'
    /// weights are as they were.
    #[test]
    fn a_fitted_gate_picks_the_labelled_expert_and_leaves_the_experts_alone() {
        let experts = vec![expert("a", vec![0, 1, 2], 6, 1), expert("b", vec![3, 4, 5, 6], 6, 2)];
        let config = SynthesisConfig {
            kind: ActorKind::Mela { experts: 2 },
            obs_dim: 7,
            gate_inputs: vec![0],
            gate_hidden: vec![16, 16],
        };
        let mut actor = synthesise(experts, &config, &mut seeded_rng(3)).unwrap();
        let before = actor.clone();
        let obs = uniform::<f32>(2000, 7, -1.0, 1.0, &mut seeded_rng(4)).into_vec();
        let label = |x0: f32| usize::from(x0 > 0.3);
        let labels: Vec<usize> = obs.chunks(7).map(|o| label(o[0])).collect();
        let fit = GateFitConfig { epochs: 60, batch_size: 100, lr: 3e-3 };
        let (loss, accuracy) = fit_gate(&mut actor, &obs, &labels, &fit, &mut seeded_rng(5)).unwrap();
        assert!(loss < 0.15 && accuracy > 0.97, "loss {loss}, accuracy {accuracy}");
        let (PolicyNet::Mela(after), PolicyNet::Mela(was)) = (&actor, &before) else { panic!("MELA") };
        assert_eq!(after.experts(), was.experts(), "the experts are untouched");
        let gate = after.gate();
        let mut ws = GateWorkspace::new(gate);
        let mut alpha = [0.0f32; 2];
        for x0 in [-0.9f32, -0.2, 0.6, 0.9] {
            gate.forward_into(&[x0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], &mut ws, &mut alpha);
            assert!(alpha[label(x0)] > 0.8, "x0 = {x0}: alpha {alpha:?}");
        }
    }

    #[test]
    fn bad_gate_fits_are_errors_that_say_what() {
        let mut actor = synthesise(
            vec![expert("a", vec![0], 4, 1)],
            &SynthesisConfig {
                kind: ActorKind::Mela { experts: 1 },
                obs_dim: 7,
                gate_inputs: vec![0],
                gate_hidden: vec![4],
            },
            &mut seeded_rng(0),
        )
        .unwrap();
        let obs = vec![0.0f32; 14];
        let fit = GateFitConfig::default();
        let err = fit_gate(&mut actor, &obs, &[0, 1], &fit, &mut seeded_rng(0)).unwrap_err().to_string();
        assert!(err.contains("label 1") && err.contains("1 experts"), "{err}");
        let err = fit_gate(&mut actor, &obs, &[0], &fit, &mut seeded_rng(0)).unwrap_err().to_string();
        assert!(err.contains("7 observations"), "{err}");
        let err = GateFitConfig { epochs: 0, ..fit }.validate().unwrap_err().to_string();
        assert!(err.contains("gate_fit.epochs"), "{err}");
    }
}
