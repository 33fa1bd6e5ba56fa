//! Every shipped robot runs out of the box: its config runs, checks and sweeps, in every
//! isolation mode to the same bit.

mod common;

use common::{stderr, xpdcs};

const ROBOTS: [(&str, &str); 2] = [
    ("topologies/star3.toml", "configs/planar3.toml"),
    ("topologies/puma-tree.toml", "configs/puma560.toml"),
];

#[test]
fn every_robot_config_runs_in_every_mode() {
    for (topology, config) in ROBOTS {
        let mut fingerprints = Vec::new();
        for mode in ["inline", "thread", "process"] {
            let out = xpdcs(&[
                "run",
                topology,
                "--config",
                config,
                "--duration",
                "2",
                "--isolation",
                mode,
                "--json",
            ]);
            assert!(out.status.success(), "{config} {mode}: {}", stderr(&out));
            let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            assert_eq!(s["outcome"], "completed", "{config} {mode}");
            for j in s["joints"].as_array().unwrap() {
                let max = j["max_abs"].as_f64().unwrap();
                assert!(max < 0.2, "{config} {mode}: {} strays {max} rad", j["name"]);
            }
            fingerprints.push(s["trajectory_fnv1a"].clone());
        }
        assert!(
            fingerprints.windows(2).all(|w| w[0] == w[1]),
            "{config}: {fingerprints:?}"
        );
        let check = xpdcs(&["check", topology, "--config", config]);
        assert!(check.status.success(), "{config}: {}", stderr(&check));
    }
}

#[test]
fn every_robot_config_sweeps_its_laws() {
    let dir = std::env::temp_dir().join(format!("xpdcs-robots-{}", std::process::id()));
    for (_, config) in ROBOTS {
        let out_dir = dir.join(config.trim_start_matches("configs/"));
        let out = xpdcs(&[
            "sweep",
            config,
            "--duration",
            "0.5",
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{config}: {}", stderr(&out));
        let csv = std::fs::read_to_string(out_dir.join("results.csv")).unwrap();
        let rows: Vec<&str> = csv.lines().skip(1).collect();
        let laws = if config.contains("puma") { 2 } else { 3 };
        assert_eq!(rows.len(), laws, "{config}: its sweep's laws\n{csv}");
        assert!(rows.iter().all(|r| r.contains(",completed,")), "{csv}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Foxglove's 3D panel draws the arm from `/robot_description`: every link a joint moves has
/// a visual with a size and a colour, read back by a standard URDF parser (urdf-rs).
#[test]
fn every_moving_link_of_every_robot_has_a_visual() {
    for robot in ["gmf_a500", "planar3", "puma560"] {
        let path = format!("configs/robots/{robot}.urdf");
        let urdf = urdf_rs::read_file(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
        let colours: std::collections::HashMap<&str, &urdf_rs::Material> = urdf
            .materials
            .iter()
            .map(|m| (m.name.as_str(), m))
            .collect();
        let moving: Vec<&str> = urdf
            .joints
            .iter()
            .filter(|j| !matches!(j.joint_type, urdf_rs::JointType::Fixed))
            .map(|j| j.child.link.as_str())
            .collect();
        assert!(!moving.is_empty(), "{path}");
        for name in moving {
            let link = urdf.links.iter().find(|l| l.name == name).unwrap();
            assert!(!link.visual.is_empty(), "{path}: link {name} has no visual");
            for visual in &link.visual {
                let sized = match &visual.geometry {
                    urdf_rs::Geometry::Box { size } => size.iter().all(|s| *s > 0.0),
                    urdf_rs::Geometry::Cylinder { radius, length } => {
                        *radius > 0.0 && *length > 0.0
                    }
                    urdf_rs::Geometry::Sphere { radius } => *radius > 0.0,
                    other => panic!("{path}: link {name}: {other:?} needs a mesh file"),
                };
                assert!(sized, "{path}: link {name}: a visual without a size");
                let material = visual.material.as_ref().expect("a material");
                let colour = colours
                    .get(material.name.as_str())
                    .and_then(|m| m.color.as_ref())
                    .unwrap_or_else(|| {
                        panic!("{path}: link {name}: no colour for '{}'", material.name)
                    });
                assert!(colour.rgba.iter().all(|c| (0.0..=1.0).contains(c)));
            }
        }
    }
}
