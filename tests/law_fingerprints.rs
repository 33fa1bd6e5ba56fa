//! The paper's laws on the law API give the trajectories they gave before it: every shipped
//! config with each law on its topologies, against fingerprints recorded on main 5de6d6c.

mod common;

use common::xpdcs;

#[test]
fn every_shipped_config_keeps_its_fingerprints() {
    let recorded = include_str!("fixtures/law-fingerprints.txt");
    let mut runs = 0;
    for line in recorded.lines().filter(|l| !l.starts_with('#')) {
        let [config, topology, law, exit, fingerprint] = line.split(' ').collect::<Vec<_>>()[..]
        else {
            panic!("malformed line: {line}");
        };
        let out = xpdcs(&[
            "run",
            &format!("topologies/{topology}.toml"),
            "--config",
            &format!("configs/{config}"),
            "--law",
            law,
            "--duration",
            "0.5",
            "--json",
        ]);
        assert_eq!(
            out.status.code().map(|c| c.to_string()).as_deref(),
            Some(exit),
            "{line}: {}",
            common::stderr(&out)
        );
        let doc: serde_json::Value = serde_json::from_slice(&out.stdout)
            .unwrap_or_else(|e| panic!("{line}: {e}: {}", common::stderr(&out)));
        assert_eq!(doc["trajectory_fnv1a"], fingerprint, "{line}");
        runs += 1;
    }
    assert_eq!(runs, 61, "every recorded case ran");
}
