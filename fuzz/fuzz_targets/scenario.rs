//! Any text is a scenario or a `ScenarioError`, and a scenario that passes runs its first ticks
//! in-process without a panic or an abort: what validation lets through, the step can take.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;
use teleop_scenario::Scenario;

/// How many ticks of a valid scenario each input runs.
const FIRST_TICKS: f64 = 200.0;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        // Overrides go through the same parser: split the input into a file and one `--set`.
        let (file, set) = text.split_once('\u{0}').unwrap_or((text, ""));
        let overrides: Vec<String> = if set.is_empty() { vec![] } else { vec![set.to_string()] };
        if let Ok(s) = Scenario::parse(file, "fuzz.toml", Path::new("/nonexistent"), &overrides) {
            // A valid scenario serialises and reads back.
            let again = Scenario::parse(&s.to_toml(), "again.toml", Path::new("/nonexistent"), &[]);
            assert!(again.is_ok(), "{:?}", again);
            // The first ticks only: fuzzing needs many inputs a second, not whole runs.
            let mut short = s;
            short.run.duration_s = short.run.duration_s.min(FIRST_TICKS * short.run.period_s());
            let mut rows = 0u64;
            let _ = teleop_reference::simulate(&short, |_| rows += 1);
            assert!(rows >= 1 && rows <= short.run.ticks(), "{rows} rows");
        }
    }
});
