//! Networks in safetensors files.
//!
//! Tensors are f32, 2-D `[rows, cols]` exactly as in memory (weights
//! `[in, out]`, biases `[1, out]`), named as [`Module::param_names`] says
//! (`expert.0.layers.1.weight`). The metadata holds `format = "mes"`, the
//! network `kind` and its `config` as JSON: layer sizes, activations and
//! input indices, so a file alone rebuilds the network. Files are written
//! atomically: a temporary file beside the target, then a rename.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};

use crate::{BehaviourNet, MelaNet, Mlp, MlpConfig, Module, MoeBlend, MoeNet, Network, NnError, Tensor};

/// A network that a file can rebuild: its kind and its config.
pub trait Persist: Module<f32> + Sized {
    /// Written to the metadata `kind` and checked on load.
    const KIND: &'static str;
    fn config_json(&self) -> String;
    /// An all-zero network of the shape the JSON describes, refused if it
    /// has more than `max_params` parameters: a file holds every parameter,
    /// so a config bigger than the file is corrupt, and building it first
    /// would abort on the allocation (`sizes` of 10^6 x 10^6).
    fn zeros_from_config(json: &str, max_params: usize) -> Result<Self, String>;
}

/// Parameters of an MLP with `config`'s sizes (weights and biases), `None`
/// past `usize::MAX`.
fn mlp_params(config: &MlpConfig) -> Option<usize> {
    config.sizes.windows(2).try_fold(0usize, |n, w| n.checked_add(w[0].checked_mul(w[1])?.checked_add(w[1])?))
}

/// Takes `config`'s parameters out of `budget`, or says why it cannot.
fn spend(what: &str, config: &MlpConfig, budget: &mut usize) -> Result<(), String> {
    match mlp_params(config) {
        Some(n) if n <= *budget => {
            *budget -= n;
            Ok(())
        }
        n => Err(format!(
            "{what} sizes {:?} need {} parameters, more than the file's {} remaining values",
            config.sizes,
            n.map_or_else(|| "over 2^64".to_string(), |n| n.to_string()),
            budget
        )),
    }
}

impl Persist for Mlp<f32> {
    const KIND: &'static str = "mlp";

    fn config_json(&self) -> String {
        serde_json::to_string(self.config()).expect("config serialises")
    }

    fn zeros_from_config(json: &str, max_params: usize) -> Result<Self, String> {
        let config: MlpConfig = serde_json::from_str(json).map_err(|e| e.to_string())?;
        spend("the MLP's", &config, &mut { max_params })?;
        Mlp::zeros(config).map_err(|e| e.to_string())
    }
}

/// Gate and experts, each with its own shape and inputs: the file config of
/// [`MelaNet`] and [`MoeNet`].
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PartsConfig {
    obs_dim: usize,
    gate: MlpConfig,
    gate_inputs: Vec<usize>,
    experts: Vec<MlpConfig>,
    expert_inputs: Vec<Vec<usize>>,
    /// MoE only; files written before it existed blended raw outputs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    blend: Option<MoeBlend>,
}

type Parts = (usize, BehaviourNet<f32>, Vec<Mlp<f32>>, Vec<Vec<usize>>);

impl PartsConfig {
    fn of(
        obs_dim: usize,
        gate: &BehaviourNet<f32>,
        experts: &[Mlp<f32>],
        inputs: &[Vec<usize>],
        blend: Option<MoeBlend>,
    ) -> String {
        let c = PartsConfig {
            obs_dim,
            gate: gate.mlp().config().clone(),
            gate_inputs: gate.inputs().to_vec(),
            experts: experts.iter().map(|e| e.config().clone()).collect(),
            expert_inputs: inputs.to_vec(),
            blend,
        };
        serde_json::to_string(&c).expect("config serialises")
    }

    fn zeros(json: &str, max_params: usize) -> Result<(Parts, Option<MoeBlend>), String> {
        let c: PartsConfig = serde_json::from_str(json).map_err(|e| e.to_string())?;
        let mut budget = max_params;
        spend("the gate's", &c.gate, &mut budget)?;
        for (i, e) in c.experts.iter().enumerate() {
            spend(&format!("expert {i}'s"), e, &mut budget)?;
        }
        let gate = Mlp::zeros(c.gate).map_err(|e| e.to_string())?;
        let gate = BehaviourNet::new(gate, c.gate_inputs, c.obs_dim).map_err(|e| e.to_string())?;
        let experts =
            c.experts.into_iter().map(Mlp::zeros).collect::<Result<Vec<_>, _>>().map_err(|e| e.to_string())?;
        Ok(((c.obs_dim, gate, experts, c.expert_inputs), c.blend))
    }
}

impl Persist for MelaNet<f32> {
    const KIND: &'static str = "mela";

    fn config_json(&self) -> String {
        PartsConfig::of(self.input_dim(), self.gate(), self.experts(), self.expert_inputs(), None)
    }

    fn zeros_from_config(json: &str, max_params: usize) -> Result<Self, String> {
        let ((obs, gate, experts, inputs), blend) = PartsConfig::zeros(json, max_params)?;
        if blend.is_some() {
            return Err("a MELA net has no `blend`".into());
        }
        MelaNet::from_parts(obs, gate, experts, inputs).map_err(|e| e.to_string())
    }
}

impl Persist for MoeNet<f32> {
    const KIND: &'static str = "moe";

    fn config_json(&self) -> String {
        PartsConfig::of(self.input_dim(), self.gate(), self.experts(), self.expert_inputs(), Some(self.blend()))
    }

    fn zeros_from_config(json: &str, max_params: usize) -> Result<Self, String> {
        let ((obs, gate, experts, inputs), blend) = PartsConfig::zeros(json, max_params)?;
        MoeNet::from_parts(obs, gate, experts, inputs)
            .and_then(|n| n.with_blend(blend.unwrap_or(MoeBlend::Outputs)))
            .map_err(|e| e.to_string())
    }
}

fn bytes_of(t: &Tensor<f32>) -> Vec<u8> {
    t.data().iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// The file contents for `net`, with `extra` metadata entries added.
pub fn save_bytes<N: Persist>(net: &N, extra: &[(&str, &str)]) -> Result<Vec<u8>, NnError> {
    let names: Vec<String> = net.param_names().into_iter().chain(net.buffer_names()).collect();
    let buffers: Vec<(Vec<u8>, Vec<usize>)> =
        net.params().iter().chain(&net.buffers()).map(|t| (bytes_of(t), vec![t.rows(), t.cols()])).collect();
    let views = names
        .iter()
        .zip(&buffers)
        .map(|(n, (b, shape))| TensorView::new(Dtype::F32, shape.clone(), b).map(|v| (n.clone(), v)))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| NnError::Format { path: PathBuf::new(), message: e.to_string() })?;
    let mut meta = HashMap::from([
        ("format".to_string(), "mes".to_string()),
        ("kind".to_string(), N::KIND.to_string()),
        ("config".to_string(), net.config_json()),
    ]);
    meta.extend(extra.iter().map(|(k, v)| (k.to_string(), v.to_string())));
    safetensors::serialize(views, Some(meta))
        .map(sorted_metadata)
        .map_err(|e| NnError::Format { path: PathBuf::new(), message: e.to_string() })
}

/// A file of arbitrary named f32 tensors (optimiser moments, replay
/// buffers) with string metadata.
pub fn tensors_to_bytes(tensors: &[(String, &Tensor<f32>)], meta: &[(&str, &str)]) -> Result<Vec<u8>, NnError> {
    let buffers: Vec<Vec<u8>> = tensors.iter().map(|(_, t)| bytes_of(t)).collect();
    let views = tensors
        .iter()
        .zip(&buffers)
        .map(|((n, t), b)| TensorView::new(Dtype::F32, vec![t.rows(), t.cols()], b).map(|v| (n.clone(), v)))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| NnError::Format { path: PathBuf::new(), message: e.to_string() })?;
    let meta = meta.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
    safetensors::serialize(views, Some(meta))
        .map(sorted_metadata)
        .map_err(|e| NnError::Format { path: PathBuf::new(), message: e.to_string() })
}

/// The file with its header's `__metadata__` keys in sorted order.
/// safetensors takes the metadata as a `HashMap` and writes it in that
/// map's random order, so the same weights gave different bytes from run
/// to run. The header is compact JSON; the same entries in another order
/// have the same length, so it is rewritten in place. Anything unexpected
/// leaves the file as it was.
fn sorted_metadata(mut bytes: Vec<u8>) -> Vec<u8> {
    use serde_json::{Map, Value};
    let Some(n) = bytes.get(..8).map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")) as usize) else {
        return bytes;
    };
    let Some(text) = bytes.get(8..8 + n).and_then(|h| std::str::from_utf8(h).ok()).map(str::trim_end) else {
        return bytes;
    };
    let Ok(mut header) = serde_json::from_str::<Map<String, Value>>(text) else { return bytes };
    if let Some(Value::Object(meta)) = header.get_mut("__metadata__") {
        let sorted: std::collections::BTreeMap<String, Value> = std::mem::take(meta).into_iter().collect();
        *meta = sorted.into_iter().collect();
    }
    match serde_json::to_string(&header) {
        Ok(new) if new.len() == text.len() => {
            bytes[8..8 + new.len()].copy_from_slice(new.as_bytes());
            bytes
        }
        _ => bytes,
    }
}

/// Reads a file written by [`tensors_to_bytes`]: its tensors by name and its metadata.
pub fn tensors_from_bytes(bytes: &[u8], path: &Path) -> Result<NamedTensors, NnError> {
    let file = parse(bytes, path)?;
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(|e| format_error(path, e))?;
    let mut tensors = HashMap::new();
    for (name, view) in file.tensors() {
        let (rows, cols) = match *view.shape() {
            [r, c] => (r, c),
            ref s => {
                return Err(NnError::TensorShape { path: path.into(), name, expected: vec![0, 0], found: s.to_vec() });
            }
        };
        if view.dtype() != Dtype::F32 {
            return Err(NnError::TensorDtype {
                path: path.into(),
                name,
                expected: "F32".into(),
                found: format!("{:?}", view.dtype()),
            });
        }
        let data = view.data().chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes"))).collect();
        tensors.insert(name, Tensor::from_vec(rows, cols, data)?);
    }
    Ok(NamedTensors { path: path.to_path_buf(), tensors, meta: header.metadata().clone().unwrap_or_default() })
}

/// Tensors read from a file, taken out by name with errors that name the file.
#[derive(Debug)]
pub struct NamedTensors {
    path: PathBuf,
    tensors: HashMap<String, Tensor<f32>>,
    pub meta: HashMap<String, String>,
}

impl NamedTensors {
    /// Removes and returns tensor `name`, checking its shape.
    pub fn take(&mut self, name: &str, rows: usize, cols: usize) -> Result<Tensor<f32>, NnError> {
        let t = self
            .tensors
            .remove(name)
            .ok_or_else(|| NnError::MissingTensor { path: self.path.clone(), name: name.into() })?;
        if t.shape() != (rows, cols) {
            return Err(NnError::TensorShape {
                path: self.path.clone(),
                name: name.into(),
                expected: vec![rows, cols],
                found: vec![t.rows(), t.cols()],
            });
        }
        Ok(t)
    }

    /// Removes and returns tensor `name` whatever its shape.
    pub fn take_any(&mut self, name: &str) -> Result<Tensor<f32>, NnError> {
        self.tensors.remove(name).ok_or_else(|| NnError::MissingTensor { path: self.path.clone(), name: name.into() })
    }

    pub fn meta(&self, key: &str) -> Result<&str, NnError> {
        self.meta
            .get(key)
            .map(String::as_str)
            .ok_or_else(|| NnError::Metadata { path: self.path.clone(), message: format!("no `{key}` entry") })
    }
}

/// Writes `net` to `path` atomically (temporary file, then rename).
pub fn save<N: Persist>(net: &N, path: &Path) -> Result<(), NnError> {
    if let Some(name) = net.params().iter().zip(net.param_names()).find(|(t, _)| !t.is_finite()).map(|(_, n)| n) {
        return Err(NnError::NonFinite { name });
    }
    let bytes = save_bytes(net, &[])?;
    write_atomic(path, &bytes)
}

/// Writes `bytes` to `path` through a temporary file and a rename, so a
/// crash leaves either the old file or the new one, never half of one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), NnError> {
    let io = |source| NnError::Io { path: path.to_path_buf(), source };
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    {
        use std::io::Write;
        let mut f = std::fs::File::create(&tmp).map_err(io)?;
        f.write_all(bytes).map_err(io)?;
        f.sync_all().map_err(io)?;
    }
    std::fs::rename(&tmp, path).map_err(io)
}

/// Reads a network of kind `N` from `path`.
pub fn load<N: Persist>(path: &Path) -> Result<N, NnError> {
    let bytes = std::fs::read(path).map_err(|source| NnError::Io { path: path.to_path_buf(), source })?;
    load_bytes(&bytes, path)
}

/// [`load`] from bytes; `path` only names the source in errors.
pub fn load_bytes<N: Persist>(bytes: &[u8], path: &Path) -> Result<N, NnError> {
    let file = parse(bytes, path)?;
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(|e| format_error(path, e))?;
    let meta = header.metadata().clone().unwrap_or_default();
    let get = |key: &str| {
        meta.get(key)
            .cloned()
            .ok_or_else(|| NnError::Metadata { path: path.into(), message: format!("no `{key}` entry") })
    };
    let kind = get("kind")?;
    if kind != N::KIND {
        return Err(NnError::Metadata {
            path: path.into(),
            message: format!("kind is `{kind}`, expected `{}`", N::KIND),
        });
    }
    // Every parameter is in the file, so the file bounds the network's size.
    let held = file.tensors().iter().map(|(_, v)| v.data().len() / 4).sum();
    let mut net = N::zeros_from_config(&get("config")?, held)
        .map_err(|message| NnError::Metadata { path: path.into(), message: format!("config: {message}") })?;
    fill(&mut net, &file, path)?;
    Ok(net)
}

/// Overwrites the parameters of an existing `net` with those in a file,
/// checking every name and shape against `net`.
pub fn load_params_into<M: Module<f32>>(net: &mut M, bytes: &[u8], path: &Path) -> Result<(), NnError> {
    let file = parse(bytes, path)?;
    fill(net, &file, path)
}

fn format_error(path: &Path, e: safetensors::SafeTensorError) -> NnError {
    NnError::Format { path: path.into(), message: e.to_string() }
}

fn parse<'b>(bytes: &'b [u8], path: &Path) -> Result<SafeTensors<'b>, NnError> {
    SafeTensors::deserialize(bytes).map_err(|e| format_error(path, e))
}

fn fill<M: Module<f32>>(net: &mut M, file: &SafeTensors<'_>, path: &Path) -> Result<(), NnError> {
    let names: Vec<String> = net.param_names().into_iter().chain(net.buffer_names()).collect();
    let mut in_file = file.names();
    in_file.sort_unstable();
    if let Some(extra) = in_file.into_iter().find(|n| !names.iter().any(|m| m == n)) {
        return Err(NnError::Metadata { path: path.into(), message: format!("unexpected tensor `{extra}`") });
    }
    for (name, param) in names.iter().zip(net.state_mut()) {
        let view = file.tensor(name).map_err(|_| NnError::MissingTensor { path: path.into(), name: name.clone() })?;
        let expected = vec![param.rows(), param.cols()];
        if view.shape() != expected.as_slice() {
            return Err(NnError::TensorShape {
                path: path.into(),
                name: name.clone(),
                expected,
                found: view.shape().to_vec(),
            });
        }
        if view.dtype() != Dtype::F32 {
            return Err(NnError::TensorDtype {
                path: path.into(),
                name: name.clone(),
                expected: "F32".into(),
                found: format!("{:?}", view.dtype()),
            });
        }
        for (dst, chunk) in param.data_mut().iter_mut().zip(view.data().chunks_exact(4)) {
            *dst = f32::from_le_bytes(chunk.try_into().expect("4 bytes"));
        }
        if !param.is_finite() {
            return Err(NnError::NonFinite { name: format!("{}: {name}", path.display()) });
        }
    }
    Ok(())
}

#[cfg(test)]
#[path = "io_tests.rs"]
mod tests;
