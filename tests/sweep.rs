//! `xpdcs sweep`: a short grid end to end (its CSV, figures and determinism), and sweep
//! files with mistakes.

mod common;

use common::{stderr, xpdcs};

/// The CSV's columns for the two-joint arm.
fn expected_header() -> Vec<String> {
    let mut expected: Vec<String> = [
        "cell",
        "law",
        "omega",
        "topology",
        "variant",
        "rate_hz",
        "link_mbps",
        "channel",
        "depth",
        "exchange",
        "controller_cpu",
        "duration_s",
    ]
    .map(String::from)
    .to_vec();
    for joint in ["shoulder", "elbow"] {
        for norm in ["l2_paper", "rms", "max_abs", "rms_settled"] {
            expected.push(format!("{joint}_{norm}"));
        }
    }
    expected.extend(
        [
            "predicted_slack_s",
            "predicted_cycle_s",
            "achieved_rate_hz",
            "state_p50_s",
            "state_p99_s",
            "command_p50_s",
            "command_p99_s",
            "apply_max_s",
            "late_commands",
            "unused_samples",
            "controller_cpu_busy",
            "trajectory_fnv1a",
            "outcome",
            "message",
        ]
        .map(String::from),
    );
    expected
}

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
    assert_eq!(header, expected_header());
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let cells: Vec<(&str, &str)> = rows.iter().map(|r| (r[1], r[2])).collect();
    assert_eq!(
        cells,
        [("pd", "2"), ("nlct", "2"), ("pd", "8"), ("nlct", "8")],
        "one row per cell, the law varying fastest"
    );
    for row in &rows {
        assert_eq!(row.len(), header.len());
        let at = |key: &str| row[header.iter().position(|c| *c == key).unwrap()];
        assert_eq!((row[3], row[4], at("duration_s")), ("star", "", "5"));
        assert_eq!(
            (at("rate_hz"), at("link_mbps"), at("channel")),
            ("800", "20", "sync")
        );
        assert_eq!(&row[row.len() - 2..], ["completed", ""]);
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
    // Nothing of an earlier sweep stays (its manifest lists what it wrote), and nothing
    // that no sweep wrote goes.
    std::fs::write(dir.join("b/stale.svg"), "from an earlier sweep").unwrap();
    let manifest = dir.join("b/.xpdcs-files");
    let listed = std::fs::read_to_string(&manifest).unwrap();
    std::fs::write(&manifest, format!("{listed}stale.svg\n")).unwrap();
    std::fs::write(dir.join("b/notes.txt"), "the user's").unwrap();
    sweep(&dir.join("b"), "2");
    assert!(!dir.join("b/stale.svg").exists());
    assert!(dir.join("b/notes.txt").exists());
    // A directory that holds no sweep's results is the user's: refused before any cell runs.
    std::fs::create_dir_all(dir.join("mine")).unwrap();
    std::fs::write(dir.join("mine/notes.txt"), "keep me").unwrap();
    let refused = xpdcs(&[
        "sweep",
        "configs/fig5.toml",
        "--duration",
        "1",
        "--out",
        dir.join("mine").to_str().unwrap(),
    ]);
    assert_eq!(refused.status.code(), Some(2), "{}", stderr(&refused));
    assert!(stderr(&refused).contains("holds no sweep's results.csv"));
    assert!(dir.join("mine/notes.txt").exists());
    std::fs::remove_dir_all(&dir).ok();
}

/// A 2 x 2 x 2 network grid (topology x rate x channel policy): every coordinate in the
/// CSV, overload and deadlock as outcomes, equal bytes on one thread and two.
#[test]
fn a_network_grid_writes_its_coordinates_and_outcomes() {
    let dir = std::env::temp_dir().join(format!("xpdcs-sweep-net-{}", std::process::id()));
    let grid = |out: &str, jobs: &str| -> String {
        let out = dir.join(out);
        let run = xpdcs(&[
            "sweep",
            "tests/fixtures/network-grid.toml",
            "--jobs",
            jobs,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(run.status.success(), "{}", stderr(&run));
        std::fs::read_to_string(out.join("results.csv")).unwrap()
    };
    let csv = grid("a", "2");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header, expected_header());
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 8, "2 topologies x 2 rates x 2 channels");
    let col = |key: &str| header.iter().position(|c| *c == key).unwrap();
    let row = |topology: &str, rate: &str, channel: &str| {
        rows.iter()
            .find(|r| r[3] == topology && r[col("rate_hz")] == rate && r[col("channel")] == channel)
            .unwrap_or_else(|| panic!("no row {topology} {rate} {channel}"))
    };
    let number = |r: &[&str], key: &str| -> f64 { r[col(key)].parse().unwrap() };
    for r in &rows {
        assert_eq!(r.len(), header.len());
        assert_eq!(r[col("controller_cpu")], "t800-20");
    }
    // At 800 Hz the T800 keeps up on the star: every command in its period.
    let easy = row("star", "800", "sync");
    assert_eq!(easy[col("outcome")], "completed");
    assert_eq!(number(easy, "late_commands"), 0.0);
    assert_eq!(number(easy, "achieved_rate_hz"), 800.0);
    assert!(number(easy, "predicted_slack_s") > 0.0);
    assert!(number(easy, "predicted_cycle_s") < 1.0 / 800.0);
    assert!(number(easy, "controller_cpu_busy") > 0.0);
    assert!(number(easy, "state_p99_s") >= number(easy, "state_p50_s"));
    // At 20 kHz it cannot: a completed run that falls behind, differently per protocol.
    let sync = row("star", "20000", "sync");
    let latest = row("star", "20000", "latest");
    for r in [sync, latest] {
        assert_eq!(r[col("outcome")], "completed");
        assert!(number(r, "predicted_slack_s") < 0.0);
        assert!(number(r, "predicted_cycle_s") > 1.0 / 20000.0);
        assert!(number(r, "achieved_rate_hz") < 20000.0);
        assert!(number(r, "late_commands") > 0.0);
        assert!(number(r, "unused_samples") > 0.0);
    }
    assert_ne!(
        sync[col("trajectory_fnv1a")],
        latest[col("trajectory_fnv1a")],
        "under overload the channel policy decides which samples are used"
    );
    // The seq chain deadlocks over sync channels, at either rate, and runs over latest ones.
    for rate in ["800", "20000"] {
        assert_eq!(
            row("chain-seq-deadlock", rate, "sync")[col("outcome")],
            "deadlock"
        );
        assert_eq!(
            row("chain-seq-deadlock", rate, "latest")[col("outcome")],
            "completed"
        );
    }
    for figure in [
        "rate-error-NLCT.svg",
        "achieved-rate-NLCT.svg",
        "topologies-NLCT-800-Hz.svg",
    ] {
        let svg = std::fs::read_to_string(dir.join("a").join(figure)).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("star sync"),
            "{figure}"
        );
    }
    assert_eq!(csv, grid("b", "1"), "one thread or two, the same bytes");
    std::fs::remove_dir_all(&dir).ok();
}

/// A grid narrowed on the command line never writes over the whole grid's results.
#[test]
fn a_narrowed_sweep_gets_a_directory_of_its_own() {
    let work = std::env::temp_dir().join(format!("xpdcs-sweep-narrow-{}", std::process::id()));
    std::fs::create_dir_all(&work).unwrap();
    let root = env!("CARGO_MANIFEST_DIR");
    let config = std::fs::read_to_string("configs/fig4.toml")
        .unwrap()
        .replace(
            "robots/gmf_a500.urdf",
            &format!("{root}/configs/robots/gmf_a500.urdf"),
        )
        .replace(
            "laws = [",
            &format!("topologies = [\"{root}/topologies/star.toml\"]\nlaws = ["),
        );
    std::fs::write(work.join("fig4.toml"), config).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_xpdcs"))
        .args(["sweep", "fig4.toml", "--law", "pd", "--duration", "0.5"])
        .current_dir(&work)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(
        work.join("sweeps/fig4-law-pd-duration-0.5/results.csv")
            .is_file()
    );
    assert!(!work.join("sweeps/fig4").exists());
    std::fs::remove_dir_all(&work).ok();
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
        (
            "other-robot.toml",
            &[
                "variant 'three joints'",
                "a sweep compares cells of one robot",
            ][..],
        ),
        (
            "negative-duration.toml",
            &["sweep.duration_s", "-1 is out of range", ":10:"][..],
        ),
        (
            "made-up-nodes.toml",
            &[
                "sweep:",
                "= 281474976710656 network points, more than the 10000 cells",
            ][..],
        ),
        (
            "long-network-lists.toml",
            &[
                "sweep:",
                "= 22500 network points, more than the 10000 cells",
            ][..],
        ),
        (
            "unknown-cpu.toml",
            &["sweep.node.ctrl.cpu", "unknown processor 't9000'", ":10:"][..],
        ),
        (
            "unknown-node.toml",
            &["sweep.node.controller", "its nodes: ctrl, act0, act1"][..],
        ),
        (
            "depth-without-buffer.toml",
            &["sweep.protocol.depth", "add \"buffered\"", ":11:"][..],
        ),
        (
            "rate-out-of-range.toml",
            &["sweep.rate_hz", "1e9 is out of range", "100000 Hz"][..],
        ),
        (
            "variant-sets-swept-key.toml",
            &["variant 'fast' sets link_mbps", "also varies"][..],
        ),
        (
            "unknown-channel.toml",
            &["unknown variant `fifo`", ":10:"][..],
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

#[test]
fn a_grid_beyond_the_cell_limit_is_refused_before_it_is_built() {
    let dir = std::env::temp_dir().join(format!("xpdcs-sweep-huge-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // 3 laws x 4000 omegas: 12000 cells.
    let omegas: Vec<String> = (1..=4000).map(|i| format!("{}.0", 1 + i % 9)).collect();
    let robot = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/robots/gmf_a500.urdf");
    let text = std::fs::read_to_string("configs/fig5.toml")
        .unwrap()
        .replace("robots/gmf_a500.urdf", robot)
        .lines()
        .filter(|l| !l.starts_with("omega = ["))
        .map(|l| format!("{l}\n"))
        .collect::<String>()
        .replace(
            "[sweep]",
            &format!("[sweep]\nomega = [{}]", omegas.join(", ")),
        );
    let path = dir.join("huge.toml");
    std::fs::write(&path, text).unwrap();
    let started = std::time::Instant::now();
    let out = xpdcs(&[
        "sweep",
        path.to_str().unwrap(),
        "--out",
        dir.join("out").to_str().unwrap(),
    ]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("more than the 10000 a sweep may have"),
        "{err}"
    );
    assert!(
        started.elapsed().as_secs() < 10,
        "refused only after building the grid"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_signal_stops_the_whole_sweep_and_keeps_the_finished_cells() {
    let dir = std::env::temp_dir().join(format!("xpdcs-sweep-sig-{}", std::process::id()));
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_xpdcs"))
        .args([
            "sweep",
            "configs/fig5.toml",
            // Long enough that the signal at 4 s finds it running: 30 s cells ended all
            // twelve within 4 s once the plant took one evaluation a period.
            "--duration",
            "120",
            "--jobs",
            "2",
            "--out",
        ])
        .arg(&dir)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Let a few cells finish (each line of stderr after the first is a finished cell).
    std::thread::sleep(std::time::Duration::from_secs(4));
    let sent = std::process::Command::new("kill")
        .args(["-INT", &run.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let signalled = std::time::Instant::now();
    let out = run.wait_with_output().unwrap();
    let stopped = signalled.elapsed();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("interrupted by a signal"), "{err}");
    assert!(
        stopped < std::time::Duration::from_secs(5),
        "the sweep took {stopped:?} to stop"
    );
    // The finished cells go beside the output directory, which an interrupted sweep leaves.
    let beside = dir.with_file_name(format!(
        "{}.interrupted",
        dir.file_name().unwrap().to_string_lossy()
    ));
    assert!(err.contains(&beside.display().to_string()), "{err}");
    let csv = std::fs::read_to_string(beside.join("results.csv")).unwrap();
    std::fs::remove_dir_all(&beside).ok();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 12, "every cell has a row: {csv}");
    assert!(
        rows.iter().any(|r| r.contains(",interrupted,")),
        "cells stopped or never started are rows that say so: {csv}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
