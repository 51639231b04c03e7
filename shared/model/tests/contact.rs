//! Each contact model pushes only where it should and never pulls the tool.

use nalgebra::Vector2;
use proptest::prelude::*;
use teleop_model::contact::{Contact, ContactModel};
use teleop_model::signals::{Kinematics, TaskVector, from_planar, translation};
use teleop_model::xyz::Xyz;

fn xy(x: f64, y: f64) -> TaskVector {
    from_planar(&Vector2::new(x, y))
}

fn tool() -> impl Strategy<Value = Kinematics> {
    (-1.0..1.0f64, -1.0..1.0f64, -5.0..5.0f64, -5.0..5.0f64).prop_map(|(x1, x2, v1, v2)| {
        Kinematics {
            x: xy(x1, x2),
            v: xy(v1, v2),
            a: TaskVector::zeros(),
        }
    })
}

proptest! {
    #[test]
    fn surfaces_never_pull(
        t in tool(), n1 in -1.0..1.0f64, n2 in -1.0..1.0f64, k in 0.0..1e5f64, b in 0.0..1e3f64,
        offset in -0.5..0.5f64, p in 0.5..3.0f64,
    ) {
        prop_assume!(n1.hypot(n2) > 1e-3);
        let anchor = xy(0.1, 0.2);
        let normal = Xyz::planar(n1, n2);
        let n = xy(n1, n2).normalize();
        for model in [
            ContactModel::Wall { normal, offset: Some(offset), stiffness: k, damping: b },
            ContactModel::HuntCrossley { normal, offset: Some(offset), stiffness: k, damping: b, exponent: p },
        ] {
            let f = Contact::new(model, anchor).force(&t);
            // f_e is the force the tool applies to the obstacle: along +n or zero.
            prop_assert!(f.dot(&n) >= 0.0, "{model:?} pulls: {f}");
            prop_assert!((f - n * f.dot(&n)).norm() <= 1e-9 * (1.0 + f.norm()), "{model:?} has a tangential part");
            if n.dot(&t.x) - offset <= 0.0 {
                prop_assert_eq!(f, TaskVector::zeros(), "{:?} acts without contact", model);
            }
        }
    }

    /// The plane an estimate is judged against is the wall the slave meets: the same force at
    /// every tip, its surface defaulting to the start as the wall's does.
    #[test]
    fn a_wall_is_the_plane_it_is_judged_as(
        t in tool(), n1 in -1.0..1.0f64, n2 in -1.0..1.0f64, k in 0.0..1e5f64, b in 0.0..1e3f64,
        offset in proptest::option::of(-0.5..0.5f64),
    ) {
        prop_assume!(n1.hypot(n2) > 1e-3);
        let model = ContactModel::Wall { normal: Xyz::planar(n1, n2), offset, stiffness: k, damping: b };
        let wall = Contact::new(model, xy(0.1, 0.2));
        let plane = wall.wall_plane().expect("a wall is a plane");
        let f = translation(&wall.force(&t));
        let g = plane.force(&translation(&t.x), &translation(&t.v));
        prop_assert!((f - g).norm() <= 1e-9 * (1.0 + f.norm()), "{f} against {g}");
    }

    #[test]
    fn free_space_is_free(t in tool()) {
        prop_assert_eq!(Contact::new(ContactModel::Free {}, TaskVector::zeros()).force(&t), TaskVector::zeros());
    }

    #[test]
    fn tissue_is_a_spring_damper_about_the_start(t in tool()) {
        let anchor = xy(0.1, -0.3);
        let f = Contact::new(ContactModel::SpringDamper { stiffness: 1000.0, damping: 10.0 }, anchor).force(&t);
        prop_assert_eq!(f, (t.x - anchor) * 1000.0 + t.v * 10.0);
    }
}

#[test]
fn wall_surface_defaults_to_the_start() {
    let anchor = xy(-0.05, 0.38);
    let wall = Contact::new(
        ContactModel::Wall {
            normal: Xyz::planar(2.0, 0.0),
            offset: None,
            stiffness: 1000.0,
            damping: 0.0,
        },
        anchor,
    );
    let at = |x1: f64| {
        wall.force(&Kinematics {
            x: xy(x1, 0.38),
            ..Kinematics::default()
        })
    };
    assert_eq!(at(-0.06), TaskVector::zeros());
    assert!((at(-0.04) - xy(10.0, 0.0)).norm() < 1e-9);
    // Only a wall is a plane.
    assert!((wall.wall_plane().unwrap().offset + 0.05).abs() < 1e-15);
    assert_eq!(
        Contact::new(ContactModel::default(), anchor).wall_plane(),
        None
    );
}
