//! `xpdcs model` end to end: valid robots print their dynamics, bad input exits 2 with a
//! message and never a panic.

mod common;

use common::{stderr, xpdcs};

use std::path::Path;

#[test]
fn puma_json_has_the_documented_fields() {
    let out = xpdcs(&[
        "model",
        "configs/robots/puma560.urdf",
        "--q",
        "0.1,0.2,0.3,0.4,0.5,0.6",
        "--qd",
        "0.1,0.1,0.1,0.1,0.1,0.1",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("valid JSON");
    let joints: Vec<&str> = doc["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| j.as_str().unwrap())
        .collect();
    assert_eq!(
        joints,
        [
            "waist",
            "shoulder",
            "elbow",
            "wrist_roll",
            "wrist_bend",
            "flange"
        ]
    );
    let m = doc["mass_matrix"].as_array().unwrap();
    assert_eq!(m.len(), 6);
    for (i, row) in m.iter().enumerate() {
        let row = row.as_array().unwrap();
        assert_eq!(row.len(), 6);
        assert!(
            row[i].as_f64().unwrap() > 0.0,
            "diagonal of M must be positive"
        );
        for (j, v) in row.iter().enumerate() {
            let mirror = m[j].as_array().unwrap()[i].as_f64().unwrap();
            assert!((v.as_f64().unwrap() - mirror).abs() < 1e-12, "M symmetric");
        }
    }
    let field = |k: &str| -> Vec<f64> {
        doc[k]
            .as_array()
            .unwrap_or_else(|| panic!("{k}"))
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let (bias, gravity, rnea) = (field("bias"), field("gravity"), field("rnea"));
    // qdd = 0, so RNEA = C qd + g.
    for i in 0..6 {
        assert!(
            (rnea[i] - bias[i] - gravity[i]).abs() < 1e-9,
            "rnea = bias + gravity at joint {i}"
        );
    }
    assert!(gravity[1].abs() > 1.0, "the PUMA shoulder carries gravity");
    assert_eq!(doc["regressor"]["cols"], 60);
}

#[test]
fn text_output_shows_chain_and_matrices() {
    let out = xpdcs(&["model", "configs/robots/gmf_a500.urdf", "--q", "0,-0.5"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    for needle in [
        "shoulder",
        "elbow",
        "M(q)",
        "C(q,qd) qd",
        "g(q)",
        "RNEA torque",
        "regressor Y",
    ] {
        assert!(text.contains(needle), "missing '{needle}' in:\n{text}");
    }
}

#[test]
fn gravity_off_zeroes_the_gravity_torques() {
    let out = xpdcs(&[
        "model",
        "configs/robots/puma560.urdf",
        "--gravity",
        "off",
        "--json",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(
        doc["gravity"]
            .as_array()
            .unwrap()
            .iter()
            .all(|v| v.as_f64() == Some(0.0))
    );
    assert!(
        doc["rnea"]
            .as_array()
            .unwrap()
            .iter()
            .all(|v| v.as_f64() == Some(0.0))
    );
}

fn assert_input_error(args: &[&str], needle: &str) {
    let out = xpdcs(args);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{args:?} should exit 2: {err}");
    assert!(err.contains(needle), "{args:?}: '{err}' lacks '{needle}'");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
}

#[test]
fn every_malformed_urdf_exits_2_with_its_message() {
    let cases = [
        (
            "missing_parent_link.urdf",
            "parent link 'uper' does not exist",
        ),
        (
            "missing_child_link.urdf",
            "child link 'upper_arm' does not exist",
        ),
        ("duplicate_link.urdf", "a second link named 'fore'"),
        ("duplicate_joint.urdf", "a second joint named 'elbow'"),
        ("branching.urdf", "branches"),
        ("two_roots.urdf", "no parent joint"),
        ("missing_inertial.urdf", "has no <inertial>"),
        (
            "inertia_not_positive_definite.urdf",
            "not positive definite",
        ),
        ("inertia_triangle.urdf", "triangle inequality"),
        ("vector_extra_element.urdf", "three finite numbers"),
        ("vector_not_numeric.urdf", "three finite numbers"),
        ("revolute_without_limit.urdf", "needs <limit>"),
        ("floating_joint.urdf", "not supported"),
        ("zero_mass.urdf", "mass 0 kg is out of range"),
        ("mass_1e308.urdf", "mass 1e308 kg is out of range"),
        ("mass_1e-300.urdf", "mass 1e-300 kg is out of range"),
        ("origin_1e308.urdf", "of magnitude at most 100"),
        ("not_xml.urdf", "not well-formed XML"),
        ("arm.urdf.xacro", "xacro"),
    ];
    for (file, needle) in cases {
        let path = Path::new("tests/fixtures/bad-urdf").join(file);
        let path = path.to_str().unwrap();
        assert_input_error(&["model", path], needle);
        assert_input_error(&["model", path, "--json"], path);
    }
}

#[test]
fn bad_arguments_exit_2() {
    assert_input_error(
        &["model", "configs/robots/missing.urdf"],
        "cannot read the file",
    );
    assert_input_error(
        &[
            "model",
            "configs/robots/gmf_a500.urdf",
            "--q",
            "0.1,0.2,0.3",
        ],
        "--q has 3 value(s) but robot 'gmf_a500' has 2 joints (shoulder, elbow)",
    );
    assert_input_error(
        &["model", "configs/robots/gmf_a500.urdf", "--qd", "1,abc"],
        "'abc' is not a number of magnitude at most 1e6",
    );
    // A state so large that the dynamics would overflow to inf is refused, not printed.
    assert_input_error(
        &["model", "configs/robots/gmf_a500.urdf", "--qd", "1e308,0"],
        "'1e308' is not a number of magnitude at most 1e6",
    );
    assert_input_error(
        &[
            "model",
            "configs/robots/gmf_a500.urdf",
            "--gravity",
            "sideways",
        ],
        "sideways",
    );
}
