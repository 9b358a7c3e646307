//! The quadruped's description: a URDF read once, checked against what the
//! env expects (four legs of HAA, HFE and KFE revolute joints and a sphere
//! foot each), then instantiated into as many worlds as needed.

use std::path::{Path, PathBuf};

use rapier3d::glamx::EulerRot;
use rapier3d::math::{Pose, Real, Rotation, Vector};
use rapier3d::prelude::RigidBodyBuilder;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfRobot, urdf_rs};

use crate::error::SimError;
use crate::urdf::parse_checked;

/// Legs in the canonical order of every per-leg array: left front, right
/// front, left hind, right hind.
pub const LEGS: [&str; 4] = ["LF", "RF", "LH", "RH"];
/// Joints of a leg, from the base outwards: hip abduction, hip flexion, knee.
pub const LEG_JOINTS: [&str; 3] = ["HAA", "HFE", "KFE"];
/// Actuated joints: 4 legs x 3 joints, leg-major (`LF_HAA, LF_HFE, ...`).
pub const NUM_JOINTS: usize = 12;

/// One actuated revolute joint, in the canonical order.
#[derive(Clone, Debug)]
pub struct JointSpec {
    pub name: String,
    /// Index of this joint in [`UrdfRobot::joints`].
    pub rapier_joint: usize,
    /// Links (indices into [`QuadrupedModel::link_names`]) on either side.
    pub parent_link: usize,
    pub child_link: usize,
    /// The child's link frame in the parent's at q = 0 (the URDF origin).
    pub origin: Pose,
    /// Unit rotation axis in the child frame, which is also the parent's
    /// joint frame (URDF convention).
    pub axis: Vector,
    /// Position limits, rad.
    pub lower: f64,
    pub upper: f64,
    /// Torque limit from the URDF `effort`, N m (40 in Table 1).
    pub effort: f64,
}

/// The parsed, validated robot.
#[derive(Clone, Debug)]
pub struct QuadrupedModel {
    path: PathBuf,
    robot: UrdfRobot,
    link_names: Vec<String>,
    base_link: usize,
    joints: Vec<JointSpec>,
    /// Per leg: the link that carries the foot, and that collider's index
    /// among the link's colliders.
    feet: [(usize, usize); 4],
    /// Per leg: the foot sphere centre in its link's frame, m.
    foot_offsets: [Vector; 4],
    /// Foot sphere radius, m.
    foot_radius: f64,
    total_mass: f64,
    /// Per link: centre of mass (link frame, m), mass (kg), principal inertia (kg m^2).
    inertials: Vec<(Vector, Real, Vector)>,
    /// Bounding box of the base link's collision shapes in its frame, m.
    base_aabb: [Vector; 2],
}

impl QuadrupedModel {
    /// The robot shipped in `assets/quadruped/quadruped.urdf`.
    pub fn default_path() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/quadruped/quadruped.urdf")
    }

    pub fn load(path: impl AsRef<Path>) -> Result<Self, SimError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Io { path: path.into(), source })?;
        Self::from_urdf_str(&text, path)
    }

    /// Parses `text`; `path` names the source in errors.
    pub fn from_urdf_str(text: &str, path: &Path) -> Result<Self, SimError> {
        let model_err = |message: String| SimError::Model { path: path.into(), message };
        let parsed = parse_checked(text, path)?;
        let options = UrdfLoaderOptions {
            rigid_body_blueprint: RigidBodyBuilder::dynamic().can_sleep(false),
            ..UrdfLoaderOptions::default()
        };
        let robot = UrdfRobot::from_robot(&parsed, options, Path::new("."));
        let urdf = parsed;

        let link_names: Vec<String> = robot.links.iter().map(|l| urdf.links[l.urdf_link_index].name.clone()).collect();
        let link_index = |name: &str| link_names.iter().position(|n| n == name);
        let mut joints = Vec::with_capacity(NUM_JOINTS);
        for leg in LEGS {
            for j in LEG_JOINTS {
                let name = format!("{leg}_{j}");
                let u =
                    urdf.joints.iter().find(|u| u.name == name).ok_or_else(|| {
                        model_err(format!("no joint `{name}` (need {{LF,RF,LH,RH}}_{{HAA,HFE,KFE}})"))
                    })?;
                if !matches!(u.joint_type, urdf_rs::JointType::Revolute) {
                    return Err(model_err(format!("joint `{name}` must be revolute")));
                }
                let axis = Vector::new(u.axis.xyz[0] as Real, u.axis.xyz[1] as Real, u.axis.xyz[2] as Real);
                if !(axis.length() > 0.5 && axis.is_finite()) {
                    return Err(model_err(format!("joint `{name}` has axis {:?}", u.axis.xyz.0)));
                }
                let (lower, upper, effort) = (u.limit.lower, u.limit.upper, u.limit.effort);
                if !(lower.is_finite() && upper.is_finite() && lower < upper) {
                    return Err(model_err(format!("joint `{name}`: limit lower {lower} must be < upper {upper}")));
                }
                if !(effort.is_finite() && effort > 0.0) {
                    return Err(model_err(format!("joint `{name}`: limit effort {effort} must be > 0")));
                }
                let link = |l: &str| link_index(l).ok_or_else(|| model_err(format!("joint `{name}`: no link `{l}`")));
                let urdf_index = urdf.joints.iter().position(|v| v.name == name).expect("found above");
                let rapier_joint = robot
                    .joints
                    .iter()
                    .position(|r| r.urdf_joint_index == urdf_index)
                    .ok_or_else(|| model_err(format!("joint `{name}` was dropped by the loader")))?;
                let (parent_link, child_link) = (link(&u.parent.link)?, link(&u.child.link)?);
                joints.push(JointSpec {
                    name,
                    rapier_joint,
                    parent_link,
                    child_link,
                    origin: urdf_pose(&u.origin),
                    axis: axis.normalize(),
                    lower,
                    upper,
                    effort,
                });
            }
        }
        // Each leg must be a chain base -> HAA -> HFE -> KFE.
        let base_link = joints[0].parent_link;
        for (leg, chain) in LEGS.iter().zip(joints.chunks(3)) {
            let ok = chain[0].parent_link == base_link
                && chain[1].parent_link == chain[0].child_link
                && chain[2].parent_link == chain[1].child_link;
            if !ok {
                return Err(model_err(format!("leg {leg} is not a chain base -> HAA -> HFE -> KFE")));
            }
        }
        let mut feet = [(0, 0); 4];
        let mut foot_radius = f64::NAN;
        let mut foot_offsets = [Vector::ZERO; 4];
        for (i, leg) in LEGS.iter().enumerate() {
            let shank = joints[3 * i + 2].child_link;
            let foot = format!("{leg}_FOOT");
            let ulink = &urdf.links[robot.links[shank].urdf_link_index];
            let k =
                ulink.collision.iter().position(|c| c.name.as_deref() == Some(foot.as_str())).ok_or_else(|| {
                    model_err(format!("link `{}` has no collision named `{foot}`", link_names[shank]))
                })?;
            match ulink.collision[k].geometry {
                urdf_rs::Geometry::Sphere { radius } => foot_radius = radius,
                _ => return Err(model_err(format!("collision `{foot}` must be a sphere"))),
            }
            feet[i] = (shank, k);
            foot_offsets[i] = urdf_pose(&ulink.collision[k].origin).translation;
        }
        let total_mass = urdf.links.iter().map(|l| l.inertial.mass.value).sum::<f64>();
        if let Some(l) = urdf.links.iter().find(|l| !(l.inertial.mass.value > 0.0)) {
            return Err(model_err(format!(
                "link `{}` has mass {}; every link needs a positive mass",
                l.name, l.inertial.mass.value
            )));
        }
        let base = &urdf.links[robot.links[base_link].urdf_link_index];
        let (mut lo, mut hi) = (Vector::splat(Real::INFINITY), Vector::splat(Real::NEG_INFINITY));
        for c in &base.collision {
            let o = urdf_pose(&c.origin);
            // A rotated shape is bounded by its bounding sphere.
            let half = match c.geometry {
                urdf_rs::Geometry::Box { size } if o.rotation.angle_between(Rotation::IDENTITY) < 1e-6 => {
                    Vector::new(size[0] as Real, size[1] as Real, size[2] as Real) / 2.0
                }
                urdf_rs::Geometry::Box { size } => {
                    Vector::splat(Vector::new(size[0] as Real, size[1] as Real, size[2] as Real).length() / 2.0)
                }
                urdf_rs::Geometry::Sphere { radius } => Vector::splat(radius as Real),
                urdf_rs::Geometry::Cylinder { radius, length } | urdf_rs::Geometry::Capsule { radius, length } => {
                    Vector::splat((radius + length / 2.0) as Real)
                }
                _ => {
                    return Err(model_err(format!(
                        "link `{}`: base collisions must be boxes, spheres, cylinders or capsules",
                        base.name
                    )));
                }
            };
            lo = lo.min(o.translation - half);
            hi = hi.max(o.translation + half);
        }
        if base.collision.is_empty() {
            return Err(model_err(format!("link `{}` (the base) has no collision shape", base.name)));
        }
        let base_aabb = [lo, hi];
        let mut inertials = Vec::with_capacity(robot.links.len());
        for l in &robot.links {
            let u = &urdf.links[l.urdf_link_index];
            let i = &u.inertial.inertia;
            if i.ixy != 0.0 || i.ixz != 0.0 || i.iyz != 0.0 || u.inertial.origin.rpy.0 != [0.0; 3] {
                return Err(model_err(format!("link `{}`: inertia must be diagonal in the link frame", u.name)));
            }
            if !(i.ixx > 0.0 && i.iyy > 0.0 && i.izz > 0.0) {
                return Err(model_err(format!("link `{}`: inertia diagonal must be positive", u.name)));
            }
            let com = urdf_pose(&u.inertial.origin).translation;
            let principal = Vector::new(i.ixx as Real, i.iyy as Real, i.izz as Real);
            inertials.push((com, u.inertial.mass.value as Real, principal));
        }
        Ok(Self {
            path: path.into(),
            robot,
            link_names,
            base_link,
            joints,
            feet,
            foot_offsets,
            foot_radius,
            total_mass,
            inertials,
            base_aabb,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The rapier objects, ready to insert into a world.
    pub fn urdf_robot(&self) -> &UrdfRobot {
        &self.robot
    }

    pub fn link_names(&self) -> &[String] {
        &self.link_names
    }

    pub fn base_link(&self) -> usize {
        self.base_link
    }

    /// The 12 actuated joints, leg-major.
    pub fn joints(&self) -> &[JointSpec] {
        &self.joints
    }

    pub fn feet(&self) -> [(usize, usize); 4] {
        self.feet
    }

    /// Per leg: the foot sphere centre in the frame of the link carrying it, m.
    pub fn foot_offsets(&self) -> &[Vector; 4] {
        &self.foot_offsets
    }

    pub fn foot_radius(&self) -> f64 {
        self.foot_radius
    }

    /// Per link: centre of mass in the link frame (m), mass (kg), principal
    /// inertia about the centre of mass (kg m^2).
    pub fn link_inertials(&self) -> &[(Vector, Real, Vector)] {
        &self.inertials
    }

    /// Lowest and highest corner of the base link's collision shapes'
    /// bounding box, in the base frame, m.
    pub fn base_aabb(&self) -> [Vector; 2] {
        self.base_aabb
    }

    /// Sum of link masses, kg (30.4 for the shipped robot).
    pub fn total_mass(&self) -> f64 {
        self.total_mass
    }
}

fn urdf_pose(p: &urdf_rs::Pose) -> Pose {
    let t = Vector::new(p.xyz[0] as Real, p.xyz[1] as Real, p.xyz[2] as Real);
    let r = Rotation::from_euler(EulerRot::ZYX, p.rpy[2] as Real, p.rpy[1] as Real, p.rpy[0] as Real);
    Pose::from_parts(t, r)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The error for `text`; a model that loads fails the test without its (huge) Debug.
    fn error(text: &str, p: &Path) -> String {
        match QuadrupedModel::from_urdf_str(text, p) {
            Ok(_) => panic!("{}: accepted", p.display()),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn the_shipped_robot_loads_with_anymal_like_figures() {
        let m = QuadrupedModel::load(QuadrupedModel::default_path()).unwrap();
        assert_eq!(m.joints().len(), 12);
        assert_eq!(m.joints()[4].name, "RF_HFE");
        assert!((30.0..=33.0).contains(&m.total_mass()), "{}", m.total_mass());
        assert!(m.joints().iter().all(|j| j.effort == 40.0));
        assert_eq!(m.foot_radius(), 0.03);
        assert_eq!(m.link_names()[m.base_link()], "base");
        let [lo, hi] = m.base_aabb();
        assert!((hi - lo - Vector::new(0.53, 0.27, 0.2)).length() < 1e-6, "{lo:?} {hi:?}");
    }

    #[test]
    fn malformed_and_mismatched_urdfs_are_clear_errors() {
        let p = Path::new("bad.urdf");
        let err = QuadrupedModel::from_urdf_str("<robot name='x'><link>", p).unwrap_err().to_string();
        assert!(err.starts_with("bad.urdf: not a valid URDF"), "{err}");
        let text = std::fs::read_to_string(QuadrupedModel::default_path()).unwrap();
        let err = QuadrupedModel::from_urdf_str(&text.replace("RH_KFE", "RH_KNEE"), p).unwrap_err().to_string();
        assert!(err.contains("no joint `RH_KFE`"), "{err}");
        let err = QuadrupedModel::from_urdf_str(&text.replace("LF_FOOT", "LF_TOE"), p).unwrap_err().to_string();
        assert!(err.contains("LF_FOOT"), "{err}");
        assert!(QuadrupedModel::load("does/not/exist.urdf").unwrap_err().to_string().contains("does/not/exist.urdf"));
        // A joint naming a missing link panicked inside rapier3d-urdf.
        let bad = text.replacen("<child link=\"LF_SHANK\"/>", "<child link=\"LF_SHIN\"/>", 1);
        assert_ne!(bad, text, "the test edits a child link");
        let err = QuadrupedModel::from_urdf_str(&bad, p).unwrap_err().to_string();
        assert!(err.contains("bad.urdf") && err.contains("child link `LF_SHIN` does not exist"), "{err}");
    }

    /// Found by `tests/fuzz.rs`: non-finite numbers (also finite ones past
    /// f32) and non-positive sizes reached rapier unchecked.
    #[test]
    fn non_finite_numbers_and_non_positive_sizes_are_errors_naming_the_element() {
        let text = std::fs::read_to_string(QuadrupedModel::default_path()).unwrap();
        let p = Path::new("bad.urdf");
        let joint = text.find("<joint name=\"LH_HFE\"").unwrap();
        let cases = [
            // (text to replace after `from`, its replacement, what the error must say)
            (joint, "xyz=\"0 0.09 0\"", "xyz=\"0 -1e300 0\"", "joint `LH_HFE` origin xyz = -1e300: must be finite"),
            (joint, "xyz=\"0 0.09 0\"", "xyz=\"0 inf 0\"", "joint `LH_HFE` origin xyz = inf: must be finite"),
            (joint, "velocity=\"12\"", "velocity=\"NaN\"", "joint `LH_HFE`: limit = NaN: must be finite"),
            (0, "ixx=\"0.1505\"", "ixx=\"inf\"", "link `base`: inertia = inf: must be finite"),
            (
                0,
                "<box size=\"0.53 0.27 0.2\"/></geometry>\n    </collision>",
                "<box size=\"0.53 0.27 1e39\"/></geometry>\n    </collision>",
                "box size = 1e39: must be finite",
            ),
            (
                0,
                "<box size=\"0.53 0.27 0.2\"/>",
                "<box size=\"0.53 -0.27 0.2\"/>",
                "link `base`: visual `(unnamed)` box size = -0.27: must be > 0",
            ),
            (0, "<sphere radius=\"0.03\"/>", "<sphere radius=\"0\"/>", "sphere radius = 0.0: must be > 0"),
        ];
        for (from, old, new, says) in cases {
            let at = from + text[from..].find(old).unwrap_or_else(|| panic!("`{old}` not in the URDF"));
            let bad = format!("{}{new}{}", &text[..at], &text[at + old.len()..]);
            let err = error(&bad, p);
            assert!(err.starts_with("bad.urdf: ") && err.contains(says), "{new}: {err}");
        }
    }

    #[test]
    fn a_truncated_urdf_says_truncated_and_names_the_file() {
        // Issue 16, item 10: a URDF cut short said only "No elements found".
        let text = std::fs::read_to_string(QuadrupedModel::default_path()).unwrap();
        let path = std::env::temp_dir().join(format!("mes-truncated-{}.urdf", std::process::id()));
        std::fs::write(&path, &text[..text.len() / 2]).unwrap();
        let err = QuadrupedModel::load(&path).err().map(|e| e.to_string());
        std::fs::remove_file(&path).unwrap();
        let err = err.expect("a truncated URDF loads");
        assert!(err.contains(&path.display().to_string()), "{err}");
        assert!(err.contains("truncated") && err.contains("is never closed"), "{err}");
        // Every cut, not only the half: each names the file and says why.
        let p = Path::new("cut.urdf");
        for cut in (1..text.len()).step_by(97) {
            let Some(head) = text.get(..cut) else { continue };
            let err = error(head, p);
            assert!(err.starts_with("cut.urdf: not a valid URDF: "), "cut at {cut}: {err}");
            assert!(err.contains("truncated"), "cut at {cut}: {err}");
        }
        let err = error(" \n", p);
        assert_eq!(err, "cut.urdf: not a valid URDF: the file is empty");
        // Tags closed out of turn are named with their lines.
        let err = error("<robot name='r'>\n<link name='a'>\n</robot>", p);
        assert!(err.contains("`</robot>` on line 3 closes `<link>` from line 2"), "{err}");
    }
}
