//! A robot's arm as `Robot` drives it: the planar 2-link arm in closed form (docs/model.md §1–§5)
//! or any serial chain from a URDF under the chain controllers (§8–§9), behind one set of calls:
//! sense the tip, check the arm's own limits, command, integrate.
//!
//! The planar body keeps its closed form to the operation, so every planar trace stays what it
//! was; the chain body speaks task vectors at its edge and joint torques inside.

use nalgebra::{DVector, Rotation3, Vector2, Vector3};

use crate::arm::ArmModel;
use crate::chain::{Chain, ChainData, Pose};
use crate::chain_plant::ChainPlant;
use crate::controller::{ControlInputs, Controller, Side};
use crate::gains::{ControllerConfig, ControllerKind};
use crate::joint_plant::{DrivenPlant, JointPlant};
use crate::plant::Plant;
use crate::signals::{
    ArmReport, JointVector, Kinematics, MAX_JOINTS, TaskVector, Trip, from_planar, to_planar,
};
use crate::task::{
    ChainBaseline, ChainControllerConfig, ChainInputs, ChainPd, ChainProposed, JointLimits,
    TaskMotion,
};

/// Which arm a robot has, with its start.
#[derive(Debug, Clone)]
pub enum ArmSetup {
    /// The 2-link planar arm and its start joint angles `q(0)`, rad.
    Planar {
        /// Its true model.
        model: ArmModel,
        /// `q(0)`, rad.
        q0: Vector2<f64>,
    },
    /// A serial chain, boxed: it is large and rare beside the planar arm.
    Chain(Box<ChainSetup>),
}

/// A chain robot: its true arm, its start and its controller's constants.
#[derive(Debug, Clone)]
pub struct ChainSetup {
    /// The true arm (what the plant integrates; the controller only sees its kinematics).
    pub chain: Chain,
    /// `q(0)`, one per joint.
    pub q0: Vec<f64>,
    /// The task, gains, posture and estimates.
    pub controller: ChainControllerConfig,
    /// What moves the arm.
    pub plant: PlantSource,
}

/// What moves a chain robot's arm (docs/model.md §9.9, the plant interface).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PlantSource {
    /// The built-in simulation of `ChainSetup::chain`.
    #[default]
    Simulated,
    /// A driver process: its joint state is read into the robot each tick, and the robot's
    /// torques are its command (`joint_plant::DrivenPlant`). A driver silent or refused for
    /// `watchdog_ticks` ticks in a row puts the robot in its safe state.
    Driven {
        /// `driver.watchdog_ticks`.
        watchdog_ticks: u64,
    },
}

/// `(p, r)` of a pose: its translation and the rotation vector of its orientation.
pub fn position(pose: &Pose) -> TaskVector {
    let r = Rotation3::from_matrix_unchecked(pose.rotation).scaled_axis();
    let p = pose.translation;
    TaskVector::new(p.x, p.y, p.z, r.x, r.y, r.z)
}

/// The pose a position `(p, r)` stands for.
pub fn pose(x: &TaskVector) -> Pose {
    let r = Vector3::new(x[3], x[4], x[5]);
    Pose {
        rotation: *Rotation3::from_scaled_axis(r).matrix(),
        translation: Vector3::new(x[0], x[1], x[2]),
    }
}

/// A tip as the channels carry it, from a chain's motion.
fn kinematics(m: &TaskMotion) -> Kinematics {
    Kinematics {
        x: position(&m.pose),
        v: m.velocity,
        a: m.acceleration,
    }
}

/// A chain's motion, from a tip as the channels carry it.
fn motion(k: &Kinematics) -> TaskMotion {
    TaskMotion {
        pose: pose(&k.x),
        velocity: k.v,
        acceleration: k.a,
    }
}

/// What a controller is given in a tick, in task vectors.
#[derive(Debug, Clone, Copy)]
pub struct BodyInputs {
    /// This robot's tip.
    pub local: Kinematics,
    /// The partner's tip as the controller may use it (re-indexed, passivated).
    pub remote: Kinematics,
    /// The force measured on this side.
    pub local_force: TaskVector,
    /// The force received.
    pub remote_force: TaskVector,
    /// Ticks since the remote sample was published.
    pub remote_age: u64,
}

/// The rate at which a chain's safe state damps each joint, 1/s: `M̂_ii` times it is the joint's
/// damping, so every joint's speed decays with a time constant of 50 ms whatever its inertia,
/// and `T` times it, 0.02 at 1 kHz, is far inside what an explicit tick keeps stable (2).
pub const REST_RATE: f64 = 20.0;

/// The arm and its controller.
#[derive(Debug, Clone)]
#[expect(
    clippy::large_enum_variant,
    reason = "one Body a robot: the planar arm's stays inline, where its ticks read it"
)]
pub enum Body {
    /// The closed form.
    Planar(PlanarBody),
    /// A chain (boxed: its workspaces are large).
    Chain(Box<ChainBody>),
}

/// The planar arm: its plant and closed-form controller.
#[derive(Debug, Clone)]
pub struct PlanarBody {
    plant: Plant,
    controller: Controller,
    min_abs_sin_q2: f64,
}

/// A chain arm: its plant, its law, its URDF limits and this tick's joint torques.
#[derive(Debug, Clone)]
pub struct ChainBody {
    plant: JointPlant,
    law: ChainLaw,
    limits: JointLimits,
    /// The law's torques of this tick (in a safe state, the hold against gravity), clamped to
    /// the efforts.
    tau: DVector<f64>,
    /// The workspace of the safe state's gravity hold.
    hold: ChainData,
    /// `τ − g(q)`, the workspace of `tip`.
    unweighted: DVector<f64>,
    /// The tip wrench (the task's m coordinates) the law's torques of this tick render beyond
    /// the arm's weight, zero in a safe state: for the record, as the planar arm's command is.
    tip: DVector<f64>,
}

/// The chain laws, as `controller.kind` picks them.
#[derive(Debug, Clone)]
enum ChainLaw {
    Proposed(ChainProposed),
    Baseline(ChainBaseline),
    Pd(ChainPd),
}

impl ChainLaw {
    fn command(&mut self, s: &ChainInputs) -> &DVector<f64> {
        match self {
            ChainLaw::Proposed(c) => c.command(s),
            ChainLaw::Baseline(c) => c.command(s),
            ChainLaw::Pd(c) => c.command(s),
        }
    }

    fn tip_wrench(&self, tau: &DVector<f64>, out: &mut DVector<f64>) {
        match self {
            ChainLaw::Proposed(c) => c.tip_wrench(tau, out),
            ChainLaw::Baseline(c) => c.tip_wrench(tau, out),
            ChainLaw::Pd(c) => c.tip_wrench(tau, out),
        }
    }

    fn parameters(&self) -> &[f64] {
        match self {
            ChainLaw::Proposed(c) => c.parameters(),
            ChainLaw::Baseline(c) => c.parameters(),
            ChainLaw::Pd(c) => c.parameters(),
        }
    }
}

impl Body {
    /// The body of `arm` under `controller` (its kind; the planar arm also takes its gains from
    /// it, a chain from its own setup), at rest at its start.
    pub fn new(
        arm: &ArmSetup,
        controller: &ControllerConfig,
        side: Side,
        period_s: f64,
        substeps: u32,
        min_abs_sin_q2: f64,
    ) -> Body {
        match arm {
            ArmSetup::Planar { model, q0 } => Body::Planar(PlanarBody {
                plant: Plant::new(*model, *q0, period_s, substeps),
                controller: Controller::new(controller, side, period_s),
                min_abs_sin_q2,
            }),
            ArmSetup::Chain(c) => {
                assert!(c.chain.dof() <= MAX_JOINTS, "at most {MAX_JOINTS} joints");
                let law = match controller.kind {
                    ControllerKind::Proposed => ChainLaw::Proposed(ChainProposed::new(
                        &c.chain,
                        &c.controller,
                        side,
                        period_s,
                    )),
                    ControllerKind::Baseline => ChainLaw::Baseline(ChainBaseline::new(
                        &c.chain,
                        &c.controller,
                        side,
                        period_s,
                    )),
                    ControllerKind::Pd => {
                        ChainLaw::Pd(ChainPd::new(&c.chain, &c.controller, side, period_s))
                    }
                };
                Body::Chain(Box::new(ChainBody {
                    limits: JointLimits::of(&c.chain),
                    tau: DVector::zeros(c.chain.dof()),
                    hold: ChainData::new(&c.chain),
                    unweighted: DVector::zeros(c.chain.dof()),
                    tip: DVector::zeros(c.controller.task.dim()),
                    plant: match c.plant {
                        PlantSource::Simulated => JointPlant::Simulated(ChainPlant::new(
                            c.chain.clone(),
                            &c.q0,
                            period_s,
                            substeps,
                        )),
                        PlantSource::Driven { watchdog_ticks } => JointPlant::Driven(
                            DrivenPlant::new(c.chain.clone(), &c.q0, period_s, watchdog_ticks),
                        ),
                    },
                    law,
                }))
            }
        }
    }

    /// A chain's plant (`None` for the planar arm).
    pub fn chain_plant(&self) -> Option<&JointPlant> {
        match self {
            Body::Planar(_) => None,
            Body::Chain(c) => Some(&c.plant),
        }
    }

    /// A chain's plant (`None` for the planar arm).
    pub fn chain_plant_mut(&mut self) -> Option<&mut JointPlant> {
        match self {
            Body::Planar(_) => None,
            Body::Chain(c) => Some(&mut c.plant),
        }
    }

    /// Whether a driven arm's driver has been silent or refused for its watchdog's budget
    /// (docs/drivers.md); never for a simulated arm.
    pub fn plant_overdue(&self) -> bool {
        match self {
            Body::Planar(_) => false,
            Body::Chain(c) => c.plant.overdue(),
        }
    }

    /// The planar body, for what only the closed form has (a restart's inverse kinematics).
    pub fn planar_mut(&mut self) -> Option<&mut PlanarBody> {
        match self {
            Body::Planar(p) => Some(p),
            Body::Chain(_) => None,
        }
    }

    /// The tip as sensed at this tick.
    pub fn sense(&self) -> Kinematics {
        match self {
            Body::Planar(p) => p.plant.sense().lift(),
            Body::Chain(c) => kinematics(c.plant.sense()),
        }
    }

    /// The joint positions, for the guard's finiteness check.
    pub fn q(&self) -> &[f64] {
        match self {
            Body::Planar(p) => p.plant.q_slice(),
            Body::Chain(c) => c.plant.q(),
        }
    }

    /// The arm's own limit broken at this state, if any: the planar arm's singularity
    /// (`|sin q2|` below `safety.min_abs_sin_q2`), a chain's URDF position and speed limits.
    pub fn limit(&self) -> Option<Trip> {
        match self {
            Body::Planar(p) => {
                (p.plant.q()[1].sin().abs() < p.min_abs_sin_q2).then_some(Trip::Singularity)
            }
            Body::Chain(c) => c
                .limits
                .check(c.plant.q(), c.plant.qd())
                .map(|_| Trip::JointLimit),
        }
    }

    /// The planar estimates `θ̂(k)` (zero for a chain, whose estimates are in `report`).
    pub fn theta(&self) -> Vector3<f64> {
        match self {
            Body::Planar(p) => p.controller.theta(),
            Body::Chain(_) => Vector3::zeros(),
        }
    }

    /// The controller's task-space command of this tick: the planar arm's Cartesian force, or
    /// zero for a chain, whose law commands its joints (`report().torque`) and advances its
    /// estimates here.
    pub fn command(&mut self, s: &BodyInputs) -> TaskVector {
        match self {
            Body::Planar(p) => {
                let f = p.controller.command(&ControlInputs {
                    q: p.plant.q(),
                    qd: p.plant.qd(),
                    local: s.local.planar(),
                    remote: s.remote.planar(),
                    local_force: to_planar(&s.local_force),
                    remote_force: to_planar(&s.remote_force),
                    remote_age: s.remote_age,
                });
                from_planar(&f)
            }
            Body::Chain(c) => {
                let c = &mut **c;
                let tau = c.law.command(&ChainInputs {
                    q: c.plant.q(),
                    qd: c.plant.qd(),
                    qdd: c.plant.qdd(),
                    local: *c.plant.sense(),
                    remote: motion(&s.remote),
                    local_force: s.local_force,
                    remote_force: s.remote_force,
                    remote_age: s.remote_age,
                });
                c.tau.copy_from(tau);
                // What the torques render at the tip beyond the arm's own weight, J#ᵀ (τ − g):
                // the planar arm's `f` of (5), (6), which moves in a horizontal plane. The
                // plant's true weight, not the law's `ĝ`: what holds the arm up is not felt.
                c.unweighted.copy_from(&c.tau);
                c.unweighted -= c.plant.chain().gravity_torques(&mut c.hold, c.plant.q());
                c.law.tip_wrench(&c.unweighted, &mut c.tip);
                TaskVector::zeros()
            }
        }
    }

    /// A safe state's joint torques this tick: for a chain, its weight as its law knows it,
    /// `ĝ(q) = g(q; π̂)` (the law's own parameters), so that the arm does not fall while the tip's
    /// damper brings it to rest, and a damper on every joint, `−REST_RATE M̂_ii q̇_i`, so that
    /// the motions the tip does not show (the null space) stop too; none where they are not
    /// finite (estimates gone bad). The planar arm, in the horizontal plane, commands through the
    /// tip only.
    pub fn rest(&mut self) {
        if let Body::Chain(c) = self {
            let c = &mut **c;
            c.tip.fill(0.0);
            let (chain, q, qd) = (c.plant.chain(), c.plant.q(), c.plant.qd());
            let pi = c.law.parameters();
            // Each joint damped at a rate of its own inertia, `−REST_RATE M̂_ii q̇_i`: the tip's
            // damper cannot see the motion of the null space (a Panda's elbow), which would
            // otherwise go on in a safe state.
            let m = chain.crba_with(&mut c.hold, pi, q);
            for i in 0..c.tau.len() {
                c.tau[i] = -REST_RATE * m[(i, i)] * qd[i];
            }
            c.tau += chain.gravity_torques_with(&mut c.hold, pi, q);
            if !c.tau.iter().all(|t| t.is_finite()) {
                c.tau.fill(0.0);
            }
        }
    }

    /// What the robot commanded at the tip this tick, for the record, given the tip `wrench` it
    /// commanded: the planar arm's is all in that wrench (returned as it is, to the bit); a
    /// chain's adds what its joint torques render there beyond the arm's weight, `J#ᵀ (τ − g)`
    /// with the law's own inverse (docs/model.md §9.9), zero in a safe state (the joints'
    /// dampers are not counted).
    pub fn recorded_command(&self, mut wrench: TaskVector) -> TaskVector {
        if let Body::Chain(c) = self {
            let mut task = wrench.rows_mut(0, c.tip.len());
            task += &c.tip;
        }
        wrench
    }

    /// Whether this tick's joint torques are all finite (always, for the planar arm).
    pub fn torques_finite(&self) -> bool {
        match self {
            Body::Planar(_) => true,
            Body::Chain(c) => c.tau.iter().all(|t| t.is_finite()),
        }
    }

    /// Integrates the tick under the tip wrench `wrench` (command and contact) and, for a chain,
    /// this tick's joint torques clamped to the URDF's efforts.
    pub fn advance(&mut self, wrench: &TaskVector) {
        match self {
            Body::Planar(p) => p.plant.advance(&to_planar(wrench)),
            Body::Chain(c) => {
                let c = &mut **c;
                c.limits.clamp_effort(c.tau.as_mut_slice());
                c.plant.write(&c.tau, wrench);
            }
        }
    }

    /// The joints' state and estimated masses before this tick's control (zeros for the planar
    /// arm, whose estimates are `theta`); `with_torques` adds what the control commanded.
    pub fn report(&self) -> ArmReport {
        match self {
            Body::Planar(_) => ArmReport::default(),
            Body::Chain(c) => {
                let mut report = ArmReport {
                    joints: c.plant.q().len() as u32,
                    ..ArmReport::default()
                };
                fill(&mut report.q, c.plant.q());
                for (i, body) in c.law.parameters().chunks_exact(10).enumerate() {
                    report.masses[i] = body[0];
                }
                report
            }
        }
    }

    /// Torque entries the efforts have clamped so far (0 for the planar arm).
    pub fn clamped(&self) -> u64 {
        match self {
            Body::Planar(_) => 0,
            Body::Chain(c) => c.limits.clamped(),
        }
    }

    /// `report` with this tick's joint torques as commanded and clamped (after `advance`).
    pub fn with_torques(&self, mut report: ArmReport) -> ArmReport {
        if let Body::Chain(c) = self {
            report.clamped = self.clamped();
            fill(&mut report.torque, c.tau.as_slice());
        }
        report
    }
}

fn fill(out: &mut JointVector, values: &[f64]) {
    out.rows_mut(0, values.len()).copy_from_slice(values);
}

impl PlanarBody {
    /// The plant, replaced (a restart resumes at a recorded state).
    pub fn plant_mut(&mut self) -> &mut Plant {
        &mut self.plant
    }

    /// The controller, to resume its estimates.
    pub fn controller_mut(&mut self) -> &mut Controller {
        &mut self.controller
    }
}
