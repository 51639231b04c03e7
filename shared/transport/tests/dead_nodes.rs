//! A killed process cannot remove its iceoryx2 resources; the supervisor's `clean_dead_nodes`
//! must, for the service type the run uses (futex events), leaving no file of the dead
//! node in `/dev/shm` or under the run's root.

use std::collections::BTreeSet;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};

use teleop_transport::payload::StartSample;
use teleop_transport::service::{Session, remove_run_files, root_dir};
use teleop_transport::sys;

const CHILD: &str = "TELEOP_DEAD_NODE_CHILD";
const CHANNEL: &str = "test/dead-node";

/// Every file of the run, folders walked.
fn files(run_id: u64) -> BTreeSet<PathBuf> {
    fn walk(p: &Path, out: &mut BTreeSet<PathBuf>) {
        if let Ok(dir) = std::fs::read_dir(p) {
            for e in dir.flatten() {
                walk(&e.path(), out);
            }
        }
        out.insert(p.to_path_buf());
    }
    let mut out = BTreeSet::new();
    for f in teleop_transport::service::run_files(run_id) {
        walk(&f, &mut out);
    }
    out
}

/// Kills the child and removes the run's files however the test ends.
struct Cleanup(u64, Option<Child>);

impl Drop for Cleanup {
    fn drop(&mut self) {
        if let Some(c) = &mut self.1 {
            let _ = c.kill();
            let _ = c.wait();
        }
        remove_run_files(self.0);
    }
}

/// The child's side: joins the run with a publisher and a subscriber with its listener, says
/// so, and waits to be killed. Does nothing unless started by the test below.
#[test]
fn child_process() {
    let Ok(id) = std::env::var(CHILD) else { return };
    let session = Session::new(u64::from_str_radix(&id, 16).unwrap(), "child").unwrap();
    let service = session.open::<StartSample>(CHANNEL).unwrap();
    let _publisher = service.publisher().unwrap();
    let _subscriber = service.subscriber(2).unwrap();
    println!("\nchild-joined");
    std::thread::sleep(std::time::Duration::from_secs(30));
}

#[test]
fn a_killed_nodes_resources_are_removed_by_the_cleanup() {
    let run_id = sys::monotonic_ns() ^ (u64::from(std::process::id()) << 40);
    let mut cleanup = Cleanup(run_id, None);
    let session = Session::new(run_id, "survivor").unwrap();
    let service = session.create::<StartSample>(CHANNEL).unwrap();
    let _subscriber = service.subscriber(2).unwrap();
    let before = files(run_id);
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "child_process",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD, format!("{run_id:016x}"))
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    cleanup.1 = Some(child);
    let ready = BufReader::new(stdout)
        .lines()
        .map_while(Result::ok)
        .any(|l| l.trim() == "child-joined");
    assert!(ready, "the child did not join the run");
    let joined = files(run_id);
    assert!(joined.len() > before.len(), "the child created nothing");
    assert!(root_dir(run_id).exists());

    let child = cleanup.1.as_mut().unwrap();
    child.kill().unwrap();
    child.wait().unwrap();
    cleanup.1 = None;
    assert_eq!(session.clean_dead_nodes(), 1);
    let after = files(run_id);
    let left: Vec<&PathBuf> = after.difference(&before).collect();
    assert!(left.is_empty(), "the dead node left {left:?}");
}
