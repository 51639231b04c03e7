"""What one tick of the MuJoCo driver's arm costs (docs/drivers.md, docs/benchmarks.md).

The Panda of assets/robots/panda.urdf (tip `panda_hand`) as examples/drivers/mujoco_arm.py builds
it, at panda-wall.toml's start, stepped by 1 ms under zero torque: `MujocoArm.step` (MuJoCo's RK4
and the forward pass after it) and `MujocoArm.tip_wrench`, each timed with `timeit` over 20 000
calls, three samples, free and with panda-wall's wall in front of the tip. Every figure includes
the Python-to-C call.

    target/venv/bin/python docs/bench/mujoco_step.py
"""

import pathlib
import sys
import timeit

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "examples/drivers"))
from mujoco_arm import MujocoArm  # noqa: E402

JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
Q0 = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
CALLS = 20_000


def main():
    urdf = ROOT / "assets/robots/panda.urdf"
    # panda-wall's wall: normal +x through the start's tip (0.307 m).
    for name, wall in (("free", None), ("wall", ([1.0, 0.0, 0.0], 0.307))):
        arm = MujocoArm(urdf, JOINTS, 9.81, 0.001, tip="panda_hand", wall=wall)
        arm.reset(Q0)
        tau = np.zeros(7)
        for _ in range(3):
            step = timeit.timeit(lambda: arm.step(tau), number=CALLS) / CALLS
            wrench = timeit.timeit(arm.tip_wrench, number=CALLS) / CALLS
            print(f"{name}: step {step * 1e6:.1f} µs, tip_wrench {wrench * 1e6:.1f} µs")


if __name__ == "__main__":
    main()
