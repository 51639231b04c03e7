//! `teleop top` in a real terminal: while a realtime run goes, `teleop top --run ID` runs in a
//! detached tmux session of a fixed size on a tmux server of the test's own; its screen
//! (`capture-pane`) shows every channel of the topology, both robots and a tick that advances,
//! and `q` ends it. Skipped, saying so, where tmux is absent (CI installs it).

use std::process::Command;
use std::time::Duration;

use crate::common;
use common::{assert_cleaned_up, long_run, run_writing, summary, teleop, wait_until};
use teleop_record::outcome::OutcomeKind;

/// A tmux server of this test alone (its own socket): killed, with its sessions, at the end.
struct Tmux {
    socket: String,
}

impl Tmux {
    fn run(&self, args: &[&str]) -> std::process::Output {
        Command::new("tmux")
            .args(["-L", &self.socket])
            .args(args)
            .output()
            .expect("tmux runs")
    }

    /// The pane's text now.
    fn screen(&self) -> String {
        String::from_utf8_lossy(&self.run(&["capture-pane", "-p", "-t", "top"]).stdout).into_owned()
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = self.run(&["kill-server"]);
    }
}

/// Captures the pane until `done` holds for a capture, which it returns; panics after `limit`
/// with the last capture (a hang guard, not a timing check).
fn wait_for_screen(
    tmux: &Tmux,
    what: &str,
    limit: Duration,
    done: impl Fn(&str) -> bool,
) -> String {
    let deadline = std::time::Instant::now() + limit;
    loop {
        let screen = tmux.screen();
        if done(&screen) {
            return screen;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "timed out waiting for {what}; the screen:\n{screen}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The tick the header line of `screen` shows (`tick N / M`), if it shows one.
fn shown_tick(screen: &str) -> Option<u64> {
    let after = screen.split("· tick ").nth(1)?;
    after.split(" / ").next()?.trim().parse().ok()
}

/// Whether `screen` has a line for every channel of the topology and for both robots.
fn shows_every_line(screen: &str) -> bool {
    let starts = |name: &str| {
        screen
            .lines()
            .any(|l| l.trim_start_matches('│').starts_with(name))
    };
    common::between_roles().all(|c| starts(c.name())) && starts("master ") && starts("slave ")
}

#[test]
#[cfg_attr(teleop_no_tmux, ignore = "tmux is not installed")]
fn top_shows_a_live_run_in_tmux_and_quits_on_q() {
    assert!(
        Command::new("tmux").arg("-V").output().is_ok(),
        "tmux is not installed"
    );
    let dir = tempfile::tempdir().unwrap();
    let out = std::path::absolute(dir.path().join("run")).unwrap();
    // Long enough to outlast the test (it is interrupted at the end); a 500-tick watchdog so that
    // a stall of the shared machine does not end it first.
    let mut run = long_run(&out, 500, 300);
    let mut id = None;
    wait_until("the run's iceoryx2 root", Duration::from_secs(60), || {
        id = run_writing(&out);
        id.is_some()
    });
    let id = format!("{:016x}", id.unwrap());

    let tmux = Tmux {
        socket: format!("teleop-top-test-{}", std::process::id()),
    };
    let command = format!(
        "{} top --run {id}; echo \"top exited: $?\"; sleep 600",
        env!("CARGO_BIN_EXE_teleop")
    );
    let started = tmux.run(&[
        "new-session",
        "-d",
        "-s",
        "top",
        "-x",
        "120",
        "-y",
        "40",
        &command,
    ]);
    assert!(started.status.success(), "{started:?}");

    let limit = Duration::from_secs(60);
    let screen = wait_for_screen(&tmux, "top to show the run", limit, |screen| {
        screen.contains("realtime · running") && shows_every_line(screen)
    });
    assert!(screen.contains(&format!("run {id}")), "{screen}");
    let first = shown_tick(&screen).unwrap();
    wait_for_screen(&tmux, "the tick to advance", limit, |screen| {
        shown_tick(screen).is_some_and(|t| t > first)
    });

    tmux.run(&["send-keys", "-t", "top", "q"]);
    wait_for_screen(&tmux, "top to exit", limit, |screen| {
        screen.contains("top exited: 0")
    });

    // Its shell's command line names the run: gone before the run's processes are counted.
    drop(tmux);
    // Interrupted, the run ends as usual: top left nothing of its own in the run's files.
    teleop_transport::sys::send_signal(run.0.id() as i32, libc::SIGINT)
        .expect("interrupting the run");
    let status = run.0.wait().unwrap();
    let s = summary(&out);
    assert_eq!(s.outcome, OutcomeKind::Interrupted, "{status:?}");
    assert_cleaned_up(&s);
}

#[test]
fn top_without_the_named_run_says_so_and_exits_3() {
    // A run folder no run writes: matches no running set, whatever else runs meanwhile.
    let dir = tempfile::tempdir().unwrap();
    let out = teleop()
        .args(["top", "--run"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(3), "{out:?}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("no running set"), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
}
