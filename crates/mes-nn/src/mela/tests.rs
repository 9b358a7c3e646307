use super::*;
use crate::init::{seeded_rng, uniform};
use crate::{Activation, MlpConfig};

/// 3 experts reading different (overlapping) columns of a 10-wide observation.
fn small_config() -> MultiExpertConfig {
    MultiExpertConfig {
        obs_dim: 10,
        gate: MlpConfig {
            sizes: vec![10, 16, 3],
            hidden: Activation::Relu,
            output: Activation::Identity,
            norm: Default::default(),
        },
        gate_inputs: (0..10).collect(),
        expert: MlpConfig {
            sizes: vec![4, 16, 16, 3],
            hidden: Activation::Relu,
            output: Activation::Tanh,
            norm: Default::default(),
        },
        expert_inputs: vec![vec![0, 1, 2, 3], vec![4, 5, 6, 7], vec![0, 2, 8, 9]],
    }
}

/// The skill-adaptive network of eq. 15 built explicitly for one sample:
/// experts augmented to the union of inputs, then parameters blended.
fn explicit_blend(net: &MelaNet<f32>, x: &[f32]) -> Vec<f32> {
    let xt = Tensor::row_vector(x);
    let (_, alpha) = net.forward_batch(&xt, &mut crate::TensorPool::new());
    let mut union: Vec<usize> = net.expert_inputs().iter().flatten().copied().collect();
    union.sort_unstable();
    union.dedup();
    let cfg = net.experts()[0].config();
    let layers: Vec<Linear<f32>> = (0..cfg.sizes.len() - 1)
        .map(|l| {
            let rows = if l == 0 { union.len() } else { cfg.sizes[l] };
            let mut blended = Linear::zeros(rows, cfg.sizes[l + 1]);
            for (i, e) in net.experts().iter().enumerate() {
                let a = alpha.get(0, i);
                let src = &e.layers()[l];
                for r in 0..src.fan_in() {
                    let dst =
                        if l == 0 { union.iter().position(|&c| c == net.expert_inputs()[i][r]).unwrap() } else { r };
                    for (d, &w) in blended.weight.row_mut(dst).iter_mut().zip(src.weight.row(r)) {
                        *d += a * w;
                    }
                }
                for (d, &b) in blended.bias.data_mut().iter_mut().zip(src.bias.data()) {
                    *d += a * b;
                }
            }
            blended
        })
        .collect();
    let config = MlpConfig {
        sizes: std::iter::once(union.len()).chain(cfg.sizes[1..].iter().copied()).collect(),
        ..cfg.clone()
    };
    let san = Mlp::from_layers(config, layers).unwrap();
    let input: Vec<f32> = union.iter().map(|&c| x[c]).collect();
    san.forward_batch(&Tensor::row_vector(&input), &mut crate::TensorPool::new()).into_vec()
}

fn assert_matches_blend(net: &MelaNet<f32>, batch: usize, seed: u64) {
    let x: Tensor<f32> = uniform(batch, net.input_dim(), -2.0, 2.0, &mut seeded_rng(seed));
    let (y, alpha) = net.forward_batch(&x, &mut crate::TensorPool::new());
    let mut ws = MelaWorkspace::new(net);
    let mut out = vec![0.0; net.output_dim()];
    let mut worst = 0.0f32;
    for b in 0..batch {
        let expected = explicit_blend(net, x.row(b));
        net.forward_into(x.row(b), &mut ws, &mut out);
        for ((&e, &tape), &fast) in expected.iter().zip(y.row(b)).zip(&out) {
            worst = worst.max((e - tape).abs()).max((e - fast).abs());
        }
        let sum: f32 = alpha.row(b).iter().sum();
        assert!((sum - 1.0).abs() < 1e-5, "alpha row {b} sums to {sum}");
        assert!(ws.alpha().iter().zip(alpha.row(b)).all(|(a, b)| (a - b).abs() < 1e-6));
    }
    assert!(worst <= 1e-5, "MELA differs from explicit parameter blending by {worst}");
}

#[test]
fn equals_explicit_parameter_blending_batch_1_and_64() {
    let net = MelaNet::<f32>::new(&small_config(), &mut seeded_rng(1)).unwrap();
    assert_matches_blend(&net, 1, 10);
    assert_matches_blend(&net, 64, 11);
    let big = MelaNet::<f32>::new(&MultiExpertConfig::paper(48, 4, 12), &mut seeded_rng(2)).unwrap();
    assert_matches_blend(&big, 1, 12);
    assert_matches_blend(&big, 64, 13);
}

#[test]
fn gradients_reach_the_gate_and_every_expert() {
    let net = MelaNet::<f32>::new(&small_config(), &mut seeded_rng(3)).unwrap();
    let x: Tensor<f32> = uniform(8, 10, -1.0, 1.0, &mut seeded_rng(4));
    let mut g = Graph::new();
    let p = g.params(net.params());
    let xv = g.input(x);
    let y = net.forward(&mut g, &p, xv);
    let sq = g.square(y);
    let loss = g.mean(sq);
    g.backward(loss).unwrap();
    for (name, v) in net.param_names().iter().zip(&p) {
        let norm = g.grad(*v).map_or(0.0, Tensor::sum_squares);
        assert!(norm > 0.0, "no gradient reached {name}");
    }
}

/// The whole MELA forward against finite differences in f64, every parameter.
#[test]
fn mela_gradient_check_in_f64() {
    let config = MultiExpertConfig {
        obs_dim: 5,
        gate: MlpConfig {
            sizes: vec![3, 4, 2],
            hidden: Activation::Tanh,
            output: Activation::Identity,
            norm: Default::default(),
        },
        gate_inputs: vec![0, 2, 4],
        expert: MlpConfig {
            sizes: vec![2, 3, 2],
            hidden: Activation::Tanh,
            output: Activation::Tanh,
            norm: Default::default(),
        },
        expert_inputs: vec![vec![0, 1], vec![3, 4]],
    };
    let net = MelaNet::<f32>::new(&config, &mut seeded_rng(5)).unwrap().cast::<f64>();
    let x: Tensor<f64> = uniform(3, 5, -1.0, 1.0, &mut seeded_rng(6));
    crate::ops::gradcheck::check_network(&net, &x);
}

#[test]
fn experts_of_different_shapes_are_rejected_until_augmented() {
    let mut rng = seeded_rng(7);
    let cfg = small_config();
    let gate = BehaviourNet::<f32>::seeded(
        &MultiExpertConfig {
            expert_inputs: vec![vec![0; 4]; 2],
            gate: MlpConfig { sizes: vec![10, 16, 2], ..cfg.gate.clone() },
            ..cfg.clone()
        },
        &mut rng,
    )
    .unwrap();
    let small = Mlp::new(MlpConfig { sizes: vec![4, 8, 3], ..cfg.expert.clone() }, &mut rng).unwrap();
    let large = Mlp::new(MlpConfig { sizes: vec![4, 16, 3], ..cfg.expert.clone() }, &mut rng).unwrap();
    let inputs = vec![vec![0, 1, 2, 3], vec![0, 1, 2, 3]];
    let err = MelaNet::from_parts(10, gate.clone(), vec![small.clone(), large.clone()], inputs.clone()).unwrap_err();
    assert!(err.to_string().contains("augment"), "{err}");
    let spec =
        crate::AugmentSpec { sizes: vec![4, 16, 3], old_inputs: inputs[0].clone(), new_inputs: inputs[0].clone() };
    let grown = small.augment(&spec).unwrap();
    assert!(MelaNet::from_parts(10, gate, vec![grown, large], inputs).is_ok());
}

#[test]
fn bad_configs_name_the_field() {
    let mut cfg = small_config();
    cfg.expert_inputs[1][2] = 10;
    let err = cfg.validate().unwrap_err().to_string();
    assert!(err.contains("expert_inputs[1]") && err.contains("10"), "{err}");
    let mut cfg = small_config();
    cfg.gate.sizes = vec![10, 16, 2];
    let err = cfg.validate().unwrap_err().to_string();
    assert!(err.contains("gate.sizes"), "{err}");
}
