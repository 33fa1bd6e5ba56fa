//! Loading a fixed-base serial chain from URDF.
//!
//! urdf-rs does the semantic parse; it does not report lines and accepts several defects
//! silently (a joint whose links do not exist, duplicate names, a revolute joint without
//! limits, non-numeric vector elements). So the text is first read with roxmltree, which
//! knows every element's line, and checked here before and after urdf-rs has seen it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use nalgebra::{Isometry3, Matrix3, SymmetricEigen, Translation3, UnitQuaternion, Vector3};

use crate::error::{UrdfError, UrdfErrorKind as Kind};
use crate::model::{Joint, JointKind, Limits, LinkFrame, Robot};
use crate::spatial::{Inertia, Transform};

/// Relative tolerance of the physical-consistency checks on inertia tensors.
const INERTIA_TOLERANCE: f64 = 1e-9;

/// A link's mass, kg: from a sensor's gram to a gantry's hundred tonnes.
pub const MASS_KG: (f64, f64) = (1e-6, 1e5);

/// The largest magnitude of an inertia entry, kg m^2.
pub const MAX_INERTIA: f64 = 1e6;

/// The largest magnitude of a length (xyz) in the file, m; angles (rpy) are bounded by 1e3 rad.
pub const MAX_LENGTH_M: f64 = 100.0;

/// The largest magnitude of a joint limit (rad or m, N m or N, rad/s or m/s).
pub const MAX_LIMIT: f64 = 1e6;

/// The most moving joints a robot may have: as many as a topology may drive
/// (`xpdcs_topology::MAX_JOINTS`), one actuator transputer each.
pub const MAX_DOF: usize = 31;

impl Robot {
    /// Load and validate a URDF file.
    pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<Robot, UrdfError> {
        let path = path.as_ref();
        let text = xpdcs_files::read_text(path, xpdcs_files::MAX_URDF_BYTES).map_err(|e| {
            UrdfError::new(
                Kind::Io,
                path,
                None,
                "",
                e.to_string(),
                "check the path; robot files ship in configs/robots/",
            )
        })?;
        Robot::from_urdf_str(&text, path)
    }

    /// Load and validate URDF text; `path` names it in errors.
    pub fn from_urdf_str(text: &str, path: impl AsRef<Path>) -> Result<Robot, UrdfError> {
        let path = path.as_ref();
        let source = SourceMap::read(text, path)?;
        let parsed = urdf_rs::read_from_string(text).map_err(|e| {
            UrdfError::new(
                Kind::Parse,
                path,
                None,
                "<robot>",
                format!("urdf-rs cannot read the document: {e}"),
                "compare the elements with the URDF specification (wiki.ros.org/urdf/XML)",
            )
        })?;
        Builder {
            path,
            source: &source,
            urdf: &parsed,
            link_index: parsed
                .links
                .iter()
                .enumerate()
                .map(|(i, l)| (l.name.as_str(), i))
                .collect(),
        }
        .build()
    }
}

/// What the raw XML says about each link and joint: its line and the children that urdf-rs
/// would silently default.
#[derive(Debug, Default)]
struct SourceMap {
    links: BTreeMap<String, LinkSource>,
    joints: BTreeMap<String, JointSource>,
}

#[derive(Debug)]
struct LinkSource {
    line: u32,
    has_inertial: bool,
}

#[derive(Debug)]
struct JointSource {
    line: u32,
    has_limit: bool,
}

/// 1-based line of a node. roxmltree's own `text_pos_at` rescans the text from its start,
/// which makes a pass over every element quadratic; this is a binary search.
struct Lines(Vec<usize>);

impl Lines {
    fn new(text: &str) -> Lines {
        Lines(text.match_indices('\n').map(|(i, _)| i).collect())
    }

    fn of(&self, node: roxmltree::Node) -> u32 {
        let offset = node.range().start;
        (self.0.partition_point(|&nl| nl < offset) + 1) as u32
    }
}

/// `<joint name="elbow">`, or the bare tag where there is no name.
fn describe(node: roxmltree::Node) -> String {
    let tag = node.tag_name().name();
    match node.attribute("name") {
        Some(name) => format!("<{tag} name=\"{name}\">"),
        None => format!("<{tag}>"),
    }
}

fn looks_like_xacro(text: &str, path: &Path) -> bool {
    path.extension().is_some_and(|e| e == "xacro")
        || text.contains("xmlns:xacro")
        || text.contains("<xacro:")
}

impl SourceMap {
    fn read(text: &str, path: &Path) -> Result<SourceMap, UrdfError> {
        if looks_like_xacro(text, path) {
            return Err(UrdfError::new(
                Kind::Xacro,
                path,
                None,
                "",
                "this is a xacro file; xpdcs reads plain URDF",
                format!(
                    "expand it first: `xacro {} > robot.urdf` (ROS xacro package), then load robot.urdf",
                    path.display()
                ),
            ));
        }
        let doc = roxmltree::Document::parse(text).map_err(|e| {
            let pos = e.pos();
            UrdfError::new(
                Kind::Xml,
                path,
                Some(pos.row),
                "",
                format!("not well-formed XML: {e}"),
                "fix the XML syntax at that position",
            )
        })?;
        let root = doc.root_element();
        if root.tag_name().name() != "robot" {
            return Err(UrdfError::new(
                Kind::Xml,
                path,
                Some(Lines::new(text).of(root)),
                format!("<{}>", root.tag_name().name()),
                "the root element must be <robot>",
                "a URDF file is one <robot name=\"...\"> holding <link> and <joint> elements",
            ));
        }
        let lines = Lines::new(text);
        check_vectors(&doc, &lines, path)?;

        let mut map = SourceMap::default();
        for node in root.children().filter(roxmltree::Node::is_element) {
            let tag = node.tag_name().name();
            if tag != "link" && tag != "joint" {
                continue;
            }
            let line = lines.of(node);
            let name = node.attribute("name").ok_or_else(|| {
                UrdfError::new(
                    Kind::Parse,
                    path,
                    Some(line),
                    format!("<{tag}>"),
                    format!("a <{tag}> without a name"),
                    "give it a unique name=\"...\" attribute".to_string(),
                )
            })?;
            let has_child = |child: &str| node.children().any(|c| c.has_tag_name(child));
            let previous = if tag == "link" {
                map.links
                    .insert(
                        name.to_string(),
                        LinkSource {
                            line,
                            has_inertial: has_child("inertial"),
                        },
                    )
                    .map(|p| p.line)
            } else {
                map.joints
                    .insert(
                        name.to_string(),
                        JointSource {
                            line,
                            has_limit: has_child("limit"),
                        },
                    )
                    .map(|p| p.line)
            };
            if let Some(first) = previous {
                return Err(UrdfError::new(
                    Kind::DuplicateName,
                    path,
                    Some(line),
                    describe(node),
                    format!("a second {tag} named '{name}' (the first is on line {first})"),
                    format!("{tag} names must be unique: rename one of them"),
                ));
            }
        }
        Ok(map)
    }
}

/// Every xyz/rpy attribute holds exactly three numbers (urdf-rs drops non-numeric extras).
fn check_vectors(doc: &roxmltree::Document, lines: &Lines, path: &Path) -> Result<(), UrdfError> {
    for node in doc.descendants().filter(roxmltree::Node::is_element) {
        if !matches!(node.tag_name().name(), "origin" | "axis") {
            continue;
        }
        for attr in ["xyz", "rpy"] {
            let Some(value) = node.attribute(attr) else {
                continue;
            };
            let items: Vec<&str> = value.split_whitespace().collect();
            let largest = if attr == "xyz" { MAX_LENGTH_M } else { 1e3 };
            let numeric = items.iter().all(|s| {
                s.parse::<f64>()
                    .is_ok_and(|v| v.is_finite() && v.abs() <= largest)
            });
            if items.len() != 3 || !numeric {
                let owner = node.parent_element().map(describe).unwrap_or_default();
                return Err(UrdfError::new(
                    Kind::VectorLength,
                    path,
                    Some(lines.of(node)),
                    format!("<{} {attr}=\"{value}\"> in {owner}", node.tag_name().name()),
                    format!(
                        "{attr} must be three finite numbers of magnitude at most {largest}, found {} item(s): {value}",
                        items.len()
                    ),
                    format!(
                        "write {attr}=\"x y z\" with exactly three numbers ({})",
                        if attr == "xyz" { "metres" } else { "radians" }
                    ),
                ));
            }
        }
    }
    Ok(())
}

fn pose(p: &urdf_rs::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
        UnitQuaternion::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]),
    )
}

struct Builder<'a> {
    path: &'a Path,
    source: &'a SourceMap,
    urdf: &'a urdf_rs::Robot,
    /// Each link's index in `urdf.links`, so that looking links up stays linear overall.
    link_index: BTreeMap<&'a str, usize>,
}

impl Builder<'_> {
    fn joint_line(&self, name: &str) -> Option<u32> {
        self.source.joints.get(name).map(|j| j.line)
    }

    fn link_line(&self, name: &str) -> Option<u32> {
        self.source.links.get(name).map(|l| l.line)
    }

    fn error(
        &self,
        kind: Kind,
        line: Option<u32>,
        element: String,
        message: String,
        hint: String,
    ) -> UrdfError {
        UrdfError::new(kind, self.path, line, element, message, hint)
    }

    fn joint_error(&self, joint: &str, kind: Kind, message: String, hint: String) -> UrdfError {
        self.error(
            kind,
            self.joint_line(joint),
            format!("<joint name=\"{joint}\">"),
            message,
            hint,
        )
    }

    fn link_error(&self, link: &str, kind: Kind, message: String, hint: String) -> UrdfError {
        self.error(
            kind,
            self.link_line(link),
            format!("<link name=\"{link}\">"),
            message,
            hint,
        )
    }

    /// The joints in chain order from the single root link.
    fn chain(&self) -> Result<(String, Vec<&urdf_rs::Joint>), UrdfError> {
        let links: BTreeSet<&str> = self.urdf.links.iter().map(|l| l.name.as_str()).collect();
        let known = || links.iter().copied().collect::<Vec<_>>().join(", ");
        let mut child_of: BTreeMap<&str, &urdf_rs::Joint> = BTreeMap::new();
        let mut children: BTreeMap<&str, &urdf_rs::Joint> = BTreeMap::new();
        for joint in &self.urdf.joints {
            for (role, link) in [("parent", &joint.parent.link), ("child", &joint.child.link)] {
                if !links.contains(link.as_str()) {
                    return Err(self.joint_error(
                        &joint.name,
                        Kind::MissingLink,
                        format!("{role} link '{link}' does not exist"),
                        format!(
                            "declare <link name=\"{link}\"> or correct <{role} link=\"...\">; links in this file: {}",
                            known()
                        ),
                    ));
                }
            }
            if let Some(other) = child_of.insert(&joint.child.link, joint) {
                return Err(self.joint_error(
                    &joint.name,
                    Kind::NotAChain,
                    format!(
                        "link '{}' is already the child of joint '{}'",
                        joint.child.link, other.name
                    ),
                    "a link has one parent joint: remove one of the two or give it another child"
                        .into(),
                ));
            }
            if let Some(other) = children.insert(&joint.parent.link, joint) {
                return Err(self.joint_error(
                    &joint.name,
                    Kind::NotAChain,
                    format!(
                        "link '{}' branches: joints '{}' and '{}' both hang from it",
                        joint.parent.link, other.name, joint.name
                    ),
                    "xpdcs models serial arms: keep one chain (move extra frames onto the last link with fixed joints)".into(),
                ));
            }
        }
        let roots: Vec<&str> = links
            .iter()
            .copied()
            .filter(|l| !child_of.contains_key(l))
            .collect();
        let root = match roots.as_slice() {
            [root] => root.to_string(),
            [] => {
                return Err(self.error(
                    Kind::NotAChain,
                    None,
                    "<robot>".into(),
                    "every link has a parent joint, so the joints form a loop".into(),
                    "a serial chain starts at a base link that no joint moves".into(),
                ));
            }
            [first, second, ..] => {
                return Err(self.link_error(
                    second,
                    Kind::NotAChain,
                    format!(
                        "links '{first}' and '{second}' both have no parent joint: the file holds {} separate pieces",
                        roots.len()
                    ),
                    "join every link to the chain with a joint, or delete the stray links".into(),
                ));
            }
        };
        let mut order = Vec::with_capacity(self.urdf.joints.len());
        let mut link = root.as_str();
        while let Some(joint) = children.get(link) {
            order.push(*joint);
            link = &joint.child.link;
        }
        if order.len() != self.urdf.joints.len() {
            let stray = self
                .urdf
                .joints
                .iter()
                .find(|j| !order.iter().any(|o| o.name == j.name))
                .map_or("", |j| j.name.as_str());
            return Err(self.joint_error(
                stray,
                Kind::NotAChain,
                "this joint is on a loop that the base link does not reach".into(),
                "a serial chain has no loops: remove the joint that closes it".into(),
            ));
        }
        Ok((root, order))
    }

    /// The link's inertia in its own frame; `None` for a massless frame with no `<inertial>`.
    fn link_inertia(&self, name: &str, moved: bool) -> Result<Option<Inertia>, UrdfError> {
        let has_inertial = self.source.links.get(name).is_some_and(|l| l.has_inertial);
        if !has_inertial {
            if moved {
                return Err(self.link_error(
                    name,
                    Kind::MissingInertial,
                    "a link moved by a joint has no <inertial>".into(),
                    "add <inertial> with <origin>, <mass value> and <inertia ixx.. izz> (from CAD or identification)".into(),
                ));
            }
            return Ok(None);
        }
        let link = &self.urdf.links[*self
            .link_index
            .get(name)
            .expect("chain() checked every link exists")];
        let inertial = &link.inertial;
        let mass = inertial.mass.value;
        let i = &inertial.inertia;
        let all_zero = [i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz]
            .iter()
            .all(|v| *v == 0.0);
        if !moved && mass == 0.0 && all_zero {
            return Ok(None); // a massless frame written with an explicit zero <inertial>
        }
        if !(mass.is_finite() && mass >= MASS_KG.0 && mass <= MASS_KG.1) {
            return Err(self.link_error(
                name,
                Kind::BadMass,
                format!(
                    "mass {} kg is out of range: allowed {:e} to {:e} kg",
                    if mass == 0.0 { "0".into() } else { format!("{mass:e}") },
                    MASS_KG.0,
                    MASS_KG.1
                ),
                "set <mass value> to the link's mass in kg, or drop <inertial> from a massless frame".into(),
            ));
        }
        let tensor = Matrix3::new(
            i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
        );
        self.check_inertia(name, &tensor)?;
        let frame = pose(&inertial.origin);
        let rotation = frame.rotation.to_rotation_matrix();
        let about_com = rotation.matrix() * tensor * rotation.matrix().transpose();
        Ok(Some(Inertia::from_com(
            mass,
            &frame.translation.vector,
            &about_com,
        )))
    }

    fn check_inertia(&self, name: &str, tensor: &Matrix3<f64>) -> Result<(), UrdfError> {
        let listed = format!(
            "ixx={} iyy={} izz={} ixy={} ixz={} iyz={}",
            tensor[(0, 0)],
            tensor[(1, 1)],
            tensor[(2, 2)],
            tensor[(0, 1)],
            tensor[(0, 2)],
            tensor[(1, 2)]
        );
        if tensor
            .iter()
            .any(|v| !(v.is_finite() && v.abs() <= MAX_INERTIA))
        {
            return Err(self.link_error(
                name,
                Kind::InertiaNotPositiveDefinite,
                format!("inertia has an entry that is not finite or above {MAX_INERTIA:e} in magnitude ({listed})"),
                "write finite numbers in kg m^2".into(),
            ));
        }
        let mut moments = SymmetricEigen::new(*tensor).eigenvalues;
        moments.as_mut_slice().sort_by(f64::total_cmp);
        let scale = moments
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()))
            .max(f64::MIN_POSITIVE);
        if moments[0] <= INERTIA_TOLERANCE * scale {
            return Err(self.link_error(
                name,
                Kind::InertiaNotPositiveDefinite,
                format!(
                    "inertia is not positive definite: principal moments {:.6e}, {:.6e}, {:.6e} ({listed})",
                    moments[0], moments[1], moments[2]
                ),
                "every principal moment of a real body is > 0: check signs and units (kg m^2); a point mass needs a small sphere's inertia".into(),
            ));
        }
        if moments[0] + moments[1] < moments[2] * (1.0 - INERTIA_TOLERANCE) {
            return Err(self.link_error(
                name,
                Kind::InertiaTriangle,
                format!(
                    "principal moments {:.6e} + {:.6e} < {:.6e} violate the triangle inequality ({listed})",
                    moments[0], moments[1], moments[2]
                ),
                "no real body has such moments (each must be at most the sum of the other two): a value is likely mistyped or in the wrong frame".into(),
            ));
        }
        Ok(())
    }

    fn kind_and_limits(
        &self,
        joint: &urdf_rs::Joint,
    ) -> Result<Option<(JointKind, Option<Limits>)>, UrdfError> {
        use urdf_rs::JointType as T;
        let kind = match joint.joint_type {
            T::Fixed => return Ok(None),
            T::Revolute => JointKind::Revolute,
            T::Continuous => JointKind::Continuous,
            T::Prismatic => JointKind::Prismatic,
            T::Floating | T::Planar | T::Spherical => {
                return Err(self.joint_error(
                    &joint.name,
                    Kind::UnsupportedJoint,
                    format!("joint type {:?} is not supported", joint.joint_type).to_lowercase(),
                    "xpdcs models fixed-base serial arms: use revolute, continuous, prismatic or fixed joints".into(),
                ));
            }
        };
        let has_limit = self
            .source
            .joints
            .get(&joint.name)
            .is_some_and(|j| j.has_limit);
        let l = &joint.limit;
        let limits = match kind {
            JointKind::Continuous => has_limit.then_some(Limits {
                lower: f64::NEG_INFINITY,
                upper: f64::INFINITY,
                effort: l.effort,
                velocity: l.velocity,
            }),
            _ if !has_limit => {
                return Err(self.joint_error(
                    &joint.name,
                    Kind::BadLimit,
                    format!("a {} joint needs <limit>", kind.as_str()),
                    "add <limit lower=\"..\" upper=\"..\" effort=\"..\" velocity=\"..\"/>, or make it continuous".into(),
                ));
            }
            _ if [l.lower, l.upper, l.effort, l.velocity]
                .iter()
                .any(|v| !(v.is_finite() && v.abs() <= MAX_LIMIT)) =>
            {
                return Err(self.joint_error(
                    &joint.name,
                    Kind::BadLimit,
                    format!(
                        "limit lower={} upper={} effort={} velocity={} has a value that is not finite or above {MAX_LIMIT:e} in magnitude",
                        l.lower, l.upper, l.effort, l.velocity
                    ),
                    "write the limits in rad (or m), N m (or N) and rad/s (or m/s)".into(),
                ));
            }
            _ if l.lower > l.upper => {
                return Err(self.joint_error(
                    &joint.name,
                    Kind::BadLimit,
                    format!("limit lower={} is above upper={}", l.lower, l.upper),
                    "swap lower and upper".into(),
                ));
            }
            _ => Some(Limits {
                lower: l.lower,
                upper: l.upper,
                effort: l.effort,
                velocity: l.velocity,
            }),
        };
        Ok(Some((kind, limits)))
    }

    fn build(&self) -> Result<Robot, UrdfError> {
        let (base_link, order) = self.chain()?;
        let mut joints: Vec<Joint> = Vec::new();
        let mut links = vec![LinkFrame {
            name: base_link.clone(),
            body: None,
            offset: Isometry3::identity(),
            parent_joint: None,
            parent_link: None,
        }];
        // Pose of the current link in the frame of the moving body it is welded to.
        let mut offset = Isometry3::identity();
        for urdf_joint in order {
            let origin = offset * pose(&urdf_joint.origin);
            let child = urdf_joint.child.link.clone();
            match self.kind_and_limits(urdf_joint)? {
                None => {
                    offset = origin;
                    if let Some(inertia) = self.link_inertia(&child, false)? {
                        // A welded link adds its inertia to the body it rides on.
                        if let Some(body) = joints.last_mut() {
                            let weld = Transform::from_pose(
                                origin.rotation.to_rotation_matrix().matrix(),
                                &origin.translation.vector,
                            );
                            body.inertia =
                                body.inertia.add(&weld.apply_transpose_inertia(&inertia));
                        }
                    }
                }
                Some((kind, limits)) => {
                    let axis = Vector3::from(urdf_joint.axis.xyz.0);
                    let norm = axis.norm();
                    if norm.is_nan() || norm <= 1e-12 {
                        return Err(self.joint_error(
                            &urdf_joint.name,
                            Kind::BadAxis,
                            "axis has zero length".into(),
                            "write <axis xyz=\"0 0 1\"/> with the joint's axis in its frame".into(),
                        ));
                    }
                    let inertia = self
                        .link_inertia(&child, true)?
                        .expect("moved links have inertia");
                    joints.push(Joint::new(
                        urdf_joint.name.clone(),
                        kind,
                        (urdf_joint.parent.link.clone(), child.clone()),
                        axis / norm,
                        origin,
                        limits,
                        inertia,
                    ));
                    offset = Isometry3::identity();
                }
            }
            links.push(LinkFrame {
                name: child,
                body: joints.len().checked_sub(1),
                offset,
                parent_joint: Some(urdf_joint.name.clone()),
                parent_link: Some(urdf_joint.parent.link.clone()),
            });
        }
        if joints.len() > MAX_DOF {
            return Err(self.error(
                Kind::NotAChain,
                None,
                format!("<robot name=\"{}\">", self.urdf.name),
                format!(
                    "the chain has {} moving joints, more than the {MAX_DOF} a robot may have",
                    joints.len()
                ),
                "xpdcs drives at most 31 joints, one actuator transputer each: model a shorter chain".into(),
            ));
        }
        if joints.is_empty() {
            return Err(self.error(
                Kind::NoMovingJoint,
                None,
                format!("<robot name=\"{}\">", self.urdf.name),
                "the chain has no revolute, continuous or prismatic joint".into(),
                "a robot needs at least one moving joint".into(),
            ));
        }
        Ok(Robot {
            name: self.urdf.name.clone(),
            source: self.path.to_path_buf(),
            base_link,
            joints,
            links,
            gravity: Robot::STANDARD_GRAVITY,
        })
    }
}
