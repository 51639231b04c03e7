#![cfg(feature = "net")]
//! `teleop site` refusing to run (another scenario, no peer, a bad endpoint, a port in use, TLS
//! under another CA or half-configured) and a site losing its peer's supervisor mid-run, each
//! on two hosts (`common::netns`): the exit code, what the user reads, and nothing left behind.

use std::collections::BTreeSet;
use std::fs::File;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use teleop_link::credentials::HOW_TO_MAKE;
use teleop_transport::service::{remove_run_files, run_files};
use teleop_transport::stale::{run_folder, runs_on_disk};

use crate::common;
use common::netns::{Hosts, Side};
use common::{children_of, processes_of, summary, wait_until};
use teleop_record::outcome::OutcomeKind;

/// A hang guard for a site that should end by itself: far beyond any expected time, so that a
/// slow shared machine never fails a test (these bound nothing about speed).
const ENDS_WITHIN: Duration = Duration::from_secs(180);

/// Every command line seen naming the test's folder, sampled from /proc while the test runs: a
/// refusal ends quickly, and the run ids (and whether a role ever ran) must be known after.
type Seen = Arc<Mutex<BTreeSet<String>>>;

/// The processes one test starts, and what was seen of them. `Drop` SIGKILLs and reaps every
/// one (their roles and links follow by PR_SET_PDEATHSIG) and removes the iceoryx2 files of the
/// runs seen, so that a failing test leaves nothing behind either.
struct Test {
    hosts: Hosts,
    dir: tempfile::TempDir,
    children: Vec<Child>,
    seen: Seen,
    stop: Arc<AtomicBool>,
    sampler: Option<std::thread::JoinHandle<()>>,
}

/// A started `teleop`: its index in `Test::children` and where its output goes.
#[derive(Clone)]
struct Started {
    index: usize,
    stderr: PathBuf,
    out: PathBuf,
}

impl Test {
    fn new(tag: &str) -> Test {
        let hosts = Hosts::new(tag);
        let dir = tempfile::tempdir().unwrap();
        let seen: Seen = Default::default();
        let stop = Arc::new(AtomicBool::new(false));
        let sampler = {
            let (seen, stop) = (seen.clone(), Arc::clone(&stop));
            let key = dir.path().to_string_lossy().into_owned();
            std::thread::spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    for pid in processes_of(&key) {
                        if let Ok(c) = std::fs::read(format!("/proc/{pid}/cmdline")) {
                            let line = String::from_utf8_lossy(&c).replace('\0', " ");
                            seen.lock().unwrap().insert(line);
                        }
                    }
                    std::thread::sleep(Duration::from_millis(5));
                }
            })
        };
        Test {
            hosts,
            dir,
            children: Vec::new(),
            seen,
            stop,
            sampler: Some(sampler),
        }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// `teleop site ARGS` on `side`, recording into `<tmp>/<out>`, stdout and stderr to files.
    fn site(&mut self, side: Side, out: &str, args: &[&str]) -> Started {
        let started = Started {
            index: self.children.len(),
            stderr: self.path(&format!("{out}.stderr")),
            out: self.path(out),
        };
        let child = self
            .hosts
            .command(side, env!("CARGO_BIN_EXE_teleop"))
            .arg("site")
            .args(args)
            .arg("--out")
            .arg(&started.out)
            .arg("--no-plots")
            .stdin(Stdio::null())
            .stdout(File::create(self.path(&format!("{out}.stdout"))).unwrap())
            .stderr(File::create(&started.stderr).unwrap())
            .spawn()
            .unwrap();
        self.children.push(child);
        started
    }

    /// Waits (a hang guard only) for a started site to end: its exit code and its stderr.
    fn end(&mut self, site: &Started) -> (i32, String) {
        let child = &mut self.children[site.index];
        let mut status: Option<ExitStatus> = None;
        wait_until("a site to end by itself", ENDS_WITHIN, || {
            status = child.try_wait().unwrap();
            status.is_some()
        });
        let stderr = std::fs::read_to_string(&site.stderr).unwrap();
        eprintln!("--- {}: {:?}\n{stderr}", site.out.display(), status);
        (status.unwrap().code().unwrap_or(-1), stderr)
    }

    /// The run ids of the links and roles seen.
    fn run_ids(&self) -> BTreeSet<u64> {
        self.seen
            .lock()
            .unwrap()
            .iter()
            .filter_map(|line| {
                let mut words = line.split_whitespace();
                words.find(|w| *w == "--run-id")?;
                u64::from_str_radix(words.next()?, 16).ok()
            })
            .collect()
    }

    /// Whether a role process of this test was ever seen.
    fn a_role_ran(&self) -> bool {
        self.seen
            .lock()
            .unwrap()
            .iter()
            .any(|l| l.split_whitespace().nth(1) == Some("role"))
    }

    /// Whether a role process of a site whose folder name holds `part` was ever seen.
    fn a_role_ran_in(&self, part: &str) -> bool {
        self.seen
            .lock()
            .unwrap()
            .iter()
            .any(|l| l.split_whitespace().nth(1) == Some("role") && l.contains(part))
    }

    /// No process names the test's folder (after a bounded wait: a site's children are reaped
    /// just after it), and no iceoryx2 file of its runs is left in /tmp/iceoryx2 or /dev/shm.
    fn assert_nothing_left(&self) {
        let key = self.dir.path().to_string_lossy().into_owned();
        wait_until(
            "every process of the test to end",
            Duration::from_secs(30),
            || processes_of(&key).is_empty(),
        );
        for id in self.run_ids() {
            // A killed site supervisor's files are removed by a process its link starts once the
            // site's roles and link are gone: moments after, not at once.
            let limit = Duration::from_secs(30);
            let gone = || run_files(id).is_empty();
            let until = std::time::Instant::now() + limit;
            while !gone() && std::time::Instant::now() < until {
                std::thread::sleep(Duration::from_millis(20));
            }
            let files = run_files(id);
            assert!(files.is_empty(), "run {id:016x} left {files:?}");
        }
        // A run whose link ended before the sampler saw it is still found by its root, which
        // records its folder.
        let ours: Vec<u64> = runs_on_disk()
            .into_iter()
            .filter(|&id| run_folder(id).is_some_and(|f| f.starts_with(self.dir.path())))
            .collect();
        assert!(ours.is_empty(), "iceoryx2 roots of runs {ours:x?} left");
    }
}

impl Drop for Test {
    fn drop(&mut self) {
        for child in &mut self.children {
            let _ = child.kill();
            let _ = child.wait();
        }
        let key = self.dir.path().to_string_lossy().into_owned();
        // Best effort, never a panic in a drop: PDEATHSIG takes a moment to be delivered.
        for _ in 0..1000 {
            if processes_of(&key).is_empty() {
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        self.stop.store(true, Ordering::Relaxed);
        if let Some(s) = self.sampler.take() {
            let _ = s.join();
        }
        for id in self.run_ids() {
            remove_run_files(id);
        }
    }
}

/// `tcp/ADDR:PORT` at `side`.
fn at(test: &Test, proto: &str, side: Side, port: u16) -> String {
    format!("{proto}/{}:{port}", test.hosts.addr(side))
}

/// The lines of `stderr` that start with `error:`.
fn errors(stderr: &str) -> Vec<&str> {
    stderr.lines().filter(|l| l.starts_with("error:")).collect()
}

/// Rows of the run folder's trace (its header aside).
fn trace_rows(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("trace.csv")).map_or(0, |t| {
        t.lines()
            .filter(|l| *l != teleop_record::trace::HEADER)
            .count()
    })
}

/// Asserts that `stderr` has exactly one `error:` line and that it contains every one of `words`.
fn assert_one_error(stderr: &str, words: &[&str]) {
    let errors = errors(stderr);
    assert_eq!(errors.len(), 1, "one error line expected: {stderr}");
    for w in words {
        assert!(errors[0].contains(w), "`{w}` not in {:?}", errors[0]);
    }
}

#[test]
fn sites_with_different_scenarios_both_exit_2_before_any_role_starts() {
    let mut t = Test::new("mismatch");
    let endpoint = at(&t, "tcp", Side::B, 17811);
    // Different durations: the resolved scenarios, hence their hashes, differ.
    let slave = t.site(
        Side::B,
        "slave",
        &["slave", "--listen", &endpoint, "--set", "run.duration_s=2"],
    );
    let master = t.site(
        Side::A,
        "master",
        &[
            "master",
            "--connect",
            &endpoint,
            "--set",
            "run.duration_s=3",
        ],
    );
    for site in [&master, &slave] {
        let (code, stderr) = t.end(site);
        assert_eq!(code, 2, "{stderr}");
        assert_one_error(&stderr, &["another scenario"]);
        // The link's own line names the scenario, not the build, as the difference.
        assert!(
            stderr.contains("runs another scenario (its hash"),
            "{stderr}"
        );
        // The link runs first: the refusal comes before any role, so nothing was recorded.
        assert!(!site.out.join("summary.json").exists());
        assert_eq!(trace_rows(&site.out), 0, "{}", site.out.display());
    }
    assert!(
        !t.a_role_ran(),
        "a role started: {:?}",
        t.seen.lock().unwrap()
    );
    assert!(!t.run_ids().is_empty(), "the sampler never saw a link");
    t.assert_nothing_left();
}

#[test]
fn no_peer_within_wait_s_is_exit_1_connecting_or_listening() {
    let mut t = Test::new("nopeer");
    // B's address, where nobody listens: the connecting end's retries all fail.
    let nobody = at(&t, "tcp", Side::B, 17821);
    let master = t.site(
        Side::A,
        "master",
        &["master", "--connect", &nobody, "--wait-s", "1"],
    );
    let (code, stderr) = t.end(&master);
    assert_eq!(code, 1, "{stderr}");
    assert_one_error(&stderr, &["no peer answered within 1 s"]);
    assert!(!t.a_role_ran());

    let alone = at(&t, "tcp", Side::B, 17822);
    let slave = t.site(
        Side::B,
        "slave",
        &["slave", "--listen", &alone, "--wait-s", "1"],
    );
    let (code, stderr) = t.end(&slave);
    assert_eq!(code, 1, "{stderr}");
    assert_one_error(&stderr, &["no peer answered within 1 s"]);
    assert!(!t.a_role_ran());
    t.assert_nothing_left();
}

#[test]
fn a_bad_endpoint_is_exit_2_naming_the_flag_before_any_folder_exists() {
    let mut t = Test::new("endpoint");
    let cases: [(&str, &str, &[&str]); 3] = [
        ("--connect", "127.0.0.1:7447", &["not a zenoh endpoint"]),
        (
            "--listen",
            "quic/1.2.3.4:1",
            &["protocol `quic` is not built in"],
        ),
        ("--listen", "tcp/1.2.3.4", &["has no port"]),
    ];
    for (i, (flag, endpoint, words)) in cases.into_iter().enumerate() {
        let out = format!("bad{i}");
        let site = t.site(Side::A, &out, &["master", flag, endpoint]);
        let (code, stderr) = t.end(&site);
        assert_eq!(code, 2, "{flag} {endpoint}: {stderr}");
        assert_one_error(&stderr, &[&format!("error: {flag}: `{endpoint}`")]);
        assert_one_error(&stderr, words);
        assert!(!site.out.exists(), "{flag} {endpoint} made its run folder");
    }
    t.assert_nothing_left();
}

#[test]
fn a_port_in_use_is_exit_1_and_leaves_nothing_running() {
    let mut t = Test::new("inuse");
    let port = 17831;
    let addr = SocketAddr::new(t.hosts.addr(Side::B).into(), port);
    // Held inside B's namespace, where the site will try to listen; the socket stays there.
    let _holder = t.hosts.enter(Side::B, || TcpListener::bind(addr).unwrap());
    let endpoint = format!("tcp/{addr}");
    let slave = t.site(
        Side::B,
        "slave",
        &["slave", "--listen", &endpoint, "--wait-s", "5"],
    );
    let (code, stderr) = t.end(&slave);
    assert_eq!(code, 1, "{stderr}");
    // The link says what happened (zenoh's words); the supervisor's line says the link failed.
    assert!(
        stderr.contains(&format!("cannot listen at {endpoint}"))
            && stderr.contains("Address already in use"),
        "{stderr}"
    );
    assert_one_error(&stderr, &["the link process failed"]);
    assert!(!t.a_role_ran());
    t.assert_nothing_left();
}

/// Makes throw-away credentials in `dir` with `HOW_TO_MAKE`, each site's certificate naming its
/// address on this pair (not checked: `verify_name_on_connect` is off, but it is what a user does).
fn make_credentials(t: &Test, dir: &Path) {
    std::fs::create_dir_all(dir).unwrap();
    let recipe = HOW_TO_MAKE
        .replace("IP:10.0.0.1", &format!("IP:{}", t.hosts.addr(Side::A)))
        .replace("IP:10.0.0.2", &format!("IP:{}", t.hosts.addr(Side::B)));
    let out = std::process::Command::new("sh")
        .args(["-ec", &recipe])
        .current_dir(dir)
        .output()
        .expect("running sh (is openssl installed?)");
    assert!(
        out.status.success(),
        "HOW_TO_MAKE failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Waits until something accepts TCP connections at `addr` from inside `side`.
fn wait_for_listener(t: &Test, side: Side, addr: SocketAddr) {
    wait_until("the site to listen", ENDS_WITHIN, || {
        t.hosts.enter(side, || TcpStream::connect(addr).is_ok())
    });
}

#[test]
fn tls_runs_equal_the_reference_and_refuses_another_ca_or_half_a_configuration() {
    let mut t = Test::new("tls");
    let (ours, theirs) = (t.path("ours"), t.path("theirs"));
    make_credentials(&t, &ours);
    make_credentials(&t, &theirs);
    let (ours, theirs) = (ours.to_str().unwrap(), theirs.to_str().unwrap());
    let sim = t.path("sim");
    let status = common::teleop()
        .args(["sim", "--set", "run.duration_s=1", "--no-plots", "--out"])
        .arg(&sim)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());

    let endpoint = at(&t, "tls", Side::B, 17841);
    let run = ["--mode", "lockstep", "--set", "run.duration_s=1"];
    let slave = t.site(
        Side::B,
        "slave",
        &[
            &["slave", "--listen", &endpoint, "--credentials", ours][..],
            &run,
        ]
        .concat(),
    );
    let master = t.site(
        Side::A,
        "master",
        &[
            &["master", "--connect", &endpoint, "--credentials", ours][..],
            &run,
        ]
        .concat(),
    );
    for site in [&master, &slave] {
        let (code, stderr) = t.end(site);
        assert_eq!(code, 0, "{stderr}");
        let (a, b) = (
            std::fs::read(sim.join("trace.csv")).unwrap(),
            std::fs::read(site.out.join("trace.csv")).unwrap(),
        );
        assert!(
            a == b,
            "{}: trace differs from teleop sim's",
            site.out.display()
        );
        assert_eq!(summary(&site.out).outcome, OutcomeKind::Completed);
    }

    // The slave site under another CA: the handshakes fail, which the connecting end reads as
    // nobody answering.
    let endpoint = at(&t, "tls", Side::B, 17842);
    let addr: SocketAddr = endpoint.strip_prefix("tls/").unwrap().parse().unwrap();
    let slave = t.site(
        Side::B,
        "slave-other-ca",
        &[
            "slave",
            "--listen",
            &endpoint,
            "--credentials",
            theirs,
            "--wait-s",
            "20",
        ],
    );
    // Listening before the master starts, so that its whole wait meets a refusing listener.
    wait_for_listener(&t, Side::B, addr);
    let master = t.site(
        Side::A,
        "master-other-ca",
        &[
            "master",
            "--connect",
            &endpoint,
            "--credentials",
            ours,
            "--wait-s",
            "3",
        ],
    );
    let (code, stderr) = t.end(&master);
    assert_eq!(code, 1, "{stderr}");
    assert_one_error(&stderr, &["no peer answered within 3 s"]);
    let (code, stderr) = t.end(&slave);
    assert_eq!(code, 1, "{stderr}");
    assert_one_error(&stderr, &["no peer answered within 20 s"]);
    assert!(!t.a_role_ran_in("other-ca"));

    // Half a TLS configuration, refused before anything starts.
    let plain = at(&t, "tcp", Side::B, 17843);
    let site = t.site(
        Side::A,
        "creds-tcp",
        &["master", "--connect", &plain, "--credentials", ours],
    );
    let (code, stderr) = t.end(&site);
    assert_eq!(code, 2, "{stderr}");
    assert_one_error(&stderr, &["--credentials", "not a tls/ endpoint"]);
    assert!(!site.out.exists());
    let site = t.site(Side::A, "tls-nocreds", &["master", "--connect", &endpoint]);
    let (code, stderr) = t.end(&site);
    assert_eq!(code, 2, "{stderr}");
    assert_one_error(&stderr, &["--connect", "give --credentials DIR"]);
    assert!(!site.out.exists());
    t.assert_nothing_left();
}

#[test]
fn a_killed_slave_site_supervisor_takes_its_site_down_and_the_master_site_ends_safe() {
    let mut t = Test::new("killed");
    let endpoint = at(&t, "tcp", Side::B, 17851);
    // Realtime, long enough to be still going when killed; a watchdog that a stall of the
    // shared machine does not trip.
    let run = [
        "--mode",
        "realtime",
        "--set",
        "run.duration_s=20",
        "--set",
        "safety.watchdog_ticks=500",
    ];
    let slave = t.site(
        Side::B,
        "slave",
        &[&["slave", "--listen", &endpoint][..], &run].concat(),
    );
    let master = t.site(
        Side::A,
        "master",
        &[&["master", "--connect", &endpoint][..], &run].concat(),
    );
    // Both sites' roles tick: both traces grow.
    let size = |s: &Started| std::fs::metadata(s.out.join("trace.csv")).map_or(0, |m| m.len());
    for site in [&slave, &master] {
        let first = {
            let mut first = 0;
            wait_until("rows in the trace", ENDS_WITHIN, || {
                first = size(site);
                first > 0
            });
            first
        };
        wait_until("the trace to grow", ENDS_WITHIN, || size(site) > first);
    }
    let supervisor = t.children[slave.index].id();
    let site_processes = children_of(supervisor);
    assert_eq!(
        site_processes.len(),
        3,
        "link and two roles: {site_processes:?}; the slave site: {:?}, said: {}",
        t.children[slave.index].try_wait(),
        std::fs::read_to_string(&slave.stderr).unwrap()
    );
    t.children[slave.index].kill().unwrap();
    t.children[slave.index].wait().unwrap();
    // Its roles and link follow it (PR_SET_PDEATHSIG).
    let slave_dir = slave.out.to_string_lossy().into_owned();
    wait_until(
        "the slave site's processes to end",
        Duration::from_secs(30),
        || {
            site_processes
                .iter()
                .all(|(pid, _)| !Path::new(&format!("/proc/{pid}")).exists())
                && processes_of(&slave_dir).is_empty()
        },
    );

    let (code, stderr) = t.end(&master);
    let s = summary(&master.out);
    eprintln!("master site: outcome {}, reason {:?}", s.outcome, s.reason);
    assert_eq!(code, 1, "{stderr}");
    assert_ne!(s.outcome, OutcomeKind::Completed);
    assert!(s.reason.as_ref().is_some_and(|r| !r.is_empty()), "{s}");
    t.assert_nothing_left();
}
