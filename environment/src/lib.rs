//! The environment role: what the slave's tool touches. Its tick (docs/runtime.md §2 step 2) turns
//! `slave/tool(k)` into `environment/force(k)` by docs/model.md §3.2.

use teleop_model::contact::Contact;
use teleop_model::controller::Side;
use teleop_model::signals::{Kinematics, TaskVector};
use teleop_scenario::Scenario;

/// The contact model bound to the slave's start, and the last tool sample.
#[derive(Debug, Clone)]
pub struct Environment {
    contact: Contact,
    tool: Kinematics,
}

impl Environment {
    /// The environment of `scenario`, anchored at the slave's start.
    pub fn new(scenario: &Scenario) -> Self {
        let x_s0 = scenario.arm(Side::Slave).start();
        Environment {
            contact: Contact::new(scenario.environment, x_s0),
            tool: Kinematics {
                x: x_s0,
                ..Kinematics::default()
            },
        }
    }

    /// `f_e(k)`, the force the tool applies to the environment; `None` keeps the last tool sample.
    pub fn step(&mut self, tool: Option<Kinematics>) -> TaskVector {
        if let Some(t) = tool {
            self.tool = t;
        }
        self.contact.force(&self.tool)
    }
}

impl teleop_model::step::ReactiveTick for Environment {
    fn step(&mut self, _k: u64, tool: Option<Kinematics>) -> TaskVector {
        Environment::step(self, tool)
    }
}
