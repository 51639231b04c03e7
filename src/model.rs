//! `teleop model URDF --tip LINK`: how the runtime reads an arm from its URDF, and what its chain
//! computes at one state, so that a person can check a robot description before a run depends on
//! it, and a tool can compare the numbers with its own (`--json`; the schema is in
//! docs/running.md, "Inspecting a URDF arm").
//!
//! Nothing here computes dynamics: the URDF is read by teleop-urdf and every number comes from
//! teleop-model's chain, exactly as a run would get them. This module checks the state it is
//! given, and lays the results out.

use std::io::Write;
use std::process::ExitCode;

use comfy_table::{CellAlignment, Table, presets};
use serde::Serialize;
use teleop_model::chain::{Chain, ChainData, JointKind};
use teleop_urdf::{Reading, UrdfError};

use crate::args::ModelArgs;
use crate::error::Error;

/// A URDF, a tip or a state `teleop model` will not report on: one line naming the file, the
/// element and the reason (exit 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Refused(pub String);

/// What `--json` prints; docs/running.md describes every field. Bump `SCHEMA` when a field
/// changes meaning or goes away (adding one is compatible).
#[derive(Serialize)]
struct Report {
    schema: &'static str,
    urdf: String,
    root: String,
    tip: String,
    gravity: f64,
    joints: Vec<JointReport>,
    mass: Masses,
    fixed_in_space: Vec<String>,
    locked: Vec<String>,
    state: State,
    tip_pose: TipPose,
    jacobian: Vec<Vec<f64>>,
    mass_matrix: Vec<Vec<f64>>,
    gravity_torques: Vec<f64>,
    tau: Vec<f64>,
    regressor: Vec<Vec<f64>>,
    parameters: Vec<f64>,
}

/// The schema's name and version, the report's first field.
const SCHEMA: &str = "teleop-model/1";

#[derive(Serialize)]
struct JointReport {
    name: String,
    #[serde(rename = "type")]
    kind: &'static str,
    axis: [f64; 3],
    /// `None` (JSON `null`) where the URDF sets no limit (a continuous joint's positions).
    lower: Option<f64>,
    upper: Option<f64>,
    velocity: Option<f64>,
    effort: Option<f64>,
    /// The body the joint moves, with everything welded to it.
    mass: f64,
    links: Vec<String>,
    /// Position, speed and effort units, for the tables (the JSON's are SI by kind).
    #[serde(skip)]
    units: [&'static str; 3],
}

#[derive(Serialize)]
struct Masses {
    moving: f64,
    fixed: f64,
    total: f64,
}

#[derive(Serialize)]
struct State {
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    /// Whether `q` is the default (zeros clamped into the limits) rather than `--q`.
    q_default: bool,
}

#[derive(Serialize)]
struct TipPose {
    position: [f64; 3],
    /// Row by row.
    rotation: [[f64; 3]; 3],
    rpy: [f64; 3],
}

/// `teleop model`.
pub fn main(args: &ModelArgs) -> Result<ExitCode, Error> {
    let file = args.urdf.display().to_string();
    let reading = teleop_urdf::read_file(&args.urdf, &args.tip).map_err(|e| refusal(&file, e))?;
    let chain = &reading.chain;
    let refuse = |reason: String| Refused(format!("{file}: {reason}"));
    let q_default = args.q.is_empty();
    let q = if q_default {
        default_positions(chain)
    } else {
        joint_vector(chain, "--q", &args.q, "position").map_err(refuse)?
    };
    check_limits(chain, &q).map_err(refuse)?;
    let qd = joint_vector(chain, "--qd", &args.qd, "speed").map_err(refuse)?;
    let qdd = joint_vector(chain, "--qdd", &args.qdd, "acceleration").map_err(refuse)?;
    let report = report(
        &file,
        &reading,
        State {
            q,
            qd,
            qdd,
            q_default,
        },
    );
    let text = if args.json {
        let mut json = serde_json::to_string_pretty(&report).expect("a report always serialises");
        json.push('\n');
        json
    } else {
        human(&report)
    };
    // A reader that stops early (`| head`) is no failure of the command; any other is (exit 1).
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(Error::Failed(
            anyhow::Error::new(e).context("writing the report to stdout"),
        )),
        _ => Ok(ExitCode::SUCCESS),
    }
}

/// teleop-urdf's refusal as one line with the file in front (its `File` error has it already).
fn refusal(file: &str, e: UrdfError) -> Refused {
    let one_line = |s: String| s.split_whitespace().collect::<Vec<_>>().join(" ");
    match e {
        UrdfError::File { .. } => Refused(one_line(e.to_string())),
        e => Refused(format!("{file}: {}", one_line(e.to_string()))),
    }
}

/// The default state's positions: each joint at 0, clamped into its limits, so the URDF's own
/// zero configuration wherever the limits allow it (the Panda's joint 4, whose range is
/// [−3.0718, −0.0698] rad, sits at its upper limit).
fn default_positions(chain: &Chain) -> Vec<f64> {
    chain
        .joints()
        .iter()
        .map(|j| 0.0_f64.clamp(j.limits.lower, j.limits.upper))
        .collect()
}

/// `given` (one finite value a joint) or zeros where nothing was given.
fn joint_vector(chain: &Chain, flag: &str, given: &[f64], what: &str) -> Result<Vec<f64>, String> {
    let joints = chain.joints();
    if given.is_empty() {
        return Ok(vec![0.0; joints.len()]);
    }
    if given.len() != joints.len() {
        let names: Vec<&str> = joints.iter().map(|j| j.name.as_str()).collect();
        let values = if given.len() == 1 { "value" } else { "values" };
        return Err(format!(
            "{flag}: {} {values} for the chain's {} joints ({})",
            given.len(),
            joints.len(),
            names.join(", ")
        ));
    }
    if let Some((j, x)) = joints.iter().zip(given).find(|(_, x)| !x.is_finite()) {
        return Err(format!("{flag}: joint `{}`: {x} is not a {what}", j.name));
    }
    Ok(given.to_vec())
}

/// Positions within the joints' limits (inclusive): a state outside them is not the arm's.
fn check_limits(chain: &Chain, q: &[f64]) -> Result<(), String> {
    for (j, &x) in chain.joints().iter().zip(q) {
        let l = &j.limits;
        if !(l.lower..=l.upper).contains(&x) {
            let unit = units(j.kind)[0];
            return Err(format!(
                "--q: joint `{}` at {x} {unit} is outside its limits [{}, {}] {unit}",
                j.name, l.lower, l.upper
            ));
        }
    }
    Ok(())
}

/// Position, speed and effort units of a joint kind.
fn units(kind: JointKind) -> [&'static str; 3] {
    match kind {
        JointKind::Revolute => ["rad", "rad/s", "N·m"],
        JointKind::Prismatic => ["m", "m/s", "N"],
    }
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// A matrix (`nrows` × `ncols`, entry `at(i, j)`) as its rows.
fn rows(nrows: usize, ncols: usize, at: impl Fn(usize, usize) -> f64) -> Vec<Vec<f64>> {
    (0..nrows)
        .map(|i| (0..ncols).map(|j| at(i, j)).collect())
        .collect()
}

/// Everything the chain computes at `state`.
fn report(file: &str, reading: &Reading, state: State) -> Report {
    let chain = &reading.chain;
    let mut data = ChainData::new(chain);
    let (q, qd, qdd) = (&state.q, &state.qd, &state.qdd);
    let tip = *chain.forward_kinematics(&mut data, q);
    let r = &tip.rotation;
    let tip_pose = TipPose {
        position: tip.translation.into(),
        rotation: [0, 1, 2].map(|i| [r[(i, 0)], r[(i, 1)], r[(i, 2)]]),
        rpy: tip.rpy(),
    };
    let n = chain.dof();
    let j = chain.jacobian(&mut data, q);
    let jacobian = rows(6, n, |r, c| j[(r, c)]);
    let m = chain.crba(&mut data, q);
    let mass_matrix = rows(n, n, |r, c| m[(r, c)]);
    let gravity_torques = chain.gravity_torques(&mut data, q).as_slice().to_vec();
    let tau = chain.rnea(&mut data, q, qd, qdd).as_slice().to_vec();
    let y = chain.regressor(&mut data, q, qd, qdd);
    let regressor = rows(n, 10 * n, |r, c| y[(r, c)]);
    let joints: Vec<JointReport> = chain
        .joints()
        .iter()
        .zip(&reading.bodies)
        .map(|(j, links)| JointReport {
            name: j.name.clone(),
            kind: match j.kind {
                JointKind::Revolute => "revolute",
                JointKind::Prismatic => "prismatic",
            },
            axis: j.axis.into(),
            lower: finite(j.limits.lower),
            upper: finite(j.limits.upper),
            velocity: finite(j.limits.velocity),
            effort: finite(j.limits.effort),
            mass: j.inertia.mass(),
            links: links.clone(),
            units: units(j.kind),
        })
        .collect();
    let moving: f64 = joints.iter().map(|j| j.mass).sum();
    Report {
        schema: SCHEMA,
        urdf: file.to_string(),
        root: reading.root.clone(),
        tip: reading.tip.clone(),
        gravity: chain.gravity(),
        joints,
        mass: Masses {
            moving,
            fixed: reading.fixed_mass,
            total: moving + reading.fixed_mass,
        },
        fixed_in_space: reading.fixed_in_space.clone(),
        locked: reading.locked.clone(),
        state,
        tip_pose,
        jacobian,
        mass_matrix,
        gravity_torques,
        tau,
        regressor,
        parameters: chain.parameters(),
    }
}

/// `x` to 6 decimals, without the `-0.000000` of a round-off below them.
fn num(x: f64) -> String {
    let s = format!("{x:.6}");
    match s.strip_prefix('-') {
        Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_string(),
        _ => s,
    }
}

/// A limit as the URDF writes it, or `none`.
fn limit(x: Option<f64>) -> String {
    x.map_or_else(|| "none".into(), |x| x.to_string())
}

/// A table in the style of the run's tables, its columns from `numeric_from` on right-aligned.
fn table(header: Vec<String>, body: Vec<Vec<String>>, numeric_from: usize) -> Table {
    let mut t = Table::new();
    t.load_style(presets::UTF8_FULL_CONDENSED);
    let columns = header.len();
    t.set_header(header);
    for row in body {
        t.add_row(row);
    }
    for c in numeric_from..columns {
        if let Some(column) = t.column_mut(c) {
            column.set_cell_alignment(CellAlignment::Right);
        }
    }
    t
}

/// A matrix with labelled rows and columns, every entry by `num`.
fn matrix(corner: &str, columns: &[String], rows: &[(String, &[f64])]) -> Table {
    let header = std::iter::once(corner.to_string())
        .chain(columns.iter().cloned())
        .collect();
    let body = rows
        .iter()
        .map(|(label, values)| {
            std::iter::once(label.clone())
                .chain(values.iter().map(|&x| num(x)))
                .collect()
        })
        .collect();
    table(header, body, 1)
}

/// The parameters of one body, in Pinocchio's order, as column labels.
const PARAMETERS: [&str; 10] = [
    "m", "m·c_x", "m·c_y", "m·c_z", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz",
];

/// The report for a person: tables with units.
fn human(r: &Report) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let n = r.joints.len();
    let names: Vec<String> = r.joints.iter().map(|j| j.name.clone()).collect();
    let w = &mut out;
    let _ = writeln!(
        w,
        "{}: {} joints from {} to {}; gravity {} m/s² along −z of {}\n",
        r.urdf, n, r.root, r.tip, r.gravity, r.root
    );
    let header = [
        "joint",
        "type",
        "axis",
        "lower",
        "upper",
        "velocity",
        "effort",
        "units",
        "body mass kg",
        "links welded into the body",
    ];
    let body = r
        .joints
        .iter()
        .map(|j| {
            let axis = j.axis.map(|a| a.to_string()).join(", ");
            vec![
                j.name.clone(),
                j.kind.to_string(),
                format!("({axis})"),
                limit(j.lower),
                limit(j.upper),
                limit(j.velocity),
                limit(j.effort),
                j.units.join(", "),
                num(j.mass),
                j.links.join(", "),
            ]
        })
        .collect();
    let mut joints = table(header.map(String::from).to_vec(), body, 3);
    for c in [7, 9] {
        if let Some(column) = joints.column_mut(c) {
            column.set_cell_alignment(CellAlignment::Left);
        }
    }
    let _ = writeln!(w, "{joints}");
    let _ = writeln!(
        w,
        "mass: {} kg moving, {} kg fixed in space ({}), {} kg in all",
        num(r.mass.moving),
        num(r.mass.fixed),
        r.fixed_in_space.join(", "),
        num(r.mass.total)
    );
    if !r.locked.is_empty() {
        let _ = writeln!(
            w,
            "locked at 0, off the chain: {} (their links welded into the body that carries them)",
            r.locked.join(", ")
        );
    }

    let s = &r.state;
    let _ = writeln!(
        w,
        "\nstate ({}; q̇, q̈ zero unless given)",
        if s.q_default {
            "q: zeros clamped into the limits"
        } else {
            "q: --q"
        }
    );
    let state: Vec<(String, &[f64])> = vec![
        ("q (rad | m)".into(), &s.q),
        ("q̇ (rad/s | m/s)".into(), &s.qd),
        ("q̈ (rad/s² | m/s²)".into(), &s.qdd),
    ];
    let _ = writeln!(w, "{}", matrix("", &names, &state));

    let p = &r.tip_pose;
    let _ = writeln!(w, "\ntip {} in {}", r.tip, r.root);
    let xyz = ["x", "y", "z"].map(String::from);
    let rotation: Vec<(String, &[f64])> = p
        .rotation
        .iter()
        .zip(&xyz)
        .map(|(row, axis)| (format!("rotation, row {axis}"), row.as_slice()))
        .collect();
    let mut pose = vec![("position (m)".to_string(), p.position.as_slice())];
    pose.extend(rotation);
    pose.push(("roll, pitch, yaw (rad)".into(), p.rpy.as_slice()));
    let _ = writeln!(w, "{}", matrix("", &xyz, &pose));

    let _ = writeln!(
        w,
        "\nJacobian J (6 × {n}, LOCAL_WORLD_ALIGNED: J q̇ = (ṗ_tip m/s, ω_tip rad/s) in {}'s axes)",
        r.root
    );
    let labels = ["ṗ_x", "ṗ_y", "ṗ_z", "ω_x", "ω_y", "ω_z"];
    let jac: Vec<(String, &[f64])> = r
        .jacobian
        .iter()
        .zip(labels)
        .map(|(row, l)| (l.to_string(), row.as_slice()))
        .collect();
    let _ = writeln!(w, "{}", matrix("", &names, &jac));

    let _ = writeln!(
        w,
        "\nmass matrix M(q) (kg·m² between revolute joints, kg between prismatic ones, kg·m across)"
    );
    let m: Vec<(String, &[f64])> = names
        .iter()
        .zip(&r.mass_matrix)
        .map(|(l, row)| (l.clone(), row.as_slice()))
        .collect();
    let _ = writeln!(w, "{}", matrix("", &names, &m));

    let _ = writeln!(
        w,
        "\ntorques (N·m revolute, N prismatic): g(q), and RNEA's τ = M(q) q̈ + C(q, q̇) q̇ + g(q)"
    );
    let torques: Vec<(String, &[f64])> =
        vec![("g(q)".into(), &r.gravity_torques), ("τ".into(), &r.tau)];
    let _ = writeln!(w, "{}", matrix("", &names, &torques));

    let columns: Vec<String> = PARAMETERS.map(String::from).to_vec();
    let _ = writeln!(
        w,
        "\ninertial parameters π ({} = 10 × {n}), one row a body, in its joint frame: m kg, m·c kg·m, \
         I kg·m² about the frame's origin",
        10 * n
    );
    let pi: Vec<(String, &[f64])> = names
        .iter()
        .zip(r.parameters.chunks(10))
        .map(|(l, v)| (l.clone(), v))
        .collect();
    let _ = writeln!(w, "{}", matrix("body of", &columns, &pi));

    let _ = writeln!(
        w,
        "\nregressor Y ({n} × {}), τ = Y π: one block a body (its 10 columns), rows the joints",
        10 * n
    );
    for (b, body) in names.iter().enumerate() {
        let block: Vec<(String, &[f64])> = names
            .iter()
            .zip(&r.regressor)
            .map(|(l, row)| (l.clone(), &row[10 * b..10 * b + 10]))
            .collect();
        let _ = writeln!(w, "body of {body}\n{}", matrix("", &columns, &block));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn num_drops_the_sign_of_a_round_off() {
        assert_eq!(num(-1e-12), "0.000000");
        assert_eq!(num(-0.0), "0.000000");
        assert_eq!(num(-0.25), "-0.250000");
        assert_eq!(num(1.5), "1.500000");
    }

    #[test]
    fn a_limit_is_the_urdfs_number_or_none() {
        assert_eq!(limit(Some(-3.0718)), "-3.0718");
        assert_eq!(limit(Some(87.0)), "87");
        assert_eq!(limit(None), "none");
    }

    #[test]
    fn a_urdf_refusal_is_one_line_with_the_file_in_front() {
        let e = UrdfError::Xml("bad\n  at line 3".into());
        assert_eq!(
            refusal("r.urdf", e).to_string(),
            "r.urdf: unparseable URDF: bad at line 3"
        );
    }
}
