//! The log is finished however the run ends: normally, or unwinding from a panic.

use std::collections::BTreeMap;
use std::path::Path;

use xpdcs_log::{Encoding, LogHeader, Logger, MessageRecord, schema};

fn header() -> LogHeader {
    LogHeader {
        joint_names: vec!["shoulder".into(), "elbow".into()],
        metadata: BTreeMap::from([("robot".to_string(), "test".to_string())]),
        attachments: vec![("note.txt".into(), "text/plain".into(), b"hello".to_vec())],
        robot_description: "<robot name=\"test\"/>".into(),
        kinematics: None,
        estimates: Some((3, "three numbers".into())),
        channels: vec![("state0".into(), vec!["act0->ctrl".into()])],
        rate_hz: 800.0,
        // Every topic, /net/messages too.
        selection: xpdcs_log::selection::Selection::everything(),
        encoding: Default::default(),
        live: None,
    }
}

fn cycles(path: &Path) -> usize {
    let bytes = std::fs::read(path).unwrap();
    assert!(
        mcap::Summary::read(&bytes).unwrap().is_some(),
        "the file is finished"
    );
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .filter(|m| m.as_ref().unwrap().channel.topic == "/joint_states")
        .count()
}

#[test]
fn a_normal_end_counts_every_message_and_records_are_recycled() {
    let path = std::env::temp_dir().join(format!("xpdcs-log-normal-{}.mcap", std::process::id()));
    let logger = Logger::create(&path, header()).unwrap();
    // More records than the pool holds: they come back to be filled again.
    for k in 0..10_000 {
        logger
            .tick(|r| {
                r.cycle = k;
                r.t_ns = k * 1_250_000;
            })
            .unwrap();
        logger
            .message(&MessageRecord {
                seq: k,
                hops: 1,
                ..MessageRecord::default()
            })
            .unwrap();
        logger
            .estimates(k * 1_250_000, k, &[1.0, 2.0, 3.0])
            .unwrap();
    }
    let counts = logger.finish().unwrap();
    assert_eq!(counts["/joint_states"], 10_000);
    assert_eq!(counts["/net/messages"], 10_000);
    assert_eq!(counts["/anlct/params"], 10_000);
    assert_eq!(cycles(&path), 10_000);
    std::fs::remove_file(&path).ok();
}

#[test]
fn a_panic_still_finishes_the_file() {
    let path = std::env::temp_dir().join(format!("xpdcs-log-panic-{}.mcap", std::process::id()));
    let p = path.clone();
    let result = std::panic::catch_unwind(move || {
        let logger = Logger::create(&p, header()).unwrap();
        for k in 0..1000 {
            logger
                .tick(|r| {
                    r.cycle = k;
                    r.t_ns = k * 1_250_000;
                })
                .unwrap();
        }
        panic!("the run failed mid-way");
    });
    assert!(result.is_err());
    assert_eq!(
        cycles(&path),
        1000,
        "every cycle handed over before the panic is in the file"
    );
    std::fs::remove_file(&path).ok();
}

/// Every message of a log, decoded, by topic in file order.
fn decoded(path: &Path) -> Vec<(String, serde_json::Value)> {
    let bytes = std::fs::read(path).unwrap();
    mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            (m.channel.topic.clone(), xpdcs_log::decode(&m).unwrap())
        })
        .collect()
}

#[test]
fn both_encodings_carry_the_same_values() {
    let mut logs = Vec::new();
    for encoding in [Encoding::Protobuf, Encoding::Json] {
        let path = std::env::temp_dir().join(format!(
            "xpdcs-log-{}-{}.mcap",
            encoding.as_str(),
            std::process::id()
        ));
        let logger = Logger::create(
            &path,
            LogHeader {
                encoding,
                ..header()
            },
        )
        .unwrap();
        for k in 0..100u64 {
            logger
                .tick(|r| {
                    r.cycle = k;
                    r.t_ns = k * 1_250_000;
                    r.true_position = vec![0.1 * k as f64, -1e-7];
                    r.reference_position = vec![0.1 * k as f64 + 1e-3, 0.0];
                    r.command_cycle = vec![k.saturating_sub(1), xpdcs_log::NONE];
                    r.command_delay_ns = vec![38_300, xpdcs_log::NONE];
                    r.jitter_ns = 12;
                })
                .unwrap();
            logger
                .message(&MessageRecord {
                    seq: k,
                    cycle: k,
                    sent_ns: k * 1_250_000,
                    delivered_ns: k * 1_250_000 + 6_700,
                    hops: 1,
                    ..MessageRecord::default()
                })
                .unwrap();
            logger
                .estimates(k * 1_250_000, k, &[1.0, 2.0, 3.0])
                .unwrap();
        }
        let latency = serde_json::json!({
            "channel": "state0", "messages": 100, "overwritten": 0, "predicted_s": 6.7e-6,
            "emulated_p50_s": 6.7e-6, "emulated_p99_s": 6.7e-6, "emulated_max_s": 6.7e-6,
            "host_p50_s": 1e-6, "host_p99_s": 2e-6, "host_max_s": 3e-6,
        });
        logger.summary(schema::LATENCY.0, &latency).unwrap();
        let safety = serde_json::json!({
            "time_s": 0.05, "node": "act0", "joint": "shoulder", "event": "watchdog",
            "action": "brake", "value": 0.005,
        });
        logger.event(schema::SAFETY.0, 50_000_000, &safety).unwrap();
        // A field the message type lacks is refused, not dropped.
        let mut wrong = latency.clone();
        wrong["latency_us"] = serde_json::json!(6.7);
        logger.summary(schema::LATENCY.0, &wrong).unwrap();
        let error = logger.finish().unwrap_err();
        assert!(
            matches!(&error, xpdcs_log::LogError::Record(m) if m.contains("latency_us")),
            "{error}"
        );
        logs.push(decoded(&path));
        std::fs::remove_file(&path).ok();
    }
    let (protobuf, json) = (&logs[0], &logs[1]);
    assert_eq!(protobuf.len(), json.len());
    assert_eq!(protobuf, json, "one shape whichever the encoding");
    let control = &protobuf
        .iter()
        .find(|(t, _)| t == "/joint_states")
        .unwrap()
        .1;
    assert_eq!(control["error"], serde_json::json!([-1e-3, -1e-7]));
    assert_eq!(control["command_cycle"], serde_json::json!([0, -1]));
    assert_eq!(control["apply_delay_s"], serde_json::json!([3.83e-5, null]));
    assert_eq!(control["release_jitter_s"], 12.0 * 1e-9);
    let safety = &protobuf.iter().find(|(t, _)| t == "/safety").unwrap().1;
    assert_eq!(safety["timestamp"], 0.05);
    assert_eq!(safety["action"], "brake");
}
