//! Checkpoints: everything a run needs to continue bit-identically.
//!
//! `OUT/checkpoints/epoch-NNNNNN/` holds the networks (safetensors), the
//! optimiser moments and temperature (`optim.safetensors`), optionally the
//! replay buffer (`replay.safetensors`), counters and the generator state
//! (`state.json`) and the run config (`config.toml`). It is written as a
//! `.tmp` directory and renamed; then `OUT/checkpoints/latest` is replaced
//! atomically by the new name, and older checkpoints are removed. A
//! checkpoint with a non-finite parameter is never written.

use std::path::Path;

use mes_nn::{AdamState, Module, NamedTensors, Tensor, tensors_from_bytes, tensors_to_bytes, write_atomic};
use serde::{Deserialize, Serialize};

use crate::open_episode::OpenEpisode;
use crate::trainer::{Progress, Trainer};
use crate::{EpochEnd, PolicyNet, ReplayBuffer, SacError};

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct State {
    epoch: usize,
    env_steps: u64,
    episodes: u64,
    updates: u64,
    wall_s: f64,
    term_names: Vec<String>,
    actor_kind: String,
    rng_seed: String,
    rng_stream: u64,
    rng_word_pos: String,
    /// `[len, pos, capacity]`, or `None` when the replay buffer was not saved.
    replay: Option<[usize; 3]>,
    /// `train.epoch_end` of the run; absent in checkpoints written before
    /// it existed, whose epochs all truncated their episodes.
    #[serde(default)]
    epoch_end: Option<EpochEnd>,
    /// The training episode in progress (`EpochEnd::Continue`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    open_episode: Option<OpenEpisode>,
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> SacError + '_ {
    move |source| SacError::Io { path: path.to_path_buf(), source }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex(s: &str) -> Option<[u8; 32]> {
    let mut out = [0u8; 32];
    if s.len() != 64 {
        return None;
    }
    for (i, o) in out.iter_mut().enumerate() {
        *o = u8::from_str_radix(&s[2 * i..2 * i + 2], 16).ok()?;
    }
    Some(out)
}

fn adam_tensors<'a>(prefix: &str, state: &'a AdamState, out: &mut Vec<(String, &'a Tensor)>) {
    for (i, (m, v)) in state.m.iter().zip(&state.v).enumerate() {
        out.push((format!("{prefix}.m.{i}"), m));
        out.push((format!("{prefix}.v.{i}"), v));
    }
}

fn adam_restore(
    prefix: &str,
    like: &AdamState,
    step: u64,
    file: &mut NamedTensors,
    path: &Path,
) -> Result<AdamState, SacError> {
    let mut m = Vec::new();
    let mut v = Vec::new();
    for (i, t) in like.m.iter().enumerate() {
        let (mi, vi) = (format!("{prefix}.m.{i}"), format!("{prefix}.v.{i}"));
        m.push(bounded(file.take(&mi, t.rows(), t.cols())?, &mi, MAX_FIRST_MOMENT, path)?);
        let second = bounded(file.take(&vi, t.rows(), t.cols())?, &vi, MAX_SECOND_MOMENT, path)?;
        // A negative second moment would make Adam's step a NaN.
        if second.data().iter().any(|&x| x < 0.0) {
            return Err(bad(path, format!("tensor `{vi}` (a second moment) holds a negative value")));
        }
        v.push(second);
    }
    Ok(AdamState { step, m, v })
}

/// The largest counter a checkpoint may hold: 2^53.
const MAX_COUNT: u64 = 1 << 53;
/// Bounds on what a healthy run's optimiser and replay files hold: a first
/// moment (a gradient average) above 1e10, a second moment above 1e20, a
/// `log_alpha` beyond +-50 or a stored value above 1e9 means a corrupt
/// file; taken as they are, they overflow the first update instead of
/// failing at load.
const MAX_FIRST_MOMENT: f32 = 1e10;
const MAX_SECOND_MOMENT: f32 = 1e20;
const MAX_LOG_ALPHA: f32 = 50.0;
const MAX_STORED_VALUE: f32 = 1e9;

/// `t`, or an error naming the file and tensor if it holds a NaN or an
/// infinity (which would poison the first update, not fail at load).
pub(crate) fn finite(t: mes_nn::Tensor, name: &str, path: &Path) -> Result<mes_nn::Tensor, SacError> {
    if t.is_finite() { Ok(t) } else { Err(bad(path, format!("tensor `{name}` holds a non-finite value"))) }
}

/// `t` if every |value| is at most `bound`, else an error naming it.
fn bounded(t: mes_nn::Tensor, name: &str, bound: f32, path: &Path) -> Result<mes_nn::Tensor, SacError> {
    let t = finite(t, name, path)?;
    match t.data().iter().find(|x| x.abs() > bound) {
        None => Ok(t),
        Some(x) => Err(bad(path, format!("tensor `{name}` holds {x:e}, beyond {bound:e}: a corrupt file"))),
    }
}

/// Writes a checkpoint of `t` under `dir` (usually `OUT/checkpoints`).
pub(crate) fn save(t: &Trainer, dir: &Path) -> Result<(), SacError> {
    let name = format!("epoch-{:06}", t.progress.epoch);
    let tmp = dir.join(format!("{name}.tmp"));
    let final_dir = dir.join(&name);
    write_into(t, &tmp)?;
    if final_dir.exists() {
        std::fs::remove_dir_all(&final_dir).map_err(io_err(&final_dir))?;
    }
    std::fs::rename(&tmp, &final_dir).map_err(io_err(&final_dir))?;
    write_atomic(&dir.join("latest"), name.as_bytes())?;
    for entry in std::fs::read_dir(dir).map_err(io_err(dir))? {
        let path = entry.map_err(io_err(dir))?.path();
        let stale =
            path.is_dir() && path.file_name().is_some_and(|n| n.to_string_lossy().starts_with("epoch-") && *n != *name);
        if stale {
            std::fs::remove_dir_all(&path).map_err(io_err(&path))?;
        }
    }
    Ok(())
}

/// The evaluation return of `dir/best` (see [`save_best`]), if any.
pub(crate) fn best_score(dir: &Path) -> Option<f64> {
    let text = std::fs::read_to_string(dir.join("best").join("score.json")).ok()?;
    serde_json::from_str::<serde_json::Value>(&text).ok()?.get("eval_return_mean")?.as_f64()
}

/// Writes `t` as `dir/best` (replacing it; `score.json` names the epoch and
/// its evaluation return): the checkpoint `train.keep_best` keeps.
pub(crate) fn save_best(t: &Trainer, dir: &Path, eval_return_mean: f64) -> Result<(), SacError> {
    let tmp = dir.join("best.tmp");
    write_into(t, &tmp)?;
    let score = serde_json::json!({"epoch": t.progress.epoch, "env_steps": t.progress.env_steps, "eval_return_mean": eval_return_mean});
    write_atomic(&tmp.join("score.json"), score.to_string().as_bytes())?;
    let best = dir.join("best");
    let old = dir.join("best.old");
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(io_err(&old))?;
    }
    if best.exists() {
        std::fs::rename(&best, &old).map_err(io_err(&best))?;
    }
    std::fs::rename(&tmp, &best).map_err(io_err(&best))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(io_err(&old))?;
    }
    Ok(())
}

/// Writes every file of a checkpoint of `t` into the fresh directory `tmp`.
fn write_into(t: &Trainer, tmp: &Path) -> Result<(), SacError> {
    if tmp.exists() {
        std::fs::remove_dir_all(tmp).map_err(io_err(tmp))?;
    }
    std::fs::create_dir_all(tmp).map_err(io_err(tmp))?;
    let sac = &t.sac;
    sac.actor.save(&tmp.join("actor.safetensors"))?;
    mes_nn::save(&sac.q1, &tmp.join("q1.safetensors"))?;
    mes_nn::save(&sac.q2, &tmp.join("q2.safetensors"))?;
    if let Some((v, vt)) = &sac.v {
        mes_nn::save(v, &tmp.join("v.safetensors"))?;
        mes_nn::save(vt, &tmp.join("v_target.safetensors"))?;
    }
    if let Some((t1, t2)) = &sac.q_targets {
        mes_nn::save(t1, &tmp.join("q1_target.safetensors"))?;
        mes_nn::save(t2, &tmp.join("q2_target.safetensors"))?;
    }
    let mut optim: Vec<(String, &Tensor)> = vec![("log_alpha".into(), &sac.log_alpha)];
    adam_tensors("actor", sac.actor_opt.state(), &mut optim);
    adam_tensors("q", sac.q_opt.state(), &mut optim);
    adam_tensors("alpha", sac.alpha_opt.state(), &mut optim);
    if let Some(o) = &sac.v_opt {
        adam_tensors("v", o.state(), &mut optim);
    }
    if let Some((name, _)) = optim.iter().find(|(_, t)| !t.is_finite()) {
        return Err(mes_nn::NnError::NonFinite { name: name.clone() }.into());
    }
    let steps = [
        ("actor_step", sac.actor_opt.state().step.to_string()),
        ("q_step", sac.q_opt.state().step.to_string()),
        ("alpha_step", sac.alpha_opt.state().step.to_string()),
        ("v_step", sac.v_opt.as_ref().map_or(0, |o| o.state().step).to_string()),
    ];
    let meta: Vec<(&str, &str)> = steps.iter().map(|(k, v)| (*k, v.as_str())).collect();
    write_atomic(&tmp.join("optim.safetensors"), &tensors_to_bytes(&optim, &meta)?)?;
    let replay = if t.train.checkpoint_replay {
        let (tensors, meta) = t.replay.to_tensors();
        let refs: Vec<(String, &Tensor)> = tensors.iter().map(|(n, t)| (n.clone(), t)).collect();
        write_atomic(&tmp.join("replay.safetensors"), &tensors_to_bytes(&refs, &[])?)?;
        Some(meta)
    } else {
        None
    };
    let state = State {
        epoch: t.progress.epoch,
        env_steps: t.progress.env_steps,
        episodes: t.progress.episodes,
        updates: sac.updates,
        wall_s: t.progress.wall_s,
        term_names: t.progress.term_names.clone(),
        actor_kind: sac.actor.kind().into(),
        rng_seed: hex(&t.rng.get_seed()),
        rng_stream: t.rng.get_stream(),
        rng_word_pos: t.rng.get_word_pos().to_string(),
        replay,
        epoch_end: Some(t.train.epoch_end),
        open_episode: t.open.clone(),
    };
    let json = serde_json::to_string_pretty(&state).expect("state serialises");
    write_atomic(&tmp.join("state.json"), json.as_bytes())?;
    write_atomic(&tmp.join("config.toml"), t.config_toml.as_bytes())?;
    if let Some(h) = &t.hook {
        h.save(tmp)?;
    }
    Ok(())
}

fn bad(path: &Path, message: impl Into<String>) -> SacError {
    SacError::Checkpoint { path: path.to_path_buf(), message: message.into() }
}

fn read(path: &Path) -> Result<Vec<u8>, SacError> {
    std::fs::read(path).map_err(io_err(path))
}

fn load_mlp_into(net: &mut mes_nn::Mlp, path: &Path) -> Result<(), SacError> {
    let loaded: mes_nn::Mlp = mes_nn::load(path)?;
    if loaded.config() != net.config() {
        return Err(bad(
            path,
            format!("network sizes {:?}, the config wants {:?}", loaded.config().sizes, net.config().sizes),
        ));
    }
    *net = loaded;
    Ok(())
}

/// Loads the checkpoint `dir/latest` names into `t` (built from the same config).
pub(crate) fn restore(t: &mut Trainer, dir: &Path) -> Result<(), SacError> {
    let latest = dir.join("latest");
    let name = std::fs::read_to_string(&latest).map_err(io_err(&latest))?;
    let ck = dir.join(name.trim());
    let state_path = ck.join("state.json");
    let state: State = serde_json::from_slice(&read(&state_path)?).map_err(|e| bad(&state_path, e.to_string()))?;
    // A stage 2 trained with the diversity term resumed without its hook
    // would train on without the discriminator, and the next save's sweep
    // would delete the only checkpoint holding it.
    let disc = ck.join(crate::discriminator::FILE);
    if t.hook.is_none() && disc.exists() {
        return Err(bad(
            &disc,
            "this run was trained with a diversity discriminator ([stage2.diversity]) and this trainer has none: \
             resuming would go on without it; resume the run with the pipeline that made it \
             (`cargo xtask pipeline --config CONFIG --out DIR`)",
        ));
    }
    if state.epoch_end.is_none() && t.train.epoch_end == EpochEnd::Continue {
        return Err(bad(
            &state_path,
            "no `epoch_end`: written before `train.epoch_end` existed, when every epoch cut its episode; \
             resume it as it was trained with `epoch_end = \"truncate\"` under [train] in the run's config.toml",
        ));
    }
    let sac = &mut t.sac;
    if state.actor_kind != sac.actor.kind() {
        return Err(bad(
            &state_path,
            format!("`actor_kind` = {:?}, the run's actor is `{}`", state.actor_kind, sac.actor.kind()),
        ));
    }
    // Counters beyond what any run reaches (2^53) would overflow as they count on.
    let counters = [("epoch", state.epoch as u64), ("env_steps", state.env_steps), ("episodes", state.episodes)];
    for (name, v) in counters.into_iter().chain([("updates", state.updates)]) {
        if v > MAX_COUNT {
            return Err(bad(&state_path, format!("`{name}` = {v}: more than any run counts (2^53)")));
        }
    }
    if let Some([len, pos, capacity]) = state.replay {
        // What the replay file must hold is read from here: check it first.
        let configured = sac.config.buffer_size;
        if capacity != configured || len > capacity || pos >= capacity || (len < capacity && pos != len) {
            return Err(bad(
                &state_path,
                format!(
                    "`replay` = [{len}, {pos}, {capacity}] (length, position, capacity): needs length <= capacity = \
                     sac.buffer_size ({configured}), position < capacity, and position = length until full"
                ),
            ));
        }
    }
    let actor = PolicyNet::load(&state.actor_kind, &ck.join("actor.safetensors"))?;
    let same_shapes = actor.param_names() == sac.actor.param_names()
        && actor.params().iter().zip(sac.actor.params()).all(|(a, b)| a.shape() == b.shape());
    if same_shapes {
        sac.actor = actor;
    } else {
        // A synthesised stage-2 actor (its experts' shapes and inputs are in
        // the file, not the config): adopt it if it fits the env and config.
        sac.set_actor(actor).map_err(|e| bad(&ck, format!("the checkpoint's actor does not fit this run: {e}")))?;
    }
    if let Some(h) = &mut t.hook {
        h.restore(&ck)?;
    }
    let sac = &mut t.sac;
    load_mlp_into(&mut sac.q1, &ck.join("q1.safetensors"))?;
    load_mlp_into(&mut sac.q2, &ck.join("q2.safetensors"))?;
    if let Some((v, vt)) = &mut sac.v {
        load_mlp_into(v, &ck.join("v.safetensors"))?;
        load_mlp_into(vt, &ck.join("v_target.safetensors"))?;
    }
    if let Some((t1, t2)) = &mut sac.q_targets {
        load_mlp_into(t1, &ck.join("q1_target.safetensors"))?;
        load_mlp_into(t2, &ck.join("q2_target.safetensors"))?;
    }
    let optim_path = ck.join("optim.safetensors");
    let mut optim = tensors_from_bytes(&read(&optim_path)?, &optim_path)?;
    let step = |optim: &NamedTensors, key: &str| -> Result<u64, SacError> {
        optim.meta(key)?.parse().map_err(|_| bad(&optim_path, format!("`{key}` is not a count")))
    };
    sac.log_alpha = bounded(optim.take("log_alpha", 1, 1)?, "log_alpha", MAX_LOG_ALPHA, &optim_path)?;
    let s = adam_restore("actor", sac.actor_opt.state(), step(&optim, "actor_step")?, &mut optim, &optim_path)?;
    sac.actor_opt.set_state(s)?;
    let s = adam_restore("q", sac.q_opt.state(), step(&optim, "q_step")?, &mut optim, &optim_path)?;
    sac.q_opt.set_state(s)?;
    let s = adam_restore("alpha", sac.alpha_opt.state(), step(&optim, "alpha_step")?, &mut optim, &optim_path)?;
    sac.alpha_opt.set_state(s)?;
    if let Some(o) = &mut sac.v_opt {
        let s = adam_restore("v", o.state(), step(&optim, "v_step")?, &mut optim, &optim_path)?;
        o.set_state(s)?;
    }
    sac.updates = state.updates;
    if let Some(meta) = state.replay {
        let path = ck.join("replay.safetensors");
        let mut file = tensors_from_bytes(&read(&path)?, &path)?;
        let dims = (sac.obs_dim, sac.act_dim, t.replay.joint_pos_dim());
        t.replay = ReplayBuffer::from_tensors(&mut file, meta, dims)?;
        if !t.replay.is_bounded(MAX_STORED_VALUE) {
            return Err(bad(
                &path,
                format!("a stored transition holds a non-finite value or one beyond {MAX_STORED_VALUE:e}"),
            ));
        }
    }
    let seed = unhex(&state.rng_seed).ok_or_else(|| bad(&state_path, "rng_seed is not 64 hex digits"))?;
    let word_pos: u128 = state.rng_word_pos.parse().map_err(|_| bad(&state_path, "rng_word_pos is not a number"))?;
    t.rng = <mes_nn::Rng as rand::SeedableRng>::from_seed(seed);
    t.rng.set_stream(state.rng_stream);
    t.rng.set_word_pos(word_pos);
    t.progress = Progress {
        epoch: state.epoch,
        env_steps: state.env_steps,
        episodes: state.episodes,
        wall_s: state.wall_s,
        term_names: state.term_names,
    };
    if let Some(open) = state.open_episode {
        t.reopen(open);
    }
    Ok(())
}
