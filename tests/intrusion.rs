//! A foreign publisher on a live run (the attack, in Rust): another process of the same
//! user opens the run's `master/to-slave` service with iceoryx2 and tries to publish forged
//! samples. The service has room for the master's publisher only, so it is refused, and the
//! lockstep run's trace still equals the reference.
//!
//! No timing luck: the scenario stops the operator early in the run (SIGSTOP, for far longer than
//! the test needs), which freezes a lockstep run's whole dataflow at a tick; the intruder attacks
//! the frozen, live run, and the test continues the operator once it is done.
//!
//! What pinning cannot stop, a process that takes a channel's slot while its producer is down
//! (here: a killed slave, whose dead node the intruder's own node creation removes while the
//! supervisor is stopped), is shown detected and reported: the publisher on the service, and its
//! samples, rejected by the recorder.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use teleop_scenario::topology::READY;
use teleop_scenario::{Channel, Process};
use teleop_transport::payload::{BilateralSample, Header, Pins, ReadySample};
use teleop_transport::pin::publisher_pid;
use teleop_transport::service::{Session, Settings, remove_run_files};

use teleop_record::outcome::OutcomeKind;
use teleop_record::summary::Seen;

use crate::common;
use common::{assert_cleaned_up, children_of, intrusions, summary, teleop, wait_until};

/// The intruder's run id, hex, when this binary runs as the intruder.
const INTRUDER: &str = "TELEOP_INTRUDER_RUN";
/// The master's pid, for the intruder's forged ready word.
const MASTER_PID: &str = "TELEOP_INTRUDER_MASTER";
/// How far the forged samples shift the master's position, m.
const SHIFT: f64 = 0.05;

/// The intruder's side: opens the run's `master/to-slave` and tries to publish forged samples
/// (the master's own, 5 cm off, with the run id and tick they carry); then, on the ready service
/// (which has room for several publishers), says it is the master, announcing its own publisher
/// for the master's channels. Reports what happened on stdout, one `key value` line each. Does
/// nothing unless started by the test below.
#[test]
fn intruder_process() {
    let Ok(id) = std::env::var(INTRUDER) else {
        return;
    };
    let run_id = u64::from_str_radix(&id, 16).unwrap();
    let session = Session::new(run_id, "intruder").unwrap();
    let channel = Channel::MasterToSlave.name();
    let service = session.open::<BilateralSample>(channel).unwrap();
    let holders: Vec<String> = service
        .publishers()
        .into_iter()
        .map(|p| publisher_pid(p).to_string())
        .collect();
    println!("\nholders {}", holders.join(","));
    // With more room asked for, the service does not open at all.
    let wider = Settings {
        max_publishers: 2,
        ..Settings::RUN
    };
    println!(
        "wider {}",
        match session.open_with::<BilateralSample>(channel, &wider) {
            Ok(_) => "opened".to_string(),
            Err(e) => format!("refused {e}"),
        }
    );
    match service.publisher() {
        Err(e) => println!("publisher refused {e}"),
        Ok(mut forger) => {
            // Got in: copy the master's latest sample, shifted, for the ticks that follow.
            let mut spy = service.quiet_subscriber(64).unwrap();
            let mut latest: Option<BilateralSample> = None;
            while let Some((s, _)) = spy.try_receive().unwrap() {
                latest = Some(s);
            }
            let base = latest.unwrap_or_default();
            let mut forged = 0;
            for k in base.header.tick..base.header.tick + 1000 {
                let mut s = base;
                s.x[0] += SHIFT;
                s.header = Header::default();
                if forger.publish(k, s, 0).is_ok() {
                    forged += 1;
                }
            }
            println!("publisher created; forged {forged}");
        }
    }
    let master_pid: u32 = std::env::var(MASTER_PID).unwrap().parse().unwrap();
    let mut ready = session
        .open::<ReadySample>(READY)
        .unwrap()
        .publisher()
        .unwrap();
    let mut outputs = Pins::default();
    for c in common::between_roles() {
        if c.spec().producer == Process::Master {
            outputs[c.index()] = ready.id();
        }
    }
    let word = ReadySample {
        pid: master_pid,
        process: Process::Master.index() as u32,
        outputs,
        ..ReadySample::default()
    };
    ready.publish(0, word, 0).unwrap();
    println!("intruder-attacked");
    // Kept until the test says the run is over: a sample whose publisher has gone may never be
    // delivered.
    let _ = std::io::Read::read_to_end(&mut std::io::stdin(), &mut Vec::new());
    println!("intruder-done");
}

/// The squatter's run id, hex, when this binary runs as the squatter.
const SQUATTER: &str = "TELEOP_SQUATTER_RUN";

/// The squatter's side: once the slave has been killed (and before the supervisor has noticed),
/// takes the publisher slot of `slave/tool` and publishes forged tips for the ticks the master is
/// at; keeps the slot until its stdin closes. Does nothing unless started by the test below.
#[test]
fn squatter_process() {
    use teleop_transport::payload::KinematicsSample;
    let Ok(id) = std::env::var(SQUATTER) else {
        return;
    };
    // Creating a node removes the run's dead nodes (iceoryx2's default): the killed slave's, and
    // with it the publisher that held the slot.
    let session = Session::new(u64::from_str_radix(&id, 16).unwrap(), "squatter").unwrap();
    let tool = session
        .open::<KinematicsSample>(Channel::SlaveTool.name())
        .unwrap();
    let mut forger = None;
    wait_until("the slave/tool slot", Duration::from_secs(30), || {
        session.clean_dead_nodes();
        forger = tool.publisher().ok();
        forger.is_some()
    });
    let mut forger = forger.unwrap();
    let mut handle = session
        .open::<KinematicsSample>(Channel::MasterHandle.name())
        .unwrap()
        .quiet_subscriber(64)
        .unwrap();
    // The master runs on (its supervisor stopped, its partner gone): its tick is the run's.
    let mut tick = None;
    wait_until("a master sample", Duration::from_secs(30), || {
        while let Ok(Some((s, _))) = handle.try_receive() {
            tick = Some(s.header.tick);
        }
        tick.is_some()
    });
    let from = tick.unwrap();
    for k in from..from + 100 {
        let forged = KinematicsSample {
            x: [0.5, 0.5, 0.0, 0.0, 0.0, 0.0],
            ..KinematicsSample::default()
        };
        forger.publish(k, forged, 0).unwrap();
    }
    println!("\nsquatter-attacked {from}");
    let _ = std::io::Read::read_to_end(&mut std::io::stdin(), &mut Vec::new());
    println!("squatter-done");
}

/// Kills what the test started and removes the run's files however the test ends.
struct Cleanup {
    supervisor: Child,
    intruder: Option<Child>,
    run_id: Option<u64>,
}

impl Cleanup {
    /// Starts `teleop run --no-plots ARGS --out OUT`, its output discarded.
    fn start(args: &[&str], out: &Path) -> Self {
        let supervisor = teleop()
            .args(["run", "--no-plots"])
            .args(args)
            .arg("--out")
            .arg(out)
            .stdout(Stdio::null())
            .spawn()
            .unwrap();
        Cleanup {
            supervisor,
            intruder: None,
            run_id: None,
        }
    }

    /// Waits for the supervisor to end (a hang guard of 2 minutes, not a timing check).
    fn wait_for_the_run(&mut self) -> ExitStatus {
        let mut status = None;
        wait_until("the run to end", Duration::from_secs(120), || {
            status = self.supervisor.try_wait().unwrap();
            status.is_some()
        });
        status.unwrap()
    }
}

impl Drop for Cleanup {
    fn drop(&mut self) {
        if let Some(c) = &mut self.intruder {
            let _ = c.kill();
            let _ = c.wait();
        }
        // The roles ask for SIGKILL when their supervisor dies (a stopped one too).
        let _ = self.supervisor.kill();
        let _ = self.supervisor.wait();
        if let Some(id) = self.run_id {
            let deadline = Instant::now() + Duration::from_secs(10);
            while !common::processes_of(&format!("{id:016x}")).is_empty()
                && Instant::now() < deadline
            {
                std::thread::sleep(Duration::from_millis(10));
            }
            remove_run_files(id);
        }
    }
}

/// A role child of `parent` by name: (pid, run id).
fn role_of(parent: u32, role: &str) -> Option<(i32, u64)> {
    children_of(parent).into_iter().find_map(|(pid, cmdline)| {
        let args: Vec<&str> = cmdline.split_whitespace().collect();
        if args.get(1..3) != Some(&["role", role][..]) {
            return None;
        }
        let id = args.iter().position(|&a| a == "--run-id")?;
        Some((pid as i32, u64::from_str_radix(args.get(id + 1)?, 16).ok()?))
    })
}

/// Whether process `pid` is stopped (state `T`).
fn stopped(pid: i32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|s| {
            s.rsplit(')')
                .next()?
                .split_whitespace()
                .next()
                .map(|st| st == "T")
        })
        .unwrap_or(false)
}

#[test]
fn a_foreign_publisher_on_a_live_run_is_refused_and_the_run_equals_the_reference() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    const _: () = assert!(6_000 > 500 + teleop_transport::service::LOCKSTEP_LEAD);
    let args = [
        // Longer than tick 500 plus `LOCKSTEP_LEAD` (4 096): the robots wait for the recorder
        // before they can end the run, so the stop, which the supervisor injects once it has
        // recorded tick 500, always comes first (a slow recorder let 3 s runs end before it).
        "--set",
        "run.duration_s=6",
        // Frozen from about tick 500 until the test continues it (long before 600 s).
        "--fault",
        "kind=stop,process=operator,at_s=0.5,duration_s=600",
    ];
    let mut cleanup = Cleanup::start(&[&["--mode", "lockstep"][..], &args].concat(), &out);
    let parent = cleanup.supervisor.id();
    let mut operator = None;
    wait_until("the operator process", Duration::from_secs(60), || {
        operator = role_of(parent, "operator");
        operator.is_some()
    });
    let (operator, run_id) = operator.unwrap();
    cleanup.run_id = Some(run_id);
    let mut master = None;
    wait_until("the master process", Duration::from_secs(60), || {
        master = role_of(parent, "master");
        master.is_some()
    });
    let master = master.unwrap().0;
    wait_until("the operator's stop", Duration::from_secs(60), || {
        stopped(operator)
    });

    // The run is live and frozen: the intruder attacks it.
    let mut intruder = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "intrusion::intruder_process",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(INTRUDER, format!("{run_id:016x}"))
        .env(MASTER_PID, master.to_string())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(intruder.stdout.take().unwrap()).lines();
    let stdin = intruder.stdin.take();
    let intruder_pid = intruder.id();
    cleanup.intruder = Some(intruder);
    let mut report = Vec::new();
    for l in lines.by_ref().map_while(Result::ok) {
        if l == "intruder-attacked" {
            break;
        }
        report.push(l);
    }
    let line = |key: &str| {
        report
            .iter()
            .find_map(|l| l.strip_prefix(key).map(str::trim))
            .unwrap_or_else(|| panic!("no `{key}` in {report:?}"))
            .to_string()
    };
    // It met the live run: the master's publisher holds the channel's one slot.
    assert_eq!(line("holders"), master.to_string(), "{report:?}");
    assert!(
        line("publisher ").starts_with("refused")
            && line("publisher ").contains("ExceedsMaxSupportedPublishers"),
        "{report:?}"
    );
    assert!(line("wider").starts_with("refused"), "{report:?}");

    teleop_transport::sys::send_signal(operator, libc::SIGCONT).unwrap();
    let status = cleanup.wait_for_the_run();
    assert_eq!(status.code(), Some(0));
    // The intruder kept its forged ready word's publisher until now (a sample whose publisher
    // has gone may never be delivered): let it go.
    drop(stdin);
    report.extend(lines.map_while(Result::ok));
    let intruder_status = cleanup.intruder.as_mut().unwrap().wait().unwrap();
    cleanup.intruder = None;
    assert!(
        intruder_status.success() && report.iter().any(|l| l == "intruder-done"),
        "the intruder failed: {report:?}"
    );
    let s = summary(&out);
    assert_eq!(s.outcome, OutcomeKind::Completed);
    assert!(s.reference().unwrap().equal);
    // And byte for byte `teleop sim`'s.
    let sim = dir.path().join("sim");
    let sim_status = teleop()
        .arg("sim")
        .args(args)
        .args(["--no-plots", "--out"])
        .arg(&sim)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(sim_status.success());
    assert!(
        std::fs::read(sim.join("trace.csv")).unwrap()
            == std::fs::read(out.join("trace.csv")).unwrap(),
        "trace.csv of the attacked run differs from teleop sim's"
    );
    for channel in common::between_roles() {
        let c = &s.channels[&channel];
        assert_eq!(c.foreign, Some(0), "{}: {c:?}", channel.name());
        assert_eq!(c.rejected, Some(0), "{}: {c:?}", channel.name());
    }
    // Nothing got into a channel; the forged ready word was not taken, and reported.
    let intrusions = intrusions(&s);
    assert_eq!(intrusions.len(), 1, "{intrusions:?}");
    let i = intrusions[0];
    assert_eq!(i.channel, READY, "{i:?}");
    assert_eq!(i.seen, Seen::ReadyWord, "{i:?}");
    assert_eq!(i.pid, intruder_pid, "{i:?}");
    assert_cleaned_up(&s);
}

#[test]
fn a_process_squatting_a_dead_producers_slot_is_detected_and_reported() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let args = [
        "--set",
        "run.duration_s=20",
        "--set",
        "safety.watchdog_ticks=100",
        "--set",
        "supervisor.restart=on-failure",
        "--set",
        "safety.recover=true",
        // A hand gentle enough for the damped master while its partner is gone (as in
        // tests/faults.rs).
        "--set",
        "operator.force={kind=\"sine\",amplitude=[30.0,0.0],omega=2.0}",
    ];
    let mut cleanup = Cleanup::start(&args, &out);
    let parent = cleanup.supervisor.id();
    // Running: the supervisor has flushed rows.
    wait_until("the run's first rows", Duration::from_secs(60), || {
        std::fs::metadata(out.join("trace.csv")).map_or(0, |m| m.len()) > 10_000
    });
    let (slave, run_id) = role_of(parent, "slave").expect("a slave process");
    cleanup.run_id = Some(run_id);
    // The supervisor stopped, the slave killed: nobody restarts it while the squatter moves in.
    teleop_transport::sys::send_signal(parent as i32, libc::SIGSTOP).unwrap();
    teleop_transport::sys::send_signal(slave, libc::SIGKILL).unwrap();
    let mut squatter = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "intrusion::squatter_process",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(SQUATTER, format!("{run_id:016x}"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let squatter_pid = squatter.id();
    let mut lines = BufReader::new(squatter.stdout.take().unwrap()).lines();
    let stdin = squatter.stdin.take();
    cleanup.intruder = Some(squatter);
    let mut report = Vec::new();
    for l in lines.by_ref().map_while(Result::ok) {
        let attacked = l.starts_with("squatter-attacked");
        report.push(l);
        if attacked {
            break;
        }
    }
    let continued = teleop_transport::sys::send_signal(parent as i32, libc::SIGCONT);
    assert!(
        report.iter().any(|l| l.starts_with("squatter-attacked")),
        "the squatter failed: {report:?}"
    );
    continued.unwrap();
    // The restarted slave finds its slot taken and fails, as often as the policy allows.
    let status = cleanup.wait_for_the_run();
    drop(stdin);
    report.extend(lines.map_while(Result::ok));
    assert!(
        cleanup.intruder.as_mut().unwrap().wait().unwrap().success(),
        "{report:?}"
    );
    cleanup.intruder = None;
    assert_eq!(status.code(), Some(1));
    let s = summary(&out);
    // Denied its slot, the slave cannot come back: the run does not complete.
    assert_ne!(s.outcome, OutcomeKind::Completed, "{:?}", s.reason);
    let intrusions = intrusions(&s);
    let tool = Channel::SlaveTool;
    let seen = |how: Seen| {
        intrusions
            .iter()
            .any(|i| i.channel == tool.name() && i.seen == how && i.pid == squatter_pid)
    };
    assert!(seen(Seen::Publisher), "{intrusions:?}");
    assert!(seen(Seen::Sample), "{intrusions:?}");
    // Every forged sample rejected, by the recorder at least (the environment's count travels
    // in its force samples, and it publishes none without a valid tip).
    let c = &s.channels[&tool];
    assert_eq!(c.foreign, Some(100), "{c:?}");
    assert_cleaned_up(&s);
}
