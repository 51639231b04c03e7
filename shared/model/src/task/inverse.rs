//! The task Jacobian's generalized inverse and null-space projector (docs/model.md §9.2), as a
//! workspace: `J# = W⁻¹ Jᵀ (J W⁻¹ Jᵀ)⁻¹` for a weight `W` (`M̂` gives the dynamically consistent
//! inverse, the identity the Moore–Penrose one) and `N = I − J# J`, applied to vectors without
//! forming either matrix.

use nalgebra::{DMatrix, DVector, Matrix6xX};

use super::linalg::{cholesky_in_place, cholesky_solve, cholesky_solve_columns};

/// `J_m` (the task rows of the tip Jacobian), `X = W⁻¹ J_mᵀ` and the factor of
/// `Λ⁻¹ = J_m W⁻¹ J_mᵀ`, for one state; sized once for `n` joints and `m` task coordinates.
#[derive(Debug, Clone)]
pub struct TaskInverse {
    /// `J_m`, m × n.
    j: DMatrix<f64>,
    /// `J_mᵀ`, n × m.
    jt: DMatrix<f64>,
    /// `X = W⁻¹ J_mᵀ`, n × m.
    x: DMatrix<f64>,
    /// The Cholesky factor of `J_m W⁻¹ J_mᵀ`, m × m.
    lambda_inv: DMatrix<f64>,
    /// Scratch, m.
    y: DVector<f64>,
    /// Whether the last `factor` had to damp a singular `J_m W⁻¹ J_mᵀ`.
    damped: bool,
}

impl TaskInverse {
    /// Buffers for `n` joints and an `m`-dimensional task.
    pub fn new(n: usize, m: usize) -> TaskInverse {
        TaskInverse {
            j: DMatrix::zeros(m, n),
            jt: DMatrix::zeros(n, m),
            x: DMatrix::zeros(n, m),
            lambda_inv: DMatrix::zeros(m, m),
            y: DVector::zeros(m),
            damped: false,
        }
    }

    /// Takes the first `m` rows of `jacobian` and factors for the weight whose Cholesky factor is
    /// `weight` (`None`: `W = I`). Where `J_m W⁻¹ J_mᵀ` is singular (the arm at a singularity of
    /// the task) it is damped by `10⁻⁹` of its largest diagonal entry (plus `10⁻¹²`), so the
    /// inverse stays finite and `damped()` says so: `J_m J# = I` then holds only approximately.
    /// At a state that is not finite the inverse is NaN.
    pub fn factor(&mut self, jacobian: &Matrix6xX<f64>, weight: Option<&DMatrix<f64>>) {
        let m = self.j.nrows();
        self.j.copy_from(&jacobian.rows(0, m));
        self.jt.tr_copy_from(&self.j);
        self.x.copy_from(&self.jt);
        if let Some(l) = weight {
            cholesky_solve_columns(l, &mut self.x);
        }
        self.task_inertia_inverse();
        self.damped = false;
        let mut backup = [0.0; 6];
        for (k, b) in backup.iter_mut().enumerate().take(m) {
            *b = self.lambda_inv[(k, k)];
        }
        if !cholesky_in_place(&mut self.lambda_inv) {
            // Rebuild (the factorisation overwrote the lower triangle) and damp.
            self.task_inertia_inverse();
            let largest = backup.iter().take(m).fold(0.0f64, |a, b| a.max(b.abs()));
            let delta = 1e-9 * largest + 1e-12;
            for k in 0..m {
                self.lambda_inv[(k, k)] += delta;
            }
            if !cholesky_in_place(&mut self.lambda_inv) {
                // Damped, it fails only when not finite (a state gone to NaN): every solve then
                // gives NaN, and so does the torque, which the caller treats as a fault.
                self.lambda_inv.fill(f64::NAN);
            }
            self.damped = true;
        }
    }

    /// `Λ⁻¹ = J_m W⁻¹ J_mᵀ = Xᵀ J_mᵀ` into `lambda_inv`. By columns (`gemm_tr`): nalgebra's
    /// `gemm` hands products whose sides all exceed 5 to matrixmultiply, which allocates its
    /// packing buffers, and a 6-D task's are 6 × 6.
    fn task_inertia_inverse(&mut self) {
        self.lambda_inv.gemm_tr(1.0, &self.x, &self.jt, 0.0);
    }

    /// `J_m`, m × n (after `factor`).
    pub fn jacobian(&self) -> &DMatrix<f64> {
        &self.j
    }

    /// `X = W⁻¹ J_mᵀ`, n × m; with `W = M̂`, `Xᵀ = J_m M̂⁻¹` (after `factor`).
    pub fn weighted_transpose(&self) -> &DMatrix<f64> {
        &self.x
    }

    /// Whether the last `factor` damped a singular task.
    pub fn damped(&self) -> bool {
        self.damped
    }

    /// `out = J# y = X (J_m W⁻¹ J_mᵀ)⁻¹ y` (`y` of length m, `out` of length n).
    pub fn apply(&mut self, y: &DVector<f64>, out: &mut DVector<f64>) {
        self.y.copy_from(y);
        cholesky_solve(&self.lambda_inv, self.y.as_mut_slice());
        out.gemv(1.0, &self.x, &self.y, 0.0);
    }

    /// `out = base + J# (y − J_m base)`, which is `J# y + N base`: a joint vector that gives the
    /// task `y` exactly and is `base` in the null space (a posture's velocity or acceleration).
    /// `y` is overwritten.
    pub fn resolve(&mut self, y: &mut DVector<f64>, base: &DVector<f64>, out: &mut DVector<f64>) {
        y.gemv(-1.0, &self.j, base, 1.0);
        self.apply(y, out);
        *out += base;
    }

    /// `out = J#ᵀ τ = (J_m W⁻¹ J_mᵀ)⁻¹ Xᵀ τ` (`tau` of length n, `out` of length m): the tip
    /// wrench that joint torques amount to. `J#ᵀ Jᵀ = I` and `J#ᵀ Nᵀ = 0`, so of `τ = Jᵀ f + Nᵀ τ₀`
    /// it gives back `f` and drops what the null space takes.
    pub fn task_force(&self, tau: &DVector<f64>, out: &mut DVector<f64>) {
        out.gemv_tr(1.0, &self.x, tau, 0.0);
        cholesky_solve(&self.lambda_inv, out.as_mut_slice());
    }

    /// `v ← N v = v − J# (J_m v)`: the part of `v` that does not move the task.
    pub fn project_null(&mut self, v: &mut DVector<f64>) {
        self.y.gemv(1.0, &self.j, v, 0.0);
        cholesky_solve(&self.lambda_inv, self.y.as_mut_slice());
        v.gemv(-1.0, &self.x, &self.y, 1.0);
    }
}
