//! The workspace of one chain's algorithms (Pinocchio's `Data`): every buffer sized once from the
//! `Chain`, so that kinematics, dynamics and the regressor allocate nothing per call.
//!
//! The algorithms write their results here; the accessors read the latest.

use nalgebra::{DMatrix, DVector, Matrix6xX, Vector6};

use super::model::Chain;
use super::spatial::{Force, Inertia, Motion, Pose};

/// Buffers and results for one `Chain` (sized for its `dof()`).
#[derive(Debug, Clone)]
pub struct ChainData {
    /// `ⁱ⁻¹M_i(q)`: each joint frame in its parent's.
    pub(crate) local: Vec<Pose>,
    /// The `q` that `local` and `world`/`tip` were computed at, once they were: every algorithm
    /// starts from the joint poses, and a tick asks for several at the same `q` (a controller's
    /// inertia, Jacobian, bias and regressor), so the sines and cosines are taken once for it.
    pub(crate) posed_at: PosedAt,
    /// `⁰M_i(q)`: each joint frame in the root frame.
    pub(crate) world: Vec<Pose>,
    /// `⁰M_tip(q)`.
    pub(crate) tip: Pose,
    /// Body velocities `v_i`, in joint frame `i`.
    pub(crate) velocity: Vec<Motion>,
    /// Body reference velocities `w_i` from a reference joint velocity `q̇_r`, in joint frame
    /// `i` (`regressor_split`).
    pub(crate) reference_velocity: Vec<Motion>,
    /// Body accelerations `a_i`, in joint frame `i` (gravity's included where an algorithm
    /// says so).
    pub(crate) acceleration: Vec<Motion>,
    /// Body forces `f_i` (RNEA) or composite-inertia columns (CRBA), in joint frame `i`.
    pub(crate) force: Vec<Force>,
    /// Composite inertias (CRBA), in joint frame `i`.
    pub(crate) composite: Vec<Inertia>,
    /// The regressor's `ⁱX_j S_j`: joint `j`'s motion subspace in the frame of the body `i` it
    /// is at.
    pub(crate) subspaces: Vec<Motion>,
    /// The tip Jacobian, 6 × n.
    pub(crate) jacobian: Matrix6xX<f64>,
    /// `J̇ q̇` at the tip.
    pub(crate) jdot_qdot: Vector6<f64>,
    /// Joint torques from RNEA (or its special cases).
    pub(crate) tau: DVector<f64>,
    /// `g(q)`.
    pub(crate) gravity: DVector<f64>,
    /// `M(q)`, both triangles.
    pub(crate) mass: DMatrix<f64>,
    /// `Y(q, q̇, q̈)`, n × 10 n.
    pub(crate) regressor: DMatrix<f64>,
    /// `Yᵀ u`, 10 n (`regressor_transpose_mul`).
    pub(crate) regressor_product: DVector<f64>,
}

/// Which results of the joint poses hold for `q` (compared bit for bit: a state that is not
/// finite gets its own poses, and a cached one is never a guess).
#[derive(Debug, Clone)]
pub(crate) struct PosedAt {
    pub(crate) q: Vec<f64>,
    /// `local` holds `ⁱ⁻¹M_i(q)`.
    pub(crate) local: bool,
    /// `world` and `tip` hold the forward kinematics at `q` too.
    pub(crate) world: bool,
}

impl PosedAt {
    /// Whether the poses are of `q`; if not, `q` becomes the one they are being computed for
    /// and none holds until the caller says so.
    pub(crate) fn same(&mut self, q: &[f64]) -> bool {
        if self.local
            && self
                .q
                .iter()
                .zip(q)
                .all(|(a, b)| a.to_bits() == b.to_bits())
        {
            return true;
        }
        self.q.copy_from_slice(q);
        self.local = false;
        self.world = false;
        false
    }
}

impl ChainData {
    /// Buffers for `chain`: the only allocation its algorithms make.
    pub fn new(chain: &Chain) -> ChainData {
        let n = chain.dof();
        ChainData {
            local: vec![Pose::IDENTITY; n],
            posed_at: PosedAt {
                q: vec![0.0; n],
                local: false,
                world: false,
            },
            world: vec![Pose::IDENTITY; n],
            tip: Pose::IDENTITY,
            velocity: vec![Motion::ZERO; n],
            reference_velocity: vec![Motion::ZERO; n],
            acceleration: vec![Motion::ZERO; n],
            force: vec![Force::ZERO; n],
            composite: vec![Inertia::ZERO; n],
            subspaces: vec![Motion::ZERO; n],
            jacobian: Matrix6xX::zeros(n),
            jdot_qdot: Vector6::zeros(),
            tau: DVector::zeros(n),
            gravity: DVector::zeros(n),
            mass: DMatrix::zeros(n, n),
            regressor: DMatrix::zeros(n, 10 * n),
            regressor_product: DVector::zeros(10 * n),
        }
    }

    /// The number of joints these buffers are for.
    pub fn dof(&self) -> usize {
        self.local.len()
    }

    /// `⁰M_i`, each joint frame in the root frame (after `forward_kinematics` or any algorithm
    /// that runs it).
    pub fn joint_poses(&self) -> &[Pose] {
        &self.world
    }

    /// `⁰M_tip` (after `forward_kinematics`).
    pub fn tip(&self) -> &Pose {
        &self.tip
    }

    /// The tip Jacobian (after `jacobian`).
    pub fn jacobian(&self) -> &Matrix6xX<f64> {
        &self.jacobian
    }

    /// `J̇ q̇` (after `jdot_qdot`).
    pub fn jdot_qdot(&self) -> &Vector6<f64> {
        &self.jdot_qdot
    }

    /// The torques of the last `rnea` or `nonlinear_effects`.
    pub fn tau(&self) -> &DVector<f64> {
        &self.tau
    }

    /// `g(q)` (after `gravity`).
    pub fn gravity(&self) -> &DVector<f64> {
        &self.gravity
    }

    /// `M(q)` (after `crba`).
    pub fn mass_matrix(&self) -> &DMatrix<f64> {
        &self.mass
    }

    /// `Y(q, q̇, q̈)` (after `regressor`).
    pub fn regressor(&self) -> &DMatrix<f64> {
        &self.regressor
    }

    /// `Yᵀ u` (after `regressor_transpose_mul`).
    pub fn regressor_transpose_product(&self) -> &DVector<f64> {
        &self.regressor_product
    }
}
