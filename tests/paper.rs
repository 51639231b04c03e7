//! The paper's result, reproduced by the reference simulation (docs/model.md §6).

use teleop_record::metrics::Metrics;
use teleop_record::outcome::Outcome;
use teleop_record::trace::{TraceRow, TraceShape};
use teleop_scenario::Scenario;

use crate::common;
use common::reference::{run, shipped as load};

fn position_rms(rows: &[TraceRow]) -> f64 {
    Metrics::of(rows).position_error_rms[0]
}

#[test]
fn proposed_tracks_and_beats_the_baseline() {
    let (proposed, outcome) = run(&load("paper-fig4", &[]));
    assert_eq!(outcome, Outcome::Completed);
    assert_eq!(proposed.len(), 20_000);
    let (baseline, outcome) = run(&load("baseline-fig5", &[]));
    assert_eq!(outcome, Outcome::Completed);
    let (p, b) = (Metrics::of(&proposed), Metrics::of(&baseline));
    assert!(
        p.position_error_rms[0] < b.position_error_rms[0] / 3.0,
        "{p:?} vs {b:?}"
    );
    assert!(
        p.force_error_rms[0] < b.force_error_rms[0] / 3.0,
        "{p:?} vs {b:?}"
    );
    // docs/model.md §6: in the symmetric set-up both plants get the same input every tick.
    assert!(p.position_error_rms[0] <= 1e-12, "{p:?}");
    assert!((p.force_error_rms[0] - 2.64).abs() < 0.05, "{p:?}");
    assert!((b.position_error_rms[0] - 0.0260).abs() < 0.001, "{b:?}");
    assert!((b.force_error_rms[0] - 27.5).abs() < 0.5, "{b:?}");
    let theta0 = proposed[0].theta_m;
    assert!(
        proposed
            .iter()
            .all(|r| r.theta_m == theta0 && r.theta_s == theta0),
        "estimates moved"
    );
}

#[test]
fn adaptation_pays_off_once_symmetry_breaks() {
    let (rows, outcome) = run(&load("heavier-slave", &[]));
    assert_eq!(outcome, Outcome::Completed);
    let quarter = rows.len() / 4;
    let (first, last) = (
        position_rms(&rows[..quarter]),
        position_rms(&rows[rows.len() - quarter..]),
    );
    assert!(
        last < first,
        "last quarter {last} m, first quarter {first} m"
    );
    let (start, end) = (rows[0], rows[rows.len() - 1]);
    let moved = |a: [f64; 7], b: [f64; 7]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    assert!(
        moved(start.theta_s, end.theta_s) > 0.05,
        "slave estimates {:?}",
        end.theta_s
    );
    assert!(
        moved(start.theta_m, end.theta_m) > 0.05,
        "master estimates {:?}",
        end.theta_m
    );
    // Without adaptation (L = 0, the ablation) the same set-up tracks worse.
    let (ablation, _) = run(&load(
        "heavier-slave",
        &["controller.l_md=0", "controller.l_sd=0"],
    ));
    assert!(position_rms(&rows) < position_rms(&ablation));
}

#[test]
fn a_diverging_setup_stops_safely_instead_of_running_into_nan() {
    let (rows, outcome) = run(&load("paper-fig4", &["controller.theta0=[5.06,2.53,5.06]"]));
    let Outcome::SafeStop { tick, .. } = outcome else {
        panic!("expected a safe stop, got {outcome:?}");
    };
    assert!(outcome.reason().is_some_and(|r| r.contains("safety guard")));
    assert_eq!(rows.len() as u64, tick + 1);
    assert!(
        rows.iter()
            .all(|r| r.values(TraceShape::PLANAR).all(f64::is_finite)),
        "non-finite value in the trace"
    );
}

#[test]
fn the_reference_is_deterministic_with_channel_faults() {
    let faults = [
        "fault=[{kind=\"delay\",channel=\"slave/to-master\",ticks=5},\
         {kind=\"drop\",channel=\"master/to-slave\",probability=0.2}]",
    ];
    let s = load("heavier-slave", &faults);
    let (a, oa) = run(&s);
    let (b, ob) = run(&s);
    assert_eq!(oa, ob);
    assert_eq!(a, b);
    let (clean, _) = run(&load("heavier-slave", &[]));
    assert_ne!(a, clean, "the faults changed nothing");
}

#[test]
fn every_shipped_scenario_runs_to_completion() {
    let dir = format!("{}/scenarios", env!("CARGO_MANIFEST_DIR"));
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let s = Scenario::load(&path, &[]).unwrap();
            if s.master.urdf.is_some() {
                // URDF arms: crates/reference/tests/chains.rs runs them, with their figures.
                continue;
            }
            let (rows, outcome) = run(&s);
            assert_eq!(outcome, Outcome::Completed, "{}", path.display());
            assert_eq!(rows.len() as u64, s.run.ticks());
        }
    }
}
