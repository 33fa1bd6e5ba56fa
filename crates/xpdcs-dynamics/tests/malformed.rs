//! Every defect urdf-rs lets through is caught with its own kind, and the element's line.

use std::path::PathBuf;
use xpdcs_dynamics::{Robot, UrdfErrorKind as Kind};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures/bad-urdf")
        .join(name)
}

/// (file, kind, line of the offending element or None, text the message must contain)
const CASES: &[(&str, Kind, Option<u32>, &str)] = &[
    (
        "missing_parent_link.urdf",
        Kind::MissingLink,
        Some(11),
        "parent link 'uper' does not exist",
    ),
    (
        "missing_child_link.urdf",
        Kind::MissingLink,
        Some(9),
        "child link 'upper_arm'",
    ),
    (
        "duplicate_link.urdf",
        Kind::DuplicateName,
        Some(9),
        "second link named 'fore'",
    ),
    (
        "duplicate_joint.urdf",
        Kind::DuplicateName,
        Some(14),
        "second joint named 'elbow'",
    ),
    ("branching.urdf", Kind::NotAChain, Some(14), "branches"),
    (
        "two_roots.urdf",
        Kind::NotAChain,
        Some(9),
        "no parent joint",
    ),
    (
        "missing_inertial.urdf",
        Kind::MissingInertial,
        Some(7),
        "no <inertial>",
    ),
    (
        "inertia_not_positive_definite.urdf",
        Kind::InertiaNotPositiveDefinite,
        Some(7),
        "not positive definite",
    ),
    (
        "inertia_triangle.urdf",
        Kind::InertiaTriangle,
        Some(7),
        "triangle inequality",
    ),
    (
        "vector_extra_element.urdf",
        Kind::VectorLength,
        Some(12),
        "found 4 item(s)",
    ),
    (
        "vector_not_numeric.urdf",
        Kind::VectorLength,
        Some(12),
        "three finite numbers",
    ),
    (
        "revolute_without_limit.urdf",
        Kind::BadLimit,
        Some(11),
        "needs <limit>",
    ),
    (
        "floating_joint.urdf",
        Kind::UnsupportedJoint,
        Some(9),
        "floating",
    ),
    (
        "zero_mass.urdf",
        Kind::BadMass,
        Some(7),
        "mass 0 kg is out of range",
    ),
    (
        "mass_1e308.urdf",
        Kind::BadMass,
        Some(7),
        "mass 1e308 kg is out of range: allowed 1e-6 to 1e5 kg",
    ),
    (
        "mass_1e-300.urdf",
        Kind::BadMass,
        Some(7),
        "mass 1e-300 kg is out of range",
    ),
    (
        "origin_1e308.urdf",
        Kind::VectorLength,
        Some(12),
        "of magnitude at most 100",
    ),
    ("not_xml.urdf", Kind::Xml, Some(13), "not well-formed XML"),
    ("arm.urdf.xacro", Kind::Xacro, None, "xacro"),
];

#[test]
fn each_malformed_file_gives_its_own_error() {
    for (file, kind, line, text) in CASES {
        let err = Robot::from_urdf_file(fixture(file)).expect_err(file);
        assert_eq!(err.kind, *kind, "{file}: {err}");
        assert_eq!(err.line, *line, "{file}: {err}");
        let shown = err.to_string();
        assert!(shown.contains(text), "{file}: '{shown}' lacks '{text}'");
        assert!(
            shown.contains(file),
            "{file}: the message must name the file: {shown}"
        );
        assert!(
            shown.contains("hint:"),
            "{file}: the message must say how to fix it: {shown}"
        );
    }
}

#[test]
fn every_fixture_is_covered() {
    let dir = fixture("");
    let mut files: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    let mut covered: Vec<String> = CASES.iter().map(|c| c.0.to_string()).collect();
    covered.sort();
    assert_eq!(files, covered);
}

#[test]
fn a_missing_file_is_an_io_error() {
    let err = Robot::from_urdf_file("no/such/robot.urdf").unwrap_err();
    assert_eq!(err.kind, Kind::Io);
    assert!(err.to_string().contains("no/such/robot.urdf"));
}

#[test]
fn a_loop_of_joints_is_not_a_chain() {
    let urdf = r#"<robot name="loop"><link name="a"/><link name="b"/>
        <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>
        <joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint></robot>"#;
    assert_eq!(
        Robot::from_urdf_str(urdf, "loop.urdf").unwrap_err().kind,
        Kind::NotAChain
    );
}

#[test]
fn a_chain_of_fixed_joints_has_no_degrees_of_freedom() {
    let urdf = r#"<robot name="statue"><link name="a"/><link name="b"/>
        <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint></robot>"#;
    assert_eq!(
        Robot::from_urdf_str(urdf, "statue.urdf").unwrap_err().kind,
        Kind::NoMovingJoint
    );
}
