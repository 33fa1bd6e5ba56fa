//! `xpdcs report` repeats the run's summary from the log alone, and refuses what is not one.

mod common;

use common::{star_log, stderr, xpdcs};

fn temp(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("xpdcs-report-{}-{name}", std::process::id()))
}

#[test]
fn report_equals_run() {
    for (isolation, pacing) in [("inline", "fast"), ("thread", "realtime")] {
        let log = temp(&format!("{isolation}.mcap"));
        let path = log.to_str().unwrap();
        let run = xpdcs(&[
            "run",
            "topologies/chain.toml",
            "--controller",
            "anlct",
            "--duration",
            "1",
            "--isolation",
            isolation,
            "--pacing",
            pacing,
            "--out",
            path,
            "--json",
        ]);
        assert!(run.status.success(), "{}", stderr(&run));
        let report = xpdcs(&["report", path, "--json"]);
        assert!(report.status.success(), "{}", stderr(&report));
        std::fs::remove_file(&log).ok();
        let (a, b): (serde_json::Value, serde_json::Value) = (
            serde_json::from_slice(&run.stdout).unwrap(),
            serde_json::from_slice(&report.stdout).unwrap(),
        );
        assert_eq!(a, b, "{isolation}/{pacing}: report differs from run");
        assert!(a["joints"][0]["rms"].as_f64().unwrap() > 0.0);
    }
}

#[test]
fn what_is_not_a_finished_run_log_exits_2() {
    let text = temp("text.mcap");
    std::fs::write(&text, "just text").unwrap();
    let full = temp("full.mcap");
    let bytes = star_log(&full, "1");
    let truncated = temp("truncated.mcap");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    // A valid MCAP file that is not an xpdcs log.
    let foreign = temp("foreign.mcap");
    {
        let mut w = mcap::Writer::new(std::io::BufWriter::new(
            std::fs::File::create(&foreign).unwrap(),
        ))
        .unwrap();
        let schema = w.add_schema("x", "jsonschema", b"{}").unwrap();
        let channel = w
            .add_channel(schema, "/other", "json", &Default::default())
            .unwrap();
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: 0,
            log_time: 1,
            publish_time: 1,
        };
        w.write_to_known_channel(&header, b"{}").unwrap();
        w.finish().unwrap();
    }
    for (file, needle) in [
        (&text, "not an MCAP file"),
        (&truncated, "truncated after"),
        (&foreign, "is this an xpdcs run log?"),
        (&temp("missing.mcap"), "cannot read the file"),
    ] {
        let out = xpdcs(&["report", file.to_str().unwrap()]);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{}: {err}", file.display());
        assert!(
            err.contains(needle) && !err.contains("panicked"),
            "{}: {err}",
            file.display()
        );
    }
    for f in [text, full, truncated, foreign] {
        std::fs::remove_file(f).ok();
    }
}

/// `report --plot` draws a quick look at one run: error, torques and latency.
#[test]
fn report_plots_a_run() {
    let log = std::env::temp_dir().join(format!("xpdcs-report-plot-{}.mcap", std::process::id()));
    star_log(&log, "0.5");
    let dir = std::env::temp_dir().join(format!("xpdcs-report-plot-{}", std::process::id()));
    let out = xpdcs(&[
        "report",
        log.to_str().unwrap(),
        "--plot",
        dir.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for (file, labels) in [
        (
            "tracking-error.svg",
            &["shoulder", "elbow", "|position error| (rad)"][..],
        ),
        ("torques.svg", &["shoulder commanded", "elbow applied"][..]),
        ("latency.svg", &["shoulder", "elbow", "latency (us)"][..]),
    ] {
        let svg = std::fs::read_to_string(dir.join(file)).unwrap();
        assert!(svg.starts_with("<svg") || svg.contains("<svg"), "{file}");
        for l in labels {
            assert!(svg.contains(l), "{file} lacks {l}");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    std::fs::remove_file(&log).ok();
}
