//! The engine and the transputers across threads or processes: the engine grants each one
//! time on `ctl/<node>`, and it reports (its next event, what it sent, log records, and at
//! the end its statistics) on `up/<node>`. A transputer sleeps between grants.

use std::time::{Duration, Instant};

use iceoryx2::prelude::Service;
use xpdcs_topology::{NodeId, Ns};

use crate::engine::{Network, Records};
use crate::error::{ErrorKind, RunError};
use crate::node::Transputer;
use crate::packet::{Done, Final, Message};
use crate::plan::{Lp, Plan, lp_of};
use crate::transport::{Fabric, Input, Isolation, Outlet, Ports, Qos};

/// How long the actors may take to start and connect, and a transputer may wait for its
/// next grant (the engine's own silence during a run is bounded by `RunOptions::stall`):
/// 10 s, and 50 ms more per actor. Every actor builds its own ports, one after another on
/// two cores: the 256 transputers of the largest network take about 16 s as processes.
pub fn startup(plan: &Plan) -> Duration {
    Duration::from_secs(10) + Duration::from_millis(50) * plan.lps() as u32
}

/// How often a waiting actor looks again without a wake-up.
pub const IDLE: Duration = Duration::from_millis(20);

/// The engine's actor name, which transputers wake.
pub const ENGINE: &str = "engine";

/// How long a waiting actor keeps looking (yielding the CPU between looks) before it
/// sleeps on its wake-up event. A round of grants and reports takes a few microseconds
/// when both sides are awake, and a sleeping thread's wake-up tens of microseconds.
const SPIN: Duration = Duration::from_micros(300);

/// How long a transputer of a paced run looks for its next grant after answering one. The
/// rest of a cycle's rounds follow within microseconds, but the next cycle is a period
/// away, and the engine wakes every transputer shortly before it (`Network::wake`):
/// looking on for [`SPIN`] kept each transputer busy for half of every period, and under
/// `SCHED_FIFO` the kernel's realtime throttling (95 % of each second) then stopped them
/// all for the last 50-70 ms of a second (measured in process mode: 519 overruns in 20 s).
const SPIN_PACED: Duration = Duration::from_micros(50);

/// Waits for something that comes soon: looks again at once while it has been waiting
/// less than its spin, then sleeps on `ports`' wake-up event for up to [`IDLE`].
struct Patience {
    since: Instant,
    spin: Duration,
}

impl Patience {
    fn new() -> Self {
        Self::spinning(SPIN)
    }

    fn spinning(spin: Duration) -> Self {
        Patience {
            since: Instant::now(),
            spin,
        }
    }

    /// Look again soon; once woken from a sleep, keep looking for `SPIN`: what woke it is
    /// usually the first of a round's messages. A sleep that times out sleeps again, so
    /// that idle actors (hundreds of them in a large network, before the first grant or
    /// between rounds that pass them by) leave the cores to the busy ones.
    fn wait<S: Service>(&mut self, ports: &Ports<S>) -> Result<(), RunError> {
        if self.since.elapsed() < self.spin {
            std::thread::yield_now();
        } else if ports.wait(IDLE)? {
            *self = Self::new();
        }
        Ok(())
    }
}

/// Transputers on other threads or processes.
pub(crate) struct WireNetwork<'a, S: Service> {
    plan: std::sync::Arc<Plan>,
    ports: Ports<S>,
    grants: Vec<Outlet<S>>,
    reports: Vec<Input<S>>,
    /// Per node: a grant is out and its report not in.
    waiting: Vec<bool>,
    /// Called whenever the engine waits: ends the run if a transputer died or stopped.
    supervise: Box<dyn FnMut() -> Result<(), RunError> + 'a>,
    /// A granted transputer silent this long has stopped responding.
    stall: Duration,
}

impl<'a, S: Service> WireNetwork<'a, S> {
    pub fn new(
        isolation: &Isolation,
        plan: std::sync::Arc<Plan>,
        supervise: Box<dyn FnMut() -> Result<(), RunError> + 'a>,
        stall: Duration,
    ) -> Result<Self, RunError> {
        let ports = Ports::<S>::new(Fabric::Iceoryx(isolation), ENGINE)?;
        let nodes = plan.topology.topology.nodes.len();
        let mut grants = Vec::with_capacity(nodes);
        let mut reports = Vec::with_capacity(nodes);
        for id in 0..nodes {
            reports.push(ports.listen(&plan.report_service(id), Qos::Report)?);
            grants.push(ports.outlet(
                &plan.grant_service(id),
                &plan.actor_name(lp_of(id)),
                Qos::Grant,
            )?);
        }
        Ok(WireNetwork {
            waiting: vec![false; nodes],
            plan,
            ports,
            grants,
            reports,
            supervise,
            stall,
        })
    }

    /// Wait until every transputer has announced itself (all its ports connected) and our
    /// grants reach them.
    pub fn handshake(&mut self, ready_too: impl Fn() -> bool) -> Result<(), RunError> {
        let mut ready = vec![false; self.grants.len()];
        let limit = startup(&self.plan);
        let by = Instant::now() + limit;
        loop {
            for (id, input) in self.reports.iter().enumerate() {
                let plan = &self.plan;
                input.drain(|p| {
                    if let Message::Ready = Message::decode(p, plan, &input.name)?.message {
                        ready[id] = true;
                    }
                    Ok(())
                })?;
            }
            if ready.iter().all(|r| *r) && self.grants.iter().all(Outlet::connected) && ready_too()
            {
                return Ok(());
            }
            (self.supervise)()?;
            if Instant::now() > by {
                return Err(RunError::new(
                    ErrorKind::Stalled,
                    format!(
                        "transputers not ready after {limit:?}: {}",
                        self.not_yet(&ready)
                    ),
                ));
            }
            self.ports.wait(Duration::from_millis(5))?;
        }
    }

    /// The transputers whose flag in `done` is still false, by name.
    fn not_yet(&self, done: &[bool]) -> String {
        let names: Vec<&str> = (0..done.len())
            .filter(|&i| !done[i])
            .map(|i| self.plan.node_name(i))
            .collect();
        names.join(", ")
    }

    /// Take node `id`'s reports up to and including a Done; returns whether one came.
    fn drain(
        &mut self,
        id: NodeId,
        reports: &mut Vec<(Lp, Done)>,
        mut finals: Option<&mut Final>,
        records: &mut Records,
    ) -> Result<bool, RunError> {
        let input = &self.reports[id];
        let name = self.plan.node_name(id);
        while let Some(p) = input.receive()? {
            match Message::decode(&p, &self.plan, &input.name)?.message {
                Message::Done(d) => {
                    reports.push((lp_of(id), d));
                    return Ok(true);
                }
                record @ (Message::Receipt(_) | Message::Estimates(_)) => records.take(record)?,
                Message::Stat(s) => {
                    if let Some(f) = finals.as_deref_mut() {
                        f.stats.push(s);
                    }
                }
                Message::Blocked(b) => {
                    if let Some(f) = finals.as_deref_mut() {
                        f.blocked.push(b);
                    }
                }
                Message::Failed => {
                    // A neighbour fails when a stopped or dead transputer stops taking its
                    // messages: name that one rather than the neighbour.
                    (self.supervise)()?;
                    return Err(RunError::actor(format!(
                        "transputer '{name}' failed (its error is printed above)"
                    )));
                }
                Message::Ready => {}
                other => {
                    return Err(RunError::actor(format!(
                        "transputer '{name}' reported {other:?}"
                    )));
                }
            }
        }
        Ok(false)
    }
}

impl<S: Service> Network for WireNetwork<'_, S> {
    fn grant(&mut self, lp: Lp, horizon: Ns, _: u64, _: &mut Records) -> Result<(), RunError> {
        let id = lp - 1;
        self.grants[id].send(Message::Grant { horizon }.encode(0))?;
        self.waiting[id] = true;
        Ok(())
    }

    fn collect(
        &mut self,
        reports: &mut Vec<(Lp, Done)>,
        records: &mut Records,
    ) -> Result<(), RunError> {
        let since = Instant::now();
        let mut patience = Patience::new();
        loop {
            let mut any = false;
            for id in 0..self.waiting.len() {
                if self.waiting[id] && self.drain(id, reports, None, records)? {
                    self.waiting[id] = false;
                    any = true;
                }
            }
            if !self.waiting.iter().any(|w| *w) {
                return Ok(());
            }
            if !any {
                if crate::transport::termination_requested() {
                    return Err(RunError::interrupted());
                }
                (self.supervise)()?;
                if since.elapsed() > self.stall {
                    let silent: Vec<&str> = (0..self.waiting.len())
                        .filter(|&i| self.waiting[i])
                        .map(|i| self.plan.node_name(i))
                        .collect();
                    return Err(RunError::new(
                        ErrorKind::Stalled,
                        format!(
                            "transputer {} stopped responding: no report for {:.1} s after a grant (a stuck or stopped actor; raise --stall-timeout if the host is merely overloaded)",
                            silent.join(", "),
                            self.stall.as_secs_f64()
                        ),
                    ));
                }
                patience.wait(&self.ports)?;
            }
        }
    }

    fn wake(&mut self) -> Result<(), RunError> {
        self.grants.iter().try_for_each(Outlet::wake)
    }

    fn stop(&mut self, records: &mut Records) -> Result<Vec<(Lp, Final)>, RunError> {
        let nodes = self.grants.len();
        let mut finals: Vec<Final> = (0..nodes).map(|_| Final::default()).collect();
        let mut done = vec![false; nodes];
        for (id, g) in self.grants.iter().enumerate() {
            // One still busy with a grant answers that first, then the stop.
            if g.send(Message::Stop.encode(0)).is_err() {
                done[id] = true;
            }
        }
        let by = Instant::now() + Duration::from_secs(3);
        let mut scratch = Vec::new();
        while done.iter().any(|d| !*d) {
            for id in 0..nodes {
                if done[id] {
                    continue;
                }
                let was_waiting = self.waiting[id];
                if self.drain(id, &mut scratch, Some(&mut finals[id]), records)? {
                    if was_waiting {
                        // That Done answered the last grant; the stop's comes next.
                        self.waiting[id] = false;
                    } else {
                        done[id] = true;
                    }
                }
            }
            if Instant::now() > by {
                return Err(RunError::new(
                    ErrorKind::Stalled,
                    format!("transputers did not stop: {}", self.not_yet(&done)),
                ));
            }
            self.ports.wait(Duration::from_millis(2))?;
        }
        Ok(finals
            .into_iter()
            .enumerate()
            .map(|(id, f)| (lp_of(id), f))
            .collect())
    }
}

/// One transputer's life on its own thread or process: announce itself, then handle each
/// grant until the stop, reporting after each.
pub fn serve<S: Service>(
    mut node: Transputer<S>,
    plan: &Plan,
    id: NodeId,
    paced: bool,
) -> Result<(), RunError> {
    let after_grant = if paced { SPIN_PACED } else { SPIN };
    let grants = node.ports().listen(&plan.grant_service(id), Qos::Grant)?;
    let report = node
        .ports()
        .outlet(&plan.report_service(id), ENGINE, Qos::Report)?;
    let limit = startup(plan);
    let connect_by = Instant::now() + limit;
    // Look at once, then less and less often: hundreds of actors polling every millisecond
    // would keep the cores from the ones still building their ports.
    let mut look = Duration::from_millis(1);
    while !(node.connected() && report.connected()) {
        if Instant::now() > connect_by {
            return Err(RunError::new(
                ErrorKind::Stalled,
                format!("{}: its neighbours never connected", plan.node_name(id)),
            ));
        }
        std::thread::sleep(look);
        look = (look * 2).min(IDLE);
    }
    report.send(Message::Ready.encode(0))?;
    let mut idle_since = Instant::now();
    let mut patience = Patience::new();
    loop {
        let mut stop = false;
        let mut failure = None;
        let granted = grants.drain(|p| {
            match Message::decode(p, plan, &grants.name)?.message {
                Message::Grant { horizon } if !stop && failure.is_none() => {
                    // Across threads a transputer always reads its inputs: what the engine
                    // knows of its mail is only what the last round reported.
                    match node.advance(horizon, u64::MAX) {
                        Ok(done) => {
                            for record in node.take_up() {
                                report.send(record.encode(0))?;
                            }
                            report.send(Message::Done(done).encode(0))?;
                        }
                        Err(e) => {
                            let _ = report.send(Message::Failed.encode(0));
                            failure = Some(e);
                        }
                    }
                }
                Message::Stop => stop = true,
                other => {
                    return Err(RunError::actor(format!(
                        "{}: unexpected {other:?} from the engine",
                        plan.node_name(id)
                    )));
                }
            }
            Ok(())
        })?;
        if let Some(e) = failure {
            return Err(e);
        }
        if stop {
            for s in node.stats() {
                report.send(Message::Stat(s).encode(0))?;
            }
            for b in node.blocked() {
                report.send(Message::Blocked(b).encode(0))?;
            }
            let end = Done {
                next: xpdcs_topology::NEVER,
                last: 0,
                sent: [(0, 0); crate::plan::MAX_HOPS],
                sent_len: 0,
                mailed: 0,
            };
            return report.send(Message::Done(end).encode(0));
        }
        if granted > 0 {
            idle_since = Instant::now();
            patience = Patience::spinning(after_grant);
            continue;
        } else if idle_since.elapsed() > limit {
            return Err(RunError::new(
                ErrorKind::Stalled,
                format!(
                    "{}: no grant from the engine for {limit:?}",
                    plan.node_name(id)
                ),
            ));
        }
        patience.wait(node.ports())?;
    }
}
