//! The run's iceoryx2 services: names, the settings every opener must repeat (so they live
//! here, once), a per-run configuration whose files carry the run id, and their removal.

use std::path::PathBuf;

use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

use iceoryx2::port::subscriber::Subscriber;

use super::ChannelError;
pub use super::kind::Ipc;
use super::kind::{Kind, Runtime};
use super::payload::{
    BilateralSample, ContactSample, ForceSample, JointCommandSample, JointStateSample,
    KinematicsSample, Payload, PublisherId, TelemetrySample, publisher_id,
};
use super::port::{Inbox, Outbox};
use teleop_scenario::topology::{
    Carries, Channel, LINK_FIGURES, LINK_HOPS, READY, RECORDED, SITE_READY, START, STATUS,
    SUPERVISOR_INBOX, Wakes,
};

/// Samples a subscriber may hold unread. The recorder needs slack to ride out being descheduled
/// while a lockstep run goes at tens of kHz; the roles never fall more than a tick or two behind.
pub const RECORDER_BUFFER: usize = 8192;
/// How far, in ticks, a robot in lockstep may run ahead of the recorder (`RECORDED`): well
/// inside the recorder's buffer, so that it never overflows however the supervisor is scheduled.
pub const LOCKSTEP_LEAD: u64 = RECORDER_BUFFER as u64 / 2;
/// The roles' subscriber buffer.
pub const ROLE_BUFFER: usize = 64;

/// The service name of `channel` in run `run_id`.
pub fn service_name(run_id: u64, channel: &str) -> String {
    format!("teleop/{run_id:016x}/{channel}")
}

/// The file prefix of everything the run creates in `/dev/shm` and under its root.
pub fn file_prefix(run_id: u64) -> String {
    format!("iox2_teleop_{run_id:016x}_")
}

/// The run's root folder (sockets, node and service records).
pub fn root_dir(run_id: u64) -> PathBuf {
    PathBuf::from(format!("/tmp/iceoryx2/teleop-{run_id:016x}"))
}

/// An iceoryx2 configuration private to the run: two runs never see each other's services.
pub fn run_config(run_id: u64) -> Result<Config, ChannelError> {
    let mut config = Config::default();
    config.global.prefix = FileName::new(file_prefix(run_id).as_bytes())
        .map_err(|e| ChannelError::new("run file prefix", e))?;
    let root = format!("{}/", root_dir(run_id).display());
    config.global.set_root_path(
        &Path::new(root.as_bytes()).map_err(|e| ChannelError::new("run root path", e))?,
    );
    Ok(config)
}

/// Every file the run left behind: `/dev/shm/<prefix>*` and its root folder.
pub fn run_files(run_id: u64) -> Vec<PathBuf> {
    let prefix = file_prefix(run_id);
    let mut files: Vec<PathBuf> = std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .map(|e| e.path())
        .collect();
    let root = root_dir(run_id);
    if root.exists() {
        files.push(root);
    }
    files
}

/// Removes every file of the run. Only call once no process of the run is alive.
pub fn remove_run_files(run_id: u64) {
    for path in run_files(run_id) {
        let _ = if path.is_dir() {
            std::fs::remove_dir_all(&path)
        } else {
            std::fs::remove_file(&path)
        };
    }
}

/// Notifiers of a shared event (`SUPERVISOR_INBOX`): every role saying it is ready and the
/// supervisor's reaper and cleaner.
const INBOX_NOTIFIERS: usize = 16;
/// Listeners of a shared event.
const INBOX_LISTENERS: usize = 6;

/// Viewers (`teleop top`) that may watch one run at once.
pub const STATUS_VIEWERS: usize = 8;

/// The settings of a service that every opener must repeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Settings {
    /// Samples kept for a subscriber that connects late.
    pub history: usize,
    /// The most samples a subscriber may hold unread. The publisher's shared memory holds this
    /// many samples per subscriber, so large payloads want a small buffer.
    pub max_buffer: usize,
    /// Publishers (and as many notifiers).
    pub max_publishers: usize,
    /// Subscribers and listeners.
    pub max_subscribers: usize,
    /// The event service subscribers wake on, shared with other channels; `None`: the
    /// channel's own.
    pub event: Option<&'static str>,
    /// The highest event id a notifier may signal. A listener's every wake-up sweeps the ids
    /// `0..=max` (one atomic swap each, in shared memory): iceoryx2's default of 255 cost a
    /// measurable share of a hop; the channels only ever use id 0.
    pub event_id_max: usize,
}

impl Settings {
    /// The run's channels. One publisher: the producer the topology names holds the only slot,
    /// so no other process can join as a second publisher (iceoryx2 refuses it with
    /// `ExceedsMaxSupportedPublishers`). A restarted producer gets the slot back because the
    /// supervisor removes the dead one's node before it starts the new process.
    pub const RUN: Settings = Settings {
        history: 0,
        max_buffer: RECORDER_BUFFER,
        max_publishers: 1,
        max_subscribers: 6,
        event: None,
        event_id_max: 1,
    };
}

/// One process's membership in a run: its node, created with the run's configuration. `S` is
/// the iceoryx2 service type, i.e. how subscribers are woken (default: `Runtime`, futex
/// events; `Ipc`, socket events, for the benchmark's comparison).
pub struct Session<S: Kind = Runtime> {
    run_id: u64,
    node: Node<S>,
}

/// A notifier on the supervisor's inbox, for wake-ups without a sample (`Session::inbox_waker`).
pub struct Waker<S: Kind = Runtime> {
    notifier: iceoryx2::port::notifier::Notifier<S>,
}

impl<S: Kind> Waker<S> {
    /// Wakes the supervisor's wait.
    pub fn wake(&self) -> Result<(), ChannelError> {
        self.notifier
            .notify()
            .map(|_| ())
            .map_err(|e| ChannelError::new("notifying the supervisor inbox", e))
    }
}

/// A publish-subscribe service and its paired wake-up event.
pub struct Service<T: Payload, S: Kind = Runtime> {
    data: PubSubFactory<S, T, ()>,
    event: EventFactory<S>,
    run_id: u64,
}

impl Session<Runtime> {
    /// Joins run `run_id` as node `name`.
    pub fn new(run_id: u64, name: &str) -> Result<Session, ChannelError> {
        Session::join(run_id, name)
    }
}

impl<S: Kind> Session<S> {
    /// Joins run `run_id` as node `name`, with the service type `S`.
    pub fn join(run_id: u64, name: &str) -> Result<Session<S>, ChannelError> {
        Self::with_config(run_id, name, run_config(run_id)?)
    }

    fn with_config(run_id: u64, name: &str, config: Config) -> Result<Session<S>, ChannelError> {
        set_log_level(LogLevel::Error);
        let node = NodeBuilder::new()
            .name(&NodeName::new(name).map_err(|e| ChannelError::new("node name", e))?)
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<S>()
            .map_err(|e| ChannelError::new("creating the node", e))?;
        Ok(Session { run_id, node })
    }

    /// Joins run `run_id` as node `name` to watch it: unlike a member, this node never removes
    /// what dead processes left (creating or dropping a node does so by default), which is the
    /// supervisor's part and is counted in its fault report.
    pub fn observe(run_id: u64, name: &str) -> Result<Session<S>, ChannelError> {
        let mut config = run_config(run_id)?;
        config.global.node.cleanup_dead_nodes_on_creation = false;
        config.global.node.cleanup_dead_nodes_on_destruction = false;
        config.global.service.cleanup_dead_nodes_on_open = false;
        Self::with_config(run_id, name, config)
    }

    /// The run id.
    pub fn run_id(&self) -> u64 {
        self.run_id
    }

    /// Creates the service of `channel` (the supervisor does this before starting the roles).
    pub fn create<T: Payload>(&self, channel: &str) -> Result<Service<T, S>, ChannelError> {
        self.service(channel, true, &Self::settings(channel))
    }

    /// Opens the service of `channel`, created by the supervisor.
    pub fn open<T: Payload>(&self, channel: &str) -> Result<Service<T, S>, ChannelError> {
        self.service(channel, false, &Self::settings(channel))
    }

    /// Creates the service of `channel` with other settings than the run's.
    pub fn create_with<T: Payload>(
        &self,
        channel: &str,
        settings: &Settings,
    ) -> Result<Service<T, S>, ChannelError> {
        self.service(channel, true, settings)
    }

    /// Opens the service of `channel`, created with `settings`.
    pub fn open_with<T: Payload>(
        &self,
        channel: &str,
        settings: &Settings,
    ) -> Result<Service<T, S>, ChannelError> {
        self.service(channel, false, settings)
    }

    /// Opens the service of one of the channels of docs/runtime.md §1.
    pub fn open_channel<T: Payload>(
        &self,
        channel: Channel,
    ) -> Result<Service<T, S>, ChannelError> {
        self.open(channel.name())
    }

    fn settings(channel: &str) -> Settings {
        match channel {
            // The supervisor answers each waiting role; a role that was killed while waiting
            // keeps its subscriber until the supervisor cleans its node up.
            START => Settings {
                max_buffer: 4,
                max_publishers: 1,
                max_subscribers: 8,
                ..Settings::RUN
            },
            // Four roles at the start, one at a time after; the dead ones until cleaned up.
            READY => Settings {
                max_buffer: 16,
                max_publishers: 8,
                max_subscribers: 1,
                event: Some(SUPERVISOR_INBOX),
                ..Settings::RUN
            },
            // The supervisor's word to its link, kept for a restarted link.
            SITE_READY => Settings {
                history: 1,
                max_buffer: 2,
                max_publishers: 1,
                max_subscribers: 2,
                ..Settings::RUN
            },
            // A site's link, and a restarted one while the dead one's node is not cleaned yet.
            LINK_FIGURES => Settings {
                history: 1,
                max_buffer: 8,
                max_publishers: 2,
                max_subscribers: 2,
                ..Settings::RUN
            },
            // A site's link (and a restarted one, as above) at 1 kHz; the recorder drains it
            // with the channels.
            LINK_HOPS => Settings {
                max_publishers: 2,
                max_subscribers: 2,
                ..Settings::RUN
            },
            // The supervisor publishes; both robots (and restarted ones, until the dead are
            // cleaned up) read the latest, which a new subscriber gets at once.
            RECORDED => Settings {
                history: 1,
                max_buffer: 4,
                max_publishers: 1,
                max_subscribers: 8,
                ..Settings::RUN
            },
            // The supervisor publishes; viewers come and go, and one that attaches gets the
            // latest at once.
            STATUS => Settings {
                history: 1,
                max_buffer: 2,
                max_publishers: 1,
                max_subscribers: STATUS_VIEWERS,
                ..Settings::RUN
            },
            _ => {
                let wakes = Channel::from_name(channel).map_or(Wakes::Own, |c| c.spec().wakes);
                Settings {
                    event: (wakes == Wakes::SupervisorInbox).then_some(SUPERVISOR_INBOX),
                    ..Settings::RUN
                }
            }
        }
    }

    fn service<T: Payload>(
        &self,
        channel: &str,
        create: bool,
        settings: &Settings,
    ) -> Result<Service<T, S>, ChannelError> {
        let what = |verb: &str| format!("{verb} service {channel}");
        let name = ServiceName::new(&service_name(self.run_id, channel))
            .map_err(|e| ChannelError::new(&what("naming"), e))?;
        let nodes = settings.max_publishers + settings.max_subscribers;
        let data = self
            .node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .history_size(settings.history)
            .subscriber_max_buffer_size(settings.max_buffer)
            .subscriber_max_borrowed_samples(2)
            .max_publishers(settings.max_publishers)
            .max_subscribers(settings.max_subscribers)
            .max_nodes(nodes)
            .enable_safe_overflow(true);
        let data = if create {
            data.create()
                .map_err(|e| ChannelError::new(&what("creating"), e))?
        } else {
            data.open()
                .map_err(|e| ChannelError::new(&what("opening"), e))?
        };
        let event_name = match settings.event {
            Some(shared) => service_name(self.run_id, shared),
            None => format!("{}/event", service_name(self.run_id, channel)),
        };
        let event_name =
            ServiceName::new(&event_name).map_err(|e| ChannelError::new(&what("naming"), e))?;
        // A shared event has the same limits whichever of its channels creates it: every opener
        // must repeat them.
        let (notifiers, listeners) = match settings.event {
            Some(_) => (INBOX_NOTIFIERS, INBOX_LISTENERS),
            None => (settings.max_publishers, settings.max_subscribers),
        };
        let event = self
            .node
            .service_builder(&event_name)
            .event()
            .max_notifiers(notifiers)
            .max_listeners(listeners)
            .event_id_max_value(settings.event_id_max)
            .max_nodes(notifiers + listeners);
        let event = if create && settings.event.is_some() {
            // Shared: the first of its channels creates it.
            event
                .open_or_create()
                .map_err(|e| ChannelError::new(&what("creating the event of"), e))?
        } else if create {
            event
                .create()
                .map_err(|e| ChannelError::new(&what("creating the event of"), e))?
        } else {
            event
                .open()
                .map_err(|e| ChannelError::new(&what("opening the event of"), e))?
        };
        Ok(Service {
            data,
            event,
            run_id: self.run_id,
        })
    }
}

/// The service of one topology channel, of the payload type its entry names.
pub enum ChannelService<S: Kind = Runtime> {
    /// A tip's x, v, a.
    Kinematics(Service<KinematicsSample, S>),
    /// A force.
    Force(Service<ForceSample, S>),
    /// One direction of the four channels.
    Bilateral(Service<BilateralSample, S>),
    /// A robot's telemetry.
    Telemetry(Service<TelemetrySample, S>),
    /// The slave's contact estimate.
    Contact(Service<ContactSample, S>),
    /// A driven arm's joint state.
    JointState(Service<JointStateSample, S>),
    /// A driven arm's torques.
    JointCommand(Service<JointCommandSample, S>),
}

impl<S: Kind> Session<S> {
    /// Creates the service of `channel` with the payload type the topology gives it (the
    /// supervisor does this for every channel before starting the roles).
    pub fn create_channel(&self, channel: Channel) -> Result<ChannelService<S>, ChannelError> {
        let name = channel.name();
        Ok(match channel.spec().carries {
            Carries::Kinematics => ChannelService::Kinematics(self.create(name)?),
            Carries::Force => ChannelService::Force(self.create(name)?),
            Carries::Bilateral => ChannelService::Bilateral(self.create(name)?),
            Carries::Telemetry => ChannelService::Telemetry(self.create(name)?),
            Carries::Contact => ChannelService::Contact(self.create(name)?),
            Carries::JointState => ChannelService::JointState(self.create(name)?),
            Carries::JointCommand => ChannelService::JointCommand(self.create(name)?),
        })
    }
}

impl<S: Kind> ChannelService<S> {
    /// The ids of the publishers connected to the channel's service now (`Service::publishers`).
    pub fn publishers(&self) -> Vec<PublisherId> {
        match self {
            ChannelService::Kinematics(s) => s.publishers(),
            ChannelService::Force(s) => s.publishers(),
            ChannelService::Bilateral(s) => s.publishers(),
            ChannelService::Telemetry(s) => s.publishers(),
            ChannelService::Contact(s) => s.publishers(),
            ChannelService::JointState(s) => s.publishers(),
            ChannelService::JointCommand(s) => s.publishers(),
        }
    }
}

impl<T: Payload, S: Kind> Service<T, S> {
    /// A publisher with its notifier.
    pub fn publisher(&self) -> Result<Outbox<T, S>, ChannelError> {
        let publisher = self
            .data
            .publisher_builder()
            .create()
            .map_err(|e| ChannelError::new("creating a publisher", e))?;
        let notifier = self
            .event
            .notifier_builder()
            .create()
            .map_err(|e| ChannelError::new("creating a notifier", e))?;
        Ok(Outbox::new(publisher, notifier, self.run_id))
    }

    /// A subscriber holding up to `buffer` samples, with its listener.
    pub fn subscriber(&self, buffer: usize) -> Result<Inbox<T, S>, ChannelError> {
        let subscriber = self.bare_subscriber(buffer)?;
        let listener = self
            .event
            .listener_builder()
            .create()
            .map_err(|e| ChannelError::new("creating a listener", e))?;
        Ok(Inbox::new(subscriber, listener, self.run_id))
    }

    /// A subscriber without a listener: its owner wakes for other reasons and drains it then.
    pub fn quiet_subscriber(&self, buffer: usize) -> Result<Inbox<T, S>, ChannelError> {
        Ok(Inbox::without_listener(
            self.bare_subscriber(buffer)?,
            self.run_id,
        ))
    }

    fn bare_subscriber(&self, buffer: usize) -> Result<Subscriber<S, T, ()>, ChannelError> {
        self.data
            .subscriber_builder()
            .buffer_size(buffer)
            .create()
            .map_err(|e| ChannelError::new("creating a subscriber", e))
    }

    /// The ids of the publishers connected to the service now (its dynamic configuration: a dead
    /// process's stay until cleaned). Allocates: the supervisor's once-a-second look, not a
    /// 1 kHz path.
    pub fn publishers(&self) -> Vec<PublisherId> {
        let mut ids = Vec::new();
        self.data.dynamic_config().list_publishers(|p| {
            ids.push(publisher_id(p.publisher_id.value()));
            CallbackProgression::Continue
        });
        ids
    }

    /// Connected (publishers, subscribers, listeners): the supervisor starts the run when every
    /// role is connected.
    pub fn connections(&self) -> (usize, usize, usize) {
        (
            self.data.dynamic_config().number_of_publishers(),
            self.data.dynamic_config().number_of_subscribers(),
            self.event.dynamic_config().number_of_listeners(),
        )
    }
}

impl<S: Kind> Session<S> {
    /// A notifier on the supervisor's inbox event (the one both telemetry channels wake): wakes
    /// the supervisor for something that is not a sample, from a thread of its own.
    pub fn inbox_waker(&self) -> Result<Waker<S>, ChannelError> {
        let name = ServiceName::new(&service_name(self.run_id, SUPERVISOR_INBOX))
            .map_err(|e| ChannelError::new("naming the supervisor inbox", e))?;
        let notifier = self
            .node
            .service_builder(&name)
            .event()
            .max_notifiers(INBOX_NOTIFIERS)
            .max_listeners(INBOX_LISTENERS)
            .event_id_max_value(Settings::RUN.event_id_max)
            .max_nodes(INBOX_NOTIFIERS + INBOX_LISTENERS)
            .open()
            .map_err(|e| ChannelError::new("opening the supervisor inbox", e))?
            .notifier_builder()
            .create()
            .map_err(|e| ChannelError::new("creating the inbox notifier", e))?;
        Ok(Waker { notifier })
    }

    /// Removes what the run's dead nodes left (a killed process cannot). The nodes must be
    /// listed as the service type they were created with: the cleanup removes that type's
    /// resources (a futex event's are not a socket event's). Costs milliseconds: the
    /// supervisor calls it, never a 1 kHz loop. Returns how many nodes were cleaned.
    pub fn clean_dead_nodes(&self) -> usize {
        let mut cleaned = 0;
        let _ = Node::<S>::list(self.node.config(), |state| {
            if let NodeState::Dead(view) = state
                && view.try_remove_stale_resources().is_ok()
            {
                cleaned += 1;
            }
            CallbackProgression::Continue
        });
        cleaned
    }
}
