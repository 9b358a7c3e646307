//! The three SAC losses against central finite differences in f64, with
//! respect to every parameter of small networks.

use mes_nn::{Activation, Graph, Mlp, MlpConfig, Module, Precision, Tensor, Var, seeded_rng, uniform};

use crate::losses::{PolicyInputs, critic_loss, policy_loss, value_loss};

const OBS: usize = 3;
const ACT: usize = 2;
const B: usize = 5;

fn net(input: usize, output: usize, seed: u64) -> Mlp<f64> {
    let cfg = MlpConfig {
        sizes: vec![input, 6, output],
        hidden: Activation::Tanh,
        output: Activation::Identity,
        norm: Default::default(),
    };
    Mlp::<f32>::new(cfg, &mut seeded_rng(seed)).unwrap().cast()
}

fn data(rows: usize, cols: usize, seed: u64) -> Tensor<f64> {
    uniform(rows, cols, -1.0, 1.0, &mut seeded_rng(seed))
}

/// Compares `loss`'s tape gradient with central differences for every
/// parameter of the networks in `nets` (the ones `loss` differentiates).
/// A loss of some networks: its value and, when asked, its gradients.
type LossFn<'a> = &'a dyn Fn(&[Mlp<f64>], bool) -> (f64, Vec<Tensor<f64>>);

fn check(name: &str, nets: &mut [Mlp<f64>], loss: LossFn<'_>) {
    let (_, grads) = loss(nets, true);
    let h = 1e-6;
    let mut k = 0;
    let mut nonzero = false;
    for n in 0..nets.len() {
        for p in 0..nets[n].params().len() {
            for j in 0..nets[n].params()[p].len() {
                nets[n].params_mut()[p].data_mut()[j] += h;
                let plus = loss(nets, false).0;
                nets[n].params_mut()[p].data_mut()[j] -= 2.0 * h;
                let minus = loss(nets, false).0;
                nets[n].params_mut()[p].data_mut()[j] += h;
                let numeric = (plus - minus) / (2.0 * h);
                let analytic = grads[k].data()[j];
                nonzero |= analytic != 0.0;
                let err = (numeric - analytic).abs() / numeric.abs().max(analytic.abs()).max(1.0);
                assert!(err < 1e-6, "{name}: net {n} param {p}[{j}]: analytic {analytic}, numeric {numeric}");
            }
            k += 1;
        }
    }
    assert!(nonzero, "{name}: every gradient is zero");
}

#[test]
fn critic_loss_gradient() {
    let (obs, act, y) = (data(B, OBS, 1), data(B, ACT, 2), data(B, 1, 3));
    let mut nets = [net(OBS + ACT, 1, 4), net(OBS + ACT, 1, 5)];
    check("critic", &mut nets, &|n, grads| {
        let mut g = Graph::new();
        let (p1, p2) = (g.params(n[0].params()), g.params(n[1].params()));
        let (o, a, t) = (g.constant(&obs), g.constant(&act), g.constant(&y));
        let loss = critic_loss(&mut g, (&n[0], &n[1]), (&p1, &p2), o, a, t);
        let value = g.value(loss).item();
        if !grads {
            return (value, vec![]);
        }
        g.backward(loss).unwrap();
        let all: Vec<Var> = p1.iter().chain(&p2).copied().collect();
        (value, g.take_grads(&all))
    });
}

#[test]
fn value_loss_gradient() {
    let (obs, target) = (data(B, OBS, 6), data(B, 1, 7));
    let mut nets = [net(OBS, 1, 8)];
    check("value", &mut nets, &|n, grads| {
        let mut g = Graph::new();
        let p = g.params(n[0].params());
        let (o, t) = (g.constant(&obs), g.constant(&target));
        let loss = value_loss(&mut g, &n[0], &p, o, t);
        let value = g.value(loss).item();
        if !grads {
            return (value, vec![]);
        }
        g.backward(loss).unwrap();
        (value, g.take_grads(&p))
    });
}

/// The actor's gradient through the squashed sample, the log-probability
/// and both (frozen) critics, with the smoothness and behaviour terms on;
/// on an f32 tape's ops and on a bf16 tape's (the fused squash; f64
/// products stay f64).
#[test]
fn policy_loss_gradient() {
    for precision in [Precision::F32, Precision::Bf16] {
        policy_loss_gradient_in(precision);
    }
}

fn policy_loss_gradient_in(precision: Precision) {
    let (obs, eps, qpos) = (data(B, OBS, 9), data(B, ACT, 10), data(B, ACT, 11));
    let stored = data(B, ACT, 18);
    let (q1, q2) = (net(OBS + ACT, 1, 12), net(OBS + ACT, 1, 13));
    let mut nets = [net(OBS, 2 * ACT, 14)];
    check(&format!("policy ({precision})"), &mut nets, &|n, grads| {
        let mut g = Graph::new();
        g.set_precision(precision);
        let pa = g.params(n[0].params());
        let (p1, p2) = (g.constants(q1.params()), g.constants(q2.params()));
        let (o, q, a) = (g.constant(&obs), g.constant(&qpos), g.constant(&stored));
        let inputs = PolicyInputs {
            eps: &eps,
            alpha: 0.3,
            smoothness: 0.7,
            joint_pos: Some(q),
            log_std_bounds: (-5.0, 2.0),
            bc_weight: 1.3,
            bc_action: Some(a),
        };
        let pl = policy_loss(&mut g, (&n[0], &pa), (&q1, &q2), (&p1, &p2), o, inputs);
        assert!(pl.smooth.is_some());
        let value = g.value(pl.loss).item();
        if !grads {
            return (value, vec![]);
        }
        g.backward(pl.loss).unwrap();
        (value, g.take_grads(&pa))
    });
}

/// The log-probability of the squashed Gaussian equals the change of
/// variables written out: N(u; mu, sigma) / prod(1 - tanh(u)^2), with the
/// composed ops and with the fused squash of a bf16 tape.
#[test]
fn log_prob_matches_the_change_of_variables() {
    for precision in [Precision::F32, Precision::Bf16] {
        log_prob_matches_in(precision);
    }
}

fn log_prob_matches_in(precision: Precision) {
    let actor = net(OBS, 2 * ACT, 15);
    let (obs, eps) = (data(B, OBS, 16), data(B, ACT, 17));
    let mut g = Graph::new();
    g.set_precision(precision);
    let p = g.constants(actor.params());
    let o = g.constant(&obs);
    let s = crate::policy::sample(&mut g, &actor, &p, o, &eps, (-20.0, 2.0));
    let out = actor.forward_batch_f64(&obs);
    for r in 0..B {
        let mut expected = 0.0;
        for j in 0..ACT {
            let (mu, log_std) = (out.get(r, j), out.get(r, ACT + j));
            let u = mu + log_std.exp() * eps.get(r, j);
            let gauss = -0.5 * ((u - mu) / log_std.exp()).powi(2) - log_std - 0.5 * (2.0 * std::f64::consts::PI).ln();
            expected += gauss - (1.0 - u.tanh().powi(2)).ln();
            assert!((g.value(s.action).get(r, j) - u.tanh()).abs() < 1e-12);
        }
        let got = g.value(s.log_prob).get(r, 0);
        assert!((got - expected).abs() < 1e-9, "{precision} row {r}: {got} vs {expected}");
    }
}

trait ForwardF64 {
    fn forward_batch_f64(&self, x: &Tensor<f64>) -> Tensor<f64>;
}

impl ForwardF64 for Mlp<f64> {
    fn forward_batch_f64(&self, x: &Tensor<f64>) -> Tensor<f64> {
        use mes_nn::Network;
        let mut g = Graph::new();
        let p = g.constants(self.params());
        let xv = g.constant(x);
        let y = self.forward(&mut g, &p, xv);
        g.value(y).clone()
    }
}
