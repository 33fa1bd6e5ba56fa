//! The layouts in `viewers/` point at data a run log has: every plotted path of the
//! Foxglove layout and every curve of the PlotJuggler layout resolves to a number in the
//! messages of a real run's log, and the 3D panel draws the URDF from `/robot_description`.

mod common;

use std::collections::BTreeMap;

use common::star_log;
use serde_json::Value;

/// The last message of each topic of a 1 s star log, parsed (by then every joint has had
/// a command: `apply_delay_s` is null before the first); `test` names the log (tests run
/// in parallel in one process).
fn one_message_per_topic(test: &str) -> BTreeMap<String, Value> {
    let log =
        std::env::temp_dir().join(format!("xpdcs-viewers-{test}-{}.mcap", std::process::id()));
    let bytes = star_log(&log, "1");
    std::fs::remove_file(&log).ok();
    let mut last = BTreeMap::new();
    let mut messages: BTreeMap<String, Vec<Value>> = BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let v: Value = xpdcs_log::decode(&message).unwrap();
        messages
            .entry(message.channel.topic.clone())
            .or_default()
            .push(v.clone());
        last.insert(message.channel.topic.clone(), v);
    }
    // /net/messages (with `--log-topics`) is filtered by channel: keep all of them under
    // their own keys.
    for m in messages.get("/net/messages").into_iter().flatten() {
        let key = format!(
            "/net/messages{{channel==\"{}\"}}",
            m["channel"].as_str().unwrap()
        );
        last.insert(key, m.clone());
    }
    last
}

/// The value at `fields` (already split; `name[i]` indexes an array) of `message`.
fn field<'a>(message: &'a Value, fields: &[&str]) -> Option<&'a Value> {
    fields
        .iter()
        .try_fold(message, |v, f| match f.split_once('[') {
            Some((name, index)) => {
                let i: usize = index.strip_suffix(']')?.parse().ok()?;
                v.get(name)?.get(i)
            }
            None => v.get(*f),
        })
}

#[test]
fn the_foxglove_layout_plots_fields_a_log_has() {
    let topics = one_message_per_topic("foxglove");
    let layout: Value =
        serde_json::from_str(&std::fs::read_to_string("viewers/xpdcs.foxglove.json").unwrap())
            .unwrap();
    let panels = layout["configById"].as_object().unwrap();
    let urdf = panels["3D!arm"]["layers"]
        .as_object()
        .unwrap()
        .values()
        .find(|l| l["layerId"] == "foxglove.Urdf")
        .expect("a URDF layer");
    assert_eq!(
        (urdf["sourceType"].as_str(), urdf["topic"].as_str()),
        (Some("topic"), Some("/robot_description"))
    );
    assert!(topics.contains_key("/robot_description"));
    let mut plotted = 0;
    for (id, panel) in panels.iter().filter(|(id, _)| id.starts_with("Plot!")) {
        for path in panel["paths"].as_array().unwrap() {
            let value = path["value"].as_str().unwrap();
            // "/topic{filter}.a.b": the topic (with its filter) is what precedes the first
            // '.' after the last '/'.
            let slash = value.rfind('/').unwrap();
            let dot = slash + value[slash..].find('.').unwrap();
            let (topic, rest) = (&value[..dot], &value[dot + 1..]);
            let message = topics
                .get(topic)
                .unwrap_or_else(|| panic!("{id}: no topic {topic}"));
            let fields: Vec<&str> = rest.split('.').collect();
            let v =
                field(message, &fields).unwrap_or_else(|| panic!("{id}: {value} not in {message}"));
            assert!(v.is_number(), "{id}: {value} = {v}");
            plotted += 1;
        }
    }
    assert!(plotted >= 8, "{plotted}");
    // The split tree names only panels that exist.
    fn leaves<'a>(node: &'a Value, out: &mut Vec<&'a str>) {
        match node {
            Value::String(s) => out.push(s),
            _ => {
                leaves(&node["first"], out);
                leaves(&node["second"], out);
            }
        }
    }
    let mut ids = Vec::new();
    leaves(&layout["layout"], &mut ids);
    assert_eq!(ids.len(), panels.len());
    assert!(ids.iter().all(|id| panels.contains_key(*id)));
}

#[test]
fn the_plotjuggler_layout_plots_fields_a_log_has() {
    let topics = one_message_per_topic("plotjuggler");
    let text = std::fs::read_to_string("viewers/xpdcs.plotjuggler.xml").unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let curves: Vec<&str> = doc
        .descendants()
        .filter(|n| n.has_tag_name("curve"))
        .map(|n| n.attribute("name").unwrap())
        .collect();
    assert!(curves.len() >= 6);
    for curve in curves {
        // PlotJuggler names a field /topic/a/b, an array's element /topic/a[i]; topics here
        // have one or two parts.
        let parts: Vec<&str> = curve.trim_start_matches('/').split('/').collect();
        let found = (1..parts.len()).any(|split| {
            let topic = format!("/{}", parts[..split].join("/"));
            topics
                .get(&topic)
                .and_then(|m| field(m, &parts[split..]))
                .is_some_and(Value::is_number)
        });
        assert!(found, "{curve} is not a number of any topic");
    }
}
