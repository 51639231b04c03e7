"""The MuJoCo driver's wall and tip wrench (examples/drivers/mujoco_arm.py), tests/mujoco.rs.

The arm starts at rest a few centimetres in front of a wall (`normal`, `offset`: the runtime's
plane) and is pushed at its tip toward it with a constant force `push`, its own weight and
Coriolis forces cancelled from MuJoCo's state each tick, its motion damped (the tip in task space,
each joint by its own inertia). Until the tip reaches the surface the tip wrench must be zero; at
rest against it, the wall's force must balance the push. Prints a JSON report; exits 1 with the
reason if either fails.
"""

import json
import os
import sys

import mujoco
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "../../examples/drivers"))
from mujoco_arm import MujocoArm  # noqa: E402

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
    first_contact, early_force = None, 0.0
    for k in range(case["ticks"]):
        wrench = arm.tip_wrench()
        depth = float(normal @ arm.tip_position()) - case["offset"]
        if first_contact is None:
            if np.any(wrench != 0.0):
                first_contact = k
            elif depth < -1e-3:
                early_force = max(early_force, float(np.abs(wrench).max()))
        jac = arm.tip_jacobian()
        mujoco.mj_fullM(arm.model, arm.data, inertia)
        tip_v = jac @ arm.qd
        tau = arm.bias() + jac.T @ (push - TIP_DAMPING * tip_v)
        tau -= 2.0 * JOINT_RATE * np.diag(inertia) * arm.qd
        arm.step(tau)
    wrench = arm.tip_wrench()
    report = {
        "first_contact_tick": first_contact,
        "force_before_contact": early_force,
        "final_force": wrench[:3].tolist(),
        "balance_error": float(np.linalg.norm(wrench[:3] + push)),
        "depth_m": float(normal @ arm.tip_position()) - case["offset"],
        "tip_speed": float(np.linalg.norm(arm.tip_jacobian() @ arm.qd)),
    }
    print(json.dumps(report))
    if first_contact is None:
        sys.exit("the tip never touched the wall")
    if early_force != 0.0:
        sys.exit(f"a force of {early_force} N before the tip reached the wall")
    if report["balance_error"] > case["tolerance_n"]:
        sys.exit(f"the wall's force {wrench[:3]} does not balance the push {push}")


if __name__ == "__main__":
    main()
