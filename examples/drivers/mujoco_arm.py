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
- Links joined by fixed joints stay bodies of their own (`fusestatic="false"`), so that the tip
  link can be found by name; the dynamics are the same.
- Contacts are off unless a wall is asked for; then the one contact is a sphere at the tip
  against the wall's plane (`MujocoArm`). The integrator is MuJoCo's RK4, as the built-in
  plant's.
"""

import re

import mujoco
import numpy as np


def spec_of(urdf_path, joints):
    """MuJoCo's specification of the URDF at `urdf_path` whose moving joints are `joints` (the
    chain's, root first): meshes dropped, off-chain joints welded, every link kept as a body of its
    own (so that the tip link is there by name)."""
    urdf = open(urdf_path).read()
    urdf = re.sub(r"<visual>.*?</visual>", "", urdf, flags=re.S)
    urdf = re.sub(r"<collision>.*?</collision>", "", urdf, flags=re.S)

    def weld(m):
        name = re.search(r'name="([^"]+)"', m.group(0))
        keep = name is None or name.group(1) in joints
        return m.group(0) if keep else re.sub(r'type="\w+"', 'type="fixed"', m.group(0))

    urdf = re.sub(r"<joint\b[^>]*>", weld, urdf)
    urdf = re.sub(
        r"(<robot\b[^>]*>)",
        r'\1<mujoco><compiler boundinertia="1e-14" fusestatic="false"/></mujoco>',
        urdf,
        count=1,
    )
    return mujoco.MjSpec.from_string(urdf)


def checked(model, urdf_path, joints, gravity):
    """`model` with gravity `gravity` m/s² along −z; exits with the difference if its joints are
    not the chain's."""
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    if names != list(joints):
        raise SystemExit(f"{urdf_path}: MuJoCo's joints {names} are not the chain's {joints}")
    model.opt.gravity[:] = [0.0, 0.0, -gravity]
    return model


def build(urdf_path, joints, gravity):
    """MuJoCo's model of the URDF (`spec_of`), with gravity `gravity` m/s² along −z."""
    return checked(spec_of(urdf_path, joints).compile(), urdf_path, joints, gravity)


def quat_z_to(direction):
    """The unit quaternion (w, x, y, z) that turns +z onto the unit vector `direction`."""
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    z = np.array([0.0, 0.0, 1.0])
    c = float(np.dot(z, d))
    if c < -1.0 + 1e-12:
        return [0.0, 1.0, 0.0, 0.0]
    axis = np.cross(z, d)
    q = np.array([1.0 + c, *axis])
    return (q / np.linalg.norm(q)).tolist()


class MujocoArm:
    """The arm of `build`, as the built-in plant has it, stepped by `period_s` per tick.

    With `wall = (normal, offset)` and `tip` (the chain's tip link) the arm also has MuJoCo's
    contact: a plane whose obstacle side is `n·x > d` (`n` the unit normal into it, `d` the
    offset, m, in the chain root's frame, as the runtime's wall), and a sphere of `TIP_RADIUS` at
    the tip link's origin that touches it when the origin reaches the surface, frictionless.
    `stiffness` and `damping` are MuJoCo's direct contact reference (`solref = (−stiffness,
    −damping)`): MuJoCo's soft-contact model, whose stiffness acts on the constraint's reference
    acceleration, not a spring in N/m. Pushed with 20 N, the Panda's tip sinks 0.06 mm into the
    wall at the defaults (a 10 kN/m spring would give 2 mm): the contact is MuJoCo's own, not the
    runtime's wall model.
    """

    TIP_RADIUS = 0.005

    def __init__(self, urdf_path, joints, gravity, period_s, tip=None, wall=None,
                 stiffness=1e4, damping=20.0):
        spec = spec_of(urdf_path, joints)
        self.tip_geom = None
        if wall is not None:
            normal, offset = np.asarray(wall[0], float), float(wall[1])
            normal = normal / np.linalg.norm(normal)
            # The plane's +z points out of the obstacle; it lies TIP_RADIUS beyond the surface so
            # that the sphere touches it when the tip's origin is on the surface.
            spec.worldbody.add_geom(
                name="wall",
                type=mujoco.mjtGeom.mjGEOM_PLANE,
                size=[0.0, 0.0, 1.0],
                pos=((offset + self.TIP_RADIUS) * normal).tolist(),
                quat=quat_z_to(-normal),
                condim=1,
                solref=[-stiffness, -damping],
            )
            spec.body(tip).add_geom(
                name="tip",
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[self.TIP_RADIUS, 0.0, 0.0],
                density=0.0,
                condim=1,
                solref=[-stiffness, -damping],
            )
        model = checked(spec.compile(), urdf_path, joints, gravity)
        model.dof_damping[:] = 0.0
        model.dof_armature[:] = 0.0
        model.dof_frictionloss[:] = 0.0
        model.jnt_limited[:] = 0
        if wall is None:
            model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        else:
            self.tip_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "tip")
        self.tip_body = None if tip is None else mujoco.mj_name2id(
            model, mujoco.mjtObj.mjOBJ_BODY, tip
        )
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
        """One tick under the joint torques `tau`, N·m (N), held over it; the quantities below
        are then those of the new state.

        What `mj_step` does for RK4 but its forward pass: that pass's position and velocity
        stages were computed for this very state at the end of the last step (or by `reset`), so
        only the acceleration stage, which `tau` enters, is run again. The state and the wrench
        are those of `mj_step` to the bit. `mj_step`'s checks for a diverging simulation are
        left out: a non-finite state reaches the robot, which refuses it (docs/drivers.md §5)."""
        self.data.qfrc_applied[:] = np.asarray(tau, dtype=float)
        mujoco.mj_forwardSkip(self.model, self.data, mujoco.mjtStage.mjSTAGE_VEL, 0)
        mujoco.mj_RungeKutta(self.model, self.data, 4)
        mujoco.mj_forward(self.model, self.data)

    def tip_position(self):
        """The tip link's origin in the root frame, m."""
        return self.data.xpos[self.tip_body].copy()

    def tip_jacobian(self):
        """The translation Jacobian of the tip link's origin, 3 × n."""
        jacp = np.zeros((3, self.model.nv))
        mujoco.mj_jacBody(self.model, self.data, jacp, None, self.tip_body)
        return jacp

    def bias(self):
        """`C q̇ + g`, N·m (N)."""
        return self.data.qfrc_bias.copy()

    def tip_wrench(self):
        """The wrench MuJoCo's contacts put on the tip (force N, then moment N·m about the tip
        link's origin; root frame): what a force-torque sensor between the arm and a massless
        tool would measure. Zero out of contact."""
        wrench = np.zeros(6)
        if self.tip_geom is None:
            return wrench
        origin = self.tip_position()
        f6 = np.zeros(6)
        for i in range(self.data.ncon):
            contact = self.data.contact[i]
            if self.tip_geom not in (contact.geom1, contact.geom2):
                continue
            mujoco.mj_contactForce(self.model, self.data, i, f6)
            # The contact frame's rows are its axes, the normal first, from geom1 to geom2; f6
            # is what geom1 exerts on geom2.
            force = contact.frame.reshape(3, 3).T @ f6[:3]
            if contact.geom1 == self.tip_geom:
                force = -force
            wrench[:3] += force
            wrench[3:] += np.cross(contact.pos - origin, force)
        return wrench
