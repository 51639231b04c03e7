//! The rigid-body chain of docs/model.md §8 checked against itself and against the closed-form
//! arm: built as the 2-link arm it equals `arm.rs` exactly; on random 3-D chains (revolute and
//! prismatic, any axes, full inertias) RNEA, CRBA, gravity, the regressor, the Jacobian and
//! `J̇q̇` agree with one another and with finite differences of forward kinematics and energy.

use approx::assert_relative_eq;
use nalgebra::{DVector, Matrix3, Vector2, Vector3};
use proptest::prelude::*;
use teleop_model::arm::ArmModel;
use teleop_model::chain::{
    Chain, ChainData, ChainError, Inertia, Joint, JointKind, Limits, Motion, Pose, body_regressor,
};

/// A small seeded generator (SplitMix64), so that one proptest seed draws a whole chain.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }

    fn vec3(&mut self, r: f64) -> Vector3<f64> {
        Vector3::new(self.range(-r, r), self.range(-r, r), self.range(-r, r))
    }

    fn vector(&mut self, n: usize, r: f64) -> DVector<f64> {
        DVector::from_fn(n, |_, _| self.range(-r, r))
    }
}

/// A random symmetric positive-definite rotational inertia: `A Aᵀ + ε I`.
fn random_inertia(rng: &mut Rng) -> Inertia {
    let a = Matrix3::from_fn(|_, _| rng.range(-0.3, 0.3));
    let about_com = a * a.transpose() + Matrix3::identity() * 0.01;
    Inertia::new(rng.range(0.2, 5.0), rng.vec3(0.3), about_com)
}

/// A joint axis: half the time `±x`, `±y` or `±z` (the chain's shortcut for axes of the joint's
/// own frame, which most URDF joints use), otherwise any direction.
fn random_axis(rng: &mut Rng) -> Vector3<f64> {
    if rng.next() < 0.5 {
        let mut axis = Vector3::zeros();
        axis[(rng.next() * 3.0) as usize % 3] = if rng.next() < 0.5 { -1.0 } else { 1.0 };
        axis
    } else {
        rng.vec3(1.0) + Vector3::new(0.0, 0.0, 0.2)
    }
}

/// `n` joints, about a third prismatic, with random axes, placements and bodies.
fn random_chain(rng: &mut Rng, n: usize) -> Chain {
    let joints = (0..n)
        .map(|i| Joint {
            name: format!("j{i}"),
            link: format!("l{i}"),
            kind: if rng.next() < 0.3 {
                JointKind::Prismatic
            } else {
                JointKind::Revolute
            },
            axis: random_axis(rng),
            placement: Pose::from_xyz_rpy(
                rng.vec3(0.4).into(),
                [
                    rng.range(-3.0, 3.0),
                    rng.range(-1.5, 1.5),
                    rng.range(-3.0, 3.0),
                ],
            ),
            limits: Limits::NONE,
            inertia: random_inertia(rng),
        })
        .collect();
    let tip = Pose::from_xyz_rpy(rng.vec3(0.2).into(), [0.3, -0.2, 0.5]);
    Chain::with_gravity(joints, tip, rng.range(0.0, 12.0)).unwrap()
}

/// The closed-form arm as a chain: joints about `z`, a point mass at the end of each link (the
/// elbow mass in link 1's frame at `(l1, 0, 0)`), the tip at `(l2, 0, 0)` of link 2's frame.
/// Gravity along `−z` is normal to the plane, so it does no work: the arm's `G = 0`.
fn planar(arm: &ArmModel) -> Chain {
    let joint = |name: &str, at: f64, mass: f64, length: f64| Joint {
        name: name.into(),
        link: format!("{name}_link"),
        kind: JointKind::Revolute,
        axis: Vector3::z(),
        placement: Pose::from_translation(Vector3::new(at, 0.0, 0.0)),
        limits: Limits::NONE,
        inertia: Inertia::new(mass, Vector3::new(length, 0.0, 0.0), Matrix3::zeros()),
    };
    let joints = vec![
        joint("joint1", 0.0, arm.m1, arm.l1),
        joint("joint2", arm.l1, arm.m2, arm.l2),
    ];
    Chain::new(
        joints,
        Pose::from_translation(Vector3::new(arm.l2, 0.0, 0.0)),
    )
    .unwrap()
}

/// The tip's angular velocity from `Ṙ Rᵀ = [ω]×`, by central differences along `q̇`.
fn tip_twist_by_differences(
    chain: &Chain,
    q: &DVector<f64>,
    qd: &DVector<f64>,
) -> [Vector3<f64>; 2] {
    let h = 1e-6;
    let mut data = ChainData::new(chain);
    let plus = *chain.forward_kinematics(&mut data, (q + qd * h).as_slice());
    let minus = *chain.forward_kinematics(&mut data, (q - qd * h).as_slice());
    let here = *chain.forward_kinematics(&mut data, q.as_slice());
    let linear = (plus.translation - minus.translation) / (2.0 * h);
    let w = (plus.rotation - minus.rotation) / (2.0 * h) * here.rotation.transpose();
    let angular = Vector3::new(
        w[(2, 1)] - w[(1, 2)],
        w[(0, 2)] - w[(2, 0)],
        w[(1, 0)] - w[(0, 1)],
    ) / 2.0;
    [linear, angular]
}

/// `U(q) = Σ m_i g z_i`, the potential energy of the bodies' centres of mass.
fn potential(chain: &Chain, data: &mut ChainData, q: &DVector<f64>) -> f64 {
    chain.forward_kinematics(data, q.as_slice());
    chain
        .joints()
        .iter()
        .zip(data.joint_poses())
        .map(|(j, pose)| j.inertia.mass() * chain.gravity() * pose.act_point(&j.inertia.com()).z)
        .sum()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The planar arm of §1 built as a chain gives the closed form's FK, J, J̇q̇, M, C q̇ and g = 0.
    #[test]
    fn the_planar_chain_is_the_closed_form_arm(
        m1 in 0.5..10.0f64, m2 in 0.5..10.0f64, l1 in 0.2..1.0f64, l2 in 0.2..1.0f64,
        q in prop::array::uniform2(-3.1..3.1f64), qd in prop::array::uniform2(-3.0..3.0f64),
        qdd in prop::array::uniform2(-5.0..5.0f64),
    ) {
        let arm = ArmModel { m1, m2, l1, l2 };
        let chain = planar(&arm);
        let mut data = ChainData::new(&chain);
        let (qv, qdv) = (Vector2::from(q), Vector2::from(qd));

        let tip = chain.forward_kinematics(&mut data, &q).translation;
        let x = arm.forward_kinematics(&qv);
        assert_relative_eq!(tip, Vector3::new(x[0], x[1], 0.0), epsilon = 1e-12);
        let j = chain.jacobian(&mut data, &q).clone();
        assert_relative_eq!(j.fixed_view::<2, 2>(0, 0).into_owned(), arm.jacobian(&qv), epsilon = 1e-12);
        let jdqd = *chain.jdot_qdot(&mut data, &q, &qd);
        let closed = arm.jdot_qdot(&qv, &qdv);
        assert_relative_eq!(Vector2::new(jdqd[0], jdqd[1]), closed, epsilon = 1e-11);
        let m = chain.crba(&mut data, &q).clone();
        assert_relative_eq!(m.fixed_view::<2, 2>(0, 0).into_owned(), arm.joint_inertia(&qv), epsilon = 1e-12);
        let g = chain.gravity_torques(&mut data, &q).clone();
        assert_relative_eq!(g.norm(), 0.0, epsilon = 1e-12);
        let cqd = chain.nonlinear_effects(&mut data, &q, &qd) - &g;
        assert_relative_eq!(Vector2::new(cqd[0], cqd[1]), arm.joint_bias(&qv, &qdv), epsilon = 1e-11);
        let tau = chain.rnea(&mut data, &q, &qd, &qdd).clone();
        let closed = arm.joint_inertia(&qv) * Vector2::from(qdd) + arm.joint_bias(&qv, &qdv);
        assert_relative_eq!(Vector2::new(tau[0], tau[1]), closed, epsilon = 1e-10);
    }

    /// On random chains: `τ = M q̈ + (C q̇ + g)`, `M` symmetric positive definite, `Y π = τ`,
    /// `g = ∂U/∂q`, `J q̇` and `J̇ q̇` the derivatives of forward kinematics along the motion.
    #[test]
    fn the_algorithms_agree_on_random_chains(seed in any::<u64>(), n in 1usize..8) {
        let mut rng = Rng(seed);
        let chain = random_chain(&mut rng, n);
        let mut data = ChainData::new(&chain);
        let (q, qd, qdd) = (rng.vector(n, 2.0), rng.vector(n, 2.0), rng.vector(n, 4.0));

        let tau = chain.rnea(&mut data, q.as_slice(), qd.as_slice(), qdd.as_slice()).clone();
        let nle = chain.nonlinear_effects(&mut data, q.as_slice(), qd.as_slice()).clone();
        let g = chain.gravity_torques(&mut data, q.as_slice()).clone();
        let m = chain.crba(&mut data, q.as_slice()).clone();
        let scale = 1.0 + tau.amax() + nle.amax();
        assert_relative_eq!(&m * &qdd + &nle, tau.clone(), epsilon = 1e-11 * scale);
        let at_rest = chain.nonlinear_effects(&mut data, q.as_slice(), &vec![0.0; n]).clone();
        assert_relative_eq!(at_rest, g.clone(), epsilon = 1e-12 * scale);
        assert_relative_eq!(m.clone(), m.transpose(), epsilon = 1e-13);
        prop_assert!(m.clone().symmetric_eigenvalues().min() > 0.0);

        let y = chain.regressor(&mut data, q.as_slice(), qd.as_slice(), qdd.as_slice()).clone();
        let pi = DVector::from_vec(chain.parameters());
        assert_relative_eq!(&y * &pi, tau, epsilon = 1e-11 * scale);
        // The update's product without Y: Yᵀ u as Y's own transpose gives it.
        let u = rng.vector(n, 3.0);
        let want = y.transpose() * &u;
        let got = chain
            .regressor_transpose_mul(&mut data, q.as_slice(), qd.as_slice(), qdd.as_slice(), u.as_slice())
            .clone();
        assert_relative_eq!(got, want.clone(), epsilon = 1e-12 * (1.0 + want.amax()));
        // Block (j, i) is zero for j > i: a body loads only the joints between it and the root.
        for i in 0..n {
            for j in i + 1..n {
                prop_assert_eq!(y.view((j, 10 * i), (1, 10)).amax(), 0.0);
            }
        }

        // g = ∂U/∂q by central differences.
        let h = 1e-6;
        for k in 0..n {
            let mut e = DVector::zeros(n);
            e[k] = h;
            let du = (potential(&chain, &mut data, &(&q + &e)) - potential(&chain, &mut data, &(&q - &e))) / (2.0 * h);
            assert_relative_eq!(du, g[k], epsilon = 1e-6 * (1.0 + g.amax()));
        }

        // J q̇ = (ṗ, ω) and J̇ q̇ = d/dt (J q̇) along q(t) = q + t q̇ (q̈ = 0).
        let j = chain.jacobian(&mut data, q.as_slice()).clone();
        let twist = &j * &qd;
        let [linear, angular] = tip_twist_by_differences(&chain, &q, &qd);
        assert_relative_eq!(twist.fixed_rows::<3>(0).into_owned(), linear, epsilon = 1e-6 * (1.0 + twist.amax()));
        assert_relative_eq!(twist.fixed_rows::<3>(3).into_owned(), angular, epsilon = 1e-6 * (1.0 + twist.amax()));
        let jdqd = *chain.jdot_qdot(&mut data, q.as_slice(), qd.as_slice());
        let plus = chain.jacobian(&mut data, (&q + &qd * h).as_slice()) * &qd;
        let minus = chain.jacobian(&mut data, (&q - &qd * h).as_slice()) * &qd;
        let by_differences = (plus - minus) / (2.0 * h);
        assert_relative_eq!(
            jdqd,
            by_differences,
            epsilon = 1e-5 * (1.0 + jdqd.amax())
        );
    }

    /// `B(v, a) π = I a + v ×* I v` for any body and motion.
    #[test]
    fn the_chain_body_regressor_is_the_newton_euler_force(seed in any::<u64>()) {
        let mut rng = Rng(seed);
        let inertia = random_inertia(&mut rng);
        let v = Motion { linear: rng.vec3(2.0), angular: rng.vec3(2.0) };
        let a = Motion { linear: rng.vec3(5.0), angular: rng.vec3(5.0) };
        let f = inertia.mul_motion(&a).add(&v.cross_force(&inertia.mul_motion(&v)));
        let by_regressor = body_regressor(&v, &a) * nalgebra::SVector::<f64, 10>::from(inertia.parameters());
        assert_relative_eq!(by_regressor.fixed_rows::<3>(0).into_owned(), f.linear, epsilon = 1e-12);
        assert_relative_eq!(by_regressor.fixed_rows::<3>(3).into_owned(), f.angular, epsilon = 1e-12);
    }
}

#[test]
fn a_chain_refuses_what_is_not_a_rigid_body_chain() {
    let good = || Joint {
        name: "j".into(),
        link: "l".into(),
        kind: JointKind::Revolute,
        axis: Vector3::z(),
        placement: Pose::IDENTITY,
        limits: Limits {
            lower: -1.0,
            upper: 1.0,
            velocity: 2.0,
            effort: 10.0,
        },
        inertia: Inertia::new(1.0, Vector3::zeros(), Matrix3::identity()),
    };
    let tip = Pose::IDENTITY;
    assert_eq!(Chain::new(vec![], tip), Err(ChainError::NoJoints));
    let bad = |change: fn(&mut Joint)| {
        let mut j = good();
        change(&mut j);
        Chain::new(vec![j], tip).unwrap_err()
    };
    let named = "j".to_string();
    assert_eq!(
        bad(|j| j.axis = Vector3::zeros()),
        ChainError::BadAxis {
            joint: named.clone()
        }
    );
    assert_eq!(
        bad(|j| j.placement.rotation[(0, 0)] = 2.0),
        ChainError::BadPlacement {
            joint: named.clone()
        }
    );
    assert_eq!(
        bad(|j| j.inertia = Inertia::new(-1.0, Vector3::zeros(), Matrix3::zeros())),
        ChainError::BadInertia {
            joint: named.clone()
        }
    );
    assert_eq!(
        bad(|j| j.limits.lower = 2.0),
        ChainError::BadLimits {
            joint: named.clone()
        }
    );
    assert_eq!(
        bad(|j| j.limits.velocity = f64::NAN),
        ChainError::BadLimits { joint: named }
    );
    assert_eq!(
        Chain::with_gravity(vec![good()], tip, f64::NAN),
        Err(ChainError::BadGravity)
    );
    // No position limits (a URDF `continuous` joint) is a chain; the axis comes out unit.
    let mut j = good();
    j.limits = Limits::NONE;
    j.axis = Vector3::new(0.0, 0.0, 3.0);
    let chain = Chain::new(vec![j], tip).unwrap();
    assert_eq!(chain.joints()[0].axis, Vector3::z());
}

#[test]
#[should_panic(expected = "a joint vector of 3 entries for 2 joints")]
fn a_chain_joint_vector_of_the_wrong_length_is_a_programming_error() {
    let chain = planar(&ArmModel::PAPER);
    let mut data = ChainData::new(&chain);
    chain.forward_kinematics(&mut data, &[0.0; 3]);
}

#[test]
fn the_chain_per_tick_algorithms_allocate_nothing() {
    let mut rng = Rng(7);
    let chain = random_chain(&mut rng, 7);
    let mut data = ChainData::new(&chain);
    let (q, qd, qdd) = (rng.vector(7, 2.0), rng.vector(7, 2.0), rng.vector(7, 4.0));
    let (q, qd, qdd) = (q.as_slice(), qd.as_slice(), qdd.as_slice());
    let pi = chain.parameters();
    let counted = allocation_counter::measure(|| {
        chain.forward_kinematics(&mut data, q);
        chain.jacobian(&mut data, q);
        chain.jdot_qdot(&mut data, q, qd);
        chain.rnea(&mut data, q, qd, qdd);
        chain.nonlinear_effects(&mut data, q, qd);
        chain.gravity_torques(&mut data, q);
        chain.crba(&mut data, q);
        chain.regressor(&mut data, q, qd, qdd);
        chain.regressor_split(&mut data, q, qd, qdd, qd);
        chain.jdot_times(&mut data, q, qd, qdd);
        chain.rnea_with(&mut data, &pi, q, qd, qdd);
        chain.nonlinear_effects_with(&mut data, &pi, q, qd);
        chain.gravity_torques_with(&mut data, &pi, q);
        chain.crba_with(&mut data, &pi, q);
    });
    assert_eq!(counted.count_total, 0, "{counted:?}");
}

/// `∂M/∂q_k` by central differences, for each `k`.
fn mass_derivatives(chain: &Chain, q: &DVector<f64>) -> Vec<nalgebra::DMatrix<f64>> {
    let (n, h) = (chain.dof(), 1e-6);
    let mut data = ChainData::new(chain);
    (0..n)
        .map(|k| {
            let mut plus = q.clone();
            plus[k] += h;
            let mut minus = q.clone();
            minus[k] -= h;
            let mp = chain.crba(&mut data, plus.as_slice()).clone();
            let mm = chain.crba(&mut data, minus.as_slice()).clone();
            (mp - mm) / (2.0 * h)
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// The split regressor is the Christoffel factorisation: `Y(q, q̇, q̇_r, q̈_r) π − M q̈_r − g`
    /// equals `Σ Γ_ijk q̇_k q̇_r,j` with `Γ` from finite differences of `M`, so `Ṁ − 2C` is
    /// skew-symmetric; `q̇_r = q̇` is the plain regressor; and `J̇ u` matches differences of `J`.
    #[test]
    fn the_split_regressor_is_christoffel_and_jdot_times_differentiates_j(
        seed in any::<u64>(), n in 1usize..8,
    ) {
        let mut rng = Rng(seed);
        let chain = random_chain(&mut rng, n);
        let mut data = ChainData::new(&chain);
        let pi = DVector::from_vec(chain.parameters());
        let (q, qd) = (rng.vector(n, 2.0), rng.vector(n, 2.0));
        let (qdr, qddr) = (rng.vector(n, 2.0), rng.vector(n, 4.0));
        let tau = chain.regressor_split(&mut data, q.as_slice(), qd.as_slice(), qdr.as_slice(), qddr.as_slice()) * &pi;
        let m = chain.crba(&mut data, q.as_slice()).clone();
        let g = chain.gravity_torques(&mut data, q.as_slice()).clone();
        let c_qdr = &tau - &m * &qddr - &g;
        let d = mass_derivatives(&chain, &q);
        let mdot = |x: &DVector<f64>| d.iter().zip(x.iter()).fold(nalgebra::DMatrix::zeros(n, n), |acc, (dk, xk)| acc + dk * *xk);
        let third = DVector::from_fn(n, |i, _| qdr.dot(&(&d[i] * &qd)));
        let christoffel = (mdot(&qd) * &qdr + mdot(&qdr) * &qd - third) * 0.5;
        let scale = 1.0 + christoffel.amax();
        prop_assert!((&c_qdr - &christoffel).amax() < 1e-6 * scale, "{c_qdr} vs {christoffel}");

        let same = chain.regressor_split(&mut data, q.as_slice(), qd.as_slice(), qd.as_slice(), qddr.as_slice()).clone();
        let plain = chain.regressor(&mut data, q.as_slice(), qd.as_slice(), qddr.as_slice()).clone();
        prop_assert!((same - plain).amax() < 1e-10);

        let crba = chain.crba_with(&mut data, &chain.parameters(), q.as_slice()).clone();
        prop_assert_eq!(crba, m);
        let rnea = chain.rnea_with(&mut data, &chain.parameters(), q.as_slice(), qd.as_slice(), qddr.as_slice()).clone();
        let own = chain.rnea(&mut data, q.as_slice(), qd.as_slice(), qddr.as_slice()).clone();
        prop_assert_eq!(rnea, own);

        let h = 1e-6;
        let jp = chain.jacobian(&mut data, (&q + &qd * h).as_slice()).clone();
        let jm = chain.jacobian(&mut data, (&q - &qd * h).as_slice()).clone();
        let by_differences = (jp - jm) / (2.0 * h) * &qdr;
        let jdu = chain.jdot_times(&mut data, q.as_slice(), qd.as_slice(), qdr.as_slice());
        prop_assert!((DVector::from_column_slice(jdu.as_slice()) - by_differences).amax() < 1e-6 * (1.0 + jdu.amax()));
        let jdqd = *chain.jdot_qdot(&mut data, q.as_slice(), qd.as_slice());
        let jdu_qd = chain.jdot_times(&mut data, q.as_slice(), qd.as_slice(), qd.as_slice());
        prop_assert!((jdqd - jdu_qd).amax() < 1e-12 * (1.0 + jdqd.amax()));
    }
}
