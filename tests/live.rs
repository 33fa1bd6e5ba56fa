//! `run --live`: a viewer that subscribes and then reads nothing costs the run nothing (same
//! trajectory, the run ends), and bad addresses are refused before the run. CI's
//! `.ci/live_view.py` checks the protocol with an independent client.

mod common;

use std::net::TcpListener;
use std::time::{Duration, Instant};

use common::{stderr, xpdcs};
use serde_json::Value;

/// A port nothing listens on now.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn fingerprint(out: &std::process::Output) -> String {
    assert!(out.status.success(), "{}", stderr(out));
    let summary: Value = serde_json::from_slice(&out.stdout).unwrap();
    summary["trajectory_fnv1a"].as_str().unwrap().to_string()
}

#[test]
fn a_viewer_that_never_reads_does_not_hold_the_run_back() {
    let dir = std::env::temp_dir();
    let (live_log, plain_log) = (
        dir.join(format!("xpdcs-live-{}.mcap", std::process::id())),
        dir.join(format!("xpdcs-live-plain-{}.mcap", std::process::id())),
    );
    let port = free_port();
    let address = format!("127.0.0.1:{port}");
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_xpdcs"))
        .args(["run", "topologies/star.toml", "--duration", "60", "--json"])
        .arg("--out")
        .arg(&live_log)
        .args(["--live", &address])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Connect as soon as the server is up, subscribe to every channel, then never read.
    let start = Instant::now();
    let (mut viewer, _) = loop {
        let mut request =
            tungstenite::client::IntoClientRequest::into_client_request(format!("ws://{address}"))
                .unwrap();
        request.headers_mut().insert(
            "sec-websocket-protocol",
            "foxglove.websocket.v1".parse().unwrap(),
        );
        match tungstenite::connect(request) {
            Ok(connection) => break connection,
            Err(_) if start.elapsed() < Duration::from_secs(20) => {
                std::thread::sleep(Duration::from_millis(5))
            }
            Err(e) => panic!("no server at {address}: {e}"),
        }
    };
    let mut channels = Vec::new();
    while channels.is_empty() {
        if let tungstenite::Message::Text(text) = viewer.read().unwrap() {
            let frame: Value = serde_json::from_str(&text).unwrap();
            if frame["op"] == "advertise" {
                channels = frame["channels"].as_array().unwrap().clone();
            }
        }
    }
    let subscriptions: Vec<Value> = channels
        .iter()
        .enumerate()
        .map(|(i, c)| serde_json::json!({ "id": i, "channelId": c["id"] }))
        .collect();
    let subscribe = serde_json::json!({ "op": "subscribe", "subscriptions": subscriptions });
    viewer
        .send(tungstenite::Message::text(subscribe.to_string()))
        .unwrap();
    let live = run.wait_with_output().unwrap();
    drop(viewer);
    let plain = xpdcs(&[
        "run",
        "topologies/star.toml",
        "--duration",
        "60",
        "--json",
        "--out",
        plain_log.to_str().unwrap(),
    ]);
    assert_eq!(fingerprint(&live), fingerprint(&plain));
    assert_eq!(
        common::read_log(&live_log),
        common::read_log(&plain_log),
        "the file has every message, however the viewer fares"
    );
    std::fs::remove_file(&live_log).ok();
    std::fs::remove_file(&plain_log).ok();
}

#[test]
fn live_addresses_are_checked_before_the_run() {
    let log = std::env::temp_dir().join(format!("xpdcs-live-bad-{}.mcap", std::process::id()));
    let out = log.to_str().unwrap();
    let busy = TcpListener::bind("127.0.0.1:0").unwrap();
    let taken = format!("127.0.0.1:{}", busy.local_addr().unwrap().port());
    for (args, expected) in [
        (vec!["--live", "8765"], "HOST:PORT"),
        (vec!["--live", "127.0.0.1:0"], "1-65535"),
        (vec!["--live", &taken], "choose a free HOST:PORT"),
    ] {
        let mut all = vec![
            "run",
            "topologies/star.toml",
            "--duration",
            "1",
            "--out",
            out,
        ];
        all.extend(args);
        let run = xpdcs(&all);
        assert_eq!(run.status.code(), Some(2), "{all:?}: {}", stderr(&run));
        assert!(stderr(&run).contains(expected), "{all:?}: {}", stderr(&run));
        assert!(!log.exists(), "{all:?}: no log for a refused run");
    }
    // The live view serves a log's channels: it needs --out.
    let run = xpdcs(&["run", "topologies/star.toml", "--duration", "1", "--live"]);
    assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
    assert!(stderr(&run).contains("--out"), "{}", stderr(&run));
}
