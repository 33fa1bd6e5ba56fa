//! The actors' transport: iceoryx2 between threads and processes (one node per actor, a
//! publish-subscribe service per link direction and per physical wire, and an event
//! service per actor for wake-ups), and plain queues between actors that share one thread
//! (inline isolation), behind the same ports.
//!
//! Data between actors never wakes anyone: an actor acts only when the engine grants it
//! time, so only the engine's grants and the actors' reports notify.

use std::cell::{Cell, RefCell};
use std::collections::{HashMap, VecDeque};
use std::rc::Rc;
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::error::RunError;
use crate::packet::{Message, Packet, Received, mail_bit};
use crate::plan::{Lp, Plan};

/// Where a run's iceoryx2 resources live: a short prefix and a root directory of its own,
/// so concurrent runs (and tests) never see each other.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Isolation {
    pub prefix: String,
    pub root: std::path::PathBuf,
    /// Whether receivers sleep on events (thread and process modes): inline stepping calls
    /// every actor in turn, so it skips the notifications.
    pub wake: bool,
    /// The engine paces cycles in wall time (realtime pacing): between cycles a transputer
    /// goes to sleep soon after its last grant instead of looking on (`wire::Patience`).
    pub paced: bool,
    /// The run's actors (the plan's logical processes, [`crate::Plan::lps`]): every one may
    /// notify the engine's wake-up event, which is sized for them.
    pub actors: usize,
}

impl Isolation {
    /// Where runs make their iceoryx2 root directories: one directory per user, so that a
    /// run as one user does not fail on a directory another user's run created.
    pub fn runs_dir() -> std::path::PathBuf {
        use std::os::unix::fs::MetadataExt;
        // /proc/self belongs to the process's effective user.
        let name = match std::fs::metadata("/proc/self") {
            Ok(m) => format!("xpdcs-iox-{}", m.uid()),
            Err(_) => "xpdcs-iox".to_string(),
        };
        std::env::temp_dir().join(name)
    }

    /// A fresh prefix and root for this process and a run of `actors` actors.
    pub fn unique(actors: usize) -> Self {
        use std::sync::atomic::{AtomicU32, Ordering};
        static RUNS: AtomicU32 = AtomicU32::new(0);
        let run = RUNS.fetch_add(1, Ordering::Relaxed);
        let nanos = crate::packet::wall_ns() % 1_000_000;
        let prefix = format!("x{}_{run}_{nanos}_", std::process::id());
        let root = Self::runs_dir().join(&prefix);
        Isolation {
            prefix,
            root,
            wake: true,
            paced: false,
            actors,
        }
    }

    pub fn config(&self) -> Result<Config, RunError> {
        let mut cfg = Config::default();
        cfg.global.prefix =
            FileName::new(self.prefix.as_bytes()).map_err(|e| RunError::transport("prefix", e))?;
        std::fs::create_dir_all(&self.root).map_err(|e| {
            RunError::new(
                crate::error::ErrorKind::Transport,
                format!("cannot create {}: {e}", self.root.display()),
            )
        })?;
        let mut root = self.root.to_string_lossy().into_owned();
        root.push('/');
        let path = Path::new(root.as_bytes()).map_err(|e| RunError::transport("root path", e))?;
        cfg.global.set_root_path(&path);
        // iceoryx2 looks for dead nodes among all of the prefix's nodes whenever one is
        // created or dropped: O(n^2) reads for a network of n actors, seconds at 256. The
        // prefix is this run's alone, and what dead runs leave is removed by `remove` and
        // `lifeline::remove_leftovers`, so the scans would find nothing.
        cfg.global.node.cleanup_dead_nodes_on_creation = false;
        cfg.global.node.cleanup_dead_nodes_on_destruction = false;
        Ok(cfg)
    }

    /// Remove the run's directory and any shared memory left under its prefix (a killed
    /// process leaves both behind; the prefix is this run's alone).
    pub fn remove(&self) {
        let _ = std::fs::remove_dir_all(&self.root);
        if let Ok(entries) = std::fs::read_dir("/dev/shm") {
            for entry in entries.flatten() {
                if entry
                    .file_name()
                    .to_string_lossy()
                    .starts_with(&self.prefix)
                {
                    let _ = std::fs::remove_file(entry.path());
                }
            }
        }
    }
}

type PubSub<S> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, Packet, ()>;

/// What an actor's ports are built on.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Fabric<'a> {
    /// iceoryx2 services under the run's isolation: thread and process actors.
    Iceoryx(&'a Isolation),
    /// Queues of one thread, for actors the engine calls in turn (inline isolation): a
    /// message is a copy into a queue, with the same order, depth and overflow rule as its
    /// iceoryx2 service.
    InProcess(&'a Isolation, &'a LocalBus),
}

/// The queues of the actors of one thread, by service name.
#[derive(Debug, Default, Clone)]
pub(crate) struct LocalBus(Rc<RefCell<HashMap<String, Rc<LocalQueue>>>>);

impl LocalBus {
    /// The queue of `service`, made on first use with `qos`'s depth and overflow rule.
    fn queue(&self, service: &str, qos: Qos) -> Rc<LocalQueue> {
        self.0
            .borrow_mut()
            .entry(service.to_string())
            .or_insert_with(|| {
                Rc::new(LocalQueue {
                    packets: RefCell::new(VecDeque::with_capacity(depth(qos))),
                    depth: depth(qos),
                    overwrites: qos == Qos::Sense,
                    listened: Cell::new(false),
                })
            })
            .clone()
    }
}

/// One service's queue between two actors of one thread.
#[derive(Debug)]
struct LocalQueue {
    packets: RefCell<VecDeque<Packet>>,
    /// The iceoryx2 service's subscriber buffer.
    depth: usize,
    /// A full queue drops its oldest (a sense wire) instead of refusing.
    overwrites: bool,
    /// The receiver has subscribed.
    listened: Cell<bool>,
}

/// An outlet's sending end.
#[derive(Debug)]
enum Sender<S: Service> {
    Iceoryx {
        service: PubSub<S>,
        publisher: Publisher<S, Packet, ()>,
        notifier: Option<Notifier<S>>,
    },
    InProcess(Rc<LocalQueue>),
}

/// An input's receiving end.
#[derive(Debug)]
enum Receiver<S: Service> {
    Iceoryx(Subscriber<S, Packet, ()>),
    InProcess(Rc<LocalQueue>),
}

impl<S: Service> Receiver<S> {
    fn next(&self) -> Result<Option<Packet>, RunError> {
        match self {
            Receiver::Iceoryx(subscriber) => Ok(subscriber
                .receive()
                .map_err(|e| RunError::transport("receive", e))?
                .map(|sample| *sample)),
            Receiver::InProcess(queue) => Ok(queue.packets.borrow_mut().pop_front()),
        }
    }
}

/// What a service is for; both ends open it with the same settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Qos {
    /// Between transputers, and a drive wire: a full queue is an error, never a silent drop.
    Data,
    /// The plant's samples to an actuator: only the newest matter, the oldest are dropped.
    Sense,
    /// A transputer's reports to the engine: the sender waits for room (the engine drains
    /// all the time), and the engine is woken.
    Report,
    /// The engine's grants to a transputer, which is woken.
    Grant,
}

/// An outgoing connection: a publisher, and the receiver's wake-up notifier where the
/// service wakes its receiver.
#[derive(Debug)]
pub struct Outlet<S: Service> {
    sender: Sender<S>,
    name: String,
}

impl<S: Service> Outlet<S> {
    /// Send (and wake the receiver if the service does). A full queue is an error, never a
    /// silent drop, except on a sense wire, whose oldest samples are stale anyway.
    pub fn send(&self, packet: Packet) -> Result<(), RunError> {
        let delivered = match &self.sender {
            Sender::Iceoryx { publisher, .. } => publisher
                .send_copy(packet)
                .map_err(|e| RunError::transport("send", e))?,
            Sender::InProcess(queue) => {
                let mut packets = queue.packets.borrow_mut();
                if queue.overwrites && packets.len() == queue.depth {
                    packets.pop_front();
                }
                let room = queue.listened.get() && packets.len() < queue.depth;
                if room {
                    packets.push_back(packet);
                }
                usize::from(room)
            }
        };
        if delivered == 0 {
            return Err(RunError::new(
                crate::error::ErrorKind::Transport,
                format!(
                    "a message on '{}' was not delivered (receiver gone or its queue full)",
                    self.name
                ),
            ));
        }
        self.wake()
    }

    /// Wake the receiver without sending anything (a no-op where the service does not
    /// wake its receiver).
    pub fn wake(&self) -> Result<(), RunError> {
        match &self.sender {
            Sender::Iceoryx {
                notifier: Some(n), ..
            } => n
                .notify()
                .map(|_| ())
                .map_err(|e| RunError::transport("notify", e)),
            _ => Ok(()),
        }
    }

    /// Whether the receiving subscriber exists yet (the handshake before the run).
    pub fn connected(&self) -> bool {
        match &self.sender {
            Sender::Iceoryx { service, .. } => service.dynamic_config().number_of_subscribers() > 0,
            Sender::InProcess(queue) => queue.listened.get(),
        }
    }
}

/// One input: a subscriber and the service's name (for errors).
#[derive(Debug)]
pub struct Input<S: Service> {
    receiver: Receiver<S>,
    pub name: String,
}

impl<S: Service> Input<S> {
    /// The next waiting packet, if any.
    pub fn receive(&self) -> Result<Option<Packet>, RunError> {
        self.receiver.next()
    }

    /// Hand every waiting packet to `handle`; returns how many there were.
    pub fn drain(
        &self,
        mut handle: impl FnMut(&Packet) -> Result<(), RunError>,
    ) -> Result<usize, RunError> {
        let mut count = 0;
        while let Some(packet) = self.receiver.next()? {
            handle(&packet)?;
            count += 1;
        }
        Ok(count)
    }
}

/// Decode every packet waiting on the inputs whose sender `mail` names ([`mail_bit`]),
/// input by input in order, and hand each to `take` with its input's index, its sender and
/// the input's name: how an LP takes in what was sent to it.
pub(crate) fn take_mail<'a, S: Service + 'a>(
    inputs: impl IntoIterator<Item = (Lp, &'a Input<S>)>,
    mail: u64,
    plan: &Plan,
    mut take: impl FnMut(usize, Lp, Received, &str) -> Result<(), RunError>,
) -> Result<(), RunError> {
    for (i, (from, input)) in inputs.into_iter().enumerate() {
        if mail & mail_bit(from) == 0 {
            continue;
        }
        input.drain(|p| take(i, from, Message::decode(p, plan, &input.name)?, &input.name))?;
    }
    Ok(())
}

/// The endpoint of one actor: its iceoryx2 node and its wake-up listener, or the queues of
/// its thread (an in-process actor has a node only to take over the signals).
#[derive(Debug)]
pub struct Ports<S: Service> {
    node: Option<Node<S>>,
    wake: bool,
    /// What the wake-up events are sized for ([`Isolation::actors`]).
    actors: usize,
    listener: Option<Listener<S>>,
    bus: Option<LocalBus>,
}

/// Queue depth of a service: far more than one grant puts on a link.
const BUFFER: usize = 64;

/// Queue depth of a report service: the end-of-run statistics come in one burst.
const REPORT_BUFFER: usize = 512;

/// The subscriber buffer of a service of `qos`.
fn depth(qos: Qos) -> usize {
    if qos == Qos::Report {
        REPORT_BUFFER
    } else {
        BUFFER
    }
}

impl<S: Service> Ports<S> {
    /// The ports of actor `name`: a node listening on its wake-up event, or its thread's
    /// queues.
    pub(crate) fn new(fabric: Fabric, name: &str) -> Result<Self, RunError> {
        match fabric {
            Fabric::Iceoryx(isolation) => {
                Self::iceoryx(isolation, name, SignalHandlingMode::Disabled)
            }
            Fabric::InProcess(isolation, bus) => Ok(Ports {
                node: None,
                wake: false,
                actors: isolation.actors,
                listener: None,
                bus: Some(bus.clone()),
            }),
        }
    }

    /// Ports whose node takes over SIGINT and SIGTERM (the plant's: the engine then ends
    /// the run cleanly and finishes the log; see [`termination_requested`]).
    pub(crate) fn with_signals(fabric: Fabric, name: &str) -> Result<Self, RunError> {
        let signals = SignalHandlingMode::HandleTerminationRequests;
        match fabric {
            Fabric::Iceoryx(isolation) => Self::iceoryx(isolation, name, signals),
            Fabric::InProcess(isolation, bus) => Ok(Ports {
                node: Some(node(isolation, name, signals)?),
                wake: false,
                actors: isolation.actors,
                listener: None,
                bus: Some(bus.clone()),
            }),
        }
    }

    fn iceoryx(
        isolation: &Isolation,
        name: &str,
        signals: SignalHandlingMode,
    ) -> Result<Self, RunError> {
        let node = node(isolation, name, signals)?;
        let listener = event_service(&node, &wake_name(name), isolation.actors)?
            .listener_builder()
            .create()
            .map_err(|e| RunError::transport("listener", e))?;
        Ok(Ports {
            node: Some(node),
            wake: isolation.wake,
            actors: isolation.actors,
            listener: Some(listener),
            bus: None,
        })
    }

    /// The iceoryx2 node of ports that are not in-process.
    fn iceoryx_node(&self) -> &Node<S> {
        self.node.as_ref().expect("ports without a bus have a node")
    }
}

/// An iceoryx2 node for actor `name`, taking over the signals or not.
fn node<S: Service>(
    isolation: &Isolation,
    name: &str,
    signals: SignalHandlingMode,
) -> Result<Node<S>, RunError> {
    let config = isolation.config()?;
    NodeBuilder::new()
        .config(&config)
        .signal_handling_mode(signals)
        .create::<S>()
        .map_err(|e| RunError::transport(&format!("node {name}"), e))
}

impl<S: Service> Ports<S> {
    /// Subscribe to `service`.
    pub fn listen(&self, service: &str, qos: Qos) -> Result<Input<S>, RunError> {
        let receiver = match &self.bus {
            Some(bus) => {
                let queue = bus.queue(service, qos);
                queue.listened.set(true);
                Receiver::InProcess(queue)
            }
            None => Receiver::Iceoryx(
                pubsub_service(self.iceoryx_node(), service, qos)?
                    .subscriber_builder()
                    .create()
                    .map_err(|e| RunError::transport(&format!("subscriber {service}"), e))?,
            ),
        };
        Ok(Input {
            receiver,
            name: service.to_string(),
        })
    }

    /// Publish on `service`, whose receiver is actor `receiver`.
    pub fn outlet(&self, service: &str, receiver: &str, qos: Qos) -> Result<Outlet<S>, RunError> {
        if let Some(bus) = &self.bus {
            return Ok(Outlet {
                sender: Sender::InProcess(bus.queue(service, qos)),
                name: service.to_string(),
            });
        }
        let node = self.iceoryx_node();
        let factory = pubsub_service(node, service, qos)?;
        let strategy = match qos {
            Qos::Report => BackpressureStrategy::RetryUntilDelivered,
            _ => BackpressureStrategy::DiscardData,
        };
        let publisher = factory
            .publisher_builder()
            .backpressure_strategy(strategy)
            .create()
            .map_err(|e| RunError::transport(&format!("publisher {service}"), e))?;
        let wakes = self.wake && matches!(qos, Qos::Report | Qos::Grant);
        let notifier = if wakes {
            Some(
                event_service(node, &wake_name(receiver), self.actors)?
                    .notifier_builder()
                    .create()
                    .map_err(|e| RunError::transport("notifier", e))?,
            )
        } else {
            None
        };
        Ok(Outlet {
            sender: Sender::Iceoryx {
                service: factory,
                publisher,
                notifier,
            },
            name: service.to_string(),
        })
    }

    /// Sleep until a wake-up arrives, `timeout` passes or a signal interrupts the sleep
    /// (callers look at [`termination_requested`] after every wait); says whether a wake-up
    /// came. In-process actors are called, never woken: they do not wait.
    pub fn wait(&self, timeout: Duration) -> Result<bool, RunError> {
        let Some(listener) = &self.listener else {
            return Ok(false);
        };
        let mut woken = false;
        match listener.timed_wait(|_| woken = true, timeout) {
            Ok(_) | Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => Ok(woken),
            Err(e) => Err(RunError::transport("wait", e)),
        }
    }
}

/// Once SIGINT, SIGTERM or SIGHUP arrived, every later call says so: iceoryx2's handler
/// reports a signal to one reader only, and a sweep's runs and its runner all need to know.
static TERMINATION: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// SIGINT, SIGTERM and SIGHUP (the terminal or ssh session closed) latch [`TERMINATION`] in
/// the handler itself (one atomic store), so that no other reader of iceoryx2's last signal
/// can take one away before a run looks.
fn on_termination(_: iceoryx2_bb_posix::signal::FetchableSignal) {
    TERMINATION.store(true, std::sync::atomic::Ordering::Relaxed);
}

/// Whether SIGINT, SIGTERM or SIGHUP arrived since [`catch_termination`] or a node took
/// them over.
pub fn termination_requested() -> bool {
    use std::sync::atomic::Ordering;
    if TERMINATION.load(Ordering::Relaxed) {
        return true;
    }
    let arrived = iceoryx2_bb_posix::signal::SignalHandler::termination_requested();
    if arrived {
        TERMINATION.store(true, Ordering::Relaxed);
    }
    arrived
}

/// Take over SIGINT, SIGTERM and SIGHUP now, before a run or sweep creates anything: from
/// here on they set [`termination_requested`] instead of killing the process, so its log is
/// finished and its shared memory removed.
pub fn catch_termination() {
    use iceoryx2_bb_posix::signal::{FetchableSignal, SignalHandler};
    static HANDLERS: std::sync::Once = std::sync::Once::new();
    let _ = termination_requested();
    HANDLERS.call_once(|| {
        let signals = vec![
            FetchableSignal::Interrupt,
            FetchableSignal::Terminate,
            FetchableSignal::Hangup,
        ];
        // The guard would restore the defaults on drop: they stay caught for the process.
        let registered = termination_held(|| {
            SignalHandler::register_multiple_signals(&signals, &on_termination)
        });
        if let Ok(guard) = registered {
            std::mem::forget(guard);
        }
    });
}

/// Run `f` with SIGINT, SIGTERM and SIGHUP held back on this thread, delivered once it
/// returns. iceoryx2 installs its handlers while holding a mutex that its handler takes
/// too, so one of these signals arriving in between deadlocked the process (caught by
/// `a_signal_at_any_moment_leaves_a_finished_log`: a run hung at SIGTERM in
/// `catch_termination`). A process-directed signal goes to a thread that does not hold it
/// back: in a multi-threaded process another thread may take it, and its handler then only
/// waits for the registration to end.
#[allow(unsafe_code)] // the one POSIX call std has no safe form of
fn termination_held<T>(f: impl FnOnce() -> T) -> T {
    // SAFETY: sigset_t is plain data that sigemptyset initialises; pthread_sigmask only
    // reads `held` and writes `before`, both live for the calls.
    let before = unsafe {
        let mut held: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut held);
        for signal in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            libc::sigaddset(&mut held, signal);
        }
        let mut before: libc::sigset_t = std::mem::zeroed();
        libc::pthread_sigmask(libc::SIG_BLOCK, &held, &mut before);
        before
    };
    let result = f();
    // SAFETY: restores the mask read above; a held signal is delivered now, with the
    // registration's mutex free.
    unsafe {
        libc::pthread_sigmask(libc::SIG_SETMASK, &before, std::ptr::null_mut());
    }
    result
}

fn wake_name(actor: &str) -> String {
    format!("wake/{actor}")
}

fn service_name(name: &str) -> Result<ServiceName, RunError> {
    ServiceName::new(name).map_err(|e| RunError::transport(&format!("service name {name}"), e))
}

/// Every service has one publisher and one subscriber. Sizing services tightly matters:
/// delivery visits every subscriber slot.
fn pubsub_service<S: Service>(node: &Node<S>, name: &str, qos: Qos) -> Result<PubSub<S>, RunError> {
    let buffer = depth(qos);
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<Packet>()
        .max_publishers(1)
        .max_subscribers(1)
        .max_nodes(2)
        .subscriber_max_buffer_size(buffer)
        .history_size(0)
        .enable_safe_overflow(qos == Qos::Sense)
        .open_or_create()
        .map_err(|e| RunError::transport(&format!("service {name}"), e))
}

/// An actor's wake-up event: one listener, the actor, and a notifier in each of the
/// `actors` that may wake it (the engine's is notified by every actor's reports), each
/// with its own iceoryx2 node, and the listener's.
fn event_service<S: Service>(
    node: &Node<S>,
    name: &str,
    actors: usize,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<S>, RunError> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(actors.max(1))
        .max_listeners(1)
        .max_nodes(actors + 1)
        .open_or_create()
        .map_err(|e| RunError::transport(&format!("event {name}"), e))
}
