//! The run's topology, declared once: the four role processes and every channel between them
//! (docs/runtime.md §1) with its payload, producer, consumers, wake-up event and stable id. The
//! supervisor's services, each role's wiring, the recorder's subscriptions and the in-process
//! driver's links are all derived from `CHANNELS`; a channel's name is written only here.

use serde::{Deserialize, Serialize};

/// The four role processes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Process {
    /// The human force source.
    Operator,
    /// Master controller and plant.
    Master,
    /// Slave controller and plant.
    Slave,
    /// The contact model.
    Environment,
    /// The driver of the master's arm (docs/drivers.md): no role, but a process of the run when
    /// `[master] plant = "external"`; it publishes the arm's joints and takes its torques.
    MasterDriver,
    /// The driver of the slave's arm, as `MasterDriver` is the master's.
    SlaveDriver,
}

impl Process {
    /// All four, in launch order.
    pub const ALL: [Process; 4] = [
        Process::Operator,
        Process::Master,
        Process::Slave,
        Process::Environment,
    ];

    /// The drivers, master's first: a run has those whose robot's plant is external.
    pub const DRIVERS: [Process; 2] = [Process::MasterDriver, Process::SlaveDriver];

    /// The process name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Process::Operator => "operator",
            Process::Master => "master",
            Process::Slave => "slave",
            Process::Environment => "environment",
            Process::MasterDriver => "master-driver",
            Process::SlaveDriver => "slave-driver",
        }
    }

    /// Its position in `ALL`: the order of every per-role table. A driver's (4, 5) lies past
    /// those tables: ask `is_role` first.
    pub fn index(self) -> usize {
        self as usize
    }

    /// Whether this is one of the four roles (not a driver).
    pub fn is_role(self) -> bool {
        self.index() < Process::ALL.len()
    }

    /// Master 0, slave 1: the order of every per-robot table; `None` for the reactive roles
    /// and the drivers.
    pub fn robot_index(self) -> Option<usize> {
        match self {
            Process::Master => Some(0),
            Process::Slave => Some(1),
            _ => None,
        }
    }

    /// A robot's driver; `None` for a process that is no robot.
    pub fn driver(self) -> Option<Process> {
        Some(Process::DRIVERS[self.robot_index()?])
    }

    /// The robot whose arm a driver moves; `None` for a role.
    pub fn driven(self) -> Option<Process> {
        match self {
            Process::MasterDriver => Some(Process::Master),
            Process::SlaveDriver => Some(Process::Slave),
            _ => None,
        }
    }

    /// The role or driver called `name`.
    pub fn from_name(name: &str) -> Option<Process> {
        Process::ALL
            .into_iter()
            .chain(Process::DRIVERS)
            .find(|p| p.name() == name)
    }

    /// The channel of `carries` this process publishes, if any.
    pub fn output(self, carries: Carries) -> Option<Channel> {
        Channel::ALL
            .into_iter()
            .find(|c| c.spec().producer == self && c.spec().carries == carries)
    }

    /// The channel of `carries` this process subscribes to, if any.
    pub fn input(self, carries: Carries) -> Option<Channel> {
        Channel::ALL
            .into_iter()
            .find(|c| c.spec().consumers.contains(&self) && c.spec().carries == carries)
    }
}

/// What a channel's samples carry; decides its payload type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Carries {
    /// A tip's x, v, a.
    Kinematics,
    /// A force.
    Force,
    /// One direction of Lawrence's four channels: x, v, a and a force.
    Bilateral,
    /// A robot's internal state and timing for one tick.
    Telemetry,
    /// The slave's estimate of the contact it touches (docs/mediation.md), for the master to
    /// render.
    Contact,
    /// A driven arm's joint state, driver to robot (docs/drivers.md).
    JointState,
    /// A driven arm's torques, robot to driver.
    JointCommand,
}

/// Which event a channel's publisher notifies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wakes {
    /// The channel's own: its consumer sleeps on it.
    Own,
    /// `SUPERVISOR_INBOX`, shared with the control services: only the supervisor listens.
    SupervisorInbox,
}

/// One channel of the topology.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelSpec {
    /// Which channel.
    pub channel: Channel,
    /// Its name in docs/runtime.md §1 (and in `[[fault]] channel = ..`).
    pub name: &'static str,
    /// What it carries.
    pub carries: Carries,
    /// The process that publishes it.
    pub producer: Process,
    /// The role processes that subscribe to it (the supervisor's recorder subscribes to all).
    pub consumers: &'static [Process],
    /// The event its publisher notifies.
    pub wakes: Wakes,
    /// Stable id: seeds the channel's random draws, so they never depend on declaration order.
    pub stream: u64,
    /// The channel whose link faults (delay, loss) this one shares, itself for most: a channel
    /// that travels beside a bilateral one between the robots sees the network that one sees.
    pub path: Channel,
}

/// The channels of docs/runtime.md §1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    /// `x, v, a (k)`, master → operator.
    MasterHandle,
    /// `x, v, a (k)`, slave → environment.
    SlaveTool,
    /// `f_h(k)`, operator → master.
    OperatorForce,
    /// `f_e(k)`, environment → slave.
    EnvironmentForce,
    /// `x, v, a, f_h (k)`, master → slave.
    MasterToSlave,
    /// `x, v, a, f_e (k)`, slave → master.
    SlaveToMaster,
    /// Master telemetry.
    MasterTelemetry,
    /// Slave telemetry.
    SlaveTelemetry,
    /// The slave's contact estimate, slave → master (model-mediated teleoperation).
    SlaveContact,
    /// The master's arm's joints, its driver → master (an external plant only).
    MasterJoints,
    /// The master's torques, master → its driver.
    MasterTorque,
    /// The slave's arm's joints, its driver → slave.
    SlaveJoints,
    /// The slave's torques, slave → its driver.
    SlaveTorque,
}

use Process::{Environment, Master, MasterDriver, Operator, Slave, SlaveDriver};

/// Every channel, in the order of `Channel`'s variants.
pub const CHANNELS: [ChannelSpec; 13] = [
    ChannelSpec {
        channel: Channel::MasterHandle,
        name: "master/handle",
        carries: Carries::Kinematics,
        producer: Master,
        consumers: &[Operator],
        wakes: Wakes::Own,
        stream: 0,
        path: Channel::MasterHandle,
    },
    ChannelSpec {
        channel: Channel::SlaveTool,
        name: "slave/tool",
        carries: Carries::Kinematics,
        producer: Slave,
        consumers: &[Environment],
        wakes: Wakes::Own,
        stream: 1,
        path: Channel::SlaveTool,
    },
    ChannelSpec {
        channel: Channel::OperatorForce,
        name: "operator/force",
        carries: Carries::Force,
        producer: Operator,
        consumers: &[Master],
        wakes: Wakes::Own,
        stream: 2,
        path: Channel::OperatorForce,
    },
    ChannelSpec {
        channel: Channel::EnvironmentForce,
        name: "environment/force",
        carries: Carries::Force,
        producer: Environment,
        consumers: &[Slave],
        wakes: Wakes::Own,
        stream: 3,
        path: Channel::EnvironmentForce,
    },
    ChannelSpec {
        channel: Channel::MasterToSlave,
        name: "master/to-slave",
        carries: Carries::Bilateral,
        producer: Master,
        consumers: &[Slave],
        wakes: Wakes::Own,
        stream: 4,
        path: Channel::MasterToSlave,
    },
    ChannelSpec {
        channel: Channel::SlaveToMaster,
        name: "slave/to-master",
        carries: Carries::Bilateral,
        producer: Slave,
        consumers: &[Master],
        wakes: Wakes::Own,
        stream: 5,
        path: Channel::SlaveToMaster,
    },
    ChannelSpec {
        channel: Channel::MasterTelemetry,
        name: "master/telemetry",
        carries: Carries::Telemetry,
        producer: Master,
        consumers: &[],
        wakes: Wakes::Own,
        stream: 6,
        path: Channel::MasterTelemetry,
    },
    ChannelSpec {
        channel: Channel::SlaveTelemetry,
        name: "slave/telemetry",
        carries: Carries::Telemetry,
        producer: Slave,
        consumers: &[],
        wakes: Wakes::Own,
        stream: 7,
        path: Channel::SlaveTelemetry,
    },
    ChannelSpec {
        channel: Channel::SlaveContact,
        name: "slave/contact",
        carries: Carries::Contact,
        producer: Slave,
        consumers: &[Master],
        wakes: Wakes::Own,
        stream: 8,
        path: Channel::SlaveToMaster,
    },
    ChannelSpec {
        channel: Channel::MasterJoints,
        name: "master-driver/joints",
        carries: Carries::JointState,
        producer: MasterDriver,
        consumers: &[Master],
        wakes: Wakes::Own,
        stream: 9,
        path: Channel::MasterJoints,
    },
    ChannelSpec {
        channel: Channel::MasterTorque,
        name: "master/torque",
        carries: Carries::JointCommand,
        producer: Master,
        consumers: &[MasterDriver],
        wakes: Wakes::Own,
        stream: 10,
        path: Channel::MasterTorque,
    },
    ChannelSpec {
        channel: Channel::SlaveJoints,
        name: "slave-driver/joints",
        carries: Carries::JointState,
        producer: SlaveDriver,
        consumers: &[Slave],
        wakes: Wakes::Own,
        stream: 11,
        path: Channel::SlaveJoints,
    },
    ChannelSpec {
        channel: Channel::SlaveTorque,
        name: "slave/torque",
        carries: Carries::JointCommand,
        producer: Slave,
        consumers: &[SlaveDriver],
        wakes: Wakes::Own,
        stream: 12,
        path: Channel::SlaveTorque,
    },
];

/// The supervisor's start signal: `t0` and the first tick, to every role at the start of the
/// run and to a restarted role once it is ready. A role subscribes before it says it is ready,
/// so the service keeps no history for latecomers (which would start a restart at tick 0).
pub const START: &str = "supervisor/start";

/// A (re)started role says here that it has opened all its ports and waits for `START`; the
/// supervisor answers only then. Wakes `SUPERVISOR_INBOX`.
pub const READY: &str = "supervisor/ready";

/// The supervisor's recorder says here how many ticks it is done with (written or skipped). In
/// lockstep a robot does not begin a tick that far ahead of it (`LOCKSTEP_LEAD` in the
/// transport), so a recorder that is descheduled holds the run up instead of losing samples.
pub const RECORDED: &str = "supervisor/recorded";

/// A site's `link` says here, once a second and when it ends, what it has seen of the network
/// (`teleop site`). The supervisor keeps the latest for `summary.json`'s `link`.
pub const LINK_FIGURES: &str = "link/figures";

/// A site's `link` passes on here the hops the other site's link measured of this site's
/// bilateral samples (`teleop site`); the recorder logs them under their `link/...` tag.
pub const LINK_HOPS: &str = "link/hops";

/// A site's supervisor says here that its own roles are all ready (`teleop site`): the link
/// passes it to the other site, whose start waits for it, so that tick 0 finds both sites'
/// roles asleep.
pub const SITE_READY: &str = "site/ready";

/// The supervisor says here, a few times a second and once at the end, what it has seen of the
/// run (`StatusSample`): per channel its rate and latency, per robot its health, the faults so
/// far. For viewers (`teleop top`): they read this and no channel, so watching costs the roles
/// nothing.
pub const STATUS: &str = "supervisor/status";

/// The supervisor's one wake-up event: ready words and its reaper notify it (the runtime's
/// futex event has no descriptor to wait on two at once). No channel wakes it per sample: the
/// recorder drains every channel on the supervisor's own clock, so a robot's publish never
/// wakes another CPU for the record.
pub const SUPERVISOR_INBOX: &str = "supervisor/inbox";

impl Channel {
    /// Every channel.
    pub const ALL: [Channel; CHANNELS.len()] = {
        let mut all = [Channel::MasterHandle; CHANNELS.len()];
        let mut i = 0;
        while i < CHANNELS.len() {
            all[i] = CHANNELS[i].channel;
            i += 1;
        }
        all
    };

    /// Its entry in the topology.
    pub fn spec(self) -> &'static ChannelSpec {
        &CHANNELS[self.index()]
    }

    /// Its position in `ALL` and `CHANNELS`: the order of every per-channel table.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The channel's name in docs/runtime.md §1.
    pub fn name(self) -> &'static str {
        self.spec().name
    }

    /// The robot whose driver is at one end of this channel; `None` for a channel between roles.
    pub fn driven_robot(self) -> Option<Process> {
        let spec = self.spec();
        spec.producer
            .driven()
            .or_else(|| spec.consumers.iter().find_map(|c| c.driven()))
    }

    /// Whether `scenario` uses this channel: every channel between roles, a driver's only when
    /// its robot's plant is external.
    pub fn active_in(self, scenario: &crate::Scenario) -> bool {
        self.driven_robot()
            .is_none_or(|robot| scenario.driver_of(robot).is_some())
    }

    /// The channel called `name`.
    pub fn from_name(name: &str) -> Option<Channel> {
        CHANNELS.iter().find(|c| c.name == name).map(|c| c.channel)
    }
}

/// Channels order by name: a map by channel lists them as `summary.json` does, alphabetically.
impl Ord for Channel {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.name().cmp(other.name())
    }
}

impl PartialOrd for Channel {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Serialize for Channel {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for Channel {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let name = String::deserialize(deserializer)?;
        Channel::from_name(&name).ok_or_else(|| {
            let names: Vec<&str> = CHANNELS.iter().map(|c| c.name).collect();
            serde::de::Error::custom(format!(
                "unknown channel `{name}`, expected one of {}",
                names.join(", ")
            ))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_in_variant_order_with_unique_names_and_streams() {
        for (i, spec) in CHANNELS.iter().enumerate() {
            assert_eq!(spec.channel as usize, i, "{}", spec.name);
            assert_eq!(Channel::from_name(spec.name), Some(spec.channel));
        }
        let mut streams: Vec<u64> = CHANNELS.iter().map(|c| c.stream).collect();
        streams.sort();
        streams.dedup();
        assert_eq!(streams.len(), CHANNELS.len());
    }

    #[test]
    fn a_process_index_is_its_position_in_all() {
        for (i, p) in Process::ALL.into_iter().enumerate() {
            assert_eq!(p.index(), i, "{p:?}");
        }
    }

    #[test]
    fn every_channel_is_named_after_its_producer() {
        for spec in &CHANNELS {
            assert!(spec.name.starts_with(spec.producer.name()), "{}", spec.name);
        }
    }

    #[test]
    fn each_robot_and_its_driver_share_a_state_and_a_command_channel() {
        for robot in [Master, Slave] {
            let driver = robot.driver().unwrap();
            assert_eq!(driver.driven(), Some(robot));
            let state = driver.output(Carries::JointState).unwrap();
            assert_eq!(robot.input(Carries::JointState), Some(state));
            let command = robot.output(Carries::JointCommand).unwrap();
            assert_eq!(driver.input(Carries::JointCommand), Some(command));
            for c in [state, command] {
                assert_eq!(c.driven_robot(), Some(robot), "{}", c.name());
            }
        }
        assert!(Channel::ALL[..9].iter().all(|c| c.driven_robot().is_none()));
        assert!(Process::DRIVERS.iter().all(|d| !d.is_role()));
        assert_eq!(Process::from_name("slave-driver"), Some(SlaveDriver));
    }

    #[test]
    fn each_robot_has_one_channel_of_each_kind_each_way() {
        for robot in [Master, Slave] {
            for carries in [Carries::Kinematics, Carries::Bilateral, Carries::Telemetry] {
                assert!(robot.output(carries).is_some(), "{robot:?} {carries:?}");
            }
            assert!(robot.input(Carries::Force).is_some());
            assert!(robot.input(Carries::Bilateral).is_some());
        }
        assert_eq!(
            Master.input(Carries::Bilateral),
            Slave.output(Carries::Bilateral)
        );
    }
}
