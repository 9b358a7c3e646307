use super::*;
use crate::init::{seeded_rng, uniform};
use crate::{Activation, MlpConfig};

fn config() -> MultiExpertConfig {
    MultiExpertConfig {
        obs_dim: 9,
        gate: MlpConfig { sizes: vec![3, 8, 2], hidden: Activation::Relu, output: Activation::Identity },
        gate_inputs: vec![6, 7, 8],
        expert: MlpConfig { sizes: vec![3, 16, 4], hidden: Activation::Relu, output: Activation::Tanh },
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
