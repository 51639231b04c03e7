//! Helpers the in-process tests share: a shipped scenario with overrides, and its run through the
//! reference simulation.

use std::path::Path;

use teleop_record::trace::TraceRow;
use teleop_reference::{Outcome, simulate};
use teleop_scenario::Scenario;

/// `scenarios/<name>.toml` of the package with `overrides` (`--set` syntax).
pub fn shipped(name: &str, overrides: &[&str]) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(format!("{name}.toml"));
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scenario::load(&path, &o).unwrap()
}

/// Every row of `scenario` through the reference simulation, and how it ended.
pub fn run(scenario: &Scenario) -> (Vec<TraceRow>, Outcome) {
    let mut rows = Vec::new();
    let outcome = simulate(scenario, |r| rows.push(*r));
    (rows, outcome)
}
