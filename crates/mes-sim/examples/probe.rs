use mes_env::Env;
use mes_sim::tasks::Stand;
use mes_sim::*;
use std::path::PathBuf;

fn main() {
    let args: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let reward = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/rewards/stand.toml");
    let mut cfg = QuadrupedConfig { episode_s: 30.0, ..QuadrupedConfig::default() };
    if args.len() > 6 {
        cfg.physics.substeps = args[6] as usize;
    }
    if args.len() > 7 && args[7] > 0.0 {
        cfg.physics.joint_model = JointModel::Multibody;
    }
    let mut env = QuadrupedEnv::new(cfg, Box::new(Stand::new(&reward, 0.0).unwrap())).unwrap();
    let mut tc = TrotConfig::default();
    if !args.is_empty() {
        tc.velocity = args[0];
        tc.raibert_gain = args[1];
        tc.attitude_gain = args[2];
        tc.lead_s = args[3];
        tc.swing_height = args[4];
        tc.period_s = args[5];
    }
    if args.len() > 8 {
        tc.velocity_integral_gain = args[8];
    }
    let mut ctrl = BaselineTrot::new(env.model(), tc).unwrap();
    env.reset(Some(0));
    let mut fell = false;
    let mut x0 = 0.0;
    let mut clipped = 0;
    for k in 0..500 {
        let q = ctrl.targets(env.measurement());
        let a = env.action_for_targets(&q);
        if a.iter().any(|v| v.abs() > 1.0) {
            clipped += 1;
        }
        let a: Vec<f32> = a.iter().map(|&v| v.clamp(-1.0, 1.0) as f32).collect();
        let s = env.step(&a);
        let m = env.measurement();
        if k == 50 {
            x0 = m.base_pos[0];
        }
        if k % 50 == 0 {
            println!(
                "t {:.1} pos {:.2?} v {:.2?} rpy {:.2?} {:.2} h {:.3} contacts {:?} plan {:?}",
                m.time_s,
                m.base_pos,
                m.lin_vel,
                m.roll_pitch,
                m.yaw,
                m.base_pos[2],
                m.foot_contact,
                ctrl.planned_contacts(ctrl.phase(m.time_s))
            );
        }
        if s.terminated || m.base_pos[2] < 0.25 || m.contacts.non_foot_links_on_scene != 0 {
            fell = true;
            println!("fell at {k}: {:?}", m.contacts);
            let pw = env.world().physics();
            for pair in pw.narrow_phase.contact_pairs() {
                let (a, b) = (pw.colliders[pair.collider1].user_data, pw.colliders[pair.collider2].user_data);
                if pair.manifolds().iter().any(|m| m.points.iter().any(|p| p.dist <= 0.0)) {
                    let n = |u: u128| {
                        if u == 0 { "scene".to_string() } else { env.model().link_names()[(u - 1) as usize].clone() }
                    };
                    println!("  {} - {}", n(a), n(b));
                }
            }
            break;
        }
    }
    let m = env.measurement();
    println!("fell {fell} vmean {:.3} clipped {clipped}", (m.base_pos[0] - x0) / (m.time_s - 2.0));
}
