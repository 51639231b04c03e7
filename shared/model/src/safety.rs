//! The safety guard of docs/runtime.md §5: stop before the arm reaches the singularity, leaves its
//! workspace, diverges from its partner or produces a non-finite value.
//!
//! The continuous-time stability proof does not hold for the sampled loop (docs/model.md §6), so a
//! run must watch for divergence rather than assume it away.

use crate::signals::{Kinematics, TaskVector, Trip, translation};

/// `[safety]`: the guard of docs/runtime.md §5 and the safe states.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct SafetyConfig {
    /// Silent or invalid remote ticks before the safe state.
    pub watchdog_ticks: u32,
    /// Smallest allowed `|sin q2|` (distance to the singularity).
    pub min_abs_sin_q2: f64,
    /// Largest allowed `|x_m - x_s|`, m.
    pub max_position_error: f64,
    /// Largest allowed distance of a tip from its start, m.
    pub workspace_radius: f64,
    /// Damping of the safe states, N·s/m.
    pub safe_damping: f64,
    /// Stiffness with which the slave holds its position in its safe state, N/m.
    pub hold_stiffness: f64,
    /// Whether a robot may leave the watchdog's safe state once its inputs are back.
    pub recover: bool,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        SafetyConfig {
            watchdog_ticks: 20,
            min_abs_sin_q2: 0.05,
            max_position_error: 0.5,
            workspace_radius: 0.6,
            safe_damping: 20.0,
            hold_stiffness: 200.0,
            recover: false,
        }
    }
}

/// The guard of one robot.
///
/// Its divergence check compares the partner's sample the robot holds with where this robot's
/// own tip was at the tick that sample was published (its age back), not with where it is now:
/// both are then positions of one instant, and their distance is the true `|x_m - x_s|` of that
/// tick whatever the delay. Against the tip now, a delay alone would look like divergence: the
/// tip moves on while the sample ages (by `v · age`, the round trip at the master).
#[derive(Debug, Clone)]
pub struct Guard {
    max_position_error: f64,
    workspace_radius: f64,
    start: TaskVector,
    /// This robot's own tip at its last `track.len()` checks, tick `k` in slot
    /// `k % track.len()`.
    track: Vec<TaskVector>,
    /// Checks so far: the tick of the next one.
    ticks: u64,
}

impl Guard {
    /// The guard for a robot whose tip starts at `start`, whose partner's samples may be up to
    /// `delay_bound_ticks` late (its channel's configured delay bound). It keeps its own tip for
    /// that long plus `watchdog_ticks`: a sample held longer has put the robot in the watchdog's
    /// safe state (allocates once, here).
    pub fn new(config: &SafetyConfig, start: TaskVector, delay_bound_ticks: u64) -> Self {
        let len = delay_bound_ticks
            .saturating_add(u64::from(config.watchdog_ticks))
            .saturating_add(1);
        Guard {
            max_position_error: config.max_position_error,
            workspace_radius: config.workspace_radius,
            start,
            track: vec![start; len as usize],
            ticks: 0,
        }
    }

    /// The first violated limit for the robot's state at this tick, if any; to be called once a
    /// tick, until it trips. `q` are the joints, `arm` the limit the arm itself reports broken
    /// (the planar arm's singularity, a chain's URDF limits: `Body::limit`), `partner_x` the
    /// partner's position in the sample held (with this robot's re-indexing offset added),
    /// published `age` ticks ago.
    pub fn check(
        &mut self,
        q: &[f64],
        arm: Option<Trip>,
        local: &Kinematics,
        partner_x: &TaskVector,
        age: u64,
    ) -> Option<Trip> {
        let len = self.track.len() as u64;
        self.track[(self.ticks % len) as usize] = local.x;
        self.ticks += 1;
        let finite = q
            .iter()
            .chain(local.x.iter())
            .chain(local.v.iter())
            .chain(local.a.iter());
        if !finite.into_iter().all(|v| v.is_finite()) {
            return Some(Trip::NonFinite);
        }
        if arm.is_some() {
            return arm;
        }
        if translation(&(local.x - self.start)).norm() > self.workspace_radius {
            return Some(Trip::Workspace);
        }
        // This robot's tip when the partner's sample was published. None for a sample older
        // than the track (or than this robot: one held from before a restart): a partner that
        // silent is the watchdog's, which holds the robot in its safe state by then.
        let then = (age < len && age < self.ticks)
            .then(|| self.track[((self.ticks - 1 - age) % len) as usize]);
        if let Some(then) = then {
            // A NaN distance (a non-finite remote sample) counts as divergence too.
            let distance = translation(&(then - partner_x)).norm();
            if distance.is_nan() || distance > self.max_position_error {
                return Some(Trip::Divergence);
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    fn xy(x: f64, y: f64) -> TaskVector {
        crate::signals::from_planar(&Vector2::new(x, y))
    }

    /// Joint angles well away from the singularity.
    const Q: Vector2<f64> = Vector2::new(0.5, 2.3);

    fn tip(x1: f64) -> Kinematics {
        Kinematics {
            x: xy(x1, 0.4),
            ..Kinematics::default()
        }
    }

    fn config() -> SafetyConfig {
        SafetyConfig {
            max_position_error: 0.01,
            ..SafetyConfig::default()
        }
    }

    #[test]
    fn the_partner_is_compared_with_this_robot_s_tip_of_its_sample_s_tick() {
        let mut guard = Guard::new(&config(), xy(0.0, 0.4), 10);
        // The tip moves 5 mm a tick; the partner's sample is 4 ticks old (fewer at first) and
        // was where the tip was then: 2 cm behind the tip now, never diverged.
        let x = |k: u64| 0.005 * k as f64;
        for k in 0..30 {
            let age = k.min(4);
            let partner = tip(x(k - age)).x;
            assert_eq!(
                guard.check(Q.as_slice(), None, &tip(x(k)), &partner, age),
                None,
                "tick {k}"
            );
        }
        // Where the tip is now, but 2 cm from where it was at the sample's tick: diverged.
        let partner = tip(x(30)).x;
        assert_eq!(
            guard.check(Q.as_slice(), None, &tip(x(30)), &partner, 4),
            Some(Trip::Divergence)
        );
    }

    #[test]
    fn a_sample_older_than_the_track_is_left_to_the_watchdog() {
        let config = config();
        let start = xy(0.0, 0.4);
        let far = xy(0.1, 0.4);
        // No delay: the track is the watchdog's 20 ticks and this one.
        let mut guard = Guard::new(&config, start, 0);
        for _ in 0..30 {
            assert_eq!(guard.check(Q.as_slice(), None, &tip(0.0), &start, 0), None);
        }
        assert_eq!(guard.check(Q.as_slice(), None, &tip(0.0), &far, 21), None);
        assert_eq!(
            guard.check(Q.as_slice(), None, &tip(0.0), &far, 20),
            Some(Trip::Divergence)
        );
        // Nor older than the robot (a sample held from before a restart).
        let mut fresh = Guard::new(&config, start, 0);
        assert_eq!(fresh.check(Q.as_slice(), None, &tip(0.0), &far, 1), None);
        // A non-finite partner position counts as divergence.
        let nan = xy(f64::NAN, 0.4);
        assert_eq!(
            fresh.check(Q.as_slice(), None, &tip(0.0), &nan, 0),
            Some(Trip::Divergence)
        );
    }
}
