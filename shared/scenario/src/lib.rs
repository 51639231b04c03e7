//! The scenario of docs/runtime.md §7: everything a run needs, as read from a TOML file.
//!
//! Every key has the paper's value as default, so an empty file is the paper's Fig. 4 set-up.
//! `load` parses and applies `--set` overrides, `validate` refuses impossible values; a
//! `Scenario` that exists has passed both.

mod forces;
mod load;
mod robots;
pub mod topology;
mod validate;

pub use forces::parse_force_csv;
pub use load::{PAPER_FIG4, ScenarioError, parse_value};
pub use robots::{TaskConfig, TaskKindConfig, with_payload};
pub use teleop_model::gains::{
    ControllerConfig, ControllerKind, InertiaMode, Mediation, Passivity, PerParameter,
};
pub use teleop_model::mediation::MediationConfig;
pub use teleop_model::safety::SafetyConfig;
pub use topology::{Channel, Process};
pub use validate::MAX_DELAY_TICKS;

use std::path::PathBuf;

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use teleop_model::arm::ArmModel;
use teleop_model::body::ArmSetup;
use teleop_model::chain::Chain;
use teleop_model::contact::ContactModel;
use teleop_model::controller::Side;
use teleop_model::link::{Effect, Impairment, Link};
use teleop_model::operator::{ForceProfile, Hand};
use teleop_model::robot::RobotSetup;
use teleop_model::signals::Validate;

/// A complete, validated scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Timing of the run.
    #[serde(default)]
    pub run: RunConfig,
    /// The master arm's true parameters and start.
    #[serde(default)]
    pub master: ArmConfig,
    /// The slave arm's true parameters and start.
    #[serde(default)]
    pub slave: ArmConfig,
    /// Controller kind and gains (docs/model.md §§4–5).
    #[serde(default)]
    pub controller: ControllerConfig,
    /// The task of URDF arms and their controllers' own constants (docs/model.md §9); absent
    /// for the planar arm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task: Option<TaskConfig>,
    /// The human operator.
    #[serde(default)]
    pub operator: OperatorConfig,
    /// The contact model.
    #[serde(default)]
    pub environment: ContactModel,
    /// Safety guard and watchdog.
    #[serde(default)]
    pub safety: SafetyConfig,
    /// The contact estimator and renderer of `controller.mediation = "model"`.
    #[serde(default)]
    pub mediation: MediationConfig,
    /// What the supervisor does when a process fails.
    #[serde(default)]
    pub supervisor: SupervisorConfig,
    /// Injected faults, `[[fault]]` entries.
    #[serde(default, rename = "fault", skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<Fault>,
}

/// How ticks are paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// As fast as the data dependencies allow.
    Lockstep,
    /// Absolute 1/T deadlines from a shared `t0`.
    #[default]
    Realtime,
}

/// `[run]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// Simulated length of the run, s.
    pub duration_s: f64,
    /// Tick period `T`, µs.
    pub period_us: u64,
    /// Pacing of `teleop run`.
    pub mode: Mode,
    /// RK4 steps per tick.
    pub substeps: u32,
    /// Seed of every random choice (drops).
    pub seed: u64,
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            duration_s: 20.0,
            period_us: 1000,
            mode: Mode::Realtime,
            substeps: 4,
            seed: 1,
        }
    }
}

impl RunConfig {
    /// `T`, s.
    pub fn period_s(&self) -> f64 {
        self.period_us as f64 / 1e6
    }

    /// `N = round(duration_s · 1e6 / period_us)` (docs/model.md §3).
    pub fn ticks(&self) -> u64 {
        (self.duration_s * 1e6 / self.period_us as f64).round() as u64
    }
}

/// `[master]` and `[slave]`: one arm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmConfig {
    /// Mass at the elbow, kg.
    pub m1: f64,
    /// Mass at the tip, kg.
    pub m2: f64,
    /// Link 1 length, m.
    pub l1: f64,
    /// Link 2 length, m.
    pub l2: f64,
    /// Start joint angles, degrees.
    pub q0_deg: [f64; 2],
    /// A URDF of the arm, relative to the scenario file: the robot is that serial chain rather
    /// than the planar arm above (whose keys it then ignores). Needs `tip`, `q0` and `[task]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub urdf: Option<PathBuf>,
    /// The URDF's link whose frame is the tip (the task's point).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tip: Option<String>,
    /// `q(0)` of a URDF arm, rad (m for a prismatic joint), one per joint root to tip.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q0: Option<Vec<f64>>,
    /// A point mass a URDF arm carries at its tip, kg: part of its true dynamics (a tool the
    /// slave holds), not of its URDF.
    #[serde(skip_serializing_if = "is_zero")]
    pub payload_kg: f64,
    /// What moves the arm: the built-in simulation, or a driver process (docs/drivers.md).
    #[serde(skip_serializing_if = "PlantKind::is_simulated")]
    pub plant: PlantKind,
    /// The driver of an external plant: how to start it, how long it may be silent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub driver: Option<DriverConfig>,
    /// The chain `urdf` and `tip` describe, read once when the scenario is loaded.
    #[serde(skip)]
    pub chain: Option<Chain>,
    /// The URDF's root link, whose frame is the chain's root frame (a viewer's name for it).
    #[serde(skip)]
    pub root_link: Option<String>,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl Default for ArmConfig {
    fn default() -> Self {
        let ArmModel { m1, m2, l1, l2 } = ArmModel::PAPER;
        ArmConfig {
            m1,
            m2,
            l1,
            l2,
            q0_deg: [30.0, 135.0],
            urdf: None,
            tip: None,
            q0: None,
            payload_kg: 0.0,
            plant: PlantKind::Simulated,
            driver: None,
            chain: None,
            root_link: None,
        }
    }
}

/// `[master] plant` and `[slave] plant`: what moves a URDF arm.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlantKind {
    /// The built-in rigid-body simulation of the URDF.
    #[default]
    Simulated,
    /// A driver process: a device, or a simulator of its own (`driver`).
    External,
}

impl PlantKind {
    fn is_simulated(&self) -> bool {
        *self == PlantKind::Simulated
    }
}

/// `[master.driver]` and `[slave.driver]`: the process that moves an external plant
/// (docs/drivers.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriverConfig {
    /// The driver's program and its arguments. `teleop` as the program is this build's own
    /// executable (`teleop driver`, the built-in simulation of the arm as a driver).
    pub command: Vec<String>,
    /// Ticks without a readable state after which the robot goes to its safe state.
    #[serde(default = "default_driver_watchdog")]
    pub watchdog_ticks: u64,
    /// How long the driver has from its start to its ready word, s: a device's SDK may take a
    /// while to reach its arm, but a driver that never answers must not hold the run forever.
    #[serde(default = "default_driver_ready_within")]
    pub ready_within_s: f64,
}

fn default_driver_watchdog() -> u64 {
    20
}

fn default_driver_ready_within() -> f64 {
    20.0
}

impl ArmConfig {
    /// The arm's true model.
    pub fn model(&self) -> ArmModel {
        ArmModel {
            m1: self.m1,
            m2: self.m2,
            l1: self.l1,
            l2: self.l2,
        }
    }

    /// Where its tip starts: the planar arm's forward kinematics, or its chain's at `q0` (a
    /// payload does not move it).
    pub fn start(&self) -> teleop_model::signals::TaskVector {
        match (&self.chain, &self.q0) {
            (Some(chain), Some(q0)) => {
                let mut data = teleop_model::chain::ChainData::new(chain);
                teleop_model::body::position(chain.forward_kinematics(&mut data, q0))
            }
            _ => teleop_model::signals::from_planar(&self.model().forward_kinematics(&self.q0())),
        }
    }

    /// The estimates' truths, as a trace holds them: the planar arm's `θ`, or each body's true
    /// mass (its URDF's, a payload on the last).
    pub fn true_estimates(&self) -> Vec<f64> {
        match &self.chain {
            Some(chain) => robots::with_payload(chain, self.payload_kg)
                .parameters()
                .chunks_exact(10)
                .map(|body| body[0])
                .collect(),
            None => self.model().theta().as_slice().to_vec(),
        }
    }

    /// `q(0)` in radians.
    pub fn q0(&self) -> Vector2<f64> {
        Vector2::new(self.q0_deg[0].to_radians(), self.q0_deg[1].to_radians())
    }
}

/// `[operator]`: the hand's impedance and the intended force.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OperatorConfig {
    /// `M_h`, kg.
    pub mass: f64,
    /// `B_h`, N·s/m.
    pub damping: f64,
    /// `K_h`, N/m.
    pub stiffness: f64,
    /// `f*(t)`.
    pub force: ForceProfile,
    /// `K_hr`, N·m/rad: how the hand holds the handle's orientation (a URDF arm's pose task).
    #[serde(skip_serializing_if = "is_zero")]
    pub rotational_stiffness: f64,
    /// `B_hr`, N·m·s/rad.
    #[serde(skip_serializing_if = "is_zero")]
    pub rotational_damping: f64,
}

impl Default for OperatorConfig {
    fn default() -> Self {
        OperatorConfig {
            mass: 1.0,
            damping: 20.0,
            stiffness: 200.0,
            force: ForceProfile::default(),
            rotational_stiffness: 0.0,
            rotational_damping: 0.0,
        }
    }
}

impl OperatorConfig {
    /// The hand's impedance.
    pub fn hand(&self) -> Hand {
        Hand {
            mass: self.mass,
            damping: self.damping,
            stiffness: self.stiffness,
            rotational_stiffness: self.rotational_stiffness,
            rotational_damping: self.rotational_damping,
        }
    }
}

/// What the supervisor does when a process dies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    /// Stop the whole run.
    #[default]
    Never,
    /// Restart the process, at most `max_restarts` times within `restart_window_s`.
    OnFailure,
}

/// `[supervisor]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorConfig {
    /// Restart policy.
    pub restart: RestartPolicy,
    /// Restarts allowed within the window.
    pub max_restarts: u32,
    /// The window, s.
    pub restart_window_s: f64,
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        SupervisorConfig {
            restart: RestartPolicy::Never,
            max_restarts: 3,
            restart_window_s: 10.0,
        }
    }
}

/// What a `[[fault]]` does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultKind {
    /// SIGKILL a process.
    Kill,
    /// SIGSTOP a process for `duration_s`, then SIGCONT.
    Stop,
    /// The process aborts itself.
    Crash,
    /// Delay a channel by `ticks`.
    Delay,
    /// Drop samples of a channel with `probability`.
    Drop,
    /// Replace a channel's values with `value`.
    Corrupt,
}

impl FaultKind {
    /// Whether the fault acts on a channel (else on a process).
    pub fn is_channel_fault(self) -> bool {
        matches!(
            self,
            FaultKind::Delay | FaultKind::Drop | FaultKind::Corrupt
        )
    }
}

/// The value a `corrupt` fault writes into every float of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CorruptValue {
    /// NaN.
    Nan,
    /// +∞ (and −∞ on odd fields).
    Inf,
    /// 1e300.
    Huge,
}

/// `"nan"`, `"inf"`, `"huge"`, or the same as TOML floats (`nan`, `inf`): a `--set value=nan`
/// reaches here as a float, and means the same as the word.
impl<'de> Deserialize<'de> for CorruptValue {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl serde::de::Visitor<'_> for Visitor {
            type Value = CorruptValue;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("\"nan\", \"inf\" or \"huge\"")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<CorruptValue, E> {
                match v {
                    "nan" => Ok(CorruptValue::Nan),
                    "inf" => Ok(CorruptValue::Inf),
                    "huge" => Ok(CorruptValue::Huge),
                    _ => Err(E::invalid_value(serde::de::Unexpected::Str(v), &self)),
                }
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<CorruptValue, E> {
                match v {
                    v if v.is_nan() => Ok(CorruptValue::Nan),
                    v if v.is_infinite() => Ok(CorruptValue::Inf),
                    _ => Err(E::invalid_value(serde::de::Unexpected::Float(v), &self)),
                }
            }
        }
        deserializer.deserialize_any(Visitor)
    }
}

/// One `[[fault]]` entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fault {
    /// What the fault does.
    pub kind: FaultKind,
    /// Target of `kill`, `stop`, `crash`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub process: Option<Process>,
    /// Target of `delay`, `drop`, `corrupt`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub channel: Option<Channel>,
    /// Simulated time at which it starts, s.
    #[serde(default)]
    pub at_s: f64,
    /// How long it lasts, s (omitted: to the end).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub duration_s: Option<f64>,
    /// Delay in ticks.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ticks: Option<u32>,
    /// Delay jitter: each sample is late by a further `0..=jitter_ticks` ticks (seeded draw).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub jitter_ticks: Option<u32>,
    /// Drop probability.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub probability: Option<f64>,
    /// Drop burst length: a loss takes this many consecutive samples (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub burst_ticks: Option<u32>,
    /// Corruption value.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<CorruptValue>,
}

impl CorruptValue {
    /// The float it writes.
    pub fn value(self) -> f64 {
        match self {
            CorruptValue::Nan => f64::NAN,
            CorruptValue::Inf => f64::INFINITY,
            CorruptValue::Huge => 1e300,
        }
    }
}

impl Fault {
    /// What the fault does to its channel's samples (`None` for a process fault).
    pub fn effect(&self) -> Option<Effect> {
        Some(match self.kind {
            FaultKind::Delay => Effect::Delay {
                ticks: u64::from(self.ticks.unwrap_or(0)),
                jitter: u64::from(self.jitter_ticks.unwrap_or(0)),
            },
            FaultKind::Drop => Effect::Drop {
                probability: self.probability.unwrap_or(0.0),
                burst: u64::from(self.burst_ticks.unwrap_or(1)),
            },
            FaultKind::Corrupt => Effect::Corrupt(self.value.unwrap_or(CorruptValue::Nan).value()),
            FaultKind::Kill | FaultKind::Stop | FaultKind::Crash => return None,
        })
    }

    /// The fault's tick window `[start, end)` for a tick period `period_s`.
    pub fn tick_window(&self, period_s: f64) -> (u64, u64) {
        let start = (self.at_s / period_s).round() as u64;
        let end = match self.duration_s {
            Some(d) => ((self.at_s + d) / period_s).round() as u64,
            None => u64::MAX,
        };
        (start, end)
    }
}

impl Scenario {
    /// The arm of the robot on `side`, as it is built: the planar arm, or the chain of its URDF
    /// (with its payload) under `[task]`'s controller (`robots.rs`).
    pub fn arm_setup(&self, side: Side) -> ArmSetup {
        let arm = self.arm(side);
        match robots::chain_setup(arm, self.task.as_ref(), &self.controller) {
            Some(chain) => ArmSetup::Chain(Box::new(chain)),
            None => ArmSetup::Planar {
                model: arm.model(),
                q0: arm.q0(),
            },
        }
    }

    /// The side whose arm is a URDF's (`"master"`, or `"slave"` if only it is), or `None` for
    /// the planar arm: what the commands that carry two coordinates refuse.
    pub fn urdf_side(&self) -> Option<&'static str> {
        [("master", &self.master), ("slave", &self.slave)]
            .into_iter()
            .find(|(_, arm)| arm.urdf.is_some())
            .map(|(side, _)| side)
    }

    /// This scenario with every arm moved by the built-in simulation: the in-process
    /// reference of a run whose plants are external.
    pub fn with_built_in_plants(&self) -> Scenario {
        let mut s = self.clone();
        for arm in [&mut s.master, &mut s.slave] {
            arm.plant = PlantKind::Simulated;
            arm.driver = None;
        }
        s
    }

    /// The driver of robot `robot`'s arm, if its plant is external (`None` also for a process
    /// that is no robot).
    pub fn driver_of(&self, robot: Process) -> Option<&DriverConfig> {
        let arm = match robot {
            Process::Master => &self.master,
            Process::Slave => &self.slave,
            _ => return None,
        };
        match arm.plant {
            PlantKind::External => arm.driver.as_ref(),
            PlantKind::Simulated => None,
        }
    }

    /// The arm on `side`'s configuration.
    pub fn arm(&self, side: Side) -> &ArmConfig {
        match side {
            Side::Master => &self.master,
            Side::Slave => &self.slave,
        }
    }

    /// The constant facts of the robot on `side`.
    pub fn robot_setup(&self, side: Side) -> RobotSetup {
        let partner = match side {
            Side::Master => Side::Slave,
            Side::Slave => Side::Master,
        };
        RobotSetup {
            side,
            arm: self.arm_setup(side),
            partner_start: self.arm(partner).start(),
            period_s: self.run.period_s(),
            substeps: self.run.substeps,
            controller: self.controller.clone(),
            safety: self.safety.clone(),
            mediation: self.mediation,
            partner_delay_ticks: self.delay_bound_ticks(match side {
                Side::Master => Channel::SlaveToMaster,
                Side::Slave => Channel::MasterToSlave,
            }),
        }
    }

    /// The bound of the delay on `channel`, ticks: the sum of `ticks + jitter_ticks` over its
    /// `delay` faults. Overlapping windows add up, so the sum bounds every tick's delay; samples
    /// held through drops are not counted.
    pub fn delay_bound_ticks(&self, channel: Channel) -> u64 {
        self.delay_faults(channel)
            .map(|(_, f)| u64::from(f.ticks.unwrap_or(0)) + u64::from(f.jitter_ticks.unwrap_or(0)))
            .sum()
    }

    /// The `delay` faults on `channel`, with their index in `faults`.
    pub fn delay_faults(&self, channel: Channel) -> impl Iterator<Item = (usize, &Fault)> {
        self.faults
            .iter()
            .enumerate()
            .filter(move |(_, f)| f.kind == FaultKind::Delay && f.channel == Some(channel))
    }

    /// What the consumer of `channel` receives under this scenario's faults: the same link in
    /// both drivers, so that their runs stay equal.
    pub fn link<T: Copy + Default + Validate>(&self, channel: Channel) -> Link<T> {
        let period_s = self.run.period_s();
        // A channel that travels beside another (`path`) shares its network: that one's delay
        // and loss. A `corrupt` fault stays on the channel it names.
        let path = channel.spec().path;
        let shared = |f: &Fault| matches!(f.kind, FaultKind::Delay | FaultKind::Drop);
        let impairments = self
            .faults
            .iter()
            .filter(|f| {
                f.channel == Some(channel)
                    || (path != channel && f.channel == Some(path) && shared(f))
            })
            .filter_map(|f| {
                let (start, end) = f.tick_window(period_s);
                Some(Impairment {
                    start,
                    end,
                    effect: f.effect()?,
                })
            })
            .collect();
        Link::new(impairments, channel.spec().stream, self.run.seed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn parse(text: &str, overrides: &[&str]) -> Result<Scenario, ScenarioError> {
        let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
        Scenario::parse(text, "t.toml", Path::new("."), &o)
    }

    #[test]
    fn a_channel_fault_reaches_its_channel_only() {
        let text = "[[fault]]\nkind = \"delay\"\nchannel = \"slave/to-master\"\nticks = 3\n";
        let s = parse(text, &[]).unwrap();
        let f = |k: u64| teleop_model::signals::TaskVector::x() * k as f64;
        let mut delayed: Link<teleop_model::signals::TaskVector> = s.link(Channel::SlaveToMaster);
        let mut other: Link<teleop_model::signals::TaskVector> = s.link(Channel::MasterToSlave);
        let got: Vec<_> = (0..6)
            .map(|k| delayed.deliver(k, f(k)).sample.map(|s| s[0]))
            .collect();
        assert_eq!(got, [Some(0.0), None, None, None, Some(1.0), Some(2.0)]);
        assert!((0..50).all(|k| other.deliver(k, f(k)).sample == Some(f(k))));
    }

    #[test]
    fn an_empty_file_is_the_paper() {
        assert_eq!(parse("", &[]).unwrap(), Scenario::paper());
    }

    #[test]
    fn the_resolved_scenario_reads_back_identically() {
        let s = parse(
            "",
            &[
                "controller.kind=baseline",
                "fault=[{kind=\"delay\",channel=\"slave/to-master\",ticks=5}]",
            ],
        )
        .unwrap();
        assert_eq!(parse(&s.to_toml(), &[]).unwrap(), s);
    }

    #[test]
    fn overrides_reach_nested_keys_and_array_entries() {
        let text = "[[fault]]\nkind = \"drop\"\nchannel = \"master/to-slave\"\nprobability = 0.1\n";
        let s = parse(
            text,
            &[
                "slave.m2=6",
                "fault.0.probability=0.3",
                "controller.theta0=[1.0,1.0,1.0]",
            ],
        )
        .unwrap();
        assert_eq!(s.slave.m2, 6.0);
        assert_eq!(s.faults[0].probability, Some(0.3));
        assert_eq!(s.controller.theta0, [1.0; 3]);
    }

    #[test]
    fn a_corrupt_value_may_be_the_word_or_the_float() {
        let text = "[[fault]]\nkind = \"corrupt\"\nchannel = \"slave/tool\"\nvalue = \"huge\"\n";
        for (set, want) in [
            ("fault.0.value=nan", CorruptValue::Nan),
            ("fault.0.value=inf", CorruptValue::Inf),
        ] {
            assert_eq!(
                parse(text, &[set]).unwrap().faults[0].value,
                Some(want),
                "{set}"
            );
        }
        assert_eq!(
            parse(text, &[]).unwrap().faults[0].value,
            Some(CorruptValue::Huge)
        );
        let e = parse(text, &["fault.0.value=zero"]).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("fault[0].value"), "{e}");
        assert!(e.reason.contains("\"nan\", \"inf\" or \"huge\""), "{e}");
    }

    /// `kind = "pd"` with gains `K`, `B` and delay faults given as (channel, ticks, jitter).
    fn pd(kp: f64, damping: f64, delays: &[(&str, u32, u32)], period_us: u64) -> String {
        let mut text = format!(
            "[run]\nperiod_us = {period_us}\n[controller]\nkind = \"pd\"\npd_kp = {kp:?}\npd_damping = {damping:?}\n"
        );
        for (channel, ticks, jitter) in delays {
            text += &format!(
                "[[fault]]\nkind = \"delay\"\nchannel = \"{channel}\"\nticks = {ticks}\njitter_ticks = {jitter}\n"
            );
        }
        text
    }

    #[test]
    fn the_delay_bound_sums_ticks_and_jitter_of_a_channels_delay_faults() {
        let mut text = pd(
            400.0,
            1000.0,
            &[
                (Channel::MasterToSlave.name(), 200, 50),
                (Channel::SlaveToMaster.name(), 7, 0),
                (Channel::MasterToSlave.name(), 30, 0),
            ],
            1000,
        );
        // Another kind on the channel and a delay elsewhere do not count.
        text += "[[fault]]\nkind = \"drop\"\nchannel = \"master/to-slave\"\nprobability = 0.1\n";
        text += "[[fault]]\nkind = \"delay\"\nchannel = \"slave/tool\"\nticks = 90\n";
        let s = parse(&text, &[]).unwrap();
        assert_eq!(s.delay_bound_ticks(Channel::MasterToSlave), 280);
        assert_eq!(s.delay_bound_ticks(Channel::SlaveToMaster), 7);
        assert_eq!(s.delay_bound_ticks(Channel::SlaveTool), 90);
        assert_eq!(s.delay_bound_ticks(Channel::EnvironmentForce), 0);
    }

    #[test]
    fn pd_is_refused_beyond_its_damping_condition_naming_the_keys() {
        // K = 400 N/m, *T_m = 300 ms, *T_s = 200 ms: B must exceed 400 · 0.5 / 2 = 100 N·s/m.
        let delays = [
            (Channel::MasterToSlave.name(), 250, 50),
            (Channel::SlaveToMaster.name(), 200, 0),
        ];
        let e = parse(&pd(400.0, 100.0, &delays, 1000), &[]).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("controller.pd_damping"), "{e}");
        for part in [
            "controller.pd_kp",
            "4 · 100² = 40000",
            "(0.3 s + 0.2 s)² · 400² = 40000",
            "*T_m = 300 ticks (master/to-slave: fault[0] ticks = 250 + jitter_ticks = 50)",
            "*T_s = 200 ticks (slave/to-master: fault[1] ticks = 200)",
            "pd_damping > 100 N·s/m or pd_kp < 400 N/m",
        ] {
            assert!(e.reason.contains(part), "{part:?} missing from: {e}");
        }
        assert!(parse(&pd(400.0, 100.001, &delays, 1000), &[]).is_ok());
        // The same faults at twice the period double the bound: B must exceed 200.
        assert!(parse(&pd(400.0, 199.999, &delays, 2000), &[]).is_err());
        assert!(parse(&pd(400.0, 200.001, &delays, 2000), &[]).is_ok());
        // The other controllers do not depend on the condition.
        let other = parse(
            &pd(400.0, 100.0, &delays, 1000),
            &["controller.kind=proposed"],
        );
        assert!(other.is_ok(), "{other:?}");
    }

    #[test]
    fn the_default_pd_gains_admit_a_second_of_delay_each_way() {
        let delays = [
            (Channel::MasterToSlave.name(), 1000, 0),
            (Channel::SlaveToMaster.name(), 900, 100),
        ];
        let text = pd(
            ControllerConfig::default().pd_kp,
            ControllerConfig::default().pd_damping,
            &delays,
            1000,
        );
        assert!(parse(&text, &[]).is_ok());
        assert!(parse("", &["controller.kind=pd"]).is_ok());
        let e = parse("", &["controller.kind=pd", "controller.pd_kp=0"]).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("controller.pd_kp"), "{e}");
    }

    #[test]
    fn a_passivity_reserve_must_be_finite_and_not_negative() {
        assert!(parse("", &["controller.passivity_reserve_j=0"]).is_ok());
        for bad in ["-0.1", "inf", "nan"] {
            let e = parse("", &[&format!("controller.passivity_reserve_j={bad}")]).unwrap_err();
            assert_eq!(
                e.key.as_deref(),
                Some("controller.passivity_reserve_j"),
                "{e}"
            );
        }
    }

    #[test]
    fn mediation_settings_out_of_range_are_refused_by_key() {
        assert!(parse("", &["controller.mediation=\"model\""]).is_ok());
        for (set, key) in [
            ("controller.mediation=\"oracle\"", "controller.mediation"),
            ("mediation.forgetting=0", "mediation.forgetting"),
            ("mediation.forgetting=1.5", "mediation.forgetting"),
            ("mediation.forgetting=nan", "mediation.forgetting"),
            (
                "mediation.confidence_threshold=-0.1",
                "mediation.confidence_threshold",
            ),
            (
                "mediation.confidence_threshold=1.01",
                "mediation.confidence_threshold",
            ),
            (
                "mediation.switching_reserve_j=-1",
                "mediation.switching_reserve_j",
            ),
            (
                "mediation.switching_reserve_j=inf",
                "mediation.switching_reserve_j",
            ),
        ] {
            let e = parse("", &[set]).unwrap_err();
            assert_eq!(e.key.as_deref(), Some(key), "{set}: {e}");
        }
        assert!(parse("", &["mediation.forgetting=1"]).is_ok());
        // Mediation renders through the proposed law and takes the passivity layer's place.
        for other in ["controller.kind=\"pd\"", "controller.passivity=\"tdpa\""] {
            let e = parse("", &["controller.mediation=\"model\"", other]).unwrap_err();
            assert_eq!(
                e.key.as_deref(),
                Some("controller.mediation"),
                "{other}: {e}"
            );
        }
    }

    #[test]
    fn delays_and_bursts_are_bounded_by_the_run_and_the_link_buffer() {
        let fault = |rest: &str| format!("fault=[{{channel=\"master/to-slave\",{rest}}}]");
        let refused = |rest: &str, set: &[&str]| {
            let mut o = vec![fault(rest)];
            o.extend(set.iter().map(|s| s.to_string()));
            let o: Vec<&str> = o.iter().map(String::as_str).collect();
            let e = parse("", &o).unwrap_err();
            (e.key.clone().unwrap_or_default(), e.reason)
        };
        // The paper's run is 20 000 ticks.
        assert!(parse("", &[&fault("kind=\"delay\",ticks=19990,jitter_ticks=10")]).is_ok());
        let (key, reason) = refused("kind=\"delay\",ticks=19990,jitter_ticks=11", &[]);
        assert_eq!(key, "fault[0].jitter_ticks");
        assert!(reason.contains("20001 ticks"), "{reason}");
        let (key, reason) = refused("kind=\"delay\",ticks=600001", &["run.duration_s=1000"]);
        assert_eq!(key, "fault[0].ticks");
        assert!(reason.contains("600000"), "{reason}");
        let (key, _) = refused("kind=\"delay\",ticks=2.5", &[]);
        assert_eq!(key, "fault[0].ticks");
        let (key, _) = refused("kind=\"drop\",probability=0.1,burst_ticks=0", &[]);
        assert_eq!(key, "fault[0].burst_ticks");
        let (key, _) = refused("kind=\"drop\",probability=0.1,jitter_ticks=2", &[]);
        assert_eq!(key, "fault[0].jitter_ticks");
    }

    /// The values that once crashed or aborted the runtime (an allocation of the whole run, a
    /// delay ring of 4e9 samples) are refused before anything runs, naming the key.
    #[test]
    fn lengths_periods_and_counts_are_bounded_by_the_physics_and_the_machine() {
        for (set, key, phrase) in [
            ("run.duration_s=1e300", "run.duration_s", "at most 24 h"),
            ("run.duration_s=86401", "run.duration_s", "at most 24 h"),
            ("run.period_us=1", "run.period_us", "at least 50 µs"),
            ("run.period_us=49", "run.period_us", "at least 50 µs"),
            (
                "supervisor.max_restarts=4000000000",
                "supervisor.max_restarts",
                "at most 1000",
            ),
            (
                "supervisor.restart_window_s=1e9",
                "supervisor.restart_window_s",
                "at most",
            ),
        ] {
            let e = parse("", &[set]).unwrap_err();
            assert_eq!(e.key.as_deref(), Some(key), "{set}: {e}");
            assert!(e.reason.contains(phrase), "{set}: {e}");
        }
        let huge = "fault=[{kind=\"delay\",channel=\"master/to-slave\",ticks=4000000000}]";
        let e = parse("", &[huge]).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("fault[0].ticks"), "{e}");
        assert!(parse("", &["run.duration_s=86400", "run.period_us=50"]).is_ok());
    }

    #[test]
    fn overlapping_delays_on_one_channel_are_bounded_by_their_sum() {
        let one = "{kind=\"delay\",channel=\"slave/to-master\",ticks=12000}";
        let e = parse("", &[&format!("fault=[{one},{one}]")]).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("fault[1].ticks"), "{e}");
        let other = "{kind=\"delay\",channel=\"master/to-slave\",ticks=12000}";
        assert!(parse("", &[&format!("fault=[{one},{other}]")]).is_ok());
    }

    #[test]
    fn errors_name_file_key_and_reason() {
        let e = parse("[master]\nm1 = -2.0\n", &[]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.toml: key `master.m1`: must be positive (got -2)"
        );
        let e = parse("[slave]\nmass = 3.0\n", &[]).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("slave.mass"));
        assert!(e.reason.contains("unknown field `mass`"), "{e}");
        let e = parse("", &["run.period_us=0"]).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("run.period_us"));
    }
}
