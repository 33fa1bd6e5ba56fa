//! The runtime end to end: determinism across isolation modes, topology effects, late
//! commands, concurrent runs, realtime pacing.

use std::path::{Path, PathBuf};

use xpdcs_runtime::config::LawName;
use xpdcs_runtime::{Experiment, IsolationMode, Pacing, RunOptions, RunOutcome};
use xpdcs_topology::Topology;

fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

fn experiment(law: LawName) -> Experiment {
    Experiment::load(&repo("configs/fig4.toml"), None, Some(law)).unwrap_or_else(|e| panic!("{e}"))
}

fn run_file(
    topology: &Path,
    experiment: &Experiment,
    isolation: IsolationMode,
    duration_s: f64,
) -> RunOutcome {
    let t = Topology::load(topology).unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<&str> = experiment.robot.joint_names().collect();
    let bound = t.bind(&names).unwrap();
    let progress = xpdcs_runtime::run::Progress::default();
    let options = RunOptions {
        isolation,
        pacing: Pacing::Fast,
        duration_s: Some(duration_s),
        log: None,
        launcher: None,
        progress: Some(progress.clone()),
    };
    let outcome = xpdcs_runtime::run(bound, experiment, options).unwrap_or_else(|e| panic!("{e}"));
    // A progress display sees every cycle, the last one included.
    assert_eq!(
        progress.load(std::sync::atomic::Ordering::Relaxed),
        outcome.plan.cycles
    );
    outcome
}

fn run(
    topology: &str,
    experiment: &Experiment,
    isolation: IsolationMode,
    duration_s: f64,
) -> RunOutcome {
    run_file(
        &repo(&format!("topologies/{topology}.toml")),
        experiment,
        isolation,
        duration_s,
    )
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn trajectories_are_bit_identical_across_modes_and_repeats() {
    let e = experiment(LawName::Anlct);
    let a = run("star-host", &e, IsolationMode::Inline, 2.0);
    let b = run("star-host", &e, IsolationMode::Inline, 2.0);
    let c = run("star-host", &e, IsolationMode::Thread, 2.0);
    assert_eq!(a.record.true_q.len(), 1600 * 2);
    assert!(
        bits(&a.record.true_q) == bits(&b.record.true_q),
        "two inline runs differ"
    );
    assert!(
        bits(&a.record.true_q) == bits(&c.record.true_q),
        "inline and thread runs differ"
    );
    assert!(bits(&a.record.commanded) == bits(&c.record.commanded));
    // The arm really moved under the controller: this compares real trajectories.
    assert!(a.record.true_q.iter().any(|q| q.abs() > 0.5));
}

#[test]
fn every_message_arrives_and_is_counted() {
    let e = experiment(LawName::Nlct);
    let out = run("chain", &e, IsolationMode::Inline, 1.0);
    for c in &out.summary.channels {
        assert_eq!(
            c.messages, 800,
            "{}: every cycle's message, none lost",
            c.channel
        );
    }
    // act0 forwards act1's state and torque every cycle.
    assert_eq!(out.reports.iter().map(|r| r.forwarded).sum::<u64>(), 1600);
}

#[test]
fn the_far_joint_of_a_chain_has_the_longer_modeled_latency() {
    let e = experiment(LawName::Nlct);
    let star = run("star", &e, IsolationMode::Inline, 0.5).summary;
    let chain = run("chain", &e, IsolationMode::Inline, 0.5).summary;
    let latency = |s: &xpdcs_runtime::Summary, c: &str| {
        s.channels
            .iter()
            .find(|x| x.channel == c)
            .unwrap()
            .modeled_s
    };
    assert!(latency(&chain, "state1") > latency(&star, "state1"));
    assert!(latency(&chain, "torque1") > latency(&star, "torque1"));
}

/// A network at 4 kHz on 1 Mbit/s links: the star just meets its 250 us period, the chain
/// does not, so its commands land a cycle late and it tracks worse with the same law.
#[test]
fn a_network_slower_than_its_period_shows_late_commands_and_worse_tracking() {
    let dir = std::env::temp_dir().join(format!("xpdcs-slow-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let slow = |from: &str| {
        let text = std::fs::read_to_string(repo(&format!("topologies/{from}.toml")))
            .unwrap()
            .replace("rate_hz = 800.0", "rate_hz = 4000.0")
            .replace("link_mbps = 20.0", "link_mbps = 1.0");
        let path = dir.join(format!("{from}.toml"));
        std::fs::write(&path, text).unwrap();
        path
    };
    let e = experiment(LawName::Nlct);
    let star = run_file(&slow("star"), &e, IsolationMode::Inline, 2.0).summary;
    let chain = run_file(&slow("chain"), &e, IsolationMode::Inline, 2.0).summary;
    std::fs::remove_dir_all(&dir).ok();
    assert_eq!(star.late_commands, 0, "star slack {} s", star.slack_s);
    assert!(
        chain.slack_s < 0.0 && chain.late_commands > 0,
        "chain slack {} s, {} late",
        chain.slack_s,
        chain.late_commands
    );
    assert!(
        chain.joints[1].rms > star.joints[1].rms,
        "elbow RMS chain {} vs star {}",
        chain.joints[1].rms,
        star.joints[1].rms
    );
}

#[test]
fn concurrent_runs_do_not_see_each_other() {
    let e = experiment(LawName::Pd);
    let results: Vec<Vec<u64>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..4)
            .map(|i| {
                let e = &e;
                let mode = if i % 2 == 0 {
                    IsolationMode::Inline
                } else {
                    IsolationMode::Thread
                };
                s.spawn(move || bits(&run("star", e, mode, 1.0).record.true_q))
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for r in &results[1..] {
        assert!(*r == results[0], "a run saw another run's samples");
    }
}

#[test]
fn realtime_pacing_reports_jitter_and_overruns() {
    let e = experiment(LawName::Nlct);
    let t = Topology::load(&repo("topologies/star.toml")).unwrap();
    let names: Vec<&str> = e.robot.joint_names().collect();
    let options = RunOptions {
        isolation: IsolationMode::Inline,
        pacing: Pacing::Realtime,
        duration_s: Some(2.0),
        log: None,
        launcher: None,
        progress: None,
    };
    let out = xpdcs_runtime::run(t.bind(&names).unwrap(), &e, options).unwrap();
    let s = &out.summary;
    assert_eq!(
        out.record.jitter_ns.len(),
        1600,
        "one jitter sample per cycle"
    );
    assert!(s.jitter_p50_s.is_some() && s.jitter_p99_s.is_some() && s.jitter_max_s.is_some());
    assert!(s.overruns <= s.cycles);
    assert!(
        s.wall_s >= 1.9,
        "realtime pacing took {} s for 2 s",
        s.wall_s
    );
}

/// A run removes its root directory and leaves nothing under its prefix in /dev/shm.
#[test]
fn a_run_leaves_no_files_behind() {
    let e = experiment(LawName::Pd);
    let out = run("star", &e, IsolationMode::Thread, 0.2);
    assert!(
        !out.isolation.root.exists(),
        "{} is still there",
        out.isolation.root.display()
    );
    let left = std::fs::read_dir("/dev/shm")
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with(&out.isolation.prefix)
        })
        .count();
    assert_eq!(left, 0, "files under the run's prefix remain in /dev/shm");
}

/// A split controller (control law on one node, ANLCT's adaptation on another, estimates
/// exchanged each cycle) computes cycle k with the estimates of cycle k - 1: exactly what a
/// single node's ANLCT uses, so its trajectory equals the star's bit for bit.
#[test]
fn the_split_controller_reproduces_single_node_anlct() {
    let e = experiment(LawName::Anlct);
    let star = run("star", &e, IsolationMode::Inline, 2.0);
    for mode in [IsolationMode::Inline, IsolationMode::Thread] {
        let split = run("split-controller", &e, mode, 2.0);
        assert_eq!(
            split.summary.trajectory_fnv1a, star.summary.trajectory_fnv1a,
            "{mode:?}"
        );
        let estimates = split
            .summary
            .channels
            .iter()
            .find(|c| c.channel == "estimates")
            .unwrap();
        // The last cycle's estimates may still be in flight when the run stops.
        assert!(
            estimates.messages >= 1599,
            "{} estimate messages",
            estimates.messages
        );
    }
    let pd = experiment(LawName::Pd);
    let t = Topology::load(&repo("topologies/split-controller.toml")).unwrap();
    let names: Vec<&str> = pd.robot.joint_names().collect();
    let options = RunOptions {
        isolation: IsolationMode::Inline,
        pacing: Pacing::Fast,
        duration_s: Some(0.1),
        log: None,
        launcher: None,
        progress: None,
    };
    let err = xpdcs_runtime::run(t.bind(&names).unwrap(), &pd, options).unwrap_err();
    assert!(err.to_string().contains("use --controller anlct"), "{err}");
}
