//! What every role of teleop uses: the arm model and its task-space dynamics, the controllers,
//! the operator and contact models, the safety guard, channel semantics and the scenario.
//!
//! Nothing here knows about processes, transports or files other than the scenario's own.

pub mod arm;
pub mod baseline;
pub mod channel;
pub mod contact;
pub mod controller;
pub mod integrator;
pub mod link;
pub mod operator;
pub mod plant;
pub mod proposed;
pub mod robot;
pub mod safety;
pub mod scenario;
pub mod signals;
pub mod task_space;
pub mod tick;
