//! Robots from their URDFs (docs/model.md §9, docs/scenarios.md): `[master]` and `[slave]` name a
//! file, a tip link and `q0`, `[task]` the task both share and the chain controllers' own
//! constants. Loading reads each URDF once and refuses, naming the file, the key and the
//! reason, whatever would stop a run later.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{ArmConfig, PlantKind, ScenarioError};
use teleop_model::body::{ChainSetup, PlantSource};
use teleop_model::chain::{Chain, Inertia, Joint};
use teleop_model::gains::ControllerConfig;
use teleop_model::signals::MAX_JOINTS;
use teleop_model::task::{
    ChainControllerConfig, ParameterBounds, Posture, TaskGains, TaskKind, rates_per_kind,
};

/// Which of the tip's coordinates the task couples (`task.kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TaskKindConfig {
    /// x and y of the root frame (m = 2).
    Planar,
    /// The tip's position (m = 3); a redundant arm's posture holds the rest.
    Translation,
    /// Position and orientation (m = 6).
    Pose,
}

impl From<TaskKindConfig> for TaskKind {
    fn from(k: TaskKindConfig) -> TaskKind {
        match k {
            TaskKindConfig::Planar => TaskKind::Planar,
            TaskKindConfig::Translation => TaskKind::Translation,
            TaskKindConfig::Pose => TaskKind::Pose,
        }
    }
}

/// `[task]`: what both URDF arms' controllers share beyond `[controller]`'s scalar gains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskConfig {
    /// The task's coordinates.
    pub kind: TaskKindConfig,
    /// `ℓ`, m: how many metres a radian of orientation error counts as (docs/model.md §9.3).
    #[serde(default = "default_orientation_length")]
    pub orientation_length: f64,
    /// The null-space posture's `K_0p`, 1/s² (it holds `q0`).
    #[serde(default = "default_posture_kp")]
    pub posture_kp: f64,
    /// The null-space posture's `K_0v`, 1/s.
    #[serde(default = "default_posture_kv")]
    pub posture_kv: f64,
    /// `π̂(0)` as this multiple of each arm's true parameters (its URDF's and its payload's).
    #[serde(default = "default_estimate_scale")]
    pub estimate_scale: f64,
    /// The projection's box: each parameter within this multiple of its kind's largest `π̂(0)`.
    #[serde(default = "default_bounds_relative")]
    pub bounds_relative: f64,
    /// The box's floor for masses and diagonal inertias, as a fraction of `π̂(0)`'s.
    #[serde(default = "default_bounds_floor")]
    pub bounds_floor: f64,
    /// Adaptation rates for a body's mass, first moments and rotational inertias.
    #[serde(default = "default_rates")]
    pub rates: [f64; 3],
}

fn default_orientation_length() -> f64 {
    0.1
}
fn default_posture_kp() -> f64 {
    400.0
}
fn default_posture_kv() -> f64 {
    40.0
}
fn default_estimate_scale() -> f64 {
    0.5
}
fn default_bounds_relative() -> f64 {
    2.0
}
fn default_bounds_floor() -> f64 {
    0.2
}
fn default_rates() -> [f64; 3] {
    [1.0, 0.1, 0.01]
}

/// `chain` holding `mass` kg more at its tip (a point mass).
pub fn with_payload(chain: &Chain, mass: f64) -> Chain {
    if mass == 0.0 {
        return chain.clone();
    }
    let mut joints: Vec<Joint> = chain.joints().to_vec();
    let last = joints.last_mut().expect("a chain has a joint");
    let load = Inertia::new(mass, chain.tip().translation, nalgebra::Matrix3::zeros());
    last.inertia = last.inertia.add(&load);
    Chain::with_gravity(joints, *chain.tip(), chain.gravity()).expect("a payload of mass ≥ 0")
}

/// The chain robot `arm` describes, or `None` for the planar arm.
pub fn chain_setup(
    arm: &ArmConfig,
    task: Option<&TaskConfig>,
    controller: &ControllerConfig,
) -> Option<ChainSetup> {
    let (chain, task, q0) = (arm.chain.as_ref()?, task?, arm.q0.clone()?);
    let truth = with_payload(chain, arm.payload_kg);
    let estimates: Vec<f64> = truth
        .parameters()
        .iter()
        .map(|p| task.estimate_scale * p)
        .collect();
    let gains = TaskGains {
        orientation_length: task.orientation_length,
        ..TaskGains::from_config(controller)
    };
    let [mass, first, rotational] = task.rates;
    Some(ChainSetup {
        controller: ChainControllerConfig {
            task: task.kind.into(),
            gains,
            posture: Posture {
                q0: q0.clone(),
                kp: task.posture_kp,
                kv: task.posture_kv,
            },
            bounds: ParameterBounds::around(&estimates, task.bounds_relative, task.bounds_floor),
            rates: rates_per_kind(truth.dof(), mass, first, rotational),
            estimates,
        },
        chain: truth,
        q0,
        plant: match (arm.plant, &arm.driver) {
            (PlantKind::External, Some(driver)) => PlantSource::Driven {
                watchdog_ticks: driver.watchdog_ticks,
            },
            _ => PlantSource::Simulated,
        },
    })
}

/// Reads `[master]`'s and `[slave]`'s URDFs (paths relative to `base`, made absolute so that the
/// resolved scenario runs from anywhere) and checks them against `q0` and `[task]`.
pub fn resolve(
    origin: &str,
    base: &Path,
    arms: [(&str, &mut ArmConfig); 2],
    task: Option<&TaskConfig>,
) -> Result<(), ScenarioError> {
    let fail = |key: String, reason: String| ScenarioError::at(origin, key, reason);
    let mut tasks = [None, None];
    for (i, (side, arm)) in arms.into_iter().enumerate() {
        check_plant(side, arm).map_err(|(key, reason)| fail(key, reason))?;
        let Some(path) = &arm.urdf else {
            for (key, given) in [("tip", arm.tip.is_some()), ("q0", arm.q0.is_some())] {
                if given {
                    return Err(fail(
                        format!("{side}.{key}"),
                        format!("only for a URDF arm: set {side}.urdf too"),
                    ));
                }
            }
            continue;
        };
        let full: PathBuf = if path.is_absolute() {
            path.clone()
        } else {
            base.join(path)
        };
        let shown = full.display().to_string();
        let tip = arm.tip.as_deref().ok_or_else(|| {
            fail(
                format!("{side}.tip"),
                format!("{shown}: a URDF arm needs its tip link"),
            )
        })?;
        let teleop_urdf::Reading { chain, root, .. } = teleop_urdf::read_file(&full, tip)
            .map_err(|e| fail(format!("{side}.urdf"), format!("{shown}: {e}")))?;
        let n = chain.dof();
        if n > MAX_JOINTS {
            return Err(fail(
                format!("{side}.urdf"),
                format!("{shown}: {n} joints to {tip}; at most {MAX_JOINTS} are supported"),
            ));
        }
        let q0 = arm.q0.as_ref().ok_or_else(|| {
            fail(
                format!("{side}.q0"),
                format!("a URDF arm needs q(0): {n} values, rad"),
            )
        })?;
        if q0.len() != n {
            return Err(fail(
                format!("{side}.q0"),
                format!(
                    "{} values for the {n} joints of {shown} up to {tip}",
                    q0.len()
                ),
            ));
        }
        for (j, (joint, &q)) in chain.joints().iter().zip(q0).enumerate() {
            let l = joint.limits;
            if !(q.is_finite() && q >= l.lower && q <= l.upper) {
                return Err(fail(
                    format!("{side}.q0"),
                    format!(
                        "joint {} ({}) at {q} is outside its limits [{}, {}] in {shown}",
                        j + 1,
                        joint.name,
                        l.lower,
                        l.upper
                    ),
                ));
            }
        }
        if !(arm.payload_kg >= 0.0 && arm.payload_kg.is_finite()) {
            return Err(fail(
                format!("{side}.payload_kg"),
                format!("must be a mass ≥ 0 (got {})", arm.payload_kg),
            ));
        }
        let task = task.ok_or_else(|| {
            fail(
                "task.kind".into(),
                format!("{side} is a URDF arm: name its task (planar, translation or pose)"),
            )
        })?;
        let m = TaskKind::from(task.kind).dim();
        if m > n {
            return Err(fail(
                "task.kind".into(),
                format!("a {m}-D task needs at least {m} joints; {side} has {n}"),
            ));
        }
        tasks[i] = Some(m);
        arm.urdf = Some(std::path::absolute(&full).unwrap_or(full));
        arm.chain = Some(chain);
        arm.root_link = Some(root);
    }
    match tasks {
        [Some(_), Some(_)] => {}
        [None, None] if task.is_some() => {
            return Err(fail(
                "task".into(),
                "only for URDF arms: neither master nor slave names one".into(),
            ));
        }
        [None, None] => {}
        [m, s] => {
            let dim =
                |d: Option<usize>| d.map_or("the planar arm's 2-D".into(), |m| format!("a {m}-D"));
            return Err(fail(
                if m.is_none() {
                    "master.urdf"
                } else {
                    "slave.urdf"
                }
                .into(),
                format!(
                    "the master has {} task and the slave {}: both must name a URDF (or neither)",
                    dim(m),
                    dim(s)
                ),
            ));
        }
    }
    if let Some(t) = task {
        for (key, v) in [
            ("task.orientation_length", t.orientation_length),
            ("task.estimate_scale", t.estimate_scale),
            ("task.bounds_relative", t.bounds_relative),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(fail(
                    key.into(),
                    format!("must be a positive number (got {v})"),
                ));
            }
        }
        for (key, v) in [
            ("task.posture_kp", t.posture_kp),
            ("task.posture_kv", t.posture_kv),
            ("task.bounds_floor", t.bounds_floor),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(fail(key.into(), format!("must be a number ≥ 0 (got {v})")));
            }
        }
        if t.rates.iter().any(|r| !(r.is_finite() && *r >= 0.0)) {
            return Err(fail(
                "task.rates".into(),
                format!("must be three rates ≥ 0 (got {:?})", t.rates),
            ));
        }
    }
    Ok(())
}

/// `[side] plant` and `[side.driver]`: an external plant is a URDF arm's (the driver speaks its
/// joints) and names its driver's command; a driver without one is a mistake, not a default.
fn check_plant(side: &str, arm: &ArmConfig) -> Result<(), (String, String)> {
    match (arm.plant, &arm.driver) {
        (PlantKind::Simulated, None) => Ok(()),
        (PlantKind::Simulated, Some(_)) => Err((
            format!("{side}.driver"),
            format!("only for an external plant: set {side}.plant = \"external\" too"),
        )),
        (PlantKind::External, _) if arm.urdf.is_none() => Err((
            format!("{side}.plant"),
            format!("an external plant is a URDF arm's: set {side}.urdf too"),
        )),
        (PlantKind::External, None) => Err((
            format!("{side}.driver"),
            "an external plant needs its driver: `command = [...]` (docs/drivers.md)".into(),
        )),
        (PlantKind::External, Some(d)) if d.command.first().is_none_or(|p| p.is_empty()) => Err((
            format!("{side}.driver.command"),
            "must name the driver's program".into(),
        )),
        (PlantKind::External, Some(d)) if d.watchdog_ticks == 0 => Err((
            format!("{side}.driver.watchdog_ticks"),
            "must be at least 1 tick".into(),
        )),
        (PlantKind::External, Some(d))
            if !(d.ready_within_s > 0.0 && d.ready_within_s <= 3600.0) =>
        {
            Err((
                format!("{side}.driver.ready_within_s"),
                format!("must be a time in (0, 3600] s (got {})", d.ready_within_s),
            ))
        }
        (PlantKind::External, Some(_)) => Ok(()),
    }
}
