//! The immutable robot model: a fixed-base serial chain of moving joints.
//!
//! Fixed joints of the URDF are folded away at load time: a link welded to a moving body adds
//! its inertia to that body, and a welded link between two moving joints folds its offset into
//! the next joint's origin. What remains is one body per degree of freedom, numbered in chain
//! order from the base, so body `i`'s parent is body `i - 1` (or the base for `i = 0`).

use nalgebra::{Isometry3, Matrix3, Vector3};
use std::path::PathBuf;

use crate::spatial::{Inertia, Motion};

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
        let (s, c) = angle.sin_cos();
        match self {
            AxisKind::X => Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c),
            AxisKind::Y => Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c),
            AxisKind::Z => Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0),
            AxisKind::General => crate::spatial::axis_angle_sin_cos(axis, s, c),
        }
    }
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
        let rotation = *origin.rotation.to_rotation_matrix().matrix();
        Self {
            name,
            kind,
            parent_link: links.0,
            child_link: links.1,
            axis,
            axis_kind: AxisKind::of(&axis),
            origin_rotation: (rotation != Matrix3::identity()).then_some(rotation),
            origin,
            limits,
            inertia,
            subspace,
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
