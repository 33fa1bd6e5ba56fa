//! The `[sweep]` table of an experiment file and the cells it expands to.
//!
//! ```toml
//! [sweep]
//! laws = ["pd", "nlct", "anlct"]                 # registered laws; default: the file's controller.law
//! omega = [2.0, 4.0, 6.0, 8.0]                   # eq. 14-15 (reference.kind = "paper-fig5")
//! duration_s = [300.0]                           # default: the file's duration_s
//! topologies = ["../topologies/star.toml"]       # relative to this file (the default)
//!
//! [[sweep.variant]]                              # default: the file as it is
//! name = "fanuc elbow"
//! plant.drives.elbow = "fanuc-47"                # any keys of the file, merged over it
//! ```
//!
//! The network keys (`rate_hz`, `link_mbps`, `protocol.*`, `node.<name>.cpu`) override the
//! topology per cell: see [`crate::network`].
//!
//! Cells are the product topology x variant x network x duration x omega x law, in that
//! order (the law varies fastest, so a table reads law by law).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use xpdcs_control::Laws;
use xpdcs_runtime::Experiment;
use xpdcs_toml::{ConfigError, Source, Spanned, span_of};
use xpdcs_topology::{BoundTopology, Topology};

use crate::network::{Coordinates, NetworkEdit, NetworkLists, NodeLists, ProtocolLists};

#[derive(Debug, Deserialize)]
struct SweepFile {
    sweep: Option<SweepTable>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepTable {
    laws: Option<Vec<Spanned<String>>>,
    omega: Option<Spanned<Vec<f64>>>,
    duration_s: Option<Spanned<Vec<f64>>>,
    topologies: Option<Vec<Spanned<String>>>,
    rate_hz: Option<Spanned<Vec<f64>>>,
    link_mbps: Option<Spanned<Vec<f64>>>,
    #[serde(default)]
    protocol: ProtocolLists,
    #[serde(default)]
    node: BTreeMap<String, NodeLists>,
    #[serde(default)]
    variant: Vec<Spanned<VariantTable>>,
}

#[derive(Debug, Deserialize)]
struct VariantTable {
    name: String,
    #[serde(flatten)]
    set: toml::Table,
}

impl VariantTable {
    /// The variant's `topology` key, a table merged over each topology file.
    fn topology(&self) -> Option<&toml::Value> {
        self.set.get("topology")
    }

    /// The rest of the variant: keys of the experiment file.
    fn experiment_keys(&self) -> toml::Table {
        let mut keys = self.set.clone();
        keys.remove("topology");
        keys
    }
}

/// A topology file's text (read again: `Topology` keeps only what it validated).
fn written_text(path: &Path) -> Result<String, ConfigError> {
    xpdcs_toml::read(path, "topology files ship in topologies/")
}

/// One experiment of the grid, bound to its topology and ready to run.
#[derive(Debug, Clone)]
pub struct Cell {
    /// The law's registered name.
    pub law: String,
    pub omega: Option<f64>,
    pub duration_s: f64,
    /// The topology file's stem ("star").
    pub topology: String,
    pub variant: Option<String>,
    /// What the sweep's network keys changed in the topology, and where that puts the cell.
    pub edit: NetworkEdit,
    pub network: Coordinates,
    /// The static model's (`check`'s) cycle, s from the sample to its last activity: the
    /// cycle fits its period below the rate 1 / this. None when the cycle deadlocks.
    pub predicted_cycle_s: Option<f64>,
    pub experiment: Experiment,
    pub bound: BoundTopology,
}

impl Cell {
    pub fn law_name(&self) -> &str {
        &self.law
    }

    /// "anlct omega=8 star 400Hz sync fanuc-elbow 300s", naming only what is set.
    pub fn label(&self) -> String {
        let mut parts = vec![self.law_name().to_string()];
        if let Some(w) = self.omega {
            parts.push(format!("omega={w}"));
        }
        parts.push(self.topology.clone());
        let network = self.edit.label();
        if !network.is_empty() {
            parts.push(network);
        }
        if let Some(v) = &self.variant {
            parts.push(v.clone());
        }
        parts.push(format!("{}s", self.duration_s));
        parts.join(" ")
    }
}

/// A whole sweep: its cells, and the joints the paper calls link 0 and link 1.
#[derive(Debug, Clone)]
pub struct Grid {
    pub source: PathBuf,
    pub cells: Vec<Cell>,
    pub joint_names: Vec<String>,
    pub link0: usize,
    pub link1: usize,
}

/// What the command line may override.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    pub laws: Option<Vec<String>>,
    pub omega: Option<Vec<f64>>,
    pub duration_s: Option<f64>,
}

fn plain(path: &Path, key: &str, message: String, hint: &str) -> ConfigError {
    ConfigError {
        file: path.to_path_buf(),
        position: None,
        key: key.into(),
        message,
        hint: hint.into(),
    }
}

/// The most cells a sweep may have (each is built and checked before any runs).
pub const MAX_CELLS: usize = 10_000;

/// Merge `over` into `base`, table by table.
fn merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

impl Grid {
    /// The files the grid was read from: its experiment file, topologies and robots.
    pub fn inputs(&self) -> Vec<PathBuf> {
        let mut inputs = vec![self.source.clone()];
        for c in &self.cells {
            for p in [&c.bound.topology.source, &c.experiment.robot_path] {
                if !inputs.contains(p) {
                    inputs.push(p.clone());
                }
            }
        }
        inputs
    }

    /// Read `path`'s experiment and `[sweep]`, and build and bind every cell (so a bad
    /// cell is reported before anything runs).
    /// Laws are built from `laws`, which must know every law the grid names.
    pub fn load(path: &Path, overrides: &Overrides, registry: &Laws) -> Result<Grid, ConfigError> {
        // The file as written must be a valid experiment: its errors keep their lines.
        let base = Experiment::load(path, None, None, registry)?;
        let src = Source {
            path,
            text: &base.text,
        };
        let sweep = src.parse::<SweepFile>()?.sweep;
        let table: toml::Table = toml::from_str(&base.text).expect("parsed above");
        let dir = path.parent().unwrap_or(Path::new("."));
        let file_law = base.controller.name().to_string();
        let laws = match (
            overrides.laws.clone(),
            sweep.as_ref().and_then(|s| s.laws.as_ref()),
        ) {
            (Some(l), _) => l,
            (None, Some(l)) => {
                if let Some(unknown) = l.iter().find(|n| !registry.contains(n.get_ref())) {
                    return Err(src.error(
                        span_of(unknown),
                        "sweep.laws",
                        format!("unknown law '{}'", unknown.get_ref()),
                        registry.unknown_hint(),
                    ));
                }
                l.iter().map(|n| n.get_ref().clone()).collect()
            }
            (None, None) => vec![file_law.clone()],
        };
        if laws.is_empty() {
            return Err(plain(
                path,
                "sweep.laws",
                "names no law".into(),
                &format!("list one or more of: {}", registry.listed()),
            ));
        }
        let omega_span = sweep
            .as_ref()
            .and_then(|s| s.omega.as_ref())
            .and_then(span_of);
        let omegas: Vec<Option<f64>> = match (
            &overrides.omega,
            sweep.as_ref().and_then(|s| s.omega.as_ref()),
        ) {
            (Some(o), _) => o.iter().copied().map(Some).collect(),
            (None, Some(o)) => o.get_ref().iter().copied().map(Some).collect(),
            (None, None) => vec![None],
        };
        let omega_bound = xpdcs_control::config::OMEGA;
        if let Some(w) = omegas.iter().flatten().find(|w| !omega_bound.admits(**w)) {
            return Err(src.error(
                omega_span,
                "sweep.omega",
                format!("{w} is out of range: {}", omega_bound.describe()),
                "the paper uses omega = [2.0, 4.0, 6.0, 8.0] (rad/s)",
            ));
        }
        if omegas.is_empty() {
            return Err(src.error(
                omega_span,
                "sweep.omega",
                "is an empty list",
                "the paper uses omega = [2.0, 4.0, 6.0, 8.0] (rad/s)",
            ));
        }
        let fig5 = table
            .get("reference")
            .and_then(|r| r.get("kind"))
            .and_then(toml::Value::as_str)
            == Some("paper-fig5");
        if omegas.iter().any(Option::is_some) && !fig5 {
            return Err(src.error(
                omega_span,
                "sweep.omega",
                "omega varies the reference of eq. 14-15, but this file's reference is not kind = \"paper-fig5\"",
                "set reference.kind = \"paper-fig5\" (with an omega), or remove sweep.omega",
            ));
        }
        let durations: Vec<f64> = match (
            overrides.duration_s,
            sweep.as_ref().and_then(|s| s.duration_s.as_ref()),
        ) {
            (Some(d), _) => vec![d],
            (None, Some(d)) => {
                let bound = xpdcs_runtime::DURATION_S;
                if let Some(v) = d.get_ref().iter().find(|v| !bound.admits(**v)) {
                    return Err(src.error(
                        span_of(d),
                        "sweep.duration_s",
                        format!("{v} is out of range: {}", bound.describe()),
                        "the paper ran 300 s per cell: duration_s = [300.0]",
                    ));
                }
                if d.get_ref().is_empty() {
                    return Err(src.error(
                        span_of(d),
                        "sweep.duration_s",
                        "is an empty list",
                        "the paper ran 300 s per cell: duration_s = [300.0]",
                    ));
                }
                d.get_ref().clone()
            }
            (None, None) => vec![base.duration_s],
        };
        let topologies: Vec<PathBuf> = match sweep.as_ref().and_then(|s| s.topologies.as_ref()) {
            Some(t) => t.iter().map(|p| dir.join(p.get_ref())).collect(),
            None => {
                // The shipped star, beside the configs (or under the working directory).
                let star = [dir.join("../topologies/star.toml"), PathBuf::from("topologies/star.toml")]
                    .into_iter()
                    .find(|p| p.exists())
                    .ok_or_else(|| {
                        plain(
                            path,
                            "sweep.topologies",
                            "names no topology, and there is no topologies/star.toml to default to".into(),
                            "list topology files relative to this file: topologies = [\"../topologies/star.toml\"]",
                        )
                    })?;
                vec![star]
            }
        };
        if topologies.is_empty() {
            return Err(plain(
                path,
                "sweep.topologies",
                "is an empty list".into(),
                "name one or more topology files relative to this file, or remove the key for the star",
            ));
        }
        let variants: Vec<Option<&VariantTable>> = match &sweep {
            Some(s) if !s.variant.is_empty() => {
                s.variant.iter().map(|v| Some(v.get_ref())).collect()
            }
            _ => vec![None],
        };
        let lists = match &sweep {
            Some(s) => NetworkLists {
                rate_hz: s.rate_hz.clone(),
                link_mbps: s.link_mbps.clone(),
                protocol: s.protocol.clone(),
                node: s.node.clone(),
            },
            None => NetworkLists::default(),
        };
        let edits = lists.edits(&src, MAX_CELLS)?;
        for (variant, spanned) in variants
            .iter()
            .flatten()
            .zip(sweep.iter().flat_map(|s| &s.variant))
        {
            let Some(topology) = variant.topology() else {
                continue;
            };
            let topology = topology.as_table().ok_or_else(|| {
                src.error(
                    span_of(spanned),
                    "sweep.variant.topology",
                    format!("variant '{}': topology must be a table", variant.name),
                    "set topology keys as a table: topology.link_mbps = 5.0",
                )
            })?;
            if let Some(key) = lists.conflict(topology) {
                return Err(src.error(
                    span_of(spanned),
                    format!("sweep.variant.topology.{key}"),
                    format!(
                        "variant '{}' sets {key}, which the sweep also varies",
                        variant.name
                    ),
                    format!("remove it from the variant, or sweep.{key} from the sweep"),
                ));
            }
        }
        let cells_wanted = [
            topologies.len(),
            variants.len(),
            edits.len(),
            durations.len(),
            omegas.len(),
            laws.len(),
        ]
        .iter()
        .try_fold(1usize, |product, n| product.checked_mul(*n))
        .unwrap_or(usize::MAX);
        if cells_wanted > MAX_CELLS {
            return Err(plain(
                path,
                "sweep",
                format!(
                    "{} topologies x {} variants x {} network points x {} durations x {} omegas x {} laws = {cells_wanted} cells, more than the {MAX_CELLS} a sweep may have",
                    topologies.len(),
                    variants.len(),
                    edits.len(),
                    durations.len(),
                    omegas.len(),
                    laws.len()
                ),
                "split the grid into several sweeps, or shorten its lists",
            ));
        }
        let joint_names: Vec<String> = base.robot.joint_names().map(str::to_string).collect();
        let names: Vec<&str> = joint_names.iter().map(String::as_str).collect();
        let paper_link = |key: &str, default: &str, fallback: usize| {
            let name = table
                .get("reference")
                .and_then(|r| r.get(key))
                .and_then(toml::Value::as_str)
                .unwrap_or(default);
            base.robot
                .joint_index(name)
                .unwrap_or(fallback.min(names.len() - 1))
        };
        let (link0, link1) = (
            paper_link("paper_link0", "elbow", 0),
            paper_link("paper_link1", "shoulder", 1),
        );
        let swept: Vec<&str> = lists.swept_nodes().collect();
        let mut cells = Vec::new();
        for topology_path in &topologies {
            // Validated as written first, so that its own errors keep their lines.
            let written = Topology::load(topology_path)?;
            if let Some(missing) = swept.iter().find(|n| written.node_id(n).is_none()) {
                let nodes: Vec<&str> = written.nodes.iter().map(|n| n.name.as_str()).collect();
                return Err(plain(
                    path,
                    &format!("sweep.node.{missing}"),
                    format!(
                        "{} has no node '{missing}' (its nodes: {})",
                        topology_path.display(),
                        nodes.join(", ")
                    ),
                    "name a node every swept topology has, or sweep that topology on its own",
                ));
            }
            let topology_table: toml::Table = toml::from_str(&written_text(topology_path)?)
                .map_err(|e| plain(topology_path, "", e.to_string(), ""))?;
            let stem = topology_path
                .file_stem()
                .map_or("topology".into(), |s| s.to_string_lossy().into_owned());
            for variant in &variants {
                let variant_topology = variant
                    .and_then(|v| v.topology())
                    .and_then(toml::Value::as_table);
                for edit in &edits {
                    let topology = if variant_topology.is_none() && *edit == NetworkEdit::default()
                    {
                        written.clone()
                    } else {
                        let mut doc = topology_table.clone();
                        if let Some(t) = variant_topology {
                            merge(&mut doc, t);
                        }
                        edit.apply(&mut doc);
                        let text = toml::to_string(&doc).expect("a TOML table serializes");
                        let cell: Vec<String> = [edit.label()]
                            .into_iter()
                            .chain(variant.map(|v| format!("variant '{}'", v.name)))
                            .filter(|p| !p.is_empty())
                            .collect();
                        let where_ = format!(
                            "{} (sweep cell: {})",
                            topology_path.display(),
                            cell.join(", ")
                        );
                        Topology::from_str(&text, topology_path).map_err(|e| ConfigError {
                            file: PathBuf::from(&where_),
                            position: None,
                            ..e
                        })?
                    };
                    let network = Coordinates::of(&topology, &swept);
                    for &duration_s in &durations {
                        for &omega in &omegas {
                            let mut doc = table.clone();
                            doc.remove("sweep");
                            if let Some(v) = variant {
                                merge(&mut doc, &v.experiment_keys());
                            }
                            doc.insert("duration_s".into(), duration_s.into());
                            if let Some(w) = omega
                                && let Some(toml::Value::Table(r)) = doc.get_mut("reference")
                            {
                                r.insert("omega".into(), w.into());
                            }
                            let text = toml::to_string(&doc).expect("a TOML table serializes");
                            for law in &laws {
                                let where_ = format!(
                                    "{} (sweep cell: law {}{}{}{})",
                                    path.display(),
                                    law,
                                    omega.map_or(String::new(), |w| format!(", omega {w}")),
                                    Some(edit.label())
                                        .filter(|l| !l.is_empty())
                                        .map_or(String::new(), |l| format!(", {l}")),
                                    variant.map_or(String::new(), |v| format!(
                                        ", variant '{}'",
                                        v.name
                                    )),
                                );
                                // Overrides are merged into a regenerated document, so its
                                // positions would mislead: the error names the cell instead.
                                // The file's own law checks its params (a variant may set
                                // them); another law ignores what it does not read.
                                let replaced = (*law != file_law).then_some(law.as_str());
                                let experiment =
                                    Experiment::parse(path, text.clone(), None, replaced, registry)
                                        .map_err(|e| ConfigError {
                                            file: PathBuf::from(&where_),
                                            position: None,
                                            ..e
                                        })?;
                                let cell_joints: Vec<&str> =
                                    experiment.robot.joint_names().collect();
                                if cell_joints != names {
                                    return Err(plain(
                                        Path::new(&where_),
                                        "robot",
                                        format!(
                                            "this cell's robot has joints {}, the file's has {}: a sweep compares cells of one robot",
                                            cell_joints.join(", "),
                                            names.join(", ")
                                        ),
                                        "sweep robots with other joints in a sweep of their own",
                                    ));
                                }
                                let bound = topology.clone().bind(&names)?;
                                // What a run refuses at its start, refused before any cell runs.
                                let plan = xpdcs_runtime::plan(
                                    bound.clone(),
                                    &experiment,
                                    duration_s,
                                    false,
                                )
                                .map_err(|e| plain(Path::new(&where_), "", e.to_string(), ""))?;
                                let predicted = plan.predicted();
                                let predicted_cycle_s = predicted.stuck.is_empty().then(|| {
                                    xpdcs_topology::time::seconds(predicted.busy_until_ns)
                                });
                                cells.push(Cell {
                                    law: law.clone(),
                                    omega,
                                    duration_s,
                                    topology: stem.clone(),
                                    variant: variant.map(|v| v.name.clone()),
                                    edit: edit.clone(),
                                    network: network.clone(),
                                    predicted_cycle_s,
                                    experiment,
                                    bound,
                                });
                            }
                        }
                    }
                }
            }
        }
        Ok(Grid {
            source: path.to_path_buf(),
            cells,
            joint_names,
            link0,
            link1,
        })
    }
}
