#![cfg(feature = "net")]
//! Two sites (`teleop site`, docs/sites.md) in two network namespaces joined by a veth, or over
//! loopback where the machine cannot make namespaces: lockstep equals `teleop sim` on both
//! sites; realtime through a relay that adds delay and jitter completes with TDPA; a partition
//! drives both robots safe, and with `safety.recover` they resume when it heals. Each site's
//! run.mcap, read by Python's `mcap` (`common::mcap`), has every channel.

use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use crate::common;

use common::mcap::{assert_complete, has_python, python, read};
use common::netns::{Hosts, Side};
use common::{ended, first_safe_tick, hlog_counts, summary, teleop};
use teleop_record::outcome::OutcomeKind;
use teleop_record::summary::{ProcessName, Site, Summary};
use teleop_scenario::{Channel, Process};

/// A process the test started (a site or the relay): SIGTERMed, then killed, and reaped when
/// dropped, so that a failing test leaves none.
struct Started(Child);

impl Drop for Started {
    fn drop(&mut self) {
        if matches!(self.0.try_wait(), Ok(None)) {
            let _ = teleop_transport::sys::send_signal(self.0.id() as i32, libc::SIGTERM);
            let until = Instant::now() + Duration::from_secs(10);
            while matches!(self.0.try_wait(), Ok(None)) && Instant::now() < until {
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = self.0.kill();
        }
        let _ = self.0.wait();
    }
}

impl Started {
    /// Waits for the process to end by itself (bounded generously: a hung site is a failure).
    fn wait(&mut self, what: &str) -> ExitStatus {
        let until = Instant::now() + Duration::from_secs(180);
        loop {
            if let Some(status) = self.0.try_wait().unwrap() {
                return status;
            }
            assert!(Instant::now() < until, "{what} did not end");
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

/// A free TCP port on `side`'s address (bound and let go: nothing else on a test namespace
/// takes it meanwhile; on loopback the kernel does not hand it out again at once).
fn free_port(hosts: &Hosts, side: Side) -> u16 {
    let ip = hosts.addr(side);
    hosts.enter(side, move || {
        std::net::TcpListener::bind((ip, 0))
            .unwrap()
            .local_addr()
            .unwrap()
            .port()
    })
}

/// Starts `teleop site NAME ARGS` on `side`, recording into `dir`.
fn site(hosts: &Hosts, side: Side, name: &str, args: &[String], dir: &Path) -> Started {
    let child = hosts
        .command(side, env!("CARGO_BIN_EXE_teleop"))
        .arg("site")
        .arg(name)
        .args(args)
        .arg("--out")
        .arg(dir)
        .arg("--no-plots")
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(dir.with_extension("log")).unwrap())
        .spawn()
        .unwrap();
    Started(child)
}

/// The relay between the sites (`teleop-relay`, beside `teleop`), on `side`, forwarding to
/// `target`; returns it and the address it listens on.
fn relay(
    hosts: &Hosts,
    side: Side,
    proto: &str,
    target: SocketAddr,
    delay: &[&str],
) -> (Started, SocketAddr) {
    let path = Path::new(env!("CARGO_BIN_EXE_teleop")).with_file_name("teleop-relay");
    assert!(
        path.exists(),
        "{} is missing: cargo build --release -p teleop-relay",
        path.display()
    );
    let mut child = hosts
        .command(side, path)
        .arg(proto)
        .arg("--listen")
        .arg(format!("{}:0", hosts.addr(side)))
        .arg("--target")
        .arg(target.to_string())
        .args(delay)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let addr = line
        .trim()
        .strip_prefix("listening ")
        .unwrap_or_else(|| panic!("the relay said {line:?}"))
        .parse()
        .unwrap();
    (Started(child), addr)
}

fn strings(args: &[&str]) -> Vec<String> {
    args.iter().map(|s| s.to_string()).collect()
}

/// The arguments of a realtime run of `duration_s` seconds, then `more`. The watchdog is 500
/// ticks: silence a robot rides out, above a relay's hop and above what a machine busy with
/// other tests adds at the start (a 20 ms watchdog trips there under load), so that what ends a
/// run is what the test does to it.
fn realtime(duration_s: u64, more: &[&str]) -> Vec<String> {
    let mut args = strings(&["--mode", "realtime", "--set"]);
    args.push(format!("run.duration_s={duration_s}"));
    args.extend(strings(&["--set", "safety.watchdog_ticks=500"]));
    args.extend(strings(more));
    args
}

/// Robots that go safe in a gap of the network and resume after it, with a hand gentle enough
/// for the damped master while its partner is cut off (as in tests/faults.rs).
const RESUMING: [&str; 4] = [
    "--set",
    "safety.recover=true",
    "--set",
    "operator.force={kind=\"sine\",amplitude=[30.0,0.0],omega=2.0}",
];

/// A free address on B for the slave site to listen at.
fn listen_on_b(hosts: &Hosts) -> SocketAddr {
    (hosts.addr(Side::B), free_port(hosts, Side::B)).into()
}

/// Runs the slave site listening on B and the master site connecting on A (through `via`, if
/// given, else straight), both with `args`; returns both exit statuses.
struct TwoSites {
    master: PathBuf,
    slave: PathBuf,
    _tmp: tempfile::TempDir,
}

fn folders() -> TwoSites {
    let tmp = tempfile::tempdir().unwrap();
    TwoSites {
        master: tmp.path().join("master"),
        slave: tmp.path().join("slave"),
        _tmp: tmp,
    }
}

/// Starts the slave site listening at `listen` on B and the master site connecting to `connect`
/// on A, both with `run`; returns them (master first) and their folders.
fn two_sites(
    hosts: &Hosts,
    run: &[String],
    listen: &str,
    connect: &str,
) -> (Started, Started, TwoSites) {
    let f = folders();
    let args = |flag: &str, endpoint: &str| {
        let mut args = run.to_vec();
        args.extend(strings(&[flag, endpoint]));
        args
    };
    let slave = site(hosts, Side::B, "slave", &args("--listen", listen), &f.slave);
    let master = site(
        hosts,
        Side::A,
        "master",
        &args("--connect", connect),
        &f.master,
    );
    (master, slave, f)
}

/// Starts the slave site listening on B and the master site connecting to it through a relay
/// (`proto`, with `relay_args`) on A's side of the veth, both with `run`; returns the relay, the
/// sites (master first) and their folders.
fn through_relay(
    hosts: &Hosts,
    proto: &str,
    relay_args: &[&str],
    run: &[String],
) -> (Started, Started, Started, TwoSites) {
    let listen = listen_on_b(hosts);
    let (relay, via) = relay(hosts, Side::A, proto, listen, relay_args);
    let (master, slave, f) = two_sites(
        hosts,
        run,
        &format!("{proto}/{listen}"),
        &format!("{proto}/{via}"),
    );
    (relay, master, slave, f)
}

fn trace(dir: &Path) -> Vec<u8> {
    std::fs::read(dir.join("trace.csv")).unwrap()
}

/// What the link reported: sent, received, lost, and the offset within its own uncertainty
/// (on one machine the clocks are one: the estimate's error bound must contain zero).
fn assert_link_is_sound(summary: &Summary) {
    let link = summary
        .link
        .as_ref()
        .expect("a site's summary has its link's figures");
    assert!(link.pings > 0, "{link:?}");
    // One host, one clock: the true offset 0 lies within the estimate's ±RTT/2 (rounding: 1 µs).
    assert!(
        link.offset_us.abs() <= link.offset_uncertainty_us + 1.0,
        "{link:?}"
    );
    assert_eq!(link.rejected, 0, "{link:?}");
}

/// A site's link figures.
fn link(summary: &Summary) -> &teleop_record::summary::LinkFigures {
    summary
        .link
        .as_ref()
        .expect("a site's summary has its link's figures")
}

/// Both sites in lockstep with the scenario arguments `args` over TCP, run to their end, and
/// `teleop sim` of the same set-up: the sites' folders and the reference's trace.
fn lockstep_on_two_sites_and_sim(hosts: &Hosts, args: &[&str]) -> (TwoSites, Vec<u8>) {
    let endpoint = format!("tcp/{}", listen_on_b(hosts));
    let mut run = strings(&["--mode", "lockstep"]);
    run.extend(strings(args));
    let (mut master, mut slave, f) = two_sites(hosts, &run, &endpoint, &endpoint);
    assert!(master.wait("the master site").success());
    assert!(slave.wait("the slave site").success());
    let reference = f._tmp.path().join("sim");
    let status = teleop()
        .arg("sim")
        .args(args)
        .arg("--out")
        .arg(&reference)
        .arg("--no-plots")
        .arg("--no-mcap")
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let expected = trace(&reference);
    (f, expected)
}

#[test]
fn lockstep_on_two_sites_equals_the_reference_on_both_with_tick_delays() {
    let hosts = Hosts::new("lock");
    let (f, expected) = lockstep_on_two_sites_and_sim(
        &hosts,
        &[
            "--set",
            "run.duration_s=1.5",
            "--fault",
            "kind=delay,channel=master/to-slave,ticks=5",
            "--fault",
            "kind=delay,channel=slave/to-master,ticks=3,jitter_ticks=2",
        ],
    );
    assert_eq!(trace(&f.master), expected, "the master site's trace");
    assert_eq!(trace(&f.slave), expected, "the slave site's trace");
    let (m, s) = (summary(&f.master), summary(&f.slave));
    for (sum, site) in [(&m, Site::Master), (&s, Site::Slave)] {
        assert_eq!(sum.outcome, OutcomeKind::Completed);
        assert_eq!(sum.site, Some(site));
        assert!(sum.reference().unwrap().equal);
        assert_link_is_sound(sum);
        assert_eq!(link(sum).lost, 0);
        assert_eq!(link(sum).reordered, 0);
        // In lockstep a robot waits for the link, which so never falls a buffer behind.
        assert_eq!(link(sum).dropped_local, 0);
    }
    // Every sample one site sent reached the other (four channels, every tick).
    assert_eq!(link(&m).sent, link(&s).received);
    assert_eq!(link(&s).sent, link(&m).received);
    assert_eq!(link(&m).sent, 4 * 1500);
    // Each site measured the hop of the bilateral sample it received, once per tick, and has
    // the other site's report of the hop of each it sent.
    for dir in [&f.master, &f.slave] {
        let counts = hlog_counts(dir);
        assert_eq!(counts["link/slave-to-master"], 1500, "{}", dir.display());
        assert_eq!(counts["link/master-to-slave"], 1500, "{}", dir.display());
    }
    // Each site's run.mcap has every channel, the other site's through its link, a message a
    // tick, as Python's reader reads it.
    if has_python() {
        let python = python();
        for (dir, driver) in [(&f.master, "site master"), (&f.slave, "site slave")] {
            let report = read(&python, &dir.join("run.mcap"), false);
            assert_eq!(
                assert_complete(&report, dir, driver),
                1500,
                "{}",
                dir.display()
            );
        }
    }
}

/// Two Pandas at a wall on two sites: the link carries the chains' six task coordinates and
/// seven joints as it carries the planar arm's, and both sites equal `teleop sim`.
#[test]
fn two_pandas_on_two_sites_equal_the_reference_in_lockstep() {
    let hosts = Hosts::new("panda");
    let (f, expected) = lockstep_on_two_sites_and_sim(
        &hosts,
        &["scenarios/panda-wall.toml", "--set", "run.duration_s=0.5"],
    );
    assert!(String::from_utf8_lossy(&expected).starts_with("tick,t,x_m_1,x_m_2,x_m_3,"));
    assert_eq!(trace(&f.master), expected, "the master site's trace");
    assert_eq!(trace(&f.slave), expected, "the slave site's trace");
    for dir in [&f.master, &f.slave] {
        let sum = summary(dir);
        assert_eq!(sum.outcome, OutcomeKind::Completed, "{}", dir.display());
        assert!(sum.reference().unwrap().equal, "{}", dir.display());
        assert_eq!(link(&sum).lost, 0);
    }
}

#[test]
fn realtime_through_a_relay_with_delay_and_jitter_completes_with_tdpa() {
    let hosts = Hosts::new("relay");
    // The watchdog above the network's 12 ms.
    let run = realtime(3, &["--set", "controller.passivity=tdpa"]);
    // 10 ms ± 2 ms each way.
    let delay = ["--delay-ms", "10", "--jitter-ms", "2", "--seed", "7"];
    let (_relay, mut master, mut slave, f) = through_relay(&hosts, "tcp", &delay, &run);
    let (ms, ss) = (master.wait("the master site"), slave.wait("the slave site"));
    let (m, s) = (summary(&f.master), summary(&f.slave));
    let said = |s: &Summary| format!("{} ({:?}), {:?}", s.outcome, s.reason, s.faults);
    assert!(ms.success(), "master: {}\nslave: {}", said(&m), said(&s));
    assert!(ss.success(), "slave: {}\nmaster: {}", said(&s), said(&m));
    for sum in [&m, &s] {
        assert_eq!(sum.outcome, OutcomeKind::Completed);
        assert_eq!(sum.ticks, 3000);
        assert_link_is_sound(sum);
        // The relay holds every segment at least 8 ms each way.
        let link = link(sum);
        assert!(link.round_trip_p50_us >= 16_000.0, "{link:?}");
    }
    // A real 10 ms hop: the robots get older samples than their tick's, and say so.
    assert!(m.channels[&Channel::SlaveToMaster].late.unwrap() > 0);
    assert_eq!(hlog_counts(&f.master)["link/slave-to-master"], 3000);
}

#[test]
fn a_partition_drives_both_robots_safe() {
    let hosts = Hosts::new("part");
    // The watchdog well above what a machine busy with other tests adds: what ends the run must
    // be the partition.
    let run = realtime(30, &[]);
    let (mut relay, mut master, mut slave, f) = through_relay(&hosts, "tcp", &[], &run);
    // Both sites tick (their traces grow), then the network between them goes.
    let until = Instant::now() + Duration::from_secs(60);
    while ![&f.master, &f.slave]
        .iter()
        .all(|d| std::fs::metadata(d.join("trace.csv")).is_ok_and(|m| m.len() > 50_000))
    {
        let ended = (master.0.try_wait().unwrap(), slave.0.try_wait().unwrap());
        let log =
            |d: &PathBuf| std::fs::read_to_string(d.with_extension("log")).unwrap_or_default();
        assert!(
            Instant::now() < until && ended == (None, None),
            "the sites did not both tick: {ended:?}\nmaster: {}\nslave: {}",
            log(&f.master),
            log(&f.slave)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = teleop_transport::sys::send_signal(relay.0.id() as i32, libc::SIGKILL);
    relay.wait("the relay");
    let (ms, ss) = (master.wait("the master site"), slave.wait("the slave site"));
    assert_eq!(ms.code(), Some(1));
    assert_eq!(ss.code(), Some(1));
    for (dir, robot) in [(&f.master, "master"), (&f.slave, "slave")] {
        let sum = summary(dir);
        assert_eq!(sum.outcome, OutcomeKind::SafeStop, "{sum}");
        // The robot of each site went safe through its own watchdog: the silence of the other.
        let reason = sum.reason.as_deref().unwrap();
        assert!(
            reason.contains(robot) && reason.contains("watchdog"),
            "{reason}"
        );
    }
}

#[test]
fn with_safety_recover_both_robots_resume_when_a_partition_heals() {
    let hosts = Hosts::new("heal");
    let ticks = 15_000;
    let run = realtime(ticks / 1000, &RESUMING);
    let (relay, mut master, mut slave, f) = through_relay(&hosts, "tcp", &[], &run);
    common::wait_until("both sites ticking", Duration::from_secs(120), || {
        [&f.master, &f.slave]
            .iter()
            .all(|d| std::fs::metadata(d.join("trace.csv")).is_ok_and(|m| m.len() > 50_000))
    });
    // The network stalls (the relay frozen: its connections stay up, nothing crosses) for four
    // watchdogs, then heals: what was held back arrives, and the robots take their partners'
    // samples again.
    let pid = relay.0.id() as i32;
    let _ = teleop_transport::sys::send_signal(pid, libc::SIGSTOP);
    std::thread::sleep(Duration::from_secs(2));
    let _ = teleop_transport::sys::send_signal(pid, libc::SIGCONT);
    let (ms, ss) = (master.wait("the master site"), slave.wait("the slave site"));
    for (dir, status, robot) in [
        (&f.master, ms, Process::Master),
        (&f.slave, ss, Process::Slave),
    ] {
        let sum = summary(dir);
        assert_eq!(sum.outcome, OutcomeKind::Completed, "{robot:?} site: {sum}");
        assert_eq!(status.code(), Some(0), "{robot:?} site");
        // The robot of each site went safe in the stall (its watchdog: the other site's silence),
        // and the run went on to its last tick.
        let safe = first_safe_tick(&sum, robot)
            .unwrap_or_else(|| panic!("the {robot:?} never went safe: {:?}", sum.faults));
        assert!(safe < ticks - 2_000, "{robot:?} safe at {safe}");
        let csv = String::from_utf8(trace(dir)).unwrap();
        let last: u64 = csv
            .lines()
            .last()
            .unwrap()
            .split(',')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(last, ticks - 1, "{robot:?} site's trace ends early");
        // TCP held back what it could not deliver, and delivered it.
        assert_eq!(link(&sum).lost, 0, "{:?}", link(&sum));
        assert_link_is_sound(&sum);
    }
}

/// Starts a realtime run of both sites straight over TCP, waits until both trace, and returns
/// them with their folders.
fn both_ticking(hosts: &Hosts, run: &[String]) -> (Started, Started, TwoSites) {
    let endpoint = format!("tcp/{}", listen_on_b(hosts));
    let (master, slave, f) = two_sites(hosts, run, &endpoint, &endpoint);
    common::wait_until("both sites ticking", Duration::from_secs(120), || {
        [&f.master, &f.slave]
            .iter()
            .all(|d| std::fs::metadata(d.join("trace.csv")).is_ok_and(|m| m.len() > 50_000))
    });
    (master, slave, f)
}

#[test]
fn a_killed_link_is_restarted_and_both_sites_go_on() {
    let hosts = Hosts::new("link");
    let mut run = realtime(8, &["--set", "supervisor.restart=on-failure"]);
    // How long the new link takes to meet its peer again depends on the machine's load (about
    // 0.2 s here, longer with other tests running): the robots may go safe in the gap and
    // resume, as with a partition that heals.
    run.extend(strings(&RESUMING));
    let (mut master, mut slave, f) = both_ticking(&hosts, &run);
    let (pid, _) = common::children_of(slave.0.id())
        .into_iter()
        .find(|(_, cmd)| cmd.contains(" link "))
        .expect("the slave site's link");
    let _ = teleop_transport::sys::send_signal(pid as i32, libc::SIGKILL);
    let (ms, ss) = (master.wait("the master site"), slave.wait("the slave site"));
    let (m, s) = (summary(&f.master), summary(&f.slave));
    assert!(ms.success() && ss.success(), "master {m}\nslave {s}");
    for sum in [&m, &s] {
        assert_eq!(sum.outcome, OutcomeKind::Completed, "{sum}");
    }
    // The slave site restarted the link (the two roles it speaks for resumed at a later tick).
    let restarted = ended(&s);
    assert_eq!(restarted.len(), 2, "{:?}", s.faults);
    for e in restarted {
        assert!(
            e.reaction.starts_with("restarted; resumes at tick"),
            "{e:?}"
        );
    }
    // The new link met the site's roles numbering well under way: a new stream, no drop.
    assert_eq!(link(&s).dropped_local, 0, "{:?}", link(&s));
    // Both sites recorded rows to the run's last tick (a row needs both sites' samples): the
    // new link carried both ways. The gap while it met its peer is rows given up.
    for dir in [&f.master, &f.slave] {
        let csv = String::from_utf8(trace(dir)).unwrap();
        let last = csv.lines().last().unwrap().split(',').next().unwrap();
        assert_eq!(last, "7999", "{}", dir.display());
    }
}

#[test]
fn realtime_over_lossy_udp_completes_and_counts_the_loss() {
    let hosts = Hosts::new("udp");
    let run = realtime(3, &["--set", "controller.passivity=tdpa"]);
    // 5 ms ± 1 ms each way, 1 % of the datagrams lost, order kept (as queues jitter).
    let delay = [
        "--delay-ms",
        "5",
        "--jitter-ms",
        "1",
        "--loss",
        "0.01",
        "--seed",
        "11",
        "--keep-order",
    ];
    let (_relay, mut master, mut slave, f) = through_relay(&hosts, "udp", &delay, &run);
    let (ms, ss) = (master.wait("the master site"), slave.wait("the slave site"));
    let (m, s) = (summary(&f.master), summary(&f.slave));
    assert!(ms.success() && ss.success(), "master {m}\nslave {s}");
    for sum in [&m, &s] {
        assert_eq!(sum.outcome, OutcomeKind::Completed, "{sum}");
        assert_link_is_sound(sum);
        let link = link(sum);
        // What was lost is counted, and the rest arrived: received + lost = what the other
        // site sent (zenoh batches several samples a datagram, so a lost datagram is several).
        assert!(link.lost > 0, "{link:?}");
        assert!(link.received > 0, "{link:?}");
    }
    let sent_by_slave = link(&s).sent;
    let m_link = link(&m);
    // Loss is counted by sequence numbers up to the last that arrived.
    assert!(m_link.received + m_link.lost <= sent_by_slave, "{m_link:?}");
}

#[test]
fn lockstep_over_udp_is_refused() {
    let out = teleop()
        .args([
            "site",
            "master",
            "--mode",
            "lockstep",
            "--connect",
            "udp/127.0.0.1:9",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("lockstep") && stderr.contains("tcp/"),
        "{stderr}"
    );
}

#[test]
#[cfg_attr(teleop_no_fifo, ignore = "this user may not use SCHED_FIFO")]
fn rt_on_two_sites_grants_fifo_to_each_sites_roles_and_link() {
    // Whether this user may hand out SCHED_FIFO at all (root here; not on every CI box).
    let probe = std::process::Command::new("chrt")
        .args(["-f", "10", "true"])
        .status();
    assert!(
        probe.is_ok_and(|s| s.success()),
        "this user may not use SCHED_FIFO"
    );
    let hosts = Hosts::new("rt");
    let endpoint = format!("tcp/{}", listen_on_b(&hosts));
    let run = realtime(1, &["--rt", "10"]);
    let (mut master, mut slave, f) = two_sites(&hosts, &run, &endpoint, &endpoint);
    assert!(master.wait("the master site").success());
    assert!(slave.wait("the slave site").success());
    use ProcessName::{Environment, Link, Master, Operator, Slave};
    for (dir, processes) in [
        (&f.master, [Operator, Master, Link]),
        (&f.slave, [Slave, Environment, Link]),
    ] {
        let s = summary(dir);
        assert_eq!(s.outcome, OutcomeKind::Completed);
        for process in processes {
            let p = s.processes[process].scheduled.as_ref();
            let p = p.unwrap_or_else(|| panic!("{process:?}: no scheduling"));
            assert_eq!(p.sched, "fifo:10", "{process:?}: {p:?}");
            assert!(p.memory_locked, "{process:?}: {p:?}");
        }
        let supervisor = s.processes.supervisor.as_ref().unwrap().scheduled.as_ref();
        assert_eq!(supervisor.unwrap().sched, "fifo:9");
        let info: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("run.json")).unwrap()).unwrap();
        assert_eq!(info["state"], "completed");
    }
}
