//! The immutable robot model: a fixed-base serial chain of moving joints.
//!
//! Fixed joints of the URDF are folded away at load time: a link welded to a moving body adds
//! its inertia to that body, and a welded link between two moving joints folds its offset into
//! the next joint's origin. What remains is one body per degree of freedom, numbered in chain
//! order from the base, so body `i`'s parent is body `i - 1` (or the base for `i = 0`).

use nalgebra::{Isometry3, Matrix3, Vector3};
use std::path::PathBuf;

use crate::spatial::{Force, Inertia, Motion, Transform};

/// How a moving joint moves its child.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis, within limits.
    Revolute,
    /// Rotation about the axis without limits.
    Continuous,
    /// Translation along the axis, within limits.
    Prismatic,
}

impl JointKind {
    pub fn as_str(self) -> &'static str {
        match self {
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
        }
    }

    pub fn is_rotational(self) -> bool {
        !matches!(self, JointKind::Prismatic)
    }
}

/// A joint axis, classified once so the rotation by q can skip the general Rodrigues formula.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum AxisKind {
    X,
    Y,
    Z,
    General,
}

impl AxisKind {
    fn of(axis: &Vector3<f64>) -> Self {
        match (axis.x, axis.y, axis.z) {
            (1.0, 0.0, 0.0) => AxisKind::X,
            (0.0, 1.0, 0.0) => AxisKind::Y,
            (0.0, 0.0, 1.0) => AxisKind::Z,
            _ => AxisKind::General,
        }
    }

    /// Rotation by `angle` about the axis.
    pub(crate) fn rotation(self, axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
        let (s, c) = libm::sincos(angle);
        match self {
            AxisKind::X => Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c),
            AxisKind::Y => Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c),
            AxisKind::Z => Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
            AxisKind::General => crate::spatial::axis_angle_sin_cos(axis, s, c),
        }
    }

    /// `origin * rotation(angle)`: about a coordinate axis this mixes two of the origin's
    /// columns (12 products instead of a 3x3 product's 27).
    pub(crate) fn rotate(
        self,
        origin: &Matrix3<f64>,
        axis: &Vector3<f64>,
        angle: f64,
    ) -> Matrix3<f64> {
        let (s, c) = libm::sincos(angle);
        match self {
            AxisKind::X => mix_columns::<1, 2>(origin, s, c),
            AxisKind::Y => mix_columns::<2, 0>(origin, s, c),
            AxisKind::Z => mix_columns::<0, 1>(origin, s, c),
            AxisKind::General => origin * crate::spatial::axis_angle_sin_cos(axis, s, c),
        }
    }
}

/// `origin` times the rotation about the third axis that takes e_I to c e_I + s e_J and e_J
/// to c e_J - s e_I. The columns are constants so that indexing them costs nothing.
#[inline]
fn mix_columns<const I: usize, const J: usize>(
    origin: &Matrix3<f64>,
    s: f64,
    c: f64,
) -> Matrix3<f64> {
    let (oi, oj) = (origin.column(I).into_owned(), origin.column(J).into_owned());
    let mut out = *origin;
    out.set_column(I, &(oi * c + oj * s));
    out.set_column(J, &(oj * c - oi * s));
    out
}

/// The URDF `<limit>` of a joint: position bounds (absent for continuous joints), effort and
/// velocity bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub lower: f64,
    pub upper: f64,
    pub effort: f64,
    pub velocity: f64,
}

/// One degree of freedom and the body it moves.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    /// The URDF link this joint's origin is expressed in (after folding fixed joints, the
    /// frame of the previous moving body is `parent_body_frame`).
    pub parent_link: String,
    pub child_link: String,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Pose of the joint frame at q = 0 in the previous moving body's frame (or the base).
    pub origin: Isometry3<f64>,
    /// Rotation part of `origin` as a matrix, `None` when it is the identity (the common
    /// case, which saves a 3x3 product per body per call).
    pub(crate) origin_rotation: Option<Matrix3<f64>>,
    /// The axis as the algorithms use it: a coordinate axis gets a closed-form rotation.
    pub(crate) axis_kind: AxisKind,
    pub limits: Option<Limits>,
    /// Everything rigidly attached to the child link, about the child frame's origin.
    pub inertia: Inertia,
    /// The motion subspace S in the child frame.
    pub(crate) subspace: Motion,
    /// S as one coordinate of a spatial vector, when it is one: see [`Joint::project`].
    subspace_coordinate: SubspaceCoordinate,
}

/// Which coordinate of a spatial vector a joint's subspace picks out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SubspaceCoordinate {
    Angular(usize),
    Linear(usize),
    General,
}

impl Joint {
    pub(crate) fn new(
        name: String,
        kind: JointKind,
        links: (String, String),
        axis: Vector3<f64>,
        origin: Isometry3<f64>,
        limits: Option<Limits>,
        inertia: Inertia,
    ) -> Self {
        let subspace = if kind.is_rotational() {
            Motion::new(axis, Vector3::zeros())
        } else {
            Motion::new(Vector3::zeros(), axis)
        };
        let axis_kind = AxisKind::of(&axis);
        let coordinate = match axis_kind {
            AxisKind::X => Some(0),
            AxisKind::Y => Some(1),
            AxisKind::Z => Some(2),
            AxisKind::General => None,
        };
        let subspace_coordinate = match (coordinate, kind.is_rotational()) {
            (Some(k), true) => SubspaceCoordinate::Angular(k),
            (Some(k), false) => SubspaceCoordinate::Linear(k),
            (None, _) => SubspaceCoordinate::General,
        };
        let rotation = *origin.rotation.to_rotation_matrix().matrix();
        Self {
            name,
            kind,
            parent_link: links.0,
            child_link: links.1,
            axis,
            axis_kind,
            origin_rotation: (rotation != Matrix3::identity()).then_some(rotation),
            origin,
            limits,
            inertia,
            subspace,
            subspace_coordinate,
        }
    }

    /// S^T f, what the spatial force `f` exerts along this joint. About or along a
    /// coordinate axis it is one component of `f` (the same value the full product gives).
    #[inline]
    pub(crate) fn project(&self, f: &Force) -> f64 {
        match self.subspace_coordinate {
            SubspaceCoordinate::Angular(0) => f.moment.x,
            SubspaceCoordinate::Angular(1) => f.moment.y,
            SubspaceCoordinate::Angular(_) => f.moment.z,
            SubspaceCoordinate::Linear(0) => f.force.x,
            SubspaceCoordinate::Linear(1) => f.force.y,
            SubspaceCoordinate::Linear(_) => f.force.z,
            SubspaceCoordinate::General => self.subspace.dot(f),
        }
    }

    /// `inertia`, in this joint's child frame, in the parent body's frame: `x` is the
    /// joint's transform at the current angle ([`Robot::update_transforms`]). A rotation
    /// about a coordinate axis on an unrotated origin takes the cheaper plane rotation.
    #[inline]
    pub(crate) fn inertia_to_parent(&self, x: &Transform, inertia: &Inertia) -> Inertia {
        match (self.subspace_coordinate, self.origin_rotation) {
            (SubspaceCoordinate::Angular(k), None) => x.apply_transpose_inertia_about(k, inertia),
            _ => x.apply_transpose_inertia(inertia),
        }
    }

    /// A force in this joint's child frame, in the parent body's frame (see
    /// [`Joint::inertia_to_parent`]).
    #[inline]
    pub(crate) fn force_to_parent(&self, x: &Transform, f: &Force) -> Force {
        match (self.subspace_coordinate, self.origin_rotation) {
            (SubspaceCoordinate::Angular(k), None) => x.apply_transpose_force_about(k, f),
            _ => x.apply_transpose_force(f),
        }
    }

    /// I S, the force that gives `inertia` a unit rate along this joint: about a coordinate
    /// axis e_k, the rotational inertia's column k and the first moment crossed with e_k.
    #[inline]
    pub(crate) fn inertia_along(&self, inertia: &Inertia) -> Force {
        let h = &inertia.first_moment;
        match self.subspace_coordinate {
            // Column k of the rotational inertia, and -(h x e_k) written out.
            SubspaceCoordinate::Angular(0) => Force::new(
                inertia.rotational.column(0).into_owned(),
                Vector3::new(0.0, -h.z, h.y),
            ),
            SubspaceCoordinate::Angular(1) => Force::new(
                inertia.rotational.column(1).into_owned(),
                Vector3::new(h.z, 0.0, -h.x),
            ),
            SubspaceCoordinate::Angular(_) => Force::new(
                inertia.rotational.column(2).into_owned(),
                Vector3::new(-h.y, h.x, 0.0),
            ),
            _ => inertia.mul_motion(&self.subspace),
        }
    }

    /// Mass of the body this joint moves (its child link and all links welded to it).
    pub fn body_mass(&self) -> f64 {
        self.inertia.mass
    }
}

/// Where a URDF link sits: on the base or on a moving body, at a fixed offset.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkFrame {
    pub name: String,
    /// The moving body this link is welded to, `None` for the base.
    pub body: Option<usize>,
    /// Pose of the link in that body's frame (or in the base frame).
    pub offset: Isometry3<f64>,
    /// The URDF joint that attaches this link to its parent link, `None` for the root.
    pub parent_joint: Option<String>,
    /// The URDF parent link, `None` for the root.
    pub parent_link: Option<String>,
}

/// A fixed-base serial-chain robot. Immutable after loading: algorithms take a
/// [`crate::Workspace`] for their scratch memory (Pinocchio's model/data split).
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    pub name: String,
    /// The file it was loaded from (for error messages and logs).
    pub source: PathBuf,
    /// The root link of the URDF tree.
    pub base_link: String,
    pub joints: Vec<Joint>,
    /// Every URDF link in chain order (root first).
    pub links: Vec<LinkFrame>,
    /// Gravity in the base frame; the algorithms switch it on or off per call.
    pub gravity: Vector3<f64>,
}

impl Robot {
    /// Standard gravity along the base frame's -z (ROS convention: z up).
    pub const STANDARD_GRAVITY: Vector3<f64> = Vector3::new(0.0, 0.0, -9.80665);

    /// Number of degrees of freedom.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    pub fn joint_names(&self) -> impl Iterator<Item = &str> {
        self.joints.iter().map(|j| j.name.as_str())
    }

    /// Index of the joint named `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Total moving mass.
    pub fn moving_mass(&self) -> f64 {
        self.joints.iter().map(Joint::body_mass).sum()
    }

    /// A copy with every body's inertial parameters multiplied by `factor`: the model a
    /// controller holds when it misjudges the masses (mass, first moment and rotational
    /// inertia scale together, so centres of mass stay where they are).
    pub fn with_scaled_inertia(&self, factor: f64) -> Robot {
        let mut out = self.clone();
        for joint in &mut out.joints {
            let i = &mut joint.inertia;
            i.mass *= factor;
            i.first_moment *= factor;
            i.rotational *= factor;
        }
        out
    }

    /// A copy with a point payload of `mass` at `position` in the last body's frame (a
    /// gripper picking something up).
    pub fn with_payload(&self, mass: f64, position: &Vector3<f64>) -> Robot {
        let mut out = self.clone();
        if let Some(last) = out.joints.last_mut() {
            last.inertia = last
                .inertia
                .add(&Inertia::from_com(mass, position, &Matrix3::zeros()));
        }
        out
    }
}
