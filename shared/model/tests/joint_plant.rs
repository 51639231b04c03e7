//! The plant interface (shared/model/src/joint_plant.rs) is all a chain robot's controller sees of
//! its arm: a robot whose arm is driven, fed tick by tick the state a simulation of the same arm
//! reaches under the torques the robot writes, commands the simulated robot's torques bit for
//! bit. A driver that is a perfect simulation changes nothing, so whatever a real driver changes
//! is its arm, not the interface.

mod common;

use common::{PERIOD_S, Q0, panda, panda_body};
use nalgebra::DVector;
use teleop_model::body::{Body, BodyInputs, PlantSource};
use teleop_model::chain_plant::ChainPlant;
use teleop_model::joint_plant::JointPlant;
use teleop_model::signals::{Kinematics, TaskVector};

/// A Panda from half its parameters, its arm moved by `plant`.
fn body(plant: PlantSource) -> Body {
    panda_body(0.5, 1.0, plant)
}

/// One tick's inputs: a remote target circling ahead of the tip, a push on it.
fn inputs(body: &Body, k: usize) -> BodyInputs {
    let local = body.sense();
    let t = k as f64 * PERIOD_S;
    let target = TaskVector::new(
        0.04 * (3.0 * t).sin(),
        0.03 * (2.0 * t).cos(),
        0.0,
        0.0,
        0.0,
        0.0,
    );
    BodyInputs {
        local,
        remote: Kinematics {
            x: local.x + target,
            ..Kinematics::default()
        },
        local_force: TaskVector::new(2.0, 0.0, -1.0, 0.0, 0.0, 0.0),
        remote_force: TaskVector::new(1.0, 1.0, 0.0, 0.0, 0.0, 0.0),
        remote_age: 0,
    }
}

fn torques(body: &Body) -> Vec<f64> {
    let report = body.with_torques(body.report());
    report.torque.as_slice()[..7].to_vec()
}

#[test]
fn a_driven_panda_fed_its_simulation_commands_what_the_simulated_one_does() {
    let chain = panda();
    let mut simulated = body(PlantSource::Simulated);
    let mut driven = body(PlantSource::Driven);
    // The driver: the same arm, integrated as the built-in plant integrates it.
    let mut driver = ChainPlant::new(chain.clone(), &Q0, PERIOD_S, 1);
    let contact = TaskVector::new(0.0, 0.0, 3.0, 0.0, 0.0, 0.0);
    for k in 0..2_000 {
        if let Some(JointPlant::Driven(arm)) = driven.chain_plant_mut() {
            arm.read(driver.q(), driver.qd());
        } else {
            panic!("a driven body has a driven plant");
        }
        assert_eq!(
            driven.sense(),
            simulated.sense(),
            "tick {k}: the tip as sensed"
        );
        let (a, b) = (inputs(&simulated, k), inputs(&driven, k));
        let wrench = simulated.command(&a) + contact;
        let driven_wrench = driven.command(&b) + contact;
        simulated.advance(&wrench);
        driven.advance(&driven_wrench);
        let (want, got) = (torques(&simulated), torques(&driven));
        assert_eq!(got, want, "tick {k}: the torques");
        // What the robot wrote is what the driver applies; the contact is the driver's own.
        let Some(JointPlant::Driven(arm)) = driven.chain_plant_mut() else {
            unreachable!()
        };
        let command = DVector::from_column_slice(arm.command());
        driver.advance(&command, &driven_wrench.fixed_rows::<6>(0).into_owned());
    }
    // It moved: the comparison was not of an arm at rest.
    let moved = (simulated.sense().x - body(PlantSource::Simulated).sense().x).norm();
    assert!(moved > 1e-3, "the tip moved {moved} m");
}
