//! `QuadrupedEnv`: a [`Task`] on the simulated quadruped behind mes-env's
//! [`Env`] trait, with the 25 Hz / 400 Hz loop, the named state catalogue,
//! randomisation, pushes and faults.

use std::sync::Arc;

use mes_env::{BoxSpace, Catalogue, Env, ObsLayout, Step};
use mes_pd::MultiRateLoop;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rapier3d::glamx::EulerRot;
use rapier3d::prelude::*;

use super::action_map::ActionMap;
use super::catalogue::{self, Catalogue as Columns};
use super::config::QuadrupedConfig;
use super::control_stack::TickRecord;
use super::faults::Faults;
use super::kinematics::nominal_height;
use super::model::{NUM_JOINTS, QuadrupedModel};
use super::randomisation::{DynamicsSample, Randomisation};
use super::sensors::{self, CONTACT_FORCE_THRESHOLD, Sensors, WorldPlant};
use super::task::{Measurement, ResetContext, Task};
use super::world::World;
use crate::episode::Episode;
use crate::error::SimError;

/// A quadruped task as an [`Env`]. Observations are the configured subset of
/// the catalogue (see [`QuadrupedEnv::catalogue`]); actions are 12 values in
/// [-1, 1] mapped to joint targets `nominal + scale * a`.
#[derive(Debug)]
pub struct QuadrupedEnv {
    config: QuadrupedConfig,
    model: Arc<QuadrupedModel>,
    world: World,
    episode: Episode,
    control: MultiRateLoop,
    sensors: Sensors,
    task: Box<dyn Task>,
    randomisation: Randomisation,
    /// The configured ranges, which curricula scale into `randomisation`.
    full_randomisation: Randomisation,
    /// The configured push magnitudes, which curricula override.
    configured_pushes: [f64; 2],
    faults: Faults,
    rng: Streams,
    catalogue: ObsLayout,
    layout: ObsLayout,
    columns: Vec<usize>,
    obs_space: BoxSpace,
    action_space: BoxSpace,
    full: Vec<f64>,
    m: Measurement,
    nominal_q: [f64; NUM_JOINTS],
    map: ActionMap,
    nominal_height: f64,
    phase_period_s: f64,
    start_time_s: f64,
    next_push_s: f64,
    /// The push (N s, world x and y) applied in the last step, if any.
    last_push: Option<[f64; 2]>,
    dynamics: DynamicsSample,
    /// The action after actuator faults, [-1, 1] units.
    applied: [f64; NUM_JOINTS],
    /// Every PD tick of the episode when recording ([`QuadrupedEnv::record_ticks`]).
    tick_log: Option<Vec<TickRecord>>,
}

impl QuadrupedEnv {
    /// Loads the config's URDF and builds the env around `task`.
    pub fn new(config: QuadrupedConfig, task: Box<dyn Task>) -> Result<Self, SimError> {
        config.validate()?;
        let model = Arc::new(QuadrupedModel::load(config.urdf_path())?);
        Self::with_model(config, model, task)
    }

    /// Like [`QuadrupedEnv::new`] with an already loaded robot (vector envs
    /// share one).
    pub fn with_model(
        config: QuadrupedConfig,
        model: Arc<QuadrupedModel>,
        task: Box<dyn Task>,
    ) -> Result<Self, SimError> {
        config.validate()?;
        config.control.validate(&model)?;
        let dt = 1.0 / config.control.pd_hz;
        let world = World::new(&model, &config.physics, &config.scene, dt)?;
        let nominal_q = config.control.nominal_q();
        let efforts: [f64; NUM_JOINTS] = std::array::from_fn(|i| model.joints()[i].effort);
        let control = MultiRateLoop::new(&config.control.loop_config(), &config.control.joints(&model, &efforts))?;
        let sensors = Sensors::new(config.observation.filter, config.control.pd_hz)?;
        let catalogue = catalogue::layout();
        let faults = Faults::new(&config.faults, &catalogue)?;
        let names: Vec<String> = if config.observation.vars.is_empty() {
            catalogue.names().map(str::to_owned).collect()
        } else {
            config.observation.vars.clone()
        };
        let (layout, columns) = catalogue.select(&names)?;
        let obs_space = catalogue::space(&catalogue).select(&columns)?;
        let action_space = BoxSpace::uniform(NUM_JOINTS, -1.0, 1.0)?;
        let randomisation = config.randomisation.resolve()?;
        let nominal_height = nominal_height(&model, &nominal_q);
        let phase_period_s = task.phase_period_s().unwrap_or(config.observation.phase_period_s);
        let max_steps = (config.episode_s * config.control.policy_hz).round().max(1.0) as usize;
        let episode = Episode::new(max_steps, task.term_names().len(), layout.dim());
        let links = model.link_names().len();
        let configured_pushes = config.pushes.magnitude;
        Ok(Self {
            full: vec![0.0; catalogue.dim()],
            dynamics: DynamicsSample {
                friction: config.physics.friction,
                torque_limit: efforts,
                mass_scale: vec![1.0; links],
                inertia_scale: vec![1.0; links],
            },
            map: ActionMap::new(&config.control, &model),
            config,
            model,
            world,
            episode,
            control,
            sensors,
            task,
            randomisation,
            full_randomisation: randomisation,
            configured_pushes,
            faults,
            rng: Streams::new(0),
            catalogue,
            layout,
            columns,
            obs_space,
            action_space,
            m: Measurement::default(),
            nominal_q,
            nominal_height,
            phase_period_s,
            start_time_s: 0.0,
            next_push_s: f64::INFINITY,
            last_push: None,
            applied: [0.0; NUM_JOINTS],
            tick_log: None,
        })
    }

    /// The full state catalogue (Figure 3) that `observation.vars` selects from.
    pub fn catalogue(&self) -> &ObsLayout {
        &self.catalogue
    }

    pub fn config(&self) -> &QuadrupedConfig {
        &self.config
    }

    pub fn model(&self) -> &Arc<QuadrupedModel> {
        &self.model
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn task(&self) -> &dyn Task {
        self.task.as_ref()
    }

    /// The true state after the last reset or step.
    pub fn measurement(&self) -> &Measurement {
        &self.m
    }

    /// The last action as the actuators received it (after faults).
    pub fn applied_action(&self) -> &[f64; NUM_JOINTS] {
        &self.applied
    }

    /// Keeps (or stops keeping) every PD tick's measurements and torques
    /// from the next reset on: the recording a [`ControlStack`] replays.
    ///
    /// [`ControlStack`]: super::ControlStack
    pub fn record_ticks(&mut self, on: bool) {
        self.tick_log = on.then(Vec::new);
    }

    /// The ticks recorded since the last reset (empty when not recording).
    pub fn recorded_ticks(&self) -> &[TickRecord] {
        self.tick_log.as_deref().unwrap_or(&[])
    }

    /// The catalogue columns the observation selects, in order.
    pub fn columns(&self) -> &[usize] {
        &self.columns
    }

    /// Period of the phase variable, s (the task's, else the config's).
    pub fn phase_period_s(&self) -> f64 {
        self.phase_period_s
    }

    /// What this episode's randomisation drew.
    pub fn dynamics(&self) -> &DynamicsSample {
        &self.dynamics
    }

    /// Base height at the nominal stance on flat ground, m.
    pub fn nominal_height(&self) -> f64 {
        self.nominal_height
    }

    /// Nominal joint positions (action 0), rad.
    pub fn nominal_q(&self) -> &[f64; NUM_JOINTS] {
        &self.nominal_q
    }

    /// The action mapping.
    pub fn action_map(&self) -> &ActionMap {
        &self.map
    }

    /// The action that commands joint targets `q` (rad), unclamped.
    pub fn action_for_targets(&self, q: &[f64; NUM_JOINTS]) -> [f64; NUM_JOINTS] {
        self.map.action(q)
    }

    /// One 400 Hz PD tick toward `action` ([-1, 1] units), without faults,
    /// pushes or a new observation: for benchmarks and controllers that run
    /// at the PD rate. The next [`Env::step`] measures as usual.
    pub fn pd_tick(&mut self, action: &[f64; NUM_JOINTS]) {
        let targets = self.map.targets(action);
        self.control.set_action(&targets).expect("finite targets of the right length");
        self.control.tick(&mut WorldPlant {
            world: &mut self.world,
            sensors: &mut self.sensors,
            tau: [0.0; 12],
            log: None,
        });
    }

    /// Changes the push magnitude range (N s) from the next push on, for curricula.
    pub fn set_push_magnitude(&mut self, magnitude: [f64; 2]) -> Result<(), SimError> {
        let pushes = super::push::PushConfig { magnitude, ..self.config.pushes };
        pushes.validate()?;
        self.config.pushes = pushes;
        self.configured_pushes = magnitude;
        Ok(())
    }

    /// Changes the randomisation ranges from the next reset on, for curricula.
    pub fn set_randomisation(&mut self, r: Randomisation) -> Result<(), SimError> {
        r.validate()?;
        self.randomisation = r;
        self.full_randomisation = r;
        Ok(())
    }

    /// The base push (impulse, N s, along world x and y) the last step
    /// applied, if it applied one.
    pub fn last_push(&self) -> Option<[f64; 2]> {
        self.last_push
    }

    /// The task, mutably (curricula change its weights).
    pub fn task_mut(&mut self) -> &mut dyn Task {
        self.task.as_mut()
    }

    fn schedule_push(&mut self) {
        self.next_push_s = if self.config.pushes.enabled() {
            self.m.time_s - self.start_time_s + self.config.pushes.next_interval(&mut self.rng.pushes)
        } else {
            f64::INFINITY
        };
    }

    /// Refreshes the measurement and the full catalogue vector from the world.
    fn measure(&mut self) {
        let raw = *self.sensors.raw();
        let pose = self.world.base_pose();
        let inv = pose.rotation.inverse();
        let (yaw, pitch, roll) = pose.rotation.to_euler(EulerRot::ZYX);
        let m = &mut self.m;
        m.time_s = self.start_time_s + self.episode.steps as f64 / self.config.control.policy_hz;
        let angle = std::f64::consts::TAU * m.time_s / self.phase_period_s;
        m.phase = [angle.sin(), angle.cos()];
        let t = pose.translation;
        m.base_pos = [t.x as f64, t.y as f64, t.z as f64];
        m.roll_pitch = [roll as f64, pitch as f64];
        m.yaw = yaw as f64;
        m.lin_vel = raw.lin_vel;
        m.ang_vel = raw.ang_vel;
        m.gravity = raw.gravity;
        // Joint velocities, torques and contact forces as the robot measures
        // them: low-pass filtered (section 3.2.1). Unfiltered, the impulse
        // solver's joint jitter (docs/PERFORMANCE.md) would dominate the
        // velocity and contact terms of the rewards.
        let f = self.sensors.filtered();
        let mut qdot_raw = [0.0; NUM_JOINTS];
        self.world.joint_state(&mut m.q, &mut qdot_raw);
        m.qdot.copy_from_slice(self.control.observation().1);
        m.torque.copy_from_slice(&f[sensors::TORQUE]);
        for (out, p) in m.foot_pos.iter_mut().zip(self.world.foot_positions()) {
            let r = inv * (p - t);
            *out = [r.x as f64, r.y as f64, r.z as f64];
        }
        m.foot_force.copy_from_slice(&f[sensors::FOOT_FORCE]);
        m.foot_contact = m.foot_force.map(|f| f > CONTACT_FORCE_THRESHOLD);
        m.contacts = self.world.contacts();

        let (q, qdot) = self.control.observation();
        let cols = Columns {
            lin_vel: &f[sensors::LIN_VEL],
            ang_vel: &f[sensors::ANG_VEL],
            gravity: &f[sensors::GRAVITY],
            phase: &m.phase,
            q,
            qdot,
            torque: &f[sensors::TORQUE],
            foot_contact: &m.foot_contact.map(|c| c as u8 as f64),
            foot_force: &f[sensors::FOOT_FORCE],
            height: f[sensors::HEIGHT],
            prev_action: &m.action,
            q_offset: &self.nominal_q,
        };
        cols.write(&mut self.full);
        self.faults.apply_sensor(&mut self.full, &mut self.rng.sensor_faults);
    }

    fn observation(&mut self) -> Vec<f32> {
        let obs: Vec<f32> = self.columns.iter().map(|&c| self.full[c] as f32).collect();
        self.episode.observed(obs)
    }

    fn unstable_step(&mut self) -> Step {
        self.episode.unstable(self.task.term_names())
    }

    fn joint_pos_action_units(&self) -> Vec<f32> {
        let (q, _) = self.control.observation();
        let q: [f64; NUM_JOINTS] = q.try_into().expect("12 joints");
        self.map.action(&q).iter().map(|&a| a as f32).collect()
    }
}

impl Catalogue for QuadrupedEnv {
    fn layout(&self) -> &ObsLayout {
        &self.layout
    }
}

impl Env for QuadrupedEnv {
    fn observation_space(&self) -> &BoxSpace {
        &self.obs_space
    }

    fn action_space(&self) -> &BoxSpace {
        &self.action_space
    }

    fn reset(&mut self, seed: Option<u64>) -> Vec<f32> {
        if let Some(seed) = seed {
            self.rng = Streams::new(seed);
        }
        // A fresh world per episode: rapier keeps contact caches, warm-start
        // impulses and island orderings across steps, so reusing one would make
        // an episode depend on the ones before it (and on an explosion).
        let dt = 1.0 / self.config.control.pd_hz;
        self.world = World::new(&self.model, &self.config.physics, &self.config.scene, dt)
            .expect("the same config built this world before");
        self.episode.dead = false;
        self.last_push = None;
        if let Some(log) = self.tick_log.as_mut() {
            log.clear();
        }
        let efforts: [f64; NUM_JOINTS] = std::array::from_fn(|i| self.model.joints()[i].effort);
        let links = self.model.link_names().len();
        self.dynamics =
            self.randomisation.sample(&mut self.rng.dynamics, self.config.physics.friction, &efforts, links);
        self.world.set_mass_scales(&self.dynamics.mass_scale, &self.dynamics.inertia_scale);
        self.world.set_friction(self.dynamics.friction);
        let joints = self.config.control.joints(&self.model, &self.dynamics.torque_limit);
        self.control =
            MultiRateLoop::new(&self.config.control.loop_config(), &joints).expect("validated at construction");
        let ctx = ResetContext { model: &self.model, nominal_q: &self.nominal_q, nominal_height: self.nominal_height };
        // Reference starts may put two legs into each other: draw again (the
        // last draw stands after 20 tries; its episode then ends at once).
        let mut state = self.task.initial_state(&mut self.rng.task, &ctx);
        for _ in 0..20 {
            self.world.set_state(&state);
            self.world.refresh_contacts();
            if !self.world.contacts().self_collision {
                break;
            }
            state = self.task.initial_state(&mut self.rng.task, &ctx);
        }
        self.start_time_s = self.task.start_time_s();
        self.world.set_state(&state);
        self.world.refresh_contacts();
        self.sensors.reset(&self.world);
        self.control.reset(&mut WorldPlant {
            world: &mut self.world,
            sensors: &mut self.sensors,
            tau: [0.0; 12],
            log: None,
        });
        self.episode.steps = 0;
        let a = self.action_for_targets(&state.q).map(|a| a.clamp(-1.0, 1.0));
        self.m.action = a;
        self.m.prev_action = a;
        self.episode.terms.fill(0.0);
        self.measure();
        self.schedule_push();
        self.observation()
    }

    fn begin_epoch(&mut self, epoch: usize) {
        // From the configured values, every stage up to `epoch` in order, so a
        // resumed run lands where an uninterrupted one is.
        let (mut pushes, mut randomisation, mut regularisation) = (self.configured_pushes, 1.0, 1.0);
        for stage in self.config.curriculum.iter().filter(|s| s.from_epoch <= epoch) {
            pushes = stage.push_magnitude.unwrap_or(pushes);
            randomisation = stage.randomisation_scale.unwrap_or(randomisation);
            regularisation = stage.regularisation_scale.unwrap_or(regularisation);
        }
        self.config.pushes.magnitude = pushes;
        self.randomisation = self.full_randomisation.scaled(randomisation);
        self.task.set_regularisation_scale(regularisation);
    }

    fn step(&mut self, action: &[f32]) -> Step {
        assert_eq!(action.len(), NUM_JOINTS, "action length");
        if self.episode.refuses(action) {
            return self.unstable_step();
        }
        // Eq. 5 pulls mu(s_t) towards q_t: the positions the action was chosen on.
        let q_t = self.joint_pos_action_units();
        self.m.prev_action = self.m.action;
        let mut a: [f64; NUM_JOINTS] = std::array::from_fn(|i| (action[i] as f64).clamp(-1.0, 1.0));
        self.m.action = a;
        self.faults.apply_actuator(&mut a, &mut self.rng.actuator_faults);
        self.applied = a;
        let targets = self.map.targets(&a);
        self.last_push = None;
        if self.m.time_s - self.start_time_s >= self.next_push_s {
            let [x, y] = self.config.pushes.draw(&mut self.rng.pushes);
            self.world.push_base(Vector::new(x as Real, y as Real, 0.0));
            self.last_push = Some([x, y]);
            self.schedule_push();
        }
        let log = self.tick_log.as_mut();
        let mut plant = WorldPlant { world: &mut self.world, sensors: &mut self.sensors, tau: [0.0; 12], log };
        self.control.policy_step(&mut plant, &targets).expect("finite targets of the right length");
        self.episode.steps += 1;
        if self.world.exploded() {
            return self.unstable_step();
        }
        self.measure();
        if self.full.iter().any(|x| !x.is_finite()) {
            return self.unstable_step();
        }
        let outcome = self.task.evaluate(&self.m, &mut self.episode.terms);
        let obs = self.observation();
        self.episode.step(obs, outcome.reward, outcome.terminated, self.task.term_names(), q_t)
    }
}

/// One random stream per purpose, all from the reset seed: turning on a
/// fault or pushes leaves the dynamics and starts of every episode as they
/// were (section 5.5 compares policies on the same episodes).
#[derive(Clone, Debug)]
struct Streams {
    dynamics: ChaCha8Rng,
    task: ChaCha8Rng,
    pushes: ChaCha8Rng,
    sensor_faults: ChaCha8Rng,
    actuator_faults: ChaCha8Rng,
}

impl Streams {
    fn new(seed: u64) -> Self {
        let stream = |k| {
            let mut r = ChaCha8Rng::seed_from_u64(seed);
            r.set_stream(k);
            r
        };
        Self {
            dynamics: stream(1),
            task: stream(2),
            pushes: stream(3),
            sensor_faults: stream(4),
            actuator_faults: stream(5),
        }
    }
}
