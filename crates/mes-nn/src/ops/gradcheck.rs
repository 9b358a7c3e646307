//! Every op against central finite differences, in f64.
//!
//! Each check builds `loss = sum(op(inputs) * R)` with a fixed random `R`
//! (so every output element carries a distinct weight and a wrong index or
//! factor shows), and compares the tape's gradient with
//! `(loss(x + h) - loss(x - h)) / 2h` for every input element.

use crate::Tensor;
use crate::graph::{Graph, Var};
use crate::init::{seeded_rng, uniform};

const H: f64 = 1e-6;
const TOL: f64 = 1e-6;

fn loss_of(inputs: &[Tensor<f64>], f: &dyn Fn(&mut Graph<'_, f64>, &[Var]) -> Var, r: &Tensor<f64>) -> f64 {
    let mut g = Graph::new();
    let vars: Vec<Var> = inputs.iter().map(|t| g.input(t.clone())).collect();
    let out = f(&mut g, &vars);
    g.value(out).data().iter().zip(r.data()).map(|(a, b)| a * b).sum()
}

/// Checks `f`'s gradient with respect to every element of every input.
pub(crate) fn check(name: &str, inputs: Vec<Tensor<f64>>, f: &dyn Fn(&mut Graph<'_, f64>, &[Var]) -> Var) {
    let mut rng = seeded_rng(99);
    let (grads, r) = {
        let mut g = Graph::new();
        let vars = g.params(inputs.iter());
        let out = f(&mut g, &vars);
        let (rows, cols) = g.value(out).shape();
        let r: Tensor<f64> = uniform(rows, cols, -1.0, 1.0, &mut rng);
        let rv = g.input(r.clone());
        let weighted = g.mul(out, rv);
        let loss = g.sum(weighted);
        g.backward(loss).expect("scalar loss");
        (g.take_grads(&vars), r)
    };
    let mut worst = 0.0f64;
    for (i, input) in inputs.iter().enumerate() {
        for j in 0..input.len() {
            let mut plus = inputs.clone();
            plus[i].data_mut()[j] += H;
            let mut minus = inputs.clone();
            minus[i].data_mut()[j] -= H;
            let numeric = (loss_of(&plus, f, &r) - loss_of(&minus, f, &r)) / (2.0 * H);
            let analytic = grads[i].data()[j];
            let err = (numeric - analytic).abs() / numeric.abs().max(analytic.abs()).max(1.0);
            worst = worst.max(err);
            assert!(
                err < TOL,
                "{name}: d/d input{i}[{j}]: analytic {analytic:.9}, numeric {numeric:.9} (rel err {err:.2e})"
            );
        }
    }
    assert!(grads.iter().any(|g| g.data().iter().any(|&x| x != 0.0)), "{name}: all gradients are zero");
    eprintln!("{name}: max relative error {worst:.2e}");
}

/// Checks the gradient of a whole network's forward with respect to every
/// parameter, on input `x`, in f64 (MELA, MoE and their blends).
pub(crate) fn check_network<N: crate::Network<f64> + crate::Module<f64> + Clone>(net: &N, x: &Tensor<f64>) {
    let weights = |rows: usize, cols: usize| Tensor::from_fn(rows, cols, |a, b| ((a * cols + b) as f64 + 1.0).sin());
    let loss_of = |net: &N| {
        let mut g = Graph::new();
        let p = g.constants(net.params());
        let xv = g.constant(x);
        let y = net.forward(&mut g, &p, xv);
        let (rows, cols) = g.value(y).shape();
        g.value(y).data().iter().zip(weights(rows, cols).data()).map(|(v, w)| v * w).sum::<f64>()
    };
    let mut g = Graph::new();
    let p = g.params(net.params());
    let xv = g.constant(x);
    let y = net.forward(&mut g, &p, xv);
    let (rows, cols) = g.value(y).shape();
    let r = g.input(weights(rows, cols));
    let weighted = g.mul(y, r);
    let loss = g.sum(weighted);
    g.backward(loss).unwrap();
    let grads = g.take_grads(&p);
    for (k, grad) in grads.iter().enumerate() {
        for j in 0..grad.len() {
            let mut plus = net.clone();
            plus.params_mut()[k].data_mut()[j] += H;
            let mut minus = net.clone();
            minus.params_mut()[k].data_mut()[j] -= H;
            let numeric = (loss_of(&plus) - loss_of(&minus)) / (2.0 * H);
            let analytic = grad.data()[j];
            let err = (numeric - analytic).abs() / numeric.abs().max(analytic.abs()).max(1.0);
            assert!(err < TOL, "{}[{j}]: analytic {analytic}, numeric {numeric}", net.param_names()[k]);
        }
    }
}

fn rand(rows: usize, cols: usize, lo: f64, hi: f64, seed: u64) -> Tensor<f64> {
    uniform(rows, cols, lo, hi, &mut seeded_rng(seed))
}

/// Values in `[-1, -0.1] U [0.1, 1]`: away from the kinks of relu, min and clamp.
fn away_from_zero(rows: usize, cols: usize, seed: u64) -> Tensor<f64> {
    let signs = rand(rows, cols, -1.0, 1.0, seed + 1000);
    let mags = rand(rows, cols, 0.1, 1.0, seed);
    Tensor::from_fn(rows, cols, |r, c| mags.get(r, c) * signs.get(r, c).signum())
}

#[test]
fn matmul() {
    check("matmul", vec![rand(3, 4, -1.0, 1.0, 1), rand(4, 5, -1.0, 1.0, 2)], &|g, v| g.matmul(v[0], v[1]));
}

#[test]
fn linear() {
    let ins = vec![rand(3, 4, -1.0, 1.0, 40), rand(4, 5, -1.0, 1.0, 41), rand(1, 5, -1.0, 1.0, 42)];
    check("linear", ins, &|g, v| g.linear(v[0], v[1], v[2]));
}

#[test]
fn linear_relu() {
    let x = away_from_zero(4, 3, 35);
    check("linear_relu", vec![x, rand(3, 5, -1.0, 1.0, 36), rand(1, 5, -0.2, 0.2, 37)], &|g, v| {
        g.linear_relu(v[0], v[1], v[2])
    });
}

#[test]
fn add_sub_mul_same_shape_and_broadcast() {
    let shapes = [((3, 4), (3, 4)), ((3, 4), (1, 4)), ((3, 4), (3, 1)), ((3, 1), (1, 1)), ((1, 4), (3, 4))];
    for (k, (sa, sb)) in shapes.into_iter().enumerate() {
        let k = k as u64;
        let ins = || vec![rand(sa.0, sa.1, -1.0, 1.0, 10 + k), rand(sb.0, sb.1, -1.0, 1.0, 20 + k)];
        check(&format!("add {sa:?}+{sb:?}"), ins(), &|g, v| g.add(v[0], v[1]));
        check(&format!("sub {sa:?}-{sb:?}"), ins(), &|g, v| g.sub(v[0], v[1]));
        check(&format!("mul {sa:?}*{sb:?}"), ins(), &|g, v| g.mul(v[0], v[1]));
    }
}

#[test]
fn scale_neg_add_scalar() {
    check("scale", vec![rand(2, 3, -1.0, 1.0, 3)], &|g, v| g.scale(v[0], -2.5));
    check("neg", vec![rand(2, 3, -1.0, 1.0, 4)], &|g, v| g.neg(v[0]));
    check("add_scalar", vec![rand(2, 3, -1.0, 1.0, 5)], &|g, v| g.add_scalar(v[0], 0.7));
}

#[test]
fn activations() {
    check("relu", vec![away_from_zero(3, 4, 6)], &|g, v| g.relu(v[0]));
    check("tanh", vec![rand(3, 4, -2.0, 2.0, 7)], &|g, v| g.tanh(v[0]));
    check("softplus", vec![rand(3, 4, -30.0, 30.0, 8)], &|g, v| g.softplus(v[0]));
    check(
        "clamp",
        vec![rand(3, 4, -3.0, 3.0, 9).map(|x| if (x.abs() - 1.0).abs() < 0.05 { x * 1.2 } else { x })],
        &|g, v| g.clamp(v[0], -1.0, 1.0),
    );
}

/// Both outputs of the fused squash (f64: the exact formulas), with `u`
/// large enough that `log(1 - tanh^2)` is far from its small-`u` form.
#[test]
fn squash() {
    check("squash tanh", vec![rand(3, 4, -3.0, 3.0, 31)], &|g, v| g.squash(v[0]).0);
    check("squash log_det", vec![rand(3, 4, -3.0, 3.0, 32)], &|g, v| g.squash(v[0]).1);
    check("squash both", vec![rand(3, 4, -3.0, 3.0, 33)], &|g, v| {
        let (a, ld) = g.squash(v[0]);
        let s = g.sum_rows(a);
        g.add(s, ld)
    });
    check("squash_tanh", vec![rand(3, 4, -3.0, 3.0, 34)], &|g, v| g.squash_tanh(v[0]));
}

#[test]
fn exp_log_square() {
    check("exp", vec![rand(3, 4, -2.0, 2.0, 11)], &|g, v| g.exp(v[0]));
    check("log", vec![rand(3, 4, 0.2, 3.0, 12)], &|g, v| g.log(v[0]));
    check("square", vec![rand(3, 4, -2.0, 2.0, 13)], &|g, v| g.square(v[0]));
    check("sqrt", vec![rand(3, 4, 0.2, 3.0, 14)], &|g, v| g.sqrt(v[0]));
}

#[test]
fn softmax_and_log_softmax() {
    check("softmax", vec![rand(3, 5, -3.0, 3.0, 14)], &|g, v| g.softmax(v[0]));
    check("log_softmax", vec![rand(3, 5, -3.0, 3.0, 15)], &|g, v| g.log_softmax(v[0]));
    check("cross_entropy", vec![rand(4, 3, -3.0, 3.0, 16), rand(4, 3, 0.0, 1.0, 17)], &|g, v| {
        g.cross_entropy(v[0], v[1])
    });
}

#[test]
fn reductions() {
    check("sum", vec![rand(3, 4, -1.0, 1.0, 16)], &|g, v| g.sum(v[0]));
    check("mean", vec![rand(3, 4, -1.0, 1.0, 17)], &|g, v| g.mean(v[0]));
    check("sum_rows", vec![rand(3, 4, -1.0, 1.0, 18)], &|g, v| g.sum_rows(v[0]));
    check("mean_rows", vec![rand(3, 4, -1.0, 1.0, 19)], &|g, v| g.mean_rows(v[0]));
}

/// Every input of the row-wise layer norm, a row of near-equal values
/// (small variance, where the `eps` matters) among them.
#[test]
fn layer_norm() {
    let mut x = rand(4, 6, -2.0, 2.0, 40);
    for c in 0..6 {
        x.data_mut()[18 + c] = 0.5 + 1e-3 * c as f64;
    }
    let ins = vec![x, rand(1, 6, 0.5, 1.5, 41), rand(1, 6, -0.5, 0.5, 42)];
    check("layer_norm", ins, &|g, v| g.layer_norm(v[0], v[1], v[2]));
    check("linear -> layer_norm -> relu", vec![rand(3, 4, -1.0, 1.0, 43), rand(4, 5, -1.0, 1.0, 44)], &|g, v| {
        let z = g.matmul(v[0], v[1]);
        let (gain, offset) = (g.input(Tensor::full(1, 5, 1.2)), g.input(Tensor::full(1, 5, 0.1)));
        let n = g.layer_norm(z, gain, offset);
        g.tanh(n)
    });
}

/// Batch renormalisation in its three forms: batch statistics (the warm-up,
/// plain batch norm), the renorm correction (with running statistics that
/// clamp `r` and `d` at their bounds, where they are constants as the
/// backward takes them) and evaluation mode (running statistics).
#[test]
fn batch_renorm() {
    use crate::ops::batch_renorm::Running;
    let ins = || vec![rand(5, 4, -2.0, 2.0, 45), rand(1, 4, 0.5, 1.5, 46), rand(1, 4, -0.5, 0.5, 47)];
    let (mean, var) = ([0.1, -0.2, 0.3, 0.0], [0.5, 2.0, 1.0, 0.8]);
    let near = Running { mean: &mean, var: &var };
    check("batch_renorm_train", ins(), &|g, v| g.batch_renorm_train(v[0], v[1], v[2], near, false));
    // sigma 100 x the batch's and means 1000 sigma away: r = 1/3, d = +-5.
    let (far_mean, far_var) = ([-1e3, 1e3, -1e3, 1e3], [1e4, 1e4, 1e4, 1e4]);
    let far = Running { mean: &far_mean, var: &far_var };
    check("batch_renorm_train corrected", ins(), &|g, v| g.batch_renorm_train(v[0], v[1], v[2], far, true));
    check("batch_renorm_eval", ins(), &|g, v| g.batch_renorm_eval(v[0], v[1], v[2], near));
    check("linear -> batch_renorm -> relu", vec![rand(6, 3, -1.0, 1.0, 48), rand(3, 4, -1.0, 1.0, 49)], &|g, v| {
        let z = g.matmul(v[0], v[1]);
        let (gain, offset) = (g.input(Tensor::full(1, 4, 1.2)), g.input(Tensor::full(1, 4, 0.1)));
        let n = g.batch_renorm_train(z, gain, offset, near, false);
        g.tanh(n)
    });
}

#[test]
fn minimum() {
    check("minimum", vec![away_from_zero(3, 4, 20), away_from_zero(3, 4, 21)], &|g, v| g.minimum(v[0], v[1]));
}

#[test]
fn columns() {
    let ins = || vec![rand(3, 2, -1.0, 1.0, 22), rand(3, 3, -1.0, 1.0, 23)];
    check("concat", ins(), &|g, v| g.concat(&[v[0], v[1], v[0]]));
    check("slice_cols", vec![rand(3, 6, -1.0, 1.0, 24)], &|g, v| g.slice_cols(v[0], 1, 4));
    check("gather_cols with repeats", vec![rand(3, 6, -1.0, 1.0, 25)], &|g, v| g.gather_cols(v[0], &[5, 0, 2, 0]));
}

#[test]
fn mix() {
    let ins =
        vec![rand(4, 3, 0.0, 1.0, 26), rand(4, 5, -1.0, 1.0, 27), rand(4, 5, -1.0, 1.0, 28), rand(4, 5, -1.0, 1.0, 29)];
    check("mix", ins, &|g, v| g.mix(v[0], &v[1..]));
}

#[test]
fn composite_mlp_like_chain() {
    let ins = vec![rand(4, 3, -1.0, 1.0, 30), rand(3, 5, -1.0, 1.0, 31), rand(1, 5, -1.0, 1.0, 32)];
    check("tanh(x W + b) -> log_softmax -> mean_rows", ins, &|g, v| {
        let xw = g.matmul(v[0], v[1]);
        let z = g.add(xw, v[2]);
        let h = g.tanh(z);
        let l = g.log_softmax(h);
        g.mean_rows(l)
    });
}

#[test]
fn reused_node_accumulates_gradient() {
    check("x * x + x", vec![rand(2, 3, -1.0, 1.0, 33)], &|g, v| {
        let sq = g.mul(v[0], v[0]);
        g.add(sq, v[0])
    });
}
