//! Open-loop get-up scripts from the gait-recovery task's fallen starts:
//! which starts does each script bring upright (tilt <= 20 deg, base >= 0.35 m)?
//! `SCRIPT=nominal|tuck|roll`.

use std::path::PathBuf;

use mes_env::Env;
use mes_sim::tasks::GaitRecovery;
use mes_sim::{QuadrupedConfig, QuadrupedEnv};

fn main() {
    let reward = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/rewards/gait_recovery.toml");
    let mut config = QuadrupedConfig::default();
    config.episode_s = 6.0;
    let mut env = QuadrupedEnv::new(config, Box::new(GaitRecovery::new(&reward).expect("reward"))).expect("env");
    let script = std::env::var("SCRIPT").unwrap_or_else(|_| "nominal".into());
    let roll_sign: f64 = std::env::var("SIGN").ok().and_then(|s| s.parse().ok()).unwrap_or(1.0);
    let mut ok = 0;
    for seed in 0..30 {
        env.reset(Some(seed));
        let g0 = env.measurement().gravity;
        if std::env::var("WHY").is_ok() {
            let q = env.measurement().q;
            let model = env.model();
            let legs: Vec<_> = (0..4).map(|l| mes_sim::kinematics::LegGeometry::new(model, l).unwrap()).collect();
            for (l, g) in legs.iter().enumerate() {
                let lq = [q[3 * l], q[3 * l + 1], q[3 * l + 2]];
                eprintln!(
                    "seed {seed} leg {l}: q {lq:.2?} hip {:.2?} knee {:.2?} foot {:.2?}",
                    g.hip,
                    g.knee(lq),
                    g.forward(lq)
                );
            }
        }
        let start = if g0[2] < -0.9 {
            "prone"
        } else if g0[2] > 0.9 {
            "supine"
        } else {
            "side"
        };
        let mut upright_run = 0;
        let mut done_at = None;
        let mut ret = 0.0;
        let mut steps = 0;
        for k in 0..150 {
            steps = k + 1;
            let t = k as f64 / 25.0;
            let g = env.measurement().gravity;
            let mut q = *env.nominal_q();
            if let Some(spec) = script.strip_prefix("pose:") {
                // `pose:haaL,hfeL,kfeL;haaR,hfeR,kfeR[;seconds]`: held, then the nominal stance.
                let parts: Vec<Vec<f64>> =
                    spec.split(';').map(|p| p.split(',').map(|v| v.parse().expect("number")).collect()).collect();
                let hold = parts.get(2).map_or(2.0, |p| p[0]);
                if t < hold {
                    for leg in 0..4 {
                        let side = &parts[leg % 2];
                        q[3 * leg..3 * leg + 3].copy_from_slice(&side[..3]);
                    }
                }
            }
            match script.as_str() {
                "tuck" if t < 1.0 => {
                    for leg in 0..4 {
                        q[3 * leg + 1] = 1.6;
                        q[3 * leg + 2] = -2.6;
                    }
                }
                "roll" if g[2] > -0.7 => {
                    // Legs of the side that is up swing over the body; the
                    // down side's legs push outwards.
                    let up_left = g[1] * roll_sign < 0.0;
                    for leg in 0..4 {
                        let left = leg % 2 == 0;
                        q[3 * leg] = if left == up_left { -0.72 } else { 0.72 } * if left { 1.0 } else { -1.0 };
                        q[3 * leg + 1] = if left == up_left { 2.4 } else { -1.2 };
                        q[3 * leg + 2] = if left == up_left { -0.3 } else { -0.2 };
                    }
                }
                _ => {}
            }
            let a: Vec<f32> = env.action_for_targets(&q).iter().map(|a| a.clamp(-1.0, 1.0) as f32).collect();
            let s = env.step(&a);
            ret += s.reward;
            let m = env.measurement();
            let tilt = (-m.gravity[2]).clamp(-1.0, 1.0).acos().to_degrees();
            if tilt <= 20.0 && m.base_pos[2] >= 0.35 {
                upright_run += 1;
                if upright_run == 25 && done_at.is_none() {
                    done_at = Some(t - 0.96);
                }
            } else {
                upright_run = 0;
            }
            if s.terminated && std::env::var("WHY").is_ok() {
                let c = &env.measurement().contacts;
                eprintln!(
                    "seed {seed}: ended at step {k}: unstable {}, legs_collide {}, self_collision {}",
                    s.info.unstable, c.legs_collide, c.self_collision
                );
            }
            if s.terminated || s.truncated {
                break;
            }
        }
        let m = env.measurement();
        let tilt = (-m.gravity[2]).clamp(-1.0, 1.0).acos().to_degrees();
        if done_at.is_some() {
            ok += 1;
        }
        println!(
            "seed {seed:2} {start:6}: upright at {done_at:?}, {steps} steps, end height {:.2} tilt {tilt:5.1}, return {ret:.1}, g0 {:?}",
            m.base_pos[2],
            g0.map(|v| (v * 100.0).round() / 100.0)
        );
    }
    println!("{script}: {ok}/30 upright");
}
