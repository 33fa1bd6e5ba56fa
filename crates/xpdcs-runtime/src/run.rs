//! Running an experiment on a topology: plan, build the actors where the isolation mode
//! puts them, hand them to the engine, and summarize.

use std::sync::Arc;
use std::time::{Duration, Instant};

use iceoryx2::prelude::{Service, ipc, local};
use xpdcs_control::Controller;
use xpdcs_plant::Plant;
use xpdcs_topology::{BoundTopology, NodeId, Workload};

use crate::config::Experiment;
use crate::engine::{self, Ending, Network, Records, Schedule};
use crate::error::{ErrorKind, RunError};
use crate::node::Transputer;
use crate::options::{IsolationMode, Launcher, RunOptions};
use crate::packet::{Done, Final};
use crate::plan::{Lp, Plan, PlanSpec};
use crate::plant::{PlantLp, PlantRecord};
use crate::summary::{Parts, Summary};
use crate::transport::{Fabric, Isolation, LocalBus};
use crate::wire::{WireNetwork, serve};

/// Everything a run produced.
#[derive(Debug)]
pub struct RunOutcome {
    pub summary: Summary,
    /// Where the run's iceoryx2 resources lived (all removed by the time it returns).
    pub isolation: Isolation,
    pub record: PlantRecord,
    pub plan: Arc<Plan>,
}

/// The workload the timing model charges the controller for: its law's declared operations.
pub fn workload(c: &Controller) -> Workload {
    let adaptation = c.adaptation_ops();
    Workload {
        dof: c.dof(),
        control_flops: c.ops() - adaptation,
        adaptation_flops: adaptation,
        estimate_values: c.estimate_count(),
    }
}

/// The plan of a run, refusing before any actor exists what the network cannot run.
pub fn plan(
    topology: BoundTopology,
    experiment: &Experiment,
    duration_s: f64,
    logging: bool,
) -> Result<Arc<Plan>, RunError> {
    let source = xpdcs_toml::Source {
        path: &experiment.source,
        text: &experiment.text,
    };
    let spec = PlanSpec {
        workload: workload(&experiment.controller),
        duration_s,
        safety: &experiment.safety,
        faults: &experiment.faults,
        robot: &experiment.robot,
        source,
        logging,
    };
    let plan = Plan::new(topology, spec)?;
    if plan.split() && !experiment.controller.splits() {
        return Err(RunError::input(format!(
            "{}: a split controller's adaptation node runs its law's adaptation, but this run's law {} adapts nothing: use --law anlct",
            plan.topology.topology.source.display(),
            experiment.controller.name()
        )));
    }
    // The drives' stiffness against the integration step: known only with the topology's rate.
    let h = plan.period() / experiment.plant.substeps as f64;
    for (joint, drive) in experiment.robot.joints.iter().zip(&experiment.plant.drives) {
        drive.check(h).map_err(|e| {
            RunError::input(format!(
                "{}: plant.drives.{}: {e}\n  hint: raise plant.substeps (now {} at {} Hz), or soften the gear",
                experiment.source.display(),
                joint.name,
                experiment.plant.substeps,
                plan.clock.rate_hz
            ))
        })?;
    }
    Ok(Arc::new(plan))
}

/// Run `experiment` on `topology`.
pub fn run(
    topology: BoundTopology,
    experiment: &Experiment,
    options: RunOptions,
) -> Result<RunOutcome, RunError> {
    let duration = options.duration_s.unwrap_or(experiment.duration_s);
    let plan = plan(topology, experiment, duration, options.log.is_some())?;
    run_planned(plan, experiment, options)
}

/// Run `experiment` by a plan already made with [`plan`] (for the run's duration, and with
/// logging exactly when `options.log` is set), for callers that check before they start.
pub fn run_planned(
    plan: Arc<Plan>,
    experiment: &Experiment,
    options: RunOptions,
) -> Result<RunOutcome, RunError> {
    if plan.logging != options.log.is_some() {
        return Err(RunError::new(
            ErrorKind::Log,
            "the plan was made with logging set otherwise than the run's log",
        ));
    }
    let isolation = Isolation {
        wake: options.isolation != IsolationMode::Inline,
        paced: options.pacing == crate::options::Pacing::Realtime,
        ..Isolation::unique(plan.lps())
    };
    if let Some(runs) = isolation.root.parent() {
        crate::lifeline::remove_leftovers(runs);
    }
    // Before the logger and the actors start: they inherit the scheduling.
    let scheduling = isolation
        .paced
        .then(crate::priority::RealtimeScheduling::acquire);
    let described = scheduling.as_ref().map(|s| s.description.as_str());
    let logger = match &options.log {
        Some(path) => Some(crate::log::create(
            path, &plan, experiment, &options, described,
        )?),
        None => None,
    };
    let started = Instant::now();
    let actors = Actors {
        isolation: &isolation,
        plan: &plan,
        experiment,
        options: &options,
        logger: logger.as_ref(),
    };
    let result = match options.isolation {
        IsolationMode::Inline => actors.inline(),
        IsolationMode::Thread => actors.threaded(),
        IsolationMode::Process => match options.launcher.as_ref() {
            Some(launcher) => actors.processes(launcher),
            None => Err(RunError::input("process isolation needs a launcher")),
        },
    };
    isolation.remove();
    // A signal while the actors start or stop breaks whatever it interrupts (a service's
    // creation, a send to a transputer that already stopped): it is the signal that ended
    // the run, and the message says so.
    let result = result.map_err(|e| match e.kind {
        ErrorKind::Interrupted | ErrorKind::Input => e,
        _ if crate::transport::termination_requested() => RunError::interrupted(),
        _ => e,
    });
    // On an error the logger is dropped here, which finishes the file.
    let finished = result?;
    let mut summary = Summary::new(Parts {
        plan: &plan,
        experiment,
        options: &options,
        record: &finished.record,
        norms: &finished.norms,
        finals: &finished.ending.finals,
        deadlock: finished.ending.deadlock,
        wall_s: started.elapsed().as_secs_f64(),
        scheduling: described,
    });
    // A result that is not finite is a failure, for every caller (run, sweep, benches).
    if let Some(field) = summary.non_finite() {
        return Err(RunError::new(
            ErrorKind::Diverged,
            format!(
                "the run's summary has a value that is not finite ({field}); no result is printed"
            ),
        ));
    }
    if let (Some(path), Some(logger)) = (&options.log, logger) {
        summary.log_messages = Some(crate::log::end(logger, &summary)?);
        summary.log_file = Some(path.display().to_string());
    }
    Ok(RunOutcome {
        summary,
        isolation,
        record: finished.record,
        plan,
    })
}

/// What the engine and the plant leave of a run.
struct Finished {
    ending: Ending,
    record: PlantRecord,
    norms: xpdcs_control::ErrorNorms,
}

/// One run's actors, to be built in one of three ways.
struct Actors<'a> {
    isolation: &'a Isolation,
    plan: &'a Arc<Plan>,
    experiment: &'a Experiment,
    options: &'a RunOptions,
    logger: Option<&'a xpdcs_log::Logger>,
}

impl Actors<'_> {
    fn plant<S: Service>(&self, fabric: Fabric) -> Result<PlantLp<S>, RunError> {
        let e = self.experiment;
        let plant =
            Plant::new(&e.robot, &e.plant, self.plan.clock.rate_hz).map_err(RunError::plant)?;
        PlantLp::new(
            fabric,
            self.plan.clone(),
            plant,
            &e.reference,
            self.options.progress.clone(),
        )
    }

    fn engine<S: Service>(
        &self,
        plant: &mut PlantLp<S>,
        net: &mut dyn Network,
        schedule: Schedule,
    ) -> Result<Ending, RunError> {
        engine::run(
            self.plan,
            plant,
            net,
            schedule,
            self.options.pacing,
            self.logger,
        )
    }

    /// One thread, one global event queue: the reference. Its actors share the thread,
    /// so their messages go through the thread's queues, not iceoryx2.
    fn inline(&self) -> Result<Finished, RunError> {
        let bus = LocalBus::default();
        let fabric = Fabric::InProcess(self.isolation, &bus);
        let mut plant = self.plant::<local::Service>(fabric)?;
        let nodes = (0..self.plan.topology.topology.nodes.len())
            .map(|id| transputer::<local::Service>(fabric, self.plan.clone(), id, self.experiment))
            .collect::<Result<Vec<_>, _>>()?;
        if !(plant.connected() && nodes.iter().all(Transputer::connected)) {
            return Err(RunError::new(
                ErrorKind::Transport,
                "inline actors failed to connect",
            ));
        }
        let mut net = InlineNetwork {
            nodes,
            done: Vec::new(),
        };
        let ending = self.engine(&mut plant, &mut net, Schedule::Sequential)?;
        Ok(Finished {
            ending,
            record: std::mem::take(&mut plant.record),
            norms: plant.norms.clone(),
        })
    }

    /// A thread per transputer; the plant and the engine on this one.
    fn threaded(&self) -> Result<Finished, RunError> {
        let mut plant = self.plant::<local::Service>(Fabric::Iceoryx(self.isolation))?;
        let handles: Vec<_> = (0..self.plan.topology.topology.nodes.len())
            .map(|id| {
                let (isolation, plan, experiment) = (
                    self.isolation.clone(),
                    self.plan.clone(),
                    self.experiment.clone(),
                );
                std::thread::Builder::new()
                    .name(plan.actor_name(crate::plan::lp_of(id)))
                    // Ports are not Send: each actor builds its own node on its thread.
                    .spawn(move || {
                        let node = transputer::<local::Service>(
                            Fabric::Iceoryx(&isolation),
                            plan.clone(),
                            id,
                            &experiment,
                        )?;
                        serve(node, &plan, id, isolation.paced)
                    })
                    .map(|h| (id, Some(h)))
                    .map_err(|e| {
                        RunError::new(ErrorKind::Actor, format!("cannot start a thread: {e}"))
                    })
            })
            .collect::<Result<_, _>>()?;
        let threads = std::cell::RefCell::new(handles);
        // A thread that ends before the run does (a panic, an error) ends the run at once.
        let plan = self.plan.clone();
        let supervise = || -> Result<(), RunError> {
            for (id, slot) in threads.borrow_mut().iter_mut() {
                if slot.as_ref().is_some_and(|h| h.is_finished()) {
                    let h = slot.take().expect("checked");
                    return Err(joined(&plan, *id, h.join()).err().unwrap_or_else(|| {
                        RunError::actor(format!(
                            "transputer '{}' ended during the run",
                            plan.node_name(*id)
                        ))
                    }));
                }
            }
            Ok(())
        };
        let mut net = WireNetwork::<local::Service>::new(
            self.isolation,
            self.plan.clone(),
            Box::new(supervise),
            self.options.stall,
        )?;
        let ran = net
            .handshake(|| plant.connected())
            .and_then(|()| self.engine(&mut plant, &mut net, Schedule::Conservative));
        drop(net);
        // A failing thread's own error says more than the engine's view of it.
        let mut failure = None;
        for (id, slot) in threads.into_inner() {
            if let Some(h) = slot
                && let Err(e) = joined(self.plan, id, h.join())
            {
                failure = failure.or(Some(e));
            }
        }
        let ending = match (ran, failure) {
            (Ok(ending), None) => ending,
            (Err(e), None) | (_, Some(e)) => return Err(e),
        };
        Ok(Finished {
            ending,
            record: std::mem::take(&mut plant.record),
            norms: plant.norms.clone(),
        })
    }

    /// A process per transputer (`xpdcs node`), supervised: a child that exits before the
    /// end stops the run with an error naming it.
    fn processes(&self, launcher: &Launcher) -> Result<Finished, RunError> {
        let mut plant = self.plant::<ipc::Service>(Fabric::Iceoryx(self.isolation))?;
        let children = std::cell::RefCell::new(Vec::new());
        let ran = self.supervised(&mut plant, launcher, &children);
        let mut children = children.into_inner();
        if ran.is_err() {
            kill_all(&mut children);
        }
        // Let the children exit after their stop; stragglers are killed.
        let deadline = Instant::now() + Duration::from_secs(3);
        let mut failure = None;
        while !children.is_empty() {
            children.retain_mut(|(id, child)| match child.try_wait() {
                Ok(Some(status)) => {
                    if !status.success() {
                        failure = failure.take().or(Some(RunError::actor(format!(
                            "transputer '{}' failed: {status}",
                            self.plan.node_name(*id)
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
        let ending = ran?;
        if let Some(e) = failure {
            return Err(e);
        }
        Ok(Finished {
            ending,
            record: std::mem::take(&mut plant.record),
            norms: plant.norms.clone(),
        })
    }

    /// Start the transputer processes and run the engine while watching them.
    fn supervised(
        &self,
        plant: &mut PlantLp<ipc::Service>,
        launcher: &Launcher,
        children: &std::cell::RefCell<Vec<(usize, std::process::Child)>>,
    ) -> Result<Ending, RunError> {
        let plan = self.plan;
        let supervise = || -> Result<(), RunError> {
            for (id, child) in children.borrow_mut().iter_mut() {
                if let Ok(Some(status)) = child.try_wait() {
                    return Err(RunError::actor(format!(
                        "transputer '{}' (process {}) exited with {status} during the run; the run stopped",
                        plan.node_name(*id),
                        child.id()
                    )));
                }
                if crate::lifeline::stopped(child.id()) {
                    return Err(RunError::new(
                        ErrorKind::Stalled,
                        format!(
                            "transputer '{}' (process {}) stopped responding: it is stopped (SIGSTOP or a debugger); the run ended",
                            plan.node_name(*id),
                            child.id()
                        ),
                    ));
                }
            }
            Ok(())
        };
        let mut net = WireNetwork::<ipc::Service>::new(
            self.isolation,
            plan.clone(),
            Box::new(supervise),
            self.options.stall,
        )?;
        for id in 0..plan.topology.topology.nodes.len() {
            let name = plan.node_name(id);
            let child = std::process::Command::new(&launcher.program)
                .args(&launcher.args)
                .args(["--node", name, "--prefix", &self.isolation.prefix, "--root"])
                .arg(&self.isolation.root)
                .args(self.isolation.paced.then_some("--paced"))
                // Its lifeline: the child exits when this end closes (crate::lifeline).
                .stdin(std::process::Stdio::piped())
                .spawn()
                .map_err(|e| {
                    RunError::new(
                        ErrorKind::Actor,
                        format!("cannot start transputer '{name}': {e}"),
                    )
                })?;
            children.borrow_mut().push((id, child));
        }
        net.handshake(|| plant.connected())?;
        self.engine(plant, &mut net, Schedule::Conservative)
    }
}

/// A transputer thread's end as a result: its own error, or its panic's message.
fn joined(
    plan: &Plan,
    id: NodeId,
    result: std::thread::Result<Result<(), RunError>>,
) -> Result<(), RunError> {
    match result {
        Ok(r) => r,
        Err(payload) => Err(RunError::actor(format!(
            "transputer '{}' panicked: {}",
            plan.node_name(id),
            crate::error::panic_message(payload.as_ref())
        ))),
    }
}

fn kill_all(children: &mut Vec<(usize, std::process::Child)>) {
    for (_, c) in children.iter_mut() {
        let _ = c.kill();
        let _ = c.wait();
    }
    children.clear();
}

fn transputer<S: Service>(
    fabric: Fabric,
    plan: Arc<Plan>,
    id: NodeId,
    experiment: &Experiment,
) -> Result<Transputer<S>, RunError> {
    let program = crate::roles::program(&plan, id, &experiment.controller, &experiment.reference)?;
    Transputer::new(fabric, plan, id, program)
}

/// One transputer of a process-isolated run: `xpdcs node` calls this.
pub fn serve_node(
    isolation: &Isolation,
    plan: Arc<Plan>,
    id: NodeId,
    experiment: &Experiment,
) -> Result<(), RunError> {
    let node =
        transputer::<ipc::Service>(Fabric::Iceoryx(isolation), plan.clone(), id, experiment)?;
    serve(node, &plan, id, isolation.paced)
}

/// Every transputer on the engine's thread, advanced by direct calls.
struct InlineNetwork {
    nodes: Vec<Transputer<local::Service>>,
    done: Vec<(Lp, Done)>,
}

impl Network for InlineNetwork {
    fn grant(
        &mut self,
        lp: Lp,
        horizon: xpdcs_topology::Ns,
        mail: u64,
        records: &mut Records,
    ) -> Result<(), RunError> {
        let node = &mut self.nodes[lp - 1];
        let done = node.advance(horizon, mail)?;
        for up in node.take_up() {
            records.take(up)?;
        }
        self.done.push((lp, done));
        Ok(())
    }

    fn collect(&mut self, reports: &mut Vec<(Lp, Done)>, _: &mut Records) -> Result<(), RunError> {
        reports.append(&mut self.done);
        Ok(())
    }

    fn stop(&mut self, _: &mut Records) -> Result<Vec<(Lp, Final)>, RunError> {
        Ok(self
            .nodes
            .iter()
            .map(|n| {
                (
                    n.lp(),
                    Final {
                        stats: n.stats(),
                        blocked: n.blocked(),
                    },
                )
            })
            .collect())
    }
}
