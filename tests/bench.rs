//! `teleop bench` through real processes: every transport answers every ping, the counts agree
//! everywhere they are written, the stamps are in order, nothing is left behind. No assertion
//! on how fast anything was.

use std::path::Path;
use std::process::Stdio;

use teleop_bench::report::Summary;
use teleop_record::latency::Percentiles;
use teleop_record::outcome::OutcomeKind;
use teleop_scenario::{Channel, Process};

use crate::common;
use common::{assert_run_cleaned_up, hlog_counts, teleop};

const TRANSPORTS: [&str; 8] = [
    "iceoryx2",
    "iceoryx2-socket",
    "iceoryx2-spin",
    "iceoryx2-zc",
    "udp",
    "unix",
    "pipe",
    "threads",
];

fn bench(dir: &Path, args: &[&str]) -> Summary {
    bench_and_stderr(dir, args).0
}

/// The summary (typed, and checked to read back as it was written) and what the run wrote to
/// stderr.
fn bench_and_stderr(dir: &Path, args: &[&str]) -> (Summary, String) {
    let out = teleop()
        .arg("bench")
        .args(args)
        .arg("--out")
        .arg(dir)
        .stdout(Stdio::piped())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "teleop bench {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let summary: Summary = serde_json::from_str(&text).unwrap();
    let value: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(serde_json::to_value(&summary).unwrap(), value, "{text}");
    (summary, String::from_utf8_lossy(&out.stderr).into_owned())
}

fn assert_percentiles_ordered(p: &Percentiles, what: &str) {
    let v = [p.p50_ns, p.p90_ns, p.p99_ns, p.p999_ns, p.max_ns];
    assert!(v.windows(2).all(|w| w[0] <= w[1]), "{what}: {p:?}");
    assert!(v[0] > 0, "{what}: {p:?}");
}

#[test]
fn every_transport_answers_every_ping_and_every_count_agrees() {
    let dir = tempfile::tempdir().unwrap();
    let s = bench(dir.path(), &["--seconds", "0.2", "--round-ms", "50"]);
    let hlog = hlog_counts(dir.path());
    let transports = &s.transports;
    assert_eq!(
        transports.keys().collect::<Vec<_>>().len(),
        TRANSPORTS.len(),
        "{transports:?}"
    );
    for name in TRANSPORTS {
        for payload in ["4ch-288B", "4KiB", "64KiB"] {
            let what = format!("{name} {payload}");
            let t = &transports[name][payload];
            let sent = t.sent;
            // Paced at 1 kHz: 4 rounds of 50 ms, 50 pings each (the warm-up not counted).
            assert_eq!(sent, 200, "{what}: {t:?}");
            assert_eq!(t.answered, sent, "{what}: {t:?}");
            assert_eq!(t.one_way.count, sent, "{what}: {t:?}");
            assert_eq!(t.round_trip.count, sent, "{what}: {t:?}");
            assert_eq!(t.clock_disorder, 0, "{what}: stamps out of order");
            assert_eq!(hlog[&format!("{name}/{payload}/one-way")], sent, "{what}");
            assert_eq!(
                hlog[&format!("{name}/{payload}/round-trip")],
                sent,
                "{what}"
            );
            assert_percentiles_ordered(&t.one_way, &what);
            assert_percentiles_ordered(&t.round_trip, &what);
            // A round trip contains its one-way hop.
            assert!(t.round_trip.p50_ns >= t.one_way.p50_ns, "{what}: {t:?}");
            assert!(t.cpu_s.pinger > 0.0, "{what}: {t:?}");
            assert!(t.cpu_s.ponger > 0.0, "{what}: {t:?}");
            let ratio = t.vs_best_socket["one_way_p50"];
            assert!(ratio.unwrap() > 0.0, "{what}: {t:?}");
        }
    }
    assert_eq!(s.floor.wake_late.count, 200);
    assert_eq!(hlog["floor/wake-late"], 200);
    assert!(dir.path().join("plots/latency.png").exists());
    assert!(dir.path().join("plots/round-trip.png").exists());
    assert_run_cleaned_up(&s.run_id);
}

#[test]
fn unpaced_counts_equal_the_pings_sent() {
    let dir = tempfile::tempdir().unwrap();
    let s = bench(
        dir.path(),
        &[
            "--unpaced",
            "--seconds",
            "0.1",
            "--round-ms",
            "20",
            "--payload",
            "4ch",
            "64k",
            "--transport",
            "iceoryx2,iceoryx2-zc,unix,threads",
            "--pin",
            "off",
            "--no-plots",
        ],
    );
    let hlog = hlog_counts(dir.path());
    for name in ["iceoryx2", "iceoryx2-zc", "unix", "threads"] {
        for payload in ["4ch-288B", "64KiB"] {
            let t = &s.transports[name][payload];
            let sent = t.sent;
            assert!(sent >= 5, "{name} {payload}: {t:?}");
            assert_eq!(t.answered, sent, "{name} {payload}: {t:?}");
            assert_eq!(t.one_way.count, sent, "{name} {payload}: {t:?}");
            assert_eq!(hlog[&format!("{name}/{payload}/one-way")], sent);
            assert_eq!(t.clock_disorder, 0, "{name} {payload}");
        }
    }
    assert!(!s.transports.contains_key("udp"));
    assert!(!dir.path().join("plots").exists());
    assert_run_cleaned_up(&s.run_id);
}

#[test]
fn the_pipeline_reports_beside_the_transports() {
    let dir = tempfile::tempdir().unwrap();
    let s = bench(
        dir.path(),
        &[
            "--pipeline",
            "--seconds",
            "0.5",
            "--transport",
            "threads",
            "--payload",
            "4ch",
            "--no-plots",
        ],
    );
    let p = s.pipeline.as_ref().expect("the pipeline's figures");
    // Realtime on two shared cores: when the rest of the suite starves a role for longer than
    // the scenario's 20-tick watchdog, its partner stops safely, and the bench reports that run
    // as it happened. Either way the figures are those of the ticks that ran.
    match p.outcome {
        OutcomeKind::Completed => assert_eq!(p.ticks, 500, "{p:?}"),
        OutcomeKind::SafeStop => assert!(p.ticks > 0 && p.ticks < 500, "{p:?}"),
        _ => panic!("{p:?}"),
    }
    for channel in [
        Channel::MasterToSlave,
        Channel::SlaveToMaster,
        Channel::MasterHandle,
    ] {
        assert!(p.channels[&channel].latency.count > 0, "{p:?}");
    }
    assert!(p.processes[Process::Master].tick.count > 0);
    // The figures are the run's own summary's.
    let run = common::summary(&dir.path().join("pipeline"));
    assert_eq!((&p.channels, &p.processes), (&run.channels, &run.processes));
}

#[test]
fn bad_arguments_are_refused_before_anything_runs() {
    for args in [
        &["--payload", "100"][..],
        &["--transport", "tcp"],
        &["--pin", "zero"],
        &["--seconds", "-1"],
        &["--rate", "0"],
        &["--rate", "500", "--unpaced"],
    ] {
        let dir = tempfile::tempdir().unwrap();
        let out = teleop()
            .arg("bench")
            .args(args)
            .arg("--out")
            .arg(dir.path())
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(!dir.path().join("summary.json").exists());
    }
}

/// Both zenoh transports, through the project's session config: every ping answered and counted
/// alike, and the peer (with its zenoh threads) ends by itself when told to quit.
#[cfg(feature = "net")]
#[test]
fn zenoh_answers_every_ping_and_its_peer_ends_by_itself() {
    let dir = tempfile::tempdir().unwrap();
    let (s, stderr) = bench_and_stderr(
        dir.path(),
        &[
            "--seconds",
            "0.5",
            "--transport",
            "zenoh-tcp,zenoh-udp",
            "--payload",
            "4ch",
            "--no-plots",
        ],
    );
    let hlog = hlog_counts(dir.path());
    for name in ["zenoh-tcp", "zenoh-udp"] {
        let t = &s.transports[name]["4ch-288B"];
        let sent = t.sent;
        // Paced at 1 kHz: 5 rounds of 100 ms, 100 pings each (the warm-up not counted).
        assert_eq!(sent, 500, "{name}: {t:?}");
        assert_eq!(t.answered, sent, "{name}: {t:?}");
        assert_eq!(t.one_way.count, sent, "{name}: {t:?}");
        assert_eq!(t.round_trip.count, sent, "{name}: {t:?}");
        assert_eq!(t.clock_disorder, 0, "{name}: stamps out of order");
        assert_eq!(hlog[&format!("{name}/4ch-288B/one-way")], sent, "{name}");
        assert_percentiles_ordered(&t.one_way, name);
        assert_percentiles_ordered(&t.round_trip, name);
    }
    // The pinger kills a peer that has not quit within 2 s, and says so.
    assert!(!stderr.contains("did not quit"), "{stderr}");
    assert_run_cleaned_up(&s.run_id);
}

/// A build without `net` names what is missing instead of calling zenoh unknown.
#[cfg(not(feature = "net"))]
#[test]
fn zenoh_without_the_feature_says_how_to_get_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = teleop()
        .args(["bench", "--transport", "zenoh-tcp", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("--features net"), "{stderr}");
}
