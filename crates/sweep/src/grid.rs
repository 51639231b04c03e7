//! The grid of a delay study: its axes, their defaults, `--grid key=v1,v2,…` parsing, and the
//! set-ups it expands to, each as the `--set` overrides that make it out of the base scenario.
//! A bad grid is a `ScenarioError` (origin `--grid`, the key named): exit 2 before anything runs.

use serde::Serialize;
use teleop_model::contact::ContactModel;
use teleop_scenario::{
    Channel, ControllerKind, MAX_DELAY_TICKS, Passivity, Scenario, ScenarioError,
};

/// Damping of the grid's walls, N·s/m: `scenarios/hard-wall.toml`'s, so that a wall of the grid
/// differs from that scenario's in its stiffness only.
pub const WALL_DAMPING: f64 = 50.0;

/// What the slave touches in a set-up.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(into = "String")]
pub enum Environment {
    /// The base scenario's own `[environment]`.
    Own,
    /// `scenarios/hard-wall.toml`'s wall (normal +x1 through the slave's start, 50 N·s/m) with
    /// this stiffness, N/m.
    Wall(f64),
}

impl Environment {
    /// `own` or `wall-10000`: the csv's and the file names' word.
    pub fn label(&self) -> String {
        match self {
            Environment::Own => "own".into(),
            Environment::Wall(k) => format!("wall-{k}"),
        }
    }

    /// Its stiffness, N/m (or N/m^p for Hunt–Crossley; 0 in free space), given the base
    /// scenario's contact model.
    pub fn stiffness(&self, own: &ContactModel) -> f64 {
        match (self, own) {
            (Environment::Wall(k), _) => *k,
            (Environment::Own, ContactModel::SpringDamper { stiffness, .. })
            | (Environment::Own, ContactModel::Wall { stiffness, .. })
            | (Environment::Own, ContactModel::HuntCrossley { stiffness, .. }) => *stiffness,
            (Environment::Own, ContactModel::Free {}) => 0.0,
        }
    }

    /// A figure's text: `spring-damper 1 kN/m (own)`, `wall 10 kN/m`.
    pub fn describe(&self, own: &ContactModel) -> String {
        let k = self.stiffness(own) / 1e3;
        match (self, own) {
            (Environment::Wall(_), _) => format!("wall {k} kN/m"),
            (Environment::Own, ContactModel::SpringDamper { .. }) => {
                format!("spring-damper {k} kN/m (own)")
            }
            (Environment::Own, ContactModel::Wall { .. }) => format!("wall {k} kN/m (own)"),
            (Environment::Own, ContactModel::HuntCrossley { .. }) => {
                format!("Hunt-Crossley K = {} (own)", k * 1e3)
            }
            (Environment::Own, ContactModel::Free {}) => "free space (own)".into(),
        }
    }
}

impl From<Environment> for String {
    fn from(e: Environment) -> String {
        e.label()
    }
}

/// The passivity axis's value for model-mediated teleoperation: no layer and
/// `controller.mediation = "model"` (docs/mediation.md), run with the proposed controller only
/// (the scenario refuses it with any other).
pub const MEDIATION: &str = "model";

/// The axes of a study. Every set-up delays both bilateral channels alike.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Grid {
    /// `controller.kind` values.
    pub controller: Vec<String>,
    /// `controller.passivity` values, and `model` (`MEDIATION`).
    pub passivity: Vec<String>,
    /// One-way delay of each bilateral channel, ms.
    pub delay_ms: Vec<f64>,
    /// Jitter bound on top of the delay, ms.
    pub jitter_ms: Vec<f64>,
    /// Fraction of bilateral samples lost, each direction.
    pub loss: Vec<f64>,
    /// Consecutive samples one loss takes.
    pub burst_ticks: Vec<u32>,
    /// What the slave touches.
    pub environment: Vec<Environment>,
}

impl Default for Grid {
    fn default() -> Self {
        Grid {
            controller: ["proposed", "baseline", "pd"].map(String::from).to_vec(),
            passivity: ["off", "tdpa", MEDIATION].map(String::from).to_vec(),
            delay_ms: vec![0.0, 5.0, 10.0, 25.0, 50.0, 100.0, 250.0, 500.0],
            jitter_ms: vec![0.0],
            loss: vec![0.0, 0.05],
            burst_ticks: vec![1],
            environment: vec![Environment::Own, Environment::Wall(10_000.0)],
        }
    }
}

/// The keys `--grid` takes, for the help text and the error message.
pub const KEYS: &str = "controller, passivity, delay_ms, jitter_ms, loss, burst_ticks, \
                        stiffness (or environment)";

fn bad(key: &str, reason: impl Into<String>) -> ScenarioError {
    ScenarioError {
        origin: "--grid".into(),
        key: Some(key.into()),
        reason: reason.into(),
    }
}

impl Grid {
    /// The default grid with each `key=v1,v2,…` of `specs` replacing its axis.
    pub fn from_specs(specs: &[String]) -> Result<Grid, ScenarioError> {
        let mut grid = Grid::default();
        let mut seen: Vec<&str> = Vec::new();
        for spec in specs {
            let Some((key, values)) = spec.split_once('=') else {
                return Err(ScenarioError {
                    origin: "--grid".into(),
                    key: None,
                    reason: format!("`{spec}` is not of the form key=v1,v2,…"),
                });
            };
            let key = key.trim();
            let canonical = match key {
                "environment" => "stiffness",
                k => k,
            };
            let values: Vec<&str> = values.split(',').map(str::trim).collect();
            if values.iter().any(|v| v.is_empty()) {
                return Err(bad(key, "has an empty value"));
            }
            match canonical {
                "controller" => grid.controller = words::<ControllerKind>(key, &values)?,
                "passivity" => {
                    // `model` is no layer: mediation in the layer's place.
                    let layers: Vec<&str> =
                        values.iter().copied().filter(|v| *v != MEDIATION).collect();
                    words::<Passivity>(key, &layers)?;
                    grid.passivity = values.iter().map(|v| v.to_string()).collect();
                    distinct(key, &grid.passivity)?;
                }
                "delay_ms" => {
                    // Ascending, whatever the order given: the series and figures run along it.
                    grid.delay_ms = numbers(key, &values, parse_ms)?;
                    grid.delay_ms.sort_by(f64::total_cmp);
                }
                "jitter_ms" => grid.jitter_ms = numbers(key, &values, parse_ms)?,
                "loss" => grid.loss = numbers(key, &values, parse_loss)?,
                "burst_ticks" => grid.burst_ticks = numbers(key, &values, parse_burst)?,
                "stiffness" => grid.environment = numbers(key, &values, parse_environment)?,
                _ => return Err(bad(key, format!("unknown grid key (known: {KEYS})"))),
            }
            if seen.contains(&canonical) {
                return Err(bad(key, "is given twice"));
            }
            seen.push(canonical);
        }
        Ok(grid)
    }

    /// Refuses delays the base scenario cannot carry: a non-zero delay shorter than half a
    /// tick (it would run undelayed), or one longer than the run or 600 000 ticks.
    pub fn check(&self, base: &Scenario) -> Result<(), ScenarioError> {
        let period_us = base.run.period_us;
        let most = base.run.ticks().min(MAX_DELAY_TICKS);
        for (key, axis) in [("delay_ms", &self.delay_ms), ("jitter_ms", &self.jitter_ms)] {
            for &ms in axis {
                let ticks = ms_to_ticks(ms, period_us);
                if ms > 0.0 && ticks == 0 {
                    return Err(bad(
                        key,
                        format!("{ms} ms is under half a tick (period {period_us} µs)"),
                    ));
                }
            }
        }
        let longest = |axis: &[f64]| {
            axis.iter()
                .map(|&ms| ms_to_ticks(ms, period_us))
                .max()
                .unwrap_or(0)
        };
        let (d, j) = (longest(&self.delay_ms), longest(&self.jitter_ms));
        if d + j > most {
            return Err(bad(
                "delay_ms",
                format!(
                    "{d} ticks of delay and {j} of jitter exceed {most} ticks (the run's length, at most {MAX_DELAY_TICKS})"
                ),
            ));
        }
        Ok(())
    }

    /// Every set-up, in a fixed order: controller, passivity, environment, loss, burst, jitter,
    /// then delay innermost (so that a run of rows of the csv is one curve of the figures).
    pub fn setups(&self, period_us: u64) -> Vec<SetUp> {
        let mut out = Vec::new();
        for controller in &self.controller {
            for passivity in &self.passivity {
                if passivity == MEDIATION && controller != "proposed" {
                    continue;
                }
                for &environment in &self.environment {
                    for &loss in &self.loss {
                        for &burst_ticks in &self.burst_ticks {
                            for &jitter_ms in &self.jitter_ms {
                                for &delay_ms in &self.delay_ms {
                                    out.push(SetUp {
                                        controller: controller.clone(),
                                        passivity: passivity.clone(),
                                        environment,
                                        loss,
                                        burst_ticks,
                                        delay_ms,
                                        delay_ticks: ms_to_ticks(delay_ms, period_us),
                                        jitter_ms,
                                        jitter_ticks: ms_to_ticks(jitter_ms, period_us),
                                    });
                                }
                            }
                        }
                    }
                }
            }
        }
        out
    }
}

/// `ms` as whole ticks of `period_us` (rounded).
pub fn ms_to_ticks(ms: f64, period_us: u64) -> u64 {
    (ms * 1e3 / period_us as f64).round() as u64
}

/// Names of `kind`, checked as the scenario reads them (`T` is `ControllerKind` or
/// `Passivity`), so that a misspelt name is exit 2 before anything runs, not a row of refusals.
fn words<T: serde::de::DeserializeOwned>(
    key: &str,
    values: &[&str],
) -> Result<Vec<String>, ScenarioError> {
    let out: Vec<String> = values
        .iter()
        .map(
            |v| match serde_json::from_value::<T>(serde_json::Value::from(*v)) {
                Ok(_) => Ok(v.to_string()),
                Err(e) => Err(bad(key, format!("`{v}`: {e}"))),
            },
        )
        .collect::<Result<_, _>>()?;
    distinct(key, &out)?;
    Ok(out)
}

fn numbers<T: PartialEq + std::fmt::Debug>(
    key: &str,
    values: &[&str],
    parse: fn(&str) -> Result<T, String>,
) -> Result<Vec<T>, ScenarioError> {
    let out: Vec<T> = values
        .iter()
        .map(|v| parse(v).map_err(|reason| bad(key, format!("`{v}`: {reason}"))))
        .collect::<Result<_, _>>()?;
    distinct(key, &out)?;
    Ok(out)
}

fn distinct<T: PartialEq + std::fmt::Debug>(key: &str, values: &[T]) -> Result<(), ScenarioError> {
    for (i, v) in values.iter().enumerate() {
        if values[..i].contains(v) {
            return Err(bad(key, format!("{v:?} appears twice")));
        }
    }
    Ok(())
}

fn non_negative(v: &str) -> Result<f64, String> {
    let x: f64 = v.parse().map_err(|_| "not a number".to_string())?;
    if x.is_finite() && x >= 0.0 {
        Ok(x)
    } else {
        Err("must be a finite number ≥ 0".into())
    }
}

fn parse_ms(v: &str) -> Result<f64, String> {
    non_negative(v)
}

/// A fraction (`0.05`) or a percentage (`5%`).
fn parse_loss(v: &str) -> Result<f64, String> {
    let p = match v.strip_suffix('%') {
        Some(percent) => non_negative(percent.trim())? / 100.0,
        None => non_negative(v)?,
    };
    if p <= 1.0 {
        Ok(p)
    } else {
        Err("must be within [0, 1] (or 0%..100%)".into())
    }
}

fn parse_burst(v: &str) -> Result<u32, String> {
    match v.parse::<u32>() {
        Ok(b) if b >= 1 => Ok(b),
        _ => Err("must be a whole number ≥ 1".into()),
    }
}

/// `own`, or a wall's stiffness in N/m (`10000`, or `wall-10000` as the csv writes it).
fn parse_environment(v: &str) -> Result<Environment, String> {
    if v == "own" {
        return Ok(Environment::Own);
    }
    let k = non_negative(v.strip_prefix("wall-").unwrap_or(v))
        .map_err(|e| format!("`own` or a wall stiffness in N/m: {e}"))?;
    Ok(Environment::Wall(k))
}

/// One set-up of the grid.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SetUp {
    /// `controller.kind`.
    pub controller: String,
    /// `controller.passivity`.
    pub passivity: String,
    /// What the slave touches.
    pub environment: Environment,
    /// Fraction of bilateral samples lost.
    pub loss: f64,
    /// Samples one loss takes.
    pub burst_ticks: u32,
    /// One-way delay, ms.
    pub delay_ms: f64,
    /// One-way delay, ticks.
    pub delay_ticks: u64,
    /// Jitter bound, ms.
    pub jitter_ms: f64,
    /// Jitter bound, ticks.
    pub jitter_ticks: u64,
}

/// The two channels Lawrence's architecture carries between the sites.
const BILATERAL: [Channel; 2] = [Channel::MasterToSlave, Channel::SlaveToMaster];

impl SetUp {
    /// The `--set` overrides that make this set-up from the base scenario (what `teleop sim
    /// --set …` takes, so each row of a sweep can be rerun and looked at).
    pub fn overrides(&self) -> Vec<String> {
        let mut out = vec![format!("controller.kind=\"{}\"", self.controller)];
        if self.passivity == MEDIATION {
            out.push("controller.passivity=\"off\"".into());
            out.push("controller.mediation=\"model\"".into());
        } else {
            out.push(format!("controller.passivity=\"{}\"", self.passivity));
        }
        // A delay fault needs ticks ≥ 1: zero delay is no fault (and jitter on zero delay is
        // refused by the scenario, which the sweep records).
        if self.delay_ticks > 0 || self.jitter_ticks > 0 {
            let jitter = if self.jitter_ticks > 0 {
                format!(",jitter_ticks={}", self.jitter_ticks)
            } else {
                String::new()
            };
            for channel in BILATERAL.map(Channel::name) {
                out.push(format!(
                    "fault+={{kind=\"delay\",channel=\"{channel}\",ticks={}{jitter}}}",
                    self.delay_ticks
                ));
            }
        }
        if self.loss > 0.0 {
            let burst = if self.burst_ticks > 1 {
                format!(",burst_ticks={}", self.burst_ticks)
            } else {
                String::new()
            };
            for channel in BILATERAL.map(Channel::name) {
                out.push(format!(
                    "fault+={{kind=\"drop\",channel=\"{channel}\",probability={:?}{burst}}}",
                    self.loss
                ));
            }
        }
        if let Environment::Wall(k) = self.environment {
            out.push(format!(
                "environment={{kind=\"wall\",normal=[1.0,0.0],stiffness={k:?},damping={WALL_DAMPING:?}}}"
            ));
        }
        out
    }

    /// The series this set-up's delay is a point of: everything but the delay.
    pub fn series(&self) -> SetUp {
        SetUp {
            delay_ms: 0.0,
            delay_ticks: 0,
            ..self.clone()
        }
    }

    /// A legend's text: `proposed` or `proposed + tdpa`.
    pub fn controller_label(&self) -> String {
        match self.passivity.as_str() {
            "off" => self.controller.clone(),
            p => format!("{} + {p}", self.controller),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn specs(s: &[&str]) -> Vec<String> {
        s.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn the_default_grid_has_every_axis_of_the_study() {
        let g = Grid::default();
        // Mediation with the proposed controller only.
        assert_eq!(g.setups(1000).len(), (3 * 2 + 1) * 8 * 2 * 2);
        let mediated: Vec<_> = g
            .setups(1000)
            .into_iter()
            .filter(|s| s.passivity == MEDIATION)
            .collect();
        assert!(mediated.iter().all(|s| s.controller == "proposed"));
        assert!(
            mediated[0]
                .overrides()
                .contains(&"controller.mediation=\"model\"".to_string())
        );
    }

    #[test]
    fn a_grid_key_replaces_its_axis() {
        let g = Grid::from_specs(&specs(&[
            "controller=proposed,baseline",
            "delay_ms=2.5,0",
            "loss=0,5%",
            "environment=own,wall-20000,5000",
        ]))
        .unwrap();
        assert_eq!(g.controller, ["proposed", "baseline"]);
        assert_eq!(g.delay_ms, [0.0, 2.5]);
        assert_eq!(g.loss, [0.0, 0.05]);
        assert_eq!(
            g.environment,
            [
                Environment::Own,
                Environment::Wall(20_000.0),
                Environment::Wall(5000.0)
            ]
        );
        assert_eq!(g.passivity, ["off", "tdpa", "model"]);
        let setups = g.setups(500);
        assert_eq!(setups.len(), (2 * 2 + 1) * 2 * 2 * 3);
        // Delay innermost, ms to ticks at 500 µs.
        assert_eq!((setups[1].delay_ms, setups[1].delay_ticks), (2.5, 5));
    }

    #[test]
    fn bad_keys_and_values_name_the_key() {
        for (spec, key, phrase) in [
            ("delay=0,5", "delay", "unknown grid key"),
            ("delay_ms=0,-5", "delay_ms", "≥ 0"),
            ("delay_ms=0,five", "delay_ms", "not a number"),
            ("loss=0,1.5", "loss", "within [0, 1]"),
            ("burst_ticks=0", "burst_ticks", "≥ 1"),
            ("stiffness=own,soft", "stiffness", "wall stiffness"),
            ("controller=Proposed", "controller", "unknown variant"),
            ("passivity=off,wave", "passivity", "unknown variant"),
            ("delay_ms=0,5,5", "delay_ms", "twice"),
            ("jitter_ms=", "jitter_ms", "empty"),
        ] {
            let e = Grid::from_specs(&specs(&[spec])).unwrap_err();
            assert_eq!(e.key.as_deref(), Some(key), "{spec}: {e}");
            assert!(e.to_string().contains(phrase), "{spec}: {e}");
            assert!(e.to_string().starts_with("--grid: key `"), "{e}");
        }
        let e = Grid::from_specs(&specs(&["stiffness=own", "environment=own"])).unwrap_err();
        assert!(e.reason.contains("twice"), "{e}");
    }

    #[test]
    fn delays_are_checked_against_the_scenario() {
        let paper = Scenario::paper();
        let g = Grid::from_specs(&specs(&["delay_ms=0,0.2"])).unwrap();
        let e = g.check(&paper).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("delay_ms"));
        let g = Grid::from_specs(&specs(&["delay_ms=15000", "jitter_ms=6000"])).unwrap();
        assert!(g.check(&paper).unwrap_err().reason.contains("exceed"));
        assert!(Grid::default().check(&paper).is_ok());
    }

    #[test]
    fn a_set_up_is_the_faults_and_keys_of_the_command_line() {
        let s = SetUp {
            controller: "proposed".into(),
            passivity: "off".into(),
            environment: Environment::Wall(10_000.0),
            loss: 0.05,
            burst_ticks: 1,
            delay_ms: 25.0,
            delay_ticks: 25,
            jitter_ms: 0.0,
            jitter_ticks: 0,
        };
        let o = s.overrides();
        assert!(
            o.contains(&"fault+={kind=\"delay\",channel=\"master/to-slave\",ticks=25}".to_string())
        );
        assert!(o.contains(
            &"fault+={kind=\"drop\",channel=\"slave/to-master\",probability=0.05}".to_string()
        ));
        let scenario = Scenario::parse(
            teleop_scenario::PAPER_FIG4,
            "paper",
            std::path::Path::new("."),
            &o,
        )
        .unwrap();
        assert_eq!(scenario.faults.len(), 4);
        assert_eq!(
            scenario.environment,
            ContactModel::Wall {
                normal: teleop_model::xyz::Xyz::planar(1.0, 0.0),
                offset: None,
                stiffness: 10_000.0,
                damping: 50.0
            }
        );
    }
}
