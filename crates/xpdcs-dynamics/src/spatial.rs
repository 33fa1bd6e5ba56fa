//! Minimal spatial (6-D) algebra after Featherstone, "Rigid Body Dynamics Algorithms" (2008).
//!
//! Vectors are kept as pairs of 3-vectors and transforms as a rotation plus a translation,
//! never as 6x6 matrices: that halves the flops of RNEA and CRBA and keeps every type `Copy`.
//! All quantities are expressed in the coordinates of one body frame.

use nalgebra::{Matrix3, Vector3};

/// A spatial motion vector (twist or spatial acceleration): angular part first.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    pub angular: Vector3<f64>,
    pub linear: Vector3<f64>,
}

/// A spatial force vector (wrench): moment first.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Force {
    pub moment: Vector3<f64>,
    pub force: Vector3<f64>,
}

impl Motion {
    pub const ZERO: Motion = Motion {
        angular: Vector3::new(0.0, 0.0, 0.0),
        linear: Vector3::new(0.0, 0.0, 0.0),
    };

    pub fn new(angular: Vector3<f64>, linear: Vector3<f64>) -> Self {
        Self { angular, linear }
    }

    pub fn scale(&self, s: f64) -> Motion {
        Motion::new(self.angular * s, self.linear * s)
    }

    pub fn add(&self, other: &Motion) -> Motion {
        Motion::new(self.angular + other.angular, self.linear + other.linear)
    }

    /// The motion cross product `self x m` (Featherstone's `crm(self) * m`).
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion::new(
            self.angular.cross(&m.angular),
            self.angular.cross(&m.linear) + self.linear.cross(&m.angular),
        )
    }

    /// The force cross product `self x* f` (Featherstone's `crf(self) * f`).
    pub fn cross_force(&self, f: &Force) -> Force {
        Force::new(
            self.angular.cross(&f.moment) + self.linear.cross(&f.force),
            self.angular.cross(&f.force),
        )
    }

    /// The power pairing `self . f`: for a joint axis S this is the joint torque S^T f.
    pub fn dot(&self, f: &Force) -> f64 {
        self.angular.dot(&f.moment) + self.linear.dot(&f.force)
    }
}

impl Force {
    pub const ZERO: Force = Force {
        moment: Vector3::new(0.0, 0.0, 0.0),
        force: Vector3::new(0.0, 0.0, 0.0),
    };

    pub fn new(moment: Vector3<f64>, force: Vector3<f64>) -> Self {
        Self { moment, force }
    }

    pub fn add(&self, other: &Force) -> Force {
        Force::new(self.moment + other.moment, self.force + other.force)
    }
}

/// A Plücker transform from a parent frame to a child frame.
///
/// `rotation` maps parent coordinates to child coordinates (E = R^T where R is the child's
/// orientation in the parent) and `translation` is the child origin in parent coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
}

impl Default for Transform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Transform {
    pub const IDENTITY: Transform = Transform {
        rotation: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        translation: Vector3::new(0.0, 0.0, 0.0),
    };

    /// The transform to a child whose pose in the parent is `(orientation, position)`.
    pub fn from_pose(orientation: &Matrix3<f64>, position: &Vector3<f64>) -> Self {
        Self {
            rotation: orientation.transpose(),
            translation: *position,
        }
    }

    /// Parent-frame motion to child coordinates: `X m`.
    pub fn apply_motion(&self, m: &Motion) -> Motion {
        Motion::new(
            self.rotation * m.angular,
            self.rotation * (m.linear - self.translation.cross(&m.angular)),
        )
    }

    /// Child-frame force to parent coordinates: `X^T f`.
    pub fn apply_transpose_force(&self, f: &Force) -> Force {
        let force = self.rotation.tr_mul(&f.force);
        Force::new(
            self.rotation.tr_mul(&f.moment) + self.translation.cross(&force),
            force,
        )
    }

    /// Child-frame inertia to parent coordinates: `X^T I X`, computed structurally
    /// (RBDA eq. 2.66) instead of as a 6x6 product.
    pub fn apply_transpose_inertia(&self, inertia: &Inertia) -> Inertia {
        let r = skew(&self.translation);
        let rotated_h = self.rotation.tr_mul(&inertia.first_moment);
        let h = skew(&rotated_h);
        let rotated = self.rotation.tr_mul(&(inertia.rotational * self.rotation));
        Inertia {
            mass: inertia.mass,
            first_moment: rotated_h + self.translation * inertia.mass,
            rotational: rotated - r * h - h * r - r * r * inertia.mass,
        }
    }
}

/// A rigid-body spatial inertia about a frame's origin, in that frame's coordinates.
///
/// `first_moment` is h = m c (c the centre of mass) and `rotational` the rotational inertia
/// about the origin (not about the centre of mass). These ten numbers enter the equations of
/// motion linearly, which is what the regressor exploits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    pub mass: f64,
    pub first_moment: Vector3<f64>,
    pub rotational: Matrix3<f64>,
}

impl Default for Inertia {
    fn default() -> Self {
        Self::ZERO
    }
}

impl Inertia {
    pub const ZERO: Inertia = Inertia {
        mass: 0.0,
        first_moment: Vector3::new(0.0, 0.0, 0.0),
        rotational: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// From mass, centre of mass and the rotational inertia about the centre of mass.
    pub fn from_com(mass: f64, com: &Vector3<f64>, inertia_about_com: &Matrix3<f64>) -> Self {
        let c = skew(com);
        Self {
            mass,
            first_moment: com * mass,
            rotational: inertia_about_com - c * c * mass,
        }
    }

    /// The ten inertial parameters [m, hx, hy, hz, Ixx, Ixy, Ixz, Iyy, Iyz, Izz].
    pub fn parameters(&self) -> [f64; 10] {
        let (h, i) = (&self.first_moment, &self.rotational);
        [
            self.mass,
            h.x,
            h.y,
            h.z,
            i[(0, 0)],
            i[(0, 1)],
            i[(0, 2)],
            i[(1, 1)],
            i[(1, 2)],
            i[(2, 2)],
        ]
    }

    /// The inertia whose parameter vector is the `k`-th unit vector (k in 0..10): the columns
    /// of the regressor are the dynamics of these (unphysical) unit bodies.
    pub fn unit_parameter(k: usize) -> Self {
        let mut out = Inertia::ZERO;
        let sym = |i: usize, j: usize| {
            let mut m = Matrix3::zeros();
            m[(i, j)] = 1.0;
            m[(j, i)] = 1.0;
            m
        };
        match k {
            0 => out.mass = 1.0,
            1..=3 => out.first_moment[k - 1] = 1.0,
            4 => out.rotational = sym(0, 0),
            5 => out.rotational = sym(0, 1),
            6 => out.rotational = sym(0, 2),
            7 => out.rotational = sym(1, 1),
            8 => out.rotational = sym(1, 2),
            9 => out.rotational = sym(2, 2),
            _ => panic!("an inertia has 10 parameters, asked for parameter {k}"),
        }
        out
    }

    pub fn add(&self, other: &Inertia) -> Inertia {
        Inertia {
            mass: self.mass + other.mass,
            first_moment: self.first_moment + other.first_moment,
            rotational: self.rotational + other.rotational,
        }
    }

    /// `I m`: the momentum of this body moving with `m`, or the force to accelerate it.
    pub fn mul_motion(&self, m: &Motion) -> Force {
        Force::new(
            self.rotational * m.angular + self.first_moment.cross(&m.linear),
            m.linear * self.mass - self.first_moment.cross(&m.angular),
        )
    }

    /// The Newton-Euler body force `I a + v x* (I v)`.
    pub fn body_force(&self, velocity: &Motion, acceleration: &Motion) -> Force {
        let momentum = self.mul_motion(velocity);
        self.mul_motion(acceleration)
            .add(&velocity.cross_force(&momentum))
    }
}

/// The skew-symmetric matrix `[v]x` with `[v]x w = v x w`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Rotation by `angle` about the unit vector `axis` (Rodrigues).
pub fn axis_angle(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    axis_angle_sin_cos(axis, s, c)
}

/// Rodrigues with the sine and cosine of the angle already computed.
pub fn axis_angle_sin_cos(axis: &Vector3<f64>, s: f64, c: f64) -> Matrix3<f64> {
    let k = skew(axis);
    Matrix3::identity() * c + axis * axis.transpose() * (1.0 - c) + k * s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body() -> Inertia {
        let i_com = Matrix3::new(0.3, 0.01, -0.02, 0.01, 0.2, 0.03, -0.02, 0.03, 0.25);
        Inertia::from_com(2.5, &Vector3::new(0.1, -0.2, 0.3), &i_com)
    }

    fn transform() -> Transform {
        let r = axis_angle(&Vector3::new(1.0, 2.0, 3.0).normalize(), 0.7);
        Transform::from_pose(&r, &Vector3::new(0.4, -0.1, 0.2))
    }

    /// Kinetic energy is frame-independent: 1/2 v^T I v equals 1/2 (Xv)^T (X^-T I X^-1)(Xv),
    /// i.e. the parent-frame energy of (X^T I X) with v equals the child-frame energy with Xv.
    #[test]
    fn inertia_transform_preserves_kinetic_energy() {
        let x = transform();
        let v_parent = Motion::new(Vector3::new(0.3, -0.7, 1.1), Vector3::new(-0.2, 0.5, 0.9));
        let v_child = x.apply_motion(&v_parent);
        let child = body();
        let parent = x.apply_transpose_inertia(&child);
        let e_child = v_child.dot(&child.mul_motion(&v_child));
        let e_parent = v_parent.dot(&parent.mul_motion(&v_parent));
        assert!(
            (e_child - e_parent).abs() < 1e-12,
            "{e_child} vs {e_parent}"
        );
    }

    /// Power is frame-independent: (X v) . f_child == v . (X^T f_child).
    #[test]
    fn force_transform_is_dual_of_motion_transform() {
        let x = transform();
        let v = Motion::new(Vector3::new(0.3, -0.7, 1.1), Vector3::new(-0.2, 0.5, 0.9));
        let f = Force::new(Vector3::new(1.0, 2.0, -3.0), Vector3::new(0.5, -0.25, 4.0));
        let lhs = x.apply_motion(&v).dot(&f);
        let rhs = v.dot(&x.apply_transpose_force(&f));
        assert!((lhs - rhs).abs() < 1e-12);
    }

    #[test]
    fn parameters_are_linear_in_unit_bodies() {
        let b = body();
        let p = b.parameters();
        let v = Motion::new(Vector3::new(0.3, -0.7, 1.1), Vector3::new(-0.2, 0.5, 0.9));
        let a = Motion::new(Vector3::new(-1.0, 0.2, 0.4), Vector3::new(0.1, 0.0, -9.8));
        let direct = b.body_force(&v, &a);
        let mut sum = Force::ZERO;
        for (k, pk) in p.iter().enumerate() {
            let f = Inertia::unit_parameter(k).body_force(&v, &a);
            sum = sum.add(&Force::new(f.moment * *pk, f.force * *pk));
        }
        assert!((direct.moment - sum.moment).norm() < 1e-12);
        assert!((direct.force - sum.force).norm() < 1e-12);
    }
}
