"""teleop-model's chain checked by Pinocchio (tests/pinocchio.rs, docs/model.md §8.6).

Reads the states and results that the Rust side computed (a JSON file), loads the same URDFs with
Pinocchio, locks every joint that is not on the Rust chain at its neutral position (what the
URDF reader welds), recomputes forward kinematics, the tip Jacobian (LOCAL_WORLD_ALIGNED), J̇q̇,
RNEA, C q̇ + g, g, CRBA, the joint-torque regressor and the inertial parameters, and compares
every entry. Also checks Y_rust π_pinocchio = τ_pinocchio.

Entries are compared as entrywise.py says.

Prints a JSON report (the worst error per robot and quantity) on stdout; exits 1 naming the worst
entry if any fails.
"""

import json
import sys

import numpy as np
import pinocchio as pin

from entrywise import FLOOR, TOLERANCE, Worst


def pinocchio_model(robot):
    """The URDF's model with the off-chain joints locked at neutral, gravity as the Rust side's."""
    model = pin.buildModelFromUrdf(robot["urdf"])
    chain = robot["joints"]
    lock = [model.getJointId(name) for name in list(model.names)[1:] if name not in chain]
    if lock:
        model = pin.buildReducedModel(model, lock, pin.neutral(model))
    names = list(model.names)[1:]
    if names != chain:
        sys.exit(f"{robot['name']}: Pinocchio's joints {names} are not the chain's {chain}")
    model.gravity.linear = np.array([0.0, 0.0, -robot["gravity"]])
    return model


def configuration(model, q):
    """Pinocchio's configuration vector: (cos q, sin q) for an unbounded revolute joint."""
    config = np.zeros(model.nq)
    for joint, angle in zip(list(model.joints)[1:], q):
        if joint.nq == 2:
            config[joint.idx_q : joint.idx_q + 2] = [np.cos(angle), np.sin(angle)]
        else:
            config[joint.idx_q] = angle
    return config


def pose(se3):
    """Rotation (row by row) then translation, as the Rust side writes a Pose."""
    return np.concatenate([se3.rotation.reshape(-1), se3.translation])


def pinocchio_state(model, data, tip, state):
    """Every quantity the Rust side wrote, for one state, by Pinocchio."""
    q = configuration(model, state["q"])
    v, a = np.array(state["v"]), np.array(state["a"])
    zero = np.zeros(model.nv)
    # Classical tip acceleration at q̈ = 0 is J̇ q̇ (LOCAL_WORLD_ALIGNED).
    pin.forwardKinematics(model, data, q, v, zero)
    pin.updateFramePlacements(model, data)
    acc = pin.getFrameClassicalAcceleration(model, data, tip, pin.LOCAL_WORLD_ALIGNED)
    out = {
        "joint_poses": np.array([pose(data.oMi[i]) for i in range(1, model.njoints)]),
        "tip": pose(data.oMf[tip]),
        "jdot_qdot": np.concatenate([acc.linear, acc.angular]),
        "jacobian": pin.computeFrameJacobian(model, data, q, tip, pin.LOCAL_WORLD_ALIGNED).copy(),
        "rnea": pin.rnea(model, data, q, v, a).copy(),
        "nonlinear_effects": pin.nonLinearEffects(model, data, q, v).copy(),
        "gravity": pin.computeGeneralizedGravity(model, data, q).copy(),
    }
    upper = np.triu(pin.crba(model, data, q))  # only the upper triangle is filled
    out["crba"] = upper + np.triu(upper, 1).T
    out["regressor"] = pin.computeJointTorqueRegressor(model, data, q, v, a).copy()
    return out


def main():
    with open(sys.argv[1]) as f:
        cases = json.load(f)
    worst = Worst("pinocchio")
    counts = {}
    for robot in cases["robots"]:
        model = pinocchio_model(robot)
        data = model.createData()
        tip = model.getFrameId(robot["tip"], pin.BODY)
        if tip >= model.nframes:
            sys.exit(f"{robot['name']}: Pinocchio has no body frame `{robot['tip']}`")
        name = robot["name"]
        params = np.concatenate([model.inertias[i].toDynamicParameters() for i in range(1, model.njoints)])
        worst.compare(name, "-", "parameters", robot["parameters"], params)
        for k, state in enumerate(robot["states"]):
            reference = pinocchio_state(model, data, tip, state)
            for quantity, value in reference.items():
                worst.compare(name, k, quantity, state[quantity], value)
            # Y π = τ with Pinocchio's own π and τ: the Rust regressor, and Pinocchio's, on them.
            y = np.array(state["regressor"])
            worst.compare(name, k, "Y_rust·π_pinocchio", y @ params, reference["rnea"])
            worst.compare(name, k, "Y_pinocchio·π_pinocchio", reference["regressor"] @ params, reference["rnea"])
        counts[name] = len(robot["states"])
    report = {
        "pinocchio": pin.__version__,
        "tolerance": TOLERANCE,
        "floor": FLOOR,
        "states": counts,
        "worst": {
            robot: {q: {"error": e, "at": at} for q, (e, at) in sorted(quantities.items())}
            for robot, quantities in worst.by_robot.items()
        },
    }
    print(json.dumps(report, indent=1))
    if worst.failure is not None:
        print(f"mismatch: {worst.failure[1]}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
