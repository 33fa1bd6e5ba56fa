//! The topics of a run log and their message types: one place for the writer (this crate),
//! the readers (`xpdcs report`, `export`) and the independent check in CI. The project's own
//! types are defined once, in `proto/xpdcs.proto`; their jsonschemas (for
//! `--log-encoding json`) are derived from it here.

use serde_json::{Map, Value, json};

/// A topic: (name, fully qualified message type).
pub type Topic = (&'static str, &'static str);

/// Per sampling instant: joint states, reference, tracking error, torques and schedule.
pub const JOINT_STATES: Topic = ("/joint_states", "xpdcs.JointStates");
/// Each URDF link in its parent's frame, for a 3-D panel.
pub const TF: Topic = ("/tf", FRAME_TRANSFORMS);
/// Transforms of frames welded to their parent, once at the first sample.
pub const TF_STATIC: Topic = ("/tf_static", FRAME_TRANSFORMS);
pub const PARAMS: Topic = ("/anlct/params", "xpdcs.AnlctParams");
pub const MESSAGES: Topic = ("/net/messages", "xpdcs.Message");
pub const LATENCY: Topic = ("/net/latency", "xpdcs.ChannelLatency");
pub const LINKS: Topic = ("/net/links", "xpdcs.LinkUse");
pub const NODES: Topic = ("/net/nodes", "xpdcs.NodeUse");
pub const RUN_END: Topic = ("/run/end", "xpdcs.RunEnd");
/// The URDF, once, as ROS 2 writes it (a CDR `std_msgs/msg/String`) in every log: the one
/// form that Rerun's URDF loader reads (a topic named `robot_description`, schema
/// `std_msgs/msg/String` in `ros2msg`), and that Foxglove's and Lichtblick's URDF layer
/// (`/robot_description`, `std_msgs/String` or `std_msgs/msg/String`) and PlotJuggler decode.
pub const ROBOT_DESCRIPTION: Topic = ("/robot_description", STRING);
pub const FAULTS: Topic = ("/faults", "xpdcs.Fault");
pub const SAFETY: Topic = ("/safety", "xpdcs.SafetyAction");

/// `/joint_states`' channel metadata: the logical channels of `latency_s`, in order,
/// comma-separated.
pub const LATENCY_CHANNELS: &str = "latency_channels";

/// Foxglove's well-known transform list.
pub const FRAME_TRANSFORMS: &str = "foxglove.FrameTransforms";
/// ROS 2's string message.
pub const STRING: &str = "std_msgs/msg/String";
/// Its ROS 2 message definition: the `ros2msg` schema record.
pub const STRING_ROS2MSG: &str = "string data\n";

/// Topics written at the end of a run from its summary, each message at its own instant.
pub const EVENTS: [Topic; 2] = [FAULTS, SAFETY];

/// The topics written once at the end of a run, from the run's summary.
pub const END_OF_RUN: [Topic; 4] = [LATENCY, LINKS, NODES, RUN_END];

/// foxglove.FrameTransforms in its JSON form, as Foxglove publishes it.
const FRAME_TRANSFORMS_JSON: &str = r#"{"type":"object","properties":{"transforms":{"type":"array","items":{"type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}},"required":["sec","nsec"]},"parent_frame_id":{"type":"string"},"child_frame_id":{"type":"string"},"translation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}},"required":["x","y","z"]},"rotation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}},"required":["x","y","z","w"]}},"required":["timestamp","parent_frame_id","child_frame_id","translation","rotation"]}}},"required":["transforms"]}"#;

/// The jsonschema of a message type as the JSON encoding writes it, or `None` for a type
/// that is not one of the log's.
pub fn json_schema(message: &str) -> Option<String> {
    match message {
        FRAME_TRANSFORMS => Some(FRAME_TRANSFORMS_JSON.to_string()),
        _ => {
            let name = message.strip_prefix("xpdcs.")?;
            let files = descriptors();
            let file = files.file.first()?;
            let index = file.message_type.iter().position(|m| m.name() == name)?;
            Some(Derive { file }.message(index).to_string())
        }
    }
}

/// The protobuf schema of one of the project's message types: `proto/xpdcs.proto`'s
/// descriptor set cut down to that type and the types it uses, comments kept, so that each
/// channel's schema record carries what it needs (the whole file is 16 kB, and a log
/// stores every schema twice). `None` for a type that is not one of the log's.
pub fn protobuf_schema(message: &str) -> Option<Vec<u8>> {
    const MESSAGE_TYPE: i32 = 4; // FileDescriptorProto.message_type
    let name = message.strip_prefix("xpdcs.")?;
    let mut files = descriptors();
    let file = files.file.first_mut()?;
    let index = |name: &str| file.message_type.iter().position(|m| m.name() == name);
    // The type and, transitively, the message types of its fields.
    let mut keep = vec![index(name)?];
    let mut at = 0;
    while at < keep.len() {
        for field in &file.message_type[keep[at]].field {
            let used = field.type_name().rsplit('.').next().and_then(index);
            if let Some(i) = used.filter(|i| !keep.contains(i)) {
                keep.push(i);
            }
        }
        at += 1;
    }
    keep.sort_unstable();
    // Comments are located by path: renumber those of kept messages, drop the others'.
    if let Some(info) = file.source_code_info.as_mut() {
        info.location.retain_mut(|l| match l.path.as_slice() {
            [MESSAGE_TYPE, i, ..] => match keep.iter().position(|k| *k as i32 == *i) {
                Some(new) => {
                    l.path[1] = new as i32;
                    true
                }
                None => false,
            },
            _ => true,
        });
    }
    let all = std::mem::take(&mut file.message_type);
    file.message_type = all
        .into_iter()
        .enumerate()
        .filter(|(i, _)| keep.contains(i))
        .map(|(_, m)| m)
        .collect();
    Some(prost::Message::encode_to_vec(&files))
}

fn descriptors() -> prost_types::FileDescriptorSet {
    prost::Message::decode(crate::proto::DESCRIPTORS).expect("the build wrote a descriptor set")
}

/// Builds jsonschemas from `proto/xpdcs.proto`'s descriptor, with its comments as
/// descriptions.
struct Derive<'a> {
    file: &'a prost_types::FileDescriptorProto,
}

impl Derive<'_> {
    /// The comment above the element at `path` of the file (descriptor.proto's numbering).
    fn comment(&self, path: &[i32]) -> Option<String> {
        let info = self.file.source_code_info.as_ref()?;
        let location = info.location.iter().find(|l| l.path == path)?;
        let text = location.leading_comments().trim();
        (!text.is_empty()).then(|| text.split_whitespace().collect::<Vec<_>>().join(" "))
    }

    fn message(&self, index: usize) -> Value {
        use prost_types::field_descriptor_proto::{Label, Type};
        const MESSAGE_TYPE: i32 = 4; // FileDescriptorProto.message_type
        const FIELD: i32 = 2; // DescriptorProto.field
        let message = &self.file.message_type[index];
        let mut properties = Map::new();
        let mut required = Vec::new();
        for (i, field) in message.field.iter().enumerate() {
            let scalar = |t: &str| json!({ "type": t });
            let mut schema = match field.r#type() {
                // A non-finite number is null in JSON.
                Type::Double | Type::Float => json!({ "type": ["number", "null"] }),
                Type::Bool => scalar("boolean"),
                Type::String => scalar("string"),
                Type::Message => {
                    let name = field.type_name().rsplit('.').next().unwrap_or_default();
                    let nested = self
                        .file
                        .message_type
                        .iter()
                        .position(|m| m.name() == name)
                        .expect("message fields name a message of the file");
                    let mut nested = self.message(nested);
                    if field.label() != Label::Repeated {
                        // Absent: null.
                        nested["type"] = json!(["object", "null"]);
                    }
                    nested
                }
                _ => scalar("integer"),
            };
            if field.proto3_optional() && field.r#type() != Type::Message {
                let t = schema["type"].clone();
                let mut types = match t {
                    Value::Array(v) => v,
                    other => vec![other],
                };
                if !types.contains(&json!("null")) {
                    types.push(json!("null"));
                }
                schema["type"] = Value::Array(types);
            }
            if field.label() == Label::Repeated {
                schema = json!({ "type": "array", "items": schema });
            }
            let path = [MESSAGE_TYPE, index as i32, FIELD, i as i32];
            if let Some(text) = self.comment(&path) {
                schema["description"] = json!(text);
            }
            properties.insert(field.name().to_string(), schema);
            required.push(json!(field.name()));
        }
        let mut schema = json!({
            "type": "object",
            "properties": properties,
            "required": required,
            "additionalProperties": false,
        });
        if let Some(text) = self.comment(&[MESSAGE_TYPE, index as i32]) {
            schema["description"] = json!(text);
        }
        schema
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_has_a_json_schema_with_its_comments() {
        let topics = [
            JOINT_STATES,
            TF,
            TF_STATIC,
            PARAMS,
            MESSAGES,
            LATENCY,
            LINKS,
            NODES,
            RUN_END,
            FAULTS,
            SAFETY,
        ];
        // ROBOT_DESCRIPTION is CDR in every log: its schema is ros2msg, not jsonschema.
        for (topic, message) in topics {
            let schema = json_schema(message).unwrap_or_else(|| panic!("{topic}: no schema"));
            let v: Value = serde_json::from_str(&schema).unwrap();
            assert_eq!(v["type"], "object", "{topic}");
        }
        let states: Value = serde_json::from_str(&json_schema(JOINT_STATES.1).unwrap()).unwrap();
        assert_eq!(
            states["properties"]["position"]["description"],
            "True joint positions, rad."
        );
        assert_eq!(states["properties"]["position"]["type"], "array");
        let end: Value = serde_json::from_str(&json_schema(RUN_END.1).unwrap()).unwrap();
        assert_eq!(
            end["properties"]["slack_s"]["type"],
            json!(["number", "null"])
        );
        assert_eq!(
            end["properties"]["deadlock"]["type"],
            json!(["object", "null"])
        );
        assert_eq!(end["properties"]["apply_s"]["items"]["type"], "object");
        assert!(json_schema("xpdcs.Nothing").is_none());
    }

    #[test]
    fn a_protobuf_schema_holds_its_type_and_the_types_it_uses() {
        let names = |bytes: Vec<u8>| -> Vec<String> {
            let set: prost_types::FileDescriptorSet = prost::Message::decode(&bytes[..]).unwrap();
            set.file[0]
                .message_type
                .iter()
                .map(|m| m.name().to_string())
                .collect()
        };
        assert_eq!(
            names(protobuf_schema(JOINT_STATES.1).unwrap()),
            ["JointStates"]
        );
        assert_eq!(
            names(protobuf_schema(MESSAGES.1).unwrap()),
            ["Hop", "Message"]
        );
        let end = names(protobuf_schema(RUN_END.1).unwrap());
        for used in [
            "RunEnd",
            "Deadlock",
            "Wait",
            "ApplyDelay",
            "FaultRecord",
            "SafetyAction",
        ] {
            assert!(end.iter().any(|n| n == used), "{used} in {end:?}");
        }
        assert_eq!(end.len(), 6);
        // Comments stay with their messages.
        let set: prost_types::FileDescriptorSet =
            prost::Message::decode(&protobuf_schema(MESSAGES.1).unwrap()[..]).unwrap();
        let file = &set.file[0];
        let hop = file
            .message_type
            .iter()
            .position(|m| m.name() == "Hop")
            .unwrap();
        let comment = file
            .source_code_info
            .as_ref()
            .unwrap()
            .location
            .iter()
            .find(|l| l.path == [4, hop as i32, 2, 0]);
        assert_eq!(
            comment.unwrap().leading_comments().trim(),
            "The link direction, \"node->node\"."
        );
        assert!(protobuf_schema("xpdcs.Nothing").is_none());
    }
}
