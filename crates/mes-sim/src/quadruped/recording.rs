//! Recording a quadruped episode: its links (the feet marked) and its
//! scene as shapes; per frame the base height and forward velocity, the
//! foot contacts and the pushes, beside the caller's series.

use super::env::QuadrupedEnv;
use crate::error::SimError;
use crate::recording::{Recorder, ShapeRole};

impl Recorder {
    /// Reads the shapes of `env`'s current world (call after `reset`) and
    /// declares the caller's series as `(name, group, unit)`, after the
    /// built-in `base` ones (height, forward velocity).
    pub fn new(env: &QuadrupedEnv, title: &str, series: &[(&str, &str, &str)]) -> Result<Self, SimError> {
        let world = env.world();
        let names = env.model().link_names();
        let feet = env.model().feet();
        let mut moving = Vec::new();
        for (link, handles) in world.colliders.iter().enumerate() {
            for (k, &h) in handles.iter().enumerate() {
                let role = match feet.iter().position(|&f| f == (link, k)) {
                    Some(i) => ShapeRole::Foot(i as u8),
                    None => ShapeRole::Link,
                };
                moving.push((names[link].clone(), role, h));
            }
        }
        let mut all = vec![("base_height", "base", "m"), ("forward_velocity", "base", "m/s")];
        all.extend_from_slice(series);
        let mut r = Self::from_physics(world.physics(), &moving, title, env.config().control.policy_hz, &all)?;
        r.start_s = env.measurement().time_s;
        Ok(r)
    }

    /// Appends the env's current state as a frame, with one value per
    /// series declared in [`Recorder::new`] (in declaration order).
    pub fn frame(&mut self, env: &QuadrupedEnv, values: &[f64]) {
        let m = env.measurement();
        let t = m.time_s - self.start_s;
        let contacts = m.foot_contact.iter().enumerate().map(|(i, &c)| (c as u8) << i).sum();
        let push = env.last_push().map(|[x, y]| [x, y, 0.0]);
        let mut all = Vec::with_capacity(2 + values.len());
        all.extend([m.base_pos[2], m.lin_vel[0]]);
        all.extend_from_slice(values);
        self.frame_physics(env.world().physics(), t, contacts, push, &all);
    }
}

#[cfg(test)]
mod tests {
    use mes_env::Env;

    use super::*;
    use crate::quadruped::tasks::Stand;
    use crate::quadruped::tests::reward_path;
    use crate::quadruped::{PushConfig, QuadrupedConfig, Scene};
    use crate::recording::Recording;

    fn env(config: QuadrupedConfig) -> QuadrupedEnv {
        QuadrupedEnv::new(config, Box::new(Stand::new(&reward_path("stand.toml"), 0.0).unwrap())).unwrap()
    }

    fn record(env: &mut QuadrupedEnv, steps: usize) -> Recording {
        env.reset(Some(3));
        let mut r = Recorder::new(env, "test", &[("reward", "reward", "1")]).unwrap();
        r.frame(env, &[0.0]);
        for _ in 0..steps {
            let s = env.step(&[0.0; 12]);
            r.frame(env, &[s.reward]);
        }
        r.finish()
    }

    #[test]
    fn frames_hold_every_moving_shape_and_the_base_where_the_env_measures_it() {
        let mut e = env(QuadrupedConfig::default());
        let rec = record(&mut e, 10);
        let moving = rec.shapes.iter().filter(|s| s.fixed_pose.is_none()).count();
        let colliders: usize = e.world().colliders.iter().map(Vec::len).sum();
        assert_eq!(moving, colliders);
        assert_eq!(rec.shapes.iter().filter(|s| matches!(s.role, ShapeRole::Foot(_))).count(), 4);
        assert_eq!(rec.shapes.iter().filter(|s| s.role == ShapeRole::Ground).count(), 1);
        assert_eq!((rec.times.len(), rec.poses.len(), rec.contacts.len()), (11, 11, 11));
        assert!(rec.poses.iter().all(|p| p.len() == 7 * moving));
        // The base box is the first shape: its centre is the measured base position.
        let base = e.model().base_link();
        let first = rec.shapes.iter().position(|s| s.name == e.model().link_names()[base]).unwrap();
        let p = &rec.poses[10][7 * first..7 * first + 3];
        let m = e.measurement().base_pos;
        assert!((0..3).all(|i| (p[i] as f64 - m[i]).abs() < 2e-4), "{p:?} vs {m:?}");
        // Standing on four feet: every contact bit set.
        assert_eq!(rec.contacts[10], 0b1111);
        assert_eq!(rec.series[0].values[10], (m[2] * 1e4).round() / 1e4);
        assert!(rec.pushes.is_empty());
    }

    #[test]
    fn the_json_round_trips_and_bad_files_are_refused_by_field() {
        let config = QuadrupedConfig {
            pushes: PushConfig { magnitude: [30.0, 30.0], interval_s: [0.2, 0.2] },
            scene: Scene::Planks { count: 3, max_height: 0.05, seed: 1 },
            ..QuadrupedConfig::default()
        };
        let rec = record(&mut env(config), 12);
        assert!(!rec.pushes.is_empty(), "a push every 0.2 s");
        let magnitude = rec.pushes[0].impulse[0].hypot(rec.pushes[0].impulse[1]);
        assert!((magnitude - 30.0).abs() < 1e-6, "{magnitude}");
        assert_eq!(rec.shapes.iter().filter(|s| s.role == ShapeRole::Scene).count(), 3);
        let text = serde_json::to_string(&rec).unwrap();
        assert_eq!(Recording::from_json(&text, "r.json").unwrap(), rec);
        let mut short = rec.clone();
        short.poses.pop();
        let err = Recording::from_json(&serde_json::to_string(&short).unwrap(), "r.json").unwrap_err().to_string();
        assert!(err.contains("r.json") && err.contains("poses"), "{err}");
        let err = Recording::from_json(&text.replace("\"version\":1", "\"version\":9"), "r.json").unwrap_err();
        assert!(err.to_string().contains("version"), "{err}");
        let err = Recording::from_json("{\"format\":1}", "r.json").unwrap_err();
        assert!(err.to_string().contains("r.json"), "{err}");
    }
}
