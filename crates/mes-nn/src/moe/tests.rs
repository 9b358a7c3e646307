use super::*;
use crate::init::{seeded_rng, uniform};
use crate::{Activation, MlpConfig};

fn config() -> MultiExpertConfig {
    MultiExpertConfig {
        obs_dim: 9,
        gate: MlpConfig {
            sizes: vec![3, 8, 2],
            hidden: Activation::Relu,
            output: Activation::Identity,
            norm: Default::default(),
        },
        gate_inputs: vec![6, 7, 8],
        expert: MlpConfig {
            sizes: vec![3, 16, 4],
            hidden: Activation::Relu,
            output: Activation::Tanh,
            norm: Default::default(),
        },
        expert_inputs: vec![vec![0, 1, 2], vec![3, 4, 5]],
    }
}

#[test]
fn output_is_the_alpha_weighted_sum_of_expert_actions() {
    let net = MoeNet::<f32>::new(&config(), &mut seeded_rng(1)).unwrap();
    let x: Tensor<f32> = uniform(16, 9, -2.0, 2.0, &mut seeded_rng(2));
    let (y, alpha) = net.forward_batch(&x, &mut crate::TensorPool::new());
    let mut ws = MoeWorkspace::new(&net);
    let mut out = vec![0.0; 4];
    for b in 0..16 {
        let mut expected = [0.0f32; 4];
        for (i, (e, idx)) in net.experts().iter().zip(net.expert_inputs()).enumerate() {
            let s: Vec<f32> = idx.iter().map(|&c| x.get(b, c)).collect();
            let a = e.forward_batch(&Tensor::row_vector(&s), &mut crate::TensorPool::new());
            for (ex, &ai) in expected.iter_mut().zip(a.data()) {
                *ex += alpha.get(b, i) * ai;
            }
        }
        net.forward_into(x.row(b), &mut ws, &mut out);
        for k in 0..4 {
            assert!((expected[k] - y.get(b, k)).abs() < 1e-6, "tape row {b}");
            assert!((expected[k] - out[k]).abs() < 1e-6, "forward_into row {b}");
        }
    }
}

#[test]
fn experts_may_differ_in_hidden_size_but_not_output() {
    let mut rng = seeded_rng(3);
    let c = config();
    let gate = BehaviourNet::<f32>::seeded(&c, &mut rng).unwrap();
    let a = Mlp::new(MlpConfig { sizes: vec![3, 8, 4], ..c.expert.clone() }, &mut rng).unwrap();
    let b = Mlp::new(MlpConfig { sizes: vec![3, 32, 32, 4], ..c.expert.clone() }, &mut rng).unwrap();
    let bad = Mlp::new(MlpConfig { sizes: vec![3, 8, 5], ..c.expert.clone() }, &mut rng).unwrap();
    assert!(MoeNet::from_parts(9, gate.clone(), vec![a.clone(), b], c.expert_inputs.clone()).is_ok());
    assert!(MoeNet::from_parts(9, gate, vec![a, bad], c.expert_inputs).is_err());
}

#[test]
fn gradients_reach_the_gate_and_every_expert() {
    let net = MoeNet::<f32>::new(&config(), &mut seeded_rng(4)).unwrap();
    let x: Tensor<f32> = uniform(8, 9, -1.0, 1.0, &mut seeded_rng(5));
    let mut g = Graph::new();
    let p = g.params(net.params());
    let xv = g.input(x);
    let y = net.forward(&mut g, &p, xv);
    let sq = g.square(y);
    let loss = g.mean(sq);
    g.backward(loss).unwrap();
    for (name, v) in net.param_names().iter().zip(&p) {
        assert!(g.grad(*v).map_or(0.0, Tensor::sum_squares) > 0.0, "no gradient reached {name}");
    }
}

/// Experts with `[mu, log_std]` outputs (2 actions), blended as eq. 17.
fn squashed_config() -> MultiExpertConfig {
    MultiExpertConfig {
        obs_dim: 5,
        gate: MlpConfig {
            sizes: vec![3, 4, 2],
            hidden: Activation::Tanh,
            output: Activation::Identity,
            norm: Default::default(),
        },
        gate_inputs: vec![0, 2, 4],
        expert: MlpConfig {
            sizes: vec![2, 3, 4],
            hidden: Activation::Tanh,
            output: Activation::Identity,
            norm: Default::default(),
        },
        expert_inputs: vec![vec![0, 1], vec![3, 4]],
    }
}

/// `tanh` of the blended mean is the blend of the experts' `tanh(mu_i)`
/// (eq. 17's action), not `tanh` of the blended `mu_i`; log-stds blend
/// linearly; tape and `forward_into` agree; the blend survives a file.
#[test]
fn squashed_gaussian_blend_averages_the_experts_actions() {
    let net = MoeNet::<f32>::new(&squashed_config(), &mut seeded_rng(8))
        .unwrap()
        .with_blend(MoeBlend::SquashedGaussian)
        .unwrap();
    let x: Tensor<f32> = uniform(12, 5, -3.0, 3.0, &mut seeded_rng(9));
    let (y, alpha) = net.forward_batch(&x, &mut crate::TensorPool::new());
    let mut ws = MoeWorkspace::new(&net);
    let mut out = vec![0.0; 4];
    let mut raw_blend_differs = false;
    for b in 0..12 {
        let (mut action, mut log_std, mut raw) = ([0.0f32; 2], [0.0f32; 2], [0.0f32; 2]);
        for (i, (e, idx)) in net.experts().iter().zip(net.expert_inputs()).enumerate() {
            let s: Vec<f32> = idx.iter().map(|&c| x.get(b, c)).collect();
            let a = e.forward_batch(&Tensor::row_vector(&s), &mut crate::TensorPool::new());
            for j in 0..2 {
                action[j] += alpha.get(b, i) * a.get(0, j).tanh();
                raw[j] += alpha.get(b, i) * a.get(0, j);
                log_std[j] += alpha.get(b, i) * a.get(0, 2 + j);
            }
        }
        net.forward_into(x.row(b), &mut ws, &mut out);
        for j in 0..2 {
            assert!((y.get(b, j).tanh() - action[j]).abs() < 1e-5, "tape row {b}");
            assert!((out[j].tanh() - action[j]).abs() < 1e-5, "forward_into row {b}");
            assert!((y.get(b, 2 + j) - log_std[j]).abs() < 1e-5 && (out[2 + j] - log_std[j]).abs() < 1e-5);
            raw_blend_differs |= (raw[j].tanh() - action[j]).abs() > 1e-3;
        }
    }
    assert!(raw_blend_differs, "the test would not tell the two blends apart");
    let bytes = crate::save_bytes(&net, &[]).unwrap();
    let back: MoeNet<f32> = crate::load_bytes(&bytes, std::path::Path::new("moe.safetensors")).unwrap();
    assert_eq!(back, net);
    let odd = MoeNet::<f32>::new(&config(), &mut seeded_rng(1)).unwrap();
    let odd = MoeNet::from_parts(9, odd.gate().clone(), vec![odd.experts()[0].clone()], vec![vec![0, 1, 2]]);
    assert!(odd.is_err(), "one expert under a two-output gate");
}

/// The eq. 17 forward against finite differences in f64, every parameter.
#[test]
fn squashed_gaussian_moe_gradient_check_in_f64() {
    let net = MoeNet::<f32>::new(&squashed_config(), &mut seeded_rng(10))
        .unwrap()
        .with_blend(MoeBlend::SquashedGaussian)
        .unwrap()
        .cast::<f64>();
    let x: Tensor<f64> = uniform(3, 5, -1.0, 1.0, &mut seeded_rng(11));
    crate::ops::gradcheck::check_network(&net, &x);
}
