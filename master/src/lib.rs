//! The master role: the operator's robot. Its tick, in the order of docs/runtime.md §2, is
//! `handle` (publish `master/handle`), `to_slave` (on `operator/force`, publish
//! `master/to-slave`), `step` (on `slave/to-master`: control, integrate, telemetry).
//!
//! What is the master's own: after a recovery it re-indexes, as after a clutch, sends the offset
//! to the slave and then returns it to zero at a bounded rate, so that recoveries do not add up;
//! its safe state is damping only; the hand's force pushes its plant.

use teleop_model::controller::Side;
use teleop_model::link::Arrival;
use teleop_model::passivity::drift_return;
use teleop_model::robot::{ResumeState, Robot, SideRules};
use teleop_model::signals::{
    Bilateral, ContactEstimate, JointState, Kinematics, TaskVector, Telemetry,
};
use teleop_model::step::RobotTick;
use teleop_scenario::Scenario;

/// The master robot and its controller.
#[derive(Debug, Clone)]
pub struct Master {
    robot: Robot,
    clutch: Clutch,
}

/// The master's re-indexing offset `x_m - x_s`, set when it leaves the safe state (zero until
/// then): it tracks the slave's motion from there rather than lunge to where it went meanwhile.
/// The offset then returns to zero as the passivity layer's drift does (docs/faults.md,
/// "Recovery"): `o ← o − T sat(K_δ o)` with the layer's own `drift_return`, so that master and
/// slave meet again without a jump and the offsets of several recoveries do not add up.
#[derive(Debug, Clone, Copy)]
struct Clutch {
    offset: TaskVector,
    period_s: f64,
}

impl Clutch {
    fn new(period_s: f64) -> Clutch {
        Clutch {
            offset: TaskVector::zeros(),
            period_s,
        }
    }

    /// One tick of the offset's return to zero.
    fn settle(&mut self) {
        self.offset += drift_return(&self.offset) * self.period_s;
    }
}

impl SideRules for Clutch {
    fn may_recover(&mut self, local: &Kinematics, remote: &Bilateral) -> bool {
        self.offset = local.x - remote.kinematics.x;
        true
    }

    fn left_safe_state(&mut self) {}

    /// This tick's offset; the next tick's is nearer zero.
    fn index(&mut self, _remote: &Bilateral) -> TaskVector {
        let now = self.offset;
        if now != TaskVector::zeros() {
            self.settle();
        }
        now
    }

    fn sent_index(&self) -> TaskVector {
        self.offset
    }

    fn safe_command(
        &mut self,
        _local: &Kinematics,
        _f_h: &TaskVector,
        damping: TaskVector,
    ) -> TaskVector {
        damping
    }

    /// The plant feels `f_m + f_h`.
    fn contact_force(&self, f_h: &TaskVector) -> TaskVector {
        *f_h
    }
}

impl Master {
    /// The master of `scenario`, at rest at its start.
    pub fn new(scenario: &Scenario) -> Self {
        Master {
            robot: Robot::new(&scenario.robot_setup(Side::Master)),
            clutch: Clutch::new(scenario.run.period_s()),
        }
    }

    /// The master of a restarted process, resumed from what the run recorded of it.
    pub fn resume(scenario: &Scenario, state: &ResumeState) -> Self {
        Master {
            robot: Robot::resume(&scenario.robot_setup(Side::Master), state),
            clutch: Clutch::new(scenario.run.period_s()),
        }
    }

    /// Tick step 1: `master/handle(k)`, the handle's x, v, a.
    pub fn handle(&self) -> Kinematics {
        self.robot.sense()
    }

    /// Tick step 3: given `f_h(k)` from the operator (`None`: keep the last), `master/to-slave(k)`.
    pub fn to_slave(&mut self, f_h: Arrival<TaskVector>) -> Bilateral {
        self.robot.measure_force(f_h, self.clutch.sent_index())
    }

    /// Before tick step 4: `slave/contact(k)`, the slave's contact estimate, rendered with
    /// `controller.mediation` (ignored without).
    pub fn take_contact(&mut self, contact: Arrival<ContactEstimate>) {
        self.robot.take_contact(contact);
    }

    /// Tick step 4: given `slave/to-master(k)`, compute `f_m(k)`, integrate to `k+1`.
    pub fn step(&mut self, from_slave: Arrival<Bilateral>) -> Telemetry {
        self.robot.step(from_slave, &mut self.clutch)
    }
}

impl RobotTick for Master {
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
        self.handle()
    }
    fn measure(&mut self, f_h: Arrival<TaskVector>) -> Bilateral {
        self.to_slave(f_h)
    }
    fn take_contact(&mut self, contact: Arrival<ContactEstimate>) {
        Master::take_contact(self, contact);
    }
    fn step(&mut self, from_slave: Arrival<Bilateral>) -> Telemetry {
        Master::step(self, from_slave)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_model::signals::{Health, Trip};

    #[test]
    fn after_a_recovery_the_master_re_indexes_on_the_slave() {
        let mut scenario = Scenario::paper();
        scenario.safety.recover = true;
        let mut master = Master::new(&scenario);
        let far = Bilateral {
            kinematics: Kinematics {
                x: master.handle().x + TaskVector::x() * 0.01,
                ..Kinematics::default()
            },
            ..Bilateral::default()
        };
        // Silent long enough for the safe state, then back for long enough to recover.
        let wd = scenario.safety.watchdog_ticks;
        for k in 1..=wd {
            master.to_slave(Arrival::fresh(TaskVector::zeros()));
            let health = master.step(Arrival::silent_for(k.into())).health;
            assert_ne!(health, Health::Tripped(Trip::Watchdog));
        }
        let mut health = Health::SafeState;
        for _ in 0..=wd {
            master.to_slave(Arrival::fresh(TaskVector::zeros()));
            health = master.step(Arrival::fresh(far)).health;
        }
        assert_eq!(health, Health::Nominal);
        let sent = master.to_slave(Arrival::fresh(TaskVector::zeros())).index;
        assert!(
            (sent - (master.handle().x - far.kinematics.x)).norm() < 1e-3,
            "{sent}"
        );
    }
}
