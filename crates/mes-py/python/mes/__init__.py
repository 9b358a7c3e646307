"""mes: Multi-Expert Synthesis from Python.

- ``mes.Controller.load(dir)``: a shipped expert, MES policy or checkpoint as
  the on-robot stack of section 3.1 (the 25 Hz policy, the Butterworth
  filters, the 400 Hz PD law): the raw measurements of one tick in, joint
  torques out. The same Rust code the rapier envs run.
- ``mes.make(name, **env_overrides)``: the pendulum, quadruped and dual-arm
  envs as ``gymnasium.Env``.
"""

from ._mes import Controller, __version__, record_episode, workspace_root
from .envs import ENVS, MesEnv, make

__all__ = ["Controller", "ENVS", "MesEnv", "make", "record_episode", "workspace_root", "__version__"]
