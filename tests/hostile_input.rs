//! One test per class of hostile input that once crashed, hung or printed NaN: bad
//! numbers in experiments (each a fixture in tests/fixtures/bad-config/), unstable runs,
//! unsafe outputs, and damaged or crafted logs. Every one exits 2 (or 1 for a valid run
//! that fails) with a located message, and none panics.

mod common;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use common::{read_log, star_log, stderr, xpdcs};

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("xpdcs-hostile-{}-{name}", std::process::id()))
}

/// Each fixture, where its error points, and what it says.
const BAD_CONFIGS: &[(&str, &str, &str)] = &[
    (
        "adaptation_gamma_inf.toml",
        ":10:26: controller.adaptation.gamma_m",
        "inf is out of range: allowed 1e-9 to 1e6",
    ),
    (
        "drive_an_integer.toml",
        ":21:16:",
        "expected a drive preset (ideal, fanuc-47, nsk-direct) or a table",
    ),
    (
        "drive_gear_ratio_half.toml",
        ":21:31: plant.drives.elbow.gear_ratio",
        "0.5 is out of range: allowed 1 to 10000",
    ),
    (
        "drive_ripple_cycles_nan.toml",
        ":21:49: plant.drives.elbow.ripple_cycles",
        "NaN is out of range",
    ),
    (
        "drive_rotor_inertia_nan.toml",
        ":21:34: plant.drives.elbow.rotor_inertia",
        "NaN is out of range: allowed 0 to 10 kg m^2",
    ),
    (
        "drive_rotor_without_stiffness.toml",
        ":21:16: plant.drives.elbow",
        "needs a gear stiffness",
    ),
    (
        "drive_stiffness_inf.toml",
        ":21:30: plant.drives.elbow.stiffness",
        "inf is out of range",
    ),
    (
        "drive_too_stiff_for_the_substep.toml",
        ": plant.drives.elbow",
        "too fast for the substep 1.25e-3 s: use at least 3x more substeps",
    ),
    (
        "drive_torque_limit_zero.toml",
        ":21:33: plant.drives.elbow.torque_limit",
        "0 is out of range: allowed 0.001 to 1e7 N m",
    ),
    (
        "drive_unknown_key.toml",
        ":21:18:",
        "unknown field `gear`, expected one of `preset`",
    ),
    (
        "drive_viscous_1e308.toml",
        ":21:28: plant.drives.elbow.viscous",
        "1e308 is out of range",
    ),
    (
        "duration_1e12.toml",
        ":3:14: duration_s",
        "1e12 is out of range: allowed 0.001 to 1e6 s",
    ),
    (
        "duration_nan.toml",
        ":3:14: duration_s",
        "NaN is out of range",
    ),
    (
        "fault_crash_until.toml",
        ":28:11: fault[0].until_s",
        "a crashed transputer does not come back",
    ),
    (
        "fault_delay_on_loss.toml",
        ":28:11: fault[0].delay_s",
        "delay_s does not apply to a link-loss fault",
    ),
    (
        "fault_probability_1.5.toml",
        ":27:15: fault[0].probability",
        "1.5 is out of range: allowed 0 to 1",
    ),
    (
        "fault_unknown_link.toml",
        ":26:8: fault[0].link",
        "no link direction 'act0->act1' in topologies/star.toml",
    ),
    (
        "fault_until_before_from.toml",
        ":28:11: fault[0].until_s",
        "until_s = 1 is not after from_s = 2",
    ),
    (
        "gain_1e308.toml",
        ":7:25: controller.gains.shoulder.kp",
        "1e308 is out of range: allowed 1e-6 to 1e9",
    ),
    (
        "gain_nan.toml",
        ":8:34: controller.gains.elbow.kd",
        "NaN is out of range",
    ),
    (
        "mass_scale_zero.toml",
        ":9:24: controller.model.mass_scale",
        "0 is out of range: allowed 0.01 to 100",
    ),
    (
        "model_payload_xyz_nan.toml",
        ":9:61: controller.model.payload_xyz",
        "NaN is out of range: allowed -100 to 100 m",
    ),
    (
        "payload_attach_nan.toml",
        ":21:39: plant.payload.attach_s",
        "NaN is out of range: allowed 0 to 1e6 s",
    ),
    (
        "payload_attach_negative.toml",
        ":21:39: plant.payload.attach_s",
        "-1 is out of range",
    ),
    (
        "payload_mass_1e308.toml",
        ":21:23: plant.payload.mass_kg",
        "1e308 is out of range: allowed 0.001 to 10000 kg",
    ),
    (
        "payload_xyz_nan.toml",
        ":21:55: plant.payload.link_xyz",
        "NaN is out of range",
    ),
    (
        "reference_amplitude_nan.toml",
        ":17:24: reference.joint.sines.amplitude",
        "NaN is out of range",
    ),
    (
        "reference_offset_1e308.toml",
        ":16:10: reference.joint.offset",
        "1e308 is out of range",
    ),
    (
        "reference_omega_inf.toml",
        ":17:37: reference.joint.sines.omega",
        "inf is out of range",
    ),
    (
        "safety_watchdog_negative.toml",
        ":25:20: safety.watchdog_periods",
        "-1 is out of range: allowed 0 to 100000 periods",
    ),
    (
        "safety_state_timeout_below_a_period.toml",
        ":26:25: safety.state_timeout_periods",
        "0.01 is out of range: allowed 1 to 100000 periods",
    ),
    (
        "safety_watchdog_below_a_period.toml",
        ":25:20: safety.watchdog_periods",
        "1e-9 is less than a period",
    ),
    (
        "sensor_counts_1e-300.toml",
        ":21:36: plant.sensors.elbow.counts_per_rev",
        "1e-300 counts per revolution is less than one count",
    ),
    (
        "sensor_delay_1e300.toml",
        ":21:29: plant.sensors.elbow.delay_s",
        "1e300 is out of range: allowed 0 to 1 s",
    ),
    (
        "sensor_delay_1e6.toml",
        ":21:29: plant.sensors.elbow.delay_s",
        "1e6 is out of range",
    ),
    (
        "sensor_not_a_table.toml",
        ":21:17:",
        "expected a sensor table, e.g. { counts_per_rev",
    ),
    (
        "substeps_2e31.toml",
        ":19:12: plant.substeps",
        "2147483648 is out of range: allowed 1 to 1000",
    ),
];

/// `run` and `check --config` refuse every bad experiment with one message, located.
#[test]
fn every_bad_number_is_a_located_error_from_run_and_check_alike() {
    let dir = Path::new("tests/fixtures/bad-config");
    let mut listed: Vec<&str> = BAD_CONFIGS.iter().map(|(f, _, _)| *f).collect();
    listed.sort_unstable();
    let mut present: Vec<String> =
        std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(dir))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
    present.sort_unstable();
    assert_eq!(present, listed, "every fixture is listed, and only those");
    for (file, at, text) in BAD_CONFIGS {
        let path = dir.join(file);
        let path = path.to_str().unwrap();
        let run = xpdcs(&[
            "run",
            "topologies/star.toml",
            "--config",
            path,
            "--duration",
            "0.01",
            "--json",
        ]);
        let check = xpdcs(&["check", "topologies/star.toml", "--config", path]);
        let err = stderr(&run);
        assert_eq!(run.status.code(), Some(2), "{file}: {err}");
        assert_eq!(check.status.code(), Some(2), "{file}: {}", stderr(&check));
        assert_eq!(err, stderr(&check), "{file}: run and check disagree");
        assert!(
            err.starts_with(&format!("error: {path}{at}")) && err.contains(text),
            "{file}: expected '{path}{at}' and '{text}' in: {err}"
        );
        assert!(
            err.contains("hint:") && !err.contains("panicked"),
            "{file}: {err}"
        );
    }
}

/// An unstable loop is a failed run (exit 1) that says so, never inf norms with exit 0;
/// its log is finished and holds the cycles before.
#[test]
fn a_diverging_run_fails_and_leaves_its_log() {
    let config = temp("unstable.toml");
    let text = std::fs::read_to_string("configs/fig4.toml")
        .unwrap()
        .replace(
            "robots/gmf_a500.urdf",
            concat!(env!("CARGO_MANIFEST_DIR"), "/configs/robots/gmf_a500.urdf"),
        )
        .replace("kp = 2500.0", "kp = 1e9")
        // With the URDF's limits the monitor would brake the arm to a safe stop first.
        + "\n[safety]\nlimits = \"off\"\n";
    std::fs::write(&config, text).unwrap();
    let log = temp("unstable.mcap");
    let out = xpdcs(&[
        "run",
        "topologies/star.toml",
        "--config",
        config.to_str().unwrap(),
        "--out",
        log.to_str().unwrap(),
        "--json",
    ]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("diverged at cycle ") && err.contains("shoulder |e| = "),
        "{err}"
    );
    let printed: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        printed["outcome"], "diverged",
        "no summary, only the outcome"
    );
    assert!(printed.get("joints").is_none());
    let counts = read_log(&log);
    assert!(counts["/joint_states"] > 0, "{counts:?}");
    // Without its end-of-run records the log reads as a partial run, marked so.
    let report = xpdcs(&["report", log.to_str().unwrap(), "--json"]);
    assert!(report.status.success(), "{}", stderr(&report));
    let partial: serde_json::Value = serde_json::from_slice(&report.stdout).unwrap();
    assert_eq!(partial["partial"], true);
    assert_eq!(partial["outcome"], "interrupted");
    assert!(partial["cycles"].as_u64().unwrap() > 0);
    for f in [config, log] {
        std::fs::remove_file(f).ok();
    }
}

/// Outputs are never half-written, never an input, and an unusable one is bad input.
#[test]
fn outputs_are_atomic_and_never_replace_an_input() {
    let config = temp("input.toml");
    std::fs::copy("configs/fig4.toml", &config).unwrap();
    let before = std::fs::read(&config).unwrap();
    for (out, needle) in [
        ("configs/fig4.toml", "is an input of this run"),
        ("topologies/star.toml", "is an input of this run"),
        ("configs/robots/gmf_a500.urdf", "is an input of this run"),
        ("/nonexistent-dir/run.mcap", "does not exist"),
        ("/tmp", "is not a regular file"),
        ("/dev/null", "is not a regular file"),
    ] {
        let run = xpdcs(&[
            "run",
            "topologies/star.toml",
            "--duration",
            "0.01",
            "--out",
            out,
        ]);
        assert_eq!(run.status.code(), Some(2), "{out}: {}", stderr(&run));
        assert!(stderr(&run).contains(needle), "{out}: {}", stderr(&run));
    }
    assert_eq!(std::fs::read(&config).unwrap(), before);
    // Two runs with one --out: both finish, and what is left is one whole log.
    let log = temp("shared.mcap");
    let spawn = || {
        std::process::Command::new(env!("CARGO_BIN_EXE_xpdcs"))
            .args([
                "run",
                "topologies/star.toml",
                "--duration",
                "2",
                "--json",
                "--out",
            ])
            .arg(&log)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn(), spawn());
    for run in [a, b] {
        let out = run.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    assert_eq!(read_log(&log)["/joint_states"], 1600);
    let report = xpdcs(&["report", log.to_str().unwrap()]);
    assert!(report.status.success(), "{}", stderr(&report));
    let leftovers: Vec<_> = std::fs::read_dir(std::env::temp_dir())
        .unwrap()
        .flatten()
        .filter(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.contains(&format!("xpdcs-hostile-{}-shared", std::process::id()))
                && name.ends_with(".partial")
        })
        .collect();
    assert!(leftovers.is_empty(), "temporary logs left: {leftovers:?}");
    for f in [config, log] {
        std::fs::remove_file(f).ok();
    }
}

fn report_fails(path: &Path, needle: &str) {
    let started = Instant::now();
    let out = xpdcs(&["report", path.to_str().unwrap()]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{}: {err}", path.display());
    assert!(
        err.contains(needle) && !err.contains("panicked"),
        "{}: '{needle}' not in {err}",
        path.display()
    );
    assert!(
        started.elapsed() < Duration::from_secs(10),
        "{}: slow",
        path.display()
    );
}

/// Damaged logs: a changed byte inside a chunk, a record length of 2^64 - 1, a wrong CRC,
/// a crafted rate; and inputs that are not files at all.
#[test]
fn damaged_and_crafted_logs_are_named_errors() {
    let log = temp("good.mcap");
    let bytes = star_log(&log, "1");
    // The first chunk record (opcode 0x06) after the magic and the header.
    let mut at = 8;
    let chunk = loop {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if bytes[at] == 0x06 {
            break at;
        }
        at += 9 + len;
    };
    let write = |name: &str, data: &[u8]| {
        let p = temp(name);
        std::fs::write(&p, data).unwrap();
        p
    };
    // A byte of compressed records, changed.
    let mut flipped = bytes.clone();
    flipped[chunk + 200] ^= 0x40;
    report_fails(
        &write("flipped.mcap", &flipped),
        &format!("corrupted at byte {chunk}"),
    );
    // The header's record length set to 2^64 - 1.
    let mut huge = bytes.clone();
    huge[9..17].copy_from_slice(&u64::MAX.to_le_bytes());
    report_fails(
        &write("huge.mcap", &huge),
        "corrupted at byte 8 (after 0 messages): a record (opcode 0x01) claims 18446744073709551615 bytes",
    );
    // The chunk's CRC (after two times and the size: 9 + 24 bytes in), changed.
    let mut crc = bytes.clone();
    crc[chunk + 9 + 24] ^= 1;
    report_fails(&write("crc.mcap", &crc), "a chunk's CRC does not match");
    // Half a file.
    report_fails(
        &write("half.mcap", &bytes[..bytes.len() / 2]),
        "truncated after",
    );
    // Not regular files: a directory, a device that never ends.
    report_fails(Path::new("/dev/zero"), "not a regular file");
    report_fails(Path::new("/tmp"), "not a regular file");
    // A FIFO would block a reader forever.
    let fifo = temp("fifo.mcap");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    report_fails(&fifo, "not a regular file");
    // Every reader of logs names the file it cannot read.
    for command in [
        &["export", "/dev/zero", "--csv", "/tmp/xpdcs-never-written"][..],
        &[
            "recover",
            "/dev/zero",
            "-o",
            "/tmp/xpdcs-never-written.mcap",
        ][..],
        &["report", "/dev/zero", "--plot", "/tmp/xpdcs-never-written"][..],
    ] {
        let out = xpdcs(command);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{command:?}: {err}");
        assert!(
            err.contains("/dev/zero: cannot read the file: it is not a regular file"),
            "{command:?}: {err}"
        );
    }
    for rate in ["0", "NaN", "-800"] {
        report_fails(
            &write("crafted.mcap", &crafted(rate)),
            "metadata rate_hz is not a rate a run can have",
        );
    }
    for name in ["good", "flipped", "huge", "crc", "half", "fifo", "crafted"] {
        std::fs::remove_file(temp(&format!("{name}.mcap"))).ok();
    }
}

/// A well-formed MCAP file that claims to be a run log with this rate.
fn crafted(rate_hz: &str) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    {
        let mut w = mcap::Writer::new(&mut out).unwrap();
        let metadata = [
            ("rate_hz", rate_hz),
            ("joints", "shoulder,elbow"),
            ("topology", "star"),
            ("robot", "gmf_a500"),
            ("law", "pd"),
            ("isolation", "inline"),
            ("pacing", "fast"),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
        w.write_metadata(&mcap::records::Metadata {
            name: "xpdcs.run".into(),
            metadata,
        })
        .unwrap();
        let schema = w.add_schema("e", "jsonschema", b"{}").unwrap();
        let channel = w
            .add_channel(schema, "/joint_states", "json", &Default::default())
            .unwrap();
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: 0,
            log_time: 0,
            publish_time: 0,
        };
        w.write_to_known_channel(&header, br#"{"shoulder": 0.1, "elbow": 0.2}"#)
            .unwrap();
        w.finish().unwrap();
    }
    out.into_inner()
}

/// A fresh directory of this test's own.
fn fresh_dir(name: &str) -> PathBuf {
    let dir = temp(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn run_in(dir: &Path, args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_xpdcs"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap()
}

/// `out` was refused as bad input saying `needle`, and `kept` still holds `text`.
fn refused_and_kept(out: &std::process::Output, needle: &str, kept: &Path, text: &str) {
    assert_eq!(out.status.code(), Some(2), "{}", stderr(out));
    assert!(stderr(out).contains(needle), "{}", stderr(out));
    assert_eq!(
        std::fs::read_to_string(kept).unwrap(),
        text,
        "{}",
        kept.display()
    );
}

/// A sweep writes into its own or an earlier sweep's directory, whatever `--out`'s spelling,
/// and never removes a file it did not write; a killed sweep's staging directory goes.
#[test]
fn a_sweep_never_removes_what_it_did_not_write() {
    let dir = fresh_dir("sweep-out");
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/fig4.toml");
    let config = config.to_str().unwrap();
    let sweep =
        |cwd: &Path, out: &str| run_in(cwd, &["sweep", config, "--duration", "0.05", "--out", out]);
    let first = sweep(&dir, "res");
    assert!(first.status.success(), "{}", stderr(&first));
    let res = dir.join("res");
    std::fs::write(res.join("notes.txt"), "mine").unwrap();
    // A sweep killed there left its staging directory (its pid is gone).
    let abandoned = dir.join(".res.partial-4194304999");
    std::fs::create_dir_all(&abandoned).unwrap();
    for (cwd, out) in [(&res, "."), (&res, "../res"), (&dir, "res/")] {
        let again = sweep(cwd, out);
        assert!(again.status.success(), "{out}: {}", stderr(&again));
        assert_eq!(
            std::fs::read_to_string(res.join("notes.txt")).unwrap(),
            "mine",
            "{out}"
        );
        assert!(res.join("results.csv").is_file(), "{out}");
    }
    assert!(
        !abandoned.exists(),
        "a killed sweep's staging directory is left"
    );
    // A directory of the user's that holds no sweep's results is refused, and left as it was.
    let mine = dir.join("mine");
    std::fs::create_dir_all(&mine).unwrap();
    std::fs::write(mine.join("results.md"), "my notes").unwrap();
    refused_and_kept(
        &sweep(&dir, "mine"),
        "holds no sweep's results",
        &mine.join("results.md"),
        "my notes",
    );
    let root = sweep(&dir, "/");
    assert_eq!(root.status.code(), Some(2), "{}", stderr(&root));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Export and run replace only files that xpdcs wrote, and never their input.
#[test]
fn export_and_run_never_replace_an_input_or_a_file_xpdcs_did_not_write() {
    let dir = fresh_dir("export-out");
    let log = dir.join("joint_states.csv");
    std::fs::write(&log, star_log(&dir.join("log.mcap"), "0.05")).unwrap();
    let before = std::fs::read(&log).unwrap();
    let export = |csv: &Path| {
        xpdcs(&[
            "export",
            log.to_str().unwrap(),
            "--csv",
            csv.to_str().unwrap(),
        ])
    };
    // The input's own directory, where its CSV would take its name.
    let into_input = export(&dir);
    assert_eq!(into_input.status.code(), Some(2), "{}", stderr(&into_input));
    assert!(
        stderr(&into_input).contains("is an input of this export"),
        "{}",
        stderr(&into_input)
    );
    assert_eq!(std::fs::read(&log).unwrap(), before);
    // A file of the user's with an export's name.
    let theirs = dir.join("theirs");
    std::fs::create_dir_all(&theirs).unwrap();
    std::fs::write(theirs.join("tf.csv"), "mine").unwrap();
    refused_and_kept(
        &export(&theirs),
        "xpdcs did not write it",
        &theirs.join("tf.csv"),
        "mine",
    );
    // Its own earlier export is replaced.
    let ours = dir.join("ours");
    for _ in 0..2 {
        let out = export(&ours);
        assert!(out.status.success(), "{}", stderr(&out));
    }
    // run --out: a file that is not an xpdcs log stays.
    let not_a_log = dir.join("notes.mcap");
    std::fs::write(&not_a_log, "mine").unwrap();
    let run = xpdcs(&[
        "run",
        "topologies/star.toml",
        "--duration",
        "0.05",
        "--out",
        not_a_log.to_str().unwrap(),
    ]);
    assert_eq!(run.status.code(), Some(2), "{}", stderr(&run));
    assert_eq!(std::fs::read_to_string(&not_a_log).unwrap(), "mine");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A reader that closes its end early (`xpdcs check | head`) ends no command with a panic.
#[test]
fn a_closed_pipe_is_no_panic() {
    use std::io::Read;
    let cases: &[&[&str]] = &[
        &["check", "topologies/star.toml"],
        &["model", "configs/robots/puma560.urdf"],
        &["run", "topologies/star.toml", "--duration", "0.2"],
    ];
    for args in cases {
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_xpdcs"))
            .args(*args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take());
        let status = child.wait().unwrap();
        let mut err = String::new();
        child
            .stderr
            .take()
            .unwrap()
            .read_to_string(&mut err)
            .unwrap();
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert_eq!(status.code(), Some(0), "{args:?}: {err}");
    }
    // A closed standard error (`xpdcs run 2>&1 | true`) loses the diagnostics, not the exit
    // code: a refused file still exits 2, a run still exits 0, neither 101.
    let cases: &[(&[&str], i32)] = &[
        (&["check", "tests/fixtures/no-such-topology.toml"], 2),
        (&["run", "topologies/star.toml", "--duration", "0.2"], 0),
    ];
    for (args, code) in cases {
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_xpdcs"))
            .args(*args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stderr.take());
        assert_eq!(child.wait().unwrap().code(), Some(*code), "{args:?}");
    }
}

/// A run is a whole number of periods: a duration between two is refused with both
/// neighbours named, never rounded to a length the user did not ask for.
#[test]
fn a_duration_between_two_periods_is_refused_not_rounded() {
    let star =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("topologies/star.toml"))
            .unwrap();
    let slow = temp("one-hz.toml");
    std::fs::write(&slow, star.replace("rate_hz = 800.0", "rate_hz = 1.0")).unwrap();
    let slow = slow.to_str().unwrap();
    let cases: &[(&str, &str, &str)] = &[
        (slow, "0.5", "is 0.5 periods, not a whole number"),
        (
            slow,
            "2.5",
            "make the duration 2 s (2 cycles) or 3 s (3 cycles)",
        ),
        (
            "topologies/star.toml",
            "0.001",
            "make the duration 0.00125 s (1 cycle)",
        ),
    ];
    for (topology, duration, text) in cases {
        for command in ["run", "check"] {
            let out = xpdcs(&[command, topology, "--duration", duration]);
            let err = stderr(&out);
            assert_eq!(out.status.code(), Some(2), "{command} {duration}: {err}");
            assert!(err.contains(text), "{command} {duration}: {err}");
        }
    }
    // Decimal spellings of a whole count run: 0.1 s x 800 Hz is 80.00000000000001.
    let out = xpdcs(&["run", "topologies/star.toml", "--duration", "0.1", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    std::fs::remove_file(slow).unwrap();
}

/// Whether process `pid` catches signal number `signo` (its /proc status's SigCgt mask).
fn catches(pid: u32, signo: u32) -> bool {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("SigCgt:"))
        .and_then(|mask| u64::from_str_radix(mask.trim(), 16).ok())
        .is_some_and(|mask| mask & (1 << (signo - 1)) != 0)
}

/// SIGINT, SIGTERM and SIGHUP at any moment of a run, from the first instant it can catch
/// them (before it has read its files), end it with exit 1 and the signal named, a finished
/// log and no shared memory left.
#[test]
fn a_signal_at_any_moment_leaves_a_finished_log() {
    // (signal, its number, isolation, ms after the run catches it)
    for (signal, signo, isolation, after_ms) in [
        ("HUP", 1, "inline", 0),
        ("TERM", 15, "thread", 0),
        ("HUP", 1, "thread", 20),
        ("INT", 2, "process", 0),
        ("TERM", 15, "process", 300),
    ] {
        let log = temp(&format!("signal-{signal}-{isolation}-{after_ms}.mcap"));
        let child = std::process::Command::new(env!("CARGO_BIN_EXE_xpdcs"))
            .args(["run", "topologies/star.toml", "--duration", "60"])
            .args(["--isolation", isolation, "--out"])
            .arg(&log)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let pid = child.id();
        let started = Instant::now();
        while !catches(pid, signo) {
            assert!(
                started.elapsed() < Duration::from_secs(10),
                "the run never caught SIG{signal}"
            );
            std::thread::sleep(Duration::from_micros(200));
        }
        std::thread::sleep(Duration::from_millis(after_ms));
        let sent = std::process::Command::new("kill")
            .args([&format!("-{signal}"), &pid.to_string()])
            .status()
            .unwrap();
        assert!(sent.success());
        let out = child.wait_with_output().unwrap();
        let case = format!("{signal} {after_ms} ms after it is caught, {isolation}");
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{case}: {err}");
        assert!(err.contains("interrupted by a signal"), "{case}: {err}");
        assert!(!err.contains("iceoryx2"), "{case}: {err}");
        // Finished: a summary section, every record readable.
        read_log(&log);
        // Runs name their shared memory with a prefix that starts with the launcher's pid.
        let prefix = format!("x{pid}_");
        let left: Vec<String> = std::fs::read_dir("/dev/shm")
            .map(|d| {
                d.flatten()
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .filter(|n| n.starts_with(&prefix))
                    .collect()
            })
            .unwrap_or_default();
        assert!(left.is_empty(), "{case}: {left:?}");
        std::fs::remove_file(&log).unwrap();
    }
}

/// A change to one message's JSON.
type Edit<'a> = &'a dyn Fn(&mut serde_json::Value);

/// A JSON run log with `edit` applied to every message of `topic`, as a crafted file would.
fn edited_log(source: &[u8], topic: &str, edit: Edit) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    {
        let mut w = mcap::Writer::new(&mut out).unwrap();
        let summary = mcap::Summary::read(source).unwrap().unwrap();
        for m in &summary.metadata_indexes {
            let meta = mcap::read::metadata(source, m).unwrap();
            w.write_metadata(&meta).unwrap();
        }
        let mut channels = std::collections::HashMap::new();
        for message in mcap::MessageStream::new(source).unwrap() {
            let message = message.unwrap();
            let c = &message.channel;
            let id = *channels.entry(c.id).or_insert_with(|| {
                let s = c.schema.as_ref().unwrap();
                let schema = w.add_schema(&s.name, &s.encoding, &s.data).unwrap();
                w.add_channel(schema, &c.topic, &c.message_encoding, &c.metadata)
                    .unwrap()
            });
            let mut data = message.data.into_owned();
            if c.topic == topic {
                let mut v: serde_json::Value = serde_json::from_slice(&data).unwrap();
                edit(&mut v);
                data = serde_json::to_vec(&v).unwrap();
            }
            let header = mcap::records::MessageHeader {
                channel_id: id,
                sequence: message.sequence,
                log_time: message.log_time,
                publish_time: message.publish_time,
            };
            w.write_to_known_channel(&header, &data).unwrap();
        }
        w.finish().unwrap();
    }
    out.into_inner()
}

/// report checks what a log says of its run for sense before it prints it: a crafted
/// end-of-run record or sample is a named error, never a summary.
#[test]
fn report_prints_no_value_a_run_cannot_have() {
    let source = temp("sense.mcap");
    let run = xpdcs(&[
        "run",
        "topologies/star.toml",
        "--duration",
        "0.1",
        "--log-encoding",
        "json",
        "--out",
        source.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let bytes = std::fs::read(&source).unwrap();
    let cases: [(&str, &str, Edit, &str); 4] = [
        (
            "/run/end",
            "slack",
            &|v| {
                v["slack_s"] = (-1.0).into();
                v["predicted_fits"] = true.into();
            },
            "slack_s = -1 with predicted_fits = true",
        ),
        (
            "/run/end",
            "wall",
            &|v| v["wall_s"] = (-3.0).into(),
            "wall_s = -3",
        ),
        (
            "/joint_states",
            "late",
            &|v| v["late_commands"] = 1e300.into(),
            "late_commands = 1e300 is not a count",
        ),
        (
            "/net/nodes",
            "busy",
            &|v| v["cpu_busy"] = 7.0.into(),
            "cpu_busy = 7",
        ),
    ];
    for (topic, name, edit, needle) in cases {
        let crafted = temp(&format!("sense-{name}.mcap"));
        std::fs::write(&crafted, edited_log(&bytes, topic, edit)).unwrap();
        let out = xpdcs(&["report", crafted.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "{name}: {}", stderr(&out));
        assert!(stderr(&out).contains(needle), "{name}: {}", stderr(&out));
        assert!(out.stdout.is_empty(), "{name}: a summary was printed");
        std::fs::remove_file(&crafted).unwrap();
    }
    // The log as written still reports.
    let fine = xpdcs(&["report", source.to_str().unwrap()]);
    assert!(fine.status.success(), "{}", stderr(&fine));
    std::fs::remove_file(&source).unwrap();
}

/// `log` with every chunk claiming `size` bytes uncompressed and its CRC left out (0 means
/// unchecked in MCAP), so that nothing but the claim itself can stop a reader.
fn chunks_claiming(log: &[u8], size: u64) -> Vec<u8> {
    let mut bytes = log.to_vec();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let opcode = bytes[at];
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if opcode == 0x06 {
            // Chunk: message start and end times, then uncompressed size and CRC.
            let body = at + 9;
            bytes[body + 16..body + 24].copy_from_slice(&size.to_le_bytes());
            bytes[body + 24..body + 28].copy_from_slice(&0u32.to_le_bytes());
        }
        if opcode == 0x0f {
            break;
        }
        at += 9 + len;
    }
    bytes
}

/// A length read from a damaged file is checked before anything is allocated: under a
/// 4 GiB address-space cap, chunks that claim 256 MiB to 2^63 bytes are refused by report
/// and export, and recover keeps what came before them, none aborting.
#[test]
fn a_claimed_length_is_checked_before_it_is_allocated() {
    let dir = fresh_dir("claims");
    let source = star_log(&dir.join("run.mcap"), "3");
    for size in [256 << 20, (256 << 20) + 1, 1 << 32, 1 << 63] {
        let damaged = dir.join("damaged.mcap");
        std::fs::write(&damaged, chunks_claiming(&source, size)).unwrap();
        let damaged = damaged.to_str().unwrap();
        let fixed = dir.join("fixed.mcap");
        let _ = std::fs::remove_file(&fixed);
        let csv = dir.join("csv");
        let commands: [(&[&str], i32); 3] = [
            (&["report", damaged], 2),
            (&["export", damaged, "--csv", csv.to_str().unwrap()], 2),
            (&["recover", damaged, "-o", fixed.to_str().unwrap()], 0),
        ];
        for (args, code) in commands {
            let out = std::process::Command::new("sh")
                .arg("-c")
                .arg(r#"ulimit -v 4194304 && exec "$0" "$@""#)
                .arg(env!("CARGO_BIN_EXE_xpdcs"))
                .args(args)
                .current_dir(env!("CARGO_MANIFEST_DIR"))
                .output()
                .unwrap();
            let err = stderr(&out);
            let case = format!("{} with chunks of {size} bytes", args[0]);
            assert_eq!(out.status.code(), Some(code), "{case}: {err}");
            assert!(
                err.contains("corrupted at byte") || code == 0,
                "{case}: {err}"
            );
        }
        // What recover kept is a finished log (a summary and footer), short of the chunks.
        let kept = std::fs::read(&fixed).unwrap();
        assert!(
            mcap::Summary::read(&kept).unwrap().is_some(),
            "{size}: unfinished"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
