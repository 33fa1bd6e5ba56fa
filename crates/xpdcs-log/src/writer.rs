//! The logger thread: turns records into JSON messages on channels with jsonschemas.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender};

use serde_json::{Value, json};

use crate::records::{EstimatesRecord, MessageRecord, NONE, TickRecord};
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
}

/// Where used records go back to, to be filled again.
pub(crate) struct Returns {
    pub ticks: SyncSender<TickRecord>,
    pub estimates: SyncSender<EstimatesRecord>,
}

pub(crate) struct Writer {
    path: PathBuf,
    mcap: mcap::Writer<BufWriter<File>>,
    channels: Vec<(&'static str, u16)>,
    counts: ChannelCounts,
    joint_names: Vec<String>,
    kinematics: Option<Kinematics>,
    frames: Vec<FrameTransform>,
    flush_every: u64,
    /// Virtual time of the last record, for the end-of-run records.
    last_ns: u64,
    estimates: Option<(usize, String)>,
    /// Per logical channel: its label and the links of its route.
    logical: Vec<(String, Vec<String>)>,
    sequence: u32,
    returns: Returns,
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
        let file =
            File::create(path).map_err(|e| error(path, format!("cannot create the log: {e}")))?;
        let mut mcap = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(mcap::WriteOptions::DEFAULT_CHUNK_SIZE))
            .create(BufWriter::new(file))
            .map_err(|e| error(path, e))?;
        mcap.write_metadata(&mcap::records::Metadata {
            name: "xpdcs.run".into(),
            metadata: header.metadata,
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
        if header.estimates.is_some() {
            topics.push(schema::PARAMS);
        }
        if header.kinematics.is_some() {
            topics.push(schema::TF);
        }
        let mut channels = Vec::new();
        for (topic, name, json_schema) in topics {
            let schema = mcap
                .add_schema(name, "jsonschema", json_schema.as_bytes())
                .map_err(|e| error(path, e))?;
            let channel = mcap
                .add_channel(schema, topic, "json", &BTreeMap::new())
                .map_err(|e| error(path, e))?;
            channels.push((topic, channel));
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
            sequence: 0,
            returns,
        };
        let description = json!({ "data": header.robot_description });
        writer.write(schema::ROBOT_DESCRIPTION.0, 0, &description)?;
        Ok(writer)
    }

    /// One message at virtual time `t_ns` (its log and publish time).
    fn write(&mut self, topic: &str, t_ns: u64, value: &Value) -> Result<(), LogError> {
        let channel = self
            .channels
            .iter()
            .find(|(t, _)| *t == topic)
            .map(|(_, c)| *c)
            .ok_or_else(|| LogError(format!("{topic} is not a topic of this log")))?;
        let bytes = serde_json::to_vec(value).map_err(|e| error(&self.path, e))?;
        self.sequence = self.sequence.wrapping_add(1);
        self.mcap
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: self.sequence,
                    log_time: EPOCH_NS + t_ns,
                    publish_time: EPOCH_NS + t_ns,
                },
                &bytes,
            )
            .map_err(|e| error(&self.path, e))?;
        *self.counts.entry(topic.to_string()).or_insert(0) += 1;
        self.last_ns = self.last_ns.max(t_ns);
        Ok(())
    }

    fn by_joint(&self, values: impl Iterator<Item = Value>) -> Value {
        Value::Object(self.joint_names.iter().cloned().zip(values).collect())
    }

    fn tick(&mut self, r: &TickRecord) -> Result<(), LogError> {
        let t = r.t_ns;
        let numbers = |v: &[f64]| v.iter().map(|x| json!(x)).collect::<Vec<_>>();
        self.write(
            schema::JOINT_STATES.0,
            t,
            &json!({
                "cycle": r.cycle, "name": self.joint_names,
                "position": r.true_position, "velocity": r.true_velocity,
                "measured_position": r.measured_position, "measured_velocity": r.measured_velocity,
            }),
        )?;
        let reference = json!({
            "position": self.by_joint(numbers(&r.reference_position).into_iter()),
            "velocity": self.by_joint(numbers(&r.reference_velocity).into_iter()),
        });
        self.write(schema::REFERENCE.0, t, &reference)?;
        let tracking = self.by_joint(
            r.true_position
                .iter()
                .zip(&r.reference_position)
                .map(|(q, qd)| json!(q - qd)),
        );
        self.write(schema::TRACKING_ERROR.0, t, &tracking)?;
        let torque = json!({
            "commanded": self.by_joint(numbers(&r.commanded_torque).into_iter()),
            "applied": self.by_joint(numbers(&r.applied_torque).into_iter()),
            "command_cycle": self.by_joint(r.command_cycle.iter().map(|&c| if c == NONE { Value::Null } else { json!(c) })),
            "apply_delay_s": self.by_joint(r.command_delay_ns.iter().map(|&d| {
                if d == NONE { Value::Null } else { json!(d as f64 * 1e-9) }
            })),
        });
        self.write(schema::TORQUE.0, t, &torque)?;
        let sched = json!({
            "cycle": r.cycle, "commands_applied": r.commands_applied, "late_commands": r.late_commands,
            "release_jitter_s": r.jitter_ns as f64 * 1e-9, "overrun": r.overrun,
        });
        self.write(schema::CYCLE.0, t, &sched)?;
        if let Some(kinematics) = &mut self.kinematics {
            kinematics(&r.true_position, &mut self.frames);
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
            self.write(schema::TF.0, t, &json!({ "transforms": transforms }))?;
        }
        if (r.cycle + 1).is_multiple_of(self.flush_every) {
            // Closes the chunk: what a SIGKILL can lose is bounded by one simulated second.
            self.mcap.flush().map_err(|e| error(&self.path, e))?;
        }
        Ok(())
    }

    fn message(&mut self, m: &MessageRecord) -> Result<(), LogError> {
        let (label, links) = self.logical.get(m.channel as usize).ok_or_else(|| {
            LogError(format!(
                "a message of channel {} is not in the header",
                m.channel
            ))
        })?;
        let hops: Vec<Value> = (0..m.hops as usize)
            .map(|i| {
                json!({
                    "link": links.get(i).map_or("?", String::as_str),
                    "start_s": m.hop_start_ns[i] as f64 * 1e-9, "end_s": m.hop_end_ns[i] as f64 * 1e-9,
                    "host_s": f64::from(m.host_hop_ns[i]) * 1e-9,
                })
            })
            .collect();
        let value = json!({
            "channel": label, "seq": m.seq, "cycle": m.cycle,
            "sent_s": m.sent_ns as f64 * 1e-9, "delivered_s": m.delivered_ns as f64 * 1e-9,
            "emulated_s": m.delivered_ns.saturating_sub(m.sent_ns) as f64 * 1e-9,
            "host_s": m.host_ns as f64 * 1e-9, "hops": hops,
        });
        self.write(schema::MESSAGES.0, m.delivered_ns, &value)
    }

    fn estimates(&mut self, r: &EstimatesRecord) -> Result<(), LogError> {
        let layout = match &self.estimates {
            Some((_, layout)) => layout.clone(),
            None => return Err(LogError("estimates for a log without them".into())),
        };
        let value = json!({ "cycle": r.cycle, "layout": layout, "theta": r.values });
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
            Item::Message(_) | Item::Summary(..) => {}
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
        result.map(|()| self.counts)
    }
}
