//! The shipped URDF scenarios through the reference run, that is through the roles' own step
//! functions (docs/results.md, "Two Pandas"): the proposed controller tracks the slave Panda to
//! the master's far closer than the baseline does, its mass estimates stay in their box, and the
//! slave pressed into panda-wall's wall feels it and sends it back, where the master renders it.
//!
//! Unoptimised, 20 s of two Pandas take minutes, so these are ignored in the dev profile; the
//! ci profile runs them in seconds:
//! `cargo test --profile ci -p teleop-reference --test chains -- --nocapture`.

use std::path::PathBuf;

use teleop_model::signals::{Health, translation};
use teleop_reference::Simulation;
use teleop_scenario::Scenario;

fn scenario(name: &str, overrides: &[&str]) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios")
        .join(name);
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scenario::load(&path, &overrides).unwrap_or_else(|e| panic!("{e}"))
}

/// What a run through the reference gives.
struct Run {
    /// RMS of `|x_m − x_s|` (translation), m.
    rms: f64,
    /// Largest `|f_e|`, N.
    peak_contact: f64,
    /// RMS of `f_h − f_e` along +x while in contact, N.
    contact_force_rms: f64,
    /// Ticks in contact.
    contact_ticks: u64,
    /// RMS of `f_e` along +x while in contact, and of `−f_m − f_e` (the master's rendered force
    /// against the contact: the felt-force error's numerator at shift 0), N.
    contact_rms: f64,
    felt_rms: f64,
    /// The slave's estimated masses at the end, and the truth's.
    slave_masses: (Vec<f64>, Vec<f64>),
    /// Every tick nominal.
    nominal: bool,
    ticks: u64,
}

fn run(scenario: &Scenario) -> Run {
    let mut sim = Simulation::new(scenario);
    let (mut sum, mut ticks, mut nominal) = (0.0, 0u64, true);
    let (mut peak, mut contact_sq, mut contact_ticks) = (0.0f64, 0.0, 0u64);
    let (mut f_e_sq, mut felt_sq) = (0.0, 0.0);
    let mut last = None;
    while let Some(tick) = sim.step() {
        let [m, s] = tick.tips;
        let e = translation(&(m.x - s.x)).norm();
        sum += e * e;
        ticks += 1;
        let [f_h, f_e] = tick.forces;
        let contact = translation(&f_e).norm();
        if contact > 0.0 {
            // Along the wall's normal (+x): the hand's other components meet no wall.
            contact_ticks += 1;
            contact_sq += (f_h[0] - f_e[0]).powi(2);
            f_e_sq += f_e[0].powi(2);
            felt_sq += (-tick.master.command[0] - f_e[0]).powi(2);
        }
        peak = peak.max(contact);
        if nominal
            && (tick.master.health != Health::Nominal || tick.slave.health != Health::Nominal)
        {
            println!(
                "tick {}: master {:?}, slave {:?}",
                ticks, tick.master.health, tick.slave.health
            );
        }
        nominal &= tick.master.health == Health::Nominal && tick.slave.health == Health::Nominal;
        last = Some(tick.slave.arm);
    }
    let arm = last.expect("a tick");
    let n = arm.joints as usize;
    let truth = scenario.slave.true_estimates();
    Run {
        rms: (sum / ticks as f64).sqrt(),
        peak_contact: peak,
        contact_force_rms: (contact_sq / contact_ticks.max(1) as f64).sqrt(),
        contact_ticks,
        contact_rms: (f_e_sq / contact_ticks.max(1) as f64).sqrt(),
        felt_rms: (felt_sq / contact_ticks.max(1) as f64).sqrt(),
        slave_masses: (arm.masses.as_slice()[..n].to_vec(), truth),
        nominal,
        ticks,
    }
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "minutes unoptimised; --profile ci runs it in seconds"
)]
fn two_pandas_in_free_motion_track_closer_under_the_proposed_controller() {
    let proposed = run(&scenario("panda-free.toml", &[]));
    let baseline = run(&scenario("panda-free.toml", &["controller.kind=baseline"]));
    for (name, r) in [("proposed", &proposed), ("baseline", &baseline)] {
        println!(
            "panda-free {name}: RMS |x_m - x_s| {:.3} mm over {} ticks, slave m̂ {:?} (truth {:?})",
            1e3 * r.rms,
            r.ticks,
            r.slave_masses.0,
            r.slave_masses.1
        );
        assert_eq!(r.ticks, 20_000, "{name}");
        assert!(r.nominal, "{name}: a robot left its nominal state");
        assert!(r.slave_masses.0.iter().all(|m| m.is_finite() && *m > 0.0));
    }
    // The in-process chain laws gave 0.064 mm against 1.52 mm (docs/model.md §9.8); through the
    // roles the hand is the operator's impedance and the sine's ellipse.
    assert!(proposed.rms < 1e-3, "proposed {} m", proposed.rms);
    assert!(
        baseline.rms > 3.0 * proposed.rms,
        "baseline {} m against proposed {} m",
        baseline.rms,
        proposed.rms
    );
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "minutes unoptimised; --profile ci runs it in seconds"
)]
fn a_panda_pressed_into_the_wall_sends_its_force_back() {
    let r = run(&scenario("panda-wall.toml", &[]));
    println!(
        "panda-wall: RMS |x_m - x_s| {:.3} mm, {} ticks in contact, peak f_e {:.1} N, \
         RMS f_h - f_e along x in contact {:.2} N, RMS -f_m - f_e {:.2} N against RMS f_e {:.2} N",
        1e3 * r.rms,
        r.contact_ticks,
        r.peak_contact,
        r.contact_force_rms,
        r.felt_rms,
        r.contact_rms
    );
    assert!(r.nominal);
    // The hand pushes forward half of each period: contact, and a force worth the name.
    assert!(
        r.contact_ticks > 2_000,
        "{} ticks in contact",
        r.contact_ticks
    );
    assert!(r.peak_contact > 5.0, "peak f_e {} N", r.peak_contact);
    // The master feels what the slave touches: the operator's force and the contact force agree
    // in contact to within a fraction of the contact force.
    assert!(
        r.contact_force_rms < 0.5 * r.peak_contact,
        "RMS |f_h - f_e| {} N against a peak of {} N",
        r.contact_force_rms,
        r.peak_contact
    );
    // And the master's actuator renders it: what its joint torques amount to at the tip beyond
    // the arm's weight (docs/model.md §9.9) pushes back against the hand with the contact's
    // force (0.36 of it off, RMS, on 2026-12-25; a master that rendered nothing would be 1).
    assert!(
        r.felt_rms < 0.5 * r.contact_rms,
        "RMS |-f_m - f_e| {} N against RMS f_e {} N",
        r.felt_rms,
        r.contact_rms
    );
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "minutes unoptimised; --profile ci runs it in seconds"
)]
fn two_ur5s_follow_position_and_orientation() {
    let r = run(&scenario("ur5.toml", &[]));
    println!(
        "ur5: RMS |x_m - x_s| {:.3} mm over {} ticks",
        1e3 * r.rms,
        r.ticks
    );
    assert_eq!(r.ticks, 20_000);
    assert!(r.nominal);
    assert!(r.rms < 2e-3, "{} m", r.rms);
}
