//! `xpdcs check` end to end: shipped topologies print their budget, malformed ones exit 2.

mod common;

use common::xpdcs;

use std::path::PathBuf;

#[test]
fn shipped_topologies_pass_and_print_the_budget() {
    for file in [
        "star",
        "chain",
        "ring",
        "star-host",
        "split-controller",
        "puma-tree",
    ] {
        let path = format!("topologies/{file}.toml");
        // The split controller runs only ANLCT, whose adaptation its second node computes.
        let law: &[&str] = if file == "split-controller" {
            &["--law", "anlct"]
        } else {
            &[]
        };
        let out = xpdcs(&[&["check", path.as_str()], law].concat());
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{path}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        for needle in [
            "nodes",
            "links",
            "routes and predicted latency",
            "slack of the last command to the 1250.0 us period",
        ] {
            assert!(text.contains(needle), "{path} lacks '{needle}':\n{text}");
        }
    }
}

/// `check` and `run` agree on the law without --config, and on a topology that needs one.
#[test]
fn check_times_the_law_run_would_run() {
    let out = xpdcs(&["check", "topologies/star.toml", "--json"]);
    assert!(out.status.success());
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        doc["law"], "pd",
        "configs/fig4.toml's law, as `run` without --config"
    );
    for command in ["check", "run"] {
        let out = xpdcs(&[
            command,
            "topologies/split-controller.toml",
            "--duration",
            "0.01",
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{command}: {err}");
        assert!(err.contains("use --law anlct"), "{command}: {err}");
        assert!(
            out.stdout.is_empty() && !err.contains("running"),
            "{command}: {err}"
        );
    }
}

#[test]
fn json_has_routes_and_timing() {
    let out = xpdcs(&["check", "topologies/chain.toml", "--json"]);
    assert!(out.status.success());
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["topology"], "chain");
    let routes = doc["routes"].as_array().unwrap();
    let state1 = routes.iter().find(|r| r["channel"] == "state1").unwrap();
    assert_eq!(state1["path"], serde_json::json!(["act1", "act0", "ctrl"]));
    assert!(doc["timing"]["slack_s"].as_f64().unwrap() > 0.0);
    assert_eq!(doc["timing"]["fits"], true);
    // Latency is from the sender's output to the receiver's input, in seconds.
    assert_eq!(state1["latency_s"].as_f64().unwrap(), 16.9e-6);
    assert_eq!(state1["hop_timing"].as_array().unwrap().len(), 2);
}

#[test]
fn the_deadlocking_example_is_predicted_to_deadlock() {
    let out = xpdcs(&["check", "topologies/chain-seq-deadlock.toml"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("the cycle DEADLOCKS"), "{text}");
    assert!(text.contains("state0 never delivered"), "{text}");
}

#[test]
fn a_robot_that_does_not_fit_the_topology_exits_2() {
    let out = xpdcs(&[
        "check",
        "topologies/star.toml",
        "--robot",
        "configs/robots/puma560.urdf",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("for 2 joints, the robot has 6"));
}

#[test]
fn anlct_on_the_puma_tree_misses_the_t800_deadline() {
    let out = xpdcs(&[
        "check",
        "topologies/puma-tree.toml",
        "--law",
        "anlct",
        "--json",
    ]);
    assert!(out.status.success());
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["timing"]["fits"], false, "{doc}");
    assert!(doc["timing"]["slack_s"].as_f64().unwrap() < 0.0, "{doc}");
}

#[test]
fn every_malformed_topology_exits_2_without_panicking() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/bad-topology");
    let mut count = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let out = xpdcs(&["check", path.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{}: {err}", path.display());
        assert!(
            err.starts_with("error: ") && err.contains("hint:") && !err.contains("panicked"),
            "{err}"
        );
        count += 1;
    }
    assert!(
        count >= 12,
        "at least 12 malformed topologies, found {count}"
    );
}
