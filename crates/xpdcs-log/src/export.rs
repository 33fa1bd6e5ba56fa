//! A run log as CSV files for pandas, MATLAB or a spreadsheet (`xpdcs export`): one file
//! per topic, one row per message, the message's virtual time in seconds first and its
//! fields flattened after it (`joints.0.position`). The file's structure is checked first
//! ([`crate::check`]), so the MCAP reader only sees well-formed files.

use std::collections::{BTreeMap, HashMap};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::{EPOCH_NS, ReadError};

/// What one topic's CSV holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Exported {
    pub topic: String,
    pub file: PathBuf,
    pub rows: u64,
    pub columns: usize,
}

/// The CSV file name of a topic: "/net/messages" is "net_messages.csv".
pub fn file_name(topic: &str) -> String {
    let stem: String = topic
        .trim_start_matches('/')
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    format!("{}.csv", if stem.is_empty() { "root" } else { &stem })
}

/// A message's fields as (dotted name, value) in document order: objects by key, arrays by
/// index; a scalar message is one field named "value".
fn flatten(value: &Value, prefix: &str, out: &mut Vec<(String, String)>) {
    let name = |key: &str| {
        if prefix.is_empty() {
            key.to_string()
        } else {
            format!("{prefix}.{key}")
        }
    };
    match value {
        Value::Object(map) => {
            for (k, v) in map {
                flatten(v, &name(k), out);
            }
        }
        Value::Array(items) => {
            for (i, v) in items.iter().enumerate() {
                flatten(v, &name(&i.to_string()), out);
            }
        }
        scalar => {
            let key = if prefix.is_empty() {
                "value".to_string()
            } else {
                prefix.to_string()
            };
            let text = match scalar {
                Value::Null => String::new(),
                Value::String(s) => s.clone(),
                other => other.to_string(),
            };
            out.push((key, text));
        }
    }
}

/// A CSV field: as it is, or quoted if it holds a comma, a quote or a line break (RFC 4180).
fn field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// Every message of a checked log, or the reader's error.
fn messages(bytes: &[u8]) -> Result<mcap::MessageStream<'_>, ReadError> {
    mcap::MessageStream::new(bytes).map_err(|e| ReadError::Content(e.to_string()))
}

/// The columns of each topic, in the order first seen, and its message count.
type Columns = BTreeMap<String, (Vec<String>, HashMap<String, usize>, u64)>;

/// Write one CSV per topic of the log `bytes` into `dir` (created if missing), only
/// `topics` if given. Two passes: the first finds each topic's columns (a message may
/// lack a field another has: its cell is empty), the second writes the rows. `approve`
/// sees every file name before any file is created, and may refuse it. Each file is written
/// beside its place and renamed into it when whole.
pub fn to_csv(
    bytes: &[u8],
    dir: &Path,
    topics: Option<&[String]>,
    approve: &mut dyn FnMut(&str) -> Result<(), ReadError>,
) -> Result<Vec<Exported>, ReadError> {
    crate::check::check(bytes)?;
    let mut columns: Columns = BTreeMap::new();
    let mut fields = Vec::new();
    for message in messages(bytes)? {
        let message = message.map_err(|e| ReadError::Content(e.to_string()))?;
        let topic = message.channel.topic.clone();
        let entry = columns.entry(topic).or_default();
        entry.2 += 1;
        fields.clear();
        flatten(&parse(&message)?, "", &mut fields);
        for (name, _) in &fields {
            if !entry.1.contains_key(name) {
                entry.1.insert(name.clone(), entry.0.len());
                entry.0.push(name.clone());
            }
        }
    }
    if let Some(wanted) = topics
        && let Some(missing) = wanted.iter().find(|t| !columns.contains_key(*t))
    {
        let known: Vec<&str> = columns.keys().map(String::as_str).collect();
        return Err(ReadError::Content(format!(
            "the log has no topic '{missing}'; its topics: {}",
            known.join(", ")
        )));
    }
    let keep = |topic: &str| topics.is_none_or(|t| t.iter().any(|w| w == topic));
    let mut taken: std::collections::HashSet<String> = std::collections::HashSet::new();
    let mut planned = Vec::new();
    for (topic, (names, _, _)) in columns.iter().filter(|(t, _)| keep(t)) {
        // Two topics may map to one name ("/a/b" and "/a_b"): the later gets a number.
        let mut name = file_name(topic);
        let stem = name.trim_end_matches(".csv").to_string();
        let mut n = 2;
        while !taken.insert(name.clone()) {
            name = format!("{stem}_{n}.csv");
            n += 1;
        }
        approve(&name)?;
        planned.push((topic, names, name));
    }
    std::fs::create_dir_all(dir).map_err(|e| written(dir, e))?;
    let mut files: HashMap<String, (std::io::BufWriter<std::fs::File>, PathBuf)> = HashMap::new();
    for (topic, names, name) in planned {
        let path = dir.join(format!(".{name}.partial-{}", std::process::id()));
        let file = std::fs::File::create(&path).map_err(|e| written(&path, e))?;
        let mut out = std::io::BufWriter::new(file);
        let header: Vec<String> = names.iter().map(|n| field(n)).collect();
        writeln!(out, "time_s,{}", header.join(",")).map_err(|e| written(&path, e))?;
        files.insert(topic.clone(), (out, path));
    }
    let mut row: Vec<String> = Vec::new();
    for message in messages(bytes)? {
        let message = message.map_err(|e| ReadError::Content(e.to_string()))?;
        let Some((out, path)) = files.get_mut(&message.channel.topic) else {
            continue;
        };
        let (names, index, _) = &columns[&message.channel.topic];
        fields.clear();
        flatten(&parse(&message)?, "", &mut fields);
        row.clear();
        row.resize(names.len(), String::new());
        for (name, text) in fields.drain(..) {
            row[index[&name]] = field(&text);
        }
        // Virtual time from the log's fixed epoch, exactly: ns as a decimal of seconds.
        let t = message.log_time.saturating_sub(EPOCH_NS);
        writeln!(
            out,
            "{}.{:09},{}",
            t / 1_000_000_000,
            t % 1_000_000_000,
            row.join(",")
        )
        .map_err(|e| written(path, e))?;
    }
    let mut exported = Vec::new();
    for (topic, (mut out, partial)) in files {
        out.flush().map_err(|e| written(&partial, e))?;
        let name = partial
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.strip_prefix('.'))
            .and_then(|n| n.rsplit_once(".partial-"))
            .map(|(n, _)| n.to_string())
            .expect("named above");
        let path = dir.join(name);
        std::fs::rename(&partial, &path).map_err(|e| written(&path, e))?;
        let (names, _, rows) = &columns[&topic];
        exported.push(Exported {
            topic,
            file: path,
            rows: *rows,
            columns: names.len() + 1,
        });
    }
    exported.sort_by(|a, b| a.topic.cmp(&b.topic));
    Ok(exported)
}

fn parse(message: &mcap::Message<'_>) -> Result<Value, ReadError> {
    crate::decode(message).map_err(|e| ReadError::Content(format!("topic {e}")))
}

/// `path`, of the export, could not be written.
fn written(path: &Path, e: std::io::Error) -> ReadError {
    ReadError::Output {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_flatten_by_key_and_index() {
        let mut out = Vec::new();
        let v: Value =
            serde_json::from_str(r#"{"a": 1.5, "b": [2, {"c": "x,y"}], "d": null}"#).unwrap();
        flatten(&v, "", &mut out);
        let names: Vec<&str> = out.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["a", "b.0", "b.1.c", "d"]);
        assert_eq!(field(&out[2].1), "\"x,y\"");
        assert_eq!(out[3].1, "");
        assert_eq!(file_name("/net/messages"), "net_messages.csv");
    }
}
