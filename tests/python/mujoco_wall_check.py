"""The MuJoCo driver's wall and tip wrench (examples/drivers/mujoco_arm.py), tests/mujoco.rs.

The arm starts at rest a few centimetres in front of a wall (`normal`, `offset`: the runtime's
plane) and is pushed at its tip toward it with a constant force `push`, its own weight and
Coriolis forces cancelled from MuJoCo's state each tick, its motion damped (the tip in task space,
each joint by its own inertia). The first force must come with the tip at the surface (within
`SURFACE_M`); at rest against it, the wall's force must balance the push. Prints a JSON report; exits 1 with the
reason if either fails.
"""

import json
import os
import sys

import mujoco
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "../../examples/drivers"))
from mujoco_arm import MujocoArm  # noqa: E402

# How far from the surface the tip's origin may be when the first force comes, m: the step it
# travels in a tick, with room.
SURFACE_M = 1e-3

# Damping of the tip, N·s/m, and of each joint as a rate, 1/s (times its own inertia).
TIP_DAMPING = 100.0
JOINT_RATE = 20.0


def main():
    case = json.load(open(sys.argv[1]))
    normal = np.asarray(case["normal"], float)
    arm = MujocoArm(
        case["urdf"], case["joints"], case["gravity"], case["period_s"], tip=case["tip"],
        wall=(normal, case["offset"]), stiffness=case["stiffness"], damping=case["damping"],
    )
    arm.reset(case["q0"])
    push = np.asarray(case["push"], float)
    inertia = np.zeros((arm.model.nv, arm.model.nv))
    first_contact, contact_depth = None, None
    for k in range(case["ticks"]):
        wrench = arm.tip_wrench()
        if first_contact is None and np.any(wrench != 0.0):
            # Where the tip's origin was when the first force came: at the surface, if the wall
            # and the tip's sphere are where they are meant to be.
            first_contact = k
            contact_depth = float(normal @ arm.tip_position()) - case["offset"]
        jac = arm.tip_jacobian()
        mujoco.mj_fullM(arm.model, arm.data, inertia)
        tip_v = jac @ arm.qd
        tau = arm.bias() + jac.T @ (push - TIP_DAMPING * tip_v)
        tau -= 2.0 * JOINT_RATE * np.diag(inertia) * arm.qd
        arm.step(tau)
    wrench = arm.tip_wrench()
    report = {
        "first_contact_tick": first_contact,
        "depth_at_first_contact_m": contact_depth,
        "final_force": wrench[:3].tolist(),
        "balance_error": float(np.linalg.norm(wrench[:3] + push)),
        "depth_m": float(normal @ arm.tip_position()) - case["offset"],
        "tip_speed": float(np.linalg.norm(arm.tip_jacobian() @ arm.qd)),
    }
    print(json.dumps(report))
    if first_contact is None:
        sys.exit("the tip never touched the wall")
    if abs(contact_depth) > SURFACE_M:
        sys.exit(f"the first force came with the tip {contact_depth} m from the surface")
    if report["balance_error"] > case["tolerance_n"]:
        sys.exit(f"the wall's force {wrench[:3]} does not balance the push {push}")


if __name__ == "__main__":
    main()
