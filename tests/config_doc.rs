//! docs/CONFIG.md lists every key the parsers accept. The keys come from the parsers
//! themselves: an unknown key in each table is refused with the list of the keys allowed
//! there, and each of those must be in the reference.

mod common;

use std::path::Path;

use common::{stderr, xpdcs};

/// The keys a parser's "unknown field" error lists as expected.
fn expected_keys(message: &str) -> Vec<String> {
    let list = message
        .split("expected one of ")
        .nth(1)
        .or_else(|| message.split("expected ").nth(1))
        .unwrap_or_else(|| panic!("no list of expected keys in: {message}"));
    let list = list.lines().next().unwrap_or_default();
    list.split('`')
        .enumerate()
        .filter(|(i, _)| i % 2 == 1)
        .map(|(_, k)| k.to_string())
        .collect()
}

fn doc() -> String {
    std::fs::read_to_string("docs/CONFIG.md").unwrap()
}

/// `key` of `table` is in the reference, plain or qualified (`gains.<joint>.kp`).
fn assert_documented(doc: &str, table: &str, keys: &[String]) {
    assert!(!keys.is_empty(), "{table}: no keys found");
    for key in keys {
        let plain = format!("`{key}`");
        let qualified = format!(".{key}`");
        assert!(
            doc.contains(&plain) || doc.contains(&qualified),
            "docs/CONFIG.md lacks `{key}` of {table}"
        );
    }
}

fn experiment_error(text: &str) -> String {
    let path = Path::new("configs/fig4.toml");
    match xpdcs_runtime::Experiment::parse(
        path,
        text.to_string(),
        None,
        None,
        &xpdcs_control::Laws::builtin(),
    ) {
        Ok(_) => panic!("an unknown key was accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn every_experiment_key_is_documented() {
    let base = std::fs::read_to_string("configs/fig4.toml").unwrap();
    let joints = base.replace(
        "kind = \"paper-fig4\"\npaper_link0 = \"elbow\"\npaper_link1 = \"shoulder\"",
        "kind = \"joints\"\n[[reference.joint]]\nname = \"elbow\"\nBOGUS\n[[reference.joint]]\nname = \"shoulder\"",
    );
    assert_ne!(joints, base);
    let at = |from: &str, to: &str, text: &str| {
        assert!(text.contains(from), "the base file lacks {from}");
        text.replacen(from, to, 1)
    };
    let tables: Vec<(&str, String)> = vec![
        ("the top level", format!("bogus = 1\n{base}")),
        (
            "[controller]",
            at("[controller]", "[controller]\nbogus = 1", &base),
        ),
        (
            "controller.gains",
            at("kd = 30.0 }", "kd = 30.0, bogus = 1 }", &base),
        ),
        (
            "controller.model",
            at("mass_scale = 1.0 }", "mass_scale = 1.0, bogus = 1 }", &base),
        ),
        (
            "controller.adaptation",
            at(
                "initial = \"zero\" }",
                "initial = \"zero\", bogus = 1 }",
                &base,
            ),
        ),
        (
            "[reference]",
            at("[reference]", "[reference]\nbogus = 1", &base),
        ),
        ("[[reference.joint]]", joints.replace("BOGUS", "bogus = 1")),
        (
            "reference.joint.sines",
            joints.replace(
                "BOGUS",
                "sines = [{ amplitude = 1.0, omega = 1.0, bogus = 1 }]",
            ),
        ),
        (
            "reference.joint.quintic",
            joints.replace("BOGUS", "quintic = { bogus = 1 }"),
        ),
        ("[plant]", at("[plant]", "[plant]\nbogus = 1", &base)),
        (
            "plant.drives",
            at("[plant]", "[plant]\ndrives.elbow = { bogus = 1 }", &base),
        ),
        (
            "plant.sensors",
            at("[plant]", "[plant]\nsensors.elbow = { bogus = 1 }", &base),
        ),
        (
            "plant.payload",
            at(
                "[plant]",
                "[plant]\npayload = { mass_kg = 1.0, attach_s = 1.0, bogus = 1 }",
                &base,
            ),
        ),
        (
            "[safety]",
            at("[plant]", "[safety]\nbogus = 1\n[plant]", &base),
        ),
        (
            "[[fault]]",
            at(
                "[plant]",
                "[[fault]]\nkind = \"node-crash\"\nnode = \"ctrl\"\nbogus = 1\n[plant]",
                &base,
            ),
        ),
    ];
    let doc = doc();
    for (table, text) in tables {
        let keys = expected_keys(&experiment_error(&text));
        assert_documented(&doc, table, &keys);
    }
}

#[test]
fn every_topology_key_is_documented() {
    let base = std::fs::read_to_string("topologies/star.toml").unwrap();
    let tables = [
        ("the top level", format!("bogus = 1\n{base}")),
        (
            "[[node]]",
            base.replacen(
                "role = \"controller\"",
                "role = \"controller\"\nbogus = 1",
                1,
            ),
        ),
        (
            "[[link]]",
            base.replacen("b = \"act0:0\"", "b = \"act0:0\"\nbogus = 1", 1),
        ),
        (
            "[protocol]",
            base.replacen("[protocol]", "[protocol]\nbogus = 1", 1),
        ),
    ];
    let doc = doc();
    for (table, text) in tables {
        assert_ne!(text, base, "{table}");
        let err = xpdcs_topology::Topology::from_str(&text, Path::new("star.toml"))
            .expect_err("an unknown key was accepted")
            .to_string();
        assert_documented(&doc, table, &expected_keys(&err));
    }
}

#[test]
fn every_sweep_key_is_documented() {
    let base = std::fs::read_to_string("configs/fig4.toml").unwrap();
    let text = base
        .replace(
            "robots/gmf_a500.urdf",
            concat!(env!("CARGO_MANIFEST_DIR"), "/configs/robots/gmf_a500.urdf"),
        )
        .replacen("[sweep]", "[sweep]\nbogus = 1", 1);
    let path = std::env::temp_dir().join(format!("xpdcs-doc-sweep-{}.toml", std::process::id()));
    std::fs::write(&path, text).unwrap();
    let out = xpdcs(&["sweep", path.to_str().unwrap(), "--duration", "0.01"]);
    std::fs::remove_file(&path).ok();
    assert_eq!(out.status.code(), Some(2));
    assert_documented(&doc(), "[sweep]", &expected_keys(&stderr(&out)));
}
