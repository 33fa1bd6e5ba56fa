//! iceoryx2 plumbing: one node per actor, a publish-subscribe service per link direction
//! and per physical wire, and an event service per actor for wake-ups.

use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::RunError;
use crate::messages::Packet;

/// Where a run's iceoryx2 resources live: a short prefix and a root directory of its own,
/// so concurrent runs (and tests) never see each other.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Isolation {
    pub prefix: String,
    pub root: std::path::PathBuf,
    /// Whether receivers sleep on events (thread and process modes): inline stepping polls
    /// every actor in turn, so it skips the notifications.
    pub wake: bool,
}

impl Isolation {
    /// A fresh prefix and root for this process and run.
    pub fn unique() -> Self {
        use std::sync::atomic::{AtomicU32, Ordering};
        static RUNS: AtomicU32 = AtomicU32::new(0);
        let run = RUNS.fetch_add(1, Ordering::Relaxed);
        let nanos = crate::messages::wall_ns() % 1_000_000;
        let prefix = format!("x{}_{run}_{nanos}_", std::process::id());
        let root = std::env::temp_dir().join("xpdcs-iox").join(&prefix);
        Isolation {
            prefix,
            root,
            wake: true,
        }
    }

    pub fn config(&self) -> Result<Config, RunError> {
        let mut cfg = Config::default();
        cfg.global.prefix =
            FileName::new(self.prefix.as_bytes()).map_err(|e| RunError::transport("prefix", e))?;
        std::fs::create_dir_all(&self.root)
            .map_err(|e| RunError(format!("cannot create {}: {e}", self.root.display())))?;
        let mut root = self.root.to_string_lossy().into_owned();
        root.push('/');
        let path = Path::new(root.as_bytes()).map_err(|e| RunError::transport("root path", e))?;
        cfg.global.set_root_path(&path);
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

/// An outgoing connection: a publisher and the receiver's wake-up notifier.
#[derive(Debug)]
pub struct Outlet<S: Service> {
    service: PubSub<S>,
    publisher: Publisher<S, Packet, ()>,
    notifier: Notifier<S>,
    wake: bool,
    name: String,
}

impl<S: Service> Outlet<S> {
    /// Send and wake the receiver. A full queue is an error, never a silent drop: the
    /// publisher discards instead of blocking (one thread may host both ends), and a
    /// delivery count of zero says so.
    pub fn send(&self, packet: Packet) -> Result<(), RunError> {
        let delivered = self
            .publisher
            .send_copy(packet)
            .map_err(|e| RunError::transport("send", e))?;
        if delivered == 0 {
            return Err(RunError(format!(
                "a message on '{}' was not delivered (receiver gone or its queue full)",
                self.name
            )));
        }
        if self.wake {
            self.notifier
                .notify()
                .map_err(|e| RunError::transport("notify", e))?;
        }
        Ok(())
    }

    /// Whether the receiving subscriber exists yet (the handshake before cycle 0).
    pub fn connected(&self) -> bool {
        self.service.dynamic_config().number_of_subscribers() > 0
    }
}

/// The endpoint of one actor: its node, inputs and wake-up listener.
#[derive(Debug)]
pub struct Ports<S: Service> {
    pub node: Node<S>,
    wake: bool,
    inputs: Vec<Subscriber<S, Packet, ()>>,
    listener: Listener<S>,
}

/// Queue depth of every service: far more than one cycle puts on a link.
const BUFFER: usize = 64;

impl<S: Service> Ports<S> {
    /// A node for actor `name`, listening on its wake-up event.
    pub fn new(isolation: &Isolation, name: &str) -> Result<Self, RunError> {
        Self::with_signals(isolation, name, SignalHandlingMode::Disabled)
    }

    /// A node that takes over SIGINT and SIGTERM (the plant's: it ends the run cleanly and
    /// finishes the log; see [`termination_requested`]).
    pub fn with_signals(
        isolation: &Isolation,
        name: &str,
        signals: SignalHandlingMode,
    ) -> Result<Self, RunError> {
        let config = isolation.config()?;
        let node = NodeBuilder::new()
            .config(&config)
            .signal_handling_mode(signals)
            .create::<S>()
            .map_err(|e| RunError::transport(&format!("node {name}"), e))?;
        let listener = event_service(&node, &wake_name(name))?
            .listener_builder()
            .create()
            .map_err(|e| RunError::transport("listener", e))?;
        Ok(Ports {
            node,
            wake: isolation.wake,
            inputs: Vec::new(),
            listener,
        })
    }

    /// Subscribe to `service`.
    pub fn listen(&mut self, service: &str) -> Result<(), RunError> {
        let sub = pubsub_service(&self.node, service, subscribers_of(service))?
            .subscriber_builder()
            .create()
            .map_err(|e| RunError::transport(&format!("subscriber {service}"), e))?;
        self.inputs.push(sub);
        Ok(())
    }

    /// Publish on `service`, waking actor `receiver`.
    pub fn outlet(&self, service: &str, receiver: &str) -> Result<Outlet<S>, RunError> {
        let factory = pubsub_service(&self.node, service, subscribers_of(service))?;
        let publisher = factory
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| RunError::transport(&format!("publisher {service}"), e))?;
        let notifier = event_service(&self.node, &wake_name(receiver))?
            .notifier_builder()
            .create()
            .map_err(|e| RunError::transport("notifier", e))?;
        Ok(Outlet {
            service: factory,
            publisher,
            notifier,
            wake: self.wake,
            name: service.to_string(),
        })
    }

    /// Hand every waiting packet to `handle`; returns how many there were.
    pub fn drain(
        &self,
        mut handle: impl FnMut(&Packet) -> Result<(), RunError>,
    ) -> Result<usize, RunError> {
        let mut count = 0;
        for input in &self.inputs {
            while let Some(sample) = input
                .receive()
                .map_err(|e| RunError::transport("receive", e))?
            {
                handle(&sample)?;
                count += 1;
            }
        }
        Ok(count)
    }

    /// Sleep until a wake-up arrives or `timeout` passes.
    pub fn wait(&self, timeout: Duration) -> Result<(), RunError> {
        self.listener
            .timed_wait(|_| {}, timeout)
            .map_err(|e| RunError::transport("wait", e))?;
        Ok(())
    }
}

/// Every link direction and wire has exactly one subscriber; only the broadcast that stops
/// a run has many. Sizing services tightly matters: delivery visits every subscriber slot.
fn subscribers_of(service: &str) -> usize {
    if service == crate::plan::Plan::control_service() {
        64
    } else {
        1
    }
}

/// Whether SIGINT or SIGTERM arrived since a node took them over.
pub fn termination_requested() -> bool {
    iceoryx2_bb_posix::signal::SignalHandler::termination_requested()
}

fn wake_name(actor: &str) -> String {
    format!("wake/{actor}")
}

fn service_name(name: &str) -> Result<ServiceName, RunError> {
    ServiceName::new(name).map_err(|e| RunError::transport(&format!("service name {name}"), e))
}

fn pubsub_service<S: Service>(
    node: &Node<S>,
    name: &str,
    subscribers: usize,
) -> Result<PubSub<S>, RunError> {
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<Packet>()
        .max_publishers(1)
        .max_subscribers(subscribers)
        .max_nodes(subscribers + 1)
        .subscriber_max_buffer_size(BUFFER)
        .history_size(0)
        .enable_safe_overflow(false)
        .open_or_create()
        .map_err(|e| RunError::transport(&format!("service {name}"), e))
}

fn event_service<S: Service>(
    node: &Node<S>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<S>, RunError> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(64)
        .max_listeners(1)
        .max_nodes(64)
        .open_or_create()
        .map_err(|e| RunError::transport(&format!("event {name}"), e))
}
