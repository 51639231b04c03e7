//! The master role: the operator's robot. Its tick, in the order of RUNTIME.md §2, is
//! `handle` (publish `master/handle`), `to_slave` (on `operator/force`, publish
//! `master/to-slave`), `step` (on `slave/to-master`: control, integrate, telemetry).

use nalgebra::Vector2;
use teleop_shared::controller::Side;
use teleop_shared::robot::{ResumeState, Robot};
use teleop_shared::scenario::Scenario;
use teleop_shared::signals::{Bilateral, Kinematics, Telemetry};

/// The master robot and its controller.
#[derive(Debug, Clone)]
pub struct Master {
    robot: Robot,
}

impl Master {
    /// The master of `scenario`, at rest at its start.
    pub fn new(scenario: &Scenario) -> Self {
        Master {
            robot: Robot::new(scenario, Side::Master),
        }
    }

    /// The master of a restarted process, resumed from what the run recorded of it.
    pub fn resume(scenario: &Scenario, state: &ResumeState) -> Self {
        Master {
            robot: Robot::resume(scenario, Side::Master, state),
        }
    }

    /// Tick step 1: `master/handle(k)`, the handle's x, v, a.
    pub fn handle(&self) -> Kinematics {
        self.robot.sense()
    }

    /// Tick step 3: given `f_h(k)` from the operator (`None`: keep the last), `master/to-slave(k)`.
    pub fn to_slave(&mut self, f_h: Option<Vector2<f64>>) -> Bilateral {
        self.robot.measure_force(f_h)
    }

    /// Tick step 4: given `slave/to-master(k)`, compute `f_m(k)`, integrate to `k+1`.
    pub fn step(&mut self, from_slave: Option<Bilateral>) -> Telemetry {
        self.robot.step(from_slave)
    }
}

impl teleop_shared::tick::RobotTick for Master {
    fn sense(&self) -> Kinematics {
        self.handle()
    }
    fn measure(&mut self, f_h: Option<Vector2<f64>>) -> Bilateral {
        self.to_slave(f_h)
    }
    fn step(&mut self, from_slave: Option<Bilateral>) -> Telemetry {
        Master::step(self, from_slave)
    }
}
