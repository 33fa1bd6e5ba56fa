//! The user's law through the user's binary: the same trajectory in every isolation mode,
//! `check` timing its declared operations, a sweep over its integral gain, located errors
//! for bad parameters, and a declared count that a counting scalar confirms.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use pid_gravity::{PidGravity, cycle_ops};
use xpdcs::ops::{self, Counted};

const TOPOLOGY: &str = "../../topologies/puma-tree.toml";
const CONFIG: &str = "configs/puma-pid.toml";

fn pid_gravity(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pid-gravity"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the example's binary starts")
}

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("--json prints one object")
}

/// A directory of this test's own, removed first.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pid-gravity-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn trajectories_are_bit_identical_inline_in_threads_and_in_processes() {
    let fingerprint = |isolation: &str| {
        let doc = json(&pid_gravity(&[
            "run",
            TOPOLOGY,
            "--config",
            CONFIG,
            "--duration",
            "1",
            "--isolation",
            isolation,
            "--json",
        ]));
        assert_eq!(doc["law"], "pid-gravity", "{isolation}");
        assert_eq!(doc["isolation"], isolation);
        doc["trajectory_fnv1a"].as_str().unwrap().to_string()
    };
    let inline = fingerprint("inline");
    assert_eq!(fingerprint("thread"), inline);
    assert_eq!(fingerprint("process"), inline);
}

#[test]
fn the_integral_and_the_gravity_model_beat_pd_and_fit_where_nlct_does_not() {
    let run = |law: &str| {
        json(&pid_gravity(&[
            "run",
            TOPOLOGY,
            "--config",
            CONFIG,
            "--law",
            law,
            "--duration",
            "4",
            "--json",
        ]))
    };
    let rms = |doc: &serde_json::Value, joint: usize| doc["joints"][joint]["rms"].as_f64().unwrap();
    let (pid, pd) = (run("pid-gravity"), run("pd"));
    // The shoulder carries the arm: PD leaves a gravity error that PID with the model removes.
    assert!(
        rms(&pid, 1) * 10.0 < rms(&pd, 1),
        "shoulder RMS: pid-gravity {} against pd {}",
        rms(&pid, 1),
        rms(&pd, 1)
    );
    assert_eq!(pid["achieved_rate_hz"], 800.0);
    let nlct = run("nlct");
    assert!(nlct["achieved_rate_hz"].as_f64().unwrap() < 800.0);
}

#[test]
fn check_times_the_declared_operations() {
    let doc = json(&pid_gravity(&[
        "check", TOPOLOGY, "--config", CONFIG, "--json",
    ]));
    assert_eq!(doc["law"], "pid-gravity");
    assert_eq!(doc["control_flops"], cycle_ops(6));
    // Without an experiment the law has no ki to read: the error says so, and how to fix it.
    let out = pid_gravity(&["check", TOPOLOGY, "--law", "pid-gravity"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("controller.params.ki") && err.contains("--config"),
        "{err}"
    );
}

#[test]
fn a_sweep_over_the_integral_gain_writes_its_table_and_figures() {
    let out = scratch("sweep");
    let status = pid_gravity(&[
        "sweep",
        CONFIG,
        "--duration",
        "0.5",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 5, "{csv}");
    assert!(
        rows.iter()
            .all(|r| r.split(',').nth(1) == Some("pid-gravity")),
        "{csv}"
    );
    for variant in ["ki x0", "ki x0.5", "ki x2", "no gravity model"] {
        assert!(csv.contains(variant), "{variant}: {csv}");
    }
    assert!(out.join("results.md").is_file());
    let figures = std::fs::read_dir(&out)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "svg")
        })
        .count();
    assert!(figures > 0, "no SVG in {}", out.display());
    std::fs::remove_dir_all(&out).unwrap();
}

/// The shipped config with `from` replaced by `to`, written where its robot path still holds.
fn broken_config(name: &str, from: &str, to: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    let text = std::fs::read_to_string(dir.join("puma-pid.toml")).unwrap();
    assert!(text.contains(from), "{from}");
    let path = dir.join(format!(".{name}-{}.toml", std::process::id()));
    std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
    path
}

#[test]
fn bad_parameters_are_located_errors_that_exit_2() {
    let cases = [
        (
            "negative",
            "integral_limit = 0.05",
            "integral_limit = -1.0",
            "controller.params.integral_limit: -1 is out of range: allowed 1e-9 to 1000 rad s",
        ),
        (
            "typo",
            "gravity = 1.0",
            "gravty = 1.0",
            "controller.params.gravty: unknown parameter",
        ),
        (
            "joint",
            "flange = 0.08 }",
            "flange = 0.08, tool = 1.0 }",
            "controller.params.ki.tool: robot 'puma560' has no joint 'tool'",
        ),
        (
            "string",
            "gravity = 1.0",
            "gravity = \"on\"",
            "controller.params.gravity: must be a number, found string",
        ),
    ];
    for (name, from, to, wanted) in cases {
        let path = broken_config(name, from, to);
        let out = pid_gravity(&["run", TOPOLOGY, "--config", path.to_str().unwrap()]);
        std::fs::remove_file(&path).unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{name}: {err}");
        let located = format!("{}:", path.display());
        assert!(
            err.contains(&located) && err.contains(wanted),
            "{name}: {err}"
        );
        // file:line:col
        let position = err.split(&located).nth(1).unwrap();
        assert!(
            position
                .split(':')
                .take(2)
                .all(|n| n.parse::<usize>().is_ok()),
            "{name}: {err}"
        );
        assert!(err.contains("hint:"), "{name}: {err}");
    }
}

#[test]
fn a_fixture_with_a_negative_integral_gain_is_refused_where_it_is_written() {
    let out = pid_gravity(&[
        "run",
        TOPOLOGY,
        "--config",
        "tests/fixtures/negative-ki.toml",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("tests/fixtures/negative-ki.toml:15:6: controller.params.ki.waist: -7050 is out of range: allowed 0 to 1e6 N m/(rad s)"),
        "{err}"
    );
    assert!(err.contains("hint: 0 turns the integral off"), "{err}");
}

#[test]
fn the_declared_count_is_what_a_counting_scalar_counts() {
    let law = pid_gravity_for_config();
    let mut counted: PidGravity<Counted> = law.to_scalar();
    let v = |x: f64| vec![Counted(x); 6];
    let mut tau = v(0.0);
    // Both sides of the anti-windup limit: the count must not depend on the branch.
    for e in [0.01, 10.0, -10.0] {
        let n = ops::count(|| {
            counted.cycle(
                &v(0.3 + e),
                &v(0.1),
                &v(0.3),
                &v(0.0),
                Counted(1.25e-3),
                &mut tau,
            )
        });
        assert_eq!(n, cycle_ops(6), "error {e}");
    }
}

/// The law as the shipped config builds it.
fn pid_gravity_for_config() -> PidGravity {
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join(CONFIG);
    xpdcs::with_law_setup(&config, PidGravity::from_config)
        .and_then(|law| law)
        .unwrap_or_else(|e| panic!("{e}"))
}
