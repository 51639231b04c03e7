"""Entry-by-entry comparison of the chain's numbers with an outside tool's (pinocchio_check.py,
mujoco_check.py).

An entry passes when |rust − tool| ≤ TOLERANCE · max(|tool|, FLOOR · scale, FLOOR), where scale
is the largest |entry| of that quantity at that state: relative to the entry itself, and for
near-zero entries (cancellations) relative to a thousandth of the quantity's size, with an
absolute floor of 1e-12 where the whole quantity is below 1.
"""

import sys

import numpy as np

TOLERANCE = 1e-9
FLOOR = 1e-3


class Worst:
    """The largest error seen per robot and quantity, and the worst entry overall."""

    def __init__(self, tool):
        self.tool = tool
        self.by_robot = {}
        self.failure = None

    def compare(self, robot, k, name, rust, reference):
        rust, reference = np.asarray(rust, float), np.asarray(reference, float)
        if rust.shape != reference.shape:
            sys.exit(f"{robot} state {k} {name}: shape {rust.shape}, {self.tool}'s {reference.shape}")
        scale = float(np.max(np.abs(reference))) if reference.size else 0.0
        bound = np.maximum(np.abs(reference), max(FLOOR * scale, FLOOR))
        error = np.abs(rust - reference) / bound
        if not np.all(np.isfinite(rust)):
            error = np.where(np.isfinite(rust), error, np.inf)
        at = np.unravel_index(int(np.argmax(error)), error.shape)
        worst = float(error[at])
        seen = self.by_robot.setdefault(robot, {})
        if worst >= seen.get(name, (-1.0, ""))[0]:
            where = f"state {k} {name}{list(map(int, at))}"
            seen[name] = (worst, where)
        if worst > TOLERANCE and (self.failure is None or worst > self.failure[0]):
            self.failure = (
                worst,
                f"{robot} state {k} {name}{list(map(int, at))}: rust {float(rust[at])!r}, "
                f"{self.tool} {float(reference[at])!r} (relative error {worst:.3e} > {TOLERANCE})",
            )
