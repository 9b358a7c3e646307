"""The mes envs as ``gymnasium.Env``."""

from __future__ import annotations

import json
import os

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _mes

#: Registered names and the run configs whose ``[env]`` they build
#: (relative to :func:`mes.workspace_root`).
ENVS = {
    "pendulum": "configs/pendulum.toml",
    "trot": "configs/experts/trot.toml",
    "gait_recovery": "configs/experts/gait_recovery.toml",
    "robust": "configs/locomotion/robust_mes.toml",
    "pregrasp": "configs/dual_arm/pregrasp.toml",
    "grasp": "configs/dual_arm/grasp.toml",
    "cooperative": "configs/dual_arm/cooperative.toml",
}


class MesEnv(gym.Env):
    """The env of a run config (any ``[env]`` section mes trains on).

    ``reset(seed=s)`` gives the same episode as ``cargo xtask`` with seed
    ``s``; ``reset()`` without a seed draws the next one from the env's
    ``np_random``. ``info`` holds the weighted reward terms and ``unstable``.
    """

    metadata = {"render_modes": []}

    def __init__(self, config: str | os.PathLike, **env_overrides):
        path = os.fspath(config)
        if not os.path.isabs(path):
            path = os.path.join(_mes.workspace_root(), path)
        self.config_path = path
        self._env = _mes.Env(path, json.dumps(env_overrides))
        low, high = self._env.observation_bounds
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        low, high = self._env.action_bounds
        self.action_space = spaces.Box(low, high, dtype=np.float32)
        self.observation_names = self._env.observation_names

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        episode_seed = seed if seed is not None else int(self.np_random.integers(0, 2**63))
        return self._env.reset(episode_seed), {}

    def step(self, action):
        return self._env.step(np.asarray(action, dtype=np.float32))


def make(name: str, **env_overrides) -> MesEnv:
    """A registered env (``mes.ENVS``) or any run config file by path.

    Keyword arguments override fields of the config's ``[env]`` table,
    recursively: ``mes.make("trot", sim={"episode_s": 5.0})``. Unknown or
    out-of-range fields raise ``ValueError`` naming them.
    """
    if name in ENVS:
        return MesEnv(ENVS[name], **env_overrides)
    if name.endswith(".toml"):
        return MesEnv(name, **env_overrides)
    raise ValueError(f"unknown env {name!r}: known {sorted(ENVS)}, or a run config .toml path")
