//! Two sites over zenoh (feature `net`): the zenoh session both ends open, the `link` role that
//! carries the run's channels between a site's iceoryx2 services and the network, and the
//! wire layouts of the payloads it carries.

pub mod config;
pub mod credentials;
pub mod layouts;
pub mod link;

use teleop_scenario::Process;

/// One of the two sites of `teleop site`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
#[repr(u8)]
pub enum Site {
    /// The operator's site: `operator` and `master`.
    Master = 1,
    /// The robot's site: `slave` and `environment`.
    Slave = 2,
}

impl Site {
    /// Its name on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Site::Master => "master",
            Site::Slave => "slave",
        }
    }

    /// The site across the link.
    pub fn other(self) -> Site {
        match self {
            Site::Master => Site::Slave,
            Site::Slave => Site::Master,
        }
    }

    /// The role processes it runs (docs/sites.md §1).
    pub fn processes(self) -> [Process; 2] {
        match self {
            Site::Master => [Process::Operator, Process::Master],
            Site::Slave => [Process::Slave, Process::Environment],
        }
    }
}

/// The zenoh key of what `site` says about `what` (`teleop/<site>/<what>`).
pub fn key(site: Site, what: &str) -> String {
    format!("teleop/{}/{what}", site.name())
}
