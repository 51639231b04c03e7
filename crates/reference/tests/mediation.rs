//! Model-mediated teleoperation behind half a second each way, through the roles' own step
//! functions (docs/mediation.md §4–§5): the slave holds back from the wall its master does not
//! feel yet, so the first press does not crush it, and the operator feels the remote contact.
//!
//! `cargo test --profile ci -p teleop-reference --test mediation -- --nocapture` prints the
//! figures.

use std::path::PathBuf;

use teleop_model::signals::translation;
use teleop_record::metrics::RunAccumulator;
use teleop_reference::Simulation;
use teleop_scenario::Scenario;

/// `hard-wall.toml` at 10 kN/m, mediated, both bilateral channels `delay` ticks late.
fn mediated(delay: u32) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/hard-wall.toml");
    let mut overrides = vec![
        "environment.stiffness=10000".to_string(),
        "controller.mediation=\"model\"".to_string(),
    ];
    for channel in ["master/to-slave", "slave/to-master"] {
        overrides.push(format!(
            "fault+={{kind=\"delay\",channel=\"{channel}\",ticks={delay}}}"
        ));
    }
    Scenario::load(&path, &overrides).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "seconds unoptimised; --profile ci runs it in a fraction of one"
)]
fn behind_half_a_second_the_first_press_does_not_crush_the_wall_and_the_hand_feels_it() {
    let scenario = mediated(500);
    let mut sim = Simulation::new(&scenario);
    let mut metrics = RunAccumulator::for_scenario(&scenario);
    let (mut first_press, mut ticks) = (0.0f64, 0u64);
    while let Some(tick) = sim.step() {
        metrics.push(&tick.row, &tick.master.passivity, &tick.slave.passivity);
        if ticks < 3000 {
            first_press = first_press.max(translation(&tick.forces[1]).norm());
        }
        ticks += 1;
    }
    let feel = metrics.finish().delay.feel;
    let felt = feel.felt_force_error[0].expect("the wall was touched");
    println!(
        "500 ms: first press peak f_e {first_press:.1} N, felt-force error {felt:.3}, \
         follow ratio {:?}",
        feel.follow_ratio[0]
    );
    assert_eq!(ticks, 20_000, "the run completes");
    // The hand pushes with at most 40 N; before the hold the slave followed the unresisted
    // master 11 cm into the wall, 1.1 kN. Its later presses, felt at once, peak at 147 N:
    // the impact of a tip at 0.5 m/s, the same in the master's rendering.
    assert!(first_press < 60.0, "first press peak {first_press} N");
    // Transparent behind the delay: the master's rendered force leads the contact by 500 ms.
    assert!(felt < 0.2, "felt-force error {felt}");
}
