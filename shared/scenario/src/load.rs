//! Reading a scenario: TOML text → `--set` overrides → typed `Scenario` → validation → resolved
//! files. Every error names where it came from, the key and the reason.

use std::fmt;
use std::path::{Path, PathBuf};

use super::Scenario;
use crate::forces::parse_force_csv;
use teleop_model::operator::ForceProfile;

/// The paper's Fig. 4 set-up, the default of `teleop sim` and `teleop run`.
pub const PAPER_FIG4: &str = include_str!("../../../scenarios/paper-fig4.toml");

/// A scenario that cannot run: where, which key, why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScenarioError {
    /// The file (or `<embedded paper-fig4>`, or `--set`).
    pub origin: String,
    /// The dotted key, when the error belongs to one.
    pub key: Option<String>,
    /// What is wrong.
    pub reason: String,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.key {
            Some(key) => write!(f, "{}: key `{}`: {}", self.origin, key, self.reason),
            None => write!(f, "{}: {}", self.origin, self.reason),
        }
    }
}

impl std::error::Error for ScenarioError {}

impl ScenarioError {
    pub(super) fn at(origin: &str, key: impl Into<String>, reason: impl Into<String>) -> Self {
        ScenarioError {
            origin: origin.to_string(),
            key: Some(key.into()),
            reason: reason.into(),
        }
    }
}

impl Scenario {
    /// The embedded paper scenario.
    pub fn paper() -> Scenario {
        Scenario::parse(PAPER_FIG4, "<embedded paper-fig4>", Path::new("."), &[])
            .expect("the embedded paper scenario is valid")
    }

    /// Reads, overrides, validates and resolves the scenario file at `path`.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Scenario, ScenarioError> {
        let text = Scenario::read(path)?;
        let base = path.parent().unwrap_or(Path::new("."));
        Scenario::parse(&text, &path.display().to_string(), base, overrides)
    }

    /// The text of the scenario file at `path`, or the error naming it.
    pub fn read(path: &Path) -> Result<String, ScenarioError> {
        std::fs::read_to_string(path).map_err(|e| ScenarioError {
            origin: path.display().to_string(),
            key: None,
            reason: format!("cannot read: {e}"),
        })
    }

    /// Parses `text` (named `origin` in errors); relative file paths are relative to `base`.
    /// Each override is `key.path=value`, the value in TOML syntax or a bare string.
    pub fn parse(
        text: &str,
        origin: &str,
        base: &Path,
        overrides: &[String],
    ) -> Result<Scenario, ScenarioError> {
        let mut scenario = if overrides.is_empty() {
            let de = toml::de::Deserializer::parse(text).map_err(|e| ScenarioError {
                origin: origin.to_string(),
                key: None,
                reason: e.to_string(),
            })?;
            deserialize(de, origin)?
        } else {
            let mut table: toml::Table =
                text.parse().map_err(|e: toml::de::Error| ScenarioError {
                    origin: origin.to_string(),
                    key: None,
                    reason: e.to_string(),
                })?;
            for o in overrides {
                apply_override(&mut table, o)?;
            }
            deserialize(table, origin)?
        };
        scenario.validate(origin)?;
        scenario.resolve_files(origin, base)?;
        Ok(scenario)
    }

    /// The fully resolved scenario as TOML, as written to a run folder's `scenario.toml`.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scenario always serialises")
    }

    /// A short name for run folders: the file stem, or `paper-fig4`.
    pub fn name_of(path: Option<&Path>) -> String {
        path.and_then(|p| p.file_stem())
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "paper-fig4".to_string())
    }

    fn resolve_files(&mut self, origin: &str, base: &Path) -> Result<(), ScenarioError> {
        if let ForceProfile::File { path, rows } = &mut self.operator.force {
            let full: PathBuf = if path.is_absolute() {
                path.clone()
            } else {
                base.join(&*path)
            };
            let key = "operator.force.path";
            let text = std::fs::read_to_string(&full).map_err(|e| {
                ScenarioError::at(origin, key, format!("cannot read {}: {e}", full.display()))
            })?;
            *rows = parse_force_csv(&text)
                .map_err(|e| ScenarioError::at(origin, key, format!("{}: {e}", full.display())))?;
            // The resolved scenario must run from any directory.
            *path = std::path::absolute(&full).unwrap_or(full);
        }
        super::robots::resolve(
            origin,
            base,
            [("master", &mut self.master), ("slave", &mut self.slave)],
            self.task.as_ref(),
        )
    }
}

fn deserialize<'de, D>(de: D, origin: &str) -> Result<Scenario, ScenarioError>
where
    D: serde::Deserializer<'de>,
    D::Error: fmt::Display,
{
    serde_path_to_error::deserialize(de).map_err(|e| {
        let key = e.path().to_string();
        ScenarioError {
            origin: origin.to_string(),
            key: (key != ".").then_some(key),
            reason: e.into_inner().to_string().trim().to_string(),
        }
    })
}

/// Applies `a.b.c=value` to the table; numeric segments index arrays (`fault.0.at_s=2`).
fn apply_override(table: &mut toml::Table, assignment: &str) -> Result<(), ScenarioError> {
    let err = |key: &str, reason: &str| ScenarioError::at("--set", key, reason);
    let Some((key, raw)) = assignment.split_once('=') else {
        return Err(ScenarioError {
            origin: "--set".into(),
            key: None,
            reason: format!("`{assignment}` is not of the form key=value"),
        });
    };
    let key = key.trim();
    let value = parse_value(raw.trim());
    // `fault+={...}` appends an entry to an array of tables (`teleop run --fault`).
    if let Some(array) = key.strip_suffix('+') {
        let entry = table
            .entry(array.to_string())
            .or_insert_with(|| toml::Value::Array(Vec::new()));
        return match entry {
            toml::Value::Array(items) => {
                items.push(value);
                Ok(())
            }
            _ => Err(err(key, &format!("`{array}` is not an array"))),
        };
    }
    let segments: Vec<&str> = key.split('.').collect();
    let (last, parents) = segments.split_last().expect("split yields one segment");
    let mut node = table;
    for (depth, seg) in parents.iter().enumerate() {
        let next = parents.get(depth + 1).copied().unwrap_or(last);
        let entry = node
            .entry(seg.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        node = match entry {
            toml::Value::Table(t) => t,
            // `fault.0.at_s`: an index into an array of tables.
            toml::Value::Array(items) => {
                let index: usize = next
                    .parse()
                    .map_err(|_| err(key, &format!("`{seg}` is an array: index it by number")))?;
                match items.get_mut(index) {
                    Some(toml::Value::Table(t)) => {
                        return set_in(t, &segments[depth + 2..], value, key);
                    }
                    _ => return Err(err(key, &format!("`{seg}` has no entry {index}"))),
                }
            }
            _ => return Err(err(key, &format!("`{seg}` is not a table"))),
        };
    }
    node.insert(last.to_string(), value);
    Ok(())
}

fn set_in(
    table: &mut toml::Table,
    rest: &[&str],
    value: toml::Value,
    key: &str,
) -> Result<(), ScenarioError> {
    match rest {
        [field] => {
            table.insert(field.to_string(), value);
            Ok(())
        }
        _ => Err(ScenarioError::at(
            "--set",
            key,
            "expected `array.index.field=value`",
        )),
    }
}

/// A value in TOML syntax, or else the raw text as a string.
pub fn parse_value(raw: &str) -> toml::Value {
    format!("v = {raw}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()))
}
