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

/// Every message's latency is logged hop by hop: the hops follow its route, their modeled
/// latencies sum to the channel's, their measured ones to the message's; and each link
/// direction's count in `/net/links` is the packets that crossed it.
#[test]
fn every_message_is_logged_hop_by_hop() {
    let path = std::env::temp_dir().join(format!("xpdcs-hops-{}.mcap", std::process::id()));
    let out = xpdcs(&[
        "run",
        "topologies/chain.toml",
        "--duration",
        "1",
        "--isolation",
        "process",
        "--out",
        path.to_str().unwrap(),
        "--json",
    ]);
    assert!(out.status.success(), "{}", common::stderr(&out));
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_file(&path).ok();
    let ns = |v: &serde_json::Value| (v.as_f64().unwrap() * 1e9).round() as i64;
    let mut messages = 0;
    let mut crossings = std::collections::BTreeMap::<String, u64>::new();
    let mut links = Vec::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let v: serde_json::Value = serde_json::from_slice(&message.data).unwrap();
        match message.channel.topic.as_str() {
            "/net/messages" => {
                messages += 1;
                let channels = v.as_object().unwrap();
                assert_eq!(channels.len(), 4, "state and torque of two joints");
                for (channel, m) in channels {
                    let hops = m["hops"].as_array().unwrap();
                    let route: Vec<&str> =
                        hops.iter().map(|h| h["link"].as_str().unwrap()).collect();
                    let expected: &[&str] = match channel.as_str() {
                        "state0" => &["act0->ctrl"],
                        "state1" => &["act1->act0", "act0->ctrl"],
                        "torque0" => &["ctrl->act0"],
                        "torque1" => &["ctrl->act0", "act0->act1"],
                        other => panic!("unexpected channel {other}"),
                    };
                    assert_eq!(route, expected, "{channel}");
                    let modeled: i64 = hops.iter().map(|h| ns(&h["modeled_s"])).sum();
                    assert_eq!(modeled, ns(&m["modeled_s"]), "{channel}: modeled hops");
                    let measured: i64 = hops.iter().map(|h| ns(&h["measured_s"])).sum();
                    assert_eq!(measured, ns(&m["measured_s"]), "{channel}: measured hops");
                    assert!(measured > 0, "{channel}: a real send takes time");
                    for link in route {
                        *crossings.entry(link.to_string()).or_default() += 1;
                    }
                }
            }
            "/net/links" => links.push(v),
            _ => {}
        }
    }
    assert_eq!(messages, 800);
    assert_eq!(links.len(), 4, "four link directions carry traffic");
    for link in &links {
        let name = link["link"].as_str().unwrap();
        assert_eq!(
            link["messages"].as_u64(),
            crossings.get(name).copied(),
            "{name}: every packet that crossed it was measured"
        );
        assert!(link["modeled_max_s"].as_f64() >= link["modeled_mean_s"].as_f64());
    }
    assert_eq!(
        summary["links"].as_array().unwrap(),
        &links,
        "the run printed what it logged"
    );
}
