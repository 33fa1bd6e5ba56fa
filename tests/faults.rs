//! Faults in virtual time and the actuators' safety monitor, through the binary: seeded
//! faults give the same run in every isolation mode and another seed another run; a link
//! outage longer than the watchdog brakes the joints and they recover; a crashed
//! controller ends in a braked, resting arm.

mod common;

use std::path::{Path, PathBuf};

use common::{stderr, xpdcs};

/// A config file of one test, removed when the test is done with it (or panics).
struct TempConfig(PathBuf);

impl std::ops::Deref for TempConfig {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempConfig {
    fn drop(&mut self) {
        std::fs::remove_file(&self.0).ok();
    }
}

/// Figure 5 at omega = 8 under NLCT, with `extra` TOML (faults, safety) appended.
fn config(name: &str, extra: &str) -> TempConfig {
    let path =
        std::env::temp_dir().join(format!("xpdcs-faults-{}-{name}.toml", std::process::id()));
    let text = format!(
        r#"robot = "{}/configs/robots/gmf_a500.urdf"
duration_s = 2.0
[controller]
law = "nlct"
gains.shoulder = {{ kp = 2500.0, kd = 200.0 }}
gains.elbow = {{ kp = 500.0, kd = 30.0 }}
model = {{ mass_scale = 1.0 }}
[reference]
kind = "paper-fig5"
omega = 8.0
paper_link0 = "elbow"
paper_link1 = "shoulder"
{extra}
"#,
        env!("CARGO_MANIFEST_DIR")
    );
    std::fs::write(&path, text).unwrap();
    TempConfig(path)
}

fn run(config: &Path, extra: &[&str]) -> serde_json::Value {
    run_on("topologies/star.toml", config, extra)
}

fn run_on(topology: &str, config: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "run",
        topology,
        "--config",
        config.to_str().unwrap(),
        "--json",
    ];
    args.extend(extra);
    let out = xpdcs(&args);
    assert!(out.status.success(), "{}", stderr(&out));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Every kind of fault at once, with one seed for the random ones.
fn schedule(seed: u64) -> String {
    format!(
        r#"
[safety]
watchdog_periods = 4
[[fault]]
kind = "link-loss"
link = "act0->ctrl"
probability = 0.1
seed = {seed}
[[fault]]
kind = "link-corrupt"
link = "ctrl->act1"
probability = 0.02
seed = {seed}
[[fault]]
kind = "link-delay"
link = "ctrl->act0"
from_s = 0.5
until_s = 0.7
delay_s = 0.0002
[[fault]]
kind = "link-down"
link = "act1->ctrl"
from_s = 0.9
until_s = 0.95
[[fault]]
kind = "sensor-noise"
joint = "elbow"
noise_rad = 0.001
seed = {seed}
[[fault]]
kind = "sensor-stuck"
joint = "shoulder"
from_s = 1.2
until_s = 1.25
[[fault]]
kind = "node-stall"
node = "act1"
from_s = 1.5
until_s = 1.52
"#
    )
}

#[test]
fn equal_seeds_give_equal_runs_in_every_mode_and_other_seeds_differ() {
    let seven = config("seed7", &schedule(7));
    let modes: Vec<serde_json::Value> = ["inline", "thread", "process"]
        .iter()
        .map(|m| run(&seven, &["--isolation", m]))
        .collect();
    for m in &modes[1..] {
        assert_eq!(m["trajectory_fnv1a"], modes[0]["trajectory_fnv1a"]);
        assert_eq!(m["faults"], modes[0]["faults"]);
        assert_eq!(m["safety"], modes[0]["safety"]);
    }
    let faults = modes[0]["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 7);
    for f in faults {
        assert!(
            f["affected"].as_u64().unwrap() > 0,
            "every fault struck: {f}"
        );
    }
    let eight = run(&config("seed8", &schedule(8)), &[]);
    assert_ne!(eight["trajectory_fnv1a"], modes[0]["trajectory_fnv1a"]);
    assert_ne!(
        eight["faults"][0]["affected"],
        modes[0]["faults"][0]["affected"]
    );
    // Without faults the run is another one again.
    let clean = run(&config("clean", ""), &[]);
    assert_ne!(clean["trajectory_fnv1a"], modes[0]["trajectory_fnv1a"]);
    assert_eq!(clean["faults"], serde_json::json!([]));
}

/// The monitor's records of `joint` in a summary.
fn actions(summary: &serde_json::Value, joint: &str) -> Vec<(String, String, f64)> {
    summary["safety"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["joint"] == joint)
        .map(|r| {
            (
                r["event"].as_str().unwrap().to_string(),
                r["action"].as_str().unwrap().to_string(),
                r["time_s"].as_f64().unwrap(),
            )
        })
        .collect()
}

#[test]
fn a_link_outage_longer_than_the_watchdog_brakes_and_recovers() {
    let outage = |until: &str| {
        format!(
            "[safety]\nwatchdog_periods = 4\non_watchdog = \"brake\"\n[[fault]]\nkind = \"link-down\"\nlink = \"ctrl->act1\"\nfrom_s = 1.0\nuntil_s = {until}\n"
        )
    };
    // 100 ms down against a 5 ms watchdog.
    let long = run(&config("long", &outage("1.1")), &[]);
    assert_eq!(long["outcome"], "completed");
    let elbow = actions(&long, "elbow");
    assert_eq!(elbow.len(), 2, "{elbow:?}");
    assert_eq!(
        (elbow[0].0.as_str(), elbow[0].1.as_str()),
        ("watchdog", "brake")
    );
    assert!((1.0..1.01).contains(&elbow[0].2), "{elbow:?}");
    assert_eq!(
        (elbow[1].0.as_str(), elbow[1].1.as_str()),
        ("command-resumed", "resume")
    );
    assert!((1.1..1.11).contains(&elbow[1].2), "{elbow:?}");
    // A sync output blocked on the dead link stops the controller: the shoulder loses its
    // commands too.
    assert_eq!(actions(&long, "shoulder")[0].0, "watchdog");
    // 2 ms down is shorter than the watchdog: no action.
    let short = run(&config("short", &outage("1.002")), &[]);
    assert_eq!(short["safety"], serde_json::json!([]));
    assert_eq!(short["faults"][0]["affected"], 1);
}

#[test]
fn a_crashed_controller_ends_in_a_braked_arm_at_rest() {
    let crash = "[safety]\nwatchdog_periods = 4\n[[fault]]\nkind = \"node-crash\"\nnode = \"ctrl\"\nfrom_s = 1.0\n";
    let crash = config("crash", crash);
    // On sync channels every sampler then waits for the dead controller: the network
    // deadlocks once the watchdogs have acted, and the run ends there (exit 1).
    let out = xpdcs(&[
        "run",
        "topologies/star.toml",
        "--config",
        crash.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let deadlocked: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(deadlocked["outcome"], "deadlock");
    assert_eq!(deadlocked["safety"].as_array().unwrap().len(), 2);
    // With latest channels the samplers go on, and the braked arm is seen coming to rest.
    let star = std::fs::read_to_string("topologies/star.toml").unwrap();
    let latest =
        std::env::temp_dir().join(format!("xpdcs-faults-{}-latest.toml", std::process::id()));
    std::fs::write(
        &latest,
        star.replace("channel = \"sync\"", "channel = \"latest\""),
    )
    .unwrap();
    let log = std::env::temp_dir().join(format!("xpdcs-faults-{}-crash.mcap", std::process::id()));
    let summary = run_on(
        latest.to_str().unwrap(),
        &crash,
        &["--duration", "1.5", "--out", log.to_str().unwrap()],
    );
    std::fs::remove_file(&latest).ok();
    assert_eq!(summary["outcome"], "completed");
    for joint in ["shoulder", "elbow"] {
        let a = actions(&summary, joint);
        assert_eq!(a.len(), 1, "{a:?}");
        assert_eq!((a[0].0.as_str(), a[0].1.as_str()), ("watchdog", "brake"));
    }
    // The log alone gives the same outcome, faults and monitor actions.
    let report = xpdcs(&["report", log.to_str().unwrap(), "--json"]);
    assert!(report.status.success(), "{}", stderr(&report));
    let report: serde_json::Value = serde_json::from_slice(&report.stdout).unwrap();
    for field in ["outcome", "faults", "safety"] {
        assert_eq!(report[field], summary[field], "{field}");
    }
    let bytes = std::fs::read(&log).unwrap();
    std::fs::remove_file(&log).ok();
    let stream = mcap::MessageStream::new(&bytes).unwrap();
    let mut safety = 0;
    let mut last = None;
    for m in stream {
        let m = m.unwrap();
        match m.channel.topic.as_str() {
            "/safety" => safety += 1,
            "/joint_states" => last = Some(xpdcs_log::decode(&m).unwrap()),
            _ => {}
        }
    }
    assert_eq!(safety, 2);
    let last = last.unwrap();
    for v in last["velocity"].as_array().unwrap() {
        assert!(
            v.as_f64().unwrap().abs() < 0.01,
            "still moving at the end: {last}"
        );
    }
}

/// A topology file like the star with `replace` applied, in the temporary directory.
fn star_with(name: &str, from: &str, to: &str) -> PathBuf {
    let star = std::fs::read_to_string("topologies/star.toml").unwrap();
    assert!(star.contains(from));
    let path =
        std::env::temp_dir().join(format!("xpdcs-faults-{}-{name}.toml", std::process::id()));
    std::fs::write(&path, star.replace(from, to)).unwrap();
    path
}

fn joint_field(summary: &serde_json::Value, joint: &str, field: &str) -> f64 {
    summary["joints"]
        .as_array()
        .unwrap()
        .iter()
        .find(|j| j["name"] == joint)
        .unwrap()[field]
        .as_f64()
        .unwrap()
}

#[test]
fn the_controllers_missing_state_policies_do_what_they_say() {
    // The elbow's state link is down for 100 ms; the controller waits 1.5 periods.
    let policy = |p: &str| {
        config(
            &format!("policy-{p}"),
            &format!(
                "[safety]\nwatchdog_periods = 4\nmissing_state = \"{p}\"\nstate_timeout_periods = 1.5\n[[fault]]\nkind = \"link-down\"\nlink = \"act1->ctrl\"\nfrom_s = 1.0\nuntil_s = 1.1\n"
            ),
        )
    };
    // Waiting stops the loop: no joint gets a command, both watchdogs brake.
    let wait = run(&policy("wait"), &[]);
    assert_eq!(actions(&wait, "elbow")[0].0, "watchdog");
    assert_eq!(actions(&wait, "shoulder")[0].0, "watchdog");
    assert_eq!(joint_field(&wait, "elbow", "stale_states"), 0.0);
    // Extrapolating keeps both joints tracking through the outage: no monitor acts.
    let extrapolate = run(&policy("extrapolate"), &[]);
    assert_eq!(extrapolate["safety"], serde_json::json!([]));
    let stale = joint_field(&extrapolate, "elbow", "stale_states");
    assert!((40.0..=80.0).contains(&stale), "{stale}");
    assert_eq!(joint_field(&extrapolate, "shoulder", "stale_states"), 0.0);
    assert!(joint_field(&extrapolate, "elbow", "max_abs") < 0.07);
    let threaded = run(&policy("extrapolate"), &["--isolation", "thread"]);
    assert_eq!(
        threaded["trajectory_fnv1a"],
        extrapolate["trajectory_fnv1a"]
    );
    // The last state, frozen for 100 ms, drives the elbow off: its velocity limit stops it.
    let last = run(&policy("last"), &[]);
    assert_eq!(last["outcome"], "safe-stop");
    assert_eq!(actions(&last, "elbow")[0].0, "velocity-limit");
    // Skipping sends nothing: the watchdogs act, as when waiting, and the states are counted.
    let skip = run(&policy("skip"), &[]);
    assert_eq!(actions(&skip, "shoulder")[0].0, "watchdog");
    assert!(joint_field(&skip, "elbow", "stale_states") > 0.0);
}

#[test]
fn a_safe_stop_sends_an_e_stop_to_the_other_actuators() {
    let stuck =
        "[[fault]]\nkind = \"sensor-stuck\"\njoint = \"elbow\"\nfrom_s = 1.0\nuntil_s = 1.1\n";
    let stopped = run(&config("estop", stuck), &[]);
    assert_eq!(stopped["outcome"], "safe-stop");
    let elbow = actions(&stopped, "elbow");
    let shoulder = actions(&stopped, "shoulder");
    assert_eq!(elbow[0].0, "velocity-limit");
    assert_eq!(
        (shoulder[0].0.as_str(), shoulder[0].1.as_str()),
        ("e-stop", "safe-stop")
    );
    // Over the network: two hops through the controller on the star.
    let after = shoulder[0].2 - elbow[0].2;
    assert!((5e-6..1e-4).contains(&after), "{after}");
    let estop = stopped["channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["channel"] == "estop1_0")
        .expect("the e-stop channel that carried a message is listed");
    assert_eq!(estop["messages"], 1);
    // Without the e-stop the shoulder goes on.
    let alone = run(
        &config("no-estop", &format!("[safety]\nestop = false\n{stuck}")),
        &[],
    );
    assert_eq!(actions(&alone, "shoulder"), vec![]);
    assert_eq!(actions(&alone, "elbow")[0].0, "velocity-limit");
}

#[test]
fn a_checksum_turns_corrupted_commands_into_lost_ones() {
    let corrupt = "[safety]\nwatchdog_periods = 4\n[[fault]]\nkind = \"link-corrupt\"\nlink = \"ctrl->act0\"\nfrom_s = 1.0\nuntil_s = 1.05\nprobability = 1.0\n";
    let corrupt = config("corrupt", corrupt);
    let star = std::fs::canonicalize("topologies/star.toml").unwrap();
    let plain = run_on(star.to_str().unwrap(), &corrupt, &[]);
    let crc = star_with(
        "crc",
        "channel = \"sync\"",
        "channel = \"sync\"\nchecksum = true",
    );
    let checked = run_on(crc.to_str().unwrap(), &corrupt, &[]);
    std::fs::remove_file(&crc).ok();
    // Every shoulder command of those 50 ms is corrupted: used as they come without a
    // checksum, dropped with one, so the shoulder's watchdog brakes.
    assert_eq!(plain["faults"][0]["affected"], 40);
    assert_eq!(actions(&plain, "shoulder"), vec![]);
    let shoulder = actions(&checked, "shoulder");
    assert_eq!(shoulder[0].0, "watchdog", "{shoulder:?}");
    let applied = |s: &serde_json::Value| s["commands_applied"].as_u64().unwrap();
    assert_eq!(applied(&plain) - applied(&checked), 40);
}
