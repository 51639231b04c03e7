"""Pinocchio timed on what shared/urdf/benches/chain.rs times teleop's chain on (docs/benchmarks.md).

The Panda of assets/robots/panda.urdf, tip `panda_hand`, with the two finger joints locked at
neutral (what teleop-urdf welds; as tests/python/pinocchio_check.py builds it), gravity 9.81 along
-z, at the benchmark's state: Q, QD and QDD are read from the Rust file itself, so that both sides
run the very same numbers.

Each function is timed with `timeit` (the number of calls per sample chosen by `autorange`, then
`--repeat` samples); it prints ns per call, the best sample and the median. Every figure includes
the Python-to-C++ call: argument conversion, the numpy array that comes back. To say how much that
is, it also times an empty Python function called with the same arguments and a Pinocchio binding
that does next to nothing with them (`isNormalized(model, q)`: no joint of the Panda has a
quaternion to check), and prints each median less the latter's.

    target/venv/bin/python docs/bench/pinocchio_timing.py [--repeat 15]
"""

import argparse
import pathlib
import re
import statistics
import timeit

import numpy as np
import pinocchio as pin

ROOT = pathlib.Path(__file__).resolve().parents[2]
URDF = ROOT / "assets/robots/panda.urdf"
BENCH = ROOT / "shared/urdf/benches/chain.rs"
TIP = "panda_hand"
CHAIN = [f"panda_joint{i}" for i in range(1, 8)]


def state():
    """Q, QD, QDD as the Rust benchmark writes them (`const Q: [f64; 7] = [...]`)."""
    text = BENCH.read_text()
    out = {}
    for name in ("Q", "QD", "QDD"):
        found = re.search(rf"const {name}: \[f64; 7\] = \[([^\]]*)\];", text)
        if found is None:
            raise SystemExit(f"{BENCH}: no `const {name}: [f64; 7]`")
        out[name] = np.array([float(x) for x in found.group(1).split(",")])
    return out["Q"], out["QD"], out["QDD"]


def panda():
    model = pin.buildModelFromUrdf(str(URDF))
    lock = [model.getJointId(n) for n in list(model.names)[1:] if n not in CHAIN]
    model = pin.buildReducedModel(model, lock, pin.neutral(model))
    assert list(model.names)[1:] == CHAIN, list(model.names)
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    return model, model.createData()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15, help="samples per function")
    args = parser.parse_args()

    model, data = panda()
    q, v, a = state()
    tip = model.getFrameId(TIP, pin.BODY)
    zero = np.zeros(model.nv)
    world = pin.LOCAL_WORLD_ALIGNED

    def empty(model, data, q):
        pass

    def jdot_qdot():
        pin.forwardKinematics(model, data, q, v, zero)
        return pin.getFrameClassicalAcceleration(model, data, tip, world)

    # name as in the Rust benchmark, what Pinocchio runs, the call.
    cases = [
        ("empty Python call", "def empty(model, data, q): pass", lambda: empty(model, data, q)),
        ("trivial binding", "isNormalized(model, q)", lambda: pin.isNormalized(model, q)),
        ("forward_kinematics", "forwardKinematics(q)", lambda: pin.forwardKinematics(model, data, q)),
        (
            "jacobian",
            "computeFrameJacobian(q, tip, LOCAL_WORLD_ALIGNED)",
            lambda: pin.computeFrameJacobian(model, data, q, tip, world),
        ),
        ("rnea", "rnea(q, v, a)", lambda: pin.rnea(model, data, q, v, a)),
        ("nonlinear_effects", "nonLinearEffects(q, v)", lambda: pin.nonLinearEffects(model, data, q, v)),
        ("gravity_torques", "computeGeneralizedGravity(q)", lambda: pin.computeGeneralizedGravity(model, data, q)),
        ("crba", "crba(q) (upper triangle only)", lambda: pin.crba(model, data, q)),
        (
            "regressor",
            "computeJointTorqueRegressor(q, v, a)",
            lambda: pin.computeJointTorqueRegressor(model, data, q, v, a),
        ),
        (
            "jdot_qdot",
            "forwardKinematics(q, v, 0) + getFrameClassicalAcceleration (2 calls)",
            jdot_qdot,
        ),
    ]
    print(f"Pinocchio {pin.__version__}, numpy {np.__version__}; {URDF.relative_to(ROOT)}, tip {TIP}, "
          f"nq {model.nq}; {args.repeat} samples each")
    rows = []
    for name, call, fn in cases:
        timer = timeit.Timer(fn)
        number, _ = timer.autorange()
        samples = [t / number * 1e9 for t in timer.repeat(repeat=args.repeat, number=number)]
        rows.append((name, call, min(samples), statistics.median(samples)))
    overhead = rows[1][3]
    print(f"{'function':<20} {'best ns':>9} {'median ns':>10} {'median - trivial':>17}  Pinocchio")
    for name, call, best, median in rows:
        less = "" if name in ("empty Python call", "trivial binding") else f"{median - overhead:.0f}"
        print(f"{name:<20} {best:9.0f} {median:10.0f} {less:>17}  {call}")


if __name__ == "__main__":
    main()
