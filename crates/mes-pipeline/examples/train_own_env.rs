//! Train SAC on your own environment: implement `mes_env::Env` for it,
//! hand it to `mes_sac::Trainer`, and save the actor it learns.
//!
//!     cargo run --release --example train_own_env
//!
//! The toy task: a point on a line must reach a goal drawn at each reset.

use mes_env::{BoxSpace, Env, Step, TimeLimit};
use mes_nn::{Rng, seeded_rng};
use mes_sac::{SacConfig, TrainConfig, Trainer, eval_seed, mean_std};
use rand::RngExt;

/// Observation `[x, goal]`, action a velocity in [-1, 1], reward `-|x - goal|`.
struct Reach {
    x: f64,
    goal: f64,
    rng: Rng,
    obs_space: BoxSpace,
    action_space: BoxSpace,
}

impl Reach {
    const MAX_STEP: f64 = 0.2;

    fn new() -> Self {
        let space = |n| BoxSpace::uniform(n, -1.0, 1.0).expect("valid bounds");
        Reach { x: 0.0, goal: 0.0, rng: seeded_rng(0), obs_space: space(2), action_space: space(1) }
    }

    fn obs(&self) -> Vec<f32> {
        vec![self.x as f32, self.goal as f32]
    }
}

impl Env for Reach {
    fn observation_space(&self) -> &BoxSpace {
        &self.obs_space
    }

    fn action_space(&self) -> &BoxSpace {
        &self.action_space
    }

    // `Some(seed)` must fix the episode: evaluation reuses its seeds.
    fn reset(&mut self, seed: Option<u64>) -> Vec<f32> {
        if let Some(seed) = seed {
            self.rng = seeded_rng(seed);
        }
        (self.x, self.goal) = (self.rng.random_range(-1.0..1.0), self.rng.random_range(-1.0..1.0));
        self.obs()
    }

    fn step(&mut self, action: &[f32]) -> Step {
        let a = f64::from(action[0]).clamp(-1.0, 1.0);
        self.x = (self.x + Self::MAX_STEP * a).clamp(-1.0, 1.0);
        // Reaching the goal does not end the episode: the time limit does (a
        // truncation, so SAC still bootstraps the value there).
        Step { obs: self.obs(), reward: -(self.x - self.goal).abs(), ..Step::default() }
    }
}

const EPISODE_STEPS: usize = 25;

fn reach() -> Box<dyn Env> {
    Box::new(TimeLimit::new(Reach::new(), EPISODE_STEPS).expect("positive limit"))
}

/// The return of the best possible controller (full speed to the goal) on
/// the trainer's evaluation episodes: what SAC should approach.
fn optimal_return(seed: u64, episodes: u64) -> f64 {
    let mut env = reach();
    let returns: Vec<f64> = (0..episodes)
        .map(|i| {
            let mut obs = env.reset(Some(eval_seed(seed, i)));
            let mut total = 0.0;
            for _ in 0..EPISODE_STEPS {
                let a = ((obs[1] - obs[0]) / Reach::MAX_STEP as f32).clamp(-1.0, 1.0);
                let st = env.step(&[a]);
                total += st.reward;
                obs = st.obs;
            }
            total
        })
        .collect();
    mean_std(&returns).0
}

fn main() -> Result<(), mes_sac::SacError> {
    // Small networks and a learning rate above SB3's: a 2-D task needs no more.
    // (Both configs are `#[non_exhaustive]`: start from the defaults and set
    // fields, so that a field added later leaves this code compiling.)
    let mut sac = SacConfig::default();
    sac.hidden = vec![64, 64];
    sac.lr = 1e-3;
    sac.batch_size = 128;
    sac.learning_starts = 500;
    // One thread (results are the same with two); no checkpoints until the end.
    let mut train = TrainConfig::default();
    train.epochs = 6;
    train.steps_per_epoch = 1000;
    train.eval_episodes = 20;
    train.checkpoint_every = 0;
    train.checkpoint_replay = false;
    train.progress = false;
    train.threads = 1;
    let out = std::env::temp_dir().join("mes-example-train-own-env");
    let _ = std::fs::remove_dir_all(&out);
    // Training and evaluation each get their own env instance.
    let mut trainer = Trainer::new(sac, train.clone(), reach(), reach(), &out, String::new())?;

    let (before, _) = trainer.evaluate(train.eval_episodes);
    println!("untrained policy: eval return {before:8.2}");
    for _ in 0..train.epochs {
        // `Trainer::run` does all epochs with checkpoints; one at a time shows the curve.
        let row = trainer.run_epoch()?;
        let (mean, std) = (row.eval_return_mean.unwrap_or(f64::NAN), row.eval_return_std.unwrap_or(f64::NAN));
        println!(
            "epoch {}: {:5} env steps, eval return {mean:8.2} +- {std:5.2}, alpha {:.3}, {:.0} updates/s",
            row.epoch, row.env_steps, row.alpha, row.updates_per_s
        );
    }
    let (after, _) = trainer.evaluate(train.eval_episodes);
    let best = optimal_return(train.seed, train.eval_episodes as u64);
    println!("trained policy:   eval return {after:8.2} (the optimal controller: {best:.2})");

    // The actor alone, for `mes_sac::PolicyNet::load("mlp", ..)` later.
    let path = out.join("actor.safetensors");
    trainer.sac().actor().save(&path)?;
    println!("actor saved to {}", path.display());
    Ok(())
}
