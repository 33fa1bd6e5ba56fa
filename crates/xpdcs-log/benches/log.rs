//! The logger's own cost per cycle, JSON against protobuf, in one run: a 2-joint star's
//! records (one tick with /tf, four delivered messages) handed to a `Logger` for 16,000
//! cycles, each cycle also spinning 30 us untimed, as an inline run's own work does (an
//! inline NLCT run takes about 35 us a cycle). Prints, per encoding, the median over 7
//! interleaved rounds of
//!
//! - the run thread's time in the logger's calls per cycle (what logging costs the control
//!   path: filling and handing over records, and waiting if the logger falls behind);
//! - the logger thread's CPU time per cycle (encoding, compression, the file);
//! - the file's size per simulated second at 800 Hz.
//!
//! `cargo bench -p xpdcs-log --bench log`

use std::collections::BTreeMap;
use std::time::Instant;

use xpdcs_log::{Encoding, FrameTransform, LogHeader, Logger, MessageRecord};

const CYCLES: u64 = 16_000;
const RATE_HZ: f64 = 800.0;

fn header(encoding: Encoding) -> LogHeader {
    let kinematics = Box::new(|q: &[f64], out: &mut Vec<FrameTransform>| {
        out.clear();
        for (i, (parent, child)) in [("base", "upper_arm"), ("upper_arm", "forearm")]
            .into_iter()
            .enumerate()
        {
            let (s, c) = (0.5 * q[i]).sin_cos();
            out.push(FrameTransform {
                parent: parent.into(),
                child: child.into(),
                translation: [0.0, 0.0, 0.45 * i as f64],
                rotation: [0.0, 0.0, s, c],
                fixed: false,
            });
        }
    });
    LogHeader {
        joint_names: vec!["shoulder".into(), "elbow".into()],
        metadata: BTreeMap::new(),
        attachments: Vec::new(),
        robot_description: "<robot name=\"bench\"/>".into(),
        kinematics: Some(kinematics),
        estimates: None,
        channels: ["state0", "state1", "torque0", "torque1"]
            .iter()
            .map(|c| (c.to_string(), vec!["ctrl->act0".to_string()]))
            .collect(),
        rate_hz: RATE_HZ,
        selection: Default::default(),
        encoding,
        live: None,
    }
}

/// (run thread s per cycle in the logger's calls, logger CPU s per cycle, bytes per
/// simulated second)
fn round(encoding: Encoding, path: &std::path::Path) -> (f64, f64, f64) {
    let logger = Logger::create(path, header(encoding)).unwrap();
    let mut handing = 0.0;
    let period_ns = (1e9 / RATE_HZ) as u64;
    for k in 0..CYCLES {
        let t = k * period_ns;
        let x = k as f64 * 1e-3;
        // The run's own work, which the logger thread overlaps.
        let busy = Instant::now();
        while busy.elapsed().as_micros() < 30 {
            std::hint::spin_loop();
        }
        // The plant's values would be computed anyway: only the logger's calls are timed.
        let start = Instant::now();
        // As the engine does: every delivery before the sample is in.
        logger.settled(t).unwrap();
        logger
            .tick(|r| {
                r.cycle = k;
                r.t_ns = t;
                for j in 0..2 {
                    let phase = x * (j + 1) as f64;
                    r.true_position[j] = phase.sin();
                    r.true_velocity[j] = phase.cos();
                    r.measured_position[j] = phase.sin();
                    r.measured_velocity[j] = phase.cos();
                    r.reference_position[j] = phase.sin() + 1e-4 * phase.cos();
                    r.reference_velocity[j] = phase.cos();
                    r.commanded_torque[j] = 10.0 * phase.cos();
                    r.applied_torque[j] = 10.0 * phase.cos();
                    r.command_cycle[j] = k.saturating_sub(1);
                    r.command_delay_ns[j] = 38_300;
                }
                r.commands_applied = 2;
            })
            .unwrap();
        for c in 0..4u32 {
            logger
                .message(&MessageRecord {
                    channel: c,
                    seq: k,
                    cycle: k,
                    sent_ns: t + 1_000 * u64::from(c),
                    delivered_ns: t + 6_700 + 1_000 * u64::from(c),
                    hops: 1,
                    host_ns: 1_000 + k % 97,
                    ..MessageRecord::default()
                })
                .unwrap();
        }
        handing += start.elapsed().as_secs_f64();
    }
    // Before finish: the thread's time is gone with it (what finish adds is one chunk).
    let logger_cpu = logger_thread_cpu_s();
    let counts = logger.finish().unwrap();
    assert_eq!(counts["/joint_states"], CYCLES);
    let bytes = std::fs::metadata(path).unwrap().len() as f64;
    std::fs::remove_file(path).ok();
    (
        handing / CYCLES as f64,
        logger_cpu / CYCLES as f64,
        bytes / (CYCLES as f64 / RATE_HZ),
    )
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return; // `cargo test --benches` asks; there is nothing to list
    }
    let path = std::env::temp_dir().join(format!("xpdcs-log-bench-{}.mcap", std::process::id()));
    let encodings = [Encoding::Json, Encoding::Protobuf];
    let mut results: Vec<Vec<(f64, f64, f64)>> = vec![Vec::new(); encodings.len()];
    for _ in 0..7 {
        for (r, &e) in results.iter_mut().zip(&encodings) {
            r.push(round(e, &path));
        }
    }
    println!("logger, 2-joint star records, {CYCLES} cycles at 800 Hz, median of 7 rounds");
    println!("encoding   run thread us/cycle   logger CPU us/cycle   kB per simulated s");
    for (r, e) in results.iter_mut().zip(encodings) {
        let median = |f: fn(&(f64, f64, f64)) -> f64| {
            let mut v: Vec<f64> = r.iter().map(f).collect();
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        println!(
            "{:9} {:>20.2} {:>21.2} {:>20.0}",
            e.as_str(),
            median(|x| x.0) * 1e6,
            median(|x| x.1) * 1e6,
            median(|x| x.2) / 1e3
        );
    }
}

/// CPU time so far of the logger thread ("xpdcs-log"), s, from /proc (clock ticks of 10 ms:
/// over 16,000 cycles, a resolution of 0.6 us per cycle).
fn logger_thread_cpu_s() -> f64 {
    let Ok(tasks) = std::fs::read_dir("/proc/self/task") else {
        return f64::NAN;
    };
    for task in tasks.flatten() {
        let comm = std::fs::read_to_string(task.path().join("comm")).unwrap_or_default();
        if comm.trim() == "xpdcs-log" {
            let stat = std::fs::read_to_string(task.path().join("stat")).unwrap_or_default();
            let fields: Vec<&str> = stat
                .rsplit(')')
                .next()
                .unwrap_or("")
                .split_whitespace()
                .collect();
            let ticks = |i: usize| {
                fields
                    .get(i)
                    .and_then(|f| f.parse::<f64>().ok())
                    .unwrap_or(0.0)
            };
            // utime and stime: fields 14 and 15 of stat, 11 and 12 after the name.
            return (ticks(11) + ticks(12)) / 100.0;
        }
    }
    f64::NAN
}
