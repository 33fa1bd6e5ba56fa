//! Whole-cycle cost of a run (NLCT on the paper's star, figure 4) per isolation mode, with
//! the rapier plant and with the RK4 oracle; and the host's wall-clock time of one iceoryx2
//! hop. `cargo bench --bench runtime`: criterion times one simulated second in process (set-up
//! included); the lines printed first give the cost per cycle of 10 s runs (median of five),
//! simulated seconds per wall second and the hop's percentiles, including process isolation
//! (through the xpdcs binary, which is built by `cargo build --release` first).

use std::path::{Path, PathBuf};

use criterion::{Criterion, criterion_group, criterion_main};
use xpdcs_control::{Laws, NLCT};
use xpdcs_log::Encoding;
use xpdcs_plant::ArmModel;
use xpdcs_runtime::{Experiment, IsolationMode, RunOptions};
use xpdcs_topology::Topology;

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

fn once(e: &Experiment, isolation: IsolationMode, seconds: f64) -> xpdcs_runtime::Summary {
    let t = Topology::load(&repo("topologies/star.toml")).unwrap();
    let names: Vec<&str> = e.robot.joint_names().collect();
    let options = RunOptions {
        duration_s: Some(seconds),
        ..RunOptions::new(isolation)
    };
    xpdcs_runtime::run(t.bind(&names).unwrap(), e, options)
        .unwrap()
        .summary
}

/// The figure 4 experiment with NLCT, the law every bench here runs.
fn fig4_nlct() -> Experiment {
    Experiment::load(
        &repo("configs/fig4.toml"),
        None,
        Some(NLCT),
        &Laws::builtin(),
    )
    .unwrap()
}

fn runtime(c: &mut Criterion) {
    let mut group = c.benchmark_group("star_nlct_1s");
    group.sample_size(10);
    for (plant, model) in [
        ("rapier", ArmModel::Rapier),
        ("analytic", ArmModel::Analytic),
    ] {
        let mut e = fig4_nlct();
        e.plant.model = model;
        for (mode, isolation) in [
            ("inline", IsolationMode::Inline),
            ("thread", IsolationMode::Thread),
        ] {
            // Cost per cycle without the set-up a 1 s run includes: the median of five runs
            // of 8000 cycles.
            let mut runs: Vec<xpdcs_runtime::Summary> =
                (0..5).map(|_| once(&e, isolation, 10.0)).collect();
            runs.sort_by(|a, b| a.wall_s.total_cmp(&b.wall_s));
            let s = &runs[2];
            let hop = &s.channels[0];
            println!(
                "{plant}/{mode}: {:.2} us per cycle ({:.1} simulated s per wall s, median of 5 runs of {} cycles); one hop ({}) host p50 {:.1} us, p99 {:.1} us",
                s.wall_s / s.cycles as f64 * 1e6,
                s.realtime_factor,
                s.cycles,
                hop.channel,
                hop.host_p50_s * 1e6,
                hop.host_p99_s * 1e6
            );
            group.bench_function(format!("{plant}_{mode}"), |b| {
                b.iter(|| once(&e, isolation, 1.0))
            });
        }
    }
    group.finish();
    // Logging: the same 10 s run without a log and with one in each encoding, interleaved so
    // that the machine's drift falls on all three alike.
    let mut e = fig4_nlct();
    e.plant.model = ArmModel::Rapier;
    let log = std::env::temp_dir().join(format!("xpdcs-bench-{}.mcap", std::process::id()));
    let t = Topology::load(&repo("topologies/star.toml")).unwrap();
    let names: Vec<&str> = e.robot.joint_names().collect();
    let timed = |encoding: Option<Encoding>| {
        let options = RunOptions {
            duration_s: Some(10.0),
            log: encoding.map(|_| log.clone()),
            log_encoding: encoding.unwrap_or_default(),
            ..RunOptions::new(IsolationMode::Inline)
        };
        let wall = xpdcs_runtime::run(t.clone().bind(&names).unwrap(), &e, options)
            .unwrap()
            .summary
            .wall_s;
        let bytes = std::fs::metadata(&log).map(|m| m.len()).unwrap_or(0);
        std::fs::remove_file(&log).ok();
        (wall, bytes)
    };
    let encodings = [Encoding::Json, Encoding::Protobuf];
    let mut plain = Vec::new();
    let mut logged: Vec<Vec<(f64, u64)>> = vec![Vec::new(); encodings.len()];
    for _ in 0..7 {
        plain.push(timed(None).0);
        for (runs, &encoding) in logged.iter_mut().zip(&encodings) {
            runs.push(timed(Some(encoding)));
        }
    }
    plain.sort_by(f64::total_cmp);
    let cycles = 8000.0;
    for (runs, encoding) in logged.iter_mut().zip(encodings) {
        runs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (wall, bytes) = runs[runs.len() / 2];
        println!(
            "logging {:8} (rapier/inline NLCT, median of {}): {:5.2} us per cycle added to the run's wall time ({:.3} s vs {:.3} s unlogged for 8000 cycles); {:.0} kB per simulated second",
            encoding.as_str(),
            runs.len(),
            (wall - plain[plain.len() / 2]) / cycles * 1e6,
            wall,
            plain[plain.len() / 2],
            bytes as f64 / 10.0 / 1e3
        );
    }
    let exe = repo("target/release/xpdcs");
    if exe.exists() {
        let out = std::process::Command::new(&exe)
            .args([
                "run",
                "topologies/star.toml",
                "--controller",
                "nlct",
                "--duration",
                "10",
                "--isolation",
                "process",
                "--json",
            ])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .unwrap();
        let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        println!(
            "rapier/process: {:.1} simulated s per wall s; one hop (state0) p50 {:.1} us, p99 {:.1} us",
            doc["realtime_factor"].as_f64().unwrap(),
            doc["channels"][0]["host_p50_s"].as_f64().unwrap() * 1e6,
            doc["channels"][0]["host_p99_s"].as_f64().unwrap() * 1e6
        );
    }
}

criterion_group!(benches, runtime);
criterion_main!(benches);
