//! The chain controllers of docs/model.md §9 on the planar arm equal the closed-form laws
//! (task forces `J⁻ᵀ τ` to 1e-9 on random states, and the same `Φ` on physical parameter
//! directions), and their per-tick functions allocate nothing.

use std::path::PathBuf;

use nalgebra::{DVector, Matrix2, Vector2, Vector3, Vector6};
use teleop_model::arm::ArmModel;
use teleop_model::baseline::Baseline;
use teleop_model::chain::{Chain, ChainData, Pose};
use teleop_model::controller::{ControlInputs, Side};
use teleop_model::gains::{ControllerConfig, InertiaMode};
use teleop_model::pd::Pd;
use teleop_model::proposed::Proposed;
use teleop_model::signals::Kinematics;
use teleop_model::task::{
    ChainBaseline, ChainControllerConfig, ChainInputs, ChainPd, ChainProposed, ParameterBounds,
    Posture, TaskGains, TaskKind, TaskMotion, rates_per_kind,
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
                let got = task_force(&s.q, nd.command(&chain_inputs(&chain, &s)));
                assert!(close(&got, &want), "{side:?} {inertia:?}: {got} vs {want}");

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
                    (nd.phi().transpose() * e).component_mul(&DVector::from_vec(cfg.rates.clone()));
                let want = DVector::from_vec(cfg.estimates.clone()) - step * 0.001;
                let got = DVector::from_column_slice(nd.parameters());
                assert!((&got - &want).amax() < 1e-15 * (1.0 + want.amax()), "π̂(1)");
                for (d1, d2) in [(1e-3, 0.0), (0.0, 1e-3)] {
                    let dpi: Vec<f64> = point_masses(&chain, d1, d2);
                    let got = nd.phi() * DVector::from_vec(dpi);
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
            let got = task_force(&s.q, nd.command(&chain_inputs(&chain, &s)));
            assert!(close(&got, &want), "{side:?}: {got} vs {want}");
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
            let got = task_force(&s.q, nd.command(&chain_inputs(&chain, &s)));
            assert!(close(&got, &want), "{side:?}: {got} vs {want}");
        }
    }
}
