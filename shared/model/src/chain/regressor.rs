//! The joint-torque regressor `Y(q, q̇, q̈)` (n × 10 n): RNEA's torques are linear in each body's
//! ten inertial parameters, `τ = Y π` (docs/model.md §8.4; Atkeson, An and Hollerbach 1986, in
//! spatial form as Pinocchio's `computeJointTorqueRegressor`).
//!
//! Body `i`'s spatial force `f_i = I_i a_i + v_i ×* I_i v_i` is `B(v_i, a_i) π_i` with a 6 × 10
//! `B`; joint `j ≤ i` carries its share `S_jᵀ ʲX*_i f_i`, so block `(j, i)` of `Y` is
//! `S_jᵀ ʲX*_i B(v_i, a_i) = (ⁱX_j S_j)ᵀ B(v_i, a_i)` and the blocks with `j > i` are zero.

use nalgebra::{DMatrix, Matrix3x6, SMatrix, Vector3};

use super::data::ChainData;
use super::model::Chain;
use super::spatial::{Motion, skew};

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
}
