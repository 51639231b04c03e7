//! The model and controllers of teleop: the 2-link arm and its task-space dynamics, any serial
//! arm as a rigid-body chain (kinematics, dynamics and regressor, `chain`), the plant
//! and its integrator, the operator and contact models, the proposed and baseline controllers
//! and the P+d comparison (for the 2-link arm in closed form, and for any chain and task in
//! `task`, with its plant `chain_plant`), the safety guard and watchdog, and what a channel
//! delivers under injected faults.
//!
//! Nothing here knows of processes, transports or files; its only dependency is nalgebra
//! (and serde's derives, behind the `serde` feature, for the scenario format).

pub mod arm;
pub mod baseline;
pub mod body;
pub mod chain;
pub mod chain_plant;
pub mod contact;
pub mod controller;
pub mod gains;
pub mod integrator;
pub mod joint_plant;
pub mod link;
pub mod mediation;
pub mod operator;
pub mod passivity;
pub mod pd;
pub mod plant;
pub mod proposed;
pub mod robot;
pub mod safety;
pub mod signals;
pub mod step;
pub mod task;
pub mod task_space;
pub mod xyz;
