//! What a task is (docs/model.md §9.1): which `m` of the tip's six coordinates a bilateral
//! controller couples, the tip's full motion that both sides exchange, and the task errors
//! `Δx`, `Δv` between the local and the remote tip.
//!
//! The task's coordinates are always the first `m` rows of the tip's `LOCAL_WORLD_ALIGNED`
//! Jacobian (rows `(ṗ, ω)`): x–y translation (m = 2), translation (m = 3), translation and
//! orientation (m = 6). So a task vector is the first `m` entries of a 6-vector.

use nalgebra::{DVector, DVectorView, Matrix3, Rotation3, UnitQuaternion, Vector3, Vector6};

use crate::chain::{Chain, ChainData, Pose};

/// Which of the tip's coordinates the task couples.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskKind {
    /// m = 2: the tip's x–y translation in the root frame (the planar arm of docs/model.md §1).
    Planar,
    /// m = 3: the tip's translation; orientation is left to the posture task.
    Translation,
    /// m = 6: translation and orientation.
    Pose,
}

impl TaskKind {
    /// `m`, the number of task coordinates.
    pub const fn dim(self) -> usize {
        match self {
            TaskKind::Planar => 2,
            TaskKind::Translation => 3,
            TaskKind::Pose => 6,
        }
    }

    /// `Δx = x_local − x_remote` and `Δv = v_local − v_remote` into the first `m` entries of `dx`
    /// and `dv` (each of length `m`). Translation errors are differences of positions; the
    /// orientation error of a `Pose` task is `rotation_error`.
    pub fn errors(
        self,
        local: &TaskMotion,
        remote: &TaskMotion,
        dx: &mut DVector<f64>,
        dv: &mut DVector<f64>,
    ) {
        let m = self.dim();
        assert!(dx.len() == m && dv.len() == m, "task vectors of length {m}");
        let dp = local.pose.translation - remote.pose.translation;
        for i in 0..m.min(3) {
            dx[i] = dp[i];
        }
        if m == 6 {
            let e = rotation_error(&local.pose.rotation, &remote.pose.rotation);
            dx.fixed_rows_mut::<3>(3).copy_from(&e);
        }
        for i in 0..m {
            dv[i] = local.velocity[i] - remote.velocity[i];
        }
    }
}

/// The orientation error `e_o = log(R_local R_remoteᵀ)^∨`, rad, in root-frame axes: the rotation
/// vector that turns the remote tip's orientation into the local one's, so that it is "local
/// minus remote" like the translation error and lives in the axes of the Jacobian's angular rows.
/// It equals `−R_local log(R_localᵀ R_remote)^∨`. Computed through the unit quaternion
/// `(w, u)` of `R_local R_remoteᵀ` (taken with `w ≥ 0`) as `θ u/|u|` with
/// `θ = 2 atan2(|u|, w)`: accurate at small angles and at π, where the matrix logarithm's
/// `acos` and skew part are not.
///
/// Its rate is `ω_local − ω_remote` only to first order in `|e_o|` (docs/model.md §9.7).
pub fn rotation_error(local: &Matrix3<f64>, remote: &Matrix3<f64>) -> Vector3<f64> {
    let relative = Rotation3::from_matrix_unchecked(local * remote.transpose());
    let q = UnitQuaternion::from_rotation_matrix(&relative);
    let (mut w, mut u) = (q.w, q.imag());
    if w < 0.0 {
        (w, u) = (-w, -u);
    }
    let s = u.norm();
    if s < 1e-300 {
        return Vector3::zeros();
    }
    // θ / s → 2 as s → 0, so small errors are 2 u to round-off.
    u * (2.0 * s.atan2(w) / s)
}

/// One side's tip: its full pose, its velocity `(ṗ, ω)` and its acceleration `(p̈, ω̇)`, root-frame
/// axes (the Jacobian's rows). Both sides exchange all of it, whatever their task, so that a
/// `Pose` task can form the orientation error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskMotion {
    /// `⁰M_tip`.
    pub pose: Pose,
    /// `J q̇ = (ṗ, ω)`, m/s and rad/s.
    pub velocity: Vector6<f64>,
    /// `J q̈ + J̇ q̇ = (p̈, ω̇)`, m/s² and rad/s².
    pub acceleration: Vector6<f64>,
}

impl TaskMotion {
    /// A tip at `pose`, at rest.
    pub fn at_rest(pose: Pose) -> TaskMotion {
        TaskMotion {
            pose,
            velocity: Vector6::zeros(),
            acceleration: Vector6::zeros(),
        }
    }

    /// The tip of `chain` at `q`, `q̇`, `q̈`: `x` by forward kinematics, `v = J q̇`,
    /// `a = J q̈ + J̇ q̇` (`jdot_qdot` is the classical acceleration at `q̈ = 0`, so `a` is the tip
    /// origin's `p̈` and the tip's `ω̇`; its first rows are `a = J_m q̈ + (J̇ q̇)_m` for every task).
    pub fn of_chain(
        chain: &Chain,
        data: &mut ChainData,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
    ) -> TaskMotion {
        let n = chain.dof();
        let bias = *chain.jdot_qdot(data, q, qd);
        let pose = *data.tip();
        let j = chain.jacobian(data, q);
        let (qd, qdd) = (
            DVectorView::from_slice(qd, n),
            DVectorView::from_slice(qdd, n),
        );
        TaskMotion {
            pose,
            velocity: j * qd,
            acceleration: j * qdd + bias,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chain::spatial::axis_rotation;

    #[test]
    fn the_rotation_error_is_the_rotation_vector_from_remote_to_local() {
        let remote = axis_rotation(&Vector3::new(0.3, -0.5, 0.8).normalize(), 1.1);
        for (axis, angle) in [
            (Vector3::new(1.0, 2.0, -0.5), 0.7),
            (Vector3::new(0.0, 0.0, 1.0), 1e-9),
            (Vector3::new(-1.0, 0.2, 0.4), std::f64::consts::PI - 1e-7),
        ] {
            let a = axis.normalize();
            let local = axis_rotation(&a, angle) * remote;
            let e = rotation_error(&local, &remote);
            assert!(
                (e - a * angle).norm() < 1e-12 * (1.0 + angle),
                "{e} vs {}",
                a * angle
            );
            // The brief's form: −R_local log(R_localᵀ R_remote).
            let back = rotation_error(&(local.transpose() * remote), &Matrix3::identity());
            assert!((-(local * back) - e).norm() < 1e-9);
        }
        assert_eq!(rotation_error(&remote, &remote), Vector3::zeros());
    }

    #[test]
    fn a_task_couples_the_first_m_coordinates() {
        let mut local = TaskMotion::at_rest(Pose::from_xyz_rpy([0.1, 0.2, 0.3], [0.0, 0.0, 0.2]));
        let remote = TaskMotion::at_rest(Pose::from_xyz_rpy([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]));
        local.velocity = Vector6::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0);
        for kind in [TaskKind::Planar, TaskKind::Translation, TaskKind::Pose] {
            let m = kind.dim();
            let (mut dx, mut dv) = (DVector::zeros(m), DVector::zeros(m));
            kind.errors(&local, &remote, &mut dx, &mut dv);
            assert_eq!(dv.as_slice(), &local.velocity.as_slice()[..m]);
            assert!((dx[0] - 0.1).abs() < 1e-15 && (dx[1] - 0.2).abs() < 1e-15);
            if m == 6 {
                assert!((dx[5] - 0.2).abs() < 1e-12 && dx[3].abs() < 1e-12);
            }
        }
    }
}
