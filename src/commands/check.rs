//! `xpdcs check`: validate a topology and print its routes and one-cycle timing budget.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use clap::Args;
use serde_json::json;
use xpdcs_control::config::FormName;
use xpdcs_control::{Adaptation, AdaptationSetup, Gains, InitialEstimate, LawSetup, Laws, NLCT};
use xpdcs_dynamics::Robot;
use xpdcs_topology::time::seconds;
use xpdcs_topology::{BoundTopology, ChannelPolicy, CycleTiming, Topology, Workload};

use super::CliError;

#[derive(Debug, Args)]
pub struct CheckArgs {
    /// The topology file (see topologies/).
    pub topology: PathBuf,
    /// The robot the network drives. Default: the shipped robot with the topology's joint
    /// count (2: gmf_a500, 3: planar3, 6: puma560 in configs/robots/).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// The control law whose operation count sets the controller's compute time [default:
    /// the experiment's law, as for `run`: of --config, or of run's default configs/fig4.toml
    /// for a two-joint topology without --robot; nlct for any other robot].
    #[arg(long)]
    pub law: Option<String>,
    /// Also validate an experiment on this topology exactly as `run --config` does at its
    /// start (robot, gains, drives against the rate, the run's memory), and time its law.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Simulated seconds for the run checks (default: the experiment's duration_s, or 10).
    #[arg(long, allow_negative_numbers = true)]
    pub duration: Option<f64>,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
}

/// The shipped robot for a joint count.
pub fn default_robot(joints: usize, topology: &Path) -> Result<PathBuf, CliError> {
    let file = xpdcs_runtime::default_robot_file(joints).ok_or_else(|| {
        CliError::Input(format!(
            "no shipped robot has {joints} joints; pass --robot FILE.urdf"
        ))
    })?;
    let relative = Path::new("configs/robots").join(file);
    super::shipped(&relative, topology).ok_or_else(|| {
        CliError::Input(format!(
            "cannot find {}; pass --robot FILE.urdf",
            relative.display()
        ))
    })
}

/// What a law costs on `robot` without an experiment, for the timing model: the law built
/// with unit gains, no model error and no parameters of its own.
pub fn workload(robot: &Robot, law: &str, laws: &Laws) -> Result<Workload, CliError> {
    let n = robot.dof();
    let gains = Gains::diagonal(&vec![1.0; n], &vec![1.0; n]);
    let adaptation = AdaptationSetup {
        adaptation: Adaptation {
            gamma_m: 1.0,
            gamma_c: 1.0,
            epsilon: 1.0,
            initial: InitialEstimate::Zero,
        },
        from_true_robot: false,
        form: FormName::Auto,
    };
    let params = Default::default();
    let src = xpdcs_toml::Source {
        path: Path::new("(check without --config)"),
        text: "",
    };
    let setup = LawSetup::new(src, robot, robot, &gains, &adaptation, &params);
    let controller = laws.build(law, &setup, false).map_err(|e| {
        CliError::Input(format!(
            "{e}\n  hint: give an experiment that sets the law's parameters with --config FILE"
        ))
    })?;
    Ok(xpdcs_runtime::workload(&controller))
}

pub fn run(args: &CheckArgs, laws: &Laws) -> Result<(), CliError> {
    if let Some(d) = args.duration {
        super::run::check_duration(d)?;
    }
    if let Some(config) = &args.config {
        return with_experiment(args, config, laws);
    }
    super::run::missing_topology_hint(&args.topology)?;
    let topology = Topology::load(&args.topology).map_err(|e| CliError::Input(e.to_string()))?;
    let joints = topology
        .joints
        .unwrap_or_else(|| topology.with_role(xpdcs_topology::Role::Actuator).count());
    // What `run` would run on this topology without --config, checked as it would be.
    if args.robot.is_none()
        && joints == 2
        && let Some(config) = super::shipped(Path::new(super::run::DEFAULT_CONFIG), &args.topology)
    {
        return with_experiment(args, &config, laws);
    }
    let law = args.law.as_deref().unwrap_or(NLCT);
    let robot_path = match &args.robot {
        Some(p) => p.clone(),
        None => default_robot(joints, &args.topology)?,
    };
    let robot = Robot::from_urdf_file(&robot_path)?;
    let names: Vec<&str> = robot.joint_names().collect();
    let bound = topology
        .bind(&names)
        .map_err(|e| CliError::Input(e.to_string()))?;
    let work = workload(&robot, law, laws)?;
    // What a run refuses of the network alone (routes too long for a message's hop
    // record, a run too long to keep), refused here with the same message; with the
    // e-stop channels a run has by default.
    let safety = xpdcs_runtime::Safety::defaults(&robot);
    let spec = xpdcs_runtime::PlanSpec {
        workload: work,
        duration_s: args.duration.unwrap_or(10.0),
        safety: &safety,
        faults: &[],
        robot: &robot,
        source: xpdcs_toml::Source {
            path: Path::new("(check without --config)"),
            text: "",
        },
        logging: false,
    };
    xpdcs_runtime::Plan::new(bound.clone(), spec).map_err(super::run::run_error)?;
    print(args, &bound, &robot, law, &work)
}

/// `check --config`: the experiment is built and planned as `run` builds and plans it, so
/// that what one refuses the other refuses, with one message.
fn with_experiment(args: &CheckArgs, config: &Path, laws: &Laws) -> Result<(), CliError> {
    let (experiment, bound) = super::run::load(
        &args.topology,
        config,
        args.robot.as_deref(),
        args.law.as_deref(),
        laws,
    )?;
    let duration = args.duration.unwrap_or(experiment.duration_s);
    xpdcs_runtime::plan(bound.clone(), &experiment, duration, false)
        .map_err(super::run::run_error)?;
    let law = experiment.controller.name();
    let work = xpdcs_runtime::workload(&experiment.controller);
    print(args, &bound, &experiment.robot, law, &work)
}

fn print(
    args: &CheckArgs,
    bound: &BoundTopology,
    robot: &Robot,
    law: &str,
    work: &Workload,
) -> Result<(), CliError> {
    let timing = bound.cycle_timing(work);
    if args.json {
        outln!("{}", to_json(bound, robot, law, work, &timing));
    } else {
        out!("{}", to_text(bound, robot, law, work, &timing));
    }
    Ok(())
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

/// A modeled instant in us, or "never".
fn us_ns(ns: xpdcs_topology::Ns) -> String {
    if ns == xpdcs_topology::NEVER {
        "never".into()
    } else {
        format!("{:.3}", seconds(ns) * 1e6)
    }
}

fn to_json(
    b: &BoundTopology,
    robot: &Robot,
    law: &str,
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
                "sent_s": m.sent(), "arrived_s": m.arrived(), "delivered_s": m.delivered(),
                "latency_s": m.latency(),
                "hop_timing": m.hops.iter().map(|h| json!({
                    "link": format!("{}->{}", name(h.hop.from), name(h.hop.to)),
                    "start_s": seconds(h.start_ns), "end_s": seconds(h.end_ns),
                })).collect::<Vec<_>>(),
            })
        })
        .collect();
    let doc = json!({
        "topology": t.name, "file": t.source.display().to_string(), "description": t.description,
        "rate_hz": t.rate_hz, "period_s": t.period(),
        "protocol": {"exchange": t.protocol.exchange.as_str(), "channel": t.protocol.channel.as_str(), "depth": depth(&t.protocol.channel)},
        "robot": robot.name, "joints": robot.joint_names().collect::<Vec<_>>(),
        "law": law, "control_flops": work.control_flops, "adaptation_flops": work.adaptation_flops,
        "nodes": nodes, "links": links, "routes": routes,
        "timing": {
            "compute_start_s": timing.compute_start(), "compute_end_s": timing.compute_end(),
            "apply_s": (0..timing.apply_ns.len()).map(|j| timing.apply(j)).collect::<Vec<_>>(),
            "loop_s": seconds(timing.loop_ns), "busy_until_s": seconds(timing.busy_until_ns),
            "slack_s": Some(timing.slack()).filter(|s| s.is_finite()), "fits": timing.fits(), "stuck": timing.stuck,
        },
    });
    serde_json::to_string_pretty(&doc).expect("a JSON value always serializes")
}

fn to_text(
    b: &BoundTopology,
    robot: &Robot,
    law: &str,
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
        law,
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
        "\nroutes and predicted latency (us from the sample at t_k; latency: sent to delivered)"
    );
    let _ = writeln!(
        s,
        "  {:<15} {:>5} {:>4}  {:<28} {:>8} {:>8} {:>9} {:>8}",
        "channel", "bytes", "hops", "path", "sent", "arrived", "delivered", "latency"
    );
    for r in b.routes() {
        let m = timing
            .message(r.channel)
            .expect("every routed channel is timed");
        let path: Vec<&str> = r.nodes().iter().map(|&n| name(n)).collect();
        let _ = writeln!(
            s,
            "  {:<15} {:>5} {:>4}  {:<28} {:>8} {:>8} {:>9} {:>8}",
            r.channel.label(),
            m.bytes,
            r.hops.len(),
            path.join(" -> "),
            us_ns(m.sent_ns),
            us_ns(m.arrived_ns),
            us_ns(m.delivered_ns),
            us_ns(m.latency_ns())
        );
    }
    let _ = writeln!(s, "\none-cycle budget (us from the sample at t_k)");
    let _ = writeln!(
        s,
        "  control law on {}: {} .. {}",
        name(t.controller()),
        us_ns(timing.compute_start_ns),
        us_ns(timing.compute_end_ns)
    );
    for (j, at) in timing.apply_ns.iter().enumerate() {
        let _ = writeln!(
            s,
            "  torque {j} ({}) applied at {}",
            robot.joints[j].name,
            us_ns(*at)
        );
    }
    let _ = writeln!(
        s,
        "  controller loops back at {}; last activity ends at {}",
        us_ns(timing.loop_ns),
        us_ns(timing.busy_until_ns)
    );
    let slack = timing.slack();
    let verdict = if !timing.stuck.is_empty() {
        format!(
            "the cycle DEADLOCKS ({}): `xpdcs run` stops and names the wait-for cycle",
            timing.stuck.join(", ")
        )
    } else if timing.fits() {
        "the cycle fits: `xpdcs run` repeats this timeline every period".to_string()
    } else {
        "the cycle does NOT fit in the period: this prediction's assumption fails, and `xpdcs run` shows what happens instead (waiting, stretched cycles, skipped samples)".to_string()
    };
    let slack = if slack.is_finite() {
        format!("{} us", us(slack))
    } else {
        "none".into()
    };
    let _ = writeln!(
        s,
        "  slack of the last command to the {} us period: {slack}; {verdict}",
        us(t.period()),
    );
    s
}
