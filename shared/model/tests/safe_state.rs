//! A chain robot in its safe state (docs/model.md §9.9): it holds its weight as its law knows it
//! (`ĝ(q) = g(q; π̂)`) while the tip's damper, on the translation, stops it. With its estimates at the truth a Panda at
//! rest stays where it is; with half of them it sinks, under the half of its weight it does not
//! know of.

mod common;

use common::panda_body;
use teleop_model::body::{Body, BodyInputs, PlantSource};
use teleop_model::safety::SafetyConfig;
use teleop_model::signals::{Kinematics, TaskVector, tip_damping};

/// A Panda at rest whose law starts from `scale` times the true parameters.
fn body(scale: f64) -> Body {
    body_adapting(scale, 1.0)
}

/// `body`, with the law's adaptation rates scaled by `rate`.
fn body_adapting(scale: f64, rate: f64) -> Body {
    panda_body(scale, rate, PlantSource::Simulated)
}

/// How far the tip has moved after `ticks` of the safe state as a robot commands it: the hold
/// and the tip's damper at the default `safety.safe_damping`, no contact. `None` once the state
/// is no longer finite.
fn sink(mut body: Body, ticks: usize) -> Option<f64> {
    let b = SafetyConfig::default().safe_damping;
    let start = body.sense().x;
    for _ in 0..ticks {
        body.rest();
        let damper = tip_damping(&body.sense().v, b);
        body.advance(&damper);
    }
    let end = body.sense();
    let finite = end.x.iter().chain(end.v.iter()).all(|e| e.is_finite());
    finite.then(|| {
        (0..3)
            .map(|i| (end.x[i] - start[i]).powi(2))
            .sum::<f64>()
            .sqrt()
    })
}

#[test]
fn a_panda_in_its_safe_state_holds_the_weight_its_law_knows() {
    let known = sink(body(1.0), 500).expect("the held Panda stays finite");
    assert!(
        known < 1e-9,
        "with the true parameters the tip moved {known} m"
    );
    // Sinking, it moves, and the damper stays stable on its wrist (a damper on the rotation
    // too made this run diverge).
    let half = sink(body(0.5), 500).expect("the sinking Panda stays finite");
    assert!(half > 0.01, "with half of them the tip moved only {half} m");
}

/// A Panda stopped while it moves: the law pulls its tip 5 cm along x for 0.3 s (its posture task
/// and the arm's dynamics stir the null space too), then the safe state holds it. Every joint
/// comes to rest, the elbow's self-motion included, which the tip's damper alone cannot see.
/// The law does not adapt here, so that the hold knows the true weight (an adapted `π̂` would
/// leave the arm sinking slowly, as above).
#[test]
fn a_panda_stopped_in_motion_comes_to_rest_in_every_joint() {
    let mut body = body_adapting(1.0, 0.0);
    for _ in 0..300 {
        let local = body.sense();
        let remote = Kinematics {
            x: local.x + TaskVector::x() * 0.05,
            ..Kinematics::default()
        };
        let wrench = body.command(&BodyInputs {
            local,
            remote,
            local_force: TaskVector::zeros(),
            remote_force: TaskVector::zeros(),
            remote_age: 0,
        });
        // What the trace records: the torques' tip force, pulling toward the target ahead.
        let recorded = body.recorded_command(wrench);
        assert!(recorded[0] > 0.0, "recorded {recorded}");
        body.advance(&wrench);
    }
    let speed = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(a, b)| ((a - b) / 0.001).abs())
            .fold(0.0, f64::max)
    };
    let q = |body: &Body| body.report().q.as_slice()[..7].to_vec();
    let before = q(&body);
    let b = SafetyConfig::default().safe_damping;
    body.rest();
    let damper = tip_damping(&body.sense().v, b);
    // In the safe state only the tip's damper is recorded, not the joints' hold.
    assert_eq!(body.recorded_command(damper), damper);
    body.advance(&damper);
    let moving = speed(&q(&body), &before);
    assert!(moving > 0.05, "the law moved it at {moving} rad/s only");
    let mut last = q(&body);
    for _ in 0..1000 {
        last = q(&body);
        body.rest();
        let damper = tip_damping(&body.sense().v, b);
        body.advance(&damper);
    }
    let resting = speed(&q(&body), &last);
    // 5e-9 rad/s; with the tip's damper alone, 2e-3.
    assert!(
        resting < 1e-6,
        "a joint still turns at {resting} rad/s after 1 s"
    );
}
