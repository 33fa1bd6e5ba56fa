//! Config files: the shipped ones load, and each defect is reported where it is.

mod common;

use std::path::{Path, PathBuf};

use xpdcs_control::config::{ControlConfig, ControlSetup, Source};
use xpdcs_control::{ANLCT, Gains, Laws, NLCT, PD};

/// The gains a text's `[controller]` gives.
fn gains_of(text: &str) -> Gains {
    let robot = common::robot("gmf_a500.urdf");
    let src = Source {
        path: Path::new("test.toml"),
        text,
    };
    let cfg: ControlConfig = src.parse().unwrap();
    cfg.controller.gains(&src, &robot).unwrap()
}

fn load_text(text: &str) -> Result<ControlSetup, String> {
    let robot = common::robot("gmf_a500.urdf");
    let src = Source {
        path: Path::new("test.toml"),
        text,
    };
    let cfg: ControlConfig = src.parse().map_err(|e| e.to_string())?;
    let controller = cfg
        .controller
        .build(&src, &robot, &Laws::builtin(), None)
        .map_err(|e| e.to_string())?;
    let reference = cfg
        .reference
        .build(&src, &robot)
        .map_err(|e| e.to_string())?;
    Ok(ControlSetup {
        controller,
        reference,
    })
}

const GOOD: &str = r#"
[controller]
law = "nlct"
gains.shoulder = { kp = 2500.0, kd = 200.0 }
gains.elbow = { kp = 500.0, kd = 30.0 }

[reference]
kind = "paper-fig5"
omega = 4.0
"#;

/// The control sections of the shipped experiment files (the runtime reads the rest).
#[derive(serde::Deserialize)]
struct Sections {
    controller: xpdcs_control::config::ControllerConfig,
    reference: xpdcs_control::config::ReferenceConfig,
}

#[test]
fn shipped_configs_load() {
    let robot = common::robot("gmf_a500.urdf");
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    for (file, law) in [("fig4.toml", PD), ("fig5.toml", ANLCT)] {
        let path = dir.join(file);
        let text = std::fs::read_to_string(&path).unwrap();
        let src = Source {
            path: &path,
            text: &text,
        };
        let sections: Sections = src.parse().unwrap_or_else(|e| panic!("{e}"));
        let controller = sections
            .controller
            .build(&src, &robot, &Laws::builtin(), None)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(controller.name(), law, "{file}");
        assert_eq!(sections.reference.build(&src, &robot).unwrap().dof(), 2);
    }
}

#[test]
fn a_good_config_binds_joint_names() {
    let setup = load_text(GOOD).unwrap();
    assert_eq!(setup.controller.name(), NLCT);
    // Shoulder is chain index 0: its kp is 2500.
    assert_eq!(gains_of(GOOD).kp[(0, 0)], 2500.0);
    // The paper's link 1 (shoulder) follows 0.25 sin(omega t).
    let sp = setup.reference.joints[0].at(0.1);
    assert!((sp.position - 0.25 * (0.4f64).sin()).abs() < 1e-15);
}

fn assert_error(text: &str, needles: &[&str]) {
    let err = load_text(text).expect_err("must be rejected");
    for n in needles {
        assert!(err.contains(n), "'{err}' lacks '{n}'");
    }
    assert!(err.contains("hint:"), "no hint in '{err}'");
}

#[test]
fn unknown_keys_are_located() {
    let text = GOOD.replace("law = \"nlct\"", "law = \"nlct\"\nlaww = 3");
    assert_error(&text, &["test.toml:4:1", "unknown field `laww`"]);
}

#[test]
fn wrong_types_are_located() {
    let text = GOOD.replace("omega = 4.0", "omega = \"fast\"");
    assert_error(&text, &["test.toml:9:9", "invalid type"]);
}

#[test]
fn unknown_laws_are_listed() {
    let text = GOOD.replace("\"nlct\"", "\"lqr\"");
    assert_error(&text, &["test.toml:3:7", "pd", "anlct"]);
}

#[test]
fn non_positive_gains_are_located() {
    let text = GOOD.replace("kp = 500.0", "kp = -500.0");
    assert_error(
        &text,
        &[
            "test.toml:5:",
            "controller.gains.elbow.kp",
            "-500 is out of range: allowed 1e-6 to 1e9",
        ],
    );
}

#[test]
fn unknown_joints_name_the_robot_s_joints() {
    let text = GOOD.replace("gains.elbow", "gains.wrist");
    assert_error(
        &text,
        &["test.toml:5:", "no joint 'wrist'", "shoulder, elbow"],
    );
}

#[test]
fn a_joint_without_gains_is_named() {
    let text = GOOD.replace("gains.elbow = { kp = 500.0, kd = 30.0 }\n", "");
    assert_error(&text, &["joint 'elbow' has no gains"]);
}

#[test]
fn wrong_matrix_lengths_are_reported() {
    let text = r#"
[controller]
law = "pd"
kp_matrix = [[2500.0, 0.0], [0.0, 500.0, 1.0]]
kd_matrix = [[200.0, 0.0], [0.0, 30.0]]
[reference]
kind = "paper-fig4"
"#;
    assert_error(
        text,
        &[
            "test.toml:4:13",
            "controller.kp_matrix",
            "must be 2 rows of 2",
            "[2, 3]",
        ],
    );
}

#[test]
fn full_matrices_work() {
    let text = r#"
[controller]
law = "pd"
kp_matrix = [[2500.0, 10.0], [10.0, 500.0]]
kd_matrix = [[200.0, 0.0], [0.0, 30.0]]
[reference]
kind = "paper-fig4"
"#;
    load_text(text).unwrap();
    assert!(!gains_of(text).is_diagonal());
}

#[test]
fn fig5_needs_omega_and_fig4_refuses_it() {
    assert_error(&GOOD.replace("omega = 4.0\n", ""), &["needs omega"]);
    assert_error(
        &GOOD.replace("paper-fig5", "paper-fig4"),
        &["test.toml:9:", "has no omega"],
    );
}

#[test]
fn per_joint_references() {
    let text = r#"
[controller]
law = "pd"
gains.shoulder = { kp = 2500.0, kd = 200.0 }
gains.elbow = { kp = 500.0, kd = 30.0 }
[reference]
kind = "joints"
[[reference.joint]]
name = "elbow"
quintic = { from = 0.0, to = 1.0, start = 0.5, duration = 2.0 }
[[reference.joint]]
name = "shoulder"
offset = 0.1
sines = [{ amplitude = 0.2, omega = 3.0 }, { amplitude = 0.05, omega = 9.0, phase = 1.0 }]
"#;
    let setup = load_text(text).unwrap();
    assert_eq!(setup.reference.joints[1].at(10.0).position, 1.0);
    assert!((setup.reference.joints[0].at(0.0).position - (0.1 + 0.05 * 1f64.sin())).abs() < 1e-15);
    assert_error(
        &text.replace("name = \"shoulder\"", "name = \"elbow\""),
        &["test.toml:12:8", "two references"],
    );
    assert_error(
        &text.replace("duration = 2.0", "duration = 0.0"),
        &[
            "quintic.duration",
            "0 is out of range: allowed 0.001 to 1e6 s",
        ],
    );
}

#[test]
fn planar_form_is_refused_for_the_puma_with_a_hint() {
    let robot = common::robot("puma560.urdf");
    let text = r#"
[controller]
law = "anlct"
kp_matrix = [[1.0,0,0,0,0,0],[0,1.0,0,0,0,0],[0,0,1.0,0,0,0],[0,0,0,1.0,0,0],[0,0,0,0,1.0,0],[0,0,0,0,0,1.0]]
kd_matrix = [[1.0,0,0,0,0,0],[0,1.0,0,0,0,0],[0,0,1.0,0,0,0],[0,0,0,1.0,0,0],[0,0,0,0,1.0,0],[0,0,0,0,0,1.0]]
adaptation = { form = "planar" }
[reference]
kind = "paper-fig4"
paper_link0 = "elbow"
paper_link1 = "shoulder"
"#;
    let src = Source {
        path: Path::new("puma.toml"),
        text,
    };
    let cfg: ControlConfig = src.parse().unwrap();
    let err = cfg
        .controller
        .build(&src, &robot, &Laws::builtin(), None)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("not a planar revolute chain") && err.contains("regressor"),
        "{err}"
    );
    let auto = text.replace("form = \"planar\"", "form = \"auto\"");
    let src = Source {
        path: Path::new("puma.toml"),
        text: &auto,
    };
    let cfg: ControlConfig = src.parse().unwrap();
    assert_eq!(
        cfg.controller
            .build(&src, &robot, &Laws::builtin(), None)
            .unwrap()
            .estimate_count(),
        60
    );
}
