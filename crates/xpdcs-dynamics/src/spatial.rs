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

    /// [`Transform::apply_transpose_force`] when the rotation is about the coordinate axis
    /// `axis` (0, 1 or 2) alone: E^T turns vectors in one plane, 4 products instead of 9.
    #[inline]
    pub fn apply_transpose_force_about(&self, axis: usize, f: &Force) -> Force {
        match axis {
            0 => self.apply_transpose_force_about_axis::<1, 2>(f),
            1 => self.apply_transpose_force_about_axis::<2, 0>(f),
            _ => self.apply_transpose_force_about_axis::<0, 1>(f),
        }
    }

    #[inline]
    fn apply_transpose_force_about_axis<const I: usize, const J: usize>(&self, f: &Force) -> Force {
        // R = E^T turns e_I to c e_I + s e_J.
        let (c, s) = (self.rotation[(I, I)], self.rotation[(I, J)]);
        let turn = |v: &Vector3<f64>| {
            let mut out = *v;
            out[I] = c * v[I] - s * v[J];
            out[J] = s * v[I] + c * v[J];
            out
        };
        let force = turn(&f.force);
        Force::new(turn(&f.moment) + self.translation.cross(&force), force)
    }

    /// Child-frame inertia to parent coordinates: `X^T I X`, computed structurally
    /// (RBDA eq. 2.66) instead of as a 6x6 product: the rotation first, then the shift.
    #[inline]
    pub fn apply_transpose_inertia(&self, inertia: &Inertia) -> Inertia {
        let e = &self.rotation;
        let ie = inertia.rotational * e;
        let mut rotated = Matrix3::zeros();
        for i in 0..3 {
            for j in i..3 {
                let v = e[(0, i)] * ie[(0, j)] + e[(1, i)] * ie[(1, j)] + e[(2, i)] * ie[(2, j)];
                rotated[(i, j)] = v;
                rotated[(j, i)] = v;
            }
        }
        self.shift_inertia(inertia.mass, &e.tr_mul(&inertia.first_moment), rotated)
    }

    /// [`Transform::apply_transpose_inertia`] when the rotation is about the coordinate axis
    /// `axis` (0, 1 or 2) alone, as for a joint whose origin is not rotated: then E^T I E
    /// mixes only the plane (i, j) normal to the axis, for a quarter of the products.
    #[inline]
    pub fn apply_transpose_inertia_about(&self, axis: usize, inertia: &Inertia) -> Inertia {
        match axis {
            0 => self.apply_transpose_inertia_about_axis::<0, 1, 2>(inertia),
            1 => self.apply_transpose_inertia_about_axis::<1, 2, 0>(inertia),
            _ => self.apply_transpose_inertia_about_axis::<2, 0, 1>(inertia),
        }
    }

    /// About axis K, with (I, J) the plane normal to it in right-handed order.
    #[inline]
    fn apply_transpose_inertia_about_axis<const K: usize, const I: usize, const J: usize>(
        &self,
        inertia: &Inertia,
    ) -> Inertia {
        let (k, i, j) = (K, I, J);
        // R = E^T turns e_i to c e_i + s e_j.
        let (c, s) = (self.rotation[(i, i)], self.rotation[(i, j)]);
        let r = &inertia.rotational;
        let (ii, jj, ij, ik, jk) = (r[(i, i)], r[(j, j)], r[(i, j)], r[(i, k)], r[(j, k)]);
        let (cc, ss, cs) = (c * c, s * s, c * s);
        let mut rotated = Matrix3::zeros();
        rotated[(i, i)] = cc * ii - 2.0 * cs * ij + ss * jj;
        rotated[(j, j)] = ss * ii + 2.0 * cs * ij + cc * jj;
        rotated[(k, k)] = r[(k, k)];
        let ij_rotated = cs * (ii - jj) + (cc - ss) * ij;
        let ik_rotated = c * ik - s * jk;
        let jk_rotated = s * ik + c * jk;
        rotated[(i, j)] = ij_rotated;
        rotated[(j, i)] = ij_rotated;
        rotated[(i, k)] = ik_rotated;
        rotated[(k, i)] = ik_rotated;
        rotated[(j, k)] = jk_rotated;
        rotated[(k, j)] = jk_rotated;
        let h = &inertia.first_moment;
        let mut rotated_h = *h;
        rotated_h[i] = c * h[i] - s * h[j];
        rotated_h[j] = s * h[i] + c * h[j];
        self.shift_inertia(inertia.mass, &rotated_h, rotated)
    }

    /// The inertia of mass `m`, first moment `h` and rotational inertia `rotated`, already in
    /// parent axes, moved to the parent origin (the child origin is at `translation` p):
    /// `rotated - ([p]x[h]x + [h]x[p]x) - m [p]x[p]x`, where the skew products are the outer
    /// products h p^T + p h^T - 2 (p . h) 1 and p p^T - |p|^2 1. Only the six distinct
    /// entries of the symmetric result are computed.
    #[inline]
    fn shift_inertia(&self, m: f64, h: &Vector3<f64>, mut rotated: Matrix3<f64>) -> Inertia {
        let p = &self.translation;
        let diagonal = 2.0 * p.dot(h) + m * p.norm_squared();
        for i in 0..3 {
            for j in i..3 {
                let mut v = rotated[(i, j)] - (h[i] * p[j] + p[i] * h[j]) - m * p[i] * p[j];
                if i == j {
                    v += diagonal;
                }
                rotated[(i, j)] = v;
                rotated[(j, i)] = v;
            }
        }
        Inertia {
            mass: m,
            first_moment: h + p * m,
            rotational: rotated,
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

/// A symmetric spatial inertia in 3x3 blocks, `[[a, b], [b^T, c]]`, acting on a motion
/// (angular w, linear v) as the force (a w + b v, b^T w + c v). Rigid bodies have
/// b = \[h\]x and c = m 1; articulated ones any symmetric positive definite matrix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArticulatedInertia {
    a: Matrix3<f64>,
    b: Matrix3<f64>,
    c: Matrix3<f64>,
}

impl ArticulatedInertia {
    pub(crate) const ZERO: ArticulatedInertia = ArticulatedInertia {
        a: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        b: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        c: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    pub(crate) fn rigid(i: &Inertia) -> Self {
        ArticulatedInertia {
            a: i.rotational,
            b: skew(&i.first_moment),
            c: Matrix3::identity() * i.mass,
        }
    }

    pub(crate) fn mul_motion(&self, m: &Motion) -> Force {
        Force::new(
            self.a * m.angular + self.b * m.linear,
            self.b.tr_mul(&m.angular) + self.c * m.linear,
        )
    }

    /// `self - u u^T / d` for a force `u`.
    pub(crate) fn minus_outer(&self, u: &Force, d: f64) -> Self {
        let (n, f) = (u.moment / d, u.force);
        ArticulatedInertia {
            a: self.a - n * u.moment.transpose(),
            b: self.b - n * f.transpose(),
            c: self.c - (f / d) * f.transpose(),
        }
    }

    pub(crate) fn add(&self, o: &Self) -> Self {
        ArticulatedInertia {
            a: self.a + o.a,
            b: self.b + o.b,
            c: self.c + o.c,
        }
    }

    /// Child-frame inertia in parent coordinates, `X^T I X`: rotated into the parent's
    /// axes, then moved from the child's origin to the parent's (RBDA eq. 2.66, for any
    /// symmetric inertia).
    pub(crate) fn in_parent(&self, x: &Transform) -> Self {
        let e = &x.rotation;
        let rotate = |m: &Matrix3<f64>| e.tr_mul(&(m * e));
        let (a, b, c) = (rotate(&self.a), rotate(&self.b), rotate(&self.c));
        let r = skew(&x.translation);
        let rc = r * c;
        ArticulatedInertia {
            a: a - b * r + r * b.transpose() - rc * r,
            b: b + rc,
            c,
        }
    }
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

    /// The plane-only rotation agrees with the general one for every coordinate axis.
    #[test]
    fn inertia_transform_about_a_coordinate_axis_matches_the_general_one() {
        for axis in 0..3 {
            let mut direction = Vector3::zeros();
            direction[axis] = 1.0;
            let r = axis_angle(&direction, 0.7);
            let x = Transform::from_pose(&r, &Vector3::new(0.4, -0.1, 0.2));
            let (general, special) = (
                x.apply_transpose_inertia(&body()),
                x.apply_transpose_inertia_about(axis, &body()),
            );
            assert!((general.first_moment - special.first_moment).norm() < 1e-15);
            assert!(
                (general.rotational - special.rotational).norm() < 1e-14,
                "axis {axis}"
            );
        }
    }

    #[test]
    fn force_transform_about_a_coordinate_axis_matches_the_general_one() {
        let f = Force::new(Vector3::new(1.0, 2.0, -3.0), Vector3::new(0.5, -0.25, 4.0));
        for axis in 0..3 {
            let mut direction = Vector3::zeros();
            direction[axis] = 1.0;
            let r = axis_angle(&direction, -2.1);
            let x = Transform::from_pose(&r, &Vector3::new(0.4, -0.1, 0.2));
            let (general, special) = (
                x.apply_transpose_force(&f),
                x.apply_transpose_force_about(axis, &f),
            );
            assert!(
                (general.moment - special.moment).norm() < 1e-14,
                "axis {axis}"
            );
            assert!(
                (general.force - special.force).norm() < 1e-14,
                "axis {axis}"
            );
        }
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
