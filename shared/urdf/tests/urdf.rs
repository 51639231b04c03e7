//! The URDF reader: planar2.urdf is the closed-form arm of docs/model.md §1; the Panda and the
//! UR5 of assets/robots read as 7 and 6 joints; fixed joints and off-chain subtrees weld into
//! their bodies by the parallel-axis theorem; and each kind of bad file is refused, naming the
//! element and the reason.

use std::path::PathBuf;

use approx::assert_relative_eq;
use nalgebra::{Matrix3, Vector2, Vector3};
use teleop_model::arm::ArmModel;
use teleop_model::chain::{Chain, ChainData, Inertia, JointKind, Pose};
use teleop_urdf::{UrdfError, chain_from_file, chain_from_str, read_file, read_str};

fn robot(file: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/robots")
        .join(file)
}

/// A seeded uniform draw in `[lo, hi)` (SplitMix64), so that the states are the same each run.
fn uniform(state: &mut u64, lo: f64, hi: f64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    lo + (hi - lo) * (((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64)
}

#[test]
fn planar2_urdf_is_the_closed_form_arm() {
    let chain = chain_from_file(robot("planar2.urdf"), "tip").unwrap();
    let arm = ArmModel::PAPER;
    assert_eq!(chain.dof(), 2);
    assert!(
        chain
            .joints()
            .iter()
            .all(|j| j.limits.upper == f64::INFINITY)
    );
    let mut data = ChainData::new(&chain);
    let mut seed = 2;
    for _ in 0..500 {
        let mut draw = |r: f64| [uniform(&mut seed, -r, r), uniform(&mut seed, -r, r)];
        let (q, qd) = (draw(std::f64::consts::PI), draw(3.0));
        let (qv, qdv) = (Vector2::from(q), Vector2::from(qd));

        let tip = chain.forward_kinematics(&mut data, &q).translation;
        let x = arm.forward_kinematics(&qv);
        assert_relative_eq!(tip, Vector3::new(x[0], x[1], 0.0), epsilon = 1e-9);
        let j = chain
            .jacobian(&mut data, &q)
            .fixed_view::<2, 2>(0, 0)
            .into_owned();
        assert_relative_eq!(j, arm.jacobian(&qv), epsilon = 1e-9);
        let jdqd = chain
            .jdot_qdot(&mut data, &q, &qd)
            .fixed_rows::<2>(0)
            .into_owned();
        assert_relative_eq!(jdqd, arm.jdot_qdot(&qv, &qdv), epsilon = 1e-9);
        let m = chain
            .crba(&mut data, &q)
            .fixed_view::<2, 2>(0, 0)
            .into_owned();
        assert_relative_eq!(m, arm.joint_inertia(&qv), epsilon = 1e-9);
        let g = chain
            .gravity_torques(&mut data, &q)
            .fixed_rows::<2>(0)
            .into_owned();
        assert_relative_eq!(g, Vector2::zeros(), epsilon = 1e-9);
        let nle = chain
            .nonlinear_effects(&mut data, &q, &qd)
            .fixed_rows::<2>(0)
            .into_owned();
        assert_relative_eq!(nle - g, arm.joint_bias(&qv, &qdv), epsilon = 1e-9);
    }
}

#[test]
fn the_panda_and_ur5_urdfs_read_as_their_arms() {
    let panda = chain_from_file(robot("panda.urdf"), "panda_hand").unwrap();
    let names: Vec<&str> = panda.joints().iter().map(|j| j.name.as_str()).collect();
    assert_eq!(
        names,
        (1..=7)
            .map(|i| format!("panda_joint{i}"))
            .collect::<Vec<_>>()
    );
    let j4 = &panda.joints()[3];
    assert_eq!((j4.limits.lower, j4.limits.upper), (-3.0718, -0.0698));
    assert_eq!((j4.limits.velocity, j4.limits.effort), (2.175, 87.0));
    // The last body: link 7, link 8 (massless), the hand and both fingers at rest.
    let last = panda.joints()[6].inertia.mass();
    assert_relative_eq!(last, 0.735522 + 0.73 + 2.0 * 0.015, epsilon = 1e-12);
    // Tip at link 8 or at the hand: the same bodies, a tip turned by −45° about z.
    let at_flange = chain_from_file(robot("panda.urdf"), "panda_link8").unwrap();
    assert_eq!(at_flange.joints(), panda.joints());
    let turn = at_flange.tip().inverse().compose(panda.tip());
    assert_relative_eq!(
        turn.rotation,
        Pose::from_xyz_rpy([0.0; 3], [0.0, 0.0, -std::f64::consts::FRAC_PI_4]).rotation,
        epsilon = 1e-15
    );

    let ur5 = chain_from_file(robot("ur5_robot.urdf"), "tool0").unwrap();
    let names: Vec<&str> = ur5.joints().iter().map(|j| j.name.as_str()).collect();
    let expected = [
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
        "wrist_1_joint",
        "wrist_2_joint",
        "wrist_3_joint",
    ];
    assert_eq!(names, expected);
    assert!(ur5.joints().iter().all(|j| j.kind == JointKind::Revolute));
    // At q = 0 the arm lies flat along x: the shoulder lift's quarter turn about y lays the
    // upper arm (0.425) and the forearm (0.39225) along x and the second quarter turn points the
    // last wrist (0.09465) down; the offsets 0.13585 − 0.1197 + 0.093 + 0.0823 are along y.
    let mut data = ChainData::new(&ur5);
    let tip = ur5.forward_kinematics(&mut data, &[0.0; 6]).translation;
    let expected = Vector3::new(
        0.425 + 0.39225,
        0.13585 - 0.1197 + 0.093 + 0.0823,
        0.089159 - 0.09465,
    );
    // The file's quarter turns are 1.57079632679, not π/2: 1e-9 is their round-off.
    assert_relative_eq!(tip, expected, epsilon = 1e-9);
}

/// One revolute joint whose body is two links welded by a fixed joint, with an extra moving
/// subtree hanging off it.
const WELDED: &str = r#"<robot name="welded">
  <link name="base"/>
  <joint name="hinge" type="revolute">
    <parent link="base"/><child link="a"/>
    <origin xyz="0.1 0.2 0.3" rpy="0.1 0.2 0.3"/>
    <axis xyz="0 1 1"/>
    <limit lower="-1" upper="1" velocity="2" effort="30"/>
  </joint>
  <link name="a">
    <inertial>
      <origin xyz="0.1 0 0.05" rpy="0.5 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.02" ixy="0.001" ixz="0" iyy="0.03" iyz="0.002" izz="0.04"/>
    </inertial>
  </link>
  <joint name="weld" type="fixed">
    <parent link="a"/><child link="b"/>
    <origin xyz="0.4 -0.1 0" rpy="0 0.7 -0.2"/>
  </joint>
  <link name="b">
    <inertial>
      <origin xyz="0 0.2 0" rpy="0 0 1.0"/>
      <mass value="3"/>
      <inertia ixx="0.05" ixy="0" ixz="0.003" iyy="0.01" iyz="0" izz="0.02"/>
    </inertial>
  </link>
  <joint name="finger" type="prismatic">
    <parent link="b"/><child link="c"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.04" velocity="0.2" effort="100"/>
  </joint>
  <link name="c">
    <inertial>
      <origin xyz="0.01 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
</robot>"#;

/// One link's inertial in the body frame, by hand: the centre of mass `M (origin xyz)` and the
/// tensor `R I Rᵀ` with `R` the link's rotation in the body composed with the inertial's rpy.
fn by_hand(
    link: Pose,
    xyz: [f64; 3],
    rpy: [f64; 3],
    mass: f64,
    i: [f64; 6],
) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let frame = link.compose(&Pose::from_xyz_rpy(xyz, rpy));
    let tensor = Matrix3::new(i[0], i[1], i[2], i[1], i[3], i[4], i[2], i[4], i[5]);
    (
        mass,
        frame.translation,
        frame.rotation * tensor * frame.rotation.transpose(),
    )
}

#[test]
fn urdf_fixed_joints_and_off_chain_subtrees_weld_by_the_parallel_axis_theorem() {
    let chain = chain_from_str(WELDED, "b").unwrap();
    assert_eq!(chain.dof(), 1);
    let b = Pose::from_xyz_rpy([0.4, -0.1, 0.0], [0.0, 0.7, -0.2]);
    let c = b.compose(&Pose::from_xyz_rpy([0.0, 0.0, 0.1], [0.0; 3]));
    let parts = [
        by_hand(
            Pose::IDENTITY,
            [0.1, 0.0, 0.05],
            [0.5, 0.0, 0.0],
            2.0,
            [0.02, 0.001, 0.0, 0.03, 0.002, 0.04],
        ),
        by_hand(
            b,
            [0.0, 0.2, 0.0],
            [0.0, 0.0, 1.0],
            3.0,
            [0.05, 0.0, 0.003, 0.01, 0.0, 0.02],
        ),
        by_hand(
            c,
            [0.01, 0.0, 0.0],
            [0.0; 3],
            0.5,
            [0.001, 0.0, 0.0, 0.001, 0.0, 0.001],
        ),
    ];
    // Parallel axes written out: c = Σ m_k c_k / m, I_c = Σ I_k + m_k (|d_k|² 1 − d_k d_kᵀ).
    let mass: f64 = parts.iter().map(|p| p.0).sum();
    let com = parts.iter().map(|p| p.1 * p.0).sum::<Vector3<f64>>() / mass;
    let about_com: Matrix3<f64> = parts
        .iter()
        .map(|(m, ck, ik)| {
            let d = ck - com;
            ik + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * *m
        })
        .sum();
    let body = &chain.joints()[0].inertia;
    assert_relative_eq!(body.mass(), mass, epsilon = 1e-14);
    assert_relative_eq!(body.com(), com, epsilon = 1e-14);
    assert_relative_eq!(body.about_com(), about_com, epsilon = 1e-14);
    let expected = Inertia::new(mass, com, about_com).parameters();
    for (got, want) in body.parameters().iter().zip(expected) {
        assert_relative_eq!(*got, want, epsilon = 1e-14);
    }
    // The joint: placement from <origin>, the axis normalised, the limits as given.
    let hinge = &chain.joints()[0];
    assert_eq!(
        hinge.placement,
        Pose::from_xyz_rpy([0.1, 0.2, 0.3], [0.1, 0.2, 0.3])
    );
    assert_relative_eq!(
        hinge.axis,
        Vector3::new(0.0, 1.0, 1.0).normalize(),
        epsilon = 1e-15
    );
    assert_eq!(
        (
            hinge.limits.lower,
            hinge.limits.upper,
            hinge.limits.velocity,
            hinge.limits.effort
        ),
        (-1.0, 1.0, 2.0, 30.0)
    );
    assert_relative_eq!(chain.tip().translation, b.translation, epsilon = 1e-15);
    // The tip past the finger: the finger is now on the chain, a second degree of freedom.
    let longer = chain_from_str(WELDED, "c").unwrap();
    assert_eq!(longer.dof(), 2);
    assert_eq!(longer.joints()[1].kind, JointKind::Prismatic);
    assert_eq!(longer.joints()[1].placement, c);
}

/// What the reader welded and locked, as `teleop model` reports it.
#[test]
fn a_urdf_reading_says_what_was_welded_fixed_and_locked() {
    let heavy_base = WELDED.replace(
        r#"<link name="base"/>"#,
        r#"<link name="base"><inertial><mass value="1.5"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>"#,
    );
    let reading = read_str(&heavy_base, "b").unwrap();
    assert_eq!((reading.root.as_str(), reading.tip.as_str()), ("base", "b"));
    assert_eq!(reading.bodies, [vec!["a", "b", "c"]]);
    assert_eq!(reading.fixed_in_space, ["base"]);
    assert_eq!(reading.fixed_mass, 1.5);
    assert_eq!(reading.locked, ["finger"]);
    assert_eq!(reading.chain, chain_from_str(&heavy_base, "b").unwrap());
    let longer = read_str(&heavy_base, "c").unwrap();
    assert_eq!(longer.bodies, [vec!["a", "b"], vec!["c"]]);
    assert!(longer.locked.is_empty());

    let panda = read_file(robot("panda.urdf"), "panda_hand").unwrap();
    assert_eq!(panda.root, "panda_link0");
    assert_eq!(panda.bodies[0], ["panda_link1"]);
    assert_eq!(
        panda.bodies[6],
        [
            "panda_link7",
            "panda_link8",
            "panda_hand",
            "panda_hand_tcp",
            "panda_leftfinger",
            "panda_rightfinger"
        ]
    );
    assert_eq!(panda.fixed_in_space, ["panda_link0"]);
    assert_eq!(panda.fixed_mass, 0.629769);
    assert_eq!(panda.locked, ["panda_finger_joint1", "panda_finger_joint2"]);
}

/// The error's message for `text` with tip `tip`.
fn refusal(text: &str, tip: &str) -> String {
    let err = chain_from_str(text, tip).unwrap_err();
    err.to_string()
}

fn with_joint(kind: &str, extra: &str) -> String {
    format!(
        r#"<robot name="r">
  <link name="base"/>
  <joint name="j" type="{kind}">
    <parent link="base"/><child link="l"/><axis xyz="0 0 1"/>{extra}
  </joint>
  <link name="l"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
</robot>"#
    )
}

#[test]
fn bad_urdf_files_are_refused_naming_the_element_and_the_reason() {
    let limit = r#"<limit lower="-1" upper="1" velocity="1" effort="1"/>"#;
    assert!(chain_from_str(&with_joint("revolute", limit), "l").is_ok());
    // A continuous joint is a revolute joint without position limits, with or without <limit>.
    for extra in ["", r#"<limit velocity="3" effort="4"/>"#] {
        let chain = chain_from_str(&with_joint("continuous", extra), "l").unwrap();
        let l = chain.joints()[0].limits;
        assert_eq!((l.lower, l.upper), (f64::NEG_INFINITY, f64::INFINITY));
    }

    let cases: Vec<(String, &str, &str)> = vec![
        (with_joint("revolute", limit), "nowhere", "no link named `nowhere`"),
        (with_joint("floating", ""), "l", "joint `j`: a floating joint cannot be on the chain"),
        (with_joint("planar", ""), "l", "joint `j`: a planar joint cannot be on the chain"),
        (with_joint("revolute", ""), "l", "joint `j`: a revolute joint needs a <limit>"),
        (with_joint("prismatic", ""), "l", "joint `j`: a prismatic joint needs a <limit>"),
        (
            with_joint("revolute", &format!(r#"{limit}<mimic joint="k"/>"#)),
            "l",
            "joint `j`: a mimic joint cannot be on the chain",
        ),
        (with_joint("fixed", ""), "l", "no revolute, continuous or prismatic joint between the root `base` and the tip `l`"),
        (
            with_joint("revolute", limit).replace(r#"<inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>"#, ""),
            "l",
            "link `l`, moved by joint `j`, has no <inertial>",
        ),
        (
            with_joint("revolute", r#"<limit lower="1" upper="-1" velocity="1" effort="1"/>"#),
            "l",
            "joint `j`: its limits have lower > upper",
        ),
        (with_joint("revolute", limit).replace(r#"<axis xyz="0 0 1"/>"#, r#"<axis xyz="0 0 0"/>"#), "l", "joint `j`: its axis is zero"),
        (with_joint("revolute", limit).replace("</robot>", ""), "l", "unparseable URDF"),
        (with_joint("revolute", limit).replace(r#"<mass value="1"/>"#, r#"<mass value="heavy"/>"#), "l", "unparseable URDF"),
        (with_joint("revolute", limit).replace(r#"<child link="l"/>"#, r#"<child link="m"/>"#), "l", "joint `j`: its child link `m` is not defined"),
        (
            with_joint("revolute", limit).replace("</robot>", r#"<link name="other"/></robot>"#),
            "l",
            r#"a robot has one root link (a link that is no joint's child); this one has ["base", "other"]"#,
        ),
        (with_joint("revolute", limit).replace("</robot>", r#"<link name="l"/></robot>"#), "l", "link `l` is defined twice"),
    ];
    for (text, tip, expected) in cases {
        let message = refusal(&text, tip);
        assert!(
            message.contains(expected),
            "{message:?} should say {expected:?}"
        );
    }
    let missing = chain_from_file("/nonexistent/robot.urdf", "tip").unwrap_err();
    assert!(matches!(missing, UrdfError::File { .. }), "{missing}");
    assert!(
        missing.to_string().starts_with("/nonexistent/robot.urdf: "),
        "{missing}"
    );
}

/// A `Chain` is all the model needs: the reader's output runs the per-tick algorithms.
#[test]
fn a_urdf_chain_runs_the_dynamics() {
    let chain: Chain = chain_from_file(robot("panda.urdf"), "panda_hand").unwrap();
    let mut data = ChainData::new(&chain);
    let q = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8];
    let m = chain.crba(&mut data, &q).clone();
    assert!(m.symmetric_eigenvalues().min() > 0.0);
    let g = chain.gravity_torques(&mut data, &q);
    assert!(g.amax() > 1.0, "gravity loads the Panda's shoulder: {g}");
}
