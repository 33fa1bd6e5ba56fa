//! The two encodings of a log's messages, and decoding any message of a log into one JSON
//! shape: the readers (`report`, `export`, the tests) see the same values whichever encoding
//! the run chose.

use std::borrow::Cow;

use serde_json::Value;

use crate::proto;
use crate::schema::{self, FRAME_TRANSFORMS, STRING};

/// How a log's messages are encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Encoding {
    /// Binary and typed: the default (a third of JSON's payload; the file is 17 % smaller,
    /// MCAP's own framing being the rest).
    #[default]
    Protobuf,
    /// Human-readable, with a jsonschema per channel.
    Json,
}

impl Encoding {
    pub fn as_str(self) -> &'static str {
        match self {
            Encoding::Protobuf => "protobuf",
            Encoding::Json => "json",
        }
    }

    /// The encoding a topic of this type is written in: the URDF is always JSON (see
    /// [`schema::ROBOT_DESCRIPTION`]).
    pub fn of(self, message: &str) -> Encoding {
        if message == STRING {
            Encoding::Json
        } else {
            self
        }
    }

    /// The MCAP schema encoding of its channels.
    pub fn schema_encoding(self) -> &'static str {
        match self {
            Encoding::Protobuf => "protobuf",
            Encoding::Json => "jsonschema",
        }
    }
}

/// The MCAP schema record of a message type in an encoding: its data.
pub fn schema_data(message: &str, encoding: Encoding) -> Option<Cow<'static, [u8]>> {
    match encoding.of(message) {
        Encoding::Json => schema::json_schema(message).map(|s| Cow::Owned(s.into_bytes())),
        Encoding::Protobuf if message == FRAME_TRANSFORMS => {
            use foxglove::Encode as _;
            foxglove::messages::FrameTransforms::get_schema().map(|s| Cow::Owned(s.data.into()))
        }
        Encoding::Protobuf => schema::protobuf_schema(message).map(Cow::Owned),
    }
}

/// Write `message` into `out` (cleared first).
pub(crate) fn encode<M>(message: &M, encoding: Encoding, out: &mut Vec<u8>) -> Result<(), String>
where
    M: prost::Message + serde::Serialize,
{
    out.clear();
    match encoding {
        // A Vec grows as needed: encoding cannot run out of room.
        Encoding::Protobuf => message.encode(out).map_err(|e| e.to_string()),
        Encoding::Json => serde_json::to_writer(&mut *out, message).map_err(|e| e.to_string()),
    }
}

/// The project's own message types, by name: what converts a summary's JSON value into a
/// typed message, and a protobuf message back into JSON.
macro_rules! own_messages {
    ($($name:ident),* $(,)?) => {
        /// Encode a JSON value (a run summary's record) as the message type `message`.
        pub(crate) fn encode_value(
            message: &str,
            value: Value,
            encoding: Encoding,
            out: &mut Vec<u8>,
        ) -> Result<(), String> {
            match message {
                $(concat!("xpdcs.", stringify!($name)) => {
                    let typed: proto::$name = serde_json::from_value(value)
                        .map_err(|e| format!("{message}: {e}"))?;
                    encode(&typed, encoding, out)
                })*
                _ => Err(format!("{message} is not a message type of the log")),
            }
        }

        fn decode_own(message: &str, data: &[u8]) -> Option<Result<Value, String>> {
            match message {
                $(concat!("xpdcs.", stringify!($name)) => Some(to_value::<proto::$name>(data)),)*
                _ => None,
            }
        }
    };
}

own_messages!(
    JointStates,
    AnlctParams,
    Message,
    ChannelLatency,
    LinkUse,
    NodeUse,
    RunEnd,
    Fault,
    SafetyAction,
);

fn to_value<M: prost::Message + Default + serde::Serialize>(data: &[u8]) -> Result<Value, String> {
    let message = M::decode(data).map_err(|e| e.to_string())?;
    serde_json::to_value(&message).map_err(|e| e.to_string())
}

/// A message of an MCAP log as JSON, from either encoding, by its channel's encoding and
/// schema name.
pub fn decode(message: &mcap::Message) -> Result<Value, String> {
    let channel = &message.channel;
    let fail = |e: String| format!("{}: {e}", channel.topic);
    match channel.message_encoding.as_str() {
        "json" => serde_json::from_slice(&message.data).map_err(|e| fail(e.to_string())),
        "protobuf" => {
            let name = channel.schema.as_ref().map_or("", |s| s.name.as_str());
            if name == FRAME_TRANSFORMS {
                return to_value::<foxglove::messages::FrameTransforms>(&message.data)
                    .map_err(fail);
            }
            decode_own(name, &message.data)
                .unwrap_or_else(|| {
                    Err(format!(
                        "schema '{name}' is not one of this xpdcs's (a log of an older one? viewers decode it from the file's own schemas)"
                    ))
                })
                .map_err(fail)
        }
        other => Err(fail(format!(
            "message encoding '{other}' is neither json nor protobuf"
        ))),
    }
}
