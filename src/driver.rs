//! `teleop driver`: the built-in simulation of a URDF arm behind the driver protocol
//! (docs/drivers.md). It integrates the arm exactly as the built-in plant does, so a run whose
//! plant is external with this driver equals the run with the built-in plant, byte for byte:
//! the check that the protocol changes nothing. A vendor's driver replaces it.

use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use nalgebra::{DVector, Vector6};
use teleop_model::body::ArmSetup;
use teleop_model::chain_plant::ChainPlant;
use teleop_model::controller::Side;
use teleop_model::signals::JointState;
use teleop_scenario::{Process, Scenario};
use teleop_tick::{Arm, run_driver};
use teleop_transport::clock::tighten_timer_slack;
use teleop_transport::payload::JointCommandSample;
use teleop_transport::service::Session;
use teleop_transport::shutdown;

/// The arm of one robot of a scenario, simulated as its built-in plant.
struct SimulatedArm {
    plant: ChainPlant,
    tau: DVector<f64>,
}

impl Arm for SimulatedArm {
    fn state(&mut self) -> JointState {
        let (q, qd) = (self.plant.q(), self.plant.qd());
        let mut state = JointState {
            joints: q.len(),
            ..JointState::default()
        };
        state.q.rows_mut(0, q.len()).copy_from_slice(q);
        state.qd.rows_mut(0, qd.len()).copy_from_slice(qd);
        state
    }

    /// The robot's torques and its contact wrench, integrated over one period as the built-in
    /// plant integrates them. A command for another number of joints is not applied.
    fn apply(&mut self, command: &JointCommandSample) {
        let n = self.tau.len();
        if command.joints as usize != n {
            return;
        }
        self.tau.copy_from_slice(&command.tau[..n]);
        let wrench = Vector6::from_column_slice(&command.wrench);
        self.plant.advance(&self.tau, &wrench);
    }
}

/// `teleop driver`: learns its run from the environment the supervisor gives every driver.
pub fn main() -> Result<ExitCode> {
    let var = |name: &str| {
        std::env::var(name).with_context(|| {
            format!("{name} is not set: `teleop driver` is started by a run (docs/drivers.md)")
        })
    };
    let run_id = u64::from_str_radix(&var("TELEOP_RUN_ID")?, 16).context("TELEOP_RUN_ID")?;
    let robot = match var("TELEOP_ROBOT")?.as_str() {
        "master" => Process::Master,
        "slave" => Process::Slave,
        other => bail!("TELEOP_ROBOT is `{other}`: master or slave"),
    };
    shutdown::install();
    tighten_timer_slack();
    let scenario = Scenario::load(std::path::Path::new(&var("TELEOP_SCENARIO")?), &[])
        .context("reading the run's scenario")?;
    let side = match robot {
        Process::Master => Side::Master,
        _ => Side::Slave,
    };
    let ArmSetup::Chain(chain) = scenario.robot_setup(side).arm else {
        bail!(
            "the {} is the planar arm: a driver moves a URDF arm",
            robot.name()
        );
    };
    let n = chain.chain.dof();
    let mut arm = SimulatedArm {
        plant: ChainPlant::new(
            chain.chain.clone(),
            &chain.q0,
            scenario.run.period_s(),
            scenario.run.substeps,
        ),
        tau: DVector::zeros(n),
    };
    let driver = robot.driver().expect("a robot has a driver");
    let session = Session::new(run_id, driver.name())?;
    run_driver(&mut arm, &session, driver, &scenario)?;
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What the arm says of itself is the plant's state, in the payload's fixed-size vectors.
    #[test]
    fn the_state_is_the_plants_and_a_command_of_another_arm_moves_nothing() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/panda-wall.toml");
        let scenario = Scenario::load(&path, &[]).unwrap();
        let ArmSetup::Chain(c) = scenario.robot_setup(Side::Slave).arm else {
            panic!("a Panda");
        };
        let mut arm = SimulatedArm {
            plant: ChainPlant::new(c.chain.clone(), &c.q0, 0.001, 1),
            tau: DVector::zeros(7),
        };
        let before = arm.state();
        assert_eq!(before.joints, 7);
        assert_eq!(&before.q.as_slice()[..7], c.q0.as_slice());
        let six = JointCommandSample::of(&[1.0; 6], 0, &Vector6::zeros());
        arm.apply(&six);
        assert_eq!(arm.state(), before);
        let seven = JointCommandSample::of(&[1.0; 7], 0, &Vector6::zeros());
        arm.apply(&seven);
        assert_ne!(arm.state().qd, before.qd);
    }
}
