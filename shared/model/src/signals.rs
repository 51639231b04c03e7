//! The values one role hands another in a tick (docs/runtime.md §1), as plain Rust types.
//!
//! The transport turns them into fixed-size payloads at its edge; the model and the step
//! functions only ever see these.

use nalgebra::{SVector, Vector2, Vector3, Vector6};

/// The most joints a robot may have: a 7-DOF arm (a Panda). Payloads and reports are sized for it.
pub const MAX_JOINTS: usize = 7;

/// One value per joint, root first; entries past the arm's joints are zero.
pub type JointVector = SVector<f64, MAX_JOINTS>;

/// A tip quantity in the root frame, in six coordinates: translation (x, y, z), then rotation
/// (about x, y, z). A position is `(p, r)` with `r` the rotation vector of the tip's orientation,
/// a velocity `(ṗ, ω)`, an acceleration `(ṗ̇, ω̇)`, a force a wrench `(f, moment)`. A task of `m`
/// coordinates reads the first `m` (docs/model.md §9.1): the planar arm fills x and y and leaves
/// the other four zero.
pub type TaskVector = Vector6<f64>;

/// The planar arm's `(x, y)` as a task vector.
pub fn from_planar(v: &Vector2<f64>) -> TaskVector {
    TaskVector::new(v[0], v[1], 0.0, 0.0, 0.0, 0.0)
}

/// The `(x, y)` of a task vector: what the planar arm's closed form reads.
pub fn to_planar(v: &TaskVector) -> Vector2<f64> {
    Vector2::new(v[0], v[1])
}

/// The translation `(x, y, z)` of a task vector: what distances in metres are measured on.
pub fn translation(v: &TaskVector) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

/// `v` with its rotation coordinates zeroed: a force from a spring on positions only (a hand, a
/// contact) pushes and does not twist.
pub fn translational(v: TaskVector) -> TaskVector {
    TaskVector::new(v[0], v[1], v[2], 0.0, 0.0, 0.0)
}

/// A damper on the tip, `−b v` with `b` in N·s/m, on its translation only: N·s/m is no gain for
/// an angular velocity, and a chain's wrist, a hundred times lighter than a link, is made
/// unstable at a 1 ms tick by one (a Panda in its safe state at 20 N·s/m diverged within half a
/// second). The safe state's damper and the passivity layer's (P12) are this one.
pub fn tip_damping(v: &TaskVector, b: f64) -> TaskVector {
    translational(-v * b)
}

/// What a robot reports of its tip at tick `k` (docs/model.md §3): base frame, SI units. The
/// channels carry `Kinematics` of task vectors (the default); the planar arm's closed form works
/// on `PlanarKinematics` and converts at its edge.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Kinematics<V = TaskVector> {
    /// Tip position `x(k)`, m (and rad, for a rotation vector).
    pub x: V,
    /// Tip velocity `v(k) = J q̇`, m/s (rad/s).
    pub v: V,
    /// Measured acceleration `a(k) = (v(k) - v(k-1)) / T`, m/s² (rad/s²).
    pub a: V,
}

/// The planar arm's tip, `(x, y)` only.
pub type PlanarKinematics = Kinematics<Vector2<f64>>;

impl PlanarKinematics {
    /// The same tip as a channel carries it.
    pub fn lift(&self) -> Kinematics {
        Kinematics {
            x: from_planar(&self.x),
            v: from_planar(&self.v),
            a: from_planar(&self.a),
        }
    }
}

impl Kinematics {
    /// The `(x, y)` of the tip, for the planar arm's closed form.
    pub fn planar(&self) -> PlanarKinematics {
        Kinematics {
            x: to_planar(&self.x),
            v: to_planar(&self.v),
            a: to_planar(&self.a),
        }
    }
}

/// Physical bounds of a valid sample: anything beyond is a sensor or transport fault.
pub mod bounds {
    /// Largest plausible position coordinate, m.
    pub const POSITION_M: f64 = 10.0;
    /// Largest plausible speed component, m/s.
    pub const VELOCITY_M_S: f64 = 100.0;
    /// Largest plausible acceleration component, m/s².
    pub const ACCELERATION_M_S2: f64 = 1e6;
    /// Largest plausible force component, N.
    pub const FORCE_N: f64 = 1e5;
    /// Largest plausible joint position, rad or m: many turns of a continuous joint, never a
    /// sensor's garbage.
    pub const JOINT: f64 = 1e3;
    /// Largest plausible joint speed, rad/s or m/s.
    pub const JOINT_SPEED: f64 = 1e3;
    /// Largest plausible contact stiffness (N/m) or damping (N·s/m) an estimate may carry.
    pub const STIFFNESS_N_M: f64 = 1e9;
}

fn within(values: &[f64], bound: f64) -> bool {
    values.iter().all(|v| v.is_finite() && v.abs() <= bound)
}

/// A received value that can be checked (finite, within physical bounds) and, for fault
/// injection, corrupted.
pub trait Validate {
    /// Whether every field is finite and within `bounds`.
    fn is_valid(&self) -> bool;
    /// Overwrites every field with `value` (alternating signs, so ±Inf both appear).
    fn corrupt(&mut self, value: f64);
}

/// `value, −value, value, …`: both signs of a corrupted value appear.
fn alternating(value: f64) -> TaskVector {
    TaskVector::from_fn(|i, _| if i % 2 == 0 { value } else { -value })
}

impl Validate for TaskVector {
    fn is_valid(&self) -> bool {
        within(self.as_slice(), bounds::FORCE_N)
    }
    fn corrupt(&mut self, value: f64) {
        *self = alternating(value);
    }
}

impl Validate for Kinematics {
    fn is_valid(&self) -> bool {
        within(self.x.as_slice(), bounds::POSITION_M)
            && within(self.v.as_slice(), bounds::VELOCITY_M_S)
            && within(self.a.as_slice(), bounds::ACCELERATION_M_S2)
    }
    fn corrupt(&mut self, value: f64) {
        let v = alternating(value);
        *self = Kinematics { x: v, v, a: v };
    }
}

impl Validate for Bilateral {
    fn is_valid(&self) -> bool {
        self.kinematics.is_valid()
            && self.force.is_valid()
            && self.energy.input.is_finite()
            && self.energy.input >= 0.0
    }
    fn corrupt(&mut self, value: f64) {
        self.kinematics.corrupt(value);
        self.force.corrupt(value);
    }
}

/// One direction of Lawrence's four channels: position (x, v, a) and force.
///
/// `master/to-slave` carries the operator's force `f_h`, `slave/to-master` the environment
/// force `f_e`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Bilateral {
    /// The sender's tip.
    pub kinematics: Kinematics,
    /// The force measured at the sender's side, N (a wrench: N and N·m).
    pub force: TaskVector,
    /// The sender is in its safe state (watchdog or guard): its partner must not track it.
    pub safe: bool,
    /// The master's re-indexing offset `x_m - x_s` since its last recovery (zero until then);
    /// the slave takes its own from it, so that both track the same error.
    pub index: TaskVector,
    /// The sender's passivity layer's input energies (zero when it is off).
    pub energy: SentEnergy,
    /// A mediated master renders a contact model to the hand (docs/mediation.md §4): what it
    /// pushes into is felt. Always false from a slave and from a master that mediates nothing.
    pub rendering: bool,
}

/// What a robot's passivity layer sends with its bilateral sample (docs/passivity.md, P7).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SentEnergy {
    /// `E_in` of the sender's port of the position–force two-port, J.
    pub input: f64,
}

/// The safety state a robot reports with each tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Health {
    /// Normal operation.
    #[default]
    Nominal,
    /// The remote side has been silent or invalid for `watchdog_ticks`: safe state.
    SafeState,
    /// The safety guard tripped: the run must stop.
    Tripped(Trip),
}

/// Why a robot's safety guard tripped (docs/runtime.md §5).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Trip {
    /// `|sin q2|` fell below `safety.min_abs_sin_q2`.
    Singularity,
    /// `|x_m - x_s|` exceeded `safety.max_position_error`.
    Divergence,
    /// The tip left the workspace radius `safety.workspace_radius`.
    Workspace,
    /// A state or command was NaN or infinite.
    NonFinite,
    /// A chain's joint passed its URDF position limit (with a margin) or its velocity limit.
    JointLimit,
    /// An input was silent or invalid for `safety.watchdog_ticks` and recovery is not allowed.
    Watchdog,
}

impl Trip {
    /// A sentence for the report.
    pub fn describe(self) -> &'static str {
        match self {
            Trip::Singularity => {
                "too close to the singularity (|sin q2| below safety.min_abs_sin_q2)"
            }
            Trip::Divergence => {
                "master and slave diverged (|x_m - x_s| above safety.max_position_error)"
            }
            Trip::Workspace => "tip outside the workspace (|x| above safety.workspace_radius)",
            Trip::NonFinite => "a state or command was not finite",
            Trip::JointLimit => {
                "a joint passed its URDF position or velocity limit (docs/model.md §9.6)"
            }
            Trip::Watchdog => {
                "an input was silent or invalid for safety.watchdog_ticks (safe state, no recovery allowed)"
            }
        }
    }
}

/// What a driver publishes of its arm once a tick (docs/drivers.md): the joint state at the
/// tick's start and, where the device measures one, the wrench the world applies at its tip.
/// Joints past `joints` are zero.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointState {
    /// How many entries of `q` and `q̇` the arm fills.
    pub joints: usize,
    /// Joint positions, rad (m for a prismatic joint), root first.
    pub q: JointVector,
    /// Joint velocities, rad/s (m/s).
    pub qd: JointVector,
    /// The tip wrench the device measured (force, moment; base frame), if it measures one.
    pub wrench: Option<TaskVector>,
}

impl Validate for JointState {
    /// A state is readable when it fills between one and `MAX_JOINTS` joints, every number in
    /// it is finite and plausible, and the joints past `joints` are zero (a state of the wrong
    /// arm shows there). Whether it matches this arm's joint count and limits is the robot's
    /// check, which knows the arm.
    fn is_valid(&self) -> bool {
        let n = self.joints;
        (1..=MAX_JOINTS).contains(&n)
            && within(&self.q.as_slice()[..n], bounds::JOINT)
            && within(&self.qd.as_slice()[..n], bounds::JOINT_SPEED)
            && self.q.as_slice()[n..].iter().all(|&v| v == 0.0)
            && self.qd.as_slice()[n..].iter().all(|&v| v == 0.0)
            && self.wrench.is_none_or(|w| w.is_valid())
    }
    fn corrupt(&mut self, value: f64) {
        let n = self.joints.min(MAX_JOINTS);
        for (i, (q, qd)) in self
            .q
            .iter_mut()
            .zip(self.qd.iter_mut())
            .take(n)
            .enumerate()
        {
            let v = if i % 2 == 0 { value } else { -value };
            (*q, *qd) = (v, v);
        }
        if let Some(w) = &mut self.wrench {
            w.corrupt(value);
        }
    }
}

/// What `slave/contact` carries: the slave's estimate of the contact it touches
/// (docs/mediation.md), `None` before its first contact or with mediation off.
pub type ContactEstimate = Option<crate::mediation::PlaneModel>;

impl Validate for ContactEstimate {
    /// No estimate is valid; an estimate is when its numbers are finite and physical: a unit
    /// normal, a confidence in `[0, 1]`, a surface within the workspace's bound. Its stiffness
    /// may be anything finite (a fit's transient); the renderer refuses what it cannot render.
    fn is_valid(&self) -> bool {
        self.is_none_or(|m| {
            within(m.normal.as_slice(), 1.0 + 1e-9)
                && (m.normal.norm() - 1.0).abs() < 1e-6
                && within(&[m.offset], bounds::POSITION_M)
                && within(&[m.stiffness, m.damping], bounds::STIFFNESS_N_M)
                && (0.0..=1.0).contains(&m.confidence)
        })
    }
    fn corrupt(&mut self, value: f64) {
        *self = Some(crate::mediation::PlaneModel {
            normal: nalgebra::Vector3::new(value, -value, value),
            offset: -value,
            stiffness: value,
            damping: -value,
            confidence: value,
        });
    }
}

/// What a robot publishes as telemetry for tick `k`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Telemetry {
    /// The command `f_m(k)` or `f_s(k)` held during the tick, N (a wrench: N and N·m).
    pub command: TaskVector,
    /// The estimates `θ̂(k)` that tick's control used.
    pub theta: Vector3<f64>,
    /// Safety state after this tick's checks.
    pub health: Health,
    /// What the passivity layer observed and did (zeros when it is off).
    pub passivity: PassivityReport,
    /// A chain arm's joints (zeros for the planar arm).
    pub arm: ArmReport,
}

/// A chain arm's joints in one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmReport {
    /// How many of the entries below are joints (0 for the planar arm).
    pub joints: u32,
    /// `q(k)`, rad or m.
    pub q: JointVector,
    /// The controller's joint torques `τ(k)` after the effort clamp, N·m or N.
    pub torque: JointVector,
    /// Each body's estimated mass `m̂_i(k)` (of the estimates this tick's control used, as the
    /// planar arm's `θ̂(k)`), kg: the first of its ten parameters.
    pub masses: JointVector,
    /// Torque entries clamped to the URDF's efforts so far.
    pub clamped: u64,
}

/// The passivity layer at one robot's port in one tick (docs/passivity.md).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PassivityReport {
    /// The observed energy `E_obs(k)` of the channel direction ending at this port, J.
    pub observed: f64,
    /// Energy the passivity controller has dissipated at this port so far, J.
    pub dissipated: f64,
    /// Position drift between this robot and the partner sample it holds, m.
    pub drift: f64,
}
