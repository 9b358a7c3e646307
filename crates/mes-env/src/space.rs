//! Box spaces: per-dimension lower and upper bounds.

use rand::{Rng, RngExt};

use crate::EnvError;

/// `{x in R^n : low <= x <= high}`; bounds may be infinite.
#[derive(Clone, Debug, PartialEq)]
pub struct BoxSpace {
    low: Vec<f32>,
    high: Vec<f32>,
}

impl BoxSpace {
    /// Fails when the lengths differ, a bound is NaN or `low > high`.
    pub fn new(low: Vec<f32>, high: Vec<f32>) -> Result<Self, EnvError> {
        if low.len() != high.len() {
            return Err(EnvError::Space(format!("{} low bounds, {} high bounds", low.len(), high.len())));
        }
        if let Some(i) = (0..low.len()).find(|&i| low[i].is_nan() || high[i].is_nan() || low[i] > high[i]) {
            return Err(EnvError::Space(format!("dimension {i}: low {} > high {}", low[i], high[i])));
        }
        Ok(Self { low, high })
    }

    /// `n` dimensions, each in `[low, high]`.
    pub fn uniform(n: usize, low: f32, high: f32) -> Result<Self, EnvError> {
        Self::new(vec![low; n], vec![high; n])
    }

    /// Number of dimensions.
    pub fn dim(&self) -> usize {
        self.low.len()
    }

    /// Lower bounds.
    pub fn low(&self) -> &[f32] {
        &self.low
    }

    /// Upper bounds.
    pub fn high(&self) -> &[f32] {
        &self.high
    }

    /// Whether `x` has the right length and lies within the bounds.
    pub fn contains(&self, x: &[f32]) -> bool {
        x.len() == self.dim() && x.iter().zip(&self.low).zip(&self.high).all(|((v, l), h)| l <= v && v <= h)
    }
}

impl BoxSpace {
    /// The dimensions `columns`, in that order; fails on an index out of range.
    pub fn select(&self, columns: &[usize]) -> Result<Self, EnvError> {
        if let Some(&c) = columns.iter().find(|&&c| c >= self.dim()) {
            return Err(EnvError::Space(format!("column {c} out of range for a {}-dimensional space", self.dim())));
        }
        Ok(Self {
            low: columns.iter().map(|&c| self.low[c]).collect(),
            high: columns.iter().map(|&c| self.high[c]).collect(),
        })
    }

    /// `self`'s dimensions followed by `other`'s.
    pub fn concat(&self, other: &BoxSpace) -> Self {
        Self { low: [&self.low[..], &other.low].concat(), high: [&self.high[..], &other.high].concat() }
    }

    /// A point drawn uniformly from the box.
    ///
    /// Infinite bounds have no uniform law; such a dimension is drawn from
    /// U(-1, 1) when both bounds are infinite, and within 1 of the finite
    /// bound otherwise (gymnasium uses normal and exponential laws there;
    /// this crate only needs a point inside).
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Vec<f32> {
        let mut out = Vec::with_capacity(self.dim());
        for (&low, &high) in self.low.iter().zip(&self.high) {
            let u: f64 = rng.random();
            let (a, b) = match (low.is_finite(), high.is_finite()) {
                (true, true) => (f64::from(low), f64::from(high)),
                (true, false) => (f64::from(low), f64::from(low) + 1.0),
                (false, true) => (f64::from(high) - 1.0, f64::from(high)),
                (false, false) => (-1.0, 1.0),
            };
            // In f64 so that `b - a` cannot overflow; the clamp undoes the
            // rounding to f32 that could step just outside the box.
            out.push(((a + (b - a) * u) as f32).clamp(low, high));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;

    #[test]
    fn new_rejects_malformed_bounds() {
        assert!(matches!(BoxSpace::new(vec![0.0], vec![1.0, 2.0]), Err(EnvError::Space(_))));
        assert!(matches!(BoxSpace::new(vec![1.0], vec![0.0]), Err(EnvError::Space(m)) if m.contains("dimension 0")));
        assert!(matches!(BoxSpace::new(vec![f32::NAN], vec![0.0]), Err(EnvError::Space(_))));
    }

    #[test]
    fn contains_checks_length_and_bounds() {
        let s = BoxSpace::new(vec![-1.0, 0.0], vec![1.0, 0.0]).unwrap();
        assert!(s.contains(&[1.0, 0.0]));
        assert!(!s.contains(&[1.5, 0.0]));
        assert!(!s.contains(&[0.0]));
        assert!(!s.contains(&[f32::NAN, 0.0]));
    }

    #[test]
    fn select_and_concat_cut_and_join_bounds() {
        let s = BoxSpace::new(vec![-1.0, -2.0, -3.0], vec![1.0, 2.0, 3.0]).unwrap();
        let cut = s.select(&[2, 0]).unwrap();
        assert_eq!((cut.low(), cut.high()), (&[-3.0, -1.0][..], &[3.0, 1.0][..]));
        assert!(matches!(s.select(&[3]), Err(EnvError::Space(m)) if m.contains("column 3")));
        let joined = cut.concat(&BoxSpace::uniform(1, 0.0, 5.0).unwrap());
        assert_eq!(joined.high(), [3.0, 1.0, 5.0]);
    }

    #[test]
    fn samples_lie_inside_even_with_infinite_or_huge_bounds() {
        let s = BoxSpace::new(
            vec![-2.0, f32::NEG_INFINITY, 3.0, f32::NEG_INFINITY, -f32::MAX, 4.0],
            vec![2.0, f32::INFINITY, f32::INFINITY, -5.0, f32::MAX, 4.0],
        )
        .unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let samples: Vec<_> = (0..500).map(|_| s.sample(&mut rng)).collect();
        assert!(samples.iter().all(|x| s.contains(x) && x.iter().all(|v| v.is_finite())));
        // Uniform on [-2, 2]: both halves get hit.
        assert!(samples.iter().any(|x| x[0] < -1.0) && samples.iter().any(|x| x[0] > 1.0));
    }
}
