"""mes.Controller: the shipped policies as the on-robot stack."""

import os

import numpy as np
import pytest

import mes

ROOT = mes.workspace_root()
POLICIES = ["assets/policies/robust_mela", "assets/experts/trot_rl", "assets/experts/gait_recovery"]
MEASURED = ["joint_pos", "joint_vel", "base_lin_vel", "base_ang_vel", "gravity", "base_height", "foot_force"]


def replay(policy, rec):
    c = mes.Controller.load(os.path.join(ROOT, policy))
    c.set_start_time(rec["start_time_s"])
    c.set_torque_limits(rec["torque_limit"])
    first = {k: rec[k][0] for k in MEASURED}
    c.reset(**first, action=rec["start_action"])
    out = np.empty(12)
    torques = np.empty_like(rec["torque"])
    for i in range(len(rec["torque"])):
        tick = {k: rec[k][i] for k in MEASURED}
        torques[i] = c.tick(**tick, out=out)
    return torques


@pytest.mark.parametrize("policy", POLICIES)
def test_a_recorded_rapier_episode_gives_the_same_torques(policy):
    rec = mes.record_episode(os.path.join(ROOT, policy), 4, 40)
    assert rec["torque"].shape[1] == 12 and rec["torque"].shape[0] >= 160
    torques = replay(policy, rec)
    np.testing.assert_allclose(torques, rec["torque"], rtol=0, atol=1e-6)
    assert np.abs(rec["torque"]).max() > 1.0


def test_the_controller_describes_itself():
    c = mes.Controller.load(os.path.join(ROOT, "assets/policies/robust_mela"))
    assert len(c.joint_names) == 12 and c.joint_names[0].endswith("HAA")
    assert c.ticks_per_step == 16
    assert "base_height" in c.observation_names
    assert "robust_mela" in repr(c)


def test_one_tick_gives_torques_and_a_first_observation():
    c = mes.Controller.load(os.path.join(ROOT, "assets/experts/trot_rl"))
    stand = dict(
        joint_pos=np.zeros(12), joint_vel=np.zeros(12), base_lin_vel=[0.0, 0.0, 0.0],
        base_ang_vel=[0.0, 0.0, 0.0], gravity=[0.0, 0.0, -1.0], base_height=0.5,
    )
    tau = c.tick(**stand)
    assert tau.shape == (12,) and np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= 40.0)
    assert c.observation.shape == (len(c.observation_names),)


def test_bad_input_raises_with_the_argument_named():
    with pytest.raises(ValueError, match="not a run or checkpoint"):
        mes.Controller.load(os.path.join(ROOT, "configs"))
    with pytest.raises(ValueError, match="env.name"):
        mes.Controller.load(os.path.join(ROOT, "assets/experts/grasp_standoff"))
    c = mes.Controller.load(os.path.join(ROOT, "assets/experts/trot_rl"))
    good = dict(
        joint_pos=np.zeros(12), joint_vel=np.zeros(12), base_lin_vel=np.zeros(3),
        base_ang_vel=np.zeros(3), gravity=[0.0, 0.0, -1.0], base_height=0.5,
    )
    with pytest.raises(ValueError, match="joint_vel.*11 values, expected 12"):
        c.tick(**{**good, "joint_vel": np.zeros(11)})
    with pytest.raises(ValueError, match="gravity.*non-finite"):
        c.tick(**{**good, "gravity": [0.0, np.nan, -1.0]})
    with pytest.raises(ValueError, match="out.*expected 12"):
        c.tick(**good, out=np.zeros(3))
    with pytest.raises(ValueError, match="tau_max"):
        c.set_torque_limits(np.full(12, -1.0))
