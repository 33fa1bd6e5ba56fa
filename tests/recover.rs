//! `xpdcs recover`: a run killed with SIGKILL leaves an unfinished log; recovery keeps
//! every completed chunk of it (two wall seconds each at realtime pacing), and `report` reads the result as a partial run.

mod common;

use common::{partial_log, read_log, spawn_realtime_star, stderr, wait_for_size, xpdcs};

#[test]
fn a_killed_runs_log_recovers_its_completed_chunks() {
    let dir = std::env::temp_dir().join(format!("xpdcs-recover-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("killed.mcap");
    let mut run = spawn_realtime_star(&log);
    // The file grows as chunks close: at realtime pacing the logger closes one every two
    // wall seconds (about 170 kB of this run), so past 300 kB the first has been written
    // whole.
    let partial = partial_log(&log, run.id());
    wait_for_size(&partial, 300_000, std::time::Duration::from_secs(30));
    run.kill().unwrap();
    run.wait().unwrap();
    assert!(!log.exists() && partial.exists());
    let fixed = dir.join("fixed.mcap");
    let out = xpdcs(&[
        "recover",
        partial.to_str().unwrap(),
        "-o",
        fixed.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let said = stderr(&out);
    assert!(said.contains("truncated after"), "{said}");
    // Every complete message of the broken file is kept: the count its check found.
    let complete: u64 = said
        .split("truncated after ")
        .nth(1)
        .and_then(|t| t.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap();
    // A finished file, every message JSON with its schema: the completed seconds are there.
    let counts = read_log(&fixed);
    assert_eq!(counts.values().sum::<u64>(), complete);
    assert!(counts["/joint_states"] >= 2 * 800, "{counts:?}");
    assert!(counts.contains_key("/robot_description"), "{counts:?}");
    let report = xpdcs(&["report", fixed.to_str().unwrap(), "--json"]);
    assert!(report.status.success(), "{}", stderr(&report));
    let summary: serde_json::Value = serde_json::from_slice(&report.stdout).unwrap();
    assert_eq!(summary["partial"], true);
    assert_eq!(summary["cycles"].as_u64(), Some(counts["/joint_states"]));
    let text = xpdcs(&["report", fixed.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&text.stdout).starts_with("PARTIAL"));
    // A whole log is copied as it is; the input is never the output.
    let again = dir.join("again.mcap");
    let out = xpdcs(&[
        "recover",
        fixed.to_str().unwrap(),
        "-o",
        again.to_str().unwrap(),
    ]);
    assert!(out.status.success() && stderr(&out).contains("was whole"));
    assert_eq!(read_log(&again), counts);
    let out = xpdcs(&[
        "recover",
        fixed.to_str().unwrap(),
        "-o",
        fixed.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    // Not a log at all: exit 2, nothing written.
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file").unwrap();
    let none = dir.join("none.mcap");
    let out = xpdcs(&[
        "recover",
        junk.to_str().unwrap(),
        "-o",
        none.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(!none.exists());
    std::fs::remove_dir_all(&dir).ok();
}
