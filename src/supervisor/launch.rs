//! Starting and reaping the role processes. Each child asks the kernel for SIGKILL when the
//! supervisor dies, so no child outlives it, whatever kills the supervisor.

use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, Stdio};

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

/// How a child ended, with what `wait4` measured of it.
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
    let supervisor = std::process::id() as libc::pid_t;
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
    // SAFETY: only async-signal-safe calls between fork and exec.
    unsafe {
        command.pre_exec(move || {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            // The supervisor may have died before prctl took effect.
            if libc::getppid() != supervisor {
                libc::_exit(1);
            }
            if let Some(cpu) = cpu {
                let mut set: libc::cpu_set_t = std::mem::zeroed();
                libc::CPU_SET(cpu, &mut set);
                libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
            }
            Ok(())
        });
    }
    let child = command
        .spawn()
        .with_context(|| format!("starting the {} process", process.name()))?;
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
        let mut status = 0;
        // SAFETY: rusage and status are plain out-parameters.
        let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
        let pid = unsafe { libc::wait4(self.pid(), &mut status, libc::WNOHANG, &mut usage) };
        if pid != self.pid() {
            return false;
        }
        let seconds = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        self.exit = Some(RoleEnd {
            code: libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status)),
            signal: libc::WIFSIGNALED(status).then(|| libc::WTERMSIG(status)),
            cpu_s: seconds(usage.ru_utime) + seconds(usage.ru_stime),
            max_rss_kib: usage.ru_maxrss as u64,
        });
        true
    }

    /// Sends `signal` unless the child has been reaped.
    pub fn signal(&self, signal: i32) {
        if self.exit.is_none() {
            // SAFETY: kill with a pid we own and have not reaped.
            unsafe { libc::kill(self.pid(), signal) };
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
