//! State selection end to end on a small budget: SAC learns Pendulum with
//! 10 random inputs appended, and Algorithm 2 on its value function keeps
//! cos, sin and theta-dot and rejects every random input (section 5.2).

use mes_env::{Catalogue, Pendulum, RandomInputs};
use mes_sac::{SacConfig, TrainConfig, Trainer, eval_seed, evaluate_policy_states};
use mes_statesel::{MlpValue, StateSelConfig, run_algorithm2};

fn env() -> RandomInputs<mes_env::TimeLimit<Pendulum>> {
    RandomInputs::new(Pendulum::v1(), 10).unwrap()
}

#[test]
fn random_inputs_are_not_required_after_a_short_training() {
    // f32, as configs/statesel/pendulum-random10.toml: this 3-epoch budget
    // was set in f32 (in bf16 one random input, relevant in 11 % of the
    // states, is kept).
    let precision = mes_nn::Precision::F32;
    let mut sac = SacConfig::default();
    (sac.hidden, sac.batch_size, sac.precision) = (vec![64, 64], 128, precision);
    let mut train = TrainConfig::default();
    (train.seed, train.epochs, train.eval_every, train.progress) = (1, 3, 0, false);
    let out = std::env::temp_dir().join(format!("mes-it-statesel-{}", std::process::id()));
    let mut trainer = Trainer::new(sac, train, Box::new(env()), Box::new(env()), &out, String::new()).unwrap();
    trainer.run().unwrap();

    let mut rollout_env = env();
    let layout = rollout_env.layout().clone();
    let mut states = Vec::new();
    let seeds: Vec<u64> = (0..3).map(|i| eval_seed(1, 100 + i)).collect();
    evaluate_policy_states(trainer.sac().actor(), &mut rollout_env, &seeds, 1000, &mut states);
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../configs/statesel/pendulum-random10.toml"))
            .unwrap();
    let table: toml::Table = toml::from_str(&text).unwrap();
    let config: StateSelConfig = table["statesel"].clone().try_into().unwrap();
    let config = StateSelConfig { measured_states: 300, ..config };
    let mut value = MlpValue::new(trainer.sac().value_net().unwrap().clone()).unwrap();
    let report = run_algorithm2(&config, &mut value, &states, &layout, &mut mes_nn::seeded_rng(7)).unwrap();
    assert_eq!(report.required_vars(), ["cos_theta", "sin_theta", "theta_dot"], "{:#?}", report.vars);
    std::fs::remove_dir_all(&out).unwrap();
}
