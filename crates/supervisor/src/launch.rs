//! Starting and reaping the role processes. Each child asks the kernel for SIGKILL when the
//! supervisor dies, so no child outlives it, whatever kills the supervisor; with `--rt` it asks
//! for SCHED_FIFO before exec and locks its memory, and what it got is read back by pid.

use std::path::Path;
use std::process::{Child, Command, Stdio};

use teleop_transport::sys::{self, Scheduling};

use anyhow::{Context, Result};
use teleop_scenario::Process;

/// A running role process.
pub struct RoleProcess {
    /// Which role (a site's link: the first of the other site's roles it speaks for).
    pub process: Process,
    /// A site's `link`: the other site's roles it speaks for (their ready words, their
    /// channels); empty for a role.
    pub speaks_for: Vec<Process>,
    child: Child,
    /// How it ended, once reaped.
    pub exit: Option<RoleEnd>,
    /// Its own peak resident set since `exec`, KiB (`VmHWM`, sampled while it runs).
    pub peak_rss_kib: Option<u64>,
    /// Its scheduling as the kernel reported it right after the start.
    pub sched: Granted,
    /// The most of its memory seen locked, KiB (`VmLck`, sampled while it runs).
    pub locked_kib: u64,
}

/// Where and how the roles run: a CPU to pin them to, a realtime priority (`--rt`), what they
/// log.
#[derive(Debug, Clone, Default)]
pub struct Placement {
    /// Pin to this CPU.
    pub cpu: Option<usize>,
    /// SCHED_FIFO at this priority, memory locked.
    pub rt: Option<i32>,
    /// Their `RUST_LOG` (`None`: the supervisor's environment's).
    pub log_filter: Option<String>,
}

impl Placement {
    /// What the child asks for before exec.
    fn setup(&self) -> sys::ChildSetup {
        sys::ChildSetup {
            cpu: self.cpu,
            fifo_priority: self.rt,
            ..sys::ChildSetup::default()
        }
    }

    /// The child's environment: its log filter.
    fn environment(&self, command: &mut Command) {
        if let Some(filter) = &self.log_filter {
            command.env("RUST_LOG", filter);
        }
    }

    /// The flag that makes the child lock its memory (it must itself: locks end at exec).
    fn lock_flag(&self) -> &'static [&'static str] {
        if self.rt.is_some() {
            &["--lock-memory"]
        } else {
            &[]
        }
    }
}

/// A process's scheduling, read back from the kernel, and why `--rt` was not granted if it was
/// asked and not granted.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Granted {
    /// What `sched_getscheduler`/`sched_getparam` said (`Other` if the pid could not be read).
    pub sched: Scheduling,
    /// The kernel's refusal of the priority asked.
    pub refusal: Option<String>,
}

/// Process `pid` (0: this thread) asked for SCHED_FIFO at `asked` (`None`: nothing asked): what
/// it was granted. Not granted, the request is repeated by pid, so that the reason is the
/// kernel's own answer rather than a guess.
pub fn granted(pid: i32, asked: Option<i32>) -> Granted {
    let read = |pid| sys::scheduling_of(pid).unwrap_or(Scheduling::Other);
    let sched = read(pid);
    let refusal = match asked {
        Some(p) if sched != Scheduling::Fifo(p) => sys::set_fifo(pid, p).err(),
        _ => None,
    };
    Granted {
        sched: read(pid),
        refusal: refusal.map(|e| sys::errno_text(&e)),
    }
}

/// How a child ended, with what the kernel measured of it (`wait4`'s rusage; not its peak
/// memory: that figure includes the supervisor's image at fork, so `peak_rss_kib` is sampled).
#[derive(Debug, Clone, Copy)]
pub struct RoleEnd {
    /// Exit code, if it exited.
    pub code: Option<i32>,
    /// The signal that killed it, if one did.
    pub signal: Option<i32>,
    /// User + system CPU time, s.
    pub cpu_s: f64,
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
/// placed as `placement` says.
pub fn spawn(
    process: Process,
    run_id: u64,
    scenario: &Path,
    placement: &Placement,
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
        .args(placement.lock_flag())
        .args(extra)
        .stdin(Stdio::null());
    placement.environment(&mut command);
    let child =
        sys::spawn(&mut command, &placement.setup()).with_context(|| match placement.cpu {
            Some(cpu) => format!("starting the {} process on CPU {cpu}", process.name()),
            None => format!("starting the {} process", process.name()),
        })?;
    super::reaper::children_changed();
    Ok(RoleProcess::started(
        process,
        Vec::new(),
        child,
        placement.rt,
    ))
}

/// Starts a site's `link` process (`teleop link ARGS`) of run `run_id`, which speaks for
/// `remote`, placed as the roles are but on no particular CPU.
pub fn spawn_link(
    args: &[String],
    remote: [Process; 2],
    run_id: u64,
    placement: &Placement,
) -> Result<RoleProcess> {
    let placement = Placement {
        cpu: None,
        ..placement.clone()
    };
    let exe = std::env::current_exe().context("locating the teleop executable")?;
    let mut command = Command::new(exe);
    command
        .arg("link")
        .args(["--run-id", &format!("{run_id:016x}")])
        .args(placement.lock_flag())
        .args(args)
        .stdin(Stdio::null());
    placement.environment(&mut command);
    // SIGTERM, not SIGKILL, when the supervisor dies: the link then removes what the run left
    // on this host once the roles (SIGKILLed) are gone.
    let setup = sys::ChildSetup {
        parent_death_signal: Some(libc::SIGTERM),
        ..placement.setup()
    };
    let child = sys::spawn(&mut command, &setup).context("starting the link process")?;
    super::reaper::children_changed();
    Ok(RoleProcess::started(
        remote[0],
        remote.to_vec(),
        child,
        placement.rt,
    ))
}

/// Starts `driver`'s process of run `run_id` (docs/drivers.md §6): the scenario's
/// `driver.command`, its first word `teleop` being this executable. It learns its run from its
/// environment: `TELEOP_RUN_ID` (16 hex digits), `TELEOP_SCENARIO` (the resolved scenario) and
/// `TELEOP_ROBOT` (`master` or `slave`). Placed as the roles are but on no particular CPU (a
/// vendor's SDK runs its own threads).
pub fn spawn_driver(
    driver: Process,
    command: &[String],
    run_id: u64,
    scenario: &Path,
    placement: &Placement,
) -> Result<RoleProcess> {
    let robot = driver.driven().context("a driver moves a robot")?;
    let (program, args) = command.split_first().context("a driver's command")?;
    let program = match program.as_str() {
        "teleop" => std::env::current_exe().context("locating the teleop executable")?,
        other => other.into(),
    };
    let placement = Placement {
        cpu: None,
        ..placement.clone()
    };
    let mut command = Command::new(&program);
    command
        .args(args)
        .env("TELEOP_RUN_ID", format!("{run_id:016x}"))
        .env("TELEOP_SCENARIO", scenario)
        .env("TELEOP_ROBOT", robot.name())
        .stdin(Stdio::null());
    placement.environment(&mut command);
    // SIGTERM, not SIGKILL, when the supervisor dies: a driver must have the chance to stop
    // its device (docs/drivers.md §5).
    let setup = sys::ChildSetup {
        parent_death_signal: Some(libc::SIGTERM),
        ..placement.setup()
    };
    let child = sys::spawn(&mut command, &setup).with_context(|| {
        format!(
            "starting the {}'s driver `{}`",
            robot.name(),
            program.display()
        )
    })?;
    super::reaper::children_changed();
    Ok(RoleProcess::started(
        driver,
        Vec::new(),
        child,
        placement.rt,
    ))
}

impl RoleProcess {
    fn started(process: Process, speaks_for: Vec<Process>, child: Child, rt: Option<i32>) -> Self {
        let sched = granted(child.id() as i32, rt);
        RoleProcess {
            process,
            speaks_for,
            child,
            exit: None,
            peak_rss_kib: None,
            sched,
            locked_kib: 0,
        }
    }

    /// Whether this child is the one `process` is: the role itself, or the link speaking for it.
    pub fn is(&self, process: Process) -> bool {
        if self.speaks_for.is_empty() {
            self.process == process
        } else {
            self.speaks_for.contains(&process)
        }
    }

    /// Whether this is a site's link.
    pub fn is_link(&self) -> bool {
        !self.speaks_for.is_empty()
    }

    /// Whether this is a robot's driver.
    pub fn is_driver(&self) -> bool {
        !self.process.is_role()
    }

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
        });
        super::reaper::children_changed();
        true
    }

    /// Reads the child's own peak memory, and how much of it is locked, while it runs (a
    /// zombie has none to read).
    pub fn sample_memory(&mut self) {
        if self.exit.is_some() {
            return;
        }
        let Ok(status) = std::fs::read_to_string(format!("/proc/{}/status", self.pid())) else {
            return;
        };
        if let Some(kib) = peak_rss_kib(&status) {
            self.peak_rss_kib = Some(self.peak_rss_kib.map_or(kib, |p| p.max(kib)));
        }
        self.locked_kib = self.locked_kib.max(locked_kib(&status).unwrap_or(0));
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
    for c in children.iter_mut() {
        // The last reading: the run is over, so this is the role's peak.
        c.sample_memory();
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

/// `VmHWM` of a `/proc/<pid>/status` text, KiB: the peak resident set of the process image
/// since its `exec`.
fn peak_rss_kib(status: &str) -> Option<u64> {
    status_kib(status, "VmHWM:")
}

/// `VmLck` of a `/proc/<pid>/status` text, KiB: memory locked by `mlock`/`mlockall`.
pub fn locked_kib(status: &str) -> Option<u64> {
    status_kib(status, "VmLck:")
}

fn status_kib(status: &str, key: &str) -> Option<u64> {
    let line = status.lines().find(|l| l.starts_with(key))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_peak_is_read_from_vm_hwm() {
        let status = "Name:\tteleop\nVmPeak:\t  99999 kB\nVmLck:\t  512 kB\nVmHWM:\t   23644 kB\nVmRSS:\t 20000 kB\n";
        assert_eq!(peak_rss_kib(status), Some(23644));
        assert_eq!(locked_kib(status), Some(512));
        assert_eq!(peak_rss_kib("Name:\tzombie\nState:\tZ (zombie)\n"), None);
    }

    #[test]
    fn our_own_peak_is_readable() {
        let status = std::fs::read_to_string("/proc/self/status").unwrap();
        assert!(peak_rss_kib(&status).is_some_and(|k| k > 0));
    }
}
