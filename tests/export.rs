//! `xpdcs export`: a log as one CSV per topic, one row per message, read back here by a
//! CSV reader of its own.

mod common;

use common::{read_log, star_log, stderr, xpdcs};

/// Rows of an RFC 4180 file: (fields of the header, each row's fields), quotes honoured
/// (the URDF of `/robot_description` spans lines).
fn read_csv(text: &str) -> Vec<Vec<String>> {
    let (mut rows, mut row, mut field, mut quoted) = (Vec::new(), Vec::new(), String::new(), false);
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => row.push(std::mem::take(&mut field)),
            ('\n', false) => {
                row.push(std::mem::take(&mut field));
                rows.push(std::mem::take(&mut row));
            }
            (c, _) => field.push(c),
        }
    }
    rows
}

#[test]
fn every_message_is_a_row_of_its_topic() {
    let dir = std::env::temp_dir().join(format!("xpdcs-export-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("run.mcap");
    star_log(&log, "1");
    let counts = read_log(&log);
    let out = dir.join("csv");
    let run = xpdcs(&[
        "export",
        log.to_str().unwrap(),
        "--csv",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    for (topic, count) in &counts {
        let file = out.join(format!(
            "{}.csv",
            topic.trim_start_matches('/').replace('/', "_")
        ));
        let rows = read_csv(&std::fs::read_to_string(&file).unwrap());
        assert_eq!(
            rows.len() as u64 - 1,
            *count,
            "{topic}: one row per message"
        );
        assert_eq!(rows[0][0], "time_s", "{topic}");
        assert!(rows.iter().all(|r| r.len() == rows[0].len()), "{topic}");
    }
    // Virtual time first: the star's samples come every 1.25 ms from 0.
    let states = read_csv(&std::fs::read_to_string(out.join("joint_states.csv")).unwrap());
    let position = states[0].iter().position(|c| c == "position.1").unwrap();
    assert_eq!(states[1][0], "0.000000000");
    assert_eq!(states[2][0], "0.001250000");
    assert!(states[800][position].parse::<f64>().unwrap().is_finite());
    // --topics selects, and a topic the log lacks is named with the ones it has.
    let some = dir.join("some");
    let run = xpdcs(&[
        "export",
        log.to_str().unwrap(),
        "--csv",
        some.to_str().unwrap(),
        "--topics",
        "/joint_states,/tf",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let mut files: Vec<String> = std::fs::read_dir(&some)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    files.sort();
    // The CSVs, and the manifest that lets a later export replace them.
    assert_eq!(files, [".xpdcs-files", "joint_states.csv", "tf.csv"]);
    assert_eq!(
        std::fs::read_to_string(some.join(".xpdcs-files")).unwrap(),
        "joint_states.csv\ntf.csv\n"
    );
    let run = xpdcs(&[
        "export",
        log.to_str().unwrap(),
        "--csv",
        some.to_str().unwrap(),
        "--topics",
        "/nope",
    ]);
    assert_eq!(run.status.code(), Some(2));
    assert!(stderr(&run).contains("no topic '/nope'") && stderr(&run).contains("/joint_states"));
    // A damaged log is refused before anything is written.
    let bytes = std::fs::read(&log).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let run = xpdcs(&[
        "export",
        cut.to_str().unwrap(),
        "--csv",
        dir.join("cut").to_str().unwrap(),
    ]);
    assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
    assert!(!dir.join("cut").exists());
    std::fs::remove_dir_all(&dir).ok();
}
