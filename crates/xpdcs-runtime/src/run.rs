//! Running an experiment on a topology: build the actors, handshake, step the lockstep,
//! and summarize.

use std::time::{Duration, Instant};

use iceoryx2::prelude::{Service, ipc, local};
use xpdcs_plant::Plant;
use xpdcs_topology::{BoundTopology, Workload};

use xpdcs_log::Logger;

use crate::RunError;
use crate::actors::{ChannelStats, NodeActor, NodeReport, PlantActor, PlantRecord};
use crate::config::Experiment;
use crate::plan::Plan;
use crate::summary::Summary;
use crate::transport::Isolation;

/// How actors are mapped onto the host.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IsolationMode {
    /// Every actor stepped in a fixed order on one thread (iceoryx2 local services).
    Inline,
    /// A thread per actor, each with its own node, woken by iceoryx2 events.
    Thread,
    /// An OS process per transputer (`xpdcs node`), iceoryx2 ipc services between them.
    Process,
}

impl IsolationMode {
    pub fn as_str(self) -> &'static str {
        match self {
            IsolationMode::Inline => "inline",
            IsolationMode::Thread => "thread",
            IsolationMode::Process => "process",
        }
    }
}

/// How the clock releases cycles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// As fast as the host allows.
    Fast,
    /// Absolute-deadline sleeps at the topology's rate.
    Realtime,
}

impl Pacing {
    pub fn as_str(self) -> &'static str {
        match self {
            Pacing::Fast => "fast",
            Pacing::Realtime => "realtime",
        }
    }
}

#[derive(Debug, Clone)]
pub struct RunOptions {
    pub isolation: IsolationMode,
    pub pacing: Pacing,
    /// Overrides the experiment's duration.
    pub duration_s: Option<f64>,
    /// Write an MCAP log of the run here.
    pub log: Option<std::path::PathBuf>,
    /// Process isolation: how to start one transputer (the program and the arguments that
    /// rebuild this run's experiment); `--node`, `--prefix` and `--root` are appended.
    pub launcher: Option<Launcher>,
    /// Cycles completed so far, stored every 64 cycles for a progress display.
    pub progress: Option<Progress>,
}

/// A run's completed cycles, readable from another thread while it runs.
pub type Progress = std::sync::Arc<std::sync::atomic::AtomicU64>;

/// Where the plant hands what it produces besides the trajectory.
struct Sinks {
    log: Option<Logger>,
    progress: Option<Progress>,
}

/// How to start a transputer process.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Launcher {
    pub program: std::path::PathBuf,
    pub args: Vec<String>,
}

/// Everything a run produced.
#[derive(Debug)]
pub struct RunOutcome {
    pub summary: Summary,
    /// Where the run's iceoryx2 resources lived (all removed by the time it returns).
    pub isolation: Isolation,
    pub record: PlantRecord,
    pub plan: Plan,
    pub reports: Vec<NodeReport>,
}

/// How long an actor may stay silent before the run is declared stuck.
const STALL: Duration = Duration::from_secs(10);
/// Idle actors re-check for a STOP this often.
const IDLE: Duration = Duration::from_millis(20);

/// The workload the timing model charges the controller for.
pub fn workload(experiment: &Experiment) -> Workload {
    let c = &experiment.controller;
    let adaptation = c.adaptation_flops();
    Workload {
        dof: c.dof(),
        control_flops: c.flops() - adaptation,
        adaptation_flops: adaptation,
        estimate_values: c.estimate_count(),
    }
}

pub fn run(
    topology: BoundTopology,
    experiment: &Experiment,
    options: RunOptions,
) -> Result<RunOutcome, RunError> {
    let duration = options.duration_s.unwrap_or(experiment.duration_s);
    let plan =
        Plan::new(topology, &workload(experiment), duration).with_logging(options.log.is_some());
    let isolation = Isolation {
        wake: options.isolation != IsolationMode::Inline,
        ..Isolation::unique()
    };
    let log = match &options.log {
        Some(path) => Some(crate::log::create(path, &plan, experiment, &options)?),
        None => None,
    };
    let sinks = Sinks {
        log,
        progress: options.progress.clone(),
    };
    let started = Instant::now();
    let result = match options.isolation {
        IsolationMode::Inline => inline(&isolation, &plan, experiment, options.pacing, sinks),
        IsolationMode::Thread => threaded(&isolation, &plan, experiment, options.pacing, sinks),
        IsolationMode::Process => match options.launcher.as_ref() {
            Some(launcher) => processes(
                &isolation,
                &plan,
                experiment,
                options.pacing,
                launcher,
                sinks,
            ),
            None => Err(RunError("process isolation needs a launcher".into())),
        },
    };
    isolation.remove();
    let mut finished = result?;
    let wall = started.elapsed().as_secs_f64();
    let mut summary = Summary::new(
        &plan,
        experiment,
        &options,
        &finished.record,
        &finished.norms,
        &finished.stats,
        &finished.link_stats,
        wall,
        duration,
    );
    if let (Some(path), Some(logger)) = (&options.log, finished.logger.take()) {
        summary.log_messages = Some(end_log(logger, &summary)?);
        summary.log_file = Some(path.display().to_string());
    }
    Ok(RunOutcome {
        summary,
        isolation,
        record: finished.record,
        plan,
        reports: finished.reports,
    })
}

/// Write what only the end of the run knows, so `xpdcs report` can repeat the summary, and
/// finish the file; returns its message count per channel.
fn end_log(logger: Logger, summary: &Summary) -> Result<xpdcs_log::ChannelCounts, RunError> {
    let failed = |e: xpdcs_log::LogError| RunError(e.to_string());
    for c in &summary.channels {
        logger
            .summary(xpdcs_log::schema::LATENCY.0, c)
            .map_err(failed)?;
    }
    for l in &summary.links {
        logger
            .summary(xpdcs_log::schema::LINKS.0, l)
            .map_err(failed)?;
    }
    logger
        .end(xpdcs_log::RunEnd {
            wall_s: summary.wall_s,
            realtime_factor: summary.realtime_factor,
            slack_s: summary.slack_s,
            trajectory_fnv1a: summary.trajectory_fnv1a.clone(),
        })
        .map_err(failed)?;
    logger.finish().map_err(failed)
}

struct Finished {
    /// The run's log, still open for the end-of-run records.
    logger: Option<Logger>,
    record: PlantRecord,
    norms: xpdcs_control::ErrorNorms,
    reports: Vec<NodeReport>,
    stats: Vec<Option<ChannelStats>>,
    /// By link direction, index from * nodes + to.
    link_stats: Vec<Option<ChannelStats>>,
}

impl Finished {
    /// From in-process actors, whose raw samples are at hand.
    fn local<S: Service>(
        plant: &mut PlantActor<S>,
        plan: &Plan,
        reports: Vec<NodeReport>,
    ) -> Result<Self, RunError> {
        let channels = plan.channels.len();
        let mut stats = vec![None; channels];
        let nodes = plan.topology.topology.nodes.len();
        let mut link_stats = vec![None; nodes * nodes];
        for r in &reports {
            for (c, st) in r.stats(channels).into_iter().enumerate() {
                stats[c] = stats[c].or(st);
            }
            for (from, st) in r.link_stats(nodes).into_iter().enumerate() {
                link_stats[from * nodes + r.node] = st;
            }
        }
        Ok(Finished {
            logger: plant.take_logger(),
            record: plant.record.clone(),
            norms: plant.norms.clone(),
            reports,
            stats,
            link_stats,
        })
    }
}

/// The arm and the clock, as this run's experiment describes them.
fn plant_actor<S: Service>(
    isolation: &Isolation,
    plan: &Plan,
    experiment: &Experiment,
    sinks: Sinks,
) -> Result<PlantActor<S>, RunError> {
    let plant = Plant::new(
        &experiment.robot,
        &experiment.plant,
        plan.topology.topology.rate_hz,
    )
    .map_err(|e| RunError(e.to_string()))?;
    PlantActor::new(
        isolation,
        plan,
        plant,
        &experiment.reference,
        sinks.log,
        experiment.controller.estimate_count(),
    )
    .map(|p| p.with_progress(sinks.progress))
}

fn node_actor<S: Service>(
    isolation: &Isolation,
    plan: &Plan,
    id: usize,
    experiment: &Experiment,
) -> Result<NodeActor<S>, RunError> {
    NodeActor::new(
        isolation,
        plan,
        id,
        &experiment.controller,
        &experiment.reference,
    )
}

/// One thread: the plant releases a cycle, then every transputer is polled in a fixed order
/// until the plant holds every command.
fn inline(
    isolation: &Isolation,
    plan: &Plan,
    experiment: &Experiment,
    pacing: Pacing,
    sinks: Sinks,
) -> Result<Finished, RunError> {
    let mut plant = plant_actor::<local::Service>(isolation, plan, experiment, sinks)?;
    let mut nodes = (0..plan.topology.topology.nodes.len())
        .map(|id| node_actor::<local::Service>(isolation, plan, id, experiment))
        .collect::<Result<Vec<_>, _>>()?;
    for n in &nodes {
        if !n.outlets_connected() {
            return Err(RunError("inline actors failed to connect".into()));
        }
        n.announce_ready()?;
    }
    if !plant.all_ready()? {
        return Err(RunError(format!(
            "not ready: {}",
            plant.not_ready().join(", ")
        )));
    }
    if nodes.len() > 64 {
        return Err(RunError(
            "inline stepping supports at most 64 transputers".into(),
        ));
    }
    // The plant's samples (and the host's tick) start every cycle.
    let t = &plan.topology.topology;
    let first_mail = plan
        .topology
        .actuators
        .iter()
        .chain(t.host().iter())
        .fold(0u64, |m, &id| m | 1 << id);
    let start = Instant::now();
    for _ in 0..plan.cycles {
        if pacing == Pacing::Realtime {
            plant.pace(start);
        }
        plant.release()?;
        // A worklist of actors with mail, lowest id first: deterministic, and no empty polls.
        let mut mail: u64 = first_mail;
        while mail != 0 {
            let id = mail.trailing_zeros() as usize;
            mail &= mail - 1;
            nodes[id].poll()?;
            mail |= nodes[id].take_sent();
        }
        if !plant.poll()? {
            return Err(stuck(&plant, plan));
        }
        if pacing == Pacing::Realtime {
            plant.check_overrun(start);
        }
        plant.finish_cycle()?;
    }
    plant.stop()?;
    let reports = nodes.into_iter().map(NodeActor::into_report).collect();
    Finished::local(&mut plant, plan, reports)
}

fn stuck<S: Service>(plant: &PlantActor<S>, plan: &Plan) -> RunError {
    let joints: Vec<String> = plant
        .missing()
        .iter()
        .map(|j| plan.actor_name(plan.topology.actuators[*j]))
        .collect();
    RunError(format!(
        "cycle {}: no command reached the plant from {}",
        plant.cycle(),
        joints.join(", ")
    ))
}

/// One transputer's life: connect, announce, handle traffic until STOP. Thread mode runs
/// it on a thread, process mode in `xpdcs node`.
pub fn serve_node<S: Service>(
    isolation: &Isolation,
    plan: &Plan,
    id: usize,
    experiment: &Experiment,
    report: bool,
) -> Result<NodeReport, RunError> {
    let mut actor = node_actor::<S>(isolation, plan, id, experiment)?;
    let connect_by = Instant::now() + STALL;
    while !actor.outlets_connected() {
        if Instant::now() > connect_by {
            return Err(RunError(format!(
                "{}: its neighbours never connected",
                plan.actor_name(id)
            )));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    actor.announce_ready()?;
    let mut idle_since = Instant::now();
    while !actor.stopped {
        actor.wait(IDLE)?;
        if actor.poll()? {
            idle_since = Instant::now();
        } else if idle_since.elapsed() > STALL {
            return Err(RunError(format!(
                "{}: no traffic for {STALL:?}",
                plan.actor_name(id)
            )));
        }
    }
    if report {
        actor.send_report()?;
    }
    Ok(actor.into_report())
}

/// The plant's side of a multi-threaded or multi-process run: handshake, then every cycle.
/// `supervise` is called whenever the plant waits, and ends the run with its error.
fn lockstep<S: Service>(
    plant: &mut PlantActor<S>,
    plan: &Plan,
    pacing: Pacing,
    mut supervise: impl FnMut(u64) -> Result<(), RunError>,
) -> Result<(), RunError> {
    let ready_by = Instant::now() + STALL;
    while !plant.all_ready()? {
        supervise(0)?;
        if Instant::now() > ready_by {
            return Err(RunError(format!(
                "not ready after {STALL:?}: {}",
                plant.not_ready().join(", ")
            )));
        }
        plant.wait(Duration::from_millis(5))?;
    }
    let start = Instant::now();
    for _ in 0..plan.cycles {
        if pacing == Pacing::Realtime {
            plant.pace(start);
        }
        plant.release()?;
        let since = Instant::now();
        while !plant.poll()? {
            plant.check_signals()?;
            supervise(plant.cycle())?;
            if since.elapsed() > STALL {
                return Err(stuck(plant, plan));
            }
            plant.wait(IDLE)?;
        }
        if pacing == Pacing::Realtime {
            plant.check_overrun(start);
        }
        plant.finish_cycle()?;
    }
    Ok(())
}

/// A thread per transputer; the plant (and clock) on the calling thread.
fn threaded(
    isolation: &Isolation,
    plan: &Plan,
    experiment: &Experiment,
    pacing: Pacing,
    sinks: Sinks,
) -> Result<Finished, RunError> {
    let mut plant = plant_actor::<local::Service>(isolation, plan, experiment, sinks)?;
    let handles: Vec<_> = (0..plan.topology.topology.nodes.len())
        .map(|id| {
            let (isolation, plan, experiment) =
                (isolation.clone(), plan.clone(), experiment.clone());
            std::thread::Builder::new()
                .name(plan.actor_name(id))
                // Ports are not Send: each actor builds its own node on its thread.
                .spawn(move || {
                    serve_node::<local::Service>(&isolation, &plan, id, &experiment, false)
                })
                .map_err(|e| RunError(format!("cannot start a thread: {e}")))
        })
        .collect::<Result<_, _>>()?;
    let stepped = lockstep(&mut plant, plan, pacing, |_| Ok(()));
    // Stop the actors whatever happened, then report the first failure, theirs first.
    let stopped = plant.stop();
    let mut reports = Vec::new();
    let mut failure = None;
    for h in handles {
        match h.join() {
            Ok(Ok(r)) => reports.push(r),
            Ok(Err(e)) => failure = failure.or(Some(e)),
            Err(_) => failure = failure.or(Some(RunError("an actor thread panicked".into()))),
        }
    }
    if let Some(e) = failure {
        return Err(e);
    }
    stepped?;
    stopped?;
    Finished::local(&mut plant, plan, reports)
}

/// A process per transputer, supervised: a child that exits before the end stops the run
/// with an error naming it, and the plant's drives are zeroed.
fn processes(
    isolation: &Isolation,
    plan: &Plan,
    experiment: &Experiment,
    pacing: Pacing,
    launcher: &Launcher,
    sinks: Sinks,
) -> Result<Finished, RunError> {
    let mut plant = plant_actor::<ipc::Service>(isolation, plan, experiment, sinks)?;
    let mut children: Vec<(usize, std::process::Child)> = Vec::new();
    for id in 0..plan.topology.topology.nodes.len() {
        let name = plan.topology.topology.nodes[id].name.clone();
        let child = std::process::Command::new(&launcher.program)
            .args(&launcher.args)
            .args(["--node", &name, "--prefix", &isolation.prefix, "--root"])
            .arg(&isolation.root)
            .stdin(std::process::Stdio::null())
            .spawn();
        match child {
            Ok(c) => children.push((id, c)),
            Err(e) => {
                kill_all(&mut children);
                return Err(RunError(format!("cannot start transputer '{name}': {e}")));
            }
        }
    }
    let stepped = lockstep(&mut plant, plan, pacing, |cycle| {
        for (id, child) in &mut children {
            if let Ok(Some(status)) = child.try_wait() {
                return Err(RunError(format!(
                    "transputer '{}' (process {}) exited with {status} during cycle {cycle}; the run stopped and the drives were zeroed",
                    plan.topology.topology.nodes[*id].name,
                    child.id()
                )));
            }
        }
        Ok(())
    });
    if stepped.is_err() {
        plant.zero_torques();
    }
    let _ = plant.stop();
    // Collect the children's reports while they exit; stragglers are killed.
    let deadline = Instant::now() + Duration::from_secs(3);
    let mut failure = None;
    while !children.is_empty() {
        let _ = plant.poll();
        children.retain_mut(|(id, child)| match child.try_wait() {
            Ok(Some(status)) => {
                if !status.success() && stepped.is_ok() {
                    failure = failure.take().or(Some(RunError(format!(
                        "transputer '{}' failed: {status}",
                        plan.topology.topology.nodes[*id].name
                    ))));
                }
                false
            }
            _ => true,
        });
        if Instant::now() > deadline {
            kill_all(&mut children);
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let _ = plant.poll();
    stepped?;
    if let Some(e) = failure {
        return Err(e);
    }
    let mut finished = Finished {
        logger: plant.take_logger(),
        record: plant.record.clone(),
        norms: plant.norms.clone(),
        reports: Vec::new(),
        stats: plant.reported.clone(),
        link_stats: plant.reported_links.clone(),
    };
    finished.reports.push(NodeReport {
        forwarded: plant.reported_forwarded,
        ..NodeReport::default()
    });
    Ok(finished)
}

fn kill_all(children: &mut Vec<(usize, std::process::Child)>) {
    for (_, c) in children.iter_mut() {
        let _ = c.kill();
        let _ = c.wait();
    }
    children.clear();
}
