//! The mathematics of docs/model.md §§1–2 checked on random states: the task-space model
//! equals the joint-space Lagrangian, the regressor is exact, the skew factorisation is skew.

use approx::assert_relative_eq;
use nalgebra::{Matrix2, Vector2, Vector3};
use proptest::prelude::*;
use teleop_model::arm::ArmModel;
use teleop_model::task_space::*;

fn arm() -> impl Strategy<Value = ArmModel> {
    (0.5..10.0f64, 0.5..10.0f64, 0.2..1.0f64, 0.2..1.0f64).prop_map(|(m1, m2, l1, l2)| ArmModel {
        m1,
        m2,
        l1,
        l2,
    })
}

/// Joint angles away from the singularity (`|sin q2| ≥ 0.2`), either elbow.
fn posture() -> impl Strategy<Value = Vector2<f64>> {
    (-3.1..3.1f64, 0.2..2.94f64, any::<bool>())
        .prop_map(|(q1, q2, flip)| Vector2::new(q1, if flip { -q2 } else { q2 }))
}

fn vec2(r: f64) -> impl Strategy<Value = Vector2<f64>> {
    (-r..r, -r..r).prop_map(|(a, b)| Vector2::new(a, b))
}

fn theta() -> impl Strategy<Value = Vector3<f64>> {
    (0.05..10.0f64, 0.05..10.0f64, 0.05..10.0f64).prop_map(|(a, b, c)| Vector3::new(a, b, c))
}

proptest! {
    /// `M0 (J q̈ + J̇q̇) + C0 J q̇ = J⁻ᵀ (M q̈ + V)` for the true θ.
    #[test]
    fn task_space_model_equals_joint_space_dynamics(
        arm in arm(), q in posture(), qd in vec2(3.0), qdd in vec2(5.0),
    ) {
        let th = arm.theta();
        let j = arm.jacobian(&q);
        let xdd = j * qdd + arm.jdot_qdot(&q, &qd);
        let lhs = task_space_inertia(&th, &q) * xdd + task_space_coriolis(&th, &q, &qd) * (j * qd);
        let rhs = j.transpose().try_inverse().unwrap()
            * (arm.joint_inertia(&q) * qdd + arm.joint_bias(&q, &qd));
        let scale = 1.0 + rhs.norm();
        assert_relative_eq!(lhs, rhs, epsilon = 1e-9 * scale);
    }

    /// `Y θ = M0 a + C0 v` and `Y_skew θ = M0 a + C0_skew v` for every θ.
    #[test]
    fn regressor_is_linear_in_theta(
        th in theta(), q in posture(), qd in vec2(3.0), a in vec2(5.0), v in vec2(2.0),
    ) {
        let direct = task_space_inertia(&th, &q) * a + task_space_coriolis(&th, &q, &qd) * v;
        let direct_skew = task_space_inertia(&th, &q) * a + task_space_coriolis_skew(&th, &q, &qd) * v;
        let scale = 1.0 + direct.norm() + direct_skew.norm();
        assert_relative_eq!(regressor(&q, &qd, &a, &v) * th, direct, epsilon = 1e-10 * scale);
        assert_relative_eq!(regressor_skew(&q, &qd, &a, &v) * th, direct_skew, epsilon = 1e-10 * scale);
        // The skew factorisation has no θ3 term.
        prop_assert_eq!(regressor_skew(&q, &qd, &a, &v).column(2).norm(), 0.0);
    }

    /// `M0` is symmetric positive definite, and its closed-form inverse is its inverse.
    #[test]
    fn task_space_inertia_is_spd(th in theta(), q in posture()) {
        let m0 = task_space_inertia(&th, &q);
        assert_relative_eq!(m0, m0.transpose(), epsilon = 1e-12 * m0.norm());
        let eig = m0.symmetric_eigen().eigenvalues;
        prop_assert!(eig.min() > 0.0, "eigenvalues {eig}");
        let product = m0 * task_space_inertia_inverse(&th, &q);
        assert_relative_eq!(product, Matrix2::identity(), epsilon = 1e-9);
    }

    /// `xᵀ (Ṁ0 - 2 C0_skew) x = 0`, with `Ṁ0 = ∂M0/∂q · q̇` by central differences.
    #[test]
    fn skew_factorisation_is_skew(
        th in theta(), q in posture(), qd in vec2(3.0), x in vec2(1.0),
    ) {
        let h = 1e-6;
        let m0_dot = (task_space_inertia(&th, &(q + qd * h)) - task_space_inertia(&th, &(q - qd * h))) / (2.0 * h);
        let n = m0_dot - task_space_coriolis_skew(&th, &q, &qd) * 2.0;
        let scale = 1.0 + m0_dot.norm() * x.norm_squared();
        prop_assert!((x.transpose() * n * x)[0].abs() < 1e-5 * scale);
    }
}
