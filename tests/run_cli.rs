//! `xpdcs run` end to end: the default experiment prints its summary, `--json` has the
//! documented fields, bad input exits 2.

mod common;

use common::xpdcs;

#[test]
fn the_default_run_is_figure_4_on_the_star() {
    let out = xpdcs(&["run", "topologies/star.toml", "--duration", "2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    for needle in [
        "pd on 'star'",
        "shoulder",
        "elbow",
        "L2 eq. 11 as printed",
        "RMS",
        "state0",
        "late commands",
        "simulated seconds per wall second",
    ] {
        assert!(text.contains(needle), "missing '{needle}' in:\n{text}");
    }
}

#[test]
fn json_summary_has_the_documented_fields() {
    let out = xpdcs(&[
        "run",
        "topologies/chain.toml",
        "--controller",
        "nlct",
        "--duration",
        "1",
        "--isolation",
        "thread",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(doc["law"], "nlct");
    assert_eq!(doc["isolation"], "thread");
    assert_eq!(doc["cycles"], 800);
    let joints = doc["joints"].as_array().unwrap();
    assert_eq!(joints.len(), 2);
    for j in joints {
        for key in ["name", "rms", "l2_paper", "max_abs"] {
            assert!(!j[key].is_null(), "joints[].{key}");
        }
    }
    for key in ["late_commands", "overruns", "wall_s", "realtime_factor"] {
        assert!(doc[key].is_number(), "{key}");
    }
}

#[test]
fn bad_input_exits_2() {
    let cases: [(&[&str], &str); 4] = [
        (&["run", "topologies/nowhere.toml"], "cannot read the file"),
        (
            &["run", "tests/fixtures/bad-topology/unknown_node.toml"],
            "unknown node 'act9'",
        ),
        (
            &["run", "topologies/puma-tree.toml"],
            "for 6 joints, the robot has 2",
        ),
        (
            &["run", "topologies/star.toml", "--duration", "-1"],
            "--duration must be a positive number",
        ),
    ];
    for (args, needle) in cases {
        let out = xpdcs(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(needle) && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
}
