//! `xpdcs run` end to end: the default experiment prints its summary, `--json` has the
//! documented fields, bad input exits 2.

mod common;

use common::{stderr, xpdcs};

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
        "emulated (virtual time)",
        "host wall clock",
        "achieved 800.0 Hz",
        "late)",
        "cpu busy",
        "simulated seconds per wall second",
    ] {
        assert!(text.contains(needle), "missing '{needle}' in:\n{text}");
    }
    // From any directory, the default experiment is found beside the topology's checkout.
    let topology = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("topologies/star.toml");
    let elsewhere = std::process::Command::new(env!("CARGO_BIN_EXE_xpdcs"))
        .args(["run", topology.to_str().unwrap(), "--duration", "0.1"])
        .current_dir(std::env::temp_dir())
        .output()
        .unwrap();
    assert!(elsewhere.status.success(), "{}", stderr(&elsewhere));
    let said = String::from_utf8_lossy(&elsewhere.stdout);
    assert!(said.contains("pd on 'star' (2 joints), gmf_a500"), "{said}");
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
    for key in [
        "achieved_rate_hz",
        "late_commands",
        "unused_samples",
        "overruns",
        "wall_s",
        "realtime_factor",
    ] {
        assert!(doc[key].is_number(), "{key}");
    }
    assert!(doc["deadlock"].is_null());
    // Two clocks, never mixed: each channel's prediction, its emulated latency, and the
    // host's own wall-clock transport time.
    for c in doc["channels"].as_array().unwrap() {
        for key in [
            "predicted_s",
            "emulated_p50_s",
            "emulated_p99_s",
            "emulated_max_s",
            "host_p50_s",
            "host_p99_s",
            "host_max_s",
        ] {
            assert!(c[key].is_number(), "channels[].{key}");
        }
    }
    let nodes = doc["nodes"].as_array().unwrap();
    assert_eq!(nodes.len(), 3);
    for n in nodes {
        assert!(n["name"].is_string() && n["cpu_busy"].is_number() && n["blocked_s"].is_number());
    }
}

#[test]
fn the_deadlock_example_exits_1_naming_its_cycle_and_leaves_a_readable_log() {
    let log = std::env::temp_dir().join(format!("xpdcs-deadlock-{}.mcap", std::process::id()));
    let started = std::time::Instant::now();
    let out = xpdcs(&[
        "run",
        "topologies/chain-seq-deadlock.toml",
        "--json",
        "--out",
        log.to_str().unwrap(),
    ]);
    assert!(started.elapsed() < std::time::Duration::from_secs(10));
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("deadlocked at t = 0.001262 s (cycle 1)")
            && err.contains("ctrl.control waits on state0 for near.forward(far->near)"),
        "{err}"
    );
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["deadlock"]["cycle"], 1);
    assert_eq!(doc["deadlock"]["waits"].as_array().unwrap().len(), 3);
    let report = xpdcs(&["report", log.to_str().unwrap(), "--json"]);
    std::fs::remove_file(&log).ok();
    assert!(
        report.status.success(),
        "{}",
        String::from_utf8_lossy(&report.stderr)
    );
    let again: serde_json::Value = serde_json::from_slice(&report.stdout).unwrap();
    assert_eq!(again["deadlock"], doc["deadlock"]);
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
            "--duration -1: allowed 0.001 to 1e6 s",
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

/// One vocabulary: `--law` on every command (`--controller`, `--laws` as aliases), a
/// robot whose joints are not the config's said first, a topology's short name answered.
#[test]
fn the_law_is_chosen_alike_and_mistakes_get_hints() {
    let law_of = |args: &[&str]| {
        let out = xpdcs(args);
        assert!(out.status.success(), "{args:?}: {}", stderr(&out));
        let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        doc["law"].as_str().unwrap().to_string()
    };
    let run = [
        "run",
        "topologies/star.toml",
        "--duration",
        "0.01",
        "--json",
    ];
    assert_eq!(law_of(&run), "pd", "the config's law by default");
    assert_eq!(law_of(&[&run[..], &["--law", "nlct"]].concat()), "nlct");
    assert_eq!(
        law_of(&[&run[..], &["--controller", "anlct"]].concat()),
        "anlct"
    );
    let check = ["check", "topologies/star.toml", "--json"];
    assert_eq!(law_of(&check), "pd", "check times what run runs");
    assert_eq!(law_of(&[&check[..], &["--law", "anlct"]].concat()), "anlct");
    let robot = xpdcs(&[
        "run",
        "topologies/star.toml",
        "--robot",
        "configs/robots/puma560.urdf",
    ]);
    assert_eq!(robot.status.code(), Some(2));
    assert!(
        stderr(&robot).contains("has the joints waist, shoulder")
            && stderr(&robot).contains("written for elbow, shoulder"),
        "{}",
        stderr(&robot)
    );
    let short = xpdcs(&["run", "star"]);
    assert_eq!(short.status.code(), Some(2));
    assert!(stderr(&short).contains("did you mean topologies/star.toml?"));
}
