//! A chain robot's joint limits, as the Panda's URDF gives them: positions and speeds beyond
//! them trip, torques beyond the effort limits are clamped and counted, and nothing allocates.

use std::path::PathBuf;

use teleop_model::task::{JointLimits, LimitTrip, POSITION_MARGIN_RAD};

fn panda() -> teleop_model::chain::Chain {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/robots/panda.urdf");
    teleop_urdf::chain_from_file(path, "panda_hand").unwrap()
}

/// The Panda's own limits, from its URDF (joint 4 may not straighten: its upper limit is
/// −0.0698 rad).
const LOWER: [f64; 7] = [
    -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
];
const UPPER: [f64; 7] = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973];
const VELOCITY: [f64; 7] = [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61];
const EFFORT: [f64; 7] = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];

fn inside() -> [f64; 7] {
    std::array::from_fn(|i| 0.5 * (LOWER[i] + UPPER[i]))
}

#[test]
fn the_panda_limits_are_the_urdf_s() {
    let chain = panda();
    for (i, joint) in chain.joints().iter().enumerate() {
        assert_eq!(joint.limits.lower, LOWER[i], "{}", joint.name);
        assert_eq!(joint.limits.upper, UPPER[i], "{}", joint.name);
        assert_eq!(joint.limits.velocity, VELOCITY[i], "{}", joint.name);
        assert_eq!(joint.limits.effort, EFFORT[i], "{}", joint.name);
    }
}

#[test]
fn a_state_within_the_limits_passes_and_each_limit_trips_on_its_joint() {
    let limits = JointLimits::of(&panda());
    let (q, qd) = (inside(), [1.0; 7]);
    assert_eq!(limits.check(&q, &qd), None);
    // At a limit, and within the margin past it: still running.
    let mut at = q;
    at[3] = UPPER[3] + 0.5 * POSITION_MARGIN_RAD;
    assert_eq!(limits.check(&at, &qd), None);
    for joint in 0..7 {
        let mut past = q;
        past[joint] = LOWER[joint] - 2.0 * POSITION_MARGIN_RAD;
        assert_eq!(
            limits.check(&past, &qd),
            Some(LimitTrip::Position {
                joint,
                value: past[joint],
                lower: LOWER[joint],
                upper: UPPER[joint],
            })
        );
        let mut fast = qd;
        fast[joint] = -1.01 * VELOCITY[joint];
        assert_eq!(
            limits.check(&q, &fast),
            Some(LimitTrip::Velocity {
                joint,
                value: fast[joint],
                limit: VELOCITY[joint],
            })
        );
    }
    // The first broken limit from the root is the one reported, and a NaN is one.
    let mut both = q;
    both[5] = 10.0;
    both[2] = f64::NAN;
    assert_eq!(
        limits.check(&both, &qd),
        Some(LimitTrip::NonFinite { joint: 2 })
    );
    let message = LimitTrip::Velocity {
        joint: 0,
        value: 3.0,
        limit: 2.175,
    }
    .to_string();
    assert!(
        message.contains("joint 1") && message.contains("2.175"),
        "{message}"
    );
}

#[test]
fn torques_beyond_the_effort_limits_are_clamped_and_counted() {
    let mut limits = JointLimits::of(&panda());
    let mut tau = [10.0, -87.0, 87.0, 100.0, -12.5, 3.0, f64::NAN];
    assert_eq!(limits.clamp_effort(&mut tau), 3);
    assert_eq!(tau, [10.0, -87.0, 87.0, 87.0, -12.0, 3.0, 0.0]);
    // What is within the limits is left as it is, and the count adds up over calls.
    assert_eq!(limits.clamp_effort(&mut tau), 0);
    let mut again = [-1000.0; 7];
    assert_eq!(limits.clamp_effort(&mut again), 7);
    assert_eq!(limits.clamped(), 10);
}

#[test]
fn the_limit_check_and_the_clamp_allocate_nothing() {
    let mut limits = JointLimits::of(&panda());
    let (q, qd) = (inside(), [0.5; 7]);
    let mut tau = [200.0; 7];
    let counts = allocation_counter::measure(|| {
        for _ in 0..100 {
            assert!(limits.check(&q, &qd).is_none());
            limits.clamp_effort(&mut tau);
        }
    });
    assert_eq!(counts.count_total, 0);
}
