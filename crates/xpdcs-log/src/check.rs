//! A structural check of an MCAP file before any reader trusts it.
//!
//! Readers of the format may assume what a writer guarantees: that a record's length fits
//! the file, that a chunk's stated size is its size, that CRCs match. A damaged or crafted
//! file breaks those assumptions, and a reader then panics or asks for terabytes. This walk
//! checks every length against the bytes that are there, bounds every allocation by
//! [`MAX_CHUNK_BYTES`], and verifies every CRC the writer recorded, so that what follows it
//! reads a file that is at least well formed. It is a pass over the file (every chunk is
//! decompressed once), which costs a small fraction of reading the messages themselves.

use std::fmt;
use std::io::Read as _;

/// The largest decompressed chunk, and the largest record, accepted. xpdcs writes chunks of
/// under 1 MiB and attachments of at most a URDF's 32 MiB; other writers' chunk defaults
/// are a few MiB.
pub const MAX_CHUNK_BYTES: u64 = 256 << 20;

const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";

mod op {
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const ATTACHMENT: u8 = 0x09;
    pub const DATA_END: u8 = 0x0F;
}

/// What the walk found in a well-formed file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shape {
    pub messages: u64,
    pub chunks: u64,
}

/// Why a file is not a well-formed MCAP file, and where.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Corruption {
    /// Byte offset in the file of the record (or chunk) at fault.
    pub offset: u64,
    /// Messages in the well-formed part before it.
    pub messages: u64,
    /// The file ends early (it was cut, or never finished), rather than holding wrong bytes.
    pub truncated: bool,
    pub what: String,
}

impl fmt::Display for Corruption {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.truncated {
            write!(
                f,
                "truncated after {} messages (at byte {}): {}; a run killed before it closed its log leaves it so, and a streaming MCAP reader still reads the messages before that point",
                self.messages, self.offset, self.what
            )
        } else {
            write!(
                f,
                "corrupted at byte {} (after {} messages): {}",
                self.offset, self.messages, self.what
            )
        }
    }
}

impl std::error::Error for Corruption {}

/// Little-endian fields of one record body, each read checked against the body's end.
struct Fields<'a> {
    body: &'a [u8],
    at: usize,
}

impl<'a> Fields<'a> {
    fn take(&mut self, n: u64) -> Option<&'a [u8]> {
        let n = usize::try_from(n).ok()?;
        let end = self.at.checked_add(n)?;
        let out = self.body.get(self.at..end)?;
        self.at = end;
        Some(out)
    }

    fn u32(&mut self) -> Option<u32> {
        self.take(4)
            .map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")))
    }

    fn u64(&mut self) -> Option<u64> {
        self.take(8)
            .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
    }

    /// A u32-prefixed string.
    fn string(&mut self) -> Option<&'a [u8]> {
        let n = self.u32()?;
        self.take(u64::from(n))
    }

    /// A u64-prefixed byte array.
    fn bytes(&mut self) -> Option<&'a [u8]> {
        let n = self.u64()?;
        self.take(n)
    }
}

/// Walk the records of `data` (a file after its magic, or a chunk's records), calling
/// `visit(opcode, body, offset)` with each; `offset` is relative to `data`.
fn records(
    data: &[u8],
    mut visit: impl FnMut(u8, &[u8], usize) -> Result<bool, (usize, bool, String)>,
) -> Result<(), (usize, bool, String)> {
    let mut at = 0usize;
    while at < data.len() {
        let Some(head) = data.get(at..at + 9) else {
            return Err((at, true, "a record header is cut short".into()));
        };
        let opcode = head[0];
        let len = u64::from_le_bytes(head[1..9].try_into().expect("8 bytes"));
        let start = at + 9;
        let left = (data.len() - start) as u64;
        if len == u64::MAX && opcode == op::CHUNK {
            // The writer's placeholder for a chunk it is still writing: the run was killed
            // mid-chunk, the file is cut there.
            return Err((
                at,
                true,
                "a chunk still being written, its length not yet filled in".to_string(),
            ));
        }
        if len > MAX_CHUNK_BYTES {
            // No record of a log is this long: a damaged length, not a cut file.
            return Err((
                at,
                false,
                format!(
                    "a record (opcode {opcode:#04x}) claims {len} bytes, more than any record of a log"
                ),
            ));
        }
        if len > left {
            return Err((
                at,
                true,
                format!(
                    "a record (opcode {opcode:#04x}) of {len} bytes runs past the end, {left} bytes are left"
                ),
            ));
        }
        if opcode == 0 {
            return Err((at, false, "opcode 0x00 is not a record".into()));
        }
        let end = start + len as usize;
        if !visit(opcode, &data[start..end], at)? {
            return Ok(());
        }
        at = end;
    }
    Ok(())
}

/// The text of a panic's payload.
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".into())
}

/// Run `f`, a reader of a file [`check`] passed, turning a panic into its message, quietly:
/// the mcap crate's readers still assume what the check cannot prove, and their panic on a
/// crafted file is that file's error, not a crash.
pub fn contained<T>(f: impl FnOnce() -> T) -> Result<T, crate::ReadError> {
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    std::panic::set_hook(hook);
    result.map_err(|payload| crate::ReadError::Reader(panic_message(payload.as_ref())))
}

/// Read a log file whole: a regular file of at most [`xpdcs_files::MAX_LOG_BYTES`].
pub fn read_file(path: &std::path::Path) -> Result<Vec<u8>, xpdcs_files::ReadError> {
    xpdcs_files::read(path, xpdcs_files::MAX_LOG_BYTES)
}

/// Check the whole file.
pub fn check(file: &[u8]) -> Result<Shape, Corruption> {
    if file.len() < MAGIC.len() || &file[..MAGIC.len()] != MAGIC {
        return Err(Corruption {
            offset: 0,
            messages: 0,
            truncated: false,
            what: "no MCAP magic at the start: not an MCAP file".into(),
        });
    }
    let mut shape = Shape {
        messages: 0,
        chunks: 0,
    };
    let mut footer = false;
    let base = MAGIC.len();
    let walked = records(&file[base..], |opcode, body, at| {
        let offset = base + at;
        match opcode {
            op::CHUNK => {
                shape.messages += chunk(body).map_err(|what| (at, false, what))?;
                shape.chunks += 1;
            }
            op::MESSAGE => {
                if body.len() < 22 {
                    return Err((at, false, "a message record shorter than its header".into()));
                }
                shape.messages += 1;
            }
            op::ATTACHMENT => attachment(body).map_err(|what| (at, false, what))?,
            op::DATA_END => {
                let stored = Fields { body, at: 0 }.u32().ok_or((
                    at,
                    false,
                    "a data end record without its CRC".to_string(),
                ))?;
                if stored != 0 && crc32fast::hash(&file[..offset]) != stored {
                    return Err((
                        at,
                        false,
                        "the data section's CRC does not match its bytes".into(),
                    ));
                }
            }
            op::FOOTER => {
                summary(file, body, offset).map_err(|what| (at, false, what))?;
                footer = true;
                return Ok(false);
            }
            _ => {}
        }
        Ok(true)
    });
    let messages = shape.messages;
    walked.map_err(|(at, truncated, what)| Corruption {
        offset: (base + at) as u64,
        messages,
        truncated,
        what,
    })?;
    if !footer {
        return Err(Corruption {
            offset: file.len() as u64,
            messages,
            truncated: true,
            what: "no footer: the file was not finished".into(),
        });
    }
    Ok(shape)
}

/// The footer at `offset`: the end magic follows it, its summary offsets lie before it,
/// and the summary's CRC matches.
fn summary(file: &[u8], body: &[u8], offset: usize) -> Result<(), String> {
    let mut f = Fields { body, at: 0 };
    let (Some(start), Some(offsets), Some(crc)) = (f.u64(), f.u64(), f.u32()) else {
        return Err("the footer is shorter than its fields".into());
    };
    let end = offset + 9 + body.len();
    if file.get(end..) != Some(&MAGIC[..]) {
        return Err("the footer is not followed by the end magic".into());
    }
    if start > offset as u64 || offsets > offset as u64 {
        return Err(format!(
            "the footer points past itself (summary at {start}, offsets at {offsets})"
        ));
    }
    if start > 0 && crc != 0 {
        // The CRC covers the summary and the footer up to the CRC itself.
        let covered = &file[start as usize..offset + 9 + 16];
        if crc32fast::hash(covered) != crc {
            return Err("the summary section's CRC does not match its bytes".into());
        }
    }
    Ok(())
}

fn attachment(body: &[u8]) -> Result<(), String> {
    let mut f = Fields { body, at: 0 };
    let fields = (|| {
        f.u64()?;
        f.u64()?;
        f.string()?;
        f.string()?;
        f.bytes()?;
        Some(f.at)
    })();
    let covered = fields.ok_or("an attachment's fields run past its record")?;
    let stored = f.u32().ok_or("an attachment without its CRC")?;
    if stored != 0 && crc32fast::hash(&body[..covered]) != stored {
        return Err("an attachment's CRC does not match its bytes".into());
    }
    Ok(())
}

/// A chunk's records, decompressed within bounds; returns its message count.
fn chunk(body: &[u8]) -> Result<u64, String> {
    let mut f = Fields { body, at: 0 };
    let parsed = (|| {
        f.u64()?;
        f.u64()?;
        let size = f.u64()?;
        let crc = f.u32()?;
        let compression = f.string()?;
        let records = f.bytes()?;
        Some((size, crc, compression, records))
    })();
    let (size, crc, compression, compressed) =
        parsed.ok_or("a chunk's fields run past its record")?;
    if f.at != body.len() {
        return Err("a chunk has bytes after its records".into());
    }
    if size > MAX_CHUNK_BYTES {
        return Err(format!(
            "a chunk claims {size} bytes uncompressed, more than the {MAX_CHUNK_BYTES} accepted"
        ));
    }
    let decompressed: std::borrow::Cow<[u8]> = match compression {
        b"" => compressed.into(),
        b"zstd" => zstd::bulk::decompress(compressed, size as usize)
            .map_err(|e| format!("a zstd chunk does not decompress: {e}"))?
            .into(),
        b"lz4" => {
            let mut out = Vec::new();
            lz4::Decoder::new(compressed)
                .and_then(|d| d.take(size + 1).read_to_end(&mut out))
                .map_err(|e| format!("an lz4 chunk does not decompress: {e}"))?;
            out.into()
        }
        other => {
            return Err(format!(
                "a chunk's compression '{}' is not zstd, lz4 or none",
                String::from_utf8_lossy(other)
            ));
        }
    };
    if decompressed.len() as u64 != size {
        return Err(format!(
            "a chunk decompresses to {} bytes, not the {size} it states",
            decompressed.len()
        ));
    }
    if crc != 0 && crc32fast::hash(&decompressed) != crc {
        return Err("a chunk's CRC does not match its decompressed records".into());
    }
    let mut messages = 0;
    records(&decompressed, |opcode, body, _| match opcode {
        op::MESSAGE if body.len() >= 22 => {
            messages += 1;
            Ok(true)
        }
        op::SCHEMA | op::CHANNEL => Ok(true),
        _ => Err((
            0,
            false,
            format!("a chunk holds a record of opcode {opcode:#04x} or a short message"),
        )),
    })
    .map_err(|(_, _, what)| format!("inside a chunk: {what}"))?;
    Ok(messages)
}
