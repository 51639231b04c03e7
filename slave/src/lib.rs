//! The slave role: the robot at the remote site. Its tick, in the order of RUNTIME.md §2, is
//! `tool` (publish `slave/tool`), `to_master` (on `environment/force`, publish
//! `slave/to-master`), `step` (on `master/to-slave`: control, integrate, telemetry).

use nalgebra::Vector2;
use teleop_shared::controller::Side;
use teleop_shared::robot::{ResumeState, Robot};
use teleop_shared::scenario::Scenario;
use teleop_shared::signals::{Bilateral, Kinematics, Telemetry};

/// The slave robot and its controller.
#[derive(Debug, Clone)]
pub struct Slave {
    robot: Robot,
}

impl Slave {
    /// The slave of `scenario`, at rest at its start.
    pub fn new(scenario: &Scenario) -> Self {
        Slave {
            robot: Robot::new(scenario, Side::Slave),
        }
    }

    /// The slave of a restarted process, resumed from what the run recorded of it.
    pub fn resume(scenario: &Scenario, state: &ResumeState) -> Self {
        Slave {
            robot: Robot::resume(scenario, Side::Slave, state),
        }
    }

    /// Tick step 1: `slave/tool(k)`, the tool's x, v, a.
    pub fn tool(&self) -> Kinematics {
        self.robot.sense()
    }

    /// Tick step 3: given `f_e(k)` from the environment (`None`: keep the last), `slave/to-master(k)`.
    pub fn to_master(&mut self, f_e: Option<Vector2<f64>>) -> Bilateral {
        self.robot.measure_force(f_e)
    }

    /// Tick step 4: given `master/to-slave(k)`, compute `f_s(k)`, integrate to `k+1`.
    pub fn step(&mut self, from_master: Option<Bilateral>) -> Telemetry {
        self.robot.step(from_master)
    }
}

impl teleop_shared::tick::RobotTick for Slave {
    fn sense(&self) -> Kinematics {
        self.tool()
    }
    fn measure(&mut self, f_e: Option<Vector2<f64>>) -> Bilateral {
        self.to_master(f_e)
    }
    fn step(&mut self, from_master: Option<Bilateral>) -> Telemetry {
        Slave::step(self, from_master)
    }
}
