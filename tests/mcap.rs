//! run.mcap read by a reader nobody here wrote: Python's `mcap` (with `jsonschema`) reads what
//! `teleop run` and `teleop sim` write (every topic, a message per tick, valid schemas that every
//! message meets, the scenario as metadata), and what a supervisor killed with SIGKILL leaves,
//! which `teleop recover` then completes.
//!
//! The interpreter is `TELEOP_PYTHON` (CI's virtual environment; then a missing module fails the
//! test), else `python3`, and the tests skip, saying so, if that has no `mcap` module
//! (`common::mcap`, which tests/site.rs reads the two sites' files with too).

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde_json::Value;
use teleop_transport::service::run_files;

use crate::common;
use common::mcap::{assert_complete, python, read, topics};
use common::{long_run, processes_of, run_writing, teleop, wait_for_intervals, wait_until};

/// `teleop run --mode lockstep` and `teleop sim` of the scenario arguments `args`, without
/// figures, into `dir/run` and `dir/sim`, both succeeded.
fn lockstep_and_sim(dir: &Path, args: &[&str]) -> (PathBuf, PathBuf) {
    let (run, sim) = (dir.join("run"), dir.join("sim"));
    let ran = teleop()
        .args(["run", "--mode", "lockstep", "--no-plots"])
        .args(args)
        .arg("--out")
        .arg(&run)
        .output()
        .unwrap();
    assert!(ran.status.success(), "{ran:?}");
    let simulated = teleop()
        .args(["sim", "--no-plots"])
        .args(args)
        .arg("--out")
        .arg(&sim)
        .output()
        .unwrap();
    assert!(simulated.status.success(), "{simulated:?}");
    (run, sim)
}

#[test]
#[cfg_attr(
    teleop_no_python_mcap,
    ignore = "no Python with mcap and jsonschema (set TELEOP_PYTHON)"
)]
fn run_and_sim_write_run_mcap_that_pythons_reader_reads() {
    let python = python();
    let dir = tempfile::tempdir().unwrap();
    let (run, sim) = lockstep_and_sim(dir.path(), &["--set", "run.duration_s=1"]);

    let from_run = read(&python, &run.join("run.mcap"), false);
    let from_sim = read(&python, &sim.join("run.mcap"), false);
    assert_eq!(assert_complete(&from_run, &run, "run"), 1000);
    assert_eq!(assert_complete(&from_sim, &sim, "sim"), 1000);
    // The same schemas for the same topics, whichever driver wrote them.
    for topic in topics() {
        assert_eq!(
            from_run["topics"][&topic]["schema"], from_sim["topics"][&topic]["schema"],
            "{topic}"
        );
    }
    // The recorder's latency once a second (and at the end); sim has no transport to measure.
    assert!(from_run["topics"]["/latency"]["count"].as_u64() >= Some(1));
    assert_eq!(from_sim["topics"]["/latency"]["count"].as_u64(), Some(0));
    // A sample is received after it was sent: log_time (receipt) ≥ publish_time (the stamp).
    assert_eq!(from_run["clock_ahead"], serde_json::json!([]));

    // Every series of the Foxglove layout names a topic and a field that the files have.
    let layout = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/foxglove-layout.json");
    let layout: Value = serde_json::from_slice(&std::fs::read(layout).unwrap()).unwrap();
    let panels = layout["configById"].as_object().unwrap();
    assert!(panels.len() >= 6, "{panels:?}");
    for path in panels.values().flat_map(|p| p["paths"].as_array().unwrap()) {
        let path = path["value"].as_str().unwrap();
        let (topic, rest) = path.split_once('.').unwrap();
        let field = rest.split(['[', '.', '{']).next().unwrap();
        let fields = &from_run["topics"][topic]["fields"];
        assert!(
            fields.as_array().is_some_and(|f| f.contains(&field.into())),
            "{path}: {topic} has no field {field} ({fields})"
        );
    }

    // Turned off, no file.
    let off = dir.path().join("off");
    let ran = teleop()
        .args(["run", "--mode", "lockstep", "--no-mcap", "--no-plots"])
        .args(["--set", "run.duration_s=1", "--out"])
        .arg(&off)
        .output()
        .unwrap();
    assert!(ran.status.success(), "{ran:?}");
    assert!(off.join("trace.csv").exists() && !off.join("run.mcap").exists());
}

#[test]
#[cfg_attr(
    teleop_no_python_mcap,
    ignore = "no Python with mcap and jsonschema (set TELEOP_PYTHON)"
)]
fn a_killed_supervisor_leaves_run_mcap_readable_to_its_last_chunk_and_recover_completes_it() {
    let python = python();
    let dir = tempfile::tempdir().unwrap();
    let out = std::path::absolute(dir.path().join("run")).unwrap();
    // Realtime, long enough that it is still going when killed; a one-second watchdog so that a
    // stall of the loaded shared machine (100 ticks once ended a CI run early) does not end it
    // first.
    let mut supervisor = long_run(&out, 1000, 120);
    // Killed once two seconds of latency are in latency.hlog: run.mcap's chunks have been
    // ended (once a second) at least twice by then.
    wait_for_intervals(&mut supervisor, &out, 2 * common::between_roles().count());
    let id = run_writing(&out).expect("the run records its folder in its iceoryx2 root");
    supervisor.0.kill().unwrap();
    supervisor.0.wait().unwrap();
    // Copied before any run recovers the folder (which would complete the file in place).
    let copy = dir.path().join("copy");
    std::fs::create_dir(&copy).unwrap();
    for file in ["scenario.toml", "trace.csv", "latency.hlog", "run.mcap"] {
        std::fs::copy(out.join(file), copy.join(file)).unwrap();
    }
    let hex = format!("{id:016x}");
    wait_until(
        "the roles to follow their supervisor",
        Duration::from_secs(30),
        || processes_of(&hex).is_empty(),
    );
    // The killed run's files go (and its folder gets its summary), whoever gets there first.
    wait_until(
        "the killed run's files to go",
        Duration::from_secs(60),
        || teleop_rundir::recover::recover_stale_run(id) || run_files(id).is_empty(),
    );

    // Read from the start as far as it goes: whole chunks only, every message complete.
    let streamed = read(&python, &copy.join("run.mcap"), true);
    let kept = streamed["validated"].as_u64().unwrap();
    let counts = streamed["messages"].as_object().unwrap();
    for c in common::between_roles() {
        let topic = format!("/{}", c.name());
        assert!(counts[&topic].as_u64() > Some(0), "nothing of {topic} kept");
    }
    assert_eq!(
        counts.values().map(|n| n.as_u64().unwrap()).sum::<u64>(),
        kept
    );
    assert!(
        streamed["stopped_by"].is_string(),
        "a killed writer's file has no footer: {streamed}"
    );

    // `teleop recover` completes it: the same messages, now with a summary and an index.
    let recovered = teleop().arg("recover").arg(&copy).output().unwrap();
    assert!(recovered.status.success(), "{recovered:?}");
    let said = String::from_utf8_lossy(&recovered.stdout);
    assert!(
        said.contains(&format!("; finished its run.mcap ({kept} messages)")),
        "{said}"
    );
    let whole = read(&python, &copy.join("run.mcap"), false);
    assert!(whole["stopped_by"].is_null(), "{}", whole["stopped_by"]);
    for (topic, n) in counts {
        assert_eq!(&whole["topics"][topic]["count"], n, "{topic}");
    }
    assert_eq!(
        whole["metadata"]["scenario"]["toml"].as_str(),
        Some(&*std::fs::read_to_string(copy.join("scenario.toml")).unwrap())
    );
}

/// Two Pandas: each arm's link frames as Foxglove's `FrameTransforms` (valid against their
/// schema, 50 a second of run time, the tip frame where the arm's kinematics channel put the
/// tip), and the run folder's layout whose 3-D panel loads both URDFs.
#[test]
#[cfg_attr(
    teleop_no_python_mcap,
    ignore = "no Python with mcap and jsonschema (set TELEOP_PYTHON)"
)]
fn a_run_of_urdf_arms_writes_their_link_frames_and_a_layout_that_draws_them() {
    let python = python();
    let dir = tempfile::tempdir().unwrap();
    let (run, sim) = lockstep_and_sim(
        dir.path(),
        &["scenarios/panda-wall.toml", "--set", "run.duration_s=0.5"],
    );

    for folder in [&run, &sim] {
        // Every message of every topic validates against its schema (read_mcap.py).
        let report = read(&python, &folder.join("run.mcap"), false);
        assert!(report["stopped_by"].is_null(), "{}", report["stopped_by"]);
        for topic in ["/master/links", "/slave/links"] {
            let t = &report["topics"][topic];
            assert_eq!(t["schema"], "foxglove.FrameTransforms", "{topic}");
            assert_eq!(t["count"], 25, "{topic}: 500 ticks, one in 20");
            assert_eq!(report["messages"][topic], 25, "{topic}");
        }
        let layout: Value =
            serde_json::from_slice(&std::fs::read(folder.join("foxglove-layout.json")).unwrap())
                .unwrap();
        let layers = &layout["configById"]["3D!arms"]["layers"];
        for (layer, prefix) in [("urdf-master", "master/"), ("urdf-slave", "slave/")] {
            let urdf = layers[layer]["filePath"].as_str().unwrap();
            assert!(Path::new(urdf).is_file(), "{layer}: {urdf}");
            assert_eq!(layers[layer]["framePrefix"], prefix);
        }
    }

    // The frames are the arms' forward kinematics at the joints their telemetry carried.
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/arm_frames.py");
    let out = std::process::Command::new(&python)
        .arg(script)
        .arg(sim.join("run.mcap"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let frames: Value = serde_json::from_slice(&out.stdout).unwrap();
    for (topic, side) in [("/master/links", "master"), ("/slave/links", "slave")] {
        let listed = frames["topics"][topic]["frames"].as_array().unwrap();
        // The root in the world, seven bodies and the tip in the root.
        assert_eq!(listed.len(), 9, "{topic}: {listed:?}");
        assert_eq!(
            listed[0],
            serde_json::json!(["world", format!("{side}/panda_link0")])
        );
        assert_eq!(
            listed[8],
            serde_json::json!([format!("{side}/panda_link0"), format!("{side}/panda_hand")])
        );
        let error = &frames["tip_error"][topic];
        assert_eq!(error["compared"], 25, "{topic}: {error}");
        // The channels' numbers are written at single precision: 1 µm is a few of its steps at
        // 0.6 m, and a tick off (the tip moves ~0.1 mm a tick) is a hundred times more.
        assert!(error["max"].as_f64().unwrap() < 1e-6, "{topic}: {error}");
    }
}
