//! Fuzzes the checkpoint readers (`load_bytes` for MLP, MELA and MoE
//! networks, `tensors_from_bytes` for optimiser and replay files) with
//! mutations of a shipped actor (`assets/experts/trot/actor.safetensors`) and
//! of small seeded MELA and MoE files: no panic, no hang, no abort on a huge
//! allocation, every failure an error naming the file; a network that loads
//! runs. `MES_FUZZ_CASES` sets the case count (see mes-reward's
//! `tests/support/mutate.rs`).
//!
//! Three mutators: raw bytes (nine positions in ten inside the 8-byte length
//! and the JSON header, since mutated weights are still weights); the header
//! as text, re-prefixed with its new length; and the header as JSON, one
//! field changed (the network config's text, a shape or offset, a dtype, an
//! entry dropped or copied) so the mutation gets past the JSON parser to the
//! shapes, the offsets and the network config.

use super::mutate;

use std::path::Path;

use mes_nn::{
    Activation, MelaNet, MelaWorkspace, Mlp, MlpConfig, MlpWorkspace, MoeBlend, MoeNet, MoeWorkspace,
    MultiExpertConfig, Network, Persist, load_bytes, save_bytes, seeded_rng, tensors_from_bytes,
};
use rand::RngExt;

const FILE: &str = "fuzz.safetensors";

fn actor() -> Vec<u8> {
    std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/experts/trot/actor.safetensors")).unwrap()
}

fn config() -> MultiExpertConfig {
    MultiExpertConfig {
        obs_dim: 6,
        gate: MlpConfig {
            sizes: vec![6, 8, 2],
            hidden: Activation::Relu,
            output: Activation::Identity,
            norm: Default::default(),
        },
        gate_inputs: (0..6).collect(),
        expert: MlpConfig {
            sizes: vec![3, 8, 4],
            hidden: Activation::Tanh,
            output: Activation::Identity,
            norm: Default::default(),
        },
        expert_inputs: vec![vec![0, 1, 2], vec![3, 4, 5]],
    }
}

/// `(8-byte length, header)` split of a safetensors file.
fn header_len(bytes: &[u8]) -> usize {
    u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize
}

/// Raw bytes a quarter of the time, the header's text a quarter, its JSON half.
fn mutated(rng: &mut mutate::Rng, file: &[u8]) -> Vec<u8> {
    let n = header_len(file);
    let header = match rng.random_range(0..4) {
        0 => return mutate::mutate(rng, file, 0..8 + n),
        1 => mutate::mutate_all(rng, &file[8..8 + n]),
        _ => mutate_json(rng, &file[8..8 + n]),
    };
    let mut out = Vec::with_capacity(file.len() + header.len());
    out.extend_from_slice(&(header.len() as u64).to_le_bytes());
    out.extend_from_slice(&header);
    out.extend_from_slice(&file[8 + n..]);
    out
}

/// One change to the parsed header, written back as JSON.
fn mutate_json(rng: &mut mutate::Rng, header: &[u8]) -> Vec<u8> {
    use serde_json::Value;
    let mut h: serde_json::Map<String, Value> = serde_json::from_slice(header).unwrap();
    let keys: Vec<String> = h.keys().cloned().collect();
    let key = keys[rng.random_range(0..keys.len())].clone();
    let number = |rng: &mut mutate::Rng| -> Value {
        match rng.random_range(0..4) {
            0 => Value::from(rng.random_range(0u64..1024)),
            1 => Value::from([0u64, 1, u64::from(u32::MAX), u64::MAX / 4, u64::MAX][rng.random_range(0..5)]),
            2 => Value::from(-rng.random_range(1i64..5)),
            _ => Value::from(rng.random::<u64>() >> rng.random_range(0..64)),
        }
    };
    match rng.random_range(0..6) {
        // The network config (or another metadata entry) as mutated text.
        0 | 1 => {
            let meta = h.get_mut("__metadata__").and_then(Value::as_object_mut).unwrap();
            let names: Vec<String> = meta.keys().cloned().collect();
            let name = if meta.contains_key("config") && rng.random_bool(0.8) {
                "config".to_string()
            } else {
                names[rng.random_range(0..names.len())].clone()
            };
            let text = meta[&name].as_str().unwrap_or_default().as_bytes().to_vec();
            let text = String::from_utf8_lossy(&mutate::mutate_all(rng, &text)).into_owned();
            meta.insert(name, Value::String(text));
        }
        // A shape or offset number.
        2 if key != "__metadata__" => {
            let field = ["shape", "data_offsets"][rng.random_range(0..2)];
            if let Some(list) = h[&key].get_mut(field).and_then(Value::as_array_mut) {
                match rng.random_range(0..4) {
                    0 => list.push(number(rng)),
                    1 => drop(list.pop()),
                    _ if !list.is_empty() => {
                        let i = rng.random_range(0..list.len());
                        list[i] = number(rng);
                    }
                    _ => {}
                }
            }
        }
        // A dtype.
        3 if key != "__metadata__" => {
            const DTYPES: [&str; 10] = ["F16", "BF16", "F64", "I32", "U8", "BOOL", "F8_E4M3", "f32", "F33", ""];
            let dtype = DTYPES[rng.random_range(0..DTYPES.len())];
            h[&key]["dtype"] = Value::from(dtype);
        }
        // An entry dropped, or copied under another name.
        4 => drop(h.remove(&key)),
        _ => {
            let copy = h[&key].clone();
            let name = if rng.random_bool(0.5) { format!("{key}x") } else { "layers.9.weight".to_string() };
            h.insert(name, copy);
        }
    }
    serde_json::to_vec(&h).unwrap()
}

/// Runs the network on a zero observation when its input is of a sane width.
fn forward<N: Network<f32>>(net: &N, run: impl FnOnce(&[f32], &mut [f32])) {
    if net.input_dim() <= 1 << 16 && net.output_dim() <= 1 << 16 {
        let x = vec![0.0; net.input_dim()];
        let mut out = vec![0.0; net.output_dim()];
        run(&x, &mut out);
    }
}

fn fuzz_network<N: Persist + Network<f32>>(parser: &str, default: usize, file: &[u8], run: impl Fn(&N)) {
    mutate::run(
        parser,
        mutate::cases(default),
        FILE,
        |rng| mutated(rng, file),
        |bytes| {
            run(&load_bytes::<N>(bytes, Path::new(FILE)).map_err(|e| e.to_string())?);
            Ok(())
        },
    );
}

#[test]
fn fuzz_mlp_checkpoint() {
    fuzz_network::<Mlp>("mlp-safetensors", 2000, &actor(), |net| {
        forward(net, |x, out| net.forward_into(x, &mut MlpWorkspace::new(net.config()), out));
    });
}

#[test]
fn fuzz_mela_checkpoint() {
    let net = MelaNet::new(&config(), &mut seeded_rng(1)).unwrap();
    fuzz_network::<MelaNet>("mela-safetensors", 1000, &save_bytes(&net, &[]).unwrap(), |net| {
        forward(net, |x, out| net.forward_into(x, &mut MelaWorkspace::new(net), out));
    });
}

#[test]
fn fuzz_moe_checkpoint() {
    let net = MoeNet::new(&config(), &mut seeded_rng(2)).unwrap().with_blend(MoeBlend::SquashedGaussian).unwrap();
    fuzz_network::<MoeNet>("moe-safetensors", 1000, &save_bytes(&net, &[]).unwrap(), |net| {
        forward(net, |x, out| net.forward_into(x, &mut MoeWorkspace::new(net), out));
    });
}

/// Optimiser moments and replay buffers are read as named tensors.
#[test]
fn fuzz_named_tensors() {
    let file = actor();
    mutate::run(
        "tensors-safetensors",
        mutate::cases(1000),
        FILE,
        |rng| mutated(rng, &file),
        |bytes| {
            let mut t = tensors_from_bytes(bytes, Path::new(FILE)).map_err(|e| e.to_string())?;
            let _ = t.meta("kind").map_err(|e| e.to_string())?;
            t.take("layers.1.weight", 256, 256).map_err(|e| e.to_string())?;
            t.take_any("layers.2.bias").map_err(|e| e.to_string())?;
            Ok(())
        },
    );
}
