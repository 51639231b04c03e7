//! Kinematics of a `Chain`: the joint frames and the tip in the root frame, the tip's Jacobian
//! and its velocity-product acceleration `J̇ q̇` (docs/model.md §8.2), and `J̇ u` for any joint
//! velocity `u` (a reference velocity, docs/model.md §9.5).
//!
//! The Jacobian is Pinocchio's `LOCAL_WORLD_ALIGNED` one at the tip frame, rows `(linear,
//! angular)`: `J q̇ = (ṗ_tip, ω_tip)` in root-frame axes.

use nalgebra::{Matrix6xX, Vector3, Vector6};

use super::data::ChainData;
use super::model::{Chain, JointKind, joint_pose};
use super::spatial::{Motion, Pose};

impl Chain {
    /// `ⁱ⁻¹M_i(q)` of every joint into `data`: the one pass every algorithm starts with.
    /// Kept from the last call at the same `q` (`ChainData::posed_at`).
    pub(crate) fn local_poses(&self, data: &mut ChainData, q: &[f64]) {
        if data.posed_at.same(q) {
            return;
        }
        let joints = self.joints().iter().zip(self.axes());
        for (((joint, &axis), local), &qi) in joints.zip(&mut data.local).zip(q) {
            *local = joint_pose(&joint.placement, joint.kind, axis, qi);
        }
        data.posed_at.local = true;
    }

    /// Forward kinematics: `⁰M_i = ⁰M_{i−1} ⁱ⁻¹M_i(q_i)` for every joint frame and
    /// `⁰M_tip = ⁰M_n ⁿM_tip`. Returns the tip; `data.joint_poses()` has the joint frames.
    pub fn forward_kinematics<'d>(&self, data: &'d mut ChainData, q: &[f64]) -> &'d Pose {
        super::check(self, data, &[q]);
        self.local_poses(data, q);
        if data.posed_at.world {
            return &data.tip;
        }
        let mut parent = Pose::IDENTITY;
        for (local, world) in data.local.iter().zip(&mut data.world) {
            parent = parent.compose(local);
            *world = parent;
        }
        data.tip = parent.compose(self.tip());
        data.posed_at.world = true;
        &data.tip
    }

    /// The tip Jacobian (6 × n, `LOCAL_WORLD_ALIGNED`, rows `(linear, angular)`), after forward
    /// kinematics. With `z_j = ⁰R_j a_j` the joint axis and `p_j` its frame's origin in the root
    /// frame, column `j` is `(z_j × (p_tip − p_j), z_j)` for a revolute joint and `(z_j, 0)` for
    /// a prismatic one (Siciliano et al., "Robotics", eq. 3.30).
    pub fn jacobian<'d>(&self, data: &'d mut ChainData, q: &[f64]) -> &'d Matrix6xX<f64> {
        self.forward_kinematics(data, q);
        let tip = data.tip.translation;
        for (j, (joint, frame)) in self.joints().iter().zip(&data.world).enumerate() {
            let z = frame.rotation * joint.axis;
            let (linear, angular) = match joint.kind {
                JointKind::Revolute => (z.cross(&(tip - frame.translation)), z),
                JointKind::Prismatic => (z, Vector3::zeros()),
            };
            let mut column = data.jacobian.column_mut(j);
            column.fixed_rows_mut::<3>(0).copy_from(&linear);
            column.fixed_rows_mut::<3>(3).copy_from(&angular);
        }
        &data.jacobian
    }

    /// `J̇ q̇`: the tip's classical acceleration `(p̈_tip, ω̇_tip)` in root-frame axes when
    /// `q̈ = 0`, so that `(p̈, ω̇) = J q̈ + J̇ q̇`. From the velocity recursion
    /// `v_i = ⁱX_{i−1} v_{i−1} + S_i q̇_i`, `a_i = ⁱX_{i−1} a_{i−1} + v_i × S_i q̇_i`
    /// (Featherstone eq. 5.7, without gravity), carried to the tip, whose spatial acceleration
    /// becomes classical by `p̈ = a + ω × v`.
    pub fn jdot_qdot<'d>(
        &self,
        data: &'d mut ChainData,
        q: &[f64],
        qd: &[f64],
    ) -> &'d Vector6<f64> {
        super::check(self, data, &[qd]);
        self.forward_kinematics(data, q);
        let (mut v, mut a) = (Motion::ZERO, Motion::ZERO);
        for ((joint, local), &qdi) in self.joints().iter().zip(&data.local).zip(qd) {
            let vj = joint.subspace().scaled(qdi);
            v = local.inv_act_motion(&v).add(&vj);
            a = local.inv_act_motion(&a).add(&v.cross_motion(&vj));
        }
        let (v, a) = (self.tip().inv_act_motion(&v), self.tip().inv_act_motion(&a));
        let r = &data.tip.rotation;
        let linear = r * (a.linear + v.angular.cross(&v.linear));
        let angular = r * a.angular;
        data.jdot_qdot.fixed_rows_mut::<3>(0).copy_from(&linear);
        data.jdot_qdot.fixed_rows_mut::<3>(3).copy_from(&angular);
        &data.jdot_qdot
    }

    /// `J̇(q, q̇) u`: the time derivative of the tip Jacobian along the motion `q̇`, applied to
    /// the joint velocity `u` (`u = q̇` gives `jdot_qdot`). With `w_i` the body velocities that
    /// `u` would give, their coordinates in the moving body frames change as
    /// `ẇ_i = ⁱX_{i−1} ẇ_{i−1} + w_i × S_i q̇_i` (from `d/dt ⁱX_{i−1} = −(S_i q̇_i)× ⁱX_{i−1}`),
    /// and `J u = (R w_lin, R w_ang)` at the tip, whose axes turn at the tip's angular velocity
    /// `ω`, gives `J̇ u = (R (ẇ_lin + ω × w_lin), R (ẇ_ang + ω × w_ang))`.
    pub fn jdot_times(
        &self,
        data: &mut ChainData,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
    ) -> Vector6<f64> {
        super::check(self, data, &[qd, u]);
        self.forward_kinematics(data, q);
        let (mut v, mut w, mut wd) = (Motion::ZERO, Motion::ZERO, Motion::ZERO);
        for (((joint, local), &qdi), &ui) in self.joints().iter().zip(&data.local).zip(qd).zip(u) {
            let s = joint.subspace();
            let vj = s.scaled(qdi);
            v = local.inv_act_motion(&v).add(&vj);
            w = local.inv_act_motion(&w).add(&s.scaled(ui));
            wd = local.inv_act_motion(&wd).add(&w.cross_motion(&vj));
        }
        let tip = self.tip();
        let (v, w, wd) = (
            tip.inv_act_motion(&v),
            tip.inv_act_motion(&w),
            tip.inv_act_motion(&wd),
        );
        let r = &data.tip.rotation;
        let linear = r * (wd.linear + v.angular.cross(&w.linear));
        let angular = r * (wd.angular + v.angular.cross(&w.angular));
        let mut out = Vector6::zeros();
        out.fixed_rows_mut::<3>(0).copy_from(&linear);
        out.fixed_rows_mut::<3>(3).copy_from(&angular);
        out
    }
}
