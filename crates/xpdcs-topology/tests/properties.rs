//! Property tests: every connected network routes every channel along a shortest path, and
//! no input, however broken, panics the parser.

use std::fmt::Write as _;
use std::path::Path;

use proptest::prelude::*;
use xpdcs_topology::{PORTS_PER_NODE, Topology, Workload};

/// A random connected network as topology text: a random tree (each node joins an earlier
/// one with a free port) plus extra links, a controller, actuators, maybe routers and a host.
fn network() -> impl Strategy<Value = (String, usize)> {
    (
        2usize..14,
        proptest::collection::vec(any::<u32>(), 64),
        1usize..5,
    )
        .prop_map(|(nodes, picks, actuators)| {
            let actuators = actuators.min(nodes - 1);
            let mut pick = picks.into_iter().cycle();
            let mut used = vec![0usize; nodes];
            let mut links: Vec<(usize, usize, usize, usize)> = Vec::new();
            for n in 1..nodes {
                let candidates: Vec<usize> = (0..n).filter(|&m| used[m] < PORTS_PER_NODE).collect();
                let m = candidates[pick.next().unwrap() as usize % candidates.len()];
                links.push((m, used[m], n, used[n]));
                used[m] += 1;
                used[n] += 1;
            }
            for _ in 0..(pick.next().unwrap() % 4) {
                let (a, b) = (
                    pick.next().unwrap() as usize % nodes,
                    pick.next().unwrap() as usize % nodes,
                );
                let exists = links
                    .iter()
                    .any(|&(x, _, y, _)| (x, y) == (a, b) || (x, y) == (b, a));
                if a != b && used[a] < PORTS_PER_NODE && used[b] < PORTS_PER_NODE && !exists {
                    links.push((a, used[a], b, used[b]));
                    used[a] += 1;
                    used[b] += 1;
                }
            }
            let mut text = format!("name = \"random\"\njoints = {actuators}\n");
            for n in 0..nodes {
                let role = match n {
                    0 => "role = \"controller\"".to_string(),
                    n if n <= actuators => format!("role = \"actuator\"\njoint = {}", n - 1),
                    n if n == actuators + 1 => "role = \"host\"".to_string(),
                    _ => "role = \"router\"".to_string(),
                };
                let _ = write!(text, "\n[[node]]\nname = \"n{n}\"\n{role}\n");
            }
            for (a, pa, b, pb) in links {
                let _ = write!(text, "\n[[link]]\na = \"n{a}:{pa}\"\nb = \"n{b}:{pb}\"\n");
            }
            (text, actuators)
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn every_channel_of_a_connected_network_has_a_shortest_route((text, actuators) in network()) {
        let t = Topology::from_str(&text, Path::new("random.toml")).map_err(|e| TestCaseError::fail(format!("{e}\n{text}")))?;
        let names: Vec<String> = (0..actuators).map(|j| format!("j{j}")).collect();
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        let b = t.bind(&names).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let routes = b.routes();
        prop_assert_eq!(routes.len(), b.channels().len());
        for r in &routes {
            let dist = b.topology.distances(r.from);
            prop_assert_eq!(Some(r.hops.len()), dist[r.to], "not a shortest route");
            let mut at = r.from;
            for h in &r.hops {
                prop_assert_eq!(h.from, at);
                let link = &b.topology.links[h.link];
                prop_assert!(link.peer(h.from).node == h.to, "hop over a link that does not join its ends");
                at = h.to;
            }
            prop_assert_eq!(at, r.to);
        }
        // The same file always gives the same routes.
        let again = Topology::from_str(&text, Path::new("random.toml")).unwrap().bind(&names).unwrap().routes();
        prop_assert_eq!(&routes, &again);
        let timing = b.cycle_timing(&Workload { dof: actuators, control_flops: 500, adaptation_flops: 0, estimate_values: 0 });
        // Parallel inputs over sync links never deadlock: inbound and outbound traffic each
        // flow along shortest paths, away from or towards the controller.
        prop_assert!(timing.stuck.is_empty(), "{:?}", timing.stuck);
        prop_assert!(timing.apply_ns.iter().all(|a| *a != xpdcs_topology::NEVER && *a > 0));
    }

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = Topology::from_str(&text, Path::new("fuzz.toml"));
    }

    #[test]
    fn random_toml_never_panics(lines in proptest::collection::vec((0usize..12, 0usize..12), 0..40)) {
        const KEYS: [&str; 12] = ["name", "rate_hz", "link_mbps", "joints", "role", "cpu", "joint", "a", "b", "mbps", "exchange", "channel"];
        const VALUES: [&str; 12] = ["\"ctrl\"", "800.0", "-1", "0", "\"actuator\"", "\"ctrl:0\"", "\"n1:7\"", "\"seq\"", "[1, 2]", "{ x = 1 }", "true", "\"controller\""];
        const HEADERS: [&str; 4] = ["[[node]]", "[[link]]", "[protocol]", ""];
        let mut text = String::new();
        for (k, v) in lines {
            let _ = writeln!(text, "{}\n{} = {}", HEADERS[(k + v) % 4], KEYS[k], VALUES[v]);
        }
        let _ = Topology::from_str(&text, Path::new("fuzz.toml"));
    }
}
