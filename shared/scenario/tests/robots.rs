//! Scenarios that name their robots by URDF: what loads, and what is refused before anything
//! runs, each refusal naming the file, the key and the reason.

use std::path::{Path, PathBuf};

use teleop_model::body::ArmSetup;
use teleop_model::controller::Side;
use teleop_model::task::TaskKind;
use teleop_scenario::{Scenario, ScenarioError};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

const PANDA_Q0: &str = "[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]";

/// Two arms from `urdf` (relative to the repository's `scenarios/`) with `tip` and `q0`, a task
/// `kind`, and `extra` lines appended.
fn pair(urdf: &str, tip: &str, q0: &str, kind: &str, extra: &str) -> String {
    let arm = |side| format!("[{side}]\nurdf = \"{urdf}\"\ntip = \"{tip}\"\nq0 = {q0}\n");
    format!(
        "{}{}[task]\nkind = \"{kind}\"\n{extra}",
        arm("master"),
        arm("slave")
    )
}

fn parse_in(text: &str, base: &Path) -> Result<Scenario, ScenarioError> {
    Scenario::parse(text, "test.toml", base, &[])
}

fn parse(text: &str) -> Result<Scenario, ScenarioError> {
    parse_in(text, &repo().join("scenarios"))
}

fn refused(text: &str) -> (String, String) {
    let e = parse(text).expect_err("refused");
    assert_eq!(e.origin, "test.toml");
    (e.key.unwrap_or_default(), e.reason)
}

#[test]
fn the_shipped_urdf_scenarios_load_their_chains() {
    for (name, joints, task) in [
        ("panda-free.toml", 7, TaskKind::Translation),
        ("panda-wall.toml", 7, TaskKind::Translation),
        ("ur5.toml", 6, TaskKind::Pose),
    ] {
        let s = Scenario::load(&repo().join("scenarios").join(name), &[]).unwrap();
        for side in [Side::Master, Side::Slave] {
            let ArmSetup::Chain(chain) = s.arm_setup(side) else {
                panic!("{name}: {side:?} is not a chain");
            };
            assert_eq!(chain.chain.dof(), joints, "{name}");
            assert_eq!(chain.controller.task, task, "{name}");
            // π̂(0) is half the truth, which for the slave includes its 0.5 kg tool.
            let truth = chain.chain.parameters();
            for (p, t) in chain.controller.estimates.iter().zip(&truth) {
                assert_eq!(*p, 0.5 * t, "{name}");
            }
        }
        // The resolved scenario names its URDF by an absolute path and reads back the same.
        assert!(s.master.urdf.as_ref().unwrap().is_absolute());
        let again = Scenario::parse(&s.to_toml(), "again.toml", Path::new("/"), &[]).unwrap();
        assert_eq!(again.to_toml(), s.to_toml());
    }
}

#[test]
fn the_planar_scenarios_do_not_change_their_resolved_text() {
    let s = Scenario::paper();
    let text = s.to_toml();
    for key in ["urdf", "tip", "payload_kg", "[task]", "phase", "rotational"] {
        assert!(!text.contains(key), "{key} in\n{text}");
    }
    assert!(matches!(s.arm_setup(Side::Master), ArmSetup::Planar { .. }));
}

#[test]
fn a_q0_of_the_wrong_length_or_outside_the_limits_is_refused() {
    let urdf = "../assets/robots/panda.urdf";
    let (key, reason) = refused(&pair(urdf, "panda_hand", "[0.0, 0.0]", "translation", ""));
    assert_eq!(key, "master.q0");
    assert!(reason.contains("2 values for the 7 joints"), "{reason}");
    assert!(reason.contains("panda.urdf"), "{reason}");
    let q0 = "[0.0, -0.785, 0.0, 0.5, 0.0, 1.571, 0.785]";
    let (key, reason) = refused(&pair(urdf, "panda_hand", q0, "translation", ""));
    assert_eq!(key, "master.q0");
    assert!(
        reason.contains("joint 4 (panda_joint4) at 0.5 is outside its limits"),
        "{reason}"
    );
}

#[test]
fn a_missing_file_a_missing_tip_or_a_bad_urdf_names_the_file() {
    let (key, reason) = refused(&pair("no-such.urdf", "tip", "[0.0]", "planar", ""));
    assert_eq!(key, "master.urdf");
    assert!(reason.contains("no-such.urdf"), "{reason}");
    let (key, reason) = refused(&pair(
        "../assets/robots/panda.urdf",
        "panda_nose",
        PANDA_Q0,
        "translation",
        "",
    ));
    assert_eq!(key, "master.urdf");
    assert!(reason.contains("panda_nose"), "{reason}");

    let dir = tempfile::tempdir().unwrap();
    let floating = r#"<robot name="r">
        <link name="base"/>
        <link name="body"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
        <joint name="free" type="floating"><parent link="base"/><child link="body"/></joint>
    </robot>"#;
    std::fs::write(dir.path().join("floating.urdf"), floating).unwrap();
    std::fs::write(dir.path().join("broken.urdf"), "<robot name=").unwrap();
    for (file, word) in [
        ("floating.urdf", "floating"),
        ("broken.urdf", "broken.urdf"),
    ] {
        let e = parse_in(&pair(file, "body", "[0.0]", "planar", ""), dir.path()).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("master.urdf"));
        assert!(e.reason.contains(file), "{}", e.reason);
        assert!(e.reason.contains(word), "{}", e.reason);
    }
}

#[test]
fn a_task_must_fit_the_arms_and_both_or_neither_side_names_a_urdf() {
    let planar = "../assets/robots/planar2.urdf";
    let (key, reason) = refused(&pair(planar, "tip", "[0.5, 2.3]", "pose", ""));
    assert_eq!(key, "task.kind");
    assert!(
        reason.contains("6-D task needs at least 6 joints"),
        "{reason}"
    );
    // A chain and the planar closed form: their tasks differ.
    let text = format!(
        "[master]\nurdf = \"{planar}\"\ntip = \"tip\"\nq0 = [0.5, 2.3]\n[task]\nkind = \"planar\"\n"
    );
    let (key, reason) = refused(&text);
    assert_eq!(key, "slave.urdf");
    assert!(reason.contains("both must name a URDF"), "{reason}");
    let (key, _) = refused("[task]\nkind = \"translation\"\n");
    assert_eq!(key, "task");
    let text = format!(
        "[master]\nurdf = \"{planar}\"\ntip = \"tip\"\nq0 = [0.5, 2.3]\n[slave]\nurdf = \"{planar}\"\ntip = \"tip\"\nq0 = [0.5, 2.3]\n"
    );
    let (key, _) = refused(&text);
    assert_eq!(key, "task.kind");
    let (key, _) = refused("[master]\ntip = \"tip\"\n");
    assert_eq!(key, "master.tip");
}

#[test]
fn the_planar_urdf_is_a_chain_of_the_planar_task() {
    let planar = "../assets/robots/planar2.urdf";
    let s = parse(&pair(planar, "tip", "[0.5, 2.3]", "planar", "")).unwrap();
    let ArmSetup::Chain(chain) = s.arm_setup(Side::Slave) else {
        panic!("not a chain")
    };
    assert_eq!(chain.chain.dof(), 2);
    assert_eq!(chain.controller.task, TaskKind::Planar);
}
