"""A robot's arm in MuJoCo, built from the URDF the runtime reads: the physics of a MuJoCo driver.

A driver (docs/drivers.md) publishes its arm's joint state once a tick and applies the torques the
robot sends back. `MujocoArm` is that arm, without the transport: it loads the URDF into MuJoCo as
the runtime's chain reads it and steps it by the run's period under joint torques held over the
step. tests/mujoco.rs checks it against the built-in plant (tests/python/mujoco_plant_check.py):
under the same controller the two give the same trajectory.

What is dropped or changed from MuJoCo's import, and why:

- <visual> and <collision> elements: their meshes are not shipped (the chain needs only the
  inertials), and MuJoCo refuses a URDF whose mesh files are missing.
- Joints off the chain (the Panda's fingers) are welded, as the chain's reader does.
- Each joint's <dynamics damping>, and MuJoCo's armature and friction loss, are set to zero, and
  joint limits are not enforced: the built-in plant has none of them, and the runtime's guard, not
  the physics, keeps a joint within its URDF limits.
- Point masses (the planar arm's) get MuJoCo's smallest inertia floor, 1e-14 kg m², to load.
- Contacts are off: the arm has no collision geometry. The integrator is MuJoCo's RK4, as the
  built-in plant's.
"""

import re

import mujoco
import numpy as np


def build(urdf_path, joints, gravity):
    """MuJoCo's model of the URDF at `urdf_path` whose moving joints are `joints` (the chain's,
    root first), with gravity `gravity` m/s² along −z. Exits with the difference if MuJoCo's
    joints are not the chain's."""
    urdf = open(urdf_path).read()
    urdf = re.sub(r"<visual>.*?</visual>", "", urdf, flags=re.S)
    urdf = re.sub(r"<collision>.*?</collision>", "", urdf, flags=re.S)

    def weld(m):
        name = re.search(r'name="([^"]+)"', m.group(0))
        keep = name is None or name.group(1) in joints
        return m.group(0) if keep else re.sub(r'type="\w+"', 'type="fixed"', m.group(0))

    urdf = re.sub(r"<joint\b[^>]*>", weld, urdf)
    urdf = re.sub(
        r"(<robot\b[^>]*>)", r'\1<mujoco><compiler boundinertia="1e-14"/></mujoco>', urdf, count=1
    )
    model = mujoco.MjModel.from_xml_string(urdf)
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    if names != list(joints):
        raise SystemExit(f"{urdf_path}: MuJoCo's joints {names} are not the chain's {joints}")
    model.opt.gravity[:] = [0.0, 0.0, -gravity]
    return model


class MujocoArm:
    """The arm of `build`, as the built-in plant has it, stepped by `period_s` per tick."""

    def __init__(self, urdf_path, joints, gravity, period_s):
        model = build(urdf_path, joints, gravity)
        model.dof_damping[:] = 0.0
        model.dof_armature[:] = 0.0
        model.dof_frictionloss[:] = 0.0
        model.jnt_limited[:] = 0
        model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
        model.opt.timestep = period_s
        self.model = model
        self.data = mujoco.MjData(model)

    def reset(self, q):
        """At `q`, at rest."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = q
        mujoco.mj_forward(self.model, self.data)

    @property
    def q(self):
        """Joint positions, rad (m), root first."""
        return self.data.qpos.copy()

    @property
    def qd(self):
        """Joint velocities, rad/s (m/s)."""
        return self.data.qvel.copy()

    def step(self, tau):
        """One tick under the joint torques `tau`, N·m (N), held over it."""
        self.data.qfrc_applied[:] = np.asarray(tau, dtype=float)
        mujoco.mj_step(self.model, self.data)
