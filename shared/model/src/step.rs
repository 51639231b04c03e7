//! The shapes of the roles' step functions. The role crates implement them; the process loops
//! (`teleop-tick`) and the in-process reference drive them, so both call the same code.

use crate::link::Arrival;
use crate::signals::{Bilateral, ContactEstimate, JointState, Kinematics, TaskVector, Telemetry};

/// A robot's tick in three phases (master: handle, to-slave, step; slave: tool, to-master, step).
pub trait RobotTick {
    /// Step 0, for an arm a driver moves (docs/drivers.md): what the driver's channel holds.
    fn read_plant(&mut self, _state: Arrival<JointState>) {}
    /// After step 4, for an arm a driver moves: the torques to apply over the tick, the
    /// runtime's contact wrench on the tip, and the torque entries clamped so far.
    fn plant_command(&self) -> Option<(&[f64], TaskVector, u64)> {
        None
    }
    /// Driver states the arm itself refused so far (a state of another number of joints,
    /// which passes the channel's own validation).
    fn plant_refused(&self) -> u64 {
        0
    }
    /// Step 1: the tip, `x, v, a (k)`.
    fn sense(&self) -> Kinematics;
    /// Step 3: what the local force sensor's channel holds in, the sample for the other robot
    /// out.
    fn measure(&mut self, local_force: Arrival<TaskVector>) -> Bilateral;
    /// Step 3, after `measure`: what this robot publishes on its contact channel, if it has one
    /// (the slave's estimate, docs/mediation.md).
    fn contact(&self) -> ContactEstimate {
        None
    }
    /// Before step 4: what its contact channel holds, if it subscribes to one (the master).
    fn take_contact(&mut self, _contact: Arrival<ContactEstimate>) {}
    /// Step 4: control from what the remote channel holds, integrate to `k+1`.
    fn step(&mut self, remote: Arrival<Bilateral>) -> Telemetry;
}

/// A role that answers a tip with a force (operator, environment).
pub trait ReactiveTick {
    /// `f(k)` from the tip sample of tick `k` (`None`: keep the last).
    fn step(&mut self, k: u64, tip: Option<Kinematics>) -> TaskVector;
}
