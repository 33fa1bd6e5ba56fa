//! The logger thread: turns records into typed messages (protobuf or JSON), writes them to
//! the MCAP file and, with `--live`, to the viewers.

use std::collections::{BTreeMap, VecDeque};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError};
use std::time::Duration;

use foxglove::messages::{FrameTransform as Transform, FrameTransforms, Quaternion, Vector3};
use serde_json::{Value, json};

use crate::codec::{self, Encoding};
use crate::live::Live;
use crate::proto;
use crate::records::{EstimatesRecord, MAX_HOPS, MessageRecord, NONE, TickRecord};
use crate::schema::{self, Topic};
use crate::{ChannelCounts, EPOCH_NS, FrameTransform, Kinematics, LogError, LogHeader};

/// Simulated seconds per chunk, at most: what a killed run can lose. Each chunk is
/// compressed on its own, so shorter chunks cost size: a default star log measured
/// 105.2 kB/s at 1 s, 96.2 at 2 s and 89.1 at 4 s (EXPERIMENTS.md, "Logs: size and cost").
const FLUSH_S: f64 = 4.0;

/// zstd's level for the chunks. Measured on 60 s default star logs with 4 s chunks, kB per
/// simulated second, PD / ANLCT: level 3 (zstd's default) 88.9 / 102.2, 5 81.6 / 98.3,
/// 9 80.8 / 98.3, 12 80.6 / 98.3; the runs' wall times did not tell them apart.
const ZSTD_LEVEL: u32 = 5;

/// Wall-clock seconds per chunk, at most: a realtime run loses no more than this.
const FLUSH_WALL: Duration = Duration::from_secs(2);

/// Samples the writer holds while the deliveries of their periods may still come (see
/// [`Item::Settled`]). Beyond this many, the oldest is written with what has come: only a
/// transputer hundreds of periods behind the plant in virtual time can cause that.
pub(crate) const HELD: usize = 256;

/// How long the logger sleeps when it has caught up: the queue holds seconds of records.
const POLL: Duration = Duration::from_micros(500);

/// What travels to the logger thread.
#[derive(Debug)]
pub(crate) enum Item {
    Tick(TickRecord),
    Message(MessageRecord),
    Estimates(EstimatesRecord),
    /// An end-of-run record, as the JSON of its message type.
    Summary(&'static str, Value),
    /// A message of one of [`schema::EVENTS`] at its own instant, ns.
    Event(&'static str, u64, Value),
    /// Every delivery before this instant (virtual ns) has been sent: a sample at or before
    /// it can be written with its period's channel latencies. Sent at most once a period.
    Settled(u64),
}

/// Where used records go back to, to be filled again.
pub(crate) struct Returns {
    pub ticks: SyncSender<TickRecord>,
    pub estimates: SyncSender<EstimatesRecord>,
}

/// One channel of the log.
struct Channel {
    topic: &'static str,
    message: &'static str,
    id: u16,
    encoding: Encoding,
    /// Its index on the live server.
    live: Option<usize>,
}

/// The messages of a tick, kept and refilled so that encoding allocates nothing once their
/// vectors have grown.
#[derive(Default)]
struct Scratch {
    states: proto::JointStates,
    params: proto::AnlctParams,
    message: proto::Message,
    moving: FrameTransforms,
    fixed: FrameTransforms,
}

pub(crate) struct Writer {
    path: PathBuf,
    /// Where the log is written until it is finished, then renamed to `path`: a reader never
    /// sees half a file there, and two runs with one `--out` leave one whole log.
    partial: PathBuf,
    mcap: mcap::Writer<BufWriter<File>>,
    channels: Vec<Channel>,
    live: Option<Live>,
    counts: BTreeMap<&'static str, u64>,
    buffer: Vec<u8>,
    scratch: Scratch,
    kinematics: Option<Kinematics>,
    frames: Vec<FrameTransform>,
    /// The run's sampling rate, for the selection's thinning.
    rate_hz: f64,
    flush_every: u64,
    selection: crate::selection::Selection,
    /// Virtual time of the last record, for the end-of-run records.
    last_ns: u64,
    estimates: Option<(usize, String)>,
    /// Per logical channel: its label and the links of its route.
    logical: Vec<(String, Vec<String>)>,
    sequence: u32,
    returns: Returns,
    /// The sampling clock: which period a delivery falls in.
    clock: xpdcs_time::Clock,
    /// Samples not yet written, oldest first, and the instant up to which every delivery has
    /// come ([`Item::Settled`]).
    held: VecDeque<TickRecord>,
    settled_ns: u64,
    /// Per cycle k still to be written, oldest first: per channel, the longest latency of
    /// the deliveries in the period that ends at sample k, s (NaN: none).
    latency: VecDeque<(u64, Vec<f64>)>,
    spare_latency: Vec<Vec<f64>>,
    /// When the open chunk began, in wall time.
    chunk_opened: std::time::Instant,
}

/// The labels of the logical channels, in order, as `/joint_states`' metadata names the
/// elements of `latency_s`.
fn latency_channels(channels: &[(String, Vec<String>)]) -> String {
    let labels: Vec<&str> = channels.iter().map(|(label, _)| label.as_str()).collect();
    labels.join(",")
}

/// `dir/.name.<pid>-<n>.partial`, beside the log so that the rename stays on one file system.
pub(crate) fn partial_path(path: &Path) -> PathBuf {
    static SERIAL: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = SERIAL.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let name = path
        .file_name()
        .map_or_else(|| "log".into(), |n| n.to_string_lossy().into_owned());
    path.with_file_name(format!(".{name}.{}-{n}.partial", std::process::id()))
}

fn error(path: &Path, e: impl std::fmt::Display) -> LogError {
    LogError::File {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

/// Virtual ns as the `timestamp` of a message, s.
fn seconds(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

/// `dst` := `src`, reusing `dst`'s allocation.
fn refill<T: Copy>(dst: &mut Vec<T>, src: impl IntoIterator<Item = T>) {
    dst.clear();
    dst.extend(src);
}

impl Writer {
    pub(crate) fn open(
        path: &Path,
        header: LogHeader,
        returns: Returns,
    ) -> Result<Writer, LogError> {
        // The server first: an address in use is found before the file exists.
        let mut live = header.live.as_ref().map(Live::bind).transpose()?;
        let partial = partial_path(path);
        let file = File::options()
            .write(true)
            .create_new(true)
            .open(&partial)
            .map_err(|e| error(path, format!("cannot create the log: {e}")))?;
        let mut mcap = mcap::WriteOptions::new()
            .library(crate::LIBRARY)
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(ZSTD_LEVEL)
            .chunk_size(Some(mcap::WriteOptions::DEFAULT_CHUNK_SIZE))
            .create(BufWriter::new(file))
            .map_err(|e| error(path, e))?;
        let mut metadata = header.metadata;
        let (topics, every, thin_hz, params_hz) = header.selection.describe();
        metadata.insert("log_topics".into(), topics);
        metadata.insert("log_every".into(), every);
        metadata.insert("log_thin_hz".into(), thin_hz);
        metadata.insert("log_params_hz".into(), params_hz);
        metadata.insert("log_encoding".into(), header.encoding.as_str().into());
        mcap.write_metadata(&mcap::records::Metadata {
            name: "xpdcs.run".into(),
            metadata,
        })
        .map_err(|e| error(path, e))?;
        for (name, media_type, data) in &header.attachments {
            mcap.attach(&mcap::Attachment {
                log_time: EPOCH_NS,
                create_time: EPOCH_NS,
                name: name.clone(),
                media_type: media_type.clone(),
                data: std::borrow::Cow::Borrowed(data),
            })
            .map_err(|e| error(path, e))?;
        }
        let mut topics: Vec<Topic> = vec![
            schema::JOINT_STATES,
            schema::ROBOT_DESCRIPTION,
            schema::MESSAGES,
        ];
        topics.extend(schema::END_OF_RUN);
        topics.extend(schema::EVENTS);
        if header.estimates.is_some() {
            topics.push(schema::PARAMS);
        }
        if header.kinematics.is_some() {
            topics.push(schema::TF);
            topics.push(schema::TF_STATIC);
        }
        topics.retain(|(topic, _)| header.selection.has(topic));
        // One schema record per message type (/tf and /tf_static share theirs).
        let mut schemas: BTreeMap<&str, u16> = BTreeMap::new();
        let mut channels = Vec::new();
        for (topic, message) in topics {
            let encoding = header.encoding.of(message);
            let data = codec::schema_data(message, encoding)
                .ok_or_else(|| LogError::Record(format!("{topic}: no schema for {message}")))?;
            let schema_id = match schemas.get(message) {
                Some(&id) => id,
                None => {
                    let id = mcap
                        .add_schema(message, encoding.schema_encoding(), &data)
                        .map_err(|e| error(path, e))?;
                    schemas.insert(message, id);
                    id
                }
            };
            // What an array's elements are, once, in the channel's metadata rather than in
            // each message: ANLCT's layout, and the channels of `latency_s` (in every
            // message they cost a default log 5 % of its size).
            let channel_metadata: BTreeMap<String, String> = match &header.estimates {
                Some((_, layout)) if topic == schema::PARAMS.0 => {
                    BTreeMap::from([("layout".to_string(), layout.clone())])
                }
                _ if topic == schema::JOINT_STATES.0 => BTreeMap::from([(
                    schema::LATENCY_CHANNELS.to_string(),
                    latency_channels(&header.channels),
                )]),
                _ => BTreeMap::new(),
            };
            let id = mcap
                .add_channel(schema_id, topic, encoding.as_str(), &channel_metadata)
                .map_err(|e| error(path, e))?;
            let once = [schema::ROBOT_DESCRIPTION.0, schema::TF_STATIC.0].contains(&topic);
            let live = live.as_mut().map(|l| {
                let schema = (message, encoding.schema_encoding(), &data[..]);
                l.add_channel(topic, encoding.as_str(), schema, once)
            });
            channels.push(Channel {
                topic,
                message,
                id,
                encoding,
                live,
            });
        }
        if let Some(l) = live.as_mut() {
            l.serve()?;
        }
        let mut writer = Writer {
            path: path.to_path_buf(),
            partial,
            mcap,
            channels,
            live,
            counts: BTreeMap::new(),
            buffer: Vec::with_capacity(4096),
            scratch: Scratch {
                states: proto::JointStates {
                    name: header.joint_names,
                    ..Default::default()
                },
                ..Default::default()
            },
            rate_hz: header.rate_hz,
            kinematics: header.kinematics,
            frames: Vec::new(),
            flush_every: (header.rate_hz * FLUSH_S).round().max(1.0) as u64,
            selection: header.selection,
            last_ns: 0,
            estimates: header.estimates,
            logical: header.channels,
            sequence: 0,
            returns,
            clock: xpdcs_time::Clock::new(header.rate_hz),
            held: VecDeque::with_capacity(HELD + 1),
            settled_ns: 0,
            latency: VecDeque::new(),
            spare_latency: Vec::new(),
            chunk_opened: std::time::Instant::now(),
        };
        if writer.selection.has(schema::ROBOT_DESCRIPTION.0) {
            let mut bytes = Vec::new();
            codec::encode_ros2_string(&header.robot_description, &mut bytes)
                .map_err(|e| error(path, e))?;
            writer.write_bytes(schema::ROBOT_DESCRIPTION.0, 0, &bytes)?;
        }
        Ok(writer)
    }

    /// The channel of `topic`.
    fn channel(&self, topic: &str) -> Result<&Channel, LogError> {
        self.channels
            .iter()
            .find(|c| c.topic == topic)
            .ok_or_else(|| LogError::Record(format!("{topic} is not a topic of this log")))
    }

    /// One typed message at virtual time `t_ns` (its log and publish time).
    fn write<M>(&mut self, topic: &'static str, t_ns: u64, message: &M) -> Result<(), LogError>
    where
        M: prost::Message + serde::Serialize,
    {
        let encoding = self.channel(topic)?.encoding;
        // One buffer for every message: encoding allocates nothing once it has grown.
        let mut bytes = std::mem::take(&mut self.buffer);
        let written = codec::encode(message, encoding, &mut bytes)
            .map_err(|e| LogError::Record(format!("{topic}: {e}")))
            .and_then(|()| self.write_bytes(topic, t_ns, &bytes));
        self.buffer = bytes;
        written
    }

    /// An end-of-run or event record, from its JSON, at `t_ns`.
    fn write_value(
        &mut self,
        topic: &'static str,
        t_ns: u64,
        value: &Value,
    ) -> Result<(), LogError> {
        let channel = self.channel(topic)?;
        let (message, encoding) = (channel.message, channel.encoding);
        let mut value = value.clone();
        if let Value::Object(fields) = &mut value {
            fields.insert("timestamp".into(), json!(seconds(t_ns)));
        }
        let mut bytes = std::mem::take(&mut self.buffer);
        let written = codec::encode_value(message, value, encoding, &mut bytes)
            .map_err(|e| LogError::Record(format!("{topic}: {e}")))
            .and_then(|()| self.write_bytes(topic, t_ns, &bytes));
        self.buffer = bytes;
        written
    }

    /// One message already encoded: to the file, and to the viewers.
    fn write_bytes(
        &mut self,
        topic: &'static str,
        t_ns: u64,
        bytes: &[u8],
    ) -> Result<(), LogError> {
        let channel = self.channel(topic)?;
        let (id, live) = (channel.id, channel.live);
        self.sequence = self.sequence.wrapping_add(1);
        let time = EPOCH_NS + t_ns;
        self.mcap
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: id,
                    sequence: self.sequence,
                    log_time: time,
                    publish_time: time,
                },
                bytes,
            )
            .map_err(|e| error(&self.path, e))?;
        if let (Some(server), Some(channel)) = (&self.live, live) {
            server.publish(channel, time, bytes);
        }
        *self.counts.entry(topic).or_insert(0) += 1;
        self.last_ns = self.last_ns.max(t_ns);
        Ok(())
    }

    /// Whether the message of `topic` for `cycle` is written.
    fn keeps(&self, topic: &str, cycle: u64) -> bool {
        self.selection.keeps(topic, cycle, self.rate_hz)
    }

    /// Write the held samples whose periods' deliveries have all come (all of them with
    /// `all`, at the end), each with its period's channel latencies.
    fn write_settled(&mut self, all: bool) -> Result<(), LogError> {
        while let Some(r) = self.held.front() {
            if !(all || r.t_ns <= self.settled_ns || self.held.len() > HELD) {
                break;
            }
            let r = self.held.pop_front().expect("a held sample");
            let written = self.tick(&r);
            let _ = self.returns.ticks.try_send(r);
            written?;
        }
        Ok(())
    }

    fn tick(&mut self, r: &TickRecord) -> Result<(), LogError> {
        // This sample's period: the latencies of its deliveries; older ones had no sample.
        while self.latency.front().is_some_and(|(k, _)| *k < r.cycle) {
            let (_, spent) = self.latency.pop_front().expect("a period");
            self.spare_latency.push(spent);
        }
        let latency = match self.latency.front() {
            Some((k, _)) if *k == r.cycle => self.latency.pop_front().map(|(_, l)| l),
            _ => None,
        };
        let mut s = std::mem::take(&mut self.scratch);
        let channels = self.logical.len();
        match &latency {
            Some(l) => refill(&mut s.states.latency_s, l.iter().copied()),
            None => refill(&mut s.states.latency_s, (0..channels).map(|_| f64::NAN)),
        }
        let result = self.write_tick(r, &mut s);
        self.scratch = s;
        self.spare_latency.extend(latency);
        result?;
        // Closes the chunk: what a SIGKILL can lose is bounded by FLUSH_S of virtual time
        // and FLUSH_WALL of wall time.
        if (r.cycle + 1).is_multiple_of(self.flush_every)
            || self.chunk_opened.elapsed() >= FLUSH_WALL
        {
            self.mcap.flush().map_err(|e| error(&self.path, e))?;
            self.chunk_opened = std::time::Instant::now();
        }
        Ok(())
    }

    /// A delivery's latency, into its period's entry.
    fn note_latency(&mut self, r: &MessageRecord) {
        let cycle = self.clock.tick_of(r.delivered_ns) + 1;
        let latency = seconds(r.delivered_ns.saturating_sub(r.sent_ns));
        let at = match self.latency.iter().rposition(|(k, _)| *k <= cycle) {
            Some(i) if self.latency[i].0 == cycle => i,
            found => {
                let at = found.map_or(0, |i| i + 1);
                let mut fresh = self.spare_latency.pop().unwrap_or_default();
                refill(&mut fresh, (0..self.logical.len()).map(|_| f64::NAN));
                self.latency.insert(at, (cycle, fresh));
                at
            }
        };
        if let Some(l) = self.latency[at].1.get_mut(r.channel as usize) {
            // f64::max keeps the number over a NaN: the first delivery replaces "none".
            *l = l.max(latency);
        }
    }

    fn write_tick(&mut self, r: &TickRecord, s: &mut Scratch) -> Result<(), LogError> {
        let (t, timestamp) = (r.t_ns, seconds(r.t_ns));
        if self.keeps(schema::JOINT_STATES.0, r.cycle) {
            let m = &mut s.states;
            m.timestamp = timestamp;
            m.cycle = r.cycle;
            refill(&mut m.position, r.true_position.iter().copied());
            refill(&mut m.velocity, r.true_velocity.iter().copied());
            refill(
                &mut m.measured_position,
                r.measured_position.iter().copied(),
            );
            refill(
                &mut m.measured_velocity,
                r.measured_velocity.iter().copied(),
            );
            refill(
                &mut m.reference_position,
                r.reference_position.iter().copied(),
            );
            refill(
                &mut m.reference_velocity,
                r.reference_velocity.iter().copied(),
            );
            let difference = r.true_position.iter().zip(&r.reference_position);
            refill(&mut m.error, difference.map(|(q, q_d)| q - q_d));
            refill(&mut m.commanded_torque, r.commanded_torque.iter().copied());
            refill(&mut m.applied_torque, r.applied_torque.iter().copied());
            let cycle = |&c: &u64| if c == NONE { -1 } else { c as i64 };
            refill(&mut m.command_cycle, r.command_cycle.iter().map(cycle));
            // No command yet: no delay to plot (NaN; null in JSON), never a number that
            // an auto-scaled axis would draw.
            let delay = |&d: &u64| if d == NONE { f64::NAN } else { seconds(d) };
            refill(&mut m.apply_delay_s, r.command_delay_ns.iter().map(delay));
            m.commands_applied = r.commands_applied;
            m.late_commands = r.late_commands;
            m.release_jitter_s = r.jitter_ns as f64 * 1e-9;
            m.overrun = r.overrun;
            self.write(schema::JOINT_STATES.0, t, m)?;
        }
        let moving = self.keeps(schema::TF.0, r.cycle);
        let Some(kinematics) = self.kinematics.as_mut().filter(|_| moving || r.cycle == 0) else {
            return Ok(());
        };
        kinematics(&r.true_position, &mut self.frames);
        let stamp = foxglove::messages::Timestamp::new(
            ((EPOCH_NS + t) / 1_000_000_000) as u32,
            ((EPOCH_NS + t) % 1_000_000_000) as u32,
        );
        let fill = |out: &mut FrameTransforms, frames: &[FrameTransform], fixed: bool| {
            let frames = frames.iter().filter(|f| f.fixed == fixed);
            out.transforms
                .resize_with(frames.clone().count(), Transform::default);
            for (m, f) in out.transforms.iter_mut().zip(frames) {
                m.timestamp = Some(stamp);
                if m.parent_frame_id != f.parent {
                    m.parent_frame_id.clone_from(&f.parent);
                }
                if m.child_frame_id != f.child {
                    m.child_frame_id.clone_from(&f.child);
                }
                let [x, y, z] = f.translation;
                m.translation = Some(Vector3 { x, y, z });
                let [x, y, z, w] = f.rotation;
                m.rotation = Some(Quaternion { x, y, z, w });
            }
        };
        // A frame welded to its parent is published once, at the first sample.
        if r.cycle == 0 && self.selection.has(schema::TF_STATIC.0) {
            fill(&mut s.fixed, &self.frames, true);
            if !s.fixed.transforms.is_empty() {
                self.write(schema::TF_STATIC.0, t, &s.fixed)?;
            }
        }
        if moving {
            fill(&mut s.moving, &self.frames, false);
            self.write(schema::TF.0, t, &s.moving)?;
        }
        Ok(())
    }

    fn message(&mut self, r: &MessageRecord) -> Result<(), LogError> {
        self.note_latency(r);
        if !self.keeps(schema::MESSAGES.0, r.cycle) {
            return Ok(());
        }
        let (label, links) = self.logical.get(r.channel as usize).ok_or_else(|| {
            LogError::Record(format!(
                "a message of channel {} is not in the header",
                r.channel
            ))
        })?;
        let hops = r.hops as usize;
        if hops > MAX_HOPS || hops > links.len() {
            return Err(LogError::Record(format!(
                "a message of {label} with {hops} hops"
            )));
        }
        let mut m = std::mem::take(&mut self.scratch.message);
        m.timestamp = seconds(r.delivered_ns);
        if m.channel != *label {
            m.channel.clone_from(label);
        }
        m.seq = r.seq;
        m.cycle = r.cycle;
        m.sent_s = seconds(r.sent_ns);
        m.delivered_s = seconds(r.delivered_ns);
        m.emulated_s = seconds(r.delivered_ns.saturating_sub(r.sent_ns));
        m.host_s = seconds(r.host_ns);
        m.hops.resize_with(hops, proto::Hop::default);
        for (i, hop) in m.hops.iter_mut().enumerate() {
            if hop.link != links[i] {
                hop.link.clone_from(&links[i]);
            }
            hop.start_s = seconds(r.hop_start_ns[i]);
            hop.end_s = seconds(r.hop_end_ns[i]);
            hop.host_s = f64::from(r.host_hop_ns[i]) * 1e-9;
        }
        let written = self.write(schema::MESSAGES.0, r.delivered_ns, &m);
        self.scratch.message = m;
        written
    }

    fn estimates(&mut self, r: &EstimatesRecord) -> Result<(), LogError> {
        if self.estimates.is_none() {
            return Err(LogError::Record("estimates for a log without them".into()));
        }
        if !self.keeps(schema::PARAMS.0, r.cycle) {
            return Ok(());
        }
        let mut m = std::mem::take(&mut self.scratch.params);
        m.timestamp = seconds(r.t_ns);
        m.cycle = r.cycle;
        refill(&mut m.theta, r.values.iter().copied());
        let written = self.write(schema::PARAMS.0, r.t_ns, &m);
        self.scratch.params = m;
        written
    }

    /// Take one item. A sample is held until the deliveries of its period have come; the
    /// rest are written at once. Records go back to be filled again, after an error too, so
    /// that the run never waits for one in vain (the pool may be full at the end: dropping
    /// one then is fine).
    fn take(&mut self, item: Item, result: &mut Result<(), LogError>) {
        if result.is_err() {
            // Nothing more is written.
            for r in self.held.drain(..) {
                let _ = self.returns.ticks.try_send(r);
            }
            match item {
                Item::Tick(r) => {
                    let _ = self.returns.ticks.try_send(r);
                }
                Item::Estimates(r) => {
                    let _ = self.returns.estimates.try_send(r);
                }
                _ => {}
            }
            return;
        }
        *result = match item {
            Item::Tick(r) => {
                self.held.push_back(r);
                self.write_settled(false)
            }
            Item::Message(m) => self.message(&m),
            Item::Estimates(r) => {
                let written = self.estimates(&r);
                let _ = self.returns.estimates.try_send(r);
                written
            }
            Item::Settled(ns) => {
                self.settled_ns = self.settled_ns.max(ns);
                self.write_settled(false)
            }
            // The run is over: every sample first.
            Item::Summary(topic, v) => self
                .write_settled(true)
                .and_then(|()| self.write_value(topic, self.last_ns, &v)),
            Item::Event(topic, t_ns, v) => self
                .write_settled(true)
                .and_then(|()| self.write_value(topic, t_ns, &v)),
        };
    }

    pub(crate) fn run(mut self, queue: Receiver<Item>) -> Result<ChannelCounts, LogError> {
        // The queue closes when the run ends, fails or unwinds: finish whatever happened.
        // After an error, records still go back, so the run never waits for one in vain.
        let mut result = Ok(());
        loop {
            let item = match queue.try_recv() {
                Ok(item) => item,
                // Nothing queued: look again shortly instead of blocking on the queue. A
                // blocked receiver makes every send of the run's thread a futex wake-up
                // (microseconds each, five a cycle); a polled one costs the run nothing.
                Err(TryRecvError::Empty) => {
                    std::thread::sleep(POLL);
                    continue;
                }
                Err(TryRecvError::Disconnected) => break,
            };
            self.take(item, &mut result);
        }
        if result.is_ok() {
            result = self.write_settled(true);
        }
        // The viewers first: nothing more will come.
        drop(self.live.take());
        self.mcap.finish().map_err(|e| error(&self.path, e))?;
        std::fs::rename(&self.partial, &self.path).map_err(|e| {
            error(
                &self.path,
                format!("cannot move the finished log into place: {e}"),
            )
        })?;
        result.map(|()| {
            self.counts
                .into_iter()
                .map(|(topic, n)| (topic.to_string(), n))
                .collect()
        })
    }
}
