//! Seeded mutations: the same seed gives the same inputs on every machine.
//!
//! Text inputs (TOML, URDF) are mutated as text and as tokens, since a parser rejects most
//! random bytes at its first character; numbers become the values that break arithmetic
//! (NaN, infinities, 1e308, 2^64 - 1) and strings the ones that break names. Logs are
//! mutated as bytes, and inside their chunks with the chunk resealed (size, CRC), so that
//! mutations reach the MCAP reader and the report rather than stopping at the CRC check.

pub use xpdcs_testkit::Rng;

/// Numbers that have broken parsers and plants before.
pub const NUMBERS: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-300",
    "0",
    "0.0",
    "-0.0",
    "-1",
    "-1.0",
    "1e15",
    "1e6",
    "1e-9",
    "2147483648",
    "4294967296",
    "18446744073709551615",
    "9223372036854775807",
    "-9223372036854775808",
    "3",
    "64",
    "1000",
    "0.5",
    "NaN",
    "+inf",
];

/// Strings that have broken names before.
pub const STRINGS: &[&str] = &[
    "",
    "a b",
    "é",
    "\\u0000",
    "ctrl:9",
    "../../etc/passwd",
    "/dev/zero",
    "x/y",
    "act0",
    "ctrl",
    "shoulder",
    "elbow",
    "fanuc-47",
    "buffered",
    "latest",
    "seq",
    "router",
    "host",
    "adaptation",
];

/// A long name, for length limits.
fn long_name(rng: &mut Rng) -> String {
    "n".repeat(1 + rng.below(400))
}

/// Byte ranges of the numbers in `text` (digits with sign, dot and exponent).
fn number_spans(text: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut i = 0;
    while i < text.len() {
        if text[i].is_ascii_digit() {
            let start = if i > 0 && (text[i - 1] == b'-' || text[i - 1] == b'+') {
                i - 1
            } else {
                i
            };
            let mut end = i;
            while end < text.len()
                && (text[end].is_ascii_digit() || matches!(text[end], b'.' | b'e' | b'E' | b'_'))
            {
                end += 1;
            }
            spans.push((start, end));
            i = end;
        } else {
            i += 1;
        }
    }
    spans
}

/// Byte ranges of quoted strings' contents.
fn string_spans(text: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut open = None;
    for (i, &b) in text.iter().enumerate() {
        if b == b'"' {
            match open.take() {
                None => open = Some(i + 1),
                Some(start) => spans.push((start, i)),
            }
        } else if b == b'\n' {
            open = None;
        }
    }
    spans
}

fn lines(text: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = 0;
    for (i, &b) in text.iter().enumerate() {
        if b == b'\n' {
            out.push((start, i + 1));
            start = i + 1;
        }
    }
    if start < text.len() {
        out.push((start, text.len()));
    }
    out
}

fn replace(input: &mut Vec<u8>, (start, end): (usize, usize), with: &[u8]) {
    input.splice(start..end, with.iter().copied());
}

/// One mutation of a text input; `other` is another seed to splice from.
pub fn text(rng: &mut Rng, input: &mut Vec<u8>, other: &[u8]) {
    match rng.below(10) {
        0..=2 => {
            let spans = number_spans(input);
            if !spans.is_empty() {
                let span = *rng.pick(&spans);
                replace(input, span, rng.pick(NUMBERS).as_bytes());
            }
        }
        3 => {
            let spans = string_spans(input);
            if !spans.is_empty() {
                let span = *rng.pick(&spans);
                let with = if rng.below(4) == 0 {
                    long_name(rng)
                } else {
                    rng.pick(STRINGS).to_string()
                };
                replace(input, span, with.as_bytes());
            }
        }
        4 => {
            // Duplicate a line: a second node, link, joint or key.
            let l = lines(input);
            if !l.is_empty() {
                let (s, e) = *rng.pick(&l);
                let copy = input[s..e].to_vec();
                let at = rng.pick(&l).0;
                input.splice(at..at, copy);
            }
        }
        5 => {
            let l = lines(input);
            if !l.is_empty() {
                let span = *rng.pick(&l);
                replace(input, span, b"");
            }
        }
        6 => {
            // A line of another seed.
            let l = lines(other);
            let mine = lines(input);
            if !l.is_empty() && !mine.is_empty() {
                let (s, e) = *rng.pick(&l);
                let at = rng.pick(&mine).0;
                input.splice(at..at, other[s..e].iter().copied());
            }
        }
        7 => {
            // A block repeated many times: the size limits.
            let l = lines(input);
            if !l.is_empty() {
                let (s, _) = *rng.pick(&l);
                let e = l
                    .iter()
                    .map(|x| x.1)
                    .find(|&e| e > s)
                    .unwrap_or(input.len());
                let block = input[s..e.min(input.len())].to_vec();
                let times = 1 + rng.below(200);
                let at = input.len();
                for _ in 0..times {
                    input.splice(at..at, block.iter().copied());
                }
            }
        }
        _ => bytes(rng, input),
    }
}

/// One byte-level mutation.
pub fn bytes(rng: &mut Rng, input: &mut Vec<u8>) {
    if input.is_empty() {
        input.push(rng.next_u64() as u8);
        return;
    }
    let at = rng.below(input.len());
    match rng.below(7) {
        0 => input[at] ^= 1 << rng.below(8),
        1 => input[at] = rng.next_u64() as u8,
        2 => {
            let n = (1 + rng.below(16)).min(input.len() - at);
            input.drain(at..at + n);
        }
        3 => {
            let n = 1 + rng.below(16);
            let noise: Vec<u8> = (0..n).map(|_| rng.next_u64() as u8).collect();
            input.splice(at..at, noise);
        }
        4 => input.truncate(at),
        5 => {
            // An 8-byte little-endian field set to an interesting length.
            let values = [
                0u64,
                1,
                u64::MAX,
                1 << 63,
                u32::MAX as u64,
                input.len() as u64,
            ];
            let v = *rng.pick(&values);
            let end = (at + 8).min(input.len());
            input[at..end].copy_from_slice(&v.to_le_bytes()[..end - at]);
        }
        _ => {
            let n = (1 + rng.below(64)).min(input.len() - at);
            let copy = input[at..at + n].to_vec();
            let to = rng.below(input.len());
            input.splice(to..to, copy);
        }
    }
}

/// One mutation of an MCAP log: as bytes, or inside a chunk, which is then resealed.
pub fn log(rng: &mut Rng, input: &mut Vec<u8>) {
    let resealed = rng.below(2) == 0 && reseal_chunk(rng, input);
    if !resealed {
        bytes(rng, input);
    }
}

/// Mutate the records inside one zstd chunk and write it back with its new sizes and CRC;
/// the data section's and summary's CRCs are zeroed (a writer may omit them), so that the
/// structural check passes and the mutation reaches the reader. False if no chunk is found.
fn reseal_chunk(rng: &mut Rng, file: &mut Vec<u8>) -> bool {
    let mut chunks = Vec::new();
    let mut footer = None;
    let mut at = 8;
    while at + 9 <= file.len() {
        let op = file[at];
        let len = u64::from_le_bytes(file[at + 1..at + 9].try_into().expect("8 bytes"));
        let Some(end) = (at as u64 + 9)
            .checked_add(len)
            .filter(|e| *e <= file.len() as u64)
        else {
            break;
        };
        if op == 0x06 {
            chunks.push((at, end as usize));
        }
        if op == 0x0F {
            // DataEnd: clear its CRC.
            let crc_end = (at + 13).min(file.len());
            file[at + 9..crc_end].fill(0);
        }
        if op == 0x02 && at + 9 + 20 <= file.len() {
            footer = Some(at);
            file[at + 9 + 16..at + 9 + 20].fill(0);
        }
        at = end as usize;
    }
    let Some(&(start, end)) = (!chunks.is_empty()).then(|| rng.pick(&chunks)) else {
        return false;
    };
    let body = &file[start + 9..end];
    // message start/end time (16), uncompressed size (8), crc (4), compression (4 + n).
    if body.len() < 32 {
        return false;
    }
    let name_len = u32::from_le_bytes(body[28..32].try_into().expect("4 bytes")) as usize;
    let records_at = 32 + name_len + 8;
    if body.len() < records_at || &body[32..32 + name_len] != b"zstd" {
        return false;
    }
    let Ok(mut records) = zstd::bulk::decompress(&body[records_at..], 64 << 20) else {
        return false;
    };
    for _ in 0..1 + rng.below(4) {
        if rng.below(2) == 0 {
            text(rng, &mut records, &[]);
        } else {
            bytes(rng, &mut records);
        }
    }
    let Ok(compressed) = zstd::bulk::compress(&records, 1) else {
        return false;
    };
    let mut new = body[..records_at - 8].to_vec();
    new[16..24].copy_from_slice(&(records.len() as u64).to_le_bytes());
    new[24..28].copy_from_slice(&crc32fast::hash(&records).to_le_bytes());
    new.extend_from_slice(&(compressed.len() as u64).to_le_bytes());
    new.extend_from_slice(&compressed);
    let mut record = vec![0x06];
    record.extend_from_slice(&(new.len() as u64).to_le_bytes());
    record.extend_from_slice(&new);
    let delta = record.len() as i64 - (end - start) as i64;
    file.splice(start..end, record);
    // The summary moved with the chunk: the footer's two offsets follow it.
    if let Some(f) = footer {
        let f = (f as i64 + delta) as usize;
        for field in [f + 9, f + 17] {
            let old = u64::from_le_bytes(file[field..field + 8].try_into().expect("8 bytes"));
            if old > start as u64 {
                let moved = (old as i64 + delta) as u64;
                file[field..field + 8].copy_from_slice(&moved.to_le_bytes());
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_seed_gives_the_same_mutations() {
        let seed = b"rate_hz = 800.0\nname = \"star\"\n".to_vec();
        let run = |s: u64| {
            let mut rng = Rng::new(s);
            let mut input = seed.clone();
            for _ in 0..50 {
                text(&mut rng, &mut input, &seed);
            }
            input
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
    }

    #[test]
    fn numbers_and_strings_are_found() {
        let t = b"a = -1.5e3\nb = \"x\"\n";
        assert_eq!(number_spans(t), vec![(4, 10)]);
        assert_eq!(string_spans(t), vec![(16, 17)]);
    }
}
