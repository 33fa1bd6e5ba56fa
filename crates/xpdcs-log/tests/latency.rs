//! `/joint_states.latency_s`: per logical channel, the longest latency of the messages
//! delivered in the period that each sample ends, whatever order the records come in.

use std::collections::BTreeMap;

use serde_json::Value;
use xpdcs_log::{LogHeader, Logger, MessageRecord, schema};

const PERIOD_NS: u64 = 1_250_000;
const CYCLES: u64 = 600;

fn header() -> LogHeader {
    LogHeader {
        joint_names: vec!["shoulder".into(), "elbow".into()],
        metadata: BTreeMap::new(),
        attachments: Vec::new(),
        robot_description: "<robot name=\"test\"/>".into(),
        kinematics: None,
        estimates: None,
        channels: vec![
            ("state0".into(), vec!["act0->ctrl".into()]),
            ("torque0".into(), vec!["ctrl->act0".into()]),
        ],
        rate_hz: 800.0,
        selection: Default::default(),
        encoding: Default::default(),
        live: None,
    }
}

/// The deliveries of period k (from sample k to sample k + 1): (channel, sent, delivered).
/// Channel 1 has none every fifth period and two every third; latencies change each period.
fn deliveries(k: u64) -> Vec<(u32, u64, u64)> {
    let t = k * PERIOD_NS;
    let mut out = vec![(0, t, t + 6_700 + 13 * k)];
    if !k.is_multiple_of(5) {
        out.push((1, t + 20_000, t + 24_100 + 7 * (k % 11)));
        if k.is_multiple_of(3) {
            out.push((1, t + 600_000, t + 609_000));
        }
    }
    out
}

#[test]
fn each_sample_has_the_longest_latency_of_its_periods_deliveries() {
    let path = std::env::temp_dir().join(format!("xpdcs-log-latency-{}.mcap", std::process::id()));
    let logger = Logger::create(&path, header()).unwrap();
    let send = |k: u64| {
        // Latest first: the order of arrival must not matter.
        for (seq, (channel, sent_ns, delivered_ns)) in deliveries(k).into_iter().enumerate().rev() {
            let record = MessageRecord {
                channel,
                seq: seq as u64,
                cycle: k,
                sent_ns,
                delivered_ns,
                hops: 1,
                ..MessageRecord::default()
            };
            logger.message(&record).unwrap();
        }
    };
    // As in a run whose plant runs ahead of the transputers: period k - 1's deliveries come
    // after sample k, and only then does "settled" reach sample k.
    for k in 0..CYCLES {
        logger
            .tick(|r| {
                r.cycle = k;
                r.t_ns = k * PERIOD_NS;
            })
            .unwrap();
        if k > 0 {
            send(k - 1);
        }
        logger.settled(k * PERIOD_NS).unwrap();
    }
    logger.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_file(&path).ok();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let states = summary
        .channels
        .values()
        .find(|c| c.topic == schema::JOINT_STATES.0)
        .unwrap();
    assert_eq!(
        states.metadata[schema::LATENCY_CHANNELS],
        "state0,torque0",
        "the elements of latency_s, named once"
    );
    let mut samples = 0;
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        if message.channel.topic != schema::JOINT_STATES.0 {
            continue;
        }
        let v: Value = xpdcs_log::decode(&message).unwrap();
        let k = v["cycle"].as_u64().unwrap();
        assert_eq!(k, samples, "samples in order");
        let mut longest = [None::<f64>; 2];
        if k > 0 {
            for (c, sent, delivered) in deliveries(k - 1) {
                let l = (delivered - sent) as f64 * 1e-9;
                let slot = &mut longest[c as usize];
                *slot = Some(slot.map_or(l, |m: f64| m.max(l)));
            }
        }
        let expected: Vec<Value> = longest
            .iter()
            .map(|l| l.map_or(Value::Null, Value::from))
            .collect();
        assert_eq!(v["latency_s"], Value::Array(expected), "sample {k}");
        samples += 1;
    }
    assert_eq!(samples, CYCLES);
}
