//! The task-space model the controllers use (docs/model.md §2): inertia, Coriolis matrix and
//! regressor in the base frame, parameterised by the paper's `θ = [m2, m1, m2 l2 / l1]`.
//!
//! The paper's matrices are Craig's tool-frame ones (`Mt`, `Ct`); they are rotated into the base
//! frame here, where positions and the operator's force live. Nothing here depends on the true
//! arm: only `θ`, `q` and `q̇`. With `s2 = sin q2`, `c2 = cos q2`, `w = q̇1 + q̇2`,
//! `R = Rot(q1 + q2)` and `S = [[0, −1], [1, 0]]`:
//!
//! ```text
//! Mt = diag(θ1 + θ2 / s2², θ1)
//! Ct = [[ −(θ1 q̇1 c2 s2² + θ2 q̇2 c2 + θ3 w s2²) / s2³ , −θ1 q̇2 ],
//!       [   θ1 w                                        ,  0     ]]
//! M0 = R Mt Rᵀ,   C0 = R (Ct − w Mt S) Rᵀ
//! Y(q, q̇, a, v) e_j = M0(e_j) a + C0(e_j) v,   so   M0(θ) a + C0(θ) v = Y θ
//! ```
//!
//! `Ct` is the paper's Coriolis matrix with its two errata corrected: its `W` divided by
//! `−l1 s2³` (as printed it has the wrong units) and `m2 (q̇1 + q2)` read as `m2 (q̇1 + q̇2)`.
//! The rotation follows from `v = R vt` and `a = R (at + w S vt)`, which give
//! `M0 a + C0 v = R (Mt at + Ct vt)`; for the true `θ` this equals `J⁻ᵀ (M q̈ + V)` of the
//! joint-space arm (tested in `shared/model/tests/model.rs`). The skew factorisation, for the
//! baseline, replaces `Ct` by `Ct_skew = [[−θ2 c2 q̇2 / s2³, −θ1 w], [θ1 w, 0]]`, so that
//! `Ṁ0 − 2 C0_skew` is skew-symmetric.

use nalgebra::{Matrix2, Matrix2x3, Vector2, Vector3};

/// `S = [[0,-1],[1,0]]`, the generator of planar rotations.
const S: Matrix2<f64> = Matrix2::new(0.0, -1.0, 1.0, 0.0);

/// `R = Rot(q1 + q2)`: the orientation of link 2 (the tool frame) in the base frame.
pub fn tool_rotation(q: &Vector2<f64>) -> Matrix2<f64> {
    let (s12, c12) = (q[0] + q[1]).sin_cos();
    Matrix2::new(c12, -s12, s12, c12)
}

/// `Mt(θ) = diag(θ1 + θ2 / s2², θ1)`: Craig's Cartesian inertia in the tool frame.
pub fn tool_inertia(theta: &Vector3<f64>, q: &Vector2<f64>) -> Matrix2<f64> {
    let s2 = q[1].sin();
    Matrix2::new(theta[0] + theta[1] / (s2 * s2), 0.0, 0.0, theta[0])
}

/// `Ct(θ)`: the tool-frame Coriolis matrix, with the paper's `W` divided by `-l1 s2³` (erratum).
pub fn tool_coriolis(theta: &Vector3<f64>, q: &Vector2<f64>, qd: &Vector2<f64>) -> Matrix2<f64> {
    let (s2, c2) = q[1].sin_cos();
    let w = qd[0] + qd[1];
    let s2_sq = s2 * s2;
    Matrix2::new(
        -(theta[0] * qd[0] * c2 * s2_sq + theta[1] * qd[1] * c2 + theta[2] * w * s2_sq)
            / (s2_sq * s2),
        -theta[0] * qd[1],
        theta[0] * w,
        0.0,
    )
}

/// `Ct_skew(θ)`: the factorisation with `Ṁt - 2 Ct_skew` skew-symmetric (no `θ3` term).
pub fn tool_coriolis_skew(
    theta: &Vector3<f64>,
    q: &Vector2<f64>,
    qd: &Vector2<f64>,
) -> Matrix2<f64> {
    let (s2, c2) = q[1].sin_cos();
    let w = qd[0] + qd[1];
    Matrix2::new(
        -theta[1] * c2 * qd[1] / (s2 * s2 * s2),
        -theta[0] * w,
        theta[0] * w,
        0.0,
    )
}

/// `M0(θ, q) = R Mt Rᵀ`: task-space inertia in the base frame.
pub fn task_space_inertia(theta: &Vector3<f64>, q: &Vector2<f64>) -> Matrix2<f64> {
    let r = tool_rotation(q);
    r * tool_inertia(theta, q) * r.transpose()
}

/// `M0(θ, q)⁻¹ = R Mt⁻¹ Rᵀ`, in closed form since `Mt` is diagonal (positive while `θ > 0`, `s2 ≠ 0`).
pub fn task_space_inertia_inverse(theta: &Vector3<f64>, q: &Vector2<f64>) -> Matrix2<f64> {
    let r = tool_rotation(q);
    let mt = tool_inertia(theta, q);
    let mt_inv = Matrix2::new(1.0 / mt[(0, 0)], 0.0, 0.0, 1.0 / mt[(1, 1)]);
    r * mt_inv * r.transpose()
}

/// `C0(θ, q, q̇) = R (Ct - w Mt S) Rᵀ`: base-frame Coriolis matrix.
pub fn task_space_coriolis(
    theta: &Vector3<f64>,
    q: &Vector2<f64>,
    qd: &Vector2<f64>,
) -> Matrix2<f64> {
    let r = tool_rotation(q);
    let w = qd[0] + qd[1];
    r * (tool_coriolis(theta, q, qd) - tool_inertia(theta, q) * S * w) * r.transpose()
}

/// `C0_skew = R (Ct_skew - w Mt S) Rᵀ`: `Ṁ0 - 2 C0_skew` is skew-symmetric.
pub fn task_space_coriolis_skew(
    theta: &Vector3<f64>,
    q: &Vector2<f64>,
    qd: &Vector2<f64>,
) -> Matrix2<f64> {
    let r = tool_rotation(q);
    let w = qd[0] + qd[1];
    r * (tool_coriolis_skew(theta, q, qd) - tool_inertia(theta, q) * S * w) * r.transpose()
}

/// Regressor `Y(q, q̇, a, v)` of Property 1: `M0(θ) a + C0(θ) v = Y θ` for every `θ`.
///
/// Column `j` is `M0(e_j) a + C0(e_j) v`; both matrices are linear in `θ`.
pub fn regressor(
    q: &Vector2<f64>,
    qd: &Vector2<f64>,
    a: &Vector2<f64>,
    v: &Vector2<f64>,
) -> Matrix2x3<f64> {
    regressor_of(q, qd, a, v, task_space_coriolis)
}

/// Regressor of the skew factorisation: `M0(θ) a + C0_skew(θ) v = Y_skew θ`.
pub fn regressor_skew(
    q: &Vector2<f64>,
    qd: &Vector2<f64>,
    a: &Vector2<f64>,
    v: &Vector2<f64>,
) -> Matrix2x3<f64> {
    regressor_of(q, qd, a, v, task_space_coriolis_skew)
}

/// A base-frame Coriolis factorisation `C(θ, q, q̇)`.
type Coriolis = fn(&Vector3<f64>, &Vector2<f64>, &Vector2<f64>) -> Matrix2<f64>;

fn regressor_of(
    q: &Vector2<f64>,
    qd: &Vector2<f64>,
    a: &Vector2<f64>,
    v: &Vector2<f64>,
    coriolis: Coriolis,
) -> Matrix2x3<f64> {
    let mut y = Matrix2x3::zeros();
    for j in 0..3 {
        let e = Vector3::ith(j, 1.0);
        let column = task_space_inertia(&e, q) * a + coriolis(&e, q, qd) * v;
        y.set_column(j, &column);
    }
    y
}
