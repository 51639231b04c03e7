//! The plant interface of a chain robot: what its controller reads of the arm once a tick (the
//! joint state, the tip as sensed) and what it writes (joint torques), in the manner of
//! ros2_control's `read()` / `write()`. The simulated arm (`ChainPlant`) is one implementation and
//! the default; a device behind a driver process (`DrivenPlant`) is the other (docs/model.md §9.9).

use nalgebra::{DVector, Vector6};

use crate::chain::{Chain, ChainData, Pose};
use crate::chain_plant::ChainPlant;
use crate::link::Arrival;
use crate::signals::{JointState, Validate};
use crate::task::TaskMotion;

/// A chain robot's arm, as its controller sees it.
#[derive(Debug, Clone)]
pub enum JointPlant {
    /// Integrated here (the built-in simulation).
    Simulated(ChainPlant),
    /// Moved by a driver: its state comes in, the torques go out.
    Driven(DrivenPlant),
}

impl JointPlant {
    /// The arm's description: the simulation's truth, or the URDF a device was described by.
    pub fn chain(&self) -> &Chain {
        match self {
            JointPlant::Simulated(p) => p.chain(),
            JointPlant::Driven(p) => &p.chain,
        }
    }

    /// `q(k)`.
    pub fn q(&self) -> &[f64] {
        match self {
            JointPlant::Simulated(p) => p.q(),
            JointPlant::Driven(p) => p.q.as_slice(),
        }
    }

    /// `q̇(k)`.
    pub fn qd(&self) -> &[f64] {
        match self {
            JointPlant::Simulated(p) => p.qd(),
            JointPlant::Driven(p) => p.qd.as_slice(),
        }
    }

    /// `q̈(k)` as measured: the backward difference of `q̇` over the last tick.
    pub fn qdd(&self) -> &[f64] {
        match self {
            JointPlant::Simulated(p) => p.qdd(),
            JointPlant::Driven(p) => p.qdd.as_slice(),
        }
    }

    /// The tip as sensed at this tick.
    pub fn sense(&self) -> &TaskMotion {
        match self {
            JointPlant::Simulated(p) => p.sense(),
            JointPlant::Driven(p) => &p.sensed,
        }
    }

    /// Writes this tick's joint torques (already within the efforts) and, for the simulation,
    /// the tip wrench of the contact; the simulation then integrates to the next tick's state,
    /// a driver's arm gets there by itself (its contact is its own physics, not `wrench`).
    pub fn write(&mut self, tau: &DVector<f64>, wrench: &Vector6<f64>) {
        match self {
            JointPlant::Simulated(p) => p.advance(tau, wrench),
            JointPlant::Driven(p) => {
                p.command.copy_from(tau);
                p.wrench = *wrench;
            }
        }
    }

    /// Whether the arm's driver has been silent or refused for its watchdog's budget: the robot
    /// is to go to its safe state. Never for the simulation.
    pub fn overdue(&self) -> bool {
        match self {
            JointPlant::Simulated(_) => false,
            JointPlant::Driven(p) => p.silent >= p.watchdog_ticks,
        }
    }

    /// Puts the arm at `q`, at rest (a restarted process resumes so). A driven arm is wherever
    /// its driver says, not at `q`: only its memory of the last tick is cleared, so that the
    /// first `q̈` after the gap is not a difference across it.
    pub fn reset_to(&mut self, q: &[f64]) {
        match self {
            JointPlant::Simulated(p) => p.reset_to(q),
            JointPlant::Driven(p) => p.started = false,
        }
    }
}

/// The robot's side of an arm a driver moves: the state the driver published for this tick, the
/// tip sensed from it by the arm's description, and the torques to publish back. It knows no
/// transport: the process that runs the robot reads the driver's samples into it and publishes
/// its `command`.
#[derive(Debug, Clone)]
pub struct DrivenPlant {
    chain: Chain,
    data: ChainData,
    q: DVector<f64>,
    qd: DVector<f64>,
    qdd: DVector<f64>,
    sensed: TaskMotion,
    period_s: f64,
    /// Whether a state has been read since the start: `q̈` needs two.
    started: bool,
    command: DVector<f64>,
    /// The runtime's own contact wrench of the last `write`: for a driver that simulates the
    /// arm without a contact of its own.
    wrench: Vector6<f64>,
    /// Ticks by which the state held is older than its channel's configured delay, or since a
    /// state was last accepted: the watchdog's measure.
    silent: u64,
    watchdog_ticks: u64,
    /// States refused: unreadable, or of an arm with another number of joints.
    pub refused: u64,
}

impl DrivenPlant {
    /// The side of a driven arm described by `chain`, believed at rest at `q0` until its driver
    /// says where it is, at tick period `period_s`; a driver silent for `watchdog_ticks` ticks
    /// makes the plant `overdue`.
    pub fn new(chain: Chain, q0: &[f64], period_s: f64, watchdog_ticks: u64) -> DrivenPlant {
        let n = chain.dof();
        assert_eq!(q0.len(), n, "q(0) for {n} joints");
        let mut plant = DrivenPlant {
            data: ChainData::new(&chain),
            chain,
            q: DVector::zeros(n),
            qd: DVector::zeros(n),
            qdd: DVector::zeros(n),
            sensed: TaskMotion::at_rest(Pose::IDENTITY),
            period_s,
            started: false,
            command: DVector::zeros(n),
            wrench: Vector6::zeros(),
            silent: 0,
            watchdog_ticks,
            refused: 0,
        };
        plant.read(q0, &vec![0.0; n]);
        plant.started = false;
        plant
    }

    /// The driver's state of this tick, `(q, q̇)`: `q̈` is the backward difference of `q̇` (zero on
    /// the first state), as the simulated arm measures it, and the tip is sensed from it.
    /// Allocates nothing.
    pub fn read(&mut self, q: &[f64], qd: &[f64]) {
        let n = self.chain.dof();
        assert!(q.len() == n && qd.len() == n, "a joint state of {n} joints");
        for ((qdd, now), before) in self.qdd.iter_mut().zip(qd).zip(self.qd.iter()) {
            *qdd = match self.started {
                true => (now - before) / self.period_s,
                false => 0.0,
            };
        }
        self.q.copy_from_slice(q);
        self.qd.copy_from_slice(qd);
        self.started = true;
        self.sensed = TaskMotion::of_chain(
            &self.chain,
            &mut self.data,
            self.q.as_slice(),
            self.qd.as_slice(),
            self.qdd.as_slice(),
        );
    }

    /// What the driver's channel holds at this tick (docs/drivers.md): a state of this arm is
    /// read; a state that is unreadable or has another number of joints is refused and counted,
    /// and the arm is believed where the last accepted one put it, as is a tick with nothing new.
    /// Either counts toward the watchdog.
    pub fn take(&mut self, state: Arrival<JointState>) {
        let n = self.chain.dof();
        self.silent = match state.sample {
            Some(s) if s.is_valid() && s.joints == n => {
                self.read(&s.q.as_slice()[..n], &s.qd.as_slice()[..n]);
                state.overdue
            }
            Some(_) => {
                self.refused += 1;
                self.silent.saturating_add(1)
            }
            None => state.overdue,
        };
    }

    /// The torques of the last `write`, N·m or N per joint: what the driver is to apply.
    pub fn command(&self) -> &[f64] {
        self.command.as_slice()
    }

    /// The tip wrench of the last `write` (force, moment; root frame): the runtime's contact,
    /// which a driver with no contact of its own applies as the built-in plant does.
    pub fn wrench(&self) -> &Vector6<f64> {
        &self.wrench
    }
}
