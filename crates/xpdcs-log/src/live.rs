//! `run --live`: the log's channels served over the Foxglove WebSocket protocol while the run
//! goes on.
//!
//! A small server of our own on std threads and `tungstenite`, not the `foxglove` crate's: that
//! one accepts only the subprotocol's new name, `foxglove.sdk.v1`, and refuses clients that
//! offer `foxglove.websocket.v1` (Lichtblick before its 2025-12 release, the ws-protocol
//! libraries), although Foxglove states the two are one protocol. This one accepts both.
//!
//! The logger thread hands each message it has encoded for the file to `Live::publish`,
//! which copies it into every viewer's bounded queue and drops it for a viewer whose queue is
//! full: neither the run nor the log ever waits for a viewer. Each viewer has a thread that
//! sends what it subscribed to. Once-only topics (the URDF, `/tf_static`) are kept and sent to
//! a viewer when it subscribes, so that one who connects late still sees the arm.

use std::collections::BTreeMap;
use std::fmt;
use std::io::ErrorKind;
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use serde_json::{Value, json};
use tungstenite::Message;
use tungstenite::handshake::server::{ErrorResponse, Request, Response};

use crate::LogError;

/// Where `--live` serves when given no address: Foxglove's default.
pub const DEFAULT_ADDRESS: &str = "127.0.0.1:8765";

/// The subprotocol's two names, newest first.
const SUBPROTOCOLS: [&str; 2] = ["foxglove.sdk.v1", "foxglove.websocket.v1"];

/// Messages queued per viewer before new ones are dropped for it: seconds of a 2-joint run.
const BACKLOG: usize = 16_384;

/// How long a viewer's thread waits for data before it looks at the socket and the stop flag.
const POLL: Duration = Duration::from_millis(5);
/// How long the end of a run waits for each viewer to answer its close: the viewer then
/// sees a clean close (1000, "the run ended") rather than a dropped connection.
const CLOSE_GRACE: Duration = Duration::from_secs(1);

/// `HOST:PORT` of `--live`, checked before the run starts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveAddress {
    pub host: String,
    pub port: u16,
}

/// A `--live` address that is not `HOST:PORT`; its text says what to give.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AddressError {
    /// No `:PORT`.
    NoPort(String),
    /// A port that is not 1-65535.
    BadPort {
        /// The address as given.
        given: String,
        /// Its port.
        port: String,
    },
    /// An empty host.
    NoHost(String),
}

impl fmt::Display for AddressError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AddressError::NoPort(given) => write!(f, "--live '{given}' has no port"),
            AddressError::BadPort { given, port } => {
                write!(f, "--live '{given}': port '{port}' is not 1-65535")
            }
            AddressError::NoHost(given) => write!(f, "--live '{given}' has no host"),
        }?;
        f.write_str(": give HOST:PORT, e.g. 127.0.0.1:8765 (port 1-65535)")
    }
}

impl std::error::Error for AddressError {}

impl LiveAddress {
    /// Parse `HOST:PORT`, an IPv6 host in brackets (`[::1]:8765`).
    pub fn parse(text: &str) -> Result<LiveAddress, AddressError> {
        let (host, port) = text
            .rsplit_once(':')
            .ok_or_else(|| AddressError::NoPort(text.to_string()))?;
        let port: u16 =
            port.parse()
                .ok()
                .filter(|&p| p > 0)
                .ok_or_else(|| AddressError::BadPort {
                    given: text.to_string(),
                    port: port.to_string(),
                })?;
        // An IPv6 host is written in brackets, [::1]:8765.
        let host = host
            .strip_prefix('[')
            .and_then(|h| h.strip_suffix(']'))
            .unwrap_or(host);
        if host.is_empty() {
            return Err(AddressError::NoHost(text.to_string()));
        }
        Ok(LiveAddress {
            host: host.to_string(),
            port,
        })
    }
}

impl std::fmt::Display for LiveAddress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.host.contains(':') {
            true => write!(f, "[{}]:{}", self.host, self.port),
            false => write!(f, "{}:{}", self.host, self.port),
        }
    }
}

/// A message for the viewers: its channel, log time (ns since the Unix epoch) and bytes.
type Frame = (u32, u64, Arc<[u8]>);

/// What every viewer thread shares with the server.
struct Shared {
    /// The `advertise` of every channel, as sent.
    advertise: String,
    /// The last message of each once-only channel, for a viewer who subscribes later.
    latched: Mutex<BTreeMap<u32, Frame>>,
    stop: AtomicBool,
}

/// The running server.
pub(crate) struct Live {
    channels: Vec<Value>,
    /// Channel ids whose last message is kept.
    latched_ids: Vec<u32>,
    listener: Option<TcpListener>,
    shared: Option<Arc<Shared>>,
    viewers: Arc<Mutex<Vec<Viewer>>>,
    threads: Vec<JoinHandle<()>>,
}

/// A connected viewer, as the publisher sees it: its queue, and its socket, to shut down
/// at the end of the run (which frees its thread even from a write the viewer never reads).
struct Viewer {
    queue: SyncSender<Frame>,
    socket: TcpStream,
}

impl Live {
    /// Bind the address (an address in use is found before the run starts); the server
    /// accepts viewers once [`Live::serve`] has the channels.
    pub(crate) fn bind(address: &LiveAddress) -> Result<Live, LogError> {
        let listener = TcpListener::bind((address.host.as_str(), address.port)).map_err(|e| {
            LogError::Live(format!(
                "--live {address}: cannot serve there ({e}); choose a free HOST:PORT"
            ))
        })?;
        Ok(Live {
            channels: Vec::new(),
            latched_ids: Vec::new(),
            listener: Some(listener),
            shared: None,
            viewers: Arc::default(),
            threads: Vec::new(),
        })
    }

    /// Advertise a channel; returns its id for [`Live::publish`]. `latched`: written once,
    /// kept for late viewers.
    pub(crate) fn add_channel(
        &mut self,
        topic: &str,
        message_encoding: &str,
        schema: (&str, &str, &[u8]),
        latched: bool,
    ) -> usize {
        let (name, encoding, data) = schema;
        let id = self.channels.len() as u32 + 1;
        // Text schemas as they are; binary ones (protobuf descriptors) in base64.
        let text = match encoding {
            "protobuf" => base64(data),
            _ => String::from_utf8_lossy(data).into_owned(),
        };
        self.channels.push(json!({
            "id": id, "topic": topic, "encoding": message_encoding,
            "schemaName": name, "schema": text, "schemaEncoding": encoding,
        }));
        if latched {
            self.latched_ids.push(id);
        }
        id as usize
    }

    /// Start accepting viewers.
    pub(crate) fn serve(&mut self) -> Result<(), LogError> {
        let Some(listener) = self.listener.take() else {
            return Ok(());
        };
        let shared = Arc::new(Shared {
            advertise: json!({ "op": "advertise", "channels": self.channels }).to_string(),
            latched: Mutex::default(),
            stop: AtomicBool::new(false),
        });
        listener
            .set_nonblocking(true)
            .map_err(|e| LogError::Live(format!("--live: {e}")))?;
        let (viewers, accept_shared) = (self.viewers.clone(), shared.clone());
        let acceptor = std::thread::Builder::new()
            .name("xpdcs-live".into())
            .spawn(move || accept(listener, accept_shared, viewers))
            .map_err(|e| LogError::Live(format!("--live: cannot start the server thread: {e}")))?;
        self.threads.push(acceptor);
        self.shared = Some(shared);
        Ok(())
    }

    /// One message, at its log time (ns since the Unix epoch); never waits.
    pub(crate) fn publish(&self, channel: usize, log_time: u64, bytes: &[u8]) {
        let Some(shared) = &self.shared else { return };
        let id = channel as u32;
        let latched = self.latched_ids.contains(&id);
        let Ok(viewers) = self.viewers.lock() else {
            return;
        };
        if viewers.is_empty() && !latched {
            return;
        }
        let frame: Frame = (id, log_time, Arc::from(bytes));
        if latched && let Ok(mut kept) = shared.latched.lock() {
            kept.insert(id, frame.clone());
        }
        for viewer in viewers.iter() {
            // A full queue: this viewer misses the message; a gone one ignores it.
            match viewer.queue.try_send(frame.clone()) {
                Ok(()) | Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {}
            }
        }
    }
}

impl Drop for Live {
    fn drop(&mut self) {
        if let Some(shared) = &self.shared {
            shared.stop.store(true, Ordering::Relaxed);
        }
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// Accept viewers until the run ends; one thread each.
fn accept(listener: TcpListener, shared: Arc<Shared>, viewers: Arc<Mutex<Vec<Viewer>>>) {
    let mut threads = Vec::new();
    while !shared.stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((stream, _)) => {
                let Ok(socket) = stream.try_clone() else {
                    continue;
                };
                let (queue, frames) = sync_channel(BACKLOG);
                if let Ok(mut v) = viewers.lock() {
                    v.push(Viewer { queue, socket });
                }
                let shared = shared.clone();
                if let Ok(t) = std::thread::Builder::new()
                    .name("xpdcs-viewer".into())
                    .spawn(move || {
                        let _ = view(stream, &shared, frames);
                    })
                {
                    threads.push(t);
                }
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => std::thread::sleep(POLL * 4),
            Err(_) => std::thread::sleep(POLL * 4),
        }
    }
    // No viewer comes after this. Each viewer thread closes its connection cleanly; one
    // blocked in a write its viewer never reads is freed after the grace.
    let waited = std::time::Instant::now();
    while threads.iter().any(|t| !t.is_finished()) && waited.elapsed() < CLOSE_GRACE * 2 {
        std::thread::sleep(POLL);
    }
    if let Ok(mut viewers) = viewers.lock() {
        for viewer in viewers.drain(..) {
            let _ = viewer.socket.shutdown(std::net::Shutdown::Both);
        }
    }
    for t in threads {
        let _ = t.join();
    }
}

/// Pick the subprotocol's name the viewer offered, or refuse the connection.
fn negotiate(request: &Request, mut response: Response) -> Result<Response, ErrorResponse> {
    let offered: Vec<&str> = request
        .headers()
        .get_all("sec-websocket-protocol")
        .iter()
        .filter_map(|h| h.to_str().ok())
        .flat_map(|h| h.split(','))
        .map(str::trim)
        .collect();
    match SUBPROTOCOLS.iter().find(|p| offered.contains(p)) {
        Some(p) => {
            response
                .headers_mut()
                .insert("sec-websocket-protocol", p.parse().expect("a token"));
            Ok(response)
        }
        None => {
            let mut refusal = ErrorResponse::new(Some(format!(
                "offer the subprotocol {} or {}",
                SUBPROTOCOLS[0], SUBPROTOCOLS[1]
            )));
            *refusal.status_mut() = tungstenite::http::StatusCode::BAD_REQUEST;
            Err(refusal)
        }
    }
}

/// One viewer: the handshake, serverInfo and advertise, then its subscriptions' messages.
fn view(
    stream: TcpStream,
    shared: &Shared,
    frames: Receiver<Frame>,
) -> Result<(), tungstenite::Error> {
    stream.set_nonblocking(false)?;
    stream.set_read_timeout(Some(Duration::from_secs(5)))?;
    let mut ws = tungstenite::accept_hdr(stream, negotiate).map_err(|e| match e {
        tungstenite::HandshakeError::Failure(e) => e,
        // A blocking socket is never interrupted; a timeout is the viewer's silence.
        tungstenite::HandshakeError::Interrupted(_) => {
            std::io::Error::from(ErrorKind::TimedOut).into()
        }
    })?;
    let info = json!({
        "op": "serverInfo", "name": "xpdcs", "capabilities": [],
        "supportedEncodings": [], "metadata": {}, "sessionId": std::process::id().to_string(),
    });
    ws.send(Message::text(info.to_string()))?;
    ws.send(Message::text(shared.advertise.clone()))?;
    ws.get_ref()
        .set_read_timeout(Some(Duration::from_micros(100)))?;
    // channel id -> subscription id
    let mut subscriptions: BTreeMap<u32, u32> = BTreeMap::new();
    while !shared.stop.load(Ordering::Relaxed) {
        match ws.read() {
            Ok(Message::Text(text)) => {
                for (channel, subscription) in subscribe(&text, &mut subscriptions) {
                    let kept = shared
                        .latched
                        .lock()
                        .ok()
                        .and_then(|k| k.get(&channel).cloned());
                    if let Some((_, time, bytes)) = kept {
                        ws.send(data(subscription, time, &bytes))?;
                    }
                }
            }
            Ok(Message::Close(_)) => return Ok(()),
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(e) => return Err(e),
        }
        match frames.recv_timeout(POLL) {
            Ok(first) => {
                // What has queued up, in one flush.
                for (channel, time, bytes) in std::iter::once(first).chain(frames.try_iter()) {
                    if let Some(&subscription) = subscriptions.get(&channel) {
                        ws.write(data(subscription, time, &bytes))?;
                    }
                }
                ws.flush()?;
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
    }
    let _ = ws.close(Some(tungstenite::protocol::CloseFrame {
        code: tungstenite::protocol::frame::coding::CloseCode::Normal,
        reason: "the run ended".into(),
    }));
    let _ = ws.flush();
    // The viewer's answer completes the close; until then the socket must stay open.
    let waited = std::time::Instant::now();
    while waited.elapsed() < CLOSE_GRACE {
        match ws.read() {
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Ok(_) => {}
            Err(_) => break,
        }
    }
    Ok(())
}

/// A `messageData` frame: opcode 1, subscription id, log time, the message.
fn data(subscription: u32, log_time: u64, bytes: &[u8]) -> Message {
    let mut frame = Vec::with_capacity(13 + bytes.len());
    frame.push(1);
    frame.extend_from_slice(&subscription.to_le_bytes());
    frame.extend_from_slice(&log_time.to_le_bytes());
    frame.extend_from_slice(bytes);
    Message::binary(frame)
}

/// Apply a `subscribe` or `unsubscribe` request; returns the new (channel, subscription)s.
fn subscribe(text: &str, subscriptions: &mut BTreeMap<u32, u32>) -> Vec<(u32, u32)> {
    let Ok(request) = serde_json::from_str::<Value>(text) else {
        return Vec::new();
    };
    let number = |v: &Value| v.as_u64().and_then(|n| u32::try_from(n).ok());
    let mut added = Vec::new();
    match request["op"].as_str() {
        Some("subscribe") => {
            for s in request["subscriptions"].as_array().into_iter().flatten() {
                if let (Some(id), Some(channel)) = (number(&s["id"]), number(&s["channelId"])) {
                    subscriptions.insert(channel, id);
                    added.push((channel, id));
                }
            }
        }
        Some("unsubscribe") => {
            let gone: Vec<u32> = request["subscriptionIds"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(number)
                .collect();
            subscriptions.retain(|_, id| !gone.contains(id));
        }
        _ => {}
    }
    added
}

/// Standard base64 with padding (RFC 4648), for protobuf descriptors in `advertise`.
fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = u32::from(b[0]) << 16 | u32::from(b[1]) << 8 | u32::from(b[2]);
        for i in 0..4 {
            if i <= chunk.len() {
                out.push(ALPHABET[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc_4648() {
        for (input, expected) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(input.as_bytes()), expected);
        }
    }

    #[test]
    fn addresses_need_a_host_and_a_port() {
        assert_eq!(
            LiveAddress::parse("127.0.0.1:8765"),
            Ok(LiveAddress {
                host: "127.0.0.1".into(),
                port: 8765
            })
        );
        let v6 = LiveAddress::parse("[::1]:8765").unwrap();
        assert_eq!(
            (v6.host.as_str(), v6.to_string()),
            ("::1", "[::1]:8765".into())
        );
        for bad in [
            "8765",
            ":8765",
            "[]:8765",
            "localhost:0",
            "localhost:99999",
            "h:x",
        ] {
            let e = LiveAddress::parse(bad).unwrap_err().to_string();
            assert!(e.contains("HOST:PORT"), "{bad}: {e}");
        }
    }

    #[test]
    fn subscriptions_follow_requests() {
        let mut s = BTreeMap::new();
        let added = subscribe(
            r#"{"op":"subscribe","subscriptions":[{"id":7,"channelId":1},{"id":8,"channelId":2}]}"#,
            &mut s,
        );
        assert_eq!(added, [(1, 7), (2, 8)]);
        subscribe(r#"{"op":"unsubscribe","subscriptionIds":[7]}"#, &mut s);
        assert_eq!(s, BTreeMap::from([(2, 8)]));
        assert!(subscribe("not json", &mut s).is_empty());
    }
}
