"""The MuJoCo driver's arm (examples/drivers/mujoco_arm.py) against the built-in plant
(tests/mujoco.rs).

For each robot the Rust side ran the built-in plant for its ticks under a joint PD law with
gravity held at the start, `τ = g(q0) + Kp (q_d(t) − q) − Kd q̇` (per-joint gains),
`q_d,j(t) = q0_j + A sin(2π f t + j)`, and wrote `q(k)` of every tick. This runs the same law on
`MujocoArm`, from MuJoCo's own state each tick, and compares the two trajectories joint by joint.
Prints a JSON report (the largest |Δq| per robot, and at which tick); exits 1 naming the worst if
it passes `tolerance`.
"""

import json
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "../../examples/drivers"))
from mujoco_arm import MujocoArm  # noqa: E402


def main():
    cases = json.load(open(sys.argv[1]))
    report = {"worst": {}}
    failure = None
    period = cases["period_s"]
    for robot in cases["robots"]:
        # The robot's one "state" is its trajectory.
        run = robot["states"][0]
        arm = MujocoArm(robot["urdf"], robot["joints"], robot["gravity"], period)
        q0 = np.asarray(run["q0"], float)
        hold = np.asarray(run["gravity_torques"], float)
        law = run["law"]
        kp, kd = np.asarray(law["kp"], float), np.asarray(law["kd"], float)
        arm.reset(q0)
        phase = np.arange(len(q0), dtype=float)
        worst, at = 0.0, None
        for k, want in enumerate(run["q"]):
            error = np.abs(arm.q - np.asarray(want, float))
            j = int(np.argmax(error))
            if error[j] > worst:
                worst, at = float(error[j]), f"tick {k} joint {j}"
            t = k * period
            target = q0 + law["amplitude"] * np.sin(2.0 * math.pi * law["frequency"] * t + phase)
            tau = hold + kp * (target - arm.q) - kd * arm.qd
            arm.step(tau)
        report["worst"][robot["name"]] = {"error_rad": worst, "at": at}
        if worst > cases["tolerance"] and (failure is None or worst > failure[0]):
            failure = (worst, f"{robot['name']} {at}: |Δq| {worst:.3e} > {cases['tolerance']}")
    print(json.dumps(report))
    if failure is not None:
        print(f"mismatch: {failure[1]}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
