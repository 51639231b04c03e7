//! The master's local rendering of the slave's contact estimate (docs/mediation.md §3): the
//! operator feels the modelled plane at once, with no delay. A new estimate replaces the rendered
//! one only if the energy the switch would put into the virtual spring, `U_new(x) − U_old(x)`,
//! is covered by the switching reserve; otherwise it is rendered with its surface moved out to
//! where it holds no more than the rendered one, until the switch is cheap. So the switches
//! together never give the hand more than the reserve plus what earlier switches took out.

use nalgebra::Vector3;

use super::{MediationConfig, PlaneModel};

/// The renderer at the master.
#[derive(Debug, Clone)]
pub struct ModelRenderer {
    config: MediationConfig,
    /// The model the hand feels; `None`: free space.
    rendered: Option<PlaneModel>,
    /// What switches may still put into the spring, J.
    reserve: f64,
    /// Offers refused because they would have cost more than the reserve.
    refused: u64,
    /// The last offer is what the hand feels, as offered (not moved out, not free space).
    as_offered: bool,
}

impl ModelRenderer {
    /// Free space, with the configured switching reserve.
    pub fn new(config: MediationConfig) -> ModelRenderer {
        ModelRenderer {
            config,
            rendered: None,
            reserve: config.switching_reserve_j,
            refused: 0,
            as_offered: false,
        }
    }

    /// Offers the newest estimate with the master's tip at `x` (in the slave's frame). An
    /// estimate below the confidence threshold, or without a positive stiffness, is free space.
    /// Returns whether the rendered model is now the offered one.
    pub fn offer(&mut self, estimate: Option<PlaneModel>, x: &Vector3<f64>) -> bool {
        let taken = self.switch(estimate, x);
        self.as_offered = taken && self.rendered.is_some();
        taken
    }

    fn switch(&mut self, estimate: Option<PlaneModel>, x: &Vector3<f64>) -> bool {
        let candidate = estimate.filter(|m| m.renderable(self.config.confidence_threshold));
        if candidate == self.rendered {
            return true;
        }
        let potential = |m: &Option<PlaneModel>| m.map_or(0.0, |m| m.potential(x));
        let held = potential(&self.rendered);
        let mut cost = potential(&candidate) - held;
        if cost > self.reserve {
            // Too dear where it is: rendered from where the tip is instead, its surface moved
            // out along its normal until its spring holds what the rendered one holds now
            // (M9b). That costs nothing; the true surface is offered again every tick, and
            // taken once the tip has withdrawn enough for the reserve to pay for it.
            self.refused += 1;
            let shifted = candidate.map(|mut m| {
                m.offset = m.normal.dot(x) - (2.0 * held / m.stiffness).sqrt();
                m
            });
            if shifted == self.rendered {
                return false;
            }
            cost = potential(&shifted) - held;
            if cost > self.reserve {
                return false;
            }
            self.reserve -= cost;
            self.rendered = shifted;
            return false;
        }
        // A switch that releases spring energy credits it: a later one may spend it.
        self.reserve -= cost;
        self.rendered = candidate;
        true
    }

    /// The force the rendered model answers the tip at `x`, `v` with, as `f_e` is measured (the
    /// hand is pushed back by its opposite).
    pub fn force(&self, x: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
        self.rendered.map_or_else(Vector3::zeros, |m| m.force(x, v))
    }

    /// Whether the hand feels the last estimate offered as it was offered: neither free space
    /// nor a surface moved out to the tip. What the master says of itself to the slave, which
    /// holds back from a contact the hand does not feel (docs/mediation.md §4).
    pub fn renders_offer(&self) -> bool {
        self.as_offered
    }

    /// The model rendered now.
    pub fn rendered(&self) -> Option<PlaneModel> {
        self.rendered
    }

    /// What switches may still put into the spring, J.
    pub fn reserve(&self) -> f64 {
        self.reserve
    }

    /// Offers refused for their cost.
    pub fn refused(&self) -> u64 {
        self.refused
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wall(offset: f64, stiffness: f64, confidence: f64) -> PlaneModel {
        PlaneModel {
            normal: Vector3::x(),
            offset,
            stiffness,
            damping: 20.0,
            confidence,
        }
    }

    fn renderer() -> ModelRenderer {
        ModelRenderer::new(MediationConfig::default())
    }

    #[test]
    fn the_rendered_wall_pushes_back_inside_it_only() {
        let mut r = renderer();
        assert!(r.offer(Some(wall(0.1, 10_000.0, 0.9)), &Vector3::zeros()));
        let inside = r.force(&Vector3::new(0.102, 0.0, 0.0), &Vector3::zeros());
        assert!(
            (inside - Vector3::new(20.0, 0.0, 0.0)).norm() < 1e-9,
            "{inside}"
        );
        assert_eq!(
            r.force(&Vector3::new(0.09, 0.0, 0.0), &Vector3::x()),
            Vector3::zeros()
        );
        // Leaving fast: the damper would pull; a wall never does.
        let leaving = r.force(&Vector3::new(0.1001, 0.0, 0.0), &(-Vector3::x()));
        assert_eq!(leaving, Vector3::zeros());
    }

    #[test]
    fn a_switch_that_would_push_the_hand_out_starts_from_the_tip_until_it_is_paid_for() {
        let mut r = renderer();
        let deep = Vector3::new(0.11, 0.0, 0.0);
        // Appearing around a tip 1 cm inside: ½ 10⁴ 10⁻⁴ = 0.5 J, more than the 0.1 J reserve.
        // Rendered from the tip instead, at no cost: pushing 1 mm further meets 10 N.
        assert!(!r.offer(Some(wall(0.1, 10_000.0, 0.9)), &deep));
        assert_eq!(r.refused(), 1);
        // What the hand feels is not the estimate: the master says so to the slave.
        assert!(!r.renders_offer());
        assert!((r.rendered().unwrap().offset - 0.11).abs() < 1e-12);
        assert_eq!(r.reserve(), 0.1);
        let further = r.force(&Vector3::new(0.111, 0.0, 0.0), &Vector3::zeros());
        assert!((further.x - 10.0).abs() < 1e-6, "{further}");
        // Inside the moved surface it stays where it is (the spring keeps what it holds).
        assert!(!r.offer(
            Some(wall(0.1, 10_000.0, 0.9)),
            &Vector3::new(0.111, 0.0, 0.0)
        ));
        assert!((r.rendered().unwrap().offset - 0.11).abs() < 1e-12);
        // Withdrawn to 2 mm inside the estimate, the true surface costs 0.02 J: taken, and
        // paid from the reserve.
        let shallow = Vector3::new(0.102, 0.0, 0.0);
        assert!(r.offer(Some(wall(0.1, 10_000.0, 0.9)), &shallow));
        assert!(r.renders_offer());
        assert!((r.reserve() - 0.08).abs() < 1e-12, "{}", r.reserve());
        // Withdrawing the surface 1 mm releases 0.015 J, which the reserve keeps.
        assert!(r.offer(Some(wall(0.101, 10_000.0, 0.9)), &shallow));
        assert!((r.reserve() - 0.095).abs() < 1e-12, "{}", r.reserve());
    }

    #[test]
    fn an_unsure_or_unphysical_estimate_is_free_space() {
        let mut r = renderer();
        let out = Vector3::zeros();
        assert!(r.offer(Some(wall(0.1, 10_000.0, 0.2)), &out));
        assert_eq!(r.rendered(), None);
        // Free space is not a contact the hand feels.
        assert!(!r.renders_offer());
        assert!(r.offer(Some(wall(0.1, -5.0, 0.9)), &out));
        assert_eq!(r.rendered(), None);
        assert!(r.offer(Some(wall(f64::NAN, 10.0, 0.9)), &out));
        assert_eq!(r.rendered(), None);
    }

    /// Whatever the offers, the energy the switches put into the spring never exceeds the
    /// reserve plus what the switches released: the reserve never goes below zero.
    #[test]
    fn the_switches_never_spend_more_than_the_reserve() {
        let mut r = renderer();
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut injected = 0.0;
        for k in 0..20_000 {
            let x = Vector3::new(0.1 + 0.02 * (k as f64 * 0.003).sin(), 0.0, 0.0);
            let offered = Some(wall(0.09 + 0.02 * next(), 20_000.0 * next(), next()));
            let before = r.rendered().map_or(0.0, |m| m.potential(&x));
            r.offer(offered, &x);
            injected += r.rendered().map_or(0.0, |m| m.potential(&x)) - before;
            assert!(r.reserve() >= -1e-12, "tick {k}: {}", r.reserve());
            assert!(
                injected <= MediationConfig::default().switching_reserve_j + 1e-12,
                "tick {k}: {injected} J"
            );
        }
        assert!(r.refused() > 0);
    }
}
