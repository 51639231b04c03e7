//! Two network namespaces joined by a veth pair, so that the two sites of a test run as on two
//! hosts with a real link between them; and `Hosts`, which falls back to loopback on a machine
//! that cannot make namespaces, so that one test serves both.

use std::ffi::OsStr;
use std::net::Ipv4Addr;
use std::os::fd::AsFd;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Mutex, MutexGuard, OnceLock, PoisonError};

/// Every namespace the harness makes starts with this, so that stale ones can be found.
const PREFIX: &str = "tlp-";

/// The two ends. Inside each namespace the veth end has the same short name: interface names
/// are per namespace, so no two pairs can clash on them (and they stay within 15 characters).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    A,
    B,
}

impl Side {
    fn index(self) -> usize {
        self as usize
    }

    fn interface(self) -> &'static str {
        match self {
            Side::A => "tlp-a",
            Side::B => "tlp-b",
        }
    }
}

/// Distinguishes the pairs of one process.
static COUNTER: AtomicU32 = AtomicU32::new(0);

/// Runs `ip ARGS`, its stderr in the error.
fn ip(args: &[&str]) -> Result<String, String> {
    let out = Command::new("ip")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("running ip {}: {e}", args.join(" ")))?;
    if out.status.success() {
        Ok(String::from_utf8_lossy(&out.stdout).into_owned())
    } else {
        Err(format!(
            "ip {}: {} ({})",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim(),
            out.status
        ))
    }
}

/// The names of the namespaces `ip netns list` shows (it appends ` (id: N)` to some).
fn namespaces() -> Vec<String> {
    ip(&["netns", "list"])
        .unwrap_or_default()
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect()
}

/// Whether namespace `name` is listed.
pub fn exists(name: &str) -> bool {
    namespaces().iter().any(|n| n == name)
}

/// Kills every process inside namespace `name` (never this one) and deletes it. Processes go
/// first: a deleted name does not end a namespace that still holds a process, it only hides it.
fn remove(name: &str) {
    let me = std::process::id();
    // A few rounds: a process may fork between the listing and the kill.
    for _ in 0..20 {
        let pids: Vec<i32> = ip(&["netns", "pids", name])
            .unwrap_or_default()
            .split_whitespace()
            .filter_map(|p| p.parse().ok())
            .filter(|&p| p as u32 != me)
            .collect();
        if pids.is_empty() {
            break;
        }
        for pid in pids {
            let _ = teleop_transport::sys::send_signal(pid, libc::SIGKILL);
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let _ = ip(&["netns", "delete", name]);
}

/// Whether this machine can make namespaces: root, `ip` present, `ip netns add` and
/// `ip netns exec` work. Probed once per process.
pub fn available() -> Result<(), String> {
    static PROBE: OnceLock<Result<(), String>> = OnceLock::new();
    PROBE
        .get_or_init(|| {
            if !teleop_transport::sys::is_root() {
                return Err("not root".into());
            }
            ip(&["-V"]).map_err(|e| format!("no ip command: {e}"))?;
            let name = format!(
                // The format of a pair's names, so that a probe a killed run left is stale too.
                "{PREFIX}probe-{}-{}-a",
                std::process::id(),
                COUNTER.fetch_add(1, Ordering::Relaxed)
            );
            let result = ip(&["netns", "add", &name])
                // `exec` also needs a private mount namespace to remount /sys: a container may
                // allow the first and refuse the second.
                .and_then(|_| ip(&["netns", "exec", &name, "true"]).map(drop));
            remove(&name);
            result
        })
        .clone()
}

/// Held while stale namespaces are swept, and by a test that makes a stale one on purpose until
/// its process is inside: another test's sweep must not delete a namespace between its
/// `ip netns add` and the process entering it, which would then run on in a namespace without a
/// name that no sweep finds (CI: a test waited forever for that process to be killed).
static SWEEP: Mutex<()> = Mutex::new(());

/// Holds off every sweep of this test process while the guard lives.
pub fn sweep_lock() -> MutexGuard<'static, ()> {
    SWEEP.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Deletes the harness's namespaces whose creating process is gone: a test run that was killed
/// cannot run its `Drop`, so the next one cleans up after it.
fn remove_stale() {
    let _sweep = sweep_lock();
    for name in namespaces() {
        let Some(rest) = name.strip_prefix(PREFIX) else {
            continue;
        };
        // `<tag>-<pid>-<counter>-<side>`: the tag may hold dashes, so read from the end.
        let mut fields = rest.rsplit('-');
        let (Some(_side), Some(_counter), Some(pid)) =
            (fields.next(), fields.next(), fields.next())
        else {
            continue;
        };
        let Ok(pid) = pid.parse::<u32>() else {
            continue;
        };
        // A pid reused by another process keeps its namespaces until that one ends too: a late
        // cleanup, never one of a live run.
        if !std::path::Path::new(&format!("/proc/{pid}")).exists() {
            remove(&name);
        }
    }
}

/// Two namespaces and the veth between them; `Drop` removes both, with every process in them.
#[derive(Debug)]
pub struct Pair {
    names: [String; 2],
    addrs: [Ipv4Addr; 2],
}

impl Pair {
    /// Makes `tlp-<tag>-<pid>-<counter>-a` and `-b`, a veth between them, a /30 of their own,
    /// and brings both ends and `lo` up.
    pub fn new(tag: &str) -> Result<Pair, String> {
        if tag.is_empty() || !tag.chars().all(|c| c.is_ascii_alphanumeric() || c == '-') {
            return Err(format!("tag {tag:?}: letters, digits and dashes only"));
        }
        remove_stale();
        let pid = std::process::id();
        let counter = COUNTER.fetch_add(1, Ordering::Relaxed);
        let base = subnet(pid, counter);
        // Built before the first namespace exists, so that an error below drops it and removes
        // whatever was made.
        let pair = Pair {
            names: [
                format!("{PREFIX}{tag}-{pid}-{counter}-a"),
                format!("{PREFIX}{tag}-{pid}-{counter}-b"),
            ],
            addrs: [Ipv4Addr::from(base + 1), Ipv4Addr::from(base + 2)],
        };
        let [a, b] = &pair.names;
        ip(&["netns", "add", a])?;
        ip(&["netns", "add", b])?;
        // Made inside A with its peer moved straight into B: the root namespace never holds it.
        ip(&[
            "-n",
            a,
            "link",
            "add",
            Side::A.interface(),
            "type",
            "veth",
            "peer",
            "name",
            Side::B.interface(),
            "netns",
            b,
        ])?;
        for side in [Side::A, Side::B] {
            let ns = &pair.names[side.index()];
            let addr = format!("{}/30", pair.addrs[side.index()]);
            ip(&["-n", ns, "addr", "add", &addr, "dev", side.interface()])?;
            ip(&["-n", ns, "link", "set", side.interface(), "up"])?;
            // Each side also talks to itself (a site's own processes, a relay's listen port).
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(pair)
    }

    /// The namespace of `side`.
    pub fn name(&self, side: Side) -> &str {
        &self.names[side.index()]
    }

    /// The veth address of `side`.
    pub fn addr(&self, side: Side) -> Ipv4Addr {
        self.addrs[side.index()]
    }

    /// `program` inside the namespace of `side` (`ip netns exec NAME program`; add its arguments
    /// with `.args`). `ip netns exec` execs the program in its own place, so the test is its
    /// parent and PR_SET_PDEATHSIG still ties it to the test.
    pub fn command(&self, side: Side, program: impl AsRef<OsStr>) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", self.name(side)]).arg(program);
        c
    }

    /// Runs `f` on a thread of this process whose network namespace is that of `side`: the
    /// sockets it makes belong there, and stay there when they are used from another thread.
    /// Start processes with `command` from the test's thread instead: the thread here ends with
    /// `f`, and a child tied to its parent thread (PR_SET_PDEATHSIG) would end with it.
    pub fn enter<T: Send>(&self, side: Side, f: impl FnOnce() -> T + Send) -> T {
        let path = format!("/run/netns/{}", self.name(side));
        let ns = std::fs::File::open(&path).unwrap_or_else(|e| panic!("opening {path}: {e}"));
        // A fresh thread, because setns(CLONE_NEWNET) moves only the calling thread: the test's
        // own thread stays where it was.
        std::thread::scope(|s| {
            s.spawn(|| {
                teleop_transport::sys::enter_network_namespace(ns.as_fd())
                    .unwrap_or_else(|e| panic!("setns {path}: {e}"));
                f()
            })
            .join()
            .unwrap_or_else(|p| std::panic::resume_unwind(p))
        })
    }
}

impl Drop for Pair {
    fn drop(&mut self) {
        // Runs on unwinding too: a failing test leaves neither namespace nor process.
        for name in &self.names {
            remove(name);
        }
    }
}

/// The base address of the /30 of pair `counter` of process `pid`: in 10.0.0.0/8 (2^22 blocks)
/// or 100.64.0.0/10 (2^20), from pid and counter, so that the logs of parallel tests never show
/// the same address for two links. (Two pairs could not talk even on equal addresses: each veth
/// exists only between its own two namespaces.)
fn subnet(pid: u32, counter: u32) -> u32 {
    const TEN: u32 = 10 << 24;
    const CGNAT: u32 = (100 << 24) | (64 << 16);
    // 16 pairs per process before the blocks of a neighbouring pid are reached.
    let block = (pid << 4 | (counter & 15)) % ((1 << 22) + (1 << 20));
    if block < 1 << 22 {
        TEN + (block << 2)
    } else {
        CGNAT + ((block - (1 << 22)) << 2)
    }
}

/// Where a test's two sites run: two namespaces, or this host's loopback when the machine cannot
/// make namespaces.
#[derive(Debug)]
pub enum Hosts {
    Netns(Pair),
    Loopback,
}

impl Hosts {
    /// A `Pair` when `available()`, else loopback, saying so. A machine that can make namespaces
    /// but fails to make this pair is a failure, not a fallback.
    pub fn new(tag: &str) -> Hosts {
        match available() {
            Ok(()) => Hosts::Netns(Pair::new(tag).unwrap_or_else(|e| panic!("netns pair: {e}"))),
            // Under CI the namespaces are what these tests are for (.ci/run installs iproute2).
            Err(reason) if std::env::var_os("CI").is_some() => {
                panic!("netns unavailable under CI: {reason}")
            }
            Err(reason) => {
                eprintln!("netns unavailable ({reason}): running over loopback");
                Hosts::Loopback
            }
        }
    }

    /// The address of `side`: its veth end, or 127.0.0.1.
    pub fn addr(&self, side: Side) -> Ipv4Addr {
        match self {
            Hosts::Netns(p) => p.addr(side),
            Hosts::Loopback => Ipv4Addr::LOCALHOST,
        }
    }

    /// `program` on `side`: inside its namespace, or a plain `Command`.
    pub fn command(&self, side: Side, program: impl AsRef<OsStr>) -> Command {
        match self {
            Hosts::Netns(p) => p.command(side, program),
            Hosts::Loopback => Command::new(program),
        }
    }

    /// Runs `f` with the network of `side` (see `Pair::enter`); on loopback, right here.
    pub fn enter<T: Send>(&self, side: Side, f: impl FnOnce() -> T + Send) -> T {
        match self {
            Hosts::Netns(p) => p.enter(side, f),
            Hosts::Loopback => f(),
        }
    }
}
