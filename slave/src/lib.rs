//! The slave role: the robot at the remote site. Its tick, in the order of docs/runtime.md §2, is
//! `tool` (publish `slave/tool`), `to_master` (on `environment/force`, publish
//! `slave/to-master`), `step` (on `master/to-slave`: control, integrate, telemetry).
//!
//! What is the slave's own: it takes its re-indexing offset from the master's and recovers only
//! once the master has; in its safe state it holds where it entered against the contact; the
//! environment's force pushes its plant back.

use teleop_model::controller::Side;
use teleop_model::link::Arrival;
use teleop_model::robot::{ResumeState, Robot, SideRules};
use teleop_model::signals::{
    Bilateral, ContactEstimate, JointState, Kinematics, TaskVector, Telemetry,
};
use teleop_model::step::RobotTick;
use teleop_scenario::Scenario;

/// The slave robot and its controller.
#[derive(Debug, Clone)]
pub struct Slave {
    robot: Robot,
    hold: Hold,
}

/// The slave's side of the safe state and of re-indexing.
#[derive(Debug, Clone, Copy)]
struct Hold {
    /// `-(x_m - x_s)` of the master's last recovery, so that both track the same error, m.
    offset: TaskVector,
    /// Where it holds in its safe state (set on entry), m.
    at: Option<TaskVector>,
    /// Stiffness of the hold, N/m.
    stiffness: f64,
}

impl SideRules for Hold {
    /// Only once the master has recovered, so that both see the same error.
    fn may_recover(&mut self, _local: &Kinematics, remote: &Bilateral) -> bool {
        !remote.safe
    }

    fn left_safe_state(&mut self) {
        self.at = None;
    }

    fn index(&mut self, remote: &Bilateral) -> TaskVector {
        self.offset = -remote.index;
        self.offset
    }

    fn sent_index(&self) -> TaskVector {
        self.offset
    }

    /// Holds where it entered, pushing back the last measured contact force so that the
    /// environment cannot move it.
    fn safe_command(
        &mut self,
        local: &Kinematics,
        f_e: &TaskVector,
        damping: TaskVector,
    ) -> TaskVector {
        let hold = *self.at.get_or_insert(local.x);
        (hold - local.x) * self.stiffness + damping + f_e
    }

    /// The plant feels `f_s - f_e`.
    fn contact_force(&self, f_e: &TaskVector) -> TaskVector {
        -f_e
    }
}

impl Hold {
    fn of(scenario: &Scenario) -> Self {
        Hold {
            offset: TaskVector::zeros(),
            at: None,
            stiffness: scenario.safety.hold_stiffness,
        }
    }
}

impl Slave {
    /// The slave of `scenario`, at rest at its start.
    pub fn new(scenario: &Scenario) -> Self {
        Slave {
            robot: Robot::new(&scenario.robot_setup(Side::Slave)),
            hold: Hold::of(scenario),
        }
    }

    /// The slave of a restarted process, resumed from what the run recorded of it.
    pub fn resume(scenario: &Scenario, state: &ResumeState) -> Self {
        Slave {
            robot: Robot::resume(&scenario.robot_setup(Side::Slave), state),
            hold: Hold::of(scenario),
        }
    }

    /// Tick step 1: `slave/tool(k)`, the tool's x, v, a.
    pub fn tool(&self) -> Kinematics {
        self.robot.sense()
    }

    /// Tick step 3: given `f_e(k)` from the environment (`None`: keep the last), `slave/to-master(k)`.
    pub fn to_master(&mut self, f_e: Arrival<TaskVector>) -> Bilateral {
        self.robot.measure_force(f_e, self.hold.sent_index())
    }

    /// Tick step 3, after `to_master`: `slave/contact(k)`, its estimate of the contact it
    /// touches (`None` without `controller.mediation`, and before a contact).
    pub fn contact(&self) -> ContactEstimate {
        self.robot.contact_estimate()
    }

    /// Tick step 4: given `master/to-slave(k)`, compute `f_s(k)`, integrate to `k+1`.
    pub fn step(&mut self, from_master: Arrival<Bilateral>) -> Telemetry {
        self.robot.step(from_master, &mut self.hold)
    }
}

impl RobotTick for Slave {
    fn read_plant(&mut self, state: Arrival<JointState>) {
        self.robot.read_plant(state)
    }
    fn plant_command(&self) -> Option<(&[f64], TaskVector, u64)> {
        self.robot.plant_command()
    }
    fn plant_refused(&self) -> u64 {
        self.robot.plant_refused()
    }
    fn sense(&self) -> Kinematics {
        self.tool()
    }
    fn measure(&mut self, f_e: Arrival<TaskVector>) -> Bilateral {
        self.to_master(f_e)
    }
    fn contact(&self) -> ContactEstimate {
        Slave::contact(self)
    }
    fn step(&mut self, from_master: Arrival<Bilateral>) -> Telemetry {
        Slave::step(self, from_master)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_model::signals::Health;

    #[test]
    fn invalid_inputs_count_as_silence() {
        let scenario = Scenario::paper();
        let mut slave = Slave::new(&scenario);
        let wd = u64::from(scenario.safety.watchdog_ticks);
        for k in 1..=wd {
            slave.to_master(Arrival::fresh(TaskVector::x() * f64::NAN));
            slave.step(Arrival::silent_for(k));
        }
        assert_eq!(
            slave.step(Arrival::silent_for(wd + 1)).health,
            Health::SafeState
        );
    }

    #[test]
    fn in_its_safe_state_the_slave_holds_against_the_contact() {
        let scenario = Scenario::paper();
        let mut slave = Slave::new(&scenario);
        let start = slave.tool().x;
        // A steady push from the environment while the master is silent.
        for k in 1..=2000 {
            slave.to_master(Arrival::fresh(TaskVector::x() * 30.0));
            slave.step(Arrival::silent_for(k));
        }
        let moved = (slave.tool().x - start).norm();
        assert!(moved < 1e-3, "moved {moved} m");
    }

    #[test]
    fn the_slave_follows_the_masters_offset() {
        let mut slave = Slave::new(&Scenario::paper());
        let from_master = Bilateral {
            kinematics: Kinematics {
                x: slave.tool().x,
                ..Kinematics::default()
            },
            index: TaskVector::new(0.002, -0.001, 0.0, 0.0, 0.0, 0.0),
            ..Bilateral::default()
        };
        slave.to_master(Arrival::fresh(TaskVector::zeros()));
        slave.step(Arrival::fresh(from_master));
        let sent = slave.to_master(Arrival::fresh(TaskVector::zeros())).index;
        assert_eq!(sent, -from_master.index);
    }

    /// A restarted URDF slave resumes at the joints the run recorded, at rest and in its safe
    /// state, not at its start pose.
    #[test]
    fn a_restarted_panda_resumes_at_its_recorded_joints() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/panda-wall.toml");
        let scenario = Scenario::load(&path, &[]).unwrap();
        let start = Slave::new(&scenario).tool().x;
        let mut q = [0.0; teleop_model::signals::MAX_JOINTS];
        let q0 = match &scenario.robot_setup(Side::Slave).arm {
            teleop_model::body::ArmSetup::Chain(c) => c.q0.clone(),
            _ => panic!("the Panda is a chain"),
        };
        q[..7].copy_from_slice(&q0);
        q[0] += 0.2;
        let state = ResumeState {
            joints: 7,
            q,
            ..ResumeState::default()
        };
        let resumed = Slave::resume(&scenario, &state);
        let tip = resumed.tool();
        // Turned 0.2 rad about the base: the tip is elsewhere, at the same height, at rest.
        assert!((tip.x - start).norm() > 0.05, "{} against {}", tip.x, start);
        assert!((tip.x[2] - start[2]).abs() < 1e-12);
        assert_eq!(tip.v, TaskVector::zeros());
        // A state without joints (or of another arm) leaves it at its start.
        let planar = Slave::resume(&scenario, &ResumeState::default());
        assert_eq!(planar.tool().x, start);
    }
}
