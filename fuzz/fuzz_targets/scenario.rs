//! Scenario parsing never panics: any text is a scenario or a `ScenarioError`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::Path;
use teleop_scenario::Scenario;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        // Overrides go through the same parser: split the input into a file and one `--set`.
        let (file, set) = text.split_once('\u{0}').unwrap_or((text, ""));
        let overrides: Vec<String> = if set.is_empty() { vec![] } else { vec![set.to_string()] };
        if let Ok(s) = Scenario::parse(file, "fuzz.toml", Path::new("/nonexistent"), &overrides) {
            // A valid scenario serialises and reads back.
            let again = Scenario::parse(&s.to_toml(), "again.toml", Path::new("/nonexistent"), &[]);
            assert!(again.is_ok(), "{:?}", again);
        }
    }
});
