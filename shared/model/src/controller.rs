//! What the controllers share: which side they sit on, the signals of one tick, the projection.
//!
//! Each side uses its own local signals and the remote ones it received for tick `k`
//! (docs/model.md §4); the side decides the signs of the force terms.

use nalgebra::{Vector2, Vector3};

use crate::baseline::Baseline;
use crate::gains::{ControllerConfig, ControllerKind};
use crate::pd::Pd;
use crate::proposed::Proposed;
use crate::signals::PlanarKinematics;

/// Master or slave.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The operator's side: local force `f_h`, remote force `f_e`.
    Master,
    /// The environment's side: local force `f_e`, remote force `f_h`.
    Slave,
}

/// The inputs of one controller at tick `k`.
#[derive(Debug, Clone, Copy)]
pub struct ControlInputs {
    /// Local joint angles, rad.
    pub q: Vector2<f64>,
    /// Local joint rates, rad/s.
    pub qd: Vector2<f64>,
    /// Local tip (x, v, a).
    pub local: PlanarKinematics,
    /// Remote tip as received (x, v, a).
    pub remote: PlanarKinematics,
    /// The force measured on this side: `f_h` at the master, `f_e` at the slave.
    pub local_force: Vector2<f64>,
    /// The force received from the other side: `f_e` at the master, `f_h` at the slave.
    pub remote_force: Vector2<f64>,
    /// Ticks since the remote sample was published (docs/delay.md §1): what a delay-aware law
    /// knows of the delay, from the sample's tick stamp.
    pub remote_age: u64,
}

/// The controller chosen by `controller.kind`.
#[derive(Debug, Clone)]
pub enum Controller {
    /// docs/model.md §4.
    Proposed(Proposed),
    /// docs/model.md §5.
    Baseline(Baseline),
    /// The P+d comparison (`pd.rs`).
    Pd(Pd),
}

impl Controller {
    /// The configured controller for `side`, with `θ̂(0) = theta0`; `period_s` is `T`.
    pub fn new(config: &ControllerConfig, side: Side, period_s: f64) -> Self {
        match config.kind {
            ControllerKind::Proposed => Controller::Proposed(Proposed::new(config, side, period_s)),
            ControllerKind::Baseline => Controller::Baseline(Baseline::new(config, side, period_s)),
            ControllerKind::Pd => Controller::Pd(Pd::new(config, side, period_s)),
        }
    }

    /// The command for tick `k`; also advances `θ̂(k) → θ̂(k+1)`.
    pub fn command(&mut self, inputs: &ControlInputs) -> Vector2<f64> {
        match self {
            Controller::Proposed(c) => c.command(inputs),
            Controller::Baseline(c) => c.command(inputs),
            Controller::Pd(c) => c.command(inputs),
        }
    }

    /// Resumes from estimates `theta` (a restarted process).
    pub fn set_theta(&mut self, theta: Vector3<f64>) {
        match self {
            Controller::Proposed(c) => c.set_theta(theta),
            Controller::Baseline(c) => c.set_theta(theta),
            Controller::Pd(c) => c.set_theta(theta),
        }
    }

    /// The current estimates `θ̂(k)`.
    pub fn theta(&self) -> Vector3<f64> {
        match self {
            Controller::Proposed(c) => c.theta(),
            Controller::Baseline(c) => c.theta(),
            Controller::Pd(c) => c.theta(),
        }
    }
}

/// The projection of docs/model.md §4.2: each estimate clamped to `[theta_min, theta_max]`.
#[derive(Debug, Clone, Copy)]
pub struct Projection {
    lower: Vector3<f64>,
    upper: Vector3<f64>,
}

impl Projection {
    /// The bounds of `config`.
    pub fn new(config: &ControllerConfig) -> Self {
        Projection {
            lower: config.theta_min.vector(),
            upper: config.theta_max.vector(),
        }
    }

    /// `θ` clamped into the box.
    pub fn apply(&self, theta: Vector3<f64>) -> Vector3<f64> {
        theta.zip_zip_map(&self.lower, &self.upper, |t, lo, hi| t.clamp(lo, hi))
    }
}
