//! mes-reward's shipped rewards evaluated like a training step would: the
//! evaluation and its log entries do not allocate.

use std::path::Path;

use mes_reward::{ImitationInputs, Reward, TermInput};

use crate::alloc::allocations_during;

fn locomotion() -> Reward {
    Reward::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/rewards/locomotion.toml")).unwrap()
}

#[test]
fn evaluating_a_reward_does_not_allocate() {
    let reward = locomotion();
    let mut breakdown = reward.breakdown();
    let (gravity, q) = ([0.0, 0.0, -1.0], [0.2; 12]);
    let names = ["x_vel", "y_vel", "z_vel", "z_pos", "gravity", "reg_joint_velocity", "reg_joint_torque"];
    let order: Vec<usize> = names.iter().map(|n| reward.task().index_of(n).unwrap()).collect();
    assert_eq!(order, [0, 1, 2, 3, 4, 5, 6], "inputs below follow the file's term order");
    let task = [
        TermInput::Residual { desired: &[0.8], current: &[0.7] },
        TermInput::Residual { desired: &[0.0], current: &[0.05] },
        TermInput::Residual { desired: &[0.0], current: &[0.0] },
        TermInput::Residual { desired: &[0.45], current: &[0.43] },
        TermInput::Residual { desired: &gravity, current: &[0.05, 0.0, -0.998] },
        TermInput::Residual { desired: &[0.0; 12], current: &[1.0; 12] },
        TermInput::Residual { desired: &[0.0; 12], current: &[5.0; 12] },
    ];
    let frame = ImitationInputs {
        q_ref: &q,
        q: &[0.25; 12],
        qdot_ref: &[0.0; 12],
        qdot: &[0.5; 12],
        eef_ref: &[0.1; 12],
        eef: &[0.11; 12],
        contact_ref: &[true, false, false, true],
        contact: &[true, false, false, true],
    };
    let mut total = 0.0;
    let mut logged = 0.0;
    let n = allocations_during(|| {
        for _ in 0..100 {
            total = reward.evaluate(&task, Some(&frame), &mut breakdown).unwrap();
            logged = reward.log_entries(&breakdown).map(|(_, v)| v).sum();
        }
    });
    assert_eq!(n, 0, "reward evaluation allocated");
    assert!(total > 0.0 && total <= reward.max_total(), "{total}");
    assert!(logged > total, "the log holds the total and every part: {logged}");
}
