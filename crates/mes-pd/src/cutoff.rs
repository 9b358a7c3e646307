//! A filter cutoff from a recording of the idle system (section 3.2.1): where
//! its spectrum stops standing out of the sensor's noise floor.

use std::f64::consts::PI;

use realfft::RealFftPlanner;
use realfft::num_complex::Complex64;

use crate::PdError;

/// How [`propose_cutoff`] reads the spectrum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CutoffConfig {
    /// Welch segment length, samples, >= 16 and even; the frequency resolution
    /// is `sample_rate / segment_len`, e.g. 4096 at 400 Hz gives 0.1 Hz.
    pub segment_len: usize,
    /// How many times the noise floor a bin's power must exceed to count as
    /// signal, > 1; typically 100 (20 dB).
    pub snr: f64,
    /// Cutoff = `margin` x the signal's edge, >= 1; typically 2, where a
    /// first-order filter passes the edge with about -1 dB.
    pub margin: f64,
}

impl Default for CutoffConfig {
    fn default() -> Self {
        Self { segment_len: 4096, snr: 100.0, margin: 2.0 }
    }
}

/// What [`propose_cutoff`] found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CutoffEstimate {
    /// The proposed -3 dB frequency, Hz.
    pub cutoff_hz: f64,
    /// The highest frequency below `sample_rate / 4` whose power exceeds
    /// `snr` x the noise floor, Hz; 0 when none does.
    pub signal_edge_hz: f64,
    /// The median power spectral density over `[sample_rate / 4, sample_rate / 2]`,
    /// unit^2/Hz.
    pub noise_floor: f64,
    /// Frequency spacing of the spectrum, Hz.
    pub resolution_hz: f64,
}

/// One-sided power spectral density of `samples` by Welch's method, unit^2/Hz:
/// segments of `segment_len` with half overlap, each with its mean removed and
/// a 4-term Blackman-Harris window, whose -92 dB side lobes keep a strong slow
/// signal from leaking into the band where the noise floor is measured.
/// Entry `k` is at `k * sample_rate_hz / segment_len`.
pub fn welch_psd(samples: &[f64], sample_rate_hz: f64, segment_len: usize) -> Result<Vec<f64>, PdError> {
    if segment_len < 16 || !segment_len.is_multiple_of(2) {
        return Err(PdError::invalid("segment_len", segment_len, "must be even and >= 16"));
    }
    if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
        return Err(PdError::invalid("sample_rate_hz", sample_rate_hz, "must be finite and > 0"));
    }
    if samples.len() < segment_len {
        return Err(PdError::Length {
            what: "idle samples (at least one segment)",
            expected: segment_len,
            found: samples.len(),
        });
    }
    let window: Vec<f64> = (0..segment_len).map(|i| blackman_harris(i, segment_len)).collect();
    let window_power: f64 = window.iter().map(|w| w * w).sum();
    let fft = RealFftPlanner::<f64>::new().plan_fft_forward(segment_len);
    let mut input = fft.make_input_vec();
    let mut spectrum: Vec<Complex64> = fft.make_output_vec();
    let mut psd = vec![0.0; segment_len / 2 + 1];
    let hop = segment_len / 2;
    let segments = (samples.len() - segment_len) / hop + 1;
    for seg in 0..segments {
        let chunk = &samples[seg * hop..seg * hop + segment_len];
        let mean = chunk.iter().sum::<f64>() / segment_len as f64;
        for ((x, &s), &w) in input.iter_mut().zip(chunk).zip(&window) {
            *x = (s - mean) * w;
        }
        fft.process(&mut input, &mut spectrum).map_err(|_| PdError::Length {
            what: "FFT buffers",
            expected: segment_len,
            found: input.len(),
        })?;
        for (p, c) in psd.iter_mut().zip(&spectrum) {
            *p += c.norm_sqr();
        }
    }
    let scale = 1.0 / (sample_rate_hz * window_power * segments as f64);
    let last = psd.len() - 1;
    for (k, p) in psd.iter_mut().enumerate() {
        // One-sided: the negative frequencies' power folds onto the positive ones.
        *p *= if k == 0 || k == last { scale } else { 2.0 * scale };
    }
    Ok(psd)
}

fn blackman_harris(i: usize, n: usize) -> f64 {
    // Periodic form (denominator n), the right one for spectral analysis.
    let x = 2.0 * PI * i as f64 / n as f64;
    0.35875 - 0.48829 * x.cos() + 0.14128 * (2.0 * x).cos() - 0.01168 * (3.0 * x).cos()
}

/// Proposes a low-pass cutoff for a signal from `samples` of it recorded on the
/// idle system at `sample_rate_hz`.
///
/// The rule: an idle robot moves slowly, so the upper half of the band,
/// `[fs/4, fs/2]`, holds only sensor noise, assumed white; its median PSD is the
/// noise floor. The signal's edge is the highest frequency below `fs/4` whose
/// PSD exceeds `snr` x that floor (at least one resolution step). The proposed
/// cutoff is `margin` x the edge, at most `fs/4`: above the signal, below the
/// band that is noise only.
pub fn propose_cutoff(samples: &[f64], sample_rate_hz: f64, config: &CutoffConfig) -> Result<CutoffEstimate, PdError> {
    if !(config.snr.is_finite() && config.snr > 1.0) {
        return Err(PdError::invalid("snr", config.snr, "must be finite and > 1"));
    }
    if !(config.margin.is_finite() && config.margin >= 1.0) {
        return Err(PdError::invalid("margin", config.margin, "must be finite and >= 1"));
    }
    let psd = welch_psd(samples, sample_rate_hz, config.segment_len)?;
    let resolution_hz = sample_rate_hz / config.segment_len as f64;
    let quarter = config.segment_len / 4;
    let mut noise: Vec<f64> = psd[quarter..].to_vec();
    noise.sort_by(f64::total_cmp);
    let noise_floor = noise[noise.len() / 2];
    let edge_bin = psd[..quarter].iter().rposition(|&p| p > config.snr * noise_floor).unwrap_or(0);
    let signal_edge_hz = edge_bin as f64 * resolution_hz;
    let cutoff_hz = (config.margin * signal_edge_hz.max(resolution_hz)).min(sample_rate_hz / 4.0);
    Ok(CutoffEstimate { cutoff_hz, signal_edge_hz, noise_floor, resolution_hz })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Butterworth, FilterBank, FilterConfig};
    use rand::{RngExt, SeedableRng};

    const FS: f64 = 400.0;

    /// 40 s of uniform white noise in `+-amplitude` (variance amplitude^2 / 3).
    fn white_noise(amplitude: f64, seed: u64) -> Vec<f64> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        (0..16_000).map(|_| rng.random_range(-amplitude..amplitude)).collect()
    }

    fn sine(f_hz: f64, amplitude: f64, n: usize) -> Vec<f64> {
        (0..n).map(|i| amplitude * (2.0 * PI * f_hz * i as f64 / FS).sin()).collect()
    }

    fn variance(x: &[f64]) -> f64 {
        let m = x.iter().sum::<f64>() / x.len() as f64;
        x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / x.len() as f64
    }

    #[test]
    fn psd_of_white_noise_integrates_to_its_variance() {
        let noise = white_noise(0.1, 1);
        let psd = welch_psd(&noise, FS, 1024).unwrap();
        let power: f64 = psd.iter().sum::<f64>() * FS / 1024.0;
        let expected = 0.1f64.powi(2) / 3.0;
        assert!((power / expected - 1.0).abs() < 0.05, "{power} vs {expected}");
        let flat = psd[10] / (expected / (FS / 2.0));
        assert!(flat > 0.3 && flat < 3.0, "a white spectrum is flat: {flat}");
    }

    #[test]
    fn cutoff_lies_between_a_slow_signal_and_the_noise() {
        for f_signal in [1.0, 5.0] {
            let noise = white_noise(0.1, 7);
            let signal = sine(f_signal, 0.5, noise.len());
            let idle: Vec<f64> = signal.iter().zip(&noise).map(|(s, n)| s + n).collect();
            let est = propose_cutoff(&idle, FS, &CutoffConfig::default()).unwrap();
            assert!(
                est.cutoff_hz > f_signal && est.cutoff_hz <= 5.0 * f_signal,
                "signal {f_signal} Hz: cutoff {} Hz ({est:?})",
                est.cutoff_hz
            );
            assert!(est.signal_edge_hz >= f_signal && est.signal_edge_hz < f_signal + 0.5, "{est:?}");
            let floor = 0.1f64.powi(2) / 3.0 / (FS / 2.0);
            assert!(est.noise_floor > 0.5 * floor && est.noise_floor < 2.0 * floor, "{est:?}");
            // The proposed first-order filter keeps the signal and removes most noise.
            let filter = Butterworth::low_pass(FilterConfig { order: 1, cutoff_hz: est.cutoff_hz }, FS).unwrap();
            assert!(filter.response(f_signal).norm() > 0.85);
            let mut bank = FilterBank::new(&filter, 1);
            let filtered: Vec<f64> = noise
                .iter()
                .map(|&n| {
                    let mut y = [0.0];
                    bank.filter(&[n], &mut y);
                    y[0]
                })
                .collect();
            let kept = variance(&filtered) / variance(&noise);
            assert!(kept < 0.1, "noise power kept: {kept}");
        }
    }

    #[test]
    fn pure_noise_gets_the_lowest_cutoff() {
        let est = propose_cutoff(&white_noise(0.1, 3), FS, &CutoffConfig::default()).unwrap();
        assert_eq!(est.signal_edge_hz, 0.0);
        assert_eq!(est.cutoff_hz, 2.0 * est.resolution_hz);
    }

    #[test]
    fn bad_inputs_are_errors() {
        let short = vec![0.0; 100];
        assert!(matches!(propose_cutoff(&short, FS, &CutoffConfig::default()), Err(PdError::Length { .. })));
        let samples = white_noise(0.1, 3);
        let bad = CutoffConfig { snr: 0.5, ..CutoffConfig::default() };
        assert!(propose_cutoff(&samples, FS, &bad).unwrap_err().to_string().contains("snr"));
        let bad = CutoffConfig { segment_len: 15, ..CutoffConfig::default() };
        assert!(propose_cutoff(&samples, FS, &bad).unwrap_err().to_string().contains("segment_len"));
        assert!(welch_psd(&samples, f64::NAN, 1024).is_err());
    }
}
