"""teleop-model's chain against MuJoCo's model of the same URDF (tests/mujoco.rs).

The MuJoCo driver of a later step loads a robot's URDF into MuJoCo and lets MuJoCo's physics be
the plant. This checks that what MuJoCo builds from the shipped URDFs is the arm the built-in
plant integrates: for every state the Rust side wrote, MuJoCo's joint-space inertia (mj_fullM)
and bias force C q̇ + g (qfrc_bias, after mj_forward) equal the chain's CRBA and C q̇ + g.

MuJoCo's URDF import needs the meshes of <visual> and <collision>, which the repository does not
ship (the chain needs only inertials): they are dropped. Joints off the chain (the Panda's
fingers) are welded, as the chain's reader does. MuJoCo also reads each joint's
<dynamics damping>, a passive force the built-in plant does not have: reported, not compared.
Point masses (planar2) get MuJoCo's smallest inertia floor, `boundinertia`, to load at all.

An entry passes when |rust − mujoco| ≤ TOLERANCE · max(|mujoco|, FLOOR · scale, FLOOR), as in
pinocchio_check.py. Prints a JSON report; exits 1 naming the worst entry if any fails.
"""

import json
import re
import sys

import mujoco
import numpy as np

TOLERANCE = 1e-9
FLOOR = 1e-3


def mujoco_model(robot):
    """MuJoCo's model of the URDF, meshes dropped, off-chain joints welded."""
    urdf = open(robot["urdf"]).read()
    urdf = re.sub(r"<visual>.*?</visual>", "", urdf, flags=re.S)
    urdf = re.sub(r"<collision>.*?</collision>", "", urdf, flags=re.S)
    chain = robot["joints"]

    def weld(m):
        name = re.search(r'name="([^"]+)"', m.group(0))
        keep = name is None or name.group(1) in chain
        return m.group(0) if keep else re.sub(r'type="\w+"', 'type="fixed"', m.group(0))

    urdf = re.sub(r"<joint\b[^>]*>", weld, urdf)
    # planar2's links are point masses, which MuJoCo refuses as moving bodies: a floor on the
    # inertia of 1e-14 kg m² (MuJoCo's own compiler option) lets it load them and changes M by
    # that much, far below the tolerance. The Panda's and the UR5's inertias are 1e-4 and more.
    urdf = re.sub(r"(<robot\b[^>]*>)", r'\1<mujoco><compiler boundinertia="1e-14"/></mujoco>', urdf, 1)
    model = mujoco.MjModel.from_xml_string(urdf)
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    if names != chain:
        sys.exit(f"{robot['name']}: MuJoCo's joints {names} are not the chain's {chain}")
    model.opt.gravity[:] = [0.0, 0.0, -robot["gravity"]]
    return model


def main():
    cases = json.load(open(sys.argv[1]))
    report = {"states": {}, "worst": {}, "damping": {}}
    failure = None
    for robot in cases["robots"]:
        model = mujoco_model(robot)
        data = mujoco.MjData(model)
        report["damping"][robot["name"]] = model.dof_damping.tolist()
        worst = {}
        for k, state in enumerate(robot["states"]):
            data.qpos[:] = state["q"]
            data.qvel[:] = state["v"]
            mujoco.mj_forward(model, data)
            inertia = np.zeros((model.nv, model.nv))
            mujoco.mj_fullM(model, data, inertia)
            for name, ours, theirs in [
                ("crba", state["crba"], inertia),
                ("nonlinear_effects", state["nonlinear_effects"], data.qfrc_bias),
            ]:
                ours, theirs = np.asarray(ours, float), np.asarray(theirs, float)
                scale = float(np.max(np.abs(theirs)))
                bound = np.maximum(np.abs(theirs), max(FLOOR * scale, FLOOR))
                error = float(np.max(np.abs(ours - theirs) / bound))
                if not np.all(np.isfinite(ours)):
                    error = float("inf")
                worst[name] = max(worst.get(name, 0.0), error)
                if error > TOLERANCE and (failure is None or error > failure[0]):
                    failure = (error, f"{robot['name']} state {k} {name}: {ours} against {theirs}")
        report["states"][robot["name"]] = len(robot["states"])
        report["worst"][robot["name"]] = worst
    print(json.dumps(report))
    if failure:
        sys.exit(f"relative error {failure[0]:.3g} > {TOLERANCE}: {failure[1]}")


if __name__ == "__main__":
    main()
