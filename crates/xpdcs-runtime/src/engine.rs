//! The one event loop of every run: which logical process may advance, how far, and when
//! the run is over.
//!
//! Every message between logical processes has a strictly positive lookahead (a link
//! transfer, an acknowledge, an actuator's sampling or drive time: [`Plan::lookahead`]), so:
//!
//! - **Sequential** (inline): always advance the LP with the earliest event (ties: lowest
//!   LP), by exactly that instant. This is one global event queue ordered by (time, LP,
//!   sequence): the reference.
//! - **Conservative** (thread, process): every LP may advance to its horizon, the earliest
//!   time any other LP could still affect it, min over j of (next_j + lookahead[j][i]); all
//!   that may, do, in parallel, and report their next event and what they sent.
//!
//! Either way each LP handles its own events in the same order, so the runs are identical
//! to the bit. Deadlock: every transputer's process blocked on a channel, no timer left.

use std::time::{Duration, Instant};

use iceoryx2::prelude::Service;
use xpdcs_log::Logger;
use xpdcs_topology::{NEVER, Ns};

use crate::error::{ErrorKind, RunError};
use crate::options::Pacing;
use crate::packet::{Blocked, Done, Final, Message};
use crate::plan::{Lp, MAX_VALUES, PLANT, Plan};
use crate::plant::PlantLp;
use crate::summary::{Deadlock, Wait};

/// Which logical processes advance in a round.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Schedule {
    Sequential,
    Conservative,
}

/// Where the transputers' log records go.
pub(crate) struct Records<'a> {
    logger: Option<&'a Logger>,
    /// ANLCT's estimates being assembled from their parts.
    estimates: Vec<f64>,
}

impl Records<'_> {
    /// Take a transputer's log record (`Message::Receipt` or `Message::Estimates`).
    pub fn take(&mut self, record: Message) -> Result<(), RunError> {
        let Some(log) = self.logger else {
            return Ok(());
        };
        match record {
            Message::Receipt(r) => log.message(&r).map_err(RunError::log),
            Message::Estimates(e) => {
                let from = e.part * MAX_VALUES;
                let end = from + e.len;
                if end > self.estimates.len() {
                    return Err(RunError::actor("estimates longer than the law's"));
                }
                self.estimates[from..end].copy_from_slice(e.values());
                if end == self.estimates.len() {
                    log.estimates(e.at, e.tick, &self.estimates)
                        .map_err(RunError::log)?;
                }
                Ok(())
            }
            other => Err(RunError::actor(format!("{other:?} is not a log record"))),
        }
    }
}

/// The transputers of a run, wherever they run.
pub(crate) trait Network {
    /// Let transputer `lp` handle its events before `horizon` (now, or once collected);
    /// `mail`: the LPs that may have sent it something since its last grant, as
    /// [`crate::packet::mail_bit`]s.
    fn grant(
        &mut self,
        lp: Lp,
        horizon: Ns,
        mail: u64,
        records: &mut Records,
    ) -> Result<(), RunError>;
    /// The reports of every grant since the last call, in any order.
    fn collect(
        &mut self,
        reports: &mut Vec<(Lp, Done)>,
        records: &mut Records,
    ) -> Result<(), RunError>;
    /// Stop every transputer; what each knows, by LP.
    fn stop(&mut self, records: &mut Records) -> Result<Vec<(Lp, Final)>, RunError>;
    /// Realtime pacing, just before a release: wake every transputer so that it is looking
    /// for its grant when the grant comes (virtual time is untouched: no message is sent).
    fn wake(&mut self) -> Result<(), RunError> {
        Ok(())
    }
}

/// How the loop ended.
#[derive(Debug)]
pub(crate) struct Ending {
    pub deadlock: Option<Deadlock>,
    pub finals: Vec<(Lp, Final)>,
}

/// How long before a deadline realtime pacing stops sleeping and spins.
const SPIN_TO_DEADLINE: Duration = Duration::from_micros(200);

/// Realtime pacing: sampling instants released at their deadlines in wall time.
struct Pace {
    start: Instant,
    /// The next tick to release; nothing at or after it may happen yet.
    next: u64,
}

impl Pace {
    fn cap(&self, plan: &Plan) -> Ns {
        plan.clock.tick_ns(self.next)
    }

    /// Everything before the next tick is done: wait for its deadline and release it.
    fn release<S: Service>(
        &mut self,
        plan: &Plan,
        plant: &mut PlantLp<S>,
        net: &mut dyn Network,
    ) -> Result<(), RunError> {
        let deadline = self.start + Duration::from_nanos(plan.clock.tick_ns(self.next));
        let overran = self.next > 0 && Instant::now() > deadline;
        // Sleep to the last stretch and spin through it: a sleeping thread wakes tens of
        // microseconds late on a busy host and up to milliseconds late on an idle one.
        let now = Instant::now();
        if deadline > now + SPIN_TO_DEADLINE {
            std::thread::sleep(deadline - now - SPIN_TO_DEADLINE);
            net.wake()?;
        }
        while Instant::now() < deadline {
            std::hint::spin_loop();
        }
        let late = Instant::now()
            .saturating_duration_since(deadline)
            .as_nanos() as i64;
        plant.release(late, overran);
        self.next += 1;
        Ok(())
    }
}

/// Run the network from the first sample to the end of the run, or to a deadlock.
pub(crate) fn run<S: Service>(
    plan: &Plan,
    plant: &mut PlantLp<S>,
    net: &mut dyn Network,
    schedule: Schedule,
    pacing: Pacing,
    logger: Option<&Logger>,
) -> Result<Ending, RunError> {
    let lps = plan.lps();
    let mut engine = Engine {
        plan,
        plant,
        net,
        schedule,
        logger,
        records: Records {
            logger,
            estimates: vec![0.0; plan.workload.estimate_values],
        },
        frontier: Frontier::new(lps),
        pace: (pacing == Pacing::Realtime).then(|| Pace {
            start: Instant::now(),
            next: 0,
        }),
        settle: Settle { next_ns: 0 },
        grants: Vec::with_capacity(lps),
        reports: Vec::with_capacity(lps),
        rounds: 0,
    };
    let ended = loop {
        match engine.round() {
            Ok(Flow::Go) => {}
            Ok(Flow::End(deadlock_at)) => break Ok(deadlock_at),
            Err(e) => break Err(e),
        }
    };
    let Engine {
        plant,
        net,
        mut records,
        ..
    } = engine;
    let deadlock_at = match ended {
        Ok(d) => d,
        Err(e) => {
            // Stop the transputers whatever happened; the first failure is the report.
            let _ = net.stop(&mut records);
            return Err(e);
        }
    };
    plant.finish(logger)?;
    let finals = net.stop(&mut records)?;
    let deadlock = deadlock_at.map(|at| deadlock(plan, at, &finals));
    Ok(Ending { deadlock, finals })
}

/// What a round tells the loop.
enum Flow {
    /// Go on.
    Go,
    /// The run is over: at its end (None), or deadlocked after the instant given.
    End(Option<Ns>),
}

/// The event loop's state between rounds.
struct Engine<'a, S: Service> {
    plan: &'a Plan,
    plant: &'a mut PlantLp<S>,
    net: &'a mut dyn Network,
    schedule: Schedule,
    logger: Option<&'a Logger>,
    records: Records<'a>,
    frontier: Frontier,
    pace: Option<Pace>,
    settle: Settle,
    grants: Vec<(Lp, Ns)>,
    reports: Vec<(Lp, Done)>,
    rounds: u64,
}

impl<S: Service> Engine<'_, S> {
    /// One round of the emulation, its stages in order: who may advance how far; they
    /// advance (the transputers on their threads, the plant here) and report; their next
    /// events and the mail in flight; how far the log may be written; whether all is quiet.
    fn round(&mut self) -> Result<Flow, RunError> {
        self.rounds += 1;
        if self.rounds.is_multiple_of(64) && crate::transport::termination_requested() {
            return Err(interrupted(self.plan, self.plant.ticks()));
        }
        let limit = self.limit();
        self.frontier
            .grants(self.plan, self.schedule, limit, &mut self.grants);
        if self.grants.is_empty() {
            return self.nothing_to_advance();
        }
        self.advance()?;
        self.frontier.absorb(&self.reports);
        if let Some(log) = self.logger {
            self.settle.advance(self.plan, &self.frontier.next, log)?;
        }
        Ok(match self.frontier.quiet() {
            Some(last) => Flow::End(Some(last)),
            None => Flow::Go,
        })
    }

    /// The granted LPs advance to their horizons, the transputers where the isolation mode
    /// runs them and the plant on this thread meanwhile; their reports.
    fn advance(&mut self) -> Result<(), RunError> {
        let mut plant_horizon = None;
        for &(lp, horizon) in &self.grants {
            let mailed = std::mem::take(&mut self.frontier.mail[lp]);
            if lp == PLANT {
                plant_horizon = Some((horizon, mailed));
            } else {
                self.net.grant(lp, horizon, mailed, &mut self.records)?;
            }
        }
        self.reports.clear();
        if let Some((horizon, mailed)) = plant_horizon {
            let done = self.plant.advance(horizon, self.logger, mailed)?;
            self.reports.push((PLANT, done));
        }
        self.net.collect(&mut self.reports, &mut self.records)
    }

    /// Nothing may happen at or after this instant yet: the run's end, or with realtime
    /// pacing the next sampling instant still to be released.
    fn limit(&self) -> Ns {
        let release = self.pace.as_ref().map_or(NEVER, |p| p.cap(self.plan));
        self.plan.end_ns.min(release)
    }

    /// No LP may advance: the run is over, the next sample is due in wall time, or the
    /// engine is stuck.
    fn nothing_to_advance(&mut self) -> Result<Flow, RunError> {
        if self.frontier.earliest() >= self.plan.end_ns {
            return Ok(Flow::End(None));
        }
        match &mut self.pace {
            Some(p) => {
                p.release(self.plan, self.plant, self.net)?;
                Ok(Flow::Go)
            }
            None => Err(RunError::new(
                ErrorKind::Stalled,
                "the engine found nothing to advance (a lookahead of zero?)",
            )),
        }
    }
}

/// What the engine knows of every LP between rounds.
struct Frontier {
    /// Its next event, or NEVER.
    next: Vec<Ns>,
    /// Its last activity.
    last: Vec<Ns>,
    /// Who may have sent it something since its last grant ([`crate::packet::mail_bit`]s):
    /// its inputs from anyone else are empty.
    mail: Vec<u64>,
}

impl Frontier {
    fn new(lps: usize) -> Self {
        Frontier {
            next: vec![0; lps],
            last: vec![0; lps],
            mail: vec![u64::MAX; lps],
        }
    }

    /// Who may advance, and to which horizon (exclusive), before `limit`.
    fn grants(&self, plan: &Plan, schedule: Schedule, limit: Ns, out: &mut Vec<(Lp, Ns)>) {
        out.clear();
        let next = &self.next;
        let lps = next.len();
        match schedule {
            Schedule::Sequential => {
                let lp = (0..lps).min_by_key(|&i| (next[i], i)).expect("a plant");
                if next[lp] < limit {
                    out.push((lp, next[lp] + 1));
                }
            }
            Schedule::Conservative => {
                for i in 0..lps {
                    let horizon = (0..lps)
                        .map(|j| next[j].saturating_add(plan.lookahead[j][i]))
                        .min()
                        .unwrap_or(NEVER)
                        .min(limit);
                    if next[i] < horizon {
                        out.push((i, horizon));
                    }
                }
            }
        }
    }

    /// Each LP's own report first, then what the others sent it: a message in flight is
    /// an event of its receiver.
    fn absorb(&mut self, reports: &[(Lp, Done)]) {
        for (lp, done) in reports {
            self.next[*lp] = done.next;
            self.last[*lp] = done.last;
        }
        for (from, done) in reports {
            for &(to, at) in done.sent() {
                self.next[to] = self.next[to].min(at);
            }
            let bits = done.mailed;
            for (lp, m) in self.mail.iter_mut().enumerate() {
                if bits & crate::packet::mail_bit(lp) != 0 {
                    *m |= crate::packet::mail_bit(*from);
                }
            }
        }
    }

    /// The earliest pending event of any LP.
    fn earliest(&self) -> Ns {
        self.next.iter().copied().min().unwrap_or(NEVER)
    }

    /// Every transputer idle for good (every process blocked, no timer): the instant of
    /// the last activity.
    fn quiet(&self) -> Option<Ns> {
        let lps = self.next.len();
        (1..lps)
            .all(|lp| self.next[lp] == NEVER)
            .then(|| (1..lps).map(|lp| self.last[lp]).max().unwrap_or(0))
    }
}

/// Tells the logger how far every delivery has come, once a period: it holds each sample
/// until the deliveries of the period the sample ends are in (their latencies are the
/// sample's), so that a log is the same whatever the order in which transputers report.
struct Settle {
    /// The next sampling instant to announce.
    next_ns: Ns,
}

impl Settle {
    fn advance(&mut self, plan: &Plan, next: &[Ns], log: &Logger) -> Result<(), RunError> {
        // Nothing can happen before the earliest pending event.
        let settled = next.iter().copied().min().unwrap_or(NEVER);
        if settled < self.next_ns {
            return Ok(());
        }
        log.settled(settled).map_err(RunError::log)?;
        self.next_ns = if settled >= plan.end_ns {
            NEVER
        } else {
            plan.clock.tick_ns(plan.clock.tick_of(settled) + 1)
        };
        Ok(())
    }
}

fn interrupted(plan: &Plan, ticks: u64) -> RunError {
    RunError::new(
        ErrorKind::Interrupted,
        format!(
            "interrupted by a signal during cycle {ticks} of {}; the run stopped{}",
            plan.cycles,
            if plan.logging {
                " and its log was finished"
            } else {
                ""
            }
        ),
    )
}

/// The wait-for cycle of a deadlock, from what every blocked process waits for.
fn deadlock(plan: &Plan, at: Ns, finals: &[(Lp, Final)]) -> Deadlock {
    let blocked: Vec<&Blocked> = finals.iter().flat_map(|(_, f)| &f.blocked).collect();
    let edge = |b: &Blocked| Wait {
        node: plan.node_name(b.node).to_string(),
        process: b.process.label(plan),
        waits_for: format!(
            "{}.{}",
            plan.node_name(b.waits_for_node),
            b.waits_for.label(plan)
        ),
        channel: match (b.channel, b.dir) {
            (_, Some(d)) => format!("link {} (behind another message)", plan.dir_label(d)),
            (Some(c), None) => plan.channels[c].channel.label(),
            (None, None) => "-".into(),
        },
    };
    if let Some(cycle) = wait_for_cycle(&blocked) {
        return Deadlock {
            time_s: at as f64 * 1e-9,
            cycle: plan.clock.tick_of(at),
            waits: cycle.iter().map(|&e| edge(blocked[e])).collect(),
        };
    }
    // No cycle among the waits (it should not happen): report every blocked process.
    Deadlock {
        time_s: at as f64 * 1e-9,
        cycle: plan.clock.tick_of(at),
        waits: blocked.iter().map(|b| edge(b)).collect(),
    }
}

/// A cycle in the graph whose vertices are (node, process) and whose edges are the blocked
/// processes' waits, as the indices of its edges in order; depth first.
fn wait_for_cycle(blocked: &[&Blocked]) -> Option<Vec<usize>> {
    type Vertex = (usize, crate::plan::Process);
    let out_edges =
        |v: Vertex| (0..blocked.len()).filter(move |&e| (blocked[e].node, blocked[e].process) == v);
    let target = |e: usize| (blocked[e].waits_for_node, blocked[e].waits_for);
    let mut done: Vec<Vertex> = Vec::new();
    for start in 0..blocked.len() {
        let root = (blocked[start].node, blocked[start].process);
        if done.contains(&root) {
            continue;
        }
        // The path: (vertex, its edges still to try), and the edge taken into each.
        let mut stack: Vec<(Vertex, Vec<usize>)> = vec![(root, out_edges(root).collect())];
        let mut taken: Vec<usize> = Vec::new();
        while let Some((_, edges)) = stack.last_mut() {
            let Some(e) = edges.pop() else {
                let (v, _) = stack.pop().expect("not empty");
                done.push(v);
                taken.pop();
                continue;
            };
            let to = target(e);
            if let Some(i) = stack.iter().position(|(v, _)| *v == to) {
                taken.push(e);
                return Some(taken[i..].to_vec());
            }
            if !done.contains(&to) {
                taken.push(e);
                stack.push((to, out_edges(to).collect()));
            }
        }
    }
    None
}
