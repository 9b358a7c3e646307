//! Reward kernels: the Gaussian radial basis function of eq. 11 and 0/1 indicators.

/// The reward `C` an RBF term gives at the edge of its tolerance (section 3.2.3: `C ≐ 0.001`).
pub const DEFAULT_BOUNDARY_REWARD: f64 = 1e-3;

/// The RBF width `kappa = -ln(C) / delta_max^2` (section 3.2.3), so that a residual of
/// norm `delta_max` earns the reward `C`.
///
/// - `delta_max`: tolerance on the residual's norm, in the unit of the quantity
///   (m, rad, m/s, ...); must be > 0, e.g. 0.2 m for a body height.
/// - `boundary_reward`: `C`, the reward at the tolerance, in (0, 1); typically
///   [`DEFAULT_BOUNDARY_REWARD`].
///
/// ```
/// let kappa = mes_reward::kappa_from_tolerance(0.2, 1e-3);
/// assert!((mes_reward::rbf(1.0, 1.2, kappa) - 1e-3).abs() < 1e-12);
/// ```
pub fn kappa_from_tolerance(delta_max: f64, boundary_reward: f64) -> f64 {
    -boundary_reward.ln() / (delta_max * delta_max)
}

/// Eq. 11 on a squared residual norm: `exp(-kappa * squared_norm)`.
///
/// The result lies in (0, 1] for every finite input: far past the tolerance
/// `exp` underflows to 0, which is clamped to the smallest normal f64 so a term
/// keeps eq. 11's codomain. NaN goes through unchanged, so a broken state stays
/// visible in the logs.
#[inline]
pub fn rbf_of_squared_norm(squared_norm: f64, kappa: f64) -> f64 {
    let r = (-kappa * squared_norm).exp();
    if r < f64::MIN_POSITIVE { f64::MIN_POSITIVE } else { r }
}

/// Eq. 11 for a scalar: `exp(-kappa (x_d - x)^2)`.
#[inline]
pub fn rbf(desired: f64, current: f64, kappa: f64) -> f64 {
    let e = desired - current;
    rbf_of_squared_norm(e * e, kappa)
}

/// Eq. 11 for a vector: `exp(-kappa ||x_d - x||^2)`.
///
/// # Panics
/// If `desired` and `current` differ in length ([`crate::WeightedReward`]
/// checks this and returns an error instead).
#[inline]
pub fn rbf_vec(desired: &[f64], current: &[f64], kappa: f64) -> f64 {
    assert_eq!(desired.len(), current.len(), "rbf_vec: desired and current differ in length");
    let sq = desired.iter().zip(current).map(|(d, c)| (d - c) * (d - c)).sum();
    rbf_of_squared_norm(sq, kappa)
}

/// The one-sided residual `max(x_d - x, 0)` of the pregrasp reward (section 5.3.2):
/// only falling short of the desired value costs reward, overshooting does not.
#[inline]
pub fn one_sided_residual(desired: f64, current: f64) -> f64 {
    (desired - current).max(0.0)
}

/// Eq. 11 on the component-wise one-sided residual `max(x_d - x, 0)`.
///
/// # Panics
/// If `desired` and `current` differ in length.
#[inline]
pub fn rbf_one_sided(desired: &[f64], current: &[f64], kappa: f64) -> f64 {
    assert_eq!(desired.len(), current.len(), "rbf_one_sided: desired and current differ in length");
    let sq = desired
        .iter()
        .zip(current)
        .map(|(&d, &c)| {
            let e = one_sided_residual(d, c);
            e * e
        })
        .sum();
    rbf_of_squared_norm(sq, kappa)
}

/// An indicator term: 1 when the condition holds, 0 otherwise (the contact terms
/// of sections 3.3 and 5.3.2).
#[inline]
pub fn indicator(holds: bool) -> f64 {
    if holds { 1.0 } else { 0.0 }
}

/// The contact sub-reward of eq. 13: 1 if every foot's contact state matches the
/// reference, 0 otherwise (also 0 when the two differ in length).
#[inline]
pub fn contacts_match(reference: &[bool], actual: &[bool]) -> f64 {
    indicator(reference == actual)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn kappa_gives_the_boundary_reward_at_the_tolerance() {
        // -ln(0.001) / 0.5^2 = 6.907755278982137 / 0.25.
        let kappa = kappa_from_tolerance(0.5, DEFAULT_BOUNDARY_REWARD);
        assert!((kappa - 27.631021115928547).abs() < 1e-12, "kappa = {kappa}");
        assert!((rbf(0.0, 0.5, kappa) - 1e-3).abs() < 1e-15);
        assert!((rbf_vec(&[0.0, 0.0], &[0.3, 0.4], kappa) - 1e-3).abs() < 1e-15);
        let kappa = kappa_from_tolerance(2.0, 0.01);
        assert!((rbf(1.0, -1.0, kappa) - 0.01).abs() < 1e-15);
    }

    #[test]
    fn rbf_is_one_at_the_target_and_gaussian_in_the_residual() {
        assert_eq!(rbf(0.7, 0.7, 3.0), 1.0);
        assert!((rbf(1.0, 0.5, 2.0) - (-0.5f64).exp()).abs() < 1e-15);
        assert!((rbf_vec(&[1.0, 2.0], &[0.0, 0.0], 0.1) - (-0.5f64).exp()).abs() < 1e-15);
    }

    #[test]
    fn one_sided_residual_ignores_overshoot() {
        assert_eq!(one_sided_residual(0.8, 1.0), 0.0);
        assert!((one_sided_residual(0.8, 0.5) - 0.3).abs() < 1e-15);
        assert_eq!(rbf_one_sided(&[0.8, 0.1], &[1.0, 0.5], 5.0), 1.0);
        assert!((rbf_one_sided(&[0.8, 0.1], &[0.6, 0.5], 5.0) - (-5.0 * 0.04f64).exp()).abs() < 1e-15);
    }

    #[test]
    fn indicators_are_zero_or_one() {
        assert_eq!(indicator(true), 1.0);
        assert_eq!(indicator(false), 0.0);
        assert_eq!(contacts_match(&[true, false, false, true], &[true, false, false, true]), 1.0);
        assert_eq!(contacts_match(&[true, false, false, true], &[true, false, true, true]), 0.0);
        assert_eq!(contacts_match(&[true, false], &[true, false, false]), 0.0);
    }

    #[test]
    fn rbf_stays_positive_far_past_the_tolerance_and_keeps_nan() {
        let kappa = kappa_from_tolerance(0.01, DEFAULT_BOUNDARY_REWARD);
        assert_eq!(rbf(0.0, 1e6, kappa), f64::MIN_POSITIVE);
        assert!(rbf(0.0, f64::NAN, kappa).is_nan());
    }

    proptest! {
        #[test]
        fn every_rbf_term_lies_in_zero_one(
            desired in prop::collection::vec(-1e3..1e3f64, 1..8),
            offset in prop::collection::vec(-1e3..1e3f64, 8),
            tolerance in 1e-3..1e3f64,
            boundary in 1e-9..0.999f64,
        ) {
            let kappa = kappa_from_tolerance(tolerance, boundary);
            let current: Vec<f64> = desired.iter().zip(&offset).map(|(d, o)| d + o).collect();
            for r in [
                rbf(desired[0], current[0], kappa),
                rbf_vec(&desired, &current, kappa),
                rbf_one_sided(&desired, &current, kappa),
            ] {
                prop_assert!(r > 0.0 && r <= 1.0, "r = {r}");
            }
        }
    }
}
