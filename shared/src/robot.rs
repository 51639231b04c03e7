//! One robot's tick: plant, controller, safety guard and watchdog, for either side.
//!
//! The master and slave role crates are thin layers over this: they differ only in which force
//! is local, how it enters the plant, and their safe state, all decided by `Side`.

use nalgebra::Vector2;

use crate::controller::{ControlInputs, Controller, Side};
use crate::plant::Plant;
use crate::safety::Guard;
use crate::scenario::{ArmConfig, Scenario};
use crate::signals::{Bilateral, Health, Kinematics, Telemetry, Trip, Validate};

/// What a restarted robot process resumes from.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ResumeState {
    /// Tip position, m.
    pub x: [f64; 2],
    /// Tip velocity, m/s.
    pub v: [f64; 2],
    /// Estimates.
    pub theta: [f64; 3],
}

/// A simulated robot with its controller.
#[derive(Debug, Clone)]
pub struct Robot {
    side: Side,
    plant: Plant,
    controller: Controller,
    guard: Guard,
    watchdog_ticks: u32,
    safe_damping: f64,
    hold_stiffness: f64,
    /// The last valid remote sample and local force.
    remote: Bilateral,
    local_force: Vector2<f64>,
    /// Consecutive ticks without a valid remote sample / local force.
    silent_remote: u32,
    silent_local: u32,
    /// Consecutive ticks with both inputs valid: recovery waits for `watchdog_ticks` of them,
    /// so that it re-indexes on current samples, not on a backlog.
    fresh: u32,
    /// In the watchdog's safe state; left only when `recover` allows it.
    safe: bool,
    recover: bool,
    /// Offset added to the partner's position since the last recovery (zero until then).
    index: Vector2<f64>,
    /// Where the slave holds in its safe state (set on entry).
    hold: Option<Vector2<f64>>,
    tripped: Option<Trip>,
}

impl Robot {
    /// The robot of `side` in `scenario`, at rest at its start.
    pub fn new(scenario: &Scenario, side: Side) -> Self {
        let (own, other): (&ArmConfig, &ArmConfig) = match side {
            Side::Master => (&scenario.master, &scenario.slave),
            Side::Slave => (&scenario.slave, &scenario.master),
        };
        let period_s = scenario.run.period_s();
        let plant = Plant::new(own.model(), own.q0(), period_s, scenario.run.substeps);
        let start = plant.sense().x;
        // Until the first remote sample, assume the partner at rest at its start.
        let other_start = other.model().forward_kinematics(&other.q0());
        Robot {
            side,
            controller: Controller::new(&scenario.controller, side, period_s),
            guard: Guard::new(&scenario.safety, start),
            watchdog_ticks: scenario.safety.watchdog_ticks,
            safe_damping: scenario.safety.safe_damping,
            hold_stiffness: scenario.safety.hold_stiffness,
            remote: Bilateral {
                kinematics: Kinematics {
                    x: other_start,
                    ..Kinematics::default()
                },
                force: Vector2::zeros(),
                safe: false,
                index: Vector2::zeros(),
            },
            local_force: Vector2::zeros(),
            silent_remote: 0,
            silent_local: 0,
            fresh: 0,
            safe: false,
            recover: scenario.safety.recover,
            index: Vector2::zeros(),
            hold: None,
            tripped: None,
            plant,
        }
    }

    /// A robot resumed by a restarted process from what the run recorded of it: tip `x`, `v`
    /// and estimates `theta`. It starts in its safe state, holding where it is, and re-joins
    /// through the watchdog's recovery, so it never jumps to where its partner went meanwhile.
    pub fn resume(scenario: &Scenario, side: Side, state: &ResumeState) -> Self {
        let mut robot = Robot::new(scenario, side);
        let own = match side {
            Side::Master => &scenario.master,
            Side::Slave => &scenario.slave,
        };
        let model = own.model();
        let x = Vector2::from(state.x);
        if let Some(q) = model.inverse_kinematics(&x, own.q0()[1]) {
            let qd = model
                .jacobian(&q)
                .try_inverse()
                .map_or(Vector2::zeros(), |j_inv| j_inv * Vector2::from(state.v));
            robot.plant =
                Plant::new_at(model, q, qd, scenario.run.period_s(), scenario.run.substeps);
        }
        robot.controller.set_theta(state.theta.into());
        robot.safe = true;
        robot
    }

    /// Step 1 of a tick: the tip as sensed, `x(k), v(k), a(k)`.
    pub fn sense(&self) -> Kinematics {
        self.plant.sense()
    }

    /// Step 3 of a tick: takes the local force sensor's reading for tick `k` (`f_h` at the
    /// master, `f_e` at the slave; `None` keeps the last one) and returns the channel sample
    /// for the other robot.
    pub fn measure_force(&mut self, local_force: Option<Vector2<f64>>) -> Bilateral {
        // Validated here too: a robot must hold whatever reaches it, not only what a link passed.
        match local_force.filter(Validate::is_valid) {
            Some(f) => {
                self.local_force = f;
                self.silent_local = 0;
            }
            None => self.silent_local = self.silent_local.saturating_add(1),
        }
        Bilateral {
            kinematics: self.plant.sense(),
            force: self.local_force,
            // Only its own state: a partner-induced safe state must not echo back, or neither
            // side could ever recover.
            safe: self.safe || self.tripped.is_some(),
            index: self.index,
        }
    }

    /// Step 4 of a tick: control from the tick-`k` inputs, then integrate to `k+1`. `remote` is
    /// the other robot's sample for tick `k` (after any injected delay); `None` means nothing
    /// valid arrived, and the last one is kept. Returns the telemetry of tick `k`.
    pub fn step(&mut self, remote: Option<Bilateral>) -> Telemetry {
        let local = self.plant.sense();
        let (q, qd) = (self.plant.q(), self.plant.qd());
        match remote.filter(Validate::is_valid) {
            Some(remote) => {
                self.remote = remote;
                self.silent_remote = 0;
            }
            None => self.silent_remote = self.silent_remote.saturating_add(1),
        }
        // The watchdog: a side silent or invalid for `watchdog_ticks` puts the robot in its
        // safe state; it leaves only when the scenario allows recovery and both sides are back.
        self.fresh = if self.silent_remote == 0 && self.silent_local == 0 {
            self.fresh.saturating_add(1)
        } else {
            0
        };
        if self.silent_remote >= self.watchdog_ticks || self.silent_local >= self.watchdog_ticks {
            self.safe = true;
        } else if self.safe && self.recover && self.fresh >= self.watchdog_ticks {
            // Re-index, as after a clutch: track the partner's motion from here on rather than
            // lunge to where it went meanwhile. The master sets the offset; the slave follows
            // it, and only once the master has recovered, so both see the same error.
            match self.side {
                Side::Master => {
                    self.safe = false;
                    self.index = local.x - self.remote.kinematics.x;
                }
                Side::Slave if !self.remote.safe => self.safe = false,
                Side::Slave => {}
            }
            if !self.safe {
                self.hold = None;
            }
        }
        if self.side == Side::Slave {
            self.index = -self.remote.index;
        }
        if self.tripped.is_none() {
            self.tripped = self
                .guard
                .check(&q, &local, &(self.remote.kinematics.x + self.index));
        }
        let theta = self.controller.theta();
        // A partner in its safe state is not tracked either.
        let safe = self.tripped.is_some() || self.safe || self.remote.safe;
        let mut command = if safe {
            self.safe_command(&local)
        } else {
            self.controller.command(&ControlInputs {
                q,
                qd,
                local,
                remote: Kinematics {
                    x: self.remote.kinematics.x + self.index,
                    ..self.remote.kinematics
                },
                local_force: self.local_force,
                remote_force: self.remote.force,
            })
        };
        if !command.iter().all(|f| f.is_finite()) {
            self.tripped = Some(Trip::NonFinite);
            command = self.safe_command(&local);
            if !command.iter().all(|f| f.is_finite()) {
                // The plant itself is gone (a simulated one can be): command nothing at all.
                command = Vector2::zeros();
            }
        }
        // The plant feels the command plus the local contact: f_m + f_h, or f_s - f_e.
        let external = match self.side {
            Side::Master => self.local_force,
            Side::Slave => -self.local_force,
        };
        self.plant.advance(&(command + external));
        let health = match self.tripped {
            Some(trip) => Health::Tripped(trip),
            None if safe => Health::SafeState,
            None => Health::Nominal,
        };
        Telemetry {
            command,
            theta,
            health,
        }
    }

    /// The safe state: the master applies only damping; the slave holds where it entered,
    /// pushing back the last measured contact force so that the environment cannot move it.
    fn safe_command(&mut self, local: &Kinematics) -> Vector2<f64> {
        let damping = -local.v * self.safe_damping;
        match self.side {
            Side::Master => damping,
            Side::Slave => {
                let hold = *self.hold.get_or_insert(local.x);
                (hold - local.x) * self.hold_stiffness + damping + self.local_force
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Found by the `sample` fuzz target: a force so large that the plant's state overflows
    /// must not make the robot command NaN.
    #[test]
    fn a_blown_up_plant_commands_nothing_rather_than_nan() {
        let scenario = Scenario::paper();
        let mut robot = Robot::new(&scenario, Side::Master);
        robot.plant.advance(&Vector2::new(1e300, -1e300));
        for _ in 0..3 {
            robot.measure_force(Some(Vector2::new(1.0, 0.0)));
            let t = robot.step(None);
            assert!(t.command.iter().all(|f| f.is_finite()), "{t:?}");
            assert_eq!(t.health, Health::Tripped(Trip::NonFinite));
        }
    }

    #[test]
    fn invalid_inputs_count_as_silence() {
        let scenario = Scenario::paper();
        let mut robot = Robot::new(&scenario, Side::Slave);
        for _ in 0..scenario.safety.watchdog_ticks {
            robot.measure_force(Some(Vector2::new(f64::NAN, 0.0)));
            robot.step(None);
        }
        assert_eq!(robot.step(None).health, Health::SafeState);
    }
}
