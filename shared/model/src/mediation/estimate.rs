//! The slave's estimate of the contact it touches (docs/mediation.md §2): a plane with a normal,
//! a surface position, a stiffness and a damping, fitted by recursive least squares with a
//! forgetting factor to the measured contact force, with a confidence from its own prediction
//! error. Allocates nothing; three parameters, so the algebra is nalgebra's fixed-size types.

use nalgebra::{Matrix3, Vector3};

use super::{MediationConfig, PlaneModel};

/// Above this trace of the covariance the estimator stops forgetting (a motion that excites
/// nothing would otherwise let `P` grow without bound: covariance wind-up).
const MAX_COVARIANCE_TRACE: f64 = 1e12;

/// The initial covariance: the parameters (N/m, N, N·s/m) start unknown.
const INITIAL_COVARIANCE: f64 = 1e10;

/// The estimator at the slave.
#[derive(Debug, Clone)]
pub struct ContactEstimator {
    config: MediationConfig,
    /// `n̂`, unit, into the obstacle; `None` before the first contact.
    normal: Option<Vector3<f64>>,
    /// `p_ref`: the slave's position along `n̂` at its first contact, m. The regression is
    /// centred on it, which keeps the stiffness and the surface term apart numerically.
    reference: f64,
    /// `θ = (K, K (p_ref − d), B)`.
    theta: Vector3<f64>,
    covariance: Matrix3<f64>,
    /// Forgetting-weighted sums of the squared prediction error and of the squared force.
    error_sq: f64,
    force_sq: f64,
    samples: u64,
}

impl ContactEstimator {
    /// An estimator that has seen no contact.
    pub fn new(config: MediationConfig) -> ContactEstimator {
        ContactEstimator {
            config,
            normal: None,
            reference: 0.0,
            theta: Vector3::zeros(),
            covariance: Matrix3::identity() * INITIAL_COVARIANCE,
            error_sq: 0.0,
            force_sq: 0.0,
            samples: 0,
        }
    }

    /// Takes in one tick: the slave tip's position `x` and velocity `v` and the contact force
    /// `f_e` it measured (into the obstacle), translation only. Out of contact
    /// (`|f_e| ≤ contact_force`) the estimate is kept as it is: the surface is still there.
    pub fn update(&mut self, x: &Vector3<f64>, v: &Vector3<f64>, f_e: &Vector3<f64>) {
        let magnitude = f_e.norm();
        if magnitude <= self.config.contact_force || !magnitude.is_finite() {
            return;
        }
        let lambda = self.config.forgetting;
        let direction = f_e / magnitude;
        let normal = match self.normal {
            None => {
                self.reference = direction.dot(x);
                direction
            }
            // The normal follows the force's direction with the same memory as the fit.
            Some(n) => (n * lambda + direction * (1.0 - lambda)).normalize(),
        };
        self.normal = Some(normal);
        // f_n = K (p − d) + B w = K (p − p_ref) + K (p_ref − d) + B w, linear in θ.
        let y = normal.dot(f_e);
        let phi = Vector3::new(normal.dot(x) - self.reference, 1.0, normal.dot(v));
        let error = y - phi.dot(&self.theta);
        let p_phi = self.covariance * phi;
        let gain = p_phi / (lambda + phi.dot(&p_phi));
        self.theta += gain * error;
        self.covariance -= gain * p_phi.transpose();
        if self.covariance.trace() < MAX_COVARIANCE_TRACE {
            self.covariance /= lambda;
        }
        self.error_sq = lambda * self.error_sq + error * error;
        self.force_sq = lambda * self.force_sq + y * y;
        self.samples += 1;
    }

    /// The model as it stands; `None` before a contact.
    pub fn model(&self) -> Option<PlaneModel> {
        let normal = self.normal?;
        let [stiffness, surface_term, damping] = self.theta.into();
        let offset = if stiffness > 0.0 {
            self.reference - surface_term / stiffness
        } else {
            self.reference
        };
        Some(PlaneModel {
            normal,
            offset,
            stiffness,
            damping,
            confidence: self.confidence(),
        })
    }

    /// The model, where the master would render it (`PlaneModel::renderable`).
    pub fn confident_model(&self) -> Option<PlaneModel> {
        self.model()
            .filter(|m| m.renderable(self.config.confidence_threshold))
    }

    /// `1 − √(Σ λ^j e² / Σ λ^j f²)`, clamped to `[0, 1]`, with `e` each tick's prediction error
    /// before the update: 1 when the model predicts the force it then meets, 0 when it misses
    /// by as much as the force itself.
    pub fn confidence(&self) -> f64 {
        if self.force_sq <= 0.0 {
            return 0.0;
        }
        (1.0 - (self.error_sq / self.force_sq).sqrt()).clamp(0.0, 1.0)
    }

    /// Ticks of contact taken in.
    pub fn samples(&self) -> u64 {
        self.samples
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::{Contact, ContactModel};
    use crate::signals::{Kinematics, TaskVector, translation};
    use crate::xyz::Xyz;

    /// The slave pressing into `model` along a slow sine that leaves and re-enters it, the
    /// estimator fed what the project's own contact model answers, `ticks` of 1 ms.
    fn pressed(model: ContactModel, direction: Vector3<f64>, ticks: u64) -> ContactEstimator {
        let start = TaskVector::zeros();
        let contact = Contact::new(model, start);
        let mut estimator = ContactEstimator::new(MediationConfig::default());
        for k in 0..ticks {
            let t = k as f64 * 1e-3;
            let depth = 0.004 * (2.0 * t).sin() + 0.001;
            let speed = 0.008 * (2.0 * t).cos();
            let mut x = TaskVector::zeros();
            let mut v = TaskVector::zeros();
            x.fixed_rows_mut::<3>(0).copy_from(&(direction * depth));
            v.fixed_rows_mut::<3>(0).copy_from(&(direction * speed));
            let f = contact.force(&Kinematics {
                x,
                v,
                a: TaskVector::zeros(),
            });
            estimator.update(&translation(&x), &translation(&v), &translation(&f));
        }
        estimator
    }

    #[test]
    fn a_wall_is_found_with_its_normal_surface_stiffness_and_damping() {
        let n = Vector3::new(1.0, 2.0, -2.0) / 3.0;
        let wall = ContactModel::Wall {
            normal: Xyz::new(n.x, n.y, n.z),
            offset: Some(0.0),
            stiffness: 10_000.0,
            damping: 50.0,
        };
        let e = pressed(wall, n, 6000);
        let m = e.model().expect("it touched");
        assert!((m.normal - n).norm() < 1e-9, "{m:?}");
        assert!((m.stiffness - 10_000.0).abs() < 1e-3, "{m:?}");
        assert!((m.damping - 50.0).abs() < 1e-3, "{m:?}");
        assert!(m.offset.abs() < 1e-8, "{m:?}");
        assert!(m.confidence > 0.99, "{m:?}");
        assert!(e.samples() > 1000 && e.samples() < 6000, "{}", e.samples());
    }

    #[test]
    fn a_model_that_does_not_fit_the_contact_has_a_low_confidence() {
        // Hunt–Crossley's K δ^1.5 is no plane spring: the fit follows it, a step late, and
        // its prediction misses by more than a linear wall's (whose confidence is near 1).
        let n = Vector3::x();
        let hunt = ContactModel::HuntCrossley {
            normal: Xyz::new(n.x, n.y, n.z),
            offset: Some(0.0),
            stiffness: 2e5,
            damping: 0.0,
            exponent: 1.5,
        };
        let soft = pressed(hunt, n, 6000).model().unwrap();
        assert!(soft.confidence < 0.99, "{soft:?}");
        assert!(soft.stiffness > 0.0, "{soft:?}");
    }

    #[test]
    fn no_contact_no_model() {
        let e = pressed(ContactModel::Free {}, Vector3::x(), 2000);
        assert_eq!(e.model(), None);
        assert_eq!(e.confidence(), 0.0);
        assert_eq!(e.samples(), 0);
    }
}
