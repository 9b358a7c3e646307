//! Rollout recordings: every collider's shape once, its world pose at every
//! policy step, foot contacts, pushes and named time series. `xtask play
//! --html` draws one as a replay page; other tools can read the JSON.
//!
//! The format (`format = "mes-recording"`, `version = 1`) is documented on
//! [`Recording`]; a change that old readers would misread bumps the version.

use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::SimError;

/// The `format` field of every recording.
pub const RECORDING_FORMAT: &str = "mes-recording";
/// The version this crate writes and reads.
pub const RECORDING_VERSION: u32 = 1;

/// One rollout, as JSON. Lengths agree: `times`, `poses`, `contacts` and
/// every `series[i].values` have one entry per frame (the reset state, then
/// one per 25 Hz policy step).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Recording {
    /// Always [`RECORDING_FORMAT`].
    pub format: String,
    /// [`RECORDING_VERSION`] when written.
    pub version: u32,
    /// What was played (a controller's name or a policy's directory).
    pub title: String,
    /// Frames per second of simulated time (the policy rate, typically 25).
    pub frame_hz: f64,
    /// Every collider: the robot's links first (URDF order), then the scene.
    pub shapes: Vec<ShapeRecord>,
    /// Time of each frame since the episode's start, s.
    pub times: Vec<f64>,
    /// Per frame, the world pose of each moving shape (in `shapes` order,
    /// static ones skipped) as `x y z qx qy qz qw` (m, unit quaternion),
    /// rounded to 1e-4.
    pub poses: Vec<Vec<f32>>,
    /// Per frame, a bit per foot in canonical leg order (LF, RF, LH, RH):
    /// bit i set when foot i carries more than the contact threshold.
    pub contacts: Vec<u8>,
    /// Base pushes (section 5.3.1): when, and the impulse, N s.
    pub pushes: Vec<PushRecord>,
    /// Named curves: `base` (height, forward velocity) always; the caller
    /// adds others (`gate` weights of an MES policy, `reward` terms).
    pub series: Vec<SeriesRecord>,
    /// Where a viewer looks by default (m, world) from how far (m); absent:
    /// it follows the first moving shape (the quadruped's base).
    #[serde(default)]
    pub camera: Option<Camera>,
}

/// A fixed point of view.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    pub target: [f64; 3],
    pub distance: f64,
}

/// One collider's shape, in its own frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeRecord {
    /// The link's name, or `scene` / `ground`.
    pub name: String,
    pub role: ShapeRole,
    pub geometry: Geometry,
    /// `Some(pose)` for a shape that never moves (scene objects, ground);
    /// `None` for one whose pose is in every frame.
    pub fixed_pose: Option<[f32; 7]>,
}

/// What a shape is, for colouring.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShapeRole {
    /// A robot link's body.
    Link,
    /// Foot `i` (canonical leg order), marked while in contact.
    Foot(u8),
    /// The floor; its top face is at z = 0.
    Ground,
    /// Anything else the robot stands on: planks, a slippery patch, a table.
    Scene,
    /// A movable object the robot handles (the dual-arm cell's box).
    Object,
}

/// A primitive solid, sizes in m.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Geometry {
    Box {
        half_extents: [f32; 3],
    },
    Sphere {
        radius: f32,
    },
    /// Along the shape frame's y axis (parry's convention), like `Capsule`.
    Cylinder {
        half_height: f32,
        radius: f32,
    },
    Capsule {
        half_height: f32,
        radius: f32,
    },
}

/// A push applied during the step that ends at `time_s`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PushRecord {
    pub time_s: f64,
    pub impulse: [f64; 3],
}

/// A named curve, one value per frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeriesRecord {
    pub name: String,
    /// Curves of one group share a plot: `base`, `gate`, `reward`.
    pub group: String,
    pub unit: String,
    pub values: Vec<f64>,
}

/// Builds a [`Recording`] frame by frame from any rapier world
/// ([`Recorder::from_physics`], [`Recorder::frame_physics`]); a quadruped
/// env records itself through `Recorder::new` and `Recorder::frame`, the
/// dual-arm cell through `Cell::recorder`.
#[derive(Debug)]
pub struct Recorder {
    rec: Recording,
    /// Each moving shape's body and its pose in the body's frame.
    moving: Vec<(RigidBodyHandle, Pose)>,
    /// How many values each frame brings.
    series: usize,
    /// The env's clock at the first frame, s (a quadruped episode may start
    /// mid-cycle).
    pub(crate) start_s: f64,
}

impl Recorder {
    /// Reads a rapier world: the `moving` colliders (named, with their
    /// role; each must have a parent body) are posed in every frame, every
    /// collider without a parent is drawn once where it is. `series` are
    /// `(name, group, unit)`, one value each per frame.
    pub fn from_physics(
        pw: &PhysicsWorld,
        moving: &[(String, ShapeRole, ColliderHandle)],
        title: &str,
        frame_hz: f64,
        series: &[(&str, &str, &str)],
    ) -> Result<Self, SimError> {
        let mut shapes = Vec::new();
        let mut bodies = Vec::new();
        for (name, role, h) in moving {
            let c = &pw.colliders[*h];
            let parent = c.parent().ok_or_else(|| {
                SimError::config(format!("recording shape {name}"), "no parent", "a moving shape needs a body")
            })?;
            let (geometry, local) = geometry(c.shape(), name)?;
            shapes.push(ShapeRecord { name: name.clone(), role: *role, geometry, fixed_pose: None });
            bodies.push((parent, c.position_wrt_parent().copied().unwrap_or(Pose::IDENTITY) * local));
        }
        for (_, c) in pw.colliders.iter() {
            if c.parent().is_some() {
                continue;
            }
            let ground = shapes.iter().all(|s| s.role != ShapeRole::Ground) && is_ground(c);
            let (role, name) = if ground { (ShapeRole::Ground, "ground") } else { (ShapeRole::Scene, "scene") };
            let (geometry, local) = geometry(c.shape(), name)?;
            let pose = *c.position() * local;
            shapes.push(ShapeRecord { name: name.into(), role, geometry, fixed_pose: Some(pose7(&pose)) });
        }
        let series = series
            .iter()
            .map(|&(n, g, u)| SeriesRecord { name: n.into(), group: g.into(), unit: u.into(), values: Vec::new() })
            .collect::<Vec<_>>();
        let rec = Recording {
            format: RECORDING_FORMAT.into(),
            version: RECORDING_VERSION,
            title: title.into(),
            frame_hz,
            shapes,
            times: Vec::new(),
            poses: Vec::new(),
            contacts: Vec::new(),
            pushes: Vec::new(),
            series: Vec::new(),
            camera: None,
        };
        let n = series.len();
        Ok(Self { rec: Recording { series, ..rec }, moving: bodies, series: n, start_s: 0.0 })
    }

    /// Appends a frame of `pw` at time `t` (s since the start), with its
    /// contact bits, a push applied in the last step (N s), and one value
    /// per declared series.
    pub fn frame_physics(&mut self, pw: &PhysicsWorld, t: f64, contacts: u8, push: Option<[f64; 3]>, values: &[f64]) {
        assert_eq!(values.len(), self.series, "one value per declared series");
        let mut poses = Vec::with_capacity(7 * self.moving.len());
        // From the bodies: collider poses are stale right after a reset.
        for &(body, local) in &self.moving {
            poses.extend_from_slice(&pose7(&(*pw.bodies[body].position() * local)));
        }
        self.rec.times.push(round(t));
        self.rec.poses.push(poses);
        self.rec.contacts.push(contacts);
        if let Some(impulse) = push {
            self.rec.pushes.push(PushRecord { time_s: round(t), impulse });
        }
        for (s, v) in self.rec.series.iter_mut().zip(values) {
            s.values.push(round(*v));
        }
    }

    /// Frames so far.
    pub fn len(&self) -> usize {
        self.rec.times.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rec.times.is_empty()
    }

    /// Sets the default point of view.
    pub fn set_camera(&mut self, camera: Camera) {
        self.rec.camera = Some(camera);
    }

    pub fn finish(self) -> Recording {
        self.rec
    }
}

impl Recording {
    /// Parses and checks a recording: format, version, and that every
    /// per-frame field has one entry per frame.
    pub fn from_json(text: &str, file: &str) -> Result<Self, SimError> {
        let rec: Recording =
            serde_json::from_str(text).map_err(|e| SimError::Parse { file: file.into(), message: e.to_string() })?;
        if rec.format != RECORDING_FORMAT {
            return Err(SimError::config("format", &rec.format, format!("must be {RECORDING_FORMAT:?}")).in_file(file));
        }
        if rec.version != RECORDING_VERSION {
            return Err(SimError::config(
                "version",
                rec.version,
                format!("this build reads version {RECORDING_VERSION}"),
            )
            .in_file(file));
        }
        let n = rec.times.len();
        let moving = rec.shapes.iter().filter(|s| s.fixed_pose.is_none()).count();
        if rec.poses.len() != n || rec.contacts.len() != n {
            return Err(SimError::config("poses", rec.poses.len(), format!("need one per frame ({n})")).in_file(file));
        }
        if let Some(i) = rec.poses.iter().position(|p| p.len() != 7 * moving) {
            return Err(
                SimError::config(format!("poses[{i}]"), rec.poses[i].len(), format!("need 7 x {moving}")).in_file(file)
            );
        }
        if let Some(s) = rec.series.iter().find(|s| s.values.len() != n) {
            return Err(SimError::config(format!("series {:?}", s.name), s.values.len(), format!("need {n} values"))
                .in_file(file));
        }
        Ok(rec)
    }
}

/// The floor the scene builder puts first: a box whose top face is z = 0.
fn is_ground(c: &Collider) -> bool {
    c.shape().as_cuboid().is_some_and(|b| b.half_extents.x >= 50.0) && (c.position().translation.z + 0.5).abs() < 1e-3
}

/// The drawable primitive of a parry shape and the pose of that primitive
/// in the collider's frame (a capsule's segment need not be centred on y).
fn geometry(shape: &dyn Shape, name: &str) -> Result<(Geometry, Pose), SimError> {
    if let Some(b) = shape.as_cuboid() {
        let h = b.half_extents;
        return Ok((Geometry::Box { half_extents: [h.x, h.y, h.z] }, Pose::IDENTITY));
    }
    if let Some(b) = shape.as_ball() {
        return Ok((Geometry::Sphere { radius: b.radius }, Pose::IDENTITY));
    }
    if let Some(c) = shape.as_cylinder() {
        return Ok((Geometry::Cylinder { half_height: c.half_height, radius: c.radius }, Pose::IDENTITY));
    }
    if let Some(c) = shape.as_capsule() {
        let (a, b) = (c.segment.a, c.segment.b);
        let d = b - a;
        let rot = Rotation::from_rotation_arc(Vector::Y, d.normalize_or(Vector::Y));
        let pose = Pose::from_parts((a + b) * 0.5, rot);
        return Ok((Geometry::Capsule { half_height: d.length() / 2.0, radius: c.radius }, pose));
    }
    Err(SimError::config(
        format!("collider of {name}"),
        format!("{:?}", shape.shape_type()),
        "a recording draws boxes, spheres, cylinders and capsules",
    ))
}

fn round(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

fn pose7(p: &Pose) -> [f32; 7] {
    let (t, q) = (p.translation, p.rotation);
    [t.x, t.y, t.z, q.x, q.y, q.z, q.w].map(|v| ((v as f64 * 1e4).round() / 1e4) as f32)
}
