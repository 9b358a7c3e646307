//! Adam (Kingma & Ba), as `torch.optim.Adam`, with optional global
//! gradient-norm clipping as `torch.nn.utils.clip_grad_norm_`.

use serde::{Deserialize, Serialize};

use crate::{NnError, Scalar, Tensor};

/// Adam hyper-parameters; defaults are PyTorch's with SAC's `lr = 3e-4`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdamConfig {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    /// Rescale all gradients together when their global L2 norm exceeds this.
    pub max_grad_norm: Option<f64>,
}

impl Default for AdamConfig {
    fn default() -> Self {
        Self { lr: 3e-4, beta1: 0.9, beta2: 0.999, eps: 1e-8, max_grad_norm: None }
    }
}

impl AdamConfig {
    pub fn validate(&self) -> Result<(), NnError> {
        let bad = |field: &str, value: f64, reason: &str| {
            Err(NnError::Config { field: field.into(), value: value.to_string(), reason: reason.into() })
        };
        if !(self.lr > 0.0 && self.lr.is_finite()) {
            return bad("lr", self.lr, "must be positive and finite");
        }
        for (field, b) in [("beta1", self.beta1), ("beta2", self.beta2)] {
            if !(0.0..1.0).contains(&b) {
                return bad(field, b, "must be in [0, 1)");
            }
        }
        if !(self.eps > 0.0) {
            return bad("eps", self.eps, "must be positive");
        }
        if let Some(c) = self.max_grad_norm
            && !(c > 0.0)
        {
            return bad("max_grad_norm", c, "must be positive");
        }
        Ok(())
    }
}

/// The moments and step count: everything a checkpoint needs to resume exactly.
#[derive(Clone, Debug, PartialEq)]
pub struct AdamState<T = f32> {
    pub step: u64,
    pub m: Vec<Tensor<T>>,
    pub v: Vec<Tensor<T>>,
}

/// Steps over at least this many parameters run on the two lanes of
/// [`crate::join`] when the thread count is above one.
const SPLIT_MIN_LEN: usize = 8192;

/// The most gradients whose norm [`norm_on_two_lanes`] takes (on the stack).
const MAX_LANE_TENSORS: usize = 64;

/// The sum of the gradients' `sum_squares`, the tensors cut into two runs
/// of about equal length whose sums run on the two lanes; the same bits as
/// summing on one thread (each tensor's sum is whole, then all are added
/// in order). `None` where it is not worth a fork or there are too many.
fn norm_on_two_lanes<T: Scalar>(grads: &[Tensor<T>]) -> Option<f64> {
    let n = grads.len();
    let total: usize = grads.iter().map(Tensor::len).sum();
    if !(2..=MAX_LANE_TENSORS).contains(&n) || total < SPLIT_MIN_LEN {
        return None;
    }
    let k = crate::fork::half_of(grads.iter().map(Tensor::len)).0.clamp(1, n - 1);
    let mut sums = [0.0f64; MAX_LANE_TENSORS];
    let (s0, s1) = sums[..n].split_at_mut(k);
    let fill = |s: &mut [f64], g: &[Tensor<T>]| s.iter_mut().zip(g).for_each(|(s, g)| *s = g.sum_squares());
    crate::join(|| fill(s0, &grads[..k]), || fill(s1, &grads[k..]));
    Some(sums[..n].iter().sum::<f64>())
}

/// Adam over a fixed list of parameters (a [`crate::Module`]'s `params()`).
#[derive(Clone, Debug)]
pub struct Adam<T = f32> {
    config: AdamConfig,
    state: AdamState<T>,
}

impl<T: Scalar> Adam<T> {
    /// An optimiser for parameters of these shapes.
    pub fn new(config: AdamConfig, params: &[&Tensor<T>]) -> Result<Self, NnError> {
        config.validate()?;
        let zeros = || params.iter().map(|p| Tensor::zeros(p.rows(), p.cols())).collect();
        Ok(Self { config, state: AdamState { step: 0, m: zeros(), v: zeros() } })
    }

    pub fn config(&self) -> &AdamConfig {
        &self.config
    }

    pub fn state(&self) -> &AdamState<T> {
        &self.state
    }

    /// Restores moments saved from an optimiser over the same parameters.
    pub fn set_state(&mut self, state: AdamState<T>) -> Result<(), NnError> {
        let same = state.m.len() == self.state.m.len()
            && state.v.len() == self.state.v.len()
            && state.m.iter().zip(&self.state.m).all(|(a, b)| a.shape() == b.shape())
            && state.v.iter().zip(&self.state.v).all(|(a, b)| a.shape() == b.shape());
        if !same {
            return Err(NnError::Shape("Adam state does not match the parameters".into()));
        }
        self.state = state;
        Ok(())
    }

    /// One update. Returns the global gradient norm before clipping. A
    /// non-finite gradient is an error and leaves the parameters untouched.
    ///
    /// In a [`crate::Precision::Bf16`] scope (the bf16 SAC update), moments
    /// below f32's smallest normal number are flushed to zero, as the
    /// products' hardware flushes subnormals: a parameter whose gradient
    /// stays 0 (a dead ReLU unit's) decays its first moment by `beta1` a
    /// step into subnormals within about 800 steps, and every operation on
    /// one then takes a microcode assist (a bf16 update measured 1.45x
    /// slower after 1500 updates on one batch). f32 keeps gradual underflow
    /// and its bits.
    pub fn step(&mut self, mut params: Vec<&mut Tensor<T>>, grads: &[Tensor<T>]) -> Result<f64, NnError> {
        if params.len() != grads.len() || params.len() != self.state.m.len() {
            return Err(NnError::Shape(format!(
                "Adam::step: {} params, {} grads, {} moments",
                params.len(),
                grads.len(),
                self.state.m.len()
            )));
        }
        let parallel = crate::threads() > 1;
        let norm = if parallel { norm_on_two_lanes(grads) } else { None };
        let norm = norm.unwrap_or_else(|| grads.iter().map(Tensor::sum_squares).sum::<f64>()).sqrt();
        if !norm.is_finite() {
            let name = grads.iter().position(|g| !g.is_finite()).map_or("?".into(), |i| format!("gradient {i}"));
            return Err(NnError::NonFinite { name });
        }
        let clip = match self.config.max_grad_norm {
            Some(max) if norm > max => max / (norm + 1e-6),
            _ => 1.0,
        };
        for (i, p) in params.iter().enumerate() {
            if p.shape() != grads[i].shape() || p.shape() != self.state.m[i].shape() {
                return Err(NnError::Shape(format!(
                    "Adam::step: param {i} is {:?}, grad {:?}, moment {:?}",
                    p.shape(),
                    grads[i].shape(),
                    self.state.m[i].shape()
                )));
            }
        }
        self.state.step += 1;
        let t = self.state.step as i32;
        let c = &self.config;
        let step_size = T::from_f64(c.lr / (1.0 - c.beta1.powi(t)));
        let bias2_sqrt = T::from_f64((1.0 - c.beta2.powi(t)).sqrt());
        let (b1, b2, eps, clip) = (T::from_f64(c.beta1), T::from_f64(c.beta2), T::from_f64(c.eps), T::from_f64(clip));
        let c = [clip, b1, b2, step_size, bias2_sqrt, eps];
        let flush = crate::precision() == crate::Precision::Bf16;
        let (m, v) = (&mut self.state.m, &mut self.state.v);
        let total: usize = grads.iter().map(Tensor::len).sum();
        if parallel && total >= SPLIT_MIN_LEN {
            // Element-wise, so any cut gives the same bits: the first half
            // of all elements on this lane, the rest on the other (one fork
            // for the whole step, small tensors included).
            let (k, at) = crate::fork::half_of(grads.iter().map(Tensor::len));
            let (p0, p1) = params.split_at_mut(k);
            let ((m0, m1), (v0, v1)) = (m.split_at_mut(k), v.split_at_mut(k));
            let (g0, g1) = grads.split_at(k);
            use crate::fork::split_first;
            let ((pk, p1), (mk, m1), (vk, v1)) = (split_first(p1), split_first(m1), split_first(v1));
            let ((pk, pk1), (gk, gk1)) = (pk.data_mut().split_at_mut(at), g1[0].data().split_at(at));
            let ((mk, mk1), (vk, vk1)) = (mk.data_mut().split_at_mut(at), vk.data_mut().split_at_mut(at));
            let g1 = &g1[1..];
            let first = || {
                for i in 0..k {
                    T::adam_update(p0[i].data_mut(), g0[i].data(), m0[i].data_mut(), v0[i].data_mut(), c, flush);
                }
                T::adam_update(pk, gk, mk, vk, c, flush);
            };
            let second = || {
                T::adam_update(pk1, gk1, mk1, vk1, c, flush);
                for i in 0..p1.len() {
                    T::adam_update(p1[i].data_mut(), g1[i].data(), m1[i].data_mut(), v1[i].data_mut(), c, flush);
                }
            };
            crate::join(first, second);
        } else {
            for (i, p) in params.iter_mut().enumerate() {
                T::adam_update(p.data_mut(), grads[i].data(), m[i].data_mut(), v[i].data_mut(), c, flush);
            }
        }
        Ok(norm)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three steps of Adam on one weight, against the update rule written out.
    #[test]
    fn matches_the_update_rule_step_by_step() {
        let config = AdamConfig { lr: 0.1, ..AdamConfig::default() };
        let mut p = Tensor::<f64>::scalar(1.0);
        let mut adam = Adam::new(config.clone(), &[&p]).unwrap();
        let (mut m, mut v, mut expected) = (0.0f64, 0.0f64, 1.0f64);
        for t in 1..=3 {
            let g = 2.0 * expected - 0.5 * t as f64;
            adam.step(vec![&mut p], &[Tensor::scalar(g)]).unwrap();
            m = 0.9 * m + 0.1 * g;
            v = 0.999 * v + 0.001 * g * g;
            let m_hat = m / (1.0 - 0.9f64.powi(t));
            let v_hat = v / (1.0 - 0.999f64.powi(t));
            expected -= 0.1 * m_hat / (v_hat.sqrt() + 1e-8);
            assert!((p.item() - expected).abs() < 1e-12, "step {t}: {} vs {expected}", p.item());
        }
        assert_eq!(adam.state().step, 3);
    }

    /// A parameter whose gradient stays 0: in a bf16 scope its first moment
    /// becomes exactly 0 once below f32's smallest normal; in f32 it
    /// underflows gradually into subnormals. The rest is the same. Where
    /// bf16 has no hardware (or `MES_BF16_PATH=f32`) the bf16 scope is f32
    /// and keeps f32's subnormals: checked too.
    #[test]
    fn a_bf16_scope_flushes_tiny_moments_and_f32_keeps_them() {
        let run = |precision| {
            crate::with_precision(precision, || {
                let mut p = Tensor::<f32>::scalar(1.0);
                let mut adam = Adam::new(AdamConfig::default(), &[&p]).unwrap();
                adam.step(vec![&mut p], &[Tensor::scalar(1.0)]).unwrap();
                let mut trail = Vec::new();
                for _ in 0..900 {
                    adam.step(vec![&mut p], &[Tensor::scalar(0.0)]).unwrap();
                    trail.push(adam.state().m[0].item());
                }
                (trail, adam.state().v[0].item(), p.item())
            })
        };
        let ((m32, v32, p32), (m16, v16, p16)) = (run(crate::Precision::F32), run(crate::Precision::Bf16));
        // 0.1 * 0.9^900 is about 7e-43: subnormal in f32.
        let last = *m32.last().unwrap();
        assert!(last > 0.0 && last < f32::MIN_POSITIVE, "f32 moment {last:e}");
        if crate::bf16_path() == crate::Bf16Path::F32 {
            assert_eq!((m16, v16, p16), (m32, v32, p32), "bf16 without bf16 products is f32");
            return;
        }
        assert_eq!(*m16.last().unwrap(), 0.0);
        // The same until the f32 moment leaves the normal range.
        for (a, b) in m32.iter().zip(&m16) {
            assert!(if a.abs() >= f32::MIN_POSITIVE { a == b } else { *b == 0.0 }, "{a:e} vs {b:e}");
        }
        assert_eq!(v32, v16);
        // The flushed moment's remaining steps are below one ulp of p.
        assert_eq!(p32, p16);
    }

    #[test]
    fn clipping_scales_all_gradients_to_the_max_norm() {
        let config = AdamConfig { lr: 1.0, max_grad_norm: Some(1.0), ..AdamConfig::default() };
        let (mut a, mut b) = (Tensor::<f64>::scalar(0.0), Tensor::<f64>::scalar(0.0));
        let mut adam = Adam::new(config, &[&a, &b]).unwrap();
        let norm = adam.step(vec![&mut a, &mut b], &[Tensor::scalar(3.0), Tensor::scalar(4.0)]).unwrap();
        assert!((norm - 5.0).abs() < 1e-12);
        // Clipped gradients 0.6 and 0.8: the second moment sees them, not 3 and 4.
        let v = &adam.state().v;
        assert!((v[0].item() - 0.001 * 0.36).abs() < 1e-9 && (v[1].item() - 0.001 * 0.64).abs() < 1e-9);
    }

    #[test]
    fn non_finite_gradient_is_an_error_and_changes_nothing() {
        let mut p = Tensor::<f32>::scalar(1.0);
        let mut adam = Adam::new(AdamConfig::default(), &[&p]).unwrap();
        let err = adam.step(vec![&mut p], &[Tensor::scalar(f32::NAN)]).unwrap_err();
        assert!(matches!(err, NnError::NonFinite { .. }));
        assert_eq!(p.item(), 1.0);
        assert_eq!(adam.state().step, 0);
    }

    #[test]
    fn bad_hyper_parameters_name_the_field() {
        let err = AdamConfig { beta2: 1.0, ..AdamConfig::default() }.validate().unwrap_err().to_string();
        assert!(err.contains("beta2") && err.contains('1'), "{err}");
        assert!(AdamConfig { lr: -1.0, ..AdamConfig::default() }.validate().is_err());
    }
}
