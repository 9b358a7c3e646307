//! The one action mapping every locomotion expert shares: an action in
//! [-1, 1]^12 to joint targets, piecewise linear about the nominal stance.

use super::config::ControlConfig;
use super::model::{NUM_JOINTS, QuadrupedModel};

/// `target_j = nominal_j + a_j * (a_j < 0 ? below_j : above_j)`, rad; the PD
/// loop then clamps targets to the joint limits. Symmetric per joint
/// (`ControlConfig::action_scale`) except HAA, whose inward side spans only
/// `ControlConfig::haa_inward_scale`: turned further in, the left and right
/// feet meet under the base (the legs-collide termination), so that part of
/// the range only ends episodes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActionMap {
    nominal: [f64; NUM_JOINTS],
    below: [f64; NUM_JOINTS],
    above: [f64; NUM_JOINTS],
}

impl ActionMap {
    pub fn new(control: &ControlConfig, model: &QuadrupedModel) -> Self {
        let nominal = control.nominal_q();
        let scale = control.scale();
        let (mut below, mut above) = (scale, scale);
        for leg in 0..NUM_JOINTS / 3 {
            let haa = 3 * leg;
            // HAA turns a left leg (+y) outwards for positive angles, a right leg inwards.
            let left = model.joints()[haa].origin.translation.y > 0.0;
            if left {
                below[haa] = control.haa_inward_scale;
            } else {
                above[haa] = control.haa_inward_scale;
            }
        }
        Self { nominal, below, above }
    }

    /// Joint targets, rad (before the PD loop's clamp to the joint limits).
    pub fn targets(&self, a: &[f64; NUM_JOINTS]) -> [f64; NUM_JOINTS] {
        std::array::from_fn(|i| self.nominal[i] + a[i] * if a[i] < 0.0 { self.below[i] } else { self.above[i] })
    }

    /// The action that commands targets `q`, rad (unclamped: outside
    /// [-1, 1] when `q` lies beyond the box).
    pub fn action(&self, q: &[f64; NUM_JOINTS]) -> [f64; NUM_JOINTS] {
        std::array::from_fn(|i| {
            let d = q[i] - self.nominal[i];
            d / if d < 0.0 { self.below[i] } else { self.above[i] }
        })
    }

    pub fn nominal(&self) -> &[f64; NUM_JOINTS] {
        &self.nominal
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_and_actions_invert_each_other_and_haa_turns_in_less() {
        let model = QuadrupedModel::load(QuadrupedModel::default_path()).unwrap();
        let map = ActionMap::new(&ControlConfig::default(), &model);
        for a in [-1.0, -0.3, 0.0, 0.4, 1.0] {
            let action = [a; NUM_JOINTS];
            let back = map.action(&map.targets(&action));
            assert!(back.iter().all(|b| (b - a).abs() < 1e-12), "{a}: {back:?}");
        }
        let out = map.targets(&[1.0; NUM_JOINTS]);
        let inn = map.targets(&[-1.0; NUM_JOINTS]);
        for leg in 0..4 {
            let left = model.joints()[3 * leg].origin.translation.y > 0.0;
            let (outward, inward) = if left { (out[3 * leg], -inn[3 * leg]) } else { (-inn[3 * leg], out[3 * leg]) };
            assert!((outward - 0.72).abs() < 1e-12 && (inward - 0.25).abs() < 1e-12, "leg {leg}: {outward} {inward}");
        }
    }
}
