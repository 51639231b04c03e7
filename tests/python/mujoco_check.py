"""teleop-model's chain against MuJoCo's model of the same URDF (tests/mujoco.rs).

A MuJoCo driver loads a robot's URDF into MuJoCo and lets MuJoCo's physics be the plant; its
builder is examples/drivers/mujoco_arm.py's, used here. This checks that what MuJoCo builds from
the shipped URDFs is the arm the built-in plant integrates: for every state the Rust side wrote,
MuJoCo's joint-space inertia (mj_fullM) and bias force C q̇ + g (qfrc_bias, after mj_forward)
equal the chain's CRBA and C q̇ + g.

MuJoCo's URDF import needs the meshes of <visual> and <collision>, which the repository does not
ship (the chain needs only inertials): they are dropped. Joints off the chain (the Panda's
fingers) are welded, as the chain's reader does. MuJoCo also reads each joint's
<dynamics damping>, a passive force the built-in plant does not have: reported, not compared.
Point masses (planar2) get MuJoCo's smallest inertia floor, `boundinertia`, to load at all.

Entries are compared as entrywise.py says. Prints a JSON report; exits 1 naming the worst entry if
any fails.
"""

import json
import os
import sys

import mujoco
import numpy as np

from entrywise import Worst

# The driver's own builder: what is checked here is what a MuJoCo driver steps.
sys.path.insert(0, os.path.join(os.path.dirname(__file__), "../../examples/drivers"))
from mujoco_arm import build  # noqa: E402


def mujoco_model(robot):
    """MuJoCo's model of the URDF, as the driver builds it (meshes dropped, off-chain joints
    welded)."""
    return build(robot["urdf"], robot["joints"], robot["gravity"])


def main():
    cases = json.load(open(sys.argv[1]))
    worst = Worst("mujoco")
    report = {"mujoco": mujoco.__version__, "states": {}, "damping": {}}
    for robot in cases["robots"]:
        model = mujoco_model(robot)
        data = mujoco.MjData(model)
        name = robot["name"]
        report["damping"][name] = model.dof_damping.tolist()
        for k, state in enumerate(robot["states"]):
            data.qpos[:] = state["q"]
            data.qvel[:] = state["v"]
            mujoco.mj_forward(model, data)
            inertia = np.zeros((model.nv, model.nv))
            mujoco.mj_fullM(model, data, inertia)
            worst.compare(name, k, "crba", state["crba"], inertia)
            worst.compare(name, k, "nonlinear_effects", state["nonlinear_effects"], data.qfrc_bias)
        report["states"][name] = len(robot["states"])
    report["worst"] = {
        robot: {q: {"error": e, "at": at} for q, (e, at) in sorted(quantities.items())}
        for robot, quantities in worst.by_robot.items()
    }
    print(json.dumps(report))
    if worst.failure is not None:
        print(f"mismatch: {worst.failure[1]}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
