//! The plant integrator: RK4 converges at fourth order, and the free arm conserves energy.

use nalgebra::Vector2;
use teleop_model::arm::ArmModel;
use teleop_model::plant::Plant;

/// The paper's arm, moving briskly and left to coast.
fn coasting(period_s: f64, substeps: u32) -> Plant {
    Plant::new_at(
        ArmModel::PAPER,
        Vector2::new(0.5, 2.0),
        Vector2::new(1.5, -2.0),
        period_s,
        substeps,
    )
}

/// The state after coasting `ticks` ticks of length `period_s`.
fn coast(period_s: f64, substeps: u32, ticks: usize) -> (Vector2<f64>, Vector2<f64>) {
    let mut p = coasting(period_s, substeps);
    for _ in 0..ticks {
        p.advance(&Vector2::zeros());
    }
    (p.q(), p.qd())
}

#[test]
fn rk4_converges_at_fourth_order() {
    // Integrate 0.2 s with steps h, h/2, h/4; the error ratio tends to 2⁴ = 16.
    let reference = coast(0.2 / 4096.0, 1, 4096);
    let err = |n: usize| {
        let (q, qd) = coast(0.2 / n as f64, 1, n);
        ((q - reference.0).norm_squared() + (qd - reference.1).norm_squared()).sqrt()
    };
    let (e1, e2, e3) = (err(16), err(32), err(64));
    let (r1, r2) = (e1 / e2, e2 / e3);
    assert!(
        (13.0..19.0).contains(&r1),
        "error ratios {r1}, {r2} (errors {e1:e}, {e2:e}, {e3:e})"
    );
    assert!(
        (13.0..19.0).contains(&r2),
        "error ratios {r1}, {r2} (errors {e1:e}, {e2:e}, {e3:e})"
    );
}

#[test]
fn free_arm_conserves_energy() {
    let mut p = coasting(0.001, 4);
    let arm = ArmModel::PAPER;
    let e0 = arm.kinetic_energy(&p.q(), &p.qd());
    assert!(e0 > 1.0, "the arm must be moving (E = {e0} J)");
    for _ in 0..20_000 {
        p.advance(&Vector2::zeros());
    }
    let e1 = arm.kinetic_energy(&p.q(), &p.qd());
    assert!(
        ((e1 - e0) / e0).abs() < 1e-6,
        "energy drifted from {e0} J to {e1} J in 20 s"
    );
}

#[test]
fn measured_acceleration_is_the_velocity_difference() {
    let mut p = Plant::new(ArmModel::PAPER, Vector2::new(0.5, 2.0), 0.001, 4);
    assert_eq!(p.sense().a, Vector2::zeros(), "a(0) = 0");
    let v0 = p.sense().v;
    p.advance(&Vector2::new(10.0, 0.0));
    let s = p.sense();
    assert_eq!(s.a, (s.v - v0) / 0.001);
}
