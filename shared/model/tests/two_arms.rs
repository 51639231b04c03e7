//! Two arms in-process under the chain controllers of docs/model.md §9 (§9.8 has the numbers):
//! the master pushed by a 3-D sinusoidal hand force through a spring–damper hand, the slave in
//! free motion carrying a 0.5 kg payload the master does not, each controller starting from half
//! its own arm's parameters, 20 s at 1 kHz. Two Pandas with a translation task (m = 3, four
//! redundant joints held by the posture) and two UR5s with a pose task (m = 6, no redundancy).
//!
//! In the dev profile these runs take minutes (nalgebra unoptimised), so they are ignored there;
//! the ci profile runs each in about a second:
//! `cargo test --profile ci -p teleop-model --test two_arms -- --nocapture`.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use nalgebra::{DVector, Matrix3, Vector3, Vector6};
use teleop_model::chain::{Chain, Inertia, Joint};
use teleop_model::chain_plant::ChainPlant;
use teleop_model::controller::Side;
use teleop_model::gains::InertiaMode;
use teleop_model::task::{
    ChainBaseline, ChainControllerConfig, ChainInputs, ChainPd, ChainProposed, Estimates,
    ParameterBounds, Posture, TaskGains, TaskKind, rates_per_kind, rotation_error,
};

const PERIOD_S: f64 = 0.001;
const SECONDS: f64 = 20.0;

fn robot(file: &str, tip: &str) -> Chain {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/robots")
        .join(file);
    teleop_urdf::chain_from_file(path, tip).unwrap()
}

/// `chain` holding `mass` kg more at its tip (a point mass: a tool the slave holds).
fn with_payload(chain: &Chain, mass: f64) -> Chain {
    let mut joints: Vec<Joint> = chain.joints().to_vec();
    let last = joints.last_mut().unwrap();
    let load = Inertia::new(mass, chain.tip().translation, Matrix3::zeros());
    last.inertia = last.inertia.add(&load);
    Chain::with_gravity(joints, *chain.tip(), chain.gravity()).unwrap()
}

/// One experiment: the arm, its start (also the posture), the task, and the hand.
struct Setup {
    master: Chain,
    slave: Chain,
    q0: Vec<f64>,
    task: TaskKind,
    /// The hand holds the handle's orientation only where the task couples it: an uncoupled
    /// moment on the master alone would be a disturbance the slave never sees.
    hand_holds_orientation: bool,
}

fn pandas() -> Setup {
    let panda = robot("panda.urdf", "panda_hand");
    Setup {
        slave: with_payload(&panda, 0.5),
        master: panda,
        q0: vec![0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785],
        task: TaskKind::Translation,
        hand_holds_orientation: false,
    }
}

fn ur5s() -> Setup {
    let ur5 = robot("ur5_robot.urdf", "tool0");
    Setup {
        slave: with_payload(&ur5, 0.5),
        master: ur5,
        q0: vec![0.0, -1.2, 1.5, -1.9, -1.571, 0.0],
        task: TaskKind::Pose,
        hand_holds_orientation: true,
    }
}

/// The gains of docs/model.md §9.8: acceleration gains a Panda's wrist tolerates at 1 kHz, a
/// 5 kg virtual mass (`C = 0.2`), `ℓ = 0.1 m`, rates per kind of parameter.
fn config(setup: &Setup, truth: &Chain) -> ChainControllerConfig {
    let half: Vec<f64> = truth.parameters().iter().map(|p| 0.5 * p).collect();
    ChainControllerConfig {
        task: setup.task,
        gains: TaskGains {
            alpha: 1.0,
            kmv: 20.0,
            ksv: 20.0,
            kmp: 100.0,
            ksp: 100.0,
            c2: 0.2,
            c3: 0.2,
            inertia: InertiaMode::Adaptive,
            lambda: 20.0,
            kd: 300.0,
            pd_kp: 1000.0,
            pd_damping: 100.0,
            orientation_length: 0.1,
        },
        posture: Posture {
            q0: setup.q0.clone(),
            kp: 400.0,
            kv: 40.0,
        },
        // The truth (2 π̂(0)) is inside: each parameter within ±2 of its kind's largest nominal,
        // masses and diagonal inertias at a fifth of π̂(0) or more.
        bounds: ParameterBounds::around(&half, 2.0, 0.2),
        estimates: half,
        rates: rates_per_kind(truth.dof(), 1.0, 0.1, 0.01),
    }
}

trait Law {
    fn command(&mut self, s: &ChainInputs) -> &DVector<f64>;
    fn estimates(&self) -> Option<&Estimates>;
}

impl Law for ChainProposed {
    fn command(&mut self, s: &ChainInputs) -> &DVector<f64> {
        ChainProposed::command(self, s)
    }
    fn estimates(&self) -> Option<&Estimates> {
        Some(ChainProposed::estimates(self))
    }
}

impl Law for ChainBaseline {
    fn command(&mut self, s: &ChainInputs) -> &DVector<f64> {
        ChainBaseline::command(self, s)
    }
    fn estimates(&self) -> Option<&Estimates> {
        Some(ChainBaseline::estimates(self))
    }
}

impl Law for ChainPd {
    fn command(&mut self, s: &ChainInputs) -> &DVector<f64> {
        ChainPd::command(self, s)
    }
    fn estimates(&self) -> Option<&Estimates> {
        None
    }
}

#[derive(Clone, Copy, PartialEq, Debug)]
enum Kind {
    Proposed,
    Baseline,
    Pd,
}

fn law(kind: Kind, truth: &Chain, config: &ChainControllerConfig, side: Side) -> Box<dyn Law> {
    match kind {
        Kind::Proposed => Box::new(ChainProposed::new(truth, config, side, PERIOD_S)),
        Kind::Baseline => Box::new(ChainBaseline::new(truth, config, side, PERIOD_S)),
        Kind::Pd => Box::new(ChainPd::new(truth, config, side, PERIOD_S)),
    }
}

/// What a run gives.
struct Run {
    /// RMS of `|x_m − x_s|` over the run, m.
    rms: f64,
    /// Largest `|x_m − x_s|`, m.
    max: f64,
    /// RMS of `|log(R_m R_sᵀ)|`, rad.
    rms_orientation: f64,
    /// Largest `|q_i − q_0,i|` of either arm, rad.
    posture: f64,
    /// Largest `|x_m − x_m(0)|`, m.
    travel: f64,
    /// Both sides' estimated total mass over the truth's, at the end.
    mass_ratio: [f64; 2],
    refused: u64,
    in_bounds: bool,
    finite: bool,
    /// Mean cost of one side's `command`, this profile.
    per_tick: Duration,
}

fn run(setup: &Setup, kind: Kind) -> Run {
    let mut master = ChainPlant::new(setup.master.clone(), &setup.q0, PERIOD_S, 1);
    let mut slave = ChainPlant::new(setup.slave.clone(), &setup.q0, PERIOD_S, 1);
    let mut lm = law(
        kind,
        &setup.master,
        &config(setup, &setup.master),
        Side::Master,
    );
    let mut ls = law(
        kind,
        &setup.slave,
        &config(setup, &setup.slave),
        Side::Slave,
    );
    let (x0, r0) = (
        master.sense().pose.translation,
        master.sense().pose.rotation,
    );
    // The hand: f_h = f*(t) − B_h v − K_h (x − x(0)), and where it holds orientation
    // n_h = −K_hr log(R R(0)ᵀ) − B_hr ω.
    let (kh, bh, khr, bhr) = (1000.0, 50.0, 10.0, 0.5);
    let n = setup.master.dof();
    let (mut tau_m, mut tau_s) = (DVector::zeros(n), DVector::zeros(n));
    let ticks = (SECONDS / PERIOD_S).round() as usize;
    let (mut sum, mut sum_o, mut max, mut posture, mut travel) = (0.0, 0.0, 0.0f64, 0.0f64, 0.0f64);
    let mut finite = true;
    let mut spent = Duration::ZERO;
    for k in 0..ticks {
        let t = k as f64 * PERIOD_S;
        let (xm, xs) = (*master.sense(), *slave.sense());
        let tau = 2.0 * std::f64::consts::PI;
        let f_star = Vector3::new(
            20.0 * (tau * 0.5 * t).sin(),
            20.0 * (tau * 0.3 * t + 1.0).sin(),
            20.0 * (tau * 0.4 * t + 2.0).sin(),
        );
        let p = xm.pose.translation;
        let f_h = f_star - xm.velocity.fixed_rows::<3>(0) * bh - (p - x0) * kh;
        let n_h = if setup.hand_holds_orientation {
            -rotation_error(&xm.pose.rotation, &r0) * khr - xm.velocity.fixed_rows::<3>(3) * bhr
        } else {
            Vector3::zeros()
        };
        let wrench = Vector6::new(f_h.x, f_h.y, f_h.z, n_h.x, n_h.y, n_h.z);
        let start = Instant::now();
        tau_m.copy_from(lm.command(&ChainInputs {
            q: master.q(),
            qd: master.qd(),
            qdd: master.qdd(),
            local: xm,
            remote: xs,
            local_force: wrench,
            remote_force: Vector6::zeros(),
            remote_age: 0,
        }));
        tau_s.copy_from(ls.command(&ChainInputs {
            q: slave.q(),
            qd: slave.qd(),
            qdd: slave.qdd(),
            local: xs,
            remote: xm,
            local_force: Vector6::zeros(),
            remote_force: wrench,
            remote_age: 0,
        }));
        spent += start.elapsed();
        master.advance(&tau_m, &wrench);
        slave.advance(&tau_s, &Vector6::zeros());

        let e = (xm.pose.translation - xs.pose.translation).norm();
        let e_o = rotation_error(&xm.pose.rotation, &xs.pose.rotation).norm();
        sum += e * e;
        sum_o += e_o * e_o;
        max = max.max(e);
        travel = travel.max((p - x0).norm());
        for q in [master.q(), slave.q()] {
            for (qi, q0) in q.iter().zip(&setup.q0) {
                posture = posture.max((qi - q0).abs());
            }
        }
        if !(e.is_finite() && posture.is_finite()) {
            finite = false;
            break;
        }
    }
    let mut refused = 0;
    let mut in_bounds = true;
    let mut mass_ratio = [f64::NAN; 2];
    for (i, (l, truth)) in [(&lm, &setup.master), (&ls, &setup.slave)]
        .into_iter()
        .enumerate()
    {
        if let Some(e) = l.estimates() {
            refused += e.refused();
            in_bounds &= e.bounds().contains(e.current());
            let mass = |pi: &[f64]| pi.iter().step_by(10).sum::<f64>();
            mass_ratio[i] = mass(e.current()) / mass(&truth.parameters());
        }
    }
    Run {
        rms: (sum / ticks as f64).sqrt(),
        max,
        rms_orientation: (sum_o / ticks as f64).sqrt(),
        posture,
        travel,
        mass_ratio,
        refused,
        in_bounds,
        finite,
        per_tick: spent / (2 * ticks as u32),
    }
}

fn report(name: &str, kind: Kind, r: &Run) {
    println!(
        "{name} {kind:?}: |x_m − x_s| RMS {:.3} mm (max {:.3} mm), orientation RMS {:.2e} rad, \
         posture max {:.3} rad, hand travel max {:.1} mm, m̂/m {:.2} / {:.2}, refused {}, \
         command {:.1} µs",
        r.rms * 1e3,
        r.max * 1e3,
        r.rms_orientation,
        r.posture,
        r.travel * 1e3,
        r.mass_ratio[0],
        r.mass_ratio[1],
        r.refused,
        r.per_tick.as_secs_f64() * 1e6,
    );
}

/// Every run: finite, estimates in their box, posture bounded.
fn check_common(r: &Run, posture: f64) {
    assert!(r.finite, "the run blew up");
    assert!(r.in_bounds, "π̂ left its box");
    assert!(r.posture < posture, "posture {} rad", r.posture);
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "minutes unoptimised; --profile ci runs it in seconds"
)]
fn two_pandas_translation_proposed_baseline_and_pd() {
    let setup = pandas();
    let proposed = run(&setup, Kind::Proposed);
    let baseline = run(&setup, Kind::Baseline);
    let pd = run(&setup, Kind::Pd);
    for (kind, r) in [
        (Kind::Proposed, &proposed),
        (Kind::Baseline, &baseline),
        (Kind::Pd, &pd),
    ] {
        report("two Pandas, m = 3", kind, r);
        check_common(r, 0.6);
    }
    // Measured (docs/model.md §9.8): 0.064 mm, 1.52 mm, 25.2 mm.
    assert!(proposed.rms < 0.25e-3, "proposed RMS {} m", proposed.rms);
    assert!(baseline.rms < 5e-3, "baseline RMS {} m", baseline.rms);
    assert!(pd.rms < 0.06, "P+d RMS {} m", pd.rms);
    assert!(proposed.rms < baseline.rms);
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "minutes unoptimised; --profile ci runs it in seconds"
)]
fn two_ur5s_pose_proposed_and_baseline() {
    let setup = ur5s();
    let proposed = run(&setup, Kind::Proposed);
    let baseline = run(&setup, Kind::Baseline);
    for (kind, r) in [(Kind::Proposed, &proposed), (Kind::Baseline, &baseline)] {
        report("two UR5s, m = 6", kind, r);
        check_common(r, 0.6);
    }
    // Measured (docs/model.md §9.8): 0.44 mm and 1.63 mm.
    assert!(proposed.rms < 1.5e-3, "proposed RMS {} m", proposed.rms);
    assert!(baseline.rms < 5e-3, "baseline RMS {} m", baseline.rms);
    assert!(proposed.rms_orientation < 0.05 && baseline.rms_orientation < 0.05);
}
