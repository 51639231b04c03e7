//! What both robots share in a tick: the arm (plant and controller, `body`), safety guard and
//! watchdog.
//!
//! The master and slave crates own their side's rules (how they re-index after a recovery, what
//! offset they send, their safe state, which way the local contact pushes) and hand them to
//! `Robot::step` as a `SideRules`.

use nalgebra::Vector2;

use crate::body::{ArmSetup, Body, BodyInputs};
use crate::controller::Side;
use crate::gains::{ControllerConfig, ControllerKind, Mediation, Passivity};
use crate::joint_plant::JointPlant;
use crate::link::Arrival;
use crate::mediation::{ContactEstimator, MediationConfig, ModelRenderer, hold_back};
use crate::passivity::Tdpa;
use crate::plant::Plant;
use crate::safety::{Guard, SafetyConfig};
use crate::signals::{
    Bilateral, ContactEstimate, Health, JointState, Kinematics, PassivityReport, TaskVector,
    Telemetry, Trip, Validate, tip_damping, translation,
};

/// The constant facts a robot is built from.
#[derive(Debug, Clone)]
pub struct RobotSetup {
    /// Which side it is on.
    pub side: Side,
    /// Its arm, with its true model and start.
    pub arm: ArmSetup,
    /// Where the partner's tip starts, m: assumed until the first remote sample.
    pub partner_start: TaskVector,
    /// The tick period `T`, s.
    pub period_s: f64,
    /// RK4 steps per tick.
    pub substeps: u32,
    /// Controller kind and gains (a chain's own gains are in its `ArmSetup`).
    pub controller: ControllerConfig,
    /// Guard, watchdog and safe states.
    pub safety: SafetyConfig,
    /// The contact estimator's and renderer's settings (used with `controller.mediation`).
    pub mediation: MediationConfig,
    /// The bound of the delay on the channel from the partner, ticks
    /// (`Scenario::delay_bound_ticks`): how far back the guard keeps this robot's own tip, to
    /// compare the partner's samples with where this robot was when they were published.
    pub partner_delay_ticks: u64,
}

/// What a restarted robot process resumes from.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ResumeState {
    /// Tip position, m.
    pub x: [f64; 2],
    /// Tip velocity, m/s.
    pub v: [f64; 2],
    /// Estimates.
    pub theta: [f64; 3],
    /// A URDF arm's joints: how many entries of `q` hold one (0 for the planar arm).
    pub joints: usize,
    /// A URDF arm's `q`, rad (m for a prismatic joint), root first: where it resumes, at rest.
    pub q: [f64; crate::signals::MAX_JOINTS],
}

/// The rules in which master and slave differ, implemented by their crates.
pub trait SideRules {
    /// The watchdog allows recovery and both inputs are back: whether to leave the safe state
    /// now. `local` is this tick's tip, `remote` the partner's last valid sample.
    fn may_recover(&mut self, local: &Kinematics, remote: &Bilateral) -> bool;
    /// The safe state was left.
    fn left_safe_state(&mut self);
    /// The offset added to the partner's position this tick, m.
    fn index(&mut self, remote: &Bilateral) -> TaskVector;
    /// The offset this robot sends its partner, m.
    fn sent_index(&self) -> TaskVector;
    /// The command of the safe state; `damping` is `-B_safe v(k)` on the tip's translation
    /// (`tip_damping`), `local_force` the last
    /// valid local force.
    fn safe_command(
        &mut self,
        local: &Kinematics,
        local_force: &TaskVector,
        damping: TaskVector,
    ) -> TaskVector;
    /// The force the local contact applies to the plant, from the local force measured.
    fn contact_force(&self, local_force: &TaskVector) -> TaskVector;
}

/// A simulated robot with its controller.
#[derive(Debug, Clone)]
pub struct Robot {
    body: Body,
    guard: Guard,
    watchdog_ticks: u64,
    safe_damping: f64,
    /// The last valid remote sample and local force.
    remote: Bilateral,
    local_force: TaskVector,
    /// Ticks by which the held remote sample / local force is older than its channel's
    /// configured delay.
    silent_remote: u64,
    silent_local: u64,
    /// Consecutive ticks with both inputs valid: recovery waits for `watchdog_ticks` of them,
    /// so that it re-indexes on current samples, not on a backlog.
    fresh: u64,
    /// In the watchdog's safe state; left only when `recover` allows it.
    safe: bool,
    recover: bool,
    tripped: Option<Trip>,
    /// The passivity layer around the bilateral channel (`controller.passivity`).
    passivity: Option<Tdpa>,
    /// Model-mediated teleoperation's half on this side (`controller.mediation`).
    mediation: Option<Mediating>,
}

/// Each side's half of model-mediated teleoperation (docs/mediation.md).
#[derive(Debug, Clone)]
enum Mediating {
    /// The slave estimates the contact it touches from its own tip and `f_e`.
    Estimate(ContactEstimator),
    /// The master renders the newest valid estimate that reached it.
    Render {
        renderer: ModelRenderer,
        held: ContactEstimate,
    },
}

impl Robot {
    /// The robot of `setup`, at rest at its start.
    pub fn new(setup: &RobotSetup) -> Self {
        let mediated = setup.controller.mediation == Mediation::Model;
        // A mediated slave tracks the delayed master with gains of its own (docs/mediation.md).
        let controller = match (mediated, setup.side) {
            (true, Side::Slave) => ControllerConfig {
                ksp: setup.mediation.tracking_kp,
                ksv: setup.mediation.tracking_kv,
                ..setup.controller.clone()
            },
            _ => setup.controller.clone(),
        };
        let body = Body::new(
            &setup.arm,
            &controller,
            setup.side,
            setup.period_s,
            setup.substeps,
            setup.safety.min_abs_sin_q2,
        );
        let start = body.sense().x;
        Robot {
            // Both robots, with or without the passivity layer: each compares the partner's
            // sample with its own tip of the sample's tick, which a delay does not set apart.
            guard: Guard::new(&setup.safety, start, setup.partner_delay_ticks),
            watchdog_ticks: u64::from(setup.safety.watchdog_ticks),
            safe_damping: setup.safety.safe_damping,
            remote: Bilateral {
                kinematics: Kinematics {
                    x: setup.partner_start,
                    ..Kinematics::default()
                },
                force: TaskVector::zeros(),
                safe: false,
                index: TaskVector::zeros(),
                energy: Default::default(),
                rendering: false,
            },
            local_force: TaskVector::zeros(),
            silent_remote: 0,
            silent_local: 0,
            fresh: 0,
            safe: false,
            recover: setup.safety.recover,
            tripped: None,
            passivity: match setup.controller.passivity {
                Passivity::Off => None,
                Passivity::Tdpa => Some(Tdpa::new(
                    setup.side,
                    setup.period_s,
                    setup.controller.kind == ControllerKind::Proposed,
                    setup.controller.passivity_reserve_j,
                )),
            },
            mediation: match (setup.controller.mediation, setup.side) {
                (Mediation::Off, _) => None,
                (Mediation::Model, Side::Slave) => {
                    Some(Mediating::Estimate(ContactEstimator::new(setup.mediation)))
                }
                (Mediation::Model, Side::Master) => Some(Mediating::Render {
                    renderer: ModelRenderer::new(setup.mediation),
                    held: None,
                }),
            },
            body,
        }
    }

    /// A robot resumed by a restarted process from what the run recorded of it: tip `x`, `v`
    /// and estimates `theta`. It starts in its safe state, holding where it is, and re-joins
    /// through the watchdog's recovery, so it never jumps to where its partner went meanwhile.
    ///
    /// A chain arm resumes at the joints recorded (`state.q`), at rest, with `π̂(0)`, in its safe
    /// state all the same; a state without its joints leaves it at its start.
    pub fn resume(setup: &RobotSetup, state: &ResumeState) -> Self {
        let mut robot = Robot::new(setup);
        if let (ArmSetup::Planar { model, q0 }, Some(body)) = (&setup.arm, robot.body.planar_mut())
        {
            let x = Vector2::new(state.x[0], state.x[1]);
            if let Some(q) = model.inverse_kinematics(&x, q0[1]) {
                let qd = model
                    .jacobian(&q)
                    .try_inverse()
                    .map_or(Vector2::zeros(), |j_inv| {
                        j_inv * Vector2::new(state.v[0], state.v[1])
                    });
                *body.plant_mut() = Plant::new_at(*model, q, qd, setup.period_s, setup.substeps);
            }
            body.controller_mut().set_theta(state.theta.into());
        }
        // A chain resumes where it was, at rest (its speed died with the process), with the
        // estimates it started from: the recording keeps a body's mass, not its ten parameters.
        if let (ArmSetup::Chain(chain), Some(plant)) = (&setup.arm, robot.body.chain_plant_mut())
            && state.joints == chain.chain.dof()
        {
            plant.reset_to(&state.q[..state.joints]);
        }
        robot.safe = true;
        robot
    }

    /// The passivity layer, when `controller.passivity` has one.
    pub fn passivity(&self) -> Option<&Tdpa> {
        self.passivity.as_ref()
    }

    /// Step 1 of a tick: the tip as sensed, `x(k), v(k), a(k)`.
    pub fn sense(&self) -> Kinematics {
        self.body.sense()
    }

    /// Step 3 of a tick: takes what the local force sensor's channel holds at tick `k` (`f_h`
    /// at the master, `f_e` at the slave; no new sample keeps the last one) and returns the
    /// channel sample for the other robot, carrying `index`.
    pub fn measure_force(
        &mut self,
        local_force: Arrival<TaskVector>,
        index: TaskVector,
    ) -> Bilateral {
        let tip = self.body.sense();
        // Validated here too: a robot must hold whatever reaches it, not only what a link passed.
        self.silent_local = match local_force.sample {
            Some(f) if f.is_valid() => {
                self.local_force = f;
                if let Some(Mediating::Estimate(estimator)) = &mut self.mediation {
                    estimator.update(&translation(&tip.x), &translation(&tip.v), &translation(&f));
                }
                local_force.overdue
            }
            Some(_) => self.silent_local.saturating_add(1),
            None => local_force.overdue,
        };
        Bilateral {
            kinematics: tip,
            force: self.local_force,
            // Only its own state: a partner-induced safe state must not echo back, or neither
            // side could ever recover.
            safe: self.safe || self.tripped.is_some(),
            index,
            energy: self.passivity.as_ref().map(Tdpa::sent).unwrap_or_default(),
            rendering: self.renderer().is_some_and(ModelRenderer::renders_offer),
        }
    }

    /// Step 3 at the slave with mediation: its contact estimate for `slave/contact`, after this
    /// tick's `f_e` (`None` before a contact, and from a robot that estimates nothing).
    pub fn contact_estimate(&self) -> ContactEstimate {
        match &self.mediation {
            Some(Mediating::Estimate(estimator)) => estimator.model(),
            _ => None,
        }
    }

    /// Before step 4 at the master with mediation: what `slave/contact` holds at tick `k`. A
    /// valid estimate replaces the held one (the renderer decides when it may be felt); an
    /// invalid one is ignored, and no new one keeps the last.
    pub fn take_contact(&mut self, contact: Arrival<ContactEstimate>) {
        if let (Some(Mediating::Render { held, .. }), Some(estimate)) =
            (&mut self.mediation, contact.sample)
            && estimate.is_valid()
        {
            *held = estimate;
        }
    }

    /// The renderer's state, at a master with mediation.
    pub fn renderer(&self) -> Option<&ModelRenderer> {
        match &self.mediation {
            Some(Mediating::Render { renderer, .. }) => Some(renderer),
            _ => None,
        }
    }

    /// Step 0 of a tick of a robot whose arm a driver moves (docs/drivers.md): what the driver's
    /// channel holds at tick `k`, read into the plant before anything senses the tip. A state
    /// refused or missing leaves the arm where the last one put it and counts toward the
    /// driver's watchdog. A simulated arm has no driver: nothing is read.
    pub fn read_plant(&mut self, state: Arrival<JointState>) {
        if let Some(JointPlant::Driven(arm)) = self.body.chain_plant_mut() {
            arm.take(state);
        }
    }

    /// Driver states refused so far (0 for a simulated arm).
    pub fn plant_refused(&self) -> u64 {
        match self.body.chain_plant() {
            Some(JointPlant::Driven(arm)) => arm.refused,
            _ => 0,
        }
    }

    /// The driven arm's command of this tick, after `step`: its torques, the runtime's contact
    /// wrench on the tip, and the torque entries the efforts have clamped so far; `None` for a
    /// simulated arm.
    pub fn plant_command(&self) -> Option<(&[f64], TaskVector, u64)> {
        match self.body.chain_plant() {
            Some(JointPlant::Driven(arm)) => {
                Some((arm.command(), *arm.wrench(), self.body.clamped()))
            }
            _ => None,
        }
    }

    /// Step 4 of a tick: control from the tick-`k` inputs, then integrate to `k+1`. `remote` is
    /// what the other robot's channel holds at tick `k` (docs/delay.md §1): a new sample, or none
    /// (the last valid one is kept), with its age. Returns the telemetry of tick `k`.
    pub fn step(&mut self, remote: Arrival<Bilateral>, rules: &mut impl SideRules) -> Telemetry {
        let local = self.body.sense();
        // The link's age of the sample held: what this tick knows of the delay.
        let age = remote.age;
        self.silent_remote = match remote.sample {
            Some(sample) if sample.is_valid() => {
                self.remote = sample;
                remote.overdue
            }
            Some(_) => self.silent_remote.saturating_add(1),
            None => remote.overdue,
        };
        // The watchdog: a side whose held sample is older than its configured delay by
        // `watchdog_ticks` puts the robot in its safe state; it leaves only when the scenario
        // allows recovery and both sides are back.
        // A driven arm's driver has a budget of its own (`driver.watchdog_ticks`).
        let plant_overdue = self.body.plant_overdue();
        self.fresh = if self.silent_remote == 0 && self.silent_local == 0 && !plant_overdue {
            self.fresh.saturating_add(1)
        } else {
            0
        };
        if self.silent_remote >= self.watchdog_ticks
            || self.silent_local >= self.watchdog_ticks
            || plant_overdue
        {
            self.safe = true;
        } else if self.safe
            && self.recover
            && self.fresh >= self.watchdog_ticks
            && rules.may_recover(&local, &self.remote)
        {
            self.safe = false;
            rules.left_safe_state();
        }
        let index = rules.index(&self.remote);
        if self.tripped.is_none() {
            // The sample held, at its age: what the controller is fed (before any passivity
            // layer), aligned with this robot's own tip of then.
            let partner_x = self.remote.kinematics.x + index;
            let limit = self.body.limit();
            self.tripped = self
                .guard
                .check(self.body.q(), limit, &local, &partner_x, age);
        }
        let theta = self.body.theta();
        // q(k) and the estimates this tick's control uses, as `theta`; the torques are added
        // once the body has commanded them.
        let arm = self.body.report();
        // A partner in its safe state is not tracked either.
        let safe = self.tripped.is_some() || self.safe || self.remote.safe;
        let damping = tip_damping(&local.v, self.safe_damping);
        let mut extra = TaskVector::zeros();
        let mut mediated_force = None;
        let mut command = if safe {
            self.body.rest();
            rules.safe_command(&local, &self.local_force, damping)
        } else {
            // The layer stands between the channel and the controller: the controller sees the
            // passivated remote signals, never the raw ones (docs/passivity.md). Mediation
            // takes its place (docs/mediation.md §4): no force crosses the channel then.
            let (remote, remote_force) = match (&mut self.mediation, &mut self.passivity) {
                (Some(Mediating::Render { renderer, held }), _) => {
                    // The master's own tip in the slave's frame meets the model; (5) with the
                    // partner where this robot is, at rest, and the hand's force taken as the
                    // rendered one leaves `f_m = Ĉ v_m − f̂_e`: the actuator renders the
                    // model to the hand (an impedance display), its own dynamics cancelled as
                    // in (5).
                    let x = local.x - index;
                    renderer.offer(*held, &translation(&x));
                    let f = renderer.force(&translation(&x), &translation(&local.v));
                    let rendered = TaskVector::new(f.x, f.y, f.z, 0.0, 0.0, 0.0);
                    mediated_force = Some(rendered);
                    let own = Kinematics {
                        x,
                        v: local.v,
                        a: TaskVector::zeros(),
                    };
                    (own, rendered)
                }
                // The slave tracks the (delayed) master with no force coupling: Δf = 0 in (6),
                // but not into a contact the hand did not feel (docs/mediation.md §4).
                (Some(Mediating::Estimate(estimator)), _) => {
                    let mut reference = self.remote.kinematics;
                    if !self.remote.rendering
                        && let Some(model) = estimator.confident_model()
                    {
                        hold_back(&model, &mut reference, index, &self.remote.force);
                    }
                    (reference, self.remote.force)
                }
                (None, Some(layer)) => {
                    let p = layer.step(&local, &self.local_force, &self.remote, age);
                    extra = p.damping;
                    let uncoupled = Kinematics {
                        x: local.x - index,
                        ..local
                    };
                    (p.kinematics.unwrap_or(uncoupled), p.force)
                }
                (None, None) => (self.remote.kinematics, self.remote.force),
            };
            self.body.command(&BodyInputs {
                local,
                remote: Kinematics {
                    x: remote.x + index,
                    ..remote
                },
                local_force: mediated_force.unwrap_or(self.local_force),
                remote_force,
                remote_age: age,
            }) + extra
        };
        if !(command.iter().all(|f| f.is_finite()) && self.body.torques_finite()) {
            self.tripped = Some(Trip::NonFinite);
            self.body.rest();
            command = rules.safe_command(&local, &self.local_force, damping);
            if !command.iter().all(|f| f.is_finite()) {
                // The plant itself is gone (a simulated one can be): command nothing at all.
                command = TaskVector::zeros();
            }
        }
        self.body
            .advance(&(command + rules.contact_force(&self.local_force)));
        let health = match self.tripped {
            Some(trip) => Health::Tripped(trip),
            None if safe => Health::SafeState,
            None => Health::Nominal,
        };
        Telemetry {
            // What the robot commands at the tip: the wrench and, for a chain, what its joint
            // torques amount to there (`f_m`, `f_s` of the trace).
            command: self.body.recorded_command(command),
            theta,
            health,
            passivity: self
                .passivity
                .as_ref()
                .map_or(PassivityReport::default(), Tdpa::report),
            arm: self.body.with_torques(arm),
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    fn xy(x: f64, y: f64) -> TaskVector {
        from_planar(&Vector2::new(x, y))
    }
    use crate::arm::ArmModel;
    use crate::gains::{ControllerConfig, ControllerKind, Passivity};
    use crate::signals::from_planar;

    /// The simplest side: damping-only safe state, no re-indexing; the plant feels the local
    /// force times the sign (`+f_h` at a master, `−f_e` at a slave). Other modules' tests use it.
    pub(crate) struct Plain(pub f64);

    impl SideRules for Plain {
        fn may_recover(&mut self, _: &Kinematics, _: &Bilateral) -> bool {
            true
        }
        fn left_safe_state(&mut self) {}
        fn index(&mut self, _: &Bilateral) -> TaskVector {
            TaskVector::zeros()
        }
        fn sent_index(&self) -> TaskVector {
            TaskVector::zeros()
        }
        fn safe_command(
            &mut self,
            _: &Kinematics,
            _: &TaskVector,
            damping: TaskVector,
        ) -> TaskVector {
            damping
        }
        fn contact_force(&self, f: &TaskVector) -> TaskVector {
            *f * self.0
        }
    }

    fn setup() -> RobotSetup {
        let arm = ArmModel::PAPER;
        let q0 = Vector2::new(30f64.to_radians(), 135f64.to_radians());
        RobotSetup {
            side: Side::Master,
            arm: ArmSetup::Planar { model: arm, q0 },
            partner_start: from_planar(&arm.forward_kinematics(&q0)),
            period_s: 0.001,
            substeps: 4,
            controller: ControllerConfig::default(),
            safety: SafetyConfig::default(),
            mediation: crate::mediation::MediationConfig::default(),
            partner_delay_ticks: 0,
        }
    }

    /// Found by the `sample` fuzz target: a force so large that the plant's state overflows
    /// must not make the robot command NaN.
    #[test]
    fn a_blown_up_plant_commands_nothing_rather_than_nan() {
        let mut robot = Robot::new(&setup());
        robot
            .body
            .planar_mut()
            .unwrap()
            .plant_mut()
            .advance(&Vector2::new(1e300, -1e300));
        for _ in 0..3 {
            robot.measure_force(Arrival::fresh(xy(1.0, 0.0)), TaskVector::zeros());
            let t = robot.step(Arrival::silent_for(1), &mut Plain(1.0));
            assert!(t.command.iter().all(|f| f.is_finite()), "{t:?}");
            assert_eq!(t.health, Health::Tripped(Trip::NonFinite));
        }
    }

    #[test]
    fn both_robots_check_divergence_with_and_without_the_passivity_layer() {
        for side in [Side::Master, Side::Slave] {
            for passivity in [Passivity::Off, Passivity::Tdpa] {
                for kind in [
                    ControllerKind::Proposed,
                    ControllerKind::Baseline,
                    ControllerKind::Pd,
                ] {
                    let mut setup = setup();
                    setup.side = side;
                    setup.controller.passivity = passivity;
                    setup.controller.kind = kind;
                    let mut robot = Robot::new(&setup);
                    // A fresh partner sample farther than allowed.
                    let off = xy(0.0, 1.5 * setup.safety.max_position_error);
                    let far = Bilateral {
                        kinematics: Kinematics {
                            x: robot.sense().x + off,
                            ..Kinematics::default()
                        },
                        ..Bilateral::default()
                    };
                    robot.measure_force(Arrival::fresh(TaskVector::zeros()), TaskVector::zeros());
                    let health = robot.step(Arrival::fresh(far), &mut Plain(1.0)).health;
                    assert_eq!(
                        health,
                        Health::Tripped(Trip::Divergence),
                        "{side:?}, {passivity:?}, {kind:?}"
                    );
                }
            }
        }
    }

    /// Runs a P+d robot pushed by `push` for `ticks` ticks against a partner that is always
    /// where this robot was (plus `offset`), its samples `delay` ticks old; returns the health of
    /// the last tick (the first that was not nominal).
    fn against_its_own_past(
        setup: &RobotSetup,
        delay: u64,
        offset: TaskVector,
        push: TaskVector,
        ticks: u64,
    ) -> (u64, Health) {
        let mut robot = Robot::new(setup);
        let mut past = Vec::new();
        for k in 0..ticks {
            past.push(robot.sense());
            robot.measure_force(Arrival::fresh(push), TaskVector::zeros());
            let published = k.saturating_sub(delay);
            let then = past[published as usize];
            let held = Bilateral {
                kinematics: Kinematics {
                    x: then.x + offset,
                    ..then
                },
                ..Bilateral::default()
            };
            let arrival = Arrival {
                sample: Some(held),
                age: k - published,
                overdue: 0,
            };
            let health = robot.step(arrival, &mut Plain(1.0)).health;
            if health != Health::Nominal {
                return (k, health);
            }
        }
        (ticks, Health::Nominal)
    }

    /// A P+d robot soft enough that a push moves it some 9 cm/s against a partner that
    /// follows it exactly, and a divergence limit of 5 mm.
    fn pd_setup(delay_ticks: u64) -> RobotSetup {
        let mut setup = setup();
        setup.controller.kind = ControllerKind::Pd;
        (setup.controller.pd_kp, setup.controller.pd_damping) = (100.0, 100.0);
        setup.safety.max_position_error = 0.005;
        setup.partner_delay_ticks = delay_ticks;
        setup
    }

    #[test]
    fn a_delay_alone_does_not_trip_the_divergence_check() {
        let setup = pd_setup(100);
        let push = xy(10.0, 0.0);
        // The robot moves well over 5 mm in 100 ms, so its tip now is far from the sample it
        // holds; but the partner was exactly where the robot was when it sent it.
        let (k, health) = against_its_own_past(&setup, 100, TaskVector::zeros(), push, 1000);
        assert_eq!((k, health), (1000, Health::Nominal));
    }

    #[test]
    fn under_delay_a_partner_away_from_where_this_robot_was_trips_the_divergence_check() {
        let setup = pd_setup(100);
        let off = xy(0.0, 0.006);
        let (_, health) = against_its_own_past(&setup, 100, off, TaskVector::zeros(), 1000);
        assert_eq!(health, Health::Tripped(Trip::Divergence));
    }

    #[test]
    fn a_silent_partner_leaves_the_robot_in_its_safe_state_not_tripped_as_diverged() {
        let mut setup = setup();
        setup.safety.max_position_error = 0.005;
        let mut robot = Robot::new(&setup);
        let mut health = Health::Nominal;
        for k in 0..500u64 {
            robot.measure_force(Arrival::fresh(xy(2.0, 0.0)), TaskVector::zeros());
            let arrival = if k == 0 {
                Arrival::fresh(Bilateral {
                    kinematics: robot.sense(),
                    ..Bilateral::default()
                })
            } else {
                Arrival {
                    sample: None,
                    age: k,
                    overdue: k,
                }
            };
            health = robot.step(arrival, &mut Plain(1.0)).health;
        }
        // The hand moved on while its partner was silent: the watchdog's business, not a
        // divergence (recovery re-indexes from wherever the robots are then).
        assert!((robot.sense().x - setup.partner_start).norm() > 0.005);
        assert_eq!(health, Health::SafeState);
    }

    /// With mediation the master renders the slave's estimate at its own tip, whatever the
    /// slave's sample says of the slave: at rest 2 mm inside a 10 kN/m plane it commands the
    /// plane's 20 N against the hand, and nothing once the estimate is unsure.
    #[test]
    fn a_mediated_master_renders_the_estimate_at_its_own_tip() {
        let mut setup = setup();
        setup.controller.mediation = Mediation::Model;
        let mut robot = Robot::new(&setup);
        let tip = translation(&robot.sense().x);
        let plane = |confidence| {
            Some(crate::mediation::PlaneModel {
                normal: nalgebra::Vector3::x(),
                offset: tip.x - 0.002,
                stiffness: 10_000.0,
                damping: 50.0,
                confidence,
            })
        };
        // The slave far away: no coupling to it under mediation.
        let far = Bilateral {
            kinematics: Kinematics {
                x: robot.sense().x + xy(0.0, 0.05),
                ..Kinematics::default()
            },
            ..Bilateral::default()
        };
        robot.measure_force(Arrival::fresh(TaskVector::zeros()), TaskVector::zeros());
        robot.take_contact(Arrival::fresh(plane(0.9)));
        let t = robot.step(Arrival::fresh(far), &mut Plain(1.0));
        assert_eq!(t.health, Health::Nominal);
        assert!((t.command - xy(-20.0, 0.0)).norm() < 1e-9, "{}", t.command);
        assert!(robot.renderer().unwrap().rendered().is_some());
        // An unsure estimate is free space; the switch back releases the spring's energy.
        robot.measure_force(Arrival::fresh(TaskVector::zeros()), TaskVector::zeros());
        robot.take_contact(Arrival::fresh(plane(0.1)));
        let t = robot.step(Arrival::fresh(far), &mut Plain(1.0));
        assert!(t.command.norm() < 1e-3, "{}", t.command);
    }

    #[test]
    fn a_silent_partner_puts_the_robot_in_its_safe_state_after_watchdog_ticks() {
        let setup = setup();
        let mut robot = Robot::new(&setup);
        for k in 1..=setup.safety.watchdog_ticks {
            robot.measure_force(Arrival::fresh(TaskVector::zeros()), TaskVector::zeros());
            let health = robot
                .step(Arrival::silent_for(k.into()), &mut Plain(1.0))
                .health;
            let want = if k < setup.safety.watchdog_ticks {
                Health::Nominal
            } else {
                Health::SafeState
            };
            assert_eq!(health, want, "tick {k}");
        }
    }
}
