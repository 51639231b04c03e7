//! A simulated robot: the true arm, its joint state, and the sampled sensing of docs/model.md §3.
//!
//! The plant is integrated in joint space with RK4 and `substeps` equal steps; its Cartesian
//! input is held over the tick, with `Jᵀ` evaluated at every stage.

use nalgebra::{Vector2, Vector4};

use crate::arm::ArmModel;
use crate::integrator::rk4_step;
use crate::signals::PlanarKinematics;

/// One robot's plant.
#[derive(Debug, Clone)]
pub struct Plant {
    model: ArmModel,
    /// Joint angles, rad.
    q: Vector2<f64>,
    /// Joint rates, rad/s.
    qd: Vector2<f64>,
    /// The tip as sensed at this tick; computed once per tick, read several times.
    sensed: PlanarKinematics,
    period_s: f64,
    substeps: u32,
}

impl Plant {
    /// A plant at rest at joint angles `q0` (rad).
    pub fn new(model: ArmModel, q0: Vector2<f64>, period_s: f64, substeps: u32) -> Self {
        Plant::new_at(model, q0, Vector2::zeros(), period_s, substeps)
    }

    /// A plant at joint angles `q` (rad) moving at joint rates `qd` (rad/s).
    pub fn new_at(
        model: ArmModel,
        q: Vector2<f64>,
        qd: Vector2<f64>,
        period_s: f64,
        substeps: u32,
    ) -> Self {
        let mut plant = Plant {
            model,
            q,
            qd,
            sensed: PlanarKinematics::default(),
            period_s,
            substeps,
        };
        plant.sensed = plant.measure(None);
        plant
    }

    /// Joint angles `q(k)`, rad.
    pub fn q_slice(&self) -> &[f64] {
        self.q.as_slice()
    }

    /// Joint angles `q(k)`, rad.
    pub fn q(&self) -> Vector2<f64> {
        self.q
    }

    /// Joint rates `q̇(k)`, rad/s.
    pub fn qd(&self) -> Vector2<f64> {
        self.qd
    }

    /// The tip as sensed at this tick: `x(k)`, `v(k) = J q̇`, `a(k) = (v(k) - v(k-1)) / T`.
    pub fn sense(&self) -> PlanarKinematics {
        self.sensed
    }

    /// Senses the current joint state; `v_prev` is `v(k-1)` (`None` at tick 0: `a(0) = 0`).
    fn measure(&self, v_prev: Option<Vector2<f64>>) -> PlanarKinematics {
        let x = self.model.forward_kinematics(&self.q);
        let v = self.model.jacobian(&self.q) * self.qd;
        let a = match v_prev {
            Some(v_prev) => (v - v_prev) / self.period_s,
            None => Vector2::zeros(),
        };
        PlanarKinematics { x, v, a }
    }

    /// Integrates `[t_k, t_k+1]` under the Cartesian tip force `f` (zero-order hold).
    pub fn advance(&mut self, f: &Vector2<f64>) {
        let v_prev = self.sensed.v;
        let h = self.period_s / f64::from(self.substeps);
        let model = self.model;
        let rhs = |y: &Vector4<f64>| {
            let q = Vector2::new(y[0], y[1]);
            let qd = Vector2::new(y[2], y[3]);
            let qdd = model.forward_dynamics(&q, &qd, f);
            Vector4::new(qd[0], qd[1], qdd[0], qdd[1])
        };
        let mut y = Vector4::new(self.q[0], self.q[1], self.qd[0], self.qd[1]);
        for _ in 0..self.substeps {
            y = rk4_step(rhs, &y, h);
        }
        self.q = Vector2::new(y[0], y[1]);
        self.qd = Vector2::new(y[2], y[3]);
        self.sensed = self.measure(Some(v_prev));
    }
}
