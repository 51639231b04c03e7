//! The P+d comparison controller in closed loop (`controller.kind = "pd"`): it settles where
//! the springs balance, and, unlike the proposed controller, it keeps running under a delay
//! within its damping condition.

use teleop_record::metrics::Metrics;
use teleop_record::outcome::Outcome;
use teleop_record::trace::TraceRow;
use teleop_scenario::Scenario;

use crate::common;
use common::reference::{run, shipped};

/// The paper scenario with `overrides`.
fn load(overrides: &[&str]) -> Scenario {
    shipped("paper-fig4", overrides)
}

/// 200 ticks (200 ms) on both bilateral channels.
const DELAY_200: &str = "fault=[{kind=\"delay\",channel=\"master/to-slave\",ticks=200},\
                         {kind=\"delay\",channel=\"slave/to-master\",ticks=200}]";

/// No operator force and the slave started off the master: the only inputs are the initial
/// offset and the two passive anchors (the hand's `K_h` at `x_m(0)`, the tissue's `K_e` at
/// `x_s(0)`).
const RELEASE: [&str; 3] = [
    "controller.kind=pd",
    "slave.q0_deg=[35.0,125.0]",
    "operator.force={kind=\"sine\",amplitude=[0.0,0.0],omega=2.0}",
];

/// Where P+d comes to rest, per axis: `K (x_s − x_m) + K_h (x_m(0) − x_m) = 0` at the master
/// and `K (x_m − x_s) + K_e (x_s(0) − x_s) = 0` at the slave (delay does not move it).
fn equilibrium(s: &Scenario, start: &TraceRow) -> ([f64; 2], [f64; 2]) {
    let (k, k_h) = (s.controller.pd_kp, s.operator.stiffness);
    let k_e = 1000.0; // the paper's tissue
    let det = (k + k_h) * (k + k_e) - k * k;
    let mut x_m = [0.0; 2];
    let mut x_s = [0.0; 2];
    for i in 0..2 {
        let (b_m, b_s) = (k_h * start.x_m[i], k_e * start.x_s[i]);
        x_m[i] = ((k + k_e) * b_m + k * b_s) / det;
        x_s[i] = (k * b_m + (k + k_h) * b_s) / det;
    }
    (x_m, x_s)
}

fn assert_at_rest_at(rows: &[TraceRow], want: ([f64; 2], [f64; 2])) {
    let end = rows.last().unwrap();
    for i in 0..2 {
        assert!((end.x_m[i] - want.0[i]).abs() < 1e-4, "{end:?} vs {want:?}");
        assert!((end.x_s[i] - want.1[i]).abs() < 1e-4, "{end:?} vs {want:?}");
        assert!(
            end.v_m[i].abs() < 1e-4 && end.v_s[i].abs() < 1e-4,
            "{end:?}"
        );
    }
}

#[test]
fn without_delay_pd_settles_where_the_springs_balance() {
    let s = load(&RELEASE);
    let (rows, outcome) = run(&s);
    assert_eq!(outcome, Outcome::Completed);
    let start = rows[0];
    assert!(
        (0..2).any(|i| (start.x_m[i] - start.x_s[i]).abs() > 0.02),
        "the slave should start off the master: {start:?}"
    );
    assert_at_rest_at(&rows, equilibrium(&s, &start));
}

#[test]
fn with_200_ms_each_way_pd_still_settles_at_the_same_place() {
    let mut overrides = RELEASE.to_vec();
    overrides.push(DELAY_200);
    let s = load(&overrides);
    let (rows, outcome) = run(&s);
    assert_eq!(outcome, Outcome::Completed);
    assert_at_rest_at(&rows, equilibrium(&s, &rows[0]));
}

#[test]
fn on_the_paper_scenario_pd_tracks_with_bounded_errors_at_0_and_200_ms() {
    for faults in [None, Some(DELAY_200)] {
        let mut overrides = vec!["controller.kind=pd"];
        overrides.extend(faults);
        let (rows, outcome) = run(&load(&overrides));
        assert_eq!(outcome, Outcome::Completed, "{faults:?}");
        assert_eq!(rows.len(), 20_000);
        let m = Metrics::of(&rows);
        // The heavy damping that buys the delay margin keeps both tips within centimetres.
        assert!(m.position_error_rms[0] < 0.03, "{faults:?}: {m:?}");
        assert!(m.position_error_max[0] < 0.06, "{faults:?}: {m:?}");
        assert!(m.force_error_rms[0] < 80.0, "{faults:?}: {m:?}");
        // No estimates: θ̂ stays at θ̂(0).
        assert!(rows.iter().all(|r| r.theta_m == rows[0].theta_m));
    }
}

#[test]
fn the_delay_that_stops_the_proposed_controller_does_not_stop_pd() {
    let (_, proposed) = run(&load(&[DELAY_200]));
    assert!(
        matches!(proposed, Outcome::SafeStop { .. }),
        "the proposed controller under 200 ms: {proposed:?}"
    );
    let (_, pd) = run(&load(&["controller.kind=pd", DELAY_200]));
    assert_eq!(pd, Outcome::Completed);
}
