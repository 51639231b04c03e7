//! Spatial algebra (Featherstone, "Rigid Body Dynamics Algorithms", ch. 2) on nalgebra, in
//! Pinocchio's layout: rigid placements, 6-D motions and forces with the **linear part first**,
//! and spatial inertias kept as the ten parameters they are linear in (docs/model.md §8.1).
//!
//! Everything here is `Copy` and on the stack, so the per-tick algorithms allocate nothing.

use nalgebra::{Matrix3, Vector3};

/// `[x]×`, the matrix of `y ↦ x × y`.
pub fn skew(x: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -x.z, x.y, x.z, 0.0, -x.x, -x.y, x.x, 0.0)
}

/// A rigid placement `ᵃM_b` of frame `b` in frame `a`: a point with coordinates `x_b` in `b` has
/// `x_a = R x_b + p` in `a` (`R` the axes of `b` in `a`, `p` the origin of `b` in `a`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// `R`, orthonormal with determinant 1.
    pub rotation: Matrix3<f64>,
    /// `p`, m.
    pub translation: Vector3<f64>,
}

impl Pose {
    /// The identity placement.
    pub const IDENTITY: Pose = Pose {
        rotation: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        translation: Vector3::new(0.0, 0.0, 0.0),
    };

    /// A placement from its rotation and translation.
    pub fn new(rotation: Matrix3<f64>, translation: Vector3<f64>) -> Pose {
        Pose {
            rotation,
            translation,
        }
    }

    /// A pure translation.
    pub fn from_translation(translation: Vector3<f64>) -> Pose {
        Pose::new(Matrix3::identity(), translation)
    }

    /// URDF's `<origin xyz rpy>`: `R = Rz(yaw) Ry(pitch) Rx(roll)` (fixed-axis roll, pitch, yaw,
    /// as urdfdom and Pinocchio read it).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Pose {
        let x = Vector3::x();
        let y = Vector3::y();
        let z = Vector3::z();
        let rotation =
            axis_rotation(&z, rpy[2]) * axis_rotation(&y, rpy[1]) * axis_rotation(&x, rpy[0]);
        Pose::new(rotation, Vector3::from(xyz))
    }

    /// The rotation's roll, pitch and yaw as `from_xyz_rpy` takes them (`R = Rz(yaw) Ry(pitch)
    /// Rx(roll)`), rad: pitch in `[−π/2, π/2]`, roll and yaw in `[−π, π]`. At pitch `±π/2`
    /// (gimbal lock) only `yaw ∓ roll` is defined; roll is then 0.
    pub fn rpy(&self) -> [f64; 3] {
        let r = &self.rotation;
        let cos_pitch = r[(0, 0)].hypot(r[(1, 0)]);
        let pitch = (-r[(2, 0)]).atan2(cos_pitch);
        // Below this, roll and yaw turn about (nearly) the same axis and cannot be told apart.
        if cos_pitch > 1e-12 {
            [
                r[(2, 1)].atan2(r[(2, 2)]),
                pitch,
                r[(1, 0)].atan2(r[(0, 0)]),
            ]
        } else {
            [0.0, pitch, (-r[(0, 1)]).atan2(r[(1, 1)])]
        }
    }

    /// `ᵃM_b ᵇM_c = ᵃM_c`.
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose::new(
            self.rotation * other.rotation,
            self.rotation * other.translation + self.translation,
        )
    }

    /// `ᵇM_a = (ᵃM_b)⁻¹ = (Rᵀ, −Rᵀ p)`.
    pub fn inverse(&self) -> Pose {
        let rt = self.rotation.transpose();
        Pose::new(rt, -(rt * self.translation))
    }

    /// A point of `b` in `a`: `R x + p`.
    pub fn act_point(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * x + self.translation
    }

    /// A motion given in `b`, expressed in `a`: `ᵃX_b m = (R v + p × R ω, R ω)`.
    pub fn act_motion(&self, m: &Motion) -> Motion {
        let angular = self.rotation * m.angular;
        Motion {
            linear: self.rotation * m.linear + self.translation.cross(&angular),
            angular,
        }
    }

    /// A motion given in `a`, expressed in `b`: `ᵇX_a m = (Rᵀ (v − p × ω), Rᵀ ω)`.
    pub fn inv_act_motion(&self, m: &Motion) -> Motion {
        // `tr_mul`: Rᵀ x without forming Rᵀ.
        let r = &self.rotation;
        Motion {
            linear: r.tr_mul(&(m.linear - self.translation.cross(&m.angular))),
            angular: r.tr_mul(&m.angular),
        }
    }

    /// A force given in `b`, expressed in `a`: `ᵃX*_b f = (R f, R n + p × R f)`.
    pub fn act_force(&self, f: &Force) -> Force {
        let linear = self.rotation * f.linear;
        Force {
            linear,
            angular: self.rotation * f.angular + self.translation.cross(&linear),
        }
    }
}

/// The rotation by `angle` about the unit vector `axis` (Rodrigues:
/// `R = I + sin θ [a]× + (1 − cos θ) [a]×²`).
pub fn axis_rotation(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    let k = skew(axis);
    Matrix3::identity() + k * s + k * k * (1.0 - c)
}

/// A spatial motion (velocity or acceleration) `(v, ω)` of a frame, both in that frame's axes:
/// `v` is the velocity of the body point at the frame's origin.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    /// `v`, m/s (or m/s² for an acceleration).
    pub linear: Vector3<f64>,
    /// `ω`, rad/s (or rad/s²).
    pub angular: Vector3<f64>,
}

impl Motion {
    /// The zero motion.
    pub const ZERO: Motion = Motion {
        linear: Vector3::new(0.0, 0.0, 0.0),
        angular: Vector3::new(0.0, 0.0, 0.0),
    };

    /// `self × m` (Featherstone's `crm`): `(ω × v₂ + v × ω₂, ω × ω₂)`.
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion {
            linear: self.angular.cross(&m.linear) + self.linear.cross(&m.angular),
            angular: self.angular.cross(&m.angular),
        }
    }

    /// `self ×* f` (Featherstone's `crf`): `(ω × f, ω × n + v × f)`.
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            linear: self.angular.cross(&f.linear),
            angular: self.angular.cross(&f.angular) + self.linear.cross(&f.linear),
        }
    }

    /// `m * s`.
    pub fn scaled(&self, s: f64) -> Motion {
        Motion {
            linear: self.linear * s,
            angular: self.angular * s,
        }
    }

    /// `self + m`.
    pub fn add(&self, m: &Motion) -> Motion {
        Motion {
            linear: self.linear + m.linear,
            angular: self.angular + m.angular,
        }
    }

    /// The pairing `mᵀ f` (power, or a joint's share of a spatial force).
    pub fn dot(&self, f: &Force) -> f64 {
        self.linear.dot(&f.linear) + self.angular.dot(&f.angular)
    }
}

/// A spatial force `(f, n)` in a frame's axes: `n` is the moment about the frame's origin.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Force {
    /// `f`, N.
    pub linear: Vector3<f64>,
    /// `n`, N·m.
    pub angular: Vector3<f64>,
}

impl Force {
    /// The zero force.
    pub const ZERO: Force = Force {
        linear: Vector3::new(0.0, 0.0, 0.0),
        angular: Vector3::new(0.0, 0.0, 0.0),
    };

    /// `self + f`.
    pub fn add(&self, f: &Force) -> Force {
        Force {
            linear: self.linear + f.linear,
            angular: self.angular + f.angular,
        }
    }
}

/// The spatial inertia of a rigid body in some frame, held as the ten numbers it is linear in:
/// the mass `m`, the first moment `h = m c` and the rotational inertia `I_o` about the frame's
/// origin (not about the centre of mass). Sums of bodies are then sums of these.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    mass: f64,
    first_moment: Vector3<f64>,
    about_origin: Matrix3<f64>,
}

impl Inertia {
    /// No body at all.
    pub const ZERO: Inertia = Inertia {
        mass: 0.0,
        first_moment: Vector3::new(0.0, 0.0, 0.0),
        about_origin: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// A body of `mass` kg with its centre of mass at `com` (m) and rotational inertia
    /// `about_com` (kg·m², symmetric, about the centre of mass, in this frame's axes). Parallel
    /// axes: `I_o = I_c − m [c]×²`.
    pub fn new(mass: f64, com: Vector3<f64>, about_com: Matrix3<f64>) -> Inertia {
        let c = skew(&com);
        Inertia {
            mass,
            first_moment: com * mass,
            about_origin: about_com - c * c * mass,
        }
    }

    /// From Pinocchio's dynamic parameters `π = [m, m c_x, m c_y, m c_z, Ixx, Ixy, Iyy, Ixz,
    /// Iyz, Izz]`, the rotational inertia about the frame's origin.
    pub fn from_parameters(pi: &[f64; 10]) -> Inertia {
        Inertia {
            mass: pi[0],
            first_moment: Vector3::new(pi[1], pi[2], pi[3]),
            about_origin: Matrix3::new(
                pi[4], pi[5], pi[7], //
                pi[5], pi[6], pi[8], //
                pi[7], pi[8], pi[9],
            ),
        }
    }

    /// Pinocchio's `Inertia.toDynamicParameters()`: `[m, h_x, h_y, h_z, Ixx, Ixy, Iyy, Ixz, Iyz,
    /// Izz]` with `I` about the frame's origin.
    pub fn parameters(&self) -> [f64; 10] {
        let (h, i) = (&self.first_moment, &self.about_origin);
        [
            self.mass,
            h.x,
            h.y,
            h.z,
            i[(0, 0)],
            i[(0, 1)],
            i[(1, 1)],
            i[(0, 2)],
            i[(1, 2)],
            i[(2, 2)],
        ]
    }

    /// `m`, kg.
    pub fn mass(&self) -> f64 {
        self.mass
    }

    /// `h = m c`, kg·m.
    pub fn first_moment(&self) -> Vector3<f64> {
        self.first_moment
    }

    /// The centre of mass `c = h / m` (the origin for a massless body), m.
    pub fn com(&self) -> Vector3<f64> {
        if self.mass > 0.0 {
            self.first_moment / self.mass
        } else {
            Vector3::zeros()
        }
    }

    /// The rotational inertia about the frame's origin, kg·m².
    pub fn about_origin(&self) -> Matrix3<f64> {
        self.about_origin
    }

    /// The rotational inertia about the centre of mass, `I_c = I_o + m [c]×²`, kg·m².
    pub fn about_com(&self) -> Matrix3<f64> {
        let c = skew(&self.com());
        self.about_origin + c * c * self.mass
    }

    /// `I m = (m v − h × ω, I_o ω + h × v)`: the momentum of the body moving with `m`.
    pub fn mul_motion(&self, m: &Motion) -> Force {
        Force {
            linear: m.linear * self.mass - self.first_moment.cross(&m.angular),
            angular: self.about_origin * m.angular + self.first_moment.cross(&m.linear),
        }
    }

    /// `self + other`: two bodies in the same frame, welded.
    pub fn add(&self, other: &Inertia) -> Inertia {
        Inertia {
            mass: self.mass + other.mass,
            first_moment: self.first_moment + other.first_moment,
            about_origin: self.about_origin + other.about_origin,
        }
    }

    /// This body (given in `b`) expressed in `a`, with `pose = ᵃM_b = (R, p)`:
    /// `h' = R h + m p`, `I_o' = R I_o Rᵀ − [p]×[R h]× − [R h]×[p]× − m [p]×²` (the second
    /// moment about the new origin; Featherstone's `ᵃX*_b I ᵇX_a`).
    pub fn transformed(&self, pose: &Pose) -> Inertia {
        let r = &pose.rotation;
        let (p, k) = (&pose.translation, r * self.first_moment);
        // The skew products as outer products, `[a]×[b]× = b aᵀ − (a·b) 1`, so that
        // `[p]×[k]× + [k]×[p]× = k pᵀ + p kᵀ − 2 (p·k) 1` and `[p]×² = p pᵀ − |p|² 1`: 18
        // products instead of three 3 × 3 matrix products (81).
        let pk = p * k.transpose();
        let diagonal = 2.0 * p.dot(&k) + self.mass * p.norm_squared();
        let about_origin = r * self.about_origin * r.transpose()
            - pk
            - pk.transpose()
            - p * p.transpose() * self.mass
            + Matrix3::from_diagonal_element(diagonal);
        Inertia {
            mass: self.mass,
            first_moment: k + p * self.mass,
            about_origin,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use nalgebra::{Matrix6, Vector6};

    fn motion_vec(m: &Motion) -> Vector6<f64> {
        Vector6::new(
            m.linear.x,
            m.linear.y,
            m.linear.z,
            m.angular.x,
            m.angular.y,
            m.angular.z,
        )
    }

    fn pose() -> Pose {
        Pose::from_xyz_rpy([0.3, -0.2, 0.7], [0.4, -1.1, 2.5])
    }

    fn body() -> Inertia {
        let i = Matrix3::new(0.3, 0.01, -0.02, 0.01, 0.2, 0.03, -0.02, 0.03, 0.25);
        Inertia::new(2.5, Vector3::new(0.1, -0.05, 0.2), i)
    }

    /// The 6×6 matrix of `I`, column by column.
    fn matrix(i: &Inertia) -> Matrix6<f64> {
        let mut m = Matrix6::zeros();
        for k in 0..6 {
            let mut e = Vector6::zeros();
            e[k] = 1.0;
            let m_k = Motion {
                linear: e.fixed_rows::<3>(0).into(),
                angular: e.fixed_rows::<3>(3).into(),
            };
            let f = i.mul_motion(&m_k);
            m.fixed_view_mut::<3, 1>(0, k).copy_from(&f.linear);
            m.fixed_view_mut::<3, 1>(3, k).copy_from(&f.angular);
        }
        m
    }

    #[test]
    fn compose_and_inverse_agree() {
        let (a, b) = (
            pose(),
            Pose::from_xyz_rpy([1.0, 2.0, 3.0], [-0.3, 0.2, 0.1]),
        );
        let x = Vector3::new(0.5, -0.4, 0.9);
        assert_relative_eq!(
            a.compose(&b).act_point(&x),
            a.act_point(&b.act_point(&x)),
            epsilon = 1e-14
        );
        let id = a.compose(&a.inverse());
        assert_relative_eq!(id.rotation, Matrix3::identity(), epsilon = 1e-14);
        assert_relative_eq!(id.translation, Vector3::zeros(), epsilon = 1e-14);
    }

    #[test]
    fn rpy_reads_back_what_from_xyz_rpy_was_given() {
        for rpy in [
            [0.4, -1.1, 2.5],
            [-3.0, 1.5, -0.2],
            [0.0, 0.0, 0.0],
            [1.0, -0.3, 3.1],
        ] {
            let got = Pose::from_xyz_rpy([0.0; 3], rpy).rpy();
            assert_relative_eq!(Vector3::from(got), Vector3::from(rpy), epsilon = 1e-12);
        }
        // Gimbal lock: another triple, the same rotation.
        for pitch in [std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2] {
            let pose = Pose::from_xyz_rpy([0.0; 3], [0.7, pitch, -0.4]);
            let rpy = pose.rpy();
            assert_eq!(rpy[0], 0.0);
            let again = Pose::from_xyz_rpy([0.0; 3], rpy);
            assert_relative_eq!(again.rotation, pose.rotation, epsilon = 1e-12);
        }
    }

    #[test]
    fn motion_transforms_are_inverse_and_keep_power() {
        let m = pose();
        let v = Motion {
            linear: Vector3::new(0.1, 0.2, -0.3),
            angular: Vector3::new(-1.0, 0.5, 0.25),
        };
        let f = Force {
            linear: Vector3::new(3.0, -1.0, 2.0),
            angular: Vector3::new(0.2, 0.4, -0.6),
        };
        assert_relative_eq!(
            motion_vec(&m.inv_act_motion(&m.act_motion(&v))),
            motion_vec(&v),
            epsilon = 1e-14
        );
        // Power is frame-invariant: (ᵃX_b v)·(ᵃX*_b f) = v·f.
        assert_relative_eq!(
            m.act_motion(&v).dot(&m.act_force(&f)),
            v.dot(&f),
            epsilon = 1e-13
        );
    }

    #[test]
    fn inertia_is_linear_in_its_parameters_and_transforms_as_featherstone() {
        let i = body();
        assert_relative_eq!(
            matrix(&Inertia::from_parameters(&i.parameters())),
            matrix(&i),
            epsilon = 1e-15
        );
        assert_relative_eq!(i.com(), Vector3::new(0.1, -0.05, 0.2), epsilon = 1e-15);
        // ᵃI = ᵃX*_b ᵇI ᵇX_a, checked through the momentum of any motion.
        let m = pose();
        let v = Motion {
            linear: Vector3::new(0.7, -0.1, 0.3),
            angular: Vector3::new(0.2, 1.3, -0.4),
        };
        let direct = i.transformed(&m).mul_motion(&v);
        let through = m.act_force(&i.mul_motion(&m.inv_act_motion(&v)));
        assert_relative_eq!(direct.linear, through.linear, epsilon = 1e-13);
        assert_relative_eq!(direct.angular, through.angular, epsilon = 1e-13);
        // Symmetric positive (semi)definite, as a kinetic energy must be.
        let mat = matrix(&i.transformed(&m));
        assert_relative_eq!(mat, mat.transpose(), epsilon = 1e-13);
        assert!(mat.symmetric_eigenvalues().min() > 0.0);
    }
}
