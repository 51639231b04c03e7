//! The operator role: a human hand on the master handle. Its tick (docs/runtime.md §2 step 2) turns
//! `master/handle(k)` into `operator/force(k)` by docs/model.md §3.1.

use teleop_model::controller::Side;
use teleop_model::operator::{ForceProfile, Hand};
use teleop_model::signals::{Kinematics, TaskVector};
use teleop_scenario::Scenario;

/// The operator's state: where the hand grabbed the handle, and the last handle sample.
#[derive(Debug, Clone)]
pub struct Operator {
    hand: Hand,
    profile: ForceProfile,
    period_s: f64,
    /// `x_m(0)`: the hand's rest position.
    x0: TaskVector,
    handle: Kinematics,
}

impl Operator {
    /// The operator of `scenario`, holding the handle at the master's start.
    pub fn new(scenario: &Scenario) -> Self {
        let x0 = scenario.arm(Side::Master).start();
        Operator {
            hand: scenario.operator.hand(),
            profile: scenario.operator.force.clone(),
            period_s: scenario.run.period_s(),
            x0,
            handle: Kinematics {
                x: x0,
                ..Kinematics::default()
            },
        }
    }

    /// `f_h(k) = f*(t_k) - M_h a_m - B_h v_m - K_h (x_m - x_m(0))`; `None` keeps the last handle.
    pub fn step(&mut self, k: u64, handle: Option<Kinematics>) -> TaskVector {
        if let Some(h) = handle {
            self.handle = h;
        }
        let t = k as f64 * self.period_s;
        self.hand.force(&self.profile.at(t), &self.handle, &self.x0)
    }
}

impl teleop_model::step::ReactiveTick for Operator {
    fn step(&mut self, k: u64, handle: Option<Kinematics>) -> TaskVector {
        Operator::step(self, k, handle)
    }
}
