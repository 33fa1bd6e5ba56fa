//! The two encodings of a log's messages, and decoding any message of a log into one JSON
//! shape: the readers (`report`, `export`, the tests) see the same values whichever encoding
//! the run chose.

use std::borrow::Cow;

use serde_json::Value;

use crate::proto;
use crate::schema::{self, FRAME_TRANSFORMS, STRING};

/// Why a message could not be encoded, or decoded, in its channel's encoding.
#[derive(Debug)]
pub(crate) enum CodecError {
    /// protobuf's encoder refused.
    Protobuf(prost::EncodeError),
    /// The bytes are not a protobuf message of the schema.
    NotProtobuf(prost::DecodeError),
    /// JSON could not hold or give the message.
    Json(serde_json::Error),
    /// Only `std_msgs/msg/String` is written in CDR.
    NotCdr,
    /// A string CDR's u32 length cannot count.
    TooLong(usize),
    /// A CDR string cut short before its header or its length.
    DamagedCdr(&'static str),
    /// A CDR encapsulation other than plain CDR.
    NotPlainCdr([u8; 2]),
    /// A CDR length beyond the bytes that are there.
    ShortCdr {
        /// The length the header states.
        length: usize,
        /// The bytes there are.
        available: usize,
    },
    /// A CDR string that is not UTF-8.
    NotUtf8(std::string::FromUtf8Error),
    /// A message type this build does not know.
    UnknownType(String),
}

impl std::fmt::Display for CodecError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CodecError::Protobuf(e) => write!(f, "{e}"),
            CodecError::NotProtobuf(e) => write!(f, "{e}"),
            CodecError::Json(e) => write!(f, "{e}"),
            CodecError::NotCdr => f.write_str("only std_msgs/msg/String is written in CDR"),
            CodecError::TooLong(bytes) => {
                write!(f, "a string of {bytes} bytes is beyond CDR's u32 length")
            }
            CodecError::DamagedCdr(what) => f.write_str(what),
            CodecError::NotPlainCdr([a, b]) => {
                write!(f, "not plain CDR (representation {a:02x}{b:02x})")
            }
            CodecError::ShortCdr { length, available } => {
                write!(f, "a string of {length} bytes in {available} bytes")
            }
            CodecError::NotUtf8(e) => write!(f, "not UTF-8: {e}"),
            CodecError::UnknownType(message) => {
                write!(f, "{message} is not a message type of the log")
            }
        }
    }
}

/// How a log's messages are encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Encoding {
    /// Binary and typed: the default (a third of JSON's payload; the file is 17 % smaller,
    /// MCAP's own framing being the rest).
    #[default]
    Protobuf,
    /// Human-readable, with a jsonschema per channel.
    Json,
    /// ROS 2's CDR, for the one ROS message of a log whichever encoding the run chose:
    /// `/robot_description` ([`schema::ROBOT_DESCRIPTION`]).
    Cdr,
}

impl Encoding {
    pub fn as_str(self) -> &'static str {
        match self {
            Encoding::Protobuf => "protobuf",
            Encoding::Json => "json",
            Encoding::Cdr => "cdr",
        }
    }

    /// The encoding a topic of this type is written in: the URDF is always CDR (see
    /// [`schema::ROBOT_DESCRIPTION`]).
    pub fn of(self, message: &str) -> Encoding {
        if message == STRING {
            Encoding::Cdr
        } else {
            self
        }
    }

    /// The MCAP schema encoding of its channels.
    pub fn schema_encoding(self) -> &'static str {
        match self {
            Encoding::Protobuf => "protobuf",
            Encoding::Json => "jsonschema",
            Encoding::Cdr => "ros2msg",
        }
    }
}

/// The MCAP schema record of a message type in an encoding: its data.
pub fn schema_data(message: &str, encoding: Encoding) -> Option<Cow<'static, [u8]>> {
    match encoding.of(message) {
        Encoding::Cdr => {
            (message == STRING).then_some(Cow::Borrowed(schema::STRING_ROS2MSG.as_bytes()))
        }
        Encoding::Json => schema::json_schema(message).map(|s| Cow::Owned(s.into_bytes())),
        Encoding::Protobuf if message == FRAME_TRANSFORMS => {
            use foxglove::Encode as _;
            foxglove::messages::FrameTransforms::get_schema().map(|s| Cow::Owned(s.data.into()))
        }
        Encoding::Protobuf => schema::protobuf_schema(message).map(Cow::Owned),
    }
}

/// Write `message` into `out` (cleared first).
pub(crate) fn encode<M>(
    message: &M,
    encoding: Encoding,
    out: &mut Vec<u8>,
) -> Result<(), CodecError>
where
    M: prost::Message + serde::Serialize,
{
    out.clear();
    match encoding {
        // A Vec grows as needed: encoding cannot run out of room.
        Encoding::Protobuf => message.encode(out).map_err(CodecError::Protobuf),
        Encoding::Json => serde_json::to_writer(&mut *out, message).map_err(CodecError::Json),
        Encoding::Cdr => Err(CodecError::NotCdr),
    }
}

/// CDR's encapsulation header for little-endian plain CDR, as ROS 2 writes it.
const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// A `std_msgs/msg/String` in CDR: the encapsulation header, then the string as a u32 length
/// that counts its terminating NUL, its bytes and the NUL.
pub(crate) fn encode_ros2_string(text: &str, out: &mut Vec<u8>) -> Result<(), CodecError> {
    let length = u32::try_from(text.len() + 1).map_err(|_| CodecError::TooLong(text.len()))?;
    out.clear();
    out.extend_from_slice(&CDR_LE);
    out.extend_from_slice(&length.to_le_bytes());
    out.extend_from_slice(text.as_bytes());
    out.push(0);
    Ok(())
}

/// The text of a CDR `std_msgs/msg/String`, either byte order, every length checked.
fn decode_ros2_string(data: &[u8]) -> Result<String, CodecError> {
    let (header, rest) = data
        .split_at_checked(4)
        .ok_or(CodecError::DamagedCdr("shorter than CDR's 4-byte header"))?;
    let little = match header[..2] {
        [0x00, 0x01] => true,
        [0x00, 0x00] => false,
        _ => return Err(CodecError::NotPlainCdr([header[0], header[1]])),
    };
    let (length, text) = rest
        .split_at_checked(4)
        .ok_or(CodecError::DamagedCdr("no length after the CDR header"))?;
    let length: [u8; 4] = length.try_into().expect("4 bytes");
    let length = if little {
        u32::from_le_bytes(length)
    } else {
        u32::from_be_bytes(length)
    } as usize;
    let text = text.get(..length).ok_or(CodecError::ShortCdr {
        length,
        available: text.len(),
    })?;
    let text = text.strip_suffix(&[0]).unwrap_or(text);
    String::from_utf8(text.to_vec()).map_err(CodecError::NotUtf8)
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
        ) -> Result<(), CodecError> {
            match message {
                $(concat!("xpdcs.", stringify!($name)) => {
                    let typed: proto::$name =
                        serde_json::from_value(value).map_err(CodecError::Json)?;
                    encode(&typed, encoding, out)
                })*
                _ => Err(CodecError::UnknownType(message.to_string())),
            }
        }

        fn decode_own(message: &str, data: &[u8]) -> Option<Result<Value, CodecError>> {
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

fn to_value<M: prost::Message + Default + serde::Serialize>(
    data: &[u8],
) -> Result<Value, CodecError> {
    let message = M::decode(data).map_err(CodecError::NotProtobuf)?;
    serde_json::to_value(&message).map_err(CodecError::Json)
}

/// A message of an MCAP log as JSON, from either encoding, by its channel's encoding and
/// schema name.
pub fn decode(message: &mcap::Message) -> Result<Value, crate::ReadError> {
    let channel = &message.channel;
    let fail =
        |e: &dyn std::fmt::Display| crate::ReadError::Content(format!("{}: {e}", channel.topic));
    match channel.message_encoding.as_str() {
        "json" => serde_json::from_slice(&message.data).map_err(|e| fail(&e)),
        "cdr" => {
            let name = channel.schema.as_ref().map_or("", |s| s.name.as_str());
            if name != STRING {
                return Err(fail(&format!("schema '{name}' in CDR is not {STRING}")));
            }
            decode_ros2_string(&message.data)
                .map(|data| serde_json::json!({ "data": data }))
                .map_err(|e| fail(&e))
        }
        "protobuf" => {
            let name = channel.schema.as_ref().map_or("", |s| s.name.as_str());
            if name == FRAME_TRANSFORMS {
                return to_value::<foxglove::messages::FrameTransforms>(&message.data)
                    .map_err(|e| fail(&e));
            }
            match decode_own(name, &message.data) {
                Some(decoded) => decoded.map_err(|e| fail(&e)),
                None => Err(fail(&format!(
                    "schema '{name}' is not one of this xpdcs's (a log of an older one? viewers decode it from the file's own schemas)"
                ))),
            }
        }
        other => Err(fail(&format!(
            "message encoding '{other}' is none of json, protobuf and cdr"
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bytes ROS 2 writes for `std_msgs/msg/String { data: "hi" }`, and back.
    #[test]
    fn a_ros2_string_is_cdr_as_ros2_writes_it() {
        let mut bytes = Vec::new();
        encode_ros2_string("hi", &mut bytes).unwrap();
        assert_eq!(bytes, [0, 1, 0, 0, 3, 0, 0, 0, b'h', b'i', 0]);
        assert_eq!(decode_ros2_string(&bytes).unwrap(), "hi");
        // Big-endian CDR, as another writer may choose.
        assert_eq!(
            decode_ros2_string(&[0, 0, 0, 0, 0, 0, 0, 3, b'h', b'i', 0]).unwrap(),
            "hi"
        );
    }

    /// Every length is checked against the bytes that are there.
    #[test]
    fn a_damaged_ros2_string_is_an_error() {
        for bad in [
            &[][..],
            &[0, 1, 0],
            &[0, 1, 0, 0, 9],
            &[0, 1, 0, 0, 255, 255, 255, 255, b'x'],
            &[0, 7, 0, 0, 1, 0, 0, 0, 0],
            &[0, 1, 0, 0, 2, 0, 0, 0, 0xff, 0],
        ] {
            assert!(decode_ros2_string(bad).is_err(), "{bad:?}");
        }
    }
}
