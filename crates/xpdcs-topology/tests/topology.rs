//! Shipped topologies, malformed files, routes and the one-cycle timing model.

use std::path::{Path, PathBuf};

use xpdcs_topology::{BoundTopology, Channel, ChannelPolicy, Exchange, Topology, Workload};

fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

fn joint_names(n: usize) -> Vec<String> {
    (0..n).map(|j| format!("j{j}")).collect()
}

fn bound(file: &str) -> BoundTopology {
    let t = Topology::load(&repo(&format!("topologies/{file}"))).unwrap_or_else(|e| panic!("{e}"));
    let names = joint_names(
        t.joints
            .expect("shipped topologies state their joint count"),
    );
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    t.bind(&names).unwrap_or_else(|e| panic!("{e}"))
}

/// NLCT on the 2-DoF SCARA in its closed form: 94 flops per cycle.
const NLCT_2DOF: Workload = Workload {
    dof: 2,
    control_flops: 94,
    adaptation_flops: 0,
    estimate_values: 0,
};

/// Every file in topologies/.
fn shipped() -> Vec<String> {
    let mut files: Vec<String> = std::fs::read_dir(repo("topologies"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|f| f.ends_with(".toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 6, "{files:?}");
    files
}

#[test]
fn every_shipped_topology_is_valid_and_timed() {
    for file in shipped() {
        let file = file.as_str();
        let b = bound(file);
        let dof = b.actuators.len();
        let work = Workload {
            dof,
            control_flops: 94,
            adaptation_flops: 40,
            estimate_values: 12,
        };
        let timing = b.cycle_timing(&work);
        assert_eq!(timing.apply_ns.len(), dof, "{file}");
        if file == "chain-seq-deadlock.toml" {
            assert!(!timing.stuck.is_empty(), "{file} deadlocks by design");
            continue;
        }
        assert!(timing.stuck.is_empty(), "{file}: {:?}", timing.stuck);
        assert!(timing.compute_end_ns > timing.compute_start_ns, "{file}");
        for r in b.routes() {
            let m = timing.message(r.channel).unwrap();
            assert!(
                m.delivered_ns > m.arrived_ns && m.arrived_ns > m.sent_ns,
                "{file}: {:?}",
                r.channel
            );
            assert_eq!(m.hops.len(), r.hops.len(), "{file}");
            // Hops follow each other and last the link's time for the message.
            for pair in m.hops.windows(2) {
                assert!(pair[1].start_ns >= pair[0].end_ns, "{file}");
            }
            let last = m.hops.last().unwrap();
            assert_eq!(last.end_ns, m.arrived_ns, "{file}");
        }
    }
}

/// The star at 20 Mbit/s, by hand (processor figures in processor.rs, T800 at 20 MHz):
/// - each actuator samples for 10 us and starts its send (1.5 us): sent at 11.5 us;
/// - 8 bytes x 13 bits / 20 Mbit/s = 5.2 us on its own link: both states arrive at 16.7 us;
/// - the controller receives them one after the other (1.5 us each): 18.2, 19.7 us, so
///   the states' latencies (output to input) are 6.7 and 8.2 us;
/// - 94 flops / 1.5 Mflop/s = 62.667 us of compute: 19.7 .. 82.367 us;
/// - torque 0: start-up to 83.867, 4 bytes = 2.6 us on the wire, arrives 86.467; the
///   actuator receives (1.5) and drives the motor (5): applied at 92.967 us;
/// - torque 1: start-up 83.867 .. 85.367, arrives 87.967, applied at 94.467 us;
/// - slack: 1250 - 94.467 = 1155.533 us.
#[test]
fn star_timing_matches_the_hand_calculation() {
    let timing = bound("star.toml").cycle_timing(&NLCT_2DOF);
    let s0 = timing.message(Channel::State(0)).unwrap();
    assert_eq!(
        (s0.sent_ns, s0.arrived_ns, s0.delivered_ns),
        (11_500, 16_700, 18_200)
    );
    let s1 = timing.message(Channel::State(1)).unwrap();
    assert_eq!(s1.latency_ns(), 8_200);
    assert_eq!(timing.compute_start_ns, 19_700);
    assert_eq!(timing.compute_end_ns, 19_700 + 62_667);
    let t0 = timing.message(Channel::Torque(0)).unwrap();
    assert_eq!((t0.sent_ns, t0.arrived_ns), (83_867, 86_467));
    assert_eq!(timing.apply_ns, [92_967, 94_467]);
    assert!((timing.slack() * 1e9 - 1_155_533.0).abs() < 1e-3);
    assert!(timing.fits());
}

#[test]
fn the_far_joint_of_a_chain_waits_longer_than_on_the_star() {
    let star = bound("star.toml").cycle_timing(&NLCT_2DOF);
    let chain = bound("chain.toml").cycle_timing(&NLCT_2DOF);
    let latency = |t: &xpdcs_topology::CycleTiming, c| t.message(c).unwrap().latency_ns();
    assert!(latency(&chain, Channel::State(1)) > latency(&star, Channel::State(1)));
    // State 1 crosses two links (5.2 us each), waits for act0's CPU to forward it (5 us),
    // and the controller receives it (1.5 us): 16.9 us from its output to its input.
    assert_eq!(latency(&chain, Channel::State(1)), 16_900);
    assert!(chain.slack() < star.slack());
}

/// act0 forwards torque 1 while it drives its own motor: both are high priority, so the
/// forward waits for the drive (a T800 never deschedules a high-priority process).
#[test]
fn a_forwarder_waits_for_the_high_priority_work_before_it() {
    let chain = bound("chain.toml").cycle_timing(&NLCT_2DOF);
    let t1 = chain.message(Channel::Torque(1)).unwrap();
    // torque 1 reaches act0 at 97.767 us; act0 drives its motor until 101.667 us, then
    // forwards (5 us) and sends it on: its second hop starts at 106.667 us.
    assert_eq!(t1.hops[0].end_ns, 97_767);
    assert_eq!(chain.apply_ns[0], 101_667);
    assert_eq!(t1.hops[1].start_ns, 106_667);
}

#[test]
fn ring_breaks_ties_by_port_order() {
    let b = bound("ring.toml");
    let t = &b.topology;
    let route = b
        .routes()
        .into_iter()
        .find(|r| r.channel == Channel::State(0))
        .unwrap();
    let names: Vec<&str> = route
        .nodes()
        .iter()
        .map(|&n| t.nodes[n].name.as_str())
        .collect();
    assert_eq!(names, ["act0", "r0", "ctrl"], "act0's port 0 leads to r0");
    let route = b
        .routes()
        .into_iter()
        .find(|r| r.channel == Channel::State(1))
        .unwrap();
    assert_eq!(route.hops.len(), 1);
}

#[test]
fn puma_tree_reaches_six_actuators_through_two_routers() {
    let b = bound("puma-tree.toml");
    let hops: Vec<usize> = (0..6)
        .map(|j| {
            b.routes()
                .into_iter()
                .find(|r| r.channel == Channel::State(j))
                .unwrap()
                .hops
                .len()
        })
        .collect();
    assert_eq!(hops, [1, 1, 2, 2, 2, 2]);
    // r0 serves joints 2 and 3 over one link to ctrl: their states queue behind each other.
    let timing = b.cycle_timing(&Workload {
        dof: 6,
        control_flops: 2000,
        adaptation_flops: 0,
        estimate_values: 0,
    });
    let (s2, s3) = (
        timing.message(Channel::State(2)).unwrap(),
        timing.message(Channel::State(3)).unwrap(),
    );
    assert!(
        s3.arrived_ns > s2.arrived_ns + 5_000,
        "{} vs {}",
        s3.arrived_ns,
        s2.arrived_ns
    );
}

#[test]
fn host_traffic_costs_the_controller_time() {
    let star = bound("star.toml").cycle_timing(&NLCT_2DOF);
    let host = bound("star-host.toml").cycle_timing(&NLCT_2DOF);
    assert!(host.compute_start_ns > star.compute_start_ns);
    assert!(
        host.message(Channel::HostLog).is_some() && host.message(Channel::HostReference).is_some()
    );
    assert!(host.slack() < star.slack());
}

#[test]
fn split_controller_moves_the_adaptation_off_the_controller() {
    let work = Workload {
        dof: 2,
        control_flops: 94,
        adaptation_flops: 600,
        estimate_values: 12,
    };
    let star = bound("star.toml").cycle_timing(&work);
    let split = bound("split-controller.toml").cycle_timing(&work);
    assert!(
        split.compute_end_ns < star.compute_end_ns,
        "the controller no longer runs eq. 7-8"
    );
    // The estimates wait for the controller to loop back to its inputs, then cross.
    let estimates = split.message(Channel::Estimates).unwrap();
    assert_eq!(estimates.bytes, 48);
    assert!(estimates.hops[0].start_ns > split.loop_ns);
    assert!(split.fits(), "busy until {}", split.busy_until_ns);
}

fn with_protocol(file: &str, exchange: Exchange, channel: ChannelPolicy) -> BoundTopology {
    let mut b = bound(file);
    b.topology.protocol.exchange = exchange;
    b.topology.protocol.channel = channel;
    b
}

#[test]
fn seq_exchange_serializes_what_par_overlaps() {
    let par =
        with_protocol("star.toml", Exchange::Par, ChannelPolicy::Sync).cycle_timing(&NLCT_2DOF);
    let seq_sync =
        with_protocol("star.toml", Exchange::Seq, ChannelPolicy::Sync).cycle_timing(&NLCT_2DOF);
    let seq_buffered = with_protocol(
        "star.toml",
        Exchange::Seq,
        ChannelPolicy::Buffered { depth: 2 },
    )
    .cycle_timing(&NLCT_2DOF);
    assert!(
        seq_sync.slack() < par.slack(),
        "seq/sync {} par {}",
        seq_sync.slack(),
        par.slack()
    );
    // Both states reach the controller at 16.7 us. Under seq/sync state 1 crosses only once
    // the controller has taken state 0 and input state 1; a buffer accepts it at once.
    let s1 = |t: &xpdcs_topology::CycleTiming| t.message(Channel::State(1)).unwrap().delivered_ns;
    assert_eq!(s1(&par), 19_700);
    assert_eq!(s1(&seq_sync), 18_200 + 100 + 5_200 + 1_500);
    assert_eq!(s1(&seq_buffered), 19_700);
    assert!(seq_buffered.slack() > seq_sync.slack());
}

#[test]
fn head_of_line_blocking_deadlocks_the_reversed_chain() {
    let timing = bound("chain-seq-deadlock.toml").cycle_timing(&NLCT_2DOF);
    assert!(
        timing.stuck.iter().any(|s| s.contains("state0")),
        "{:?}",
        timing.stuck
    );
    assert!(!timing.fits());
    // Innocent changes free it: parallel inputs, or a buffer.
    for (exchange, channel) in [
        (Exchange::Par, ChannelPolicy::Sync),
        (Exchange::Seq, ChannelPolicy::Buffered { depth: 1 }),
        (Exchange::Seq, ChannelPolicy::Latest),
    ] {
        let t =
            with_protocol("chain-seq-deadlock.toml", exchange, channel).cycle_timing(&NLCT_2DOF);
        assert!(t.stuck.is_empty() && t.fits(), "{exchange:?} {channel:?}");
    }
}

#[test]
fn too_much_compute_does_not_fit() {
    let b = bound("puma-tree.toml");
    // ANLCT in regressor form on a T800-20: about 20 000 flops, 13 ms.
    let timing = b.cycle_timing(&Workload {
        dof: 6,
        control_flops: 20_000,
        adaptation_flops: 0,
        estimate_values: 0,
    });
    assert!(timing.slack() < 0.0 && !timing.fits());
}

#[test]
fn binding_checks_the_robot() {
    let t = Topology::load(&repo("topologies/star.toml")).unwrap();
    let err = t.clone().bind(&["a", "b", "c"]).unwrap_err().to_string();
    assert!(err.contains("for 2 joints, the robot has 3"), "{err}");
    let by_name = r#"
name = "named"
[[node]]
name = "ctrl"
role = "controller"
[[node]]
name = "a"
role = "actuator"
joint = "elbow"
[[link]]
a = "ctrl:0"
b = "a:0"
"#;
    let t = Topology::from_str(by_name, Path::new("named.toml")).unwrap();
    let err = t
        .clone()
        .bind(&["shoulder", "elbow"])
        .unwrap_err()
        .to_string();
    assert!(err.contains("joint shoulder has no actuator"), "{err}");
    let err = t.clone().bind(&["wrist"]).unwrap_err().to_string();
    assert!(
        err.contains("drives joint 'elbow', which the robot does not have"),
        "{err}"
    );
    assert_eq!(t.bind(&["elbow"]).unwrap().actuators, vec![1]);
}

/// (file, key, line, text the message must contain)
const MALFORMED: &[(&str, &str, Option<usize>, &str)] = &[
    (
        "actuator_without_joint.toml",
        "node.joint",
        Some(19),
        "drives no joint",
    ),
    ("bad_endpoint.toml", "link.a", Some(24), "is not node:port"),
    (
        "buffered_without_depth.toml",
        "protocol.channel",
        Some(33),
        "needs a depth",
    ),
    (
        "depth_huge.toml",
        "protocol.depth",
        Some(37),
        "100000000 is out of range: allowed 1 to 1024 messages",
    ),
    (
        "disconnected.toml",
        "link",
        Some(19),
        "not connected to controller",
    ),
    (
        "duplicate_node.toml",
        "node.name",
        Some(19),
        "a second node named 'act0'",
    ),
    ("five_links.toml", "link", Some(52), "more than 4 links"),
    (
        "joint_on_router.toml",
        "node.joint",
        Some(12),
        "only actuators drive joints",
    ),
    (
        "joint_without_actuator.toml",
        "joints",
        Some(6),
        "joint 1 has no actuator",
    ),
    (
        "joints_u64_max.toml",
        "joints",
        Some(9),
        "18446744073709551615 is out of range: allowed 1 to 31",
    ),
    (
        "link_1e-300_mbps.toml",
        "link_mbps",
        Some(8),
        "1e-300 is out of range: allowed 0.001 to 1000 Mbit/s",
    ),
    (
        "name_non_ascii.toml",
        "node.name",
        Some(17),
        "is not a usable node name",
    ),
    (
        "name_too_long.toml",
        "node.name",
        Some(17),
        "is not a usable node name",
    ),
    (
        "name_with_nul.toml",
        "node.name",
        Some(17),
        "is not a usable node name",
    ),
    (
        "name_with_space.toml",
        "node.name",
        Some(17),
        "\"act 0\" is not a usable node name",
    ),
    (
        "negative_rate.toml",
        "rate_hz",
        Some(4),
        "-800 is out of range: allowed 1 to 100000 Hz",
    ),
    (
        "no_controller.toml",
        "node",
        None,
        "no node has role = \"controller\"",
    ),
    ("not_toml.toml", "", Some(2), "unclosed array table"),
    (
        "port_out_of_range.toml",
        "link.a",
        Some(28),
        "is not 0, 1, 2 or 3",
    ),
    (
        "port_used_twice.toml",
        "link",
        Some(28),
        "already used by the link on line 24",
    ),
    (
        "rate_1e308.toml",
        "rate_hz",
        Some(7),
        "1e308 is out of range: allowed 1 to 100000 Hz",
    ),
    ("rate_1e9.toml", "rate_hz", Some(7), "1e9 is out of range"),
    ("rate_nan.toml", "rate_hz", Some(7), "NaN is out of range"),
    ("self_link.toml", "link.b", Some(29), "to itself"),
    (
        "too_many_nodes.toml",
        "node",
        Some(1033),
        "257 nodes, more than the 256 a network may have",
    ),
    (
        "two_actuators_one_joint.toml",
        "joints",
        Some(6),
        "two actuators",
    ),
    (
        "two_controllers.toml",
        "node.role",
        Some(20),
        "a second controller",
    ),
    (
        "unknown_cpu.toml",
        "node.cpu",
        Some(11),
        "unknown processor 't9000'",
    ),
    ("unknown_key.toml", "", Some(5), "unknown field `ratehz`"),
    (
        "unknown_node.toml",
        "link.b",
        Some(29),
        "unknown node 'act9'",
    ),
    (
        "unknown_role.toml",
        "",
        Some(15),
        "unknown variant `sensor`",
    ),
    (
        "wrong_type.toml",
        "rate_hz",
        Some(4),
        "invalid type: string \"fast\"",
    ),
];

#[test]
fn malformed_files_give_their_errors() {
    for (file, key, line, text) in MALFORMED {
        let path = repo(&format!("tests/fixtures/bad-topology/{file}"));
        let err = Topology::load(&path).expect_err(file);
        assert_eq!(err.key, *key, "{file}: {err}");
        assert_eq!(err.position.map(|p| p.0), *line, "{file}: {err}");
        let shown = err.to_string();
        assert!(shown.contains(text), "{file}: '{shown}' lacks '{text}'");
        assert!(
            shown.contains(file) && shown.contains("hint:"),
            "{file}: {shown}"
        );
    }
    let mut files: Vec<String> = std::fs::read_dir(repo("tests/fixtures/bad-topology"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    let listed: Vec<String> = MALFORMED.iter().map(|m| m.0.to_string()).collect();
    assert_eq!(files, listed, "every fixture is listed once, in order");
}
