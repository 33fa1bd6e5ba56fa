//! `xpdcs run --out`: the MCAP log reads back whole, with the counts the run reported.

mod common;

use common::{partial_log, read_log, spawn_realtime_star, wait_for_size, xpdcs};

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
        "--log-topics",
        "all",
        "--log-thin-hz",
        "800",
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
    for topic in ["/joint_states", "/tf", "/anlct/params"] {
        assert_eq!(
            counts.get(topic),
            Some(&2000),
            "{topic}: one message per cycle"
        );
    }
    // One record per message of the six channels; the last cycle's may still be in flight.
    let messages = counts["/net/messages"];
    assert!((6 * 1998..=6 * 2000).contains(&messages), "{messages}");
    assert_eq!(counts.get("/robot_description"), Some(&1));
    assert_eq!(counts.get("/tf_static"), Some(&1));
    assert_eq!(counts.get("/net/nodes"), Some(&4));
    assert_eq!(counts.get("/run/end"), Some(&1));
}

/// What plotting tools and the 3D panel need: every message of the project's own topics
/// carries its virtual time as `timestamp` (equal to its log time, which equals its publish
/// time); the tool flange's fixed transform is on `/tf_static` once, not on `/tf`; ANLCT's
/// layout is its channel's metadata, not a field of its 800 messages per second.
#[test]
fn timestamps_static_frames_and_the_layout_are_written_once() {
    let path = std::env::temp_dir().join(format!("xpdcs-log-stamps-{}.mcap", std::process::id()));
    let out = xpdcs(&[
        "run",
        "topologies/star.toml",
        "--law",
        "anlct",
        "--duration",
        "0.5",
        "--out",
        path.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_file(&path).ok();
    let mut stamped = 0;
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        assert_eq!(message.publish_time, message.log_time);
        let v: serde_json::Value = xpdcs_log::decode(&message).unwrap();
        let topic = message.channel.topic.as_str();
        let frames = |v: &serde_json::Value| -> Vec<String> {
            v["transforms"]
                .as_array()
                .unwrap()
                .iter()
                .map(|t| t["child_frame_id"].as_str().unwrap().to_string())
                .collect()
        };
        match topic {
            "/tf" => assert_eq!(frames(&v), ["upper_arm", "forearm"]),
            "/tf_static" => {
                assert_eq!(frames(&v), ["tool_flange"]);
                assert_eq!(message.log_time, xpdcs_log::EPOCH_NS);
            }
            "/robot_description" => assert!(v.get("timestamp").is_none()),
            _ => {
                let t = v["timestamp"]
                    .as_f64()
                    .unwrap_or_else(|| panic!("{topic}: {v}"));
                let log_s = (message.log_time - xpdcs_log::EPOCH_NS) as f64 * 1e-9;
                assert!((t - log_s).abs() < 1e-12, "{topic}: {t} vs {log_s}");
                stamped += 1;
            }
        }
        if topic == "/anlct/params" {
            assert!(v.get("layout").is_none());
            let layout = &message.channel.metadata["layout"];
            assert!(!layout.is_empty());
        }
    }
    // /joint_states at every sample; /tf at 100 Hz and /anlct/params at 10 Hz by default;
    // the messages only on request.
    assert!(stamped > 400 + 400 / 80, "{stamped}");
    let counts: std::collections::BTreeMap<_, u64> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .fold(Default::default(), |mut c, m| {
            *c.entry(m.unwrap().channel.topic.clone()).or_default() += 1;
            c
        });
    assert_eq!(counts["/joint_states"], 400, "{counts:?}");
    assert_eq!(counts["/tf"], 400 / 8, "{counts:?}");
    assert_eq!(counts["/anlct/params"], 400 / 80, "{counts:?}");
    assert!(!counts.contains_key("/net/messages"), "{counts:?}");
}

/// SIGINT and SIGTERM end a run with an error and a finished, readable log.
#[test]
fn signals_leave_a_finished_log() {
    for signal in ["INT", "TERM"] {
        let log =
            std::env::temp_dir().join(format!("xpdcs-sig{signal}-{}.mcap", std::process::id()));
        let run = spawn_realtime_star(&log);
        // The log grows under a temporary name beside it, and takes its name when finished.
        let partial = partial_log(&log, run.id());
        wait_for_size(&partial, 100_000, std::time::Duration::from_secs(20));
        assert!(!log.exists(), "the log has its name before it is finished");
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
        assert!(!partial.exists(), "the temporary log is left behind");
        let counts = read_log(&log);
        std::fs::remove_file(&log).ok();
        let cycles = counts["/joint_states"];
        assert!(
            cycles > 64 && cycles < 24000,
            "SIG{signal}: {cycles} cycles logged"
        );
    }
}

/// Every message is logged with its emulated hops: they follow its route, one after the
/// other, each lasting the link's time for the message, and the chain's messages repeat the
/// static model's timeline (it fits in its period). The wall-clock hops are logged apart.
/// Each link direction's count in `/net/links` is the messages that crossed it.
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
        "--log-topics",
        "default,/net/messages",
        "--json",
    ]);
    assert!(out.status.success(), "{}", common::stderr(&out));
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_file(&path).ok();
    let ns = |v: &serde_json::Value| (v.as_f64().unwrap() * 1e9).round() as i64;
    let predicted: std::collections::BTreeMap<String, i64> = summary["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c["channel"].as_str().unwrap().to_string(),
                ns(&c["predicted_s"]),
            )
        })
        .collect();
    let mut messages = 0;
    let mut crossings = std::collections::BTreeMap::<String, u64>::new();
    let mut links = Vec::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let v: serde_json::Value = xpdcs_log::decode(&message).unwrap();
        match message.channel.topic.as_str() {
            "/net/messages" => {
                messages += 1;
                let channel = v["channel"].as_str().unwrap();
                let hops = v["hops"].as_array().unwrap();
                let route: Vec<&str> = hops.iter().map(|h| h["link"].as_str().unwrap()).collect();
                let (expected, bytes): (&[&str], i64) = match channel {
                    "state0" => (&["act0->ctrl"], 8),
                    "state1" => (&["act1->act0", "act0->ctrl"], 8),
                    "torque0" => (&["ctrl->act0"], 4),
                    "torque1" => (&["ctrl->act0", "act0->act1"], 4),
                    other => panic!("unexpected channel {other}"),
                };
                assert_eq!(route, expected, "{channel}");
                let mut previous = ns(&v["sent_s"]);
                for h in hops {
                    let (start, end) = (ns(&h["start_s"]), ns(&h["end_s"]));
                    assert!(
                        start >= previous,
                        "{channel}: a hop before the one it follows"
                    );
                    // 13 bit times per byte at 20 Mbit/s: 650 ns.
                    assert_eq!(end - start, bytes * 650, "{channel}");
                    previous = end;
                }
                let emulated = ns(&v["delivered_s"]) - ns(&v["sent_s"]);
                assert_eq!(emulated, ns(&v["emulated_s"]), "{channel}");
                assert_eq!(
                    emulated, predicted[channel],
                    "{channel}: the static model's latency"
                );
                let host_hops: i64 = hops.iter().map(|h| ns(&h["host_s"])).sum();
                assert!(
                    host_hops > 0 && host_hops <= ns(&v["host_s"]),
                    "{channel}: wall-clock hops {host_hops} within the whole {}",
                    ns(&v["host_s"])
                );
                for link in route {
                    *crossings.entry(link.to_string()).or_default() += 1;
                }
            }
            "/net/links" => {
                // The log's record is the summary's, stamped with its virtual time.
                let mut v = v;
                assert!(v["timestamp"].is_number());
                v.as_object_mut().unwrap().remove("timestamp");
                links.push(v)
            }
            _ => {}
        }
    }
    assert!((4 * 799..=4 * 800).contains(&messages), "{messages}");
    assert_eq!(links.len(), 4, "four link directions carry traffic");
    for link in &links {
        let name = link["link"].as_str().unwrap();
        let (counted, logged) = (link["messages"].as_u64().unwrap(), crossings[name]);
        // The last cycle's messages may have crossed a link and not yet been delivered.
        assert!(
            counted >= logged && counted - logged <= 2,
            "{name}: {counted} crossings, {logged} logged"
        );
        assert!(link["utilisation"].as_f64().unwrap() > 0.0);
    }
    assert_eq!(
        summary["links"].as_array().unwrap(),
        &links,
        "the run printed what it logged"
    );
}

/// `--log-topics` and `--log-every` thin the high-rate topics and nothing else; `report`
/// refuses a thinned log by name instead of summing a tenth of the samples.
#[test]
fn a_thinned_log_keeps_what_was_asked_and_every_end_record() {
    let path = std::env::temp_dir().join(format!("xpdcs-log-thin-{}.mcap", std::process::id()));
    let out = xpdcs(&[
        "run",
        "topologies/star.toml",
        "--duration",
        "2",
        "--log-topics",
        "/joint_states,/net/messages",
        "--log-every",
        "10",
        "--out",
        path.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let counts = read_log(&path);
    assert_eq!(counts["/joint_states"], 160, "every 10th of 1600 cycles");
    assert!(
        (4 * 159..=4 * 160).contains(&counts["/net/messages"]),
        "{counts:?}"
    );
    for gone in ["/tf", "/anlct/params"] {
        assert!(!counts.contains_key(gone), "{gone}: {counts:?}");
    }
    for kept in [
        "/robot_description",
        "/tf_static",
        "/net/latency",
        "/net/links",
        "/net/nodes",
        "/run/end",
    ] {
        assert!(counts.contains_key(kept), "{kept}: {counts:?}");
    }
    let report = xpdcs(&["report", path.to_str().unwrap()]);
    assert_eq!(report.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&report.stderr).contains("--log-every 10"));
    std::fs::remove_file(&path).ok();
    for bad in [
        ["--log-every", "0"],
        ["--log-topics", "/run/end"],
        ["--log-topics", "/torque"],
        ["--log-thin-hz", "0"],
        ["--log-thin-hz", "nan"],
    ] {
        let out = xpdcs(&[
            "run",
            "topologies/star.toml",
            bad[0],
            bad[1],
            "--out",
            path.to_str().unwrap(),
        ]);
        assert_eq!(out.status.code(), Some(2), "{bad:?}");
        assert!(!path.exists());
    }
}

/// Every `/joint_states` message of a log, decoded.
fn samples(path: &std::path::Path) -> Vec<serde_json::Value> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
        .filter(|m| m.channel.topic == "/joint_states")
        .map(|m| xpdcs_log::decode(&m).unwrap())
        .collect()
}

#[test]
fn a_logs_samples_and_channel_latencies_are_the_same_in_every_isolation_mode() {
    let dir = std::env::temp_dir().join(format!("xpdcs-log-modes-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut logs = Vec::new();
    for isolation in ["inline", "thread", "process"] {
        let path = dir.join(format!("{isolation}.mcap"));
        // The chain: act0 relays act1's messages, so deliveries come from two transputers.
        let out = xpdcs(&[
            "run",
            "topologies/chain.toml",
            "--duration",
            "0.5",
            "--isolation",
            isolation,
            "--out",
            path.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", common::stderr(&out));
        logs.push((isolation, samples(&path)));
    }
    std::fs::remove_dir_all(&dir).ok();
    let (_, inline) = &logs[0];
    assert_eq!(inline.len(), 400);
    // Every period after the first has a delivery on each of the four data channels.
    for s in &inline[1..] {
        let latency = s["latency_s"].as_array().unwrap();
        assert!(
            latency[..4].iter().all(|l| l.as_f64().unwrap() > 0.0),
            "{s}"
        );
    }
    for (isolation, other) in &logs[1..] {
        assert!(
            other == inline,
            "{isolation}'s samples differ from inline's"
        );
    }
}
