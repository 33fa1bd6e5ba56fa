//! `xpdcs check`: validate a topology and print its routes and one-cycle timing budget.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use serde_json::json;
use xpdcs_control::{Adaptation, Controller, Gains, InitialEstimate};
use xpdcs_dynamics::Robot;
use xpdcs_topology::{BoundTopology, ChannelPolicy, CycleTiming, Topology, Workload};

use super::CliError;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LawArg {
    Pd,
    Nlct,
    Anlct,
}

#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The topology file (see topologies/).
    pub topology: PathBuf,
    /// The robot the network drives. Default: the shipped robot with the topology's joint
    /// count (2: gmf_a500, 3: planar3, 6: puma560 in configs/robots/).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// The control law whose operation count sets the controller's compute time.
    #[arg(long, value_enum, default_value_t = LawArg::Nlct)]
    pub law: LawArg,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
}

/// The shipped robot for a joint count, looked up from the working directory and from the
/// topology's own folder (so `check` works from anywhere in a checkout).
pub fn default_robot(joints: usize, topology: &Path) -> Result<PathBuf, CliError> {
    let file = xpdcs_runtime::config::default_robot_file(joints).ok_or_else(|| {
        CliError::Input(format!(
            "no shipped robot has {joints} joints; pass --robot FILE.urdf"
        ))
    })?;
    let relative = Path::new("configs/robots").join(file);
    let beside = topology
        .parent()
        .and_then(Path::parent)
        .map(|root| root.join(&relative));
    [Some(relative.clone()), beside]
        .into_iter()
        .flatten()
        .find(|p| p.exists())
        .ok_or_else(|| {
            CliError::Input(format!(
                "cannot find {}; pass --robot FILE.urdf",
                relative.display()
            ))
        })
}

/// What a law costs on `robot`, for the timing model.
pub fn workload(robot: &Robot, law: LawArg) -> Workload {
    let n = robot.dof();
    let gains = Gains::diagonal(&vec![1.0; n], &vec![1.0; n]);
    let adaptation = Adaptation {
        gamma_m: 1.0,
        gamma_c: 1.0,
        epsilon: 1.0,
        initial: InitialEstimate::Zero,
    };
    let controller = match law {
        LawArg::Pd => Controller::pd(gains),
        LawArg::Nlct => Controller::nlct(robot.clone(), gains),
        LawArg::Anlct => Controller::anlct_planar(robot, gains.clone(), adaptation)
            .unwrap_or_else(|_| Controller::anlct_regressor(robot.clone(), gains, adaptation)),
    };
    let adaptation_flops = controller.adaptation_flops();
    Workload {
        dof: n,
        control_flops: controller.flops() - adaptation_flops,
        adaptation_flops,
        estimate_values: controller.estimate_count(),
    }
}

pub fn run(args: &CheckArgs) -> Result<(), CliError> {
    let topology = Topology::load(&args.topology).map_err(|e| CliError::Input(e.to_string()))?;
    let joints = topology
        .joints
        .unwrap_or_else(|| topology.with_role(xpdcs_topology::Role::Actuator).count());
    let robot_path = match &args.robot {
        Some(p) => p.clone(),
        None => default_robot(joints, &args.topology)?,
    };
    let robot = Robot::from_urdf_file(&robot_path)?;
    let names: Vec<&str> = robot.joint_names().collect();
    let bound = topology
        .bind(&names)
        .map_err(|e| CliError::Input(e.to_string()))?;
    let work = workload(&robot, args.law);
    let timing = bound.cycle_timing(&work);
    if args.json {
        println!("{}", to_json(&bound, &robot, args.law, &work, &timing));
    } else {
        print!("{}", to_text(&bound, &robot, args.law, &work, &timing));
    }
    Ok(())
}

fn law_name(law: LawArg) -> &'static str {
    match law {
        LawArg::Pd => "pd",
        LawArg::Nlct => "nlct",
        LawArg::Anlct => "anlct",
    }
}

fn depth(policy: &ChannelPolicy) -> Option<usize> {
    match policy {
        ChannelPolicy::Buffered { depth } => Some(*depth),
        _ => None,
    }
}

fn us(seconds: f64) -> String {
    format!("{:.1}", seconds * 1e6)
}

fn to_json(
    b: &BoundTopology,
    robot: &Robot,
    law: LawArg,
    work: &Workload,
    timing: &CycleTiming,
) -> String {
    let t = &b.topology;
    let name = |n: usize| t.nodes[n].name.as_str();
    let nodes: Vec<_> = t
        .nodes
        .iter()
        .enumerate()
        .map(|(id, n)| {
            let joint = b.actuators.iter().position(|&a| a == id);
            json!({
                "name": n.name, "role": n.role.as_str(), "cpu": n.cpu.name,
                "joint": joint, "joint_name": joint.map(|j| robot.joints[j].name.clone()),
                "ports": n.ports.iter().map(|p| p.map(|l| name(t.links[l].peer(id).node))).collect::<Vec<_>>(),
            })
        })
        .collect();
    let links: Vec<_> = t
        .links
        .iter()
        .map(|l| json!({"a": format!("{}:{}", name(l.a.node), l.a.port), "b": format!("{}:{}", name(l.b.node), l.b.port), "mbps": l.mbps}))
        .collect();
    let routes: Vec<_> = b
        .routes()
        .iter()
        .map(|r| {
            let m = timing
                .message(r.channel)
                .expect("every routed channel is timed");
            json!({
                "channel": r.channel.label(), "from": name(r.from), "to": name(r.to),
                "path": r.nodes().iter().map(|&n| name(n)).collect::<Vec<_>>(),
                "hops": r.hops.len(), "bytes": m.bytes,
                "sent_s": m.sent, "arrived_s": m.arrived, "latency_s": m.latency(),
            })
        })
        .collect();
    let doc = json!({
        "topology": t.name, "file": t.source.display().to_string(), "description": t.description,
        "rate_hz": t.rate_hz, "period_s": t.period(),
        "protocol": {"exchange": t.protocol.exchange.as_str(), "channel": t.protocol.channel.as_str(), "depth": depth(&t.protocol.channel)},
        "robot": robot.name, "joints": robot.joint_names().collect::<Vec<_>>(),
        "law": law_name(law), "control_flops": work.control_flops, "adaptation_flops": work.adaptation_flops,
        "nodes": nodes, "links": links, "routes": routes,
        "timing": {
            "compute_start_s": timing.compute_start, "compute_end_s": timing.compute_end,
            "apply_s": timing.apply, "estimates_ready_s": timing.estimates_ready,
            "slack_s": timing.slack(), "meets_deadline": timing.slack() >= 0.0,
        },
    });
    serde_json::to_string_pretty(&doc).expect("a JSON value always serializes")
}

fn to_text(
    b: &BoundTopology,
    robot: &Robot,
    law: LawArg,
    work: &Workload,
    timing: &CycleTiming,
) -> String {
    let t = &b.topology;
    let name = |n: usize| t.nodes[n].name.as_str();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "topology '{}' ({}): {}",
        t.name,
        t.source.display(),
        t.description
    );
    let policy = match t.protocol.channel {
        ChannelPolicy::Buffered { depth } => format!("buffered (depth {depth})"),
        p => p.as_str().to_string(),
    };
    let _ = writeln!(
        s,
        "  {} Hz (period {} us), exchange {}, channels {}; robot '{}' ({} joints), law {}: {} flops per cycle{}",
        t.rate_hz,
        us(t.period()),
        t.protocol.exchange.as_str(),
        policy,
        robot.name,
        robot.dof(),
        law_name(law),
        work.control_flops + work.adaptation_flops,
        if t.adaptation().is_some() {
            format!(" ({} on the adaptation node)", work.adaptation_flops)
        } else {
            String::new()
        }
    );
    let _ = writeln!(
        s,
        "\nnodes\n  {:<8} {:<11} {:<8} {:<14} ports",
        "name", "role", "cpu", "joint"
    );
    for (id, n) in t.nodes.iter().enumerate() {
        let joint = b
            .actuators
            .iter()
            .position(|&a| a == id)
            .map_or("-".to_string(), |j| format!("{j} {}", robot.joints[j].name));
        let ports: Vec<String> = n
            .ports
            .iter()
            .enumerate()
            .filter_map(|(p, l)| l.map(|l| format!("{p}:{}", name(t.links[l].peer(id).node))))
            .collect();
        let _ = writeln!(
            s,
            "  {:<8} {:<11} {:<8} {:<14} {}",
            n.name,
            n.role.as_str(),
            n.cpu.name,
            joint,
            ports.join(" ")
        );
    }
    let _ = writeln!(s, "\nlinks");
    for l in &t.links {
        let _ = writeln!(
            s,
            "  {:>8}:{} <-> {}:{:<3} {} Mbit/s",
            name(l.a.node),
            l.a.port,
            name(l.b.node),
            l.b.port,
            l.mbps
        );
    }
    let _ = writeln!(
        s,
        "\nroutes and modeled latency (us from the sample at t_k)"
    );
    let _ = writeln!(
        s,
        "  {:<15} {:>5} {:>4}  {:<28} {:>8} {:>8} {:>8}",
        "channel", "bytes", "hops", "path", "sent", "arrived", "latency"
    );
    for r in b.routes() {
        let m = timing
            .message(r.channel)
            .expect("every routed channel is timed");
        let path: Vec<&str> = r.nodes().iter().map(|&n| name(n)).collect();
        let _ = writeln!(
            s,
            "  {:<15} {:>5} {:>4}  {:<28} {:>8} {:>8} {:>8}",
            r.channel.label(),
            m.bytes,
            r.hops.len(),
            path.join(" -> "),
            us(m.sent),
            us(m.arrived),
            us(m.latency())
        );
    }
    let _ = writeln!(s, "\none-cycle budget (us from the sample at t_k)");
    let _ = writeln!(
        s,
        "  control law on {}: {} .. {}",
        name(t.controller()),
        us(timing.compute_start),
        us(timing.compute_end)
    );
    for (j, at) in timing.apply.iter().enumerate() {
        let _ = writeln!(
            s,
            "  torque {j} ({}) applied at {}",
            robot.joints[j].name,
            us(*at)
        );
    }
    if let Some(ready) = timing.estimates_ready {
        let _ = writeln!(
            s,
            "  new estimates held by the controller at {} (slack {})",
            us(ready),
            us(t.period() - ready)
        );
    }
    let slack = timing.slack();
    let verdict = if slack >= 0.0 {
        "meets the deadline"
    } else {
        "MISSES the deadline: commands land after the next sample"
    };
    let _ = writeln!(
        s,
        "  slack to the {} us period: {} us, {verdict}",
        us(t.period()),
        us(slack)
    );
    s
}
