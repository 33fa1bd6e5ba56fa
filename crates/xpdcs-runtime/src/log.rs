//! The run's MCAP log: its header (metadata, attachments, the robot for the 3-D view), and
//! the end-of-run records written from the summary.

use std::collections::BTreeMap;
use std::path::Path;

use xpdcs_dynamics::nalgebra::Isometry3;
use xpdcs_log::{FrameTransform, LogHeader, Logger};

use crate::config::Experiment;
use crate::error::{ErrorKind, RunError};
use crate::options::RunOptions;
use crate::plan::Plan;

/// Open the log of this run.
pub fn create(
    path: &Path,
    plan: &Plan,
    experiment: &Experiment,
    options: &RunOptions,
    scheduling: Option<&str>,
) -> Result<Logger, RunError> {
    let robot = &experiment.robot;
    let topology = &plan.topology.topology;
    let read = |p: &Path| {
        std::fs::read(p).map_err(|e| RunError::new(ErrorKind::Log, format!("{}: {e}", p.display())))
    };
    let urdf = read(&experiment.robot_path)?;
    let mut metadata = BTreeMap::new();
    for (k, v) in [
        ("xpdcs_version", env!("CARGO_PKG_VERSION").to_string()),
        ("topology", topology.name.clone()),
        ("robot", robot.name.clone()),
        ("law", experiment.controller.name().to_string()),
        ("isolation", options.isolation.as_str().to_string()),
        ("pacing", options.pacing.as_str().to_string()),
        ("rate_hz", topology.rate_hz.to_string()),
        ("exchange", topology.protocol.exchange.as_str().to_string()),
        ("channel", topology.protocol.channel.as_str().to_string()),
        ("cycles", plan.cycles.to_string()),
        ("plant_model", experiment.plant.model.as_str().to_string()),
        ("plant_substeps", experiment.plant.substeps.to_string()),
        ("seed", "none: runs are deterministic".to_string()),
        ("joints", robot.joint_names().collect::<Vec<_>>().join(",")),
    ] {
        metadata.insert(k.to_string(), v);
    }
    if let Some(s) = scheduling {
        metadata.insert("scheduling".to_string(), s.to_string());
    }
    let attachments = vec![
        (
            "topology.toml".to_string(),
            "application/toml".to_string(),
            read(&topology.source)?,
        ),
        (
            "experiment.toml".to_string(),
            "application/toml".to_string(),
            experiment.text.clone().into_bytes(),
        ),
        (
            "robot.urdf".to_string(),
            "application/xml".to_string(),
            urdf.clone(),
        ),
    ];
    // /tf: each URDF link in its parent link's frame, so the 3-D panel moves the model;
    // the frames a fixed joint welds to their parent go once to /tf_static.
    let kinematics_robot = robot.clone();
    let mut ws = kinematics_robot.workspace();
    let kinematics = Box::new(move |q: &[f64], out: &mut Vec<FrameTransform>| {
        let poses = kinematics_robot.forward_kinematics(&mut ws, q);
        out.clear();
        for (i, link) in kinematics_robot.links.iter().enumerate() {
            let Some(parent) = &link.parent_link else {
                continue;
            };
            let p = kinematics_robot
                .links
                .iter()
                .position(|l| &l.name == parent)
                .expect("parents are links");
            let relative: Isometry3<f64> = poses[p].inverse() * poses[i];
            let (t, r) = (relative.translation.vector, relative.rotation);
            out.push(FrameTransform {
                parent: parent.clone(),
                child: link.name.clone(),
                translation: [t.x, t.y, t.z],
                rotation: [r.i, r.j, r.k, r.w],
                // On the same moving body (or both on the base): a constant transform.
                fixed: kinematics_robot.links[p].body == link.body,
            });
        }
    });
    let c = &experiment.controller;
    let estimates =
        (c.estimate_count() > 0).then(|| (c.estimate_count(), c.estimate_layout().to_string()));
    let channels = plan
        .channels
        .iter()
        .map(|c| {
            let links = c.dirs.iter().map(|&d| plan.dir_label(d)).collect();
            (c.channel.label(), links)
        })
        .collect();
    let header = LogHeader {
        estimates,
        channels,
        joint_names: robot.joint_names().map(str::to_string).collect(),
        metadata,
        attachments,
        robot_description: String::from_utf8_lossy(&urdf).into_owned(),
        kinematics: Some(kinematics),
        rate_hz: topology.rate_hz,
        selection: options.log_selection.clone(),
        encoding: options.log_encoding,
        live: options.live.clone(),
    };
    // The path is the user's: a log that cannot be created is bad input, found before any
    // cycle runs.
    Logger::create(path, header).map_err(|e| match e {
        xpdcs_log::LogError::Live(m) => RunError::input(m),
        other => RunError::input(format!("{other} (choose a writable --out FILE.mcap)")),
    })
}

/// Write what only the end of the run knows, so `xpdcs report` can repeat the summary, and
/// finish the file; returns its message count per channel.
pub fn end(logger: Logger, summary: &crate::Summary) -> Result<xpdcs_log::ChannelCounts, RunError> {
    use xpdcs_log::schema;
    for c in &summary.channels {
        logger
            .summary(schema::LATENCY.0, c)
            .map_err(RunError::log)?;
    }
    for l in &summary.links {
        logger.summary(schema::LINKS.0, l).map_err(RunError::log)?;
    }
    for n in &summary.nodes {
        logger.summary(schema::NODES.0, n).map_err(RunError::log)?;
    }
    let ns = |s: f64| (s * 1e9).round() as u64;
    let end_ns = ns(summary.duration_s);
    for f in &summary.faults {
        #[derive(serde::Serialize)]
        struct Edge<'a> {
            event: &'static str,
            #[serde(flatten)]
            fault: &'a crate::FaultRecord,
        }
        let until = f.until_s.map_or(end_ns, ns).min(end_ns);
        for (event, at) in [("start", ns(f.from_s).min(end_ns)), ("end", until)] {
            logger
                .event(schema::FAULTS.0, at, &Edge { event, fault: f })
                .map_err(RunError::log)?;
        }
    }
    for r in &summary.safety {
        logger
            .event(schema::SAFETY.0, ns(r.time_s), r)
            .map_err(RunError::log)?;
    }
    logger
        .summary(schema::RUN_END.0, &summary.run_end())
        .map_err(RunError::log)?;
    logger.finish().map_err(RunError::log)
}
