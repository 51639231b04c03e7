//! The estimated inertial parameters `π̂` of one arm (docs/model.md §9.4): a box projection
//! around `π̂(0)` and a guard that refuses a step after which `M̂` is no longer positive definite.
//!
//! A box keeps each parameter within bounds but not the bodies physically consistent, so `M̂` can
//! lose definiteness inside it; the guard catches that with a Cholesky factorisation of `M̂`,
//! which a step whose bodies are all physically consistent does not need.

use nalgebra::{DMatrix, DVector, Matrix4};

use super::linalg::cholesky_in_place;
use crate::chain::{Chain, ChainData};

/// Per-parameter bounds `[lower, upper]` on `π̂` (10 per body, `Chain::parameters()`'s order).
#[derive(Debug, Clone, PartialEq)]
pub struct ParameterBounds {
    /// Lowest value of each parameter.
    pub lower: Vec<f64>,
    /// Highest value of each parameter.
    pub upper: Vec<f64>,
}

impl ParameterBounds {
    /// A box around `nominal`: each parameter within `± relative · s` of its nominal value, with
    /// `s` the largest magnitude among the nominal parameters of its kind in its body (the mass;
    /// the three first moments; the six rotational inertias), or of its kind in the whole chain
    /// where the body has none of that kind, so that a zero nominal (a centre of mass on an axis)
    /// can still move. Each mass and each diagonal rotational inertia (`Ixx`, `Iyy`, `Izz`, which a
    /// positive-definite body needs positive) is kept at `floor` times its nominal value or more.
    pub fn around(nominal: &[f64], relative: f64, floor: f64) -> ParameterBounds {
        assert!(nominal.len().is_multiple_of(10), "ten parameters per body");
        const KINDS: [std::ops::Range<usize>; 3] = [0..1, 1..4, 4..10];
        // m, Ixx, Iyy, Izz in Pinocchio's order.
        const DIAGONAL: [usize; 4] = [0, 4, 6, 9];
        let largest = |body: &[f64], kind: &std::ops::Range<usize>| {
            body[kind.clone()]
                .iter()
                .fold(0.0f64, |a, b| a.max(b.abs()))
        };
        let chain_wide: Vec<f64> = KINDS
            .iter()
            .map(|k| {
                nominal
                    .chunks_exact(10)
                    .map(|b| largest(b, k))
                    .fold(0.0, f64::max)
            })
            .collect();
        let (mut lower, mut upper) = (nominal.to_vec(), nominal.to_vec());
        for (b, body) in nominal.chunks_exact(10).enumerate() {
            for (kind, wide) in KINDS.iter().zip(&chain_wide) {
                let own = largest(body, kind);
                let width = relative * if own > 0.0 { own } else { *wide };
                for k in kind.clone() {
                    lower[10 * b + k] -= width;
                    upper[10 * b + k] += width;
                }
            }
            for k in DIAGONAL {
                lower[10 * b + k] = lower[10 * b + k].max(floor * body[k]);
            }
        }
        ParameterBounds { lower, upper }
    }

    /// `pi` clamped into the box.
    pub fn project(&self, pi: &mut [f64]) {
        for ((p, lo), hi) in pi.iter_mut().zip(&self.lower).zip(&self.upper) {
            *p = p.clamp(*lo, *hi);
        }
    }

    /// Whether `pi` is inside the box.
    pub fn contains(&self, pi: &[f64]) -> bool {
        pi.iter()
            .zip(&self.lower)
            .zip(&self.upper)
            .all(|((p, lo), hi)| (lo..=hi).contains(&p))
    }
}

/// Whether one body's ten parameters (`Chain::parameters()`'s order, the rotational inertia `I`
/// about the joint frame's origin) are physically consistent: the pseudo-inertia
/// `[[½ tr(I) 1 − I, h], [hᵀ, m]]`, the body's second moments `∫ (r rᵀ, r; rᵀ, 1) dm`, is
/// positive definite (Wensing, Kim and Slotine, 2017). Then its spatial inertia is positive
/// definite too, and a chain of such bodies has `M(q)` positive definite at every `q`.
pub fn physically_consistent(body: &[f64]) -> bool {
    let [m, hx, hy, hz, ixx, ixy, iyy, ixz, iyz, izz] =
        body[..10].try_into().expect("ten parameters per body");
    let half = 0.5 * (ixx + iyy + izz);
    let pseudo = Matrix4::new(
        half - ixx,
        -ixy,
        -ixz,
        hx, //
        -ixy,
        half - iyy,
        -iyz,
        hy, //
        -ixz,
        -iyz,
        half - izz,
        hz, //
        hx,
        hy,
        hz,
        m,
    );
    pseudo.cholesky().is_some()
}

/// `π̂(k)` with its start, bounds and guard.
#[derive(Debug, Clone)]
pub struct Estimates {
    current: DVector<f64>,
    initial: DVector<f64>,
    candidate: DVector<f64>,
    bounds: ParameterBounds,
    /// `M̂(candidate, q)`, factored by the guard.
    mass: DMatrix<f64>,
    refused: u64,
}

impl Estimates {
    /// `π̂(0) = initial` within `bounds` (a programming error otherwise), for an arm of
    /// `initial.len() / 10` bodies.
    pub fn new(initial: &[f64], bounds: ParameterBounds) -> Estimates {
        let p = initial.len();
        assert!(p.is_multiple_of(10), "ten parameters per body");
        assert!(
            bounds.lower.len() == p && bounds.upper.len() == p,
            "bounds for {p} parameters"
        );
        assert!(bounds.contains(initial), "π̂(0) outside its bounds");
        let n = p / 10;
        Estimates {
            current: DVector::from_column_slice(initial),
            initial: DVector::from_column_slice(initial),
            candidate: DVector::zeros(p),
            bounds,
            mass: DMatrix::zeros(n, n),
            refused: 0,
        }
    }

    /// `π̂(k)`.
    pub fn current(&self) -> &[f64] {
        self.current.as_slice()
    }

    /// `π̂(0)`.
    pub fn initial(&self) -> &[f64] {
        self.initial.as_slice()
    }

    /// The box.
    pub fn bounds(&self) -> &ParameterBounds {
        &self.bounds
    }

    /// Steps refused by the guard so far.
    pub fn refused(&self) -> u64 {
        self.refused
    }

    /// Resumes from `pi` (a restarted process), projected into the box. Definiteness is checked
    /// at the next step, where a state is known.
    pub fn set(&mut self, pi: &[f64]) {
        self.current.copy_from_slice(pi);
        self.bounds.project(self.current.as_mut_slice());
    }

    /// `π̂(k+1) = proj(π̂(k) − step)`, unless one of its bodies is not physically consistent and
    /// `M̂(π̂(k+1), q)` fails its Cholesky factorisation: then the step is refused, `π̂` kept and
    /// the refusal counted. Returns whether it was taken.
    pub fn advance(
        &mut self,
        chain: &Chain,
        data: &mut ChainData,
        q: &[f64],
        step: &DVector<f64>,
    ) -> bool {
        self.candidate.copy_from(&self.current);
        self.candidate -= step;
        self.bounds.project(self.candidate.as_mut_slice());
        if self.candidate_definite(chain, data, q) {
            std::mem::swap(&mut self.current, &mut self.candidate);
            true
        } else {
            self.refused += 1;
            false
        }
    }

    /// Whether `M̂(candidate, q)` is positive definite: always, when every body is physically
    /// consistent; otherwise as its Cholesky factorisation says.
    fn candidate_definite(&mut self, chain: &Chain, data: &mut ChainData, q: &[f64]) -> bool {
        let pi = self.candidate.as_slice();
        if pi.chunks_exact(10).all(physically_consistent) {
            return true;
        }
        self.mass.copy_from(chain.crba_with(data, pi, q));
        cholesky_in_place(&mut self.mass)
    }

    /// `π̂(k+1) = proj(π̂(k) − step)` with no guard: for a law whose `M̂` does not depend on `π̂`
    /// (Remark 2's `M̂ = M(π̂(0))`).
    pub fn advance_unguarded(&mut self, step: &DVector<f64>) {
        self.current -= step;
        self.bounds.project(self.current.as_mut_slice());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_body_with_mass_inside_its_inertia_is_consistent_and_others_are_not() {
        // A 2 kg cylinder-like body 0.1 m from the origin along x: I about the origin is its
        // own about the centre plus m (|c|² 1 − c cᵀ).
        let (m, c) = (2.0, 0.1);
        let body = [
            m,
            m * c,
            0.0,
            0.0,
            0.01,
            0.0,
            0.01 + m * c * c,
            0.0,
            0.0,
            0.01 + m * c * c,
        ];
        assert!(physically_consistent(&body));
        let mut negative = body;
        negative[0] = -1.0;
        assert!(!physically_consistent(&negative));
        // The same inertias with the centre of mass 1 m out: no mass distribution has them.
        let mut far = body;
        far[1] = m * 1.0;
        assert!(!physically_consistent(&far));
        // A point mass has no volume: consistent only in the limit, not strictly.
        let point = [m, m * c, 0.0, 0.0, 0.0, 0.0, m * c * c, 0.0, 0.0, m * c * c];
        assert!(!physically_consistent(&point));
    }

    #[test]
    fn the_box_scales_by_kind_and_keeps_a_mass_floor() {
        // One body: mass 2, first moment (0.4, 0, 0), inertias diag(0, 0.1, 0.1).
        let nominal = [2.0, 0.4, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.1];
        let b = ParameterBounds::around(&nominal, 0.5, 0.25);
        assert_eq!(b.lower[0], 1.0);
        assert_eq!(b.upper[0], 3.0);
        assert_eq!((b.lower[2], b.upper[2]), (-0.2, 0.2));
        assert_eq!((b.lower[5], b.upper[5]), (-0.05, 0.05));
        // Ixx's nominal is 0: its floor is 0, not below.
        assert_eq!((b.lower[4], b.upper[4]), (0.0, 0.05));
        assert_eq!(b.lower[6], 0.05);
        assert!((b.upper[6] - 0.15).abs() < 1e-15);
        let tight = ParameterBounds::around(&nominal, 2.0, 0.25);
        assert_eq!(tight.lower[0], 0.5);
        let mut pi = [9.0; 10];
        b.project(&mut pi);
        assert!(b.contains(&pi) && pi[0] == 3.0);
    }
}
