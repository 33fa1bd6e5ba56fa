//! `xpdcs run --out`: the MCAP log reads back whole, with the counts the run reported.

mod common;

use common::{read_log, wait_for_size, xpdcs};

#[test]
fn a_run_log_reads_back_with_every_message() {
    let dir = std::env::temp_dir().join(format!("xpdcs-log-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("star.mcap");
    let out = xpdcs(&[
        "run",
        "topologies/star-host.toml",
        "--controller",
        "anlct",
        "--duration",
        "2.5",
        "--out",
        path.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let counts = read_log(&path);
    std::fs::remove_dir_all(&dir).ok();
    // What the run says it wrote is what the file holds, channel by channel.
    let reported: std::collections::BTreeMap<String, u64> =
        serde_json::from_value(doc["log_messages"].clone()).unwrap();
    assert_eq!(counts, reported);
    for topic in [
        "/joint_states",
        "/reference",
        "/tracking_error",
        "/torque",
        "/sched/cycle",
        "/tf",
        "/net/messages",
        "/anlct/params",
    ] {
        assert_eq!(
            counts.get(topic),
            Some(&2000),
            "{topic}: one message per cycle"
        );
    }
    assert_eq!(counts.get("/robot_description"), Some(&1));
}

/// SIGINT and SIGTERM end a run with an error and a finished, readable log.
#[test]
fn signals_leave_a_finished_log() {
    for signal in ["INT", "TERM"] {
        let log =
            std::env::temp_dir().join(format!("xpdcs-sig{signal}-{}.mcap", std::process::id()));
        let run = std::process::Command::new(env!("CARGO_BIN_EXE_xpdcs"))
            .args([
                "run",
                "topologies/star.toml",
                "--pacing",
                "realtime",
                "--duration",
                "30",
                "--out",
                log.to_str().unwrap(),
            ])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        wait_for_size(&log, 100_000, std::time::Duration::from_secs(20));
        let sent = std::process::Command::new("kill")
            .args([&format!("-{signal}"), &run.id().to_string()])
            .status()
            .unwrap();
        assert!(sent.success());
        let out = run.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "SIG{signal}: {err}");
        assert!(
            err.contains("interrupted by a signal"),
            "SIG{signal}: {err}"
        );
        let counts = read_log(&log);
        std::fs::remove_file(&log).ok();
        let cycles = counts["/joint_states"];
        assert!(
            cycles > 64 && cycles < 24000,
            "SIG{signal}: {cycles} cycles logged"
        );
    }
}
