//! A Panda slave for the model's tests: the arm of assets/robots, at rest at `Q0`, under the
//! proposed law's translation task from a scale of its true parameters, one RK4 step a tick.

use std::path::PathBuf;

use teleop_model::body::{ArmSetup, Body, ChainSetup, PlantSource};
use teleop_model::chain::Chain;
use teleop_model::controller::Side;
use teleop_model::gains::ControllerConfig;
use teleop_model::task::{
    ChainControllerConfig, ParameterBounds, Posture, TaskGains, TaskKind, rates_per_kind,
};

/// The start, `panda-wall.toml`'s.
pub const Q0: [f64; 7] = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];

/// The tick, s.
pub const PERIOD_S: f64 = 0.001;

/// The Panda, tip `panda_hand`.
pub fn panda() -> Chain {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/robots/panda.urdf");
    teleop_urdf::chain_from_file(path, "panda_hand").unwrap()
}

/// A Panda slave whose law starts from `scale` times the true parameters and adapts at `rate`
/// times the default rates, its arm moved by `plant`.
pub fn panda_body(scale: f64, rate: f64, plant: PlantSource) -> Body {
    Body::new(
        &panda_arm(scale, rate, plant),
        &ControllerConfig::default(),
        Side::Slave,
        PERIOD_S,
        1,
        0.0,
    )
}

/// The arm of `panda_body`.
#[allow(dead_code)] // not every test file builds a whole robot
pub fn panda_arm(scale: f64, rate: f64, plant: PlantSource) -> ArmSetup {
    let chain = panda();
    let estimates: Vec<f64> = chain.parameters().iter().map(|p| scale * p).collect();
    let controller = ChainControllerConfig {
        task: TaskKind::Translation,
        gains: TaskGains::from_config(&ControllerConfig::default()),
        posture: Posture {
            q0: Q0.to_vec(),
            kp: 400.0,
            kv: 40.0,
        },
        bounds: ParameterBounds::around(&estimates, 2.0, 0.2),
        rates: rates_per_kind(chain.dof(), rate, 0.1 * rate, 0.01 * rate),
        estimates,
    };
    ArmSetup::Chain(Box::new(ChainSetup {
        chain,
        q0: Q0.to_vec(),
        controller,
        plant,
    }))
}
