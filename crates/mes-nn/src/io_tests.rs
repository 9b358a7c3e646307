use std::path::Path;

use super::*;
use crate::{Activation, MultiExpertConfig, seeded_rng};

fn mela() -> MelaNet<f32> {
    let config = MultiExpertConfig {
        obs_dim: 6,
        gate: MlpConfig {
            sizes: vec![6, 8, 2],
            hidden: Activation::Relu,
            output: Activation::Identity,
            norm: Default::default(),
        },
        gate_inputs: (0..6).collect(),
        expert: MlpConfig {
            sizes: vec![3, 8, 2],
            hidden: Activation::Tanh,
            output: Activation::Tanh,
            norm: Default::default(),
        },
        expert_inputs: vec![vec![0, 1, 2], vec![3, 4, 5]],
    };
    MelaNet::new(&config, &mut seeded_rng(1)).unwrap()
}

const P: &str = "net.safetensors";

#[test]
fn round_trips_every_kind_exactly() {
    let mlp = Mlp::<f32>::new(MlpConfig::paper(5, 3), &mut seeded_rng(2)).unwrap();
    assert_eq!(load_bytes::<Mlp>(&save_bytes(&mlp, &[]).unwrap(), Path::new(P)).unwrap(), mlp);
    let m = mela();
    assert_eq!(load_bytes::<MelaNet>(&save_bytes(&m, &[]).unwrap(), Path::new(P)).unwrap(), m);
    let moe = MoeNet::from_parts(6, m.gate().clone(), m.experts().to_vec(), m.expert_inputs().to_vec()).unwrap();
    assert_eq!(load_bytes::<MoeNet>(&save_bytes(&moe, &[]).unwrap(), Path::new(P)).unwrap(), moe);
}

#[test]
fn names_and_metadata_follow_the_documented_scheme() {
    let bytes = save_bytes(&mela(), &[]).unwrap();
    let file = SafeTensors::deserialize(&bytes).unwrap();
    assert_eq!(file.tensor("expert.1.layers.1.weight").unwrap().shape(), &[8, 2]);
    assert_eq!(file.tensor("gate.layers.0.bias").unwrap().shape(), &[1, 8]);
    let (_, header) = SafeTensors::read_metadata(&bytes).unwrap();
    let meta = header.metadata().clone().unwrap();
    assert_eq!(meta["kind"], "mela");
    assert!(meta["config"].contains("\"expert_inputs\":[[0,1,2],[3,4,5]]"), "{}", meta["config"]);
}

#[test]
fn a_shape_mismatch_names_the_tensor_and_both_shapes() {
    let small = Mlp::<f32>::new(MlpConfig::paper(5, 3), &mut seeded_rng(3)).unwrap();
    let mut wide = Mlp::<f32>::new(MlpConfig::paper(7, 3), &mut seeded_rng(4)).unwrap();
    let err = load_params_into(&mut wide, &save_bytes(&small, &[]).unwrap(), Path::new(P)).unwrap_err();
    let text = err.to_string();
    assert!(text.contains("layers.0.weight") && text.contains("[5, 256]") && text.contains("[7, 256]"), "{text}");
    assert!(text.contains(P));
}

#[test]
fn missing_or_unexpected_tensors_and_wrong_kind_are_errors() {
    let shallow = Mlp::<f32>::new(
        MlpConfig {
            sizes: vec![5, 3],
            hidden: Activation::Relu,
            output: Activation::Identity,
            norm: Default::default(),
        },
        &mut seeded_rng(5),
    )
    .unwrap();
    let mut deep = Mlp::<f32>::new(MlpConfig::paper(5, 3), &mut seeded_rng(6)).unwrap();
    let err = load_params_into(&mut deep, &save_bytes(&shallow, &[]).unwrap(), Path::new(P)).unwrap_err();
    assert!(matches!(err, NnError::TensorShape { .. } | NnError::MissingTensor { .. }), "{err}");
    let err = load_params_into(&mut shallow.clone(), &save_bytes(&deep, &[]).unwrap(), Path::new(P)).unwrap_err();
    assert!(err.to_string().contains("unexpected tensor `layers.1.bias`"), "{err}");
    let err = load_bytes::<MelaNet>(&save_bytes(&deep, &[]).unwrap(), Path::new(P)).unwrap_err();
    assert!(err.to_string().contains("kind is `mlp`, expected `mela`"), "{err}");
}

#[test]
fn truncated_or_garbage_files_are_errors_not_panics() {
    let bytes = save_bytes(&mela(), &[]).unwrap();
    for cut in [0, 4, 8, 20, bytes.len() / 2, bytes.len() - 1] {
        let err = load_bytes::<MelaNet>(&bytes[..cut], Path::new(P)).unwrap_err();
        assert!(matches!(err, NnError::Format { .. }), "cut at {cut}: {err}");
    }
    let mut corrupt = bytes.clone();
    corrupt[10] = b'!';
    assert!(load_bytes::<MelaNet>(&corrupt, Path::new(P)).is_err());
}

#[test]
fn save_is_atomic_and_refuses_non_finite_weights() {
    let dir = std::env::temp_dir().join(format!("mes-nn-io-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("mela.safetensors");
    let net = mela();
    save(&net, &path).unwrap();
    assert!(!dir.join("mela.safetensors.tmp").exists());
    assert_eq!(load::<MelaNet>(&path).unwrap(), net);
    let mut bad = net.clone();
    bad.params_mut()[3].data_mut()[0] = f32::NAN;
    assert!(matches!(save(&bad, &path), Err(NnError::NonFinite { .. })));
    assert_eq!(load::<MelaNet>(&path).unwrap(), net, "the good file was overwritten");
    let missing = load::<MelaNet>(&dir.join("nope.safetensors")).unwrap_err();
    assert!(missing.to_string().contains("nope.safetensors"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Found by `tests/fuzz.rs`: a config whose sizes the file cannot hold was
/// built first, and a multi-terabyte allocation aborted the process.
#[test]
fn a_config_bigger_than_the_file_is_an_error_not_an_abort() {
    let mlp = Mlp::<f32>::new(MlpConfig::paper(5, 3), &mut seeded_rng(7)).unwrap();
    let huge = r#"{"sizes":[5,1000000,1000000,3],"hidden":"relu","output":"identity"}"#;
    let past_usize = r#"{"sizes":[5,4294967296,4294967296,3],"hidden":"relu","output":"identity"}"#;
    for (config, need) in [(huge, "1000010000003"), (past_usize, "over 2^64")] {
        let bytes = save_bytes(&mlp, &[("config", config)]).unwrap();
        let err = load_bytes::<Mlp>(&bytes, Path::new(P)).unwrap_err().to_string();
        assert!(err.starts_with(&format!("{P}: bad metadata: config: the MLP's sizes")), "{err}");
        assert!(err.contains(need) && err.contains("more than the file's 68099"), "{err}");
    }
    // The same for each part of a MELA or MoE net: the budget is shared.
    let m = mela();
    let config = m.config_json().replace(r#""sizes":[3,8,2]"#, r#""sizes":[3,100000000,2]"#);
    assert_ne!(config, m.config_json(), "the test grows an expert");
    let err = load_bytes::<MelaNet>(&save_bytes(&m, &[("config", &config)]).unwrap(), Path::new(P)).unwrap_err();
    assert!(err.to_string().contains("expert 0's sizes [3, 100000000, 2]"), "{err}");
}

#[test]
fn the_same_weights_give_the_same_bytes() {
    // The metadata's order used to follow a HashMap's random state: two
    // saves of one network differed (8 tries make a random order show).
    let net = mela();
    let first = save_bytes(&net, &[("epoch", "3"), ("note", "x")]).unwrap();
    for _ in 0..8 {
        assert_eq!(save_bytes(&net, &[("epoch", "3"), ("note", "x")]).unwrap(), first);
    }
    let t = Tensor::<f32>::zeros(2, 3);
    let named = [("a".to_string(), &t), ("b".to_string(), &t)];
    let meta = [("k1", "v1"), ("k2", "v2"), ("k3", "v3")];
    let first = tensors_to_bytes(&named, &meta).unwrap();
    for _ in 0..8 {
        assert_eq!(tensors_to_bytes(&named, &meta).unwrap(), first);
    }
    // And they still read back.
    let back: MelaNet<f32> = load_bytes(&save_bytes(&net, &[]).unwrap(), std::path::Path::new("x")).unwrap();
    assert_eq!(back.params()[0].data(), net.params()[0].data());
}
