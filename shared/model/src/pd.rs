//! The P+damping (P+d) bilateral controller of Nuño, Basañez and Ortega (Automatica 47 (2011)
//! 485–495): a position–position spring plus local damping, stable under bounded variable delay
//! when the damping is large enough; the delay-robust comparison for the proposed controller.

use nalgebra::{Vector2, Vector3};

use crate::controller::{ControlInputs, Side};
use crate::gains::ControllerConfig;

/// One side of the P+d controller.
///
/// The tutorial's law, in joint space with local `l` (here the master) and remote `r` (the
/// slave), delays `0 ≤ T_i(t) ≤ *T_i`, `T_l` the delay of what the local side sends:
///
/// - `τ_l = −K_l (q_l − q_r(t − T_r(t))) − B_l q̇_l + g_l(q_l)`
/// - `τ_r = −K_r (q_r − q_l(t − T_l(t))) − B_r q̇_r + g_r(q_r)`
///
/// (its P+d scheme for variable delays; the text was not at hand to confirm the proposition and
/// equation numbers). Here it acts in task space, base frame, with one gain pair for both sides
/// (`K = pd_kp`, `B = pd_damping`):
///
/// - `f_m(k) = −K (x_m(k) − x_s(k − d_s(k))) − B v_m(k)`
/// - `f_s(k) = −K (x_s(k) − x_m(k − d_m(k))) − B v_s(k)`
///
/// with `d_m(k)`, `d_s(k)` the ages of the samples held from `master/to-slave` and
/// `slave/to-master` (`T_l`, `T_r` of the tutorial).
///
/// The passivity argument carries over because `τ = Jᵀ f` and `v = J q̇` make `vᵀ f = q̇ᵀ τ`:
/// each arm is passive from `f` to `v` with its kinetic energy as storage, and
/// `V = E_m / K + E_s / K + ½ |x_m − x_s|²` has, with `ẋ = v`, the derivative of the tutorial's
/// function with `q` replaced by `x`. The arms move in a horizontal plane (docs/model.md §1), so
/// the gravity compensation `g_i(q_i)` is zero. `DampingCondition` gives the delays the gains
/// admit.
#[derive(Debug, Clone)]
pub struct Pd {
    kp: f64,
    damping: f64,
    theta0: Vector3<f64>,
}

impl Pd {
    /// The controller for `side` with the gains of `config`. Both sides run the same law with
    /// the same gains; `period_s` is not needed, since the law keeps no state between ticks.
    pub fn new(config: &ControllerConfig, _side: Side, _period_s: f64) -> Self {
        Pd {
            kp: config.pd_kp,
            damping: config.pd_damping,
            theta0: Vector3::from(config.theta0),
        }
    }

    /// P+d has no estimates: this is the configured `θ̂(0)`, constant, so that telemetry and
    /// traces keep their columns.
    pub fn theta(&self) -> Vector3<f64> {
        self.theta0
    }

    /// Nothing to resume: the law has no estimates, and a restarted process rejoins from its
    /// plant state alone.
    pub fn set_theta(&mut self, _theta: Vector3<f64>) {}

    /// `f_m(k)` or `f_s(k)`. The remote tip is the sample as received, already late by the
    /// link's delay and shifted by the re-indexing offset; no force is used (position–position).
    pub fn command(&self, s: &ControlInputs) -> Vector2<f64> {
        -(s.local.x - s.remote.x) * self.kp - s.local.v * self.damping
    }
}

/// Both sides of the P+d stability condition `4 B_m B_s > (*T_m + *T_s)² K_m K_s`, with
/// `*T_m` the delay bound of `master/to-slave` (what the slave receives late, the tutorial's
/// `*T_l`) and `*T_s` that of `slave/to-master` (`*T_r`).
///
/// Derivation, the tutorial's Lyapunov argument in task space with `f_h = f_e = 0`:
/// `V̇ = −(B/K)(|v_m|² + |v_s|²) − v_mᵀ ∫_{t−T_s}^{t} v_s − v_sᵀ ∫_{t−T_m}^{t} v_m`. Its lemma,
/// `−2 ∫ xᵀ ∫_{−T(σ)}^{0} y(σ+θ) dθ dσ ≤ α ‖x‖² + (*T²/α) ‖y‖²`, bounds the cross terms, and
/// constants `α_m, α_s > 0` making `∫V̇ ≤ −ε ∫(|v_m|² + |v_s|²)` exist exactly when
/// `(2B_m/K_m)(2B_s/K_s) > (*T_m + *T_s)²`. The form `4 B_m B_s > (*T_m² + *T_s²) K_m K_s`
/// agrees when one delay is zero but is weaker, by up to a factor 2 for equal delays, and does
/// not follow from this argument; this sum form implies it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampingCondition {
    /// `4 B_m B_s`, N²s²/m².
    pub lhs: f64,
    /// `(*T_m + *T_s)² K_m K_s`, N²s²/m².
    pub rhs: f64,
}

impl DampingCondition {
    /// The condition for the gains of `config` and the one-way delay bounds `to_slave_s`
    /// (`*T_m`) and `to_master_s` (`*T_s`), s.
    pub fn new(config: &ControllerConfig, to_slave_s: f64, to_master_s: f64) -> Self {
        let round_trip = to_slave_s + to_master_s;
        DampingCondition {
            lhs: 4.0 * config.pd_damping * config.pd_damping,
            rhs: round_trip * round_trip * config.pd_kp * config.pd_kp,
        }
    }

    /// Whether it holds (strictly, as in the source).
    pub fn holds(&self) -> bool {
        self.lhs > self.rhs
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signals::PlanarKinematics as Kinematics;

    fn config(kp: f64, damping: f64) -> ControllerConfig {
        ControllerConfig {
            pd_kp: kp,
            pd_damping: damping,
            ..ControllerConfig::default()
        }
    }

    fn inputs(local: Kinematics, remote: Kinematics) -> ControlInputs {
        ControlInputs {
            q: Vector2::new(0.5, 2.3),
            qd: Vector2::new(0.1, -0.2),
            local,
            remote,
            local_force: Vector2::new(30.0, -4.0),
            remote_force: Vector2::new(-7.0, 11.0),
            remote_age: 3,
        }
    }

    #[test]
    fn the_law_is_a_spring_to_the_received_tip_plus_local_damping() {
        let pd = Pd::new(&config(400.0, 500.0), Side::Master, 0.001);
        let local = Kinematics {
            x: Vector2::new(0.10, 0.40),
            v: Vector2::new(0.02, -0.01),
            a: Vector2::new(3.0, 3.0),
        };
        let remote = Kinematics {
            x: Vector2::new(0.09, 0.42),
            v: Vector2::new(-5.0, 5.0),
            a: Vector2::new(-9.0, 9.0),
        };
        // −400 (0.01, −0.02) − 500 (0.02, −0.01) = (−4 − 10, 8 + 5)
        let f = pd.command(&inputs(local, remote));
        assert!((f - Vector2::new(-14.0, 13.0)).norm() < 1e-12, "{f}");
    }

    #[test]
    fn both_sides_run_the_same_law_and_ignore_forces_and_remote_motion() {
        let c = config(250.0, 300.0);
        let (m, s) = (
            Pd::new(&c, Side::Master, 0.001),
            Pd::new(&c, Side::Slave, 0.001),
        );
        let local = Kinematics {
            x: Vector2::new(-0.05, 0.38),
            v: Vector2::new(0.1, 0.0),
            ..Kinematics::default()
        };
        let remote = Kinematics {
            x: Vector2::new(-0.05, 0.38),
            ..Kinematics::default()
        };
        let mut other = inputs(local, remote);
        other.local_force = Vector2::zeros();
        other.remote_force = Vector2::new(1e4, 1e4);
        other.remote.v = Vector2::new(3.0, 3.0);
        other.remote.a = Vector2::new(100.0, 0.0);
        let want = Vector2::new(-30.0, 0.0); // coincident tips: damping only
        for f in [
            m.command(&inputs(local, remote)),
            s.command(&inputs(local, remote)),
            s.command(&other),
        ] {
            assert!((f - want).norm() < 1e-12, "{f}");
        }
    }

    #[test]
    fn the_estimates_are_the_configured_start_and_stay_so() {
        let c = ControllerConfig::default();
        let mut pd = Pd::new(&c, Side::Slave, 0.001);
        pd.set_theta(Vector3::new(9.0, 9.0, 9.0));
        assert_eq!(pd.theta(), Vector3::from(c.theta0));
    }

    #[test]
    fn the_condition_is_strict_and_sums_the_two_delays() {
        // B = K (T_m + T_s) / 2 is the edge: 4 · 100² = (0.3 + 0.2)² · 400².
        let at_edge = DampingCondition::new(&config(400.0, 100.0), 0.3, 0.2);
        assert_eq!((at_edge.lhs, at_edge.rhs), (40_000.0, 40_000.0));
        assert!(!at_edge.holds());
        assert!(DampingCondition::new(&config(400.0, 100.001), 0.3, 0.2).holds());
        // The same round trip split differently gives the same answer.
        assert!(!DampingCondition::new(&config(400.0, 100.0), 0.5, 0.0).holds());
        // Without delay any positive damping will do.
        assert!(DampingCondition::new(&config(400.0, 1e-6), 0.0, 0.0).holds());
        assert!(!DampingCondition::new(&config(400.0, 0.0), 0.0, 0.0).holds());
    }

    #[test]
    fn the_default_gains_admit_a_one_second_bound_each_way() {
        assert!(DampingCondition::new(&ControllerConfig::default(), 1.0, 1.0).holds());
    }
}
