//! The log is finished however the run ends: normally, or unwinding from a panic.

use std::collections::BTreeMap;
use std::path::Path;

use xpdcs_log::{LogHeader, Logger, MessageRecord};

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
        selection: Default::default(),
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
    assert_eq!(counts["/tracking_error"], 10_000);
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
