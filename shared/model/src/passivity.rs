//! The time-domain passivity layer (`controller.passivity = "tdpa"`), mapped as in
//! docs/passivity.md §2–§3: the position–force two-port of the four channels (master velocity
//! forward, `f_e` back) observed and passivated at both ends, with drift compensation; the
//! 4-channel rest only while fresh. The equation labels (P1)–(P12) below are that page's.

use crate::controller::Side;
use crate::signals::{
    Bilateral, Kinematics, PassivityReport, SentEnergy, TaskVector, tip_damping, translation,
};

/// Drift compensation gain `K_δ` of (P9), 1/s: the virtual master returns to the master position
/// received with this rate, as far as the port's energy allows.
pub const DRIFT_GAIN: f64 = 2.0;
/// Largest drift-compensation speed of (P9), m/s: a large drift returns slowly, not in a lunge.
pub const DRIFT_SPEED: f64 = 0.05;
/// A remote sample at most this many ticks old is fresh (P11): 4-channel operation. Above it
/// the 4-channel's remote acceleration and force feed-through are passed no more.
pub const FRESH_TICKS: u64 = 3;
/// The master's local damping while its samples are old (P12), N·s/m: with no kinematic
/// coupling left, the hand must meet some impedance before the environment's force is back.
pub const MASTER_DAMPING: f64 = 200.0;
/// Below this `|v|²` (m²/s²) or `|f|²` (N²) a port's passivity controller does not divide by it
/// (P5–P6): it switches the port's output off instead, which outputs no energy either.
pub const GUARD: f64 = 1e-24;

/// The velocity that returns a drift `δ` to zero, `−sat(K_δ δ)` of (P9): at the gain
/// `DRIFT_GAIN`, shortened to `DRIFT_SPEED` by the Euclidean norm when it is faster. Also how
/// the master's re-indexing offset returns after a recovery.
pub fn drift_return(drift: &TaskVector) -> TaskVector {
    let mut back = -drift * DRIFT_GAIN;
    let speed = back.norm();
    if speed > DRIFT_SPEED {
        back *= DRIFT_SPEED / speed;
    }
    back
}

/// The energies of one port, J (P1–P2, P13).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PortEnergy {
    /// The reserve (P13): the initial credit, plus what this robot's own damper absorbed (P14).
    /// The port may output this much beyond what the other end reported putting in.
    pub reserve: f64,
    /// `E_in(k) = T Σ max(P, 0)`: what entered the network here.
    pub input: f64,
    /// `E_out(k) = T Σ max(−P, 0)` of the power after the passivity controller: what left it
    /// here, the dissipated energy booked against it.
    pub output: f64,
    /// What the passivity controller dissipated here so far.
    pub dissipated: f64,
}

/// What one port's observer and passivity controller did in a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PortStep {
    /// The port's output signal after the passivity controller (a force or a velocity).
    pub output: TaskVector,
    /// `E_obs(k)` after the passivity controller, J (P4).
    pub observed: f64,
    /// The energy dissipated in this tick, J.
    pub dissipated: f64,
}

impl PortEnergy {
    /// One tick of a port whose network output is `out` and whose conjugate, set by the
    /// termination, is `conjugate`; the power `P = out·conjugate` is positive into the network
    /// (P3). `remote_input` is the newest `E_in` of the two-port's other end held (P4), to which
    /// the port's reserve is added (P13). A deficit
    /// is dissipated exactly by `out ← out + γ conjugate`, `γ = −E_obs / (T |conjugate|²)`: the
    /// `α` of a force output (P5) and the `β` of a velocity output (P6).
    pub fn step(
        &mut self,
        remote_input: f64,
        out: TaskVector,
        conjugate: TaskVector,
        period_s: f64,
    ) -> PortStep {
        let power = out.dot(&conjugate);
        let available = remote_input + self.reserve;
        let observed = available - self.output - period_s * (-power).max(0.0);
        let (out, dissipated) = if observed >= 0.0 {
            (out, 0.0)
        } else {
            let norm2 = conjugate.norm_squared();
            if norm2 > GUARD {
                let gamma = -observed / (period_s * norm2);
                (out + conjugate * gamma, -observed)
            } else {
                // |P| ≤ |out| |conjugate|: a vanishing conjugate leaves nothing worth dividing
                // by; switching the output off outputs no energy at all.
                (TaskVector::zeros(), period_s * (-power).max(0.0))
            }
        };
        let power = out.dot(&conjugate);
        self.input += period_s * power.max(0.0);
        self.output += period_s * (-power).max(0.0);
        self.dissipated += dissipated;
        PortStep {
            output: out,
            observed: available - self.output,
            dissipated,
        }
    }
}

/// The remote sample as the controller may use it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Passivated {
    /// The virtual remote tip `x̃, ṽ, ã` (P8–P10); `None`: no kinematic coupling, the
    /// controller takes the local tip for the remote one (P12).
    pub kinematics: Option<Kinematics>,
    /// The remote force as passed on, N (P5, P11).
    pub force: TaskVector,
    /// A local damping force to add to the command, N (P12).
    pub damping: TaskVector,
}

/// The layer at one robot: its end of the position–force two-port and the drift of the virtual
/// master (at the slave).
#[derive(Debug, Clone)]
pub struct Tdpa {
    side: Side,
    period_s: f64,
    /// Whether the controller feeds remote accelerations and forces through (the proposed
    /// 4-channel), which only fresh samples may drive (P11–P12).
    four_channel: bool,
    /// The port: force output `f̃_e` against `v_m` at the master, velocity output `ṽ_m` against
    /// `−f_e` at the slave.
    port: PortEnergy,
    /// The newest remote `E_in` held (it only grows, so the largest is the newest).
    remote_input: f64,
    /// `δ(k) = x̃_m(k) − x_m(k)` at the slave, m (P8).
    drift: TaskVector,
    /// `c(k−1) = ṽ_m(k−1) − v_m(k−1)` at the slave, m/s (P10).
    correction: TaskVector,
    /// The last tick's `E_obs` after the passivity controller, J.
    observed: f64,
}

impl Tdpa {
    /// The layer of the robot on `side`; `period_s` is `T`; `four_channel` as in [`Tdpa`];
    /// `reserve_j` the port's initial credit (P13).
    pub fn new(side: Side, period_s: f64, four_channel: bool, reserve_j: f64) -> Self {
        Tdpa {
            side,
            period_s,
            four_channel,
            port: PortEnergy {
                reserve: reserve_j,
                ..PortEnergy::default()
            },
            remote_input: 0.0,
            drift: TaskVector::zeros(),
            correction: TaskVector::zeros(),
            observed: 0.0,
        }
    }

    /// What this robot sends with its sample (P7).
    pub fn sent(&self) -> SentEnergy {
        SentEnergy {
            input: self.port.input,
        }
    }

    /// One tick (P3–P12): `local` is this robot's tip, `local_force` the force it measured (`f_h`
    /// or `f_e`), `remote` the newest sample it holds and `age` how old it is, ticks. Returns
    /// what the controller may use instead of `remote`'s kinematics and force.
    pub fn step(
        &mut self,
        local: &Kinematics,
        local_force: &TaskVector,
        remote: &Bilateral,
        age: u64,
    ) -> Passivated {
        let t = self.period_s;
        // (P11): a 4-channel controller is fed the rest of the four channels only while fresh.
        let fresh = !self.four_channel || age <= FRESH_TICKS;
        // (P4): the newest remote E_in held; a held (lost or old) sample only makes it smaller.
        self.remote_input = self.remote_input.max(remote.energy.input);
        let r = &remote.kinematics;
        match self.side {
            Side::Master => {
                // The force-output port (P5): f̃_e against v_m, P = f̃_e·v_m.
                let port = self.port.step(self.remote_input, remote.force, local.v, t);
                self.observed = port.observed;
                if fresh {
                    Passivated {
                        kinematics: Some(*r),
                        force: port.output,
                        damping: TaskVector::zeros(),
                    }
                } else {
                    // (P12): no kinematic coupling to old samples; the hand meets a damper.
                    // (P14): what it absorbs this tick goes to the port's reserve.
                    let damping = tip_damping(&local.v, MASTER_DAMPING);
                    let absorbed = t * (-damping.dot(&local.v)).max(0.0);
                    self.port.reserve += absorbed;
                    self.observed += absorbed;
                    Passivated {
                        kinematics: None,
                        force: port.output,
                        damping,
                    }
                }
            }
            Side::Slave => {
                // (P9): drift compensation proposed to the velocity-output port (P6), ṽ_m
                // against −f_e, P = −f_e·ṽ_m; the virtual master follows ṽ_m (P8, P10).
                let back = drift_return(&self.drift);
                let port = self
                    .port
                    .step(self.remote_input, r.v + back, -*local_force, t);
                let v = port.output;
                let correction = v - r.v;
                let x = r.x + self.drift;
                // The acceleration of the virtual master, so that the feed-through of (6)
                // moves the slave with ṽ_m, not with the raw master.
                let a = r.a + (correction - self.correction) / t;
                self.drift += correction * t;
                self.correction = correction;
                self.observed = port.observed;
                Passivated {
                    kinematics: Some(Kinematics { x, v, a }),
                    // (P12): no force coupling to old samples (Δf = 0 in (6)).
                    force: if fresh { remote.force } else { *local_force },
                    damping: TaskVector::zeros(),
                }
            }
        }
    }

    /// The report of the last tick.
    pub fn report(&self) -> PassivityReport {
        PassivityReport {
            observed: self.observed,
            dissipated: self.port.dissipated,
            drift: translation(&self.drift).norm(),
        }
    }

    /// The port's energies.
    pub fn port(&self) -> PortEnergy {
        self.port
    }

    /// The newest remote `E_in` held, J.
    pub fn remote_input(&self) -> f64 {
        self.remote_input
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signals::from_planar;
    use nalgebra::Vector2;

    fn xy(x: f64, y: f64) -> TaskVector {
        from_planar(&Vector2::new(x, y))
    }
    use crate::arm::ArmModel;
    use crate::gains::{ControllerConfig, Passivity};
    use crate::link::{Arrival, Effect, Impairment, Link};
    use crate::robot::tests::Plain;
    use crate::robot::{Robot, RobotSetup};
    use crate::safety::SafetyConfig;
    use crate::signals::Health;

    const T: f64 = 0.001;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * (1.0 + a.abs().max(b.abs()))
    }

    #[test]
    fn a_port_with_energy_to_spare_passes_its_output_unchanged() {
        let mut port = PortEnergy {
            output: 0.4,
            ..PortEnergy::default()
        };
        // P = −100 · 0.2 = −20 W: 0.02 J out this tick, 0.1 J available.
        let s = port.step(0.5, xy(-100.0, 0.0), xy(0.2, 0.0), T);
        assert_eq!(s.output, xy(-100.0, 0.0));
        assert_eq!(s.dissipated, 0.0);
        assert!(close(s.observed, 0.08), "{s:?}");
        assert!(close(port.output, 0.42));
    }

    #[test]
    fn a_force_output_port_dissipates_exactly_the_deficit() {
        // E_obs = 0.41 − 0.4 − 1e-3·20 = −0.01 J; |v|² = 0.3² + 0.4² = 0.25;
        // α = 0.01 / (1e-3 · 0.25) = 40 N·s/m; f ← (−40, −20) + 40 (0.3, 0.4) = (−28, −4) N;
        // P = −28·0.3 − 4·0.4 = −10 W: the port outputs 0.01 J, exactly what it had.
        let mut port = PortEnergy {
            output: 0.4,
            ..PortEnergy::default()
        };
        let s = port.step(0.41, xy(-40.0, -20.0), xy(0.3, 0.4), T);
        assert!((s.output - xy(-28.0, -4.0)).norm() < 1e-9, "{s:?}");
        assert!(close(s.dissipated, 0.01));
        assert!(close(port.dissipated, 0.01));
        assert!(close(port.output, 0.41));
        assert!(s.observed.abs() < 1e-15, "{s:?}");
    }

    #[test]
    fn a_velocity_output_port_dissipates_exactly_the_deficit() {
        // v = 0.1 m/s against f = −50 N: P = −5 W, 0.005 J this tick, 0.002 J available:
        // E_obs = −0.003 J, β = 0.003 / (1e-3 · 2500) = 1.2e-3 m/(N·s),
        // v ← 0.1 + 1.2e-3 · (−50) = 0.04 m/s, P = −2 W.
        let mut port = PortEnergy {
            output: 0.4,
            ..PortEnergy::default()
        };
        let s = port.step(0.402, xy(0.1, 0.0), xy(-50.0, 0.0), T);
        assert!((s.output - xy(0.04, 0.0)).norm() < 1e-12, "{s:?}");
        assert!(close(s.dissipated, 0.003));
        assert!(close(port.output, 0.402));
    }

    #[test]
    fn a_reserve_is_spent_before_the_passivity_controller_acts() {
        // The force-output case above with 0.015 J of reserve: 0.025 J available, 0.02 J out.
        let mut port = PortEnergy {
            output: 0.4,
            reserve: 0.015,
            ..PortEnergy::default()
        };
        let s = port.step(0.41, xy(-40.0, -20.0), xy(0.3, 0.4), T);
        assert_eq!(s.output, xy(-40.0, -20.0));
        assert_eq!(s.dissipated, 0.0);
        assert!(close(s.observed, 0.005), "{s:?}");
        // The next tick the same output finds 0.005 J: the controller dissipates the rest.
        let s = port.step(0.41, xy(-40.0, -20.0), xy(0.3, 0.4), T);
        assert!(close(s.dissipated, 0.015), "{s:?}");
        assert!(s.observed.abs() < 1e-15, "{s:?}");
        assert!(close(port.output, 0.425));
    }

    #[test]
    fn input_power_is_booked_as_input_and_never_corrected() {
        let mut port = PortEnergy::default();
        let s = port.step(0.0, xy(10.0, 0.0), xy(0.5, 0.0), T);
        assert_eq!(s.output, xy(10.0, 0.0));
        assert!(close(port.input, 0.005));
        assert_eq!(port.output, 0.0);
    }

    #[test]
    fn a_vanishing_conjugate_switches_the_output_off_rather_than_divide_by_it() {
        let mut port = PortEnergy::default();
        let s = port.step(0.0, xy(-1e5, 0.0), xy(1e-13, 0.0), T);
        assert_eq!(s.output, TaskVector::zeros());
        assert_eq!(port.output, 0.0);
        assert!(s.observed >= 0.0);
    }

    fn setup_with(side: Side, delay: usize, passivity: Passivity) -> RobotSetup {
        let arm = ArmModel::PAPER;
        let q0 = Vector2::new(30f64.to_radians(), 135f64.to_radians());
        RobotSetup {
            side,
            arm: crate::body::ArmSetup::Planar { model: arm, q0 },
            partner_start: from_planar(&arm.forward_kinematics(&q0)),
            period_s: T,
            substeps: 4,
            controller: ControllerConfig {
                passivity,
                ..ControllerConfig::default()
            },
            safety: SafetyConfig::default(),
            mediation: crate::mediation::MediationConfig::default(),
            partner_delay_ticks: delay as u64,
        }
    }

    /// The paper's set-up in miniature (hand: sine, damper and spring; tissue: 1 kN/m spring and
    /// damper), with `delay` ticks each way and a seeded loss of `loss` per sample; calls
    /// `check(k, master, slave, health)` after every tick (`health`: the robots' of tick `k`).
    fn run(
        ticks: u64,
        delay: usize,
        loss: f64,
        check: impl FnMut(u64, &Robot, &Robot, [Health; 2]),
    ) {
        run_with(Passivity::Tdpa, ticks, delay, loss, check)
    }

    fn run_with(
        passivity: Passivity,
        ticks: u64,
        delay: usize,
        loss: f64,
        mut check: impl FnMut(u64, &Robot, &Robot, [Health; 2]),
    ) {
        let mut master = Robot::new(&setup_with(Side::Master, delay, passivity));
        let mut slave = Robot::new(&setup_with(Side::Slave, delay, passivity));
        let (xm0, xs0) = (master.sense().x, slave.sense().x);
        // The shared link model, as both drivers use it (docs/delay.md §1).
        let link = |stream| {
            let mut windows = vec![Impairment {
                start: 0,
                end: u64::MAX,
                effect: Effect::Drop {
                    probability: loss,
                    burst: 1,
                },
            }];
            if delay > 0 {
                windows.push(Impairment {
                    start: 0,
                    end: u64::MAX,
                    effect: Effect::Delay {
                        ticks: delay as u64,
                        jitter: 0,
                    },
                });
            }
            Link::new(windows, stream, 7)
        };
        let (mut to_slave, mut to_master) = (link(4), link(6));
        for k in 0..ticks {
            let (m, s) = (master.sense(), slave.sense());
            let t = k as f64 * T;
            let f_h = xy(100.0 * (2.0 * t).sin(), 0.0) - m.a - m.v * 20.0 - (m.x - xm0) * 200.0;
            let f_e = (s.x - xs0) * 1000.0 + s.v * 10.0;
            let (out_m, out_s) = (
                master.measure_force(Arrival::fresh(f_h), TaskVector::zeros()),
                slave.measure_force(Arrival::fresh(f_e), TaskVector::zeros()),
            );
            let tm = master.step(to_master.deliver(k, out_s), &mut Plain(1.0));
            let ts = slave.step(to_slave.deliver(k, out_m), &mut Plain(-1.0));
            check(k, &master, &slave, [tm.health, ts.health]);
        }
    }

    #[test]
    fn the_channel_never_outputs_more_than_entered_it_over_a_delayed_lossy_run() {
        let mut acted = 0.0;
        let mut refilled = false;
        run(4000, 50, 0.05, |k, master, slave, _| {
            let (m, s) = (master.passivity().unwrap(), slave.passivity().unwrap());
            let (pm, ps) = (m.port(), s.port());
            // What entered at one end and is not yet known at the other is in transit.
            let stored = (pm.input - s.remote_input()) + (ps.input - m.remote_input());
            // (P15): out ≤ in + the reserves, over the two-port and at each end.
            let balance =
                pm.input + ps.input + pm.reserve + ps.reserve - pm.output - ps.output - stored;
            assert!(balance >= -1e-9, "tick {k}: {balance} J");
            assert!(stored >= -1e-12, "tick {k}: stored {stored} J");
            for (side, layer) in [("master", m), ("slave", s)] {
                let port = layer.port();
                let observed = layer.remote_input() + port.reserve - port.output;
                assert!(observed >= -1e-9, "tick {k}, {side}: E_obs {observed} J");
                let reported = layer.report().observed;
                assert!(close(reported, observed), "tick {k}, {side}: {reported} J");
            }
            // Only the master's damper refills a reserve, and only while its samples are old.
            assert_eq!(ps.reserve, crate::gains::PASSIVITY_RESERVE_J, "tick {k}");
            refilled |= pm.reserve > crate::gains::PASSIVITY_RESERVE_J;
            acted = pm.dissipated + ps.dissipated;
        });
        // The run did exercise the passivity controllers and the master's damper.
        assert!(acted > 0.0);
        assert!(refilled);
    }

    /// With its reserve the layer is invisible at zero delay: the one-tick lag's deficit never
    /// exceeds it, no passivity controller acts, and both robots move exactly as without it.
    #[test]
    fn at_zero_delay_the_reserve_leaves_the_robots_as_without_the_layer() {
        let mut off = Vec::new();
        run_with(Passivity::Off, 6000, 0, 0.0, |_, master, slave, _| {
            off.push((master.sense().x, slave.sense().x));
        });
        run(6000, 0, 0.0, |k, master, slave, _| {
            assert_eq!(
                (master.sense().x, slave.sense().x),
                off[k as usize],
                "tick {k}"
            );
            for robot in [master, slave] {
                assert_eq!(
                    robot.passivity().unwrap().port().dissipated,
                    0.0,
                    "tick {k}"
                );
            }
        });
    }

    /// Both robots check divergence under the layer too (the master's hand runs ahead of the
    /// slave sample it holds by the round trip; against its own tip of the sample's tick it does
    /// not): 10 s at 100 and 500 ms each way with 5 % loss stop neither.
    #[test]
    fn with_the_layer_a_long_delay_trips_neither_robot() {
        for delay in [100, 500] {
            run(10_000, delay, 0.05, |k, _, _, health| {
                assert_eq!(health, [Health::Nominal; 2], "{delay} ticks, tick {k}");
            });
        }
    }

    #[test]
    fn at_zero_delay_the_reported_observed_energy_never_goes_negative() {
        run(6000, 0, 0.0, |k, master, slave, _| {
            for robot in [master, slave] {
                let report = robot.passivity().unwrap().report();
                assert!(report.observed >= -1e-9, "tick {k}: {report:?}");
            }
        });
    }
}
