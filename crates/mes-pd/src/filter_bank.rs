//! A Butterworth filter applied to every channel of a vector signal.

use crate::{Biquad, Butterworth};

/// One [`Butterworth`] design run independently on `channels` signals, each
/// section in transposed direct form II (two state values, good rounding).
#[derive(Debug, Clone, PartialEq)]
pub struct FilterBank {
    sections: Vec<Biquad>,
    /// `state[channel * sections + section]`.
    state: Vec<[f64; 2]>,
    channels: usize,
}

impl FilterBank {
    /// A bank at rest (all states zero, as if the input had always been 0).
    pub fn new(filter: &Butterworth, channels: usize) -> Self {
        let sections = filter.sections().to_vec();
        Self { state: vec![[0.0; 2]; channels * sections.len()], sections, channels }
    }

    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Sets every channel to the steady state of a constant input `values[c]`,
    /// so that feeding that constant gives it back with no start-up transient.
    ///
    /// # Panics
    /// If `values.len()` is not [`FilterBank::channels`].
    pub fn reset(&mut self, values: &[f64]) {
        assert_eq!(values.len(), self.channels, "FilterBank::reset: wrong channel count");
        let n = self.sections.len();
        for (c, &v) in values.iter().enumerate() {
            let mut x = v;
            for (s, st) in self.sections.iter().zip(&mut self.state[c * n..(c + 1) * n]) {
                // Solve the section's update for a fixed point with input x.
                let y = s.dc_gain() * x;
                st[1] = s.b[2] * x - s.a[2] * y;
                st[0] = s.b[1] * x - s.a[1] * y + st[1];
                x = y;
            }
        }
    }

    /// Filters one sample of every channel, `input[c]` to `output[c]`. Does
    /// not allocate.
    ///
    /// # Panics
    /// If a slice's length is not [`FilterBank::channels`].
    #[inline]
    pub fn filter(&mut self, input: &[f64], output: &mut [f64]) {
        assert!(
            input.len() == self.channels && output.len() == self.channels,
            "FilterBank::filter: wrong channel count"
        );
        let n = self.sections.len();
        for ((&x0, y_out), states) in input.iter().zip(output.iter_mut()).zip(self.state.chunks_exact_mut(n)) {
            let mut x = x0;
            for (s, st) in self.sections.iter().zip(states) {
                let y = s.b[0] * x + st[0];
                st[0] = s.b[1] * x - s.a[1] * y + st[1];
                st[1] = s.b[2] * x - s.a[2] * y;
                x = y;
            }
            *y_out = x;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::FilterConfig;

    fn design(order: usize, cutoff_hz: f64, fs: f64) -> Butterworth {
        Butterworth::low_pass(FilterConfig { order, cutoff_hz }, fs).unwrap()
    }

    /// Direct form I on the overall transfer function: an independent reference.
    fn reference_filter(b: &[f64], a: &[f64], x: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; x.len()];
        for n in 0..x.len() {
            let mut acc = 0.0;
            for k in 0..b.len() {
                if n >= k {
                    acc += b[k] * x[n - k];
                }
            }
            for k in 1..a.len() {
                if n >= k {
                    acc -= a[k] * y[n - k];
                }
            }
            y[n] = acc;
        }
        y
    }

    #[test]
    fn output_matches_the_transfer_function_per_channel() {
        for order in [1, 2, 3, 4] {
            let f = design(order, 10.0, 400.0);
            let (b, a) = f.transfer_function();
            let mut bank = FilterBank::new(&f, 2);
            let x0: Vec<f64> = (0..200).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
            let x1: Vec<f64> = (0..200).map(|i| (i as f64 * 0.1).sin()).collect();
            let (r0, r1) = (reference_filter(&b, &a, &x0), reference_filter(&b, &a, &x1));
            let mut out = [0.0; 2];
            for i in 0..200 {
                bank.filter(&[x0[i], x1[i]], &mut out);
                assert!((out[0] - r0[i]).abs() < 1e-9 && (out[1] - r1[i]).abs() < 1e-9, "order {order}, sample {i}");
            }
        }
    }

    #[test]
    fn reset_to_a_constant_gives_no_transient() {
        for order in [1, 2, 3, 4, 7] {
            let mut bank = FilterBank::new(&design(order, 10.0, 400.0), 3);
            let c = [0.73, -1.9, 12.5];
            bank.reset(&c);
            let mut out = [0.0; 3];
            for _ in 0..10_000 {
                bank.filter(&c, &mut out);
                for (o, c) in out.iter().zip(&c) {
                    assert!((o - c).abs() <= 1e-12, "order {order}: {o} vs {c}");
                }
            }
        }
    }

    #[test]
    fn a_fresh_bank_rises_from_zero() {
        let mut bank = FilterBank::new(&design(2, 10.0, 400.0), 1);
        let mut out = [0.0];
        bank.filter(&[1.0], &mut out);
        assert!(out[0] > 0.0 && out[0] < 0.01, "first output {}", out[0]);
        for _ in 0..400 {
            bank.filter(&[1.0], &mut out);
        }
        assert!((out[0] - 1.0).abs() < 1e-6, "settled at {}", out[0]);
    }
}
