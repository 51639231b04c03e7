//! Starting and reaping the role processes. Each child asks the kernel for SIGKILL when the
//! supervisor dies, so no child outlives it, whatever kills the supervisor.

use std::path::Path;
use std::process::{Child, Command, Stdio};

use teleop_transport::sys;

use anyhow::{Context, Result};
use teleop_scenario::Process;

/// A running role process.
pub struct RoleProcess {
    /// Which role.
    pub process: Process,
    child: Child,
    /// How it ended, once reaped.
    pub exit: Option<RoleEnd>,
}

/// How a child ended, with what the kernel measured of it (`wait4`'s rusage).
#[derive(Debug, Clone, Copy)]
pub struct RoleEnd {
    /// Exit code, if it exited.
    pub code: Option<i32>,
    /// The signal that killed it, if one did.
    pub signal: Option<i32>,
    /// User + system CPU time, s.
    pub cpu_s: f64,
    /// Peak resident set, KiB.
    pub max_rss_kib: u64,
}

impl RoleEnd {
    /// Whether the role finished or stopped on request.
    pub fn clean(&self) -> bool {
        self.code == Some(0)
    }

    /// "exit status 3" / "killed by signal 9".
    pub fn describe(&self) -> String {
        match (self.code, self.signal) {
            (Some(c), _) => format!("exit status {c}"),
            (None, Some(s)) => format!("killed by signal {s}"),
            _ => "ended".into(),
        }
    }
}

/// Starts `process` of run `run_id`: the supervisor's own executable in its `role` mode,
/// pinned to `cpu` if given.
pub fn spawn(
    process: Process,
    run_id: u64,
    scenario: &Path,
    cpu: Option<usize>,
    extra: &[String],
) -> Result<RoleProcess> {
    let exe = std::env::current_exe().context("locating the teleop executable")?;
    let mut command = Command::new(exe);
    command
        .args([
            "role",
            process.name(),
            "--run-id",
            &format!("{run_id:016x}"),
            "--scenario",
        ])
        .arg(scenario)
        .args(extra)
        .stdin(Stdio::null());
    let setup = sys::ChildSetup {
        cpu,
        ..sys::ChildSetup::default()
    };
    let child = sys::spawn(&mut command, &setup).with_context(|| match cpu {
        Some(cpu) => format!("starting the {} process on CPU {cpu}", process.name()),
        None => format!("starting the {} process", process.name()),
    })?;
    super::reaper::children_changed();
    Ok(RoleProcess {
        process,
        child,
        exit: None,
    })
}

impl RoleProcess {
    /// The child's pid.
    pub fn pid(&self) -> i32 {
        self.child.id() as i32
    }

    /// Reaps the child if it has ended (never blocks). Returns true when it has.
    pub fn poll(&mut self) -> bool {
        if self.exit.is_some() {
            return true;
        }
        let Some(e) = sys::reap(self.pid(), false) else {
            return false;
        };
        self.exit = Some(RoleEnd {
            code: e.code,
            signal: e.signal,
            cpu_s: e.cpu_s,
            max_rss_kib: e.max_rss_kib,
        });
        super::reaper::children_changed();
        true
    }

    /// Sends `signal` unless the child has been reaped.
    pub fn signal(&self, signal: i32) {
        if self.exit.is_none() {
            let _ = sys::send_signal(self.pid(), signal);
        }
    }
}

/// Asks every child to stop (SIGTERM), waits up to `grace` for them, then SIGKILLs the rest.
pub fn stop_all(children: &mut [RoleProcess], grace: std::time::Duration) {
    for c in children.iter() {
        c.signal(libc::SIGTERM);
    }
    let until = std::time::Instant::now() + grace;
    while children.iter_mut().any(|c| !c.poll()) && std::time::Instant::now() < until {
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    for c in children.iter_mut() {
        if !c.poll() {
            c.signal(libc::SIGKILL);
            while !c.poll() {
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
        }
    }
}
