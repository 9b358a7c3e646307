//! Butterworth low-pass design: the analog prototype's poles, pre-warped and
//! mapped by the bilinear transform, grouped into second-order sections.
//!
//! The result has the transfer function of `scipy.signal.butter(N, fc, fs=fs)`;
//! sections keep high orders well conditioned where one polynomial would not.

use std::f64::consts::PI;

use realfft::num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::PdError;

/// Highest supported order; far above any control use, it bounds the work of a
/// design from a config file.
const MAX_ORDER: usize = 16;

/// What low-pass filter to design.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FilterConfig {
    /// 1 to 16; first order for measured states (section 3.2.1).
    pub order: usize,
    /// -3 dB frequency, Hz, below half the sample rate; e.g. 10 for joint states
    /// sampled at 400 Hz.
    pub cutoff_hz: f64,
}

/// One second-order section `(b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)`;
/// a first-order section has `b2 = a2 = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    pub b: [f64; 3],
    /// `[1, a1, a2]`.
    pub a: [f64; 3],
}

impl Biquad {
    /// Gain at 0 Hz, `sum(b) / sum(a)`.
    pub fn dc_gain(&self) -> f64 {
        self.b.iter().sum::<f64>() / self.a.iter().sum::<f64>()
    }

    /// `H(z)` at `z`.
    fn eval(&self, z: Complex64) -> Complex64 {
        let zi = z.inv();
        let num = self.b[0] + zi * (self.b[1] + zi * self.b[2]);
        let den = self.a[0] + zi * (self.a[1] + zi * self.a[2]);
        num / den
    }
}

/// A digital Butterworth low-pass filter as a cascade of sections, each with
/// unit gain at 0 Hz.
#[derive(Debug, Clone, PartialEq)]
pub struct Butterworth {
    config: FilterConfig,
    sample_rate_hz: f64,
    sections: Vec<Biquad>,
}

impl FilterConfig {
    /// Checks the order and that `0 < cutoff_hz < sample_rate_hz / 2`; `field`
    /// names this config in errors.
    pub fn validate(&self, sample_rate_hz: f64, field: &str) -> Result<(), PdError> {
        if !(1..=MAX_ORDER).contains(&self.order) {
            return Err(PdError::invalid(format!("{field}.order"), self.order, "must lie in 1..=16"));
        }
        if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
            return Err(PdError::invalid("sample_rate_hz", sample_rate_hz, "must be finite and > 0"));
        }
        let fc = self.cutoff_hz;
        if !(fc > 0.0 && fc < sample_rate_hz / 2.0) {
            return Err(PdError::invalid(format!("{field}.cutoff_hz"), fc, "must lie in (0, sample rate / 2)"));
        }
        Ok(())
    }
}

impl Butterworth {
    /// Designs the filter for samples at `sample_rate_hz`.
    pub fn low_pass(config: FilterConfig, sample_rate_hz: f64) -> Result<Self, PdError> {
        config.validate(sample_rate_hz, "filter")?;
        let n = config.order;
        let two_fs = 2.0 * sample_rate_hz;
        // Pre-warping: the bilinear transform maps analog frequency W to digital
        // 2 atan(W / 2fs); choosing W like this puts the -3 dB point exactly at fc.
        let omega_c = two_fs * (PI * config.cutoff_hz / sample_rate_hz).tan();
        let bilinear = |s: Complex64| (two_fs + s) / (two_fs - s);
        let mut sections = Vec::with_capacity(n.div_ceil(2));
        // Poles of the analog prototype lie on the left half of the circle of
        // radius omega_c; k and n-1-k are conjugates, so half of them suffice.
        for k in 0..n / 2 {
            let theta = PI / 2.0 + PI * (2 * k + 1) as f64 / (2 * n) as f64;
            let p = bilinear(Complex64::from_polar(omega_c, theta));
            let a = [1.0, -2.0 * p.re, p.norm_sqr()];
            // Both zeros at z = -1; the gain makes the section's DC gain 1.
            let g = (a[0] + a[1] + a[2]) / 4.0;
            sections.push(Biquad { b: [g, 2.0 * g, g], a });
        }
        if n % 2 == 1 {
            let p = bilinear(Complex64::new(-omega_c, 0.0)).re;
            let g = (1.0 - p) / 2.0;
            sections.push(Biquad { b: [g, g, 0.0], a: [1.0, -p, 0.0] });
        }
        Ok(Self { config, sample_rate_hz, sections })
    }

    pub fn config(&self) -> FilterConfig {
        self.config
    }

    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }

    pub fn sections(&self) -> &[Biquad] {
        &self.sections
    }

    /// The overall transfer function `(b, a)`, each `order + 1` coefficients in
    /// powers of `z^-1` with `a[0] = 1`: the sections multiplied out, as
    /// `scipy.signal.butter` returns them.
    pub fn transfer_function(&self) -> (Vec<f64>, Vec<f64>) {
        let mut b = vec![1.0];
        let mut a = vec![1.0];
        for s in &self.sections {
            b = poly_mul(&b, &s.b);
            a = poly_mul(&a, &s.a);
        }
        // First-order sections pad with zero z^-2 terms.
        b.truncate(self.config.order + 1);
        a.truncate(self.config.order + 1);
        (b, a)
    }

    /// The complex frequency response `H(e^{j 2 pi f / fs})` at `f_hz`.
    pub fn response(&self, f_hz: f64) -> Complex64 {
        let z = Complex64::from_polar(1.0, 2.0 * PI * f_hz / self.sample_rate_hz);
        self.sections.iter().map(|s| s.eval(z)).product()
    }
}

fn poly_mul(p: &[f64], q: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; p.len() + q.len() - 1];
    for (i, pi) in p.iter().enumerate() {
        for (j, qj) in q.iter().enumerate() {
            out[i + j] += pi * qj;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `(order, cutoff Hz, sample rate Hz)` and scipy's `b`, `a`.
    type Case = ((usize, f64, f64), &'static [f64], &'static [f64]);

    // Expected values from scipy 1.17.1 (numpy 2.4.6):
    //
    //     from scipy import signal
    //     for N, fc, fs in [(1, 5, 25), (2, 40, 400), (4, 10, 400), (3, 7, 100)]:
    //         b, a = signal.butter(N, fc, fs=fs)
    //         print(N, fc, fs, b.tolist(), a.tolist())
    //
    // 1 5 25 [0.4208077798377318, 0.4208077798377318] [1.0, -0.15838444032453627]
    // 2 40 400 [0.0674552738890719, 0.1349105477781438, 0.0674552738890719]
    //          [1.0, -1.1429805025399011, 0.41280159809618877]
    // 4 10 400 [3.123897691708262e-05, 0.00012495590766833047, 0.0001874338615024957,
    //           0.00012495590766833047, 3.123897691708262e-05]
    //          [1.0, -3.5897338871121756, 4.851275882519417, -2.9240526561624587, 0.663010484385891]
    // 3 7 100 [0.007167667426644552, 0.021503002279933656, 0.021503002279933656, 0.007167667426644552]
    //         [1.0, -2.1266380572265096, 1.5958185295897487, -0.41183913295008234]
    const SCIPY: [Case; 4] = [
        ((1, 5.0, 25.0), &[0.4208077798377318, 0.4208077798377318], &[1.0, -0.15838444032453627]),
        (
            (2, 40.0, 400.0),
            &[0.0674552738890719, 0.1349105477781438, 0.0674552738890719],
            &[1.0, -1.1429805025399011, 0.41280159809618877],
        ),
        (
            (4, 10.0, 400.0),
            &[
                3.123897691708262e-05,
                0.00012495590766833047,
                0.0001874338615024957,
                0.00012495590766833047,
                3.123897691708262e-05,
            ],
            &[1.0, -3.5897338871121756, 4.851275882519417, -2.9240526561624587, 0.663010484385891],
        ),
        (
            (3, 7.0, 100.0),
            &[0.007167667426644552, 0.021503002279933656, 0.021503002279933656, 0.007167667426644552],
            &[1.0, -2.1266380572265096, 1.5958185295897487, -0.41183913295008234],
        ),
    ];

    fn design(order: usize, cutoff_hz: f64, fs: f64) -> Butterworth {
        Butterworth::low_pass(FilterConfig { order, cutoff_hz }, fs).unwrap()
    }

    fn assert_close(found: &[f64], expected: &[f64], what: &str) {
        assert_eq!(found.len(), expected.len(), "{what}: {found:?}");
        for (f, e) in found.iter().zip(expected) {
            assert!((f - e).abs() <= 1e-9, "{what}: {found:?} vs scipy {expected:?}");
        }
    }

    #[test]
    fn single_section_coefficients_match_scipy() {
        for &((order, fc, fs), b, a) in &SCIPY[..2] {
            let f = design(order, fc, fs);
            assert_eq!(f.sections().len(), 1);
            let s = f.sections()[0];
            assert_close(&s.b[..=order], b, &format!("order {order} b"));
            assert_close(&s.a[..=order], a, &format!("order {order} a"));
        }
    }

    #[test]
    fn transfer_functions_match_scipy() {
        for &((order, fc, fs), b, a) in &SCIPY {
            let (fb, fa) = design(order, fc, fs).transfer_function();
            assert_close(&fb, b, &format!("order {order} b"));
            assert_close(&fa, a, &format!("order {order} a"));
        }
    }

    #[test]
    fn response_is_one_at_dc_and_minus_3_db_at_the_cutoff() {
        for (order, fc, fs) in [(1, 5.0, 25.0), (2, 40.0, 400.0), (4, 10.0, 400.0), (5, 30.0, 400.0), (8, 2.0, 1000.0)]
        {
            let f = design(order, fc, fs);
            assert!((f.response(0.0).norm() - 1.0).abs() < 1e-12, "order {order}");
            let at_fc = 20.0 * f.response(fc).norm().log10();
            assert!((at_fc + 10.0 * 2f64.log10()).abs() < 1e-9, "order {order}: {at_fc} dB at fc");
            // Butterworth magnitude |H|^2 = 1 / (1 + (W / Wc)^(2N)) in pre-warped frequency.
            let f2 = 2.0 * fc;
            let ratio = (PI * f2 / fs).tan() / (PI * fc / fs).tan();
            let expected = 1.0 / (1.0 + ratio.powi(2 * order as i32)).sqrt();
            assert!((f.response(f2).norm() - expected).abs() < 1e-9, "order {order} at 2 fc");
            for s in f.sections() {
                assert!((s.dc_gain() - 1.0).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn bad_designs_are_errors() {
        let bad = |order, cutoff_hz, fs| Butterworth::low_pass(FilterConfig { order, cutoff_hz }, fs).unwrap_err();
        assert!(bad(0, 5.0, 100.0).to_string().contains("order"));
        assert!(bad(17, 5.0, 100.0).to_string().contains("order"));
        assert!(bad(2, 50.0, 100.0).to_string().contains("cutoff_hz"));
        assert!(bad(2, -1.0, 100.0).to_string().contains("-1"));
        assert!(bad(2, 5.0, 0.0).to_string().contains("sample_rate_hz"));
    }
}
