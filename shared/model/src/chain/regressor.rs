//! The joint-torque regressor `Y(q, q̇, q̈)` (n × 10 n): RNEA's torques are linear in each body's
//! ten inertial parameters, `τ = Y π` (docs/model.md §8.4; Atkeson, An and Hollerbach 1986, in
//! spatial form as Pinocchio's `computeJointTorqueRegressor`).
//!
//! Body `i`'s spatial force `f_i = I_i a_i + v_i ×* I_i v_i` is `B(v_i, a_i) π_i` with a 6 × 10
//! `B`; joint `j ≤ i` carries its share `S_jᵀ ʲX*_i f_i`, so block `(j, i)` of `Y` is
//! `S_jᵀ ʲX*_i B(v_i, a_i) = (ⁱX_j S_j)ᵀ B(v_i, a_i)` and the blocks with `j > i` are zero.
//!
//! `regressor_split` is the same with the velocity taken apart, `Y(q, q̇, q̇_r, q̈_r) π =
//! M q̈_r + C(q, q̇) q̇_r + g` with the Christoffel factorisation `C` (`Ṁ − 2C` skew-symmetric),
//! which a Slotine–Li controller needs (docs/model.md §9.5).

use nalgebra::{DMatrix, DVector, Matrix3x6, Matrix6, SMatrix, Vector3};

use super::data::ChainData;
use super::model::{Chain, JointKind};
use super::spatial::{Motion, Pose, skew};

/// A body's 6 × 10 regressor: rows `(force; moment)`, columns Pinocchio's parameters.
pub type BodyRegressor = SMatrix<f64, 6, 10>;

/// `L(x)`, the 3 × 6 matrix with `I x = L(x) [Ixx, Ixy, Iyy, Ixz, Iyz, Izz]ᵀ` for a symmetric
/// `I`.
fn inertia_action(x: &Vector3<f64>) -> Matrix3x6<f64> {
    Matrix3x6::new(
        x.x, x.y, 0.0, x.z, 0.0, 0.0, //
        0.0, x.x, x.y, 0.0, x.z, 0.0, //
        0.0, 0.0, 0.0, x.x, x.y, x.z,
    )
}

/// `B(v, a)` with `B π = I a + v ×* I v` for the body's inertia `I` of parameters `π`, in the
/// body frame. With `v = (v, ω)`, `a = (a, α)`, `ā = a + ω × v` and `π = (m, h, ι)`:
///
/// ```text
/// force  = m ā + ([α]× + [ω]×²) h
/// moment = −[ā]× h + (L(α) + [ω]× L(ω)) ι
/// ```
///
/// from `I a = (m a − h × α, I_o α + h × a)` and `v ×* (p, L) = (ω × p, ω × L + v × p)`.
pub fn body_regressor(v: &Motion, a: &Motion) -> BodyRegressor {
    let (w, alpha) = (&v.angular, &a.angular);
    let a_bar = a.linear + w.cross(&v.linear);
    let sw = skew(w);
    let mut b = BodyRegressor::zeros();
    b.fixed_view_mut::<3, 1>(0, 0).copy_from(&a_bar);
    b.fixed_view_mut::<3, 3>(0, 1)
        .copy_from(&(skew(alpha) + sw * sw));
    b.fixed_view_mut::<3, 3>(3, 1).copy_from(&(-skew(&a_bar)));
    b.fixed_view_mut::<3, 6>(3, 4)
        .copy_from(&(inertia_action(alpha) + sw * inertia_action(w)));
    b
}

/// `A(x)` with `A(x) π = I x = (m x_lin − h × x_ang, I_o x_ang + h × x_lin)` for the body's
/// inertia `I` of parameters `π`.
fn inertia_regressor(x: &Motion) -> BodyRegressor {
    let mut a = BodyRegressor::zeros();
    a.fixed_view_mut::<3, 1>(0, 0).copy_from(&x.linear);
    a.fixed_view_mut::<3, 3>(0, 1).copy_from(&skew(&x.angular));
    a.fixed_view_mut::<3, 3>(3, 1)
        .copy_from(&(-skew(&x.linear)));
    a.fixed_view_mut::<3, 6>(3, 4)
        .copy_from(&inertia_action(&x.angular));
    a
}

/// The 6 × 6 matrix of `f ↦ u ×* f = (ω × f, ω × n + v × f)`.
fn force_cross(u: &Motion) -> Matrix6<f64> {
    let (sv, sw) = (skew(&u.linear), skew(&u.angular));
    let mut x = Matrix6::zeros();
    x.fixed_view_mut::<3, 3>(0, 0).copy_from(&sw);
    x.fixed_view_mut::<3, 3>(3, 0).copy_from(&sv);
    x.fixed_view_mut::<3, 3>(3, 3).copy_from(&sw);
    x
}

/// The body regressor of the split velocities: `B π = I a + ½ (v ×* I w + I (v × w) + w ×* I v)`
/// for the body's actual velocity `v`, reference velocity `w` and reference acceleration `a`.
///
/// The bracket is `B(v) w` with `B(v) = ½ (v×* I + I v× + (I v)×̄*)`, `(I v)×̄* w = w ×* I v`:
/// `B(v) v = v ×* I v` (so `w = v` is `body_regressor`), and `B(v)` is skew-symmetric
/// (`(v×* I)ᵀ = −I v×` and `(f×̄*)ᵀ = −f×̄*`), which makes the chain's `Ṁ − 2C` skew.
pub fn body_regressor_split(v: &Motion, w: &Motion, a: &Motion) -> BodyRegressor {
    let half = 0.5;
    inertia_regressor(a)
        + (force_cross(v) * inertia_regressor(w)
            + inertia_regressor(&v.cross_motion(w))
            + force_cross(w) * inertia_regressor(v))
            * half
}

/// `ᵖX*_c B`, column by column: `(R f, R n + p × R f)`.
fn force_to_parent(pose: &Pose, b: &BodyRegressor) -> BodyRegressor {
    let force = pose.rotation * b.fixed_view::<3, 10>(0, 0);
    let moment = pose.rotation * b.fixed_view::<3, 10>(3, 0) + skew(&pose.translation) * force;
    let mut out = BodyRegressor::zeros();
    out.fixed_view_mut::<3, 10>(0, 0).copy_from(&force);
    out.fixed_view_mut::<3, 10>(3, 0).copy_from(&moment);
    out
}

impl Chain {
    /// `Y(q, q̇, q̈)`, n × 10 n, with `Y π = τ` (RNEA's torques, gravity included) for the
    /// parameters `π` of `parameters()`; column block `i` is body `i`'s, in its joint frame.
    pub fn regressor<'d>(
        &self,
        data: &'d mut ChainData,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
    ) -> &'d DMatrix<f64> {
        super::check(self, data, &[q, qd, qdd]);
        self.local_poses(data, q);
        self.motions(data, Some(qd), Some(qdd));
        data.regressor.fill(0.0);
        for (i, joint) in self.joints().iter().enumerate() {
            // `ⁱX_j S_j` for every j ≤ i: the ancestors' subspaces carried up into frame i, one
            // motion transform each, rather than B's ten columns carried down as forces.
            let to_child = &data.local[i];
            for s in &mut data.subspaces[..i] {
                *s = to_child.inv_act_motion(s);
            }
            data.subspaces[i] = joint.subspace();
            let b = body_regressor(&data.velocity[i], &data.acceleration[i]);
            let (force, moment) = (b.fixed_view::<3, 10>(0, 0), b.fixed_view::<3, 10>(3, 0));
            for (j, s) in data.subspaces[..=i].iter().enumerate() {
                // `S_jᵀ ʲX*_i B = (ⁱX_j S_j)ᵀ B`, as `ʲX*_i = (ⁱX_j)ᵀ` (power is the same in
                // every frame).
                let share = s.linear.transpose() * force + s.angular.transpose() * moment;
                data.regressor
                    .fixed_view_mut::<1, 10>(j, 10 * i)
                    .copy_from(&share);
            }
        }
        &data.regressor
    }

    /// `Yᵀ(q, q̇, q̈) u` (10 n) for a joint vector `u`, into `regressor_transpose_product()`,
    /// without forming `Y`: an adaptive law's update needs only this product, and forming `Y`
    /// costs a transform per block below the diagonal (O(n²)) where this is O(n).
    ///
    /// Column block `i` of `Yᵀ u` is `Σ_{j≤i} u_j B_iᵀ ⁱX_j S_j = B_iᵀ w_i` with
    /// `w_i = ⁱX_{i−1} w_{i−1} + S_i u_i`: the velocity the bodies would have at joint velocities
    /// `u`, so one more motion in RNEA's forward pass (docs/model.md §8.4).
    pub fn regressor_transpose_mul<'d>(
        &self,
        data: &'d mut ChainData,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
        u: &[f64],
    ) -> &'d DVector<f64> {
        super::check(self, data, &[q, qd, qdd, u]);
        self.local_poses(data, q);
        self.motions(data, Some(qd), Some(qdd));
        let mut w = Motion::ZERO;
        for (i, joint) in self.joints().iter().enumerate() {
            w = data.local[i]
                .inv_act_motion(&w)
                .add(&joint.subspace().scaled(u[i]));
            let b = body_regressor(&data.velocity[i], &data.acceleration[i]);
            // The power of B's columns against w, as `S_jᵀ f` pairs a subspace with a force.
            let share = w.linear.transpose() * b.fixed_view::<3, 10>(0, 0)
                + w.angular.transpose() * b.fixed_view::<3, 10>(3, 0);
            data.regressor_product
                .fixed_rows_mut::<10>(10 * i)
                .copy_from(&share.transpose());
        }
        &data.regressor_product
    }

    /// `Y(q, q̇, q̇_r, q̈_r)`, n × 10 n, into `regressor()`: `Y π = M(q) q̈_r + C(q, q̇) q̇_r + g(q)`
    /// with the factorisation `C` of `body_regressor_split`, for which `Ṁ − 2C` is
    /// skew-symmetric and `C(q, q̇) q̇` is RNEA's. `q̇_r = q̇` gives `regressor`. Forward pass:
    /// `v_i` from `q̇`, `w_i = ⁱX_{i−1} w_{i−1} + S_i q̇_{r,i}` and
    /// `a_i = ⁱX_{i−1} a_{i−1} + S_i q̈_{r,i} + w_i × S_i q̇_i` (that is `J_i q̈_r + J̇_i q̇_r`, body
    /// Jacobians in body coordinates; gravity as the root's acceleration).
    pub fn regressor_split<'d>(
        &self,
        data: &'d mut ChainData,
        q: &[f64],
        qd: &[f64],
        qd_r: &[f64],
        qdd_r: &[f64],
    ) -> &'d DMatrix<f64> {
        super::check(self, data, &[q, qd, qd_r, qdd_r]);
        self.local_poses(data, q);
        let (mut v, mut w, mut a) = (Motion::ZERO, Motion::ZERO, self.root_acceleration());
        for (i, joint) in self.joints().iter().enumerate() {
            let local = &data.local[i];
            let s = joint.subspace();
            let vj = s.scaled(qd[i]);
            v = local.inv_act_motion(&v).add(&vj);
            w = local.inv_act_motion(&w).add(&s.scaled(qd_r[i]));
            a = local
                .inv_act_motion(&a)
                .add(&s.scaled(qdd_r[i]))
                .add(&w.cross_motion(&vj));
            data.velocity[i] = v;
            data.reference_velocity[i] = w;
            data.acceleration[i] = a;
        }
        let joints = self.joints();
        data.regressor.fill(0.0);
        for i in 0..joints.len() {
            let mut b = body_regressor_split(
                &data.velocity[i],
                &data.reference_velocity[i],
                &data.acceleration[i],
            );
            self.carry_down(data, i, &mut b);
        }
        &data.regressor
    }

    /// Body `i`'s regressor `b` carried to each joint `j ≤ i`: block `(j, i)` of `Y` is
    /// `S_jᵀ ʲX*_i b`.
    fn carry_down(&self, data: &mut ChainData, i: usize, b: &mut BodyRegressor) {
        let joints = self.joints();
        for j in (0..=i).rev() {
            // S_jᵀ picks the moment (revolute) or the force (prismatic) along the axis.
            let rows = match joints[j].kind {
                JointKind::Revolute => b.fixed_view::<3, 10>(3, 0),
                JointKind::Prismatic => b.fixed_view::<3, 10>(0, 0),
            };
            let share = joints[j].axis.transpose() * rows;
            data.regressor
                .fixed_view_mut::<1, 10>(j, 10 * i)
                .copy_from(&share);
            if j > 0 {
                *b = force_to_parent(&data.local[j], b);
            }
        }
    }
}
