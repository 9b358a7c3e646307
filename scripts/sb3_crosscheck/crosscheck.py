"""Replays mes-sac's SAC updates in stable-baselines3 and compares them.

Reads the folder that `cargo run --release -p mes-sac --example
sb3_crosscheck -- --out DIR` wrote: the initial weights, and per update the
batch, the reparameterisation noise, our losses, gradients and updated
weights. Builds an SB3 `SAC("MlpPolicy")` of the same sizes and settings,
loads our initial weights into it, and runs SB3's own `SAC.train()` once per
update on the same batch with the same noise. Only these are patched in SB3:

- `ReplayBuffer.sample` returns our batch;
- `DiagGaussianDistribution.sample` returns `loc + eps * scale` with our
  `eps` (what `Normal.rsample` computes with its own draw);
- `SquashedDiagGaussianDistribution.log_prob` uses the exact tanh
  correction `log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u))`, as
  mes-sac, instead of SB3's `log(1 - tanh(u)^2 + 1e-6)` (by design; keep
  SB3's with `--sb3-logprob` to see what that difference is worth);
- hooks read the gradients before each `optimizer.step()` and the critic
  losses and target from `F.mse_loss`.

Four SB3 runs replay the updates: free-running from the common initial
weights in float32 and in float64, and resynced (every step from our state,
see `Replayer`) in float32 and float64. The float64 runs are the reference
that tells float32 roundoff (SB3's own against float64) from a difference.

Writes `DIR/compare.csv` (pair, update, quantity, max abs diff, max rel
diff per tensor), `DIR/summary.csv` (per update, the max rel diff of each
group: the drift curves) and prints the table with the tolerance check:
update 1 within `--tol` (1e-5) relative (ours vs SB3, float32) for every
quantity, and at every resynced update ours within `--tol-later` (1e-4)
of float64 or within 10x SB3-f32's own error against it. Exits 1
otherwise. Single-threaded.
"""

import argparse
import csv
import json
import math
import os
import sys
from pathlib import Path

import numpy as np
import torch as th
import torch.nn.functional as torch_f
from safetensors.numpy import load_file

th.set_num_threads(1)
th.set_default_dtype(th.float32)

import gymnasium as gym  # noqa: E402
import stable_baselines3 as sb3  # noqa: E402
import stable_baselines3.common.policies as sb3_policies  # noqa: E402
import stable_baselines3.sac.policies as sac_policies  # noqa: E402
import stable_baselines3.sac.sac as sac_module  # noqa: E402
from stable_baselines3 import SAC  # noqa: E402
from stable_baselines3.common import distributions as dist  # noqa: E402
from stable_baselines3.common.logger import Logger  # noqa: E402
from stable_baselines3.common.type_aliases import ReplayBufferSamples  # noqa: E402

# Noise for the next `sample()` calls, in SB3's order: obs, then next_obs.
NOISE: list = []
# What `F.mse_loss` saw in the current update: (loss, target) per critic.
MSE_CALLS: list = []


def injected_sample(self):
    eps = NOISE.pop(0)
    assert eps.shape == self.distribution.loc.shape, (eps.shape, self.distribution.loc.shape)
    return self.distribution.loc + eps * self.distribution.scale


def exact_log_prob(self, actions, gaussian_actions=None):
    if gaussian_actions is None:
        gaussian_actions = dist.TanhBijector.inverse(actions)
    log_prob = dist.DiagGaussianDistribution.log_prob(self, gaussian_actions)
    u = gaussian_actions
    log_prob -= th.sum(2.0 * (math.log(2.0) - u - torch_f.softplus(-2.0 * u)), dim=1)
    return log_prob


def keep_float64(obs, space, normalize_images=True):
    """SB3's `preprocess_obs`, but a float64 observation stays float64 (for
    the float64 reference run; SB3 casts Box observations to float32)."""
    if isinstance(space, gym.spaces.Box) and obs.dtype == th.float64:
        return obs
    return PREPROCESS_OBS(obs, space, normalize_images=normalize_images)


PREPROCESS_OBS = sb3_policies.preprocess_obs


class RecordingF:
    """`torch.nn.functional` for sac.py, recording each `mse_loss`."""

    def __getattr__(self, name):
        return getattr(torch_f, name)

    @staticmethod
    def mse_loss(x, target, *args, **kwargs):
        loss = torch_f.mse_loss(x, target, *args, **kwargs)
        MSE_CALLS.append((loss.detach().clone(), target.detach().clone()))
        return loss


class Stub(gym.Env):
    """Spaces only: SB3 needs an env to build the model; train() never steps it."""

    def __init__(self, obs_dim, act_dim):
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (act_dim,), np.float32)

    def reset(self, *, seed=None, options=None):
        return np.zeros(self.observation_space.shape, np.float32), {}

    def step(self, action):
        raise RuntimeError("not stepped")


def sb3_layers(model, act_dim):
    """Our network name -> list of (weight, bias) Linear layers of SB3, the
    actor's last layer as its (mu, log_std) pair."""
    lin = lambda seq: [m for m in seq if isinstance(m, th.nn.Linear)]  # noqa: E731
    actor = model.actor
    return {
        "actor": lin(actor.latent_pi) + [(actor.mu, actor.log_std)],
        "q1": lin(model.critic.qf0),
        "q2": lin(model.critic.qf1),
        "q1_target": lin(model.critic_target.qf0),
        "q2_target": lin(model.critic_target.qf1),
    }


def ours_layout(layer, get):
    """SB3 Linear (or the actor's (mu, log_std) pair) as our `[in, out]`
    weight and `[1, out]` bias; `get` maps a parameter to an array."""
    if isinstance(layer, tuple):
        w = np.concatenate([get(m.weight).T for m in layer], axis=1)
        b = np.concatenate([get(m.bias) for m in layer])[None, :]
        return w, b
    return get(layer.weight).T, get(layer.bias)[None, :]


def load_into(layer, w, b):
    """Our `[in, out]` weight and `[1, out]` bias into an SB3 layer (any dtype)."""
    t = lambda a: th.from_numpy(np.ascontiguousarray(a))  # noqa: E731
    with th.no_grad():
        if isinstance(layer, tuple):
            n = layer[0].weight.shape[0]
            for i, m in enumerate(layer):
                m.weight.copy_(t(w[:, i * n : (i + 1) * n].T))
                m.bias.copy_(t(b[0, i * n : (i + 1) * n]))
        else:
            layer.weight.copy_(t(w.T))
            layer.bias.copy_(t(b[0]))


def make_model(cfg, dtype):
    env = Stub(cfg["obs_dim"], cfg["act_dim"])
    model = SAC(
        "MlpPolicy",
        env,
        learning_rate=cfg["lr"],
        buffer_size=1000,
        learning_starts=0,
        batch_size=cfg["batch"],
        tau=cfg["tau"],
        gamma=cfg["gamma"],
        train_freq=1,
        gradient_steps=1,
        ent_coef="auto",  # from 1.0: log_ent_coef = log(1) = 0
        target_update_interval=1,
        target_entropy="auto",  # -dim(A)
        policy_kwargs=dict(net_arch=cfg["hidden"], activation_fn=th.nn.ReLU),
        device="cpu",
        seed=0,
    )
    model.set_logger(Logger(folder=None, output_formats=[]))
    if dtype == th.float64:
        # The same code in float64, as the reference both float32 runs are read against.
        model.policy.double()
        model.log_ent_coef = th.nn.Parameter(model.log_ent_coef.detach().double())
        model.ent_coef_optimizer = th.optim.Adam([model.log_ent_coef], lr=cfg["lr"])
    assert cfg["init_alpha"] == 1.0 and math.isclose(model.target_entropy, cfg["target_entropy"])
    assert (sac_policies.LOG_STD_MIN, sac_policies.LOG_STD_MAX) == (cfg["log_std_min"], cfg["log_std_max"])
    for opt in [model.actor.optimizer, model.critic.optimizer, model.ent_coef_optimizer]:
        g = opt.param_groups[0]
        a = cfg["adam"]
        assert isinstance(opt, th.optim.Adam) and g["betas"] == (a["beta1"], a["beta2"]) and g["eps"] == a["eps"]
        assert g["lr"] == cfg["lr"] and g["weight_decay"] == 0 and not g["amsgrad"]
    return model


class Replayer:
    """One SB3 model replaying our updates. Free: from the common initial
    weights on, SB3 runs on its own. `resync`: every step starts from ours
    (its Adam moments stay its own): before each update the weights and log
    alpha are set to ours, and right after the critics' Adam step (once
    SB3's result is recorded) the critics are set to ours after that step,
    so the actor loss sees the critics ours saw (a ReLU within roundoff of
    its kink would otherwise send one sample's gradient another way)."""

    def __init__(self, cfg, init, dtype, resync):
        self.cfg, self.dtype, self.resync = cfg, dtype, resync
        self.model = m = make_model(cfg, dtype)
        self.layers = sb3_layers(m, cfg["act_dim"])
        self.load(init, "")
        # id(parameter) -> its gradient when its optimiser stepped (read
        # after train(), the critics' .grad would also hold the actor loss's part).
        self.grads = {}
        for opt in [m.actor.optimizer, m.critic.optimizer, m.ent_coef_optimizer]:
            params = [p for g in opt.param_groups for p in g["params"]]
            opt.register_step_pre_hook(self.hook(params))
        self.sample = None
        m.replay_buffer.sample = lambda batch_size, env=None: self.sample
        self.ours = None
        self.critics_stepped = {}
        if resync:
            m.critic.optimizer.register_step_post_hook(self.critics_to_ours)

    def critics_to_ours(self, opt, *_):
        data = lambda p: p.detach().clone().numpy()  # noqa: E731
        for net in ("q1", "q2"):
            for i, layer in enumerate(self.layers[net]):
                w, b = ours_layout(layer, data)
                self.critics_stepped[f"after.{net}.layers.{i}.weight"] = w
                self.critics_stepped[f"after.{net}.layers.{i}.bias"] = b
                load_into(layer, *(self.ours[f"after.{net}.layers.{i}.{p}"] for p in ("weight", "bias")))

    def hook(self, params):
        def record(opt, *_):
            for p in params:
                self.grads[id(p)] = p.grad.detach().clone().numpy()

        return record

    def load(self, tensors, prefix):
        for net, ls in self.layers.items():
            for i, layer in enumerate(ls):
                w, b = (tensors[f"{prefix}{net}.layers.{i}.{p}"] for p in ("weight", "bias"))
                load_into(layer, w, b)
        with th.no_grad():
            self.model.log_ent_coef.copy_(th.tensor(float(tensors[f"{prefix}log_alpha"][0, 0])))

    def update(self, u, prev):
        """SB3's `train()` on update `u`'s batch and noise; returns what it
        computed, in our names and layout."""
        if self.resync and prev is not None:
            self.load(prev, "after.")
        self.ours = u
        self.critics_stepped.clear()
        t = lambda name: th.from_numpy(u[name]).to(self.dtype)  # noqa: E731
        self.sample = ReplayBufferSamples(
            t("batch.obs"), t("batch.act"), t("batch.next_obs"), t("batch.done"), t("batch.reward")
        )
        NOISE[:] = [t("noise.eps"), t("noise.eps_next")]
        MSE_CALLS.clear()
        self.grads.clear()
        m = self.model
        m.train(gradient_steps=1, batch_size=self.cfg["batch"])
        assert not NOISE and len(MSE_CALLS) == 2
        n_params = sum(1 for _ in m.actor.parameters()) + sum(1 for _ in m.critic.parameters()) + 1
        assert len(self.grads) == n_params, (len(self.grads), n_params)
        logged = m.logger.name_to_value
        out = {
            "q1_loss": 0.5 * MSE_CALLS[0][0].item(),
            "q2_loss": 0.5 * MSE_CALLS[1][0].item(),
            "critic_loss": logged["train/critic_loss"],
            "actor_loss": logged["train/actor_loss"],
            "alpha": logged["train/ent_coef"],
            "alpha_loss": logged["train/ent_coef_loss"],
            "q_target": MSE_CALLS[0][1].numpy(),
            "grad.log_alpha": self.grads[id(m.log_ent_coef)],
            "log_alpha": m.log_ent_coef.detach().numpy(),
        }
        grad = lambda p: self.grads[id(p)]  # noqa: E731
        data = lambda p: p.detach().numpy()  # noqa: E731
        for net, ls in self.layers.items():
            for i, layer in enumerate(ls):
                if not net.endswith("_target"):
                    gw, gb = ours_layout(layer, grad)
                    out[f"grad.{net}.layers.{i}.weight"], out[f"grad.{net}.layers.{i}.bias"] = gw, gb
                w, b = ours_layout(layer, data)
                out[f"after.{net}.layers.{i}.weight"], out[f"after.{net}.layers.{i}.bias"] = w, b
        out.update(self.critics_stepped)
        return out


def ours_of(u, row):
    """Our side of update `u`, named as `Replayer.update` names SB3's."""
    out = {
        "q1_loss": row["q1_loss"],
        "q2_loss": row["q2_loss"],
        "critic_loss": row["q_loss"],
        "actor_loss": row["pi_loss"],
        "alpha": row["alpha"],
        "alpha_loss": row["alpha_loss"],
        "q_target": u["q_target"],
        "grad.log_alpha": u["grad.log_alpha"][0],
        "log_alpha": u["after.log_alpha"][0],
    }
    out.update({k: v for k, v in u.items() if k.startswith(("grad.actor", "grad.q", "after.")) and k != "after.log_alpha"})
    return out


def diff(ours, theirs):
    """Max abs difference, and max |ours| (the scale it is read against)."""
    ours, theirs = np.asarray(ours, np.float64), np.asarray(theirs, np.float64)
    assert ours.shape == theirs.shape, (ours.shape, theirs.shape)
    return float(np.max(np.abs(ours - theirs))), float(np.max(np.abs(ours))), ours.size == 1


def relative(rows):
    """Each row's abs difference over its scale: a tensor's max |value| at
    that update (elementwise ratios of near-zero entries mean nothing), a
    scalar's max |value| over all updates (the actor loss crosses zero)."""
    run_scale = {}
    for pair, k, q, a, scale, scalar in rows:
        if scalar:
            run_scale[pair, q] = max(run_scale.get((pair, q), 0.0), scale)
    out = []
    for pair, k, q, a, scale, scalar in rows:
        s = run_scale[pair, q] if scalar else scale
        out.append((pair, k, q, a, a / s if s > 0 else (0.0 if a == 0 else math.inf)))
    return out


# The comparisons: (name, first, second) over the runs of one update.
PAIRS = [
    ("free: ours vs SB3", "ours", "free32"),
    ("free: ours vs SB3-f64", "ours", "free64"),
    ("free: SB3 vs SB3-f64", "free32", "free64"),
    ("resync: ours vs SB3", "ours", "sync32"),
    ("resync: ours vs SB3-f64", "ours", "sync64"),
    ("resync: SB3 vs SB3-f64", "sync32", "sync64"),
]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dir", type=Path)
    ap.add_argument("--sb3-logprob", action="store_true", help="keep SB3's log(1 - tanh^2 + 1e-6)")
    ap.add_argument("--tol", type=float, default=1e-5, help="relative tolerance at the first update")
    ap.add_argument("--tol-later", type=float, default=1e-4,
                    help="relative tolerance against float64 at later resynced updates, unless SB3-f32 is off as far")
    args = ap.parse_args()
    cfg = json.loads((args.dir / "config.json").read_text())
    if cfg["variant"] != "twin_q":
        sys.exit("SB3 has no V network: compare the twin_q variant (see README.md)")
    dist.DiagGaussianDistribution.sample = injected_sample
    if not args.sb3_logprob:
        dist.SquashedDiagGaussianDistribution.log_prob = exact_log_prob
    sac_module.F = RecordingF()
    sb3_policies.preprocess_obs = keep_float64

    init = load_file(str(args.dir / "init.safetensors"))
    runs = {
        "free32": Replayer(cfg, init, th.float32, resync=False),
        "free64": Replayer(cfg, init, th.float64, resync=False),
        "sync32": Replayer(cfg, init, th.float32, resync=True),
        "sync64": Replayer(cfg, init, th.float64, resync=True),
    }
    ours_rows = list(csv.DictReader(open(args.dir / "ours.csv")))
    rows, prev = [], None
    for k in range(1, cfg["updates"] + 1):
        u = load_file(str(args.dir / f"update_{k:03}.safetensors"))
        got = {name: r.update(u, prev) for name, r in runs.items()}
        got["ours"] = ours_of(u, {key: float(v) for key, v in ours_rows[k - 1].items()})
        for pair, a, b in PAIRS:
            for q in got["ours"]:
                rows.append((pair, k, q, *diff(got[a][q], got[b][q])))
        prev = u
    rows = relative(rows)

    out = args.dir / ("compare-sb3-logprob.csv" if args.sb3_logprob else "compare.csv")
    with open(out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["pair", "update", "quantity", "max_abs_diff", "max_rel_diff"])
        for pair, k, q, a, r in rows:
            w.writerow([pair, k, q, f"{a:.3e}", f"{r:.3e}"])
    print(f"SB3 {sb3.__version__}, torch {th.__version__}, numpy {np.__version__}; data {cfg['data']}, "
          f"obs {cfg['obs_dim']}, act {cfg['act_dim']}, batch {cfg['batch']}, hidden {cfg['hidden']}, "
          f"{cfg['updates']} updates; log-prob: {'SB3 (1e-6)' if args.sb3_logprob else 'exact (patched)'}; "
          f"max rel diff = max |a - b| / max |a| per tensor; written {out}")
    table = by_group(rows)
    write_summary(table, args.dir / ("summary-sb3-logprob.csv" if args.sb3_logprob else "summary.csv"))
    failed = summarise(table, cfg, args.tol, args.tol_later)
    if args.sb3_logprob:
        print("SB3's own log-prob kept: the differences above include that by-design one; no tolerance check")
        return
    if failed:
        print("BEYOND TOLERANCE:", "; ".join(failed))
        sys.exit(1)
    print(f"within tolerance: update 1 below {args.tol:g} relative for every quantity; every resynced update "
          f"within {args.tol_later:g} of float64 or 10x SB3-f32's own error against it")


def group(quantity):
    """Quantities summarised together: a network's gradients or weights."""
    parts = quantity.split(".")
    if parts[0] in ("grad", "after") and len(parts) > 2:
        return f"{parts[0]}.{parts[1]}"
    return quantity


def by_group(rows):
    """pair -> group -> update -> max rel diff over the group's tensors."""
    table = {}
    for pair, k, q, a, r in rows:
        g = table.setdefault(pair, {}).setdefault(group(q), {})
        g[k] = max(g.get(k, 0.0), r)
    return table


# The pairs of the committed summary (the rest are in compare.csv).
SUMMARY_PAIRS = ["free: ours vs SB3", "free: SB3 vs SB3-f64", "resync: ours vs SB3", "resync: ours vs SB3-f64"]


def write_summary(table, path):
    """One row per update, one column per (pair, group): the drift curves."""
    cols = [(p, g) for p in SUMMARY_PAIRS for g in table[p]]
    updates = sorted(next(iter(next(iter(table.values())).values())))
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["update"] + [f"{p} | {g}" for p, g in cols])
        for k in updates:
            w.writerow([k] + [f"{table[p][g][k]:.2e}" for p, g in cols])


def summarise(table, cfg, tol, tol_later):
    n = cfg["updates"]
    marks = sorted({1, 10, n // 2, n} - {0})
    failed = []
    for pair, groups in table.items():
        print(f"\n{pair}: max rel diff at updates {marks}, and the max over all {n}")
        for g, by_k in groups.items():
            worst = max(by_k.values())
            print(f"  {g:<18}" + "".join(f" {by_k[m]:8.1e}" for m in marks) + f" | {worst:8.1e}")
            if by_k[1] > tol and pair in ("free: ours vs SB3", "resync: ours vs SB3"):
                failed.append(f"{pair} {g} at update 1: {by_k[1]:.1e}")
    # Each resynced update: our float32 error against float64 below
    # `tol_later` or at most 10x SB3's own float32 error. (A ReLU within
    # roundoff of its kink, or a cancelling sum, e.g. a bias gradient of
    # residuals near zero mean, which ours sums in order and torch pairwise,
    # can put one float32 side at 1e-5 while the other is closer.)
    ours64, sb64 = table["resync: ours vs SB3-f64"], table["resync: SB3 vs SB3-f64"]
    for g, by_k in ours64.items():
        for k, r in by_k.items():
            if r > tol_later and r > 10 * sb64[g][k]:
                failed.append(f"resync {g} at update {k}: ours {r:.1e} vs f64, SB3 {sb64[g][k]:.1e}")
    return failed


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    main()
