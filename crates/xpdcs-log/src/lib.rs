//! One MCAP file per run, written by a logger thread so the control path never waits on
//! disk: the run hands over records sized once for its robot and network, through a bounded
//! queue, and gets them back to refill (no allocation per cycle, no fixed joint or estimate
//! limit). Messages are protobuf (the types of `proto/xpdcs.proto`, and Foxglove's
//! well-known ones) or, on request, JSON with a jsonschema per channel; every channel has a
//! schema (PlotJuggler skips schemaless channels).
//!
//! - `log_time` and `publish_time` are the virtual time of the event the message describes,
//!   in ns from a fixed epoch (2000-01-01 UTC), so the same run gives the same file.
//! - A chunk is closed every four simulated seconds, and at least every two wall seconds: a
//!   killed run loses at most that much.
//! - The file is finished on a normal end, on an error, and when the run unwinds from a
//!   panic (the queue closes and the logger finishes what it has).

pub mod check;
pub mod codec;
mod error;
pub mod export;
pub mod live;
mod proto;
mod records;
pub mod recover;
pub mod schema;
pub mod selection;
mod writer;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

pub use codec::{Encoding, decode};
pub use error::{LogError, ReadError};
pub use live::{AddressError, LiveAddress};
pub use records::{EstimatesRecord, MAX_HOPS, MessageRecord, NONE, TickRecord};
use writer::{Item, Returns, Writer};

/// 2000-01-01T00:00:00Z in ns since the Unix epoch: a non-zero, fixed origin of log time.
pub const EPOCH_NS: u64 = 946_684_800_000_000_000;

/// Records buffered between the run and the logger: 4 simulated seconds at 800 Hz.
const QUEUE: usize = 3200;

/// The MCAP header's `library` of every log xpdcs writes (`run --out`, `recover`): how a
/// later command knows a file at its output path is one it may replace.
pub const LIBRARY: &str = concat!("xpdcs ", env!("CARGO_PKG_VERSION"));

/// Whether `path` is an MCAP file whose header names xpdcs as its writer (reads at most its
/// first 4 KiB).
pub fn written_by_xpdcs(path: &std::path::Path) -> bool {
    use std::io::Read;
    let mut head = Vec::new();
    let read = std::fs::File::open(path).and_then(|f| f.take(4096).read_to_end(&mut head));
    if read.is_err() || !head.starts_with(mcap::MAGIC) {
        return false;
    }
    // Header record: opcode 0x01, u64 length, then profile and library as u32-prefixed strings.
    let rest = &head[mcap::MAGIC.len()..];
    let string_at = |at: usize| -> Option<(&[u8], usize)> {
        let len = u32::from_le_bytes(rest.get(at..at + 4)?.try_into().ok()?) as usize;
        Some((rest.get(at + 4..at + 4 + len)?, at + 4 + len))
    };
    rest.first() == Some(&0x01)
        && string_at(9)
            .and_then(|(_, next)| string_at(next))
            .is_some_and(|(library, _)| library.starts_with(b"xpdcs "))
}

/// A frame of the robot for `/tf`: its parent, and its pose in the parent as a function of
/// the joint positions, computed by the caller's kinematics.
pub type Kinematics = Box<dyn FnMut(&[f64], &mut Vec<FrameTransform>) + Send>;

/// One transform of `/tf` (`foxglove.FrameTransform`).
#[derive(Debug, Clone, PartialEq)]
pub struct FrameTransform {
    pub parent: String,
    pub child: String,
    pub translation: [f64; 3],
    /// x, y, z, w
    pub rotation: [f64; 4],
    /// Welded to its parent (a fixed joint): published once, on `/tf_static`.
    pub fixed: bool,
}

/// What the file holds besides the records.
pub struct LogHeader {
    pub joint_names: Vec<String>,
    /// Run configuration: topology, robot, law, versions, seed.
    pub metadata: BTreeMap<String, String>,
    /// (name, media type, content): the topology file, the config, the URDF.
    pub attachments: Vec<(String, String, Vec<u8>)>,
    /// The URDF text, published once on `/robot_description`.
    pub robot_description: String,
    /// Poses of the robot's links for `/tf`.
    pub kinematics: Option<Kinematics>,
    /// ANLCT: how many estimates each evaluation has, and their layout (`/anlct/params`).
    pub estimates: Option<(usize, String)>,
    /// The logical channels ([`MessageRecord::channel`] indexes them): each one's label and
    /// the links ("from->to") of its route.
    pub channels: Vec<(String, Vec<String>)>,
    pub rate_hz: f64,
    /// Which messages of the high-rate topics to keep.
    pub selection: selection::Selection,
    pub encoding: Encoding,
    /// Serve the channels to Foxglove viewers while the run goes on.
    pub live: Option<LiveAddress>,
}

impl std::fmt::Debug for LogHeader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogHeader")
            .field("joint_names", &self.joint_names)
            .finish_non_exhaustive()
    }
}

/// The run's metadata record (`xpdcs.run`) of a finished log.
pub fn run_metadata(bytes: &[u8]) -> Result<BTreeMap<String, String>, ReadError> {
    let content = |m: String| ReadError::Content(m);
    let summary = mcap::Summary::read(bytes)
        .map_err(|e| content(format!("the file was not finished or is damaged ({e}): a run killed before it could close its log leaves its complete chunks readable by a streaming MCAP reader")))?
        .ok_or_else(|| content("the file was not finished (no summary section): the run was killed before it could close its log; its complete chunks are still readable by a streaming MCAP reader".to_string()))?;
    for index in &summary.metadata_indexes {
        if index.name == "xpdcs.run" {
            let record = mcap::read::metadata(bytes, index)
                .map_err(|e| content(format!("metadata: {e}")))?;
            return Ok(record.metadata);
        }
    }
    Err(content(
        "no xpdcs.run metadata: is this an xpdcs run log?".to_string(),
    ))
}

/// Messages written per channel topic.
pub type ChannelCounts = BTreeMap<String, u64>;

/// The handle the run keeps: hand it records, finish it at the end.
pub struct Logger {
    queue: Option<SyncSender<Item>>,
    thread: Option<JoinHandle<Result<ChannelCounts, LogError>>>,
    path: PathBuf,
    free_ticks: Receiver<TickRecord>,
    free_estimates: Receiver<EstimatesRecord>,
}

impl std::fmt::Debug for Logger {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Logger")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl Logger {
    /// Create the file, write its header, and start the logger thread.
    pub fn create(path: &Path, header: LogHeader) -> Result<Logger, LogError> {
        let joints = header.joint_names.len();
        let estimates = header.estimates.as_ref().map_or(0, |(n, _)| *n);
        // One more record than the queue holds, one for the writer's hand and those it
        // holds back: a full queue never leaves the run without a record to fill.
        let pool = QUEUE + 2 + writer::HELD;
        let (tick_back, free_ticks) = sync_channel(pool);
        let (estimates_back, free_estimates) = sync_channel(pool);
        for _ in 0..pool {
            let _ = tick_back.try_send(TickRecord::new(joints));
            if estimates > 0 {
                let _ = estimates_back.try_send(EstimatesRecord {
                    t_ns: 0,
                    cycle: 0,
                    values: vec![0.0; estimates],
                });
            }
        }
        let returns = Returns {
            ticks: tick_back,
            estimates: estimates_back,
        };
        let writer = Writer::open(path, header, returns)?;
        let (queue, receiver) = sync_channel(QUEUE);
        let thread = std::thread::Builder::new()
            .name("xpdcs-log".into())
            .spawn(move || writer.run(receiver))
            .map_err(|e| LogError::Logger(format!("cannot start the logger thread: {e}")))?;
        Ok(Logger {
            queue: Some(queue),
            thread: Some(thread),
            path: path.to_path_buf(),
            free_ticks,
            free_estimates,
        })
    }

    fn send(&self, item: Item) -> Result<(), LogError> {
        let queue = self.queue.as_ref().expect("records come before finish");
        queue.send(item).map_err(|_| self.stopped())
    }

    fn stopped(&self) -> LogError {
        LogError::Logger(format!("{}: the logger stopped", self.path.display()))
    }

    /// Log one sampling instant: `fill` writes a recycled record (waits only if the logger
    /// is a whole queue behind).
    pub fn tick(&self, fill: impl FnOnce(&mut TickRecord)) -> Result<(), LogError> {
        let mut record = self.free_ticks.recv().map_err(|_| self.stopped())?;
        fill(&mut record);
        self.send(Item::Tick(record))
    }

    /// Log one delivered message.
    pub fn message(&self, record: &MessageRecord) -> Result<(), LogError> {
        self.send(Item::Message(*record))
    }

    /// Every delivery before `t_ns` (virtual time) has been logged: the samples up to it can
    /// be written with their periods' channel latencies. Call it as virtual time advances,
    /// once a period is enough; samples wait for it (at most a few hundred of them).
    pub fn settled(&self, t_ns: u64) -> Result<(), LogError> {
        self.send(Item::Settled(t_ns))
    }

    /// Log ANLCT's estimates after an evaluation at `t_ns` of the law for `cycle`.
    pub fn estimates(&self, t_ns: u64, cycle: u64, values: &[f64]) -> Result<(), LogError> {
        let mut record = self.free_estimates.recv().map_err(|_| self.stopped())?;
        record.t_ns = t_ns;
        record.cycle = cycle;
        let n = record.values.len().min(values.len());
        record.values[..n].copy_from_slice(&values[..n]);
        self.send(Item::Estimates(record))
    }

    /// Record one end-of-run topic's message (one of [`schema::END_OF_RUN`]); the record's
    /// fields are those of the topic's schema.
    pub fn summary(
        &self,
        topic: &'static str,
        record: &impl serde::Serialize,
    ) -> Result<(), LogError> {
        if !schema::END_OF_RUN.iter().any(|(t, _)| *t == topic) {
            return Err(LogError::Record(format!(
                "{topic} is not an end-of-run topic"
            )));
        }
        let value =
            serde_json::to_value(record).map_err(|e| LogError::Record(format!("{topic}: {e}")))?;
        self.send(Item::Summary(topic, value))
    }

    /// Record a message of one of [`schema::EVENTS`] at its instant `t_ns` (virtual time).
    pub fn event(
        &self,
        topic: &'static str,
        t_ns: u64,
        record: &impl serde::Serialize,
    ) -> Result<(), LogError> {
        if !schema::EVENTS.iter().any(|(t, _)| *t == topic) {
            return Err(LogError::Record(format!("{topic} is not an event topic")));
        }
        let value =
            serde_json::to_value(record).map_err(|e| LogError::Record(format!("{topic}: {e}")))?;
        self.send(Item::Event(topic, t_ns, value))
    }

    /// Write the summary and footer; returns the message count of each channel.
    pub fn finish(mut self) -> Result<ChannelCounts, LogError> {
        self.close()
    }

    fn close(&mut self) -> Result<ChannelCounts, LogError> {
        drop(self.queue.take());
        match self.thread.take() {
            Some(t) => t
                .join()
                .map_err(|_| LogError::Logger("the logger thread panicked".into()))?,
            None => Ok(ChannelCounts::new()),
        }
    }
}

impl Drop for Logger {
    /// An error or a panic in the run drops the logger: the file is still finished.
    fn drop(&mut self) {
        let _ = self.close();
    }
}
