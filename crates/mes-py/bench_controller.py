"""Cost of one `mes.Controller.tick` called from Python (issue 31's goal:
<= 10 us per 400 Hz tick without the policy step, <= 40 us amortised with
it). Run from the repository root after `pip install ./crates/mes-py`:

    python3 crates/mes-py/bench_controller.py [POLICY_DIR]

It replays a recorded rapier episode's measurements (float64 arrays,
`out=`), so every tick does real filtering and every 16th a real policy
step; prints the median over repeats of the per-tick mean, split by ticks
with and without a policy step.
"""

import statistics
import sys
import time

import numpy as np

import mes

MEASURED = ["joint_pos", "joint_vel", "base_lin_vel", "base_ang_vel", "gravity", "base_height", "foot_force"]


def main(policy):
    rec = mes.record_episode(policy, 1, 100)
    arrays = [k for k in MEASURED if k != "base_height"]
    ticks = [
        {**{k: np.ascontiguousarray(rec[k][i]) for k in arrays}, "base_height": float(rec["base_height"][i])}
        for i in range(len(rec["torque"]))
    ]
    c = mes.Controller.load(policy)
    out = np.empty(12)
    per_step = c.ticks_per_step
    with_policy, without = [], []
    for _ in range(7):
        c.reset(**ticks[0], action=rec["start_action"])
        times = []
        for t in ticks:
            t0 = time.perf_counter_ns()
            c.tick(**t, out=out)
            times.append(time.perf_counter_ns() - t0)
        with_policy.append(statistics.mean(times[0::per_step]) / 1e3)
        without.append(statistics.mean([x for i, x in enumerate(times) if i % per_step]) / 1e3)
    a, b = statistics.median(without), statistics.median(with_policy)
    print(f"{policy}: {len(ticks)} ticks x 7")
    print(f"  tick without the policy step: {a:.1f} us")
    print(f"  tick with the policy step:    {b:.1f} us")
    print(f"  amortised over {per_step} ticks:     {(a * (per_step - 1) + b) / per_step:.1f} us")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "assets/policies/robust_mela")
