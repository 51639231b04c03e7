//! The passivity layer through the reference simulation (docs/passivity.md):
//! the proposed controller with TDPA completes at half a second of one-way delay against a stiff
//! wall with lost samples, and its observers never see the channel generate energy.

use std::path::Path;

use teleop_record::metrics::DelayAccumulator;
use teleop_reference::{Outcome, simulate_ticks};
use teleop_scenario::Scenario;

/// `scenario` (relative to the package) with `overrides`, `delay` ticks each way and a loss of
/// `loss` per sample on both bilateral channels.
fn delayed(scenario: &str, overrides: &[&str], delay: u64, loss: f64) -> Scenario {
    let mut o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    for channel in ["master/to-slave", "slave/to-master"] {
        o.push(format!(
            "fault+={{kind=\"delay\",channel=\"{channel}\",ticks={delay}}}"
        ));
        o.push(format!(
            "fault+={{kind=\"drop\",channel=\"{channel}\",probability={loss}}}"
        ));
    }
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(scenario);
    Scenario::load(&path, &o).unwrap()
}

/// Runs `scenario`; returns the outcome, the smallest observed energy of both robots and what
/// they dissipated, as `summary.json` reports them.
fn run(scenario: &Scenario) -> (Outcome, f64, f64) {
    let mut metrics = DelayAccumulator::for_scenario(scenario);
    let outcome = simulate_ticks(scenario, |row, m, s| {
        metrics.push(row, &m.passivity, &s.passivity)
    });
    let m = metrics.finish();
    let known = "a run's accumulator has the passivity reports";
    (
        outcome,
        m.min_observed_energy.expect(known),
        m.dissipated_energy.expect(known),
    )
}

#[test]
fn proposed_with_tdpa_completes_at_500_ms_against_a_10_kn_wall_with_5_percent_loss() {
    let scenario = delayed(
        "scenarios/hard-wall.toml",
        &[
            "environment.stiffness=10000",
            "controller.passivity=\"tdpa\"",
        ],
        500,
        0.05,
    );
    assert_eq!(scenario.run.period_s(), 0.001);
    let (outcome, min_observed, dissipated) = run(&scenario);
    assert_eq!(outcome, Outcome::Completed);
    assert!(
        min_observed >= -1e-9,
        "min observed energy {min_observed} J"
    );
    // The layer had work to do.
    assert!(dissipated > 0.0);
}

#[test]
fn without_the_layer_the_same_run_stops() {
    let scenario = delayed(
        "scenarios/hard-wall.toml",
        &["environment.stiffness=10000"],
        500,
        0.05,
    );
    let (outcome, _, _) = run(&scenario);
    assert!(matches!(outcome, Outcome::SafeStop { .. }), "{outcome:?}");
}
