//! Process isolation through the binary: the same fingerprint as inline and thread runs,
//! and a killed transputer ends the run with an error that names it.

mod common;

use common::{partial_log, read_log, stderr, wait_for_size, xpdcs};

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A run's fingerprint, and the packets measured on each link direction.
fn fingerprint(isolation: &str) -> (String, Vec<(String, u64)>) {
    let out = xpdcs(&[
        "run",
        "topologies/chain.toml",
        "--controller",
        "anlct",
        "--duration",
        "1.5",
        "--isolation",
        isolation,
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{isolation}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(doc["isolation"], isolation);
    assert_eq!(
        doc["channels"][0]["messages"], 1200,
        "{isolation}: every state message was measured"
    );
    let links = doc["links"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| {
            (
                l["link"].as_str().unwrap().to_string(),
                l["messages"].as_u64().unwrap(),
            )
        })
        .collect();
    (doc["trajectory_fnv1a"].as_str().unwrap().to_string(), links)
}

#[test]
fn inline_thread_and_process_runs_are_bit_identical() {
    let inline = fingerprint("inline");
    // The chain: act0 relays act1's state and torque, so its links carry two packets a cycle.
    let expected: Vec<(String, u64)> = [
        ("ctrl->act0", 2400),
        ("act0->ctrl", 2400),
        ("act0->act1", 1200),
        ("act1->act0", 1200),
    ]
    .iter()
    .map(|(l, n)| (l.to_string(), *n))
    .collect();
    assert_eq!(inline.1, expected, "every hop measured on every link");
    assert_eq!(inline, fingerprint("inline"), "two inline runs differ");
    assert_eq!(inline, fingerprint("thread"), "thread differs from inline");
    assert_eq!(
        inline,
        fingerprint("process"),
        "process differs from inline"
    );
}

/// What must be equal across isolation modes: the trajectory, every command's emulated
/// application (in the log's /joint_states, per cycle), the deadlock and the emulated latencies.
fn emulated(topology: &str, isolation: &str, duration: &str) -> serde_json::Value {
    let out = xpdcs(&[
        "run",
        topology,
        "--controller",
        "anlct",
        "--duration",
        duration,
        "--isolation",
        isolation,
        "--json",
    ]);
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|_| panic!("{topology} {isolation}: {}", common::stderr(&out)));
    let deadlocked = !doc["deadlock"].is_null();
    assert_eq!(
        out.status.code(),
        Some(if deadlocked { 1 } else { 0 }),
        "{topology} {isolation}"
    );
    let channels: Vec<serde_json::Value> = doc["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            serde_json::json!([
                c["channel"],
                c["messages"],
                c["overwritten"],
                c["emulated_p50_s"],
                c["emulated_p99_s"],
                c["emulated_max_s"]
            ])
        })
        .collect();
    let joints: Vec<serde_json::Value> = doc["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|j| serde_json::json!([j["rms"], j["apply_delay_p50_s"], j["apply_delay_max_s"]]))
        .collect();
    serde_json::json!({
        "fnv": doc["trajectory_fnv1a"], "deadlock": doc["deadlock"], "channels": channels,
        "joints": joints, "unused": doc["unused_samples"], "late": doc["late_commands"],
    })
}

/// Every shipped topology for the paper's two-joint arm, and one overloaded so that its
/// synchronous senders block and its cycles stretch, runs identically in every mode.
#[test]
fn every_shipped_topology_is_identical_inline_in_threads_and_in_processes() {
    let dir = std::env::temp_dir().join(format!("xpdcs-modes-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let overloaded = dir.join("star-20khz.toml");
    let star = std::fs::read_to_string("topologies/star.toml").unwrap();
    std::fs::write(
        &overloaded,
        star.replace("rate_hz = 800.0", "rate_hz = 20000.0"),
    )
    .unwrap();
    let mut files: Vec<String> = std::fs::read_dir("topologies")
        .unwrap()
        .map(|e| e.unwrap().path().display().to_string())
        // The two-joint ones: the PUMA and the planar3 star have their own (tests/robots.rs).
        .filter(|p| !p.contains("puma") && !p.contains("star3"))
        .collect();
    files.sort();
    files.push(overloaded.display().to_string());
    for file in &files {
        let duration = if file.contains("20khz") {
            "0.05"
        } else {
            "0.3"
        };
        let inline = emulated(file, "inline", duration);
        for mode in ["thread", "process"] {
            assert_eq!(
                emulated(file, mode, duration),
                inline,
                "{file}: {mode} differs from inline"
            );
        }
        if file.contains("20khz") {
            assert!(
                inline["unused"].as_u64().unwrap() > 0,
                "the overloaded star skips samples"
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The largest network a topology file may describe ([`xpdcs_topology::MAX_NODES`]
/// transputers: a controller, two actuators and a tree of routers, three below each),
/// written to a file of this test's own.
fn largest_network(test: &str) -> std::path::PathBuf {
    let n = xpdcs_topology::MAX_NODES;
    let mut text = String::from(
        "name = \"largest\"\njoints = 2\n[[node]]\nname = \"ctrl\"\nrole = \"controller\"\n\
         [[node]]\nname = \"act0\"\nrole = \"actuator\"\njoint = 0\n\
         [[node]]\nname = \"act1\"\nrole = \"actuator\"\njoint = 1\n\
         [[link]]\na = \"ctrl:0\"\nb = \"act0:0\"\n[[link]]\na = \"ctrl:1\"\nb = \"act1:0\"\n",
    );
    // Routers hang from the controller's two free ports, three below each router.
    let mut free: std::collections::VecDeque<(String, usize)> =
        [("ctrl".to_string(), 2), ("ctrl".to_string(), 3)].into();
    for r in 0..n - 3 {
        let (parent, port) = free.pop_front().unwrap();
        text.push_str(&format!(
            "[[node]]\nname = \"r{r}\"\nrole = \"router\"\n[[link]]\na = \"{parent}:{port}\"\nb = \"r{r}:0\"\n"
        ));
        free.extend((1..4).map(|p| (format!("r{r}"), p)));
    }
    let path =
        std::env::temp_dir().join(format!("xpdcs-largest-{test}-{}.toml", std::process::id()));
    std::fs::write(&path, text).unwrap();
    path
}

/// The largest allowed network checks, and runs identically inline and in threads (a
/// thread per transputer): the limit is checked up front, and iceoryx2's services are
/// sized from the plan.
#[test]
fn the_largest_allowed_network_checks_and_runs_inline_and_in_threads() {
    let path = largest_network("threads");
    let file = path.to_str().unwrap();
    let check = xpdcs(&["check", file, "--law", "anlct", "--json"]);
    assert!(check.status.success(), "{}", stderr(&check));
    let checked: serde_json::Value = serde_json::from_slice(&check.stdout).unwrap();
    assert_eq!(
        checked["nodes"].as_array().map(Vec::len),
        Some(xpdcs_topology::MAX_NODES),
        "check sees every transputer"
    );
    let inline = emulated(file, "inline", "0.05");
    assert_eq!(
        inline["channels"][0][1], 40,
        "every cycle's state: {inline}"
    );
    assert_eq!(
        emulated(file, "thread", "0.05"),
        inline,
        "thread differs from inline"
    );
    std::fs::remove_file(&path).ok();
}

/// The same network with a process per transputer: 256 processes on this 2-core machine,
/// so `.ci/run` runs it (`cargo test --release --test process -- --ignored`).
#[test]
#[ignore = "a process per transputer of the largest network: .ci/run runs it"]
fn the_largest_allowed_network_runs_in_processes() {
    let path = largest_network("processes");
    let file = path.to_str().unwrap();
    let inline = emulated(file, "inline", "0.05");
    assert_eq!(
        emulated(file, "process", "0.05"),
        inline,
        "process differs from inline"
    );
    std::fs::remove_file(&path).ok();
}

/// The pids of `parent`'s direct children (Linux).
fn children(parent: u32) -> Vec<u32> {
    std::fs::read_to_string(format!("/proc/{parent}/task/{parent}/children"))
        .unwrap_or_default()
        .split_whitespace()
        .filter_map(|p| p.parse().ok())
        .collect()
}

/// A realtime process-isolated run of the star for `seconds`, and its three transputer
/// processes once they are running.
fn process_run(seconds: &str, extra: &[&str]) -> (std::process::Child, Vec<u32>) {
    let run = Command::new(env!("CARGO_BIN_EXE_xpdcs"))
        .args([
            "run",
            "topologies/star.toml",
            "--isolation",
            "process",
            "--pacing",
            "realtime",
            "--duration",
            seconds,
        ])
        .args(extra)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let by = Instant::now() + Duration::from_secs(10);
    let kids = loop {
        let kids = children(run.id());
        if kids.len() == 3 || Instant::now() > by {
            break kids;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(
        kids.len(),
        3,
        "the launcher started one process per transputer"
    );
    (run, kids)
}

/// The `--node` name of transputer process `pid`.
fn node_name(pid: u32) -> String {
    let cmdline = std::fs::read_to_string(format!("/proc/{pid}/cmdline"))
        .unwrap()
        .replace('\0', " ");
    cmdline
        .split("--node ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .unwrap()
        .to_string()
}

fn signal(signal: &str, pid: u32) {
    assert!(
        Command::new("kill")
            .args([signal, &pid.to_string()])
            .status()
            .unwrap()
            .success()
    );
}

#[test]
fn killing_a_transputer_ends_the_run_with_a_clear_error() {
    let log = std::env::temp_dir().join(format!("xpdcs-killed-{}.mcap", std::process::id()));
    let (run, kids) = process_run("30", &["--out", log.to_str().unwrap()]);
    // Let them run, then kill one.
    wait_for_size(
        &partial_log(&log, run.id()),
        100_000,
        Duration::from_secs(20),
    );
    let victim = kids[1];
    let name = node_name(victim);
    signal("-9", victim);
    let started = Instant::now();
    let launcher = run.id();
    let out = run.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        started.elapsed() < Duration::from_secs(10),
        "the launcher noticed within seconds"
    );
    assert_eq!(out.status.code(), Some(1), "a failed run exits 1: {err}");
    assert!(
        err.contains(&format!("transputer '{name}'")) && err.contains("exited"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    // Runs name their shared memory with a prefix that starts with the launcher's pid.
    let prefix = format!("x{launcher}_");
    assert!(
        shared_memory(&prefix).is_empty(),
        "the killed run left shared memory behind: {:?}",
        shared_memory(&prefix)
    );
    // The log of the failed run is finished and holds the cycles run before the kill.
    let counts = read_log(&log);
    std::fs::remove_file(&log).ok();
    let cycles = counts["/joint_states"];
    assert!(
        (100..24000).contains(&cycles),
        "{cycles} cycles logged before the kill"
    );
}

/// The files under /dev/shm whose names start with `prefix`.
fn shared_memory(prefix: &str) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .filter(|n| n.starts_with(prefix))
        .collect()
}

#[test]
fn a_stopped_transputer_is_named_within_seconds() {
    let (run, kids) = process_run("30", &[]);
    std::thread::sleep(Duration::from_millis(500));
    let victim = kids[2];
    let name = node_name(victim);
    signal("-STOP", victim);
    let started = Instant::now();
    let out = run.wait_with_output().unwrap();
    let noticed = started.elapsed();
    // Whatever the assertions say, leave no stopped process behind (the launcher has
    // killed it already, if all went well).
    let _ = Command::new("kill")
        .args(["-CONT", &victim.to_string()])
        .stderr(Stdio::null())
        .status();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        noticed < Duration::from_secs(5),
        "named after {noticed:?}: {err}"
    );
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!("transputer '{name}'")) && err.contains("stopped responding"),
        "{err}"
    );
}

#[test]
fn the_transputers_die_with_a_killed_launcher() {
    let (run, kids) = process_run("30", &[]);
    std::thread::sleep(Duration::from_millis(500));
    let launcher = run.id();
    signal("-9", launcher);
    let mut run = run;
    run.wait().unwrap();
    std::thread::sleep(Duration::from_secs(3));
    let alive: Vec<u32> = kids
        .iter()
        .copied()
        .filter(|k| std::path::Path::new(&format!("/proc/{k}")).exists())
        .collect();
    assert!(
        alive.is_empty(),
        "transputers alive 3 s after the launcher died: {alive:?}"
    );
    // The next run removes what the killed one left.
    let prefix = format!("x{launcher}_");
    let out = xpdcs(&["run", "topologies/star.toml", "--duration", "0.01"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        shared_memory(&prefix).is_empty(),
        "left after the next run: {:?}",
        shared_memory(&prefix)
    );
    let root = xpdcs_runtime::Isolation::runs_dir();
    let roots: Vec<_> = std::fs::read_dir(&root)
        .map(|d| {
            d.filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
                .filter(|n| n.starts_with(&prefix))
                .collect()
        })
        .unwrap_or_default();
    assert!(
        roots.is_empty(),
        "run roots left after the next run: {roots:?}"
    );
}
