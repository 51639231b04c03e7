//! Probes, once per build, what some integration tests need from the machine (tmux, Python with
//! iceoryx2, mcap, Pinocchio or MuJoCo, SCHED_FIFO, setpriv, network namespaces), so that a test that
//! cannot check what it names is *ignored with its reason* rather than passing without checking
//! anything.
//! Under CI (`CI` set) nothing is ignored: a missing tool fails the test that needs it.

use std::process::{Command, Stdio};

/// A capability: the cfg set when it is missing, and how to probe for it.
type Probe = (&'static str, fn() -> bool);

const PROBES: [Probe; 8] = [
    ("teleop_no_tmux", || succeeds("tmux", &["-V"])),
    ("teleop_no_fifo", || succeeds("chrt", &["-f", "10", "true"])),
    ("teleop_no_setpriv", || succeeds("setpriv", &["--version"])),
    ("teleop_no_netns", || {
        // Root and `ip`: what the namespace harness needs before it tries (tests/common/netns.rs).
        succeeds("id", &["-u"]) && output("id", &["-u"]).trim() == "0" && succeeds("ip", &["-V"])
    }),
    ("teleop_no_python_iceoryx2", || python_has("iceoryx2")),
    ("teleop_no_python_mcap", || python_has("mcap, jsonschema")),
    ("teleop_no_python_pinocchio", || {
        python_has("pinocchio, numpy")
    }),
    ("teleop_no_python_mujoco", || python_has("mujoco, numpy")),
];

fn main() {
    println!("cargo::rerun-if-changed=build.rs");
    println!("cargo::rerun-if-env-changed=CI");
    println!("cargo::rerun-if-env-changed=TELEOP_PYTHON");
    println!("cargo::rerun-if-env-changed=PATH");
    let ci = std::env::var_os("CI").is_some_and(|v| !v.is_empty() && v != "false");
    for (cfg, available) in PROBES {
        println!("cargo::rustc-check-cfg=cfg({cfg})");
        if !ci && !available() {
            println!("cargo::rustc-cfg={cfg}");
        }
    }
}

fn succeeds(program: &str, args: &[&str]) -> bool {
    Command::new(program)
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

fn output(program: &str, args: &[&str]) -> String {
    Command::new(program)
        .args(args)
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).into_owned())
        .unwrap_or_default()
}

/// Whether the tests' Python (`TELEOP_PYTHON`, else `python3`) imports `modules`.
fn python_has(modules: &str) -> bool {
    let python = std::env::var("TELEOP_PYTHON").unwrap_or_else(|_| "python3".into());
    succeeds(&python, &["-c", &format!("import {modules}")])
}
