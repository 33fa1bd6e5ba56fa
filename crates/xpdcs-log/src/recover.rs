//! A readable log from a broken one (`xpdcs recover`): a run killed with SIGKILL, or a disk
//! that filled, leaves its log without a summary or footer, and readers that start from the
//! summary (Python's `mcap` by default) then see no messages at all. Every complete record
//! before the first damaged or missing byte is kept: the run's metadata and attachments,
//! each schema and channel, and every message of every whole chunk (the logger closes a
//! chunk every four simulated seconds, or two wall seconds). They are written again as a finished file.

use std::collections::HashMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use mcap::read::{ChunkFlattener, Options};
use mcap::records::Record;

use crate::ReadError;

/// What a recovery kept, and where the original stopped being readable.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Recovered {
    pub messages: u64,
    /// The last message's log time, ns (0 without messages).
    pub last_log_time: u64,
    /// Why the original is not whole, or None if it was.
    pub damage: Option<String>,
}

/// `out` could not be written.
fn error(out: &Path, e: impl std::fmt::Display) -> ReadError {
    ReadError::Output {
        path: out.to_path_buf(),
        reason: e.to_string(),
    }
}

/// Write to `out` every complete record of the log `bytes`.
pub fn recover(bytes: &[u8], out: &Path) -> Result<Recovered, ReadError> {
    let (readable, damage) = match crate::check::check(bytes) {
        Ok(_) => (bytes, None),
        // Records before the offset are whole: the walk checked each length and CRC.
        Err(c) if c.offset >= 8 => (&bytes[..c.offset as usize], Some(c.to_string())),
        Err(c) => return Err(ReadError::Corrupt(c)),
    };
    let partial = crate::writer::partial_path(out);
    let file = File::options()
        .write(true)
        .create_new(true)
        .open(&partial)
        .map_err(|e| error(out, format!("cannot create the file: {e}")))?;
    let written =
        crate::check::contained(|| write(readable, BufWriter::new(file), out)).unwrap_or_else(Err);
    let recovered = match written {
        Ok(mut r) => {
            r.damage = damage;
            r
        }
        Err(e) => {
            let _ = std::fs::remove_file(&partial);
            return Err(e);
        }
    };
    std::fs::rename(&partial, out).map_err(|e| {
        let _ = std::fs::remove_file(&partial);
        error(out, e)
    })?;
    Ok(recovered)
}

fn write(readable: &[u8], file: BufWriter<File>, out: &Path) -> Result<Recovered, ReadError> {
    let written = |e: mcap::McapError| error(out, e);
    let mut writer = mcap::WriteOptions::new()
        .library(crate::LIBRARY)
        .compression(Some(mcap::Compression::Zstd))
        .create(file)
        .map_err(written)?;
    let mut schemas: HashMap<u16, u16> = HashMap::new();
    let mut channels: HashMap<u16, u16> = HashMap::new();
    let mut recovered = Recovered {
        messages: 0,
        last_log_time: 0,
        damage: None,
    };
    // The readable part ends at a record boundary but has no end magic.
    let records = ChunkFlattener::new_with_options(
        readable,
        Options::IgnoreEndMagic | Options::ValidateChunkCrcs,
    )
    .map_err(|e| ReadError::Content(e.to_string()))?;
    for record in records {
        // The end of the readable part: whatever follows was never whole.
        let Ok(record) = record else { break };
        match record {
            Record::Schema { header, data } => {
                let id = writer
                    .add_schema(&header.name, &header.encoding, &data)
                    .map_err(written)?;
                schemas.insert(header.id, id);
            }
            Record::Channel(c) => {
                let schema = match c.schema_id {
                    0 => 0,
                    s => *schemas
                        .get(&s)
                        .ok_or_else(|| ReadError::Content("a channel before its schema".into()))?,
                };
                let id = writer
                    .add_channel(schema, &c.topic, &c.message_encoding, &c.metadata)
                    .map_err(written)?;
                channels.insert(c.id, id);
            }
            Record::Message { header, data } => {
                let Some(&channel_id) = channels.get(&header.channel_id) else {
                    continue;
                };
                let header = mcap::records::MessageHeader {
                    channel_id,
                    ..header
                };
                writer
                    .write_to_known_channel(&header, &data)
                    .map_err(written)?;
                recovered.messages += 1;
                recovered.last_log_time = recovered.last_log_time.max(header.log_time);
            }
            Record::Attachment { header, data, .. } => writer
                .attach(&mcap::Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data,
                })
                .map_err(written)?,
            Record::Metadata(m) => writer.write_metadata(&m).map_err(written)?,
            // The summary and indexes are rebuilt by the writer.
            _ => {}
        }
    }
    writer.finish().map_err(written)?;
    // Flushed here, so that a full disk is this call's error and not a silent drop's.
    writer
        .into_inner()
        .into_inner()
        .map_err(|e| error(out, e.error()))?
        .sync_all()
        .map_err(|e| error(out, e))?;
    Ok(recovered)
}
