"""mes.make: the envs as gymnasium envs."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mes


@pytest.mark.parametrize("name", ["pendulum", "trot", "gait_recovery", "grasp"])
def test_each_env_passes_gymnasiums_checker(name):
    env = mes.make(name)
    check_env(env, skip_render_check=True)


def test_the_same_seed_gives_the_same_episode_and_the_observation_is_named():
    env = mes.make("trot", sim={"episode_s": 1.0})
    assert len(env.observation_names) == env.observation_space.shape[0]
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=3)
        trace = [obs]
        done = False
        while not done:
            obs, reward, terminated, truncated, info = env.step(np.zeros(12, dtype=np.float32))
            trace.append(obs)
            done = terminated or truncated
        assert truncated and len(trace) == 26
        assert "reward_terms" in info and info["unstable"] is False
        runs.append(np.stack(trace))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_overrides_are_checked_like_config_files():
    with pytest.raises(ValueError, match="episode_len"):
        mes.make("trot", sim={"episode_len": 5.0})
    with pytest.raises(ValueError, match="unknown env"):
        mes.make("cartpole")
    with pytest.raises(OSError, match="nowhere.toml"):
        mes.make("nowhere.toml")
    env = mes.make("pendulum")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action.*3 values, expected 1"):
        env.step(np.zeros(3, dtype=np.float32))
