//! `xpdcs run --out`: the MCAP log reads back whole, with the counts the run reported.

mod common;

use common::{read_log, xpdcs};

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
    ] {
        assert_eq!(
            counts.get(topic),
            Some(&2000),
            "{topic}: one message per cycle"
        );
    }
    assert_eq!(counts.get("/robot_description"), Some(&1));
}
