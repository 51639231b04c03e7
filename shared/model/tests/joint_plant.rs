//! The plant interface (shared/model/src/joint_plant.rs) is all a chain robot's controller sees of
//! its arm: a robot whose arm is driven, fed tick by tick the state a simulation of the same arm
//! reaches under the torques the robot writes, commands the simulated robot's torques bit for
//! bit. A driver that is a perfect simulation changes nothing, so whatever a real driver changes
//! is its arm, not the interface.

mod common;

use common::{PERIOD_S, Q0, panda, panda_arm, panda_body};
use nalgebra::DVector;
use teleop_model::body::{Body, BodyInputs, PlantSource};
use teleop_model::chain_plant::ChainPlant;
use teleop_model::controller::Side;
use teleop_model::gains::ControllerConfig;
use teleop_model::joint_plant::JointPlant;
use teleop_model::link::Arrival;
use teleop_model::mediation::MediationConfig;
use teleop_model::robot::{Robot, RobotSetup, SideRules};
use teleop_model::safety::SafetyConfig;
use teleop_model::signals::{Bilateral, Health, JointState, JointVector, Kinematics, TaskVector};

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
    let mut driven = body(PlantSource::Driven { watchdog_ticks: 20 });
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

/// A slave whose safe state is a damper and which never re-indexes.
struct Damped;

impl SideRules for Damped {
    fn may_recover(&mut self, _: &Kinematics, _: &Bilateral) -> bool {
        true
    }
    fn left_safe_state(&mut self) {}
    fn index(&mut self, _: &Bilateral) -> TaskVector {
        TaskVector::zeros()
    }
    fn sent_index(&self) -> TaskVector {
        TaskVector::zeros()
    }
    fn safe_command(&mut self, _: &Kinematics, _: &TaskVector, damping: TaskVector) -> TaskVector {
        damping
    }
    fn contact_force(&self, f: &TaskVector) -> TaskVector {
        -*f
    }
}

/// A driven Panda slave whose driver may be silent for `watchdog_ticks` ticks.
fn driven_robot(watchdog_ticks: u64) -> Robot {
    let start = body(PlantSource::Simulated).sense().x;
    Robot::new(&RobotSetup {
        side: Side::Slave,
        arm: panda_arm(0.5, 1.0, PlantSource::Driven { watchdog_ticks }),
        partner_start: start,
        period_s: PERIOD_S,
        substeps: 1,
        controller: ControllerConfig::default(),
        safety: SafetyConfig::default(),
        mediation: MediationConfig::default(),
        partner_delay_ticks: 0,
    })
}

/// The arm at rest at `Q0`, as its driver reports it.
fn at_rest() -> JointState {
    let mut q = JointVector::zeros();
    q.as_mut_slice()[..7].copy_from_slice(&Q0);
    JointState {
        joints: 7,
        q,
        qd: JointVector::zeros(),
        wrench: None,
    }
}

/// One tick of `robot` after its driver's channel held `state`: its health. The partner stands
/// where this robot's tip is, the contact pushes nothing.
fn tick(robot: &mut Robot, state: Arrival<JointState>) -> Health {
    robot.read_plant(state);
    let tip = robot.sense();
    robot.measure_force(Arrival::fresh(TaskVector::zeros()), TaskVector::zeros());
    let partner = Bilateral {
        kinematics: tip,
        ..Bilateral::default()
    };
    robot.step(Arrival::fresh(partner), &mut Damped).health
}

#[test]
fn a_silent_driver_puts_its_robot_in_the_safe_state_after_its_watchdog_ticks() {
    let mut robot = driven_robot(5);
    for k in 0..50 {
        assert_eq!(
            tick(&mut robot, Arrival::fresh(at_rest())),
            Health::Nominal,
            "tick {k}"
        );
    }
    // Silent from tick 50: overdue by 1 at tick 50, by 5 at tick 54.
    for silent in 1..5 {
        let health = tick(&mut robot, Arrival::silent_for(silent));
        assert_eq!(health, Health::Nominal, "{silent} ticks silent");
    }
    assert_eq!(
        tick(&mut robot, Arrival::silent_for(5)),
        Health::SafeState,
        "5 ticks silent"
    );
    // The safe state still commands the arm: a damper's torques, finite, for the driver.
    let (command, _, _) = robot.plant_command().expect("a driven arm has a command");
    assert!(command.iter().all(|t| t.is_finite()), "{command:?}");
    assert_eq!(robot.plant_refused(), 0);
}

#[test]
fn a_driver_state_that_is_not_this_arms_is_refused_counted_and_watched() {
    let mut robot = driven_robot(3);
    assert_eq!(tick(&mut robot, Arrival::fresh(at_rest())), Health::Nominal);
    // Unreadable: a NaN speed, and an infinite measured wrench.
    let mut nan = at_rest();
    nan.qd[2] = f64::NAN;
    let mut wild = at_rest();
    wild.wrench = Some(TaskVector::repeat(f64::INFINITY));
    // Readable, but an arm of six joints.
    let mut six = at_rest();
    six.joints = 6;
    six.q[6] = 0.0;
    for (i, state) in [nan, six, wild].into_iter().enumerate() {
        let health = tick(&mut robot, Arrival::fresh(state));
        let want = if i < 2 {
            Health::Nominal
        } else {
            Health::SafeState
        };
        assert_eq!(health, want, "refusal {}", i + 1);
    }
    assert_eq!(robot.plant_refused(), 3);
    // The arm is believed where, and as fast as, the last accepted state put it: none of the
    // refused speeds, positions or wrenches reached the tip (a NaN would make this unequal).
    assert_eq!(robot.sense(), driven_robot(3).sense());
}
