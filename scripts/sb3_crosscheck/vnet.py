"""mes-sac's V-network variant (the paper's eqs. 7-9) against a hand-written
torch version: stable-baselines3 has no V network, so this is the check for
`Variant::ValueNet`.

Reads the folder `cargo run --release -p mes-sac --example sb3_crosscheck --
--variant value-net --out DIR` wrote. Every update starts from our state
(weights and log alpha before it; the torch Adam moments are its own):

- y = r + gamma (1 - done) V_target(s')            (eq. 8's target)
- a~ = tanh(mu + sigma eps), log pi exact (as mes-sac)
- actor loss = mean(alpha log pi(a~|s) - min_j Q_j(s, a~))      (eq. 6)
- critic loss = sum_j 0.5 mean((Q_j(s, a) - y)^2)               (eq. 8)
- V loss = 0.5 mean((V(s) - [min_j Q_j(s, a~) - alpha log pi])^2) (eq. 9)
- temperature gradient -(mean log pi + H); Adam on all; Polyak V_target.

All losses use the networks before the update (the order of mes-sac's V
variant). Runs in float32 and float64 and prints max rel diffs (max |a - b|
over max |ours| per tensor; scalars over their max over the run); exits 1
when ours is beyond `--tol` (update 1) or `--tol-later` of float64 and
beyond 10x torch-f32's own error against it.
"""

import argparse
import csv
import json
import math
import sys
from pathlib import Path

import numpy as np
import torch as th
import torch.nn.functional as F
from safetensors.numpy import load_file

th.set_num_threads(1)
NETS = ("actor", "q1", "q2", "v", "v_target")
PAIRS = [("ours", "f32"), ("ours", "f64"), ("f32", "f64")]


class Torch:
    """The V variant's update in torch, of one dtype."""

    def __init__(self, cfg, init, dtype):
        self.cfg, self.dtype = cfg, dtype
        self.p = {}
        for net in NETS:
            for i in range(len(cfg["hidden"]) + 1):
                for kind in ("weight", "bias"):
                    name = f"{net}.layers.{i}.{kind}"
                    self.p[name] = th.nn.Parameter(th.tensor(init[name], dtype=dtype))
        self.log_alpha = th.nn.Parameter(th.tensor(float(init["log_alpha"][0, 0]), dtype=dtype))
        lr = cfg["lr"]
        group = lambda net: [v for k, v in self.p.items() if k.startswith(net + ".")]  # noqa: E731
        self.opts = {
            "actor": th.optim.Adam(group("actor"), lr=lr),
            "q": th.optim.Adam(group("q1") + group("q2"), lr=lr),
            "v": th.optim.Adam(group("v"), lr=lr),
            "alpha": th.optim.Adam([self.log_alpha], lr=lr),
        }

    def mlp(self, net, x):
        n = len(self.cfg["hidden"]) + 1
        for i in range(n):
            x = x @ self.p[f"{net}.layers.{i}.weight"] + self.p[f"{net}.layers.{i}.bias"]
            if i < n - 1:
                x = F.relu(x)
        return x

    def load(self, tensors, prefix):
        with th.no_grad():
            for name, p in self.p.items():
                p.copy_(th.from_numpy(tensors[prefix + name]))
            self.log_alpha.copy_(th.tensor(float(tensors[prefix + "log_alpha"][0, 0])))

    def update(self, u):
        t = lambda name: th.from_numpy(u[name]).to(self.dtype)  # noqa: E731
        obs, act, rew, nxt, done, eps = (t(n) for n in
                                         ("batch.obs", "batch.act", "batch.reward", "batch.next_obs",
                                          "batch.done", "noise.eps"))
        d, cfg = self.cfg["act_dim"], self.cfg
        alpha = th.exp(self.log_alpha.detach())
        with th.no_grad():
            y = rew + cfg["gamma"] * (1 - done) * self.mlp("v_target", nxt)
        out = self.mlp("actor", obs)
        mu, log_std = out[:, :d], out[:, d:].clamp(cfg["log_std_min"], cfg["log_std_max"])
        u_ = mu + log_std.exp() * eps
        log_pi = (-0.5 * eps**2 - log_std - 0.5 * math.log(2 * math.pi)).sum(1, keepdim=True)
        log_pi = log_pi - (2 * (math.log(2) - u_ - F.softplus(-2 * u_))).sum(1, keepdim=True)
        sa_pi = th.cat([obs, th.tanh(u_)], 1)
        q_pi = th.minimum(self.mlp("q1", sa_pi), self.mlp("q2", sa_pi))
        actor_loss = (alpha * log_pi - q_pi).mean()
        soft_v = (q_pi - alpha * log_pi).detach()
        sa = th.cat([obs, act], 1)
        q1_loss = 0.5 * F.mse_loss(self.mlp("q1", sa), y)
        q2_loss = 0.5 * F.mse_loss(self.mlp("q2", sa), y)
        v_loss = 0.5 * F.mse_loss(self.mlp("v", obs), soft_v)
        alpha_loss = -(self.log_alpha * (log_pi.detach() + cfg["target_entropy"])).mean()
        for p in list(self.p.values()) + [self.log_alpha]:
            p.grad = None
        # Each loss's gradient reaches only its own networks (the actor
        # loss's part in the critics is dropped, as the critics are constants there).
        actor_loss.backward(inputs=[p for k, p in self.p.items() if k.startswith("actor.")])
        (q1_loss + q2_loss).backward(inputs=[p for k, p in self.p.items() if k.startswith(("q1.", "q2."))])
        v_loss.backward(inputs=[p for k, p in self.p.items() if k.startswith("v.")])
        alpha_loss.backward(inputs=[self.log_alpha])
        rec = {
            "q1_loss": q1_loss.item(), "q2_loss": q2_loss.item(), "critic_loss": (q1_loss + q2_loss).item(),
            "v_loss": v_loss.item(), "actor_loss": actor_loss.item(), "alpha": alpha.item(),
            "q_target": y.numpy(), "grad.log_alpha": self.log_alpha.grad.detach().numpy().reshape(1),
        }
        for k, p in self.p.items():
            if not k.startswith("v_target."):
                rec["grad." + k] = p.grad.detach().clone().numpy()
        for opt in self.opts.values():
            opt.step()
        with th.no_grad():
            tau = cfg["tau"]
            for k, p in self.p.items():
                if k.startswith("v_target."):
                    p.mul_(1 - tau).add_(self.p["v." + k[len("v_target."):]], alpha=tau)
        for k, p in self.p.items():
            rec["after." + k] = p.detach().clone().numpy()
        rec["log_alpha"] = self.log_alpha.detach().numpy().reshape(1)
        return rec


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dir", type=Path)
    ap.add_argument("--tol", type=float, default=1e-5, help="relative tolerance at the first update")
    ap.add_argument("--tol-later", type=float, default=1e-4, help="the same at later updates")
    args = ap.parse_args()
    cfg = json.loads((args.dir / "config.json").read_text())
    if cfg["variant"] != "value_net":
        sys.exit("expects --variant value-net output")
    init = load_file(str(args.dir / "init.safetensors"))
    runs = {"f32": Torch(cfg, init, th.float32), "f64": Torch(cfg, init, th.float64)}
    ours_rows = list(csv.DictReader(open(args.dir / "ours.csv")))
    worst, prev, failed = {}, None, []
    for k in range(1, cfg["updates"] + 1):
        u = load_file(str(args.dir / f"update_{k:03}.safetensors"))
        got = {}
        for name, r in runs.items():
            if prev is not None:
                r.load(prev, "after.")
            got[name] = r.update(u)
        row = {key: float(v) for key, v in ours_rows[k - 1].items()}
        ours = {"q1_loss": row["q1_loss"], "q2_loss": row["q2_loss"], "critic_loss": row["q_loss"],
                "v_loss": row["v_loss"], "actor_loss": row["pi_loss"], "alpha": row["alpha"],
                "q_target": u["q_target"], "grad.log_alpha": u["grad.log_alpha"][0],
                "log_alpha": u["after.log_alpha"][0]}
        ours.update({q: v for q, v in u.items() if q.startswith(("grad.actor", "grad.q", "grad.v", "after."))
                     and q != "after.log_alpha"})
        got["ours"] = ours
        for q, o in ours.items():
            scale = float(np.max(np.abs(np.asarray(o, np.float64))))
            for a, b in PAIRS:
                d = float(np.max(np.abs(np.asarray(got[a][q], np.float64) - np.asarray(got[b][q], np.float64))))
                worst.setdefault((f"{a}-{b}", q), []).append((k, d, scale))
        prev = u
    print(f"V-net variant against hand-written torch {th.__version__}: data {cfg['data']}, obs {cfg['obs_dim']}, "
          f"act {cfg['act_dim']}, {cfg['updates']} resynced updates; max rel diff over all updates")
    groups = {}
    for (name, q), series in worst.items():
        scalar = np.asarray(ours[q]).size == 1
        run_scale = max(s for _, _, s in series)
        rels = [a / (run_scale if scalar else s) if (run_scale if scalar else s) > 0 else 0.0 for _, a, s in series]
        parts = q.split(".")
        g = f"{parts[0]}.{parts[1]}" if parts[0] in ("grad", "after") and len(parts) > 2 else q
        cur = groups.setdefault(g, {}).setdefault(name, [0.0] * len(rels))
        groups[g][name] = [max(x, y) for x, y in zip(cur, rels)]
    print(f"  {'quantity':<18} {'ours vs f32':>12} {'ours vs f64':>12} {'f32 vs f64':>12}")
    for g, by in groups.items():
        print(f"  {g:<18}" + "".join(f" {max(by[f'{a}-{b}']):12.1e}" for a, b in PAIRS))
        for k, r in enumerate(by["ours-f64"], 1):
            if r > (args.tol if k == 1 else args.tol_later) and r > 10 * by["f32-f64"][k - 1]:
                failed.append(f"{g} at update {k}: {r:.1e}")
    if failed:
        print("BEYOND TOLERANCE:", "; ".join(failed[:10]))
        sys.exit(1)
    print(f"within tolerance: ours within {args.tol:g} of float64 at update 1 and {args.tol_later:g} later, "
          "or within 10x torch-f32's own error against it")


if __name__ == "__main__":
    main()
