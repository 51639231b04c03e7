//! A chain robot in its safe state (docs/model.md §9.9): it holds its weight as its law knows it
//! (`ĝ(q) = g(q; π̂)`) while the tip's damper stops it. With its estimates at the truth a Panda at
//! rest stays where it is; with half of them it sinks, under the half of its weight it does not
//! know of.

use std::path::PathBuf;

use teleop_model::body::{ArmSetup, Body, ChainSetup};
use teleop_model::chain::Chain;
use teleop_model::controller::Side;
use teleop_model::gains::{ControllerConfig, InertiaMode};
use teleop_model::signals::TaskVector;
use teleop_model::task::{
    ChainControllerConfig, ParameterBounds, Posture, TaskGains, TaskKind, rates_per_kind,
};

const Q0: [f64; 7] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];

fn panda() -> Chain {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/robots/panda.urdf");
    teleop_urdf::chain_from_file(path, "panda_hand").unwrap()
}

/// A Panda at rest at `Q0` whose law starts from `scale` times the true parameters.
fn body(scale: f64) -> Body {
    let chain = panda();
    let estimates: Vec<f64> = chain.parameters().iter().map(|p| scale * p).collect();
    let controller = ChainControllerConfig {
        task: TaskKind::Translation,
        gains: TaskGains {
            alpha: 1.0,
            kmv: 20.0,
            ksv: 20.0,
            kmp: 100.0,
            ksp: 100.0,
            c2: 0.2,
            c3: 0.2,
            inertia: InertiaMode::Adaptive,
            lambda: 20.0,
            kd: 300.0,
            pd_kp: 1000.0,
            pd_damping: 100.0,
            orientation_length: 0.1,
        },
        posture: Posture {
            q0: Q0.to_vec(),
            kp: 400.0,
            kv: 40.0,
        },
        bounds: ParameterBounds::around(&estimates, 2.0, 0.2),
        rates: rates_per_kind(chain.dof(), 1.0, 0.1, 0.01),
        estimates,
    };
    let setup = ArmSetup::Chain(Box::new(ChainSetup {
        chain,
        q0: Q0.to_vec(),
        controller,
    }));
    Body::new(
        &setup,
        &ControllerConfig::default(),
        Side::Slave,
        0.001,
        1,
        0.0,
    )
}

/// How far the tip has moved after `ticks` of the safe state (its hold, no tip force).
fn sink(mut body: Body, ticks: usize) -> f64 {
    let start = body.sense().x;
    for _ in 0..ticks {
        body.rest();
        body.advance(&TaskVector::zeros());
    }
    let end = body.sense().x;
    (0..3)
        .map(|i| (end[i] - start[i]).powi(2))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn a_panda_in_its_safe_state_holds_the_weight_its_law_knows() {
    let known = sink(body(1.0), 500);
    let half = sink(body(0.5), 500);
    assert!(
        known < 1e-9,
        "with the true parameters the tip moved {known} m"
    );
    assert!(half > 0.01, "with half of them the tip moved only {half} m");
}
