//! How well the slave's contact estimate matches the scenario's wall, with mediation on
//! (docs/mediation.md §5): the last estimate of the run against the plane the environment is.

use serde::{Deserialize, Serialize};
use teleop_model::contact::Contact;
use teleop_model::controller::Side;
use teleop_model::gains::Mediation;
use teleop_model::mediation::PlaneModel;
use teleop_model::signals::ContactEstimate;
use teleop_scenario::Scenario;

/// `summary.json`'s `metrics.estimate`: the slave's last contact estimate and, where the
/// environment is a wall, its errors against it. `null` fields: no estimate was ever made, or
/// the environment is no plane to compare with.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct EstimateMetrics {
    /// `K̂`, N/m.
    pub stiffness: Option<f64>,
    /// `B̂`, N·s/m.
    pub damping: Option<f64>,
    /// The estimate's confidence, in `[0, 1]`.
    pub confidence: Option<f64>,
    /// `|K̂ − K| / K`.
    pub stiffness_error: Option<f64>,
    /// `|d̂ − d|`, m: how far the estimated surface is from the wall's.
    pub surface_error: Option<f64>,
    /// The angle between `n̂` and the wall's normal, rad.
    pub normal_error: Option<f64>,
}

/// Keeps the estimate of the last tick taken in.
#[derive(Debug, Clone)]
pub struct EstimateAccumulator {
    /// The wall, as the environment role places it (`Contact::wall_plane`).
    truth: Option<PlaneModel>,
    last: ContactEstimate,
}

impl EstimateAccumulator {
    /// For a run of `scenario`; `None` without mediation, where the slave estimates nothing.
    pub fn for_scenario(scenario: &Scenario) -> Option<Self> {
        if scenario.controller.mediation != Mediation::Model {
            return None;
        }
        let truth =
            Contact::new(scenario.environment, scenario.arm(Side::Slave).start()).wall_plane();
        Some(EstimateAccumulator { truth, last: None })
    }

    /// Takes in the estimate of the next tick. None is no news: once the slave has touched
    /// something it always has an estimate, so the last one is the newest that came.
    pub fn push(&mut self, estimate: &ContactEstimate) {
        if estimate.is_some() {
            self.last = *estimate;
        }
    }

    /// The figures of the last estimate.
    pub fn finish(&self) -> EstimateMetrics {
        let Some(m) = self.last else {
            return EstimateMetrics::default();
        };
        let errors = self.truth.map(|t| {
            (
                (m.stiffness - t.stiffness).abs() / t.stiffness,
                (m.offset - t.offset).abs(),
                m.normal.dot(&t.normal).clamp(-1.0, 1.0).acos(),
            )
        });
        EstimateMetrics {
            stiffness: Some(m.stiffness),
            damping: Some(m.damping),
            confidence: Some(m.confidence),
            stiffness_error: errors.map(|e| e.0),
            surface_error: errors.map(|e| e.1),
            normal_error: errors.map(|e| e.2),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use teleop_model::contact::ContactModel;

    #[test]
    fn the_last_estimate_is_held_against_the_wall() {
        let mut scenario = Scenario::paper();
        assert!(EstimateAccumulator::for_scenario(&scenario).is_none());
        scenario.controller.mediation = Mediation::Model;
        scenario.environment = ContactModel::Wall {
            normal: teleop_model::xyz::Xyz::new(1.0, 0.0, 0.0),
            offset: Some(0.1),
            stiffness: 10_000.0,
            damping: 50.0,
        };
        let mut e = EstimateAccumulator::for_scenario(&scenario).unwrap();
        assert_eq!(e.finish(), EstimateMetrics::default());
        let plane = |offset| {
            Some(PlaneModel {
                normal: Vector3::new(0.6, 0.8, 0.0),
                offset,
                stiffness: 9_000.0,
                damping: 40.0,
                confidence: 0.9,
            })
        };
        e.push(&plane(0.3));
        e.push(&plane(0.102));
        let m = e.finish();
        assert_eq!(m.stiffness, Some(9_000.0));
        assert!((m.stiffness_error.unwrap() - 0.1).abs() < 1e-12);
        assert!((m.surface_error.unwrap() - 0.002).abs() < 1e-12);
        assert!((m.normal_error.unwrap() - 0.6f64.acos()).abs() < 1e-12);
    }
}
