//! The emulation end to end: determinism across isolation modes, agreement with the static
//! model where its assumptions hold, what happens where they do not (overload, deadlock),
//! topology and link-rate effects, concurrent runs, realtime pacing.

use std::path::{Path, PathBuf};

use xpdcs_control::{ANLCT, Laws, NLCT, PD};
use xpdcs_runtime::{Experiment, IsolationMode, Pacing, RunOptions, RunOutcome};
use xpdcs_topology::Topology;

fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

fn experiment(law: &str) -> Experiment {
    Experiment::load(
        &repo("configs/fig4.toml"),
        None,
        Some(law),
        &Laws::builtin(),
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

fn options(isolation: IsolationMode, duration_s: f64) -> RunOptions {
    RunOptions {
        duration_s: Some(duration_s),
        ..RunOptions::new(isolation)
    }
}

fn run_file(topology: &Path, experiment: &Experiment, options: RunOptions) -> RunOutcome {
    let t = Topology::load(topology).unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<&str> = experiment.robot.joint_names().collect();
    let bound = t.bind(&names).unwrap();
    let progress = xpdcs_runtime::Progress::default();
    let options = RunOptions {
        progress: Some(progress.clone()),
        ..options
    };
    let outcome = xpdcs_runtime::run(bound, experiment, options).unwrap_or_else(|e| panic!("{e}"));
    if outcome.summary.deadlock.is_none() {
        // A progress display sees every cycle, the last one included.
        assert_eq!(
            progress.load(std::sync::atomic::Ordering::Relaxed),
            outcome.plan.cycles
        );
    }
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
        options(isolation, duration_s),
    )
}

/// A topology file a test wrote, removed (with its directory, once empty) when dropped.
struct TempTopology(PathBuf);

impl std::ops::Deref for TempTopology {
    type Target = std::path::Path;
    fn deref(&self) -> &std::path::Path {
        &self.0
    }
}

impl Drop for TempTopology {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
        // Other tests may still hold files there; the last one out removes it.
        if let Some(dir) = self.0.parent() {
            let _ = std::fs::remove_dir(dir);
        }
    }
}

/// A shipped topology with some of its keys replaced, written to a file of its own.
fn variant(from: &str, name: &str, replace: &[(&str, &str)]) -> TempTopology {
    let dir = std::env::temp_dir().join(format!("xpdcs-runtime-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut text = std::fs::read_to_string(repo(&format!("topologies/{from}.toml"))).unwrap();
    for (a, b) in replace {
        assert!(text.contains(a), "{from} has no '{a}'");
        text = text.replace(a, b);
    }
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    TempTopology(path)
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn trajectories_are_bit_identical_across_modes_and_repeats() {
    let e = experiment(ANLCT);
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
    assert_eq!(
        a.record.apply_delay_ns, c.record.apply_delay_ns,
        "event times"
    );
    // The arm really moved under the controller: this compares real trajectories.
    assert!(a.record.true_q.iter().any(|q| q.abs() > 0.5));
}

/// For every shipped topology whose cycle fits in its period, the emulation repeats the
/// static model's cycle exactly: every message's latency and every command's application
/// time equal `check`'s to the nanosecond.
#[test]
fn the_emulation_repeats_the_static_model_where_its_cycle_fits() {
    let mut checked = 0;
    for entry in std::fs::read_dir(repo("topologies")).unwrap() {
        let path = entry.unwrap().path();
        let t = Topology::load(&path).unwrap();
        if t.joints.unwrap_or(2) != 2 {
            continue; // the experiment's arm has two joints
        }
        let split = t.adaptation().is_some();
        let e = experiment(if split { ANLCT } else { NLCT });
        let out = run_file(&path, &e, options(IsolationMode::Inline, 0.25));
        let s = &out.summary;
        if !s.predicted_fits {
            continue;
        }
        checked += 1;
        let name = path.display();
        assert!(s.deadlock.is_none(), "{name}");
        for c in &s.channels {
            for (what, got) in [("p50", c.emulated_p50_s), ("max", c.emulated_max_s)] {
                assert!(
                    (got - c.predicted_s).abs() <= 1e-9,
                    "{name} {}: emulated {what} {got} vs predicted {}",
                    c.channel,
                    c.predicted_s
                );
            }
            assert!(
                c.messages >= 199,
                "{name} {}: {} messages",
                c.channel,
                c.messages
            );
        }
        for (j, delays) in out.record.apply_delay_ns.iter().enumerate() {
            let predicted = out.plan.predicted.apply_ns[j];
            assert!(delays.len() >= 199, "{name}");
            assert!(
                delays.iter().all(|d| d.abs_diff(predicted) <= 1),
                "{name} joint {j}: predicted {predicted} ns, emulated {:?}",
                &delays[..4]
            );
        }
        assert_eq!(s.late_commands, 0, "{name}");
        assert_eq!(s.achieved_rate_hz, s.rate_hz, "{name}");
    }
    assert!(checked >= 5, "only {checked} topologies fit");
}

#[test]
fn topologies_and_link_rates_change_the_trajectory() {
    let e = experiment(NLCT);
    let star = run("star", &e, IsolationMode::Inline, 4.0);
    let chain = run("chain", &e, IsolationMode::Inline, 4.0);
    assert_ne!(
        star.summary.trajectory_fnv1a,
        chain.summary.trajectory_fnv1a
    );
    // NLCT's settled error on the elbow (the RMS of the second half) grows as the links slow.
    let settled = |o: &RunOutcome| {
        let q = &o.record.true_q;
        let half = q.len() / 4;
        let period = o.plan.period();
        let mut sum = 0.0;
        let mut setpoints = vec![xpdcs_control::Setpoint::default(); 2];
        for k in half..q.len() / 2 {
            e.reference.sample(k as f64 * period, &mut setpoints);
            sum += (q[2 * k + 1] - setpoints[1].position).powi(2);
        }
        (sum / (q.len() / 2 - half) as f64).sqrt()
    };
    let mut last = (String::new(), 0.0);
    for mbps in ["20.0", "10.0", "5.0"] {
        let path = variant(
            "star",
            &format!("star-{mbps}"),
            &[("link_mbps = 20.0", &format!("link_mbps = {mbps}"))],
        );
        let out = run_file(&path, &e, options(IsolationMode::Inline, 4.0));
        let error = settled(&out);
        assert_ne!(out.summary.trajectory_fnv1a, last.0, "{mbps} Mbit/s");
        assert!(
            error > last.1,
            "elbow settled RMS at {mbps} Mbit/s: {error:e}, faster link {:e}",
            last.1
        );
        last = (out.summary.trajectory_fnv1a.clone(), error);
    }
}

#[test]
fn every_message_arrives_and_is_counted() {
    let e = experiment(NLCT);
    let out = run("chain", &e, IsolationMode::Inline, 1.0);
    for c in &out.summary.channels {
        assert!(
            c.messages >= 799,
            "{}: {} of 800 messages",
            c.channel,
            c.messages
        );
        assert_eq!(c.overwritten, 0);
    }
    let link = |name: &str| {
        out.summary
            .links
            .iter()
            .find(|l| l.link == name)
            .unwrap()
            .messages
    };
    // act0 relays act1's state to the controller and the controller's torque to act1.
    assert_eq!(link("act0->ctrl"), 1600);
    assert_eq!(link("act1->act0"), 800);
    assert!(link("ctrl->act0") >= 1599);
}

/// Commands faster than the network: at 20 kHz the star's controller needs longer than a
/// period to compute NLCT on its T800. The run ends normally at a lower rate, and the
/// protocols differ: `sync` blocks the samplers, `buffered` queues up to its depth,
/// `latest` drops what is stale.
#[test]
fn an_overloaded_controller_falls_behind_as_its_protocol_says() {
    let e = experiment(NLCT);
    let overloaded = |channel: &str| {
        let path = variant(
            "star",
            &format!("star-20k-{}", channel.split('\n').next().unwrap()),
            &[
                ("rate_hz = 800.0", "rate_hz = 20000.0"),
                ("channel = \"sync\"", channel),
            ],
        );
        run_file(&path, &e, options(IsolationMode::Inline, 0.2)).summary
    };
    let sync = overloaded("channel = \"sync\"");
    let buffered = overloaded("channel = \"buffered\"\ndepth = 4");
    let latest = overloaded("channel = \"latest\"");
    let state0 = |s: &xpdcs_runtime::Summary| s.channels[0].clone();
    for s in [&sync, &buffered, &latest] {
        assert!(s.deadlock.is_none());
        assert!(!s.predicted_fits);
        assert!(
            s.achieved_rate_hz < 0.8 * s.rate_hz && s.achieved_rate_hz > 0.5 * s.rate_hz,
            "{} of {} Hz",
            s.achieved_rate_hz,
            s.rate_hz
        );
        assert!(s.unused_samples > 0 && s.late_commands > 0);
    }
    let (sy, bu, la) = (state0(&sync), state0(&buffered), state0(&latest));
    assert!(sy.emulated_p50_s != bu.emulated_p50_s && bu.emulated_p50_s != la.emulated_p50_s);
    // A controller cycle is about 77 us. sync: a sampler blocks until the controller takes
    // its state; latest: the controller takes the newest. Both stay within two cycles.
    for s in [&sy, &la] {
        assert!(s.emulated_max_s < 2.0 * 77e-6, "{s:?}");
    }
    assert!(sync.skipped_samples > 0 && latest.skipped_samples == 0);
    assert!(la.overwritten > 0 && sy.overwritten == 0);
    // buffered: the queue fills to its depth, so a state waits for about four cycles.
    assert!(
        bu.emulated_p50_s > 3.0 * 77e-6 && bu.emulated_max_s < 5.0 * 77e-6,
        "{bu:?}"
    );
}

#[test]
fn an_overloaded_sync_network_is_identical_in_every_mode() {
    let e = experiment(NLCT);
    let path = variant(
        "chain",
        "chain-20k",
        &[("rate_hz = 800.0", "rate_hz = 20000.0")],
    );
    let runs: Vec<RunOutcome> = [IsolationMode::Inline, IsolationMode::Thread]
        .into_iter()
        .map(|m| run_file(&path, &e, options(m, 0.1)))
        .collect();
    assert!(runs[0].summary.skipped_samples > 0, "the samplers block");
    assert_eq!(
        runs[0].summary.trajectory_fnv1a,
        runs[1].summary.trajectory_fnv1a
    );
    assert_eq!(runs[0].record.apply_delay_ns, runs[1].record.apply_delay_ns);
    // The emulated figures are equal; the wall-clock ones are the host's and differ.
    let emulated = |o: &RunOutcome| {
        o.summary
            .channels
            .iter()
            .map(|c| {
                (
                    c.messages,
                    c.overwritten,
                    c.emulated_p50_s,
                    c.emulated_p99_s,
                    c.emulated_max_s,
                )
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(emulated(&runs[0]), emulated(&runs[1]));
}

#[test]
fn a_deadlock_is_detected_and_its_cycle_named() {
    let e = experiment(NLCT);
    for mode in [IsolationMode::Inline, IsolationMode::Thread] {
        let out = run("chain-seq-deadlock", &e, mode, 10.0);
        let d = out.summary.deadlock.expect("the network deadlocks");
        assert_eq!(d.cycle, 1, "{d:?}");
        let waits: Vec<String> = d
            .waits
            .iter()
            .map(|w| {
                format!(
                    "{}.{} -> {} on {}",
                    w.node, w.process, w.waits_for, w.channel
                )
            })
            .collect();
        assert_eq!(
            waits,
            [
                "ctrl.control -> near.forward(far->near) on state0",
                "near.forward(far->near) -> near.sampler on link near->ctrl (behind another message)",
                "near.sampler -> ctrl.control on state1",
            ],
            "{mode:?}"
        );
        assert_eq!(out.summary.commands_applied, 0);
    }
}

#[test]
fn concurrent_runs_do_not_see_each_other() {
    let e = experiment(PD);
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
    let e = experiment(NLCT);
    let out = run_file(
        &repo("topologies/star.toml"),
        &e,
        RunOptions {
            pacing: Pacing::Realtime,
            ..options(IsolationMode::Inline, 2.0)
        },
    );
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
    let e = experiment(PD);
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

/// A split controller (control law on one node, ANLCT's adaptation on another) computes
/// cycle k with the estimates of cycle k - 1: what one node's ANLCT uses. The exchange costs
/// time, so the commands land at other instants than on the star; a law other than ANLCT
/// is refused before anything runs.
#[test]
fn the_split_controller_runs_anlct_and_refuses_other_laws() {
    let e = experiment(ANLCT);
    let star = run("star", &e, IsolationMode::Inline, 1.0);
    let split = run("split-controller", &e, IsolationMode::Inline, 1.0);
    let thread = run("split-controller", &e, IsolationMode::Thread, 1.0);
    assert_eq!(
        split.summary.trajectory_fnv1a,
        thread.summary.trajectory_fnv1a
    );
    // The adaptation moved off the controller: its commands land earlier.
    assert!(split.plan.predicted.apply_ns[0] < star.plan.predicted.apply_ns[0]);
    let estimates = split
        .summary
        .channels
        .iter()
        .find(|c| c.channel == "estimates")
        .unwrap();
    assert!(
        estimates.messages >= 799,
        "{} estimate messages",
        estimates.messages
    );
    // ANLCT tracks as well split as on one node (its estimates lag by the same cycle).
    for j in 0..2 {
        let (a, b) = (star.summary.joints[j].rms, split.summary.joints[j].rms);
        assert!((a - b).abs() < 0.01 * a, "joint {j}: star {a}, split {b}");
    }
    let pd = experiment(PD);
    let t = Topology::load(&repo("topologies/split-controller.toml")).unwrap();
    let names: Vec<&str> = pd.robot.joint_names().collect();
    let err = xpdcs_runtime::run(
        t.bind(&names).unwrap(),
        &pd,
        options(IsolationMode::Inline, 0.1),
    )
    .unwrap_err();
    assert!(
        err.is_input() && err.to_string().contains("use --law anlct"),
        "{err}"
    );
}

#[test]
fn a_run_without_a_sample_is_refused() {
    let e = experiment(PD);
    let t = Topology::load(&repo("topologies/star.toml")).unwrap();
    let names: Vec<&str> = e.robot.joint_names().collect();
    let err = xpdcs_runtime::run(
        t.bind(&names).unwrap(),
        &e,
        options(IsolationMode::Inline, 1e-9),
    )
    .unwrap_err();
    assert!(
        err.is_input() && err.to_string().contains("no sample"),
        "{err}"
    );
}

/// A route longer than a message's hop record is refused before anything runs, naming the
/// file and the channel.
#[test]
fn a_route_longer_than_a_message_records_is_refused() {
    let mut text = String::from(
        "name = \"long\"\njoints = 2\n[[node]]\nname = \"ctrl\"\nrole = \"controller\"\n\
         [[node]]\nname = \"act0\"\nrole = \"actuator\"\njoint = 0\n\
         [[node]]\nname = \"act1\"\nrole = \"actuator\"\njoint = 1\n\
         [[link]]\na = \"ctrl:0\"\nb = \"act0:0\"\n",
    );
    // ctrl - r0 - r1 - ... - r8 - act1: ten links.
    let mut previous = "ctrl:1".to_string();
    for r in 0..9 {
        text.push_str(&format!(
            "[[node]]\nname = \"r{r}\"\nrole = \"router\"\n[[link]]\na = \"{previous}\"\nb = \"r{r}:0\"\n"
        ));
        previous = format!("r{r}:1");
    }
    text.push_str(&format!("[[link]]\na = \"{previous}\"\nb = \"act1:0\"\n"));
    let path = std::env::temp_dir().join(format!("xpdcs-long-{}.toml", std::process::id()));
    std::fs::write(&path, text).unwrap();
    let e = experiment(PD);
    let t = Topology::load(&path).unwrap();
    std::fs::remove_file(&path).ok();
    let names: Vec<&str> = e.robot.joint_names().collect();
    let err = xpdcs_runtime::run(
        t.bind(&names).unwrap(),
        &e,
        options(IsolationMode::Inline, 0.1),
    )
    .unwrap_err();
    assert!(err.is_input(), "{err}");
    assert!(
        err.to_string().contains("state1 crosses 10 links")
            && err.to_string().contains("xpdcs-long"),
        "{err}"
    );
}

/// Nothing limits the size of the arm: a nine-joint planar arm under ANLCT in its regressor
/// form (90 estimates, more than a packet or a log record once held) runs on a tree of
/// routers, logged, and its log has every estimate of every evaluation.
#[test]
fn a_nine_joint_arm_runs_and_logs_every_estimate() {
    let dir = std::env::temp_dir().join(format!("xpdcs-nine-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let n = 9;
    let mut urdf =
        String::from("<?xml version=\"1.0\"?>\n<robot name=\"planar9\">\n<link name=\"base\"/>\n");
    let mut parent = "base".to_string();
    for j in 0..n {
        urdf.push_str(&format!(
            "<joint name=\"j{j}\" type=\"continuous\"><parent link=\"{parent}\"/><child link=\"l{j}\"/>\
             <origin xyz=\"{} 0 0\" rpy=\"0 0 0\"/><axis xyz=\"0 0 1\"/><limit effort=\"100\" velocity=\"10\"/></joint>\n\
             <link name=\"l{j}\"><inertial><origin xyz=\"0.05 0 0\" rpy=\"0 0 0\"/><mass value=\"0.5\"/>\
             <inertia ixx=\"0.001\" ixy=\"0\" ixz=\"0\" iyy=\"0.001\" iyz=\"0\" izz=\"0.001\"/></inertial></link>\n",
            if j == 0 { 0.0 } else { 0.1 }
        ));
        parent = format!("l{j}");
    }
    urdf.push_str("</robot>\n");
    std::fs::write(dir.join("planar9.urdf"), urdf).unwrap();
    let mut config = String::from(
        "robot = \"planar9.urdf\"\nduration_s = 0.05\n[controller]\nlaw = \"anlct\"\n\
         adaptation = { form = \"regressor\" }\n",
    );
    // Gains for links of a few grams: stiffer ones diverge at 200 Hz, which stops a run.
    for j in 0..n {
        config.push_str(&format!("gains.j{j} = {{ kp = 1.0, kd = 0.1 }}\n"));
    }
    config.push_str("[reference]\nkind = \"joints\"\n");
    for j in 0..n {
        config.push_str(&format!(
            "[[reference.joint]]\nname = \"j{j}\"\nsines = [{{ amplitude = 0.1, omega = 2.0 }}]\n"
        ));
    }
    let experiment =
        Experiment::parse(&dir.join("nine.toml"), config, None, None, &Laws::builtin())
            .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(experiment.controller.estimate_count(), 90);
    // ctrl has four links: three routers of three actuators each (modern CPUs, so that
    // the regressor law fits a fast period).
    let mut topology = String::from(
        "name = \"nine\"\nrate_hz = 200.0\njoints = 9\n[[node]]\nname = \"ctrl\"\nrole = \"controller\"\ncpu = \"modern\"\n",
    );
    for r in 0..3 {
        topology.push_str(&format!(
            "[[node]]\nname = \"r{r}\"\nrole = \"router\"\ncpu = \"modern\"\n[[link]]\na = \"ctrl:{r}\"\nb = \"r{r}:0\"\n"
        ));
        for k in 0..3 {
            let j = 3 * r + k;
            topology.push_str(&format!(
                "[[node]]\nname = \"a{j}\"\nrole = \"actuator\"\njoint = {j}\n[[link]]\na = \"r{r}:{}\"\nb = \"a{j}:0\"\n",
                k + 1
            ));
        }
    }
    let path = dir.join("nine-topology.toml");
    std::fs::write(&path, topology).unwrap();
    let log = dir.join("nine.mcap");
    let out = run_file(
        &path,
        &experiment,
        RunOptions {
            log: Some(log.clone()),
            // Every estimate (by default they are thinned to 100 Hz).
            log_selection: xpdcs_log::selection::Selection::everything(),
            ..options(IsolationMode::Inline, 0.05)
        },
    );
    assert!(out.summary.deadlock.is_none());
    assert_eq!(out.summary.joints.len(), 9);
    assert_eq!(out.summary.achieved_rate_hz, 200.0);
    let bytes = std::fs::read(&log).unwrap();
    std::fs::remove_dir_all(&dir).ok();
    let mut evaluations = 0;
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        if message.channel.topic == "/anlct/params" {
            let v: serde_json::Value = xpdcs_log::decode(&message).unwrap();
            assert_eq!(v["theta"].as_array().unwrap().len(), 90);
            evaluations += 1;
        }
    }
    assert_eq!(evaluations, 10, "one record per evaluation of the law");
}
