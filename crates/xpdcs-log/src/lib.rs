//! One MCAP file per run, written by a logger thread so the control path never waits on
//! disk: the plant hands each cycle over as a fixed-size [`CycleRecord`] through a bounded
//! queue (no allocation), and the logger turns it into JSON messages on channels that all
//! carry a jsonschema (PlotJuggler skips schemaless channels).
//!
//! - `log_time` is the virtual time the data describes, `publish_time` the virtual send
//!   time, in ns from a fixed epoch (2000-01-01 UTC), so the same run gives the same file.
//! - Chunks are flushed every simulated second: a killed run loses at most that much.
//! - The file is finished on a normal end, on an error, and when the run unwinds from a
//!   panic (the queue closes and the logger finishes what it has).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use serde_json::{Value, json};

/// Joints a record can carry.
pub const MAX_JOINTS: usize = 8;

/// ANLCT estimates a record can carry (the 6-DoF regressor form has 60, the 3-link planar
/// form 63).
pub const MAX_ESTIMATES: usize = 64;

/// Logical channels a record can carry: state and torque per joint, the host's two, and
/// the split controller's two.
pub const MAX_CHANNELS: usize = 2 * MAX_JOINTS + 4;

/// Hops of one message whose measured latency a record keeps.
pub const MAX_HOPS: usize = 8;

/// 2000-01-01T00:00:00Z in ns since the Unix epoch: a non-zero, fixed origin of log time.
pub const EPOCH_NS: u64 = 946_684_800_000_000_000;

/// Cycles buffered between the plant and the logger: 4 simulated seconds at 800 Hz
/// (about 6 MB of preallocated slots).
const QUEUE: usize = 3200;

/// Everything the log records of one control cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleRecord {
    pub cycle: u64,
    /// Virtual time of the sample, ns.
    pub t_ns: u64,
    pub true_position: [f64; MAX_JOINTS],
    pub true_velocity: [f64; MAX_JOINTS],
    pub measured_position: [f64; MAX_JOINTS],
    pub measured_velocity: [f64; MAX_JOINTS],
    pub reference_position: [f64; MAX_JOINTS],
    pub reference_velocity: [f64; MAX_JOINTS],
    /// Held by the drives over the cycle, and put on the links at its end.
    pub commanded_torque: [f64; MAX_JOINTS],
    pub applied_torque: [f64; MAX_JOINTS],
    /// Virtual time each command of this cycle took effect, ns.
    pub apply_ns: [u64; MAX_JOINTS],
    /// Wall-clock latency through iceoryx2 of this cycle's message on each logical channel
    /// (`LogHeader::channels` order), end to end and per hop.
    pub messages: [MessageLatency; MAX_CHANNELS],
    /// ANLCT's parameter estimates after this cycle (`LogHeader::estimates` says how many).
    pub estimates: [f64; MAX_ESTIMATES],
    pub late_commands: u32,
    /// Realtime pacing: release jitter, ns, and whether the cycle overran.
    pub jitter_ns: i64,
    pub overrun: bool,
}

/// The measured latency of one message, as its destination saw it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MessageLatency {
    pub measured_ns: u64,
    /// Hops recorded (at most `MAX_HOPS`), and each one's latency, ns.
    pub hops: u32,
    pub hop_ns: [u32; MAX_HOPS],
}

/// A logical channel as the header describes it: its name and its modeled timing.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelTiming {
    pub label: String,
    pub modeled_s: f64,
    /// Per hop: the link ("from->to") and its modeled latency, s.
    pub hops: Vec<(String, f64)>,
}

/// The end of a run (`/run/end`): what only the run knows, so a report can repeat its summary.
#[derive(Debug, Clone, PartialEq)]
pub struct RunEnd {
    pub wall_s: f64,
    pub realtime_factor: f64,
    pub slack_s: f64,
    pub trajectory_fnv1a: String,
}

/// What travels to the logger thread. A cycle travels by value: boxing it would allocate on
/// the control path, and the queue's slots are sized for it once.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
enum Item {
    Cycle(CycleRecord),
    /// An end-of-run record on `/net/latency` or `/net/links`, already serialized.
    Summary(&'static str, Value),
    End(RunEnd),
}

impl Default for CycleRecord {
    fn default() -> Self {
        CycleRecord {
            cycle: 0,
            t_ns: 0,
            true_position: [0.0; MAX_JOINTS],
            true_velocity: [0.0; MAX_JOINTS],
            measured_position: [0.0; MAX_JOINTS],
            measured_velocity: [0.0; MAX_JOINTS],
            reference_position: [0.0; MAX_JOINTS],
            reference_velocity: [0.0; MAX_JOINTS],
            commanded_torque: [0.0; MAX_JOINTS],
            applied_torque: [0.0; MAX_JOINTS],
            apply_ns: [0; MAX_JOINTS],
            messages: [MessageLatency::default(); MAX_CHANNELS],
            estimates: [0.0; MAX_ESTIMATES],
            late_commands: 0,
            jitter_ns: 0,
            overrun: false,
        }
    }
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
}

/// What the file holds besides the cycles.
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
    /// ANLCT: how many estimates each cycle carries, and their layout (for `/anlct/params`).
    pub estimates: Option<(usize, String)>,
    /// The logical channels, in the order of `CycleRecord::messages`.
    pub channels: Vec<ChannelTiming>,
    pub rate_hz: f64,
}

impl std::fmt::Debug for LogHeader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogHeader")
            .field("joint_names", &self.joint_names)
            .finish_non_exhaustive()
    }
}

/// A log that cannot be written.
#[derive(Debug, Clone, PartialEq)]
pub struct LogError(pub String);

impl std::fmt::Display for LogError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for LogError {}

fn mcap_error(path: &Path, e: impl std::fmt::Display) -> LogError {
    LogError(format!("{}: {e}", path.display()))
}

/// Messages written per channel topic.
pub type ChannelCounts = BTreeMap<String, u64>;

/// The channels of a run log and their jsonschemas.
pub mod schema {
    /// (topic, schema name, jsonschema)
    pub const CHANNELS: [(&str, &str, &str); 5] = [
        (
            "/joint_states",
            "xpdcs.JointStates",
            r#"{"type":"object","properties":{"cycle":{"type":"integer"},"name":{"type":"array","items":{"type":"string"}},"position":{"type":"array","items":{"type":"number"}},"velocity":{"type":"array","items":{"type":"number"}},"measured_position":{"type":"array","items":{"type":"number"}},"measured_velocity":{"type":"array","items":{"type":"number"}}},"required":["cycle","name","position","velocity","measured_position","measured_velocity"]}"#,
        ),
        (
            "/reference",
            "xpdcs.Reference",
            r#"{"type":"object","properties":{"position":{"type":"object","additionalProperties":{"type":"number"}},"velocity":{"type":"object","additionalProperties":{"type":"number"}}},"required":["position","velocity"]}"#,
        ),
        (
            "/tracking_error",
            "xpdcs.TrackingError",
            r#"{"type":"object","description":"q - q_d per joint, rad","additionalProperties":{"type":"number"}}"#,
        ),
        (
            "/torque",
            "xpdcs.Torque",
            r#"{"type":"object","properties":{"commanded":{"type":"object","additionalProperties":{"type":"number"}},"applied":{"type":"object","additionalProperties":{"type":"number"}},"apply_delay_s":{"type":"object","additionalProperties":{"type":"number"}}},"required":["commanded","applied","apply_delay_s"]}"#,
        ),
        (
            "/sched/cycle",
            "xpdcs.Cycle",
            r#"{"type":"object","properties":{"cycle":{"type":"integer"},"late_commands":{"type":"integer"},"release_jitter_s":{"type":"number"},"overrun":{"type":"boolean"}},"required":["cycle","late_commands","release_jitter_s","overrun"]}"#,
        ),
    ];

    pub const TF: (&str, &str, &str) = (
        "/tf",
        "foxglove.FrameTransforms",
        r#"{"type":"object","properties":{"transforms":{"type":"array","items":{"type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}},"required":["sec","nsec"]},"parent_frame_id":{"type":"string"},"child_frame_id":{"type":"string"},"translation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}},"required":["x","y","z"]},"rotation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}},"required":["x","y","z","w"]}},"required":["timestamp","parent_frame_id","child_frame_id","translation","rotation"]}}},"required":["transforms"]}"#,
    );

    pub const PARAMS: (&str, &str, &str) = (
        "/anlct/params",
        "xpdcs.AnlctParams",
        r#"{"type":"object","properties":{"layout":{"type":"string"},"theta":{"type":"array","items":{"type":"number"}}},"required":["layout","theta"]}"#,
    );

    pub const MESSAGE_LATENCY: (&str, &str, &str) = (
        "/net/messages",
        "xpdcs.MessageLatency",
        r#"{"type":"object","description":"per channel of this cycle: modeled and measured (wall clock through iceoryx2) latency, s, end to end and per hop (each from the previous node's receipt, so hops sum to the whole)","additionalProperties":{"type":"object","properties":{"modeled_s":{"type":"number"},"measured_s":{"type":"number"},"hops":{"type":"array","items":{"type":"object","properties":{"link":{"type":"string"},"modeled_s":{"type":"number"},"measured_s":{"type":"number"}},"required":["link","modeled_s"]}}},"required":["modeled_s","measured_s","hops"]}}"#,
    );

    pub const LINKS: (&str, &str, &str) = (
        "/net/links",
        "xpdcs.LinkLatency",
        r#"{"type":"object","description":"one link direction over the run: hop latency of the packets crossing it, modeled (per cycle) and measured (wall clock), s","properties":{"link":{"type":"string"},"messages":{"type":"integer"},"modeled_mean_s":{"type":"number"},"modeled_max_s":{"type":"number"},"measured_p50_s":{"type":"number"},"measured_p99_s":{"type":"number"},"measured_max_s":{"type":"number"}},"required":["link","messages","modeled_mean_s","modeled_max_s","measured_p50_s","measured_p99_s","measured_max_s"]}"#,
    );

    pub const LATENCY: (&str, &str, &str) = (
        "/net/latency",
        "xpdcs.ChannelLatency",
        r#"{"type":"object","properties":{"channel":{"type":"string"},"messages":{"type":"integer"},"modeled_s":{"type":"number"},"measured_p50_s":{"type":"number"},"measured_p99_s":{"type":"number"},"measured_max_s":{"type":"number"}},"required":["channel","messages","modeled_s","measured_p50_s","measured_p99_s","measured_max_s"]}"#,
    );

    pub const RUN_END: (&str, &str, &str) = (
        "/run/end",
        "xpdcs.RunEnd",
        r#"{"type":"object","properties":{"wall_s":{"type":"number"},"realtime_factor":{"type":"number"},"slack_s":{"type":"number"},"trajectory_fnv1a":{"type":"string"}},"required":["wall_s","realtime_factor","slack_s","trajectory_fnv1a"]}"#,
    );

    pub const ROBOT_DESCRIPTION: (&str, &str, &str) = (
        "/robot_description",
        "std_msgs/String",
        r#"{"type":"object","properties":{"data":{"type":"string"}},"required":["data"]}"#,
    );
}

/// The writing end, on its own thread.
struct Writer {
    path: PathBuf,
    mcap: mcap::Writer<BufWriter<File>>,
    channels: Vec<(String, u16)>,
    counts: ChannelCounts,
    joint_names: Vec<String>,
    kinematics: Option<Kinematics>,
    frames: Vec<FrameTransform>,
    flush_every: u64,
    /// Virtual time of the last cycle, for the end-of-run records.
    last_ns: u64,
    estimates: Option<(usize, String)>,
    logical: Vec<ChannelTiming>,
}

impl Writer {
    fn open(path: &Path, header: LogHeader) -> Result<Writer, LogError> {
        let file = File::create(path)
            .map_err(|e| mcap_error(path, format!("cannot create the log: {e}")))?;
        let mut mcap = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(mcap::WriteOptions::DEFAULT_CHUNK_SIZE))
            .create(BufWriter::new(file))
            .map_err(|e| mcap_error(path, e))?;
        mcap.write_metadata(&mcap::records::Metadata {
            name: "xpdcs.run".into(),
            metadata: header.metadata,
        })
        .map_err(|e| mcap_error(path, e))?;
        for (name, media_type, data) in &header.attachments {
            mcap.attach(&mcap::Attachment {
                log_time: EPOCH_NS,
                create_time: EPOCH_NS,
                name: name.clone(),
                media_type: media_type.clone(),
                data: std::borrow::Cow::Borrowed(data),
            })
            .map_err(|e| mcap_error(path, e))?;
        }
        let mut channels = Vec::new();
        let mut all: Vec<(&str, &str, &str)> = schema::CHANNELS.to_vec();
        all.push(schema::ROBOT_DESCRIPTION);
        all.push(schema::LATENCY);
        all.push(schema::LINKS);
        all.push(schema::RUN_END);
        all.push(schema::MESSAGE_LATENCY);
        if header.estimates.is_some() {
            all.push(schema::PARAMS);
        }
        if header.kinematics.is_some() {
            all.push(schema::TF);
        }
        for (topic, name, json_schema) in all {
            let schema = mcap
                .add_schema(name, "jsonschema", json_schema.as_bytes())
                .map_err(|e| mcap_error(path, e))?;
            let channel = mcap
                .add_channel(schema, topic, "json", &BTreeMap::new())
                .map_err(|e| mcap_error(path, e))?;
            channels.push((topic.to_string(), channel));
        }
        let mut writer = Writer {
            path: path.to_path_buf(),
            mcap,
            channels,
            counts: ChannelCounts::new(),
            joint_names: header.joint_names,
            kinematics: header.kinematics,
            frames: Vec::new(),
            flush_every: header.rate_hz.round().max(1.0) as u64,
            last_ns: 0,
            estimates: header.estimates,
            logical: header.channels,
        };
        writer.write(
            "/robot_description",
            0,
            0,
            0,
            &json!({ "data": header.robot_description }),
        )?;
        Ok(writer)
    }

    fn write(
        &mut self,
        topic: &str,
        sequence: u32,
        log_ns: u64,
        publish_ns: u64,
        value: &Value,
    ) -> Result<(), LogError> {
        let channel = self
            .channels
            .iter()
            .find(|(t, _)| t == topic)
            .map(|(_, c)| *c)
            .expect("every topic has a channel");
        let bytes = serde_json::to_vec(value).expect("JSON values serialize");
        self.mcap
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence,
                    log_time: EPOCH_NS + log_ns,
                    publish_time: EPOCH_NS + publish_ns,
                },
                &bytes,
            )
            .map_err(|e| mcap_error(&self.path, e))?;
        *self.counts.entry(topic.to_string()).or_insert(0) += 1;
        Ok(())
    }

    fn by_joint(&self, values: &[f64]) -> Value {
        Value::Object(
            self.joint_names
                .iter()
                .zip(values)
                .map(|(n, v)| (n.clone(), json!(v)))
                .collect(),
        )
    }

    fn cycle(&mut self, r: &CycleRecord) -> Result<(), LogError> {
        self.last_ns = r.t_ns;
        let n = self.joint_names.len();
        let seq = r.cycle as u32;
        let t = r.t_ns;
        self.write(
            "/joint_states",
            seq,
            t,
            t,
            &json!({
                "cycle": r.cycle, "name": self.joint_names,
                "position": &r.true_position[..n], "velocity": &r.true_velocity[..n],
                "measured_position": &r.measured_position[..n], "measured_velocity": &r.measured_velocity[..n],
            }),
        )?;
        let reference = json!({ "position": self.by_joint(&r.reference_position[..n]), "velocity": self.by_joint(&r.reference_velocity[..n]) });
        self.write("/reference", seq, t, t, &reference)?;
        let error: Vec<f64> = (0..n)
            .map(|j| r.true_position[j] - r.reference_position[j])
            .collect();
        let error = self.by_joint(&error);
        self.write("/tracking_error", seq, t, t, &error)?;
        let delays: Vec<f64> = (0..n)
            .map(|j| r.apply_ns[j].saturating_sub(t) as f64 * 1e-9)
            .collect();
        let last_apply = r.apply_ns[..n].iter().copied().max().unwrap_or(t);
        let torque = json!({
            "commanded": self.by_joint(&r.commanded_torque[..n]),
            "applied": self.by_joint(&r.applied_torque[..n]),
            "apply_delay_s": self.by_joint(&delays),
        });
        self.write("/torque", seq, last_apply, t, &torque)?;
        let mut messages = serde_json::Map::new();
        for (c, m) in self.logical.iter().zip(&r.messages) {
            let hops: Vec<Value> = c
                .hops
                .iter()
                .enumerate()
                .map(|(i, (link, modeled_s))| {
                    let mut hop = json!({ "link": link, "modeled_s": modeled_s });
                    if i < m.hops as usize {
                        hop["measured_s"] = json!(f64::from(m.hop_ns[i]) * 1e-9);
                    }
                    hop
                })
                .collect();
            messages.insert(
                c.label.clone(),
                json!({ "modeled_s": c.modeled_s, "measured_s": m.measured_ns as f64 * 1e-9, "hops": hops }),
            );
        }
        self.write(
            "/net/messages",
            seq,
            last_apply,
            t,
            &Value::Object(messages),
        )?;
        if let Some((count, layout)) = &self.estimates {
            let params = json!({ "layout": layout, "theta": &r.estimates[..*count] });
            self.write("/anlct/params", seq, last_apply, t, &params)?;
        }
        let sched = json!({ "cycle": r.cycle, "late_commands": r.late_commands, "release_jitter_s": r.jitter_ns as f64 * 1e-9, "overrun": r.overrun });
        self.write("/sched/cycle", seq, t, t, &sched)?;
        if let Some(kinematics) = &mut self.kinematics {
            kinematics(&r.true_position[..n], &mut self.frames);
            let stamp = json!({ "sec": (EPOCH_NS + t) / 1_000_000_000, "nsec": (EPOCH_NS + t) % 1_000_000_000 });
            let transforms: Vec<Value> = self
                .frames
                .iter()
                .map(|f| {
                    json!({
                        "timestamp": stamp, "parent_frame_id": f.parent, "child_frame_id": f.child,
                        "translation": {"x": f.translation[0], "y": f.translation[1], "z": f.translation[2]},
                        "rotation": {"x": f.rotation[0], "y": f.rotation[1], "z": f.rotation[2], "w": f.rotation[3]},
                    })
                })
                .collect();
            self.write("/tf", seq, t, t, &json!({ "transforms": transforms }))?;
        }
        if (r.cycle + 1).is_multiple_of(self.flush_every) {
            // Closes the chunk: what a SIGKILL can lose is bounded by one simulated second.
            self.mcap.flush().map_err(|e| mcap_error(&self.path, e))?;
        }
        Ok(())
    }

    fn item(&mut self, item: &Item) -> Result<(), LogError> {
        let t = self.last_ns;
        match item {
            Item::Cycle(r) => self.cycle(r),
            Item::Summary(topic, v) => self.write(topic, 0, t, t, v),
            Item::End(e) => {
                let v = json!({ "wall_s": e.wall_s, "realtime_factor": e.realtime_factor, "slack_s": e.slack_s, "trajectory_fnv1a": e.trajectory_fnv1a });
                self.write("/run/end", 0, t, t, &v)
            }
        }
    }

    fn run(mut self, queue: Receiver<Item>) -> Result<ChannelCounts, LogError> {
        // The queue closes when the run ends, fails or unwinds: finish whatever happened.
        let mut result = Ok(());
        for item in queue {
            if result.is_ok() {
                result = self.item(&item);
            }
        }
        self.mcap.finish().map_err(|e| mcap_error(&self.path, e))?;
        result.map(|()| self.counts)
    }
}

/// The handle the run keeps: hand it cycles, finish it at the end.
pub struct Logger {
    queue: Option<SyncSender<Item>>,
    thread: Option<JoinHandle<Result<ChannelCounts, LogError>>>,
    path: PathBuf,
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
        if header.joint_names.len() > MAX_JOINTS {
            return Err(LogError(format!(
                "a log records at most {MAX_JOINTS} joints"
            )));
        }
        if header.channels.len() > MAX_CHANNELS {
            return Err(LogError(format!(
                "a log records at most {MAX_CHANNELS} logical channels"
            )));
        }
        let writer = Writer::open(path, header)?;
        let (queue, receiver) = sync_channel(QUEUE);
        let thread = std::thread::Builder::new()
            .name("xpdcs-log".into())
            .spawn(move || writer.run(receiver))
            .map_err(|e| LogError(format!("cannot start the logger thread: {e}")))?;
        Ok(Logger {
            queue: Some(queue),
            thread: Some(thread),
            path: path.to_path_buf(),
        })
    }

    fn send(&self, item: Item) -> Result<(), LogError> {
        let queue = self.queue.as_ref().expect("records come before finish");
        queue
            .send(item)
            .map_err(|_| LogError(format!("{}: the logger stopped", self.path.display())))
    }

    /// Hand one cycle to the logger (waits only if it is 8 simulated seconds behind).
    pub fn record(&self, record: &CycleRecord) -> Result<(), LogError> {
        self.send(Item::Cycle(*record))
    }

    /// Record one channel's (`/net/latency`) or one link direction's (`/net/links`)
    /// latency over the run, after the last cycle. The record's fields are those of the
    /// topic's schema ([`schema::LATENCY`], [`schema::LINKS`]).
    pub fn summary(
        &self,
        topic: &'static str,
        record: &impl serde::Serialize,
    ) -> Result<(), LogError> {
        if ![schema::LATENCY.0, schema::LINKS.0].contains(&topic) {
            return Err(LogError(format!("{topic} is not an end-of-run topic")));
        }
        let value = serde_json::to_value(record).map_err(|e| LogError(format!("{topic}: {e}")))?;
        self.send(Item::Summary(topic, value))
    }

    /// Record the end of the run (after the last cycle).
    pub fn end(&self, end: RunEnd) -> Result<(), LogError> {
        self.send(Item::End(end))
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
                .map_err(|_| LogError("the logger thread panicked".into()))?,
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
