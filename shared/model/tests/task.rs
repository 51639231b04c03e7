//! The chain controllers of docs/model.md §9 on the planar arm equal the closed-form laws
//! (task forces `J⁻ᵀ τ`, and the tip force each records, to 1e-9 on random states, the same `Φ` on physical parameter directions,
//! the update (7)/(8)); the chain plant on planar2 is the closed-form plant; the guard refuses a
//! step that leaves `M̂` indefinite; and the per-tick functions allocate nothing.

use std::path::PathBuf;

use nalgebra::{DVector, Matrix2, Vector2, Vector3, Vector6};
use teleop_model::arm::ArmModel;
use teleop_model::baseline::Baseline;
use teleop_model::chain::{Chain, ChainData, Pose};
use teleop_model::chain_plant::ChainPlant;
use teleop_model::controller::{ControlInputs, Side};
use teleop_model::gains::{ControllerConfig, InertiaMode};
use teleop_model::pd::Pd;
use teleop_model::plant::Plant;
use teleop_model::proposed::Proposed;
use teleop_model::signals::PlanarKinematics as Kinematics;
use teleop_model::task::{
    ChainBaseline, ChainControllerConfig, ChainInputs, ChainPd, ChainProposed, Estimates,
    ParameterBounds, Posture, TaskGains, TaskKind, TaskMotion, rates_per_kind,
};
use teleop_model::task_space::{regressor, task_space_inertia_inverse};

fn robot(file: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/robots")
        .join(file)
}

/// A seeded uniform draw in `[lo, hi)` (SplitMix64).
struct Rng(u64);

impl Rng {
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        lo + (hi - lo) * (((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64)
    }

    fn vec2(&mut self, r: f64) -> Vector2<f64> {
        Vector2::new(self.range(-r, r), self.range(-r, r))
    }
}

/// planar2.urdf: the closed-form arm of docs/model.md §1 (`ArmModel::PAPER`).
fn planar2() -> Chain {
    teleop_urdf::chain_from_file(robot("planar2.urdf"), "tip").unwrap()
}

/// The chain parameters of a planar arm with point masses `m1`, `m2` (planar2's bodies scaled):
/// the `π` whose closed-form `θ` is `[m2, m1, m2 l2 / l1]`.
fn point_masses(chain: &Chain, m1: f64, m2: f64) -> Vec<f64> {
    let arm = ArmModel::PAPER;
    let mut pi = chain.parameters();
    for (k, p) in pi.iter_mut().enumerate() {
        *p *= if k < 10 { m1 / arm.m1 } else { m2 / arm.m2 };
    }
    pi
}

fn theta(m1: f64, m2: f64) -> [f64; 3] {
    let arm = ArmModel::PAPER;
    [m2, m1, m2 * arm.l2 / arm.l1]
}

/// Gains that differ between the sides (`C2 ≠ C3`, so that both `Φ` scales matter).
fn closed_config(m1: f64, m2: f64, inertia: InertiaMode) -> ControllerConfig {
    ControllerConfig {
        kmv: 3.0,
        ksv: 2.0,
        kmp: 5.0,
        ksp: 4.0,
        c2: 0.05,
        c3: 0.08,
        alpha: 0.3,
        theta0: theta(m1, m2),
        theta_min: teleop_model::gains::PerParameter::All(1e-6),
        inertia,
        lambda: 7.0,
        kd: 40.0,
        pd_kp: 300.0,
        pd_damping: 90.0,
        ..ControllerConfig::default()
    }
}

fn chain_config(chain: &Chain, closed: &ControllerConfig, pi: Vec<f64>) -> ChainControllerConfig {
    ChainControllerConfig {
        task: TaskKind::Planar,
        gains: TaskGains::from_config(closed),
        posture: Posture {
            q0: vec![0.3, 1.2],
            kp: 50.0,
            kv: 10.0,
        },
        bounds: ParameterBounds::around(&pi, 100.0, 1e-6),
        estimates: pi,
        rates: rates_per_kind(chain.dof(), 0.1, 0.1, 0.1),
    }
}

/// One random state of the planar arm, for both laws: the closed form's inputs, and the chain's
/// joint acceleration consistent with the measured tip acceleration (`J q̈ + J̇q̇ = a`).
struct PlanarState {
    closed: ControlInputs,
    q: [f64; 2],
    qd: [f64; 2],
    qdd: [f64; 2],
}

fn planar_state(rng: &mut Rng) -> PlanarState {
    let arm = ArmModel::PAPER;
    let q = Vector2::new(
        rng.range(-3.0, 3.0),
        rng.range(0.3, 2.8).copysign(rng.range(-1.0, 1.0)),
    );
    let qd = rng.vec2(2.0);
    let a = rng.vec2(3.0);
    let j = arm.jacobian(&q);
    let qdd = j.try_inverse().unwrap() * (a - arm.jdot_qdot(&q, &qd));
    let local = Kinematics {
        x: arm.forward_kinematics(&q),
        v: j * qd,
        a,
    };
    let remote = Kinematics {
        x: local.x + rng.vec2(0.05),
        v: rng.vec2(0.5),
        a: rng.vec2(3.0),
    };
    PlanarState {
        closed: ControlInputs {
            q,
            qd,
            local,
            remote,
            local_force: rng.vec2(30.0),
            remote_force: rng.vec2(30.0),
            remote_age: 0,
        },
        q: q.into(),
        qd: qd.into(),
        qdd: qdd.into(),
    }
}

fn six(v: &Vector2<f64>) -> Vector6<f64> {
    Vector6::new(v[0], v[1], 0.0, 0.0, 0.0, 0.0)
}

/// The chain inputs of a planar state: the local tip from the chain itself, the remote tip with
/// junk in the coordinates a planar task must not read.
fn chain_inputs<'a>(chain: &Chain, s: &'a PlanarState) -> ChainInputs<'a> {
    let mut data = ChainData::new(chain);
    let local = TaskMotion::of_chain(chain, &mut data, &s.q, &s.qd, &s.qdd);
    let r = &s.closed.remote;
    let remote = TaskMotion {
        pose: Pose::from_xyz_rpy([r.x[0], r.x[1], 0.7], [0.1, 0.2, 0.3]),
        velocity: six(&r.v) + Vector6::new(0.0, 0.0, 5.0, 1.0, 2.0, 3.0),
        acceleration: six(&r.a) + Vector6::new(0.0, 0.0, -4.0, 6.0, 7.0, 8.0),
    };
    ChainInputs {
        q: &s.q,
        qd: &s.qd,
        qdd: &s.qdd,
        local,
        remote,
        local_force: six(&s.closed.local_force) + Vector6::new(0.0, 0.0, 9.0, 9.0, 9.0, 9.0),
        remote_force: six(&s.closed.remote_force) + Vector6::new(0.0, 0.0, -9.0, 9.0, -9.0, 9.0),
        remote_age: 0,
    }
}

/// `J⁻ᵀ τ`: the tip force a joint torque is, on the planar arm.
fn task_force(q: &[f64; 2], tau: &DVector<f64>) -> Vector2<f64> {
    let j: Matrix2<f64> = ArmModel::PAPER.jacobian(&Vector2::from(*q));
    j.transpose().try_inverse().unwrap() * Vector2::new(tau[0], tau[1])
}

/// A law's own `J#ᵀ τ` (`tip_wrench`), as a planar vector.
fn tip_wrench(law: impl Fn(&DVector<f64>, &mut DVector<f64>), tau: &DVector<f64>) -> Vector2<f64> {
    let mut out = DVector::zeros(2);
    law(tau, &mut out);
    Vector2::new(out[0], out[1])
}

fn close(a: &Vector2<f64>, b: &Vector2<f64>) -> bool {
    (a - b).amax() <= 1e-9 * (1.0 + b.amax())
}

#[test]
fn the_chain_proposed_law_on_planar2_is_the_closed_form_law() {
    let chain = planar2();
    let mut rng = Rng(11);
    for inertia in [InertiaMode::Adaptive, InertiaMode::APriori] {
        for _ in 0..200 {
            // Estimates of point masses, away from the truth: the law, not only the truth's
            // dynamics, must agree.
            let (m1, m2) = (rng.range(0.5, 5.0), rng.range(0.5, 8.0));
            let closed_cfg = closed_config(m1, m2, inertia);
            let cfg = chain_config(&chain, &closed_cfg, point_masses(&chain, m1, m2));
            let s = planar_state(&mut rng);
            for side in [Side::Master, Side::Slave] {
                let mut closed = Proposed::new(&closed_cfg, side, 0.001);
                let mut nd = ChainProposed::new(&chain, &cfg, side, 0.001);
                let want = closed.command(&s.closed);
                let tau = nd.command(&chain_inputs(&chain, &s)).clone();
                let phi = nd.phi(&chain_inputs(&chain, &s));
                let got = task_force(&s.q, &tau);
                assert!(close(&got, &want), "{side:?} {inertia:?}: {got} vs {want}");
                // What the trace records as the chain's command is the same tip force.
                let tip = tip_wrench(|t, out| nd.tip_wrench(t, out), &tau);
                assert!(
                    close(&tip, &want),
                    "{side:?} {inertia:?}: tip {tip} vs {want}"
                );

                // Φ on the physical directions: a gram more at the elbow or at the tip.
                let scale = if side == Side::Master {
                    1.0 / (1.0 + 0.05 / 0.08)
                } else {
                    (0.05 / 0.08) / (1.0 + 0.05 / 0.08)
                };
                let th = Vector3::from(theta(m1, m2));
                let phi_closed = task_space_inertia_inverse(&th, &s.closed.q)
                    * regressor(
                        &s.closed.q,
                        &s.closed.qd,
                        &s.closed.local.a,
                        &s.closed.local.v,
                    )
                    * scale;
                // (7) / (8): π̂(1) = π̂(0) − T L Φᵀ (Δv + α Δx), inside this wide box.
                let e = (s.closed.local.v - s.closed.remote.v)
                    + (s.closed.local.x - s.closed.remote.x) * closed_cfg.alpha;
                let e = DVector::from_column_slice(e.as_slice());
                let step =
                    (phi.transpose() * e).component_mul(&DVector::from_vec(cfg.rates.clone()));
                let want = DVector::from_vec(cfg.estimates.clone()) - step * 0.001;
                let got = DVector::from_column_slice(nd.parameters());
                assert!((&got - &want).amax() < 1e-15 * (1.0 + want.amax()), "π̂(1)");
                for (d1, d2) in [(1e-3, 0.0), (0.0, 1e-3)] {
                    let dpi: Vec<f64> = point_masses(&chain, d1, d2);
                    let got = &phi * DVector::from_vec(dpi);
                    let want = phi_closed * Vector3::from(theta(d1, d2));
                    let got = Vector2::new(got[0], got[1]);
                    assert!(
                        (got - want).amax() < 1e-9 * (1.0 + want.amax()),
                        "Φ: {got} vs {want}"
                    );
                }
            }
        }
    }
}

#[test]
fn the_chain_pd_law_on_planar2_is_the_closed_form_law() {
    let chain = planar2();
    let mut rng = Rng(12);
    for _ in 0..200 {
        let closed_cfg = closed_config(2.3, 4.6, InertiaMode::Adaptive);
        let cfg = chain_config(&chain, &closed_cfg, chain.parameters());
        let s = planar_state(&mut rng);
        for side in [Side::Master, Side::Slave] {
            let closed = Pd::new(&closed_cfg, side, 0.001);
            let mut nd = ChainPd::new(&chain, &cfg, side, 0.001);
            let want = closed.command(&s.closed);
            let tau = nd.command(&chain_inputs(&chain, &s)).clone();
            let got = task_force(&s.q, &tau);
            assert!(close(&got, &want), "{side:?}: {got} vs {want}");
            let tip = tip_wrench(|t, out| nd.tip_wrench(t, out), &tau);
            assert!(close(&tip, &want), "{side:?}: tip {tip} vs {want}");
        }
    }
}

#[test]
fn the_chain_baseline_law_on_planar2_is_the_closed_form_law() {
    let chain = planar2();
    let mut rng = Rng(13);
    for _ in 0..200 {
        let (m1, m2) = (rng.range(0.5, 5.0), rng.range(0.5, 8.0));
        let closed_cfg = closed_config(m1, m2, InertiaMode::Adaptive);
        let cfg = chain_config(&chain, &closed_cfg, point_masses(&chain, m1, m2));
        let s = planar_state(&mut rng);
        for side in [Side::Master, Side::Slave] {
            let mut closed = Baseline::new(&closed_cfg, side, 0.001);
            let mut nd = ChainBaseline::new(&chain, &cfg, side, 0.001);
            let want = closed.command(&s.closed);
            let tau = nd.command(&chain_inputs(&chain, &s)).clone();
            let got = task_force(&s.q, &tau);
            assert!(close(&got, &want), "{side:?}: {got} vs {want}");
            let tip = tip_wrench(|t, out| nd.tip_wrench(t, out), &tau);
            assert!(close(&tip, &want), "{side:?}: tip {tip} vs {want}");
        }
    }
}

#[test]
fn the_chain_plant_on_planar2_is_the_closed_form_plant() {
    let arm = ArmModel::PAPER;
    let q0 = [30f64.to_radians(), 135f64.to_radians()];
    let mut closed = Plant::new(arm, Vector2::from(q0), 0.001, 4);
    let mut chain = ChainPlant::new(planar2(), &q0, 0.001, 4);
    let no_torque = DVector::zeros(2);
    for k in 0..2000 {
        let t = k as f64 * 0.001;
        let f = Vector2::new(100.0 * (2.0 * t).sin(), 30.0 * (5.0 * t).cos());
        closed.advance(&f);
        chain.advance(&no_torque, &six(&f));
        let (q, qd) = (closed.q(), closed.qd());
        assert!(
            (Vector2::from_column_slice(chain.q()) - q).amax() < 1e-10,
            "tick {k}"
        );
        assert!(
            (Vector2::from_column_slice(chain.qd()) - qd).amax() < 1e-9,
            "tick {k}"
        );
        let x = chain.sense().pose.translation;
        assert!((Vector2::new(x[0], x[1]) - closed.sense().x).amax() < 1e-10);
        let v = chain.sense().velocity;
        assert!((Vector2::new(v[0], v[1]) - closed.sense().v).amax() < 1e-9);
    }
}

#[test]
fn the_guard_refuses_a_step_that_leaves_the_inertia_indefinite() {
    let chain = planar2();
    let pi = chain.parameters();
    let wide = ParameterBounds {
        lower: vec![-1e3; 20],
        upper: vec![1e3; 20],
    };
    let mut estimates = Estimates::new(&pi, wide);
    let mut data = ChainData::new(&chain);
    let q = [0.3, 1.2];
    // A small step is taken.
    let small = DVector::from_element(20, 1e-6);
    assert!(estimates.advance(&chain, &mut data, &q, &small));
    assert_eq!(estimates.refused(), 0);
    // π̂ − step = −π: M̂ = −M, refused, π̂ kept.
    let before = estimates.current().to_vec();
    let flip = DVector::from_column_slice(&before) * 2.0;
    assert!(!estimates.advance(&chain, &mut data, &q, &flip));
    assert_eq!(estimates.refused(), 1);
    assert_eq!(estimates.current(), &before[..]);
}

#[test]
fn a_controller_whose_estimates_went_indefinite_falls_back_to_its_start() {
    let chain = planar2();
    let closed_cfg = closed_config(2.3, 4.6, InertiaMode::Adaptive);
    let mut cfg = chain_config(&chain, &closed_cfg, chain.parameters());
    cfg.bounds = ParameterBounds {
        lower: vec![-1e3; 20],
        upper: vec![1e3; 20],
    };
    let mut rng = Rng(14);
    let s = planar_state(&mut rng);
    let mut nd = ChainProposed::new(&chain, &cfg, Side::Master, 0.001);
    let negative: Vec<f64> = chain.parameters().iter().map(|p| -p).collect();
    nd.set_parameters(&negative);
    let tau = nd.command(&chain_inputs(&chain, &s)).clone();
    assert!(tau.iter().all(|t| t.is_finite()));
    assert_eq!(nd.inertia_fallbacks(), 1);
    // The fallback tick's law is the law at π̂(0).
    let mut fresh = ChainProposed::new(&chain, &cfg, Side::Master, 0.001);
    let want = fresh.command(&chain_inputs(&chain, &s)).clone();
    assert!((tau - want).amax() < 1e-9);
}

/// A Panda (translation) and a UR5 (pose) with each controller and a plant: one tick each,
/// then a counted tick.
#[test]
fn the_chain_controllers_and_plant_allocate_nothing_per_tick() {
    for (file, tip, task) in [
        ("panda.urdf", "panda_hand", TaskKind::Translation),
        ("ur5_robot.urdf", "tool0", TaskKind::Pose),
    ] {
        let chain = teleop_urdf::chain_from_file(robot(file), tip).unwrap();
        let n = chain.dof();
        let half: Vec<f64> = chain.parameters().iter().map(|p| 0.5 * p).collect();
        let mut gains = TaskGains::from_config(&ControllerConfig::default());
        gains.orientation_length = 0.1;
        let cfg = ChainControllerConfig {
            task,
            gains,
            posture: Posture {
                q0: vec![0.1; n],
                kp: 100.0,
                kv: 20.0,
            },
            bounds: ParameterBounds::around(&half, 2.0, 0.2),
            estimates: half,
            rates: rates_per_kind(n, 1.0, 0.1, 0.01),
        };
        let mut proposed = ChainProposed::new(&chain, &cfg, Side::Master, 0.001);
        let mut baseline = ChainBaseline::new(&chain, &cfg, Side::Slave, 0.001);
        let mut pd = ChainPd::new(&chain, &cfg, Side::Master, 0.001);
        let mut plant = ChainPlant::new(chain.clone(), &vec![0.2; n], 0.001, 4);
        let mut tau = DVector::zeros(n);
        let mut remote = *plant.sense();
        remote.pose.translation += Vector3::new(0.01, -0.02, 0.005);
        remote.velocity[4] = 0.1;
        let wrench = Vector6::new(3.0, -2.0, 1.0, 0.1, 0.0, -0.1);
        let mut tick = |counted: bool| {
            let mut go = || {
                let local = *plant.sense();
                let inputs = ChainInputs {
                    q: plant.q(),
                    qd: plant.qd(),
                    qdd: plant.qdd(),
                    local,
                    remote,
                    local_force: wrench,
                    remote_force: -wrench,
                    remote_age: 0,
                };
                tau.copy_from(proposed.command(&inputs));
                tau += baseline.command(&inputs);
                tau += pd.command(&inputs);
                tau *= 1.0 / 3.0;
                plant.advance(&tau, &wrench);
            };
            if counted {
                let counts = allocation_counter::measure(go);
                assert_eq!(counts.count_total, 0, "{file}: {counts:?}");
            } else {
                go();
            }
        };
        tick(false);
        tick(true);
    }
}

/// With its true parameters and no adaptation, the proposed law makes a UR5's tip error obey
/// `ë + K_v ė + K_p e = 0` toward a fixed target (`a_remote = 0`, no force): critically damped
/// here (`K_v = 20`, `K_p = 100`), `|e(t)| = |e(0)| (1 + 10 t) e^(−10 t)` for an orientation
/// error that starts at rest, while the translation, already on target, stays there. This pins
/// the orientation rows (the sign of the log map, `J̇q̇`'s angular part) that planar2 cannot.
#[test]
fn a_ur5_with_its_true_parameters_turns_to_a_target_pose_as_the_error_dynamics_say() {
    let chain = teleop_urdf::chain_from_file(robot("ur5_robot.urdf"), "tool0").unwrap();
    let q0 = [0.0, -1.2, 1.5, -1.9, -1.571, 0.0];
    let mut plant = ChainPlant::new(chain.clone(), &q0, 0.001, 4);
    let mut gains = TaskGains::from_config(&ControllerConfig {
        kmv: 20.0,
        kmp: 100.0,
        ..ControllerConfig::default()
    });
    gains.orientation_length = 0.1;
    let truth = chain.parameters();
    let cfg = ChainControllerConfig {
        task: TaskKind::Pose,
        gains,
        posture: Posture {
            q0: q0.to_vec(),
            kp: 100.0,
            kv: 20.0,
        },
        bounds: ParameterBounds::around(&truth, 1.0, 0.5),
        estimates: truth,
        rates: vec![0.0; 60],
    };
    let mut law = ChainProposed::new(&chain, &cfg, Side::Master, 0.001);
    let mut target = *plant.sense();
    let axis = Vector3::new(0.3, -0.4, 1.0).normalize();
    target.pose.rotation =
        teleop_model::chain::spatial::axis_rotation(&axis, 0.1) * target.pose.rotation;
    let (p0, e0) = (target.pose.translation, 0.1);
    let mut tau = DVector::zeros(6);
    for k in 0..=500 {
        let x = *plant.sense();
        let t = k as f64 * 0.001;
        let e = teleop_model::task::rotation_error(&x.pose.rotation, &target.pose.rotation);
        let want = e0 * (1.0 + 10.0 * t) * (-10.0 * t).exp();
        assert!(
            (e.norm() - want).abs() < 0.02 * e0,
            "t = {t}: |e| {} vs {want}",
            e.norm()
        );
        // About the target's axis all along (first order in the error).
        assert!((e.normalize() + axis).norm() < 0.05, "t = {t}: {e}");
        assert!((x.pose.translation - p0).norm() < 1e-6, "t = {t}");
        tau.copy_from(law.command(&ChainInputs {
            q: plant.q(),
            qd: plant.qd(),
            qdd: plant.qdd(),
            local: x,
            remote: target,
            local_force: Vector6::zeros(),
            remote_force: Vector6::zeros(),
            remote_age: 0,
        }));
        plant.advance(&tau, &Vector6::zeros());
    }
}

/// A simulated plant can blow up (the closed-form robot's fuzz case): the chain laws then
/// command something non-finite, which the robot around them treats as a fault, and the plant
/// stays non-finite, rather than either panicking.
#[test]
fn a_state_gone_to_nan_gives_non_finite_torques_not_a_panic() {
    let chain = teleop_urdf::chain_from_file(robot("ur5_robot.urdf"), "tool0").unwrap();
    let pi = chain.parameters();
    let mut gains = TaskGains::from_config(&ControllerConfig::default());
    gains.orientation_length = 0.1;
    let cfg = ChainControllerConfig {
        task: TaskKind::Pose,
        gains,
        posture: Posture {
            q0: vec![0.0; 6],
            kp: 100.0,
            kv: 20.0,
        },
        bounds: ParameterBounds::around(&pi, 1.0, 0.5),
        estimates: pi,
        rates: vec![0.1; 60],
    };
    let nan = [f64::NAN; 6];
    let s = ChainInputs {
        q: &nan,
        qd: &nan,
        qdd: &nan,
        local: TaskMotion::at_rest(Pose::IDENTITY),
        remote: TaskMotion::at_rest(Pose::IDENTITY),
        local_force: Vector6::zeros(),
        remote_force: Vector6::zeros(),
        remote_age: 0,
    };
    let finite = |t: &DVector<f64>| t.iter().all(|x| x.is_finite());
    let mut proposed = ChainProposed::new(&chain, &cfg, Side::Master, 0.001);
    assert!(!finite(proposed.command(&s)));
    let mut baseline = ChainBaseline::new(&chain, &cfg, Side::Slave, 0.001);
    assert!(!finite(baseline.command(&s)));
    let mut pd = ChainPd::new(&chain, &cfg, Side::Master, 0.001);
    assert!(!finite(pd.command(&s)));
    let mut plant = ChainPlant::new(chain, &[0.1; 6], 0.001, 1);
    plant.advance(&DVector::from_element(6, f64::NAN), &Vector6::zeros());
    plant.advance(&DVector::zeros(6), &Vector6::zeros());
    assert!(plant.q().iter().all(|x| x.is_nan()));
}
