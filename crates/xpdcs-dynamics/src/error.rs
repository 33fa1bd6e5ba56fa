//! Errors of loading a robot: each names the file, the line where the XML gives one, the
//! element, what is wrong and how to fix it.

use std::fmt;
use std::path::PathBuf;

/// What kind of defect a URDF has; tests and callers match on it, people read the message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum UrdfErrorKind {
    /// The file could not be read.
    Io,
    /// The file is xacro, which must be expanded to plain URDF first.
    Xacro,
    /// The file is not well-formed XML, or its root is not `<robot>`.
    Xml,
    /// urdf-rs rejected the document (a value of the wrong type, a missing attribute).
    Parse,
    /// A vector attribute (xyz, rpy) does not hold exactly three numbers.
    VectorLength,
    /// A joint names a parent or child link that the file does not declare.
    MissingLink,
    /// Two links or two joints share a name.
    DuplicateName,
    /// The links do not form one unbranched chain from a single root.
    NotAChain,
    /// The chain has no revolute, continuous or prismatic joint.
    NoMovingJoint,
    /// A floating, planar or spherical joint.
    UnsupportedJoint,
    /// A revolute or prismatic joint without `<limit>`, or with lower > upper.
    BadLimit,
    /// A joint axis of zero length.
    BadAxis,
    /// A link moved by a joint has no `<inertial>`.
    MissingInertial,
    /// A mass that is not positive and finite.
    BadMass,
    /// An inertia tensor that is not positive definite.
    InertiaNotPositiveDefinite,
    /// Principal moments that violate the triangle inequality (no real body has them).
    InertiaTriangle,
}

/// A defect of a URDF file.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfError {
    pub kind: UrdfErrorKind,
    pub file: PathBuf,
    /// 1-based line of the offending element, when known.
    pub line: Option<u32>,
    /// The element, as a user would search for it: `<joint name="elbow">`.
    pub element: String,
    pub message: String,
    /// What to change to fix it.
    pub hint: String,
}

impl UrdfError {
    pub(crate) fn new(
        kind: UrdfErrorKind,
        file: &std::path::Path,
        line: Option<u32>,
        element: impl Into<String>,
        message: impl Into<String>,
        hint: impl Into<String>,
    ) -> Self {
        Self {
            kind,
            file: file.to_path_buf(),
            line,
            element: element.into(),
            message: message.into(),
            hint: hint.into(),
        }
    }
}

impl fmt::Display for UrdfError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        if !self.element.is_empty() {
            write!(f, ": {}", self.element)?;
        }
        write!(f, ": {}", self.message)?;
        if !self.hint.is_empty() {
            write!(f, "\n  hint: {}", self.hint)?;
        }
        Ok(())
    }
}

impl std::error::Error for UrdfError {}
