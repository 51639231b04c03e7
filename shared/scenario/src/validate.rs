//! Refuses scenarios that cannot describe a physical run: every check names its key.

use super::{
    ArmConfig, Channel, ControllerConfig, ControllerKind, Fault, FaultKind, Mediation,
    MediationConfig, OperatorConfig, Passivity, Scenario, ScenarioError,
};
use teleop_model::contact::ContactModel;
use teleop_model::operator::ForceProfile;
use teleop_model::pd::DampingCondition;
use teleop_model::xyz::Xyz;

type Check = Result<(), ScenarioError>;

/// The longest run: 24 h, whatever the period (a working day of teleoperation and then some).
const MAX_DURATION_S: f64 = 86_400.0;
/// The shortest period: one tick of four processes takes tens of µs on a small machine, so a
/// shorter one could never be kept, and it would multiply a run's ticks beyond use.
const MIN_PERIOD_US: u64 = 50;
/// More restarts than this within one window is no longer a recovering process.
const MAX_RESTARTS: u32 = 1_000;

struct Checker<'a> {
    origin: &'a str,
}

impl Checker<'_> {
    fn fail(&self, key: &str, reason: String) -> ScenarioError {
        ScenarioError::at(self.origin, key, reason)
    }

    fn finite(&self, key: &str, v: f64) -> Check {
        if v.is_finite() {
            Ok(())
        } else {
            Err(self.fail(key, format!("must be a finite number (got {v})")))
        }
    }

    fn positive(&self, key: &str, v: f64) -> Check {
        self.finite(key, v)?;
        if v > 0.0 {
            Ok(())
        } else {
            Err(self.fail(key, format!("must be positive (got {v})")))
        }
    }

    fn non_negative(&self, key: &str, v: f64) -> Check {
        self.finite(key, v)?;
        if v >= 0.0 {
            Ok(())
        } else {
            Err(self.fail(key, format!("must not be negative (got {v})")))
        }
    }

    fn all(&self, key: &str, vs: &[f64], check: fn(&Self, &str, f64) -> Check) -> Check {
        vs.iter().try_for_each(|&v| check(self, key, v))
    }
}

impl Scenario {
    pub(super) fn validate(&self, origin: &str) -> Check {
        let c = Checker { origin };
        let run = &self.run;
        c.positive("run.duration_s", run.duration_s)?;
        if run.duration_s > MAX_DURATION_S {
            return Err(c.fail(
                "run.duration_s",
                format!(
                    "must be at most 24 h ({MAX_DURATION_S} s; got {:?} s)",
                    run.duration_s
                ),
            ));
        }
        if run.period_us < MIN_PERIOD_US {
            return Err(c.fail(
                "run.period_us",
                format!(
                    "must be at least {MIN_PERIOD_US} µs, a tick's work on this runtime (got {})",
                    run.period_us
                ),
            ));
        }
        if run.period_us > 1_000_000 {
            return Err(c.fail(
                "run.period_us",
                format!("must be at most 1 s (got {} µs)", run.period_us),
            ));
        }
        if !(1..=1000).contains(&run.substeps) {
            return Err(c.fail(
                "run.substeps",
                format!("must be within 1..=1000 (got {})", run.substeps),
            ));
        }
        if run.ticks() == 0 {
            return Err(c.fail("run.duration_s", "is shorter than one tick".into()));
        }
        self.validate_safety(&c)?;
        let min_sin = self.safety.min_abs_sin_q2;
        validate_arm(&c, "master", &self.master, min_sin)?;
        validate_arm(&c, "slave", &self.slave, min_sin)?;
        validate_controller(&c, &self.controller)?;
        validate_mediation(&c, &self.controller, &self.mediation)?;
        validate_operator(&c, &self.operator)?;
        validate_environment(&c, &self.environment)?;
        c.positive(
            "supervisor.restart_window_s",
            self.supervisor.restart_window_s,
        )?;
        if self.supervisor.restart_window_s > MAX_DURATION_S {
            return Err(c.fail(
                "supervisor.restart_window_s",
                format!(
                    "must be at most the longest run, {MAX_DURATION_S} s (got {:?})",
                    self.supervisor.restart_window_s
                ),
            ));
        }
        if self.supervisor.max_restarts > MAX_RESTARTS {
            return Err(c.fail(
                "supervisor.max_restarts",
                format!(
                    "must be at most {MAX_RESTARTS} (got {})",
                    self.supervisor.max_restarts
                ),
            ));
        }
        for (i, fault) in self.faults.iter().enumerate() {
            validate_fault(&c, i, fault, run.duration_s, run.ticks())?;
        }
        validate_channel_delays(&c, self, run.ticks())?;
        if self.controller.kind == ControllerKind::Pd {
            self.validate_pd_delay(&c)?;
        }
        Ok(())
    }

    /// P+d is only proved stable for delays within the bounds its damping allows
    /// (`teleop_model::pd::DampingCondition`); a scenario whose faults exceed them is refused
    /// rather than run outside the proof.
    fn validate_pd_delay(&self, c: &Checker) -> Check {
        let k = &self.controller;
        c.positive("controller.pd_kp", k.pd_kp)?;
        c.positive("controller.pd_damping", k.pd_damping)?;
        let period_us = self.run.period_us;
        let seconds = |ticks: u64| ticks as f64 * period_us as f64 / 1e6;
        // *T_m: what the slave receives late; *T_s: what the master receives late.
        let (to_slave, to_master) = (
            self.delay_bound_ticks(Channel::MasterToSlave),
            self.delay_bound_ticks(Channel::SlaveToMaster),
        );
        let (t_m, t_s) = (seconds(to_slave), seconds(to_master));
        let condition = DampingCondition::new(k, t_m, t_s);
        if condition.holds() {
            return Ok(());
        }
        let (kp, b) = (k.pd_kp, k.pd_damping);
        Err(c.fail(
            "controller.pd_damping",
            format!(
                "P+d is stable under bounded delay only if 4 B² > (*T_m + *T_s)² K² \
                 (Nuño, Basañez, Ortega 2011), B = controller.pd_damping, K = controller.pd_kp: \
                 4 · {b}² = {} is not above ({t_m} s + {t_s} s)² · {kp}² = {}, with \
                 *T_m = {to_slave} ticks ({}) and *T_s = {to_master} ticks ({}) of {period_us} µs; \
                 it needs pd_damping > {} N·s/m or pd_kp < {} N/m",
                condition.lhs,
                condition.rhs,
                self.delay_sources(Channel::MasterToSlave),
                self.delay_sources(Channel::SlaveToMaster),
                kp * (t_m + t_s) / 2.0,
                2.0 * b / (t_m + t_s),
            ),
        ))
    }

    /// Which `[[fault]]` entries make up a channel's delay bound, for error messages.
    fn delay_sources(&self, channel: Channel) -> String {
        let name = channel.spec().name;
        let parts: Vec<String> = self
            .delay_faults(channel)
            .map(|(i, f)| {
                let ticks = f.ticks.unwrap_or(0);
                match f.jitter_ticks.unwrap_or(0) {
                    0 => format!("fault[{i}] ticks = {ticks}"),
                    j => format!("fault[{i}] ticks = {ticks} + jitter_ticks = {j}"),
                }
            })
            .collect();
        if parts.is_empty() {
            format!("{name}: no delay fault")
        } else {
            format!("{name}: {}", parts.join(", "))
        }
    }

    fn validate_safety(&self, c: &Checker) -> Check {
        let s = &self.safety;
        if s.watchdog_ticks == 0 {
            return Err(c.fail("safety.watchdog_ticks", "must be at least 1".into()));
        }
        c.positive("safety.min_abs_sin_q2", s.min_abs_sin_q2)?;
        if s.min_abs_sin_q2 >= 1.0 {
            return Err(c.fail(
                "safety.min_abs_sin_q2",
                format!("must be below 1 (got {})", s.min_abs_sin_q2),
            ));
        }
        c.positive("safety.max_position_error", s.max_position_error)?;
        c.positive("safety.workspace_radius", s.workspace_radius)?;
        c.non_negative("safety.safe_damping", s.safe_damping)?;
        c.non_negative("safety.hold_stiffness", s.hold_stiffness)
    }
}

fn validate_arm(c: &Checker, side: &str, arm: &ArmConfig, min_abs_sin_q2: f64) -> Check {
    c.positive(&format!("{side}.m1"), arm.m1)?;
    c.positive(&format!("{side}.m2"), arm.m2)?;
    c.positive(&format!("{side}.l1"), arm.l1)?;
    c.positive(&format!("{side}.l2"), arm.l2)?;
    let key = format!("{side}.q0_deg");
    c.all(&key, &arm.q0_deg, Checker::finite)?;
    let s2 = arm.q0()[1].sin().abs();
    if s2 < min_abs_sin_q2 {
        return Err(c.fail(
            &key,
            format!(
                "q2 = {}° starts at the singularity (|sin q2| = {s2:.3} < safety.min_abs_sin_q2 = {min_abs_sin_q2})",
                arm.q0_deg[1]
            ),
        ));
    }
    Ok(())
}

/// `[mediation]` is checked whether or not mediation is on: a setting out of range is a mistake
/// either way.
fn validate_mediation(c: &Checker, k: &ControllerConfig, m: &MediationConfig) -> Check {
    c.finite("mediation.forgetting", m.forgetting)?;
    if !(m.forgetting > 0.0 && m.forgetting <= 1.0) {
        return Err(c.fail(
            "mediation.forgetting",
            format!("must be within (0, 1] (got {})", m.forgetting),
        ));
    }
    c.finite("mediation.confidence_threshold", m.confidence_threshold)?;
    if !(0.0..=1.0).contains(&m.confidence_threshold) {
        return Err(c.fail(
            "mediation.confidence_threshold",
            format!("must be within [0, 1] (got {})", m.confidence_threshold),
        ));
    }
    c.non_negative("mediation.switching_reserve_j", m.switching_reserve_j)?;
    c.non_negative("mediation.contact_force", m.contact_force)?;
    if k.mediation == Mediation::Model {
        if k.kind != ControllerKind::Proposed {
            return Err(c.fail(
                "controller.mediation",
                format!(
                    "\"model\" renders the contact through the proposed controller's force \
                     term; controller.kind = {:?} has none (use \"proposed\")",
                    k.kind
                ),
            ));
        }
        if k.passivity != Passivity::Off {
            return Err(c.fail(
                "controller.mediation",
                "\"model\" takes the passivity layer's place (no force crosses the channel); \
                 set controller.passivity = \"off\""
                    .into(),
            ));
        }
    }
    Ok(())
}

fn validate_controller(c: &Checker, k: &ControllerConfig) -> Check {
    for (key, v) in [
        ("controller.alpha", k.alpha),
        ("controller.kmv", k.kmv),
        ("controller.ksv", k.ksv),
        ("controller.kmp", k.kmp),
        ("controller.ksp", k.ksp),
        ("controller.c2", k.c2),
        ("controller.lambda", k.lambda),
        ("controller.kd", k.kd),
        ("controller.pd_kp", k.pd_kp),
        ("controller.pd_damping", k.pd_damping),
        ("controller.passivity_reserve_j", k.passivity_reserve_j),
    ] {
        c.non_negative(key, v)?;
    }
    c.positive("controller.c3", k.c3)?;
    c.all(
        "controller.l_md",
        k.l_md.vector().as_slice(),
        Checker::non_negative,
    )?;
    c.all(
        "controller.l_sd",
        k.l_sd.vector().as_slice(),
        Checker::non_negative,
    )?;
    c.all(
        "controller.gamma",
        k.gamma.vector().as_slice(),
        Checker::non_negative,
    )?;
    c.all("controller.theta0", &k.theta0, Checker::positive)?;
    c.all(
        "controller.theta_min",
        k.theta_min.vector().as_slice(),
        Checker::positive,
    )?;
    let (lo, hi) = (k.theta_min.vector(), k.theta_max.vector());
    for i in 0..3 {
        if hi[i].is_nan() || hi[i] < lo[i] {
            return Err(c.fail(
                "controller.theta_max",
                format!("θ{} bound {} is below theta_min {}", i + 1, hi[i], lo[i]),
            ));
        }
        if !(lo[i]..=hi[i]).contains(&k.theta0[i]) {
            return Err(c.fail(
                "controller.theta0",
                format!(
                    "θ{} = {} lies outside [theta_min, theta_max] = [{}, {}]",
                    i + 1,
                    k.theta0[i],
                    lo[i],
                    hi[i]
                ),
            ));
        }
    }
    Ok(())
}

fn validate_operator(c: &Checker, o: &OperatorConfig) -> Check {
    c.non_negative("operator.mass", o.mass)?;
    c.non_negative("operator.damping", o.damping)?;
    c.non_negative("operator.stiffness", o.stiffness)?;
    c.non_negative("operator.rotational_stiffness", o.rotational_stiffness)?;
    c.non_negative("operator.rotational_damping", o.rotational_damping)?;
    let amplitude_ok = |a: &Xyz| c.all("operator.force.amplitude", a.as_slice(), Checker::finite);
    match &o.force {
        ForceProfile::Sine {
            amplitude,
            omega,
            phase,
        } => {
            amplitude_ok(amplitude)?;
            if let Some(phase) = phase {
                c.all("operator.force.phase", phase.as_slice(), Checker::finite)?;
            }
            c.finite("operator.force.omega", *omega)
        }
        ForceProfile::Step { amplitude, at_s } => {
            amplitude_ok(amplitude)?;
            c.non_negative("operator.force.at_s", *at_s)
        }
        ForceProfile::Chirp {
            amplitude,
            f0_hz,
            f1_hz,
            duration_s,
        } => {
            amplitude_ok(amplitude)?;
            c.non_negative("operator.force.f0_hz", *f0_hz)?;
            c.non_negative("operator.force.f1_hz", *f1_hz)?;
            c.positive("operator.force.duration_s", *duration_s)
        }
        ForceProfile::File { .. } => Ok(()),
    }
}

fn validate_environment(c: &Checker, e: &ContactModel) -> Check {
    match *e {
        ContactModel::SpringDamper { stiffness, damping } => {
            c.non_negative("environment.stiffness", stiffness)?;
            c.non_negative("environment.damping", damping)
        }
        ContactModel::Free {} => Ok(()),
        ContactModel::Wall {
            normal,
            offset,
            stiffness,
            damping,
        } => validate_surface(c, normal, offset, stiffness, damping),
        ContactModel::HuntCrossley {
            normal,
            offset,
            stiffness,
            damping,
            exponent,
        } => {
            validate_surface(c, normal, offset, stiffness, damping)?;
            c.positive("environment.exponent", exponent)
        }
    }
}

fn validate_surface(c: &Checker, normal: Xyz, offset: Option<f64>, k: f64, b: f64) -> Check {
    c.all("environment.normal", normal.as_slice(), Checker::finite)?;
    if normal.vector().norm() < 1e-9 {
        return Err(c.fail("environment.normal", "must not be the zero vector".into()));
    }
    if let Some(offset) = offset {
        c.finite("environment.offset", offset)?;
    }
    c.non_negative("environment.stiffness", k)?;
    c.non_negative("environment.damping", b)
}

fn validate_fault(c: &Checker, i: usize, f: &Fault, duration_s: f64, run_ticks: u64) -> Check {
    let key = |field: &str| format!("fault[{i}].{field}");
    let kind = f.kind;
    let name = format!("{kind:?}").to_lowercase();
    c.non_negative(&key("at_s"), f.at_s)?;
    if f.at_s >= duration_s {
        return Err(c.fail(
            &key("at_s"),
            format!(
                "{} s is not before the end of the run ({duration_s} s)",
                f.at_s
            ),
        ));
    }
    if let Some(d) = f.duration_s {
        c.positive(&key("duration_s"), d)?;
    }
    let require = |present: bool, field: &str| -> Check {
        if present {
            Ok(())
        } else {
            Err(c.fail(&key(field), format!("is required by kind = \"{name}\"")))
        }
    };
    let forbid = |present: bool, field: &str| -> Check {
        if present {
            Err(c.fail(&key(field), format!("is not used by kind = \"{name}\"")))
        } else {
            Ok(())
        }
    };
    if kind.is_channel_fault() {
        require(f.channel.is_some(), "channel")?;
        forbid(f.process.is_some(), "process")?;
    } else {
        require(f.process.is_some(), "process")?;
        forbid(f.channel.is_some(), "channel")?;
        if let Some(p) = f.process.filter(|p| !p.is_role()) {
            return Err(c.fail(
                &key("process"),
                format!(
                    "{} is a driver, not a role: its faults are its own to inject (docs/drivers.md)",
                    p.name()
                ),
            ));
        }
    }
    require(
        kind != FaultKind::Stop || f.duration_s.is_some(),
        "duration_s",
    )?;
    forbid(
        kind == FaultKind::Kill && f.duration_s.is_some(),
        "duration_s",
    )?;
    forbid(
        kind == FaultKind::Crash && f.duration_s.is_some(),
        "duration_s",
    )?;
    forbid(kind != FaultKind::Delay && f.ticks.is_some(), "ticks")?;
    forbid(
        kind != FaultKind::Delay && f.jitter_ticks.is_some(),
        "jitter_ticks",
    )?;
    forbid(
        kind != FaultKind::Drop && f.burst_ticks.is_some(),
        "burst_ticks",
    )?;
    forbid(
        kind != FaultKind::Drop && f.probability.is_some(),
        "probability",
    )?;
    forbid(kind != FaultKind::Corrupt && f.value.is_some(), "value")?;
    match kind {
        FaultKind::Delay => match f.ticks {
            Some(t) if t >= 1 => {
                let total = u64::from(t) + u64::from(f.jitter_ticks.unwrap_or(0));
                let field = if f.jitter_ticks.is_some() {
                    "jitter_ticks"
                } else {
                    "ticks"
                };
                within_delay_bound(c, &key(field), total, run_ticks)
            }
            Some(_) => Err(c.fail(&key("ticks"), "must be at least 1".into())),
            None => require(false, "ticks"),
        },
        FaultKind::Drop => match f.probability {
            Some(p) if (0.0..=1.0).contains(&p) => match f.burst_ticks {
                Some(0) => Err(c.fail(&key("burst_ticks"), "must be at least 1".into())),
                Some(b) => within_delay_bound(c, &key("burst_ticks"), u64::from(b), run_ticks),
                None => Ok(()),
            },
            Some(p) => Err(c.fail(
                &key("probability"),
                format!("must be within [0, 1] (got {p})"),
            )),
            None => require(false, "probability"),
        },
        FaultKind::Corrupt => require(f.value.is_some(), "value"),
        _ => Ok(()),
    }
}

/// The most ticks a delay (or a burst) may span: the link keeps that many samples per channel.
pub const MAX_DELAY_TICKS: u64 = 600_000;

/// A span of `ticks` (a delay `D + J`, or a burst) fits the run and the link's buffer.
fn within_delay_bound(c: &Checker, key: &str, ticks: u64, run_ticks: u64) -> Check {
    let bound = run_ticks.min(MAX_DELAY_TICKS);
    if ticks > bound {
        let why = if run_ticks <= MAX_DELAY_TICKS {
            format!("the run's length ({run_ticks} ticks)")
        } else {
            format!("{MAX_DELAY_TICKS} ticks")
        };
        return Err(c.fail(key, format!("spans {ticks} ticks, more than {why}")));
    }
    Ok(())
}

/// The delays on one channel add up where their windows overlap: their sum is what the link
/// must hold, and it is bounded as one delay is.
fn validate_channel_delays(c: &Checker, scenario: &Scenario, run_ticks: u64) -> Check {
    for channel in Channel::ALL {
        let mut total = 0;
        for (i, f) in scenario.delay_faults(channel) {
            total += u64::from(f.ticks.unwrap_or(0)) + u64::from(f.jitter_ticks.unwrap_or(0));
            within_delay_bound(c, &format!("fault[{i}].ticks"), total, run_ticks)?;
        }
    }
    Ok(())
}
