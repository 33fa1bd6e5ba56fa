//! The logger thread: turns records into JSON messages on channels with jsonschemas.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender};

use serde_json::{Value, json};

use crate::records::{EstimatesRecord, MAX_HOPS, MessageRecord, NONE, TickRecord};
use crate::schema::{self, Topic};
use crate::{ChannelCounts, EPOCH_NS, FrameTransform, Kinematics, LogError, LogHeader};

/// What travels to the logger thread.
#[derive(Debug)]
pub(crate) enum Item {
    Tick(TickRecord),
    Message(MessageRecord),
    Estimates(EstimatesRecord),
    /// An end-of-run record, already serialized.
    Summary(&'static str, Value),
    /// A message of one of [`schema::EVENTS`] at its own instant, ns.
    Event(&'static str, u64, Value),
}

/// Where used records go back to, to be filled again.
pub(crate) struct Returns {
    pub ticks: SyncSender<TickRecord>,
    pub estimates: SyncSender<EstimatesRecord>,
}

pub(crate) struct Writer {
    path: PathBuf,
    /// Where the log is written until it is finished, then renamed to `path`: a reader never
    /// sees half a file there, and two runs with one `--out` leave one whole log.
    partial: PathBuf,
    mcap: mcap::Writer<BufWriter<File>>,
    channels: Vec<(&'static str, u16)>,
    counts: BTreeMap<&'static str, u64>,
    buffer: Vec<u8>,
    joint_names: Vec<String>,
    kinematics: Option<Kinematics>,
    frames: Vec<FrameTransform>,
    flush_every: u64,
    selection: crate::selection::Selection,
    /// Virtual time of the last record, for the end-of-run records.
    last_ns: u64,
    estimates: Option<(usize, String)>,
    /// Per logical channel: its label and the links of its route.
    logical: Vec<(String, Vec<String>)>,
    sequence: u32,
    returns: Returns,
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
    LogError(format!("{}: {e}", path.display()))
}

impl Writer {
    pub(crate) fn open(
        path: &Path,
        header: LogHeader,
        returns: Returns,
    ) -> Result<Writer, LogError> {
        let partial = partial_path(path);
        let file = File::options()
            .write(true)
            .create_new(true)
            .open(&partial)
            .map_err(|e| error(path, format!("cannot create the log: {e}")))?;
        let mut mcap = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(mcap::WriteOptions::DEFAULT_CHUNK_SIZE))
            .create(BufWriter::new(file))
            .map_err(|e| error(path, e))?;
        let mut metadata = header.metadata;
        let (topics, every) = header.selection.describe();
        metadata.insert("log_topics".into(), topics);
        metadata.insert("log_every".into(), every);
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
            schema::REFERENCE,
            schema::TRACKING_ERROR,
            schema::TORQUE,
            schema::CYCLE,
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
        let mut channels = Vec::new();
        topics.retain(|(topic, _, _)| header.selection.has(topic));
        for (topic, name, json_schema) in topics {
            let schema = mcap
                .add_schema(name, "jsonschema", json_schema.as_bytes())
                .map_err(|e| error(path, e))?;
            // ANLCT's layout once, in its channel's metadata, not in each of its messages.
            let metadata: BTreeMap<String, String> = match &header.estimates {
                Some((_, layout)) if topic == schema::PARAMS.0 => {
                    BTreeMap::from([("layout".to_string(), layout.clone())])
                }
                _ => BTreeMap::new(),
            };
            let channel = mcap
                .add_channel(schema, topic, "json", &metadata)
                .map_err(|e| error(path, e))?;
            channels.push((topic, channel));
        }
        let mut writer = Writer {
            path: path.to_path_buf(),
            partial,
            mcap,
            channels,
            counts: BTreeMap::new(),
            buffer: Vec::with_capacity(4096),
            joint_names: header.joint_names,
            kinematics: header.kinematics,
            frames: Vec::new(),
            flush_every: header.rate_hz.round().max(1.0) as u64,
            selection: header.selection,
            last_ns: 0,
            estimates: header.estimates,
            logical: header.channels,
            sequence: 0,
            returns,
        };
        let description = json!({ "data": header.robot_description });
        writer.write(schema::ROBOT_DESCRIPTION.0, 0, &description)?;
        Ok(writer)
    }

    /// One message at virtual time `t_ns` (its log and publish time).
    fn write(
        &mut self,
        topic: &'static str,
        t_ns: u64,
        value: &impl serde::Serialize,
    ) -> Result<(), LogError> {
        // One buffer for every message: serialization allocates nothing once it has grown.
        let mut bytes = std::mem::take(&mut self.buffer);
        let written = serialize(&mut bytes, topic, t_ns, value)
            .map_err(|e| error(&self.path, e))
            .and_then(|()| self.write_bytes(topic, t_ns, &bytes));
        self.buffer = bytes;
        written
    }

    /// One message already serialized.
    fn write_bytes(
        &mut self,
        topic: &'static str,
        t_ns: u64,
        bytes: &[u8],
    ) -> Result<(), LogError> {
        let channel = self
            .channels
            .iter()
            .find(|(t, _)| *t == topic)
            .map(|(_, c)| *c)
            .ok_or_else(|| LogError(format!("{topic} is not a topic of this log")))?;
        self.sequence = self.sequence.wrapping_add(1);
        self.mcap
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: self.sequence,
                    log_time: EPOCH_NS + t_ns,
                    publish_time: EPOCH_NS + t_ns,
                },
                bytes,
            )
            .map_err(|e| error(&self.path, e))?;
        *self.counts.entry(topic).or_insert(0) += 1;
        self.last_ns = self.last_ns.max(t_ns);
        Ok(())
    }

    fn tick(&mut self, r: &TickRecord) -> Result<(), LogError> {
        use serde::Serialize;
        let t = r.t_ns;
        let names = std::mem::take(&mut self.joint_names);
        let by = |values| ByJoint {
            names: &names,
            values,
        };
        #[derive(Serialize)]
        struct JointStates<'a> {
            cycle: u64,
            name: &'a [String],
            position: &'a [f64],
            velocity: &'a [f64],
            measured_position: &'a [f64],
            measured_velocity: &'a [f64],
        }
        #[derive(Serialize)]
        struct Pair<'a> {
            position: ByJoint<'a>,
            velocity: ByJoint<'a>,
        }
        #[derive(Serialize)]
        struct Torque<'a> {
            commanded: ByJoint<'a>,
            applied: ByJoint<'a>,
            command_cycle: ByJoint<'a>,
            apply_delay_s: ByJoint<'a>,
        }
        #[derive(Serialize)]
        struct Cycle {
            cycle: u64,
            commands_applied: u32,
            late_commands: u32,
            release_jitter_s: f64,
            overrun: bool,
        }
        let keep = |topic: &str| self.selection.keeps(topic, r.cycle);
        let wanted = [
            keep(schema::JOINT_STATES.0),
            keep(schema::REFERENCE.0),
            keep(schema::TRACKING_ERROR.0),
            keep(schema::TORQUE.0),
            keep(schema::CYCLE.0),
        ];
        let result = (|| {
            if wanted[0] {
                self.write(
                    schema::JOINT_STATES.0,
                    t,
                    &JointStates {
                        cycle: r.cycle,
                        name: &names,
                        position: &r.true_position,
                        velocity: &r.true_velocity,
                        measured_position: &r.measured_position,
                        measured_velocity: &r.measured_velocity,
                    },
                )?;
            }
            if wanted[1] {
                let reference = Pair {
                    position: by(Values::Plain(&r.reference_position)),
                    velocity: by(Values::Plain(&r.reference_velocity)),
                };
                self.write(schema::REFERENCE.0, t, &reference)?;
            }
            if wanted[2] {
                let tracking = by(Values::Difference(&r.true_position, &r.reference_position));
                self.write(schema::TRACKING_ERROR.0, t, &tracking)?;
            }
            if wanted[3] {
                let torque = Torque {
                    commanded: by(Values::Plain(&r.commanded_torque)),
                    applied: by(Values::Plain(&r.applied_torque)),
                    command_cycle: by(Values::Count(&r.command_cycle)),
                    apply_delay_s: by(Values::Seconds(&r.command_delay_ns)),
                };
                self.write(schema::TORQUE.0, t, &torque)?;
            }
            if wanted[4] {
                let sched = Cycle {
                    cycle: r.cycle,
                    commands_applied: r.commands_applied,
                    late_commands: r.late_commands,
                    release_jitter_s: r.jitter_ns as f64 * 1e-9,
                    overrun: r.overrun,
                };
                self.write(schema::CYCLE.0, t, &sched)?;
            }
            Ok(())
        })();
        self.joint_names = names;
        result?;
        let moving = self.selection.keeps(schema::TF.0, r.cycle);
        if let Some(kinematics) = self.kinematics.as_mut().filter(|_| moving || r.cycle == 0) {
            kinematics(&r.true_position, &mut self.frames);
            let stamp = json!({ "sec": (EPOCH_NS + t) / 1_000_000_000, "nsec": (EPOCH_NS + t) % 1_000_000_000 });
            let transforms = |frames: &[FrameTransform], fixed: bool| -> Vec<Value> {
                frames
                    .iter()
                    .filter(|f| f.fixed == fixed)
                    .map(|f| {
                        json!({
                            "timestamp": stamp, "parent_frame_id": f.parent, "child_frame_id": f.child,
                            "translation": {"x": f.translation[0], "y": f.translation[1], "z": f.translation[2]},
                            "rotation": {"x": f.rotation[0], "y": f.rotation[1], "z": f.rotation[2], "w": f.rotation[3]},
                        })
                    })
                    .collect()
            };
            // A frame welded to its parent is published once, at the first sample.
            if r.cycle == 0 {
                let fixed = transforms(&self.frames, true);
                if !fixed.is_empty() {
                    self.write(schema::TF_STATIC.0, t, &json!({ "transforms": fixed }))?;
                }
            }
            if moving {
                let frames = transforms(&self.frames, false);
                self.write(schema::TF.0, t, &json!({ "transforms": frames }))?;
            }
        }
        if (r.cycle + 1).is_multiple_of(self.flush_every) {
            // Closes the chunk: what a SIGKILL can lose is bounded by one simulated second.
            self.mcap.flush().map_err(|e| error(&self.path, e))?;
        }
        Ok(())
    }

    fn message(&mut self, m: &MessageRecord) -> Result<(), LogError> {
        #[derive(serde::Serialize)]
        struct Hop<'a> {
            link: &'a str,
            start_s: f64,
            end_s: f64,
            host_s: f64,
        }
        #[derive(serde::Serialize)]
        struct Message<'a> {
            channel: &'a str,
            seq: u64,
            cycle: u64,
            sent_s: f64,
            delivered_s: f64,
            emulated_s: f64,
            host_s: f64,
            hops: &'a [Hop<'a>],
        }
        if !self.selection.keeps(schema::MESSAGES.0, m.cycle) {
            return Ok(());
        }
        let (label, links) = self.logical.get(m.channel as usize).ok_or_else(|| {
            LogError(format!(
                "a message of channel {} is not in the header",
                m.channel
            ))
        })?;
        let hops = m.hops as usize;
        if hops > MAX_HOPS || hops > links.len() {
            return Err(LogError(format!("a message of {label} with {hops} hops")));
        }
        let seconds = |ns: u64| ns as f64 * 1e-9;
        let mut hop = [const {
            Hop {
                link: "",
                start_s: 0.0,
                end_s: 0.0,
                host_s: 0.0,
            }
        }; MAX_HOPS];
        for i in 0..hops {
            hop[i] = Hop {
                link: &links[i],
                start_s: seconds(m.hop_start_ns[i]),
                end_s: seconds(m.hop_end_ns[i]),
                host_s: f64::from(m.host_hop_ns[i]) * 1e-9,
            };
        }
        let value = Message {
            channel: label,
            seq: m.seq,
            cycle: m.cycle,
            sent_s: seconds(m.sent_ns),
            delivered_s: seconds(m.delivered_ns),
            emulated_s: seconds(m.delivered_ns.saturating_sub(m.sent_ns)),
            host_s: seconds(m.host_ns),
            hops: &hop[..hops],
        };
        // The record borrows the header's labels: serialize it into the buffer taken out.
        let mut bytes = std::mem::take(&mut self.buffer);
        serialize(&mut bytes, schema::MESSAGES.0, m.delivered_ns, &value)
            .map_err(|e| error(&self.path, e))?;
        let written = self.write_bytes(schema::MESSAGES.0, m.delivered_ns, &bytes);
        self.buffer = bytes;
        written
    }

    fn estimates(&mut self, r: &EstimatesRecord) -> Result<(), LogError> {
        if self.estimates.is_none() {
            return Err(LogError("estimates for a log without them".into()));
        }
        if !self.selection.keeps(schema::PARAMS.0, r.cycle) {
            return Ok(());
        }
        #[derive(serde::Serialize)]
        struct Params<'a> {
            cycle: u64,
            theta: &'a [f64],
        }
        let value = Params {
            cycle: r.cycle,
            theta: &r.values,
        };
        self.write(schema::PARAMS.0, r.t_ns, &value)
    }

    fn write_item(&mut self, item: &Item) -> Result<(), LogError> {
        match item {
            Item::Tick(r) => self.tick(r),
            Item::Message(m) => self.message(m),
            Item::Estimates(r) => self.estimates(r),
            Item::Summary(topic, v) => {
                let t = self.last_ns;
                self.write(topic, t, v)
            }
            Item::Event(topic, t_ns, v) => self.write(topic, *t_ns, v),
        }
    }

    /// Hand a record back to be filled again (the pool may be full at the end: dropping it
    /// then is fine).
    fn recycle(&self, item: Item) {
        match item {
            Item::Tick(r) => {
                let _ = self.returns.ticks.try_send(r);
            }
            Item::Estimates(r) => {
                let _ = self.returns.estimates.try_send(r);
            }
            Item::Message(_) | Item::Summary(..) | Item::Event(..) => {}
        }
    }

    pub(crate) fn run(mut self, queue: Receiver<Item>) -> Result<ChannelCounts, LogError> {
        // The queue closes when the run ends, fails or unwinds: finish whatever happened.
        // After an error, records still go back, so the run never waits for one in vain.
        let mut result = Ok(());
        for item in queue {
            if result.is_ok() {
                result = self.write_item(&item);
            }
            self.recycle(item);
        }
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

/// Per-joint values of a tick, as they are written.
#[derive(Clone, Copy)]
enum Values<'a> {
    Plain(&'a [f64]),
    /// a - b
    Difference(&'a [f64], &'a [f64]),
    /// A count, null for [`NONE`].
    Count(&'a [u64]),
    /// ns as s, null for [`NONE`].
    Seconds(&'a [u64]),
}

/// An object with one entry per joint name, serialized without building a map.
struct ByJoint<'a> {
    names: &'a [String],
    values: Values<'a>,
}

impl serde::Serialize for ByJoint<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = s.serialize_map(Some(self.names.len()))?;
        for (j, name) in self.names.iter().enumerate() {
            let none = |v: u64| v == NONE;
            match self.values {
                Values::Plain(v) => map.serialize_entry(name, &v[j])?,
                Values::Difference(a, b) => map.serialize_entry(name, &(a[j] - b[j]))?,
                Values::Count(v) => map.serialize_entry(name, &(!none(v[j])).then_some(v[j]))?,
                Values::Seconds(v) => {
                    map.serialize_entry(name, &(!none(v[j])).then(|| v[j] as f64 * 1e-9))?
                }
            }
        }
        map.end()
    }
}

/// Serialize `value` (a JSON object) into `bytes`. The project's own topics get a leading
/// `timestamp`, the message's virtual time in s from the first sample, which plotting tools
/// can take as the time axis; the well-known schemas (`foxglove.FrameTransforms`,
/// `std_msgs/String`) are written as their schemas define them.
fn serialize(
    bytes: &mut Vec<u8>,
    topic: &str,
    t_ns: u64,
    value: &impl serde::Serialize,
) -> Result<(), serde_json::Error> {
    use std::io::Write as _;
    bytes.clear();
    if schema::WELL_KNOWN.contains(&topic) {
        return serde_json::to_writer(&mut *bytes, value);
    }
    // The exact decimal of the integer nanoseconds: no rounding through a float.
    let _ = write!(
        bytes,
        "{{\"timestamp\":{}.{:09}",
        t_ns / 1_000_000_000,
        t_ns % 1_000_000_000
    );
    let at = bytes.len();
    serde_json::to_writer(&mut *bytes, value)?;
    match &bytes[at..] {
        b"{}" => {
            bytes.truncate(at);
            bytes.push(b'}');
        }
        [b'{', ..] => bytes[at] = b',',
        _ => {
            return Err(serde::ser::Error::custom(format!(
                "a message of {topic} is not a JSON object"
            )));
        }
    }
    Ok(())
}
