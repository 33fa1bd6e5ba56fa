//! The project's own message types, generated from `proto/xpdcs.proto` at build time.
#![allow(missing_debug_implementations)]

include!(concat!(env!("OUT_DIR"), "/xpdcs.rs"));

/// `proto/xpdcs.proto` as a serialized `google.protobuf.FileDescriptorSet` with its comments:
/// the schema data of every protobuf channel of the project's own messages.
pub const DESCRIPTORS: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/xpdcs.descriptors.bin"));
