//! `xpdcs sweep`: a short grid end to end (its CSV, figures and determinism), and sweep
//! files with mistakes.

mod common;

use common::{stderr, xpdcs};

fn sweep(out: &std::path::Path, jobs: &str) -> String {
    let run = xpdcs(&[
        "sweep",
        "configs/fig5.toml",
        "--laws",
        "pd,nlct",
        "--omega",
        "2,8",
        "--duration",
        "5",
        "--jobs",
        jobs,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    std::fs::read_to_string(out.join("results.csv")).unwrap()
}

#[test]
fn a_short_sweep_writes_its_table_and_figures() {
    let dir = std::env::temp_dir().join(format!("xpdcs-sweep-{}", std::process::id()));
    let csv = sweep(&dir.join("a"), "2");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let mut expected = vec!["cell", "law", "omega", "topology", "variant", "duration_s"];
    for joint in ["shoulder", "elbow"] {
        for norm in ["l2_paper", "rms", "max_abs", "rms_settled"] {
            expected.push(Box::leak(format!("{joint}_{norm}").into_boxed_str()));
        }
    }
    expected.extend(["late_commands", "slack_s", "trajectory_fnv1a"]);
    assert_eq!(header, expected);
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let cells: Vec<(&str, &str)> = rows.iter().map(|r| (r[1], r[2])).collect();
    assert_eq!(
        cells,
        [("pd", "2"), ("nlct", "2"), ("pd", "8"), ("nlct", "8")],
        "one row per cell, the law varying fastest"
    );
    for row in &rows {
        assert_eq!(row.len(), header.len());
        assert_eq!((row[3], row[4], row[5]), ("star", "", "5"));
    }
    let elbow_rms = header.iter().position(|c| *c == "elbow_rms").unwrap();
    let rms = |law: &str| -> f64 {
        rows.iter().find(|r| r[1] == law && r[2] == "8").unwrap()[elbow_rms]
            .parse()
            .unwrap()
    };
    assert!(
        rms("nlct") < rms("pd"),
        "link 0 (elbow) at omega 8: NLCT {} vs PD {}",
        rms("nlct"),
        rms("pd")
    );
    for figure in ["fig4-omega2.svg", "fig4-omega8.svg", "fig5.svg", "fig6.svg"] {
        let svg = std::fs::read_to_string(dir.join("a").join(figure)).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("NLCT"), "{figure}");
    }
    let table = std::fs::read_to_string(dir.join("a/results.md")).unwrap();
    assert_eq!(
        table
            .lines()
            .filter(|l| l.starts_with("| pd") || l.starts_with("| nlct"))
            .count(),
        4
    );
    // Deterministic cells: one thread or two, the same bytes.
    assert_eq!(
        csv,
        sweep(&dir.join("b"), "1"),
        "a sweep depends on nothing but its file"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn sweep_files_with_mistakes_exit_2_and_say_what_to_fix() {
    for (file, needles) in [
        (
            "omega-without-fig5.toml",
            &["sweep.omega", "paper-fig5", ":10:"][..],
        ),
        (
            "bad-variant.toml",
            &["variant 'warp'", "unknown drive preset 'warp-drive'"][..],
        ),
        ("unknown-key.toml", &["unknown field `law`", ":10:"][..]),
        (
            "no-topologies.toml",
            &["sweep.topologies", "empty list"][..],
        ),
    ] {
        let path = format!("tests/fixtures/bad-sweep/{file}");
        let out = xpdcs(&["sweep", &path, "--out", "/nonexistent/never-written"]);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{file}: {err}");
        for needle in needles {
            assert!(err.contains(needle), "{file}: no '{needle}' in: {err}");
        }
        assert!(!err.contains("panicked"), "{file}: {err}");
    }
}
