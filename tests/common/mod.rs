//! Shared by the end-to-end tests: run the xpdcs binary from the repository root.
#![allow(dead_code)]

use std::process::{Command, Output};

pub fn xpdcs(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xpdcs"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the xpdcs binary runs")
}

pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// The bytes of the log of a successful run on the star for `seconds`, written to `log`.
pub fn star_log(log: &std::path::Path, seconds: &str) -> Vec<u8> {
    let run = xpdcs(&[
        "run",
        "topologies/star.toml",
        "--duration",
        seconds,
        "--out",
        log.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    std::fs::read(log).expect("the log exists")
}

/// A 30 s run on the star at realtime pacing, logging to `log`, in the background: a run
/// to interrupt while its log grows. Its stderr is piped (the caller may read it).
pub fn spawn_realtime_star(log: &std::path::Path) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_xpdcs"))
        .args([
            "run",
            "topologies/star.toml",
            "--pacing",
            "realtime",
            "--duration",
            "30",
        ])
        .arg("--out")
        .arg(log)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the xpdcs binary starts")
}

/// Read an MCAP file back: message count per topic, after checking that the file is
/// finished (has its summary), every channel has a schema and every message decodes.
pub fn read_log(path: &std::path::Path) -> std::collections::BTreeMap<String, u64> {
    let bytes = std::fs::read(path).expect("the log exists");
    let summary = mcap::Summary::read(&bytes)
        .expect("a readable summary")
        .expect("a finished file has a summary");
    assert!(!summary.channels.is_empty());
    let mut counts = std::collections::BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        let message = message.expect("a well-formed message");
        let schema = message
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        let encodings = (
            schema.encoding.as_str(),
            message.channel.message_encoding.as_str(),
        );
        assert!(
            matches!(
                encodings,
                ("protobuf", "protobuf") | ("jsonschema", "json") | ("ros2msg", "cdr")
            ),
            "{}: {encodings:?}",
            message.channel.topic
        );
        xpdcs_log::decode(&message).expect("every message decodes");
        *counts.entry(message.channel.topic.clone()).or_insert(0) += 1;
    }
    counts
}

/// Where the run with process id `pid` writes `log` until it is finished (the log takes its
/// own name only when whole).
pub fn partial_log(log: &std::path::Path, pid: u32) -> std::path::PathBuf {
    log.with_file_name(format!(
        ".{}.{pid}-0.partial",
        log.file_name().unwrap().to_str().unwrap()
    ))
}

/// Wait until `path` holds at least `bytes`. A run's log starts with a header of about
/// 14 kB (attachments, the URDF) and grows by about 260 kB per simulated second as its
/// compressed chunk streams out: proof that cycles are running, whatever the machine's load.
pub fn wait_for_size(path: &std::path::Path, bytes: u64, timeout: std::time::Duration) {
    let by = std::time::Instant::now() + timeout;
    while std::fs::metadata(path).map_or(0, |m| m.len()) < bytes {
        assert!(
            std::time::Instant::now() < by,
            "{} did not reach {bytes} bytes in {timeout:?}",
            path.display()
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}
